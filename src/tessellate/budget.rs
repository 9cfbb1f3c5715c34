//! The error budget (DESIGN.md §5, "The bound must hold for what is written"): the
//! f32 form both tessellators work from, the bound on the written vertices' error,
//! and the count pass in f64 that mirrors `shaders/count.wgsl` step for step.
//!
//! Both backends count from the same [`Prepared`] data with the same formulas, so
//! their levels and piece counts agree (up to the f32 rounding of the GPU's own
//! computation of them, which matters only when a segment lies within a few ulps
//! of a level boundary).

use glam::DVec3;

use super::adaptive::{self, Placement};
use super::{MAX_DEGREE, Segment, Subdivision, TessellationOptions};
use crate::curve::basis::{BEZIER_BASIS, PowerCubic};
use crate::error::{Error, Result};

/// Unit roundoff of f32, `u = 2^-24`: a rounding to nearest changes a value `x` by
/// at most `u·|x|`.
pub const UNIT_ROUNDOFF: f64 = 1.0 / (1u64 << 24) as f64;

/// Relative margin on every bound the GPU computes in f32 (its own rounding is a
/// few `u`, far below this).
pub(crate) const MARGIN: f64 = 1.0 + 1.0 / 1024.0;

/// Absolute slack for subnormal results a GPU may flush to zero (at most 2^-126
/// per operation, a few dozen operations per vertex).
pub const SLACK: f64 = 1.0 / (1u128 << 120) as f64;

/// The margin on the scaled tolerance and on the ratio (covers the f32 subtraction
/// and division on the GPU).
const RATIO_MARGIN: f64 = 1.0 / (1u64 << 20) as f64;

/// Parameters are written on a grid of `2^-24`: `t_k = round(k·2^24 / N) / 2^24`.
pub const PARAMETER_BITS: u32 = 24;

/// The largest coordinate accepted: a little below `f32::MAX`, so that sums of
/// convex combinations of coordinates, with their rounding, stay finite in f32.
pub const MAX_COORDINATE: f64 = (1u128 << 127) as f64 * (2.0 - 1.0 / 512.0);

/// A segment as both tessellators count it and the GPU evaluates it: a Bézier of
/// degree 1–7 (a Hermite segment is converted to its cubic Bézier form in f64)
/// whose control points are stored in f32 relative to an origin at the centre of
/// their bounding box, so that f32 keeps the precision of the segment's extent,
/// not of its position. The end points are kept as written (their f32 rounding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prepared {
    /// Polynomial degree (1–7).
    pub degree: usize,
    /// The f32 rounding of the centre of the control points' bounding box.
    pub origin: [f32; 3],
    /// `P0` rounded to f32: the first vertex.
    pub start: [f32; 3],
    /// `Pn` rounded to f32: the last vertex.
    pub end: [f32; 3],
    /// `Pi − origin` rounded to f32, `i = 0..=degree` (the rest zero).
    pub points: [[f32; 3]; MAX_DEGREE + 1],
}

/// Checks a segment (degree ≤ 7, finite, every coordinate within
/// [`MAX_COORDINATE`]) and puts it in the form the tessellators count from.
pub fn prepare(segment: &Segment) -> Result<Prepared> {
    segment.validate()?;
    match segment {
        Segment::Bezier(b) => prepare_points(b.control_points(), |i| format!("control point {i}")),
        Segment::Hermite(h) => prepare_points(&h.to_cubic_bezier(), |i| {
            format!(
                "Bézier control point {i} of the Hermite segment (p0, p0 + t0/3, p1 − t1/3, p1)"
            )
        }),
    }
}

