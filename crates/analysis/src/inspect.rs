//! `hacesak inspect`: the health of a trained run's levels, read from its last checkpoint (nothing is written).
//!
//! For each level it reports what its replay buffer holds and how its actor behaves on the states and goals
//! stored there:
//! - `reward0`: the share of stored transitions whose goal was reached (reward 0). A level whose buffer is
//!   mostly reward 0 is mostly told "where you already are is where you should be", for example a low level
//!   whose body does not move, so that every hindsight goal is its own position.
//! - `penalty`: the share of subgoal-testing penalties (reward `−H`, levels above the bottom).
//! - `saturated`, `goal_sensitivity` and the *dead actor* flag: [`hacesak_hac::health`]'s probe of the actor,
//!   the measures training writes at every evaluation (`saturated_i`, `goal_sensitivity_i` in `metrics.csv`);
//! - `mean_q`: the critic's mean `Q(s, g, π(s, g))` on the probe's pairs; `mean_action`: the mean greedy action;
//! - from the checkpoint's metrics rows, the evaluations whose probe found the actor dead (`dead_at`).

use std::path::Path;

use hacesak_env::{make_rng, row};
use hacesak_hac::agent::Level;
use hacesak_hac::health::{Probe, SAMPLE_STATES, is_dead};
use rand::RngExt;

use hacesak_runner::run::{RunError, Trainer};

/// The health of one level.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LevelHealth {
    /// Level index, 0 at the bottom.
    pub level: usize,
    /// Stored transitions.
    pub buffer: usize,
    /// Share of stored transitions with reward 0 (goal reached).
    pub reward0: f64,
    /// Share of stored subgoal-testing penalties (reward `−H`).
    pub penalty: f64,
    /// Share of greedy action components at a bound.
    pub saturated: f64,
    /// Mean standard deviation of the greedy action over goals, per state, as a fraction of the half-range.
    pub goal_sensitivity: f64,
    /// Mean critic value of the greedy action.
    pub mean_q: f64,
    /// Mean greedy action over the sample, per component (a dead actor's one command).
    pub mean_action: Vec<f32>,
    /// Revision 3's surprise explorer, where the level has one.
    pub surprise: Option<ExplorerHealth>,
    /// The run's evaluations whose probe measured this level (`metrics.csv`'s `saturated_i`; none in runs of
    /// builds older than the probe).
    pub probed: usize,
    /// The training episodes of those evaluations that found its actor dead.
    pub dead_at: Vec<usize>,
}

/// The state of a level's revision-3 surprise explorer (`docs/reference/algorithm.md` §4.1) at a checkpoint.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExplorerHealth {
    /// Executed rows Clark trains on.
    pub train_rows: usize,
    /// Held-out executed rows.
    pub held_out_rows: usize,
    /// Share of the training rows each chooser made: the explorer, uniform, the greedy fallback, `Test`.
    pub choosers: [f64; 4],
    /// Clark's error on the held-out rows (normalised units).
    pub held_out_error: f64,
    /// On sampled training states with their goals and the greedy action: the disagreement at Lewis's
    /// proposals over the Gaussian ones of the same `ε`.
    pub disagreement_ratio: f64,
    /// The entropy of `softmax(z)` over `ln d` there (1: unshaped).
    pub entropy: f64,
    /// The mean per-axis noise scale `m` there, per action dimension.
    pub mean_scale: Vec<f32>,
}

/// [`ExplorerHealth`] of a level's explorer, on [`SAMPLE_STATES`] training rows drawn from `rng`.
fn explorer_health(level: &Level, rng: &mut hacesak_env::Rng) -> Option<ExplorerHealth> {
    use rand_distr::{Distribution, StandardNormal};
    let x = level.shaped.as_ref()?;
    let rows = x.train_rows();
    let spec = x.spec();
    let (sd, ad) = (spec.state, spec.action);
    let mut choosers = [0.0f64; 4];
    for k in 0..rows.len() {
        choosers[usize::from(rows.get(k).chooser.code()).min(3)] += 1.0 / rows.len() as f64;
    }
    let n = if rows.is_empty() { 0 } else { SAMPLE_STATES };
    let (mut s, mut sg) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let r = rows.get(rng.random_range(0..rows.len()));
        s.extend_from_slice(r.s);
        sg.extend_from_slice(r.s);
        sg.extend_from_slice(r.g);
    }
    let mut a = Vec::new();
    level.nets.act(&sg, n, &mut a);
    let mut sa = Vec::with_capacity(n * (sd + ad));
    for r in 0..n {
        sa.extend_from_slice(row(&s, r, sd));
        sa.extend_from_slice(row(&a, r, ad));
    }
    let mut shaping = Vec::new();
    x.propose(&sa, n, &mut shaping);
    let (half, sigma) = (spec.half(), spec.sigma);
    let (mut a_e, mut a_g) = (a.clone(), a.clone());
    let (mut entropy, mut mean_scale) = (0.0f64, vec![0.0f32; ad]);
    for r in 0..n {
        let (m, shift) = row(&shaping, r, 2 * ad).split_at(ad);
        let p: Vec<f32> = m.iter().map(|v| v * v / ad as f32).collect();
        entropy += hacesak_hac::shaped::normalised_entropy(&p) / n as f64;
        for j in 0..ad {
            let eps: f32 = StandardNormal.sample(rng);
            let q = r * ad + j;
            let std = half[j] * sigma;
            a_e[q] = (a[q] + std * (m[j] * eps + shift[j])).clamp(spec.low[j], spec.high[j]);
            a_g[q] = (a[q] + std * eps).clamp(spec.low[j], spec.high[j]);
            mean_scale[j] += m[j] / n as f32;
        }
    }
    let mean = |v: Vec<f32>| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len().max(1) as f64;
    let (dl, dg) = (mean(x.disagreement_at(&s, &a_e, n)), mean(x.disagreement_at(&s, &a_g, n)));
    Some(ExplorerHealth {
        train_rows: rows.len(),
        held_out_rows: x.held_out_rows().len(),
        choosers,
        held_out_error: x.held_out_error().unwrap_or(f64::NAN),
        disagreement_ratio: if dg > 0.0 { dl / dg } else { f64::NAN },
        entropy: if n == 0 { f64::NAN } else { entropy },
        mean_scale,
    })
}

