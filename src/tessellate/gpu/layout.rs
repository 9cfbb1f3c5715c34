//! GPU-side structs (mirrors of `shaders/common.wgsl`) and the packing of a batch
//! into them.

use bytemuck::{Pod, Zeroable};
use glam::DVec3;

use crate::error::{Error, Result};
use crate::tessellate::{MAX_DEGREE, Segment, Subdivision, TessellationOptions};

/// WGSL `Segment`: origin (the f32 rounding of the first geometry vector), where
/// its geometry starts in the points array, degree and kind.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSegment {
    /// Local origin; geometry is stored relative to it.
    pub origin: [f32; 3],
    /// Index of the first geometry vector in the points array.
    pub first_point: u32,
    /// Bits 0..7 degree, bit 8 set for Hermite.
    pub info: u32,
    /// Padding to 32 bytes (WGSL struct alignment 16).
    pub _pad: [u32; 3],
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
    pub _pad: [u32; 3],
}

/// WGSL `Status` (count.wgsl): vertex total, least exceeding segment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuStatus {
    /// Total vertices of the chunk.
    pub total: u32,
    /// Least index of a segment over max_level, `u32::MAX` if none.
    pub first_exceeding: u32,
    /// Padding.
    pub _pad: [u32; 2],
}

/// Bit 8 of `GpuSegment::info`.
pub const HERMITE_KIND: u32 = 256;

/// A batch (or a chunk of one) packed for upload.
#[derive(Debug, Default)]
pub struct Packed {
    /// One header per segment.
    pub segments: Vec<GpuSegment>,
    /// Geometry vectors relative to their segment's origin, `w = 0`.
    pub points: Vec<[f32; 4]>,
}

/// Packs `segments`, checking each (degree ≤ 7, finite, within f32 range);
/// `index_base` is the index of `segments[0]` in the caller's batch, for errors.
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
        let points: usize = chunk.iter().map(|s| s.degree().min(MAX_DEGREE) + 1).sum();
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

/// Packs `segments` into `headers` (one each) and `points` (their geometry, the
/// first at index `first_point` of the whole points array).
fn pack_into(
    segments: &[Segment],
    index_base: usize,
    first_point: usize,
    headers: &mut [GpuSegment],
    points: &mut [[f32; 4]],
) -> Result<()> {
    let mut geometry = [DVec3::ZERO; MAX_DEGREE + 1];
    let mut next = 0usize;
    for (i, (s, header)) in segments.iter().zip(headers.iter_mut()).enumerate() {
        let fail = |e: Error| Error::Segment {
            segment: index_base + i,
            source: Box::new(e),
        };
        s.validate().map_err(fail)?;
        let n = s.geometry_into(&mut geometry);
        // Hermite tangents are vectors: only the points take the origin off.
        let origin = geometry[0].as_vec3();
        let origin64 = origin.as_dvec3();
        let hermite = matches!(s, Segment::Hermite(_));
        for (k, g) in geometry[..n].iter().enumerate() {
            let local = if hermite && k >= 2 { *g } else { *g - origin64 };
            let v = local.as_vec3();
            if !v.is_finite() {
                return Err(fail(Error::InvalidArgument(format!(
                    "geometry vector {k} is outside the f32 range"
                ))));
            }
            points[next + k] = [v.x, v.y, v.z, 0.0];
        }
        let kind = if hermite { HERMITE_KIND } else { 0 };
        *header = GpuSegment {
            origin: origin.to_array(),
            first_point: (first_point + next) as u32,
            info: (n as u32 - 1) | kind,
            _pad: [0; 3],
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
        tolerance: options.tolerance as f32,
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

    /// Size of the WGSL struct `name` in `source`, by naga's layouter.
    fn wgsl_size(source: &str, name: &str) -> u32 {
        let m = module(source);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(m.to_ctx()).unwrap();
        let (handle, _) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no struct {name}"));
        layouter[handle].size
    }

    #[test]
    fn rust_structs_match_wgsl_layout() {
        use std::mem::size_of;
        assert_eq!(
            size_of::<GpuSegment>() as u32,
            wgsl_size(shaders::COUNT, "Segment")
        );
        assert_eq!(
            size_of::<GpuParams>() as u32,
            wgsl_size(shaders::COUNT, "Params")
        );
        assert_eq!(
            size_of::<GpuRange>() as u32,
            wgsl_size(shaders::EMIT, "Range")
        );
        assert_eq!(
            size_of::<GpuStatus>() as u32,
            wgsl_size(shaders::COUNT, "Status")
        );
        assert_eq!(
            size_of::<ScanParams>() as u32,
            wgsl_size(shaders::SCAN, "ScanParams")
        );
        // The origin is a vec3 followed by a u32 in its padding: offsets 0 and 12.
        assert_eq!(std::mem::offset_of!(GpuSegment, first_point), 12);
        assert_eq!(std::mem::offset_of!(GpuSegment, info), 16);
    }

    #[test]
    fn packing_is_relative_to_the_first_point() {
        use crate::{Bezier, Hermite};
        let b = Bezier::from_2d(&[[1e5, 1e5], [1e5 + 0.5, 1e5 + 0.25]]).unwrap();
        let h = Hermite::new(DVec3::splat(3.0), DVec3::splat(4.0), DVec3::X, DVec3::Y);
        let mut p = Packed::default();
        pack(&[b.into(), h.into()], 0, &mut p).unwrap();
        assert_eq!(p.segments[0].origin, [1e5, 1e5, 0.0]);
        assert_eq!(p.points[1], [0.5, 0.25, 0.0, 0.0]);
        assert_eq!(p.segments[1].info, 3 | HERMITE_KIND);
        assert_eq!(p.segments[1].first_point, 2);
        // Tangents are vectors: not shifted by the origin.
        assert_eq!(p.points[4], [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(p.points[3], [1.0, 1.0, 1.0, 0.0]);
        let huge = Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap();
        assert!(matches!(
            pack(&[huge.into()], 7, &mut p),
            Err(Error::Segment { segment: 7, .. })
        ));
    }

    #[test]
    fn parallel_packing_matches_and_reports_the_first_error() {
        use crate::Bezier;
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
            assert_eq!(h.origin, [i as f32, 0.0, 0.5]);
            assert_eq!(p.points[(next + 1) as usize], [0.0, 1.0, 0.0, 0.0]);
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
