//! The CPU tessellator in f64: the oracle for the GPU one. Its passes mirror the
//! GPU's (count, scan, emit) with the same names and the same counts (but at
//! ties, where the bound's roundings, f64 here and f32 there, fall on either side
//! of a piece boundary): the count from the same f32 form of each segment
//! ([`budget::prepare`]) with the same bound, the scan in u64 (within chunks of
//! 1,024 segments, the chunks' totals added in order), the emit from the f64
//! curve rounded to f32 once. Each chunk is emitted right after its count where
//! the output held reaches (see `run`).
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
use super::{Segment, SegmentRange, Tessellation, TessellationOptions, run_parallel};
use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};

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
    count_prepared(index, budget::prepare(segment), options)
}

/// Counts segment `index` from its prepared form (or the error preparing it),
/// the errors indexed by `index`.
fn count_prepared(
    index: usize,
    prepared: Result<Prepared>,
    options: &TessellationOptions,
) -> Result<(Prepared, budget::Counted)> {
    let p = prepared.map_err(|e| Error::Segment {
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
/// first among equals, in whatever order they come (the binary merges an earlier
/// result with later slices' counts).
#[doc(hidden)]
pub fn largest(counts: impl Iterator<Item = (usize, u32)>) -> Vec<(usize, u32)> {
    let mut top: Vec<(usize, u32)> = Vec::with_capacity(4);
    for (i, c) in counts {
        let at = top.partition_point(|&(j, t)| t > c || (t == c && j < i));
        if at < 3 {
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
/// level (pow2) or piece count (exact), or at adaptive mode's placed parameters
/// (adaptive), vertices in input order. The first segment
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
    super::cores().min(segments / SEGMENTS_PER_THREAD).max(1)
}

/// [`tessellate_cpu`] into `out`, reusing its buffers (a renderer that
/// re-tessellates every frame allocates, and faults in, its memory once). On an
/// error `out` is left empty (its capacity kept), as the GPU's
/// `tessellate_into` leaves it.
///
/// The batch is counted (every segment prepared and counted) and emitted in
/// chunks of 1,024 segments, on up to one thread per core (one per 8,192
/// segments): as far as `out`'s vertices already reach, each chunk is emitted
/// right after its count, once the chunk before it has taken its run of them;
/// the vertices beyond (all of them, for an empty `out`) after `out` has grown to
/// the total. The results do not depend on the number of threads.
pub fn tessellate_cpu_into(
    segments: &[Segment],
    options: &TessellationOptions,
    out: &mut Tessellation,
) -> Result<()> {
    let result = run::<_, [f32; 4], 4>(segments, options, &mut out.vertices, &mut out.segments);
    if result.is_err() {
        out.vertices.clear();
        out.segments.clear();
    }
    result
}

/// [`tessellate_cpu_into`] with the vertices in `layout` — `[x, y, z, t]`,
/// `[x, y, z]` or `[x, y]` — into `vertices` (`V` is `[f32; 4]`, `[f32; 3]` or
/// `[f32; 2]`, or any Pod of that size aligned for f32) and one range per segment
/// into `ranges`; both are reused, and hold the result alone (nothing, on an
/// error). The same values as [`tessellate_cpu_into`]'s, fewer bytes: what a
/// renderer that draws 2D lines wants, as from the GPU's
/// `tessellate_vertices_into`.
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
        count_prepared(i, PackSource::prepare(self, i), options).map(|(_, c)| c)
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

/// Segments per chunk of the fused count and emit.
const CHUNK: usize = 1024;

/// The CPU tessellator, vertices of `C` f32 components (x, y, z, t, the first
/// `C`) stored as `V` (of that size).
///
/// The batch goes in chunks of [`CHUNK`] segments, taken in order by one thread
/// per core: each chunk is counted, then, once the chunk before it has taken its
/// run of the output, takes the run after it and emits into it — while its
/// segments are still in cache, and while the other thread counts (the emit of a
/// large batch is bound by writing its output, the count by its arithmetic).
/// The output is the buffer the caller holds, as long as it is: a chunk that does
/// not fit ends the emitting, the rest of the batch is only counted, and the
/// vertices from that chunk on are emitted after the buffer has grown to the
/// total. The vertex budget and the u32 index are checked on the total, before
/// the buffer grows; a call that fails them (or a segment's error) may have
/// written part of the buffer it held.
fn run<S: Source + ?Sized, V: bytemuck::Pod, const C: usize>(
    segments: &S,
    options: &TessellationOptions,
    vertices: &mut Vec<V>,
    ranges: &mut Vec<SegmentRange>,
) -> Result<()> {
    options.validate()?;
    let len = segments.len();
    let threads = thread_count(len);
    // Every range is written by the count (or the call fails): a reused vector
    // of the right length is not cleared first (12 bytes a segment, written
    // once more for nothing).
    ranges.resize(len, SegmentRange::default());
    // Adaptive mode's placements, kept from the count for the emit (none kept in
    // the other modes: every chunk's slice is then empty).
    let adaptive = options.subdivision == super::Subdivision::Adaptive;
    let mut placements = vec![Placement::UNIFORM; if adaptive { len } else { 0 }];
    let held = as_f32s::<V, C>(vertices)?;
    let chunks = Mutex::new(
        ranges
            .chunks_mut(CHUNK)
            .zip(
                placements
                    .chunks_mut(CHUNK)
                    .chain(std::iter::repeat_with(Default::default)),
            )
            .enumerate(),
    );
    let output = Mutex::new(Output {
        next: 0,
        total: 0,
        rest: held,
        unemitted: None,
        failed: None,
        panicked: false,
        sleepers: 0,
    });
    let turn = Condvar::new();
    // Set when a chunk fails or a thread panics: the chunks after it need not be
    // counted.
    let stop = AtomicBool::new(false);
    // `Output::next`, readable without the lock.
    let next = AtomicUsize::new(0);
    let cubic = budget::CubicCount::new(options);
    let work = || loop {
        let _unwinding = Unwinding {
            output: &output,
            turn: &turn,
            stop: &stop,
        };
        let Some((c, (ranges, placements))) = chunks.lock().ok().and_then(|mut c| c.next()) else {
            return;
        };
        let first = c * CHUNK;
        let counted = if stop.load(Ordering::Relaxed) {
            Ok(0)
        } else {
            count_chunk(segments, options, cubic.as_ref(), first, ranges, placements)
        };
        // The chunk's turn: after the chunk before it. Usually it comes within
        // microseconds (the other thread is finishing the chunk before): spun
        // for, briefly, before sleeping on the condition variable.
        for _ in 0..SPINS {
            if next.load(Ordering::Acquire) == c || stop.load(Ordering::Relaxed) {
                break;
            }
            std::hint::spin_loop();
        }
        let Ok(mut out) = output.lock() else { return };
        while out.next != c {
            if out.panicked {
                // A thread panicked: its panic ends the call.
                return;
            }
            out.sleepers += 1;
            out = match turn.wait(out) {
                Ok(out) => out,
                Err(_) => return,
            };
            out.sleepers -= 1;
        }
        out.next += 1;
        next.store(out.next, Ordering::Release);
        // (Waking costs a system call: only when a thread sleeps.)
        if out.sleepers > 0 {
            turn.notify_all();
        }
        if out.failed.is_some() {
            continue;
        }
        let chunk_total = match counted {
            Ok(n) => n,
            Err(e) => {
                out.failed = Some(e);
                stop.store(true, Ordering::Relaxed);
                continue;
            }
        };
        // Within the chunk the ranges start at 0; the chunk's vertices start at
        // the total before it.
        let base = out.total;
        for r in ranges.iter_mut() {
            r.first = r.first.wrapping_add(base as u32);
        }
        out.total += chunk_total;
        if out.unemitted.is_some() || chunk_total > out.rest.len() as u64 {
            // Out of room: from this chunk on, emitted after the buffer grows.
            out.unemitted.get_or_insert(first);
            continue;
        }
        let rest = std::mem::take(&mut out.rest);
        let (mine, rest) = rest.split_at_mut(chunk_total as usize);
        out.rest = rest;
        drop(out);
        emit_run(segments, first, ranges, placements, mine);
    };
    if threads > 1 {
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads).map(|_| scope.spawn(work)).collect();
            for h in handles {
                h.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            }
        });
    } else {
        work();
    }
    let out = output
        .into_inner()
        .map_err(|_| Error::InvalidArgument("a CPU tessellator thread failed".into()))?;
    if let Some(e) = out.failed {
        return Err(e);
    }
    let total = out.total;
    let unemitted = out.unemitted.unwrap_or(len);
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
    // The vertices that did not fit: into the grown buffer (only the growth is
    // filled first), in one part per core.
    let total = total as usize;
    // (Growth is zero-filled; a longer buffer is cut to the total.)
    vertices.resize(total, V::zeroed());
    if unemitted < len {
        let vertices = as_f32s::<V, C>(vertices)?;
        let start = ranges[unemitted].first as usize;
        let mut rest = &mut vertices[start..];
        let tail = &ranges[unemitted..];
        let part = tail.len().div_ceil(threads).max(1);
        let mut parts = Vec::with_capacity(threads);
        let kept = placements[unemitted.min(placements.len())..]
            .chunks(part)
            .chain(std::iter::repeat(&[][..]));
        for (k, (ranges, placements)) in tail.chunks(part).zip(kept).enumerate() {
            let n: usize = ranges.iter().map(|r| r.count as usize).sum();
            let (mine, tail) = rest.split_at_mut(n);
            rest = tail;
            parts.push((unemitted + k * part, ranges, placements, mine));
        }
        run_parallel(parts, |(first, ranges, placements, vertices)| {
            emit_run(segments, first, ranges, placements, vertices)
        });
    }
    Ok(())
}

/// The vertices as `C` f32 components each.
fn as_f32s<V: bytemuck::Pod, const C: usize>(vertices: &mut [V]) -> Result<&mut [[f32; C]]> {
    bytemuck::try_cast_slice_mut(vertices)
        .map_err(|e| Error::InvalidArgument(format!("the vertex type given: {e}")))
}

/// Wakes the other threads when a thread of the fused count and emit unwinds
/// from a panic, so that none waits for a turn that will not come.
struct Unwinding<'a, 'b, const C: usize> {
    output: &'a Mutex<Output<'b, C>>,
    turn: &'a Condvar,
    stop: &'a AtomicBool,
}

impl<const C: usize> Drop for Unwinding<'_, '_, C> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            // Under the lock (poisoned or not): a thread about to wait sees the
            // flag, one waiting is woken.
            let mut out = self.output.lock().unwrap_or_else(|e| e.into_inner());
            out.panicked = true;
            self.stop.store(true, Ordering::Relaxed);
            self.turn.notify_all();
        }
    }
}

