//! The CPU tessellator in f64: the oracle for the GPU one. Its passes mirror the
//! GPU's (count, scan, emit) with the same names and the same counts.

use super::{
    Segment, SegmentRange, Subdivision, Tessellation, TessellationOptions, level_for, pieces_for,
};
use crate::error::{Error, Result};

/// Count pass: the level and vertex count of one segment from the bound on
/// `max|Q''|` ([`Segment::max_second_derivative`]), or the level it would need when
/// that exceeds `max_level`.
pub(crate) fn count(segment: &Segment, options: &TessellationOptions) -> Result<(u32, u32), u32> {
    let m = segment.max_second_derivative();
    let level = level_for(m, options.tolerance);
    match options.subdivision {
        Subdivision::Pow2 => {
            if level > options.max_level {
                Err(level)
            } else {
                Ok((level, (1u32 << level) + 1))
            }
        }
        Subdivision::Exact => {
            let pieces = pieces_for(m, options.tolerance);
            if pieces > 1u64 << options.max_level {
                Err(level)
            } else {
                Ok((level, pieces as u32 + 1))
            }
        }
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

/// Emit pass: the vertices of one segment, `t_k = k / (count − 1)`, in f64 rounded
/// to f32 once.
pub(crate) fn emit(segment: &Segment, count: u32, out: &mut Vec<[f32; 4]>) {
    let pieces = (count - 1) as f64;
    for k in 0..count {
        let t = k as f64 / pieces;
        let p = segment.eval(t);
        out.push([p.x as f32, p.y as f32, p.z as f32, t as f32]);
    }
}

/// Tessellates a batch on the CPU in f64: every segment sampled uniformly at its own
/// level (pow2) or piece count (exact), vertices in input order.
pub fn tessellate_cpu(segments: &[Segment], options: &TessellationOptions) -> Result<Tessellation> {
    options.validate()?;
    let mut ranges = Vec::with_capacity(segments.len());
    for (i, s) in segments.iter().enumerate() {
        s.validate().map_err(|e| Error::Segment {
            segment: i,
            source: Box::new(e),
        })?;
        let (level, count) = count(s, options).map_err(|needed| Error::LevelExceeded {
            segment: i,
            needed,
            max_level: options.max_level,
        })?;
        ranges.push(SegmentRange {
            first: 0,
            count,
            level,
        });
    }
    let total = scan(&mut ranges);
    if total > u32::MAX as u64 {
        return Err(Error::LimitExceeded(format!(
            "the batch needs {total} vertices, more than a u32 index addresses"
        )));
    }
    let mut vertices = Vec::with_capacity(total as usize);
    for (s, r) in segments.iter().zip(&ranges) {
        emit(s, r.count, &mut vertices);
    }
    Ok(Tessellation {
        vertices,
        segments: ranges,
    })
}
