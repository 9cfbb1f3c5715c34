//! The `casteljau` command line: parsing and wiring only.

use std::io::{IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand, ValueEnum};

/// `eprintln!` that lets a failed write pass: a closed or full stderr ends no
/// run (a notice is not worth the output, nor a panic's exit code).
macro_rules! note {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// `writeln!` into a String (which cannot fail), for [`print_stdout`].
macro_rules! say {
    ($text:expr, $($arg:tt)*) => {{
        $text.push_str(&format!($($arg)*));
        $text.push('\n');
    }};
}

mod output;

use casteljau::curve::continuity::classify_joint;
use casteljau::io::{self, Format, Scene};
use casteljau::tessellate::gpu::{GpuTessellator, list_adapters};
use casteljau::{Segment, Subdivision, Tessellation, TessellationOptions, tessellate_cpu};

const AFTER_TESSELLATE: &str = "\
Examples:
  casteljau tessellate drawing.svg -o drawing.obj
  casteljau tessellate curves.json --tolerance 0.01 --subdivision exact --format json
  cat curves.json | casteljau tessellate - --backend cpu --join -o out.svg

Exit codes: 0 success; 1 an internal failure or a failed write (disk full, broken
pipe, closed stdout); 2 bad input, flags, environment (an unknown WGPU_BACKEND, a
missing or unwritable TMPDIR for a spool or spill file) or output path, a tolerance f32 output cannot keep, or more vertices than
--max-vertices; 3 `--backend gpu`, or PNG output, without a working adapter.

Outputs: a regular file (or a new one) is written to a temporary file beside it and
renamed into place (an existing file keeps its mode, a new one gets 0666 less the
umask; a symlink's target is replaced; the input file itself is refused, exit 2);
stdout (-, or /dev/stdout; another
descriptor's path is refused), devices and FIFOs are written directly, as the
input is read (an error in a later part of a large input leaves what was written
before it there; the exit code says). SIGINT, SIGTERM and SIGHUP remove the
temporary file (exit 130, 143, 129).";

const AFTER_RENDER: &str = "\
Examples:
  casteljau render drawing.svg -o drawing.png --width 800 --stroke-width 2
  casteljau render curves.json -o levels.png --color-by level

SVG input: its canvas (width × height, the viewBox mapped into it as a browser
does) fills the image, aspect kept, centred (transforms applied).
JSON input: its control points' bounds (the curves lie within them) with an
8-pixel margin (for a stroke wider than 3.5 pixels, twice its width and a pixel,
as far as a miter join reaches; at most a quarter of the smaller side given, or
of 1024), y pointing down as in SVG. Strokes: miter joins (limit 4)
between segments of one path that meet, butt caps. Needs a GPU adapter
(lavapipe will do); exit code 3 without one.";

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
    /// Pieces placed where the curve bends, each checked; the tolerance is then the Hausdorff distance between each segment and its polyline
    Adaptive,
}

impl Mode {
    fn subdivision(self) -> Subdivision {
        match self {
            Mode::Pow2 => Subdivision::Pow2,
            Mode::Exact => Subdivision::Exact,
            Mode::Adaptive => Subdivision::Adaptive,
        }
    }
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
    /// An image of the polylines, stroked 1 pixel wide, 1024 pixels wide (less for a drawing more than about 16 times taller than wide; on the GPU)
    Png,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ColorBy {
    /// One colour
    None,
    /// Each segment by its level L, with a legend in the emptiest corner (in
    /// every mode the pow2 level: pow2 mode's 2^L pieces, not exact or adaptive
    /// mode's count)
    Level,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Input file (.svg, .svgz or .json; any other name is read as stdin is), or `-` for stdin (JSON, or SVG when it starts with `<` or is gzipped)
    input: String,
    /// Output PNG file, or `-` for stdout
    #[arg(short, long)]
    output: String,
    /// Image width in pixels, 1 to 16384 [default: 1024 (less for a drawing more than about 16 times taller than wide), or from --height and the drawing's aspect]
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels, 1 to 16384 [default: from the width and the drawing's aspect]
    #[arg(long)]
    height: Option<u32>,
    /// Stroke width in output pixels, above 0 and at most 1048576 (2^20)
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    stroke_width: f32,
    /// Tolerance in output pixels (the polylines are within it of the curves)
    #[arg(long, default_value_t = 0.25, allow_negative_numbers = true)]
    tolerance: f64,
    /// Subdivision mode
    #[arg(long, value_enum, default_value_t = Mode::Pow2)]
    subdivision: Mode,
    /// Colour the strokes
    #[arg(long, value_enum, default_value_t = ColorBy::None)]
    color_by: ColorBy,
}

#[derive(clap::Args)]
struct TessellateArgs {
    /// Input file (.svg, .svgz or .json; any other name is read as stdin is), or `-` for stdin (JSON, or SVG when it starts with `<` or is gzipped)
    #[arg(default_value = "-")]
    input: String,
    /// Output file, or `-` for stdout
    #[arg(short, long, default_value = "-")]
    output: String,
    /// Largest distance between the curve and every chord of the output as written (f32), in the input's units (for SVG the canvas's: its viewBox mapped onto width × height) (1.2e-38 to 3.4e38): at the same parameter in pow2 and exact mode, the Hausdorff distance in adaptive mode; a tolerance f32 coordinates cannot resolve for a segment is an error (exit 2)
    #[arg(long, default_value_t = 0.25, allow_negative_numbers = true)]
    tolerance: f64,
    /// Pieces per segment
    #[arg(long, value_enum, default_value_t = Mode::Pow2)]
    subdivision: Mode,
    /// Highest subdivision level, 0 to 24 (pow2: 2^L pieces; exact and adaptive: at most 2^L); a segment needing more is an error
    #[arg(long, default_value_t = casteljau::DEFAULT_MAX_LEVEL)]
    max_level: u32,
    /// The most vertices the tessellation may have (2^28 = 4 GiB of vec4; before --join merges shared end points): checked after counting, before any output is allocated; more is an error (exit 2) naming the total and the largest segments
    #[arg(long, default_value_t = casteljau::DEFAULT_MAX_VERTICES)]
    max_vertices: u64,
    /// Fail (exit 2) when the SVG reader drops or cuts short any element (non-finite coordinates, coordinates beyond f32 after the transforms, path data that stops parsing); without it they are counted on stderr. Text and images, which give no curves, are counted on stderr either way
    #[arg(long)]
    strict: bool,
    /// Where to tessellate
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
    /// Output format [default: from OUTPUT's extension, else json]
    #[arg(long, value_enum)]
    format: Option<FormatArg>,
    /// Merge segments of one path that meet end to start (the same point in f32, as the vertices are written) into one polyline (dropping the duplicate vertex)
    #[arg(long)]
    join: bool,
    /// Print counts (segments, paths as runs of consecutive segments of one path, vertices tessellated and, with --join, written), a histogram of levels, the time per phase and the peak memory on stderr (--quiet silences them too)
    #[arg(long)]
    stats: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Tessellate an SVG or JSON file into JSON, OBJ, SVG, binary or PNG
    #[command(after_help = AFTER_TESSELLATE)]
    Tessellate(TessellateArgs),
    /// Draw an SVG or JSON file's curves, tessellated and stroked on the GPU, into a PNG image
    #[command(after_help = AFTER_RENDER)]
    Render(RenderArgs),
    /// Tessellate a built-in scene and write its outputs (JSON, OBJ, SVG, binary, PNG) into DIR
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
        /// Input file (.svg, .svgz or .json; any other name is read as stdin is), or `-` for stdin (JSON, or SVG when it starts with `<` or is gzipped)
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

/// Writes `text` to stdout: a closed stdout, a closed pipe or a full device is a
/// failure (exit 1), as a failed write of the output is.
fn print_stdout(text: &str) -> Result<(), Failure> {
    if output::stdout_closed() {
        return Err(other("stdout is closed: the output would be lost"));
    }
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| other(format!("stdout: {e}")))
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
            // (`--help` or `--version` that cannot be written, or that would be
            // lost, is a failed write.)
            if code == 0 && output::stdout_closed() {
                note!("casteljau: stdout is closed: the output would be lost");
                return ExitCode::from(1);
            }
            if e.print().is_err() && code == 0 {
                return ExitCode::from(1);
            }
            return ExitCode::from(code);
        }
    };
    let quiet = cli.quiet;
    let result = match cli.command {
        Command::Tessellate(args) => tessellate(&args, quiet),
        Command::Render(args) => render(&args, quiet),
        Command::Demo { out, backend } => demo(&out, backend, quiet),
        Command::Info => info(),
        Command::Analyze { input, relative } => analyze(&input, relative, quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            note!("casteljau: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// Segments a tessellation reads per slice: memory holds a few slices, whatever the
/// size of the input.
const SLICE: usize = 1 << 16;

/// An opened input: an SVG scene (usvg reads the whole document), or a JSON
/// reader whose segments are read a slice at a time.
enum Input {
    Scene(Scene),
    Json(Box<dyn Read + Send>),
}

/// Counts the bytes read through it, for the progress bar.
struct Counted<R> {
    inner: R,
    count: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl<R: Read> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count
            .fetch_add(n as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(n)
    }
}

/// Opens `input` (`-` for stdin): its display name, the input, and its size in
/// bytes when it is a file. A UTF-8 byte order mark is skipped; gzip (SVGZ) is
/// recognised by its magic on stdin; SVG is read whole here, JSON later.
fn open_input(
    input: &str,
    strict: bool,
    quiet: bool,
    consumed: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> Result<(String, Input, Option<u64>), Failure> {
    let (name, raw, size): (String, Box<dyn Read + Send>, Option<u64>) = if input == "-" {
        (input_name(input).into(), Box::new(std::io::stdin()), None)
    } else {
        let file = std::fs::File::open(input).map_err(|e| bad_input(format!("{input}: {e}")))?;
        let meta = file
            .metadata()
            .map_err(|e| bad_input(format!("{input}: {e}")))?;
        if meta.is_dir() {
            return Err(bad_input(format!("{input}: is a directory")));
        }
        (
            input.into(),
            Box::new(file),
            meta.is_file().then_some(meta.len()),
        )
    };
    let fail = |e: std::io::Error| bad_input(format!("{name}: {e}"));
    let mut raw = std::io::BufReader::with_capacity(
        1 << 20,
        Counted {
            inner: raw,
            count: consumed,
        },
    );
    // The first bytes, up to the first that is not white space (a BOM dropped).
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    loop {
        if raw.read(&mut byte).map_err(fail)? == 0 {
            break;
        }
        head.push(byte[0]);
        if head == b"\xEF\xBB\xBF" {
            head.clear();
            continue;
        }
        if !byte[0].is_ascii_whitespace() && !b"\xEF\xBB\xBF".starts_with(&head) {
            break;
        }
    }
    // By the extension where it is one of ours, else by the content, as stdin.
    let first = head.iter().find(|b| !b.is_ascii_whitespace()).copied();
    let extension = Path::new(input)
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    // (`-` has no extension: stdin is typed by its content.)
    let is_svg = match extension.as_deref() {
        Some("svg" | "svgz") => true,
        Some("json") => false,
        _ => first == Some(b'<') || first == Some(0x1f),
    };
    // (JSON never starts with 0x1f; gzip does, and is read as SVGZ only where the
    // name or stdin's content says SVG.)
    if !is_svg && first == Some(0x1f) {
        return Err(bad_input(format!(
            "{name}: starts with byte 0x1f, as gzip does: JSON input is read uncompressed \
             (gunzip it first; a gzipped SVG is read from a .svgz file, or from stdin)"
        )));
    }
    let mut reader = std::io::Cursor::new(head).chain(raw);
    if !is_svg {
        return Ok((name, Input::Json(Box::new(reader)), size));
    }
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes).map_err(fail)?;
    let scene = io::read_svg(&bytes, true).map_err(|e| {
        // (Gzip is taken as SVGZ whatever it holds: say so where it held no SVG.)
        let gzip = if bytes.starts_with(&[0x1f, 0x8b]) {
            " (gzipped input is read as SVGZ)"
        } else {
            ""
        };
        bad_input(format!("{name}: {e}{gzip}"))
    })?;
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
            note!("casteljau: {what}");
        }
    }
    // Text and images give no curves: said, never an error (they are not bad data).
    if !scene.left_out.is_empty() && !quiet {
        note!(
            "casteljau: {name}: {} text or image element(s) left out: the SVG reader takes the curves of paths and shapes only (first: {})",
            scene.left_out.len(),
            scene.left_out[0]
        );
    }
    Ok((name, Input::Scene(scene), size))
}

/// A whole input in memory (`analyze`).
fn read_input(input: &str, strict: bool, quiet: bool) -> Result<Scene, Failure> {
    let (name, opened, _) = open_input(input, strict, quiet, Default::default())?;
    let scene = match opened {
        Input::Scene(scene) => scene,
        Input::Json(reader) => {
            let mut scene = Scene::default();
            io::read_json_slices(reader, SLICE, |part| {
                scene.segments.extend(part.segments);
                scene.paths.extend(part.paths);
                Ok(())
            })
            .map_err(|e| bad_input(format!("{name}: {e}")))?;
            scene
        }
    };
    if scene.segments.is_empty() && !quiet {
        note_no_curves(&name);
    }
    Ok(scene)
}

/// The notice for an input without a curve (not an error: an empty drawing is
/// one), so that an empty output is not taken for a silent failure.
fn note_no_curves(name: &str) {
    note!("casteljau: {name}: no curves in the input");
}

/// `WGPU_BACKEND`, when set (and not empty, which is taken as unset), must name
/// backends wgpu knows (it would ignore the rest silently).
fn check_wgpu_backend() -> Result<(), Failure> {
    let Ok(value) = std::env::var("WGPU_BACKEND") else {
        return Ok(());
    };
    if value.trim().is_empty() {
        return Ok(());
    }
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
                    note!("casteljau: no GPU adapter ({e}); using the CPU");
                }
                Ok(None)
            }
        },
    }
}

