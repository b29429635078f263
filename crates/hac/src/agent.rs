//! The learning side of a hierarchy: per level, a DDPG actor-critic and a replay buffer; and the glue that
//! turns a [`HacConfig`] and a task's spaces into the coordinator's constants.

use hacesak_env::{Rng, TaskSpec, make_rng};

use crate::config::HacConfig;
use crate::coordinator::{CoordSpec, LevelSpec, Levels, Transition};
use crate::explore::{ActionSpace, ExploreParams, ExplorerKind, LewisOutput, SyncFallback};
use crate::levels::ExecutedRow;
use crate::nets::{ActorCopy, Ddpg, NetError, NetSpec, UpdateStats};
use crate::replay::{Batch, Dims, ReplayBuffer, hac_capacity_of};
use crate::shaped::{ShapedProposer, ShapedSpec, ShapedSurprise};
use crate::surprise::{LewisCopy, Surprise, SurpriseSpec};

/// Random stream of network initialisation.
pub const STREAM_INIT: u64 = hacesak_env::streams::INIT;
/// Random stream of minibatch sampling.
pub const STREAM_SAMPLE: u64 = hacesak_env::streams::SAMPLE;
/// Random stream of revision 3's held-out routing.
pub const STREAM_SURPRISE_ROUTE: u64 = hacesak_env::streams::SURPRISE_ROUTE;
/// Random stream of revision 3's surprise training draws.
pub const STREAM_SURPRISE_TRAIN: u64 = hacesak_env::streams::SURPRISE_TRAIN;

/// What a surprise explorer's Lewis gives under `cfg`'s revision.
pub fn lewis_output(cfg: &HacConfig) -> LewisOutput {
    if cfg.exploration_revision >= 3 {
        LewisOutput::Shape
    } else if cfg.surprise.output() == crate::surprise::SurpriseOutput::Action {
        LewisOutput::Action
    } else {
        LewisOutput::Perturbation
    }
}

/// Whether `cfg` builds revision 3's surprise explorer.
pub fn is_shaped(cfg: &HacConfig) -> bool {
    cfg.explorer == ExplorerKind::Surprise && cfg.exploration_revision >= 3
}

/// The horizon of level `i`: `hac.horizons[i]` when given, else `H`, when `k > 1`; the task's step budget for a
/// 1-level agent [HAC §1.3].
pub fn level_horizon(cfg: &HacConfig, task: &TaskSpec, i: usize) -> usize {
    if cfg.levels == 1 { task.max_actions } else { cfg.horizons.get(i).copied().unwrap_or(cfg.horizon) }
}

/// The coordinator constants of a hierarchy for `task`.
pub fn coord_spec(cfg: &HacConfig, task: &TaskSpec, train: bool) -> CoordSpec {
    let k = cfg.levels;
    let levels = (0..k)
        .map(|i| {
            let space = if i == 0 {
                ActionSpace::new(task.action_low.clone(), task.action_high.clone(), cfg.atomic_noise)
            } else {
                ActionSpace::new(task.subgoal_low.clone(), task.subgoal_high.clone(), cfg.subgoal_noise)
            };
            let (goal_dim, thresholds) = if i == k - 1 {
                (task.end_goal_dim, task.end_goal_thresholds.clone())
            } else {
                (task.subgoal_dim, task.subgoal_thresholds.clone())
            };
            let explore = ExploreParams {
                sync: cfg.sync,
                gamma: cfg.perturb_prob_of(i),
                rho: cfg.random_action,
                lambda: cfg.subgoal_test,
                kind: cfg.explorer,
                ou_theta: cfg.ou_theta,
                // Level 0 never acts greedily in training outside `Test` (§3).
                greedy_fallback: cfg.sync_fallback == SyncFallback::Greedy && i > 0,
                revision: cfg.exploration_revision,
                lewis: lewis_output(cfg),
            };
            LevelSpec { horizon: level_horizon(cfg, task, i), space, goal_dim, thresholds, explore }
        })
        .collect();
    CoordSpec { levels, her_goals: cfg.her_goals, train }
}

