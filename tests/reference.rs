//! Cross-checks of the f64 reference geometry: the seed vectors, the properties of
//! DESIGN.md §3 as proptest properties, agreement of independent routes, and
//! hand-derived continuity, extension and bridge examples (§4).

use casteljau::curve::continuity::{bridge, bridge_at, classify_joint, extend};
use casteljau::tessellate::gpu::{BezierF32, VertexLayout};
use casteljau::{Bezier, Continuity, Curve, Error, Hermite};
use glam::{DMat3, DVec3};
use proptest::prelude::*;
use serde_json::Value;

mod common;

// ---------------------------------------------------------------- seed vectors

fn number(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().expect("number"),
        Value::String(s) => match s.split_once('/') {
            Some((a, b)) => a.trim().parse::<f64>().unwrap() / b.trim().parse::<f64>().unwrap(),
            None => s.parse().unwrap(),
        },
        other => panic!("not a number: {other}"),
    }
}

fn point(v: &Value) -> DVec3 {
    let c: Vec<f64> = v.as_array().unwrap().iter().map(number).collect();
    DVec3::new(c[0], c[1], c.get(2).copied().unwrap_or(0.0))
}

fn points(v: &Value) -> Vec<DVec3> {
    v.as_array().unwrap().iter().map(point).collect()
}

fn hermite(v: &Value) -> Hermite {
    Hermite::new(
        point(&v["p0"]),
        point(&v["p1"]),
        point(&v["t0"]),
        point(&v["t1"]),
    )
}

/// Seed vectors are exact fractions with small denominators; 1e-12 leaves room for
/// the f64 rounding of a few operations on values of size ≤ 10.
const EXACT: f64 = 1e-12;

fn assert_close(a: DVec3, b: DVec3, what: &str) {
    assert!((a - b).length() <= EXACT, "{what}: {a} != {b}");
}

fn assert_all_close(a: &[DVec3], b: &[DVec3], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (x, y) in a.iter().zip(b) {
        assert_close(*x, *y, what);
    }
}

#[test]
fn seed_vectors() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/seed_vectors.json"
    ))
    .expect("data/seed_vectors.json");
    let json: Value = serde_json::from_str(&text).unwrap();
    let mut checked = 0;
    for v in json["vectors"].as_array().unwrap() {
        let name = v["name"].as_str().unwrap();
        let t = v.get("t").map(number);
        if let Some(h) = v.get("hermite").filter(|_| v.get("points").is_none()) {
            let h = hermite(h);
            let b = h.to_bezier();
            assert_all_close(b.control_points(), &points(&v["bezier"]), name);
            let t = t.unwrap();
            let expected = point(&v["point"]);
            assert_close(h.eval(t), expected, name);
            assert_close(h.eval_matrix(t), expected, name);
            assert_close(h.eval_basis(t), expected, name);
            assert_close(b.eval(t), expected, name);
            checked += 1;
            continue;
        }
        if let Some(pts) = v.get("points") {
            let pts = points(pts);
            let params: Vec<f64> = v["parameters"]
                .as_array()
                .unwrap()
                .iter()
                .map(number)
                .collect();
            let h = Hermite::interpolate(
                [pts[0], pts[1], pts[2], pts[3]],
                [params[0], params[1], params[2], params[3]],
            )
            .unwrap();
            let e = hermite(&v["hermite"]);
            assert_all_close(&h.geometry(), &e.geometry(), name);
            checked += 1;
            continue;
        }
        let b = Bezier::new(points(&v["bezier"])).unwrap();
        if let Some(p) = v.get("point") {
            let t = t.unwrap();
            let e = point(p);
            assert_close(b.eval_de_casteljau(t), e, name);
            assert_close(b.eval_bernstein(t), e, name);
            assert_close(b.eval_matrix(t), e, name);
        }
        if let Some(tri) = v.get("triangle") {
            let got = b.de_casteljau_triangle(t.unwrap());
            let want: Vec<Vec<DVec3>> = tri.as_array().unwrap().iter().map(points).collect();
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert_all_close(g, w, name);
            }
        }
        if let Some(left) = v.get("left") {
            let (l, r) = b.split_at(t.unwrap()).unwrap();
            assert_all_close(l.control_points(), &points(left), name);
            assert_all_close(r.control_points(), &points(&v["right"]), name);
        }
        if let Some(tan) = v.get("tangent") {
            let t = t.unwrap();
            assert_close(b.derivative(1, t), point(tan), name);
            assert_close(b.tangent_from_split(t).unwrap(), point(tan), name);
        }
        if let Some(e) = v.get("elevated") {
            assert_all_close(b.elevate().control_points(), &points(e), name);
            assert_all_close(b.elevate_by(1).control_points(), &points(e), name);
        }
        if let Some(tr) = v.get("trimmed") {
            let iv: Vec<f64> = v["interval"]
                .as_array()
                .unwrap()
                .iter()
                .map(number)
                .collect();
            assert_all_close(
                b.trim(iv[0], iv[1]).unwrap().control_points(),
                &points(tr),
                name,
            );
            assert_all_close(
                b.trim_by_splits(iv[0], iv[1]).unwrap().control_points(),
                &points(tr),
                name,
            );
        }
        if let Some(m) = v.get("max_second_derivative") {
            let tol = number(&v["tolerance"]);
            let m = number(m);
            assert!((b.max_second_derivative() - m).abs() <= 1e-12 * m, "{name}");
            let exact = casteljau::pieces_for(b.max_second_derivative(), tol);
            assert_eq!(exact, number(&v["exact_pieces"]) as u64, "{name}");
            let level = casteljau::level_for(b.max_second_derivative(), tol);
            assert_eq!(level, number(&v["pow2_level"]) as u32, "{name}");
            // The CPU tessellator agrees in both modes.
            let options = casteljau::TessellationOptions::new(tol).unwrap();
            let batch = [casteljau::Segment::from(b.clone())];
            let pow2 = casteljau::tessellate_cpu(&batch, &options).unwrap();
            assert_eq!(
                pow2.vertices.len() as f64,
                number(&v["pow2_vertices"]),
                "{name}"
            );
            assert_eq!(pow2.segments[0].level, level);
            let exact_mode = options.with_subdivision(casteljau::Subdivision::Exact);
            let ex = casteljau::tessellate_cpu(&batch, &exact_mode).unwrap();
            assert_eq!(ex.vertices.len() as u64, exact + 1, "{name}");
        }
        checked += 1;
    }
    assert_eq!(checked, json["vectors"].as_array().unwrap().len());
    assert!(checked >= 8);
}

// ---------------------------------------------------------------- strategies

fn coord() -> impl Strategy<Value = f64> {
    -100.0..100.0f64
}

fn vec3(planar: bool) -> impl Strategy<Value = DVec3> {
    (coord(), coord(), coord())
        .prop_map(move |(x, y, z)| DVec3::new(x, y, if planar { 0.0 } else { z }))
}

/// Random Bézier curves of degree 1–7, planar or 3D.
fn bezier() -> impl Strategy<Value = Bezier> {
    (1usize..=7, any::<bool>()).prop_flat_map(|(n, planar)| {
        prop::collection::vec(vec3(planar), n + 1).prop_map(|p| Bezier::new(p).unwrap())
    })
}

fn planar_bezier() -> impl Strategy<Value = Bezier> {
    (1usize..=7).prop_flat_map(|n| {
        prop::collection::vec(vec3(true), n + 1).prop_map(|p| Bezier::new(p).unwrap())
    })
}

