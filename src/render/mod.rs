//! Drawing tessellations on the GPU, from the buffers a [`GpuTessellation`]
//! leaves there: draw arguments and line-list indices written by compute passes
//! (draw with no read-back), stroke expansion into triangles of a width in pixels
//! (miter, bevel; butt, square and round caps), and an offscreen render pass
//! (4× MSAA) whose image is read back as RGBA8 — and written as PNG with the
//! `png` feature.
//!
//! ```no_run
//! use casteljau::render::{RenderOptions, Renderer, StrokeStyle, Transform};
//! use casteljau::tessellate::gpu::GpuTessellator;
//! use casteljau::{Bezier, Segment, TessellationOptions};
//!
//! # fn main() -> Result<(), casteljau::Error> {
//! let gpu = GpuTessellator::from_env()?;
//! let circle_quarter: Segment =
//!     Bezier::from_2d(&[[100.0, 0.0], [100.0, 55.2], [55.2, 100.0], [0.0, 100.0]])?.into();
//! let view = Transform::fit([-110.0, -110.0, 220.0, 220.0], 256, 256);
//! // Tolerance in data units for a quarter pixel.
//! let options = TessellationOptions::new(0.25 / view.scale[0] as f64)?;
//! let resident = gpu.tessellate_resident(&[circle_quarter], &options)?;
//! let renderer = Renderer::new(gpu.context())?;
//! let stroke = renderer.stroke(&resident, &[None], &view, &StrokeStyle::new(3.0))?;
//! let image = renderer.render_stroke(&stroke, &RenderOptions::new(256, 256))?;
//! assert_eq!(image.pixels.len(), 256 * 256 * 4);
//! # Ok(())
//! # }
//! ```

use std::collections::HashMap;
use std::sync::Mutex;

use bytemuck::{Pod, Zeroable};

use crate::error::{Error, Result};
use crate::tessellate::Tessellation;
use crate::tessellate::gpu::context::ContextToken;
use crate::tessellate::gpu::passes::{build_pipeline, dispatch_linear};
use crate::tessellate::gpu::{GpuContext, GpuTessellation, VertexLayout};

/// The render target's format (linear RGBA8: colours are written as given).
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Samples per pixel.
pub const SAMPLES: u32 = 4;

const STROKE: &str = concat!(
    include_str!("../../shaders/ranges.wgsl"),
    include_str!("../../shaders/stroke.wgsl")
);
const DRAW: &str = concat!(
    include_str!("../../shaders/ranges.wgsl"),
    include_str!("../../shaders/draw.wgsl")
);
const RENDER: &str = include_str!("../../shaders/render.wgsl");

/// The widest stroke [`Renderer::stroke`] takes, in pixels (2^20): the
/// triangles' corners are that far from the polylines, and far beyond it the
/// rasterizer's clipping in f32 no longer covers what they do (at 1e30 pixels a
/// 64-pixel image came out in streaks), while any image is covered well within it
/// (16384 pixels a side).
pub const MAX_STROKE_WIDTH: f32 = 1_048_576.0;

/// Output vertices per input vertex, and per segment, of the stroke pass.
const VERTEX_SLOTS: u64 = 12;
const SEGMENT_SLOTS: u64 = 48;

/// How two chords of a path meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Join {
    /// Extended to a point, or bevelled where the miter would exceed the limit.
    #[default]
    Miter,
    /// Cut straight across.
    Bevel,
}

/// How a path ends. A segment that is one point throughout and a path of its own
/// (a zero-length subpath) is capped along the pixels' x axis, as SVG caps one: a
/// square of the width, or a disc; at the end of a longer path, along the chord
/// beside it. (A path of several such segments, which [`joins`] takes as closed,
/// has no caps.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Cap {
    /// At the end point.
    #[default]
    Butt,
    /// Half the width past the end point.
    Square,
    /// A half disc (8 triangles).
    Round,
}

/// A stroke's width (in output pixels) and its joins and caps; SVG's defaults
/// (miter, limit 4, butt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeStyle {
    /// Width in pixels: above 0, at most [`MAX_STROKE_WIDTH`].
    pub width: f32,
    /// Joins between chords.
    pub join: Join,
    /// The largest miter length over the width, past which a miter is bevelled.
    pub miter_limit: f32,
    /// Caps at the ends of paths.
    pub cap: Cap,
}

impl StrokeStyle {
    /// A stroke `width` pixels wide, with SVG's default joins and caps.
    pub fn new(width: f32) -> Self {
        StrokeStyle {
            width,
            join: Join::Miter,
            miter_limit: 4.0,
            cap: Cap::Butt,
        }
    }
}

/// The map from data coordinates to pixels: `p · scale + offset` (pixels from
/// the top-left corner, y down — as SVG's coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Per axis.
    pub scale: [f32; 2],
    /// Per axis, in pixels.
    pub offset: [f32; 2],
}

impl Transform {
    /// `view` (`[x, y, width, height]`, e.g. an SVG viewBox) fitted into a
    /// `width × height` image: aspect kept, centred.
    pub fn fit(view: [f64; 4], width: u32, height: u32) -> Transform {
        let [x, y, w, h] = view;
        let s = if w > 0.0 && h > 0.0 {
            (width as f64 / w).min(height as f64 / h)
        } else if w > 0.0 {
            width as f64 / w
        } else if h > 0.0 {
            height as f64 / h
        } else {
            1.0
        };
        let ox = (width as f64 - w * s) / 2.0 - x * s;
        let oy = (height as f64 - h * s) / 2.0 - y * s;
        Transform {
            scale: [s as f32, s as f32],
            offset: [ox as f32, oy as f32],
        }
    }

