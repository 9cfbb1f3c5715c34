//! The GPU tessellator: count, scan and emit passes in WGSL compute shaders
//! (`shaders/`), batches chunked to the device's binding and dispatch limits.

mod context;
pub mod layout;
pub mod plan;

pub use context::{DEFAULT_TIMEOUT, GpuContext, list_adapters};

use std::sync::Mutex;

use bytemuck::Zeroable;
use std::time::{Duration, Instant};

use self::layout::{GpuParams, GpuRange, GpuStatus, Packed, ScanParams};
use self::plan::{SATURATE, SCAN_BLOCK, scan_level_sizes};
use crate::error::{Error, Result};
use crate::tessellate::budget::{self, CountFailure};
use crate::tessellate::cpu::{count_error, index_overflow, over_budget, prepare_and_count};
use crate::tessellate::{Segment, SegmentRange, Tessellation, TessellationOptions};

/// WGSL sources, each pass with the shared snippet prepended.
pub mod shaders {
    /// Types shared by every pass.
    pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");
    /// Count pass.
    pub const COUNT: &str = concat!(
        include_str!("../../../shaders/common.wgsl"),
        include_str!("../../../shaders/count.wgsl")
    );
    /// Scan pass.
    pub const SCAN: &str = include_str!("../../../shaders/scan.wgsl");
    /// Emit pass.
    pub const EMIT: &str = concat!(
        include_str!("../../../shaders/common.wgsl"),
        include_str!("../../../shaders/emit.wgsl")
    );
    /// The write-only ceiling kernel (benches).
    pub const FILL: &str = concat!(
        include_str!("../../../shaders/common.wgsl"),
        include_str!("../../../shaders/fill.wgsl")
    );
    /// Every shader with its name.
    pub const ALL: [(&str, &str); 4] = [
        ("count", COUNT),
        ("scan", SCAN),
        ("emit", EMIT),
        ("fill", FILL),
    ];
}

/// How the emit pass maps invocations to vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
/// The most vertices one invocation of the looping emit mappings writes (lavapipe
/// ends an invocation's loops after 65535 iterations, all loops together).
const LOOP_VERTICES: u32 = 32768;
const MAX_GROUPS: u32 = 65535;

/// Time spent per phase, summed over chunks (wall clock on the host, each phase
/// waited for).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Packing the segments for the GPU (f64 to f32, relative to the centre of each
    /// segment's control-point box), on the host.
    pub upload: Duration,
    /// Writing the packed segments to the GPU, the count and scan passes, and the
    /// read-back of the totals.
    pub count_scan: Duration,
    /// Emit pass.
    pub emit: Duration,
    /// Copying results to the host.
    pub readback: Duration,
}

/// One chunk of a GPU-resident tessellation.
#[derive(Debug)]
pub struct GpuChunk {
    /// `vec4<f32>` vertices `(x, y, z, t)`; usages `VERTEX | STORAGE | COPY_SRC`.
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
#[derive(Debug, Default)]
pub struct GpuTessellation {
    /// The chunks, in batch order (one for any batch within the device's limits).
    pub chunks: Vec<GpuChunk>,
    /// Total vertices.
    pub vertex_count: u64,
    /// Total segments.
    pub segment_count: usize,
}

/// The buffers of one counted chunk, or of a window of one (`params.segment_start`,
/// `params.vertex_start`).
#[derive(Clone)]
struct Counted {
    segments: wgpu::Buffer,
    points: wgpu::Buffer,
    counts: wgpu::Buffer,
    levels: wgpu::Buffer,
    offsets: wgpu::Buffer,
    emit_params: wgpu::Buffer,
    params: GpuParams,
    total: u32,
    /// The largest vertex count of one segment in the chunk.
    max_count: u32,
}

/// The GPU tessellator: pipelines built once on a [`GpuContext`], reused for every batch.
#[derive(Debug)]
pub struct GpuTessellator {
    ctx: GpuContext,
    count: wgpu::ComputePipeline,
    scan_blocks: wgpu::ComputePipeline,
    add_block_offsets: wgpu::ComputePipeline,
    emit_per_segment: wgpu::ComputePipeline,
    emit_grouped: wgpu::ComputePipeline,
    emit_per_vertex: wgpu::ComputePipeline,
    fill: wgpu::ComputePipeline,
    mapping: EmitMapping,
    chunk_segments: usize,
    chunk_vertices: u64,
    /// Count/scan buffers reused from chunk to chunk and call to call; held for a
    /// whole call, so concurrent calls on one tessellator take turns.
    workspace: Mutex<Option<Workspace>>,
    /// Output and staging buffers of the read-back path, reused likewise.
    pool: Mutex<Pool>,
}

/// The count and scan buffers for up to `segments` segments and `points` points.
#[derive(Debug)]
struct Workspace {
    segment_capacity: u64,
    point_capacity: u64,
    params: wgpu::Buffer,
    emit_params: wgpu::Buffer,
    segments: wgpu::Buffer,
    points: wgpu::Buffer,
    counts: wgpu::Buffer,
    levels: wgpu::Buffer,
    offsets: wgpu::Buffer,
    status: wgpu::Buffer,
    status_staging: wgpu::Buffer,
    /// Per scan level above the first: its uniform and its block sums.
    scan_levels: Vec<(wgpu::Buffer, wgpu::Buffer)>,
    /// The uniform of the first scan level.
    scan_params: wgpu::Buffer,
}

/// The read-back path's output and staging buffers, kept from call to call and
/// regrown when too small.
#[derive(Debug, Default)]
struct Pool {
    vertices: Option<wgpu::Buffer>,
    ranges: Option<wgpu::Buffer>,
    staging: Option<wgpu::Buffer>,
    /// Resident chunks handed back by [`GpuTessellator::recycle`]: (vertices, ranges).
    recycled: Vec<(wgpu::Buffer, wgpu::Buffer)>,
}

/// How many recycled resident chunks are kept at most.
const RECYCLED_CHUNKS: usize = 8;

impl GpuTessellator {
    /// Opens a device from the environment ([`GpuContext::from_env`]) and builds the pipelines.
    pub fn from_env() -> Result<Self> {
        Self::new(GpuContext::from_env()?)
    }

