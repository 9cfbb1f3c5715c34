//! The f64 reference geometry (DESIGN.md §1–§4): the oracle every GPU result is
//! checked against.

pub mod basis;
mod bezier;
pub mod continuity;
mod hermite;

pub use bezier::{Bezier, EndDerivatives};
pub use hermite::Hermite;

use glam::DVec3;

use crate::error::Result;

/// What every curve segment on `t ∈ [0, 1]` does.
pub trait Curve: Sized + Clone {
    /// The polynomial degree of the representation (a Hermite segment is 3).
    fn degree(&self) -> usize;

    /// The point `Q(t)`.
    fn eval(&self, t: f64) -> DVec3;

    /// The k-th derivative `dᵏQ/dtᵏ` at t (`k = 0` is the point; above the degree, zero).
    fn derivative(&self, k: usize, t: f64) -> DVec3;

    /// The two pieces on `[0, t]` and `[t, 1]`, each reparametrized to `[0, 1]`;
    /// `t` must lie in `[0, 1]`.
    fn split_at(&self, t: f64) -> Result<(Self, Self)>;

    /// The piece on `[t1, t2]` reparametrized to `[0, 1]`; `0 ≤ t1 < t2 ≤ 1`.
    fn trim(&self, t1: f64, t2: f64) -> Result<Self>;

    /// The same curve traced backwards, `v = 1 − t`.
    fn reverse(&self) -> Self;

    /// The power coefficients `[a, b, c, d]` (`C = G·M`) where the curve is at most
    /// cubic; `None` above degree 3.
    fn power_coefficients(&self) -> Option<[DVec3; 4]>;

    /// An upper bound on `max |Q''(t)|` over `[0, 1]` (exact up to degree 3).
    fn max_second_derivative(&self) -> f64;

    /// The same curve as a Bézier segment.
    fn to_bezier(&self) -> Bezier;
}
