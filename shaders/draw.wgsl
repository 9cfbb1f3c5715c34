// Draw-ready buffers from a resident tessellation's ranges (src/render/mod.rs;
// shaders/ranges.wgsl is prepended).

struct DrawParams {
    segment_count: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> draw_params: DrawParams;
@group(0) @binding(1) var<storage, read> draw_ranges: array<Range>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;

// Draw arguments: one DrawIndirectArgs (vertex_count, instance_count,
// first_vertex, first_instance) per segment, from the ranges.
@compute @workgroup_size(64)
fn draw_indirect_args(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let s = linear_index(gid, groups);
    if s >= draw_params.segment_count {
        return;
    }
    let r = draw_ranges[s];
    out[4u * s] = r.count;
    out[4u * s + 1u] = 1u;
    out[4u * s + 2u] = r.first;
    out[4u * s + 3u] = 0u;
}

// LineList indices: the chords of segment s, two indices each; the chords before
// s number first − s.
@compute @workgroup_size(64)
fn line_list(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let s = linear_index(gid, groups);
    if s >= draw_params.segment_count {
        return;
    }
    let r = draw_ranges[s];
    let base = 2u * (r.first - s);
    for (var k = 0u; k + 1u < r.count; k += 1u) {
        out[base + 2u * k] = r.first + k;
        out[base + 2u * k + 1u] = r.first + k + 1u;
    }
}
