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
    /// Clark's ensemble (`hac.surprise.ensemble`).
    pub const ENSEMBLE: usize = 64;
}

/// `v` is a probability, or an error naming `k`.
fn prob(key: &dyn Fn(&str) -> String, k: &str, v: f64) -> Result<(), InvalidValue> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(InvalidValue::new(key(k), format!("{v} is not a probability in [0, 1]")))
    }
}

/// `v` is at most `max`, or an error naming `k`.
fn at_most(key: &dyn Fn(&str) -> String, k: &str, v: usize, max: usize) -> Result<(), InvalidValue> {
    if v > max { Err(InvalidValue::new(key(k), format!("{v} is more than the limit {max}"))) } else { Ok(()) }
}

/// Why a revision-2 key of `[hac.surprise]` is refused under revision 3.
pub fn revision_2_only(key: &str) -> String {
    let why = match key {
        "output" => {
            "Lewis shapes the Gaussian noise under revision 3 (hac.surprise.shape), he does not propose actions"
        }
        "clark_on" => "Clark learns from executed transitions only under revision 3",
        _ => "revision 3 routes executed rows to a truly held-out set (hac.surprise.held_out_fraction)",
    };
    format!(
        "a key of the literal reading (hac.exploration_revision = 2) only: {why}; set hac.exploration_revision = 2 \
         to use it"
    )
}

/// Why a revision-3 key of `[hac.surprise]` is refused under an earlier revision.
pub fn revision_3_only(key: &str, revision: u8) -> String {
    format!(
        "`{key}` belongs to revision 3 of the surprise explorer (docs/reference/algorithm.md §4.1), and this configuration \
         is revision {revision}; remove it, or use hac.exploration_revision = 3"
    )
}

/// HAC hyperparameters [HAC §1.4–1.11], `docs/reference/algorithm.md` §5. Defaults are HAC's common values; per-task presets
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
    /// Synchronized exploration (`docs/reference/algorithm.md` §3); `false` is HAC's independent exploration.
    pub sync: bool,
    /// The explorer of every level: `gaussian`, `ou` or `surprise`.
    pub explorer: ExplorerKind,
    /// `γ_i`, the probability that a synchronized `Free` level takes its explorer's action (its child then
    /// explores too): one value for every level, or one per level (bottom first). Default `1 − ρ` of the task's
    /// preset (`docs/reference/algorithm.md` §3).
    pub perturb_prob: Vec<f64>,
    /// What a synchronized `Free` level does when it does not explore: `random` (HAC's uniform random action,
    /// the default) or `greedy` (the greedy action, at levels above 0 only; an ablation).
    pub sync_fallback: SyncFallback,
    /// The reading of the exploration rule (`docs/reference/algorithm.md` §3–5): 3, the method (revision 2's
    /// synchronized rule with §4.1's surprise explorer); 2, the literal reading of the surprise explorer;
    /// 1, the first reading of the synchronized rule, which runs made before it keep (a `config.toml` without
    /// this key means 1).
    pub exploration_revision: u8,
    /// Ornstein–Uhlenbeck mean reversion `θ`.
    pub ou_theta: f32,
    /// The adversarial-surprise explorer's networks.
    pub surprise: SurpriseConfig,
}

/// Settings of the adversarial surprise explorer's Lewis and Clark (`docs/reference/algorithm.md` §4). Keys of one
/// revision only are `None` under the other (and absent from its `config.toml`); giving one there is refused.
/// A key missing from a file reads as `None` (not as the revision-3 default), so that a revision-2 file stays
/// one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurpriseConfig {
    /// Hidden widths of both networks (each Clark of revision 3's ensemble).
    pub hidden: Vec<usize>,
    /// Adam learning rate of both networks.
    pub lr: f64,
    /// Minibatch of one Lewis/Clark step.
    pub batch_size: usize,
    /// Lewis/Clark steps per actor-critic update (0: neither learns).
    pub steps_per_update: usize,
    /// Revision 3: Clark's ensemble size `K`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ensemble: Option<usize>,
    /// Revision 3: the share of executed rows routed to the held-out set Clark never trains on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out_fraction: Option<f64>,
    /// Revision 3: what Lewis shapes, `scale` (per-axis noise scales) or `scale-shift` (and a bounded shift).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<crate::shaped::Shape>,
    /// Revision 3: `κ`, the shift's bound in units of `σ b` (shape `scale-shift`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift: Option<f32>,
    /// Revision 3: Lewis keeps his initial zero output while Clark trains (the run is then HAC-E-SNN's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub freeze_lewis: Option<bool>,
    /// Revisions 1–2: every this many stored transitions, one goes to a held-out set (a copy under revision
    /// 2, so Clark's "held-out" error there is in-sample).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out_every: Option<usize>,
    /// Revisions 1–2: `perturbed` (Clark trains on Lewis's perturbed actions) or `executed` (on the stored
    /// actions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clark_on: Option<crate::surprise::ClarkActions>,
    /// Revisions 1–2: what Lewis proposes, `action` (the exploratory action itself) or `perturbation`
    /// (revision 1's bounded `a + σ b ⊙ δ`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<crate::surprise::SurpriseOutput>,
}