/// [`prepare`] for the finite control points of a Bézier segment of degree
/// 1..=[`MAX_DEGREE`]; `what(i)` names point `i` in the error for one outside
/// [`MAX_COORDINATE`].
pub(crate) fn prepare_points(
    geometry: &[DVec3],
    what: impl Fn(usize) -> String,
) -> Result<Prepared> {
    let n = geometry.len();
    debug_assert!((2..=MAX_DEGREE + 1).contains(&n));
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for (i, g) in geometry.iter().enumerate() {
        if g.abs().max_element() > MAX_COORDINATE {
            return Err(Error::InvalidArgument(format!(
                "{} is outside the f32 range of the output (|coordinate| ≤ {MAX_COORDINATE:e})",
                what(i)
            )));
        }
        lo = lo.min(*g);
        hi = hi.max(*g);
    }
    let origin = (lo * 0.5 + hi * 0.5).as_vec3();
    let origin64 = origin.as_dvec3();
    let mut points = [[0.0f32; 3]; MAX_DEGREE + 1];
    for (p, g) in points.iter_mut().zip(geometry) {
        *p = (*g - origin64).as_vec3().to_array();
    }
    Ok(Prepared {
        degree: n - 1,
        origin: origin.to_array(),
        start: geometry[0].as_vec3().to_array(),
        end: geometry[n - 1].as_vec3().to_array(),
        points,
    })
}

/// The tolerance as the GPU sees it: the largest f32 not above `tolerance`.
pub fn tolerance_f32(tolerance: f64) -> f32 {
    let t = tolerance as f32;
    if t as f64 > tolerance {
        f32::from_bits(t.to_bits() - 1)
    } else {
        t
    }
}

/// The per-segment quantities of the count pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Exponent `e` of the scale `2^e` (the least power of two at or above the
    /// largest relative coordinate).
    pub exponent: i32,
    /// The bound on `max|Q''|`, in units of `2^e`.
    pub second_derivative: f64,
    /// The bound on the error of every written vertex (and, in exact mode, of the
    /// rounding of its parameter), absolute: a tolerance must exceed it.
    pub error: f64,
}

/// The count pass's bounds for one prepared segment (the f64 mirror of
/// `count.wgsl`). With `R` the largest `|Pi − origin|`, `D` the largest second
/// difference `|Pi − 2P(i+1) + P(i+2)|`, `n` the degree and `u = 2^-24`:
///
/// * `max|Q''| ≤ n(n−1)·(D + 16u·R)` (the 16u·R covers the f32 rounding of the
///   relative points and of the second differences on the GPU);
/// * every written vertex is within `(2n + 3)·u·R + 2u·|origin|` of the curve at
///   its written parameter: de Casteljau in f32 with `t` and `1 − t` exact
///   (γ_{2n}·R), the rounding of the relative points (u·R), and two roundings at
///   the absolute result's magnitude (2u·(|origin| + R)): one for `origin + q`,
///   one more because a shader compiler may fold the origin into the last de
///   Casteljau step (lavapipe evaluates `o + (s·a + t·b)` as `fma(s, a, o + t·b)`);
///   exact mode adds `n·u·R` for the parameter's rounding to the 2^-24 grid
///   (|Q'| ≤ 2nR, |δt| ≤ 2^-25); adaptive mode's parameters are on the grid, as
///   pow2's, and its piece check adds its own f32 error piece by piece
///   ([`adaptive`]'s module docs).
pub fn bound(p: &Prepared, subdivision: Subdivision) -> Bound {
    let n = p.degree;
    let pts = p.points.map(|q| DVec3::from_array(q.map(f64::from)));
    let pts = &pts[..=n];
    let m = pts.iter().fold(0.0f64, |m, q| m.max(q.abs().max_element()));
    let exponent = if m > 0.0 { frexp_exponent(m) } else { 0 };
    let scale = pow2(-exponent);
    let mut r = 0.0f64;
    let mut d = 0.0f64;
    for (i, v) in pts.iter().enumerate() {
        r = r.max((*v * scale).length());
        if i >= 2 {
            d = d.max(((pts[i - 2] - 2.0 * pts[i - 1] + *v) * scale).length());
        }
    }
    let u = UNIT_ROUNDOFF;
    let second_derivative = (n * n.saturating_sub(1)) as f64 * (d * MARGIN + 16.0 * u * r);
    // Adaptive mode's parameters are on the grid, as pow2's; its piece check
    // budgets its own f32 error per piece (src/tessellate/adaptive.rs).
    let parameter = if subdivision == Subdivision::Exact {
        n
    } else {
        0
    };
    let a = (2 * n + 3 + parameter) as f64;
    let origin = DVec3::from_array(p.origin.map(f64::from)).length();
    let error = a * u * r * MARGIN * pow2(exponent) + 2.0 * u * origin * MARGIN + SLACK;
    Bound {
        exponent,
        second_derivative,
        error,
    }
}

