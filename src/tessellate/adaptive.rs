//! Adaptive subdivision ([`Subdivision::Adaptive`](crate::Subdivision)): pieces
//! placed where the curve bends, each piece's Hausdorff distance to its chord proved
//! by a check. The f64 mirror of `shaders/adaptive.wgsl` (`adaptive_placement` and
//! the piece check; the adaptive count's pipeline) and of `shaders/placement.wgsl`:
//! change them together.
//!
//! # The tolerance
//!
//! In adaptive mode the tolerance bounds the Hausdorff distance between each
//! segment and its polyline as written: every point of the curve between two
//! consecutive vertices is within it of the chord between them, and every point of
//! the chord within it of that part of the curve. Pow2 and exact mode bound the
//! distance at the same parameter, which implies this and is stronger: a curve that
//! speeds up and slows down along a straight line needs pieces there, here it does
//! not.
//!
//! # Placement
//!
//! A segment's breakpoints come from a cumulative *mass table*: 32 parameter bins
//! and the mass (in pieces) up to each bin edge, stored as 31 u16 values scaled to
//! [`MASS`] ([`Placement`], 16 words). With N pieces, breakpoint k sits where the
//! cumulative mass is `k/N` of the total, linear within its bin, on the 2^-24 grid —
//! in integer arithmetic ([`Placement::parameter`]), the same in the count (which
//! checks the pieces) and the emit (which writes them), and on both backends (but
//! the tables themselves are computed in f32 on the GPU and in f64 on the CPU:
//! "The two backends" below).
//!
//! The first table integrates the density `ρ(t) = sqrt(|Q''⊥(t)| / (8·τ))`, where
//! `Q''⊥` is the part of Q'' normal to the tangent (where the tangent vanishes,
//! all of Q'' inside the segment and none at its ends; none below the rounding
//! noise: `normal_curvature`) and τ
//! the tolerance left to the chords (a piece of parameter length h is about
//! `h²/8·|Q''⊥|` from its chord), as
//! an upper sum over the 33 bin edges — each bin's mass the larger of the densities
//! at its two edges, over BINS, and at least a cusp's where the tangent turns back
//! between them (`turn_densities`) — and plans `ceil(1.02·∫ρ)` pieces. (A piece passes
//! by the largest `|Q''⊥|` along it, not its mean: where the density varies, the
//! upper sum gives the piece there the shorter length it needs, where it does not,
//! nothing more. Against the trapezoid rule with `ceil(1.05·∫ρ)`, it left 14 % of
//! 200,000 random cubics' first placements failing at 0.25 instead of 21 %, and
//! 8.5 % at 0.01 instead of 26 %, with 0.4 % and 0.04 % fewer vertices; 1–3 %
//! fewer on Nehab's drawings, 0.3–2 % more on the tiger: BENCHMARKS.md, stop 28.)
//! The first placement whose pieces all pass the check is the segment's. After a
//! failure, every piece's mass is measured as the pieces it would need (from its
//! bound over τ, whose curve part is quadratic in the piece's length and whose
//! f32 error part linear: `piece_mass`) into a new table, and the next round places
//! `ceil(measured mass)` pieces from that, at least as many as failed (after a
//! second failure at N: `N + max(1, floor(N/16))`, `GROWTH`). At most ten rounds.
//!
//! # The check (the bound)
//!
//! For a piece `[a, b]`, its Bézier control points relative to the first, `B_i −
//! B_0`, are `h` (= b − a) times sums of the hodograph's blossoms `g_i = f_e(a^(n−1−i),
//! b^i)`, `e_i = q_(i+1) − q_i` (convex combinations with the exact parameters a, b
//! and 1 − a, 1 − b): `B_1 − B_0 = h·g_0`, `B_2 − B_0 = h·(g_0 + g_1)`, the chord
//! `c = B_n − B_0 = h·Σ g_i`. The piece lies in the convex hull of the `B_i`.
//!
//! * If every interior `B_i` projects onto the chord within it, the curve's offset
//!   from the chord's line is `Σ b_i(t)·w_i` (`w_i` the part of `B_i − B_0` normal
//!   to c), and every curve point projects within the chord, so that offset is its
//!   distance to the chord. For a quadratic it is at most `|w_1|/2`; for a cubic at
//!   most `max_t 3t(1−t)((1−t)·A + t·B)` with `A = |w_1|`, `B = |w_2|`, which is
//!   convex along any ray in (A, B) and so at most `4/9·max(A, B) + 11/36·min(A, B)`
//!   (its values at B = 0 and A = B). Each point X of the chord has a curve point in
//!   the plane normal to c through X (the curve's projection runs from one end to
//!   the other), at that offset from X. So the Hausdorff distance between the piece
//!   and its chord is at most that bound.
//! * Otherwise (the curve turns back along the chord, or the chord is about a
//!   point), the hull lies within `max dist(B_i, chord)` of the chord, and the same
//!   plane argument gives the other direction: the Hausdorff distance is at most that.
//!
//! The test "projects within" is made with a margin covering the errors of the
//! computed `v·c` against `|c|²`, so that it holds for the exact points. The vectors
//! as computed in f32 are off by at most `(10n + 3)·u·E` each (times h, which scales
//! them all; E the largest `|e_i|`). The bound is taken through the computed chord:
//! any λ gives an upper bound, the curve's distance to the computed chord gains the
//! error of the interior point, and moving to the exact chord adds the chord's, so
//! both count; the distance arithmetic adds `48·u·E`. For a cubic that is
//! `2·33 + 48 = 114`, which [`CHECK_ERROR`] = 128 covers; it is added to the bound.
//! A chord shorter than `2^-50·h` in the segment's scaled units (c is the chord
//! over h) is taken as a point, which bounds by the distance to its start: more,
//! never less. (Differences whose squares flush to zero in f32, below about 2^-63
//! in scaled units, would pass every piece with a bound of 0. They do not occur:
//! the points are relative to their box's centre and scaled so that the largest is
//! at least 1/2, so some difference is at least about `1/(2n)`, but where all the
//! points coincide, and the bound 0 is then exact.) A piece
//! passes when `(bound·(1 + 2^-10) + 128·u·E)·h ≤ τ`, where `τ = (tolerance −
//! ε)(1 − 2^-20)` and ε is pow2 mode's bound on the written vertices' error
//! ([`budget::bound`](super::budget::bound)):
//! a chord between written vertices is within ε of the chord between the exact
//! points, so the Hausdorff distance of what is written is within the tolerance.
//!
//! # When there is no placement
//!
//! Lines need one piece. Degrees 4–7, segments whose uniform count is 1, and
//! segments whose rounds find no placement passing with fewer pieces than the
//! uniform count and at most [`ADAPTIVE_PIECES`] (512: what keeps ten rounds
//! within lavapipe's loop cap) take the uniform count: exact mode's count
//! for pow2's vertex error, with parameters `round(k·2^24/N)` ([`Placement::UNIFORM`]),
//! which keeps the parametric distance, hence the Hausdorff distance. So a segment
//! never has more pieces than in exact mode.
//!
//! # The two backends
//!
//! Both run the same rounds, the GPU in f32 and the CPU in f64 from the same
//! f32 form of the segment. (The GPU counts in three passes: the first stops at
//! each segment's first placement and lists the segments whose first placement
//! fails; the second, dispatched over that list alone, counts those from the
//! first round through the second and lists those still unsettled, with the
//! state their third round starts from; the third runs their remaining rounds
//! from it — the same result as one pass of every round, without a group of
//! lanes waiting on the one among them that needs more rounds:
//! shaders/adaptive.wgsl `Retries`.) They agree but at ties: a piece's bound
//! within the rounding of the threshold, or a table value within it of a
//! rounding boundary (one unit of the u16 table moves a breakpoint by about
//! N/65,534 of a piece), can send the rounds down another path — usually a
//! piece or two apart, rarely to a segment that finds no placement within its
//! rounds on one backend and takes the uniform count there. How often depends
//! on the data and grows as the tolerance shrinks. Measured (BENCHMARKS.md,
//! stop 28): none of the corpus's segments at 0.25 or 0.01; of a million random
//! cubics (±16 about a point), none at 0.25 and 4 at 0.01; of 20,000 random
//! cubics in a 100-unit box (three seeds), none at 0.25, up to 2 at 0.01 and up
//! to 3 at 1e-3, where one segment had 95 pieces on one backend and 30 on the
//! other; more often on straight segments that turn back along their line, whose
//! rounds part at the pieces about a turn (600 of them, `tests/gpu.rs`: 34 at 0.25
//! and 68 at 0.01, nearly all cubics that turn back twice; before the noise floor
//! of `normal_curvature` and the linear part of `piece_mass`, 315 and 327). Each
//! backend's pieces pass its own check, so the guarantee holds for both. Where the counts agree the breakpoints may still differ: a table value
//! a unit apart moves them (a new-user trial, 10,000 random cubics: 706
//! segments at 0.25 and 973 at 0.01 with some breakpoint elsewhere, by at most
//! 8.5e-4 in t), so the two backends' vertices agree only to within about the
//! tolerance.

