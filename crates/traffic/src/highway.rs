//! The Highway (`docs/reference/traffic.md` §2, this project's version §6), many roads at once.
//!
//! One lane: `length` metres of road at `speed_limit` followed by a *ghost edge* of `ghost_length` metres at
//! `end_speed`, the downstream bottleneck that makes the stop-and-go waves. Vehicles (5 m) enter at the start
//! from two evenly spaced inflows, humans at `inflow · (1 − av_share)` and AVs at `inflow · av_share` vehicles
//! per hour (each rounded down, as Flow does), at `depart_speed`, and leave when their front passes the end of
//! the ghost edge. A vehicle whose departure time has come waits (in order) until its insertion is safe, as
//! SUMO delays it: the gap to the last vehicle on the road must be at least `min_gap` and `depart_speed` at most
//! the speed from which it could still stop behind that vehicle if it braked at `insert_decel` (SUMO's
//! `maximumSafeFollowSpeed` test, with reaction time `insert_tau`).
//!
//! Vehicles never pass on one lane, so a road's vehicles are stored downstream first: vehicle `k` follows
//! vehicle `k − 1`, and vehicle 0 has a free road ahead. Positions are the fronts' distances from the start.
//!
//! One environment step of `dt` (Flow's order, §4.1–§4.2):
//! 1. every vehicle's acceleration: humans (and AVs that hold no control slot) the IDM plus noise
//!    (`√dt · N(0, σ)` or `N(0, σ)`); a controlled AV `max_accel · clip(u, −1, 1)` with the low-speed shift of the
//!    ring ([`crate::ring::av_accel`]), `u` its action or, with [`AvAction::IdmResidual`], its action added to
//!    the noise-free IDM acceleration over `max_accel`;
//! 2. Flow's failsafes on every vehicle, in this order: `obey_speed_limit` (`a ≤ (limit − v)/dt`, the limit of
//!    the edge the front is on), `safe_velocity` (`v + a dt ≤ 2 h/dt + v_lead − v`), `feasible_accel`
//!    (`a ∈ [−max_decel, max_accel_feasible]`), each a switch;
//! 3. the ballistic update `v' = v + gain (max(v + a dt, 0) − v)`, `x' = x + dt (v + v')/2` for every vehicle,
//!    a controlled AV's `v'` first capped by SUMO's safe speed ([`HighwayParams::av_safe_speed_cap`]);
//! 4. vehicles past the end leave; a collision (some gap < 0) ends the episode and is counted. Flow's failsafes
//!    alone do not rule collisions out: `feasible_accel` bounds the braking after `safe_velocity` asked for
//!    more, so without the safe-speed cap an AV closing on a queue can still hit it;
//! 5. waiting vehicles are inserted while it is safe.
//!
//! Control range `[control_min, control_max]`: AVs join a queue when their front passes `control_min` and are
//! admitted in that order (downstream first) into `num_rl` control slots as slots free up; an AV leaves its slot
//! (and later slots move up, as h-baselines' list does) when it passes `control_max` or leaves the road. Action
//! `k` drives slot `k`'s AV; actions for empty slots are ignored.
//!
//! Reward (per step): `0.1 · mean(v)²` over the vehicles in the control range (0 when it is empty), the optional
//! −5 per controlled AV at `v ≤ 1` and `−Σ a²` over controlled AVs; 0 after a collision.
//!
//! Observation per slot: `[v / speed_scale, v_lead / speed_scale, min(gap / headway_scale, 5)]` of its AV
//! (zeros for an empty slot; for an AV with a free road ahead, its own speed and the cap 5), `frames` frames
//! newest first, one every `frame_every` steps, as on the ring.
//!
//! Start: an empty road; the warm-up (`warmup` steps, AVs driving as humans, not part of the episode) fills it.
//! Not modelled: SUMO's per-vehicle speed factors (Flow's SUMO draws `normc(1, 0.1, 0.2, 2)`; here every driver
//! has factor 1, which is also what the SUMO comparison sets), lane changes (one lane) and the 0.1 m junctions.

use std::collections::VecDeque;

use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use hacesak_env::{Rng, make_rng, row, row_mut};

use crate::idm::Idm;
use hacesak_env::decl::{Param, param};

use crate::ring::{NoiseScaling, SUMO_IDM, StepInfo, av_accel};
use crate::{InvalidValue, bad};

/// What a controlled AV's action `u ∈ [−1, 1]` means (`env.highway.av_action`). Either way the commanded
/// acceleration lies in `±max_accel` (with the ring's low-speed shift, [`crate::ring::av_accel`]) and Flow's
/// failsafes and the safe-speed cap follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AvAction {
    /// `max_accel · u` (`"accel"`, h-baselines'): an AV whose policy outputs 0 holds its speed, also after
    /// the cap has braked it, so an untrained policy jams the road (`docs/research/traffic-formulation.md`).
    #[default]
    Accel,
    /// `max_accel · clip(a_IDM / max_accel + u, −1, 1)` (`"idm-residual"`): `u` corrects the noise-free IDM
    /// acceleration `a_IDM` of a human in the AV's place, so an output of 0 drives as a human bounded by
    /// `±max_accel` does. A formulation option of issue 17's search, not h-baselines'.
    IdmResidual,
}