/// What an option's value is refused for: the library's message, without its
/// "invalid argument: " (the flag is named instead).
fn argument(e: casteljau::Error) -> String {
    match e {
        casteljau::Error::InvalidArgument(why) => why,
        e => e.to_string(),
    }
}

/// "1 segment", "2 segments".
fn counted(n: usize, noun: &str) -> String {
    format!("{n} {noun}{}", if n == 1 { "" } else { "s" })
}

/// "; segments FIRST to LAST all allow tolerances just above FINEST UNIT", the
/// tolerance that does for all of them, for an error that names the first
/// segment that fails (nothing for one segment: the error says it).
fn all_allow(first: usize, last: usize, finest: f64, unit: &str) -> String {
    if first == last {
        return String::new();
    }
    let finest = casteljau::Readable(finest);
    format!("; segments {first} to {last} all allow tolerances just above {finest}{unit}")
}

/// The finest tolerance that each of `segments` keeps within
/// `options.max_level`, it and every coarser one
/// ([`casteljau::finest_tolerance_within`]; the f32 bound alone, [`finest_of`],
/// may need a level no max_level allows). `None` for an invalid segment.
fn keeps_from(segments: &[Segment], options: &TessellationOptions) -> Option<f64> {
    let mut finest = 0.0f64;
    for s in segments {
        let t = casteljau::finest_tolerance_within(s, options.subdivision, options.max_level);
        finest = finest.max(t.ok()?);
    }
    Some(finest)
}

