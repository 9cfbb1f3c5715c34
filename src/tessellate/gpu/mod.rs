//! The GPU tessellator: count, scan and emit passes in WGSL compute shaders
//! (`shaders/`), batches chunked to the device's binding, texture and dispatch
//! limits.
//!
//! Per chunk, one submission counts, scans and emits: the output goes into a
//! buffer already held (the previous call's, pooled), written only if the whole
//! chunk fits and the count refused nothing; the host reads back the 16-byte
//! status, and only when the total did not fit does it emit again into a larger
//! buffer — vello's bump allocation with retry (a refusal is the call's error). Input uploaded once
//! ([`GpuTessellator::upload`], or the caller's own buffers:
//! [`GpuBatch::from_buffers`]) is re-tessellated at any tolerance with nothing but
//! uniform writes on the host.
//!
//! The code: this file is the public API; `chunks` the chunk logic (a call split
//! into chunks, each counted, checked and emitted); `passes` the pipelines,
//! buffers, pools and read-back; `plan` the arithmetic of chunks,
//! windows and the scan (unit-tested without a device); `layout` the GPU structs
//! and the packing; `shaders` the WGSL sources, assembled per pass.

mod chunks;
pub(crate) mod context;
pub mod layout;
pub(crate) mod passes;
pub mod plan;
pub mod shaders;
mod textures;

use context::ContextToken;
pub use context::{DEFAULT_TIMEOUT, GpuContext, list_adapters};
pub use layout::{BezierF32, VertexLayout};

use std::ops::Range;
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use self::layout::{GpuParams, GpuRange, GpuSegment, GpuStatus, PackSource, ScanParams};
use self::passes::{Kernel, Kernels, Pool, Workspace, bad_buffer, build_pipeline, write_pod_at};
use self::plan::{SATURATE, scan_level_sizes};
use self::textures::InputTextures;
use crate::error::{Error, Result};
use crate::tessellate::budget::{self, CountFailure};
use crate::tessellate::cpu::{count_error, index_overflow, largest, prepare_and_count};
use crate::tessellate::{Segment, SegmentRange, Subdivision, Tessellation, TessellationOptions};
use bytemuck::Zeroable;

/// How the emit pass maps invocations to vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EmitMapping {
    /// One invocation per segment, looping over its vertices (the default: the
    /// fastest measured on lavapipe).
    #[default]
    PerSegment,
    /// Eight invocations per segment, each taking every eighth vertex.
    Grouped,
    /// One invocation per vertex, finding its segment by binary search.
    PerVertex,
}

/// Default bound on the segments of one chunk.
pub const DEFAULT_CHUNK_SEGMENTS: usize = 1 << 20;

const WORKGROUP: u32 = 64;
/// Adaptive mode's placements of at most this many pieces are written as their
/// breakpoints (shaders/placement.wgsl `LISTED`, whose default it is).
const LISTED: u32 = 16;
/// Adaptive mode's counts after the first: one of the segments whose first
/// placement failed (their first two rounds), one of those still unsettled after
/// them (their remaining rounds): shaders/adaptive.wgsl `Retries`.
const LATER_COUNTS: u32 = 2;
/// The most vertices one invocation of the looping emit mappings writes (lavapipe
/// ends an invocation's loops after 65535 iterations, all loops together).
const LOOP_VERTICES: u32 = 32768;
const MAX_GROUPS: u32 = 65535;
/// The most storage buffers one pass binds (the emit, adaptive mode's count and
/// the stroke pass bind four; their input is in textures).
const STORAGE_BUFFERS: u32 = 4;

/// Time spent per phase, summed over chunks (wall clock on the host, each phase
/// waited for).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Packing the segments for the GPU (f64 to f32, relative to the centre of each
    /// segment's control-point box) on the host: in place, into the input buffers
    /// mapped, where the device maps storage buffers (lavapipe), else straight into
    /// the upload's staging memory; zero for an uploaded [`GpuBatch`].
    pub upload: Duration,
    /// The one submission of count, scan and (when the output buffer held is large
    /// enough) emit, and the read-back of the 16-byte status.
    pub count_scan: Duration,
    /// The host's part of `count_scan`: writing the uniforms, encoding and
    /// submitting (before the wait).
    pub submit: Duration,
    /// Emit passes run on their own: when the held output was too small, or for
    /// windows of a chunk larger than one buffer.
    pub emit: Duration,
    /// Copying results to the host.
    pub readback: Duration,
    /// Chunks whose emit ran in the count's submission.
    pub fused: u32,
    /// Chunks (or windows) emitted in a submission of their own.
    pub separate: u32,
}

/// One chunk of a GPU-resident tessellation.
#[derive(Debug)]
pub struct GpuChunk {
    /// The vertices in the tessellation's [`VertexLayout`] (`vec4<f32>` `(x, y, z,
    /// t)` by default); usages `VERTEX | STORAGE | COPY_SRC`, and `MAP_READ` on a
    /// device whose buffers are mapped in place (a CPU adapter or an integrated
    /// GPU with `MAPPABLE_PRIMARY_BUFFERS`). The buffer may be larger than
    /// `vertex_count` vertices (pooled).
    pub vertices: wgpu::Buffer,
    /// One `GpuRange` (first, count, level, pad: 4 × u32) per segment of the chunk;
    /// `first` counts from the start of this chunk's vertex buffer. Usages
    /// `STORAGE | COPY_SRC`.
    pub ranges: wgpu::Buffer,
    /// Index of the chunk's first segment in the batch.
    pub first_segment: usize,
    /// Segments in the chunk.
    pub segment_count: usize,
    /// Index of the chunk's first vertex in the whole tessellation.
    pub first_vertex: u64,
    /// Vertices in the chunk.
    pub vertex_count: u32,
}

