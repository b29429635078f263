//! One run: train with periodic greedy evaluation, write metrics, summary and checkpoints; resume; evaluate a
//! saved run.
//!
//! A run folder holds `config.toml` (resolved), `metrics.csv` (one row per evaluation), `curve.svg` (its
//! picture), `summary.json` and `checkpoint.bin`. Every file is replaced atomically ([`write_atomic`], `files.rs`), so a run killed at any moment leaves
//! the last complete version of each. Resuming restores networks, optimiser state, replay buffers, random
//! streams and counters from `checkpoint.bin`; episodes in flight at the checkpoint are restarted (with one
//! environment a checkpoint falls between episodes, so the resumed run is identical to an uninterrupted one).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

mod learner;

use hacesak_env::{BatchEnv, EnvError, Task};
use hacesak_hac::agent::Level;
use hacesak_hac::nets::{NetError, Restored};
use hacesak_hac::replay::ReplayBuffer;
use hacesak_hac::{Agent, EpisodeResult, IterHac, coord_spec};

use self::learner::Learner;
use crate::checkpoint::{self, CheckpointError, Header, LevelSections, Sections};
use crate::config::{ConfigError, RunConfig, invalid};
use crate::files::{FileError, FolderLock, MAX_TEXT_BYTES, io_reason, is_empty_dir, read_text, write_atomic};
use crate::memory::check_memory;
pub use crate::metrics::{EvalResult, LevelRow, MetricsRow, parse_metrics};
use crate::metrics::{LEVEL_COLUMNS, RUN_COLUMNS, parse_metrics_strict};

/// Random stream of training environments.
pub const STREAM_ENV_TRAIN: u64 = hacesak_env::streams::ENV_TRAIN;
/// Random stream of evaluation environments (the same episodes at every evaluation).
pub const STREAM_ENV_EVAL: u64 = hacesak_env::streams::ENV_EVAL;
/// Random stream of the held-out samples behind `clark_held_out`.
pub const STREAM_HELD_OUT: u64 = hacesak_env::streams::HELD_OUT;
/// Mini-agent stream offset of evaluation coordinators.
pub const STREAM_AGENT_EVAL: u64 = hacesak_env::streams::AGENT_EVAL;

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad task parameters.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Checkpoint or file problem.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Learning failed (e.g. a NaN loss).
    #[error(transparent)]
    Net(#[from] NetError),
    /// A run folder problem.
    #[error("{0}")]
    Folder(String),
    /// A file that could not be read, or a folder another process writes to.
    #[error(transparent)]
    File(#[from] FileError),
    /// The run was asked to stop ([`Trainer::set_cancel`]) and stopped at an episode's end, after writing its
    /// results and a checkpoint: it resumes from there.
    #[error(
        "{dir}: interrupted after {done} of {total} training episodes; checkpoint written, resume with `hacesak train --resume {dir}`"
    )]
    Interrupted {
        /// The run folder.
        dir: String,
        /// Training episodes done.
        done: usize,
        /// The budget.
        total: usize,
    },
}

/// The exit status of a `hacesak train` (and `sweep`) that was interrupted by SIGTERM or SIGINT after writing a
/// checkpoint: "interrupted, resumable" (`EX_TEMPFAIL` of `sysexits.h`). A second signal ends the process at
/// once, with status 130 (SIGINT) or 143 (SIGTERM), losing at most what the last checkpoint did not hold.
pub const EXIT_INTERRUPTED: u8 = 75;

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Task.
    pub env: String,
    /// Variant.
    pub variant: String,
    /// Seed.
    pub seed: u64,
    /// Levels.
    pub levels: usize,
    /// Training episodes finished.
    pub train_episodes: usize,
    /// Primitive steps in training.
    pub env_steps: u64,
    /// Seconds of training (evaluation excluded).
    pub wall_s: f64,
    /// Last evaluation's HAC success.
    pub final_success_hac: f64,
    /// Last evaluation's final-L2 success.
    pub final_success_final_l2: f64,
    /// Training primitive actions per second, learning included.
    pub actions_per_s: f64,
    /// Whether the budget was used up.
    pub finished: bool,
}

