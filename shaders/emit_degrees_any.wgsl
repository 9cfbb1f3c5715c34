// The per-segment emit's segments of degree other than 3, any degree 1..7
// (appended to shaders/emit.wgsl; emit_degrees_low.wgsl instead for batches of
// degree 3 at most).

fn emit_other_degrees(segment: Segment, first: u32, pieces: u32) {
    let c = load_curve(segment);
    let step_q = GRID_ONE / pieces;
    let step_r = GRID_ONE % pieces;
    var q = step_q;
    var r = step_r;
    for (var k = 1u; k < pieces; k += 1u) {
        let t = f32(q + select(0u, 1u, 2u * r >= pieces)) * GRID;
        store(first + k, vec4<f32>(c.origin + de_casteljau(c, t), t));
        q += step_q;
        r += step_r;
        if r >= pieces {
            r -= pieces;
            q += 1u;
        }
    }
}
