//! Bézier segments of any degree ≥ 1 (DESIGN.md §3).

use glam::DVec3;

use super::Curve;
use super::basis::{
    BEZIER_BASIS, HERMITE_BASIS_INVERSE, Matrix, PowerCubic, bernstein_matrix, binomial,
    geometry_matrix, matrix_columns, power_vector, power_vector_n, trim_matrix_n,
};
use super::hermite::Hermite;
use crate::error::{Error, Result, check_finite, check_interval, check_unit};

/// A Bézier segment of degree `n = control_points.len() − 1 ≥ 1` on `t ∈ [0, 1]`.
/// 2D curves have `z = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct Bezier {
    points: Vec<DVec3>,
}

/// First and second derivatives at both ends of a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndDerivatives {
    /// `Q'` at the start.
    pub start_first: DVec3,
    /// `Q''` at the start.
    pub start_second: DVec3,
    /// `Q'` at the end.
    pub end_first: DVec3,
    /// `Q''` at the end.
    pub end_second: DVec3,
}

impl Bezier {
    /// A segment from its control points; at least two, all finite.
    pub fn new(points: Vec<DVec3>) -> Result<Self> {
        if points.len() < 2 {
            return Err(Error::TooFewPoints { got: points.len() });
        }
        for (i, p) in points.iter().enumerate() {
            if !p.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("control point {i}"),
                });
            }
        }
        Ok(Bezier { points })
    }

    /// A segment from points already known to be at least two (finiteness is the
    /// caller's concern: the tessellators check it per segment).
    pub(crate) fn from_points_unchecked(points: Vec<DVec3>) -> Self {
        debug_assert!(points.len() >= 2);
        Bezier { points }
    }

    /// A segment from coordinate lists of 2 (z = 0) or 3 numbers, all of one dimension.
    pub fn from_coords<P: AsRef<[f64]>>(points: &[P]) -> Result<Self> {
        Self::new(points_from_coords(points)?)
    }

    /// A planar segment from 2D points (z = 0).
    pub fn from_2d(points: &[[f64; 2]]) -> Result<Self> {
        Self::new(points.iter().map(|p| DVec3::new(p[0], p[1], 0.0)).collect())
    }

    /// The control points `P0..Pn`.
    pub fn control_points(&self) -> &[DVec3] {
        &self.points
    }

    /// The de Casteljau triangle at t: row r holds `p(i, r)` for `i = 0..=n−r`;
    /// the last row is the single point `Q(t)`.
    pub fn de_casteljau_triangle(&self, t: f64) -> Vec<Vec<DVec3>> {
        let mut rows = vec![self.points.clone()];
        while let Some(last) = rows.last().filter(|r| r.len() > 1) {
            let next = last.windows(2).map(|w| w[0].lerp(w[1], t)).collect();
            rows.push(next);
        }
        rows
    }

    /// `Q(t)` by de Casteljau's recurrence `p(i,r) = (1−t)p(i,r−1) + t·p(i+1,r−1)`.
    pub fn eval_de_casteljau(&self, t: f64) -> DVec3 {
        de_casteljau_point(&self.points, t)
    }

    /// `Q(t)` as the Bernstein sum `Σ Pi·C(n,i)·tⁱ(1−t)ⁿ⁻ⁱ`.
    pub fn eval_bernstein(&self, t: f64) -> DVec3 {
        let n = self.degree();
        self.points
            .iter()
            .enumerate()
            .fold(DVec3::ZERO, |acc, (i, p)| {
                acc + *p * (binomial(n, i) * t.powi(i as i32) * (1.0 - t).powi((n - i) as i32))
            })
    }

    /// `Q(t)` in matrix form `G·M·T`: glam's `DMat4` for degree ≤ 3 (elevated to a
    /// cubic), the degree-n Bernstein matrix above.
    pub fn eval_matrix(&self, t: f64) -> DVec3 {
        if self.degree() <= 3 {
            let g = geometry_matrix(self.cubic_points());
            (g * BEZIER_BASIS * power_vector(t)).truncate()
        } else {
            let n = self.degree();
            let c = bernstein_matrix(n).apply_to_points(&self.points);
            c.iter()
                .zip(power_vector_n(n, t))
                .fold(DVec3::ZERO, |acc, (c, w)| acc + *c * w)
        }
    }

    /// Power coefficients of any degree, highest power first: `C = G·M_n`.
    pub fn power_coefficients_n(&self) -> Vec<DVec3> {
        bernstein_matrix(self.degree()).apply_to_points(&self.points)
    }

    /// The four control points of this curve as a cubic (degree ≤ 3, elevated).
    fn cubic_points(&self) -> [DVec3; 4] {
        let c = self.elevated_to(3);
        [c.points[0], c.points[1], c.points[2], c.points[3]]
    }

    /// The hodograph `Q'` as a Bézier segment of degree `n − 1` with control points
    /// `n(P(i+1) − Pi)`. A line's hodograph is a constant, returned as the
    /// degenerate line `[d, d]`.
    pub fn hodograph(&self) -> Bezier {
        let d = differences(&self.points);
        if d.len() == 1 {
            Bezier {
                points: vec![d[0], d[0]],
            }
        } else {
            Bezier { points: d }
        }
    }

    /// The k-th derivative with respect to u on a parameter interval `[a, b]`
    /// (`t = (u−a)/(b−a)`): the t-derivative divided by `(b−a)^k`.
    pub fn derivative_on(&self, k: usize, u: f64, a: f64, b: f64) -> Result<DVec3> {
        check_interval(a, b)?;
        check_finite(u, || "parameter u".into())?;
        let h = b - a;
        Ok(self.derivative(k, (u - a) / h) / h.powi(k as i32))
    }

    /// The end derivatives on `[0, 1]` by the endpoint formulas:
    /// `Q'(0) = n(P1−P0)`, `Q'(1) = n(Pn−P(n−1))`,
    /// `Q''(0) = n(n−1)(P2−2P1+P0)`, `Q''(1) = n(n−1)(Pn−2P(n−1)+P(n−2))`.
    pub fn end_derivatives(&self) -> EndDerivatives {
        let p = &self.points;
        let n = self.degree();
        let nf = n as f64;
        let (start_second, end_second) = if n >= 2 {
            let k = nf * (nf - 1.0);
            (
                (p[2] - 2.0 * p[1] + p[0]) * k,
                (p[n] - 2.0 * p[n - 1] + p[n - 2]) * k,
            )
        } else {
            (DVec3::ZERO, DVec3::ZERO)
        };
        EndDerivatives {
            start_first: (p[1] - p[0]) * nf,
            start_second,
            end_first: (p[n] - p[n - 1]) * nf,
            end_second,
        }
    }

    /// The end derivatives with respect to u when the segment lives on `[a, b]`:
    /// first derivatives divided by `b − a`, second by `(b − a)²`.
    pub fn end_derivatives_on(&self, a: f64, b: f64) -> Result<EndDerivatives> {
        check_interval(a, b)?;
        let h = b - a;
        let e = self.end_derivatives();
        Ok(EndDerivatives {
            start_first: e.start_first / h,
            start_second: e.start_second / (h * h),
            end_first: e.end_first / h,
            end_second: e.end_second / (h * h),
        })
    }

    /// The tangent `Q'(t0)` read off a split at `t0 ∈ (0, 1)`:
    /// `n(Ln − L(n−1))/t0 = n(R1 − R0)/(1−t0)`; the better-conditioned side is used
    /// (the left piece for `t0 ≥ 1/2`).
    pub fn tangent_from_split(&self, t0: f64) -> Result<DVec3> {
        check_unit("t0", t0)?;
        if t0 == 0.0 || t0 == 1.0 {
            return Err(Error::OutOfDomain {
                name: "t0",
                value: t0,
                domain: "(0, 1)",
            });
        }
        let (left, right) = self.split_at(t0)?;
        let n = self.degree();
        let nf = n as f64;
        Ok(if t0 >= 0.5 {
            (left.points[n] - left.points[n - 1]) * nf / t0
        } else {
            (right.points[1] - right.points[0]) * nf / (1.0 - t0)
        })
    }

    /// The piece on `[t1, t2]` by two de Casteljau splits (at t2, then at t1/t2 of
    /// the left piece). Agrees with [`Curve::trim`], which uses the S matrix.
    pub fn trim_by_splits(&self, t1: f64, t2: f64) -> Result<Bezier> {
        check_trim(t1, t2)?;
        let (left, _) = self.split_at(t2)?;
        let (_, middle) = left.split_at(t1 / t2)?;
        Ok(middle)
    }

    /// Uniform subdivision into `2^k` pieces by recursive halving, in order.
    pub fn subdivide(&self, k: u32) -> Result<Vec<Bezier>> {
        if k > 24 {
            return Err(Error::InvalidArgument(format!(
                "subdivision level {k} is above 24"
            )));
        }
        let mut pieces = vec![self.clone()];
        for _ in 0..k {
            pieces = pieces
                .iter()
                .flat_map(|p| {
                    let (l, r) = split_points(&p.points, 0.5);
                    [Bezier { points: l }, Bezier { points: r }]
                })
                .collect();
        }
        Ok(pieces)
    }

    /// Degree elevation by one: `P̄i = (i/(n+1))·P(i−1) + (1 − i/(n+1))·Pi`.
    pub fn elevate(&self) -> Bezier {
        let n = self.degree();
        let p = &self.points;
        let m = (n + 1) as f64;
        let points = (0..=n + 1)
            .map(|i| {
                let a = i as f64 / m;
                let prev = if i > 0 { p[i - 1] * a } else { DVec3::ZERO };
                let this = if i <= n {
                    p[i] * (1.0 - a)
                } else {
                    DVec3::ZERO
                };
                prev + this
            })
            .collect();
        Bezier { points }
    }

    /// Degree elevation by k at once: `P̄i = Σj Pj·C(n,j)·C(k,i−j)/C(n+k,i)`.
    pub fn elevate_by(&self, k: usize) -> Bezier {
        let n = self.degree();
        let points = (0..=n + k)
            .map(|i| {
                let lo = i.saturating_sub(k);
                (lo..=i.min(n)).fold(DVec3::ZERO, |acc, j| {
                    acc + self.points[j]
                        * (binomial(n, j) * binomial(k, i - j) / binomial(n + k, i))
                })
            })
            .collect();
        Bezier { points }
    }

    /// This curve elevated to `degree` (unchanged if it is already that high).
    pub fn elevated_to(&self, degree: usize) -> Bezier {
        self.elevate_by(degree.saturating_sub(self.degree()))
    }

    /// The cubic Hermite form `[P0, P3, 3(P1−P0), 3(P3−P2)]` (`G_H = G_B·M_B·M_H⁻¹`);
    /// lines and quadratics are elevated first, degrees above 3 are an error.
    pub fn to_hermite(&self) -> Result<Hermite> {
        if self.degree() > 3 {
            return Err(Error::DegreeTooHigh {
                operation: "conversion to Hermite",
                max: 3,
                got: self.degree(),
            });
        }
        let [p0, p1, p2, p3] = self.cubic_points();
        Ok(Hermite::new(p0, p3, 3.0 * (p1 - p0), 3.0 * (p3 - p2)))
    }

    /// The Hermite form by the matrix route `G_H = G_B · M_B · M_H⁻¹` (degree ≤ 3).
    pub fn to_hermite_by_matrix(&self) -> Result<Hermite> {
        self.to_hermite()?;
        let g = geometry_matrix(self.cubic_points()) * BEZIER_BASIS * HERMITE_BASIS_INVERSE;
        let [p0, p1, t0, t1] = matrix_columns(g);
        Ok(Hermite::new(p0, p1, t0, t1))
    }

    /// Largest distance from the first control point to any other: a size for
    /// scale-aware tolerances.
    pub fn extent(&self) -> f64 {
        let p0 = self.points[0];
        self.points
            .iter()
            .fold(0.0, |m, p| m.max((*p - p0).length()))
    }
}

