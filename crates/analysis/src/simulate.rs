//! `hacesak simulate`: one ring or highway episode driven by a hand-designed AV controller or by a trained
//! policy, written as a trajectory CSV and a time-space diagram.
//!
//! The episode is the one the first greedy evaluation of a run with the same seed sees (same road, start and
//! noise): the warm-up runs first and is not recorded; then `steps` steps (the task's horizon by default).
//! `trajectory.csv` has one row per vehicle and step: `t` (s since the end of the warm-up), `vehicle` (its
//! index on the ring; on the highway its number in order of entry), `position` (m along the ring, in `[0, L)`;
//! on the highway from its start, the ghost edge beyond `length`), `speed` (m/s), `accel` (m/s², applied in
//! that step), `is_av`. `time-space.png`: time (s) left to right, position (m) bottom to top, each vehicle a
//! dot coloured by speed (red stopped, yellow about half the top speed drawn, green fast, with a colour bar in
//! m/s); AVs in black; the title names the road, its length, who drove and the seed. Stop-and-go waves are the
//! red bands running backwards (down and to the right). (Without a system font, DejaVu or Liberation Sans, the
//! same picture is drawn without axes, bar or title.)
//!
//! The summary's speeds are those the task judges: all vehicles on the ring, the control range on the highway.

use std::path::{Path, PathBuf};

use serde::Serialize;

use hacesak_env::{BatchEnv, Env, make_rng};
use hacesak_hac::coord_spec;
use hacesak_hac::coordinator::IterHac;
use hacesak_traffic::control::{ControlState, Controller, Rule, Speed};
use hacesak_traffic::highway_task::{HighwayEnv, HighwayTask, HighwayTaskParams};
use hacesak_traffic::ring::gap;
use hacesak_traffic::task::{RingEnv, RingTask, RingTaskParams, mean_std};

use crate::episode_plot::Canvas;
use hacesak_runner::files::{FileError, write_atomic};
use hacesak_runner::run::{RunError, STREAM_AGENT_EVAL, STREAM_ENV_EVAL, Trainer};

/// Who drives the AV.
#[derive(Debug, Clone)]
pub enum Driver {
    /// A hand-designed controller.
    Controller(Controller),
    /// The greedy policy of a trained run.
    Policy(PathBuf),
}

/// What a simulated episode measured.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    /// Who drove the AV.
    pub driver: String,
    /// The ring's circumference, or the highway's length with its ghost edge (m).
    pub length: f64,
    /// The end goal's mean speed (m/s): the ring's equilibrium speed `v_eq(L)`, the highway's target speed.
    pub goal_speed: f64,
    /// Steps recorded.
    pub steps: usize,
    /// Mean speed over the episode (m/s): all vehicles on the ring, the control range on the highway.
    pub mean_speed: f64,
    /// Mean speed over the final 100 steps (m/s).
    pub mean_speed_last_100: f64,
    /// Mean over steps of the standard deviation of the speeds (m/s).
    pub speed_spread: f64,
    /// The same over the final 100 steps (m/s).
    pub speed_spread_last_100: f64,
    /// The task's own success (ring: mean speed of the final 100 steps ≥ 0.9 v_eq; highway: see
    /// [`hacesak_traffic::highway_task`]).
    pub success: bool,
    /// The road's reward summed (h-baselines' scale).
    pub task_return: f64,
    /// Whether a collision ended the episode.
    pub collision: bool,
}

/// One recorded step: each vehicle's position along the road, its speed and whether it is an AV.
struct Frame {
    x: Vec<f64>,
    v: Vec<f64>,
    av: Vec<bool>,
}

struct Recorder {
    /// Seconds per step.
    dt: f64,
    rows: String,
    frames: Vec<Frame>,
    means: Vec<f64>,
    spreads: Vec<f64>,
}

impl Recorder {
    fn new() -> Self {
        Self {
            dt: 0.1,
            rows: String::from("t,vehicle,position,speed,accel,is_av\n"),
            frames: vec![],
            means: vec![],
            spreads: vec![],
        }
    }