/// A tessellation left on the GPU: the buffers a renderer draws from, no readback.
///
/// Dropping it hands its buffers back to the tessellator that made it (at most 8
/// chunks are kept), so the next resident call writes into them instead of
/// allocating: a renderer re-tessellating every frame allocates nothing after the
/// first frames. So submit every command that reads its buffers before dropping
/// it, and keep no clone of them (nor a bind group over them) past the drop: the
/// next call's submission overwrites them. Take the chunks out (`std::mem::take(&mut
/// t.chunks)`) to keep the buffers for good. Read, stroke and draw it with the
/// tessellator's [`GpuContext`] (or a clone of it, as
/// [`GpuTessellator::context`] gives): another's is refused.
#[derive(Debug, Default)]
pub struct GpuTessellation {
    /// The chunks, in batch order (one for any batch within the device's limits).
    pub chunks: Vec<GpuChunk>,
    /// Total vertices.
    pub vertex_count: u64,
    /// Total segments.
    pub segment_count: usize,
    /// How the vertex buffers store each vertex.
    pub layout: VertexLayout,
    pool: Weak<Mutex<Pool>>,
    /// The context that made it (a call on another is refused; `None` for the
    /// empty default).
    made: Option<ContextToken>,
}

impl GpuTessellation {
    /// The context that made it.
    pub(crate) fn made(&self) -> Option<&ContextToken> {
        self.made.as_ref()
    }
}

impl Drop for GpuTessellation {
    fn drop(&mut self) {
        if let Some(pool) = self.pool.upgrade() {
            let mut pool = pool.lock().unwrap_or_else(|e| e.into_inner());
            for chunk in self.chunks.drain(..) {
                pool.keep(chunk.vertices, chunk.ranges);
            }
        }
    }
}

/// Segments uploaded to the GPU once ([`GpuTessellator::upload`],
/// [`GpuTessellator::upload_f32`]) or given in the caller's own buffers
/// ([`GpuBatch::from_buffers`]), tessellated any number of times at any tolerance
/// and subdivision mode ([`GpuTessellator::tessellate_batch`]) with no host work
/// beyond uniform writes. Use it with a tessellator of the [`GpuContext`] that
/// uploaded it (or a clone of it): another's is refused, `Error::InvalidArgument`.
/// (The caller's own buffers are not checked: wgpu does not say their device.)
#[derive(Debug)]
pub struct GpuBatch {
    chunks: Vec<BatchChunk>,
    segment_count: usize,
    /// The context it was uploaded with (a call on another is refused); `None`
    /// for the caller's buffers, whose device wgpu does not say.
    made: Option<ContextToken>,
}

#[derive(Debug)]
struct BatchChunk {
    /// [`GpuSegment`] headers (planar chunks: [`layout::GpuPlanarSegment`]).
    segments: wgpu::Buffer,
    /// Control points, `[f32; 4]` each (planar chunks: `[f32; 2]`).
    points: wgpu::Buffer,
    /// The chunk's segments in the batch.
    range: Range<usize>,
    /// The degrees its segments have and whether it is planar, packed in the
    /// planar layout (anything, for the caller's buffers, whose contents may
    /// change).
    contents: shaders::Contents,
    /// The buffers copied into the textures the passes read, at the upload, with
    /// each segment's tolerance-independent bound (16 bytes, packed with it:
    /// [`layout::stored_bound`]; its buffer is dropped after the copy), loaded by
    /// every count; `None` for the caller's buffers, whose geometry may change
    /// between calls: copied into the workspace's textures and counted in full
    /// every call.
    textures: Option<InputTextures>,
}

impl GpuBatch {
    /// A batch of `segment_count` segments in the caller's own buffers, in the
    /// packed layout (what [`layout::pack`] writes, and the shaders read):
    ///
    /// * `segments`: one [`GpuSegment`] (48 bytes) per segment, in this order:
    ///   `origin` (3 × `f32`), the point the segment's control points are relative
    ///   to; `first_point` (`u32`), the index of its first control point in
    ///   `points`; `start` (3 × `f32`), its first control point in absolute `f32`
    ///   (the first vertex written); `info` (`u32`), the degree (1..=7); `end` (3 ×
    ///   `f32`), its last control point, absolute (the last vertex written); then 4
    ///   bytes of padding. The shaders read it as this WGSL struct (a compute
    ///   pass writing the buffer can declare the same):
    ///
    ///   ```wgsl
    ///   struct Segment {
    ///       origin: vec3<f32>,
    ///       first_point: u32,
    ///       start: vec3<f32>,
    ///       info: u32, // bits 0..7: the degree
    ///       end: vec3<f32>,
    ///       _pad: u32,
    ///   }
    ///   ```
    /// * `points`: `[x, y, z, w]` `f32` per control point, relative to the
    ///   segment's `origin` (`w` unused), `degree + 1` consecutive points from
    ///   `first_point`.
    ///
    /// Each call counts these buffers in full (their contents may have changed);
    /// an uploaded batch has its segments' bounds packed with them instead.
    ///
    /// The curve tessellated is `origin + relative points`, evaluated exactly; the
    /// error bound covers the f32 evaluation, so the guarantee holds for any
    /// finite values laid out so, with `start`/`end` the rounding of `origin +
    /// points[first]` and `origin + points[first + degree]` (any origin works; the
    /// centre of the control points' box keeps the most precision). Ends within a
    /// few roundings of those sums pass too (as [`layout::pack`] writes them: its
    /// input's end points rounded): each coordinate within about
    /// `2^-24·(2|origin| + 3|point|)`, inside the error the count budgets for
    /// every written vertex. A segment whose degree is outside 1..=7, whose
    /// control points run past the points buffer, with a coordinate that is not
    /// finite, or with an end further off is refused by
    /// the count, never tessellated: the call fails with [`Error::Segment`]
    /// naming it (read back through the `COPY_SRC` usage). A renderer that
    /// animates geometry on the GPU writes these buffers from its own compute
    /// pass and never touches the host.
    ///
    /// Both buffers need usage `COPY_SRC`: every call copies them, whole, into
    /// the textures the passes read (and reads a refused segment back from them
    /// for its error). The copies hold at most 2048 × the device's
    /// `max_texture_dimension_2d` texels of 16 bytes each (16.7M points, 5.59M
    /// segments at `wgpu::Limits::default()`'s 8192; in adaptive mode, whose
    /// placements take four texels a segment and 68 bytes of one binding, 4.19M
    /// segments and the binding's 68th part); a call on larger buffers fails with
    /// [`Error::InvalidArgument`] naming them.
    pub fn from_buffers(
        segments: wgpu::Buffer,
        points: wgpu::Buffer,
        segment_count: usize,
    ) -> Result<GpuBatch> {
        let usage = wgpu::BufferUsages::COPY_SRC;
        for (what, b) in [("segments buffer", &segments), ("points buffer", &points)] {
            if !b.usage().contains(usage) {
                return Err(bad_buffer(
                    what,
                    format!(
                        "usages {:?} lack {:?} (COPY_SRC is needed)",
                        b.usage(),
                        usage.difference(b.usage())
                    ),
                ));
            }
        }
        let need = segment_count as u64 * std::mem::size_of::<GpuSegment>() as u64;
        if segments.size() < need {
            return Err(bad_buffer(
                "segments buffer",
                format!(
                    "{} bytes hold fewer than {segment_count} segments of 48 bytes",
                    segments.size()
                ),
            ));
        }
        // One chunk: its scan dispatches one workgroup per 1,024 segments, at most
        // 65,535 in one dimension.
        let most = (MAX_GROUPS as u64 * plan::SCAN_BLOCK) as usize;
        if segment_count > most {
            return Err(bad_buffer(
                "segments buffer",
                format!("{segment_count} segments is more than one chunk holds ({most})"),
            ));
        }
        Ok(GpuBatch {
            chunks: vec![BatchChunk {
                segments,
                points,
                range: 0..segment_count,
                contents: shaders::Contents::ANY,
                textures: None,
            }],
            segment_count,
            made: None,
        })
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.segment_count
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.segment_count == 0
    }

