//! The Ring Road (`docs/reference/traffic.md` §1, this project's version §6), many rings at once.
//!
//! One lane of circumference `L` (an integer drawn uniformly from `[length_min, length_max]` at every reset),
//! `N` vehicles of length 5 m, of which `n_av` are automated and the rest IDM humans with noise. Vehicle order
//! never changes on one lane, so vehicle `i` follows vehicle `i + 1` (and the last follows the first). Positions
//! are kept unwrapped (distance travelled), so the gap `x_lead − x − length` (plus `L` for the last vehicle)
//! is exact and a negative gap is a collision.
//!
//! One environment step of `dt`:
//! 1. humans: `a = IDM(v, v_lead, gap) + noise`, noise `√dt · N(0, σ)` (Flow since 2020-07) or `N(0, σ)` (older
//!    Flow and h-baselines' native ring), a config switch;
//! 2. AVs: during the warm-up they drive as humans (h-baselines' native ring); after it, action `u` gives
//!    `a = max_accel · clip(u, −1, 1)`, and if `v < max_accel · dt` then `a += max_accel − v / dt` (so `u = −1`
//!    stops the car exactly);
//! 3. ballistic update of every vehicle at once: `v' = max(v + a dt, 0)`, `x' = x + dt (v + v') / 2`;
//! 4. a collision (some gap < 0) ends the episode; it is counted.
//!
//! Initial state: uniform spacing `L / N` with an `N(0, perturbation)` offset per vehicle, clamped so that
//! neighbours cannot overlap; all speeds 0. AVs sit at indices `N/n_av − 1, 2N/n_av − 1, …` (with one AV: the
//! last vehicle placed, as Flow adds `rl_0` last).
//!
//! Reward (per step, config switch): `0.1 · mean(v)²` (h-baselines from 2020-11, the default) or
//! `0.1 · max(0, ‖v_des‖ − ‖v − v_des‖)` with `v_des = 10` (earlier); optional penalties of −5 per AV at
//! `v ≤ 1` and `−Σ a_AV²`; 0 after a collision.
//!
//! Observation per AV: `[v / speed_scale, v_lead / speed_scale, min(gap / headway_scale, 5)]`, `frames` frames
//! newest first, one frame every `frame_every` steps, zeros until the history fills (a862042: scales 1 and 20,
//! every step; f7b2ff7: 10 and 100, every 10 steps).

use rand::RngExt;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use hacesak_env::decl::{Param, param};
use hacesak_env::{Rng, make_rng, row, row_mut};

use crate::idm::Idm;
use crate::{InvalidValue, bad};

/// How the humans' acceleration noise scales with the time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseScaling {
    /// `√dt · N(0, σ)` (Flow since 2020-07).
    SqrtDt,
    /// `N(0, σ)` per step (older Flow, h-baselines' native ring): √5 ≈ 2.2× stronger at dt 0.2.
    PerStep,
}

/// The per-step reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// `0.1 · mean(v)²` (h-baselines from 2020-11).
    MeanSpeedSquared,
    /// `0.1 · max(0, ‖v_des 1‖ − ‖v − v_des 1‖)`, `v_des = 10` (h-baselines up to 2020-11).
    TargetVelocity,
}

/// Parameters of a ring. (Unknown keys are rejected by the run configuration, which checks every key against
/// these defaults; the struct itself accepts extra keys so that [`crate::task::RingTaskParams`] can flatten it.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RingParams {
    /// Smallest circumference (m), inclusive.
    pub length_min: u32,
    /// Largest circumference (m), inclusive.
    pub length_max: u32,
    /// Vehicles in all.
    pub vehicles: usize,
    /// Automated vehicles among them.
    pub avs: usize,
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
    /// Standard deviation of the initial position offsets (m).
    pub init_perturbation: f64,
    /// Which per-step reward the ring gives (`reward`: mean speed squared, or h-baselines' target velocity).
    pub reward: RewardKind,
    /// −5 per AV at speed ≤ 1 m/s.
    pub stop_penalty: bool,
    /// −Σ a_AV².
    pub accel_penalty: bool,
    /// Observation: speeds are divided by this.
    pub speed_scale: f64,
    /// Observation: gaps are divided by this (and capped at 5).
    pub headway_scale: f64,
    /// Observation frames per AV.
    pub frames: usize,
    /// Steps between observation frames.
    pub frame_every: usize,
    /// The share of a commanded speed change that takes effect: `v' = v + gain (max(v + a dt, 0) − v)`. 1 is
    /// the plain ballistic update; 200/201 reproduces SUMO's `slowDown(id, v*, 1e-3)`, through which Flow
    /// applies accelerations (`docs/reference/traffic.md` §4.2b).
    pub command_gain: f64,
    /// SUMO's safe-speed cap of speed mode 25, which Flow's ring sets for every vehicle: the new speed is at
    /// most `max(0, v + dt · a_SUMO)`, with SUMO's own IDM ([`SUMO_IDM`]) on the same gap. It never binds in
    /// all-human driving (`docs/reference/traffic.md` §4.2b) but stops an AV from driving into its leader, as in
    /// Flow; without it (false) nothing prevents collisions on the ring.
    pub safe_speed_cap: bool,
}

