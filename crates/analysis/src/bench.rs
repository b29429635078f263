//! Throughput benchmarks behind `hacesak bench`: training actions per second with its breakdown, the cost of
//! a batched policy call, replay memory per transition, the traffic simulators alone and the explorers' costs.
//! [`run`] measures a [`Plan`] section by section; the command line only displays the [`Section`]s.

use std::time::Instant;

use serde::Serialize;
use toml::Value;

use hacesak_runner::config::{MAX_ENVS, Overrides, RunConfig, invalid};
use hacesak_runner::run::{RunError, Trainer};

/// What to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Tasks (`ring` and `highway` measure their simulators alone; `point-four-rooms` adds the explorers).
    pub tasks: Vec<String>,
    /// Environment counts of the training measurements.
    pub ns: Vec<usize>,
    /// Training episodes per measurement (default 20).
    pub episodes: Option<usize>,
    /// Threads of the batched simulations.
    pub threads: usize,
}

/// The ring's simulation alone (22 vehicles, all-human, noise on), ring-steps per second.
#[derive(Debug, Clone, Serialize)]
pub struct RingSimulation {
    /// One ring on one core.
    pub native_1: f64,
    /// 1 024 rings on one core.
    pub native_1024_1core: f64,
    /// 1 024 rings on `threads` threads.
    pub native_1024: f64,
    /// The threads of the multi-threaded measurement (`--threads`, at least 1).
    pub threads: usize,
    /// SUMO + TraCI, one ring (`None`: SUMO or python3 missing).
    pub sumo_traci: Option<f64>,
}

/// The highway's simulation alone (all-human, noise on), highway-steps per second.
#[derive(Debug, Clone, Serialize)]
pub struct HighwaySimulation {
    /// One road on one core.
    pub native_1: f64,
    /// Vehicles on the road (mean over the measurement).
    pub vehicles: f64,
    /// 64 roads on one core.
    pub native_64_1core: f64,
    /// 64 roads on `threads` threads.
    pub native_64: f64,
    /// The threads of the multi-threaded measurement (`--threads`, at least 1).
    pub threads: usize,
}

/// Physics alone against training, for one environment count of a MuJoCo task.
#[derive(Debug, Clone, Serialize)]
pub struct PhysicsBatch {
    /// The number of environments stepped together (`train.envs`).
    pub n: usize,
    /// The threads they stepped on (`train.threads`).
    pub threads: usize,
    /// Random actions stepped per second, no learning or policy ([`physics_batch`]).
    pub physics_actions_per_s: f64,
    /// Training's actions per second over physics alone.
    pub training_over_physics: f64,
}

/// Replay storage of one level.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ReplayMemory {
    /// Transitions it holds.
    pub capacity: usize,
    /// Bytes stored per transition.
    pub bytes_per_transition: usize,
    /// Bytes of the raw `f32` payload per transition.
    pub raw_bytes: usize,
}

/// One task's training measurements.
#[derive(Debug, Clone, Serialize)]
pub struct TaskBench {
    /// The task's name (e.g. `ur5-reacher`).
    pub task: String,
    /// The configuration measured: levels, `H`, batch size, updates per episode, hidden widths.
    pub levels: usize,
    /// `H`, the per-level horizon (`hac.horizon`).
    pub horizon: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Updates per level per episode.
    pub updates_per_episode: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// MuJoCo tasks: raw `mj_step` against the environment's step, one core.
    pub physics: Option<hacesak_envs::PhysicsBench>,
    /// Training throughput per environment count.
    pub training: Vec<TrainBench>,
    /// MuJoCo tasks: physics alone per environment count.
    pub physics_batch: Vec<PhysicsBatch>,
    /// Level 0's batched policy call.
    pub policy: PolicyBench,
    /// Replay storage per level.
    pub replay: Vec<ReplayMemory>,
}

/// The synchronized variants' training on point-four-rooms (one environment) and Lewis's cost.
#[derive(Debug, Clone, Serialize)]
pub struct ExplorerBench {
    /// `(variant, throughput)` for hac-e-snn, hac-e-son and hac-e-sak.
    pub variants: Vec<(String, TrainBench)>,
    /// Lewis against the actor, 1 and 64 rows.
    pub lewis: Vec<LewisBench>,
    /// The Lewis/Clark minibatch of [`LewisBench::step_us`].
    pub surprise_batch: usize,
}

