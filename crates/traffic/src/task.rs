//! The Ring Road as a goal-conditioned task for HAC (`docs/reference/traffic.md` §6).
//!
//! - State: the AVs' observations (`n_av × frames × 3`, see [`crate::ring`]) followed by the mean and the
//!   standard deviation of all vehicles' speeds (m/s), then, with [`EndGoal::WindowMean`] only, the mean speed
//!   averaged over the success window.
//! - Action: one value in `[−1, 1]` per AV.
//! - End goal ([`RingTaskParams::end_goal`]): `(mean speed, speed std)` (formulation 1), the target
//!   `(v_eq(L), 0)` for the drawn circumference `L`, thresholds [`RingTaskParams::end_thresholds`]; or one
//!   value, target `v_eq(L)`, threshold `end_thresholds[0]`: the mean speed ([`EndGoal::Mean`], formulation 2,
//!   the default) or the mean speed averaged over the success window ([`EndGoal::WindowMean`]).
//! - Subgoal ([`RingTaskParams::subgoal`]): by default each AV's own speed in `[sub_min, sub_max]` m/s
//!   ([`RingTaskParams::sub_min`], [`RingTaskParams::sub_max`]; `[0, 6]` in formulation 2, the default, and
//!   `[0, 10]` in formulation 1: [`RingTaskParams::formulation`]), threshold
//!   [`RingTaskParams::sub_threshold`]; or that speed as a fraction of `v_eq(L)` ([`Subgoal::SpeedRatio`], the
//!   state then holds `v_eq(L)` after the observations); or each AV's (speed, gap to its leader)
//!   ([`Subgoal::SpeedGap`]).
//! - Reaching the end goal does not end an episode: it runs the whole horizon (`terminate_on_goal = false`),
//!   unless a collision ends it early.
//! - The task's own success (the report's "reward threshold"): the mean speed of all vehicles over the final
//!   [`RingTaskParams::success_window`] steps is at least [`RingTaskParams::success_fraction`] × `v_eq(L)`. Its
//!   own return is the ring's reward of [`crate::ring`] summed over the episode (h-baselines' scale).

use std::collections::VecDeque;

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use hacesak_env::decl::{Layer, Param, Params, Pick, Table, TaskDecl, TaskParams, Value, from_table, maker, param};
use hacesak_env::{Env, EnvError, Rng, Task, TaskMetrics, TaskSpec};

use crate::ring::{RingParams, Rings};
use crate::{InvalidValue, bad};

/// Registry name.
pub const NAME: &str = "ring";
/// One-line description.
pub const DESCRIPTION: &str =
    "Ring Road, native: 22 vehicles, 1 AV, reach uniform flow at v_eq (state 17, action 1, goal: mean speed)";

/// The ring formulation new runs get ([`RingTaskParams::formulation`]; [`RingTaskParams::default`]).
pub const FORMULATION: u8 = 2;

/// The ring's declaration: its parameters (`env.ring.*`: the road's and the task's, [`RingTaskParams`]), the
/// formulation that picks their presets and the training settings that go with them ([`FORMULATION_PICK`]),
/// its presets ([`presets`]), its own migration of configurations written before the formulation key
/// ([`migrate_v0`]); its subgoals (an AV's speed) are not on the end goal's dimensions.
pub fn declaration() -> TaskDecl {
    let params = Params::typed::<RingTaskParams>(param_rows()).with_pick(FORMULATION_PICK, |f| {
        let p = u8::try_from(f).map_err(|_| bad("ring.formulation", format!("{f}: the formulations are 1 and 2")));
        hacesak_env::decl::to_table(&RingTaskParams::preset(p?)?).map_err(|e| bad("ring", e))
    });
    TaskDecl {
        params: Some(params),
        presets,
        migrate_v0: Some(migrate_v0),
        subgoals_on_end_dims: false,
        ..TaskDecl::new(NAME, DESCRIPTION, maker(|params, _| make(params)))
    }
}

/// The ring's preset-picking parameter: `formulation`, 1 or 2, [`FORMULATION`] by default.
pub const FORMULATION_PICK: Pick =
    Pick { key: "formulation", noun: "formulation", values: &[1, 2], default: FORMULATION as i64 };

/// The task from its parameters' table (empty: the defaults, [`RingTaskParams::default`]); an error names its
/// key (`env.ring.KEY`).
fn make(params: &Table) -> Result<Arc<dyn Task>, EnvError> {
    let under = |e: InvalidValue| EnvError::from(e.under("env"));
    let p: RingTaskParams = from_table(NAME, params).map_err(under)?;
    Ok(Arc::new(RingTask::new(p).map_err(under)?))
}

/// The rows of the task's own parameters (`env.ring.*` beside the road's, the configuration reference).
pub const TASK_PARAMS: [Param; 11] = [
    param(
        "formulation",
        "1 or 2 (a file's own may not be switched)",
        "the formulation whose values the other keys and the training settings start from (traffic.md §6)",
    ),
    param(
        "end_goal",
        "`mean-std`, `mean` or `window-mean`",
        "what the end goal holds: speed mean and std, or the mean",
    ),
    param("end_thresholds", "two numbers > 0, m/s", "end-goal thresholds on (mean speed, speed std)"),
    param("subgoal", "`speed`, `speed-ratio` or `speed-gap`", "what a subgoal is, per AV"),
    param("sub_threshold", "> 0", "the subgoal threshold on an AV's speed (m/s, or a share of `v_eq(L)`)"),
    param("sub_min", "0 to below `sub_max`", "the smallest subgoal speed"),
    param("sub_max", "> 0", "the largest subgoal speed"),
    param("sub_gap_max", "> 0, m", "with `speed-gap`: the largest subgoal gap"),
    param("sub_gap_threshold", "> 0, m", "with `speed-gap`: the subgoal threshold on the gap"),
    param("success_window", "1 to `horizon`", "the final steps over which the task's own success is judged"),
    param("success_fraction", "> 0", "success: a mean speed over the window of at least this share of `v_eq(L)`"),
];

