//! Helpers shared by the test binaries: the f32 error bounds of the GPU path.

#![allow(dead_code)]

pub mod rng;

use casteljau::{Curve, Segment, Subdivision, Tessellation, TessellationOptions};
use glam::DVec3;

// ---------------------------------------------------------------- f32 error bounds

/// Unit roundoff of f32.
pub const EPS32: f64 = 1.0 / (1u64 << 24) as f64;

/// What the GPU sees of a segment: geometry relative to the f32-rounded first point
/// (tangents unshifted), as in `layout::pack`, and the basis matrix it multiplies.
pub struct Local {
    geometry: Vec<DVec3>,
    basis: casteljau::curve::basis::Matrix,
    hermite: bool,
}

pub fn local(segment: &Segment) -> Local {
    use casteljau::curve::basis::{HERMITE_BASIS, Matrix, bernstein_matrix};
    match segment {
        Segment::Bezier(b) => {
            let origin = b.control_points()[0].as_vec3().as_dvec3();
            Local {
                geometry: b.control_points().iter().map(|p| *p - origin).collect(),
                basis: bernstein_matrix(b.degree()),
                hermite: false,
            }
        }
        Segment::Hermite(h) => {
            let origin = h.p0.as_vec3().as_dvec3();
            let mut m = Matrix::zeros(4, 4);
            for i in 0..4 {
                for j in 0..4 {
                    m[(i, j)] = HERMITE_BASIS.row(i)[j];
                }
            }
            Local {
                geometry: vec![h.p0 - origin, h.p1 - origin, h.t0, h.t1],
                basis: m,
                hermite: true,
            }
        }
    }
}

impl Local {
    /// `|G|·|M|`: the power coefficients computed with absolute values, which bound
    /// every intermediate of the f32 product G·M.
    pub fn abs_coefficients(&self) -> Vec<DVec3> {
        let n = self.geometry.len();
        (0..n)
            .map(|j| {
                (0..n).fold(DVec3::ZERO, |acc, i| {
                    acc + self.geometry[i].abs() * self.basis[(i, j)].abs()
                })
            })
            .collect()
    }

    /// The magnitude of every term in the f32 computation of max|Q''| (the same
    /// formula with absolute values).
    pub fn abs_second_derivative(&self) -> f64 {
        let n = self.geometry.len() - 1;
        if n <= 3 || self.hermite {
            let c = self.abs_coefficients();
            let (a, b) = match n {
                3 => (c[0], c[1]),
                2 => (DVec3::ZERO, c[0]),
                _ => (DVec3::ZERO, DVec3::ZERO),
            };
            (2.0 * b).length().max((6.0 * a + 2.0 * b).length())
        } else {
            let g = &self.geometry;
            let d = (0..n - 1)
                .map(|i| (g[i].abs() + 2.0 * g[i + 1].abs() + g[i + 2].abs()).length())
                .fold(0.0, f64::max);
            (n * (n - 1)) as f64 * d
        }
    }
}

/// A level or piece count differs only when the f64 ratio r = max|Q''|/(8·tol) lies
/// within the f32 evaluation error of the boundary between them. That error: the
/// geometry rounded to f32 (ε per value), the (n+1)-term products G·M (γ_{n+1}),
/// the 3-term length (≤ 3ε, sqrt correctly rounded on lavapipe, 1 ulp allowed
/// more), the scaling by 8·tol and the rounding of tol itself (3ε) — all relative
/// to the same computation in absolute values, so (n + 12)·ε·r_abs bounds it.
pub fn assert_tie(
    segment: &Segment,
    index: usize,
    options: &TessellationOptions,
    boundary: f64,
    what: &str,
) {
    let l = local(segment);
    let n = l.geometry.len() - 1;
    let r = segment.max_second_derivative() / (8.0 * options.tolerance);
    let r_abs = l.abs_second_derivative() / (8.0 * options.tolerance);
    let band = (n as f64 + 12.0) * EPS32 * r_abs.max(r);
    assert!(
        (r - boundary).abs() <= band,
        "segment {index}: {what} differ but r = {r} is {} from the boundary {boundary} (band {band})",
        (r - boundary).abs()
    );
}

