//! End-to-end checks of the `hacesak` binary: bad input, determinism, checkpoint and resume.

mod common;
use common::*;

use std::path::Path;
use std::process::{Command, Output};

/// A tiny, fast configuration of point-four-rooms.
const TINY: &[&str] = &[
    "--env",
    "point-four-rooms",
    "--set",
    "hac.batch_size=64",
    "--set",
    "hac.min_buffer=32",
    "--set",
    "hac.updates_per_episode=5",
    "--set",
    "train.eval_every=3",
    "--set",
    "train.eval_episodes=10",
    "--set",
    "train.checkpoint_every=3",
];

fn train(out: &Path, episodes: usize, extra: &[&str]) -> Output {
    bin()
        .arg("train")
        .args(TINY)
        .args(["--episodes", &episodes.to_string(), "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// `metrics.csv` without the wall-clock column (the only one that may differ between identical runs).
fn metrics_without_wall(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_s").unwrap();
    text.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, v)| v).collect::<Vec<_>>().join(","))
        .collect()
}

fn assert_clean_error(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "should fail: {err}");
    assert!(err.contains(needle), "stderr should mention {needle:?}: {err}");
    assert!(!err.contains("panicked"), "no panic: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
}

#[test]
fn bad_input_gives_one_line_errors_and_no_run_folder() {
    let cases: &[(&[&str], &str)] = &[
        (&["--env", "nope"], "unknown task `nope`"),
        (&["--variant", "nope"], "unknown variant `nope`"),
        (&["--set", "hac.nope=1"], "unknown config key `hac.nope`"),
        (&["--set", "hac.horizon=0"], "`hac.horizon`"),
        (&["--set", "hac.horizon=-2"], "horizon"),
        (&["--envs", "0"], "`train.envs`"),
        (&["--set", "hac.gamma=abc"], "gamma"),
        (&["--env", "ant-four-rooms", "--set", "env.model=/no/such.xml"], "no such file"),
        (&["--env", "pendulum", "--set", "env.model=/no/such.xml"], "takes no model"),
    ];
    for (args, needle) in cases {
        let out = tmp("bad");
        let o = bin().arg("train").args(*args).arg("--out").arg(&out).output().unwrap();
        assert_clean_error(&o, needle);
        assert!(!out.exists(), "no partial run folder for {args:?}");
    }
    let cfg = tmp("badcfg.toml");
    std::fs::write(&cfg, "[train]\nepisodez = 3\n").unwrap();
    let out = tmp("bad2");
    let o = bin().arg("train").arg("--config").arg(&cfg).arg("--out").arg(&out).output().unwrap();
    assert_clean_error(&o, "`train.episodez`");
    assert!(!out.exists());
    // Users' MuJoCo models: malformed, or with a joint renamed.
    let shipped = include_str!("../../mujoco/models/ant-four-rooms.xml");
    for (name, text, needle) in [
        ("broken.xml", &shipped[..shipped.len() / 3], "broken.xml"),
        ("renamed.xml", &shipped.replace("\"hip_2\"", "\"hip_two\""), "no joint named `hip_2`"),
    ] {
        let model = tmp(name);
        std::fs::write(&model, text).unwrap();
        let out = tmp("bad3");
        let o = bin()
            .args(["train", "--env", "ant-four-rooms", "--set", &format!("env.model={}", model.display()), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_clean_error(&o, needle);
        assert!(!out.exists());
    }
}

#[test]
fn plot_episode_draws_a_trained_run_on_mujoco_and_native_tasks() {
    for (env, variant) in [("ur5-reacher", "hac-3l"), ("ant-four-rooms", "hac-2l"), ("point-four-rooms", "hac-2l")] {
        let out = tmp(&format!("plot-{env}"));
        let o = bin()
            .args(["train", "--env", env, "--variant", variant, "--episodes", "2", "--set", "train.eval_every=2"])
            .args(["--set", "train.eval_episodes=1", "--set", "hac.pretrain_episodes=0", "--set", "hac.min_buffer=32"])
            .args(["--set", "hac.batch_size=32", "--set", "hac.updates_per_episode=2", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{env}: {}", String::from_utf8_lossy(&o.stderr));
        // The default picture goes to the current folder, under the run's name; nothing is written into the run.
        let cwd = tmp(&format!("plot-{env}-cwd"));
        std::fs::create_dir_all(&cwd).unwrap();
        let o = bin().current_dir(&cwd).arg("plot-episode").arg(&out).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{env}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(text.contains("one greedy episode") && text.contains("level 1"), "{text}");
        let name = out.file_name().unwrap().to_string_lossy().into_owned();
        let png = std::fs::read(cwd.join(format!("{name}-episode.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{env}");
        assert!(!out.join("episode.png").exists(), "{env}: a reader writes nothing into the run folder");
        let _ = std::fs::remove_dir_all(&cwd);

        // `inspect` reads the same run and writes nothing.
        let before = std::fs::read(out.join("checkpoint.bin")).unwrap();
        let o = bin().arg("inspect").arg(&out).arg("--json").output().unwrap();
        assert!(o.status.success(), "{env}: {}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["train_episodes"], 2, "{env}");
        let levels = v["levels"].as_array().unwrap();
        assert_eq!(levels.len(), if variant == "hac-3l" { 3 } else { 2 }, "{env}");
        for (i, l) in levels.iter().enumerate() {
            assert_eq!(l["level"], i);
            assert!(l["buffer"].as_u64().unwrap() > 0, "{env}: {l}");
            for k in ["reward0", "penalty", "saturated"] {
                let x = l[k].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&x), "{env} {k}: {l}");
            }
            assert!(l["goal_sensitivity"].as_f64().unwrap() >= 0.0, "{env}: {l}");
            assert!(l["mean_q"].as_f64().unwrap() <= 0.0, "{env}: {l}");
        }
        let o = bin().arg("inspect").arg(&out).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success() && text.contains("goal_sensitivity") && text.contains("checkpoint at 2"), "{text}");
        assert_eq!(std::fs::read(out.join("checkpoint.bin")).unwrap(), before, "{env}: inspect changed the checkpoint");
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn missing_or_corrupt_checkpoints_are_clear_errors() {
    let o = bin().args(["train", "--resume", "/nonexistent/run"]).output().unwrap();
    assert_clean_error(&o, "/nonexistent/run");
    let o = bin().args(["eval", "/nonexistent/run"]).output().unwrap();
    assert_clean_error(&o, "/nonexistent/run");
    let o = bin().args(["inspect", "/nonexistent/run"]).output().unwrap();
    assert_clean_error(&o, "/nonexistent/run");

    let dir = tmp("corrupt");
    let o = train(&dir, 3, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ckpt = dir.join("checkpoint.bin");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let good = bytes.clone();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&ckpt, &bytes).unwrap();
    let o = bin().arg("train").arg("--resume").arg(&dir).args(["--episodes", "6"]).output().unwrap();
    assert_clean_error(&o, "corrupt checkpoint");
    std::fs::write(&ckpt, &good[..good.len() / 3]).unwrap();
    let o = bin().arg("eval").arg(&dir).output().unwrap();
    assert_clean_error(&o, "corrupt checkpoint");
    let o = bin().arg("inspect").arg(&dir).output().unwrap();
    assert_clean_error(&o, "corrupt checkpoint");
    std::fs::remove_file(&ckpt).unwrap();
    // A finished run without its checkpoint is not started again (that would replace its results).
    let o = bin().arg("train").arg("--resume").arg(&dir).output().unwrap();
    assert_clean_error(&o, "no checkpoint");
    // Nothing was lost: the results of the run are still there.
    assert!(dir.join("metrics.csv").exists() && dir.join("summary.json").exists());
}

#[test]
fn same_seed_same_metrics_and_run_folder_contents() {
    let (a, b) = (tmp("det-a"), tmp("det-b"));
    for d in [&a, &b] {
        let o = train(d, 9, &["--seed", "5"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(metrics_without_wall(&a), metrics_without_wall(&b));
    assert_eq!(metrics_without_wall(&a).len(), 1 + 4, "rows at 0, 3, 6, 9 episodes");
    for f in ["config.toml", "metrics.csv", "summary.json", "checkpoint.bin"] {
        assert!(a.join(f).exists(), "{f}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    for k in [
        "env",
        "variant",
        "seed",
        "train_episodes",
        "env_steps",
        "wall_s",
        "final_success_hac",
        "final_success_final_l2",
        "actions_per_s",
        "dead_actors",
    ] {
        assert!(summary.get(k).is_some(), "summary.json has {k}");
    }
    assert_eq!(summary["train_episodes"], 9);
    // The actor probe ran at the last evaluation: a share and a spread, for every level.
    let text = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = text.lines().last().unwrap().split(',').collect();
    let probe: Vec<f64> = header
        .iter()
        .zip(&last)
        .filter(|(c, _)| c.starts_with("saturated_") || c.starts_with("goal_sensitivity_"))
        .map(|(_, v)| v.parse().unwrap())
        .collect();
    assert!(probe.len() == 4 && probe.iter().all(|v| (0.0..=1.0).contains(v)), "{probe:?}");
    // A different seed gives a different run.
    let c = tmp("det-c");
    assert!(train(&c, 9, &["--seed", "6"]).status.success());
    assert_ne!(metrics_without_wall(&a), metrics_without_wall(&c));
    // The resolved config reproduces the run.
    let d = tmp("det-d");
    let o = bin().arg("train").arg("--config").arg(a.join("config.toml")).arg("--out").arg(&d).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(metrics_without_wall(&a), metrics_without_wall(&d));
}

#[test]
fn resumed_run_equals_uninterrupted_run() {
    for variant in ["hac-2l", "hac-e-son", "hac-e-sak"] {
        let (a, b) = (tmp(&format!("res-a-{variant}")), tmp(&format!("res-b-{variant}")));
        let v = ["--variant", variant];
        assert!(train(&a, 12, &v).status.success());
        assert!(train(&b, 6, &v).status.success());
        let o = bin().arg("train").arg("--resume").arg(&b).args(["--episodes", "12"]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(metrics_without_wall(&a), metrics_without_wall(&b), "{variant}");
    }
}

#[test]
fn overlapped_updates_are_deterministic_resume_exactly_and_only_lag_the_policy() {
    const OVERLAP: [&str; 2] = ["--set", "train.overlap_updates=true"];
    for variant in ["hac-2l", "hac-e-sak"] {
        let run_n = |name: &str, episodes: usize, envs: &str, extra: &[&str]| {
            let d = tmp(&format!("ovl-{name}-{variant}"));
            let mut args = vec!["--variant", variant, "--envs", envs, "--threads", "2"];
            args.extend_from_slice(extra);
            let o = train(&d, episodes, &args);
            assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
            d
        };
        let run = |name: &str, episodes: usize, extra: &[&str]| run_n(name, episodes, "2", extra);
        // Deterministic with 2 environments on 2 threads.
        let a = run("a", 12, &OVERLAP);
        let a2 = run("a2", 12, &OVERLAP);
        assert_eq!(metrics_without_wall(&a), metrics_without_wall(&a2), "{variant}: determinism");
        // Resumable to exactly the same results: the checkpoint at the end of the first budget holds the round
        // that was due and had not started. (One environment, so that no episode is in flight at the
        // checkpoint; 6 keeps the evaluations at 3, 6, 9 and 12.)
        let one = run_n("one", 12, "1", &OVERLAP);
        let b = run_n("b", 6, "1", &OVERLAP);
        let o = bin().arg("train").arg("--resume").arg(&b).args(["--episodes", "12"]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(metrics_without_wall(&one), metrics_without_wall(&b), "{variant}: resume");
        // The policy lags one round, so the results differ from HAC's order ...
        let serial = run("serial", 12, &[]);
        assert_ne!(metrics_without_wall(&a), metrics_without_wall(&serial), "{variant}: the option does something");
        // ... and with learning rates too small to move a weight, the policy never changes, so what the
        // environments and the buffers see may not differ at all: the same episodes, evaluations, transitions and
        // exploration. (Only the update statistics move: a row closes before the round of its last episode
        // starts, so it covers the rounds one episode earlier.)
        let frozen = ["--set", "hac.lr_actor=1e-30", "--set", "hac.lr_critic=1e-30", "--set", "hac.surprise.lr=1e-30"];
        let f_serial = run("f-serial", 12, &frozen);
        let f_overlap = run("f-overlap", 12, &[&frozen[..], &OVERLAP[..]].concat());
        // (Revision 3's explorer: its training steps' statistics too; the realised surprise of the rows, measured
        // when they are recorded, must not move.)
        let update_stats = [
            "critic_loss",
            "actor_loss",
            "mean_q",
            "clark_loss",
            "clark_held_out",
            "lewis_objective",
            "gauss_disagreement",
            "disagreement_ratio",
            "lewis_entropy",
        ];
        let env_side = |d: &Path| {
            let text = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let keep: Vec<usize> = (0..header.len())
                .filter(|&i| header[i] != "wall_s" && !update_stats.iter().any(|u| header[i].starts_with(u)))
                .collect();
            assert!(keep.iter().any(|&i| header[i] == "buffer_0") && keep.len() >= 15, "{header:?}");
            text.lines()
                .map(|l| {
                    let v: Vec<&str> = l.split(',').collect();
                    keep.iter().map(|&i| v[i]).collect::<Vec<_>>().join(",")
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(env_side(&f_serial), env_side(&f_overlap), "{variant}: frozen");
        for d in [a, a2, one, b, serial, f_serial, f_overlap] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn sigkill_loses_at_most_one_checkpoint_interval() {
    let dir = tmp("kill");
    let mut child = bin()
        .arg("train")
        .args(TINY)
        .args(["--episodes", "400", "--set", "train.checkpoint_every=2", "--out"])
        .arg(&dir)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ckpt = dir.join("checkpoint.bin");
    let t0 = std::time::Instant::now();
    while !ckpt.exists() && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(700));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(ckpt.exists());
    // Every file is whole: the summary parses, the checkpoint loads (eval uses it).
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["finished"], false);
    let o = bin().arg("eval").arg(&dir).args(["--episodes", "5"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The summary is written with every checkpoint, so it counts at least the checkpoint's episodes.
    let budget = s["train_episodes"].as_u64().unwrap() + 6;
    // As a folder of a build before config.toml's format number: the file without its `schema` line (version 0,
    // the same settings). Raising the budget changes its `episodes` line only: it is not upgraded.
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let old: String = cfg.lines().filter(|l| !l.starts_with("schema = ")).map(|l| format!("{l}\n")).collect();
    assert_ne!(old, cfg);
    std::fs::write(dir.join("config.toml"), &old).unwrap();
    let o = bin().arg("train").arg("--resume").arg(&dir).args(["--episodes", &budget.to_string()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let now = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let changed: Vec<(&str, &str)> = old.lines().zip(now.lines()).filter(|(a, b)| a != b).collect();
    assert_eq!(changed, [("episodes = 400", &*format!("episodes = {budget}"))], "{now}");
    assert_eq!(old.lines().count(), now.lines().count());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(s["train_episodes"] == budget && s["finished"] == true, "resumed run did not reach {budget}: {s}");
}

#[test]
fn listing_commands_work() {
    let o = bin().arg("envs").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && s.contains("pendulum") && s.contains("point-four-rooms"));
    let o = bin().arg("variants").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for v in ["hac-2l", "hac-3l", "hac-e-snn", "hac-e-son", "hac-e-sak", "hac-e-on", "hac-e-ak"] {
        assert_eq!(s.lines().filter(|l| l.starts_with(v) && l.len() > v.len() + 10).count(), 1, "{v}: {s}");
    }
    // `columns`: one row per column of a real run's metrics.csv header (level columns as `NAME_i`).
    let dir = tmp("columns");
    assert!(train(&dir, 3, &[]).status.success());
    let header = std::fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().next().unwrap().to_string();
    let o = bin().arg("columns").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for name in header.split(',') {
        let shown = match name.rsplit_once('_') {
            Some((base, i)) if i.parse::<usize>().is_ok() => format!("| `{base}_i` |"),
            _ => format!("| `{name}` |"),
        };
        assert!(s.contains(&shown), "{name} is not listed: {s}");
    }
    // `config`: the reference with each task's defaults; with flags, one configuration's values; a bad key is
    // refused naming it. The run's config.toml says its format's version.
    let o = bin().arg("config").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && s.contains("| `hac.horizon` | `10`; ") && s.contains("pendulum"), "{s}");
    let o =
        bin().args(["config", "--env", "pendulum", "--variant", "hac-3l", "--set", "hac.gamma=0.9"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && s.contains("| `hac.horizon` | `10` |") && s.contains("| `hac.gamma` | `0.9` |"),
        "{s}"
    );
    let o = bin().args(["config", "--set", "hac.nope=1"]).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("unknown config key `hac.nope`"), "{e}");
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(cfg.lines().any(|l| l == format!("schema = {}", hacesak_runner::config::SCHEMA)), "{cfg}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn explore_writes_a_heat_map_and_coverage() {
    let png = tmp("map.png");
    let o = bin()
        .args(["explore", "--variant", "hac-e-snn", "--episodes", "3", "--set", "hac.batch_size=64", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("coverage 0."), "{s}");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let o = bin().args(["explore", "--env", "pendulum", "--out"]).arg(tmp("p.png")).output().unwrap();
    assert_clean_error(&o, "point-four-rooms");
}

#[test]
fn simulate_writes_a_trajectory_and_a_time_space_diagram() {
    let out = tmp("sim");
    let o = bin()
        .args(["simulate", "--controller", "all", "--steps", "50", "--seed", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("Human") && text.contains("FollowerStopper"), "{text}");
    let csv = std::fs::read_to_string(out.join("human/trajectory.csv")).unwrap();
    assert_eq!(csv.lines().next(), Some("t,vehicle,position,speed,accel,is_av"));
    assert_eq!(csv.lines().count(), 1 + 50 * 22, "one row per vehicle and step");
    assert_eq!(csv.lines().filter(|l| l.ends_with(",1")).count(), 50, "one AV");
    assert_eq!(&std::fs::read(out.join("follower-stopper/time-space.png")).unwrap()[1..4], b"PNG");
    let o = bin().args(["simulate", "--controller", "nope", "--out"]).arg(&out).output().unwrap();
    assert_clean_error(&o, "unknown `nope`");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn simulate_runs_the_highway_and_checks_its_settings() {
    let out = tmp("sim-hw");
    let o = bin()
        .args(["simulate", "--env", "highway", "--controller", "follower-stopper", "--steps", "40"])
        .args(["--set", "env.highway.warmup=300", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert!(rows.len() > 40 * 20, "{} rows", rows.len());
    assert!(rows.iter().any(|r| r[5] == "1") && rows.iter().any(|r| r[5] == "0"), "AVs and humans");
    let steps: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(steps.len(), 40);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["length"], 2800.0);
    assert_eq!(&std::fs::read(out.join("time-space.png")).unwrap()[1..4], b"PNG");
    let o = bin().args(["simulate", "--env", "highway", "--set", "env.ring.noise=1", "--out"]).arg(&out).output();
    assert_clean_error(&o.unwrap(), "only highway parameters");
    let o = bin().args(["simulate", "--env", "highway", "--set", "env.highway.inflow=-3", "--out"]).arg(&out).output();
    assert_clean_error(&o.unwrap(), "env.highway.inflow");
    let _ = std::fs::remove_dir_all(&out);
}

/// A run made before `hac.exploration_revision` existed (its `config.toml` lacks the key, and the format number)
/// resumes under revision 1, the rule it was trained with; its file is not upgraded (a raised budget changes its
/// `episodes` line only), and it reads as revision 1.
#[test]
fn a_run_of_revision_1_resumes_under_revision_1() {
    let dir = tmp("rev1");
    let o = train(&dir, 4, &["--variant", "hac-e-snn", "--set", "hac.exploration_revision=2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("exploration_revision = 2") && text.contains("sync_fallback = \"random\""), "{text}");
    let old: String = text
        .lines()
        .filter(|l| !["schema", "exploration_revision", "sync_fallback", "output"].iter().any(|k| l.starts_with(k)))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&path, &old).unwrap();
    let o = bin().arg("train").arg("--resume").arg(&dir).args(["--episodes", "6"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(s["train_episodes"] == 6 && s["finished"] == true, "{s}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), old.replace("episodes = 4\n", "episodes = 6\n"));
    let o = bin().arg("config").arg("--config").arg(&path).output().unwrap();
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for row in ["| `hac.exploration_revision` | `1` |", "| `hac.sync_fallback` | `greedy` |"] {
        assert!(table.contains(row), "{row}: {table}");
    }
    assert!(table.contains("| `hac.surprise.output` | `perturbation` |"), "{table}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM (a scheduler's preemption) or SIGINT (Ctrl-C) stops a run at its next episode's end: it writes its
/// results and a checkpoint, exits with status 75 ("interrupted, resumable"), and resumed it ends with exactly
/// the metrics of an uninterrupted run (one environment; no scheduled checkpoint falls in the run, so the only
/// one is the interrupt's).
#[test]
fn sigterm_and_sigint_stop_a_run_with_a_checkpoint_that_resumes_exactly() {
    use std::io::BufRead;
    const NO_SCHEDULED: [&str; 2] = ["--set", "train.checkpoint_every=1000"];
    // 100 episodes (about half a second on a fast core): the signal goes after the evaluation at episode 6 (its
    // line on stderr, which is read to its end, so that no write meets a closed pipe), far from the end.
    const EPISODES: usize = 100;
    let reference = tmp("sig-ref");
    assert!(train(&reference, EPISODES, &NO_SCHEDULED).status.success());
    for (name, sig) in [("term", libc::SIGTERM), ("int", libc::SIGINT)] {
        let dir = tmp(&format!("sig-{name}"));
        let mut child = bin()
            .arg("train")
            .args(TINY)
            .args(["--episodes", &EPISODES.to_string(), "--out"])
            .arg(&dir)
            .args(NO_SCHEDULED)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let mut err = String::new();
        let mut sent = false;
        for line in std::io::BufReader::new(stderr).lines() {
            let line = line.unwrap();
            let at = line.strip_prefix("episodes").and_then(|r| r.split_whitespace().next()?.parse::<usize>().ok());
            if !sent && at.is_some_and(|n| n >= 6) {
                // SAFETY: a signal to our own child, not yet waited for.
                assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
                sent = true;
            }
            err.push_str(&line);
            err.push('\n');
        }
        let status = child.wait().unwrap();
        assert!(sent, "{name}: no evaluation line at episode 6 or later: {err}");
        assert_eq!(status.code(), Some(75), "{name}: {err}");
        assert!(err.contains("interrupted after") && err.contains("--resume"), "{name}: {err}");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        let done = s["train_episodes"].as_u64().unwrap() as usize;
        assert!(s["finished"] == false && (6..EPISODES).contains(&done), "{name}: {s}");
        assert!(dir.join("checkpoint.bin").exists(), "{name}: the interrupt's checkpoint");
        let o = bin().arg("train").arg("--resume").arg(&dir).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(metrics_without_wall(&reference), metrics_without_wall(&dir), "{name}: resumed after {done}");
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&reference);
}

/// Every relative link in the repository's Markdown resolves (`scripts/ci/check-links.py`: no network, well
/// under a second), so that moving a document cannot leave links to where it was.
#[test]
fn documentation_links_resolve() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new("python3").arg(root.join("scripts/ci/check-links.py")).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "broken relative links in the documentation:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// No two modules of a crate depend on each other, directly or through others (`scripts/ci/check-import-cycles.py`:
/// the graph of each crate's top-level modules from the paths its non-test code names, well under a second).
#[test]
fn no_import_cycles_between_modules() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out =
        Command::new("python3").arg(root.join("scripts/ci/check-import-cycles.py")).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "import cycles between modules:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The cycle check finds cycles: through `use crate::…`, a `crate::…::` path, `super::…` out of a module file
/// or an inline module, a group `crate::{…}` and a name the root re-exports; not through comments, strings, a
/// character literal or a `#[cfg(test)]` module.
#[test]
fn the_import_cycle_check_finds_cycles() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = tmp("import-cycles");
    let src = dir.join("demo/src");
    std::fs::create_dir_all(src.join("c")).unwrap();
    let write = |name: &str, text: &str| std::fs::write(src.join(name), text).unwrap();
    let check = || {
        let out = Command::new("python3")
            .arg(root.join("scripts/ci/check-import-cycles.py"))
            .arg(&dir)
            .output()
            .expect("python3 runs");
        (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string())
    };
    write("lib.rs", "mod a;\nmod b;\nmod c;\npub use c::Thing;\n");
    write("a.rs", "use crate::b::f;\n// crate::c::x\nconst S: &str = \"crate::c::y\";\n");
    write("b.rs", "pub fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::a::x;\n}\n");
    write("c/mod.rs", "pub struct Thing;\n");
    assert_eq!(check(), (true, String::new()));
    write("b.rs", "pub fn f() { let _ = '{'; crate::c::g(); }\n");
    write("c/mod.rs", "pub struct Thing;\nfn g() { super::a::h() }\n");
    let (ok, out) = check();
    assert!(!ok && out.starts_with("demo: a → b → c → a\n"), "{out}");
    write("a.rs", "use std::path::Path;\n");
    write("b.rs", "use crate::Thing;\nmod inner {\n    use super::super::a;\n}\n");
    write("c/mod.rs", "pub struct Thing;\nuse crate::{b, d};\n");
    let (ok, out) = check();
    assert!(!ok && out.starts_with("demo: b → c → b\n"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Actors learning at rate 1 saturate within their first updates: training warns at the evaluation that finds
/// them dead, `summary.json` lists their levels, and the report's "Dead actors" section names the run; at the
/// default rate nothing of the kind is said.
#[test]
fn a_dead_actor_is_warned_of_listed_in_the_summary_and_reported() {
    let (dead, live) = (tmp("dead-actor"), tmp("live-actor"));
    let o = train(&dead, 9, &["--seed", "1", "--set", "hac.lr_actor=1.0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    for level in 0..2 {
        assert!(
            err.contains(&format!("warning: level {level}'s actor is dead at 3 episodes: saturated 1.000")),
            "{err}"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dead.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["dead_actors"], serde_json::json!([0, 1]));
    // `inspect` flags it from the checkpoint, and tells when training first found it dead.
    let o = bin().arg("inspect").arg(&dead).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && out.contains("dead actor: saturated and blind to its goal"), "{out}");
    assert!(out.contains("level 0 in training: dead at 3 of 3 evaluations, first at 3 episodes"), "{out}");
    let o = train(&live, 9, &["--seed", "1"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !err.contains("dead"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(live.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["dead_actors"], serde_json::json!([]));
    let out = String::from_utf8_lossy(&bin().arg("inspect").arg(&live).output().unwrap().stdout).to_string();
    assert!(out.contains("level 0 in training: dead at 0 of 3 evaluations\n") && !out.contains("dead actor"), "{out}");
    // The report over both.
    let (runs, out) = (tmp("dead-actor-runs"), tmp("dead-actor-report"));
    std::fs::create_dir_all(&runs).unwrap();
    for (d, name) in [(&dead, "a"), (&live, "b")] {
        std::fs::rename(d, runs.join(name)).unwrap();
    }
    let o = bin().arg("report").arg(&runs).arg("--out").arg(out.join("r")).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("r/report.md")).unwrap();
    assert!(md.contains("2 of 2 runs have these measures; 1 had one."), "{md}");
    for level in 0..2 {
        assert!(md.contains(&format!("| point-four-rooms | hac-2l | 1 | {level} | 3 | yes |")), "{md}");
    }
    for d in [runs, out] {
        let _ = std::fs::remove_dir_all(d);
    }
}