fn hermite_curve() -> impl Strategy<Value = Hermite> {
    (vec3(false), vec3(false), vec3(false), vec3(false))
        .prop_map(|(a, b, c, d)| Hermite::new(a, b, c, d))
}

fn unit() -> impl Strategy<Value = f64> {
    0.0..=1.0f64
}

/// Size of the control polygon, to scale f64 comparisons: the routes compared here
/// differ by O(n²) roundings of values of that size (ε ≈ 1.1e-16), and degree-7 power
/// coefficients amplify by up to C(7,3)·2³ ≈ 280; 1e-10 relative covers both with margin.
fn scale(b: &Bezier) -> f64 {
    b.control_points()
        .iter()
        .fold(1.0f64, |m, p| m.max(p.abs().max_element()))
}

const REL: f64 = 1e-10;

fn config() -> ProptestConfig {
    ProptestConfig::with_cases(256)
}

// ---------------------------------------------------------------- properties (§3)

proptest! {
    #![proptest_config(config())]

    #[test]
    fn convex_hull(b in bezier(), t in unit(), dirs in prop::collection::vec(vec3(false), 16)) {
        // Support-function test: for every direction d, d·Q(t) lies between the least and
        // greatest d·Pi, which holds for every direction exactly when Q(t) is in the hull.
        let q = b.eval(t);
        let s = scale(&b);
        for d in dirs {
            let Some(d) = d.try_normalize() else { continue };
            let proj: Vec<f64> = b.control_points().iter().map(|p| p.dot(d)).collect();
            let lo = proj.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = proj.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            prop_assert!(q.dot(d) >= lo - REL * s && q.dot(d) <= hi + REL * s);
        }
    }

    #[test]
    fn affine_invariance(b in bezier(), t in unit(), m in prop::array::uniform9(-2.0..2.0f64), off in vec3(false)) {
        let a = DMat3::from_cols_array(&m);
        let map = |p: DVec3| a * p + off;
        let mapped = Bezier::new(b.control_points().iter().map(|p| map(*p)).collect()).unwrap();
        let s = scale(&b) * 10.0;
        prop_assert!((mapped.eval(t) - map(b.eval(t))).length() <= REL * s);
    }

    #[test]
    fn parameter_interval_invariance(b in bezier(), t in unit(), a in -10.0..10.0f64, len in 0.1..10.0f64, k in 0usize..4) {
        // On [a, a+len] the point at u = a + t·len is Q(t), and d^k/du^k = d^k/dt^k / len^k.
        let u = a + t * len;
        let du = b.derivative_on(k, u, a, a + len).unwrap() * len.powi(k as i32);
        let dt = b.derivative(k, t);
        prop_assert!((du - dt).length() <= REL * (dt.length() + scale(&b)) * 100.0);
        // Trimming to a sub-interval and reparametrizing keeps the shape: Q̄(v) = Q(t1 + vΔt).
        let (t1, t2) = (t * 0.5, 0.5 + t * 0.5);
        if t2 > t1 {
            let trimmed = b.trim(t1, t2).unwrap();
            for v in [0.0, 0.3, 0.7, 1.0] {
                prop_assert!((trimmed.eval(v) - b.eval(t1 + v * (t2 - t1))).length() <= REL * scale(&b) * 10.0);
            }
        }
    }

    #[test]
    fn reversal_symmetry(b in bezier(), h in hermite_curve(), t in unit()) {
        prop_assert!((b.reverse().eval(1.0 - t) - b.eval(t)).length() <= REL * scale(&b));
        let s = h.geometry().iter().fold(1.0f64, |m, v| m.max(v.length()));
        prop_assert!((h.reverse().eval(1.0 - t) - h.eval(t)).length() <= REL * s);
    }

    #[test]
    fn linear_precision(a in vec3(false), d in vec3(false), params in prop::collection::vec(-1.0..2.0f64, 2..=8), t in unit()) {
        let pts: Vec<DVec3> = params.iter().map(|s| a + *s * d).collect();
        let b = Bezier::new(pts).unwrap();
        let q = b.eval(t) - a;
        let dist = if d.length() > 0.0 { q.cross(d).length() / d.length() } else { q.length() };
        prop_assert!(dist <= REL * scale(&b));
    }

    #[test]
    fn variation_diminishing(b in planar_bezier(), p in vec3(true), angle in 0.0..std::f64::consts::TAU) {
        // A line through p with normal (cos, sin): crossings of the curve (counted as sign
        // changes of the signed distance along 2001 samples; a dense sampling can only
        // miss crossings) never exceed those of the control polygon.
        let nrm = DVec3::new(angle.cos(), angle.sin(), 0.0);
        let signs = |values: &mut dyn Iterator<Item = f64>| {
            let mut last = 0.0f64;
            let mut changes = 0;
            for v in values {
                if v != 0.0 {
                    if last != 0.0 && v.signum() != last.signum() { changes += 1; }
                    last = v;
                }
            }
            changes
        };
        let poly = signs(&mut b.control_points().iter().map(|q| (*q - p).dot(nrm)));
        let curve = signs(&mut (0..=2000).map(|k| (b.eval(k as f64 / 2000.0) - p).dot(nrm)));
        prop_assert!(curve <= poly, "curve crosses {} times, polygon {}", curve, poly);
    }

    #[test]
    fn endpoint_interpolation(b in bezier(), h in hermite_curve()) {
        let p = b.control_points();
        prop_assert_eq!(b.eval(0.0), p[0]);
        prop_assert!((b.eval(1.0) - p[p.len() - 1]).length() <= REL * scale(&b));
        prop_assert!((h.eval(0.0) - h.p0).length() <= 1e-12 * h.p0.length().max(1.0));
        prop_assert!((h.eval(1.0) - h.p1).length() <= REL * 1000.0);
        prop_assert!((h.derivative(1, 0.0) - h.t0).length() <= REL * 1000.0);
        prop_assert!((h.derivative(1, 1.0) - h.t1).length() <= REL * 1000.0);
    }

    #[test]
    fn pseudo_local_control(b in bezier(), i in 0usize..8, delta in vec3(false)) {
        // Moving Pi by δ moves Q(t) by δ·B(i,n)(t), which peaks at t = i/n.
        prop_assume!(delta.length() > 1.0);
        let n = b.degree();
        let i = i % (n + 1);
        let mut moved = b.control_points().to_vec();
        moved[i] += delta;
        let moved = Bezier::new(moved).unwrap();
        let samples = 1000;
        let best = (0..=samples)
            .map(|k| k as f64 / samples as f64)
            .max_by(|&s, &u| {
                let ds = (moved.eval(s) - b.eval(s)).length();
                let du = (moved.eval(u) - b.eval(u)).length();
                ds.total_cmp(&du)
            })
            .unwrap();
        prop_assert!((best - i as f64 / n as f64).abs() <= 1.5 / samples as f64);
    }

    // ------------------------------------------------------------ agreement of routes

    #[test]
    fn three_evaluations_agree(b in bezier(), t in unit()) {
        let d = b.eval_de_casteljau(t);
        prop_assert!((b.eval_bernstein(t) - d).length() <= REL * scale(&b));
        prop_assert!((b.eval_matrix(t) - d).length() <= REL * scale(&b));
    }

    #[test]
    fn s_matrix_trim_equals_double_split(b in bezier(), a in unit(), c in unit()) {
        let (t1, t2) = (a.min(c), a.max(c));
        prop_assume!(t2 - t1 > 1e-3);
        let s = b.trim(t1, t2).unwrap();
        let d = b.trim_by_splits(t1, t2).unwrap();
        for (x, y) in s.control_points().iter().zip(d.control_points()) {
            prop_assert!((*x - *y).length() <= REL * scale(&b) * 10.0);
        }
    }

    #[test]
    fn bezier_hermite_round_trip(points in prop::collection::vec(vec3(false), 2..=4), t in unit()) {
        let b = Bezier::new(points).unwrap();
        let h = b.to_hermite().unwrap();
        let hm = b.to_hermite_by_matrix().unwrap();
        for (x, y) in h.geometry().iter().zip(hm.geometry()) {
            prop_assert!((*x - y).length() <= REL * scale(&b) * 10.0);
        }
        let back = h.to_bezier();
        let cubic = b.elevated_to(3);
        for (x, y) in back.control_points().iter().zip(cubic.control_points()) {
            prop_assert!((*x - *y).length() <= REL * scale(&b));
        }
        prop_assert!((h.eval(t) - b.eval(t)).length() <= REL * scale(&b) * 10.0);
        prop_assert!((h.eval_matrix(t) - h.eval_basis(t)).length() <= REL * scale(&b) * 10.0);
    }

    #[test]
    fn elevation_keeps_every_point(b in bezier(), k in 1usize..4, t in unit()) {
        let once = b.elevate();
        let many = b.elevate_by(k);
        prop_assert_eq!(once.degree(), b.degree() + 1);
        prop_assert_eq!(many.degree(), b.degree() + k);
        prop_assert!((once.eval(t) - b.eval(t)).length() <= REL * scale(&b));
        prop_assert!((many.eval(t) - b.eval(t)).length() <= REL * scale(&b));
    }

    #[test]
    fn split_pieces_reproduce_the_curve(b in bezier(), s in 0.01..0.99f64, v in unit(), k in 0u32..4) {
        let (l, r) = b.split_at(s).unwrap();
        prop_assert!((l.eval(v) - b.eval(v * s)).length() <= REL * scale(&b));
        prop_assert!((r.eval(v) - b.eval(s + v * (1.0 - s))).length() <= REL * scale(&b));
        let pieces = b.subdivide(k).unwrap();
        let count = pieces.len() as f64;
        prop_assert_eq!(pieces.len(), 1 << k);
        for (i, p) in pieces.iter().enumerate() {
            prop_assert!((p.eval(v) - b.eval((i as f64 + v) / count)).length() <= REL * scale(&b));
        }
    }

    #[test]
    fn derivatives_agree(b in bezier(), t in 0.01..0.99f64) {
        // Hodograph vs the split tangent vs the endpoint formulas.
        let d = b.derivative(1, t);
        let dscale = scale(&b) * b.degree() as f64 * 2.0;
        prop_assert!((b.hodograph().eval(t) - d).length() <= REL * dscale * 100.0);
        prop_assert!((b.tangent_from_split(t).unwrap() - d).length() <= REL * dscale * 100.0);
        let e = b.end_derivatives();
        prop_assert!((e.start_first - b.derivative(1, 0.0)).length() <= REL * dscale);
        prop_assert!((e.end_first - b.derivative(1, 1.0)).length() <= REL * dscale);
        prop_assert!((e.start_second - b.derivative(2, 0.0)).length() <= REL * dscale * 100.0);
        prop_assert!((e.end_second - b.derivative(2, 1.0)).length() <= REL * dscale * 100.0);
        let on = b.end_derivatives_on(2.0, 6.0).unwrap();
        prop_assert!((on.end_second * 16.0 - e.end_second).length() <= REL * dscale * 100.0);
        prop_assert!((on.start_first * 4.0 - e.start_first).length() <= REL * dscale);
    }

    #[test]
    fn hermite_trims_agree(h in hermite_curve(), a in unit(), c in unit(), v in unit()) {
        let (t1, t2) = (a.min(c), a.max(c));
        prop_assume!(t2 - t1 > 1e-3);
        let r = h.trim(t1, t2).unwrap();
        let s = h.trim_by_matrix(t1, t2).unwrap();
        for (x, y) in r.geometry().iter().zip(s.geometry()) {
            prop_assert!((*x - y).length() <= REL * 1e4);
        }
        prop_assert!((r.eval(v) - h.eval(t1 + v * (t2 - t1))).length() <= REL * 1e4);
    }

    #[test]
    fn max_second_derivative_bounds_samples(b in bezier()) {
        let m = b.max_second_derivative();
        for k in 0..=100 {
            let t = k as f64 / 100.0;
            prop_assert!(b.derivative(2, t).length() <= m * (1.0 + 1e-12) + 1e-9);
        }
    }
}

