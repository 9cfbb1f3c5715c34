//! The chunk logic of [`GpuTessellator`]: a call's batch split into chunks within
//! the device's limits, each loaded, counted and scanned, checked against the
//! vertex budget and the index range, emitted (speculatively in the count's
//! submission, again into a larger buffer when it did not fit), and handed to the
//! call's sink; the errors of refused segments, from the CPU mirror of the count.

use super::*;

impl GpuTessellator {
    /// Splits the call's batch into chunks, counts each, and hands it to `sink`
    /// with the index of its first vertex in the whole output.
    pub(super) fn run(
        &self,
        call: &Call<'_>,
        timings: &mut Timings,
        sink: &mut Sink<'_>,
    ) -> Result<()> {
        call.options.validate()?;
        if let Source::Batch(b) = call.source {
            self.ctx.check_device(b.made.as_ref(), "the batch")?;
        }
        self.ctx.check_health()?;
        let mut workspace = self.workspace.lock().unwrap_or_else(|e| e.into_inner());
        let chunks = match call.source {
            Source::Host(s) => {
                let max_points = self.max_chunk_points();
                plan::plan_chunks(
                    s.len(),
                    |i| s.points_of(i),
                    crate::tessellate::MAX_DEGREE + 1,
                    self.max_chunk_segments(),
                    max_points,
                )
            }
            Source::Batch(b) => b.chunks.iter().map(|c| c.range.clone()).collect(),
        };
        // The batch's total (against the vertex budget, and a u32 index where it is
        // read back into one Vec) is known only once every chunk is counted: with
        // several chunks, count them all before any is emitted.
        let precounted = chunks.len() > 1;
        if precounted {
            let total = self.count_total(call, &chunks, &mut workspace, timings)?;
            self.check_total(call, total, &mut workspace)?;
        }
        let mut base = 0u64;
        for range in chunks {
            base = self.run_chunk(
                call,
                range,
                !precounted,
                base,
                &mut workspace,
                timings,
                sink,
            )?;
        }
        Ok(())
    }

    /// The chunk `range` of the call's batch on the GPU: packed and written to the
    /// workspace's input buffers (host), or the uploaded chunk's buffers.
    pub(super) fn load(
        &self,
        call: &Call<'_>,
        range: Range<usize>,
        workspace: &mut Option<Workspace>,
        timings: &mut Timings,
    ) -> Result<Input> {
        let n = range.len() as u64;
        // An uploaded chunk, or the caller's (checked against the textures before
        // the workspace is sized for it).
        let batch_chunk = match call.source {
            Source::Batch(b) => {
                let chunk = b.chunks.iter().find(|c| c.range == range).ok_or_else(|| {
                    Error::LimitExceeded("no uploaded chunk for this range".into())
                })?;
                if chunk.textures.is_none() {
                    self.check_callers_chunk(chunk, n, call.placed())?;
                }
                Some(chunk)
            }
            Source::Host(_) => None,
        };
        let fits = workspace.as_ref().is_some_and(|w| w.segment_capacity >= n);
        if !fits {
            let input = workspace.take().and_then(|w| w.input);
            let mut ws = self.new_workspace(n);
            ws.input = input;
            *workspace = Some(ws);
        }
        let Some(ws) = workspace.as_mut() else {
            unreachable!("workspace was just created");
        };
        match (call.source, batch_chunk) {
            (Source::Batch(_), Some(chunk)) => {
                let (textures, copy_points) = match &chunk.textures {
                    Some(t) => (t.clone(), None),
                    None => {
                        // The caller's buffers (checked above against the
                        // textures), copied whole (any point may be used) in the
                        // count's submission.
                        let points = chunk.points.size() / textures::TEXEL_BYTES;
                        let mut t = self.input_textures(ws, n, points, false, false);
                        t.bounds = None;
                        (t, Some(points))
                    }
                };
                Ok(Input {
                    segments: chunk.segments.clone(),
                    points: chunk.points.clone(),
                    n: n as u32,
                    bounds: None,
                    contents: chunk.contents,
                    textures,
                    copy_points,
                })
            }
            (Source::Batch(_), None) => unreachable!("a batch's chunk was found above"),
            (Source::Host(s), _) => {
                let t0 = Instant::now();
                // Room for a cubic's points per segment first (no pass over the
                // segments to count theirs), where that room fits one binding
                // (chunks are planned for the points themselves); packed again,
                // back to back, as counted, when a segment has more.
                // Planar first (2D input, what SVG and fonts give), packed again
                // wide at the first z that is not +0.
                let room = n * layout::STRIDE as u64;
                let mut plan = if room <= self.max_chunk_points() as u64 {
                    layout::PackPlan::strided(range.clone(), true)
                } else {
                    layout::PackPlan::new(s, range.clone(), true)
                };
                loop {
                    let points = plan.points as u64;
                    let (segments, points_buffer, bounds) =
                        self.host_input(ws, n, points * plan.point_bytes());
                    let packed = self.pack_host(s, &plan, (&segments, &points_buffer, &bounds), n);
                    let contents = match packed {
                        Ok(layout::Packing::Done(contents)) => contents,
                        Ok(layout::Packing::Again(again)) => {
                            plan = plan.again(s, again);
                            continue;
                        }
                        Err(e) => return Err(first_error(s, e, call.options, range)),
                    };
                    timings.upload += t0.elapsed();
                    // The bounds were packed with the points: the count loads them.
                    let textures = self.input_textures(ws, n, points, true, contents.planar);
                    return Ok(Input {
                        segments,
                        points: points_buffer,
                        n: n as u32,
                        bounds: Some(bounds),
                        contents,
                        textures,
                        copy_points: Some(points),
                    });
                }
            }
        }
    }

