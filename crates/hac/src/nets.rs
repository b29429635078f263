//! One level's DDPG actor and critic [HAC §1.8–1.9] on burn's `flex` CPU backend.
//!
//! - Actor: `[s, g] → hidden ReLU layers → linear → tanh(z)·b + o` (b, o: half-range and offset of the level's
//!   action space).
//! - Critic: `[s, g, a] → hidden ReLU layers → linear → Q = −H·sigmoid(z + q_off)`, with
//!   `q_off = −ln(H/0.067 − 1)` so that `Q ≈ −0.067` at initialisation.
//! - Initialisation: hidden weights and biases `U(±1/√fan_in)`, output layer `U(±3·10⁻³)`, drawn from the
//!   level's own seeded stream (so runs are reproducible).
//! - Update: target `y = r + γ·(1 − terminal)·Q(s′, g, π(s′, g))` from the current networks (no target networks),
//!   clipped to `[−H, 0]`; critic step on `mean (y − Q)²`; actor step maximising mean `Q(s, g, π(s, g))` through the
//!   just-updated critic, applying the actor's gradients only. Adam for both.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Bytes, TensorData};
use rand::RngExt;

use hacesak_env::Rng;

use crate::replay::Batch;

/// A multilayer perceptron with ReLU hidden layers and a linear output.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// Builds the network with HAC's initialisation drawn from `rng`.
    pub fn new(input: usize, hidden: &[usize], output: usize, rng: &mut Rng, device: &Device) -> Self {
        let mut sizes = vec![input];
        sizes.extend_from_slice(hidden);
        sizes.push(output);
        let n = sizes.len() - 1;
        let layers = (0..n)
            .map(|l| {
                let (i, o) = (sizes[l], sizes[l + 1]);
                let bound = if l + 1 == n { 3e-3 } else { 1.0 / (i as f32).sqrt() };
                let mut draw =
                    |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-bound..=bound)).collect() };
                let mut lin = LinearConfig::new(i, o).init(device);
                lin.weight = Param::from_data(TensorData::new(draw(i * o), [i, o]), device);
                lin.bias = Some(Param::from_data(TensorData::new(draw(o), [o]), device));
                lin
            })
            .collect();
        Self { layers }
    }

    /// Every weight and bias, layer by layer (for tests and diagnostics).
    pub fn parameters(&self) -> Vec<f32> {
        let mut v = Vec::new();
        for l in &self.layers {
            v.extend(l.weight.val().into_data().try_into_vec::<f32>().unwrap_or_default());
            if let Some(b) = &l.bias {
                v.extend(b.val().into_data().try_into_vec::<f32>().unwrap_or_default());
            }
        }
        v
    }

    /// Applies the network.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if l < last {
                x = relu(x);
            }
        }
        x
    }
}

/// Shapes and constants of one level's networks.
#[derive(Debug, Clone, PartialEq)]
pub struct NetSpec {
    /// State dimension.
    pub state: usize,
    /// Goal dimension.
    pub goal: usize,
    /// Action dimension.
    pub action: usize,
    /// Lower action bound per dimension.
    pub action_low: Vec<f32>,
    /// Upper action bound per dimension.
    pub action_high: Vec<f32>,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// The Q bound `H` (Q ∈ [−H, 0]).
    pub q_bound: f32,
    /// Discount γ.
    pub gamma: f32,
    /// Actor learning rate.
    pub lr_actor: f64,
    /// Critic learning rate.
    pub lr_critic: f64,
}

/// Statistics of one update round.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    /// Mean critic loss.
    pub critic_loss: f32,
    /// Mean actor loss (−mean Q of the policy's actions).
    pub actor_loss: f32,
    /// Mean Q of the sampled transitions.
    pub mean_q: f32,
    /// Number of updates averaged.
    pub updates: usize,
}

/// Errors of the networks.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// Weights or optimiser state could not be encoded or decoded.
    #[error("network state: {0}")]
    Record(String),
    /// A loss became NaN or infinite.
    #[error("non-finite {0} loss in training (learning diverged)")]
    NonFinite(&'static str),
    /// A thread running a level's updates panicked (a bug: please report it).
    #[error("a thread updating the levels panicked")]
    Panicked,
}

/// `tanh(net(x))·scale + offset` for `n` rows of `input` values: the tanh on the tensor, scale and offset on the
/// host (cheaper than two more tensors per call).
fn act_with(net: &Mlp, input: usize, scale: &[f32], offset: &[f32], inputs: &[f32], n: usize, out: &mut Vec<f32>) {
    let dev = Device::flex();
    let x = rows(inputs.to_vec(), n, input, &dev);
    *out = to_vec(net.forward(x).tanh());
    for row in out.chunks_mut(scale.len()) {
        for ((v, b), o) in row.iter_mut().zip(scale).zip(offset) {
            *v = *v * b + o;
        }
    }
}