/// Parameters of a highway. (The struct accepts unknown keys so that [`crate::highway_task::HighwayTaskParams`]
/// can flatten it; the run configuration rejects unknown keys.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HighwayParams {
    /// Length of the road before the ghost edge (m).
    pub length: f64,
    /// Speed limit on it (m/s).
    pub speed_limit: f64,
    /// Length of the ghost edge (m).
    pub ghost_length: f64,
    /// Speed limit on the ghost edge (m/s): the downstream bottleneck.
    pub end_speed: f64,
    /// Vehicles per hour entering, humans and AVs together.
    pub inflow: f64,
    /// Share of the inflow that is automated (`p`).
    pub av_share: f64,
    /// Speed at which vehicles enter (m/s).
    pub depart_speed: f64,
    /// Smallest gap at insertion (m).
    pub min_gap: f64,
    /// Braking assumed by the insertion test (m/s²).
    pub insert_decel: f64,
    /// Reaction time assumed by the insertion test (s).
    pub insert_tau: f64,
    /// Vehicle length (m).
    pub vehicle_length: f64,
    /// The humans' driver model.
    pub idm: Idm,
    /// Acceleration noise σ (m/s²).
    pub noise: f64,
    /// How the noise scales with `dt`.
    pub noise_scaling: NoiseScaling,
    /// Environment step (s).
    pub dt: f64,
    /// Warm-up steps (AVs drive as humans; not part of the episode).
    pub warmup: usize,
    /// Steps per episode after the warm-up.
    pub horizon: usize,
    /// AV acceleration per unit action (m/s²).
    pub max_accel: f64,
    /// Start of the control range (m).
    pub control_min: f64,
    /// End of the control range (m).
    pub control_max: f64,
    /// Control slots (AVs driven by actions at once).
    pub num_rl: usize,
    /// Flow's `obey_speed_limit` failsafe.
    pub obey_speed_limit: bool,
    /// Flow's `safe_velocity` failsafe.
    pub safe_velocity: bool,
    /// Flow's `feasible_accel` failsafe.
    pub feasible_accel: bool,
    /// Its deceleration bound (m/s²).
    pub max_decel: f64,
    /// Its acceleration bound (m/s²).
    pub max_accel_feasible: f64,
    /// The share of a commanded speed change that takes effect (200/201 reproduces SUMO's `slowDown`, see
    /// [`crate::ring::RingParams::command_gain`]).
    pub command_gain: f64,
    /// SUMO's safe-speed cap (speed mode 25, Flow's default; see [`crate::ring::RingParams::safe_speed_cap`])
    /// on the controlled AVs: their new speed is at most `max(0, v + dt · a_SUMO)` with SUMO's IDM
    /// ([`crate::ring::SUMO_IDM`]) on the same gap. The humans run speed mode 12 (no cap) as h-baselines sets
    /// them; the reference names no speed mode for the AVs, so this is a choice: without the cap (false) Flow's
    /// failsafes alone let an AV on random actions collide within about 60 steps.
    pub av_safe_speed_cap: bool,
    /// What a controlled AV's action means ([`AvAction`]): its acceleration (the default, h-baselines'), or a
    /// correction to the acceleration a human driver would take in its place.
    pub av_action: AvAction,
    /// −5 per controlled AV at speed ≤ 1 m/s.
    pub stop_penalty: bool,
    /// −Σ a² over controlled AVs.
    pub accel_penalty: bool,
    /// Observation: speeds are divided by this.
    pub speed_scale: f64,
    /// Observation: gaps are divided by this (and capped at 5).
    pub headway_scale: f64,
    /// Observation frames per slot.
    pub frames: usize,
    /// Steps between observation frames.
    pub frame_every: usize,
}

/// The rows of a highway's parameters (`env.highway.*` beside the task's, the configuration reference), the
/// driver model's ([`crate::idm::PARAMS`]) aside: the bounds [`HighwayParams::validate`] checks and what each
/// means.
pub const PARAMS: [Param; 34] = [
    param("length", "> 0, m; with `ghost_length` at most 10⁷", "the road before the ghost edge"),
    param("speed_limit", "> 0, m/s", "the speed limit on it"),
    param("ghost_length", "> 0, m", "the length of the ghost edge"),
    param("end_speed", "> 0, m/s", "the speed limit on the ghost edge: the downstream bottleneck"),
    param("inflow", "0 to 36 000 per hour", "vehicles entering per hour, humans and AVs together"),
    param("av_share", "0 to 1", "the share of the inflow that is automated, `p`"),
    param("depart_speed", "≥ 0, m/s", "the speed at which vehicles enter"),
    param("min_gap", "≥ 0, m", "the smallest gap at insertion"),
    param("insert_decel", "> 0, m/s²", "the braking the insertion test assumes"),
    param("insert_tau", "≥ 0, s", "the reaction time the insertion test assumes"),
    param("vehicle_length", "> 0, m", "the length of a vehicle"),
    param("noise", "≥ 0, m/s²", "`σ` of the humans' acceleration noise"),
    param("noise_scaling", "`sqrt-dt` or `per-step`", "the noise as `√dt·N(0, σ)` (Flow) or `N(0, σ)` per step"),
    param("dt", "10⁻³ to 10, s", "the environment step"),
    param("warmup", "0 to 10⁶", "steps before the episode, the AVs driving as humans"),
    param("horizon", "1 to 10⁶", "steps per episode after the warm-up"),
    param("max_accel", "≥ 0, m/s²", "an AV's acceleration per unit action"),
    param("control_min", "0 to below `control_max`, m", "the start of the control range"),
    param("control_max", "above `control_min`, to the road's end, m", "the end of the control range"),
    param("num_rl", "at least 1", "control slots: AVs driven by actions at once"),
    param("obey_speed_limit", "true or false", "Flow's `obey_speed_limit` failsafe"),
    param("safe_velocity", "true or false", "Flow's `safe_velocity` failsafe"),
    param("feasible_accel", "true or false", "Flow's `feasible_accel` failsafe"),
    param("max_decel", "> 0, m/s²", "its deceleration bound"),
    param("max_accel_feasible", "> 0, m/s²", "its acceleration bound"),
    param("command_gain", "(0, 1]", "the share of a commanded speed change that takes effect (200/201: SUMO's)"),
    param("av_safe_speed_cap", "true or false", "SUMO's safe-speed cap on the controlled AVs"),
    param("av_action", "`accel` or `idm-residual`", "an action is the AV's acceleration, or a correction to a human's"),
    param("stop_penalty", "true or false", "−5 per controlled AV at a speed of at most 1 m/s"),
    param("accel_penalty", "true or false", "−Σ a² over the controlled AVs"),
    param("speed_scale", "> 0", "observed speeds are divided by this"),
    param("headway_scale", "> 0", "observed gaps are divided by this (and capped at 5)"),
    param("frames", "1 to 1 000", "observation frames per slot, newest first"),
    param("frame_every", "1 to 10⁶", "steps between observation frames"),
];

