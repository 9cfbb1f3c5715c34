//! Readers (SVG, JSON) and writers (JSON, OBJ, SVG, binary) for the `casteljau`
//! binary and for anyone who wants its file formats: the `io` feature (serde,
//! serde_json, ryu), and `svg` for [`read_svg`] (usvg).

mod read;
#[cfg(feature = "svg")]
mod svg;
mod write;

pub use read::{read_json, read_json_slices};
#[cfg(feature = "svg")]
pub use svg::read_svg;
pub use write::{BIN_MAGIC, Format, Header, Trailer, Writer, write};

use crate::tessellate::Segment;

/// Segments read from a file, with the path each belongs to.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scene {
    /// The segments in input order.
    pub segments: Vec<Segment>,
    /// The path (group for `--join` and `analyze`) of each segment.
    pub paths: Vec<u32>,
    /// The area the input is drawn in, `[x, y, width, height]`: for SVG, its canvas
    /// `[0, 0, width, height]` (the root's width and height, or its viewBox's size
    /// without them), in which `read_svg` (the `svg` feature) puts the curves
    /// when it applies the transforms; `None` for JSON.
    pub view_box: Option<[f64; 4]>,
    /// What the SVG reader (usvg) drops or cuts short without a word: one line per
    /// element with non-finite coordinates, coordinates beyond f32 once its
    /// transforms are applied, or path data that stops parsing part way.
    pub unread: Vec<String>,
    /// What the SVG reader takes no curves from, by design: one line per `<text>`
    /// element (no fonts are loaded, so text has no outlines) and per `<image>`
    /// (raster or SVG, not read for curves).
    pub left_out: Vec<String>,
}

/// A bad input file: what is wrong and where (JSON line and column, segment index,
/// or usvg's message).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);
