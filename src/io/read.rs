//! Reading scenes from JSON and SVG.

use glam::DVec3;
use serde::Deserialize;

use super::{InputError, Scene};
use crate::curve::{Bezier, Hermite};
use crate::tessellate::{MAX_DEGREE, Segment};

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
    let mut scene = Scene::default();
    let mut de = serde_json::Deserializer::from_str(text);
    read_json_with(&mut de, usize::MAX, |part| {
        scene.segments.extend(part.segments);
        scene.paths.extend(part.paths);
        Ok(())
    })?;
    Ok(scene)
}

/// [`read_json`] from a reader, segment by segment: `each` is handed the segments
/// in input order, `slice` at a time (the last slice may be shorter; an input with
/// no segments gives no call), so memory does not grow with the input. An error
/// `each` returns stops the reading and is returned as it is. A bad input is found
/// where it is: the slices before it have been handed over already.
pub fn read_json_slices<R: std::io::Read>(
    reader: R,
    slice: usize,
    each: impl FnMut(Scene) -> Result<(), InputError>,
) -> Result<(), InputError> {
    let mut de = serde_json::Deserializer::from_reader(reader);
    read_json_with(&mut de, slice.max(1), each)
}

fn read_json_with<'de, R: serde_json::de::Read<'de>>(
    de: &mut serde_json::Deserializer<R>,
    slice: usize,
    mut each: impl FnMut(Scene) -> Result<(), InputError>,
) -> Result<(), InputError> {
    use serde::de::DeserializeSeed;
    let mut stop = None;
    let result = SceneSeed {
        slice,
        each: &mut each,
        stop: &mut stop,
    }
    .deserialize(&mut *de)
    .and_then(|()| de.end());
    match (stop, result) {
        (Some(e), _) => Err(e),
        (None, Ok(())) => Ok(()),
        (None, Err(e)) => Err(InputError(format!(
            "line {}, column {}: {}",
            e.line(),
            e.column(),
            strip_position(&e.to_string())
        ))),
    }
}

/// The top-level object: its one field, `segments`, read by [`SegmentsSeed`].
struct SceneSeed<'a, F> {
    slice: usize,
    each: &'a mut F,
    stop: &'a mut Option<InputError>,
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::DeserializeSeed<'de>
    for SceneSeed<'_, F>
{
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::Visitor<'de> for SceneSeed<'_, F> {
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("an object with a \"segments\" array")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        use serde::de::Error;
        let mut seen = false;
        while let Some(key) = map.next_key::<std::borrow::Cow<'de, str>>()? {
            if key != "segments" {
                return Err(A::Error::unknown_field(&key, &["segments"]));
            }
            if seen {
                return Err(A::Error::duplicate_field("segments"));
            }
            seen = true;
            map.next_value_seed(SegmentsSeed {
                slice: self.slice,
                each: &mut *self.each,
                stop: &mut *self.stop,
            })?;
        }
        if !seen {
            return Err(A::Error::missing_field("segments"));
        }
        Ok(())
    }
}

/// The `segments` array, handed to `each` a slice at a time.
struct SegmentsSeed<'a, F> {
    slice: usize,
    each: &'a mut F,
    stop: &'a mut Option<InputError>,
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::DeserializeSeed<'de>
    for SegmentsSeed<'_, F>
{
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, F: FnMut(Scene) -> Result<(), InputError>> serde::de::Visitor<'de>
    for SegmentsSeed<'_, F>
{
    type Value = ();

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("an array of segments")
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        use serde::de::Error;
        // The error `each` or a segment gives is kept in `stop`; the one handed to
        // serde only unwinds the parse.
        let mut fail = |e: InputError| {
            *self.stop = Some(e);
            A::Error::custom("stopped")
        };
        let mut part = Scene::default();
        let mut index = 0usize;
        while let Some(s) = seq.next_element::<JsonSegment>()? {
            let path = s.path;
            part.segments
                .push(segment_from_json(index, s).map_err(&mut fail)?);
            part.paths.push(path);
            index += 1;
            if part.segments.len() >= self.slice {
                (self.each)(std::mem::take(&mut part)).map_err(&mut fail)?;
            }
        }
        if !part.segments.is_empty() {
            (self.each)(part).map_err(&mut fail)?;
        }
        Ok(())
    }
}

/// One JSON segment checked and converted; errors name its index `i`.
fn segment_from_json(i: usize, s: JsonSegment) -> Result<Segment, InputError> {
    let fail = |m: String| InputError(format!("segment {i}: {m}"));
    Ok(match (s.bezier, s.hermite) {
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
    })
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
    scene.unread = unread_elements(data, apply_transforms);
    Ok(scene)
}

