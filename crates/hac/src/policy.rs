//! A trained hierarchy as a policy for environments someone else steps: observations in, primitive actions out.
//!
//! [`GreedyPolicy`] is [`crate::IterHac`]'s episode core in evaluation (exploration off, nothing stored), driven
//! by a caller who steps the environments: each [`GreedyPolicy::act`] first [`IterHac::observe`]s the states the
//! previous actions led to (the goal tests, the attempt counts, the step budget: the coordinator's own rules),
//! then begins a new episode where the caller said one starts or where the core's ended (the end goal reached
//! on a task that ends on it, or the step budget used), then [`IterHac::act`]s. Driven over the same
//! environments, it takes the same actions as the coordinator's evaluation (a test below checks it).

use std::sync::Arc;

use hacesak_env::Task;

use crate::coordinator::{CoordSpec, EpisodeResult, IterHac, Levels, Observed};

/// Greedy hierarchical control of `n` environments stepped by the caller.
pub struct GreedyPolicy {
    core: IterHac,
    /// Whether the environment's next observation starts an episode (no goal tests of a previous step).
    fresh: Vec<bool>,
    state_dim: usize,
    end_goal_dim: usize,
    done: Vec<EpisodeResult>,
}

impl GreedyPolicy {
    /// A policy for `n` environments of `task` with the evaluation constants `spec` (`coord_spec(.., false)`);
    /// every environment starts an episode at its first [`GreedyPolicy::act`].
    pub fn new(spec: CoordSpec, task: Arc<dyn Task>, n: usize) -> Self {
        assert!(!spec.train, "a greedy policy acts with the evaluation constants");
        let (state_dim, end_goal_dim) = (task.spec().state_dim, task.spec().end_goal_dim);
        Self {
            core: IterHac::for_task(spec, task, n, 0, 0),
            fresh: vec![true; n],
            state_dim,
            end_goal_dim,
            done: Vec::new(),
        }
    }

    /// The number of environments.
    pub fn len(&self) -> usize {
        self.core.len()
    }

    /// Whether it controls no environment.
    pub fn is_empty(&self) -> bool {
        self.core.is_empty()
    }

    /// The dimension of a primitive action.
    pub fn action_dim(&self) -> usize {
        self.core.spec().levels[0].space.dim()
    }

    /// Forgets environment `e`'s episode: its next observation starts a new one.
    pub fn reset(&mut self, e: usize) {
        self.fresh[e] = true;
    }

    /// The goal level `level` of environment `e` pursues now (the end goal at the top).
    pub fn goal(&self, level: usize, e: usize) -> &[f32] {
        self.core.goal(level, e)
    }

    /// Primitive actions (`n × action_dim`, into `actions`) for the environments' current states (`n ×
    /// state_dim`) and end goals (`n × end_goal_dim`). The states are the results of the previous actions, or
    /// an episode's first state after [`GreedyPolicy::reset`] (whose end goal the episode then pursues).
    pub fn act(&mut self, levels: &mut dyn Levels, states: &[f32], end_goals: &[f32], actions: &mut [f32]) {
        let n = self.len();
        assert_eq!(states.len(), n * self.state_dim, "one state per environment");
        assert_eq!(end_goals.len(), n * self.end_goal_dim, "one end goal per environment");
        assert_eq!(actions.len(), n * self.action_dim(), "one action per environment");
        // The step that led here, for the environments that go on (the others are not observed).
        for e in 0..n {
            self.core.set_active(e, !(self.fresh[e] || self.core.needs_reset(e)));
        }
        self.done.clear();
        self.core.observe(&Observed { states, state_dim: self.state_dim, terminated: &[] }, levels, &mut self.done);
        let gd = self.end_goal_dim;
        for e in 0..n {
            self.core.set_active(e, true);
            if self.fresh[e] || self.core.needs_reset(e) {
                self.fresh[e] = false;
                self.core.begin_episode(e, &end_goals[e * gd..(e + 1) * gd]);
            }
        }
        self.core.act(states, levels, actions);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Agent, coord_spec};
    use crate::config::HacConfig;
    use crate::coordinator::IterHac;
    use hacesak_env::{BatchEnv, Env, Rng, TaskSpec, goal_reached};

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

    /// Steer's actions, and every transition stored, flattened, in order.
    #[derive(Default)]
    struct Recording(Vec<(usize, Vec<f32>)>);

    impl Levels for Recording {
        fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
            Steer.act(level, inputs, n, out);
        }
        fn store(&mut self, level: usize, t: crate::coordinator::Transition<'_>) {
            let mut v: Vec<f32> = [t.s, t.a, t.s2, t.g].concat();
            v.extend([t.r, f32::from(u8::from(t.terminal))]);
            self.0.push((level, v));
        }
    }

    /// The core driven by a caller who steps the environments (reset, `begin_episode`, `act`, step, `observe`
    /// on the caller's states) trains as [`IterHac::step`] does: the same transitions in the same order, the same
    /// finished episodes.
    #[test]
    fn the_core_stepped_by_its_caller_trains_as_step() {
        use crate::coordinator::Observed;
        for (levels, terminate) in [(1, true), (2, true), (3, true), (2, false), (3, false)] {
            let task: Arc<dyn Task> = Arc::new(Point::new(terminate));
            let cfg = HacConfig { levels, horizon: 5, ..HacConfig::default() };
            let n = 3;
            let mut a = BatchEnv::new(task.clone(), n, 11, 7, 1).unwrap();
            let mut b = BatchEnv::new(task.clone(), n, 11, 7, 1).unwrap();
            let mut coord = IterHac::new(coord_spec(&cfg, task.spec(), true), &a, 5, 0);
            let mut core = IterHac::for_task(coord_spec(&cfg, task.spec(), true), task.clone(), n, 5, 0);
            let (mut ra, mut rb) = (Recording::default(), Recording::default());
            let (mut da, mut db) = (Vec::new(), Vec::new());
            let mut actions = vec![0.0; n * 2];
            for _ in 0..300 {
                coord.step(&mut a, &mut ra, &mut da);
                for e in 0..n {
                    if core.needs_reset(e) {
                        b.reset(e, true);
                        core.begin_episode(e, b.goal(e));
                    }
                }
                core.act(b.states(), &mut rb, &mut actions);
                b.step(&actions);
                core.observe(&Observed { states: b.states(), state_dim: 2, terminated: &[] }, &mut rb, &mut db);
            }
            assert!(da.len() >= n && !ra.0.is_empty(), "episodes ended and transitions were stored");
            assert_eq!(ra.0, rb.0, "the same transitions ({levels} levels)");
            assert_eq!(da, db, "the same episodes");
        }
    }
}
