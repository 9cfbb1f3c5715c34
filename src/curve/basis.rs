//! Basis matrices and the power form (DESIGN.md §1–§3).
//!
//! Convention: `Q(t) = G · M · T` with `T = [tⁿ, …, t, 1]ᵀ`. The columns of `G` are
//! the geometric vectors; row i of `M` holds the coefficients (highest power first)
//! of the basis function that multiplies column i of `G`. For cubics `G` is a glam
//! [`DMat4`] whose columns are the four vectors with `w = 0`; glam is column-major,
//! so the matrices below are written row by row and transposed.

use glam::{DMat4, DVec3, DVec4};

use crate::error::{Error, Result};

/// Builds a [`DMat4`] from its rows (glam stores columns).
pub const fn mat4_from_rows(r: [[f64; 4]; 4]) -> DMat4 {
    DMat4::from_cols_array_2d(&[
        [r[0][0], r[1][0], r[2][0], r[3][0]],
        [r[0][1], r[1][1], r[2][1], r[3][1]],
        [r[0][2], r[1][2], r[2][2], r[3][2]],
        [r[0][3], r[1][3], r[2][3], r[3][3]],
    ])
}

/// The cubic Bézier basis matrix `M_B`.
pub const BEZIER_BASIS: DMat4 = mat4_from_rows([
    [-1.0, 3.0, -3.0, 1.0],
    [3.0, -6.0, 3.0, 0.0],
    [-3.0, 3.0, 0.0, 0.0],
    [1.0, 0.0, 0.0, 0.0],
]);

/// The cubic Hermite basis matrix `M_H` (rows h1 = 2t³−3t²+1, h2 = −2t³+3t²,
/// h3 = t³−2t²+t, h4 = t³−t²).
pub const HERMITE_BASIS: DMat4 = mat4_from_rows([
    [2.0, -3.0, 0.0, 1.0],
    [-2.0, 3.0, 0.0, 0.0],
    [1.0, -2.0, 1.0, 0.0],
    [1.0, -1.0, 0.0, 0.0],
]);

/// `M_H⁻¹`: its columns are `T(0)`, `T(1)`, `T'(0)`, `T'(1)` (written as rows of the
/// transpose: `M_H⁻¹ = [T(0) T(1) T'(0) T'(1)]`).
pub const HERMITE_BASIS_INVERSE: DMat4 = DMat4::from_cols_array_2d(&[
    [0.0, 0.0, 0.0, 1.0],
    [1.0, 1.0, 1.0, 1.0],
    [0.0, 0.0, 1.0, 0.0],
    [3.0, 2.0, 1.0, 0.0],
]);

/// The cubic power vector `T(t) = [t³, t², t, 1]ᵀ`.
pub fn power_vector(t: f64) -> DVec4 {
    DVec4::new(t * t * t, t * t, t, 1.0)
}

/// The trimming matrix `S` for `[t1, t2]`: `T(t1 + v·Δt) = S · T(v)`, `Δt = t2 − t1`.
pub fn trim_matrix(t1: f64, t2: f64) -> DMat4 {
    let d = t2 - t1;
    mat4_from_rows([
        [d * d * d, 3.0 * t1 * d * d, 3.0 * t1 * t1 * d, t1 * t1 * t1],
        [0.0, d * d, 2.0 * t1 * d, t1 * t1],
        [0.0, 0.0, d, t1],
        [0.0, 0.0, 0.0, 1.0],
    ])
}

/// The cubic geometry matrix: columns are the four vectors (with `w = 0`).
pub fn geometry_matrix(columns: [DVec3; 4]) -> DMat4 {
    DMat4::from_cols(
        columns[0].extend(0.0),
        columns[1].extend(0.0),
        columns[2].extend(0.0),
        columns[3].extend(0.0),
    )
}

/// The columns of a geometry matrix as 3D vectors.
pub fn matrix_columns(m: DMat4) -> [DVec3; 4] {
    [
        m.x_axis.truncate(),
        m.y_axis.truncate(),
        m.z_axis.truncate(),
        m.w_axis.truncate(),
    ]
}

/// A cubic in power form, `Q(t) = a t³ + b t² + c t + d`, coefficients `[a, b, c, d]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerCubic {
    /// `[a, b, c, d]`, the columns of `C = G·M`.
    pub coefficients: [DVec3; 4],
}

