//! IterHAC (`docs/reference/algorithm.md` §2, seed Alg. 1): HAC's recursion turned into explicit per-environment state,
//! so one coordinator advances `n` environments in lock-step and evaluates each level's policy once per step,
//! batched over the environments that need a decision from it.
//!
//! The episode core is stepped by its caller: [`IterHac::begin_episode`] (an environment the caller reset),
//! [`IterHac::act`] (observations in, primitive actions out: phase 2 below) and [`IterHac::observe`] (the
//! observations after the step: phase 4, with the episode rules of [`crate::episode`]). [`IterHac::step`] is
//! the loop over it for a [`BatchEnv`] the coordinator steps itself (the runner's training and evaluation,
//! `simulate --policy`); [`crate::GreedyPolicy`] drives it for environments someone else steps (`hacesak.load`).
//! A batched task (the traffic engine's `Rings`, which steps many rings at once) would plug in behind
//! [`Stepped`]: `act` for every ring, one batched step, `observe` on the batch's states and ends.
//!
//! One [`IterHac::step`]:
//! 1. **reset** the environments whose episode ended (each on its own) and [`IterHac::begin_episode`] them;
//! 2. **act, top-down**: for level `i = k−1 … 0`, gather the environments whose level `i` must choose (its
//!    attempt just ended, or a parent just handed it a new goal), evaluate level `i`'s policy once on that
//!    sub-batch, perturb each row with that environment's own random stream ([`crate::explore`]), and hand the
//!    result to level `i−1` as its new goal (opening a new attempt sequence there);
//! 3. **step** the environments with the primitive actions;
//! 4. **record, bottom-up**: level 0's attempt always ends; level `i > 0`'s attempt ends when level `i−1`'s
//!    sequence ended. For each ended attempt: the action-replay transition (hindsight action for `i > 0`), the
//!    subgoal-testing penalty if the emitted subgoal was tested and the child maxed out, and, when the level's own
//!    sequence ends (its goal or a higher one reached, `H` attempts used, or the step budget used), its
//!    hindsight-goal transitions ([`crate::hindsight`]).
//!
//! An episode ends when the top level's sequence ends, except on a task that runs its whole horizon
//! (`terminate_on_goal = false`, the traffic tasks): there only the step budget or the environment ends it, and
//! in training a top-level sequence that used its `H` attempts is followed by a new one (in evaluation the top
//! level keeps proposing subgoals until the budget on every task).
//!
//! The rules are those of the recursive `train_level` of [HAC §1.3]; `tests/equivalence.rs` checks that with
//! `n = 1` the same transitions come out in the same order as a recursive reference, and that `n` environments
//! give the transitions of `n` separate runs.

use std::sync::Arc;
use std::time::Instant;

use hacesak_env::{BatchEnv, Rng, Task, TaskMetrics, goal_reached, make_rng};

pub use crate::episode::EpisodeResult;
use crate::episode::{EpisodeRules, EpisodeTally};
use crate::explore::{ActionSpace, Chooser, ExploreParams, ExplorerKind, LewisOutput, Mode, Noise, decide};
use crate::hindsight::HerSequence;
use crate::rows::{row, row_mut};

pub use crate::levels::{ExecutedRow, Levels};
pub use crate::replay::Transition;

/// The per-level constants the coordinator uses.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelSpec {
    /// Attempts per goal `H_i`.
    pub horizon: usize,
    /// The level's action space (primitive actions at level 0, subgoals above).
    pub space: ActionSpace,
    /// How the level explores.
    pub explore: ExploreParams,
    /// Dimension of the goals this level pursues.
    pub goal_dim: usize,
    /// Thresholds of this level's goal test.
    pub thresholds: Vec<f32>,
}

/// The constants of one coordinator.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordSpec {
    /// Levels, bottom first.
    pub levels: Vec<LevelSpec>,
    /// Hindsight goals `G`.
    pub her_goals: usize,
    /// Training (explore and store) or evaluation (greedy, stores nothing, the top level runs to the budget).
    pub train: bool,
}

