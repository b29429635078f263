//! The learning side of a hierarchy: per level, a DDPG actor-critic and a replay buffer; and the glue that
//! turns a [`HacConfig`] and a task's spaces into the coordinator's constants.

use hacesak_env::{Rng, TaskSpec, make_rng};

use crate::config::HacConfig;
use crate::coordinator::{CoordSpec, LevelSpec, Levels, Transition};
use crate::explore::{ActionSpace, ExploreParams, ExplorerKind};
use crate::nets::{Ddpg, NetError, NetSpec, UpdateStats};
use crate::replay::{Batch, Dims, ReplayBuffer, hac_capacity};
use crate::surprise::{Surprise, SurpriseSpec};

/// Random stream of network initialisation.
pub const STREAM_INIT: u64 = 21;
/// Random stream of minibatch sampling.
pub const STREAM_SAMPLE: u64 = 22;

/// Per-level horizon: `H` when `k > 1`, else the task's step budget [HAC §1.3].
pub fn level_horizon(cfg: &HacConfig, task: &TaskSpec) -> usize {
    if cfg.levels > 1 { cfg.horizon } else { task.max_actions }
}

/// The coordinator constants of a hierarchy for `task`.
pub fn coord_spec(cfg: &HacConfig, task: &TaskSpec, train: bool) -> CoordSpec {
    let k = cfg.levels;
    let h = level_horizon(cfg, task);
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
            };
            LevelSpec { horizon: h, space, goal_dim, thresholds, explore }
        })
        .collect();
    CoordSpec { levels, her_goals: cfg.her_goals, train }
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
    /// The adversarial-surprise explorer, for levels that use one.
    pub surprise: Option<SurpriseLevel>,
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

impl SurpriseLevel {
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
    pools: Vec<rayon::ThreadPool>,
}

impl Agent {
    /// Builds the hierarchy for `task` with weights drawn from `seed`.
    pub fn new(cfg: &HacConfig, task: &TaskSpec, seed: u64) -> Self {
        let spec = coord_spec(cfg, task, true);
        let k = cfg.levels;
        let levels = spec
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let dims = Dims { state: task.state_dim, action: l.space.dim(), goal: l.goal_dim };
                let cap = hac_capacity(i, k, l.horizon, cfg.her_goals, cfg.episodes_to_store);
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
                };
                let mut init = make_rng(seed, STREAM_INIT, i as u64);
                let nets = Ddpg::new(net, &mut init);
                let surprise = (cfg.explorer == ExplorerKind::Surprise).then(|| {
                    let sc = &cfg.surprise;
                    let spec = SurpriseSpec {
                        state: task.state_dim,
                        action: l.space.dim(),
                        low: l.space.low.clone(),
                        high: l.space.high.clone(),
                        scale: l.space.noise_std.clone(),
                        hidden: sc.hidden.clone(),
                        lr: sc.lr,
                        clark_on: sc.clark_on,
                    };
                    SurpriseLevel {
                        nets: Surprise::new(spec, &mut init),
                        held_out: ReplayBuffer::new(dims, (cap / sc.held_out_every).clamp(64, 100_000)),
                        every: sc.held_out_every as u64,
                        stored: 0,
                        batch_size: sc.batch_size,
                        steps_per_update: sc.steps_per_update,
                        batch: Batch::default(),
                    }
                });
                Level {
                    nets,
                    buffer: ReplayBuffer::new(dims, cap),
                    rng: make_rng(seed, STREAM_SAMPLE, i as u64),
                    batch: Batch::default(),
                    stats: UpdateStats::default(),
                    surprise,
                }
            })
            .collect();
        // One single-threaded pool per level: each network's math stays on one thread (see docs/stack.md), and
        // levels can update in parallel.
        let pools =
            (0..k).map(|_| rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a 1-thread pool")).collect();
        Self { levels, cfg: cfg.clone(), pools }
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &HacConfig {
        &self.cfg
    }

    /// Runs `n` updates on every level, the levels in parallel when `parallel` (results are identical either
    /// way: each level has its own sampling stream).
    pub fn learn(&mut self, n: usize, parallel: bool) -> Result<(), NetError> {
        let (bs, mb) = (self.cfg.batch_size, self.cfg.min_buffer);
        if parallel && self.levels.len() > 1 {
            let results: Vec<Result<(), NetError>> = std::thread::scope(|scope| {
                let handles: Vec<_> = self
                    .levels
                    .iter_mut()
                    .zip(&self.pools)
                    .map(|(l, p)| scope.spawn(move || p.install(|| l.learn(n, bs, mb))))
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap_or(Err(NetError::NonFinite("panicked")))).collect()
            });
            results.into_iter().collect()
        } else {
            for (l, p) in self.levels.iter_mut().zip(&self.pools) {
                p.install(|| l.learn(n, bs, mb))?;
            }
            Ok(())
        }
    }
}

impl Levels for Agent {
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let l = &self.levels[level];
        // Below this many rows no burn-flex kernel splits across threads, so the call stays on this thread
        // without a hand-off to the level's one-thread pool.
        if n <= 1024 {
            l.nets.act(inputs, n, out);
        } else {
            self.pools[level].install(|| l.nets.act(inputs, n, out));
        }
    }

    fn store(&mut self, level: usize, t: Transition<'_>) {
        let l = &mut self.levels[level];
        if let Some(sp) = &mut l.surprise {
            sp.stored += 1;
            if sp.stored % sp.every == 0 {
                sp.held_out.push(t.s, t.a, t.r, t.s2, t.g, t.terminal);
                return;
            }
        }
        l.buffer.push(t.s, t.a, t.r, t.s2, t.g, t.terminal);
    }

    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        match &self.levels[level].surprise {
            Some(sp) => sp.nets.propose(inputs, n, out),
            None => {
                out.clear();
                out.resize(n * self.levels[level].nets.spec().action, 0.0);
            }
        }
    }
}
