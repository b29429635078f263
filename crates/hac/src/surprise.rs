//! The knowledge-based adversarial surprise explorer of one level (`docs/reference/algorithm.md` §4, seed Alg. 3).
//!
//! - *Clark* `C(s, a) → ŝ′ − s` predicts the change of state the level's action causes (level 0: one primitive
//!   step; above: one subgoal attempt).
//! - *Lewis* `L(s, a)` proposes the exploratory action itself (`hac.surprise.output = action`, the default;
//!   Alg. 3 line 4): `a_e = b ⊙ tanh(z) + o` over the level's whole range, scaled like the actor, from an
//!   initialisation whose outputs already spread over the range (its output layer is drawn like a hidden
//!   layer's, times [`LEWIS_OUTPUT_BOUND`], not near zero like a DDPG actor's). With `output = perturbation`
//!   (revision 1's explorer, kept as an ablation) it proposes `δ ∈ [−1, 1]^d` and `a_e = clip(a + σ b ⊙ δ)`.
//! - One training step on a minibatch `(S, A, S′)` of the level's replay buffer (Alg. 3 lines 3–9), for
//!   `output = action`: one pass `A_e = L(S, A)`, `R = MSE(C(S, A_e), S′ − S)`; from it Clark's gradient to
//!   **decrease** `R` with `A_e` held fixed, and Lewis's to **increase** `R`, flowing **through Clark**; then
//!   both Adam steps, so neither sees the other's step of this iteration. With `output = perturbation` the
//!   step is revision 1's: Clark steps first, then Lewis through the stepped Clark. Unlike the report's public
//!   code, Lewis's loss is not detached: Lewis learns, and the tests check that its weights move and that its
//!   proposals surprise Clark more than chance (uniform actions, or random perturbations of the same size).
//! - Both networks are [`crate::dense`] networks with TensorFlow's Adam, as the DDPG networks are. Up to this
//!   change they ran on burn's autodiff with burn's Adam (ε = 10⁻⁵, placed differently); a test keeps that
//!   implementation and checks the native one against it on the same weights and batches.

use hacesak_env::Rng;
use serde::{Deserialize, Serialize};

use crate::dense::{Adam, DenseNet, Tape};
use crate::nets::{NetError, Restored};
use crate::replay::Batch;
use crate::rows::row;

/// Shapes and constants of a surprise explorer.
#[derive(Debug, Clone, PartialEq)]
pub struct SurpriseSpec {
    /// State dimension.
    pub state: usize,
    /// Action dimension.
    pub action: usize,
    /// Lower action bounds.
    pub low: Vec<f32>,
    /// Upper action bounds.
    pub high: Vec<f32>,
    /// `σ b` per dimension: the largest perturbation Lewis can propose.
    pub scale: Vec<f32>,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Which actions Clark is trained on.
    pub clark_on: ClarkActions,
    /// What Lewis proposes: the action itself, or a perturbation of the greedy one.
    pub output: SurpriseOutput,
}

/// Lewis's output layer is drawn from `U(±LEWIS_OUTPUT_BOUND / √fan_in)` when it proposes actions, so that
/// its proposals spread over the level's range from the start (`docs/reference/algorithm.md` §4; measured in the test
/// `lewis_proposals_spread_over_the_range_from_the_start`).
pub const LEWIS_OUTPUT_BOUND: f32 = 10.0;

/// What Lewis proposes (`hac.surprise.output`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SurpriseOutput {
    /// The exploratory action itself, over the level's whole range (revision 2; the default).
    #[default]
    Action,
    /// A bounded perturbation `a + σ b ⊙ δ` of the greedy action (revision 1; an ablation).
    Perturbation,
}

/// The actions Clark's training step pairs with each state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClarkActions {
    /// Lewis's perturbed actions `A_e`, against the next state the stored action produced, as
    /// `docs/reference/algorithm.md` §4 specifies (the default). Clark then learns to undo Lewis.
    #[default]
    Perturbed,
    /// The stored (executed) actions: Clark is a plain forward model and Lewis seeks the perturbations that
    /// model is most wrong about. A departure from the specification, offered to study the joint game.
    Executed,
}

/// Means of the surprise explorer's training statistics since they were last taken.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurpriseStats {
    /// Clark's loss on its training minibatches (with Lewis's perturbed actions).
    pub clark_loss: f64,
    /// Lewis's objective `R` (Clark's error under Lewis's perturbations), which Lewis maximises.
    pub lewis_objective: f64,
    /// Steps averaged.
    pub steps: usize,
}

/// Lewis and Clark of one level, with their optimisers.
#[derive(Debug, Clone)]
pub struct Surprise {
    spec: SurpriseSpec,
    lewis: DenseNet,
    clark: DenseNet,
    opt_lewis: Adam,
    opt_clark: Adam,
    stats: SurpriseStats,
    work: Work,
}

/// Scratch buffers of a training step, kept between steps.
#[derive(Debug, Clone, Default)]
struct Work {
    lewis: Tape,
    clark: Tape,
    d_out: Vec<f32>,
    d_in: Vec<f32>,
    grads_lewis: Vec<f32>,
    grads_clark: Vec<f32>,
}

/// A frozen copy of Lewis (see [`Surprise::lewis_copy`]).
#[derive(Debug, Clone)]
pub struct LewisCopy {
    net: DenseNet,
    /// For proposals of actions: the half-range `b` and the centre `o` of the level's range.
    range: Option<(Vec<f32>, Vec<f32>)>,
}

impl LewisCopy {
    /// Proposals for `n` rows of `[s, a]`, as [`Surprise::propose`].
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        *out = self.net.forward(inputs, n);
        match &self.range {
            Some((half, centre)) => {
                let ad = half.len();
                for (j, v) in out.iter_mut().enumerate() {
                    *v = half[j % ad] * v.tanh() + centre[j % ad];
                }
            }
            None => out.iter_mut().for_each(|v| *v = v.tanh()),
        }
    }
}

