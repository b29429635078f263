//! A run folder's lifecycle: creating one, resuming or opening one (read-only), the one-writer lock, reading
//! its `config.toml` and `metrics.csv`, and writing its results. What a checkpoint holds of a trainer is
//! `state.rs`'s.

use std::path::{Path, PathBuf};

use super::{RunError, Trainer, next_checkpoint};
use crate::checkpoint;
use crate::config::{RunConfig, invalid};
use crate::files::{FolderLock, MAX_TEXT_BYTES, io_reason, is_empty_dir, read_text, write_atomic};
use crate::metrics::{LEVEL_COLUMNS, MetricsRow, RUN_COLUMNS, parse_metrics_strict};

/// Names a new run folder `runs/{env}__{variant}__{seed}__{UTC time}`.
pub fn default_run_dir(root: &Path, cfg: &RunConfig) -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    root.join(format!("{}__{}__{}__{}", cfg.env, cfg.variant, cfg.seed, utc_stamp(secs)))
}

/// `YYYYmmddTHHMMSS` for a Unix time (UTC).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil-from-days (H. Hinnant).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}T{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// Whether the `summary.json` in run folder `dir` says the run finished (false when it is missing, does not
/// parse, or lacks the field; read loosely, so summaries of older builds count too).
pub fn summary_finished(dir: &Path) -> bool {
    crate::files::read_small(&dir.join("summary.json"), MAX_TEXT_BYTES)
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|v| v.get("finished").and_then(serde_json::Value::as_bool))
        .unwrap_or(false)
}

/// The largest `metrics.csv` a run of `cfg` writes: a row per evaluation, of at most 48 bytes a column (the bound
/// a reader checks before it reads one).
pub fn metrics_cap(cfg: &RunConfig) -> u64 {
    let c = &cfg.train;
    let rows = (c.episodes / c.eval_every.max(1)) as u64 + 4;
    let columns = (RUN_COLUMNS.len() + cfg.levels * LEVEL_COLUMNS.len()) as u64;
    rows.saturating_add(1).saturating_mul(columns.saturating_mul(48)).saturating_add(4096)
}

/// An error of the run folder's file or folder `dir`: what failed, and why.
pub(super) fn folder_err(dir: &Path, what: &str, e: &std::io::Error) -> RunError {
    RunError::Folder(format!("{}: {what}: {}", dir.display(), io_reason(e)))
}

impl Trainer {
    /// Creates a new run folder (it must not exist or be empty) and writes `config.toml`. Everything that can
    /// be checked is checked before the folder is made, so bad input leaves nothing behind.
    pub fn create(cfg: RunConfig, dir: PathBuf) -> Result<Self, RunError> {
        let mut t = Self::build(cfg, dir)?;
        let not_empty = |dir: &Path| {
            RunError::Folder(format!(
                "{} already exists and is not empty (use --resume to continue a run)",
                dir.display()
            ))
        };
        if t.dir.exists() && !is_empty_dir(&t.dir) {
            return Err(not_empty(&t.dir));
        }
        std::fs::create_dir_all(&t.dir).map_err(|e| folder_err(&t.dir, "cannot create", &e))?;
        t.lock = Some(FolderLock::acquire(&t.dir)?);
        // Checked again under the lock: another writer may have come between the first check and the lock.
        if !is_empty_dir(&t.dir) {
            return Err(not_empty(&t.dir));
        }
        write_atomic(&t.dir.join("config.toml"), t.cfg.to_toml().as_bytes())?;
        Ok(t)
    }

    /// A trainer that does not write anything (benchmarks).
    pub fn detached(cfg: RunConfig) -> Result<Self, RunError> {
        Self::build(cfg, PathBuf::new())
    }