pub(crate) fn points_from_coords<P: AsRef<[f64]>>(points: &[P]) -> Result<Vec<DVec3>> {
    let Some(first) = points.first() else {
        return Err(Error::TooFewPoints { got: 0 });
    };
    let dim = first.as_ref().len();
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let p = p.as_ref();
            if p.len() != 2 && p.len() != 3 {
                return Err(Error::BadDimension {
                    point: i,
                    got: p.len(),
                });
            }
            if p.len() != dim {
                return Err(Error::DimensionMismatch {
                    point: i,
                    expected: dim,
                    got: p.len(),
                });
            }
            Ok(DVec3::new(p[0], p[1], p.get(2).copied().unwrap_or(0.0)))
        })
        .collect()
}

fn check_trim(t1: f64, t2: f64) -> Result<()> {
    check_unit("t1", t1)?;
    check_unit("t2", t2)?;
    check_interval(t1, t2)
}

fn differences(points: &[DVec3]) -> Vec<DVec3> {
    let n = (points.len() - 1) as f64;
    points.windows(2).map(|w| (w[1] - w[0]) * n).collect()
}

fn de_casteljau_point(points: &[DVec3], t: f64) -> DVec3 {
    // The triangle on the stack for the degrees the tessellators take.
    let mut small = [DVec3::ZERO; 8];
    let mut large = Vec::new();
    let work: &mut [DVec3] = if points.len() <= small.len() {
        small[..points.len()].copy_from_slice(points);
        &mut small[..points.len()]
    } else {
        large.extend_from_slice(points);
        &mut large
    };
    for r in 1..work.len() {
        for i in 0..work.len() - r {
            work[i] = work[i].lerp(work[i + 1], t);
        }
    }
    work[0]
}

