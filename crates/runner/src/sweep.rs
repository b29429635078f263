//! Sweeps: a grid of tasks × variants × seeds run as separate `hacesak train` processes, several at once,
//! resumable.
//!
//! An experiment file (TOML; unknown keys are errors):
//!
//! ```toml
//! name = "smoke"                      # the default output folder is runs/NAME
//! description = "what it is for"      # optional
//! variants = ["hac-2l", "hac-e-sak"]  # `hacesak variants`
//! seeds = 3                           # seeds 0, 1, 2; or a list: seeds = [0, 5, 9]
//! set = ["train.eval_episodes=20"]    # optional: settings for every run
//! cpu_hours = 0.01                    # optional: the estimated cost of all its runs (a subset prints its share)
//!
//! [[task]]
//! env = "TASK"                        # a task name (`hacesak envs`), e.g. pendulum
//! episodes = 40                       # the budget for this task
//! set = ["train.eval_every=10"]       # optional: settings for this task's runs (after the common ones)
//! variants = ["hac-2l"]               # optional: only these variants on this task
//! slurm_time = "04:00:00"             # optional: this task's time limit under `sweep --slurm` (its own array)
//! ```
//!
//! Each run is `OUT/ENV__VARIANT__SEED`, configured as `hacesak train --env ENV --variant VARIANT --seed SEED
//! --episodes N --threads 1 --set …` would (one thread per run unless a `set` says otherwise; the child's
//! library threads are limited to one too). Every run's configuration is resolved and checked before anything
//! starts. Running the same command again skips finished runs, resumes interrupted ones from their last
//! checkpoint (`hacesak train --resume`, which starts a run again from its `config.toml` when it was
//! interrupted before its first checkpoint), and refuses a run folder whose `config.toml` differs from the
//! experiment's (so a changed experiment never mixes with old results). Nothing in a folder is ever cleared:
//! files a user put beside a run stay. One sweep writes to a folder at a time, and one process to a run folder
//! (`crate::files::FolderLock`). Children die with the sweep (`PR_SET_PDEATHSIG`), and every file
//! a run writes is written atomically, so a SIGKILL of the sweep at any moment loses at most one checkpoint
//! interval of each running run. Each child's output goes to `OUT/logs/ENV__VARIANT__SEED.log`.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;

use serde::Deserialize;

use crate::config::{ConfigError, MAX_SEED, Overrides, RunConfig};

/// The environment variable that makes `hacesak train` print `@episodes N` lines for a sweep's progress bar.
pub const PROGRESS_ENV: &str = "HACESAK_SWEEP_PROGRESS";

/// The most seeds an experiment may give (`seeds = N`); the grid is expanded in memory before anything runs.
pub const MAX_SEEDS: usize = 10_000;

/// What can go wrong with a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The experiment file.
    #[error("{path}: {msg}")]
    Experiment {
        /// The experiment file as given (or, when a subset names what it lacks, the experiment's name).
        path: String,
        /// What is wrong.
        msg: String,
    },
    /// One run's configuration.
    #[error("run {run}: {err}")]
    Config {
        /// The run's name, `ENV__VARIANT__SEED`.
        run: String,
        /// The configuration error (in the message, and not repeated as a source).
        err: ConfigError,
    },
    /// A run folder that belongs to another configuration.
    #[error(
        "{dir}: this run folder was made with a different configuration than the experiment now gives ({what}); \
         move it away or write the experiment to another folder (--out)"
    )]
    Conflict {
        /// The run folder that holds another configuration.
        dir: String,
        /// The first difference found.
        what: String,
    },
    /// Files and processes.
    #[error("{0}")]
    Io(String),
    /// The sweep was asked to stop: it started nothing more, and the runs it had running stopped at their next
    /// episode's end with a checkpoint.
    #[error(
        "interrupted: {stopped} running runs stopped with a checkpoint ({names}); run the same sweep again to resume"
    )]
    Interrupted {
        /// How many runs were stopped.
        stopped: usize,
        /// Their names.
        names: String,
    },
    /// Runs that failed.
    #[error("{failed} of {total} runs failed: {names} (see their logs in {logs})")]
    Failed {
        /// How many failed.
        failed: usize,
        /// Runs in the sweep.
        total: usize,
        /// Their names.
        names: String,
        /// The log folder.
        logs: String,
    },
}

/// `seeds = N` or `seeds = [S, …]`, each seed from 0 to [`MAX_SEED`]; a wrong value is refused saying what
/// `seeds` takes (not serde's "untagged enum").
#[derive(Debug)]
enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

