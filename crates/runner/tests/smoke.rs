//! Short training runs on each MuJoCo task and the two traffic tasks: the whole path (stepping in a batch, hindsight, updates,
//! evaluation, checkpoint, resume) runs, stays finite and is deterministic. Learning itself is measured with
//! the full budgets in docs/results/README.md, not here.

use hacesak_runner::config::Overrides;
use hacesak_runner::{RunConfig, Trainer};

fn cfg(env: &str, variant: &str, episodes: usize) -> RunConfig {
    let sets = [
        format!("env={env}"),
        format!("variant={variant}"),
        "seed=3".into(),
        format!("train.episodes={episodes}"),
        "train.envs=2".into(),
        "train.threads=2".into(),
        "train.eval_every=2".into(),
        "train.eval_episodes=2".into(),
        "train.eval_envs=2".into(),
        "train.checkpoint_every=2".into(),
        "hac.pretrain_episodes=0".into(),
        "hac.updates_per_episode=5".into(),
        "hac.batch_size=64".into(),
        "hac.min_buffer=64".into(),
    ];
    RunConfig::resolve(&Overrides { sets: sets.to_vec(), ..Default::default() }).unwrap()
}

fn smoke(env: &str, variant: &str) {
    let dir = std::env::temp_dir().join(format!("hacesak-mj-smoke-{}-{env}-{variant}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Trainer::create(cfg(env, variant, 4), dir.clone()).unwrap();
    t.run(true, &mut |_| {}).unwrap();
    let rows = t.rows().to_vec();
    assert_eq!(rows.iter().map(|r| r.train_episodes).collect::<Vec<_>>(), vec![0, 2, 4], "{env}");
    let last = rows.last().unwrap();
    assert!(last.env_steps >= 4, "{env}: {} steps", last.env_steps);
    assert!(last.eval.mean_steps >= 1.0 && last.eval.mean_return.is_finite(), "{env}: {:?}", last.eval);
    assert!((0.0..=1.0).contains(&last.eval.success_task) && last.eval.task_return.is_finite(), "{:?}", last.eval);
    let traffic = env == "ring" || env == "highway";
    assert_eq!(last.eval.task_measure.is_finite(), traffic, "{env}: the task's measure {}", last.eval.task_measure);
    let updated = rows.iter().any(|r| r.levels.iter().all(|l| l.critic_loss > 0.0 && l.buffer > 0));
    assert!(updated, "{env}: some level was never updated: {:?}", rows.iter().map(|r| &r.levels).collect::<Vec<_>>());
    for l in &last.levels {
        assert!(l.critic_loss.is_finite() && l.mean_q.is_finite(), "{env}: {l:?}");
    }
    // The same seed gives the same metrics, whatever the wall clock.
    let dir2 = dir.with_extension("again");
    let _ = std::fs::remove_dir_all(&dir2);
    let mut t2 = Trainer::create(cfg(env, variant, 4), dir2.clone()).unwrap();
    t2.run(true, &mut |_| {}).unwrap();
    let key = |rows: &[hacesak_runner::MetricsRow]| {
        rows.iter()
            .map(|r| (r.train_episodes, r.env_steps, r.eval.success_hac, r.eval.mean_return, r.levels[0].critic_loss))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&rows), key(t2.rows()), "{env}: not deterministic");
    // A checkpoint resumes and finishes two more episodes (once the first writer has let go of the folder).
    drop(t);
    let mut r = Trainer::resume(dir.clone(), Some(6)).unwrap_or_else(|e| panic!("{env}: resume: {e}"));
    r.run(true, &mut |_| {}).unwrap();
    assert_eq!(r.rows().last().unwrap().train_episodes, 6);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

#[test]
fn ur5_reacher_trains_three_levels() {
    smoke("ur5-reacher", "hac-3l");
}

#[test]
fn ant_reacher_trains_two_levels() {
    smoke("ant-reacher", "hac-2l");
}

#[test]
fn ant_four_rooms_trains_with_surprise() {
    smoke("ant-four-rooms", "hac-e-sak");
}

#[test]
fn ring_trains_two_levels() {
    smoke("ring", "hac-2l");
}

#[test]
fn highway_trains_with_surprise() {
    smoke("highway", "hac-e-sak");
}