    /// The buffers of each chunk and the chunk's segments in the batch: one chunk
    /// unless the batch exceeded one binding, one input texture or the
    /// tessellator's chunk size at upload. An uploaded batch's passes read copies
    /// of them made at the upload (textures), with its segments' bounds: writing
    /// them changes nothing that is tessellated (use [`GpuBatch::from_buffers`]
    /// for geometry that changes on the GPU: it is copied and counted in full
    /// every call). An uploaded chunk every z of which is +0 (2D input) is
    /// packed planar ([`ChunkBuffers::planar`]), which `from_buffers` does not
    /// take; any other, and the caller's, in the layout `from_buffers` documents.
    pub fn chunks(&self) -> impl Iterator<Item = ChunkBuffers<'_>> {
        self.chunks.iter().map(|c| ChunkBuffers {
            segments: &c.segments,
            points: &c.points,
            range: c.range.clone(),
            planar: c.contents.planar,
        })
    }
}

/// One chunk of a [`GpuBatch`]: its buffers, its segments in the batch and
/// their layout ([`GpuBatch::chunks`]).
#[derive(Debug, Clone)]
pub struct ChunkBuffers<'a> {
    /// The headers: [`GpuSegment`] (48 bytes each), or where `planar`
    /// [`layout::GpuPlanarSegment`] (32 bytes).
    pub segments: &'a wgpu::Buffer,
    /// The control points: `[f32; 4]` (x, y, z, 0) each, or where `planar` `[f32;
    /// 2]` (x, y), each segment's from an even index.
    pub points: &'a wgpu::Buffer,
    /// The chunk's segments in the batch.
    pub range: Range<usize>,
    /// Whether the chunk is packed planar (every z of an uploaded chunk +0).
    pub planar: bool,
}

/// The GPU tessellator: pipelines built once on a [`GpuContext`], reused for every batch.
#[derive(Debug)]
pub struct GpuTessellator {
    ctx: GpuContext,
    scan_blocks: wgpu::ComputePipeline,
    add_block_offsets: wgpu::ComputePipeline,
    /// The scan's first level, over the counts as textures.
    scan_counts: wgpu::ComputePipeline,
    add_block_offsets_quads: wgpu::ComputePipeline,
    /// Count, emit and fill kernels, built on first use.
    kernels: Kernels,
    mapping: EmitMapping,
    layout: VertexLayout,
    /// Whether the emit runs in the count's submission when the held output fits.
    fuse: bool,
    chunk_segments: usize,
    chunk_vertices: u64,
    /// Adaptive mode's placements of at most this many pieces are written as their
    /// breakpoints (shaders/placement.wgsl `LISTED`).
    listed: u32,
    /// Count/scan buffers reused from chunk to chunk and call to call; held for a
    /// whole call, so concurrent calls on one tessellator take turns.
    workspace: Mutex<Option<Workspace>>,
    /// Output and staging buffers, reused likewise; resident outputs come back here
    /// when dropped.
    pool: Arc<Mutex<Pool>>,
}

/// The buffers of one counted chunk, or of a window of one (`params.segment_start`,
/// `params.vertex_start`).
#[derive(Clone)]
struct Counted {
    /// The input as the passes read it.
    textures: InputTextures,
    /// The counts, offsets and levels as the emit reads them.
    per_segment: textures::SegmentTexels,
    counts: wgpu::Buffer,
    offsets: wgpu::Buffer,
    emit_params: wgpu::Buffer,
    /// The count's status as the emit reads it, a uniform copy (its first word:
    /// the chunk's total).
    status: wgpu::Buffer,
    /// Adaptive mode's placements as its emit fetches them.
    placements: Option<textures::Texels>,
    params: GpuParams,
    total: u32,
    /// The largest vertex count of one segment in the chunk.
    max_count: u32,
    /// The degrees of the chunk's segments, and whether it is planar.
    contents: shaders::Contents,
}

/// A chunk's input on the GPU.
struct Input {
    segments: wgpu::Buffer,
    points: wgpu::Buffer,
    n: u32,
    /// The segments' bounds packed with them, to copy into the textures (the
    /// host path; an uploaded batch's were copied at the upload, and the
    /// caller's buffers have none).
    bounds: Option<wgpu::Buffer>,
    /// The degrees of its segments and whether it is planar (the lighter
    /// pipelines).
    contents: shaders::Contents,
    /// The textures the passes read it from.
    textures: InputTextures,
    /// Where the buffers are copied into the textures in the count's submission
    /// (the host path, the caller's buffers): the points to copy, with the `n`
    /// headers and their bounds.
    copy_points: Option<u64>,
}

/// Where the count takes a chunk's bounds from (its `BOUNDS` constant): 0
/// computes them (the caller's buffers, whose contents may change), 1 loads them
/// (packed with the segments: the host path and uploaded batches, whose input
/// `textures` hold them).
fn bounds_mode(textures: Option<&InputTextures>) -> u32 {
    u32::from(textures.is_some_and(|t| t.bounds.is_some()))
}

