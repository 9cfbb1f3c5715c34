// The emit's segments and control points, all three coordinates (output layouts
// vec4 and vec3), from shaders/input.wgsl.

fn load_segment(i: u32) -> Segment {
    return segment_of(i);
}

fn point(i: u32) -> vec3<f32> {
    return point_of(i);
}

fn points4(i: u32) -> Points4 {
    return points4_of(i);
}