/// Progress events for the command line.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// Training episodes finished so far.
    Episodes {
        /// Finished.
        done: usize,
        /// Budget.
        total: usize,
        /// Training actions per second so far.
        actions_per_s: f64,
    },
    /// An evaluation row was written.
    Eval(&'a MetricsRow),
}

/// Runs greedy evaluation episodes of `agent` on `task`: `episodes` episodes, `envs` at a time, the same
/// episodes (starts and goals) every call for a given seed.
pub fn evaluate(
    agent: &mut Agent,
    task: &Arc<dyn Task>,
    cfg: &RunConfig,
    episodes: usize,
) -> Result<EvalResult, RunError> {
    if episodes > crate::config::MAX_EVAL_EPISODES {
        return Err(invalid(
            "train.eval_episodes",
            format!("{episodes} evaluation episodes is more than the limit {}", crate::config::MAX_EVAL_EPISODES),
        )
        .into());
    }
    let m = cfg.train.eval_envs.min(episodes).max(1);
    let mut batch = BatchEnv::new(task.clone(), m, cfg.seed, STREAM_ENV_EVAL, cfg.train.threads)?;
    let spec = coord_spec(&cfg.hac, task.spec(), false);
    let mut coord = IterHac::new(spec, &batch, cfg.seed, STREAM_AGENT_EVAL);
    let (mut started, mut results) = (0usize, Vec::new());
    let mut done = Vec::new();
    while results.len() < episodes {
        admit_episodes(&mut coord, &mut started, episodes);
        done.clear();
        coord.step(&mut batch, agent, &mut done);
        results.extend(done.iter().copied());
    }
    Ok(summarise(&results))
}

/// Before a step: each environment about to start an episode starts one if fewer than `budget` have been
/// `started`, and is stopped otherwise (so that exactly `budget` episodes run, whatever the batch size).
fn admit_episodes(coord: &mut IterHac, started: &mut usize, budget: usize) {
    for e in 0..coord.len() {
        if coord.is_active(e) && coord.needs_reset(e) {
            if *started < budget {
                *started += 1;
            } else {
                coord.set_active(e, false);
            }
        }
    }
}

fn summarise(r: &[EpisodeResult]) -> EvalResult {
    let n = r.len().max(1) as f64;
    EvalResult {
        success_hac: r.iter().filter(|e| e.success_hac).count() as f64 / n,
        success_final_l2: r.iter().filter(|e| e.success_final_l2).count() as f64 / n,
        mean_return: r.iter().map(|e| e.ret as f64).sum::<f64>() / n,
        mean_steps: r.iter().map(|e| e.steps as f64).sum::<f64>() / n,
        success_task: r.iter().filter(|e| e.success_task).count() as f64 / n,
        task_return: r.iter().map(|e| e.task_return).sum::<f64>() / n,
        task_measure: {
            let m: Vec<f64> = r.iter().filter_map(|e| e.task_measure).collect();
            if m.is_empty() { f64::NAN } else { m.iter().sum::<f64>() / m.len() as f64 }
        },
    }
}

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

/// A training run in progress.
pub struct Trainer {
    cfg: RunConfig,
    dir: PathBuf,
    task: Arc<dyn Task>,
    /// The agent, and how it learns.
    learner: Learner,
    batch: BatchEnv,
    coord: IterHac,
    rows: Vec<MetricsRow>,
    train_episodes: usize,
    started: usize,
    env_steps: u64,
    wall_s: f64,
    next_eval: usize,
    next_ckpt: usize,
    window: (usize, usize),
    /// Seconds spent in level updates, or waiting for them with `train.overlap_updates` (for `bench`).
    pub learn_s: f64,
    observer: Option<StateObserver>,
    /// The checkpoint held an older build's networks: weights restored, optimiser states not.
    weights_only: bool,
    /// [`Trainer::resume`] found no checkpoint and started the run again from its `config.toml`.
    restarted: bool,
    /// The run folder's lock, held by a trainer that writes to it (none for [`Trainer::open`] and
    /// [`Trainer::detached`]).
    lock: Option<FolderLock>,
    /// Set by another thread (a signal handler, the Python package) to stop [`Trainer::run`] at the next
    /// episode's end.
    cancel: Option<Arc<std::sync::atomic::AtomicBool>>,
}

