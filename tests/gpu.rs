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
use common::{assert_matches, assert_vertices, assert_within_tolerance, bezier};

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

/// The segments of a random batch whose f32 error bound is below the tolerance
/// (with a margin of 1e-3 against ties at the boundary), and the rest.
fn honourable(segments: Vec<Segment>, opts: &TessellationOptions) -> (Vec<Segment>, Vec<Segment>) {
    segments.into_iter().partition(|s| {
        casteljau::finest_tolerance(s, opts.subdivision).unwrap() < opts.tolerance * (1.0 - 1e-3)
    })
}

// ---------------------------------------------------------------- tests

#[test]
fn random_batches_keep_the_tolerance_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    let mut ties = 0;
    let mut report = Vec::new();
    for (seed, tolerance) in [(1, 0.25), (2, 0.01), (3, 1.0), (4, 1e-3)] {
        for mode in [Subdivision::Pow2, Subdivision::Exact] {
            let opts = options(tolerance, mode);
            let (kept, refused) = honourable(random_batch(seed, 3000), &opts);
            // Most segments can be kept; those at large offsets or extents cannot
            // at 1e-3 in f32 (ulp 0.0078 at 1e5).
            assert!(
                kept.len() >= 2000,
                "{tolerance} {mode:?}: only {} kept",
                kept.len()
            );
            let g = gpu.tessellate(&kept, &opts).unwrap();
            let c = tessellate_cpu(&kept, &opts).unwrap();
            ties += assert_matches(&kept, &opts, &g, &c);
            let worst_gpu = assert_within_tolerance(&kept, &g, tolerance);
            let worst_cpu = assert_within_tolerance(&kept, &c, tolerance);
            report.push(format!(
                "{tolerance} {mode:?}: {} kept, {} refused; worst chord {worst_gpu:.4}× (gpu) {worst_cpu:.4}× (cpu)",
                kept.len(),
                refused.len()
            ));
            // Each refused segment is refused by both, typed, with its figures.
            for s in refused.iter().take(10) {
                let one = std::slice::from_ref(s);
                let finest = casteljau::finest_tolerance(s, mode).unwrap();
                for result in [gpu.tessellate(one, &opts), tessellate_cpu(one, &opts)] {
                    match result {
                        Err(Error::ToleranceTooFine {
                            segment: 0,
                            tolerance: t,
                            finest: f,
                        }) => {
                            assert_eq!(t, tolerance);
                            assert_eq!(f, finest);
                        }
                        other => panic!("{other:?}"),
                    }
                }
            }
        }
    }
    eprintln!("{}", report.join("\n"));
    eprintln!("level/count ties at a boundary: {ties}");
}

#[test]
fn every_emit_mapping_gives_the_same_vertices() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(7, 2000);
    for mode in [Subdivision::Exact, Subdivision::Adaptive] {
        let opts = options(0.1, mode);
        let reference = gpu.tessellate(&segments, &opts).unwrap();
        for mapping in [EmitMapping::Grouped, EmitMapping::PerVertex] {
            let other = GpuTessellator::new(gpu.context().clone())
                .unwrap()
                .with_mapping(mapping);
            let t = other.tessellate(&segments, &opts).unwrap();
            assert_eq!(t.segments, reference.segments, "{mode:?} {mapping:?}");
            assert_eq!(t.vertices, reference.vertices, "{mode:?} {mapping:?}");
        }
    }
}

#[test]
fn the_emit_mappings_agree_over_a_two_dimensional_dispatch() {
    // Past 65,535 workgroups of 64 in one dispatch, the grouped mapping's eight
    // invocations a segment and the per-vertex mapping's one a vertex span two
    // dimensions, whose index the shaders recover (shaders/ranges.wgsl
    // `linear_index`): the same vertices as one invocation a segment.
    let Some(gpu) = gpu() else { return };
    let segments = common::box_cubics(31, 600_000);
    let opts = options(1.0, Subdivision::Exact);
    let reference = gpu.tessellate(&segments, &opts).unwrap();
    let two_dimensions = 65_535 * 64;
    assert!(segments.len() * 8 > two_dimensions);
    assert!(
        reference.vertices.len() > two_dimensions,
        "{}",
        reference.vertices.len()
    );
    for mapping in [EmitMapping::Grouped, EmitMapping::PerVertex] {
        let other = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_mapping(mapping);
        let t = other.tessellate(&segments, &opts).unwrap();
        assert!(t.segments == reference.segments, "{mapping:?}");
        assert!(t.vertices == reference.vertices, "{mapping:?}");
    }
}

#[test]
fn adaptive_placements_listed_or_tabled_give_the_same_vertices() {
    // Adaptive placements of at most 16 pieces are written by the count as the
    // breakpoints it checked, the others as their mass table, which the emit
    // searches: the same integers either way, as a tessellator writing tables
    // only shows. Segments of every degree, in 2D and 3D, and 100-unit cubics,
    // at tolerances that give both kinds.
    let Some(gpu) = gpu() else { return };
    let mut segments = random_batch(13, 2000);
    segments.extend(common::box_cubics(14, 1000));
    let (mut few, mut many) = (0, 0);
    for mapping in [EmitMapping::PerSegment, EmitMapping::PerVertex] {
        let listed = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_mapping(mapping);
        let tabled = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_mapping(mapping)
            .with_placement_tables_only();
        for tolerance in [1.0, 0.25, 0.01] {
            let opts = options(tolerance, Subdivision::Adaptive);
            let a = listed.tessellate(&segments, &opts).unwrap();
            let b = tabled.tessellate(&segments, &opts).unwrap();
            assert_eq!(a.segments, b.segments, "{tolerance} {mapping:?}");
            assert!(a.vertices == b.vertices, "{tolerance} {mapping:?}");
            few += a
                .segments
                .iter()
                .filter(|r| (3..=17).contains(&r.count))
                .count();
            many += a.segments.iter().filter(|r| r.count > 17).count();
        }
    }
    assert!(
        few > 1000 && many > 1000,
        "{few} of 2-16 pieces, {many} of more"
    );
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
    // Dropped, the buffers go back to the tessellator that made them and are
    // written again by its next resident call (a tessellator of its own: its pool
    // is not shared with the other tests).
    let own = GpuTessellator::new(gpu.context().clone()).unwrap();
    let first = own.tessellate_resident(&segments, &opts).unwrap();
    let buffer = first.chunks[0].vertices.clone();
    drop(first);
    let again = own.tessellate_resident(&segments, &opts).unwrap();
    assert_eq!(again.chunks[0].vertices, buffer);
    assert_eq!(own.read_resident(&again).unwrap(), direct);
    // A larger batch does not fit the recycled buffers and gets new ones.
    own.recycle(again);
    // A tessellation outliving its tessellator keeps its buffers and frees them
    // when dropped.
    let short_lived = GpuTessellator::new(gpu.context().clone()).unwrap();
    let orphan = short_lived.tessellate_resident(&segments, &opts).unwrap();
    drop(short_lived);
    assert_eq!(gpu.read_resident(&orphan).unwrap(), direct);
    drop(orphan);
    let bigger = random_batch(12, 6000);
    let fresh = own.tessellate_resident(&bigger, &opts).unwrap();
    assert_ne!(fresh.chunks[0].vertices, buffer);
    assert_eq!(
        own.read_resident(&fresh).unwrap(),
        own.tessellate(&bigger, &opts).unwrap()
    );
}

/// The input textures' copies (rows of 2,048 texels): chunks of 2,048 cubics fill
/// whole rows of headers (three texels a segment), points (four) and bounds
/// (one), with nothing left over; 2,047 and 2,049 end each in a part row; 6,145
/// segments end in a short chunk. Uploaded (copied once) and from the host
/// (copied into the workspace's textures each call), against the CPU.
#[test]
fn input_textures_are_copied_in_whole_rows_and_part_rows() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(2048);
    let segments: Vec<Segment> = (0..6145)
        .map(|_| random_bezier(&mut rng, 3, 0.0, 100.0))
        .collect();
    let opts = options(0.1, Subdivision::Exact);
    let cpu = casteljau::tessellate_cpu(&segments, &opts).unwrap();
    for chunk in [2048, 2047, 2049] {
        let t = GpuTessellator::new(gpu.context().clone())
            .unwrap()
            .with_chunk_segments(chunk);
        let host = t.tessellate(&segments, &opts).unwrap();
        assert_eq!(assert_matches(&segments, &opts, &host, &cpu), 0, "{chunk}");
        let batch = t.upload(&segments).unwrap();
        let mut uploaded = casteljau::Tessellation::default();
        t.tessellate_batch_into(&batch, &opts, &mut uploaded)
            .unwrap();
        assert_eq!(uploaded, host, "{chunk}");
    }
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
    // Adaptive mode's placements across chunks and windows.
    let adaptive = options(0.05, Subdivision::Adaptive);
    let whole = gpu.tessellate(&segments, &adaptive).unwrap();
    assert_eq!(chunked.tessellate(&segments, &adaptive).unwrap(), whole);
    assert_eq!(windowed.tessellate(&segments, &adaptive).unwrap(), whole);
    let resident = windowed.tessellate_resident(&segments, &adaptive).unwrap();
    assert!(resident.chunks.len() > 1);
    assert_eq!(windowed.read_resident(&resident).unwrap(), whole);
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
fn adaptive_mode_at_fine_tolerances_on_the_gpu() {
    let Some(gpu) = gpu() else { return };
    // The CPU's test of the same name in tests/reference.rs, on the GPU: its rounds
    // grow as the CPU's (with one more piece a round, 208 of these 600 took the
    // uniform count; now 5 on the CPU), and the backends part on a few segments
    // only (up to 3 of 20,000 such cubics at 1e-3) — which `assert_matches` alone lets
    // through, each checked.
    let curves = common::box_cubics(17, 600);
    let opts = options(1e-3, Subdivision::Adaptive);
    let g = gpu.tessellate(&curves, &opts).unwrap();
    let exact = gpu
        .tessellate(&curves, &opts.with_subdivision(Subdivision::Exact))
        .unwrap();
    let c = tessellate_cpu(&curves, &opts).unwrap();
    let uniform = common::about_uniform(&g, &exact);
    let parted = g
        .segments
        .iter()
        .zip(&c.segments)
        .filter(|(g, c)| g.count != c.count)
        .count();
    eprintln!(
        "{uniform} of {} uniform on the GPU, {parted} counts apart from the CPU's",
        curves.len()
    );
    assert!(
        uniform * 20 < curves.len(),
        "{uniform} of {} took the uniform count",
        curves.len()
    );
    assert!(
        parted * 50 < curves.len(),
        "{parted} of {} counts apart",
        curves.len()
    );
    assert_matches(&curves, &opts, &g, &c);
}

/// A straight line drawn as a cubic with its control points on its ends (as SVG
/// often writes one) has no density in adaptive mode: its speed vanishes at its
/// ends, where the tangent's limit is the direction of Q'' itself. So it takes one
/// piece, where a spike of all of |Q''| at each end made 4 at 0.25 and 18 at
/// 0.01; and past 512 uniform pieces the placement is still tried (at 1e-3 the
/// uniform count is 1,058; the check's own f32 error needs 12). The same counts
/// on both backends, and at one piece the same vertices (at 12, each backend's
/// later rounds measure the pieces' bounds in its own precision, and the
/// breakpoints differ by up to 1.5e-4 in t).
#[test]
fn a_straight_cubic_with_still_ends_takes_one_piece() {
    let Some(gpu) = gpu() else { return };
    let line = vec![bezier(&[
        [0.0, 0.0],
        [0.0, 0.0],
        [1000.0, 0.0],
        [1000.0, 0.0],
    ])];
    for (tolerance, pieces) in [(1.0, 1), (0.25, 1), (0.01, 1), (1e-3, 12)] {
        let opts = options(tolerance, Subdivision::Adaptive);
        let c = tessellate_cpu(&line, &opts).unwrap();
        assert_eq!(c.segments[0].count, pieces + 1, "{tolerance}");
        let g = gpu.tessellate(&line, &opts).unwrap();
        if pieces == 1 {
            assert_eq!(g, c, "{tolerance}");
        } else {
            assert_eq!(g.segments, c.segments, "{tolerance}");
        }
        let uniform = tessellate_cpu(&line, &opts.with_subdivision(Subdivision::Exact)).unwrap();
        assert!(
            uniform.segments[0].count > c.segments[0].count,
            "{tolerance}"
        );
    }
}

