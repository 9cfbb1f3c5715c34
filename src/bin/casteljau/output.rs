//! Writing an output: whole or not at all where it is a regular file (a temporary
//! file beside it, renamed into place, with the mode an existing file had or the
//! umask's for a new one), directly where it is stdout, a character device or a
//! FIFO (and `/dev/stdout`, a path to descriptor 1; one to another descriptor is
//! refused); symlinks followed. A temporary file is removed on SIGINT, SIGTERM and SIGHUP.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, Ordering};

/// A duplicate of fd 1 taken before anything else is opened (`None`: stdout was
/// closed). Rust's own stdout takes a closed stdout (EBADF) for success, and once
/// fd 1 is free the next file opened takes its number.
static STDOUT: std::sync::OnceLock<Option<std::os::fd::OwnedFd>> = std::sync::OnceLock::new();

/// Takes the duplicate of stdout; call first thing in `main`.
pub fn capture_stdout() {
    use std::os::fd::AsFd;
    let fd = if stdout_was_closed() {
        None
    } else {
        io::stdout().as_fd().try_clone_to_owned().ok()
    };
    let _ = STDOUT.set(fd);
}

/// Whether stdout was closed when the program started (what it writes there
/// would be lost).
pub fn stdout_closed() -> bool {
    STDOUT.get().is_some_and(|fd| fd.is_none())
}

/// Refuses to write `what` (binary) to stdout when it is a terminal, as gzip
/// does: bytes there help no one and can garble the terminal. Called before the
/// work, as is the empty path's refusal.
pub fn refuse_binary_on_terminal(path: &str, what: &str) -> Result<(), WriteFailure> {
    use std::io::IsTerminal;
    // (And an empty path, before the work that PNG output does.)
    not_empty(path)?;
    let terminal = STDOUT
        .get()
        .and_then(|fd| fd.as_ref())
        .is_some_and(|fd| fd.is_terminal());
    if terminal && is_stdout(path) {
        return Err(bad_path(format!(
            "{what} is not written to a terminal: name a file with -o, or redirect stdout"
        )));
    }
    Ok(())
}

/// An empty output path is refused, naming what `-` does.
fn not_empty(path: &str) -> Result<(), WriteFailure> {
    if path.is_empty() {
        return Err(bad_path(
            "the output path is empty (-o - writes to stdout)".into(),
        ));
    }
    Ok(())
}

/// Whether fd 1 was closed when the process started. Rust's runtime then opens
/// `/dev/null` read-write in its place (a shell's `> /dev/null` opens it
/// write-only), which Linux shows in `/proc/self/fdinfo/1`.
fn stdout_was_closed() -> bool {
    let is_null = fs::read_link("/proc/self/fd/1").is_ok_and(|p| p == Path::new("/dev/null"));
    let read_write = fs::read_to_string("/proc/self/fdinfo/1").is_ok_and(|info| {
        info.lines()
            .find_map(|l| l.strip_prefix("flags:"))
            .and_then(|f| u32::from_str_radix(f.trim(), 8).ok())
            .is_some_and(|flags| flags & 0o3 == 0o2)
    });
    is_null && read_write
}

/// The temporary file being written, for the signal handler to remove.
static PENDING: Mutex<Option<PathBuf>> = Mutex::new(None);

use super::Failure as WriteFailure;

fn bad_path(message: String) -> WriteFailure {
    WriteFailure { code: 2, message }
}

fn failed(message: String) -> WriteFailure {
    WriteFailure { code: 1, message }
}

/// A write that failed with `e`: the environment's fault (exit 2) where a
/// directory it needs (the temporary directory, for a spool or spill file) is
/// missing, not writable or read-only; a failed write (1) otherwise, a full disk
/// among them.
fn io_failure(message: String, e: &io::Error) -> WriteFailure {
    match e.kind() {
        io::ErrorKind::NotFound
        | io::ErrorKind::PermissionDenied
        | io::ErrorKind::NotADirectory
        | io::ErrorKind::ReadOnlyFilesystem => bad_path(message),
        _ => failed(message),
    }
}

/// Why writing stopped: a write error (named with the output path by
/// [`write_to`]), or a failure of what produces the output, passed on as it is.
pub enum Stop {
    Io(io::Error),
    Failed(WriteFailure),
}

impl From<io::Error> for Stop {
    fn from(e: io::Error) -> Self {
        Stop::Io(e)
    }
}

impl From<WriteFailure> for Stop {
    fn from(f: WriteFailure) -> Self {
        Stop::Failed(f)
    }
}

/// The output being written: a buffered file, seekable where the caller asked
/// for it.
pub type Out = BufWriter<File>;