    /// `bounds` (`[min_x, min_y, max_x, max_y]`, in data units) with a margin of
    /// `margin` pixels on every side, fitted into the image: aspect kept, centred.
    pub fn fit_bounds(bounds: [f64; 4], width: u32, height: u32, margin: u32) -> Transform {
        let [x0, y0, x1, y1] = bounds;
        let inner_w = width.saturating_sub(2 * margin).max(1);
        let inner_h = height.saturating_sub(2 * margin).max(1);
        let t = Transform::fit([x0, y0, x1 - x0, y1 - y0], inner_w, inner_h);
        Transform {
            offset: [t.offset[0] + margin as f32, t.offset[1] + margin as f32],
            ..t
        }
    }
}

/// Which segment each one continues, for [`Renderer::stroke`]: within a run of
/// segments of one path (`paths[i]`, e.g. the SVG reader's path ids; empty: one
/// path), a segment continues the one before it when its first control point is
/// that one's last (the same point, or the same in f32: input computed in f64
/// often misses by less than a vertex resolves); a chain whose last end is its
/// first start is taken as closed
/// (its first segment continues its last). Closedness is inferred from the end
/// points: an open subpath that happens to end where it began is joined too, and
/// a subpath of one segment closed by `Z` is capped.
pub fn joins(segments: &[crate::Segment], paths: &[u32]) -> Vec<Option<usize>> {
    let path = |i: usize| paths.get(i).copied().unwrap_or(0);
    let mut out = vec![None; segments.len()];
    let mut chain_start = 0usize;
    for i in 0..=segments.len() {
        let continued = i > 0
            && i < segments.len()
            && path(i) == path(i - 1)
            && meets(segments[i - 1].end_points().1, segments[i].end_points().0);
        if continued {
            out[i] = Some(i - 1);
            continue;
        }
        // The chain chain_start..i ends here: closed if it meets its start.
        if i > chain_start + 1
            && meets(
                segments[i - 1].end_points().1,
                segments[chain_start].end_points().0,
            )
        {
            out[chain_start] = Some(i - 1);
        }
        chain_start = i;
    }
    out
}

/// Whether an end point meets a start point (for [`joins`]): the same point, or
/// the same f32 one.
fn meets(end: glam::DVec3, start: glam::DVec3) -> bool {
    end == start || end.as_vec3() == start.as_vec3()
}

/// One part of a stroke: a triangle list in one buffer.
#[derive(Debug)]
pub struct StrokeChunk {
    /// Triangle-list vertices, 12 bytes each: `x, y` as `f32` pixels, then the
    /// segment's level as `u32`. Usages `VERTEX | STORAGE | COPY_SRC`.
    pub vertices: wgpu::Buffer,
    /// Vertices in the buffer (a multiple of 3).
    pub vertex_count: u32,
}

/// A stroked tessellation: triangles on the GPU, in one buffer per chunk of the
/// tessellation, or in several where a chunk's stroke needs more than one
/// storage binding holds (`max_storage_buffer_binding_size`, 128 MiB on
/// lavapipe; the triangles take 144 bytes per polyline vertex and 576 per
/// segment).
#[derive(Debug, Default)]
pub struct GpuStroke {
    /// In the tessellation's order (a chunk's parts in order).
    pub chunks: Vec<StrokeChunk>,
    /// The context that made it (`None`: not known, for one made otherwise).
    made: Option<ContextToken>,
}

/// How an image is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
    /// RGBA8.
    pub background: [u8; 4],
    /// The stroke's colour, RGBA8, written as it is (opaque strokes: no blending).
    pub color: [u8; 4],
    /// Colour each segment by its subdivision level instead (strokes only; see
    /// [`level_color`]).
    pub color_by_level: bool,
}

impl RenderOptions {
    /// Black strokes on white.
    pub fn new(width: u32, height: u32) -> Self {
        RenderOptions {
            width,
            height,
            background: [255, 255, 255, 255],
            color: [0, 0, 0, 255],
            color_by_level: false,
        }
    }
}

/// An RGBA8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
    /// `width × height × 4` bytes.
    pub pixels: Vec<u8>,
}

