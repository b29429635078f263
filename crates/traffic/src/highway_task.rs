//! The Highway as a goal-conditioned task for HAC (`docs/reference/traffic.md` §6).
//!
//! - State: the control slots' observations (`num_rl × frames × 3`, see [`crate::highway`]) followed by the
//!   mean and the standard deviation of the speeds in the control range (m/s).
//! - Action: one value in `[−1, 1]` per slot (ignored for an empty slot).
//! - End goal: `(mean speed, speed std)` in the control range; the target is `(target_speed, 0)` with
//!   thresholds [`HighwayTaskParams::end_thresholds`], so with the defaults it is reached when the mean speed is
//!   within 7–9 m/s and the spread at most 2.5 m/s. Subgoal: each slot's AV speed (0 for an empty slot) in
//!   `[sub_min, sub_max]` m/s ([`HighwayTaskParams::sub_max`], 20 by default; `sub_min` 0), threshold
//!   [`HighwayTaskParams::sub_threshold`]; or, with [`HighwaySubgoal::MeanSpeed`], one value: the mean speed
//!   of the AVs in the slots. With [`HighwayTaskParams::end_goal`] =
//!   [`EndGoal::Mean`] the end goal is the mean speed alone (threshold `end_thresholds[0]`).
//! - Reaching the end goal does not end an episode (`terminate_on_goal = false`); a collision does.
//! - The task's own success (the report's "reward threshold"): over the final `success_window` steps the mean
//!   speed in the control range is at least `success_min_speed` and its standard deviation, averaged over those
//!   steps, at most `success_max_std`. Both defaults come from the all-human baseline, measured on 20 seeds
//!   with the default road (`docs/results/traffic.md`, command there): mean speed 6.85 m/s (6.18–7.67 across seeds)
//!   and spread 4.65 m/s (4.00–5.79). The thresholds (7.0 and 2.5 m/s) ask for a faster mean than the humans'
//!   average and a spread well below the smallest the humans reached, so all-human driving fails on each of
//!   those seeds, while FollowerStopper AVs at 8 m/s meet both (mean 7.90, spread 0.44). Its own return is
//!   the road's reward of [`crate::highway`] summed over the episode (h-baselines' scale).

use std::collections::VecDeque;

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use hacesak_env::decl::{Layer, Param, Params, Table, TaskDecl, TaskParams, from_table, maker, param};
use hacesak_env::{Env, EnvError, Rng, Task, TaskMetrics, TaskSpec};

use crate::highway::{HighwayParams, Highways};
use crate::task::EndGoal;
use crate::{InvalidValue, bad};

/// Registry name.
pub const NAME: &str = "highway";
/// One-line description.
pub const DESCRIPTION: &str = "Highway, native: inflow 2215 veh/h, 6 m/s bottleneck, 5 AV slots in [500, 2300] m, \
     smooth the waves (state 77, action 5, goal [mean speed, std])";

/// The highway's declaration: its parameters (`env.highway.*`: the road's and the task's,
/// [`HighwayTaskParams`]; one formulation, so no parameter picks presets), the traffic tasks' presets
/// ([`crate::task::traffic_presets`]); its subgoals (the AVs' speeds) are not on the end goal's dimensions.
pub fn declaration() -> TaskDecl {
    TaskDecl {
        params: Some(Params::typed::<HighwayTaskParams>(param_rows())),
        presets,
        subgoals_on_end_dims: false,
        ..TaskDecl::new(NAME, DESCRIPTION, maker(|params, _| make(params)))
    }
}

/// The highway's presets: the traffic tasks' ([`crate::task::traffic_presets`]).
pub fn presets(levels: usize, _revision: u8, _pick: i64) -> Layer {
    crate::task::traffic_presets(levels)
}

/// The task from its parameters' table (empty: the defaults); an error names its key (`env.highway.KEY`).
fn make(params: &Table) -> Result<Arc<dyn Task>, EnvError> {
    let under = |e: InvalidValue| EnvError::from(e.under("env"));
    let p: HighwayTaskParams = from_table(NAME, params).map_err(under)?;
    Ok(Arc::new(HighwayTask::new(p).map_err(under)?))
}