/// The bytes a hierarchy for `task` allocates when it is built and when it learns: per level, the replay buffer
/// at its capacity (and a surprise explorer's held-out set), every network's weights with both Adam moments
/// (actor, critic; Lewis, Clark), and one minibatch's activations and gradients. Computed from the
/// configuration alone, without allocating, so that a configuration the machine cannot hold is refused before
/// anything is built (saturating: an absurd configuration gives `u64::MAX`).
pub fn memory_bytes(cfg: &HacConfig, task: &TaskSpec) -> MemoryNeed {
    let spec = coord_spec(cfg, task, true);
    let b = |x: usize| x as u64;
    let mul = |a: u64, c: u64| a.saturating_mul(c);
    let add = |a: u64, c: u64| a.saturating_add(c);
    // Weights, gradient and two Adam moments per parameter, and the activations of a batch going forward and
    // back through the widest part of the network.
    let net = |input: usize, hidden: &[usize], output: usize, batch: usize| {
        let mut params = 0u64;
        let mut prev = b(input);
        for &w in hidden.iter().chain(std::iter::once(&output)) {
            params = add(params, add(mul(prev, b(w)), b(w)));
            prev = b(w);
        }
        let widths = hidden.iter().fold(b(input + output), |acc, &w| add(acc, b(w)));
        add(mul(params, 4 * 4), mul(mul(b(batch), widths), 4 * 3))
    };
    let mut m = MemoryNeed::default();
    let horizons: Vec<usize> = spec.levels.iter().map(|l| l.horizon).collect();
    for (i, l) in spec.levels.iter().enumerate() {
        let (s, a, g) = (task.state_dim, l.space.dim(), l.goal_dim);
        let cap = hac_capacity_of(i, &horizons, cfg.her_goals, cfg.episodes_to_store).max(6);
        let row = b(2 * s + a + g + 2) * 4;
        m.replay = add(m.replay, mul(b(cap), row));
        m.networks = add(m.networks, net(s + g, &cfg.hidden, a, cfg.batch_size));
        m.networks = add(m.networks, net(s + g + a, &cfg.hidden, 1, cfg.batch_size));
        if is_shaped(cfg) {
            let sc = &cfg.surprise;
            // Executed rows (training and held-out) at capacity; Lewis (with a shift head) and K Clarks.
            let rows = b(crate::shaped::row_floats(s, a, g)) * 4;
            let held = crate::shaped::held_out_capacity(cap, sc.held_out_fraction());
            m.replay = add(m.replay, mul(add(b(cap), b(held)), rows));
            m.networks = add(m.networks, net(s + a, &sc.hidden, 2 * a, sc.batch_size));
            m.networks = add(m.networks, mul(b(sc.ensemble()), net(s + a, &sc.hidden, s, sc.batch_size)));
        } else if cfg.explorer == ExplorerKind::Surprise {
            let sc = &cfg.surprise;
            let held = (cap / sc.held_out_every().max(1)).clamp(64, 100_000);
            m.replay = add(m.replay, mul(b(held), row));
            m.networks = add(m.networks, net(s + a, &sc.hidden, a, sc.batch_size));
            m.networks = add(m.networks, net(s + a, &sc.hidden, s, sc.batch_size));
        }
    }
    m
}

/// What [`memory_bytes`] estimates, in bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MemoryNeed {
    /// Replay buffers and held-out sets at capacity.
    pub replay: u64,
    /// Weights, gradients, Adam moments and one minibatch's activations of every network.
    pub networks: u64,
}

impl MemoryNeed {
    /// Everything (saturating).
    pub fn total(&self) -> u64 {
        self.replay.saturating_add(self.networks)
    }
}

/// One level: networks, replay buffer, sampling stream and the statistics of its last update round.
pub struct Level {
    /// Actor and critic.
    pub nets: Ddpg,
    /// Replay buffer.
    pub buffer: ReplayBuffer,
    /// Minibatch sampling stream.
    pub rng: Rng,
    batch: Batch,
    /// Statistics of the updates since they were last taken.
    pub stats: UpdateStats,
    /// Revision 2's (literal) adversarial-surprise explorer, for levels that use one.
    pub surprise: Option<SurpriseLevel>,
    /// Revision 3's adversarial-surprise explorer, for levels that use one.
    pub shaped: Option<ShapedSurprise>,
    /// Revision 3's training steps per actor-critic update (`hac.surprise.steps_per_update`).
    pub shaped_steps: usize,
}