/// One section of the results, in the order measured.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Section {
    /// `ring` in the plan.
    RingSimulation(RingSimulation),
    /// `highway` in the plan.
    HighwaySimulation(HighwaySimulation),
    /// Each other task.
    Task(TaskBench),
    /// `point-four-rooms` in the plan.
    Explorers(ExplorerBench),
}

/// `o` with `env` (and `variant`) set and any environment count dropped.
fn with_task(o: &Overrides, env: &str, variant: Option<&str>) -> Overrides {
    let mut o = o.clone();
    o.flags.retain(|(k, _)| k != "env" && k != "train.envs" && (variant.is_none() || k != "variant"));
    o.flags.push(("env".into(), Value::String(env.into())));
    if let Some(v) = variant {
        o.flags.push(("variant".into(), Value::String(v.into())));
    }
    o
}

/// Measures `plan` on the configuration `o` resolves to (per task), handing each section to `on` as soon as
/// it is measured; returns them all.
pub fn run(o: &Overrides, plan: &Plan, on: &mut dyn FnMut(&Section)) -> Result<Vec<Section>, RunError> {
    if plan.ns.contains(&0) {
        return Err(invalid("--n", "the number of environments must be at least 1").into());
    }
    if let Some(n) = plan.ns.iter().find(|&&n| n > MAX_ENVS) {
        return Err(invalid("--n", format!("{n} is more than the limit of {MAX_ENVS} environments")).into());
    }
    let threads = plan.threads.max(1);
    let episodes = plan.episodes.unwrap_or(20);
    let mut out = Vec::new();
    let mut emit = |s: Section, out: &mut Vec<Section>| {
        on(&s);
        out.push(s);
    };
    let road = |e: hacesak_traffic::InvalidValue| RunError::from(hacesak_env::EnvError::from(e));
    if plan.tasks.iter().any(|t| t == "ring") {
        use hacesak_traffic::ring::bench_steps_per_s;
        let s = RingSimulation {
            native_1: bench_steps_per_s(1, 1, 2000).map_err(road)?,
            native_1024_1core: bench_steps_per_s(1024, 1, 200).map_err(road)?,
            native_1024: bench_steps_per_s(1024, threads, 200).map_err(road)?,
            threads,
            sumo_traci: sumo_ring_steps_per_s(1000),
        };
        emit(Section::RingSimulation(s), &mut out);
    }
    if plan.tasks.iter().any(|t| t == "highway") {
        use hacesak_traffic::highway::bench_steps_per_s;
        let (native_1, vehicles) = bench_steps_per_s(1, 1, 2000).map_err(road)?;
        let (native_64_1core, _) = bench_steps_per_s(64, 1, 200).map_err(road)?;
        let (native_64, _) = bench_steps_per_s(64, threads, 200).map_err(road)?;
        let s = HighwaySimulation { native_1, vehicles, native_64_1core, native_64, threads };
        emit(Section::HighwaySimulation(s), &mut out);
    }
    for task in plan.tasks.iter().filter(|t| *t != "ring" && *t != "highway") {
        let s = task_bench(o, task, &plan.ns, episodes)?;
        emit(Section::Task(s), &mut out);
    }
    if plan.tasks.iter().any(|t| t == "point-four-rooms") {
        let s = explorer_bench(o, episodes)?;
        emit(Section::Explorers(s), &mut out);
    }
    Ok(out)
}