/// Seconds spent in each phase (for `hacesak bench`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Environment stepping and resets.
    pub env: f64,
    /// Batched policy evaluation (and Lewis's proposals, for surprise explorers).
    pub policy: f64,
    /// Everything in [`IterHac::step`] else (gathering, exploration, goal tests, hindsight, storing).
    pub total: f64,
}

/// Exploration counters of one level since they were last taken.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExploreStats {
    /// Decisions taken in `Test`, `Explore` and `Free` mode.
    pub decisions: [u64; 3],
    /// Decisions perturbed.
    pub perturbed: u64,
    /// Sum over perturbed decisions of `‖(a_taken − a_greedy) / b‖₂`.
    pub perturbation_norm: f64,
}

impl ExploreStats {
    /// Share of decisions in each mode (`Test`, `Explore`, `Free`).
    pub fn mode_shares(&self) -> [f64; 3] {
        let n = self.decisions.iter().sum::<u64>().max(1) as f64;
        self.decisions.map(|d| d as f64 / n)
    }

    /// Mean normalised perturbation norm over perturbed decisions.
    pub fn mean_perturbation(&self) -> f64 {
        if self.perturbed == 0 { 0.0 } else { self.perturbation_norm / self.perturbed as f64 }
    }
}

/// Random stream identifier of the mini-agents' exploration and hindsight draws.
pub const STREAM_AGENT: u64 = hacesak_env::streams::AGENT;

/// Per-environment state of one level.
struct LevelState {
    goal: Vec<f32>,
    action: Vec<f32>,
    s_start: Vec<f32>,
    attempts: Vec<usize>,
    mode: Vec<Mode>,
    next_test: Vec<bool>,
    ou: Vec<f32>,
    maxed_out: Vec<bool>,
    her: Vec<HerSequence>,
    /// Who chose the level's current action.
    chooser: Vec<Chooser>,
}

/// What the coordinator reads of environment `e` after a step: its new state, whether the task ended the
/// episode itself, and the task's own measures of the episode (read when it ends). [`BatchEnv`] is one;
/// [`Observed`] is the one for environments the caller steps.
pub trait Stepped {
    /// Environment `e`'s state (`state_dim` entries).
    fn state(&self, e: usize) -> &[f32];
    /// Whether the task itself ended environment `e`'s episode at the last step ([`hacesak_env::Env::terminated`]).
    fn terminated(&self, e: usize) -> bool;
    /// The task's own measures of environment `e`'s episode ([`hacesak_env::Env::episode_metrics`]).
    fn episode_metrics(&self, e: usize) -> Option<TaskMetrics>;
}

impl Stepped for BatchEnv {
    fn state(&self, e: usize) -> &[f32] {
        BatchEnv::state(self, e)
    }
    fn terminated(&self, e: usize) -> bool {
        BatchEnv::terminated(self, e)
    }
    fn episode_metrics(&self, e: usize) -> Option<TaskMetrics> {
        BatchEnv::episode_metrics(self, e)
    }
}

/// The states of environments the caller steps (`n × state_dim`, row-major), with the task's own ends where the
/// caller knows them (`terminated`, one per environment, or empty for none) and no task measures.
#[derive(Debug, Clone, Copy)]
pub struct Observed<'a> {
    /// The states, `n × state_dim`.
    pub states: &'a [f32],
    /// The dimension of a state.
    pub state_dim: usize,
    /// Per environment, whether the task ended its episode (empty: never).
    pub terminated: &'a [bool],
}

impl Stepped for Observed<'_> {
    fn state(&self, e: usize) -> &[f32] {
        row(self.states, e, self.state_dim)
    }
    fn terminated(&self, e: usize) -> bool {
        self.terminated.get(e).copied().unwrap_or(false)
    }
    fn episode_metrics(&self, _e: usize) -> Option<TaskMetrics> {
        None
    }
}

