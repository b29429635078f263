//! Checkpoints of builds up to commit 302c573, whose DDPG networks were burn modules: their weights load
//! (evaluation works), but training does not resume, and a refused resume changes nothing.

use burn::module::Module;
use burn::prelude::*;

use hacesak_hac::nets::Mlp;
use hacesak_runner::checkpoint;
use hacesak_runner::config::Overrides;
use hacesak_runner::files::write_atomic;
use hacesak_runner::{RunConfig, Trainer, eval_run};

#[test]
fn burn_checkpoints_evaluate_but_do_not_resume() {
    let sets = ["env=point-four-rooms", "seed=4", "train.episodes=4", "train.eval_episodes=2", "train.eval_envs=2"];
    let o = Overrides { sets: sets.iter().map(|s| s.to_string()).collect(), ..Default::default() };
    let dir = std::env::temp_dir().join(format!("hacesak-legacy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut t = Trainer::create(RunConfig::resolve(&o).unwrap(), dir.clone()).unwrap();
    t.checkpoint().unwrap();

    // Rewrite every level's actor and critic sections as the burn networks of an older build would have.
    let path = dir.join("checkpoint.bin");
    let (header, mut sections) = checkpoint::read(&path, u64::MAX).unwrap();
    let levels = t.agent_mut().levels.len();
    let per = sections.len() / levels;
    let mut rng = hacesak_env::make_rng(11, 0, 0);
    let mut burn_weights = Vec::new();
    for (i, level) in t.agent_mut().levels.iter().enumerate() {
        let sp = level.nets.spec().clone();
        let dev = Device::flex();
        let actor = Mlp::new(sp.state + sp.goal, &sp.hidden, sp.action, &mut rng, &dev);
        let critic = Mlp::new(sp.state + sp.goal + sp.action, &sp.hidden, 1, &mut rng, &dev);
        let mut w = actor.parameters();
        w.extend(critic.parameters());
        burn_weights.push(w);
        sections[per * i] = actor.into_record().into_bytes().unwrap().to_vec();
        sections[per * i + 1] = critic.into_record().into_bytes().unwrap().to_vec();
    }
    write_atomic(&path, &checkpoint::encode(header, &sections)).unwrap();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let ckpt = std::fs::read(&path).unwrap();

    // The weights load as they were written (the writer first lets go of the folder: one writer at a time).
    drop(t);
    let mut old = Trainer::resume(dir.clone(), None).unwrap();
    for (level, w) in old.agent_mut().levels.iter().zip(&burn_weights) {
        assert_eq!(&level.nets.weights(), w);
    }
    // Training does not resume, with or without a new budget, and nothing in the folder changes.
    let e = old.run(true, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("older build") && e.contains("302c573"), "{e}");
    drop(old);
    let e = Trainer::resume(dir.clone(), Some(10)).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("cannot resume exactly"), "{e}");
    assert_eq!(std::fs::read_to_string(dir.join("config.toml")).unwrap(), config);
    assert_eq!(std::fs::read(&path).unwrap(), ckpt);
    // Evaluation works.
    let (_, r) = eval_run(&dir, 2).unwrap();
    assert!((0.0..=1.0).contains(&r.success_hac));
    let _ = std::fs::remove_dir_all(&dir);
}