/// The left piece `p(0, 0..n)` and right piece `p(0..n, n−i)` of the triangle at t.
fn split_points(points: &[DVec3], t: f64) -> (Vec<DVec3>, Vec<DVec3>) {
    let n = points.len() - 1;
    let mut work = points.to_vec();
    let mut left = Vec::with_capacity(n + 1);
    let mut right = vec![DVec3::ZERO; n + 1];
    left.push(work[0]);
    right[n] = work[n];
    for r in 1..=n {
        for i in 0..=n - r {
            work[i] = work[i].lerp(work[i + 1], t);
        }
        left.push(work[0]);
        right[n - r] = work[n - r];
    }
    (left, right)
}

impl Curve for Bezier {
    fn degree(&self) -> usize {
        self.points.len() - 1
    }

    fn eval(&self, t: f64) -> DVec3 {
        self.eval_de_casteljau(t)
    }

    fn derivative(&self, k: usize, t: f64) -> DVec3 {
        let mut p = self.points.clone();
        for _ in 0..k {
            if p.len() == 1 {
                return DVec3::ZERO;
            }
            p = differences(&p);
        }
        de_casteljau_point(&p, t)
    }

    fn split_at(&self, t: f64) -> Result<(Self, Self)> {
        check_unit("t", t)?;
        let (l, r) = split_points(&self.points, t);
        Ok((Bezier { points: l }, Bezier { points: r }))
    }