/// Every row of the ring's parameters: the road's, the driver model's, the task's.
pub fn param_rows() -> Vec<Param> {
    let mut rows = crate::ring::PARAMS.to_vec();
    rows.extend(crate::idm::PARAMS);
    rows.extend(TASK_PARAMS);
    rows
}

/// The presets of the traffic tasks for `levels` levels: HAC's top level also has a horizon, so `H^levels`
/// must cover the 1 000 steps (h-baselines' manager, with a meta period of 10, has none): 32 for 2 levels
/// (6.4 s subgoals), 10 for 3; noises 0.1, `ρ` 0.2, 3 hindsight goals, 100 episodes' replay; 500 training
/// episodes, an evaluation of 10 episodes on 10 environments every 25, a checkpoint every 10.
pub fn traffic_presets(levels: usize) -> Layer {
    let h = match levels {
        1 => 1000,
        2 => 32,
        _ => 10,
    };
    vec![
        ("hac.horizon", Value::Integer(h)),
        ("hac.atomic_noise", 0.1.into()),
        ("hac.subgoal_noise", 0.1.into()),
        ("hac.random_action", 0.2.into()),
        ("hac.her_goals", Value::Integer(3)),
        ("hac.episodes_to_store", Value::Integer(100)),
        ("train.episodes", Value::Integer(500)),
        ("train.eval_every", Value::Integer(25)),
        ("train.eval_episodes", Value::Integer(10)),
        ("train.eval_envs", Value::Integer(10)),
        ("train.checkpoint_every", Value::Integer(10)),
    ]
}

/// The ring's presets: the traffic tasks' ([`traffic_presets`]) with formulation `formulation`'s training
/// settings ([`formulation_training`]).
pub fn presets(levels: usize, _revision: u8, formulation: i64) -> Layer {
    let mut l = traffic_presets(levels);
    l.extend(formulation_training(formulation));
    l
}

/// The training settings that are part of the ring's formulation 2 (`env.ring.formulation`): an action
/// penalty of 1 and learning rates 10⁻⁴ for every actor and critic (`docs/research/traffic-formulation.md`,
/// candidate c9), the same for every method; formulation 1 keeps the traffic tasks' presets (nothing).
pub fn formulation_training(formulation: i64) -> Layer {
    if formulation >= 2 {
        vec![("hac.action_l2", 1.0.into()), ("hac.lr_actor", 1e-4.into()), ("hac.lr_critic", 1e-4.into())]
    } else {
        Vec::new()
    }
}

/// The ring's part of version 0's migration (`config.toml` before its format number), on a whole resolved
/// ring configuration: one written before `env.ring.formulation` existed was made from formulation 1's
/// preset, with whatever it set on top. Its missing ring keys and `hac.action_l2` take the values such a run
/// ran with (formulation 1's, and 0), and it is labelled with the formulation whose values it holds (2 for
/// the Figure-3 ring runs made before the key, which set all of formulation 2's values, task and training; 1
/// otherwise), so that it repeats, resumes and compares as it ran.
pub fn migrate_v0(t: &mut Table) {
    if let Some(Value::Table(h)) = t.get_mut("hac") {
        h.entry("action_l2").or_insert(Value::Float(0.0));
    }
    let Some(Value::Table(env)) = t.get_mut("env") else { return };
    let Value::Table(ring) = env.entry(NAME).or_insert_with(|| Value::Table(Table::new())) else { return };
    if ring.contains_key("formulation") {
        return;
    }
    if let Ok(first) = hacesak_env::decl::to_table(&RingTaskParams::first()) {
        for (k, v) in first {
            ring.entry(k).or_insert(v);
        }
    }
    let task_second = RingTaskParams::deserialize(Value::Table(ring.clone())).is_ok_and(|p| p.has_second_task_values());
    let f = if task_second && holds(t, &formulation_training(2)) { 2 } else { 1 };
    if let Some(Value::Table(env)) = t.get_mut("env")
        && let Some(Value::Table(ring)) = env.get_mut(NAME)
    {
        ring.insert("formulation".into(), Value::Integer(f));
    }
}

/// Whether the configuration `t` holds every setting of `layer` (numbers compared as numbers: `1` is `1.0`).
fn holds(t: &Table, layer: &Layer) -> bool {
    let number = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    layer.iter().all(|(key, want)| {
        let mut parts = key.split('.');
        let mut got = parts.next().and_then(|k| t.get(k));
        for k in parts {
            got = got.and_then(|v| v.get(k));
        }
        match (got.and_then(number), number(want)) {
            (Some(a), Some(b)) => a == b,
            _ => got == Some(want),
        }
    })
}

impl TaskParams for RingTaskParams {
    fn check(&self) -> Result<(), InvalidValue> {
        self.validate()
    }
}