    /// Reads a run folder's `config.toml`.
    fn read_config(dir: &Path) -> Result<RunConfig, RunError> {
        if !dir.is_dir() {
            return Err(RunError::Folder(format!("{}: no such run folder", dir.display())));
        }
        let cfg_path = dir.join("config.toml");
        if std::fs::symlink_metadata(&cfg_path).is_err() {
            if is_empty_dir(dir) {
                return Err(RunError::Folder(format!(
                    "{}: holds no run yet (stopped before it wrote its config.toml); train it again with the \
                     command that made it",
                    dir.display()
                )));
            }
            return Err(RunError::Folder(format!("{}: not a run folder (it has no config.toml)", dir.display())));
        }
        let text = read_text(&cfg_path, MAX_TEXT_BYTES)?;
        Ok(RunConfig::from_toml(&cfg_path.display().to_string(), &text)?)
    }

    /// Writes the raised budget into `config.toml` without upgrading the file: only its `episodes` line
    /// changes, so a file of an older format keeps it ([`crate::config::with_episodes`]); the new file must
    /// read back as the configuration being run, or the canonical text is written instead.
    fn write_budget(&self) -> Result<(), RunError> {
        let path = self.dir.join("config.toml");
        let text = read_text(&path, MAX_TEXT_BYTES)?;
        let origin = path.display().to_string();
        let edited = crate::config::with_episodes(&text, self.cfg.train.episodes)
            .filter(|t| RunConfig::from_toml(&origin, t).is_ok_and(|c| c == self.cfg));
        let text = edited.unwrap_or_else(|| self.cfg.to_toml());
        Ok(write_atomic(&path, text.as_bytes())?)
    }

    /// Continues the run in `dir` (taking its lock: one writer per run folder) from its last checkpoint, or,
    /// when it was interrupted before its first checkpoint, starts it again from its `config.toml`. `episodes`
    /// raises the budget if given; a budget below the episodes already trained is refused, as is one for a
    /// checkpoint of an older build.
    pub fn resume(dir: PathBuf, episodes: Option<usize>) -> Result<Self, RunError> {
        Self::read_config(&dir)?;
        let lock = FolderLock::acquire(&dir)?;
        // Read again under the lock: what a writer that just finished left is what counts.
        let mut cfg = Self::read_config(&dir)?;
        if let Some(n) = episodes {
            cfg.train.episodes = n;
            cfg.validate()?;
        }
        let mut t = Self::build(cfg, dir)?;
        t.lock = Some(lock);
        let ckpt = t.dir.join("checkpoint.bin");
        if std::fs::symlink_metadata(&ckpt).is_ok() {
            let (h, sections) = checkpoint::read(&ckpt, t.checkpoint_cap())?;
            if let Some(n) = episodes
                && n < h.train_episodes
            {
                return Err(invalid(
                    "train.episodes",
                    format!(
                        "--episodes {n} is below the {} episodes this run has already trained (give at least {})",
                        h.train_episodes, h.train_episodes
                    ),
                )
                .into());
            }
            t.restore(&ckpt, h, sections)?;
        } else {
            // Killed before its first checkpoint: nothing learned is lost by starting again (the first
            // evaluation rewrites metrics.csv and summary.json from the new start). A run whose results reach
            // past its first checkpoint, or that finished, has lost its checkpoint some other way: starting it
            // again would replace results that cannot be made again, so it is refused.
            let finished = summary_finished(&t.dir);
            let first_ckpt = next_checkpoint(0, t.cfg.train.checkpoint_every);
            let reached = t.read_metrics()?.iter().map(|r| r.train_episodes).max().unwrap_or(0);
            if finished || reached >= first_ckpt {
                return Err(RunError::Folder(format!(
                    "{}: no checkpoint to resume from, but its results reach {} ({reached} episodes); they are \
                     left as they are (train it again into a new folder with --config {}/config.toml)",
                    t.dir.display(),
                    if finished { "the end of the run" } else { "past its first checkpoint" },
                    t.dir.display()
                )));
            }
            t.rows.clear();
            t.restarted = true;
        }
        if t.weights_only && episodes.is_some() {
            return Err(t.weights_only_error());
        }
        if episodes.is_some() {
            t.write_budget()?;
        }
        Ok(t)
    }

