//! What the coordinator and the hindsight relabelling ask of the levels, in a module of its own so that
//! neither depends on the other for it.

use crate::explore::Chooser;
use crate::replay::Transition;

/// One decision of a level as it was executed (`docs/reference/algorithm.md` §4.1, revision 3): recorded when its attempt
/// ended, never hindsight-relabelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutedRow<'a> {
    /// The state at which the attempt began.
    pub s: &'a [f32],
    /// The action the level emitted (level 0: the primitive action applied; above: the subgoal proposed after
    /// exploration).
    pub a: &'a [f32],
    /// The state the attempt ended in.
    pub s2: &'a [f32],
    /// The goal the level was pursuing.
    pub g: &'a [f32],
    /// Who chose the action.
    pub chooser: Chooser,
    /// The attempt was cut short by the episode's end (the child's attempt sequence had not ended on its own).
    pub truncated: bool,
}

/// What the coordinator needs from the levels: batched greedy actions and a transition store.
pub trait Levels {
    /// Greedy actions of `level` for `n` rows of `[s, g]`, written to `out` (`n × action_dim`).
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>);
    /// Stores a transition in `level`'s replay buffer.
    fn store(&mut self, level: usize, t: Transition<'_>);
    /// Lewis's proposals of `level` for `n` rows of `[s, a]` (surprise explorers only; the default proposes
    /// nothing): under revision 2 actions, or perturbations `δ ∈ [−1, 1]^d`; under revision 3 rows of `2·d`
    /// values, the per-axis noise scales `m` then the shift.
    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let _ = (level, inputs, n);
        out.clear();
    }
    /// An executed row of `level`, in training (revision 3's surprise explorer learns from them; the default
    /// ignores it).
    fn record(&mut self, level: usize, row: ExecutedRow<'_>) {
        let _ = (level, row);
    }
}