/// The ring and its goal-conditioning. In a run's configuration these are the keys under `env.ring` (the road's
/// parameters and these task parameters side by side, e.g. `--set env.ring.noise=0.3`).
///
/// [`Default`] is the current formulation ([`FORMULATION`]); a key missing when these are read (a `config.toml`
/// written before the key existed) takes formulation 1's value, which is what such a run ran with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default = "RingTaskParams::first")]
pub struct RingTaskParams {
    /// Which of the project's formulations of the ring for HAC (`docs/reference/traffic.md` §6) these values start
    /// from (`env.ring.formulation`), a label that picks the presets of the keys it lists:
    /// - 1, the first: end goal `(mean speed, speed std)` with thresholds `(0.5, 0.5)` m/s; subgoals an AV's
    ///   speed in `[0, 10]` m/s, threshold 0.5;
    /// - 2 (the default), chosen by measurement (`docs/research/traffic-formulation.md`, candidate c9): the end goal
    ///   the mean speed alone, threshold 0.2 m/s; subgoals in `[0, 6]` m/s, threshold 1.0. Its training
    ///   settings (an actor action penalty of 1, learning rates 10⁻⁴) are the runner's ring preset for it.
    ///
    /// Any key set beside it overrides its preset.
    pub formulation: u8,
    /// The road's own parameters, flattened: their keys sit beside the task's under `env.ring`.
    #[serde(flatten)]
    pub ring: RingParams,
    /// What the end goal holds: (mean speed, speed std) (the default) or the mean speed alone.
    pub end_goal: EndGoal,
    /// End-goal thresholds on (mean speed, speed std), m/s (with [`EndGoal::Mean`] only the first is used).
    pub end_thresholds: [f32; 2],
    /// What a subgoal is: an AV's speed (the default), its speed as a fraction of `v_eq(L)`, or its (speed,
    /// gap). `sub_min`, `sub_max` and `sub_threshold` are in the speed's unit: m/s, or a fraction of `v_eq(L)`
    /// with [`Subgoal::SpeedRatio`].
    pub subgoal: Subgoal,
    /// Subgoal threshold on an AV's speed (m/s, or a fraction of `v_eq(L)`).
    pub sub_threshold: f32,
    /// The smallest subgoal speed: subgoals (an AV's speed) lie in `[sub_min, sub_max]`. Above 0 the top
    /// level cannot ask its AV to stop (the AV still brakes as the safe-speed cap and its leader require).
    pub sub_min: f32,
    /// The largest subgoal speed (m/s, or a fraction of `v_eq(L)`).
    pub sub_max: f32,
    /// With [`Subgoal::SpeedGap`]: the largest subgoal gap, m (gaps lie in `[0, sub_gap_max]`).
    pub sub_gap_max: f32,
    /// With [`Subgoal::SpeedGap`]: the subgoal threshold on the gap, m.
    pub sub_gap_threshold: f32,
    /// Steps at the end of an episode over which success is judged.
    pub success_window: usize,
    /// Success: mean speed over the window at least this share of `v_eq(L)`.
    pub success_fraction: f64,
}

/// Which statistics of the speeds a traffic task's end goal holds (`env.ring.end_goal`,
/// `env.highway.end_goal`). The state always carries both (its last two values); this only chooses what the
/// end-goal projection keeps, and so what the top level is asked for and relabels in hindsight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndGoal {
    /// `(mean speed, speed std)`, target `(goal speed, 0)`, thresholds `end_thresholds` (`"mean-std"`).
    #[default]
    MeanStd,
    /// The mean speed alone, target the goal speed, threshold `end_thresholds[0]` (`"mean"`). A stopped road
    /// (every speed 0, spread 0) is then as far from the goal as its mean speed says, not half-way there.
    Mean,
    /// The ring only (`"window-mean"`): the mean speed of all vehicles averaged over the last
    /// `success_window` steps (over the steps since the reset while fewer have passed), the running value of
    /// the task's own success measure; target `v_eq(L)`, threshold `end_thresholds[0]`. The state gets this
    /// average as one more value, after (mean speed, speed std).
    WindowMean,
}

/// What a ring subgoal holds, per AV (`env.ring.subgoal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Subgoal {
    /// The AV's speed, m/s (`"speed"`).
    #[default]
    Speed,
    /// The AV's speed divided by the ring's `v_eq(L)` (`"speed-ratio"`), so that one subgoal ("hold 1.0")
    /// means the same on every circumference. The state holds `v_eq(L)` right after the observations.
    SpeedRatio,
    /// The AV's speed (m/s) and its gap to its leader (m, bumper to bumper, as observed: at most
    /// `5 × headway_scale`), two values per AV (`"speed-gap"`).
    SpeedGap,
}

impl Subgoal {
    /// Subgoal values per AV.
    pub fn per_av(self) -> usize {
        if self == Subgoal::SpeedGap { 2 } else { 1 }
    }

    /// State values this choice adds right after the observations: `v_eq(L)` for [`Subgoal::SpeedRatio`].
    pub fn extra_state(self) -> usize {
        usize::from(self == Subgoal::SpeedRatio)
    }
}

impl EndGoal {
    /// The end goal's dimension.
    pub fn dim(self) -> usize {
        match self {
            EndGoal::MeanStd => 2,
            EndGoal::Mean | EndGoal::WindowMean => 1,
        }
    }

    /// Names of the end goal's dimensions with their units (short: they label a picture's axes).
    pub fn names(self) -> Vec<String> {
        let names: &[&str] = match self {
            EndGoal::MeanStd => &["mean speed (m/s)", "speed spread (m/s)"],
            EndGoal::Mean => &["mean speed (m/s)"],
            EndGoal::WindowMean => &["window mean speed (m/s)"],
        };
        names.iter().map(|n| n.to_string()).collect()
    }

    /// State values this choice adds after (mean speed, speed std): 1 for [`EndGoal::WindowMean`], else 0.
    pub fn extra_state(self) -> usize {
        usize::from(self == EndGoal::WindowMean)
    }

