//! Equivalence of IterHAC with the recursive HAC of [HAC §1.3] (`docs/reference/algorithm.md` §2), on a deterministic toy
//! task, and rule checks of the transitions the coordinator stores.
//!
//! - A toy task: a 2-D integrator (`state = [x, y, tag]`, `tag` a per-episode random constant that names the
//!   episode a transition came from), subgoals = `(x, y)`, end goal = `x` (different projections and thresholds,
//!   so a mix-up shows).
//! - Fixed linear policies per level (`a = clip(W·[s, g] + b)`), plain Rust, behind a [`Levels`] recorder that
//!   logs every policy query and every stored transition, in order.
//! - A recursive reference of HAC's `train_level` ([`Reference`]), drawing from the same random streams as the
//!   coordinator, with its own implementation of the exploration rule of `docs/reference/algorithm.md` §3 (revision 2:
//!   modes inherited over whole attempt sequences, both fallbacks, the draw order, Gaussian, OU and a surprise
//!   explorer whose Lewis is a fixed function behind the recorder), sharing nothing with `explore.rs` but the
//!   random stream; only the hindsight index picker is the crate's.
//! - Tests: `n = 1` gives the same transitions (f32 bit for bit), in the same order, with the same policy queries
//!   and episode results as the reference, for 1, 2 and 3 levels; `n = 4` environments give, per environment,
//!   the transitions of separate runs; rule checks (penalties only when tested and maxed out, sizes of finished
//!   sequences, hindsight actions and relabelling) derived from the coordinator's log alone; evaluation stores
//!   nothing.
#![allow(clippy::too_many_lines)]

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use rand::RngExt;

use hacesak_env::{BatchEnv, Env, Rng, Task, TaskSpec, goal_reached, make_rng};
use hacesak_hac::coordinator::STREAM_AGENT;
use hacesak_hac::explore::{ActionSpace, Chooser, ExploreParams, ExplorerKind, LewisOutput};
use hacesak_hac::hindsight::HerSequence;
use hacesak_hac::levels::ExecutedRow;
use hacesak_hac::{CoordSpec, EpisodeResult, IterHac, LevelSpec, Levels, Transition};
use rand_distr::{Distribution, StandardNormal};

// ------------------------------------------------------------------------------------------------------------
// Toy task
// ------------------------------------------------------------------------------------------------------------

/// State: `[x, y, tag]`.
const SD: usize = 3;
/// Positions and subgoals live in `[-BOUND, BOUND]²`.
const BOUND: f32 = 4.0;

struct Toy {
    spec: TaskSpec,
}

fn toy(max_actions: usize, terminate_on_goal: bool) -> Arc<Toy> {
    Arc::new(Toy {
        spec: TaskSpec {
            name: "toy-integrator".into(),
            description: "2-D integrator; end goal = x".into(),
            state_dim: SD,
            action_dim: 2,
            // Unequal ranges and offsets per dimension, so that a per-dimension mistake (one dimension's scale
            // used for all) changes the transitions.
            action_low: vec![-1.0, -0.25],
            action_high: vec![1.0, 0.75],
            end_goal_dim: 1,
            end_goal_thresholds: vec![0.25],
            subgoal_dim: 2,
            subgoal_thresholds: vec![0.3, 0.3],
            subgoal_low: vec![-BOUND, -3.0],
            subgoal_high: vec![BOUND, 5.0],
            max_actions,
            terminate_on_goal,
        },
    })
}

impl Task for Toy {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        out[0] = state[0];
    }
    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..2]);
    }
    fn new_env(&self) -> Box<dyn Env> {
        Box::new(ToyEnv { pos: [0.0; 2], tag: 0.0 })
    }
}

struct ToyEnv {
    pos: [f32; 2],
    tag: f32,
}

impl ToyEnv {
    fn write(&self, state: &mut [f32]) {
        state[..2].copy_from_slice(&self.pos);
        state[2] = self.tag;
    }
}

impl Env for ToyEnv {
    fn reset(&mut self, rng: &mut Rng, train: bool, state: &mut [f32], goal: &mut [f32]) {
        let r = if train { 3.0f32 } else { 2.0 };
        self.pos = [rng.random_range(-3.0f32..3.0), rng.random_range(-3.0f32..3.0)];
        self.tag = 1.0 + rng.random::<f32>();
        goal[0] = rng.random_range(-r..r);
        self.write(state);
    }
    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        for (p, a) in self.pos.iter_mut().zip(action) {
            *p = (*p + 0.5 * a).clamp(-BOUND, BOUND);
        }
        self.write(state);
    }
}

fn proj(task: &Toy, k: usize, level: usize, s: &[f32]) -> Vec<f32> {
    if level == k - 1 {
        let mut out = vec![0.0; task.spec.end_goal_dim];
        task.project_end(s, &mut out);
        out
    } else {
        let mut out = vec![0.0; task.spec.subgoal_dim];
        task.project_sub(s, &mut out);
        out
    }
}

// ------------------------------------------------------------------------------------------------------------
// Configurations
// ------------------------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
struct Cfg {
    k: usize,
    h: usize,
    max_actions: usize,
    lambda: f64,
    rho: f64,
    her_goals: usize,
    terminate_on_goal: bool,
    x: Xp,
}

/// How the levels explore: HAC's independent Gaussian exploration, or a synchronized or independent variant.
#[derive(Debug, Clone, Copy)]
struct Xp {
    sync: bool,
    kind: ExplorerKind,
    /// `γ` of a synchronized `Free` level.
    gamma: f64,
    /// The greedy fallback (`hac.sync_fallback = greedy`), else the uniform random one.
    greedy: bool,
    /// What a surprise explorer's Lewis gives: the action itself or a perturbation `a + σ b ⊙ δ` (revision
    /// 2), or the shaping of the Gaussian noise (revision 3).
    lewis: LewisOutput,
}

const HAC: Xp = Xp { sync: false, kind: ExplorerKind::Gaussian, gamma: 1.0, greedy: false, lewis: LewisOutput::Action };

const fn sync(kind: ExplorerKind, gamma: f64, greedy: bool) -> Xp {
    Xp { sync: true, kind, gamma, greedy, lewis: LewisOutput::Action }
}

/// The shift bound of the tests' revision-3 Lewis.
const KAPPA: f32 = 0.5;

const fn cfg(k: usize, h: usize, max_actions: usize) -> Cfg {
    Cfg { k, h, max_actions, lambda: 0.3, rho: 0.2, her_goals: 3, terminate_on_goal: true, x: HAC }
}

/// Noise fractions `σ` of level 0 and of the levels above.
const SIGMA: [f32; 2] = [0.3, 0.15];
/// OU mean reversion.
const THETA: f32 = 0.15;

fn coord_spec(task: &Toy, c: &Cfg, train: bool) -> CoordSpec {
    let t = &task.spec;
    let levels = (0..c.k)
        .map(|i| {
            let space = if i == 0 {
                ActionSpace::new(t.action_low.clone(), t.action_high.clone(), SIGMA[0])
            } else {
                ActionSpace::new(t.subgoal_low.clone(), t.subgoal_high.clone(), SIGMA[1])
            };
            let (goal_dim, thresholds) = if i == c.k - 1 {
                (t.end_goal_dim, t.end_goal_thresholds.clone())
            } else {
                (t.subgoal_dim, t.subgoal_thresholds.clone())
            };
            LevelSpec {
                // [HAC §1.3]: H_i = H if k > 1, else max_actions.
                horizon: if c.k == 1 { c.max_actions } else { c.h },
                space,
                goal_dim,
                thresholds,
                explore: ExploreParams {
                    sync: c.x.sync,
                    gamma: c.x.gamma,
                    rho: c.rho,
                    lambda: c.lambda,
                    kind: c.x.kind,
                    ou_theta: THETA,
                    // As `hacesak_hac::coord_spec` sets it: never at level 0 (the reference applies that rule
                    // on its own, so a spec that broke it would show).
                    greedy_fallback: c.x.greedy && i > 0,
                    revision: if c.x.lewis == LewisOutput::Shape { 3 } else { 2 },
                    lewis: c.x.lewis,
                },
            }
        })
        .collect();
    CoordSpec { levels, her_goals: c.her_goals, train }
}

