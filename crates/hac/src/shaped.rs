//! The knowledge-based adversarial surprise explorer of revision 3 (`docs/reference/algorithm.md` §4.1), one per level.
//!
//! - **Executed rows** `(s, a_exec, s′, g, chooser, truncated)`, one per decision of the level, recorded when
//!   its attempt ends ([`ExecutedRow`]); never hindsight-relabelled. Each goes, by a draw of the explorer's own
//!   routing stream, to a **held-out** set with probability `held_out_fraction`, else to the training rows.
//!   Both are ring buffers ([`RowBuffer`]); only training rows are ever trained on or counted in the running
//!   statistics.
//! - **Normalisation**: Clark's and Lewis's inputs are `ŝ = (s − μ_s)/σ_s` and `â = (a − o)/b`; Clark's target
//!   is `Δ̂ = (s′ − s − μ_Δ)/σ_Δ`, with running means and standard deviations of the training rows.
//! - **Clark** is an ensemble of `K` forward models `C^k(ŝ, â) → Δ̂`, each with its own initialisation, Adam
//!   state and minibatch; each descends its mean squared error on executed training rows (truncated rows
//!   masked out).
//! - **Surprise**: the *predicted* surprise `D(s, a)` is the ensemble's disagreement, the mean over state
//!   dimensions of the variance across members; the *realised* surprise of an executed row is the ensemble
//!   mean's squared error on it, measured when it is recorded (before Clark trains on it).
//! - **Lewis** `L(ŝ, â) → z` (and, for the `scale-shift` shape, `w`) shapes the level's Gaussian noise:
//!   `a_e = clip(a + b ⊙ σ ⊙ (m(z) ⊙ ε + κ tanh(w)))`, `m(z) = sqrt(d · softmax(z))`, whose squares average 1:
//!   the total noise of the Gaussian explorer, distributed over the axes. His output layer starts at zero, so
//!   `m = 1` and no shift: before he learns the explorer *is* the Gaussian explorer, draw for draw.
//! - **One training step** ([`ShapedSurprise::train_step`]): Lewis's gradient, on a minibatch of training rows
//!   with `a = π(s, g)` (the level's current greedy action for the row's stored goal) and one `ε` per row,
//!   ascends `D(s, a_e)` through the ensemble as it is *before* this step; then each Clark takes his step on
//!   his own minibatch; then Lewis takes his. Neither sees the other's step of this iteration.
//!
//! Every training draw (the `K` minibatches, Lewis's minibatch and `ε`) comes from the explorer's training
//! stream, and the held-out routing from its routing stream (`hacesak_env::streams`); the only draw it makes
//! on the environment's stream is the acting `ε`, made by [`crate::explore`].

use hacesak_env::Rng;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::dense::{Adam, DenseNet, Tape};
use crate::explore::Chooser;
use crate::levels::ExecutedRow;
use crate::nets::NetError;
use crate::rows::{row, row_mut};

/// What Lewis shapes (`hac.surprise.shape`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// Per-axis scales of the Gaussian noise only.
    #[default]
    Scale,
    /// Per-axis scales and a bounded shift `κ tanh(w)` of the noise's mean.
    ScaleShift,
}

/// The standard deviations of the running statistics are floored at this, so that a constant dimension does
/// not divide by zero.
pub const STD_FLOOR: f32 = 1e-3;

/// Held-out rows Clark's held-out error is measured on (the most recent ones).
pub const HELD_OUT_EVAL_ROWS: usize = 4096;

/// Shapes and constants of one level's explorer.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapedSpec {
    /// State dimension.
    pub state: usize,
    /// Action dimension `d`.
    pub action: usize,
    /// Goal dimension.
    pub goal: usize,
    /// Lower action bounds.
    pub low: Vec<f32>,
    /// Upper action bounds.
    pub high: Vec<f32>,
    /// The level's noise fraction `σ`.
    pub sigma: f32,
    /// Hidden widths of Lewis and of each Clark.
    pub hidden: Vec<usize>,
    /// Clark's ensemble size `K`.
    pub ensemble: usize,
    /// Adam's learning rate, both networks.
    pub lr: f64,
    /// Minibatch of one training step.
    pub batch_size: usize,
    /// Lewis's shape.
    pub shape: Shape,
    /// `κ`, the bound of the shift in units of `σ b`.
    pub shift: f32,
    /// Lewis keeps his initial (zero) output while Clark trains.
    pub freeze_lewis: bool,
    /// Share of executed rows routed to the held-out set.
    pub held_out_fraction: f64,
    /// Training rows kept (the level's replay capacity).
    pub capacity: usize,
}

impl ShapedSpec {
    /// Half-range `b` per dimension.
    pub fn half(&self) -> Vec<f32> {
        self.low.iter().zip(&self.high).map(|(l, h)| (h - l) / 2.0).collect()
    }

    /// Centre `o` per dimension.
    pub fn centre(&self) -> Vec<f32> {
        self.low.iter().zip(&self.high).map(|(l, h)| (h + l) / 2.0).collect()
    }

    /// Held-out rows kept: `capacity × held_out_fraction`, at least 64.
    pub fn held_out_capacity(&self) -> usize {
        held_out_capacity(self.capacity, self.held_out_fraction)
    }

    /// Lewis's output width: `d`, or `2d` with a shift head.
    fn lewis_out(&self) -> usize {
        match self.shape {
            Shape::Scale => self.action,
            Shape::ScaleShift => 2 * self.action,
        }
    }
}

/// Held-out rows kept for a training capacity and a routing fraction (at least 64).
pub fn held_out_capacity(capacity: usize, fraction: f64) -> usize {
    let want = (capacity as f64 * fraction).ceil();
    if want.is_finite() && want < 64.0 { 64 } else { (want.min(usize::MAX as f64) as usize).max(64) }
}

/// Floats per stored row for these dimensions: `s, a, s′, g`, the chooser and the truncation flag.
pub fn row_floats(state: usize, action: usize, goal: usize) -> usize {
    2 * state + action + goal + 2
}

/// `m(z) = sqrt(d · softmax(z))` for one row of `z`, into `m`, and `softmax(z)` into `p`. The product `d · e_j`
/// is formed before the division by `Σ e`, so `m` is exactly `1.0` at `z = 0` whatever `d`.
pub fn scales(z: &[f32], m: &mut [f32], p: &mut [f32]) {
    let d = z.len() as f32;
    let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for (pj, zj) in p.iter_mut().zip(z) {
        *pj = (zj - max).exp();
        sum += *pj;
    }
    for (mj, pj) in m.iter_mut().zip(p.iter_mut()) {
        *mj = (d * *pj / sum).sqrt();
        *pj /= sum;
    }
}

/// The entropy of `p`, divided by `ln d` (1 for an unshaped noise, 0 for all of it on one axis; 1 when `d = 1`).
pub fn normalised_entropy(p: &[f32]) -> f64 {
    if p.len() <= 1 {
        return 1.0;
    }
    let h: f64 = p.iter().filter(|&&x| x > 0.0).map(|&x| -f64::from(x) * f64::from(x).ln()).sum();
    h / (p.len() as f64).ln()
}

/// Running mean and standard deviation per dimension (Welford, in `f64`), with the `f32` values to normalise
/// with kept up to date.
#[derive(Debug, Clone, PartialEq)]
pub struct Running {
    n: u64,
    mean: Vec<f64>,
    m2: Vec<f64>,
    mu: Vec<f32>,
    sd: Vec<f32>,
}

impl Running {
    /// Statistics of nothing yet: mean 0, std 1.
    pub fn new(d: usize) -> Self {
        Self { n: 0, mean: vec![0.0; d], m2: vec![0.0; d], mu: vec![0.0; d], sd: vec![1.0; d] }
    }

