//! One level's DDPG actor and critic [HAC §1.8–1.9], on the hand-written networks of [`crate::dense`].
//!
//! - Actor: `[s, g] → hidden ReLU layers → linear → tanh(z)·b + o` (b, o: half-range and offset of the level's
//!   action space).
//! - Critic: `[s, g, a] → hidden ReLU layers → linear → Q = −H·sigmoid(z + q_off)`, with
//!   `q_off = −ln(H/0.067 − 1)` so that `Q ≈ −0.067` at initialisation.
//! - Initialisation: hidden weights and biases `U(±1/√fan_in)`, output layer `U(±3·10⁻³)`, drawn from the
//!   level's own seeded stream (so runs are reproducible).
//! - Update: target `y = r + γ·(1 − terminal)·Q(s′, g, π(s′, g))` from the current networks (no target networks),
//!   clipped to `[−H, 0]`; critic step on `mean (y − Q)²`; actor step maximising mean `Q(s, g, π(s, g))` through the
//!   just-updated critic, applying the actor's gradients only, optionally with an action penalty
//!   ([`NetSpec::action_l2`], 0 by default). Adam (TensorFlow's defaults) for both.
//! - Up to commit 302c573 these networks ran on burn's autodiff with burn's Adam (ε = 10⁻⁵, placed differently);
//!   a test keeps that implementation and checks the native one against it.

use hacesak_env::Rng;

use crate::dense::{Adam, DenseNet, Tape};
#[cfg(any(test, feature = "burn-checkpoints"))]
pub use crate::legacy::Mlp;
pub(crate) use crate::legacy::legacy_weights;
use crate::replay::Batch;
use crate::rows::row;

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
    /// Weight `λ` of the actor's action penalty: the actor step minimises `−mean Q + λ·mean(((π − o)/b)²)`, the
    /// squared action in units of the half-range (the `action_l2` of OpenAI Baselines' HER DDPG). 0 (HAC's own
    /// update) leaves the step as it was.
    pub action_l2: f32,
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

/// `tanh(net(x))·scale + offset` for `n` rows of the net's input; scale and offset per action dimension.
fn act_with(net: &DenseNet, scale: &[f32], offset: &[f32], inputs: &[f32], n: usize, out: &mut Vec<f32>) {
    *out = net.forward(inputs, n);
    for row in out.chunks_mut(scale.len()) {
        for ((v, b), o) in row.iter_mut().zip(scale).zip(offset) {
            *v = v.tanh() * b + o;
        }
    }
}

/// A frozen copy of a level's greedy actor (see [`Ddpg::actor_copy`]): it acts exactly as the actor did when
/// it was taken.
#[derive(Debug, Clone)]
pub struct ActorCopy {
    net: DenseNet,
    scale: Vec<f32>,
    offset: Vec<f32>,
}

impl ActorCopy {
    /// Greedy actions for `n` rows of `[s, g]`, as [`Ddpg::act`].
    pub fn act(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        act_with(&self.net, &self.scale, &self.offset, inputs, n, out);
    }
}

/// Buffers reused by every update.
#[derive(Debug, Clone, Default)]
struct Work {
    actor: Tape,
    critic: Tape,
    grads: Vec<f32>,
    d_out: Vec<f32>,
    d_in: Vec<f32>,
}

/// The actor-critic pair of one level with its Adam states.
#[derive(Debug, Clone)]
pub struct Ddpg {
    spec: NetSpec,
    actor: DenseNet,
    critic: DenseNet,
    opt_actor: Adam,
    opt_critic: Adam,
    scale: Vec<f32>,
    offset: Vec<f32>,
    q_off: f32,
    work: Work,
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
    let mut out = Vec::with_capacity(n * parts.iter().map(|p| p.1).sum::<usize>());
    for r in 0..n {
        for &(v, d) in parts {
            out.extend_from_slice(row(v, r, d));
        }
    }
    out
}

