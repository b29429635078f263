//! Hand-designed AV controllers for comparison with learned ones, expressed through the AV's action
//! (`u ∈ [−1, 1]`, acceleration `max_accel · u`, see [`crate::ring`]).
//!
//! A controller is a [`Rule`] and the acceleration bound it runs with ([`Controller::max_accel`]): the road's
//! own `max_accel` (0.5 m/s² on both roads, the learned AV's interface) or an override. The rules:
//!
//! - [`Rule::Human`]: the AV drives as the humans do (IDM with noise): all-human driving.
//! - [`Rule::Hold`]: `u = 0`, keep the current speed.
//! - [`Rule::FollowerStopper`]: Stern et al. (2018)'s FollowerStopper with desired speed `U`
//!   (default `v_eq(L)`): the command speed is 0 inside the gap `Δx₁`, `v` scaled between `Δx₁` and `Δx₂`, blends
//!   towards `U` up to `Δx₃` and is `U` beyond, with `v = min(max(v_lead, 0), U)`,
//!   `Δx_k = Δx⁰_k + (Δv₋)² / (2 d_k)`, `Δv₋ = min(v_lead − v_AV, 0)`, `Δx⁰ = (4.5, 5.25, 6.0)` m and
//!   `d = (1.5, 1.0, 0.5)` m/s²; the action then steers the AV's speed towards the command speed in one step
//!   (`u = (v_cmd − v) / (dt · max_accel)`, clipped). Its default bound is its own
//!   [`FOLLOWER_STOPPER_MAX_ACCEL`] (±3 m/s², the baseline of `docs/results/traffic.md`); `@av` runs it through the
//!   learned AV's ±0.5 m/s².
//! - [`Rule::PiSaturation`]: Stern et al. (2018)'s "PI with saturation" as Flow's `PISaturation` computes it:
//!   the target speed is the AV's own mean speed over the last 38 s plus a catch-up term
//!   `v_catch · clip((Δx − g_l) / (g_u − g_l), 0, 1)` (`v_catch = 1` m/s, `g_l = 7` m, `g_u = 30` m); the
//!   command speed is the filter `v_cmd ← β (α v_target + (1 − α) v_lead) + (1 − β) v_cmd` with
//!   `α = clip((Δx − max(2 Δv, 4)) / γ, 0, 1)`, `γ = 2` m, `β = 1 − α/2`, `Δv = v_lead − v`; the action steers
//!   towards `v_cmd` in one step. It follows the average speed of the traffic it sees and needs no speed of the
//!   road's. Stateful ([`ControlState`]); the filter starts from the AV's speed when the controller takes over
//!   (Flow's starts from 0, with every car at a standstill; here the AV takes over a moving car after the
//!   warm-up, and a start from 0 would brake it for nothing).
//! - [`Rule::Proportional`]: a proportional speed controller towards a target speed `U` with a gap guard:
//!   `a = K · (v_cmd − v)`, `v_cmd = min(U, v_safe)`, where `v_safe` is the largest speed from which the AV, with
//!   a reaction time `T` and braking at its own bound, stops behind a leader braking as hard
//!   ([`crate::highway::safe_follow_speed`] on the gap less `s0 = 2` m).
//! - [`Rule::Idm`]: the humans' IDM without noise, with time headway `T` (1 s: the humans' own), through the
//!   bound; a larger `T` is the textbook way to make a car-following model damp waves.
//!
//! Every rule but `human` and `hold` defaults to the road's own bound, except the FollowerStopper (±3 m/s²).

use std::collections::VecDeque;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::highway::safe_follow_speed;
use crate::idm::Idm;

/// The acceleration bound (m/s², both ways) the FollowerStopper baseline runs with.
pub const FOLLOWER_STOPPER_MAX_ACCEL: f64 = 3.0;

/// Stern et al.'s PI-with-saturation constants (Flow's `PISaturation`): the averaging window (s), `g_l`, `g_u`
/// (m), `v_catch` (m/s), `γ` (m).
const PI_WINDOW_S: f64 = 38.0;
const PI_G_L: f64 = 7.0;
const PI_G_U: f64 = 30.0;
const PI_V_CATCH: f64 = 1.0;
const PI_GAMMA: f64 = 2.0;

