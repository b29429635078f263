//! The `hacesak` binary against hostile input, round two (issue 30): values inside every per-key bound whose
//! combination needs more memory than the process may have, memory limits other than the machine's RAM, user
//! MuJoCo models that ask for more than they should, time steps that make time and positions meaningless, and
//! action spaces wider than a fixed scratch row. Every check here failed (or hung, or crashed) before the fix it
//! guards. Nothing here allocates more than a little: refusals are made on estimates, and a run that could
//! allocate is wrapped in `ulimit -v` and a time limit.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hacesak"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hacesak-bounds-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `cmd`, killing it (and failing the test) if it takes longer than `secs` seconds.
fn within(mut cmd: Command, secs: u64) -> Output {
    let mut child = cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("still running after {secs} s (killed): {}", String::from_utf8_lossy(&o.stderr));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// The binary with `args`, at most 60 s.
fn run(args: &[&str]) -> Output {
    let mut c = bin();
    c.args(args);
    within(c, 60)
}

/// The binary with `args` under `ulimit -v kib` (its address space limited to `kib` KiB), at most 60 s.
fn run_limited(kib: u64, args: &[&str]) -> Output {
    let mut c = Command::new("sh");
    c.arg("-c").arg(format!("ulimit -v {kib} && exec \"$0\" \"$@\"")).arg(env!("CARGO_BIN_EXE_hacesak")).args(args);
    within(c, 60)
}

/// A one-line error naming `needles`, without a panic, an abort or a signal.
fn refused(o: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.code().is_some(), "killed by a signal ({:?}): {err}", o.status);
    assert!(!o.status.success(), "should fail: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}: {err}");
    }
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "no panic or abort: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
    err
}

fn succeeded(o: &Output) {
    assert!(o.status.success(), "should succeed: {}", String::from_utf8_lossy(&o.stderr));
}

/// Cheap training settings: one short episode and an evaluation.
const CHEAP: &[&str] = &[
    "--episodes",
    "2",
    "--set",
    "hac.batch_size=8",
    "--set",
    "hac.min_buffer=4",
    "--set",
    "hac.updates_per_episode=1",
    "--set",
    "train.eval_every=2",
    "--set",
    "train.eval_episodes=1",
];

#[test]
fn action_spaces_wider_than_64_train_and_evaluate() {
    // 70 AVs: a 70-wide action, and subgoals as wide. It used to panic: "action and subgoal dimensions up to 64".
    let out = tmp("wide");
    let o = out.to_str().unwrap();
    let mut a = vec!["train", "--env", "ring", "--out", o];
    for s in [
        "env.ring.avs=70",
        "env.ring.vehicles=80",
        "env.ring.length_min=600",
        "env.ring.length_max=700",
        "env.ring.horizon=20",
        "env.ring.warmup=10",
        "env.ring.success_window=10",
    ] {
        a.extend(["--set", s]);
    }
    a.extend(CHEAP);
    succeeded(&run(&a));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"finished\": true"), "{summary}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_memory_check_heeds_the_address_space_limit() {
    let out = tmp("rlimit-as");
    let o = out.to_str().unwrap();
    // About 3.3 GiB of surprise networks: within this machine's memory, not within a 1 GB `ulimit -v`, where it
    // used to abort on an allocation.
    let e = refused(
        &run_limited(
            1_000_000,
            &["train", "--variant", "hac-e-sak", "--set", "hac.surprise.hidden=[4096,4096]", "--out", o],
        ),
        &["hac.surprise.hidden", "RLIMIT_AS", "GiB"],
    );
    assert!(e.contains("ulimit -v"), "{e}");
    assert!(!out.exists(), "a refused run leaves no folder");
    // What fits is not refused under the same limit.
    let mut a = vec!["train", "--variant", "hac-e-sak", "--out", o];
    a.extend(CHEAP);
    succeeded(&run_limited(1_000_000, &a));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn simulate_refuses_what_it_would_hold_past_the_memory_check() {
    let out = tmp("sim-memory");
    let o = out.to_str().unwrap();
    // Every value within its bound; the trajectory of 10⁶ steps of 10⁴ vehicles is over a terabyte. It used to
    // grow until the allocator gave up (here at the 1 GB limit, an abort).
    let e = refused(
        &run_limited(
            1_000_000,
            &[
                "simulate",
                "--out",
                o,
                "--steps",
                "1000000",
                "--set",
                "env.ring.horizon=1000000",
                "--set",
                "env.ring.vehicles=10000",
                "--set",
                "env.ring.length_min=60000",
                "--set",
                "env.ring.length_max=60000",
            ],
        ),
        &["--steps", "env.ring.vehicles", "GiB"],
    );
    assert!(e.contains("memory"), "{e}");
    // The highway: its vehicles are bounded by its inflow.
    refused(
        &run_limited(
            1_000_000,
            &["simulate", "--env", "highway", "--out", o, "--steps", "1000000", "--set", "env.highway.horizon=1000000"],
        ),
        &["--steps", "env.highway.inflow", "GiB"],
    );
    assert!(!out.exists(), "nothing was simulated");
    // What fits runs under the same limit.
    succeeded(&run_limited(1_000_000, &["simulate", "--out", o, "--steps", "50"]));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn time_steps_that_make_time_or_positions_meaningless_are_refused() {
    let out = tmp("dt");
    let o = out.to_str().unwrap();
    // dt = 1e308 used to hang inside plotters on the ring and abort on a 4 GiB allocation on the highway.
    for road in ["ring", "highway"] {
        for dt in ["1e308", "11", "1e-9"] {
            let set = format!("env.{road}.dt={dt}");
            let key = format!("env.{road}.dt");
            refused(
                &run_limited(1_000_000, &["simulate", "--env", road, "--out", o, "--steps", "20", "--set", &set]),
                &[&key, dt],
            );
            refused(&run_limited(1_000_000, &["train", "--env", road, "--out", o, "--set", &set]), &[&key]);
        }
    }
    // A highway so long that positions along it stop being finite.
    refused(
        &run_limited(
            1_000_000,
            &[
                "simulate",
                "--env",
                "highway",
                "--out",
                o,
                "--steps",
                "20",
                "--set",
                "env.highway.length=1e308",
                "--set",
                "env.highway.ghost_length=1e308",
            ],
        ),
        &["env.highway.length"],
    );
    assert!(!out.exists(), "nothing was simulated");
    // Within the bounds, both roads still simulate.
    for (road, dt) in [("ring", "10"), ("highway", "0.001")] {
        let set = format!("env.{road}.dt={dt}");
        succeeded(&run_limited(1_000_000, &["simulate", "--env", road, "--out", o, "--steps", "20", "--set", &set]));
        let _ = std::fs::remove_dir_all(&out);
    }
}
