//! The presets, as layers applied in order over the defaults: the task's (its declaration's, for its level
//! count, revision and preset-picking parameter), the revision's, the variant's; then the user's settings
//! ([`super::resolve`]).

use toml::{Table, Value};

use hacesak_hac::HacConfig;
use hacesak_hac::config::SurpriseConfig;
use hacesak_hac::explore::SyncFallback;
use hacesak_hac::surprise::SurpriseOutput;

use super::{ConfigError, TrainConfig, invalid, resolve::insert_path, resolve::merge};
use crate::variants::Variant;

pub use hacesak_envs::Layer;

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

/// The task's own presets, as its declaration gives them ([`hacesak_envs::TaskDecl::presets`]: HAC's values
/// for its level count and a budget, e.g. `crates/envs/src/pendulum.rs`, `crates/traffic/src/task.rs`); none
/// (HAC's defaults) for a task the program does not know.
pub fn task_layer(env: &str, levels: usize, revision: u8, pick: i64) -> Layer {
    hacesak_envs::find(env).map(|d| (d.presets)(levels, revision, pick)).unwrap_or_default()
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

/// The task's presets ([`task_layer`]) and the revision's for `levels` levels, with `pick` the value of the
/// task's preset-picking parameter ([`hacesak_envs::Pick`]; ignored by a task without one), before the
/// variant's.
///
/// A task's preset that does not fit the schema (a registered task's declaration naming a key that does not
/// exist, or a value of the wrong type) is an error naming the task and the key.
pub fn layered(env: &str, levels: usize, revision: u8, pick: i64) -> Result<(HacConfig, TrainConfig), ConfigError> {
    let (mut h, mut t) = (HacConfig::default(), base_training());
    let task = task_layer(env, levels, revision, pick);
    apply(&task, &mut h, &mut t).map_err(|e| invalid("env", format!("the preset of task `{env}`: {e}")))?;
    revision_layer(revision, task.iter().any(|(k, _)| *k == "hac.min_buffer"), &mut h);
    h.levels = levels;
    Ok((h, t))
}

/// The presets of a task, level count and revision ([`layered`] with the task's default pick): the
/// configuration a run of it starts from before its variant and the user's settings.
pub fn preset(env: &str, levels: usize, revision: u8) -> Result<(HacConfig, TrainConfig), ConfigError> {
    let pick = hacesak_envs::find(env).map_or(0, |d| d.default_pick());
    layered(env, levels, revision, pick)
}
