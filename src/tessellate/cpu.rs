//! The CPU tessellator in f64: the oracle for the GPU one. Its passes mirror the
//! GPU's (count, scan, emit) with the same names and the same counts: the count
//! from the same f32 form of each segment ([`budget::prepare`]) with the same
//! bound, the scan in u64, the emit from the f64 curve rounded to f32 once.
//!
//! Cubics (Bézier and Hermite) in pow2 and exact mode are counted by
//! [`budget::CubicCount`]: the general path's operations for four points, fused,
//! sixteen segments at a time, with the same results bit for bit (its tests hold
//! it to the general path); the rest, and every refusal, by the general path.
//! The emit evaluates cubics in their power form, and a planar one at z = +0 in
//! x and y alone (z is then +0, as the general evaluation gives).

use super::adaptive::Placement;
use super::budget::{self, CountFailure, Prepared};
use super::gpu::layout::PackSource;
use super::gpu::{BezierF32, VertexLayout, check_vertex_type};
use super::{Segment, SegmentRange, Tessellation, TessellationOptions};
use crate::error::{Error, Result};

/// The typed error for a segment the count pass refuses.
pub(crate) fn count_error(
    segment: usize,
    failure: CountFailure,
    options: &TessellationOptions,
) -> Error {
    match failure {
        CountFailure::TooFine { finest } => Error::ToleranceTooFine {
            segment,
            tolerance: options.tolerance,
            finest,
        },
        CountFailure::Exceeded { needed } => Error::LevelExceeded {
            segment,
            needed,
            max_level: options.max_level,
        },
    }
}

/// Prepares and counts one segment: its prepared form, level and vertex count.
pub(crate) fn prepare_and_count(
    index: usize,
    segment: &Segment,
    options: &TessellationOptions,
) -> Result<(Prepared, u32, u32)> {
    let (p, c) = prepare_and_count_pieces(index, segment, options)?;
    Ok((p, c.level, c.count))
}

/// [`prepare_and_count`] with the adaptive structure.
pub(crate) fn prepare_and_count_pieces(
    index: usize,
    segment: &Segment,
    options: &TessellationOptions,
) -> Result<(Prepared, budget::Counted)> {
    let p = budget::prepare(segment).map_err(|e| Error::Segment {
        segment: index,
        source: Box::new(e),
    })?;
    let c = budget::count_pieces(&p, options).map_err(|f| count_error(index, f, options))?;
    Ok((p, c))
}

/// The error for a batch whose vertices a u32 index cannot address (`vertices` is
/// the total, or as much of it as was counted).
pub(crate) fn index_overflow(vertices: u64) -> Error {
    Error::LimitExceeded(format!(
        "the batch needs at least {vertices} vertices, more than a u32 index addresses ({})",
        u32::MAX
    ))
}

/// The three largest of `counts` (index, vertices), largest first, lowest index
/// first among equals.
pub(crate) fn largest(counts: impl Iterator<Item = (usize, u32)>) -> Vec<(usize, u32)> {
    let mut top: Vec<(usize, u32)> = Vec::with_capacity(4);
    for (i, c) in counts {
        if top.len() < 3 || c > top[top.len() - 1].1 {
            let at = top.partition_point(|&(_, t)| t >= c);
            top.insert(at, (i, c));
            top.truncate(3);
        }
    }
    top
}

/// Scan pass: exclusive prefix sum of the counts; returns the total.
pub(crate) fn scan(ranges: &mut [SegmentRange]) -> u64 {
    let mut total = 0u64;
    for r in ranges {
        r.first = total as u32;
        total += r.count as u64;
    }
    total
}

/// Tessellates a batch on the CPU in f64: every segment sampled uniformly at its own
/// level (pow2) or piece count (exact), vertices in input order. The first segment
/// (in batch order) that is invalid or cannot be counted is the error. Large
/// batches are split across the machine's cores (see [`tessellate_cpu_into`]).
pub fn tessellate_cpu(segments: &[Segment], options: &TessellationOptions) -> Result<Tessellation> {
    let mut out = Tessellation::default();
    tessellate_cpu_into(segments, options, &mut out)?;
    Ok(out)
}

/// Segments per thread below which a batch is not split further.
const SEGMENTS_PER_THREAD: usize = 1 << 13;

/// The threads for a batch of `segments`: one per available core, each with at
/// least [`SEGMENTS_PER_THREAD`] segments.
fn thread_count(segments: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores.min(segments / SEGMENTS_PER_THREAD).max(1)
}

/// Runs `work` on each item, on scoped threads when there is more than one,
/// results in item order; a panic in a thread is resumed here.
fn run_parallel<I: Send, R: Send>(items: Vec<I>, work: impl Fn(I) -> R + Sync) -> Vec<R> {
    if items.len() <= 1 {
        return items.into_iter().map(&work).collect();
    }
    std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .into_iter()
            .map(|item| scope.spawn(|| work(item)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    })
}