    /// The end-goal projection of a traffic state (the observations, the mean speed, the speed std, then
    /// [`EndGoal::extra_state`] values) into `out` (`dim()` values).
    pub fn project(self, state: &[f32], out: &mut [f32]) {
        let stats = state.len() - 2 - self.extra_state();
        match self {
            EndGoal::MeanStd => out.copy_from_slice(&state[stats..stats + 2]),
            EndGoal::Mean => out[0] = state[stats],
            EndGoal::WindowMean => out[0] = state[stats + 2],
        }
    }

    /// The end-goal thresholds this choice keeps from `(mean, std)` thresholds.
    pub fn thresholds(self, t: [f32; 2]) -> Vec<f32> {
        t[..self.dim()].to_vec()
    }

    /// Writes the target `(goal speed, 0)`, or the goal speed alone, into `goal` (its first `dim()` values;
    /// a longer buffer keeps 0 after them).
    pub fn write_target(self, speed: f32, goal: &mut [f32]) {
        goal[0] = speed;
        if let Some(g) = goal.get_mut(1) {
            *g = 0.0;
        }
    }
}

impl Default for RingTaskParams {
    /// The current formulation, [`FORMULATION`].
    fn default() -> Self {
        Self::second()
    }
}

impl RingTaskParams {
    /// Formulation `f`'s values (1 or 2; see [`RingTaskParams::formulation`]).
    pub fn preset(f: u8) -> Result<Self, InvalidValue> {
        match f {
            1 => Ok(Self::first()),
            2 => Ok(Self::second()),
            _ => Err(bad("ring.formulation", format!("{f}: the formulations are 1 and 2"))),
        }
    }

    /// Formulation 1, also the value of every key missing from a configuration that is read.
    pub fn first() -> Self {
        Self {
            formulation: 1,
            ring: RingParams::default(),
            end_goal: EndGoal::MeanStd,
            end_thresholds: [0.5, 0.5],
            subgoal: Subgoal::Speed,
            sub_threshold: 0.5,
            sub_min: 0.0,
            sub_max: 10.0,
            sub_gap_max: 30.0,
            sub_gap_threshold: 2.0,
            success_window: 100,
            success_fraction: 0.9,
        }
    }

    /// Formulation 2.
    pub fn second() -> Self {
        Self {
            formulation: 2,
            end_goal: EndGoal::Mean,
            end_thresholds: [0.2, 0.5],
            sub_threshold: 1.0,
            sub_max: 6.0,
            ..Self::first()
        }
    }

    /// Whether the task values of formulation 2 are all these hold (the label aside).
    pub fn has_second_task_values(&self) -> bool {
        let s = Self::second();
        (self.end_goal, self.end_thresholds, self.subgoal, self.sub_threshold, self.sub_min, self.sub_max)
            == (s.end_goal, s.end_thresholds, s.subgoal, s.sub_threshold, s.sub_min, s.sub_max)
    }

    /// Range checks.
    pub fn validate(&self) -> Result<(), InvalidValue> {
        Self::preset(self.formulation)?;
        self.ring.validate()?;
        if self.ring.avs == 0 {
            return Err(bad("ring.avs", "the task needs at least one AV to act"));
        }
        if self.end_thresholds.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(bad("ring.end_thresholds", format!("{:?}: thresholds must be positive", self.end_thresholds)));
        }
        if !(self.sub_threshold.is_finite() && self.sub_threshold > 0.0) {
            return Err(bad("ring.sub_threshold", format!("{} must be positive", self.sub_threshold)));
        }
        if !(self.sub_max.is_finite() && self.sub_max > 0.0) {
            return Err(bad("ring.sub_max", "the largest subgoal speed must be positive"));
        }
        if !(self.sub_min.is_finite() && self.sub_min >= 0.0 && self.sub_min < self.sub_max) {
            return Err(bad("ring.sub_min", format!("must be in [0, sub_max = {})", self.sub_max)));
        }
        for (k, v) in [("sub_gap_max", self.sub_gap_max), ("sub_gap_threshold", self.sub_gap_threshold)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(&format!("ring.{k}"), "must be positive"));
            }
        }
        if self.success_window == 0 || self.success_window > self.ring.horizon {
            let (w, h) = (self.success_window, self.ring.horizon);
            return Err(bad("ring.success_window", format!("success_window = {w} must be in 1..=horizon ({h})")));
        }
        if !(self.success_fraction.is_finite() && self.success_fraction > 0.0) {
            return Err(bad("ring.success_fraction", "must be positive"));
        }
        Ok(())
    }
}

/// The ring task.
pub struct RingTask {
    p: RingTaskParams,
    spec: TaskSpec,
}

impl RingTask {
    /// The task with `p`.
    pub fn new(p: RingTaskParams) -> Result<Self, InvalidValue> {
        p.validate()?;
        let mut spec = traffic_spec(
            NAME,
            DESCRIPTION,
            p.ring.avs,
            p.ring.obs_per_av(),
            (p.end_goal, p.end_thresholds, p.sub_threshold, [p.sub_min, p.sub_max]),
            p.ring.horizon,
        );
        spec.state_dim += p.subgoal.extra_state();
        if p.subgoal == Subgoal::SpeedGap {
            // Per AV: (speed, gap).
            let per_av = |speed: f32, gap: f32| (0..p.ring.avs).flat_map(|_| [speed, gap]).collect::<Vec<f32>>();
            spec.subgoal_dim = p.subgoal.per_av() * p.ring.avs;
            spec.subgoal_thresholds = per_av(p.sub_threshold, p.sub_gap_threshold);
            spec.subgoal_low = per_av(p.sub_min, 0.0);
            spec.subgoal_high = per_av(p.sub_max, p.sub_gap_max);
        }
        Ok(Self { p, spec })
    }