/// The rows of a ring's parameters (`env.ring.*` beside the task's, the configuration reference), the driver
/// model's ([`crate::idm::PARAMS`]) aside: the bounds [`RingParams::validate`] checks and what each means.
pub const PARAMS: [Param; 21] = [
    param("length_min", "1 to `length_max`, m; room for the vehicles", "the smallest circumference, drawn per episode"),
    param("length_max", "at least `length_min`, m", "the largest circumference (inclusive)"),
    param("vehicles", "2 to 10 000, fitting in `length_min`", "vehicles in all"),
    param("avs", "1 to `vehicles`", "automated vehicles among them"),
    param("vehicle_length", "> 0, m", "the length of a vehicle"),
    param("noise", "≥ 0, m/s²", "`σ` of the humans' acceleration noise"),
    param("noise_scaling", "`sqrt-dt` or `per-step`", "the noise as `√dt·N(0, σ)` (Flow) or `N(0, σ)` per step"),
    param("dt", "10⁻³ to 10, s", "the environment step"),
    param("warmup", "0 to 10⁶", "steps before the episode, the AVs driving as humans"),
    param("horizon", "1 to 10⁶", "steps per episode after the warm-up"),
    param("max_accel", "≥ 0, m/s²", "the AV's acceleration per unit action"),
    param("init_perturbation", "≥ 0, m", "std of the initial position offsets"),
    param("reward", "`mean-speed-squared` or `target-velocity`", "the per-step reward (h-baselines' newer or older)"),
    param("stop_penalty", "true or false", "−5 per AV at a speed of at most 1 m/s"),
    param("accel_penalty", "true or false", "−Σ a² over the AVs"),
    param("speed_scale", "> 0", "observed speeds are divided by this"),
    param("headway_scale", "> 0", "observed gaps are divided by this (and capped at 5)"),
    param("frames", "1 to 1 000", "observation frames per AV, newest first"),
    param("frame_every", "1 to 10⁶", "steps between observation frames"),
    param("command_gain", "(0, 1]", "the share of a commanded speed change that takes effect (200/201: SUMO's)"),
    param("safe_speed_cap", "true or false", "SUMO's safe-speed cap of speed mode 25 on every vehicle"),
];

/// The IDM SUMO applies in its safe-speed check: accel 2.6, decel 4.5, v0 30, T 1, s0 = minGap 0.5, δ 4.
pub const SUMO_IDM: Idm = Idm { accel: 2.6, decel: 4.5, v0: 30.0, headway: 1.0, s0: 0.5, delta: 4.0 };

impl Default for RingParams {
    /// The canonical ring of `docs/reference/traffic.md` §6: a862042 with the report's warm-up and horizon.
    fn default() -> Self {
        Self {
            length_min: 220,
            length_max: 270,
            vehicles: 22,
            avs: 1,
            vehicle_length: 5.0,
            idm: Idm::default(),
            noise: 0.2,
            noise_scaling: NoiseScaling::SqrtDt,
            dt: 0.2,
            warmup: 1000,
            horizon: 1000,
            max_accel: 0.5,
            init_perturbation: 0.5,
            reward: RewardKind::MeanSpeedSquared,
            stop_penalty: false,
            accel_penalty: false,
            speed_scale: 1.0,
            headway_scale: 20.0,
            frames: 5,
            frame_every: 1,
            command_gain: 1.0,
            safe_speed_cap: true,
        }
    }
}