// ------------------------------------------------------------------------------------------------------------
// Fixed linear policies and the recorder
// ------------------------------------------------------------------------------------------------------------

/// `a = clip(W·x + b)`, `W` row-major `out × in`.
#[derive(Clone)]
struct Linear {
    w: Vec<f32>,
    b: Vec<f32>,
    inp: usize,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl Linear {
    fn eval(&self, x: &[f32], out: &mut Vec<f32>) {
        for d in 0..self.b.len() {
            let mut z = self.b[d];
            for (w, xj) in self.w[d * self.inp..(d + 1) * self.inp].iter().zip(x) {
                z += w * xj;
            }
            out.push(z.clamp(self.low[d], self.high[d]));
        }
    }
}

/// Level 0 steers towards its goal; a level above proposes a waypoint between the state and its goal. Inputs are
/// `[x, y, tag, goal…]`.
fn policies(spec: &CoordSpec) -> Vec<Linear> {
    let k = spec.levels.len();
    (0..k)
        .map(|i| {
            let l = &spec.levels[i];
            let top = i == k - 1;
            let (w, b): (Vec<f32>, Vec<f32>) = match (i == 0, top) {
                // Level 0 below a subgoal level: a = 0.8 (g − p) plus a small rotation.
                (true, false) => (
                    vec![
                        -0.8, -0.05, 0.0, 0.8, 0.05, //
                        0.05, -0.8, 0.0, -0.05, 0.8,
                    ],
                    vec![0.01, -0.02],
                ),
                // A flat agent: x towards the end goal, y back to 0.
                (true, true) => (
                    vec![
                        -0.8, 0.0, 0.0, 0.8, //
                        0.0, -0.4, 0.0, 0.0,
                    ],
                    vec![0.01, 0.0],
                ),
                // A middle level: waypoint 60 % of the way to its goal.
                (false, false) => (
                    vec![
                        0.4, 0.0, 0.0, 0.6, 0.0, //
                        0.0, 0.4, 0.0, 0.0, 0.6,
                    ],
                    vec![0.05, -0.05],
                ),
                // The top level: half way to the end goal in x; y drifts.
                (false, true) => (
                    vec![
                        0.5, 0.0, 0.0, 0.5, //
                        0.0, 0.5, 0.1, 0.0,
                    ],
                    vec![0.0, 0.1],
                ),
            };
            let inp = SD + l.goal_dim;
            assert_eq!(w.len(), inp * l.space.dim());
            Linear { w, b, inp, low: l.space.low.clone(), high: l.space.high.clone() }
        })
        .collect()
}

/// One stored transition, owned.
#[derive(Debug, Clone)]
struct Row {
    s: Vec<f32>,
    a: Vec<f32>,
    r: f32,
    s2: Vec<f32>,
    g: Vec<f32>,
    terminal: bool,
}

type Bits = Vec<u32>;

fn bits(v: &[f32]) -> Bits {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The exact (bitwise) identity of a transition.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct RowKey(Bits, Bits, u32, Bits, Bits, bool);

impl Row {
    fn key(&self) -> RowKey {
        RowKey(bits(&self.s), bits(&self.a), self.r.to_bits(), bits(&self.s2), bits(&self.g), self.terminal)
    }
    fn tag(&self) -> u32 {
        self.s[2].to_bits()
    }
}

#[derive(Debug, Clone)]
enum Ev {
    /// A policy query: level, the `n × (state + goal)` inputs, `n`.
    Act(usize, Vec<f32>, usize),
    /// A stored transition: level, index into that level's rows.
    Store(usize, usize),
    /// A query of Lewis: level, the `n × (state + action)` inputs, `n`.
    Lewis(usize, Vec<f32>, usize),
    /// An executed row: level, `s, a, s′, g`, chooser, truncated.
    Record(usize, Row, Chooser, bool),
    /// An episode ended (pushed by the drivers).
    EpisodeEnd,
}

/// Exact identity of a log event (a store by its transition).
#[derive(Debug, Clone, PartialEq, Eq)]
enum EvKey {
    Act(usize, Bits, usize),
    Store(usize, RowKey),
    Lewis(usize, Bits, usize),
    Record(usize, RowKey, Chooser, bool),
    EpisodeEnd,
}

/// The fixed policies plus a log of everything the coordinator (or the reference) asked and stored.
struct Rec {
    pol: Vec<Linear>,
    rows: Vec<Vec<Row>>,
    log: Vec<Ev>,
    lewis: Vec<LewisOutput>,
    /// Lewis gives nothing (the coordinator then fills its neutral proposal).
    silent_lewis: bool,
}

impl Rec {
    fn new(spec: &CoordSpec) -> Self {
        Self {
            pol: policies(spec),
            rows: vec![Vec::new(); spec.levels.len()],
            log: Vec::new(),
            lewis: spec.levels.iter().map(|l| l.explore.lewis).collect(),
            silent_lewis: false,
        }
    }
    /// The executed rows of `level`, in order, with their chooser and truncation.
    fn executed(&self, level: usize) -> Vec<(&Row, Chooser, bool)> {
        self.log
            .iter()
            .filter_map(|e| match e {
                Ev::Record(l, r, c, t) if *l == level => Some((r, *c, *t)),
                _ => None,
            })
            .collect()
    }
    fn log_keys(&self) -> Vec<EvKey> {
        self.log
            .iter()
            .map(|e| match e {
                Ev::Act(l, x, n) => EvKey::Act(*l, bits(x), *n),
                Ev::Store(l, j) => EvKey::Store(*l, self.rows[*l][*j].key()),
                Ev::Lewis(l, x, n) => EvKey::Lewis(*l, bits(x), *n),
                Ev::Record(l, r, c, t) => EvKey::Record(*l, r.key(), *c, *t),
                Ev::EpisodeEnd => EvKey::EpisodeEnd,
            })
            .collect()
    }
}

impl Levels for Rec {
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let p = &self.pol[level];
        assert_eq!(inputs.len(), n * p.inp);
        out.clear();
        for r in 0..n {
            p.eval(&inputs[r * p.inp..(r + 1) * p.inp], out);
        }
        self.log.push(Ev::Act(level, inputs.to_vec(), n));
    }
    fn store(&mut self, level: usize, t: Transition<'_>) {
        self.rows[level].push(Row {
            s: t.s.to_vec(),
            a: t.a.to_vec(),
            r: t.r,
            s2: t.s2.to_vec(),
            g: t.g.to_vec(),
            terminal: t.terminal,
        });
        self.log.push(Ev::Store(level, self.rows[level].len() - 1));
    }
    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let w = SD + self.pol[level].b.len();
        assert_eq!(inputs.len(), n * w);
        out.clear();
        if self.silent_lewis {
            return;
        }
        for r in 0..n {
            let row = &inputs[r * w..(r + 1) * w];
            let ad = self.pol[level].b.len();
            match self.lewis[level] {
                LewisOutput::Shape => out.extend(shaping_of(row, ad)),
                _ => out.extend(lewis_of(row, ad)),
            }
        }
        self.log.push(Ev::Lewis(level, inputs.to_vec(), n));
    }
    fn record(&mut self, level: usize, r: ExecutedRow<'_>) {
        let row = Row { s: r.s.to_vec(), a: r.a.to_vec(), r: 0.0, s2: r.s2.to_vec(), g: r.g.to_vec(), terminal: false };
        self.log.push(Ev::Record(level, row, r.chooser, r.truncated));
    }
}