fn sigmoid1(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl Ddpg {
    /// Builds the networks, initialised from `rng` (actor first, then critic).
    pub fn new(spec: NetSpec, rng: &mut Rng) -> Self {
        let actor = DenseNet::new(spec.state + spec.goal, &spec.hidden, spec.action, rng);
        let critic = DenseNet::new(spec.state + spec.goal + spec.action, &spec.hidden, 1, rng);
        let scale = spec.action_low.iter().zip(&spec.action_high).map(|(l, h)| (h - l) / 2.0).collect::<Vec<_>>();
        let offset = spec.action_high.iter().zip(&scale).map(|(h, b)| h - b).collect();
        Self {
            q_off: q_offset(spec.q_bound),
            opt_actor: Adam::new(actor.params().len()),
            opt_critic: Adam::new(critic.params().len()),
            actor,
            critic,
            scale,
            offset,
            spec,
            work: Work::default(),
        }
    }

    /// The network spec.
    pub fn spec(&self) -> &NetSpec {
        &self.spec
    }

    /// Greedy actions for `n` rows of `[s, g]` (`inputs.len() == n·(state+goal)`), written to `out`.
    pub fn act(&self, inputs: &[f32], n: usize, out: &mut Vec<f32>) {
        act_with(&self.actor, &self.scale, &self.offset, inputs, n, out);
    }

    /// A frozen copy of the greedy actor as it is now, to act with while this level learns.
    pub fn actor_copy(&self) -> ActorCopy {
        ActorCopy { net: self.actor.clone(), scale: self.scale.clone(), offset: self.offset.clone() }
    }

    /// Q values for `n` rows of `[s, g, a]`.
    pub fn q_values(&self, inputs: &[f32], n: usize) -> Vec<f32> {
        let h = self.spec.q_bound;
        self.critic.forward(inputs, n).into_iter().map(|z| -h * sigmoid1(z + self.q_off)).collect()
    }

    /// One DDPG update on a minibatch; returns `(critic loss, actor loss, mean Q)`.
    pub fn update(&mut self, b: &Batch) -> Result<(f32, f32, f32), NetError> {
        let n = b.len;
        let (sd, gd, ad) = (self.spec.state, self.spec.goal, self.spec.action);
        let (gamma, h) = (self.spec.gamma, self.spec.q_bound);
        let mut w = std::mem::take(&mut self.work);
        // Targets from the current networks.
        let s2g = cat_rows(&[(&b.s2, sd), (&b.g, gd)], n);
        let mut a2 = Vec::new();
        self.act(&s2g, n, &mut a2);
        let q2 = self.q_values(&cat_rows(&[(&s2g, sd + gd), (&a2, ad)], n), n);
        let y: Vec<f32> = (0..n).map(|r| td_target(b.r[r], b.term[r], q2[r], gamma, h)).collect();
        // Critic step on mean (Q − y)², with Q = −H·σ(z + q_off): dL/dz = 2(Q − y)/n · (−H·σ(1 − σ)).
        let sg_in = cat_rows(&[(&b.s, sd), (&b.g, gd)], n);
        let sga = cat_rows(&[(&sg_in, sd + gd), (&b.a, ad)], n);
        let z = self.critic.forward_train(&sga, n, &mut w.critic);
        let (mut loss_c, mut sum_q) = (0.0f64, 0.0f64);
        w.d_out.clear();
        for (z, y) in z.iter().zip(&y) {
            let sg = sigmoid1(z + self.q_off);
            let q = -h * sg;
            loss_c += f64::from((q - y) * (q - y));
            sum_q += f64::from(q);
            w.d_out.push(2.0 * (q - y) / n as f32 * (-h * sg * (1.0 - sg)));
        }
        let (critic_loss, mean_q) = ((loss_c / n as f64) as f32, (sum_q / n as f64) as f32);
        if !critic_loss.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("critic"));
        }
        w.grads.clear();
        w.grads.resize(self.critic.params().len(), 0.0);
        self.critic.backward(&sga, &mut w.critic, &w.d_out, Some(&mut w.grads), None);
        self.opt_critic.step(self.critic.params_mut(), &w.grads, self.spec.lr_critic);
        // Actor step maximising mean Q(s, g, π(s, g)) through the just-updated critic; only the actor moves.
        let u = self.actor.forward_train(&sg_in, n, &mut w.actor);
        let th: Vec<f32> = u.iter().map(|v| v.tanh()).collect();
        let pi: Vec<f32> = th.iter().enumerate().map(|(i, t)| t * self.scale[i % ad] + self.offset[i % ad]).collect();
        let sgpi = cat_rows(&[(&sg_in, sd + gd), (&pi, ad)], n);
        let z = self.critic.forward_train(&sgpi, n, &mut w.critic);
        let mut sum_q = 0.0f64;
        w.d_out.clear();
        for z in z {
            let sg = sigmoid1(z + self.q_off);
            sum_q += f64::from(-h * sg);
            // loss = −mean Q: dL/dz = −(1/n)·(−H·σ(1 − σ)).
            w.d_out.push(h * sg * (1.0 - sg) / n as f32);
        }
        let l2 = self.spec.action_l2;
        let penalty = if l2 > 0.0 { f64::from(l2) * th.iter().map(|t| f64::from(t * t)).sum::<f64>() } else { 0.0 };
        let actor_loss = ((-sum_q + penalty / ad as f64) / n as f64) as f32;
        if !actor_loss.is_finite() {
            self.work = w;
            return Err(NetError::NonFinite("actor"));
        }
        self.critic.backward(&sgpi, &mut w.critic, &w.d_out, None, Some(&mut w.d_in));
        // dL/du = (dL/dπ · b + 2λt/(n·ad)) · (1 − t²) with t = tanh u, dL/dπ being the action columns of the
        // critic's input gradient and the second term the action penalty's.
        let width = sd + gd + ad;
        let pen = 2.0 * l2 / (n * ad) as f32;
        w.d_out.clear();
        for (r, row) in w.d_in.chunks_exact(width).enumerate() {
            for (j, g) in row[sd + gd..].iter().enumerate() {
                let t = th[r * ad + j];
                let d = if l2 > 0.0 { g * self.scale[j] + pen * t } else { g * self.scale[j] };
                w.d_out.push(d * (1.0 - t * t));
            }
        }
        w.grads.clear();
        w.grads.resize(self.actor.params().len(), 0.0);
        self.actor.backward(&sg_in, &mut w.actor, &w.d_out, Some(&mut w.grads), None);
        self.opt_actor.step(self.actor.params_mut(), &w.grads, self.spec.lr_actor);
        self.work = w;
        Ok((critic_loss, actor_loss, mean_q))
    }

    /// Replaces both Adam states by fresh ones with another ε (for tests against other optimisers).
    #[cfg(test)]
    fn reset_adam(&mut self, eps: f32) {
        self.opt_actor = Adam::with_epsilon(self.actor.params().len(), eps);
        self.opt_critic = Adam::with_epsilon(self.critic.params().len(), eps);
    }

    /// All actor and critic parameters, flattened (for tests and diagnostics).
    pub fn weights(&self) -> Vec<f32> {
        let mut v = self.actor.params().to_vec();
        v.extend_from_slice(self.critic.params());
        v
    }

    /// Encodes actor, critic and both Adam states.
    pub fn to_bytes(&self) -> Result<[Vec<u8>; 4], NetError> {
        Ok([self.actor.to_bytes(), self.critic.to_bytes(), self.opt_actor.to_bytes(), self.opt_critic.to_bytes()])
    }

    /// Restores what [`Ddpg::to_bytes`] wrote (the spec must match); on error nothing is changed.
    ///
    /// Sections written by the burn networks (commit 302c573 and older) load their weights only
    /// ([`Restored::WeightsOnly`]): enough to evaluate, inspect or plot a run, not to resume its training exactly.
    pub fn load_bytes(&mut self, parts: &[Vec<u8>; 4]) -> Result<Restored, NetError> {
        let (mut actor, mut critic) = (self.actor.clone(), self.critic.clone());
        if !DenseNet::is_native(&parts[0]) {
            let w = |like: &DenseNet, bytes: &[u8], what: &str| -> Result<Vec<f32>, NetError> {
                legacy_weights(like, bytes).map_err(|e| NetError::Record(format!("{what} network: {e}")))
            };
            let (wa, wc) = (w(&actor, &parts[0], "actor")?, w(&critic, &parts[1], "critic")?);
            actor.set_params(wa).map_err(|e| NetError::Record(format!("actor {e}")))?;
            critic.set_params(wc).map_err(|e| NetError::Record(format!("critic {e}")))?;
            self.opt_actor = Adam::new(actor.params().len());
            self.opt_critic = Adam::new(critic.params().len());
            (self.actor, self.critic) = (actor, critic);
            return Ok(Restored::WeightsOnly);
        }
        actor.load_bytes(&parts[0]).map_err(|e| NetError::Record(format!("actor {e}")))?;
        critic.load_bytes(&parts[1]).map_err(|e| NetError::Record(format!("critic {e}")))?;
        let opt_actor =
            Adam::from_bytes(&parts[2], actor.params().len()).map_err(|e| NetError::Record(format!("actor {e}")))?;
        let opt_critic =
            Adam::from_bytes(&parts[3], critic.params().len()).map_err(|e| NetError::Record(format!("critic {e}")))?;
        (self.actor, self.critic, self.opt_actor, self.opt_critic) = (actor, critic, opt_actor, opt_critic);
        Ok(Restored::Exact)
    }
}

