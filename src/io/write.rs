//! Writing tessellations: JSON (the machine-readable contract), OBJ, SVG and a
//! little-endian binary a renderer can mmap.

use std::io::{self, Seek, Write};

use super::Scene;
use crate::tessellate::{Segment, Subdivision, Tessellation, TessellationOptions};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// JSON, see [`Writer`].
    Json,
    /// Wavefront OBJ polylines.
    Obj,
    /// SVG polylines.
    Svg,
    /// Little-endian binary:
    ///
    /// | offset | type | what |
    /// |---|---|---|
    /// | 0 | `[u8; 8]` | magic `CSTLJAU\0` ([`BIN_MAGIC`]) |
    /// | 8 | u32 | format version, 1 |
    /// | 12 | u32 | flags: bit 0 set in exact mode, bit 1 in adaptive mode |
    /// | 16 | u32 | polyline count P |
    /// | 20 | u32 | vertex count V |
    /// | 24 | f64 | tolerance |
    /// | 32 | `[f32; 4]` × V | vertices x, y, z, t |
    /// | 32 + 16V | `[u32; 3]` × P | first vertex, vertex count, level (`0xFFFFFFFF` when none) |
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

/// What the output says before its first vertex: the options, whether segments
/// are joined into polylines, and the SVG view box.
#[derive(Debug, Clone)]
pub struct Header<'a> {
    /// The options the tessellation used.
    pub options: &'a TessellationOptions,
    /// Merge consecutive segments of one path that meet end to start into one
    /// polyline (each joint's duplicate vertex dropped): where the input's end and
    /// start points are the same, or the vertices written there are (the same
    /// f32 x, y, z: input computed in f64 often misses by less than f32 resolves).
    pub join: bool,
    /// SVG output: the view box `[x, y, w, h]`; `None` takes the vertices'
    /// bounding box with a 2 % margin.
    pub view_box: Option<[f64; 4]>,
}

/// What produced the tessellation, written at the end of a JSON output.
#[derive(Debug, Clone, Copy)]
pub struct Trailer<'a> {
    /// `"gpu"`, `"cpu"`, or `"gpu+cpu"` when part of the input fell back to the CPU.
    pub backend: &'a str,
    /// The adapter's name when a GPU took part.
    pub adapter: Option<&'a str>,
}

/// The polyline being written.
#[derive(Debug, Clone, Copy)]
struct Open {
    path: u32,
    segment_count: usize,
    /// The level when all its segments share one (pow2), else `None`.
    level: Option<u32>,
    first: u64,
    /// The input end point of its last segment, for `join`.
    end: glam::DVec3,
    /// Its last vertex's x, y, z as written, for `join`.
    last: [f32; 3],
}

/// Writes a tessellation in one of the [`Format`]s slice by slice, as it is made:
/// memory holds the caller's slice and, for OBJ and binary, the ranges of the last
/// 65,536 polylines (768 KiB); earlier ones go to an unlinked spill file in the
/// temporary directory until [`finish`](Writer::finish) writes them.
///
/// JSON: `{ "tolerance", "subdivision", "segments": [ { "path", "index",
/// "vertices": [[x, y, z, t], …], "level" } ], "backend", "adapter",
/// "vertex_count" }` — the fields known only at the end come after the
/// segments. `level` is null in exact and adaptive mode (and for a joined run of
/// mixed levels);
/// a joined run also has `"segment_count"`. OBJ: every vertex as `v x y z`, then
/// one `l` polyline (1-based indices) per polyline. SVG: the polylines (x, y; z
/// dropped) in the header's view box. Binary: see [`Format::Bin`].
///
/// The binary format and SVG without a view box write their header last, so they
/// seek back once in [`finish`](Writer::finish); [`Writer::needs_seek`] says when.
/// For the other cases `W`'s `Seek` is never called.
pub struct Writer<W: Write + Seek> {
    w: W,
    format: Format,
    join: bool,
    pow2: bool,
    open: Option<Open>,
    /// Segments written so far (the next one's input index).
    segments: usize,
    polylines: u64,
    vertices: u64,
    /// Per closed polyline: first vertex, vertex count, level (binary; OBJ uses
    /// the counts), the latest in memory, the rest in `spill`.
    ranges: Vec<[u32; 3]>,
    spill: Option<std::fs::File>,
    /// Bounding box of x and y so far (SVG without a view box).
    bounds: [f64; 4],
    /// Where the SVG header goes when it is written last.
    svg_header: Option<u64>,
    /// Where the binary output starts in `w`.
    bin_start: u64,
    view_box: Option<[f64; 4]>,
}