/// A frozen copy of a level's greedy actor (see [`Ddpg::actor_copy`]): it acts exactly as the actor did when
/// it was taken.
#[derive(Debug, Clone)]
pub struct ActorCopy {
    net: Mlp,
    input: usize,
    scale: Vec<f32>,
    offset: Vec<f32>,
}

impl ActorCopy {
    /// Greedy actions for `n` rows of `[s, g]`, as [`Ddpg::act`].
    pub fn act(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        act_with(&self.net, self.input, &self.scale, &self.offset, inputs, n, out);
    }
}

/// The actor-critic pair of one level with its optimisers and an inference copy of the actor.
pub struct Ddpg {
    spec: NetSpec,
    device: Device,
    actor: Mlp,
    critic: Mlp,
    actor_infer: Mlp,
    critic_infer: Mlp,
    opt_actor: ModuleOptimizer,
    opt_critic: ModuleOptimizer,
    scale: Vec<f32>,
    offset: Vec<f32>,
    q_off: f32,
}

/// The critic's output offset: `−ln(H/0.067 − 1)`, so that `Q = −H·sigmoid(q_off) = −0.067` at `z = 0`.
pub fn q_offset(h: f32) -> f32 {
    -((h / 0.067 - 1.0).ln())
}

/// The critic target `y = r + γ·(1 − terminal)·Q′`, clipped to `[−H, 0]` [HAC §1.9].
pub fn td_target(r: f32, terminal: f32, q_next: f32, gamma: f32, h: f32) -> f32 {
    (r + gamma * (1.0 - terminal) * q_next).clamp(-h, 0.0)
}

/// Concatenates, row by row, `n` rows of each `(values, width)` part.
fn cat_rows(parts: &[(&[f32], usize)], n: usize) -> Vec<f32> {
    let width: usize = parts.iter().map(|p| p.1).sum();
    let mut out = Vec::with_capacity(n * width);
    for r in 0..n {
        for &(v, d) in parts {
            out.extend_from_slice(&v[r * d..(r + 1) * d]);
        }
    }
    out
}

fn rows(data: Vec<f32>, n: usize, d: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [n, d]), device)
}

fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap_or_default()
}

impl Ddpg {
    /// Builds the networks, initialised from `rng`.
    pub fn new(spec: NetSpec, rng: &mut Rng) -> Self {
        let device = Device::flex().autodiff();
        let actor = Mlp::new(spec.state + spec.goal, &spec.hidden, spec.action, rng, &device);
        let critic = Mlp::new(spec.state + spec.goal + spec.action, &spec.hidden, 1, rng, &device);
        let scale = spec.action_low.iter().zip(&spec.action_high).map(|(l, h)| (h - l) / 2.0).collect::<Vec<_>>();
        let offset = spec.action_high.iter().zip(&scale).map(|(h, b)| h - b).collect();
        Self {
            q_off: q_offset(spec.q_bound),
            actor_infer: actor.valid(),
            critic_infer: critic.valid(),
            actor,
            critic,
            opt_actor: AdamConfig::new().init(),
            opt_critic: AdamConfig::new().init(),
            scale,
            offset,
            device,
            spec,
        }
    }

    /// The network spec.
    pub fn spec(&self) -> &NetSpec {
        &self.spec
    }

    fn bounds(&self, n: usize, device: &Device) -> (Tensor<2>, Tensor<2>) {
        let a = self.spec.action;
        let rep = |v: &[f32]| v.iter().copied().cycle().take(n * a).collect::<Vec<_>>();
        (rows(rep(&self.scale), n, a, device), rows(rep(&self.offset), n, a, device))
    }

    fn actor_out(&self, net: &Mlp, x: Tensor<2>, n: usize, device: &Device) -> Tensor<2> {
        let (b, o) = self.bounds(n, device);
        net.forward(x).tanh() * b + o
    }

    fn critic_out(&self, net: &Mlp, x: Tensor<2>) -> Tensor<2> {
        sigmoid(net.forward(x).add_scalar(self.q_off)).mul_scalar(-self.spec.q_bound)
    }

    /// Greedy actions for `n` rows of `[s, g]` (`inputs.len() == n·(state+goal)`), written to `out`.
    pub fn act(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        act_with(&self.actor_infer, self.spec.state + self.spec.goal, &self.scale, &self.offset, inputs, n, out);
    }

    /// A frozen copy of the greedy actor as it is now, to act with while this level learns.
    pub fn actor_copy(&self) -> ActorCopy {
        ActorCopy {
            net: self.actor_infer.clone(),
            input: self.spec.state + self.spec.goal,
            scale: self.scale.clone(),
            offset: self.offset.clone(),
        }
    }

