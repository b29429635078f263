//! A task of the user's own, declared in full and registered by name (`hacesak_envs::register`), goes through
//! the whole runner as a built-in one does: its presets and its parameter (`env.point-reach.speed`) resolve,
//! are checked naming the key and reach the task; it learns, its run folder resumes exactly with its
//! parameter, evaluation and the report read it, the configuration reference lists its parameter; bad names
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
        hacesak_envs::register(example::declaration()).unwrap();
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
fn a_registered_tasks_presets_and_parameters_resolve_like_a_built_in_ones() {
    register();
    // Its presets, under the user's settings.
    let c = config(&[]);
    assert_eq!((c.train.episodes, c.train.eval_every, c.hac.horizon), (200, 25, 10));
    assert_eq!(config(&["train.episodes=7"]).train.episodes, 7);
    // Its parameter: given in full once read, written under [env.point-reach], read back the same.
    assert_eq!(c.env.params.get("speed").and_then(toml::Value::as_float), Some(0.5));
    let c = config(&["env.point-reach.speed=0.25"]);
    let text = c.to_toml();
    assert!(text.contains("[env.point-reach]") && text.contains("speed = 0.25"), "{text}");
    assert_eq!(RunConfig::from_toml("x", &text).unwrap(), c);
    // It reaches the task: one step of action 1 moves the point by 0.25.
    let task = c.env.make().unwrap();
    let mut env = task.new_env();
    let (mut s, mut g) = ([0f32; 2], [0f32; 2]);
    let mut rng = hacesak_env::make_rng(0, 0, 0);
    env.reset(&mut rng, true, &mut s, &mut g);
    let before = s;
    let a = [if before[0] < 0.0 { 1.0 } else { -1.0 }, 0.0];
    env.step(&a, &mut s);
    assert!(((s[0] - before[0]).abs() - 0.25).abs() < 1e-6, "{before:?} → {s:?}");
    // Checked, naming the key.
    let err = |set: &str| {
        let o = Overrides { sets: vec!["env=point-reach".into(), set.into()], ..Default::default() };
        RunConfig::resolve(&o).unwrap_err().to_string()
    };
    let e = err("env.point-reach.speed=-1");
    assert!(e.contains("`env.point-reach.speed`") && e.contains("must be in"), "{e}");
    let e = err("env.point-reach.sped=1");
    assert!(e.contains("`env.point-reach.sped`"), "{e}");
    let e = err("env.point-reach.speed=\"fast\"");
    assert!(e.contains("`env.point-reach.speed`"), "{e}");
    // The configuration reference lists it.
    let md = hacesak_runner::config::keys::reference().unwrap();
    assert!(md.contains("| `env.point-reach.speed` | `0.5` | (0, 5] |"), "{md}");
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
    // Resumes exactly, with its parameter.
    let small = [
        "hac.batch_size=64",
        "hac.min_buffer=32",
        "hac.updates_per_episode=5",
        "train.eval_every=3",
        "env.point-reach.speed=0.6",
    ];
    let (a, b) = (tmp("a"), tmp("b"));
    let mut whole = Trainer::create(config(&[&small[..], &["train.episodes=12"]].concat()), a.clone()).unwrap();
    whole.run(true, &mut |_| {}).unwrap();
    let mut half = Trainer::create(config(&[&small[..], &["train.episodes=6"]].concat()), b.clone()).unwrap();
    half.run(true, &mut |_| {}).unwrap();
    drop(half);
    let mut rest = Trainer::resume(b.clone(), Some(12)).unwrap();
    assert_eq!(rest.config().env.params.get("speed").and_then(toml::Value::as_float), Some(0.6_f32 as f64));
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
        let e = hacesak_envs::register_factory(name, "x", f.clone()).unwrap_err().to_string();
        assert!(e.contains(why), "{name:?}: {e}");
    }
    // A declaration whose parameters lack a row is refused.
    let mut d = example::declaration();
    d.name = "point-reach-2".into();
    d.params.as_mut().unwrap().rows.clear();
    let e = hacesak_envs::register(d).unwrap_err().to_string();
    assert!(e.contains("`speed` has no row"), "{e}");
    let e = RunConfig::resolve(&Overrides { sets: vec!["env=no-such-task".into()], ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("point-reach"), "the registered task is listed among the known ones: {e}");
    // A declaration whose presets name a key the schema does not have is an error when a run of it is
    // resolved, naming the task and the key (never a panic).
    let mut d = example::declaration();
    d.name = "point-reach-bad-preset".into();
    d.presets = |_, _, _| vec![("hac.no_such_key", toml::Value::Integer(1))];
    hacesak_envs::register(d).unwrap();
    let o = Overrides { sets: vec!["env=point-reach-bad-preset".into()], ..Default::default() };
    let e = RunConfig::resolve(&o).unwrap_err().to_string();
    assert!(e.contains("point-reach-bad-preset") && e.contains("hac.no_such_key"), "{e}");
}

/// [`example::PointReach`] whose environments fail once, at the `after`-th step counted over the task instance
/// (`None`: never), if `armed` then (shared by every instance the factory makes, and cleared when the fault
/// fires, so a resumed run does not fail again): the
/// failing environment ends its episode at once and the task reports the error ([`Task::take_failure`]), as a
/// Python task's environment does with its exception.
struct Failing {
    inner: example::PointReach,
    after: Option<usize>,
    armed: Arc<std::sync::atomic::AtomicBool>,
    steps: Arc<std::sync::atomic::AtomicUsize>,
    failure: Arc<std::sync::Mutex<Option<String>>>,
}

