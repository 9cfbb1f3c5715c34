//! Writing tessellations: JSON (the machine-readable contract), OBJ, SVG and a
//! little-endian binary a renderer can mmap.

use std::io::{self, Write};

use super::Scene;
use crate::tessellate::{Segment, Subdivision, Tessellation, TessellationOptions};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// JSON, see [`write_json`].
    Json,
    /// Wavefront OBJ polylines.
    Obj,
    /// SVG polylines.
    Svg,
    /// Little-endian binary, see [`write_bin`].
    Bin,
}

impl Format {
    /// The format named by a file extension (`json`, `obj`, `svg`, `bin`).
    pub fn from_extension(ext: &str) -> Option<Format> {
        match ext.to_ascii_lowercase().as_str() {
            "json" => Some(Format::Json),
            "obj" => Some(Format::Obj),
            "svg" => Some(Format::Svg),
            "bin" => Some(Format::Bin),
            _ => None,
        }
    }
}

/// What produced a tessellation, for the JSON header.
#[derive(Debug, Clone)]
pub struct OutputInfo<'a> {
    /// The options used.
    pub options: &'a TessellationOptions,
    /// `"gpu"` or `"cpu"`.
    pub backend: &'a str,
    /// The adapter's name on the GPU.
    pub adapter: Option<&'a str>,
}

/// One output polyline: a segment, or with `join` a run of segments of one path
/// that meet end to start (each joint's duplicate vertex dropped).
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    /// The path of its segments.
    pub path: u32,
    /// Index of its first segment in the input.
    pub index: usize,
    /// Number of segments in it.
    pub segment_count: usize,
    /// The level when all its segments share one (pow2), else `None`.
    pub level: Option<u32>,
    /// Vertex index ranges in the tessellation, in order.
    pub pieces: Vec<std::ops::Range<usize>>,
}

impl Polyline {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.pieces.iter().map(|r| r.len()).sum()
    }

    /// The vertices in order.
    pub fn vertices<'a>(
        &'a self,
        tess: &'a Tessellation,
    ) -> impl Iterator<Item = &'a [f32; 4]> + 'a {
        self.pieces
            .iter()
            .flat_map(move |r| tess.vertices[r.clone()].iter())
    }
}

fn start_point(s: &Segment) -> glam::DVec3 {
    match s {
        Segment::Bezier(b) => b.control_points()[0],
        Segment::Hermite(h) => h.p0,
    }
}

fn end_point(s: &Segment) -> glam::DVec3 {
    match s {
        Segment::Bezier(b) => *b.control_points().last().unwrap_or(&glam::DVec3::ZERO),
        Segment::Hermite(h) => h.p1,
    }
}

/// The polylines of a tessellation: one per segment, or with `join` one per run of
/// consecutive segments of the same path whose input end and start points coincide.
pub fn polylines(
    scene: &Scene,
    tess: &Tessellation,
    options: &TessellationOptions,
    join: bool,
) -> Vec<Polyline> {
    let pow2 = options.subdivision == Subdivision::Pow2;
    let mut out: Vec<Polyline> = Vec::new();
    for (i, r) in tess.segments.iter().enumerate() {
        let range = r.first as usize..(r.first + r.count) as usize;
        let path = scene.paths.get(i).copied().unwrap_or(0);
        let level = pow2.then_some(r.level);
        if join && i > 0 {
            if let Some(last) = out.last_mut() {
                let prev = &scene.segments[i - 1];
                if last.path == path && end_point(prev) == start_point(&scene.segments[i]) {
                    last.pieces.push(range.start + 1..range.end);
                    last.segment_count += 1;
                    if last.level != level {
                        last.level = None;
                    }
                    continue;
                }
            }
        }
        out.push(Polyline {
            path,
            index: i,
            segment_count: 1,
            level,
            pieces: vec![range],
        });
    }
    out
}

fn subdivision_name(options: &TessellationOptions) -> &'static str {
    match options.subdivision {
        Subdivision::Pow2 => "pow2",
        Subdivision::Exact => "exact",
    }
}

/// JSON: `{ "tolerance", "subdivision", "backend", "adapter", "vertex_count",
/// "segments": [ { "path", "index", "level", "vertices": [[x, y, z, t], …] } ] }`.
/// `level` is null in exact mode (and for a joined run of mixed levels); a joined
/// run also has `"segment_count"`.
pub fn write_json(
    w: &mut dyn Write,
    tess: &Tessellation,
    lines: &[Polyline],
    info: &OutputInfo,
) -> io::Result<()> {
    let vertex_count: usize = lines.iter().map(|l| l.vertex_count()).sum();
    write!(
        w,
        "{{\"tolerance\":{},\"subdivision\":\"{}\",\"backend\":{},\"adapter\":{},\"vertex_count\":{},\"segments\":[",
        info.options.tolerance,
        subdivision_name(info.options),
        serde_json::to_string(info.backend)?,
        info.adapter
            .map_or("null".into(), |a| serde_json::to_string(a)
                .unwrap_or_default()),
        vertex_count
    )?;
    for (k, line) in lines.iter().enumerate() {
        if k > 0 {
            w.write_all(b",")?;
        }
        write!(
            w,
            "\n{{\"path\":{},\"index\":{},\"level\":",
            line.path, line.index
        )?;
        match line.level {
            Some(l) => write!(w, "{l}")?,
            None => w.write_all(b"null")?,
        }
        if line.segment_count > 1 {
            write!(w, ",\"segment_count\":{}", line.segment_count)?;
        }
        w.write_all(b",\"vertices\":[")?;
        for (j, v) in line.vertices(tess).enumerate() {
            if j > 0 {
                w.write_all(b",")?;
            }
            write!(w, "[{},{},{},{}]", v[0], v[1], v[2], v[3])?;
        }
        w.write_all(b"]}")?;
    }
    w.write_all(b"\n]}\n")
}