    /// Records one step of `dt`: vehicles `ids` at `x` (already on the drawn road), speeds `v`, accelerations
    /// `a`, AV flags `av`, and the (mean, std) of the speeds the task judges.
    #[allow(clippy::too_many_arguments)]
    fn push(&mut self, dt: f64, ids: &[u64], x: Vec<f64>, v: &[f64], a: &[f64], av: &[bool], stats: (f64, f64)) {
        self.dt = dt;
        let t = (self.frames.len() + 1) as f64 * dt;
        for ((((id, x), v), a), av) in ids.iter().zip(&x).zip(v).zip(a).zip(av) {
            self.rows.push_str(&format!("{t:.1},{id},{x:.3},{v:.4},{a:.4},{}\n", u8::from(*av)));
        }
        self.means.push(stats.0);
        self.spreads.push(stats.1);
        self.frames.push(Frame { x, v: v.to_vec(), av: av.to_vec() });
    }

    fn push_ring(&mut self, env: &RingEnv) {
        let r = env.rings();
        let l = r.length(0);
        let n = r.speeds(0).len();
        let ids: Vec<u64> = (0..n as u64).collect();
        let av: Vec<bool> = (0..n).map(|i| r.params().is_av(i)).collect();
        let pos = r.positions(0).iter().map(|x| x.rem_euclid(l)).collect();
        self.push(r.params().dt, &ids, pos, r.speeds(0), r.accels(0), &av, mean_std(r.speeds(0)));
    }

    fn push_highway(&mut self, env: &HighwayEnv) {
        let h = env.roads();
        let (m, sd, _) = h.control_stats(0);
        let x = h.positions(0).to_vec();
        self.push(h.params().dt, h.ids(0), x, h.speeds(0), h.accels(0), h.is_av(0), (m, sd));
    }
}

struct Outcome {
    length: f64,
    goal_speed: f64,
    success: bool,
    task_return: f64,
    collision: bool,
}

fn outcome(env: &dyn Env, length: f64, goal_speed: f64) -> Outcome {
    let m = env.episode_metrics().unwrap_or(hacesak_env::TaskMetrics { success: false, ret: 0.0, measure: f64::NAN });
    Outcome { length, goal_speed, success: m.success, task_return: m.ret, collision: env.terminated() }
}

fn ring_with_controller(
    c: Controller,
    params: &RingTaskParams,
    seed: u64,
    steps: usize,
    rec: &mut Recorder,
) -> Result<Outcome, RunError> {
    let mut params = params.clone();
    if let Some(m) = c.max_accel() {
        params.ring.max_accel = m;
    }
    let task = RingTask::new(params.clone()).map_err(|e| RunError::Folder(e.to_string()))?;
    let mut env = RingEnv::new(params.clone());
    let sd = hacesak_env::Task::spec(&task).state_dim;
    let (mut state, mut goal) = (vec![0.0; sd], vec![0.0; 2]);
    env.reset(&mut make_rng(seed, STREAM_ENV_EVAL, 0), false, &mut state, &mut goal);
    let p = &params.ring;
    let idx = p.av_indices();
    let mut states = vec![ControlState::default(); idx.len()];
    for _ in 0..steps {
        let r = env.rings();
        let (x, v, l) = (r.positions(0), r.speeds(0), r.length(0));
        let acts: Option<Vec<f64>> = idx
            .iter()
            .zip(states.iter_mut())
            .map(|(&i, st)| {
                let gap = gap(x, i, l, p.vehicle_length);
                c.action(st, p.dt, p.max_accel, v[i], v[(i + 1) % v.len()], gap, env.v_eq())
            })
            .collect();
        env.step_with(acts.as_deref(), &mut state);
        rec.push_ring(&env);
        if env.terminated() {
            break;
        }
    }
    Ok(outcome(&env, env.rings().length(0), env.v_eq()))
}