    /// Builds the pipelines on `ctx` (use [`GpuContext::from_device`] for your own device).
    pub fn new(ctx: GpuContext) -> Result<Self> {
        let device = ctx.device().clone();
        let pipelines = ctx.scoped(|| {
            let module = |label: &str, source: &str| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                })
            };
            let pipeline = |module: &wgpu::ShaderModule, entry: &str| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: None,
                    module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
            let count = module("count", shaders::COUNT);
            let scan = module("scan", shaders::SCAN);
            let emit = module("emit", shaders::EMIT);
            let fill = module("fill", shaders::FILL);
            [
                pipeline(&count, "count"),
                pipeline(&scan, "scan_blocks"),
                pipeline(&scan, "add_block_offsets"),
                pipeline(&emit, "emit_per_segment"),
                pipeline(&emit, "emit_grouped"),
                pipeline(&emit, "emit_per_vertex"),
                pipeline(&fill, "fill"),
            ]
        })?;
        let [
            count,
            scan_blocks,
            add_block_offsets,
            emit_per_segment,
            emit_grouped,
            emit_per_vertex,
            fill,
        ] = pipelines;
        Ok(GpuTessellator {
            ctx,
            count,
            scan_blocks,
            add_block_offsets,
            emit_per_segment,
            emit_grouped,
            emit_per_vertex,
            fill,
            mapping: EmitMapping::default(),
            chunk_segments: DEFAULT_CHUNK_SEGMENTS,
            chunk_vertices: u64::MAX,
            workspace: Mutex::new(None),
            pool: Mutex::new(Pool::default()),
        })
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

    /// The same tessellator with at most `segments` segments per chunk (≥ 1);
    /// chunks are also bounded by the device's binding size.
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
        self.tessellate_timed(segments, options).map(|(t, _)| t)
    }

    /// [`GpuTessellator::tessellate`], also returning the time per phase.
    pub fn tessellate_timed(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<(Tessellation, Timings)> {
        let mut out = Tessellation {
            vertices: Vec::new(),
            segments: Vec::with_capacity(segments.len()),
        };
        let mut timings = Timings::default();
        self.run(
            segments,
            options,
            true,
            &mut timings,
            &mut |this, counted, base, timings| {
                // Host ranges index one Vec with u32.
                let end = base + counted.total as u64;
                let base32 = u32::try_from(end)
                    .map(|_| base as u32)
                    .map_err(|_| index_overflow(end))?;
                let (vertices, ranges) = this.emit(&counted, base32, false, timings)?;
                let start = Instant::now();
                this.read_back(
                    &vertices,
                    &ranges,
                    counted.total,
                    counted.params.segment_count,
                    &mut out,
                )?;
                timings.readback += start.elapsed();
                Ok(())
            },
        )?;
        Ok((out, timings))
    }

    /// Tessellates a batch and leaves the result on the GPU.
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
        let mut out = GpuTessellation {
            segment_count: segments.len(),
            ..Default::default()
        };
        let mut timings = Timings::default();
        let mut first_segment = 0usize;
        self.run(
            segments,
            options,
            false,
            &mut timings,
            &mut |this, counted, base, timings| {
                let (vertices, ranges) = this.emit(&counted, 0, true, timings)?;
                let n = counted.params.segment_count as usize;
                out.chunks.push(GpuChunk {
                    vertices,
                    ranges,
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

    /// Hands a resident tessellation's buffers back for reuse: the next resident
    /// calls write into them (when large enough) instead of allocating, which saves
    /// the allocation and the zero-fill wgpu gives every new buffer — for a renderer
    /// that re-tessellates every frame. At most 8 chunks are kept; the rest are
    /// dropped.
    pub fn recycle(&self, done: GpuTessellation) {
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        for chunk in done.chunks {
            if pool.recycled.len() < RECYCLED_CHUNKS {
                pool.recycled.push((chunk.vertices, chunk.ranges));
            }
        }
    }

    /// Copies a resident tessellation back to the host (ranges made global).
    pub fn read_resident(&self, resident: &GpuTessellation) -> Result<Tessellation> {
        let mut out = Tessellation::default();
        for chunk in &resident.chunks {
            let start = out.segments.len();
            self.read_back(
                &chunk.vertices,
                &chunk.ranges,
                chunk.vertex_count,
                chunk.segment_count as u32,
                &mut out,
            )?;
            for r in &mut out.segments[start..] {
                r.first += chunk.first_vertex as u32;
            }
        }
        Ok(out)
    }

    /// Largest number of vertices one chunk's vertex buffer may hold.
    fn vertex_capacity(&self) -> u64 {
        (self.ctx.max_binding_bytes() / 16).min(self.chunk_vertices)
    }

    /// Splits the batch into chunks, counts each, and hands it to `sink` with the
    /// index of its first vertex in the whole output.
    fn run(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
        index_limit: bool,
        timings: &mut Timings,
        sink: &mut dyn FnMut(&Self, Counted, u64, &mut Timings) -> Result<()>,
    ) -> Result<()> {
        options.validate()?;
        self.ctx.check_health()?;
        let mut workspace = self.workspace.lock().unwrap_or_else(|e| e.into_inner());
        let max_points = (self.ctx.max_binding_bytes() / 16) as usize;
        let chunks = plan::plan_chunks(
            segments.len(),
            |i| layout::packed_points(&segments[i]),
            self.chunk_segments,
            max_points,
        );
        let mut packed = Packed::default();
        // The batch's total (against the vertex budget, and a u32 index where it is
        // read back into one Vec) is known only once every chunk is counted: with
        // several chunks, count them all before any is emitted.
        let precounted = chunks.len() > 1;
        if precounted {
            let total = self.count_total(
                segments,
                &chunks,
                options,
                &mut workspace,
                &mut packed,
                timings,
            )?;
            check_total(segments, options, total, index_limit)?;
        }
        let mut base = 0u64;
        for range in chunks {
            let chunk = Chunk {
                segments,
                start: range.start,
                end: range.end,
                options,
                index_limit,
                unchecked: !precounted,
            };
            base = self.run_chunk(&chunk, base, &mut workspace, &mut packed, timings, sink)?;
        }
        Ok(())
    }

    /// The vertex total of `chunks` of the batch, counted (and split where the scan
    /// saturates) but not emitted.
    fn count_total(
        &self,
        segments: &[Segment],
        chunks: &[std::ops::Range<usize>],
        options: &TessellationOptions,
        workspace: &mut Option<Workspace>,
        packed: &mut Packed,
        timings: &mut Timings,
    ) -> Result<u64> {
        let mut total = 0u64;
        let mut pending: Vec<std::ops::Range<usize>> = chunks.iter().rev().cloned().collect();
        while let Some(range) = pending.pop() {
            self.pack_checked(segments, range.clone(), options, packed)?;
            let (counted, failed) = self.count_and_scan(packed, options, workspace, timings)?;
            if let Some((first, too_fine)) = failed {
                return Err(self.refusal(
                    segments,
                    range.start + first as usize,
                    too_fine,
                    options,
                ));
            }
            if counted.total >= SATURATE {
                if range.len() == 1 {
                    return Err(self.too_many_vertices(range.start, counted.total as u64));
                }
                let mid = range.start + range.len() / 2;
                pending.push(mid..range.end);
                pending.push(range.start..mid);
            } else {
                total += counted.total as u64;
            }
        }
        Ok(total)
    }

    /// Packs `range` of the batch; on an invalid segment, the first failing segment
    /// in batch order, as on the CPU (one before the invalid one may fail the count).
    fn pack_checked(
        &self,
        segments: &[Segment],
        range: std::ops::Range<usize>,
        options: &TessellationOptions,
        packed: &mut Packed,
    ) -> Result<()> {
        if let Err(e) = layout::pack(&segments[range.clone()], range.start, packed) {
            let invalid = match e {
                Error::Segment { segment, .. } => segment,
                _ => range.end,
            };
            for (i, s) in segments.iter().enumerate().take(invalid).skip(range.start) {
                prepare_and_count(i, s, options)?;
            }
            return Err(e);
        }
        Ok(())
    }

    /// The error for segment `index`, which the GPU's count refused: the CPU mirror
    /// of the count gives the figures. At a tie (the mirror, in f64, accepts what the
    /// GPU's f32 refused by a rounding), the GPU's reason stands with the mirror's
    /// figures.
    fn refusal(
        &self,
        segments: &[Segment],
        index: usize,
        too_fine: bool,
        options: &TessellationOptions,
    ) -> Error {
        match prepare_and_count(index, &segments[index], options) {
            Err(e) => e,
            Ok((p, level, _)) => {
                let failure = if too_fine {
                    CountFailure::TooFine {
                        finest: budget::bound(&p, options.subdivision).error,
                    }
                } else {
                    CountFailure::Exceeded {
                        needed: level.max(options.max_level + 1),
                    }
                };
                count_error(index, failure, options)
            }
        }
    }

    /// Packs and counts `chunk` and hands it to `sink` whole, or in windows of whole
    /// segments when its vertices do not fit one buffer (halving it only if the scan
    /// saturated); returns the vertex index after it.
    fn run_chunk(
        &self,
        chunk: &Chunk,
        base: u64,
        workspace: &mut Option<Workspace>,
        packed: &mut Packed,
        timings: &mut Timings,
        sink: &mut dyn FnMut(&Self, Counted, u64, &mut Timings) -> Result<()>,
    ) -> Result<u64> {
        let Chunk {
            segments,
            start,
            end,
            options,
            index_limit,
            unchecked,
        } = *chunk;
        let t0 = Instant::now();
        self.pack_checked(segments, start..end, options, packed)?;
        timings.upload += t0.elapsed();
        let (counted, failed) = self.count_and_scan(packed, options, workspace, timings)?;
        if let Some((first, too_fine)) = failed {
            return Err(self.refusal(segments, start + first as usize, too_fine, options));
        }
        let total = counted.total as u64;
        let capacity = self.vertex_capacity();
        if counted.total >= SATURATE {
            // The scan saturated, so the offsets are not usable: halve the chunk —
            // after counting the rest of the batch, where it is read back into one
            // Vec and may not fit a u32 index.
            if end - start == 1 {
                return Err(self.too_many_vertices(start, total));
            }
            if unchecked {
                let rest = self.count_total(
                    segments,
                    std::slice::from_ref(&(start..segments.len())),
                    options,
                    workspace,
                    packed,
                    timings,
                )?;
                check_total(segments, options, base + rest, index_limit)?;
            }
            let mid = start + (end - start) / 2;
            let left = Chunk {
                end: mid,
                unchecked: false,
                ..*chunk
            };
            let right = Chunk {
                start: mid,
                unchecked: false,
                ..*chunk
            };
            let base = self.run_chunk(&left, base, workspace, packed, timings, sink)?;
            return self.run_chunk(&right, base, workspace, packed, timings, sink);
        }
        if unchecked {
            check_total(segments, options, base + total, index_limit)?;
        }
        if total <= capacity {
            sink(self, counted, base, timings)?;
            return Ok(base + total);
        }
        // More vertices than one buffer holds: emit in windows of whole segments,
        // cut where the scanned offsets cross the capacity (no second count); a
        // segment larger than a buffer is an error before anything is emitted.
        let offsets = self.read_offsets(&counted)?;
        let windows = plan::plan_windows(&offsets, total, capacity)
            .map_err(|(s, vertices)| self.too_many_vertices(start + s, vertices))?;
        let mut base = base;
        for w in windows {
            let window = Counted {
                params: GpuParams {
                    segment_count: w.segments.len() as u32,
                    segment_start: w.segments.start as u32,
                    vertex_start: w.first_vertex as u32,
                    ..counted.params
                },
                total: w.vertices as u32,
                ..counted.clone()
            };
            sink(self, window, base, timings)?;
            base += w.vertices;
        }
        Ok(base)
    }

    fn too_many_vertices(&self, segment: usize, vertices: u64) -> Error {
        Error::LimitExceeded(format!(
            "segment {segment} needs {vertices} vertices, more than one GPU buffer holds ({})",
            self.vertex_capacity()
        ))
    }

    /// Runs the scan passes alone on `counts` (synthetic vertex counts, for tests:
    /// the saturation paths need totals no real batch reaches cheaply) and reads back
    /// the exclusive offsets and the total, to compare with [`plan::scan_mirror`].
    #[doc(hidden)]
    pub fn scan_counts(&self, counts: &[u32]) -> Result<(Vec<u32>, u32)> {
        let n = counts.len() as u64;
        let sizes = scan_level_sizes(n);
        let scans = sizes.len() - 1;
        let (staging, submission) = self.ctx.scoped(|| {
            let queue = self.ctx.queue();
            let values: Vec<wgpu::Buffer> = sizes
                .iter()
                .map(|size| {
                    self.storage(
                        "scan values",
                        size * 4,
                        wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
                    )
                })
                .collect();
            queue.write_buffer(&values[0], 0, bytemuck::cast_slice(counts));
            let uniforms: Vec<wgpu::Buffer> = sizes[..scans]
                .iter()
                .map(|&size| {
                    let u = self.uniform("scan params", std::mem::size_of::<ScanParams>() as u64);
                    let p = ScanParams {
                        n: size as u32,
                        ..ScanParams::zeroed()
                    };
                    queue.write_buffer(&u, 0, bytemuck::bytes_of(&p));
                    u
                })
                .collect();
            let mut encoder = self
                .ctx
                .device()
                .create_command_encoder(&Default::default());
            self.encode_scan(
                &mut encoder,
                &sizes,
                &uniforms.iter().collect::<Vec<_>>(),
                &values.iter().collect::<Vec<_>>(),
            );
            let bytes = (n * 4).max(4);
            let staging = self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("scan staging"),
                size: (bytes + 4).next_multiple_of(16),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            if n > 0 {
                encoder.copy_buffer_to_buffer(&values[0], 0, &staging, 0, n * 4);
            }
            encoder.copy_buffer_to_buffer(&values[scans], 0, &staging, bytes, 4);
            (staging, queue.submit([encoder.finish()]))
        })?;
        let bytes = (n * 4).max(4);
        self.ctx.read_mapped(&staging, bytes + 4, submission, |b| {
            let words: &[u32] = bytemuck::cast_slice(b);
            (words[..n as usize].to_vec(), words[words.len() - 1])
        })
    }

    /// Encodes the scan of `values[0]` (sizes from [`scan_level_sizes`]; one
    /// uniform per level but the top, one values buffer per level): block scans up
    /// the levels, block offsets added back down.
    fn encode_scan(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        sizes: &[u64],
        uniforms: &[&wgpu::Buffer],
        values: &[&wgpu::Buffer],
    ) {
        let scans = sizes.len() - 1;
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&self.scan_blocks);
        for k in 0..scans {
            let group = self.bind(&self.scan_blocks, &[uniforms[k], values[k], values[k + 1]]);
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups(sizes[k].div_ceil(SCAN_BLOCK) as u32, 1, 1);
        }
        pass.set_pipeline(&self.add_block_offsets);
        for k in (0..scans.saturating_sub(1)).rev() {
            let group = self.bind(
                &self.add_block_offsets,
                &[uniforms[k], values[k], values[k + 1]],
            );
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups(sizes[k].div_ceil(SCAN_BLOCK) as u32, 1, 1);
        }
    }

    /// The scanned offsets of a counted chunk, read back.
    fn read_offsets(&self, counted: &Counted) -> Result<Vec<u32>> {
        let n = counted.params.segment_count as u64;
        let (staging, submission) = self.ctx.scoped(|| {
            let staging = self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("offsets staging"),
                size: (n * 4).max(16),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut encoder = self
                .ctx
                .device()
                .create_command_encoder(&Default::default());
            encoder.copy_buffer_to_buffer(&counted.offsets, 0, &staging, 0, n * 4);
            (staging, self.ctx.queue().submit([encoder.finish()]))
        })?;
        self.ctx.read_mapped(&staging, n * 4, submission, |bytes| {
            bytemuck::cast_slice::<u8, u32>(bytes).to_vec()
        })
    }

    fn storage(&self, label: &str, bytes: u64, extra: wgpu::BufferUsages) -> wgpu::Buffer {
        self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            // Zero-sized bindings are invalid; 16 bytes keeps every array non-empty.
            size: bytes.max(16),
            usage: wgpu::BufferUsages::STORAGE | extra,
            mapped_at_creation: false,
        })
    }

    fn uniform(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The buffer in `slot` if it holds `bytes` and has `usage`, else a new one of at least
    /// `bytes` (grown by half again, so that slowly growing batches do not
    /// reallocate every time).
    fn pooled(
        &self,
        slot: &mut Option<wgpu::Buffer>,
        label: &str,
        bytes: u64,
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        let bytes = bytes.max(16);
        if let Some(b) = slot
            .as_ref()
            .filter(|b| b.size() >= bytes && b.usage().contains(usage))
        {
            return b.clone();
        }
        let limit = self.ctx.max_binding_bytes().max(bytes);
        let size = (bytes + bytes / 2).min(limit).next_multiple_of(16);
        let b = self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        });
        *slot = Some(b.clone());
        b
    }

    fn bind(&self, pipeline: &wgpu::ComputePipeline, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.ctx
            .device()
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            })
    }

    /// Binds `buffers` to `pipeline` (bindings 0, 1, …), dispatches `invocations`
    /// 64-wide invocations in one pass and submits it.
    fn submit_pass(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
        invocations: u64,
    ) -> wgpu::SubmissionIndex {
        let group = self.bind(pipeline, buffers);
        let mut encoder = self
            .ctx
            .device()
            .create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &group, &[]);
            dispatch_linear(&mut pass, invocations);
        }
        self.ctx.queue().submit([encoder.finish()])
    }

    /// A workspace for `segments` segments and `points` points, both grown by half
    /// again over the request but never past one binding (chunks are cut to fit).
    fn new_workspace(&self, segments: u64, points: u64) -> Workspace {
        let max = self.ctx.max_binding_bytes();
        let segment_bytes = std::mem::size_of::<layout::GpuSegment>() as u64;
        let segments = (segments + segments / 2)
            .min(max / segment_bytes)
            .max(segments);
        let points = (points + points / 2).min(max / 16).max(points);
        let usage = wgpu::BufferUsages::COPY_DST;
        let scan_levels = scan_level_sizes(segments)[1..]
            .iter()
            .map(|size| {
                (
                    self.uniform("scan params", std::mem::size_of::<ScanParams>() as u64),
                    self.storage("block sums", size * 4, wgpu::BufferUsages::COPY_SRC),
                )
            })
            .collect();
        Workspace {
            segment_capacity: segments,
            point_capacity: points,
            params: self.uniform("params", std::mem::size_of::<GpuParams>() as u64),
            emit_params: self.uniform("emit params", std::mem::size_of::<GpuParams>() as u64),
            segments: self.storage("segments", segments * segment_bytes, usage),
            points: self.storage("points", points * 16, usage),
            counts: self.storage("counts", segments * 4, wgpu::BufferUsages::COPY_SRC),
            levels: self.storage("levels", segments * 4, wgpu::BufferUsages::empty()),
            offsets: self.storage(
                "offsets",
                segments * 4,
                usage | wgpu::BufferUsages::COPY_SRC,
            ),
            status: self.storage(
                "status",
                16,
                wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            ),
            status_staging: self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("status staging"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            scan_levels,
            scan_params: self.uniform("scan params", std::mem::size_of::<ScanParams>() as u64),
        }
    }

    /// Count and scan one packed chunk; returns the buffers and the total, and the
    /// index (within the chunk) of the first segment the count refused, with
    /// whether it was for a tolerance too fine for f32 (else: over `max_level`).
    fn count_and_scan(
        &self,
        packed: &Packed,
        options: &TessellationOptions,
        workspace: &mut Option<Workspace>,
        timings: &mut Timings,
    ) -> Result<(Counted, Option<(u32, bool)>)> {
        let device = self.ctx.device();
        let queue = self.ctx.queue();
        let n = packed.segments.len() as u64;
        let points = packed.points.len() as u64;
        let t0 = Instant::now();
        let (counted, staging, submission) = self.ctx.scoped(|| {
            let fits = workspace
                .as_ref()
                .is_some_and(|w| w.segment_capacity >= n && w.point_capacity >= points);
            if !fits {
                *workspace = Some(self.new_workspace(n, points));
            }
            let Some(ws) = workspace.as_ref() else {
                unreachable!("workspace was just created");
            };
            let params = layout::params(options, n as u32, 0);
            queue.write_buffer(&ws.params, 0, bytemuck::bytes_of(&params));
            queue.write_buffer(&ws.segments, 0, bytemuck::cast_slice(&packed.segments));
            queue.write_buffer(&ws.points, 0, bytemuck::cast_slice(&packed.points));
            let status = GpuStatus {
                total: 0,
                first_exceeding: u32::MAX,
                first_too_fine: u32::MAX,
                max_count: 0,
            };
            queue.write_buffer(&ws.status, 0, bytemuck::bytes_of(&status));

            let sizes = scan_level_sizes(n);
            let scans = sizes.len() - 1;
            let mut values = vec![&ws.offsets];
            let mut uniforms = vec![&ws.scan_params];
            for (u, sums) in &ws.scan_levels[..scans] {
                values.push(sums);
                uniforms.push(u);
            }
            for (k, u) in uniforms.iter().enumerate().take(scans) {
                let p = ScanParams {
                    n: sizes[k] as u32,
                    ..ScanParams::zeroed()
                };
                queue.write_buffer(u, 0, bytemuck::bytes_of(&p));
            }

            let mut encoder = device.create_command_encoder(&Default::default());
            {
                let group = self.bind(
                    &self.count,
                    &[
                        &ws.params,
                        &ws.segments,
                        &ws.points,
                        &ws.counts,
                        &ws.levels,
                        &ws.status,
                    ],
                );
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.count);
                pass.set_bind_group(0, &group, &[]);
                dispatch_linear(&mut pass, n);
            }
            encoder.copy_buffer_to_buffer(&ws.counts, 0, &ws.offsets, 0, n.max(1) * 4);
            self.encode_scan(&mut encoder, &sizes, &uniforms, &values);
            // The top level's single block sum is the total.
            encoder.copy_buffer_to_buffer(values[scans], 0, &ws.status, 0, 4);
            encoder.copy_buffer_to_buffer(&ws.status, 0, &ws.status_staging, 0, 16);
            let submission = queue.submit([encoder.finish()]);
            (
                Counted {
                    segments: ws.segments.clone(),
                    points: ws.points.clone(),
                    counts: ws.counts.clone(),
                    levels: ws.levels.clone(),
                    offsets: ws.offsets.clone(),
                    emit_params: ws.emit_params.clone(),
                    params,
                    total: 0,
                    max_count: 0,
                },
                ws.status_staging.clone(),
                submission,
            )
        })?;
        let status: GpuStatus =
            self.ctx
                .read_mapped(&staging, 16, submission, bytemuck::pod_read_unaligned)?;
        timings.count_scan += t0.elapsed();
        let first = status.first_exceeding.min(status.first_too_fine);
        let failed = (first != u32::MAX).then_some((first, status.first_too_fine == first));
        Ok((
            Counted {
                total: status.total,
                max_count: status.max_count,
                ..counted
            },
            failed,
        ))
    }

    /// Emit pass of a counted chunk. `resident` output goes to new buffers (the
    /// caller keeps them); otherwise to pooled ones that the read-back copies from.
    fn emit(
        &self,
        counted: &Counted,
        vertex_base: u32,
        resident: bool,
        timings: &mut Timings,
    ) -> Result<(wgpu::Buffer, wgpu::Buffer)> {
        let n = counted.params.segment_count as u64;
        let t0 = Instant::now();
        let (vertices, ranges, submission) = self.ctx.scoped(|| {
            let params = GpuParams {
                vertex_base,
                vertex_total: counted.total,
                ..counted.params
            };
            self.ctx
                .queue()
                .write_buffer(&counted.emit_params, 0, bytemuck::bytes_of(&params));
            let vertex_bytes = counted.total as u64 * 16;
            let range_bytes = n * std::mem::size_of::<GpuRange>() as u64;
            let vertex_usage = wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_SRC;
            let (vertices, ranges) = if resident {
                let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
                let fits = pool
                    .recycled
                    .iter()
                    .position(|(v, r)| v.size() >= vertex_bytes && r.size() >= range_bytes);
                match fits {
                    Some(k) => pool.recycled.swap_remove(k),
                    None => (
                        self.storage("vertices", vertex_bytes, vertex_usage),
                        self.storage("ranges", range_bytes, wgpu::BufferUsages::COPY_SRC),
                    ),
                }
            } else {
                let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
                let mappable = if self.ctx.maps_primary_buffers() {
                    wgpu::BufferUsages::MAP_READ
                } else {
                    wgpu::BufferUsages::empty()
                };
                (
                    self.pooled(
                        &mut pool.vertices,
                        "vertices",
                        vertex_bytes,
                        wgpu::BufferUsages::STORAGE | vertex_usage | mappable,
                    ),
                    self.pooled(
                        &mut pool.ranges,
                        "ranges",
                        range_bytes,
                        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | mappable,
                    ),
                )
            };
            // lavapipe ends an invocation's loops after 65535 iterations in all: a
            // chunk with a segment longer than LOOP_VERTICES is emitted per vertex.
            let mapping = if counted.max_count > LOOP_VERTICES {
                EmitMapping::PerVertex
            } else {
                self.mapping
            };
            let (pipeline, invocations) = match mapping {
                EmitMapping::PerSegment => (&self.emit_per_segment, n),
                EmitMapping::Grouped => (&self.emit_grouped, n * 8),
                EmitMapping::PerVertex => (&self.emit_per_vertex, counted.total as u64),
            };
            let submission = self.submit_pass(
                pipeline,
                &[
                    &counted.emit_params,
                    &counted.segments,
                    &counted.points,
                    &counted.counts,
                    &counted.levels,
                    &counted.offsets,
                    &vertices,
                    &ranges,
                ],
                invocations,
            );
            (vertices, ranges, submission)
        })?;
        self.ctx.wait(submission, "emitting vertices")?;
        timings.emit += t0.elapsed();
        Ok((vertices, ranges))
    }

    /// The write-only ceiling for the emit pass: counts the batch as
    /// [`GpuTessellator::tessellate`] does, then, per chunk, runs a kernel that only
    /// writes the same vertex bytes (one invocation per segment, into the pooled
    /// vertex buffer the emit pass uses). Returns the summed kernel wall time.
    /// For the benches.
    pub fn fill_ceiling(
        &self,
        segments: &[Segment],
        options: &TessellationOptions,
    ) -> Result<Duration> {
        let mut timings = Timings::default();
        let mut kernel = Duration::ZERO;
        self.run(
            segments,
            options,
            false,
            &mut timings,
            &mut |this, counted, _, _| {
                let t0 = Instant::now();
                let submission = this.ctx.scoped(|| {
                    this.ctx.queue().write_buffer(
                        &counted.emit_params,
                        0,
                        bytemuck::bytes_of(&counted.params),
                    );
                    let mut pool = this.pool.lock().unwrap_or_else(|e| e.into_inner());
                    let vertices = this.pooled(
                        &mut pool.vertices,
                        "vertices",
                        counted.total as u64 * 16,
                        wgpu::BufferUsages::STORAGE
                            | wgpu::BufferUsages::VERTEX
                            | wgpu::BufferUsages::COPY_SRC,
                    );
                    this.submit_pass(
                        &this.fill,
                        &[
                            &counted.emit_params,
                            &counted.counts,
                            &counted.offsets,
                            &vertices,
                        ],
                        counted.params.segment_count as u64,
                    )
                })?;
                this.ctx.wait(submission, "filling vertices")?;
                kernel += t0.elapsed();
                Ok(())
            },
        )?;
        Ok(kernel)
    }

    /// Copies a chunk's vertices and ranges to the host, appending to `out`.
    fn read_back(
        &self,
        vertices: &wgpu::Buffer,
        ranges: &wgpu::Buffer,
        vertex_count: u32,
        segment_count: u32,
        out: &mut Tessellation,
    ) -> Result<()> {
        let device = self.ctx.device();
        let vertex_bytes = vertex_count as u64 * 16;
        let range_bytes = segment_count as u64 * std::mem::size_of::<GpuRange>() as u64;
        let append_vertices = |out: &mut Tessellation, bytes: &[u8]| {
            out.vertices
                .extend_from_slice(bytemuck::cast_slice::<u8, [f32; 4]>(bytes));
        };
        let append_ranges =
            |out: &mut Tessellation, bytes: &[u8]| {
                out.segments
                    .extend(bytemuck::cast_slice::<u8, GpuRange>(bytes).iter().map(|g| {
                        SegmentRange {
                            first: g.first,
                            count: g.count,
                            level: g.level,
                        }
                    }));
            };
        if vertices.usage().contains(wgpu::BufferUsages::MAP_READ)
            && ranges.usage().contains(wgpu::BufferUsages::MAP_READ)
        {
            // Mapped in place: no staging copy.
            let submission = self.ctx.queue().submit([]);
            self.ctx
                .read_mapped(vertices, vertex_bytes, submission.clone(), |b| {
                    append_vertices(out, b)
                })?;
            return self
                .ctx
                .read_mapped(ranges, range_bytes, submission, |b| append_ranges(out, b));
        }
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        let (staging, submission) = self.ctx.scoped(|| {
            let staging = self.pooled(
                &mut pool.staging,
                "readback staging",
                vertex_bytes + range_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let mut encoder = device.create_command_encoder(&Default::default());
            if vertex_bytes > 0 {
                encoder.copy_buffer_to_buffer(vertices, 0, &staging, 0, vertex_bytes);
            }
            if range_bytes > 0 {
                encoder.copy_buffer_to_buffer(ranges, 0, &staging, vertex_bytes, range_bytes);
            }
            (staging, self.ctx.queue().submit([encoder.finish()]))
        })?;
        self.ctx
            .read_mapped(&staging, vertex_bytes + range_bytes, submission, |bytes| {
                let (v, r) = bytes.split_at(vertex_bytes as usize);
                append_vertices(out, v);
                append_ranges(out, r);
            })
    }
}

