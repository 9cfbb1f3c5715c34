// The emit's segments and control points for output layout vec2, and for a
// planar chunk's (every z it holds +0: src/tessellate/gpu/layout.rs `Shape`) in
// any layout: x and y only, through views of the words of the `Segment` array and
// of the vec4 points (on lavapipe a load costs per component loaded: the z of the
// three header points cost the vec2 emit of 1M cubics about 5 %, and the z loads
// and arithmetic the vec4 emit about a fifth). De Casteljau works coordinate by
// coordinate, so x and y are the same bits as with z; the z given here is either
// never stored (vec2) or the +0 that every z of the chunk is, and that de
// Casteljau's convex combinations of +0 give.
@group(0) @binding(1) var<storage, read> segment_words: array<u32>;
@group(0) @binding(2) var<storage, read> points: array<vec2<f32>>;

// Word `at` of the segments as an f32.
fn segment_word(at: u32) -> f32 {
    return bitcast<f32>(segment_words[at]);
}

// `Segment` i (shaders/common.wgsl, 12 words: origin at 0, first_point 3, start
// 4, info 7, end 8) with the z of its points 0.
fn load_segment(i: u32) -> Segment {
    let at = 12u * i;
    return Segment(
        vec3<f32>(segment_word(at), segment_word(at + 1u), 0.0),
        segment_words[at + 3u],
        vec3<f32>(segment_word(at + 4u), segment_word(at + 5u), 0.0),
        segment_words[at + 7u],
        vec3<f32>(segment_word(at + 8u), segment_word(at + 9u), 0.0),
        0u,
    );
}

fn point(i: u32) -> vec3<f32> {
    return vec3<f32>(points[2u * i], 0.0);
}
