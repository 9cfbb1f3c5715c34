//! Cubic Hermite segments `[P0, P1, T0, T1]` (DESIGN.md §2).

use glam::{DMat4, DVec3};

use super::Curve;
use super::basis::{
    HERMITE_BASIS, HERMITE_BASIS_INVERSE, PowerCubic, geometry_matrix, matrix_columns,
    power_vector, trim_matrix,
};
use super::bezier::Bezier;
use crate::error::{Error, Result, check_finite, check_interval, check_unit};

/// A cubic Hermite segment on `t ∈ [0, 1]`: start point, end point, start tangent,
/// end tangent. Tangents are `dQ/dt` (vectors, not directions: their length is shape).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hermite {
    /// Start point `P0 = Q(0)`.
    pub p0: DVec3,
    /// End point `P1 = Q(1)`.
    pub p1: DVec3,
    /// Start tangent `T0 = Q'(0)`.
    pub t0: DVec3,
    /// End tangent `T1 = Q'(1)`.
    pub t1: DVec3,
}

/// The four Hermite basis functions at t: `[h1, h2, h3, h4]`.
pub fn hermite_basis_values(t: f64) -> [f64; 4] {
    let b = HERMITE_BASIS * power_vector(t);
    [b.x, b.y, b.z, b.w]
}

impl Hermite {
    /// A segment from its geometry (not checked; see [`Hermite::try_new`]).
    pub const fn new(p0: DVec3, p1: DVec3, t0: DVec3, t1: DVec3) -> Self {
        Hermite { p0, p1, t0, t1 }
    }