fn highway_with_controller(
    c: Controller,
    params: &HighwayTaskParams,
    seed: u64,
    steps: usize,
    rec: &mut Recorder,
) -> Result<Outcome, RunError> {
    let mut params = params.clone();
    if let Some(m) = c.max_accel() {
        params.highway.max_accel = m;
    }
    let task = HighwayTask::new(params.clone()).map_err(|e| RunError::Folder(e.to_string()))?;
    let mut env = HighwayEnv::new(params.clone());
    let sd = hacesak_env::Task::spec(&task).state_dim;
    let (mut state, mut goal) = (vec![0.0; sd], vec![0.0; 2]);
    env.reset(&mut make_rng(seed, STREAM_ENV_EVAL, 0), false, &mut state, &mut goal);
    let p = &params.highway;
    // Each controlled AV's memory, by vehicle id (an AV keeps it while it moves between slots).
    let mut states: std::collections::HashMap<u64, ControlState> = std::collections::HashMap::new();
    for _ in 0..steps {
        let h = env.roads();
        let ids = h.controlled(0);
        states.retain(|id, _| ids.contains(id));
        let acts: Option<Vec<f64>> = (0..p.num_rl)
            .map(|k| match (h.slot(0, k), ids.get(k)) {
                (Some(s), Some(id)) => {
                    let st = states.entry(*id).or_default();
                    c.action(st, p.dt, p.max_accel, s.v, s.v_lead, s.gap, f64::from(params.target_speed))
                }
                // An empty slot's action is ignored; `None` only says the controller drives as a human.
                _ => {
                    c.action(&mut ControlState::default(), p.dt, p.max_accel, 0.0, 0.0, f64::INFINITY, 0.0).map(|_| 0.0)
                }
            })
            .collect();
        env.step_with(acts.as_deref(), &mut state);
        rec.push_highway(&env);
        if env.terminated() {
            break;
        }
    }
    Ok(outcome(&env, p.end(), f64::from(params.target_speed)))
}

fn with_policy(dir: &Path, seed: u64, steps: usize, rec: &mut Recorder) -> Result<Outcome, RunError> {
    let mut t = Trainer::open(dir)?;
    let cfg = t.config().clone();
    let name = cfg.env.name.as_str();
    if name != hacesak_traffic::task::NAME && name != hacesak_traffic::highway_task::NAME {
        return Err(RunError::Folder(format!("{}: a run on `{name}`, not on a traffic task", dir.display())));
    }
    let task = t.task().clone();
    let mut batch = BatchEnv::new(task.clone(), 1, seed, STREAM_ENV_EVAL, 1)?;
    let mut coord = IterHac::new(coord_spec(&cfg.hac, task.spec(), false), &batch, seed, STREAM_AGENT_EVAL);
    let mut done = Vec::new();
    let internal = || RunError::Folder("internal: not a traffic environment".into());
    while done.is_empty() && rec.frames.len() < steps {
        coord.step(&mut batch, t.agent_mut(), &mut done);
        let any = batch.env(0).as_any().ok_or_else(internal)?;
        if let Some(r) = any.downcast_ref::<RingEnv>() {
            rec.push_ring(r);
        } else if let Some(h) = any.downcast_ref::<HighwayEnv>() {
            rec.push_highway(h);
        } else {
            return Err(internal());
        }
    }
    let any = batch.env(0).as_any().ok_or_else(internal)?;
    if let Some(r) = any.downcast_ref::<RingEnv>() {
        Ok(outcome(r, r.rings().length(0), r.v_eq()))
    } else if let Some(h) = any.downcast_ref::<HighwayEnv>() {
        Ok(outcome(h, h.params().highway.end(), f64::from(h.params().target_speed)))
    } else {
        Err(internal())
    }
}

/// The road to simulate, with its parameters (used by the controllers; a policy drives on its own run's road).
#[derive(Debug, Clone)]
pub enum Road {
    /// The Ring Road, with its task parameters (`env.ring`).
    Ring(RingTaskParams),
    /// The Highway, with its task parameters (`env.highway`).
    Highway(HighwayTaskParams),
}

/// The typed parameters of the task `name` in `sel` (its defaults where `sel` is another task's, or gives none).
fn params_of<T: serde::de::DeserializeOwned + Default>(sel: &hacesak_runner::config::EnvSel, name: &str) -> T {
    if sel.name != name {
        return T::default();
    }
    hacesak_env::decl::from_table(name, &sel.params).unwrap_or_default()
}

/// The files [`simulate`] writes into its folder.
pub const FILES: [&str; 3] = ["trajectory.csv", "time-space.png", "summary.json"];

/// The hand-designed drivers `--controller all` runs, each into its own sub-folder.
pub const BASELINES: [&str; 3] = ["human", "hold", "follower-stopper"];