/// The fixed revision-3 "Lewis" of the tests, for rows `[s, a]`: `z_d = 1.3 tanh(1.7 s_d − 0.9 a_d + 0.3 d)` and
/// `w_d = 0.8 s_{d+1} − a_d`, given as `[m, κ tanh(w)]` with `m = sqrt(d · softmax(z))`, written here from the
/// definition (not the crate's function).
fn shaping_of(row: &[f32], ad: usize) -> Vec<f32> {
    let z: Vec<f32> = (0..ad).map(|d| 1.3 * (1.7 * row[d % SD] - 0.9 * row[SD + d] + 0.3 * d as f32).tanh()).collect();
    let e: Vec<f32> = z.iter().map(|v| v.exp()).collect();
    let sum: f32 = e.iter().sum();
    let mut out: Vec<f32> = e.iter().map(|v| (ad as f32 * v / sum).sqrt()).collect();
    out.extend((0..ad).map(|d| KAPPA * (0.8 * row[(d + 1) % SD] - row[SD + d]).tanh()));
    out
}

/// The fixed "Lewis" of the tests: `δ_d = tanh(1.7 s_d − 0.9 a_d + 0.3 d) ∈ (−1, 1)` for rows `[s, a]`.
fn lewis_of(row: &[f32], ad: usize) -> Vec<f32> {
    (0..ad).map(|d| (1.7 * row[d % SD] - 0.9 * row[SD + d] + 0.3 * d as f32).tanh()).collect()
}

// ------------------------------------------------------------------------------------------------------------
// The recursive reference [HAC §1.3]
// ------------------------------------------------------------------------------------------------------------

/// How often each branch of the recursion was taken (to show the tests exercise them).
#[derive(Debug, Default, Clone, Copy)]
struct Coverage {
    episodes: usize,
    successes: usize,
    budget_ends: usize,
    top_horizon_ends: usize,
    own_goal_ends: usize,
    higher_goal_ends: usize,
    maxed_out: usize,
    penalties: usize,
    child_reached: usize,
    child_missed: usize,
    /// Training decisions per mode (`Test`, `Explore`, `Free`), greedy fallbacks and uniform actions.
    modes: [usize; 3],
    greedy_fallbacks: usize,
    uniform: usize,
}

impl Coverage {
    fn add(&mut self, o: &Coverage) {
        self.episodes += o.episodes;
        self.successes += o.successes;
        self.budget_ends += o.budget_ends;
        self.top_horizon_ends += o.top_horizon_ends;
        self.own_goal_ends += o.own_goal_ends;
        self.higher_goal_ends += o.higher_goal_ends;
        self.maxed_out += o.maxed_out;
        self.penalties += o.penalties;
        self.child_reached += o.child_reached;
        self.child_missed += o.child_missed;
        for m in 0..3 {
            self.modes[m] += o.modes[m];
        }
        self.greedy_fallbacks += o.greedy_fallbacks;
        self.uniform += o.uniform;
    }
}

type HerItem = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

/// One environment driven by the recursive `train_level`, with the random streams of environment `index` of a
/// batch: resets from `make_rng(seed, stream, index)` (as [`BatchEnv`]), agent draws from `make_rng(seed,
/// STREAM_AGENT + stream, index)` (as [`IterHac`]).
struct Reference<'a> {
    task: &'a Toy,
    spec: &'a CoordSpec,
    c: Cfg,
    rec: &'a mut Rec,
    index: usize,
    env: Box<dyn Env>,
    env_rng: Rng,
    rng: Rng,
    state: Vec<f32>,
    goals: Vec<Vec<f32>>,
    maxed_out: Vec<bool>,
    steps: usize,
    ret: f32,
    success: bool,
    cov: Coverage,
    /// Per level, this environment's OU process (zero at every episode start).
    ou: Vec<Vec<f32>>,
    /// Who chose the action of the last decision.
    chosen: Chooser,
    /// Per level, the attempts its last sequence ended with.
    end_attempts: Vec<usize>,
}

/// A level's mode for one attempt sequence (`docs/reference/algorithm.md` §3), the reference's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RMode {
    Test,
    Explore,
    Free,
}

impl<'a> Reference<'a> {
    fn new(
        task: &'a Toy,
        c: &Cfg,
        spec: &'a CoordSpec,
        rec: &'a mut Rec,
        seed: u64,
        stream: u64,
        index: usize,
    ) -> Self {
        let k = spec.levels.len();
        Self {
            task,
            spec,
            c: *c,
            ou: spec.levels.iter().map(|l| vec![0.0; l.space.dim()]).collect(),
            rec,
            index,
            env: task.new_env(),
            env_rng: make_rng(seed, stream, index as u64),
            rng: make_rng(seed, STREAM_AGENT + stream, index as u64),
            state: vec![0.0; SD],
            goals: spec.levels.iter().map(|l| vec![0.0; l.goal_dim]).collect(),
            maxed_out: vec![false; k],
            steps: 0,
            ret: 0.0,
            success: false,
            cov: Coverage::default(),
            chosen: Chooser::Explorer,
            end_attempts: vec![0; k],
        }
    }

    fn k(&self) -> usize {
        self.spec.levels.len()
    }

    /// One episode: reset with a new end goal, `train_level(k−1, false)`.
    fn episode(&mut self) -> (EpisodeResult, f32) {
        let k = self.k();
        let mut goal = vec![0.0; self.spec.levels[k - 1].goal_dim];
        self.env.reset(&mut self.env_rng, self.spec.train, &mut self.state, &mut goal);
        self.goals[k - 1] = goal;
        self.steps = 0;
        self.ret = 0.0;
        self.success = false;
        for x in &mut self.ou {
            x.iter_mut().for_each(|v| *v = 0.0);
        }
        let tag = self.state[2];
        // The top level has no parent: Free in training, greedy (Test) in evaluation.
        self.train_level(k - 1, if self.spec.train { RMode::Free } else { RMode::Test });
        let p = proj(self.task, k, k - 1, &self.state);
        let dist = self.goals[k - 1].iter().zip(&p).map(|(a, b)| (a - b) * (a - b)).sum::<f32>().sqrt();
        self.cov.episodes += 1;
        self.cov.successes += self.success as usize;
        self.rec.log.push(Ev::EpisodeEnd);
        (
            EpisodeResult {
                env: self.index,
                success_hac: self.success,
                success_final_l2: dist <= 0.5,
                success_task: self.success,
                task_return: f64::from(self.ret),
                task_measure: None,
                steps: self.steps,
                ret: self.ret,
            },
            tag,
        )
    }

    /// `check_goals` [HAC §1.2], after every primitive step: every level's goal against the new state.
    fn check_goals(&mut self) -> (Vec<bool>, Option<usize>) {
        let k = self.k();
        let status: Vec<bool> = (0..k)
            .map(|i| {
                let p = proj(self.task, k, i, &self.state);
                goal_reached(&self.goals[i], &p, &self.spec.levels[i].thresholds)
            })
            .collect();
        // A task with `terminate_on_goal = false` does not end anything on reaching the end goal.
        let maxlay = (0..k).filter(|&i| status[i] && (i < k - 1 || self.task.spec.terminate_on_goal)).max();
        self.ret += if status[k - 1] { 0.0 } else { -1.0 };
        self.success |= status[k - 1];
        (status, maxlay)
    }