/// Ranges kept in memory before they go to the spill file (768 KiB).
const SPILL_RANGES: usize = 1 << 16;

/// Bytes reserved for an SVG header written last (the longest takes about 330).
const SVG_HEADER_RESERVED: usize = 512;

impl<W: Write + Seek> Writer<W> {
    /// Whether writing `format` seeks back (binary, and SVG without a view box).
    pub fn needs_seek(format: Format, header: &Header) -> bool {
        match format {
            Format::Bin => true,
            Format::Svg => header.view_box.is_none(),
            Format::Json | Format::Obj => false,
        }
    }

    /// Starts the output: writes what comes before the first polyline.
    pub fn new(mut w: W, format: Format, header: &Header) -> io::Result<Self> {
        let mut svg_header = None;
        let mut bin_start = 0;
        match format {
            Format::Json => write!(
                w,
                "{{\"tolerance\":{},\"subdivision\":\"{}\",\"segments\":[",
                header.options.tolerance,
                subdivision_name(header.options)
            )?,
            Format::Obj => w.write_all(b"# casteljau tessellation\n")?,
            Format::Svg => match header.view_box {
                Some(view_box) => write_svg_header(&mut w, view_box)?,
                None => {
                    svg_header = Some(w.stream_position()?);
                    w.write_all(&[b' '; SVG_HEADER_RESERVED])?;
                }
            },
            Format::Bin => {
                bin_start = w.stream_position()?;
                w.write_all(&BIN_MAGIC)?;
                w.write_all(&1u32.to_le_bytes())?;
                let flags = match header.options.subdivision {
                    Subdivision::Pow2 => 0u32,
                    Subdivision::Exact => 1,
                    Subdivision::Adaptive => 2,
                };
                w.write_all(&flags.to_le_bytes())?;
                // Polyline and vertex counts: written in `finish`.
                w.write_all(&[0; 8])?;
                w.write_all(&header.options.tolerance.to_le_bytes())?;
            }
        }
        Ok(Writer {
            w,
            format,
            join: header.join,
            pow2: header.options.subdivision == Subdivision::Pow2,
            open: None,
            segments: 0,
            polylines: 0,
            vertices: 0,
            ranges: Vec::new(),
            spill: None,
            bounds: [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            svg_header,
            bin_start,
            view_box: header.view_box,
        })
    }

    /// Writes the next slice: `segments` (with their `paths`; missing ones are path
    /// 0) and their tessellation. Segment indices in the output count from the
    /// first slice; a joined polyline may run on into the next slice.
    pub fn write_slice(
        &mut self,
        segments: &[Segment],
        paths: &[u32],
        tess: &Tessellation,
    ) -> io::Result<()> {
        if tess.segments.len() != segments.len() {
            return Err(io::Error::other(format!(
                "a slice of {} segments with {} tessellated",
                segments.len(),
                tess.segments.len()
            )));
        }
        let mut number = Number(ryu::Buffer::new());
        for (i, (segment, r)) in segments.iter().zip(&tess.segments).enumerate() {
            let path = paths.get(i).copied().unwrap_or(0);
            let level = self.pow2.then_some(r.level);
            let vertices = &tess.vertices[r.first as usize..(r.first + r.count) as usize];
            let joined = match &mut self.open {
                Some(open)
                    if self.join
                        && open.path == path
                        && (open.end == segment.end_points().0
                            || vertices.first().is_some_and(|v| v[..3] == open.last)) =>
                {
                    open.segment_count += 1;
                    if open.level != level {
                        open.level = None;
                    }
                    open.end = segment.end_points().1;
                    true
                }
                _ => false,
            };
            let skip = if joined {
                1
            } else {
                self.close()?;
                self.begin(path, self.segments, level, segment.end_points().1)?;
                0
            };
            self.segments += 1;
            for v in vertices.iter().skip(skip) {
                self.vertex(v, &mut number)?;
            }
            if let (Some(open), Some(v)) = (&mut self.open, vertices.last()) {
                open.last = [v[0], v[1], v[2]];
            }
        }
        Ok(())
    }

    fn begin(
        &mut self,
        path: u32,
        index: usize,
        level: Option<u32>,
        end: glam::DVec3,
    ) -> io::Result<()> {
        match self.format {
            Format::Json => {
                if self.polylines > 0 {
                    self.w.write_all(b",")?;
                }
                write!(
                    self.w,
                    "\n{{\"path\":{path},\"index\":{index},\"vertices\":["
                )?;
            }
            Format::Svg => self.w.write_all(b"<polyline points=\"")?,
            Format::Obj | Format::Bin => {}
        }
        self.open = Some(Open {
            path,
            segment_count: 1,
            level,
            first: self.vertices,
            end,
            last: [f32::NAN; 3],
        });
        self.polylines += 1;
        Ok(())
    }

    fn vertex(&mut self, v: &[f32; 4], number: &mut Number) -> io::Result<()> {
        let first = self.open.is_some_and(|o| o.first == self.vertices);
        self.vertices += 1;
        let w = &mut self.w;
        match self.format {
            Format::Json => {
                w.write_all(if first { b"[" } else { b",[" })?;
                for (k, c) in v.iter().enumerate() {
                    if k > 0 {
                        w.write_all(b",")?;
                    }
                    w.write_all(number.format(*c).as_bytes())?;
                }
                w.write_all(b"]")
            }
            Format::Obj => {
                w.write_all(b"v")?;
                for c in &v[..3] {
                    w.write_all(b" ")?;
                    w.write_all(number.format(*c).as_bytes())?;
                }
                w.write_all(b"\n")
            }
            Format::Svg => {
                if !first {
                    w.write_all(b" ")?;
                }
                w.write_all(number.format(v[0]).as_bytes())?;
                w.write_all(b",")?;
                w.write_all(number.format(v[1]).as_bytes())?;
                let b = &mut self.bounds;
                b[0] = b[0].min(v[0] as f64);
                b[1] = b[1].min(v[1] as f64);
                b[2] = b[2].max(v[0] as f64);
                b[3] = b[3].max(v[1] as f64);
                Ok(())
            }
            Format::Bin => w.write_all(bytemuck::bytes_of(&v.map(f32::to_le_bytes))),
        }
    }

    /// Ends the open polyline, if any.
    fn close(&mut self) -> io::Result<()> {
        let Some(open) = self.open.take() else {
            return Ok(());
        };
        match self.format {
            Format::Json => {
                self.w.write_all(b"],\"level\":")?;
                match open.level {
                    Some(l) => write!(self.w, "{l}")?,
                    None => self.w.write_all(b"null")?,
                }
                if open.segment_count > 1 {
                    write!(self.w, ",\"segment_count\":{}", open.segment_count)?;
                }
                self.w.write_all(b"}")?;
            }
            Format::Svg => self.w.write_all(b"\"/>\n")?,
            Format::Obj | Format::Bin => {
                let fits = |x: u64| {
                    u32::try_from(x).map_err(|_| {
                        io::Error::other(format!("{x} vertices do not fit a u32 count"))
                    })
                };
                let count = fits(self.vertices - open.first)?;
                // OBJ keeps the counts only; the binary format's u32 fields hold
                // every vertex index.
                let first = match self.format {
                    Format::Bin => {
                        fits(self.vertices)?;
                        fits(open.first)?
                    }
                    _ => 0,
                };
                self.ranges
                    .push([first, count, open.level.unwrap_or(u32::MAX)]);
                if self.ranges.len() >= SPILL_RANGES {
                    self.spill_ranges()?;
                }
            }
        }
        Ok(())
    }

    /// Moves the ranges in memory to the end of the spill file (an unlinked file
    /// in the temporary directory, created on first use).
    fn spill_ranges(&mut self) -> io::Result<()> {
        let spill = match &mut self.spill {
            Some(f) => f,
            None => {
                static SPILLS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
                let dir = std::env::temp_dir();
                let path = dir.join(format!(
                    ".casteljau-ranges-{}-{}",
                    std::process::id(),
                    SPILLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
                ));
                let file = std::fs::File::options()
                    .read(true)
                    .write(true)
                    .create_new(true)
                    .open(&path)
                    .map_err(|e| {
                        let dir = dir.display();
                        io::Error::new(e.kind(), format!("a spill file in {dir} ($TMPDIR): {e}"))
                    })?;
                // Unlinked at once: nothing is left behind.
                let _ = std::fs::remove_file(&path);
                self.spill.insert(file)
            }
        };
        spill.write_all(bytemuck::cast_slice(&self.ranges))?;
        self.ranges.clear();
        Ok(())
    }

    /// Every range in order, spilled ones first, `SPILL_RANGES` at a time.
    fn for_each_range(
        &mut self,
        mut each: impl FnMut(&mut W, &[[u32; 3]]) -> io::Result<()>,
    ) -> io::Result<()> {
        if let Some(spill) = &mut self.spill {
            use std::io::Read;
            spill.seek(io::SeekFrom::Start(0))?;
            let mut chunk = vec![[0u32; 3]; SPILL_RANGES];
            loop {
                let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut chunk);
                let mut filled = 0;
                while filled < bytes.len() {
                    match spill.read(&mut bytes[filled..])? {
                        0 => break,
                        n => filled += n,
                    }
                }
                if filled == 0 {
                    break;
                }
                each(&mut self.w, &chunk[..filled / 12])?;
            }
        }
        each(&mut self.w, &self.ranges)
    }