/// Rows `[s, a]` of a minibatch.
fn state_action(b: &Batch, sd: usize, ad: usize, actions: &[f32]) -> Vec<f32> {
    let mut v = Vec::with_capacity(b.len * (sd + ad));
    for r in 0..b.len {
        v.extend_from_slice(row(&b.s, r, sd));
        v.extend_from_slice(row(actions, r, ad));
    }
    v
}

/// `mean (pred − target)²` over every entry, and its gradient with respect to `pred` into `d` (times `sign`).
fn mse(pred: &[f32], target: &[f32], sign: f32, d: &mut Vec<f32>) -> f32 {
    let m = pred.len().max(1) as f32;
    d.clear();
    let mut se = 0.0f64;
    for (p, t) in pred.iter().zip(target) {
        let e = p - t;
        se += f64::from(e * e);
        d.push(sign * 2.0 * e / m);
    }
    (se / f64::from(m)) as f32
}

impl Surprise {
    /// Builds both networks, initialised from `rng` as HAC initialises its own (Lewis first, then Clark).
    pub fn new(spec: SurpriseSpec, rng: &mut Rng) -> Self {
        let (sd, ad) = (spec.state, spec.action);
        let bound = (spec.output == SurpriseOutput::Action).then_some(LEWIS_OUTPUT_BOUND);
        let lewis = DenseNet::with_output_bound(sd + ad, &spec.hidden, ad, bound, rng);
        let clark = DenseNet::new(sd + ad, &spec.hidden, sd, rng);
        Self {
            opt_lewis: Adam::new(lewis.params().len()),
            opt_clark: Adam::new(clark.params().len()),
            lewis,
            clark,
            spec,
            stats: SurpriseStats::default(),
            work: Work::default(),
        }
    }

    /// The sizes and hyperparameters this explorer was built with.
    pub fn spec(&self) -> &SurpriseSpec {
        &self.spec
    }