/// Task `task`'s section: its physics alone (MuJoCo), training throughput at each of `ns` environments
/// (at least `episodes` episodes, and one per environment), the policy's cost and the replay's memory.
fn task_bench(o: &Overrides, task: &str, ns: &[usize], episodes: usize) -> Result<TaskBench, RunError> {
    let mut base = RunConfig::resolve(&with_task(o, task, None))?;
    let mujoco = hacesak_envs::is_mujoco(task);
    let mut physics = None;
    if mujoco {
        // Warm-up episodes would leave a short benchmark without updates.
        base.hac.pretrain_episodes = 0;
        let model = base.env.model.as_deref().map(std::path::Path::new);
        physics = hacesak_envs::physics_bench(task, model, 2000, 3)?;
    }
    let (mut training, mut physics_batch) = (Vec::new(), Vec::new());
    for &n in ns {
        let mut cfg = base.clone();
        cfg.train.envs = n;
        let r = train_throughput(&cfg, episodes.max(n))?;
        if mujoco {
            let phys = self::physics_batch(&cfg, 2000usize.div_ceil(n).max(50))?;
            physics_batch.push(PhysicsBatch {
                n,
                threads: cfg.train.threads,
                physics_actions_per_s: phys,
                training_over_physics: r.actions_per_s / phys,
            });
        }
        training.push(r);
    }
    Ok(TaskBench {
        task: task.to_string(),
        levels: base.levels,
        horizon: base.hac.horizon,
        batch_size: base.hac.batch_size,
        updates_per_episode: base.hac.updates_per_episode,
        hidden: base.hac.hidden.clone(),
        physics,
        training,
        physics_batch,
        policy: policy_cost(&base, 200)?,
        replay: replay_memory(&base)?,
    })
}

/// The `point-four-rooms` section: the synchronized variants' training throughput over `episodes` episodes,
/// and Lewis's cost against the actor.
fn explorer_bench(o: &Overrides, episodes: usize) -> Result<ExplorerBench, RunError> {
    let mut variants = Vec::new();
    for v in ["hac-e-snn", "hac-e-son", "hac-e-sak"] {
        let cfg = RunConfig::resolve(&with_task(o, "point-four-rooms", Some(v)))?;
        variants.push((v.to_string(), train_throughput(&cfg, episodes)?));
    }
    let cfg = RunConfig::resolve(&with_task(o, "point-four-rooms", Some("hac-e-sak")))?;
    let lewis = [1, 64].into_iter().map(|n| lewis_cost(&cfg, n, 2000)).collect::<Result<Vec<_>, _>>()?;
    Ok(ExplorerBench { variants, lewis, surprise_batch: cfg.hac.surprise.batch_size })
}

/// Primitive actions per second of `cfg.train.envs` instances of the task stepped with random actions in a
/// [`hacesak_env::BatchEnv`] on `cfg.train.threads` threads, for `steps` batch steps: physics alone, no learning or policy.
pub fn physics_batch(cfg: &RunConfig, steps: usize) -> Result<f64, RunError> {
    use rand::RngExt;
    let task = cfg.env.make()?;
    let spec = task.spec().clone();
    let n = cfg.train.envs;
    let mut b = hacesak_env::BatchEnv::new(task, n, cfg.seed, 0, cfg.train.threads)?;
    for i in 0..n {
        b.reset(i, true);
    }
    let mut rng = hacesak_env::make_rng(cfg.seed, hacesak_env::streams::BENCH, 0);
    let actions: Vec<f32> = (0..steps * n * spec.action_dim)
        .map(|k| {
            let j = k % spec.action_dim;
            rng.random_range(spec.action_low[j]..=spec.action_high[j])
        })
        .collect();
    let start = Instant::now();
    for a in actions.chunks(n * spec.action_dim) {
        b.step(a);
    }
    Ok((steps * n) as f64 / start.elapsed().as_secs_f64().max(1e-12))
}

/// One training measurement.
#[derive(Debug, Clone, Serialize)]
pub struct TrainBench {
    /// The task's name.
    pub env: String,
    /// Environments advanced together.
    pub envs: usize,
    /// Training episodes run.
    pub episodes: usize,
    /// Primitive steps taken.
    pub steps: u64,
    /// Primitive actions per second, learning included.
    pub actions_per_s: f64,
    /// Share of time stepping environments.
    pub env_share: f64,
    /// Share of time in batched policy inference.
    pub policy_share: f64,
    /// Share of time in level updates.
    pub update_share: f64,
    /// Share of time in everything else (the coordinator's bookkeeping).
    pub bookkeeping_share: f64,
    /// Bookkeeping as a share of the time per step excluding updates.
    pub bookkeeping_share_of_step: f64,
    /// Microseconds per primitive step: environment, policy, bookkeeping, updates (amortised).
    pub us_per_step: [f64; 4],
    /// Microseconds per level update (actor-critic, plus Lewis/Clark steps for surprise explorers).
    pub us_per_update: f64,
}