    /// The vertices written so far: the tessellation's, less the end points
    /// that joining merged (with [`Header::join`]).
    pub fn vertices(&self) -> u64 {
        self.vertices
    }

    /// Ends the output (the JSON trailer, OBJ's polylines, the binary's ranges and
    /// counts, SVG's closing tags and a header written last) and hands back the
    /// writer, positioned at the end.
    pub fn finish(mut self, trailer: &Trailer) -> io::Result<W> {
        self.close()?;
        match self.format {
            Format::Json => write!(
                self.w,
                "\n],\"backend\":{},\"adapter\":{},\"vertex_count\":{}}}\n",
                serde_json::to_string(trailer.backend)?,
                match trailer.adapter {
                    Some(a) => serde_json::to_string(a)?,
                    None => "null".into(),
                },
                self.vertices
            )?,
            Format::Obj => {
                let mut next = 1u64;
                self.for_each_range(|w, ranges| {
                    for [_, count, _] in ranges {
                        w.write_all(b"l")?;
                        for k in 0..u64::from(*count) {
                            write!(w, " {}", next + k)?;
                        }
                        w.write_all(b"\n")?;
                        next += u64::from(*count);
                    }
                    Ok(())
                })?;
            }
            Format::Svg => {
                let w = &mut self.w;
                w.write_all(b"</g>\n</svg>\n")?;
                if let Some(at) = self.svg_header {
                    let end = w.stream_position()?;
                    let b = self.bounds;
                    let view_box = self.view_box.unwrap_or_else(|| {
                        if b[0] > b[2] {
                            return [0.0, 0.0, 1.0, 1.0];
                        }
                        let m = 0.02 * (b[2] - b[0]).max(b[3] - b[1]).max(1e-9);
                        [
                            b[0] - m,
                            b[1] - m,
                            b[2] - b[0] + 2.0 * m,
                            b[3] - b[1] + 2.0 * m,
                        ]
                    });
                    let mut text = Vec::new();
                    write_svg_header(&mut text, view_box)?;
                    if text.len() > SVG_HEADER_RESERVED {
                        return Err(io::Error::other("the SVG header outgrew its space"));
                    }
                    w.seek(io::SeekFrom::Start(at))?;
                    w.write_all(&text)?;
                    w.seek(io::SeekFrom::Start(end))?;
                }
            }
            Format::Bin => {
                self.for_each_range(|w, ranges| {
                    for range in ranges {
                        w.write_all(bytemuck::bytes_of(&range.map(u32::to_le_bytes)))?;
                    }
                    Ok(())
                })?;
                let polylines = u32::try_from(self.polylines).map_err(|_| {
                    io::Error::other("more polylines than the binary format's u32 counts")
                })?;
                let w = &mut self.w;
                let end = w.stream_position()?;
                w.seek(io::SeekFrom::Start(self.bin_start + 16))?;
                w.write_all(&polylines.to_le_bytes())?;
                w.write_all(&(self.vertices as u32).to_le_bytes())?;
                w.seek(io::SeekFrom::Start(end))?;
            }
        }
        self.w.flush()?;
        Ok(self.w)
    }
}