    /// A segment from its geometry, rejecting non-finite coordinates.
    pub fn try_new(p0: DVec3, p1: DVec3, t0: DVec3, t1: DVec3) -> Result<Self> {
        for (name, v) in [("p0", p0), ("p1", p1), ("t0", t0), ("t1", t1)] {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("Hermite {name}"),
                });
            }
        }
        Ok(Self::new(p0, p1, t0, t1))
    }

    /// The geometry vectors `[P0, P1, T0, T1]`, the columns of `G_H`.
    pub fn geometry(&self) -> [DVec3; 4] {
        [self.p0, self.p1, self.t0, self.t1]
    }

    /// `Q(t) = G_H · M_H · T` in matrix form.
    pub fn eval_matrix(&self, t: f64) -> DVec3 {
        (geometry_matrix(self.geometry()) * HERMITE_BASIS * power_vector(t)).truncate()
    }

    /// `Q(t) = h1·P0 + h2·P1 + h3·T0 + h4·T1` from the basis functions.
    pub fn eval_basis(&self, t: f64) -> DVec3 {
        let [h1, h2, h3, h4] = hermite_basis_values(t);
        self.p0 * h1 + self.p1 * h2 + self.t0 * h3 + self.t1 * h4
    }

    /// The power form `C = G_H · M_H`.
    pub fn power_form(&self) -> PowerCubic {
        PowerCubic::from_geometry(self.geometry(), HERMITE_BASIS)
    }

    /// The Bézier control points `[P0, P0 + T0/3, P1 − T1/3, P1]`.
    pub fn to_cubic_bezier(&self) -> [DVec3; 4] {
        [
            self.p0,
            self.p0 + self.t0 / 3.0,
            self.p1 - self.t1 / 3.0,
            self.p1,
        ]
    }

    /// The segment as a function of `v = a·t + b` (`a ≠ 0`): positions stay,
    /// tangents become `dQ/dv = T/a`. The returned value holds those tangents.
    pub fn reparametrize(&self, a: f64, b: f64) -> Result<Hermite> {
        check_finite(a, || "slope a".into())?;
        check_finite(b, || "offset b".into())?;
        if a == 0.0 {
            return Err(Error::OutOfDomain {
                name: "a",
                value: a,
                domain: "a ≠ 0",
            });
        }
        Ok(Hermite::new(self.p0, self.p1, self.t0 / a, self.t1 / a))
    }

    /// The affine map `v = a·t + b` taking `t1 ↦ v1` and `t2 ↦ v2`:
    /// `a = (v1 − v2)/(t1 − t2)`, `b = v1 − a·t1`.
    pub fn affine_map(t1: f64, t2: f64, v1: f64, v2: f64) -> Result<(f64, f64)> {
        for (what, x) in [("t1", t1), ("t2", t2), ("v1", v1), ("v2", v2)] {
            check_finite(x, || format!("parameter {what}"))?;
        }
        if t1 == t2 || v1 == v2 {
            return Err(Error::Singular("affine map between degenerate intervals"));
        }
        let a = (v1 - v2) / (t1 - t2);
        Ok((a, v1 - a * t1))
    }

    /// The Hermite segment through four points at distinct parameters:
    /// `G_H = P · T_C⁻¹ · M_H⁻¹` with `T_C = [T(t1) … T(t4)]`. Repeated parameters
    /// make `T_C` singular, an error.
    pub fn interpolate(points: [DVec3; 4], parameters: [f64; 4]) -> Result<Hermite> {
        for (i, t) in parameters.iter().enumerate() {
            check_finite(*t, || format!("parameter t{}", i + 1))?;
        }
        for (i, p) in points.iter().enumerate() {
            if !p.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("point P{}", i + 1),
                });
            }
        }
        let t_c = DMat4::from_cols(
            power_vector(parameters[0]),
            power_vector(parameters[1]),
            power_vector(parameters[2]),
            power_vector(parameters[3]),
        );
        // T_C is a Vandermonde matrix: singular exactly when two parameters coincide;
        // test the product of differences relative to the parameter spread.
        let spread = parameters
            .iter()
            .fold(0.0f64, |m, t| m.max(t.abs()))
            .max(1.0);
        let mut min_gap = f64::INFINITY;
        for i in 0..4 {
            for j in i + 1..4 {
                min_gap = min_gap.min((parameters[i] - parameters[j]).abs());
            }
        }
        if min_gap <= 1e-12 * spread {
            return Err(Error::Singular("interpolation parameters must be distinct"));
        }
        let g = geometry_matrix(points) * t_c.inverse() * HERMITE_BASIS_INVERSE;
        let [p0, p1, t0, t1] = matrix_columns(g);
        Ok(Hermite::new(p0, p1, t0, t1))
    }

    /// The Hermite segment from its end points, unit tangent directions `u0`, `u1`
    /// and one point `x` it must pass at parameter `s` (estimated from chord lengths
    /// when `None`): solves `x = h1(s)P0 + h2(s)P1 + α h3(s) u0 + β h4(s) u1` for the
    /// tangent lengths α, β in the least-squares sense. Returns the segment and the
    /// residual distance `|Q(s) − x|` (zero when an exact solution exists).
    pub fn from_directions(
        p0: DVec3,
        p1: DVec3,
        u0: DVec3,
        u1: DVec3,
        x: DVec3,
        s: Option<f64>,
    ) -> Result<(Hermite, f64)> {
        for (name, v) in [("p0", p0), ("p1", p1), ("u0", u0), ("u1", u1), ("x", x)] {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("input {name}"),
                });
            }
        }
        let u0 = u0
            .try_normalize()
            .ok_or(Error::Singular("direction u0 is zero"))?;
        let u1 = u1
            .try_normalize()
            .ok_or(Error::Singular("direction u1 is zero"))?;
        let s = match s {
            Some(s) => {
                check_unit("s", s)?;
                s
            }
            None => {
                let (a, b) = ((x - p0).length(), (p1 - x).length());
                if a + b == 0.0 {
                    return Err(Error::Singular("all points coincide"));
                }
                a / (a + b)
            }
        };
        let [h1, h2, h3, h4] = hermite_basis_values(s);
        let r = x - h1 * p0 - h2 * p1;
        let (a, b) = (h3 * u0, h4 * u1);
        // Normal equations of min |r − αa − βb|².
        let (aa, ab, bb) = (a.dot(a), a.dot(b), b.dot(b));
        let (ar, br) = (a.dot(r), b.dot(r));
        let det = aa * bb - ab * ab;
        if det.abs() <= 1e-14 * (aa * bb).max(f64::MIN_POSITIVE) || aa == 0.0 || bb == 0.0 {
            return Err(Error::Singular(
                "tangent lengths are not determined (s at an end, or parallel directions)",
            ));
        }
        let alpha = (ar * bb - br * ab) / det;
        let beta = (aa * br - ab * ar) / det;
        let h = Hermite::new(p0, p1, alpha * u0, beta * u1);
        let residual = (h.eval(s) - x).length();
        Ok((h, residual))
    }

    /// G0 join of `q1` and `q3`: the middle segment `[Q1(1), Q3(0), a, b]`.
    pub fn join_g0(q1: &Hermite, q3: &Hermite, a: DVec3, b: DVec3) -> Hermite {
        Hermite::new(q1.p1, q3.p0, a, b)
    }

    /// G1 join: `[Q1(1), Q3(0), k1·Q1'(1), k2·Q3'(0)]`; both factors must be > 0.
    pub fn join_g1(q1: &Hermite, q3: &Hermite, k1: f64, k2: f64) -> Result<Hermite> {
        for (name, k) in [("k1", k1), ("k2", k2)] {
            check_finite(k, || format!("factor {name}"))?;
            if k <= 0.0 {
                return Err(Error::OutOfDomain {
                    name: if name == "k1" { "k1" } else { "k2" },
                    value: k,
                    domain: "k > 0",
                });
            }
        }
        Ok(Hermite::new(q1.p1, q3.p0, k1 * q1.t1, k2 * q3.t0))
    }

    /// C1 join: `[Q1(1), Q3(0), Q1'(1), Q3'(0)]`.
    pub fn join_c1(q1: &Hermite, q3: &Hermite) -> Hermite {
        Hermite::new(q1.p1, q3.p0, q1.t1, q3.t0)
    }

    /// Trim by the S matrix: `Ḡ = G_H · M_H · S · M_H⁻¹`.
    pub fn trim_by_matrix(&self, t1: f64, t2: f64) -> Result<Hermite> {
        check_unit("t1", t1)?;
        check_unit("t2", t2)?;
        check_interval(t1, t2)?;
        let g = geometry_matrix(self.geometry())
            * HERMITE_BASIS
            * trim_matrix(t1, t2)
            * HERMITE_BASIS_INVERSE;
        let [p0, p1, t0, t1] = matrix_columns(g);
        Ok(Hermite::new(p0, p1, t0, t1))
    }
}