/// The iterative, batched HAC coordinator.
pub struct IterHac {
    spec: CoordSpec,
    task: Arc<dyn Task>,
    n: usize,
    state_dim: usize,
    /// The task's episode rules (reward, step budget, ends) and each environment's episode under them.
    rules: EpisodeRules,
    tally: Vec<EpisodeTally>,
    lv: Vec<LevelState>,
    /// Lowest level whose attempt sequence is still open: levels `0..=need_from` choose next step.
    need_from: Vec<usize>,
    needs_reset: Vec<bool>,
    active: Vec<bool>,
    rngs: Vec<Rng>,
    // Scratch.
    rows: Vec<f32>,
    idx: Vec<usize>,
    out: Vec<f32>,
    lewis_rows: Vec<f32>,
    lewis_out: Vec<f32>,
    stats: Vec<ExploreStats>,
    prims: Vec<f32>,
    proj: Vec<Vec<f32>>,
    reached: Vec<bool>,
    /// The hindsight action of an ended attempt, as wide as the widest level's action space.
    hindsight: Vec<f32>,
    /// Time spent per phase.
    pub timing: Timing,
}

impl IterHac {
    /// A coordinator for `env.len()` environments; mini-agent `e` draws from `make_rng(seed, STREAM_AGENT +
    /// stream, e)`. Every environment starts with a reset on its first step.
    pub fn new(spec: CoordSpec, env: &BatchEnv, seed: u64, stream: u64) -> Self {
        Self::for_task(spec, env.task().clone(), env.len(), seed, stream)
    }

    /// A coordinator for `n` environments of `task` that the caller steps ([`Self::begin_episode`],
    /// [`Self::act`], [`Self::observe`]); mini-agent `e` draws from `make_rng(seed, STREAM_AGENT + stream, e)`.
    pub fn for_task(spec: CoordSpec, task_arc: Arc<dyn Task>, n: usize, seed: u64, stream: u64) -> Self {
        let task = task_arc.spec();
        let k = spec.levels.len();
        assert!(k >= 1, "at least one level");
        let sd = task.state_dim;
        let lv = spec
            .levels
            .iter()
            .map(|l| LevelState {
                goal: vec![0.0; n * l.goal_dim],
                action: vec![0.0; n * l.space.dim()],
                s_start: vec![0.0; n * sd],
                attempts: vec![0; n],
                mode: vec![Mode::Free; n],
                next_test: vec![false; n],
                ou: vec![0.0; n * l.space.dim()],
                maxed_out: vec![false; n],
                her: (0..n).map(|_| HerSequence::new(sd, l.space.dim(), l.goal_dim, l.horizon)).collect(),
                chooser: vec![Chooser::Explorer; n],
            })
            .collect();
        Self {
            n,
            state_dim: sd,
            rules: EpisodeRules::new(task),
            tally: vec![EpisodeTally::default(); n],
            lv,
            need_from: vec![k - 1; n],
            needs_reset: vec![true; n],
            active: vec![true; n],
            rngs: (0..n).map(|e| make_rng(seed, STREAM_AGENT + stream, e as u64)).collect(),
            rows: Vec::new(),
            idx: Vec::new(),
            out: Vec::new(),
            lewis_rows: Vec::new(),
            lewis_out: Vec::new(),
            stats: vec![ExploreStats::default(); k],
            prims: vec![0.0; n * task.action_dim],
            proj: spec.levels.iter().map(|l| vec![0.0; l.goal_dim]).collect(),
            reached: vec![false; k],
            hindsight: vec![0.0; spec.levels.iter().map(|l| l.space.dim()).max().unwrap_or(0)],
            timing: Timing::default(),
            spec,
            task: task_arc,
        }
    }

    /// The goal level `level` of environment `e` pursues now: the end goal for the top level, otherwise the
    /// subgoal the level above set (what [`IterHac::step`] left after its last step).
    pub fn goal(&self, level: usize, e: usize) -> &[f32] {
        row(&self.lv[level].goal, e, self.spec.levels[level].goal_dim)
    }

    /// Primitive steps of environment `e`'s current episode so far.
    pub fn episode_steps(&self, e: usize) -> usize {
        self.tally[e].steps
    }

    /// The constants it was built with (per level: horizon, space, exploration).
    pub fn spec(&self) -> &CoordSpec {
        &self.spec
    }