use std::ops::{Add, Mul, Sub};

use glam::{DVec2, DVec3};

use super::budget::MARGIN;

/// Bins of the mass table: the density is sampled at `i/BINS`, `i = 0..=BINS`.
pub const BINS: usize = 32;

/// The most pieces a placement has: it is tried wherever the uniform count is
/// more than one, and kept with fewer pieces than that count and at most this
/// many (otherwise the segment takes the uniform count).
pub const ADAPTIVE_PIECES: u64 = 512;

/// Whether segments of `degree` get a placement (quadratics and cubics).
pub fn has_structure(degree: usize) -> bool {
    matches!(degree, 2 | 3)
}

/// The cumulative mass table's scale: `T[BINS] = MASS` (even, so that a table
/// symmetric about its middle has an integer there, which f32 and f64 round
/// alike).
pub const MASS: u32 = 65_534;

/// Placements (checks) tried before the segment takes the uniform count.
const ROUNDS: usize = 10;

/// The first placement plans this much more than the density integral (fewer of
/// them fail); later ones plan what the check measured.
const BIAS: f64 = 1.02;

/// After two failures at N pieces, the next placement has at least `N + N/GROWTH`
/// (and at least N + 1): where 32 bins cannot resolve the density (hundreds of
/// pieces, a sharp turn within a bin), the measured mass stays below N and one
/// more piece a round ran out of rounds (20k random cubics in a 100-unit box at
/// 1e-3: half of them took the uniform count, 6.94M vertices in all; 5.09M with
/// this; BENCHMARKS.md, stop 26).
const GROWTH: u32 = 16;

/// One past the largest parameter in 2^-24 units.
const ONE: u32 = 1 << super::budget::PARAMETER_BITS;

/// A parameter bin's width in 2^-24 units.
const BIN: u32 = ONE / BINS as u32;

/// A segment's placement in adaptive mode, as the GPU stores it: the cumulative
/// mass table `T[1..BINS]` as u16 halves (low half first; `T[0] = 0`, `T[BINS] =`
/// [`MASS`]), the last half 0. All ones ([`Placement::UNIFORM`]): the uniform
/// count, `count − 1` pieces at `round(k·2^24/N)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Placement(pub [u32; BINS / 2]);

impl Placement {
    /// Uniform pieces.
    pub const UNIFORM: Placement = Placement([u32::MAX; BINS / 2]);

    /// Whether this is the uniform placement.
    pub fn is_uniform(&self) -> bool {
        self.0[BINS / 2 - 1] >> 16 != 0
    }

    /// `T[i]`, `0 ≤ i ≤ BINS`.
    pub fn mass(&self, i: usize) -> u32 {
        match i {
            0 => 0,
            BINS => MASS,
            _ => (self.0[(i - 1) / 2] >> (16 * ((i - 1) % 2))) & 0xffff,
        }
    }

    /// The placement of a table `T[1..BINS]` (non-decreasing, at most [`MASS`]).
    fn from_table(table: &[u32; BINS + 1]) -> Placement {
        let mut words = [0u32; BINS / 2];
        for i in 1..BINS {
            words[(i - 1) / 2] |= table[i] << (16 * ((i - 1) % 2));
        }
        Placement(words)
    }