/// A level's surprise explorer with its training schedule and held-out transitions.
pub struct SurpriseLevel {
    /// Lewis and Clark.
    pub nets: Surprise,
    /// Transitions kept out of training, for Clark's held-out error.
    pub held_out: ReplayBuffer,
    /// One stored transition in this many goes to `held_out`.
    pub every: u64,
    /// Transitions stored so far.
    pub stored: u64,
    /// Minibatch of one Lewis/Clark step.
    pub batch_size: usize,
    /// Lewis/Clark steps per actor-critic update.
    pub steps_per_update: usize,
    batch: Batch,
}

/// Revision 3's surprise explorer of a level (`cap`: its replay capacity), its networks drawn from `init` and
/// its own streams from `seed`'s for level `i`.
fn shaped_explorer(
    cfg: &HacConfig,
    task: &TaskSpec,
    l: &LevelSpec,
    cap: usize,
    init: &mut Rng,
    (seed, i): (u64, u64),
) -> ShapedSurprise {
    let sc = &cfg.surprise;
    let spec = ShapedSpec {
        state: task.state_dim,
        action: l.space.dim(),
        goal: l.goal_dim,
        low: l.space.low.clone(),
        high: l.space.high.clone(),
        sigma: l.space.sigma,
        hidden: sc.hidden.clone(),
        ensemble: sc.ensemble(),
        lr: sc.lr,
        batch_size: sc.batch_size,
        shape: sc.shape(),
        shift: sc.shift(),
        freeze_lewis: sc.freeze_lewis(),
        held_out_fraction: sc.held_out_fraction(),
        capacity: cap,
    };
    let route = make_rng(seed, STREAM_SURPRISE_ROUTE, i);
    let train = make_rng(seed, STREAM_SURPRISE_TRAIN, i);
    ShapedSurprise::new(spec, init, route, train)
}

impl SurpriseLevel {
    /// Revision 2's surprise explorer of a level (`cap`: its replay capacity), its networks drawn from `init`.
    fn new(cfg: &HacConfig, task: &TaskSpec, l: &LevelSpec, dims: Dims, cap: usize, init: &mut Rng) -> Self {
        let sc = &cfg.surprise;
        let spec = SurpriseSpec {
            state: task.state_dim,
            action: l.space.dim(),
            low: l.space.low.clone(),
            high: l.space.high.clone(),
            scale: l.space.noise_std.clone(),
            hidden: sc.hidden.clone(),
            lr: sc.lr,
            clark_on: sc.clark_on(),
            output: sc.output(),
        };
        SurpriseLevel {
            nets: Surprise::new(spec, init),
            held_out: ReplayBuffer::new(dims, (cap / sc.held_out_every()).clamp(64, 100_000)),
            every: sc.held_out_every() as u64,
            stored: 0,
            batch_size: sc.batch_size,
            steps_per_update: sc.steps_per_update,
            batch: Batch::default(),
        }
    }

    /// Clark's error on up to 1024 held-out transitions with their own actions (`None` without any).
    pub fn held_out_error(&self, rng: &mut Rng) -> Option<f32> {
        if self.held_out.is_empty() {
            return None;
        }
        let mut b = Batch::default();
        self.held_out.sample(rng, 1024.min(self.held_out.len()), &mut b);
        Some(self.nets.clark_error(&b, &b.a))
    }
}

impl Level {
    /// Level `i` of a hierarchy for `task` (`l`: its coordinator constants; `cap`: its replay capacity), its
    /// networks drawn from stream `STREAM_INIT` of `seed` for level `i` (DDPG's first, then the explorer's).
    fn new(cfg: &HacConfig, task: &TaskSpec, l: &LevelSpec, cap: usize, (seed, i): (u64, u64)) -> Self {
        let dims = Dims { state: task.state_dim, action: l.space.dim(), goal: l.goal_dim };
        let net = NetSpec {
            state: task.state_dim,
            goal: l.goal_dim,
            action: l.space.dim(),
            action_low: l.space.low.clone(),
            action_high: l.space.high.clone(),
            hidden: cfg.hidden.clone(),
            q_bound: l.horizon as f32,
            gamma: cfg.gamma,
            lr_actor: cfg.lr_actor,
            lr_critic: cfg.lr_critic,
            action_l2: cfg.action_l2 as f32,
        };
        let mut init = make_rng(seed, STREAM_INIT, i);
        let nets = Ddpg::new(net, &mut init);
        let shaped = is_shaped(cfg).then(|| shaped_explorer(cfg, task, l, cap, &mut init, (seed, i)));
        let surprise = (cfg.explorer == ExplorerKind::Surprise && !is_shaped(cfg))
            .then(|| SurpriseLevel::new(cfg, task, l, dims, cap, &mut init));
        Level {
            nets,
            buffer: ReplayBuffer::new(dims, cap),
            rng: make_rng(seed, STREAM_SAMPLE, i),
            batch: Batch::default(),
            stats: UpdateStats::default(),
            surprise,
            shaped,
            shaped_steps: cfg.surprise.steps_per_update,
        }
    }

