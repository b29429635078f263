//! The algorithm's hyperparameters: one typed struct, validated with messages that name the key.

use serde::{Deserialize, Serialize};

use crate::explore::{ExplorerKind, SyncFallback};

pub use hacesak_env::InvalidValue;

/// Upper bounds of the sizes a configuration gives, checked before anything is allocated. They are far above
/// any setting of HAC or of the report, and keep a typo from asking for the whole machine.
pub mod limits {
    /// Width of one hidden layer (`hac.hidden`, `hac.surprise.hidden`).
    pub const WIDTH: usize = 16_384;
    /// Hidden layers of one network.
    pub const LAYERS: usize = 16;
    /// A minibatch (`hac.batch_size`, `hac.surprise.batch_size`).
    pub const BATCH: usize = 1 << 20;
    /// `H` (`hac.horizon`).
    pub const HORIZON: usize = 100_000;
    /// Hindsight goals per attempt sequence (`hac.her_goals`).
    pub const HER_GOALS: usize = 1_000;
    /// Updates per level per episode (`hac.updates_per_episode`) and Lewis/Clark steps per update.
    pub const UPDATES: usize = 1_000_000;
}

/// HAC hyperparameters [HAC §1.4–1.11], `docs/algorithm.md` §5. Defaults are HAC's common values; per-task presets
/// override horizon, noise, ρ, G and `episodes_to_store`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HacConfig {
    /// Number of levels `k` (1–4).
    pub levels: usize,
    /// Attempts per goal `H` at every level (a 1-level agent uses the task's `max_actions`).
    pub horizon: usize,
    /// Per-level horizons, bottom level first (`hac.horizons`, one per level), in place of `H` at every level;
    /// empty (the default) means `H` everywhere, as in HAC. Level 0's horizon is how many primitive steps a
    /// subgoal lasts at most, so a longer one makes the level above decide less often.
    pub horizons: Vec<usize>,
    /// Probability `λ` that a subgoal is tested.
    pub subgoal_test: f64,
    /// Probability `ρ` of a uniformly random action in exploration (0 disables it).
    pub random_action: f64,
    /// Level-0 noise std as a fraction of the action half-range.
    pub atomic_noise: f32,
    /// Subgoal noise std as a fraction of the subgoal half-range.
    pub subgoal_noise: f32,
    /// Hindsight goals `G` per finished attempt sequence.
    pub her_goals: usize,
    /// Discount γ.
    pub gamma: f32,
    /// Minibatch size.
    pub batch_size: usize,
    /// Updates per level per finished training episode.
    pub updates_per_episode: usize,
    /// No updates until a level's buffer holds more than this many transitions.
    pub min_buffer: usize,
    /// No updates until more than this many training episodes have finished.
    pub pretrain_episodes: usize,
    /// `E` in the replay capacity formula [HAC §1.7].
    pub episodes_to_store: usize,
    /// Hidden layer widths of actor and critic.
    pub hidden: Vec<usize>,
    /// Actor learning rate.
    pub lr_actor: f64,
    /// Critic learning rate.
    pub lr_critic: f64,
    /// The actor's action penalty `λ` (`hac.action_l2`, every level): the actor step minimises
    /// `−mean Q + λ·mean(a²)`, `a` the action in units of its half-range, as OpenAI Baselines' HER DDPG does
    /// (there λ = 1) against actors that saturate at a bound. 0, HAC's own update, is the default.
    pub action_l2: f64,
    /// Synchronized exploration (`docs/algorithm.md` §3); `false` is HAC's independent exploration.
    pub sync: bool,
    /// The explorer of every level: `gaussian`, `ou` or `surprise`.
    pub explorer: ExplorerKind,
    /// `γ_i`, the probability that a synchronized `Free` level takes its explorer's action (its child then
    /// explores too): one value for every level, or one per level (bottom first). Default `1 − ρ` of the task's
    /// preset (`docs/algorithm.md` §3).
    pub perturb_prob: Vec<f64>,
    /// What a synchronized `Free` level does when it does not explore: `random` (HAC's uniform random action,
    /// the default) or `greedy` (the greedy action, at levels above 0 only; an ablation).
    pub sync_fallback: SyncFallback,
    /// The reading of the synchronized rule (`docs/algorithm.md` §3): 2, the method; 1, the first reading,
    /// which runs made before it keep (a `config.toml` without this key means 1).
    pub exploration_revision: u8,
    /// Ornstein–Uhlenbeck mean reversion `θ`.
    pub ou_theta: f32,
    /// The adversarial-surprise explorer's networks.
    pub surprise: SurpriseConfig,
}