impl PowerCubic {
    /// The power form `C = G·M` of a geometry matrix `G` in the basis `M`.
    pub fn from_geometry(geometry: [DVec3; 4], basis: DMat4) -> Self {
        // `geometry_matrix(geometry) * basis` without its zero fourth row: each
        // column summed in glam's order (x, y, z, w terms left to right), so the
        // same values bit for bit.
        let [g0, g1, g2, g3] = geometry;
        let column = |m: glam::DVec4| g0 * m.x + g1 * m.y + g2 * m.z + g3 * m.w;
        PowerCubic {
            coefficients: [
                column(basis.x_axis),
                column(basis.y_axis),
                column(basis.z_axis),
                column(basis.w_axis),
            ],
        }
    }

    /// The power form of a cubic Bézier, `G·M_B`: [`PowerCubic::from_geometry`]
    /// with [`BEZIER_BASIS`]'s entries written out (the same operations in the same
    /// order, zero terms included, so the same values bit for bit), for the
    /// tessellators' emit, which computes it once per segment.
    #[inline]
    pub fn bezier(geometry: [DVec3; 4]) -> Self {
        let [g0, g1, g2, g3] = geometry;
        PowerCubic {
            coefficients: [
                g0 * -1.0 + g1 * 3.0 + g2 * -3.0 + g3 * 1.0,
                g0 * 3.0 + g1 * -6.0 + g2 * 3.0 + g3 * 0.0,
                g0 * -3.0 + g1 * 3.0 + g2 * 0.0 + g3 * 0.0,
                g0 * 1.0 + g1 * 0.0 + g2 * 0.0 + g3 * 0.0,
            ],
        }
    }

    /// `Q(t)` by Horner's rule.
    pub fn eval(&self, t: f64) -> DVec3 {
        let [a, b, c, d] = self.coefficients;
        ((a * t + b) * t + c) * t + d
    }

    /// `Q'(t) = 3a t² + 2b t + c`.
    pub fn first_derivative(&self, t: f64) -> DVec3 {
        let [a, b, c, _] = self.coefficients;
        (3.0 * a * t + 2.0 * b) * t + c
    }

    /// `Q''(t) = 6a t + 2b`.
    pub fn second_derivative(&self, t: f64) -> DVec3 {
        let [a, b, _, _] = self.coefficients;
        6.0 * a * t + 2.0 * b
    }

    /// `max |Q''|` over `[0, 1]`, exact: `Q''` is linear, so `max(|2b|, |6a + 2b|)`.
    pub fn max_second_derivative(&self) -> f64 {
        let [a, b, _, _] = self.coefficients;
        (2.0 * b).length().max((6.0 * a + 2.0 * b).length())
    }
}

/// Binomial coefficient `C(n, k)` as f64 (0 when `k > n`).
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// A small dense row-major matrix for the degree-n forms of the basis operations.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    entries: Vec<f64>,
}

