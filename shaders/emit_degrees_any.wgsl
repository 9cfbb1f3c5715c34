// The per-segment emit's segments of degree other than 3, any degree 1..7
// (appended to shaders/emit.wgsl; emit_degrees_low.wgsl instead for batches of
// degree 3 at most).

// Whether the batch holds cubics alone (shaders/emit_degrees_cubic.wgsl).
const CUBICS_ONLY: bool = false;

fn emit_other_degrees(segment: Segment, first: u32, pieces: u32) {
    let c = load_curve(segment);
    var steps = first_step(pieces);
    for (var k = 1u; k < pieces; k += 1u) {
        let t = step_t(steps);
        store(first + k, vec4<f32>(c.origin + de_casteljau(c, t), t));
        steps = next_step(steps);
    }
}
