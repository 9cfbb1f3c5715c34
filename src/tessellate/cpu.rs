//! The CPU tessellator in f64: the oracle for the GPU one. Its passes mirror the
//! GPU's (count, scan, emit) with the same names and the same counts: the count
//! from the same f32 form of each segment ([`budget::prepare`]) with the same
//! bound, the scan in u64, the emit from the f64 curve rounded to f32 once.

use super::adaptive::Placement;
use super::budget::{self, CountFailure, Prepared};
use super::gpu::VertexLayout;
use super::gpu::check_vertex_type;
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
    run::<[f32; 4], 4>(segments, options, &mut out.vertices, &mut out.segments)
}

/// [`tessellate_cpu_into`] with the vertices in `layout` — `[x, y, z, t]`,
/// `[x, y, z]` or `[x, y]` — into `vertices` (`V` is `[f32; 4]`, `[f32; 3]` or
/// `[f32; 2]`, or any Pod of that size) and one range per segment into `ranges`;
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
    check_vertex_type::<V>(layout)?;
    let result = match layout {
        VertexLayout::Vec4 => run::<V, 4>(segments, options, vertices, ranges),
        VertexLayout::Vec3 => run::<V, 3>(segments, options, vertices, ranges),
        VertexLayout::Vec2 => run::<V, 2>(segments, options, vertices, ranges),
    };
    if result.is_err() {
        vertices.clear();
        ranges.clear();
    }
    result
}

/// The CPU tessellator, vertices of `C` f32 components (x, y, z, t, the first
/// `C`) stored as `V` (of that size).
fn run<V: bytemuck::Pod, const C: usize>(
    segments: &[Segment],
    options: &TessellationOptions,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    options.validate()?;
    let threads = thread_count(segments.len());
    let part = segments.len().div_ceil(threads).max(1);
    ranges.clear();
    ranges.resize(segments.len(), SegmentRange::default());
    // Adaptive mode's placements, kept from the count for the emit (none kept in
    // the other modes: every part's slice is then empty).
    let adaptive = options.subdivision == super::Subdivision::Adaptive;
    let mut placements = vec![Placement::UNIFORM; if adaptive { segments.len() } else { 0 }];
    // Count: each part's first failure; the first part's that has one is the
    // batch's first.
    let parts: Vec<_> = segments
        .chunks(part)
        .zip(ranges.chunks_mut(part))
        .zip(
            placements
                .chunks_mut(part)
                .chain(std::iter::repeat_with(Default::default)),
        )
        .enumerate()
        .collect();
    let cubic = budget::CubicCount::new(options);
    let counted = run_parallel(parts, |(k, ((segments, ranges), placements))| {
        // Cubics the fused count decides, a block at a time; the rest, and its
        // refusals (for their errors), the general path.
        let mut counts = [None; budget::BLOCK];
        for (b, (segments, ranges)) in segments
            .chunks(budget::BLOCK)
            .zip(ranges.chunks_mut(budget::BLOCK))
            .enumerate()
        {
            if let Some(cubic) = &cubic {
                cubic.block(segments, &mut counts);
            }
            for (j, (s, r)) in segments.iter().zip(ranges.iter_mut()).enumerate() {
                let i = b * budget::BLOCK + j;
                if let Some((level, count)) = counts[j] {
                    *r = SegmentRange {
                        first: 0,
                        count,
                        level,
                    };
                    continue;
                }
                let (_, c) = prepare_and_count_pieces(k * part + i, s, options)?;
                *r = SegmentRange {
                    first: 0,
                    count: c.count,
                    level: c.level,
                };
                if let Some(p) = placements.get_mut(i) {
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
    for ((segments, ranges), placements) in segments.chunks(part).zip(ranges.chunks(part)).zip(kept)
    {
        let n: usize = ranges.iter().map(|r| r.count as usize).sum();
        let (mine, tail) = rest.split_at_mut(n);
        rest = tail;
        parts.push((segments, ranges, placements, mine));
    }
    run_parallel(parts, |(segments, ranges, placements, vertices)| {
        let mut at = 0;
        for (i, (s, r)) in segments.iter().zip(ranges).enumerate() {
            let n = r.count as usize;
            let placement = placements.get(i).unwrap_or(&Placement::UNIFORM);
            budget::emit_cpu(s, placement, &mut vertices[at..at + n]);
            at += n;
        }
    });
    Ok(())
}