impl Matrix {
    /// The `rows × cols` zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Matrix {
            rows,
            cols,
            entries: vec![0.0; rows * cols],
        }
    }

    /// The identity of size `n`.
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The product `self · other`.
    pub fn mul(&self, other: &Matrix) -> Matrix {
        assert_eq!(self.cols, other.rows, "matrix dimensions must agree");
        let mut out = Matrix::zeros(self.rows, other.cols);
        for i in 0..self.rows {
            for k in 0..self.cols {
                let a = self[(i, k)];
                for j in 0..other.cols {
                    out[(i, j)] += a * other[(k, j)];
                }
            }
        }
        out
    }

    /// The inverse by Gauss–Jordan elimination with partial pivoting; a pivot below
    /// `1e-12` times the largest entry makes the system singular.
    pub fn inverse(&self) -> Result<Matrix> {
        assert_eq!(self.rows, self.cols, "only square matrices have inverses");
        let n = self.rows;
        let scale = self.entries.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 {
            return Err(Error::Singular("zero matrix"));
        }
        let mut a = self.clone();
        let mut inv = Matrix::identity(n);
        for col in 0..n {
            let pivot = (col..n)
                .max_by(|&r, &s| a[(r, col)].abs().total_cmp(&a[(s, col)].abs()))
                .unwrap_or(col);
            if a[(pivot, col)].abs() <= 1e-12 * scale {
                return Err(Error::Singular("matrix has no inverse"));
            }
            a.swap_rows(col, pivot);
            inv.swap_rows(col, pivot);
            let p = a[(col, col)];
            for j in 0..n {
                a[(col, j)] /= p;
                inv[(col, j)] /= p;
            }
            for r in 0..n {
                if r != col {
                    let f = a[(r, col)];
                    if f != 0.0 {
                        for j in 0..n {
                            a[(r, j)] -= f * a[(col, j)];
                            inv[(r, j)] -= f * inv[(col, j)];
                        }
                    }
                }
            }
        }
        Ok(inv)
    }

    fn swap_rows(&mut self, r: usize, s: usize) {
        if r != s {
            for j in 0..self.cols {
                self.entries.swap(r * self.cols + j, s * self.cols + j);
            }
        }
    }

    /// `G · self`, where the columns of `G` are `points`: column j of the result is
    /// `Σ_i points[i] · self[(i, j)]`.
    pub fn apply_to_points(&self, points: &[DVec3]) -> Vec<DVec3> {
        assert_eq!(points.len(), self.rows, "one point per matrix row");
        (0..self.cols)
            .map(|j| {
                points
                    .iter()
                    .enumerate()
                    .fold(DVec3::ZERO, |acc, (i, p)| acc + *p * self[(i, j)])
            })
            .collect()
    }
}

impl std::ops::Index<(usize, usize)> for Matrix {
    type Output = f64;
    fn index(&self, (r, c): (usize, usize)) -> &f64 {
        &self.entries[r * self.cols + c]
    }
}

impl std::ops::IndexMut<(usize, usize)> for Matrix {
    fn index_mut(&mut self, (r, c): (usize, usize)) -> &mut f64 {
        &mut self.entries[r * self.cols + c]
    }
}

/// The degree-n Bernstein basis matrix `M_n` ((n+1)×(n+1)): row i holds the
/// coefficients of `B(i,n)(t)`, highest power first. `M_3` is [`BEZIER_BASIS`].
pub fn bernstein_matrix(n: usize) -> Matrix {
    let mut m = Matrix::zeros(n + 1, n + 1);
    for i in 0..=n {
        // B(i,n)(t) = C(n,i) Σ_l C(n−i,l) (−1)^l t^(i+l)
        for l in 0..=(n - i) {
            let sign = if l % 2 == 0 { 1.0 } else { -1.0 };
            let power = i + l;
            m[(i, n - power)] = binomial(n, i) * binomial(n - i, l) * sign;
        }
    }
    m
}

/// The degree-n trimming matrix: `T_n(t1 + v·Δt) = S_n · T_n(v)` with
/// `T_n = [tⁿ, …, 1]ᵀ`. For n = 3 it is [`trim_matrix`].
pub fn trim_matrix_n(n: usize, t1: f64, t2: f64) -> Matrix {
    let d = t2 - t1;
    let mut s = Matrix::zeros(n + 1, n + 1);
    for p in 0..=n {
        // t^p = Σ_q C(p,q) t1^(p−q) Δt^q v^q
        for q in 0..=p {
            s[(n - p, n - q)] = binomial(p, q) * t1.powi((p - q) as i32) * d.powi(q as i32);
        }
    }
    s
}

/// The degree-n power vector `[tⁿ, …, t, 1]`.
pub fn power_vector_n(n: usize, t: f64) -> Vec<f64> {
    let mut v = vec![1.0; n + 1];
    for j in (0..n).rev() {
        v[j] = v[j + 1] * t;
    }
    v
}