/// The rows of the task's own parameters (`env.highway.*` beside the road's, the configuration reference).
pub const TASK_PARAMS: [Param; 10] = [
    param("target_speed", "≥ 0, m/s", "the end goal's mean speed (its speed std is 0)"),
    param("end_goal", "`mean-std` or `mean`", "what the end goal holds: speed mean and std, or the mean"),
    param("end_thresholds", "two numbers > 0, m/s", "end-goal thresholds on (mean speed, speed std)"),
    param(
        "subgoal",
        "`slot-speeds`, `mean-speed` or `speed-range`",
        "what a subgoal holds: each slot's AV speed, their mean, or their range",
    ),
    param("sub_threshold", "> 0, m/s", "the subgoal threshold on a slot's speed (or the slots' mean speed)"),
    param("sub_min", "0 to below `sub_max`, m/s", "the smallest subgoal speed"),
    param("sub_max", "> 0, m/s", "the largest subgoal speed"),
    param("success_window", "1 to `horizon`", "the final steps over which the task's own success is judged"),
    param("success_min_speed", "≥ 0, m/s", "success: a mean speed over the window of at least this"),
    param("success_max_std", "≥ 0, m/s", "success: a speed std, averaged over the window, of at most this"),
];

/// Every row of the highway's parameters: the road's, the driver model's, the task's.
pub fn param_rows() -> Vec<Param> {
    let mut rows = crate::highway::PARAMS.to_vec();
    rows.extend(crate::idm::PARAMS);
    rows.extend(TASK_PARAMS);
    rows
}

impl TaskParams for HighwayTaskParams {
    fn check(&self) -> Result<(), InvalidValue> {
        self.validate()
    }
}

/// What a highway subgoal holds (`env.highway.subgoal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HighwaySubgoal {
    /// Each control slot's AV speed, 0 for an empty slot (`"slot-speeds"`): one value per slot.
    #[default]
    SlotSpeeds,
    /// One value (`"mean-speed"`): the mean speed of the AVs in the control slots (0 when every slot is
    /// empty), so the top level asks all of them for one speed, as a FollowerStopper's single target does. A
    /// slot counts as held when its observed gap is positive (an empty slot's observation is all zeros).
    MeanSpeed,
    /// Two values (`"speed-range"`): the lowest and the highest speed of the AVs in the control slots (0, 0
    /// when every slot is empty). A subgoal `(lo, hi)` is reached when both are within the threshold, so
    /// `(u, u)` asks every AV to drive within the threshold of `u`, one steady speed for all, which a mean
    /// over the AVs (`"mean-speed"`) does not: AVs at different phases of a wave average out.
    SpeedRange,
}

/// The highway and its goal-conditioning: the keys under `env.highway` in a run's configuration (the road's
/// parameters and these side by side, e.g. `--set env.highway.end_speed=7`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HighwayTaskParams {
    /// The road's own parameters, flattened: their keys sit beside the task's under `env.highway`.
    #[serde(flatten)]
    pub highway: HighwayParams,
    /// The end goal's mean speed (m/s); its speed std is 0.
    pub target_speed: f32,
    /// What the end goal holds: (mean speed, speed std) (the default) or the mean speed alone.
    pub end_goal: EndGoal,
    /// End-goal thresholds on (mean speed, speed std), m/s (with [`EndGoal::Mean`] only the first is used).
    pub end_thresholds: [f32; 2],
    /// What a subgoal holds ([`HighwaySubgoal`]): each slot's AV speed (the default), one speed for them all
    /// (their mean), or the range of their speeds.
    pub subgoal: HighwaySubgoal,
    /// Subgoal threshold on a slot's speed (or on the slots' mean speed), m/s.
    pub sub_threshold: f32,
    /// The smallest subgoal speed, m/s: subgoals lie in `[sub_min, sub_max]` (default 0).
    pub sub_min: f32,
    /// The largest subgoal speed, m/s.
    pub sub_max: f32,
    /// Steps at the end of an episode over which success is judged.
    pub success_window: usize,
    /// Success: mean speed over the window at least this (m/s).
    pub success_min_speed: f64,
    /// Success: speed std averaged over the window at most this (m/s).
    pub success_max_std: f64,
}

impl Default for HighwayTaskParams {
    fn default() -> Self {
        Self {
            highway: HighwayParams::default(),
            target_speed: 8.0,
            end_goal: EndGoal::MeanStd,
            end_thresholds: [1.0, 2.5],
            subgoal: HighwaySubgoal::SlotSpeeds,
            sub_threshold: 1.0,
            sub_min: 0.0,
            sub_max: 20.0,
            success_window: 100,
            success_min_speed: 7.0,
            success_max_std: 2.5,
        }
    }
}