/// What `hacesak simulate` runs: the road `env` (`ring` or `highway`) with its `sets` (`env.ENV.KEY=VALUE`
/// only), and the drivers with their output folders: a trained `policy`, or one `controller` ([`Controller`]'s
/// syntax), into `out`; or `all` of [`BASELINES`], into sub-folders of `out` (claimed here, so that a folder
/// this command did not write is refused before anything runs). `steps` must fit the episode's horizon.
pub fn plan(
    env: &str,
    sets: &[String],
    policy: Option<PathBuf>,
    controller: &str,
    steps: Option<usize>,
    out: &Path,
) -> Result<(Road, Vec<(Driver, PathBuf)>), RunError> {
    use hacesak_runner::config::{Overrides, RunConfig, invalid};
    if env != "ring" && env != "highway" {
        return Err(invalid("--env", format!("`ring` or `highway` (got `{env}`)")).into());
    }
    if steps == Some(0) {
        return Err(invalid("--steps", "must be at least 1").into());
    }
    let prefix = format!("env.{env}.");
    if let Some(bad) = sets.iter().find(|s| !s.starts_with(&prefix)) {
        return Err(invalid("--set", format!("{bad}: simulate takes only {env} parameters ({prefix}KEY=VALUE)")).into());
    }
    let o = Overrides {
        flags: vec![("env".into(), toml::Value::String(env.into()))],
        sets: sets.to_vec(),
        ..Default::default()
    };
    let sel = RunConfig::resolve(&o)?.env;
    let road = if env == "ring" {
        Road::Ring(params_of(&sel, hacesak_traffic::task::NAME))
    } else {
        Road::Highway(params_of(&sel, hacesak_traffic::highway_task::NAME))
    };
    let mut runs = Vec::new();
    if let Some(p) = policy {
        runs.push((Driver::Policy(p), out.to_path_buf()));
    } else if controller == "all" {
        let horizon = match &road {
            Road::Ring(p) => p.ring.horizon,
            Road::Highway(p) => p.highway.horizon,
        };
        if let Some(s) = steps.filter(|&s| s > horizon) {
            return Err(invalid(
                "--steps",
                format!(
                    "--steps {s} is more than the episode's horizon of {horizon} steps (`--set env.{env}.horizon={s}`)"
                ),
            )
            .into());
        }
        hacesak_runner::files::claim_output_dir(out, &BASELINES)?;
        for c in BASELINES {
            let d = Controller::parse(c).map_err(|e| invalid("--controller", e))?;
            runs.push((Driver::Controller(d), out.join(c)));
        }
    } else {
        let d = Controller::parse(controller).map_err(|e| {
            invalid("--controller", format!("`{controller}`: {e} (one of {}; or all)", Controller::SYNTAX))
        })?;
        runs.push((Driver::Controller(d), out.to_path_buf()));
    }
    Ok((road, runs))
}

/// The episode's horizon, the key that sets it and the vehicles it simulates: `road`'s for a controller, a
/// policy's own run's (read from its `config.toml`).
fn horizon_of(driver: &Driver, road: &Road) -> Result<(usize, &'static str, Fleet), RunError> {
    Ok(match driver {
        Driver::Controller(_) => match road {
            Road::Ring(p) => (p.ring.horizon, "env.ring.horizon", Fleet::Ring(p.ring.vehicles)),
            Road::Highway(p) => (p.highway.horizon, "env.highway.horizon", Fleet::Highway(Box::new(p.highway.clone()))),
        },
        Driver::Policy(dir) => {
            let path = dir.join("config.toml");
            let text = hacesak_runner::files::read_text(&path, hacesak_runner::files::MAX_TEXT_BYTES)?;
            let cfg = hacesak_runner::config::RunConfig::from_toml(&path.display().to_string(), &text)?;
            match cfg.env.name.as_str() {
                hacesak_traffic::highway_task::NAME => {
                    let p = params_of::<HighwayTaskParams>(&cfg.env, hacesak_traffic::highway_task::NAME).highway;
                    (p.horizon, "env.highway.horizon", Fleet::Highway(Box::new(p)))
                }
                _ => {
                    let p = params_of::<RingTaskParams>(&cfg.env, hacesak_traffic::task::NAME).ring;
                    (p.horizon, "env.ring.horizon", Fleet::Ring(p.vehicles))
                }
            }
        }
    })
}

