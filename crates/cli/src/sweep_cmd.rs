//! `hacesak sweep`: the local sweep's progress display, and the cluster's commands (`--slurm`, `--status`,
//! `--cancel`, and `--run-one`, which an array task runs). The logic lives in `hacesak_runner::sweep` and
//! `hacesak_runner::slurm`; this module parses, displays and prints.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use hacesak_runner::Trainer;
use hacesak_runner::slurm::{self, SlurmOptions, Standing};
use hacesak_runner::sweep::{Experiment, RunState, state};

/// Seeds given as `3`, `0-4` (inclusive) or `1,5,7`.
pub(crate) fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim) {
        let num = |t: &str| t.trim().parse::<u64>().with_context(|| format!("--seed {text}: `{t}` is not a seed"));
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    bail!("--seed {text}: the range {a}-{b} is empty");
                }
                if b - a >= 100_000 {
                    bail!("--seed {text}: the range {a}-{b} is too long (an experiment lists its seeds)");
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
    }
    Ok(out)
}

/// Which runs of an experiment to keep: tasks, variants, seeds (empty: all).
pub(crate) type Subset<'a> = (&'a [String], &'a [String], &'a [u64]);

pub(crate) fn sweep_cmd(
    path: &std::path::Path,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    dry_run: bool,
    subset: Subset<'_>,
) -> Result<()> {
    use hacesak_runner::sweep::{Experiment, RunState, SweepEvent, run, state};
    if jobs == Some(0) {
        bail!("--jobs must be at least 1");
    }
    let mut exp = Experiment::load(path, out.as_deref())?;
    exp.retain(subset.0, subset.1, subset.2)?;
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let states = exp.runs.iter().map(state).collect::<Result<Vec<_>, _>>()?;
    let count = |s: RunState| states.iter().filter(|x| **x == s).count();
    println!(
        "sweep {}: {} runs in {} ({} finished, {} to resume or restart, {} to start), {jobs} at once{}",
        exp.name,
        exp.runs.len(),
        exp.out_dir().display(),
        count(RunState::Finished),
        count(RunState::Resumable),
        count(RunState::Fresh),
        exp.cpu_hours.map_or(String::new(), |h| format!("; estimated {h:.1} CPU hours for these runs"))
    );
    if dry_run {
        for (r, s) in exp.runs.iter().zip(&states) {
            println!("{:<40} {:<10} {} episodes", r.name, format!("{s:?}"), r.cfg.train.episodes);
        }
        return Ok(());
    }
    let exe = std::env::current_exe().context("cannot find the hacesak binary to start runs with")?;
    let total: u64 = exp.runs.iter().map(|r| r.cfg.train.episodes as u64).sum();
    let bar = episodes_bar(total);
    let mut done = vec![0u64; exp.runs.len()];
    let (mut finished, n) = (count(RunState::Finished), exp.runs.len());
    let index: std::collections::HashMap<&str, usize> =
        exp.runs.iter().enumerate().map(|(i, r)| (r.name.as_str(), i)).collect();
    let cancel = crate::interrupt_flag()?;
    let result = run(&exp, &exe, jobs, Some(&cancel), &mut |ev| match ev {
        SweepEvent::Progress { index, episodes } => {
            done[index] = episodes as u64;
            bar.set_position(done.iter().sum());
        }
        SweepEvent::Started { run, resumed } => {
            bar.set_message(format!("{finished}/{n} runs done; started {}", run.name));
            if resumed {
                bar.println(format!("resuming {}", run.name));
            }
        }
        SweepEvent::Finished { run, ok, interrupted, success_hac, wall_s, dead_actors } => {
            finished += usize::from(ok);
            if let Some(&i) = index.get(run.name.as_str())
                && ok
            {
                done[i] = run.cfg.train.episodes as u64;
                bar.set_position(done.iter().sum());
            }
            let line = match success_hac {
                Some(s) => {
                    format!("done   {:<40} success_hac {s:.2}  {wall_s:.0} s{}", run.name, dead_note(&dead_actors))
                }
                None if interrupted => format!("stopped {:<39} checkpoint written; resumes next time", run.name),
                None => format!("FAILED {:<40} (log: logs/{}.log)", run.name, run.name),
            };
            bar.println(&line);
            if bar.is_hidden() {
                println!("{line}");
            }
            bar.set_message(format!("{finished}/{n} runs done"));
        }
    });
    bar.finish_and_clear();
    let s = result?;
    if s.ran == 0 {
        println!("sweep {}: all {n} runs were already finished; nothing to do", exp.name);
        return Ok(());
    }
    print_sweep_stats(&exp.name, &s);
    Ok(())
}

/// What a finished run's line adds for levels whose actor was dead at its last evaluation.
fn dead_note(levels: &[usize]) -> String {
    if levels.is_empty() {
        return String::new();
    }
    let names: Vec<String> = levels.iter().map(ToString::to_string).collect();
    format!("  (dead actor at level {}: saturated and blind to its goal; see `hacesak inspect`)", names.join(", "))
}

/// The sweep's progress bar over `total` episodes (hidden when standard error is not a terminal).
fn episodes_bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise} < {eta_precise}]")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}

