//! Per-level replay buffer [HAC §1.7]: preallocated, contiguous, structure-of-arrays storage.
//!
//! - Capacity `min(T_att · H^(k−1−i) · E, 10⁷)` (see [`hac_capacity`]).
//! - Eviction: when the buffer is full and a transition arrives, the oldest `⌊capacity/6⌋` entries are dropped
//!   first (HAC's rule), implemented as moving the ring's head, so nothing is copied or allocated.
//! - Sampling: uniform with replacement.
//!
//! Storage per transition: `2·state + action + goal + 2` `f32` values (reward and terminal flag), with no
//! per-transition heap allocation and no padding.

use rand::RngExt;
use serde::{Deserialize, Serialize};

use hacesak_env::Rng;

use crate::rows::{row, row_mut};

/// HAC's replay capacity for level `i` of `k` levels with per-level horizon `h`, `g` hindsight goals and `e`
/// episodes to store: `min(T_att · h^(k−1−i) · e, 10⁷)`, `T_att = (1+g)·h` at level 0 and `(1+g)·h + ⌊h/3⌋`
/// above.
pub fn hac_capacity(i: usize, k: usize, h: usize, g: usize, e: usize) -> usize {
    hac_capacity_of(i, &vec![h; k], g, e)
}

/// [`hac_capacity`] with a horizon per level (`horizons[j]` of level `j`, bottom first): level `i` makes at most
/// `h_i · h_{i+1} ⋯ h_{k−1}` attempts an episode, so `min(T_att(h_i) · h_{i+1} ⋯ h_{k−1} · e, 10⁷)`. Equal
/// horizons give [`hac_capacity`]'s value.
pub fn hac_capacity_of(i: usize, horizons: &[usize], g: usize, e: usize) -> usize {
    let h = horizons[i];
    let t_att = if i == 0 { (1 + g) * h } else { (1 + g) * h + h / 3 };
    let above = horizons[i + 1..].iter().fold(1usize, |acc, &x| acc.saturating_mul(x));
    t_att.saturating_mul(above).saturating_mul(e).min(10_000_000)
}

/// The dimensions of one level's transitions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// State dimension.
    pub state: usize,
    /// Action dimension (primitive action at level 0, subgoal above).
    pub action: usize,
    /// Goal dimension.
    pub goal: usize,
}

/// One transition `(s, a, r, s′, g, terminal)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// State at the start of the attempt.
    pub s: &'a [f32],
    /// Action (possibly a hindsight action).
    pub a: &'a [f32],
    /// Reward: 0 if the goal was reached, −1 otherwise, −H for a penalty.
    pub r: f32,
    /// State at the end of the attempt.
    pub s2: &'a [f32],
    /// The goal the attempt was made for (hindsight's or the original).
    pub g: &'a [f32],
    /// Whether the transition is terminal (discount 0).
    pub terminal: bool,
}

/// A minibatch in structure-of-arrays layout (reused between samples).
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Rows of states.
    pub s: Vec<f32>,
    /// Rows of actions.
    pub a: Vec<f32>,
    /// Rewards, one per row: 0 if the goal was reached, −1 otherwise, −H for a penalty.
    pub r: Vec<f32>,
    /// Rows of next states.
    pub s2: Vec<f32>,
    /// Rows of goals.
    pub g: Vec<f32>,
    /// 1.0 where the transition is terminal, else 0.0.
    pub term: Vec<f32>,
    /// The number of transitions (rows) in the batch.
    pub len: usize,
}

/// A ring buffer of transitions `(s, a, r, s′, g, terminal)`.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    dims: Dims,
    cap: usize,
    head: usize,
    len: usize,
    s: Vec<f32>,
    a: Vec<f32>,
    r: Vec<f32>,
    s2: Vec<f32>,
    g: Vec<f32>,
    term: Vec<f32>,
}

impl ReplayBuffer {
    /// Allocates a buffer for `cap` transitions (at least 6, so that eviction drops at least one).
    pub fn new(dims: Dims, cap: usize) -> Self {
        let cap = cap.max(6);
        Self {
            dims,
            cap,
            head: 0,
            len: 0,
            s: vec![0.0; cap * dims.state],
            a: vec![0.0; cap * dims.action],
            r: vec![0.0; cap],
            s2: vec![0.0; cap * dims.state],
            g: vec![0.0; cap * dims.goal],
            term: vec![0.0; cap],
        }
    }