/// `2^e` exactly, from the exponent bits (`powi` is a library call; this is the
/// same value) for the normal range, `powi` outside it.
#[inline]
pub(crate) fn pow2(e: i32) -> f64 {
    if (-1022..=1023).contains(&e) {
        f64::from_bits(((e + 1023) as u64) << 52)
    } else {
        2f64.powi(e)
    }
}

/// The exponent `e` of `frexp`: `m = f·2^e`, `f ∈ [0.5, 1)`, for finite `m > 0`.
fn frexp_exponent(m: f64) -> i32 {
    let bits = m.to_bits();
    ((bits >> 52) & 0x7ff) as i32 - 1022
}

/// Why a segment cannot be counted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CountFailure {
    /// The tolerance is at or below the segment's f32 error bound.
    TooFine {
        /// The bound: the tolerance must exceed it.
        finest: f64,
    },
    /// More than `max_level` allows.
    Exceeded {
        /// The level it needs (pow2), or would need (exact), at least `max_level + 1`.
        needed: u32,
    },
}

/// The count pass for one segment, in f64 — the mirror of `count.wgsl`: the level
/// and vertex count that keep every chord of the written output within the
/// tolerance.
pub fn count(p: &Prepared, options: &TessellationOptions) -> Result<(u32, u32), CountFailure> {
    count_pieces(p, options).map(|c| (c.level, c.count))
}

/// What the count pass finds for one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counted {
    /// The pow2 level (in exact and adaptive mode, the level pow2 would have used).
    pub level: u32,
    /// Vertices: pieces + 1.
    pub count: u32,
    /// Adaptive mode's placement ([`Placement::UNIFORM`] in the other modes).
    pub placement: Placement,
}

/// [`count`] with adaptive mode's piece structure.
pub fn count_pieces(p: &Prepared, options: &TessellationOptions) -> Result<Counted, CountFailure> {
    let b = bound(p, options.subdivision);
    let tolerance = tolerance_f32(options.tolerance) as f64;
    // Also refuses a NaN bound.
    if b.error.is_nan() || tolerance <= b.error {
        return Err(CountFailure::TooFine { finest: b.error });
    }
    // In units of 2^e (as the GPU computes it). A scaled tolerance of 2^100 or
    // more is level 0 whatever the curve (the scaled bound on max|Q''| is below
    // 300), and is taken as such without computing the ratio.
    let scaled = tolerance * pow2(-b.exponent);
    let mut tau = 0.0;
    let ratio = if b.second_derivative > 0.0 && scaled < pow2(100) {
        tau = chord_tolerance(&b, tolerance);
        (0.125 * b.second_derivative) / tau * (1.0 + RATIO_MARGIN)
    } else {
        0.0
    };
    let level = super::level_for_ratio(ratio);
    let exceeded = || CountFailure::Exceeded {
        needed: level.max(options.max_level + 1),
    };
    let uniform = |count: u32| Counted {
        level,
        count,
        placement: Placement::UNIFORM,
    };
    match options.subdivision {
        Subdivision::Pow2 => {
            if level > options.max_level {
                return Err(exceeded());
            }
            Ok(uniform((1u32 << level) + 1))
        }
        Subdivision::Exact => match exact_pieces(ratio) {
            Some(pieces) if pieces <= 1u64 << options.max_level => Ok(uniform(pieces as u32 + 1)),
            _ => Err(exceeded()),
        },
        Subdivision::Adaptive => {
            let Some(pieces) = exact_pieces(ratio) else {
                return Err(exceeded());
            };
            let mut counted = uniform(pieces as u32 + 1);
            if adaptive::has_structure(p.degree)
                && (2..=adaptive::ADAPTIVE_PIECES).contains(&pieces)
            {
                let q = scaled_points(p, b.exponent);
                if let Some((placement, pieces)) = adaptive::structure(&q[..=p.degree], tau, pieces)
                {
                    counted.count = pieces + 1;
                    counted.placement = placement;
                }
            }
            if u64::from(counted.count - 1) > 1u64 << options.max_level {
                return Err(exceeded());
            }
            Ok(counted)
        }
    }
}

