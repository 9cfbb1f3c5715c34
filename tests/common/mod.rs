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
            assert!(
                fixed == fixed.round() && (fixed - want).abs() <= 0.5 + 1e-9,
                "segment {i} vertex {k}: t = {t} is not k/N rounded to the 2^-24 grid"
            );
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
        if g.level != c.level || g.count != c.count {
            let boundary = match options.subdivision {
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
    assert_vertices(segments, gpu, true);
    assert_vertices(segments, cpu, false);
    ties
}

/// A Bézier from 2D points (tests' shorthand).
pub fn bezier(points: &[[f64; 2]]) -> Segment {
    Bezier::from_2d(points).unwrap().into()
}
