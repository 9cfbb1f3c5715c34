//! GPU tessellator against the f64 CPU reference, on lavapipe in CI.
//!
//! One device for the whole binary (llvmpipe can deadlock when many are created at
//! once). With `CI=true` a missing adapter fails every test instead of skipping.

use std::sync::OnceLock;

use casteljau::tessellate::gpu::{EmitMapping, GpuContext, GpuTessellator};
use casteljau::{
    Bezier, Error, Hermite, Segment, Subdivision, TessellationOptions, level_for, pieces_for,
    tessellate_cpu,
};
use glam::DVec3;

mod common;
use common::rng::Rng;
use common::{assert_matches, assert_within_tolerance};

fn gpu() -> Option<&'static GpuTessellator> {
    static GPU: OnceLock<Option<GpuTessellator>> = OnceLock::new();
    GPU.get_or_init(|| match GpuTessellator::from_env() {
        Ok(g) => Some(g),
        Err(e) => {
            if std::env::var("CI").is_ok_and(|v| v == "true") {
                panic!("CI=true but no GPU adapter works: {e}");
            }
            eprintln!("skipping GPU tests: {e}");
            None
        }
    })
    .as_ref()
}

// ---------------------------------------------------------------- random batches

/// A random segment: Bézier of degree 1–7 or Hermite, 2D or 3D, extent `scale`,
/// placed at `offset`.
fn random_segment(rng: &mut Rng, scale: f64, offset: f64) -> Segment {
    let planar = rng.below(2) == 0;
    let point = |rng: &mut Rng| {
        DVec3::new(
            offset + rng.range(-scale, scale),
            offset + rng.range(-scale, scale),
            if planar {
                0.0
            } else {
                offset + rng.range(-scale, scale)
            },
        )
    };
    if rng.below(8) == 0 {
        let (p0, p1) = (point(rng), point(rng));
        let tangent = |rng: &mut Rng| {
            DVec3::new(
                rng.range(-3.0, 3.0) * scale,
                rng.range(-3.0, 3.0) * scale,
                if planar {
                    0.0
                } else {
                    rng.range(-3.0, 3.0) * scale
                },
            )
        };
        let (t0, t1) = (tangent(rng), tangent(rng));
        Segment::Hermite(Hermite::new(p0, p1, t0, t1))
    } else {
        let n = 1 + rng.below(7) as usize;
        Segment::Bezier(Bezier::new((0..=n).map(|_| point(rng)).collect()).unwrap())
    }
}

fn random_batch(seed: u64, count: usize) -> Vec<Segment> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|_| {
            let scale = 10f64.powf(rng.range(-2.0, 3.0));
            let offset = if rng.below(4) == 0 {
                rng.range(-1e4, 1e4)
            } else {
                0.0
            };
            random_segment(&mut rng, scale, offset)
        })
        .collect()
}

fn options(tolerance: f64, subdivision: Subdivision) -> TessellationOptions {
    TessellationOptions::new(tolerance)
        .unwrap()
        .with_subdivision(subdivision)
}

// ---------------------------------------------------------------- tests

#[test]
fn random_batches_match_the_reference() {
    let Some(gpu) = gpu() else { return };
    let mut ties = 0;
    for (seed, tolerance) in [(1, 0.25), (2, 0.01), (3, 1.0), (4, 1e-3)] {
        let segments = random_batch(seed, 3000);
        for mode in [Subdivision::Pow2, Subdivision::Exact] {
            let opts = options(tolerance, mode);
            let g = gpu.tessellate(&segments, &opts).unwrap();
            let c = tessellate_cpu(&segments, &opts).unwrap();
            ties += assert_matches(&segments, &opts, &g, &c);
            assert_within_tolerance(&segments, &g, tolerance);
            assert_within_tolerance(&segments, &c, tolerance);
        }
    }
    eprintln!("level/count ties at a boundary: {ties}");
}

#[test]
fn every_emit_mapping_gives_the_same_vertices() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(7, 2000);
    let opts = options(0.1, Subdivision::Exact);
    let reference = gpu.tessellate(&segments, &opts).unwrap();
    for mapping in [EmitMapping::Grouped, EmitMapping::PerVertex] {
        let other = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_mapping(mapping);
        let t = other.tessellate(&segments, &opts).unwrap();
        assert_eq!(t.segments, reference.segments, "{mapping:?}");
        assert_eq!(t.vertices, reference.vertices, "{mapping:?}");
    }
}