    /// Lewis's proposals for `n` rows of `[s, a]`: actions `b ⊙ tanh(z) + o` in the level's range
    /// (`output = action`), or perturbations `δ = tanh(z) ∈ [−1, 1]^d` (`output = perturbation`).
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        *out = self.lewis.forward(inputs, n);
        match self.spec.output {
            SurpriseOutput::Action => {
                let (half, centre) = self.range();
                let ad = half.len();
                for (j, v) in out.iter_mut().enumerate() {
                    *v = half[j % ad] * v.tanh() + centre[j % ad];
                }
            }
            SurpriseOutput::Perturbation => out.iter_mut().for_each(|v| *v = v.tanh()),
        }
    }

    /// The half-range `b` and centre `o` of the level's range, per dimension.
    fn range(&self) -> (Vec<f32>, Vec<f32>) {
        let s = &self.spec;
        let half = s.low.iter().zip(&s.high).map(|(l, h)| (h - l) / 2.0).collect();
        let centre = s.low.iter().zip(&s.high).map(|(l, h)| (h + l) / 2.0).collect();
        (half, centre)
    }

    /// A frozen copy of Lewis as it is now, to propose with while this level learns.
    pub fn lewis_copy(&self) -> LewisCopy {
        let range = (self.spec.output == SurpriseOutput::Action).then(|| self.range());
        LewisCopy { net: self.lewis.clone(), range }
    }

    /// The exploratory actions for rows of greedy actions and Lewis's proposals: the proposals themselves
    /// (`output = action`), or `clip(a + σ b ⊙ δ)`.
    pub fn apply(&self, actions: &[f32], delta: &[f32]) -> Vec<f32> {
        let ad = self.spec.action;
        let s = &self.spec;
        actions
            .iter()
            .zip(delta)
            .enumerate()
            .map(|(j, (a, d))| {
                let k = j % ad;
                let x = if s.output == SurpriseOutput::Action { *d } else { a + s.scale[k] * d };
                x.clamp(s.low[k], s.high[k])
            })
            .collect()
    }

    /// Clark's mean squared error predicting `s′ − s` from `(s, actions)` for the rows of `b`.
    pub fn clark_error(&self, b: &Batch, actions: &[f32]) -> f32 {
        let (sd, ad) = (self.spec.state, self.spec.action);
        let pred = self.clark.forward(&state_action(b, sd, ad, actions), b.len);
        let se: f32 = (0..b.len * sd).map(|j| (pred[j] - (b.s2[j] - b.s[j])).powi(2)).sum();
        se / (b.len * sd).max(1) as f32
    }

    /// Lewis's perturbed actions for the rows of `b`.
    pub fn perturbed(&self, b: &Batch) -> Vec<f32> {
        let (sd, ad) = (self.spec.state, self.spec.action);
        let mut delta = Vec::new();
        self.propose(&state_action(b, sd, ad, &b.a), b.len, &mut delta);
        self.apply(&b.a, &delta)
    }

    /// One training step (see the module doc); returns `(Clark's loss, Lewis's objective)`.
    pub fn train_step(&mut self, b: &Batch) -> Result<(f32, f32), NetError> {
        let (clark_loss, objective) = match self.spec.output {
            SurpriseOutput::Action => self.joint_step(b)?,
            SurpriseOutput::Perturbation => {
                let c = self.clark_step(b)?;
                (c, self.lewis_step(b)?)
            }
        };
        self.stats.clark_loss += f64::from(clark_loss);
        self.stats.lewis_objective += f64::from(objective);
        self.stats.steps += 1;
        Ok((clark_loss, objective))
    }

    fn target(b: &Batch) -> Vec<f32> {
        b.s2.iter().zip(&b.s).map(|(s2, s)| s2 - s).collect()
    }

    /// Clark's step: decrease `R` with Lewis's perturbed actions held fixed; returns Clark's loss.
    pub fn clark_step(&mut self, b: &Batch) -> Result<f32, NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let target = Self::target(b);
        // A_e held fixed (computed without gradients), or the executed actions.
        let a_e = match self.spec.clark_on {
            ClarkActions::Perturbed => self.perturbed(b),
            ClarkActions::Executed => b.a.clone(),
        };
        let mut w = std::mem::take(&mut self.work);
        let x = state_action(b, sd, ad, &a_e);
        let pred = self.clark.forward_train(&x, n, &mut w.clark);
        let loss = mse(pred, &target, 1.0, &mut w.d_out);
        if !loss.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("clark"));
        }
        w.grads_clark.clear();
        w.grads_clark.resize(self.clark.params().len(), 0.0);
        self.clark.backward(&x, &mut w.clark, &w.d_out, Some(&mut w.grads_clark), None);
        self.opt_clark.step(self.clark.params_mut(), &w.grads_clark, self.spec.lr);
        self.work = w;
        Ok(loss)
    }

    /// Lewis's actions `A_e` for the rows `sa = [S, A]` of a minibatch, through a training pass of Lewis kept
    /// in `tape`, with `∂A_e/∂z` per entry (`z` Lewis's output) for the backward pass.
    fn lewis_forward(&self, sa: &[f32], b: &Batch, tape: &mut Tape) -> (Vec<f32>, Vec<f32>) {
        let ad = self.spec.action;
        let z = self.lewis.forward_train(sa, b.len, tape);
        let (mut a_e, mut dz) = (Vec::with_capacity(z.len()), Vec::with_capacity(z.len()));
        match self.spec.output {
            SurpriseOutput::Action => {
                let (half, centre) = self.range();
                for (j, z) in z.iter().enumerate() {
                    let t = z.tanh();
                    a_e.push(half[j % ad] * t + centre[j % ad]);
                    dz.push(half[j % ad] * (1.0 - t * t));
                }
            }
            SurpriseOutput::Perturbation => {
                let s = &self.spec;
                for (j, z) in z.iter().enumerate() {
                    let (k, t) = (j % ad, z.tanh());
                    let x = b.a[j] + s.scale[k] * t;
                    // Clipped to the range: no gradient where the bound holds the action.
                    let inside = x > s.low[k] && x < s.high[k];
                    a_e.push(x.clamp(s.low[k], s.high[k]));
                    dz.push(if inside { s.scale[k] * (1.0 - t * t) } else { 0.0 });
                }
            }
        }
        (a_e, dz)
    }

    /// Back-propagates Lewis's objective from Clark's input gradient `d_in` (rows `[dS, dA]`) through
    /// `∂A_e/∂z` into Lewis's parameter gradients, then takes Lewis's Adam step.
    fn lewis_backward(&mut self, w: &mut Work, sa: &[f32], dz: &[f32]) {
        let (sd, ad) = (self.spec.state, self.spec.action);
        w.d_out.clear();
        for (r, row) in w.d_in.chunks_exact(sd + ad).enumerate() {
            for (j, g) in row[sd..].iter().enumerate() {
                w.d_out.push(g * dz[r * ad + j]);
            }
        }
        w.grads_lewis.clear();
        w.grads_lewis.resize(self.lewis.params().len(), 0.0);
        self.lewis.backward(sa, &mut w.lewis, &w.d_out, Some(&mut w.grads_lewis), None);
        self.opt_lewis.step(self.lewis.params_mut(), &w.grads_lewis, self.spec.lr);
    }

    /// Alg. 3's step for `output = action`: one pass of Lewis, `R` through Clark with the weights both had
    /// before the step; Clark descends `R` with `A_e` held fixed (or on the executed actions with
    /// `clark_on = executed`), Lewis ascends it through Clark; then both Adam steps. Returns `(Clark's loss, R)`.
    pub fn joint_step(&mut self, b: &Batch) -> Result<(f32, f32), NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let target = Self::target(b);
        let mut w = std::mem::take(&mut self.work);
        let sa = state_action(b, sd, ad, &b.a);
        let (a_e, dz) = self.lewis_forward(&sa, b, &mut w.lewis);
        let x_l = state_action(b, sd, ad, &a_e);
        // Lewis's objective R through Clark as it is before this step: its input gradient, negated (Lewis
        // ascends R), for Lewis; with `clark_on = perturbed` the same pass gives Clark's own loss and gradient.
        let pred = self.clark.forward_train(&x_l, n, &mut w.clark);
        let objective = mse(pred, &target, 1.0, &mut w.d_out);
        let shared = self.spec.clark_on == ClarkActions::Perturbed;
        w.grads_clark.clear();
        w.grads_clark.resize(self.clark.params().len(), 0.0);
        let grads_clark = if shared { Some(&mut w.grads_clark[..]) } else { None };
        self.clark.backward(&x_l, &mut w.clark, &w.d_out, grads_clark, Some(&mut w.d_in));
        w.d_in.iter_mut().for_each(|g| *g = -*g);
        let clark_loss = if shared {
            objective
        } else {
            let x_c = state_action(b, sd, ad, &b.a);
            let pred = self.clark.forward_train(&x_c, n, &mut w.clark);
            // `d_out` is free again: Lewis's gradient now lives in `d_in`.
            let loss = mse(pred, &target, 1.0, &mut w.d_out);
            self.clark.backward(&x_c, &mut w.clark, &w.d_out, Some(&mut w.grads_clark), None);
            loss
        };
        if !clark_loss.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("clark"));
        }
        if !objective.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("lewis"));
        }
        self.lewis_backward(&mut w, &sa, &dz);
        self.opt_clark.step(self.clark.params_mut(), &w.grads_clark, self.spec.lr);
        self.work = w;
        Ok((clark_loss, objective))
    }

    /// Lewis's step: increase `R`, the gradient flowing through Clark, whose weights this step leaves alone;
    /// returns `R` before the step (Lewis's objective).
    pub fn lewis_step(&mut self, b: &Batch) -> Result<f32, NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let target = Self::target(b);
        let mut w = std::mem::take(&mut self.work);
        let sa = state_action(b, sd, ad, &b.a);
        let (a_e, dz) = self.lewis_forward(&sa, b, &mut w.lewis);
        let x = state_action(b, sd, ad, &a_e);
        let pred = self.clark.forward_train(&x, n, &mut w.clark);
        let objective = mse(pred, &target, -1.0, &mut w.d_out);
        if !objective.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("lewis"));
        }
        self.clark.backward(&x, &mut w.clark, &w.d_out, None, Some(&mut w.d_in));
        self.lewis_backward(&mut w, &sa, &dz);
        self.work = w;
        Ok(objective)
    }

    /// The sums accumulated since [`Self::take_stats`] was last called (for checkpoints).
    pub fn raw_stats(&self) -> SurpriseStats {
        self.stats
    }

    /// Restores sums saved with [`Self::raw_stats`].
    pub fn set_raw_stats(&mut self, s: SurpriseStats) {
        self.stats = s;
    }

    /// Mean statistics since the last call (then reset).
    pub fn take_stats(&mut self) -> SurpriseStats {
        let s = std::mem::take(&mut self.stats);
        if s.steps == 0 {
            return s;
        }
        let n = s.steps as f64;
        SurpriseStats { clark_loss: s.clark_loss / n, lewis_objective: s.lewis_objective / n, steps: s.steps }
    }

    /// All of Lewis's parameters, flattened (for tests and diagnostics).
    pub fn lewis_weights(&self) -> Vec<f32> {
        self.lewis.params().to_vec()
    }

    /// All of Clark's parameters, flattened (for tests and diagnostics).
    pub fn clark_weights(&self) -> Vec<f32> {
        self.clark.params().to_vec()
    }

    /// Encodes both networks and both optimiser states: `[Lewis, Clark, Lewis's Adam, Clark's Adam]`.
    pub fn to_bytes(&self) -> Result<[Vec<u8>; 4], NetError> {
        Ok([self.lewis.to_bytes(), self.clark.to_bytes(), self.opt_lewis.to_bytes(), self.opt_clark.to_bytes()])
    }

    /// Restores what [`Surprise::to_bytes`] wrote; on error nothing is changed. Sections of the burn networks
    /// of older builds load their weights only ([`Restored::WeightsOnly`]), and only in a build with the
    /// `burn-checkpoints` feature.
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4]) -> Result<Restored, NetError> {
        let (mut lewis, mut clark) = (self.lewis.clone(), self.clark.clone());
        let rec = |what: &str, e: &dyn std::fmt::Display| NetError::Record(format!("{what} {e}"));
        if !DenseNet::is_native(&parts[0]) {
            let wl = crate::nets::legacy_weights(&lewis, &parts[0]).map_err(|e| rec("Lewis network:", &e))?;
            let wc = crate::nets::legacy_weights(&clark, &parts[1]).map_err(|e| rec("Clark network:", &e))?;
            lewis.set_params(wl).map_err(|e| rec("Lewis", &e))?;
            clark.set_params(wc).map_err(|e| rec("Clark", &e))?;
            self.opt_lewis = Adam::new(lewis.params().len());
            self.opt_clark = Adam::new(clark.params().len());
            (self.lewis, self.clark) = (lewis, clark);
            return Ok(Restored::WeightsOnly);
        }
        lewis.load_bytes(&parts[0]).map_err(|e| rec("Lewis", &e))?;
        clark.load_bytes(&parts[1]).map_err(|e| rec("Clark", &e))?;
        let opt_lewis = Adam::from_bytes(&parts[2], lewis.params().len()).map_err(|e| rec("Lewis", &e))?;
        let opt_clark = Adam::from_bytes(&parts[3], clark.params().len()).map_err(|e| rec("Clark", &e))?;
        (self.lewis, self.clark, self.opt_lewis, self.opt_clark) = (lewis, clark, opt_lewis, opt_clark);
        Ok(Restored::Exact)
    }

    /// Replaces both Adam states by fresh ones with another ε (for tests against other optimisers).
    #[cfg(test)]
    fn reset_adam(&mut self, eps: f32) {
        self.opt_lewis = Adam::with_epsilon(self.lewis.params().len(), eps);
        self.opt_clark = Adam::with_epsilon(self.clark.params().len(), eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;
    use rand::RngExt;
    use rand_distr::{Distribution, StandardNormal};

    /// Transitions of a fixed nonlinear system: `s′ = s + 0.3·tanh(a + s) + 0.2·sin(3 s₁)·a₀`.
    fn dataset(n: usize, seed: u64) -> Batch {
        let mut rng = make_rng(seed, 7, 0);
        let mut b = Batch { len: n, ..Default::default() };
        for _ in 0..n {
            let s = [rng.random_range(-1.0..1.0f32), rng.random_range(-1.0..1.0f32)];
            let a = [rng.random_range(-1.0..1.0f32), rng.random_range(-1.0..1.0f32)];
            let s2 = [
                s[0] + 0.3 * (a[0] + s[0]).tanh() + 0.2 * (3.0 * s[1]).sin() * a[0],
                s[1] + 0.3 * (a[1] + s[1]).tanh(),
            ];
            b.s.extend(s);
            b.a.extend(a);
            b.s2.extend(s2);
            b.r.push(-1.0);
            b.g.extend([0.0, 0.0]);
            b.term.push(0.0);
        }
        b
    }

    /// Revision 1's explorer (`output = perturbation`, the ablation), which the older tests study.
    fn explorer() -> Surprise {
        explorer_with(ClarkActions::Perturbed)
    }

    fn explorer_with(clark_on: ClarkActions) -> Surprise {
        explorer_of(clark_on, SurpriseOutput::Perturbation)
    }

    fn explorer_of(clark_on: ClarkActions, output: SurpriseOutput) -> Surprise {
        let spec = SurpriseSpec {
            state: 2,
            action: 2,
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
            scale: vec![0.3; 2],
            hidden: vec![64, 64],
            lr: 1e-3,
            clark_on,
            output,
        };
        Surprise::new(spec, &mut make_rng(0, 0, 0))
    }

    /// `docs/reference/algorithm.md` §4's bar: over a batch of states, each dimension of Lewis's proposed actions has a
    /// standard deviation of at least 0.3 of the half-range at initialisation. Measured on the shapes of the
    /// tasks' levels (state 2 with actions in ±1 or subgoals in ±8; the Ant's state 29 with 8 actions in ±1
    /// or 5-dimensional subgoals), inputs drawn over the ranges.
    #[test]
    fn lewis_proposals_spread_over_the_range_from_the_start() {
        for (sd, ad, s_range, a_range, seed) in
            [(2, 2, 8.0f32, 1.0f32, 0u64), (2, 2, 8.0, 8.0, 1), (29, 8, 2.0, 1.0, 2), (29, 5, 2.0, 8.0, 3)]
        {
            let spec = SurpriseSpec {
                state: sd,
                action: ad,
                low: vec![-a_range; ad],
                high: vec![a_range; ad],
                scale: vec![0.1 * a_range; ad],
                hidden: vec![64, 64],
                lr: 1e-3,
                clark_on: ClarkActions::Perturbed,
                output: SurpriseOutput::Action,
            };
            let x = Surprise::new(spec, &mut make_rng(seed, 0, 0));
            let mut rng = make_rng(seed, 1, 0);
            let n = 2000;
            let mut inputs = Vec::with_capacity(n * (sd + ad));
            for _ in 0..n {
                inputs.extend((0..sd).map(|_| rng.random_range(-s_range..=s_range)));
                inputs.extend((0..ad).map(|_| rng.random_range(-a_range..=a_range)));
            }
            let mut out = Vec::new();
            x.propose(&inputs, n, &mut out);
            let spread: Vec<f32> = (0..ad)
                .map(|d| {
                    let v: Vec<f32> = (0..n).map(|r| out[r * ad + d]).collect();
                    assert!(v.iter().all(|a| a.abs() <= a_range), "proposals stay in the range");
                    let m = v.iter().sum::<f32>() / n as f32;
                    (v.iter().map(|a| (a - m).powi(2)).sum::<f32>() / n as f32).sqrt() / a_range
                })
                .collect();
            let saturated = out.iter().filter(|a| a.abs() > 0.99 * a_range).count() as f32 / out.len() as f32;
            eprintln!(
                "state {sd}, action {ad} in ±{a_range}: proposal std / half-range per dimension {spread:.2?}, \
                 {saturated:.2} of proposals within 1 % of the bounds"
            );
            assert!(spread.iter().all(|&s| s >= 0.3), "{spread:?}");
        }
    }

    /// The joint step of `output = action`: Clark's update is the one it would take alone with Lewis's actions
    /// held fixed (Lewis's path adds nothing to Clark's gradient), and Lewis's weights move.
    #[test]
    fn the_joint_step_updates_clark_as_alone_and_moves_lewis() {
        let train = dataset(1024, 1);
        let held = dataset(512, 2);
        let mut joint = explorer_of(ClarkActions::Perturbed, SurpriseOutput::Action);
        let mut alone = explorer_of(ClarkActions::Perturbed, SurpriseOutput::Action);
        let mut rng = make_rng(4, 0, 0);
        let lewis0 = joint.lewis_weights();
        let err0 = joint.clark_error(&held, &held.a);
        for _ in 0..5 {
            let m = minibatch(&train, &mut rng, 128);
            // `alone` proposes with `joint`'s Lewis as it is before this step, so both Clarks see the same actions.
            alone.lewis = joint.lewis.clone();
            alone.clark_step(&m).unwrap();
            joint.joint_step(&m).unwrap();
        }
        // Equal up to rounding (the two compute Lewis's actions in different orders): the gap is far below what
        // the steps changed. Had Lewis's objective reached Clark, Clark would not have moved at all.
        let (a, b) = (joint.clark_error(&held, &held.a), alone.clark_error(&held, &held.a));
        assert!((a - b).abs() <= 0.01 * (err0 - b).abs(), "Clark from {err0}: after joint steps {a}, alone {b}");
        let moved = lewis0.iter().zip(joint.lewis_weights()).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(moved > 1e-4, "Lewis's largest weight change is {moved}");
    }

    /// Against a fixed, trained Clark, Lewis's steps (through Clark) find actions that raise Clark's held-out
    /// error above uniform random actions over the range: "more surprising than chance" for `output = action`.
    #[test]
    fn lewis_actions_surprise_a_fixed_clark_more_than_uniform_ones() {
        let train = dataset(4096, 1);
        let held = dataset(2048, 2);
        let mut x = explorer_of(ClarkActions::Executed, SurpriseOutput::Action);
        let mut rng = make_rng(8, 0, 0);
        for _ in 0..800 {
            x.clark_step(&minibatch(&train, &mut rng, 256)).unwrap();
        }
        let clark_before = x.clark_error(&held, &held.a);
        for _ in 0..300 {
            x.lewis_step(&minibatch(&train, &mut rng, 256)).unwrap();
        }
        assert_eq!(x.clark_error(&held, &held.a), clark_before, "Lewis's steps leave Clark unchanged");
        let lewis_a = x.perturbed(&held);
        let uniform: Vec<f32> = (0..lewis_a.len()).map(|_| rng.random_range(-1.0f32..=1.0)).collect();
        let (l, u) = (x.clark_error(&held, &lewis_a), x.clark_error(&held, &uniform));
        eprintln!("fixed Clark: held-out error under Lewis's actions {l:.5}, under uniform actions {u:.5}");
        assert!(l > u, "Lewis {l} vs uniform {u}");
    }

    fn minibatch(b: &Batch, rng: &mut Rng, n: usize) -> Batch {
        let mut m = Batch { len: n, ..Default::default() };
        for _ in 0..n {
            let i = rng.random_range(0..b.len);
            m.s.extend_from_slice(&b.s[2 * i..2 * i + 2]);
            m.a.extend_from_slice(&b.a[2 * i..2 * i + 2]);
            m.s2.extend_from_slice(&b.s2[2 * i..2 * i + 2]);
            m.r.push(b.r[i]);
            m.g.extend_from_slice(&b.g[2 * i..2 * i + 2]);
            m.term.push(b.term[i]);
        }
        m
    }

    #[test]
    fn clark_learns_and_lewis_weights_move() {
        let train = dataset(4096, 1);
        let held = dataset(2048, 2);
        let mut x = explorer();
        let lewis0 = x.lewis_weights();
        let err0 = x.clark_error(&held, &held.a);
        let mut rng = make_rng(5, 0, 0);
        for _ in 0..1500 {
            let m = minibatch(&train, &mut rng, 256);
            x.train_step(&m).unwrap();
        }
        // Clark's error on the real transitions falls with training.
        let err1 = x.clark_error(&held, &held.a);
        assert!(err1 < 0.5 * err0, "Clark's held-out error {err0} -> {err1}");
        // Lewis's weights change (the report's public code leaves them exactly unchanged).
        let lewis1 = x.lewis_weights();
        let moved = lewis0.iter().zip(&lewis1).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(moved > 1e-3, "Lewis's largest weight change is {moved}");
        let st = x.take_stats();
        assert_eq!(st.steps, 1500);
        assert!(st.lewis_objective > 0.0 && st.clark_loss > 0.0);
        // In the joint game Clark is trained on Lewis's perturbed actions, so it adapts to them: on this data
        // Lewis's perturbations end *less* surprising than random ones of the same size (printed, not asserted;
        // see docs/results/history-revision1.md).
        let (e_lewis, e_rand) = surprise_vs_random(&x, &held, &mut rng);
        eprintln!("joint game: Clark's held-out error under Lewis {e_lewis:.5}, under random {e_rand:.5}");
        // The joint game drives Lewis's tanh into saturation (δ at ±1 almost everywhere), where its gradient
        // vanishes: measured, not asserted.
        let mut delta = Vec::new();
        x.propose(&state_action(&held, 2, 2, &held.a), held.len, &mut delta);
        let saturated = delta.iter().filter(|d| d.abs() > 0.99).count() as f32 / delta.len() as f32;
        eprintln!("joint game: share of Lewis's outputs saturated at ±1: {saturated:.3}");
    }

    /// The departure `clark_on = executed`: Clark learns the real dynamics from the executed actions, so it
    /// cannot adapt to Lewis, and after the same joint training Lewis's perturbations raise Clark's held-out
    /// error above random ones of the same norm.
    #[test]
    fn with_clark_on_executed_actions_lewis_stays_more_surprising_than_random() {
        let train = dataset(4096, 1);
        let held = dataset(2048, 2);
        let mut x = explorer_with(ClarkActions::Executed);
        let mut rng = make_rng(5, 0, 0);
        for _ in 0..1500 {
            let m = minibatch(&train, &mut rng, 256);
            x.train_step(&m).unwrap();
        }
        let (e_lewis, e_rand) = surprise_vs_random(&x, &held, &mut rng);
        let mut delta = Vec::new();
        x.propose(&state_action(&held, 2, 2, &held.a), held.len, &mut delta);
        let saturated = delta.iter().filter(|d| d.abs() > 0.99).count() as f32 / delta.len() as f32;
        eprintln!(
            "clark_on = executed: held-out error under Lewis {e_lewis:.5}, under random {e_rand:.5}; saturated {saturated:.3}"
        );
        assert!(e_lewis > e_rand, "Lewis {e_lewis} vs random {e_rand}");
    }

    /// Against a fixed, trained Clark, Lewis's gradient (through Clark) finds perturbations that raise Clark's
    /// error on held-out transitions above random perturbations of the same norm.
    #[test]
    fn lewis_ascends_clarks_error_through_clark() {
        let train = dataset(4096, 1);
        let held = dataset(2048, 2);
        let mut x = explorer();
        let mut rng = make_rng(8, 0, 0);
        for _ in 0..800 {
            x.clark_step(&minibatch(&train, &mut rng, 256)).unwrap();
        }
        let clark_before = x.clark_error(&held, &held.a);
        let (l0, r0) = surprise_vs_random(&x, &held, &mut rng);
        for _ in 0..300 {
            x.lewis_step(&minibatch(&train, &mut rng, 256)).unwrap();
        }
        assert_eq!(x.clark_error(&held, &held.a), clark_before, "Lewis's steps leave Clark unchanged");
        let (l1, r1) = surprise_vs_random(&x, &held, &mut rng);
        eprintln!("fixed Clark: Lewis {l0:.5} -> {l1:.5}; random of the same norm {r0:.5} -> {r1:.5}");
        assert!(l1 > l0, "Lewis's steps raise Clark's error: {l0} -> {l1}");
        assert!(l1 > r1, "Lewis beats random perturbations of the same norm: {l1} vs {r1}");
    }

    /// Clark's held-out error under Lewis's perturbations and under random ones of the same per-row norm.
    fn surprise_vs_random(x: &Surprise, held: &Batch, rng: &mut Rng) -> (f32, f32) {
        let lewis_a = x.perturbed(held);
        let mut rand_a = Vec::with_capacity(lewis_a.len());
        for r in 0..held.len {
            let a = &held.a[2 * r..2 * r + 2];
            let d = [lewis_a[2 * r] - a[0], lewis_a[2 * r + 1] - a[1]];
            let norm = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let z: [f32; 2] = [StandardNormal.sample(rng), StandardNormal.sample(rng)];
            let zn = (z[0] * z[0] + z[1] * z[1]).sqrt().max(1e-6);
            rand_a.push((a[0] + norm * z[0] / zn).clamp(-1.0, 1.0));
            rand_a.push((a[1] + norm * z[1] / zn).clamp(-1.0, 1.0));
        }
        (x.clark_error(held, &lewis_a), x.clark_error(held, &rand_a))
    }

    /// The burn implementation of Lewis and Clark that ran up to the native one (burn's autodiff; Adam with
    /// ε = 10⁻¹² so that its placement of ε, unlike TensorFlow's, does not matter), kept as the reference.
    struct BurnSurprise {
        spec: SurpriseSpec,
        lewis: crate::nets::Mlp,
        clark: crate::nets::Mlp,
        opt_lewis: burn::optim::ModuleOptimizer,
        opt_clark: burn::optim::ModuleOptimizer,
    }

    impl BurnSurprise {
        fn new(spec: SurpriseSpec, rng: &mut Rng) -> Self {
            use burn::optim::AdamConfig;
            use burn::prelude::*;
            let dev = Device::flex().autodiff();
            let (sd, ad) = (spec.state, spec.action);
            let bound = (spec.output == SurpriseOutput::Action).then_some(LEWIS_OUTPUT_BOUND);
            let lewis = crate::nets::Mlp::with_output_bound(sd + ad, &spec.hidden, ad, bound, rng, &dev);
            let clark = crate::nets::Mlp::new(sd + ad, &spec.hidden, sd, rng, &dev);
            let adam = || AdamConfig::new().with_epsilon(1e-12).init();
            Self { spec, lewis, clark, opt_lewis: adam(), opt_clark: adam() }
        }

        fn rows(v: Vec<f32>, n: usize, d: usize) -> burn::prelude::Tensor<2> {
            use burn::prelude::*;
            Tensor::from_data(burn::tensor::TensorData::new(v, [n, d]), &Device::flex().autodiff())
        }

        fn rep(v: &[f32], n: usize) -> burn::prelude::Tensor<2> {
            Self::rows(v.iter().copied().cycle().take(n * v.len()).collect(), n, v.len())
        }

        /// Lewis's actions as a differentiable tensor (`output = action`) or its clipped perturbation.
        fn lewis_actions(&self, b: &Batch) -> burn::prelude::Tensor<2> {
            let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
            let z = self.lewis.forward(Self::rows(state_action(b, sd, ad, &b.a), n, sd + ad)).tanh();
            match self.spec.output {
                SurpriseOutput::Action => {
                    let half: Vec<f32> =
                        self.spec.low.iter().zip(&self.spec.high).map(|(l, h)| (h - l) / 2.0).collect();
                    let centre: Vec<f32> =
                        self.spec.low.iter().zip(&self.spec.high).map(|(l, h)| (h + l) / 2.0).collect();
                    z * Self::rep(&half, n) + Self::rep(&centre, n)
                }
                SurpriseOutput::Perturbation => (Self::rows(b.a.clone(), n, ad) + z * Self::rep(&self.spec.scale, n))
                    .max_pair(Self::rep(&self.spec.low, n))
                    .min_pair(Self::rep(&self.spec.high, n)),
            }
        }

        fn error(
            net: &crate::nets::Mlp,
            s: &[f32],
            a: burn::prelude::Tensor<2>,
            b: &Batch,
            sd: usize,
        ) -> burn::prelude::Tensor<1> {
            use burn::prelude::*;
            let target: Vec<f32> = b.s2.iter().zip(&b.s).map(|(s2, s)| s2 - s).collect();
            let x = Tensor::cat(vec![Self::rows(s.to_vec(), b.len, sd), a], 1);
            (net.forward(x) - Self::rows(target, b.len, sd)).powi_scalar(2).mean()
        }

        fn joint_step(&mut self, b: &Batch) -> (f32, f32) {
            use burn::module::Module;
            use burn::optim::GradientsParams;
            let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
            let a_e = self.lewis_actions(b);
            let a_c = match self.spec.clark_on {
                ClarkActions::Perturbed => a_e.clone().detach(),
                ClarkActions::Executed => Self::rows(b.a.clone(), n, ad),
            };
            let r_c = Self::error(&self.clark, &b.s, a_c, b, sd);
            let frozen = self.clark.clone().no_grad();
            let r_l = Self::error(&frozen, &b.s, a_e, b, sd);
            let (c, l) = (r_c.clone().into_scalar(), r_l.clone().into_scalar());
            let mut grads = (r_c - r_l).backward();
            let gc = GradientsParams::from_module(&mut grads, &self.clark);
            let gl = GradientsParams::from_module(&mut grads, &self.lewis);
            self.clark = self.opt_clark.step(self.spec.lr, self.clark.clone(), gc);
            self.lewis = self.opt_lewis.step(self.spec.lr, self.lewis.clone(), gl);
            (c, l)
        }

        fn clark_then_lewis(&mut self, b: &Batch) -> (f32, f32) {
            use burn::optim::GradientsParams;
            let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
            let a_c = match self.spec.clark_on {
                ClarkActions::Perturbed => self.lewis_actions(b).detach(),
                ClarkActions::Executed => Self::rows(b.a.clone(), n, ad),
            };
            let r_c = Self::error(&self.clark, &b.s, a_c, b, sd);
            let c = r_c.clone().into_scalar();
            let g = GradientsParams::from_grads(r_c.backward(), &self.clark);
            self.clark = self.opt_clark.step(self.spec.lr, self.clark.clone(), g);
            let r = Self::error(&self.clark, &b.s, self.lewis_actions(b), b, sd);
            let l = r.clone().into_scalar();
            let mut grads = r.neg().backward();
            let g = GradientsParams::from_module(&mut grads, &self.lewis);
            self.lewis = self.opt_lewis.step(self.spec.lr, self.lewis.clone(), g);
            (c, l)
        }
    }

    /// The native Lewis and Clark against the burn implementation they replace, from the same initial weights
    /// on the same batches, in every mode: Alg. 3's joint step (Clark on Lewis's actions or on the executed
    /// ones) and revision 1's Clark-then-Lewis step. Losses agree to float precision and the weights stay
    /// together over 30 steps (Adam normalises every gradient, so noise in near-zero gradients moves a few
    /// parameters by part of a step; a wrong gradient moves many).
    #[test]
    fn steps_match_the_burn_autodiff_reference() {
        for (clark_on, output) in [
            (ClarkActions::Perturbed, SurpriseOutput::Action),
            (ClarkActions::Executed, SurpriseOutput::Action),
            (ClarkActions::Perturbed, SurpriseOutput::Perturbation),
            (ClarkActions::Executed, SurpriseOutput::Perturbation),
        ] {
            let spec = SurpriseSpec {
                state: 3,
                action: 2,
                low: vec![-1.0, -2.0],
                high: vec![1.0, 0.5],
                scale: vec![0.3, 0.4],
                hidden: vec![32, 32],
                lr: 1e-3,
                clark_on,
                output,
            };
            let mut ours = Surprise::new(spec.clone(), &mut make_rng(9, 0, 0));
            ours.reset_adam(1e-12);
            let mut reference = BurnSurprise::new(spec.clone(), &mut make_rng(9, 0, 0));
            assert_eq!(ours.lewis_weights(), reference.lewis.parameters(), "same initial Lewis");
            assert_eq!(ours.clark_weights(), reference.clark.parameters(), "same initial Clark");
            let mut rng = make_rng(10, 0, 0);
            for step in 0..30 {
                let mut b = Batch { len: 128, ..Default::default() };
                for _ in 0..128 {
                    b.s.extend((0..3).map(|_| rng.random_range(-1.0..1.0f32)));
                    b.s2.extend((0..3).map(|_| rng.random_range(-1.0..1.0f32)));
                    b.a.extend([rng.random_range(-1.0..1.0f32), rng.random_range(-2.0..0.5f32)]);
                }
                let (c1, l1) = ours.train_step(&b).unwrap();
                let (c2, l2) = match output {
                    SurpriseOutput::Action => reference.joint_step(&b),
                    SurpriseOutput::Perturbation => reference.clark_then_lewis(&b),
                };
                for (x, y, what) in [(c1, c2, "Clark's loss"), (l1, l2, "Lewis's objective")] {
                    assert!(
                        (x - y).abs() <= 5e-4 * (1.0 + y.abs()),
                        "{clark_on:?} {output:?} step {step}: {what} {x} vs {y}"
                    );
                }
            }
            for (mine, theirs, what) in [
                (ours.lewis_weights(), reference.lewis.parameters(), "Lewis"),
                (ours.clark_weights(), reference.clark.parameters(), "Clark"),
            ] {
                let diffs: Vec<f32> = mine.iter().zip(&theirs).map(|(a, b)| (a - b).abs()).collect();
                let max = diffs.iter().copied().fold(0.0f32, f32::max);
                let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
                assert!(
                    mean < 2e-4 && max < 2e-2,
                    "{clark_on:?} {output:?}: {what}'s weights differ: mean {mean}, max {max}"
                );
            }
            // Both networks moved: the comparison is of steps taken, not of two untouched networks.
            let start = Surprise::new(spec.clone(), &mut make_rng(9, 0, 0));
            for (now, then, what) in [
                (ours.lewis_weights(), start.lewis_weights(), "Lewis"),
                (ours.clark_weights(), start.clark_weights(), "Clark"),
            ] {
                let moved = now.iter().zip(&then).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
                assert!(moved > 1e-3, "{what} moved by at most {moved}");
            }
        }
    }

    /// Checkpoint sections of the burn Lewis and Clark (older builds) load their weights, with fresh optimiser
    /// states, in a build with the `burn-checkpoints` feature.
    #[cfg(feature = "burn-checkpoints")]
    #[test]
    fn burn_sections_load_their_weights_only() {
        let spec = explorer_of(ClarkActions::Perturbed, SurpriseOutput::Action).spec().clone();
        let reference = BurnSurprise::new(spec.clone(), &mut make_rng(3, 0, 0));
        let old = crate::legacy::encode_pair([
            (&reference.lewis, &reference.opt_lewis),
            (&reference.clark, &reference.opt_clark),
        ])
        .unwrap();
        let mut x = Surprise::new(spec, &mut make_rng(4, 0, 0));
        assert_ne!(x.lewis_weights(), reference.lewis.parameters());
        assert_eq!(x.load_bytes(&old).unwrap(), Restored::WeightsOnly);
        assert_eq!(x.lewis_weights(), reference.lewis.parameters());
        assert_eq!(x.clark_weights(), reference.clark.parameters());
        assert_eq!(x.load_bytes(&x.to_bytes().unwrap()).unwrap(), Restored::Exact);
    }

    #[test]
    fn serialisation_round_trips() {
        let mut x = explorer();
        let train = dataset(512, 3);
        let mut rng = make_rng(6, 0, 0);
        for _ in 0..20 {
            x.train_step(&minibatch(&train, &mut rng, 64)).unwrap();
        }
        let bytes = x.to_bytes().unwrap();
        let mut y = explorer();
        y.load_bytes(&bytes).unwrap();
        assert_eq!(x.lewis_weights(), y.lewis_weights());
        let m = minibatch(&train, &mut rng, 64);
        assert_eq!(x.train_step(&m).unwrap(), y.train_step(&m).unwrap());
    }
}
