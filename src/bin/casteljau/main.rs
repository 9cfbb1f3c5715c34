//! The `casteljau` command line: parsing and wiring only.

use std::io::{IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand, ValueEnum};

mod output;

use casteljau::curve::continuity::classify_joint;
use casteljau::io::{self, Format, OutputInfo, Scene};
use casteljau::tessellate::gpu::{GpuTessellator, list_adapters};
use casteljau::{Segment, Subdivision, Tessellation, TessellationOptions, tessellate_cpu};

const AFTER_TESSELLATE: &str = "\
Examples:
  casteljau tessellate drawing.svg -o drawing.obj
  casteljau tessellate curves.json --tolerance 0.01 --subdivision exact --format json
  cat curves.json | casteljau tessellate - --backend cpu --join -o out.svg

Exit codes: 0 success; 1 an internal failure or a failed write (disk full, broken
pipe, closed stdout); 2 bad input, flags, environment (an unknown WGPU_BACKEND) or
output path, a tolerance f32 output cannot keep, or more vertices than
--max-vertices; 3 `--backend gpu` without a working adapter.

Outputs: a regular file (or a new one) is written to a temporary file beside it and
renamed into place (an existing file keeps its mode, a new one gets 0666 less the
umask; a symlink's target is replaced); stdout, devices and FIFOs are written
directly. SIGINT/SIGTERM remove the temporary file.";

#[derive(Parser)]
#[command(
    name = "casteljau",
    version,
    about = "Tessellate Bézier and Hermite curves into polylines with a guaranteed error bound, on the GPU (wgpu) or the CPU",
    after_help = "Run `casteljau <command> --help` for each command's flags and an example."
)]
struct Cli {
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// 2^L pieces per segment
    Pow2,
    /// ceil(sqrt(max|Q''| / (8·tol))) pieces per segment (lyon_geom's count)
    Exact,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Backend {
    /// The GPU when an adapter works, else the CPU (with a notice on stderr)
    Auto,
    /// The GPU; exit code 3 when no adapter works
    Gpu,
    /// The f64 CPU reference
    Cpu,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FormatArg {
    Json,
    Obj,
    Svg,
    Bin,
}

#[derive(clap::Args)]
struct TessellateArgs {
    /// Input file (.svg or .json), or `-` for stdin (JSON, or SVG when it starts with `<`)
    #[arg(default_value = "-")]
    input: String,
    /// Output file, or `-` for stdout
    #[arg(short, long, default_value = "-")]
    output: String,
    /// Largest distance between the curve and every chord of the output as written (f32), in input units (1.2e-38 to 3.4e38); a tolerance f32 coordinates cannot resolve for a segment is an error (exit 2)
    #[arg(long, default_value_t = 0.25, allow_negative_numbers = true)]
    tolerance: f64,
    /// Pieces per segment
    #[arg(long, value_enum, default_value_t = Mode::Pow2)]
    subdivision: Mode,
    /// Highest subdivision level (pow2: 2^L pieces; exact: at most 2^L); a segment needing more is an error
    #[arg(long, default_value_t = casteljau::DEFAULT_MAX_LEVEL)]
    max_level: u32,
    /// The most vertices the output may have (2^28 = 4 GiB of vec4): checked after counting, before any output is allocated; more is an error (exit 2) naming the total and the largest segments
    #[arg(long, default_value_t = casteljau::DEFAULT_MAX_VERTICES)]
    max_vertices: u64,
    /// Fail (exit 2) when the SVG reader drops or cuts short any element (non-finite coordinates, coordinates beyond f32 after the transforms, path data that stops parsing); without it they are counted on stderr
    #[arg(long)]
    strict: bool,
    /// Where to tessellate
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
    /// Output format [default: from OUTPUT's extension, else json]
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Merge segments of one path that meet end to start into one polyline (dropping the duplicate vertex)
    #[arg(long)]
    join: bool,
    /// Print counts, a histogram of levels and the time per phase on stderr
    #[arg(long)]
    stats: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Tessellate an SVG or JSON file into JSON, OBJ, SVG or binary
    #[command(after_help = AFTER_TESSELLATE)]
    Tessellate(TessellateArgs),
    /// Tessellate a built-in scene and write its outputs (JSON, OBJ, SVG, binary) into DIR
    #[command(after_help = "Example:\n  casteljau demo --out /tmp/demo")]
    Demo {
        /// Directory for the outputs (created if missing)
        #[arg(long, default_value = "casteljau-demo")]
        out: PathBuf,
        /// Where to tessellate
        #[arg(long, value_enum, default_value_t = Backend::Auto)]
        backend: Backend,
    },
    /// List the GPU adapters found, the one chosen and its limits
    #[command(after_help = "Example:\n  WGPU_BACKEND=vulkan casteljau info")]
    Info,
    /// Report the continuity (C0/C1/C2/G1/G2, or a gap) at each joint between consecutive segments of each path
    #[command(
        after_help = "Example:\n  casteljau analyze drawing.svg\n\nSegments are taken on consecutive unit parameter intervals."
    )]
    Analyze {
        /// Input file (.svg or .json), or `-` for stdin
        input: String,
        /// Relative tolerance of the comparisons (positions to the segments' size,
        /// derivatives to their magnitude, angles in radians); SVG coordinates are f32,
        /// so 1e-5 suits them
        #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
        relative: f64,
    },
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    message: String,
}

