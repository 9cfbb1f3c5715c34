// The per-segment emit's lines and quadratics, for batches of degree 3 at most
// (appended to shaders/emit.wgsl instead of emit_degrees_any.wgsl): the points
// in registers and the triangle inline, as for cubics — no `Curve` array, which
// on lavapipe costs the whole pass about a tenth, cubics included. The same
// operations as de_casteljau, in the same order.

fn emit_other_degrees(segment: Segment, first: u32, pieces: u32) {
    let b = segment.first_point;
    let p0 = points[b].xyz;
    let p1 = points[b + 1u].xyz;
    let step_q = GRID_ONE / pieces;
    let step_r = GRID_ONE % pieces;
    var q = step_q;
    var r = step_r;
    if (segment.info & 0xffu) == 2u {
        let p2 = points[b + 2u].xyz;
        for (var k = 1u; k < pieces; k += 1u) {
            let t = f32(q + select(0u, 1u, 2u * r >= pieces)) * GRID;
            let s = 1.0 - t;
            let a = s * p0 + t * p1;
            let m = s * p1 + t * p2;
            store(first + k, vec4<f32>(segment.origin + (s * a + t * m), t));
            q += step_q;
            r += step_r;
            if r >= pieces {
                r -= pieces;
                q += 1u;
            }
        }
        return;
    }
    for (var k = 1u; k < pieces; k += 1u) {
        let t = f32(q + select(0u, 1u, 2u * r >= pieces)) * GRID;
        let s = 1.0 - t;
        store(first + k, vec4<f32>(segment.origin + (s * p0 + t * p1), t));
        q += step_q;
        r += step_r;
        if r >= pieces {
            r -= pieces;
            q += 1u;
        }
    }
}
