//! HAC's independent exploration [HAC §1.4]: how a level turns its greedy action into the action it takes.
//!
//! - Greedy (evaluation, or the level is being subgoal-tested): the policy's action, unchanged; the emitted
//!   subgoal is tested iff this level is tested (testing propagates down).
//! - Otherwise: with probability `ρ` a uniform action over the level's bounds, else the policy's action plus
//!   `N(0, (σ·b)²)` per dimension (σ a fraction, b the half-range), clipped to the bounds; then, independently,
//!   the emitted subgoal is tested with probability `λ`.
//!
//! Draw order (fixed, so runs are reproducible and the recursive reference can match it): one uniform for the
//! ρ choice, then one value per dimension (uniform or normal), then one uniform for the λ choice.

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

use hacesak_env::Rng;

/// A level's action space and its Gaussian noise scale.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpace {
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
    /// Noise std per dimension: `σ × (high − low)/2`.
    pub noise_std: Vec<f32>,
}

impl ActionSpace {
    /// Bounds with noise std `sigma` × half-range.
    pub fn new(low: Vec<f32>, high: Vec<f32>, sigma: f32) -> Self {
        let noise_std = low
            .iter()
            .zip(&high)
            .map(|(l, h)| sigma * (h - l) / 2.0)
            .collect();
        Self {
            low,
            high,
            noise_std,
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.low.len()
    }
}

/// Turns the greedy action in `a` into the action taken (in place); returns whether the emitted subgoal is
/// tested. `greedy` = evaluation or tested level; `tested` = this level is being tested.
pub fn choose_action(
    a: &mut [f32],
    space: &ActionSpace,
    greedy: bool,
    tested: bool,
    rho: f64,
    lambda: f64,
    rng: &mut Rng,
) -> bool {
    if greedy {
        return tested;
    }
    if rng.random::<f64>() < rho {
        for (d, x) in a.iter_mut().enumerate() {
            *x = rng.random_range(space.low[d]..=space.high[d]);
        }
    } else {
        for (d, x) in a.iter_mut().enumerate() {
            let z: f32 = StandardNormal.sample(rng);
            *x = (*x + space.noise_std[d] * z).clamp(space.low[d], space.high[d]);
        }
    }
    rng.random::<f64>() < lambda
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    #[test]
    fn noise_std_is_sigma_times_half_range() {
        let sp = ActionSpace::new(vec![-2.0, 0.0], vec![2.0, 10.0], 0.1);
        assert_eq!(sp.noise_std, vec![0.2, 0.5]);
        let mut rng = make_rng(0, 0, 0);
        let n = 20_000;
        let mut sum = [0f64; 2];
        for _ in 0..n {
            let mut a = [0.0, 5.0];
            choose_action(&mut a, &sp, false, false, 0.0, 0.0, &mut rng);
            sum[0] += (a[0] as f64).powi(2);
            sum[1] += (a[1] as f64 - 5.0).powi(2);
        }
        let std = [(sum[0] / n as f64).sqrt(), (sum[1] / n as f64).sqrt()];
        assert!(
            (std[0] - 0.2).abs() < 0.01 && (std[1] - 0.5).abs() < 0.02,
            "{std:?}"
        );
    }

    #[test]
    fn greedy_keeps_action_and_propagates_test() {
        let sp = ActionSpace::new(vec![-1.0], vec![1.0], 0.5);
        let mut rng = make_rng(0, 0, 0);
        let mut a = [0.3];
        assert!(choose_action(&mut a, &sp, true, true, 1.0, 0.0, &mut rng));
        assert!(!choose_action(&mut a, &sp, true, false, 1.0, 1.0, &mut rng));
        assert_eq!(a, [0.3]);
    }

    #[test]
    fn perturbed_and_random_actions_respect_bounds_and_rates() {
        let sp = ActionSpace::new(vec![-1.0, 3.0], vec![1.0, 4.0], 2.0);
        let mut rng = make_rng(1, 0, 0);
        let mut tested = 0;
        for _ in 0..10_000 {
            let mut a = [0.9, 3.9];
            tested += choose_action(&mut a, &sp, false, false, 0.2, 0.3, &mut rng) as usize;
            assert!(
                (-1.0..=1.0).contains(&a[0]) && (3.0..=4.0).contains(&a[1]),
                "{a:?}"
            );
        }
        assert!(
            (2800..3200).contains(&tested),
            "λ = 0.3 gives {tested} / 10000"
        );
    }
}