/// Runs one episode and writes `trajectory.csv`, `time-space.png` and `summary.json` into `out`, which must be
/// new, empty, or a folder `simulate` wrote before (nothing else is overwritten). `steps` beyond the road's
/// horizon are refused.
pub fn simulate(
    driver: &Driver,
    road: &Road,
    seed: u64,
    steps: Option<usize>,
    out: &Path,
) -> Result<SimSummary, RunError> {
    let (horizon, key, vehicles) = horizon_of(driver, road)?;
    let steps = match steps {
        None => horizon,
        Some(0) => return Err(hacesak_runner::config::invalid("--steps", "must be at least 1").into()),
        Some(s) if s > horizon => {
            return Err(RunError::Folder(format!(
                "--steps {s} is more than the episode's horizon of {horizon} steps (an episode ends there; a \
                 longer road episode is `--set {key}={s}`{})",
                if matches!(driver, Driver::Policy(_)) { ", for a policy: its run's setting" } else { "" }
            )));
        }
        Some(s) => s,
    };
    check_memory(steps, &vehicles)?;
    // Refused before anything runs; made and marked only once there is something to write.
    hacesak_runner::files::check_output_dir(out, &FILES)?;
    let mut rec = Recorder::new();
    let (label, o) = match (driver, road) {
        (Driver::Controller(c), Road::Ring(p)) => (c.label(), ring_with_controller(*c, p, seed, steps, &mut rec)?),
        (Driver::Controller(c), Road::Highway(p)) => {
            (c.label(), highway_with_controller(*c, p, seed, steps, &mut rec)?)
        }
        (Driver::Policy(dir), _) => (format!("policy {}", dir.display()), with_policy(dir, seed, steps, &mut rec)?),
    };
    let Outcome { length, goal_speed, success, task_return, collision } = o;
    let n = rec.means.len().max(1) as f64;
    let tail = &rec.means[rec.means.len().saturating_sub(100)..];
    let summary = SimSummary {
        driver: label,
        length,
        goal_speed,
        steps: rec.frames.len(),
        mean_speed: rec.means.iter().sum::<f64>() / n,
        mean_speed_last_100: tail.iter().sum::<f64>() / tail.len().max(1) as f64,
        speed_spread: rec.spreads.iter().sum::<f64>() / n,
        speed_spread_last_100: {
            let tail = &rec.spreads[rec.spreads.len().saturating_sub(100)..];
            tail.iter().sum::<f64>() / tail.len().max(1) as f64
        },
        success,
        task_return,
        collision,
    };
    hacesak_runner::files::claim_output_dir(out, &FILES)?;
    let w = |name: &str, bytes: &[u8]| write_atomic(&out.join(name), bytes).map_err(|e: FileError| RunError::from(e));
    w("trajectory.csv", rec.rows.as_bytes())?;
    w("summary.json", serde_json::to_string_pretty(&summary).unwrap_or_default().as_bytes())?;
    let road_name = match road {
        Road::Ring(_) => "Ring road",
        Road::Highway(_) => "Highway",
    };
    let who = match driver {
        Driver::Controller(c) => controller_title(c),
        Driver::Policy(dir) => format!("AVs: the policy of {}", dir.display()),
    };
    let title = format!("{road_name} ({length:.0} m), {who}, seed {seed}");
    let png = out.join("time-space.png");
    if crate::report::font_ready() {
        time_space_chart(&rec, length, &title)?.png(&png)?;
    } else {
        time_space(&rec.frames, length).png(&png)?;
    }
    Ok(summary)
}

/// Bytes [`simulate`] holds per vehicle and recorded step: the trajectory's CSV row (at most 64 characters,
/// in a string that may have twice its length reserved) and the diagram's position, speed and AV flag.
const BYTES_PER_VEHICLE_STEP: u64 = 2 * 64 + 17;

/// Bytes it holds per recorded step besides: the frame's three vectors and the two speed statistics.
const BYTES_PER_STEP: u64 = 3 * 24 + 16;

/// The vehicles of the road simulated.
enum Fleet {
    /// A ring's vehicles.
    Ring(usize),
    /// A highway's, which come and go.
    Highway(Box<hacesak_traffic::highway::HighwayParams>),
}