impl HighwayTaskParams {
    /// Range checks.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        self.highway.validate()?;
        if self.highway.num_rl == 0 {
            return Err(bad("highway.num_rl", "the task needs at least one control slot"));
        }
        if !(self.target_speed.is_finite() && self.target_speed >= 0.0) {
            return Err(bad("highway.target_speed", "must be non-negative"));
        }
        if self.end_thresholds.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(bad(
                "highway.end_thresholds",
                format!("{:?}: thresholds must be positive", self.end_thresholds),
            ));
        }
        if !(self.sub_threshold.is_finite() && self.sub_threshold > 0.0) {
            return Err(bad("highway.sub_threshold", format!("{} must be positive", self.sub_threshold)));
        }
        if !(self.sub_max.is_finite() && self.sub_max > 0.0) {
            return Err(bad("highway.sub_max", "the largest subgoal speed must be positive"));
        }
        if !(self.sub_min.is_finite() && self.sub_min >= 0.0 && self.sub_min < self.sub_max) {
            return Err(bad("highway.sub_min", format!("must be in [0, sub_max = {})", self.sub_max)));
        }
        if self.end_goal == EndGoal::WindowMean {
            return Err(bad("highway.end_goal", "\"window-mean\" is a ring option; use \"mean-std\" or \"mean\""));
        }
        if self.success_window == 0 || self.success_window > self.highway.horizon {
            let (w, h) = (self.success_window, self.highway.horizon);
            return Err(bad("highway.success_window", format!("success_window = {w} must be in 1..=horizon ({h})")));
        }
        for (k, v) in [("success_min_speed", self.success_min_speed), ("success_max_std", self.success_max_std)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(&format!("highway.{k}"), "must be non-negative"));
            }
        }
        Ok(())
    }
}

/// The highway task.
pub struct HighwayTask {
    p: HighwayTaskParams,
    spec: TaskSpec,
}

impl HighwayTask {
    /// The task with `p`.
    pub fn new(p: HighwayTaskParams) -> Result<Self, InvalidValue> {
        p.validate()?;
        let mut spec = crate::task::traffic_spec(
            NAME,
            DESCRIPTION,
            p.highway.num_rl,
            p.highway.obs_per_slot(),
            (p.end_goal, p.end_thresholds, p.sub_threshold, [p.sub_min, p.sub_max]),
            p.highway.horizon,
        );
        let dim = match p.subgoal {
            HighwaySubgoal::SlotSpeeds => spec.subgoal_dim,
            HighwaySubgoal::MeanSpeed => 1,
            HighwaySubgoal::SpeedRange => 2,
        };
        spec.subgoal_dim = dim;
        spec.subgoal_thresholds.truncate(dim);
        spec.subgoal_low.truncate(dim);
        spec.subgoal_high.truncate(dim);
        Ok(Self { p, spec })
    }

    /// The parameters this task was made with (road and goal-conditioning).
    pub fn params(&self) -> &HighwayTaskParams {
        &self.p
    }
}

impl Task for HighwayTask {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        self.p.end_goal.project(state, out);
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        let (per, scale) = (self.p.highway.obs_per_slot(), self.p.highway.speed_scale as f32);
        match self.p.subgoal {
            HighwaySubgoal::SlotSpeeds => crate::task::project_av_speeds(state, per, f64::from(scale), out),
            HighwaySubgoal::MeanSpeed | HighwaySubgoal::SpeedRange => {
                // One pass over the held slots (this runs at every step of every environment): count, sum,
                // lowest and highest speed.
                let (n, sum, lo, hi) = (0..self.p.highway.num_rl)
                    .filter(|k| state[k * per + 2] > 0.0)
                    .map(|k| state[k * per] * scale)
                    .fold((0usize, 0.0f32, f32::INFINITY, f32::NEG_INFINITY), |(n, sum, lo, hi), v| {
                        (n + 1, sum + v, lo.min(v), hi.max(v))
                    });
                match (self.p.subgoal, n) {
                    (HighwaySubgoal::MeanSpeed, 0) => out[0] = 0.0,
                    (HighwaySubgoal::MeanSpeed, _) => out[0] = sum / n as f32,
                    (_, 0) => out[..2].fill(0.0),
                    _ => out[..2].copy_from_slice(&[lo, hi]),
                }
            }
        }
    }

    fn new_env(&self) -> Box<dyn Env> {
        Box::new(HighwayEnv::new(self.p.clone()))
    }

    fn goal_names(&self) -> (Vec<String>, Vec<String>) {
        let sub = match self.p.subgoal {
            HighwaySubgoal::SlotSpeeds => {
                (0..self.p.highway.num_rl).map(|k| format!("slot {k}: AV speed (m/s)")).collect()
            }
            HighwaySubgoal::MeanSpeed => vec!["mean AV speed (m/s)".to_string()],
            HighwaySubgoal::SpeedRange => {
                vec!["lowest AV speed (m/s)".to_string(), "highest AV speed (m/s)".to_string()]
            }
        };
        (self.p.end_goal.names(), sub)
    }

    fn parallel_step(&self) -> bool {
        true
    }
}