impl Default for HighwayParams {
    /// The canonical highway of `docs/reference/traffic.md` §6: a862042 (p = 1/22, 5 slots, one simulation step per
    /// environment step) with the report's warm-up and horizon, dt 0.4.
    fn default() -> Self {
        Self {
            length: 2500.0,
            speed_limit: 30.0,
            ghost_length: 300.0,
            end_speed: 6.0,
            inflow: 2215.0,
            av_share: 1.0 / 22.0,
            depart_speed: 24.1,
            min_gap: 0.5,
            insert_decel: 4.5,
            insert_tau: 1.0,
            vehicle_length: 5.0,
            idm: Idm::default(),
            noise: 0.3,
            noise_scaling: NoiseScaling::SqrtDt,
            dt: 0.4,
            warmup: 1000,
            horizon: 1000,
            max_accel: 0.5,
            control_min: 500.0,
            control_max: 2300.0,
            num_rl: 5,
            obey_speed_limit: true,
            safe_velocity: true,
            feasible_accel: true,
            max_decel: 4.5,
            max_accel_feasible: 2.6,
            command_gain: 1.0,
            av_safe_speed_cap: true,
            av_action: AvAction::Accel,
            stop_penalty: false,
            accel_penalty: false,
            speed_scale: 1.0,
            headway_scale: 20.0,
            frames: 5,
            frame_every: 1,
        }
    }
}

impl HighwayParams {
    /// Range checks, naming the parameter (`highway.KEY`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        for (k, v) in [
            ("length", self.length),
            ("speed_limit", self.speed_limit),
            ("ghost_length", self.ghost_length),
            ("end_speed", self.end_speed),
            ("vehicle_length", self.vehicle_length),
            ("dt", self.dt),
            ("insert_decel", self.insert_decel),
            ("max_decel", self.max_decel),
            ("max_accel_feasible", self.max_accel_feasible),
            ("speed_scale", self.speed_scale),
            ("headway_scale", self.headway_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("highway.{k}"), format!("{v} must be positive")));
            }
        }
        for (k, v) in [
            ("inflow", self.inflow),
            ("depart_speed", self.depart_speed),
            ("min_gap", self.min_gap),
            ("insert_tau", self.insert_tau),
            ("noise", self.noise),
            ("max_accel", self.max_accel),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(&format!("highway.{k}"), format!("{v} must be non-negative")));
            }
        }
        if !(self.av_share.is_finite() && (0.0..=1.0).contains(&self.av_share)) {
            return Err(bad("highway.av_share", format!("{} must be in [0, 1]", self.av_share)));
        }
        if self.inflow > 36_000.0 {
            return Err(bad("highway.inflow", format!("{} vehicles per hour is more than one per 0.1 s", self.inflow)));
        }
        let end = self.length + self.ghost_length;
        if end > crate::MAX_ROAD_LENGTH {
            return Err(bad(
                "highway.length",
                format!(
                    "{} m with a ghost edge of {} m is more than the limit {} m",
                    self.length,
                    self.ghost_length,
                    crate::MAX_ROAD_LENGTH
                ),
            ));
        }
        // Each bound's own range names it; their order names the lower one (the configuration names the key
        // the user wrote, if that is the other).
        let key = if !(self.control_min.is_finite() && self.control_min >= 0.0) {
            Some("highway.control_min")
        } else if !(self.control_max.is_finite() && self.control_max <= end) {
            Some("highway.control_max")
        } else if self.control_min >= self.control_max {
            Some("highway.control_min")
        } else {
            None
        };
        if let Some(key) = key {
            return Err(bad(
                key,
                format!(
                    "need 0 ≤ control_min < control_max ≤ {end} (the road's end), got {} and {}",
                    self.control_min, self.control_max
                ),
            ));
        }
        if !(self.command_gain.is_finite() && self.command_gain > 0.0 && self.command_gain <= 1.0) {
            return Err(bad("highway.command_gain", format!("{} must be in (0, 1]", self.command_gain)));
        }
        crate::check_dt("highway", self.dt)?;
        crate::check_steps("highway", self.horizon, self.warmup, self.frames, self.frame_every)?;
        self.idm.validate("highway.idm")
    }

    /// Where the road ends (m): vehicles leave past it.
    pub fn end(&self) -> f64 {
        self.length + self.ghost_length
    }

    /// Observation values per slot.
    pub fn obs_per_slot(&self) -> usize {
        3 * self.frames
    }

    /// Seconds between departures of (humans, AVs); infinite for a flow of 0.
    pub fn periods(&self) -> (f64, f64) {
        let humans = (self.inflow * (1.0 - self.av_share)).floor();
        let avs = (self.inflow * self.av_share).floor();
        let period = |q: f64| if q > 0.0 { 3600.0 / q } else { f64::INFINITY };
        (period(humans), period(avs))
    }

    /// The speed limit at position `x`.
    #[inline]
    pub fn limit_at(&self, x: f64) -> f64 {
        if x < self.length { self.speed_limit } else { self.end_speed }
    }

    /// Whether position `x` is in the control range.
    #[inline]
    pub fn in_control(&self, x: f64) -> bool {
        (self.control_min..=self.control_max).contains(&x)
    }
}

/// An AV's place in the control-range bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AvState {
    /// Upstream of the control range (or a human).
    Before,
    /// Waiting for a slot.
    Queued,
    /// In a slot.
    Slot,
    /// Done with control for good.
    Removed,
}

/// One road's vehicles, downstream first, and its bookkeeping.
#[derive(Debug, Clone)]
struct Road {
    x: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    id: Vec<u64>,
    av: Vec<bool>,
    state: Vec<AvState>,
    /// Scratch: new speeds.
    vnew: Vec<f64>,
    /// Scratch: each vehicle's control slot (`usize::MAX`: none).
    slot_of: Vec<usize>,
    /// Steps since the reset, warm-up included.
    t: u64,
    /// Steps of the episode (after the warm-up).
    steps: usize,
    next_human: f64,
    next_av: f64,
    /// Vehicles whose departure time has come, in order (`true`: an AV).
    waiting: VecDeque<bool>,
    next_id: u64,
    /// Control slots: vehicle ids.
    slots: Vec<u64>,
    queue: VecDeque<u64>,
    /// `num_rl × frames × 3`, newest frame first.
    hist: Vec<f64>,
    info: StepInfo,
    /// (mean speed, speed std, vehicles) in the control range, as of the last change of the road.
    stats: (f64, f64, usize),
    collisions: u64,
    exited: u64,
    rng: Rng,
}