impl Fleet {
    /// The most vehicles on the road at once in `steps` steps after the warm-up (a highway holds no more than
    /// fit end to end, nor than its inflow sends in that time), and the key that sets them.
    fn most(&self, steps: usize) -> (usize, &'static str) {
        match self {
            Fleet::Ring(n) => (*n, "env.ring.vehicles"),
            Fleet::Highway(p) => {
                let on_road = p.end() / p.vehicle_length + 1.0;
                let sent = p.inflow / 3600.0 * p.dt * (p.warmup as f64 + steps as f64) + 1.0;
                // Saturating: a float beyond usize::MAX converts to usize::MAX.
                (on_road.min(sent).ceil() as usize, "env.highway.inflow")
            }
        }
    }
}

/// What recording `steps` steps of the `fleet`'s vehicles holds ([`BYTES_PER_VEHICLE_STEP`]), refused past
/// the memory this process may use ([`hacesak_runner::memory::memory_budget`], the check `train` makes),
/// naming `--steps` and the key that sets the vehicles.
fn check_memory(steps: usize, fleet: &Fleet) -> Result<(), RunError> {
    let (n, key) = fleet.most(steps);
    let need =
        (steps as u64).saturating_mul((n as u64).saturating_mul(BYTES_PER_VEHICLE_STEP).saturating_add(BYTES_PER_STEP));
    let Some(budget) = hacesak_runner::memory::memory_budget() else { return Ok(()) };
    if need <= budget.bytes {
        return Ok(());
    }
    Err(hacesak_runner::config::invalid(
        "--steps",
        format!(
            "{steps} steps of up to {n} vehicles would hold {:.1} GiB of trajectory and diagram, more than {} \
             (fewer --steps, or fewer vehicles: {key})",
            need as f64 / f64::from(1u32 << 30),
            budget.describe()
        ),
    )
    .into())
}

/// Who drove, for the diagram's title.
fn controller_title(c: &Controller) -> String {
    let bound = match c.max_accel() {
        None => ", through the AV's own bound".to_string(),
        Some(a) => format!(", ±{a} m/s²"),
    };
    let speed = |u: Speed| match u {
        Speed::ROAD => String::new(),
        Speed::Mps(u) => format!(", U = {u} m/s"),
        Speed::Fraction(f) => format!(", U = {f} × the goal speed"),
    };
    match c.rule {
        Rule::Human => "AVs driven as humans (all-human)".to_string(),
        Rule::Hold => "AVs holding their speed".to_string(),
        Rule::FollowerStopper(u) => format!("AVs: FollowerStopper{}{bound}", speed(u)),
        Rule::PiSaturation => format!("AVs: PI with saturation{bound}"),
        Rule::Proportional { target, gain, headway } => {
            format!("AVs: proportional{}, K = {gain}/s, T = {headway} s{bound}", speed(target))
        }
        Rule::Idm { headway } => format!("AVs: noise-free IDM, T = {headway} s{bound}"),
    }
}

/// Red (0) → yellow → green (`top`).
fn speed_colour(v: f64, top: f64) -> [u8; 3] {
    let t = (v / top).clamp(0.0, 1.0);
    if t < 0.5 { [220, (440.0 * t) as u8, 40] } else { [(220.0 * (2.0 - 2.0 * t)) as u8, 220, 40] }
}

/// `v` where it is a finite positive number, else `or`.
fn positive_or(v: f64, or: f64) -> f64 {
    if v.is_finite() && v > 0.0 { v } else { or }
}

/// The top speed drawn: the highest finite speed, at least 1 m/s.
fn top_speed(frames: &[Frame]) -> f64 {
    frames.iter().flat_map(|f| f.v.iter().copied()).filter(|v| v.is_finite()).fold(1.0f64, f64::max)
}

/// The diagram's axis ranges, each finite and positive: the time drawn (s) and the road's length (m).
/// Anything else (an infinite or NaN time step or length) is drawn on a unit range.
fn chart_ranges(rec: &Recorder, length: f64) -> (f64, f64) {
    /// Plotters lays out its ticks over ranges it can count in; past this it does not finish.
    const LIMIT: f64 = 1e15;
    let t_end = rec.frames.len().max(1) as f64 * rec.dt;
    let fit = |v: f64| if positive_or(v, 0.0) > 0.0 && v <= LIMIT { v } else { 1.0 };
    (fit(t_end), fit(length))
}