    /// The parameters this task was made with (road and goal-conditioning).
    pub fn params(&self) -> &RingTaskParams {
        &self.p
    }
}

impl Task for RingTask {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        self.p.end_goal.project(state, out);
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        let (per, r) = (self.p.ring.obs_per_av(), &self.p.ring);
        match self.p.subgoal {
            Subgoal::Speed => project_av_speeds(state, per, r.speed_scale, out),
            Subgoal::SpeedRatio => {
                project_av_speeds(state, per, r.speed_scale, out);
                let v_eq = state[r.avs * per].max(f32::MIN_POSITIVE);
                out.iter_mut().for_each(|o| *o /= v_eq);
            }
            Subgoal::SpeedGap => {
                for (k, o) in out.chunks_exact_mut(2).enumerate() {
                    o[0] = state[k * per] * r.speed_scale as f32;
                    o[1] = state[k * per + 2] * r.headway_scale as f32;
                }
            }
        }
    }

    fn new_env(&self) -> Box<dyn Env> {
        Box::new(RingEnv::new(self.p.clone()))
    }

    fn goal_names(&self) -> (Vec<String>, Vec<String>) {
        let avs = self.p.ring.avs;
        let av = |k: usize| if avs == 1 { "AV".to_string() } else { format!("AV {k}") };
        let sub = (0..avs)
            .flat_map(|k| match self.p.subgoal {
                Subgoal::Speed => vec![format!("{} speed (m/s)", av(k))],
                Subgoal::SpeedRatio => vec![format!("{} speed / v_eq", av(k))],
                Subgoal::SpeedGap => vec![format!("{} speed (m/s)", av(k)), format!("{} gap (m)", av(k))],
            })
            .collect();
        (self.p.end_goal.names(), sub)
    }

    fn parallel_step(&self) -> bool {
        true
    }
}

/// One ring as an environment.
pub struct RingEnv {
    p: RingTaskParams,
    rings: Rings,
    v_eq: f64,
    window: VecDeque<f64>,
    ret: f64,
    actions: Vec<f64>,
}

impl RingEnv {
    /// A ring environment (reset it before stepping).
    pub fn new(p: RingTaskParams) -> Self {
        // The ring's own stream is unused: reset reseeds it from the episode's stream.
        let rings = Rings::new(p.ring.clone(), 1, 0, 0, 1).expect("validated by RingTask::new");
        Self {
            actions: vec![0.0; p.ring.avs],
            window: VecDeque::with_capacity(p.success_window),
            rings,
            v_eq: 0.0,
            ret: 0.0,
            p,
        }
    }

    /// The task's parameters this environment runs with.
    pub fn params(&self) -> &RingTaskParams {
        &self.p
    }

    /// The simulated ring.
    pub fn rings(&self) -> &Rings {
        &self.rings
    }

    /// The equilibrium speed of the current ring.
    pub fn v_eq(&self) -> f64 {
        self.v_eq
    }

    /// One step with AV actions `u` (`None`: the AVs drive as humans), writing the state.
    pub fn step_with(&mut self, actions: Option<&[f64]>, state: &mut [f32]) {
        match actions {
            Some(a) => self.rings.step(a),
            None => self.rings.step_as_humans(),
        }
        let info = self.rings.info(0);
        self.ret += info.reward;
        if self.window.len() == self.p.success_window {
            self.window.pop_front();
        }
        let stats = mean_std(self.rings.speeds(0));
        self.window.push_back(stats.0);
        self.write_state(state, stats);
    }

    /// The AVs' observations, then (with [`Subgoal::SpeedRatio`]) `v_eq(L)`, then `(mean, sd)` of all speeds,
    /// then (with [`EndGoal::WindowMean`]) the mean speed averaged over the success window so far (the current
    /// mean right after a reset).
    fn write_state(&self, state: &mut [f32], (m, sd): (f64, f64)) {
        let obs = self.rings.observation(0);
        for (s, o) in state.iter_mut().zip(obs) {
            *s = *o as f32;
        }
        if self.p.subgoal == Subgoal::SpeedRatio {
            state[obs.len()] = self.v_eq as f32;
        }
        let at = state.len() - 2 - self.p.end_goal.extra_state();
        state[at] = m as f32;
        state[at + 1] = sd as f32;
        if self.p.end_goal == EndGoal::WindowMean {
            state[at + 2] = self.window_mean().unwrap_or(m) as f32;
        }
    }

    /// The mean speed averaged over the success window so far (`None` before the first step).
    fn window_mean(&self) -> Option<f64> {
        (!self.window.is_empty()).then(|| self.window.iter().sum::<f64>() / self.window.len() as f64)
    }
}