/// A straight segment that folds back between two density samples has a turn in
/// that bin, which gets a cusp's density: `[[0,0],[100,0],[30,0]]` (its tangent
/// reverses at t = 10/17) took the uniform count, 66 pieces at 0.01 and 210 at
/// 1e-3; it now takes 27 and 7, the same on both backends, each piece's Hausdorff
/// distance certified. (22 at 0.01 before the measured rounds counted the check's
/// f32 error as linear in a piece's length, stop 39: another path to a placement.)
#[test]
fn a_fold_between_the_samples_is_placed() {
    let Some(gpu) = gpu() else { return };
    let fold = vec![bezier(&[[0.0, 0.0], [100.0, 0.0], [30.0, 0.0]])];
    for (tolerance, pieces) in [(0.01, 27), (1e-3, 7)] {
        let opts = options(tolerance, Subdivision::Adaptive);
        let c = tessellate_cpu(&fold, &opts).unwrap();
        assert_eq!(c.segments[0].count, pieces + 1, "{tolerance}");
        let g = gpu.tessellate(&fold, &opts).unwrap();
        assert_eq!(g.segments, c.segments, "{tolerance}");
        common::assert_hausdorff(&fold, &c, tolerance);
        common::assert_hausdorff(&fold, &g, tolerance);
    }
}

/// Straight segments (collinear control points, in f64) that stop or turn back
/// along their line: after the f32 rounding of the points their curvature is
/// rounding noise, which placed the pieces where the noise was, on each backend
/// elsewhere (a new-user trial: 177 of 2,000 degenerate segments took other
/// counts on the two at 0.25, some ten times as many). Now both see no density
/// below the noise, and a round's measured masses count the check's f32 error as
/// linear in a piece's length: `[[0,0],[1000,0],[0,0],[1000,0]]` (it stops at t =
/// 1/2) takes 12 pieces at 1e-3 on both (the GPU took the uniform 1,496). Of these
/// 600 segments, 34 at 0.25 and 68 at 0.01 take other counts on the two backends,
/// 9 and 13 of them more than twice as many (before: 315 and 327, 168 and 103),
/// nearly all cubics that turn back twice, whose rounds part at the pieces about
/// a turn; held to 15 % and 5 %. Each is a tie that `assert_adaptive_tie` checks,
/// every piece certified.
#[test]
fn straight_segments_are_placed_alike_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    let stop = vec![bezier(&[
        [0.0, 0.0],
        [1000.0, 0.0],
        [0.0, 0.0],
        [1000.0, 0.0],
    ])];
    let opts = options(1e-3, Subdivision::Adaptive);
    let (g, c) = (
        gpu.tessellate(&stop, &opts).unwrap(),
        tessellate_cpu(&stop, &opts).unwrap(),
    );
    assert_eq!(c.segments[0].count, 13);
    assert_eq!(g.segments, c.segments);
    let mut rng = Rng(39);
    let mut point = || [rng.range(-100.0, 100.0), rng.range(-100.0, 100.0)];
    let along =
        |p: [f64; 2], q: [f64; 2], t: f64| [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
    let mut straight = Vec::new();
    for k in 0..600 {
        let (p, q) = (point(), point());
        straight.push(match k % 3 {
            // A cubic that goes past its end, back past its start and on to its end.
            0 => bezier(&[p, along(p, q, 3.0), along(p, q, -2.0), q]),
            // A quadratic that turns back (its middle point beyond an end).
            1 => bezier(&[p, along(p, q, if k % 2 == 0 { -1.5 } else { 2.5 }), q]),
            // A Hermite segment whose tangents point back along its chord.
            _ => {
                let d = DVec3::new(q[0] - p[0], q[1] - p[1], 0.0);
                Hermite::new(
                    DVec3::new(p[0], p[1], 0.0),
                    DVec3::new(q[0], q[1], 0.0),
                    -3.0 * d,
                    -3.0 * d,
                )
                .into()
            }
        });
    }
    for tolerance in [0.25, 0.01] {
        let opts = options(tolerance, Subdivision::Adaptive);
        let g = gpu.tessellate(&straight, &opts).unwrap();
        let c = tessellate_cpu(&straight, &opts).unwrap();
        // (assert_matches holds ties to one in a thousand, as random curves have
        // them; here each is checked by itself.)
        let mut ties = 0;
        for (i, (gs, cs)) in g.segments.iter().zip(&c.segments).enumerate() {
            if gs.count != cs.count {
                common::assert_adaptive_tie(&straight, i, &opts, &g, &c);
                ties += 1;
            }
        }
        let far = g
            .segments
            .iter()
            .zip(&c.segments)
            .filter(|(g, c)| g.count.max(c.count) > 2 * g.count.min(c.count))
            .count();
        // The bounds: the worst measured here (68 and 13 of 600: 11.3 % and 2.2 %)
        // with room for another GPU's rounding ties, and below a third and a
        // fifth of what the old placement gave (315 and 168: 52 % and 28 %), so
        // either fix undone fails it.
        assert!(
            ties * 100 <= straight.len() * 15 && far * 100 <= straight.len() * 5,
            "{tolerance}: {ties} ties, {far} far apart"
        );
        common::assert_hausdorff(&straight, &g, tolerance);
        common::assert_hausdorff(&straight, &c, tolerance);
    }
}

#[test]
fn adaptive_mode_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    // The same counts on both backends (ties at a rounding aside: each checked), and
    // every piece within the tolerance of the curve, both ways, certified.
    let mut ties = 0;
    let mut report = Vec::new();
    for (seed, tolerance) in [(31, 0.25), (32, 0.01), (33, 1.0), (34, 1e-3)] {
        let opts = options(tolerance, Subdivision::Adaptive);
        // Kept where exact mode (the comparison) can keep the tolerance too.
        let (kept, _) = honourable(
            random_batch(seed, 3000),
            &opts.with_subdivision(Subdivision::Exact),
        );
        let g = gpu.tessellate(&kept, &opts).unwrap();
        let c = tessellate_cpu(&kept, &opts).unwrap();
        ties += assert_matches(&kept, &opts, &g, &c);
        let worst = common::assert_hausdorff(&kept, &g, tolerance);
        let exact = gpu
            .tessellate(&kept, &opts.with_subdivision(Subdivision::Exact))
            .unwrap();
        report.push(format!(
            "{tolerance}: {} segments, {} vertices (exact {}); worst piece {worst:.4}× the tolerance",
            kept.len(),
            g.vertices.len(),
            exact.vertices.len()
        ));
    }
    // The degenerate cases: points, coincident control points, cusps, loops,
    // collinear curves that double back.
    let p = DVec3::new(3.0, -2.0, 1.0);
    let degenerate: Vec<Segment> = vec![
        Bezier::new(vec![p; 3]).unwrap().into(),
        Bezier::new(vec![p; 4]).unwrap().into(),
        Hermite::new(p, p + DVec3::X * 10.0, DVec3::ZERO, DVec3::ZERO).into(),
        bezier(&[[0.0, 0.0], [0.0, 0.0], [10.0, 5.0], [20.0, 0.0]]),
        bezier(&[[0.0, 0.0], [10.0, 10.0], [10.0, 10.0], [20.0, 0.0]]),
        bezier(&[[0.0, 0.0], [10.0, 10.0], [0.0, 10.0], [10.0, 0.0]]),
        bezier(&[[0.0, 0.0], [30.0, 20.0], [-20.0, 20.0], [10.0, 0.0]]),
        bezier(&[[0.0, 0.0], [10.0, 0.0], [-5.0, 0.0], [3.0, 0.0]]),
        bezier(&[[0.0, 0.0], [10.0, 0.0], [3.0, 0.0]]),
        bezier(&[[0.0, 0.0], [20.0, 20.0], [-20.0, 20.0], [0.0, 0.0]]),
        bezier(&[[0.0, 0.0], [100.0, 0.0], [100.0, 0.01], [0.0, 0.01]]),
    ];
    for tolerance in [0.25, 0.01] {
        let opts = options(tolerance, Subdivision::Adaptive);
        let g = gpu.tessellate(&degenerate, &opts).unwrap();
        let c = tessellate_cpu(&degenerate, &opts).unwrap();
        ties += assert_matches(&degenerate, &opts, &g, &c);
        assert!(g.vertices.iter().flatten().all(|x| x.is_finite()));
        common::assert_hausdorff(&degenerate, &g, tolerance);
    }
    eprintln!("{}", report.join("\n"));
    eprintln!("ties: {ties}");
}

/// Where the first `n` segments of `a` and `b` differ: the first range, else the
/// first vertex (bits, so that -0 is not +0), with both sides.
fn first_difference(
    a: &casteljau::Tessellation,
    b: &casteljau::Tessellation,
    n: usize,
) -> Option<String> {
    if let Some(i) = (0..n).find(|&i| a.segments[i] != b.segments[i]) {
        return Some(format!(
            "range {i}: {:?} against {:?}",
            a.segments[i], b.segments[i]
        ));
    }
    let end: usize = a.segments[..n].iter().map(|r| r.count as usize).sum();
    let same = |x: &[f32; 4], y: &[f32; 4]| x.map(f32::to_bits) == y.map(f32::to_bits);
    (0..end)
        .find(|&k| !same(&a.vertices[k], &b.vertices[k]))
        .map(|k| {
            format!(
                "vertex {k}: {:?} against {:?}",
                a.vertices[k], b.vertices[k]
            )
        })
}

/// A batch of cubics alone takes pipelines without the other degrees' code (the
/// count's and the emit's): its vertices are, bit for bit, those the general
/// pipelines give the same cubics in a batch that also holds a line and a
/// quadratic, on the host path and uploaded (counted twice from the bounds packed
/// with it), and in 2D positions; and the counts are the CPU
/// reference's.
#[test]
fn a_batch_of_cubics_alone_tessellates_as_in_a_mixed_batch() {
    let Some(gpu) = gpu() else { return };
    let cubics: Vec<Segment> = random_batch(35, 8000)
        .into_iter()
        .filter(|s| common::bezier_points(s).len() == 4)
        .collect();
    let vec2 = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_layout(casteljau::tessellate::gpu::VertexLayout::Vec2);
    for subdivision in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive] {
        for tolerance in [0.25, 0.01] {
            let opts = options(tolerance, subdivision);
            let (kept, _) = honourable(cubics.clone(), &opts.with_subdivision(Subdivision::Exact));
            assert!(kept.len() > 1000, "{} cubics kept", kept.len());
            let n = kept.len();
            let mut mixed = kept.clone();
            mixed.push(bezier(&[[0.0, 0.0], [5.0, 1.0]]));
            mixed.push(bezier(&[[0.0, 0.0], [5.0, 9.0], [10.0, 0.0]]));
            let alone = gpu.tessellate(&kept, &opts).unwrap();
            let general = gpu.tessellate(&mixed, &opts).unwrap();
            let what = format!("{subdivision:?} at {tolerance}");
            assert_eq!(alone.segments.len(), n);
            assert_eq!(
                first_difference(&alone, &general, n),
                None,
                "{what}: alone against in a mixed batch"
            );
            let batch = gpu.upload(&kept).unwrap();
            for pass in ["first", "second"] {
                let resident = gpu.tessellate_batch(&batch, &opts).unwrap();
                let read = gpu.read_resident(&resident).unwrap();
                assert_eq!(read.vertices.len(), alone.vertices.len());
                assert_eq!(
                    first_difference(&read, &alone, n),
                    None,
                    "{what}: uploaded ({pass} count) against the host path"
                );
            }
            // In 2D positions too (the vec2 pipelines' own cubic emit).
            let mut xy: Vec<[f32; 2]> = Vec::new();
            let mut ranges = Vec::new();
            vec2.tessellate_vertices_into(&kept, &opts, &mut xy, &mut ranges)
                .unwrap();
            assert_eq!(ranges, alone.segments, "{what}: vec2 ranges");
            let want: Vec<[u32; 2]> = alone
                .vertices
                .iter()
                .map(|v| [v[0].to_bits(), v[1].to_bits()])
                .collect();
            let got: Vec<[u32; 2]> = xy.iter().map(|v| v.map(f32::to_bits)).collect();
            assert!(got == want, "{what}: vec2 positions differ from vec4's");
            let cpu = tessellate_cpu(&kept, &opts).unwrap();
            assert_matches(&kept, &opts, &alone, &cpu);
        }
    }
}

