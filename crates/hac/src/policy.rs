//! A trained hierarchy as a policy for environments someone else steps: observations in, primitive actions out.
//!
//! [`crate::IterHac`] owns the stepping of its [`hacesak_env::BatchEnv`]; a Gymnasium user steps the
//! environments themselves and asks only for actions. [`GreedyPolicy`] keeps, per environment, what
//! HAC's evaluation keeps (each level's goal and its attempts so far) and acts as the coordinator does in
//! evaluation: greedy at every level, a level's subgoal held until the level below reaches it, reaches a higher
//! goal, or uses its `H` attempts; the top level proposes subgoals until the episode ends. The goal tests of a
//! step are made when the state after it arrives, at the next [`GreedyPolicy::act`]. Driven over the same
//! environments, it takes the same actions as [`crate::IterHac`]'s evaluation (a test below checks it).

use std::sync::Arc;

use hacesak_env::{Task, goal_reached};

use crate::coordinator::{CoordSpec, Levels};
use crate::rows::{row, row_mut};

/// Greedy hierarchical control of `n` environments stepped by the caller.
pub struct GreedyPolicy {
    spec: CoordSpec,
    task: Arc<dyn Task>,
    n: usize,
    /// Per level, `n × goal_dim`: the goal each environment's level pursues.
    goals: Vec<Vec<f32>>,
    /// Per level, `n`: attempts made at the current goal.
    attempts: Vec<Vec<usize>>,
    /// Lowest level whose attempt sequence is still open (levels `0..=need_from` act next).
    need_from: Vec<usize>,
    /// Whether the environment's next observation starts an episode (no goal tests of a previous step).
    fresh: Vec<bool>,
    rows: Vec<f32>,
    idx: Vec<usize>,
    out: Vec<f32>,
    proj: Vec<f32>,
}

impl GreedyPolicy {
    /// A policy for `n` environments of `task` with the evaluation constants `spec` (`coord_spec(.., false)`);
    /// every environment starts an episode at its first [`GreedyPolicy::act`].
    pub fn new(spec: CoordSpec, task: Arc<dyn Task>, n: usize) -> Self {
        let k = spec.levels.len();
        assert!(k >= 1, "at least one level");
        Self {
            goals: spec.levels.iter().map(|l| vec![0.0; n * l.goal_dim]).collect(),
            attempts: vec![vec![0; n]; k],
            need_from: vec![k - 1; n],
            fresh: vec![true; n],
            rows: Vec::new(),
            idx: Vec::new(),
            out: Vec::new(),
            proj: Vec::new(),
            spec,
            task,
            n,
        }
    }

    /// The number of environments.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether it controls no environment.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The dimension of a primitive action.
    pub fn action_dim(&self) -> usize {
        self.spec.levels[0].space.dim()
    }

    /// Forgets environment `e`'s episode: its next observation starts a new one.
    pub fn reset(&mut self, e: usize) {
        self.fresh[e] = true;
    }

    /// The goal level `level` of environment `e` pursues now (the end goal at the top).
    pub fn goal(&self, level: usize, e: usize) -> &[f32] {
        let gd = self.spec.levels[level].goal_dim;
        row(&self.goals[level], e, gd)
    }

