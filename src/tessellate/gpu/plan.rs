//! The planning of a GPU tessellation as plain arithmetic, testable without a
//! device: chunks of a batch, the scan of the vertex counts as the shader computes
//! it (the u32 mirror of `shaders/scan.wgsl`, as vello keeps CPU mirrors of its
//! shaders), and the windows a chunk is emitted in when its vertices exceed one
//! buffer.

use std::ops::Range;

/// The scan's saturation value: a sum that reaches it tells the host the chunk's
/// total does not fit (the chunk is split).
pub const SATURATE: u32 = 0x8000_0000;

/// Values per block of the scan.
pub const SCAN_BLOCK: u64 = 1024;

/// `a + b` as `scan.wgsl`'s `add_saturating`: clamped to [`SATURATE`], tested
/// before adding, so that it never wraps.
pub fn add_saturating(a: u32, b: u32) -> u32 {
    let (x, y) = (a.min(SATURATE), b.min(SATURATE));
    if x >= SATURATE - y { SATURATE } else { x + y }
}

/// The sizes of the scan levels for `n` values: `n`, then the block sums of each
/// level, down to the single total (always at least two levels).
pub fn scan_level_sizes(n: u64) -> Vec<u64> {
    let mut sizes = vec![n];
    loop {
        let next = sizes[sizes.len() - 1].div_ceil(SCAN_BLOCK).max(1);
        sizes.push(next);
        if next == 1 {
            return sizes;
        }
    }
}

/// The exclusive scan of `counts` and the total as the GPU computes them: every
/// offset is the saturating prefix sum — min(exact prefix, [`SATURATE`]), whatever
/// the order of the additions, since saturating addition of values at most
/// `SATURATE` is associative — and the total is [`SATURATE`] when the sum reaches
/// it (the offsets are then unusable).
pub fn scan_mirror(counts: &[u32]) -> (Vec<u32>, u32) {
    let mut total = 0u32;
    let offsets = counts
        .iter()
        .map(|&c| {
            let o = total;
            total = add_saturating(total, c);
            o
        })
        .collect();
    (offsets, total)
}

/// The chunks of a batch: consecutive ranges of at most `max_segments` segments
/// whose control points (`points(i)` for segment i, at most `most` each) fit
/// `max_points`. When `max_segments` of the most points fit, every chunk but the
/// last has `max_segments` and no segment is read (a pass over a large batch costs
/// milliseconds).
pub fn plan_chunks(
    len: usize,
    points: impl Fn(usize) -> usize,
    most: usize,
    max_segments: usize,
    max_points: usize,
) -> Vec<Range<usize>> {
    let max_segments = max_segments.max(1);
    if max_segments.saturating_mul(most) <= max_points {
        return (0..len)
            .step_by(max_segments)
            .map(|start| start..(start + max_segments).min(len))
            .collect();
    }
    let mut chunks = Vec::new();
    let mut start = 0;
    while start < len {
        let mut end = start;
        let mut used = 0;
        while end < len && end - start < max_segments {
            let n = points(end);
            if used + n > max_points && end > start {
                break;
            }
            used += n;
            end += 1;
        }
        chunks.push(start..end);
        start = end;
    }
    chunks
}

/// One window of a counted chunk: segments `segments` (within the chunk) whose
/// vertices start at `first_vertex` (within the chunk) and number `vertices`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Window {
    /// The segments, indices within the chunk.
    pub segments: Range<usize>,
    /// The first vertex, within the chunk.
    pub first_vertex: u64,
    /// The vertices of the window.
    pub vertices: u64,
}