/// The proportional controller's standstill gap (m), the humans' `s0`.
const PROPORTIONAL_S0: f64 = 2.0;

/// A desired speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Speed {
    /// A speed in m/s.
    Mps(f64),
    /// A fraction of the road's default desired speed, `v_eq(L)` on the ring and the target speed on the
    /// highway (written `0.9x`; `1x` is the default of every rule).
    Fraction(f64),
}

impl Speed {
    /// The road's default desired speed.
    pub const ROAD: Speed = Speed::Fraction(1.0);

    /// The speed in m/s on a road whose default desired speed is `default`.
    pub fn resolve(self, default: f64) -> f64 {
        match self {
            Speed::Mps(u) => u,
            Speed::Fraction(f) => f * default,
        }
    }

    /// Parses `4.5` (m/s) or `0.9x` (0.9 × the road's default); finite and non-negative.
    fn parse(s: &str) -> Result<Self, String> {
        let (num, frac) = match s.strip_suffix('x') {
            Some(n) => (n, true),
            None => (s, false),
        };
        let u =
            num.parse::<f64>().ok().filter(|u| u.is_finite() && *u >= 0.0).ok_or_else(|| {
                format!("`{s}` is not a speed (a finite number ≥ 0 of m/s, or `0.9x` for 0.9 × v_eq)")
            })?;
        Ok(if frac { Speed::Fraction(u) } else { Speed::Mps(u) })
    }
}

impl fmt::Display for Speed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Speed::Mps(u) => write!(f, "{u}"),
            Speed::Fraction(x) => write!(f, "{x}x"),
        }
    }
}

/// What a controller does (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rule {
    /// Drive as a human (IDM with noise).
    Human,
    /// Keep the current speed.
    Hold,
    /// FollowerStopper towards the desired speed.
    FollowerStopper(Speed),
    /// Stern et al.'s PI with saturation: follow the AV's own average speed.
    PiSaturation,
    /// A proportional speed controller with a gap guard.
    Proportional {
        /// The target speed `U`.
        target: Speed,
        /// The gain `K` (1/s).
        gain: f64,
        /// The guard's reaction time `T` (s).
        headway: f64,
    },
    /// The humans' IDM without noise, with time headway `headway` (s).
    Idm {
        /// The time headway `T` (s).
        headway: f64,
    },
}

/// The proportional controller's defaults: gain (1/s) and reaction time (s).
const PROPORTIONAL_DEFAULTS: (f64, f64) = (0.5, 2.0);

/// An AV controller: a rule and its acceleration bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Controller {
    /// What it does.
    pub rule: Rule,
    /// The AV's acceleration per unit action it runs with (m/s²; `None`: the road's own `max_accel`).
    pub accel: Option<f64>,
}

/// What a stateful controller remembers about one AV (one per AV; a new AV starts from the default).
#[derive(Debug, Clone, Default)]
pub struct ControlState {
    /// The AV's recent speeds (PI with saturation).
    history: VecDeque<f64>,
    /// Their sum.
    sum: f64,
    /// The filtered command speed (PI with saturation).
    v_cmd: f64,
}

/// Parses a strictly positive, finite number.
fn positive(s: &str, what: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
        .ok_or_else(|| format!("{what} `{s}` must be a finite number > 0"))
}

impl Controller {
    /// The names [`Controller::parse`] takes, for messages.
    pub const SYNTAX: &'static str = "human, hold, follower-stopper[=U], pi-saturation, proportional[=U[,K[,T]]] or \
                                      idm[=T], any but human and hold optionally followed by @av (the road's own \
                                      ±max_accel, the learned AV's interface) or @A (±A m/s²); U is m/s or a \
                                      fraction of v_eq written 0.9x";

    /// The rule with its default bound: ±[`FOLLOWER_STOPPER_MAX_ACCEL`] for the FollowerStopper, the road's own
    /// for the others.
    pub fn new(rule: Rule) -> Self {
        let accel = match rule {
            Rule::FollowerStopper(_) => Some(FOLLOWER_STOPPER_MAX_ACCEL),
            _ => None,
        };
        Self { rule, accel }
    }