/// One chunk of a batch: `segments[start..end]`.
#[derive(Clone, Copy)]
struct Chunk<'a> {
    segments: &'a [Segment],
    start: usize,
    end: usize,
    options: &'a TessellationOptions,
    /// Whether the output is read back into one Vec (a u32 index).
    index_limit: bool,
    /// Whether the batch's total is still to be checked (a single chunk: after its
    /// count).
    unchecked: bool,
}

/// The batch's total against the vertex budget, and against a u32 index where the
/// output is read back into one Vec — the same errors as the CPU's, in its order.
fn check_total(
    segments: &[Segment],
    options: &TessellationOptions,
    total: u64,
    index_limit: bool,
) -> Result<()> {
    if total > options.max_vertices {
        return Err(over_budget(segments, options, total));
    }
    if index_limit && total > u32::MAX as u64 {
        return Err(index_overflow(total));
    }
    Ok(())
}

/// Dispatches `invocations` 64-wide invocations over a 2D grid within the
/// 65535-workgroups-per-dimension limit (shaders recover the index with
/// `linear_index`).
fn dispatch_linear(pass: &mut wgpu::ComputePass<'_>, invocations: u64) {
    let groups = invocations.div_ceil(WORKGROUP as u64).max(1);
    let x = groups.min(MAX_GROUPS as u64) as u32;
    let y = groups.div_ceil(x as u64) as u32;
    pass.dispatch_workgroups(x, y, 1);
}
