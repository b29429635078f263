//! `hacesak sweep` end to end: a sweep killed with SIGKILL part-way resumes to exactly the results of an
//! uninterrupted one; finished runs are skipped; a changed experiment is refused; bad experiments fail before
//! anything is written; `hacesak report` aggregates the runs.

mod common;
use common::*;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

/// 2 variants × 2 seeds of a short-horizon pendulum: about a second per run, a checkpoint every 4 episodes
/// and an evaluation every 10 (so the first row after a resume spans the checkpoint).
const EXPERIMENT: &str = r#"
name = "kill-test"
variants = ["hac-2l", "hac-e-sak"]
seeds = 2
set = ["hac.horizon=6", "train.eval_every=10", "train.eval_episodes=4", "train.eval_envs=4",
       "train.checkpoint_every=4", "hac.pretrain_episodes=0", "hac.updates_per_episode=10"]
[[task]]
env = "pendulum"
episodes = 30
"#;

fn write_experiment(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("exp.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(exp: &Path, out: &Path) -> Output {
    bin().arg("sweep").arg(exp).args(["--jobs", "2", "--out"]).arg(out).output().unwrap()
}

/// Every run's metrics without the wall-clock column, keyed by run folder.
fn results(out: &Path) -> Vec<(String, Vec<String>)> {
    let mut v: Vec<(String, Vec<String>)> = std::fs::read_dir(out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("config.toml").exists())
        .map(|e| {
            let text = std::fs::read_to_string(e.path().join("metrics.csv")).unwrap();
            let rows = text
                .lines()
                .map(|l| {
                    let mut f: Vec<&str> = l.split(',').collect();
                    f.remove(2);
                    f.join(",")
                })
                .collect();
            (e.file_name().to_string_lossy().into_owned(), rows)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn a_killed_sweep_resumes_to_the_results_of_an_uninterrupted_one() {
    let base = tmp("kill");
    let exp = write_experiment(&base, EXPERIMENT);
    // The reference: one uninterrupted sweep.
    let reference = base.join("reference");
    let o = sweep(&exp, &reference);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = results(&reference);
    assert_eq!(want.len(), 4);
    assert!(want.iter().all(|(_, rows)| rows.len() == 1 + 4), "4 evaluations per run: {want:?}");

    // Kill a second sweep with SIGKILL once some run has checkpointed and before all have finished.
    let out = base.join("killed");
    let mut child = bin()
        .arg("sweep")
        .arg(&exp)
        .args(["--jobs", "2", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let ckpt = |name: &str| out.join(name).join("checkpoint.bin").exists();
    while !ckpt("pendulum__hac-2l__0") && !ckpt("pendulum__hac-2l__1") {
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(150));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    // Its children die with it: nothing changes in the folder after a moment.
    std::thread::sleep(Duration::from_millis(300));
    let snapshot = |out: &Path| {
        let mut v: Vec<(String, u64)> = walk(out).into_iter().map(|p| (p.display().to_string(), len(&p))).collect();
        v.sort();
        v
    };
    let before = snapshot(&out);
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(before, snapshot(&out), "a run kept writing after the sweep was killed");
    let unfinished = (0..2).any(|s| !out.join(format!("pendulum__hac-e-sak__{s}/summary.json")).exists())
        || (0..2).any(|s| {
            let t =
                std::fs::read_to_string(out.join(format!("pendulum__hac-2l__{s}/summary.json"))).unwrap_or_default();
            !t.contains("\"finished\": true")
        });
    assert!(unfinished, "the sweep finished before it was killed; the test did not interrupt anything");

    // Run it again: it resumes or restarts what was cut off and ends with the same results.
    let o = sweep(&exp, &out);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(results(&out), want, "a resumed sweep differs from an uninterrupted one");

    // Once more: everything is skipped.
    let o = sweep(&exp, &out);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("already finished"), "{text}");

    // The report aggregates the sweep.
    let o = bin().arg("report").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(md.contains("| pendulum | hac-2l | 2 |") && md.contains("| pendulum | hac-e-sak | 2 |"), "{md}");
    let csv = std::fs::read_to_string(out.join("report/evaluations.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 4, "every evaluation of every run");
    assert!(out.join("report/pendulum-success_hac-steps.svg").exists());
    let _ = std::fs::remove_dir_all(out.join("report"));

    // A changed budget does not mix with the old results.
    let changed = write_experiment(&base.join("changed"), &EXPERIMENT.replace("episodes = 30", "episodes = 40"));
    let o = sweep(&changed, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("different configuration"), "{err}");
    let _ = std::fs::remove_dir_all(&base);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

fn len(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

#[test]
fn bad_experiments_fail_before_anything_is_written() {
    let base = tmp("bad");
    for (text, want) in [
        (EXPERIMENT.replace("seeds = 2", "seeds = 2\ncolour = 1"), "unknown field `colour`"),
        (EXPERIMENT.replace("hac.horizon=6", "hac.horizon=-6"), "hac.horizon"),
        (EXPERIMENT.replace("\"hac-2l\"", "\"hac-9l\""), "unknown variant"),
        ("name = 3".to_string(), "invalid type"),
    ] {
        let exp = write_experiment(&base, &text);
        let out = base.join("out");
        let o = sweep(&exp, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "want {want:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "{text}: the sweep wrote something");
    }
    let o = bin().args(["sweep", "/no/such/experiment.toml"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("/no/such/experiment.toml: no such file"), "{err}");
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn the_shipped_experiments_resolve() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
    let out = tmp("dry");
    for (name, runs) in [("smoke", 8), ("figure3", 7 * 5 * 10), ("ablation-sync", 3 * 6 * 10)] {
        let o = bin()
            .arg("sweep")
            .arg(dir.join(format!("{name}.toml")))
            .arg("--dry-run")
            .arg("--out")
            .arg(out.join(name))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(text.contains(&format!("{runs} runs")), "{name}: {text}");
        assert!(!out.join(name).exists(), "a dry run writes nothing");
    }
    // A part of figure3: one task, two variants, seeds 3-5 and 8.
    let o = bin()
        .arg("sweep")
        .arg(dir.join("figure3.toml"))
        .args(["--dry-run", "--task", "ur5-reacher", "--variant", "hac-2l", "--variant", "hac-e-sak"])
        .args(["--seed", "3-5", "--seed", "8", "--out"])
        .arg(out.join("part"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("8 runs"), "{text}{}", String::from_utf8_lossy(&o.stderr));
    for run in ["ur5-reacher__hac-2l__3", "ur5-reacher__hac-2l__8", "ur5-reacher__hac-e-sak__5"] {
        assert!(text.contains(run), "{run}: {text}");
    }
    assert!(!text.contains("__6 ") && !text.contains("__7 ") && !text.contains("hac-3l"), "{text}");
    for (args, want) in [
        (vec!["--seed", "5-3"], "range 5-3 is empty"),
        (vec!["--seed", "x"], "`x` is not a seed"),
        (vec!["--seed", "0-99999999999"], "is too long"),
        (vec!["--seed", "12"], "--seed 12: the experiment has no such seed"),
        (vec!["--task", "cartpole"], "--task cartpole: the experiment has no such task"),
    ] {
        let o = bin().arg("sweep").arg(dir.join("figure3.toml")).arg("--dry-run").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
}

/// A run interrupted before its first checkpoint used to be cleared with `remove_dir_all`, taking the files a
/// user had put beside it. Now it starts again from its `config.toml` and nothing else in the folder changes.
#[test]
fn a_rerun_never_deletes_the_users_files() {
    let base = tmp("keep");
    let exp = write_experiment(&base, &EXPERIMENT.replace("seeds = 2", "seeds = 1").replace("\"hac-e-sak\"", ""));
    let out = base.join("out");
    let o = sweep(&exp, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = out.join("pendulum__hac-2l__0");
    let want = results(&out);
    // As a kill before the first checkpoint leaves it, plus a file of the user's.
    for f in ["checkpoint.bin", "summary.json", "metrics.csv"] {
        std::fs::remove_file(run.join(f)).unwrap();
    }
    std::fs::write(run.join("notes.txt"), "my notes").unwrap();
    std::fs::write(out.join("README.txt"), "what this sweep is").unwrap();
    let o = sweep(&exp, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(run.join("notes.txt")).unwrap(), "my notes");
    assert_eq!(std::fs::read_to_string(out.join("README.txt")).unwrap(), "what this sweep is");
    assert_eq!(results(&out), want, "the restarted run repeats the uninterrupted one");
    let _ = std::fs::remove_dir_all(&base);
}

/// SIGINT or SIGTERM to a sweep: it starts nothing more, its running runs stop at their next episode's end with
/// a checkpoint, and it exits with status 75; run again, it ends with the results of an uninterrupted sweep.
#[test]
#[ignore = "slow tier: three sweeps of 4 pendulum runs of 60 episodes (reference, SIGINT, SIGTERM), about 85 s on one core"]
fn an_interrupted_sweep_stops_its_runs_with_checkpoints_and_resumes_to_the_same_results() {
    let base = tmp("sigint");
    let slower =
        EXPERIMENT.replace("episodes = 30", "episodes = 60").replace("checkpoint_every=4", "checkpoint_every=100");
    let exp = write_experiment(&base, &slower);
    let reference = base.join("reference");
    let o = sweep(&exp, &reference);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = results(&reference);
    for (name, sig) in [("int", libc::SIGINT), ("term", libc::SIGTERM)] {
        let out = base.join(name);
        let child = bin()
            .arg("sweep")
            .arg(&exp)
            .args(["--jobs", "2", "--out"])
            .arg(&out)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Once the first runs have written their first evaluation (at episode 0), they are training.
        let t0 = Instant::now();
        let started = |s: u64| out.join(format!("pendulum__hac-2l__{s}/metrics.csv")).exists();
        while !(started(0) && started(1)) {
            assert!(t0.elapsed() < Duration::from_secs(60), "{name}: the runs did not start");
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(100));
        // SAFETY: a signal to our own child, not yet waited for.
        assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
        let o = child.wait_with_output().unwrap();
        let (text, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert_eq!(o.status.code(), Some(75), "{name}: {text}\n{err}");
        assert!(err.contains("interrupted") && !text.contains("FAILED"), "{name}: {text}\n{err}");
        assert!(!out.join("pendulum__hac-e-sak__1").exists(), "{name}: nothing is started after the signal");
        let stopped: Vec<u64> = (0..2)
            .filter(|s| {
                !std::fs::read_to_string(out.join(format!("pendulum__hac-2l__{s}/summary.json")))
                    .unwrap_or_default()
                    .contains("\"finished\": true")
            })
            .collect();
        assert!(!stopped.is_empty(), "{name}: both runs finished before the signal; nothing was interrupted");
        for s in &stopped {
            assert!(out.join(format!("pendulum__hac-2l__{s}/checkpoint.bin")).exists(), "{name}: seed {s}");
        }
        // `--status` reads where each run stands from the folders (no Slurm here).
        let o = bin().arg("sweep").arg(&exp).arg("--out").arg(&out).arg("--status").output().unwrap();
        let st = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{name}: {st}");
        for s in &stopped {
            assert!(
                st.lines().any(|l| l.starts_with(&format!("pendulum__hac-2l__{s} ")) && l.contains(" interrupted ")),
                "{name}: {st}"
            );
        }
        assert!(st.lines().any(|l| l.starts_with("pendulum__hac-e-sak__1 ") && l.contains(" not started ")), "{st}");
        let o = sweep(&exp, &out);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(results(&out), want, "{name}: a resumed sweep differs from an uninterrupted one");
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// `--slurm` on a machine without Slurm's commands: one line that says what to install, and nothing written.
#[test]
fn slurm_without_sbatch_says_what_to_install() {
    let base = tmp("nosbatch");
    let exp = write_experiment(&base, EXPERIMENT);
    let out = base.join("out");
    let empty = base.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let o = bin().arg("sweep").arg(&exp).arg("--out").arg(&out).arg("--slurm").env("PATH", &empty).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("`sbatch` not found") && err.contains("slurm-client"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists(), "nothing written");
    // Bad values are refused before anything is submitted.
    let o = bin()
        .arg("sweep")
        .arg(&exp)
        .arg("--out")
        .arg(&out)
        .args(["--slurm", "--dry-run", "--time", "4h"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--time 4h"), "{err}");
    // A dry run writes the batch script and submits nothing.
    let o = bin()
        .arg("sweep")
        .arg(&exp)
        .arg("--out")
        .arg(&out)
        .args(["--slurm", "--dry-run"])
        .env("PATH", &empty)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("not submitted"), "{text}{}", String::from_utf8_lossy(&o.stderr));
    let scripts: Vec<_> = std::fs::read_dir(out.join("slurm"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "sbatch"))
        .collect();
    assert_eq!(scripts.len(), 1);
    let script = std::fs::read_to_string(scripts[0].path()).unwrap();
    assert!(script.contains("#SBATCH --array=0-3") && script.contains("--run-one"), "{script}");
    assert!(!out.join("slurm/jobs.tsv").exists(), "nothing submitted");
    let _ = std::fs::remove_dir_all(&base);
}
