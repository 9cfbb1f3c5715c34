//! End-to-end runs of the `casteljau` binary: real drawings and JSON written here,
//! every output format, the tiger's published edge count, and every error path.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use casteljau::io::read_svg;
use casteljau::{
    SegmentRange, Subdivision, Tessellation, TessellationOptions, pieces_for, tessellate_cpu,
};
use serde_json::Value;

mod common;
use common::{assert_matches, assert_within_tolerance};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_casteljau"));
    c.env(
        "WGPU_BACKEND",
        std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "vulkan".into()),
    );
    c
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run casteljau")
}

/// `casteljau tessellate INPUT --backend cpu -o OUTPUT` plus `extra`; asserts success.
fn tessellate_to(input: &str, output: &Path, extra: &[&str]) {
    let mut args = vec!["tessellate", input, "--backend", "cpu", "-o"];
    let output = output.to_str().unwrap();
    args.push(output);
    args.extend_from_slice(extra);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `tessellate INPUT --backend cpu EXTRA… -o /dev/null`.
fn tessellate_on_cpu(input: &str, extra: &[&str]) -> Output {
    let mut args = vec!["tessellate", input, "--backend", "cpu"];
    args.extend_from_slice(extra);
    args.extend(["-o", "/dev/null"]);
    run(&args)
}

/// `args` run with TMPDIR a directory that does not exist, where they need a `file`
/// ("spool" or "spill") there: the environment's fault, exit 2, naming $TMPDIR.
fn fails_without_tmpdir(args: &[&str], file: &str) -> Output {
    let out = bin()
        .args(args)
        .env("TMPDIR", "/nonexistent/casteljau")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "a {file} file in /nonexistent/casteljau ($TMPDIR)"
        )),
        "{stderr}"
    );
    out
}

fn data(name: &str) -> String {
    format!("{}/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("casteljau-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// The tessellation in a JSON output, with its ranges rebuilt from the segments.
fn parse_json(bytes: &[u8]) -> (Value, Tessellation) {
    let json: Value = serde_json::from_slice(bytes).expect("output JSON parses");
    let mut tess = Tessellation::default();
    for s in json["segments"].as_array().unwrap() {
        let vs = s["vertices"].as_array().unwrap();
        tess.segments.push(SegmentRange {
            first: tess.vertices.len() as u32,
            count: vs.len() as u32,
            level: s["level"].as_u64().map_or(u32::MAX, |l| l as u32),
        });
        for v in vs {
            let c: Vec<f32> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect();
            tess.vertices.push([c[0], c[1], c[2], c[3]]);
        }
    }
    assert_eq!(
        json["vertex_count"].as_u64().unwrap() as usize,
        tess.vertices.len()
    );
    (json, tess)
}

/// Runs `tessellate` on `input` with `backend`; `None` when the GPU is asked for,
/// there is none, and this is not CI.
fn tessellate_json(input: &str, backend: &str, extra: &[&str]) -> Option<(Value, Tessellation)> {
    let mut args = vec![
        "tessellate",
        input,
        "--format",
        "json",
        "--backend",
        backend,
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    if out.status.code() == Some(3) && backend == "gpu" && !in_ci() {
        eprintln!("skipping GPU run: {}", String::from_utf8_lossy(&out.stderr));
        return None;
    }
    assert!(
        out.status.success(),
        "{input}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(parse_json(&out.stdout))
}

fn check_drawing(name: &str, tolerance: f64, mode: Subdivision) {
    let path = data(name);
    let scene = read_svg(&std::fs::read(&path).unwrap(), true).unwrap();
    let options = TessellationOptions::new(tolerance)
        .unwrap()
        .with_subdivision(mode);
    let tol = tolerance.to_string();
    let mode_flag = match mode {
        Subdivision::Pow2 => "pow2",
        Subdivision::Exact => "exact",
        Subdivision::Adaptive => "adaptive",
    };
    // Adaptive mode's guarantee is the Hausdorff distance; the others' the distance
    // at the same parameter.
    let check = |t: &Tessellation| {
        if mode == Subdivision::Adaptive {
            common::assert_hausdorff(&scene.segments, t, tolerance)
        } else {
            assert_within_tolerance(&scene.segments, t, tolerance)
        }
    };
    let flags = ["--tolerance", tol.as_str(), "--subdivision", mode_flag];
    let (json, cpu) = tessellate_json(&path, "cpu", &flags).unwrap();
    assert_eq!(json["backend"], "cpu");
    assert_eq!(
        json["segments"].as_array().unwrap().len(),
        scene.segments.len(),
        "{name}"
    );
    for (i, s) in json["segments"].as_array().unwrap().iter().enumerate() {
        assert_eq!(s["index"].as_u64(), Some(i as u64));
        assert_eq!(s["path"].as_u64(), Some(scene.paths[i] as u64));
    }
    assert_eq!(json["subdivision"], mode_flag);
    check(&cpu);
    if let Some((json, gpu)) = tessellate_json(&path, "gpu", &flags) {
        assert_eq!(json["backend"], "gpu");
        check(&gpu);
        let mut gpu_ranges = gpu.clone();
        let mut cpu_ranges = cpu.clone();
        if mode != Subdivision::Pow2 {
            // JSON's level is null in exact and adaptive mode; compare counts only.
            for r in gpu_ranges
                .segments
                .iter_mut()
                .chain(cpu_ranges.segments.iter_mut())
            {
                r.level = 0;
            }
        }
        assert_matches(&scene.segments, &options, &gpu_ranges, &cpu_ranges);
    }
}

#[test]
fn drawings_end_to_end() {
    check_drawing("tiger.svg", 0.25, Subdivision::Pow2);
    check_drawing("tiger.svg", 0.1, Subdivision::Exact);
    check_drawing("nehab_spiral.svg", 0.25, Subdivision::Pow2);
    check_drawing("nehab_waves.svg", 0.5, Subdivision::Exact);
    check_drawing("tiger.svg", 0.25, Subdivision::Adaptive);
    check_drawing("nehab_spiral.svg", 0.1, Subdivision::Adaptive);
}

/// Issue 12's targets, on the path data as written (DESIGN.md §8: every cubic and
/// quadratic, lines skipped, no transforms): adaptive mode needs at most 7,000
/// edges for the tiger at 0.25 and 30,000 at 0.01 (Levien's method: 6,413 and
/// 28,410, without a guaranteed bound), with every piece's Hausdorff distance
/// certified within the tolerance; and fewer edges than exact mode on every drawing
/// of the corpus at 0.25 and 0.01.
#[test]
fn adaptive_edge_counts() {
    let levien = [(0.01, 28_410), (0.1, 9_590), (0.25, 6_413), (1.0, 3_724)];
    let mut rows = Vec::new();
    for name in ["tiger.svg", "nehab_spiral.svg", "nehab_waves.svg"] {
        let scene = read_svg(&std::fs::read(data(name)).unwrap(), false).unwrap();
        let curves: Vec<_> = scene
            .segments
            .into_iter()
            .filter(|s| s.degree() >= 2)
            .collect();
        for tolerance in [0.01, 0.1, 0.25, 1.0] {
            let adaptive = TessellationOptions::new(tolerance)
                .unwrap()
                .with_subdivision(Subdivision::Adaptive);
            let a = tessellate_cpu(&curves, &adaptive).unwrap();
            let e =
                tessellate_cpu(&curves, &adaptive.with_subdivision(Subdivision::Exact)).unwrap();
            let (edges, exact) = (
                a.vertices.len() - curves.len(),
                e.vertices.len() - curves.len(),
            );
            let mut row = format!(
                "{name} at {tolerance}: {edges} edges, exact {exact} ({:.3}×)",
                edges as f64 / exact as f64
            );
            if name == "tiger.svg" {
                let published = levien.iter().find(|l| l.0 == tolerance).unwrap().1;
                row += &format!(
                    ", Levien {published} ({:.3}×)",
                    edges as f64 / published as f64
                );
                let worst = common::assert_hausdorff(&curves, &a, tolerance);
                row += &format!("; worst piece {worst:.4}× the tolerance");
                match tolerance {
                    0.25 => assert!(edges <= 7_000, "{row}"),
                    0.01 => assert!(edges <= 30_000, "{row}"),
                    _ => {}
                }
            }
            if tolerance == 0.25 || tolerance == 0.01 {
                assert!(edges < exact, "{row}");
            }
            rows.push(row);
        }
    }
    eprintln!("{}", rows.join("\n"));
}

/// DESIGN.md §8 publishes 13,461 edges for the tiger at 0.25 in exact mode (uniform
/// Wang count): every cubic and quadratic, lines skipped, on the path data as
/// written, without the tiger's group transform. Reading the file without
/// transforms reproduces it exactly. (At 0.01 and 0.1 this reads 63,519 and 20,710
/// against the published 63,524 and 20,709: usvg stores coordinates in f32, which
/// moves a few segments across a ceil() boundary.) With the transform applied — what
/// the binary sees — the count grows to 17,573, as §8 says it must.
#[test]
fn tiger_edge_count() {
    let bytes = std::fs::read(data("tiger.svg")).unwrap();
    let count = |scene: &casteljau::io::Scene| -> u64 {
        scene
            .segments
            .iter()
            .filter(|s| s.degree() >= 2)
            .map(|s| pieces_for(s.max_second_derivative(), 0.25))
            .sum()
    };
    let as_written = read_svg(&bytes, false).unwrap();
    assert_eq!(count(&as_written), 13_461);
    assert_eq!(
        read_svg(&bytes, false)
            .unwrap()
            .segments
            .iter()
            .filter(|s| s.degree() >= 2)
            .count(),
        1883
    );
    let transformed = read_svg(&bytes, true).unwrap();
    let wang = count(&transformed);
    assert_eq!(wang, 17_573);
    // The guarantee's budget (the f32 error of the written vertices, about 4e-5 here)
    // moves the few segments that sit just at a piece boundary up by one.
    let exact = casteljau::TessellationOptions::new(0.25)
        .unwrap()
        .with_subdivision(casteljau::Subdivision::Exact);
    let budgeted = |scene: &casteljau::io::Scene| -> u64 {
        scene
            .segments
            .iter()
            .filter(|s| s.degree() >= 2)
            .map(|s| {
                let p = casteljau::tessellate::budget::prepare(s).unwrap();
                let (_, count) = casteljau::tessellate::budget::count(&p, &exact).unwrap();
                (count - 1) as u64
            })
            .sum()
    };
    let expected = budgeted(&transformed);
    assert!(
        expected >= wang && expected <= wang + wang / 1000,
        "{expected} vs {wang}"
    );
    // The binary in exact mode: pieces of the curve segments = vertices − 1 each.
    let (_, tess) =
        tessellate_json(&data("tiger.svg"), "cpu", &["--subdivision", "exact"]).unwrap();
    let pieces: u64 = transformed
        .segments
        .iter()
        .zip(&tess.segments)
        .filter(|(s, _)| s.degree() >= 2)
        .map(|(_, r)| (r.count - 1) as u64)
        .sum();
    assert_eq!(pieces, expected);
    eprintln!(
        "tiger at 0.25, exact: {} edges as written ({} by Wang's count alone), {pieces} with transforms ({wang})",
        budgeted(&as_written),
        count(&as_written)
    );
}

const SCENE_JSON: &str = r#"{ "segments": [
    { "bezier": [[0, 0], [1, 2], [3, 3], [4, 0]] },
    { "bezier": [[4, 0], [6, -2], [8, 0]] },
    { "bezier": [[8, 0], [9, 1]] },
    { "bezier": [[0, 0, 0], [1, 0, 1], [2, 1, 1], [3, 1, 0], [4, 0, 0], [5, 2, 1], [6, 0, 0], [7, 1, 1]], "path": 1 },
    { "hermite": { "p0": [0, 0, 0], "p1": [4, 0, 0], "t0": [0, 6, 0], "t1": [0, -6, 0] }, "path": 2 },
    { "hermite": { "p0": [4, 0, 0], "p1": [8, 0, 0], "t0": [0, -6, 0], "t1": [0, 6, 0] }, "path": 2 }
] }"#;

fn scene_file() -> PathBuf {
    let p = scratch("scene.json");
    std::fs::write(&p, SCENE_JSON).unwrap();
    p
}

#[test]
fn json_input_every_format() {
    let input = scene_file();
    let input = input.to_str().unwrap();
    let scene = casteljau::io::read_json(SCENE_JSON).unwrap();
    // A Hermite's four as an array, in their order, are the same segment.
    let array = SCENE_JSON.replace(
        r#"{ "p0": [0, 0, 0], "p1": [4, 0, 0], "t0": [0, 6, 0], "t1": [0, -6, 0] }"#,
        "[[0, 0, 0], [4, 0, 0], [0, 6, 0], [0, -6, 0]]",
    );
    assert_ne!(array, SCENE_JSON);
    assert_eq!(
        casteljau::io::read_json(&array).unwrap().segments,
        scene.segments
    );
    // null is no segment of that kind, for "hermite" as for "bezier".
    let nulls = r#"{"segments":[{"bezier":[[0,0],[1,1]],"hermite":null},
        {"bezier":null,"hermite":[[0,0],[1,0],[1,1],[0,1]]}]}"#;
    let read = casteljau::io::read_json(nulls).unwrap();
    assert_eq!(read.segments.len(), 2);
    assert_eq!(read.segments[0].degree(), 1);
    assert!(matches!(read.segments[1], casteljau::Segment::Hermite(_)));
    let (json, tess) = tessellate_json(input, "cpu", &["--tolerance", "0.01"]).unwrap();
    assert_eq!(json["tolerance"], 0.01);
    assert_eq!(json["subdivision"], "pow2");
    assert_eq!(json["adapter"], Value::Null);
    assert_eq!(tess.segments.len(), 6);
    assert_within_tolerance(&scene.segments, &tess, 0.01);
    assert_eq!(json["segments"][3]["path"], 1);
    if let Some((_, gpu)) = tessellate_json(input, "gpu", &["--tolerance", "0.01"]) {
        let options = TessellationOptions::new(0.01).unwrap();
        assert_matches(&scene.segments, &options, &gpu, &tess);
    }
    let total = tess.vertices.len();

    // --join: paths 0 (three segments meeting end to start) and 2 (two) merge; the
    // duplicate vertex at each of the 3 joints is dropped.
    let (joined_json, _) =
        tessellate_json(input, "cpu", &["--tolerance", "0.01", "--join"]).unwrap();
    let runs = joined_json["segments"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    assert_eq!(runs[0]["segment_count"], 3);
    assert_eq!(runs[2]["index"], 4);
    assert_eq!(
        joined_json["vertex_count"].as_u64().unwrap() as usize,
        total - 3
    );

    // OBJ by extension: v lines for every vertex, one l line per polyline.
    let obj = scratch("out.obj");
    tessellate_to(input, &obj, &["--tolerance", "0.01"]);
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ")).count(), total);
    let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("l ")).collect();
    assert_eq!(lines.len(), 6);
    assert_eq!(lines[0].split_whitespace().nth(1), Some("1"));
    let last: usize = lines[5].split_whitespace().last().unwrap().parse().unwrap();
    assert_eq!(last, total);

    // SVG: a document usvg reads back, with one path per polyline.
    let svg = scratch("out.svg");
    tessellate_to(input, &svg, &["--join"]);
    let back = read_svg(&std::fs::read(&svg).unwrap(), false).unwrap();
    assert_eq!(
        back.paths
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        3
    );

    // Binary: header, vertices, ranges as documented in io::write_bin.
    let binf = scratch("out.bin");
    tessellate_to(input, &binf, &["--tolerance", "0.01"]);
    let b = std::fs::read(&binf).unwrap();
    let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    assert_eq!(&b[..8], b"CSTLJAU\0");
    assert_eq!(u32_at(8), 1);
    assert_eq!(u32_at(12), 0);
    assert_eq!(u32_at(16), 6);
    assert_eq!(u32_at(20) as usize, total);
    assert_eq!(f64::from_le_bytes(b[24..32].try_into().unwrap()), 0.01);
    assert_eq!(b.len(), 32 + 16 * total + 12 * 6);
    let ranges = 32 + 16 * total;
    for (i, r) in tess.segments.iter().enumerate() {
        assert_eq!(u32_at(ranges + 12 * i), r.first);
        assert_eq!(u32_at(ranges + 12 * i + 4), r.count);
        assert_eq!(u32_at(ranges + 12 * i + 8), r.level);
    }
    let x0 = f32::from_le_bytes(b[32 + 16..36 + 16].try_into().unwrap());
    assert_eq!(x0, tess.vertices[1][0]);
    // The mode flags: bit 0 exact, bit 1 adaptive; levels written only in pow2.
    for (mode, flags) in [("exact", 1), ("adaptive", 2)] {
        tessellate_to(
            input,
            &binf,
            &["--tolerance", "0.01", "--subdivision", mode],
        );
        let b = std::fs::read(&binf).unwrap();
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        assert_eq!(u32_at(12), flags, "{mode}");
        let total = u32_at(20) as usize;
        assert_eq!(u32_at(32 + 16 * total + 8), u32::MAX, "{mode}: no level");
    }
}

