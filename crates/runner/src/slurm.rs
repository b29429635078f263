//! Sweeps on a Slurm cluster: `hacesak sweep EXP --slurm` submits an experiment's unfinished runs as job arrays
//! (one array task = one run), `--status` says where every run stands, `--cancel` cancels the experiment's jobs.
//!
//! A submission writes into `OUT/slurm/`: a copy of the experiment file (`array-STAMP.toml`) and of the
//! `hacesak` binary (`hacesak-STAMP`), so that later edits or builds cannot change what the tasks run, one batch
//! script per time limit
//! (`array-STAMP-K.sbatch`, the runs listed in the script itself), and a line per submitted array in
//! `jobs.tsv` (`job id, script`). Each array task runs `hacesak sweep COPY --out OUT --run-one RUN`: the local
//! sweep's rules for one run (a folder with another configuration is refused; a new run starts, an interrupted
//! one resumes from its checkpoint, a finished one is left), in the task's own process, its output appended to
//! `OUT/logs/RUN.log` as the local sweep does.
//!
//! Time limits: the script asks Slurm for SIGUSR1 `lead` seconds before the limit (`--signal=B:USR1@lead`); on
//! it, it passes one SIGTERM to the run, which writes a checkpoint at its next episode's end and exits with
//! status 75 ([`crate::run::EXIT_INTERRUPTED`]), and then requeues its own task (`scontrol requeue`: Slurm does
//! not requeue a job that reached its limit by itself), so a run longer than the partition allows finishes over
//! several allocations. Slurm sends that warning at its periodic checks, up to a minute early, and one sent
//! before the script is ready for it is lost, so the script also sets its own timer (SIGUSR2), `lead` seconds
//! before the end of the time `squeue` says the task has left; whichever comes first stops the run, once, and
//! the task's Slurm log says which. A SIGTERM from Slurm itself (`scancel`, preemption, `scontrol requeue`)
//! reaches the run directly (Slurm signals every process of the job); the script then only waits for the run's
//! checkpoint.
//!
//! Submitting again submits only the runs that are not finished, not pending or running in Slurm (the jobs in
//! `jobs.tsv`, asked of `squeue`) and not held by a live process (their folder's lock).

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::sweep::{Experiment, PlannedRun, RunState, SweepError, state};

/// How a submission asks Slurm for resources.
#[derive(Debug, Clone, Default)]
pub struct SlurmOptions {
    /// The Slurm partition the arrays go to (`--partition`; none: the cluster's default).
    pub partition: Option<String>,
    /// `--time` for tasks without their own `slurm_time`.
    pub time: Option<String>,
    /// At most this many array tasks at once (`--array=…%N`).
    pub max_running: Option<usize>,
    /// More `sbatch` arguments, as given.
    pub sbatch_args: Vec<String>,
    /// Seconds before the time limit at which a run is told to checkpoint and its task requeued.
    pub lead_s: u32,
}

/// The most array tasks one submission makes (Slurm's default `MaxArraySize` is 1 001).
pub const MAX_ARRAY: usize = 1000;

/// One array a submission wrote (and, unless it was a dry run, submitted).
#[derive(Debug, Clone)]
pub struct ArrayJob {
    /// Its batch script.
    pub script: PathBuf,
    /// The runs, by array index.
    pub runs: Vec<String>,
    /// Its time limit, if any.
    pub time: Option<String>,
    /// The job id `sbatch` gave it (none for a dry run).
    pub job: Option<String>,
}

pub use crate::sweep::valid_time;

fn io(what: &str, path: &Path, e: &std::io::Error) -> SweepError {
    SweepError::Io(format!("{}: {what}: {}", path.display(), crate::files::io_reason(e)))
}