/// One highway as an environment.
pub struct HighwayEnv {
    p: HighwayTaskParams,
    roads: Highways,
    /// (mean speed, std) in the control range over the last `success_window` steps.
    window: VecDeque<(f64, f64)>,
    ret: f64,
    actions: Vec<f64>,
}

impl HighwayEnv {
    /// A highway environment (reset it before stepping).
    pub fn new(p: HighwayTaskParams) -> Self {
        // The road's own stream is unused: reset reseeds it from the episode's stream.
        let roads = Highways::new(p.highway.clone(), 1, 0, 0, 1).expect("validated by HighwayTask::new");
        Self {
            actions: vec![0.0; p.highway.num_rl],
            window: VecDeque::with_capacity(p.success_window),
            roads,
            ret: 0.0,
            p,
        }
    }

    /// The simulated road.
    pub fn roads(&self) -> &Highways {
        &self.roads
    }

    /// The task's parameters.
    pub fn params(&self) -> &HighwayTaskParams {
        &self.p
    }

    /// One step with slot actions `u` (`None`: every AV drives as a human), writing the state.
    pub fn step_with(&mut self, actions: Option<&[f64]>, state: &mut [f32]) {
        match actions {
            Some(a) => self.roads.step(a),
            None => self.roads.step_as_humans(),
        }
        self.ret += self.roads.info(0).reward;
        if self.window.len() == self.p.success_window {
            self.window.pop_front();
        }
        let (m, sd, _) = self.roads.control_stats(0);
        self.window.push_back((m, sd));
        self.write_state(state);
    }

    fn write_state(&self, state: &mut [f32]) {
        for (s, o) in state.iter_mut().zip(self.roads.observation(0)) {
            *s = *o as f32;
        }
        let (m, sd, _) = self.roads.control_stats(0);
        let n = state.len();
        state[n - 2] = m as f32;
        state[n - 1] = sd as f32;
    }
}