    /// Runs `n` updates with minibatches of `min(len, batch_size)` if the buffer holds more than `min_buffer`
    /// transitions.
    pub fn learn(&mut self, n: usize, batch_size: usize, min_buffer: usize) -> Result<(), NetError> {
        if self.buffer.len() <= min_buffer || self.buffer.is_empty() {
            return Ok(());
        }
        let b = batch_size.min(self.buffer.len());
        for _ in 0..n {
            self.buffer.sample(&mut self.rng, b, &mut self.batch);
            let (c, a, q) = self.nets.update(&self.batch)?;
            let s = &mut self.stats;
            s.critic_loss += c;
            s.actor_loss += a;
            s.mean_q += q;
            s.updates += 1;
            if let Some(sp) = &mut self.surprise {
                let sb = sp.batch_size.min(self.buffer.len());
                for _ in 0..sp.steps_per_update {
                    self.buffer.sample(&mut self.rng, sb, &mut sp.batch);
                    sp.nets.train_step(&sp.batch)?;
                }
            }
            if let Some(x) = &mut self.shaped {
                let nets = &self.nets;
                for _ in 0..self.shaped_steps {
                    x.train_step(&|inputs, n, out| nets.act(inputs, n, out))?;
                }
            }
        }
        Ok(())
    }

    /// Returns the mean statistics since the last call and resets them.
    pub fn take_stats(&mut self) -> UpdateStats {
        let s = std::mem::take(&mut self.stats);
        if s.updates == 0 {
            return s;
        }
        let n = s.updates as f32;
        UpdateStats {
            critic_loss: s.critic_loss / n,
            actor_loss: s.actor_loss / n,
            mean_q: s.mean_q / n,
            updates: s.updates,
        }
    }
}

/// All levels of a hierarchy.
pub struct Agent {
    /// Levels, bottom first.
    pub levels: Vec<Level>,
    cfg: HacConfig,
}

impl Agent {
    /// Builds the hierarchy for `task` with weights drawn from `seed`.
    pub fn new(cfg: &HacConfig, task: &TaskSpec, seed: u64) -> Self {
        let spec = coord_spec(cfg, task, true);
        let horizons: Vec<usize> = spec.levels.iter().map(|l| l.horizon).collect();
        let levels = spec
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let cap = hac_capacity_of(i, &horizons, cfg.her_goals, cfg.episodes_to_store);
                Level::new(cfg, task, l, cap, (seed, i as u64))
            })
            .collect();
        Self { levels, cfg: cfg.clone() }
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &HacConfig {
        &self.cfg
    }

    /// Runs `n` updates on every level, the levels in parallel when `parallel` (results are identical either
    /// way: each level has its own sampling stream).
    pub fn learn(&mut self, n: usize, parallel: bool) -> Result<(), NetError> {
        learn_levels(&mut self.levels, n, (self.cfg.batch_size, self.cfg.min_buffer), parallel)
    }

    /// Starts [`Agent::learn`] on a background thread and returns at once. The levels go with it: until
    /// [`Agent::finish_learning`] this agent has none, so act meanwhile with a [`LaggedActor`] taken *before*
    /// this call. The updates are the same as `learn`'s, bit for bit.
    pub fn start_learning(&mut self, n: usize, parallel: bool) -> LearnJob {
        let mut levels = std::mem::take(&mut self.levels);
        let sizes = (self.cfg.batch_size, self.cfg.min_buffer);
        LearnJob(std::thread::spawn(move || {
            let r = learn_levels(&mut levels, n, sizes, parallel);
            (levels, r)
        }))
    }

    /// Waits for a job of [`Agent::start_learning`] and takes its levels back.
    pub fn finish_learning(&mut self, job: LearnJob) -> Result<(), NetError> {
        let (levels, r) = job.0.join().map_err(|_| NetError::Panicked)?;
        self.levels = levels;
        r
    }

    /// Frozen copies of every level's actor (and Lewis), to act with while the levels learn.
    pub fn lagged(&self) -> LaggedActor {
        LaggedActor {
            actors: self.levels.iter().map(|l| l.nets.actor_copy()).collect(),
            lewis: self.levels.iter().map(|l| l.surprise.as_ref().map(|sp| sp.nets.lewis_copy())).collect(),
            shaped: self.levels.iter().map(|l| l.shaped.as_ref().map(ShapedSurprise::proposer)).collect(),
            action_dims: self.levels.iter().map(|l| l.nets.spec().action).collect(),
            staged: Vec::new(),
        }
    }
}

