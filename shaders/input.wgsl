// A chunk's input as the count and emit passes read it: the packed buffers
// (shaders/common.wgsl `Segment`, the control points as vec4) copied into
// rgba32uint textures, texel k of one at (k mod 2^ROW_BITS, k / 2^ROW_BITS)
// (src/tessellate/gpu/textures.rs lays them out and copies them). On lavapipe a
// storage-buffer load whose address differs between lanes is a loop over the
// lanes, each lane's word inserted through the stack, about 4 ms per word per 1M
// segments; a texel fetch, all four words, costs about 2 ms (BENCHMARKS.md,
// "Input in textures"). The words are the buffers' bits: bitcast, never
// converted.

// Segment i: texels 3i to 3i + 2 (origin and first_point, start and info, end).
@group(0) @binding(1) var segment_texels: texture_2d<u32>;
// Control point i: texel i (x, y, z, unused).
@group(0) @binding(2) var point_texels: texture_2d<u32>;

// (Texel k's coordinates: shaders/ranges.wgsl `texel_coords`.)

// Texel `k` (0, 1 or 2) of segment i.
fn segment_texel(i: u32, k: u32) -> vec4<u32> {
    return textureLoad(segment_texels, texel_coords(3u * i + k), 0);
}

// Segment i, every word.
fn segment_of(i: u32) -> Segment {
    let a = segment_texel(i, 0u);
    let b = segment_texel(i, 1u);
    let c = segment_texel(i, 2u);
    return Segment(
        bitcast<vec3<f32>>(a.xyz),
        a.w,
        bitcast<vec3<f32>>(b.xyz),
        b.w,
        bitcast<vec3<f32>>(c.xyz),
        c.w,
    );
}

// Control point i (relative to its segment's origin).
fn point_of(i: u32) -> vec3<f32> {
    return bitcast<vec3<f32>>(textureLoad(point_texels, texel_coords(i), 0).xyz);
}