    /// The rule through the road's own bound (the learned AV's interface).
    pub fn through_av(rule: Rule) -> Self {
        Self { rule, accel: None }
    }

    /// Parses `NAME[=ARGS][@BOUND]` (see [`Controller::SYNTAX`]): `human`, `hold`, `follower-stopper[=U]`,
    /// `pi-saturation`, `proportional[=U[,K[,T]]]` (defaults `U` = the road's default, `K` = 0.5 /s, `T` = 2 s),
    /// `idm[=T]` (default 1 s); `U` is m/s (`4.5`) or a fraction of the road's default (`0.9x`); `@av` runs the
    /// rule through the road's own bound, `@A` with ±`A` m/s². The error says what is wrong.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (body, bound) = match s.rsplit_once('@') {
            Some((b, a)) => (b, Some(a)),
            None => (s, None),
        };
        let (name, args) = match body.split_once('=') {
            Some((n, a)) => (n, Some(a)),
            None => (body, None),
        };
        let no_args = |rule: Rule| match args {
            None => Ok(rule),
            Some(_) => Err(format!("`{name}` takes no parameters")),
        };
        let rule = match name {
            "human" => no_args(Rule::Human)?,
            "hold" => no_args(Rule::Hold)?,
            "pi-saturation" => no_args(Rule::PiSaturation)?,
            "follower-stopper" => Rule::FollowerStopper(match args {
                None => Speed::ROAD,
                Some(u) => Speed::parse(u)?,
            }),
            "proportional" => {
                let (mut target, (mut gain, mut headway)) = (Speed::ROAD, PROPORTIONAL_DEFAULTS);
                if let Some(a) = args {
                    let parts: Vec<&str> = a.split(',').collect();
                    if parts.len() > 3 {
                        return Err(format!("`proportional={a}`: at most three parameters, U,K,T"));
                    }
                    target = Speed::parse(parts[0])?;
                    if let Some(k) = parts.get(1) {
                        gain = positive(k, "the gain K")?;
                    }
                    if let Some(t) = parts.get(2) {
                        headway = positive(t, "the reaction time T")?;
                    }
                }
                Rule::Proportional { target, gain, headway }
            }
            "idm" => Rule::Idm {
                headway: match args {
                    None => Idm::default().headway,
                    Some(t) => positive(t, "the time headway T")?,
                },
            },
            _ => return Err(format!("unknown `{name}`")),
        };
        let mut c = Self::new(rule);
        if let Some(b) = bound {
            if matches!(rule, Rule::Human | Rule::Hold) {
                return Err(format!("`{name}` takes no acceleration bound (`@{b}`)"));
            }
            c.accel = match b {
                "av" => None,
                a => Some(positive(a, "the acceleration bound")?),
            };
        }
        Ok(c)
    }

    /// The AV's acceleration per unit action this controller runs with (`None`: the road's own).
    pub fn max_accel(&self) -> Option<f64> {
        self.accel
    }

    /// A name for tables: the rule's and, in parentheses, the string [`Controller::parse`] reads back.
    pub fn label(&self) -> String {
        let name = match self.rule {
            Rule::Human => "Human",
            Rule::Hold => "Hold",
            Rule::FollowerStopper(_) => "FollowerStopper",
            Rule::PiSaturation => "PiSaturation",
            Rule::Proportional { .. } => "Proportional",
            Rule::Idm { .. } => "Idm",
        };
        format!("{name} ({self})")
    }

    /// The action for an AV at speed `v`, behind a leader at `v_lead`, `gap` metres ahead, on a road whose
    /// steps last `dt` and whose AVs accelerate `max_accel` per unit action; a [`Speed::Fraction`] is of
    /// `u_default` (the ring's `v_eq(L)`, the highway's target speed). `state` is this AV's memory, updated.
    /// `None` for [`Rule::Human`] (the simulator drives it as a human).
    #[allow(clippy::too_many_arguments)]
    pub fn action(
        &self,
        state: &mut ControlState,
        dt: f64,
        max_accel: f64,
        v: f64,
        v_lead: f64,
        gap: f64,
        u_default: f64,
    ) -> Option<f64> {
        let a_max = max_accel.max(1e-9);
        // The action that brings the speed to `cmd` in one step, as far as the bound allows.
        let towards = |cmd: f64| ((cmd - v) / (dt * a_max)).clamp(-1.0, 1.0);
        match self.rule {
            Rule::Human => None,
            Rule::Hold => Some(0.0),
            Rule::FollowerStopper(u) => Some(towards(follower_stopper(u.resolve(u_default), v, v_lead, gap))),
            Rule::PiSaturation => Some(towards(pi_saturation(state, dt, v, v_lead, gap))),
            Rule::Proportional { target, gain, headway } => {
                let cmd = proportional_command(target.resolve(u_default), v_lead, gap, a_max, headway);
                Some((gain * (cmd - v) / a_max).clamp(-1.0, 1.0))
            }
            Rule::Idm { headway } => {
                let idm = Idm { headway, ..Idm::default() };
                Some((idm.accel(v, v_lead, gap) / a_max).clamp(-1.0, 1.0))
            }
        }
    }
}