    /// Primitive actions (`n × action_dim`, into `actions`) for the environments' current states (`n ×
    /// state_dim`) and end goals (`n × end_goal_dim`). The states are the results of the previous actions, or
    /// an episode's first state after [`GreedyPolicy::reset`].
    pub fn act(&mut self, levels: &mut dyn Levels, states: &[f32], end_goals: &[f32], actions: &mut [f32]) {
        let k = self.spec.levels.len();
        let sd = self.task.spec().state_dim;
        let top_gd = self.spec.levels[k - 1].goal_dim;
        assert_eq!(states.len(), self.n * sd, "one state per environment");
        assert_eq!(end_goals.len(), self.n * top_gd, "one end goal per environment");
        assert_eq!(actions.len(), self.n * self.action_dim(), "one action per environment");
        for e in 0..self.n {
            row_mut(&mut self.goals[k - 1], e, top_gd).copy_from_slice(row(end_goals, e, top_gd));
            if self.fresh[e] {
                self.fresh[e] = false;
                self.attempts[k - 1][e] = 0;
                self.need_from[e] = k - 1;
            } else {
                self.record(e, row(states, e, sd));
            }
        }
        // Top-down, one batched policy call per level, as the coordinator's evaluation.
        for i in (0..k).rev() {
            let gd = self.spec.levels[i].goal_dim;
            self.idx.clear();
            self.rows.clear();
            for e in 0..self.n {
                if self.need_from[e] >= i {
                    self.idx.push(e);
                    self.rows.extend_from_slice(row(states, e, sd));
                    self.rows.extend_from_slice(row(&self.goals[i], e, gd));
                }
            }
            if self.idx.is_empty() {
                continue;
            }
            levels.act(i, &self.rows, self.idx.len(), &mut self.out);
            let ad = self.spec.levels[i].space.dim();
            for (r, &e) in self.idx.iter().enumerate() {
                let a = row(&self.out, r, ad);
                if i > 0 {
                    row_mut(&mut self.goals[i - 1], e, ad).copy_from_slice(a);
                    self.attempts[i - 1][e] = 0;
                } else {
                    row_mut(actions, e, ad).copy_from_slice(a);
                }
            }
        }
    }

    /// The goal tests of the step that led to `s2` and the attempt counts, bottom-up, as the coordinator's.
    fn record(&mut self, e: usize, s2: &[f32]) {
        let k = self.spec.levels.len();
        let terminate_on_goal = self.task.spec().terminate_on_goal;
        let mut highest_reached: Option<usize> = None;
        for i in 0..k {
            let l = &self.spec.levels[i];
            self.proj.resize(l.goal_dim, 0.0);
            if i == k - 1 {
                self.task.project_end(s2, &mut self.proj);
            } else {
                self.task.project_sub(s2, &mut self.proj);
            }
            let reached = goal_reached(row(&self.goals[i], e, l.goal_dim), &self.proj, &l.thresholds);
            if reached && (i < k - 1 || terminate_on_goal) {
                highest_reached = Some(i);
            }
        }
        for i in 0..k {
            self.attempts[i][e] += 1;
            let higher_reached = highest_reached.is_some_and(|m| m >= i);
            let seq_end = if i == k - 1 {
                higher_reached
            } else {
                higher_reached || self.attempts[i][e] >= self.spec.levels[i].horizon
            };
            if !seq_end {
                self.need_from[e] = i;
                return;
            }
        }
        // The top level's sequence ended (the end goal was reached): it starts again from this state.
        self.attempts[k - 1][e] = 0;
        self.need_from[e] = k - 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Agent, coord_spec};
    use crate::config::HacConfig;
    use crate::coordinator::IterHac;
    use hacesak_env::{BatchEnv, Env, Rng, TaskSpec};

    /// A point in the plane moved by its action, goals anywhere in the square.
    struct Point(TaskSpec);

    impl Point {
        fn new(terminate_on_goal: bool) -> Self {
            Point(TaskSpec {
                name: "point".into(),
                description: String::new(),
                state_dim: 2,
                action_dim: 2,
                action_low: vec![-1.0; 2],
                action_high: vec![1.0; 2],
                end_goal_dim: 2,
                end_goal_thresholds: vec![0.6; 2],
                subgoal_dim: 2,
                subgoal_thresholds: vec![0.4; 2],
                subgoal_low: vec![-5.0; 2],
                subgoal_high: vec![5.0; 2],
                max_actions: 40,
                terminate_on_goal,
            })
        }
    }

    struct PointEnv([f32; 2]);