/// What `seeds` takes, for its error messages.
const SEEDS_FORM: &str = "a count (seeds = 3) or a list of seeds (seeds = [0, 5, 9])";

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Form;
        impl<'de> serde::de::Visitor<'de> for Form {
            type Value = Seeds;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "`seeds`: {SEEDS_FORM}")
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<Seeds, E> {
                u64::try_from(n)
                    .map(Seeds::Count)
                    .map_err(|_| E::custom(format!("`seeds = {n}`: a count cannot be negative; give {SEEDS_FORM}")))
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<Seeds, E> {
                Ok(Seeds::Count(n))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Seeds, A::Error> {
                let mut v = Vec::new();
                while let Some(Seed(s)) = a.next_element()? {
                    v.push(s);
                }
                Ok(Seeds::List(v))
            }
        }
        d.deserialize_any(Form)
    }
}

/// One seed of a `seeds` list: from 0 to [`MAX_SEED`].
struct Seed(u64);

impl<'de> Deserialize<'de> for Seed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct One;
        impl<'de> serde::de::Visitor<'de> for One {
            type Value = Seed;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "a seed of `seeds` (an integer from 0 to {MAX_SEED})")
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<Seed, E> {
                u64::try_from(n).map(Seed).map_err(|_| E::custom(format!("`seeds`: the seed {n} is negative")))
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> Result<Seed, E> {
                if n > MAX_SEED {
                    return Err(E::custom(format!("`seeds`: the seed {n} is more than the largest seed, {MAX_SEED}")));
                }
                Ok(Seed(n))
            }
        }
        d.deserialize_any(One)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskEntry {
    env: String,
    episodes: usize,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    variants: Option<Vec<String>>,
    #[serde(default)]
    slurm_time: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    name: String,
    #[serde(default)]
    description: String,
    variants: Vec<String>,
    seeds: Seeds,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    cpu_hours: Option<f64>,
    task: Vec<TaskEntry>,
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// The run's name, `ENV__VARIANT__SEED` (also its folder's name under the experiment's).
    pub name: String,
    /// Its run folder, `OUT/NAME` (`OUT`: `--out`, or `runs/EXPERIMENT`).
    pub dir: PathBuf,
    /// Its resolved configuration.
    pub cfg: RunConfig,
    /// The `hacesak train` arguments that start it.
    pub args: Vec<String>,
    /// Its task's Slurm time limit (`slurm_time` of its `[[task]]`), if the experiment gives one.
    pub slurm_time: Option<String>,
}

/// A parsed experiment and its runs.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Its name (the file's `name`; its runs go to `runs/NAME` unless `--out` says otherwise).
    pub name: String,
    /// Its description (the file's `description`, free text; may be empty).
    pub description: String,
    /// The estimated CPU hours of its runs: the file's `cpu_hours`, for all its runs; after [`Self::retain`], the
    /// share of the runs kept, by training episodes.
    pub cpu_hours: Option<f64>,
    /// Every run, tasks in file order, then variants, then seeds.
    pub runs: Vec<PlannedRun>,
}

impl Experiment {
    /// Reads an experiment file and resolves every run's configuration (nothing is written). `out` replaces
    /// the default folder `runs/NAME`.
    pub fn load(path: &Path, out: Option<&Path>) -> Result<Self, SweepError> {
        let text = crate::files::read_text(path, crate::files::MAX_TEXT_BYTES).map_err(|e| match e {
            crate::files::FileError::Read { path, msg } => SweepError::Experiment { path, msg },
            e => SweepError::Io(e.to_string()),
        })?;
        Self::parse(&path.display().to_string(), &text, out)
    }