impl RingParams {
    /// Range checks, naming the parameter (`ring.KEY`).
    pub fn validate(&self) -> Result<(), InvalidValue> {
        if self.length_min == 0 || self.length_min > self.length_max {
            return Err(bad(
                "ring.length_min",
                format!("need 0 < length_min ≤ length_max, got {} and {}", self.length_min, self.length_max),
            ));
        }
        if self.vehicles < 2 {
            return Err(bad("ring.vehicles", format!("{} vehicles: a ring needs at least 2", self.vehicles)));
        }
        if self.avs > self.vehicles {
            return Err(bad("ring.avs", format!("{} AVs among {} vehicles", self.avs, self.vehicles)));
        }
        if !(self.vehicle_length.is_finite() && self.vehicle_length > 0.0) {
            return Err(bad("ring.vehicle_length", format!("{} must be positive", self.vehicle_length)));
        }
        let room = self.vehicles as f64 * self.vehicle_length;
        if room >= f64::from(self.length_min) {
            return Err(bad(
                "ring.vehicles",
                format!(
                    "{} vehicles of {} m need more than {room} m, but the ring can be {} m",
                    self.vehicles, self.vehicle_length, self.length_min
                ),
            ));
        }
        for (k, v) in [("dt", self.dt), ("speed_scale", self.speed_scale), ("headway_scale", self.headway_scale)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("ring.{k}"), format!("{v} must be positive")));
            }
        }
        for (k, v) in
            [("noise", self.noise), ("max_accel", self.max_accel), ("init_perturbation", self.init_perturbation)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(&format!("ring.{k}"), format!("{v} must be non-negative")));
            }
        }
        if !(self.command_gain.is_finite() && self.command_gain > 0.0 && self.command_gain <= 1.0) {
            return Err(bad("ring.command_gain", format!("{} must be in (0, 1]", self.command_gain)));
        }
        crate::check_dt("ring", self.dt)?;
        crate::check_steps("ring", self.horizon, self.warmup, self.frames, self.frame_every)?;
        if self.vehicles > crate::MAX_RING_VEHICLES {
            return Err(bad(
                "ring.vehicles",
                format!("{} is more than the limit {}", self.vehicles, crate::MAX_RING_VEHICLES),
            ));
        }
        self.idm.validate("ring.idm")
    }

    /// Observation values per AV.
    pub fn obs_per_av(&self) -> usize {
        3 * self.frames
    }

    /// Whether vehicle `i` is an AV.
    pub fn is_av(&self, i: usize) -> bool {
        self.avs > 0 && (0..self.avs).any(|k| (k + 1) * self.vehicles / self.avs - 1 == i)
    }

    /// The AVs' indices, in order.
    pub fn av_indices(&self) -> Vec<usize> {
        (0..self.avs).map(|k| (k + 1) * self.vehicles / self.avs - 1).collect()
    }

    /// The uniform-flow equilibrium speed on a ring of circumference `length` (`docs/reference/traffic.md` §1.7).
    pub fn v_eq(&self, length: f64) -> f64 {
        self.idm.equilibrium_speed((length - self.vehicles as f64 * self.vehicle_length) / self.vehicles as f64)
    }
}

/// The AV's acceleration for action `u` at speed `v`: `max_accel · clip(u, −1, 1)`, shifted at low speed so
/// that the desired speed stays non-negative.
#[inline]
pub fn av_accel(u: f64, v: f64, max_accel: f64, dt: f64) -> f64 {
    let mut a = max_accel * u.clamp(-1.0, 1.0);
    if v < max_accel * dt {
        a += max_accel - v / dt;
    }
    a
}

/// The ballistic update of one vehicle: `v' = max(v + a dt, 0)`, `x' = x + dt (v + v') / 2`.
#[inline]
pub fn ballistic(x: f64, v: f64, a: f64, dt: f64) -> (f64, f64) {
    ballistic_with_gain(x, v, a, dt, 1.0)
}

/// [`ballistic`] where only `gain` of the commanded speed change takes effect (see
/// [`RingParams::command_gain`]).
#[inline]
pub fn ballistic_with_gain(x: f64, v: f64, a: f64, dt: f64, gain: f64) -> (f64, f64) {
    let target = (v + a * dt).max(0.0);
    let v2 = if gain == 1.0 { target } else { v + gain * (target - v) };
    (x + dt * 0.5 * (v + v2), v2)
}

