//! Learning tests: small agents trained with fixed seeds on the cheap native tasks must reach a success bar.
//!
//! Tiers (README, "Tests"): the learning bars take minutes each (300 or 350 episodes) and are in the slow tier,
//! `#[ignore = "slow tier: …"]`, run by `scripts/ci/test-slow.sh` and CI. A bar known to fail today is
//! `#[ignore = "known failing: …"]` with its measured value, and its name starts with `known_failing_`, which the
//! slow tier skips (`--skip known_failing_`); `cargo test --release -- --ignored known_failing_` runs it. The
//! default tier keeps one short learning-signal test (`learning_signal_*`).

use hacesak_runner::config::Overrides;
use hacesak_runner::{RunConfig, Trainer};

fn train(sets: &[&str]) -> Vec<(usize, f64)> {
    let o = Overrides { sets: sets.iter().map(|s| s.to_string()).collect(), ..Default::default() };
    let cfg = RunConfig::resolve(&o).unwrap();
    // A folder per run, also for two runs of one task and variant at once (`--include-ignored`).
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir =
        std::env::temp_dir().join(format!("hacesak-learn-{}-{}-{}-{n}", std::process::id(), cfg.env, cfg.variant));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Trainer::create(cfg, dir.clone()).unwrap();
    t.run(true, &mut |_| {}).unwrap();
    let curve = t.rows().iter().map(|r| (r.train_episodes, r.eval.success_hac)).collect();
    let _ = std::fs::remove_dir_all(&dir);
    curve
}

/// Each variant on point-four-rooms with the task's default budget (300 episodes, one environment), seed 0,
/// under the default revision of the exploration rule (3): the best greedy evaluation reaches `bar` and the last
/// one has not collapsed below 0.6. For the variants whose explorer is not surprise these runs are exactly seed
/// 0 of `experiments/revision2/variants.toml` (revision 3 repeats them bit for bit).
fn learns_point_four_rooms(variant: &str, bar: f64) {
    let curve = train(&["env=point-four-rooms", &format!("variant={variant}"), "seed=0"]);
    eprintln!("point-four-rooms {variant} seed 0: {curve:?}");
    let best = curve.iter().map(|c| c.1).fold(0.0, f64::max);
    assert_eq!(curve[0].1, 0.0, "the untrained policy does not succeed");
    assert!(best >= bar, "{variant}: greedy success never reached {bar}: {curve:?}");
    let last = curve.last().unwrap().1;
    assert!(last >= 0.6, "{variant}: success collapsed by the end: {curve:?}");
}

#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_2l_learns_point_four_rooms() {
    learns_point_four_rooms("hac-2l", 0.8);
}

#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_3l_learns_point_four_rooms() {
    learns_point_four_rooms("hac-3l", 0.8);
}

/// Ignored under revisions 2 and 3 (which explore identically here): seed 0 stalls, best greedy success 0.23 in
/// 300 episodes, while seeds 1–4 of the protocol reach 0.89–0.97 (docs/results/synchronized.md, "Exploration
/// revision 2"). The bar is not lowered to pass and another seed is not picked; run it with `cargo test --release
/// -p hacesak-runner --test learning -- --ignored known_failing_` (the slow tier skips it).
#[test]
#[ignore = "known failing: revisions 2 and 3: seed 0 stalls at 0.23 (seeds 1-4: 0.89-0.97); docs/results/synchronized.md"]
fn known_failing_hac_e_snn_learns_point_four_rooms() {
    learns_point_four_rooms("hac-e-snn", 0.8);
}

/// HAC-E-SON's bar is lower: of the variants it spreads most across seeds. Measured over seeds 0–4 before this
/// bar was set, its best greedy success ranged 0.78–0.98 with the burn networks and 0.67–0.96 with the native
/// ones (seed 0: 0.86 and 0.67), so one seed at 0.8 is a coin toss; 0.6 still separates it from the untrained
/// 0.0 (docs/results/speed.md, "Native DDPG networks"). Under revision 2 (the default) seed 0 reaches 0.88.
#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_e_son_learns_point_four_rooms() {
    learns_point_four_rooms("hac-e-son", 0.6);
}

/// Under revision 3 (the default, shape `scale`) seed 0 reaches 0.83 (last evaluation 0.81), measured before
/// this test was turned on again. Under revision 2 (Lewis proposing the action itself) it reached 0.32 and the
/// test was ignored (docs/results/synchronized.md, "Exploration revision 2").
#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_e_sak_learns_point_four_rooms() {
    learns_point_four_rooms("hac-e-sak", 0.8);
}

#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_e_on_learns_point_four_rooms() {
    learns_point_four_rooms("hac-e-on", 0.8);
}

/// Under revision 3 (the default, shape `scale`) seed 0 reaches 0.89 (last evaluation 0.89), measured before
/// this test was turned on again; under revision 2 it reached 0.35 and the test was ignored.
#[test]
#[ignore = "slow tier: 300 episodes of point-four-rooms, about 3 minutes on one core"]
fn hac_e_ak_learns_point_four_rooms() {
    learns_point_four_rooms("hac-e-ak", 0.8);
}

/// 2-level HAC on pendulum, a shorter run than the default 400 episodes with a lower bar: an untrained or
/// broken learner stays at 0 (the first 300 episodes of seed 0 all evaluate at 0.0).
#[test]
#[ignore = "slow tier: 350 episodes of pendulum, about 4 minutes on one core"]
fn hac_2l_learns_pendulum_short_run() {
    let curve = train(&["env=pendulum", "variant=hac-2l", "seed=0", "train.episodes=350"]);
    eprintln!("pendulum hac-2l seed 0: {curve:?}");
    let best = curve.iter().map(|c| c.1).fold(0.0, f64::max);
    assert!(best >= 0.5, "greedy success never reached 0.5 in 350 episodes: {curve:?}");
}

/// The default tier's learning signal, in about a minute on one core: 2-level HAC on point-four-rooms, seed 0,
/// the first 100 of the task's 300 episodes (evaluations every 25). Bar: the untrained policy's greedy success
/// is 0.00 and the best evaluation reaches 0.4. Measured before the bar was set, seed 0: 0.00, 0.08, 0.07, 0.38,
/// 0.68 at episodes 0, 25, 50, 75, 100 (best 0.68, 0.28 above the bar; the 0.07–0.08 before the climb is well
/// below it). Seeds 1–3, not tested, reach 0.69, 0.83 and 0.58 at 100 episodes.
#[test]
fn learning_signal_hac_2l_point_four_rooms_100_episodes() {
    let curve = train(&["env=point-four-rooms", "variant=hac-2l", "seed=0", "train.episodes=100"]);
    eprintln!("point-four-rooms hac-2l seed 0, 100 episodes: {curve:?}");
    assert_eq!(curve.iter().map(|c| c.0).collect::<Vec<_>>(), [0, 25, 50, 75, 100], "evaluations every 25");
    assert_eq!(curve[0].1, 0.0, "the untrained policy does not succeed");
    let best = curve.iter().map(|c| c.1).fold(0.0, f64::max);
    assert!(best >= 0.4, "greedy success never reached 0.4 in 100 episodes (measured 0.68): {curve:?}");
}
