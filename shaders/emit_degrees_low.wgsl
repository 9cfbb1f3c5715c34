// The per-segment emit's lines and quadratics, for batches of degree 3 at most
// (appended to shaders/emit.wgsl instead of emit_degrees_any.wgsl): the points
// in registers and the triangle inline, as for cubics — no `Curve` array, which
// on lavapipe costs the whole pass about a tenth, cubics included. The same
// operations as de_casteljau, in the same order. (The count gives a line one
// piece, so its loop is empty; it is kept for the day it is not.)

// Whether the batch holds cubics alone (shaders/emit_degrees_cubic.wgsl).
const CUBICS_ONLY: bool = false;

fn emit_other_degrees(segment: Segment, first: u32, pieces: u32) {
    let b = segment.first_point;
    let quadratic = (segment.info & 0xffu) == 2u;
    let p0 = point(b);
    let p1 = point(b + 1u);
    var p2 = vec3<f32>(0.0);
    if quadratic {
        p2 = point(b + 2u);
    }
    var steps = first_step(pieces);
    for (var k = 1u; k < pieces; k += 1u) {
        let t = step_t(steps);
        let s = 1.0 - t;
        // The line's point, or the quadratic's first row.
        var v = s * p0 + t * p1;
        if quadratic {
            let m = s * p1 + t * p2;
            v = s * v + t * m;
        }
        store(first + k, vec4<f32>(segment.origin + v, t));
        steps = next_step(steps);
    }
}