    /// Fails, naming the buffer, where the caller's `chunk` of `n` segments does
    /// not fit the device's input textures (its points buffer copied whole) or,
    /// in adaptive mode (`placed`), its placements' texture and binding.
    fn check_callers_chunk(&self, chunk: &BatchChunk, n: u64, placed: bool) -> Result<()> {
        let points = chunk.points.size() / textures::TEXEL_BYTES;
        let most = textures::max_texels(self.ctx.device());
        let (per_segment, max_segments) = if placed {
            // Four texels a segment, and a level and a placement in one binding.
            (textures::PLACEMENT_TEXELS, self.segments_per_binding())
        } else {
            (textures::SEGMENT_TEXELS, u64::MAX)
        };
        let segments = (most / per_segment).min(max_segments);
        if n <= segments && points <= most {
            return Ok(());
        }
        Err(bad_buffer(
            if points > most {
                "points buffer"
            } else {
                "segments buffer"
            },
            format!(
                "{n} segments and {points} points are more than the device's input textures \
                 hold ({segments} segments{}, {most} points)",
                if placed { " in adaptive mode" } else { "" }
            ),
        ))
    }

    /// Packs `plan` of the host's `s` into the input buffers `(segments, points,
    /// bounds)` of `n` segments: in place where the device maps them, else
    /// through the queue's staging memory, a view per part. What
    /// [`layout::pack_into`] returns.
    fn pack_host(
        &self,
        s: &dyn PackSource,
        plan: &layout::PackPlan,
        (segments, points, bounds): (&wgpu::Buffer, &wgpu::Buffer, &wgpu::Buffer),
        n: u64,
    ) -> Result<layout::Packing> {
        let queue = self.ctx.queue();
        let h_bytes = n * plan.header_bytes();
        let p_bytes = plan.points as u64 * plan.point_bytes();
        let b_bytes = n * 16;
        let in_place =
            segments.usage().contains(wgpu::BufferUsages::MAP_WRITE) && h_bytes > 0 && p_bytes > 0;
        let start = plan.range.start;
        if in_place {
            // Packed in place (a device that maps storage buffers).
            self.ctx.scoped(|| {
                self.ctx.write_mapped(
                    &[(segments, h_bytes), (points, p_bytes), (bounds, b_bytes)],
                    || {
                        layout::pack_into(s, plan, start, |h, p, b| {
                            layout::mapped_views((segments, h), (points, p), Some((bounds, b)))
                        })
                    },
                )
            })??
        } else {
            // Through the queue's staging memory, a view per part.
            self.ctx.scoped(|| {
                layout::pack_into(s, plan, start, |h, p, b| {
                    let view = |buffer, r: Range<u64>| {
                        wgpu::BufferSize::new(r.end - r.start)
                            .and_then(|size| queue.write_buffer_with(buffer, r.start, size))
                            .ok_or_else(|| Error::Gpu("no staging memory for the upload".into()))
                    };
                    Ok((view(segments, h)?, view(points, p)?, Some(view(bounds, b)?)))
                })
            })?
        }
    }