/// Runs a Slurm client command, with a one-line error when it is not installed or fails.
fn slurm_cmd(cmd: &str, args: &[&str]) -> Result<String, SweepError> {
    let out = Command::new(cmd).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SweepError::Io(format!(
                "`{cmd}` not found: --slurm needs Slurm's client commands on this machine (Debian: apt-get install \
                 slurm-client; or run on the cluster's login node; scripts/setup/slurm-local.sh up starts a local cluster)"
            ))
        } else {
            SweepError::Io(format!("cannot run `{cmd}`: {}", crate::files::io_reason(&e)))
        }
    })?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let line = err.lines().find(|l| !l.trim().is_empty()).unwrap_or("").trim();
        return Err(SweepError::Io(format!("`{cmd} {}` failed: {line}", args.join(" "))));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// `'…'` for a POSIX shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf, SweepError> {
    std::path::absolute(p).map_err(|e| io("cannot make the path absolute", p, &e))
}

/// The array tasks of the experiment's recorded jobs that Slurm still has, as run name → Slurm state
/// (`PENDING`, `RUNNING`, …). Empty when nothing was submitted.
pub fn queue(out: &Path) -> Result<HashMap<String, String>, SweepError> {
    Ok(live_tasks(out)?.into_iter().map(|(_, _, name, st)| (name, st)).collect())
}

/// [`queue`] with the job id and array index of each task.
fn live_tasks(out: &Path) -> Result<Vec<(String, usize, String, String)>, SweepError> {
    let jobs = out.join("slurm").join("jobs.tsv");
    let Some(text) = crate::files::read_small(&jobs, 16 << 20) else { return Ok(Vec::new()) };
    let mut names: HashMap<String, Vec<String>> = HashMap::new();
    for line in text.lines() {
        let Some((job, script)) = line.split_once('\t') else { continue };
        let runs = read_runs(&out.join("slurm").join(script));
        names.insert(job.to_string(), runs);
    }
    if names.is_empty() {
        return Ok(Vec::new());
    }
    // This user's jobs in every state (`-t all`), so that a task between two allocations (REQUEUED,
    // REQUEUE_FED, …) is seen; the ended ones, which squeue keeps listing for a while, are left out. (Not
    // `-j IDS`: squeue fails on a single id it has forgotten.)
    let text = slurm_cmd("squeue", &["-h", "-r", "-t", "all", "--me", "-o", "%F|%K|%T"])?;
    let mut tasks = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if let [job, task, st] = f[..]
            && !ENDED.contains(&st)
            && let Ok(k) = task.parse::<usize>()
            && let Some(name) = names.get(job).and_then(|r| r.get(k))
        {
            tasks.push((job.to_string(), k, name.clone(), st.to_string()));
        }
    }
    Ok(tasks)
}

/// Slurm job states after which the job does not run again by itself.
const ENDED: [&str; 10] = [
    "BOOT_FAIL",
    "CANCELLED",
    "COMPLETED",
    "DEADLINE",
    "FAILED",
    "NODE_FAIL",
    "OUT_OF_MEMORY",
    "PREEMPTED",
    "REVOKED",
    "TIMEOUT",
];

/// Whether a Slurm state counts as running (else, when queued at all, as pending).
pub fn is_running(state: &str) -> bool {
    matches!(state, "RUNNING" | "COMPLETING" | "SUSPENDED" | "STOPPED" | "SIGNALING" | "STAGE_OUT" | "RESIZING")
}

/// The run names of a batch script written by [`submit`] (its `runs=(…)` line).
fn read_runs(script: &Path) -> Vec<String> {
    let text = crate::files::read_small(script, crate::files::MAX_TEXT_BYTES).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("runs=(").and_then(|l| l.strip_suffix(')')))
        .map(|l| l.split_whitespace().map(|s| s.trim_matches('\'').to_string()).collect())
        .unwrap_or_default()
}