/// A planar chunk (every z it packs +0) takes the emits that load x and y alone
/// (shaders/points_xy.wgsl) in vec4 and vec3 too: the same bits as the general
/// emit's, which the chunk takes with one segment off the plane, on the host path
/// and uploaded; and a segment written at z = -0 keeps its -0.
#[test]
fn a_planar_batch_tessellates_as_in_a_batch_off_the_plane() {
    use casteljau::tessellate::gpu::VertexLayout;
    let Some(gpu) = gpu() else { return };
    let flat: Vec<Segment> = random_batch(36, 6000)
        .into_iter()
        .filter(|s| common::bezier_points(s).iter().all(|p| p.z == 0.0))
        .collect();
    let vec3 = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_layout(VertexLayout::Vec3);
    let cubic = |z: f64| -> Segment {
        Bezier::new(vec![
            DVec3::new(0.0, 0.0, z),
            DVec3::new(5.0, 9.0, z),
            DVec3::new(10.0, -3.0, z),
            DVec3::new(14.0, 2.0, -z),
        ])
        .unwrap()
        .into()
    };
    for subdivision in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive] {
        let opts = options(0.25, subdivision);
        let what = format!("{subdivision:?}");
        let (kept, _) = honourable(flat.clone(), &opts.with_subdivision(Subdivision::Exact));
        assert!(kept.len() > 1000, "{} planar segments kept", kept.len());
        let n = kept.len();
        let mut off = kept.clone();
        off.push(cubic(3.0));
        let planar = gpu.tessellate(&kept, &opts).unwrap();
        let general = gpu.tessellate(&off, &opts).unwrap();
        assert_eq!(first_difference(&planar, &general, n), None, "{what}");
        assert_matches(&off, &opts, &general, &tessellate_cpu(&off, &opts).unwrap());
        assert_matches(
            &kept,
            &opts,
            &planar,
            &tessellate_cpu(&kept, &opts).unwrap(),
        );
        let batch = gpu.upload(&kept).unwrap();
        let read = gpu
            .read_resident(&gpu.tessellate_batch(&batch, &opts).unwrap())
            .unwrap();
        assert_eq!(
            first_difference(&read, &planar, n),
            None,
            "{what}: uploaded"
        );
        let (mut xyz, mut ranges) = (Vec::<[f32; 3]>::new(), Vec::new());
        vec3.tessellate_vertices_into(&kept, &opts, &mut xyz, &mut ranges)
            .unwrap();
        let want: Vec<[u32; 3]> = planar
            .vertices
            .iter()
            .map(|v| [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()])
            .collect();
        let got: Vec<[u32; 3]> = xyz.iter().map(|v| v.map(f32::to_bits)).collect();
        assert!(got == want, "{what}: vec3 differs from vec4");
        // At z = -0 the first and last vertex are -0 (the rounded end points).
        let mut negative = kept.clone();
        negative.push(cubic(-0.0));
        let t = gpu.tessellate(&negative, &opts).unwrap();
        assert_eq!(first_difference(&t, &planar, n), None, "{what}: -0");
        let last = t.segments[n];
        let ends = [
            t.vertices[last.first as usize][2],
            t.vertices[(last.first + last.count - 1) as usize][2],
        ];
        assert_eq!(ends.map(f32::to_bits), [(-0.0f32).to_bits(), 0], "{what}");
    }
}

/// The drawings of the corpus in adaptive mode: the GPU's counts are the CPU's.
#[cfg(feature = "svg")]
#[test]
fn adaptive_drawings_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    for name in ["tiger.svg", "nehab_spiral.svg", "nehab_waves.svg"] {
        let bytes = std::fs::read(format!("{}/data/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let scene = casteljau::io::read_svg(&bytes, false).unwrap();
        for tolerance in [0.25, 0.01] {
            let opts = options(tolerance, Subdivision::Adaptive);
            let g = gpu.tessellate(&scene.segments, &opts).unwrap();
            let c = tessellate_cpu(&scene.segments, &opts).unwrap();
            let ties = assert_matches(&scene.segments, &opts, &g, &c);
            if name == "tiger.svg" {
                common::assert_hausdorff(&scene.segments, &g, tolerance);
            }
            eprintln!(
                "{name} at {tolerance}: {} vertices, {ties} ties",
                g.vertices.len()
            );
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
    // coordinate carries the rounding of p = fl(origin + local), at most half an ulp
    // of p (0.0039 near 1e5; the budget counts it twice, 0.017: 0.01 cannot be
    // kept there, 0.05 can); what evaluation adds beyond that stays within 1e-6 of
    // the extent, because it runs relative to the centre of the segment's box.
    let mut rng = Rng(17);
    let segments: Vec<Segment> = (0..500)
        .map(|_| {
            let pts = (0..4)
                .map(|_| DVec3::new(1e5 + rng.range(-5.0, 5.0), 1e5 + rng.range(-5.0, 5.0), 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).unwrap())
        })
        .collect();
    assert!(matches!(
        gpu.tessellate(&segments, &options(0.01, Subdivision::Pow2)),
        Err(Error::ToleranceTooFine { segment: 0, .. })
    ));
    let opts = options(0.05, Subdivision::Pow2);
    let g = gpu.tessellate(&segments, &opts).unwrap();
    assert_within_tolerance(&segments, &g, 0.05);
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
                // two roundings at the absolute magnitude (DESIGN.md §5)
                let excess = ((*got as f64 - want).abs() - 2.0 * half_ulp(*got)).max(0.0);
                worst = worst.max(excess / extent);
            }
        }
    }
    eprintln!("far from origin: worst error beyond the absolute roundings = {worst:e} × extent");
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
    // One opened with downlevel limits (4 storage buffers a stage, what the
    // passes bind, and 2D textures of 2,048 texels a side) tessellates as the
    // shared one; one with WebGL 2's (no storage buffers) is refused at once,
    // naming the limit.
    let limited = |limits| {
        pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            required_limits: limits,
            ..Default::default()
        }))
        .unwrap()
    };
    let (small, small_queue) = limited(wgpu::Limits::downlevel_defaults());
    let small = GpuTessellator::new(GpuContext::from_device(small, small_queue)).unwrap();
    let some = random_batch(22, 3000);
    for subdivision in [Subdivision::Exact, Subdivision::Adaptive] {
        let opts = options(0.25, subdivision);
        assert_eq!(
            small.tessellate(&some, &opts).unwrap(),
            gpu.tessellate(&some, &opts).unwrap()
        );
        let batch = small.upload(&some).unwrap();
        assert_eq!(
            small
                .tessellate_batch(&batch, &opts)
                .map(|r| small.read_resident(&r))
                .unwrap()
                .unwrap(),
            gpu.tessellate(&some, &opts).unwrap()
        );
    }
    // The caller's buffers of one segment more than the device's textures hold
    // placements for (2,048² texels, four a segment) are refused in adaptive mode
    // by name, before anything is copied; in exact mode they are counted (and
    // refused there, their zeroed headers being no segments).
    let n = 2048 * 2048 / 4 + 1;
    let buffer = |size| {
        small
            .context()
            .device()
            .create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size,
                usage: wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
    };
    let callers =
        casteljau::tessellate::gpu::GpuBatch::from_buffers(buffer(n * 48), buffer(64), n as usize)
            .unwrap();
    let err = small
        .tessellate_batch(&callers, &options(0.25, Subdivision::Adaptive))
        .unwrap_err();
    assert!(
        matches!(err, Error::InvalidArgument(_))
            && err.to_string().contains("segments buffer")
            && err.to_string().contains("in adaptive mode"),
        "{err}"
    );
    let err = small
        .tessellate_batch(&callers, &options(0.25, Subdivision::Exact))
        .unwrap_err();
    assert!(matches!(err, Error::Segment { segment: 0, .. }), "{err}");
    drop(callers);
    // Planar quartics on it: chunks planned for their 5 points each within one
    // texture of 2,048² texels, packed planar in rooms of 6 (whole texels of two
    // points): more point slots than the texture has texels, but half as many
    // texels, which is what the host path's texture is sized in.
    let mut rng = Rng(41);
    let quartics: Vec<Segment> = (0..900_000)
        .map(|_| {
            let pts = (0..5)
                .map(|_| DVec3::new(rng.range(0.0, 50.0), rng.range(0.0, 50.0), 0.0))
                .collect();
            Bezier::new(pts).unwrap().into()
        })
        .collect();
    let opts = options(1.0, Subdivision::Exact);
    assert_eq!(
        small.tessellate(&quartics, &opts).unwrap(),
        gpu.tessellate(&quartics, &opts).unwrap()
    );
    let (tiny, tiny_queue) = limited(wgpu::Limits::downlevel_webgl2_defaults());
    let err = GpuTessellator::new(GpuContext::from_device(tiny, tiny_queue)).unwrap_err();
    assert!(
        matches!(err, Error::InvalidArgument(_)) && err.to_string().contains("storage buffers"),
        "{err}"
    );
    // Limits below what the passes are laid out for are refused at once, naming
    // the limit, where a call failed later (a 2,048-texel row past a 256-texel
    // limit, as Error::Gpu and after it as Error::GpuValidation).
    for (name, limits) in [
        (
            "max_texture_dimension_2d",
            wgpu::Limits {
                max_texture_dimension_2d: 256,
                ..wgpu::Limits::downlevel_defaults()
            },
        ),
        (
            "max_compute_workgroups_per_dimension",
            wgpu::Limits {
                max_compute_workgroups_per_dimension: 64,
                ..wgpu::Limits::downlevel_defaults()
            },
        ),
    ] {
        let (device, queue) = limited(limits);
        let err = GpuTessellator::new(GpuContext::from_device(device, queue)).unwrap_err();
        assert!(
            matches!(err, Error::InvalidArgument(_)) && err.to_string().contains(name),
            "{err}"
        );
    }
    // Over 2^16 segments: packed by one thread per core, each part into staging
    // memory of its own (this device does not map storage buffers).
    let segments = random_batch(21, 70_000);
    let opts = options(0.25, Subdivision::Pow2);
    assert_eq!(
        mine.tessellate(&segments, &opts).unwrap(),
        gpu.tessellate(&segments, &opts).unwrap()
    );
    // The paths of a device that maps none of the shaders' buffers, as on a
    // discrete GPU: an uploaded batch re-tessellated (twice, from the bounds
    // packed with it) and read back through staging memory,
    // and the host path into 2D positions, against the shared device's.
    let layout = |g: &GpuTessellator| {
        GpuTessellator::new(g.context().clone())
            .unwrap()
            .with_layout(casteljau::tessellate::gpu::VertexLayout::Vec2)
    };
    let (mine, theirs) = (layout(&mine), layout(gpu));
    let segments = &segments[..20_000];
    for subdivision in [Subdivision::Exact, Subdivision::Adaptive] {
        let opts = options(0.25, subdivision);
        let (a, b) = (
            mine.upload(segments).unwrap(),
            theirs.upload(segments).unwrap(),
        );
        for _ in 0..2 {
            let read = |g: &GpuTessellator, batch| {
                let resident = g.tessellate_batch(batch, &opts).unwrap();
                let (mut vertices, mut ranges) = (Vec::<[f32; 2]>::new(), Vec::new());
                g.read_into(&resident, &mut vertices, &mut ranges).unwrap();
                (vertices, ranges)
            };
            assert!(read(&mine, &a) == read(&theirs, &b), "{subdivision:?}");
        }
        let direct = |g: &GpuTessellator| {
            let (mut vertices, mut ranges) = (Vec::<[f32; 2]>::new(), Vec::new());
            g.tessellate_vertices_into(segments, &opts, &mut vertices, &mut ranges)
                .unwrap();
            (vertices, ranges)
        };
        assert!(direct(&mine) == direct(&theirs), "{subdivision:?}");
    }
}