/// How long a chunk spins for its turn before it sleeps (some microseconds, up
/// to some hundred on processors with a slow spin hint).
const SPINS: usize = 4096;

/// The output of the fused count and emit, taken chunk by chunk in order.
struct Output<'a, const C: usize> {
    /// The chunk whose turn it is.
    next: usize,
    /// The vertices of the chunks before it.
    total: u64,
    /// The buffer held, after the runs already taken.
    rest: &'a mut [[f32; C]],
    /// The first segment not emitted (its chunk did not fit), if any.
    unemitted: Option<usize>,
    /// The batch's error: the first chunk's that has one (and within it the
    /// first segment's).
    failed: Option<Error>,
    /// Whether a thread panicked (its chunk's turn will not come).
    panicked: bool,
    /// The threads asleep on the condition variable, waiting for their turn.
    sleepers: usize,
}

/// Counts the chunk of segments from `first` into `ranges` (each range's first
/// vertex within the chunk) and, in adaptive mode, `placements`; returns its
/// vertex total, or the first segment's error.
fn count_chunk<S: Source + ?Sized>(
    segments: &S,
    options: &TessellationOptions,
    cubic: Option<&budget::CubicCount>,
    first: usize,
    ranges: &mut [SegmentRange],
    placements: &mut [Placement],
) -> Result<u64> {
    // Cubics the fused count decides, a block at a time; the rest, and its
    // refusals (for their errors), the general path.
    let mut counts = [None; budget::BLOCK];
    for (b, ranges) in ranges.chunks_mut(budget::BLOCK).enumerate() {
        let first = first + b * budget::BLOCK;
        if let Some(cubic) = cubic {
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
    Ok(scan(ranges))
}

/// Emits the segments from `first`, whose `ranges` (and, in adaptive mode,
/// `placements`) are given, one after another into `vertices`.
fn emit_run<S: Source + ?Sized, const C: usize>(
    segments: &S,
    first: usize,
    ranges: &[SegmentRange],
    placements: &[Placement],
    vertices: &mut [[f32; C]],
) {
    let mut at = 0;
    for (i, r) in ranges.iter().enumerate() {
        let n = r.count as usize;
        let placement = placements.get(i).unwrap_or(&Placement::UNIFORM);
        segments.emit(first + i, placement, &mut vertices[at..at + n]);
        at += n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch of `len` two-vertex segments whose count fails at `error` and
    /// panics at `panic`.
    struct Faulty {
        len: usize,
        error: Option<usize>,
        panic: Option<usize>,
    }

    impl Source for Faulty {
        fn len(&self) -> usize {
            self.len
        }
        fn ratio(&self, _: &budget::CubicCount, _: usize) -> Option<budget::Ratio> {
            None
        }
        fn count(&self, i: usize, _: &TessellationOptions) -> Result<budget::Counted> {
            if Some(i) == self.panic {
                panic!("segment {i}");
            }
            if Some(i) == self.error {
                return Err(Error::InvalidArgument(format!("segment {i}")));
            }
            Ok(budget::Counted {
                level: 0,
                count: 2,
                placement: Placement::UNIFORM,
            })
        }
        fn emit<const C: usize>(&self, i: usize, _: &Placement, out: &mut [[f32; C]]) {
            out.fill([i as f32; C]);
        }
    }

    /// `run` on `source` into a held buffer, on a thread of its own: its result,
    /// or the panic it resumed; a hang fails the test after a minute.
    fn run_watched(source: Faulty, held: usize) -> std::thread::Result<Result<Vec<[f32; 2]>>> {
        let (send, receive) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let result = std::panic::catch_unwind(|| {
                let options = TessellationOptions::new(0.25).unwrap();
                let (mut vertices, mut ranges) = (vec![[0.0f32; 2]; held], Vec::new());
                run::<_, [f32; 2], 2>(&source, &options, &mut vertices, &mut ranges)
                    .map(|()| vertices)
            });
            let _ = send.send(result);
        });
        receive
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("the tessellator hung")
    }

    /// Chunks emitted as they are counted (the buffer held is large enough) or
    /// after it grows, with an error, a panic, or both in different chunks and
    /// threads: the first error in batch order, the panic resumed, never a hang.
    #[test]
    fn errors_and_panics_in_the_chunks_end_the_call() {
        let len = 40_000;
        for held in [0, 2 * len, len] {
            let ok = run_watched(
                Faulty {
                    len,
                    error: None,
                    panic: None,
                },
                held,
            );
            let vertices = ok.expect("no panic").expect("no error");
            assert_eq!(vertices.len(), 2 * len);
            assert!((0..len).all(|i| vertices[2 * i] == [i as f32; 2]));
            let failed = Faulty {
                len,
                error: Some(30_000),
                panic: None,
            };
            let e = run_watched(failed, held).expect("no panic");
            assert!(matches!(e, Err(Error::InvalidArgument(m)) if m == "segment 30000"));
            // A panic ends the call (resumed); before it, or with an error before
            // it in the batch (whose chunk the panic's may never be counted
            // after), the error.
            for (error, panic) in [(None, 3_000), (None, 39_000), (Some(39_000), 3_000)] {
                let faulty = Faulty {
                    len,
                    error,
                    panic: Some(panic),
                };
                assert!(run_watched(faulty, held).is_err(), "{error:?} {panic}");
            }
            let faulty = Faulty {
                len,
                error: Some(3_000),
                panic: Some(39_000),
            };
            if let Ok(e) = run_watched(faulty, held) {
                assert!(matches!(e, Err(Error::InvalidArgument(m)) if m == "segment 3000"));
            }
        }
    }
}
