//! Tessellation: options, the error bound, the CPU reference tessellator and the
//! output types (DESIGN.md §5). The GPU tessellator is in [`gpu`].

pub mod adaptive;
pub mod budget;
mod cpu;
pub mod gpu;

pub use budget::{finest_tolerance, finest_tolerance_within, parameter};
// The input and output forms both backends take.
#[doc(hidden)]
pub use cpu::largest;
pub use cpu::{
    tessellate_cpu, tessellate_cpu_f32_into, tessellate_cpu_into, tessellate_cpu_vertices_into,
};
pub use gpu::{BezierF32, VertexLayout};

use glam::DVec3;

use crate::curve::{Bezier, Curve, Hermite};
use crate::error::{Error, Result};

/// Highest Bézier degree the tessellators take (8 control points).
pub const MAX_DEGREE: usize = 7;

/// Default `max_level`: 2^16 pieces per segment, 65,537 vertices (1 MiB of output).
pub const DEFAULT_MAX_LEVEL: u32 = 16;

/// Default `max_vertices`: 2^28 vertices (4 GiB of vec4 output) per call.
pub const DEFAULT_MAX_VERTICES: u64 = 1 << 28;

/// The highest `max_level` accepted (2^24 pieces per segment).
pub const LEVEL_LIMIT: u32 = 24;

/// How many pieces a segment is cut into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Subdivision {
    /// `2^L` pieces, `L = ceil(log2(sqrt(max|Q''| / (8·tol))))`, with `tol` the
    /// tolerance less the bound on the written vertices' f32 error (DESIGN.md
    /// §5: a tolerance near what f32 resolves at the segment's coordinates takes
    /// more pieces).
    #[default]
    Pow2,
    /// `N = ceil(sqrt(max|Q''| / (8·tol)))` pieces (lyon_geom's count), `tol` as
    /// in `Pow2` (the f32 error bound a little larger: each vertex's parameter is
    /// rounded too).
    Exact,
    /// Pieces placed where the curve bends, each checked: the tolerance is a
    /// Hausdorff distance between each segment and its polyline, not a parametric
    /// one ([`adaptive`]).
    Adaptive,
}

/// Options shared by the CPU and GPU tessellators.
///
/// # The guarantee
///
/// For every segment of a batch, every piece of the output polyline — the chord
/// between two consecutive vertices **as written** (f32), `V_k` at parameter `t_k`
/// and `V_(k+1)` at `t_(k+1)`, both as written — stays within `tolerance` of the
/// exact curve (f64, from the input as given) at the same parameter:
/// `|Q(t) − L(t)| ≤ tolerance` for `t ∈ [t_k, t_(k+1)]`, `L` the linear
/// interpolation of the two vertices. This is a parametric distance (it bounds the
/// Hausdorff distance too). It holds for `pow2` and `exact`, on both backends, for
/// Bézier degrees 1–7 and cubic Hermite segments, 2D and 3D; it also holds with the
/// exact parameters `k/N` in place of the written ones.
///
/// In [`Subdivision::Adaptive`] mode the pieces are placed where the curve bends and
/// the tolerance bounds the Hausdorff distance instead: every point of the curve
/// between `t_k` and `t_(k+1)` is within `tolerance` of the chord `V_k V_(k+1)`, and
/// every point of the chord within `tolerance` of that part of the curve — proved
/// piece by piece by the count ([`adaptive`]), on both backends, which agree on the
/// piece counts but at rare ties.
///
/// The subdivision is chosen for the tolerance minus a bound on the f32 error of the
/// written vertices (DESIGN.md §5, [`budget::bound`]), the same on both backends.
/// Where that bound reaches the tolerance — the tolerance is below what f32
/// coordinates of that magnitude can resolve — the call fails with
/// [`Error::ToleranceTooFine`] naming the segment and the finest tolerance it
/// allows ([`finest_tolerance`]); where it would need more than `max_level`, with
/// [`Error::LevelExceeded`] ([`finest_tolerance_within`] gives the finest tolerance a
/// `max_level` keeps). Never a silent violation.
///
/// The first and last vertex of every segment are its end points rounded to f32 (bit
/// for bit, `t` exactly 0 and 1), so segments that share an end point share the
/// vertex. Parameters are `k/N` rounded to the nearest multiple of 2^-24
/// ([`parameter`]); in adaptive mode, multiples of 2^-24 placed by the count
/// ([`adaptive::Placement`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TessellationOptions {
    /// Largest allowed distance between the curve and its chords (same units as the
    /// coordinates); at least `f32::MIN_POSITIVE` and at most `f32::MAX` (the GPU
    /// computes in f32; both backends take the same range).
    pub tolerance: f64,
    /// Power-of-two or exact piece counts.
    pub subdivision: Subdivision,
    /// Highest level (pow2) or `2^max_level` pieces (exact and adaptive); a segment
    /// needing more is an [`Error::LevelExceeded`], never under-sampled.
    pub max_level: u32,
    /// The most vertices one call may produce ([`DEFAULT_MAX_VERTICES`]): checked
    /// after counting and before any output is allocated, on both backends; more is
    /// an [`Error::VertexBudget`] naming the total and the largest segments.
    pub max_vertices: u64,
}

