//! Reading the user's files with bounds, and one writer per folder.
//!
//! - [`read_text`] reads a configuration-sized text file: at most a given number of bytes (a pipe such as
//!   `--config <(...)` works; `/dev/zero` is refused once the bound is passed), with one-line messages for a
//!   missing path, a folder, or text that is not UTF-8.
//! - [`FolderLock`] is an exclusive advisory lock (`flock`) on a run or sweep folder, held for as long as the
//!   value lives and released by the kernel when the process dies, so a killed run never leaves a stale lock.
//!   The lock file records its holder (host, pid, Slurm job if any) for the message a second writer gets.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The largest configuration or experiment file read (1 MiB; the largest shipped one is under 4 KiB).
pub const MAX_TEXT_BYTES: u64 = 1 << 20;

/// The lock file a writer holds in its folder.
pub const LOCK_FILE: &str = ".hacesak.lock";

/// Problems reading or writing a file or taking a folder.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be read, with the reason in words.
    #[error("{path}: {msg}")]
    Read {
        /// The file.
        path: String,
        /// What is wrong.
        msg: String,
    },
    /// The file could not be written ([`write_atomic`]).
    #[error("{path}: {}", io_reason(err))]
    Write {
        /// The file.
        path: String,
        /// The OS error (in the message, and not repeated as a source).
        err: std::io::Error,
    },
    /// Another process writes to the folder.
    #[error("{dir} is in use by {holder} (lock {lock}); one writer per folder")]
    Locked {
        /// The folder.
        dir: String,
        /// Who holds it, as its lock file says.
        holder: String,
        /// The lock file.
        lock: String,
    },
}

/// The reason of an I/O error in words, without Rust's `(os error N)`.
pub fn io_reason(e: &std::io::Error) -> String {
    use std::io::ErrorKind::*;
    match e.kind() {
        NotFound => "no such file or folder".into(),
        PermissionDenied => "permission denied".into(),
        IsADirectory => "is a folder, not a file".into(),
        StorageFull => "no space left on the device".into(),
        _ => {
            let s = e.to_string();
            s.split(" (os error").next().unwrap_or(&s).to_string()
        }
    }
}

/// How long [`read_text`] waits on a pipe that gives nothing (no writer, or a writer that never writes).
pub const PIPE_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// Reads `path` as UTF-8 text of at most `max` bytes: a regular file, or a pipe (`--config <(...)`) that
/// gives its text within [`PIPE_WAIT`]; a device, a socket or a folder is refused, and so is a pipe with no
/// writer, instead of waiting for ever.
pub fn read_text(path: &Path, max: u64) -> Result<String, FileError> {
    let err = |msg: String| FileError::Read { path: path.display().to_string(), msg };
    let meta = std::fs::metadata(path).map_err(|e| err(io_reason(&e)))?;
    if meta.is_dir() {
        return Err(err("is a folder, not a file".into()));
    }
    if let Some(why) = not_a_file(&meta.file_type()).filter(|_| !meta.file_type().is_fifo()) {
        return Err(err(why.into()));
    }
    // Opened without blocking: opening a pipe with no writer would wait for one for ever.
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| err(io_reason(&e)))?;
    let kind = f.metadata().map_err(|e| err(io_reason(&e)))?.file_type();
    let mut bytes = Vec::new();
    if kind.is_fifo() {
        read_pipe(&mut f, max, &mut bytes).map_err(err)?;
    } else if let Some(why) = not_a_file(&kind) {
        return Err(err(why.into()));
    } else {
        f.take(max.saturating_add(1)).read_to_end(&mut bytes).map_err(|e| err(io_reason(&e)))?;
    }
    if bytes.len() as u64 > max {
        return Err(err(format!("larger than {max} bytes; this is not a configuration file")));
    }
    String::from_utf8(bytes).map_err(|e| err(format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}

/// Reads a pipe opened without blocking to its end (or past `max`), waiting at most [`PIPE_WAIT`] each time
/// nothing comes.
fn read_pipe(f: &mut File, max: u64, bytes: &mut Vec<u8>) -> Result<(), String> {
    use std::os::fd::AsRawFd;
    let mut buf = [0u8; 8192];
    loop {
        let mut fds = libc::pollfd { fd: f.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        let ms = i32::try_from(PIPE_WAIT.as_millis()).unwrap_or(i32::MAX);
        // SAFETY: one pollfd that we own, for the length we give.
        let ready = unsafe { libc::poll(&mut fds, 1, ms) };
        if ready < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(io_reason(&e));
        }
        if ready == 0 {
            return Err(format!("a pipe that gave nothing for {} s (no writer?); give a file", PIPE_WAIT.as_secs()));
        }
        match f.read(&mut buf) {
            Ok(0) => return Ok(()),
            Ok(n) => {
                bytes.extend_from_slice(&buf[..n]);
                if bytes.len() as u64 > max {
                    return Ok(());
                }
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted) => {}
            Err(e) => return Err(io_reason(&e)),
        }
    }
}

/// Why a file of type `t` is not a regular file, in words (`None` for a regular file).
fn not_a_file(t: &std::fs::FileType) -> Option<&'static str> {
    if t.is_file() {
        None
    } else if t.is_symlink() {
        Some("is a symbolic link (hacesak reads and writes run files only where they are, never through a link)")
    } else if t.is_dir() {
        Some("is a folder, not a file")
    } else if t.is_char_device() || t.is_block_device() {
        Some("is a device, not a file")
    } else if t.is_fifo() {
        Some("is a named pipe, not a file")
    } else if t.is_socket() {
        Some("is a socket, not a file")
    } else {
        Some("is not a regular file")
    }
}