/// τ, the tolerance left to the chords in units of `2^e`: the f32 tolerance less
/// the bound on the written vertices' error, with the margin for the GPU's f32
/// subtraction.
pub(crate) fn chord_tolerance(b: &Bound, tolerance: f64) -> f64 {
    let scale = pow2(-b.exponent);
    (tolerance * scale - b.error * scale) * (1.0 - RATIO_MARGIN)
}

/// The prepared control points in units of `2^exponent` (exact: powers of two).
pub(crate) fn scaled_points(p: &Prepared, exponent: i32) -> [DVec3; MAX_DEGREE + 1] {
    let scale = pow2(-exponent);
    p.points
        .map(|v| DVec3::from_array(v.map(f64::from)) * scale)
}

/// Whether `pieces` uniform pieces keep the chord term within bound for `ratio`
/// when the parameters are rounded to the 2^-24 grid: a piece is then at most
/// `1/N + 2^-24` long, so `N² ≥ ratio·(1 + N·2^-24)²` is needed.
pub fn exact_fits(pieces: u64, ratio: f64) -> bool {
    let n = pieces as f64;
    let stretch = 1.0 + n / (1u64 << PARAMETER_BITS) as f64;
    n * n >= ratio * stretch * stretch
}

/// The least `N ≥ 1` with [`exact_fits`], or `None` when none up to 2^24 does.
pub fn exact_pieces(ratio: f64) -> Option<u64> {
    if ratio.is_nan() || ratio <= 0.0 {
        return Some(1);
    }
    let limit = 1u64 << PARAMETER_BITS;
    let s = ratio.sqrt();
    let shrink = 1.0 - s / limit as f64;
    if shrink.is_nan() || shrink <= 0.0 {
        return None;
    }
    let mut n = (s / shrink).ceil().clamp(1.0, (limit + 1) as f64) as u64;
    while n > 1 && exact_fits(n - 1, ratio) {
        n -= 1;
    }
    while !exact_fits(n, ratio) {
        n += 1;
        if n > limit {
            return None;
        }
    }
    Some(n)
}

/// The bound on the f32 error of `segment`'s written vertices in `subdivision` mode
/// ([`bound`]): a tolerance is kept (given enough levels) when its f32 value, rounded
/// down, exceeds this; otherwise it is an [`Error::ToleranceTooFine`].
pub fn finest_tolerance(segment: &Segment, subdivision: Subdivision) -> Result<f64> {
    Ok(bound(&prepare(segment)?, subdivision).error)
}

/// The written parameter of vertex `k` of `pieces`: `k/pieces` rounded to the
/// nearest multiple of 2^-24 (halves up), so that `t` and `1 − t` are exact in f32.
/// The same integer arithmetic as the GPU's.
pub fn parameter(k: u32, pieces: u32) -> f32 {
    adaptive::uniform_parameter(k, pieces) as f32 / (1u32 << PARAMETER_BITS) as f32
}

/// A segment ready for evaluation in f64 at many parameters: a Hermite segment or
/// a cubic Bézier in its power form `G·M` (computed once, evaluated by Horner's
/// rule), other Bézier degrees by de Casteljau's recurrence (whose power
/// coefficients would grow as `2^n`).
enum Evaluator<'a> {
    Power(PowerCubic),
    DeCasteljau(&'a crate::curve::Bezier),
}

impl<'a> Evaluator<'a> {
    fn new(segment: &'a Segment) -> Self {
        match segment {
            Segment::Hermite(h) => Evaluator::Power(h.power_form()),
            Segment::Bezier(b) => match *b.control_points() {
                [p0, p1, p2, p3] => {
                    Evaluator::Power(PowerCubic::from_geometry([p0, p1, p2, p3], BEZIER_BASIS))
                }
                _ => Evaluator::DeCasteljau(b),
            },
        }
    }