#[test]
fn errors_are_typed() {
    let Some(gpu) = gpu() else { return };
    let big: Vec<Segment> = vec![
        Bezier::from_2d(&[[0.0, 0.0], [1.0, 1.0]]).unwrap().into(),
        Bezier::from_2d(&[[0.0, 0.0], [1e5, 1e5], [0.0, 0.0]])
            .unwrap()
            .into(),
    ];
    let opts = options(0.25, Subdivision::Pow2).with_max_level(4).unwrap();
    // The same error from both backends; the level needed is Wang's (the budget is
    // 1e-5 of the tolerance here).
    let cpu_error = tessellate_cpu(&big, &opts).unwrap_err();
    assert_eq!(gpu.tessellate(&big, &opts).unwrap_err(), cpu_error);
    match cpu_error {
        Error::LevelExceeded {
            segment: 1,
            max_level: 4,
            needed,
        } => {
            assert_eq!(needed, level_for(big[1].max_second_derivative(), 0.25));
        }
        other => panic!("{other:?}"),
    }
    let exact = opts.with_subdivision(Subdivision::Exact);
    assert!(pieces_for(big[1].max_second_derivative(), 0.25) > 16);
    assert!(matches!(
        gpu.tessellate(&big, &exact),
        Err(Error::LevelExceeded { segment: 1, .. })
    ));
    // In exact and adaptive mode too the same error, naming the level the mode
    // needs (the GPU's refusal is named by the CPU's count).
    for mode in [Subdivision::Exact, Subdivision::Adaptive] {
        let opts = opts.with_subdivision(mode);
        assert_eq!(
            gpu.tessellate(&big, &opts).unwrap_err(),
            tessellate_cpu(&big, &opts).unwrap_err()
        );
    }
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

/// Both backends on one batch: the same outcome — the same tessellation counts and
/// the guarantee on every chord, or the same typed error.
fn both(segments: &[Segment], opts: &TessellationOptions) -> Result<f64, Error> {
    let gpu = gpu().expect("a GPU");
    let g = gpu.tessellate(segments, opts);
    let c = tessellate_cpu(segments, opts);
    match (g, c) {
        (Ok(g), Ok(c)) => {
            assert!(g.vertices.iter().flatten().all(|x| x.is_finite()));
            assert_eq!(
                assert_matches(segments, opts, &g, &c),
                0,
                "no ties expected"
            );
            let worst = assert_within_tolerance(segments, &g, opts.tolerance);
            assert_within_tolerance(segments, &c, opts.tolerance);
            Ok(worst)
        }
        (Err(g), Err(c)) => {
            assert_eq!(g, c, "the same error from both backends");
            Err(g)
        }
        (g, c) => panic!(
            "the backends disagree: gpu {:?}, cpu {:?}",
            g.map(|t| t.vertices.len()),
            c.map(|t| t.vertices.len())
        ),
    }
}

fn random_bezier(rng: &mut Rng, degree: usize, lo: f64, hi: f64) -> Segment {
    let pts = (0..=degree)
        .map(|_| DVec3::new(rng.range(lo, hi), rng.range(lo, hi), 0.0))
        .collect();
    Segment::Bezier(Bezier::new(pts).unwrap())
}

#[test]
fn the_reported_inputs_keep_the_tolerance_or_fail_typed() {
    let Some(_) = gpu() else { return };
    let mut rng = Rng(808);
    let exact = |tol: f64| options(tol, Subdivision::Exact);
    let pow2 = |tol: f64| options(tol, Subdivision::Pow2);
    let zigzag = bezier(&[
        [0.0, 0.0],
        [100.0, 300.0],
        [200.0, -300.0],
        [300.0, 300.0],
        [400.0, -300.0],
        [500.0, 300.0],
        [600.0, -300.0],
        [700.0, 0.0],
    ]);
    let septics: Vec<Segment> = (0..200)
        .map(|_| random_bezier(&mut rng, 7, 0.0, 760.0))
        .collect();
    let quintics: Vec<Segment> = (0..300)
        .map(|_| random_bezier(&mut rng, 5, 0.0, 800.0))
        .collect();
    let cubics: Vec<Segment> = (0..300)
        .map(|_| random_bezier(&mut rng, 3, 0.0, 800.0))
        .collect();
    let far: Vec<Segment> = (0..1500)
        .map(|_| {
            let offset = rng.range(-1e5, 1e5);
            let scale = 10f64.powf(rng.range(-2.0, 2.0));
            random_segment(&mut rng, scale, offset)
        })
        .collect();
    let mut report = Vec::new();
    for (name, segments, opts) in [
        ("200 degree-7, exact, 1e-3", &septics, exact(1e-3)),
        ("200 degree-7, pow2, 1e-3", &septics, pow2(1e-3)),
        (
            "zig-zag, exact, 1e-3",
            &vec![zigzag.clone()],
            exact(1e-3).with_max_level(20).unwrap(),
        ),
        (
            "zig-zag, pow2, 1e-3",
            &vec![zigzag.clone()],
            pow2(1e-3).with_max_level(20).unwrap(),
        ),
        ("300 degree-5, pow2, 1e-3", &quintics, pow2(1e-3)),
        ("300 cubics, exact, 1e-3", &cubics, exact(1e-3)),
        ("1500 mixed at offsets to 1e5, exact, 0.1", &far, exact(0.1)),
        ("1500 mixed at offsets to 1e5, pow2, 0.1", &far, pow2(0.1)),
    ] {
        let worst = both(segments, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        report.push(format!("{name}: worst chord {worst:.4}× the tolerance"));
    }
    // f32 cannot resolve 0.25 at 1e7 (ulp 1): the typed error, naming the segment
    // and the finest tolerance it allows.
    let at_1e7 = bezier(&[
        [1e7, 1e7],
        [1e7 + 30.0, 1e7 + 100.0],
        [1e7 + 70.0, 1e7 - 50.0],
        [1e7 + 100.0, 1e7],
    ]);
    let batch = [bezier(&[[0.0, 0.0], [1.0, 1.0]]), at_1e7.clone()];
    match both(&batch, &pow2(0.25)) {
        Err(Error::ToleranceTooFine {
            segment: 1,
            tolerance,
            finest,
        }) => {
            assert_eq!(tolerance, 0.25);
            assert_eq!(
                finest,
                casteljau::finest_tolerance(&at_1e7, Subdivision::Pow2).unwrap()
            );
            // at least the output rounding there (half an ulp of 1e7 per
            // coordinate), budgeted twice (DESIGN.md §5): 2u·|o| ≈ 1.7
            assert!(finest > 1.0 && finest < 2.0, "{finest}");
            report.push(format!("cubic at 1e7, 0.25: refused, finest {finest:.3}"));
        }
        other => panic!("{other:?}"),
    }
    assert!(both(std::slice::from_ref(&at_1e7), &pow2(2.0)).is_ok());
    // Near the top of the f32 range, and at 1e18: finite, the same levels, no false
    // error.
    for (scale, tolerance) in [(1.0, 1e38), (1e18 / 3e38, 1e17)] {
        let huge = bezier(&[
            [0.0, 0.0],
            [3e38 * scale, 3e38 * scale],
            [-3e38 * scale, 3e38 * scale],
            [0.0, 0.0],
        ]);
        for opts in [pow2(tolerance), exact(tolerance)] {
            both(std::slice::from_ref(&huge), &opts).unwrap();
        }
        // The levels the f64 ratio gives (7.1 and 21: levels 2 and 3).
        let t = tessellate_cpu(std::slice::from_ref(&huge), &pow2(tolerance)).unwrap();
        assert_eq!(
            t.segments[0].level,
            if scale == 1.0 { 2 } else { 3 },
            "scale {scale}"
        );
    }
    eprintln!("{}", report.join("\n"));
}

#[test]
fn a_batch_past_the_u32_index_is_the_same_error_on_both() {
    let Some(gpu) = gpu() else { return };
    // 65,536 copies of a quadratic at a tolerance just above its f32 limit, where it
    // needs level 16: 65,536 × 65,537 vertices, past a u32 index. The GPU's scan
    // saturates (it used to wrap at 2^31 + 2^31), the chunk is split and counted
    // before anything is emitted.
    let q = bezier(&[[0.0, 0.0], [50.0, 100.0], [100.0, 0.0]]);
    let finest = casteljau::finest_tolerance(&q, Subdivision::Pow2).unwrap();
    let opts = (1..200)
        .map(|k| options(finest * (1.0 + k as f64 * 1e-4), Subdivision::Pow2))
        .find(|o| {
            let p = casteljau::tessellate::budget::prepare(&q).unwrap();
            let (r, band) = common::ratio_and_band(&q, o);
            casteljau::tessellate::budget::count(&p, o).map(|c| c.0) == Ok(16)
                && (r - 4f64.powi(15)).abs() > 10.0 * band
                && (r - 4f64.powi(16)).abs() > 10.0 * band
        })
        .expect("a tolerance at level 16")
        // past the u32 index, not (first) the default vertex budget
        .with_max_vertices(u64::MAX);
    let batch = vec![q; 65_536];
    let cpu = tessellate_cpu(&batch, &opts).unwrap_err();
    assert_eq!(gpu.tessellate(&batch, &opts).unwrap_err(), cpu);
    assert!(cpu.to_string().contains("4295032832"), "{cpu}");
    // A few of them fit: emitted in windows of whole segments, identical to the CPU.
    let part = &batch[..40];
    let windowed = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_chunk_vertices(200_000);
    let g = windowed.tessellate(part, &opts).unwrap();
    let c = tessellate_cpu(part, &opts).unwrap();
    assert_eq!(g.segments, c.segments);
    assert_eq!(g.vertices.len(), 40 * 65_537);
    assert_vertices(&part[..3], &g, true);
}

#[test]
fn levels_agree_across_magnitudes() {
    let Some(_) = gpu() else { return };
    // The same random curves scaled by 10^k, the tolerance with them, from 1e-30 to
    // 1e38: the count works relative to each segment's extent, so the levels stay
    // put and nothing overflows.
    let mut rng = Rng(4242);
    let base: Vec<Segment> = (0..60)
        .map(|_| {
            let n = 1 + rng.below(7) as usize;
            random_bezier(&mut rng, n, -1.0, 1.0)
        })
        .collect();
    let reference = tessellate_cpu(&base, &options(0.001, Subdivision::Pow2)).unwrap();
    for k in (-30..=38).step_by(4) {
        let s = 10f64.powi(k);
        let scaled: Vec<Segment> = base
            .iter()
            .map(|seg| {
                let Segment::Bezier(b) = seg else {
                    unreachable!()
                };
                Bezier::new(b.control_points().iter().map(|p| *p * s).collect())
                    .unwrap()
                    .into()
            })
            .collect();
        for mode in [Subdivision::Pow2, Subdivision::Exact] {
            let opts = options(0.001 * s, mode);
            both(&scaled, &opts).unwrap_or_else(|e| panic!("10^{k}: {e}"));
            if mode == Subdivision::Pow2 {
                let c = tessellate_cpu(&scaled, &opts).unwrap();
                for (i, (a, b)) in c.segments.iter().zip(&reference.segments).enumerate() {
                    assert!(
                        a.level.abs_diff(b.level) <= 1,
                        "10^{k} segment {i}: {} vs {}",
                        a.level,
                        b.level
                    );
                }
            }
        }
    }
}

#[test]
fn vertex_error_by_degree() {
    let Some(gpu) = gpu() else { return };
    // The GPU's vertex error per degree, in ulps of the extent (the f32 spacing at
    // the segment's size), beyond the rounding of the written coordinates; every
    // vertex within the derived bound (assert_vertices).
    let mut rng = Rng(77);
    let mut rows = Vec::new();
    for degree in 1..=7 {
        let segments: Vec<Segment> = (0..300)
            .map(|_| random_bezier(&mut rng, degree, 0.0, 760.0))
            .collect();
        let opts = options(0.01, Subdivision::Exact);
        let g = gpu.tessellate(&segments, &opts).unwrap();
        assert_vertices(&segments, &g, true);
        let mut worst = 0.0f64;
        for (i, s) in segments.iter().enumerate() {
            let extent = common::relative_extent(s) * 2.0;
            let ulp = 2f64.powi(extent.log2().floor() as i32 - 23);
            for v in g.segment_vertices(i) {
                let x = common::exact(s, v[3] as f64);
                for c in 0..3 {
                    let e = ((v[c] as f64 - x[c]).abs() - common::half_ulp(v[c])).max(0.0);
                    worst = worst.max(e / ulp);
                }
            }
        }
        rows.push(format!("degree {degree}: worst vertex error beyond the output rounding {worst:.2} ulp of the extent"));
    }
    eprintln!("{}", rows.join("\n"));
}

#[test]
fn the_gpu_scan_matches_its_u32_mirror() {
    let Some(gpu) = gpu() else { return };
    use casteljau::tessellate::gpu::plan::{SATURATE, scan_mirror};
    let mut rng = Rng(5);
    let level24 = (1u32 << 24) + 1;
    let cases: Vec<Vec<u32>> = vec![
        vec![],
        vec![7],
        (0..1000).map(|_| 2 + rng.below(5000) as u32).collect(),
        (0..70_001).map(|_| 2 + rng.below(70) as u32).collect(),
        // three levels of blocks of 1,024 (1,100,000 → 1,075 → 2 → 1)
        (0..1_100_000).map(|_| 2 + rng.below(9) as u32).collect(),
        // just below and at saturation, within one block
        vec![level24; 127],
        vec![level24; 128],
        // 256 values of 2^24 + 1 in one block, then 2^31 + 2^31 across blocks (it
        // wrapped to a small total before)
        vec![level24; 256],
        vec![level24; 65_536],
        (0..300)
            .map(|i| if i % 2 == 0 { level24 } else { 2 })
            .collect(),
    ];
    for counts in cases {
        let (offsets, total) = gpu.scan_counts(&counts).unwrap();
        let (want, want_total) = scan_mirror(&counts);
        assert_eq!(total, want_total, "{} counts", counts.len());
        let exact: u64 = counts.iter().map(|&c| c as u64).sum();
        if exact >= SATURATE as u64 {
            assert_eq!(total, SATURATE, "{} counts", counts.len());
        } else {
            assert_eq!(total as u64, exact);
            assert_eq!(offsets, want, "{} counts", counts.len());
        }
    }
}

#[test]
fn the_vertex_budget_is_the_same_error_on_both_backends() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(91, 3000);
    let opts = options(0.01, Subdivision::Pow2);
    let total = tessellate_cpu(&segments, &opts).unwrap().vertices.len() as u64;
    // At the total it fits; one below, it does not, before anything is emitted —
    // in one chunk, and in many (counted all before the first is emitted).
    let chunked = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_chunk_segments(500);
    for t in [gpu, &chunked] {
        assert_eq!(
            t.tessellate(&segments, &opts.with_max_vertices(total))
                .unwrap()
                .vertices
                .len() as u64,
            total
        );
        let tight = opts.with_max_vertices(total - 1);
        let cpu = tessellate_cpu(&segments, &tight).unwrap_err();
        match &cpu {
            Error::VertexBudget {
                vertices,
                max_vertices,
                largest,
            } => {
                assert_eq!((*vertices, *max_vertices), (total, total - 1));
                assert_eq!(largest.len(), 3);
                assert!(largest[0].1 >= largest[1].1 && largest[1].1 >= largest[2].1);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(t.tessellate(&segments, &tight).unwrap_err(), cpu);
        assert_eq!(t.tessellate_resident(&segments, &tight).unwrap_err(), cpu);
    }
}

// ---------------------------------------------------------------- resident input

#[test]
fn an_uploaded_batch_retessellates_as_the_host_path_does() {
    let Some(gpu) = gpu() else { return };
    // A tessellator of its own: the test reads how its pool behaves.
    let own = GpuTessellator::new(gpu.context().clone()).unwrap();
    let mut segments = random_batch(21, 4000);
    let opts = options(0.25, Subdivision::Pow2);
    segments.retain(|s| casteljau::finest_tolerance(s, Subdivision::Exact).unwrap() < 0.009);
    let batch = own.upload(&segments).unwrap();
    assert_eq!(batch.len(), segments.len());
    let mut out = casteljau::Tessellation::default();
    // Coarse, fine, coarse again, each mode: the held output is too small at first
    // (and again after each step finer), then large enough.
    let mut fused = 0;
    let mut separate = 0;
    for (tolerance, mode) in [
        (1.0, Subdivision::Pow2),
        (0.25, Subdivision::Exact),
        (0.01, Subdivision::Pow2),
        (0.5, Subdivision::Exact),
        (0.01, Subdivision::Exact),
        (0.05, Subdivision::Adaptive),
        (0.25, Subdivision::Adaptive),
    ] {
        let o = TessellationOptions {
            tolerance,
            ..opts.with_subdivision(mode)
        };
        let host = own.tessellate(&segments, &o).unwrap();
        let timings = own.tessellate_batch_into(&batch, &o, &mut out).unwrap();
        assert_eq!(out, host, "{tolerance} {mode:?}");
        fused += timings.fused;
        separate += timings.separate;
        // Resident, dropped each time: the next call writes into its buffers.
        for _ in 0..2 {
            let (resident, t) = own.tessellate_batch_timed(&batch, &o).unwrap();
            assert_eq!(
                own.read_resident(&resident).unwrap(),
                host,
                "{tolerance} {mode:?}"
            );
            fused += t.fused;
            separate += t.separate;
        }
        let cpu = tessellate_cpu(&segments, &o).unwrap();
        if mode == Subdivision::Adaptive {
            // The same counts but at ties; placements may differ by a rounding.
            assert_matches(&segments, &o, &host, &cpu);
        } else {
            assert_eq!(cpu.segments, host.segments);
        }
    }
    // Every coarser-or-equal step after the first emits in the count's submission;
    // the first call and every step finer needs its own emit.
    assert!(fused >= 8, "fused {fused}, separate {separate}");
    assert!(separate >= 3, "fused {fused}, separate {separate}");
}

#[test]
fn an_uploaded_batch_refuses_as_the_host_path_does() {
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(22, 500);
    let batch = gpu.upload(&segments).unwrap();
    // Too fine for some segments; over the level; over the vertex budget.
    let fine = options(1e-3, Subdivision::Exact);
    let low = options(0.01, Subdivision::Pow2).with_max_level(3).unwrap();
    let budget = options(0.01, Subdivision::Pow2).with_max_vertices(1000);
    let mut out = casteljau::Tessellation::default();
    for o in [fine, low, budget] {
        let host = gpu.tessellate(&segments, &o).unwrap_err();
        assert_eq!(
            gpu.tessellate_batch_into(&batch, &o, &mut out).unwrap_err(),
            host
        );
        assert_eq!(gpu.tessellate_batch(&batch, &o).unwrap_err(), host);
        assert!(out.vertices.is_empty() && out.segments.is_empty());
    }
    // An invalid segment is refused at upload, by index.
    let mut bad = segments.clone();
    bad[321] = Bezier::from_2d(&[[0.0, 0.0], [1e300, 0.0]]).unwrap().into();
    assert!(matches!(
        gpu.upload(&bad),
        Err(Error::Segment { segment: 321, .. })
    ));
}

#[test]
fn every_layout_stores_the_same_positions() {
    use casteljau::tessellate::gpu::VertexLayout;
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(23, 3000);
    let opts = options(0.25, Subdivision::Exact);
    let (segments, _) = honourable(segments, &opts);
    let reference = gpu.tessellate(&segments, &opts).unwrap();
    let vec3 = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_layout(VertexLayout::Vec3);
    let vec2 = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_layout(VertexLayout::Vec2);
    let mut v3: Vec<[f32; 3]> = Vec::new();
    let mut v2: Vec<[f32; 2]> = Vec::new();
    let mut ranges = Vec::new();
    vec3.tessellate_vertices_into(&segments, &opts, &mut v3, &mut ranges)
        .unwrap();
    assert_eq!(ranges, reference.segments);
    let xyz: Vec<[f32; 3]> = reference
        .vertices
        .iter()
        .map(|v| [v[0], v[1], v[2]])
        .collect();
    assert_eq!(v3, xyz);
    vec2.tessellate_vertices_into(&segments, &opts, &mut v2, &mut ranges)
        .unwrap();
    let xy: Vec<[f32; 2]> = reference.vertices.iter().map(|v| [v[0], v[1]]).collect();
    assert_eq!(v2, xy);
    assert_eq!(ranges, reference.segments);
    // Resident, uploaded, read back in the layout; twice (the second into the
    // first's buffers).
    let batch = vec2.upload(&segments).unwrap();
    for _ in 0..2 {
        let resident = vec2.tessellate_batch(&batch, &opts).unwrap();
        assert_eq!(resident.layout, VertexLayout::Vec2);
        let mut back: Vec<[f32; 2]> = Vec::new();
        vec2.read_into(&resident, &mut back, &mut ranges).unwrap();
        assert_eq!(back, xy);
        assert_eq!(ranges, reference.segments);
        // A vec4 Tessellation cannot hold it; a vertex type of the wrong size is refused.
        assert!(matches!(
            vec2.read_resident(&resident),
            Err(Error::InvalidArgument(_))
        ));
        let mut wrong: Vec<[f32; 4]> = Vec::new();
        assert!(matches!(
            vec2.read_into(&resident, &mut wrong, &mut ranges),
            Err(Error::InvalidArgument(_))
        ));
    }
}

#[test]
fn reused_vectors_are_overwritten_and_cut_to_the_result() {
    use casteljau::tessellate::gpu::VertexLayout;
    let Some(gpu) = gpu() else { return };
    let vec2 = GpuTessellator::new(gpu.context().clone())
        .unwrap()
        .with_layout(VertexLayout::Vec2);
    let opts = options(0.25, Subdivision::Exact);
    let big = random_batch(41, 60_000);
    let small = &big[..1000];
    let fresh = |segments: &[Segment]| {
        let (mut v, mut r) = (Vec::<[f32; 2]>::new(), Vec::new());
        vec2.tessellate_vertices_into(segments, &opts, &mut v, &mut r)
            .unwrap();
        (v, r)
    };
    let (big_v, big_r) = fresh(&big);
    let (small_v, small_r) = fresh(small);
    // Large enough for the copy that is split over the cores.
    assert!(big_v.len() * 8 > 1 << 22, "{}", big_v.len());
    // Held vectors longer than the result and full of other values, then shorter
    // ones, then as long: the same result each time.
    let (mut v, mut r) = (vec![[f32::NAN; 2]; 2 * big_v.len()], Vec::new());
    for (segments, want_v, want_r) in [
        (&big[..], &big_v, &big_r),
        (small, &small_v, &small_r),
        (&big[..], &big_v, &big_r),
        (&big[..], &big_v, &big_r),
    ] {
        vec2.tessellate_vertices_into(segments, &opts, &mut v, &mut r)
            .unwrap();
        assert!(v == *want_v && r == *want_r);
    }
    let resident = vec2.tessellate_resident(&big, &opts).unwrap();
    let mut back = vec![[1.0f32; 2]; big_v.len() + 7];
    vec2.read_into(&resident, &mut back, &mut r).unwrap();
    assert!(back == big_v && r == big_r);
    // An uploaded batch, in one call, into the held vectors.
    let uploaded = vec2.upload(&big).unwrap();
    let mut back = vec![[1.0f32; 2]; 3];
    vec2.tessellate_batch_vertices_into(&uploaded, &opts, &mut back, &mut r)
        .unwrap();
    assert!(back == big_v && r == big_r);
    let mut wrong: Vec<[f32; 4]> = Vec::new();
    assert!(
        vec2.tessellate_batch_vertices_into(&uploaded, &opts, &mut wrong, &mut r)
            .is_err()
    );
}

#[test]
fn f32_input_packs_as_the_f64_segments_do() {
    use casteljau::tessellate::gpu::BezierF32;
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(24);
    let mut flat = Vec::new();
    for _ in 0..2000 {
        let (x, y) = (rng.range(-1e3, 1e3) as f32, rng.range(-1e3, 1e3) as f32);
        for _ in 0..4 {
            flat.push([
                x + rng.range(-16.0, 16.0) as f32,
                y + rng.range(-16.0, 16.0) as f32,
            ]);
        }
    }
    let cubics = BezierF32::new_2d(&flat, 3).unwrap();
    assert_eq!(cubics.len(), 2000);
    let segments: Vec<Segment> = flat
        .chunks(4)
        .map(|c| {
            let p: Vec<[f64; 2]> = c.iter().map(|q| [q[0] as f64, q[1] as f64]).collect();
            Bezier::from_2d(&p).unwrap().into()
        })
        .collect();
    let opts = options(0.25, Subdivision::Exact);
    let host = gpu.tessellate(&segments, &opts).unwrap();
    let batch = gpu.upload_f32(cubics).unwrap();
    let mut out = casteljau::Tessellation::default();
    gpu.tessellate_batch_into(&batch, &opts, &mut out).unwrap();
    assert_eq!(out, host);
    // 3D quadratics.
    let flat3: Vec<[f32; 3]> = (0..300)
        .map(|i| [i as f32, (i * i % 17) as f32, (i % 5) as f32])
        .collect();
    let quads = BezierF32::new_3d(&flat3, 2).unwrap();
    let segments3: Vec<Segment> = flat3
        .chunks(3)
        .map(|c| {
            Bezier::new(
                c.iter()
                    .map(|q| DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64))
                    .collect(),
            )
            .unwrap()
            .into()
        })
        .collect();
    gpu.tessellate_batch_into(&gpu.upload_f32(quads).unwrap(), &opts, &mut out)
        .unwrap();
    assert_eq!(out, gpu.tessellate(&segments3, &opts).unwrap());
    // Bad input is named.
    assert!(BezierF32::new(&[0.0; 7], 2, 3).is_err());
    assert!(BezierF32::new(&[0.0; 8], 4, 1).is_err());
    assert!(BezierF32::new(&[0.0; 16], 2, 8).is_err());
    let mut nan = flat.clone();
    nan[4 * 7 + 2][1] = f32::NAN;
    assert!(matches!(
        gpu.upload_f32(BezierF32::new_2d(&nan, 3).unwrap()),
        Err(Error::Segment { segment: 7, .. })
    ));
}

#[test]
fn a_batch_in_the_callers_buffers() {
    use casteljau::tessellate::gpu::GpuBatch;
    use casteljau::tessellate::gpu::layout::{Packed, pack};
    use wgpu::util::DeviceExt;
    let Some(gpu) = gpu() else { return };
    let segments = random_batch(25, 2000);
    let opts = options(0.5, Subdivision::Pow2);
    let (segments, _) = honourable(segments, &opts);
    let mut packed = Packed::default();
    pack(&segments, 0, &mut packed).unwrap();
    let device = gpu.context().device();
    let buffer = |contents: &[u8], usage| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("caller's"),
            contents,
            usage,
        })
    };
    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
    let batch = GpuBatch::from_buffers(
        buffer(bytemuck::cast_slice(&packed.segments), usage),
        buffer(bytemuck::cast_slice(&packed.points), usage),
        segments.len(),
    )
    .unwrap();
    let mut out = casteljau::Tessellation::default();
    gpu.tessellate_batch_into(&batch, &opts, &mut out).unwrap();
    // The count computes the bounds of the caller's buffers itself, in f32 (the
    // host path packs them, in f64): the same result here (no segment of this
    // batch lies within the f32 rounding of a level's boundary).
    assert_eq!(out, gpu.tessellate(&segments, &opts).unwrap());
    // In exact and adaptive mode, the CPU's counts but for ties, and the
    // tolerance kept.
    for mode in [Subdivision::Exact, Subdivision::Adaptive] {
        let opts = options(0.5, mode);
        gpu.tessellate_batch_into(&batch, &opts, &mut out).unwrap();
        let cpu = tessellate_cpu(&segments, &opts).unwrap();
        assert_matches(&segments, &opts, &out, &cpu);
        if mode == Subdivision::Exact {
            assert_within_tolerance(&segments, &out, 0.5);
        } else {
            common::assert_hausdorff(&segments, &out, 0.5);
        }
    }
    // Ends written as `origin + point` in f32 (not the input's end points
    // rounded, as `pack` writes them) pass, and are the vertices written.
    let mut sums = packed.clone();
    for s in &mut sums.segments {
        let (first, last) = (s.first_point as usize, (s.first_point + s.info) as usize);
        s.start = std::array::from_fn(|i| s.origin[i] + sums.points[first][i]);
        s.end = std::array::from_fn(|i| s.origin[i] + sums.points[last][i]);
    }
    let batch_of_sums = GpuBatch::from_buffers(
        buffer(bytemuck::cast_slice(&sums.segments), usage),
        buffer(bytemuck::cast_slice(&sums.points), usage),
        segments.len(),
    )
    .unwrap();
    gpu.tessellate_batch_into(&batch_of_sums, &opts, &mut out)
        .unwrap();
    for (s, r) in sums.segments.iter().zip(&out.segments) {
        let (first, last) = (r.first as usize, (r.first + r.count - 1) as usize);
        assert_eq!(out.vertices[first][..3], s.start);
        assert_eq!(out.vertices[last][..3], s.end);
    }
    // Refusals read the caller's segment back for their figures.
    let fine = options(1e-9, Subdivision::Pow2);
    assert_eq!(
        gpu.tessellate_batch_into(&batch, &fine, &mut out)
            .unwrap_err(),
        gpu.tessellate(&segments, &fine).unwrap_err()
    );
    // What is not a segment is refused, named, in every mode: a point or an end
    // that is not finite, a degree outside 1 to 7, points past the buffer's (on
    // the host path these never reach the GPU).
    let bad = |edit: &dyn Fn(&mut Packed)| {
        let mut broken = packed.clone();
        edit(&mut broken);
        GpuBatch::from_buffers(
            buffer(bytemuck::cast_slice(&broken.segments), usage),
            buffer(bytemuck::cast_slice(&broken.points), usage),
            segments.len(),
        )
        .unwrap()
    };
    // A cubic (the count's straight-line path) and a segment of another degree.
    let cubic = packed.segments.iter().position(|s| s.info == 3).unwrap();
    let other = packed.segments.iter().position(|s| s.info != 3).unwrap();
    for k in [cubic, other] {
        let first = packed.segments[k].first_point as usize;
        type Edit<'a> = &'a dyn Fn(&mut Packed);
        // An end off by four times its allowance (three after its rounding) in
        // one coordinate: about 2^-24·(2|origin| + 3|point|) + 2^-122 (the end's
        // z in a planar segment: 2^-120).
        let nudged = |p: &mut Packed, last: bool, i: usize| {
            let s = &mut p.segments[k];
            let q = p.points[first + if last { s.info as usize } else { 0 }];
            let (o, q) = (s.origin[i] as f64, q[i] as f64);
            let allowed = (2.0 * o.abs() + 3.0 * q.abs()) / (1u64 << 24) as f64 + 2f64.powi(-122);
            let v = if last { &mut s.end } else { &mut s.start };
            v[i] = (o + q + 4.0 * allowed) as f32;
        };
        let cases: [(Edit, &str); 11] = [
            (
                &|p| p.points[first + 1][1] = f32::NAN,
                "packed control point 1",
            ),
            (
                &|p| p.points[first][0] = f32::INFINITY,
                "packed control point 0",
            ),
            (&|p| p.segments[k].end[2] = f32::NAN, "packed end"),
            (&|p| p.segments[k].info = 9, "packed degree 9"),
            (&|p| p.segments[k].info = 0, "packed degree 0"),
            // Ends away from the curve's (a unit, against an allowance of about
            // 2^-24·3,000 at these coordinates).
            (&|p| p.segments[k].start[1] += 1.0, "packed start"),
            (&|p| p.segments[k].end[0] -= 1.0, "packed end"),
            (&|p| nudged(p, false, 1), "packed start"),
            (&|p| nudged(p, true, 2), "packed end"),
            // Control points past the buffer's: the last one, and far past (where
            // first_point + degree would wrap in u32).
            (
                &|p| p.segments[k].first_point = p.points.len() as u32 - 1,
                "run past the points buffer",
            ),
            (
                &|p| p.segments[k].first_point = u32::MAX - 1,
                "run past the points buffer",
            ),
        ];
        for (edit, says) in cases {
            let batch = bad(edit);
            for mode in [Subdivision::Pow2, Subdivision::Exact, Subdivision::Adaptive] {
                let err = gpu
                    .tessellate_batch_into(&batch, &options(0.5, mode), &mut out)
                    .unwrap_err();
                assert!(
                    matches!(err, Error::Segment { segment, .. } if segment == k)
                        && err.to_string().contains(says),
                    "segment {k}: {says} in {mode:?}: {err}"
                );
            }
        }
    }
    // Points past the buffer's are refused by the count itself, whatever the
    // texels there hold: on a fresh tessellator they are zeros, which would
    // make this line of zeros, drawn from texels 2 and 3 of a buffer of two
    // points, a segment that passes every other check.
    {
        let fresh = GpuTessellator::from_env().unwrap();
        let device = fresh.context().device();
        let make = |contents: &[u8]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("caller's"),
                contents,
                usage,
            })
        };
        let header = casteljau::tessellate::gpu::layout::GpuSegment {
            origin: [0.0; 3],
            first_point: 2,
            start: [0.0; 3],
            info: 1,
            end: [0.0; 3],
            _pad: 0,
        };
        let batch = GpuBatch::from_buffers(
            make(bytemuck::bytes_of(&header)),
            make(bytemuck::cast_slice(&[[0.0f32; 4]; 2])),
            1,
        )
        .unwrap();
        let mut out = casteljau::Tessellation::default();
        let err = fresh
            .tessellate_batch_into(&batch, &opts, &mut out)
            .unwrap_err();
        assert!(
            err.to_string().contains("run past the points buffer"),
            "{err}"
        );
    }
    // The check sums origin and point without error: a start 2^-23 below an
    // origin of 1 + 2^-11, with a first point of 3·2^-26 (which the f32 sum
    // rounds away), is off by 2.75·2^-24, over its allowance of 2.001·2^-24 (the
    // rounded sum alone would see 2·2^-24 and pass it); 2^-23 above, by 1.25·2^-24,
    // within it. A line (the count's general path) and a cubic.
    let o = 1.0 + 2f32.powi(-11);
    let tiny = |x: f32| [x * 2f32.powi(-26), 0.0, 0.0, 0.0];
    for degree in [1u32, 3] {
        let points: Vec<[f32; 4]> = (0..=degree).map(|i| tiny(3.0 - 2.0 * i as f32)).collect();
        let end = o + points[degree as usize][0];
        for (start, passes) in [(o - 2f32.powi(-23), false), (o + 2f32.powi(-23), true)] {
            let header = casteljau::tessellate::gpu::layout::GpuSegment {
                origin: [o, 0.0, 0.0],
                first_point: 0,
                start: [start, 0.0, 0.0],
                info: degree,
                end: [end, 0.0, 0.0],
                _pad: 0,
            };
            let batch = GpuBatch::from_buffers(
                buffer(bytemuck::bytes_of(&header), usage),
                buffer(bytemuck::cast_slice(&points), usage),
                1,
            )
            .unwrap();
            let result = gpu.tessellate_batch_into(&batch, &opts, &mut out);
            match result {
                Ok(_) => assert!(passes, "degree {degree}: start {start} passed"),
                Err(e) => assert!(
                    !passes && e.to_string().contains("packed start"),
                    "degree {degree}: start {start}: {e}"
                ),
            }
        }
    }
    // Unusable buffers are named.
    let storage_only = buffer(
        bytemuck::cast_slice(&packed.points),
        wgpu::BufferUsages::STORAGE,
    );
    let err = GpuBatch::from_buffers(
        buffer(bytemuck::cast_slice(&packed.segments), usage),
        storage_only,
        segments.len(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("points buffer"), "{err}");
    let short = GpuBatch::from_buffers(
        buffer(bytemuck::cast_slice(&packed.segments[..10]), usage),
        buffer(bytemuck::cast_slice(&packed.points), usage),
        segments.len(),
    )
    .unwrap_err();
    assert!(short.to_string().contains("segments buffer"), "{short}");
}

