//! One run: train with periodic greedy evaluation, write metrics, summary and checkpoints; resume; evaluate a
//! saved run.
//!
//! A run folder holds `config.toml` (resolved), `metrics.csv` (one row per evaluation), `curve.svg` (its
//! picture), `summary.json` and `checkpoint.bin`. Every file is replaced atomically
//! ([`crate::files::write_atomic`]), so a run killed at any moment leaves the last complete version of each.
//! Resuming restores networks, optimiser state, replay buffers, random streams and counters from
//! `checkpoint.bin`; episodes in flight at the checkpoint are restarted (with one environment a checkpoint falls
//! between episodes, so the resumed run is identical to an uninterrupted one).
//!
//! This file has the loop ([`Trainer::run`]) and its steps; the run folder's lifecycle (create, resume, open,
//! the lock, reading and writing its files) is `folder.rs`'s, evaluation `eval.rs`'s, what a checkpoint holds
//! of a trainer `state.rs`'s, and the levels' updates, in place or overlapped, `learner.rs`'s.

mod eval;
mod folder;
mod learner;
mod state;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use hacesak_env::{BatchEnv, EnvError, Task, TaskFailure};
use hacesak_hac::nets::NetError;
use hacesak_hac::{Agent, EpisodeResult, IterHac, coord_spec};

use self::eval::admit_episodes;
pub use self::eval::{eval_run, evaluate};
pub use self::folder::{default_run_dir, metrics_cap, summary_finished, utc_stamp};
use self::learner::Learner;
use crate::checkpoint::CheckpointError;
use crate::config::{ConfigError, RunConfig};
use crate::files::{FileError, FolderLock};
use crate::memory::{check_memory, memory_budget};
pub use crate::metrics::{EvalResult, LevelRow, MetricsRow, parse_metrics};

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
    /// An environment of the run's task failed ([`Task::take_failure`]: a Python task's exception, say). A
    /// training stops at that episode's end, after writing its results and a checkpoint (it resumes from there);
    /// an evaluation of a saved run ([`eval_run`]) gives no result.
    #[error("{dir}: an environment of task `{env}` failed, {done} of {total} training episodes done: {source}")]
    TaskFailed {
        /// The run folder.
        dir: String,
        /// The task's name.
        env: String,
        /// Training episodes done.
        done: usize,
        /// The budget.
        total: usize,
        /// The task's error.
        source: TaskFailure,
    },
}

/// The exit status of a `hacesak train` (and `sweep`) that was interrupted by SIGTERM or SIGINT after writing a
/// checkpoint: "interrupted, resumable" (`EX_TEMPFAIL` of `sysexits.h`). A second signal ends the process at
/// once, with status 130 (SIGINT) or 143 (SIGTERM), losing at most what the last checkpoint did not hold.
pub const EXIT_INTERRUPTED: u8 = 75;

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The task's name (`env` of the configuration).
    pub env: String,
    /// The variant's name.
    pub variant: String,
    /// The run's seed.
    pub seed: u64,
    /// The number of levels.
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
    /// The levels (bottom first, 0) whose actor was dead at the last evaluation: saturated and blind to its goal
    /// ([`hacesak_hac::health`]). Empty in the summaries of older builds.
    #[serde(default)]
    pub dead_actors: Vec<usize>,
}