/// Prints what sweep `name` ran and skipped and the time it took.
fn print_sweep_stats(name: &str, s: &hacesak_runner::sweep::SweepStats) {
    println!(
        "sweep {}: {} runs run, {} skipped as already finished; {:.1} s wall; the runs used {:.1} CPU s, the sweep itself {:.3} CPU s ({:.3} %)",
        name,
        s.ran,
        s.skipped,
        s.wall_s,
        s.children_cpu_s,
        s.self_cpu_s,
        100.0 * s.self_cpu_s / s.children_cpu_s.max(1e-9)
    );
}

/// `sweep EXP --slurm`: submits the unfinished runs as job arrays (or, with `dry_run`, writes their scripts).
pub(crate) fn slurm_submit(
    path: &Path,
    out: Option<PathBuf>,
    subset: Subset<'_>,
    opts: &SlurmOptions,
    dry_run: bool,
) -> Result<()> {
    let mut exp = Experiment::load(path, out.as_deref())?;
    exp.retain(subset.0, subset.1, subset.2)?;
    let exe = std::env::current_exe().context("cannot find the hacesak binary for the array tasks to run")?;
    let arrays = slurm::submit(&exp, path, &exe, opts, dry_run)?;
    if arrays.is_empty() {
        println!("sweep {}: nothing to submit (every run is finished, queued in Slurm or running)", exp.name);
        return Ok(());
    }
    for a in &arrays {
        let limit = a.time.as_deref().map_or(String::new(), |t| format!(", time limit {t}"));
        match &a.job {
            Some(id) => println!("submitted job {id}: {} runs{limit} ({})", a.runs.len(), a.script.display()),
            None => println!("dry run: {} runs{limit} in {} (not submitted)", a.runs.len(), a.script.display()),
        }
    }
    if !dry_run {
        println!(
            "sweep {}: `hacesak sweep {} --status{}` to follow it, `hacesak report {}` when it is done",
            exp.name,
            path.display(),
            out.as_ref().map_or(String::new(), |o| format!(" --out {}", o.display())),
            exp.out_dir().display()
        );
    }
    Ok(())
}

/// `sweep EXP --status`: a table of the runs, from their folders and, where jobs were submitted, Slurm.
pub(crate) fn status_cmd(path: &Path, out: Option<PathBuf>, subset: Subset<'_>) -> Result<()> {
    let mut exp = Experiment::load(path, out.as_deref())?;
    exp.retain(subset.0, subset.1, subset.2)?;
    let submitted = exp.out_dir().join("slurm").join("jobs.tsv").exists();
    let rows = match slurm::status(&exp, submitted) {
        Ok(rows) => rows,
        Err(e) if submitted => {
            eprintln!("sweep: Slurm's queue is not available ({e}); the states below come from the run folders only");
            slurm::status(&exp, false)?
        }
        Err(e) => return Err(e.into()),
    };
    println!("{:<40} {:<12} {:<12} {:>15} {:>8}", "run", "state", "slurm", "episodes", "success");
    let mut counts = std::collections::BTreeMap::new();
    for r in &rows {
        *counts.entry(r.standing.name()).or_insert(0) += 1;
        println!(
            "{:<40} {:<12} {:<12} {:>15} {:>8}{}",
            r.name,
            r.standing.name(),
            r.slurm.as_deref().unwrap_or("-"),
            format!("{}/{}", r.episodes, r.budget),
            r.success.map_or("-".into(), |s| format!("{s:.2}")),
            dead_note(&r.dead_actors)
        );
        for l in &r.log_tail {
            println!("    | {l}");
        }
    }
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{v} {k}")).collect();
    println!("sweep {}: {} runs: {}", exp.name, rows.len(), summary.join(", "));
    let failed = rows.iter().filter(|r| r.standing == Standing::Failed).count();
    if failed > 0 {
        println!("(logs of failed runs: {})", exp.out_dir().join("logs").display());
    }
    Ok(())
}

/// `sweep EXP --cancel`: cancels the experiment's Slurm jobs.
pub(crate) fn cancel_cmd(path: &Path, out: Option<PathBuf>) -> Result<()> {
    let exp = Experiment::load(path, out.as_deref())?;
    let n = slurm::cancel(&exp.out_dir())?;
    println!("sweep {}: cancelled {n} Slurm array tasks (their runs keep their last checkpoints)", exp.name);
    Ok(())
}

/// `sweep EXP --out OUT --run-one RUN`: one run of the experiment by the local sweep's rules, in this process
/// (what an array task runs).
pub(crate) fn run_one(path: &Path, out: Option<PathBuf>, name: &str) -> Result<()> {
    let cancel = crate::interrupt_flag()?;
    let exp = Experiment::load(path, out.as_deref())?;
    let Some(run) = exp.runs.iter().find(|r| r.name == name) else {
        bail!("--run-one {name}: the experiment has no such run");
    };
    let t = match state(run)? {
        RunState::Finished => {
            println!("{name}: already finished");
            return Ok(());
        }
        RunState::Fresh => Trainer::create(run.cfg.clone(), run.dir.clone())?,
        RunState::Resumable => Trainer::resume(run.dir.clone(), None)?,
    };
    crate::train_with(t, cancel)
}