impl From<Hermite> for Bezier {
    fn from(h: Hermite) -> Bezier {
        h.to_bezier()
    }
}

impl Curve for Hermite {
    fn degree(&self) -> usize {
        3
    }

    fn eval(&self, t: f64) -> DVec3 {
        self.power_form().eval(t)
    }

    fn derivative(&self, k: usize, t: f64) -> DVec3 {
        let p = self.power_form();
        match k {
            0 => p.eval(t),
            1 => p.first_derivative(t),
            2 => p.second_derivative(t),
            3 => 6.0 * p.coefficients[0],
            _ => DVec3::ZERO,
        }
    }

    fn split_at(&self, t: f64) -> Result<(Self, Self)> {
        check_unit("t", t)?;
        let left = trim_unchecked(self, 0.0, t);
        let right = trim_unchecked(self, t, 1.0);
        Ok((left, right))
    }

    /// `R = [Q(t1), Q(t2), Δt·Q'(t1), Δt·Q'(t2)]`.
    fn trim(&self, t1: f64, t2: f64) -> Result<Self> {
        check_unit("t1", t1)?;
        check_unit("t2", t2)?;
        check_interval(t1, t2)?;
        Ok(trim_unchecked(self, t1, t2))
    }

    /// `[P1, P0, −T1, −T0]`.
    fn reverse(&self) -> Self {
        Hermite::new(self.p1, self.p0, -self.t1, -self.t0)
    }

    fn power_coefficients(&self) -> Option<[DVec3; 4]> {
        Some(self.power_form().coefficients)
    }

    fn max_second_derivative(&self) -> f64 {
        self.power_form().max_second_derivative()
    }

    fn to_bezier(&self) -> Bezier {
        Bezier::from_points_unchecked(self.to_cubic_bezier().to_vec())
    }
}

fn trim_unchecked(h: &Hermite, t1: f64, t2: f64) -> Hermite {
    let p = h.power_form();
    let d = t2 - t1;
    Hermite::new(
        p.eval(t1),
        p.eval(t2),
        d * p.first_derivative(t1),
        d * p.first_derivative(t2),
    )
}