// ---------------------------------------------------------------- Hermite by hand

#[test]
fn hermite_reparametrization_scales_tangents() {
    let h = Hermite::new(DVec3::ZERO, DVec3::X * 4.0, DVec3::Y * 6.0, -DVec3::Y * 6.0);
    // Map t ∈ [0,1] to v ∈ [2, 6]: a = (2 − 6)/(0 − 1) = 4 (DESIGN.md §7 erratum).
    let (a, b) = Hermite::affine_map(0.0, 1.0, 2.0, 6.0).unwrap();
    assert_eq!((a, b), (4.0, 2.0));
    let r = h.reparametrize(a, b).unwrap();
    assert_eq!(r.t0, DVec3::Y * 1.5);
    assert_eq!(r.p1, h.p1);
    // dQ/dv by central differences at v = 4 equals Q'(t = 1/2)/a.
    let q = |v: f64| h.eval((v - b) / a);
    let fd = (q(4.0 + 1e-6) - q(4.0 - 1e-6)) / 2e-6;
    assert!((fd - h.derivative(1, 0.5) / a).length() < 1e-6);
    assert!(matches!(
        h.reparametrize(0.0, 1.0),
        Err(Error::OutOfDomain { .. })
    ));
}

#[test]
fn hermite_interpolation_rejects_repeated_parameters() {
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::ONE];
    assert!(matches!(
        Hermite::interpolate(p, [0.0, 0.5, 0.5, 1.0]),
        Err(Error::Singular(_))
    ));
    // Distinct, non-uniform parameters: the result passes through every point.
    let params = [0.0, 0.2, 0.7, 1.0];
    let h = Hermite::interpolate(p, params).unwrap();
    for (x, t) in p.iter().zip(params) {
        assert!((h.eval(t) - *x).length() < 1e-12);
    }
}