    /// The written parameter of breakpoint `k` of `pieces` (`0 ≤ k ≤ pieces`), in
    /// units of 2^-24 — integer arithmetic only, the same on both backends and in
    /// the count and the emit: the mass `y = round(k·MASS/pieces)`, its bin `i`
    /// (`T[i] ≤ y < T[i+1]`), then `i·BIN + floor((y − T[i])·BIN / (T[i+1] − T[i]))`.
    pub fn parameter(&self, k: u32, pieces: u32) -> u32 {
        self.parameter_from(k, pieces, &mut 0)
    }

    /// [`Placement::parameter`] with the bin search starting at `*bin` (a bin at or
    /// before breakpoint k's), left at k's bin: for breakpoints in order.
    fn parameter_from(&self, k: u32, pieces: u32, bin: &mut usize) -> u32 {
        if k >= pieces {
            return ONE;
        }
        if self.is_uniform() {
            return uniform_parameter(k, pieces);
        }
        if k == 0 {
            return 0;
        }
        debug_assert!(pieces < 1 << 15, "pieces beyond the u32 arithmetic");
        self.at_mass((2 * k * MASS + pieces) / (2 * pieces), bin)
    }

    /// The parameter where the table reaches mass `y < MASS` (linear within its
    /// bin), the bin search starting at `*bin` and left at `y`'s bin.
    #[inline]
    fn at_mass(&self, y: u32, bin: &mut usize) -> u32 {
        let mut i = *bin;
        while i + 1 < BINS && self.mass(i + 1) <= y {
            i += 1;
        }
        *bin = i;
        let (lo, hi) = (self.mass(i), self.mass(i + 1));
        i as u32 * BIN + within(y - lo, hi - lo)
    }

    /// [`Placement::parameter`] for every breakpoint in order, from 0 to 2^24.
    pub fn for_each_parameter(&self, pieces: u32, mut f: impl FnMut(u32)) {
        if self.is_uniform() || pieces == 0 {
            let mut bin = 0;
            for k in 0..=pieces {
                f(self.parameter_from(k, pieces, &mut bin));
            }
            return;
        }
        f(0);
        for (_, b) in self.pieces(pieces) {
            f(b);
        }
    }

    /// The `pieces` pieces `(a, b)` of a placement that is not uniform, in order:
    /// consecutive breakpoints, each computed once (no array of them to fill), as
    /// [`Placement::parameter`] gives them — the masses `y_k = floor((2k·MASS +
    /// pieces)/(2·pieces))` stepped as a quotient and remainder, without a
    /// division each.
    fn pieces(&self, pieces: u32) -> impl Iterator<Item = (u32, u32)> + '_ {
        debug_assert!(!self.is_uniform() && (1..1 << 15).contains(&pieces));
        let w = 2 * pieces;
        let (step, step_rest) = ((2 * MASS) / w, (2 * MASS) % w);
        // y_k and the remainder of its division, from k = 1.
        let (mut y, mut rest) = ((2 * MASS + pieces) / w, (2 * MASS + pieces) % w);
        let (mut bin, mut a) = (0, 0);
        (1..=pieces).map(move |k| {
            let b = if k < pieces {
                self.at_mass(y, &mut bin)
            } else {
                ONE
            };
            rest += step_rest;
            y += step + u32::from(rest >= w);
            rest -= if rest >= w { w } else { 0 };
            let piece = (a, b);
            a = b;
            piece
        })
    }
}

/// `floor(d·BIN / w)` for `d < w ≤ 2^16` (the GPU's `placement_within` estimates
/// it in f32 and corrects the estimate by its remainder: the same integer).
#[inline]
fn within(d: u32, w: u32) -> u32 {
    ((u64::from(d) << BIN.trailing_zeros()) / u64::from(w)) as u32
}

/// `round(k·2^24 / pieces)` (halves up): the uniform parameters, as exact mode's.
pub fn uniform_parameter(k: u32, pieces: u32) -> u32 {
    let num = (k as u64) << 24;
    let (q, r) = (num / pieces as u64, num % pieces as u64);
    (q + u64::from(2 * r >= pieces as u64)) as u32
}

/// The vector arithmetic of the check and the densities, in 3D and in 2D: a planar
/// segment (every z zero) is placed and checked through `DVec2`, which gives the
/// values of `DVec3` with z = 0 bit for bit (each z term is zero and changes no sum)
/// with a third less arithmetic.
trait Vector: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<f64, Output = Self> {
    const ZERO: Self;
    fn dot(self, other: Self) -> f64;
    /// `|x| + |y| (+ |z|)`: an upper bound of the length without a square root.
    fn norm1(self) -> f64;
    fn length(self) -> f64 {
        self.dot(self).sqrt()
    }
    /// [`cubic_densities`] of the cubic with these control points.
    fn cubic_densities(q: [Self; 4], root: f64, largest: f64) -> [f64; BINS + 1];
}

impl Vector for DVec3 {
    const ZERO: Self = DVec3::ZERO;
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        DVec3::dot(self, other)
    }
    #[inline(always)]
    fn norm1(self) -> f64 {
        self.x.abs() + self.y.abs() + self.z.abs()
    }
    fn cubic_densities(q: [Self; 4], root: f64, largest: f64) -> [f64; BINS + 1] {
        cubic_densities(q.map(|p| p.to_array()), root, largest)
    }
}

impl Vector for DVec2 {
    const ZERO: Self = DVec2::ZERO;
    #[inline(always)]
    fn dot(self, other: Self) -> f64 {
        DVec2::dot(self, other)
    }
    #[inline(always)]
    fn norm1(self) -> f64 {
        self.x.abs() + self.y.abs()
    }
    fn cubic_densities(q: [Self; 4], root: f64, largest: f64) -> [f64; BINS + 1] {
        cubic_densities(q.map(|p| p.to_array()), root, largest)
    }
}

#[inline]
fn lerp<V: Vector>(x: V, y: V, t: f64) -> V {
    x * (1.0 - t) + y * t
}

/// The squared chord length (scaled units) below which a chord is taken as a point.
const TINY_CHORD: f64 = 1.0 / (1u128 << 100) as f64;