    /// `finalize_goal_replay` [HAC §1.5].
    fn finalize_her(&mut self, i: usize, her: &[HerItem]) {
        let thr = self.spec.levels[i].thresholds.clone();
        let picks = HerSequence::pick_indices(her.len(), self.spec.her_goals, &mut self.rng);
        for j in picks {
            let g2 = her[j].3.clone();
            for (s, a, s2, ach) in her {
                let hit = goal_reached(&g2, ach, &thr);
                let r = if hit { 0.0 } else { -1.0 };
                let t = Transition { s, a, r, s2, g: &g2, terminal: hit };
                self.rec.store(i, t);
            }
        }
    }

    /// The bounds of level `i`'s actions, from the task: primitive actions at level 0, subgoals above.
    fn bounds(&self, i: usize) -> (Vec<f32>, Vec<f32>) {
        let t = &self.task.spec;
        if i == 0 {
            (t.action_low.clone(), t.action_high.clone())
        } else {
            (t.subgoal_low.clone(), t.subgoal_high.clone())
        }
    }

    /// One decision of level `i` in `mode`, written from `docs/reference/algorithm.md` §3 (revision 2) and §4: turns the
    /// greedy `a` into the action taken and returns the mode the emitted subgoal hands to the child.
    /// - `Test`: greedy, the child in `Test`; no draws.
    /// - Independent: with probability `ρ` a uniform action, else the explorer's; the child `Free`.
    /// - Synchronized `Explore`: the explorer's action, never a uniform one; the child in `Explore`.
    /// - Synchronized `Free`: with probability `γ` the explorer's action and the child in `Explore`; else the
    ///   fallback (uniform, or greedy at levels above 0 with the greedy fallback) and the child `Free`.
    /// - Then the `λ` draw: a tested subgoal puts the child in `Test` whatever the mode.
    ///
    /// Draws in order: the `γ` or `ρ` draw, the action's draws, the `λ` draw. A surprise level asks Lewis for
    /// every training decision (with the greedy action), as the coordinator does over its batch.
    fn choose(&mut self, i: usize, mode: RMode, s: &[f32], a: &mut [f32]) -> RMode {
        let c = self.c;
        let delta = if self.spec.train && c.x.kind == ExplorerKind::Surprise {
            let mut row = s.to_vec();
            row.extend_from_slice(a);
            let mut out = Vec::new();
            self.rec.lewis(i, &row, 1, &mut out);
            out
        } else {
            Vec::new()
        };
        if self.spec.train {
            self.cov.modes[mode as usize] += 1;
        }
        if mode == RMode::Test {
            self.chosen = Chooser::Test;
            return RMode::Test;
        }
        #[derive(PartialEq)]
        enum Act {
            Explorer,
            Uniform,
            Greedy,
        }
        let act = if !c.x.sync {
            if self.rng.random::<f64>() < c.rho { Act::Uniform } else { Act::Explorer }
        } else if mode == RMode::Explore || self.rng.random::<f64>() < c.x.gamma {
            Act::Explorer
        } else if c.x.greedy && i > 0 {
            Act::Greedy
        } else {
            Act::Uniform
        };
        self.chosen = match act {
            Act::Explorer => Chooser::Explorer,
            Act::Uniform => Chooser::Uniform,
            Act::Greedy => Chooser::Greedy,
        };
        self.cov.greedy_fallbacks += usize::from(act == Act::Greedy);
        self.cov.uniform += usize::from(act == Act::Uniform);
        let (low, high) = self.bounds(i);
        let sigma = SIGMA[usize::from(i > 0)];
        match act {
            Act::Uniform => {
                for d in 0..a.len() {
                    a[d] = self.rng.random_range(low[d]..=high[d]);
                }
            }
            Act::Explorer => {
                for d in 0..a.len() {
                    let half = (high[d] - low[d]) / 2.0;
                    match c.x.kind {
                        ExplorerKind::Gaussian => {
                            let z: f32 = StandardNormal.sample(&mut self.rng);
                            a[d] += sigma * half * z;
                        }
                        ExplorerKind::Ou => {
                            let z: f32 = StandardNormal.sample(&mut self.rng);
                            let x = &mut self.ou[i][d];
                            *x += -THETA * *x + sigma * z;
                            a[d] += half * *x;
                        }
                        // Revision 2: Lewis's proposal is the action (output = action), or a perturbation of
                        // it. Revision 3: Lewis's scales m and shift on Gaussian noise drawn as the Gaussian
                        // explorer draws it.
                        ExplorerKind::Surprise => match c.x.lewis {
                            LewisOutput::Action => a[d] = delta[d],
                            LewisOutput::Perturbation => a[d] += sigma * half * delta[d],
                            LewisOutput::Shape => {
                                let z: f32 = StandardNormal.sample(&mut self.rng);
                                let (m, shift) = (delta[d], delta[a.len() + d]);
                                a[d] += sigma * half * (m * z + shift);
                            }
                        },
                    }
                }
                for d in 0..a.len() {
                    a[d] = a[d].clamp(low[d], high[d]);
                }
            }
            Act::Greedy => {}
        }
        if self.rng.random::<f64>() < c.lambda {
            RMode::Test
        } else if c.x.sync && act == Act::Explorer {
            RMode::Explore
        } else {
            RMode::Free
        }
    }

    /// `train_level(i, subgoal_test)` of [HAC §1.3], line by line, with the level's mode for the whole attempt
    /// sequence in place of `subgoal_test` (`Test` is HAC's tested subgoal).
    fn train_level(&mut self, i: usize, mode: RMode) -> (Vec<bool>, Option<usize>) {
        let spec = self.spec;
        let k = self.k();
        let lvl = &spec.levels[i];
        let h = lvl.horizon;
        let train = spec.train;
        let max_actions = self.task.spec.max_actions;
        let g_i = self.goals[i].clone();
        let mut s_i = self.state.clone();
        self.maxed_out[i] = false;
        let mut attempts = 0;
        let mut her: Vec<HerItem> = Vec::new();
        loop {
            // a, next_test = choose_action(i, subgoal_test)
            let mut input = s_i.clone();
            input.extend_from_slice(&g_i);
            let mut a = Vec::new();
            self.rec.act(i, &input, 1, &mut a);
            let child = self.choose(i, mode, &s_i, &mut a);
            let chosen = self.chosen;
            let next_test = child == RMode::Test;
            let (status, maxlay) = if i > 0 {
                self.goals[i - 1] = a.clone();
                self.train_level(i - 1, child)
            } else {
                let mut s2 = vec![0.0; SD];
                self.env.step(&a, &mut s2);
                self.state = s2;
                self.steps += 1;
                self.check_goals()
            };
            attempts += 1;
            let s2 = self.state.clone();
            // Hindsight action: the subgoal if the child reached it, else where the child ended up.
            let ha = if i == 0 || status[i - 1] { a.clone() } else { proj(self.task, k, i - 1, &s2) };
            if i > 0 {
                if status[i - 1] {
                    self.cov.child_reached += 1;
                } else {
                    self.cov.child_missed += 1;
                }
            }
            if train {
                let r = if status[i] { 0.0 } else { -1.0 };
                let t = Transition { s: &s_i, a: &ha, r, s2: &s2, g: &g_i, terminal: status[i] };
                self.rec.store(i, t);
                her.push((s_i.clone(), ha.clone(), s2.clone(), proj(self.task, k, i, &s2)));
                if i > 0 && next_test && self.maxed_out[i - 1] {
                    // Subgoal-testing penalty, with the original subgoal.
                    let r = -(h as f32);
                    let t = Transition { s: &s_i, a: &a, r, s2: &s2, g: &g_i, terminal: true };
                    self.rec.store(i, t);
                    self.cov.penalties += 1;
                }
                // The executed row: the action taken, cut short when the budget ended the child's sequence
                // before it ended on its own.
                let truncated = i > 0
                    && self.steps >= max_actions
                    && !(maxlay.is_some_and(|m| m + 1 >= i) || self.end_attempts[i - 1] >= spec.levels[i - 1].horizon);
                let row = Row { s: s_i.clone(), a: a.clone(), r: 0.0, s2: s2.clone(), g: g_i.clone(), terminal: false };
                self.rec.log.push(Ev::Record(i, row, chosen, truncated));
            }
            s_i = s2;
            let higher = maxlay.is_some_and(|m| m >= i);
            let budget = self.steps >= max_actions;
            if higher || budget || attempts >= h {
                if attempts >= h && !status[i] {
                    self.maxed_out[i] = true;
                    if i < k - 1 {
                        self.cov.maxed_out += 1;
                    }
                }
                if train {
                    self.finalize_her(i, &her);
                    her.clear();
                }
                // The top level goes on until the budget: always in evaluation, and in training on a task that
                // runs its whole horizon (`terminate_on_goal = false`), where a used-up sequence of H attempts
                // is followed by a new one from the current state.
                let keep_going = i == k - 1 && !higher && !budget && (!train || !self.task.spec.terminate_on_goal);
                if keep_going && train {
                    attempts = 0;
                    self.maxed_out[i] = false;
                }
                if !keep_going {
                    self.end_attempts[i] = attempts;
                    if budget {
                        self.cov.budget_ends += (i == k - 1) as usize;
                    } else if maxlay.is_some_and(|m| m > i) {
                        self.cov.higher_goal_ends += 1;
                    } else if status[i] && i < k - 1 {
                        self.cov.own_goal_ends += 1;
                    } else if i == k - 1 && !status[i] {
                        self.cov.top_horizon_ends += 1;
                    }
                    return (status, maxlay);
                }
            }
        }
    }
}