/// Writes the batch scripts for the experiment's runs that need one and, unless `dry_run`, submits them.
/// `exp_path` is the experiment file (copied into `OUT/slurm/`), `exe` the `hacesak` binary the tasks run.
pub fn submit(
    exp: &Experiment,
    exp_path: &Path,
    exe: &Path,
    opts: &SlurmOptions,
    dry_run: bool,
) -> Result<Vec<ArrayJob>, SweepError> {
    let out = absolute(&exp.out_dir())?;
    let exe = absolute(exe)?;
    if let Some(t) = opts.time.as_deref().filter(|t| !valid_time(t)) {
        return Err(SweepError::Io(format!("--time {t}: not a Slurm time limit (MM, HH:MM:SS or D-HH:MM:SS)")));
    }
    if opts.max_running == Some(0) {
        return Err(SweepError::Io("--max-running must be at least 1".into()));
    }
    if !dry_run {
        // Fails with its one-line message here, before anything is written, when Slurm is not installed.
        slurm_cmd("sbatch", &["--version"])?;
    }
    std::fs::create_dir_all(&out).map_err(|e| io("cannot create", &out, &e))?;
    let _lock = crate::files::FolderLock::acquire(&out).map_err(|e| SweepError::Io(e.to_string()))?;
    let queued = if dry_run { HashMap::new() } else { queue(&out)? };
    let states = exp.runs.iter().map(state).collect::<Result<Vec<_>, _>>()?;
    let todo: Vec<&PlannedRun> = exp
        .runs
        .iter()
        .zip(&states)
        .filter(|(r, s)| {
            **s != RunState::Finished && !queued.contains_key(&r.name) && crate::files::lock_holder(&r.dir).is_none()
        })
        .map(|(r, _)| r)
        .collect();
    if todo.is_empty() {
        return Ok(Vec::new());
    }
    if todo.len() > MAX_ARRAY * 100 {
        return Err(SweepError::Io(format!("{} runs to submit: more than {} arrays", todo.len(), 100)));
    }
    // One array per (time limit, CPUs per task), each at most MAX_ARRAY tasks.
    let mut groups: BTreeMap<(Option<String>, usize), Vec<&PlannedRun>> = BTreeMap::new();
    for r in &todo {
        let time = r.slurm_time.clone().or_else(|| opts.time.clone());
        groups.entry((time, r.cfg.train.threads.max(1))).or_default().push(r);
    }
    let dir = out.join("slurm");
    let logs = out.join("logs");
    for d in [&dir, &logs] {
        std::fs::create_dir_all(d).map_err(|e| io("cannot create", d, &e))?;
    }
    let stamp = stamp();
    let copy = dir.join(format!("array-{stamp}.toml"));
    let text =
        crate::files::read_text(exp_path, crate::files::MAX_TEXT_BYTES).map_err(|e| SweepError::Io(e.to_string()))?;
    crate::files::write_atomic(&copy, text.as_bytes()).map_err(|e| SweepError::Io(e.to_string()))?;
    // A private copy of the binary: rebuilding while tasks wait in the queue cannot mix two builds in one
    // experiment.
    let bin = dir.join(format!("hacesak-{stamp}"));
    crate::files::copy_executable(&exe, &bin).map_err(|e| io("cannot copy the hacesak binary here", &bin, &e))?;
    let mut arrays = Vec::new();
    let mut k = 0;
    for ((time, cpus), runs) in groups {
        for chunk in runs.chunks(MAX_ARRAY) {
            let names: Vec<String> = chunk.iter().map(|r| r.name.clone()).collect();
            let script = dir.join(format!("array-{stamp}-{k}.sbatch"));
            k += 1;
            let body = batch_script(&exp.name, &names, &bin, &copy, &out, time.as_deref(), cpus, opts);
            crate::files::write_atomic(&script, body.as_bytes()).map_err(|e| SweepError::Io(e.to_string()))?;
            let mut job = None;
            if !dry_run {
                let script_arg = script.display().to_string();
                let id = slurm_cmd("sbatch", &["--parsable", &script_arg])?;
                let id = id.trim().split(';').next().unwrap_or("").to_string();
                if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
                    return Err(SweepError::Io(format!("sbatch gave no job id (it printed {id:?})")));
                }
                let jobs = dir.join("jobs.tsv");
                let mut f = crate::files::open_append(&jobs).map_err(|e| io("cannot write", &jobs, &e))?;
                let name = script.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                std::io::Write::write_all(&mut f, format!("{id}\t{name}\n").as_bytes())
                    .map_err(|e| io("cannot write", &jobs, &e))?;
                job = Some(id);
            }
            arrays.push(ArrayJob { script, runs: names, time: time.clone(), job });
        }
    }
    Ok(arrays)
}

