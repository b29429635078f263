//! Greedy evaluation: the same episodes at every evaluation of a run, the metrics row it gives, and the
//! evaluation of a saved run.

use std::path::Path;
use std::sync::Arc;

use hacesak_env::{BatchEnv, Task};
use hacesak_hac::health::Probe;
use hacesak_hac::{Agent, EpisodeResult, IterHac, coord_spec};

use super::{RunError, STREAM_AGENT_EVAL, STREAM_ENV_EVAL, STREAM_HELD_OUT, Trainer};
use crate::config::{RunConfig, invalid};
use crate::metrics::{EvalResult, LevelRow, MetricsRow};

/// Runs greedy evaluation episodes of `agent` on `task`: `episodes` episodes, `envs` at a time, the same
/// episodes (starts and goals) every call for a given seed.
pub fn evaluate(
    agent: &mut Agent,
    task: &Arc<dyn Task>,
    cfg: &RunConfig,
    episodes: usize,
) -> Result<EvalResult, RunError> {
    if episodes > crate::config::MAX_EVAL_EPISODES {
        return Err(invalid(
            "train.eval_episodes",
            format!("{episodes} evaluation episodes is more than the limit {}", crate::config::MAX_EVAL_EPISODES),
        )
        .into());
    }
    let m = cfg.train.eval_envs.min(episodes).max(1);
    let mut batch = BatchEnv::new(task.clone(), m, cfg.seed, STREAM_ENV_EVAL, cfg.train.threads)?;
    let spec = coord_spec(&cfg.hac, task.spec(), false);
    let mut coord = IterHac::new(spec, &batch, cfg.seed, STREAM_AGENT_EVAL);
    let (mut started, mut results) = (0usize, Vec::new());
    let mut done = Vec::new();
    while results.len() < episodes {
        admit_episodes(&mut coord, &mut started, episodes);
        done.clear();
        coord.step(&mut batch, agent, &mut done);
        results.extend(done.iter().copied());
    }
    Ok(summarise(&results))
}

/// Before a step: each environment about to start an episode starts one if fewer than `budget` have been
/// `started`, and is stopped otherwise (so that exactly `budget` episodes run, whatever the batch size).
pub(super) fn admit_episodes(coord: &mut IterHac, started: &mut usize, budget: usize) {
    for e in 0..coord.len() {
        if coord.is_active(e) && coord.needs_reset(e) {
            if *started < budget {
                *started += 1;
            } else {
                coord.set_active(e, false);
            }
        }
    }
}

/// The results of evaluation episodes.
fn summarise(r: &[EpisodeResult]) -> EvalResult {
    let n = r.len().max(1) as f64;
    EvalResult {
        success_hac: r.iter().filter(|e| e.success_hac).count() as f64 / n,
        success_final_l2: r.iter().filter(|e| e.success_final_l2).count() as f64 / n,
        mean_return: r.iter().map(|e| e.ret as f64).sum::<f64>() / n,
        mean_steps: r.iter().map(|e| e.steps as f64).sum::<f64>() / n,
        success_task: r.iter().filter(|e| e.success_task).count() as f64 / n,
        task_return: r.iter().map(|e| e.task_return).sum::<f64>() / n,
        task_measure: {
            let m: Vec<f64> = r.iter().filter_map(|e| e.task_measure).collect();
            if m.is_empty() { f64::NAN } else { m.iter().sum::<f64>() / m.len() as f64 }
        },
    }
}

/// Evaluates a saved run from its checkpoint: `episodes` greedy episodes ([`RunError::TaskFailed`] if an
/// environment of its task failed in them).
pub fn eval_run(dir: &Path, episodes: usize) -> Result<(RunConfig, EvalResult), RunError> {
    if episodes > crate::config::MAX_EVAL_EPISODES {
        return Err(RunError::Folder(format!(
            "--episodes {episodes} is more than the limit {}",
            crate::config::MAX_EVAL_EPISODES
        )));
    }
    let mut t = Trainer::open(dir)?;
    let cfg = t.cfg.clone();
    let task = t.task.clone();
    let r = evaluate(t.learner.agent_mut(), &task, &cfg, episodes.max(1))?;
    // An environment that failed ended its episode early: the result would count it as a failed episode.
    if let Some(source) = task.take_failure() {
        return Err(RunError::TaskFailed {
            dir: dir.display().to_string(),
            env: cfg.env.name.clone(),
            done: t.train_episodes,
            total: cfg.train.episodes,
            source,
        });
    }
    Ok((cfg, r))
}

impl Trainer {
    /// Evaluates the policy and adds the metrics row (the evaluation's results, the training success since the
    /// previous row, each level's statistics since then, taken so that the next row starts afresh, and the probe
    /// of each level's actor, on a stream of its own that training never draws from); the next evaluation is due
    /// `train.eval_every` episodes on.
    pub(super) fn eval_row(&mut self) -> Result<(), RunError> {
        let eval = evaluate(self.learner.agent_mut(), &self.task, &self.cfg, self.cfg.train.eval_episodes)?;
        let explore = self.coord.take_explore_stats();
        let mut held_rng = hacesak_env::make_rng(self.cfg.seed, STREAM_HELD_OUT, self.rows.len() as u64);
        let mut probe_rng = hacesak_env::make_rng(self.cfg.seed, hacesak_env::streams::HEALTH, self.rows.len() as u64);
        let levels = self
            .learner
            .agent_mut()
            .levels
            .iter_mut()
            .zip(&explore)
            .map(|(l, x)| {
                let s = l.take_stats();
                let (saturated, goal_sensitivity) =
                    Probe::of(l, &mut probe_rng).map_or((f64::NAN, f64::NAN), |p| p.health(l));
                let (surprise, shaped) = match (&mut l.surprise, &mut l.shaped) {
                    (Some(sp), _) => {
                        let held = sp.held_out_error(&mut held_rng).unwrap_or(f32::NAN);
                        let st = sp.nets.take_stats();
                        ([st.clark_loss, f64::from(held), st.lewis_objective], [0.0; 5])
                    }
                    (None, Some(x)) => {
                        let held = x.held_out_error().unwrap_or(f64::NAN);
                        let m = x.take_stats().means();
                        (
                            [m.clark_loss, held, m.lewis_disagreement],
                            [m.gauss_disagreement, m.ratio, m.surprise_explorer, m.surprise_other, m.entropy],
                        )
                    }
                    (None, None) => ([0.0; 3], [0.0; 5]),
                };
                LevelRow {
                    critic_loss: s.critic_loss,
                    actor_loss: s.actor_loss,
                    mean_q: s.mean_q,
                    buffer: l.buffer.len(),
                    mode_shares: x.mode_shares(),
                    perturbation: x.mean_perturbation(),
                    surprise,
                    shaped,
                    saturated,
                    goal_sensitivity,
                }
            })
            .collect();
        let train_success = if self.window.1 == 0 { 0.0 } else { self.window.0 as f64 / self.window.1 as f64 };
        self.window = (0, 0);
        self.rows.push(MetricsRow {
            train_episodes: self.train_episodes,
            env_steps: self.env_steps,
            wall_s: self.wall_s,
            eval,
            train_success,
            levels,
        });
        self.next_eval = self.train_episodes + self.cfg.train.eval_every;
        Ok(())
    }
}