/// Positive, finite `x` rounded up to four significant digits: the f64 that its
/// decimal reads as (so that it prints as those digits), never below `x`.
fn four_digits_up(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return x;
    }
    let e = x.log10().floor() as i32 - 3;
    // From one below the quotient's ceiling (which the division's rounding may
    // put one above: 1e-5 / 1e-9), the least whose decimal is not below x.
    let mut digits = ((x / 10f64.powi(e)).ceil() as u64).saturating_sub(1);
    loop {
        let v: f64 = format!("{digits}e{e}").parse().unwrap_or(f64::INFINITY);
        if v >= x {
            return v;
        }
        digits += 1;
    }
}

/// "; at max_level L, segments FIRST to LAST all keep tolerances of T UNIT or
/// more" ([`keeps_from`] of `segments` scaled by `scale`, to four digits rounded
/// up: [`four_digits_up`]; "at max_level L" where `level_named`, the user's
/// flag; in adaptive mode, that a placement may keep finer ones), for the errors
/// that a finer tolerance, or a lower max_level, gives.
fn keep_hint(
    (first, last): (usize, usize),
    segments: &[Segment],
    options: &TessellationOptions,
    (scale, unit): (f64, &str),
    level_named: bool,
) -> String {
    let Some(finest) = keeps_from(segments, options) else {
        return String::new();
    };
    // Four digits rounded up, in the unit named: read back (and divided back into
    // the drawing's units, as render does) it is kept.
    let mut keeps = four_digits_up(finest * scale);
    while keeps / scale < finest {
        keeps = four_digits_up(f64::from_bits(keeps.to_bits() + 1));
    }
    let keeps = casteljau::Readable(keeps);
    let at = if level_named {
        format!("at max_level {}, ", options.max_level)
    } else {
        String::new()
    };
    // In adaptive mode the figure is its uniform count's (never more pieces than
    // a placement's): a placement may keep a finer tolerance too.
    let finer = if options.subdivision == Subdivision::Adaptive {
        " (adaptive placement may keep some finer ones)"
    } else {
        ""
    };
    if first == last {
        return format!("; {at}it keeps tolerances of {keeps}{unit} or more{finer}");
    }
    format!("; {at}segments {first} to {last} all keep tolerances of {keeps}{unit} or more{finer}")
}

/// The finest tolerance that every one of `segments` allows in `subdivision`.
fn finest_of(segments: &[Segment], subdivision: Subdivision) -> f64 {
    segments
        .iter()
        .filter_map(|s| casteljau::finest_tolerance(s, subdivision).ok())
        .fold(0.0, f64::max)
}

/// Tessellates an input slice by slice, on the GPU (or the CPU when there is
/// none), keeping the run's vertex budget, input-wide segment indices in errors,
/// and what `--stats` prints.
struct Runner<'a> {
    options: &'a TessellationOptions,
    gpu: Option<&'a GpuTessellator>,
    /// `--backend auto`: a GPU refusal the CPU can serve — a segment larger than a
    /// GPU buffer, a lost device, out of memory, a timeout — is said in one line
    /// on stderr, and that slice and the rest go to the CPU.
    fallback: bool,
    name: &'a str,
    quiet: bool,
    /// Segments and vertices of the slices before.
    segments: usize,
    vertices: u64,
    ran_gpu: bool,
    ran_cpu: bool,
    adapter: Option<String>,
    levels: std::collections::BTreeMap<u32, usize>,
    /// The largest segments of the slices before (input-wide index, vertices),
    /// for a vertex-budget error in a later slice, which names the input's
    /// largest, not only its own slice's.
    largest: Vec<(usize, u32)>,
    /// Runs of consecutive segments of one path, and the last segment's path.
    paths: usize,
    last_path: Option<u32>,
    phases: Vec<(&'static str, Duration)>,
}

impl<'a> Runner<'a> {
    fn new(
        options: &'a TessellationOptions,
        gpu: Option<&'a GpuTessellator>,
        fallback: bool,
        name: &'a str,
        quiet: bool,
    ) -> Self {
        Runner {
            options,
            gpu,
            fallback,
            name,
            quiet,
            segments: 0,
            vertices: 0,
            ran_gpu: false,
            ran_cpu: false,
            adapter: gpu.and_then(|g| g.context().adapter_info().map(|i| i.name.clone())),
            levels: Default::default(),
            largest: Vec::new(),
            paths: 0,
            last_path: None,
            phases: [
                "upload",
                "count+scan",
                "emit",
                "readback",
                "cpu tessellation",
            ]
            .map(|p| (p, Duration::ZERO))
            .to_vec(),
        }
    }