#[test]
fn hermite_from_directions() {
    // H = [0, (4,0,0), (0,6,0), (3,0,0)]: at s = 1/2, h1 = h2 = 1/2, h3 = 1/8, h4 = −1/8, so
    // Q(1/2) = (2,0,0) + (0,6,0)/8 − (3,0,0)/8 = (13/8, 3/4, 0). From the directions Y and X
    // and that point the lengths 6 and 3 come back exactly.
    let (p0, p1) = (DVec3::ZERO, DVec3::X * 4.0);
    let x = DVec3::new(13.0 / 8.0, 0.75, 0.0);
    let (h, residual) = Hermite::from_directions(p0, p1, DVec3::Y, DVec3::X, x, Some(0.5)).unwrap();
    assert!(residual < 1e-12);
    assert!((h.t0 - DVec3::Y * 6.0).length() < 1e-12);
    assert!((h.t1 - DVec3::X * 3.0).length() < 1e-12);
    // A point off the plane of the directions cannot be met: least squares leaves
    // exactly its z offset as residual (Z is orthogonal to both h3·u0 and h4·u1).
    let off = x + DVec3::Z * 0.25;
    let (_, residual) =
        Hermite::from_directions(p0, p1, DVec3::Y, DVec3::X, off, Some(0.5)).unwrap();
    assert!((residual - 0.25).abs() < 1e-12);
    // Chord-length estimate s = |X−P0| / (|X−P0| + |P1−X|): X is in the plane, so the
    // 2×2 system is solved exactly at that s and the curve passes X there.
    let s = x.length() / (x.length() + (p1 - x).length());
    let (h2, residual) = Hermite::from_directions(p0, p1, DVec3::Y, DVec3::X, x, None).unwrap();
    assert!(residual < 1e-12);
    assert!((h2.eval(s) - x).length() < 1e-12);
    // The seed curve's directions ±Y at s = 1/2 are singular: h3·u0 = Y/8 and h4·u1 = Y/8
    // are parallel, so only α + β is determined.
    assert!(matches!(
        Hermite::from_directions(
            p0,
            p1,
            DVec3::Y,
            -DVec3::Y,
            DVec3::new(2.0, 1.5, 0.0),
            Some(0.5)
        ),
        Err(Error::Singular(_))
    ));
    // s at an end determines nothing.
    assert!(matches!(
        Hermite::from_directions(p0, p1, DVec3::Y, DVec3::X, x, Some(0.0)),
        Err(Error::Singular(_))
    ));
}

#[test]
fn hermite_joins() {
    let q1 = Hermite::new(DVec3::ZERO, DVec3::X, DVec3::X, DVec3::Y);
    let q3 = Hermite::new(
        DVec3::new(3.0, 1.0, 0.0),
        DVec3::new(4.0, 0.0, 0.0),
        DVec3::X * 2.0,
        DVec3::X,
    );
    let c1 = Hermite::join_c1(&q1, &q3);
    let joints = |m: &Hermite| {
        (
            classify_joint(&q1, m, [0.0, 1.0, 2.0], 1e-9).unwrap().class,
            classify_joint(m, &q3, [1.0, 2.0, 3.0], 1e-9).unwrap().class,
        )
    };
    let (a, b) = joints(&c1);
    assert!(a >= Continuity::C1 && b >= Continuity::C1);
    let g1 = Hermite::join_g1(&q1, &q3, 2.0, 0.5).unwrap();
    assert_eq!(joints(&g1).0, Continuity::G1);
    let g0 = Hermite::join_g0(&q1, &q3, -DVec3::Y, DVec3::Y);
    assert_eq!(joints(&g0), (Continuity::C0, Continuity::C0));
    // k must be > 0 (the notes' "k ≠ 1" is a slip).
    assert!(Hermite::join_g1(&q1, &q3, 0.0, 1.0).is_err());
    assert!(Hermite::join_g1(&q1, &q3, 1.0, -1.0).is_err());
}

// ---------------------------------------------------------------- input errors

#[test]
fn input_errors_are_typed() {
    assert_eq!(
        Bezier::new(vec![DVec3::ZERO]),
        Err(Error::TooFewPoints { got: 1 })
    );
    assert!(matches!(
        Bezier::from_coords(&[vec![0.0, 0.0], vec![1.0, 2.0, 3.0]]),
        Err(Error::DimensionMismatch {
            point: 1,
            expected: 2,
            got: 3
        })
    ));
    assert!(matches!(
        Bezier::from_coords(&[vec![0.0], vec![1.0]]),
        Err(Error::BadDimension { point: 0, got: 1 })
    ));
    assert!(matches!(
        Bezier::from_2d(&[[0.0, 0.0], [f64::NAN, 1.0]]),
        Err(Error::NonFinite { .. })
    ));
    let b = Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]).unwrap();
    assert!(matches!(b.trim(0.6, 0.4), Err(Error::BadInterval { .. })));
    assert!(matches!(b.trim(0.5, 0.5), Err(Error::BadInterval { .. })));
    assert!(matches!(b.split_at(1.5), Err(Error::OutOfDomain { .. })));
    assert!(matches!(
        b.tangent_from_split(0.0),
        Err(Error::OutOfDomain { .. })
    ));
    assert!(matches!(
        b.derivative_on(1, 0.5, 1.0, 1.0),
        Err(Error::BadInterval { .. })
    ));
    assert!(matches!(
        b.elevate_by(2).to_hermite(),
        Err(Error::DegreeTooHigh { .. })
    ));
    assert!(matches!(
        Hermite::try_new(DVec3::ZERO, DVec3::INFINITY, DVec3::ZERO, DVec3::ZERO),
        Err(Error::NonFinite { .. })
    ));
}

// ---------------------------------------------------------------- continuity (§4)

fn bz(points: &[[f64; 2]]) -> Bezier {
    Bezier::from_2d(points).unwrap()
}

