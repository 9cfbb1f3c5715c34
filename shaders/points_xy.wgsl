// The emit's segments and control points for output layout vec2, and for a
// planar chunk's (every z it holds +0, in shaders/input.wgsl's planar layout) in
// any layout: x and y only, from shaders/input.wgsl, z given as 0, so that the
// compiler drops the z arithmetic (on lavapipe the z loads and arithmetic cost
// the vec4 emit about a fifth, when the input was read from storage buffers).
// De Casteljau works coordinate by coordinate, so x and y are the same bits as
// with z; the z given here is either never stored (vec2) or the +0 that every z
// of the chunk is, and that de Casteljau's convex combinations of +0 give.

// `Segment` i with the z of its points 0.
fn load_segment(i: u32) -> Segment {
    let s = segment_of(i);
    return Segment(
        vec3<f32>(s.origin.xy, 0.0),
        s.first_point,
        vec3<f32>(s.start.xy, 0.0),
        s.info,
        vec3<f32>(s.end.xy, 0.0),
        0u,
    );
}

fn point(i: u32) -> vec3<f32> {
    return vec3<f32>(point_of(i).xy, 0.0);
}

fn points4(i: u32) -> Points4 {
    let p = points4_of(i);
    return Points4(vec3<f32>(p.p0.xy, 0.0), vec3<f32>(p.p1.xy, 0.0), vec3<f32>(p.p2.xy, 0.0), vec3<f32>(p.p3.xy, 0.0));
}