/// Called after every training step with the state of each active environment.
pub type StateObserver = Box<dyn FnMut(&[f32]) + Send>;

fn folder_err(dir: &Path, what: &str, e: &std::io::Error) -> RunError {
    RunError::Folder(format!("{}: {what}: {}", dir.display(), io_reason(e)))
}

impl Trainer {
    fn build(cfg: RunConfig, dir: PathBuf) -> Result<Self, RunError> {
        cfg.validate()?;
        let task = cfg.env.make()?;
        if let Some(budget) = crate::memory::memory_budget() {
            check_memory(&cfg, task.as_ref(), &budget)?;
        }
        let learner = Learner::new(Agent::new(&cfg.hac, task.spec(), cfg.seed), &cfg.train);
        let batch = BatchEnv::new(task.clone(), cfg.train.envs, cfg.seed, STREAM_ENV_TRAIN, cfg.train.threads)?;
        let coord = IterHac::new(coord_spec(&cfg.hac, task.spec(), true), &batch, cfg.seed, 0);
        Ok(Self {
            learner,
            next_eval: 0,
            next_ckpt: next_checkpoint(0, cfg.train.checkpoint_every),
            cfg,
            dir,
            task,
            batch,
            coord,
            rows: Vec::new(),
            train_episodes: 0,
            started: 0,
            env_steps: 0,
            wall_s: 0.0,
            window: (0, 0),
            learn_s: 0.0,
            observer: None,
            weights_only: false,
            restarted: false,
            lock: None,
            cancel: None,
        })
    }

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
            write_atomic(&t.dir.join("config.toml"), t.cfg.to_toml().as_bytes())?;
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

    fn weights_only_error(&self) -> RunError {
        RunError::Folder(format!(
            "{}: this checkpoint holds the burn networks of an older build (DDPG up to commit 302c573, the \
             surprise explorer's up to the native Lewis and Clark): their weights load, so `eval`, `inspect` and \
             `plot-episode` work, but their optimiser states do not, so training cannot resume exactly; resume it \
             with that build",
            self.dir.display()
        ))
    }

    fn restore(&mut self, path: &Path, h: Header, sections: Vec<Vec<u8>>) -> Result<(), RunError> {
        let k = self.learner.agent().levels.len();
        let corrupt = |msg: String| CheckpointError::Corrupt { path: path.display().to_string(), msg };
        // The level sections the file holds (its metrics rows, where it has them, not counted).
        let held = sections.len() - usize::from(sections.len() == LevelSections::COUNT * k + 1);
        let streams_match =
            h.level_rngs.len() == k && h.agent_rngs.len() == self.coord.len() && h.env_rngs.len() == self.batch.len();
        let Some(sections) = Sections::decode(sections, k).filter(|_| streams_match) else {
            return Err(corrupt(format!(
                "it does not match this run: it holds {held} sections, {} level, {} agent and {} environment streams; \
                 this run needs {} sections ({} per level), {k}, {} and {} (written by another \
                 version of hacesak, or for another configuration?)",
                h.level_rngs.len(),
                h.agent_rngs.len(),
                h.env_rngs.len(),
                LevelSections::COUNT * k,
                LevelSections::COUNT,
                self.coord.len(),
                self.batch.len()
            ))
            .into());
        };
        // A metrics.csv that does not read is refused even where the checkpoint has the rows: it is left as it is.
        let on_disk = self.read_metrics()?;
        let rows = match sections.metrics {
            Some(bytes) => {
                let text = String::from_utf8(bytes).map_err(|_| corrupt("its metrics rows are not UTF-8".into()))?;
                parse_metrics_strict(&text, k).map_err(|e| corrupt(format!("its metrics rows: {e}")))?
            }
            None => on_disk,
        };
        let evaluated = rows.iter().any(|r| r.train_episodes == h.train_episodes);
        self.check_header(&h, evaluated).map_err(|msg| corrupt(format!("its header {msg}")))?;
        for (i, (level, s)) in self.learner.agent_mut().levels.iter_mut().zip(sections.levels).enumerate() {
            let restored = restore_level(level, i, s, &h).map_err(corrupt)?;
            self.weights_only |= restored == Restored::WeightsOnly;
        }
        self.coord.set_rngs(h.agent_rngs);
        self.batch.set_rngs(h.env_rngs);
        self.coord.reset_all();
        self.train_episodes = h.train_episodes;
        self.started = h.train_episodes;
        self.env_steps = h.env_steps;
        self.wall_s = h.wall_s;
        self.next_eval = h.next_eval;
        self.window = h.train_window;
        self.learner.set_due(h.pending_updates);
        if let Some(p) = h.pending.as_ref() {
            for (l, (u, s)) in self.learner.agent_mut().levels.iter_mut().zip(p.updates.iter().zip(&p.surprise)) {
                l.stats = *u;
                if let Some(sp) = l.surprise.as_mut() {
                    sp.nets.set_raw_stats(*s);
                }
            }
            self.coord.set_explore_stats(&p.explore);
        }
        self.next_ckpt = next_checkpoint(h.train_episodes, self.cfg.train.checkpoint_every);
        // Keep the metrics rows up to the checkpoint; later rows will be produced again.
        self.rows = rows.into_iter().filter(|r| r.train_episodes <= h.train_episodes).collect();
        Ok(())
    }