struct RefRun {
    rec: Rec,
    results: Vec<EpisodeResult>,
    tags: Vec<f32>,
    cov: Coverage,
}

fn run_reference(
    task: &Toy,
    c: &Cfg,
    spec: &CoordSpec,
    seed: u64,
    stream: u64,
    index: usize,
    episodes: usize,
) -> RefRun {
    let mut rec = Rec::new(spec);
    let mut results = Vec::new();
    let mut tags = Vec::new();
    let cov = {
        let mut r = Reference::new(task, c, spec, &mut rec, seed, stream, index);
        for _ in 0..episodes {
            let (res, tag) = r.episode();
            results.push(res);
            tags.push(tag);
        }
        r.cov
    };
    RefRun { rec, results, tags, cov }
}

// ------------------------------------------------------------------------------------------------------------
// Driving IterHAC
// ------------------------------------------------------------------------------------------------------------

/// Runs `n` environments for `episodes` episodes each (an environment is stopped once it has finished them).
fn run_iter(
    task: &Arc<Toy>,
    spec: &CoordSpec,
    n: usize,
    seed: u64,
    stream: u64,
    episodes: usize,
) -> (Rec, Vec<EpisodeResult>) {
    run_iter_with(task, spec, n, seed, stream, episodes, Rec::new(spec))
}

/// [`run_iter`] with a recorder of the caller's.
fn run_iter_with(
    task: &Arc<Toy>,
    spec: &CoordSpec,
    n: usize,
    seed: u64,
    stream: u64,
    episodes: usize,
    mut rec: Rec,
) -> (Rec, Vec<EpisodeResult>) {
    let mut benv = BatchEnv::new(task.clone(), n, seed, stream, 1).unwrap();
    let mut coord = IterHac::new(spec.clone(), &benv, seed, stream);
    let mut done = Vec::new();
    let mut results = Vec::new();
    let mut count = vec![0usize; n];
    let mut guard = 0;
    while (0..n).any(|e| coord.is_active(e)) {
        done.clear();
        coord.step(&mut benv, &mut rec, &mut done);
        for r in &done {
            rec.log.push(Ev::EpisodeEnd);
            count[r.env] += 1;
            if count[r.env] == episodes {
                coord.set_active(r.env, false);
            }
            results.push(*r);
        }
        guard += 1;
        assert!(guard <= n * episodes * task.spec.max_actions, "episodes do not end");
    }
    (rec, results)
}

fn assert_same_rows(got: &[Row], want: &[Row], what: &str) {
    let n = got.len().min(want.len());
    for j in 0..n {
        assert!(
            got[j].key() == want[j].key(),
            "{what}: transition {j} differs\n  IterHac:   {:?}\n  reference: {:?}",
            got[j],
            want[j]
        );
    }
    assert_eq!(got.len(), want.len(), "{what}: number of transitions");
}

const SEEDS: [u64; 5] = [0, 1, 7, 42, 1234];

/// Hierarchies of 1, 2 and 3 levels, with and without a binding step budget, other λ, ρ, G and a task that does
/// not end on reaching its goal.
fn configs() -> Vec<Cfg> {
    vec![
        cfg(2, 5, 30), // H² = 25 < budget: the top level's H attempts end episodes
        cfg(2, 6, 30), // H² = 36 > budget: the budget ends some episodes
        cfg(3, 3, 30), // H³ = 27 < budget
        cfg(3, 4, 30), // H³ = 64 > budget
        cfg(1, 0, 20), // flat agent: H = max_actions
        Cfg { lambda: 0.6, rho: 0.0, her_goals: 2, ..cfg(2, 5, 22) },
        Cfg { lambda: 0.5, her_goals: 5, ..cfg(3, 3, 20) },
        Cfg { terminate_on_goal: false, ..cfg(2, 5, 30) },
    ]
}

/// The exploration variants of `docs/reference/algorithm.md` §3–4 on hierarchies of 1–3 levels: synchronized with each
/// explorer and both fallbacks, and the independent OU and surprise ablations.
fn explore_configs() -> Vec<Cfg> {
    use ExplorerKind::{Gaussian, Ou, Surprise};
    vec![
        Cfg { x: sync(Gaussian, 0.8, false), ..cfg(2, 5, 30) },
        Cfg { x: sync(Gaussian, 0.5, true), ..cfg(3, 3, 30) },
        Cfg { x: sync(Ou, 0.8, false), ..cfg(3, 4, 30) },
        Cfg { x: sync(Ou, 0.6, true), lambda: 0.5, ..cfg(2, 6, 30) },
        Cfg { x: sync(Surprise, 0.7, false), ..cfg(2, 6, 30) },
        Cfg { x: sync(Surprise, 0.6, true), ..cfg(3, 3, 30) },
        Cfg { x: Xp { lewis: LewisOutput::Perturbation, ..sync(Surprise, 0.8, false) }, ..cfg(2, 5, 30) },
        // Revision 3: Lewis shapes the Gaussian noise (scales and a shift), synchronized and independent.
        Cfg { x: Xp { lewis: LewisOutput::Shape, ..sync(Surprise, 0.8, false) }, ..cfg(2, 6, 30) },
        Cfg { x: Xp { lewis: LewisOutput::Shape, ..sync(Surprise, 0.6, true) }, ..cfg(3, 4, 30) },
        Cfg { x: Xp { lewis: LewisOutput::Shape, kind: Surprise, ..HAC }, ..cfg(2, 5, 30) },
        Cfg {
            x: Xp { lewis: LewisOutput::Shape, ..sync(Surprise, 0.8, false) },
            terminate_on_goal: false,
            ..cfg(2, 5, 30)
        },
        Cfg { x: sync(Gaussian, 0.8, false), terminate_on_goal: false, ..cfg(2, 5, 30) },
        Cfg { x: sync(Ou, 0.8, true), ..cfg(1, 0, 20) },
        Cfg { x: Xp { kind: Ou, ..HAC }, ..cfg(2, 5, 30) },
        Cfg { x: Xp { kind: Surprise, ..HAC }, ..cfg(3, 3, 30) },
    ]
}

