//! The knowledge-based adversarial surprise explorer of one level (`docs/hac-e-sak.md` §4, seed Alg. 3).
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

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::TensorData;

use hacesak_env::Rng;
use serde::{Deserialize, Serialize};

use crate::nets::{Mlp, NetError, decode, encode_pair};
use crate::replay::Batch;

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
/// its proposals spread over the level's range from the start (`docs/hac-e-sak.md` §4; measured in the test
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
    /// `docs/hac-e-sak.md` §4 specifies (the default). Clark then learns to undo Lewis.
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
pub struct Surprise {
    spec: SurpriseSpec,
    device: Device,
    lewis: Mlp,
    clark: Mlp,
    lewis_infer: Mlp,
    clark_infer: Mlp,
    opt_lewis: ModuleOptimizer,
    opt_clark: ModuleOptimizer,
    stats: SurpriseStats,
}

/// A frozen copy of Lewis (see [`Surprise::lewis_copy`]).
#[derive(Debug, Clone)]
pub struct LewisCopy {
    net: Mlp,
    input: usize,
    /// For proposals of actions: the half-range `b` and the centre `o` of the level's range.
    range: Option<(Vec<f32>, Vec<f32>)>,
}

impl LewisCopy {
    /// Proposals for `n` rows of `[s, a]`, as [`Surprise::propose`].
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let dev = Device::flex();
        let x = rows(inputs.to_vec(), n, self.input, &dev);
        *out = to_vec(self.net.forward(x).tanh());
        if let Some((half, centre)) = &self.range {
            let ad = half.len();
            for (j, v) in out.iter_mut().enumerate() {
                *v = half[j % ad] * *v + centre[j % ad];
            }
        }
    }
}

fn rows(data: Vec<f32>, n: usize, d: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [n, d]), device)
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap_or_default()
}

/// Rows `[s, a]` of a minibatch.
fn state_action(b: &Batch, sd: usize, ad: usize, actions: &[f32]) -> Vec<f32> {
    let mut v = Vec::with_capacity(b.len * (sd + ad));
    for r in 0..b.len {
        v.extend_from_slice(&b.s[r * sd..(r + 1) * sd]);
        v.extend_from_slice(&actions[r * ad..(r + 1) * ad]);
    }
    v
}

impl Surprise {
    /// Builds both networks, initialised from `rng` as HAC initialises its own.
    pub fn new(spec: SurpriseSpec, rng: &mut Rng) -> Self {
        let device = Device::flex().autodiff();
        let (sd, ad) = (spec.state, spec.action);
        let bound = (spec.output == SurpriseOutput::Action).then_some(LEWIS_OUTPUT_BOUND);
        let lewis = Mlp::with_output_bound(sd + ad, &spec.hidden, ad, bound, rng, &device);
        let clark = Mlp::new(sd + ad, &spec.hidden, sd, rng, &device);
        Self {
            lewis_infer: lewis.valid(),
            clark_infer: clark.valid(),
            lewis,
            clark,
            opt_lewis: AdamConfig::new().init(),
            opt_clark: AdamConfig::new().init(),
            device,
            spec,
            stats: SurpriseStats::default(),
        }
    }

    /// The spec.
    pub fn spec(&self) -> &SurpriseSpec {
        &self.spec
    }

    /// Lewis's proposals for `n` rows of `[s, a]`: actions `b ⊙ tanh(z) + o` in the level's range
    /// (`output = action`), or perturbations `δ = tanh(z) ∈ [−1, 1]^d` (`output = perturbation`).
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        self.lewis_copy().propose(inputs, n, out);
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
        LewisCopy { net: self.lewis_infer.clone(), input: self.spec.state + self.spec.action, range }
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
        let dev = Device::flex();
        let x = rows(state_action(b, sd, ad, actions), b.len, sd + ad, &dev);
        let pred = to_vec(self.clark_infer.forward(x));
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

    fn target(&self, b: &Batch, dev: &Device) -> Tensor<2> {
        let target: Vec<f32> = b.s2.iter().zip(&b.s).map(|(s2, s)| s2 - s).collect();
        rows(target, b.len, self.spec.state, dev)
    }

