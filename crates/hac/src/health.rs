//! The health of a level's actor, probed on what its replay buffer holds: how many of its greedy action
//! components sit at a bound, and how much its action depends on the goal.
//!
//! A DDPG actor ends in a tanh. When its outputs sit at the bounds, the tanh's gradient is almost zero there, so
//! its updates can hardly move it again: the level then sends one command whatever its goal, a *dead actor*.
//! This is how 2-level HAC's seed 0 of revision 1 and four of the six synchronized runs of Ant Four Rooms
//! failed (`docs/results/figure3.md`). Training measures it at every evaluation (`metrics.csv`'s `saturated_i` and
//! `goal_sensitivity_i`) and `hacesak inspect` from a checkpoint, both with the functions here.
//!
//! The probe: [`SAMPLE_STATES`] stored states drawn from the buffer, each paired with [`SAMPLE_GOALS`] stored
//! goals, and the actor's greedy action for every pair. From those actions:
//! - `saturated`: the share of components within [`SATURATION_MARGIN`] of half the range of a bound;
//! - `goal_sensitivity`: for each state, the standard deviation of each component over its goals, as a fraction
//!   of the half-range, averaged over components and states.
//!
//! A level is flagged dead ([`is_dead`]) when `saturated > `[`DEAD_SATURATION`] and `goal_sensitivity <
//! `[`DEAD_SENSITIVITY`].

use hacesak_env::Rng;
use rand::RngExt;

use crate::agent::Level;

/// Stored states sampled per probe.
pub const SAMPLE_STATES: usize = 256;
/// Stored goals paired with each sampled state.
pub const SAMPLE_GOALS: usize = 16;
/// A component is saturated when it lies within this fraction of the half-range of a bound.
pub const SATURATION_MARGIN: f32 = 0.01;
/// A dead actor has more than this share of its components saturated...
pub const DEAD_SATURATION: f64 = 0.95;
/// ...and a goal sensitivity below this.
pub const DEAD_SENSITIVITY: f64 = 0.01;

/// Whether an actor with these measures is dead: saturated and blind to its goal (false when either is NaN,
/// that is, not measured).
pub fn is_dead(saturated: f64, goal_sensitivity: f64) -> bool {
    saturated > DEAD_SATURATION && goal_sensitivity < DEAD_SENSITIVITY
}

/// A level's actor on its probe: the `[s, g]` inputs ([`SAMPLE_STATES`] × [`SAMPLE_GOALS`] rows, the goals of
/// one state consecutive) and its greedy action for each.
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    /// The rows `[s, g]`.
    pub inputs: Vec<f32>,
    /// The greedy action of each row.
    pub actions: Vec<f32>,
}

impl Probe {
    /// Rows in the probe.
    pub const ROWS: usize = SAMPLE_STATES * SAMPLE_GOALS;

    /// The probe of `level`'s actor, its states and goals drawn from `rng`; `None` while its buffer is empty.
    pub fn of(level: &Level, rng: &mut Rng) -> Option<Self> {
        let buf = &level.buffer;
        let n = buf.len();
        if n == 0 {
            return None;
        }
        let spec = level.nets.spec();
        let mut inputs = Vec::with_capacity(Self::ROWS * (spec.state + spec.goal));
        for _ in 0..SAMPLE_STATES {
            let s = buf.get(rng.random_range(0..n)).s;
            for _ in 0..SAMPLE_GOALS {
                inputs.extend_from_slice(s);
                inputs.extend_from_slice(buf.get(rng.random_range(0..n)).g);
            }
        }
        let mut actions = Vec::new();
        level.nets.act(&inputs, Self::ROWS, &mut actions);
        Some(Self { inputs, actions })
    }

    /// `(saturated, goal_sensitivity)` of the probe's actions, within `level`'s action bounds.
    pub fn health(&self, level: &Level) -> (f64, f64) {
        let spec = level.nets.spec();
        action_health(&self.actions, SAMPLE_STATES, SAMPLE_GOALS, &spec.action_low, &spec.action_high)
    }
}

/// Saturation share and goal sensitivity of `actions`: `states × goals` rows of `low.len()` components, the
/// goals of one state consecutive; `(0, 0)` for shapes that do not fit.
pub fn action_health(actions: &[f32], states: usize, goals: usize, low: &[f32], high: &[f32]) -> (f64, f64) {
    let d = low.len();
    if states == 0 || goals == 0 || d == 0 || high.len() != d || actions.len() != states * goals * d {
        return (0.0, 0.0);
    }
    let half: Vec<f32> = low.iter().zip(high).map(|(l, h)| ((h - l) / 2.0).max(f32::MIN_POSITIVE)).collect();
    let mut sat = 0usize;
    for row in actions.chunks(d) {
        for ((&a, (&l, &h)), &b) in row.iter().zip(low.iter().zip(high)).zip(&half) {
            if a - l <= SATURATION_MARGIN * b || h - a <= SATURATION_MARGIN * b {
                sat += 1;
            }
        }
    }
    let mut sens = 0.0f64;
    for block in actions.chunks(goals * d) {
        for (c, &b) in half.iter().enumerate() {
            let vals = block.iter().skip(c).step_by(d).map(|&v| f64::from(v)).collect::<Vec<_>>();
            let mean = vals.iter().sum::<f64>() / goals as f64;
            let var = vals.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / goals as f64;
            sens += var.sqrt() / f64::from(b);
        }
    }
    (sat as f64 / actions.len() as f64, sens / (states * d) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_action_at_the_bounds_is_saturated_and_goal_blind() {
        let (low, high) = ([-1.0, -2.0], [1.0, 2.0]);
        let actions: Vec<f32> = (0..3 * 4).flat_map(|_| [1.0, -2.0]).collect();
        let (sat, sens) = action_health(&actions, 3, 4, &low, &high);
        assert_eq!(sat, 1.0);
        assert_eq!(sens, 0.0);
        assert!(is_dead(sat, sens));
    }

    #[test]
    fn goal_dependent_actions_have_their_spread_as_sensitivity() {
        // One state, two goals: component 0 takes −0.5 and 0.5 (std 0.5 of half-range 1), component 1 is 0 for
        // both; nothing is at a bound.
        let actions = [-0.5, 0.0, 0.5, 0.0];
        let (sat, sens) = action_health(&actions, 1, 2, &[-1.0, -1.0], &[1.0, 1.0]);
        assert_eq!(sat, 0.0);
        assert!((sens - 0.25).abs() < 1e-12, "{sens}");
        // Half the components within 1 % of a bound.
        let (sat, _) = action_health(&[0.995, 0.0, -0.999, 0.3], 1, 2, &[-1.0, -1.0], &[1.0, 1.0]);
        assert_eq!(sat, 0.5);
    }

    #[test]
    fn mismatched_shapes_give_zeros_not_a_panic() {
        assert_eq!(action_health(&[0.0; 5], 1, 2, &[-1.0, -1.0], &[1.0, 1.0]), (0.0, 0.0));
        assert_eq!(action_health(&[], 0, 2, &[-1.0], &[1.0]), (0.0, 0.0));
        assert_eq!(action_health(&[0.0; 4], 1, 2, &[-1.0, -1.0], &[1.0]), (0.0, 0.0));
    }

    #[test]
    fn the_dead_flag_needs_both_signs_and_measures() {
        assert!(is_dead(0.99, 0.001));
        assert!(!is_dead(0.99, 0.2));
        assert!(!is_dead(0.5, 0.001));
        assert!(!is_dead(f64::NAN, 0.001));
        assert!(!is_dead(0.99, f64::NAN));
    }
}
