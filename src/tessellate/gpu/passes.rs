//! The passes' building blocks: pipelines (the rarely used ones built on demand),
//! the count/scan workspace, the output pool, buffer helpers, the scan's encoding
//! and the read-back.

use std::collections::HashMap;

use bytemuck::Zeroable;

use super::layout::{GpuParams, GpuRange, GpuSegment, ScanParams, VertexLayout};
use super::plan::{SCAN_BLOCK, scan_level_sizes};
use super::textures::{self, InputTextures, ScanQuads, SegmentTexels, Texels};
use super::{EmitMapping, GpuTessellator, MAX_GROUPS, WORKGROUP, shaders};
use crate::error::{Error, Result};

/// The bytes before adaptive mode's lists of deferred segments (shaders/adaptive.wgsl
/// `Retries`: two lengths and the round, cleared before each count).
pub(super) const RETRIES_HEADER: u64 = 16;

/// A kernel built on first use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) enum Kernel {
    /// The emit pass storing in a layout with a thread mapping, for adaptive mode
    /// (`true`: placed parameters) or for pow2 and exact, for batches of some
    /// contents ([`shaders::emit`]).
    Emit(VertexLayout, EmitMapping, bool, shaders::Contents),
    /// The store-only ceiling in a layout.
    Fill(VertexLayout),
    /// The count of a subdivision mode (shaders/count.wgsl `MODE`: 0 pow2, 1
    /// exact, 2 adaptive) taking its bounds as `BOUNDS` says (0 computes them, 1
    /// loads them, packed with the segments), for a chunk of some contents (its
    /// degrees, and the input's layout: shaders/input.wgsl `PLANAR`).
    Count {
        mode: u32,
        bounds: u32,
        contents: shaders::Contents,
    },
    /// Adaptive mode's later counts, each of the segments the pass before it
    /// listed (its constants as the first count's): the pass of list 1 (from the
    /// first round, through the second) or, `resume`, of list 2 (the remaining
    /// rounds, from the state the second stored). shaders/adaptive.wgsl `Retries`.
    CountAdaptiveRetry {
        bounds: u32,
        contents: shaders::Contents,
        resume: bool,
    },
    /// The workgroups of adaptive mode's next later count, and its round.
    CountAdaptiveDispatch,
}

/// Builds the compute pipeline of `entry` in WGSL `source`.
pub(crate) fn build_pipeline(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    entry: &str,
) -> wgpu::ComputePipeline {
    build_specialized(device, label, source, entry, &[])
}

/// [`build_pipeline`] with values for the source's pipeline-overridable
/// constants.
pub(crate) fn build_specialized(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    entry: &str,
    constants: &[(&str, f64)],
) -> wgpu::ComputePipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions {
            constants,
            ..Default::default()
        },
        cache: None,
    })
}

/// The count and scan buffers for up to `segment_capacity` segments, and the
/// host path's input buffers (packed segments are written there).
#[derive(Debug)]
pub(super) struct Workspace {
    pub segment_capacity: u64,
    pub params: wgpu::Buffer,
    pub emit_params: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    pub levels: wgpu::Buffer,
    pub offsets: wgpu::Buffer,
    pub status: wgpu::Buffer,
    /// The status as the emit reads it: a uniform copy made after the scan.
    pub status_uniform: wgpu::Buffer,
    pub status_staging: wgpu::Buffer,
    /// Per scan level above the first: its uniform and its block sums.
    pub scan_levels: Vec<(wgpu::Buffer, wgpu::Buffer)>,
    /// The uniform of the first scan level.
    pub scan_params: wgpu::Buffer,
    /// Host input: (segments, points, bounds, segment capacity, bytes of points).
    pub input: Option<HostInput>,
    /// The textures the host path's input and the caller's buffers are copied
    /// into, grown as needed.
    pub textures: Option<InputTextures>,
    /// The counts, offsets and levels as the emit fetches them.
    pub per_segment: SegmentTexels,
    /// The scan's first level as it reads it.
    pub scan_quads: ScanQuads,
    /// Bound to the count's bounds binding where the count computes them (the
    /// caller's buffers: none packed).
    pub no_bounds: Texels,
    /// Adaptive mode's two lists of the segments left to its later counts (two
    /// lengths, the round, then two halves of one index per segment:
    /// shaders/adaptive.wgsl `Retries`), and the later counts' indirect dispatch;
    /// made on first use.
    pub retries: Option<(wgpu::Buffer, wgpu::Buffer)>,
    /// Adaptive mode's placements as its emit fetches them (copied after the
    /// count, [`textures::PLACEMENT_TEXELS`] a segment); made on first use.
    pub placements: Option<Texels>,
}

