//! Batched goal-conditioned environment API for hacesak.
//!
//! A *task* ([`Task`]) describes a goal-conditioned control problem: its spaces ([`TaskSpec`]), its goal
//! projections, and how to make one simulator instance ([`Env`]). A [`BatchEnv`] holds `n` instances of one
//! task and steps them together; each instance is reset on its own, so different episodes can end at different
//! times. States, goals and actions live in contiguous row-major `f32` arrays (`n × dim`).
//!
//! A task declares itself to the registry (`hacesak_envs`) with a [`decl::TaskDecl`]: its parameters, presets
//! and what its pictures need, so that the runner and the tools know no task by name.
//!
//! Determinism: every instance owns a random stream derived from `(seed, stream, index)` only, so results do not
//! depend on how many threads step the batch.
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::sync::Arc;

use rand::SeedableRng;
use rayon::prelude::*;

pub mod decl;

/// The random number generator used everywhere in hacesak (small, fast, serialisable state).
pub type Rng = rand_pcg::Pcg64Mcg;

/// Derives a well-mixed 64-bit seed from a base seed and two stream identifiers (SplitMix64 finaliser).
pub fn derive_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        .wrapping_add(stream.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(index.wrapping_mul(0xD1B5_4A32_D192_ED03))
        .wrapping_add(0x2545_F491_4F6C_DD1D);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Row `e` of a flat buffer of rows of `d` values each (`n × d` row-major, as the batch's states, goals and
/// actions are): `v[e·d..(e+1)·d]`.
#[inline]
pub fn row<T>(v: &[T], e: usize, d: usize) -> &[T] {
    &v[e * d..(e + 1) * d]
}

/// [`row`], mutable.
#[inline]
pub fn row_mut<T>(v: &mut [T], e: usize, d: usize) -> &mut [T] {
    &mut v[e * d..(e + 1) * d]
}

/// The random streams of a run, by name: every draw of a run comes from `make_rng(seed, stream, index)` with one
/// of these (the mini-agents' streams are [`streams::AGENT`] plus an offset, [`streams::AGENT_EVAL`] for
/// evaluation coordinators). Their values are part of what a seed means: changing one changes every run.
pub mod streams {
    /// Training environments (index: the environment).
    pub const ENV_TRAIN: u64 = 1;
    /// Evaluation environments (the same episodes at every evaluation).
    pub const ENV_EVAL: u64 = 2;
    /// The held-out samples behind `clark_held_out` (index: the metrics row).
    pub const HELD_OUT: u64 = 3;
    /// The mini-agents' exploration and hindsight draws (index: the environment).
    pub const AGENT: u64 = 11;
    /// The offset of evaluation coordinators' mini-agent streams (`AGENT + AGENT_EVAL`).
    pub const AGENT_EVAL: u64 = 100;
    /// Network initialisation (index: the level).
    pub const INIT: u64 = 21;
    /// Minibatch sampling, the actor-critic's and revision 2's surprise explorer's (index: the level).
    pub const SAMPLE: u64 = 22;
    /// Revision 3's surprise explorer: which executed rows go to the held-out set (index: the level).
    pub const SURPRISE_ROUTE: u64 = 23;
    /// Revision 3's surprise explorer: its training draws, Clark's minibatches and Lewis's `ε` (index: the
    /// level).
    pub const SURPRISE_TRAIN: u64 = 24;
    /// The probe of each level's actor at an evaluation (`saturated_i`, `goal_sensitivity_i`; index: the
    /// metrics row). It draws nothing training uses.
    pub const HEALTH: u64 = 25;
    /// `hacesak bench`'s synthetic inputs.
    pub const BENCH: u64 = 99;
    /// `hacesak inspect`'s probe states (index: the probe).
    pub const INSPECT: u64 = 0x1A5_EC7;
    /// The report's bootstrap of interquartile means.
    pub const BOOTSTRAP_IQM: u64 = 77;
    /// The report's bootstrap of probabilities of improvement.
    pub const BOOTSTRAP_IMPROVEMENT: u64 = 78;

    /// Every stream a run or a tool draws from, with its name.
    pub const ALL: [(&str, u64); 15] = [
        ("ENV_TRAIN", ENV_TRAIN),
        ("ENV_EVAL", ENV_EVAL),
        ("HELD_OUT", HELD_OUT),
        ("AGENT", AGENT),
        ("AGENT + AGENT_EVAL", AGENT + AGENT_EVAL),
        ("AGENT_EVAL", AGENT_EVAL),
        ("INIT", INIT),
        ("SAMPLE", SAMPLE),
        ("SURPRISE_ROUTE", SURPRISE_ROUTE),
        ("SURPRISE_TRAIN", SURPRISE_TRAIN),
        ("HEALTH", HEALTH),
        ("BENCH", BENCH),
        ("INSPECT", INSPECT),
        ("BOOTSTRAP_IQM", BOOTSTRAP_IQM),
        ("BOOTSTRAP_IMPROVEMENT", BOOTSTRAP_IMPROVEMENT),
    ];

    #[cfg(test)]
    mod tests {
        #[test]
        fn no_two_streams_share_an_identifier() {
            for (i, a) in super::ALL.iter().enumerate() {
                for b in &super::ALL[i + 1..] {
                    assert_ne!(a.1, b.1, "{} and {} are one stream", a.0, b.0);
                }
            }
        }
    }
}

/// Makes an [`Rng`] from a base seed and stream identifiers (see [`derive_seed`]).
pub fn make_rng(seed: u64, stream: u64, index: u64) -> Rng {
    Rng::seed_from_u64(derive_seed(seed, stream, index))
}

/// A setting with a value that is not allowed: the one shape of every "bad key" error of the workspace (task
/// parameters, the algorithm's hyperparameters, a run's configuration), naming the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid value for `{key}`: {msg}")]
pub struct InvalidValue {
    /// The dotted key, e.g. `hac.horizon` or `env.ring.noise`.
    pub key: String,
    /// What is wrong.
    pub msg: String,
}

impl InvalidValue {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> Self {
        Self { key: key.into(), msg: msg.into() }
    }

    /// The same error with its key under `prefix` (`prefix.key`).
    pub fn under(self, prefix: &str) -> Self {
        Self { key: format!("{prefix}.{}", self.key), msg: self.msg }
    }
}

/// Errors of the environment API.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A batch must hold at least one environment.
    #[error("the number of environments must be at least 1 (got {0})")]
    ZeroEnvs(usize),
    /// A task parameter is invalid.
    #[error(transparent)]
    Invalid(#[from] InvalidValue),
    /// The thread pool could not be built.
    #[error("could not build a thread pool: {0}")]
    ThreadPool(String),
}

/// The static description of a goal-conditioned task: dimensions, bounds, thresholds and budgets.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// Registry name, e.g. `point-four-rooms`.
    pub name: String,
    /// One-line description for `hacesak envs`.
    pub description: String,
    /// Dimension of the state vector every level observes.
    pub state_dim: usize,
    /// Dimension of the primitive action.
    pub action_dim: usize,
    /// Lower bound of each primitive action dimension.
    pub action_low: Vec<f32>,
    /// Upper bound of each primitive action dimension.
    pub action_high: Vec<f32>,
    /// Dimension of the end-goal space (`proj_end(s)`).
    pub end_goal_dim: usize,
    /// Per-dimension end-goal thresholds: reached ⇔ `|g − proj_end(s)| ≤ thr` in every dimension.
    pub end_goal_thresholds: Vec<f32>,
    /// Dimension of the subgoal space (`proj_sub(s)`).
    pub subgoal_dim: usize,
    /// Per-dimension subgoal thresholds.
    pub subgoal_thresholds: Vec<f32>,
    /// Lower bound of each subgoal dimension (the action space of levels above 0).
    pub subgoal_low: Vec<f32>,
    /// Upper bound of each subgoal dimension.
    pub subgoal_high: Vec<f32>,
    /// Primitive-step budget of one episode.
    pub max_actions: usize,
    /// Whether reaching the end goal ends the episode.
    pub terminate_on_goal: bool,
}

impl TaskSpec {
    /// Checks the internal consistency of the spec (lengths and bound order).
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |key: &str, msg: String| Err(InvalidValue::new(format!("{}.{key}", self.name), msg).into());
        let lens = [
            ("action_low", self.action_low.len(), self.action_dim),
            ("action_high", self.action_high.len(), self.action_dim),
            ("end_goal_thresholds", self.end_goal_thresholds.len(), self.end_goal_dim),
            ("subgoal_thresholds", self.subgoal_thresholds.len(), self.subgoal_dim),
            ("subgoal_low", self.subgoal_low.len(), self.subgoal_dim),
            ("subgoal_high", self.subgoal_high.len(), self.subgoal_dim),
        ];
        for (key, got, want) in lens {
            if got != want {
                return bad(key, format!("length {got}, expected {want}"));
            }
        }
        for (lo, hi) in
            self.action_low.iter().zip(&self.action_high).chain(self.subgoal_low.iter().zip(&self.subgoal_high))
        {
            if lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less) {
                return bad("bounds", format!("lower bound {lo} is not below upper bound {hi}"));
            }
        }
        if self.max_actions == 0 {
            return bad("max_actions", "must be at least 1".into());
        }
        Ok(())
    }
}