    /// The transition dimensions.
    pub fn dims(&self) -> Dims {
        self.dims
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes of transition storage per transition.
    pub fn bytes_per_transition(&self) -> usize {
        (2 * self.dims.state + self.dims.action + self.dims.goal + 2) * std::mem::size_of::<f32>()
    }

    /// Total bytes of transition storage.
    pub fn storage_bytes(&self) -> usize {
        (self.s.capacity()
            + self.a.capacity()
            + self.r.capacity()
            + self.s2.capacity()
            + self.g.capacity()
            + self.term.capacity())
            * std::mem::size_of::<f32>()
    }

    /// Adds one transition, evicting the oldest `⌊capacity/6⌋` first when full.
    pub fn push(&mut self, s: &[f32], a: &[f32], r: f32, s2: &[f32], g: &[f32], terminal: bool) {
        let d = self.dims;
        debug_assert_eq!((s.len(), a.len(), s2.len(), g.len()), (d.state, d.action, d.state, d.goal));
        if self.len >= self.cap {
            let drop = self.cap / 6;
            self.head = (self.head + drop) % self.cap;
            self.len -= drop;
        }
        let i = (self.head + self.len) % self.cap;
        row_mut(&mut self.s, i, d.state).copy_from_slice(s);
        row_mut(&mut self.a, i, d.action).copy_from_slice(a);
        self.r[i] = r;
        row_mut(&mut self.s2, i, d.state).copy_from_slice(s2);
        row_mut(&mut self.g, i, d.goal).copy_from_slice(g);
        self.term[i] = if terminal { 1.0 } else { 0.0 };
        self.len += 1;
    }

    /// The `k`-th oldest stored transition as `(s, a, r, s′, g, terminal)`.
    pub fn get(&self, k: usize) -> Transition<'_> {
        assert!(k < self.len, "index {k} out of {} stored transitions", self.len);
        let d = self.dims;
        let i = (self.head + k) % self.cap;
        Transition {
            s: row(&self.s, i, d.state),
            a: row(&self.a, i, d.action),
            r: self.r[i],
            s2: row(&self.s2, i, d.state),
            g: row(&self.g, i, d.goal),
            terminal: self.term[i] > 0.5,
        }
    }

    /// Samples `n` transitions uniformly with replacement into `out` (its vectors are reused).
    pub fn sample(&self, rng: &mut Rng, n: usize, out: &mut Batch) {
        let d = self.dims;
        for v in [&mut out.s, &mut out.a, &mut out.r, &mut out.s2, &mut out.g, &mut out.term] {
            v.clear();
        }
        out.len = n;
        if self.len == 0 {
            out.len = 0;
            return;
        }
        for _ in 0..n {
            let i = (self.head + rng.random_range(0..self.len)) % self.cap;
            out.s.extend_from_slice(row(&self.s, i, d.state));
            out.a.extend_from_slice(row(&self.a, i, d.action));
            out.r.push(self.r[i]);
            out.s2.extend_from_slice(row(&self.s2, i, d.state));
            out.g.extend_from_slice(row(&self.g, i, d.goal));
            out.term.push(self.term[i]);
        }
    }