    /// Environments coordinated.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (at least one environment).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Stops (or restarts) environment `e`: an inactive environment is neither reset nor stepped nor recorded.
    pub fn set_active(&mut self, e: usize, active: bool) {
        self.active[e] = active;
    }

    /// Whether environment `e` is active.
    pub fn is_active(&self, e: usize) -> bool {
        self.active[e]
    }

    /// Whether environment `e` will start a new episode on the next step.
    pub fn needs_reset(&self, e: usize) -> bool {
        self.needs_reset[e]
    }

    /// Makes every environment start a new episode on the next step (used after restoring a checkpoint).
    pub fn reset_all(&mut self) {
        self.needs_reset.iter_mut().for_each(|r| *r = true);
    }

    /// The mini-agents' random streams (for checkpoints).
    pub fn rngs(&self) -> &[Rng] {
        &self.rngs
    }

    /// Replaces the mini-agents' random streams (when resuming).
    pub fn set_rngs(&mut self, rngs: Vec<Rng>) {
        assert_eq!(rngs.len(), self.n);
        self.rngs = rngs;
    }

    /// The exploration counters of every level (bottom first) since they were last taken (for checkpoints).
    pub fn explore_stats(&self) -> &[ExploreStats] {
        &self.stats
    }

    /// Restores counters saved with [`Self::explore_stats`].
    pub fn set_explore_stats(&mut self, s: &[ExploreStats]) {
        if s.len() == self.stats.len() {
            self.stats.copy_from_slice(s);
        }
    }

    /// Takes the exploration counters of every level (bottom first) and resets them.
    pub fn take_explore_stats(&mut self) -> Vec<ExploreStats> {
        let k = self.stats.len();
        std::mem::replace(&mut self.stats, vec![ExploreStats::default(); k])
    }

    fn open_sequence(&mut self, i: usize, e: usize, mode: Mode) {
        let l = &mut self.lv[i];
        l.attempts[e] = 0;
        l.maxed_out[e] = false;
        l.mode[e] = mode;
        l.her[e].clear();
    }

    /// Advances every active environment by one primitive step; finished episodes are appended to `done`.
    /// The four phases of the module documentation, in order.
    pub fn step(&mut self, env: &mut BatchEnv, levels: &mut dyn Levels, done: &mut Vec<EpisodeResult>) {
        let t_start = Instant::now();
        self.reset_ended(env);
        let mut prims = std::mem::take(&mut self.prims);
        self.act(env.states(), levels, &mut prims);
        let t = Instant::now();
        env.step_where(&prims, &self.active);
        self.timing.env += t.elapsed().as_secs_f64();
        self.prims = prims;
        self.observe(env, levels, done);
        self.timing.total += t_start.elapsed().as_secs_f64();
    }

    /// The core's first half (phase 2): the primitive actions (`n × action_dim`, into `actions`; the rows of
    /// inactive environments untouched) for the environments' current `states` (`n × state_dim`), each level
    /// deciding top-down where it must. The states are those [`Self::observe`] last saw, or an episode's first
    /// after [`Self::begin_episode`].
    pub fn act(&mut self, states: &[f32], levels: &mut dyn Levels, actions: &mut [f32]) {
        assert_eq!(states.len(), self.n * self.state_dim, "one state per environment");
        for i in (0..self.spec.levels.len()).rev() {
            self.act_level(i, states, levels);
        }
        let ad = self.spec.levels[0].space.dim();
        for e in 0..self.n {
            if self.active[e] {
                row_mut(actions, e, ad).copy_from_slice(row(&self.lv[0].action, e, ad));
            }
        }
    }

    /// The core's second half (phase 4): every active environment's step recorded against what `env` shows
    /// after it (the episode rules: rewards, goal tests, the step budget and the task's own end, transitions,
    /// task measures); the episodes that ended are appended to `done` and start anew at the next
    /// [`Self::begin_episode`] (their [`Self::needs_reset`] is set).
    pub fn observe(&mut self, env: &dyn Stepped, levels: &mut dyn Levels, done: &mut Vec<EpisodeResult>) {
        for e in 0..self.n {
            if self.active[e] {
                self.record(e, env, levels, done);
            }
        }
    }