/// The f32 error of the piece check on the GPU, in units of `u·h·E` (h the piece's
/// parameter length, E the largest difference of consecutive control points): the
/// hodograph blossoms and their sums are off by at most `(10n + 3)·u·E` (times h,
/// which scales them all), the distance arithmetic by `48·u·E`; 128 covers both.
pub const CHECK_ERROR: f64 = 128.0;

/// The bound on the Hausdorff distance between the piece `[a, b]` of the quadratic
/// or cubic with control point differences `e` (`e_i = q_(i+1) − q_i`) and its
/// chord, in units of the piece's parameter length `b − a`, before margins;
/// `unit_error` sets the margin of the "projects within the chord" test, as on the GPU
/// (module docs, "The check").
///
/// The piece's control points relative to its first are sums of the hodograph's
/// blossoms times `b − a` (`B_1 − B_0 = h·g_0`, `B_2 − B_0 = h·(g_0 + g_1)`, `c =
/// B_n − B_0 = h·Σ g_i`, `g_i = f_e(a^(n−1−i), b^i)`), so their f32 error scales
/// with the piece, not with the segment.
fn piece_bound<V: Vector>(e: &[V], a: f64, b: f64, unit_error: f64) -> f64 {
    let mut v = [V::ZERO; 2];
    let c;
    if e.len() == 2 {
        let (g0, g1) = (lerp(e[0], e[1], a), lerp(e[0], e[1], b));
        v[0] = g0;
        c = g0 + g1;
    } else {
        let (a0, a1) = (lerp(e[0], e[1], a), lerp(e[1], e[2], a));
        let (b0, b1) = (lerp(e[0], e[1], b), lerp(e[1], e[2], b));
        let g0 = lerp(a0, a1, a);
        let g1 = lerp(a0, a1, b);
        let g2 = lerp(b0, b1, b);
        v[0] = g0;
        v[1] = g0 + g1;
        c = v[1] + g2;
    }
    distance_bound(&v[..e.len() - 1], c, unit_error)
}

/// The Hausdorff bound for a piece whose interior control points relative to its
/// first are `v` and whose chord is `c` (module docs), with `unit_error` the
/// absolute error of those vectors as computed on the GPU (it sets the margin of the
/// projection test).
fn distance_bound<V: Vector>(v: &[V], c: V, unit_error: f64) -> f64 {
    let l2 = c.dot(c);
    let u = super::budget::UNIT_ROUNDOFF;
    // Upper bounds of |c| and |v| without square roots (1-norms).
    let length = c.norm1();
    // A chord below 2^-50 (c is the chord over the piece's length, in the
    // segment's scaled units) is taken as a point: λ = 0, the distance to its
    // start (1/|c|² stays finite).
    let chord = l2 > TINY_CHORD;
    let inverse = if chord { 1.0 / l2 } else { 0.0 };
    let mut inside = chord;
    let mut lambda = [0.0f64; 2];
    for (l, v) in lambda.iter_mut().zip(v) {
        let s = v.dot(c);
        // λ = s/|c|² is within m/|c|² of the exact one: the vectors' errors through
        // ∂λ/∂v = 1/|c| and |∂λ/∂c| ≤ (|v|/|c| + 2)/|c|, and the arithmetic of s
        // and |c|² (8u·|c|(|c| + |v|)); so s is compared with m and |c|² − m.
        let reach = v.norm1();
        let m = unit_error * (3.0 * length + reach) + 8.0 * u * length * (length + reach);
        inside &= s >= m && s <= l2 - m;
        *l = s * inverse;
    }
    let v_and_lambda = v.iter().zip(lambda);
    if !inside {
        // The hull's distance to the chord.
        return v_and_lambda
            .map(|(v, l)| (*v - c * l.clamp(0.0, 1.0)).length())
            .fold(0.0, max);
    }
    let w0 = (v[0] - c * lambda[0]).length();
    if v.len() == 1 {
        return 0.5 * w0;
    }
    let w1 = (v[1] - c * lambda[1]).length();
    // max over t of 3t(1−t)((1−t)A + tB) is convex in (A, B) along any ray, so
    // at most 4/9·max + (3/4 − 4/9)·min.
    4.0 / 9.0 * max(w0, w1) + 11.0 / 36.0 * min(w0, w1)
}

/// `f64::max` without its branches (which pieces of random curves mispredict):
/// the same value for every pair but ±0 (either is a maximum) — and the lengths
/// here are never −0.
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b || b.is_nan() { a } else { b }
}

/// `f64::min` likewise.
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b || b.is_nan() { a } else { b }
}

/// The piece `[a, b]` (2^-24 units) against τ: its bound with the margin and the
/// f32 error, over τ. `largest` is E, the largest `|e_i|`.
fn piece_ratio<V: Vector>(e: &[V], largest: f64, a: u32, b: u32, tau: f64) -> f64 {
    let grid = 1.0 / ONE as f64;
    let h = (b - a) as f64 * grid;
    let unit_error = CHECK_ERROR * super::budget::UNIT_ROUNDOFF * largest;
    let d = piece_bound(e, a as f64 * grid, b as f64 * grid, unit_error);
    (d * MARGIN + unit_error) * h / tau
}

/// The pieces that the piece `[a, b]` (2^-24 units), whose ratio is `ratio`, needs:
/// its bound has a part quadratic in its length (the curve's, `r2`) and a part
/// linear in it (the check's f32 error, `r1 = 128·u·E·h/τ`), so m pieces of it have
/// ratios about `r2/m² + r1/m`, and `m = (r1 + sqrt(r1² + 4·r2))/2` makes that 1.
/// (The square root of the ratio, which assumes the quadratic part alone, is too
/// few where the error's part leads, on straight segments and at fine tolerances:
/// a round then plans too few pieces where the last were long, fails again, and
/// ten rounds can end at the uniform count, as 1,496 pieces where 12 do for
/// `[[0,0],[1000,0],[0,0],[1000,0]]` at 1e-3 on the GPU.)
fn piece_mass(largest: f64, a: u32, b: u32, tau: f64, ratio: f64) -> f64 {
    let h = (b - a) as f64 / ONE as f64;
    let r1 = CHECK_ERROR * super::budget::UNIT_ROUNDOFF * largest * h / tau;
    let r2 = max(ratio - r1, 0.0);
    0.5 * (r1 + (r1 * r1 + 4.0 * r2).sqrt())
}