impl Image {
    /// The pixel at `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        [
            self.pixels[i],
            self.pixels[i + 1],
            self.pixels[i + 2],
            self.pixels[i + 3],
        ]
    }

    fn fill_rect(&mut self, x: u32, y: u32, w: u32, h: u32, color: [u8; 4]) {
        for yy in y..(y + h).min(self.height) {
            for xx in x..(x + w).min(self.width) {
                let i = 4 * (yy as usize * self.width as usize + xx as usize);
                self.pixels[i..i + 4].copy_from_slice(&color);
            }
        }
    }

    /// Draws a legend: for each level, a swatch of its colour ([`level_color`])
    /// and the level in digits, on a panel of 80 % white over what is drawn
    /// there (dimmed, not hidden), in the corner where the least is drawn: the
    /// fewest pixels other than `background` (the top left on a tie).
    pub fn draw_level_legend(&mut self, levels: &[u32], background: [u8; 4]) {
        const SCALE: u32 = 2;
        let row = 9 * SCALE;
        let width = (8 * SCALE + 4 * 3 * SCALE * 2 + 6).min(self.width);
        let height = (row * levels.len() as u32 + 4).min(self.height);
        if width == 0 || height == 0 {
            return;
        }
        let (right, bottom) = (self.width - width, self.height - height);
        let corners = [(0, 0), (right, 0), (0, bottom), (right, bottom)];
        let drawn = |(x0, y0): (u32, u32)| {
            (y0..y0 + height)
                .flat_map(|y| (x0..x0 + width).map(move |x| (x, y)))
                .filter(|&(x, y)| self.pixel(x, y) != background)
                .count()
        };
        let counts = corners.map(drawn);
        let (x0, y0) = corners[(0..4).min_by_key(|&k| counts[k]).expect("four corners")];
        for y in y0..y0 + height {
            for x in x0..x0 + width {
                let i = 4 * (y as usize * self.width as usize + x as usize);
                for c in &mut self.pixels[i..i + 3] {
                    *c = ((*c as u32 + 4 * 255) / 5) as u8;
                }
                self.pixels[i + 3] = 255;
            }
        }
        for (k, &level) in levels.iter().enumerate() {
            let y = y0 + 2 + row * k as u32;
            self.fill_rect(x0 + 2, y, 6 * SCALE, 7 * SCALE, level_color(level));
            let mut x = x0 + 4 + 8 * SCALE;
            for digit in level.to_string().bytes() {
                let glyph = DIGITS[(digit - b'0') as usize];
                for (gy, bits) in glyph.iter().enumerate() {
                    for gx in 0..3 {
                        if bits & (0b100 >> gx) != 0 {
                            self.fill_rect(
                                x + gx * SCALE,
                                y + SCALE + gy as u32 * SCALE,
                                SCALE,
                                SCALE,
                                [0, 0, 0, 255],
                            );
                        }
                    }
                }
                x += 4 * SCALE;
            }
        }
    }

    /// Writes the image as PNG.
    #[cfg(feature = "png")]
    pub fn write_png(&self, out: impl std::io::Write) -> Result<()> {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(out)
            .write_image(
                &self.pixels,
                self.width,
                self.height,
                image::ExtendedColorType::Rgba8,
            )
            .map_err(|e| match e {
                image::ImageError::IoError(e) => Error::Io(e.to_string()),
                e => Error::InvalidArgument(format!("PNG encoding: {e}")),
            })
    }
}

/// That `given` (`what`: buffers made for `tessellation`) has one per chunk: a
/// list of another length is for another tessellation, and would draw some
/// chunks with another's buffers or leave them out.
fn one_per_chunk(tessellation: &GpuTessellation, given: usize, what: &str) -> Result<()> {
    let chunks = tessellation.chunks.len();
    if given != chunks {
        return Err(Error::InvalidArgument(format!(
            "{given} {what} for a tessellation of {chunks} chunks (one per chunk: made for it \
             by the renderer)"
        )));
    }
    Ok(())
}

/// How many parts the stroke of a chunk of `vertices` and `segments` is written
/// in, each at most `budget` bytes (at least 720: one vertex's and one segment's
/// slots): one where it fits, else the slots split evenly ([`even_part`]), each
/// part at most one vertex's and one segment's slots (720 bytes) above an even
/// share.
fn stroke_parts(vertices: u64, segments: u64, budget: u64) -> u64 {
    let bytes = 12 * (VERTEX_SLOTS * vertices + SEGMENT_SLOTS * segments);
    if bytes <= budget {
        return 1;
    }
    let room = budget.saturating_sub(720).max(1);
    bytes.div_ceil(room).clamp(1, vertices.max(1))
}

/// Part `k` of `n` of `0..total`, split evenly (the parts in order, covering it).
fn even_part(total: u64, n: u64, k: u64) -> std::ops::Range<u64> {
    (total * k / n)..(total * (k + 1) / n)
}

/// 3×5 digits, one row per byte (bit 2 the left column).
const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