#[test]
fn the_count_shaders_level_is_exact_at_the_powers_of_four() {
    use casteljau::tessellate::gpu::shaders;
    let Some(_) = gpu() else { return };
    // Every power of two the count can meet, and the f32 values either side of
    // it, where the level steps (4^L ≥ r: L at r = 4^L, L + 1 just above it).
    let mut ratios = vec![0.0f32, 0.5, 1.0, 1.5];
    for e in 0..=120 {
        let p = 2f32.powi(e);
        ratios.extend([
            f32::from_bits(p.to_bits() - 1),
            p,
            f32::from_bits(p.to_bits() + 1),
            p * 1.5,
        ]);
    }
    ratios.retain(|r| *r <= 2f32.powi(120));
    // The count shader's own level_for, run over the ratios.
    let bits: Vec<u32> = ratios.iter().map(|r| r.to_bits()).collect();
    let levels = run_words(
        shaders::COUNT,
        "words_out[i] = level_for(bitcast<f32>(words_in[i]));",
        &bits,
        ratios.len(),
    );
    for (r, level) in ratios.iter().zip(&levels) {
        assert_eq!(
            *level,
            casteljau::tessellate::level_for_ratio(*r as f64),
            "ratio {r:e}"
        );
    }
}

/// Runs `body` (WGSL statements over `i`, the invocation, the input words
/// `words_in` and the outputs `words_out`) once per output word, appended to
/// `prefix`, on the GPU: the output words.
fn run_words(prefix: &str, body: &str, input: &[u32], outputs: usize) -> Vec<u32> {
    use wgpu::util::DeviceExt;
    assert!(outputs > 0, "no outputs");
    let gpu = gpu().expect("a GPU");
    let source = format!(
        "{prefix}\n@group(0) @binding(10) var<storage, read> words_in: array<u32>;\n\
         @group(0) @binding(11) var<storage, read_write> words_out: array<u32>;\n\
         @compute @workgroup_size(64) fn words_test(@builtin(global_invocation_id) gid: vec3<u32>,\n\
         @builtin(num_workgroups) groups: vec3<u32>) {{\n\
         let i = gid.x + gid.y * groups.x * 64u;\n\
         if i < arrayLength(&words_out) {{ {body} }}\n}}"
    );
    let device = gpu.context().device();
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("words test"),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("words test"),
        layout: None,
        module: &module,
        entry_point: Some("words_test"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("words in"),
        // (A binding holds at least one word.)
        contents: bytemuck::cast_slice(if input.is_empty() { &[0] } else { input }),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let size = outputs as u64 * 4;
    let output = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("words out"),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("words read back"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 10,
                resource: input.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 11,
                resource: output.as_entire_binding(),
            },
        ],
    });
    let groups = (outputs as u32).div_ceil(64);
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(groups.min(65535), groups.div_ceil(65535), 1);
    }
    encoder.copy_buffer_to_buffer(&output, 0, &staging, 0, size);
    gpu.context().queue().submit([encoder.finish()]);
    staging.map_async(wgpu::MapMode::Read, .., |r| r.unwrap());
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    bytemuck::cast_slice(&staging.get_mapped_range(..).unwrap()).to_vec()
}