    /// The vertex total of `chunks` of the batch, counted (and split where the scan
    /// saturates) but not emitted.
    pub(super) fn count_total(
        &self,
        call: &Call<'_>,
        chunks: &[Range<usize>],
        workspace: &mut Option<Workspace>,
        timings: &mut Timings,
    ) -> Result<u64> {
        let mut total = 0u64;
        let mut pending: Vec<Range<usize>> = chunks.iter().rev().cloned().collect();
        while let Some(range) = pending.pop() {
            let input = self.load(call, range.clone(), workspace, timings)?;
            let (counted, failed, _) =
                self.count_and_scan(&input, call, workspace, None, 0, timings)?;
            if let Some((first, too_fine)) = failed {
                return Err(self.refusal(call, range.start + first as usize, too_fine));
            }
            if counted.total >= SATURATE {
                let mid = self.split(call, &range, counted.total)?;
                pending.push(mid..range.end);
                pending.push(range.start..mid);
            } else {
                total += counted.total as u64;
            }
        }
        Ok(total)
    }

    /// Where to halve `range`, whose scan saturated: a host chunk is halved; one
    /// segment, or an uploaded chunk, is an error (over the vertex budget when the
    /// budget is below the saturation).
    pub(super) fn split(&self, call: &Call<'_>, range: &Range<usize>, total: u32) -> Result<usize> {
        if call.options.max_vertices < SATURATE as u64 {
            // The budget decides first, with the figures of the host path.
            if let Source::Host(s) = call.source {
                return Err(over_budget(s, call.options, SATURATE as u64));
            }
            return Err(Error::VertexBudget {
                vertices: SATURATE as u64,
                max_vertices: call.options.max_vertices,
                largest: Vec::new(),
            });
        }
        match call.source {
            Source::Host(_) if range.len() > 1 => Ok(range.start + range.len() / 2),
            Source::Host(_) => Err(self.too_many_vertices(range.start, total as u64, call.layout)),
            Source::Batch(_) => Err(Error::LimitExceeded(format!(
                "the uploaded chunk of segments {}..{} needs at least {} vertices, more than \
                 one pass counts: upload it in smaller batches",
                range.start, range.end, SATURATE
            ))),
        }
    }

    /// The error for segment `index`, which the GPU's count refused: the CPU mirror
    /// of the count gives the figures (for uploaded input, from the segment as
    /// packed, read back). At a tie (the mirror, in f64, accepts what the GPU's f32
    /// refused by a rounding), the GPU's reason stands with the mirror's figures.
    pub(super) fn refusal(&self, call: &Call<'_>, index: usize, too_fine: bool) -> Error {
        let options = call.options;
        let prepared = match call.source {
            Source::Host(s) => s
                .segment(index)
                .and_then(|seg| prepare_and_count(index, &seg, options).map(|(p, _, _)| p)),
            Source::Batch(b) => self.read_prepared(b, index).and_then(|p| {
                // (The caller's buffers: what the count refuses as an end point
                // written away from the curve's end.)
                if let Some((what, k, v, exact)) = budget::misplaced_end(&p) {
                    return Err(Error::Segment {
                        segment: index,
                        source: Box::new(Error::InvalidArgument(format!(
                            "packed {what} {v:?} is not origin + control point {k} (relative), \
                             {exact:?}, to within the f32 rounding that the count allows"
                        ))),
                    });
                }
                budget::count(&p, options)
                    .map(|_| p)
                    .map_err(|f| count_error(index, f, options))
            }),
        };
        match prepared {
            Err(e) => e,
            Ok(p) => {
                let failure = if too_fine {
                    CountFailure::TooFine {
                        finest: budget::bound(&p, options.subdivision).error,
                    }
                } else {
                    // The CPU's level needed (where the CPU, at a tie, counts it
                    // within max_level: the least level over it).
                    match budget::count_pieces(&p, options) {
                        Err(f @ CountFailure::Exceeded { .. }) => f,
                        _ => CountFailure::Exceeded {
                            needed: options.max_level + 1,
                        },
                    }
                };
                count_error(index, failure, options)
            }
        }
    }