/// Settings of the Lewis (perturbation) and Clark (next-state predictor) networks of a surprise explorer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurpriseConfig {
    /// Hidden widths of both networks.
    pub hidden: Vec<usize>,
    /// Adam learning rate of both networks.
    pub lr: f64,
    /// Minibatch of one Lewis/Clark step.
    pub batch_size: usize,
    /// Lewis/Clark steps per actor-critic update.
    pub steps_per_update: usize,
    /// Every this many stored transitions, one goes to a held-out set instead of the replay buffer (Clark's
    /// held-out error is measured on it).
    pub held_out_every: usize,
    /// `perturbed` (the specification: Clark trains on Lewis's perturbed actions) or `executed` (Clark trains
    /// on the stored actions; a departure offered to study the joint game, see docs/results.md).
    pub clark_on: crate::surprise::ClarkActions,
    /// What Lewis proposes: `action` (the exploratory action itself, over the level's range; revision 2, the
    /// default) or `perturbation` (revision 1's bounded `a + σ b ⊙ δ`; an ablation).
    pub output: crate::surprise::SurpriseOutput,
}

impl Default for SurpriseConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            lr: 1e-3,
            batch_size: 256,
            steps_per_update: 1,
            held_out_every: 20,
            clark_on: crate::surprise::ClarkActions::Perturbed,
            output: crate::surprise::SurpriseOutput::Action,
        }
    }
}

impl Default for HacConfig {
    fn default() -> Self {
        Self {
            levels: 2,
            horizon: 10,
            horizons: Vec::new(),
            subgoal_test: 0.3,
            random_action: 0.2,
            atomic_noise: 0.1,
            subgoal_noise: 0.1,
            her_goals: 3,
            gamma: 0.98,
            batch_size: 1024,
            updates_per_episode: 40,
            min_buffer: 256,
            pretrain_episodes: 0,
            episodes_to_store: 500,
            hidden: vec![64, 64, 64],
            lr_actor: 1e-3,
            lr_critic: 1e-3,
            action_l2: 0.0,
            sync: false,
            explorer: ExplorerKind::Gaussian,
            perturb_prob: vec![0.8],
            sync_fallback: SyncFallback::Random,
            exploration_revision: 2,
            ou_theta: 0.15,
            surprise: SurpriseConfig::default(),
        }
    }
}

impl HacConfig {
    /// The horizons as a person reads them: `H` (`"32"`) or, where given, `hac.horizons` (`"[125, 8]"`).
    pub fn horizons_text(&self) -> String {
        if self.horizons.is_empty() { self.horizon.to_string() } else { format!("{:?}", self.horizons) }
    }

