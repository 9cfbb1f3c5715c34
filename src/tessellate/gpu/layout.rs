//! GPU-side structs (mirrors of `shaders/common.wgsl`) and the packing of a batch
//! into them.

use crate::curve::Curve;
use crate::error::{Error, Result};
use crate::tessellate::{MAX_DEGREE, Segment, Subdivision, TessellationOptions, budget};
use bytemuck::{Pod, Zeroable};

/// WGSL `Segment`: a prepared segment's header ([`budget::Prepared`]): the origin
/// its control points are relative to, where they start in the points array, its
/// end points as written, its degree.
///
/// [`budget::Prepared`]: crate::tessellate::budget::Prepared
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSegment {
    /// Local origin (the f32 centre of the control points' bounding box).
    pub origin: [f32; 3],
    /// Index of the first control point in the points array.
    pub first_point: u32,
    /// The first vertex: `P0` rounded to f32.
    pub start: [f32; 3],
    /// Bits 0..7: the degree (1–7).
    pub info: u32,
    /// The last vertex: `Pn` rounded to f32.
    pub end: [f32; 3],
    /// Padding to 48 bytes.
    pub _pad: u32,
}

/// WGSL `Params`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuParams {
    /// Segments in this chunk.
    pub segment_count: u32,
    /// Added to every range's `first`.
    pub vertex_base: u32,
    /// 0 = pow2, 1 = exact.
    pub mode: u32,
    /// Highest level allowed.
    pub max_level: u32,
    /// Tolerance in f32.
    pub tolerance: f32,
    /// Vertex total of the window (per-vertex emit only).
    pub vertex_total: u32,
    /// Emit: the window's first segment within the chunk.
    pub segment_start: u32,
    /// Emit: the window's first vertex within the chunk.
    pub vertex_start: u32,
}

/// WGSL `Range`: first vertex, count, level, padding.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuRange {
    /// First vertex (chunk base included).
    pub first: u32,
    /// Vertex count.
    pub count: u32,
    /// Pow2 level.
    pub level: u32,
    /// Padding.
    pub _pad: u32,
}

/// WGSL `ScanParams`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ScanParams {
    /// Number of values in this level.
    pub n: u32,
    /// Padding to 16 bytes (uniform buffers).
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// WGSL `Status` (count.wgsl): vertex total, least exceeding segment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuStatus {
    /// Total vertices of the chunk.
    pub total: u32,
    /// Least index of a segment over max_level, `u32::MAX` if none.
    pub first_exceeding: u32,
    /// Least index of a segment whose f32 error bound reaches the tolerance,
    /// `u32::MAX` if none.
    pub first_too_fine: u32,
    /// The largest vertex count of one segment.
    pub max_count: u32,
}

/// A batch (or a chunk of one) packed for upload.
#[derive(Debug, Default)]
pub struct Packed {
    /// One header per segment.
    pub segments: Vec<GpuSegment>,
    /// Bézier control points relative to their segment's origin, `w = 0`.
    pub points: Vec<[f32; 4]>,
}

/// Packs `segments` in their prepared form ([`budget::prepare`]: degree ≤ 7,
/// finite, within f32 range; Hermite as cubic Bézier); `index_base` is the index
/// of `segments[0]` in the caller's batch, for errors. On an invalid segment the
/// error is the first one in batch order.
///
/// [`budget::prepare`]: crate::tessellate::budget::prepare
/// Large batches are packed on all cores (the GPU waits for them anyway).
pub fn pack(segments: &[Segment], index_base: usize, out: &mut Packed) -> Result<()> {
    // Where each part's geometry starts: parts are cut by segment count, and the
    // points are counted up front so that every part writes its own slices.
    let threads = if segments.len() >= 1 << 16 {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(8))
    } else {
        1
    };
    let part = segments.len().div_ceil(threads).max(1);
    let mut point_starts = vec![0usize];
    for chunk in segments.chunks(part) {
        let points: usize = chunk.iter().map(packed_points).sum();
        point_starts.push(point_starts[point_starts.len() - 1] + points);
    }
    out.segments.clear();
    out.points.clear();
    out.segments.resize(segments.len(), GpuSegment::zeroed());
    out.points
        .resize(point_starts[point_starts.len() - 1], [0.0; 4]);
    let mut segment_slices = out.segments.chunks_mut(part);
    let mut rest = out.points.as_mut_slice();
    let mut jobs = Vec::new();
    for (k, chunk) in segments.chunks(part).enumerate() {
        let (points, tail) = rest.split_at_mut(point_starts[k + 1] - point_starts[k]);
        rest = tail;
        let headers = segment_slices.next().unwrap_or_default();
        jobs.push((
            chunk,
            index_base + k * part,
            point_starts[k],
            headers,
            points,
        ));
    }
    if jobs.len() == 1 {
        let (chunk, base, first, headers, points) = jobs.pop().unwrap_or_default();
        return pack_into(chunk, base, first, headers, points);
    }
    let results: Vec<Result<()>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .into_iter()
            .map(|(chunk, base, first, headers, points)| {
                scope.spawn(move || pack_into(chunk, base, first, headers, points))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Error::InvalidArgument("packing failed".into())))
            })
            .collect()
    });
    // The first error in batch order.
    results.into_iter().collect()
}