impl TessellationOptions {
    /// Pow2 subdivision at `tolerance` with [`DEFAULT_MAX_LEVEL`].
    pub fn new(tolerance: f64) -> Result<Self> {
        if !tolerance.is_finite() || tolerance <= 0.0 {
            return Err(Error::InvalidArgument(format!(
                "tolerance must be finite and > 0, got {}",
                crate::Readable(tolerance)
            )));
        }
        if !(f32::MIN_POSITIVE as f64..=f32::MAX as f64).contains(&tolerance) {
            return Err(Error::InvalidArgument(format!(
                "tolerance must be between {:e} and {:e} (the f32 range), got {}",
                // (As the f64s they are: f32's shortest digits, 3.4028235e38, read
                // back above f32::MAX.)
                f32::MIN_POSITIVE as f64,
                f32::MAX as f64,
                crate::Readable(tolerance)
            )));
        }
        Ok(TessellationOptions {
            tolerance,
            subdivision: Subdivision::Pow2,
            max_level: DEFAULT_MAX_LEVEL,
            max_vertices: DEFAULT_MAX_VERTICES,
        })
    }

    /// The same options with another subdivision mode.
    pub fn with_subdivision(mut self, subdivision: Subdivision) -> Self {
        self.subdivision = subdivision;
        self
    }

    /// The same options with another `max_level` (at most [`LEVEL_LIMIT`]).
    pub fn with_max_level(mut self, max_level: u32) -> Result<Self> {
        if max_level > LEVEL_LIMIT {
            return Err(Error::InvalidArgument(format!(
                "max_level must be at most {LEVEL_LIMIT}, got {max_level}"
            )));
        }
        self.max_level = max_level;
        Ok(self)
    }

    /// The same options with another vertex budget.
    pub fn with_max_vertices(mut self, max_vertices: u64) -> Self {
        self.max_vertices = max_vertices;
        self
    }

    pub(crate) fn validate(&self) -> Result<()> {
        Self::new(self.tolerance)?.with_max_level(self.max_level)?;
        Ok(())
    }
}

/// The subdivision level `L ≥ 0`: the least L with `4^L ≥ max|Q''| / (8·tol)`, i.e.
/// `ceil(log2(sqrt(max|Q''| / (8·tol))))` computed without rounding trouble
/// (powers of 4 are exact in f64). Not clamped; saturates at 1024 for infinite input.
pub fn level_for(max_second_derivative: f64, tolerance: f64) -> u32 {
    level_for_ratio(max_second_derivative / (8.0 * tolerance))
}

/// The least `L ≥ 0` with `4^L ≥ r` (0 for NaN, 1024 for infinite `r`).
pub fn level_for_ratio(r: f64) -> u32 {
    if r.is_nan() || r <= 1.0 {
        return 0;
    }
    if !r.is_finite() {
        return 1024;
    }
    // r > 1 is normal: r = (1 + m/2^52)·2^b with b ≥ 0. The least k with 2^k ≥ r
    // is b for m = 0 (r a power of two) and b + 1 otherwise; 4^L ≥ r exactly when
    // 2L ≥ k, so L = ceil(k/2). (Without the loops of a log2 estimate, whose
    // branches a batch of random ratios mispredicts.)
    let bits = r.to_bits();
    let b = ((bits >> 52) & 0x7ff) as u32 - 1023;
    let k = b + u32::from(bits & ((1u64 << 52) - 1) != 0);
    k.div_ceil(2)
}

/// The exact piece count `N = max(1, ceil(sqrt(max|Q''| / (8·tol))))`: the least
/// N ≥ 1 with `N² ≥ max|Q''| / (8·tol)`. Saturates at `u64::MAX` for infinite input.
pub fn pieces_for(max_second_derivative: f64, tolerance: f64) -> u64 {
    let r = max_second_derivative / (8.0 * tolerance);
    if r.is_nan() || r <= 1.0 {
        return 1;
    }
    if !r.is_finite() || r >= 1e36 {
        return u64::MAX;
    }
    let mut n = r.sqrt().ceil() as u64;
    while (n as f64) * (n as f64) < r {
        n += 1;
    }
    while n > 1 && ((n - 1) as f64) * ((n - 1) as f64) >= r {
        n -= 1;
    }
    n
}

/// One segment of a batch.
#[derive(Debug, Clone, PartialEq)]
pub enum Segment {
    /// A Bézier segment of degree 1–7.
    Bezier(Bezier),
    /// A cubic Hermite segment.
    Hermite(Hermite),
}

impl From<Bezier> for Segment {
    fn from(b: Bezier) -> Self {
        Segment::Bezier(b)
    }
}

impl From<Hermite> for Segment {
    fn from(h: Hermite) -> Self {
        Segment::Hermite(h)
    }
}

impl Segment {
    /// Polynomial degree (3 for Hermite).
    pub fn degree(&self) -> usize {
        match self {
            Segment::Bezier(b) => b.degree(),
            Segment::Hermite(_) => 3,
        }
    }