/// Trains `episodes` episodes (no evaluation, nothing written) with `cfg` and times each phase.
pub fn train_throughput(cfg: &RunConfig, episodes: usize) -> Result<TrainBench, RunError> {
    let mut c = cfg.clone();
    c.train.episodes = episodes.max(1);
    let mut t = Trainer::detached(c.clone())?;
    let start = Instant::now();
    t.run(false, &mut |_| {})?;
    let total = start.elapsed().as_secs_f64().max(1e-9);
    let tm = t.coordinator().timing;
    let updates: usize = t.agent_mut().levels.iter().map(|l| l.stats.updates).sum();
    let learn = t.learn_s;
    let book = (total - tm.env - tm.policy - learn).max(0.0);
    Ok(TrainBench {
        env: c.env.name.clone(),
        envs: c.train.envs,
        episodes: t.train_episodes(),
        steps: t.env_steps(),
        actions_per_s: t.env_steps() as f64 / total,
        env_share: tm.env / total,
        policy_share: tm.policy / total,
        update_share: learn / total,
        bookkeeping_share: book / total,
        bookkeeping_share_of_step: book / (total - learn).max(1e-9),
        us_per_step: {
            let per = 1e6 / (t.env_steps().max(1) as f64);
            [tm.env * per, tm.policy * per, book * per, learn * per]
        },
        us_per_update: 1e6 * learn / updates.max(1) as f64,
    })
}

/// Cost of level 0's policy: one call on a batch of 64 rows against 8 calls on one row (µs each, medians
/// of `reps`).
#[derive(Debug, Clone, Serialize)]
pub struct PolicyBench {
    /// One batched call for 64 environments, µs.
    pub batched_64_us: f64,
    /// One call for one environment, µs.
    pub single_us: f64,
    /// `batched_64 / (8 × single)`: below 1 means one batched call for 64 is cheaper than 8 single calls.
    pub ratio_64_vs_8_singles: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Measures [`PolicyBench`] on the networks `cfg` builds.
pub fn policy_cost(cfg: &RunConfig, reps: usize) -> Result<PolicyBench, RunError> {
    let mut t = Trainer::detached(cfg.clone())?;
    let agent = t.agent_mut();
    let nets = &agent.levels[0].nets;
    let w = nets.spec().state + nets.spec().goal;
    let input: Vec<f32> = (0..64 * w).map(|i| ((i % 7) as f32) * 0.1).collect();
    let mut out = Vec::new();
    let time = |n: usize, out: &mut Vec<f32>| {
        let t0 = Instant::now();
        nets.act(&input[..n * w], n, out);
        t0.elapsed().as_secs_f64() * 1e6
    };
    for _ in 0..20 {
        time(64, &mut out);
        time(1, &mut out);
    }
    let b = median((0..reps).map(|_| time(64, &mut out)).collect());
    let s = median((0..reps).map(|_| time(1, &mut out)).collect());
    Ok(PolicyBench { batched_64_us: b, single_us: s, ratio_64_vs_8_singles: b / (8.0 * s) })
}

/// A Lewis call against an actor call of the same batch (level 0 of a surprise variant).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct LewisBench {
    /// Rows per call.
    pub n: usize,
    /// One actor call, µs (median).
    pub actor_us: f64,
    /// One Lewis call, µs (median).
    pub lewis_us: f64,
    /// `lewis_us / actor_us`.
    pub time_ratio: f64,
    /// Lewis's multiply-adds over the actor's (their inputs differ: `[s, a]` against `[s, g]`).
    pub macs_ratio: f64,
    /// One Lewis/Clark training step on a minibatch of `hac.surprise.batch_size`, µs (median).
    pub step_us: f64,
    /// Revision 3: recording one executed row (its realised surprise through the ensemble, the routing, the
    /// running statistics), µs (median); NaN under revision 2.
    pub record_us: f64,
}