/// How many control points a segment takes in the points array.
pub fn packed_points(segment: &Segment) -> usize {
    match segment {
        Segment::Bezier(b) => b.degree().min(MAX_DEGREE) + 1,
        Segment::Hermite(_) => 4,
    }
}

/// Packs `segments` into `headers` (one each) and `points` (their control points,
/// the first at index `first_point` of the whole points array).
fn pack_into(
    segments: &[Segment],
    index_base: usize,
    first_point: usize,
    headers: &mut [GpuSegment],
    points: &mut [[f32; 4]],
) -> Result<()> {
    let mut next = 0usize;
    for (i, (s, header)) in segments.iter().zip(headers.iter_mut()).enumerate() {
        let p = budget::prepare(s).map_err(|e| Error::Segment {
            segment: index_base + i,
            source: Box::new(e),
        })?;
        let n = p.degree + 1;
        for (slot, q) in points[next..next + n].iter_mut().zip(&p.points) {
            *slot = [q[0], q[1], q[2], 0.0];
        }
        *header = GpuSegment {
            origin: p.origin,
            first_point: (first_point + next) as u32,
            start: p.start,
            info: p.degree as u32,
            end: p.end,
            _pad: 0,
        };
        next += n;
    }
    Ok(())
}

/// The uniform parameters of one chunk.
pub fn params(options: &TessellationOptions, segment_count: u32, vertex_base: u32) -> GpuParams {
    GpuParams {
        segment_count,
        vertex_base,
        mode: match options.subdivision {
            Subdivision::Pow2 => 0,
            Subdivision::Exact => 1,
        },
        max_level: options.max_level,
        tolerance: budget::tolerance_f32(options.tolerance),
        vertex_total: 0,
        segment_start: 0,
        vertex_start: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tessellate::gpu::shaders;

    fn module(source: &str) -> naga::Module {
        naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)))
    }

    #[test]
    fn every_shader_parses_and_validates() {
        for (name, source) in shaders::ALL {
            let m = module(source);
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&m)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        }
    }

    /// Offset of every member of the WGSL struct `name`, by naga's layouter, with
    /// the struct's size.
    fn wgsl_layout(source: &str, name: &str) -> (Vec<(String, u32)>, u32) {
        let m = module(source);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(m.to_ctx()).unwrap();
        let (handle, ty) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is not a struct");
        };
        let offsets = members
            .iter()
            .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
            .collect();
        (offsets, layouter[handle].size)
    }

    /// Asserts that the WGSL struct has exactly these members at these offsets and
    /// the Rust struct's size.
    fn assert_layout(source: &str, name: &str, rust_size: usize, rust: &[(&str, usize)]) {
        let (members, size) = wgsl_layout(source, name);
        assert_eq!(size as usize, rust_size, "{name}: size");
        let want: Vec<(String, u32)> = rust
            .iter()
            .map(|(n, o)| (n.to_string(), *o as u32))
            .collect();
        assert_eq!(members, want, "{name}: members and offsets");
    }

    #[test]
    fn rust_structs_match_wgsl_layout_field_by_field() {
        use std::mem::{offset_of, size_of};
        assert_layout(
            shaders::COUNT,
            "Segment",
            size_of::<GpuSegment>(),
            &[
                ("origin", offset_of!(GpuSegment, origin)),
                ("first_point", offset_of!(GpuSegment, first_point)),
                ("start", offset_of!(GpuSegment, start)),
                ("info", offset_of!(GpuSegment, info)),
                ("end", offset_of!(GpuSegment, end)),
                ("_pad", offset_of!(GpuSegment, _pad)),
            ],
        );
        assert_layout(
            shaders::COUNT,
            "Params",
            size_of::<GpuParams>(),
            &[
                ("segment_count", offset_of!(GpuParams, segment_count)),
                ("vertex_base", offset_of!(GpuParams, vertex_base)),
                ("mode", offset_of!(GpuParams, mode)),
                ("max_level", offset_of!(GpuParams, max_level)),
                ("tolerance", offset_of!(GpuParams, tolerance)),
                ("vertex_total", offset_of!(GpuParams, vertex_total)),
                ("segment_start", offset_of!(GpuParams, segment_start)),
                ("vertex_start", offset_of!(GpuParams, vertex_start)),
            ],
        );
        assert_layout(
            shaders::EMIT,
            "Range",
            size_of::<GpuRange>(),
            &[
                ("first", offset_of!(GpuRange, first)),
                ("count", offset_of!(GpuRange, count)),
                ("level", offset_of!(GpuRange, level)),
                ("_pad", offset_of!(GpuRange, _pad)),
            ],
        );
        assert_layout(
            shaders::COUNT,
            "Status",
            size_of::<GpuStatus>(),
            &[
                ("total", offset_of!(GpuStatus, total)),
                ("first_exceeding", offset_of!(GpuStatus, first_exceeding)),
                ("first_too_fine", offset_of!(GpuStatus, first_too_fine)),
                ("max_count", offset_of!(GpuStatus, max_count)),
            ],
        );
        assert_layout(
            shaders::SCAN,
            "ScanParams",
            size_of::<ScanParams>(),
            &[
                ("n", offset_of!(ScanParams, n)),
                ("_pad0", offset_of!(ScanParams, _pad0)),
                ("_pad1", offset_of!(ScanParams, _pad1)),
                ("_pad2", offset_of!(ScanParams, _pad2)),
            ],
        );
    }

    #[test]
    fn packing_is_relative_to_the_box_centre() {
        use crate::{Bezier, Hermite};
        use glam::DVec3;
        let b = Bezier::from_2d(&[[1e5, 1e5], [1e5 + 0.5, 1e5 + 0.25]]).unwrap();
        let h = Hermite::new(
            DVec3::splat(3.0),
            DVec3::splat(4.0),
            DVec3::X * 3.0,
            DVec3::Y * 3.0,
        );
        let mut p = Packed::default();
        pack(&[b.into(), h.into()], 0, &mut p).unwrap();
        assert_eq!(p.segments[0].origin, [1e5 + 0.25, 1e5 + 0.125, 0.0]);
        assert_eq!(p.segments[0].start, [1e5, 1e5, 0.0]);
        assert_eq!(p.segments[0].end, [1e5 + 0.5, 1e5 + 0.25, 0.0]);
        assert_eq!(p.points[1], [0.25, 0.125, 0.0, 0.0]);
        // Hermite as its cubic Bézier form (3,3,3), (4,3,3), (4,3,4)... relative.
        assert_eq!(p.segments[1].info, 3);
        assert_eq!(p.segments[1].first_point, 2);
        assert_eq!(p.segments[1].start, [3.0, 3.0, 3.0]);
        assert_eq!(p.segments[1].end, [4.0, 4.0, 4.0]);
        assert_eq!(p.points.len(), 6);
        let huge = Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap();
        assert!(matches!(
            pack(&[huge.into()], 7, &mut p),
            Err(Error::Segment { segment: 7, .. })
        ));
    }

    #[test]
    fn parallel_packing_matches_and_reports_the_first_error() {
        use crate::Bezier;
        use glam::DVec3;
        // Mixed degrees, so that the parts' point offsets differ from their segment
        // offsets; enough segments for several threads.
        let mut segments: Vec<Segment> = (0..100_000)
            .map(|i| {
                let n = 1 + i % 7;
                let pts = (0..=n)
                    .map(|k| DVec3::new(i as f64, k as f64, 0.5))
                    .collect();
                Bezier::new(pts).unwrap().into()
            })
            .collect();
        let mut p = Packed::default();
        pack(&segments, 0, &mut p).unwrap();
        let mut next = 0u32;
        for (i, (s, h)) in segments.iter().zip(&p.segments).enumerate() {
            assert_eq!(h.first_point, next, "segment {i}");
            let n = s.degree() as f32;
            assert_eq!(h.origin, [i as f32, n / 2.0, 0.5]);
            assert_eq!(p.points[next as usize], [0.0, -n / 2.0, 0.0, 0.0]);
            next += s.degree() as u32 + 1;
        }
        assert_eq!(p.points.len(), next as usize);
        let far = || -> Segment { Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap().into() };
        segments[90_000] = far();
        segments[70_000] = far();
        assert!(matches!(
            pack(&segments, 5, &mut p),
            Err(Error::Segment {
                segment: 70_005,
                ..
            })
        ));
    }
}
