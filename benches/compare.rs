//! The comparison bench: casteljau (GPU end to end, GPU-resident, an uploaded
//! batch re-tessellated, CPU reference; pow2 and exact; vec4 and vec2 output),
//! lyon_geom's and kurbo's flatteners, and the ceilings (GPU kernels that only
//! store the vertex bytes, CPU memset/memcpy of the same bytes), on the same
//! segments and tolerances, in one process and one run.
//!
//! `cargo bench --features svg --bench compare` prints a markdown table and writes
//! `target/bench/compare.json` (`$CARGO_TARGET_DIR/bench/compare.json` where that
//! is set). `COMPARE_QUICK=1` runs the small workloads only; `CASTELJAU_DATA`
//! names the folder of the drawings (default: the repository's `data/`);
//! `COMPARE_ADAPTER_ONLY=1` prints the adapter and its driver, and stops.

use std::time::{Duration, Instant};

use casteljau::io::read_svg;
use casteljau::tessellate::gpu::{BezierF32, GpuTessellator, VertexLayout};
use casteljau::{
    Bezier, Curve, Hermite, Segment, Subdivision, Tessellation, TessellationOptions,
    tessellate_cpu_f32_into, tessellate_cpu_into, tessellate_cpu_vertices_into,
};
use glam::DVec3;
use lyon_geom::{CubicBezierSegment, point};
use serde_json::json;

#[path = "../tests/common/rng.rs"]
mod rng;
use rng::Rng;

/// Random 2D cubics: a start in a 1024 × 1024 square, control points within ±16 of it.
fn random_cubics(count: usize, seed: u64) -> Vec<Segment> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|_| {
            let (x, y) = (rng.range(0.0, 1024.0), rng.range(0.0, 1024.0));
            let pts = (0..4)
                .map(|_| DVec3::new(x + rng.range(-16.0, 16.0), y + rng.range(-16.0, 16.0), 0.0))
                .collect();
            Segment::Bezier(Bezier::new(pts).expect("finite"))
        })
        .collect()
}

/// Random 3D Hermite segments of the same size, tangents up to 48 long per axis.
fn random_hermites(count: usize, seed: u64) -> Vec<Segment> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|_| {
            let o = DVec3::new(
                rng.range(0.0, 1024.0),
                rng.range(0.0, 1024.0),
                rng.range(0.0, 1024.0),
            );
            let mut v = |s: f64| DVec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s));
            let (p0, p1, t0, t1) = (o + v(16.0), o + v(16.0), v(48.0), v(48.0));
            Segment::Hermite(Hermite::new(p0, p1, t0, t1))
        })
        .collect()
}

/// The curves of a drawing as cubics: its cubic segments, quadratics elevated (the
/// same curve), lines left out; path data as written (no transforms), as the
/// published counts of DESIGN.md §8 are taken.
fn drawing_cubics(file: &str) -> Vec<Segment> {
    // `CASTELJAU_DATA` where the binary runs away from its checkout (the real-GPU
    // script, scripts/real-gpu-bench.sh); else the repository's `data/`.
    let dir = std::env::var("CASTELJAU_DATA")
        .unwrap_or_else(|_| format!("{}/data", env!("CARGO_MANIFEST_DIR")));
    let path = format!("{dir}/{file}");
    let bytes = std::fs::read(&path).expect("drawing");
    read_svg(&bytes, false)
        .expect("svg")
        .segments
        .into_iter()
        .filter_map(|s| match s {
            Segment::Bezier(b) if b.degree() >= 2 && b.degree() <= 3 => {
                Some(Segment::Bezier(b.elevated_to(3)))
            }
            _ => None,
        })
        .collect()
}