/// OBJ: every vertex as `v x y z`, then one `l` polyline (1-based indices) per line.
pub fn write_obj(w: &mut dyn Write, tess: &Tessellation, lines: &[Polyline]) -> io::Result<()> {
    writeln!(w, "# casteljau tessellation: {} polylines", lines.len())?;
    for line in lines {
        for v in line.vertices(tess) {
            writeln!(w, "v {} {} {}", v[0], v[1], v[2])?;
        }
    }
    let mut next = 1usize;
    for line in lines {
        w.write_all(b"l")?;
        for k in 0..line.vertex_count() {
            write!(w, " {}", next + k)?;
        }
        w.write_all(b"\n")?;
        next += line.vertex_count();
    }
    Ok(())
}

/// SVG: the polylines (x, y; z dropped) in `view_box` (`[x, y, w, h]`), or in
/// the vertices' bounding box with a 2 % margin when there is none.
pub fn write_svg(
    w: &mut dyn Write,
    tess: &Tessellation,
    lines: &[Polyline],
    view_box: Option<[f64; 4]>,
) -> io::Result<()> {
    let [x, y, width, height] = view_box.unwrap_or_else(|| {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in &tess.vertices {
            for k in 0..2 {
                lo[k] = lo[k].min(v[k] as f64);
                hi[k] = hi[k].max(v[k] as f64);
            }
        }
        if lo[0] > hi[0] {
            return [0.0, 0.0, 1.0, 1.0];
        }
        let m = 0.02 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-9);
        [
            lo[0] - m,
            lo[1] - m,
            hi[0] - lo[0] + 2.0 * m,
            hi[1] - lo[1] + 2.0 * m,
        ]
    });
    let stroke = (width.max(height) / 1000.0).max(1e-9);
    writeln!(
        w,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{x} {y} {width} {height}\" width=\"{width}\" height=\"{height}\">"
    )?;
    writeln!(
        w,
        "<g fill=\"none\" stroke=\"black\" stroke-width=\"{stroke}\" stroke-linejoin=\"round\">"
    )?;
    for line in lines {
        w.write_all(b"<polyline points=\"")?;
        for (j, v) in line.vertices(tess).enumerate() {
            if j > 0 {
                w.write_all(b" ")?;
            }
            write!(w, "{},{}", v[0], v[1])?;
        }
        w.write_all(b"\"/>\n")?;
    }
    w.write_all(b"</g>\n</svg>\n")
}

/// Magic bytes at the start of a binary file.
pub const BIN_MAGIC: [u8; 8] = *b"CSTLJAU\0";

/// Binary, little-endian:
///
/// | offset | type | what |
/// |---|---|---|
/// | 0 | `[u8; 8]` | magic `CSTLJAU\0` |
/// | 8 | u32 | format version, 1 |
/// | 12 | u32 | flags: bit 0 set in exact mode |
/// | 16 | u32 | polyline count P |
/// | 20 | u32 | vertex count V |
/// | 24 | f64 | tolerance |
/// | 32 | `[f32; 4]` × V | vertices x, y, z, t |
/// | 32 + 16V | `[u32; 3]` × P | first vertex, vertex count, level (`0xFFFFFFFF` when none) |
pub fn write_bin(
    w: &mut dyn Write,
    tess: &Tessellation,
    lines: &[Polyline],
    options: &TessellationOptions,
) -> io::Result<()> {
    let vertex_count: usize = lines.iter().map(|l| l.vertex_count()).sum();
    let too_big = |what| io::Error::other(format!("{what} does not fit the binary format's u32"));
    let v32 = u32::try_from(vertex_count).map_err(|_| too_big("vertex count"))?;
    let p32 = u32::try_from(lines.len()).map_err(|_| too_big("polyline count"))?;
    w.write_all(&BIN_MAGIC)?;
    w.write_all(&1u32.to_le_bytes())?;
    let flags = u32::from(options.subdivision == Subdivision::Exact);
    w.write_all(&flags.to_le_bytes())?;
    w.write_all(&p32.to_le_bytes())?;
    w.write_all(&v32.to_le_bytes())?;
    w.write_all(&options.tolerance.to_le_bytes())?;
    for line in lines {
        for v in line.vertices(tess) {
            for c in v {
                w.write_all(&c.to_le_bytes())?;
            }
        }
    }
    let mut first = 0u32;
    for line in lines {
        let count = line.vertex_count() as u32;
        for x in [first, count, line.level.unwrap_or(u32::MAX)] {
            w.write_all(&x.to_le_bytes())?;
        }
        first += count;
    }
    Ok(())
}