#[test]
fn resident_output_reads_back_the_same() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(11, 1500);
    let opts = options(0.25, Subdivision::Pow2);
    let resident = gpu.tessellate_resident(&segments, &opts).unwrap();
    let direct = gpu.tessellate(&segments, &opts).unwrap();
    assert_eq!(resident.segment_count, segments.len());
    assert_eq!(resident.vertex_count, direct.vertices.len() as u64);
    assert!(
        resident.chunks[0]
            .vertices
            .usage()
            .contains(wgpu::BufferUsages::VERTEX)
    );
    assert_eq!(gpu.read_resident(&resident).unwrap(), direct);
    // Handed back, the buffers are written again by the next resident call (a
    // tessellator of its own: its pool is not shared with the other tests).
    let own = GpuTessellator::new(gpu.context().clone()).unwrap();
    let buffer = resident.chunks[0].vertices.clone();
    own.recycle(resident);
    let again = own.tessellate_resident(&segments, &opts).unwrap();
    assert_eq!(again.chunks[0].vertices, buffer);
    assert_eq!(own.read_resident(&again).unwrap(), direct);
    // A larger batch does not fit the recycled buffers and gets new ones.
    own.recycle(again);
    let bigger = random_batch(12, 6000);
    let fresh = own.tessellate_resident(&bigger, &opts).unwrap();
    assert_ne!(fresh.chunks[0].vertices, buffer);
    assert_eq!(
        own.read_resident(&fresh).unwrap(),
        own.tessellate(&bigger, &opts).unwrap()
    );
}

#[test]
fn chunking_is_transparent() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(5, 5000);
    let opts = options(0.05, Subdivision::Pow2);
    let whole = gpu.tessellate(&segments, &opts).unwrap();
    let chunked = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_chunk_segments(777);
    assert_eq!(chunked.tessellate(&segments, &opts).unwrap(), whole);
    let resident = chunked.tessellate_resident(&segments, &opts).unwrap();
    assert_eq!(resident.chunks.len(), 5000usize.div_ceil(777));
    assert_eq!(chunked.read_resident(&resident).unwrap(), whole);
    // Output buffers of at most 10,000 vertices: each chunk is counted once and
    // emitted in windows of whole segments.
    let windowed = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_chunk_vertices(10_000);
    assert_eq!(windowed.tessellate(&segments, &opts).unwrap(), whole);
    let resident = windowed.tessellate_resident(&segments, &opts).unwrap();
    assert!(resident.chunks.len() as u64 >= (whole.vertices.len() as u64).div_ceil(10_000));
    assert!(resident.chunks.iter().all(|c| c.vertex_count <= 10_000));
    assert_eq!(windowed.read_resident(&resident).unwrap(), whole);
    for mapping in [EmitMapping::Grouped, EmitMapping::PerVertex] {
        let t = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_chunk_vertices(10_000)
            .with_mapping(mapping);
        assert_eq!(
            t.tessellate(&segments, &opts).unwrap(),
            whole,
            "{mapping:?}"
        );
    }
    // A segment that alone needs more than one buffer holds is an error, not a hang.
    let tiny = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_chunk_vertices(4);
    assert!(matches!(
        tiny.tessellate(&segments, &opts),
        Err(Error::LimitExceeded(_))
    ));
}

#[test]
fn two_million_segments_in_one_call() {
    let Some(gpu) = gpu() else { return };
    // Lines and small quadratics/cubics (level 0–2): 2M segments need two chunks of
    // at most 2^20 segments each.
    let mut rng = Rng(99);
    let segments: Vec<Segment> = (0..2_000_000)
        .map(|i| {
            let x = (i % 2000) as f64;
            let y = (i / 2000) as f64;
            let n = 1 + (i % 3);
            let pts = (0..=n)
                .map(|k| DVec3::new(x + k as f64 * 0.3, y + rng.range(-0.5, 0.5), 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).unwrap())
        })
        .collect();
    let opts = options(0.25, Subdivision::Pow2);
    let g = gpu.tessellate(&segments, &opts).unwrap();
    let c = tessellate_cpu(&segments, &opts).unwrap();
    assert_eq!(g.segments.len(), 2_000_000);
    assert_eq!(assert_matches(&segments, &opts, &g, &c), 0);
    let resident = gpu.tessellate_resident(&segments, &opts).unwrap();
    assert_eq!(resident.chunks.len(), 2);
    assert_eq!(resident.vertex_count, c.vertices.len() as u64);
}