/// `|Q''⊥(t)|`, the part of Q'' normal to the tangent, for a quadratic or cubic.
/// Where the tangent vanishes inside the segment, all of `|Q''|` (a piece across
/// a cusp is as far from its chord as `|Q''|` makes it); at an end, 0: there the
/// tangent's limit is the direction of Q'' itself, and a piece that starts there is only
/// as far from its chord as its inside makes it (so a straight segment whose
/// speed vanishes at its ends, as an SVG line drawn as a cubic with its control
/// points on its ends, has no density, and takes one piece).
///
/// Below the rounding noise both are zero, on both backends: a tangent shorter
/// than [`NOISE`]`·u·E` (E the largest control point difference, in the scaled
/// units) counts as vanishing, and a normal part within `NOISE·u·(E + |Q''| +
/// E·|Q''|/|Q'|)` as none. Those bound what the GPU's f32 arithmetic makes of
/// Q', Q'' and the projection, and the curvature that rounding the control points
/// to f32 gives a straight segment. So a segment straight to within f32 has no
/// density on either backend (before, one backend's noise placed its pieces, and
/// the other's elsewhere: of 2,000 degenerate segments a new-user trial counted,
/// 177 took other counts on the two, some ten times as many). The densities only
/// guide the placement, and every piece is still checked; on a piece of length h
/// the curvature this hides bends it from its chord by at most h²/8 of the
/// floor, a small multiple of the check's own f32 error term (128·u·E·h) where h
/// is short.
#[inline]
fn normal_curvature<V: Vector>(q: &[V], t: f64, largest: f64) -> f64 {
    let (d1, d2) = derivatives(q, t);
    let tt = d1.dot(d1);
    let noise = NOISE * super::budget::UNIT_ROUNDOFF;
    let still = noise * largest;
    if tt > still * still {
        let normal = (d2 - d1 * (d2.dot(d1) / tt)).length();
        let d2_length = d2.length();
        let floor = noise * (largest + d2_length + largest * d2_length / tt.sqrt());
        if normal > floor { normal } else { 0.0 }
    } else if t == 0.0 || t == 1.0 {
        // At an end the tangent's limit is the direction of Q'' itself: no normal part.
        0.0
    } else {
        d2.length()
    }
}

/// The multiple of `u·E` below which a tangent counts as vanishing, and the
/// multiple of `u·(E + |Q''| + E·|Q''|/|Q'|)` below which a normal part of Q''
/// counts as none, in the density: a segment straight to within the f32 rounding
/// of its points has none (module docs, "Placement").
pub const NOISE: f64 = 256.0;

/// `Q'(t)` and `Q''(t)` of a quadratic or cubic.
#[inline]
fn derivatives<V: Vector>(q: &[V], t: f64) -> (V, V) {
    let s = 1.0 - t;
    if q.len() == 3 {
        let (e0, e1) = (q[1] - q[0], q[2] - q[1]);
        ((e0 * s + e1 * t) * 2.0, (e1 - e0) * 2.0)
    } else {
        let (e0, e1, e2) = (q[1] - q[0], q[2] - q[1], q[3] - q[2]);
        (
            (e0 * (s * s) + e1 * (2.0 * s * t) + e2 * (t * t)) * 3.0,
            ((e1 - e0) * s + (e2 - e1) * t) * 6.0,
        )
    }
}

/// The density at the bin edges, `sqrt(|Q''⊥(i/BINS)| / 8)·root`. A cubic's
/// samples come from [`cubic_densities`], the same values side by side.
fn densities<V: Vector>(q: &[V], root: f64, largest: f64) -> [f64; BINS + 1] {
    if q.len() == 4 {
        return V::cubic_densities([q[0], q[1], q[2], q[3]], root, largest);
    }
    std::array::from_fn(|i| {
        (normal_curvature(q, i as f64 / BINS as f64, largest) * 0.125).sqrt() * root
    })
}

/// [`densities`] of a cubic: [`normal_curvature`]'s operations in its order, one
/// coordinate at a time and its branch as a choice of values, so that the compiler
/// computes two samples at once (the divisions and roots are most of the
/// placement's time) — the same values, bit for bit.
#[inline(never)]
fn cubic_densities<const D: usize>(q: [[f64; D]; 4], root: f64, largest: f64) -> [f64; BINS + 1] {
    use std::array::from_fn;
    let e: [[f64; D]; 3] = from_fn(|i| from_fn(|k| q[i + 1][k] - q[i][k]));
    let f: [[f64; D]; 2] = from_fn(|i| from_fn(|k| e[i + 1][k] - e[i][k]));
    // x·y summed in coordinate order, from the first product (not from 0.0).
    let dot = |x: &[f64; D], y: &[f64; D]| (1..D).fold(x[0] * y[0], |s, k| s + x[k] * y[k]);
    let noise = NOISE * super::budget::UNIT_ROUNDOFF;
    let still = noise * largest;
    let mut rho = [0.0f64; BINS + 1];
    for (i, rho) in rho.iter_mut().enumerate() {
        let t = i as f64 / BINS as f64;
        let s = 1.0 - t;
        let (a, b, c) = (s * s, 2.0 * s * t, t * t);
        let d1: [f64; D] = from_fn(|k| 3.0 * (a * e[0][k] + b * e[1][k] + c * e[2][k]));
        let d2: [f64; D] = from_fn(|k| 6.0 * (s * f[0][k] + t * f[1][k]));
        let tt = dot(&d1, &d1);
        let along = dot(&d2, &d1) / tt;
        let normal = tt > still * still;
        let w: [f64; D] = from_fn(|k| if normal { d2[k] - along * d1[k] } else { d2[k] });
        let d2_length = dot(&d2, &d2).sqrt();
        let floor = noise * (largest + d2_length + largest * d2_length / tt.sqrt());
        let w_length = dot(&w, &w).sqrt();
        // (False for NaN, as `normal_curvature`'s test.)
        let above = w_length > floor;
        // (At an end with no tangent, 0; below the noise, 0: `normal_curvature`.)
        let end = i == 0 || i == BINS;
        let curvature = if !normal && end || normal && !above {
            0.0
        } else {
            w_length
        };
        *rho = (curvature * 0.125).sqrt() * root;
    }
    rho
}