#[test]
fn the_placements_quotients_are_exact() {
    use casteljau::tessellate::gpu::shaders;
    let Some(_) = gpu() else { return };
    // The placement's integer quotients, which the shader estimates in f32 and
    // corrects, against exact integer division: floor(d·2^19 / w) for d < w ≤
    // 2^16 and round(k·MASS / pieces) (halves up) for k ≤ pieces ≤ 512. Every
    // pair for small divisors and every k; for large divisors, the numerators
    // whose quotient lies just below or at an integer (where an estimate off by
    // its rounding would floor to the wrong side) and a spread of others.
    let mut pairs = Vec::new();
    for w in 1..=300u32 {
        pairs.extend((0..w).map(|d| (d, w)));
    }
    let mut rng = Rng(977);
    for _ in 0..4000 {
        // An odd divisor (2^19 is invertible modulo it, by ⌈w/2⌉ to the 19th):
        // the d with d·2^19 ≡ ±1, ±2 (mod w), the quotient just above or below an
        // integer; and random d.
        let w = (301 + rng.below(65_235)) as u32 | 1;
        let half = (w as u64).div_ceil(2);
        let inverse = (0..19).fold(1u64, |x, _| x * half % w as u64);
        for residue in [1, w - 1, 2, w - 2] {
            pairs.push(((residue as u64 * inverse % w as u64) as u32, w));
        }
        pairs.push((rng.below(w as u64) as u32, w));
        pairs.push((w - 1, w));
        let even = (301 + rng.below(65_235)) as u32 & !1;
        pairs.push((rng.below(even as u64) as u32, even));
    }
    pairs.push((65_535, 65_536));
    pairs.push((1, 65_536));
    // The shader's `function` of each pair.
    let run_pairs = |function: &str, pairs: &[(u32, u32)]| {
        let input: Vec<u32> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
        let body = format!("words_out[i] = {function}(words_in[2u * i], words_in[2u * i + 1u]);");
        run_words(shaders::COUNT_ADAPTIVE, &body, &input, pairs.len())
    };
    let got = run_pairs("placement_within", &pairs);
    for (&(d, w), g) in pairs.iter().zip(&got) {
        assert_eq!(*g as u64, ((d as u64) << 19) / w as u64, "d {d}, w {w}");
    }
    let mass = casteljau::tessellate::adaptive::MASS as u64;
    let pieces: Vec<(u32, u32)> = (1..=512u32)
        .flat_map(|n| (0..=n).map(move |k| (k, n)))
        .collect();
    let got = run_pairs("placement_mass_of", &pieces);
    for (&(k, n), g) in pieces.iter().zip(&got) {
        let (k, n) = (k as u64, n as u64);
        assert_eq!(*g as u64, (2 * k * mass + n) / (2 * n), "k {k}, pieces {n}");
    }
}