/// The decimal text of an f32 that reads back as that f32 whether it is read as
/// an f32 or as an f64: the shortest that round-trips the f32's value as an f64
/// (ryu), without a trailing `.0`. (The shortest that round-trips as an f32 can
/// lie up to half an f32 step from the value — `-43566310` for the f32
/// -43566312, whose steps are 4 — so a reader that keeps the decimal as an f64
/// would see vertices that far from the ones written, beyond the rounding the
/// tolerance's budget allows for.)
struct Number(ryu::Buffer);

impl Number {
    fn format(&mut self, x: f32) -> &str {
        let text = self.0.format(f64::from(x));
        text.strip_suffix(".0").unwrap_or(text)
    }
}

/// The SVG root and group start tags for `view_box`, the stroke width a
/// thousandth of its larger side (1 for a view box of no size).
fn write_svg_header(w: &mut dyn Write, [x, y, width, height]: [f64; 4]) -> io::Result<()> {
    let stroke = stroke_width(width, height);
    writeln!(
        w,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{x} {y} {width} {height}\" width=\"{width}\" height=\"{height}\">"
    )?;
    writeln!(
        w,
        "<g fill=\"none\" stroke=\"black\" stroke-width=\"{stroke}\" stroke-linejoin=\"round\">"
    )
}