    /// The next slice: `segments` with their `paths`.
    fn tessellate(&mut self, segments: &[Segment], paths: &[u32]) -> Result<Tessellation, Failure> {
        use casteljau::Error as E;
        let result = match self.run_with(segments, self.gpu) {
            Err(
                e @ (E::LimitExceeded(_)
                | E::DeviceLost(_)
                | E::GpuOutOfMemory(_)
                | E::Timeout { .. }
                | E::Gpu(_)
                | E::GpuValidation(_)),
            ) if self.fallback && self.gpu.is_some() => {
                if !self.quiet {
                    note!(
                        "casteljau: {}: the GPU refused ({e}); using the CPU for the rest",
                        self.name
                    );
                }
                self.gpu = None;
                self.run_with(segments, None)
            }
            other_result => other_result,
        };
        let tess = result.map_err(|e| match e {
            // The tolerance that would do for the input up to the end of this
            // slice, not only for its first segment that fails: the slices before
            // kept this tolerance, so this slice's finest is theirs too.
            E::ToleranceTooFine { .. } => {
                let finest = finest_of(segments, self.options.subdivision);
                let last = self.segments + segments.len() - 1;
                bad_input(format!(
                    "{}: {e}{}{}",
                    self.name,
                    all_allow(0, last, finest, ""),
                    keep_hint((0, last), segments, self.options, (1.0, ""), true),
                ))
            }
            // The tolerance that the max_level allows, for the input so far.
            E::LevelExceeded { .. } => {
                let last = self.segments + segments.len() - 1;
                bad_input(format!(
                    "{}: {e}{}",
                    self.name,
                    keep_hint((0, last), segments, self.options, (1.0, ""), true),
                ))
            }
            // A full slice may have more after it, which the count did not reach.
            E::VertexBudget { .. } if segments.len() == SLICE => bad_input(format!(
                "{}: {e}; counted through segment {} only (the input needs at least that many)",
                self.name,
                self.segments + segments.len() - 1
            )),
            E::Segment { .. } | E::VertexBudget { .. } | E::InvalidArgument(_) => {
                bad_input(format!("{}: {e}", self.name))
            }
            other_error => other(format!("{}: {other_error}", self.name)),
        })?;
        let counts = tess.segments.iter().enumerate();
        self.largest = casteljau::tessellate::largest(
            self.largest
                .iter()
                .copied()
                .chain(counts.map(|(i, r)| (self.segments + i, r.count))),
        );
        self.segments += segments.len();
        self.vertices += tess.vertices.len() as u64;
        for r in &tess.segments {
            *self.levels.entry(r.level).or_insert(0) += 1;
        }
        for &p in paths {
            if self.last_path != Some(p) {
                self.paths += 1;
                self.last_path = Some(p);
            }
        }
        Ok(tess)
    }

    /// One slice on one backend; errors name input-wide segment indices and count
    /// the vertices of the slices before.
    fn run_with(
        &mut self,
        segments: &[Segment],
        gpu: Option<&GpuTessellator>,
    ) -> Result<Tessellation, casteljau::Error> {
        let (base, used, max) = (self.segments, self.vertices, self.options.max_vertices);
        // The budget is the whole run's: each slice gets what the ones before left.
        let options = self.options.with_max_vertices(max.saturating_sub(used));
        let before = &self.largest;
        let offset = |e: casteljau::Error| match e.with_segment_offset(base) {
            casteljau::Error::VertexBudget {
                vertices, largest, ..
            } => casteljau::Error::VertexBudget {
                vertices: vertices + used,
                max_vertices: max,
                largest: casteljau::tessellate::largest(before.iter().copied().chain(largest)),
            },
            e => e,
        };
        match gpu {
            Some(g) => {
                let (t, timings) = g.tessellate_timed(segments, &options).map_err(offset)?;
                for (slot, d) in self.phases.iter_mut().zip([
                    timings.upload,
                    timings.count_scan,
                    timings.emit,
                    timings.readback,
                ]) {
                    slot.1 += d;
                }
                self.ran_gpu = true;
                Ok(t)
            }
            None => {
                let start = Instant::now();
                let t = tessellate_cpu(segments, &options).map_err(offset)?;
                self.phases[4].1 += start.elapsed();
                self.ran_cpu = true;
                Ok(t)
            }
        }
    }

    /// What the JSON trailer names: `"gpu"`, `"cpu"`, or `"gpu+cpu"` after a
    /// fallback part way.
    fn backend(&self) -> &'static str {
        match (self.ran_gpu, self.ran_cpu) {
            (true, true) => "gpu+cpu",
            (true, false) => "gpu",
            (false, true) => "cpu",
            (false, false) if self.gpu.is_some() => "gpu",
            (false, false) => "cpu",
        }
    }

    /// The adapter's name when the GPU took part (or would have, for an empty
    /// input).
    fn adapter(&self) -> Option<&str> {
        let used = self.ran_gpu || (!self.ran_cpu && self.gpu.is_some());
        self.adapter.as_deref().filter(|_| used)
    }
}

fn options_from(args: &TessellateArgs) -> Result<TessellationOptions, Failure> {
    let options = TessellationOptions::new(args.tolerance)
        .map_err(|e| bad_input(format!("--tolerance: {}", argument(e))))?
        .with_subdivision(args.subdivision.subdivision());
    Ok(options
        .with_max_level(args.max_level)
        .map_err(|e| bad_input(format!("--max-level: {}", argument(e))))?
        .with_max_vertices(args.max_vertices))
}

/// The output format; `None` for PNG.
fn output_format(args: &TessellateArgs, quiet: bool) -> Option<Format> {
    match args.format {
        Some(FormatArg::Json) => Some(Format::Json),
        Some(FormatArg::Obj) => Some(Format::Obj),
        Some(FormatArg::Svg) => Some(Format::Svg),
        Some(FormatArg::Bin) => Some(Format::Bin),
        Some(FormatArg::Png) => None,
        None => {
            let extension = Path::new(&args.output)
                .extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            if extension.as_deref() == Some("png") {
                return None;
            }
            let format = extension.as_deref().and_then(Format::from_extension);
            if let (None, Some(e), false) = (format, &extension, quiet) {
                note!(
                    "casteljau: {}: unknown extension .{e}, writing JSON (--format names another)",
                    args.output
                );
            }
            Some(format.unwrap_or(Format::Json))
        }
    }
}

