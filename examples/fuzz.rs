//! A stable-Rust mutation fuzzer for the three entry points that take untrusted
//! input: the JSON reader, the SVG reader, and the tessellator (CPU, and the GPU on
//! a sample of the cases). No coverage guidance (cargo-fuzz needs nightly): seeds
//! from `data/` and hand-written inputs, mutated byte-wise and with a dictionary of
//! the tokens that broke things before (NaN, 1e39, huge and tiny magnitudes).
//!
//! Every case must return `Ok` or a typed `Err` without panicking; a tessellation
//! that succeeds must be finite, start and end at its end points, and keep every
//! chord within the tolerance (sampled, exact curve in f64). The CPU tessellator's
//! counts must be the general path's (`budget::prepare` and `budget::count`,
//! which its fused count for cubics mirrors), and its results from f32 points
//! those from the `Segment`s of the same points.
//!
//! ```sh
//! cargo run --release --features cli --example fuzz -- json 600     # target, seconds
//! cargo run --release --features cli --example fuzz -- all 20       # every target, 20 s each
//! ```
//! A failing input is written to `target/fuzz-failure.<target>` and the process
//! exits 1.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use casteljau::io::{Scene, read_json, read_json_slices, read_svg};
use casteljau::tessellate::budget;
use casteljau::tessellate::gpu::GpuTessellator;
use casteljau::{Bezier, Hermite, Segment, Subdivision, TessellationOptions, tessellate_cpu};
use glam::DVec3;

/// Cases that got through to a checked tessellation.
static CHECKED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The input being run and the executions so far, for the watchdog.
static CURRENT: std::sync::Mutex<Vec<u8>> = std::sync::Mutex::new(Vec::new());
static DONE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A case that runs for 30 s is a failure (a hang): its input is written out.
fn watchdog(target: &'static str) {
    std::thread::spawn(move || {
        let mut last = u64::MAX;
        loop {
            std::thread::sleep(Duration::from_secs(30));
            let now = DONE.load(std::sync::atomic::Ordering::Relaxed);
            if now == last {
                let path = format!("{}/target/fuzz-hang.{target}", env!("CARGO_MANIFEST_DIR"));
                let input = CURRENT.lock().unwrap_or_else(|e| e.into_inner()).clone();
                let _ = std::fs::write(&path, input);
                eprintln!("fuzz {target}: a case ran for 30 s; input written to {path}");
                std::process::exit(1);
            }
            last = now;
        }
    });
}

/// SplitMix64.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "Infinity",
    "-Infinity",
    "1e39",
    "-1e39",
    "3.4e38",
    "1e-45",
    "1e308",
    "-0",
    "0",
    "1",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "\u{feff}",
    "\"bezier\"",
    "\"hermite\"",
    "\"p0\"",
    "\"path\"",
    "[0,0]",
    "[1,2,3]",
    "[[0,0],[1,1]]",
    " M ",
    " C ",
    " Q ",
    " L ",
    " Z ",
    " A 1 1 0 0 1 ",
    "e",
    ".",
    "-",
    "transform=\"scale(1e30)\"",
    "<path d=\"",
    "\"/>",
    "<g>",
    "</g>",
    "viewBox=\"0 0 1e39 1\"",
];

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(8) {
        let at = rng.below(v.len() + 1);
        match rng.below(6) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 if !v.is_empty() => {
                let end = (at + 1 + rng.below(16)).min(v.len());
                v.drain(at.min(end)..end);
            }
            2 => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                v.splice(at..at, t.iter().copied());
            }
            3 if !v.is_empty() => {
                // duplicate a slice (grows structure)
                let a = rng.below(v.len());
                let b = (a + 1 + rng.below(64)).min(v.len());
                let piece = v[a..b].to_vec();
                v.splice(at..at, piece);
            }
            4 => v.insert(at, (rng.next() & 0xff) as u8),
            _ => {
                // replace a number-ish run with a token
                let t = TOKENS[rng.below(9)].as_bytes();
                let end = (at + rng.below(6)).min(v.len());
                v.splice(at..end, t.iter().copied());
            }
        }
    }
    v
}

