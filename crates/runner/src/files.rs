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
use std::path::{Path, PathBuf};

/// The largest configuration or experiment file read (1 MiB; the largest shipped one is under 4 KiB).
pub const MAX_TEXT_BYTES: u64 = 1 << 20;

/// The lock file a writer holds in its folder.
pub const LOCK_FILE: &str = ".hacesak.lock";

/// Problems reading a file or taking a folder.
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

/// Reads `path` as UTF-8 text of at most `max` bytes.
pub fn read_text(path: &Path, max: u64) -> Result<String, FileError> {
    let err = |msg: String| FileError::Read { path: path.display().to_string(), msg };
    let meta = std::fs::metadata(path).map_err(|e| err(io_reason(&e)))?;
    if meta.is_dir() {
        return Err(err("is a folder, not a file".into()));
    }
    let f = File::open(path).map_err(|e| err(io_reason(&e)))?;
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes).map_err(|e| err(io_reason(&e)))?;
    if bytes.len() as u64 > max {
        return Err(err(format!("larger than {max} bytes; this is not a configuration file")));
    }
    String::from_utf8(bytes).map_err(|e| err(format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}

/// An exclusive lock on a folder (see the module documentation).
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    path: PathBuf,
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist) or says who holds it; never waits.
    pub fn acquire(dir: &Path) -> Result<Self, FileError> {
        let path = dir.join(LOCK_FILE);
        let read_err = |e: std::io::Error| FileError::Read { path: path.display().to_string(), msg: io_reason(&e) };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(read_err)?;
        let t0 = std::time::Instant::now();
        loop {
            match file.try_lock() {
                Ok(()) => break,
                Err(std::fs::TryLockError::WouldBlock) => {
                    let _ = file.seek(std::io::SeekFrom::Start(0));
                    let holder = read_holder(&mut file);
                    // A requeued Slurm task may find the lock of its own earlier allocation not yet released (a
                    // cluster file system frees the lock of a dead node's process only when its lease runs out):
                    // it waits for it instead of failing.
                    if own_job(&holder) && t0.elapsed() < STALE_OWN_LOCK_WAIT {
                        std::thread::sleep(std::time::Duration::from_secs(1));
                        continue;
                    }
                    return Err(FileError::Locked {
                        dir: dir.display().to_string(),
                        holder: if holder.is_empty() { "another process".into() } else { holder },
                        lock: path.display().to_string(),
                    });
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(read_err(e)),
            }
        }
        // The holder, for a second writer's message (best effort: the lock itself is what excludes).
        let _ = file.seek(std::io::SeekFrom::Start(0));
        let _ = file.set_len(0);
        let _ = file.write_all(holder().as_bytes());
        let _ = file.flush();
        Ok(Self { _file: file, path })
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
    let mut file = std::fs::File::open(dir.join(LOCK_FILE)).ok()?;
    match file.try_lock_shared() {
        Ok(()) => None,
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = read_holder(&mut file);
            Some(if holder.is_empty() { "another process".into() } else { holder })
        }
        Err(std::fs::TryLockError::Error(_)) => None,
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

/// Whether `dir` holds nothing but, possibly, a lock file of ours (a missing folder counts as empty).
pub fn is_empty_dir(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(entries) => entries.filter_map(Result::ok).all(|e| e.file_name() == LOCK_FILE),
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
    }
}

/// The marker a command leaves in an output folder it made, so that it may write there again.
pub const OUTPUT_MARKER: &str = ".hacesak-output";

/// Whether `dir` may be an output folder of a command whose files are named `own`, without writing anything:
/// a missing or empty folder may; one the command marked before may if it holds nothing but `own` files; any
/// other folder may not, so that nothing of the user's is overwritten.
pub fn check_output_dir(dir: &Path, own: &[&str]) -> Result<(), FileError> {
    let err = |msg: String| FileError::Read { path: dir.display().to_string(), msg };
    if dir.exists() {
        if !dir.is_dir() {
            return Err(err("exists and is not a folder".into()));
        }
        let names: Vec<String> = std::fs::read_dir(dir)
            .map_err(|e| err(io_reason(&e)))?
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        let ours = names.iter().any(|n| n == OUTPUT_MARKER);
        let foreign: Vec<&String> =
            names.iter().filter(|n| *n != OUTPUT_MARKER && !own.contains(&n.as_str())).collect();
        if !names.is_empty() && (!ours || !foreign.is_empty()) {
            let what = foreign.first().map_or_else(|| names[0].clone(), |n| (*n).clone());
            return Err(err(format!("holds files this command did not write (`{what}`); give an empty or new folder")));
        }
    }
    Ok(())
}

/// [`check_output_dir`], then makes the folder and marks it as this command's.
pub fn claim_output_dir(dir: &Path, own: &[&str]) -> Result<(), FileError> {
    check_output_dir(dir, own)?;
    let err = |msg: String| FileError::Read { path: dir.display().to_string(), msg };
    std::fs::create_dir_all(dir).map_err(|e| err(format!("cannot create: {}", io_reason(&e))))?;
    std::fs::write(dir.join(OUTPUT_MARKER), b"written by hacesak; it may write here again\n")
        .map_err(|e| err(format!("cannot write: {}", io_reason(&e))))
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
        // An endless device is cut at the bound, not read to exhaustion.
        let e = read_text(Path::new("/dev/zero"), MAX_TEXT_BYTES).unwrap_err().to_string();
        assert!(e.contains("larger than"), "{e}");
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
}