    /// Q values for `n` rows of `[s, g, a]`.
    pub fn q_values(&self, inputs: &[f32], n: usize) -> Vec<f32> {
        let dev = Device::flex();
        let x = rows(inputs.to_vec(), n, self.spec.state + self.spec.goal + self.spec.action, &dev);
        to_vec(self.critic_out(&self.critic_infer, x))
    }

    /// One DDPG update on a minibatch; returns `(critic loss, actor loss, mean Q)`.
    pub fn update(&mut self, b: &Batch) -> Result<(f32, f32, f32), NetError> {
        let n = b.len;
        let sp = &self.spec;
        let (sd, gd, ad) = (sp.state, sp.goal, sp.action);
        let (gamma, h, lr_c, lr_a) = (sp.gamma, sp.q_bound, sp.lr_critic, sp.lr_actor);
        // Targets from the current networks, without autodiff.
        let s2g = cat_rows(&[(&b.s2, sd), (&b.g, gd)], n);
        let mut a2 = Vec::new();
        self.act(&s2g, n, &mut a2);
        let s2ga2 = cat_rows(&[(&b.s2, sd), (&b.g, gd), (&a2, ad)], n);
        let q2 = self.q_values(&s2ga2, n);
        let y: Vec<f32> = (0..n).map(|r| td_target(b.r[r], b.term[r], q2[r], gamma, h)).collect();
        let dev = self.device.clone();
        // Critic step.
        let sga = cat_rows(&[(&b.s, sd), (&b.g, gd), (&b.a, ad)], n);
        let q = self.critic_out(&self.critic, rows(sga, n, sd + gd + ad, &dev));
        let mean_q = q.clone().mean().into_scalar();
        let loss_c = (q - rows(y, n, 1, &dev)).powi_scalar(2).mean();
        let critic_loss: f32 = loss_c.clone().into_scalar();
        if !critic_loss.is_finite() {
            return Err(NetError::NonFinite("critic"));
        }
        let grads = GradientsParams::from_grads(loss_c.backward(), &self.critic);
        self.critic = self.opt_critic.step(lr_c, self.critic.clone(), grads);
        // Actor step through the updated critic; only the actor's gradients are applied.
        let sg = cat_rows(&[(&b.s, sd), (&b.g, gd)], n);
        let sg_t = rows(sg, n, sd + gd, &dev);
        let pi = self.actor_out(&self.actor, sg_t.clone(), n, &dev);
        let q_pi = self.critic_out(&self.critic, Tensor::cat(vec![sg_t, pi], 1));
        let loss_a = q_pi.mean().neg();
        let actor_loss: f32 = loss_a.clone().into_scalar();
        if !actor_loss.is_finite() {
            return Err(NetError::NonFinite("actor"));
        }
        let mut grads = loss_a.backward();
        let grads = GradientsParams::from_module(&mut grads, &self.actor);
        self.actor = self.opt_actor.step(lr_a, self.actor.clone(), grads);
        self.sync_inference();
        Ok((critic_loss, actor_loss, mean_q))
    }

    /// All actor and critic parameters, flattened (for tests and diagnostics).
    pub fn weights(&self) -> Vec<f32> {
        let mut v = self.actor.parameters();
        v.extend(self.critic.parameters());
        v
    }

    /// Refreshes the inference copies after the training networks changed.
    pub fn sync_inference(&mut self) {
        self.actor_infer = self.actor.valid();
        self.critic_infer = self.critic.valid();
    }

    /// Encodes actor, critic and both optimiser states.
    pub fn to_bytes(&self) -> Result<[Vec<u8>; 4], NetError> {
        encode_pair([(&self.actor, &self.opt_actor), (&self.critic, &self.opt_critic)])
    }

    /// Restores what [`Ddpg::to_bytes`] wrote (the spec must match).
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4]) -> Result<(), NetError> {
        (self.actor, self.opt_actor) = decode(&self.actor, &parts[0], &parts[2])?;
        (self.critic, self.opt_critic) = decode(&self.critic, &parts[1], &parts[3])?;
        self.sync_inference();
        Ok(())
    }
}

fn record_err(e: burn::store::RecordError) -> NetError {
    NetError::Record(format!("{e:?}"))
}