/// Progress events for the command line.
#[derive(Debug, Clone)]
pub enum Event<'a> {
    /// Training episodes finished so far.
    Episodes {
        /// Training episodes finished so far.
        done: usize,
        /// The run's training budget, in episodes.
        total: usize,
        /// Training actions per second so far.
        actions_per_s: f64,
    },
    /// An evaluation row was written.
    Eval(&'a MetricsRow),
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

impl Trainer {
    /// A trainer of `cfg` at its start, writing into `dir` (empty: nowhere), after the configuration and its memory
    /// needs are checked.
    fn build(cfg: RunConfig, dir: PathBuf) -> Result<Self, RunError> {
        cfg.validate()?;
        let task = cfg.env.make()?;
        if let Some(budget) = memory_budget() {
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
        // Training time not yet counted in `wall_s` runs from `since`: evaluating and writing are left out.
        let mut since = Instant::now();
        let mut last_report = Instant::now();
        if evals && self.next_eval <= self.train_episodes && self.train_episodes < total {
            self.evaluate_and_write(false, on_event)?;
            since = Instant::now();
        }
        // Updates a checkpoint left due (overlap mode: the round that was to start right after it).
        self.start_due_updates(total)?;
        let mut done = Vec::new();
        let mut failure = None;
        while self.train_episodes < total {
            self.step(total, &mut done);
            if done.is_empty() {
                continue;
            }
            self.episodes_ended(&done)?;
            self.wall_s += since.elapsed().as_secs_f64();
            self.report_progress(total, &mut last_report, on_event);
            let evaluated = evals && self.evaluation_due(total);
            if evaluated {
                self.eval_row()?;
            }
            // Asked after the evaluation: a signal that came during it, or an environment that failed in it, stops
            // the run here.
            failure = failure.or_else(|| self.task.take_failure());
            let stop = (self.cancelled() || failure.is_some()) && self.train_episodes < total;
            self.checkpoint_and_write(evals, evaluated, stop, on_event)?;
            if stop {
                return Err(self.stopped(failure));
            }
            // This episode's round of updates (overlap mode), now that its evaluation and checkpoint saw the levels.
            self.start_due_updates(total)?;
            since = Instant::now();
        }
        if evals {
            self.write_results(true)?;
        }
        match failure.or_else(|| self.task.take_failure()) {
            Some(source) => Err(self.stopped(Some(source))),
            None => Ok(self.summary(self.train_episodes >= total)),
        }
    }

    /// An evaluation on schedule: its row, the next one's date, the results written, and the row announced.
    fn evaluate_and_write(&mut self, finished: bool, on_event: &mut dyn FnMut(Event<'_>)) -> Result<(), RunError> {
        self.eval_row()?;
        self.write_results(finished)?;
        if let Some(r) = self.rows.last() {
            on_event(Event::Eval(r));
        }
        Ok(())
    }

    /// One step of every training environment, an episode starting where one may (no more than the budget
    /// `total` are started), acting through the learner's policy; `done` gets the episodes that ended.
    fn step(&mut self, total: usize, done: &mut Vec<EpisodeResult>) {
        let n = self.coord.len();
        admit_episodes(&mut self.coord, &mut self.started, total);
        let active = (0..n).filter(|&e| self.coord.is_active(e)).count() as u64;
        done.clear();
        self.coord.step(&mut self.batch, self.learner.acting(), done);
        self.env_steps += active;
        if let Some(f) = &mut self.observer {
            for e in (0..n).filter(|&e| self.coord.is_active(e)) {
                f(self.batch.state(e));
            }
        }
    }

    /// Counts the training episodes that ended (`done`) and hands the learner their updates
    /// (`hac.updates_per_episode` each once more than `hac.pretrain_episodes` are done), timed in `learn_s`.
    fn episodes_ended(&mut self, done: &[EpisodeResult]) -> Result<(), RunError> {
        for r in done {
            self.train_episodes += 1;
            self.window.0 += r.success_hac as usize;
            self.window.1 += 1;
        }
        let upd = self.cfg.hac.updates_per_episode;
        let updates = if self.train_episodes > self.cfg.hac.pretrain_episodes { upd * done.len() } else { 0 };
        let t = Instant::now();
        self.learner.episodes_ended(updates)?;
        self.learn_s += t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Announces the episodes done, at most every 0.2 s (`last`: the last time) and at the end of the budget.
    fn report_progress(&self, total: usize, last: &mut Instant, on_event: &mut dyn FnMut(Event<'_>)) {
        if last.elapsed().as_secs_f64() > 0.2 || self.train_episodes == total {
            on_event(Event::Episodes {
                done: self.train_episodes,
                total,
                actions_per_s: self.env_steps as f64 / self.wall_s.max(1e-9),
            });
            *last = Instant::now();
        }
    }

    /// Whether an evaluation is due: on its schedule (`train.eval_every`) and at the end of the budget `total`.
    fn evaluation_due(&self, total: usize) -> bool {
        self.train_episodes >= self.next_eval || self.train_episodes == total
    }

    /// After an episode's end and its evaluation (`evaluated`): the checkpoint where one is due (on its schedule,
    /// at the end of the budget, and when the run stops), then the results, then the new row announced. The
    /// checkpoint comes first: a run killed at any point between them, or while writing either, resumes (from
    /// this checkpoint, which holds the new row, or from the one before, whose episodes the results do not yet
    /// pass). With `evals` false nothing is written.
    fn checkpoint_and_write(
        &mut self,
        evals: bool,
        evaluated: bool,
        stop: bool,
        on_event: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), RunError> {
        let end = self.train_episodes == self.cfg.train.episodes;
        let checkpoint_due = evals && (stop || self.train_episodes >= self.next_ckpt || end);
        if checkpoint_due {
            self.checkpoint()?;
            self.next_ckpt = next_checkpoint(self.train_episodes, self.cfg.train.checkpoint_every);
        }
        if evaluated || checkpoint_due {
            self.write_results(end)?;
        }
        if evaluated && let Some(r) = self.rows.last() {
            on_event(Event::Eval(r));
        }
        Ok(())
    }

    /// Starts the round of updates due (overlap mode, or a resume's first), unless the budget `total` is used up:
    /// then it stays due, for the checkpoint to record.
    fn start_due_updates(&mut self, total: usize) -> Result<(), RunError> {
        if self.train_episodes < total {
            self.learner.start_due()?;
        }
        Ok(())
    }

    /// The error of a run that stopped, its results and checkpoint written: because an environment of its task
    /// failed (`failure`), or when asked to ([`Trainer::set_cancel`]).
    fn stopped(&self, failure: Option<TaskFailure>) -> RunError {
        let (dir, done, total) = (self.dir.display().to_string(), self.train_episodes, self.cfg.train.episodes);
        match failure {
            Some(source) => RunError::TaskFailed { dir, env: self.cfg.env.name.clone(), done, total, source },
            None => RunError::Interrupted { dir, done, total },
        }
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

    /// The run's summary as it stands (the last evaluation's success).
    pub fn summary(&self, finished: bool) -> Summary {
        let last = self.rows.last().map(|r| r.eval).unwrap_or_default();
        let dead_actors = self.rows.last().map_or_else(Vec::new, |r| {
            r.levels.iter().enumerate().filter(|(_, l)| l.dead_actor()).map(|(i, _)| i).collect()
        });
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
            dead_actors,
        }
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
}

/// The first multiple of `every` above `episodes` (`every = 0`: none; the run then checkpoints only at its end).
fn next_checkpoint(episodes: usize, every: usize) -> usize {
    episodes.checked_div(every).map_or(usize::MAX, |q| (q + 1) * every)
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
}