impl Workspace {
    /// Where the placements start in the levels buffer (words): after a level
    /// per segment, at a whole texel (their copy into a texture starts there).
    pub fn placement_base(&self) -> u64 {
        self.segment_capacity.next_multiple_of(4)
    }
}

/// The host path's input buffers: the headers, the points and the segments'
/// bounds (packed on the host: [`super::layout::stored_bound`]), and the
/// segments and the bytes of points they hold.
pub(super) type HostInput = (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer, u64, u64);

/// Bytes of one segment's placement.
pub(super) const PLACEMENT_BYTES: u64 =
    std::mem::size_of::<crate::tessellate::adaptive::Placement>() as u64;

/// Output and staging buffers kept from call to call and regrown when too small.
#[derive(Debug, Default)]
pub(super) struct Pool {
    /// The read-back path's output.
    pub vertices: Option<wgpu::Buffer>,
    pub ranges: Option<wgpu::Buffer>,
    pub staging: Option<wgpu::Buffer>,
    /// Resident outputs handed back (dropped or recycled): (vertices, ranges).
    pub recycled: Vec<(wgpu::Buffer, wgpu::Buffer)>,
}

/// How many resident chunks the pool keeps at most.
pub(super) const RECYCLED_CHUNKS: usize = 8;

impl Pool {
    /// Keeps a resident chunk's buffers for reuse (at most [`RECYCLED_CHUNKS`]).
    pub fn keep(&mut self, vertices: wgpu::Buffer, ranges: wgpu::Buffer) {
        if self.recycled.len() < RECYCLED_CHUNKS {
            self.recycled.push((vertices, ranges));
        }
    }

    /// Takes the kept pair whose ranges hold `range_bytes` and whose vertices
    /// hold `vertex_bytes` (`None`: the largest such).
    pub fn take(
        &mut self,
        vertex_bytes: Option<u64>,
        range_bytes: u64,
    ) -> Option<(wgpu::Buffer, wgpu::Buffer)> {
        let k = self
            .recycled
            .iter()
            .enumerate()
            .filter(|(_, (v, r))| {
                r.size() >= range_bytes && vertex_bytes.is_none_or(|b| v.size() >= b)
            })
            .max_by_key(|(_, (v, _))| v.size())
            .map(|(k, _)| k)?;
        Some(self.recycled.swap_remove(k))
    }
}

impl GpuTessellator {
    /// The pipeline of `kernel`, built on first use.
    pub(super) fn kernel(&self, kernel: Kernel) -> Result<wgpu::ComputePipeline> {
        let mut kernels = self.kernels.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = kernels.get(&kernel) {
            return Ok(p.clone());
        }
        let device = self.ctx.device();
        let pipeline = self.ctx.scoped(|| match kernel {
            Kernel::Emit(layout, mapping, placed, contents) => {
                let entry = match mapping {
                    EmitMapping::PerSegment => "emit_per_segment",
                    EmitMapping::Grouped => "emit_grouped",
                    EmitMapping::PerVertex => "emit_per_vertex",
                };
                let constants = [
                    ("PLANAR", contents.planar_constant()),
                    ("LISTED", self.listed.into()),
                ];
                build_specialized(
                    device,
                    "emit",
                    &shaders::emit(layout, placed, contents),
                    entry,
                    if placed { &constants } else { &constants[..1] },
                )
            }
            Kernel::Fill(layout) => build_pipeline(device, "fill", &shaders::fill(layout), "fill"),
            Kernel::Count {
                mode,
                bounds,
                contents,
            } => {
                let constants = [
                    ("MODE", mode.into()),
                    ("BOUNDS", bounds.into()),
                    ("DEGREES", contents.degrees.constant()),
                    ("PLANAR", contents.planar_constant()),
                    ("LISTED", self.listed.into()),
                ];
                if mode == 2 {
                    build_specialized(
                        device,
                        "count",
                        shaders::COUNT_ADAPTIVE,
                        "count",
                        &constants,
                    )
                } else {
                    build_specialized(
                        device,
                        "count",
                        shaders::COUNT,
                        "count_quads",
                        &constants[..4],
                    )
                }
            }
            Kernel::CountAdaptiveRetry {
                bounds,
                contents,
                resume,
            } => build_specialized(
                device,
                if resume {
                    "count adaptive round"
                } else {
                    "count adaptive retry"
                },
                shaders::COUNT_ADAPTIVE,
                if resume { "count_round" } else { "count_retry" },
                &[
                    ("MODE", 2.0),
                    ("BOUNDS", bounds.into()),
                    ("DEGREES", contents.degrees.constant()),
                    ("PLANAR", contents.planar_constant()),
                    ("LISTED", self.listed.into()),
                ],
            ),
            Kernel::CountAdaptiveDispatch => build_pipeline(
                device,
                "count adaptive dispatch",
                shaders::COUNT_ADAPTIVE,
                "retry_dispatch",
            ),
        })?;
        kernels.insert(kernel, pipeline.clone());
        Ok(pipeline)
    }