/// Writes to `target` (stdout, a device or a FIFO) as it is; with `seek`, into an
/// unlinked spool file in the temporary directory first, copied over at the end
/// (only regular files seek back reliably).
fn direct(
    file: File,
    name: &str,
    seek: bool,
    write: impl FnOnce(&mut Out) -> Result<(), Stop>,
) -> Result<(), WriteFailure> {
    let named = |s: Stop| match s {
        Stop::Io(e) => io_failure(format!("{name}: {e}"), &e),
        Stop::Failed(f) => f,
    };
    if !seek {
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w).map_err(named)?;
        return w.flush().map_err(|e| failed(format!("{name}: {e}")));
    }
    static SPOOLS: AtomicU32 = AtomicU32::new(0);
    let dir = std::env::temp_dir();
    let spool_path = dir.join(format!(
        ".casteljau-spool-{}-{}",
        std::process::id(),
        SPOOLS.fetch_add(1, Ordering::Relaxed)
    ));
    let spool = File::options()
        .read(true)
        .write(true)
        .create_new(true)
        .open(&spool_path)
        .map_err(|e| {
            io_failure(
                format!("{name}: a spool file in {} ($TMPDIR): {e}", dir.display()),
                &e,
            )
        })?;
    // Unlinked at once: nothing is left behind, whatever ends the process.
    let _ = fs::remove_file(&spool_path);
    let mut w = BufWriter::with_capacity(1 << 16, spool);
    write(&mut w).map_err(named)?;
    let copy = || -> io::Result<()> {
        use std::io::Seek;
        let mut spool = w.into_inner().map_err(|e| e.into_error())?;
        spool.seek(io::SeekFrom::Start(0))?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        io::copy(&mut spool, &mut out)?;
        out.flush()
    };
    copy().map_err(|e| failed(format!("{name}: {e}")))
}

/// Removes the pending temporary file and exits 128 + signal on SIGINT, SIGTERM
/// or SIGHUP (a closed terminal or session); a signal the process started with
/// ignored (`nohup`, a background job's SIGINT) stays ignored.
pub fn remove_temporary_files_on_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let handled: Vec<i32> = [SIGINT, SIGTERM, SIGHUP]
        .into_iter()
        .filter(|&s| !ignored(s))
        .collect();
    let Ok(mut signals) = signal_hook::iterator::Signals::new(handled) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            if let Some(path) = PENDING.lock().unwrap_or_else(|e| e.into_inner()).take() {
                let _ = fs::remove_file(path);
            }
            std::process::exit(128 + signal);
        }
    });
}

/// Whether `signal` is ignored in this process, from the `SigIgn` mask in
/// `/proc/self/status` (false where it cannot be read).
fn ignored(signal: i32) -> bool {
    let Ok(status) = fs::read_to_string("/proc/self/status") else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("SigIgn:"))
        .and_then(|mask| u64::from_str_radix(mask.trim(), 16).ok())
        .is_some_and(|mask| (1..=64).contains(&signal) && mask & (1 << (signal - 1)) != 0)
}

/// Follows symlinks (relative ones from their own directory) to the path that is
/// really written; a dangling link gives its target. A descriptor's path
/// (`/proc/self/fd/N` or `/dev/fd/N`, what `/dev/stdout` links to) is where it
/// stops: its link names no path to follow (`pipe:[…]`), or one that the
/// descriptor may no longer be.
fn resolve(path: &Path) -> Result<PathBuf, WriteFailure> {
    let mut current = path.to_path_buf();
    for _ in 0..40 {
        if descriptor(&current).is_some() {
            return Ok(current);
        }
        match fs::symlink_metadata(&current) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&current)
                    .map_err(|e| bad_path(format!("{}: {e}", path.display())))?;
                current = match current.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(current),
        }
    }
    Err(bad_path(format!(
        "{}: too many levels of symbolic links",
        path.display()
    )))
}

/// The descriptor that `path` names: `N` of `/dev/fd/N`, or of `/proc/P/fd/N` with
/// `P` `self`, `thread-self` or this process's id.
fn descriptor(path: &Path) -> Option<u32> {
    use std::path::Component::{Normal, RootDir};
    let parts: Vec<_> = path.components().collect();
    let n = match parts.as_slice() {
        [RootDir, Normal(dev), Normal(fd), Normal(n)] if *dev == "dev" && *fd == "fd" => n,
        [RootDir, Normal(proc), Normal(who), Normal(fd), Normal(n)]
            if *proc == "proc"
                && *fd == "fd"
                && (*who == "self"
                    || *who == "thread-self"
                    || who.to_str() == Some(&std::process::id().to_string())) =>
        {
            n
        }
        _ => return None,
    };
    let n = n.to_str()?;
    n.parse()
        .ok()
        .filter(|_| n.bytes().all(|b| b.is_ascii_digit()))
}

/// Whether `path` is stdout: `-`, or a path to descriptor 1 (`/dev/stdout`).
pub fn is_stdout(path: &str) -> bool {
    path == "-" || resolve(Path::new(path)).is_ok_and(|t| descriptor(&t) == Some(1))
}