/// Why `path` may not be written over or read as a run file: it is a symbolic link, a folder, a device, a pipe
/// or a socket (`None` when it is a regular file or nothing is there). Links are not followed.
pub fn not_regular(path: &Path) -> Option<&'static str> {
    let m = std::fs::symlink_metadata(path).ok()?;
    not_a_file(&m.file_type())
}

/// Creates `path`, which must not exist, without following a link there.
fn create_new(path: &Path, mode: u32) -> std::io::Result<File> {
    std::fs::OpenOptions::new().write(true).create_new(true).custom_flags(libc::O_NOFOLLOW).mode(mode).open(path)
}

/// Opens `path` to append to it (a log), creating it if missing; a link or anything but a regular file there is
/// refused and left as it is.
pub fn open_append(path: &Path) -> std::io::Result<File> {
    if let Some(why) = not_regular(path) {
        return Err(std::io::Error::other(format!("{}: {why}", path.display())));
    }
    std::fs::OpenOptions::new().create(true).append(true).custom_flags(libc::O_NOFOLLOW).mode(0o644).open(path)
}

/// Copies the executable `src` to `dst` atomically ([`write_atomic`]'s rules; the copy is executable).
pub fn copy_executable(src: &Path, dst: &Path) -> std::io::Result<()> {
    let bytes = std::fs::read(src)?;
    write_atomic_mode(dst, &bytes, 0o755)
}

/// The temporary name [`write_atomic`] writes `path` under first (`metrics.csv` → `metrics.csv.tmp`).
pub fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(std::ffi::OsStr::to_os_string).unwrap_or_default();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Writes `bytes` to `path` atomically: a temporary file next to it ([`temp_path`]), created afresh without
/// following links, flushed and synced, then renamed over `path`, and the folder synced. `path` must be a
/// regular file or missing: a symbolic link, a device, a pipe or a folder there is refused and left as it is,
/// and so is anything but a regular file at the temporary name (a regular file there is what a killed write
/// left, and is replaced). On any error the temporary file is removed, so a full disk leaves nothing behind but
/// the previous version. The error names `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_mode(path, bytes, 0o644).map_err(|err| FileError::Write { path: path.display().to_string(), err })
}