fn tessellate(args: &TessellateArgs, quiet: bool) -> Result<(), Failure> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    let options = options_from(args)?;
    output::refuse_input_as_output(&args.input, &args.output)?;
    let Some(format) = output_format(args, quiet) else {
        output::refuse_binary_on_terminal(&args.output, "PNG output")?;
        return tessellate_png(args, &options, quiet);
    };
    if format == Format::Bin {
        output::refuse_binary_on_terminal(&args.output, "the binary format")?;
    }
    let t_read = Instant::now();
    let consumed = Arc::new(AtomicU64::new(0));
    let (name, input, size) = open_input(&args.input, args.strict, quiet, consumed.clone())?;
    let mut read_time = t_read.elapsed();
    let gpu = open_gpu(args.backend, quiet)?;
    let mut run = Runner::new(
        &options,
        gpu.as_ref(),
        args.backend == Backend::Auto,
        &name,
        quiet,
    );
    let view_box = match &input {
        Input::Scene(scene) => scene.view_box,
        Input::Json(_) => None,
    };
    let header = io::Header {
        options: &options,
        join: args.join,
        view_box,
    };
    // A progress bar, on a terminal only, after a second, never with --quiet:
    // segments for SVG, bytes read for a JSON file.
    let bar = indicatif::ProgressBar::hidden();
    let show_bar = !quiet && std::io::stderr().is_terminal();
    let started = Instant::now();
    let progress = |position: u64| {
        if show_bar && started.elapsed() > Duration::from_secs(1) && bar.is_hidden() {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        bar.set_position(position);
    };
    let mut write_time = Duration::ZERO;
    let mut written = 0;
    let seek = io::Writer::<output::Out>::needs_seek(format, &header);
    output::write_to(&args.output, seek, |w| {
        // The writer (and its header) starts with the first slice tessellated, so
        // that input refused at its start writes nothing, to stdout too.
        let mut sink = Some(w);
        let mut writer = None;
        macro_rules! opened {
            () => {
                if let Some(w) = sink.take() {
                    let t = Instant::now();
                    writer = Some(io::Writer::new(w, format, &header)?);
                    write_time += t.elapsed();
                }
            };
        }
        match input {
            Input::Scene(scene) => {
                bar.set_length(scene.segments.len() as u64);
                for (segments, paths) in scene.segments.chunks(SLICE).zip(scene.paths.chunks(SLICE))
                {
                    let tess = run.tessellate(segments, paths)?;
                    opened!();
                    let t = Instant::now();
                    if let Some(writer) = writer.as_mut() {
                        writer.write_slice(segments, paths, &tess)?;
                    }
                    write_time += t.elapsed();
                    progress(run.segments as u64);
                }
            }
            Input::Json(reader) => {
                if let Some(size) = size {
                    bar.set_length(size);
                }
                // The reader runs on its own thread, a slice ahead of the
                // tessellation and the writing.
                let (tx, rx) = std::sync::mpsc::sync_channel::<Scene>(1);
                let reading = std::thread::spawn(move || {
                    let start = Instant::now();
                    let mut waited = Duration::ZERO;
                    let result = io::read_json_slices(reader, SLICE, |part| {
                        let t = Instant::now();
                        let sent = tx.send(part);
                        waited += t.elapsed();
                        sent.map_err(|_| casteljau::io::InputError("stopped".into()))
                    });
                    (result, start.elapsed().saturating_sub(waited))
                });
                for part in rx {
                    let tess = run.tessellate(&part.segments, &part.paths)?;
                    opened!();
                    let t = Instant::now();
                    if let Some(writer) = writer.as_mut() {
                        writer.write_slice(&part.segments, &part.paths, &tess)?;
                    }
                    write_time += t.elapsed();
                    progress(consumed.load(Ordering::Relaxed));
                }
                let (result, time) = reading
                    .join()
                    .map_err(|_| other(format!("{name}: the JSON reader panicked")))?;
                read_time += time;
                result.map_err(|e| bad_input(format!("{name}: {e}")))?;
            }
        }
        bar.finish_and_clear();
        // (An input of no segments opens it here.)
        opened!();
        let t = Instant::now();
        if let Some(writer) = writer {
            written = writer.vertices();
            writer.finish(&io::Trailer {
                backend: run.backend(),
                adapter: run.adapter(),
            })?;
        }
        write_time += t.elapsed();
        Ok(())
    })?;
    if run.segments == 0 && !quiet {
        note_no_curves(run.name);
    }
    if args.stats && !quiet {
        print_stats(&run, args.join.then_some(written), read_time, write_time);
    }
    Ok(())
}

/// `tessellate --format png`: the whole input tessellated at the given
/// tolerance (in data units) on the GPU, stroked 1 pixel wide, 1024 pixels wide.
fn tessellate_png(
    args: &TessellateArgs,
    options: &TessellationOptions,
    quiet: bool,
) -> Result<(), Failure> {
    if args.backend == Backend::Cpu {
        return Err(bad_input(
            "PNG output (--format png, or an output ending in .png) is drawn on the GPU; --backend cpu cannot write it",
        ));
    }
    if args.join && !quiet {
        note!("casteljau: --join does not apply to PNG output (paths are joined when stroked)");
    }
    if args.stats && !quiet {
        note!("casteljau: --stats does not apply to PNG output");
    }
    let scene = read_input(&args.input, args.strict, quiet)?;
    let gpu = render_gpu()?;
    let drawing = Drawing {
        width: None,
        height: None,
        stroke_width: 1.0,
        pixel_tolerance: None,
        options: *options,
        color_by_level: false,
    };
    let image = drawing.render(&gpu, &scene, input_name(&args.input))?;
    write_png(&args.output, &image)
}

/// How messages name an input: its path, or stdin for `-`.
fn input_name(input: &str) -> &str {
    if input == "-" { "stdin" } else { input }
}

/// The GPU for drawing: exit code 3 without one.
fn render_gpu() -> Result<GpuTessellator, Failure> {
    check_wgpu_backend()?;
    GpuTessellator::from_env().map_err(|e| Failure {
        code: 3,
        message: format!("drawing needs a GPU adapter: {e}"),
    })
}

/// How a scene is drawn.
struct Drawing {
    width: Option<u32>,
    height: Option<u32>,
    stroke_width: f32,
    /// The tolerance in output pixels (`None`: `options.tolerance` as given, in
    /// data units).
    pixel_tolerance: Option<f64>,
    options: TessellationOptions,
    color_by_level: bool,
}

/// The most pixels on one side of an image.
const MAX_SIDE: u32 = 16384;

/// The pixels left around a JSON drawing on every side (its control points'
/// bounds fitted within them), for strokes up to 3.5 pixels wide.
const JSON_MARGIN: u32 = 8;