/// A thousandth of the larger side, at any size (1 for none: a point), to four
/// significant digits (written short: 0.00208, not 0.0020800000000000003).
fn stroke_width(width: f64, height: f64) -> f64 {
    let side = width.max(height);
    if side > 0.0 {
        format!("{:.3e}", side / 1000.0)
            .parse()
            .unwrap_or(side / 1000.0)
    } else {
        1.0
    }
}

/// Writes a whole tessellation of `scene` (one slice) to `w`: [`Writer`] in one
/// call.
pub fn write<W: Write + Seek>(
    w: W,
    format: Format,
    header: &Header,
    scene: &Scene,
    tess: &Tessellation,
    trailer: &Trailer,
) -> io::Result<W> {
    let mut writer = Writer::new(w, format, header)?;
    writer.write_slice(&scene.segments, &scene.paths, tess)?;
    writer.finish(trailer)
}

fn subdivision_name(options: &TessellationOptions) -> &'static str {
    match options.subdivision {
        Subdivision::Pow2 => "pow2",
        Subdivision::Exact => "exact",
        Subdivision::Adaptive => "adaptive",
    }
}

/// Magic bytes at the start of a binary file.
pub const BIN_MAGIC: [u8; 8] = *b"CSTLJAU\0";

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bezier, tessellate_cpu};

    #[test]
    fn numbers_read_back_as_the_f32_written_as_f32_and_as_f64() {
        let mut number = Number(ryu::Buffer::new());
        let mut check = |x: f32| {
            let text = number.format(x);
            assert_eq!(
                text.parse::<f32>().unwrap().to_bits(),
                x.to_bits(),
                "{text}"
            );
            assert_eq!(text.parse::<f64>().unwrap(), f64::from(x), "{text}");
        };
        // The f32 shortest of -43566312 is -43566310, a tie between two f32s.
        for x in [
            -43566312.0,
            0.1,
            1.0,
            0.0,
            -0.0,
            f32::MAX,
            f32::MIN_POSITIVE,
            1e-45,
        ] {
            check(x);
        }
        let mut bits = 0x9e37_79b9u32;
        for _ in 0..100_000 {
            bits = bits.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let x = f32::from_bits(bits);
            if x.is_finite() {
                check(x);
            }
        }
        assert_eq!(number.format(-43566312.0), "-43566312");
        assert_eq!(number.format(0.5), "0.5");
        assert_eq!(number.format(1024.0), "1024");
    }

    #[test]
    fn svg_strokes_are_a_thousandth_of_the_drawing_at_any_size() {
        assert_eq!(stroke_width(2000.0, 500.0), 2.0);
        // (A floor of 1e-9 made a 4e-11 drawing's strokes 25 times its size.)
        assert_eq!(stroke_width(4e-11, 1e-11), 4e-14);
        assert_eq!(stroke_width(0.0, 0.0), 1.0);
        assert_eq!(stroke_width(2.08, 1.0).to_string(), "0.00208");
        assert_eq!(stroke_width(3.4e38, 1.0), 3.4e35);
    }

    #[test]
    fn binary_counts_are_written_where_the_output_starts() {
        let segments: Vec<Segment> = vec![
            Bezier::from_2d(&[[0.0, 0.0], [1.0, 2.0], [3.0, 0.0]])
                .unwrap()
                .into(),
            Bezier::from_2d(&[[3.0, 0.0], [4.0, 4.0]]).unwrap().into(),
        ];
        let options = TessellationOptions::new(0.01).unwrap();
        let tess = tessellate_cpu(&segments, &options).unwrap();
        let mut out = io::Cursor::new(b"abc".to_vec());
        out.set_position(3);
        let bytes = write_joined(out, Format::Bin, segments, &options);
        let at = |o: usize| u32::from_le_bytes(bytes[3 + o..3 + o + 4].try_into().unwrap());
        assert_eq!(&bytes[..3], b"abc");
        assert_eq!(&bytes[3..11], &BIN_MAGIC);
        // Joined: one polyline, the joint's duplicate vertex dropped.
        let vertices = tess.vertices.len() as u32 - 1;
        assert_eq!((at(16), at(20)), (1, vertices));
        assert_eq!(bytes.len(), 3 + 32 + 16 * vertices as usize + 12);
    }

    /// `segments` (one path) tessellated at `options` and written with `join` into
    /// `out`.
    fn write_joined(
        out: io::Cursor<Vec<u8>>,
        format: Format,
        segments: Vec<Segment>,
        options: &TessellationOptions,
    ) -> Vec<u8> {
        let tess = tessellate_cpu(&segments, options).unwrap();
        let header = Header {
            options,
            join: true,
            view_box: None,
        };
        let scene = Scene {
            paths: vec![0; segments.len()],
            segments,
            ..Scene::default()
        };
        let trailer = Trailer {
            backend: "cpu",
            adapter: None,
        };
        write(out, format, &header, &scene, &tess, &trailer)
            .unwrap()
            .into_inner()
    }

    /// `join` merges where the vertices written are the same though the input's
    /// points are not (apart by less than f32 resolves), and not where the
    /// written vertices differ.
    #[test]
    fn join_merges_where_the_written_vertices_meet() {
        let line =
            |a: [f64; 2], b: [f64; 2]| -> Segment { Bezier::from_2d(&[a, b]).unwrap().into() };
        let segments: Vec<Segment> = vec![
            line([0.0, 0.0], [100.0, 0.0]),
            line([100.00000000001, 0.0], [100.0, 100.0]),
            line([100.0, 100.0 + 2f64.powi(-17)], [0.0, 100.0]),
        ];
        let options = TessellationOptions::new(0.25).unwrap();
        let text = write_joined(io::Cursor::new(Vec::new()), Format::Obj, segments, &options);
        let text = String::from_utf8(text).unwrap();
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("l ")).collect();
        assert_eq!(lines, ["l 1 2 3", "l 4 5"]);
    }
}
