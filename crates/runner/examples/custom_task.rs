//! Training a task of your own with the full runner: run folder, metrics, checkpoints, evaluation and resume,
//! exactly as for a built-in task. The task declares itself ([`declaration`]: its name, its parameters under
//! `env.point-reach`, its presets, how to make it) and is registered under its name (`hacesak_envs::register`);
//! from then on `RunConfig` names it like any other, `--set env.point-reach.speed=…` sets its parameter, and
//! `hacesak config` lists it.
//!
//! ```sh
//! cargo run --release -p hacesak-runner --example custom_task -- runs/my-task   # a new run folder
//! ```
//!
//! The task: a point on a plane that moves by `speed · action` per step (`speed` 0.5 unless set; actions in
//! `[−1, 1]²`, the plane `[−5, 5]²`), asked to reach a random goal within 0.5 in 60 steps.

use std::path::PathBuf;
use std::sync::Arc;

use hacesak_env::{Env, EnvError, InvalidValue, Rng, Task, TaskSpec};
use hacesak_envs::{Layer, Params, TaskDecl, TaskParams, Value, from_table, maker, param};
use hacesak_runner::config::Overrides;
use hacesak_runner::{RunConfig, Trainer};
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// The plane's half-width.
const BOUND: f32 = 5.0;

/// The task's registry name.
pub const NAME: &str = "point-reach";

/// The task's parameters: the keys under `env.point-reach` in a run's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointReachParams {
    /// Distance moved per unit action per step.
    pub speed: f32,
}

impl Default for PointReachParams {
    fn default() -> Self {
        Self { speed: 0.5 }
    }
}

impl TaskParams for PointReachParams {
    fn check(&self) -> Result<(), InvalidValue> {
        if self.speed > 0.0 && self.speed <= BOUND {
            Ok(())
        } else {
            Err(InvalidValue::new("point-reach.speed", format!("{} must be in (0, {BOUND}]", self.speed)))
        }
    }
}

/// The task's declaration: its parameters with their bounds and meaning, its presets (a budget of 200
/// training episodes, an evaluation every 25; HAC's values for the rest), and how to make it from its
/// parameters.
pub fn declaration() -> TaskDecl {
    TaskDecl {
        params: Some(Params::typed::<PointReachParams>(vec![param(
            "speed",
            "(0, 5]",
            "distance moved per unit action per step",
        )])),
        presets,
        ..TaskDecl::new(
            NAME,
            "a point on a plane reaching a goal (an example task)",
            maker(|params, _| {
                let p: PointReachParams = from_table(NAME, params).map_err(|e| e.under("env"))?;
                p.check().map_err(|e| EnvError::from(e.under("env")))?;
                Ok(Arc::new(PointReach::with(p)))
            }),
        )
    }
}

/// The task's presets, whatever the level count: 200 training episodes, an evaluation every 25.
fn presets(_levels: usize, _revision: u8, _pick: i64) -> Layer {
    vec![("train.episodes", Value::Integer(200)), ("train.eval_every", Value::Integer(25))]
}

/// The task: what HAC needs to know about it.
pub struct PointReach {
    spec: TaskSpec,
    speed: f32,
}

impl PointReach {
    /// The task with its default parameters.
    pub fn new() -> Self {
        Self::with(PointReachParams::default())
    }

    /// The task with parameters `p`.
    pub fn with(p: PointReachParams) -> Self {
        Self {
            speed: p.speed,
            spec: TaskSpec {
                name: NAME.into(),
                description: "a point on a plane reaching a goal (an example task)".into(),
                state_dim: 2,
                action_dim: 2,
                action_low: vec![-1.0; 2],
                action_high: vec![1.0; 2],
                end_goal_dim: 2,
                end_goal_thresholds: vec![0.5; 2],
                subgoal_dim: 2,
                subgoal_thresholds: vec![0.5; 2],
                subgoal_low: vec![-BOUND; 2],
                subgoal_high: vec![BOUND; 2],
                max_actions: 60,
                terminate_on_goal: true,
            },
        }
    }
}

impl Default for PointReach {
    fn default() -> Self {
        Self::new()
    }
}

impl Task for PointReach {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..2]);
    }
    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..2]);
    }
    fn new_env(&self) -> Box<dyn Env> {
        Box::new(PointEnv { pos: [0.0; 2], speed: self.speed })
    }
}

/// One environment of the task.
struct PointEnv {
    pos: [f32; 2],
    speed: f32,
}

impl Env for PointEnv {
    fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
        self.pos = [rng.random_range(-BOUND..BOUND), rng.random_range(-BOUND..BOUND)];
        for g in goal.iter_mut() {
            *g = rng.random_range(-4.0f32..4.0);
        }
        state.copy_from_slice(&self.pos);
    }
    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        for (p, a) in self.pos.iter_mut().zip(action) {
            *p = (*p + self.speed * a.clamp(-1.0, 1.0)).clamp(-BOUND, BOUND);
        }
        state.copy_from_slice(&self.pos);
    }
}

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "runs/point-reach-example".into()));
    hacesak_envs::register(declaration())?;
    // The task's presets give 200 episodes, an evaluation every 25; its parameter is set like any other key.
    let sets = ["env=point-reach", "variant=hac-2l", "env.point-reach.speed=0.5"];
    let cfg =
        RunConfig::resolve(&Overrides { sets: sets.iter().map(|s| s.to_string()).collect(), ..Default::default() })?;
    let mut t = Trainer::create(cfg, dir.clone())?;
    let s = t.run(true, &mut |_| {})?;
    println!(
        "point-reach: {} episodes, final success_hac {:.2}; run folder {} (`hacesak report`, `eval` and `--resume` \
         need the task registered, as here)",
        s.train_episodes,
        s.final_success_hac,
        dir.display()
    );
    Ok(())
}