/// The per-step reward of speeds `v` (without penalties).
pub fn reward(kind: RewardKind, v: &[f64]) -> f64 {
    match kind {
        RewardKind::MeanSpeedSquared => {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            0.1 * m * m
        }
        RewardKind::TargetVelocity => {
            let des = 10.0;
            let max = des * (v.len() as f64).sqrt();
            let dev = v.iter().map(|x| (x - des) * (x - des)).sum::<f64>().sqrt();
            0.1 * (max - dev).max(0.0)
        }
    }
}

/// What one step did in one ring.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepInfo {
    /// The step's reward: the ring's [`RewardKind`] of the new speeds, plus the AVs' stop and acceleration
    /// penalties where they are on.
    pub reward: f64,
    /// Whether the episode ended (horizon or collision).
    pub done: bool,
    /// Whether a collision ended it.
    pub collision: bool,
}

/// `R` rings advanced together: positions and speeds in structure-of-arrays layout (`R × N` each).
pub struct Rings {
    p: RingParams,
    n: usize,
    x: Vec<f64>,
    v: Vec<f64>,
    /// Per ring: the accelerations of the last step (`N`), then scratch (`N`).
    a: Vec<f64>,
    length: Vec<f64>,
    steps: Vec<usize>,
    collisions: Vec<u64>,
    rngs: Vec<Rng>,
    /// Per ring: `n_av × frames × 3` values, newest frame first.
    hist: Vec<f64>,
    info: Vec<StepInfo>,
    av: Vec<bool>,
    /// The AVs' indices ([`RingParams::av_indices`]), kept for the per-step observation.
    av_idx: Vec<usize>,
    /// Scratch: which rings had finished before a step.
    was_done: Vec<bool>,
    pool: Option<rayon::ThreadPool>,
}

impl Rings {
    /// `rings` rings; ring `r` draws from `make_rng(seed, stream, r)`. `threads > 1` steps them in parallel.
    /// Call [`Rings::reset`] before stepping.
    pub fn new(p: RingParams, rings: usize, seed: u64, stream: u64, threads: usize) -> Result<Self, InvalidValue> {
        p.validate()?;
        if rings == 0 {
            return Err(bad("rings", "at least one ring"));
        }
        let n = p.vehicles;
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
        let av = (0..n).map(|i| p.is_av(i)).collect();
        Ok(Self {
            n,
            x: vec![0.0; rings * n],
            v: vec![0.0; rings * n],
            a: vec![0.0; rings * 2 * n],
            length: vec![0.0; rings],
            steps: vec![0; rings],
            collisions: vec![0; rings],
            rngs: (0..rings).map(|r| make_rng(seed, stream, r as u64)).collect(),
            hist: vec![0.0; rings * p.avs * p.obs_per_av()],
            info: vec![StepInfo::default(); rings],
            av,
            av_idx: p.av_indices(),
            was_done: vec![false; rings],
            pool,
            p,
        })
    }

    /// Replaces ring `r`'s random stream with a fresh one from `seed` (a task environment draws it from its
    /// episode's stream at each reset).
    pub fn reseed(&mut self, r: usize, seed: u64) {
        self.rngs[r] = make_rng(seed, 0, 0);
    }

    /// The parameters every ring of the batch runs with.
    pub fn params(&self) -> &RingParams {
        &self.p
    }

    /// The number of rings.
    pub fn len(&self) -> usize {
        self.length.len()
    }

    /// Always false: there is at least one ring.
    pub fn is_empty(&self) -> bool {
        self.length.is_empty()
    }