/// Whether `achieved` lies within `thresholds` of `goal` in every dimension (equality counts as reached).
#[inline]
pub fn goal_reached(goal: &[f32], achieved: &[f32], thresholds: &[f32]) -> bool {
    goal.iter().zip(achieved).zip(thresholds).all(|((g, a), t)| (g - a).abs() <= *t)
}

/// A goal-conditioned task: spaces, projections and a factory of simulator instances.
pub trait Task: Send + Sync {
    /// The task's spaces and budgets.
    fn spec(&self) -> &TaskSpec;
    /// Projects a state into the end-goal space (`out.len() == end_goal_dim`).
    fn project_end(&self, state: &[f32], out: &mut [f32]);
    /// Projects a state into the subgoal space (`out.len() == subgoal_dim`).
    fn project_sub(&self, state: &[f32], out: &mut [f32]);
    /// Makes one simulator instance.
    fn new_env(&self) -> Box<dyn Env>;
    /// Whether one step is expensive enough that a batch should step its instances in parallel.
    fn parallel_step(&self) -> bool {
        false
    }
    /// Names of the end-goal and the subgoal dimensions, with their units, for pictures (`plot-episode`);
    /// empty, the default: pictures number the dimensions.
    fn goal_names(&self) -> (Vec<String>, Vec<String>) {
        (Vec::new(), Vec::new())
    }
    /// Takes the first error one of this task's environments met since the last call, if any: an exception of a
    /// task written in Python, say, whose environment then ends its episode at once (the [`Env`] calls have no
    /// error path). A trainer asks after every episode's end and stops there, with a checkpoint, reporting it;
    /// none by default. Each task instance has its own: two trainings in one process never see each other's.
    fn take_failure(&self) -> Option<TaskFailure> {
        None
    }
}