/// [`write_atomic`] with the new file's permission bits.
fn write_atomic_mode(path: &Path, bytes: &[u8], mode: u32) -> std::io::Result<()> {
    let refuse = |p: &Path, why: &str| {
        std::io::Error::other(if p == path {
            why.to_string()
        } else {
            format!("its temporary file {} {why}", p.display())
        })
    };
    if let Some(why) = not_regular(path) {
        return Err(refuse(path, why));
    }
    let tmp = temp_path(path);
    failpoint("create");
    let mut f = match create_new(&tmp, mode) {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            if let Some(why) = not_regular(&tmp) {
                return Err(refuse(&tmp, why));
            }
            std::fs::remove_file(&tmp)?;
            create_new(&tmp, mode)?
        }
        r => r?,
    };
    let written = (|| {
        f.write_all(bytes)?;
        failpoint("write");
        f.sync_all()?;
        drop(f);
        if let Some(why) = not_regular(path) {
            return Err(refuse(path, why));
        }
        failpoint("rename");
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        // Whatever went wrong (no space, a rename refused), the temporary file is not left behind.
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    failpoint("renamed");
    if let Some(dir) = path.parent()
        && let Ok(d) = File::open(if dir.as_os_str().is_empty() { Path::new(".") } else { dir })
    {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Makes the folder `dir` inside a folder the caller owns, refusing a link or a file found there.
pub fn make_subdir(dir: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_dir() => Ok(()),
        Ok(m) => Err(std::io::Error::other(not_a_file(&m.file_type()).unwrap_or("is not a folder"))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => std::fs::create_dir(dir),
        Err(e) => Err(e),
    }
}

/// Reads a run file (a checkpoint, `metrics.csv`): a regular file where it is (never through a link), of at
/// most `max` bytes, checked before anything is read. A file past the bound is an error of kind
/// [`std::io::ErrorKind::InvalidData`]; the reason is in the error's message.
pub fn read_run_file(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    let too_big = |n: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{n} bytes, more than the {max} this run's files can hold: not a file of this run"),
        )
    };
    if let Some(why) = not_regular(path) {
        return Err(std::io::Error::other(why));
    }
    let f = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK).open(path)?;
    let meta = f.metadata()?;
    if let Some(why) = not_a_file(&meta.file_type()) {
        return Err(std::io::Error::other(why));
    }
    if meta.len() > max {
        return Err(too_big(meta.len().to_string()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(max.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_big("more".into()));
    }
    Ok(bytes)
}

/// A small run file's text (`summary.json`, a log), or `None` when it is missing, not a regular file, larger
/// than `max` bytes or not UTF-8: for status lines, which must never block or fill memory on a bad file.
pub fn read_small(path: &Path, max: u64) -> Option<String> {
    read_run_file(path, max).ok().and_then(|b| String::from_utf8(b).ok())
}

/// The environment variable of [`failpoint`]: `POINT:N` kills the process (SIGKILL, as `kill -9` or the
/// kernel's out-of-memory killer would) at the `N`-th time [`write_atomic`] reaches `POINT` (`create`,
/// `write`, `rename` or `renamed`), counted over the process. For the tests of what a kill leaves behind.
pub const FAILPOINT_VAR: &str = "HACESAK_KILL_AT";

/// Kills the process at the point [`FAILPOINT_VAR`] names (nothing when it is unset).
fn failpoint(point: &str) {
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicU64, Ordering};
    static AT: OnceLock<Option<(String, u64)>> = OnceLock::new();
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let at = AT.get_or_init(|| {
        let v = std::env::var(FAILPOINT_VAR).ok()?;
        let (p, n) = v.split_once(':')?;
        Some((p.to_string(), n.parse().ok()?))
    });
    if let Some((p, n)) = at
        && p == point
        && COUNT.fetch_add(1, Ordering::SeqCst) + 1 == *n
    {
        // SAFETY: signals this very process; nothing is unwound or flushed, which is the point.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGKILL);
        }
    }
}

/// An exclusive lock on a folder (see the module documentation).
#[derive(Debug)]
pub struct FolderLock {
    _folder: Option<File>,
    _file: File,
    path: PathBuf,
}