    /// Opens a run folder read-only and restores its last checkpoint (evaluation, inspection, pictures): no
    /// lock is taken, so a run being trained can be looked at, and nothing is written.
    pub fn open(dir: &Path) -> Result<Self, RunError> {
        let cfg = Self::read_config(dir)?;
        let mut t = Self::build(cfg, dir.to_path_buf())?;
        let ckpt = t.dir.join("checkpoint.bin");
        if std::fs::symlink_metadata(&ckpt).is_err() {
            return Err(RunError::Folder(format!(
                "{}: no checkpoint yet (the run has not reached its first checkpoint)",
                dir.display()
            )));
        }
        let (h, sections) = checkpoint::read(&ckpt, t.checkpoint_cap())?;
        t.restore(&ckpt, h, sections)?;
        Ok(t)
    }

    /// Refuses to write into a folder opened read-only ([`Trainer::open`]).
    pub(super) fn check_writer(&self) -> Result<(), RunError> {
        if self.lock.is_none() {
            return Err(RunError::Folder(format!(
                "{}: opened read-only; use Trainer::resume to train it",
                self.dir.display()
            )));
        }
        Ok(())
    }

    /// The run's `metrics.csv` (none: no rows), refused with the line that does not read: a resumed run keeps
    /// every row it wrote, or says why not and leaves the file as it is.
    pub(super) fn read_metrics(&self) -> Result<Vec<MetricsRow>, RunError> {
        let path = self.dir.join("metrics.csv");
        let bytes = match crate::files::read_run_file(&path, self.metrics_cap()) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(folder_err(&path, "cannot be read", &e)),
        };
        let damaged = |why: String| {
            RunError::Folder(format!(
                "{}: {why}; the file is left as it is (repair or remove that line to resume)",
                path.display()
            ))
        };
        let text = String::from_utf8(bytes).map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
            damaged(format!("line {line}: not UTF-8 text (byte {at})"))
        })?;
        parse_metrics_strict(&text, self.learner.agent().levels.len()).map_err(damaged)
    }

    /// The largest `metrics.csv` this run writes ([`metrics_cap`]).
    pub(super) fn metrics_cap(&self) -> u64 {
        metrics_cap(&self.cfg)
    }

    /// Writes the run's results as they stand (`metrics.csv`, `curve.svg`, the TensorBoard file, `summary.json`);
    /// a detached trainer writes nothing.
    pub(super) fn write_results(&self, finished: bool) -> Result<(), RunError> {
        if self.dir.as_os_str().is_empty() {
            return Ok(());
        }
        write_atomic(&self.dir.join("metrics.csv"), self.metrics_csv().as_bytes())?;
        let title = format!("{} / {} / seed {}", self.cfg.env, self.cfg.variant, self.cfg.seed);
        write_atomic(&self.dir.join("curve.svg"), crate::plot::curve_svg(&self.rows, &title).as_bytes())?;
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        let tb = self.dir.join("tb");
        crate::files::make_subdir(&tb).map_err(|e| folder_err(&tb, "cannot create", &e))?;
        let events = crate::tensorboard::event_file(&self.rows, now - self.wall_s);
        write_atomic(&tb.join(crate::tensorboard::FILE_NAME), &events)?;
        let json = serde_json::to_string_pretty(&self.summary(finished)).unwrap_or_default();
        write_atomic(&self.dir.join("summary.json"), json.as_bytes())?;
        Ok(())
    }

    /// The metrics rows so far as `metrics.csv`'s text.
    pub(super) fn metrics_csv(&self) -> String {
        let mut csv = MetricsRow::csv_header(self.learner.agent().levels.len());
        csv.push('\n');
        for r in &self.rows {
            csv.push_str(&r.csv());
            csv.push('\n');
        }
        csv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000");
        assert_eq!(utc_stamp(1_797_170_400), "20261213T140000");
    }
}
