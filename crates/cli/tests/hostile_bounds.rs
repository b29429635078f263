//! The `hacesak` binary against hostile input, round two (issue 30): values inside every per-key bound whose
//! combination needs more memory than the process may have, memory limits other than the machine's RAM, user
//! MuJoCo models that ask for more than they should, time steps that make time and positions meaningless, and
//! action spaces wider than a fixed scratch row. Every check here failed (or hung, or crashed) before the fix it
//! guards. Nothing here allocates more than a little: refusals are made on estimates, and a run that could
//! allocate is wrapped in `ulimit -v` and a time limit.

mod common;
use common::*;

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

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

/// The shipped UR5 model with `asset` (elements of `<asset>`) and `top` (elements of `<mujoco>`) added.
fn ur5_with(asset: &str, top: &str) -> String {
    let xml = include_str!("../../mujoco/models/ur5-reacher.xml");
    xml.replacen("<worldbody>", &format!("<asset>{asset}</asset>\n  {top}\n  <worldbody>"), 1)
}

#[test]
fn a_users_mujoco_model_is_bounded_before_mujoco_allocates_it() {
    let dir = tmp("mjcf");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    let model = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        format!("env.model={}", p.display())
    };
    let train = |set: &str| run_limited(1_000_000, &["train", "--env", "ur5-reacher", "--out", o, "--set", set]);
    // A 10⁵ × 10⁵ height field: 40 GB of samples. MuJoCo died on it with SIGSEGV.
    let set = model("hfield.xml", &ur5_with(r#"<hfield name="h" nrow="100000" ncol="100000" size="1 1 1 1"/>"#, ""));
    refused(&train(&set), &["env.model", "hfield", "nrow"]);
    // An include that never ends (a pipe): MuJoCo blocked reading it.
    let fifo = dir.join("fifo.xml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let set = model("fifo.xml.main", &ur5_with("", r#"<include file="fifo.xml"/>"#));
    refused(&train(&set), &["env.model", "fifo.xml", "not a regular file"]);
    // Asset files that are not regular files, and a PNG whose header says 10⁵ × 10⁵ pixels.
    let set = model("mesh.xml", &ur5_with(r#"<mesh name="m" file="/dev/zero"/>"#, ""));
    refused(&train(&set), &["env.model", "mesh", "/dev/zero", "not a regular file"]);
    let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    png.extend(100_000u32.to_be_bytes());
    png.extend(100_000u32.to_be_bytes());
    png.extend([8, 6, 0, 0, 0, 0, 0, 0, 0]);
    std::fs::write(dir.join("big.png"), png).unwrap();
    let set = model("png.xml", &ur5_with(r#"<texture name="t" type="2d" file="big.png"/>"#, ""));
    refused(&train(&set), &["env.model", "texture", "big.png", "pixels"]);
    // Sizes MuJoCo would allocate: the arena, a built-in texture, a nested include's height field.
    let set = model("memory.xml", &ur5_with("", r#"<size memory="64G"/>"#));
    refused(&train(&set), &["env.model", "memory=\"64G\""]);
    let set = model(
        "tex.xml",
        &ur5_with(r#"<texture name="t" type="2d" builtin="checker" width="100000" height="100000"/>"#, ""),
    );
    refused(&train(&set), &["env.model", "texture", "width"]);
    std::fs::write(
        dir.join("inner.xml"),
        r#"<mujoco><asset><hfield name="h" nrow="20000" ncol="20000" size="1 1 1 1"/></asset></mujoco>"#,
    )
    .unwrap();
    std::fs::write(dir.join("outer.xml"), r#"<mujoco><include file="inner.xml"/></mujoco>"#).unwrap();
    let set = model("nested.xml", &ur5_with("", r#"<include file="outer.xml"/>"#));
    refused(&train(&set), &["env.model", "outer.xml", "inner.xml", "nrow"]);
    assert!(!out.exists(), "a refused run leaves no folder");
    // Within the bounds: a small height field, a small arena and an include still load and train.
    std::fs::write(dir.join("small.xml"), r#"<mujoco><size memory="8M"/></mujoco>"#).unwrap();
    let set = model(
        "fine.xml",
        &ur5_with(r#"<hfield name="h" nrow="10" ncol="10" size="1 1 1 1"/>"#, r#"<include file="small.xml"/>"#),
    );
    let mut a = vec!["train", "--env", "ur5-reacher", "--out", o, "--set", &set];
    a.extend(CHEAP);
    succeeded(&run_limited(2_000_000, &a));
    let _ = std::fs::remove_dir_all(&dir);
}