/// Per-component bound on |v_gpu − Q(t_gpu)|: ε·(|v| + (3n + 4)·A), A the sum of the
/// absolute coefficients — input rounding (ε·A), the product G·M (γ_{n+1}·A), Horner
/// on [0,1] with those coefficients (γ_{2n}·A), adding the origin (ε·|v|); t is the
/// GPU's own, so its rounding does not enter.
pub fn vertex_bound(l: &Local, v: DVec3) -> DVec3 {
    let n = (l.geometry.len() - 1) as f64;
    let a = l
        .abs_coefficients()
        .iter()
        .fold(DVec3::ZERO, |acc, c| acc + *c);
    EPS32 * (v.abs() + (3.0 * n + 4.0) * a) + DVec3::splat(f64::MIN_POSITIVE)
}

pub fn as_dvec(v: [f32; 4]) -> (DVec3, f64) {
    (
        DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64),
        v[3] as f64,
    )
}

/// Compares a GPU tessellation with the CPU one: identical counts and levels (ties at
/// a boundary detected and asserted), every vertex within its f32 bound, t within
/// 2 ulp of k/N. Returns the number of ties found.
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
        if g.level != c.level {
            assert_eq!(
                g.level.abs_diff(c.level),
                1,
                "segment {i}: levels {} vs {}",
                g.level,
                c.level
            );
            assert_tie(
                s,
                i,
                options,
                4f64.powi(g.level.min(c.level) as i32),
                "levels",
            );
            ties += 1;
        }
        if g.count != c.count {
            match options.subdivision {
                Subdivision::Pow2 => {
                    assert_ne!(g.level, c.level, "segment {i}: counts differ at one level")
                }
                Subdivision::Exact => {
                    assert_eq!(
                        g.count.abs_diff(c.count),
                        1,
                        "segment {i}: counts {} vs {}",
                        g.count,
                        c.count
                    );
                    let pieces = (g.count.min(c.count) - 1) as f64;
                    assert_tie(s, i, options, pieces * pieces, "piece counts");
                    ties += 1;
                }
            }
            continue;
        }
        let l = local(s);
        let pieces = (c.count - 1) as f64;
        for (k, v) in gpu.segment_vertices(i).iter().enumerate() {
            let (p, t) = as_dvec(*v);
            let exact_t = k as f64 / pieces;
            assert!(
                (t - exact_t).abs() <= 4.0 * EPS32 * exact_t,
                "segment {i} vertex {k}: t = {t}, want {exact_t}"
            );
            let want = s.eval(t);
            let bound = vertex_bound(&l, want);
            let err = (p - want).abs();
            assert!(
                err.cmple(bound).all(),
                "segment {i} vertex {k} (t = {t}): GPU {p} vs f64 {want}, error {err} > bound {bound}"
            );
        }
    }
    assert_eq!(gpu.vertices.len() as u32, expected_first);
    ties
}

/// The guarantee: on every piece, dense f64 sampling of the curve stays within the
/// tolerance of the chord between the emitted vertices, at the same parameter. The
/// slack is the vertices' own f32 error, plus 1e-6·tol for the f32 rounding of the
/// parameters (a piece of length h(1+δ), |δ| ≤ 4ε, has error bound ≤ tol(1+2δ)).
pub fn assert_within_tolerance(segments: &[Segment], tess: &Tessellation, tolerance: f64) {
    for (i, s) in segments.iter().enumerate() {
        let l = local(s);
        let vs = tess.segment_vertices(i);
        for w in vs.windows(2) {
            let ((p0, t0), (p1, t1)) = (as_dvec(w[0]), as_dvec(w[1]));
            let slack = vertex_bound(&l, s.eval(t0))
                .length()
                .max(vertex_bound(&l, s.eval(t1)).length());
            for k in 1..16 {
                let f = k as f64 / 16.0;
                let t = t0 + f * (t1 - t0);
                let chord = p0 + f * (p1 - p0);
                let d = (s.eval(t) - chord).length();
                assert!(
                    d <= tolerance * (1.0 + 1e-6) + slack,
                    "segment {i}: curve at t = {t} is {d} from its chord (tolerance {tolerance})"
                );
            }
        }
    }
}
