//! The presets, as layers applied in order over the defaults: the task's (for its level count, revision and
//! parameters), the revision's, the variant's; then the user's settings ([`super::resolve`]).

use toml::{Table, Value};

use hacesak_hac::HacConfig;
use hacesak_hac::config::SurpriseConfig;
use hacesak_hac::explore::SyncFallback;
use hacesak_hac::surprise::SurpriseOutput;

use super::{ConfigError, TrainConfig, invalid, resolve::insert_path, resolve::merge};
use crate::variants::Variant;

/// One layer of presets: dotted keys (`hac.horizon`, `train.episodes`) and their values, applied in order.
pub type Layer = Vec<(&'static str, Value)>;

/// The training settings before any preset: 500 episodes, one environment and one thread, an evaluation of
/// 100 greedy episodes on 100 environments and a checkpoint every 50 episodes.
pub fn base_training() -> TrainConfig {
    TrainConfig {
        episodes: 500,
        envs: 1,
        threads: 1,
        parallel_levels: false,
        overlap_updates: false,
        eval_every: 50,
        eval_episodes: 100,
        eval_envs: 100,
        checkpoint_every: 50,
    }
}

fn int(v: usize) -> Value {
    Value::Integer(v as i64)
}

/// Per-task hyperparameters [HAC §1.11] and budgets, for `levels` levels. The MuJoCo tasks take HAC's values
/// for their level count (UR5: the root code's; the Ants: the 2020 values of the Ant code, with its warm-up
/// episodes), a test every 50 (UR5) or 100 (Ant) training episodes as HAC's schedule, and budgets of 600 (UR5)
/// and 1 500 (Ant) training episodes. A level count HAC does not define (4 levels) reuses the 3-level horizon.
/// The Ants' updates start as in the Ant code, once the buffer holds more than 250 (`hac.min_buffer`, read by
/// revisions 2 and 3, [`revision_layer`]); the ring's formulation 2 sets its training values
/// ([`ring_formulation_training`]). A task of the program's own has no preset: HAC's defaults.
pub fn task_layer(env: &str, levels: usize, ring_formulation: u8) -> Layer {
    let noises = |atomic: f64, subgoal: f64, random: f64, her: usize, store: usize| -> Layer {
        vec![
            ("hac.atomic_noise", atomic.into()),
            ("hac.subgoal_noise", subgoal.into()),
            ("hac.random_action", random.into()),
            ("hac.her_goals", int(her)),
            ("hac.episodes_to_store", int(store)),
        ]
    };
    let mut l: Layer = match env {
        "pendulum" => {
            let h = match levels {
                3 => 10,
                4 => 6,
                _ => 32,
            };
            [vec![("hac.horizon", int(h))], noises(0.1, 0.1, 0.2, 3, 200), vec![("train.episodes", int(400))]].concat()
        }
        "point-four-rooms" => {
            let h = match levels {
                3 => 5,
                4 => 4,
                _ => 10,
            };
            let train =
                vec![("train.episodes", int(300)), ("train.eval_every", int(25)), ("train.checkpoint_every", int(25))];
            [vec![("hac.horizon", int(h))], noises(0.2, 0.1, 0.2, 3, 500), train].concat()
        }
        "ur5-reacher" => {
            let h = match levels {
                1 => 600,
                2 => 25,
                _ => 10,
            };
            [vec![("hac.horizon", int(h))], noises(0.1, 0.03, 0.2, 3, 500), vec![("train.episodes", int(600))]].concat()
        }
        "ant-reacher" | "ant-four-rooms" => ant_layer(env == "ant-reacher", levels),
        "ring" | "highway" => traffic_layer(levels),
        _ => Vec::new(),
    };
    if env == "ring" && ring_formulation >= 2 {
        l.extend(ring_formulation_layer());
    }
    l
}

fn ant_layer(reacher: bool, levels: usize) -> Layer {
    let h = match (levels, reacher) {
        (1, true) => 500,
        (1, false) => 700,
        (2, true) => 23,
        (2, false) => 27,
        _ => 10,
    };
    let mut l = vec![
        ("hac.horizon", int(h)),
        ("hac.atomic_noise", 0.2.into()),
        ("hac.subgoal_noise", 0.2.into()),
        ("hac.random_action", 0.3.into()),
        ("hac.her_goals", int(2)),
        ("hac.episodes_to_store", int(500)),
        ("hac.pretrain_episodes", int(if reacher { 25 } else { 30 })),
        ("hac.min_buffer", int(250)),
    ];
    l.extend([("train.episodes", int(1500)), ("train.eval_every", int(100)), ("train.checkpoint_every", int(50))]);
    l
}

fn traffic_layer(levels: usize) -> Layer {
    // HAC's top level also has a horizon, so H^levels must cover the 1 000 steps (h-baselines' manager, with a
    // meta period of 10, has none): 32 for 2 levels (6.4 s subgoals), 10 for 3.
    let h = match levels {
        1 => 1000,
        2 => 32,
        _ => 10,
    };
    let mut l = vec![
        ("hac.horizon", int(h)),
        ("hac.atomic_noise", 0.1.into()),
        ("hac.subgoal_noise", 0.1.into()),
        ("hac.random_action", 0.2.into()),
        ("hac.her_goals", int(3)),
        ("hac.episodes_to_store", int(100)),
    ];
    l.extend([
        ("train.episodes", int(500)),
        ("train.eval_every", int(25)),
        ("train.eval_episodes", int(10)),
        ("train.eval_envs", int(10)),
        ("train.checkpoint_every", int(10)),
    ]);
    l
}

/// The training settings that are part of the ring's formulation 2 (`env.ring.formulation`): an action penalty
/// of 1 and learning rates 10⁻⁴ for every actor and critic (`docs/research/traffic-formulation.md`, candidate
/// c9), the same for every method; formulation 1 keeps the task's preset.
fn ring_formulation_layer() -> Layer {
    vec![("hac.action_l2", 1.0.into()), ("hac.lr_actor", 1e-4.into()), ("hac.lr_critic", 1e-4.into())]
}

/// [`ring_formulation_layer`] applied to `h` (formulation 1: nothing).
pub fn ring_formulation_training(formulation: u8, h: &mut HacConfig) {
    if formulation >= 2 {
        h.action_l2 = 1.0;
        h.lr_actor = 1e-4;
        h.lr_critic = 1e-4;
    }
}

/// The exploration settings of a revision of the rule (`docs/reference/algorithm.md` §3–5), over the task's:
/// revisions 2 and 3 take `γ = 1 − ρ` with the task's `ρ` (a synchronized `Free` level explores with
/// probability `1 − ρ`, so that it makes HAC's per-decision choice), the uniform fallback, and updates from the
/// task's start (`task_update_start`, its `hac.min_buffer`) or else once the buffer holds a whole batch (HAC's
/// root code); they differ only in the surprise explorer (revision 3: Clark's ensemble and Lewis shaping the
/// noise, §4.1; revision 2: Lewis proposing actions). Revision 1 has its own values (`γ = 0.5`, the greedy
/// fallback, Lewis's perturbations, updates from more than 256 transitions).
pub fn revision_layer(revision: u8, task_update_start: bool, h: &mut HacConfig) {
    h.exploration_revision = revision;
    h.surprise = SurpriseConfig::revision(revision);
    if revision == 1 {
        h.perturb_prob = vec![0.5];
        h.sync_fallback = SyncFallback::Greedy;
        h.surprise.output = Some(SurpriseOutput::Perturbation);
        h.min_buffer = 256;
    } else {
        h.perturb_prob = vec![1.0 - h.random_action];
        h.sync_fallback = SyncFallback::Random;
        if !task_update_start {
            h.min_buffer = h.batch_size - 1;
        }
    }
}

/// The variant's settings: whether the levels explore synchronized, and their explorer.
pub fn variant_layer(variant: &Variant, h: &mut HacConfig) {
    h.sync = variant.sync;
    h.explorer = variant.explorer;
}

/// Applies a layer to the defaults `h` and `t` (its keys must be in the schema).
fn apply(layer: &Layer, h: &mut HacConfig, t: &mut TrainConfig) -> Result<(), ConfigError> {
    let mut over = Table::new();
    for (k, v) in layer {
        insert_path(&mut over, &k.split('.').map(str::to_string).collect::<Vec<_>>(), v.clone());
    }
    let mut base = Table::new();
    base.insert("hac".into(), Value::try_from(&*h).map_err(|e| invalid("hac", e.to_string()))?);
    base.insert("train".into(), Value::try_from(&*t).map_err(|e| invalid("train", e.to_string()))?);
    merge(&mut base, &over, "")?;
    let take = |k: &str| base.get(k).cloned().unwrap_or(Value::Table(Table::new()));
    *h = super::deserialize(take("hac"), "hac")?;
    *t = super::deserialize(take("train"), "train")?;
    Ok(())
}

/// The task's and the revision's presets for `levels` levels, with the ring's formulation `ring_formulation`
/// (ignored by other tasks), before the variant's.
pub fn layered(env: &str, levels: usize, revision: u8, ring_formulation: u8) -> (HacConfig, TrainConfig) {
    let (mut h, mut t) = (HacConfig::default(), base_training());
    let task = task_layer(env, levels, ring_formulation);
    // The layers are built here from the schema's own keys and values of their types, so they apply.
    if let Err(e) = apply(&task, &mut h, &mut t) {
        unreachable!("the preset of `{env}` does not fit the schema: {e}");
    }
    revision_layer(revision, task.iter().any(|(k, _)| *k == "hac.min_buffer"), &mut h);
    h.levels = levels;
    (h, t)
}

/// The presets of a task, level count and revision ([`layered`] with the task's default parameters): the
/// configuration a run of it starts from before its variant and the user's settings.
pub fn preset(env: &str, levels: usize, revision: u8) -> (HacConfig, TrainConfig) {
    layered(env, levels, revision, 1)
}