/// Per bin, the density of a turn inside it: where the tangents at its two edges
/// point apart (`Q'(a)·Q'(b) < 0`), the tangent turns back inside (a cusp, or a
/// fold of a straight segment, between the samples), and the bin's density is at
/// least a cusp's, `sqrt(|Q''|/8)·root` at the larger `|Q''|` of its edges (what a
/// vanishing tangent at a sample gives it: [`normal_curvature`]); 0 elsewhere.
/// (Without it a fold between the samples has no density at all: `[[0,0],[100,0],
/// [30,0]]` took the uniform count, 66 pieces at 0.01 and 210 at 1e-3; now 27 and
/// 7.)
fn turn_densities<V: Vector>(q: &[V], root: f64) -> [f64; BINS] {
    let at = |i: usize| derivatives(q, i as f64 / BINS as f64);
    let mut out = [0.0f64; BINS];
    let (mut d1, mut d2) = at(0);
    for (i, out) in out.iter_mut().enumerate() {
        let (e1, e2) = at(i + 1);
        if d1.dot(e1) < 0.0 {
            *out = (max(d2.length(), e2.length()) * 0.125).sqrt() * root;
        }
        (d1, d2) = (e1, e2);
    }
    out
}

/// The placement table of a cumulative mass `c` (`c[0] = 0`):
/// `floor(c[i]/c[BINS]·MASS + 1/2)`, non-decreasing (uniform for no mass).
fn quantize(c: &[f64; BINS + 1]) -> [u32; BINS + 1] {
    let mut t = [0u32; BINS + 1];
    let scale = MASS as f64 / c[BINS];
    for i in 1..BINS {
        let x = if c[BINS] > 0.0 {
            c[i] * scale
        } else {
            (i as u32 * MASS) as f64 / BINS as f64
        };
        // (`as u32` truncates toward zero and saturates: for every f64 the same
        // as through `floor`, a library call, for the non-negative values here
        // and the rest alike.)
        t[i] = ((x + 0.5) as u32).clamp(t[i - 1], MASS);
    }
    t[BINS] = MASS;
    t
}

/// The control point differences `e_i = q_(i+1) − q_i` of a quadratic or cubic (the
/// rest zero), and E, the largest `|e_i|`.
fn hodograph<V: Vector>(q: &[V]) -> ([V; 3], f64) {
    let mut e = [V::ZERO; 3];
    let mut largest = 0.0f64;
    for (e, w) in e.iter_mut().zip(q.windows(2)) {
        *e = w[1] - w[0];
        largest = largest.max(e.length());
    }
    (e, largest)
}

/// The piece ratios a failed check keeps for the measuring after it (the rest are
/// computed again): enough for most rounds, little to zero.
const KEPT_RATIOS: usize = 32;

/// The placement of a quadratic or cubic with scaled relative control points `q`,
/// for the scaled tolerance `tau` left to the chords and the segment's uniform piece
/// count `uniform` (> 1), with its piece count: `None` where it takes the uniform
/// count.
pub(crate) fn structure(q: &[DVec3], tau: f64, uniform: u64) -> Option<(Placement, u32)> {
    debug_assert!(matches!(q.len(), 3 | 4));
    if q.iter().all(|p| p.z == 0.0) {
        let planar: [DVec2; 4] =
            std::array::from_fn(|i| q.get(i).map_or(DVec2::ZERO, |p| p.truncate()));
        return structure_in(&planar[..q.len()], tau, uniform);
    }
    structure_in(q, tau, uniform)
}

/// [`structure`] in `V`'s dimension.
fn structure_in<V: Vector>(q: &[V], tau: f64, uniform: u64) -> Option<(Placement, u32)> {
    let (e, largest) = hodograph(q);
    let e = &e[..q.len() - 1];
    // The planned density, cumulative at the samples, in pieces.
    let mut table = [0.0f64; BINS + 1];
    let root = 1.0 / tau.sqrt();
    // The densities first (independent samples, which the processor overlaps),
    // then their running upper sum (module docs, "Placement").
    let rho = densities(q, root, largest);
    let turns = turn_densities(q, root);
    // (The running sum in a register: through the table, each step waited on
    // the store before it.)
    let mut sum = 0.0;
    for i in 1..=BINS {
        sum += max(max(rho[i - 1], rho[i]), turns[i - 1]) / BINS as f64;
        table[i] = sum;
    }
    if !table[BINS].is_finite() {
        return None;
    }
    // After a failure at N pieces, the next placement has at least N (a second
    // failure at N: N + max(1, N/GROWTH)).
    let mut least = 1u32;
    for round in 0..ROUNDS {
        let bias = if round == 0 { BIAS } else { 1.0 };
        let planned = (table[BINS] * bias).ceil().max(least as f64);
        if planned >= uniform as f64 {
            return None;
        }
        let pieces = planned as u32;
        let placement = Placement::from_table(&quantize(&table));
        // Check every piece, stopping at the first that fails; the first
        // KEPT_RATIOS ratios are kept for the measuring below.
        let mut kept = [0.0f64; KEPT_RATIOS];
        let mut checked = 0;
        let passed = placement.pieces(pieces).all(|(a, b)| {
            let ratio = piece_ratio(e, largest, a, b, tau);
            if let Some(r) = kept.get_mut(checked) {
                *r = ratio;
            }
            checked += 1;
            ratio <= 1.0
        });
        if passed {
            return Some((placement, pieces));
        }
        least = if least == pieces {
            pieces + (pieces / GROWTH).max(1)
        } else {
            pieces
        };
        // Measure every piece's mass (the pieces it would need: `piece_mass`)
        // into the next table.
        let mut bins = [0.0f64; BINS];
        for (k, (a, b)) in placement.pieces(pieces).enumerate() {
            let ratio = match kept.get(k) {
                Some(&r) if k < checked => r,
                _ => piece_ratio(e, largest, a, b, tau),
            };
            spread(&mut bins, a, b, piece_mass(largest, a, b, tau, ratio));
        }
        table[0] = 0.0;
        let mut sum = 0.0;
        for (t, b) in table[1..].iter_mut().zip(bins) {
            sum += b;
            *t = sum;
        }
        if !table[BINS].is_finite() {
            return None;
        }
    }
    None
}

