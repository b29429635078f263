//! Training a task of your own with the full runner: run folder, metrics, checkpoints, evaluation and resume,
//! exactly as for a built-in task. The task is registered under a name (`hacesak_envs::register`); from then on
//! `RunConfig` names it like any other.
//!
//! ```sh
//! cargo run --release -p hacesak-runner --example custom_task -- runs/my-task   # a new run folder
//! ```
//!
//! The task: a point on a plane that moves by `0.5 · action` per step (actions in `[−1, 1]²`, the plane
//! `[−5, 5]²`), asked to reach a random goal within 0.5 in 60 steps.

use std::path::PathBuf;
use std::sync::Arc;

use hacesak_env::{Env, Rng, Task, TaskSpec};
use hacesak_runner::config::Overrides;
use hacesak_runner::{RunConfig, Trainer};
use rand::RngExt;

/// The plane's half-width.
const BOUND: f32 = 5.0;

/// The task: what HAC needs to know about it.
pub struct PointReach {
    spec: TaskSpec,
}

impl PointReach {
    /// The task with its fixed dimensions and bounds.
    pub fn new() -> Self {
        Self {
            spec: TaskSpec {
                name: "point-reach".into(),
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
        Box::new(PointEnv { pos: [0.0; 2] })
    }
}

/// One environment of the task.
struct PointEnv {
    pos: [f32; 2],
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
            *p = (*p + 0.5 * a.clamp(-1.0, 1.0)).clamp(-BOUND, BOUND);
        }
        state.copy_from_slice(&self.pos);
    }
}

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "runs/point-reach-example".into()));
    hacesak_envs::register(
        "point-reach",
        "a point on a plane reaching a goal (an example task)",
        Arc::new(|| Ok(Arc::new(PointReach::new()) as Arc<dyn Task>)),
    )?;
    let sets = ["env=point-reach", "variant=hac-2l", "train.episodes=200", "train.eval_every=25"];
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