    pub(super) fn storage(
        &self,
        label: &str,
        bytes: u64,
        extra: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            // Zero-sized bindings are invalid; 16 bytes keeps every array non-empty.
            size: bytes.max(16).next_multiple_of(4),
            usage: wgpu::BufferUsages::STORAGE | extra,
            mapped_at_creation: false,
        })
    }

    pub(super) fn uniform(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The buffer in `slot` if it holds `bytes` and has `usage`, else a new one of
    /// at least `bytes` (grown by half again, so that slowly growing batches do not
    /// reallocate every time).
    pub(super) fn pooled(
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

    /// Usages of a vertex buffer the read-back path copies or maps.
    pub(super) fn readback_usages(&self) -> wgpu::BufferUsages {
        let mappable = if self.ctx.maps_primary_buffers() {
            wgpu::BufferUsages::MAP_READ
        } else {
            wgpu::BufferUsages::empty()
        };
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | mappable
    }

    pub(super) fn bind(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        self.bind_at(
            pipeline,
            &buffers
                .iter()
                .enumerate()
                .map(|(i, b)| (i as u32, *b))
                .collect::<Vec<_>>(),
            &[],
        )
    }

    /// A bind group of `pipeline`: `buffers` and texture `views` at their bindings.
    pub(super) fn bind_at(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[(u32, &wgpu::Buffer)],
        views: &[(u32, &wgpu::TextureView)],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: *i,
                resource: b.as_entire_binding(),
            })
            .chain(views.iter().map(|(i, v)| wgpu::BindGroupEntry {
                binding: *i,
                resource: wgpu::BindingResource::TextureView(v),
            }))
            .collect();
        self.ctx
            .device()
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            })
    }

    /// Binds `buffers` and texture `views` to `pipeline` at their bindings and
    /// dispatches `invocations` 64-wide invocations in a pass of `encoder`.
    pub(super) fn encode_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[(u32, &wgpu::Buffer)],
        views: &[(u32, &wgpu::TextureView)],
        invocations: u64,
    ) {
        let group = self.bind_at(pipeline, buffers, views);
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &group, &[]);
        dispatch_linear(&mut pass, invocations);
    }

    /// [`GpuTessellator::encode_pass`] in an encoder of its own, submitted.
    pub(super) fn submit_pass(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[(u32, &wgpu::Buffer)],
        views: &[(u32, &wgpu::TextureView)],
        invocations: u64,
    ) -> wgpu::SubmissionIndex {
        let mut encoder = self
            .ctx
            .device()
            .create_command_encoder(&Default::default());
        self.encode_pass(&mut encoder, pipeline, buffers, views, invocations);
        self.ctx.queue().submit([encoder.finish()])
    }

    /// The most segments whose largest per-segment array fits one binding: adaptive
    /// mode's levels and placements (a level and 64 bytes a segment), less the
    /// placements' padding to a whole texel (`Workspace::placement_base`: up to
    /// three words, 16 bytes kept), or the headers where those are larger.
    pub(super) fn segments_per_binding(&self) -> u64 {
        let segment_bytes = (std::mem::size_of::<GpuSegment>() as u64).max(4 + PLACEMENT_BYTES);
        (self.ctx.max_binding_bytes() - 16) / segment_bytes
    }

    /// A workspace for `segments` segments, grown by half again over the request
    /// but never past one binding (chunks are cut to fit).
    pub(super) fn new_workspace(&self, segments: u64) -> Workspace {
        // (The per-segment textures hold one texel a segment.)
        let segments = (segments + segments / 2)
            .min(self.segments_per_binding())
            .min(textures::max_texels(self.ctx.device()))
            .max(segments);
        let scan_levels = scan_level_sizes(segments)[1..]
            .iter()
            .map(|size| {
                (
                    self.uniform("scan params", std::mem::size_of::<ScanParams>() as u64),
                    self.storage("block sums", size * 4, wgpu::BufferUsages::COPY_SRC),
                )
            })
            .collect();
        let scan_quads = ScanQuads::new(self.ctx.device(), segments);
        Workspace {
            segment_capacity: segments,
            params: self.uniform("params", std::mem::size_of::<GpuParams>() as u64),
            emit_params: self.uniform("emit params", std::mem::size_of::<GpuParams>() as u64),
            counts: self.storage(
                "counts",
                textures::quad_bytes(segments),
                wgpu::BufferUsages::COPY_SRC,
            ),
            levels: self.storage("levels", segments * 4, wgpu::BufferUsages::COPY_SRC),
            offsets: self.storage(
                "offsets",
                textures::quad_bytes(segments),
                wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            ),
            status: self.storage(
                "status",
                16,
                wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            ),
            status_uniform: self.uniform("status copy", 16),
            status_staging: self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("status staging"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            scan_levels,
            scan_params: self.uniform("scan params", std::mem::size_of::<ScanParams>() as u64),
            input: None,
            textures: None,
            per_segment: SegmentTexels::new(self.ctx.device(), segments, &scan_quads),
            scan_quads,
            no_bounds: Texels::new(self.ctx.device(), "no bounds", 1),
            retries: None,
            placements: None,
        }
    }

    /// Adaptive mode's placement texture, for `n` segments (the workspace's
    /// capacity where one texture holds it): made on first use; an error where
    /// one texture does not hold `n` (a caller's chunk of more than a quarter of
    /// the device's texels).
    pub(super) fn placements(&self, ws: &mut Workspace, n: u64) -> Result<Texels> {
        let need = n * textures::PLACEMENT_TEXELS;
        if let Some(t) = &ws.placements {
            if t.capacity() >= need {
                return Ok(t.clone());
            }
        }
        let most = textures::max_texels(self.ctx.device());
        if need > most {
            return Err(Error::LimitExceeded(format!(
                "adaptive mode places at most {} segments in one chunk, {n} given",
                most / textures::PLACEMENT_TEXELS
            )));
        }
        let texels = (ws.segment_capacity * textures::PLACEMENT_TEXELS)
            .min(most)
            .max(need);
        let t = Texels::new(self.ctx.device(), "placement texels", texels);
        ws.placements = Some(t.clone());
        Ok(t)
    }

    /// Adaptive mode's lists of deferred segments and the later counts' dispatch
    /// ([`Workspace::retries`]).
    pub(super) fn retries(&self, ws: &mut Workspace) -> (wgpu::Buffer, wgpu::Buffer) {
        let bytes = RETRIES_HEADER + 2 * ws.segment_capacity * 4;
        ws.retries
            .get_or_insert_with(|| {
                (
                    self.storage("retries", bytes, wgpu::BufferUsages::COPY_DST),
                    self.storage("retry dispatch", 16, wgpu::BufferUsages::INDIRECT),
                )
            })
            .clone()
    }

    /// The levels buffer, grown on adaptive mode's first use to hold the
    /// placements after the levels (from [`Workspace::placement_base`]).
    pub(super) fn levels(&self, ws: &mut Workspace, adaptive: bool) -> wgpu::Buffer {
        let bytes = ws.placement_base() * 4 + ws.segment_capacity * PLACEMENT_BYTES;
        if adaptive && ws.levels.size() < bytes {
            ws.levels = self.storage("levels and placements", bytes, wgpu::BufferUsages::COPY_SRC);
        }
        ws.levels.clone()
    }

    /// The workspace's input textures, for `segments` segments and `points` points
    /// in a layout (`planar`; and their bounds where `bounds`), grown by half again
    /// within one texture.
    pub(super) fn input_textures(
        &self,
        ws: &mut Workspace,
        segments: u64,
        points: u64,
        bounds: bool,
        planar: bool,
    ) -> InputTextures {
        if let Some(t) = &ws.textures {
            if t.hold(segments, points, bounds, planar) {
                return t.clone();
            }
        }
        // Room for wide headers (which holds planar ones) and for the points in
        // the layout asked for (a planar chunk's take half the texels of its
        // points, evened up per segment: more points than a wide chunk plans).
        let most = textures::max_texels(self.ctx.device());
        let grown = |n: u64, per: u64| (n + n / 2).min(most / per).max(n);
        let t = InputTextures::new(
            self.ctx.device(),
            grown(segments, textures::SEGMENT_TEXELS),
            grown(textures::point_texels(points, planar), 1),
            true,
            false,
        );
        ws.textures = Some(t.clone());
        t
    }

    /// The host path's input buffers, for `segments` segments (wide headers,
    /// which hold planar ones) and `point_bytes` of points in either layout
    /// (grown by half again, within one binding): headers, points, bounds.
    pub(super) fn host_input(
        &self,
        ws: &mut Workspace,
        segments: u64,
        point_bytes: u64,
    ) -> (wgpu::Buffer, wgpu::Buffer, wgpu::Buffer) {
        if let Some((s, p, b, sc, pc)) = &ws.input {
            if *sc >= segments && *pc >= point_bytes {
                return (s.clone(), p.clone(), b.clone());
            }
        }
        let max = self.ctx.max_binding_bytes();
        let segment_bytes = std::mem::size_of::<GpuSegment>() as u64;
        let sc = (segments + segments / 2)
            .min(max / segment_bytes)
            .max(segments);
        let pc = (point_bytes + point_bytes / 2)
            .min(max)
            .max(point_bytes)
            .next_multiple_of(16);
        // Where the device maps its storage buffers (lavapipe), they are packed in
        // place: no staging memory, fresh pages to fault in and copy each call.
        let mappable = if self.ctx.maps_primary_buffers() {
            wgpu::BufferUsages::MAP_WRITE
        } else {
            wgpu::BufferUsages::empty()
        };
        let usage = wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC | mappable;
        let s = self.storage("segments", sc * segment_bytes, usage);
        let p = self.storage("points", pc, usage);
        let b = self.storage("bounds", sc * 16, usage);
        ws.input = Some((s.clone(), p.clone(), b.clone(), sc, pc));
        (s, p, b)
    }

    /// Encodes the exclusive scan of the `sizes[0]` words of `counts` into
    /// `values[0]` (sizes from [`scan_level_sizes`]; one uniform per level but
    /// the top, one values buffer per level, those above the first for the block
    /// sums): block scans up the levels, block offsets added back down. The first
    /// level reads its values from `quads`, copied there from `counts` and from
    /// `values[0]` (both with room for [`textures::quad_bytes`] of the level).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn encode_scan(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        sizes: &[u64],
        uniforms: &[&wgpu::Buffer],
        values: &[&wgpu::Buffer],
        status: &wgpu::Buffer,
        counts: &wgpu::Buffer,
        quads: &ScanQuads,
    ) {
        let scans = sizes.len() - 1;
        let quad_texels = sizes[0].div_ceil(4);
        quads.counts.copy_from(encoder, counts, quad_texels);
        let groups = |k: usize| sizes[k].div_ceil(SCAN_BLOCK) as u32;
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.scan_counts);
            let group = self.bind_at(
                &self.scan_counts,
                &[
                    (0, uniforms[0]),
                    (6, values[0]),
                    (2, values[1]),
                    (3, status),
                ],
                &[(4, quads.counts.view())],
            );
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups(groups(0), 1, 1);
            pass.set_pipeline(&self.scan_blocks);
            for k in 1..scans {
                let group = self.bind(
                    &self.scan_blocks,
                    &[uniforms[k], values[k], values[k + 1], status],
                );
                pass.set_bind_group(0, &group, &[]);
                pass.dispatch_workgroups(groups(k), 1, 1);
            }
            pass.set_pipeline(&self.add_block_offsets);
            for k in (1..scans.saturating_sub(1)).rev() {
                let group = self.bind(
                    &self.add_block_offsets,
                    &[uniforms[k], values[k], values[k + 1]],
                );
                pass.set_bind_group(0, &group, &[]);
                pass.dispatch_workgroups(groups(k), 1, 1);
            }
        }
        // One block: its prefixes are the offsets.
        if scans < 2 {
            return;
        }
        quads.scanned.copy_from(encoder, values[0], quad_texels);
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&self.add_block_offsets_quads);
        let group = self.bind_at(
            &self.add_block_offsets_quads,
            &[(0, uniforms[0]), (6, values[0]), (2, values[1])],
            &[(5, quads.scanned.view())],
        );
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(groups(0), 1, 1);
    }

    /// Runs the scan passes alone on `counts` (synthetic vertex counts, for tests:
    /// the saturation paths need totals no real batch reaches cheaply) and reads back
    /// the exclusive offsets and the total, to compare with [`super::plan::scan_mirror`].
    #[doc(hidden)]
    pub fn scan_counts(&self, counts: &[u32]) -> Result<(Vec<u32>, u32)> {
        let n = counts.len() as u64;
        let sizes = scan_level_sizes(n);
        let scans = sizes.len() - 1;
        let (staging, submission) = self.ctx.scoped(|| {
            let queue = self.ctx.queue();
            let values: Vec<wgpu::Buffer> = sizes
                .iter()
                .map(|&size| {
                    self.storage(
                        "scan values",
                        textures::quad_bytes(size),
                        wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
                    )
                })
                .collect();
            let counts_buffer = self.storage(
                "scan counts",
                textures::quad_bytes(n),
                wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            );
            queue.write_buffer(&counts_buffer, 0, bytemuck::cast_slice(counts));
            let quads = ScanQuads::new(self.ctx.device(), n);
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
            // The largest value goes here (not read: the tests check the sums).
            let status = self.storage("scan status", 16, wgpu::BufferUsages::empty());
            self.encode_scan(
                &mut encoder,
                &sizes,
                &uniforms.iter().collect::<Vec<_>>(),
                &values.iter().collect::<Vec<_>>(),
                &status,
                &counts_buffer,
                &quads,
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

    /// `bytes` bytes from `offset` of `buffer` (usage `COPY_SRC`), read back.
    pub(super) fn read_buffer(
        &self,
        buffer: &wgpu::Buffer,
        offset: u64,
        bytes: u64,
    ) -> Result<Vec<u8>> {
        let (staging, submission) = self.ctx.scoped(|| {
            let staging = self.ctx.device().create_buffer(&wgpu::BufferDescriptor {
                label: Some("read staging"),
                size: bytes.max(16).next_multiple_of(4),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut encoder = self
                .ctx
                .device()
                .create_command_encoder(&Default::default());
            if bytes > 0 {
                encoder.copy_buffer_to_buffer(buffer, offset, &staging, 0, bytes);
            }
            (staging, self.ctx.queue().submit([encoder.finish()]))
        })?;
        self.ctx
            .read_mapped(&staging, bytes, submission, <[u8]>::to_vec)
    }

    /// Copies `vertex_count` vertices of `layout` and `segment_count` ranges to the
    /// host, handing the bytes to `vertices` and `ranges`.
    pub(super) fn read_back(
        &self,
        source: (&wgpu::Buffer, &wgpu::Buffer),
        vertex_count: u32,
        segment_count: u32,
        layout: VertexLayout,
        vertices: &mut dyn FnMut(&[u8]),
        ranges: &mut dyn FnMut(&[GpuRange]),
    ) -> Result<()> {
        let (vertex_buffer, range_buffer) = source;
        let device = self.ctx.device();
        let vertex_bytes = vertex_count as u64 * layout.stride();
        let range_bytes = segment_count as u64 * std::mem::size_of::<GpuRange>() as u64;
        let append_ranges =
            |ranges: &mut dyn FnMut(&[GpuRange]), bytes: &[u8]| match bytemuck::try_cast_slice(
                bytes,
            ) {
                Ok(r) => ranges(r),
                Err(_) => ranges(&bytemuck::pod_collect_to_vec::<u8, GpuRange>(bytes)),
            };
        if vertex_buffer.usage().contains(wgpu::BufferUsages::MAP_READ)
            && range_buffer.usage().contains(wgpu::BufferUsages::MAP_READ)
        {
            // Mapped in place: no staging copy.
            let submission = self.ctx.queue().submit([]);
            self.ctx
                .read_mapped(vertex_buffer, vertex_bytes, submission.clone(), |b| {
                    vertices(b)
                })?;
            return self
                .ctx
                .read_mapped(range_buffer, range_bytes, submission, |b| {
                    append_ranges(ranges, b)
                });
        }
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        let range_at = vertex_bytes.next_multiple_of(16);
        let (staging, submission) = self.ctx.scoped(|| {
            let staging = self.pooled(
                &mut pool.staging,
                "readback staging",
                range_at + range_bytes,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let mut encoder = device.create_command_encoder(&Default::default());
            if vertex_bytes > 0 {
                encoder.copy_buffer_to_buffer(
                    vertex_buffer,
                    0,
                    &staging,
                    0,
                    vertex_bytes.next_multiple_of(4),
                );
            }
            if range_bytes > 0 {
                encoder.copy_buffer_to_buffer(range_buffer, 0, &staging, range_at, range_bytes);
            }
            (staging, self.ctx.queue().submit([encoder.finish()]))
        })?;
        self.ctx
            .read_mapped(&staging, range_at + range_bytes, submission, |bytes| {
                let (v, r) = bytes.split_at(range_at as usize);
                vertices(&v[..vertex_bytes as usize]);
                append_ranges(ranges, r);
            })
    }
}

/// Writes the Pod values in `bytes` into `out` from index `at` on (cast in place
/// when aligned), and returns the index after them. What `out` already holds
/// there is overwritten, on all cores for a large copy (a reused vector is not
/// cleared and filled again: one pass over its memory instead of two); past its
/// length the values are appended. The caller truncates `out` to the last index
/// returned.
pub(super) fn write_pod_at<V: bytemuck::Pod>(out: &mut Vec<V>, at: usize, bytes: &[u8]) -> usize {
    let size = std::mem::size_of::<V>();
    let n = bytes.len() / size;
    let held = out.len().saturating_sub(at).min(n);
    let (over, past) = bytes.split_at(held * size);
    copy_parallel(bytemuck::cast_slice_mut(&mut out[at..at + held]), over);
    match bytemuck::try_cast_slice::<u8, V>(past) {
        Ok(v) => out.extend_from_slice(v),
        Err(_) => out.extend(
            past.chunks_exact(size)
                .map(bytemuck::pod_read_unaligned::<V>),
        ),
    }
    at + n
}

/// Copies `src` into `dst` (the same length), split over the cores when large.
fn copy_parallel(dst: &mut [u8], src: &[u8]) {
    /// Below this a copy stays on the calling thread.
    const PARALLEL_BYTES: usize = 1 << 22;
    let threads = crate::tessellate::cores().min(8);
    if threads < 2 || src.len() < PARALLEL_BYTES {
        dst.copy_from_slice(src);
        return;
    }
    let part = src.len().div_ceil(threads);
    let parts = dst.chunks_mut(part).zip(src.chunks(part)).collect();
    crate::tessellate::run_parallel(parts, |(d, s): (&mut [u8], &[u8])| d.copy_from_slice(s));
}

/// Dispatches `invocations` 64-wide invocations over a 2D grid within the
/// 65535-workgroups-per-dimension limit (shaders recover the index with
/// `linear_index`).
pub(crate) fn dispatch_linear(pass: &mut wgpu::ComputePass<'_>, invocations: u64) {
    let groups = invocations.div_ceil(WORKGROUP as u64).max(1);
    let x = groups.min(MAX_GROUPS as u64) as u32;
    let y = groups.div_ceil(x as u64) as u32;
    pass.dispatch_workgroups(x, y, 1);
}

/// A map of kernels (the type the tessellator holds).
pub(super) type Kernels = std::sync::Mutex<HashMap<Kernel, wgpu::ComputePipeline>>;

/// The error for a caller's buffer that cannot be used.
pub(super) fn bad_buffer(what: &str, why: String) -> Error {
    Error::InvalidArgument(format!("{what}: {why}"))
}