/// The largest ratio of the piece check (the bound with its margins over τ: a
/// piece passes at 1 or less) over the pieces between consecutive `parameters`
/// (2^-24 units) of a quadratic or cubic `segment` at `options`' tolerance: the
/// reference's check applied to another placement (the tests check the GPU's with
/// it). `None` for other degrees, and where the tolerance is too fine.
#[doc(hidden)]
pub fn worst_ratio(
    segment: &crate::Segment,
    options: &crate::TessellationOptions,
    parameters: &[u32],
) -> Option<f64> {
    use super::budget;
    let p = budget::prepare(segment).ok()?;
    if !has_structure(p.degree) {
        return None;
    }
    let b = budget::bound(&p, crate::Subdivision::Adaptive);
    let tau = budget::chord_tolerance(&b, budget::tolerance_f32(options.tolerance) as f64);
    if tau.is_nan() || tau <= 0.0 {
        return None;
    }
    let q = budget::scaled_points(&p, b.exponent);
    let (e, largest) = hodograph(&q[..=p.degree]);
    let e = &e[..p.degree];
    Some(
        parameters
            .windows(2)
            .map(|w| piece_ratio(e, largest, w[0], w[1], tau))
            .fold(0.0, f64::max),
    )
}

/// Adds `mass`, spread evenly over `[a, b]` (2^-24 units), to the bins.
fn spread(bins: &mut [f64; BINS], a: u32, b: u32, mass: f64) {
    let per = mass / (b - a) as f64;
    let mut at = a;
    while at < b {
        let i = (at / BIN) as usize;
        let stop = ((i as u32 + 1) * BIN).min(b);
        bins[i] += per * (stop - at) as f64;
        at = stop;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tessellate::xorshift as numbers;

    #[test]
    fn within_is_the_exact_floor() {
        let mut next = numbers(7);
        for _ in 0..10_000 {
            let w = (next() % MASS as u64) as u32 + 1;
            let d = (next() % w as u64) as u32;
            assert_eq!(within(d, w) as u64, (d as u64 * BIN as u64) / w as u64);
            // At most BIN − 1 (inside its bin).
            assert!(within(d, w) < BIN);
        }
    }

    #[test]
    fn breakpoints_increase_from_zero_to_one_on_any_table() {
        for (k, n) in [(1, 3), (2, 3), (5, 7), (999, 1000)] {
            let t = uniform_parameter(k, n) as f32 / ONE as f32;
            assert_eq!(t, super::super::budget::parameter(k, n));
        }
        let mut next = numbers(11);
        for _ in 0..500 {
            // A random non-decreasing table, empty bins included.
            let mut c = [0.0f64; BINS + 1];
            for i in 1..=BINS {
                let step = if next() % 4 == 0 {
                    0.0
                } else {
                    (next() % 1000) as f64
                };
                c[i] = c[i - 1] + step;
            }
            let placement = Placement::from_table(&quantize(&c));
            assert!(!placement.is_uniform());
            let pieces = 1 + (next() % ADAPTIVE_PIECES) as u32;
            let mut previous = None;
            placement.for_each_parameter(pieces, |t| {
                match previous {
                    None => assert_eq!(t, 0),
                    Some(p) => assert!(t > p, "{t} after {p} ({pieces} pieces)"),
                }
                previous = Some(t);
            });
            assert_eq!(previous, Some(ONE));
            // One at a time (`parameter`, each mass divided afresh), the same
            // values as in order (`for_each_parameter`, the masses stepped) and as
            // the count's pieces.
            let mut all = Vec::new();
            placement.for_each_parameter(pieces, |t| all.push(t));
            for (k, &t) in all.iter().enumerate() {
                assert_eq!(placement.parameter(k as u32, pieces), t, "{k} of {pieces}");
            }
            let stepped: Vec<(u32, u32)> = placement.pieces(pieces).collect();
            let windows: Vec<(u32, u32)> = all.windows(2).map(|w| (w[0], w[1])).collect();
            assert_eq!(stepped, windows, "{pieces} pieces");
        }
    }

    #[test]
    fn a_flat_table_places_uniform_pieces() {
        let c: [f64; BINS + 1] = core::array::from_fn(|i| i as f64);
        let placement = Placement::from_table(&quantize(&c));
        for pieces in [2u32, 3, 10, 32, 100] {
            for k in 0..=pieces {
                let t = placement.parameter(k, pieces) as f64 / ONE as f64;
                assert!(
                    (t - k as f64 / pieces as f64).abs() < 1e-4,
                    "{k}/{pieces}: {t}"
                );
            }
        }
        let mut u = Vec::new();
        Placement::UNIFORM.for_each_parameter(2, |p| u.push(p));
        assert_eq!(u, vec![0, 1 << 23, ONE]);
    }

    #[test]
    fn the_cubic_densities_are_the_normal_curvature_bit_for_bit() {
        // Random cubics in 2D and 3D, and degenerate ones (coincident points, a
        // vanishing tangent at an end or in the middle, a line): each sample equal
        // to the one-at-a-time formula's, bits and all.
        let mut next = numbers(5);
        // Full mantissas, so that every rounding shows.
        let mut coordinate = || (next() >> 11) as f64 / (1u64 << 53) as f64 * 62.0 - 31.0;
        let mut cubics: Vec<[DVec3; 4]> = (0..2000)
            .map(|k| {
                std::array::from_fn(|_| {
                    let z = if k % 2 == 0 { 0.0 } else { coordinate() };
                    DVec3::new(coordinate(), coordinate(), z)
                })
            })
            .collect();
        let (a, b) = (DVec3::new(1.0, 2.0, 0.0), DVec3::new(-3.0, 0.5, 0.0));
        cubics.extend([
            [a, a, b, b],
            [a, a, a, b],
            [a, b, b, a],
            [a, a, a, a],
            [a, b, a, b],
        ]);
        for q in cubics {
            let root = 0.75;
            let largest = hodograph(&q).1;
            let rho = DVec3::cubic_densities(q, root, largest);
            // A planar cubic's densities through DVec2 are the same bits.
            let planar = q.map(|p| p.truncate());
            let rho_2d = (q.iter().all(|p| p.z == 0.0))
                .then(|| DVec2::cubic_densities(planar, root, largest));
            for (i, r) in rho.iter().enumerate() {
                let one =
                    (normal_curvature(&q, i as f64 / BINS as f64, largest) * 0.125).sqrt() * root;
                assert_eq!(
                    r.to_bits(),
                    one.to_bits(),
                    "{q:?} at {i}: {r} against {one}"
                );
                if let Some(rho_2d) = rho_2d {
                    assert_eq!(r.to_bits(), rho_2d[i].to_bits(), "{q:?} in 2D at {i}");
                }
            }
        }
    }

    #[test]
    fn a_planar_segment_is_placed_in_2d_as_in_3d() {
        // Random quadratics and cubics with z = 0 (and −0): the 2D path's
        // placements, piece counts and every check the same as the 3D path's.
        let mut next = numbers(11);
        let mut coordinate = || (next() >> 11) as f64 / (1u64 << 53) as f64 * 62.0 - 31.0;
        let mut placed = 0;
        for k in 0..3000 {
            let n = 3 + k % 2;
            let z = if k % 3 == 0 { -0.0 } else { 0.0 };
            let q: Vec<DVec3> = (0..n)
                .map(|_| DVec3::new(coordinate(), coordinate(), z))
                .collect();
            let planar: Vec<DVec2> = q.iter().map(|p| p.truncate()).collect();
            for tau in [0.25, 0.01, 1e-4] {
                let in_3d = structure_in(&q, tau, ADAPTIVE_PIECES);
                assert_eq!(
                    in_3d,
                    structure_in(&planar, tau, ADAPTIVE_PIECES),
                    "{q:?} at {tau}"
                );
                assert_eq!(in_3d, structure(&q, tau, ADAPTIVE_PIECES));
                placed += usize::from(in_3d.is_some());
                let (e3, l3) = hodograph(&q);
                let (e2, l2) = hodograph(&planar);
                assert_eq!(l3.to_bits(), l2.to_bits());
                for (a, b) in [(0, ONE), (ONE / 3, ONE / 2), (ONE - 7, ONE)] {
                    let r3 = piece_ratio(&e3[..n - 1], l3, a, b, tau);
                    let r2 = piece_ratio(&e2[..n - 1], l2, a, b, tau);
                    assert_eq!(r3.to_bits(), r2.to_bits(), "{q:?} on [{a}, {b}]");
                }
            }
        }
        // Most of them get a placement (the test compares placements, not only
        // their absence).
        assert!(placed > 6000, "{placed} placed");
    }

    #[test]
    fn the_piece_bound_is_exact_for_a_parabola_and_sees_a_turn_back() {
        // y = x² over [−1, 1]: control points (−1, 1), (0, −1), (1, 1); the distance
        // to the chord y = 1 is 1 at the apex: the bound, 1/2 of the control offset 2.
        let v = [DVec3::new(1.0, -2.0, 0.0)];
        assert_eq!(distance_bound(&v, DVec3::new(2.0, 0.0, 0.0), 0.0), 1.0);
        // A collinear cubic that runs past its end and back (0, 3, 3, 1): the
        // overshoot counts.
        let back = [DVec3::new(3.0, 0.0, 0.0), DVec3::new(3.0, 0.0, 0.0)];
        assert_eq!(distance_bound(&back, DVec3::X, 0.0), 2.0);
        // A symmetric cubic arch: 3/4 of the control offset.
        let arch = [DVec3::new(1.0, 1.0, 0.0), DVec3::new(2.0, 1.0, 0.0)];
        assert_eq!(distance_bound(&arch, DVec3::new(3.0, 0.0, 0.0), 0.0), 0.75);
    }

    #[test]
    fn the_piece_bound_holds_by_dense_sampling() {
        // Random cubic and quadratic pieces: the curve's distance to the chord, and
        // the chord's to the curve, sampled densely, never exceed the bound.
        let mut next = numbers(3);
        let mut coordinate = || (next() % 2001) as f64 / 100.0 - 10.0;
        let mut worst = 0.0f64;
        for trial in 0..400 {
            let n = 2 + trial % 2;
            let q: Vec<DVec3> = (0..=n)
                .map(|_| DVec3::new(coordinate(), coordinate(), 0.0))
                .collect();
            let e: Vec<DVec3> = q.windows(2).map(|w| w[1] - w[0]).collect();
            let (a, b) = (0.25, 0.625);
            let h = b - a;
            let bound = piece_bound(&e, a, b, 0.0) * h;
            let curve = |t: f64| {
                let mut p = q.clone();
                for r in 1..=n {
                    for i in 0..=n - r {
                        p[i] = lerp(p[i], p[i + 1], t);
                    }
                }
                p[0]
            };
            let (ca, cb) = (curve(a), curve(b));
            let to_chord = |x: DVec3| {
                let c = cb - ca;
                let l = ((x - ca).dot(c) / c.dot(c)).clamp(0.0, 1.0);
                (x - ca - l * c).length()
            };
            let samples: Vec<DVec3> = (0..=800).map(|j| curve(a + h * j as f64 / 800.0)).collect();
            // A chord point's distance to the nearest sample exceeds its distance to
            // the curve by at most half the largest gap between samples.
            let gap = samples
                .windows(2)
                .map(|w| (w[1] - w[0]).length())
                .fold(0.0, f64::max);
            for (j, p) in samples.iter().enumerate() {
                let d = to_chord(*p);
                let x = ca + (cb - ca) * (j as f64 / 800.0);
                let back = samples
                    .iter()
                    .map(|s| (*s - x).length())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d <= bound * (1.0 + 1e-12) + 1e-12,
                    "trial {trial}: {d} > {bound}"
                );
                assert!(
                    back <= bound + gap / 2.0,
                    "trial {trial}: chord point {back} > {bound}"
                );
                worst = worst.max(d / bound.max(1e-300));
            }
        }
        assert!(worst > 0.5, "the bound is tight somewhere: {worst}");
    }
}