    /// Clark's step: decrease `R` with Lewis's perturbed actions held fixed; returns Clark's loss.
    pub fn clark_step(&mut self, b: &Batch) -> Result<f32, NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let dev = self.device.clone();
        let target = self.target(b, &dev);
        // A_e held fixed (computed without gradients), or the executed actions.
        let a_e = match self.spec.clark_on {
            ClarkActions::Perturbed => self.perturbed(b),
            ClarkActions::Executed => b.a.clone(),
        };
        let x = rows(state_action(b, sd, ad, &a_e), n, sd + ad, &dev);
        let loss_c = (self.clark.forward(x) - target.clone()).powi_scalar(2).mean();
        let clark_loss: f32 = loss_c.clone().into_scalar();
        if !clark_loss.is_finite() {
            return Err(NetError::NonFinite("clark"));
        }
        let grads = GradientsParams::from_grads(loss_c.backward(), &self.clark);
        self.clark = self.opt_clark.step(self.spec.lr, self.clark.clone(), grads);
        self.clark_infer = self.clark.valid();
        Ok(clark_loss)
    }

    /// Alg. 3's step for `output = action`: one pass of Lewis, `R` through Clark with the weights both had
    /// before the step; Clark descends `R` with `A_e` held fixed (or on the executed actions with
    /// `clark_on = executed`), Lewis ascends it through Clark; then both Adam steps. Returns `(Clark's loss, R)`.
    pub fn joint_step(&mut self, b: &Batch) -> Result<(f32, f32), NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let dev = self.device.clone();
        let target = self.target(b, &dev);
        let s = rows(b.s.clone(), n, sd, &dev);
        let sa = rows(state_action(b, sd, ad, &b.a), n, sd + ad, &dev);
        let (half, centre) = self.range();
        let rep = |v: &[f32]| rows(v.iter().copied().cycle().take(n * ad).collect(), n, ad, &dev);
        let a_e = self.lewis.forward(sa).tanh() * rep(&half) + rep(&centre);
        let a_c = match self.spec.clark_on {
            ClarkActions::Perturbed => a_e.clone().detach(),
            ClarkActions::Executed => rows(b.a.clone(), n, ad, &dev),
        };
        // Clark's loss reaches Clark's weights only (A_e detached); Lewis's objective reaches Lewis's only
        // (through a copy of Clark that records no gradient). Both use the weights from before this step.
        let r_c = (self.clark.forward(Tensor::cat(vec![s.clone(), a_c], 1)) - target.clone()).powi_scalar(2).mean();
        let frozen = self.clark.clone().no_grad();
        let r_l = (frozen.forward(Tensor::cat(vec![s, a_e], 1)) - target).powi_scalar(2).mean();
        let clark_loss: f32 = r_c.clone().into_scalar();
        let objective: f32 = r_l.clone().into_scalar();
        if !clark_loss.is_finite() {
            return Err(NetError::NonFinite("clark"));
        }
        if !objective.is_finite() {
            return Err(NetError::NonFinite("lewis"));
        }
        let mut grads = (r_c - r_l).backward();
        let gc = GradientsParams::from_module(&mut grads, &self.clark);
        let gl = GradientsParams::from_module(&mut grads, &self.lewis);
        self.clark = self.opt_clark.step(self.spec.lr, self.clark.clone(), gc);
        self.lewis = self.opt_lewis.step(self.spec.lr, self.lewis.clone(), gl);
        self.clark_infer = self.clark.valid();
        self.lewis_infer = self.lewis.valid();
        Ok((clark_loss, objective))
    }

    /// Lewis's step: increase `R`, the gradient flowing through Clark, whose weights this step leaves alone;
    /// returns `R` before the step (Lewis's objective).
    pub fn lewis_step(&mut self, b: &Batch) -> Result<f32, NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let dev = self.device.clone();
        let target = self.target(b, &dev);
        // Lewis: maximise Clark's error, the gradient flowing through the (just-updated) Clark; only Lewis's
        // parameters are stepped.
        let sa = rows(state_action(b, sd, ad, &b.a), n, sd + ad, &dev);
        let s = rows(b.s.clone(), n, sd, &dev);
        let a = rows(b.a.clone(), n, ad, &dev);
        let rep = |v: &[f32]| rows(v.iter().copied().cycle().take(n * ad).collect(), n, ad, &dev);
        let a_e = match self.spec.output {
            SurpriseOutput::Action => {
                let (half, centre) = self.range();
                self.lewis.forward(sa).tanh() * rep(&half) + rep(&centre)
            }
            SurpriseOutput::Perturbation => {
                let (scale, low, high) = (rep(&self.spec.scale), rep(&self.spec.low), rep(&self.spec.high));
                (a + self.lewis.forward(sa).tanh() * scale).max_pair(low).min_pair(high)
            }
        };
        let r = (self.clark.forward(Tensor::cat(vec![s, a_e], 1)) - target).powi_scalar(2).mean();
        let objective: f32 = r.clone().into_scalar();
        if !objective.is_finite() {
            return Err(NetError::NonFinite("lewis"));
        }
        let mut grads = r.neg().backward();
        let grads = GradientsParams::from_module(&mut grads, &self.lewis);
        self.lewis = self.opt_lewis.step(self.spec.lr, self.lewis.clone(), grads);
        self.lewis_infer = self.lewis.valid();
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
        self.lewis.parameters()
    }

    /// Encodes both networks and both optimiser states.
    pub fn to_bytes(&self) -> Result<[Vec<u8>; 4], NetError> {
        encode_pair([(&self.lewis, &self.opt_lewis), (&self.clark, &self.opt_clark)])
    }

    /// Restores what [`Surprise::to_bytes`] wrote.
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4]) -> Result<(), NetError> {
        (self.lewis, self.opt_lewis) = decode(&self.lewis, &parts[0], &parts[2])?;
        (self.clark, self.opt_clark) = decode(&self.clark, &parts[1], &parts[3])?;
        self.lewis_infer = self.lewis.valid();
        self.clark_infer = self.clark.valid();
        Ok(())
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

    /// `docs/hac-e-sak.md` §4's bar: over a batch of states, each dimension of Lewis's proposed actions has a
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
            alone.lewis_infer = joint.lewis_infer.clone();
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
        // see docs/results.md).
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