// ------------------------------------------------------------------------------------------------------------
// Equivalence tests
// ------------------------------------------------------------------------------------------------------------

#[test]
fn one_env_matches_recursive_reference() {
    let episodes = 12;
    let mut cov = Coverage::default();
    let mut cov_hier = Coverage::default();
    let mut cov_sync = Coverage::default();
    let mut total = 0;
    for c in configs().into_iter().chain(explore_configs()) {
        let task = toy(c.max_actions, c.terminate_on_goal);
        let spec = coord_spec(&task, &c, true);
        for seed in SEEDS {
            let stream = seed % 3;
            let what = format!("{c:?}, seed {seed}");
            let reference = run_reference(&task, &c, &spec, seed, stream, 0, episodes);
            let (rec, results) = run_iter(&task, &spec, 1, seed, stream, episodes);
            for l in 0..c.k {
                assert_same_rows(&rec.rows[l], &reference.rec.rows[l], &format!("{what}, level {l}"));
                total += rec.rows[l].len();
            }
            assert_eq!(results, reference.results, "{what}: episode results");
            // Stronger still: the same policy queries and stores, interleaved in the same order.
            assert!(rec.log_keys() == reference.rec.log_keys(), "{what}: the logs of policy queries and stores differ");
            cov.add(&reference.cov);
            if c.k > 1 {
                cov_hier.add(&reference.cov);
            }
            if c.x.sync && c.k > 1 {
                cov_sync.add(&reference.cov);
            }
        }
    }
    assert!(total > 10_000, "only {total} transitions compared");
    // Every branch of the recursion was exercised.
    let c = cov_hier;
    for (name, v) in [
        ("successes", c.successes),
        ("budget ends", c.budget_ends),
        ("top-level horizon ends", c.top_horizon_ends),
        ("own-goal ends", c.own_goal_ends),
        ("higher-goal ends", c.higher_goal_ends),
        ("maxed-out children", c.maxed_out),
        ("penalties", c.penalties),
        ("children that reached", c.child_reached),
        ("children that missed", c.child_missed),
    ] {
        assert!(v > 0, "no {name} in the test runs: {c:?}");
    }
    assert!(cov.successes < cov.episodes, "{cov:?}");
    // The synchronized configurations exercised every mode and both kinds of fallback.
    let s = cov_sync;
    assert!(s.modes.iter().all(|&m| m > 100) && s.greedy_fallbacks > 100 && s.uniform > 100, "{s:?}");
}

/// Executed rows (revision 3's surprise explorer learns from them): one per decision of every level in training,
/// with the action the level emitted (not the hindsight action), who chose it, and truncation only where the
/// budget cut a child's sequence short; with Lewis's shaping at `m = 1` and no shift the actions are the
/// Gaussian explorer's, draw for draw.
#[test]
fn executed_rows_are_one_per_decision_with_the_action_taken() {
    let (mut choosers, mut truncated, mut relabelled) = (HashMap::new(), 0usize, 0usize);
    for c in explore_configs() {
        let task = toy(c.max_actions, c.terminate_on_goal);
        let spec = coord_spec(&task, &c, true);
        for seed in [2u64, 5] {
            let (rec, _) = run_iter(&task, &spec, 1, seed, 0, 10);
            for l in 0..c.k {
                let rows = rec.executed(l);
                let decisions = rec.log.iter().filter(|e| matches!(e, Ev::Act(x, _, _) if *x == l)).count();
                assert_eq!(rows.len(), decisions, "{c:?}: level {l}: one executed row per decision");
                for (r, ch, t) in &rows {
                    *choosers.entry(*ch).or_insert(0usize) += 1;
                    truncated += usize::from(*t);
                    assert!(l > 0 || !t, "a primitive step is never cut short");
                    let (lo, hi) = if l == 0 {
                        (&task.spec.action_low, &task.spec.action_high)
                    } else {
                        (&task.spec.subgoal_low, &task.spec.subgoal_high)
                    };
                    assert!(r.a.iter().zip(lo).zip(hi).all(|((a, lo), hi)| a >= lo && a <= hi), "{r:?}");
                }
                // Where the child missed its subgoal, the hindsight action (where the child ended up) and the
                // executed one (the subgoal) differ: the rows keep the latter.
                if l > 0 {
                    relabelled += rows.iter().filter(|(r, _, _)| r.a[..] != r.s2[..2]).count();
                }
            }
        }
    }
    for ch in [Chooser::Explorer, Chooser::Uniform, Chooser::Greedy, Chooser::Test] {
        assert!(choosers.get(&ch).is_some_and(|&n| n > 50), "{ch:?}: {choosers:?}");
    }
    assert!(truncated > 0 && relabelled > 0, "truncated {truncated}, relabelled {relabelled}");
    // Lewis at his initial output: the shaped explorer is the Gaussian one, bit for bit.
    let task = toy(30, true);
    let gauss = Cfg { x: sync(ExplorerKind::Gaussian, 0.8, false), ..cfg(2, 5, 30) };
    let spec_g = coord_spec(&task, &gauss, true);
    let mut spec_s = spec_g.clone();
    for l in &mut spec_s.levels {
        (l.explore.kind, l.explore.lewis, l.explore.revision) = (ExplorerKind::Surprise, LewisOutput::Shape, 3);
    }
    let (rg, resg) = run_iter(&task, &spec_g, 2, 9, 0, 8);
    // A `Levels` whose Lewis gives nothing: the coordinator fills m = 1 and no shift.
    let (rs, ress) = run_iter_with(&task, &spec_s, 2, 9, 0, 8, Rec { silent_lewis: true, ..Rec::new(&spec_s) });
    assert_eq!(resg, ress);
    for l in 0..2 {
        assert_same_rows(&rs.rows[l], &rg.rows[l], "shaped at m = 1 vs Gaussian");
    }
}

#[test]
fn evaluation_matches_recursive_reference_and_stores_nothing() {
    for c in configs().into_iter().chain(explore_configs()) {
        let task = toy(c.max_actions, c.terminate_on_goal);
        let spec = coord_spec(&task, &c, false);
        for seed in SEEDS {
            let what = format!("{c:?}, seed {seed}, evaluation");
            let reference = run_reference(&task, &c, &spec, seed, 0, 0, 6);
            let (rec, results) = run_iter(&task, &spec, 1, seed, 0, 6);
            for l in 0..c.k {
                assert!(rec.rows[l].is_empty(), "{what}: level {l} stored transitions");
            }
            assert!(!rec.log.is_empty());
            assert_eq!(results, reference.results, "{what}: episode results");
            assert!(rec.log_keys() == reference.rec.log_keys(), "{what}: the policy queries differ");
            // The top level runs until the end goal or the budget.
            for r in &results {
                if c.terminate_on_goal {
                    assert!(r.success_hac || r.steps == c.max_actions, "{what}: {r:?}");
                    assert!(!r.success_hac || r.ret > -(r.steps as f32), "{what}: {r:?}");
                } else {
                    assert_eq!(r.steps, c.max_actions, "{what}: {r:?}");
                }
            }
        }
    }
}

/// Groups transitions by the episode tag in their state, keeping their order.
fn by_episode(rows: &[Row]) -> HashMap<u32, Vec<RowKey>> {
    let mut m: HashMap<u32, Vec<RowKey>> = HashMap::new();
    for r in rows {
        assert_eq!(r.s[2].to_bits(), r.s2[2].to_bits(), "the tag is constant");
        m.entry(r.tag()).or_default().push(r.key());
    }
    m
}