    /// [`Experiment::load`] from text.
    pub fn parse(origin: &str, text: &str, out: Option<&Path>) -> Result<Self, SweepError> {
        let bad = |msg: String| SweepError::Experiment { path: origin.into(), msg };
        let f: ExperimentFile = toml::from_str(text).map_err(|e| bad(crate::config::toml_message(text, &e)))?;
        if f.name.is_empty() || f.name.contains(['/', '\\']) {
            return Err(bad(format!("`name` must be a plain folder name, got {:?}", f.name)));
        }
        let seeds = checked_seeds(&f.seeds).map_err(bad)?;
        if f.variants.is_empty() || f.task.is_empty() {
            return Err(bad(EMPTY.into()));
        }
        if let Some(h) = f.cpu_hours.filter(|h| !(h.is_finite() && *h >= 0.0)) {
            return Err(bad(format!("cpu_hours = {h}: the estimate must be a finite number of hours, at least 0")));
        }
        let out = out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("runs").join(&f.name));
        let mut runs = Vec::new();
        let mut names = HashMap::new();
        for t in &f.task {
            if t.episodes == 0 {
                return Err(bad(format!("task `{}`: `episodes` must be at least 1", t.env)));
            }
            if let Some(time) = &t.slurm_time
                && !valid_time(time)
            {
                return Err(bad(format!(
                    "task `{}`: slurm_time = {time:?} is not a Slurm time limit (MM, HH:MM:SS or D-HH:MM:SS)",
                    t.env
                )));
            }
            for v in t.variants.as_ref().unwrap_or(&f.variants) {
                for &seed in &seeds {
                    let name = format!("{}__{v}__{seed}", t.env);
                    if names.insert(name.clone(), ()).is_some() {
                        return Err(bad(format!("run {name} appears twice (a task listed twice?)")));
                    }
                    let mut args = vec![
                        "train".to_string(),
                        "--env".into(),
                        t.env.clone(),
                        "--variant".into(),
                        v.clone(),
                        "--seed".into(),
                        seed.to_string(),
                        "--episodes".into(),
                        t.episodes.to_string(),
                        "--threads".into(),
                        "1".into(),
                    ];
                    let sets: Vec<String> = f.set.iter().chain(&t.set).cloned().collect();
                    for s in &sets {
                        args.push("--set".into());
                        args.push(s.clone());
                    }
                    let flags = vec![
                        ("env".to_string(), toml::Value::String(t.env.clone())),
                        ("variant".into(), toml::Value::String(v.clone())),
                        // At most MAX_SEED (`Seed`), so it fits.
                        ("seed".into(), toml::Value::Integer(seed as i64)),
                        ("train.episodes".into(), toml::Value::Integer(t.episodes as i64)),
                        ("train.threads".into(), toml::Value::Integer(1)),
                    ];
                    let cfg = RunConfig::resolve(&Overrides { file: None, flags, sets })
                        .map_err(|err| SweepError::Config { run: name.clone(), err })?;
                    let dir = out.join(&name);
                    args.push("--out".into());
                    args.push(dir.display().to_string());
                    runs.push(PlannedRun { name, dir, cfg, args, slurm_time: t.slurm_time.clone() });
                }
            }
        }
        Ok(Self { name: f.name, description: f.description, cpu_hours: f.cpu_hours, runs })
    }

    /// Keeps only the runs of the given tasks, variants and seeds (an empty list keeps all), so that one
    /// experiment can be split across machines or run a part first. A task, variant or seed that the
    /// experiment does not have is refused, naming it.
    pub fn retain(&mut self, tasks: &[String], variants: &[String], seeds: &[u64]) -> Result<(), SweepError> {
        let bad = |msg: String| SweepError::Experiment { path: self.name.clone(), msg };
        let has = |f: &dyn Fn(&PlannedRun) -> bool| self.runs.iter().any(f);
        if let Some(t) = tasks.iter().find(|t| !has(&|r| r.cfg.env.name == **t)) {
            return Err(bad(format!("--task {t}: the experiment has no such task")));
        }
        if let Some(v) = variants.iter().find(|v| !has(&|r| r.cfg.variant == **v)) {
            return Err(bad(format!("--variant {v}: the experiment has no such variant")));
        }
        if let Some(s) = seeds.iter().find(|s| !has(&|r| r.cfg.seed == **s)) {
            return Err(bad(format!("--seed {s}: the experiment has no such seed")));
        }
        let keep = |r: &PlannedRun| {
            (tasks.is_empty() || tasks.contains(&r.cfg.env.name))
                && (variants.is_empty() || variants.contains(&r.cfg.variant))
                && (seeds.is_empty() || seeds.contains(&r.cfg.seed))
        };
        let episodes = |runs: &[PlannedRun]| runs.iter().map(|r| r.cfg.train.episodes as f64).sum::<f64>();
        let before = episodes(&self.runs);
        self.runs.retain(keep);
        if self.runs.is_empty() {
            return Err(bad("no run of the experiment matches all of --task, --variant and --seed".into()));
        }
        // Every run has at least one episode (`parse`), so `before` is positive.
        let share = episodes(&self.runs) / before;
        self.cpu_hours = self.cpu_hours.map(|h| h * share);
        Ok(())
    }

    /// The folder holding the runs.
    pub fn out_dir(&self) -> PathBuf {
        self.runs[0].dir.parent().map(Path::to_path_buf).unwrap_or_default()
    }
}

/// The error for an experiment without seeds, variants or tasks.
const EMPTY: &str = "an experiment needs at least one seed, one variant and one [[task]]";