    /// Checks a checkpoint header's counters against each other and this run's configuration, so that a file
    /// with a valid CRC but impossible values (altered, or of another run) is refused instead of trained on.
    /// `evaluated`: whether the run's rows hold an evaluation at the checkpoint's episode.
    fn check_header(&self, h: &Header, evaluated: bool) -> Result<(), String> {
        let n = self.coord.len();
        let c = &self.cfg.train;
        // Every finished episode took at most the task's budget of steps, and each resume (at most one per
        // checkpoint, so per finished episode, and one more) dropped at most `n` episodes in flight.
        let max_steps = (h.train_episodes as u64 + 1)
            .saturating_mul(n as u64 + 1)
            .saturating_mul(self.task.spec().max_actions.max(1) as u64);
        let max_pending = if c.overlap_updates { self.cfg.hac.updates_per_episode.saturating_mul(n) } else { 0 };
        let problems = [
            (
                h.train_episodes > c.episodes,
                format!("says {} episodes, past the run's budget of {}", h.train_episodes, c.episodes),
            ),
            (
                h.env_steps < h.train_episodes as u64 || h.env_steps > max_steps,
                format!(
                    "says {} steps for {} episodes (between {} and {max_steps} are possible)",
                    h.env_steps, h.train_episodes, h.train_episodes
                ),
            ),
            (!(h.wall_s.is_finite() && h.wall_s >= 0.0), format!("says {} s of training", h.wall_s)),
            (
                (evaluated && h.next_eval <= h.train_episodes)
                    || h.next_eval > h.train_episodes.saturating_add(c.eval_every),
                format!(
                    "says the next evaluation is at episode {} after {} episodes, evaluated every {} (it must come \
                     after the last one, at most {} episodes on)",
                    h.next_eval, h.train_episodes, c.eval_every, c.eval_every
                ),
            ),
            (
                h.train_window.0 > h.train_window.1 || h.train_window.1 > h.train_episodes,
                format!(
                    "says {} successes in {} training episodes since the last evaluation (of {} in all)",
                    h.train_window.0, h.train_window.1, h.train_episodes
                ),
            ),
            (
                h.pending_updates > max_pending,
                format!(
                    "says {} updates are due, more than the {max_pending} one round can ask for \
                     (hac.updates_per_episode × train.envs, with train.overlap_updates)",
                    h.pending_updates
                ),
            ),
            (
                h.surprise_stored.iter().any(|&s| s > h.env_steps),
                format!("says more transitions stored ({:?}) than steps taken ({})", h.surprise_stored, h.env_steps),
            ),
        ];
        match problems.into_iter().find(|(bad, _)| *bad) {
            Some((_, msg)) => Err(msg),
            None => Ok(()),
        }
    }