/// The colour of subdivision `level` when strokes are coloured by level: a ramp
/// from blue (0) through green to red (11), cycled past it (the same table as
/// `shaders/render.wgsl`).
pub fn level_color(level: u32) -> [u8; 4] {
    const RAMP: [[f32; 3]; 12] = [
        [0.19, 0.21, 0.58],
        [0.16, 0.38, 0.75],
        [0.11, 0.56, 0.80],
        [0.13, 0.69, 0.66],
        [0.25, 0.75, 0.45],
        [0.50, 0.80, 0.25],
        [0.75, 0.80, 0.15],
        [0.95, 0.75, 0.10],
        [0.98, 0.55, 0.10],
        [0.93, 0.35, 0.12],
        [0.82, 0.16, 0.15],
        [0.60, 0.05, 0.20],
    ];
    let c = RAMP[level as usize % 12];
    [
        (c[0] * 255.0).round() as u8,
        (c[1] * 255.0).round() as u8,
        (c[2] * 255.0).round() as u8,
        255,
    ]
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct StrokeParams {
    vertex_count: u32,
    segment_count: u32,
    components: u32,
    join: u32,
    cap: u32,
    miter_limit: f32,
    half_width: f32,
    _pad: u32,
    scale: [f32; 2],
    offset: [f32; 2],
    first_vertex: u32,
    part_vertices: u32,
    first_segment: u32,
    part_segments: u32,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct View {
    size: [f32; 2],
    scale: [f32; 2],
    offset: [f32; 2],
    by_level: u32,
    _pad: u32,
    color: [f32; 4],
}

/// Stroke, draw-argument and render pipelines on one device.
#[derive(Debug)]
pub struct Renderer {
    ctx: GpuContext,
    stroke: wgpu::ComputePipeline,
    draw_args: wgpu::ComputePipeline,
    line_list: wgpu::ComputePipeline,
    render: wgpu::ShaderModule,
    view_layout: wgpu::BindGroupLayout,
    stroke_pipeline: wgpu::RenderPipeline,
    /// Line pipelines by (layout, topology), built on first use.
    lines: Mutex<HashMap<(VertexLayout, bool), wgpu::RenderPipeline>>,
    /// The most bytes of one stroke buffer: one storage binding's (a chunk's
    /// stroke larger than that is written in parts).
    part_bytes: u64,
}

impl Renderer {
    /// Builds the pipelines on `ctx`'s device (the tessellator's:
    /// `GpuTessellator::context`).
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        // (A device the tessellator refuses is refused here too.)
        crate::tessellate::gpu::check_limits(&ctx.device().limits())?;
        let device = ctx.device();
        let (stroke, draw_args, line_list, render, view_layout, stroke_pipeline) =
            ctx.scoped(|| {
                let compute =
                    |source: &str, entry: &str| build_pipeline(device, entry, source, entry);
                let render = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some("render"),
                    source: wgpu::ShaderSource::Wgsl(RENDER.into()),
                });
                let view_layout = view_layout(device);
                let stroke_pipeline = render_pipeline(
                    device,
                    &view_layout,
                    &render,
                    "stroke_vertex",
                    wgpu::VertexBufferLayout {
                        array_stride: 12,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &[
                            wgpu::VertexAttribute {
                                format: wgpu::VertexFormat::Float32x2,
                                offset: 0,
                                shader_location: 0,
                            },
                            wgpu::VertexAttribute {
                                format: wgpu::VertexFormat::Uint32,
                                offset: 8,
                                shader_location: 1,
                            },
                        ],
                    },
                    wgpu::PrimitiveTopology::TriangleList,
                );
                (
                    compute(STROKE, "stroke"),
                    compute(DRAW, "draw_indirect_args"),
                    compute(DRAW, "line_list"),
                    render,
                    view_layout,
                    stroke_pipeline,
                )
            })?;
        Ok(Renderer {
            ctx: ctx.clone(),
            stroke,
            draw_args,
            line_list,
            render,
            view_layout,
            stroke_pipeline,
            lines: Mutex::new(HashMap::new()),
            part_bytes: ctx.max_binding_bytes(),
        })
    }

    /// Stroke buffers of at most `bytes` (at least one segment's and one
    /// vertex's slots, 720) instead of one storage binding's, so that the tests
    /// can stroke a chunk in parts without a tessellation of 128 MiB.
    #[doc(hidden)]
    pub fn with_stroke_part_bytes(mut self, bytes: u64) -> Self {
        self.part_bytes = bytes.clamp(720, self.ctx.max_binding_bytes());
        self
    }

    /// Expands the polylines of `tessellation` into triangles `style.width`
    /// pixels wide, after mapping them to pixels with `transform`. `continues[i]`
    /// is the segment whose last vertex segment `i`'s first continues (the two are
    /// joined instead of capped; a closed path's first segment continues its
    /// last), `None` where segment `i` starts a path ([`joins`] finds them). Empty
    /// means every segment stands alone. Joins across chunks of the tessellation
    /// are capped instead. A chunk whose triangles need more than one storage
    /// binding holds is written in parts, one buffer each, the same triangles
    /// (joins between parts kept). Blocks until the GPU has written the
    /// triangles (one submission per part, waited for).
    pub fn stroke(
        &self,
        tessellation: &GpuTessellation,
        continues: &[Option<usize>],
        transform: &Transform,
        style: &StrokeStyle,
    ) -> Result<GpuStroke> {
        self.same_device(tessellation)?;
        if !continues.is_empty() && continues.len() != tessellation.segment_count {
            return Err(Error::InvalidArgument(format!(
                "{} join entries for {} segments",
                continues.len(),
                tessellation.segment_count
            )));
        }
        if let Some((i, j)) = continues
            .iter()
            .enumerate()
            .find_map(|(i, c)| c.filter(|&j| j >= continues.len()).map(|j| (i, j)))
        {
            return Err(Error::InvalidArgument(format!(
                "segment {i} continues segment {j}, past the {} segments",
                continues.len()
            )));
        }
        if !(style.width > 0.0 && style.width <= MAX_STROKE_WIDTH) {
            return Err(Error::InvalidArgument(format!(
                "stroke width must be above 0 and at most {MAX_STROKE_WIDTH} pixels, got {}",
                style.width
            )));
        }
        let device = self.ctx.device();
        let mut out = GpuStroke {
            chunks: Vec::new(),
            made: Some(self.ctx.token()),
        };
        for chunk in &tessellation.chunks {
            // Chunk-local (previous, continued) pairs.
            let range = chunk.first_segment..chunk.first_segment + chunk.segment_count;
            let mut flags = vec![[u32::MAX, 0u32]; chunk.segment_count];
            for (i, c) in continues
                .iter()
                .enumerate()
                .skip(range.start)
                .take(range.len())
            {
                if let Some(j) = c.filter(|j| range.contains(j)) {
                    flags[i - range.start][0] = (j - range.start) as u32;
                    flags[j - range.start][1] = 1;
                }
            }
            let (vertex_count, segment_count) =
                (chunk.vertex_count as u64, chunk.segment_count as u64);
            let parts = stroke_parts(vertex_count, segment_count, self.part_bytes);
            let flags = self.ctx.scoped(|| {
                self.buffer(bytemuck::cast_slice(&flags), wgpu::BufferUsages::STORAGE)
            })?;
            for part in 0..parts {
                let vertices = even_part(vertex_count, parts, part);
                let segments = even_part(segment_count, parts, part);
                let slots = VERTEX_SLOTS * (vertices.end - vertices.start)
                    + SEGMENT_SLOTS * (segments.end - segments.start);
                let bytes = slots * 12;
                let params = StrokeParams {
                    vertex_count: chunk.vertex_count,
                    segment_count: chunk.segment_count as u32,
                    components: tessellation.layout.components() as u32,
                    join: match style.join {
                        Join::Miter => 0,
                        Join::Bevel => 1,
                    },
                    cap: match style.cap {
                        Cap::Butt => 0,
                        Cap::Square => 1,
                        Cap::Round => 2,
                    },
                    miter_limit: style.miter_limit.max(1.0),
                    half_width: style.width / 2.0,
                    _pad: 0,
                    scale: transform.scale,
                    offset: transform.offset,
                    first_vertex: vertices.start as u32,
                    part_vertices: (vertices.end - vertices.start) as u32,
                    first_segment: segments.start as u32,
                    part_segments: (segments.end - segments.start) as u32,
                };
                let (buffer, submission) = self.ctx.scoped(|| {
                    let uniform =
                        self.buffer(bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
                    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("stroke"),
                        size: bytes.max(16),
                        usage: wgpu::BufferUsages::VERTEX
                            | wgpu::BufferUsages::STORAGE
                            | wgpu::BufferUsages::COPY_SRC,
                        mapped_at_creation: false,
                    });
                    let invocations =
                        (vertices.end - vertices.start) + (segments.end - segments.start);
                    let submission = self.dispatch(
                        &self.stroke,
                        &[&uniform, &chunk.vertices, &chunk.ranges, &flags, &buffer],
                        invocations,
                    );
                    (buffer, submission)
                })?;
                self.ctx.wait(submission, "stroking")?;
                out.chunks.push(StrokeChunk {
                    vertices: buffer,
                    vertex_count: slots as u32,
                });
            }
        }
        Ok(out)
    }

    /// Per chunk of `tessellation`, a buffer of one `DrawIndirectArgs`
    /// (`vertex_count, instance_count = 1, first_vertex, first_instance = 0`, 4 ×
    /// u32) per segment, written by the GPU from the ranges: a `LineStrip`
    /// pipeline draws the chunk with `multi_draw_indirect(buffer, 0,
    /// segment_count)` and no read-back. Usages `INDIRECT | STORAGE | COPY_SRC`.
    /// Blocks until the GPU has written them (one submission per chunk, waited
    /// for): make them once per tessellation, not per frame.
    pub fn draw_args(&self, tessellation: &GpuTessellation) -> Result<Vec<wgpu::Buffer>> {
        self.same_device(tessellation)?;
        tessellation
            .chunks
            .iter()
            .map(|chunk| {
                let n = chunk.segment_count as u64;
                self.per_segment(&self.draw_args, chunk, n * 16, wgpu::BufferUsages::INDIRECT)
            })
            .collect()
    }

    /// Per chunk of `tessellation`, a `u32` index buffer for a `LineList` draw of
    /// every chord (two indices each, segment after segment) and its index count:
    /// one plain `draw_indexed` per chunk. Usages `INDEX | STORAGE | COPY_SRC`.
    /// Blocks until the GPU has written them, as [`Renderer::draw_args`] does.
    pub fn line_list(&self, tessellation: &GpuTessellation) -> Result<Vec<(wgpu::Buffer, u32)>> {
        self.same_device(tessellation)?;
        tessellation
            .chunks
            .iter()
            .map(|chunk| {
                let chords = chunk.vertex_count as u64 - chunk.segment_count as u64;
                let buffer = self.per_segment(
                    &self.line_list,
                    chunk,
                    chords * 8,
                    wgpu::BufferUsages::INDEX,
                )?;
                Ok((buffer, 2 * chords as u32))
            })
            .collect()
    }

    /// Fails unless `tessellation` lives on this renderer's device.
    fn same_device(&self, tessellation: &GpuTessellation) -> Result<()> {
        self.ctx
            .check_device(tessellation.made(), "the tessellation")
    }

    fn per_segment(
        &self,
        pipeline: &wgpu::ComputePipeline,
        chunk: &crate::tessellate::gpu::GpuChunk,
        bytes: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer> {
        let (buffer, submission) = self.ctx.scoped(|| {
            let params = [chunk.segment_count as u32, 0, 0, 0];
            let uniform = self.buffer(bytemuck::cast_slice(&params), wgpu::BufferUsages::UNIFORM);
            let buffer = self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("draw"),
                size: bytes.max(16),
                usage: usage | wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let submission = self.dispatch(
                pipeline,
                &[&uniform, &chunk.ranges, &buffer],
                chunk.segment_count as u64,
            );
            (buffer, submission)
        })?;
        self.ctx.wait(submission, "writing draw buffers")?;
        Ok(buffer)
    }

    /// Renders `stroke`'s triangles.
    pub fn render_stroke(&self, stroke: &GpuStroke, options: &RenderOptions) -> Result<Image> {
        self.ctx.check_device(stroke.made.as_ref(), "the stroke")?;
        let view = self.view(options, None, options.color_by_level);
        self.render(options, view, |pass| {
            pass.set_pipeline(&self.stroke_pipeline);
            for chunk in &stroke.chunks {
                pass.set_vertex_buffer(0, chunk.vertices.slice(..));
                pass.draw(0..chunk.vertex_count, 0..1);
            }
        })
    }

    /// Renders `tessellation`'s polylines as hairlines (`LineStrip`) straight from
    /// its vertex buffers with `multi_draw_indirect` over `draw_args`
    /// ([`Renderer::draw_args`]): no read-back.
    pub fn render_lines(
        &self,
        tessellation: &GpuTessellation,
        draw_args: &[wgpu::Buffer],
        transform: &Transform,
        options: &RenderOptions,
    ) -> Result<Image> {
        self.same_device(tessellation)?;
        one_per_chunk(tessellation, draw_args.len(), "draw_args")?;
        let pipeline = self.line_pipeline(tessellation.layout, true)?;
        let view = self.view(options, Some(transform), false);
        self.render(options, view, |pass| {
            pass.set_pipeline(&pipeline);
            for (chunk, args) in tessellation.chunks.iter().zip(draw_args) {
                pass.set_vertex_buffer(0, chunk.vertices.slice(..));
                pass.multi_draw_indirect(args, 0, chunk.segment_count as u32);
            }
        })
    }

    /// Renders `tessellation`'s chords as a `LineList` with the index buffers of
    /// [`Renderer::line_list`]: one draw per chunk.
    pub fn render_line_list(
        &self,
        tessellation: &GpuTessellation,
        indices: &[(wgpu::Buffer, u32)],
        transform: &Transform,
        options: &RenderOptions,
    ) -> Result<Image> {
        self.same_device(tessellation)?;
        one_per_chunk(tessellation, indices.len(), "indices")?;
        let pipeline = self.line_pipeline(tessellation.layout, false)?;
        let view = self.view(options, Some(transform), false);
        self.render(options, view, |pass| {
            pass.set_pipeline(&pipeline);
            for (chunk, (index, count)) in tessellation.chunks.iter().zip(indices) {
                pass.set_vertex_buffer(0, chunk.vertices.slice(..));
                pass.set_index_buffer(index.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*count, 0, 0..1);
            }
        })
    }

    /// Renders a tessellation read back to the host as hairlines (`LineStrip`, one
    /// draw per segment): the path that copies the vertices back up.
    pub fn render_host_lines(
        &self,
        tessellation: &Tessellation,
        transform: &Transform,
        options: &RenderOptions,
    ) -> Result<Image> {
        let pipeline = self.line_pipeline(VertexLayout::Vec4, true)?;
        let vertices = self.ctx.scoped(|| {
            self.buffer(
                bytemuck::cast_slice(&tessellation.vertices),
                wgpu::BufferUsages::VERTEX,
            )
        })?;
        let view = self.view(options, Some(transform), false);
        self.render(options, view, |pass| {
            pass.set_pipeline(&pipeline);
            pass.set_vertex_buffer(0, vertices.slice(..));
            for r in &tessellation.segments {
                pass.draw(r.first..r.first + r.count, 0..1);
            }
        })
    }

    fn view(&self, options: &RenderOptions, transform: Option<&Transform>, by_level: bool) -> View {
        let t = transform.copied().unwrap_or(Transform {
            scale: [1.0, 1.0],
            offset: [0.0, 0.0],
        });
        View {
            size: [options.width as f32, options.height as f32],
            scale: t.scale,
            offset: t.offset,
            by_level: u32::from(by_level),
            _pad: 0,
            color: options.color.map(|c| c as f32 / 255.0),
        }
    }

    fn line_pipeline(&self, layout: VertexLayout, strip: bool) -> Result<wgpu::RenderPipeline> {
        let mut lines = self.lines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = lines.get(&(layout, strip)) {
            return Ok(p.clone());
        }
        let pipeline = self.ctx.scoped(|| {
            render_pipeline(
                self.ctx.device(),
                &self.view_layout,
                &self.render,
                "line_vertex",
                wgpu::VertexBufferLayout {
                    array_stride: layout.stride(),
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &[wgpu::VertexAttribute {
                        format: wgpu::VertexFormat::Float32x2,
                        offset: 0,
                        shader_location: 0,
                    }],
                },
                if strip {
                    wgpu::PrimitiveTopology::LineStrip
                } else {
                    wgpu::PrimitiveTopology::LineList
                },
            )
        })?;
        lines.insert((layout, strip), pipeline.clone());
        Ok(pipeline)
    }

    fn buffer(&self, contents: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        let padded;
        let contents = if contents.len() < 16 {
            padded = [contents, &[0u8; 16][..16 - contents.len()]].concat();
            &padded[..]
        } else {
            contents
        };
        self.ctx
            .device()
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents,
                usage,
            })
    }

    fn dispatch(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
        invocations: u64,
    ) -> wgpu::SubmissionIndex {
        let device = self.ctx.device();
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &group, &[]);
            dispatch_linear(&mut pass, invocations);
        }
        self.ctx.queue().submit([encoder.finish()])
    }

    /// One render pass into a 4× MSAA target resolved into the image, read back.
    fn render(
        &self,
        options: &RenderOptions,
        view: View,
        draw: impl FnOnce(&mut wgpu::RenderPass<'_>),
    ) -> Result<Image> {
        let (width, height) = (options.width, options.height);
        let limit = self.ctx.device().limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > limit || height > limit {
            return Err(Error::InvalidArgument(format!(
                "image size {width} × {height}: each side must be 1 to {limit} pixels"
            )));
        }
        let device = self.ctx.device();
        let row = (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let bytes = row as u64 * height as u64;
        let (staging, submission) = self.ctx.scoped(|| {
            let size = wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            };
            let texture = |samples, usage| {
                device.create_texture(&wgpu::TextureDescriptor {
                    label: Some("render target"),
                    size,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format: FORMAT,
                    usage,
                    view_formats: &[],
                })
            };
            let msaa = texture(SAMPLES, wgpu::TextureUsages::RENDER_ATTACHMENT);
            let resolved = texture(
                1,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            );
            let msaa_view = msaa.create_view(&Default::default());
            let resolved_view = resolved.create_view(&Default::default());
            let uniform = self.buffer(bytemuck::bytes_of(&view), wgpu::BufferUsages::UNIFORM);
            let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &self.view_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                }],
            });
            let staging = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("image staging"),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bg = options.background.map(|c| c as f64 / 255.0);
            let mut encoder = device.create_command_encoder(&Default::default());
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("render"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &msaa_view,
                        depth_slice: None,
                        resolve_target: Some(&resolved_view),
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color {
                                r: bg[0],
                                g: bg[1],
                                b: bg[2],
                                a: bg[3],
                            }),
                            store: wgpu::StoreOp::Discard,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_bind_group(0, &group, &[]);
                draw(&mut pass);
            }
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &resolved,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &staging,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(height),
                    },
                },
                size,
            );
            (staging, self.ctx.queue().submit([encoder.finish()]))
        })?;
        let pixels = self.ctx.read_mapped(&staging, bytes, submission, |b| {
            let mut pixels = Vec::with_capacity(width as usize * height as usize * 4);
            for r in b.chunks(row as usize) {
                pixels.extend_from_slice(&r[..width as usize * 4]);
            }
            pixels
        })?;
        Ok(Image {
            width,
            height,
            pixels,
        })
    }
}