// ---------------------------------------------------------------- rendering

mod rendering {
    use super::*;
    use casteljau::render::{
        Cap, GpuStroke, Image, Join, MAX_STROKE_WIDTH, RenderOptions, Renderer, StrokeStyle,
        Transform, joins,
    };

    fn renderer() -> Option<(&'static GpuTessellator, &'static Renderer)> {
        static RENDERER: OnceLock<Option<Renderer>> = OnceLock::new();
        let gpu = gpu()?;
        let r = RENDERER
            .get_or_init(|| Some(Renderer::new(gpu.context()).expect("render pipelines")))
            .as_ref()?;
        Some((gpu, r))
    }

    const IDENTITY: Transform = Transform {
        scale: [1.0, 1.0],
        offset: [0.0, 0.0],
    };

    /// Strokes `segments` (joined where they meet) at `width` pixels, with a
    /// quarter-pixel tolerance, black on white.
    fn stroke_image(segments: &[Segment], width: f32, join: Join, cap: Cap, size: u32) -> Image {
        let (gpu, r) = renderer().expect("gpu");
        let opts = options(0.25, Subdivision::Exact);
        let resident = gpu.tessellate_resident(segments, &opts).unwrap();
        let style = StrokeStyle {
            join,
            cap,
            ..StrokeStyle::new(width)
        };
        let stroke = r
            .stroke(&resident, &joins(segments, &[]), &IDENTITY, &style)
            .unwrap();
        r.render_stroke(&stroke, &RenderOptions::new(size, size))
            .unwrap()
    }

    fn inked(p: [u8; 4]) -> bool {
        p[0] < 8 && p[1] < 8 && p[2] < 8
    }

    fn clear(p: [u8; 4]) -> bool {
        p == [255, 255, 255, 255]
    }

    /// Every pixel whose square lies at least `margin` inside `inside` is inked,
    /// every one at least `margin` outside is clear: `distance(x, y)` is signed
    /// (negative inside) from the pixel centre. Returns the pixels checked.
    fn check_shape(image: &Image, distance: impl Fn(f64, f64) -> f64, margin: f64) -> usize {
        let mut checked = 0;
        for y in 0..image.height {
            for x in 0..image.width {
                let d = distance(x as f64 + 0.5, y as f64 + 0.5);
                let p = image.pixel(x, y);
                // A pixel's square reaches 0.71 from its centre; the polyline is
                // within 0.25 of the curve.
                if d < -(0.71 + 0.25 + margin) {
                    assert!(inked(p), "({x}, {y}) at {d:.2} inside is {p:?}");
                    checked += 1;
                } else if d > 0.71 + 0.25 + margin {
                    assert!(clear(p), "({x}, {y}) at {d:.2} outside is {p:?}");
                    checked += 1;
                }
            }
        }
        checked
    }

    #[test]
    fn a_circle_of_four_cubics() {
        if renderer().is_none() {
            return;
        }
        let (c, r) = (128.0, 100.0);
        let k = 0.552_284_749_831 * r;
        let quarter = |a: [f64; 2], b: [f64; 2], e: [f64; 2], f: [f64; 2]| -> Segment {
            Bezier::from_2d(&[a, b, e, f]).unwrap().into()
        };
        let circle = vec![
            quarter([c + r, c], [c + r, c + k], [c + k, c + r], [c, c + r]),
            quarter([c, c + r], [c - k, c + r], [c - r, c + k], [c - r, c]),
            quarter([c - r, c], [c - r, c - k], [c - k, c - r], [c, c - r]),
            quarter([c, c - r], [c + k, c - r], [c + r, c - k], [c + r, c]),
        ];
        let image = stroke_image(&circle, 6.0, Join::Miter, Cap::Butt, 256);
        // The cubic circle is within 0.03 of the true one.
        let checked = check_shape(&image, |x, y| ((x - c).hypot(y - c) - r).abs() - 3.0, 0.05);
        assert!(checked > 60_000, "{checked}");
        // The ring is inked all round, the centre and the corners clear.
        assert!(inked(image.pixel(228, 128)) && inked(image.pixel(128, 28)));
        assert!(clear(image.pixel(128, 128)) && clear(image.pixel(2, 2)));
    }

    #[test]
    fn a_straight_line_with_each_cap() {
        if renderer().is_none() {
            return;
        }
        let line: Segment = Bezier::from_2d(&[[40.3, 60.0], [200.7, 60.0]])
            .unwrap()
            .into();
        for (cap, extra) in [(Cap::Butt, 0.0), (Cap::Square, 4.0), (Cap::Round, 4.0)] {
            let image = stroke_image(std::slice::from_ref(&line), 8.0, Join::Miter, cap, 256);
            let checked = check_shape(
                &image,
                |x, y| {
                    let dy = (y - 60.0).abs() - 4.0;
                    let dx = (40.3 - extra - x).max(x - 200.7 - extra);
                    match cap {
                        // The round cap: distance to the segment.
                        Cap::Round => {
                            let cx = x.clamp(40.3, 200.7);
                            (x - cx).hypot(y - 60.0) - 4.0
                        }
                        _ => dx.max(dy),
                    }
                },
                0.0,
            );
            assert!(checked > 60_000, "{cap:?}: {checked}");
        }
    }

    /// A segment that is one point (a zero-length subpath) is capped along the x
    /// axis, as SVG draws one: a disc of the width with round caps, a square of
    /// the width with square caps, nothing with butt caps.
    #[test]
    fn a_point_with_each_cap() {
        if renderer().is_none() {
            return;
        }
        let (cx, cy) = (100.3, 120.6);
        let dot: Segment = Bezier::from_2d(&[[cx, cy], [cx, cy], [cx, cy], [cx, cy]])
            .unwrap()
            .into();
        for cap in [Cap::Butt, Cap::Square, Cap::Round] {
            let image = stroke_image(std::slice::from_ref(&dot), 20.0, Join::Miter, cap, 256);
            let checked = match cap {
                Cap::Butt => (0..256 * 256)
                    .map(|i| assert!(clear(image.pixel(i % 256, i / 256)), "{i}"))
                    .count(),
                // The round cap's half discs are fans of 8 triangles: their chords
                // are within 10 · (1 − cos(π/16)) = 0.19 of the circle, inside the
                // check's 0.25.
                Cap::Round => check_shape(&image, |x, y| (x - cx).hypot(y - cy) - 10.0, 0.0),
                Cap::Square => check_shape(
                    &image,
                    |x, y| (x - cx).abs().max((y - cy).abs()) - 10.0,
                    0.0,
                ),
            };
            assert!(checked > 60_000, "{cap:?}: {checked}");
            // Inked at the point but for butt caps.
            let centre = image.pixel(cx as u32, cy as u32);
            assert_eq!(inked(centre), cap != Cap::Butt, "{cap:?}: {centre:?}");
        }
    }

    /// A point at the end of a longer path (a repeated last or first point, as
    /// `M 60 40 L 60 200 L 60 200`) caps the path along its last chord: a square
    /// cap past the line's end, not one along the x axis beside it.
    #[test]
    fn a_point_at_a_paths_end_caps_it_along_the_path() {
        if renderer().is_none() {
            return;
        }
        let line = bezier(&[[60.0, 40.0], [60.0, 200.0]]);
        let at = |y: f64| bezier(&[[60.0, y], [60.0, y]]);
        // The line with square caps: x in [56, 64], y in [36, 204].
        let capped = |x: f64, y: f64| ((x - 60.0).abs() - 4.0).max((36.0 - y).max(y - 204.0));
        for path in [vec![line.clone(), at(200.0)], vec![at(40.0), line.clone()]] {
            let image = stroke_image(&path, 8.0, Join::Miter, Cap::Square, 256);
            let checked = check_shape(&image, capped, 0.0);
            assert!(checked > 60_000, "{checked}");
        }
    }

    #[test]
    fn a_thick_square_with_miter_and_bevel_joins() {
        if renderer().is_none() {
            return;
        }
        let side =
            |a: [f64; 2], b: [f64; 2]| -> Segment { Bezier::from_2d(&[a, b]).unwrap().into() };
        let square = vec![
            side([60.0, 60.0], [180.0, 60.0]),
            side([180.0, 60.0], [180.0, 180.0]),
            side([180.0, 180.0], [60.0, 180.0]),
            side([60.0, 180.0], [60.0, 60.0]),
        ];
        // A closed path: the first side continues the last.
        assert_eq!(
            joins(&square, &[]),
            vec![Some(3), Some(0), Some(1), Some(2)]
        );
        let ring = |x: f64, y: f64| {
            let outer = (x - 120.0).abs().max((y - 120.0).abs()) - 70.0;
            let inner = 50.0 - (x - 120.0).abs().max((y - 120.0).abs());
            outer.max(inner)
        };
        let image = stroke_image(&square, 20.0, Join::Miter, Cap::Butt, 240);
        assert!(check_shape(&image, ring, 0.0) > 50_000);
        // Bevelled, the outer corners are cut: distance to the corner along the
        // diagonal beyond the bevel line is clear.
        let image = stroke_image(&square, 20.0, Join::Bevel, Cap::Butt, 240);
        for (x, y) in [(52, 52), (187, 52), (187, 187), (52, 187)] {
            assert!(clear(image.pixel(x, y)), "corner ({x}, {y})");
        }
        assert!(inked(image.pixel(120, 52)) && inked(image.pixel(56, 56)));
    }

    #[test]
    fn drawing_from_the_gpu_buffers_matches_the_read_back_path() {
        let Some((gpu, r)) = renderer() else { return };
        let segments: Vec<Segment> = random_batch(31, 300)
            .into_iter()
            .filter(|s| matches!(s, Segment::Bezier(_)))
            .collect();
        let opts = options(0.5, Subdivision::Pow2);
        let resident = gpu.tessellate_resident(&segments, &opts).unwrap();
        let view = Transform::fit([-300.0, -300.0, 600.0, 600.0], 200, 200);
        let ro = RenderOptions::new(200, 200);
        let args = r.draw_args(&resident).unwrap();
        let indirect = r.render_lines(&resident, &args, &view, &ro).unwrap();
        let host = gpu.read_resident(&resident).unwrap();
        let read_back = r.render_host_lines(&host, &view, &ro).unwrap();
        assert_eq!(indirect, read_back);
        assert!(
            indirect.pixels.chunks(4).any(|p| p[0] < 128),
            "nothing drawn"
        );
        // The line list draws the same chords: a strip's segments rasterize by the
        // same rules as a list's, so the images are equal pixel for pixel.
        let indices = r.line_list(&resident).unwrap();
        let list = r.render_line_list(&resident, &indices, &view, &ro).unwrap();
        assert_eq!(list, indirect);
        // Buffers of another length than the chunks are another tessellation's:
        // refused, not drawn in part.
        assert!(matches!(
            r.render_lines(&resident, &args[..0], &view, &ro),
            Err(Error::InvalidArgument(_))
        ));
        assert!(matches!(
            r.render_line_list(&resident, &[], &view, &ro),
            Err(Error::InvalidArgument(_))
        ));
        // And the buffer holds every chord once, in order (an image can hide a
        // chord drawn over by others).
        let want: Vec<u32> = host
            .segments
            .iter()
            .flat_map(|r| (r.first..r.first + r.count - 1).flat_map(|k| [k, k + 1]))
            .collect();
        let (buffer, count) = &indices[0];
        assert_eq!(indices.len(), 1);
        assert_eq!(*count as usize, want.len());
        let got: Vec<u32> = bytemuck::pod_collect_to_vec(&read(gpu, buffer, want.len() as u64 * 4));
        assert_eq!(got, want);
    }