/// A UTC time stamp for file names, `YYYYMMDDTHHMMSS-PID` (the process id keeps two submissions of one second
/// apart).
fn stamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    format!("{}-{}", crate::run::utc_stamp(secs), std::process::id())
}

/// The batch script's state and traps, before the run starts: near the time limit, one SIGTERM to the run.
const TRAPS: &str = r#"requeue=0
child=""
# Near the limit (SIGUSR1 from Slurm, SIGUSR2 from the task's own timer): one SIGTERM to the run, never a
# second (it would end the run before its checkpoint).
near_limit() {
  [ "$requeue" -eq 1 ] && return
  requeue=1
  echo "$(date -u +%FT%TZ) task $SLURM_ARRAY_TASK_ID ($run): $1, $(squeue -h -j "$SLURM_JOB_ID" -o %L 2>/dev/null | head -n 1) left: the run checkpoints and stops"
  [ -n "$child" ] && kill -TERM "$child" 2>/dev/null
}
trap 'near_limit "SIGUSR1 from Slurm"' USR1
trap 'near_limit "the task'"'"'s own timer"' USR2
trap ':' TERM
"#;

/// The batch script after the run started in the background: its own timer `LEAD` seconds (replaced by the
/// lead) before the time limit, the wait for the run, and the requeue of a run stopped near the limit.
const WAIT_AND_REQUEUE: &str = r#"child=$!
[ "$requeue" -eq 1 ] && kill -TERM "$child" 2>/dev/null
# Slurm sends its --signal warning up to a minute early, at its periodic checks, and one sent before this
# script is ready is lost (the run would then be killed at the limit without requeueing). So the task also sets
# its own timer from the time it has left (squeue's %L: [D-][H:]M:S, or UNLIMITED), `lead` seconds before the end.
left=$(squeue -h -j "$SLURM_JOB_ID" -o %L 2>/dev/null | head -n 1)
timer=""
if [[ $left =~ ^(([0-9]+)-)?(([0-9]+):)?(([0-9]+):)?([0-9]+)$ ]]; then
  d=${BASH_REMATCH[2]:-0} a=${BASH_REMATCH[4]:-} b=${BASH_REMATCH[6]:-} c=${BASH_REMATCH[7]}
  if [ -n "$b" ]; then h=$a m=$b; elif [ -n "$a" ]; then h=0 m=$a; else h=0 m=0; fi
  secs=$((10#$d * 86400 + 10#$h * 3600 + 10#$m * 60 + 10#$c))
  wake=$((secs - LEAD))
  [ "$wake" -lt 1 ] && wake=1
  # Its sleep is ended with it, and holds none of the script's output open.
  (trap 'kill "$s" 2>/dev/null; exit 0' TERM; sleep "$wake" & s=$!; wait "$s" && kill -USR2 $$) >/dev/null 2>&1 &
  timer=$!
fi
# `wait` returns early when a trapped signal arrives; wait again until the run has ended.
while :; do
  wait "$child"; status=$?
  kill -0 "$child" 2>/dev/null || break
done
[ -n "$timer" ] && kill "$timer" 2>/dev/null
echo "$(date -u +%FT%TZ) task $SLURM_ARRAY_TASK_ID ($run): exit $status"
if [ "$status" -eq 75 ] && [ "$requeue" -eq 1 ]; then
  echo "$(date -u +%FT%TZ) task $SLURM_ARRAY_TASK_ID ($run): near the time limit; requeued"
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
exit "$status"
"#;

/// The batch script of one array.
#[allow(clippy::too_many_arguments)]
fn batch_script(
    name: &str,
    runs: &[String],
    exe: &Path,
    exp: &Path,
    out: &Path,
    time: Option<&str>,
    cpus: usize,
    opts: &SlurmOptions,
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(s, "#SBATCH --job-name=hacesak-{name}");
    let throttle = opts.max_running.map_or(String::new(), |m| format!("%{m}"));
    let _ = writeln!(s, "#SBATCH --array=0-{}{throttle}", runs.len() - 1);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task={cpus}");
    let _ = writeln!(s, "#SBATCH --output={}/logs/slurm-%A_%a.out", out.display());
    let _ = writeln!(s, "#SBATCH --open-mode=append");
    let _ = writeln!(s, "#SBATCH --requeue");
    let _ = writeln!(s, "#SBATCH --signal=B:USR1@{}", opts.lead_s);
    if let Some(t) = time {
        let _ = writeln!(s, "#SBATCH --time={t}");
    }
    if let Some(p) = &opts.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    for a in &opts.sbatch_args {
        let _ = writeln!(s, "#SBATCH {a}");
    }
    let _ = writeln!(
        s,
        "# Written by `hacesak sweep --slurm`: one array task = one run of the experiment, which starts it, or\n\
         # resumes it from its checkpoint. Slurm's SIGUSR1 or the task's own timer (SIGUSR2), {lead} s before the\n\
         # time limit, whichever comes first: the run checkpoints, exits with status 75, and the task requeues itself.",
        lead = opts.lead_s
    );
    let quoted: Vec<String> = runs.iter().map(|r| quote(r)).collect();
    let _ = writeln!(s, "runs=({})", quoted.join(" "));
    let _ = writeln!(s, "run=${{runs[$SLURM_ARRAY_TASK_ID]}}");
    let _ = writeln!(s, "out={}", quote(&out.display().to_string()));
    let _ = writeln!(s, "export RAYON_NUM_THREADS={cpus}");
    // The traps come before the run starts: a SIGUSR1 that came first would end the script (bash's default).
    s.push_str(TRAPS);
    let _ = writeln!(
        s,
        "{} sweep {} --out \"$out\" --run-one \"$run\" >> \"$out/logs/$run.log\" 2>&1 &",
        quote(&exe.display().to_string()),
        quote(&exp.display().to_string())
    );
    s.push_str(&WAIT_AND_REQUEUE.replace("LEAD", &opts.lead_s.to_string()));
    s
}

/// Cancels the experiment's jobs that Slurm still has (pending or running); returns how many array tasks that
/// was.
pub fn cancel(out: &Path) -> Result<usize, SweepError> {
    let live = live_tasks(out)?;
    let mut ids: Vec<String> = live.iter().map(|t| format!("{}_{}", t.0, t.1)).collect();
    ids.sort();
    if ids.is_empty() {
        return Ok(0);
    }
    let args: Vec<&str> = ids.iter().map(String::as_str).collect();
    slurm_cmd("scancel", &args)?;
    Ok(ids.len())
}

/// Where one run stands ([`status`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standing {
    /// Reached its budget.
    Finished,
    /// Slurm runs its task, or a process holds its folder.
    Running,
    /// Waiting in Slurm's queue.
    Pending,
    /// Started and stopped before its budget (it resumes).
    Interrupted,
    /// Its log ends with an error.
    Failed,
    /// Nothing trained yet.
    NotStarted,
}

impl Standing {
    /// Its name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Standing::Finished => "finished",
            Standing::Running => "running",
            Standing::Pending => "pending",
            Standing::Interrupted => "interrupted",
            Standing::Failed => "failed",
            Standing::NotStarted => "not started",
        }
    }
}