#[test]
fn stdin_and_stats() {
    let mut child = bin()
        .args([
            "tessellate",
            "-",
            "--backend",
            "cpu",
            "--stats",
            "--subdivision",
            "exact",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(SCENE_JSON.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let (json, _) = parse_json(&out.stdout);
    assert_eq!(json["subdivision"], "exact");
    assert!(
        json["segments"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["level"].is_null())
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("segments: 6"), "{err}");
    assert!(err.contains("levels"), "{err}");
    assert!(err.contains("time:"), "{err}");
    let quiet = run(&[
        "tessellate",
        scene_file().to_str().unwrap(),
        "--backend",
        "cpu",
        "--stats",
        "--quiet",
    ]);
    assert!(quiet.status.success() && quiet.stderr.is_empty());
    // With --join, the vertices written too: the JSON's vertex_count.
    let joined = run(&[
        "tessellate",
        scene_file().to_str().unwrap(),
        "--backend",
        "cpu",
        "--stats",
        "--join",
    ]);
    assert!(joined.status.success());
    let (json, _) = parse_json(&joined.stdout);
    let err = String::from_utf8_lossy(&joined.stderr);
    let written = format!("({} written", json["vertex_count"]);
    assert!(err.contains(&written), "{written}: {err}");
}

/// The tolerance a message names between `before` and `after`, which a run at
/// it (`run_at`) keeps: that run succeeds.
fn named_tolerance_is_kept(
    message: &str,
    (before, after): (&str, &str),
    run_at: impl Fn(&str) -> Output,
) -> f64 {
    let named: f64 = message
        .split(before)
        .nth(1)
        .and_then(|rest| rest.split(after).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number between {before:?} and {after:?} in {message}"));
    let out = run_at(&named.to_string());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "at {named}: {stderr}");
    named
}

fn assert_fails(args: &[&str], code: i32, message: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    assert!(
        err.contains(message),
        "{args:?}: expected {message:?} in {err:?}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
}

#[test]
fn error_paths() {
    // (Names of this test's own: the tests run side by side in one scratch
    // folder, and two of them writing one file raced.)
    let write = |name: &str, text: &str| {
        let p = scratch(&format!("errors-{name}"));
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let syntax = write(
        "syntax.json",
        "{ \"segments\": [\n  { \"bezier\": [[0, 0], [1, 1]] },\n  { \"bezier\": [[0, 0] [1, 1]] }\n] }",
    );
    assert_fails(&["tessellate", &syntax], 2, "syntax.json: line 3, column");
    // Over --max-level: the error names the tolerance that the level keeps, and
    // that tolerance is kept.
    let big = write(
        "errors-big.json",
        r#"{"segments":[{"bezier":[[0,0],[1e6,0],[1e6,1e6],[0,1e6]]},{"bezier":[[0,0],[1,1]]}]}"#,
    );
    let level =
        |tolerance: &str| tessellate_on_cpu(&big, &["--max-level", "6", "--tolerance", tolerance]);
    let out = level("0.47");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let keeps = named_tolerance_is_kept(
        &err,
        (
            "but max_level is 6; at max_level 6, segments 0 to 1 all keep tolerances of ",
            " or more",
        ),
        level,
    );
    // Named to four digits, rounded up: less than 1e-3 of itself above the finest
    // tolerance, so 0.999 of it is below the finest, and refused.
    assert_eq!(level(&(keeps * 0.999).to_string()).status.code(), Some(2));
    // In adaptive mode the figure is the uniform count's, and the error says that
    // a placement may keep finer ones: here a tolerance 100 times finer is kept,
    // by a curve that speeds up and slows down along an all but straight line
    // (its last tenth of a unit bent off it: 5 pieces at 0.01).
    let speed = write(
        "errors-speed.json",
        r#"{"segments":[{"bezier":[[0,0],[0,0],[100,100],[100.1,100]]}]}"#,
    );
    let adaptive = |tolerance: &str| {
        tessellate_on_cpu(
            &speed,
            &[
                "--subdivision",
                "adaptive",
                "--max-level",
                "1",
                "--tolerance",
                tolerance,
            ],
        )
    };
    let out = adaptive("0.01");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(" or more (adaptive placement may keep some finer ones)"),
        "{err}"
    );
    let keeps = named_tolerance_is_kept(
        &err,
        (
            "it keeps tolerances of ",
            " or more (adaptive placement may keep some finer ones)",
        ),
        adaptive,
    );
    assert!(adaptive(&(keeps / 100.0).to_string()).status.success());
    // A flag's refused value names the flag, not the library's "invalid argument".
    for (flag, value, why) in [
        (
            "--tolerance",
            "-1",
            "--tolerance: tolerance must be finite and > 0, got -1",
        ),
        (
            "--max-level",
            "30",
            "--max-level: max_level must be at most 24, got 30",
        ),
    ] {
        assert_fails(&["tessellate", &syntax, flag, value], 2, why);
    }
    // Input refused at its start writes nothing, to stdout either (the output's
    // header waits for the first slice).
    assert!(run(&["tessellate", &syntax]).stdout.is_empty());
    assert_fails(
        &["tessellate", &syntax, "-o", ""],
        2,
        "the output path is empty",
    );
    let not_a_folder = write("not-a-folder", "");
    assert_fails(
        &["demo", "--out", &not_a_folder, "--backend", "cpu"],
        2,
        "exists and is not a directory",
    );
    // A tolerance too fine: the first segment's bound, and the one that does for
    // all of them (here the whole input).
    assert_fails(
        &[
            "tessellate",
            &data("nehab_spiral.svg"),
            "--backend",
            "cpu",
            "--tolerance",
            "1e-12",
        ],
        2,
        "; segments 0 to ",
    );
    // Binary output is not written to a terminal (script(1) gives the child one,
    // where the machine can make a pseudo-terminal).
    // (Its stdin held open until the command ends: some versions end the session
    // at end of input.)
    let script = |line: &str| -> std::io::Result<Output> {
        let mut child = Command::new("/usr/bin/script")
            .args(["-qec", line, "/dev/null"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let stdin = child.stdin.take();
        let out = child.wait_with_output();
        drop(stdin);
        out
    };
    if script("test -t 1").is_ok_and(|o| o.status.success()) {
        for (command, what) in [
            ("render", "PNG output"),
            ("tessellate --format bin", "the binary format"),
        ] {
            let line = format!(
                "'{}' {command} '{}' -o -",
                env!("CARGO_BIN_EXE_casteljau"),
                data("nehab_spiral.svg")
            );
            let out = script(&line).unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert_eq!(out.status.code(), Some(2), "{line}: {text}");
            assert!(
                text.contains(&format!("{what} is not written to a terminal")),
                "{text}"
            );
        }
    }
    // Drawing's errors name the input, and the tolerance in pixels as given.
    let draw = |tolerance: &str| {
        run(&[
            "render",
            &data("nehab_spiral.svg"),
            "-o",
            scratch("fine.png").to_str().unwrap(),
            "--tolerance",
            tolerance,
        ])
    };
    let fine = draw("1e-9");
    if fine.status.code() != Some(3) || in_ci() {
        let err = String::from_utf8_lossy(&fine.stderr);
        assert_eq!(fine.status.code(), Some(2), "{err}");
        assert!(
            err.contains("nehab_spiral.svg: segment 0: --tolerance 1e-9 pixels ("),
            "{err}"
        );
        assert!(!scratch("fine.png").exists());
        // With the tolerance every segment keeps, which the error names (the first
        // segment's alone failed again on a later one, and just above the f32
        // bound needs more levels than drawing allows), the drawing is made.
        named_tolerance_is_kept(
            &err,
            (
                "segments 0 to 153 all keep tolerances of ",
                " pixels or more",
            ),
            draw,
        );
    }
    // Bad segments: exit 2, the message naming what is wrong and where.
    for (name, json, says) in [
        (
            "mixed.json",
            r#"{"segments":[{"bezier":[[0,0],[1,1]]},{"bezier":[[0,0],[1,2,3]]}]}"#,
            "segment 1: point 1 has 3 coordinates",
        ),
        (
            "nine.json",
            r#"{"segments":[{"bezier":[[0,0],[1,1],[2,2],[3,3],[4,4],[5,5],[6,6],[7,7],[8,8]]}]}"#,
            "segment 0: \"bezier\" takes 2 to 8 control points, got 9",
        ),
        (
            "one.json",
            r#"{"segments":[{"bezier":[[0,0]]}]}"#,
            "takes 2 to 8 control points, got 1",
        ),
        (
            "neither.json",
            r#"{"segments":[{"path":3}]}"#,
            "segment 0: needs \"bezier\" or \"hermite\"",
        ),
        (
            "herm.json",
            r#"{"segments":[{"hermite":{"p0":[0,0],"p1":[1,1,1],"t0":[0,0],"t1":[0,0]}}]}"#,
            "segment 0: hermite p1 has 3 coordinates",
        ),
        (
            "short.json",
            r#"{"segments":[{"hermite":[[0,0],[1,1],[1,0]]}]}"#,
            "invalid length 3, expected a Hermite segment: 4 points, [p0, p1, t0, t1]",
        ),
        (
            // (serde's sequence form of a struct stopped after four: "trailing
            // characters".)
            "long.json",
            r#"{"segments":[{"hermite":[[0,0],[1,1],[1,0],[0,1],[2,2]]}]}"#,
            "invalid length 5, expected a Hermite segment: 4 points, [p0, p1, t0, t1]",
        ),
        (
            "null.json",
            r#"{"segments":[null]}"#,
            "invalid type: null, expected a segment, {\"bezier\": [[x, y], …]} or {\"hermite\": …}",
        ),
        (
            "flat.json",
            r#"{"segments":[{"bezier":[[0,0],[1]]}]}"#,
            "segment 0: point 1 has 1 coordinate; points have 2 or 3",
        ),
        (
            "huge.json",
            r#"{"segments":[{"bezier":[[0,0],[1e400,0]]}]}"#,
            "huge.json: line 1",
        ),
    ] {
        assert_fails(&["tessellate", &write(name, json)], 2, says);
    }
    // No curves is not an error, but it is said (not with --quiet).
    let none = write("none.json", r#"{"segments":[]}"#);
    for args in [
        &["tessellate", &none, "--backend", "cpu"][..],
        &["analyze", &none],
    ] {
        let command = args[0];
        let out = run(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{command}: {stderr}");
        assert!(
            stderr.contains("none.json: no curves in the input"),
            "{command}: {stderr}"
        );
        let quiet = run(&["-q", command, &none]);
        assert!(
            quiet.status.success() && quiet.stderr.is_empty(),
            "{command}"
        );
    }
    let far = write("far.json", r#"{"segments":[{"bezier":[[0,0],[1e300,0]]}]}"#);
    assert_fails(
        &["tessellate", &far, "--backend", "cpu"],
        2,
        "far.json: segment 0: control point 1 is beyond what the f32 output can hold (|coordinate| ≤ 3.",
    );
    let svg = write(
        "broken.svg",
        "<svg xmlns=\"http://www.w3.org/2000/svg\"><path d=\"M0 0 L",
    );
    assert_fails(&["tessellate", &svg], 2, "broken.svg:");
    // Other names are read by their content, as stdin is: JSON, or SVG where it
    // starts with `<`.
    let txt = write("input.txt", "hello");
    assert_fails(&["tessellate", &txt], 2, "input.txt: line 1, column 1");
    for (name, content) in [
        (
            "curves.txt",
            r#"{"segments":[{"bezier":[[0,0],[1,1]]}]}"#.to_string(),
        ),
        (
            "drawing.xml",
            std::fs::read_to_string(data("nehab_spiral.svg")).unwrap(),
        ),
    ] {
        let named = write(name, &content);
        let out = tessellate_on_cpu(&named, &[]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_fails(
        &["tessellate", "/no/such/file.json"],
        2,
        "/no/such/file.json:",
    );
    let good = scene_file();
    let good = good.to_str().unwrap();
    assert_fails(&["tessellate", good, "--tolerance", "0"], 2, "--tolerance");
    assert_fails(&["tessellate", good, "--tolerance", "-1"], 2, "--tolerance");
    assert_fails(
        &["tessellate", good, "--tolerance", "nan"],
        2,
        "--tolerance",
    );
    assert_fails(&["tessellate", good, "--max-level", "99"], 2, "--max-level");
    assert_fails(
        &["tessellate", good, "--subdivision", "cubic"],
        2,
        "invalid value 'cubic'",
    );
    assert_fails(
        &["tessellate", good, "--format", "gif"],
        2,
        "invalid value 'gif'",
    );
    assert_fails(
        &["tessellate", good, "--frobnicate"],
        2,
        "unexpected argument",
    );
    assert_fails(&["frobnicate"], 2, "unrecognized subcommand");
    // A segment over max_level: an error naming it, and no output file left behind.
    let out = scratch("never.json");
    let _ = std::fs::remove_file(&out);
    assert_fails(
        &[
            "tessellate",
            good,
            "--max-level",
            "1",
            "--tolerance",
            "0.001",
            "--backend",
            "cpu",
            "-o",
            out.to_str().unwrap(),
        ],
        2,
        "scene.json: segment 0 needs subdivision level",
    );
    assert!(!out.exists());
    // An existing output survives a failed run untouched.
    std::fs::write(&out, "keep").unwrap();
    assert_fails(
        &["tessellate", &syntax, "-o", out.to_str().unwrap()],
        2,
        "line 3",
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep");
    // --backend gpu with no adapter (the GL backend is not compiled in): exit 3;
    // auto falls back to the CPU with a notice.
    let no_gpu = bin()
        .env("WGPU_BACKEND", "gl")
        .args(["tessellate", good, "--backend", "gpu"])
        .output()
        .unwrap();
    assert_eq!(no_gpu.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&no_gpu.stderr).contains("--backend gpu: no GPU adapter"));
    let auto = bin()
        .env("WGPU_BACKEND", "gl")
        .args(["tessellate", good])
        .output()
        .unwrap();
    assert!(auto.status.success());
    assert!(String::from_utf8_lossy(&auto.stderr).contains("using the CPU"));
    assert_eq!(parse_json(&auto.stdout).0["backend"], "cpu");
    assert_fails(&["analyze", good, "--relative", "-1"], 2, "--relative");
}

#[test]
fn help_tells_every_command() {
    for cmd in ["tessellate", "render", "demo", "info", "analyze"] {
        let out = run(&[cmd, "--help"]);
        assert!(out.status.success());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Example"), "{cmd} --help: {text}");
    }
    let out = run(&["tessellate", "--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--tolerance",
        "--subdivision",
        "--max-level",
        "--backend",
        "--format",
        "--join",
        "--stats",
        "--quiet",
    ] {
        assert!(text.contains(flag), "{flag}");
    }
}

#[test]
fn demo_writes_its_outputs() {
    let dir = scratch("demo");
    let out = run(&["demo", "--out", dir.to_str().unwrap(), "--backend", "cpu"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut names = vec!["demo.json", "demo.obj", "demo.svg", "demo.bin"];
    // Drawn on the GPU (one is opened for it with --backend cpu), where there is one.
    if in_ci() || dir.join("demo.png").exists() {
        names.push("demo.png");
        let (w, _) = png_size(&std::fs::read(dir.join("demo.png")).unwrap());
        assert_eq!(w, 1024);
    }
    for name in names {
        assert!(Path::new(&dir).join(name).exists(), "{name}");
        assert!(text.contains(name));
    }
    let (json, tess) = parse_json(&std::fs::read(dir.join("demo.json")).unwrap());
    assert!(tess.vertices.len() > 1000);
    assert_eq!(json["backend"], "cpu");
}

#[test]
fn analyze_reports_joints() {
    let out = run(&["analyze", scene_file().to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    // Path 0: cubic (…,[3,3],[4,0]) then quadratic ([4,0],[6,-2],…): end tangent
    // 3(1,−3), start tangent 2(2,−2): different directions → C0; the quadratic's end
    // (8,0) meets the line's start, tangents 2(2,2) and (1,1) → G1.
    assert!(text.contains("path 0 joint 0→1: C0"), "{text}");
    // Each figure says what it measures.
    assert!(
        text.contains("C0, next class fails by") && text.contains("radians)"),
        "{text}"
    );
    assert!(text.contains("path 0 joint 1→2: G1"), "{text}");
    // Path 2: Hermite tangents (0,−6,0) and (0,−6,0) meet → C1 at least; Q'' differ.
    assert!(text.contains("path 2 joint 4→5: C1"), "{text}");
    assert!(!text.contains("joint 2→3"), "joints only within a path");
    // Where a first derivative vanishes (coincident control points, as SVG writes
    // them), the angle is the curves' own directions': a line into a quadratic
    // that leaves towards (2,1) turns by π/4; at a corner where both vanish the
    // joint is parametrically C1 and its curvature undefined, which is said.
    let corner = scratch("analyze-corner.json");
    std::fs::write(
        &corner,
        r#"{"segments":[{"bezier":[[0,0],[1,0]]},{"bezier":[[1,0],[1,0],[2,1]]},
            {"bezier":[[5,0],[6,0],[6,0]]},{"bezier":[[6,0],[6,0],[6,1]]}]}"#,
    )
    .unwrap();
    let out = run(&["analyze", corner.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("joint 0→1: C0, next class fails by 7.853982e-1 (the angle"),
        "{text}"
    );
    assert!(
        text.contains(
            "joint 2→3: C1, next class not measurable: a first derivative vanishes at the \
             joint, where curvature is undefined (the directions differ by 1.570796e0 radians)"
        ),
        "{text}"
    );
}

#[test]
fn a_tolerance_f32_cannot_keep_is_exit_2_naming_the_file_and_segment() {
    // 2^18 + 1 lines, then a cubic at 1e7 where f32's spacing is 1: at 0.25 no
    // output can keep the tolerance. The binary tessellates in slices of 2^18
    // segments; the index is the input's.
    let mut json = String::from("{\"segments\": [");
    for i in 0..(1 << 18) + 1 {
        json.push_str(&format!("{{\"bezier\": [[{i}, 0], [{i}, 1]]}},"));
    }
    json.push_str(
        "{\"bezier\": [[1e7, 1e7], [10000030, 10000100], [10000070, 9999950], [10000100, 1e7]]}]}",
    );
    let input = scratch("far.json");
    std::fs::write(&input, json).unwrap();
    let output = scratch("far-out.json");
    for backend in ["cpu", "gpu"] {
        let out = run(&[
            "tessellate",
            input.to_str().unwrap(),
            "--backend",
            backend,
            "--tolerance",
            "0.25",
            "-o",
            output.to_str().unwrap(),
        ]);
        if out.status.code() == Some(3) && !in_ci() {
            continue;
        }
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{backend}: {stderr}");
        assert!(stderr.contains("far.json"), "{stderr}");
        assert!(stderr.contains("segment 262145"), "{stderr}");
        assert!(stderr.contains("cannot be kept in f32"), "{stderr}");
        assert!(!output.exists(), "nothing written");
    }
    // At 2 it can.
    tessellate_to(input.to_str().unwrap(), &output, &["--tolerance", "2"]);
}

/// The JSON output read as f64, as a checker in Python reads it (no rounding to
/// f32), keeps the tolerance: each decimal is the f32 written. (The shortest
/// decimals that round-trip as f32 lay up to half an f32 step off it: an outside
/// check found this cubic's chords 1.19× the tolerance read that way, pow2 on
/// the GPU, just above the finest tolerance it allows, 0.25026980507711366.)
#[test]
fn json_read_as_f64_keeps_the_tolerance() {
    let p = [
        [-2097217.528324021, -31.800667641773728],
        [-2097241.989844039, 5.78092011396695],
        [-2097240.223667951, 2.2226928582039847],
        [-2097184.766592276, -12.725319563853034],
    ];
    let input = scratch("near-the-limit.json");
    let segment = serde_json::json!({ "segments": [{ "bezier": p }] });
    std::fs::write(&input, segment.to_string()).unwrap();
    // The curve, in f64: its rounding here is below 1e-9, and the output's worst
    // chord lies 3.5e-3 inside the tolerance.
    let curve = |t: f64| {
        let lerp = |a: [f64; 2], b: [f64; 2]| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let (a, b, c) = (lerp(p[0], p[1]), lerp(p[1], p[2]), lerp(p[2], p[3]));
        let (d, e) = (lerp(a, b), lerp(b, c));
        lerp(d, e)
    };
    let tolerance = 0.2503;
    for backend in ["cpu", "gpu"] {
        for mode in ["pow2", "exact"] {
            let out = run(&[
                "tessellate",
                input.to_str().unwrap(),
                "--backend",
                backend,
                "--subdivision",
                mode,
                "--tolerance",
                "0.2503",
            ]);
            if out.status.code() == Some(3) && !in_ci() {
                continue;
            }
            let what = format!("{backend} {mode}");
            assert!(
                out.status.success(),
                "{what}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let json: Value = serde_json::from_slice(&out.stdout).unwrap();
            let vertices: Vec<[f64; 4]> =
                serde_json::from_value(json["segments"][0]["vertices"].clone()).unwrap();
            assert!(vertices.len() > 100, "{what}");
            // Sampled, each chord's largest distance at the same parameter (a
            // lower bound of it: any excess found is real).
            let mut worst = 0.0f64;
            for w in vertices.windows(2) {
                for k in 0..=8 {
                    let s = k as f64 / 8.0;
                    let t = w[0][3] + s * (w[1][3] - w[0][3]);
                    let q = curve(t);
                    let x = w[0][0] + s * (w[1][0] - w[0][0]);
                    let y = w[0][1] + s * (w[1][1] - w[0][1]);
                    worst = worst.max((q[0] - x).hypot(q[1] - y));
                }
            }
            assert!(worst <= tolerance, "{what}: a chord {worst} from the curve");
        }
    }
}

// ---------------------------------------------------------------- reliability

const SMALL: &str = r#"{ "segments": [ { "bezier": [[0, 0], [1, 2], [3, 3], [4, 0]] } ] }"#;

/// Runs `sh -c script` with `$B` the binary and `$IN` a small JSON input.
fn sh(script: &str) -> Output {
    // Written under a name of its own and renamed into place: tests side by side
    // read it while another writes it.
    static WRITES: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let input = scratch("small.json");
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let fresh = scratch(&format!("small.json.{n}"));
    std::fs::write(&fresh, SMALL).unwrap();
    std::fs::rename(&fresh, &input).unwrap();
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .env("B", env!("CARGO_BIN_EXE_casteljau"))
        .env("IN", &input)
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .unwrap()
}

#[test]
fn outputs_are_written_where_they_point_and_keep_their_mode() {
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};
    let dir = scratch("out");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let d = dir.to_str().unwrap();
    // A new file gets 0666 less the umask.
    let out = sh(&format!(
        "umask 027; $B tessellate $IN --backend cpu -o {d}/new.json"
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mode = |p: &str| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&format!("{d}/new.json")), 0o640);
    // An existing file keeps its mode.
    std::fs::set_permissions(
        format!("{d}/new.json"),
        std::fs::Permissions::from_mode(0o604),
    )
    .unwrap();
    assert!(
        sh(&format!("$B tessellate $IN --backend cpu -o {d}/new.json"))
            .status
            .success()
    );
    assert_eq!(mode(&format!("{d}/new.json")), 0o604);
    // A symlink is followed: its target replaced, the link kept.
    std::os::unix::fs::symlink("new.json", format!("{d}/link.json")).unwrap();
    std::fs::write(format!("{d}/new.json"), "old").unwrap();
    assert!(
        sh(&format!("$B tessellate $IN --backend cpu -o {d}/link.json"))
            .status
            .success()
    );
    assert!(
        std::fs::symlink_metadata(format!("{d}/link.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(format!("{d}/new.json"))
            .unwrap()
            .starts_with('{')
    );
    // Devices are written, not replaced.
    let out = sh("$B tessellate $IN --backend cpu -o /dev/null");
    assert!(out.status.success());
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // A FIFO is written as it is.
    let out = sh(&format!(
        "mkfifo {d}/fifo && (cat {d}/fifo > {d}/from-fifo &) && $B tessellate $IN --backend cpu -o {d}/fifo && sleep 0.2 && cat {d}/from-fifo"
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("{\"tolerance\""));
    // A path to descriptor 1 is stdout, written through it as -o - is:
    // /dev/stdout to a pipe (its link names no file), and to a file the shell
    // opened for appending (kept, not replaced); /proc/PID/fd/1 likewise.
    let obj = "--backend cpu --format obj";
    let out = sh(&format!(
        "echo old > {d}/log && $B -q tessellate $IN {obj} -o /dev/stdout >> {d}/log \
         && $B -q tessellate $IN {obj} -o /dev/stdout | cat >> {d}/log \
         && sh -c 'exec \"$0\" -q tessellate \"$1\" {obj} -o /proc/$$/fd/1' $B $IN >> {d}/log"
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = std::fs::read_to_string(format!("{d}/log")).unwrap();
    assert!(log.starts_with("old\n# casteljau"), "{log}");
    assert_eq!(log.matches("# casteljau").count(), 3, "{log}");
    // Another descriptor's is refused: stderr carries the messages, and one the
    // process opened itself may be its input (/dev/fd/0 here).
    for target in ["/dev/stderr", "/dev/fd/0", "/dev/fd/5"] {
        let out = sh(&format!("$B tessellate $IN {obj} -o {target} < $IN"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{target}: {stderr}");
        assert!(stderr.contains("only stdout"), "{target}: {stderr}");
    }
    // Bad paths are exit 2 with a message; write errors exit 1; nothing left behind.
    for (target, code, says) in [
        (format!("{d}/missing/x.json"), 2, "does not exist"),
        (format!("{d}/nodir/"), 2, "no such directory"),
        (d.to_string(), 2, "is a directory"),
        ("/dev/full".to_string(), 1, "No space left"),
        // A regular file in a directory that takes no new files (procfs): the
        // message says why a file is created there at all.
        (
            "/proc/version".to_string(),
            2,
            "cannot create a temporary file in /proc (the output is written there",
        ),
    ] {
        let out = sh(&format!("$B tessellate $IN --backend cpu -o {target}"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{target}: {stderr}");
        assert!(stderr.contains(says), "{target}: {stderr}");
    }
    // The other commands' stdout, and --help's, full: exit 1 too, no panic.
    for command in ["info", "demo --out {d}/demo-full", "--help", "analyze $IN"] {
        for to in ["> /dev/full", ">&-"] {
            let out = sh(&format!("$B {} {to}", command.replace("{d}", d)));
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{command} {to}: {stderr}");
            assert!(!stderr.contains("panicked"), "{command} {to}: {stderr}");
        }
    }
    // stderr full: its notices are lost, not the run (a warned-of extension).
    let out = sh(&format!(
        "$B tessellate $IN --backend cpu -o {d}/warned.foo 2>/dev/full"
    ));
    assert!(out.status.success(), "{:?}", out.status);
    assert!(std::path::Path::new(&format!("{d}/warned.foo")).exists());
    // stdout closed, or a reader that goes away: failures, not silent losses.
    let out = sh("$B tessellate $IN --backend cpu -o - >&-");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("stdout is closed"));
    let mut big = String::from("{\"segments\": [");
    for i in 0..20_000 {
        big.push_str(&format!(
            "{{\"bezier\": [[{i}, 0], [{i}, 50], [{}, 50], [{}, 0]]}},",
            i + 1,
            i + 1
        ));
    }
    big.push_str("{\"bezier\": [[0, 0], [1, 1]]}]}");
    let big_path = scratch("pipe.json");
    std::fs::write(&big_path, big).unwrap();
    let mut child = bin()
        .args([
            "tessellate",
            big_path.to_str().unwrap(),
            "--backend",
            "cpu",
            "-o",
            "-",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("Broken pipe"));
    let debris: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with("casteljau-tmp"))
        .collect();
    assert!(debris.is_empty(), "{debris:?}");
}

#[test]
fn a_signal_leaves_no_temporary_file() {
    // A large output, interrupted while it is written: exit 128 + signal, the
    // temporary file removed, the target never created.
    let mut json = String::from("{\"segments\": [");
    for i in 0..20_000 {
        let x = (i % 100) as f64;
        json.push_str(&format!(
            "{{\"bezier\": [[{x}, 0], [{x}, 50], [{}, 50], [{}, 0]]}},",
            x + 1.0,
            x + 1.0
        ));
    }
    json.push_str("{\"bezier\": [[0, 0], [1, 1]]}]}");
    let input = scratch("signal.json");
    std::fs::write(&input, json).unwrap();
    // A signal ignored from the start (as under nohup, or SIGINT in a script's
    // background job, where this test may run: the child inherits it) stays
    // ignored, and the run finishes; the last run ignores SIGHUP so.
    let ignored_here = |n: u32| {
        std::fs::read_to_string("/proc/self/status")
            .unwrap()
            .lines()
            .find_map(|l| l.strip_prefix("SigIgn:"))
            .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
            .is_some_and(|m| m & (1 << (n - 1)) != 0)
    };
    let code = |n: u32| if ignored_here(n) { 0 } else { 128 + n as i32 };
    for (signal, code) in [
        ("TERM", code(15)),
        ("INT", code(2)),
        ("HUP", code(1)),
        ("HUP", 0),
    ] {
        let ignored = code == 0;
        let dir = scratch(&format!("signal-{signal}-{code}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("out.json");
        let mut command = if ignored {
            let mut sh = Command::new("sh");
            sh.args([
                "-c",
                "trap '' HUP; exec \"$0\" \"$@\"",
                env!("CARGO_BIN_EXE_casteljau"),
            ]);
            sh
        } else {
            bin()
        };
        let mut child = command
            .args([
                "tessellate",
                input.to_str().unwrap(),
                "--backend",
                "cpu",
                "--tolerance",
                "0.0005",
                "-o",
                target.to_str().unwrap(),
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait for the temporary file, then signal.
        let start = std::time::Instant::now();
        let temp = loop {
            let found = std::fs::read_dir(&dir)
                .unwrap()
                .filter_map(|e| e.ok())
                .find(|e| e.file_name().to_string_lossy().ends_with("casteljau-tmp"));
            if let Some(f) = found {
                break f.path();
            }
            assert!(start.elapsed().as_secs() < 60, "no temporary file appeared");
            assert!(
                child.try_wait().unwrap().is_none(),
                "finished before the signal"
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{signal}");
        assert!(
            !temp.exists(),
            "SIG{signal}: {} left behind",
            temp.display()
        );
        assert_eq!(target.exists(), ignored, "SIG{signal}");
    }
}

#[test]
fn the_vertex_budget_is_checked_before_any_output_is_allocated() {
    // 5,000 copies of a cubic at a tolerance just above its f32 limit, where it
    // needs level 16 (65,537 vertices each, 3.3e8 in all, 5 GB of output): refused
    // at once, in bounded memory (the address space capped at 1 GiB), exit 2,
    // naming the total and the largest segments.
    let s: casteljau::Segment =
        casteljau::Bezier::from_2d(&[[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]])
            .unwrap()
            .into();
    let finest = casteljau::finest_tolerance(&s, Subdivision::Pow2).unwrap();
    let tol = format!("{:e}", finest + 5e-8);
    let opts = TessellationOptions::new(finest + 5e-8).unwrap();
    let p = casteljau::tessellate::budget::prepare(&s).unwrap();
    assert_eq!(
        casteljau::tessellate::budget::count(&p, &opts).map(|c| c.0),
        Ok(16)
    );
    let mut json = String::from("{\"segments\": [");
    for _ in 0..5000 {
        json.push_str("{\"bezier\": [[0, 0], [0, 100], [100, 100], [100, 0]]},");
    }
    json.pop();
    json.push_str("]}");
    let input = scratch("budget.json");
    std::fs::write(&input, json).unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1048576; exec $B tessellate {} --backend cpu --tolerance {tol} -o /dev/null",
            input.display()
        ))
        .env("B", env!("CARGO_BIN_EXE_casteljau"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("budget.json") && stderr.contains("more than max_vertices (268435456)"),
        "{stderr}"
    );
    assert!(
        stderr.contains("the batch needs 327685000 vertices"),
        "{stderr}"
    );
    assert!(
        stderr.contains("largest segments (index: vertices): 0: 65537, 1: 65537, 2: 65537"),
        "{stderr}"
    );
    // On the GPU, the same error.
    let out = run(&[
        "tessellate",
        input.to_str().unwrap(),
        "--backend",
        "gpu",
        "--tolerance",
        &tol,
        "-o",
        "/dev/null",
    ]);
    if out.status.code() != Some(3) || in_ci() {
        let gpu_stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{gpu_stderr}");
        assert_eq!(gpu_stderr, stderr);
    }
    // --max-vertices lowers it.
    let out = tessellate_on_cpu(input.to_str().unwrap(), &["--max-vertices", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("more than max_vertices (10)"));
}

/// The binary tessellates an input in slices of 65,536 segments; a budget error
/// in a later slice names the input's largest segments, not only that slice's.
#[test]
fn a_budget_error_names_the_largest_segments_of_the_whole_input() {
    // Segment 0: the seed vector's cubic (33 vertices at 0.25 in pow2 mode); then
    // 69,999 lines (2 each): 140,031 vertices, the first slice's 131,103 within
    // 140,000, the second over what it leaves.
    let input = scratch("largest-across-slices.json");
    // The cubic and `n - 1` lines, over 140,000 vertices: exit 2, and what it says.
    let over_budget = |n: usize| {
        let mut json = String::from(r#"{"segments":[{"bezier":[[0,0],[0,100],[100,100],[100,0]]}"#);
        for i in 1..n {
            json += &format!(r#",{{"bezier":[[{i},0],[{i},1]]}}"#);
        }
        json += "]}";
        std::fs::write(&input, json).unwrap();
        let out = tessellate_on_cpu(input.to_str().unwrap(), &["--max-vertices", "140000"]);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        stderr
    };
    let stderr = over_budget(70_000);
    assert!(
        stderr.contains(
            "needs 140031 vertices, more than max_vertices (140000); \
             the largest segments (index: vertices): 0: 33, 1: 2, 2: 2"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("counted through"), "{stderr}");
    // Three slices, the second (full) over: the third is not counted, and the
    // figure is a lower bound (33 + 131,071·2 vertices through segment 131,071).
    let stderr = over_budget(140_000);
    assert!(
        stderr.contains(
            "needs 262175 vertices, more than max_vertices (140000); \
             the largest segments (index: vertices): 0: 33, 1: 2, 2: 2; \
             counted through segment 131071 only (the input needs at least that many)"
        ),
        "{stderr}"
    );
}

#[test]
fn a_too_fine_error_in_a_later_slice_names_the_tolerance_for_the_input_so_far() {
    // 70,000 unit lines, but segment 66,000, a cubic a million units across (its
    // finest tolerance about 0.46): the second slice fails at 0.1, and the
    // tolerance named for segments 0 to 69,999 then does for the whole input.
    let mut json = String::from(r#"{"segments":["#);
    for i in 0..70_000 {
        if i > 0 {
            json.push(',');
        }
        if i == 66_000 {
            json += r#"{"bezier":[[0,0],[1e6,0],[1e6,1e6],[0,1e6]]}"#;
        } else {
            json += &format!(r#"{{"bezier":[[{i},0],[{i},1]]}}"#);
        }
    }
    json += "]}";
    let input = scratch("fine-across-slices.json");
    std::fs::write(&input, json).unwrap();
    let at =
        |tolerance: &str| tessellate_on_cpu(input.to_str().unwrap(), &["--tolerance", tolerance]);
    let out = at("0.1");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("segment 66000: tolerance 0.1 cannot"),
        "{stderr}"
    );
    assert!(
        stderr.contains("segments 0 to 69999 all allow tolerances just above "),
        "{stderr}"
    );
    // The f32 bound needs more levels than the default 16 just above it; the
    // tolerance named for them is kept.
    named_tolerance_is_kept(
        &stderr,
        (
            "at max_level 16, segments 0 to 69999 all keep tolerances of ",
            " or more",
        ),
        at,
    );
}

#[test]
fn a_missing_tmpdir_for_a_spill_file_is_the_environments_fault() {
    // OBJ output of more than 65,536 polylines keeps their ranges in a spill file
    // in $TMPDIR: none there is exit 2, named, and the output is not written.
    let mut json = String::from(r#"{"segments":["#);
    for i in 0..70_000 {
        json += &format!(
            r#"{}{{"bezier":[[{i},0],[{i},1]]}}"#,
            if i > 0 { "," } else { "" }
        );
    }
    json += "]}";
    let input = scratch("spilled.json");
    std::fs::write(&input, json).unwrap();
    let output = scratch("spilled.obj");
    let output_path = output.to_str().unwrap();
    let args = [
        "tessellate",
        input.to_str().unwrap(),
        "--backend",
        "cpu",
        "-o",
        output_path,
    ];
    fails_without_tmpdir(&args, "spill");
    assert!(!output.exists());
}

#[test]
fn inputs_are_read_as_tessellate_and_analyze_agree() {
    // A UTF-8 byte order mark is skipped.
    let out = sh(
        "printf '\\357\\273\\277' > $IN.bom.json; cat $IN >> $IN.bom.json; $B tessellate $IN.bom.json --backend cpu -o /dev/null",
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // gzip-compressed SVG as .svgz and on stdin.
    let tiger = data("tiger.svg");
    let out = sh(&format!(
        "gzip -c {tiger} > $IN.svgz && $B tessellate $IN.svgz --backend cpu -o /dev/null && $B tessellate - --backend cpu -o /dev/null < $IN.svgz"
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // An unknown WGPU_BACKEND is a bad environment value.
    let out = sh("WGPU_BACKEND=bogus $B tessellate $IN -o /dev/null");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("WGPU_BACKEND=bogus"));
    // An empty one is taken as unset, by the library too: the same adapter found
    // (or none) as with it set.
    let set = sh("$B tessellate $IN --backend gpu -o /dev/null");
    let empty = sh("WGPU_BACKEND= $B tessellate $IN --backend gpu -o /dev/null");
    assert_eq!(
        empty.status.code(),
        set.status.code(),
        "{}",
        String::from_utf8_lossy(&empty.stderr)
    );
    // The ends of the tolerance's range, as its refusal names them, are
    // accepted (f32::MAX's shortest digits, 3.4028235e38, read back above it).
    let at = |input: &str, t: &str| {
        sh(&format!(
            "$B tessellate {input} --backend cpu --tolerance {t} -o /dev/null"
        ))
    };
    let refused = |input: &str, t: &str| {
        let out = at(input, t);
        let message = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{input} at {t}: {message}");
        message
    };
    let message = refused("$IN", "3.4028235e38");
    named_tolerance_is_kept(&message, ("and ", " (the f32 range)"), |t| at("$IN", t));
    // (The least is in range, but too fine for this segment's f32 output.)
    let least = message
        .split("between ")
        .nth(1)
        .and_then(|m| m.split(" and").next())
        .unwrap_or_else(|| panic!("{message}"));
    let stderr = refused("$IN", least);
    assert!(
        stderr.contains("cannot be kept in f32 output"),
        "{least}: {stderr}"
    );
    // Far from 1, the tolerance a refusal names has four digits too (1.892e-36,
    // not 1.8919999999999999e-36).
    let tiny = scratch("tiny.json");
    std::fs::write(
        &tiny,
        r#"{ "segments": [ { "bezier": [[0, 0], [1e-30, 3e-30], [3e-30, 0]] } ] }"#,
    )
    .unwrap();
    let tiny = tiny.to_str().unwrap();
    let message = refused(tiny, "1.2e-38");
    let named = message
        .split("keeps tolerances of ")
        .nth(1)
        .and_then(|m| m.split(" or more").next())
        .unwrap_or_else(|| panic!("{message}"));
    let mantissa = named.split('e').next().unwrap().replace('.', "");
    assert!(mantissa.trim_start_matches('0').len() <= 4, "{message}");
    named_tolerance_is_kept(&message, ("keeps tolerances of ", " or more"), |t| {
        at(tiny, t)
    });
    // analyze refuses what tessellate refuses.
    let huge = scratch("huge.json");
    std::fs::write(&huge, r#"{ "segments": [ { "bezier": [[0, 0], [1e308, 1e308], [2, 0]] }, { "bezier": [[2, 0], [3, 1]] } ] }"#).unwrap();
    for args in [
        vec!["analyze", huge.to_str().unwrap()],
        vec![
            "tessellate",
            huge.to_str().unwrap(),
            "--backend",
            "cpu",
            "-o",
            "/dev/null",
        ],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("segment 0"),
            "{args:?}"
        );
    }
}

#[test]
fn backend_auto_falls_back_to_the_cpu_when_the_gpu_refuses() {
    // One cubic at level 23 (8,388,609 vertices): one more than a lavapipe buffer
    // holds (128 MiB of vec4). The GPU refuses, --backend auto says so in one line
    // and the CPU does it; --backend gpu keeps the error.
    let s: casteljau::Segment =
        casteljau::Bezier::from_2d(&[[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]])
            .unwrap()
            .into();
    let finest = casteljau::finest_tolerance(&s, Subdivision::Pow2).unwrap();
    let tolerance = (1..4000)
        .map(|k| finest * (1.0 + k as f64 * 2e-9))
        .find(|&t| {
            let o = TessellationOptions::new(t)
                .unwrap()
                .with_max_level(24)
                .unwrap();
            let p = casteljau::tessellate::budget::prepare(&s).unwrap();
            casteljau::tessellate::budget::count(&p, &o).map(|c| c.0) == Ok(23)
        })
        .expect("a tolerance at level 23");
    let input = scratch("fallback.json");
    std::fs::write(
        &input,
        r#"{ "segments": [ { "bezier": [[0, 0], [0, 100], [100, 100], [100, 0]] } ] }"#,
    )
    .unwrap();
    let tol = format!("{tolerance:e}");
    let args = |backend: &'static str| {
        vec![
            "tessellate".to_string(),
            input.to_str().unwrap().to_string(),
            "--backend".into(),
            backend.into(),
            "--max-level".into(),
            "24".into(),
            "--tolerance".into(),
            tol.clone(),
            "--format".into(),
            "bin".into(),
            "-o".into(),
            "/dev/null".into(),
        ]
    };
    let gpu = bin().args(args("gpu")).output().unwrap();
    if gpu.status.code() == Some(3) && !in_ci() {
        return;
    }
    if gpu.status.success() {
        // An adapter whose buffers hold it: nothing to fall back from.
        eprintln!("the GPU's buffers hold 8,388,609 vertices; no fallback to test");
        return;
    }
    assert_eq!(
        gpu.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&gpu.stderr)
    );
    assert!(String::from_utf8_lossy(&gpu.stderr).contains("fallback.json"));
    let auto = bin().args(args("auto")).output().unwrap();
    let stderr = String::from_utf8_lossy(&auto.stderr);
    assert!(auto.status.success(), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("using the CPU") && stderr.contains("fallback.json"),
        "{stderr}"
    );
}

#[test]
fn what_the_svg_reader_drops_is_accounted_for() {
    // usvg drops or cuts short elements with NaN, infinite or out-of-f32 data
    // (also under an overflowing transform) without a word: counted on stderr,
    // an error with --strict; the real drawings report nothing.
    let svg = scratch("dropped.svg");
    std::fs::write(
        &svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <path d="M 0 0 C 10 10 20 20 30 0"/>
  <path d="M 0 0 L NaN 10"/>
  <path d="M 0 0 L 1e39 10"/>
  <g transform="scale(1e30)"><path d="M 0 0 C 1e10 1 2 2 3 0"/></g>
  <rect x="0" y="0" width="Infinity" height="3"/>
</svg>"#,
    )
    .unwrap();
    let path = svg.to_str().unwrap();
    let out = tessellate_on_cpu(path, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("dropped.svg: the SVG reader drops or cuts short 4 element(s)"),
        "{stderr}"
    );
    let out = tessellate_on_cpu(path, &["--strict"]);
    assert_eq!(out.status.code(), Some(2));
    // Text and images give no curves: counted, also with --strict, which they do
    // not fail (a text element of another namespace is not SVG's, not counted;
    // nor is the text under <defs>, which is not drawn by itself).
    let svg = scratch("text.svg");
    std::fs::write(
        &svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" xmlns:x="urn:other" viewBox="0 0 100 100">
  <path d="M 0 0 C 10 10 20 20 30 0"/>
  <text x="10" y="20">Hello <tspan>there</tspan></text>
  <g><image href="photo.png" width="10" height="10"/></g>
  <defs><text>unused</text></defs>
  <x:text>elsewhere</x:text>
</svg>"#,
    )
    .unwrap();
    let path = svg.to_str().unwrap();
    for strict in [false, true] {
        let mut args = vec!["tessellate", path, "--backend", "cpu", "-o", "/dev/null"];
        args.extend(strict.then_some("--strict"));
        let out = run(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        assert!(
            stderr.contains("text.svg: 2 text or image element(s) left out")
                && stderr.contains("(first: <text> at line 3:"),
            "{stderr}"
        );
    }
    let quiet = run(&[
        "--quiet",
        "tessellate",
        path,
        "--backend",
        "cpu",
        "-o",
        "/dev/null",
    ]);
    assert!(quiet.status.success() && quiet.stderr.is_empty());
    // analyze says it too, but with --quiet.
    let analyzed = run(&["analyze", path]);
    assert!(String::from_utf8_lossy(&analyzed.stderr).contains("left out"));
    let quiet = run(&["--quiet", "analyze", path]);
    assert!(quiet.status.success() && quiet.stderr.is_empty());
    for drawing in ["tiger.svg", "nehab_waves.svg", "nehab_spiral.svg"] {
        let out = tessellate_on_cpu(&data(drawing), &["--strict"]);
        assert!(
            out.status.success(),
            "{drawing}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            out.stderr.is_empty(),
            "{drawing}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// `paths` chains of `per_path` cubics each, every one starting where the one
/// before ended (so `--join` makes one polyline per path), as JSON.
fn chained_json(paths: usize, per_path: usize) -> String {
    let mut json = String::with_capacity(paths * per_path * 100);
    json.push_str("{\"segments\":[");
    for p in 0..paths {
        let (x0, y0) = ((p % 40) as f64 * 100.0, (p / 40) as f64 * 100.0);
        for k in 0..per_path {
            let x = x0 + (k % 50) as f64;
            let y = y0 + (k / 50) as f64 * 2.0;
            let (x1, y1) = if k % 50 == 49 {
                (x0, y + 2.0)
            } else {
                (x + 1.0, y)
            };
            if p + k > 0 {
                json.push(',');
            }
            json.push_str(&format!(
                "\n{{\"bezier\":[[{x},{y}],[{},{}],[{},{}],[{x1},{y1}]],\"path\":{p}}}",
                x + 0.3,
                y + 1.5 + (k % 7) as f64 * 0.25,
                x + 0.7,
                y - 0.5
            ));
        }
    }
    json.push_str("]}\n");
    json
}

/// The binary format's header counts, vertices and ranges.
fn parse_bin(bytes: &[u8]) -> (Vec<[f32; 4]>, Vec<[u32; 3]>) {
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    assert_eq!(&bytes[..8], b"CSTLJAU\0");
    let (p, v) = (u32_at(16) as usize, u32_at(20) as usize);
    assert_eq!(
        bytes.len(),
        32 + 16 * v + 12 * p,
        "the counts cover the file"
    );
    let f32_at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let vertices = (0..v)
        .map(|i| std::array::from_fn(|c| f32_at(32 + 16 * i + 4 * c)))
        .collect();
    let ranges = (0..p)
        .map(|i| std::array::from_fn(|c| u32_at(32 + 16 * v + 12 * i + 4 * c)))
        .collect();
    (vertices, ranges)
}

/// The peak resident memory `--stats` reports, in MB.
fn peak_mb(stderr: &[u8]) -> f64 {
    let text = String::from_utf8_lossy(stderr);
    text.lines()
        .find_map(|l| l.strip_prefix("peak memory: "))
        .and_then(|v| v.strip_suffix(" MB"))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no peak memory in {text}"))
}

#[test]
fn large_inputs_stream_in_bounded_memory_and_join_across_slices() {
    // Two inputs of 3 and 12 slices (65,536 segments each): the reader, the
    // tessellation and the writer hold a few slices, so the larger input's peak
    // memory is that of the smaller within half the extra input bytes (22 MB).
    // The allowance is the noise of how many slices happen to be in flight (one
    // being read, one queued, one tessellated and written: 10–20 MB from run to
    // run); the whole-input path held about 6 bytes per input byte (270 MB more).
    let small = scratch("stream-small.json");
    let large = scratch("stream-large.json");
    std::fs::write(&small, chained_json(200, 1000)).unwrap();
    std::fs::write(&large, chained_json(800, 1000)).unwrap();
    let extra_mb = (std::fs::metadata(&large).unwrap().len()
        - std::fs::metadata(&small).unwrap().len()) as f64
        / 1048576.0;
    let mut peaks = Vec::new();
    for input in [&small, &large] {
        let out = tessellate_on_cpu(input.to_str().unwrap(), &["--format", "bin", "--stats"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        peaks.push(peak_mb(&out.stderr));
    }
    eprintln!("peak memory {peaks:?} MB, {extra_mb:.0} MB more input");
    assert!(
        peaks[1] - peaks[0] < 0.5 * extra_mb,
        "peak memory {peaks:?} MB grows with the input ({extra_mb:.0} MB more)"
    );

    // Joined across slice boundaries: one polyline per path, each the segments'
    // vertices with the joints' duplicates dropped; written to a pipe (spooled,
    // the header comes last) the same bytes as to a file.
    let input = large.to_str().unwrap();
    let separate = scratch("stream-separate.bin");
    let joined = scratch("stream-joined.bin");
    tessellate_to(input, &separate, &[]);
    tessellate_to(input, &joined, &["--join"]);
    let (sv, sr) = parse_bin(&std::fs::read(&separate).unwrap());
    let (jv, jr) = parse_bin(&std::fs::read(&joined).unwrap());
    assert_eq!(sr.len(), 800_000);
    assert_eq!(jr.len(), 800);
    let mut expected = Vec::new();
    for (k, r) in sr.iter().enumerate() {
        let vs = &sv[r[0] as usize..(r[0] + r[1]) as usize];
        expected.extend_from_slice(if k % 1000 == 0 { vs } else { &vs[1..] });
    }
    assert!(expected == jv, "joined vertices differ from the segments'");
    for (p, r) in jr.iter().enumerate() {
        let count: u32 = sr[p * 1000..(p + 1) * 1000].iter().map(|r| r[1] - 1).sum();
        assert_eq!(r[1], count + 1, "path {p}");
    }
    let piped = bin()
        .args([
            "tessellate",
            input,
            "--backend",
            "cpu",
            "--join",
            "--format",
            "bin",
        ])
        .output()
        .unwrap();
    assert!(piped.status.success());
    assert!(
        piped.stdout == std::fs::read(&joined).unwrap(),
        "piped bin differs"
    );
}

#[test]
fn svg_without_a_view_box_is_the_same_piped_and_to_a_file() {
    // JSON input has no view box: the SVG header (the vertices' bounds) is written
    // last, seeking back in a file and through a spool file on a pipe.
    let input = scratch("bounds.json");
    std::fs::write(&input, chained_json(3, 40)).unwrap();
    let file = scratch("bounds.svg");
    tessellate_to(input.to_str().unwrap(), &file, &[]);
    let args = [
        "tessellate",
        input.to_str().unwrap(),
        "--backend",
        "cpu",
        "--format",
        "svg",
    ];
    let piped = bin().args(args).output().unwrap();
    assert!(piped.status.success());
    // No temporary directory for the spool file: the environment's fault (exit 2),
    // named, and nothing written.
    let spool_less = fails_without_tmpdir(&args, "spool");
    assert!(spool_less.stdout.is_empty());
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(piped.stdout == text.as_bytes());
    assert!(text.starts_with("<svg xmlns"), "{}", &text[..80]);
    // The bounds: x in [0, 240] (end points, exact), the larger side; a 2 % margin.
    let view_box: Vec<f64> = text
        .split("viewBox=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (view_box[0] + 4.8).abs() < 1e-9 && (view_box[0] + view_box[2] - 244.8).abs() < 1e-9,
        "{view_box:?}"
    );
    assert_eq!(text.matches("<polyline").count(), 120);
}

/// The width and height in a PNG's header (after checking its signature).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

/// An output that is the input file itself (by its own path, another spelling of
/// it, a link to it, or the file stdin reads) is refused, exit 2, and the input is
/// left as it was (it was
/// replaced by its tessellation, and the next run failed on its fields); a JSON
/// file that is gzipped is named as such.
#[test]
fn the_input_is_not_written_over_and_gzip_is_named() {
    let input = scratch("own.json");
    let text = r#"{"segments": [{"bezier": [[0, 0], [10, 20], [30, 0]]}]}"#;
    std::fs::write(&input, text).unwrap();
    let dir = input.parent().unwrap();
    let link = scratch("own-link.json");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let respelled = dir.join(".").join("own.json");
    for output in [&input, &respelled, &link] {
        for command in ["tessellate", "render"] {
            let r = run(&[
                command,
                input.to_str().unwrap(),
                "-o",
                output.to_str().unwrap(),
            ]);
            let stderr = String::from_utf8_lossy(&r.stderr);
            assert_eq!(
                r.status.code(),
                Some(2),
                "{command} -o {output:?}: {stderr}"
            );
            assert!(stderr.contains("is the input file"), "{stderr}");
            assert_eq!(std::fs::read_to_string(&input).unwrap(), text);
        }
    }
    // Stdin read from it, the output named as the file.
    let r = Command::new("sh")
        .arg("-c")
        .arg("\"$B\" tessellate - -o \"$F\" < \"$F\"")
        .env("B", env!("CARGO_BIN_EXE_casteljau"))
        .env("F", &input)
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "stdin: {stderr}");
    assert!(stderr.contains("is the input file (stdin)"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&input).unwrap(), text);
    // Another output beside it is written.
    let other = scratch("own-out.json");
    let r = run(&[
        "tessellate",
        input.to_str().unwrap(),
        "-o",
        other.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // Gzip in a .json file.
    let gz = scratch("gzipped.json");
    let zipped = Command::new("gzip").arg("-c").arg(&input).output().unwrap();
    assert!(zipped.status.success());
    std::fs::write(&gz, zipped.stdout).unwrap();
    let r = run(&["tessellate", gz.to_str().unwrap(), "-o", "-"]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("gzipped.json: starts with byte 0x1f, as gzip does"),
        "{stderr}"
    );
}

/// A JSON drawing's margin makes room for a wide stroke's miter joins: a V whose
/// apex at the top of the bounds has a miter 22.4 pixels long at 20 pixels wide.
#[test]
fn render_keeps_a_wide_strokes_joins_in_a_json_image() {
    let v = scratch("wide-v.json");
    std::fs::write(
        &v,
        r#"{"segments": [{"bezier": [[0, 1000], [500, 0]]}, {"bezier": [[500, 0], [1000, 1000]]}]}"#,
    )
    .unwrap();
    let out = scratch("wide-v.png");
    let r = run(&[
        "render",
        v.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--stroke-width",
        "20",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(png_size(&bytes), (1024, 1024));
    let image = tiny_skia::Pixmap::decode_png(&bytes).unwrap();
    let top = (0..image.height())
        .find(|&y| {
            (0..image.width()).any(|x| {
                let p = image.pixel(x, y).unwrap();
                (p.red(), p.green(), p.blue()) != (255, 255, 255)
            })
        })
        .unwrap();
    // The margin is 2 · 20 + 1 = 41 pixels (a miter reaches at most the limit, 4,
    // times the half width past its joint), so the apex is at y = 41. The sides
    // meet there at 2·atan(1/2) = 53.13°, and the miter reaches 10 / sin(26.57°) =
    // 22.36 pixels above it, to y = 18.64. So the first inked row is 18, or 19
    // when the tip's sliver in row 18 covers none of its samples. With the old
    // 8-pixel margin the tip was cut off at the image's top edge, in row 0.
    assert!((18..=19).contains(&top), "first inked row {top}");
}

#[test]
fn render_draws_png_images() {
    let probe = run(&[
        "render",
        &data("tiger.svg"),
        "-o",
        scratch("probe.png").to_str().unwrap(),
    ]);
    if probe.status.code() == Some(3) && !in_ci() {
        eprintln!("skipping: no GPU adapter");
        return;
    }
    assert!(
        probe.status.success(),
        "{}",
        String::from_utf8_lossy(&probe.stderr)
    );
    // The tiger's viewBox is square: 1024 × 1024 by default, the height from the
    // aspect when only the width is given.
    assert_eq!(
        png_size(&std::fs::read(scratch("probe.png")).unwrap()),
        (1024, 1024)
    );
    let out = scratch("tiger-levels.png");
    let r = run(&[
        "render",
        &data("tiger.svg"),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "300",
        "--stroke-width",
        "2",
        "--color-by",
        "level",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(png_size(&std::fs::read(&out).unwrap()), (300, 300));
    // JSON input: the bounds with a margin; both sides given.
    let json = scene_file();
    let out = scratch("scene.png");
    let r = run(&[
        "render",
        json.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--width",
        "200",
        "--height",
        "100",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(png_size(&std::fs::read(&out).unwrap()), (200, 100));
    // A side from the aspect keeps the 8-pixel margin on every side: a 1000 × 30
    // box is 1024 × 46 (1008 · 0.03 + 16; from the whole width, 31, the box was
    // shrunk into the 15 pixels between the margins and spanned half the width),
    // and it spans the width less the margins.
    let flat = scratch("flat.json");
    std::fs::write(
        &flat,
        r#"{"segments": [{"bezier": [[0, 0], [1000, 0]]}, {"bezier": [[1000, 0], [1000, 30]]},
            {"bezier": [[1000, 30], [0, 30]]}, {"bezier": [[0, 30], [0, 0]]}]}"#,
    )
    .unwrap();
    let r = run(&[
        "render",
        flat.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(png_size(&bytes), (1024, 46));
    let image = tiny_skia::Pixmap::decode_png(&bytes).unwrap();
    let inked: Vec<u32> = (0..image.height())
        .flat_map(|y| (0..image.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = image.pixel(x, y).unwrap();
            (p.red(), p.green(), p.blue()) != (255, 255, 255)
        })
        .map(|(x, _)| x)
        .collect();
    let (left, right) = (inked.iter().min().unwrap(), inked.iter().max().unwrap());
    // The box's sides at x = 12 and 1012 (scale 1: 1000 pixels centred in the
    // 1008 past the margin, 8 + 4). A 1-pixel stroke about x = 12 covers
    // [11.5, 12.5], so its leftmost inked column is 11 or (with no sample in
    // column 11's half) 12; about x = 1012, its rightmost is 1012 or 1011 (a
    // miter join at a corner reaches no farther out than the half width). With
    // the old rule the box spanned columns 261 to 762.
    assert!(
        (11..=12).contains(left) && (1011..=1012).contains(right),
        "{left}..{right}"
    );
    // A drawing too small for f32 pixels (1024 / 2e-37 is past f32's range) is
    // refused, naming the file and why; one that fits, at a pixel tolerance below
    // f32's range in its own units, names the file and the flag.
    let tiny = scratch("too-small.json");
    let refused = |points: &str, flags: &[&str]| {
        let segments = format!(r#"{{ "segments": [ {{ "bezier": {points} }} ] }}"#);
        std::fs::write(&tiny, segments).unwrap();
        let mut args = vec![
            "render",
            tiny.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ];
        args.extend(flags);
        let r = run(&args);
        let stderr = String::from_utf8_lossy(&r.stderr).into_owned();
        assert_eq!(r.status.code(), Some(2), "{stderr}");
        stderr
    };
    let stderr = refused("[[0, 0], [1e-37, 1e-37], [2e-37, 0]]", &[]);
    assert!(
        stderr.contains("too-small.json") && stderr.contains("too small to map"),
        "{stderr}"
    );
    let stderr = refused(
        "[[0, 0], [1e-30, 3e-30], [3e-30, 0]]",
        &["--tolerance", "1e-9"],
    );
    assert!(
        stderr.contains("too-small.json: --tolerance 1e-9 pixels at scale"),
        "{stderr}"
    );
    // tessellate writes PNG by --format or by the extension.
    let out = scratch("tessellated.png");
    let r = run(&[
        "tessellate",
        &data("tiger.svg"),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(png_size(&std::fs::read(&out).unwrap()).0, 1024);
    let r = run(&["tessellate", &data("tiger.svg"), "--format", "png"]);
    assert!(r.status.success());
    assert_eq!(png_size(&r.stdout).0, 1024);
    // Bad flags are exit 2, naming the flag, and write nothing.
    let none = scratch("never.png");
    for (flag, value) in [
        ("--width", "0"),
        ("--stroke-width", "-1"),
        ("--stroke-width", "2e6"),
        ("--tolerance", "0"),
        ("--height", "100000"),
    ] {
        let tiger = data("tiger.svg");
        let args = ["render", &tiger, "-o", none.to_str().unwrap(), flag, value];
        let r = run(&args);
        assert_eq!(r.status.code(), Some(2), "{flag} {value}");
        assert!(String::from_utf8_lossy(&r.stderr).contains(flag), "{flag}");
        assert!(!none.exists());
        // Checked before an adapter is looked for: a bad flag, not a missing GPU.
        let r = bin()
            .args(args)
            .env("WGPU_ADAPTER_NAME", "no such adapter")
            .output()
            .unwrap();
        assert_eq!(
            r.status.code(),
            Some(2),
            "{flag} {value}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    // A side derived from the other and the aspect is held to the same limit
    // (not cut to it): a 2:1 drawing 9,000 pixels high would be 17,984 wide
    // (2 · 8,984 and the margins).
    let wide = scratch("wide.json");
    std::fs::write(&wide, r#"{"segments": [{"bezier": [[0, 0], [200, 100]]}]}"#).unwrap();
    let r = run(&[
        "render",
        wide.to_str().unwrap(),
        "-o",
        none.to_str().unwrap(),
        "--height",
        "9000",
    ]);
    assert_eq!(r.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(stderr.contains("--width 17984 (from"), "{stderr}");
    assert!(!none.exists());
    let r = run(&[
        "tessellate",
        &data("tiger.svg"),
        "--format",
        "png",
        "--backend",
        "cpu",
    ]);
    assert_eq!(r.status.code(), Some(2));
}