struct FailingEnv {
    inner: Box<dyn hacesak_env::Env>,
    after: Option<usize>,
    armed: Arc<std::sync::atomic::AtomicBool>,
    steps: Arc<std::sync::atomic::AtomicUsize>,
    failure: Arc<std::sync::Mutex<Option<String>>>,
    ended: bool,
}

impl Task for Failing {
    fn spec(&self) -> &hacesak_env::TaskSpec {
        self.inner.spec()
    }
    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        self.inner.project_end(state, out);
    }
    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        self.inner.project_sub(state, out);
    }
    fn new_env(&self) -> Box<dyn hacesak_env::Env> {
        Box::new(FailingEnv {
            inner: self.inner.new_env(),
            after: self.after,
            armed: self.armed.clone(),
            steps: self.steps.clone(),
            failure: self.failure.clone(),
            ended: false,
        })
    }
    fn take_failure(&self) -> Option<hacesak_env::TaskFailure> {
        self.failure.lock().unwrap().take().map(Into::into)
    }
}

impl hacesak_env::Env for FailingEnv {
    fn reset(&mut self, rng: &mut hacesak_env::Rng, train: bool, state: &mut [f32], goal: &mut [f32]) {
        self.ended = false;
        self.inner.reset(rng, train, state, goal);
    }
    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        let k = self.steps.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        if Some(k) == self.after && self.armed.swap(false, std::sync::atomic::Ordering::SeqCst) {
            *self.failure.lock().unwrap() = Some(format!("the point fell off the plane at step {k}"));
            self.ended = true;
        }
        self.inner.step(action, state);
    }
    fn terminated(&self) -> bool {
        self.ended
    }
}

#[test]
fn an_environment_that_fails_stops_its_run_at_the_episodes_end_with_a_checkpoint_and_no_other_run_sees_it() {
    register();
    let failing = |after: Option<usize>, armed: bool| {
        let armed = Arc::new(std::sync::atomic::AtomicBool::new(armed));
        let handle = armed.clone();
        let factory: hacesak_envs::TaskFactory = Arc::new(move || {
            Ok(Arc::new(Failing {
                inner: example::PointReach::new(),
                after,
                armed: armed.clone(),
                steps: Default::default(),
                failure: Default::default(),
            }) as Arc<dyn Task>)
        });
        (factory, handle)
    };
    let (fails, _) = failing(Some(500), true);
    let (healthy, _) = failing(None, false);
    let (later, arm) = failing(Some(1), false);
    hacesak_envs::register_factory("point-reach-fails", "fails at its 500th step", fails).unwrap();
    hacesak_envs::register_factory("point-reach-healthy", "never fails", healthy).unwrap();
    hacesak_envs::register_factory("point-reach-fails-later", "fails at its first step once armed", later).unwrap();
    let cfg = |env: &str| {
        let sets = [
            format!("env={env}"),
            "train.episodes=30".into(),
            "train.eval_every=10".into(),
            "train.checkpoint_every=100".into(),
            "hac.updates_per_episode=5".into(),
        ];
        RunConfig::resolve(&Overrides { sets: sets.to_vec(), ..Default::default() }).unwrap()
    };
    let (bad_dir, good_dir) = (tmp("fails"), tmp("healthy"));
    // Two trainers in one process, at once: the healthy one goes on while the other's environment has failed,
    // and neither takes the other's error.
    let mut bad = Trainer::create(cfg("point-reach-fails"), bad_dir.clone()).unwrap();
    let mut good = Trainer::create(cfg("point-reach-healthy"), good_dir.clone()).unwrap();
    let (e, g) = std::thread::scope(|s| {
        let g = s.spawn(|| good.run(true, &mut |_| {}));
        (bad.run(true, &mut |_| {}).unwrap_err(), g.join().unwrap())
    });
    assert!(g.unwrap().finished);
    let msg = e.to_string();
    let hacesak_runner::RunError::TaskFailed { done, total, .. } = &e else { panic!("{e:?}") };
    assert!(0 < *done && *done < *total, "{msg}");
    assert!(msg.contains("point-reach-fails") && msg.contains("fell off the plane at step 500"), "{msg}");
    // The source is the task's own error, for callers that raise it again (the Python package).
    assert!(std::error::Error::source(&e).is_some_and(|s| s.to_string().contains("step 500")), "{msg}");
    drop(bad);
    // Stopped with a checkpoint at that episode's end: it resumes from there (the fault fired once) and finishes.
    let mut again = Trainer::resume(bad_dir.clone(), None).unwrap();
    assert_eq!(again.summary(false).train_episodes, *done);
    assert!(again.run(true, &mut |_| {}).unwrap().finished);
    // Evaluating a saved run whose environment fails gives the error, not a result counting that episode.
    let eval_dir = tmp("fails-in-eval");
    let mut t = Trainer::create(cfg("point-reach-fails-later"), eval_dir.clone()).unwrap();
    assert!(t.run(true, &mut |_| {}).unwrap().finished);
    drop(t);
    assert!(hacesak_runner::eval_run(&eval_dir, 4).is_ok());
    arm.store(true, std::sync::atomic::Ordering::SeqCst);
    let e = hacesak_runner::eval_run(&eval_dir, 4).unwrap_err();
    assert!(matches!(e, hacesak_runner::RunError::TaskFailed { done: 30, total: 30, .. }), "{e}");
    assert!(e.to_string().contains("fell off the plane at step 1"), "{e}");
    for d in [bad_dir, good_dir, eval_dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}