    /// Adds one observation.
    pub fn push(&mut self, x: impl Iterator<Item = f32>) {
        self.n += 1;
        let n = self.n as f64;
        for (j, v) in x.enumerate() {
            let v = f64::from(v);
            let delta = v - self.mean[j];
            self.mean[j] += delta / n;
            self.m2[j] += delta * (v - self.mean[j]);
            self.mu[j] = self.mean[j] as f32;
            self.sd[j] = ((self.m2[j] / n).sqrt() as f32).max(STD_FLOOR);
        }
    }

    /// Observations so far.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Means, as used.
    pub fn mean(&self) -> &[f32] {
        &self.mu
    }

    /// Standard deviations (floored), as used.
    pub fn std(&self) -> &[f32] {
        &self.sd
    }

    fn write(&self, out: &mut Vec<u8>) {
        put_u64(out, self.n);
        put_u64(out, self.mean.len() as u64);
        for v in self.mean.iter().chain(&self.m2) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn read(r: &mut Reader<'_>, d: usize) -> Result<Self, String> {
        let n = r.u64()?;
        if r.u64()? != d as u64 {
            return Err("running statistics of another dimension".into());
        }
        let mut s = Self::new(d);
        s.n = n;
        for j in 0..d {
            s.mean[j] = r.f64()?;
        }
        for j in 0..d {
            s.m2[j] = r.f64()?;
        }
        if s.mean.iter().chain(&s.m2).any(|v| !v.is_finite()) || s.m2.iter().any(|&v| v < 0.0) {
            return Err("running statistics that are not finite".into());
        }
        for j in 0..d {
            s.mu[j] = s.mean[j] as f32;
            s.sd[j] = if n == 0 { 1.0 } else { ((s.m2[j] / n as f64).sqrt() as f32).max(STD_FLOOR) };
        }
        Ok(s)
    }
}

/// Executed rows in a ring buffer that grows up to its capacity (nothing is allocated for rows not yet seen).
#[derive(Debug, Clone, PartialEq)]
pub struct RowBuffer {
    state: usize,
    action: usize,
    goal: usize,
    cap: usize,
    data: Vec<f32>,
    len: usize,
    next: usize,
}

impl RowBuffer {
    /// An empty buffer of `cap` rows.
    pub fn new(state: usize, action: usize, goal: usize, cap: usize) -> Self {
        Self { state, action, goal, cap: cap.max(1), data: Vec::new(), len: 0, next: 0 }
    }

    fn stride(&self) -> usize {
        row_floats(self.state, self.action, self.goal)
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds no row.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Rows it holds at most.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Adds a row, replacing the oldest when full.
    pub fn push(&mut self, r: &ExecutedRow<'_>) {
        let w = self.stride();
        let vals =
            r.s.iter()
                .chain(r.a)
                .chain(r.s2)
                .chain(r.g)
                .copied()
                .chain([f32::from(r.chooser.code()), if r.truncated { 1.0 } else { 0.0 }]);
        if self.len < self.cap {
            self.data.extend(vals);
            self.len += 1;
        } else {
            for (d, v) in row_mut(&mut self.data, self.next, w).iter_mut().zip(vals) {
                *d = v;
            }
        }
        self.next = (self.next + 1) % self.cap;
    }

    /// Row `k`, oldest first.
    pub fn get(&self, k: usize) -> ExecutedRow<'_> {
        let w = self.stride();
        let start = if self.len < self.cap { 0 } else { self.next };
        let i = (start + k) % self.cap;
        let v = row(&self.data, i, w);
        let (s, rest) = v.split_at(self.state);
        let (a, rest) = rest.split_at(self.action);
        let (s2, rest) = rest.split_at(self.state);
        let (g, rest) = rest.split_at(self.goal);
        ExecutedRow {
            s,
            a,
            s2,
            g,
            chooser: Chooser::from_code(rest[0] as u8).unwrap_or_default(),
            truncated: rest[1] > 0.5,
        }
    }

    /// Bytes its rows would take at capacity.
    pub fn capacity_bytes(&self) -> u64 {
        (self.cap as u64).saturating_mul(self.stride() as u64).saturating_mul(4)
    }

    /// The rows, oldest first, as little-endian `f32` (for checkpoints).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.len * self.stride() * 4);
        for k in 0..self.len {
            let r = self.get(k);
            for v in r.s.iter().chain(r.a).chain(r.s2).chain(r.g) {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&f32::from(r.chooser.code()).to_le_bytes());
            out.extend_from_slice(&(if r.truncated { 1.0f32 } else { 0.0 }).to_le_bytes());
        }
        out
    }

    /// Refills the buffer from [`RowBuffer::to_bytes`]; on error it is left as it was.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        let w = self.stride() * 4;
        if !bytes.len().is_multiple_of(w) {
            return Err(format!("executed rows of {} bytes are not whole {w}-byte rows", bytes.len()));
        }
        let n = bytes.len() / w;
        if n > self.cap {
            return Err(format!("{n} executed rows, more than the capacity {}", self.cap));
        }
        let data: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        if data.chunks_exact(self.stride()).any(|r| Chooser::from_code(r[r.len() - 2] as u8).is_none()) {
            return Err("an executed row with an unknown chooser".into());
        }
        self.data = data;
        self.len = n;
        self.next = n % self.cap;
        Ok(())
    }
}

/// Sums behind the explorer's metrics columns since they were last taken.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ShapedStats {
    /// Training steps summed.
    pub steps: u64,
    /// Clark's training loss (mean over members).
    pub clark_loss: f64,
    /// The disagreement at Lewis's proposals (his objective).
    pub lewis_disagreement: f64,
    /// The disagreement at the Gaussian proposals of the same states and `ε`.
    pub gauss_disagreement: f64,
    /// `softmax(z)`'s entropy over `ln d`, mean over the minibatch.
    pub entropy: f64,
    /// Realised surprise of the rows the explorer chose, and their count.
    pub surprise_explorer: (f64, u64),
    /// Realised surprise of the other rows (uniform, greedy fallback, test), and their count.
    pub surprise_other: (f64, u64),
}

/// The means of [`ShapedStats`] (NaN where nothing was summed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapedMeans {
    /// Clark's training loss.
    pub clark_loss: f64,
    /// Disagreement at Lewis's proposals.
    pub lewis_disagreement: f64,
    /// Disagreement at the Gaussian proposals.
    pub gauss_disagreement: f64,
    /// Their ratio, Lewis's over the Gaussian's.
    pub ratio: f64,
    /// Normalised entropy of `softmax(z)`.
    pub entropy: f64,
    /// Realised surprise of the explorer's rows.
    pub surprise_explorer: f64,
    /// Realised surprise of the other rows.
    pub surprise_other: f64,
}

impl ShapedStats {
    /// The means of the sums so far: per training step, per explorer row or per other row (NaN where none).
    pub fn means(&self) -> ShapedMeans {
        let per = |v: f64, n: u64| if n == 0 { f64::NAN } else { v / n as f64 };
        let (l, g) = (per(self.lewis_disagreement, self.steps), per(self.gauss_disagreement, self.steps));
        ShapedMeans {
            clark_loss: per(self.clark_loss, self.steps),
            lewis_disagreement: l,
            gauss_disagreement: g,
            ratio: if g > 0.0 { l / g } else { f64::NAN },
            entropy: per(self.entropy, self.steps),
            surprise_explorer: per(self.surprise_explorer.0, self.surprise_explorer.1),
            surprise_other: per(self.surprise_other.0, self.surprise_other.1),
        }
    }

