// The write-only ceiling for the emit pass: stores the same number of vertices
// in the same layout (`store`, prepended as for emit.wgsl), one invocation per segment as emit_per_segment does, without
// evaluating anything. Used by the benches only. Each segment's count and
// offset are fetched from the textures the emit fetches them from (on lavapipe
// two storage loads cost about 8 ms per 1M segments, two fetches about 4).

@group(0) @binding(0) var<uniform> params: Params;
// The counts four to a texel, the offsets one (shaders/emit.wgsl `count_of`,
// `offset_of`).
@group(0) @binding(1) var count_quads: texture_2d<u32>;
@group(0) @binding(2) var offset_texels: texture_2d<u32>;

fn count_at(i: u32) -> u32 {
    let v = textureLoad(count_quads, texel_coords(i >> 2u), 0);
    let j = i & 3u;
    return select(select(v.x, v.y, j == 1u), select(v.z, v.w, j == 3u), j >= 2u);
}

fn offset_at(i: u32) -> u32 {
    return textureLoad(offset_texels, texel_coords(i), 0).x;
}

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
    let count = count_at(index);
    let first = offset_at(index) - params.vertex_start;
    if count < 2u || !fits(first, count) {
        return;
    }
    let value = f32(index);
    for (var k = 0u; k < count; k += 1u) {
        store(first + k, vec4<f32>(value, value, value, f32(k)));
    }
}