/// An experiment's seeds, bounded by [`MAX_SEEDS`], at least one and none twice.
fn checked_seeds(seeds: &Seeds) -> Result<Vec<u64>, String> {
    let seeds: Vec<u64> = match seeds {
        Seeds::Count(n) if *n > MAX_SEEDS as u64 => {
            return Err(format!("`seeds = {n}` is more than the limit of {MAX_SEEDS} seeds"));
        }
        Seeds::Count(n) => (0..*n).collect(),
        Seeds::List(v) if v.len() > MAX_SEEDS => {
            return Err(format!("`seeds` lists {} seeds, more than the limit of {MAX_SEEDS}", v.len()));
        }
        Seeds::List(v) => v.clone(),
    };
    if seeds.is_empty() {
        return Err(EMPTY.into());
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("`seeds` repeats a seed: {}", w[0]));
    }
    Ok(seeds)
}

/// Whether `t` has the shape of a Slurm time limit: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M` or `D-H:M:S` (an
/// experiment's `slurm_time`, and `hacesak sweep --slurm --time`; [`crate::slurm`] re-exports it).
pub fn valid_time(t: &str) -> bool {
    let num = |s: &str| !s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let fields: Vec<&str> = rest.split(':').collect();
    days.is_none_or(num) && fields.len() <= 3 && fields.iter().all(|f| num(f))
}

/// Where a run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Not started: no folder yet, or an empty one.
    Fresh,
    /// Started and not finished: it resumes from its last checkpoint, or starts again from its `config.toml`
    /// when it was interrupted before its first checkpoint (`hacesak train --resume` does both; nothing in the
    /// folder is cleared).
    Resumable,
    /// Reached its episode budget (its `summary.json` says `finished`): skipped.
    Finished,
}

/// Where `run` stands, checking that an existing folder holds this run's configuration.
pub fn state(run: &PlannedRun) -> Result<RunState, SweepError> {
    let cfg_path = run.dir.join("config.toml");
    let Some(text) = crate::files::read_small(&cfg_path, crate::files::MAX_TEXT_BYTES) else {
        // Nothing of ours there; a folder with other contents is never touched.
        if !crate::files::is_empty_dir(&run.dir) {
            return Err(SweepError::Conflict {
                dir: run.dir.display().to_string(),
                what: "it is not a run folder (no config.toml) and is not empty".into(),
            });
        }
        return Ok(RunState::Fresh);
    };
    let dir = run.dir.display().to_string();
    let theirs = RunConfig::from_toml(&cfg_path.display().to_string(), &text)
        .map_err(|e| SweepError::Conflict { dir: dir.clone(), what: format!("its config.toml does not load: {e}") })?;
    if theirs != run.cfg {
        let (a, b) = (theirs.to_toml(), run.cfg.to_toml());
        let what =
            a.lines().zip(b.lines()).find(|(x, y)| x != y).map_or("the settings differ".to_string(), |(x, y)| {
                format!("folder has `{x}`, experiment gives `{y}`")
            });
        return Err(SweepError::Conflict { dir, what });
    }
    Ok(if crate::run::summary_finished(&run.dir) { RunState::Finished } else { RunState::Resumable })
}

/// What the sweep reports while it runs.
#[derive(Debug, Clone)]
pub enum SweepEvent<'a> {
    /// A run started (`resumed`: with `train --resume`, from its checkpoint or, without one, from its
    /// `config.toml`).
    Started {
        /// The run that started.
        run: &'a PlannedRun,
        /// Whether it resumed.
        resumed: bool,
    },
    /// A run reports its training episodes so far.
    Progress {
        /// Index of the run in the experiment.
        index: usize,
        /// Episodes done.
        episodes: usize,
    },
    /// A run ended.
    Finished {
        /// The run that ended.
        run: &'a PlannedRun,
        /// Whether it succeeded (its summary says finished).
        ok: bool,
        /// Whether it stopped with a checkpoint because the sweep was interrupted (then not `ok`, not failed).
        interrupted: bool,
        /// Its final greedy success (HAC's), if it finished.
        success_hac: Option<f64>,
        /// Its own training clock (s).
        wall_s: f64,
        /// Its summary's `dead_actors`: the levels whose actor was dead at its last evaluation.
        dead_actors: Vec<usize>,
    },
}

/// What a finished sweep measured.
#[derive(Debug, Clone, Copy)]
pub struct SweepStats {
    /// Runs already finished before this invocation.
    pub skipped: usize,
    /// Runs run (started or resumed) by this invocation.
    pub ran: usize,
    /// Wall-clock seconds of this invocation.
    pub wall_s: f64,
    /// CPU seconds of the sweep process itself.
    pub self_cpu_s: f64,
    /// CPU seconds of its children (the runs).
    pub children_cpu_s: f64,
}