/// [`tessellate_cpu`] into `out`, reusing its buffers (a renderer that
/// re-tessellates every frame allocates, and faults in, its memory once). On an
/// error `out` holds no result (its contents are unspecified).
///
/// The count (prepare and count every segment) and the emit run on one thread per
/// core for batches of more than 2 × 8,192 segments, each on a contiguous part of
/// the batch; the scan between them is serial. The results do not depend on the
/// number of threads.
pub fn tessellate_cpu_into(
    segments: &[Segment],
    options: &TessellationOptions,
    out: &mut Tessellation,
) -> Result<()> {
    run::<_, [f32; 4], 4>(segments, options, &mut out.vertices, &mut out.segments)
}

/// [`tessellate_cpu_into`] with the vertices in `layout` — `[x, y, z, t]`,
/// `[x, y, z]` or `[x, y]` — into `vertices` (`V` is `[f32; 4]`, `[f32; 3]` or
/// `[f32; 2]`, or any Pod of that size aligned for f32) and one range per segment
/// into `ranges`;
/// both are reused, and hold the result alone (nothing, on an error). The same
/// values as [`tessellate_cpu_into`]'s, fewer bytes: what a renderer that draws 2D
/// lines wants, as from the GPU's `tessellate_vertices_into`.
pub fn tessellate_cpu_vertices_into<V: bytemuck::Pod>(
    segments: &[Segment],
    options: &TessellationOptions,
    layout: VertexLayout,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    run_layout(segments, options, layout, vertices, ranges)
}

/// [`tessellate_cpu_vertices_into`] for Bézier segments with `f32` control
/// points, as renderers hold them ([`BezierF32`]: `[x, y]` or `[x, y, z]` points,
/// one degree): no `f64` [`Segment`] is built (none at all for cubics; one per
/// segment of another degree). The same counts and vertices as from the
/// [`Segment`]s of the same points (converted to `f64` exactly), and the same
/// errors as [`GpuTessellator::upload_f32`]'s for points that are not finite or
/// out of range.
///
/// [`GpuTessellator::upload_f32`]: super::gpu::GpuTessellator::upload_f32
pub fn tessellate_cpu_f32_into<V: bytemuck::Pod>(
    segments: BezierF32<'_>,
    options: &TessellationOptions,
    layout: VertexLayout,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    run_layout(&segments, options, layout, vertices, ranges)
}

/// [`run`] in `layout`, into `V` (of its size); on an error both vectors are
/// left empty.
fn run_layout<S: Source + ?Sized, V: bytemuck::Pod>(
    segments: &S,
    options: &TessellationOptions,
    layout: VertexLayout,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    // (The vertices are written as f32: `V` must allow their alignment.)
    let aligned = if std::mem::align_of::<V>() >= std::mem::align_of::<f32>() {
        Ok(())
    } else {
        Err(Error::InvalidArgument(format!(
            "the vertex type's alignment is {}; f32 vertices need {}",
            std::mem::align_of::<V>(),
            std::mem::align_of::<f32>()
        )))
    };
    let result = check_vertex_type::<V>(layout)
        .and(aligned)
        .and_then(|()| match layout {
            VertexLayout::Vec4 => run::<_, V, 4>(segments, options, vertices, ranges),
            VertexLayout::Vec3 => run::<_, V, 3>(segments, options, vertices, ranges),
            VertexLayout::Vec2 => run::<_, V, 2>(segments, options, vertices, ranges),
        });
    if result.is_err() {
        vertices.clear();
        ranges.clear();
    }
    result
}

/// What the CPU tessellator reads: segments by index.
trait Source: Sync {
    fn len(&self) -> usize;
    /// Segment `i`'s ratio for the fused count, if it decides the segment.
    fn ratio(&self, cubic: &budget::CubicCount, i: usize) -> Option<budget::Ratio>;
    /// Segment `i` counted by the general path (its errors indexed by `i`).
    fn count(&self, i: usize, options: &TessellationOptions) -> Result<budget::Counted>;
    /// Segment `i`'s vertices.
    fn emit<const C: usize>(&self, i: usize, placement: &Placement, out: &mut [[f32; C]]);
}

impl Source for [Segment] {
    fn len(&self) -> usize {
        <[Segment]>::len(self)
    }
    #[inline]
    fn ratio(&self, cubic: &budget::CubicCount, i: usize) -> Option<budget::Ratio> {
        cubic.segment_ratio(&self[i])
    }
    fn count(&self, i: usize, options: &TessellationOptions) -> Result<budget::Counted> {
        prepare_and_count_pieces(i, &self[i], options).map(|(_, c)| c)
    }
    #[inline]
    fn emit<const C: usize>(&self, i: usize, placement: &Placement, out: &mut [[f32; C]]) {
        budget::emit_cpu(&self[i], placement, out);
    }
}