/// Output buffers: (vertices, ranges), and whether they came from the recycled
/// pool (to go back there unused).
struct Output {
    vertices: wgpu::Buffer,
    ranges: wgpu::Buffer,
    recycled: bool,
}

/// Where a call's segments are.
#[derive(Clone, Copy)]
enum Source<'a> {
    /// On the host: packed and uploaded chunk by chunk.
    Host(&'a dyn PackSource),
    /// Uploaded.
    Batch(&'a GpuBatch),
}

/// One call: its source, options and output.
#[derive(Clone, Copy)]
struct Call<'a> {
    source: Source<'a>,
    options: &'a TessellationOptions,
    /// Whether the output is read back into one Vec (a u32 index).
    index_limit: bool,
    /// Whether the output stays on the GPU (fresh or recycled buffers) rather than
    /// the read-back pool.
    resident: bool,
    layout: VertexLayout,
}

impl Call<'_> {
    /// Whether the emit needs adaptive mode's placed parameters.
    fn placed(&self) -> bool {
        self.options.subdivision == Subdivision::Adaptive
    }
}

/// The index (within the chunk) of the first segment the count refused, and
/// whether for a tolerance too fine for f32 (else: over `max_level`).
type Refused = (u32, bool);

/// Receives each counted chunk (or window), with its output if the count's
/// submission already emitted it, and the index of its first vertex.
type Sink<'s> =
    dyn FnMut(&GpuTessellator, Counted, u64, Option<Output>, &mut Timings) -> Result<()> + 's;

/// Fails unless a device's `limits` allow what the passes are laid out for
/// (wgpu::Limits::downlevel_defaults() has each): STORAGE_BUFFERS storage
/// buffers a stage, rows of ROW_TEXELS texels, dispatches of up to MAX_GROUPS
/// workgroups a dimension, workgroups of WORKGROUP invocations.
pub(crate) fn check_limits(limits: &wgpu::Limits) -> Result<()> {
    let storage = limits.max_storage_buffers_per_shader_stage;
    if storage < STORAGE_BUFFERS {
        return Err(Error::InvalidArgument(format!(
            "the device allows {storage} storage buffers per shader stage; the emit pass and \
             adaptive mode's count bind {STORAGE_BUFFERS} (open it with \
             wgpu::Limits::downlevel_defaults() or more)"
        )));
    }
    let needs = [
        (
            "max_texture_dimension_2d",
            limits.max_texture_dimension_2d,
            textures::ROW_TEXELS,
        ),
        (
            "max_compute_workgroups_per_dimension",
            limits.max_compute_workgroups_per_dimension,
            MAX_GROUPS,
        ),
        (
            "max_compute_invocations_per_workgroup",
            limits.max_compute_invocations_per_workgroup,
            WORKGROUP,
        ),
        (
            "max_compute_workgroup_size_x",
            limits.max_compute_workgroup_size_x,
            WORKGROUP,
        ),
    ];
    if let Some((name, has, need)) = needs.into_iter().find(|(_, has, need)| has < need) {
        return Err(Error::InvalidArgument(format!(
            "the device's {name} is {has}; the passes need {need} (open it with \
             wgpu::Limits::downlevel_defaults() or more)"
        )));
    }
    Ok(())
}

impl GpuTessellator {
    /// Opens a device from the environment ([`GpuContext::from_env`]) and builds the pipelines.
    pub fn from_env() -> Result<Self> {
        Self::new(GpuContext::from_env()?)
    }

    /// Builds the scan pipelines, and the default options' count and emit, on `ctx`
    /// (use [`GpuContext::from_device`] for your own device); the other count and
    /// emit pipelines (one per mode, kind of stored bounds, degrees, layout and
    /// mapping) are built on first use.
    pub fn new(ctx: GpuContext) -> Result<Self> {
        let device = ctx.device().clone();
        // (A caller's device may have been opened with fewer: downlevel limits
        // allow 4.)
        check_limits(&device.limits())?;
        let [
            scan_blocks,
            add_block_offsets,
            scan_counts,
            add_block_offsets_quads,
        ] = ctx.scoped(|| {
            [
                "scan_blocks",
                "add_block_offsets",
                "scan_counts",
                "add_block_offsets_quads",
            ]
            .map(|entry| build_pipeline(&device, "scan", shaders::SCAN, entry))
        })?;
        let tessellator = GpuTessellator {
            ctx,
            scan_blocks,
            add_block_offsets,
            scan_counts,
            add_block_offsets_quads,
            kernels: Default::default(),
            mapping: EmitMapping::default(),
            layout: VertexLayout::default(),
            fuse: true,
            chunk_segments: DEFAULT_CHUNK_SEGMENTS,
            chunk_vertices: u64::MAX,
            listed: LISTED,
            workspace: Mutex::new(None),
            pool: Arc::new(Mutex::new(Pool::default())),
        };
        // The default options' count (over the bounds packed with the segments,
        // as every host call and upload counts) and emit kernels, so that a
        // broken driver fails here.
        tessellator.kernel(Kernel::Count {
            mode: layout::mode(Subdivision::default()),
            bounds: 1,
            contents: shaders::Contents::ANY,
        })?;
        tessellator.kernel(Kernel::Emit(
            VertexLayout::Vec4,
            EmitMapping::PerSegment,
            false,
            shaders::Contents::ANY,
        ))?;
        Ok(tessellator)
    }

    /// The context (device, queue, adapter).
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// The same tessellator with another emit thread mapping.
    pub fn with_mapping(mut self, mapping: EmitMapping) -> Self {
        self.mapping = mapping;
        self
    }

    /// The same tessellator writing resident output ([`GpuTessellation`]) in
    /// `layout`. Read-back calls that return a [`Tessellation`] always use
    /// [`VertexLayout::Vec4`] (its vertices are `[x, y, z, t]`);
    /// [`GpuTessellator::tessellate_vertices_into`] reads back in this layout.
    pub fn with_layout(mut self, layout: VertexLayout) -> Self {
        self.layout = layout;
        self
    }