impl Env for HighwayEnv {
    fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
        use rand::RngExt;
        self.roads.reseed(0, rng.random());
        self.roads.reset(0);
        self.p.end_goal.write_target(self.p.target_speed, goal);
        self.window.clear();
        self.ret = 0.0;
        self.write_state(state);
    }

    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        for (a, u) in self.actions.iter_mut().zip(action) {
            *a = f64::from(*u);
        }
        let actions = std::mem::take(&mut self.actions);
        self.step_with(Some(&actions), state);
        self.actions = actions;
    }

    fn terminated(&self) -> bool {
        self.roads.info(0).collision
    }

    fn as_any(&self) -> Option<&dyn std::any::Any> {
        Some(self)
    }

    fn episode_metrics(&self) -> Option<TaskMetrics> {
        let full = self.window.len() == self.p.success_window && !self.roads.info(0).collision;
        let n = self.window.len().max(1) as f64;
        let mean = self.window.iter().map(|w| w.0).sum::<f64>() / n;
        let sd = self.window.iter().map(|w| w.1).sum::<f64>() / n;
        Some(TaskMetrics {
            success: full && mean >= self.p.success_min_speed && sd <= self.p.success_max_std,
            ret: self.ret,
            measure: mean,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::follower_stopper;
    use hacesak_env::make_rng;

    fn short() -> HighwayTaskParams {
        let mut p = HighwayTaskParams::default();
        p.highway.warmup = 1000;
        p.highway.horizon = 300;
        p
    }

    /// FollowerStopper at `u` m/s on every slot AV, with actuation ±3 m/s².
    fn follower_stopper_actions(h: &Highways, u: f64) -> Vec<f64> {
        let p = h.params();
        (0..p.num_rl)
            .map(|k| match h.slot(0, k) {
                Some(s) => {
                    let cmd = follower_stopper(u, s.v, s.v_lead, s.gap);
                    ((cmd - s.v) / (p.dt * p.max_accel)).clamp(-1.0, 1.0)
                }
                None => 0.0,
            })
            .collect()
    }

    #[test]
    fn a_mean_speed_end_goal_projects_the_control_range_mean() {
        let p = HighwayTaskParams { end_goal: EndGoal::Mean, ..short() };
        let t = HighwayTask::new(p).unwrap();
        assert_eq!((t.spec().end_goal_dim, t.spec().end_goal_thresholds.clone()), (1, vec![1.0]));
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; 77], vec![0.0; 1]);
        e.reset(&mut make_rng(1, 0, 0), true, &mut s, &mut g);
        assert_eq!(g, vec![8.0]);
        assert_eq!(t.spec().subgoal_high, vec![20.0; 5]);
        let bad = HighwayTaskParams { sub_max: 0.0, ..short() };
        assert!(HighwayTask::new(bad).err().unwrap().to_string().contains("highway.sub_max"));
        let ring_only = HighwayTaskParams { end_goal: EndGoal::WindowMean, ..short() };
        assert!(HighwayTask::new(ring_only).err().unwrap().to_string().contains("highway.end_goal"));
        e.step(&[0.0; 5], &mut s);
        let mut end = [0.0; 1];
        t.project_end(&s, &mut end);
        assert_eq!(end[0], s[75]);
    }

    #[test]
    fn the_state_ends_with_the_control_range_statistics_and_subgoals_are_slot_speeds() {
        let t = HighwayTask::new(short()).unwrap();
        assert_eq!(t.spec().state_dim, 77);
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; 77], vec![0.0; 2]);
        e.reset(&mut make_rng(1, 0, 0), true, &mut s, &mut g);
        assert_eq!(g, vec![8.0, 0.0]);
        e.step(&[0.0; 5], &mut s);
        let env = e.as_any().unwrap().downcast_ref::<HighwayEnv>().unwrap();
        let (m, sd, _) = env.roads().control_stats(0);
        let mut end = [0.0; 2];
        t.project_end(&s, &mut end);
        assert_eq!(end, [m as f32, sd as f32]);
        let mut sub = [0.0; 5];
        t.project_sub(&s, &mut sub);
        let r = env.roads();
        for (k, id) in r.controlled(0).iter().enumerate() {
            assert_eq!(sub[k], r.speeds(0)[r.ids(0).binary_search(id).unwrap()] as f32);
        }
    }

    /// 300 steps of seed 1 with action 0: `f(state, speeds of the AVs held in the control slots)` after each.
    fn each_step_with_held_speeds(t: &HighwayTask, mut f: impl FnMut(&[f32], &[f64])) {
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; 77], vec![0.0; 2]);
        e.reset(&mut make_rng(1, 0, 0), true, &mut s, &mut g);
        for _ in 0..300 {
            e.step(&[0.0; 5], &mut s);
            let env = e.as_any().unwrap().downcast_ref::<HighwayEnv>().unwrap();
            let r = env.roads();
            let held: Vec<f64> =
                r.controlled(0).iter().map(|id| r.speeds(0)[r.ids(0).binary_search(id).unwrap()]).collect();
            f(&s, &held);
        }
    }

    #[test]
    fn goal_names_name_every_dimension() {
        for end_goal in [EndGoal::MeanStd, EndGoal::Mean] {
            for subgoal in [HighwaySubgoal::SlotSpeeds, HighwaySubgoal::MeanSpeed, HighwaySubgoal::SpeedRange] {
                let t = HighwayTask::new(HighwayTaskParams { end_goal, subgoal, ..short() }).unwrap();
                let (end, sub) = t.goal_names();
                assert_eq!((end.len(), sub.len()), (t.spec().end_goal_dim, t.spec().subgoal_dim), "{end:?} {sub:?}");
            }
        }
    }

    #[test]
    fn a_mean_speed_subgoal_is_the_mean_over_the_held_slots() {
        let p = HighwayTaskParams { subgoal: HighwaySubgoal::MeanSpeed, sub_min: 4.0, sub_max: 12.0, ..short() };
        let t = HighwayTask::new(p).unwrap();
        let sp = t.spec();
        assert_eq!((sp.subgoal_dim, sp.subgoal_low.clone(), sp.subgoal_high.clone()), (1, vec![4.0], vec![12.0]));
        assert_eq!(sp.subgoal_thresholds, vec![1.0]);
        let mut seen_empty = false;
        each_step_with_held_speeds(&t, |s, held| {
            seen_empty |= held.len() < 5;
            let mut sub = [0.0; 1];
            t.project_sub(s, &mut sub);
            let want = if held.is_empty() { 0.0 } else { held.iter().sum::<f64>() / held.len() as f64 };
            assert!((f64::from(sub[0]) - want).abs() < 1e-4, "{} vs {want} over {} held slots", sub[0], held.len());
        });
        assert!(seen_empty, "the check covered steps with empty slots");
        for (min, max) in [(-1.0, 12.0), (12.0, 12.0), (f32::NAN, 12.0)] {
            let bad = HighwayTaskParams { sub_min: min, sub_max: max, ..short() };
            assert!(HighwayTask::new(bad).err().unwrap().to_string().contains("highway.sub_min"), "{min}");
        }
    }

    #[test]
    fn a_speed_range_subgoal_is_the_lowest_and_highest_held_speed() {
        let p = HighwayTaskParams { subgoal: HighwaySubgoal::SpeedRange, sub_max: 12.0, ..short() };
        let t = HighwayTask::new(p).unwrap();
        let sp = t.spec();
        assert_eq!((sp.subgoal_dim, sp.subgoal_low.clone(), sp.subgoal_high.clone()), (2, vec![0.0; 2], vec![12.0; 2]));
        assert_eq!(sp.subgoal_thresholds, vec![1.0; 2]);
        let (mut seen_empty, mut seen_spread) = (false, false);
        each_step_with_held_speeds(&t, |s, held| {
            seen_empty |= held.len() < 5;
            let mut sub = [0.0; 2];
            t.project_sub(s, &mut sub);
            let want = if held.is_empty() {
                [0.0, 0.0]
            } else {
                [held.iter().copied().fold(f64::INFINITY, f64::min), held.iter().copied().fold(0.0, f64::max)]
            };
            seen_spread |= want[1] - want[0] > 1.0;
            for d in 0..2 {
                assert!(
                    (f64::from(sub[d]) - want[d]).abs() < 1e-4,
                    "{sub:?} vs {want:?} over {} held slots",
                    held.len()
                );
            }
        });
        assert!(seen_empty, "the check covered steps with empty slots");
        assert!(seen_spread, "the check covered AVs at different speeds");
        // Every slot empty (an all-zero observation): (0, 0).
        let mut sub = [9.0; 2];
        t.project_sub(&[0.0; 77], &mut sub);
        assert_eq!(sub, [0.0, 0.0]);
    }

    #[test]
    fn smoothing_avs_succeed_where_humans_fail() {
        // The same road and noise: all-human driving keeps the waves; FollowerStopper AVs at 8 m/s (actuation
        // ±3 m/s²) smooth the control range.
        let outcome = |smooth: bool| {
            let mut p = short();
            if smooth {
                p.highway.max_accel = 3.0;
            }
            let mut e = HighwayEnv::new(p);
            let (mut s, mut g) = (vec![0.0; 77], vec![0.0; 2]);
            e.reset(&mut make_rng(4, 0, 0), true, &mut s, &mut g);
            for _ in 0..300 {
                let a = smooth.then(|| follower_stopper_actions(e.roads(), 8.0));
                e.step_with(a.as_deref(), &mut s);
            }
            e.episode_metrics().unwrap()
        };
        let (human, smooth) = (outcome(false), outcome(true));
        assert!(!human.success && smooth.success, "human {human:?}, smoothing {smooth:?}");
        assert!(human.ret > 0.0 && smooth.ret > 0.0);
    }

    #[test]
    fn bad_task_parameters_are_rejected() {
        let mut p = HighwayTaskParams::default();
        p.highway.num_rl = 0;
        assert!(HighwayTask::new(p).err().unwrap().to_string().contains("highway.num_rl"));
        let p = HighwayTaskParams { success_window: 5000, ..Default::default() };
        assert!(HighwayTask::new(p).err().unwrap().to_string().contains("success_window"));
        let p = HighwayTaskParams { end_thresholds: [0.0, 1.0], ..Default::default() };
        assert!(HighwayTask::new(p).err().unwrap().to_string().contains("end_thresholds"));
    }
}