impl LevelHealth {
    /// Whether the actor is saturated and barely depends on its goal ([`is_dead`]).
    pub fn dead_actor(&self) -> bool {
        is_dead(self.saturated, self.goal_sensitivity)
    }
}

/// The health of one level; `seed` picks the sampled transitions.
pub fn level_health(index: usize, level: &Level, horizon: usize, seed: u64) -> LevelHealth {
    let buf = &level.buffer;
    let n = buf.len();
    let (mut r0, mut pen) = (0usize, 0usize);
    let h = horizon as f32;
    for k in 0..n {
        let t = buf.get(k);
        if t.r == 0.0 {
            r0 += 1;
        } else if index > 0 && t.terminal && (t.r + h).abs() < 1e-3 {
            pen += 1;
        }
    }
    let share = |c: usize| if n == 0 { 0.0 } else { c as f64 / n as f64 };
    let spec = level.nets.spec();
    let (mut saturated, mut goal_sensitivity, mut mean_q) = (0.0, 0.0, 0.0);
    let mut mean_action = vec![0.0f32; spec.action];
    if let Some(p) = Probe::of(level, &mut make_rng(seed, hacesak_env::streams::INSPECT, index as u64)) {
        (saturated, goal_sensitivity) = p.health(level);
        let (sg, ad, rows) = (spec.state + spec.goal, spec.action, Probe::ROWS);
        let mut qin = Vec::with_capacity(rows * (sg + ad));
        for (x, a) in p.inputs.chunks(sg).zip(p.actions.chunks(ad)) {
            qin.extend_from_slice(x);
            qin.extend_from_slice(a);
        }
        for a in p.actions.chunks(ad) {
            for (m, v) in mean_action.iter_mut().zip(a) {
                *m += v / rows as f32;
            }
        }
        let q = level.nets.q_values(&qin, rows);
        mean_q = q.iter().map(|&v| f64::from(v)).sum::<f64>() / rows as f64;
    }
    let surprise = explorer_health(level, &mut make_rng(seed, hacesak_env::streams::INSPECT, 100 + index as u64));
    LevelHealth {
        level: index,
        buffer: n,
        reward0: share(r0),
        penalty: share(pen),
        saturated,
        goal_sensitivity,
        mean_q,
        mean_action,
        surprise,
        probed: 0,
        dead_at: Vec::new(),
    }
}

/// The run's training episodes at its last checkpoint, and the health of each of its levels, bottom first.
pub fn inspect(dir: &Path) -> Result<(usize, Vec<LevelHealth>), RunError> {
    let mut t = Trainer::open(dir)?;
    let seed = t.config().seed;
    let episodes = t.train_episodes();
    // What the probe found at each evaluation, from the checkpoint's metrics rows.
    let history: Vec<(usize, Vec<usize>)> =
        (0..t.agent().levels.len()).map(|i| hacesak_runner::metrics::probe_history(t.rows(), i)).collect();
    let agent = t.agent_mut();
    let health = agent
        .levels
        .iter()
        .enumerate()
        .zip(history)
        .map(|((i, l), (probed, dead_at))| LevelHealth {
            probed,
            dead_at,
            ..level_health(i, l, l.nets.spec().q_bound as usize, seed)
        })
        .collect();
    Ok((episodes, health))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dead_actor_flag_needs_both_signs() {
        let mut h = LevelHealth {
            level: 0,
            buffer: 10,
            reward0: 0.5,
            penalty: 0.0,
            saturated: 0.99,
            goal_sensitivity: 0.001,
            mean_q: -20.0,
            mean_action: vec![1.0],
            surprise: None,
            probed: 0,
            dead_at: Vec::new(),
        };
        assert!(h.dead_actor());
        h.goal_sensitivity = 0.2;
        assert!(!h.dead_actor());
        h.goal_sensitivity = 0.001;
        h.saturated = 0.5;
        assert!(!h.dead_actor());
    }
}
