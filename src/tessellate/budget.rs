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
use crate::curve::basis::PowerCubic;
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
    // Nearly every segment is a Bézier of degree ≤ 7 with every coordinate within
    // MAX_COORDINATE (< f32::MAX; NaN fails the test): one pass over its points
    // then implies `validate`'s checks (finite, finite in f32) and
    // `prepare_points`' range check, which run only for the rest, for its error.
    if let Segment::Bezier(b) = segment {
        let g = b.control_points();
        if g.len() <= MAX_DEGREE + 1 && g.iter().all(|p| in_range(*p)) {
            return Ok(prepare_in_range(g));
        }
    }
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
    debug_assert!((2..=MAX_DEGREE + 1).contains(&geometry.len()));
    for (i, g) in geometry.iter().enumerate() {
        if g.abs().max_element() > MAX_COORDINATE {
            return Err(Error::OutOfRange { what: what(i) });
        }
    }
    Ok(prepare_in_range(geometry))
}

/// Whether every coordinate of `p` is within [`MAX_COORDINATE`] (false for NaN).
#[inline(always)]
fn in_range(p: DVec3) -> bool {
    p.x.abs() <= MAX_COORDINATE && p.y.abs() <= MAX_COORDINATE && p.z.abs() <= MAX_COORDINATE
}

/// [`prepare_points`] for points already checked: 2 to `MAX_DEGREE + 1` of them,
/// every coordinate within [`MAX_COORDINATE`].
#[inline]
fn prepare_in_range(geometry: &[DVec3]) -> Prepared {
    let n = geometry.len();
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for g in geometry {
        lo = lo.min(*g);
        hi = hi.max(*g);
    }
    let origin = (lo * 0.5 + hi * 0.5).as_vec3();
    let origin64 = origin.as_dvec3();
    let mut points = [[0.0f32; 3]; MAX_DEGREE + 1];
    for (p, g) in points.iter_mut().zip(geometry) {
        *p = (*g - origin64).as_vec3().to_array();
    }
    Prepared {
        degree: n - 1,
        origin: origin.to_array(),
        start: geometry[0].as_vec3().to_array(),
        end: geometry[n - 1].as_vec3().to_array(),
        points,
    }
}

/// A cubic Bézier segment in the plane z = +0, prepared: [`Prepared`]'s x and y
/// (its z are all +0, its degree 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PlanarCubic {
    pub origin: [f32; 2],
    pub start: [f32; 2],
    pub end: [f32; 2],
    pub points: [[f32; 2]; 4],
}

/// [`prepare`] of a cubic Bézier segment whose every z is +0 (its bits) and
/// every coordinate within [`MAX_COORDINATE`], in two dimensions: the same
/// values as [`prepare_in_range`]'s x and y (the same operations in the same
/// order), its z all +0 (the box's z is [+0, +0], its centre +0, every
/// difference +0). `None` for any other segment, which [`prepare`] takes. The
/// packing's common case (2D input: SVG, fonts), without [`Prepared`]'s eight
/// slots in three dimensions.
#[inline(always)]
pub(crate) fn prepare_planar_cubic(segment: &Segment) -> Option<PlanarCubic> {
    let Segment::Bezier(b) = segment else {
        return None;
    };
    prepare_planar_cubic_points(b.control_points().try_into().ok()?)
}

/// [`prepare_planar_cubic`] of a cubic Bézier segment's control points `g`.
#[inline(always)]
pub(crate) fn prepare_planar_cubic_points(g: &[DVec3; 4]) -> Option<PlanarCubic> {
    // (Bitwise and, no short circuit: one branch for the four points.)
    let fits = |p: &DVec3| {
        (p.z.to_bits() == 0) & (p.x.abs() <= MAX_COORDINATE) & (p.y.abs() <= MAX_COORDINATE)
    };
    if !(fits(&g[0]) & fits(&g[1]) & fits(&g[2]) & fits(&g[3])) {
        return None;
    }
    // glam's `min` and `max`, as prepare_in_range takes them.
    let min = |a: f64, b: f64| if a < b { a } else { b };
    let max = |a: f64, b: f64| if a > b { a } else { b };
    let (mut lx, mut ly) = (f64::INFINITY, f64::INFINITY);
    let (mut hx, mut hy) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in g {
        (lx, ly) = (min(lx, p.x), min(ly, p.y));
        (hx, hy) = (max(hx, p.x), max(hy, p.y));
    }
    let origin = [(lx * 0.5 + hx * 0.5) as f32, (ly * 0.5 + hy * 0.5) as f32];
    let (ox, oy) = (f64::from(origin[0]), f64::from(origin[1]));
    Some(PlanarCubic {
        origin,
        start: [g[0].x as f32, g[0].y as f32],
        end: [g[3].x as f32, g[3].y as f32],
        points: g.map(|p| [(p.x - ox) as f32, (p.y - oy) as f32]),
    })
}