/// What [`Ddpg::load_bytes`] restored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Restored {
    /// Weights and optimiser states: training continues exactly.
    Exact,
    /// Weights only (a checkpoint of the burn networks); the Adam states are fresh.
    WeightsOnly,
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(feature = "burn-checkpoints")]
    use crate::legacy::encode_pair;
    use burn::optim::{AdamConfig, ModuleOptimizer};
    use burn::prelude::*;
    use burn::tensor::TensorData;
    use hacesak_env::make_rng;
    use rand::RngExt;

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
            action_l2: 0.0,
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

    /// The DDPG update as this crate ran it on burn's autodiff (up to commit 302c573), kept as the reference the
    /// hand-written backward pass is checked against.
    struct BurnDdpg {
        spec: NetSpec,
        actor: Mlp,
        critic: Mlp,
        opt_actor: ModuleOptimizer,
        opt_critic: ModuleOptimizer,
    }

    impl BurnDdpg {
        fn new(spec: NetSpec, rng: &mut Rng) -> Self {
            let dev = Device::flex().autodiff();
            let actor = Mlp::new(spec.state + spec.goal, &spec.hidden, spec.action, rng, &dev);
            let critic = Mlp::new(spec.state + spec.goal + spec.action, &spec.hidden, 1, rng, &dev);
            // burn adds ε·√(1 − β₂ᵗ) to √v where TF adds ε; with ε this small neither matters.
            let adam = || AdamConfig::new().with_epsilon(1e-12).init();
            Self { spec, actor, critic, opt_actor: adam(), opt_critic: adam() }
        }

        fn rows(v: Vec<f32>, n: usize, d: usize) -> Tensor<2> {
            Tensor::from_data(TensorData::new(v, [n, d]), &Device::flex().autodiff())
        }

        fn bounds(&self, n: usize) -> (Tensor<2>, Tensor<2>) {
            let a = self.spec.action;
            let scale: Vec<f32> =
                self.spec.action_low.iter().zip(&self.spec.action_high).map(|(l, h)| (h - l) / 2.0).collect();
            let offset: Vec<f32> = self.spec.action_high.iter().zip(&scale).map(|(h, b)| h - b).collect();
            let rep = |v: &[f32]| v.iter().copied().cycle().take(n * a).collect::<Vec<_>>();
            (Self::rows(rep(&scale), n, a), Self::rows(rep(&offset), n, a))
        }

        fn critic_out(&self, x: Tensor<2>) -> Tensor<2> {
            burn::tensor::activation::sigmoid(self.critic.forward(x).add_scalar(q_offset(self.spec.q_bound)))
                .mul_scalar(-self.spec.q_bound)
        }

        fn update(&mut self, b: &Batch) -> (f32, f32, f32) {
            use burn::optim::GradientsParams;
            let n = b.len;
            let (sd, gd, ad) = (self.spec.state, self.spec.goal, self.spec.action);
            let (sb, ob) = self.bounds(n);
            let s2g = Self::rows(cat_rows(&[(&b.s2, sd), (&b.g, gd)], n), n, sd + gd);
            let a2 = (self.actor.forward(s2g.clone()).tanh() * sb.clone() + ob.clone()).detach();
            let q2: Vec<f32> =
                self.critic_out(Tensor::cat(vec![s2g, a2], 1)).detach().into_data().try_into_vec().unwrap();
            let (gamma, h) = (self.spec.gamma, self.spec.q_bound);
            let y: Vec<f32> = (0..n).map(|r| td_target(b.r[r], b.term[r], q2[r], gamma, h)).collect();
            let sga = Self::rows(cat_rows(&[(&b.s, sd), (&b.g, gd), (&b.a, ad)], n), n, sd + gd + ad);
            let q = self.critic_out(sga);
            let mean_q = q.clone().mean().into_scalar();
            let loss_c = (q - Self::rows(y, n, 1)).powi_scalar(2).mean();
            let critic_loss = loss_c.clone().into_scalar();
            let grads = GradientsParams::from_grads(loss_c.backward(), &self.critic);
            self.critic = self.opt_critic.step(self.spec.lr_critic, self.critic.clone(), grads);
            let sg = Self::rows(cat_rows(&[(&b.s, sd), (&b.g, gd)], n), n, sd + gd);
            let pi = self.actor.forward(sg.clone()).tanh() * sb + ob;
            let loss_a = self.critic_out(Tensor::cat(vec![sg, pi], 1)).mean().neg();
            let actor_loss = loss_a.clone().into_scalar();
            let mut grads = loss_a.backward();
            let grads = GradientsParams::from_module(&mut grads, &self.actor);
            self.actor = self.opt_actor.step(self.spec.lr_actor, self.actor.clone(), grads);
            (critic_loss, actor_loss, mean_q)
        }

        fn weights(&self) -> Vec<f32> {
            let mut v = self.actor.parameters();
            v.extend(self.critic.parameters());
            v
        }
    }

    fn random_batch(spec: &NetSpec, n: usize, rng: &mut Rng) -> Batch {
        let mut b = Batch { len: n, ..Default::default() };
        for _ in 0..n {
            b.s.extend((0..spec.state).map(|_| rng.random_range(-1.0..1.0f32)));
            b.s2.extend((0..spec.state).map(|_| rng.random_range(-1.0..1.0f32)));
            b.g.extend((0..spec.goal).map(|_| rng.random_range(-1.0..1.0f32)));
            for (l, h) in spec.action_low.iter().zip(&spec.action_high) {
                b.a.push(rng.random_range(*l..*h));
            }
            b.r.push(if rng.random_range(0.0..1.0f32) < 0.2 { 0.0 } else { -1.0 });
            b.term.push(if b.r[b.r.len() - 1] == 0.0 { 1.0 } else { 0.0 });
        }
        b
    }

    #[test]
    fn updates_match_the_burn_autodiff_reference() {
        let sp = spec(10.0);
        let mut ours = Ddpg::new(sp.clone(), &mut make_rng(5, 0, 0));
        ours.reset_adam(1e-12);
        let mut reference = BurnDdpg::new(sp.clone(), &mut make_rng(5, 0, 0));
        assert_eq!(ours.weights(), reference.weights(), "same stream, same initial weights");
        let mut rng = make_rng(6, 0, 0);
        for step in 0..30 {
            let b = random_batch(&sp, 128, &mut rng);
            let (c1, a1, q1) = ours.update(&b).unwrap();
            let (c2, a2, q2) = reference.update(&b);
            for (x, y, what) in [(c1, c2, "critic loss"), (a1, a2, "actor loss"), (q1, q2, "mean Q")] {
                assert!((x - y).abs() <= 5e-4 * (1.0 + y.abs()), "step {step}: {what} {x} vs {y}");
            }
        }
        // Adam normalises each gradient, so float noise in near-zero gradients moves a few parameters apart by
        // part of a step (1e-3); a wrong gradient, or ε placed as burn places it, moves many (mean above 1e-3).
        let (w1, w2) = (ours.weights(), reference.weights());
        let diffs: Vec<f32> = w1.iter().zip(&w2).map(|(a, b)| (a - b).abs()).collect();
        let max = diffs.iter().copied().fold(0.0f32, f32::max);
        let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
        assert!(mean < 2e-4 && max < 2e-2, "weights differ: mean {mean}, max {max}");
        let x: Vec<f32> = (0..16 * 7).map(|i| ((i * 13) % 17) as f32 / 8.0 - 1.0).collect();
        let q_ref: Vec<f32> =
            reference.critic_out(BurnDdpg::rows(x.clone(), 16, 7)).into_data().try_into_vec().unwrap();
        for (a, b) in ours.q_values(&x, 16).iter().zip(&q_ref) {
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }

    #[test]
    fn the_action_penalty_keeps_the_actor_off_its_bounds() {
        // Rewards that favour the top of the first action's range drive a plain actor there; the penalty holds
        // it nearer the middle, from the same weights on the same batches.
        let sp = spec(10.0);
        let mean_abs_t = |l2: f32| {
            let mut d = Ddpg::new(NetSpec { action_l2: l2, ..sp.clone() }, &mut make_rng(3, 0, 0));
            let mut rng = make_rng(4, 0, 0);
            let mut loss = 0.0;
            for _ in 0..150 {
                let mut b = random_batch(&sp, 128, &mut rng);
                for (k, r) in b.r.iter_mut().enumerate() {
                    *r = if b.a[2 * k] > 1.0 { 0.0 } else { -1.0 };
                    b.term[k] = 1.0;
                }
                loss = d.update(&b).unwrap().1;
            }
            let x: Vec<f32> = (0..64 * 5).map(|_| rng.random_range(-1.0..1.0f32)).collect();
            let mut out = Vec::new();
            d.act(&x, 64, &mut out);
            let t = out.chunks_exact(2).map(|a| f64::from(a[0] / 2.0).abs()).sum::<f64>() / 64.0;
            (t, loss)
        };
        let ((plain, _), (held, loss)) = (mean_abs_t(0.0), mean_abs_t(20.0));
        assert!(plain > 0.9, "the plain actor goes to the rewarded bound: mean |a|/b {plain}");
        assert!(held < 0.8 * plain, "with the penalty: {held} vs {plain}");
        eprintln!("mean |a|/b: plain {plain:.3}, penalised {held:.3}; last penalised actor loss {loss:.3}");
    }

    #[cfg(feature = "burn-checkpoints")]
    #[test]
    fn checkpoints_of_the_burn_networks_load_their_weights_only() {
        let reference = BurnDdpg::new(spec(10.0), &mut make_rng(5, 0, 0));
        let old = encode_pair([(&reference.actor, &reference.opt_actor), (&reference.critic, &reference.opt_critic)])
            .unwrap();
        let mut d = Ddpg::new(spec(10.0), &mut make_rng(7, 0, 0));
        assert_ne!(d.weights(), reference.weights());
        assert_eq!(d.load_bytes(&old).unwrap(), Restored::WeightsOnly);
        assert_eq!(d.weights(), reference.weights());
        // A record of other widths, or bytes of neither format, is refused and changes nothing.
        let mut other = Ddpg::new(NetSpec { hidden: vec![32, 32], ..spec(10.0) }, &mut make_rng(7, 0, 0));
        let before = other.weights();
        let e = other.load_bytes(&old).unwrap_err().to_string();
        assert!(e.contains("does not fit"), "{e}");
        let e = other.load_bytes(&[vec![1, 2, 3], vec![], vec![], vec![]]).unwrap_err().to_string();
        assert!(e.contains("neither"), "{e}");
        assert_eq!(other.weights(), before);
        assert_eq!(d.load_bytes(&d.to_bytes().unwrap()).unwrap(), Restored::Exact);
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