/// Encodes two networks and their Adam states as `[net₀, net₁, opt₀, opt₁]` (burnpack bytes).
pub(crate) fn encode_pair(nets: [(&Mlp, &ModuleOptimizer); 2]) -> Result<[Vec<u8>; 4], NetError> {
    let net = |m: &Mlp| m.clone().into_record().into_bytes().map(|b| b.to_vec()).map_err(record_err);
    let opt = |o: &ModuleOptimizer| o.into_bytes().map(|b| b.to_vec()).map_err(record_err);
    Ok([net(nets[0].0)?, net(nets[1].0)?, opt(nets[0].1)?, opt(nets[1].1)?])
}

/// Decodes a network (shaped like `like`) and its Adam state.
pub(crate) fn decode(like: &Mlp, net: &[u8], opt: &[u8]) -> Result<(Mlp, ModuleOptimizer), NetError> {
    let rec = ModuleRecord::from_bytes(Bytes::from_bytes_vec(net.to_vec())).map_err(record_err)?;
    let m = like.clone().try_load_record(rec).map_err(record_err)?;
    let o = AdamConfig::new().init().from_bytes(Bytes::from_bytes_vec(opt.to_vec())).map_err(record_err)?;
    Ok((m, o))
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    fn spec(h: f32) -> NetSpec {
        NetSpec {
            state: 3,
            goal: 2,
            action: 2,
            action_low: vec![-2.0, 0.0],
            action_high: vec![2.0, 10.0],
            hidden: vec![64, 64, 64],
            q_bound: h,
            gamma: 0.98,
            lr_actor: 1e-3,
            lr_critic: 1e-3,
        }
    }

    #[test]
    fn q_offsets_match_hac() {
        assert!((q_offset(10.0) + 4.999).abs() < 2e-3);
        assert!((q_offset(23.0) + 5.836).abs() < 2e-3);
        assert!((q_offset(27.0) + 5.996).abs() < 2e-3);
    }

    #[test]
    fn q_is_about_minus_0_067_at_initialisation_and_actions_in_bounds() {
        let d = Ddpg::new(spec(10.0), &mut make_rng(0, 0, 0));
        let mut rng = make_rng(1, 0, 0);
        let x: Vec<f32> = (0..100 * 7).map(|_| rng.random_range(-3.0..3.0)).collect();
        let q = d.q_values(&x, 100);
        for v in q {
            assert!((v + 0.067).abs() < 0.01, "{v}");
        }
        let mut a = Vec::new();
        d.act(&x[..100 * 5], 100, &mut a);
        for r in a.chunks(2) {
            assert!((-2.0..=2.0).contains(&r[0]) && (0.0..=10.0).contains(&r[1]), "{r:?}");
        }
    }

    #[test]
    fn targets_are_clipped_to_minus_h_and_zero() {
        assert_eq!(td_target(-1.0, 0.0, -30.0, 0.98, 10.0), -10.0);
        assert_eq!(td_target(0.0, 0.0, 5.0, 0.98, 10.0), 0.0);
        assert_eq!(td_target(-1.0, 1.0, -30.0, 0.98, 10.0), -1.0);
        assert!((td_target(-1.0, 0.0, -2.0, 0.98, 10.0) + 2.96).abs() < 1e-6);
    }

    #[test]
    fn updates_fit_the_critic_and_serialisation_round_trips() {
        let mut d = Ddpg::new(spec(10.0), &mut make_rng(0, 0, 0));
        let mut rng = make_rng(2, 0, 0);
        let n = 256;
        let mut b = Batch { len: n, ..Default::default() };
        for _ in 0..n {
            b.s.extend((0..3).map(|_| rng.random_range(-1.0..1.0f32)));
            b.s2.extend((0..3).map(|_| rng.random_range(-1.0..1.0f32)));
            b.g.extend((0..2).map(|_| rng.random_range(-1.0..1.0f32)));
            b.a.extend([rng.random_range(-2.0..2.0f32), rng.random_range(0.0..10.0f32)]);
            b.r.push(-1.0);
            b.term.push(1.0); // terminal: the target is exactly −1
        }
        let (first, _, _) = d.update(&b).unwrap();
        let mut last = first;
        for _ in 0..200 {
            last = d.update(&b).unwrap().0;
        }
        assert!(last < 0.1 * first, "critic loss {first} -> {last}");
        let bytes = d.to_bytes().unwrap();
        let mut e = Ddpg::new(spec(10.0), &mut make_rng(9, 9, 9));
        e.load_bytes(&bytes).unwrap();
        let x: Vec<f32> = (0..10 * 7).map(|i| (i % 5) as f32 * 0.3).collect();
        assert_eq!(d.q_values(&x, 10), e.q_values(&x, 10));
        // Training continues identically (optimiser state restored).
        assert_eq!(d.update(&b).unwrap(), e.update(&b).unwrap());
        let mut bad = bytes.clone();
        bad[0] = vec![1, 2, 3];
        assert!(e.load_bytes(&bad).is_err());
    }
}
