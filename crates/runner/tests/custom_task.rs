//! A task of the user's own, registered by name (`hacesak_envs::register`), goes through the whole runner as a
//! built-in one does: it learns, its run folder resumes exactly, evaluation and the report read it; bad names
//! are refused.

use std::sync::Arc;

use hacesak_env::Task;
use hacesak_runner::config::Overrides;
use hacesak_runner::{RunConfig, Trainer};

#[path = "../examples/custom_task.rs"]
#[allow(dead_code)]
mod example;

fn register() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        hacesak_envs::register(
            "point-reach",
            "the example task",
            Arc::new(|| Ok(Arc::new(example::PointReach::new()) as Arc<dyn Task>)),
        )
        .unwrap();
    });
}

fn config(sets: &[&str]) -> RunConfig {
    let mut all = vec!["env=point-reach".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    RunConfig::resolve(&Overrides { sets: all, ..Default::default() }).unwrap()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hacesak-custom-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn a_registered_task_trains_resumes_and_reports_like_a_built_in_one() {
    register();
    // Learns: measured on seed 0, greedy success 0.96 at 100 episodes (0.02 untrained).
    let dir = tmp("learn");
    let mut t = Trainer::create(config(&["train.episodes=100", "train.eval_every=25"]), dir.clone()).unwrap();
    t.run(true, &mut |_| {}).unwrap();
    let best = t.rows().iter().map(|r| r.eval.success_hac).fold(0.0, f64::max);
    assert!(
        best >= 0.8,
        "the example task was not learned: {:?}",
        t.rows().iter().map(|r| r.eval.success_hac).collect::<Vec<_>>()
    );
    drop(t);
    // Read back: evaluation from the folder and the report.
    let (cfg, e) = hacesak_runner::run::eval_run(&dir, 100).unwrap();
    assert_eq!(cfg.env.name, "point-reach");
    assert!(e.success_hac >= 0.8, "the trained policy evaluated from its folder: {e:?}");
    let r = hacesak_analysis::report::report(&dir, Some(&dir.join("report"))).unwrap();
    assert_eq!((r.runs, r.tasks.clone()), (1, vec!["point-reach".to_string()]));
    // Resumes exactly.
    let small = ["hac.batch_size=64", "hac.min_buffer=32", "hac.updates_per_episode=5", "train.eval_every=3"];
    let (a, b) = (tmp("a"), tmp("b"));
    let mut whole = Trainer::create(config(&[&small[..], &["train.episodes=12"]].concat()), a.clone()).unwrap();
    whole.run(true, &mut |_| {}).unwrap();
    let mut half = Trainer::create(config(&[&small[..], &["train.episodes=6"]].concat()), b.clone()).unwrap();
    half.run(true, &mut |_| {}).unwrap();
    drop(half);
    let mut rest = Trainer::resume(b.clone(), Some(12)).unwrap();
    rest.run(true, &mut |_| {}).unwrap();
    let strip = |rows: &[hacesak_runner::run::MetricsRow]| {
        rows.iter().map(|r| (r.train_episodes, r.env_steps, r.eval.success_hac.to_bits())).collect::<Vec<_>>()
    };
    assert_eq!(strip(whole.rows()), strip(rest.rows()));
    for d in [dir, a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_task_names_are_refused() {
    register();
    let f: hacesak_envs::TaskFactory = Arc::new(|| Ok(Arc::new(example::PointReach::new()) as Arc<dyn Task>));
    for (name, why) in
        [("pendulum", "built-in"), ("point-reach", "already registered"), ("My Task", "lower-case"), ("", "lower-case")]
    {
        let e = hacesak_envs::register(name, "x", f.clone()).unwrap_err().to_string();
        assert!(e.contains(why), "{name:?}: {e}");
    }
    let e = RunConfig::resolve(&Overrides { sets: vec!["env=no-such-task".into()], ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("point-reach"), "the registered task is listed among the known ones: {e}");
}