fn time_space(frames: &[Frame], length: f64) -> Canvas {
    let (w, h) = (frames.len().clamp(200, 1500), 400usize);
    let mut c = Canvas::new(w, h);
    let top = top_speed(frames);
    let length = positive_or(length, 1.0);
    for (k, f) in frames.iter().enumerate() {
        let x = (k * w / frames.len().max(1)) as isize;
        for ((p, v), av) in f.x.iter().zip(&f.v).zip(&f.av) {
            if !p.is_finite() {
                continue;
            }
            let y = (h as f64 - 1.0 - p / length * (h as f64 - 1.0)) as isize;
            let col = if *av { [0, 0, 0] } else { speed_colour(*v, top) };
            for d in 0..2 {
                c.put(x, y + d, col);
            }
        }
    }
    c
}

/// The time-space diagram with axes (time in s, position in m), a colour bar of speed (m/s) and a title.
fn time_space_chart(rec: &Recorder, length: f64, title: &str) -> Result<Canvas, RunError> {
    use crate::episode_plot::chart_err as err;
    use plotters::prelude::*;
    let frames = &rec.frames;
    let (w, h) = (1200usize, 540usize);
    let mut buf = vec![255u8; w * h * 3];
    let top = top_speed(frames);
    let (t_end, length) = chart_ranges(rec, length);
    // Each step's width: the recorded step where the time range is the recorded one.
    let dt = t_end / frames.len().max(1) as f64;
    let rgb = |c: [u8; 3]| RGBColor(c[0], c[1], c[2]);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 20)).map_err(err)?;
        let (main, bar) = root.split_horizontally(w as u32 - 120);
        let mut chart = ChartBuilder::on(&main)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, 0.0..length)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("time (s)")
            .y_desc("position (m)")
            .axis_desc_style(("sans-serif", 15))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        // Humans first, AVs on top.
        for av_pass in [false, true] {
            let points = frames.iter().enumerate().flat_map(|(k, f)| {
                let t = (k + 1) as f64 * dt;
                f.x.iter()
                    .zip(&f.v)
                    .zip(&f.av)
                    .filter(move |((x, _), av)| **av == av_pass && (0.0..=length).contains(*x))
                    .map(move |((x, v), _)| {
                        let col = if av_pass { BLACK } else { rgb(speed_colour(*v, top)) };
                        Rectangle::new([(t, *x), (t + dt, (x + length / 400.0).min(length))], col.filled())
                    })
            });
            chart.draw_series(points).map_err(err)?;
        }
        // The colour bar: speed from 0 to the top speed drawn, and the AVs' black.
        let (bar, key) = bar.split_vertically(h as u32 - 110);
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(10)
            .margin_right(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..top)
            .map_err(err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("speed (m/s)")
            .axis_desc_style(("sans-serif", 15))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|i| {
            let (a, b) = (top * i as f64 / steps as f64, top * (i + 1) as f64 / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], rgb(speed_colour(0.5 * (a + b), top)).filled())
        }))
        .map_err(err)?;
        key.draw(&Rectangle::new([(16, 14), (34, 22)], BLACK.filled())).map_err(err)?;
        key.draw(&Text::new("AV", (42, 10), ("sans-serif", 15))).map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Canvas::from_rgb(w, h, buf))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorder(dt: f64, x: f64, v: f64) -> Recorder {
        let mut r = Recorder::new();
        for _ in 0..3 {
            r.push(dt, &[0, 1], vec![x, 1.0], &[v, 1.0], &[0.0, 0.0], &[false, true], (v, 0.0));
        }
        r
    }

    /// Times, positions and speeds that are infinite, NaN or huge are drawn (or left out) in bounded time; the
    /// chart used to hang inside plotters on an infinite or huge range.
    #[test]
    fn the_diagrams_survive_non_finite_and_huge_ranges() {
        for (dt, x, v, length) in [
            (1e308, 1.0, 1.0, 250.0),
            (f64::INFINITY, 1.0, 1.0, 250.0),
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            (0.2, f64::INFINITY, f64::INFINITY, f64::INFINITY),
            (0.2, 1e300, 1e300, 1e300),
            (1e-300, -1e300, -1.0, 0.0),
        ] {
            let r = recorder(dt, x, v);
            let start = std::time::Instant::now();
            // The chart needs a system font (without one, simulate draws only the plain diagram).
            if crate::report::font_ready() {
                time_space_chart(&r, length, "t").unwrap();
            }
            time_space(&r.frames, length);
            assert!(start.elapsed().as_secs() < 10, "{dt} {x} {v} {length}: {:?}", start.elapsed());
        }
    }
}
