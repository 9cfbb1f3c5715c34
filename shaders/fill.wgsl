// The write-only ceiling for the emit pass: stores the same number of vertices
// in the same layout (`store`, prepended as for emit.wgsl), one invocation per segment as emit_per_segment does, without
// evaluating anything. Used by the benches only. Each segment's count and
// offset are fetched as the emit fetches them (shaders/segment_texels.wgsl,
// prepended; on lavapipe two storage loads cost about 8 ms per 1M segments, two
// fetches about 4).

@group(0) @binding(0) var<uniform> params: Params;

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
    let count = count_of(index);
    let first = offset_of(index) - params.vertex_start;
    if count < 2u || !fits(first, count) {
        return;
    }
    let value = f32(index);
    for (var k = 0u; k < count; k += 1u) {
        store(first + k, vec4<f32>(value, value, value, f32(k)));
    }
}