    /// Segment `index` of an uploaded batch as packed, read back.
    pub(super) fn read_prepared(&self, batch: &GpuBatch, index: usize) -> Result<budget::Prepared> {
        let chunk = batch
            .chunks
            .iter()
            .find(|c| c.range.contains(&index))
            .ok_or_else(|| Error::InvalidArgument(format!("no segment {index} in the batch")))?;
        let planar = chunk.contents.planar;
        let size = layout::header_bytes(planar);
        let local = (index - chunk.range.start) as u64;
        let bytes = self.read_buffer(&chunk.segments, local * size, size)?;
        let header: GpuSegment = if planar {
            // (Every z of a planar chunk is +0.)
            let h: layout::GpuPlanarSegment = bytemuck::pod_read_unaligned(&bytes);
            let xy = |v: [f32; 2]| [v[0], v[1], 0.0];
            GpuSegment {
                origin: xy(h.origin),
                first_point: h.first_point,
                start: xy(h.start),
                info: h.info,
                end: xy(h.end),
                _pad: 0,
            }
        } else {
            bytemuck::pod_read_unaligned(&bytes)
        };
        let degree = (header.info & 0xff) as usize;
        if !(1..=crate::tessellate::MAX_DEGREE).contains(&degree) {
            return Err(Error::Segment {
                segment: index,
                source: Box::new(Error::InvalidArgument(format!("packed degree {degree}"))),
            });
        }
        let point = layout::point_bytes(planar);
        let held = chunk.points.size() / point;
        let last = header.first_point as u64 + degree as u64;
        if last >= held {
            return Err(Error::Segment {
                segment: index,
                source: Box::new(Error::InvalidArgument(format!(
                    "packed control points {} to {last} run past the points buffer's {held}",
                    header.first_point
                ))),
            });
        }
        let bytes = self.read_buffer(
            &chunk.points,
            header.first_point as u64 * point,
            (degree as u64 + 1) * point,
        )?;
        let mut points = [[0.0f32; 3]; crate::tessellate::MAX_DEGREE + 1];
        for (p, q) in points.iter_mut().zip(bytes.chunks_exact(point as usize)) {
            *p = if planar {
                let q: [f32; 2] = bytemuck::pod_read_unaligned(q);
                [q[0], q[1], 0.0]
            } else {
                let q: [f32; 4] = bytemuck::pod_read_unaligned(q);
                [q[0], q[1], q[2]]
            };
        }
        // (The caller's buffers: what the count refuses as not finite.)
        let named = [
            ("origin", header.origin),
            ("start", header.start),
            ("end", header.end),
        ];
        let packed = (0..=degree).map(|i| (i, points[i]));
        let bad = named
            .into_iter()
            .map(|(what, v)| (what.to_string(), v))
            .chain(packed.map(|(i, v)| (format!("control point {i} (relative)"), v)))
            .find(|(_, v)| !v.iter().all(|c| c.is_finite()));
        if let Some((what, v)) = bad {
            return Err(Error::Segment {
                segment: index,
                source: Box::new(Error::NonFinite {
                    what: format!("packed {what} {v:?}"),
                }),
            });
        }
        Ok(budget::Prepared {
            degree,
            origin: header.origin,
            start: header.start,
            end: header.end,
            points,
        })
    }

    /// The batch's total against the vertex budget, and against a u32 index where
    /// the output is read back into one Vec — the same errors as the CPU's, in its
    /// order.
    pub(super) fn check_total(
        &self,
        call: &Call<'_>,
        total: u64,
        workspace: &mut Option<Workspace>,
    ) -> Result<()> {
        if total > call.options.max_vertices {
            return Err(match call.source {
                Source::Host(s) => over_budget(s, call.options, total),
                Source::Batch(b) => self.batch_over_budget(call, b, total, workspace),
            });
        }
        if call.index_limit && total > u32::MAX as u64 {
            return Err(index_overflow(total));
        }
        Ok(())
    }

    /// The vertex-budget error of an uploaded batch, its largest segments counted
    /// again on the GPU and read back (an error path only).
    pub(super) fn batch_over_budget(
        &self,
        call: &Call<'_>,
        batch: &GpuBatch,
        total: u64,
        workspace: &mut Option<Workspace>,
    ) -> Error {
        let mut all = Vec::new();
        let mut timings = Timings::default();
        for chunk in &batch.chunks {
            let counts = self
                .load(call, chunk.range.clone(), workspace, &mut timings)
                .and_then(|input| {
                    let (counted, _, _) =
                        self.count_and_scan(&input, call, workspace, None, 0, &mut timings)?;
                    self.read_buffer(&counted.counts, 0, input.n as u64 * 4)
                });
            if let Ok(bytes) = counts {
                let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
                all.extend(largest(
                    counts
                        .into_iter()
                        .enumerate()
                        .map(|(i, c)| (chunk.range.start + i, c)),
                ));
            }
        }
        Error::VertexBudget {
            vertices: total,
            max_vertices: call.options.max_vertices,
            largest: largest(all.into_iter()),
        }
    }

