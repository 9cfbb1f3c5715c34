// The emit's control points, all three coordinates (output layouts vec4 and vec3).
@group(0) @binding(2) var<storage, read> points: array<vec4<f32>>;

fn point(i: u32) -> vec3<f32> {
    return points[i].xyz;
}
