//! Every configuration key takes effect. For each leaf key of the schema (the defaults, the ring's and the
//! highway's), a changed value is set and the run is built; the component that uses the key must then hold
//! the new value: the built agent (its levels, networks, buffers, surprise explorer), the coordinator (its
//! per-level horizon, spaces and exploration constants), the environments (a traffic road's own copy of its
//! parameters, a MuJoCo model's physics) or the training schedule the run loop reads. A key of the schema
//! without a probe here fails the test, so a new key cannot be silently ignored either.
//! (`hac.levels = 3` was accepted and trained 2 levels before this test existed.)
#![allow(clippy::too_many_lines)]

use std::path::PathBuf;

use hacesak_runner::{Overrides, RunConfig, Trainer};
use hacesak_traffic::highway_task::HighwayEnv;
use hacesak_traffic::task::RingEnv;
use toml::Value;

fn resolve(sets: &[String]) -> RunConfig {
    let o = Overrides { sets: sets.to_vec(), ..Default::default() };
    RunConfig::resolve(&o).unwrap_or_else(|e| panic!("{sets:?}: {e}"))
}

fn build(sets: &[String]) -> Trainer {
    Trainer::detached(resolve(sets)).unwrap_or_else(|e| panic!("{sets:?}: {e}"))
}

/// The dotted leaf keys under `v`.
fn leaves(v: &Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                leaves(v, &key, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

fn lookup<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

fn value<T: serde::Serialize>(x: T) -> Value {
    Value::try_from(x).expect("serializable")
}

/// The value a built component uses for `key`, read from that component (`None`: no probe for this key).
fn probe(t: &Trainer, key: &str) -> Option<Value> {
    let spec = t.coordinator().spec();
    let agent_levels = &t.agent().levels;
    let l0 = &spec.levels[0];
    let top = spec.levels.last().expect("a level");
    let nets = agent_levels[0].nets.spec();
    let cfg = t.config();
    let int = |x: usize| Value::Integer(x as i64);
    Some(match key {
        "env" | "env.name" => Value::String(t.task().spec().name.clone()),
        "levels" | "hac.levels" => {
            assert_eq!(agent_levels.len(), spec.levels.len(), "agent and coordinator disagree on the levels");
            int(agent_levels.len())
        }
        "train.envs" => int(t.coordinator().len()),
        "train.threads" => int(t.batch().threads()),
        "train.checkpoint_every" => int(t.next_checkpoint()),
        // Read by the run loop and by `evaluate` from the trainer's configuration.
        "train.episodes" => int(cfg.train.episodes),
        "train.parallel_levels" => Value::Boolean(cfg.train.parallel_levels),
        "train.overlap_updates" => Value::Boolean(cfg.train.overlap_updates),
        "train.eval_every" => int(cfg.train.eval_every),
        "train.eval_episodes" => int(cfg.train.eval_episodes),
        "train.eval_envs" => int(cfg.train.eval_envs),
        "hac.updates_per_episode" => int(cfg.hac.updates_per_episode),
        "hac.pretrain_episodes" => int(cfg.hac.pretrain_episodes),
        // Read by the agent's update from the agent's own configuration.
        "hac.batch_size" => int(t.agent().config().batch_size),
        "hac.min_buffer" => int(t.agent().config().min_buffer),
        "hac.horizon" => int(l0.horizon),
        "hac.horizons" => Value::Array(spec.levels.iter().map(|l| int(l.horizon)).collect()),
        "hac.subgoal_test" => Value::Float(top.explore.lambda),
        "hac.random_action" => Value::Float(l0.explore.rho),
        "hac.atomic_noise" => Value::Float(f64::from(l0.space.sigma)),
        "hac.subgoal_noise" => Value::Float(f64::from(top.space.sigma)),
        "hac.her_goals" => int(spec.her_goals),
        "hac.gamma" => Value::Float(f64::from(nets.gamma)),
        "hac.hidden" => value(&nets.hidden),
        "hac.lr_actor" => Value::Float(nets.lr_actor),
        "hac.lr_critic" => Value::Float(nets.lr_critic),
        "hac.action_l2" => Value::Float(f64::from(nets.action_l2)),
        "hac.sync" => Value::Boolean(l0.explore.sync),
        "hac.explorer" => value(l0.explore.kind),
        "hac.perturb_prob" => Value::Array(spec.levels.iter().map(|l| Value::Float(l.explore.gamma)).collect()),
        "hac.ou_theta" => Value::Float(f64::from(l0.explore.ou_theta)),
        "hac.sync_fallback" => {
            assert!(!l0.explore.greedy_fallback, "level 0 never takes the greedy fallback");
            Value::String(if top.explore.greedy_fallback { "greedy" } else { "random" }.into())
        }
        "hac.exploration_revision" => Value::Integer(i64::from(l0.explore.revision)),
        "hac.episodes_to_store" => {
            // The top level's capacity is T_att · E with T_att = (1 + G) H + ⌊H/3⌋ [HAC §1.7].
            let (h, g) = (top.horizon, spec.her_goals);
            int(agent_levels.last()?.buffer.capacity() / ((1 + g) * h + h / 3))
        }
        k if k.starts_with("hac.surprise.") && agent_levels[0].shaped.is_some() => {
            let x = agent_levels[0].shaped.as_ref()?;
            let xs = x.spec();
            match &k["hac.surprise.".len()..] {
                "hidden" => value(&xs.hidden),
                "lr" => Value::Float(xs.lr),
                "batch_size" => int(xs.batch_size),
                "steps_per_update" => int(agent_levels[0].shaped_steps),
                "ensemble" => int(x.clark_weights().len()),
                "held_out_fraction" => Value::Float(xs.held_out_fraction),
                "shape" => value(xs.shape),
                "shift" => Value::Float(f64::from(xs.shift)),
                "freeze_lewis" => Value::Boolean(xs.freeze_lewis),
                _ => return None,
            }
        }
        k if k.starts_with("hac.surprise.") => {
            let sp = agent_levels[0].surprise.as_ref()?;
            match &k["hac.surprise.".len()..] {
                "hidden" => value(&sp.nets.spec().hidden),
                "lr" => Value::Float(sp.nets.spec().lr),
                "batch_size" => int(sp.batch_size),
                "steps_per_update" => int(sp.steps_per_update),
                "held_out_every" => int(sp.every as usize),
                "clark_on" => value(sp.nets.spec().clark_on),
                "output" => value(sp.nets.spec().output),
                _ => return None,
            }
        }
        k if k.starts_with("env.ring.") => {
            // The road's parameters as the simulator holds them, and the task's as its environment does.
            let env = t.batch().env(0).as_any()?.downcast_ref::<RingEnv>()?;
            let mut p = env.params().clone();
            p.ring = env.rings().params().clone();
            lookup(&value(&p), &k["env.ring.".len()..])?.clone()
        }
        k if k.starts_with("env.highway.") => {
            let env = t.batch().env(0).as_any()?.downcast_ref::<HighwayEnv>()?;
            let mut p = env.params().clone();
            p.highway = env.roads().params().clone();
            lookup(&value(&p), &k["env.highway.".len()..])?.clone()
        }
        _ => return None,
    })
}

/// A different valid value for `key`, whose default is `v`, and the settings it needs beside it.
fn changed(key: &str, v: &Value) -> (Value, Vec<String>) {
    let ctx = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let special = match key {
        "env" | "env.name" => Some((Value::String("pendulum".into()), vec![])),
        "variant" => Some((Value::String("hac-e-son".into()), vec![])),
        "levels" => Some((Value::Integer(3), vec![])),
        "hac.levels" => Some((Value::Integer(3), ctx(&["levels=3"]))),
        "train.threads" => Some((Value::Integer(3), ctx(&["env=ring", "train.envs=4"]))),
        "hac.explorer" => Some((Value::String("ou".into()), vec![])),
        // Under revision 2 (named, since revision 1 has only `greedy` and `perturbation`).
        "hac.sync_fallback" => Some((Value::String("greedy".into()), ctx(&["hac.exploration_revision=2"]))),
        "hac.exploration_revision" => Some((Value::Integer(1), vec![])),
        "hac.hidden" => Some((value(vec![32, 48]), vec![])),
        // One per level of the default 2 (empty by default: `H` at every level).
        "hac.horizons" => Some((value(vec![7, 9]), vec![])),
        "hac.perturb_prob" => Some((value(vec![0.25, 0.75]), vec![])),
        "hac.surprise.hidden" => Some((value(vec![16, 8]), vec![])),
        "hac.surprise.clark_on" => Some((Value::String("executed".into()), ctx(&["hac.exploration_revision=2"]))),
        "hac.surprise.shape" => Some((Value::String("scale-shift".into()), vec![])),
        "hac.surprise.output" => Some((Value::String("perturbation".into()), ctx(&["hac.exploration_revision=2"]))),
        "env.ring.noise_scaling" | "env.highway.noise_scaling" => Some((Value::String("per-step".into()), vec![])),
        "env.highway.length" => Some((Value::Float(3000.0), vec![])),
        "env.ring.reward" => Some((Value::String("target-velocity".into()), vec![])),
        "env.ring.end_goal" => Some((Value::String("window-mean".into()), vec![])),
        "env.highway.end_goal" => Some((Value::String("mean".into()), vec![])),
        "env.ring.subgoal" => Some((Value::String("speed-gap".into()), vec![])),
        "env.ring.formulation" => Some((Value::Integer(1), vec![])),
        "env.highway.av_action" => Some((Value::String("idm-residual".into()), vec![])),
        "env.highway.subgoal" => Some((Value::String("mean-speed".into()), vec![])),
        _ => None,
    };
    if let Some(s) = special {
        return s;
    }
    let new = match v {
        Value::Integer(i) => Value::Integer(i + 1),
        Value::Float(f) if *f == 0.0 => Value::Float(0.25),
        Value::Float(f) => Value::Float(f * 0.5),
        Value::Boolean(b) => Value::Boolean(!b),
        Value::Array(a) => Value::Array(a.iter().map(|x| changed(key, x).0).collect()),
        other => panic!("{key}: no changed value for {other}"),
    };
    (new, vec![])
}

/// Equal up to `f32` rounding (a setting stored as `f32` comes back as the nearest `f32`).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Float(x), Value::Float(y)) => (x - y).abs() <= 1e-6 * x.abs().max(y.abs()).max(1.0),
        (Value::Integer(x), Value::Float(y)) | (Value::Float(y), Value::Integer(x)) => (*x as f64 - y).abs() < 1e-9,
        (Value::Array(x), Value::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b)),
        _ => a == b,
    }
}

