// The emit's segments and control points, all three coordinates (output layouts
// vec4 and vec3).
@group(0) @binding(1) var<storage, read> segments: array<Segment>;
@group(0) @binding(2) var<storage, read> points: array<vec4<f32>>;

fn load_segment(i: u32) -> Segment {
    return segments[i];
}

fn point(i: u32) -> vec3<f32> {
    return points[i].xyz;
}