    impl Env for PointEnv {
        fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
            use rand::RngExt;
            self.0 = [0.0, 0.0];
            state.copy_from_slice(&self.0);
            for g in goal.iter_mut() {
                *g = rng.random_range(-3.0..3.0);
            }
        }
        fn step(&mut self, a: &[f32], state: &mut [f32]) {
            self.0 = [(self.0[0] + 0.5 * a[0]).clamp(-5.0, 5.0), (self.0[1] + 0.5 * a[1]).clamp(-5.0, 5.0)];
            state.copy_from_slice(&self.0);
        }
    }

    impl Task for Point {
        fn spec(&self) -> &TaskSpec {
            &self.0
        }
        fn project_end(&self, s: &[f32], out: &mut [f32]) {
            out.copy_from_slice(s);
        }
        fn project_sub(&self, s: &[f32], out: &mut [f32]) {
            out.copy_from_slice(s);
        }
        fn new_env(&self) -> Box<dyn Env> {
            Box::new(PointEnv([0.0; 2]))
        }
    }

    /// Levels that steer toward their goal (level 0) or propose a subgoal part of the way there, off to one
    /// side (above): actions that depend on every goal and attempt count, unlike an untrained actor's, which
    /// saturate at its bounds.
    struct Steer;

    impl Levels for Steer {
        fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
            out.clear();
            for r in inputs.chunks(4).take(n) {
                let (s, g) = (&r[..2], &r[2..]);
                for d in 0..2 {
                    out.push(if level == 0 {
                        ((g[d] - s[d]) * 0.9).clamp(-1.0, 1.0)
                    } else {
                        s[d] + ((g[d] - s[d]) * 0.6).clamp(-1.5, 1.5) + 0.3 * (d as f32 - 0.5)
                    });
                }
            }
        }
        fn store(&mut self, _level: usize, _t: crate::coordinator::Transition<'_>) {}
    }

    /// The coordinator's evaluation and the policy, each over its own copy of the same environments, take the
    /// same actions step for step (compared through the states they lead to), over several episodes.
    fn same_as_evaluation(levels: usize, terminate_on_goal: bool, agent: &mut dyn Levels) {
        let task: Arc<dyn Task> = Arc::new(Point::new(terminate_on_goal));
        let cfg = HacConfig { levels, horizon: 5, ..HacConfig::default() };
        let n = 3;
        let mut a = BatchEnv::new(task.clone(), n, 11, 7, 1).unwrap();
        let mut b = BatchEnv::new(task.clone(), n, 11, 7, 1).unwrap();
        let mut coord = IterHac::new(coord_spec(&cfg, task.spec(), false), &a, 0, 0);
        let mut policy = GreedyPolicy::new(coord_spec(&cfg, task.spec(), false), task.clone(), n);
        let mut done = Vec::new();
        let mut steps = vec![0usize; n];
        let mut actions = vec![0.0; n * 2];
        let mut episodes = 0;
        let mut subgoals_differ = false;
        for e in 0..n {
            b.reset(e, false);
        }
        for _ in 0..200 {
            done.clear();
            coord.step(&mut a, agent, &mut done);
            let goals: Vec<f32> = (0..n).flat_map(|e| b.goal(e).to_vec()).collect();
            policy.act(agent, b.states(), &goals, &mut actions);
            if levels > 1 {
                subgoals_differ |= (0..n).any(|e| policy.goal(0, e) != policy.goal(levels - 1, e));
            }
            b.step(&actions);
            assert_eq!(a.states(), b.states(), "the same actions");
            for (e, steps) in steps.iter_mut().enumerate() {
                *steps += 1;
                let reached = {
                    let mut p = [0.0; 2];
                    task.project_end(b.state(e), &mut p);
                    goal_reached(b.goal(e), &p, &task.spec().end_goal_thresholds)
                };
                if *steps >= task.spec().max_actions || (terminate_on_goal && reached) {
                    assert!(done.iter().any(|d| d.env == e), "the coordinator ended episode {e} too");
                    episodes += 1;
                    *steps = 0;
                    b.reset(e, false);
                    policy.reset(e);
                }
            }
        }
        assert!(episodes >= n, "several episodes ({episodes})");
        assert!(levels == 1 || subgoals_differ, "subgoals were set");
    }

    #[test]
    fn acts_as_the_coordinators_evaluation() {
        for levels in [1, 2, 3] {
            for terminate in [true, false] {
                same_as_evaluation(levels, terminate, &mut Steer);
                let cfg = HacConfig { levels, horizon: 5, ..HacConfig::default() };
                let task = Point::new(terminate);
                same_as_evaluation(levels, terminate, &mut Agent::new(&cfg, task.spec(), 3));
            }
        }
    }
}