/// The margin around a JSON drawing drawn with `style`: [`JSON_MARGIN`], or for a
/// wider stroke as far as its miter joins may reach past the curves (the miter
/// limit times half the width) and a pixel, at most a quarter of `side` (the
/// smaller side given, else the default width), so that the drawing keeps half the
/// image (a wider stroke is cut at the image's edge).
fn json_margin(style: &casteljau::render::StrokeStyle, side: u32) -> u32 {
    let reach = f64::from(style.miter_limit.max(1.0)) * f64::from(style.width) / 2.0;
    let wanted = (reach.ceil() + 1.0).min(f64::from(u32::MAX)) as u32;
    wanted.min(side / 4).max(JSON_MARGIN)
}

/// An image side in pixels (`derived`: how it came from the other).
fn check_side(flag: &str, v: u32, derived: &str) -> Result<(), Failure> {
    if v == 0 || v > MAX_SIDE {
        return Err(bad_input(format!(
            "{flag} {v}{derived}: must be 1 to {MAX_SIDE} pixels"
        )));
    }
    Ok(())
}

fn check_stroke_width(width: f32) -> Result<(), Failure> {
    use casteljau::render::MAX_STROKE_WIDTH;
    if !(width > 0.0 && width <= MAX_STROKE_WIDTH) {
        return Err(bad_input(format!(
            "--stroke-width {width}: must be above 0 and at most {MAX_STROKE_WIDTH} pixels"
        )));
    }
    Ok(())
}

impl Drawing {
    /// Draws `scene`; errors name the input (`name`).
    fn render(
        &self,
        gpu: &GpuTessellator,
        scene: &Scene,
        name: &str,
    ) -> Result<casteljau::render::Image, Failure> {
        use casteljau::render::{RenderOptions, Renderer, StrokeStyle, Transform, joins};
        // What fills the image: the viewBox, else the curves' control-point bounds
        // (the curves lie within them).
        let view = match scene.view_box {
            Some(v) => v,
            None => {
                let mut lo = [f64::INFINITY; 2];
                let mut hi = [f64::NEG_INFINITY; 2];
                let mut include = |p: &glam::DVec3| {
                    lo = [lo[0].min(p.x), lo[1].min(p.y)];
                    hi = [hi[0].max(p.x), hi[1].max(p.y)];
                };
                for s in &scene.segments {
                    match s {
                        Segment::Bezier(b) => b.control_points().iter().for_each(&mut include),
                        Segment::Hermite(h) => h.to_cubic_bezier().iter().for_each(&mut include),
                    }
                }
                if !lo[0].is_finite() {
                    [0.0, 0.0, 1.0, 1.0]
                } else {
                    [lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]]
                }
            }
        };
        let aspect = if view[2] > 0.0 && view[3] > 0.0 {
            view[3] / view[2]
        } else {
            1.0
        };
        // A side derived from the other and the aspect is checked as a given one
        // is (not cut to the limit, which would distort the drawing). JSON input
        // is fitted within a margin on every side: the drawing's part of a side,
        // less the margins, is what the aspect scales.
        check_stroke_width(self.stroke_width)?;
        let style = StrokeStyle::new(self.stroke_width);
        let given = [self.width, self.height].into_iter().flatten().min();
        let margin = match scene.view_box {
            Some(_) => 0,
            None => json_margin(&style, given.unwrap_or(1024)),
        };
        let side = |v: f64| v.round().clamp(1.0, f64::from(u32::MAX)) as u32;
        let inner = |s: u32| f64::from(s.saturating_sub(2 * margin).max(1));
        let across = |w: u32| side(inner(w) * aspect + f64::from(2 * margin));
        let along = |h: u32| side(inner(h) / aspect + f64::from(2 * margin));
        let (width, height) = match (self.width, self.height) {
            (Some(w), Some(h)) => (w, h),
            (Some(w), None) => (w, across(w)),
            (None, Some(h)) => (along(h), h),
            // 1024 wide, or for a drawing too tall for that, as tall as allowed.
            (None, None) if across(1024) > MAX_SIDE => (along(MAX_SIDE), MAX_SIDE),
            (None, None) => (1024, across(1024)),
        };
        // (The sides given first: a side derived from a bad one is not the fault.)
        let mut sides = [
            ("--width", width, self.width.is_some()),
            ("--height", height, self.height.is_some()),
        ];
        sides.sort_by_key(|&(_, _, given)| !given);
        for (flag, v, given) in sides {
            let derived = if given {
                ""
            } else {
                " (from the other side and the drawing's aspect)"
            };
            check_side(flag, v, derived)?;
        }
        let transform = match scene.view_box {
            Some(_) => Transform::fit(view, width, height),
            None => Transform::fit_bounds(
                [view[0], view[1], view[0] + view[2], view[1] + view[3]],
                width,
                height,
                margin,
            ),
        };
        // (A drawing whose extent is too small for f32 pixels: a scale, or an
        // offset for where it lies, past f32's range.)
        if !transform
            .scale
            .iter()
            .chain(&transform.offset)
            .all(|v| v.is_finite())
        {
            return Err(bad_input(format!(
                "{name}: the drawing's extent, {} × {}, is too small to map onto {width} × \
                 {height} pixels in f32 (a scale or offset past f32's range)",
                casteljau::Readable(view[2]),
                casteljau::Readable(view[3])
            )));
        }
        let mut options = self.options;
        let scale = transform.scale[0] as f64;
        if let Some(px) = self.pixel_tolerance {
            options = TessellationOptions::new(px / scale)
                .map_err(|e| {
                    let px = casteljau::Readable(px);
                    let e = argument(e);
                    let scale = casteljau::ReadableF32(transform.scale[0]);
                    bad_input(format!(
                        "{name}: --tolerance {px} pixels at scale {scale}: {e}"
                    ))
                })?
                .with_subdivision(options.subdivision)
                .with_max_level(options.max_level)
                .map_err(|e| bad_input(format!("--max-level: {}", argument(e))))?
                .with_max_vertices(options.max_vertices);
        }
        // The tolerance that would do for every segment (as the tessellation's
        // error gives it for the first that fails only), in the drawing's units.
        let finest_of_all = || finest_of(&scene.segments, options.subdivision);
        let last = scene.segments.len().saturating_sub(1);
        let gpu_error = |e: casteljau::Error| match e {
            casteljau::Error::GpuOutOfMemory(_) => other(format!(
                "{name}: drawing: {e} (the image is {width}×{height} pixels, drawn with 4× \
                 multisampling; a smaller one needs less)"
            )),
            casteljau::Error::NoAdapter(_)
            | casteljau::Error::DeviceLost(_)
            | casteljau::Error::GpuValidation(_)
            | casteljau::Error::Gpu(_)
            | casteljau::Error::Timeout { .. } => other(format!("{name}: drawing: {e}")),
            // The tolerance as the user gave it, in pixels, where it was.
            casteljau::Error::ToleranceTooFine {
                segment, finest, ..
            } if self.pixel_tolerance.is_some() => bad_input(format!(
                "{name}: segment {segment}: --tolerance {} pixels ({} in the drawing's units, at {} pixels a unit) cannot be kept in f32 output; the finest this segment allows is just above {} pixels{}",
                casteljau::Readable(self.pixel_tolerance.unwrap_or_default()),
                casteljau::Readable(options.tolerance),
                casteljau::ReadableF32(transform.scale[0]),
                casteljau::Readable(finest * scale),
                keep_hint(
                    (0, last),
                    &scene.segments,
                    &options,
                    (scale, " pixels"),
                    false
                ),
            )),
            e @ casteljau::Error::ToleranceTooFine { .. } => bad_input(format!(
                "{name}: {e}{}{}",
                all_allow(0, last, finest_of_all(), ""),
                keep_hint((0, last), &scene.segments, &options, (1.0, ""), true),
            )),
            e @ casteljau::Error::LevelExceeded { .. } => {
                let pixels = self.pixel_tolerance.is_some();
                let (scale, unit) = if pixels {
                    (scale, " pixels")
                } else {
                    (1.0, "")
                };
                bad_input(format!(
                    "{name}: {e}{}",
                    keep_hint((0, last), &scene.segments, &options, (scale, unit), !pixels),
                ))
            }
            e => bad_input(format!("{name}: {e}")),
        };
        let resident = gpu
            .tessellate_resident(&scene.segments, &options)
            .map_err(gpu_error)?;
        let renderer = Renderer::new(gpu.context()).map_err(gpu_error)?;
        let stroke = renderer
            .stroke(
                &resident,
                &joins(&scene.segments, &scene.paths),
                &transform,
                &style,
            )
            .map_err(gpu_error)?;
        let render = RenderOptions {
            color_by_level: self.color_by_level,
            ..RenderOptions::new(width, height)
        };
        let mut image = renderer
            .render_stroke(&stroke, &render)
            .map_err(gpu_error)?;
        if self.color_by_level {
            let back = gpu.read_resident(&resident).map_err(gpu_error)?;
            let levels: std::collections::BTreeSet<u32> =
                back.segments.iter().map(|r| r.level).collect();
            let levels: Vec<u32> = levels.into_iter().collect();
            image.draw_level_legend(&levels, render.background);
        }
        Ok(image)
    }
}