/// The elements usvg drops or cuts short silently: path data or shape attributes
/// that are non-finite, beyond f32 (after the transforms, where they are applied),
/// or stop parsing part way. Elements under `<defs>` are not rendered by themselves
/// and are not checked.
fn unread_elements(data: &[u8], apply_transforms: bool) -> Vec<String> {
    let decompressed;
    let data = if data.starts_with(&[0x1f, 0x8b]) {
        match usvg::decompress_svgz(data) {
            Ok(d) => {
                decompressed = d;
                &decompressed[..]
            }
            Err(_) => return Vec::new(),
        }
    } else {
        data
    };
    let Ok(text) = std::str::from_utf8(data) else {
        return Vec::new();
    };
    let options = usvg::roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let Ok(doc) = usvg::roxmltree::Document::parse_with_options(text, options) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    check_element(
        &doc,
        doc.root_element(),
        svgtypes::Transform::default(),
        apply_transforms,
        &mut out,
    );
    out
}

fn check_element(
    doc: &usvg::roxmltree::Document,
    node: usvg::roxmltree::Node,
    parent: svgtypes::Transform,
    apply: bool,
    out: &mut Vec<String>,
) {
    let name = node.tag_name().name();
    if name == "defs" {
        return;
    }
    let mut transform = parent;
    if let Some(t) = node.attribute("transform") {
        match t.parse::<svgtypes::Transform>() {
            Ok(own) if apply => {
                transform = multiply(parent, own);
            }
            Ok(_) => {}
            Err(_) => {}
        }
    }
    let line = doc.text_pos_at(node.range().start).row;
    let mut problem: Option<String> = None;
    let point = |x: f64, y: f64, problem: &mut Option<String>| {
        let (tx, ty) = (
            transform.a * x + transform.c * y + transform.e,
            transform.b * x + transform.d * y + transform.f,
        );
        let beyond = |v: f64| !v.is_finite() || v.abs() > f32::MAX as f64;
        if problem.is_none() && (beyond(x) || beyond(y)) {
            *problem = Some(format!("coordinate ({x}, {y}) is not a finite f32"));
        } else if problem.is_none() && (beyond(tx) || beyond(ty)) {
            *problem = Some(format!("({x}, {y}) is beyond f32 once transformed"));
        }
    };
    match name {
        "path" => {
            if let Some(d) = node.attribute("d") {
                for segment in svgtypes::SimplifyingPathParser::from(d) {
                    use svgtypes::SimplePathSegment as S;
                    match segment {
                        Ok(S::MoveTo { x, y } | S::LineTo { x, y }) => point(x, y, &mut problem),
                        Ok(S::Quadratic { x1, y1, x, y }) => {
                            point(x1, y1, &mut problem);
                            point(x, y, &mut problem);
                        }
                        Ok(S::CurveTo {
                            x1,
                            y1,
                            x2,
                            y2,
                            x,
                            y,
                        }) => {
                            point(x1, y1, &mut problem);
                            point(x2, y2, &mut problem);
                            point(x, y, &mut problem);
                        }
                        Ok(S::ClosePath) => {}
                        Err(e) => {
                            problem.get_or_insert(format!("path data stops parsing: {e}"));
                            break;
                        }
                    }
                }
            }
        }
        "polyline" | "polygon" => {
            if let Some(points) = node.attribute("points") {
                for (x, y) in svgtypes::PointsParser::from(points) {
                    point(x, y, &mut problem);
                }
            }
        }
        "rect" | "circle" | "ellipse" | "line" => {
            for attr in [
                "x", "y", "width", "height", "cx", "cy", "r", "rx", "ry", "x1", "y1", "x2", "y2",
            ] {
                if let Some(v) = node.attribute(attr) {
                    match v.parse::<svgtypes::Length>() {
                        Ok(l) if l.number.is_finite() && l.number.abs() <= f32::MAX as f64 => {}
                        _ => {
                            problem.get_or_insert(format!("{attr}=\"{v}\" is not a finite f32"));
                        }
                    }
                }
            }
        }
        _ => {}
    }
    if let Some(p) = problem {
        out.push(format!("<{name}> at line {line}: {p}"));
    }
    for child in node.children().filter(|c| c.is_element()) {
        check_element(doc, child, transform, apply, out);
    }
}

/// `a·b`: `b` applied first (SVG's nesting: the parent's transform is outer).
fn multiply(a: svgtypes::Transform, b: svgtypes::Transform) -> svgtypes::Transform {
    svgtypes::Transform::new(
        a.a * b.a + a.c * b.b,
        a.b * b.a + a.d * b.b,
        a.a * b.c + a.c * b.d,
        a.b * b.c + a.d * b.d,
        a.a * b.e + a.c * b.f + a.e,
        a.b * b.e + a.d * b.f + a.f,
    )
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