    /// The same tessellator with every emit in a submission of its own, after the
    /// count (what it did before the fused submission): for the benches, which time
    /// the emit pass alone this way.
    #[doc(hidden)]
    pub fn with_separate_emit(mut self) -> Self {
        self.fuse = false;
        self
    }

    /// The same tessellator writing every adaptive placement as its mass table,
    /// none as its breakpoints (shaders/placement.wgsl `LISTED`): the same
    /// vertices, which the tests check, the emit searching the table for each.
    #[doc(hidden)]
    pub fn with_placement_tables_only(mut self) -> Self {
        self.listed = 0;
        // The pipelines built so far take the default; each is built again, with
        // this value, on first use.
        self.kernels = Default::default();
        self
    }

    /// The layout of resident output.
    pub fn layout(&self) -> VertexLayout {
        self.layout
    }

    /// The same tessellator with at most `segments` segments per chunk (1 to the
    /// default, 2^20: larger values are taken as 2^20); chunks are also bounded by
    /// the device's binding size and its largest 2D texture (2048 texels a row).
    pub fn with_chunk_segments(mut self, segments: usize) -> Self {
        self.chunk_segments = segments.clamp(1, DEFAULT_CHUNK_SEGMENTS);
        self
    }

    /// The same tessellator with at most `vertices` vertices (≥ 1) per output
    /// buffer, bounding the GPU memory of each chunk below the device's binding
    /// size (which bounds it anyway). A single segment needing more is an error.
    pub fn with_chunk_vertices(mut self, vertices: u64) -> Self {
        self.chunk_vertices = vertices.max(1);
        self
    }