    /// Draws a new circumference and initial state for ring `r`, then runs the warm-up (AVs as humans).
    pub fn reset(&mut self, r: usize) {
        let n = self.n;
        let p = &self.p;
        let rng = &mut self.rngs[r];
        let l = f64::from(rng.random_range(p.length_min..=p.length_max));
        self.length[r] = l;
        let spacing = l / n as f64;
        let room = 0.5 * (spacing - p.vehicle_length);
        let normal = Normal::new(0.0, p.init_perturbation.max(1e-300)).expect("a finite non-negative std");
        let (x, v) = (row_mut(&mut self.x, r, n), row_mut(&mut self.v, r, n));
        for i in 0..n {
            let e = if p.init_perturbation > 0.0 { normal.sample(rng) } else { 0.0 };
            x[i] = i as f64 * spacing + e.clamp(-room, room);
            v[i] = 0.0;
        }
        self.steps[r] = 0;
        self.info[r] = StepInfo::default();
        let h = p.avs * p.obs_per_av();
        row_mut(&mut self.hist, r, h).fill(0.0);
        let warm = p.warmup;
        for _ in 0..warm {
            let info = ring_step(
                &self.p,
                &self.av,
                l,
                row_mut(&mut self.x, r, n),
                row_mut(&mut self.v, r, n),
                row_mut(&mut self.a, r, 2 * n),
                &mut self.rngs[r],
                None,
            );
            if info.collision {
                self.collisions[r] += 1;
                break;
            }
        }
        self.record_frame(r);
    }

    /// Advances every ring whose episode is not done by one step; `actions` holds `n_av` values per ring.
    pub fn step(&mut self, actions: &[f64]) {
        assert_eq!(actions.len(), self.len() * self.p.avs, "one action per AV per ring");
        self.advance(Some(actions));
    }

    /// Advances every ring by one step with the AVs driving as humans (all-human driving).
    pub fn step_as_humans(&mut self) {
        self.advance(None);
    }

    fn advance(&mut self, actions: Option<&[f64]>) {
        let (n, na) = (self.n, self.p.avs);
        for (w, i) in self.was_done.iter_mut().zip(&self.info) {
            *w = i.done;
        }
        let (p, av) = (&self.p, &self.av);
        let advance = |x: &mut [f64],
                       v: &mut [f64],
                       a: &mut [f64],
                       rng: &mut Rng,
                       info: &mut StepInfo,
                       steps: &mut usize,
                       l: f64,
                       act: Option<&[f64]>| {
            if info.done {
                return;
            }
            let mut s = ring_step(p, av, l, x, v, a, rng, act);
            *steps += 1;
            if s.collision {
                s.reward = 0.0;
            }
            s.done = s.collision || *steps >= p.horizon;
            *info = s;
        };
        let acts = |r: usize| actions.map(|a| row(a, r, na));
        match &self.pool {
            Some(pool) => pool.install(|| {
                self.x
                    .par_chunks_mut(n)
                    .zip(self.v.par_chunks_mut(n))
                    .zip(self.a.par_chunks_mut(2 * n))
                    .zip(self.rngs.par_iter_mut())
                    .zip(self.info.par_iter_mut())
                    .zip(self.steps.par_iter_mut())
                    .enumerate()
                    .for_each(|(r, (((((x, v), a), rng), info), steps))| {
                        advance(x, v, a, rng, info, steps, self.length[r], acts(r))
                    })
            }),
            None => {
                for r in 0..self.length.len() {
                    let sl = r * n..(r + 1) * n;
                    advance(
                        &mut self.x[sl.clone()],
                        &mut self.v[sl.clone()],
                        &mut self.a[2 * r * n..2 * (r + 1) * n],
                        &mut self.rngs[r],
                        &mut self.info[r],
                        &mut self.steps[r],
                        self.length[r],
                        acts(r),
                    );
                }
            }
        }
        for r in 0..self.length.len() {
            if self.was_done[r] {
                continue;
            }
            if self.info[r].collision {
                self.collisions[r] += 1;
            }
            if self.steps[r].is_multiple_of(self.p.frame_every) || self.info[r].done {
                self.record_frame(r);
            }
        }
    }

    fn record_frame(&mut self, r: usize) {
        let (n, p) = (self.n, &self.p);
        let per = p.obs_per_av();
        let h = row_mut(&mut self.hist, r, p.avs * per);
        let (x, v, l) = (row(&self.x, r, n), row(&self.v, r, n), self.length[r]);
        for (k, &i) in self.av_idx.iter().enumerate() {
            let f = row_mut(h, k, per);
            f.copy_within(0..per - 3, 3);
            let lead = (i + 1) % n;
            let gap = gap(x, i, l, p.vehicle_length);
            f[0] = v[i] / p.speed_scale;
            f[1] = v[lead] / p.speed_scale;
            f[2] = (gap / p.headway_scale).min(5.0);
        }
    }