fn cpu_seconds(who: libc::c_int) -> f64 {
    // SAFETY: getrusage writes into the struct we pass and reads nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut u) } != 0 {
        return f64::NAN;
    }
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

fn spawn(exe: &Path, run: &PlannedRun, resume: bool, log: &Path) -> Result<Child, SweepError> {
    use std::os::unix::process::CommandExt;
    let io = |e: std::io::Error| SweepError::Io(format!("{}: {e}", log.display()));
    let mut cmd = Command::new(exe);
    if resume {
        cmd.args(["train", "--resume"]).arg(&run.dir);
    } else {
        cmd.args(&run.args);
    }
    let err = crate::files::open_append(log).map_err(io)?;
    cmd.env(PROGRESS_ENV, "1").env("RAYON_NUM_THREADS", "1").stdout(Stdio::piped()).stderr(err);
    // SAFETY: prctl and setpgid are async-signal-safe. The first asks the kernel to kill the child when this
    // process dies; the second gives the child a process group of its own, so that a Ctrl-C in the terminal
    // reaches the sweep only, which forwards one SIGTERM (two signals would end a run without its checkpoint).
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 || libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn().map_err(|e| SweepError::Io(format!("cannot start {}: {e}", exe.display())))
}

/// Starts run `r` (the `i`th of the experiment) as a child of `exe`, resuming it when `resume`; a thread reads
/// its output, sending `(i, Some(episodes))` on `tx` for each progress line, writing the other lines to `log`,
/// and `(i, None)` once the output closes.
fn start(
    exe: &Path,
    r: &PlannedRun,
    i: usize,
    resume: bool,
    log: &Path,
    tx: mpsc::Sender<(usize, Option<usize>)>,
) -> Result<Child, SweepError> {
    let mut child = spawn(exe, r, resume, log)?;
    let stdout = child.stdout.take().ok_or_else(|| SweepError::Io("no stdout from a run".into()))?;
    let log_file = crate::files::open_append(log);
    std::thread::spawn(move || {
        let mut log_file = log_file.ok();
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Some(n) = line.strip_prefix("@episodes ").and_then(|n| n.trim().parse().ok()) {
                let _ = tx.send((i, Some(n)));
            } else if let Some(f) = log_file.as_mut() {
                let _ = writeln!(f, "{line}");
            }
        }
        let _ = tx.send((i, None));
    });
    Ok(child)
}