/// A duplicate of the stdout taken at the start, for `-o -` and `/dev/stdout`;
/// `prefix` leads the message where it was closed, `name` a failed duplicate's.
fn stdout_file(prefix: &str, name: &str) -> Result<File, WriteFailure> {
    let fd = STDOUT
        .get()
        .and_then(|fd| fd.as_ref())
        .ok_or_else(|| {
            failed(format!(
                "{prefix}stdout is closed: the output would be lost"
            ))
        })?
        .try_clone()
        .map_err(|e| failed(format!("{name}: {e}")))?;
    Ok(File::from(fd))
}

/// Refuses an output `path` that is the `input` file itself (the same file, by
/// any path or link to it, or stdin, `-`, read from it): written there, the output
/// would replace the input. Stdout, descriptors' paths, devices and FIFOs are not
/// files to compare.
pub fn refuse_input_as_output(input: &str, path: &str) -> Result<(), WriteFailure> {
    if path == "-" {
        return Ok(());
    }
    // (A descriptor's path is `write_to`'s to refuse or write through.)
    match resolve(Path::new(path)) {
        Ok(target) if descriptor(&target).is_none() => {}
        _ => return Ok(()),
    }
    // (An output that does not exist yet is not the input.)
    let Ok(written) = fs::metadata(path) else {
        return Ok(());
    };
    let (source, name) = if input == "-" {
        ("/dev/stdin", "stdin")
    } else {
        (input, input)
    };
    let Ok(read) = fs::metadata(source) else {
        return Ok(());
    };
    if written.is_file() && same_file(&read, &written) {
        return Err(bad_path(format!(
            "{path}: is the input file ({name}); the output would replace it: name another output"
        )));
    }
    Ok(())
}

/// Whether two files' metadata are of the same file (device and inode).
#[cfg(unix)]
fn same_file(a: &fs::Metadata, b: &fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &fs::Metadata, _: &fs::Metadata) -> bool {
    false
}

/// Writes `write`'s output to `path` (`-` is stdout); `seek`: the writer seeks
/// back in what it wrote. A path to descriptor 1 (`/dev/stdout`,
/// `/proc/self/fd/1`) is stdout, written through the descriptor as `-` is (so a
/// shell's `>>` appends); a path to another descriptor is refused.
pub fn write_to(
    path: &str,
    seek: bool,
    write: impl FnOnce(&mut Out) -> Result<(), Stop>,
) -> Result<(), WriteFailure> {
    not_empty(path)?;
    if path == "-" {
        return direct(stdout_file("", "stdout")?, "stdout", seek, write);
    }
    let target = resolve(Path::new(path))?;
    match descriptor(&target) {
        Some(1) => {
            let file = stdout_file(&format!("{path}: "), path)?;
            return direct(file, path, seek, write);
        }
        // stderr carries the messages; another descriptor may be one this process
        // opened itself (its input).
        Some(n) => {
            return Err(bad_path(format!(
                "{path}: descriptor {n}: only stdout is written through its descriptor \
                 (/dev/stdout, or -o -); name a file"
            )));
        }
        None => {}
    }
    match fs::metadata(&target) {
        Ok(m) if m.is_dir() => Err(bad_path(format!("{path}: is a directory"))),
        Ok(m) if m.is_file() => atomically(path, &target, Some(m.permissions()), write),
        Ok(_) => {
            // A character device, FIFO or socket: written as it is.
            let file = OpenOptions::new()
                .write(true)
                .open(&target)
                .map_err(|e| bad_path(format!("{path}: {e}")))?;
            direct(file, path, seek, write)
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            if path.ends_with('/') {
                return Err(bad_path(format!("{path}: no such directory")));
            }
            atomically(path, &target, None, write)
        }
        Err(e) => Err(bad_path(format!("{path}: {e}"))),
    }
}

/// Writes a temporary file beside `target` and renames it into place: created with
/// mode 0666 less the umask, given `permissions` (an existing file's) before the
/// rename; removed on any failure, and by the signal handler.
fn atomically(
    path: &str,
    target: &Path,
    permissions: Option<fs::Permissions>,
    write: impl FnOnce(&mut Out) -> Result<(), Stop>,
) -> Result<(), WriteFailure> {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(bad_path(format!(
            "{path}: the directory {} does not exist",
            dir.display()
        )));
    }
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let temp = dir.join(format!(
        ".{name}.{}-{}.casteljau-tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(&temp)
        .map_err(|e| {
            bad_path(format!(
                "{path}: cannot create a temporary file in {} (the output is written \
                 there and renamed into place when complete): {e}",
                dir.display()
            ))
        })?;
    *PENDING.lock().unwrap_or_else(|e| e.into_inner()) = Some(temp.clone());
    let result = (|| -> Result<(), Stop> {
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        if let Some(p) = permissions {
            file.set_permissions(p)?;
        }
        drop(file);
        fs::rename(&temp, target)?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temp);
    }
    *PENDING.lock().unwrap_or_else(|e| e.into_inner()) = None;
    result.map_err(|e| match e {
        Stop::Io(e) => io_failure(format!("{path}: {e}"), &e),
        Stop::Failed(f) => f,
    })
}
