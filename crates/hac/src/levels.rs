//! What the coordinator and the hindsight relabelling ask of the levels, in a module of its own so that
//! neither depends on the other for it.

use crate::replay::Transition;

/// What the coordinator needs from the levels: batched greedy actions and a transition store.
pub trait Levels {
    /// Greedy actions of `level` for `n` rows of `[s, g]`, written to `out` (`n × action_dim`).
    fn act(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>);
    /// Stores a transition in `level`'s replay buffer.
    fn store(&mut self, level: usize, t: Transition<'_>);
    /// Lewis's proposals of `level` for `n` rows of `[s, a]`: actions, or perturbations `δ ∈ [−1, 1]^d`
    /// (surprise explorers only; the default proposes nothing).
    fn lewis(&mut self, level: usize, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let _ = (level, inputs, n);
        out.clear();
    }
}
