//! Hindsight-goal transitions [HAC §1.5]: a level's pending sequence of attempts toward one goal, relabelled
//! when the sequence ends.
//!
//! With `n` transitions and `m = min(G, n)`: pick `m − 1` indices uniformly with replacement from `[0, n)`, add
//! the last index `n − 1`, sort; for each picked index take its achieved goal `g′` and relabel **all** `n`
//! transitions with it: `r = 0` if the achieved goal of that transition is within the thresholds of `g′`, else
//! `−1`; terminal iff `r = 0`.

use rand::RngExt;

use hacesak_env::{Rng, goal_reached};

use crate::levels::Levels;
use crate::replay::Transition;
use crate::rows::row;

/// A level's pending attempts, stored contiguously with capacity for `H` attempts (no allocation per push once
/// warmed up).
#[derive(Debug, Clone)]
pub struct HerSequence {
    sd: usize,
    ad: usize,
    gd: usize,
    s: Vec<f32>,
    a: Vec<f32>,
    s2: Vec<f32>,
    ach: Vec<f32>,
    len: usize,
}

impl HerSequence {
    /// An empty sequence for the given dimensions, with room for `horizon` attempts.
    pub fn new(sd: usize, ad: usize, gd: usize, horizon: usize) -> Self {
        let cap = horizon.min(1024);
        Self {
            sd,
            ad,
            gd,
            s: Vec::with_capacity(cap * sd),
            a: Vec::with_capacity(cap * ad),
            s2: Vec::with_capacity(cap * sd),
            ach: Vec::with_capacity(cap * gd),
            len: 0,
        }
    }

    /// Number of pending transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no transition is pending.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets the pending transitions (keeps the storage).
    pub fn clear(&mut self) {
        self.s.clear();
        self.a.clear();
        self.s2.clear();
        self.ach.clear();
        self.len = 0;
    }

    /// Appends one attempt: start state, (hindsight) action, end state and the goal it achieved.
    pub fn push(&mut self, s: &[f32], a: &[f32], s2: &[f32], achieved: &[f32]) {
        self.s.extend_from_slice(s);
        self.a.extend_from_slice(a);
        self.s2.extend_from_slice(s2);
        self.ach.extend_from_slice(achieved);
        self.len += 1;
    }

    /// Picks the hindsight goal indices (sorted) as HAC does.
    pub fn pick_indices(n: usize, g: usize, rng: &mut Rng) -> Vec<usize> {
        if n == 0 {
            return Vec::new();
        }
        let m = g.min(n);
        let mut idx: Vec<usize> = (0..m.saturating_sub(1)).map(|_| rng.random_range(0..n)).collect();
        idx.push(n - 1);
        idx.sort_unstable();
        idx
    }

    /// Stores the relabelled transitions of the sequence into `level`'s buffer.
    pub fn finalize(&self, level: usize, her_goals: usize, thresholds: &[f32], rng: &mut Rng, levels: &mut dyn Levels) {
        let (sd, ad, gd) = (self.sd, self.ad, self.gd);
        for j in Self::pick_indices(self.len, her_goals, rng) {
            let g2 = row(&self.ach, j, gd);
            for t in 0..self.len {
                let reached = goal_reached(g2, row(&self.ach, t, gd), thresholds);
                levels.store(
                    level,
                    Transition {
                        s: row(&self.s, t, sd),
                        a: row(&self.a, t, ad),
                        r: if reached { 0.0 } else { -1.0 },
                        s2: row(&self.s2, t, sd),
                        g: g2,
                        terminal: reached,
                    },
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    #[derive(Default)]
    struct Rec(Vec<(Vec<f32>, f32, Vec<f32>, bool)>);
    impl Levels for Rec {
        fn act(&mut self, _: usize, _: &[f32], _: usize, _: &mut Vec<f32>) {}
        fn store(&mut self, _: usize, t: Transition<'_>) {
            self.0.push((t.s.to_vec(), t.r, t.g.to_vec(), t.terminal));
        }
    }

    #[test]
    fn indices_include_last_and_are_sorted() {
        let mut rng = make_rng(0, 0, 0);
        for n in 1..20 {
            let idx = HerSequence::pick_indices(n, 3, &mut rng);
            assert_eq!(idx.len(), 3.min(n));
            assert_eq!(*idx.last().unwrap(), n - 1);
            assert!(idx.windows(2).all(|w| w[0] <= w[1]));
        }
    }

    #[test]
    fn every_transition_is_relabelled_for_each_of_g_goals() {
        let mut seq = HerSequence::new(1, 1, 1, 10);
        for t in 0..5 {
            let x = t as f32;
            seq.push(&[x], &[0.0], &[x + 1.0], &[x + 1.0]);
        }
        let mut rec = Rec::default();
        let mut rng = make_rng(4, 0, 0);
        seq.finalize(0, 3, &[0.1], &mut rng, &mut rec);
        assert_eq!(rec.0.len(), 3 * 5, "G goals × all n transitions");
        for chunk in rec.0.chunks(5) {
            let g = chunk[0].2[0];
            assert!(chunk.iter().all(|c| c.2[0] == g), "one goal per block");
            for (t, c) in chunk.iter().enumerate() {
                let achieved = t as f32 + 1.0;
                let hit = (achieved - g).abs() <= 0.1;
                assert_eq!((c.1, c.3), (if hit { 0.0 } else { -1.0 }, hit));
            }
        }
        // The last block relabels with the final achieved goal.
        assert_eq!(rec.0[14].2, vec![5.0]);
        assert_eq!((rec.0[14].1, rec.0[14].3), (0.0, true));
    }
}
