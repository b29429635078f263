//! `hacesak simulate`: one ring episode driven by a hand-designed AV controller or by a trained policy, written
//! as a trajectory CSV and a time-space diagram.
//!
//! The episode is the one the first greedy evaluation of a run with the same seed sees (same circumference,
//! start and noise): the warm-up runs first and is not recorded; then `steps` steps (the task's horizon by
//! default). `trajectory.csv` has one row per vehicle and step: `t` (s since the end of the warm-up),
//! `vehicle`, `position` (m along the ring, in `[0, L)`), `speed` (m/s), `accel` (m/s², applied in that step),
//! `is_av`. `time-space.png`: time left to right, position bottom to top, each vehicle a dot coloured by speed
//! (red stopped, yellow about half the top speed drawn, green fast); the AV in black. Stop-and-go waves are
//! the red bands running backwards (down and to the right).

use std::path::{Path, PathBuf};

use serde::Serialize;

use hacesak_env::{BatchEnv, Env, make_rng};
use hacesak_hac::coord_spec;
use hacesak_hac::coordinator::IterHac;
use hacesak_traffic::control::Controller;
use hacesak_traffic::ring::gap;
use hacesak_traffic::task::{RingEnv, RingTask, RingTaskParams, mean_std};

use crate::checkpoint::{CheckpointError, write_atomic};
use crate::episode_plot::Canvas;
use crate::run::{RunError, STREAM_AGENT_EVAL, STREAM_ENV_EVAL, Trainer};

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
    /// The ring's circumference (m).
    pub length: f64,
    /// Its equilibrium speed (m/s).
    pub v_eq: f64,
    /// Steps recorded.
    pub steps: usize,
    /// Mean speed of all vehicles over the episode (m/s).
    pub mean_speed: f64,
    /// Mean speed over the final 100 steps (m/s).
    pub mean_speed_last_100: f64,
    /// Mean over steps of the standard deviation of the speeds (m/s).
    pub speed_spread: f64,
    /// The task's success (mean speed of the final 100 steps ≥ 0.9 v_eq).
    pub success: bool,
    /// The ring's reward summed (h-baselines' scale).
    pub task_return: f64,
    /// Whether a collision ended the episode.
    pub collision: bool,
}

struct Recorder {
    rows: String,
    frames: Vec<(Vec<f64>, Vec<f64>)>,
    means: Vec<f64>,
    spreads: Vec<f64>,
}

impl Recorder {
    fn push(&mut self, env: &RingEnv, av: &[bool]) {
        let r = env.rings();
        let (l, k) = (r.length(0), self.frames.len());
        let t = (k + 1) as f64 * r.params().dt;
        let pos: Vec<f64> = r.positions(0).iter().map(|x| x.rem_euclid(l)).collect();
        for (i, ((x, v), a)) in pos.iter().zip(r.speeds(0)).zip(r.accels(0)).enumerate() {
            self.rows.push_str(&format!("{t:.1},{i},{x:.3},{v:.4},{a:.4},{}\n", u8::from(av[i])));
        }
        let (m, sd) = mean_std(r.speeds(0));
        self.means.push(m);
        self.spreads.push(sd);
        self.frames.push((pos, r.speeds(0).to_vec()));
    }
}

struct Outcome {
    length: f64,
    v_eq: f64,
    success: bool,
    task_return: f64,
    collision: bool,
}

fn outcome(env: &RingEnv) -> Outcome {
    let m = env.episode_metrics().unwrap_or(hacesak_env::TaskMetrics { success: false, ret: 0.0 });
    Outcome {
        length: env.rings().length(0),
        v_eq: env.v_eq(),
        success: m.success,
        task_return: m.ret,
        collision: env.terminated(),
    }
}

fn with_controller(
    c: Controller,
    params: &RingTaskParams,
    task: &RingTask,
    seed: u64,
    steps: usize,
    rec: &mut Recorder,
    av: &[bool],
) -> Result<Outcome, RunError> {
    let mut params = params.clone();
    if let Some(m) = c.max_accel() {
        params.ring.max_accel = m;
    }
    let mut env = RingEnv::new(params.clone());
    let sd = hacesak_env::Task::spec(task).state_dim;
    let (mut state, mut goal) = (vec![0.0; sd], vec![0.0; 2]);
    env.reset(&mut make_rng(seed, STREAM_ENV_EVAL, 0), false, &mut state, &mut goal);
    let p = &params.ring;
    let idx = p.av_indices();
    for _ in 0..steps {
        let r = env.rings();
        let (x, v, l) = (r.positions(0), r.speeds(0), r.length(0));
        let acts: Option<Vec<f64>> = idx
            .iter()
            .map(|&i| c.action(p, v[i], v[(i + 1) % v.len()], gap(x, i, l, p.vehicle_length), env.v_eq()))
            .collect();
        env.step_with(acts.as_deref(), &mut state);
        rec.push(&env, av);
        if env.terminated() {
            break;
        }
    }
    Ok(outcome(&env))
}

fn ring_of(batch: &BatchEnv) -> Result<&RingEnv, RunError> {
    batch
        .env(0)
        .as_any()
        .and_then(|a| a.downcast_ref::<RingEnv>())
        .ok_or_else(|| RunError::Folder("internal: not a ring environment".into()))
}