/// The spec both traffic tasks share: `avs` actions in `[−1, 1]`; the state is `avs × obs_per_av` observation
/// values then (mean speed, speed std), then [`EndGoal::extra_state`] more values (the window mean of
/// [`EndGoal::WindowMean`]); the end goal is that pair, or one mean (`thresholds.0`, [`EndGoal::project`]), with
/// thresholds `thresholds.1`; the subgoal is each AV's speed in the range `thresholds.3` with threshold
/// `thresholds.2`; the episode runs `horizon` steps whatever the goal.
pub(crate) fn traffic_spec(
    name: &str,
    description: &str,
    avs: usize,
    obs_per_av: usize,
    thresholds: (EndGoal, [f32; 2], f32, [f32; 2]),
    horizon: usize,
) -> TaskSpec {
    let (end_goal, end, sub, [sub_low, sub_high]) = thresholds;
    TaskSpec {
        name: name.into(),
        description: description.into(),
        state_dim: avs * obs_per_av + 2 + end_goal.extra_state(),
        action_dim: avs,
        action_low: vec![-1.0; avs],
        action_high: vec![1.0; avs],
        end_goal_dim: end_goal.dim(),
        end_goal_thresholds: end_goal.thresholds(end),
        subgoal_dim: avs,
        subgoal_thresholds: vec![sub; avs],
        subgoal_low: vec![sub_low; avs],
        subgoal_high: vec![sub_high; avs],
        max_actions: horizon,
        terminate_on_goal: false,
    }
}