impl Road {
    fn new(p: &HighwayParams, rng: Rng) -> Self {
        Self {
            x: Vec::new(),
            v: Vec::new(),
            a: Vec::new(),
            id: Vec::new(),
            av: Vec::new(),
            state: Vec::new(),
            vnew: Vec::new(),
            slot_of: Vec::new(),
            t: 0,
            steps: 0,
            next_human: 0.0,
            next_av: 0.0,
            waiting: VecDeque::new(),
            next_id: 0,
            slots: Vec::new(),
            queue: VecDeque::new(),
            hist: vec![0.0; p.num_rl * p.obs_per_slot()],
            info: StepInfo::default(),
            stats: (0.0, 0.0, 0),
            collisions: 0,
            exited: 0,
            rng,
        }
    }

    fn clear(&mut self, p: &HighwayParams) {
        for v in [&mut self.x, &mut self.v, &mut self.a, &mut self.vnew] {
            v.clear();
        }
        self.id.clear();
        self.av.clear();
        self.state.clear();
        self.t = 0;
        self.steps = 0;
        let (ph, pa) = p.periods();
        // SUMO's flows depart at begin + i · period, the first at t = 0.
        self.next_human = if ph.is_finite() { 0.0 } else { f64::INFINITY };
        self.next_av = if pa.is_finite() { 0.0 } else { f64::INFINITY };
        self.waiting.clear();
        self.next_id = 0;
        self.slots.clear();
        self.queue.clear();
        self.hist.fill(0.0);
        self.info = StepInfo::default();
        // Vehicles due at t = 0 are inserted at once.
        self.insert(p);
        self.stats = self.control_stats(p);
    }

    fn index_of(&self, id: u64) -> Option<usize> {
        // Vehicles never pass and enter upstream with increasing ids, so the list is sorted by id.
        self.id.binary_search(&id).ok()
    }

    /// One step; `actions` (one per slot) is `None` in the warm-up or for all-human driving.
    fn step(&mut self, p: &HighwayParams, actions: Option<&[f64]>) -> StepInfo {
        let n = self.x.len();
        let sd = match p.noise_scaling {
            NoiseScaling::SqrtDt => p.noise * p.dt.sqrt(),
            NoiseScaling::PerStep => p.noise,
        };
        let normal = Normal::new(0.0, sd.max(1e-300)).expect("a finite non-negative std");
        let mut penalty = 0.0;
        self.assign_slots(n, actions.is_some());
        self.a.resize(n, 0.0);
        self.vnew.resize(n, 0.0);
        for i in 0..n {
            self.vnew[i] = self.commanded_speed(i, p, actions, sd, &normal, &mut penalty);
        }
        for i in 0..n {
            let v2 = self.vnew[i];
            self.x[i] += p.dt * 0.5 * (self.v[i] + v2);
            self.a[i] = (v2 - self.v[i]) / p.dt;
            self.v[i] = v2;
        }
        self.t += 1;
        let collision = (1..n).any(|i| self.gap(i, p) < 0.0);
        self.leave_past_end(p);
        self.insert(p);
        self.control_bookkeeping(p);
        self.stats = self.control_stats(p);
        let reward = if collision { 0.0 } else { 0.1 * self.stats.0 * self.stats.0 + penalty };
        StepInfo { reward, done: collision, collision }
    }

    /// Which slot each of the `n` vehicles holds (only `with_actions`: in the warm-up every AV drives as a
    /// human), into `slot_of` (`usize::MAX` for none).
    fn assign_slots(&mut self, n: usize, with_actions: bool) {
        self.slot_of.clear();
        self.slot_of.resize(n, usize::MAX);
        if with_actions {
            for k in 0..self.slots.len() {
                if let Some(i) = self.index_of(self.slots[k]) {
                    self.slot_of[i] = k;
                }
            }
        }
    }

    /// Vehicle `i`'s speed after this step: its AV action or the IDM with noise of std `sd` (drawn from
    /// `normal`, only when `sd > 0`), then the speed limit, the safe velocity, the feasible acceleration and
    /// the command gain; adds the AVs' stop and acceleration penalties to `penalty`.
    #[inline]
    fn commanded_speed(
        &mut self,
        i: usize,
        p: &HighwayParams,
        actions: Option<&[f64]>,
        sd: f64,
        normal: &Normal<f64>,
        penalty: &mut f64,
    ) -> f64 {
        let (v, x) = (self.v[i], self.x[i]);
        let (v_lead, h) = if i == 0 { (v, f64::INFINITY) } else { (self.v[i - 1], self.gap(i, p)) };
        let slot = (self.slot_of[i] != usize::MAX).then_some(self.slot_of[i]);
        let mut a = match (slot, actions) {
            (Some(k), Some(u)) => {
                let mut u = u.get(k).copied().unwrap_or(0.0);
                if p.av_action == AvAction::IdmResidual {
                    u = (p.idm.accel(v, v_lead, h.min(1e9)) / p.max_accel + u.clamp(-1.0, 1.0)).clamp(-1.0, 1.0);
                }
                let a = av_accel(u, v, p.max_accel, p.dt);
                if p.stop_penalty && v <= 1.0 {
                    *penalty -= 5.0;
                }
                a
            }
            _ => {
                let noise = if sd > 0.0 { normal.sample(&mut self.rng) } else { 0.0 };
                p.idm.accel(v, v_lead, h.min(1e9)) + noise
            }
        };
        if p.obey_speed_limit {
            let limit = p.limit_at(x);
            if v + a * p.dt > limit {
                a = if limit > 0.0 { (limit - v) / p.dt } else { -v / p.dt };
            }
        }
        if p.safe_velocity && i > 0 {
            let v_safe = 2.0 * h / p.dt + v_lead - v;
            if v + a * p.dt > v_safe {
                a = if v_safe > 0.0 { (v_safe - v) / p.dt } else { -v / p.dt };
            }
        }
        if p.feasible_accel {
            a = a.clamp(-p.max_decel, p.max_accel_feasible);
        }
        if slot.is_some() && p.accel_penalty {
            *penalty -= a * a;
        }
        let target = (v + a * p.dt).max(0.0);
        let mut v2 = if p.command_gain == 1.0 { target } else { v + p.command_gain * (target - v) };
        if slot.is_some() && p.av_safe_speed_cap {
            v2 = v2.min((v + p.dt * SUMO_IDM.accel(v, v_lead, h.min(1e9))).max(0.0));
        }
        v2
    }

