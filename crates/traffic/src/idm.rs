//! The Intelligent Driver Model (Treiber et al. 2000) as Flow's `IDMController` computes it
//! (`docs/reference/traffic.md` §1.2):
//! `a = a_max [1 − (v/v0)^δ − (s*/h)²]`, `s* = s0 + max(0, v T + v (v − v_lead) / (2 √(a_max b)))`, where `h` is
//! the bumper-to-bumper gap to the leader (at least 1e-3).

use hacesak_env::decl::{Param, param};
use serde::{Deserialize, Serialize};

use crate::{InvalidValue, bad};

/// The rows of the humans' driver model among a road's parameters (`idm.*`, the configuration reference).
pub const PARAMS: [Param; 6] = [
    param("idm.accel", "> 0, m/s²", "the humans' maximum acceleration `a`"),
    param("idm.decel", "> 0, m/s²", "the humans' comfortable deceleration `b`"),
    param("idm.v0", "> 0, m/s", "the humans' desired speed `v0`"),
    param("idm.headway", "> 0, s", "the humans' time headway `T`"),
    param("idm.s0", "≥ 0, m", "the humans' minimum gap `s0`"),
    param("idm.delta", "> 0", "the IDM's acceleration exponent `δ`"),
];

/// IDM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Idm {
    /// Maximum acceleration `a` (m/s²).
    pub accel: f64,
    /// Comfortable deceleration `b` (m/s²).
    pub decel: f64,
    /// Desired speed `v0` (m/s).
    pub v0: f64,
    /// Time headway `T` (s).
    pub headway: f64,
    /// Minimum gap `s0` (m).
    pub s0: f64,
    /// Acceleration exponent `δ`.
    pub delta: f64,
}

impl Default for Idm {
    /// Flow's humans on the ring and the highway: a 1.3, b 2.0, v0 30, T 1, s0 2, δ 4.
    fn default() -> Self {
        Self { accel: 1.3, decel: 2.0, v0: 30.0, headway: 1.0, s0: 2.0, delta: 4.0 }
    }
}

impl Idm {
    /// The acceleration of a vehicle at speed `v` behind a leader at speed `v_lead`, `gap` metres ahead.
    #[inline]
    pub fn accel(&self, v: f64, v_lead: f64, gap: f64) -> f64 {
        let h = gap.max(1e-3);
        let s_star =
            self.s0 + (v * self.headway + v * (v - v_lead) / (2.0 * (self.accel * self.decel).sqrt())).max(0.0);
        let r = v / self.v0;
        // δ = 4 (every preset) as two multiplications: 10× cheaper than powf, equal to within rounding.
        let rd = if self.delta == 4.0 {
            let r2 = r * r;
            r2 * r2
        } else {
            r.powf(self.delta)
        };
        self.accel * (1.0 - rd - (s_star / h).powi(2))
    }

    /// The equilibrium speed at which every gap equals `gap`: solves `gap = (s0 + v T) / √(1 − (v/v0)^δ)`.
    pub fn equilibrium_speed(&self, gap: f64) -> f64 {
        if gap <= self.s0 {
            return 0.0;
        }
        let (mut lo, mut hi) = (0.0, self.v0);
        for _ in 0..200 {
            let v = 0.5 * (lo + hi);
            let need = (self.s0 + v * self.headway) / (1.0 - (v / self.v0).powf(self.delta)).sqrt();
            if need < gap { lo = v } else { hi = v }
        }
        0.5 * (lo + hi)
    }

    /// Range checks, naming the parameter under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), InvalidValue> {
        for (k, v) in [
            ("accel", self.accel),
            ("decel", self.decel),
            ("v0", self.v0),
            ("headway", self.headway),
            ("delta", self.delta),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("{prefix}.{k}"), format!("{v} must be a positive number")));
            }
        }
        if !(self.s0.is_finite() && self.s0 >= 0.0) {
            return Err(bad(&format!("{prefix}.s0"), format!("{} must be a non-negative number", self.s0)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_road_accelerates_and_a_close_leader_brakes() {
        let m = Idm::default();
        assert!((m.accel(0.0, 0.0, 1e9) - 1.3).abs() < 1e-9);
        assert!(m.accel(30.0, 30.0, 1e9).abs() < 1e-9, "no acceleration at v0 on a free road");
        assert!(m.accel(10.0, 0.0, 5.0) < -2.0);
        // h below 1e-3 is taken as 1e-3.
        assert_eq!(m.accel(1.0, 1.0, 0.0), m.accel(1.0, 1.0, 1e-3));
    }

    #[test]
    fn equilibrium_speeds_match_the_reference_table() {
        // docs/reference/traffic.md §1.7: 22 vehicles of 5 m on a ring of L metres.
        let m = Idm::default();
        for (l, want) in [(220.0, 3.00), (230.0, 3.45), (250.0, 4.36), (260.0, 4.82), (270.0, 5.27), (360.0, 9.31)] {
            let v = m.equilibrium_speed((l - 22.0 * 5.0) / 22.0);
            assert!((v - want).abs() < 0.006, "L {l}: {v} vs {want}");
            // At equilibrium spacing the IDM acceleration vanishes.
            assert!(m.accel(v, v, (l - 110.0) / 22.0).abs() < 1e-6);
        }
    }
}