    #[test]
    fn degenerate_polylines_stroke_without_nan() {
        let Some((gpu, r)) = renderer() else { return };
        let p = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let segments: Vec<Segment> = vec![
            // A point: every chord zero-length.
            Bezier::new(vec![p(10.0, 10.0); 4]).unwrap().into(),
            // Coincident control points inside.
            Bezier::new(vec![p(0.0, 0.0), p(0.0, 0.0), p(50.0, 0.0), p(50.0, 0.0)])
                .unwrap()
                .into(),
            // Back-tracking on itself: a 180° turn at its far end.
            Bezier::new(vec![p(0.0, 5.0), p(100.0, 5.0), p(0.0, 5.0)])
                .unwrap()
                .into(),
            // And joined to a line going back the way it came.
            Bezier::new(vec![p(0.0, 5.0), p(60.0, 5.0)]).unwrap().into(),
        ];
        let opts = options(0.25, Subdivision::Exact);
        let resident = gpu.tessellate_resident(&segments, &opts).unwrap();
        // Widths past what f32 rasterizes are refused, not drawn in streaks.
        for width in [0.0, -1.0, f32::NAN, f32::INFINITY, 2.0 * MAX_STROKE_WIDTH] {
            assert!(
                matches!(
                    r.stroke(&resident, &[], &IDENTITY, &StrokeStyle::new(width)),
                    Err(Error::InvalidArgument(_))
                ),
                "{width}"
            );
        }
        assert!(
            r.stroke(
                &resident,
                &[],
                &IDENTITY,
                &StrokeStyle::new(MAX_STROKE_WIDTH)
            )
            .is_ok()
        );
        for join in [Join::Miter, Join::Bevel] {
            for cap in [Cap::Butt, Cap::Square, Cap::Round] {
                let style = StrokeStyle {
                    join,
                    cap,
                    ..StrokeStyle::new(5.0)
                };
                let stroke = r
                    .stroke(&resident, &joins(&segments, &[]), &IDENTITY, &style)
                    .unwrap();
                for chunk in &stroke.chunks {
                    let bytes = read(gpu, &chunk.vertices, chunk.vertex_count as u64 * 12);
                    let words: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
                    for v in words.chunks(3) {
                        let (x, y) = (f32::from_bits(v[0]), f32::from_bits(v[1]));
                        assert!(
                            x.is_finite() && y.is_finite(),
                            "{join:?} {cap:?}: ({x}, {y})"
                        );
                    }
                }
            }
        }
    }

    /// A stroke larger than one buffer holds is written in parts, one buffer
    /// each: the same triangles as in one (the joins between parts too: each part
    /// reads the whole chunk) and the same image. (With the tessellation's
    /// default of one storage binding per chunk, 12,000 random cubics in a
    /// 1000-unit box at 1024 pixels needed 146 MB of stroke, which was refused.)
    #[test]
    fn a_stroke_past_one_buffer_is_written_in_parts() {
        let Some((gpu, r)) = renderer() else { return };
        // One path of 40 joined cubics, closed, and 20 lone quadratics.
        let p = |x: f64, y: f64| DVec3::new(x, y, 0.0);
        let mut segments: Vec<Segment> = Vec::new();
        let ring = |k: usize| {
            let a = k as f64 / 40.0 * std::f64::consts::TAU;
            p(128.0 + 90.0 * a.cos(), 128.0 + 90.0 * a.sin())
        };
        for k in 0..40 {
            let (a, b) = (ring(k), ring(k + 1));
            let bulge = DVec3::new(0.0, if k % 2 == 0 { 12.0 } else { -12.0 }, 0.0);
            segments.push(
                Bezier::new(vec![a, a + bulge, b + bulge, b])
                    .unwrap()
                    .into(),
            );
        }
        let mut rng = Rng(7);
        for _ in 0..20 {
            let q: Vec<DVec3> = (0..3)
                .map(|_| p(rng.range(10.0, 246.0), rng.range(10.0, 246.0)))
                .collect();
            segments.push(Bezier::new(q).unwrap().into());
        }
        let paths: Vec<u32> = (0..segments.len())
            .map(|i| if i < 40 { 0 } else { i as u32 })
            .collect();
        let mut continues = joins(&segments, &paths);
        continues[0] = Some(39);
        let opts = options(0.05, Subdivision::Exact);
        let resident = gpu.tessellate_resident(&segments, &opts).unwrap();
        assert_eq!(resident.chunks.len(), 1);
        let style = StrokeStyle {
            cap: Cap::Round,
            ..StrokeStyle::new(4.0)
        };
        let whole = r.stroke(&resident, &continues, &IDENTITY, &style).unwrap();
        assert_eq!(whole.chunks.len(), 1);
        let budget = 20_000;
        let parted_renderer = Renderer::new(gpu.context())
            .unwrap()
            .with_stroke_part_bytes(budget);
        let parted = parted_renderer
            .stroke(&resident, &continues, &IDENTITY, &style)
            .unwrap();
        let triangles = |stroke: &GpuStroke| {
            let mut all: Vec<[u32; 9]> = Vec::new();
            for chunk in &stroke.chunks {
                let bytes = read(gpu, &chunk.vertices, chunk.vertex_count as u64 * 12);
                let words: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
                all.extend(words.chunks(9).map(|t| <[u32; 9]>::try_from(t).unwrap()));
            }
            all.sort_unstable();
            all
        };
        let bytes = whole.chunks[0].vertex_count as u64 * 12;
        assert!(parted.chunks.len() as u64 >= bytes.div_ceil(budget));
        assert!(
            parted
                .chunks
                .iter()
                .all(|c| c.vertex_count as u64 * 12 <= budget)
        );
        assert_eq!(triangles(&parted), triangles(&whole));
        // A budget the stroke fits, to the byte, keeps it whole.
        let exact = Renderer::new(gpu.context())
            .unwrap()
            .with_stroke_part_bytes(bytes)
            .stroke(&resident, &continues, &IDENTITY, &style)
            .unwrap();
        assert_eq!(exact.chunks.len(), 1);
        let ro = RenderOptions::new(256, 256);
        let image = r.render_stroke(&whole, &ro).unwrap();
        assert!(
            image
                .pixels
                .chunks(4)
                .any(|p| inked([p[0], p[1], p[2], p[3]]))
        );
        assert_eq!(parted_renderer.render_stroke(&parted, &ro).unwrap(), image);
    }

    /// A batch, a resident tessellation or a stroke made on one device and handed
    /// to a tessellator or renderer of another is refused, typed (wgpu panicked
    /// on some, and on others quietly computed nothing: a quadratic came back as
    /// two vertices at the origin).
    #[test]
    fn objects_of_another_device_are_refused() {
        let Some((gpu, r)) = renderer() else { return };
        let other = GpuTessellator::from_env().unwrap();
        let other_renderer = Renderer::new(other.context()).unwrap();
        let segments = vec![bezier(&[[0.0, 0.0], [10.0, 20.0], [30.0, 0.0]])];
        let opts = options(0.1, Subdivision::Exact);
        let refused = |what: &str, e: Error| {
            assert!(
                matches!(&e, Error::InvalidArgument(m) if m.contains("another device")),
                "{what}: {e}"
            );
        };
        let batch = gpu.upload(&segments).unwrap();
        let mut out = casteljau::Tessellation::default();
        refused(
            "batch",
            other
                .tessellate_batch_into(&batch, &opts, &mut out)
                .unwrap_err(),
        );
        refused("batch", other.tessellate_batch(&batch, &opts).unwrap_err());
        refused("batch", other.prepare_pipelines(&batch, &opts).unwrap_err());
        let resident = gpu.tessellate_batch(&batch, &opts).unwrap();
        refused("resident", other.read_resident(&resident).unwrap_err());
        refused("resident", other_renderer.draw_args(&resident).unwrap_err());
        refused("resident", other_renderer.line_list(&resident).unwrap_err());
        let style = StrokeStyle::new(2.0);
        refused(
            "resident",
            other_renderer
                .stroke(&resident, &[], &IDENTITY, &style)
                .unwrap_err(),
        );
        let args = r.draw_args(&resident).unwrap();
        let ro = RenderOptions::new(32, 32);
        refused(
            "resident",
            other_renderer
                .render_lines(&resident, &args, &IDENTITY, &ro)
                .unwrap_err(),
        );
        let indices = r.line_list(&resident).unwrap();
        refused(
            "resident",
            other_renderer
                .render_line_list(&resident, &indices, &IDENTITY, &ro)
                .unwrap_err(),
        );
        let stroke = r.stroke(&resident, &[], &IDENTITY, &style).unwrap();
        refused(
            "stroke",
            other_renderer.render_stroke(&stroke, &ro).unwrap_err(),
        );
        // Each still works with the device that made it.
        gpu.tessellate_batch_into(&batch, &opts, &mut out).unwrap();
        assert_eq!(
            out.segments,
            tessellate_cpu(&segments, &opts).unwrap().segments
        );
        assert_eq!(gpu.read_resident(&resident).unwrap(), out);
        r.render_stroke(&stroke, &ro).unwrap();
    }

    fn read(gpu: &GpuTessellator, buffer: &wgpu::Buffer, bytes: u64) -> Vec<u8> {
        let device = gpu.context().device();
        let staging = device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes);
        gpu.context().queue().submit([encoder.finish()]);
        staging
            .slice(..)
            .map_async(wgpu::MapMode::Read, |r| r.unwrap());
        device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
        staging.slice(..).get_mapped_range().unwrap().to_vec()
    }

    #[cfg(all(feature = "svg", feature = "png"))]
    #[test]
    fn the_tiger_against_tiny_skia() {
        let Some((gpu, r)) = renderer() else { return };
        let path = format!("{}/data/tiger.svg", env!("CARGO_MANIFEST_DIR"));
        let scene = casteljau::io::read_svg(&std::fs::read(path).unwrap(), true).unwrap();
        let (w, h) = (512u32, 512u32);
        let view = Transform::fit(scene.view_box.unwrap(), w, h);
        let width = 3.0f32;
        let opts = options(0.25 / view.scale[0] as f64, Subdivision::Exact);
        let resident = gpu.tessellate_resident(&scene.segments, &opts).unwrap();
        let continues = joins(&scene.segments, &scene.paths);
        let stroke = r
            .stroke(&resident, &continues, &view, &StrokeStyle::new(width))
            .unwrap();
        let ours = r.render_stroke(&stroke, &RenderOptions::new(w, h)).unwrap();
        // tiny-skia strokes the same curves (in pixels) the same way.
        let mut pixmap = tiny_skia::Pixmap::new(w, h).unwrap();
        pixmap.fill(tiny_skia::Color::WHITE);
        let px = |p: DVec3| {
            (
                (p.x * view.scale[0] as f64 + view.offset[0] as f64) as f32,
                (p.y * view.scale[1] as f64 + view.offset[1] as f64) as f32,
            )
        };
        let mut builder = tiny_skia::PathBuilder::new();
        for (i, s) in scene.segments.iter().enumerate() {
            let Segment::Bezier(b) = s else { continue };
            let q: Vec<(f32, f32)> = b.control_points().iter().map(|&p| px(p)).collect();
            // A new contour where a segment does not continue the one before.
            if continues[i] != Some(i.wrapping_sub(1)) {
                builder.move_to(q[0].0, q[0].1);
            }
            match q.len() {
                2 => builder.line_to(q[1].0, q[1].1),
                3 => builder.quad_to(q[1].0, q[1].1, q[2].0, q[2].1),
                4 => builder.cubic_to(q[1].0, q[1].1, q[2].0, q[2].1, q[3].0, q[3].1),
                _ => panic!("degree {}", q.len() - 1),
            }
            // A closed contour ends where its first segment continues this one.
            let first = (0..=i)
                .rev()
                .find(|&k| continues[k] != Some(k.wrapping_sub(1)));
            let ends = continues.get(i + 1).is_none_or(|c| *c != Some(i));
            if ends && first.is_some_and(|k| continues[k] == Some(i)) {
                builder.close();
            }
        }
        let path = builder.finish().unwrap();
        let mut paint = tiny_skia::Paint::default();
        paint.set_color(tiny_skia::Color::BLACK);
        paint.anti_alias = true;
        let stroke = tiny_skia::Stroke {
            width,
            ..Default::default()
        };
        pixmap.stroke_path(
            &path,
            &paint,
            &stroke,
            tiny_skia::Transform::identity(),
            None,
        );
        let theirs = pixmap.data();
        // Inked: at least a quarter covered. (tiny-skia's analytic coverage runs a
        // little above 4× MSAA's at every edge: at half coverage the edges alone
        // cost 0.03 of IoU on 3-pixel strokes.)
        let (mut both, mut either) = (0usize, 0usize);
        for (a, b) in ours.pixels.chunks(4).zip(theirs.chunks(4)) {
            let (x, y) = (a[0] < 192, b[0] < 192);
            both += usize::from(x && y);
            either += usize::from(x || y);
        }
        let iou = both as f64 / either as f64;
        eprintln!("tiger IoU {iou:.4} over {either} inked pixels");
        if let Ok(dir) = std::env::var("CASTELJAU_TEST_IMAGES") {
            ours.write_png(std::fs::File::create(format!("{dir}/tiger-ours.png")).unwrap())
                .unwrap();
            pixmap
                .save_png(format!("{dir}/tiger-tiny-skia.png"))
                .unwrap();
        }
        assert!(either > 10_000, "{either}");
        assert!(iou >= 0.95, "IoU {iou:.4}");
    }
}
