//! Reading scenes from SVG (the `svg` feature): usvg, and an account of what it
//! drops.

use glam::DVec3;

use super::{InputError, Scene};
use crate::curve::Bezier;
use crate::tessellate::Segment;

/// Reads every path of an SVG document through usvg (shapes become paths, arcs
/// cubics), in document order. Each subpath is one path group; lines become
/// degree-1 segments, quadratics stay degree 2, cubics degree 3; `Z` closes with a
/// line when the subpath does not end at its start. With `apply_transforms` the
/// coordinates are the canvas's, as a browser draws it: every transform applied and
/// the viewBox mapped onto the root's width × height (its `preserveAspectRatio`
/// kept), so that the canvas is `[0, width] × [0, height]` ([`Scene::view_box`]; a
/// root without width and height takes its viewBox's size, the viewBox then moved
/// to the origin); without, each path's data is taken as written. What it cannot read
/// is listed in [`Scene::unread`], the text and images it takes no curves from in
/// [`Scene::left_out`].
pub fn read_svg(data: &[u8], apply_transforms: bool) -> Result<Scene, InputError> {
    let tree = usvg::Tree::from_data(data, &usvg::Options::default())
        .map_err(|e| InputError(e.to_string()))?;
    let mut scene = Scene::default();
    let size = tree.size();
    scene.view_box = Some([0.0, 0.0, size.width() as f64, size.height() as f64]);
    let mut next_path = 0u32;
    collect(tree.root(), apply_transforms, &mut scene, &mut next_path);
    (scene.unread, scene.left_out) = unread_elements(data, apply_transforms);
    Ok(scene)
}

/// The elements usvg drops or cuts short silently: path data or shape attributes
/// that are non-finite, beyond f32 (after the transforms, where they are applied),
/// or stop parsing part way; and, apart, the `<text>` and `<image>` elements,
/// which give no curves here. Elements under `<defs>` are not rendered by
/// themselves and are not checked.
fn unread_elements(data: &[u8], apply_transforms: bool) -> (Vec<String>, Vec<String>) {
    let decompressed;
    let data = if data.starts_with(&[0x1f, 0x8b]) {
        match usvg::decompress_svgz(data) {
            Ok(d) => {
                decompressed = d;
                &decompressed[..]
            }
            Err(_) => return Default::default(),
        }
    } else {
        data
    };
    let Ok(text) = std::str::from_utf8(data) else {
        return Default::default();
    };
    let options = usvg::roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let Ok(doc) = usvg::roxmltree::Document::parse_with_options(text, options) else {
        return Default::default();
    };
    let mut out = Found::default();
    check_element(
        &doc,
        doc.root_element(),
        svgtypes::Transform::default(),
        apply_transforms,
        &mut out,
    );
    (out.unread, out.left_out)
}

/// What [`check_element`] finds: see [`Scene`]'s fields of the same names.
#[derive(Default)]
struct Found {
    unread: Vec<String>,
    left_out: Vec<String>,
}

fn check_element(
    doc: &usvg::roxmltree::Document,
    node: usvg::roxmltree::Node,
    parent: svgtypes::Transform,
    apply: bool,
    out: &mut Found,
) {
    let name = node.tag_name().name();
    if name == "defs" {
        return;
    }
    // (An SVG element: usvg ignores elements of other namespaces.)
    let svg = node.tag_name().namespace() == Some("http://www.w3.org/2000/svg");
    if svg && matches!(name, "text" | "image") {
        let line = doc.text_pos_at(node.range().start).row;
        let why = if name == "text" {
            "text has no outlines without fonts"
        } else {
            "images (raster or SVG) are not read for curves"
        };
        out.left_out.push(format!("<{name}> at line {line}: {why}"));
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
        out.unread.push(format!("<{name}> at line {line}: {p}"));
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