/// One row of `sweep --status`.
#[derive(Debug, Clone)]
pub struct RunStatus {
    /// The run's name, `ENV__VARIANT__SEED`.
    pub name: String,
    /// Where it stands.
    pub standing: Standing,
    /// Slurm's state of its task, if Slurm has it.
    pub slurm: Option<String>,
    /// Training episodes done (as of its last summary).
    pub episodes: usize,
    /// Its budget of training episodes (its configuration's `train.episodes`).
    pub budget: usize,
    /// Its last greedy success (HAC's), if evaluated.
    pub success: Option<f64>,
    /// The levels whose actor was dead at its last evaluation (its summary's `dead_actors`).
    pub dead_actors: Vec<usize>,
    /// For a failed run, the end of its log.
    pub log_tail: Vec<String>,
}

/// Where every run of `exp` stands, from its folder, its log and (`slurm`) Slurm's queue.
pub fn status(exp: &Experiment, slurm: bool) -> Result<Vec<RunStatus>, SweepError> {
    let out = exp.out_dir();
    let queued = if slurm { queue(&out)? } else { HashMap::new() };
    let mut rows = Vec::new();
    for r in &exp.runs {
        let summary = crate::files::read_small(&r.dir.join("summary.json"), crate::files::MAX_TEXT_BYTES)
            .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
        let get = |k: &str| summary.as_ref().and_then(|v| v.get(k)).cloned();
        let episodes = get("train_episodes").and_then(|v| v.as_u64()).unwrap_or(0) as usize;
        let success = get("final_success_hac").and_then(|v| v.as_f64());
        let finished = get("finished").and_then(|v| v.as_bool()).unwrap_or(false);
        let log =
            crate::files::read_small(&out.join("logs").join(format!("{}.log", r.name)), 64 << 20).unwrap_or_default();
        let lines: Vec<&str> = log.lines().filter(|l| !l.trim().is_empty()).collect();
        let last = lines.last().copied().unwrap_or("");
        let failed = last.starts_with("error:") && !last.contains("interrupted after");
        let slurm_state = queued.get(&r.name).cloned();
        let standing = if finished {
            Standing::Finished
        } else if let Some(s) = &slurm_state {
            if is_running(s) { Standing::Running } else { Standing::Pending }
        } else if crate::files::lock_holder(&r.dir).is_some() {
            Standing::Running
        } else if failed {
            Standing::Failed
        } else if episodes > 0 || r.dir.join("checkpoint.bin").exists() {
            Standing::Interrupted
        } else {
            Standing::NotStarted
        };
        let log_tail = if standing == Standing::Failed {
            lines[lines.len().saturating_sub(3)..].iter().map(|l| l.to_string()).collect()
        } else {
            Vec::new()
        };
        rows.push(RunStatus {
            name: r.name.clone(),
            standing,
            slurm: slurm_state,
            episodes,
            budget: r.cfg.train.episodes,
            success,
            dead_actors: crate::sweep::dead_actors_of(summary.as_ref(), r.cfg.levels),
            log_tail,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_batch_script_lists_its_runs_and_requeues_only_near_the_limit() {
        let opts = SlurmOptions {
            partition: Some("cpu".into()),
            max_running: Some(4),
            sbatch_args: vec!["--mem=4G".into()],
            lead_s: 300,
            ..Default::default()
        };
        let runs = vec!["pendulum__hac-2l__0".to_string(), "pendulum__hac-2l__1".to_string()];
        let s = batch_script(
            "t",
            &runs,
            Path::new("/opt/it's/hacesak"),
            Path::new("/o/slurm/a.toml"),
            Path::new("/o"),
            Some("01:00:00"),
            1,
            &opts,
        );
        for want in [
            "#SBATCH --array=0-1%4",
            "#SBATCH --signal=B:USR1@300",
            "#SBATCH --time=01:00:00",
            "#SBATCH --partition=cpu",
            "#SBATCH --mem=4G",
            "#SBATCH --requeue",
            "'/opt/it'\\''s/hacesak' sweep '/o/slurm/a.toml' --out \"$out\" --run-one \"$run\"",
            "[ \"$status\" -eq 75 ] && [ \"$requeue\" -eq 1 ]",
        ] {
            assert!(s.contains(want), "missing {want:?} in\n{s}");
        }
        let dir = std::env::temp_dir().join(format!("hacesak-slurm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.sbatch");
        std::fs::write(&p, &s).unwrap();
        assert_eq!(read_runs(&p), runs, "the runs read back by array index");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Runs the batch script with stand-ins for `squeue` (says `left`), `scontrol` (records its arguments) and the
    /// run (`run_body`, a shell script); returns the script's output and what `scontrol` was asked.
    fn run_script(left: &str, lead_s: u32, run_body: &str) -> (String, String) {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!(
            "hacesak-slurm-script-{}-{}",
            std::process::id(),
            left.replace(':', "_")
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("bin")).unwrap();
        std::fs::create_dir_all(dir.join("out/logs")).unwrap();
        let exe = |name: &str, body: &str| {
            let p = dir.join("bin").join(name);
            std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
            p
        };
        exe("squeue", &format!("echo '{left}'"));
        exe("scontrol", &format!("echo \"$@\" >> '{}'", dir.join("scontrol.txt").display()));
        let run = exe("hacesak", run_body);
        let opts = SlurmOptions { lead_s, ..Default::default() };
        let runs = vec!["r0".to_string()];
        let script = batch_script("t", &runs, &run, Path::new("/x.toml"), &dir.join("out"), None, 1, &opts);
        let sb = dir.join("a.sbatch");
        std::fs::write(&sb, script).unwrap();
        let path = format!("{}:{}", dir.join("bin").display(), std::env::var("PATH").unwrap_or_default());
        let o = Command::new("bash")
            .arg(&sb)
            .env("PATH", path)
            .env("SLURM_ARRAY_TASK_ID", "0")
            .env("SLURM_JOB_ID", "12")
            .env("SLURM_ARRAY_JOB_ID", "11")
            .output()
            .unwrap();
        let asked = std::fs::read_to_string(dir.join("scontrol.txt")).unwrap_or_default();
        let _ = std::fs::remove_dir_all(&dir);
        (String::from_utf8_lossy(&o.stdout).into_owned(), asked)
    }

    #[test]
    fn the_task_stops_and_requeues_itself_by_its_own_timer() {
        // No SIGUSR1 from Slurm here: 3 s left, lead 2 s, so the script's own timer fires after 1 s; the run gets
        // one SIGTERM (a second one would make this stand-in exit 1), checkpoints (75) and the task requeues.
        // Without a timer the stand-in ends by itself after 10 s with status 0, and the test fails.
        let run = "n=0\ntrap 'n=$((n+1)); [ $n -gt 1 ] && exit 1; stop=1' TERM\nstop=0\ni=0\n\
                   while [ $stop -eq 0 ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i+1)); done\n\
                   [ $stop -eq 1 ] && exit 75\nexit 0";
        let (out, asked) = run_script("0:03", 2, run);
        assert!(out.contains("(r0): exit 75"), "{out}");
        assert!(out.contains("near the time limit; requeued"), "{out}");
        assert!(out.contains("(r0): the task's own timer, 0:03 left: the run checkpoints"), "{out}");
        assert_eq!(asked.trim(), "requeue 11_0");
        // Days and hours in squeue's answer: the timer is far away, the run ends first, nothing requeues.
        let (out, asked) = run_script("1-02:03:04", 2, "sleep 0.2; exit 0");
        assert!(out.contains("(r0): exit 0"), "{out}");
        assert!(!out.contains("requeued") && asked.is_empty(), "{out} {asked}");
        // A run that checkpoints and stops for another reason (status 75 without the warning): no requeue.
        let (out, asked) = run_script("UNLIMITED", 2, "exit 75");
        assert!(out.contains("(r0): exit 75") && !out.contains("requeued") && asked.is_empty(), "{out}");
    }

    #[test]
    fn stamps_are_utc_dates() {
        let s = stamp();
        assert_eq!(&s[8..9], "T", "{s}");
        let year: i32 = s[..4].parse().unwrap();
        assert!((2024..2200).contains(&year), "{s}");
    }
}
