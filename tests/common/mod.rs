//! Helpers shared by the test binaries: the guarantee checked on the written output,
//! the error bounds of each backend's vertices, and the GPU/CPU count comparison.

#![allow(dead_code)]

pub mod rng;

use casteljau::tessellate::budget;
use casteljau::{Bezier, Curve, Segment, Subdivision, Tessellation, TessellationOptions};
use glam::DVec3;

/// Unit roundoff of f32.
pub const EPS32: f64 = 1.0 / (1u64 << 24) as f64;

/// The Bézier control points of a segment (a Hermite segment's cubic form).
pub fn bezier_points(segment: &Segment) -> Vec<DVec3> {
    match segment {
        Segment::Bezier(b) => b.control_points().to_vec(),
        Segment::Hermite(h) => h.to_bezier().control_points().to_vec(),
    }
}

/// The exact curve for the checks, evaluated by a route the tessellators do not
/// use (the Bernstein sum of the Bézier form).
pub fn exact(segment: &Segment, t: f64) -> DVec3 {
    match segment {
        Segment::Bezier(b) => b.eval_bernstein(t),
        Segment::Hermite(h) => h.to_bezier().eval_bernstein(t),
    }
}

/// `R`, the largest distance of a control point from the f32 centre of their
/// bounding box (derived here, not taken from the library).
pub fn relative_extent(segment: &Segment) -> f64 {
    let p = bezier_points(segment);
    let lo = p.iter().fold(DVec3::splat(f64::INFINITY), |a, q| a.min(*q));
    let hi = p
        .iter()
        .fold(DVec3::splat(f64::NEG_INFINITY), |a, q| a.max(*q));
    let origin = ((lo + hi) * 0.5).as_vec3().as_dvec3();
    p.iter().map(|q| (*q - origin).length()).fold(0.0, f64::max)
}

/// The GPU's bound on `|v − Q(t)|` for a vertex written at `x ≈ Q(t)`: de Casteljau
/// in f32 with exact `t`, `1 − t` on origin-relative points — γ_{2n}·R — plus the
/// rounding of those points (u·R) and two roundings at the absolute result's
/// magnitude (2u·|x|: `o + q`, and the shader compiler may fold `o` into the last
/// step, `fma(s, a, o + t·b)`); 1e-3 relative covers γ's second order, 2^-120
/// flushed subnormals.
pub fn gpu_vertex_bound(segment: &Segment, x: DVec3) -> f64 {
    let n = bezier_points(segment).len() as f64 - 1.0;
    let r = relative_extent(segment);
    ((2.0 * n + 1.0) * r + 2.0 * x.length()) * EPS32 * (1.0 + 1e-3) + budget::SLACK
}

/// Half an ulp of an f32 coordinate: the one rounding the CPU's vertices carry.
pub fn half_ulp(x: f32) -> f64 {
    let a = x.abs();
    (f32::from_bits(a.to_bits() + 1) as f64 - a as f64) / 2.0
}

/// Checks every vertex against the exact curve at its written parameter, with the
/// backend's own allowance: the GPU's derived bound, or for the CPU one rounding
/// per coordinate (and 1e-12 of the extent for the f64 evaluations). Also: the end
/// vertices are the end points rounded to f32, bit for bit, at t = 0 and 1; the
/// parameters are `k/N` on the 2^-24 grid. Returns the worst error in units of
/// `u·R` (u = 2^-24, R the relative extent) beyond the output rounding.
pub fn assert_vertices(segments: &[Segment], tess: &Tessellation, gpu: bool) -> f64 {
    assert_vertices_in(segments, tess, gpu, false)
}