/// Sends each running run one SIGTERM.
fn terminate(running: &HashMap<usize, Child>) {
    for child in running.values() {
        if let Ok(pid) = libc::pid_t::try_from(child.id()) {
            // SAFETY: kill only sends a signal to our own child, which has not been waited for yet.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
    }
}

/// How a run's process ended, from its exit status and its `summary.json`.
struct Ending {
    /// It exited with success and its summary says it finished.
    ok: bool,
    /// It exited "interrupted" or died of a SIGTERM.
    interrupted: bool,
    /// Its summary's `final_success_hac`.
    success_hac: Option<f64>,
    /// Its summary's `wall_s` (NaN without one).
    wall_s: f64,
    /// Its summary's `dead_actors` (empty without them).
    dead_actors: Vec<usize>,
}

/// Waits for run `r`'s process `child`, whose output has closed, and reads how it ended.
fn ending(child: &mut Child, r: &PlannedRun) -> Result<Ending, SweepError> {
    let status = child.wait().map_err(|e| SweepError::Io(format!("waiting for a run: {e}")))?;
    let summary = crate::files::read_small(&r.dir.join("summary.json"), crate::files::MAX_TEXT_BYTES)
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let get = |k: &str| summary.as_ref().and_then(|v| v.get(k)).cloned();
    let finished = get("finished").and_then(|v| v.as_bool()).unwrap_or(false);
    let ok = status.success() && finished;
    // A run stopped by the sweep exits "interrupted", or dies of the SIGTERM itself when it came before the run
    // had installed its handler (it had then written nothing new).
    let interrupted = status.code() == Some(i32::from(crate::run::EXIT_INTERRUPTED))
        || std::os::unix::process::ExitStatusExt::signal(&status) == Some(libc::SIGTERM);
    Ok(Ending {
        ok,
        interrupted,
        success_hac: get("final_success_hac").and_then(|v| v.as_f64()),
        wall_s: get("wall_s").and_then(|v| v.as_f64()).unwrap_or(f64::NAN),
        dead_actors: dead_actors_of(summary.as_ref(), r.cfg.levels),
    })
}

/// A `summary.json`'s `dead_actors`: the levels below `levels` it lists (none where it lists none, or lists
/// something else).
pub(crate) fn dead_actors_of(summary: Option<&serde_json::Value>, levels: usize) -> Vec<usize> {
    summary
        .and_then(|v| v.get("dead_actors"))
        .and_then(|v| serde_json::from_value::<Vec<usize>>(v.clone()).ok())
        .unwrap_or_default()
        .into_iter()
        .filter(|&l| l < levels)
        .collect()
}

/// Runs every unfinished run of `exp` with at most `jobs` at once, `exe` being the `hacesak` binary. When
/// `cancel` becomes true, nothing more is started, each running run gets one SIGTERM (it checkpoints at its next
/// episode's end and exits with [`crate::run::EXIT_INTERRUPTED`]), and once they have all ended the sweep returns
/// [`SweepError::Interrupted`].
pub fn run(
    exp: &Experiment,
    exe: &Path,
    jobs: usize,
    cancel: Option<&std::sync::atomic::AtomicBool>,
    on: &mut dyn FnMut(SweepEvent<'_>),
) -> Result<SweepStats, SweepError> {
    let t0 = std::time::Instant::now();
    let (cpu0, child0) = (cpu_seconds(libc::RUSAGE_SELF), cpu_seconds(libc::RUSAGE_CHILDREN));
    let logs = exp.out_dir().join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| SweepError::Io(format!("{}: cannot create: {e}", logs.display())))?;
    // One sweep per folder (each run's own process takes its run folder's lock); the runs' states are read
    // under the lock, so a sweep that just ended is seen as it left them.
    let _lock = crate::files::FolderLock::acquire(&exp.out_dir()).map_err(|e| SweepError::Io(e.to_string()))?;
    let states = exp.runs.iter().map(state).collect::<Result<Vec<_>, _>>()?;
    let mut queue: Vec<usize> = (0..exp.runs.len()).filter(|&i| states[i] != RunState::Finished).collect();
    queue.reverse();
    let skipped = exp.runs.len() - queue.len();
    for (i, s) in states.iter().enumerate() {
        if *s == RunState::Finished {
            on(SweepEvent::Progress { index: i, episodes: exp.runs[i].cfg.train.episodes });
        }
    }
    let (tx, rx) = mpsc::channel::<(usize, Option<usize>)>();
    let mut running: HashMap<usize, Child> = HashMap::new();
    let mut failed = Vec::new();
    let ran = queue.len();
    let mut stopping = false;
    let mut stopped = Vec::new();
    loop {
        while running.len() < jobs.max(1)
            && let Some(i) = queue.pop()
        {
            let r = &exp.runs[i];
            let resume = states[i] == RunState::Resumable;
            let log = logs.join(format!("{}.log", r.name));
            let child = start(exe, r, i, resume, &log, tx.clone())?;
            on(SweepEvent::Started { run: r, resumed: resume });
            running.insert(i, child);
        }
        if running.is_empty() {
            break;
        }
        if !stopping && cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::SeqCst)) {
            stopping = true;
            queue.clear();
            terminate(&running);
        }
        let (i, msg) = match rx.recv_timeout(std::time::Duration::from_millis(200)) {
            Ok(m) => m,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        match msg {
            Some(n) => on(SweepEvent::Progress { index: i, episodes: n }),
            None => {
                // The run's output closed: it is ending.
                let Some(mut child) = running.remove(&i) else { continue };
                let r = &exp.runs[i];
                let end = ending(&mut child, r)?;
                let ok = end.ok;
                if end.interrupted && stopping {
                    stopped.push(r.name.clone());
                } else if !ok {
                    failed.push(r.name.clone());
                }
                on(SweepEvent::Finished {
                    run: r,
                    ok,
                    interrupted: end.interrupted && stopping,
                    success_hac: end.success_hac.filter(|_| ok),
                    wall_s: end.wall_s,
                    dead_actors: end.dead_actors,
                });
            }
        }
    }
    let stats = SweepStats {
        skipped,
        ran,
        wall_s: t0.elapsed().as_secs_f64(),
        self_cpu_s: cpu_seconds(libc::RUSAGE_SELF) - cpu0,
        children_cpu_s: cpu_seconds(libc::RUSAGE_CHILDREN) - child0,
    };
    outcome(exp, &logs, &failed, stopping.then_some(&stopped[..]), stats)
}

