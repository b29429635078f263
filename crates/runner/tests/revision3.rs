//! Revision 3's surprise explorer (`docs/reference/algorithm.md` §4.1) in whole runs: with Lewis frozen at his initial
//! output (Clark still training), HAC-E-SAK is HAC-E-SNN bit for bit; revision 3 leaves the other variants
//! exactly as revision 2 ran them; Clark's held-out error falls on each cheap task in a short run.

use hacesak_runner::config::Overrides;
use hacesak_runner::metrics::SURPRISE_COLUMNS;
use hacesak_runner::{RunConfig, Trainer};

fn cfg(sets: &[&str]) -> RunConfig {
    let mut all = vec![
        "seed=4".to_string(),
        "train.eval_every=10".into(),
        "train.eval_episodes=10".into(),
        "train.eval_envs=10".into(),
        "train.checkpoint_every=0".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    RunConfig::resolve(&Overrides { sets: all, ..Default::default() }).unwrap()
}

/// Trains in a folder of its own and returns `metrics.csv`'s header and rows.
fn run(name: &str, sets: &[&str]) -> (Vec<String>, Vec<Vec<String>>) {
    let dir = std::env::temp_dir().join(format!("hacesak-rev3-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Trainer::create(cfg(sets), dir.clone()).unwrap();
    t.run(true, &mut |_| {}).unwrap();
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

/// The columns but `wall_s` and the surprise explorer's own.
fn comparable(header: &[String], rows: &[Vec<String>]) -> Vec<Vec<(String, String)>> {
    let own = |c: &str| {
        c == "wall_s" || SURPRISE_COLUMNS.iter().any(|s| c.strip_prefix(s).is_some_and(|r| r.starts_with('_')))
    };
    rows.iter()
        .map(|r| header.iter().zip(r).filter(|(h, _)| !own(h)).map(|(h, v)| (h.clone(), v.clone())).collect())
        .collect()
}

fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i].parse().unwrap()).collect()
}

/// `hac.surprise.freeze_lewis = true`: Clark trains (his columns move), Lewis keeps `m = 1` and no shift, and the
/// run is HAC-E-SNN's of the same seed in every other column, bit for bit: the explorer's training draws and
/// held-out routing come from streams of its own, its only draw on the environment's stream is the Gaussian `ε`.
#[test]
fn with_lewis_frozen_hac_e_sak_is_hac_e_snn() {
    for (env, episodes) in [("point-four-rooms", "20"), ("pendulum", "10")] {
        let common = [format!("env={env}"), format!("train.episodes={episodes}")];
        let common: Vec<&str> = common.iter().map(String::as_str).collect();
        let (hs, snn) = run(&format!("snn-{env}"), &[&common[..], &["variant=hac-e-snn"]].concat());
        let frozen = ["variant=hac-e-sak", "hac.surprise.freeze_lewis=true", "hac.surprise.shape=scale-shift"];
        let (hk, sak) = run(&format!("sak-{env}"), &[&common[..], &frozen].concat());
        assert_eq!(hs, hk);
        assert_eq!(comparable(&hs, &snn), comparable(&hk, &sak), "{env}: HAC-E-SAK with Lewis frozen vs HAC-E-SNN");
        // Updates ran (the comparison is of learning runs), and Clark learned while Lewis stayed put.
        assert!(column(&hs, &snn, "critic_loss_0").iter().any(|&c| c > 0.0), "{env}: no updates");
        let clark = column(&hk, &sak, "clark_held_out_0");
        assert!(clark.iter().any(|v| v.is_finite() && *v > 0.0), "{env}: Clark's held-out error {clark:?}");
        let ratio: Vec<f64> = column(&hk, &sak, "disagreement_ratio_0").into_iter().filter(|v| v.is_finite()).collect();
        assert!(
            !ratio.is_empty() && ratio.iter().all(|r| (r - 1.0).abs() < 1e-3),
            "{env}: frozen Lewis's ratio {ratio:?}"
        );
        // Without the switch, Lewis learns and the runs part.
        let (hl, live) = run(&format!("sak-live-{env}"), &[&common[..], &["variant=hac-e-sak"]].concat());
        assert_ne!(comparable(&hs, &snn), comparable(&hl, &live), "{env}: a learning Lewis changes the run");
    }
}

/// Revision 3 changes only the surprise explorer: a variant without one runs exactly as under revision 2.
#[test]
fn revision_3_repeats_revision_2_where_the_explorer_is_not_surprise() {
    for variant in ["hac-2l", "hac-e-son"] {
        let common = ["env=point-four-rooms", "train.episodes=20"];
        let v = format!("variant={variant}");
        let (h2, r2) =
            run(&format!("r2-{variant}"), &[&common[..], &[v.as_str(), "hac.exploration_revision=2"]].concat());
        let (h3, r3) =
            run(&format!("r3-{variant}"), &[&common[..], &[v.as_str(), "hac.exploration_revision=3"]].concat());
        assert_eq!((comparable(&h2, &r2), h2), (comparable(&h3, &r3), h3), "{variant}");
    }
}

/// Clark's ensemble learns each cheap task's dynamics in a short run: its error on held-out executed rows falls
/// from the first measurement to the last.
#[test]
#[ignore = "slow tier: a learning bar for Clark, 60 episodes of hac-e-sak on the two cheap tasks, about 40 s on one core"]
fn clarks_held_out_error_falls_on_each_cheap_task() {
    for (env, episodes) in [("point-four-rooms", "40"), ("pendulum", "20")] {
        let (h, rows) = run(
            &format!("clark-{env}"),
            &[&format!("env={env}"), "variant=hac-e-sak", &format!("train.episodes={episodes}")],
        );
        let e: Vec<f64> = column(&h, &rows, "clark_held_out_0").into_iter().filter(|v| v.is_finite()).collect();
        eprintln!("{env}: Clark's held-out error, level 0, at each evaluation: {e:?}");
        assert!(e.len() >= 2 && e[e.len() - 1] < 0.5 * e[0], "{env}: {e:?}");
    }
}