/// The subgoal projection of a traffic state: each AV's own speed (the first value of its observation block).
pub(crate) fn project_av_speeds(state: &[f32], per: usize, speed_scale: f64, out: &mut [f32]) {
    for (k, o) in out.iter_mut().enumerate() {
        *o = state[k * per] * speed_scale as f32;
    }
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

impl Env for RingEnv {
    fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
        use rand::RngExt;
        self.rings.reseed(0, rng.random());
        self.rings.reset(0);
        self.v_eq = self.p.ring.v_eq(self.rings.length(0));
        self.p.end_goal.write_target(self.v_eq as f32, goal);
        self.window.clear();
        self.ret = 0.0;
        self.write_state(state, mean_std(self.rings.speeds(0)));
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
        self.rings.info(0).collision
    }

    fn as_any(&self) -> Option<&dyn std::any::Any> {
        Some(self)
    }

    fn episode_metrics(&self) -> Option<TaskMetrics> {
        let full = self.window.len() == self.p.success_window && !self.rings.info(0).collision;
        let mean = self.window_mean().unwrap_or(0.0);
        Some(TaskMetrics { success: full && mean >= self.p.success_fraction * self.v_eq, ret: self.ret, measure: mean })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::{BatchEnv, make_rng};
    use std::sync::Arc;

    /// Formulation 1 on a short road: the tests below that concern its rules name what they change.
    fn short() -> RingTaskParams {
        let mut p = RingTaskParams::first();
        p.ring.warmup = 300;
        p.ring.horizon = 200;
        p
    }

    #[test]
    fn reset_sets_the_v_eq_goal_and_the_state_holds_speed_statistics() {
        let t = RingTask::new(short()).unwrap();
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; t.spec().state_dim], vec![0.0; 2]);
        e.reset(&mut make_rng(1, 0, 0), true, &mut s, &mut g);
        assert!((3.0..=5.3).contains(&g[0]) && g[1] == 0.0, "{g:?}");
        let mut end = [0.0; 2];
        t.project_end(&s, &mut end);
        assert!(end[0] > 0.0 && end[1] > 0.0, "{end:?}");
        let mut sub = [0.0; 1];
        t.project_sub(&s, &mut sub);
        assert_eq!(sub[0], s[0], "the AV's speed");
    }

    #[test]
    fn episodes_run_the_whole_horizon_and_report_their_own_success_and_return() {
        let t: Arc<dyn Task> = Arc::new(RingTask::new(short()).unwrap());
        assert!(!t.spec().terminate_on_goal);
        // An AV that stops (u = −1) holds everyone up; one holding its speed (u = 0) after this short warm-up,
        // before a wave has formed, keeps the flow near v_eq: both outcomes occur, so success is not constant.
        for (u, want) in [(-1.0f32, false), (0.0, true)] {
            let mut b = BatchEnv::new(t.clone(), 1, 4, 0, 1).unwrap();
            b.reset(0, true);
            let (mut means, mut ret) = (Vec::new(), 0.0);
            for _ in 0..200 {
                b.step(&[u]);
                assert!(!b.terminated(0));
                let n = t.spec().state_dim;
                let m = f64::from(b.state(0)[n - 2]);
                means.push(m);
                ret += 0.1 * m * m;
            }
            let m = b.episode_metrics(0).unwrap();
            let tail = means[100..].iter().sum::<f64>() / 100.0;
            let v_eq = f64::from(b.goal(0)[0]);
            // Success is the mean speed of the last 100 steps against 0.9 v_eq; the return sums the reward.
            assert_eq!(m.success, tail >= 0.9 * v_eq, "{m:?}, tail {tail}, v_eq {v_eq}");
            assert_eq!(m.success, want, "u = {u}: tail mean {tail} vs v_eq {v_eq}");
            assert!((m.ret - ret).abs() < 1e-3 * ret.max(1.0), "{} vs {ret}", m.ret);
        }
    }

    #[test]
    fn goal_names_name_every_dimension() {
        for end_goal in [EndGoal::MeanStd, EndGoal::Mean, EndGoal::WindowMean] {
            for subgoal in [Subgoal::Speed, Subgoal::SpeedRatio, Subgoal::SpeedGap] {
                let t = RingTask::new(RingTaskParams { end_goal, subgoal, ..short() }).unwrap();
                let (end, sub) = t.goal_names();
                assert_eq!((end.len(), sub.len()), (t.spec().end_goal_dim, t.spec().subgoal_dim), "{end:?} {sub:?}");
            }
        }
        let (end, sub) = RingTask::new(short()).unwrap().goal_names();
        assert_eq!(
            (end, sub),
            (vec!["mean speed (m/s)".to_string(), "speed spread (m/s)".into()], vec!["AV speed (m/s)".into()])
        );
    }

    #[test]
    fn an_av_that_follows_the_equilibrium_speed_everywhere_succeeds() {
        // No noise and no perturbation: uniform flow from the start accelerates to v_eq; the AV keeps pace.
        let mut p = short();
        p.ring.noise = 0.0;
        p.ring.init_perturbation = 0.0;
        p.ring.warmup = 1500;
        let t = RingTask::new(p).unwrap();
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; t.spec().state_dim], vec![0.0; 2]);
        e.reset(&mut make_rng(2, 0, 0), true, &mut s, &mut g);
        for _ in 0..200 {
            // Hold speed at v_eq: accelerate below it, brake above it.
            let u = ((g[0] - s[0]) * 2.0).clamp(-1.0, 1.0);
            e.step(&[u], &mut s);
        }
        let m = e.episode_metrics().unwrap();
        assert!(m.success, "mean speed {} vs v_eq {}", s[s.len() - 2], g[0]);
    }

    #[test]
    fn a_mean_speed_end_goal_keeps_the_mean_alone_and_its_first_threshold() {
        let p = RingTaskParams { end_goal: EndGoal::Mean, end_thresholds: [0.4, 9.0], ..short() };
        let t = RingTask::new(p).unwrap();
        let spec = t.spec();
        assert_eq!((spec.end_goal_dim, spec.end_goal_thresholds.clone()), (1, vec![0.4]));
        // The state is the same as with the default end goal: both statistics stay in it.
        let d = RingTask::new(short()).unwrap();
        assert_eq!(spec.state_dim, d.spec().state_dim);
        assert_eq!(d.spec().end_goal_dim, 2);
        assert_eq!(d.spec().subgoal_high, vec![10.0]);
        let narrow = RingTask::new(RingTaskParams { sub_max: 6.0, ..short() }).unwrap();
        assert_eq!((narrow.spec().subgoal_low.clone(), narrow.spec().subgoal_high.clone()), (vec![0.0], vec![6.0]));
        let above = RingTask::new(RingTaskParams { sub_min: 2.0, sub_max: 6.0, ..short() }).unwrap();
        assert_eq!((above.spec().subgoal_low.clone(), above.spec().subgoal_high.clone()), (vec![2.0], vec![6.0]));
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; spec.state_dim], vec![0.0; 1]);
        e.reset(&mut make_rng(1, 0, 0), true, &mut s, &mut g);
        // The same ring and target as the default task's reset on the same stream.
        let (mut s2, mut g2) = (vec![0.0; spec.state_dim], vec![0.0; 2]);
        d.new_env().reset(&mut make_rng(1, 0, 0), true, &mut s2, &mut g2);
        assert_eq!((s.clone(), g[0], g2[1]), (s2, g2[0], 0.0));
        e.step(&[0.3], &mut s);
        let mut end = [0.0; 1];
        t.project_end(&s, &mut end);
        assert_eq!(end[0], s[s.len() - 2], "the mean speed");
        // A two-value goal buffer (as `hacesak simulate` passes) gets the target and a 0.
        let mut g3 = [7.0; 2];
        EndGoal::Mean.write_target(4.0, &mut g3);
        assert_eq!(g3, [4.0, 0.0]);
    }

    #[test]
    fn a_window_mean_end_goal_is_the_running_success_measure() {
        let p = RingTaskParams { end_goal: EndGoal::WindowMean, success_window: 50, ..short() };
        let t = RingTask::new(p).unwrap();
        let d = RingTask::new(short()).unwrap();
        let spec = t.spec();
        assert_eq!((spec.state_dim, spec.end_goal_dim), (d.spec().state_dim + 1, 1));
        let mut e = t.new_env();
        let (mut s, mut g) = (vec![0.0; spec.state_dim], vec![0.0; 1]);
        e.reset(&mut make_rng(3, 0, 0), true, &mut s, &mut g);
        let n = s.len();
        let mut end = [0.0; 1];
        t.project_end(&s, &mut end);
        assert_eq!(end[0], s[n - 3], "right after a reset: the current mean");
        let mut means = Vec::new();
        for k in 0..80 {
            e.step(&[if k < 40 { -1.0 } else { 1.0 }], &mut s);
            means.push(f64::from(s[n - 3]));
            let tail = &means[means.len().saturating_sub(50)..];
            let want = tail.iter().sum::<f64>() / tail.len() as f64;
            t.project_end(&s, &mut end);
            assert!((f64::from(end[0]) - want).abs() < 1e-4, "step {k}: {} vs {want}", end[0]);
        }
        // The projection is the measure the episode's success is judged on.
        let m = e.episode_metrics().unwrap();
        assert!((m.measure - f64::from(end[0])).abs() < 1e-4, "{m:?} vs {}", end[0]);
    }

    #[test]
    fn a_speed_ratio_subgoal_divides_by_v_eq_which_the_state_holds() {
        let p = RingTaskParams { subgoal: Subgoal::SpeedRatio, sub_max: 1.5, sub_threshold: 0.2, ..short() };
        let t = RingTask::new(p).unwrap();
        let d = RingTask::new(short()).unwrap();
        let spec = t.spec();
        assert_eq!(spec.state_dim, d.spec().state_dim + 1);
        assert_eq!(
            (spec.subgoal_dim, spec.subgoal_high.clone(), spec.subgoal_thresholds.clone()),
            (1, vec![1.5], vec![0.2])
        );
        let (mut s, mut g) = (vec![0.0; spec.state_dim], vec![0.0; 2]);
        let (mut s2, mut g2) = (vec![0.0; d.spec().state_dim], vec![0.0; 2]);
        let (mut e, mut e2) = (t.new_env(), d.new_env());
        e.reset(&mut make_rng(4, 0, 0), true, &mut s, &mut g);
        e2.reset(&mut make_rng(4, 0, 0), true, &mut s2, &mut g2);
        for _ in 0..30 {
            e.step(&[0.4], &mut s);
            e2.step(&[0.4], &mut s2);
        }
        // The same ring: the observations, then v_eq, then the statistics of the default layout.
        let obs = spec.state_dim - 3;
        assert_eq!(&s[..obs], &s2[..obs]);
        assert_eq!(s[obs], g[0], "v_eq(L), the end goal's target");
        assert_eq!(&s[obs + 1..], &s2[obs..]);
        let mut end = [0.0; 2];
        t.project_end(&s, &mut end);
        assert_eq!(end, [s2[obs], s2[obs + 1]], "the end goal is unchanged");
        let mut sub = [0.0; 1];
        t.project_sub(&s, &mut sub);
        assert!((sub[0] - s[0] / g[0]).abs() < 1e-6 && sub[0] > 0.0, "{sub:?}");
    }

    #[test]
    fn a_speed_gap_subgoal_holds_each_avs_speed_and_gap_in_metres() {
        let mut p = RingTaskParams { subgoal: Subgoal::SpeedGap, sub_max: 6.0, sub_gap_max: 25.0, ..short() };
        p.ring.avs = 2;
        p.sub_gap_threshold = 3.0;
        let t = RingTask::new(p.clone()).unwrap();
        let spec = t.spec();
        assert_eq!(spec.subgoal_dim, 4);
        assert_eq!(spec.subgoal_low, vec![0.0, 0.0, 0.0, 0.0]);
        assert_eq!(spec.subgoal_high, vec![6.0, 25.0, 6.0, 25.0]);
        assert_eq!(spec.subgoal_thresholds, vec![0.5, 3.0, 0.5, 3.0]);
        let (mut s, mut g) = (vec![0.0; spec.state_dim], vec![0.0; 2]);
        let mut e = t.new_env();
        e.reset(&mut make_rng(5, 0, 0), true, &mut s, &mut g);
        e.step(&[0.0, 0.0], &mut s);
        let ring = e.as_any().unwrap().downcast_ref::<RingEnv>().unwrap().rings();
        let mut sub = [0.0; 4];
        t.project_sub(&s, &mut sub);
        let per = p.ring.obs_per_av();
        for k in 0..2 {
            let o = &ring.observation(0)[k * per..];
            assert_eq!(sub[2 * k], o[0] as f32, "AV {k}'s speed");
            assert!((f64::from(sub[2 * k + 1]) - o[2] * p.ring.headway_scale).abs() < 1e-4, "AV {k}'s gap");
            assert!(sub[2 * k + 1] > 0.0, "{sub:?}");
        }
    }

    #[test]
    fn formulation_2_is_the_default_and_a_missing_key_reads_as_formulation_1() {
        let d = RingTaskParams::default();
        assert_eq!(
            (d.formulation, d.end_goal, d.end_thresholds[0], d.sub_max, d.sub_threshold),
            (2, EndGoal::Mean, 0.2, 6.0, 1.0)
        );
        assert!(d.has_second_task_values() && !RingTaskParams::first().has_second_task_values());
        assert_eq!(RingTaskParams::preset(1).unwrap(), RingTaskParams::first());
        assert_eq!(RingTaskParams::preset(2).unwrap(), d);
        assert!(RingTaskParams::preset(3).err().unwrap().to_string().contains("ring.formulation"));
        // A table written before the task keys existed (the road's keys only) is formulation 1's task.
        let old: RingTaskParams = toml::from_str("noise = 0.2\nvehicles = 22\n").unwrap();
        assert_eq!(old, RingTaskParams::first());
        // Every key given is kept; only the missing ones come from formulation 1.
        let mixed: RingTaskParams = toml::from_str("end_goal = \"mean\"\nsub_max = 6.0\n").unwrap();
        assert_eq!(
            (mixed.formulation, mixed.end_goal, mixed.sub_max, mixed.sub_threshold),
            (1, EndGoal::Mean, 6.0, 0.5)
        );
        let t = RingTask::new(d).unwrap();
        assert_eq!(t.spec().end_goal_dim, 1, "formulation 2's end goal is the mean speed alone");
        let p = RingTaskParams { formulation: 0, ..Default::default() };
        assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.formulation"));
    }

    #[test]
    fn bad_task_parameters_are_rejected() {
        let mut p = RingTaskParams::default();
        p.ring.avs = 0;
        assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.avs"));
        let p = RingTaskParams { success_window: 5000, ..Default::default() };
        assert!(RingTask::new(p).err().unwrap().to_string().contains("success_window"));
        for m in [0.0, -1.0, f32::NAN] {
            let p = RingTaskParams { sub_max: m, ..Default::default() };
            assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.sub_max"), "{m}");
        }
        for m in [-0.5, 10.0, 12.0, f32::NAN] {
            let p = RingTaskParams { sub_min: m, ..Default::default() };
            assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.sub_min"), "{m}");
        }
        for m in [0.0, -1.0, f32::INFINITY] {
            let p = RingTaskParams { sub_gap_max: m, ..Default::default() };
            assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.sub_gap_max"), "{m}");
            let p = RingTaskParams { sub_gap_threshold: m, ..Default::default() };
            assert!(RingTask::new(p).err().unwrap().to_string().contains("ring.sub_gap_threshold"), "{m}");
        }
    }
}