    /// Trims by the S matrix: `Ḡ = G · M_n · S · M_n⁻¹`.
    fn trim(&self, t1: f64, t2: f64) -> Result<Self> {
        check_trim(t1, t2)?;
        let n = self.degree();
        let m = bernstein_matrix(n);
        let m_inv = m.inverse()?;
        let x: Matrix = m.mul(&trim_matrix_n(n, t1, t2)).mul(&m_inv);
        Ok(Bezier {
            points: x.apply_to_points(&self.points),
        })
    }

    fn reverse(&self) -> Self {
        let mut points = self.points.clone();
        points.reverse();
        Bezier { points }
    }

    fn power_coefficients(&self) -> Option<[DVec3; 4]> {
        (self.degree() <= 3)
            .then(|| PowerCubic::from_geometry(self.cubic_points(), BEZIER_BASIS).coefficients)
    }

    /// Exact from the power form up to degree 3 (Wang's formula for cubics);
    /// above, the second-difference bound `n(n−1)·max|Pi − 2P(i+1) + P(i+2)|`.
    fn max_second_derivative(&self) -> f64 {
        match self.power_coefficients() {
            Some(coefficients) => PowerCubic { coefficients }.max_second_derivative(),
            None => {
                let n = self.degree() as f64;
                let max = self
                    .points
                    .windows(3)
                    .map(|w| (w[0] - 2.0 * w[1] + w[2]).length())
                    .fold(0.0, f64::max);
                n * (n - 1.0) * max
            }
        }
    }

    fn to_bezier(&self) -> Bezier {
        self.clone()
    }
}
