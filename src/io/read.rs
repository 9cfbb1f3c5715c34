//! Reading scenes from JSON and SVG.

use glam::DVec3;
use serde::Deserialize;

use super::{InputError, Scene};
use crate::curve::{Bezier, Hermite};
use crate::tessellate::{MAX_DEGREE, Segment};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonScene {
    segments: Vec<JsonSegment>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonSegment {
    bezier: Option<Vec<Vec<f64>>>,
    hermite: Option<JsonHermite>,
    #[serde(default)]
    path: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonHermite {
    p0: Vec<f64>,
    p1: Vec<f64>,
    t0: Vec<f64>,
    t1: Vec<f64>,
}

/// Reads `{ "segments": [ { "bezier": [[x, y], …], "path": 0 }, { "hermite": { "p0",
/// "p1", "t0", "t1" } } ] }`. Points have 2 or 3 coordinates, one dimension per
/// segment; `bezier` takes 2 to 8 control points; `path` defaults to 0.
pub fn read_json(text: &str) -> Result<Scene, InputError> {
    let parsed: JsonScene = serde_json::from_str(text).map_err(|e| {
        InputError(format!(
            "line {}, column {}: {}",
            e.line(),
            e.column(),
            strip_position(&e.to_string())
        ))
    })?;
    let mut scene = Scene::default();
    for (i, s) in parsed.segments.into_iter().enumerate() {
        let fail = |m: String| InputError(format!("segment {i}: {m}"));
        let segment = match (s.bezier, s.hermite) {
            (Some(points), None) => {
                if points.len() < 2 || points.len() > MAX_DEGREE + 1 {
                    return Err(fail(format!(
                        "\"bezier\" takes 2 to {} control points, got {}",
                        MAX_DEGREE + 1,
                        points.len()
                    )));
                }
                Segment::Bezier(Bezier::from_coords(&points).map_err(|e| fail(e.to_string()))?)
            }
            (None, Some(h)) => {
                let coords = [&h.p0, &h.p1, &h.t0, &h.t1];
                let dims: Vec<usize> = coords.iter().map(|c| c.len()).collect();
                for (name, d) in ["p0", "p1", "t0", "t1"].iter().zip(&dims) {
                    if *d != 2 && *d != 3 {
                        return Err(fail(format!(
                            "hermite {name} has {d} coordinates; points have 2 or 3"
                        )));
                    }
                    if *d != dims[0] {
                        return Err(fail(format!(
                            "hermite {name} has {d} coordinates but p0 has {}; one segment has one dimension",
                            dims[0]
                        )));
                    }
                }
                let v = |c: &Vec<f64>| DVec3::new(c[0], c[1], c.get(2).copied().unwrap_or(0.0));
                Segment::Hermite(
                    Hermite::try_new(v(&h.p0), v(&h.p1), v(&h.t0), v(&h.t1))
                        .map_err(|e| fail(e.to_string()))?,
                )
            }
            (Some(_), Some(_)) => return Err(fail("has both \"bezier\" and \"hermite\"".into())),
            (None, None) => return Err(fail("needs \"bezier\" or \"hermite\"".into())),
        };
        scene.segments.push(segment);
        scene.paths.push(s.path);
    }
    Ok(scene)
}

/// serde_json appends " at line L column C"; the caller puts the position first.
fn strip_position(message: &str) -> &str {
    match message.rfind(" at line ") {
        Some(i) => &message[..i],
        None => message,
    }
}

/// Reads every path of an SVG document through usvg (shapes become paths, arcs
/// cubics), in document order. Each subpath is one path group; lines become
/// degree-1 segments, quadratics stay degree 2, cubics degree 3; `Z` closes with a
/// line when the subpath does not end at its start. With `apply_transforms` the
/// coordinates are in the document's user space (every transform and the viewBox
/// applied); without, each path's data is taken as written.
pub fn read_svg(data: &[u8], apply_transforms: bool) -> Result<Scene, InputError> {
    let tree = usvg::Tree::from_data(data, &usvg::Options::default())
        .map_err(|e| InputError(e.to_string()))?;
    let mut scene = Scene::default();
    let size = tree.size();
    scene.view_box = Some([0.0, 0.0, size.width() as f64, size.height() as f64]);
    let mut next_path = 0u32;
    collect(tree.root(), apply_transforms, &mut scene, &mut next_path);
    Ok(scene)
}

fn collect(group: &usvg::Group, apply: bool, scene: &mut Scene, next_path: &mut u32) {
    for node in group.children() {
        match node {
            usvg::Node::Group(g) => collect(g, apply, scene, next_path),
            usvg::Node::Path(p) => add_path(p, apply, scene, next_path),
            usvg::Node::Image(_) | usvg::Node::Text(_) => {}
        }
    }
}

fn add_path(path: &usvg::Path, apply: bool, scene: &mut Scene, next_path: &mut u32) {
    let transform = if apply {
        path.abs_transform()
    } else {
        usvg::Transform::identity()
    };
    let map = |p: usvg::tiny_skia_path::Point| {
        let mut q = p;
        transform.map_point(&mut q);
        DVec3::new(q.x as f64, q.y as f64, 0.0)
    };
    let mut start = DVec3::ZERO;
    let mut current = DVec3::ZERO;
    let mut open = false;
    let push = |scene: &mut Scene, points: Vec<DVec3>, path: u32| {
        // usvg's coordinates are finite f32, so these are valid segments.
        scene
            .segments
            .push(Segment::Bezier(Bezier::from_points_unchecked(points)));
        scene.paths.push(path);
    };
    for segment in path.data().segments() {
        use usvg::tiny_skia_path::PathSegment as S;
        match segment {
            S::MoveTo(p) => {
                if open {
                    *next_path += 1;
                }
                start = map(p);
                current = start;
                open = true;
            }
            S::LineTo(p) => {
                let p = map(p);
                push(scene, vec![current, p], *next_path);
                current = p;
            }
            S::QuadTo(a, p) => {
                let p = map(p);
                push(scene, vec![current, map(a), p], *next_path);
                current = p;
            }
            S::CubicTo(a, b, p) => {
                let p = map(p);
                push(scene, vec![current, map(a), map(b), p], *next_path);
                current = p;
            }
            S::Close => {
                if current != start {
                    push(scene, vec![current, start], *next_path);
                }
                current = start;
            }
        }
    }
    if open {
        *next_path += 1;
    }
}