fn toml_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        v => v.to_string(),
    }
}

#[test]
fn every_key_of_the_schema_reaches_the_component_that_uses_it() {
    // Each context adds keys of its own: the traffic roads' parameters, the surprise explorer's.
    // Revision 3's surprise explorer by default, revision 2's with its keys.
    let contexts: [&[&str]; 5] = [
        &[],
        &["env=ring"],
        &["env=highway"],
        &["variant=hac-e-sak"],
        &["variant=hac-e-sak", "hac.exploration_revision=2"],
    ];
    let mut checked = Vec::new();
    for base in contexts {
        let base: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        let cfg = value(resolve(&base));
        let mut keys = Vec::new();
        leaves(&cfg, "", &mut keys);
        for key in keys {
            if checked.contains(&key)
                || (key.starts_with("hac.surprise.") && !base.contains(&"variant=hac-e-sak".to_string()))
            {
                continue;
            }
            // Keys with their own tests below: which variant, which seed, which model.
            if ["variant", "seed", "env.model"].contains(&key.as_str()) {
                continue;
            }
            let default = lookup(&cfg, &key).expect("a leaf").clone();
            let (new, extra) = changed(&key, &default);
            let mut context = base.clone();
            context.extend(extra);
            let mut sets = context.clone();
            sets.push(format!("{key}={}", new));
            let t = build(&sets);
            let seen = probe(&t, &key).unwrap_or_else(|| panic!("no probe for the configuration key `{key}`"));
            assert!(
                same(&seen, &new),
                "`{key}`: set to {}, but the component that uses it has {} (default {})",
                toml_text(&new),
                toml_text(&seen),
                toml_text(&default)
            );
            // The probe must see the change: against the defaults, or, where the defaults already hold the new
            // value (a revision's preset), against the settings the new value needs beside it.
            let differs = [&base, &context].iter().any(|b| !same(&probe(&build(b), &key).expect("probed above"), &new));
            assert!(differs, "`{key}`: the probe cannot tell the change to {}", toml_text(&new));
            checked.push(key);
        }
    }
    assert!(checked.len() > 80, "only {} keys checked: {checked:?}", checked.len());
}

