// The write-only ceiling for the emit pass: stores the same number of vertices
// in the same layout (`store`, prepended as for emit.wgsl), one invocation per segment as emit_per_segment does, without
// evaluating anything. Used by the benches only.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> counts: array<u32>;
@group(0) @binding(2) var<storage, read> offsets: array<u32>;

@compute @workgroup_size(64)
fn fill(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let local = linear_index(gid, groups);
    if local >= params.segment_count {
        return;
    }
    let index = params.segment_start + local;
    let count = counts[index];
    let first = offsets[index] - params.vertex_start;
    if count < 2u || !fits(first, count) {
        return;
    }
    let value = f32(index);
    for (var k = 0u; k < count; k += 1u) {
        store(first + k, vec4<f32>(value, value, value, f32(k)));
    }
}
