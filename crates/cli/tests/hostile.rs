//! The `hacesak` binary against hostile but fair input: sizes no machine holds, endless files, settings that
//! would be silently ignored, a second writer, a folder with the user's files in it, and error messages that
//! must name the key and say each cause once. Every check here failed before the fix it guards.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hacesak_runner::files::FolderLock;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hacesak"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hacesak-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

/// A one-line error naming `needles`, without a panic, a backtrace or a cause said twice.
fn refused(o: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "should fail: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}: {err}");
    }
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "no panic or abort: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
    assert!(err.matches("os error").count() <= 1, "a cause said twice: {err}");
    let parts: Vec<&str> = err.trim().split(": ").collect();
    assert!(parts.windows(2).all(|w| w[0] != w[1]), "a doubled cause: {err}");
    err
}

/// A tiny point-four-rooms run.
const TINY: &[&str] = &[
    "--env",
    "point-four-rooms",
    "--set",
    "hac.batch_size=32",
    "--set",
    "hac.min_buffer=16",
    "--set",
    "hac.updates_per_episode=2",
    "--set",
    "train.eval_every=2",
    "--set",
    "train.eval_episodes=2",
    "--set",
    "train.checkpoint_every=2",
];

fn train(out: &Path, episodes: usize) -> Output {
    bin().arg("train").args(TINY).args(["--episodes", &episodes.to_string(), "--out"]).arg(out).output().unwrap()
}

#[test]
fn sizes_beyond_their_bounds_are_refused_before_anything_is_allocated() {
    let out = tmp("sizes");
    let o = out.to_str().unwrap();
    for (set, key) in [
        ("train.eval_episodes=100000000000", "train.eval_episodes"),
        ("train.eval_episodes=9223372036854775807", "train.eval_episodes"),
        ("train.eval_envs=100000000", "train.eval_envs"),
        ("train.threads=1000000", "train.threads"),
        ("train.episodes=9223372036854775807", "train.episodes"),
        ("hac.hidden=[1000000000]", "hac.hidden"),
        ("hac.surprise.hidden=[1000000000]", "hac.surprise.hidden"),
        ("hac.batch_size=9223372036854775807", "hac.batch_size"),
        ("hac.horizon=9223372036854775807", "hac.horizon"),
        ("hac.her_goals=1000000000000", "hac.her_goals"),
    ] {
        refused(&run(&["train", "--episodes", "1", "--set", set, "--out", o]), &[key]);
        assert!(!out.exists(), "{set}: a refused run leaves no folder");
    }
    // Within every per-key limit, but the networks and a batch's activations need terabytes.
    let wide = format!("hac.hidden=[{}]", vec!["16384"; 16].join(","));
    let e = refused(&run(&["train", "--set", &wide, "--set", "hac.batch_size=1048576", "--out", o]), &["GiB"]);
    assert!(e.contains("hac.hidden") && e.contains("memory"), "{e}");
    // `eval --episodes` of an absurd count, u64::MAX included, is refused before the run is even opened.
    for n in ["100000000000", "18446744073709551615"] {
        refused(&run(&["eval", "/nonexistent-run", "--episodes", n]), &["--episodes", "limit"]);
    }
}

#[test]
fn an_endless_config_file_is_cut_off_and_a_pipe_still_works() {
    let out = tmp("config");
    let o = out.to_str().unwrap();
    refused(&run(&["train", "--config", "/dev/zero", "--out", o]), &["/dev/zero", "larger than"]);
    refused(&run(&["train", "--config", "/tmp", "--out", o]), &["/tmp", "is a folder"]);
    refused(&run(&["train", "--config", "/no/such.toml", "--out", o]), &["/no/such.toml", "no such file"]);
    // A pipe (`--config <(...)` in a shell).
    let mut child = bin()
        .args(["train", "--config", "/dev/stdin", "--out", o])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(b"[hac]\nhorizon = 7\n[train]\neval_every = 0\n").unwrap();
    let r = child.wait_with_output().unwrap();
    // The piped file was read: its deliberately bad value is what is refused.
    refused(&r, &["train.eval_every"]);
    assert!(!out.exists());
}

#[test]
fn settings_that_would_be_silently_ignored_are_refused() {
    let out = tmp("ignored");
    let o = out.to_str().unwrap();
    // `hac.levels` used to be accepted and replaced by the variant's level count.
    refused(&run(&["train", "--set", "hac.levels=3", "--out", o]), &["hac.levels", "levels"]);
    let cfg = out.with_extension("toml");
    std::fs::write(&cfg, "[hac]\nlevels = 3\n").unwrap();
    refused(&run(&["train", "--config", cfg.to_str().unwrap(), "--out", o]), &["hac.levels"]);
    let _ = std::fs::remove_file(&cfg);
    assert!(!out.exists());
    // Steps beyond the horizon were silently capped; NaN, negative and infinite desired speeds were taken.
    refused(&run(&["simulate", "--steps", "5000", "--out", o]), &["--steps 5000", "horizon"]);
    for u in ["nan", "-1", "inf"] {
        refused(&run(&["simulate", "--controller", &format!("follower-stopper={u}"), "--out", o]), &["--controller"]);
    }
    assert!(!out.exists(), "nothing was simulated");
}

