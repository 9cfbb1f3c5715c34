//! Continuity between consecutive segments: classifying joints, extending a
//! segment, bridging two (DESIGN.md §4).
//!
//! Segments live on parameter intervals: P on `[t0, t1]`, Q on `[t1, t2]`, and all
//! derivatives here are taken with respect to that global parameter (the
//! t-derivative divided by `h^k`, `h` the interval length).

use glam::DVec3;

use super::{Bezier, Curve};
use crate::error::{Error, Result, check_finite, check_interval};

/// The continuity class of a joint, from weakest to strongest as reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Continuity {
    /// The segments do not meet.
    Gap,
    /// They meet (positional continuity) but the tangents differ in direction.
    C0,
    /// Tangents point the same way but differ in length (C1 fails).
    G1,
    /// Equal first derivatives; neither C2 nor G2.
    C1,
    /// Equal curvature vectors with G1, but second derivatives differ (C2 fails).
    G2,
    /// Equal second derivatives too.
    C2,
}

impl std::fmt::Display for Continuity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Continuity::Gap => "gap",
            Continuity::C0 => "C0",
            Continuity::G1 => "G1",
            Continuity::C1 => "C1",
            Continuity::G2 => "G2",
            Continuity::C2 => "C2",
        })
    }
}

/// The measured joint between two consecutive segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// The highest class that holds.
    pub class: Continuity,
    /// `|P(end) − Q(start)|`.
    pub gap: f64,
    /// Angle in radians between the directions P ends and Q starts along: their
    /// first derivatives', or where one vanishes, that curve's own direction there
    /// (that of the first control point apart from the end, which is the first
    /// derivative that does not vanish), so that a segment whose first control
    /// points coincide, as SVG's often do, is measured by where it goes. π when
    /// one of the two is a point and the other is not; 0 when both are.
    pub tangent_angle: f64,
    /// `|P'(t1) − Q'(t1)|`, derivatives with respect to the global parameter.
    pub first_mismatch: f64,
    /// `|κ_P − κ_Q|`, the difference of the curvature vectors (1/length).
    pub curvature_mismatch: f64,
    /// `|P''(t1) − Q''(t1)|`, with respect to the global parameter.
    pub second_mismatch: f64,
    /// How far the next class up fails (`gap` for a gap, the tangent angle for C0,
    /// `first_mismatch` for G1, `curvature_mismatch` for C1; for G2 the
    /// `second_mismatch`, or the `first_mismatch` when C1 is what stops C2); `None`
    /// for C2.
    pub next_failure: Option<f64>,
}

/// Classifies the joint of P on `[t0, t1]` and Q on `[t1, t2]`.
///
/// Every comparison is relative: positions to `relative ×` the size of the two
/// control polygons, derivatives to `relative ×` their own magnitude (plus the size
/// over the interval length, so that zero derivatives compare sensibly), angles to
/// `relative` radians. `1e-9` suits exact input in f64.
pub fn classify_joint<A: Curve, B: Curve>(
    p: &A,
    q: &B,
    [t0, t1, t2]: [f64; 3],
    relative: f64,
) -> Result<Joint> {
    check_interval(t0, t1)?;
    check_interval(t1, t2)?;
    check_finite(relative, || "relative tolerance".into())?;
    if relative < 0.0 {
        return Err(Error::OutOfDomain {
            name: "relative",
            value: relative,
            domain: "[0, ∞)",
        });
    }
    let (p, q) = (p.to_bezier(), q.to_bezier());
    let size = size_of(&[&p, &q]);
    let (hp, hq) = (t1 - t0, t2 - t1);
    let h = hp.max(hq);

    let gap = (p.eval(1.0) - q.eval(0.0)).length();
    let (dp1, dq1) = (p.derivative(1, 1.0) / hp, q.derivative(1, 0.0) / hq);
    let (dp2, dq2) = (
        p.derivative(2, 1.0) / (hp * hp),
        q.derivative(2, 0.0) / (hq * hq),
    );
    let first_mismatch = (dp1 - dq1).length();
    let second_mismatch = (dp2 - dq2).length();
    let tol1 = relative * (dp1.length().max(dq1.length()) + size / h);
    let tol2 = relative * (dp2.length().max(dq2.length()) + size / (h * h));
    let nonzero = |d: DVec3| d.length() > tol1;
    // The directions the curves leave the joint along: the first derivative's, or
    // where it vanishes, the curve's own (the first control point apart from the
    // end's: the first derivative that does not vanish).
    let end = |c: &Bezier, d1: DVec3, at_end: bool| -> Option<DVec3> {
        if nonzero(d1) {
            return Some(d1);
        }
        let p = c.control_points();
        let n = p.len() - 1;
        (1..=n)
            .map(|j| if at_end { p[n] - p[n - j] } else { p[j] - p[0] })
            .find(|d| d.length() > relative * size)
    };
    let (up, uq) = (end(&p, dp1, true), end(&q, dq1, false));
    let tangent_angle = match (up, uq) {
        (Some(a), Some(b)) => a.cross(b).length().atan2(a.dot(b)),
        (None, None) => 0.0,
        _ => std::f64::consts::PI,
    };
    let (kp, kq) = (curvature_vector(dp1, dp2), curvature_vector(dq1, dq2));
    let curvature_mismatch = match (kp, kq) {
        (Some(a), Some(b)) => (a - b).length(),
        _ => f64::INFINITY,
    };
    let curvature_scale = kp
        .map_or(0.0, |k| k.length())
        .max(kq.map_or(0.0, |k| k.length()));

    let c0 = gap <= relative * size;
    let c1 = c0 && first_mismatch <= tol1;
    let c2 = c1 && second_mismatch <= tol2;
    let g1 = c0 && up.is_some() && uq.is_some() && tangent_angle <= relative.max(1e-12);
    let g2 = g1 && curvature_mismatch <= relative * (curvature_scale + 1.0 / size);

    let (class, next_failure) = if !c0 {
        (Continuity::Gap, Some(gap))
    } else if c2 {
        (Continuity::C2, None)
    } else if g2 {
        (
            Continuity::G2,
            Some(if c1 { second_mismatch } else { first_mismatch }),
        )
    } else if c1 {
        (Continuity::C1, Some(curvature_mismatch))
    } else if g1 {
        (Continuity::G1, Some(first_mismatch))
    } else {
        (Continuity::C0, Some(tangent_angle))
    };
    Ok(Joint {
        class,
        gap,
        tangent_angle,
        first_mismatch,
        curvature_mismatch,
        second_mismatch,
        next_failure,
    })
}