#[test]
fn the_variant_and_the_seed_reach_the_agent() {
    for v in hacesak_runner::variants::VARIANTS {
        let t = build(&[format!("variant={}", v.name)]);
        let spec = t.coordinator().spec();
        assert_eq!(spec.levels.len(), v.levels, "{}", v.name);
        assert!(spec.levels.iter().all(|l| l.explore.sync == v.sync && l.explore.kind == v.explorer), "{}", v.name);
        let l = &t.agent().levels[0];
        let surprise = l.surprise.is_some() || l.shaped.is_some();
        assert_eq!(surprise, v.explorer == hacesak_hac::explore::ExplorerKind::Surprise, "{}", v.name);
    }
    let weights = |seed: u64| build(&[format!("seed={seed}")]).agent().levels[0].nets.weights();
    assert_eq!(weights(4), weights(4));
    assert_ne!(weights(4), weights(5), "the seed draws the initial weights");
}

#[test]
fn a_model_file_changes_the_physics_that_runs() {
    let ant = hacesak_mujoco::ant::Ant::reacher();
    let xml = hacesak_mujoco::Robot::model_xml(&ant);
    let dir = std::env::temp_dir().join(format!("hacesak-keys-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path: PathBuf = dir.join("ant-low-gravity.xml");
    let low = xml.replacen("<option timestep=\"0.02\"", "<option timestep=\"0.02\" gravity=\"0 0 -1\"", 1);
    assert_ne!(low, xml);
    std::fs::write(&path, low).unwrap();
    let drop = |sets: &[String]| {
        let t = build(sets);
        let mut env = t.task().new_env();
        let sd = t.task().spec().state_dim;
        let (mut s, mut g) = (vec![0.0; sd], vec![0.0; t.task().spec().end_goal_dim]);
        env.reset(&mut hacesak_env::make_rng(1, 0, 0), true, &mut s, &mut g);
        for _ in 0..5 {
            env.step(&[0.0; 8], &mut s);
        }
        s
    };
    let shipped = drop(&["env=ant-reacher".into()]);
    let user = drop(&["env=ant-reacher".into(), format!("env.model={}", path.display())]);
    assert_ne!(shipped, user, "the model file's gravity must change how the ant moves");
    let _ = std::fs::remove_dir_all(&dir);
}