/// A sweep's result once its runs have ended: an error naming the `failed` runs (their logs in `logs`), or,
/// when the sweep was stopped, the runs it `stopped`; else its statistics.
fn outcome(
    exp: &Experiment,
    logs: &Path,
    failed: &[String],
    stopped: Option<&[String]>,
    stats: SweepStats,
) -> Result<SweepStats, SweepError> {
    if !failed.is_empty() {
        Err(SweepError::Failed {
            failed: failed.len(),
            total: exp.runs.len(),
            names: failed.join(", "),
            logs: logs.display().to_string(),
        })
    } else if let Some(stopped) = stopped {
        Err(SweepError::Interrupted { stopped: stopped.len(), names: stopped.join(", ") })
    } else {
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_lists_its_dead_actors_within_its_levels() {
        let v = |t: &str| serde_json::from_str::<serde_json::Value>(t).unwrap();
        assert_eq!(dead_actors_of(Some(&v(r#"{"dead_actors": [0, 2]}"#)), 3), vec![0, 2]);
        assert_eq!(dead_actors_of(Some(&v(r#"{"dead_actors": [0, 7]}"#)), 2), vec![0], "a level it does not have");
        for other in [r#"{}"#, r#"{"dead_actors": "0"}"#, r#"{"dead_actors": [-1]}"#] {
            assert!(dead_actors_of(Some(&v(other)), 2).is_empty(), "{other}");
        }
        assert!(dead_actors_of(None, 2).is_empty());
    }

    const SMALL: &str = r#"
name = "t"
variants = ["hac-2l", "hac-e-sak"]
seeds = 2
set = ["train.eval_episodes=3"]
cpu_hours = 2.0
[[task]]
env = "pendulum"
episodes = 4
[[task]]
env = "point-four-rooms"
episodes = 6
variants = ["hac-3l"]
set = ["train.eval_every=3"]
"#;

    #[test]
    fn the_grid_and_its_configurations() {
        let e = Experiment::parse("x", SMALL, Some(Path::new("/tmp/out"))).unwrap();
        let names: Vec<&str> = e.runs.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "pendulum__hac-2l__0",
                "pendulum__hac-2l__1",
                "pendulum__hac-e-sak__0",
                "pendulum__hac-e-sak__1",
                "point-four-rooms__hac-3l__0",
                "point-four-rooms__hac-3l__1"
            ]
        );
        let r = &e.runs[5];
        assert_eq!((r.cfg.seed, r.cfg.levels, r.cfg.train.episodes, r.cfg.train.threads), (1, 3, 6, 1));
        assert_eq!((r.cfg.train.eval_every, r.cfg.train.eval_episodes), (3, 3));
        assert_eq!(r.dir, Path::new("/tmp/out/point-four-rooms__hac-3l__1"));
        assert_eq!(e.out_dir(), Path::new("/tmp/out"));
        // The arguments give the same configuration.
        let sets: Vec<String> = r.args.windows(2).filter(|w| w[0] == "--set").map(|w| w[1].clone()).collect();
        assert_eq!(sets, ["train.eval_episodes=3", "train.eval_every=3"]);
        let d = Experiment::parse("x", &SMALL.replace("name = \"t\"", "name = \"u\""), None).unwrap();
        assert_eq!(d.out_dir(), Path::new("runs/u"));
    }

    #[test]
    fn a_subset_keeps_the_matching_runs_and_refuses_unknown_names() {
        let names = |e: &Experiment| e.runs.iter().map(|r| r.name.clone()).collect::<Vec<_>>();
        let all = Experiment::parse("x", SMALL, Some(Path::new("/tmp/out"))).unwrap();
        let mut e = all.clone();
        e.retain(&[], &[], &[]).unwrap();
        assert_eq!(names(&e), names(&all));
        assert_eq!(e.cpu_hours, all.cpu_hours);
        e.retain(&["pendulum".into()], &[], &[1]).unwrap();
        assert_eq!(names(&e), ["pendulum__hac-2l__1", "pendulum__hac-e-sak__1"]);
        // The file's estimate is for all its runs; a subset gets its share by training episodes.
        let share = |e: &Experiment| e.runs.iter().map(|r| r.cfg.train.episodes as f64).sum::<f64>();
        let (h, h_all) = (e.cpu_hours.unwrap(), all.cpu_hours.unwrap());
        assert!((h - h_all * share(&e) / share(&all)).abs() < 1e-12 && h < h_all, "{h} of {h_all}");
        let mut e = all.clone();
        e.retain(&[], &["hac-3l".into(), "hac-e-sak".into()], &[]).unwrap();
        assert_eq!(
            names(&e),
            [
                "pendulum__hac-e-sak__0",
                "pendulum__hac-e-sak__1",
                "point-four-rooms__hac-3l__0",
                "point-four-rooms__hac-3l__1"
            ]
        );
        for (t, v, s, msg) in [
            (vec!["ring".to_string()], vec![], vec![], "--task ring"),
            (vec![], vec!["hac-e-son".to_string()], vec![], "--variant hac-e-son"),
            (vec![], vec![], vec![7], "--seed 7"),
            (vec!["pendulum".to_string()], vec!["hac-3l".to_string()], vec![], "no run"),
        ] {
            let mut e = all.clone();
            let err = e.retain(&t, &v, &s).unwrap_err().to_string();
            assert!(err.contains(msg), "{err}");
        }
    }

    #[test]
    fn bad_experiments_are_refused_with_the_reason() {
        let cases = [
            (SMALL.replace("seeds = 2", "seeds = 2\nseed = 3"), "unknown field `seed`"),
            (SMALL.replace("\"hac-e-sak\"", "\"hac-e-nope\""), "unknown variant `hac-e-nope`"),
            (SMALL.replace("env = \"pendulum\"", "env = \"pendul\""), "unknown task `pendul`"),
            (SMALL.replace("train.eval_episodes=3", "train.eval_episodes=0"), "train.eval_episodes"),
            (SMALL.replace("train.eval_episodes=3", "hac.nope=1"), "hac.nope"),
            (SMALL.replace("episodes = 4", "episodes = 0"), "at least 1"),
            (SMALL.replace("cpu_hours = 2.0", "cpu_hours = -1.0"), "cpu_hours = -1"),
            (SMALL.replace("cpu_hours = 2.0", "cpu_hours = nan"), "cpu_hours = NaN"),
            (SMALL.replace("seeds = 2", "seeds = [1, 1]"), "repeats a seed"),
            (SMALL.replace("name = \"t\"", "name = \"a/b\""), "plain folder name"),
            // A seed beyond the largest was taken as -1 (TOML's integer) and called negative; a wrong `seeds`
            // was "untagged enum Seeds".
            (
                SMALL.replace("seeds = 2", "seeds = [18446744073709551615]"),
                "more than the largest seed, 9223372036854775807",
            ),
            (SMALL.replace("seeds = 2", "seeds = -1"), "`seeds = -1`: a count cannot be negative"),
            (SMALL.replace("seeds = 2", "seeds = [0, -1]"), "`seeds`: the seed -1 is negative"),
            (SMALL.replace("seeds = 2", "seeds = \"2\""), "line 4, column 9"),
        ];
        for (text, want) in cases {
            let e = Experiment::parse("x.toml", &text, None).unwrap_err().to_string();
            assert!(e.contains(want) && !e.contains("untagged"), "want {want:?} in: {e}");
        }
        let e = Experiment::parse("x", &SMALL.replace("seeds = 2", "seeds = [9223372036854775807]"), None).unwrap();
        assert_eq!(e.runs[0].cfg.seed, MAX_SEED);
    }

    #[test]
    fn a_folder_with_another_configuration_is_a_conflict() {
        let dir = std::env::temp_dir().join(format!("hacesak-sweep-conflict-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let e = Experiment::parse("x", SMALL, Some(&dir)).unwrap();
        let r = &e.runs[0];
        assert_eq!(state(r).unwrap(), RunState::Fresh);
        std::fs::create_dir_all(&r.dir).unwrap();
        std::fs::write(r.dir.join("config.toml"), r.cfg.to_toml()).unwrap();
        assert_eq!(state(r).unwrap(), RunState::Resumable, "no checkpoint yet: it starts again from config.toml");
        std::fs::write(r.dir.join("checkpoint.bin"), b"x").unwrap();
        assert_eq!(state(r).unwrap(), RunState::Resumable);
        std::fs::write(r.dir.join("summary.json"), br#"{"finished": true}"#).unwrap();
        assert_eq!(state(r).unwrap(), RunState::Finished);
        let stray = e.runs[1].dir.clone();
        std::fs::create_dir_all(&stray).unwrap();
        std::fs::write(stray.join("notes.txt"), b"mine").unwrap();
        let err = state(&e.runs[1]).unwrap_err().to_string();
        assert!(err.contains("not a run folder"), "{err}");
        let mut other = r.cfg.clone();
        other.train.episodes = 99;
        std::fs::write(r.dir.join("config.toml"), other.to_toml()).unwrap();
        let err = state(r).unwrap_err().to_string();
        assert!(err.contains("different configuration") && err.contains("episodes"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn slurm_time_limits() {
        for t in ["30", "30:00", "04:00:00", "1-00", "1-12:00", "2-04:00:00", "0:30"] {
            assert!(valid_time(t), "{t}");
        }
        for t in ["", "1h", "4:00:00:00", "-1", "1-", "04::00", "a-04:00", "12 00"] {
            assert!(!valid_time(t), "{t}");
        }
    }
}