/// The keys of `[hac.surprise]` that only revision 3 has.
pub const REVISION_3_SURPRISE_KEYS: [&str; 5] = ["ensemble", "held_out_fraction", "shape", "shift", "freeze_lewis"];
/// The keys of `[hac.surprise]` that only revisions 1 and 2 have.
pub const REVISION_2_SURPRISE_KEYS: [&str; 3] = ["held_out_every", "clark_on", "output"];

impl Default for SurpriseConfig {
    /// Revision 3's defaults.
    fn default() -> Self {
        Self::revision(3)
    }
}

impl SurpriseConfig {
    /// The defaults of a revision: revision 3's keys set (and revision 2's absent) for 3, the other way round
    /// for 1 and 2.
    pub fn revision(revision: u8) -> Self {
        let shared = Self {
            hidden: vec![64, 64],
            lr: 1e-3,
            batch_size: 256,
            steps_per_update: 1,
            ensemble: None,
            held_out_fraction: None,
            shape: None,
            shift: None,
            freeze_lewis: None,
            held_out_every: None,
            clark_on: None,
            output: None,
        };
        if revision >= 3 {
            Self {
                ensemble: Some(5),
                held_out_fraction: Some(0.05),
                shape: Some(crate::shaped::Shape::Scale),
                shift: Some(1.0),
                freeze_lewis: Some(false),
                ..shared
            }
        } else {
            Self {
                held_out_every: Some(20),
                clark_on: Some(crate::surprise::ClarkActions::Perturbed),
                output: Some(crate::surprise::SurpriseOutput::Action),
                ..shared
            }
        }
    }

    /// Makes the keys follow `revision`: the other revision's are cleared, this one's missing ones take their
    /// defaults (a file written before a key existed).
    pub fn for_revision(&mut self, revision: u8) {
        let d = Self::revision(revision);
        if revision >= 3 {
            (self.held_out_every, self.clark_on, self.output) = (None, None, None);
            self.ensemble = self.ensemble.or(d.ensemble);
            self.held_out_fraction = self.held_out_fraction.or(d.held_out_fraction);
            self.shape = self.shape.or(d.shape);
            self.shift = self.shift.or(d.shift);
            self.freeze_lewis = self.freeze_lewis.or(d.freeze_lewis);
        } else {
            (self.ensemble, self.held_out_fraction, self.shape, self.shift, self.freeze_lewis) =
                (None, None, None, None, None);
            self.held_out_every = self.held_out_every.or(d.held_out_every);
            self.clark_on = self.clark_on.or(d.clark_on);
            self.output = self.output.or(d.output);
        }
    }

    /// `K` (revision 3; 5 when unset).
    pub fn ensemble(&self) -> usize {
        self.ensemble.unwrap_or(5)
    }

    /// The held-out share (revision 3; 0.05 when unset).
    pub fn held_out_fraction(&self) -> f64 {
        self.held_out_fraction.unwrap_or(0.05)
    }

    /// Lewis's shape (revision 3; `scale` when unset).
    pub fn shape(&self) -> crate::shaped::Shape {
        self.shape.unwrap_or_default()
    }

    /// `κ` (revision 3; 1 when unset).
    pub fn shift(&self) -> f32 {
        self.shift.unwrap_or(1.0)
    }

    /// Whether Lewis is frozen (revision 3; false when unset).
    pub fn freeze_lewis(&self) -> bool {
        self.freeze_lewis.unwrap_or(false)
    }

    /// One held-out copy every this many stored transitions (revisions 1–2; 20 when unset).
    pub fn held_out_every(&self) -> usize {
        self.held_out_every.unwrap_or(20)
    }

    /// The actions Clark trains on (revisions 1–2).
    pub fn clark_on(&self) -> crate::surprise::ClarkActions {
        self.clark_on.unwrap_or_default()
    }

    /// What Lewis proposes (revisions 1–2).
    pub fn output(&self) -> crate::surprise::SurpriseOutput {
        self.output.unwrap_or_default()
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
            exploration_revision: 3,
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
        self.validate_levels(&key)?;
        self.validate_sizes(&key)?;
        self.validate_rates(&key)?;
        self.validate_exploration(&key)?;
        self.validate_surprise(&key)?;
        if !(self.ou_theta.is_finite() && self.ou_theta > 0.0 && self.ou_theta <= 1.0) {
            return Err(InvalidValue::new(key("ou_theta"), format!("{} is not in (0, 1]", self.ou_theta)));
        }
        Ok(())
    }

    /// The level count and the horizons.
    fn validate_levels(&self, key: &dyn Fn(&str) -> String) -> Result<(), InvalidValue> {
        if !(1..=4).contains(&self.levels) {
            return Err(InvalidValue::new(key("levels"), format!("{} is not in 1..=4", self.levels)));
        }
        if self.horizon == 0 {
            return Err(InvalidValue::new(key("horizon"), "H must be at least 1"));
        }
        at_most(key, "horizon", self.horizon, limits::HORIZON)?;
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
        Ok(())
    }