    /// Writes the stored transitions, oldest first, as little-endian `f32` rows (for checkpoints).
    pub fn write_to(&self, w: &mut impl std::io::Write) -> std::io::Result<()> {
        let d = self.dims;
        let mut row = Vec::with_capacity(2 * d.state + d.action + d.goal + 2);
        for k in 0..self.len {
            let t = self.get(k);
            row.clear();
            row.extend_from_slice(t.s);
            row.extend_from_slice(t.a);
            row.push(t.r);
            row.extend_from_slice(t.s2);
            row.extend_from_slice(t.g);
            row.push(if t.terminal { 1.0 } else { 0.0 });
            for v in &row {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        Ok(())
    }

    /// Refills the buffer from rows written by [`ReplayBuffer::write_to`]; `bytes` must hold whole rows.
    pub fn read_from(&mut self, bytes: &[u8]) -> Result<(), ReplayError> {
        let d = self.dims;
        let row = 2 * d.state + d.action + d.goal + 2;
        if !bytes.len().is_multiple_of(row * 4) {
            return Err(ReplayError::PartRow { bytes: bytes.len(), row: row * 4 });
        }
        let n = bytes.len() / (row * 4);
        if n > self.cap {
            return Err(ReplayError::OverCapacity { rows: n, capacity: self.cap });
        }
        self.head = 0;
        self.len = 0;
        let mut vals = vec![0f32; row];
        for chunk in bytes.chunks_exact(row * 4) {
            for (v, b) in vals.iter_mut().zip(chunk.chunks_exact(4)) {
                *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
            let (s, rest) = vals.split_at(d.state);
            let (a, rest) = rest.split_at(d.action);
            let (r, rest) = rest.split_at(1);
            let (s2, rest) = rest.split_at(d.state);
            let (g, t) = rest.split_at(d.goal);
            self.push(s, a, r[0], s2, g, t[0] > 0.5);
        }
        Ok(())
    }
}

/// Why stored replay rows could not be read back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplayError {
    /// The bytes do not hold a whole number of rows.
    #[error("replay data of {bytes} bytes is not a whole number of {row}-byte rows")]
    PartRow {
        /// Bytes given.
        bytes: usize,
        /// Bytes per row.
        row: usize,
    },
    /// More rows than the buffer holds.
    #[error("replay data holds {rows} transitions, more than the capacity {capacity}")]
    OverCapacity {
        /// Rows given.
        rows: usize,
        /// The buffer's capacity.
        capacity: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    const D: Dims = Dims { state: 2, action: 1, goal: 1 };

    fn push_id(b: &mut ReplayBuffer, id: f32) {
        b.push(&[id, id], &[id], -1.0, &[id, id], &[id], false);
    }

    #[test]
    fn capacities_match_hac_examples() {
        // UR5 3-level (G = 3, E = 500, H = 10): 2,000,000 / 215,000 / 21,500.
        assert_eq!(hac_capacity(0, 3, 10, 3, 500), 2_000_000);
        assert_eq!(hac_capacity(1, 3, 10, 3, 500), 215_000);
        assert_eq!(hac_capacity(2, 3, 10, 3, 500), 21_500);
        // Ant Four Rooms 2-level (G = 2, H = 27): 1,093,500 / 45,000.
        assert_eq!(hac_capacity(0, 2, 27, 2, 500), 1_093_500);
        assert_eq!(hac_capacity(1, 2, 27, 2, 500), 45_000);
        // Ant Reacher 2-level (H = 23): 793,500 / 38,000.
        assert_eq!(hac_capacity(0, 2, 23, 2, 500), 793_500);
        assert_eq!(hac_capacity(1, 2, 23, 2, 500), 38_000);
    }

    #[test]
    fn capacities_with_a_horizon_per_level() {
        // Level 0 of [125, 8] (G = 3, E = 100): (1 + 3)·125 transitions an attempt, 8 attempts an episode.
        assert_eq!(hac_capacity_of(0, &[125, 8], 3, 100), 400_000);
        // The top level: (1 + 3)·8 + ⌊8/3⌋ = 34 an episode.
        assert_eq!(hac_capacity_of(1, &[125, 8], 3, 100), 3_400);
        // Level 1 of 3 counts only the horizons above it.
        assert_eq!(hac_capacity_of(1, &[50, 10, 4], 3, 500), (4 * 10 + 3) * 4 * 500);
        for i in 0..3 {
            assert_eq!(hac_capacity_of(i, &[10, 10, 10], 3, 500), hac_capacity(i, 3, 10, 3, 500));
        }
    }

    #[test]
    fn eviction_drops_the_oldest_sixth_when_full() {
        let mut b = ReplayBuffer::new(D, 12);
        for i in 0..12 {
            push_id(&mut b, i as f32);
        }
        assert_eq!(b.len(), 12);
        push_id(&mut b, 12.0);
        // ⌊12/6⌋ = 2 oldest (0 and 1) dropped, then 12 appended.
        assert_eq!(b.len(), 11);
        assert_eq!(b.get(0).s, &[2.0, 2.0]);
        assert_eq!(b.get(10).s, &[12.0, 12.0]);
        for i in 13..40 {
            push_id(&mut b, i as f32);
        }
        let ids: Vec<f32> = (0..b.len()).map(|k| b.get(k).a[0]).collect();
        let want: Vec<f32> = ((40 - ids.len())..40).map(|i| i as f32).collect();
        assert_eq!(ids, want, "kept entries are the newest, in order");
        assert!(b.len() <= 12 && b.len() >= 10);
    }

    #[test]
    fn sampling_is_uniform_over_stored_entries() {
        let mut b = ReplayBuffer::new(D, 100);
        for i in 0..10 {
            push_id(&mut b, i as f32);
        }
        let mut rng = make_rng(0, 0, 0);
        let mut batch = Batch::default();
        let mut counts = [0usize; 10];
        for _ in 0..100 {
            b.sample(&mut rng, 100, &mut batch);
            assert_eq!(batch.s.len(), 200);
            for &a in &batch.a {
                counts[a as usize] += 1;
            }
        }
        for c in counts {
            assert!((800..1200).contains(&c), "{counts:?}");
        }
    }

    #[test]
    fn storage_is_the_raw_payload_and_round_trips() {
        let mut b = ReplayBuffer::new(D, 1000);
        assert_eq!(b.bytes_per_transition(), (2 * 2 + 1 + 1 + 2) * 4);
        assert_eq!(b.storage_bytes(), 1000 * b.bytes_per_transition());
        for i in 0..50 {
            b.push(&[i as f32, 1.0], &[0.5], -1.0, &[2.0, 3.0], &[i as f32], i % 3 == 0);
        }
        let mut bytes = Vec::new();
        b.write_to(&mut bytes).unwrap();
        let mut c = ReplayBuffer::new(D, 1000);
        c.read_from(&bytes).unwrap();
        assert_eq!(c.len(), 50);
        for k in 0..50 {
            assert_eq!(b.get(k), c.get(k));
        }
        assert_eq!(c.read_from(&bytes[..7]), Err(ReplayError::PartRow { bytes: 7, row: 32 }));
        let mut small = ReplayBuffer::new(D, 10);
        assert_eq!(small.read_from(&bytes), Err(ReplayError::OverCapacity { rows: 50, capacity: 10 }));
    }
}