    /// The vehicles past the end leave (the leading ones: vehicles never pass), with their slots and places
    /// in the queue.
    fn leave_past_end(&mut self, p: &HighwayParams) {
        let gone = self.x.iter().take_while(|&&x| x > p.end()).count();
        if gone > 0 {
            for k in 0..gone {
                if self.av[k] {
                    let id = self.id[k];
                    self.slots.retain(|&s| s != id);
                    self.queue.retain(|&s| s != id);
                }
            }
            self.x.drain(..gone);
            self.v.drain(..gone);
            self.a.drain(..gone);
            self.id.drain(..gone);
            self.av.drain(..gone);
            self.state.drain(..gone);
            self.exited += gone as u64;
        }
    }

    /// The bumper-to-bumper gap of vehicle `i ≥ 1` to its leader.
    #[inline]
    fn gap(&self, i: usize, p: &HighwayParams) -> f64 {
        self.x[i - 1] - self.x[i] - p.vehicle_length
    }

    /// Mean and (population) standard deviation of the speeds in the control range, and how many there are.
    fn control_stats(&self, p: &HighwayParams) -> (f64, f64, usize) {
        let (mut n, mut s, mut s2) = (0usize, 0.0, 0.0);
        for (x, v) in self.x.iter().zip(&self.v) {
            if p.in_control(*x) {
                n += 1;
                s += v;
                s2 += v * v;
            }
        }
        if n == 0 {
            return (0.0, 0.0, 0);
        }
        let m = s / n as f64;
        (m, (s2 / n as f64 - m * m).max(0.0).sqrt(), n)
    }

    fn insert(&mut self, p: &HighwayParams) {
        let now = self.t as f64 * p.dt + 1e-9;
        let (ph, pa) = p.periods();
        while self.next_human <= now || self.next_av <= now {
            // Departures in time order (humans first on a tie, as their flow is defined first).
            if self.next_human <= self.next_av {
                self.waiting.push_back(false);
                self.next_human += ph;
            } else {
                self.waiting.push_back(true);
                self.next_av += pa;
            }
        }
        while let Some(&is_av) = self.waiting.front() {
            let x_new = p.vehicle_length;
            if let Some(&x_last) = self.x.last() {
                let g = x_last - p.vehicle_length - x_new;
                let v_l = *self.v.last().unwrap_or(&0.0);
                if g < p.min_gap || p.depart_speed > safe_follow_speed(g, v_l, p.insert_decel, p.insert_tau) {
                    break;
                }
            }
            self.waiting.pop_front();
            self.x.push(x_new);
            self.v.push(p.depart_speed);
            self.a.push(0.0);
            self.id.push(self.next_id);
            self.av.push(is_av);
            self.state.push(AvState::Before);
            self.next_id += 1;
        }
    }

    fn control_bookkeeping(&mut self, p: &HighwayParams) {
        // AVs passing the start of the range queue up, downstream first (the list's order).
        for i in 0..self.x.len() {
            if !self.av[i] {
                continue;
            }
            match self.state[i] {
                AvState::Before if self.x[i] >= p.control_min => {
                    self.state[i] = AvState::Queued;
                    self.queue.push_back(self.id[i]);
                }
                AvState::Slot if self.x[i] > p.control_max => {
                    self.state[i] = AvState::Removed;
                    let id = self.id[i];
                    self.slots.retain(|&s| s != id);
                }
                AvState::Queued if self.x[i] > p.control_max => {
                    self.state[i] = AvState::Removed;
                    let id = self.id[i];
                    self.queue.retain(|&s| s != id);
                }
                _ => {}
            }
        }
        while self.slots.len() < p.num_rl
            && let Some(id) = self.queue.pop_front()
        {
            if let Some(i) = self.index_of(id) {
                self.state[i] = AvState::Slot;
                self.slots.push(id);
            }
        }
    }

    /// What slot `k`'s AV sees: its speed, its leader's speed and the gap (`None` for an empty slot). With a
    /// free road ahead the leader is taken to drive at the AV's own speed, infinitely far away.
    fn slot_view(&self, k: usize, p: &HighwayParams) -> Option<SlotView> {
        let i = self.slots.get(k).and_then(|&id| self.index_of(id))?;
        let v = self.v[i];
        let (v_lead, gap) = if i == 0 { (v, f64::INFINITY) } else { (self.v[i - 1], self.gap(i, p)) };
        Some(SlotView { v, v_lead, gap })
    }

    fn record_frame(&mut self, p: &HighwayParams) {
        let per = p.obs_per_slot();
        for k in 0..p.num_rl {
            let view = self.slot_view(k, p);
            let f = row_mut(&mut self.hist, k, per);
            f.copy_within(0..per - 3, 3);
            match view {
                Some(s) => {
                    f[0] = s.v / p.speed_scale;
                    f[1] = s.v_lead / p.speed_scale;
                    f[2] = (s.gap / p.headway_scale).min(5.0);
                }
                None => f[..3].fill(0.0),
            }
        }
    }
}

/// What the AV in a control slot sees ([`Highways::slot`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotView {
    /// Its speed (m/s).
    pub v: f64,
    /// Its leader's speed (m/s); its own with a free road ahead.
    pub v_lead: f64,
    /// The bumper-to-bumper gap to its leader (m); infinite with a free road ahead.
    pub gap: f64,
}

/// The largest speed from which a follower with reaction time `tau`, braking at `b`, stops behind a leader at
/// `v_lead`, `gap` metres ahead, that brakes at `b` too: the largest `v` with `v τ + v²/(2b) ≤ gap + v_lead²/(2b)`.
pub fn safe_follow_speed(gap: f64, v_lead: f64, b: f64, tau: f64) -> f64 {
    let room = gap.max(0.0) + v_lead * v_lead / (2.0 * b);
    b * (-tau + (tau * tau + 2.0 * room / b).sqrt())
}

/// `R` highways advanced together, each with its own vehicles in structure-of-arrays layout (positions, speeds,
/// accelerations, ids, types), stepped in parallel across roads.
pub struct Highways {
    p: HighwayParams,
    roads: Vec<Road>,
    pool: Option<rayon::ThreadPool>,
}