    /// The sizes that allocate (bounded before anything is allocated) and the counts that must be at least 1.
    fn validate_sizes(&self, key: &dyn Fn(&str) -> String) -> Result<(), InvalidValue> {
        at_most(key, "her_goals", self.her_goals, limits::HER_GOALS)?;
        at_most(key, "batch_size", self.batch_size, limits::BATCH)?;
        at_most(key, "updates_per_episode", self.updates_per_episode, limits::UPDATES)?;
        at_most(key, "surprise.batch_size", self.surprise.batch_size, limits::BATCH)?;
        at_most(key, "surprise.steps_per_update", self.surprise.steps_per_update, limits::UPDATES)?;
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
        Ok(())
    }

    /// Probabilities, noise scales, the discount, the learning rates and the action penalty.
    fn validate_rates(&self, key: &dyn Fn(&str) -> String) -> Result<(), InvalidValue> {
        prob(key, "subgoal_test", self.subgoal_test)?;
        prob(key, "random_action", self.random_action)?;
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
        Ok(())
    }

    /// `γ_i`, and what each revision of the rule allows of the fallback and of Lewis's output.
    fn validate_exploration(&self, key: &dyn Fn(&str) -> String) -> Result<(), InvalidValue> {
        if self.perturb_prob.len() != 1 && self.perturb_prob.len() != self.levels {
            return Err(InvalidValue::new(
                key("perturb_prob"),
                format!("give one value or one per level ({}), not {}", self.levels, self.perturb_prob.len()),
            ));
        }
        for &g in &self.perturb_prob {
            prob(key, "perturb_prob", g)?;
        }
        match (self.exploration_revision, self.sync_fallback, self.surprise.output()) {
            (2 | 3, _, _) | (1, SyncFallback::Greedy, crate::surprise::SurpriseOutput::Perturbation) => Ok(()),
            (1, SyncFallback::Random, _) => Err(InvalidValue::new(
                key("sync_fallback"),
                "revision 1 of the rule (hac.exploration_revision = 1) has only the greedy fallback",
            )),
            (1, _, _) => Err(InvalidValue::new(
                key("surprise.output"),
                "revision 1 (hac.exploration_revision = 1) has only Lewis's perturbations",
            )),
            (r, _, _) => {
                Err(InvalidValue::new(key("exploration_revision"), format!("{r}: the revisions are 1, 2 and 3")))
            }
        }
    }

    /// The surprise explorer's settings, and that each revision has only its own keys.
    fn validate_surprise(&self, key: &dyn Fn(&str) -> String) -> Result<(), InvalidValue> {
        let sc = &self.surprise;
        if sc.hidden.is_empty() || sc.hidden.contains(&0) {
            return Err(InvalidValue::new(key("surprise.hidden"), "needs at least one layer, each of width ≥ 1"));
        }
        if !(sc.lr.is_finite() && sc.lr > 0.0) {
            return Err(InvalidValue::new(key("surprise.lr"), format!("{} must be a positive learning rate", sc.lr)));
        }
        if sc.batch_size == 0 {
            return Err(InvalidValue::new(key("surprise.batch_size"), "must be at least 1"));
        }
        let r3 = self.exploration_revision >= 3;
        let present3 = [
            ("ensemble", sc.ensemble.is_some()),
            ("held_out_fraction", sc.held_out_fraction.is_some()),
            ("shape", sc.shape.is_some()),
            ("shift", sc.shift.is_some()),
            ("freeze_lewis", sc.freeze_lewis.is_some()),
        ];
        let present2 = [
            ("held_out_every", sc.held_out_every.is_some()),
            ("clark_on", sc.clark_on.is_some()),
            ("output", sc.output.is_some()),
        ];
        if r3 && let Some((k, _)) = present2.iter().find(|(_, p)| *p) {
            return Err(InvalidValue::new(key(&format!("surprise.{k}")), revision_2_only(k)));
        }
        if !r3 && let Some((k, _)) = present3.iter().find(|(_, p)| *p) {
            return Err(InvalidValue::new(
                key(&format!("surprise.{k}")),
                revision_3_only(k, self.exploration_revision),
            ));
        }
        if let Some(k) = sc.ensemble
            && !(2..=limits::ENSEMBLE).contains(&k)
        {
            return Err(InvalidValue::new(
                key("surprise.ensemble"),
                format!("{k} is not in 2..={} (a disagreement needs two members)", limits::ENSEMBLE),
            ));
        }
        if let Some(f) = sc.held_out_fraction
            && !(f.is_finite() && (0.0..1.0).contains(&f))
        {
            return Err(InvalidValue::new(key("surprise.held_out_fraction"), format!("{f} is not in [0, 1)")));
        }
        if let Some(k) = sc.shift
            && !(k.is_finite() && (0.0..=10.0).contains(&k))
        {
            return Err(InvalidValue::new(key("surprise.shift"), format!("{k} is not in [0, 10]")));
        }
        if sc.held_out_every == Some(0) {
            return Err(InvalidValue::new(key("surprise.held_out_every"), "must be at least 1"));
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