    /// Counts chunk `range` and hands it to `sink` whole (emitted in the count's
    /// submission when the held output fits it), or in windows of whole segments
    /// when its vertices do not fit one buffer (halving it only if the scan
    /// saturated); returns the vertex index after it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_chunk(
        &self,
        call: &Call<'_>,
        range: Range<usize>,
        unchecked: bool,
        base: u64,
        workspace: &mut Option<Workspace>,
        timings: &mut Timings,
        sink: &mut Sink<'_>,
    ) -> Result<u64> {
        let input = self.load(call, range.clone(), workspace, timings)?;
        // Speculate only where the sink's vertex base is what the emit would use.
        let vertex_base = if call.resident { 0 } else { base };
        let target = match u32::try_from(vertex_base) {
            Ok(_) => self.held_output(call, input.n),
            Err(_) => None,
        };
        let counted = self.count_and_scan(
            &input,
            call,
            workspace,
            target.as_ref(),
            vertex_base as u32,
            timings,
        );
        let (counted, failed, emitted) = match counted {
            Ok(c) => c,
            Err(e) => {
                if let Some(t) = target {
                    self.give_back(t);
                }
                return Err(e);
            }
        };
        let target = match (target, emitted) {
            (Some(t), true) => Some(t),
            (Some(t), false) => {
                self.give_back(t);
                None
            }
            (None, _) => None,
        };
        if let Some((first, too_fine)) = failed {
            return Err(self.refusal(call, range.start + first as usize, too_fine));
        }
        let total = counted.total as u64;
        if counted.total >= SATURATE {
            // The scan saturated, so the offsets are not usable: halve the chunk —
            // after counting the rest of the batch, where it is read back into one
            // Vec and may not fit a u32 index.
            let mid = self.split(call, &range, counted.total)?;
            if unchecked {
                let len = match call.source {
                    Source::Host(s) => s.len(),
                    Source::Batch(b) => b.len(),
                };
                let rest = self.count_total(
                    call,
                    std::slice::from_ref(&(range.start..len)),
                    workspace,
                    timings,
                )?;
                self.check_total(call, base + rest, workspace)?;
            }
            let base = self.run_chunk(
                call,
                range.start..mid,
                false,
                base,
                workspace,
                timings,
                sink,
            )?;
            return self.run_chunk(call, mid..range.end, false, base, workspace, timings, sink);
        }
        if unchecked {
            if let Err(e) = self.check_total(call, base + total, workspace) {
                if let Some(t) = target {
                    self.give_back(t);
                }
                return Err(e);
            }
        }
        let capacity = self.vertex_capacity(call.layout);
        if target.is_some() || total <= capacity {
            if target.is_some() {
                timings.fused += 1;
            }
            sink(self, counted, base, target, timings)?;
            return Ok(base + total);
        }
        // More vertices than one buffer holds: emit in windows of whole segments,
        // cut where the scanned offsets cross the capacity (no second count); a
        // segment larger than a buffer is an error before anything is emitted.
        let offsets: Vec<u32> = bytemuck::pod_collect_to_vec(&self.read_buffer(
            &counted.offsets,
            0,
            counted.params.segment_count as u64 * 4,
        )?);
        let windows = plan::plan_windows(&offsets, total, capacity).map_err(|(s, vertices)| {
            self.too_many_vertices(range.start + s, vertices, call.layout)
        })?;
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
            sink(self, window, base, None, timings)?;
            base += w.vertices;
        }
        Ok(base)
    }

    pub(super) fn too_many_vertices(
        &self,
        segment: usize,
        vertices: u64,
        layout: VertexLayout,
    ) -> Error {
        Error::LimitExceeded(format!(
            "segment {segment} needs {vertices} vertices, more than one GPU buffer holds ({})",
            self.vertex_capacity(layout)
        ))
    }

    /// The output buffers held for a chunk of `n` segments, for the emit in the
    /// count's submission: the read-back pool's (when it has any yet), or the
    /// largest recycled resident pair.
    pub(super) fn held_output(&self, call: &Call<'_>, n: u32) -> Option<Output> {
        if self.mapping == EmitMapping::PerVertex || !self.fuse {
            // Per vertex needs the total before dispatch.
            return None;
        }
        let range_bytes = n as u64 * std::mem::size_of::<GpuRange>() as u64;
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        if call.resident {
            return pool
                .take(None, range_bytes)
                .map(|(vertices, ranges)| Output {
                    vertices,
                    ranges,
                    recycled: true,
                });
        }
        let vertices = pool.vertices.clone()?;
        let usage = self.readback_usages();
        let ranges = self.pooled(&mut pool.ranges, "ranges", range_bytes, usage);
        Some(Output {
            vertices,
            ranges,
            recycled: false,
        })
    }

    /// Returns unused held output to the pool.
    pub(super) fn give_back(&self, output: Output) {
        if output.recycled {
            let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
            pool.keep(output.vertices, output.ranges);
        }
    }

    /// Count and scan one chunk in one submission — and emit it there too into
    /// `target` (whose vertex capacity bounds what each segment writes) when
    /// given. Returns the buffers and the total; the index (within the chunk) of
    /// the first segment the count refused, with whether it was for a tolerance too
    /// fine for f32 (else: over `max_level`); and whether `target` now holds the
    /// whole chunk's output.
    pub(super) fn count_and_scan(
        &self,
        input: &Input,
        call: &Call<'_>,
        workspace: &mut Option<Workspace>,
        target: Option<&Output>,
        vertex_base: u32,
        timings: &mut Timings,
    ) -> Result<(Counted, Option<Refused>, bool)> {
        let device = self.ctx.device();
        let queue = self.ctx.queue();
        let n = input.n as u64;
        let t0 = Instant::now();
        let capacity = target.map_or(0, |t| {
            (t.vertices.size() / call.layout.stride()).min(self.vertex_capacity(call.layout)) as u32
        });
        let emit_kernel = match target {
            Some(_) => Some(self.kernel(Kernel::Emit(
                call.layout,
                self.mapping,
                call.placed(),
                input.contents,
            ))?),
            None => None,
        };
        let Some(ws) = workspace.as_mut() else {
            unreachable!("loaded before counting");
        };
        // The bounds packed with the segments are loaded (the caller's buffers'
        // computed).
        let bounds_mode = super::bounds_mode(Some(&input.textures));
        let count_kernel = self.kernel(Kernel::Count {
            mode: layout::mode(call.options.subdivision),
            bounds: bounds_mode,
            contents: input.contents,
        })?;
        let adaptive = call.options.subdivision == crate::Subdivision::Adaptive;
        let levels = self.levels(ws, adaptive);
        // Adaptive mode counts in three passes: the segments whose first
        // placement fails go to a list, the next pass counts them from the first
        // round through the second, and the last runs the remaining rounds of
        // those still unsettled (shaders/adaptive.wgsl `Retries`).
        let retry = if adaptive {
            let retry_kernel = |resume| {
                self.kernel(Kernel::CountAdaptiveRetry {
                    bounds: bounds_mode,
                    contents: input.contents,
                    resume,
                })
            };
            Some((
                self.kernel(Kernel::CountAdaptiveDispatch)?,
                (retry_kernel(false)?, retry_kernel(true)?),
                self.retries(ws),
            ))
        } else {
            None
        };
        let placement_base = ws.placement_base() as u32;
        let placements = if adaptive {
            Some(self.placements(ws, n)?)
        } else {
            None
        };
        let ws = &*ws;
        let bounds_view = input
            .textures
            .bounds
            .as_ref()
            .unwrap_or(&ws.no_bounds)
            .view();
        let (counted, submission) = self.ctx.scoped(|| {
            let params = GpuParams {
                bounds: bounds_mode,
                placement_base,
                point_count: (input.points.size() / layout::point_bytes(input.contents.planar))
                    .min(u32::MAX as u64) as u32,
                ..layout::params(call.options, n as u32, 0)
            };
            queue.write_buffer(&ws.params, 0, bytemuck::bytes_of(&params));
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
                    track_max: u32::from(k == 0),
                    ..ScanParams::zeroed()
                };
                queue.write_buffer(u, 0, bytemuck::bytes_of(&p));
            }

            let mut encoder = device.create_command_encoder(&Default::default());
            if let Some(points) = input.copy_points {
                input.textures.copy_from(
                    &mut encoder,
                    (&input.segments, &input.points, input.bounds.as_ref()),
                    (n, points),
                    input.contents.planar,
                );
            }
            let mut bindings = vec![
                (0, &ws.params),
                // (Exact and pow2 mode's count stores four at once, through a
                // binding of its own: shaders/count.wgsl `count_quads`.)
                (if adaptive { 3 } else { 9 }, &ws.counts),
                (4, &levels),
                (5, &ws.status),
            ];
            let views = [
                (1, input.textures.segments.view()),
                (2, input.textures.points.view()),
                (6, bounds_view),
            ];
            if let Some((_, _, (retries, _))) = &retry {
                encoder.clear_buffer(retries, 0, Some(passes::RETRIES_HEADER));
                bindings.push((7, retries));
            }
            // (Exact and pow2 mode count four segments an invocation.)
            let invocations = if adaptive { n } else { n.div_ceil(4) };
            self.encode_pass(&mut encoder, &count_kernel, &bindings, &views, invocations);
            if let Some((dispatch, (retry, round), (retries, groups))) = &retry {
                // The later counts, each over the segments the one before listed,
                // in as many workgroups as its list needs: rounds 0 and 1 again,
                // then the rest (shaders/adaptive.wgsl `Retries`).
                let retry = (retry, self.bind_at(retry, &bindings, &views));
                let round = (round, self.bind_at(round, &bindings, &views));
                for r in 1..=LATER_COUNTS {
                    self.encode_pass(
                        &mut encoder,
                        dispatch,
                        &[(0, &ws.params), (7, retries), (8, groups)],
                        &[],
                        1,
                    );
                    let (kernel, group) = if r == 1 { &retry } else { &round };
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(kernel);
                    pass.set_bind_group(0, group, &[]);
                    pass.dispatch_workgroups_indirect(groups, 0);
                }
            }
            if let Some(t) = &placements {
                // Adaptive mode's emit fetches the placements from a texture.
                t.copy_from_at(
                    &mut encoder,
                    &levels,
                    placement_base as u64 * 4,
                    n * textures::PLACEMENT_TEXELS,
                );
            }
            self.encode_scan(
                &mut encoder,
                &sizes,
                &uniforms,
                &values,
                &ws.status,
                &ws.counts,
                &ws.scan_quads,
            );
            // The top level's single block sum is the total.
            encoder.copy_buffer_to_buffer(values[scans], 0, &ws.status, 0, 4);
            encoder.copy_buffer_to_buffer(&ws.status, 0, &ws.status_uniform, 0, 16);
            ws.per_segment
                .copy_from(&mut encoder, (&ws.offsets, &levels), n);
            if let (Some(t), Some(kernel)) = (target, &emit_kernel) {
                let emit = GpuParams {
                    vertex_base,
                    vertex_capacity: capacity,
                    speculative: 1,
                    ..params
                };
                queue.write_buffer(&ws.emit_params, 0, bytemuck::bytes_of(&emit));
                let invocations = match self.mapping {
                    EmitMapping::Grouped => n * 8,
                    _ => n,
                };
                self.encode_pass(
                    &mut encoder,
                    kernel,
                    &emit_buffers(
                        &ws.emit_params,
                        (&t.vertices, &t.ranges),
                        &ws.status_uniform,
                    ),
                    &emit_views(&input.textures, &ws.per_segment, placements.as_ref()),
                    invocations,
                );
            }
            encoder.copy_buffer_to_buffer(&ws.status, 0, &ws.status_staging, 0, 16);
            let submission = queue.submit([encoder.finish()]);
            (
                Counted {
                    textures: input.textures.clone(),
                    per_segment: ws.per_segment.clone(),
                    counts: ws.counts.clone(),
                    offsets: ws.offsets.clone(),
                    emit_params: ws.emit_params.clone(),
                    status: ws.status_uniform.clone(),
                    placements: placements.clone(),
                    params,
                    total: 0,
                    max_count: 0,
                    contents: input.contents,
                },
                submission,
            )
        })?;
        timings.submit += t0.elapsed();
        let status: GpuStatus = self.ctx.read_mapped(
            &ws.status_staging,
            16,
            submission,
            bytemuck::pod_read_unaligned,
        )?;
        timings.count_scan += t0.elapsed();
        let first = status.first_exceeding.min(status.first_too_fine);
        let failed = (first != u32::MAX).then_some((first, status.first_too_fine == first));
        // The emit in the submission wrote everything if nothing was refused, the
        // offsets are valid, the total fits, and no invocation's loop was cut short.
        let emitted = target.is_some()
            && failed.is_none()
            && status.total < SATURATE
            && status.total <= capacity
            && status.max_count <= LOOP_VERTICES;
        Ok((
            Counted {
                total: status.total,
                max_count: status.max_count,
                ..counted
            },
            failed,
            emitted,
        ))
    }

    /// Emit pass of a counted chunk (or window) in a submission of its own.
    /// Resident output goes to recycled buffers large enough or new ones (the
    /// caller keeps them); read-back output to the pooled ones.
    pub(super) fn emit(
        &self,
        counted: &Counted,
        vertex_base: u32,
        call: &Call<'_>,
        timings: &mut Timings,
    ) -> Result<Output> {
        let n = counted.params.segment_count as u64;
        let t0 = Instant::now();
        // lavapipe ends an invocation's loops after 65535 iterations in all: a
        // chunk with a segment longer than LOOP_VERTICES is emitted per vertex.
        let mapping = if counted.max_count > LOOP_VERTICES {
            EmitMapping::PerVertex
        } else {
            self.mapping
        };
        let pipeline = self.kernel(Kernel::Emit(
            call.layout,
            mapping,
            call.placed(),
            counted.contents,
        ))?;
        let (output, submission) = self.ctx.scoped(|| {
            let params = GpuParams {
                vertex_base,
                vertex_total: counted.total,
                vertex_capacity: counted.total,
                ..counted.params
            };
            self.ctx
                .queue()
                .write_buffer(&counted.emit_params, 0, bytemuck::bytes_of(&params));
            let vertex_bytes = counted.total as u64 * call.layout.stride();
            let range_bytes = n * std::mem::size_of::<GpuRange>() as u64;
            let vertex_usage = wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_SRC;
            let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
            let output = if call.resident {
                match pool.take(Some(vertex_bytes), range_bytes) {
                    Some((vertices, ranges)) => Output {
                        vertices,
                        ranges,
                        recycled: true,
                    },
                    None => Output {
                        vertices: self.storage("vertices", vertex_bytes, vertex_usage),
                        ranges: self.storage("ranges", range_bytes, wgpu::BufferUsages::COPY_SRC),
                        recycled: false,
                    },
                }
            } else {
                let usage = self.readback_usages();
                Output {
                    vertices: self.pooled(
                        &mut pool.vertices,
                        "vertices",
                        vertex_bytes,
                        usage | wgpu::BufferUsages::VERTEX,
                    ),
                    ranges: self.pooled(&mut pool.ranges, "ranges", range_bytes, usage),
                    recycled: false,
                }
            };
            drop(pool);
            let invocations = match mapping {
                EmitMapping::PerSegment => n,
                EmitMapping::Grouped => n * 8,
                EmitMapping::PerVertex => counted.total as u64,
            };
            let submission = self.submit_pass(
                &pipeline,
                &emit_buffers(
                    &counted.emit_params,
                    (&output.vertices, &output.ranges),
                    &counted.status,
                ),
                &emit_views(
                    &counted.textures,
                    &counted.per_segment,
                    counted.placements.as_ref(),
                ),
                invocations,
            );
            (output, submission)
        })?;
        self.ctx.wait(submission, "emitting vertices")?;
        timings.emit += t0.elapsed();
        timings.separate += 1;
        Ok(output)
    }
}

/// The emit's buffers: its parameters, the output (vertices, ranges) and the
/// count's status.
fn emit_buffers<'a>(
    params: &'a wgpu::Buffer,
    (vertices, ranges): (&'a wgpu::Buffer, &'a wgpu::Buffer),
    status: &'a wgpu::Buffer,
) -> [(u32, &'a wgpu::Buffer); 4] {
    [(0, params), (6, vertices), (7, ranges), (8, status)]
}

/// The emit's textures: the input's segments and points, the counts, offsets
/// and levels, and adaptive mode's placements (its pipelines only).
fn emit_views<'a>(
    input: &'a InputTextures,
    per_segment: &'a textures::SegmentTexels,
    placements: Option<&'a textures::Texels>,
) -> Vec<(u32, &'a wgpu::TextureView)> {
    let mut views = vec![
        (1, input.segments.view()),
        (2, input.points.view()),
        (3, per_segment.counts.view()),
        (5, per_segment.offsets.view()),
        (9, per_segment.levels.view()),
    ];
    if let Some(p) = placements {
        views.push((4, p.view()));
    }
    views
}