/// The curvature vector `(Q'' − (Q''·û)û)/|Q'|²`, `û = Q'/|Q'|`; `None` at a zero tangent.
fn curvature_vector(d1: DVec3, d2: DVec3) -> Option<DVec3> {
    let len2 = d1.length_squared();
    if len2 == 0.0 {
        return None;
    }
    let u = d1 / len2.sqrt();
    Some((d2 - d2.dot(u) * u) / len2)
}

fn size_of(curves: &[&Bezier]) -> f64 {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for c in curves {
        for p in c.control_points() {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
    }
    let d = (hi - lo).length();
    if d > 0.0 { d } else { 1.0 }
}

/// A new segment continuing another, and which of its control points the
/// continuity conditions fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Extension {
    /// The new segment Q.
    pub curve: Bezier,
    /// `Q0..Q(fixed−1)` are fixed by the conditions (`fixed = k + 1`); the rest were
    /// the caller's free points, in order.
    pub fixed: usize,
}

/// The first `k + 1` control points of a degree-m segment on an interval of length
/// `h` that starts at `start` with global-parameter derivatives `d1`, `d2`:
/// `Q1 = Q0 + h·d1/m`, `Q2 = 2Q1 − Q0 + h²·d2/(m(m−1))`.
fn pinned_start(start: DVec3, d1: DVec3, d2: DVec3, h: f64, m: usize, k: usize) -> Vec<DVec3> {
    let mf = m as f64;
    let mut pts = vec![start];
    if k >= 1 {
        pts.push(start + d1 * h / mf);
    }
    if k >= 2 {
        pts.push(2.0 * pts[1] - start + d2 * h * h / (mf * (mf - 1.0)));
    }
    pts
}

fn check_order(name: &'static str, k: usize) -> Result<()> {
    if k > 2 {
        return Err(Error::OutOfDomain {
            name,
            value: k as f64,
            domain: "0, 1 or 2",
        });
    }
    Ok(())
}

/// Extends P (on `[t0, t1]`) by a new Bézier Q of degree `m` on `[t1, t2]` joining
/// with C^k, `k ≤ 2`. The conditions fix `Q0..Qk`; `free` supplies the other
/// `m − k` control points `Q(k+1)..Qm`.
pub fn extend<C: Curve>(
    p: &C,
    [t0, t1, t2]: [f64; 3],
    m: usize,
    k: usize,
    free: &[DVec3],
) -> Result<Extension> {
    check_interval(t0, t1)?;
    check_interval(t1, t2)?;
    check_order("k", k)?;
    if m < k.max(1) {
        return Err(Error::InvalidArgument(format!(
            "a C{k} extension needs degree at least {}, got {m}",
            k.max(1)
        )));
    }
    if free.len() != m - k {
        return Err(Error::InvalidArgument(format!(
            "a degree-{m} C{k} extension takes {} free points, got {}",
            m - k,
            free.len()
        )));
    }
    let (hp, hq) = (t1 - t0, t2 - t1);
    let start = p.eval(1.0);
    let d1 = p.derivative(1, 1.0) / hp;
    let d2 = p.derivative(2, 1.0) / (hp * hp);
    let mut points = pinned_start(start, d1, d2, hq, m, k);
    points.extend_from_slice(free);
    Ok(Extension {
        curve: Bezier::new(points)?,
        fixed: k + 1,
    })
}