impl Highways {
    /// `roads` highways; road `r` draws from `make_rng(seed, stream, r)`. `threads > 1` steps them in parallel.
    /// Call [`Highways::reset`] before stepping.
    pub fn new(p: HighwayParams, roads: usize, seed: u64, stream: u64, threads: usize) -> Result<Self, InvalidValue> {
        p.validate()?;
        if roads == 0 {
            return Err(bad("roads", "at least one road"));
        }
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| bad("threads", e.to_string()))?,
            )
        } else {
            None
        };
        let roads = (0..roads).map(|r| Road::new(&p, make_rng(seed, stream, r as u64))).collect();
        Ok(Self { p, roads, pool })
    }

    /// The parameters every road of the batch runs with.
    pub fn params(&self) -> &HighwayParams {
        &self.p
    }

    /// The number of roads.
    pub fn len(&self) -> usize {
        self.roads.len()
    }

    /// Always false: there is at least one road.
    pub fn is_empty(&self) -> bool {
        self.roads.is_empty()
    }

    /// Replaces road `r`'s random stream with a fresh one from `seed`.
    pub fn reseed(&mut self, r: usize, seed: u64) {
        self.roads[r].rng = make_rng(seed, 0, 0);
    }

    /// Empties road `r` and runs the warm-up (AVs as humans), which fills it from the inflow.
    pub fn reset(&mut self, r: usize) {
        let (p, road) = (&self.p, &mut self.roads[r]);
        road.clear(p);
        for _ in 0..p.warmup {
            if road.step(p, None).collision {
                road.collisions += 1;
                break;
            }
        }
        road.steps = 0;
        road.info = StepInfo::default();
        road.hist.fill(0.0);
        road.record_frame(p);
    }

    /// Advances every road whose episode is not done by one step; `actions` holds `num_rl` values per road.
    pub fn step(&mut self, actions: &[f64]) {
        assert_eq!(actions.len(), self.len() * self.p.num_rl, "one action per slot per road");
        self.advance(Some(actions));
    }

    /// Advances every road by one step with every AV driving as a human.
    pub fn step_as_humans(&mut self) {
        self.advance(None);
    }

    fn advance(&mut self, actions: Option<&[f64]>) {
        let (p, k) = (&self.p, self.p.num_rl);
        let one = |r: usize, road: &mut Road| {
            if road.info.done {
                return;
            }
            let mut s = road.step(p, actions.map(|a| row(a, r, k)));
            road.steps += 1;
            if s.collision {
                road.collisions += 1;
            }
            s.done = s.collision || road.steps >= p.horizon;
            road.info = s;
            if road.steps.is_multiple_of(p.frame_every) || s.done {
                road.record_frame(p);
            }
        };
        match &self.pool {
            Some(pool) => pool.install(|| self.roads.par_iter_mut().enumerate().for_each(|(r, road)| one(r, road))),
            None => self.roads.iter_mut().enumerate().for_each(|(r, road)| one(r, road)),
        }
    }

    /// Positions (m, fronts, downstream first) of road `r`'s vehicles.
    pub fn positions(&self, r: usize) -> &[f64] {
        &self.roads[r].x
    }

    /// Speeds (m/s) of road `r`'s vehicles.
    pub fn speeds(&self, r: usize) -> &[f64] {
        &self.roads[r].v
    }

    /// Accelerations (m/s²) applied in road `r`'s last step (0 for a vehicle inserted after it).
    pub fn accels(&self, r: usize) -> &[f64] {
        &self.roads[r].a
    }

    /// Ids of road `r`'s vehicles (numbered in order of entry from 0 at each reset).
    pub fn ids(&self, r: usize) -> &[u64] {
        &self.roads[r].id
    }

    /// Which of road `r`'s vehicles are AVs.
    pub fn is_av(&self, r: usize) -> &[bool] {
        &self.roads[r].av
    }

    /// The ids of the AVs in road `r`'s control slots, slot order.
    pub fn controlled(&self, r: usize) -> &[u64] {
        &self.roads[r].slots
    }

    /// Mean and standard deviation of the speeds in road `r`'s control range, and the number of vehicles there.
    pub fn control_stats(&self, r: usize) -> (f64, f64, usize) {
        self.roads[r].stats
    }

    /// What the AV in road `r`'s control slot `k` sees (`None` for an empty slot).
    pub fn slot(&self, r: usize, k: usize) -> Option<SlotView> {
        self.roads[r].slot_view(k, &self.p)
    }

    /// Vehicles whose departure time has come but that wait to enter road `r`.
    pub fn waiting(&self, r: usize) -> usize {
        self.roads[r].waiting.len()
    }

    /// Vehicles that have left road `r` since its reset.
    pub fn exited(&self, r: usize) -> u64 {
        self.roads[r].exited
    }

    /// Steps of road `r`'s episode so far (after the warm-up).
    pub fn steps(&self, r: usize) -> usize {
        self.roads[r].steps
    }

    /// What road `r`'s last step did.
    pub fn info(&self, r: usize) -> StepInfo {
        self.roads[r].info
    }

    /// Collisions on road `r` since it was made (warm-ups included).
    pub fn collisions(&self, r: usize) -> u64 {
        self.roads[r].collisions
    }

    /// The observation of road `r`: `num_rl × frames × 3` values, newest frame first.
    pub fn observation(&self, r: usize) -> &[f64] {
        &self.roads[r].hist
    }
}