/// An error an environment of a [`Task`] met ([`Task::take_failure`]); the task's own error type, boxed (a
/// Python exception for tasks defined in Python, which the Python package raises again as it was).
pub type TaskFailure = Box<dyn std::error::Error + Send + Sync>;

/// One simulator instance of a [`Task`].
pub trait Env: Send {
    /// Samples an end goal (training or test distribution) and resets the simulator; writes the initial state
    /// and the goal.
    fn reset(&mut self, rng: &mut Rng, train: bool, state: &mut [f32], goal: &mut [f32]);
    /// Applies one primitive action (already within bounds) and writes the next state.
    fn step(&mut self, action: &[f32], state: &mut [f32]);
    /// Whether the episode has ended by the task's own rule (a traffic collision, say) before its budget.
    fn terminated(&self) -> bool {
        false
    }
    /// The concrete environment, for tools that read more than the state (a traffic trajectory, say).
    fn as_any(&self) -> Option<&dyn std::any::Any> {
        None
    }
    /// The task's own measures of the episode so far, where they differ from HAC's goal test and −1 per step
    /// (read when an episode ends).
    fn episode_metrics(&self) -> Option<TaskMetrics> {
        None
    }
}

/// A task's own measures of an episode (see [`Env::episode_metrics`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskMetrics {
    /// The task's success definition.
    pub success: bool,
    /// The task's own return (its native reward, summed).
    pub ret: f64,
    /// The task's own headline measure (traffic: the mean speed, m/s, over the steps its success judges).
    pub measure: f64,
}

/// `n` instances of one task, stepped together, each with its own random stream.
pub struct BatchEnv {
    task: Arc<dyn Task>,
    envs: Vec<Box<dyn Env>>,
    rngs: Vec<Rng>,
    states: Vec<f32>,
    goals: Vec<f32>,
    pool: Option<rayon::ThreadPool>,
}

