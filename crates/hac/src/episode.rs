//! The episode rules of a task, in one place: HAC's reward (0 where the end goal is reached, else −1), the end of
//! an episode (the end goal reached where the task ends on it, the task's own end, the step budget), and what a
//! finished episode reports ([`EpisodeResult`], with the task's own measures). [`crate::IterHac`] applies them
//! to the environments it coordinates; the Python vector environment applies them to environments stepped with
//! the caller's actions.

use hacesak_env::{TaskMetrics, TaskSpec};

/// What one finished episode looked like.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    /// The environment index.
    pub env: usize,
    /// HAC's success: the end goal was reached at some step.
    pub success_hac: bool,
    /// The report's success: `‖proj_end(s_T) − g‖₂ ≤ 0.5` at the final step.
    pub success_final_l2: bool,
    /// The task's own success (HAC's where the task has no other definition).
    pub success_task: bool,
    /// The task's own return (the end-goal return where the task has no other).
    pub task_return: f64,
    /// The task's own headline measure ([`hacesak_env::TaskMetrics::measure`]), where it has one.
    pub task_measure: Option<f64>,
    /// Primitive steps taken.
    pub steps: usize,
    /// Sum over primitive steps of the end-goal reward (0 when reached, else −1).
    pub ret: f32,
}

/// The constants of a task's episode rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRules {
    /// The step budget of an episode.
    pub max_actions: usize,
    /// Whether reaching the end goal ends the episode.
    pub terminate_on_goal: bool,
}

/// One environment's episode so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpisodeTally {
    /// Primitive steps taken.
    pub steps: usize,
    /// Sum of the rewards.
    pub ret: f32,
    /// Whether the end goal was reached at some step.
    pub success: bool,
}

/// What one step meant under the episode rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEnd {
    /// HAC's reward of the step: 0 when the end goal is reached, else −1.
    pub reward: f32,
    /// Whether the episode ended in the task's terms: its end goal reached where that ends it, or its own end.
    pub terminated: bool,
    /// Whether the step budget ended the episode (and it did not end otherwise).
    pub truncated: bool,
    /// Whether the step budget is used or the task ended the episode itself: what cuts every level's attempt
    /// sequence short in the hierarchy.
    pub over: bool,
}

impl EpisodeRules {
    /// The rules of the task `spec`.
    pub fn new(spec: &TaskSpec) -> Self {
        Self { max_actions: spec.max_actions, terminate_on_goal: spec.terminate_on_goal }
    }

    /// Counts one step into `tally`: `end_reached` whether the new state reaches the end goal, `task_ended`
    /// whether the task ended the episode itself ([`hacesak_env::Env::terminated`]).
    pub fn step(&self, tally: &mut EpisodeTally, end_reached: bool, task_ended: bool) -> StepEnd {
        tally.steps += 1;
        let reward = if end_reached { 0.0 } else { -1.0 };
        tally.ret += reward;
        tally.success |= end_reached;
        let out_of_steps = tally.steps >= self.max_actions;
        let terminated = (self.terminate_on_goal && end_reached) || task_ended;
        StepEnd { reward, terminated, truncated: !terminated && out_of_steps, over: out_of_steps || task_ended }
    }
}

impl EpisodeRules {
    /// What a vector environment stepped by another algorithm reports of the task's own measures when an
    /// episode ends (the Python package's `task_success` and `task_return`): the task's own where it has them;
    /// otherwise the goal test of the last step (`reached_now`) and NaN, no return of the task's own. (HAC's
    /// result, [`EpisodeTally::result`], counts success at any step and the end-goal return instead.)
    pub fn reported_task_measures(own: Option<TaskMetrics>, reached_now: bool) -> (bool, f64) {
        own.map_or((reached_now, f64::NAN), |m| (m.success, m.ret))
    }
}

impl EpisodeTally {
    /// The finished episode of environment `env`: `final_dist` the distance `‖proj_end(s_T) − g‖₂` of its last
    /// state to the end goal, `own` the task's own measures where it has them.
    pub fn result(&self, env: usize, final_dist: f32, own: Option<TaskMetrics>) -> EpisodeResult {
        EpisodeResult {
            env,
            success_hac: self.success,
            success_final_l2: final_dist <= 0.5,
            success_task: own.map_or(self.success, |m| m.success),
            task_return: own.map_or(f64::from(self.ret), |m| m.ret),
            task_measure: own.map(|m| m.measure),
            steps: self.steps,
            ret: self.ret,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vector_env_reports_the_tasks_own_measures_or_the_last_goal_test() {
        let own = TaskMetrics { success: false, ret: -3.5, measure: 0.5 };
        assert_eq!(EpisodeRules::reported_task_measures(Some(own), true), (false, -3.5));
        let (success, ret) = EpisodeRules::reported_task_measures(None, true);
        assert!(success && ret.is_nan());
        assert!(!EpisodeRules::reported_task_measures(None, false).0);
    }
}