#[test]
fn degenerate_segments() {
    let Some(gpu) = gpu() else { return };
    let p = DVec3::new(3.0, -2.0, 1.0);
    let segments: Vec<Segment> = vec![
        // all points equal, every degree
        Bezier::new(vec![p; 2]).unwrap().into(),
        Bezier::new(vec![p; 4]).unwrap().into(),
        Bezier::new(vec![p; 8]).unwrap().into(),
        // zero tangents: a straight Hermite with a speed profile, and a point
        Hermite::new(p, p + DVec3::X * 10.0, DVec3::ZERO, DVec3::ZERO).into(),
        Hermite::new(p, p, DVec3::ZERO, DVec3::ZERO).into(),
        // cusp: P1 and P2 swapped across the chord
        Bezier::from_2d(&[[0.0, 0.0], [10.0, 10.0], [0.0, 10.0], [10.0, 0.0]])
            .unwrap()
            .into(),
        // collinear, doubling back
        Bezier::from_2d(&[[0.0, 0.0], [10.0, 0.0], [-5.0, 0.0], [3.0, 0.0]])
            .unwrap()
            .into(),
        // collinear and evenly spaced: a line in cubic form, level 0
        Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
            .unwrap()
            .into(),
    ];
    for mode in [Subdivision::Pow2, Subdivision::Exact] {
        let opts = options(0.01, mode);
        let g = gpu.tessellate(&segments, &opts).unwrap();
        let c = tessellate_cpu(&segments, &opts).unwrap();
        assert_matches(&segments, &opts, &g, &c);
        assert_within_tolerance(&segments, &g, 0.01);
        assert!(g.vertices.iter().flatten().all(|x| x.is_finite()));
        for i in [0, 1, 2, 4, 7] {
            assert_eq!(g.segments[i].level, 0, "segment {i}");
            assert_eq!(g.segments[i].count, 2, "segment {i}");
        }
    }
}

#[test]
fn single_segment_and_empty_batch() {
    let Some(gpu) = gpu() else { return };
    let opts = options(0.25, Subdivision::Pow2);
    let empty = gpu.tessellate(&[], &opts).unwrap();
    assert!(empty.vertices.is_empty() && empty.segments.is_empty());
    assert_eq!(gpu.tessellate_resident(&[], &opts).unwrap().vertex_count, 0);
    // The seed vector: max|Q''| = 848.53 at tolerance 0.25 → level 5, 33 vertices; 21 exact pieces.
    let one: Vec<Segment> = vec![
        Bezier::from_2d(&[[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]])
            .unwrap()
            .into(),
    ];
    let g = gpu.tessellate(&one, &opts).unwrap();
    assert_eq!((g.segments[0].level, g.segments[0].count), (5, 33));
    assert_eq!(g.vertices[0], [0.0, 0.0, 0.0, 0.0]);
    assert_eq!(g.vertices[32], [100.0, 0.0, 0.0, 1.0]);
    let e = gpu
        .tessellate(&one, &opts.with_subdivision(Subdivision::Exact))
        .unwrap();
    assert_eq!(e.segments[0].count, 22);
}

#[test]
fn far_from_the_origin() {
    let Some(gpu) = gpu() else { return };
    // Cubics of extent ~10 around (1e5, 1e5). The output is absolute f32, so each
    // coordinate carries the rounding of p = fl(origin + local), at most half an ulp of p
    // (0.0039 near 1e5); what evaluation adds beyond that stays within 1e-6 of the
    // extent, because it runs relative to the segment's first point.
    let mut rng = Rng(17);
    let segments: Vec<Segment> = (0..500)
        .map(|_| {
            let pts = (0..4)
                .map(|_| DVec3::new(1e5 + rng.range(-5.0, 5.0), 1e5 + rng.range(-5.0, 5.0), 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).unwrap())
        })
        .collect();
    let opts = options(0.01, Subdivision::Pow2);
    let g = gpu.tessellate(&segments, &opts).unwrap();
    let half_ulp = |x: f32| (x.abs().next_up() - x.abs()) as f64 / 2.0;
    let mut worst = 0.0f64;
    for (i, s) in segments.iter().enumerate() {
        let Segment::Bezier(b) = s else {
            unreachable!()
        };
        let extent = b.extent();
        for v in g.segment_vertices(i) {
            let want = s.eval(v[3] as f64);
            for (got, want) in v[..3].iter().zip(want.to_array()) {
                let excess = ((*got as f64 - want).abs() - half_ulp(*got)).max(0.0);
                worst = worst.max(excess / extent);
            }
        }
    }
    eprintln!("far from origin: worst error beyond the output rounding = {worst:e} × extent");
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn caller_supplied_device() {
    let Some(gpu) = gpu() else { return };
    // A device the caller opened with plain wgpu, as a renderer would: not the
    // shared one, whose error handler and lost callback from_device would replace
    // while the other tests use it.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all());
    let instance = wgpu::Instance::new(desc);
    let adapter = pollster::block_on(instance.request_adapter(&Default::default())).unwrap();
    let (device, queue) =
        pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default())).unwrap();
    let mine = GpuTessellator::new(GpuContext::from_device(device, queue)).unwrap();
    let segments = random_batch(21, 300);
    let opts = options(0.25, Subdivision::Pow2);
    assert_eq!(
        mine.tessellate(&segments, &opts).unwrap(),
        gpu.tessellate(&segments, &opts).unwrap()
    );
}