/// Where a prepared segment's written end point is not its curve's end, as the
/// count checks a batch in the caller's buffers
/// ([`GpuBatch::from_buffers`](crate::tessellate::gpu::GpuBatch::from_buffers),
/// whose `start` and `end` nothing else vouches for): the end (`"start"` or
/// `"end"`), the index of its control point `q` (0 or the degree), its written
/// value and the curve's end `origin + q` in f64.
///
/// Each coordinate of a written end `v` must lie within `u·(2|oᵢ| + 3|qᵢ|) + 2^-122`
/// of `oᵢ + qᵢ`. Then `|v − (o + q)| ≤ 2u·|o| + 3u·R + 2^-120`, within the error
/// [`bound`] budgets for every written vertex, `(2n + 3)·u·R + 2u·|o|` and
/// [`SLACK`] (the end points are written, not evaluated, so none of it is
/// otherwise spent on them). What [`prepare`] writes passes with room: `P0`
/// rounded is within `u·|P0|` of `P0`, and `P0` within `u·|q|` of `o + q` (the
/// relative point rounded from the exact difference), together at most
/// `u·(|oᵢ| + 2|qᵢ|)` and a little: two thirds of the allowance at most (0.62
/// measured, the unit test).
///
/// The GPU's check (`written_at` in shaders/count.wgsl) refuses what lies above
/// `(1 − 2^-12)` of the first term plus `2^-122`, from `v − (o + q)` computed
/// within `2u` of itself (an error-free sum, each step kept from reassociation),
/// and an `o + q` that overflows f32; this one, in f64, what lies above `(1 −
/// 2^-10)` of it plus `2^-123`, and the same overflow: so everything the GPU
/// refuses for its ends is named here (and an end between the two thresholds,
/// which the GPU passes, is named in place of a refusal for the tolerance).
pub(crate) fn misplaced_end(p: &Prepared) -> Option<(&'static str, usize, [f32; 3], [f64; 3])> {
    let o = p.origin;
    [("start", 0, p.start), ("end", p.degree, p.end)]
        .into_iter()
        .find_map(|(what, k, v)| {
            let q = p.points[k];
            let exact: [f64; 3] = std::array::from_fn(|i| f64::from(o[i]) + f64::from(q[i]));
            let off = (0..3).any(|i| {
                let first =
                    UNIT_ROUNDOFF * (2.0 * f64::from(o[i]).abs() + 3.0 * f64::from(q[i]).abs());
                let allowed = first * (1.0 - 1.0 / 1024.0) + pow2(-123);
                (f64::from(v[i]) - exact[i]).abs() > allowed || (o[i] + q[i]).is_infinite()
            });
            off.then_some((what, k, v, exact))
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
    let origin = DVec3::from_array(p.origin.map(f64::from)).length();
    bound_of(n, subdivision, exponent, r, d, origin)
}

/// [`bound`] from its measures: `R` and `D` in units of `2^exponent`, and
/// `|origin|` (the fused cubic count computes them its own way, to the same
/// values, and shares these formulas).
#[inline]
fn bound_of(
    n: usize,
    subdivision: Subdivision,
    exponent: i32,
    r: f64,
    d: f64,
    origin: f64,
) -> Bound {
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
        pow2_far(e)
    }
}

/// [`pow2`] outside the normal range, out of line: inlined, `powi` (an
/// intrinsic the compiler may compute ahead of the branch) ran for every call of
/// the fused cubic count, about a twentieth of its time.
#[cold]
#[inline(never)]
fn pow2_far(e: i32) -> f64 {
    2f64.powi(e)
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
        /// The least `max_level` that allows it, at least `max_level + 1`: its
        /// level in pow2 mode; in exact and adaptive mode the least `L` with
        /// `2^L` at or above its pieces ([`pieces_level`]), or `LEVEL_LIMIT + 1`
        /// past `2^LEVEL_LIMIT` pieces. Above `LEVEL_LIMIT`, no `max_level`
        /// allows it.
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
    /// The pow2 level for this mode's bound ([`SegmentRange::level`](crate::SegmentRange::level)).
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
    let Some(chord) = chord_ratio(&b, tolerance) else {
        return Err(CountFailure::TooFine { finest: b.error });
    };
    let ratio = chord.value();
    // (τ for adaptive mode's placement; its 1 where the ratio is 0 is never
    // used: one piece, the uniform count.)
    let tau = chord.1;
    let level = super::level_for_ratio(ratio);
    // The level it needs: pow2's, or that of the pieces exact or adaptive mode
    // gives it; past 2^24 pieces (exact_pieces' None) none allows it: one over
    // the highest.
    let exceeded = |pieces: Option<u64>| CountFailure::Exceeded {
        needed: pieces
            .map_or(super::LEVEL_LIMIT + 1, pieces_level)
            .max(options.max_level + 1),
    };
    let uniform = |count: u32| Counted {
        level,
        count,
        placement: Placement::UNIFORM,
    };
    match options.subdivision {
        Subdivision::Pow2 => {
            if level > options.max_level {
                return Err(CountFailure::Exceeded {
                    needed: level.max(options.max_level + 1),
                });
            }
            Ok(uniform((1u32 << level) + 1))
        }
        Subdivision::Exact => match exact_pieces(ratio) {
            Some(pieces) if pieces <= 1u64 << options.max_level => Ok(uniform(pieces as u32 + 1)),
            pieces => Err(exceeded(pieces)),
        },
        Subdivision::Adaptive => {
            let Some(pieces) = exact_pieces(ratio) else {
                return Err(exceeded(None));
            };
            let mut counted = uniform(pieces as u32 + 1);
            if adaptive::has_structure(p.degree) && pieces >= 2 {
                let q = scaled_points(p, b.exponent);
                // (A placement has fewer pieces than the uniform count and at most
                // ADAPTIVE_PIECES.)
                let fewer = pieces.min(adaptive::ADAPTIVE_PIECES + 1);
                if let Some((placement, pieces)) = adaptive::structure(&q[..=p.degree], tau, fewer)
                {
                    counted.count = pieces + 1;
                    counted.placement = placement;
                }
            }
            let pieces = u64::from(counted.count - 1);
            if pieces > 1u64 << options.max_level {
                return Err(exceeded(Some(pieces)));
            }
            Ok(counted)
        }
    }
}

/// The least `L` with `2^L ≥ pieces` (0 for one piece): the `max_level` that
/// exact and adaptive mode need for a segment of that many pieces.
pub fn pieces_level(pieces: u64) -> u32 {
    pieces.max(1).next_power_of_two().trailing_zeros()
}

/// The count of a cubic in pow2 or exact mode without the general path's
/// generality: [`prepare`], [`bound`] and [`count_pieces`] fused for four control
/// points, with the same operations in the same order, so the same level and count
/// bit for bit. What it does not decide (adaptive mode, a point out of range or not
/// finite, a refusal) is left to the general path: `None`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CubicCount {
    /// The tolerance as the GPU sees it ([`tolerance_f32`]), in f64.
    tolerance: f64,
    /// Pow2 or exact.
    subdivision: Subdivision,
    max_level: u32,
}

/// Segments per block of [`CubicCount::block_of`].
pub(crate) const BLOCK: usize = 16;

/// The count's ratio `max|Q''|/(8τ)` before its division: `(max|Q''|/8, τ)` in
/// units of `2^e`, the margin not yet applied.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ratio(pub(crate) f64, pub(crate) f64);

impl Ratio {
    /// The ratio, its margin applied (`0 / 1`: 0).
    #[inline]
    pub(crate) fn value(self) -> f64 {
        self.0 / self.1 * (1.0 + RATIO_MARGIN)
    }
}

impl CubicCount {
    /// The fast count for `options`, or `None` in adaptive mode.
    pub(crate) fn new(options: &TessellationOptions) -> Option<Self> {
        (options.subdivision != Subdivision::Adaptive).then(|| CubicCount {
            tolerance: tolerance_f32(options.tolerance) as f64,
            subdivision: options.subdivision,
            max_level: options.max_level,
        })
    }

    /// [`CubicCount::ratio`] for a segment: a Bézier of degree 3, or a Hermite
    /// segment (counted in its Bézier form).
    #[inline]
    pub(crate) fn segment_ratio(&self, segment: &Segment) -> Option<Ratio> {
        match segment {
            Segment::Bezier(b) => match *b.control_points() {
                [p0, p1, p2, p3] => self.ratio([p0, p1, p2, p3]),
                _ => None,
            },
            // `prepare` validates the Hermite form's own values first (a tangent
            // beyond f32's range is refused even where its Bézier form is within
            // it), as here; then the Bézier form takes the range check below.
            Segment::Hermite(h) => {
                segment.validate().ok()?;
                self.ratio(h.to_cubic_bezier())
            }
        }
    }