#[test]
fn n_envs_give_the_transitions_of_separate_runs() {
    let n = 4;
    let episodes = 6;
    let variants = [
        Cfg { x: sync(ExplorerKind::Surprise, 0.7, true), ..cfg(3, 4, 30) },
        Cfg { x: sync(ExplorerKind::Ou, 0.8, false), ..cfg(2, 5, 30) },
        Cfg { x: Xp { lewis: LewisOutput::Shape, ..sync(ExplorerKind::Surprise, 0.7, false) }, ..cfg(3, 4, 30) },
    ];
    for c in [cfg(2, 5, 30), cfg(3, 4, 30), cfg(2, 6, 30)].into_iter().chain(variants) {
        let task = toy(c.max_actions, c.terminate_on_goal);
        let spec = coord_spec(&task, &c, true);
        for seed in [3u64, 99] {
            let stream = 5;
            let what = format!("{c:?}, seed {seed}, {n} envs");
            let (rec, results) = run_iter(&task, &spec, n, seed, stream, episodes);
            let refs: Vec<RefRun> =
                (0..n).map(|e| run_reference(&task, &c, &spec, seed, stream, e, episodes)).collect();
            // Episode tags are unique, so each transition names the (environment, episode) it came from.
            let tags: HashSet<u32> = refs.iter().flat_map(|r| r.tags.iter().map(|t| t.to_bits())).collect();
            assert_eq!(tags.len(), n * episodes, "{what}: episode tags collide");
            for l in 0..c.k {
                let mut want: HashMap<u32, Vec<RowKey>> = HashMap::new();
                for r in &refs {
                    want.extend(by_episode(&r.rec.rows[l]));
                }
                let got = by_episode(&rec.rows[l]);
                let total: usize = refs.iter().map(|r| r.rec.rows[l].len()).sum();
                assert_eq!(rec.rows[l].len(), total, "{what}, level {l}: count");
                for (tag, rows) in &want {
                    assert!(
                        got.get(tag) == Some(rows),
                        "{what}, level {l}: an episode's transitions differ from its separate run"
                    );
                }
                assert_eq!(got.len(), want.len(), "{what}, level {l}: episodes");
            }
            for (e, r) in refs.iter().enumerate() {
                let mine: Vec<EpisodeResult> = results.iter().filter(|x| x.env == e).copied().collect();
                assert_eq!(mine, r.results, "{what}: env {e} episode results");
            }
            // The batch really interleaves environments: several rows per policy query.
            assert!(
                rec.log.iter().any(|e| matches!(e, Ev::Act(0, _, m) if *m == n)),
                "{what}: level 0 never evaluated over the whole batch"
            );
            // One batched policy evaluation per level per step, top-down.
            let mut prev: Option<usize> = None;
            for ev in &rec.log {
                if let Ev::Act(l, _, _) = ev {
                    if let Some(p) = prev {
                        assert!(p == 0 || *l < p, "{what}: level {l} evaluated twice in a step");
                    }
                    prev = Some(*l);
                }
            }
        }
    }
}

// ------------------------------------------------------------------------------------------------------------
// Rule checks on the coordinator's log alone (n = 1, training)
// ------------------------------------------------------------------------------------------------------------

/// One coordinator step as seen through [`Levels`]: the policy queries (level, state, goal) and the transitions
/// stored per level, and whether the episode ended.
struct StepLog {
    acts: Vec<(usize, Vec<f32>, Vec<f32>)>,
    stores: Vec<Vec<Row>>,
    end: bool,
}

fn parse_steps(rec: &Rec, k: usize) -> Vec<StepLog> {
    let mut steps: Vec<StepLog> = Vec::new();
    let mut after_level0 = true;
    for ev in &rec.log {
        match ev {
            Ev::Act(l, x, n) => {
                assert_eq!(*n, 1);
                if after_level0 {
                    steps.push(StepLog { acts: Vec::new(), stores: vec![Vec::new(); k], end: false });
                }
                let st = steps.last_mut().unwrap();
                st.acts.push((*l, x[..SD].to_vec(), x[SD..].to_vec()));
                after_level0 = *l == 0;
            }
            Ev::Store(l, j) => steps.last_mut().unwrap().stores[*l].push(rec.rows[*l][*j].clone()),
            Ev::EpisodeEnd => steps.last_mut().unwrap().end = true,
            Ev::Lewis(..) | Ev::Record(..) => {}
        }
    }
    steps
}

#[derive(Debug, Default)]
struct RuleCounts {
    sequences: usize,
    child_maxed_out: usize,
    penalties: usize,
    her: usize,
    /// Top-level sequences followed by a new one within an episode (`terminate_on_goal = false`).
    top_restarts: usize,
}

fn same(a: &[f32], b: &[f32]) -> bool {
    bits(a) == bits(b)
}

