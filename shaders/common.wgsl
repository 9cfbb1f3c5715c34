// Types shared by the tessellation passes (shaders/ranges.wgsl is prepended).
// Rust mirrors: src/tessellate/gpu/layout.rs.

// One input segment in its prepared form (src/tessellate/budget.rs): a Bézier of
// degree 1..7 whose control points are points[first_point .. first_point +
// degree + 1], stored relative to `origin` (the centre of their bounding box) so
// that f32 keeps the precision of the segment's extent; `start` and `end` are P0
// and Pn rounded to f32, written as the first and last vertex. 12 words, three
// texels, which shaders/input.wgsl `segment_of` reads by their offsets: change
// both together.
struct Segment {
    origin: vec3<f32>,
    first_point: u32,
    start: vec3<f32>,
    // bits 0..7: degree (1..7)
    info: u32,
    end: vec3<f32>,
    _pad: u32,
}

struct Params {
    // segments in this dispatch (count: the chunk; emit: the window)
    segment_count: u32,
    // added to every range's `first` (the window's first vertex in the output)
    vertex_base: u32,
    // 0 = pow2, 1 = exact
    mode: u32,
    max_level: u32,
    tolerance: f32,
    // the window's vertex total (emit_per_vertex only)
    vertex_total: u32,
    // emit: the window's first segment within the chunk, and its first vertex
    // (subtracted from the chunk's offsets: the window's buffer starts there)
    segment_start: u32,
    vertex_start: u32,
    // emit: the vertices the output buffer holds; a segment that would end past
    // it writes nothing (the host learns the total and emits again, larger)
    vertex_capacity: u32,
    // emit: 1 when run in the count's submission, before the total is known on
    // the host: a chunk whose total exceeds the capacity writes nothing at all
    // (the host emits it again, in a buffer of its size or in windows)
    speculative: u32,
    // count: 0 computes each segment's bound, 1 loads it (packed with the
    // segments; the count reads its pipeline's BOUNDS constant, built from this
    // value)
    bounds: u32,
    // adaptive mode: where the placements start in `levels` (after one level per
    // segment of the workspace, rounded up to a multiple of four words;
    // shaders/placement.wgsl)
    placement_base: u32,
    // count: the control points the chunk's points buffer holds (the caller's
    // buffers: a segment whose points run past them is refused)
    point_count: u32,
}

// Whether `count` vertices from `first` fit the output buffer.
fn fits(first: u32, count: u32) -> bool {
    return count <= params.vertex_capacity && first <= params.vertex_capacity - count;
}