#[test]
fn errors_are_typed() {
    let Some(gpu) = gpu() else { return };
    let big: Vec<Segment> = vec![
        Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0]]).unwrap().into(),
        Bezier::from_2d(&[[0.0, 0.0], [1e6, 1e6], [0.0, 0.0]])
            .unwrap()
            .into(),
    ];
    let opts = options(0.25, Subdivision::Pow2).with_max_level(4).unwrap();
    match gpu.tessellate(&big, &opts) {
        Err(Error::LevelExceeded {
            segment: 1,
            max_level: 4,
            needed,
        }) => {
            assert_eq!(needed, level_for(big[1].max_second_derivative(), 0.25));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        tessellate_cpu(&big, &opts),
        Err(Error::LevelExceeded { segment: 1, .. })
    ));
    let exact = opts.with_subdivision(Subdivision::Exact);
    assert!(pieces_for(big[1].max_second_derivative(), 0.25) > 16);
    assert!(matches!(
        gpu.tessellate(&big, &exact),
        Err(Error::LevelExceeded { segment: 1, .. })
    ));
    let octic = Bezier::new(vec![DVec3::ZERO; 9]).unwrap();
    assert!(matches!(
        gpu.tessellate(&[octic.into()], &opts),
        Err(Error::Segment { segment: 0, .. })
    ));
    let bad_tolerance = TessellationOptions {
        tolerance: 1e-300,
        ..opts
    };
    assert!(matches!(
        gpu.tessellate(&big, &bad_tolerance),
        Err(Error::InvalidArgument(_))
    ));
    assert!(TessellationOptions::new(0.0).is_err());
    assert!(TessellationOptions::new(f64::NAN).is_err());
    // The device still works after the errors.
    assert!(gpu.tessellate(&big[..1], &opts).is_ok());
}

#[test]
fn a_timeout_is_an_error() {
    let Some(gpu) = gpu() else { return };
    // A zero timeout cannot be met by a batch this size: every wait must fail with
    // a typed error, not hang and not panic.
    let impatient = GpuTessellator::new(
        gpu.context()
            .clone()
            .with_timeout(std::time::Duration::ZERO),
    )
    .unwrap();
    let segments = random_batch(31, 100_000);
    let opts = options(0.01, Subdivision::Pow2);
    match impatient.tessellate(&segments, &opts) {
        Err(Error::Timeout { .. }) => {}
        other => panic!(
            "expected a timeout, got {:?}",
            other.map(|t| t.vertices.len())
        ),
    }
}

#[test]
fn a_lost_device_is_an_error() {
    let Some(_) = gpu() else { return };
    // A device of its own, destroyed: every later call reports it.
    let ctx = GpuContext::from_env().unwrap();
    let tessellator = GpuTessellator::new(ctx.clone()).unwrap();
    ctx.device().destroy();
    let result = tessellator.tessellate(&random_batch(3, 100), &options(0.25, Subdivision::Pow2));
    eprintln!("after destroy: {:?}", result.as_ref().err());
    assert!(
        matches!(
            result,
            Err(Error::DeviceLost(_) | Error::GpuValidation(_) | Error::Gpu(_))
        ),
        "{:?}",
        result.map(|t| t.vertices.len())
    );
}

#[test]
fn a_level_tie_at_a_boundary_is_detected() {
    let Some(gpu) = gpu() else { return };
    // Quadratic (0,0), (1,h), (2,0): |Q''| = 4h, so at tolerance 0.25, r = 2h. With
    // h = 8(1 + 2^-30), f64 sees r just above 16 = 4^2 (level 3, 8 pieces), while the
    // GPU's f32 copy of h is exactly 8, so r = 16 (level 2, 4 pieces): the one case
    // where the counts may differ, by one level, within the f32 rounding of r.
    let h = 8.0 * (1.0 + 2f64.powi(-30));
    let tie: Segment = Bezier::from_2d(&[[0.0, 0.0], [1.0, h], [2.0, 0.0]])
        .unwrap()
        .into();
    let opts = options(0.25, Subdivision::Pow2);
    let g = gpu.tessellate(std::slice::from_ref(&tie), &opts).unwrap();
    let c = tessellate_cpu(std::slice::from_ref(&tie), &opts).unwrap();
    assert_eq!((g.segments[0].level, c.segments[0].level), (2, 3));
    assert_eq!(assert_matches(std::slice::from_ref(&tie), &opts, &g, &c), 1);
    assert_within_tolerance(std::slice::from_ref(&tie), &g, 0.25);
}