/// Measures [`LewisBench`] on level 0 of the networks `cfg` builds (a surprise variant) for `n` rows.
pub fn lewis_cost(cfg: &RunConfig, n: usize, reps: usize) -> Result<LewisBench, RunError> {
    let mut t = Trainer::detached(cfg.clone())?;
    let level = &mut t.agent_mut().levels[0];
    if level.shaped.is_some() {
        return shaped_cost(level, cfg, n, reps);
    }
    let Some(sp) = level.surprise.as_mut() else {
        return Err(RunError::Folder(format!("variant `{}` has no surprise explorer", cfg.variant)));
    };
    let (ns, ss) = (level.nets.spec().clone(), sp.nets.spec().clone());
    let (wa, wl) = (ns.state + ns.goal, ss.state + ss.action);
    let lewis = &sp.nets;
    let (actor_us, lewis_us) = actor_and_lewis_us(&level.nets, &|x, m, o| lewis.propose(x, m, o), (wa, wl), n, reps);
    // A minibatch of the explorer's size, of made-up transitions (the step's cost does not depend on them).
    let bs = cfg.hac.surprise.batch_size.max(1);
    let mut rng = hacesak_env::make_rng(cfg.seed, hacesak_env::streams::BENCH, 1);
    let mut b = hacesak_hac::replay::Batch { len: bs, ..Default::default() };
    use rand::RngExt;
    for _ in 0..bs {
        b.s.extend((0..ss.state).map(|_| rng.random_range(-1.0..1.0f32)));
        b.s2.extend((0..ss.state).map(|_| rng.random_range(-1.0..1.0f32)));
        b.a.extend(ss.low.iter().zip(&ss.high).map(|(l, h)| rng.random_range(*l..*h)));
    }
    let nets = &mut sp.nets;
    let mut steps = Vec::new();
    for k in 0..(reps / 4).max(10) {
        let t0 = Instant::now();
        nets.train_step(&b)?;
        if k >= 3 {
            steps.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(LewisBench {
        n,
        actor_us,
        lewis_us,
        time_ratio: lewis_us / actor_us,
        macs_ratio: macs(wl, &ss.hidden, ss.action) / macs(wa, &ns.hidden, ns.action),
        step_us: median(steps),
        record_us: f64::NAN,
    })
}

/// Median µs of one actor call and one Lewis call (`propose`) on `n` made-up rows of widths `(actor, Lewis)`,
/// after 20 warm-up calls each.
fn actor_and_lewis_us(
    nets: &hacesak_hac::nets::Ddpg,
    propose: hacesak_hac::shaped::Greedy<'_>,
    (wa, wl): (usize, usize),
    n: usize,
    reps: usize,
) -> (f64, f64) {
    let xa: Vec<f32> = (0..n * wa).map(|i| ((i % 7) as f32) * 0.1).collect();
    let xl: Vec<f32> = (0..n * wl).map(|i| ((i % 5) as f32) * 0.1).collect();
    let mut out = Vec::new();
    let mut time = |f: &mut dyn FnMut(&mut Vec<f32>)| {
        let t0 = Instant::now();
        f(&mut out);
        t0.elapsed().as_secs_f64() * 1e6
    };
    for _ in 0..20 {
        time(&mut |o| nets.act(&xa, n, o));
        time(&mut |o| propose(&xl, n, o));
    }
    let actor_us = median((0..reps).map(|_| time(&mut |o| nets.act(&xa, n, o))).collect());
    let lewis_us = median((0..reps).map(|_| time(&mut |o| propose(&xl, n, o))).collect());
    (actor_us, lewis_us)
}

/// Multiply-adds of one row through a network of these widths.
fn macs(input: usize, hidden: &[usize], out: usize) -> f64 {
    let mut sizes = vec![input];
    sizes.extend_from_slice(hidden);
    sizes.push(out);
    sizes.windows(2).map(|w| w[0] * w[1]).sum::<usize>() as f64
}

/// [`LewisBench`] of revision 3's explorer on `level`: Lewis's proposals, recording an executed row, and one
/// training step (the `K` Clarks' steps and Lewis's, with the level's actor for the greedy actions) on made-up
/// rows (the costs do not depend on them).
fn shaped_cost(level: &mut hacesak_hac::Level, cfg: &RunConfig, n: usize, reps: usize) -> Result<LewisBench, RunError> {
    use hacesak_hac::explore::Chooser;
    use hacesak_hac::levels::ExecutedRow;
    use rand::RngExt;
    let ns = level.nets.spec().clone();
    let Some(x) = level.shaped.as_mut() else {
        return Err(RunError::Folder(format!("variant `{}` has no surprise explorer", cfg.variant)));
    };
    let xs = x.spec().clone();
    let (sd, ad, gd) = (xs.state, xs.action, xs.goal);
    let mut rng = hacesak_env::make_rng(cfg.seed, hacesak_env::streams::BENCH, 1);
    let mut row = || {
        let s: Vec<f32> = (0..sd).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        let s2: Vec<f32> = (0..sd).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        let a: Vec<f32> = xs.low.iter().zip(&xs.high).map(|(l, h)| rng.random_range(*l..*h)).collect();
        let g: Vec<f32> = (0..gd).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        (s, a, s2, g)
    };
    let rows: Vec<_> = (0..xs.batch_size.max(1) * 4).map(|_| row()).collect();
    let mut records = Vec::new();
    for (k, (s, a, s2, g)) in rows.iter().enumerate() {
        let t0 = Instant::now();
        x.record(&ExecutedRow { s, a, s2, g, chooser: Chooser::Explorer, truncated: false });
        if k >= 10 {
            records.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    let (wa, wl) = (ns.state + ns.goal, sd + ad);
    let nets = &level.nets;
    let (actor_us, lewis_us) = actor_and_lewis_us(nets, &|i, m, o| x.propose(i, m, o), (wa, wl), n, reps);
    let mut steps = Vec::new();
    for k in 0..(reps / 4).max(10) {
        let t0 = Instant::now();
        x.train_step(&|i, m, o| nets.act(i, m, o))?;
        if k >= 3 {
            steps.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(LewisBench {
        n,
        actor_us,
        lewis_us,
        time_ratio: lewis_us / actor_us,
        macs_ratio: macs(wl, &xs.hidden, 2 * ad) / macs(wa, &ns.hidden, ns.action),
        step_us: median(steps),
        record_us: median(records),
    })
}

/// Replay storage per level.
pub fn replay_memory(cfg: &RunConfig) -> Result<Vec<ReplayMemory>, RunError> {
    let mut t = Trainer::detached(cfg.clone())?;
    Ok(t.agent_mut()
        .levels
        .iter()
        .map(|l| {
            let d = l.buffer.dims();
            let raw = (2 * d.state + d.action + d.goal + 2) * 4;
            let capacity = l.buffer.capacity();
            ReplayMemory { capacity, bytes_per_transition: l.buffer.storage_bytes() / capacity, raw_bytes: raw }
        })
        .collect())
}

/// SUMO + TraCI ring-steps per second for the default ring (22 vehicles, each driven through `slowDown` as
/// Flow does), by the same script the SUMO tests use; `None` when SUMO (`sumo` on the PATH) or python3 is
/// missing. Only the stepping loop is timed (SUMO's start-up excluded).
pub fn sumo_ring_steps_per_s(steps: usize) -> Option<f64> {
    const SCRIPT: &str = include_str!("../../traffic/tests/sumo_ring.py");
    let have =
        |c: &str| std::process::Command::new(c).arg("--version").output().map(|o| o.status.success()).unwrap_or(false);
    if !have("sumo") || !have("python3") {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("hacesak-bench-sumo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).ok()?;
    let script = dir.join("sumo_ring.py");
    std::fs::write(&script, SCRIPT).ok()?;
    let home = std::env::var("SUMO_HOME").unwrap_or_else(|_| "/usr/share/sumo".into());
    let out = std::process::Command::new("python3")
        .env("SUMO_HOME", home)
        .arg(&script)
        .arg(&dir)
        .args(["230", "22", "0.2", &steps.to_string(), "0.2", "0"])
        .output()
        .ok()?;
    let meta = std::fs::read_to_string(dir.join("meta.txt")).ok();
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() {
        return None;
    }
    let elapsed: f64 = meta?.lines().last()?.trim().parse().ok()?;
    Some(steps as f64 / elapsed.max(1e-12))
}