    #[inline]
    fn eval(&self, t: f64) -> DVec3 {
        match self {
            Evaluator::Power(p) => p.eval(t),
            Evaluator::DeCasteljau(b) => b.eval_de_casteljau(t),
        }
    }
}

/// Emit for one segment on the CPU into `out` (its `count` vertices): the f64
/// curve at the written parameters, rounded to f32 once; the end points rounded to
/// f32. `placement` is adaptive mode's ([`Placement::UNIFORM`]: uniform pieces).
pub(crate) fn emit_cpu(segment: &Segment, placement: &Placement, out: &mut [[f32; 4]]) {
    let pieces = out.len() as u64 - 1;
    let (start, end) = segment.end_points();
    let [x, y, z] = start.as_vec3().to_array();
    out[0] = [x, y, z, 0.0];
    let [x, y, z] = end.as_vec3().to_array();
    out[pieces as usize] = [x, y, z, 1.0];
    if pieces < 2 {
        return;
    }
    let curve = Evaluator::new(segment);
    let one = 1u64 << PARAMETER_BITS;
    let scale = 1.0 / one as f32;
    if !placement.is_uniform() {
        let mut k = 0;
        placement.for_each_parameter(pieces as u32, |fixed| {
            if k > 0 && k < pieces as usize {
                let t = fixed as f32 * scale;
                let p = curve.eval(t as f64);
                out[k] = [p.x as f32, p.y as f32, p.z as f32, t];
            }
            k += 1;
        });
        return;
    }
    // k·2^24 / pieces stepped in integers (quotient and remainder), as the GPU's
    // emit does; the same values as `parameter`.
    let n = pieces;
    let (step_q, step_r) = (one / n, one % n);
    let (mut q, mut r) = (step_q, step_r);
    for v in &mut out[1..pieces as usize] {
        let fixed = q + u64::from(2 * r >= n);
        let t = fixed as f32 * scale;
        let p = curve.eval(t as f64);
        *v = [p.x as f32, p.y as f32, p.z as f32, t];
        q += step_q;
        r += step_r;
        if r >= n {
            r -= n;
            q += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::Curve;
    use crate::{Bezier, Hermite};

    #[test]
    fn parameters_are_exact_on_the_grid_and_rounded_to_nearest() {
        assert_eq!(parameter(0, 7), 0.0);
        assert_eq!(parameter(7, 7), 1.0);
        assert_eq!(parameter(3, 8), 0.375);
        for pieces in [3u32, 7, 1000, 65_537, 1 << 24] {
            for k in [1, pieces / 3, pieces / 2, pieces - 1] {
                let t = parameter(k, pieces) as f64;
                let exact = k as f64 / pieces as f64;
                assert!(
                    (t - exact).abs() <= 0.5 / (1u64 << 24) as f64,
                    "{k}/{pieces}"
                );
                // 1 − t is exact in f32.
                assert_eq!((1.0 - t) as f32 as f64, 1.0 - t);
            }
        }
    }

    #[test]
    fn tolerance_rounds_down() {
        for t in [0.1, 0.25, 1e-3, 3.0e38, 1.2e-38] {
            let f = tolerance_f32(t);
            assert!(f as f64 <= t && f.is_finite());
            assert!(f32::from_bits(f.to_bits() + 1) as f64 > t);
        }
    }

    #[test]
    fn prepared_points_are_relative_to_the_box_centre() {
        let b = Bezier::from_2d(&[[1e5, 1e5], [1e5 + 2.0, 1e5 + 4.0], [1e5 + 4.0, 1e5]]).unwrap();
        let p = prepare(&b.into()).unwrap();
        assert_eq!(p.origin, [1e5 + 2.0, 1e5 + 2.0, 0.0]);
        assert_eq!(p.points[0], [-2.0, -2.0, 0.0]);
        assert_eq!(p.points[1], [0.0, 2.0, 0.0]);
        assert_eq!(p.start, [1e5, 1e5, 0.0]);
        assert_eq!(p.end, [1e5 + 4.0, 1e5, 0.0]);
        // Hermite: the cubic Bézier form.
        let h = Hermite::new(
            DVec3::ZERO,
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::X * 3.0,
            DVec3::Y * 3.0,
        );
        let p = prepare(&h.into()).unwrap();
        assert_eq!(p.degree, 3);
        assert_eq!(p.origin, [1.5, -0.5, 0.0]);
        assert_eq!(p.points[1], [-0.5, 0.5, 0.0]);
        assert_eq!(p.points[2], [1.5, -0.5, 0.0]);
        let huge = Bezier::from_2d(&[[0.0, 0.0], [3.4e38, 0.0]]).unwrap();
        assert!(matches!(
            prepare(&huge.into()),
            Err(Error::InvalidArgument(_))
        ));
    }

    #[test]
    fn the_bound_is_the_wang_bound_for_cubics_and_scale_invariant() {
        let pts = [[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]];
        let b = Bezier::from_2d(&pts).unwrap();
        let exact = b.max_second_derivative();
        let p = prepare(&b.clone().into()).unwrap();
        let bd = bound(&p, Subdivision::Pow2);
        let m2 = bd.second_derivative * 2f64.powi(bd.exponent);
        assert!(m2 >= exact && m2 <= exact * (1.0 + 2e-3), "{m2} vs {exact}");
        let opts = TessellationOptions::new(0.25).unwrap();
        assert_eq!(count(&p, &opts), Ok((5, 33)));
        // Scaled by powers of two (the tolerance too), the same level.
        for k in [-100i32, -40, -1, 1, 40, 100, 120] {
            let s = 2f64.powi(k);
            let scaled: Vec<[f64; 2]> = pts.iter().map(|q| [q[0] * s, q[1] * s]).collect();
            let p = prepare(&Bezier::from_2d(&scaled).unwrap().into()).unwrap();
            let opts = TessellationOptions::new(0.25 * s).unwrap();
            assert_eq!(count(&p, &opts), Ok((5, 33)), "scale 2^{k}");
        }
    }

    #[test]
    fn too_fine_and_exceeded_are_told_apart() {
        // f32 spacing at 1e7 is 1: no tolerance of 0.25 can be kept there.
        let far =
            Bezier::from_2d(&[[1e7, 1e7], [1e7 + 50.0, 1e7 + 100.0], [1e7 + 100.0, 1e7]]).unwrap();
        let p = prepare(&far.into()).unwrap();
        let opts = TessellationOptions::new(0.25).unwrap();
        match count(&p, &opts) {
            Err(CountFailure::TooFine { finest }) => assert!(finest > 1.0 && finest < 2.0),
            other => panic!("{other:?}"),
        }
        let near = Bezier::from_2d(&[[0.0, 0.0], [50.0, 1e6], [100.0, 0.0]]).unwrap();
        let p = prepare(&near.into()).unwrap();
        let opts = TessellationOptions::new(1.0)
            .unwrap()
            .with_max_level(4)
            .unwrap();
        assert!(matches!(count(&p, &opts), Err(CountFailure::Exceeded { needed }) if needed > 4));
    }

    #[test]
    fn exact_pieces_is_the_least_that_fits() {
        for ratio in [0.0, 0.5, 1.0, 1.0001, 2.0, 99.9, 1e4, 1e8, 2.5e13] {
            let n = exact_pieces(ratio).unwrap();
            assert!(exact_fits(n, ratio));
            assert!(n == 1 || !exact_fits(n - 1, ratio));
        }
        assert_eq!(exact_pieces(3e14), None);
    }

    #[test]
    fn cpu_emit_writes_the_end_points_as_prepared() {
        let s: Segment = Bezier::from_2d(&[[0.1, 0.2], [1.0, 5.0], [7.3, 0.7]])
            .unwrap()
            .into();
        let mut out = vec![[f32::NAN; 4]; 5];
        emit_cpu(&s, &Placement::UNIFORM, &mut out);
        assert_eq!(out[0], [0.1, 0.2, 0.0, 0.0]);
        assert_eq!(out[4], [7.3, 0.7, 0.0, 1.0]);
        assert_eq!(out[2][3], 0.5);
    }
}