impl fmt::Display for Controller {
    /// The string [`Controller::parse`] reads back as this controller.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.rule {
            Rule::Human => return write!(f, "human"),
            Rule::Hold => return write!(f, "hold"),
            Rule::FollowerStopper(Speed::ROAD) => write!(f, "follower-stopper")?,
            Rule::FollowerStopper(u) => write!(f, "follower-stopper={u}")?,
            Rule::PiSaturation => write!(f, "pi-saturation")?,
            Rule::Proportional { target, gain, headway } => write!(f, "proportional={target},{gain},{headway}")?,
            Rule::Idm { headway } => write!(f, "idm={headway}")?,
        }
        if self.accel != Self::new(self.rule).accel {
            match self.accel {
                None => write!(f, "@av")?,
                Some(a) => write!(f, "@{a}")?,
            }
        }
        Ok(())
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

/// PI with saturation's command speed after this step (see the module documentation); records `v` in the
/// AV's speed history first, as Flow does.
pub fn pi_saturation(state: &mut ControlState, dt: f64, v: f64, v_lead: f64, gap: f64) -> f64 {
    let window = ((PI_WINDOW_S / dt).round() as usize).max(1);
    if state.history.is_empty() {
        // Taking over a moving car: the filter starts from its speed (Flow's starts from 0 at a standstill).
        state.v_cmd = v;
    }
    state.history.push_back(v);
    state.sum += v;
    while state.history.len() > window {
        state.sum -= state.history.pop_front().unwrap_or(0.0);
    }
    let v_avg = state.sum / state.history.len() as f64;
    let v_target = v_avg + PI_V_CATCH * ((gap - PI_G_L) / (PI_G_U - PI_G_L)).clamp(0.0, 1.0);
    let dx_s = (2.0 * (v_lead - v)).max(4.0);
    let alpha = ((gap - dx_s) / PI_GAMMA).clamp(0.0, 1.0);
    let beta = 1.0 - 0.5 * alpha;
    state.v_cmd = beta * (alpha * v_target + (1.0 - alpha) * v_lead) + (1.0 - beta) * state.v_cmd;
    state.v_cmd
}