    /// Phase 1 for environment `e`, which the caller has just reset: a new episode toward the end goal `goal`.
    /// The top level pursues it, `Free` in training and greedy (`Test`) in evaluation; OU processes restart.
    pub fn begin_episode(&mut self, e: usize, goal: &[f32]) {
        let top = self.spec.levels.len() - 1;
        let gd = self.spec.levels[top].goal_dim;
        let train = self.spec.train;
        row_mut(&mut self.lv[top].goal, e, gd).copy_from_slice(goal);
        self.open_sequence(top, e, if train { Mode::Free } else { Mode::Test });
        for l in &mut self.lv {
            let ad = l.ou.len() / self.n;
            row_mut(&mut l.ou, e, ad).fill(0.0);
        }
        self.need_from[e] = top;
        self.tally[e] = EpisodeTally::default();
        self.needs_reset[e] = false;
    }

    /// Phase 1: every active environment whose episode ended is reset and begins a new one.
    fn reset_ended(&mut self, env: &mut BatchEnv) {
        let t = Instant::now();
        for e in 0..self.n {
            if self.active[e] && self.needs_reset[e] {
                env.reset(e, self.spec.train);
                self.begin_episode(e, env.goal(e));
            }
        }
        self.timing.env += t.elapsed().as_secs_f64();
    }

    /// Phase 2, at level `i`: one batched policy call for the environments whose level `i` must choose, then
    /// each row explored with its environment's own random stream, and handed to level `i − 1` as its new goal.
    fn act_level(&mut self, i: usize, states: &[f32], levels: &mut dyn Levels) {
        let gd = self.spec.levels[i].goal_dim;
        self.idx.clear();
        self.rows.clear();
        for e in 0..self.n {
            if self.active[e] && self.need_from[e] >= i {
                self.idx.push(e);
                self.rows.extend_from_slice(row(states, e, self.state_dim));
                self.rows.extend_from_slice(row(&self.lv[i].goal, e, gd));
            }
        }
        if self.idx.is_empty() {
            return;
        }
        let t = Instant::now();
        levels.act(i, &self.rows, self.idx.len(), &mut self.out);
        self.timing.policy += t.elapsed().as_secs_f64();
        let surprise = self.spec.train && self.spec.levels[i].explore.kind == ExplorerKind::Surprise;
        if surprise {
            self.propose_lewis(i, states, levels);
        }
        for r in 0..self.idx.len() {
            self.explore_row(i, r, surprise, states);
        }
    }

    /// Lewis's proposals for the rows of [`Self::act_level`]'s batch, from `[s, greedy action]`. Rows Lewis did
    /// not fill (a `Levels` without a surprise explorer) get no proposal of it: a perturbation of zero, or,
    /// where Lewis proposes actions, the greedy action itself, or, where he shapes the noise, `m = 1` and no
    /// shift (the Gaussian explorer).
    fn propose_lewis(&mut self, i: usize, states: &[f32], levels: &mut dyn Levels) {
        let ad = self.spec.levels[i].space.dim();
        let n = self.idx.len();
        self.lewis_rows.clear();
        for (r, &e) in self.idx.iter().enumerate() {
            self.lewis_rows.extend_from_slice(row(states, e, self.state_dim));
            self.lewis_rows.extend_from_slice(row(&self.out, r, ad));
        }
        let t = Instant::now();
        levels.lewis(i, &self.lewis_rows, n, &mut self.lewis_out);
        self.timing.policy += t.elapsed().as_secs_f64();
        match self.spec.levels[i].explore.lewis {
            LewisOutput::Shape => {
                let filled = self.lewis_out.len().min(n * 2 * ad) / (2 * ad);
                self.lewis_out.truncate(filled * 2 * ad);
                for _ in filled..n {
                    self.lewis_out.extend(std::iter::repeat_n(1.0, ad));
                    self.lewis_out.extend(std::iter::repeat_n(0.0, ad));
                }
            }
            LewisOutput::Action => {
                let filled = self.lewis_out.len().min(n * ad);
                self.lewis_out.resize(n * ad, 0.0);
                self.lewis_out[filled..].copy_from_slice(&self.out[filled..n * ad]);
            }
            LewisOutput::Perturbation => self.lewis_out.resize(n * ad, 0.0),
        }
    }