/// [`assert_vertices`]; with `placed` (adaptive mode) the parameters need only be on
/// the 2^-24 grid and increase strictly.
pub fn assert_vertices_in(
    segments: &[Segment],
    tess: &Tessellation,
    gpu: bool,
    placed: bool,
) -> f64 {
    let mut worst = 0.0f64;
    for (i, s) in segments.iter().enumerate() {
        let vs = tess.segment_vertices(i);
        let pieces = vs.len() as u32 - 1;
        let p = bezier_points(s);
        let (p0, pn) = (p[0].as_vec3(), p[p.len() - 1].as_vec3());
        assert_eq!(vs[0], [p0.x, p0.y, p0.z, 0.0], "segment {i}: first vertex");
        assert_eq!(
            vs[vs.len() - 1],
            [pn.x, pn.y, pn.z, 1.0],
            "segment {i}: last vertex"
        );
        let r = relative_extent(s);
        for (k, v) in vs.iter().enumerate() {
            let t = v[3] as f64;
            let fixed = t * (1u64 << 24) as f64;
            let want = k as f64 / pieces as f64 * (1u64 << 24) as f64;
            if placed {
                assert!(
                    fixed == fixed.round() && (k == 0 || vs[k - 1][3] < v[3]),
                    "segment {i} vertex {k}: t = {t} is not on the 2^-24 grid or does not increase"
                );
            } else {
                assert!(
                    fixed == fixed.round() && (fixed - want).abs() <= 0.5 + 1e-9,
                    "segment {i} vertex {k}: t = {t} is not k/N rounded to the 2^-24 grid"
                );
            }
            let x = exact(s, t);
            let got = DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            if gpu {
                let err = (got - x).length();
                let bound = gpu_vertex_bound(s, x);
                assert!(
                    err <= bound,
                    "segment {i} vertex {k} (t = {t}): GPU {got} vs f64 {x}, error {err:e} > bound {bound:e}"
                );
            } else {
                for c in 0..3 {
                    let err = (got[c] - x[c]).abs();
                    let allowed = half_ulp(v[c]) + 1e-12 * (r + x[c].abs());
                    assert!(
                        err <= allowed,
                        "segment {i} vertex {k} (t = {t}): CPU coordinate {c} {} vs f64 {}: more than one rounding",
                        got[c],
                        x[c]
                    );
                }
            }
            if r > 0.0 {
                let rounding: f64 = (0..3).map(|c| half_ulp(v[c]).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(((got - x).length() - rounding).max(0.0) / (EPS32 * r));
            }
        }
    }
    worst
}

/// The guarantee: on every piece, the curve sampled densely in f64 at parameters
/// between two consecutive written vertices stays within `tolerance` of the chord
/// between them, at the same parameter — with the written parameters and with the
/// exact `k/N`. No allowance beyond the tolerance. Returns the worst distance as a
/// fraction of the tolerance.
pub fn assert_within_tolerance(segments: &[Segment], tess: &Tessellation, tolerance: f64) -> f64 {
    let mut worst = 0.0f64;
    for (i, s) in segments.iter().enumerate() {
        let vs = tess.segment_vertices(i);
        let pieces = (vs.len() - 1) as f64;
        for (k, w) in vs.windows(2).enumerate() {
            let a = DVec3::new(w[0][0] as f64, w[0][1] as f64, w[0][2] as f64);
            let b = DVec3::new(w[1][0] as f64, w[1][1] as f64, w[1][2] as f64);
            let written = (w[0][3] as f64, w[1][3] as f64);
            let exact_k = (k as f64 / pieces, (k + 1) as f64 / pieces);
            for (t0, t1) in [written, exact_k] {
                for j in 0..=16 {
                    let f = j as f64 / 16.0;
                    let t = t0 + f * (t1 - t0);
                    let d = (exact(s, t) - (a + f * (b - a))).length();
                    worst = worst.max(d / tolerance);
                    assert!(
                        d <= tolerance,
                        "segment {i} piece {k}: curve at t = {t} is {d:e} from its chord (tolerance {tolerance:e}, {:.3}×)",
                        d / tolerance
                    );
                }
            }
        }
    }
    worst
}

/// The count pass's ratio `r = max|Q''| / (8·τ)` in f64 (the CPU mirror) and the
/// band within which the GPU's f32 computation of it may differ: the second
/// differences (12u·R absolute in scaled units, 11u relative), the error bound in
/// the subtraction τ = tol − E (4u·E + u·tol), the divisions and margins (8u);
/// doubled.
pub fn ratio_and_band(segment: &Segment, options: &TessellationOptions) -> (f64, f64) {
    let p = budget::prepare(segment).unwrap();
    let b = budget::bound(&p, options.subdivision);
    let tol = budget::tolerance_f32(options.tolerance) as f64;
    let tau = (tol - b.error) * 2f64.powi(-b.exponent);
    let r = b.second_derivative / (8.0 * tau);
    let n = p.degree as f64;
    let extent = relative_extent(segment) * 2f64.powi(-b.exponent);
    let dm2 = n
        * (n - 1.0)
        * (12.0 * extent + 11.0 * b.second_derivative / (n * (n - 1.0)).max(1.0))
        * EPS32;
    let rel = dm2 / b.second_derivative.max(f64::MIN_POSITIVE)
        + (4.0 * b.error + tol) * EPS32 / (tol - b.error)
        + 8.0 * EPS32;
    (r, 2.0 * rel * r)
}

/// Asserts that a level or piece count differs between the backends only where the
/// ratio is within its f32 band of the boundary between them.
pub fn assert_tie(
    segment: &Segment,
    index: usize,
    options: &TessellationOptions,
    boundary: f64,
    what: &str,
) {
    let (r, band) = ratio_and_band(segment, options);
    assert!(
        (r - boundary).abs() <= band.max(boundary * 1e-6),
        "segment {index}: {what} differ but r = {r} is {} from the boundary {boundary} (band {band})",
        (r - boundary).abs()
    );
}

/// Compares a GPU tessellation with the CPU one: identical counts and levels (ties
/// at a boundary detected and asserted), contiguous ranges, every vertex within its
/// backend's bound. Returns the number of ties found.
pub fn assert_matches(
    segments: &[Segment],
    options: &TessellationOptions,
    gpu: &Tessellation,
    cpu: &Tessellation,
) -> usize {
    assert_eq!(gpu.segments.len(), segments.len());
    assert_eq!(cpu.segments.len(), segments.len());
    let mut ties = 0;
    let mut expected_first = 0;
    for (i, s) in segments.iter().enumerate() {
        let (g, c) = (gpu.segments[i], cpu.segments[i]);
        assert_eq!(
            g.first, expected_first,
            "segment {i}: ranges are contiguous"
        );
        expected_first += g.count;
        if options.subdivision == Subdivision::Adaptive {
            if g.level != c.level {
                let boundary = 4f64.powi(g.level.min(c.level) as i32);
                assert!(
                    g.level.abs_diff(c.level) <= 1,
                    "segment {i}: levels {} and {}",
                    g.level,
                    c.level
                );
                assert_tie(s, i, options, boundary, "levels");
                ties += 1;
            }
            if g.count != c.count {
                assert_adaptive_tie(segments, i, options, gpu, cpu);
                ties += 1;
            }
            continue;
        }
        if g.level != c.level || g.count != c.count {
            let boundary = match options.subdivision {
                Subdivision::Adaptive => unreachable!(),
                Subdivision::Pow2 => 4f64.powi(g.level.min(c.level) as i32),
                Subdivision::Exact => {
                    let n = (g.count.min(c.count) - 1) as f64;
                    n * n / (1.0 + n / (1u64 << 24) as f64).powi(2)
                }
            };
            assert!(
                g.level.abs_diff(c.level) <= 1
                    && g.count.abs_diff(c.count) <= g.count.max(c.count) / 2 + 1,
                "segment {i}: GPU level {} count {}, CPU level {} count {}; (r, band) = {:?}",
                g.level,
                g.count,
                c.level,
                c.count,
                ratio_and_band(s, options)
            );
            assert_tie(s, i, options, boundary, "levels or counts");
            ties += 1;
        }
    }
    assert_eq!(gpu.vertices.len() as u32, expected_first);
    let placed = options.subdivision == Subdivision::Adaptive;
    assert_vertices_in(segments, gpu, true, placed);
    assert_vertices_in(segments, cpu, false, placed);
    if placed {
        // Ties measured: none to 1.5e-4 of the segments (BENCHMARKS.md, stop 28); a
        // GPU mirror that differs from the reference (its first bias 1.05 against
        // 1.02) ties on 7 % of them (143 of the tiger's 2,051 at 0.25).
        assert!(
            ties <= segments.len() / 1000 + 1,
            "{ties} ties in {} segments",
            segments.len()
        );
    }
    ties
}

/// Whether a segment's vertices sit at the uniform parameters `round(k·2^24/N)`:
/// adaptive mode's uniform count (exact mode's parameters).
pub fn uniform_parameters(vs: &[[f32; 4]]) -> bool {
    let n = (vs.len() - 1) as u64;
    vs.iter().enumerate().all(|(k, v)| {
        let num = (k as u64) << 24;
        let fixed = num / n + u64::from(2 * (num % n) >= n);
        v[3] as f64 * (1u64 << 24) as f64 == fixed as f64
    })
}

/// A segment whose adaptive piece counts differ between the backends (GPU `gpu`,
/// CPU `cpu` tessellations): a tie. The placement's decisions (each piece's bound
/// against the tolerance, its mass table's rounding to u16, the uniform count's
/// boundary) are made in f32 on the GPU and in f64 on the CPU; one near its
/// threshold may go either way and send the rounds down another path — rarely one
/// that finds no placement within its rounds, so that the segment takes the uniform
/// count on one backend only. Asserted: where both took the uniform count, it is
/// exact mode's tie at a piece boundary ([`assert_tie`]); where only the GPU did,
/// the CPU placed fewer pieces; where the GPU placed its pieces, they pass the
/// reference's own check (in f64, within 1e-4 of its threshold). (Both outputs are
/// also checked against the curve, [`assert_hausdorff`], and the caller bounds how
/// often this happens.)
pub fn assert_adaptive_tie(
    segments: &[Segment],
    index: usize,
    options: &TessellationOptions,
    gpu: &Tessellation,
    cpu: &Tessellation,
) {
    let (g, c) = (gpu.segments[index].count, cpu.segments[index].count);
    let (gv, cv) = (gpu.segment_vertices(index), cpu.segment_vertices(index));
    let parameters: Vec<u32> = gv
        .iter()
        .map(|v| (v[3] as f64 * (1u64 << 24) as f64) as u32)
        .collect();
    let worst =
        casteljau::tessellate::adaptive::worst_ratio(&segments[index], options, &parameters);
    // The GPU passed its pieces with its f32 ratio at most 1. The f64 ratio of the
    // same pieces differs by the f32 rounding of the ratio's arithmetic (a few
    // dozen operations on quantities far above u·E·h where the ratio is near 1:
    // measured within 1e-5), so 1e-4 covers it; a weakened GPU bound (4/9 → 3/9)
    // shows as 1.2.
    if worst.is_some_and(|r| r <= 1.0 + 1e-4) {
        // The GPU's pieces pass the reference's own check.
        return;
    }
    // Otherwise the GPU took the uniform count (its pieces keep the parametric
    // bound; the caller's assert_hausdorff checks them with the rest).
    assert!(
        uniform_parameters(gv),
        "segment {index}: {g} vertices on the GPU, {c} on the CPU; the GPU's pieces are not uniform and fail the reference's check: {worst:?}"
    );
    if uniform_parameters(cv) {
        // Both uniform: exact mode's tie at a piece boundary.
        let n = (g.min(c) - 1) as f64;
        let boundary = n * n / (1.0 + n / (1u64 << 24) as f64).powi(2);
        assert_tie(&segments[index], index, options, boundary, "uniform counts");
    } else {
        // The CPU's rounds found a placement the GPU's did not: with fewer pieces.
        assert!(
            c < g,
            "segment {index}: the CPU placed {c} vertices, no fewer than the GPU's uniform {g}"
        );
    }
}

/// A bound on `max|Q''|`: `n(n−1)` times the largest second difference of the
/// Bézier control points.
fn curvature_bound(segment: &Segment) -> f64 {
    let p = bezier_points(segment);
    let n = (p.len() - 1) as f64;
    let d = p
        .windows(3)
        .map(|w| (w[0] - 2.0 * w[1] + w[2]).length())
        .fold(0.0, f64::max);
    n * (n - 1.0) * d
}

/// The distance from `x` to the segment `[a, b]`.
pub fn to_segment(x: DVec3, a: DVec3, b: DVec3) -> f64 {
    let c = b - a;
    let l2 = c.dot(c);
    let lambda = if l2 > 0.0 {
        ((x - a).dot(c) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x - a - lambda * c).length()
}

/// A certified upper bound on the Hausdorff distance between the curve over
/// `[t0, t1]` and the segment `[a, b]`, with `fine` sample pieces of the curve and
/// `curvature` a bound on `|Q''|`. The samples `Q(t_j)` (f64) form a fine polyline
/// within `ε = h²/8·curvature` of the curve (h the sample spacing), both ways.
///
/// * Curve to chord: along a fine edge the distance to the (convex) chord peaks at
///   an end, so the curve is within `max_j dist(Q(t_j), chord) + ε`.
/// * Chord to curve: a fine edge whose ends project onto the chord's line at `s_j`,
///   `s_(j+1)` is, for every chord point `X(s)` between them, within the larger of
///   its distances at those two ends (distance from a moving point to a convex set
///   is convex); the chord is cut at every projected end (and at the projections of
///   the polyline's ends, beyond which the nearest end point serves), and each piece
///   of it takes the best edge covering it. Plus ε.
fn hausdorff_bound(
    segment: &Segment,
    t0: f64,
    t1: f64,
    a: DVec3,
    b: DVec3,
    fine: usize,
    curvature: f64,
) -> (f64, f64) {
    let q: Vec<DVec3> = (0..=fine)
        .map(|j| exact(segment, t0 + (t1 - t0) * j as f64 / fine as f64))
        .collect();
    let h = (t1 - t0) / fine as f64;
    let eps = h * h / 8.0 * curvature;
    let out = q.iter().map(|&x| to_segment(x, a, b)).fold(0.0, f64::max) + eps;
    let c = b - a;
    let l2 = c.dot(c);
    if l2 == 0.0 {
        // The chord is a point: its distance to the curve is at most its distance to
        // the first sample.
        return (out, (q[0] - a).length() + eps);
    }
    let s = |x: DVec3| ((x - a).dot(c) / l2).clamp(0.0, 1.0);
    let at = |u: f64| a + u * c;
    let mut cuts: Vec<f64> = q.iter().map(|&x| s(x)).chain([0.0, 1.0]).collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut best = vec![f64::INFINITY; cuts.len() - 1];
    let mut cover = |lo: f64, hi: f64, cost: &dyn Fn(f64) -> f64| {
        let first = cuts.partition_point(|&u| u < lo);
        let mut k = first;
        while k + 1 < cuts.len() && cuts[k + 1] <= hi {
            let bound = cost(cuts[k]).max(cost(cuts[k + 1]));
            best[k] = best[k].min(bound);
            k += 1;
        }
    };
    for w in q.windows(2) {
        let (lo, hi) = (s(w[0]).min(s(w[1])), s(w[0]).max(s(w[1])));
        cover(lo, hi, &|u| to_segment(at(u), w[0], w[1]));
    }
    // Beyond the polyline's ends' projections, the end points themselves.
    for end in [q[0], q[fine]] {
        let e = s(end);
        cover(0.0, e, &|u| (at(u) - end).length());
        cover(e, 1.0, &|u| (at(u) - end).length());
    }
    let back = best.iter().copied().fold(0.0, f64::max) + eps;
    (out, back)
}

/// The guarantee of adaptive mode: for every piece, the Hausdorff distance between
/// the curve (f64, from the input) over the piece's written parameters and the
/// chord between its two vertices as written is at most `tolerance` — both
/// directions certified over the whole piece ([`hausdorff_bound`], refined until it
/// is below the tolerance or 16,384 samples do not get it there), not only at
/// samples. No allowance beyond the tolerance. Returns the worst certified bound as
/// a fraction of the tolerance.
pub fn assert_hausdorff(segments: &[Segment], tess: &Tessellation, tolerance: f64) -> f64 {
    let mut worst = 0.0f64;
    for (i, s) in segments.iter().enumerate() {
        let curvature = curvature_bound(s);
        for (k, w) in tess.segment_vertices(i).windows(2).enumerate() {
            let a = DVec3::new(w[0][0] as f64, w[0][1] as f64, w[0][2] as f64);
            let b = DVec3::new(w[1][0] as f64, w[1][1] as f64, w[1][2] as f64);
            let (t0, t1) = (w[0][3] as f64, w[1][3] as f64);
            let mut fine = 32;
            let (out, back) = loop {
                let (out, back) = hausdorff_bound(s, t0, t1, a, b, fine, curvature);
                if out.max(back) <= tolerance || fine >= 16_384 {
                    break (out, back);
                }
                fine *= 4;
            };
            assert!(
                out <= tolerance && back <= tolerance,
                "segment {i} piece {k} (t {t0}..{t1}): curve to chord {out:e}, chord to curve {back:e}, tolerance {tolerance:e} ({:.4}×)",
                out.max(back) / tolerance
            );
            worst = worst.max(out.max(back) / tolerance);
        }
    }
    worst
}

/// A Bézier from 2D points (tests' shorthand).
pub fn bezier(points: &[[f64; 2]]) -> Segment {
    Bezier::from_2d(points).unwrap().into()
}

/// Random planar cubics, control points uniform in a 100-unit square: hundreds of
/// pieces each at 1e-3, more than adaptive mode's 32 bins resolve around a sharp
/// turn.
pub fn box_cubics(seed: u64, count: usize) -> Vec<Segment> {
    let mut rng = rng::Rng(seed);
    (0..count)
        .map(|_| {
            let pts = (0..4)
                .map(|_| DVec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), 0.0))
                .collect();
            Bezier::new(pts).unwrap().into()
        })
        .collect()
}

/// The segments of an adaptive tessellation that took (about) the uniform count:
/// at least 97 % of exact mode's pieces (which the uniform count is, within its
/// vertex-error margin).
pub fn about_uniform(adaptive: &Tessellation, exact: &Tessellation) -> usize {
    adaptive
        .segments
        .iter()
        .zip(&exact.segments)
        .filter(|(a, e)| a.count * 100 >= e.count * 97)
        .count()
}