/// Evaluates power coefficients (highest power first) at t by Horner's rule.
pub fn horner(coefficients: &[DVec3], t: f64) -> DVec3 {
    coefficients.iter().fold(DVec3::ZERO, |acc, c| acc * t + *c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out Bézier power form is `from_geometry` with the Bézier
    /// basis, bit for bit (signed zeros included).
    #[test]
    fn the_bezier_power_form_is_the_matrix_product() {
        let values = [0.0, -0.0, 1.0, -2.5, 1e300, -3.0e-310, 7.25, 1e-3];
        for k in 0..values.len().pow(3) {
            let v = |i: usize| values[(k / values.len().pow(i as u32 % 3) + i) % values.len()];
            let g = [0, 1, 2, 3].map(|i| DVec3::new(v(i), v(i + 4), v(i + 7)));
            let a = PowerCubic::bezier(g).coefficients;
            let b = PowerCubic::from_geometry(g, BEZIER_BASIS).coefficients;
            for (a, b) in a.iter().zip(&b) {
                let bits = |p: &DVec3| p.to_array().map(f64::to_bits);
                assert_eq!(bits(a), bits(b), "{g:?}");
            }
        }
    }

    #[test]
    fn the_power_form_is_the_matrix_product_bit_for_bit() {
        let mut unit = crate::tessellate::unit_numbers(0x2545_f491_4f6c_dd1d);
        let mut next = || unit() * 2e3 - 1e3;
        for basis in [BEZIER_BASIS, HERMITE_BASIS] {
            for _ in 0..1000 {
                let g = [(); 4].map(|_| DVec3::new(next(), next(), next()));
                let want = matrix_columns(geometry_matrix(g) * basis);
                assert_eq!(PowerCubic::from_geometry(g, basis).coefficients, want);
            }
        }
    }

    #[test]
    fn bezier_basis_layout_is_pinned() {
        // M_B · T(1/2) = Bernstein values (1/8, 3/8, 3/8, 1/8): pins glam's column-major layout.
        let b = BEZIER_BASIS * power_vector(0.5);
        assert_eq!(b, DVec4::new(0.125, 0.375, 0.375, 0.125));
        // Row 0 of M_B is [-1, 3, -3, 1]: the coefficients of (1−t)³.
        assert_eq!(BEZIER_BASIS.row(0), DVec4::new(-1.0, 3.0, -3.0, 1.0));
    }

    #[test]
    fn hermite_basis_rows_and_inverse() {
        // h4 = t³ − t² (the course notes print a stray 1 in the t slot).
        assert_eq!(HERMITE_BASIS.row(3), DVec4::new(1.0, -1.0, 0.0, 0.0));
        let id = HERMITE_BASIS * HERMITE_BASIS_INVERSE;
        assert!(id.abs_diff_eq(DMat4::IDENTITY, 0.0));
        // At t = 0 only h1 is non-zero, at t = 1 only h2.
        assert_eq!(
            HERMITE_BASIS * power_vector(0.0),
            DVec4::new(1.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(
            HERMITE_BASIS * power_vector(1.0),
            DVec4::new(0.0, 1.0, 0.0, 0.0)
        );
    }

    #[test]
    fn trim_matrix_maps_power_vectors() {
        let (t1, t2) = (0.25, 0.75);
        let s = trim_matrix(t1, t2);
        for v in [0.0, 0.3, 1.0] {
            let lhs = power_vector(t1 + v * (t2 - t1));
            assert!((s * power_vector(v)).abs_diff_eq(lhs, 1e-15));
        }
        // Corner entry is 1 (the notes print 0 there).
        assert_eq!(s.row(3), DVec4::new(0.0, 0.0, 0.0, 1.0));
    }

    #[test]
    fn degree_n_matrices_agree_with_cubic_ones() {
        let m = bernstein_matrix(3);
        let s = trim_matrix_n(3, 0.2, 0.9);
        let s4 = trim_matrix(0.2, 0.9);
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(m[(i, j)], BEZIER_BASIS.row(i)[j]);
                assert!((s[(i, j)] - s4.row(i)[j]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn inverse_detects_singular_and_inverts() {
        let m = bernstein_matrix(5);
        let inv = m.inverse().unwrap();
        let id = m.mul(&inv);
        for i in 0..6 {
            for j in 0..6 {
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((id[(i, j)] - e).abs() < 1e-12);
            }
        }
        let mut singular = Matrix::identity(3);
        singular[(2, 2)] = 0.0;
        assert!(matches!(singular.inverse(), Err(Error::Singular(_))));
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial(7, 3), 35.0);
        assert_eq!(binomial(4, 0), 1.0);
        assert_eq!(binomial(3, 4), 0.0);
    }
}