fn bad_input(message: impl Into<String>) -> Failure {
    Failure {
        code: 2,
        message: message.into(),
    }
}

fn other(message: impl Into<String>) -> Failure {
    Failure {
        code: 1,
        message: message.into(),
    }
}

fn main() -> ExitCode {
    output::capture_stdout();
    output::remove_temporary_files_on_signals();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let quiet = cli.quiet;
    let result = match cli.command {
        Command::Tessellate(args) => tessellate(&args, quiet),
        Command::Demo { out, backend } => demo(&out, backend, quiet),
        Command::Info => info(),
        Command::Analyze { input, relative } => analyze(&input, relative),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("casteljau: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

fn read_input(input: &str, strict: bool, quiet: bool) -> Result<Scene, Failure> {
    let (name, bytes) = if input == "-" {
        let mut bytes = Vec::new();
        std::io::stdin()
            .read_to_end(&mut bytes)
            .map_err(|e| bad_input(format!("stdin: {e}")))?;
        ("stdin".to_string(), bytes)
    } else {
        let bytes = std::fs::read(input).map_err(|e| bad_input(format!("{input}: {e}")))?;
        (input.to_string(), bytes)
    };
    // A UTF-8 byte order mark is skipped; gzip (SVGZ) is recognised by its magic.
    let bytes = bytes
        .strip_prefix(b"\xEF\xBB\xBF")
        .map(<[u8]>::to_vec)
        .unwrap_or(bytes);
    let gzip = bytes.starts_with(&[0x1f, 0x8b]);
    let is_svg = if input == "-" {
        gzip || bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'<')
    } else {
        match Path::new(input)
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
        {
            Some(e) if e == "svg" || e == "svgz" => true,
            Some(e) if e == "json" => false,
            _ => {
                return Err(bad_input(format!(
                    "{name}: unknown input type (expected .svg, .svgz or .json)"
                )));
            }
        }
    };
    let scene = if is_svg {
        io::read_svg(&bytes, true)
    } else {
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| bad_input(format!("{name}: not UTF-8: {e}")))?;
        io::read_json(text)
    };
    let scene = scene.map_err(|e| bad_input(format!("{name}: {e}")))?;
    // What the SVG reader leaves out is accounted for: an error with --strict, a
    // count on stderr without.
    if !scene.unread.is_empty() {
        let what = format!(
            "{name}: the SVG reader drops or cuts short {} element(s) (first: {})",
            scene.unread.len(),
            scene.unread[0]
        );
        if strict {
            return Err(bad_input(format!("{what}; --strict")));
        }
        if !quiet {
            eprintln!("casteljau: {what}");
        }
    }
    Ok(scene)
}

/// `WGPU_BACKEND`, when set, must name backends wgpu knows (it would ignore the
/// rest silently).
fn check_wgpu_backend() -> Result<(), Failure> {
    let Ok(value) = std::env::var("WGPU_BACKEND") else {
        return Ok(());
    };
    const KNOWN: [&str; 11] = [
        "vulkan", "vk", "dx12", "d3d12", "metal", "mtl", "opengl", "gles", "gl", "webgpu", "noop",
    ];
    for name in value.split(',') {
        let n = name.trim().to_ascii_lowercase();
        if !KNOWN.contains(&n.as_str()) {
            return Err(bad_input(format!(
                "WGPU_BACKEND={value}: unknown backend {name:?} (known: vulkan, metal, dx12, gl, webgpu)"
            )));
        }
    }
    Ok(())
}

/// A tessellation and what made it.
struct Run {
    tess: Tessellation,
    backend: &'static str,
    adapter: Option<String>,
    phases: Vec<(&'static str, Duration)>,
}

fn open_gpu(backend: Backend, quiet: bool) -> Result<Option<GpuTessellator>, Failure> {
    if backend != Backend::Cpu {
        check_wgpu_backend()?;
    }
    match backend {
        Backend::Cpu => Ok(None),
        Backend::Gpu => GpuTessellator::from_env().map(Some).map_err(|e| Failure {
            code: 3,
            message: format!("--backend gpu: {e}"),
        }),
        Backend::Auto => match GpuTessellator::from_env() {
            Ok(g) => Ok(Some(g)),
            Err(e) => {
                if !quiet {
                    eprintln!("casteljau: no GPU adapter ({e}); using the CPU");
                }
                Ok(None)
            }
        },
    }
}

/// Tessellates the scene on the GPU (or the CPU when `gpu` is `None`). With
/// `fallback` (`--backend auto`), a GPU refusal the CPU can serve — a segment
/// larger than a GPU buffer, a lost device, out of memory, a timeout — is said in
/// one line on stderr and the whole scene is tessellated on the CPU instead.
fn run(
    scene: &Scene,
    options: &TessellationOptions,
    gpu: Option<&GpuTessellator>,
    fallback: bool,
    name: &str,
    quiet: bool,
) -> Result<Run, Failure> {
    use casteljau::Error as E;
    let result = match run_with(scene, options, gpu, quiet) {
        Err(
            e @ (E::LimitExceeded(_)
            | E::DeviceLost(_)
            | E::GpuOutOfMemory(_)
            | E::Timeout { .. }
            | E::Gpu(_)
            | E::GpuValidation(_)),
        ) if fallback && gpu.is_some() => {
            if !quiet {
                eprintln!("casteljau: {name}: the GPU refused ({e}); using the CPU");
            }
            run_with(scene, options, None, quiet)
        }
        other_result => other_result,
    };
    result.map_err(|e| match e {
        E::Segment { .. }
        | E::LevelExceeded { .. }
        | E::ToleranceTooFine { .. }
        | E::VertexBudget { .. }
        | E::InvalidArgument(_) => bad_input(format!("{name}: {e}")),
        other_error => other(format!("{name}: {other_error}")),
    })
}

/// [`run`] on one backend, in slices; errors name input-wide segment indices and
/// count the vertices of the slices before.
fn run_with(
    scene: &Scene,
    options: &TessellationOptions,
    gpu: Option<&GpuTessellator>,
    quiet: bool,
) -> Result<Run, casteljau::Error> {
    // Large inputs go through in slices so that a progress bar can move; it is
    // shown only on a terminal, only after a second, and never with --quiet.
    const SLICE: usize = 1 << 18;
    let bar = indicatif::ProgressBar::hidden();
    bar.set_length(scene.segments.len() as u64);
    let show_bar = !quiet && std::io::stderr().is_terminal();
    let start = Instant::now();
    let mut tess = Tessellation::default();
    let mut phases = vec![
        ("upload", Duration::ZERO),
        ("count+scan", Duration::ZERO),
        ("emit", Duration::ZERO),
        ("readback", Duration::ZERO),
    ];
    for (k, slice) in scene.segments.chunks(SLICE).enumerate() {
        let base = k * SLICE;
        let used = tess.vertices.len() as u64;
        // The budget is the whole run's: each slice gets what the ones before left.
        let slice_options = options.with_max_vertices(options.max_vertices.saturating_sub(used));
        let offset = |e: casteljau::Error| match e.with_segment_offset(base) {
            casteljau::Error::VertexBudget {
                vertices, largest, ..
            } => casteljau::Error::VertexBudget {
                vertices: vertices + used,
                max_vertices: options.max_vertices,
                largest,
            },
            e => e,
        };
        let part = match gpu {
            Some(g) => {
                let (t, timings) = g.tessellate_timed(slice, &slice_options).map_err(offset)?;
                for (slot, d) in phases.iter_mut().zip([
                    timings.upload,
                    timings.count_scan,
                    timings.emit,
                    timings.readback,
                ]) {
                    slot.1 += d;
                }
                t
            }
            None => tessellate_cpu(slice, &slice_options).map_err(offset)?,
        };
        if tess.segments.is_empty() {
            // The first (for most inputs the only) slice is the result as it is.
            tess = part;
        } else {
            let total = used + part.vertices.len() as u64;
            if total > u32::MAX as u64 {
                return Err(casteljau::Error::LimitExceeded(format!(
                    "the input needs at least {total} vertices, more than a u32 index addresses ({})",
                    u32::MAX
                )));
            }
            let base = used as u32;
            tess.vertices.extend_from_slice(&part.vertices);
            tess.segments
                .extend(part.segments.iter().map(|r| casteljau::SegmentRange {
                    first: r.first + base,
                    ..*r
                }));
        }
        if show_bar && start.elapsed() > Duration::from_secs(1) && bar.is_hidden() {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        bar.inc(slice.len() as u64);
    }
    bar.finish_and_clear();
    if gpu.is_none() {
        phases = vec![("cpu tessellation", start.elapsed())];
    }
    Ok(Run {
        tess,
        backend: if gpu.is_some() { "gpu" } else { "cpu" },
        adapter: gpu.and_then(|g| g.context().adapter_info().map(|i| i.name.clone())),
        phases,
    })
}

fn options_from(args: &TessellateArgs) -> Result<TessellationOptions, Failure> {
    let options = TessellationOptions::new(args.tolerance)
        .map_err(|e| bad_input(format!("--tolerance: {e}")))?
        .with_subdivision(match args.subdivision {
            Mode::Pow2 => Subdivision::Pow2,
            Mode::Exact => Subdivision::Exact,
        });
    Ok(options
        .with_max_level(args.max_level)
        .map_err(|e| bad_input(format!("--max-level: {e}")))?
        .with_max_vertices(args.max_vertices))
}

fn output_format(args: &TessellateArgs) -> Format {
    match args.format {
        Some(FormatArg::Json) => Format::Json,
        Some(FormatArg::Obj) => Format::Obj,
        Some(FormatArg::Svg) => Format::Svg,
        Some(FormatArg::Bin) => Format::Bin,
        None => Path::new(&args.output)
            .extension()
            .and_then(|e| e.to_str())
            .and_then(Format::from_extension)
            .unwrap_or(Format::Json),
    }
}

fn write_output(
    w: &mut dyn Write,
    format: Format,
    scene: &Scene,
    run: &Run,
    options: &TessellationOptions,
    join: bool,
) -> std::io::Result<()> {
    let lines = io::polylines(scene, &run.tess, options, join);
    match format {
        Format::Json => io::write_json(
            w,
            &run.tess,
            &lines,
            &OutputInfo {
                options,
                backend: run.backend,
                adapter: run.adapter.as_deref(),
            },
        ),
        Format::Obj => io::write_obj(w, &run.tess, &lines),
        Format::Svg => io::write_svg(w, &run.tess, &lines, scene.view_box),
        Format::Bin => io::write_bin(w, &run.tess, &lines, options),
    }
}

/// Writes to `path` (see [`output::write_to`]): whole or not at all.
fn write_atomically(
    path: &str,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Failure> {
    output::write_to(path, write).map_err(|f| Failure {
        code: f.code,
        message: f.message,
    })
}

fn tessellate(args: &TessellateArgs, quiet: bool) -> Result<(), Failure> {
    let options = options_from(args)?;
    let t_read = Instant::now();
    let scene = read_input(&args.input, args.strict, quiet)?;
    let read_time = t_read.elapsed();
    let gpu = open_gpu(args.backend, quiet)?;
    let name = if args.input == "-" {
        "stdin"
    } else {
        args.input.as_str()
    };
    let run = run(
        &scene,
        &options,
        gpu.as_ref(),
        args.backend == Backend::Auto,
        name,
        quiet,
    )?;
    let t_write = Instant::now();
    let format = output_format(args);
    write_atomically(&args.output, |w| {
        write_output(w, format, &scene, &run, &options, args.join)
    })?;
    if args.stats && !quiet {
        print_stats(&scene, &run, &options, read_time, t_write.elapsed());
    }
    Ok(())
}

fn print_stats(
    scene: &Scene,
    run: &Run,
    options: &TessellationOptions,
    read: Duration,
    write: Duration,
) {
    let mut histogram = std::collections::BTreeMap::new();
    for r in &run.tess.segments {
        *histogram.entry(r.level).or_insert(0usize) += 1;
    }
    let paths = scene
        .paths
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    eprintln!(
        "segments: {}  paths: {}  vertices: {}  backend: {}{}",
        scene.segments.len(),
        paths,
        run.tess.vertices.len(),
        run.backend,
        run.adapter
            .as_deref()
            .map(|a| format!(" ({a})"))
            .unwrap_or_default()
    );
    let label = if options.subdivision == Subdivision::Pow2 {
        "levels"
    } else {
        "levels (2^L ≥ pieces)"
    };
    let hist: Vec<String> = histogram
        .iter()
        .map(|(l, n)| format!("L{l}: {n}"))
        .collect();
    eprintln!("{label}: {}", hist.join("  "));
    let mut phases = vec![("read", read)];
    phases.extend(run.phases.iter().copied());
    phases.push(("write", write));
    let text: Vec<String> = phases
        .iter()
        .map(|(n, d)| format!("{n} {:.2} ms", d.as_secs_f64() * 1e3))
        .collect();
    eprintln!("time: {}", text.join("  "));
}

/// The built-in scene: rings of Bézier curves of degrees 1–7 around the origin and
/// a field of 3D Hermite helices, about 4,000 segments.
fn demo_scene() -> Scene {
    use casteljau::{Bezier, Hermite};
    use glam::DVec3;
    let mut scene = Scene::default();
    let mut path = 0u32;
    for ring in 0..24 {
        let degree = 1 + ring % 7;
        let radius = 40.0 + 12.0 * ring as f64;
        let count = 96;
        for k in 0..count {
            let a0 = std::f64::consts::TAU * k as f64 / count as f64;
            let a1 = std::f64::consts::TAU * (k + 1) as f64 / count as f64;
            let points = (0..=degree)
                .map(|i| {
                    let f = i as f64 / degree as f64;
                    let a = a0 + (a1 - a0) * f;
                    let wobble = if i == 0 || i == degree {
                        0.0
                    } else {
                        8.0 * ((i % 2) as f64 * 2.0 - 1.0)
                    };
                    DVec3::new(
                        (radius + wobble) * a.cos(),
                        (radius + wobble) * a.sin(),
                        0.0,
                    )
                })
                .collect();
            scene
                .segments
                .push(Segment::Bezier(Bezier::new(points).expect("finite points")));
            scene.paths.push(path);
        }
        path += 1;
    }
    for strand in 0..16 {
        let (cx, cy) = (
            400.0 + 30.0 * (strand % 4) as f64,
            30.0 * (strand / 4) as f64,
        );
        for turn in 0..120 {
            let a0 = 0.5 * turn as f64;
            let a1 = a0 + 0.5;
            let point = |a: f64| DVec3::new(cx + 10.0 * a.cos(), cy + 10.0 * a.sin(), 2.0 * a);
            let tangent = |a: f64| DVec3::new(-10.0 * a.sin(), 10.0 * a.cos(), 2.0) * 0.5;
            scene.segments.push(Segment::Hermite(Hermite::new(
                point(a0),
                point(a1),
                tangent(a0),
                tangent(a1),
            )));
            scene.paths.push(path);
        }
        path += 1;
    }
    scene
}

fn demo(out: &Path, backend: Backend, quiet: bool) -> Result<(), Failure> {
    let start = Instant::now();
    let scene = demo_scene();
    let options = TessellationOptions::new(0.05).map_err(|e| other(e.to_string()))?;
    let gpu = open_gpu(backend, quiet)?;
    let run = run(
        &scene,
        &options,
        gpu.as_ref(),
        backend == Backend::Auto,
        "the demo scene",
        quiet,
    )?;
    let compute = start.elapsed();
    std::fs::create_dir_all(out).map_err(|e| other(format!("{}: {e}", out.display())))?;
    let mut written = Vec::new();
    for (name, format) in [
        ("demo.json", Format::Json),
        ("demo.obj", Format::Obj),
        ("demo.svg", Format::Svg),
        ("demo.bin", Format::Bin),
    ] {
        let path = out.join(name);
        let path_str = path.to_string_lossy().to_string();
        write_atomically(&path_str, |w| {
            write_output(w, format, &scene, &run, &options, true)
        })?;
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        written.push((path_str, size));
    }
    if !quiet {
        println!(
            "tessellated {} segments ({} Bézier of degrees 1-7, {} 3D Hermite) into {} vertices at tolerance {} on the {}{} in {:.1} ms",
            scene.segments.len(),
            scene
                .segments
                .iter()
                .filter(|s| matches!(s, Segment::Bezier(_)))
                .count(),
            scene
                .segments
                .iter()
                .filter(|s| matches!(s, Segment::Hermite(_)))
                .count(),
            run.tess.vertices.len(),
            options.tolerance,
            run.backend,
            run.adapter
                .as_deref()
                .map(|a| format!(" ({a})"))
                .unwrap_or_default(),
            compute.as_secs_f64() * 1e3
        );
        for (path, size) in written {
            println!("wrote {path} ({size} bytes)");
        }
        println!("total {:.1} ms", start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(())
}

fn info() -> Result<(), Failure> {
    check_wgpu_backend()?;
    let adapters = list_adapters();
    println!("adapters found ({}):", adapters.len());
    for a in &adapters {
        println!(
            "  {} ({:?}, {:?}, driver {} {})",
            a.name, a.backend, a.device_type, a.driver, a.driver_info
        );
    }
    match GpuTessellator::from_env() {
        Ok(gpu) => {
            let ctx = gpu.context();
            if let Some(i) = ctx.adapter_info() {
                println!("chosen: {} ({:?})", i.name, i.backend);
            }
            let l = ctx.device().limits();
            println!("limits:");
            println!(
                "  max_storage_buffer_binding_size: {}",
                l.max_storage_buffer_binding_size
            );
            println!("  max_buffer_size: {}", l.max_buffer_size);
            println!(
                "  max_compute_workgroups_per_dimension: {}",
                l.max_compute_workgroups_per_dimension
            );
            println!(
                "  max_compute_invocations_per_workgroup: {}",
                l.max_compute_invocations_per_workgroup
            );
            println!(
                "  max_compute_workgroup_storage_size: {}",
                l.max_compute_workgroup_storage_size
            );
            println!(
                "  max_storage_buffers_per_shader_stage: {}",
                l.max_storage_buffers_per_shader_stage
            );
            Ok(())
        }
        Err(e) => Err(Failure {
            code: 3,
            message: format!("no adapter can be opened: {e}"),
        }),
    }
}

fn analyze(input: &str, relative: f64) -> Result<(), Failure> {
    if !(relative.is_finite() && relative >= 0.0) {
        return Err(bad_input(format!(
            "--relative must be finite and ≥ 0, got {relative}"
        )));
    }
    let scene = read_input(input, false, false)?;
    // Every segment as the tessellators take it (degree, finite, within range), so
    // that `analyze` accepts what `tessellate` accepts (`tessellate` gets this
    // check, with the same message, from the tessellator itself).
    for (i, s) in scene.segments.iter().enumerate() {
        casteljau::tessellate::budget::prepare(s)
            .map_err(|e| bad_input(format!("{input}: segment {i}: {e}")))?;
    }
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut counts = std::collections::BTreeMap::new();
    for i in 1..scene.segments.len() {
        if scene.paths[i] != scene.paths[i - 1] {
            continue;
        }
        let joint = match (&scene.segments[i - 1], &scene.segments[i]) {
            (Segment::Bezier(a), Segment::Bezier(b)) => {
                classify_joint(a, b, [0.0, 1.0, 2.0], relative)
            }
            (Segment::Bezier(a), Segment::Hermite(b)) => {
                classify_joint(a, b, [0.0, 1.0, 2.0], relative)
            }
            (Segment::Hermite(a), Segment::Bezier(b)) => {
                classify_joint(a, b, [0.0, 1.0, 2.0], relative)
            }
            (Segment::Hermite(a), Segment::Hermite(b)) => {
                classify_joint(a, b, [0.0, 1.0, 2.0], relative)
            }
        }
        .map_err(|e| other(format!("segments {} and {i}: {e}", i - 1)))?;
        *counts.entry(joint.class).or_insert(0usize) += 1;
        let next = match joint.next_failure {
            Some(f) => format!(", next class fails by {f:.6e}"),
            None => String::new(),
        };
        writeln!(
            out,
            "path {} joint {}→{}: {}{}",
            scene.paths[i],
            i - 1,
            i,
            joint.class,
            next
        )
        .map_err(|e| other(format!("stdout: {e}")))?;
    }
    let summary: Vec<String> = counts.iter().map(|(c, n)| format!("{c}: {n}")).collect();
    writeln!(
        out,
        "joints: {}",
        if summary.is_empty() {
            "none".into()
        } else {
            summary.join(", ")
        }
    )
    .map_err(|e| other(format!("stdout: {e}")))?;
    Ok(())
}