    /// Checks every value's range; the error names the key under `prefix` (e.g. `hac`).
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        let key = |k: &str| format!("{prefix}.{k}");
        let prob = |k: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(InvalidValue::new(key(k), format!("{v} is not a probability in [0, 1]")))
            }
        };
        if !(1..=4).contains(&self.levels) {
            return Err(InvalidValue::new(key("levels"), format!("{} is not in 1..=4", self.levels)));
        }
        if self.horizon == 0 {
            return Err(InvalidValue::new(key("horizon"), "H must be at least 1"));
        }
        let at_most = |k: &str, v: usize, max: usize| {
            if v > max { Err(InvalidValue::new(key(k), format!("{v} is more than the limit {max}"))) } else { Ok(()) }
        };
        at_most("horizon", self.horizon, limits::HORIZON)?;
        if self.levels == 1 && !self.horizons.is_empty() {
            return Err(InvalidValue::new(
                key("horizons"),
                "a 1-level agent's horizon is the task's step budget; give hac.horizons to a hierarchy only",
            ));
        }
        if !self.horizons.is_empty() && self.horizons.len() != self.levels {
            return Err(InvalidValue::new(
                key("horizons"),
                format!("give one horizon per level ({}) or none, not {}", self.levels, self.horizons.len()),
            ));
        }
        if self.horizons.contains(&0) {
            return Err(InvalidValue::new(key("horizons"), "every horizon must be at least 1"));
        }
        if let Some(&h) = self.horizons.iter().find(|&&h| h > limits::HORIZON) {
            return Err(InvalidValue::new(key("horizons"), format!("{h} is more than the limit {}", limits::HORIZON)));
        }
        at_most("her_goals", self.her_goals, limits::HER_GOALS)?;
        at_most("batch_size", self.batch_size, limits::BATCH)?;
        at_most("updates_per_episode", self.updates_per_episode, limits::UPDATES)?;
        at_most("surprise.batch_size", self.surprise.batch_size, limits::BATCH)?;
        at_most("surprise.steps_per_update", self.surprise.steps_per_update, limits::UPDATES)?;
        for (k, widths) in [("hidden", &self.hidden), ("surprise.hidden", &self.surprise.hidden)] {
            if widths.len() > limits::LAYERS {
                return Err(InvalidValue::new(
                    key(k),
                    format!("{} hidden layers is more than the limit {}", widths.len(), limits::LAYERS),
                ));
            }
            if let Some(w) = widths.iter().find(|&&w| w > limits::WIDTH) {
                return Err(InvalidValue::new(
                    key(k),
                    format!("a width of {w} is more than the limit {}", limits::WIDTH),
                ));
            }
        }
        prob("subgoal_test", self.subgoal_test)?;
        prob("random_action", self.random_action)?;
        for (k, v) in [("atomic_noise", self.atomic_noise), ("subgoal_noise", self.subgoal_noise)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InvalidValue::new(key(k), format!("{v} must be a finite non-negative fraction")));
            }
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(InvalidValue::new(key("gamma"), format!("{} is not in (0, 1]", self.gamma)));
        }
        if self.batch_size == 0 {
            return Err(InvalidValue::new(key("batch_size"), "must be at least 1"));
        }
        if self.episodes_to_store == 0 {
            return Err(InvalidValue::new(key("episodes_to_store"), "must be at least 1"));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(InvalidValue::new(key("hidden"), "needs at least one layer, each of width ≥ 1"));
        }
        for (k, v) in [("lr_actor", self.lr_actor), ("lr_critic", self.lr_critic)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(InvalidValue::new(key(k), format!("{v} must be a positive learning rate")));
            }
        }
        if !(self.action_l2.is_finite() && (0.0..=1e3).contains(&self.action_l2)) {
            return Err(InvalidValue::new(key("action_l2"), format!("{} is not in [0, 1000]", self.action_l2)));
        }
        if self.perturb_prob.len() != 1 && self.perturb_prob.len() != self.levels {
            return Err(InvalidValue::new(
                key("perturb_prob"),
                format!("give one value or one per level ({}), not {}", self.levels, self.perturb_prob.len()),
            ));
        }
        for &g in &self.perturb_prob {
            prob("perturb_prob", g)?;
        }
        match (self.exploration_revision, self.sync_fallback, self.surprise.output) {
            (2, _, _) | (1, SyncFallback::Greedy, crate::surprise::SurpriseOutput::Perturbation) => {}
            (1, SyncFallback::Random, _) => {
                return Err(InvalidValue::new(
                    key("sync_fallback"),
                    "revision 1 of the rule (hac.exploration_revision = 1) has only the greedy fallback",
                ));
            }
            (1, _, _) => {
                return Err(InvalidValue::new(
                    key("surprise.output"),
                    "revision 1 (hac.exploration_revision = 1) has only Lewis's perturbations",
                ));
            }
            (r, _, _) => {
                return Err(InvalidValue::new(key("exploration_revision"), format!("{r}: the revisions are 1 and 2")));
            }
        }
        if !(self.ou_theta.is_finite() && self.ou_theta > 0.0 && self.ou_theta <= 1.0) {
            return Err(InvalidValue::new(key("ou_theta"), format!("{} is not in (0, 1]", self.ou_theta)));
        }
        let sc = &self.surprise;
        if sc.hidden.is_empty() || sc.hidden.contains(&0) {
            return Err(InvalidValue::new(key("surprise.hidden"), "needs at least one layer, each of width ≥ 1"));
        }
        if !(sc.lr.is_finite() && sc.lr > 0.0) {
            return Err(InvalidValue::new(key("surprise.lr"), format!("{} must be a positive learning rate", sc.lr)));
        }
        for (k, v) in [("surprise.batch_size", sc.batch_size), ("surprise.held_out_every", sc.held_out_every)] {
            if v == 0 {
                return Err(InvalidValue::new(key(k), "must be at least 1"));
            }
        }
        Ok(())
    }

    /// `γ_i` of level `i`.
    pub fn perturb_prob_of(&self, i: usize) -> f64 {
        if self.perturb_prob.len() == 1 { self.perturb_prob[0] } else { self.perturb_prob[i] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_their_key() {
        HacConfig::default().validate("hac").unwrap();
        let c = HacConfig { horizon: 0, ..Default::default() };
        assert!(c.validate("hac").unwrap_err().to_string().contains("`hac.horizon`"));
        let c = HacConfig { levels: 5, ..Default::default() };
        assert!(c.validate("hac").unwrap_err().to_string().contains("`hac.levels`"));
        let c = HacConfig { subgoal_test: 1.5, ..Default::default() };
        assert!(c.validate("hac").unwrap_err().to_string().contains("`hac.subgoal_test`"));
    }

    #[test]
    fn per_level_horizons_need_one_per_level_each_at_least_one() {
        HacConfig { horizons: vec![125, 8], ..Default::default() }.validate("hac").unwrap();
        for (c, what) in [
            (HacConfig { horizons: vec![125], ..Default::default() }, "one horizon per level (2)"),
            (HacConfig { horizons: vec![10, 10, 10], ..Default::default() }, "not 3"),
            (HacConfig { horizons: vec![0, 8], ..Default::default() }, "at least 1"),
            (HacConfig { levels: 1, horizons: vec![50], ..Default::default() }, "step budget"),
        ] {
            let e = c.validate("hac").unwrap_err().to_string();
            assert!(e.contains("`hac.horizons`") && e.contains(what), "{e}");
        }
    }

    #[test]
    fn sizes_above_their_limits_name_the_key() {
        for (c, k) in [
            (HacConfig { hidden: vec![1_000_000_000], ..Default::default() }, "`hac.hidden`"),
            (HacConfig { hidden: vec![64; 17], ..Default::default() }, "`hac.hidden`"),
            (HacConfig { horizon: usize::MAX, ..Default::default() }, "`hac.horizon`"),
            (HacConfig { horizons: vec![10, usize::MAX], ..Default::default() }, "`hac.horizons`"),
            (HacConfig { her_goals: 1 << 40, ..Default::default() }, "`hac.her_goals`"),
            (HacConfig { batch_size: usize::MAX, ..Default::default() }, "`hac.batch_size`"),
            (HacConfig { updates_per_episode: usize::MAX, ..Default::default() }, "`hac.updates_per_episode`"),
        ] {
            let e = c.validate("hac").unwrap_err().to_string();
            assert!(e.contains(k) && e.contains("limit"), "{e}");
        }
        let mut c = HacConfig::default();
        c.surprise.hidden = vec![limits::WIDTH + 1];
        assert!(c.validate("hac").unwrap_err().to_string().contains("`hac.surprise.hidden`"));
        c.surprise.hidden = vec![limits::WIDTH];
        c.validate("hac").unwrap();
    }
}