    /// Sets ring `r` to a given circumference, positions (increasing, within one lap) and speeds, and starts
    /// its episode there without a warm-up (for comparisons with another simulator).
    pub fn set_state(&mut self, r: usize, circumference: f64, x: &[f64], v: &[f64]) -> Result<(), InvalidValue> {
        let n = self.n;
        if x.len() != n || v.len() != n {
            return Err(bad("state", format!("{} positions and {} speeds for {n} vehicles", x.len(), v.len())));
        }
        if !(circumference.is_finite() && circumference > n as f64 * self.p.vehicle_length) {
            return Err(bad("state", format!("circumference {circumference} cannot hold {n} vehicles")));
        }
        self.length[r] = circumference;
        row_mut(&mut self.x, r, n).copy_from_slice(x);
        row_mut(&mut self.v, r, n).copy_from_slice(v);
        if (0..n).any(|i| gap(row(&self.x, r, n), i, circumference, self.p.vehicle_length) < 0.0) {
            return Err(bad("state", "vehicles overlap"));
        }
        self.steps[r] = 0;
        self.info[r] = StepInfo::default();
        let h = self.p.avs * self.p.obs_per_av();
        row_mut(&mut self.hist, r, h).fill(0.0);
        self.record_frame(r);
        Ok(())
    }

    /// The observation of ring `r`: `n_av × frames × 3` values, newest frame first.
    pub fn observation(&self, r: usize) -> &[f64] {
        let h = self.p.avs * self.p.obs_per_av();
        row(&self.hist, r, h)
    }

    /// Positions (unwrapped, m) of ring `r`'s vehicles.
    pub fn positions(&self, r: usize) -> &[f64] {
        row(&self.x, r, self.n)
    }

    /// Speeds (m/s) of ring `r`'s vehicles.
    pub fn speeds(&self, r: usize) -> &[f64] {
        row(&self.v, r, self.n)
    }

    /// Accelerations (m/s²) applied in ring `r`'s last step.
    pub fn accels(&self, r: usize) -> &[f64] {
        &self.a[2 * r * self.n..(2 * r + 1) * self.n]
    }

    /// The circumference of ring `r`.
    pub fn length(&self, r: usize) -> f64 {
        self.length[r]
    }

    /// Steps of ring `r`'s episode so far (after the warm-up).
    pub fn steps(&self, r: usize) -> usize {
        self.steps[r]
    }

    /// What ring `r`'s last step did.
    pub fn info(&self, r: usize) -> StepInfo {
        self.info[r]
    }

    /// Collisions in ring `r` since it was made (warm-up included).
    pub fn collisions(&self, r: usize) -> u64 {
        self.collisions[r]
    }
}

/// The bumper-to-bumper gap of vehicle `i` to its leader on a ring of circumference `l`.
#[inline]
pub fn gap(x: &[f64], i: usize, l: f64, len: f64) -> f64 {
    let n = x.len();
    if i + 1 < n { x[i + 1] - x[i] - len } else { x[0] + l - x[i] - len }
}

/// One step of one ring. `actions` is `None` during the warm-up (AVs drive as humans).
#[allow(clippy::too_many_arguments)]
fn ring_step(
    p: &RingParams,
    av: &[bool],
    l: f64,
    x: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
    rng: &mut Rng,
    actions: Option<&[f64]>,
) -> StepInfo {
    let n = x.len();
    // `a` holds this step's accelerations, then scratch for the new speeds.
    let (a, vnew) = a.split_at_mut(n);
    let sd = match p.noise_scaling {
        NoiseScaling::SqrtDt => p.noise * p.dt.sqrt(),
        NoiseScaling::PerStep => p.noise,
    };
    let normal = Normal::new(0.0, sd.max(1e-300)).expect("a finite non-negative std");
    let mut k = 0;
    let mut penalty = 0.0;
    for i in 0..n {
        let lead = (i + 1) % n;
        if av[i]
            && let Some(u) = actions
        {
            a[i] = av_accel(u[k], v[i], p.max_accel, p.dt);
            k += 1;
            if p.stop_penalty && v[i] <= 1.0 {
                penalty -= 5.0;
            }
            if p.accel_penalty {
                penalty -= a[i] * a[i];
            }
        } else {
            let noise = if sd > 0.0 { normal.sample(rng) } else { 0.0 };
            a[i] = p.idm.accel(v[i], v[lead], gap(x, i, l, p.vehicle_length)) + noise;
        }
    }
    // New speeds from the old state of every vehicle, then positions (ballistic).
    for i in 0..n {
        let target = (v[i] + a[i] * p.dt).max(0.0);
        let mut v2 = if p.command_gain == 1.0 { target } else { v[i] + p.command_gain * (target - v[i]) };
        if p.safe_speed_cap {
            let lead = (i + 1) % n;
            let safe = v[i] + p.dt * SUMO_IDM.accel(v[i], v[lead], gap(x, i, l, p.vehicle_length));
            v2 = v2.min(safe.max(0.0));
        }
        vnew[i] = v2;
    }
    for i in 0..n {
        x[i] += p.dt * 0.5 * (v[i] + vnew[i]);
        a[i] = (vnew[i] - v[i]) / p.dt;
        v[i] = vnew[i];
    }
    let collision = (0..n).any(|i| gap(x, i, l, p.vehicle_length) < 0.0);
    StepInfo { reward: reward(p.reward, v) + penalty, done: collision, collision }
}