fn write_png(path: &str, image: &casteljau::render::Image) -> Result<(), Failure> {
    output::write_to(path, false, |w| {
        image
            .write_png(w)
            .map_err(|e| output::Stop::Io(std::io::Error::other(e.to_string())))
    })
}

fn render(args: &RenderArgs, quiet: bool) -> Result<(), Failure> {
    output::refuse_binary_on_terminal(&args.output, "PNG output")?;
    let png = Path::new(&args.output)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png && !output::is_stdout(&args.output) && !quiet {
        note!(
            "casteljau: {}: writing PNG whatever the extension",
            args.output
        );
    }
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        return Err(bad_input(format!(
            "--tolerance {}: must be a finite, positive number of pixels",
            casteljau::Readable(args.tolerance)
        )));
    }
    // The flags given, before the input is read or a GPU opened (a side derived
    // from the drawing's aspect is checked once it is known).
    for (flag, side) in [("--width", args.width), ("--height", args.height)] {
        side.map_or(Ok(()), |v| check_side(flag, v, ""))?;
    }
    check_stroke_width(args.stroke_width)?;
    output::refuse_input_as_output(&args.input, &args.output)?;
    let scene = read_input(&args.input, false, quiet)?;
    let gpu = render_gpu()?;
    let drawing = Drawing {
        width: args.width,
        height: args.height,
        stroke_width: args.stroke_width,
        pixel_tolerance: Some(args.tolerance),
        options: TessellationOptions::new(1.0)
            .map_err(|e| other(e.to_string()))?
            .with_subdivision(args.subdivision.subdivision()),
        color_by_level: args.color_by == ColorBy::Level,
    };
    let image = drawing.render(&gpu, &scene, input_name(&args.input))?;
    write_png(&args.output, &image)?;
    if !quiet && !output::is_stdout(&args.output) {
        note!(
            "casteljau: wrote {} ({} × {} pixels, {})",
            args.output,
            image.width,
            image.height,
            counted(scene.segments.len(), "segment")
        );
    }
    Ok(())
}

