//! The CPU tessellator in f64: the oracle for the GPU one. Its passes mirror the
//! GPU's (count, scan, emit) with the same names and the same counts: the count
//! from the same f32 form of each segment ([`budget::prepare`]) with the same
//! bound, the scan in u64, the emit from the f64 curve rounded to f32 once.

use super::budget::{self, CountFailure, Prepared};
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
    let p = budget::prepare(segment).map_err(|e| Error::Segment {
        segment: index,
        source: Box::new(e),
    })?;
    let (level, count) = budget::count(&p, options).map_err(|f| count_error(index, f, options))?;
    Ok((p, level, count))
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

/// The error for a batch over its vertex budget; the largest segments from the
/// count pass's mirror (on the error path only).
pub(crate) fn over_budget(
    segments: &[Segment],
    options: &TessellationOptions,
    vertices: u64,
) -> Error {
    Error::VertexBudget {
        vertices,
        max_vertices: options.max_vertices,
        largest: largest(segments.iter().enumerate().filter_map(|(i, s)| {
            prepare_and_count(i, s, options)
                .ok()
                .map(|(_, _, c)| (i, c))
        })),
    }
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
/// (in batch order) that is invalid or cannot be counted is the error.
pub fn tessellate_cpu(segments: &[Segment], options: &TessellationOptions) -> Result<Tessellation> {
    options.validate()?;
    let mut ranges = Vec::with_capacity(segments.len());
    for (i, s) in segments.iter().enumerate() {
        let (_, level, count) = prepare_and_count(i, s, options)?;
        ranges.push(SegmentRange {
            first: 0,
            count,
            level,
        });
    }
    let total = scan(&mut ranges);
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
    let mut vertices = Vec::with_capacity(total as usize);
    for (s, r) in segments.iter().zip(&ranges) {
        budget::emit_cpu(s, r.count, &mut vertices);
    }
    Ok(Tessellation {
        vertices,
        segments: ranges,
    })
}