    fn write(&self, out: &mut Vec<u8>) {
        put_u64(out, self.steps);
        for v in [self.clark_loss, self.lewis_disagreement, self.gauss_disagreement, self.entropy] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for (v, n) in [self.surprise_explorer, self.surprise_other] {
            out.extend_from_slice(&v.to_le_bytes());
            put_u64(out, n);
        }
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, String> {
        Ok(Self {
            steps: r.u64()?,
            clark_loss: r.f64()?,
            lewis_disagreement: r.f64()?,
            gauss_disagreement: r.f64()?,
            entropy: r.f64()?,
            surprise_explorer: (r.f64()?, r.u64()?),
            surprise_other: (r.f64()?, r.u64()?),
        })
    }
}

/// What Lewis needs to propose: his network and the state normalisation, frozen (to act with while the level
/// learns in the background, and inside [`ShapedSurprise::propose`]).
#[derive(Debug, Clone)]
pub struct ShapedProposer {
    lewis: DenseNet,
    s_mean: Vec<f32>,
    s_std: Vec<f32>,
    half: Vec<f32>,
    centre: Vec<f32>,
    shape: Shape,
    kappa: f32,
}

impl ShapedProposer {
    /// For `n` rows of `[s, a]` (`a` the greedy action): rows of `2d` values, the scales `m` then the shift
    /// `κ tanh(w)` (zero for the `scale` shape).
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let norm = Norm { s_mean: &self.s_mean, s_std: &self.s_std, half: &self.half, centre: &self.centre };
        propose_rows(&self.lewis, &norm, self.shape, self.kappa, inputs, n, out);
    }
}

/// The normalisation of Lewis's and Clark's inputs.
struct Norm<'a> {
    s_mean: &'a [f32],
    s_std: &'a [f32],
    half: &'a [f32],
    centre: &'a [f32],
}

/// Lewis's proposals for `n` rows of `[s, a]` (see [`ShapedProposer::propose`]).
fn propose_rows(
    lewis: &DenseNet,
    norm: &Norm<'_>,
    shape: Shape,
    kappa: f32,
    inputs: &[f32],
    n: usize,
    out: &mut Vec<f32>,
) {
    let ad = norm.half.len();
    let x = normalise_rows(inputs, n, norm.s_mean.len(), norm.s_mean, norm.s_std, norm.half, norm.centre);
    let z = lewis.forward(&x, n);
    let w = z.len() / n.max(1);
    out.clear();
    out.resize(n * 2 * ad, 0.0);
    let mut p = vec![0.0; ad];
    for r in 0..n {
        let zr = row(&z, r, w);
        let o = row_mut(out, r, 2 * ad);
        let (m, shift) = o.split_at_mut(ad);
        scales(&zr[..ad], m, &mut p);
        if shape == Shape::ScaleShift {
            for (s, wj) in shift.iter_mut().zip(&zr[ad..]) {
                *s = kappa * wj.tanh();
            }
        }
    }
}

/// Rows `[ŝ, â]` from rows `[s, a]`.
fn normalise_rows(
    inputs: &[f32],
    n: usize,
    sd: usize,
    mean: &[f32],
    std: &[f32],
    half: &[f32],
    centre: &[f32],
) -> Vec<f32> {
    let ad = half.len();
    let mut x = Vec::with_capacity(n * (sd + ad));
    for row in inputs.chunks_exact(sd + ad).take(n) {
        x.extend(row[..sd].iter().zip(mean).zip(std).map(|((v, m), s)| (v - m) / s));
        x.extend(row[sd..].iter().zip(half).zip(centre).map(|((v, b), o)| (v - o) / b));
    }
    x
}

/// Scratch buffers of a training step, kept between steps.
#[derive(Debug, Clone, Default)]
struct Work {
    lewis: Tape,
    clark: Vec<Tape>,
    d_out: Vec<f32>,
    d_in: Vec<f32>,
    grads: Vec<f32>,
    preds: Vec<Vec<f32>>,
}

/// A batched network call for `n` rows (the level's greedy actions for rows of `[s, g]` in a training step's
/// `a = π(s, g)`).
pub type Greedy<'a> = &'a dyn Fn(&[f32], usize, &mut Vec<f32>);

/// Training rows of one minibatch: `s, a, s′, g` and a mask that is 0 for rows cut short.
#[derive(Debug, Default)]
struct Drawn {
    s: Vec<f32>,
    a: Vec<f32>,
    s2: Vec<f32>,
    g: Vec<f32>,
    mask: Vec<f32>,
}

/// Clark's ensemble, Lewis and their training state, for one level.
#[derive(Debug, Clone)]
pub struct ShapedSurprise {
    spec: ShapedSpec,
    half: Vec<f32>,
    centre: Vec<f32>,
    lewis: DenseNet,
    opt_lewis: Adam,
    clarks: Vec<DenseNet>,
    opt_clarks: Vec<Adam>,
    train: RowBuffer,
    held: RowBuffer,
    states: Running,
    deltas: Running,
    route_rng: Rng,
    train_rng: Rng,
    stats: ShapedStats,
    work: Work,
}

/// Lewis's proposals for a batch of rows and the pieces of their gradient (`ShapedProposer::lewis_gradient`), each
/// `n × action` row-major but `entropy`.
struct Proposals {
    /// The noise scales `m = sqrt(d softmax(z))`.
    m: Vec<f32>,
    /// `softmax(z)`.
    p: Vec<f32>,
    /// The shifts `tanh(w)` (zero under `scale`).
    t: Vec<f32>,
    /// Whether the action lies strictly inside its bounds (else the clip holds it and its gradient is zero).
    inside: Vec<bool>,
    /// Lewis's proposals `a_e`, clipped to the bounds.
    a_e: Vec<f32>,
    /// The Gaussian proposals of the same noise, clipped.
    a_g: Vec<f32>,
    /// The sum over rows of the normalised entropy of `p`.
    entropy: f64,
}

/// The K members' predictions `Δ̂^k` for `n` rows of `x`, into `preds[k]`.
fn ensemble_forward(clarks: &[DenseNet], x: &[f32], n: usize, preds: &mut Vec<Vec<f32>>) {
    preds.resize_with(clarks.len(), Vec::new);
    for (c, p) in clarks.iter().zip(preds.iter_mut()) {
        *p = c.forward(x, n);
    }
}

/// The disagreement `D` per row: the mean over the `sd` outputs of the variance across members.
fn disagreement(preds: &[Vec<f32>], n: usize, sd: usize) -> Vec<f32> {
    let k = preds.len() as f32;
    (0..n)
        .map(|r| {
            let mut v = 0.0f32;
            for j in r * sd..(r + 1) * sd {
                let mean = preds.iter().map(|p| p[j]).sum::<f32>() / k;
                v += preds.iter().map(|p| (p[j] - mean).powi(2)).sum::<f32>() / k;
            }
            v / sd.max(1) as f32
        })
        .collect()
}

impl ShapedSurprise {
    /// Builds Lewis (output layer zero) and the `K` Clarks from `init` (Lewis first, then each Clark in turn),
    /// with the routing and training streams given.
    pub fn new(spec: ShapedSpec, init: &mut Rng, route_rng: Rng, train_rng: Rng) -> Self {
        let (sd, ad) = (spec.state, spec.action);
        let mut lewis = DenseNet::new(sd + ad, &spec.hidden, spec.lewis_out(), init);
        lewis.zero_output_layer();
        let clarks: Vec<DenseNet> =
            (0..spec.ensemble.max(1)).map(|_| DenseNet::new(sd + ad, &spec.hidden, sd, init)).collect();
        Self {
            half: spec.half(),
            centre: spec.centre(),
            opt_lewis: Adam::new(lewis.params().len()),
            opt_clarks: clarks.iter().map(|c| Adam::new(c.params().len())).collect(),
            lewis,
            clarks,
            train: RowBuffer::new(sd, ad, spec.goal, spec.capacity),
            held: RowBuffer::new(sd, ad, spec.goal, spec.held_out_capacity()),
            states: Running::new(sd),
            deltas: Running::new(sd),
            route_rng,
            train_rng,
            stats: ShapedStats::default(),
            work: Work::default(),
            spec,
        }
    }