impl Source for BezierF32<'_> {
    fn len(&self) -> usize {
        BezierF32::len(self)
    }
    #[inline]
    fn ratio(&self, cubic: &budget::CubicCount, i: usize) -> Option<budget::Ratio> {
        cubic.ratio(self.cubic(i)?)
    }
    fn count(&self, i: usize, options: &TessellationOptions) -> Result<budget::Counted> {
        let p = PackSource::prepare(self, i).map_err(|e| Error::Segment {
            segment: i,
            source: Box::new(e),
        })?;
        budget::count_pieces(&p, options).map_err(|f| count_error(i, f, options))
    }
    #[inline]
    fn emit<const C: usize>(&self, i: usize, placement: &Placement, out: &mut [[f32; C]]) {
        match self.cubic(i) {
            Some(g) => budget::emit_cubic(g, placement, out),
            // Counted, so finite: the f64 segment of its points.
            None => {
                let segment = PackSource::segment(self, i).expect("a counted segment is valid");
                budget::emit_cpu(&segment, placement, out);
            }
        }
    }
}

/// The CPU tessellator, vertices of `C` f32 components (x, y, z, t, the first
/// `C`) stored as `V` (of that size).
fn run<S: Source + ?Sized, V: bytemuck::Pod, const C: usize>(
    segments: &S,
    options: &TessellationOptions,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    options.validate()?;
    let len = segments.len();
    let threads = thread_count(len);
    let part = len.div_ceil(threads).max(1);
    // Every range is written by the count (or the call fails): a reused vector
    // of the right length is not cleared first (12 bytes a segment, written
    // once more for nothing).
    ranges.resize(len, SegmentRange::default());
    ranges.truncate(len);
    // Adaptive mode's placements, kept from the count for the emit (none kept in
    // the other modes: every part's slice is then empty).
    let adaptive = options.subdivision == super::Subdivision::Adaptive;
    let mut placements = vec![Placement::UNIFORM; if adaptive { len } else { 0 }];
    // Count: each part's first failure; the first part's that has one is the
    // batch's first.
    let parts: Vec<_> = ranges
        .chunks_mut(part)
        .zip(
            placements
                .chunks_mut(part)
                .chain(std::iter::repeat_with(Default::default)),
        )
        .enumerate()
        .collect();
    let cubic = budget::CubicCount::new(options);
    let counted = run_parallel(parts, |(k, (ranges, placements))| {
        // Cubics the fused count decides, a block at a time; the rest, and its
        // refusals (for their errors), the general path.
        let mut counts = [None; budget::BLOCK];
        for (b, ranges) in ranges.chunks_mut(budget::BLOCK).enumerate() {
            let first = k * part + b * budget::BLOCK;
            if let Some(cubic) = &cubic {
                cubic.block_of(
                    ranges.len(),
                    |j| segments.ratio(cubic, first + j),
                    &mut counts,
                );
            }
            for (j, r) in ranges.iter_mut().enumerate() {
                if let Some((level, count)) = counts[j] {
                    *r = SegmentRange {
                        first: 0,
                        count,
                        level,
                    };
                    continue;
                }
                let c = segments.count(first + j, options)?;
                *r = SegmentRange {
                    first: 0,
                    count: c.count,
                    level: c.level,
                };
                if let Some(p) = placements.get_mut(b * budget::BLOCK + j) {
                    *p = c.placement;
                }
            }
        }
        Ok(())
    });
    counted.into_iter().collect::<Result<()>>()?;
    let total = scan(ranges);
    if total > options.max_vertices {
        return Err(Error::VertexBudget {
            vertices: total,
            max_vertices: options.max_vertices,
            largest: largest(ranges.iter().map(|r| r.count).enumerate()),
        });
    }
    if total > u32::MAX as u64 {
        return Err(index_overflow(total));
    }
    // Emit: every part into its own run of the vertices (only a grown buffer is
    // filled first).
    let total = total as usize;
    if vertices.len() < total {
        vertices.resize(total, V::zeroed());
    } else {
        vertices.truncate(total);
    }
    let vertices: &mut [[f32; C]] = bytemuck::try_cast_slice_mut(&mut vertices[..])
        .map_err(|e| Error::InvalidArgument(format!("the vertex type given: {e}")))?;
    let mut rest = vertices;
    let mut parts = Vec::with_capacity(threads);
    let kept = placements.chunks(part).chain(std::iter::repeat(&[][..]));
    for (k, (ranges, placements)) in ranges.chunks(part).zip(kept).enumerate() {
        let n: usize = ranges.iter().map(|r| r.count as usize).sum();
        let (mine, tail) = rest.split_at_mut(n);
        rest = tail;
        parts.push((k * part, ranges, placements, mine));
    }
    run_parallel(parts, |(first, ranges, placements, vertices)| {
        let mut at = 0;
        for (i, r) in ranges.iter().enumerate() {
            let n = r.count as usize;
            let placement = placements.get(i).unwrap_or(&Placement::UNIFORM);
            segments.emit(first + i, placement, &mut vertices[at..at + n]);
            at += n;
        }
    });
    Ok(())
}
