//! Alignment with the Python `mujoco` 3.17.0 package (as EnvPool checks its environments): each task's Rust
//! environment and the reference script `reference_step.py` step the same model file from the same state with
//! the same 1 000 random actions; every position and velocity must agree to 1e-6 relative.
//!
//! The reference runs in `third_party/mujoco/venv`, which `scripts/setup/setup-mujoco.sh --python` makes from PyPI.

use std::path::{Path, PathBuf};
use std::process::Command;

use hacesak_env::make_rng;
use hacesak_mujoco::{MjTask, Robot, ant::Ant, ur5::Ur5Reacher};
use rand::RngExt;

const ACTIONS: usize = 1000;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn python() -> PathBuf {
    let status = Command::new("bash").arg(root().join("scripts/setup/setup-mujoco.sh")).arg("--python").status();
    assert!(
        status.map(|s| s.success()).unwrap_or(false),
        "scripts/setup/setup-mujoco.sh --python failed: the reference needs python3 -m venv and PyPI"
    );
    root().join("third_party/mujoco/venv/bin/python")
}

fn write_f64(path: &Path, xs: &[f64]) {
    let bytes: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

fn read_f64(path: &Path) -> Vec<f64> {
    let b = std::fs::read(path).unwrap();
    b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
}

/// Steps `robot` in Rust and in Python; returns the largest relative difference and the number of values.
fn align<R: Robot>(robot: R, seed: u64) -> (f64, usize) {
    let task = MjTask::new(robot.clone()).unwrap();
    let spec = robot.spec();
    let dir = std::env::temp_dir().join(format!("hacesak-align-{}-{}-{seed}", robot.name(), std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("model.xml");
    std::fs::write(&model, robot.model_xml()).unwrap();

    let mut rng = make_rng(seed, 9, 0);
    let (nq, nv) = (task.layout().nq, task.layout().nv);
    let (mut goal, mut qpos, mut qvel) = (vec![0.0; spec.end_goal_dim], vec![0.0; nq], vec![0.0; nv]);
    robot.sample(&mut rng, true, &mut goal, &mut qpos, &mut qvel);
    let mut actions = Vec::with_capacity(ACTIONS * spec.action_dim);
    for _ in 0..ACTIONS {
        for (lo, hi) in spec.action_low.iter().zip(&spec.action_high) {
            actions.push(rng.random_range(*lo..*hi));
        }
    }
    let mut env = task.env();
    env.reset_to(&qpos, &qvel);
    let mut ours = Vec::new();
    let mut row = Vec::new();
    env.raw_state(&mut row);
    ours.extend_from_slice(&row);
    for a in actions.chunks(spec.action_dim) {
        env.apply(a);
        env.raw_state(&mut row);
        ours.extend_from_slice(&row);
    }

    write_f64(&dir.join("init.f64"), &[qpos, qvel].concat());
    write_f64(&dir.join("ctrl.f64"), &actions.iter().map(|a| f64::from(*a)).collect::<Vec<_>>());
    let joints: Vec<&str> = robot.joints().iter().map(|j| j.0).collect();
    let out = Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference_step.py"))
        .arg(&model)
        .arg(&dir)
        .arg(robot.frame_skip().to_string())
        .arg(joints.join(","))
        .arg(robot.driven().join(","))
        .output()
        .unwrap();
    assert!(out.status.success(), "reference failed: {}", String::from_utf8_lossy(&out.stderr));
    let theirs = read_f64(&dir.join("python.f64"));
    assert_eq!(ours.len(), theirs.len());
    let worst = ours
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs() / a.abs().max(b.abs()).max(1e-12))
        .filter(|r| r.is_finite())
        .fold(0.0, f64::max);
    let _ = std::fs::remove_dir_all(&dir);
    // The ant must actually move and the arm swing, or the comparison says little.
    let first = &ours[..nq + nv];
    let last = &ours[ours.len() - nq - nv..];
    let moved = first.iter().zip(last).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved > 0.1, "{}: the state barely changed ({moved})", robot.name());
    (worst, ours.len())
}

#[test]
fn ur5_reacher_matches_python_mujoco() {
    let (worst, n) = align(Ur5Reacher, 1);
    eprintln!("ur5-reacher: {n} values over {ACTIONS} actions, largest relative difference {worst:e}");
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn ant_reacher_matches_python_mujoco() {
    let (worst, n) = align(Ant::reacher(), 2);
    eprintln!("ant-reacher: {n} values over {ACTIONS} actions, largest relative difference {worst:e}");
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn ant_four_rooms_matches_python_mujoco() {
    let (worst, n) = align(Ant::four_rooms(), 3);
    eprintln!("ant-four-rooms: {n} values over {ACTIONS} actions, largest relative difference {worst:e}");
    assert!(worst <= 1e-6, "{worst}");
}
