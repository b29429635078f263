//! The knowledge-based adversarial surprise explorer of one level (`docs/hac-e-sak.md` §4, seed Alg. 3).
//!
//! - *Clark* `C(s, a) → ŝ′ − s` predicts the change of state the level's action causes (level 0: one primitive
//!   step; above: one subgoal attempt).
//! - *Lewis* `L(s, a) → δ ∈ [−1, 1]^d` (tanh) proposes the perturbation `a_e = clip(a + σ b ⊙ δ)`.
//! - One step on a minibatch `(S, A, S′)` of the level's replay buffer: `A_e = a_e(S, A)`,
//!   `R = MSE(C(S, A_e), S′ − S)`. Clark takes an Adam step to **decrease** `R` with `A_e` held fixed; then
//!   Lewis takes an Adam step to **increase** `R`, its gradient flowing **through Clark** (Clark's weights are
//!   not changed by that step). Unlike the report's public code, Lewis's loss is not detached: Lewis learns,
//!   and the tests check that its weights move and that its perturbations surprise Clark more than random ones
//!   of the same size.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, TensorData};

use hacesak_env::Rng;

use crate::nets::{Mlp, NetError};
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
}

/// Means of the surprise explorer's training statistics since they were last taken.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
        let lewis = Mlp::new(sd + ad, &spec.hidden, ad, rng, &device);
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

    /// Lewis's proposals `δ ∈ [−1, 1]^d` for `n` rows of `[s, a]`.
    pub fn propose(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        let dev = Device::flex();
        let x = rows(inputs.to_vec(), n, self.spec.state + self.spec.action, &dev);
        *out = to_vec(self.lewis_infer.forward(x).tanh());
    }

    /// `clip(a + σ b ⊙ δ)` for rows of actions and proposals.
    pub fn apply(&self, actions: &[f32], delta: &[f32]) -> Vec<f32> {
        let ad = self.spec.action;
        actions
            .iter()
            .zip(delta)
            .enumerate()
            .map(|(j, (a, d))| {
                let k = j % ad;
                (a + self.spec.scale[k] * d).clamp(self.spec.low[k], self.spec.high[k])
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

    /// One Clark step then one Lewis step (see the module doc); returns `(Clark's loss, Lewis's objective)`.
    pub fn train_step(&mut self, b: &Batch) -> Result<(f32, f32), NetError> {
        let (sd, ad, n) = (self.spec.state, self.spec.action, b.len);
        let dev = self.device.clone();
        let target: Vec<f32> = b.s2.iter().zip(&b.s).map(|(s2, s)| s2 - s).collect();
        let target = rows(target, n, sd, &dev);
        // Clark: A_e held fixed (computed without gradients).
        let a_e = self.perturbed(b);
        let x = rows(state_action(b, sd, ad, &a_e), n, sd + ad, &dev);
        let loss_c = (self.clark.forward(x) - target.clone()).powi_scalar(2).mean();
        let clark_loss: f32 = loss_c.clone().into_scalar();
        if !clark_loss.is_finite() {
            return Err(NetError::NonFinite("clark"));
        }
        let grads = GradientsParams::from_grads(loss_c.backward(), &self.clark);
        self.clark = self.opt_clark.step(self.spec.lr, self.clark.clone(), grads);
        // Lewis: maximise Clark's error, the gradient flowing through the (just-updated) Clark; only Lewis's
        // parameters are stepped.
        let sa = rows(state_action(b, sd, ad, &b.a), n, sd + ad, &dev);
        let s = rows(b.s.clone(), n, sd, &dev);
        let a = rows(b.a.clone(), n, ad, &dev);
        let rep = |v: &[f32]| rows(v.iter().copied().cycle().take(n * ad).collect(), n, ad, &dev);
        let (scale, low, high) = (rep(&self.spec.scale), rep(&self.spec.low), rep(&self.spec.high));
        let a_e = (a + self.lewis.forward(sa).tanh() * scale).max_pair(low).min_pair(high);
        let r = (self.clark.forward(Tensor::cat(vec![s, a_e], 1)) - target).powi_scalar(2).mean();
        let objective: f32 = r.clone().into_scalar();
        if !objective.is_finite() {
            return Err(NetError::NonFinite("lewis"));
        }
        let mut grads = r.neg().backward();
        let grads = GradientsParams::from_module(&mut grads, &self.lewis);
        self.lewis = self.opt_lewis.step(self.spec.lr, self.lewis.clone(), grads);
        self.lewis_infer = self.lewis.valid();
        self.clark_infer = self.clark.valid();
        self.stats.clark_loss += f64::from(clark_loss);
        self.stats.lewis_objective += f64::from(objective);
        self.stats.steps += 1;
        Ok((clark_loss, objective))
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
        let err = |e: burn::store::RecordError| NetError::Record(format!("{e:?}"));
        let l = self.lewis.clone().into_record().into_bytes().map_err(err)?;
        let c = self.clark.clone().into_record().into_bytes().map_err(err)?;
        let ol = self.opt_lewis.into_bytes().map_err(err)?;
        let oc = self.opt_clark.into_bytes().map_err(err)?;
        Ok([l.to_vec(), c.to_vec(), ol.to_vec(), oc.to_vec()])
    }

    /// Restores what [`Surprise::to_bytes`] wrote.
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4]) -> Result<(), NetError> {
        let err = |e: burn::store::RecordError| NetError::Record(format!("{e:?}"));
        let rec = |b: &Vec<u8>| ModuleRecord::from_bytes(Bytes::from_bytes_vec(b.clone())).map_err(err);
        self.lewis = self.lewis.clone().try_load_record(rec(&parts[0])?).map_err(err)?;
        self.clark = self.clark.clone().try_load_record(rec(&parts[1])?).map_err(err)?;
        self.opt_lewis = AdamConfig::new().init().from_bytes(Bytes::from_bytes_vec(parts[2].clone())).map_err(err)?;
        self.opt_clark = AdamConfig::new().init().from_bytes(Bytes::from_bytes_vec(parts[3].clone())).map_err(err)?;
        self.lewis_infer = self.lewis.valid();
        self.clark_infer = self.clark.valid();
        Ok(())
    }
}