/// `n` updates of every level: one after another, or with `parallel` each on a thread of its own. Every
/// network's math runs single-threaded on the thread of its level, and each level owns its networks and
/// sampling stream, so both ways give the same results.
fn learn_levels(levels: &mut [Level], n: usize, (bs, mb): (usize, usize), parallel: bool) -> Result<(), NetError> {
    if parallel && levels.len() > 1 {
        let results: Vec<Result<(), NetError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = levels.iter_mut().map(|l| scope.spawn(move || l.learn(n, bs, mb))).collect();
            handles.into_iter().map(|h| h.join().unwrap_or(Err(NetError::Panicked))).collect()
        });
        results.into_iter().collect()
    } else {
        for l in levels.iter_mut() {
            l.learn(n, bs, mb)?;
        }
        Ok(())
    }
}

/// Levels learning on a background thread (see [`Agent::start_learning`]).
pub struct LearnJob(std::thread::JoinHandle<(Vec<Level>, Result<(), NetError>)>);

/// An owned transition or executed row, held back until the levels are home again.
#[derive(Debug, Clone)]
struct Staged {
    level: usize,
    s: Vec<f32>,
    a: Vec<f32>,
    r: f32,
    s2: Vec<f32>,
    g: Vec<f32>,
    terminal: bool,
    /// An executed row (its chooser and whether it was cut short), not a transition.
    executed: Option<(crate::explore::Chooser, bool)>,
}

/// What the coordinator acts with while the levels learn: frozen copies of the actors (and Lewis) from before
/// the learning started, and a queue of the transitions to store afterwards ([`LaggedActor::flush_into`]), in
/// the order they came.
pub struct LaggedActor {
    actors: Vec<ActorCopy>,
    lewis: Vec<Option<LewisCopy>>,
    shaped: Vec<Option<ShapedProposer>>,
    action_dims: Vec<usize>,
    staged: Vec<Staged>,
}

impl LaggedActor {
    /// Transitions waiting to be stored.
    pub fn staged(&self) -> usize {
        self.staged.len()
    }

    /// Stores the queued transitions into `agent`, in order (its levels must be home).
    pub fn flush_into(&mut self, agent: &mut Agent) {
        for t in self.staged.drain(..) {
            match t.executed {
                None => agent
                    .store(t.level, Transition { s: &t.s, a: &t.a, r: t.r, s2: &t.s2, g: &t.g, terminal: t.terminal }),
                Some((chooser, truncated)) => {
                    agent.record(t.level, ExecutedRow { s: &t.s, a: &t.a, s2: &t.s2, g: &t.g, chooser, truncated })
                }
            }
        }
    }
}

impl Levels for LaggedActor {
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        self.actors[level].act(inputs, n, out);
    }

    fn store(&mut self, level: usize, t: Transition<'_>) {
        self.staged.push(Staged {
            level,
            s: t.s.to_vec(),
            a: t.a.to_vec(),
            r: t.r,
            s2: t.s2.to_vec(),
            g: t.g.to_vec(),
            terminal: t.terminal,
            executed: None,
        });
    }

    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        match (&self.lewis[level], &self.shaped[level]) {
            (_, Some(p)) => p.propose(inputs, n, out),
            (Some(l), None) => l.propose(inputs, n, out),
            (None, None) => {
                out.clear();
                out.resize(n * self.action_dims[level], 0.0);
            }
        }
    }

    fn record(&mut self, level: usize, row: ExecutedRow<'_>) {
        if self.shaped[level].is_none() {
            return;
        }
        self.staged.push(Staged {
            level,
            s: row.s.to_vec(),
            a: row.a.to_vec(),
            r: 0.0,
            s2: row.s2.to_vec(),
            g: row.g.to_vec(),
            terminal: false,
            executed: Some((row.chooser, row.truncated)),
        });
    }
}