/// A segment bridging P to Q with C^i at its start and C^j at its end.
#[derive(Debug, Clone, PartialEq)]
pub struct Bridge {
    /// The bridge B.
    pub curve: Bezier,
    /// The parameter interval B lives on.
    pub interval: (f64, f64),
    /// The part of P that B continues, on its interval.
    pub p: (Bezier, (f64, f64)),
    /// The part of Q that continues B, on its interval.
    pub q: (Bezier, (f64, f64)),
}

/// The minimal-degree bridge between P on `p_interval = [t0, t1]` and Q on
/// `q_interval = [t2, t3]`, `t1 < t2`, living on `[t1, t2]`, with C^i to P at its
/// start and C^j to Q at its end (`i, j ≤ 2`).
///
/// The minimal degree is `i + j + 1`: every one of its `i + j + 2` control points is
/// fixed. A higher `degree` returns the minimal bridge degree-elevated (the same
/// curve, so every condition still holds): that is the documented choice for the
/// free control points.
pub fn bridge<A: Curve, B: Curve>(
    p: &A,
    p_interval: (f64, f64),
    q: &B,
    q_interval: (f64, f64),
    i: usize,
    j: usize,
    degree: Option<usize>,
) -> Result<Bridge> {
    bridge_at(p, p_interval, None, q, q_interval, None, i, j, degree)
}

/// The bridge leaving P at `P(s)` (`s` inside `p_interval`; `None` = its end) and
/// entering Q at `Q(r)` (`r` inside `q_interval`; `None` = its start): P is split
/// at s and Q at r first, and the bridge lives on `[s, r]`.
#[allow(clippy::too_many_arguments)]
pub fn bridge_at<A: Curve, B: Curve>(
    p: &A,
    (t0, t1): (f64, f64),
    s: Option<f64>,
    q: &B,
    (t2, t3): (f64, f64),
    r: Option<f64>,
    i: usize,
    j: usize,
    degree: Option<usize>,
) -> Result<Bridge> {
    check_interval(t0, t1)?;
    check_interval(t2, t3)?;
    check_order("i", i)?;
    check_order("j", j)?;
    let s = s.unwrap_or(t1);
    let r = r.unwrap_or(t2);
    check_finite(s, || "join parameter s".into())?;
    check_finite(r, || "join parameter r".into())?;
    if s <= t0 || s > t1 {
        return Err(Error::OutOfDomain {
            name: "s",
            value: s,
            domain: "(t0, t1] of P's interval",
        });
    }
    if r < t2 || r >= t3 {
        return Err(Error::OutOfDomain {
            name: "r",
            value: r,
            domain: "[t2, t3) of Q's interval",
        });
    }
    check_interval(s, r)?;
    let p = p.to_bezier();
    let q = q.to_bezier();
    let p_kept = if s < t1 {
        p.split_at((s - t0) / (t1 - t0))?.0
    } else {
        p
    };
    let q_kept = if r > t2 {
        q.split_at((r - t2) / (t3 - t2))?.1
    } else {
        q
    };
    let (hp, hq, hb) = (s - t0, t3 - r, r - s);
    let minimal = i + j + 1;
    let degree = degree.unwrap_or(minimal);
    if degree < minimal {
        return Err(Error::InvalidArgument(format!(
            "a C{i}–C{j} bridge needs degree at least {minimal}, got {degree}"
        )));
    }
    let start = pinned_start(
        p_kept.eval(1.0),
        p_kept.derivative(1, 1.0) / hp,
        p_kept.derivative(2, 1.0) / (hp * hp),
        hb,
        minimal,
        i,
    );
    // The end conditions are start conditions of the reversed bridge, whose
    // parameter runs backwards: first derivatives change sign, second do not.
    let mut end = pinned_start(
        q_kept.eval(0.0),
        -q_kept.derivative(1, 0.0) / hq,
        q_kept.derivative(2, 0.0) / (hq * hq),
        hb,
        minimal,
        j,
    );
    end.reverse();
    let mut points = start;
    points.extend(end);
    let curve = Bezier::new(points)?.elevated_to(degree);
    Ok(Bridge {
        curve,
        interval: (s, r),
        p: (p_kept, (t0, s)),
        q: (q_kept, (r, t3)),
    })
}