#[test]
fn classify_hand_examples() {
    // P = (0,0),(1,0),(2,0),(3,0) on [0,1]: P'(1) = 3(1,0) = (3,0), P''(1) = 0.
    let p = bz(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]);
    // Q = quadratic (3,0),(4,0),(5,0) on [1,2]: Q'(0) = 2(1,0) = (2,0) → C1 fails
    // (|3 − 2| = 1), same direction → G1; collinear, so the curvature vectors are both 0.
    let q = bz(&[[3.0, 0.0], [4.0, 0.0], [5.0, 0.0]]);
    let j = classify_joint(&p, &q, [0.0, 1.0, 2.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::G2);
    assert!((j.first_mismatch - 1.0).abs() < 1e-12);
    // Same Q on the unequal interval [1, 5/3] (h_Q = 2/3): Q'/h_Q = (2,0)·3/2 = (3,0)
    // = P'(1) → C1; Q'' = 0 = P'' → C2.
    let j = classify_joint(&p, &q, [0.0, 1.0, 1.0 + 2.0 / 3.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::C2);
    assert_eq!(j.next_failure, None);

    // Mixed degrees: cubic P = (0,0),(1,1),(2,1),(3,0) on [0,2] (h_P = 2):
    // P'(1)/h = 3(1,−1)/2 = (1.5,−1.5); P''(1)/h² = 6((3,0) − 2(2,1) + (1,1))/4 = 6(0,−1)/4 = (0,−1.5).
    let p = bz(&[[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 0.0]]);
    // Quartic Q on [2,3] (h_Q = 1) with C1: Q1 = Q0 + (1.5,−1.5)/4 = (3.375,−0.375);
    // C2: Q2 = 2Q1 − Q0 + (0,−1.5)/12 = (3.75,−0.875).
    let q = bz(&[
        [3.0, 0.0],
        [3.375, -0.375],
        [3.75, -0.875],
        [5.0, -1.0],
        [6.0, 0.0],
    ]);
    let j = classify_joint(&p, &q, [0.0, 2.0, 3.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::C2);
    // Move Q2 off the second-derivative condition: C1 only. Second mismatch
    // = 12·|ΔQ2| = 12·0.125 = 1.5 (Q'' = m(m−1)(Q2 − 2Q1 + Q0)).
    let q_c1 = bz(&[
        [3.0, 0.0],
        [3.375, -0.375],
        [3.75, -1.0],
        [5.0, -1.0],
        [6.0, 0.0],
    ]);
    let j = classify_joint(&p, &q_c1, [0.0, 2.0, 3.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::C1);
    assert!((j.second_mismatch - 1.5).abs() < 1e-12);
    // Scale Q1 along the tangent: G1 (same direction, length differs).
    let q_g1 = bz(&[
        [3.0, 0.0],
        [3.75, -0.75],
        [3.75, -1.0],
        [5.0, -1.0],
        [6.0, 0.0],
    ]);
    assert_eq!(
        classify_joint(&p, &q_g1, [0.0, 2.0, 3.0], 1e-9)
            .unwrap()
            .class,
        Continuity::G1
    );
    // Turn it: C0, the angle is that between (1,−1) and (1,0), π/4.
    let q_c0 = bz(&[[3.0, 0.0], [4.0, 0.0], [5.0, 1.0]]);
    let j = classify_joint(&p, &q_c0, [0.0, 2.0, 3.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::C0);
    assert!((j.next_failure.unwrap() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    // Gap of 0.5.
    let q_gap = bz(&[[3.0, 0.5], [4.0, 0.0]]);
    let j = classify_joint(&p, &q_gap, [0.0, 2.0, 3.0], 1e-9).unwrap();
    assert_eq!((j.class, j.next_failure), (Continuity::Gap, Some(0.5)));
}

/// Where a segment's first derivative vanishes at the joint (coincident control
/// points, as SVG writes them), its direction there is the curve's own: that of
/// its first control point apart from the end.
#[test]
fn classify_vanishing_end_derivatives() {
    let angle = |p: &[[f64; 2]], q: &[[f64; 2]]| {
        classify_joint(&bz(p), &bz(q), [0.0, 1.0, 2.0], 1e-9).unwrap()
    };
    // A line along x, then a quadratic leaving its start towards (2,1): Q'(0) = 0,
    // Q leaves along Q2 − Q0 = (1,1), π/4 away.
    let j = angle(
        &[[0.0, 0.0], [1.0, 0.0]],
        &[[1.0, 0.0], [1.0, 0.0], [2.0, 1.0]],
    );
    assert_eq!(j.class, Continuity::C0);
    assert!((j.tangent_angle - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    assert_eq!(j.next_failure, Some(j.tangent_angle));
    // A cubic whose first three points coincide leaves along Q3 − Q0: on with the
    // line, so the joint is G1 (and C1 fails: P' = (1,0), Q'(0) = 0).
    let j = angle(
        &[[4.0, 3.0], [5.0, 3.0]],
        &[[5.0, 3.0], [5.0, 3.0], [5.0, 3.0], [6.0, 3.0]],
    );
    assert_eq!(j.class, Continuity::G1);
    assert!(j.tangent_angle.abs() < 1e-12);
    assert!((j.first_mismatch - 1.0).abs() < 1e-12);
    // The end of P likewise: P2 = P3, so P arrives along P3 − P1 = (1,0).
    let j = angle(
        &[[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [2.0, 1.0]],
        &[[2.0, 1.0], [3.0, 1.0]],
    );
    assert_eq!(j.class, Continuity::G1);
    // Both derivatives zero at a right-angled corner: parametrically C1 (P' = Q'
    // = 0), and the angle between the directions is π/2.
    let j = angle(
        &[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]],
        &[[1.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
    );
    assert_eq!(j.class, Continuity::C1);
    assert!((j.tangent_angle - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // A point has no direction: π against a line, 0 against another point.
    let point = [[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]];
    let j = angle(&[[0.0, 0.0], [1.0, 0.0]], &point);
    assert_eq!(
        (j.class, j.tangent_angle),
        (Continuity::C0, std::f64::consts::PI)
    );
    assert_eq!(angle(&point, &point).tangent_angle, 0.0);
}

#[test]
fn g2_without_c2() {
    // A circle-like joint: P ends at (1,0) moving (0,1) with curvature vector (−1,0)
    // (P' = (0,1), P'' = (−1,0): κ = P''⊥/|P'|² = (−1,0)). Q on an interval twice as long
    // is C1-broken by speed: Q' = (0,2), Q'' = (−4,0) gives κ = (−4,0)/4 = (−1,0) → G2.
    // Build both as quadratics from their start/end data: P(t) on [0,1] with P(1) = (1,0),
    // P'(1) = (0,1), P'' = (−1,0): P = (1,0) + (0,1)(t−1) + ½(−1,0)(t−1)².
    let pq = |t: f64| DVec3::new(1.0 - 0.5 * (t - 1.0) * (t - 1.0), t - 1.0, 0.0);
    // Quadratic control points: P0 = P(0), P2 = P(1), P1 = P0 + P'(0)/2 with P'(0) = (1, 1).
    let p = Bezier::new(vec![pq(0.0), pq(0.0) + DVec3::new(0.5, 0.5, 0.0), pq(1.0)]).unwrap();
    // Q(s) = (1,0) + (0,2)s + ½(−4,0)s², s ∈ [0,1] (interval [1,2], h = 1).
    let qq = |s: f64| DVec3::new(1.0 - 2.0 * s * s, 2.0 * s, 0.0);
    let q = Bezier::new(vec![qq(0.0), qq(0.0) + DVec3::new(0.0, 1.0, 0.0), qq(1.0)]).unwrap();
    let j = classify_joint(&p, &q, [0.0, 1.0, 2.0], 1e-9).unwrap();
    assert_eq!(j.class, Continuity::G2);
    assert!((j.first_mismatch - 1.0).abs() < 1e-12);
    assert!((j.second_mismatch - 3.0).abs() < 1e-12);
}

#[test]
fn extension_by_hand() {
    // P = (0,0),(1,2),(3,3),(4,0) on [0,1]: P'(1) = 3((4,0) − (3,3)) = (3,−9);
    // P''(1) = 6((4,0) − 2(3,3) + (1,2)) = 6(−1,−4) = (−6,−24).
    let p = bz(&[[0.0, 0.0], [1.0, 2.0], [3.0, 3.0], [4.0, 0.0]]);
    // Quadratic Q on [1,3] (h_Q = 2) with C2: Q1 = (4,0) + 2(3,−9)/2 = (7,−9);
    // Q2 = 2Q1 − Q0 + 4(−6,−24)/2 = (14,−18) − (4,0) + (−12,−48) = (−2,−66).
    let e = extend(&p, [0.0, 1.0, 3.0], 2, 2, &[]).unwrap();
    assert_eq!(e.fixed, 3);
    let want = [
        DVec3::new(4.0, 0.0, 0.0),
        DVec3::new(7.0, -9.0, 0.0),
        DVec3::new(-2.0, -66.0, 0.0),
    ];
    assert_all_close(e.curve.control_points(), &want, "C2 extension");
    assert_eq!(
        classify_joint(&p, &e.curve, [0.0, 1.0, 3.0], 1e-9)
            .unwrap()
            .class,
        Continuity::C2
    );
    // Quintic C1 on [1, 1.5]: Q1 = (4,0) + 0.5(3,−9)/5 = (4.3,−0.9); four free points follow.
    let free = [
        DVec3::new(5.0, 0.0, 0.0),
        DVec3::new(6.0, 1.0, 0.0),
        DVec3::new(7.0, 0.0, 0.0),
        DVec3::new(8.0, 0.0, 0.0),
    ];
    let e = extend(&p, [0.0, 1.0, 1.5], 5, 1, &free).unwrap();
    assert_eq!(e.fixed, 2);
    assert_close(
        e.curve.control_points()[1],
        DVec3::new(4.3, -0.9, 0.0),
        "C1 extension",
    );
    assert_eq!(&e.curve.control_points()[2..], &free);
    let class = classify_joint(&p, &e.curve, [0.0, 1.0, 1.5], 1e-9)
        .unwrap()
        .class;
    assert!(class >= Continuity::C1);
    // Wrong number of free points, k > 2, degree too low.
    assert!(extend(&p, [0.0, 1.0, 2.0], 3, 1, &[]).is_err());
    assert!(extend(&p, [0.0, 1.0, 2.0], 3, 3, &[]).is_err());
    assert!(extend(&p, [0.0, 1.0, 2.0], 1, 2, &[]).is_err());
}

#[test]
fn bridge_by_hand() {
    // P = line (0,0)→(1,0) on [0,1]: P' = (1,0), P'' = 0.
    // Q = line (3,1)→(4,1) on [3,4]: Q' = (1,0), Q'' = 0. Bridge on [1,3] (h = 2).
    let p = bz(&[[0.0, 0.0], [1.0, 0.0]]);
    let q = bz(&[[3.0, 1.0], [4.0, 1.0]]);
    // C1/C1: minimal degree 3: B1 = (1,0) + 2(1,0)/3 = (5/3, 0), B2 = (3,1) − 2(1,0)/3 = (7/3, 1).
    let b = bridge(&p, (0.0, 1.0), &q, (3.0, 4.0), 1, 1, None).unwrap();
    assert_eq!(b.interval, (1.0, 3.0));
    let want = [
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(5.0 / 3.0, 0.0, 0.0),
        DVec3::new(7.0 / 3.0, 1.0, 0.0),
        DVec3::new(3.0, 1.0, 0.0),
    ];
    assert_all_close(b.curve.control_points(), &want, "C1-C1 bridge");
    // Mixed C2 start / C0 end: degree 3 with B0..B2 pinned by P and B3 = Q0.
    // B1 = (5/3,0); B2 = 2B1 − B0 + 4·0/6 = (7/3, 0).
    let b = bridge(&p, (0.0, 1.0), &q, (3.0, 4.0), 2, 0, None).unwrap();
    let want = [
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(5.0 / 3.0, 0.0, 0.0),
        DVec3::new(7.0 / 3.0, 0.0, 0.0),
        DVec3::new(3.0, 1.0, 0.0),
    ];
    assert_all_close(b.curve.control_points(), &want, "C2-C0 bridge");
    // C2/C2 with a curved P (quadratic, P'' ≠ 0) and unequal intervals; check by the classifier.
    let pc = bz(&[[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]]);
    let qc = Bezier::new(vec![
        DVec3::new(5.0, 0.0, 1.0),
        DVec3::new(6.0, 1.0, 2.0),
        DVec3::new(7.0, 0.0, 0.0),
        DVec3::new(8.0, 3.0, 0.0),
    ])
    .unwrap();
    let b = bridge(&pc, (0.0, 0.5), &qc, (2.0, 5.0), 2, 2, None).unwrap();
    assert_eq!(b.curve.degree(), 5);
    assert_eq!(
        classify_joint(&pc, &b.curve, [0.0, 0.5, 2.0], 1e-9)
            .unwrap()
            .class,
        Continuity::C2
    );
    assert_eq!(
        classify_joint(&b.curve, &qc, [0.5, 2.0, 5.0], 1e-9)
            .unwrap()
            .class,
        Continuity::C2
    );
    // Requested degree 7: the elevated minimal bridge, still C2 at both ends.
    let b7 = bridge(&pc, (0.0, 0.5), &qc, (2.0, 5.0), 2, 2, Some(7)).unwrap();
    assert_eq!(b7.curve.degree(), 7);
    assert!((b7.curve.eval(0.3) - b.curve.eval(0.3)).length() < 1e-12);
    assert_eq!(
        classify_joint(&b7.curve, &qc, [0.5, 2.0, 5.0], 1e-9)
            .unwrap()
            .class,
        Continuity::C2
    );
    assert!(bridge(&pc, (0.0, 0.5), &qc, (2.0, 5.0), 2, 2, Some(4)).is_err());
    // A joint inside P: leave the quadratic at s = 0.25 (its midpoint (1,1), tangent
    // P'(1/2)/h = (2,0)/0.5 = (4,0)); the kept half of P is C1 to the bridge.
    let b = bridge_at(
        &pc,
        (0.0, 0.5),
        Some(0.25),
        &qc,
        (2.0, 5.0),
        None,
        1,
        1,
        None,
    )
    .unwrap();
    assert_eq!(b.interval, (0.25, 2.0));
    assert_close(
        b.curve.control_points()[0],
        DVec3::new(1.0, 1.0, 0.0),
        "inside joint",
    );
    assert_close(
        b.curve.control_points()[1],
        DVec3::new(1.0 + 4.0 * 1.75 / 3.0, 1.0, 0.0),
        "inside joint",
    );
    let (kept, iv) = &b.p;
    assert_eq!(*iv, (0.0, 0.25));
    assert!(
        classify_joint(kept, &b.curve, [0.0, 0.25, 2.0], 1e-9)
            .unwrap()
            .class
            >= Continuity::C1
    );
}

// ------------------------------------------------- the CPU tessellator's threads

/// The bits of every coordinate of `vertices` (f32 `==` would take −0 for +0).
fn bits<const C: usize>(vertices: &[[f32; C]]) -> Vec<[u32; C]> {
    vertices.iter().map(|v| v.map(f32::to_bits)).collect()
}

#[test]
fn cpu_threads_and_reused_buffers_change_nothing() {
    use casteljau::{Segment, Subdivision, TessellationOptions, tessellate_cpu_into};
    // 40,000 segments (split across the cores when there are several) of every
    // degree 1–7 and Hermite: the batch's result is each segment's own, alone.
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 64.0 - 32.0
    };
    let segments: Vec<Segment> = (0..40_000)
        .map(|i| {
            let mut p = || DVec3::new(next() + 500.0, next(), next());
            if i % 8 == 7 {
                Hermite::new(p(), p(), p(), p()).into()
            } else {
                Bezier::new((0..=i % 8 + 1).map(|_| p()).collect())
                    .unwrap()
                    .into()
            }
        })
        .collect();
    let mut reused = casteljau::Tessellation::default();
    // (Reused buffers of every size: none at first, then larger than needed,
    // then smaller — emitted in part into the buffer held, the rest after it
    // grows.)
    for (tolerance, mode) in [
        (0.05, Subdivision::Exact),
        (0.5, Subdivision::Pow2),
        (0.25, Subdivision::Adaptive),
        (0.01, Subdivision::Exact),
    ] {
        let options = TessellationOptions::new(tolerance)
            .unwrap()
            .with_subdivision(mode);
        tessellate_cpu_into(&segments, &options, &mut reused).unwrap();
        assert_eq!(
            reused,
            casteljau::tessellate_cpu(&segments, &options).unwrap()
        );
        for (i, s) in segments.iter().enumerate().step_by(97) {
            let alone = casteljau::tessellate_cpu(std::slice::from_ref(s), &options).unwrap();
            assert_eq!(
                reused.segment_vertices(i),
                &alone.vertices[..],
                "segment {i}"
            );
            assert_eq!(reused.segments[i].level, alone.segments[0].level);
        }
        // Every layout: the same positions, the same ranges.
        let (mut xyz, mut xy) = (vec![[9.0f32; 3]; 5], Vec::<[f32; 2]>::new());
        let mut ranges = Vec::new();
        casteljau::tessellate_cpu_vertices_into(
            &segments,
            &options,
            VertexLayout::Vec3,
            &mut xyz,
            &mut ranges,
        )
        .unwrap();
        assert_eq!(ranges, reused.segments);
        let expected: Vec<[f32; 3]> = reused.vertices.iter().map(|v| [v[0], v[1], v[2]]).collect();
        assert_eq!(bits(&xyz), bits(&expected));
        casteljau::tessellate_cpu_vertices_into(
            &segments,
            &options,
            VertexLayout::Vec2,
            &mut xy,
            &mut ranges,
        )
        .unwrap();
        let expected: Vec<[f32; 2]> = reused.vertices.iter().map(|v| [v[0], v[1]]).collect();
        assert_eq!(bits(&xy), bits(&expected));
        let mut xyzt: Vec<[f32; 4]> = Vec::new();
        casteljau::tessellate_cpu_vertices_into(
            &segments,
            &options,
            VertexLayout::Vec4,
            &mut xyzt,
            &mut ranges,
        )
        .unwrap();
        assert_eq!(bits(&xyzt), bits(&reused.vertices));
        // A vertex type of the wrong size is refused, and an error leaves
        // nothing behind.
        assert!(matches!(
            casteljau::tessellate_cpu_vertices_into(
                &segments,
                &options,
                VertexLayout::Vec2,
                &mut xyzt,
                &mut ranges
            ),
            Err(Error::InvalidArgument(_))
        ));
        let too_fine = TessellationOptions::new(1e-9).unwrap();
        assert!(
            casteljau::tessellate_cpu_vertices_into(
                &segments,
                &too_fine,
                VertexLayout::Vec2,
                &mut xy,
                &mut ranges
            )
            .is_err()
        );
        assert!(xy.is_empty() && ranges.is_empty());
        // And tessellate_cpu_into's, which held a result.
        assert!(tessellate_cpu_into(&segments, &too_fine, &mut reused).is_err());
        assert!(reused.vertices.is_empty() && reused.segments.is_empty());
        tessellate_cpu_into(&segments, &options, &mut reused).unwrap();
    }
    // From f32 points: the same as from the Segments of the same points, cubics
    // (the fused count and emit) and quadratics (the general path), 2D and 3D.
    for (degree, dimension) in [(3, 2), (3, 3), (2, 2)] {
        let points: Vec<f32> = (0..30_000 * (degree + 1) * dimension)
            .map(|i| {
                let p = next() as f32;
                if i % dimension == 0 { p + 500.0 } else { p }
            })
            .collect();
        let f32s = BezierF32::new(&points, dimension, degree).unwrap();
        let as_segments: Vec<Segment> = points
            .chunks(dimension * (degree + 1))
            .map(|c| {
                let p = c.chunks(dimension).map(|p| {
                    DVec3::new(
                        p[0] as f64,
                        p[1] as f64,
                        p.get(2).map_or(0.0, |&z| z as f64),
                    )
                });
                Bezier::new(p.collect()).unwrap().into()
            })
            .collect();
        for mode in [Subdivision::Exact, Subdivision::Pow2, Subdivision::Adaptive] {
            let options = TessellationOptions::new(0.05)
                .unwrap()
                .with_subdivision(mode);
            let (mut a, mut ranges_a) = (Vec::<[f32; 4]>::new(), Vec::new());
            casteljau::tessellate_cpu_f32_into(
                f32s,
                &options,
                VertexLayout::Vec4,
                &mut a,
                &mut ranges_a,
            )
            .unwrap();
            let expected = casteljau::tessellate_cpu(&as_segments, &options).unwrap();
            assert_eq!(
                ranges_a, expected.segments,
                "degree {degree}, {dimension}D, {mode:?}"
            );
            assert_eq!(
                bits(&a),
                bits(&expected.vertices),
                "degree {degree}, {dimension}D, {mode:?}"
            );
        }
    }
    // Not finite, or out of range: the segment's error, as upload_f32's; the
    // first in batch order, whichever thread counted it (5,000 and 15,000 lie in
    // chunks far apart).
    let mut points = vec![1.0f32; 8 * 20_000];
    points[8 * 15_000 + 2] = f32::INFINITY;
    points[8 * 5_000 + 5] = f32::NAN;
    let options = TessellationOptions::new(0.25).unwrap();
    let (mut xy, mut ranges) = (vec![[0.0f32; 2]; 3], Vec::new());
    let batch = BezierF32::new(&points, 2, 3).unwrap();
    let e = casteljau::tessellate_cpu_f32_into(
        batch,
        &options,
        VertexLayout::Vec2,
        &mut xy,
        &mut ranges,
    );
    assert!(
        matches!(e, Err(Error::Segment { segment: 5_000, .. })),
        "{e:?}"
    );
    assert!(xy.is_empty() && ranges.is_empty());

    // The first failing segment in batch order is the error, whichever thread
    // counted it: 5,000 and 39,000 lie in chunks far apart (of 1,024 segments,
    // taken in turn by the threads).
    let mut bad = segments.clone();
    bad[39_000] = Bezier::from_2d(&[[0.0, 0.0], [1e30, 0.0], [0.0, 1.0]])
        .unwrap()
        .into();
    bad[5_000] = bad[39_000].clone();
    let options = TessellationOptions::new(1e-3).unwrap();
    match casteljau::tessellate_cpu(&bad, &options) {
        Err(Error::ToleranceTooFine { segment, .. }) => assert_eq!(segment, 5_000),
        other => panic!("{other:?}"),
    }
}

// ------------------------------------------------ adaptive subdivision (CPU)

/// Random quadratics and cubics (most of them), Hermite segments, lines and some
/// degree 4–7 segments (uniform in adaptive mode), 2D and 3D, extents from 0.1 to
/// 1000, a quarter of them far from the origin.
fn adaptive_curves(seed: u64, count: usize) -> Vec<casteljau::Segment> {
    use casteljau::Segment;
    let mut rng = common::rng::Rng(seed);
    (0..count)
        .map(|_| {
            let scale = 10f64.powf(rng.range(-1.0, 3.0));
            let offset = if rng.below(4) == 0 {
                rng.range(-1e4, 1e4)
            } else {
                0.0
            };
            let planar = rng.below(3) != 0;
            let point = |rng: &mut common::rng::Rng| {
                DVec3::new(
                    offset + rng.range(-scale, scale),
                    offset + rng.range(-scale, scale),
                    if planar {
                        0.0
                    } else {
                        rng.range(-scale, scale)
                    },
                )
            };
            let kind = rng.below(10);
            match kind {
                0 => {
                    let (p0, p1) = (point(&mut rng), point(&mut rng));
                    let (t0, t1) = (point(&mut rng) - p0, point(&mut rng) - p1);
                    Segment::Hermite(Hermite::new(p0, p1, t0 * 3.0, t1 * 3.0))
                }
                1 => Segment::Bezier(Bezier::new(vec![point(&mut rng), point(&mut rng)]).unwrap()),
                2 => {
                    let n = 4 + rng.below(4) as usize;
                    Segment::Bezier(
                        Bezier::new((0..=n).map(|_| point(&mut rng)).collect()).unwrap(),
                    )
                }
                3..=4 => {
                    Segment::Bezier(Bezier::new((0..3).map(|_| point(&mut rng)).collect()).unwrap())
                }
                _ => {
                    Segment::Bezier(Bezier::new((0..4).map(|_| point(&mut rng)).collect()).unwrap())
                }
            }
        })
        .collect()
}

/// The degenerate cases of the reliability work, in quadratic and cubic form.
fn degenerate_curves() -> Vec<casteljau::Segment> {
    let p = DVec3::new(3.0, -2.0, 1.0);
    let b = |pts: &[[f64; 2]]| casteljau::Segment::from(bz(pts));
    vec![
        // every point equal
        Bezier::new(vec![p; 3]).unwrap().into(),
        Bezier::new(vec![p; 4]).unwrap().into(),
        // coincident control points at either end, and in the middle
        b(&[[0.0, 0.0], [0.0, 0.0], [10.0, 5.0], [20.0, 0.0]]),
        b(&[[0.0, 0.0], [10.0, 5.0], [20.0, 0.0], [20.0, 0.0]]),
        b(&[[0.0, 0.0], [10.0, 10.0], [10.0, 10.0], [20.0, 0.0]]),
        // zero end tangents: a straight Hermite with a speed profile
        Hermite::new(p, p + DVec3::X * 10.0, DVec3::ZERO, DVec3::ZERO).into(),
        // a cusp, and a loop
        b(&[[0.0, 0.0], [10.0, 10.0], [0.0, 10.0], [10.0, 0.0]]),
        b(&[[0.0, 0.0], [30.0, 20.0], [-20.0, 20.0], [10.0, 0.0]]),
        // collinear, doubling back (Q'·u < 0 on part of the curve)
        b(&[[0.0, 0.0], [10.0, 0.0], [-5.0, 0.0], [3.0, 0.0]]),
        b(&[[0.0, 0.0], [10.0, 0.0], [3.0, 0.0]]),
        b(&[[0.0, 0.0], [-4.0, 0.0], [3.0, 0.0]]),
        // collinear, evenly spaced: a line in cubic form
        b(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]),
        // end points equal: a closed loop as one cubic, and a spike
        b(&[[0.0, 0.0], [20.0, 20.0], [-20.0, 20.0], [0.0, 0.0]]),
        b(&[[0.0, 0.0], [20.0, 0.0], [0.0, 0.0]]),
        // a sharp corner nearly: a long cubic with one tight turn
        b(&[[0.0, 0.0], [100.0, 0.0], [100.0, 0.01], [0.0, 0.01]]),
    ]
}

#[test]
fn adaptive_mode_keeps_the_hausdorff_bound_on_the_cpu() {
    use casteljau::{Subdivision, TessellationOptions, tessellate_cpu};
    // Every piece's Hausdorff distance to the curve, certified (not only sampled),
    // within the tolerance; never more pieces than exact mode; and on these curves
    // fewer in all.
    let mut rows = Vec::new();
    for (seed, tolerance) in [(1, 0.25), (2, 0.01), (3, 1.0), (4, 1e-3)] {
        let curves: Vec<_> = adaptive_curves(seed, 1500)
            .into_iter()
            .filter(|s| {
                casteljau::finest_tolerance(s, Subdivision::Adaptive).unwrap() < tolerance * 0.5
            })
            .collect();
        assert!(curves.len() > 1000, "{} kept", curves.len());
        let adaptive = TessellationOptions::new(tolerance)
            .unwrap()
            .with_subdivision(Subdivision::Adaptive);
        let exact = adaptive.with_subdivision(Subdivision::Exact);
        let a = tessellate_cpu(&curves, &adaptive).unwrap();
        let e = tessellate_cpu(&curves, &exact).unwrap();
        common::assert_vertices_in(&curves, &a, false, true);
        let worst = common::assert_hausdorff(&curves, &a, tolerance);
        for (i, (ra, re)) in a.segments.iter().zip(&e.segments).enumerate() {
            assert!(
                ra.count <= re.count,
                "segment {i}: {} pieces against exact's {}",
                ra.count - 1,
                re.count - 1
            );
        }
        let pieces = |t: &casteljau::Tessellation| t.vertices.len() - t.segments.len();
        assert!(pieces(&a) < pieces(&e));
        rows.push(format!(
            "{tolerance}: {} segments, adaptive {} pieces, exact {} ({:.3}×); worst {worst:.4}× the tolerance",
            curves.len(),
            pieces(&a),
            pieces(&e),
            pieces(&a) as f64 / pieces(&e) as f64
        ));
    }
    eprintln!("{}", rows.join("\n"));
}

#[test]
fn adaptive_mode_at_fine_tolerances_keeps_its_placements() {
    use casteljau::{Subdivision, TessellationOptions, tessellate_cpu};
    // Random cubics in a 100-unit box at 1e-3 (`box_cubics`): hundreds of pieces
    // each, more than 32 bins resolve around a sharp turn. When one more piece per
    // round was all a repeated failure added, a third of these ran out of rounds
    // and took the uniform count (208 of 600; 0.72× exact mode's pieces in all);
    // growing by N/16, 7 of 600 (0.55×); with the first table's upper sum (stop
    // 28), 5 (0.52×). (Segments above 512 pieces, which are
    // never placed, would count as uniform too: none here.) The bound itself is the
    // other tests' concern; tests/gpu.rs holds the GPU to the same.
    let curves = common::box_cubics(17, 600);
    let adaptive = TessellationOptions::new(1e-3)
        .unwrap()
        .with_subdivision(Subdivision::Adaptive);
    let a = tessellate_cpu(&curves, &adaptive).unwrap();
    let e = tessellate_cpu(&curves, &adaptive.with_subdivision(Subdivision::Exact)).unwrap();
    let uniform = common::about_uniform(&a, &e);
    let pieces = |t: &casteljau::Tessellation| (t.vertices.len() - t.segments.len()) as f64;
    let ratio = pieces(&a) / pieces(&e);
    eprintln!(
        "{uniform} of {} uniform, {ratio:.3}× exact mode's pieces",
        curves.len()
    );
    assert!(
        uniform * 20 < curves.len(),
        "{uniform} of {} took the uniform count",
        curves.len()
    );
    assert!(ratio < 0.7, "{ratio:.3}× exact mode's pieces");
}

#[test]
fn adaptive_mode_on_degenerate_curves() {
    use casteljau::{Subdivision, TessellationOptions, tessellate_cpu};
    let curves = degenerate_curves();
    for tolerance in [0.25, 0.01] {
        let options = TessellationOptions::new(tolerance)
            .unwrap()
            .with_subdivision(Subdivision::Adaptive);
        let t = tessellate_cpu(&curves, &options).unwrap();
        assert!(t.vertices.iter().flatten().all(|x| x.is_finite()));
        common::assert_vertices_in(&curves, &t, false, true);
        common::assert_hausdorff(&curves, &t, tolerance);
        // A point is one piece; so is a line in cubic form.
        for i in [0, 1, 11] {
            assert_eq!(t.segments[i].count, 2, "segment {i}");
        }
    }
}