fn with_policy(dir: &Path, seed: u64, steps: usize, rec: &mut Recorder, av: &[bool]) -> Result<Outcome, RunError> {
    let mut t = Trainer::resume(dir.to_path_buf(), None)?;
    let cfg = t.config().clone();
    if cfg.env.name != hacesak_traffic::task::NAME {
        return Err(RunError::Folder(format!("{}: a run on `{}`, not on the ring", dir.display(), cfg.env.name)));
    }
    let task = t.task().clone();
    let mut batch = BatchEnv::new(task.clone(), 1, seed, STREAM_ENV_EVAL, 1)?;
    let mut coord = IterHac::new(coord_spec(&cfg.hac, task.spec(), false), &batch, seed, STREAM_AGENT_EVAL);
    let mut done = Vec::new();
    while done.is_empty() && rec.frames.len() < steps {
        coord.step(&mut batch, t.agent_mut(), &mut done);
        rec.push(ring_of(&batch)?, av);
    }
    Ok(outcome(ring_of(&batch)?))
}

/// Runs one episode and writes `trajectory.csv`, `time-space.png` and `summary.json` into `out`. A controller
/// drives on `params`; a policy on the ring of its own run.
pub fn simulate(
    driver: &Driver,
    params: &RingTaskParams,
    seed: u64,
    steps: Option<usize>,
    out: &Path,
) -> Result<SimSummary, RunError> {
    let params = match driver {
        Driver::Controller(_) => params.clone(),
        Driver::Policy(dir) => {
            let text = std::fs::read_to_string(dir.join("config.toml"))
                .map_err(|e| RunError::Folder(format!("{}: cannot read config.toml: {e}", dir.display())))?;
            let cfg = crate::config::RunConfig::from_toml(&dir.display().to_string(), &text)?;
            cfg.env.ring.unwrap_or_default()
        }
    };
    let task = RingTask::new(params.clone()).map_err(|e| RunError::Folder(e.to_string()))?;
    let av: Vec<bool> = (0..params.ring.vehicles).map(|i| params.ring.is_av(i)).collect();
    let steps = steps.unwrap_or(params.ring.horizon).min(params.ring.horizon).max(1);
    let mut rec = Recorder {
        rows: String::from("t,vehicle,position,speed,accel,is_av\n"),
        frames: vec![],
        means: vec![],
        spreads: vec![],
    };
    let (label, o) = match driver {
        Driver::Controller(c) => (format!("{c:?}"), with_controller(*c, &params, &task, seed, steps, &mut rec, &av)?),
        Driver::Policy(dir) => (format!("policy {}", dir.display()), with_policy(dir, seed, steps, &mut rec, &av)?),
    };
    let Outcome { length, v_eq, success, task_return, collision } = o;
    let n = rec.means.len().max(1) as f64;
    let tail = &rec.means[rec.means.len().saturating_sub(100)..];
    let summary = SimSummary {
        driver: label,
        length,
        v_eq,
        steps: rec.frames.len(),
        mean_speed: rec.means.iter().sum::<f64>() / n,
        mean_speed_last_100: tail.iter().sum::<f64>() / tail.len().max(1) as f64,
        speed_spread: rec.spreads.iter().sum::<f64>() / n,
        success,
        task_return,
        collision,
    };
    std::fs::create_dir_all(out).map_err(|e| RunError::Folder(format!("{}: cannot create: {e}", out.display())))?;
    let w =
        |name: &str, bytes: &[u8]| write_atomic(&out.join(name), bytes).map_err(|e: CheckpointError| RunError::from(e));
    w("trajectory.csv", rec.rows.as_bytes())?;
    w("summary.json", serde_json::to_string_pretty(&summary).unwrap_or_default().as_bytes())?;
    time_space(&rec.frames, length, &av).png(&out.join("time-space.png"))?;
    Ok(summary)
}

/// Red (0) → yellow → green (`top`).
fn speed_colour(v: f64, top: f64) -> [u8; 3] {
    let t = (v / top).clamp(0.0, 1.0);
    if t < 0.5 { [220, (440.0 * t) as u8, 40] } else { [(220.0 * (2.0 - 2.0 * t)) as u8, 220, 40] }
}

fn time_space(frames: &[(Vec<f64>, Vec<f64>)], length: f64, av: &[bool]) -> Canvas {
    let (w, h) = (frames.len().clamp(200, 1500), 400usize);
    let mut c = Canvas::new(w, h);
    let top = frames.iter().flat_map(|f| f.1.iter().copied()).fold(1.0f64, f64::max);
    for (k, (pos, speeds)) in frames.iter().enumerate() {
        let x = (k * w / frames.len().max(1)) as isize;
        for (i, (p, v)) in pos.iter().zip(speeds).enumerate() {
            let y = (h as f64 - 1.0 - p / length * (h as f64 - 1.0)) as isize;
            let col = if av[i] { [0, 0, 0] } else { speed_colour(*v, top) };
            for d in 0..2 {
                c.put(x, y + d, col);
            }
        }
    }
    c
}