/// Checks, from the policy queries and stores alone, HAC's storing rules [HAC §1.3–1.6]:
/// - per step, the levels that choose are `j, …, 0` with `j` the lowest level whose sequence is open;
/// - each ended attempt stores its action transition `(s_start, ha, r, s′, g, r = 0 ⇔ terminal ⇔ reached)`, the
///   hindsight action being the child's goal if the child reached it, else `proj_sub(s′)`;
/// - a penalty `(s_start, subgoal, −H, s′, g, terminal)` only if the child maxed out (`H` attempts, goal not
///   reached); with `λ = 1` exactly then, with `λ = 0` never;
/// - a sequence ends exactly when its goal or a higher one is reached, after `H` attempts, or at the budget, and
///   then stores `min(G, T)·T` hindsight transitions: `min(G, T)` blocks relabelling all `T` transitions with an
///   achieved goal of the sequence (non-decreasing picks, the last one the final achieved goal);
/// - per finished sequence of `T` attempts: `T + min(G, T)·T + penalties` transitions in all.
fn check_rules(task: &Toy, spec: &CoordSpec, c: &Cfg, rec: &Rec) -> RuleCounts {
    let k = spec.levels.len();
    let steps = parse_steps(rec, k);
    let thr = |i: usize| &spec.levels[i].thresholds;
    let mut counts = RuleCounts::default();
    let mut goal: Vec<Vec<f32>> = vec![Vec::new(); k];
    let mut start: Vec<Vec<f32>> = vec![Vec::new(); k];
    let mut seq: Vec<Vec<Row>> = vec![Vec::new(); k];
    let mut seq_stored = vec![0usize; k];
    let mut seq_pen = vec![0usize; k];
    let mut maxed = vec![false; k];
    let mut from = k - 1;
    let mut new_episode = true;
    let mut ep_steps = 0;
    let mut restarted = false;
    for (t, st) in steps.iter().enumerate() {
        let what = format!("{c:?}, step {t}");
        if new_episode {
            from = k - 1;
            ep_steps = 0;
        }
        let levels: Vec<usize> = st.acts.iter().map(|a| a.0).collect();
        assert_eq!(levels, (0..=from).rev().collect::<Vec<_>>(), "{what}: who chooses");
        let s_before = st.acts[0].1.clone();
        for (l, s, g) in &st.acts {
            assert!(same(s, &s_before), "{what}: all levels see the current state");
            let opens = *l < from || new_episode || restarted;
            if opens {
                // A new goal (from the parent, or the episode's end goal): a new attempt sequence.
                assert!(seq[*l].is_empty(), "{what}: level {l}'s previous sequence was not finalized");
                seq_stored[*l] = 0;
                seq_pen[*l] = 0;
                goal[*l] = g.clone();
            } else {
                assert!(same(g, &goal[*l]), "{what}: level {l}'s goal changed within a sequence");
            }
            start[*l] = s.clone();
        }
        restarted = false;
        ep_steps += 1;
        let s_after = st.stores[0][0].s2.clone();
        let reached: Vec<bool> = (0..k).map(|i| goal_reached(&goal[i], &proj(task, k, i, &s_after), thr(i))).collect();
        let maxlay = (0..k).filter(|&i| reached[i] && (i < k - 1 || c.terminate_on_goal)).max();
        let budget = ep_steps >= c.max_actions;
        let mut open_level = None;
        for i in 0..k {
            let h = spec.levels[i].horizon;
            if open_level.is_some() {
                assert!(st.stores[i].is_empty(), "{what}: level {i} stored while its attempt goes on");
                continue;
            }
            // Level i's attempt ended (level 0 always; above, the child's sequence ended).
            let rows = &st.stores[i];
            assert!(!rows.is_empty(), "{what}: level {i}'s ended attempt stored nothing");
            let a = &rows[0];
            assert!(same(&a.s, &start[i]), "{what}: level {i}: s is the attempt's start state");
            assert!(same(&a.s2, &s_after), "{what}: level {i}: s′ is the new state");
            assert!(same(&a.g, &goal[i]), "{what}: level {i}: g is the level's goal");
            assert_eq!(
                (a.r, a.terminal),
                (if reached[i] { 0.0 } else { -1.0 }, reached[i]),
                "{what}: level {i}: reward"
            );
            if i > 0 {
                let want = if reached[i - 1] { goal[i - 1].clone() } else { proj(task, k, i - 1, &s_after) };
                assert!(same(&a.a, &want), "{what}: level {i}: hindsight action");
            }
            seq[i].push(a.clone());
            let n_att = seq[i].len();
            assert!(n_att <= h, "{what}: level {i}: more than H attempts");
            let mut p = 1;
            let child_maxed = i > 0 && maxed[i - 1];
            counts.child_maxed_out += child_maxed as usize;
            let penalty = rows.len() > p && rows[p].r == -(h as f32);
            if penalty {
                let pr = &rows[p];
                assert!(child_maxed, "{what}: level {i}: penalty though the child did not max out");
                assert!(same(&pr.a, &goal[i - 1]), "{what}: level {i}: penalty action = the subgoal");
                assert!(same(&pr.s, &a.s) && same(&pr.s2, &a.s2) && same(&pr.g, &a.g));
                assert!(pr.terminal, "{what}: penalty is terminal");
                p += 1;
                counts.penalties += 1;
                seq_pen[i] += 1;
            }
            if c.lambda == 0.0 {
                assert!(!penalty, "{what}: level {i}: penalty with λ = 0");
            }
            if c.lambda == 1.0 && i > 0 {
                assert_eq!(penalty, child_maxed, "{what}: level {i}: λ = 1, every subgoal is tested");
            }
            seq_stored[i] += rows.len();
            let seq_end = maxlay.is_some_and(|m| m >= i) || budget || n_att >= h;
            if !seq_end {
                assert_eq!(rows.len(), p, "{what}: level {i}: hindsight goals before the sequence ended");
                open_level = Some(i);
                continue;
            }
            maxed[i] = n_att >= h && !reached[i];
            // Hindsight-goal transitions.
            let tt = n_att;
            let m = c.her_goals.min(tt);
            assert_eq!(rows.len() - p, m * tt, "{what}: level {i}: min(G, T)·T hindsight transitions");
            let her = &rows[p..];
            let mut prev = 0;
            for b in 0..m {
                let blk = &her[b * tt..(b + 1) * tt];
                let g2 = &blk[0].g;
                for (x, y) in blk.iter().zip(&seq[i]) {
                    assert!(same(&x.s, &y.s) && same(&x.a, &y.a) && same(&x.s2, &y.s2));
                    assert!(same(&x.g, g2), "{what}: level {i}: one goal per block");
                    let hit = goal_reached(g2, &proj(task, k, i, &y.s2), thr(i));
                    assert_eq!((x.r, x.terminal), (if hit { 0.0 } else { -1.0 }, hit));
                }
                let j = (prev..tt)
                    .find(|&j| same(&proj(task, k, i, &seq[i][j].s2), g2))
                    .unwrap_or_else(|| panic!("{what}: level {i}: a hindsight goal not achieved in order"));
                prev = j;
            }
            let last = proj(task, k, i, &seq[i][tt - 1].s2);
            assert!(same(&her[(m - 1) * tt].g, &last), "{what}: level {i}: the last goal is the final one");
            assert_eq!(seq_stored[i], tt + m * tt + seq_pen[i], "{what}: level {i}: sequence size");
            counts.sequences += 1;
            counts.her += m * tt;
            seq[i].clear();
        }
        match open_level {
            Some(j) => {
                assert!(!st.end, "{what}: the episode ended with level {j}'s sequence open");
                from = j;
                new_episode = false;
            }
            None if !c.terminate_on_goal && !budget => {
                // A task that runs its whole horizon: the top level's used-up sequence is followed by a new one
                // (with the same end goal) and the episode goes on.
                assert!(!st.end, "{what}: the episode ended before its budget");
                assert!(!reached[k - 1] || seq[k - 1].is_empty());
                from = k - 1;
                new_episode = false;
                restarted = true;
                counts.top_restarts += 1;
            }
            None => {
                assert!(st.end, "{what}: every sequence ended but the episode did not");
                new_episode = true;
            }
        }
    }
    assert!(new_episode, "the run ends at an episode end");
    counts
}

fn rule_run(c: &Cfg, seed: u64, episodes: usize) -> RuleCounts {
    let task = toy(c.max_actions, c.terminate_on_goal);
    let spec = coord_spec(&task, c, true);
    let (rec, results) = run_iter(&task, &spec, 1, seed, 0, episodes);
    assert_eq!(results.len(), episodes);
    check_rules(&task, &spec, c, &rec)
}

#[test]
fn penalties_only_when_tested_and_maxed_out() {
    for base in [cfg(2, 5, 30), cfg(3, 3, 30), cfg(3, 4, 30)] {
        let mut never = 0;
        let mut always = (0, 0);
        for seed in SEEDS {
            let off = rule_run(&Cfg { lambda: 0.0, ..base }, seed, 15);
            assert_eq!(off.penalties, 0);
            never += off.child_maxed_out;
            let on = rule_run(&Cfg { lambda: 1.0, ..base }, seed, 15);
            assert_eq!(on.penalties, on.child_maxed_out, "λ = 1: a penalty per maxed-out child");
            always.0 += on.penalties;
            always.1 += on.sequences;
        }
        assert!(never > 0, "{base:?}: λ = 0 runs had no maxed-out child to not penalise");
        assert!(always.0 > 0, "{base:?}: λ = 1 runs gave no penalty");
    }
}

#[test]
fn stored_counts_per_sequence_follow_the_rules() {
    let mut seqs = 0;
    let mut pens = 0;
    for c in configs() {
        for seed in SEEDS {
            let r = rule_run(&c, seed, 12);
            seqs += r.sequences;
            pens += r.penalties;
            assert!(r.her > 0);
            if c.terminate_on_goal {
                assert_eq!(r.top_restarts, 0, "{c:?}: the top level's sequence ends the episode");
            } else if c.k > 1 && c.h.pow(c.k as u32) < c.max_actions {
                assert!(r.top_restarts > 0, "{c:?}: H^k < budget, yet no top-level sequence was followed by another");
            }
        }
    }
    assert!(seqs > 1000 && pens > 0, "{seqs} sequences, {pens} penalties");
}