/// Opens the folder `dir` itself (for its lock).
fn open_folder(dir: &Path) -> std::io::Result<File> {
    std::fs::OpenOptions::new().read(true).custom_flags(libc::O_DIRECTORY).open(dir)
}

/// Opens the lock file at `path` without following a link, creating it when `create`.
fn open_lock_file(path: &Path, create: bool) -> std::io::Result<File> {
    if let Some(why) = not_regular(path) {
        return Err(std::io::Error::other(why));
    }
    std::fs::OpenOptions::new()
        .read(true)
        .write(create)
        .create(create)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .mode(0o644)
        .open(path)
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist) or says who holds it; never waits. The folder itself is
    /// locked, so deleting or replacing the lock file lets no second writer in; the lock file (never followed
    /// if it is a link, which is refused) is locked too, for a writer of an older build, and records the holder.
    pub fn acquire(dir: &Path) -> Result<Self, FileError> {
        let path = dir.join(LOCK_FILE);
        let read_err = |e: std::io::Error| FileError::Read { path: path.display().to_string(), msg: io_reason(&e) };
        let locked = |holder: String| FileError::Locked {
            dir: dir.display().to_string(),
            holder: if holder.is_empty() { "another process".into() } else { holder },
            lock: path.display().to_string(),
        };
        let folder =
            open_folder(dir).map_err(|e| FileError::Read { path: dir.display().to_string(), msg: io_reason(&e) })?;
        let t0 = std::time::Instant::now();
        // A file system that cannot lock a folder (some network ones) leaves the lock file alone to exclude.
        let folder = loop {
            match folder.try_lock() {
                Ok(()) => break Some(folder),
                Err(std::fs::TryLockError::WouldBlock) => {
                    let holder = open_lock_file(&path, false).map(|mut f| read_holder(&mut f)).unwrap_or_default();
                    // A requeued Slurm task may find the lock of its own earlier allocation not yet released (a
                    // cluster file system frees the lock of a dead node's process only when its lease runs out):
                    // it waits for it instead of failing.
                    if own_job(&holder) && t0.elapsed() < STALE_OWN_LOCK_WAIT {
                        std::thread::sleep(std::time::Duration::from_secs(1));
                        continue;
                    }
                    return Err(locked(holder));
                }
                Err(std::fs::TryLockError::Error(_)) => break None,
            }
        };
        let mut file = open_lock_file(&path, true).map_err(read_err)?;
        loop {
            match file.try_lock() {
                Ok(()) => break,
                Err(std::fs::TryLockError::WouldBlock) => {
                    let _ = file.seek(std::io::SeekFrom::Start(0));
                    let holder = read_holder(&mut file);
                    if own_job(&holder) && t0.elapsed() < STALE_OWN_LOCK_WAIT {
                        std::thread::sleep(std::time::Duration::from_secs(1));
                        continue;
                    }
                    return Err(locked(holder));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(read_err(e)),
            }
        }
        // The holder, for a second writer's message (best effort: the lock itself is what excludes).
        let _ = file.seek(std::io::SeekFrom::Start(0));
        let _ = file.set_len(0);
        let _ = file.write_all(holder().as_bytes());
        let _ = file.flush();
        Ok(Self { _folder: folder, _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// How long [`FolderLock::acquire`] waits for a lock that its own Slurm job holds (an earlier allocation of a
/// requeued task) before giving up.
pub const STALE_OWN_LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(120);

/// Whether a lock holder's record names this process's own Slurm job (`SLURM_JOB_ID`, which a requeued task
/// keeps), and not this process.
fn own_job(holder: &str) -> bool {
    same_job(holder, std::env::var("SLURM_JOB_ID").ok().as_deref(), std::process::id())
}

/// [`own_job`] for the job `job` and process `pid`.
fn same_job(holder: &str, job: Option<&str>, pid: u32) -> bool {
    match job {
        Some(job) if !job.is_empty() => {
            let line = holder.lines().next().unwrap_or("");
            line.ends_with(&format!(", Slurm job {job}")) && !line.starts_with(&format!("pid {pid} on host "))
        }
        _ => false,
    }
}

/// Who holds the lock of `dir` (its record: pid, host, Slurm job), or `None` when nobody does (or the folder
/// has no lock file). Reads only: the lock is probed with a shared lock, released at once, and nothing is
/// written.
pub fn lock_holder(dir: &Path) -> Option<String> {
    let record = || {
        let holder = open_lock_file(&dir.join(LOCK_FILE), false).map(|mut f| read_holder(&mut f)).unwrap_or_default();
        Some(if holder.is_empty() { "another process".into() } else { holder })
    };
    if let Ok(folder) = open_folder(dir)
        && let Err(std::fs::TryLockError::WouldBlock) = folder.try_lock_shared()
    {
        return record();
    }
    // A writer of an older build locks the file only.
    let file = open_lock_file(&dir.join(LOCK_FILE), false).ok()?;
    match file.try_lock_shared() {
        Err(std::fs::TryLockError::WouldBlock) => record(),
        _ => None,
    }
}

/// The holder's record in a lock file (at most 4 KiB, trimmed; empty if unreadable).
fn read_holder(file: &mut File) -> String {
    let mut holder = String::new();
    let _ = file.take(4096).read_to_string(&mut holder);
    holder.trim().to_string()
}

/// `pid N on host H` (and the Slurm job, under Slurm).
fn holder() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most `buf.len()` bytes into the buffer we own.
    let host = if unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0 {
        let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "unknown".into()
    };
    let mut s = format!("pid {} on host {host}", std::process::id());
    if let Ok(job) = std::env::var("SLURM_JOB_ID") {
        s.push_str(&format!(", Slurm job {job}"));
    }
    s.push('\n');
    s
}

/// Whether `dir` holds nothing but, possibly, a lock file of ours and the temporary `config.toml.tmp` that a
/// run killed while it wrote its first file leaves (a missing folder counts as empty).
pub fn is_empty_dir(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(entries) => entries.filter_map(Result::ok).all(|e| {
            e.file_name() == LOCK_FILE
                || (e.file_name() == "config.toml.tmp" && e.file_type().is_ok_and(|t| t.is_file()))
        }),
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
    }
}

/// The marker a command leaves in an output folder it made, so that it may write there again.
pub const OUTPUT_MARKER: &str = ".hacesak-output";

/// Whether `dir` may be an output folder of a command whose files are named `own`, without writing anything:
/// a missing or empty folder may; one the command marked before may if it holds nothing but `own` files; any
/// other folder may not, so that nothing of the user's is overwritten.
pub fn check_output_dir(dir: &Path, own: &[&str]) -> Result<(), FileError> {
    check_output_dir_by(dir, &|n| own.contains(&n), &|_| false)
}

/// [`check_output_dir`] with the command's files named by `own`, and `unmarked_ours` saying whether a folder
/// without the marker was written by an older build of the command (for one whose folders older builds did
/// not mark).
pub fn check_output_dir_by(
    dir: &Path,
    own: &dyn Fn(&str) -> bool,
    unmarked_ours: &dyn Fn(&Path) -> bool,
) -> Result<(), FileError> {
    let err = |msg: String| FileError::Read { path: dir.display().to_string(), msg };
    match std::fs::symlink_metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(err(io_reason(&e))),
        Ok(m) if m.file_type().is_symlink() => {
            if !dir.is_dir() {
                return Err(err("is a symbolic link to something that is not a folder".into()));
            }
        }
        Ok(m) if !m.is_dir() => return Err(err("exists and is not a folder".into())),
        Ok(_) => {}
    }
    let entries: Vec<std::fs::DirEntry> =
        std::fs::read_dir(dir).map_err(|e| err(io_reason(&e)))?.filter_map(Result::ok).collect();
    let names: Vec<String> = entries.iter().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    if names.is_empty() {
        return Ok(());
    }
    let ours = names.iter().any(|n| n == OUTPUT_MARKER) || unmarked_ours(dir);
    let foreign = entries
        .iter()
        .zip(&names)
        .find(|(e, n)| *n != OUTPUT_MARKER && !(own(n) && e.file_type().is_ok_and(|t| t.is_file())));
    if !ours || foreign.is_some() {
        let what = foreign.map_or_else(|| names[0].clone(), |(_, n)| n.clone());
        return Err(err(format!("holds files this command did not write (`{what}`); give an empty or new folder")));
    }
    Ok(())
}

/// [`check_output_dir`], then makes the folder and marks it as this command's.
pub fn claim_output_dir(dir: &Path, own: &[&str]) -> Result<(), FileError> {
    claim_output_dir_by(dir, &|n| own.contains(&n), &|_| false)
}

/// [`check_output_dir_by`], then makes the folder and marks it as this command's.
pub fn claim_output_dir_by(
    dir: &Path,
    own: &dyn Fn(&str) -> bool,
    unmarked_ours: &dyn Fn(&Path) -> bool,
) -> Result<(), FileError> {
    check_output_dir_by(dir, own, unmarked_ours)?;
    let err = |msg: String| FileError::Read { path: dir.display().to_string(), msg };
    std::fs::create_dir_all(dir).map_err(|e| err(format!("cannot create: {}", io_reason(&e))))?;
    write_atomic_mode(&dir.join(OUTPUT_MARKER), b"written by hacesak; it may write here again\n", 0o644)
        .map_err(|e| err(format!("cannot write: {}", io_reason(&e))))
}

/// The PNG text chunk (keyword, text) hacesak puts in every picture it writes, by which a later command knows
/// a file at its output path for its own.
pub const PNG_MARK: (&str, &str) = ("Software", "hacesak");

/// Whether the start of a file (`head`) is a PNG that hacesak wrote ([`PNG_MARK`]).
pub fn is_our_png(head: &[u8]) -> bool {
    let mark = [b"tEXt", PNG_MARK.0.as_bytes(), b"\0", PNG_MARK.1.as_bytes()].concat();
    head.starts_with(b"\x89PNG\r\n\x1a\n") && head.windows(mark.len()).any(|w| w == mark.as_slice())
}

/// Whether a single-file output may be written at `path`: nothing is there, or a regular file that `ours`
/// recognises from its first 4 KiB as written by this command before. A link, a device, a pipe, a folder or a
/// file of the user's is refused and left as it is.
pub fn check_output_file(path: &Path, ours: &dyn Fn(&[u8]) -> bool) -> Result<(), FileError> {
    let err = |msg: String| FileError::Read { path: path.display().to_string(), msg };
    if let Some(why) = not_regular(path) {
        return Err(err(format!("{why}; give the path of a new file")));
    }
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(err(io_reason(&e))),
        Ok(_) => {
            let mut head = Vec::new();
            let f = std::fs::OpenOptions::new()
                .read(true)
                .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
                .open(path)
                .map_err(|e| err(io_reason(&e)))?;
            f.take(4096).read_to_end(&mut head).map_err(|e| err(io_reason(&e)))?;
            if ours(&head) {
                Ok(())
            } else {
                Err(err("exists and was not written by hacesak; it is left as it is (give a new name)".into()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hacesak-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn text_is_read_with_a_bound_and_clear_reasons() {
        let d = tmp("text");
        let f = d.join("c.toml");
        std::fs::write(&f, "a = 1\n").unwrap();
        assert_eq!(read_text(&f, 100).unwrap(), "a = 1\n");
        let e = read_text(&f, 3).unwrap_err().to_string();
        assert!(e.contains("larger than 3 bytes"), "{e}");
        // A device is refused before anything is read (an endless one would fill the bound, a terminal block).
        let e = read_text(Path::new("/dev/zero"), MAX_TEXT_BYTES).unwrap_err().to_string();
        assert!(e.contains("is a device"), "{e}");
        let e = read_text(&d, 100).unwrap_err().to_string();
        assert!(e.contains("is a folder") && !e.contains("os error"), "{e}");
        let e = read_text(&d.join("none"), 100).unwrap_err().to_string();
        assert!(e.contains("no such file") && !e.contains("os error"), "{e}");
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        assert!(read_text(&f, 100).unwrap_err().to_string().contains("not UTF-8"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_output_folder_is_taken_only_when_it_holds_nothing_but_our_files() {
        let d = tmp("out");
        let out = d.join("sim");
        claim_output_dir(&out, &["a.csv"]).unwrap();
        std::fs::write(out.join("a.csv"), b"1").unwrap();
        claim_output_dir(&out, &["a.csv"]).unwrap();
        std::fs::write(out.join("notes.txt"), b"mine").unwrap();
        let e = claim_output_dir(&out, &["a.csv"]).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        // A folder we never marked, even holding only names we would write (a run folder's summary.json).
        let run = d.join("run");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("a.csv"), b"theirs").unwrap();
        assert!(claim_output_dir(&run, &["a.csv"]).is_err());
        assert_eq!(std::fs::read(run.join("a.csv")).unwrap(), b"theirs");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn one_writer_per_folder_and_the_second_is_told_who() {
        let d = tmp("lock");
        let first = FolderLock::acquire(&d).unwrap();
        let e = FolderLock::acquire(&d).unwrap_err().to_string();
        assert!(e.contains("in use by") && e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(is_empty_dir(&d), "the lock file alone does not make a folder non-empty");
        let holder = lock_holder(&d).expect("held");
        assert!(holder.starts_with(&format!("pid {} on host ", std::process::id())), "{holder}");
        drop(first);
        assert_eq!(lock_holder(&d), None, "released");
        assert_eq!(lock_holder(&d.join("none")), None, "no lock file");
        let again = FolderLock::acquire(&d).unwrap();
        assert!(again.path().ends_with(LOCK_FILE));
        assert!(!std::fs::read_to_string(again.path()).unwrap().starts_with('\0'), "the record starts at byte 0");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_task_waits_only_for_its_own_jobs_lock() {
        let rec = "pid 41 on host n7, Slurm job 1234";
        assert!(same_job(rec, Some("1234"), 99), "an earlier allocation of this job");
        assert!(!same_job(rec, Some("12345"), 99) && !same_job(rec, Some("123"), 99), "another job");
        assert!(!same_job(rec, None, 99) && !same_job("pid 41 on host n7", Some("1234"), 99), "outside Slurm");
        assert!(!same_job(rec, Some("1234"), 41), "this very process");
    }

    fn mkfifo(p: &Path) {
        let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a NUL-terminated path we own.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0, "mkfifo {}", p.display());
    }

    #[test]
    fn a_pipe_is_read_when_it_has_a_writer_and_refused_when_it_has_none() {
        let d = tmp("pipe");
        let p = d.join("fifo");
        mkfifo(&p);
        let t0 = std::time::Instant::now();
        let e = read_text(&p, 100).unwrap_err().to_string();
        assert!(e.contains("gave nothing") && t0.elapsed() < PIPE_WAIT * 3, "{e}");
        let writer = {
            let p = p.clone();
            std::thread::spawn(move || std::fs::write(&p, "a = 1\n").unwrap())
        };
        assert_eq!(read_text(&p, 100).unwrap(), "a = 1\n");
        writer.join().unwrap();
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn writes_never_go_through_a_link_or_over_what_is_not_a_regular_file() {
        let d = tmp("atomic");
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        let target = d.join("metrics.csv");
        // A link at the file itself, and at its temporary name.
        for at in [target.clone(), temp_path(&target)] {
            std::os::unix::fs::symlink(&victim, &at).unwrap();
            let e = write_atomic(&target, b"rows").unwrap_err().to_string();
            assert!(e.contains("symbolic link") && (at == target || e.contains("metrics.csv.tmp")), "{e}");
            assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
            assert!(std::fs::symlink_metadata(&at).unwrap().file_type().is_symlink(), "the link is left as it is");
            std::fs::remove_file(&at).unwrap();
        }
        // A pipe or a folder is not replaced.
        mkfifo(&target);
        assert!(write_atomic(&target, b"rows").unwrap_err().to_string().contains("named pipe"));
        std::fs::remove_file(&target).unwrap();
        std::fs::create_dir(&target).unwrap();
        assert!(write_atomic(&target, b"rows").unwrap_err().to_string().contains("folder"));
        std::fs::remove_dir(&target).unwrap();
        // What a killed write left at the temporary name is replaced; the file is written.
        std::fs::write(temp_path(&target), b"half").unwrap();
        write_atomic(&target, b"rows").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"rows");
        assert!(!temp_path(&target).exists());
        // A subfolder that is a link is refused.
        std::os::unix::fs::symlink(&d, d.join("tb")).unwrap();
        assert!(make_subdir(&d.join("tb")).unwrap_err().to_string().contains("symbolic link"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn run_files_are_read_only_where_they_are_and_within_their_bound() {
        let d = tmp("runfile");
        let f = d.join("checkpoint.bin");
        std::fs::File::create(&f).unwrap().set_len(1 << 33).unwrap(); // sparse: 8 GiB that take no space
        let t0 = std::time::Instant::now();
        let e = read_run_file(&f, 1 << 20).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData, "{e}");
        assert!(t0.elapsed().as_secs() < 5, "refused by its size, not read");
        std::fs::remove_file(&f).unwrap();
        std::os::unix::fs::symlink("/dev/zero", &f).unwrap();
        assert!(read_run_file(&f, 1 << 20).unwrap_err().to_string().contains("symbolic link"));
        std::fs::remove_file(&f).unwrap();
        mkfifo(&f);
        assert!(read_run_file(&f, 1 << 20).unwrap_err().to_string().contains("named pipe"));
        assert_eq!(read_small(&f, 100), None, "a status line never waits on a pipe");
        std::fs::remove_file(&f).unwrap();
        std::fs::write(&f, b"12345").unwrap();
        assert_eq!(read_run_file(&f, 5).unwrap(), b"12345");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_single_output_file_replaces_only_an_earlier_one_of_ours() {
        let d = tmp("outfile");
        let p = d.join("map.png");
        check_output_file(&p, &is_our_png).unwrap();
        std::fs::write(&p, b"\x89PNG\r\n\x1a\nthe user's picture").unwrap();
        assert!(check_output_file(&p, &is_our_png).unwrap_err().to_string().contains("not written by hacesak"));
        std::fs::write(&p, [&b"\x89PNG\r\n\x1a\n...."[..], b"tEXtSoftware\0hacesak"].concat()).unwrap();
        check_output_file(&p, &is_our_png).unwrap();
        std::fs::remove_file(&p).unwrap();
        std::os::unix::fs::symlink("/dev/null", &p).unwrap();
        assert!(check_output_file(&p, &is_our_png).unwrap_err().to_string().contains("symbolic link"));
        assert!(check_output_file(Path::new("/dev/null"), &is_our_png).unwrap_err().to_string().contains("device"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn deleting_or_replacing_the_lock_file_lets_no_second_writer_in() {
        let d = tmp("unlink");
        let first = FolderLock::acquire(&d).unwrap();
        std::fs::remove_file(first.path()).unwrap();
        let e = FolderLock::acquire(&d).unwrap_err().to_string();
        assert!(e.contains("in use by"), "{e}");
        assert!(lock_holder(&d).is_some(), "still held");
        // A link planted at the lock file's name is refused, not followed.
        drop(first);
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        std::os::unix::fs::symlink(&victim, d.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&d).unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_atomic_write_leaves_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("hacesak-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("checkpoint.bin/occupied")).unwrap();
        // A folder where the file belongs is refused, and nothing is left at the temporary name.
        let e = write_atomic(&dir.join("checkpoint.bin"), b"data").unwrap_err().to_string();
        assert!(e.contains("checkpoint.bin"), "{e}");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("checkpoint.bin")], "the temporary file was left behind");
        write_atomic(&dir.join("summary.json"), b"{}").unwrap();
        assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), b"{}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