/// Ring-steps per second: `rings` default rings (all-human, noise on) advanced `steps` times on `threads`
/// threads, after their warm-up (not timed).
pub fn bench_steps_per_s(rings: usize, threads: usize, steps: usize) -> Result<f64, InvalidValue> {
    let p = RingParams { warmup: 100, horizon: steps.max(1), ..RingParams::default() };
    let mut r = Rings::new(p, rings, 0, 0, threads)?;
    for i in 0..rings {
        r.reset(i);
    }
    let t = std::time::Instant::now();
    for _ in 0..steps {
        r.step_as_humans();
    }
    Ok((rings * steps) as f64 / t.elapsed().as_secs_f64().max(1e-12))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_update_reward_and_observation() {
        // docs/reference/traffic.md §4.4 (h-baselines' TestRingNonFlow).
        let (xs, vs, acc) = ([0.0, 5.0, 10.0], [0.0, 1.0, 2.0], [1.0, 1.0, -1.0]);
        let want = [(0.02, 0.2), (5.22, 1.2), (10.38, 1.8)];
        for i in 0..3 {
            let (x, v) = ballistic(xs[i], vs[i], acc[i], 0.2);
            assert!((x - want[i].0).abs() < 1e-12 && (v - want[i].1).abs() < 1e-12, "{i}: {x} {v}");
        }
        let speeds: Vec<f64> = (0..22).map(f64::from).collect();
        assert!((reward(RewardKind::MeanSpeedSquared, &speeds) - 11.025).abs() < 1e-12);
        // Headways 5i and speeds i: the AV at index 11 sees [11, 12, min(55 / 20, 5) = 2.75].
        let p = RingParams { frames: 1, ..RingParams::default() };
        let mut x = vec![0.0; 22];
        for i in 1..22 {
            x[i] = x[i - 1] + 5.0 * (i - 1) as f64 + p.vehicle_length;
        }
        assert!((gap(&x, 11, 1e4, 5.0) - 55.0).abs() < 1e-12);
        let obs = [speeds[11] / p.speed_scale, speeds[12] / p.speed_scale, (gap(&x, 11, 1e4, 5.0) / 20.0).min(5.0)];
        assert_eq!(obs, [11.0, 12.0, 2.75]);
    }

    #[test]
    fn av_action_mapping_scales_clips_and_shifts_at_low_speed() {
        assert_eq!(av_accel(0.5, 5.0, 0.5, 0.2), 0.25);
        assert_eq!(av_accel(3.0, 5.0, 0.5, 0.2), 0.5);
        assert_eq!(av_accel(-3.0, 5.0, 0.5, 0.2), -0.5);
        // At low speed, u = −1 stops the car exactly: v + a dt = 0.
        let (v, dt) = (0.05, 0.2);
        assert!((v + av_accel(-1.0, v, 0.5, dt) * dt).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_rejected_naming_them() {
        let e = RingParams { length_min: 0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("ring.length_min"), "{e}");
        let e = RingParams { vehicles: 60, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("ring.vehicles") && e.contains("60 vehicles"), "{e}");
        let e = RingParams { avs: 30, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("ring.avs"), "{e}");
        let e = RingParams { dt: -0.2, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("ring.dt"), "{e}");
        let e = RingParams { noise: f64::NAN, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("ring.noise"), "{e}");
        let mut p = RingParams::default();
        p.idm.v0 = 0.0;
        assert!(p.validate().unwrap_err().to_string().contains("ring.idm.v0"));
    }

    #[test]
    fn one_av_is_the_last_vehicle_and_several_are_spread() {
        assert_eq!(RingParams::default().av_indices(), vec![21]);
        assert_eq!(RingParams { avs: 2, ..Default::default() }.av_indices(), vec![10, 21]);
        assert!(RingParams::default().is_av(21) && !RingParams::default().is_av(0));
    }

    #[test]
    fn humans_alone_make_stop_and_go_waves_below_equilibrium_speed() {
        // All-human ring (the AV drives as a human throughout the warm-up).
        let p = RingParams { length_min: 230, length_max: 230, warmup: 2000, ..Default::default() };
        let mut rings = Rings::new(p.clone(), 1, 7, 0, 1).unwrap();
        rings.reset(0);
        let v = rings.speeds(0);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = v.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "L 230 after 2000 warm-up steps: mean {mean:.2}, speeds {min:.2}..{max:.2}, v_eq {:.2}",
            p.v_eq(230.0)
        );
        assert_eq!(rings.collisions(0), 0);
        assert!(mean < p.v_eq(230.0) && mean > 1.0, "mean {mean}");
        assert!(max - min > 3.0, "no wave: speeds {min}..{max}");
    }

    #[test]
    fn rings_are_deterministic_and_independent_of_threads_and_batching() {
        let p = RingParams { warmup: 100, horizon: 50, ..Default::default() };
        let run = |rings: usize, threads: usize| {
            let mut r = Rings::new(p.clone(), rings, 3, 0, threads).unwrap();
            for i in 0..rings {
                r.reset(i);
            }
            for k in 0..60 {
                let acts: Vec<f64> = (0..rings).map(|i| ((k * 7 + i) as f64 * 0.3).sin()).collect();
                r.step(&acts);
            }
            (0..rings).map(|i| (r.positions(i).to_vec(), r.speeds(i).to_vec(), r.steps(i))).collect::<Vec<_>>()
        };
        let one = run(8, 1);
        assert_eq!(one, run(8, 3));
        assert_eq!(one[..3], run(3, 1)[..], "ring r's stream does not depend on how many rings there are");
        assert!(one.iter().all(|r| r.2 == 50), "episodes stop at the horizon");
        let lengths: Vec<f64> = {
            let mut r = Rings::new(p.clone(), 8, 3, 0, 1).unwrap();
            (0..8)
                .map(|i| {
                    r.reset(i);
                    r.length(i)
                })
                .collect()
        };
        assert!(lengths.iter().all(|l| (220.0..=270.0).contains(l) && l.fract() == 0.0));
    }

    #[test]
    fn the_safe_speed_cap_stops_an_av_driving_into_its_leader_and_without_it_the_crash_is_counted() {
        // Two vehicles, the AV (index 1) at full throttle towards vehicle 0 with a huge max_accel.
        let p = RingParams {
            length_min: 40,
            length_max: 40,
            vehicles: 2,
            avs: 1,
            warmup: 0,
            noise: 0.0,
            init_perturbation: 0.0,
            max_accel: 50.0,
            ..Default::default()
        };
        let mut safe = Rings::new(p.clone(), 1, 0, 0, 1).unwrap();
        safe.reset(0);
        for _ in 0..100 {
            safe.step(&[1.0]);
        }
        assert!(!safe.info(0).collision && safe.collisions(0) == 0, "{:?}", safe.info(0));
        assert!(gap(safe.positions(0), 1, 40.0, 5.0) > 0.0);
        let mut r = Rings::new(RingParams { safe_speed_cap: false, ..p }, 1, 0, 0, 1).unwrap();
        r.reset(0);
        let mut steps = 0;
        while !r.info(0).done && steps < 100 {
            r.step(&[1.0]);
            steps += 1;
        }
        assert!(r.info(0).collision && r.info(0).done && r.info(0).reward == 0.0, "{:?}", r.info(0));
        assert_eq!(r.collisions(0), 1);
        let before = r.positions(0).to_vec();
        r.step(&[1.0]);
        assert_eq!(r.positions(0), &before[..], "a finished episode does not move");
    }
}