/// A coordinate from every magnitude the readers accept, and some they do not.
fn coordinate(rng: &mut Rng) -> f64 {
    match rng.below(10) {
        0 => 0.0,
        1 => f64::NAN,
        2 => 3.39e38 * (rng.unit() * 2.0 - 1.0),
        3 => 1e39,
        _ => {
            let e = rng.unit() * 70.0 - 32.0;
            (rng.unit() * 2.0 - 1.0) * 10f64.powf(e)
        }
    }
}

fn random_batch(rng: &mut Rng) -> (Vec<Segment>, TessellationOptions) {
    let n = rng.below(40);
    let offset = if rng.below(3) == 0 {
        coordinate(rng)
    } else {
        0.0
    };
    let scale = 10f64.powf(rng.unit() * 12.0 - 6.0);
    let mut segments = Vec::new();
    for _ in 0..n {
        let planar = rng.below(2) == 0;
        let point = |rng: &mut Rng| {
            let c = |rng: &mut Rng| {
                if rng.below(20) == 0 {
                    coordinate(rng)
                } else {
                    offset + scale * (rng.unit() * 2.0 - 1.0)
                }
            };
            DVec3::new(c(rng), c(rng), if planar { 0.0 } else { c(rng) })
        };
        if rng.below(6) == 0 {
            let (a, b, c, d) = (point(rng), point(rng), point(rng), point(rng));
            segments.push(Segment::Hermite(Hermite::new(a, b, c - a, d - b)));
        } else {
            let degree = 1 + rng.below(8); // 8 is refused
            let pts: Vec<DVec3> = (0..=degree).map(|_| point(rng)).collect();
            // Non-finite points are refused by the constructor (typed); the rest,
            // huge ones included, reach the tessellator.
            if let Ok(b) = Bezier::new(pts) {
                segments.push(b.into());
            }
        }
    }
    let tolerance = scale * 10f64.powf(rng.unit() * 8.0 - 7.0);
    let mut options = match TessellationOptions::new(tolerance) {
        Ok(o) => o,
        Err(_) => TessellationOptions::new(0.25).expect("0.25"),
    };
    options.tolerance = if rng.below(20) == 0 {
        coordinate(rng).abs()
    } else {
        options.tolerance
    };
    let options = options
        .with_subdivision(match rng.below(3) {
            0 => Subdivision::Pow2,
            1 => Subdivision::Exact,
            _ => Subdivision::Adaptive,
        })
        .with_max_level(rng.below(25) as u32)
        .expect("≤ 24")
        .with_max_vertices(1 << 22);
    (segments, options)
}