    /// The sizes and hyperparameters this explorer was built with.
    pub fn spec(&self) -> &ShapedSpec {
        &self.spec
    }

    /// The training rows.
    pub fn train_rows(&self) -> &RowBuffer {
        &self.train
    }

    /// The held-out rows.
    pub fn held_out_rows(&self) -> &RowBuffer {
        &self.held
    }

    /// The running statistics of the training rows' states and changes of state.
    pub fn running(&self) -> (&Running, &Running) {
        (&self.states, &self.deltas)
    }

    /// Lewis's proposals (see [`ShapedProposer::propose`]).
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let norm =
            Norm { s_mean: self.states.mean(), s_std: self.states.std(), half: &self.half, centre: &self.centre };
        propose_rows(&self.lewis, &norm, self.spec.shape, self.spec.shift, inputs, n, out);
    }

    /// A frozen copy of what Lewis proposes with now.
    pub fn proposer(&self) -> ShapedProposer {
        ShapedProposer {
            lewis: self.lewis.clone(),
            s_mean: self.states.mean().to_vec(),
            s_std: self.states.std().to_vec(),
            half: self.half.clone(),
            centre: self.centre.clone(),
            shape: self.spec.shape,
            kappa: self.spec.shift,
        }
    }

    /// `[ŝ, â]` for `n` rows of `s` (`sd` each) and `a` (`ad` each).
    fn inputs(&self, s: &[f32], a: &[f32], n: usize) -> Vec<f32> {
        let (sd, ad) = (self.spec.state, self.spec.action);
        let mut x = Vec::with_capacity(n * (sd + ad));
        for r in 0..n {
            let sr = row(s, r, sd);
            x.extend(sr.iter().zip(self.states.mean()).zip(self.states.std()).map(|((v, m), d)| (v - m) / d));
            let ar = row(a, r, ad);
            x.extend(ar.iter().zip(&self.half).zip(&self.centre).map(|((v, b), o)| (v - o) / b));
        }
        x
    }

    /// `Δ̂` for `n` rows of `s` and `s′`.
    fn targets(&self, s: &[f32], s2: &[f32]) -> Vec<f32> {
        let sd = self.spec.state;
        let (m, d) = (self.deltas.mean(), self.deltas.std());
        s.iter().zip(s2).enumerate().map(|(j, (a, b))| (b - a - m[j % sd]) / d[j % sd]).collect()
    }

    /// The ensemble mean's squared error per row on rows of `s, a, s′` (mean over state dimensions).
    fn mean_errors(&self, s: &[f32], a: &[f32], s2: &[f32], n: usize) -> Vec<f32> {
        let sd = self.spec.state;
        let x = self.inputs(s, a, n);
        let t = self.targets(s, s2);
        let mut preds = Vec::new();
        ensemble_forward(&self.clarks, &x, n, &mut preds);
        let k = preds.len() as f32;
        (0..n)
            .map(|r| {
                (r * sd..(r + 1) * sd)
                    .map(|j| (preds.iter().map(|p| p[j]).sum::<f32>() / k - t[j]).powi(2))
                    .sum::<f32>()
                    / sd.max(1) as f32
            })
            .collect()
    }

    /// Records an executed row: its realised surprise is measured first (rows not cut short), then a draw of
    /// the routing stream sends it to the held-out set (probability `held_out_fraction`) or to the training
    /// rows, whose running statistics it then joins.
    pub fn record(&mut self, row: &ExecutedRow<'_>) {
        if !row.truncated {
            let e = f64::from(self.mean_errors(row.s, row.a, row.s2, 1)[0]);
            let slot = if row.chooser == Chooser::Explorer {
                &mut self.stats.surprise_explorer
            } else {
                &mut self.stats.surprise_other
            };
            slot.0 += e;
            slot.1 += 1;
        }
        if self.route_rng.random::<f64>() < self.spec.held_out_fraction {
            self.held.push(row);
            return;
        }
        self.train.push(row);
        self.states.push(row.s.iter().copied());
        if !row.truncated {
            self.deltas.push(row.s.iter().zip(row.s2).map(|(a, b)| b - a));
        }
    }

    /// Clark's error on the most recent held-out rows not cut short ([`HELD_OUT_EVAL_ROWS`] at most): the
    /// ensemble mean's squared error in normalised units, mean over rows and state dimensions (`None` without
    /// such rows).
    pub fn held_out_error(&self) -> Option<f64> {
        let (sd, ad) = (self.spec.state, self.spec.action);
        let first = self.held.len().saturating_sub(HELD_OUT_EVAL_ROWS);
        let (mut s, mut a, mut s2) = (Vec::new(), Vec::new(), Vec::new());
        for k in first..self.held.len() {
            let r = self.held.get(k);
            if !r.truncated {
                s.extend_from_slice(r.s);
                a.extend_from_slice(r.a);
                s2.extend_from_slice(r.s2);
            }
        }
        let n = s.len() / sd.max(1);
        if n == 0 || ad == 0 {
            return None;
        }
        let e = self.mean_errors(&s, &a, &s2, n);
        Some(e.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64)
    }

    /// `n` training rows drawn uniformly (with replacement) from the training stream.
    fn draw(&mut self, n: usize) -> Drawn {
        let mut d = Drawn::default();
        for _ in 0..n {
            let r = self.train.get(self.train_rng.random_range(0..self.train.len()));
            d.s.extend_from_slice(r.s);
            d.a.extend_from_slice(r.a);
            d.s2.extend_from_slice(r.s2);
            d.g.extend_from_slice(r.g);
            d.mask.push(if r.truncated { 0.0 } else { 1.0 });
        }
        d
    }

    /// One training step (see the module doc). `greedy` gives the level's current greedy actions for rows of
    /// `[s, g]`. Returns `false` without training rows (nothing drawn, nothing changed).
    pub fn train_step(&mut self, greedy: Greedy<'_>) -> Result<bool, NetError> {
        if self.train.is_empty() {
            return Ok(false);
        }
        let (sd, ad, gd) = (self.spec.state, self.spec.action, self.spec.goal);
        let b = self.spec.batch_size.min(self.train.len()).max(1);
        // Draw order: the K members' minibatches, Lewis's minibatch, then his ε.
        let clark_batches: Vec<Drawn> = (0..self.clarks.len()).map(|_| self.draw(b)).collect();
        let Drawn { s: ls, g: lg, .. } = self.draw(b);
        let eps: Vec<f32> = (0..b * ad).map(|_| StandardNormal.sample(&mut self.train_rng)).collect();
        // Lewis's gradient through the ensemble as it is before this step.
        let mut sg = Vec::with_capacity(b * (sd + gd));
        for r in 0..b {
            sg.extend_from_slice(row(&ls, r, sd));
            sg.extend_from_slice(row(&lg, r, gd));
        }
        let mut a = Vec::new();
        greedy(&sg, b, &mut a);
        let lewis_grads = self.lewis_gradient(&ls, &a, &eps, b)?;
        // Each Clark's step on his own minibatch.
        let mut loss_sum = 0.0f64;
        let mut w = std::mem::take(&mut self.work);
        w.clark.resize_with(self.clarks.len(), Tape::default);
        for (k, Drawn { s, a: a_exec, s2, mask, .. }) in clark_batches.iter().enumerate() {
            let live: f32 = mask.iter().sum();
            if live == 0.0 {
                continue;
            }
            let x = self.inputs(s, a_exec, b);
            let t = self.targets(s, s2);
            let pred = self.clarks[k].forward_train(&x, b, &mut w.clark[k]);
            let denom = live * sd as f32;
            w.d_out.clear();
            let mut se = 0.0f64;
            for (j, (p, tj)) in pred.iter().zip(&t).enumerate() {
                let e = (p - tj) * mask[j / sd];
                se += f64::from(e * e);
                w.d_out.push(2.0 * e / denom);
            }
            let loss = se / f64::from(denom);
            if !loss.is_finite() {
                self.work = w;
                return Err(NetError::NonFinite("clark"));
            }
            loss_sum += loss;
            w.grads.clear();
            w.grads.resize(self.clarks[k].params().len(), 0.0);
            self.clarks[k].backward(&x, &mut w.clark[k], &w.d_out, Some(&mut w.grads), None);
            self.opt_clarks[k].step(self.clarks[k].params_mut(), &w.grads, self.spec.lr);
        }
        self.work = w;
        if let Some(g) = lewis_grads {
            self.opt_lewis.step(self.lewis.params_mut(), &g, self.spec.lr);
        }
        self.stats.clark_loss += loss_sum / self.clarks.len() as f64;
        self.stats.steps += 1;
        Ok(true)
    }

    /// Lewis's parameter gradient of `−mean D(s, a_e)` for rows of states `s`, greedy actions `a` and noise
    /// `eps`, through the ensemble as it is (`None` when Lewis is frozen); the step's statistics (disagreement at
    /// Lewis's and at the Gaussian proposals, entropy) are summed either way.
    fn lewis_gradient(&mut self, s: &[f32], a: &[f32], eps: &[f32], n: usize) -> Result<Option<Vec<f32>>, NetError> {
        let sd = self.spec.state;
        let xl = self.inputs(s, a, n);
        let mut w = std::mem::take(&mut self.work);
        let zw = self.lewis.forward_train(&xl, n, &mut w.lewis).to_vec();
        let pr = self.proposals(&zw, a, eps, n);
        // The Gaussian proposals' disagreement, for the log.
        let xg = self.inputs(s, &pr.a_g, n);
        ensemble_forward(&self.clarks, &xg, n, &mut w.preds);
        let d_gauss = disagreement(&w.preds, n, sd);
        // Lewis's proposals through each member, kept for the backward pass.
        let xe = self.inputs(s, &pr.a_e, n);
        w.clark.resize_with(self.clarks.len(), Tape::default);
        w.preds.resize_with(self.clarks.len(), Vec::new);
        for (k, c) in self.clarks.iter().enumerate() {
            w.preds[k] = c.forward_train(&xe, n, &mut w.clark[k]).to_vec();
        }
        let d_lewis = disagreement(&w.preds, n, sd);
        let mean = |v: &[f32]| f64::from(v.iter().sum::<f32>()) / n.max(1) as f64;
        let (dl, dg) = (mean(&d_lewis), mean(&d_gauss));
        if !dl.is_finite() || !dg.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("lewis"));
        }
        self.stats.lewis_disagreement += dl;
        self.stats.gauss_disagreement += dg;
        self.stats.entropy += pr.entropy / n.max(1) as f64;
        if self.spec.freeze_lewis {
            self.work = w;
            return Ok(None);
        }
        let g_ae = self.disagreement_input_gradient(&xe, &mut w, n);
        self.shaping_backward(&pr, &g_ae, eps, n, &mut w.d_out);
        let mut grads = vec![0.0f32; self.lewis.params().len()];
        self.lewis.backward(&xl, &mut w.lewis, &w.d_out, Some(&mut grads), None);
        self.work = w;
        Ok(Some(grads))
    }

    /// Lewis's proposals for `n` rows from his outputs `zw`, the greedy actions `a` and the noise `eps`: `a_e`,
    /// the pieces of `∂â_e/∂(z, w)` (`m`, `p`, `t`, and whether the bounds leave the action free), the Gaussian
    /// proposals `a_g` of the same noise, and the sum over rows of the normalised entropy of `p`.
    fn proposals(&self, zw: &[f32], a: &[f32], eps: &[f32], n: usize) -> Proposals {
        let ad = self.spec.action;
        let sigma = self.spec.sigma;
        let kappa = self.spec.shift;
        let scale_shift = self.spec.shape == Shape::ScaleShift;
        let ow = self.spec.lewis_out();
        // a_e, its normalised form, and the pieces of ∂â_e/∂(z, w).
        let (mut m, mut p) = (vec![0.0f32; n * ad], vec![0.0f32; n * ad]);
        let mut t = vec![0.0f32; n * ad];
        let mut inside = vec![false; n * ad];
        let mut a_e = vec![0.0f32; n * ad];
        let mut a_g = vec![0.0f32; n * ad];
        let mut entropy = 0.0f64;
        for r in 0..n {
            let z = &zw[r * ow..r * ow + ad];
            scales(z, row_mut(&mut m, r, ad), row_mut(&mut p, r, ad));
            entropy += normalised_entropy(row(&p, r, ad));
            for j in 0..ad {
                let q = r * ad + j;
                let std = self.half[j] * sigma;
                t[q] = if scale_shift { zw[r * ow + ad + j].tanh() } else { 0.0 };
                let x = a[q] + std * (m[q] * eps[q] + kappa * t[q]);
                inside[q] = x > self.spec.low[j] && x < self.spec.high[j];
                a_e[q] = x.clamp(self.spec.low[j], self.spec.high[j]);
                a_g[q] = (a[q] + std * eps[q]).clamp(self.spec.low[j], self.spec.high[j]);
            }
        }
        Proposals { m, p, t, inside, a_e, a_g, entropy }
    }

    /// `∂(−mean D)/∂â_e` at the `n` rows of inputs `xe` whose member predictions and tapes `w` holds, summed
    /// over members through each one's input gradient.
    fn disagreement_input_gradient(&self, xe: &[f32], w: &mut Work, n: usize) -> Vec<f32> {
        let (sd, ad) = (self.spec.state, self.spec.action);
        let kf = self.clarks.len() as f32;
        let coef = 2.0 / (kf * sd as f32 * n as f32);
        let mut g_ae = vec![0.0f32; n * ad];
        for k in 0..self.clarks.len() {
            w.d_out.clear();
            for j in 0..n * sd {
                let mean = w.preds.iter().map(|q| q[j]).sum::<f32>() / kf;
                w.d_out.push(-coef * (w.preds[k][j] - mean));
            }
            self.clarks[k].backward(xe, &mut w.clark[k], &w.d_out, None, Some(&mut w.d_in));
            for r in 0..n {
                for j in 0..ad {
                    g_ae[r * ad + j] += w.d_in[r * (sd + ad) + sd + j];
                }
            }
        }
        g_ae
    }

    /// The gradient at Lewis's outputs (into `d_out`, `n` rows) of the loss whose gradient at his proposals
    /// `pr.a_e` is `g_ae`, for the noise `eps`.
    fn shaping_backward(&self, pr: &Proposals, g_ae: &[f32], eps: &[f32], n: usize, d_out: &mut Vec<f32>) {
        let ad = self.spec.action;
        let sigma = self.spec.sigma;
        let kappa = self.spec.shift;
        let scale_shift = self.spec.shape == Shape::ScaleShift;
        let ow = self.spec.lewis_out();
        let Proposals { m, p, t, inside, .. } = pr;
        // Through â_e = (a_e − o)/b and a_e = clip(a + bσ(m ε + κ t)): ∂â_e/∂m = σ ε, ∂â_e/∂w = σ κ (1 − t²),
        // zero where the bound holds the action; then m = sqrt(d softmax(z)): ∂L/∂z_k = (g_k m_k − p_k Σ g_j m_j)/2.
        d_out.clear();
        d_out.resize(n * ow, 0.0);
        for r in 0..n {
            let rows = r * ad..(r + 1) * ad;
            let gm: Vec<f32> = rows.clone().map(|q| if inside[q] { g_ae[q] * sigma * eps[q] } else { 0.0 }).collect();
            let mut dot = 0.0f32;
            for (g, mq) in gm.iter().zip(&m[rows.clone()]) {
                dot += g * mq;
            }
            for (j, (q, g)) in rows.zip(&gm).enumerate() {
                d_out[r * ow + j] = 0.5 * (g * m[q] - p[q] * dot);
                if scale_shift {
                    let gw = if inside[q] { g_ae[q] * sigma * kappa * (1.0 - t[q] * t[q]) } else { 0.0 };
                    d_out[r * ow + ad + j] = gw;
                }
            }
        }
    }

    /// The disagreement `D` at `n` rows of `s` and `a` (for tests and diagnostics).
    pub fn disagreement_at(&self, s: &[f32], a: &[f32], n: usize) -> Vec<f32> {
        let x = self.inputs(s, a, n);
        let mut preds = Vec::new();
        ensemble_forward(&self.clarks, &x, n, &mut preds);
        disagreement(&preds, n, self.spec.state)
    }

    /// The sums since [`Self::take_stats`] was last called (for checkpoints).
    pub fn raw_stats(&self) -> ShapedStats {
        self.stats
    }

    /// Takes the sums and resets them.
    pub fn take_stats(&mut self) -> ShapedStats {
        std::mem::take(&mut self.stats)
    }

    /// Lewis's parameters (tests, diagnostics).
    pub fn lewis_weights(&self) -> &[f32] {
        self.lewis.params()
    }

    /// Each Clark's parameters (tests, diagnostics).
    pub fn clark_weights(&self) -> Vec<&[f32]> {
        self.clarks.iter().map(|c| c.params()).collect()
    }

    /// The explorer's whole state as checkpoint sections: `[Lewis and his Adam, the Clarks and theirs, the
    /// running statistics, streams and sums, the training rows]`, and the held-out rows.
    pub fn to_bytes(&self) -> ([Vec<u8>; 4], Vec<u8>) {
        let lewis = pack(&[&self.lewis.to_bytes(), &self.opt_lewis.to_bytes()]);
        let mut parts = Vec::new();
        for (c, o) in self.clarks.iter().zip(&self.opt_clarks) {
            parts.push(c.to_bytes());
            parts.push(o.to_bytes());
        }
        let clarks = pack(&parts.iter().map(Vec::as_slice).collect::<Vec<_>>());
        let mut state = Vec::new();
        state.extend_from_slice(STATE_MAGIC);
        self.states.write(&mut state);
        self.deltas.write(&mut state);
        self.stats.write(&mut state);
        let rngs = serde_json::to_vec(&(&self.route_rng, &self.train_rng)).unwrap_or_default();
        put_u64(&mut state, rngs.len() as u64);
        state.extend_from_slice(&rngs);
        ([lewis, clarks, state, self.train.to_bytes()], self.held.to_bytes())
    }

    /// Restores what [`Self::to_bytes`] wrote; on error nothing is changed.
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4], held: &[u8]) -> Result<(), NetError> {
        let rec = |what: &str, e: &dyn std::fmt::Display| NetError::Record(format!("{what}: {e}"));
        let mut x = self.clone();
        let l = unpack(&parts[0], 2).map_err(|e| rec("Lewis", &e))?;
        x.lewis.load_bytes(l[0]).map_err(|e| rec("Lewis", &e))?;
        x.opt_lewis = Adam::from_bytes(l[1], x.lewis.params().len()).map_err(|e| rec("Lewis's Adam", &e))?;
        let k = x.clarks.len();
        let c = unpack(&parts[1], 2 * k).map_err(|e| rec("Clark's ensemble", &e))?;
        for j in 0..k {
            x.clarks[j].load_bytes(c[2 * j]).map_err(|e| rec(&format!("Clark {j}"), &e))?;
            let len = x.clarks[j].params().len();
            x.opt_clarks[j] = Adam::from_bytes(c[2 * j + 1], len).map_err(|e| rec(&format!("Clark {j}'s Adam"), &e))?;
        }
        let body =
            parts[2].strip_prefix(STATE_MAGIC.as_slice()).ok_or_else(|| rec("explorer state", &"not this format"))?;
        let mut r = Reader(body);
        let sd = x.spec.state;
        x.states = Running::read(&mut r, sd).map_err(|e| rec("explorer state", &e))?;
        x.deltas = Running::read(&mut r, sd).map_err(|e| rec("explorer state", &e))?;
        x.stats = ShapedStats::read(&mut r).map_err(|e| rec("explorer state", &e))?;
        let len = r.u64().map_err(|e| rec("explorer state", &e))?;
        let bytes = r.take(len).map_err(|e| rec("explorer state", &e))?;
        (x.route_rng, x.train_rng) = serde_json::from_slice(bytes).map_err(|e| rec("explorer streams", &e))?;
        x.train.load_bytes(&parts[3]).map_err(|e| rec("executed rows", &e))?;
        x.held.load_bytes(held).map_err(|e| rec("held-out rows", &e))?;
        *self = x;
        Ok(())
    }
}