/// Highway-steps per second: `roads` default highways (all-human, noise on) advanced `steps` times on `threads`
/// threads after a shortened warm-up of 500 steps (not timed), with the vehicles present then.
pub fn bench_steps_per_s(roads: usize, threads: usize, steps: usize) -> Result<(f64, f64), InvalidValue> {
    let p = HighwayParams { warmup: 500, horizon: steps.max(1), ..HighwayParams::default() };
    let mut h = Highways::new(p, roads, 0, 0, threads)?;
    for i in 0..roads {
        h.reset(i);
    }
    let vehicles = (0..roads).map(|r| h.positions(r).len()).sum::<usize>() as f64 / roads as f64;
    let t = std::time::Instant::now();
    for _ in 0..steps {
        h.step_as_humans();
    }
    Ok(((roads * steps) as f64 / t.elapsed().as_secs_f64().max(1e-12), vehicles))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> HighwayParams {
        HighwayParams { noise: 0.0, warmup: 0, horizon: 3000, ..Default::default() }
    }

    fn run(h: &mut Highways, steps: usize) {
        for _ in 0..steps {
            h.step_as_humans();
        }
    }

    #[test]
    fn inflows_enter_on_schedule_on_a_free_road() {
        // No bottleneck (the ghost edge at the road's limit): nothing ever waits.
        let p = HighwayParams { end_speed: 30.0, ..quiet() };
        let (ph, pa) = p.periods();
        assert!((ph - 3600.0 / 2114.0).abs() < 1e-12 && (pa - 36.0).abs() < 1e-12, "{ph} {pa}");
        let mut h = Highways::new(p.clone(), 1, 0, 0, 1).unwrap();
        h.reset(0);
        run(&mut h, 1000);
        let t = 1000.0 * p.dt;
        let due = (t / ph).floor() as u64 + 1 + (t / pa).floor() as u64 + 1;
        let n = h.positions(0).len() as u64 + h.exited(0);
        assert_eq!(h.waiting(0), 0);
        assert_eq!(n, due, "{n} entered, {due} due by {t} s");
        let avs = h.is_av(0).iter().filter(|a| **a).count() as u64;
        assert!(avs >= 1 && h.exited(0) > 0, "{avs} AVs on the road, {} left", h.exited(0));
        assert!(h.speeds(0).iter().all(|v| (20.0..=30.0 + 1e-9).contains(v)), "free flow stays fast");
    }

    #[test]
    fn the_ghost_edge_limits_throughput_to_the_idm_flow_at_its_speed() {
        let p = quiet();
        let mut h = Highways::new(p.clone(), 1, 0, 0, 1).unwrap();
        h.reset(0);
        run(&mut h, 1500);
        let before = h.exited(0);
        run(&mut h, 1000);
        let q = (h.exited(0) - before) as f64 / (1000.0 * p.dt) * 3600.0;
        // Uniform flow at 6 m/s: spacing (s0 + v T) / √(1 − (v/v0)⁴) + length.
        let v = p.end_speed;
        let spacing = (p.idm.s0 + v * p.idm.headway) / (1.0 - (v / p.idm.v0).powi(4)).sqrt() + p.vehicle_length;
        let q_eq = v / spacing * 3600.0;
        assert!((q - q_eq).abs() < 0.05 * q_eq, "{q:.0} veh/h through the bottleneck, IDM flow {q_eq:.0}");
        assert!(q < p.inflow, "the demand exceeds the bottleneck");
        // Nobody exceeds the limit of the edge they are on (obey_speed_limit), and a queue has formed.
        for (x, v) in h.positions(0).iter().zip(h.speeds(0)) {
            assert!(*v <= p.limit_at(*x) + 4.5 * p.dt + 1e-9, "{v} m/s at {x} m");
        }
        let (m, sd, n) = h.control_stats(0);
        assert!(n > 50 && m < 15.0, "mean {m}, spread {sd}, {n} vehicles in the range");
    }

    #[test]
    fn avs_fill_the_control_slots_downstream_first_and_leave_them_past_the_range() {
        let p = HighwayParams { warmup: 1200, num_rl: 3, ..Default::default() };
        let mut h = Highways::new(p.clone(), 1, 3, 0, 1).unwrap();
        h.reset(0);
        let mut most = 0;
        for _ in 0..1000 {
            h.step(&[0.0; 3]);
            let slots = h.controlled(0);
            most = most.max(slots.len());
            assert!(slots.len() <= p.num_rl);
            let (ids, x) = (h.ids(0), h.positions(0));
            let pos: Vec<f64> = slots.iter().map(|id| x[ids.binary_search(id).unwrap()]).collect();
            assert!(pos.iter().all(|x| (p.control_min..=p.control_max).contains(x)), "{pos:?}");
            assert!(pos.windows(2).all(|w| w[0] > w[1]), "slots in downstream-first order: {pos:?}");
            // Every AV in the range holds a slot unless all slots are taken.
            let in_range = ids
                .iter()
                .zip(x)
                .zip(h.is_av(0))
                .filter(|((_, x), av)| **av && (p.control_min..=p.control_max).contains(*x))
                .count();
            assert_eq!(slots.len(), in_range.min(p.num_rl), "{slots:?}");
        }
        assert_eq!(most, p.num_rl, "all slots filled at some point");
    }

    #[test]
    fn the_observation_describes_the_slot_avs() {
        let p = HighwayParams { warmup: 1200, ..Default::default() };
        let mut h = Highways::new(p.clone(), 1, 1, 0, 1).unwrap();
        h.reset(0);
        h.step(&[0.0; 5]);
        let obs = h.observation(0);
        assert_eq!(obs.len(), 5 * 15);
        let (ids, x, v) = (h.ids(0), h.positions(0), h.speeds(0));
        for (k, id) in h.controlled(0).iter().enumerate() {
            let i = ids.binary_search(id).unwrap();
            let f = &obs[k * 15..k * 15 + 3];
            assert_eq!(f[0], v[i]);
            assert_eq!(f[1], v[i - 1]);
            assert!((f[2] - ((x[i - 1] - x[i] - 5.0) / 20.0).min(5.0)).abs() < 1e-12);
        }
        for k in h.controlled(0).len()..5 {
            assert!(obs[k * 15..k * 15 + 3].iter().all(|o| *o == 0.0), "empty slot {k}");
        }
    }

    #[test]
    fn actions_drive_the_slot_avs_and_collisions_end_the_episode() {
        let base = HighwayParams { warmup: 1200, noise: 0.0, ..Default::default() };
        let speeds_after = |u: f64, p: &HighwayParams| {
            let mut h = Highways::new(p.clone(), 1, 0, 0, 1).unwrap();
            h.reset(0);
            let first = h.controlled(0)[0];
            for _ in 0..20 {
                h.step(&[u; 5]);
            }
            let i = h.ids(0).binary_search(&first).unwrap();
            (h.speeds(0)[i], h)
        };
        let (slow, _) = speeds_after(-1.0, &base);
        let (hold, _) = speeds_after(0.0, &base);
        assert!(slow < hold, "u = −1 gives {slow} m/s, u = 0 {hold}");
        assert!(slow < hold - 2.0, "20 steps at −0.5 m/s² take 4 m/s off: {slow} vs {hold}");
        // With SUMO's safe-speed cap on the AVs (the default), pressing on (u = 1) for a whole episode is safe.
        let mut h = Highways::new(base.clone(), 1, 0, 0, 1).unwrap();
        h.reset(0);
        for _ in 0..1000 {
            h.step(&[1.0; 5]);
        }
        assert!(h.collisions(0) == 0 && h.steps(0) == 1000 && !h.info(0).collision);
        // Without the cap, Flow's failsafes do not stop an AV accelerating into the queue: it collides, the
        // episode ends with reward 0 and the collision is counted.
        let mut reckless = base.clone();
        reckless.av_safe_speed_cap = false;
        let mut h = Highways::new(reckless, 1, 0, 0, 1).unwrap();
        h.reset(0);
        let mut ended = false;
        for _ in 0..1000 {
            h.step(&[1.0; 5]);
            if h.info(0).done {
                ended = true;
                break;
            }
        }
        assert!(ended && h.info(0).collision && h.info(0).reward == 0.0 && h.collisions(0) == 1, "{:?}", h.info(0));
        let steps = h.steps(0);
        h.step(&[1.0; 5]);
        assert_eq!(h.steps(0), steps, "a finished episode does not advance");
        // Humans on the IDM with noise (failsafes on) never collide; the episode runs the whole horizon.
        let mut h = Highways::new(HighwayParams::default(), 1, 5, 0, 1).unwrap();
        h.reset(0);
        run(&mut h, 1000);
        assert_eq!(h.collisions(0), 0);
        assert!(h.info(0).done && !h.info(0).collision && h.steps(0) == 1000);
    }

    /// An output of 0 holds an AV's speed under `accel`, which jams the road (the `hold` controller of
    /// `docs/research/traffic-bar.md`: 0.6 m/s over the final 100 steps against the humans' 6.8); under `idm-residual`
    /// it drives as a bounded human and the road keeps moving. Both keep every AV's step within `±max_accel`
    /// before the failsafes and the cap.
    #[test]
    fn an_idm_residual_action_of_zero_drives_as_a_human_and_does_not_jam_the_road() {
        let final_speed = |av_action: AvAction, seed: u64| {
            let p = HighwayParams { av_action, ..Default::default() };
            let mut h = Highways::new(p, 1, seed, 0, 1).unwrap();
            h.reset(0);
            let mut sum = 0.0;
            for t in 0..1000 {
                h.step(&[0.0; 5]);
                if t >= 900 {
                    let (x, v) = (h.positions(0), h.speeds(0));
                    let inside: Vec<f64> =
                        x.iter().zip(v).filter(|(x, _)| (500.0..=2300.0).contains(*x)).map(|(_, v)| *v).collect();
                    sum += inside.iter().sum::<f64>() / inside.len() as f64;
                }
            }
            assert_eq!(h.collisions(0), 0);
            sum / 100.0
        };
        for seed in [0, 1] {
            let (hold, residual) = (final_speed(AvAction::Accel, seed), final_speed(AvAction::IdmResidual, seed));
            eprintln!("seed {seed}: hold {hold:.2} m/s, idm-residual {residual:.2} m/s");
            assert!(hold < 2.0, "seed {seed}: accel 0 holds and jams: {hold}");
            assert!(residual > 4.0, "seed {seed}: idm-residual 0 keeps the road moving: {residual}");
        }
        let mut s: HighwayParams = Default::default();
        assert_eq!(s.av_action, AvAction::Accel, "h-baselines' action is the default");
        s.av_action = AvAction::IdmResidual;
        let t = toml::Value::try_from(&s).unwrap();
        assert_eq!(t.get("av_action").and_then(|v| v.as_str()), Some("idm-residual"));
    }

    #[test]
    fn the_reward_is_the_mean_speed_squared_in_the_control_range() {
        let mut h = Highways::new(HighwayParams { warmup: 800, ..Default::default() }, 1, 0, 0, 1).unwrap();
        h.reset(0);
        h.step(&[0.0; 5]);
        let (x, v) = (h.positions(0), h.speeds(0));
        let inside: Vec<f64> =
            x.iter().zip(v).filter(|(x, _)| (500.0..=2300.0).contains(*x)).map(|(_, v)| *v).collect();
        let m = inside.iter().sum::<f64>() / inside.len() as f64;
        assert!((h.info(0).reward - 0.1 * m * m).abs() < 1e-9, "{} vs {}", h.info(0).reward, 0.1 * m * m);
        assert!(inside.len() < x.len(), "vehicles outside the range do not count");
    }

    #[test]
    fn same_seed_same_roads_for_any_thread_count() {
        let p = HighwayParams { warmup: 300, horizon: 200, ..Default::default() };
        let trace = |threads: usize| {
            let mut h = Highways::new(p.clone(), 4, 9, 1, threads).unwrap();
            for r in 0..4 {
                h.reset(r);
            }
            for s in 0..200 {
                let u: Vec<f64> = (0..20).map(|k| ((s + k) % 7) as f64 / 3.5 - 1.0).collect();
                h.step(&u);
            }
            (0..4).map(|r| (h.positions(r).to_vec(), h.speeds(r).to_vec())).collect::<Vec<_>>()
        };
        let one = trace(1);
        assert_eq!(one, trace(2));
        assert_ne!(one[0], one[1], "roads draw their own noise");
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let cases = [
            (HighwayParams { length: -5.0, ..Default::default() }, "highway.length"),
            (HighwayParams { av_share: 1.5, ..Default::default() }, "highway.av_share"),
            (HighwayParams { control_max: 5000.0, ..Default::default() }, "highway.control_max"),
            (HighwayParams { control_min: -1.0, ..Default::default() }, "highway.control_min"),
            (HighwayParams { control_min: 2400.0, ..Default::default() }, "highway.control_min"),
            (HighwayParams { inflow: f64::NAN, ..Default::default() }, "highway.inflow"),
            (HighwayParams { inflow: 1e6, ..Default::default() }, "highway.inflow"),
            (HighwayParams { horizon: 0, ..Default::default() }, "highway.horizon"),
        ];
        for (p, key) in cases {
            let e = Highways::new(p, 1, 0, 0, 1).err().unwrap().to_string();
            assert!(e.contains(key), "{e}");
        }
        assert!(Highways::new(HighwayParams::default(), 0, 0, 0, 1).is_err());
    }

    #[test]
    fn safe_follow_speed_stops_in_time() {
        let (g, vl, b, tau) = (40.0, 5.0, 4.5, 1.0);
        let v = safe_follow_speed(g, vl, b, tau);
        assert!((v * tau + v * v / (2.0 * b) - (g + vl * vl / (2.0 * b))).abs() < 1e-9);
        assert_eq!(safe_follow_speed(0.0, 0.0, b, tau), 0.0);
    }
}