/// Cuts a chunk whose scanned `offsets` (exclusive, one per segment) end at `total`
/// into windows of whole segments of at most `capacity` vertices each; `Err` names
/// the first segment (within the chunk) that alone needs more, with its count.
pub fn plan_windows(
    offsets: &[u32],
    total: u64,
    capacity: u64,
) -> Result<Vec<Window>, (usize, u64)> {
    let n = offsets.len();
    let end_of = |s: usize| if s < n { offsets[s] as u64 } else { total };
    let mut windows = Vec::new();
    let mut s0 = 0;
    while s0 < n {
        let first = offsets[s0] as u64;
        let limit = first + capacity;
        // the segments after s0 that start at or before the limit
        let within = offsets[s0 + 1..].partition_point(|&o| o as u64 <= limit);
        let s1 = if s0 + 1 + within == n && total <= limit {
            n
        } else {
            s0 + within
        };
        if s1 == s0 {
            return Err((s0, end_of(s0 + 1) - first));
        }
        windows.push(Window {
            segments: s0..s1,
            first_vertex: first,
            vertices: end_of(s1) - first,
        });
        s0 = s1;
    }
    Ok(windows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_scan(counts: &[u32]) -> (Vec<u32>, u64) {
        let mut total = 0u64;
        let offsets = counts
            .iter()
            .map(|&c| {
                let o = total as u32;
                total += c as u64;
                o
            })
            .collect();
        (offsets, total)
    }

    #[test]
    fn saturating_addition_never_wraps() {
        assert_eq!(add_saturating(SATURATE, SATURATE), SATURATE);
        assert_eq!(add_saturating(SATURATE - 1, 1), SATURATE);
        assert_eq!(add_saturating(SATURATE - 2, 1), SATURATE - 1);
        assert_eq!(add_saturating(u32::MAX, 0), SATURATE);
        assert_eq!(add_saturating(3, 4), 7);
    }

    #[test]
    fn the_mirror_is_the_prefix_sum_below_saturation() {
        let mut x = 12345u64;
        for n in [0usize, 1, 2, 255, 256, 257, 1000, 65_536, 65_537, 70_001] {
            let counts: Vec<u32> = (0..n)
                .map(|_| {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    2 + (x >> 40) as u32 % 5000
                })
                .collect();
            let (offsets, total) = scan_mirror(&counts);
            let (want, want_total) = exact_scan(&counts);
            assert_eq!(total as u64, want_total, "n = {n}");
            assert_eq!(offsets, want, "n = {n}");
        }
    }

    #[test]
    fn the_mirror_saturates_instead_of_wrapping() {
        // 2^24 + 1 vertices each (level 24): 128 of them pass 2^31; 256 would make
        // 2^31 + 2^31 in one block, 65,536 of them 2^40 in all.
        for n in [128usize, 129, 256, 300, 65_536] {
            let counts = vec![(1u32 << 24) + 1; n];
            let (_, total) = scan_mirror(&counts);
            assert_eq!(total, SATURATE, "n = {n}");
        }
        let counts = vec![(1u32 << 24) + 1; 127];
        assert_eq!(scan_mirror(&counts).1 as u64, 127 * ((1u64 << 24) + 1));
    }

    #[test]
    fn chunks_respect_both_limits() {
        let points = |i: usize| 2 + i % 7;
        // 100 segments of up to 8 points do not always fit 300: walked; 800 always
        // do: the shortcut, the same chunks as the walk gives.
        for (max_points, walked) in [(300, true), (800, false)] {
            let chunks = plan_chunks(1000, points, 8, 100, max_points);
            assert_eq!(chunks[0].start, 0);
            assert_eq!(chunks.last().unwrap().end, 1000);
            for w in chunks.windows(2) {
                assert_eq!(w[0].end, w[1].start);
            }
            for c in &chunks {
                assert!(c.len() <= 100 && !c.is_empty());
                assert!(c.clone().map(points).sum::<usize>() <= max_points);
            }
            assert_eq!(chunks.len() > 10, walked);
            if !walked {
                let walk = plan_chunks(1000, points, usize::MAX, 100, max_points);
                assert_eq!(chunks, walk);
            }
        }
        assert!(plan_chunks(0, points, 8, 10, 10).is_empty());
        assert!(plan_chunks(0, points, 8, 10, 1000).is_empty());
    }

    #[test]
    fn windows_cover_the_chunk_in_whole_segments() {
        let counts: Vec<u32> = (0..500).map(|i| 2 + (i * 37 % 101)).collect();
        let (offsets, total) = exact_scan(&counts);
        for capacity in [102u64, 150, 1000, 20_000, 1 << 30] {
            let windows = plan_windows(&offsets, total, capacity).unwrap();
            let mut next = 0;
            let mut vertices = 0;
            for w in &windows {
                assert_eq!(w.segments.start, next);
                assert!(w.vertices <= capacity);
                assert_eq!(
                    w.vertices,
                    w.segments.clone().map(|s| counts[s] as u64).sum::<u64>()
                );
                assert_eq!(w.first_vertex, vertices);
                next = w.segments.end;
                vertices += w.vertices;
            }
            assert_eq!((next, vertices), (500, total));
        }
        // A segment larger than a buffer is named.
        let big = [10u32, 500, 10];
        let (offsets, total) = exact_scan(&big);
        assert_eq!(plan_windows(&offsets, total, 100), Err((1, 500)));
    }

    #[test]
    fn a_saturated_chunk_halves_until_each_part_is_counted() {
        // The host's recursion on synthetic counts: halve while the mirror
        // saturates, then window each part; every segment lands in exactly one
        // window, none above capacity, the parts' totals sum to the exact total.
        let counts: Vec<u32> = (0..400)
            .map(|i| if i % 3 == 0 { (1 << 24) + 1 } else { 1 << 20 })
            .collect();
        let capacity = 1u64 << 25;
        fn walk(counts: &[u32], base: usize, capacity: u64, out: &mut Vec<(usize, u64)>) {
            let (offsets, total) = scan_mirror(counts);
            if total == SATURATE {
                let mid = counts.len() / 2;
                walk(&counts[..mid], base, capacity, out);
                walk(&counts[mid..], base + mid, capacity, out);
                return;
            }
            for w in plan_windows(&offsets, total as u64, capacity).unwrap() {
                for s in w.segments {
                    out.push((base + s, counts[s] as u64));
                }
            }
        }
        let mut seen = Vec::new();
        walk(&counts, 0, capacity, &mut seen);
        assert_eq!(seen.len(), 400);
        assert!(
            seen.iter()
                .enumerate()
                .all(|(i, (s, c))| *s == i && *c == counts[i] as u64)
        );
    }
}