impl BatchEnv {
    /// Makes `n` instances; instance `i` draws from `make_rng(seed, stream, i)`. `threads > 1` steps them in
    /// parallel when the task says stepping is expensive. Nothing is reset yet: call [`BatchEnv::reset`].
    pub fn new(task: Arc<dyn Task>, n: usize, seed: u64, stream: u64, threads: usize) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::ZeroEnvs(n));
        }
        task.spec().validate()?;
        let spec = task.spec().clone();
        let pool = if threads > 1 && task.parallel_step() && n > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| EnvError::ThreadPool(e.to_string()))?,
            )
        } else {
            None
        };
        Ok(Self {
            envs: (0..n).map(|_| task.new_env()).collect(),
            rngs: (0..n).map(|i| make_rng(seed, stream, i as u64)).collect(),
            states: vec![0.0; n * spec.state_dim],
            goals: vec![0.0; n * spec.end_goal_dim],
            task,
            pool,
        })
    }

    /// The task whose instances this batch steps.
    pub fn task(&self) -> &Arc<dyn Task> {
        &self.task
    }

    /// Threads stepping the instances (1 when they step on the caller's thread).
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, rayon::ThreadPool::current_num_threads)
    }

    /// The number of instances.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a batch holds at least one instance.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets instance `i` with a new goal.
    pub fn reset(&mut self, i: usize, train: bool) {
        let sd = self.task.spec().state_dim;
        let gd = self.task.spec().end_goal_dim;
        self.envs[i].reset(&mut self.rngs[i], train, row_mut(&mut self.states, i, sd), row_mut(&mut self.goals, i, gd));
    }

    /// Steps every instance with its row of `actions` (`n × action_dim`).
    pub fn step(&mut self, actions: &[f32]) {
        self.step_rows(actions, None);
    }

    /// Steps only the instances with `active[i]` (inactive rows of `actions` are ignored).
    pub fn step_where(&mut self, actions: &[f32], active: &[bool]) {
        self.step_rows(actions, Some(active));
    }

    fn step_rows(&mut self, actions: &[f32], active: Option<&[bool]>) {
        let spec = self.task.spec();
        let (sd, ad) = (spec.state_dim, spec.action_dim);
        debug_assert_eq!(actions.len(), self.envs.len() * ad);
        let on = |i: usize| active.is_none_or(|a| a[i]);
        let envs = &mut self.envs;
        let states = &mut self.states;
        match &self.pool {
            Some(pool) => pool.install(|| {
                envs.par_iter_mut().zip(states.par_chunks_mut(sd)).zip(actions.par_chunks(ad)).enumerate().for_each(
                    |(i, ((e, s), a))| {
                        if on(i) {
                            e.step(a, s)
                        }
                    },
                );
            }),
            None => {
                for (i, ((e, s), a)) in envs.iter_mut().zip(states.chunks_mut(sd)).zip(actions.chunks(ad)).enumerate() {
                    if on(i) {
                        e.step(a, s);
                    }
                }
            }
        }
    }

    /// Instance `i`.
    pub fn env(&self, i: usize) -> &dyn Env {
        self.envs[i].as_ref()
    }

    /// Whether instance `i`'s episode ended by the task's own rule ([`Env::terminated`]).
    pub fn terminated(&self, i: usize) -> bool {
        self.envs[i].terminated()
    }

    /// Instance `i`'s own episode measures ([`Env::episode_metrics`]).
    pub fn episode_metrics(&self, i: usize) -> Option<TaskMetrics> {
        self.envs[i].episode_metrics()
    }

    /// All states, `n × state_dim`.
    pub fn states(&self) -> &[f32] {
        &self.states
    }

    /// The state of instance `i`.
    pub fn state(&self, i: usize) -> &[f32] {
        let sd = self.task.spec().state_dim;
        row(&self.states, i, sd)
    }

    /// The end goal of instance `i`.
    pub fn goal(&self, i: usize) -> &[f32] {
        let gd = self.task.spec().end_goal_dim;
        row(&self.goals, i, gd)
    }

    /// The random streams of all instances (for checkpoints).
    pub fn rngs(&self) -> &[Rng] {
        &self.rngs
    }

    /// Replaces the random streams (when resuming from a checkpoint).
    pub fn set_rngs(&mut self, rngs: Vec<Rng>) {
        assert_eq!(rngs.len(), self.rngs.len(), "one random stream per instance");
        self.rngs = rngs;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_test_is_inclusive_per_dimension() {
        assert!(goal_reached(&[0.0, 1.0], &[0.5, 1.0], &[0.5, 0.0]));
        assert!(!goal_reached(&[0.0, 1.0], &[0.5, 1.01], &[0.5, 0.0]));
    }

    #[test]
    fn derived_seeds_differ_by_stream_and_index() {
        let a = derive_seed(1, 0, 0);
        assert_ne!(a, derive_seed(1, 0, 1));
        assert_ne!(a, derive_seed(1, 1, 0));
        assert_ne!(a, derive_seed(2, 0, 0));
        assert_eq!(a, derive_seed(1, 0, 0));
    }

    #[test]
    fn rows_are_consecutive_slices_of_d_values() {
        let mut v: Vec<f32> = (0..6).map(|x| x as f32).collect();
        assert_eq!(row(&v, 0, 3), &[0.0, 1.0, 2.0]);
        assert_eq!(row(&v, 1, 3), &[3.0, 4.0, 5.0]);
        assert_eq!(row(&v, 2, 2), &[4.0, 5.0]);
        row_mut(&mut v, 1, 2).copy_from_slice(&[9.0, 8.0]);
        assert_eq!(v, [0.0, 1.0, 9.0, 8.0, 4.0, 5.0]);
    }
}