    /// Tessellates a batch and reads the vertices back to the host.
    pub fn tessellate(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<Tessellation> {
        let mut out = Tessellation::default();
        self.tessellate_into(segments, options, &mut out)?;
        Ok(out)
    }

    /// [`GpuTessellator::tessellate`] into `out`, whose vectors are reused: their
    /// contents are replaced (the vertices written over in place, on all cores),
    /// so there are no page faults of fresh memory when it is reused call after
    /// call.
    /// On an error `out` is left empty.
    pub fn tessellate_into(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
        out: &mut Tessellation,
    ) -> Result<Timings> {
        self.read_call(Source::Host(&segments), options, out)
    }

    /// [`GpuTessellator::tessellate`], also returning the time per phase.
    pub fn tessellate_timed(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<(Tessellation, Timings)> {
        let mut out = Tessellation::default();
        let timings = self.tessellate_into(segments, options, &mut out)?;
        Ok((out, timings))
    }

    /// Tessellates a batch and reads the vertices back in the tessellator's
    /// [`VertexLayout`] into `vertices` (`V` is `[f32; 4]`, `[f32; 3]` or `[f32;
    /// 2]`, or any Pod of that size) and one range per segment into `ranges`; both
    /// are reused, their contents replaced (on an error both are left empty).
    pub fn tessellate_vertices_into<V: bytemuck::Pod>(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
        vertices: &mut Vec<V>,
        ranges: &mut Vec<SegmentRange>,
    ) -> Result<Timings> {
        self.read_layout(
            Source::Host(&segments),
            options,
            self.layout,
            vertices,
            ranges,
        )
    }

    /// Tessellates a batch and leaves the result on the GPU, in the tessellator's
    /// [`VertexLayout`].
    pub fn tessellate_resident(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<GpuTessellation> {
        self.tessellate_resident_timed(segments, options)
            .map(|(t, _)| t)
    }

    /// [`GpuTessellator::tessellate_resident`], also returning the time per phase.
    pub fn tessellate_resident_timed(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<(GpuTessellation, Timings)> {
        self.resident_call(Source::Host(&segments), options)
    }

    /// Packs `segments` and uploads them once, for any number of
    /// [`GpuTessellator::tessellate_batch`] calls. Packed on all cores straight
    /// into mapped memory: the buffers themselves where the device maps them (a CPU
    /// adapter or an integrated GPU opened with `MAPPABLE_PRIMARY_BUFFERS`), else
    /// the staging memory wgpu maps for them (no intermediate `Vec` of the batch
    /// either way). The first invalid
    /// segment in batch order is the error. Each segment's tolerance-independent
    /// bound is packed with it, so that every count only computes the level (and
    /// the batch's buffers must not be written: [`GpuBatch::chunks`]).
    pub fn upload(&self, segments: &[Segment]) -> Result<GpuBatch> {
        self.upload_source(&segments)
    }

    /// [`GpuTessellator::upload`] from `f32` control points, with no `f64`
    /// [`Segment`] built: the form renderers hold their geometry in.
    pub fn upload_f32(&self, segments: BezierF32<'_>) -> Result<GpuBatch> {
        self.upload_source(&segments)
    }

    fn upload_source(&self, source: &dyn PackSource) -> Result<GpuBatch> {
        self.ctx.check_health()?;
        let max_points = self.max_chunk_points();
        let max_segments = self.max_chunk_segments();
        let ranges = plan::plan_chunks(
            source.len(),
            |i| source.points_of(i),
            crate::tessellate::MAX_DEGREE + 1,
            max_segments,
            max_points,
        );
        let mut chunks = Vec::with_capacity(ranges.len());
        for range in ranges {
            // Planar first (2D input), packed again wide at the first z that is not
            // +0 (the buffers are made for the plan's layout).
            let mut plan = layout::PackPlan::new(source, range.clone(), true);
            let (segments, points_buffer, bounds, contents) = loop {
                let points = plan.points as u64;
                let (segments, points_buffer, bounds) = self.ctx.scoped(|| {
                    // Where the device maps its storage buffers (lavapipe), they are
                    // mapped at creation themselves; otherwise wgpu maps a staging
                    // buffer of the same size, zeroes it and copies it over at the
                    // unmap (on lavapipe that doubled the upload's time).
                    let mappable = if self.ctx.maps_primary_buffers() {
                        wgpu::BufferUsages::MAP_WRITE
                    } else {
                        wgpu::BufferUsages::empty()
                    };
                    let usage =
                        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | mappable;
                    let create = |label, size: u64| {
                        self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                            label: Some(label),
                            size: size.max(16),
                            usage,
                            mapped_at_creation: true,
                        })
                    };
                    (
                        create("segments", range.len() as u64 * plan.header_bytes()),
                        create("points", points * plan.point_bytes()),
                        create("bounds", range.len() as u64 * 16),
                    )
                })?;
                // The bounds packed with the points: every count loads them.
                let packed = layout::pack_into(source, &plan, range.start, |h, p, b| {
                    layout::mapped_views((&segments, h), (&points_buffer, p), Some((&bounds, b)))
                });
                segments.unmap();
                points_buffer.unmap();
                bounds.unmap();
                match packed? {
                    layout::Packing::Done(contents) => {
                        break (segments, points_buffer, bounds, contents);
                    }
                    layout::Packing::Again(again) => plan = plan.again(source, again),
                }
            };
            let points = plan.points as u64;
            // Copied once into the textures every pass reads.
            let n = range.len() as u64;
            let textures = self.ctx.scoped(|| {
                let device = self.ctx.device();
                let textures = InputTextures::new(device, n, points, true, contents.planar);
                let mut encoder = device.create_command_encoder(&Default::default());
                textures.copy_from(
                    &mut encoder,
                    (&segments, &points_buffer, Some(&bounds)),
                    (n, points),
                    contents.planar,
                );
                self.ctx.queue().submit([encoder.finish()]);
                textures
            })?;
            chunks.push(BatchChunk {
                segments,
                points: points_buffer,
                range,
                contents,
                textures: Some(textures),
            });
        }
        Ok(GpuBatch {
            chunks,
            segment_count: source.len(),
            made: Some(self.ctx.token()),
        })
    }

    /// Builds now the pipelines that [`GpuTessellator::tessellate_batch`] (in this
    /// tessellator's layout) and [`GpuTessellator::tessellate_batch_into`] (in
    /// vec4, the layout of a [`Tessellation`]) use for `batch` with `options`,
    /// with this tessellator's mapping. Otherwise each is compiled on first use,
    /// inside that call: on lavapipe about 6 ms a count pipeline, and about 200
    /// ms for the first call in adaptive mode. A renderer calls this at load time, so that no
    /// frame pays for it. Nothing is submitted and the batch is not changed; a
    /// pipeline already built is not built again. (A chunk with a segment of over
    /// 32,768 vertices is emitted per vertex, by a pipeline built when needed.)
    pub fn prepare_pipelines(&self, batch: &GpuBatch, options: &TessellationOptions) -> Result<()> {
        self.ctx.check_device(batch.made.as_ref(), "the batch")?;
        let mode = layout::mode(options.subdivision);
        let adaptive = options.subdivision == Subdivision::Adaptive;
        for chunk in &batch.chunks {
            let contents = chunk.contents;
            let bounds = bounds_mode(chunk.textures.as_ref());
            self.kernel(Kernel::Count {
                mode,
                bounds,
                contents,
            })?;
            if adaptive {
                for resume in [false, true] {
                    self.kernel(Kernel::CountAdaptiveRetry {
                        bounds,
                        contents,
                        resume,
                    })?;
                }
                self.kernel(Kernel::CountAdaptiveDispatch)?;
            }
            for layout in [self.layout, VertexLayout::Vec4] {
                self.kernel(Kernel::Emit(layout, self.mapping, adaptive, chunk.contents))?;
            }
        }
        Ok(())
    }

    /// Tessellates an uploaded batch and leaves the result on the GPU, in the
    /// tessellator's [`VertexLayout`]: per chunk, uniform writes, one submission and
    /// a 16-byte status read (a second submission only when the output buffers held
    /// were too small).
    pub fn tessellate_batch(
        &self,
        batch: &GpuBatch,
        options: &TessellationOptions,
    ) -> Result<GpuTessellation> {
        self.tessellate_batch_timed(batch, options).map(|(t, _)| t)
    }

    /// [`GpuTessellator::tessellate_batch`], also returning the time per phase.
    pub fn tessellate_batch_timed(
        &self,
        batch: &GpuBatch,
        options: &TessellationOptions,
    ) -> Result<(GpuTessellation, Timings)> {
        self.resident_call(Source::Batch(batch), options)
    }

    /// Tessellates an uploaded batch and reads it back into `out` (reused, its
    /// contents replaced; vertices `[x, y, z, t]`).
    pub fn tessellate_batch_into(
        &self,
        batch: &GpuBatch,
        options: &TessellationOptions,
        out: &mut Tessellation,
    ) -> Result<Timings> {
        self.read_call(Source::Batch(batch), options, out)
    }

    /// Tessellates an uploaded batch and reads it back in the tessellator's
    /// [`VertexLayout`]: [`GpuTessellator::tessellate_vertices_into`] for a
    /// [`GpuBatch`] (what [`GpuTessellator::tessellate_batch`] and
    /// [`GpuTessellator::read_into`] do in two calls).
    pub fn tessellate_batch_vertices_into<V: bytemuck::Pod>(
        &self,
        batch: &GpuBatch,
        options: &TessellationOptions,
        vertices: &mut Vec<V>,
        ranges: &mut Vec<SegmentRange>,
    ) -> Result<Timings> {
        self.read_layout(Source::Batch(batch), options, self.layout, vertices, ranges)
    }

    /// Hands a resident tessellation's buffers back for reuse — what dropping it
    /// does (kept for callers that say so explicitly).
    pub fn recycle(&self, done: GpuTessellation) {
        drop(done);
    }

    /// Drops the pooled output and staging buffers (they are otherwise kept for the
    /// next calls).
    pub fn release_pooled(&self) {
        *self.pool.lock().unwrap_or_else(|e| e.into_inner()) = Pool::default();
    }

    /// Copies a resident tessellation back to the host (ranges made global). Its
    /// layout must be [`VertexLayout::Vec4`]; [`GpuTessellator::read_into`] reads any
    /// (and says when the `u32` ranges cannot index it).
    pub fn read_resident(&self, resident: &GpuTessellation) -> Result<Tessellation> {
        if resident.layout != VertexLayout::Vec4 {
            return Err(Error::InvalidArgument(format!(
                "a Tessellation holds vec4 vertices; this one is {} (use read_into)",
                resident.layout.name()
            )));
        }
        let mut out = Tessellation::default();
        self.read_into(resident, &mut out.vertices, &mut out.segments)?;
        Ok(out)
    }

    /// Copies a resident tessellation back into `vertices` (`V` the size of its
    /// layout's vertex) and `ranges` (made global), both reused, their contents
    /// replaced (on an error both are left empty). Ranges index the vertices with
    /// `u32`: a resident tessellation of more than `u32::MAX` vertices (which its
    /// chunks hold) is an error here; read its chunks' buffers instead.
    pub fn read_into<V: bytemuck::Pod>(
        &self,
        resident: &GpuTessellation,
        vertices: &mut Vec<V>,
        ranges: &mut Vec<SegmentRange>,
    ) -> Result<()> {
        ranges.clear();
        if let Err(e) = self
            .ctx
            .check_device(resident.made(), "the tessellation")
            .and_then(|()| check_vertex_type::<V>(resident.layout))
        {
            vertices.clear();
            return Err(e);
        }
        if u32::try_from(resident.vertex_count).is_err() {
            vertices.clear();
            return Err(index_overflow(resident.vertex_count));
        }
        // The vertices overwrite what `vertices` holds (cut to the total after).
        let mut written = 0;
        for chunk in &resident.chunks {
            let base = chunk.first_vertex as u32;
            let read = self.read_back(
                (&chunk.vertices, &chunk.ranges),
                chunk.vertex_count,
                chunk.segment_count as u32,
                resident.layout,
                &mut |b| written = write_pod_at(vertices, written, b),
                &mut |r| ranges.extend(r.iter().map(|g| range_of(g, base))),
            );
            if let Err(e) = read {
                vertices.clear();
                ranges.clear();
                return Err(e);
            }
        }
        vertices.truncate(written);
        Ok(())
    }

    /// Largest number of vertices of `layout` one chunk's vertex buffer may hold.
    fn vertex_capacity(&self, layout: VertexLayout) -> u64 {
        (self.ctx.max_binding_bytes() / layout.stride())
            .min(self.chunk_vertices)
            .min(u32::MAX as u64)
    }

    /// A read-back call into a [`Tessellation`].
    fn read_call(
        &self,
        source: Source<'_>,
        options: &TessellationOptions,
        out: &mut Tessellation,
    ) -> Result<Timings> {
        self.read_layout(
            source,
            options,
            VertexLayout::Vec4,
            &mut out.vertices,
            &mut out.segments,
        )
    }

    fn read_layout<V: bytemuck::Pod>(
        &self,
        source: Source<'_>,
        options: &TessellationOptions,
        layout: VertexLayout,
        vertices: &mut Vec<V>,
        ranges: &mut Vec<SegmentRange>,
    ) -> Result<Timings> {
        check_vertex_type::<V>(layout)?;
        ranges.clear();
        let call = Call {
            source,
            options,
            index_limit: true,
            resident: false,
            layout,
        };
        let mut timings = Timings::default();
        // The vertices overwrite what `vertices` holds (cut to the total after).
        let mut written = 0;
        let result = self.run(
            &call,
            &mut timings,
            &mut |this, counted, base, emitted, timings| {
                // Host ranges index one Vec with u32 (checked with the total).
                let base32 = base as u32;
                let output = match emitted {
                    Some(o) => o,
                    None => this.emit(&counted, base32, &call, timings)?,
                };
                let start = Instant::now();
                this.read_back(
                    (&output.vertices, &output.ranges),
                    counted.total,
                    counted.params.segment_count,
                    layout,
                    &mut |b| written = write_pod_at(vertices, written, b),
                    &mut |r| ranges.extend(r.iter().map(|g| range_of(g, 0))),
                )?;
                timings.readback += start.elapsed();
                Ok(())
            },
        );
        if let Err(e) = result {
            vertices.clear();
            ranges.clear();
            return Err(e);
        }
        vertices.truncate(written);
        Ok(timings)
    }

    /// A resident call.
    fn resident_call(
        &self,
        source: Source<'_>,
        options: &TessellationOptions,
    ) -> Result<(GpuTessellation, Timings)> {
        let len = match source {
            Source::Host(s) => s.len(),
            Source::Batch(b) => b.len(),
        };
        let mut out = GpuTessellation {
            chunks: Vec::new(),
            vertex_count: 0,
            segment_count: len,
            layout: self.layout,
            pool: Arc::downgrade(&self.pool),
            made: Some(self.ctx.token()),
        };
        let call = Call {
            source,
            options,
            index_limit: false,
            resident: true,
            layout: self.layout,
        };
        let mut timings = Timings::default();
        let mut first_segment = 0usize;
        self.run(
            &call,
            &mut timings,
            &mut |this, counted, base, emitted, timings| {
                let output = match emitted {
                    Some(o) => o,
                    None => this.emit(&counted, 0, &call, timings)?,
                };
                let n = counted.params.segment_count as usize;
                out.chunks.push(GpuChunk {
                    vertices: output.vertices,
                    ranges: output.ranges,
                    first_segment,
                    segment_count: n,
                    first_vertex: base,
                    vertex_count: counted.total,
                });
                first_segment += n;
                out.vertex_count += counted.total as u64;
                Ok(())
            },
        )?;
        Ok((out, timings))
    }

    /// The most segments of one chunk: the configured size, within one binding of
    /// the largest per-segment array (adaptive mode's levels and placements, less
    /// the placements' padding to a whole texel) and within one texture of
    /// headers and of placements.
    fn max_chunk_segments(&self) -> usize {
        let texels = textures::max_texels(self.ctx.device())
            / textures::SEGMENT_TEXELS.max(textures::PLACEMENT_TEXELS);
        self.chunk_segments
            .min(self.segments_per_binding().min(texels) as usize)
            .max(1)
    }

    /// The most control points of one chunk: one binding of them, and one input
    /// texture.
    fn max_chunk_points(&self) -> usize {
        (self.ctx.max_binding_bytes() / textures::TEXEL_BYTES)
            .min(textures::max_texels(self.ctx.device())) as usize
    }

    /// The store-only ceiling for the emit pass: counts the batch as
    /// [`GpuTessellator::tessellate`] does, then, per chunk, runs a kernel that only
    /// stores the same vertex bytes in the tessellator's [`VertexLayout`] (one
    /// invocation per segment, into the pooled vertex buffer the emit pass uses).
    /// Returns the summed kernel wall time. For the benches.
    pub fn fill_ceiling(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<Duration> {
        let layout = self.layout;
        let fill = self.kernel(Kernel::Fill(layout))?;
        let call = Call {
            source: Source::Host(&segments),
            options,
            index_limit: false,
            resident: false,
            layout,
        };
        let mut timings = Timings::default();
        let mut kernel = Duration::ZERO;
        self.run(&call, &mut timings, &mut |this, counted, _, _, _| {
            let t0 = Instant::now();
            let submission = this.ctx.scoped(|| {
                let params = GpuParams {
                    vertex_capacity: counted.total,
                    ..counted.params
                };
                this.ctx
                    .queue()
                    .write_buffer(&counted.emit_params, 0, bytemuck::bytes_of(&params));
                let mut pool = this.pool.lock().unwrap_or_else(|e| e.into_inner());
                let vertices = this.pooled(
                    &mut pool.vertices,
                    "vertices",
                    counted.total as u64 * layout.stride(),
                    this.readback_usages() | wgpu::BufferUsages::VERTEX,
                );
                drop(pool);
                this.submit_pass(
                    &fill,
                    &[(0, &counted.emit_params), (6, &vertices)],
                    &[
                        (3, counted.per_segment.counts.view()),
                        (5, counted.per_segment.offsets.view()),
                    ],
                    counted.params.segment_count as u64,
                )
            })?;
            this.ctx.wait(submission, "filling vertices")?;
            kernel += t0.elapsed();
            Ok(())
        })?;
        Ok(kernel)
    }
}

/// A range read back, `base` added to its first vertex.
fn range_of(g: &GpuRange, base: u32) -> SegmentRange {
    SegmentRange {
        first: g.first + base,
        count: g.count,
        level: g.level,
    }
}

/// `V` must be the size of a `layout` vertex.
pub(crate) fn check_vertex_type<V>(layout: VertexLayout) -> Result<()> {
    if std::mem::size_of::<V>() as u64 != layout.stride() {
        return Err(Error::InvalidArgument(format!(
            "a {} vertex is {} bytes; the vertex type given is {}",
            layout.name(),
            layout.stride(),
            std::mem::size_of::<V>()
        )));
    }
    Ok(())
}

/// The error for packing `range` of a host batch, which failed with `e`: the
/// first failing segment in batch order, as on the CPU (one before the invalid one
/// may fail the count).
fn first_error(
    segments: &dyn PackSource,
    e: Error,
    options: &TessellationOptions,
    range: Range<usize>,
) -> Error {
    let invalid = match e {
        Error::Segment { segment, .. } => segment,
        _ => range.end,
    };
    for i in range.start..invalid {
        if let Err(e) = segments
            .segment(i)
            .and_then(|s| prepare_and_count(i, &s, options))
        {
            return e;
        }
    }
    e
}

/// The error for a host batch over its vertex budget; the largest segments from
/// the CPU mirror of the count.
fn over_budget(segments: &dyn PackSource, options: &TessellationOptions, vertices: u64) -> Error {
    Error::VertexBudget {
        vertices,
        max_vertices: options.max_vertices,
        largest: largest((0..segments.len()).filter_map(|i| {
            segments
                .prepare(i)
                .ok()
                .and_then(|p| budget::count(&p, options).ok())
                .map(|(_, c)| (i, c))
        })),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bezier;

    /// After `prepare_pipelines`, a batch's calls build no pipeline of their own:
    /// every mode, a batch of cubics alone and a mixed one, uploaded (first and
    /// later counts) and in the caller's buffers, each layout.
    #[test]
    fn prepared_pipelines_are_all_that_a_batch_uses() {
        let ctx = match GpuContext::from_env() {
            Ok(ctx) => ctx,
            Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
                panic!("CI=true but no GPU adapter works: {e}")
            }
            Err(e) => {
                eprintln!("skipping: {e}");
                return;
            }
        };
        let cubic = |x: f64| -> Segment {
            Bezier::from_2d(&[[x, 0.0], [x + 3.0, 9.0], [x + 6.0, -9.0], [x + 9.0, 0.0]])
                .unwrap()
                .into()
        };
        let cubics: Vec<Segment> = (0..40).map(|i| cubic(i as f64)).collect();
        let mut mixed = cubics.clone();
        mixed.push(Bezier::from_2d(&[[0.0, 0.0], [5.0, 5.0]]).unwrap().into());
        mixed.push(
            Bezier::from_2d(&[[0.0, 0.0], [5.0, 9.0], [9.0, 0.0]])
                .unwrap()
                .into(),
        );
        for subdivision in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive] {
            let options = TessellationOptions::new(0.05)
                .unwrap()
                .with_subdivision(subdivision);
            for layout in [VertexLayout::Vec4, VertexLayout::Vec2] {
                for (name, segments) in [("cubics", &cubics), ("mixed", &mixed)] {
                    let tess = GpuTessellator::new(ctx.clone())
                        .unwrap()
                        .with_layout(layout);
                    let uploaded = tess.upload(segments).unwrap();
                    let mut packed = layout::Packed::default();
                    layout::pack(segments, 0, &mut packed).unwrap();
                    let theirs = GpuBatch::from_buffers(
                        buffer(&ctx, bytemuck::cast_slice(&packed.segments)),
                        buffer(&ctx, bytemuck::cast_slice(&packed.points)),
                        segments.len(),
                    )
                    .unwrap();
                    for batch in [&uploaded, &theirs] {
                        tess.prepare_pipelines(batch, &options).unwrap();
                        let built = tess.kernels.lock().unwrap().len();
                        for _ in 0..2 {
                            drop(tess.tessellate_batch(batch, &options).unwrap());
                            let mut out = Tessellation::default();
                            tess.tessellate_batch_into(batch, &options, &mut out)
                                .unwrap();
                        }
                        assert_eq!(
                            tess.kernels.lock().unwrap().len(),
                            built,
                            "{subdivision:?} {layout:?} {name}"
                        );
                    }
                }
            }
        }
    }

    /// A storage buffer holding `bytes`.
    fn buffer(ctx: &GpuContext, bytes: &[u8]) -> wgpu::Buffer {
        use wgpu::util::DeviceExt;
        ctx.device()
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("test input"),
                contents: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            })
    }
}