    /// The first and last points, `Q(0)` and `Q(1)`, as given.
    pub fn end_points(&self) -> (DVec3, DVec3) {
        match self {
            Segment::Bezier(b) => {
                let p = b.control_points();
                (p[0], p[p.len() - 1])
            }
            Segment::Hermite(h) => (h.p0, h.p1),
        }
    }

    /// The point at t.
    pub fn eval(&self, t: f64) -> DVec3 {
        match self {
            Segment::Bezier(b) => b.eval(t),
            Segment::Hermite(h) => h.eval(t),
        }
    }

    /// The bound on `max|Q''|` over `[0, 1]` of the curve in f64: exact from the
    /// power coefficients up to degree 3 and for Hermite, the second-difference
    /// bound `n(n−1)·max|Pi − 2P(i+1) + P(i+2)|` above. (The tessellators count
    /// from [`budget::bound`], the same bound on their f32 form with its margins.)
    pub fn max_second_derivative(&self) -> f64 {
        match self {
            Segment::Bezier(b) => b.max_second_derivative(),
            Segment::Hermite(h) => h.max_second_derivative(),
        }
    }

    /// The geometry vectors as stored (control points, or `[P0, P1, T0, T1]`) copied
    /// into `out`; returns how many.
    pub fn geometry_into(&self, out: &mut [DVec3; MAX_DEGREE + 1]) -> usize {
        match self {
            Segment::Bezier(b) => {
                let p = b.control_points();
                let n = p.len().min(out.len());
                out[..n].copy_from_slice(&p[..n]);
                n
            }
            Segment::Hermite(h) => {
                out[..4].copy_from_slice(&h.geometry());
                4
            }
        }
    }

    /// Checks the segment itself: degree ≤ 7, and geometry (a Hermite segment's
    /// points and tangents) that is finite and within the f32 range. The
    /// tessellators also need the Bézier control points (a Hermite segment's
    /// converted) within [`budget::MAX_COORDINATE`], just below `f32::MAX`, which
    /// [`budget::prepare`] checks.
    pub fn validate(&self) -> Result<()> {
        // The geometry where it is (no copy: this runs for every segment packed).
        let hermite;
        let geometry: &[DVec3] = match self {
            Segment::Bezier(b) => {
                if b.degree() > MAX_DEGREE {
                    return Err(Error::DegreeTooHigh {
                        operation: "tessellation",
                        max: MAX_DEGREE,
                        got: b.degree(),
                    });
                }
                b.control_points()
            }
            Segment::Hermite(h) => {
                hermite = h.geometry();
                &hermite
            }
        };
        for (i, v) in geometry.iter().enumerate() {
            let what = || match self {
                Segment::Bezier(_) => format!("control point {i}"),
                Segment::Hermite(_) => format!("Hermite {}", ["p0", "p1", "t0", "t1"][i]),
            };
            if !v.is_finite() {
                return Err(Error::NonFinite { what: what() });
            }
            if !v.as_vec3().is_finite() {
                return Err(Error::OutOfRange { what: what() });
            }
        }
        Ok(())
    }
}

/// The cores available to this process (1 where it cannot be told).
pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs `work` on each item, on scoped threads when there is more than one,
/// results in item order; a panic in a thread is resumed here.
pub(crate) fn run_parallel<I: Send, R: Send>(
    items: Vec<I>,
    work: impl Fn(I) -> R + Sync,
) -> Vec<R> {
    if items.len() <= 1 {
        return items.into_iter().map(&work).collect();
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .into_iter()
            .map(|item| scope.spawn(|| work(item)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// Where one segment's vertices are in [`Tessellation::vertices`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct SegmentRange {
    /// Index of the segment's first vertex.
    pub first: u32,
    /// Number of vertices (pieces + 1).
    pub count: u32,
    /// The pow2 level `L` for this mode's bound: pow2 mode's own in pow2 and
    /// adaptive mode; in exact mode, whose budget for the written vertices' f32
    /// error is a little larger, the level for that budget, which can be one
    /// more than pow2 mode gives the segment.
    pub level: u32,
}

/// A tessellated batch on the CPU.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tessellation {
    /// Vertices `(x, y, z, t)`, `t` the curve parameter, segment after segment in
    /// input order.
    pub vertices: Vec<[f32; 4]>,
    /// One range per input segment, in input order.
    pub segments: Vec<SegmentRange>,
}

impl Tessellation {
    /// The vertices of segment `i`.
    pub fn segment_vertices(&self, i: usize) -> &[[f32; 4]] {
        let r = self.segments[i];
        &self.vertices[r.first as usize..(r.first + r.count) as usize]
    }
}

/// A small deterministic generator for the unit tests (xorshift).
#[cfg(test)]
pub(crate) fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut x = seed;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    }
}

/// Uniform numbers in [0, 1) from [`xorshift`]'s top 53 bits.
#[cfg(test)]
pub(crate) fn unit_numbers(seed: u64) -> impl FnMut() -> f64 {
    let mut next = xorshift(seed);
    move || (next() >> 11) as f64 / (1u64 << 53) as f64
}
