//! Hand-designed AV controllers for comparison with learned ones, expressed through the AV's action
//! (`u ∈ [−1, 1]`, acceleration `max_accel · u`, see [`crate::ring`]).
//!
//! - [`Controller::Human`]: the AV drives as the humans do (IDM with noise): all-human driving.
//! - [`Controller::Hold`]: `u = 0`, keep the current speed.
//! - [`Controller::FollowerStopper`]: Stern et al. (2018)'s FollowerStopper with desired speed `U`
//!   (default `v_eq(L)`): the command speed is 0 inside the gap `Δx₁`, `v` scaled between `Δx₁` and `Δx₂`, blends
//!   towards `U` up to `Δx₃` and is `U` beyond, with `v = min(max(v_lead, 0), U)`,
//!   `Δx_k = Δx⁰_k + (Δv₋)² / (2 d_k)`, `Δv₋ = min(v_lead − v_AV, 0)`, `Δx⁰ = (4.5, 5.25, 6.0)` m and
//!   `d = (1.5, 1.0, 0.5)` m/s²; the action then steers the AV's speed towards the command speed. Through the
//!   learned AV's action range (±0.5 m/s²) it cannot brake hard enough when a wave arrives and collides, so it
//!   runs with its own actuation bound [`FOLLOWER_STOPPER_MAX_ACCEL`] (see [`Controller::max_accel`]).

use serde::{Deserialize, Serialize};

/// The acceleration bound (m/s², both ways) the FollowerStopper baseline runs with.
pub const FOLLOWER_STOPPER_MAX_ACCEL: f64 = 3.0;

/// An AV controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Controller {
    /// Drive as a human (IDM with noise).
    Human,
    /// Keep the current speed.
    Hold,
    /// FollowerStopper towards the desired speed (`None`: `v_eq(L)`).
    FollowerStopper(Option<f64>),
}

impl Controller {
    /// Parses `human`, `hold`, `follower-stopper` or `follower-stopper=U`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "human" => Some(Self::Human),
            "hold" => Some(Self::Hold),
            "follower-stopper" => Some(Self::FollowerStopper(None)),
            _ => {
                // A desired speed must be a finite, non-negative number of m/s.
                s.strip_prefix("follower-stopper=")
                    .and_then(|u| u.parse::<f64>().ok())
                    .filter(|u| u.is_finite() && *u >= 0.0)
                    .map(|u| Self::FollowerStopper(Some(u)))
            }
        }
    }

    /// The AV's acceleration per unit action this controller runs with (`None`: the ring's own).
    pub fn max_accel(&self) -> Option<f64> {
        match self {
            Controller::FollowerStopper(_) => Some(FOLLOWER_STOPPER_MAX_ACCEL),
            _ => None,
        }
    }

    /// The action for an AV at speed `v`, behind a leader at `v_lead`, `gap` metres ahead, on a road whose
    /// steps last `dt` and whose AVs accelerate `max_accel` per unit action; FollowerStopper's desired speed
    /// defaults to `u_default` (the ring's `v_eq(L)`, the highway's target speed). `None` for
    /// [`Controller::Human`] (the simulator drives it as a human).
    pub fn action(&self, dt: f64, max_accel: f64, v: f64, v_lead: f64, gap: f64, u_default: f64) -> Option<f64> {
        match *self {
            Controller::Human => None,
            Controller::Hold => Some(0.0),
            Controller::FollowerStopper(u) => {
                let cmd = follower_stopper(u.unwrap_or(u_default), v, v_lead, gap);
                Some(((cmd - v) / (dt * max_accel.max(1e-9))).clamp(-1.0, 1.0))
            }
        }
    }
}

/// FollowerStopper's command speed (see the module documentation).
pub fn follower_stopper(u: f64, v: f64, v_lead: f64, gap: f64) -> f64 {
    let dv = (v_lead - v).min(0.0);
    let dx = |x0: f64, d: f64| x0 + dv * dv / (2.0 * d);
    let (x1, x2, x3) = (dx(4.5, 1.5), dx(5.25, 1.0), dx(6.0, 0.5));
    let vv = v_lead.max(0.0).min(u);
    if gap <= x1 {
        0.0
    } else if gap <= x2 {
        vv * (gap - x1) / (x2 - x1)
    } else if gap <= x3 {
        vv + (u - vv) * (gap - x2) / (x3 - x2)
    } else {
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follower_stopper_regions() {
        assert_eq!(follower_stopper(5.0, 3.0, 3.0, 4.0), 0.0, "too close: stop");
        assert_eq!(follower_stopper(5.0, 3.0, 3.0, 100.0), 5.0, "far: the desired speed");
        let mid = follower_stopper(5.0, 3.0, 3.0, 5.0);
        assert!(mid > 0.0 && mid < 3.0, "{mid}");
        // Closing in on a slower leader widens the regions.
        assert!(follower_stopper(5.0, 6.0, 2.0, 8.0) < follower_stopper(5.0, 2.0, 2.0, 8.0));
    }

    #[test]
    fn parse_names() {
        assert_eq!(Controller::parse("human"), Some(Controller::Human));
        assert_eq!(Controller::parse("follower-stopper=4.5"), Some(Controller::FollowerStopper(Some(4.5))));
        assert_eq!(Controller::parse("nope"), None);
        for bad in ["nan", "NaN", "-1", "inf", "-inf", "1e999", ""] {
            assert_eq!(Controller::parse(&format!("follower-stopper={bad}")), None, "{bad}");
        }
        assert_eq!(Controller::parse("follower-stopper=0"), Some(Controller::FollowerStopper(Some(0.0))));
    }
}