#[test]
fn resuming_with_a_budget_below_what_is_done_is_refused_and_changes_nothing() {
    let out = tmp("budget");
    assert!(train(&out, 4).status.success());
    let before = std::fs::read(out.join("config.toml")).unwrap();
    let o = out.to_str().unwrap();
    refused(&run(&["train", "--resume", o, "--episodes", "2"]), &["--episodes 2", "4 episodes"]);
    assert_eq!(std::fs::read(out.join("config.toml")).unwrap(), before, "config.toml was rewritten");
    // Equal to what is done: accepted (nothing left to train).
    assert!(run(&["train", "--resume", o, "--episodes", "4"]).status.success());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_run_killed_before_its_first_checkpoint_resumes_from_its_config() {
    let out = tmp("no-checkpoint");
    assert!(train(&out, 2).status.success());
    // As a kill before the first checkpoint leaves it: the configuration and nothing learned.
    for f in ["checkpoint.bin", "summary.json", "metrics.csv"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = out.to_str().unwrap();
    let r = run(&["train", "--resume", o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"finished\": true") && summary.contains("\"train_episodes\": 2"), "{summary}");
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_second_writer_is_refused_naming_the_holder() {
    let out = tmp("locked");
    assert!(train(&out, 2).status.success());
    let o = out.to_str().unwrap();
    let lock = FolderLock::acquire(&out).unwrap();
    let holder = format!("pid {}", std::process::id());
    refused(&run(&["train", "--resume", o, "--episodes", "4"]), &["in use by", &holder]);
    // Reading is not writing: a run being trained can be evaluated and inspected.
    assert!(run(&["eval", o, "--episodes", "2"]).status.success());
    assert!(run(&["inspect", o]).status.success());
    drop(lock);
    assert!(run(&["train", "--resume", o, "--episodes", "4"]).status.success());
    // A sweep's folder too.
    let exp = out.with_extension("toml");
    std::fs::write(
        &exp,
        "name = \"l\"\nvariants = [\"hac-2l\"]\nseeds = 1\n[[task]]\nenv = \"pendulum\"\nepisodes = 1\n",
    )
    .unwrap();
    let sweep_dir = tmp("locked-sweep");
    std::fs::create_dir_all(&sweep_dir).unwrap();
    let lock = FolderLock::acquire(&sweep_dir).unwrap();
    let r = run(&["sweep", exp.to_str().unwrap(), "--out", sweep_dir.to_str().unwrap()]);
    refused(&r, &["in use by", &holder]);
    drop(lock);
    let _ = std::fs::remove_file(&exp);
    let _ = std::fs::remove_dir_all(&sweep_dir);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn simulate_never_overwrites_a_folder_it_did_not_write() {
    let run_dir = tmp("sim-into-run");
    assert!(train(&run_dir, 2).status.success());
    let summary = std::fs::read(run_dir.join("summary.json")).unwrap();
    let o = run_dir.to_str().unwrap();
    refused(&run(&["simulate", "--steps", "10", "--out", o]), &["did not write"]);
    assert_eq!(std::fs::read(run_dir.join("summary.json")).unwrap(), summary, "the run's summary was overwritten");
    // Its own folder it may write again.
    let sim = tmp("sim");
    let s = sim.to_str().unwrap();
    assert!(run(&["simulate", "--steps", "10", "--out", s]).status.success());
    assert!(run(&["simulate", "--steps", "10", "--out", s]).status.success());
    let _ = std::fs::remove_dir_all(&sim);
    let _ = std::fs::remove_dir_all(&run_dir);
}

#[test]
fn errors_name_the_key_and_the_value_and_say_each_cause_once() {
    let out = tmp("messages");
    let o = out.to_str().unwrap();
    for (args, needles) in [
        (vec!["--set", "hac.explorer=foo"], vec!["`hac.explorer`", "foo"]),
        (vec!["--set", "hac.hidden=[64.5]"], vec!["`hac.hidden", "64.5"]),
        (vec!["--env", "ring", "--set", "env.ring.frames=0"], vec!["`env.ring.frames`"]),
        (vec!["--env", "ring", "--set", "env.ring.length_max=5000000000"], vec!["`env.ring.length_max`", "5000000000"]),
        (vec!["--env", "highway", "--set", "env.highway.noise_scaling=x"], vec!["`env.highway"]),
        (vec!["--env", "ant-reacher", "--set", "env.model=/tmp"], vec!["`env.model`", "is a folder"]),
        (vec!["--env", "ant-reacher", "--set", "env.model=/dev/null"], vec!["`env.model`", "not a regular file"]),
    ] {
        let mut a = vec!["train", "--out", o];
        a.extend(args);
        refused(&run(&a), &needles);
    }
    // A checkpoint that cannot be read: its path and reason, once.
    let r = tmp("messages-run");
    assert!(train(&r, 2).status.success());
    std::fs::remove_file(r.join("checkpoint.bin")).unwrap();
    std::fs::create_dir_all(r.join("checkpoint.bin")).unwrap();
    let e = refused(&run(&["eval", r.to_str().unwrap()]), &["checkpoint.bin"]);
    assert!(!e.contains("os error"), "{e}");
    refused(&run(&["eval", "/no/such/run"]), &["/no/such/run", "no such run folder"]);
    let _ = std::fs::remove_dir_all(&r);
}
