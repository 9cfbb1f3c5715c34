// The emit's control points for output layout vec2: x and y only, through a
// vec2 view of the vec4 array (on lavapipe a load costs per component loaded).
// De Casteljau works coordinate by coordinate, so x and y are the same bits as
// with z; the z given here (0) is never stored.
@group(0) @binding(2) var<storage, read> points: array<vec2<f32>>;

fn point(i: u32) -> vec3<f32> {
    return vec3<f32>(points[2u * i], 0.0);
}