const STATE_MAGIC: &[u8; 8] = b"HSKSHP01";

fn put_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Length-prefixed parts: their count, then each one's length and bytes.
fn pack(parts: &[&[u8]]) -> Vec<u8> {
    let mut out = Vec::new();
    put_u64(&mut out, parts.len() as u64);
    for p in parts {
        put_u64(&mut out, p.len() as u64);
        out.extend_from_slice(p);
    }
    out
}

/// The `count` parts [`pack`] wrote, every length checked against the bytes present.
fn unpack(bytes: &[u8], count: usize) -> Result<Vec<&[u8]>, String> {
    let mut r = Reader(bytes);
    let n = r.u64()?;
    if n != count as u64 {
        return Err(format!("{n} parts where {count} belong"));
    }
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let len = r.u64()?;
        out.push(r.take(len)?);
    }
    if !r.0.is_empty() {
        return Err(format!("{} bytes after the last part", r.0.len()));
    }
    Ok(out)
}

/// Reads little-endian values off a byte slice, refusing to read past its end.
struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, len: u64) -> Result<&'a [u8], String> {
        let len = usize::try_from(len).map_err(|_| "a length past the address space".to_string())?;
        if len > self.0.len() {
            return Err(format!("{len} bytes asked, {} present", self.0.len()));
        }
        let (a, b) = self.0.split_at(len);
        self.0 = b;
        Ok(a)
    }

    fn u64(&mut self) -> Result<u64, String> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }

    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    const SD: usize = 3;
    const AD: usize = 2;
    const GD: usize = 2;

    fn spec(shape: Shape) -> ShapedSpec {
        ShapedSpec {
            state: SD,
            action: AD,
            goal: GD,
            // Unequal ranges and offsets, so that a per-dimension mistake shows.
            low: vec![-1.0, -0.25],
            high: vec![1.0, 0.75],
            sigma: 0.3,
            hidden: vec![32, 32],
            ensemble: 4,
            lr: 1e-3,
            batch_size: 128,
            shape,
            shift: 1.0,
            freeze_lewis: false,
            held_out_fraction: 0.1,
            capacity: 20_000,
        }
    }

    fn explorer(shape: Shape, seed: u64) -> ShapedSurprise {
        ShapedSurprise::new(spec(shape), &mut make_rng(seed, 0, 0), make_rng(seed, 1, 0), make_rng(seed, 2, 0))
    }

    /// A fixed nonlinear system with dimensions of different scales: `s′ = s + f(s, a)`, the change 10× larger
    /// in the first dimension; the actions in the level's range.
    fn transition(rng: &mut Rng) -> ([f32; SD], [f32; AD], [f32; SD]) {
        let s = [rng.random_range(-5.0..5.0f32), rng.random_range(-1.0..1.0f32), rng.random_range(0.0..2.0f32)];
        let a = [rng.random_range(-1.0..1.0f32), rng.random_range(-0.25..0.75f32)];
        let s2 = [
            s[0] + 3.0 * (a[0] + 0.2 * s[1]).tanh(),
            s[1] + 0.3 * (2.0 * a[1] - 0.5).sin() * s[2],
            s[2] + 0.1 * a[0] * a[1],
        ];
        (s, a, s2)
    }

    fn feed(x: &mut ShapedSurprise, n: usize, seed: u64) {
        let mut rng = make_rng(seed, 9, 0);
        for j in 0..n {
            let (s, a, s2) = transition(&mut rng);
            let chooser = if j % 3 == 0 { Chooser::Uniform } else { Chooser::Explorer };
            x.record(&ExecutedRow { s: &s, a: &a, s2: &s2, g: &[0.5, -0.5], chooser, truncated: j % 50 == 7 });
        }
    }

    /// A greedy "policy" for rows of `[s, g]`: a fixed smooth function inside the range.
    fn greedy(inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        out.clear();
        for r in inputs.chunks_exact(SD + GD).take(n) {
            out.push(0.8 * (0.3 * r[0] - r[3]).tanh());
            out.push(0.25 + 0.4 * (r[1] + r[4]).tanh());
        }
    }

    #[test]
    fn m_is_one_at_zero_and_its_squares_average_one() {
        for d in 1..=40 {
            let z = vec![0.0f32; d];
            let (mut m, mut p) = (vec![0.0; d], vec![0.0; d]);
            scales(&z, &mut m, &mut p);
            assert!(m.iter().all(|&v| v == 1.0), "d = {d}: {m:?}");
            assert!((normalised_entropy(&p) - 1.0).abs() < 1e-6);
        }
        let mut rng = make_rng(1, 0, 0);
        for d in 1..=12 {
            for _ in 0..200 {
                let z: Vec<f32> = (0..d).map(|_| rng.random_range(-6.0..6.0f32)).collect();
                let (mut m, mut p) = (vec![0.0; d], vec![0.0; d]);
                scales(&z, &mut m, &mut p);
                let mean_sq = m.iter().map(|v| v * v).sum::<f32>() / d as f32;
                assert!((mean_sq - 1.0).abs() < 1e-5, "d = {d}, z = {z:?}: mean m² = {mean_sq}");
            }
        }
        // All the noise on one axis: entropy 0.
        let (mut m, mut p) = (vec![0.0; 3], vec![0.0; 3]);
        scales(&[80.0, 0.0, 0.0], &mut m, &mut p);
        assert!(normalised_entropy(&p) < 1e-3 && (m[0] - 3f32.sqrt()).abs() < 1e-5, "{m:?}");
    }

    #[test]
    fn lewis_starts_neutral_so_the_explorer_starts_as_the_gaussian_one() {
        for shape in [Shape::Scale, Shape::ScaleShift] {
            let mut x = explorer(shape, 3);
            feed(&mut x, 500, 1);
            let mut rng = make_rng(4, 0, 0);
            let inputs: Vec<f32> = (0..50 * (SD + AD)).map(|_| rng.random_range(-3.0..3.0f32)).collect();
            let mut out = Vec::new();
            x.propose(&inputs, 50, &mut out);
            assert_eq!(out.len(), 50 * 2 * AD);
            for row in out.chunks_exact(2 * AD) {
                assert_eq!(row, [1.0, 1.0, 0.0, 0.0], "{shape:?}");
            }
        }
    }

    /// The held-out rows are routed by their own draw at the configured share, never reach the training rows
    /// or the running statistics, and Clark never trains on them: a run whose held-out rows differ trains to
    /// the same weights.
    #[test]
    fn the_held_out_set_is_never_trained_on() {
        let mut x = explorer(Shape::Scale, 5);
        feed(&mut x, 4000, 2);
        let (held, train) = (x.held_out_rows().len(), x.train_rows().len());
        assert_eq!(held + train, 4000);
        assert!((300..500).contains(&held), "a share of 0.1 gives {held} of 4000");
        assert_eq!(x.running().0.count() as usize, train);
        // The same training rows with other held-out rows: identical training.
        let mut y = x.clone();
        let mut rng = make_rng(7, 0, 0);
        let mut other = RowBuffer::new(SD, AD, GD, x.held.capacity());
        for _ in 0..held {
            let (s, a, s2) = transition(&mut rng);
            other.push(&ExecutedRow {
                s: &s,
                a: &a,
                s2: &s2,
                g: &[9.0, 9.0],
                chooser: Chooser::Test,
                truncated: false,
            });
        }
        y.held = other;
        for _ in 0..30 {
            x.train_step(&greedy).unwrap();
            y.train_step(&greedy).unwrap();
        }
        assert_eq!(x.clark_weights(), y.clark_weights());
        assert_eq!(x.lewis_weights(), y.lewis_weights());
        assert_ne!(x.held_out_error(), y.held_out_error());
    }

    /// Clark's ensemble learns the dynamics: its held-out error (normalised units) falls well below its start.
    #[test]
    fn clarks_held_out_error_falls_with_training() {
        let mut x = explorer(Shape::Scale, 6);
        feed(&mut x, 6000, 3);
        let e0 = x.held_out_error().unwrap();
        for _ in 0..600 {
            x.train_step(&greedy).unwrap();
        }
        let e1 = x.held_out_error().unwrap();
        eprintln!("Clark's held-out error: {e0:.4} -> {e1:.4}");
        assert!(e1 < 0.2 * e0 && e1 < 0.2, "{e0} -> {e1}");
        let st = x.take_stats();
        assert_eq!(st.steps, 600);
        assert!(st.clark_loss > 0.0 && st.surprise_explorer.1 > 0 && st.surprise_other.1 > 0);
    }

    /// Lewis's gradient is the gradient of `−mean D(s, a_e)` (checked against central differences in every one
    /// of his output-layer parameters, both shapes, with rows at the bounds where the clip stops it).
    #[test]
    fn lewis_gradient_matches_finite_differences() {
        for shape in [Shape::Scale, Shape::ScaleShift] {
            let mut x = explorer(shape, 8);
            feed(&mut x, 2000, 4);
            for _ in 0..50 {
                x.train_step(&greedy).unwrap();
            }
            // Move Lewis off zero so that the softmax and tanh are not at their symmetric point.
            let mut rng = make_rng(11, 0, 0);
            for p in x.lewis.params_mut() {
                *p += rng.random_range(-0.3..0.3f32);
            }
            let n = 64;
            let mut s = Vec::new();
            let mut a = Vec::new();
            for _ in 0..n {
                let (sr, ar, _) = transition(&mut rng);
                s.extend(sr);
                a.extend(ar);
            }
            let eps: Vec<f32> = (0..n * AD).map(|_| StandardNormal.sample(&mut rng)).collect();
            let grads = x.clone().lewis_gradient(&s, &a, &eps, n).unwrap().unwrap();
            let objective = |y: &ShapedSurprise| -> f64 {
                let mut y = y.clone();
                let before = y.stats.lewis_disagreement;
                y.spec.freeze_lewis = true;
                y.lewis_gradient(&s, &a, &eps, n).unwrap();
                -(y.stats.lewis_disagreement - before)
            };
            let out_layer = DenseNet::param_count(&x.lewis.sizes()[..x.lewis.sizes().len() - 1]);
            let scale = grads[out_layer..].iter().fold(0.0f32, |m, g| m.max(g.abs())) as f64;
            assert!(scale > 1e-6, "{shape:?}: Lewis's gradient is {scale} at most");
            let mut worst = 0.0f64;
            for (j, g) in grads.iter().enumerate().skip(out_layer) {
                let h = 1e-2f32;
                let (mut up, mut down) = (x.clone(), x.clone());
                up.lewis.params_mut()[j] += h;
                down.lewis.params_mut()[j] -= h;
                let fd = (objective(&up) - objective(&down)) / (2.0 * f64::from(h));
                // Relative to the gradient's scale: f32 differences of small entries are noise.
                worst = worst.max((fd - f64::from(*g)).abs() / scale);
            }
            let n_out = x.lewis.params().len() - out_layer;
            eprintln!("{shape:?}: {n_out} output-layer parameters, worst error {worst:.4} of the largest gradient");
            assert!(worst < 0.03, "{shape:?}: worst error {worst} of the gradient's scale {scale}");
        }
    }

    /// Against a fixed trained ensemble, a few hundred Lewis steps make his proposals reach a higher
    /// disagreement than the Gaussian ones of the same states and `ε`.
    #[test]
    fn lewis_beats_gaussian_noise_against_a_fixed_trained_clark() {
        for shape in [Shape::Scale, Shape::ScaleShift] {
            let mut x = explorer(shape, 9);
            feed(&mut x, 3000, 5);
            // Clark trained with Lewis at his start (the Gaussian explorer), then fixed.
            x.spec.freeze_lewis = true;
            for _ in 0..300 {
                x.train_step(&greedy).unwrap();
            }
            x.spec.freeze_lewis = false;
            let clarks: Vec<Vec<f32>> = x.clark_weights().into_iter().map(<[f32]>::to_vec).collect();
            x.take_stats();
            let ratio = |x: &mut ShapedSurprise| {
                let st = x.take_stats();
                st.lewis_disagreement / st.gauss_disagreement
            };
            // Lewis alone: his gradient steps only, the ensemble fixed.
            let mut first = f64::NAN;
            for step in 0..400 {
                let (sd, ad, gd) = (SD, AD, GD);
                let b = 128;
                let Drawn { s, g, .. } = x.draw(b);
                let eps: Vec<f32> = (0..b * ad).map(|_| StandardNormal.sample(&mut x.train_rng)).collect();
                let mut sg = Vec::new();
                for r in 0..b {
                    sg.extend_from_slice(&s[r * sd..(r + 1) * sd]);
                    sg.extend_from_slice(&g[r * gd..(r + 1) * gd]);
                }
                let mut a = Vec::new();
                greedy(&sg, b, &mut a);
                let grads = x.lewis_gradient(&s, &a, &eps, b).unwrap().unwrap();
                x.opt_lewis.step(x.lewis.params_mut(), &grads, x.spec.lr);
                if step == 0 || step == 349 {
                    first = if step == 0 { ratio(&mut x) } else { first };
                    x.take_stats();
                }
            }
            let last = ratio(&mut x);
            let now: Vec<Vec<f32>> = x.clark_weights().into_iter().map(<[f32]>::to_vec).collect();
            assert_eq!(now, clarks, "Lewis's steps leave the ensemble as it was");
            eprintln!(
                "{shape:?}: disagreement ratio Lewis / Gaussian {first:.3} at the start, {last:.3} over the last steps"
            );
            assert!((first - 1.0).abs() < 0.01, "{shape:?}: Lewis starts as the Gaussian explorer: {first}");
            assert!(last > 1.02, "{shape:?}: ratio {last}");
        }
    }

    /// One training step: Lewis's update is computed through the ensemble as it was before the step (equal to
    /// Lewis's gradient alone on a copy whose Clarks never step), and each Clark's update is the one it takes
    /// alone (Lewis's path adds nothing to it).
    #[test]
    fn neither_network_sees_the_others_step() {
        let mut x = explorer(Shape::ScaleShift, 12);
        feed(&mut x, 2000, 6);
        for _ in 0..20 {
            x.train_step(&greedy).unwrap();
        }
        // Reproduce one step by hand on a copy, from the same draws.
        let mut y = x.clone();
        x.train_step(&greedy).unwrap();
        let b = y.spec.batch_size.min(y.train.len());
        let batches: Vec<Drawn> = (0..y.clarks.len()).map(|_| y.draw(b)).collect();
        let Drawn { s: ls, g: lg, .. } = y.draw(b);
        let eps: Vec<f32> = (0..b * AD).map(|_| StandardNormal.sample(&mut y.train_rng)).collect();
        let mut sg = Vec::new();
        for r in 0..b {
            sg.extend_from_slice(&ls[r * SD..(r + 1) * SD]);
            sg.extend_from_slice(&lg[r * GD..(r + 1) * GD]);
        }
        let mut a = Vec::new();
        greedy(&sg, b, &mut a);
        let grads = y.lewis_gradient(&ls, &a, &eps, b).unwrap().unwrap();
        y.opt_lewis.step(y.lewis.params_mut(), &grads, y.spec.lr);
        assert_eq!(x.lewis_weights(), y.lewis_weights(), "Lewis stepped through the ensemble as it was");
        // Each Clark alone on his minibatch (a fresh explorer's Lewis would change nothing here).
        let mut z = y.clone();
        z.lewis.zero_output_layer();
        for (k, Drawn { s, a: a_exec, s2, mask, .. }) in batches.iter().enumerate() {
            let xin = z.inputs(s, a_exec, b);
            let t = z.targets(s, s2);
            let mut tape = Tape::default();
            let pred = z.clarks[k].forward_train(&xin, b, &mut tape).to_vec();
            let live: f32 = mask.iter().sum();
            let d: Vec<f32> = pred
                .iter()
                .zip(&t)
                .enumerate()
                .map(|(j, (p, t))| 2.0 * (p - t) * mask[j / SD] / (live * SD as f32))
                .collect();
            let mut g = vec![0.0; z.clarks[k].params().len()];
            z.clarks[k].backward(&xin, &mut tape, &d, Some(&mut g), None);
            z.opt_clarks[k].step(z.clarks[k].params_mut(), &g, z.spec.lr);
        }
        assert_eq!(x.clark_weights(), z.clark_weights(), "each Clark took his own step only");
    }

    #[test]
    fn frozen_lewis_keeps_his_output_while_clark_trains() {
        let mut s = spec(Shape::ScaleShift);
        s.freeze_lewis = true;
        let mut x = ShapedSurprise::new(s, &mut make_rng(1, 0, 0), make_rng(1, 1, 0), make_rng(1, 2, 0));
        feed(&mut x, 1000, 7);
        let (l0, c0) = (x.lewis_weights().to_vec(), x.clark_weights().concat());
        for _ in 0..20 {
            x.train_step(&greedy).unwrap();
        }
        assert_eq!(x.lewis_weights(), &l0[..]);
        assert_ne!(x.clark_weights().concat(), c0);
        let m = x.take_stats().means();
        assert!((m.ratio - 1.0).abs() < 1e-9 && (m.entropy - 1.0).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn state_round_trips_and_damage_is_refused() {
        let mut x = explorer(Shape::ScaleShift, 13);
        feed(&mut x, 1500, 8);
        for _ in 0..10 {
            x.train_step(&greedy).unwrap();
        }
        let (parts, held) = x.to_bytes();
        let mut y = explorer(Shape::ScaleShift, 99);
        y.load_bytes(&parts, &held).unwrap();
        assert_eq!(y.lewis_weights(), x.lewis_weights());
        assert_eq!(y.raw_stats(), x.raw_stats());
        // Resumed, both go on identically (streams, Adam moments, rows and statistics restored).
        for _ in 0..5 {
            x.train_step(&greedy).unwrap();
            y.train_step(&greedy).unwrap();
        }
        feed(&mut x, 10, 9);
        feed(&mut y, 10, 9);
        assert_eq!(x.to_bytes(), y.to_bytes());
        let before = y.to_bytes();
        for k in 0..4 {
            let mut bad = parts.clone();
            bad[k].truncate(bad[k].len() / 2 + 1);
            assert!(y.load_bytes(&bad, &held).is_err(), "section {k} cut short");
            assert_eq!(y.to_bytes(), before, "a refused load changes nothing");
        }
        let mut bad = parts.clone();
        bad[0][8..16].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(y.load_bytes(&bad, &held).is_err(), "a length past the bytes present");
        assert!(y.load_bytes(&parts, &held[..held.len() - 3]).is_err(), "held-out rows cut mid-row");
    }
}