fn view_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("view"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

fn render_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    module: &wgpu::ShaderModule,
    vertex_entry: &str,
    buffer: wgpu::VertexBufferLayout<'_>,
    topology: wgpu::PrimitiveTopology,
) -> wgpu::RenderPipeline {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("render"),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(vertex_entry),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some(vertex_entry),
            compilation_options: Default::default(),
            buffers: &[Some(buffer)],
        },
        primitive: wgpu::PrimitiveState {
            topology,
            ..Default::default()
        },
        depth_stencil: None,
        multisample: wgpu::MultisampleState {
            count: SAMPLES,
            mask: !0,
            alpha_to_coverage_enabled: false,
        },
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some("fill"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tessellate::gpu::layout::tests::wgsl_layout;

    #[test]
    fn the_legend_goes_where_least_is_drawn_and_lets_it_show() {
        // 200 × 200 white; black squares of 40 in the corners named.
        let image = |inked: &[(u32, u32)]| {
            let mut im = Image {
                width: 200,
                height: 200,
                pixels: vec![255; 200 * 200 * 4],
            };
            for &(x, y) in inked {
                im.fill_rect(x, y, 40, 40, [0, 0, 0, 255]);
            }
            im
        };
        let levels = [0, 3, 12];
        const WHITE: [u8; 4] = [255; 4];
        // The panel: 70 × 58 pixels (three rows); a swatch at (2, 2) in it.
        let swatch = |im: &Image, x: u32, y: u32| im.pixel(x + 2, y + 2) == level_color(0);
        let mut blank = image(&[]);
        blank.draw_level_legend(&levels, WHITE);
        assert!(swatch(&blank, 0, 0));
        let mut im = image(&[(0, 0)]);
        im.draw_level_legend(&levels, WHITE);
        assert!(swatch(&im, 130, 0), "top right");
        assert_eq!(im.pixel(10, 10), [0, 0, 0, 255], "the drawing kept");
        let mut im = image(&[(0, 0), (160, 0), (0, 160)]);
        im.draw_level_legend(&levels, WHITE);
        assert!(swatch(&im, 130, 142), "bottom right");
        // Everywhere drawn: the top left, what is under the panel dimmed, not
        // hidden (black under 80 % white: 204).
        let mut im = image(&[(0, 0), (160, 0), (0, 160), (160, 160)]);
        im.draw_level_legend(&levels, WHITE);
        assert!(swatch(&im, 0, 0));
        assert_eq!(im.pixel(30, 30), [204, 204, 204, 255]);
    }

    #[cfg(feature = "png")]
    #[test]
    fn a_failed_png_write_is_an_io_error() {
        let image = Image {
            width: 64,
            height: 64,
            pixels: vec![255; 64 * 64 * 4],
        };
        let mut full = [0u8; 16];
        let e = image.write_png(&mut full[..]).unwrap_err();
        assert!(matches!(e, Error::Io(_)), "{e:?}");
        let mut png = Vec::new();
        image.write_png(&mut png).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
    }

    #[test]
    fn uniforms_match_their_wgsl_layout() {
        use std::mem::{offset_of, size_of};
        let (members, size) = wgsl_layout(STROKE, "StrokeParams");
        assert_eq!(size as usize, size_of::<StrokeParams>());
        let want = [
            ("vertex_count", offset_of!(StrokeParams, vertex_count)),
            ("segment_count", offset_of!(StrokeParams, segment_count)),
            ("components", offset_of!(StrokeParams, components)),
            ("join", offset_of!(StrokeParams, join)),
            ("cap", offset_of!(StrokeParams, cap)),
            ("miter_limit", offset_of!(StrokeParams, miter_limit)),
            ("half_width", offset_of!(StrokeParams, half_width)),
            ("_pad", offset_of!(StrokeParams, _pad)),
            ("scale", offset_of!(StrokeParams, scale)),
            ("offset", offset_of!(StrokeParams, offset)),
            ("first_vertex", offset_of!(StrokeParams, first_vertex)),
            ("part_vertices", offset_of!(StrokeParams, part_vertices)),
            ("first_segment", offset_of!(StrokeParams, first_segment)),
            ("part_segments", offset_of!(StrokeParams, part_segments)),
        ];
        let want: Vec<(String, u32)> = want
            .iter()
            .map(|(n, o)| (n.to_string(), *o as u32))
            .collect();
        assert_eq!(members, want);
        let (members, size) = wgsl_layout(RENDER, "View");
        assert_eq!(size as usize, size_of::<View>());
        let want = [
            ("size", offset_of!(View, size)),
            ("scale", offset_of!(View, scale)),
            ("offset", offset_of!(View, offset)),
            ("by_level", offset_of!(View, by_level)),
            ("_pad", offset_of!(View, _pad)),
            ("color", offset_of!(View, color)),
        ];
        let want: Vec<(String, u32)> = want
            .iter()
            .map(|(n, o)| (n.to_string(), *o as u32))
            .collect();
        assert_eq!(members, want);
    }

    #[test]
    fn a_view_box_fills_the_image_aspect_kept_and_centred() {
        // 200 × 100 into 400 × 400: scale 2, the 200-pixel-high band centred.
        let t = Transform::fit([10.0, 20.0, 200.0, 100.0], 400, 400);
        assert_eq!(t.scale, [2.0, 2.0]);
        let px = |x: f32, y: f32| [x * t.scale[0] + t.offset[0], y * t.scale[1] + t.offset[1]];
        assert_eq!(px(10.0, 20.0), [0.0, 100.0]);
        assert_eq!(px(210.0, 120.0), [400.0, 300.0]);
        // Bounds with a margin: the data's box lands 8 pixels in, on the long side.
        let t = Transform::fit_bounds([0.0, 0.0, 100.0, 50.0], 216, 216, 8);
        assert_eq!(t.scale, [2.0, 2.0]);
        assert_eq!(t.offset, [8.0, 58.0]);
        // Degenerate boxes keep a finite transform.
        let t = Transform::fit([5.0, 5.0, 0.0, 0.0], 64, 64);
        assert!(t.scale[0].is_finite() && t.offset[0].is_finite());
    }

    #[test]
    fn joins_follow_paths_and_close_chains() {
        use crate::{Bezier, Segment};
        let line =
            |a: [f64; 2], b: [f64; 2]| -> Segment { Bezier::from_2d(&[a, b]).unwrap().into() };
        let segments = vec![
            // path 0: an open chain of two
            line([0.0, 0.0], [1.0, 0.0]),
            line([1.0, 0.0], [1.0, 1.0]),
            // path 0 again, a new subpath (does not meet): a closed triangle
            line([5.0, 5.0], [6.0, 5.0]),
            line([6.0, 5.0], [6.0, 6.0]),
            line([6.0, 6.0], [5.0, 5.0]),
            // path 1 starts where path 0 ended: not joined across paths
            line([5.0, 5.0], [9.0, 9.0]),
        ];
        let paths = [0, 0, 0, 0, 0, 1];
        assert_eq!(
            joins(&segments, &paths),
            vec![None, Some(0), Some(4), Some(2), Some(3), None]
        );
        // Without path ids, the last segment continues the triangle.
        assert_eq!(joins(&segments, &[])[5], Some(4));
        assert!(joins(&[], &[]).is_empty());
        // Points apart by less than f32 resolves meet (input computed in f64);
        // apart by one f32 step at 100, they do not.
        let near = vec![
            line([0.0, 0.0], [100.0, 0.0]),
            line([100.00000000001, 0.0], [100.0, 100.0]),
            line([100.0, 100.0 + 2f64.powi(-17)], [0.0, 0.0]),
        ];
        assert_eq!(joins(&near, &[]), vec![None, Some(0), None]);
    }

    #[test]
    fn the_level_colours_are_the_shaders() {
        // render.wgsl's ramp, entry by entry, as level_color rounds it.
        let source = RENDER;
        let ramp = &source[source.find("var ramp").unwrap()..];
        let numbers: Vec<f32> = ramp[..ramp.find(");").unwrap()]
            .split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter(|t| t.contains('.'))
            .map(|t| t.parse().unwrap())
            .collect();
        assert_eq!(numbers.len(), 36);
        for level in 0..12u32 {
            let c = &numbers[3 * level as usize..3 * level as usize + 3];
            let want = [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8);
            assert_eq!(level_color(level)[..3], want, "level {level}");
        }
        assert_eq!(level_color(12), level_color(0));
    }
}