/// The `--stats` lines; `joined`: the vertices written by `--join` (end points
/// shared by consecutive segments written once).
fn print_stats(run: &Runner, joined: Option<u64>, read: Duration, write: Duration) {
    note!(
        "segments: {}  paths: {}  vertices: {}{}  backend: {}{}",
        run.segments,
        run.paths,
        run.vertices,
        joined
            .map(|n| format!(" ({n} written, end points shared by --join merged)"))
            .unwrap_or_default(),
        run.backend(),
        run.adapter().map(|a| format!(" ({a})")).unwrap_or_default()
    );
    let label = match run.options.subdivision {
        Subdivision::Pow2 => "levels",
        Subdivision::Exact => "levels (2^L ≥ pieces)",
        Subdivision::Adaptive => "levels (2^L ≥ uniform pieces)",
    };
    let hist: Vec<String> = run
        .levels
        .iter()
        .map(|(l, n)| format!("L{l}: {n}"))
        .collect();
    note!("{label}: {}", hist.join("  "));
    let mut phases = vec![("read", read)];
    // The GPU's phases when it ran, the CPU's when it did.
    phases.extend(run.phases.iter().copied().filter(|(n, _)| {
        if *n == "cpu tessellation" {
            run.ran_cpu
        } else {
            run.ran_gpu
        }
    }));
    phases.push(("write", write));
    let text: Vec<String> = phases
        .iter()
        .map(|(n, d)| format!("{n} {:.2} ms", d.as_secs_f64() * 1e3))
        .collect();
    note!("time: {}", text.join("  "));
    // The peak resident memory so far, where Linux reports it.
    let peak = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().strip_suffix("kB"))
                .and_then(|v| v.trim().parse::<u64>().ok())
        });
    if let Some(kb) = peak {
        note!("peak memory: {:.1} MB", kb as f64 / 1024.0);
    }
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
    let mut run = Runner::new(
        &options,
        gpu.as_ref(),
        backend == Backend::Auto,
        "the demo scene",
        quiet,
    );
    let tess = run.tessellate(&scene.segments, &scene.paths)?;
    let compute = start.elapsed();
    // A folder that cannot be made is a bad output path (exit 2), as for files.
    if out.exists() && !out.is_dir() {
        return Err(bad_input(format!(
            "{}: exists and is not a directory (--out names the folder to write into)",
            out.display()
        )));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| bad_input(format!("{}: cannot make this folder: {e}", out.display())))?;
    let header = io::Header {
        options: &options,
        join: true,
        view_box: None,
    };
    let adapter = run.adapter().map(str::to_owned);
    let trailer = io::Trailer {
        backend: run.backend(),
        adapter: adapter.as_deref(),
    };
    let mut written = Vec::new();
    for (name, format) in [
        ("demo.json", Format::Json),
        ("demo.obj", Format::Obj),
        ("demo.svg", Format::Svg),
        ("demo.bin", Format::Bin),
    ] {
        let path = out.join(name);
        let path_str = path.to_string_lossy().to_string();
        let seek = io::Writer::<output::Out>::needs_seek(format, &header);
        output::write_to(&path_str, seek, |w| {
            io::write(w, format, &header, &scene, &tess, &trailer)?;
            Ok(())
        })?;
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        written.push((path_str, size));
    }
    // demo.png: drawn on the GPU — the tessellating one, or one opened for it;
    // skipped, with a line on stderr, where none works.
    let drawer = match gpu {
        Some(g) => Ok(g),
        None => check_wgpu_backend()
            .map_err(|f| f.message)
            .and_then(|()| GpuTessellator::from_env().map_err(|e| e.to_string())),
    };
    match drawer {
        Ok(g) => {
            let drawing = Drawing {
                width: Some(1024),
                height: None,
                stroke_width: 2.0,
                pixel_tolerance: Some(0.25),
                options,
                color_by_level: true,
            };
            match drawing.render(&g, &scene, "the demo scene") {
                Ok(image) => {
                    let path = out.join("demo.png");
                    let path_str = path.to_string_lossy().to_string();
                    write_png(&path_str, &image)?;
                    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
                    written.push((path_str, size));
                }
                Err(f) => {
                    if !quiet {
                        note!("casteljau: demo.png skipped: {}", f.message);
                    }
                }
            }
        }
        Err(e) => {
            if !quiet {
                note!("casteljau: demo.png skipped: drawing needs a GPU adapter ({e})");
            }
        }
    }
    if !quiet {
        let mut text = String::new();
        say!(
            text,
            "tessellated {} ({} Bézier of degrees 1-7, {} 3D Hermite) into {} vertices at tolerance {} on the {}{} in {:.1} ms",
            counted(scene.segments.len(), "segment"),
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
            tess.vertices.len(),
            options.tolerance,
            trailer.backend,
            trailer
                .adapter
                .map(|a| format!(" ({a})"))
                .unwrap_or_default(),
            compute.as_secs_f64() * 1e3
        );
        for (path, size) in written {
            say!(text, "wrote {path} ({size} bytes)");
        }
        say!(text, "total {:.1} ms", start.elapsed().as_secs_f64() * 1e3);
        print_stdout(&text)?;
    }
    Ok(())
}

fn info() -> Result<(), Failure> {
    check_wgpu_backend()?;
    let mut text = String::new();
    let adapters = list_adapters();
    say!(text, "adapters found ({}):", adapters.len());
    for a in &adapters {
        say!(
            text,
            "  {} ({:?}, {:?}, driver {} {})",
            a.name,
            a.backend,
            a.device_type,
            a.driver,
            a.driver_info
        );
    }
    match GpuTessellator::from_env() {
        Ok(gpu) => {
            let ctx = gpu.context();
            if let Some(i) = ctx.adapter_info() {
                say!(text, "chosen: {} ({:?})", i.name, i.backend);
            }
            let l = ctx.device().limits();
            say!(text, "limits:");
            say!(
                text,
                "  max_storage_buffer_binding_size: {}",
                l.max_storage_buffer_binding_size
            );
            say!(text, "  max_buffer_size: {}", l.max_buffer_size);
            say!(
                text,
                "  max_compute_workgroups_per_dimension: {}",
                l.max_compute_workgroups_per_dimension
            );
            say!(
                text,
                "  max_compute_invocations_per_workgroup: {}",
                l.max_compute_invocations_per_workgroup
            );
            say!(
                text,
                "  max_compute_workgroup_storage_size: {}",
                l.max_compute_workgroup_storage_size
            );
            say!(
                text,
                "  max_storage_buffers_per_shader_stage: {}",
                l.max_storage_buffers_per_shader_stage
            );
            print_stdout(&text)
        }
        Err(e) => {
            print_stdout(&text)?;
            Err(Failure {
                code: 3,
                message: format!("no adapter can be opened: {e}"),
            })
        }
    }
}

/// What a joint's `next_failure` measures, and its unit.
fn failure_measure(joint: &casteljau::Joint) -> &'static str {
    use casteljau::Continuity as C;
    match joint.class {
        C::Gap => "the gap |P(end) - Q(start)|, a length",
        C::C0 => "the angle between the tangents, radians",
        C::G1 => "|P' - Q'|, a length per unit of parameter",
        C::C1 => "|curvature of P - curvature of Q|, per unit of length",
        C::G2 if joint.next_failure == Some(joint.second_mismatch) => {
            "|P'' - Q''|, a length per unit of parameter squared"
        }
        C::G2 => "|P' - Q'|, a length per unit of parameter",
        C::C2 => "",
    }
}

fn analyze(input: &str, relative: f64, quiet: bool) -> Result<(), Failure> {
    if !(relative.is_finite() && relative >= 0.0) {
        return Err(bad_input(format!(
            "--relative must be finite and ≥ 0, got {relative}"
        )));
    }
    let scene = read_input(input, false, quiet)?;
    let input = input_name(input);
    // Every segment as the tessellators take it (degree, finite, within range), so
    // that `analyze` accepts what `tessellate` accepts (`tessellate` gets this
    // check, with the same message, from the tessellator itself).
    for (i, s) in scene.segments.iter().enumerate() {
        casteljau::tessellate::budget::prepare(s)
            .map_err(|e| bad_input(format!("{input}: segment {i}: {e}")))?;
    }
    // (Rust's stdout takes a closed one for success: asked first, as print_stdout
    // does; the writes' errors, a full device's too, at the flush at the end.)
    if output::stdout_closed() {
        return Err(other("stdout is closed: the output would be lost"));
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
        // The figure with what it measures (the units differ class by class).
        let next = match joint.next_failure {
            // (C1 with a first derivative that vanishes: the curvature is not
            // defined there, so G2 cannot be measured.)
            Some(f) if f.is_infinite() => format!(
                ", next class not measurable: a first derivative vanishes at the joint, \
                 where curvature is undefined (the directions differ by {:.6e} radians)",
                joint.tangent_angle
            ),
            Some(f) => format!(
                ", next class fails by {f:.6e} ({})",
                failure_measure(&joint)
            ),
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
    .and_then(|()| out.flush())
    .map_err(|e| other(format!("stdout: {e}")))
}