impl Levels for Agent {
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        self.levels[level].nets.act(inputs, n, out);
    }

    /// Every transition goes to the level's replay buffer; a surprise explorer's held-out set gets a copy of
    /// every `held_out_every`-th (`docs/reference/algorithm.md` §4), so surprise variants learn from the same data as the
    /// others. Under revision 1 the held-out transitions were taken out of the buffer instead.
    fn store(&mut self, level: usize, t: Transition<'_>) {
        let revision_1 = self.cfg.exploration_revision == 1;
        let l = &mut self.levels[level];
        if let Some(sp) = &mut l.surprise {
            sp.stored += 1;
            if sp.stored % sp.every == 0 {
                sp.held_out.push(t.s, t.a, t.r, t.s2, t.g, t.terminal);
                if revision_1 {
                    return;
                }
            }
        }
        l.buffer.push(t.s, t.a, t.r, t.s2, t.g, t.terminal);
    }

    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let l = &self.levels[level];
        match (&l.surprise, &l.shaped) {
            (_, Some(x)) => x.propose(inputs, n, out),
            (Some(sp), None) => sp.nets.propose(inputs, n, out),
            (None, None) => {
                out.clear();
                out.resize(n * l.nets.spec().action, 0.0);
            }
        }
    }

    /// Revision 3's surprise explorer records the row (routing it to its training or held-out rows).
    fn record(&mut self, level: usize, row: ExecutedRow<'_>) {
        if let Some(x) = &mut self.levels[level].shaped {
            x.record(&row);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::explore::Chooser;

    fn task() -> TaskSpec {
        TaskSpec {
            name: "t".into(),
            description: String::new(),
            state_dim: 3,
            action_dim: 2,
            action_low: vec![-1.0; 2],
            action_high: vec![1.0; 2],
            end_goal_dim: 2,
            end_goal_thresholds: vec![0.1; 2],
            subgoal_dim: 3,
            subgoal_thresholds: vec![0.1; 3],
            subgoal_low: vec![-2.0; 3],
            subgoal_high: vec![2.0; 3],
            max_actions: 20,
            terminate_on_goal: true,
        }
    }

    fn agent(explorer: ExplorerKind) -> Agent {
        let cfg = HacConfig { levels: 2, horizon: 5, batch_size: 16, min_buffer: 8, explorer, ..HacConfig::default() };
        Agent::new(&cfg, &task(), 3)
    }

    /// A deterministic transition `j` for `level` (state 3; level 0: action 2, goal 3; level 1: action 3,
    /// goal 2).
    fn fill(levels: &mut dyn Levels, j: usize) {
        for level in 0..2 {
            let f = |k: usize| ((j * 7 + k * 3 + level) as f32 * 0.37).sin();
            let (ad, gd) = if level == 0 { (2, 3) } else { (3, 2) };
            let s: Vec<f32> = (0..3).map(f).collect();
            let a: Vec<f32> = (3..3 + ad).map(f).collect();
            let s2: Vec<f32> = (10..13).map(f).collect();
            let g: Vec<f32> = (20..20 + gd).map(f).collect();
            let r = if j.is_multiple_of(4) { 0.0 } else { -1.0 };
            levels.store(level, Transition { s: &s, a: &a, r, s2: &s2, g: &g, terminal: r == 0.0 });
            let chooser = if j.is_multiple_of(3) { Chooser::Uniform } else { Chooser::Explorer };
            levels.record(level, ExecutedRow { s: &s, a: &a, s2: &s2, g: &g, chooser, truncated: j % 7 == 3 });
        }
    }

    fn params(a: &Agent) -> Vec<f32> {
        a.levels
            .iter()
            .flat_map(|l| {
                let mut v = l.nets.weights();
                if let Some(sp) = &l.surprise {
                    v.extend(sp.nets.lewis_weights());
                }
                if let Some(x) = &l.shaped {
                    v.extend(x.lewis_weights());
                    x.clark_weights().into_iter().for_each(|c| v.extend(c));
                }
                v
            })
            .collect()
    }

    #[test]
    fn per_level_horizons_reach_the_coordinator_the_buffers_and_the_critic_bound() {
        let base = HacConfig { levels: 2, horizon: 5, her_goals: 2, episodes_to_store: 10, ..HacConfig::default() };
        let cfg = HacConfig { horizons: vec![7, 3], ..base.clone() };
        let spec = coord_spec(&cfg, &task(), true);
        assert_eq!(spec.levels.iter().map(|l| l.horizon).collect::<Vec<_>>(), vec![7, 3]);
        let a = Agent::new(&cfg, &task(), 1);
        // Level 0: (1 + 2)·7 an attempt, 3 attempts an episode; the top: (1 + 2)·3 + 1 an episode.
        assert_eq!(a.levels[0].buffer.capacity(), 3 * 7 * 3 * 10);
        assert_eq!(a.levels[1].buffer.capacity(), (3 * 3 + 1) * 10);
        assert_eq!((a.levels[0].nets.spec().q_bound, a.levels[1].nets.spec().q_bound), (7.0, 3.0));
        // Without them, `H` everywhere, as before the key existed.
        let spec = coord_spec(&base, &task(), true);
        assert!(spec.levels.iter().all(|l| l.horizon == 5));
        // The memory estimate counts the same capacities (rows of 2·3 + 2 + 3 + 2 and 2·3 + 3 + 2 + 2 floats).
        assert_eq!(memory_bytes(&cfg, &task()).replay, 4 * 13 * (630 + 100));
    }

    #[test]
    fn the_held_out_set_is_made_of_copies_and_the_buffer_keeps_every_transition() {
        for (revision, fallback) in [(2, SyncFallback::Random), (1, SyncFallback::Greedy)] {
            let cfg = HacConfig {
                levels: 2,
                horizon: 5,
                explorer: ExplorerKind::Surprise,
                exploration_revision: revision,
                sync_fallback: fallback,
                ..HacConfig::default()
            };
            let mut a = Agent::new(&cfg, &task(), 3);
            for j in 0..100 {
                fill(&mut a, j);
            }
            let every = cfg.surprise.held_out_every();
            let held = a.levels[0].surprise.as_ref().unwrap().held_out.len();
            assert_eq!(held, 100 / every, "revision {revision}");
            let kept = if revision == 2 { 100 } else { 100 - 100 / every };
            assert_eq!(a.levels[0].buffer.len(), kept, "revision {revision}");
        }
    }

    #[test]
    fn level_0_never_takes_the_greedy_fallback() {
        for fallback in [SyncFallback::Random, SyncFallback::Greedy] {
            let cfg = HacConfig { levels: 3, sync: true, sync_fallback: fallback, ..HacConfig::default() };
            let spec = coord_spec(&cfg, &task(), true);
            let greedy: Vec<bool> = spec.levels.iter().map(|l| l.explore.greedy_fallback).collect();
            let want = fallback == SyncFallback::Greedy;
            assert_eq!(greedy, vec![false, want, want], "{fallback:?}");
            assert!(spec.levels.iter().all(|l| l.explore.revision == 3 && l.explore.gamma == 0.8));
        }
    }

    #[test]
    fn the_memory_estimate_covers_what_an_agent_allocates_and_saturates_without_allocating() {
        for explorer in [ExplorerKind::Gaussian, ExplorerKind::Surprise] {
            let cfg =
                HacConfig { levels: 2, horizon: 5, batch_size: 16, min_buffer: 8, explorer, ..HacConfig::default() };
            let a = Agent::new(&cfg, &task(), 3);
            let stored: usize = a
                .levels
                .iter()
                .map(|l| {
                    let held = l.surprise.as_ref().map_or(0, |s| s.held_out.storage_bytes());
                    l.buffer.storage_bytes() + held + 4 * params_of(l)
                })
                .sum();
            let est = memory_bytes(&cfg, &task()).total() as usize;
            assert!(est >= stored && est < 4 * stored, "{explorer:?}: estimate {est}, buffers and weights {stored}");
        }
        // Sizes no machine holds: the estimate saturates (and nothing is allocated to compute it).
        let huge = HacConfig { hidden: vec![1 << 40; 3], episodes_to_store: usize::MAX, ..HacConfig::default() };
        assert_eq!(memory_bytes(&huge, &task()).total(), u64::MAX);
    }

    fn params_of(l: &Level) -> usize {
        l.nets.weights().len()
            + l.surprise.as_ref().map_or(0, |s| s.nets.lewis_weights().len())
            + l.shaped
                .as_ref()
                .map_or(0, |x| x.lewis_weights().len() + x.clark_weights().iter().map(|c| c.len()).sum::<usize>())
    }

    #[test]
    fn background_learning_equals_learning_in_place_and_the_lagged_actor_acts_as_before() {
        for explorer in [ExplorerKind::Gaussian, ExplorerKind::Surprise] {
            let (mut a, mut b) = (agent(explorer), agent(explorer));
            for j in 0..40 {
                fill(&mut a, j);
                fill(&mut b, j);
            }
            let x: Vec<f32> = (0..6 * 4).map(|k| (k as f32 * 0.3).cos()).collect();
            let (mut before, mut lagged_out, mut after) = (Vec::new(), Vec::new(), Vec::new());
            b.act(0, &x, 4, &mut before);
            let mut lagged = b.lagged();
            a.learn(5, false).unwrap();
            let job = b.start_learning(5, true);
            assert!(b.levels.is_empty(), "the levels went with the job");
            // Meanwhile: act with the copy, and queue transitions.
            lagged.act(0, &x, 4, &mut lagged_out);
            assert_eq!(lagged_out, before, "{explorer:?}: the copy acts as the actor did");
            for j in 40..50 {
                fill(&mut lagged, j);
                fill(&mut a, j);
            }
            // Transitions, and executed rows where a revision-3 surprise explorer takes them.
            let rows = if explorer == ExplorerKind::Surprise { 20 } else { 0 };
            assert_eq!(lagged.staged(), 20 + rows);
            b.finish_learning(job).unwrap();
            lagged.flush_into(&mut b);
            assert_eq!(lagged.staged(), 0);
            let (pa, pb) = (params(&a), params(&b));
            assert!(
                pa == pb,
                "{explorer:?}: the same updates ({} of {} weights differ)",
                pa.iter().zip(&pb).filter(|(x, y)| x != y).count(),
                pa.len()
            );
            for (la, lb) in a.levels.iter().zip(&b.levels) {
                assert_eq!(la.buffer.len(), lb.buffer.len());
                for k in 0..la.buffer.len() {
                    assert_eq!(la.buffer.get(k), lb.buffer.get(k), "{explorer:?}: transition {k}");
                }
                assert_eq!(la.surprise.as_ref().map(|s| s.stored), lb.surprise.as_ref().map(|s| s.stored));
                let rows =
                    |l: &Level| l.shaped.as_ref().map(|x| (x.train_rows().to_bytes(), x.held_out_rows().to_bytes()));
                assert_eq!(rows(la), rows(lb), "{explorer:?}: executed rows");
            }
            b.act(0, &x, 4, &mut after);
            assert_ne!(after, before, "{explorer:?}: learning changed the actor");
        }
    }

    #[test]
    fn the_actor_probe_reads_the_buffer_and_flags_an_actor_stuck_at_its_bounds() {
        use crate::dense::DenseNet;
        use crate::health::{Probe, is_dead};
        let mut a = agent(ExplorerKind::Gaussian);
        let mut rng = make_rng(5, hacesak_env::streams::INSPECT, 0);
        assert_eq!(Probe::of(&a.levels[0], &mut rng), None, "an empty buffer has nothing to probe");
        for j in 0..40 {
            fill(&mut a, j);
        }
        let probe = |a: &Agent| Probe::of(&a.levels[0], &mut make_rng(5, hacesak_env::streams::INSPECT, 0)).unwrap();
        let p = probe(&a);
        let spec = a.levels[0].nets.spec().clone();
        assert_eq!(p.inputs.len(), Probe::ROWS * (spec.state + spec.goal));
        assert_eq!(p.actions.len(), Probe::ROWS * spec.action);
        assert_eq!(probe(&a), p, "the same stream probes the same rows");
        // Freshly initialised: small outputs in the middle of the range, which move with the goal.
        let (sat, sens) = p.health(&a.levels[0]);
        assert!(sat < 0.5 && sens > 0.0 && !is_dead(sat, sens), "{sat} {sens}");
        // Every weight and bias 1: the hidden units are at least 1 and the outputs at tanh(large) = 1, the upper
        // bound, for every goal.
        let mut stuck = DenseNet::new(spec.state + spec.goal, &spec.hidden, spec.action, &mut rng);
        stuck.set_params(vec![1.0; stuck.params().len()]).unwrap();
        let mut parts = a.levels[0].nets.to_bytes().unwrap();
        parts[0] = stuck.to_bytes();
        a.levels[0].nets.load_bytes(&parts).unwrap();
        let (sat, sens) = probe(&a).health(&a.levels[0]);
        assert!(sat == 1.0 && sens < 1e-6 && is_dead(sat, sens), "{sat} {sens}");
    }
}