    /// The largest checkpoint this run can write: its buffers at capacity and its networks with their
    /// optimiser states ([`hacesak_hac::agent::memory_bytes`]), twice over, plus the header and metrics rows.
    fn checkpoint_cap(&self) -> u64 {
        let need = hacesak_hac::agent::memory_bytes(&self.cfg.hac, self.task.spec()).total();
        need.saturating_mul(2).saturating_add(self.metrics_cap()).saturating_add(64 << 20)
    }

    fn metrics_cap(&self) -> u64 {
        metrics_cap(&self.cfg)
    }

    /// The run's `metrics.csv` (none: no rows), refused with the line that does not read: a resumed run keeps
    /// every row it wrote, or says why not and leaves the file as it is.
    fn read_metrics(&self) -> Result<Vec<MetricsRow>, RunError> {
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

    /// Observes the state of every active training environment after every step (exploration maps).
    pub fn set_observer(&mut self, f: StateObserver) {
        self.observer = Some(f);
    }

    /// The task.
    pub fn task(&self) -> &Arc<dyn Task> {
        &self.task
    }

    /// The configuration.
    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }

    /// Whether [`Trainer::resume`] started the run again from its `config.toml` (no checkpoint yet).
    pub fn restarted(&self) -> bool {
        self.restarted
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Metrics rows so far.
    pub fn rows(&self) -> &[MetricsRow] {
        &self.rows
    }

    /// The agent.
    pub fn agent(&self) -> &Agent {
        self.learner.agent()
    }

    /// The agent, to act with.
    pub fn agent_mut(&mut self) -> &mut Agent {
        self.learner.agent_mut()
    }

    /// The training coordinator (timings).
    pub fn coordinator(&self) -> &IterHac {
        &self.coord
    }

    /// The training environments.
    pub fn batch(&self) -> &BatchEnv {
        &self.batch
    }

    /// Training episodes at which the next checkpoint is due.
    pub fn next_checkpoint(&self) -> usize {
        self.next_ckpt
    }

    /// Primitive steps taken in training.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Training episodes finished.
    pub fn train_episodes(&self) -> usize {
        self.train_episodes
    }

    fn eval_row(&mut self) -> Result<(), RunError> {
        let eval = evaluate(self.learner.agent_mut(), &self.task, &self.cfg, self.cfg.train.eval_episodes)?;
        let explore = self.coord.take_explore_stats();
        let mut held_rng = hacesak_env::make_rng(self.cfg.seed, STREAM_HELD_OUT, self.rows.len() as u64);
        let levels = self
            .learner
            .agent_mut()
            .levels
            .iter_mut()
            .zip(&explore)
            .map(|(l, x)| {
                let s = l.take_stats();
                let (surprise, shaped) = match (&mut l.surprise, &mut l.shaped) {
                    (Some(sp), _) => {
                        let held = sp.held_out_error(&mut held_rng).unwrap_or(f32::NAN);
                        let st = sp.nets.take_stats();
                        ([st.clark_loss, f64::from(held), st.lewis_objective], [0.0; 5])
                    }
                    (None, Some(x)) => {
                        let held = x.held_out_error().unwrap_or(f64::NAN);
                        let m = x.take_stats().means();
                        (
                            [m.clark_loss, held, m.lewis_disagreement],
                            [m.gauss_disagreement, m.ratio, m.surprise_explorer, m.surprise_other, m.entropy],
                        )
                    }
                    (None, None) => ([0.0; 3], [0.0; 5]),
                };
                LevelRow {
                    critic_loss: s.critic_loss,
                    actor_loss: s.actor_loss,
                    mean_q: s.mean_q,
                    buffer: l.buffer.len(),
                    mode_shares: x.mode_shares(),
                    perturbation: x.mean_perturbation(),
                    surprise,
                    shaped,
                }
            })
            .collect();
        let train_success = if self.window.1 == 0 { 0.0 } else { self.window.0 as f64 / self.window.1 as f64 };
        self.window = (0, 0);
        self.rows.push(MetricsRow {
            train_episodes: self.train_episodes,
            env_steps: self.env_steps,
            wall_s: self.wall_s,
            eval,
            train_success,
            levels,
        });
        Ok(())
    }

    /// An evaluation on schedule: its row, the next one's date, the results written, and the row announced.
    fn evaluate_and_write(&mut self, finished: bool, on_event: &mut dyn FnMut(Event<'_>)) -> Result<(), RunError> {
        self.eval_row()?;
        self.next_eval = self.train_episodes + self.cfg.train.eval_every;
        self.write_results(finished)?;
        if let Some(r) = self.rows.last() {
            on_event(Event::Eval(r));
        }
        Ok(())
    }

    /// The metrics rows so far as `metrics.csv`'s text.
    fn metrics_csv(&self) -> String {
        let mut csv = MetricsRow::csv_header(self.learner.agent().levels.len());
        csv.push('\n');
        for r in &self.rows {
            csv.push_str(&r.csv());
            csv.push('\n');
        }
        csv
    }

    fn write_results(&self, finished: bool) -> Result<(), RunError> {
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

    /// Writes `checkpoint.bin` (atomically); only a trainer that holds its folder's lock writes.
    pub fn checkpoint(&self) -> Result<(), RunError> {
        if self.dir.as_os_str().is_empty() {
            return Ok(());
        }
        self.check_writer()?;
        let levels = self.learner.agent().levels.iter().map(|l| self.level_sections(l)).collect::<Result<_, _>>()?;
        // The metrics rows so far: the checkpoint is written before the results of its evaluation, and a run
        // killed between the two resumes with every row.
        let sections = Sections { levels, metrics: Some(self.metrics_csv().into_bytes()) };
        let header = Header {
            train_episodes: self.train_episodes,
            env_steps: self.env_steps,
            wall_s: self.wall_s,
            next_eval: self.next_eval,
            train_window: self.window,
            agent_rngs: self.coord.rngs().to_vec(),
            env_rngs: self.batch.rngs().to_vec(),
            level_rngs: self.learner.agent().levels.iter().map(|l| l.rng.clone()).collect(),
            surprise_stored: self
                .learner
                .agent()
                .levels
                .iter()
                .map(|l| l.surprise.as_ref().map_or(0, |s| s.stored))
                .collect(),
            pending: Some(checkpoint::PendingStats {
                updates: self.learner.agent().levels.iter().map(|l| l.stats).collect(),
                surprise: self
                    .learner
                    .agent()
                    .levels
                    .iter()
                    .map(|l| l.surprise.as_ref().map(|s| s.nets.raw_stats()).unwrap_or_default())
                    .collect(),
                explore: self.coord.explore_stats().to_vec(),
            })
            .filter(checkpoint::PendingStats::is_finite),
            pending_updates: self.learner.due(),
            sections: Vec::new(),
        };
        write_atomic(&self.dir.join("checkpoint.bin"), &checkpoint::encode(header, &sections.encode()))?;
        Ok(())
    }

    /// A level's sections: its networks, its replay rows and its surprise explorer's.
    fn level_sections(&self, l: &Level) -> Result<LevelSections, RunError> {
        let rows = |b: &ReplayBuffer| -> Result<Vec<u8>, RunError> {
            let mut v = Vec::with_capacity(b.len() * b.bytes_per_transition());
            b.write_to(&mut v).map_err(|e| folder_err(&self.dir, "replay", &e))?;
            Ok(v)
        };
        let [actor, critic, actor_adam, critic_adam] = l.nets.to_bytes()?;
        let mut s =
            LevelSections { actor, critic, actor_adam, critic_adam, replay: rows(&l.buffer)?, ..Default::default() };
        if let Some(sp) = &l.surprise {
            s.explorer = sp.nets.to_bytes()?;
            s.held_out = rows(&sp.held_out)?;
        }
        if let Some(x) = &l.shaped {
            (s.explorer, s.held_out) = x.to_bytes();
        }
        Ok(s)
    }

    /// Makes [`Trainer::run`] stop when `flag` becomes true: at the next end of a training episode (after an
    /// evaluation in progress, if one is), it writes the results and a checkpoint and returns
    /// [`RunError::Interrupted`]. A run resumed from there repeats an uninterrupted one exactly where
    /// checkpoints do (one environment).
    pub fn set_cancel(&mut self, flag: Arc<std::sync::atomic::AtomicBool>) {
        self.cancel = Some(flag);
    }

    fn cancelled(&self) -> bool {
        self.cancel.as_ref().is_some_and(|f| f.load(std::sync::atomic::Ordering::SeqCst))
    }

    /// Trains to the episode budget, evaluating, writing results and checkpointing on schedule. With `evals`
    /// false nothing is evaluated or written (benchmarks).
    pub fn run(&mut self, evals: bool, on_event: &mut dyn FnMut(Event<'_>)) -> Result<Summary, RunError> {
        if self.weights_only {
            return Err(self.weights_only_error());
        }
        if evals && !self.dir.as_os_str().is_empty() {
            self.check_writer()?;
        }
        let total = self.cfg.train.episodes;
        let n = self.coord.len();
        let upd = self.cfg.hac.updates_per_episode;
        let mut done = Vec::new();
        let mut t_mark = Instant::now();
        let mut last_report = Instant::now();
        if evals && self.next_eval <= self.train_episodes && self.train_episodes < total {
            self.evaluate_and_write(false, on_event)?;
            t_mark = Instant::now();
        }
        // Updates a checkpoint left due (overlap mode: the round that was to start right after it).
        if self.train_episodes < total {
            self.learner.start_due()?;
        }
        while self.train_episodes < total {
            admit_episodes(&mut self.coord, &mut self.started, total);
            let active = (0..n).filter(|&e| self.coord.is_active(e)).count() as u64;
            done.clear();
            self.coord.step(&mut self.batch, self.learner.acting(), &mut done);
            self.env_steps += active;
            if let Some(f) = &mut self.observer {
                for e in (0..n).filter(|&e| self.coord.is_active(e)) {
                    f(self.batch.state(e));
                }
            }
            if done.is_empty() {
                continue;
            }
            for r in &done {
                self.train_episodes += 1;
                self.window.0 += r.success_hac as usize;
                self.window.1 += 1;
            }
            let updates = if self.train_episodes > self.cfg.hac.pretrain_episodes { upd * done.len() } else { 0 };
            let t = Instant::now();
            // Overlap mode: the previous round ends here; this episode's starts after the evaluation and the
            // checkpoint below, so both see the levels.
            self.learner.episodes_ended(updates)?;
            self.learn_s += t.elapsed().as_secs_f64();
            self.wall_s += t_mark.elapsed().as_secs_f64();
            if last_report.elapsed().as_secs_f64() > 0.2 || self.train_episodes == total {
                on_event(Event::Episodes {
                    done: self.train_episodes,
                    total,
                    actions_per_s: self.env_steps as f64 / self.wall_s.max(1e-9),
                });
                last_report = Instant::now();
            }
            let eval_due = evals && (self.train_episodes >= self.next_eval || self.train_episodes == total);
            if eval_due {
                self.eval_row()?;
                self.next_eval = self.train_episodes + self.cfg.train.eval_every;
            }
            let stop = self.cancelled() && self.train_episodes < total;
            let ckpt_due = evals && (stop || self.train_episodes >= self.next_ckpt || self.train_episodes == total);
            // The checkpoint first, then the results: a run killed at any point between them, or while writing
            // either, resumes (from this checkpoint, which holds the new row, or from the one before, whose
            // episodes the results do not yet pass).
            if ckpt_due {
                self.checkpoint()?;
                self.next_ckpt = next_checkpoint(self.train_episodes, self.cfg.train.checkpoint_every);
            }
            if eval_due || ckpt_due {
                self.write_results(self.train_episodes == total)?;
            }
            if eval_due && let Some(r) = self.rows.last() {
                on_event(Event::Eval(r));
            }
            if stop {
                return Err(RunError::Interrupted {
                    dir: self.dir.display().to_string(),
                    done: self.train_episodes,
                    total,
                });
            }
            if self.train_episodes < total {
                self.learner.start_due()?;
            }
            t_mark = Instant::now();
        }
        if evals {
            self.write_results(true)?;
        }
        Ok(self.summary(self.train_episodes >= total))
    }

    /// Refuses to write into a folder opened read-only ([`Trainer::open`]).
    fn check_writer(&self) -> Result<(), RunError> {
        if self.lock.is_none() {
            return Err(RunError::Folder(format!(
                "{}: opened read-only; use Trainer::resume to train it",
                self.dir.display()
            )));
        }
        Ok(())
    }

    /// The run's summary as it stands (the last evaluation's success).
    pub fn summary(&self, finished: bool) -> Summary {
        let last = self.rows.last().map(|r| r.eval).unwrap_or_default();
        Summary {
            env: self.cfg.env.name.clone(),
            variant: self.cfg.variant.clone(),
            seed: self.cfg.seed,
            levels: self.cfg.levels,
            train_episodes: self.train_episodes,
            env_steps: self.env_steps,
            wall_s: self.wall_s,
            final_success_hac: last.success_hac,
            final_success_final_l2: last.success_final_l2,
            actions_per_s: if self.wall_s > 0.0 { self.env_steps as f64 / self.wall_s } else { 0.0 },
            finished,
        }
    }
}

/// Restores level `i` from its sections and the header's streams and counts: [`Restored::WeightsOnly`] when one
/// of its networks came from an older build's burn networks (weights, no optimiser state).
fn restore_level(level: &mut Level, i: usize, s: LevelSections, h: &Header) -> Result<Restored, String> {
    let LevelSections { actor, critic, actor_adam, critic_adam, replay, explorer, held_out } = s;
    let mut restored =
        level.nets.load_bytes(&[actor, critic, actor_adam, critic_adam]).map_err(|e| format!("level {i}: {e}"))?;
    level.buffer.read_from(&replay).map_err(|e| format!("level {i}: {e}"))?;
    if let Some(sp) = &mut level.surprise {
        if sp.nets.load_bytes(&explorer).map_err(|e| format!("level {i} surprise: {e}"))? == Restored::WeightsOnly {
            restored = Restored::WeightsOnly;
        }
        sp.held_out.read_from(&held_out).map_err(|e| format!("level {i} held-out: {e}"))?;
        sp.stored = h.surprise_stored.get(i).copied().unwrap_or(0);
    }
    if let Some(x) = &mut level.shaped {
        x.load_bytes(&explorer, &held_out).map_err(|e| format!("level {i} surprise: {e}"))?;
    }
    level.rng = h.level_rngs[i].clone();
    Ok(restored)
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

/// The first multiple of `every` above `episodes` (`every = 0`: none; the run then checkpoints only at its end).
fn next_checkpoint(episodes: usize, every: usize) -> usize {
    episodes.checked_div(every).map_or(usize::MAX, |q| (q + 1) * every)
}

/// Evaluates a saved run from its checkpoint: `episodes` greedy episodes.
pub fn eval_run(dir: &Path, episodes: usize) -> Result<(RunConfig, EvalResult), RunError> {
    if episodes > crate::config::MAX_EVAL_EPISODES {
        return Err(RunError::Folder(format!(
            "--episodes {episodes} is more than the limit {}",
            crate::config::MAX_EVAL_EPISODES
        )));
    }
    let mut t = Trainer::open(dir)?;
    let cfg = t.cfg.clone();
    let task = t.task.clone();
    let r = evaluate(t.learner.agent_mut(), &task, &cfg, episodes.max(1))?;
    Ok((cfg, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_schedule() {
        assert_eq!(next_checkpoint(0, 25), 25);
        assert_eq!(next_checkpoint(25, 25), 50);
        assert_eq!(next_checkpoint(37, 25), 50);
        assert_eq!(next_checkpoint(37, 0), usize::MAX, "0: only at the end of the run");
    }

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_stamp(0), "19700101T000000");
        assert_eq!(utc_stamp(1_797_170_400), "20261213T140000");
    }
}
