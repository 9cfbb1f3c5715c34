// Shared by every pass: the Range output struct and the 2D-dispatch index.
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