/// Runs `f` once untimed (the warm-up: the first call allocates buffers, pools
/// and pipelines), then timed until at least 3 runs and a second in all, at most
/// 10; returns the last result with the median time. Each result is dropped
/// before the next call (inside its timing), so a pooled output goes back to the
/// pool as a caller's would: a result held across the timed calls made every
/// pooled row allocate afresh once more, and a warm-up over half a second was
/// counted as a sample, which put 1M cubics' windowed vec4 re-tessellation at
/// 0.84 s for 0.15 s calls.
fn measure<T>(mut f: impl FnMut() -> T) -> (T, Duration) {
    let mut last = f();
    let mut samples = Vec::new();
    let start = Instant::now();
    while samples.len() < 3 || (samples.len() < 10 && start.elapsed() < Duration::from_secs(1)) {
        let t = Instant::now();
        drop(last);
        last = std::hint::black_box(f());
        samples.push(t.elapsed());
    }
    samples.sort();
    (last, samples[samples.len() / 2])
}

/// Largest distance from the curve to its polyline: the curve sampled at
/// max(64, 8 × chords) parameters, each sample's distance to the nearest chord of
/// the segment's polyline (all chords searched).
fn polyline_error(curve: &Segment, poly: &[DVec3]) -> f64 {
    if poly.len() < 2 {
        return f64::INFINITY;
    }
    let samples = (8 * (poly.len() - 1)).max(64);
    let dist = |p: DVec3, a: DVec3, b: DVec3| {
        let ab = b - a;
        let len2 = ab.length_squared();
        let s = if len2 > 0.0 {
            ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + ab * s - p).length_squared()
    };
    let mut worst = 0.0f64;
    for k in 0..=samples {
        let p = curve.eval(k as f64 / samples as f64);
        let nearest = poly
            .windows(2)
            .map(|w| dist(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(nearest);
    }
    worst.sqrt()
}

/// Every `stride`-th segment, at most 1,000 of them, for the error measurement.
fn error_sample(count: usize) -> impl Iterator<Item = usize> {
    let stride = count.div_ceil(1000).max(1);
    (0..count).step_by(stride)
}

fn casteljau_error(segments: &[Segment], tess: &Tessellation) -> f64 {
    error_sample(segments.len())
        .map(|i| {
            let poly: Vec<DVec3> = tess
                .segment_vertices(i)
                .iter()
                .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                .collect();
            polyline_error(&segments[i], &poly)
        })
        .fold(0.0, f64::max)
}

/// Flattened points of a peer: all points, and where each segment's start.
struct Flattened {
    points: Vec<DVec3>,
    starts: Vec<usize>,
}

impl Flattened {
    fn error(&self, segments: &[Segment]) -> f64 {
        error_sample(segments.len())
            .map(|i| {
                let end = self.starts.get(i + 1).copied().unwrap_or(self.points.len());
                polyline_error(&segments[i], &self.points[self.starts[i]..end])
            })
            .fold(0.0, f64::max)
    }
}

fn cubic_points(s: &Segment) -> [DVec3; 4] {
    match s {
        Segment::Bezier(b) => {
            let p = b.control_points();
            [p[0], p[1], p[2], p[3]]
        }
        Segment::Hermite(h) => h.to_cubic_bezier(),
    }
}

/// lyon_geom's cubic flattening in f32 (the precision renderers use it in), storing
/// every point of every segment.
fn lyon(
    segments: &[[[f32; 2]; 4]],
    tolerance: f32,
    out: &mut Vec<[f32; 2]>,
    starts: &mut Vec<usize>,
) {
    out.clear();
    starts.clear();
    for c in segments {
        let curve = CubicBezierSegment {
            from: point(c[0][0], c[0][1]),
            ctrl1: point(c[1][0], c[1][1]),
            ctrl2: point(c[2][0], c[2][1]),
            to: point(c[3][0], c[3][1]),
        };
        starts.push(out.len());
        out.push(c[0]);
        curve.for_each_flattened(tolerance, &mut |line| out.push([line.to.x, line.to.y]));
    }
}

/// kurbo's `flatten` (Levien's method, f64), storing every point.
fn kurbo(
    segments: &[kurbo::CubicBez],
    tolerance: f64,
    out: &mut Vec<kurbo::Point>,
    starts: &mut Vec<usize>,
) {
    out.clear();
    starts.clear();
    for c in segments {
        starts.push(out.len());
        kurbo::flatten(
            [
                kurbo::PathEl::MoveTo(c.p0),
                kurbo::PathEl::CurveTo(c.p1, c.p2, c.p3),
            ],
            tolerance,
            |el| match el {
                kurbo::PathEl::MoveTo(p) | kurbo::PathEl::LineTo(p) => out.push(p),
                _ => {}
            },
        );
    }
}

const VEC4: VertexLayout = VertexLayout::Vec4;

struct Row {
    workload: String,
    tolerance: f64,
    implementation: String,
    mode: String,
    layout: &'static str,
    segments: usize,
    vertices: usize,
    seconds: f64,
    max_error: Option<f64>,
}

/// Writes the rows so far to `$CARGO_TARGET_DIR/bench/compare.json` (default
/// `target/`): after each workload and tolerance with `"complete": false`, so
/// that a run stopped early (scripts/real-gpu-bench.sh's time limit) keeps what
/// it measured, and at the end with `true`.
fn write_json(
    adapter: &str,
    driver: &str,
    rows: &[Row],
    complete: bool,
) -> std::io::Result<std::path::PathBuf> {
    let json_rows: Vec<_> = rows
        .iter()
        .map(|r| {
            json!({
                "workload": r.workload,
                "tolerance": r.tolerance,
                "impl": r.implementation,
                "mode": r.mode,
                "layout": r.layout,
                "segments": r.segments,
                "vertices": r.vertices,
                "seconds": r.seconds,
                "segments_per_s": r.segments as f64 / r.seconds,
                "vertices_per_s": r.vertices as f64 / r.seconds,
                "max_error": r.max_error,
            })
        })
        .collect();
    let target = std::env::var("CARGO_TARGET_DIR")
        .unwrap_or_else(|_| format!("{}/target", env!("CARGO_MANIFEST_DIR")));
    let dir = std::path::Path::new(&target).join("bench");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("compare.json");
    // Written beside it and renamed: a run stopped mid-write keeps the last copy.
    let partial = dir.join("compare.json.partial");
    let document = json!({
        "adapter": adapter,
        "driver": driver,
        "complete": complete,
        "rows": json_rows,
    });
    std::fs::write(
        &partial,
        serde_json::to_string_pretty(&document).unwrap_or_default(),
    )?;
    std::fs::rename(&partial, &path)?;
    Ok(path)
}

fn main() {
    let quick = std::env::var("COMPARE_QUICK").is_ok();
    let gpu = match GpuTessellator::from_env() {
        Ok(g) => Some(g),
        Err(e) => {
            eprintln!("no GPU adapter, GPU rows skipped: {e}");
            None
        }
    };
    let adapter = gpu
        .as_ref()
        .and_then(|g| g.context().adapter_info().map(|i| i.name.clone()))
        .unwrap_or_else(|| "none".into());
    let driver = gpu
        .as_ref()
        .and_then(|g| g.context().adapter_info())
        .map(|i| format!("{:?}, {} {}", i.device_type, i.driver, i.driver_info))
        .unwrap_or_else(|| "none".into());
    // The adapter alone (scripts/real-gpu-bench.sh checks it before the run).
    if std::env::var("COMPARE_ADAPTER_ONLY").is_ok() {
        println!("adapter: {adapter}\ndriver: {driver}");
        return;
    }
    let mut workloads: Vec<(&str, Vec<Segment>, bool)> = vec![
        ("random-cubics-100k", random_cubics(100_000, 0x5eed), true),
        ("tiger", drawing_cubics("tiger.svg"), true),
        ("nehab-waves", drawing_cubics("nehab_waves.svg"), true),
        (
            "random-hermite-3d-100k",
            random_hermites(100_000, 0x4e2d),
            false,
        ),
    ];
    if !quick {
        workloads.insert(
            1,
            ("random-cubics-1m", random_cubics(1_000_000, 0x5eed), true),
        );
    }
    let bench_start = Instant::now();
    let mut rows: Vec<Row> = Vec::new();
    for (name, segments, peers) in &workloads {
        for tolerance in [0.25, 0.01] {
            let mut push = |implementation: &str,
                            layout: VertexLayout,
                            mode: &str,
                            vertices: usize,
                            d: Duration,
                            max_error: Option<f64>| {
                rows.push(Row {
                    workload: name.to_string(),
                    tolerance,
                    implementation: implementation.into(),
                    mode: mode.into(),
                    layout: layout.name(),
                    segments: segments.len(),
                    vertices,
                    seconds: d.as_secs_f64(),
                    max_error,
                });
            };
            let mut bytes_per_mode = Vec::new();
            for (mode, subdivision) in [
                ("pow2", Subdivision::Pow2),
                ("exact", Subdivision::Exact),
                ("adaptive", Subdivision::Adaptive),
            ] {
                // Adaptive mode: the end-to-end and re-tessellation rows and the
                // store-only kernel only.
                let adaptive = subdivision == Subdivision::Adaptive;
                let options = TessellationOptions::new(tolerance)
                    .expect("tolerance")
                    .with_subdivision(subdivision);
                // Into reused buffers, as lyon_geom's and kurbo's rows push into
                // reused Vecs: the first call allocates, the median is of the rest.
                let mut cpu = Tessellation::default();
                let (_, d) =
                    measure(|| tessellate_cpu_into(segments, &options, &mut cpu).expect("cpu"));
                let vertices = cpu.vertices.len();
                let cpu_ranges = cpu.segments.clone();
                let cpu_error = casteljau_error(segments, &cpu);
                push("casteljau-cpu", VEC4, mode, vertices, d, Some(cpu_error));
                // vec2: the same positions, 8 bytes a vertex (lyon_geom's output).
                let (mut xy, mut ranges) = (Vec::<[f32; 2]>::new(), Vec::new());
                let (_, d) = measure(|| {
                    tessellate_cpu_vertices_into(
                        segments,
                        &options,
                        VertexLayout::Vec2,
                        &mut xy,
                        &mut ranges,
                    )
                    .expect("cpu")
                });
                assert!(ranges == cpu.segments);
                let bits = |v: &[f32]| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
                assert!(
                    xy.iter()
                        .zip(&cpu.vertices)
                        .all(|(a, b)| bits(a) == bits(&b[..2]))
                );
                push(
                    "casteljau-cpu",
                    VertexLayout::Vec2,
                    mode,
                    vertices,
                    d,
                    Some(cpu_error),
                );
                drop(cpu);
                // From f32 control points, as lyon_geom's row is given them
                // (2D cubics only); its error against the curve it was given.
                if *peers {
                    let points: Vec<[f32; 2]> = segments
                        .iter()
                        .flat_map(|s| cubic_points(s).map(|p| [p.x as f32, p.y as f32]))
                        .collect();
                    let batch = BezierF32::new_2d(&points, 3).expect("cubics");
                    let (_, d) = measure(|| {
                        tessellate_cpu_f32_into(
                            batch,
                            &options,
                            VertexLayout::Vec2,
                            &mut xy,
                            &mut ranges,
                        )
                        .expect("cpu")
                    });
                    let given: Vec<Segment> = points
                        .chunks(4)
                        .map(|c| {
                            let p = c.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, 0.0));
                            Segment::Bezier(Bezier::new(p.collect()).expect("finite"))
                        })
                        .collect();
                    let as_written = Tessellation {
                        vertices: xy.iter().map(|p| [p[0], p[1], 0.0, 0.0]).collect(),
                        segments: ranges.clone(),
                    };
                    push(
                        "casteljau-cpu-f32",
                        VertexLayout::Vec2,
                        mode,
                        xy.len(),
                        d,
                        Some(casteljau_error(&given, &as_written)),
                    );
                }
                drop((xy, ranges));
                if !adaptive {
                    bytes_per_mode.push((mode, vertices * 16));
                }
                let Some(gpu) = &gpu else { continue };
                // Into a reused Tessellation, as the CPU row and the peers' rows.
                let mut out = Tessellation::default();
                let (_, d) = measure(|| {
                    gpu.tessellate_into(segments, &options, &mut out)
                        .expect("gpu")
                });
                // The counts agree but where a segment's ratio lies within the f32
                // rounding of the GPU's count of a boundary (a tie: one level or one
                // piece apart; tests/common asserts the band).
                let ties = out
                    .segments
                    .iter()
                    .zip(&cpu_ranges)
                    .filter(|(g, c)| {
                        // (Adaptive placements can be further apart: a tie may
                        // leave one backend with the uniform count.)
                        assert!(
                            g.level.abs_diff(c.level) <= 1
                                && (adaptive
                                    || g.count.abs_diff(c.count) <= g.count.max(c.count) / 2 + 1),
                            "{name}: GPU and CPU counts far apart: {g:?} vs {c:?}"
                        );
                        g.count != c.count
                    })
                    .count();
                // Adaptive placements tie more often (tests/common, assert_adaptive_tie).
                let rate = if adaptive { 1_000 } else { 10_000 };
                assert!(ties * rate <= segments.len(), "{name}: {ties} ties");
                if ties > 0 {
                    eprintln!(
                        "{name} at {tolerance}, {mode}: {ties} segments one step apart (ties at a boundary)"
                    );
                }
                let gpu_error = casteljau_error(segments, &out);
                let vertices = out.vertices.len();
                drop(out);
                push("casteljau-gpu", VEC4, mode, vertices, d, Some(gpu_error));
                if !adaptive {
                    let (_, d) =
                        measure(|| gpu.tessellate_resident(segments, &options).expect("gpu"));
                    push(
                        "casteljau-gpu-resident",
                        VEC4,
                        mode,
                        vertices,
                        d,
                        Some(gpu_error),
                    );
                    // Resident with the previous call's buffers handed back (a renderer
                    // re-tessellating every frame); a tessellator of its own, so that no
                    // other row sees its recycled buffers.
                    let recycler = GpuTessellator::new(gpu.context().clone()).expect("pipelines");
                    let (_, d) = measure(|| {
                        recycler.recycle(
                            recycler
                                .tessellate_resident(segments, &options)
                                .expect("gpu"),
                        )
                    });
                    drop(recycler);
                    push(
                        "casteljau-gpu-resident-recycled",
                        VEC4,
                        mode,
                        vertices,
                        d,
                        Some(gpu_error),
                    );
                }
                // vec2 end to end: host slice in, reused host Vecs out.
                let vec2 = GpuTessellator::new(gpu.context().clone())
                    .expect("pipelines")
                    .with_layout(VertexLayout::Vec2);
                let (mut xy, mut ranges) = (Vec::<[f32; 2]>::new(), Vec::new());
                let (_, d) = measure(|| {
                    vec2.tessellate_vertices_into(segments, &options, &mut xy, &mut ranges)
                        .expect("gpu")
                });
                assert_eq!(xy.len(), vertices);
                drop((xy, ranges));
                push(
                    "casteljau-gpu",
                    VertexLayout::Vec2,
                    mode,
                    vertices,
                    d,
                    Some(gpu_error),
                );
                // Uploaded once, re-tessellated with uniform writes only, output
                // pooled (dropped each time): what a renderer does on zoom. Each
                // layout on a tessellator of its own; the store-only kernel of the
                // same bytes beside it.
                for layout in [VertexLayout::Vec4, VertexLayout::Vec2] {
                    let tess = GpuTessellator::new(gpu.context().clone())
                        .expect("pipelines")
                        .with_layout(layout);
                    let batch = tess.upload(segments).expect("upload");
                    let (result, d) =
                        measure(|| tess.tessellate_batch(&batch, &options).expect("gpu"));
                    assert_eq!(result.vertex_count as usize, vertices);
                    drop(result);
                    push(
                        "casteljau-gpu-retessellate",
                        layout,
                        mode,
                        vertices,
                        d,
                        Some(gpu_error),
                    );
                    // (In adaptive mode too: the store-only kernel of adaptive
                    // mode's own vertex bytes is the floor of its re-tessellation.)
                    let mut kernel: Vec<Duration> = (0..3)
                        .map(|_| tess.fill_ceiling(segments, &options).expect("fill"))
                        .collect();
                    kernel.sort();
                    push("ceiling-gpu-store", layout, mode, vertices, kernel[1], None);
                }
                if adaptive {
                    continue;
                }
                // The emit pass alone: timed where it runs in a submission of its own.
                let separate = GpuTessellator::new(gpu.context().clone())
                    .expect("pipelines")
                    .with_separate_emit();
                let mut emit: Vec<Duration> = (0..4)
                    .map(|_| {
                        separate
                            .tessellate_timed(segments, &options)
                            .expect("gpu")
                            .1
                            .emit
                    })
                    .collect();
                drop(separate);
                emit.remove(0); // the warm-up
                emit.sort();
                let emit_median = emit[emit.len() / 2];
                push(
                    "casteljau-gpu-emit-kernel",
                    VEC4,
                    mode,
                    vertices,
                    emit_median,
                    None,
                );
                let mut kernel = Vec::new();
                for _ in 0..3 {
                    kernel.push(gpu.fill_ceiling(segments, &options).expect("fill"));
                }
                kernel.sort();
                push(
                    "ceiling-gpu-write-only",
                    VEC4,
                    mode,
                    vertices,
                    kernel[1],
                    None,
                );
            }
            for (mode, bytes) in bytes_per_mode {
                let floats = bytes / 4;
                let mut dst = vec![0f32; floats];
                let (_, d) = measure(|| dst.fill(1.0));
                push("ceiling-cpu-memset", VEC4, mode, bytes / 16, d, None);
                let src = vec![2f32; floats];
                let (_, d) = measure(|| dst.copy_from_slice(&src));
                push("ceiling-cpu-memcpy", VEC4, mode, bytes / 16, d, None);
            }
            if *peers {
                let as_f32: Vec<[[f32; 2]; 4]> = segments
                    .iter()
                    .map(|s| cubic_points(s).map(|p| [p.x as f32, p.y as f32]))
                    .collect();
                let (mut pts, mut starts) = (Vec::new(), Vec::new());
                let (_, d) = measure(|| lyon(&as_f32, tolerance as f32, &mut pts, &mut starts));
                let flat = Flattened {
                    points: pts
                        .iter()
                        .map(|p| DVec3::new(p[0] as f64, p[1] as f64, 0.0))
                        .collect(),
                    starts: starts.clone(),
                };
                let (vertices, err) = (pts.len(), flat.error(segments));
                push(
                    "lyon_geom",
                    VertexLayout::Vec2,
                    "wang",
                    vertices,
                    d,
                    Some(err),
                );

                let as_kurbo: Vec<kurbo::CubicBez> = segments
                    .iter()
                    .map(|s| {
                        let p = cubic_points(s).map(|p| kurbo::Point::new(p.x, p.y));
                        kurbo::CubicBez::new(p[0], p[1], p[2], p[3])
                    })
                    .collect();
                let (mut kpts, mut kstarts) = (Vec::new(), Vec::new());
                let (_, d) = measure(|| kurbo(&as_kurbo, tolerance, &mut kpts, &mut kstarts));
                let flat = Flattened {
                    points: kpts.iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect(),
                    starts: kstarts.clone(),
                };
                let (vertices, err) = (kpts.len(), flat.error(segments));
                push(
                    "kurbo",
                    VertexLayout::Vec2,
                    "levien",
                    vertices,
                    d,
                    Some(err),
                );
            }
            eprintln!(
                "{name} at {tolerance}: done after {:.1} s",
                bench_start.elapsed().as_secs_f64()
            );
            if let Err(e) = write_json(&adapter, &driver, &rows, false) {
                eprintln!("could not write compare.json: {e}");
            }
        }
    }

    // Where the GPU's time goes on the target workload (1M random cubics at 0.25,
    // exact): host-side wall time per phase, medians of five calls, after a warm-up.
    let mut profile = Vec::new();
    if let (Some(gpu), Some((_, segments, _))) =
        (&gpu, workloads.iter().find(|w| w.0 == "random-cubics-1m"))
    {
        let options = TessellationOptions::new(0.25)
            .expect("tolerance")
            .with_subdivision(Subdivision::Exact);
        type Timings = casteljau::tessellate::gpu::Timings;
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let mut line = |name: &str, layout: VertexLayout, f: &mut dyn FnMut() -> Timings| {
            f();
            let mut runs: Vec<(Duration, Timings)> = (0..5)
                .map(|_| {
                    let t = Instant::now();
                    let timings = f();
                    (t.elapsed(), timings)
                })
                .collect();
            runs.sort_by_key(|r| r.0);
            let (total, p) = runs[2];
            let host = p.upload + p.submit;
            profile.push(format!(
                "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |",
                layout.name(),
                ms(total),
                ms(p.upload),
                ms(p.submit),
                ms(p.count_scan),
                ms(p.emit),
                ms(p.readback),
                ms(total.saturating_sub(p.upload + p.count_scan + p.emit + p.readback)),
                host.as_secs_f64() * 1e9 / segments.len() as f64,
            ));
        };
        let mut out = Tessellation::default();
        line("casteljau-gpu", VertexLayout::Vec4, &mut || {
            gpu.tessellate_into(segments, &options, &mut out)
                .expect("gpu")
        });
        drop(out);
        line("casteljau-gpu-resident", VertexLayout::Vec4, &mut || {
            gpu.tessellate_resident_timed(segments, &options)
                .expect("gpu")
                .1
        });
        for layout in [VertexLayout::Vec4, VertexLayout::Vec2] {
            let tess = GpuTessellator::new(gpu.context().clone())
                .expect("pipelines")
                .with_layout(layout);
            let batch = tess.upload(segments).expect("upload");
            line("casteljau-gpu-retessellate", layout, &mut || {
                tess.tessellate_batch_timed(&batch, &options)
                    .expect("gpu")
                    .1
            });
        }
    }

    println!("\nadapter: {adapter}\ndriver: {driver}\n");
    println!(
        "| workload | tol | impl | mode | layout | segments | vertices | median s | segments/s | vertices/s | max error |"
    );
    println!("|---|---:|---|---|---|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.4} | {:.3e} | {:.3e} | {} |",
            r.workload,
            r.tolerance,
            r.implementation,
            r.mode,
            r.layout,
            r.segments,
            r.vertices,
            r.seconds,
            r.segments as f64 / r.seconds,
            r.vertices as f64 / r.seconds,
            r.max_error.map_or("–".into(), |e| format!("{e:.4}"))
        );
    }
    if !profile.is_empty() {
        println!("\nprofile, random-cubics-1m at 0.25, exact (ms, median of 5 calls):\n");
        println!(
            "| impl | layout | total | pack+upload | submit (host) | count+scan(+emit) | separate emit | readback | other | host ns/segment |"
        );
        println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for line in &profile {
            println!("{line}");
        }
    }
    let written = write_json(&adapter, &driver, &rows, true);
    match written {
        Ok(path) => println!("\nwrote {}", path.display()),
        Err(e) => eprintln!("could not write compare.json: {e}"),
    }
    println!(
        "total bench time {:.1} s",
        bench_start.elapsed().as_secs_f64()
    );
}