    /// The ratio `max|Q''|/(8τ)` of the count (with its margin) for the four
    /// Bézier control points, if this path decides them.
    #[inline(always)]
    pub(crate) fn ratio(&self, g: [DVec3; 4]) -> Option<Ratio> {
        // In the plane z = 0 the z terms are all zeros: a box of zero depth, a
        // zero coordinate after the centre is taken away, zero squares added to
        // non-negative sums, none larger than a maximum. So x and y alone give the
        // same bits, with a third less of the work.
        if g.iter().all(|p| p.z == 0.0) {
            self.ratio_in(g.map(|p| [p.x, p.y]))
        } else {
            self.ratio_in(g.map(|p| p.to_array()))
        }
    }

    /// [`CubicCount::ratio`] in `D` coordinates.
    #[inline(always)]
    fn ratio_in<const D: usize>(&self, g: [[f64; D]; 4]) -> Option<Ratio> {
        // prepare_points: the range check (NaN fails it), the box, its centre.
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for p in &g {
            let mut within = true;
            for c in p {
                within &= c.abs() <= MAX_COORDINATE;
            }
            if !within {
                return None;
            }
            // (f64's min and max; glam's, which the general path takes, agree
            // with them here but for the sign of a zero, which nothing below sees:
            // it is taken away from a zero and then only squared or made absolute.)
            for i in 0..D {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let origin: [f32; D] = std::array::from_fn(|i| (lo[i] * 0.5 + hi[i] * 0.5) as f32);
        let pts: [[f64; D]; 4] =
            g.map(|p| std::array::from_fn(|i| (p[i] - f64::from(origin[i])) as f32 as f64));
        // (Maxima without f64::max, which compiles to branches on which value is
        // larger that random curves mispredict; for the finite values here, none
        // a negative zero, the same maxima.)
        let max = |a: f64, b: f64| if a > b { a } else { b };
        let m = pts.iter().fold(0.0f64, |m, q| {
            let rest = q[1..].iter().fold(0.0f64, |r, c| max(r, c.abs()));
            max(max(m, q[0].abs()), rest)
        });
        let exponent = if m > 0.0 { frexp_exponent(m) } else { 0 };
        let scale = pow2(-exponent);
        // Squared lengths summed from the first coordinate on, as glam's are.
        let length_squared = |v: [f64; D]| v[1..].iter().fold(v[0] * v[0], |s, c| s + c * c);
        let mut r2 = 0.0f64;
        for v in &pts {
            r2 = max(r2, length_squared(*v));
        }
        let mut d2 = 0.0f64;
        for i in 2..4 {
            let second = std::array::from_fn(|c| pts[i - 2][c] - 2.0 * pts[i - 1][c] + pts[i][c]);
            d2 = max(d2, length_squared(second));
        }
        let (r, d) = (r2.sqrt() * scale, d2.sqrt() * scale);
        // bound's and count_pieces' own formulas from here.
        let origin = length_squared(origin.map(f64::from)).sqrt();
        let b = bound_of(3, self.subdivision, exponent, r, d, origin);
        chord_ratio(&b, self.tolerance)
    }

    /// The (level, vertex count) from the ratio, its root and the exact count's
    /// estimate.
    #[inline]
    fn finish(&self, ratio: f64, s: f64, estimate: f64) -> Option<(u32, u32)> {
        let level = super::level_for_ratio(ratio);
        if self.subdivision == Subdivision::Exact {
            let pieces = exact_pieces_from(ratio, s, estimate)?;
            (pieces <= 1u64 << self.max_level).then_some((level, pieces as u32 + 1))
        } else {
            (level <= self.max_level).then(|| (level, (1u32 << level) + 1))
        }
    }

    /// The (level, vertex count) of each segment of a block of at most [`BLOCK`]
    /// that this path decides, `None` for the rest: `counts[j]` for `segments[j]`.
    #[cfg(test)]
    pub(crate) fn block(&self, segments: &[Segment], counts: &mut [Option<(u32, u32)>; BLOCK]) {
        self.block_of(segments.len(), |j| self.segment_ratio(&segments[j]), counts);
    }

    /// The counts of `CubicCount::block` (the tests' form) for `len` (at most
    /// [`BLOCK`]) segments whose ratios `ratio(j)` gives ([`CubicCount::ratio`]).
    /// In stages over the block (the ratios, their divisions, roots, estimates,
    /// then the counts): short loops of independent iterations, which the
    /// processor overlaps, where one segment at a time is a chain of two
    /// divisions and two roots that it waits on.
    #[inline]
    pub(crate) fn block_of(
        &self,
        len: usize,
        ratio: impl Fn(usize) -> Option<Ratio>,
        counts: &mut [Option<(u32, u32)>; BLOCK],
    ) {
        debug_assert!(len <= BLOCK);
        let mut numerator = [0.0; BLOCK];
        let mut denominator = [f64::NAN; BLOCK];
        for (j, (n, d)) in numerator
            .iter_mut()
            .zip(&mut denominator)
            .enumerate()
            .take(len)
        {
            (*n, *d) = match ratio(j) {
                Some(Ratio(n, d)) => (n, d),
                None => (0.0, f64::NAN),
            };
        }
        let mut ratio = [0.0; BLOCK];
        for ((r, n), d) in ratio.iter_mut().zip(&numerator).zip(&denominator) {
            *r = Ratio(*n, *d).value();
        }
        let root = ratio.map(f64::sqrt);
        let estimate = root.map(exact_estimate);
        for (j, c) in counts.iter_mut().enumerate().take(len) {
            *c = if denominator[j].is_nan() {
                None
            } else {
                self.finish(ratio[j], root[j], estimate[j])
            };
        }
    }
}

/// The count's ratio `max|Q''|/(8τ)` for bound `b` at the f32 `tolerance`, as
/// [`Ratio`], or `None` where the tolerance is at or below the bound's error
/// (also a NaN bound): the segment is refused.
#[inline]
pub(crate) fn chord_ratio(b: &Bound, tolerance: f64) -> Option<Ratio> {
    if b.error.is_nan() || tolerance <= b.error {
        return None;
    }
    // In units of 2^e (as the GPU computes it). A scaled tolerance of 2^100 or
    // more is level 0 whatever the curve (the scaled bound on max|Q''| is below
    // 300), and is taken as such without computing the ratio.
    let scaled = tolerance * pow2(-b.exponent);
    Some(if b.second_derivative > 0.0 && scaled < pow2(100) {
        Ratio(0.125 * b.second_derivative, chord_tolerance(b, tolerance))
    } else {
        Ratio(0.0, 1.0)
    })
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
    // Through i64, whose conversion is one instruction (u64's is several); the
    // same value for every count here (at most 2^24 + 1).
    let n = if pieces <= i64::MAX as u64 {
        pieces as i64 as f64
    } else {
        pieces as f64
    };
    let stretch = 1.0 + n / (1u64 << PARAMETER_BITS) as f64;
    n * n >= ratio * stretch * stretch
}

/// The least `N ≥ 1` with [`exact_fits`], or `None` when none up to 2^24 does.
pub fn exact_pieces(ratio: f64) -> Option<u64> {
    let s = ratio.sqrt();
    exact_pieces_from(ratio, s, exact_estimate(s))
}

/// The start of [`exact_pieces`]' search from `s = sqrt(ratio)`: the N with
/// `N = s·(1 + N·2^-24)`, where the chord term just fits.
#[inline]
fn exact_estimate(s: f64) -> f64 {
    s / (1.0 - s / (1u64 << PARAMETER_BITS) as f64)
}

/// [`exact_pieces`] from `s = sqrt(ratio)` and `x = exact_estimate(s)`, computed
/// apart (the fused count computes them for a block at a time).
#[inline]
fn exact_pieces_from(ratio: f64, s: f64, x: f64) -> Option<u64> {
    if ratio.is_nan() || ratio <= 0.0 {
        return Some(1);
    }
    let limit = 1u64 << PARAMETER_BITS;
    let shrink = 1.0 - s / limit as f64;
    if shrink.is_nan() || shrink <= 0.0 {
        return None;
    }
    // ceil(x).clamp(1, limit + 1) for the finite x ≥ 0 here, without a library
    // call: x is clamped first (its ceiling is then at most limit + 1 too), and
    // below 2^52 the truncation is exact.
    let x = x.min((limit + 1) as f64);
    let truncated = x as i64;
    let mut n = (truncated + i64::from((truncated as f64) < x)).max(1) as u64;
    // Nearly always the estimate is the least count that fits: taken without
    // the searches (which the compiler unrolls into sixteen candidates each).
    if !(n > 1 && exact_fits(n - 1, ratio)) && exact_fits(n, ratio) {
        return Some(n);
    }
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

/// The finest tolerance that `segment` keeps within `max_level` in `subdivision`
/// mode — it and every coarser one — to within a relative 2^-20 above it. Near
/// [`finest_tolerance`] (the f32 bound alone) the pieces grow without limit, so a
/// `max_level` stops short of it. In adaptive mode this is the tolerance for its
/// uniform count (the pieces it takes without a placement, never fewer than a
/// placement's): a placement may keep a finer one, but not every coarser one too.
/// Errors: an invalid segment; `max_level` above
/// [`LEVEL_LIMIT`](super::LEVEL_LIMIT); [`Error::LevelExceeded`] where no finite
/// tolerance does (never, for a valid segment, at max_level 0 or more: one piece
/// keeps some tolerance).
pub fn finest_tolerance_within(
    segment: &Segment,
    subdivision: Subdivision,
    max_level: u32,
) -> Result<f64> {
    if max_level > super::LEVEL_LIMIT {
        return Err(Error::InvalidArgument(format!(
            "max_level must be at most {}, got {max_level}",
            super::LEVEL_LIMIT
        )));
    }
    let p = prepare(segment)?;
    let b = bound(&p, subdivision);
    // The count's decision at `tolerance` (count_pieces' uniform counts), which
    // the tolerance's growth only makes smaller.
    let keeps = |tolerance: f64| {
        let Some(chord) = chord_ratio(&b, tolerance_f32(tolerance) as f64) else {
            return false;
        };
        match subdivision {
            Subdivision::Pow2 => super::level_for_ratio(chord.value()) <= max_level,
            _ => exact_pieces(chord.value()).is_some_and(|n| n <= 1u64 << max_level),
        }
    };
    let (mut lo, mut hi) = (b.error, (2.0 * b.error).max(f64::from(f32::MIN_POSITIVE)));
    while !keeps(hi) {
        lo = hi;
        hi *= 2.0;
        if hi > f64::from(f32::MAX) {
            return Err(Error::LevelExceeded {
                segment: 0,
                needed: super::LEVEL_LIMIT + 1,
                max_level,
            });
        }
    }
    while hi > lo * (1.0 + 1.0 / f64::from(1u32 << 20)) {
        let mid = 0.5 * (lo + hi);
        if keeps(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

/// The written parameter of vertex `k` of `pieces`: `k/pieces` rounded to the
/// nearest multiple of 2^-24 (halves up), so that `t` and `1 − t` are exact in f32.
/// The same integer arithmetic as the GPU's.
pub fn parameter(k: u32, pieces: u32) -> f32 {
    adaptive::uniform_parameter(k, pieces) as f32 / (1u32 << PARAMETER_BITS) as f32
}

/// Emit for one segment on the CPU into `out` (its `count` vertices): the f64
/// curve at the written parameters, rounded to f32 once; the end points rounded to
/// f32. `placement` is adaptive mode's ([`Placement::UNIFORM`]: uniform pieces).
///
/// A Hermite segment or a cubic Bézier is evaluated in its power form `G·M`
/// (computed once, evaluated by Horner's rule), other Bézier degrees by de
/// Casteljau's recurrence (whose power coefficients would grow as `2^n`); each
/// through a loop of its own.
pub(crate) fn emit_cpu<const C: usize>(
    segment: &Segment,
    placement: &Placement,
    out: &mut [[f32; C]],
) {
    match segment {
        Segment::Hermite(h) => {
            let power = h.power_form();
            emit_with((h.p0, h.p1), placement, out, |t| power.eval(t));
        }
        Segment::Bezier(b) => match *b.control_points() {
            [p0, p1, p2, p3] => emit_cubic([p0, p1, p2, p3], placement, out),
            _ => {
                let p = b.control_points();
                let ends = (p[0], p[p.len() - 1]);
                emit_with(ends, placement, out, |t| b.eval_de_casteljau(t))
            }
        },
    }
}

/// [`emit_cpu`] for the cubic Bézier with control points `g`.
#[inline]
pub(crate) fn emit_cubic<const C: usize>(
    g: [DVec3; 4],
    placement: &Placement,
    out: &mut [[f32; C]],
) {
    let power = PowerCubic::bezier(g);
    let ends = (g[0], g[3]);
    if g.iter().all(|p| p.z.to_bits() == 0) {
        // In the plane z = +0 every z term of the power form, and of Horner's
        // rule for t ≥ 0, is +0: z is that, not computed.
        let [a, b, c, d] = power.coefficients.map(|v| [v.x, v.y]);
        emit_with(ends, placement, out, |t| {
            let q: [f64; 2] = std::array::from_fn(|i| ((a[i] * t + b[i]) * t + c[i]) * t + d[i]);
            DVec3::new(q[0], q[1], 0.0)
        });
    } else {
        emit_with(ends, placement, out, |t| power.eval(t));
    }
}

/// [`emit_cpu`] with the curve evaluated by `eval`, from its end points
/// `(start, end)`.
#[inline]
fn emit_with<const C: usize>(
    (start, end): (DVec3, DVec3),
    placement: &Placement,
    out: &mut [[f32; C]],
    eval: impl Fn(f64) -> DVec3,
) {
    let pieces = out.len() as u64 - 1;
    let [x, y, z] = start.as_vec3().to_array();
    out[0] = vertex([x, y, z, 0.0]);
    let [x, y, z] = end.as_vec3().to_array();
    out[pieces as usize] = vertex([x, y, z, 1.0]);
    if pieces < 2 {
        return;
    }
    let one = 1u64 << PARAMETER_BITS;
    // t = fixed·2^-24 is exact in f32 and in f64 (fixed ≤ 2^24): it is computed
    // in f64 and written rounded to f32, the same value.
    let scale = 1.0 / one as f64;
    if !placement.is_uniform() {
        let mut k = 0;
        placement.for_each_parameter(pieces as u32, |fixed| {
            if k > 0 && k < pieces as usize {
                let t = fixed as f64 * scale;
                let p = eval(t);
                out[k] = vertex([p.x as f32, p.y as f32, p.z as f32, t as f32]);
            }
            k += 1;
        });
        return;
    }
    // The written parameters, fixed_k = round(k·2^24 / n) halves up, the values
    // of `parameter` (and of the GPU's integer steps), from f64 without a carried
    // integer recurrence: see `uniform_fixed`.
    let n = pieces;
    let step = one as f64 / n as f64;
    let inner = &mut out[1..pieces as usize];
    let mut k = 1.0f64;
    // Two vertices an iteration: the same operations side by side, which the
    // compiler pairs in its vector registers.
    let mut pairs = inner.chunks_exact_mut(2);
    for pair in &mut pairs {
        let t = [
            uniform_fixed(k, step) * scale,
            uniform_fixed(k + 1.0, step) * scale,
        ];
        let p = t.map(&eval);
        pair[0] = vertex([p[0].x as f32, p[0].y as f32, p[0].z as f32, t[0] as f32]);
        pair[1] = vertex([p[1].x as f32, p[1].y as f32, p[1].z as f32, t[1] as f32]);
        k += 2.0;
    }
    if let [v] = pairs.into_remainder() {
        let t = uniform_fixed(k, step) * scale;
        let p = eval(t);
        *v = vertex([p.x as f32, p.y as f32, p.z as f32, t as f32]);
    }
}

/// `round(k·2^24 / n)`, halves up, for `0 ≤ k ≤ n ≤ 2^24`, from `step = 2^24 / n`
/// (rounded to f64), exactly the integer result, in f64 alone. The exact
/// `k·2^24 / n` is never a half-integer (with `n = 2^a·o`, `o` odd and `a ≤ 24`,
/// that would need `2^(25−a)·k ≡ o (mod 2o)`: even against odd), so it lies at
/// least `1/2n ≥ 2^-25` from every half-integer, where its two roundings here
/// (`step`, the product) move it by less than `2^24·2^-52 = 2^-28`: the nearest
/// integer to the product is the integer result, and adding and taking away
/// `2^52` (where f64's spacing is 1) rounds to it.
#[inline(always)]
fn uniform_fixed(k: f64, step: f64) -> f64 {
    const ROUND: f64 = (1u64 << 52) as f64;
    (k * step + ROUND) - ROUND
}

/// The first `C` of a vertex's `[x, y, z, t]`: its layout.
#[inline(always)]
fn vertex<const C: usize>(v: [f32; 4]) -> [f32; C] {
    std::array::from_fn(|i| v[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::Curve;
    use crate::tessellate::{unit_numbers, xorshift};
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
    fn prepared_end_points_pass_the_callers_buffers_check_and_moved_ones_do_not() {
        // What `prepare` writes (and `pack` uploads) passes at every size and
        // position, 3D, Bézier and Hermite; an end moved by four times its
        // allowance (three after its f32 rounding) fails, named.
        let mut unit = unit_numbers(0xe4d5);
        let mut checked = 0;
        for degree in 1..=7 {
            for k in 0..3000 {
                let size = 10f64.powf(unit() * 14.0 - 8.0);
                let centre = 10f64.powf(unit() * 40.0 - 30.0) * (unit() - 0.5);
                let at = DVec3::new(centre, -0.3 * centre, centre * unit());
                let mut point = || DVec3::new(unit(), unit(), unit()) * size - size / 2.0 + at;
                let segment: Segment = if degree == 3 && k % 2 == 0 {
                    Hermite::new(point(), point(), point(), point()).into()
                } else {
                    Bezier::new((0..=degree).map(|_| point()).collect())
                        .unwrap()
                        .into()
                };
                let p = prepare(&segment).unwrap();
                assert_eq!(misplaced_end(&p), None, "{segment:?}");
                // Ends that are `origin + q` rounded to f32 pass too.
                let mut sums = p;
                sums.start = std::array::from_fn(|i| p.origin[i] + p.points[0][i]);
                sums.end = std::array::from_fn(|i| p.origin[i] + p.points[degree][i]);
                assert_eq!(misplaced_end(&sums), None, "{segment:?}");
                let i = k % 3;
                for (what, q) in [("start", p.points[0]), ("end", p.points[degree])] {
                    let (o, q) = (f64::from(p.origin[i]), f64::from(q[i]));
                    let allowed = UNIT_ROUNDOFF * (2.0 * o.abs() + 3.0 * q.abs()) + pow2(-122);
                    let mut moved = p;
                    let v = if what == "start" {
                        &mut moved.start
                    } else {
                        &mut moved.end
                    };
                    v[i] = (o + q + 4.0 * allowed) as f32;
                    assert_eq!(misplaced_end(&moved).map(|m| m.0), Some(what), "{p:?}");
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 21_000);
        // The end points of zero-sized or tiny segments pass too.
        for g in [
            [DVec3::ZERO; 2],
            [DVec3::splat(1e-40), DVec3::splat(-3e-41)],
        ] {
            assert_eq!(misplaced_end(&prepare_in_range(&g)), None);
        }
        // An end whose f32 sum overflows (which the GPU refuses) is named, though
        // within the allowance in f64: f32::MAX + 2^103 rounds up, to infinity.
        let mut far = prepare_in_range(&[DVec3::ZERO, DVec3::X]);
        far.origin[0] = f32::MAX;
        far.points[0][0] = 2f32.powi(103);
        far.start[0] = f32::MAX;
        assert_eq!(misplaced_end(&far).map(|m| m.0), Some("start"));
    }

    #[test]
    fn the_finest_tolerance_within_a_level_is_kept_and_a_finer_one_is_not() {
        let mut unit = unit_numbers(0x7e57);
        let mut checked = 0;
        for degree in 1..=7 {
            for _ in 0..40 {
                // Sizes from 1e-3 to 1e6, about points from the origin to 1e7.
                let size = 10f64.powf(unit() * 9.0 - 3.0);
                let centre = 10f64.powf(unit() * 7.0) * unit();
                let points: Vec<DVec3> = (0..=degree)
                    .map(|_| {
                        DVec3::new(unit() - 0.5, unit() - 0.5, 0.0) * size + DVec3::splat(centre)
                    })
                    .collect();
                let segment: Segment = Bezier::new(points).unwrap().into();
                let p = prepare(&segment).unwrap();
                for subdivision in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive] {
                    for max_level in [0, 3, 16, 24] {
                        let finest =
                            finest_tolerance_within(&segment, subdivision, max_level).unwrap();
                        let at = |tolerance: f64| {
                            let options = TessellationOptions::new(tolerance)
                                .unwrap()
                                .with_subdivision(subdivision)
                                .with_max_level(max_level)
                                .unwrap();
                            count(&p, &options)
                        };
                        for coarser in [1.0, 1.001, 1.5, 10.0, 1e3] {
                            assert!(
                                at(finest * coarser).is_ok(),
                                "{segment:?} {subdivision:?} max_level {max_level}: {finest} × {coarser}"
                            );
                        }
                        // A finer one (by more than the f32 rounding and the
                        // bisection's 2^-20) fails, but in adaptive mode, whose
                        // placements may keep it.
                        if subdivision != Subdivision::Adaptive {
                            assert!(
                                at(finest * (1.0 - 1e-5)).is_err(),
                                "{segment:?} {subdivision:?} max_level {max_level}: {finest}"
                            );
                        }
                        assert!(finest > finest_tolerance(&segment, subdivision).unwrap());
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 7 * 40 * 3 * 4);
        assert!(
            finest_tolerance_within(
                &Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0]]).unwrap().into(),
                Subdivision::Pow2,
                25
            )
            .is_err()
        );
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
        let e = prepare(&huge.into()).unwrap_err();
        assert!(matches!(&e, Error::OutOfRange { what } if what == "control point 1"));
        assert_eq!(
            e.to_string(),
            format!(
                "control point 1 is beyond what the f32 output can hold (|coordinate| ≤ {MAX_COORDINATE:e}: f32's largest, less a margin for the vertices' evaluation)"
            )
        );
    }

    #[test]
    fn prepare_refuses_every_coordinate_the_checks_refuse() {
        // The fast path's one range test against `validate` then `prepare_points`
        // (the long way), for a bad value in every coordinate of every point, and
        // for the range's ends: the same errors, the same prepared forms.
        let long_way = |s: &Segment| -> Result<Prepared> {
            s.validate()?;
            match s {
                Segment::Bezier(b) => {
                    prepare_points(b.control_points(), |i| format!("control point {i}"))
                }
                Segment::Hermite(_) => unreachable!(),
            }
        };
        let above = f64::from_bits(MAX_COORDINATE.to_bits() + 1);
        for points in [2usize, 3, 4, 8, 9] {
            for i in 0..points {
                for c in 0..3 {
                    for value in [
                        f64::NAN,
                        f64::INFINITY,
                        -1e39,
                        above,
                        -above,
                        MAX_COORDINATE,
                        -MAX_COORDINATE,
                    ] {
                        let mut g: Vec<DVec3> = (0..points)
                            .map(|k| DVec3::new(k as f64, 1.0, -2.0))
                            .collect();
                        g[i][c] = value;
                        let s: Segment = Bezier::from_points_unchecked(g).into();
                        let (fast, slow) = (prepare(&s), long_way(&s));
                        let bad = value.is_nan()
                            || value.abs() > MAX_COORDINATE
                            || points > MAX_DEGREE + 1;
                        assert_eq!(fast.is_err(), bad, "{points} points, {i}.{c} = {value}");
                        match (fast, slow) {
                            (Ok(a), Ok(b)) => assert_eq!(a, b),
                            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                            (a, b) => {
                                panic!("{points} points, {i}.{c} = {value}: {a:?} against {b:?}")
                            }
                        }
                    }
                }
            }
        }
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
    fn the_bound_covers_the_f64_curve_where_f32_rounding_hides_its_bend() {
        // Straight segments whose points relative to the box centre are exact in
        // f32 and evenly spaced (D = 0 there), each interior point moved by less
        // than half the f32 spacing at its coordinates: rounded to f32 they are
        // the straight segment again, but the curve the caller gave bends. The
        // bound must still cover that curve's n(n−1)·max|P(i) − 2P(i+1) + P(i+2)|
        // (≥ max|Q''|), as DESIGN.md §5 requires of the count: it is the 16u·R
        // term that does (without it this fails at once).
        let mut unit = unit_numbers(0x2545_F491_4F6C_DD1D);
        // Half the f32 spacing at |c| (above it, if |c| is a power of two), 0 at 0.
        let half_ulp = |c: f64| {
            if c == 0.0 {
                0.0
            } else {
                pow2(frexp_exponent(c.abs()) - 25)
            }
        };
        for k in 0..20_000 {
            // (Degree 2 has only the middle point inside, at the centre: none moves.)
            let n = 3 + k % 5;
            let h = 2f64.powi((unit() * 80.0) as i32 - 40);
            let mut int = || (((unit() * 14.0) as i32 - 7) | 1) as f64;
            let dir = DVec3::new(int(), int(), if k % 3 == 0 { int() } else { 0.0 });
            // The box centre: exact in f32, at most 2^20 times the segment's size away.
            let far = h * 2f64.powi((unit() * 20.0) as i32);
            let origin = (DVec3::new(unit() - 0.5, unit() - 0.5, 0.0) * far)
                .as_vec3()
                .as_dvec3();
            let g: Vec<DVec3> = (0..=n)
                .map(|i| {
                    let q = dir * h * (2 * i) as f64 - dir * h * n as f64;
                    let mut wobble = DVec3::ZERO;
                    if i > 0 && i < n {
                        for c in 0..3 {
                            // (Within half the spacing below |q| too.)
                            wobble[c] = (unit() - 0.5) * 0.9 * half_ulp(q[c]);
                        }
                    }
                    origin + (q + wobble)
                })
                .collect();
            let p = prepare_points(&g, |i| format!("{i}")).unwrap();
            assert_eq!(p.origin.map(f64::from), origin.to_array(), "{g:?}");
            let pts: Vec<DVec3> = p.points[..=n]
                .iter()
                .map(|q| DVec3::from_array(q.map(f64::from)))
                .collect();
            let second = |w: &[DVec3]| (w[0] - 2.0 * w[1] + w[2]).length();
            // Straight in f32 …
            assert_eq!(pts.windows(3).map(second).fold(0.0, f64::max), 0.0, "{g:?}");
            // … but not as given, and the bound covers the curve as given.
            let needed = (n * (n - 1)) as f64 * g.windows(3).map(second).fold(0.0, f64::max);
            let bd = bound(&p, Subdivision::Pow2);
            let bound_m2 = bd.second_derivative * pow2(bd.exponent);
            assert!(
                needed > 0.0 && bound_m2 >= needed,
                "degree {n}: bound {bound_m2:e}, needed {needed:e} ({g:?})"
            );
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

    /// The level a refusal names is the least `max_level` that allows the
    /// segment in its mode: one below it is refused with that level, at it the
    /// segment is counted.
    #[test]
    fn a_refusal_names_the_least_max_level_that_allows_the_segment() {
        let mut unit = unit_numbers(7);
        let mut checked = [0; 3];
        for _ in 0..300 {
            let degree = 2 + (unit() * 2.0) as usize;
            let points: Vec<DVec3> = (0..=degree)
                .map(|_| DVec3::new(unit() * 200.0, unit() * 200.0, 0.0))
                .collect();
            let p = prepare(&Bezier::new(points).unwrap().into()).unwrap();
            for (m, mode) in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive]
                .into_iter()
                .enumerate()
            {
                let opts = TessellationOptions::new(0.05)
                    .unwrap()
                    .with_subdivision(mode);
                let counted = count_pieces(&p, &opts).unwrap();
                let least = pieces_level(u64::from(counted.count - 1));
                if mode == Subdivision::Pow2 {
                    assert_eq!(least, counted.level);
                }
                if least == 0 {
                    continue;
                }
                let below = opts.with_max_level(least - 1).unwrap();
                assert_eq!(
                    count_pieces(&p, &below).map(|c| c.count),
                    Err(CountFailure::Exceeded { needed: least }),
                    "{mode:?}"
                );
                let at = opts.with_max_level(least).unwrap();
                assert_eq!(count_pieces(&p, &at), Ok(counted), "{mode:?}");
                checked[m] += usize::from(least < counted.level);
            }
        }
        // Adaptive segments whose level needed is below pow2's: the case the
        // refusal once named wrongly (exact mode's pieces are pow2's level but
        // for the grid's stretch, which can take them one level over it).
        assert!(checked[2] > 10, "{checked:?}");
        // Past 2^24 pieces (a tolerance within some f32 steps of the segment's
        // finest) no level allows it: one over the highest, whatever max_level
        // (here the default, 16) was asked.
        let mut beyond = 0;
        for _ in 0..200 {
            let points: Vec<DVec3> = (0..8)
                .map(|_| DVec3::new(unit() * 200.0, unit() * 200.0, 0.0))
                .collect();
            let p = prepare(&Bezier::new(points).unwrap().into()).unwrap();
            for (mode, step) in [Subdivision::Exact, Subdivision::Adaptive]
                .into_iter()
                .flat_map(|m| (0..14).map(move |k| (m, 1u32 << k)))
            {
                let b = bound(&p, mode);
                let above = f32::from_bits((b.error as f32).to_bits() + step) as f64;
                let opts = TessellationOptions::new(above)
                    .unwrap()
                    .with_subdivision(mode);
                let ratio = chord_ratio(&b, tolerance_f32(above) as f64).map(|r| r.value());
                if ratio.is_some_and(|r| exact_pieces(r).is_none()) {
                    // (Where pow2's level is within the limit, the case that once
                    // named it.)
                    beyond += usize::from(ratio.is_some_and(|r| {
                        super::super::level_for_ratio(r) <= crate::tessellate::LEVEL_LIMIT
                    }));
                    assert_eq!(
                        count_pieces(&p, &opts).map(|c| c.count),
                        Err(CountFailure::Exceeded {
                            needed: crate::tessellate::LEVEL_LIMIT + 1
                        })
                    );
                }
            }
        }
        assert!(
            beyond > 0,
            "no segment past 2^24 pieces within pow2's limit"
        );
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

    /// The fused count of one segment, in a block of its own and at the end of a
    /// full block of copies (the same answer in every place).
    fn fused_count(options: &TessellationOptions, segment: &Segment) -> Option<(u32, u32)> {
        let fused = CubicCount::new(options).unwrap();
        let mut counts = [Some((99, 99)); BLOCK];
        fused.block(std::slice::from_ref(segment), &mut counts);
        let alone = counts[0];
        assert!(counts[1..].iter().all(|c| *c == Some((99, 99))));
        let full = vec![segment.clone(); BLOCK];
        fused.block(&full, &mut counts);
        assert!(counts.iter().all(|c| *c == alone));
        alone
    }

    /// The level from the ratio's bits is the least L with 4^L ≥ r, by
    /// definition, at powers of two, beside them, and across the range.
    #[test]
    fn the_level_is_the_least_power_of_four_at_or_above_the_ratio() {
        use super::super::level_for_ratio;
        let least = |r: f64| (0..).find(|&l| pow2(2 * l) >= r).unwrap() as u32;
        let mut ratios = vec![
            0.0,
            0.5,
            1.0,
            f64::MIN_POSITIVE,
            f64::MAX,
            1.0 + f64::EPSILON,
        ];
        for e in 0..1023 {
            let p = pow2(e);
            ratios.extend([
                p,
                p * (1.0 + f64::EPSILON),
                p * (1.0 - f64::EPSILON / 2.0),
                p * 1.5,
            ]);
        }
        for r in ratios {
            let expected = if r <= 1.0 { 0 } else { least(r) };
            assert_eq!(level_for_ratio(r), expected, "{r:e}");
        }
        assert_eq!(level_for_ratio(f64::INFINITY), 1024);
        assert_eq!(level_for_ratio(f64::NAN), 0);
    }

    /// The fused cubic count decides exactly what the general path decides, with
    /// the same level and count, and leaves to it everything it refuses.
    #[test]
    fn the_fused_cubic_count_is_the_general_count() {
        let mut unit = unit_numbers(0x9E37_79B9_7F4A_7C15);
        let mut decided = 0;
        for k in 0..20_000 {
            // Positions and sizes over many binades, a few coincident points, some
            // 3D, some far beyond what a tolerance of 0.25 can keep (refused).
            let size = 2f64.powi((unit() * 80.0) as i32 - 40);
            let far = 2f64.powi((unit() * 60.0) as i32 - 20);
            let base = DVec3::new(unit() - 0.5, unit() - 0.5, 0.0) * far;
            let mut g = [DVec3::ZERO; 4];
            for (i, p) in g.iter_mut().enumerate() {
                let z = if k % 3 == 0 { unit() - 0.5 } else { 0.0 };
                *p = base + DVec3::new(unit() - 0.5, unit() - 0.5, z) * size;
                // Planar with negative zeros too (the fused count's plane test).
                if k % 3 == 1 && (k / 3 + i) % 2 == 0 {
                    p.z = -0.0;
                }
            }
            if k % 7 == 0 {
                g[2] = g[1];
            }
            if k % 11 == 0 {
                g = [g[0]; 4];
            }
            let segment: Segment = if k % 5 == 0 {
                Hermite::new(g[0], g[3], (g[1] - g[0]) * 3.0, (g[3] - g[2]) * 3.0).into()
            } else {
                Bezier::new(g.to_vec()).unwrap().into()
            };
            let tolerance = [0.25, 1e-3, 1e-6, 16.0][k % 4] * if k % 2 == 0 { size } else { 1.0 };
            for subdivision in [Subdivision::Pow2, Subdivision::Exact] {
                let options = TessellationOptions::new(tolerance)
                    .unwrap()
                    .with_subdivision(subdivision)
                    .with_max_level([16, 4, 24][k % 3])
                    .unwrap();
                let general = count_pieces(&prepare(&segment).unwrap(), &options)
                    .ok()
                    .map(|c| {
                        assert!(c.placement.is_uniform());
                        (c.level, c.count)
                    });
                let fused = fused_count(&options, &segment);
                assert_eq!(fused, general, "segment {k} {segment:?} at {tolerance}");
                decided += usize::from(fused.is_some());
            }
        }
        // Both outcomes are exercised.
        assert!((10_000..39_000).contains(&decided), "{decided}");
        // The edges: a Hermite tangent beyond f32's range whose Bézier form is
        // within it (refused by `validate`), points near the range's end, tiny
        // and subnormal-sized segments, a tolerance 2^100 above the segment, a
        // straight segment on exact f32 values (max|Q''| bound from the rounding
        // term alone), coincident points.
        let max = MAX_COORDINATE;
        let edges: Vec<(Segment, f64)> = vec![
            (
                Hermite::new(DVec3::ZERO, DVec3::ZERO, DVec3::X * 1e39, DVec3::ZERO).into(),
                1e33,
            ),
            (
                Hermite::new(DVec3::ZERO, DVec3::X, DVec3::X, DVec3::Y * 3.5e38).into(),
                1e33,
            ),
            (
                Bezier::from_2d(&[[max, 0.0], [max, 1e38], [0.0, max], [-max, -max]])
                    .unwrap()
                    .into(),
                1e33,
            ),
            (
                Bezier::from_2d(&[[max, 0.0], [0.0, 0.0], [0.0, 0.0], [max * 1.0001, 0.0]])
                    .unwrap()
                    .into(),
                1e33,
            ),
            (
                Bezier::from_2d(&[[1e-40, 2e-40], [3e-40, -1e-41], [0.0, 5e-40], [1e-39, 0.0]])
                    .unwrap()
                    .into(),
                1.2e-38,
            ),
            (
                Bezier::from_2d(&[[1.0, 1.0], [1.5, 1.0], [2.0, 1.0], [2.5, 1.0]])
                    .unwrap()
                    .into(),
                0.25,
            ),
            (
                Bezier::from_2d(&[[1.0, 1.0], [1.5, 1.25], [2.0, 1.5], [2.5, 1.75]])
                    .unwrap()
                    .into(),
                1e-6,
            ),
            (
                Bezier::from_2d(&[[0.0, 0.0], [1e-20, 0.0], [0.0, 1e-20], [1e-20, 1e-20]])
                    .unwrap()
                    .into(),
                1.0,
            ),
            (Bezier::from_2d(&[[7.0, 7.0]; 4]).unwrap().into(), 1e-30),
            (
                Hermite::new(DVec3::ONE, DVec3::ONE, DVec3::ZERO, DVec3::ZERO).into(),
                1e-30,
            ),
        ];
        for (segment, tolerance) in &edges {
            for subdivision in [Subdivision::Pow2, Subdivision::Exact] {
                let options = TessellationOptions::new(*tolerance)
                    .unwrap()
                    .with_subdivision(subdivision);
                let general = prepare(segment)
                    .ok()
                    .and_then(|p| count_pieces(&p, &options).ok())
                    .map(|c| (c.level, c.count));
                assert_eq!(
                    fused_count(&options, segment),
                    general,
                    "{segment:?} at {tolerance}"
                );
            }
        }
        let options = TessellationOptions::new(1e33).unwrap();
        assert_eq!(fused_count(&options, &edges[0].0), None);
        // Out of range and not finite: left to the general path (its errors).
        let options = TessellationOptions::new(0.25).unwrap();
        let huge = Bezier::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::X * 3.4e38]).unwrap();
        assert_eq!(fused_count(&options, &huge.into()), None);
        let nan = Hermite::new(DVec3::ZERO, DVec3::X, DVec3::NAN, DVec3::Y);
        assert_eq!(fused_count(&options, &nan.into()), None);
        let quadratic = Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]).unwrap();
        assert_eq!(fused_count(&options, &quadratic.into()), None);
        assert!(CubicCount::new(&options.with_subdivision(Subdivision::Adaptive)).is_none());
    }

    /// Every vertex of a cubic's emit is the f64 power form `G·M_B` at its
    /// written parameter, rounded to f32 once: in the plane z = +0 (where z is
    /// not computed), at z = −0, in 3D; in every layout.
    #[test]
    fn the_cubic_emit_is_the_power_form_at_the_written_parameters() {
        use crate::curve::basis::BEZIER_BASIS;
        for z in [[0.0; 4], [-0.0, 0.0, 0.0, -0.0], [0.5, -3.0, 2.0, 1e-3]] {
            let g = [[0.1, 0.2], [1.0, 5.0], [7.3, -0.7], [9.0, 2.0]];
            let g: [DVec3; 4] = std::array::from_fn(|i| DVec3::new(g[i][0], g[i][1], z[i]));
            let power = PowerCubic::from_geometry(g, BEZIER_BASIS);
            let segment: Segment = Bezier::new(g.to_vec()).unwrap().into();
            for pieces in [2u32, 7, 100, 1 << 20] {
                let mut out = vec![[f32::NAN; 4]; pieces as usize + 1];
                emit_cpu(&segment, &Placement::UNIFORM, &mut out);
                for (k, v) in out.iter().enumerate().take(pieces as usize).skip(1) {
                    let t = parameter(k as u32, pieces);
                    let p = power.eval(t as f64).as_vec3();
                    let expected = [p.x, p.y, p.z, t].map(f32::to_bits);
                    assert_eq!(v.map(f32::to_bits), expected, "{z:?} {k}/{pieces}");
                }
                let mut xy = vec![[f32::NAN; 2]; pieces as usize + 1];
                emit_cpu(&segment, &Placement::UNIFORM, &mut xy);
                assert!(
                    xy.iter()
                        .zip(&out)
                        .all(|(a, b)| a[0].to_bits() == b[0].to_bits()
                            && a[1].to_bits() == b[1].to_bits())
                );
            }
        }
    }

    /// The emit's f64 parameters are the integer ones, for every k of every n up
    /// to 2,500, and of n around powers of two and up to 2^24.
    #[test]
    fn the_f64_parameters_are_the_integer_ones() {
        let check = |n: u32, k: u32| {
            let step = (1u64 << PARAMETER_BITS) as f64 / n as f64;
            let fixed = uniform_fixed(k as f64, step);
            assert_eq!(fixed, adaptive::uniform_parameter(k, n) as f64, "{k}/{n}");
        };
        for n in 1..=2_500 {
            (0..=n).for_each(|k| check(n, k));
        }
        let mut next = xorshift(0x2545_F491_4F6C_DD1D);
        for e in 12..=24 {
            for n in [
                (1u32 << e) - 1,
                1 << e,
                (1 << e) + 1,
                3 << (e - 2),
                5 << (e - 3),
            ] {
                if n > 1 << 24 {
                    continue;
                }
                for k in [0, 1, 2, n / 3, n / 2, n - 1, n] {
                    check(n, k);
                }
                for _ in 0..2_000 {
                    check(n, (next() % (n as u64 + 1)) as u32);
                }
            }
        }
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
