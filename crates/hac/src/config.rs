//! The algorithm's hyperparameters: one typed struct, validated with messages that name the key.

use serde::{Deserialize, Serialize};

/// Errors of configuration validation.
#[derive(Debug, thiserror::Error)]
#[error("invalid value for `{key}`: {msg}")]
pub struct ConfigError {
    /// Dotted key, e.g. `hac.horizon`.
    pub key: String,
    /// What is wrong.
    pub msg: String,
}

impl ConfigError {
    /// Makes an error for `key`.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            msg: msg.into(),
        }
    }
}

/// HAC hyperparameters [HAC §1.4–1.11], `hac-e-sak.md` §5. Defaults are HAC's common values; per-task presets
/// override horizon, noise, ρ, G and `episodes_to_store`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HacConfig {
    /// Number of levels `k` (1–4).
    pub levels: usize,
    /// Attempts per goal `H` at every level (a 1-level agent uses the task's `max_actions`).
    pub horizon: usize,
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
}

impl Default for HacConfig {
    fn default() -> Self {
        Self {
            levels: 2,
            horizon: 10,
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
        }
    }
}

impl HacConfig {
    /// Checks every value's range; the error names the key under `prefix` (e.g. `hac`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let prob = |k: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ConfigError::new(
                    key(k),
                    format!("{v} is not a probability in [0, 1]"),
                ))
            }
        };
        if !(1..=4).contains(&self.levels) {
            return Err(ConfigError::new(
                key("levels"),
                format!("{} is not in 1..=4", self.levels),
            ));
        }
        if self.horizon == 0 {
            return Err(ConfigError::new(key("horizon"), "H must be at least 1"));
        }
        prob("subgoal_test", self.subgoal_test)?;
        prob("random_action", self.random_action)?;
        for (k, v) in [
            ("atomic_noise", self.atomic_noise),
            ("subgoal_noise", self.subgoal_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(
                    key(k),
                    format!("{v} must be a finite non-negative fraction"),
                ));
            }
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(ConfigError::new(
                key("gamma"),
                format!("{} is not in (0, 1]", self.gamma),
            ));
        }
        if self.batch_size == 0 {
            return Err(ConfigError::new(key("batch_size"), "must be at least 1"));
        }
        if self.episodes_to_store == 0 {
            return Err(ConfigError::new(
                key("episodes_to_store"),
                "must be at least 1",
            ));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(ConfigError::new(
                key("hidden"),
                "needs at least one layer, each of width ≥ 1",
            ));
        }
        for (k, v) in [("lr_actor", self.lr_actor), ("lr_critic", self.lr_critic)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(
                    key(k),
                    format!("{v} must be a positive learning rate"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_their_key() {
        HacConfig::default().validate("hac").unwrap();
        let c = HacConfig {
            horizon: 0,
            ..Default::default()
        };
        assert!(
            c.validate("hac")
                .unwrap_err()
                .to_string()
                .contains("`hac.horizon`")
        );
        let c = HacConfig {
            levels: 5,
            ..Default::default()
        };
        assert!(
            c.validate("hac")
                .unwrap_err()
                .to_string()
                .contains("`hac.levels`")
        );
        let c = HacConfig {
            subgoal_test: 1.5,
            ..Default::default()
        };
        assert!(
            c.validate("hac")
                .unwrap_err()
                .to_string()
                .contains("`hac.subgoal_test`")
        );
    }
}