/// The guarantee on a successful tessellation, sampled: the distance at the same
/// parameter, or in adaptive mode (`hausdorff`) the curve's distance to the chord.
fn check(
    segments: &[Segment],
    t: &casteljau::Tessellation,
    tolerance: f64,
    hausdorff: bool,
) -> Result<(), String> {
    CHECKED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    for (i, s) in segments.iter().enumerate() {
        let vs = t.segment_vertices(i);
        if vs.iter().flatten().any(|x| !x.is_finite()) {
            return Err(format!("segment {i}: non-finite vertex"));
        }
        let (p0, pn) = match s {
            Segment::Bezier(b) => (
                b.control_points()[0],
                *b.control_points().last().expect("points"),
            ),
            Segment::Hermite(h) => (h.p0, h.p1),
        };
        let (a, b) = (p0.as_vec3(), pn.as_vec3());
        if vs[0] != [a.x, a.y, a.z, 0.0] || vs[vs.len() - 1] != [b.x, b.y, b.z, 1.0] {
            return Err(format!("segment {i}: end vertices are not the end points"));
        }
        for w in vs.windows(2).step_by(1 + vs.len() / 64) {
            let (v0, v1) = (
                DVec3::new(w[0][0] as f64, w[0][1] as f64, w[0][2] as f64),
                DVec3::new(w[1][0] as f64, w[1][1] as f64, w[1][2] as f64),
            );
            for j in 1..8 {
                let f = j as f64 / 8.0;
                let tt = w[0][3] as f64 + f * (w[1][3] as f64 - w[0][3] as f64);
                let p = s.eval(tt);
                let d = if hausdorff {
                    let c = v1 - v0;
                    let l2 = c.length_squared();
                    let along = if l2 > 0.0 {
                        ((p - v0).dot(c) / l2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    (p - (v0 + along * c)).length()
                } else {
                    (p - (v0 + f * (v1 - v0))).length()
                };
                if d > tolerance {
                    return Err(format!(
                        "segment {i}: chord {d:e} from the curve, tolerance {tolerance:e}"
                    ));
                }
            }
        }
    }
    Ok(())
}

fn seeds() -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let dir = format!("{}/data", env!("CARGO_MANIFEST_DIR"));
    let mut svg = vec![
        br#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10"><path d="M0 0 C1 2 3 4 5 0 Q 6 6 7 0 L 9 9 Z"/><g transform="scale(2)"><circle cx="5" cy="5" r="3"/></g></svg>"#.to_vec(),
    ];
    for f in ["tiger.svg", "nehab_waves.svg"] {
        if let Ok(b) = std::fs::read(format!("{dir}/{f}")) {
            svg.push(b[..b.len().min(20_000)].to_vec());
        }
    }
    let json = vec![
        br#"{ "segments": [ { "bezier": [[0, 0], [1, 2], [3, 3], [4, 0]] }, { "bezier": [[0,0,0],[1,0,1],[2,1,1],[3,1,0],[4,0,0],[5,2,1],[6,0,0],[7,1,1]], "path": 1 }, { "hermite": { "p0": [0, 0], "p1": [4, 0], "t0": [0, 6], "t1": [0, -6] }, "path": 2 } ] }"#.to_vec(),
        br#"{"segments":[{"bezier":[[0,0],[1e7,1e7]]}]}"#.to_vec(),
    ];
    (json, svg)
}

fn run(target: &str, seconds: u64, gpu: Option<&GpuTessellator>) -> Result<u64, (Vec<u8>, String)> {
    let (json_seeds, svg_seeds) = seeds();
    let mut rng = Rng(0x5eed ^ seconds ^ target.len() as u64);
    let deadline = Instant::now() + Duration::from_secs(seconds);
    // FUZZ_TRACE=path: every SVG input is written there before it runs.
    let current = std::env::var("FUZZ_TRACE").ok();
    let mut runs = 0u64;
    while Instant::now() < deadline {
        for _ in 0..64 {
            runs += 1;
            DONE.store(runs, std::sync::atomic::Ordering::Relaxed);
            let result: Result<(), (Vec<u8>, String)> = match target {
                "json" => {
                    let k = rng.below(json_seeds.len());
                    let input = mutate(&mut rng, &json_seeds[k]);
                    *CURRENT.lock().unwrap_or_else(|e| e.into_inner()) = input.clone();
                    let text = String::from_utf8_lossy(&input).into_owned();
                    let slice = 1 + rng.below(64);
                    catch_unwind(|| {
                        // The streaming reader (what the binary uses) reads what
                        // the whole-text reader does, a slice at a time.
                        if std::str::from_utf8(&input).is_ok() {
                            let mut streamed = Scene::default();
                            let mut oversized = false;
                            let result = read_json_slices(&input[..], slice, |part| {
                                oversized |= part.segments.len() > slice;
                                streamed.segments.extend(part.segments);
                                streamed.paths.extend(part.paths);
                                Ok(())
                            });
                            match (read_json(&text), result) {
                                (Ok(whole), Ok(())) if whole == streamed && !oversized => {}
                                (Err(_), Err(_)) => {}
                                (whole, streaming) => {
                                    return Err(format!(
                                        "read_json: {:?}, read_json_slices (slices of {slice}): {:?}{}",
                                        whole.map(|s| s.segments.len()),
                                        streaming.map(|()| streamed.segments.len()),
                                        if oversized { ", a slice too long" } else { "" }
                                    ));
                                }
                            }
                        }
                        if let Ok(scene) = read_json(&text) {
                            let o = TessellationOptions::new(0.5)
                                .expect("0.5")
                                .with_max_vertices(1 << 20);
                            if let Ok(t) = tessellate_cpu(&scene.segments, &o) {
                                check(&scene.segments, &t, 0.5, false)?;
                            }
                        }
                        Ok::<(), String>(())
                    })
                    .map_err(|_| "panic".to_string())
                    .and_then(|r| r)
                    .map_err(|e| (input, e))
                }
                "svg" => {
                    let k = rng.below(svg_seeds.len());
                    let input = mutate(&mut rng, &svg_seeds[k]);
                    let apply = rng.next() % 2 == 0;
                    if let Some(path) = &current {
                        // A case that never returns is found from here.
                        let _ = std::fs::write(path, &input);
                    }
                    *CURRENT.lock().unwrap_or_else(|e| e.into_inner()) = input.clone();
                    catch_unwind(|| {
                        if let Ok(scene) = read_svg(&input, apply) {
                            let o = TessellationOptions::new(1.0)
                                .expect("1")
                                .with_max_vertices(1 << 20);
                            if let Ok(t) = tessellate_cpu(&scene.segments, &o) {
                                check(&scene.segments, &t, 1.0, false)?;
                            }
                        }
                        Ok::<(), String>(())
                    })
                    .map_err(|_| "panic".to_string())
                    .and_then(|r| r)
                    .map_err(|e| (input.clone(), e))
                }
                _ => {
                    let (segments, options) = random_batch(&mut rng);
                    let describe = || format!("{options:?}\n{segments:?}").into_bytes();
                    let on_gpu = gpu.filter(|_| runs % 97 == 0);
                    catch_unwind(AssertUnwindSafe(|| {
                        let cpu = tessellate_cpu(&segments, &options);
                        let hausdorff = options.subdivision == Subdivision::Adaptive;
                        if let Ok(t) = &cpu {
                            check(&segments, t, options.tolerance, hausdorff)?;
                        }
                        if !hausdorff {
                            same_as_general_count(&segments, &options, &cpu)?;
                        }
                        same_from_f32(&segments, &options)?;
                        if let Some(g) = on_gpu {
                            let got = g.tessellate(&segments, &options);
                            match (&got, &cpu) {
                                (Ok(t), Ok(_)) => {
                                    check(&segments, t, options.tolerance, hausdorff)?
                                }
                                (Err(a), Err(b)) if a == b => {}
                                (
                                    Err(
                                        casteljau::Error::LevelExceeded { .. }
                                        | casteljau::Error::ToleranceTooFine { .. },
                                    ),
                                    Ok(_),
                                )
                                | (
                                    Ok(_),
                                    Err(
                                        casteljau::Error::LevelExceeded { .. }
                                        | casteljau::Error::ToleranceTooFine { .. },
                                    ),
                                ) => {
                                    // a tie at a boundary, f32 against f64
                                }
                                (a, b) => {
                                    return Err(format!(
                                        "GPU {:?} vs CPU {:?}",
                                        a.as_ref().map(|t| t.vertices.len()),
                                        b.as_ref().map(|t| t.vertices.len())
                                    ));
                                }
                            }
                        }
                        Ok::<(), String>(())
                    }))
                    .map_err(|_| "panic".to_string())
                    .and_then(|r| r)
                    .map_err(|e| (describe(), e))
                }
            };
            result?;
        }
    }
    Ok(runs)
}

/// The CPU tessellator's counts (its fused count for cubics) against the general
/// path (`budget::prepare` and `budget::count`) segment by segment: the same level
/// and count for every segment of a result, and for an error naming a segment, the
/// general path's first refusal at that segment.
fn same_as_general_count(
    segments: &[Segment],
    options: &TessellationOptions,
    cpu: &casteljau::Result<casteljau::Tessellation>,
) -> Result<(), String> {
    let general = |s: &Segment| {
        budget::prepare(s)
            .ok()
            .and_then(|p| budget::count(&p, options).ok())
    };
    match cpu {
        Ok(t) => {
            for (i, (s, r)) in segments.iter().zip(&t.segments).enumerate() {
                if general(s) != Some((r.level, r.count)) {
                    return Err(format!(
                        "segment {i}: CPU (level, count) {:?}, the general path {:?}",
                        (r.level, r.count),
                        general(s)
                    ));
                }
            }
        }
        Err(
            casteljau::Error::Segment { segment, .. }
            | casteljau::Error::ToleranceTooFine { segment, .. }
            | casteljau::Error::LevelExceeded { segment, .. },
        ) => {
            let first = segments.iter().position(|s| general(s).is_none());
            if first != Some(*segment) {
                return Err(format!(
                    "the CPU refused segment {segment}, the general path first refuses {first:?}"
                ));
            }
        }
        Err(_) => {}
    }
    Ok(())
}

/// The CPU tessellator from f32 points (`tessellate_cpu_f32_into`, vec4) against
/// the same from the `Segment`s of those points: the batch's cubic Béziers, their
/// points rounded to f32 (batches with a point beyond f32 skipped); the same
/// ranges and vertex bits, or the same error.
fn same_from_f32(segments: &[Segment], options: &TessellationOptions) -> Result<(), String> {
    let points: Vec<[f32; 3]> = segments
        .iter()
        .filter_map(|s| match s {
            Segment::Bezier(b) if b.control_points().len() == 4 => Some(b.control_points()),
            _ => None,
        })
        .flatten()
        .map(|p| p.as_vec3().to_array())
        .collect();
    if points.iter().flatten().any(|c| !c.is_finite()) {
        return Ok(());
    }
    let rebuilt: Vec<Segment> = points
        .chunks(4)
        .map(|c| {
            let p = c
                .iter()
                .map(|p| DVec3::from_array(p.map(f64::from)))
                .collect();
            Bezier::new(p).expect("finite").into()
        })
        .collect();
    let batch = casteljau::tessellate::BezierF32::new_3d(&points, 3).map_err(|e| e.to_string())?;
    let (mut vertices, mut ranges) = (Vec::<[f32; 4]>::new(), Vec::new());
    let layout = casteljau::tessellate::VertexLayout::Vec4;
    let f32s =
        casteljau::tessellate_cpu_f32_into(batch, options, layout, &mut vertices, &mut ranges);
    let expected = tessellate_cpu(&rebuilt, options);
    let bits = |v: &[[f32; 4]]| v.iter().map(|v| v.map(f32::to_bits)).collect::<Vec<_>>();
    match (&f32s, &expected) {
        (Ok(()), Ok(t)) if ranges == t.segments && bits(&vertices) == bits(&t.vertices) => Ok(()),
        (Err(a), Err(b)) if a == b => Ok(()),
        _ => Err(format!(
            "from f32 points {:?}, from their Segments {:?}",
            f32s.map(|()| vertices.len()),
            expected.map(|t| t.vertices.len())
        )),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let target = args.get(1).map(String::as_str).unwrap_or("all");
    let seconds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let targets: Vec<&'static str> = match target {
        "all" => vec!["json", "svg", "tessellate"],
        "json" => vec!["json"],
        "svg" => vec!["svg"],
        "tessellate" => vec!["tessellate"],
        t => {
            eprintln!("fuzz: unknown target {t:?} (json, svg, tessellate, all)");
            std::process::exit(2);
        }
    };
    // Quiet panics: each is caught and reported once.
    std::panic::set_hook(Box::new(|_| {}));
    let gpu = if targets.contains(&"tessellate") {
        GpuTessellator::from_env().ok()
    } else {
        None
    };
    for t in targets {
        watchdog(t);
        match run(t, seconds, gpu.as_ref()) {
            Ok(runs) => println!(
                "fuzz {t}: {runs} executions in {seconds} s ({} tessellated and checked), no failure",
                CHECKED.swap(0, std::sync::atomic::Ordering::Relaxed)
            ),
            Err((input, why)) => {
                let path = format!("{}/target/fuzz-failure.{t}", env!("CARGO_MANIFEST_DIR"));
                let _ = std::fs::write(&path, &input);
                eprintln!("fuzz {t}: {why}; input written to {path}");
                std::process::exit(1);
            }
        }
    }
}