/// The proportional controller's command speed: the target `u`, capped by the speed from which the AV, with
/// reaction time `headway` and braking at `b`, stops `s0 = 2` m behind a leader at `v_lead` braking as hard.
pub fn proportional_command(u: f64, v_lead: f64, gap: f64, b: f64, headway: f64) -> f64 {
    let guard = if gap.is_finite() {
        safe_follow_speed(gap - PROPORTIONAL_S0, v_lead.max(0.0), b, headway)
    } else {
        f64::INFINITY
    };
    u.min(guard).max(0.0)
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
    fn follower_stopper_steers_in_one_step_within_its_bound() {
        let mut st = ControlState::default();
        let fs = Controller::parse("follower-stopper=0.5x").unwrap();
        // Far behind: towards U = 0.5 · 4 = 2 m/s from 1.9 m/s in one step of 0.2 s at ±3 m/s².
        let u = fs.action(&mut st, 0.2, 3.0, 1.9, 5.0, 100.0, 4.0).unwrap();
        assert!((u - 0.1 / (0.2 * 3.0)).abs() < 1e-12, "{u}");
        // Through ±0.5 m/s² the same wish saturates.
        assert_eq!(fs.action(&mut st, 0.2, 0.5, 4.0, 5.0, 100.0, 4.0), Some(-1.0));
    }

    #[test]
    fn pi_saturation_follows_its_own_average_and_the_leader_when_close() {
        let dt = 0.2;
        // Far from the leader: the command settles at the average speed plus the full catch-up of 1 m/s.
        let mut st = ControlState::default();
        let mut cmd = 0.0;
        for _ in 0..100 {
            cmd = pi_saturation(&mut st, dt, 4.0, 4.0, 50.0);
        }
        assert!((cmd - 5.0).abs() < 1e-9, "{cmd}");
        // Close (gap under max(2 Δv, 4) m): α = 0, β = 1, the command is the leader's speed.
        let mut st = ControlState::default();
        assert_eq!(pi_saturation(&mut st, dt, 4.0, 2.5, 3.0), 2.5);
        // Taking over a car at 4 m/s far behind its leader: the filter starts from 4, not from 0
        // (α = 1, β = 1/2: halfway between 4 and the target 4 + 1).
        let mut st = ControlState::default();
        assert_eq!(pi_saturation(&mut st, dt, 4.0, 4.0, 50.0), 4.5);
        // The average forgets speeds older than 38 s.
        let mut st = ControlState::default();
        for _ in 0..190 {
            pi_saturation(&mut st, dt, 10.0, 0.0, 50.0);
        }
        for _ in 0..190 {
            pi_saturation(&mut st, dt, 2.0, 0.0, 50.0);
        }
        assert_eq!(st.history.len(), 190);
        assert!((st.sum / 190.0 - 2.0).abs() < 1e-9);
        // Half-way in the gap (7 m + 11.5 m): half of the catch-up.
        let mut st = ControlState::default();
        for _ in 0..200 {
            cmd = pi_saturation(&mut st, dt, 3.0, 3.0, 18.5);
        }
        assert!((cmd - 3.5).abs() < 1e-9, "{cmd}");
    }

    #[test]
    fn proportional_goes_to_its_target_when_free_and_is_guarded_when_close() {
        // Free road: the target.
        assert_eq!(proportional_command(4.0, 4.0, f64::INFINITY, 0.5, 2.0), 4.0);
        assert_eq!(proportional_command(4.0, 4.0, 200.0, 0.5, 2.0), 4.0);
        // Inside the standstill gap behind a stopped leader: stop.
        assert_eq!(proportional_command(4.0, 0.0, 1.0, 0.5, 2.0), 0.0);
        // The guard: from the command speed, reaction time and braking at b stop behind a leader braking as hard.
        let (gap, vl, b, t) = (8.0, 1.0, 0.5, 2.0);
        let c = proportional_command(10.0, vl, gap, b, t);
        assert!(c < 10.0);
        assert!((c * t + c * c / (2.0 * b) - (gap - 2.0 + vl * vl / (2.0 * b))).abs() < 1e-9, "{c}");
        // The action is K (v_cmd − v) through the bound, clipped.
        let p = Controller::parse("proportional=4,0.25,2").unwrap();
        let mut st = ControlState::default();
        assert_eq!(p.max_accel(), None, "the road's own bound by default");
        let u = p.action(&mut st, 0.2, 0.5, 3.0, 4.0, 1000.0, 9.0).unwrap();
        assert!((u - 0.25 * 1.0 / 0.5).abs() < 1e-12, "{u}");
        assert_eq!(p.action(&mut st, 0.2, 0.5, 0.0, 4.0, 1000.0, 9.0), Some(1.0));
    }

    #[test]
    fn idm_rule_is_the_humans_idm_with_its_headway_through_the_bound() {
        let mut st = ControlState::default();
        let c = Controller::parse("idm=2").unwrap();
        let want = Idm { headway: 2.0, ..Idm::default() }.accel(3.0, 3.5, 12.0);
        let u = c.action(&mut st, 0.2, 0.5, 3.0, 3.5, 12.0, 4.0).unwrap();
        assert!((u - (want / 0.5).clamp(-1.0, 1.0)).abs() < 1e-12);
        // Far too close: full braking, clipped to the bound.
        assert_eq!(c.action(&mut st, 0.2, 0.5, 5.0, 0.0, 1.0, 4.0), Some(-1.0));
        // The humans' own headway by default.
        assert_eq!(Controller::parse("idm").unwrap().rule, Rule::Idm { headway: 1.0 });
    }

    #[test]
    fn parse_names() {
        assert_eq!(Controller::parse("human"), Ok(Controller::new(Rule::Human)));
        assert_eq!(Controller::parse("hold").unwrap().rule, Rule::Hold);
        assert_eq!(Controller::parse("follower-stopper=4.5").unwrap().rule, Rule::FollowerStopper(Speed::Mps(4.5)));
        assert!(Controller::parse("nope").unwrap_err().contains("unknown `nope`"));
        for bad in ["nan", "NaN", "-1", "inf", "-inf", "1e999", "", "x", "-0.5x", "nanx"] {
            assert!(Controller::parse(&format!("follower-stopper={bad}")).is_err(), "{bad}");
        }
        assert_eq!(Controller::parse("follower-stopper=0").unwrap().rule, Rule::FollowerStopper(Speed::Mps(0.0)));
        assert_eq!(
            Controller::parse("follower-stopper=0.85x").unwrap().rule,
            Rule::FollowerStopper(Speed::Fraction(0.85))
        );
        // Bounds: the FollowerStopper's own ±3 by default, `@av` the road's, `@A` an override.
        assert_eq!(Controller::parse("follower-stopper").unwrap().max_accel(), Some(FOLLOWER_STOPPER_MAX_ACCEL));
        assert_eq!(Controller::parse("follower-stopper@av").unwrap().max_accel(), None);
        assert_eq!(Controller::parse("follower-stopper=3@1.5").unwrap().max_accel(), Some(1.5));
        assert_eq!(Controller::parse("pi-saturation").unwrap().max_accel(), None);
        assert_eq!(Controller::parse("pi-saturation@3").unwrap().max_accel(), Some(3.0));
        for bad in ["human@av", "hold@3", "follower-stopper@0", "follower-stopper@-1", "pi-saturation@nan", "idm@"] {
            assert!(Controller::parse(bad).is_err(), "{bad}");
        }
        // Parameters.
        assert_eq!(
            Controller::parse("proportional=0.9x,1,3").unwrap().rule,
            Rule::Proportional { target: Speed::Fraction(0.9), gain: 1.0, headway: 3.0 }
        );
        assert_eq!(
            Controller::parse("proportional").unwrap().rule,
            Rule::Proportional { target: Speed::ROAD, gain: 0.5, headway: 2.0 }
        );
        for bad in ["proportional=1,0", "proportional=1,1,-2", "proportional=1,1,1,1", "proportional=", "idm=0"] {
            assert!(Controller::parse(bad).is_err(), "{bad}");
        }
        for bad in ["human=1", "hold=0", "pi-saturation=3"] {
            assert!(Controller::parse(bad).unwrap_err().contains("no parameters"), "{bad}");
        }
    }

    #[test]
    fn display_reads_back() {
        for s in [
            "human",
            "hold",
            "follower-stopper",
            "follower-stopper=4.5",
            "follower-stopper=0.8x@av",
            "follower-stopper@av",
            "pi-saturation",
            "pi-saturation@3",
            "proportional",
            "proportional=0.9x,1,3@av",
            "proportional=4,0.5,2@1.5",
            "idm=2.5",
        ] {
            let c = Controller::parse(s).unwrap();
            assert_eq!(Controller::parse(&c.to_string()), Ok(c), "{s} -> {c}");
        }
        assert_eq!(Controller::parse("follower-stopper=0.8x@av").unwrap().to_string(), "follower-stopper=0.8x@av");
        assert_eq!(Controller::parse("follower-stopper@3").unwrap().to_string(), "follower-stopper");
        assert!(Controller::parse("follower-stopper").unwrap().label().starts_with("FollowerStopper"));
    }
}
