// Shared by every pass: the Range output struct, the 2D-dispatch index and the
// texel coordinates of the passes' textures.
// Rust mirror of Range: src/tessellate/gpu/layout.rs (GpuRange).

// Where one segment's vertices are: first vertex, vertex count, level.
struct Range {
    first: u32,
    count: u32,
    level: u32,
    _pad: u32,
}

// Invocation index of a 1D workload spread over a 2D dispatch (at most 65535
// workgroups per dimension) of 64-wide workgroups.
fn linear_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * 64u;
}

// Texels per row of the passes' textures (src/tessellate/gpu/textures.rs
// `ROW_TEXELS`): 2^ROW_BITS, texel k at (k mod 2^ROW_BITS, k / 2^ROW_BITS).
const ROW_BITS: u32 = 11u;

// Word j (0 to 3) of v.
fn word_of(v: vec4<u32>, j: u32) -> u32 {
    return select(select(v.x, v.y, j == 1u), select(v.z, v.w, j == 3u), j >= 2u);
}

fn texel_coords(k: u32) -> vec2<u32> {
    return vec2<u32>(k & ((1u << ROW_BITS) - 1u), k >> ROW_BITS);
}