    /// Row `r` of level `i`'s batch: the greedy action explored under the environment's mode at level `i`
    /// ([`decide`]), counted in the level's statistics, and, above level 0, set as the child's new goal with the
    /// mode [`decide`] gave the child (a new attempt sequence there).
    fn explore_row(&mut self, i: usize, r: usize, surprise: bool, states: &[f32]) {
        let e = self.idx[r];
        let spec = &self.spec.levels[i];
        let ad = spec.space.dim();
        let greedy = row(&self.out, r, ad);
        let l = &mut self.lv[i];
        let mode = l.mode[e];
        let a = row_mut(&mut l.action, e, ad);
        a.copy_from_slice(greedy);
        let noise = match (spec.explore.kind, spec.explore.lewis) {
            (ExplorerKind::Gaussian, _) => Noise::Gaussian,
            (ExplorerKind::Ou, _) => Noise::Ou(row_mut(&mut l.ou, e, ad)),
            (ExplorerKind::Surprise, _) if !surprise => Noise::Gaussian,
            (ExplorerKind::Surprise, LewisOutput::Shape) => {
                let (scale, shift) = row(&self.lewis_out, r, 2 * ad).split_at(ad);
                Noise::Shaped { scale, shift }
            }
            (ExplorerKind::Surprise, LewisOutput::Action) => Noise::Action(row(&self.lewis_out, r, ad)),
            (ExplorerKind::Surprise, LewisOutput::Perturbation) => Noise::Surprise(row(&self.lewis_out, r, ad)),
        };
        let d = decide(a, &spec.space, mode, &spec.explore, noise, &mut self.rngs[e]);
        l.chooser[e] = d.chosen;
        let st = &mut self.stats[i];
        st.decisions[mode.index()] += 1;
        if d.perturbed {
            st.perturbed += 1;
            let norm2: f32 = a.iter().zip(greedy).zip(&spec.space.half).map(|((x, g), b)| ((x - g) / b).powi(2)).sum();
            st.perturbation_norm += f64::from(norm2.sqrt());
        }
        l.next_test[e] = d.child == Mode::Test;
        row_mut(&mut l.s_start, e, self.state_dim).copy_from_slice(row(states, e, self.state_dim));
        if i > 0 {
            let (lo, hi) = self.lv.split_at_mut(i);
            row_mut(&mut lo[i - 1].goal, e, ad).copy_from_slice(row(&hi[0].action, e, ad));
            self.open_sequence(i - 1, e, d.child);
        }
    }

    /// Phase 4 for environment `e`, bottom-up: the goal tests against the new state, then for each level whose
    /// attempt ended its transitions and whether its sequence ended; if the top level's did, the episode is over.
    fn record(&mut self, e: usize, env: &dyn Stepped, levels: &mut dyn Levels, done: &mut Vec<EpisodeResult>) {
        let k = self.spec.levels.len();
        let highest_reached = self.test_goals(e, env);
        let out_of_steps = self.rules.step(&mut self.tally[e], self.reached[k - 1], env.terminated(e)).over;
        for i in 0..k {
            self.lv[i].attempts[e] += 1;
            if self.spec.train {
                self.store_attempt(i, e, env.state(e), highest_reached, out_of_steps, levels);
            }
            let h = self.spec.levels[i].horizon;
            let attempts = self.lv[i].attempts[e];
            let higher_reached = highest_reached.is_some_and(|m| m >= i);
            // In evaluation the top level keeps proposing subgoals until the end goal or the budget.
            let used_up = attempts >= h && (self.spec.train || i < k - 1);
            if !(higher_reached || out_of_steps || used_up) {
                self.need_from[e] = i;
                return;
            }
            if attempts >= h && !self.reached[i] {
                self.lv[i].maxed_out[e] = true;
            }
            if self.spec.train {
                let (g, thresholds) = (self.spec.her_goals, &self.spec.levels[i].thresholds);
                self.lv[i].her[e].finalize(i, g, thresholds, &mut self.rngs[e], levels);
            }
            if self.spec.train && i == k - 1 && !self.rules.terminate_on_goal && !out_of_steps {
                // A task that runs its whole horizon (traffic): the top level's used-up sequence of H attempts
                // is followed by a new one from the current state; only the budget ends the episode.
                self.open_sequence(i, e, Mode::Free);
                self.need_from[e] = i;
                return;
            }
        }
        self.finish_episode(e, env, done);
    }

    /// Every level's goal test against environment `e`'s new state (into `reached`, the projections into
    /// `proj`). Returns the highest level whose reached goal ends sequences: every level but the top, and the top
    /// only on a task that ends on its goal.
    fn test_goals(&mut self, e: usize, env: &dyn Stepped) -> Option<usize> {
        let k = self.spec.levels.len();
        let task = &self.task;
        let s2 = env.state(e);
        let mut highest = None;
        for (i, l) in self.spec.levels.iter().enumerate() {
            if i == k - 1 {
                task.project_end(s2, &mut self.proj[i]);
            } else {
                task.project_sub(s2, &mut self.proj[i]);
            }
            self.reached[i] = goal_reached(row(&self.lv[i].goal, e, l.goal_dim), &self.proj[i], &l.thresholds);
            if self.reached[i] && (i < k - 1 || self.rules.terminate_on_goal) {
                highest = Some(i);
            }
        }
        highest
    }

    /// The transitions of level `i`'s ended attempt in environment `e`, which led to `s2`: the action-replay
    /// transition with the hindsight action (the subgoal if the child reached it, else where the child ended
    /// up), the subgoal-testing penalty if the subgoal was tested and the child maxed out, and the attempt kept
    /// for hindsight-goal relabelling; and the attempt as it was executed ([`ExecutedRow`]: the action the level
    /// emitted, marked truncated when the episode's end cut the child's attempt sequence short).
    fn store_attempt(
        &mut self,
        i: usize,
        e: usize,
        s2: &[f32],
        highest_reached: Option<usize>,
        out_of_steps: bool,
        levels: &mut dyn Levels,
    ) {
        let truncated = i > 0
            && out_of_steps
            && !(highest_reached.is_some_and(|m| m + 1 >= i)
                || self.lv[i - 1].attempts[e] >= self.spec.levels[i - 1].horizon);
        let spec = &self.spec.levels[i];
        let (ad, gd, sd) = (spec.space.dim(), spec.goal_dim, self.state_dim);
        let (lo, hi) = self.lv.split_at_mut(i);
        let l = &mut hi[0];
        let ha = &mut self.hindsight[..ad];
        ha.copy_from_slice(if i == 0 || self.reached[i - 1] { row(&l.action, e, ad) } else { &self.proj[i - 1] });
        let s = row(&l.s_start, e, sd);
        let g = row(&l.goal, e, gd);
        let reached = self.reached[i];
        levels.store(i, Transition { s, a: ha, r: if reached { 0.0 } else { -1.0 }, s2, g, terminal: reached });
        if i > 0 && l.next_test[e] && lo[i - 1].maxed_out[e] {
            let a = row(&l.action, e, ad);
            levels.store(i, Transition { s, a, r: -(spec.horizon as f32), s2, g, terminal: true });
        }
        l.her[e].push(s, ha, s2, &self.proj[i]);
        let a = row(&l.action, e, ad);
        levels.record(i, ExecutedRow { s, a, s2, g, chooser: l.chooser[e], truncated });
    }

    /// The top level's sequence ended: environment `e`'s episode is over and reported.
    fn finish_episode(&mut self, e: usize, env: &dyn Stepped, done: &mut Vec<EpisodeResult>) {
        let top = self.spec.levels.len() - 1;
        let g = row(&self.lv[top].goal, e, self.spec.levels[top].goal_dim);
        let dist = g.iter().zip(&self.proj[top]).map(|(a, b)| (a - b) * (a - b)).sum::<f32>().sqrt();
        done.push(self.tally[e].result(e, dist, env.episode_metrics(e)));
        self.needs_reset[e] = true;
    }
}
