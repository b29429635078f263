//! Small dense ReLU networks with hand-written forward and backward passes on `matrixmultiply`'s single-threaded
//! SGEMM, and TensorFlow's Adam: the DDPG networks of every level ([`crate::nets`]).
//!
//! At HAC's sizes (batch 1024, three hidden layers of 64) an update is a handful of 1024×64×64 products; done
//! here without an autodiff graph or per-op allocations it took 1/1.57 of the time of the same update on burn's
//! autodiff, measured side by side (`cargo run --release -p hacesak-hac --example update_cost`; docs/results/speed.md).
//!
//! Layout: activations are row-major `n × width`; a layer's weights are row-major `input × output` (so a layer
//! is `y = x·W + b`), and a network's parameters are one flat vector `[W₀, b₀, W₁, b₁, …]`, the order in which
//! they are initialised, saved and reported.

use rand::RngExt;

use hacesak_env::Rng;

/// `c = a·b + beta·c` for an `m × k` matrix `a` and a `k × n` matrix `b`, given by their row and column
/// strides; `c` is row-major `m × n`.
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    (rsa, csa): (usize, usize),
    b: &[f32],
    (rsb, csb): (usize, usize),
    beta: f32,
    c: &mut [f32],
) {
    if m == 0 || n == 0 {
        return;
    }
    // The extents the strides reach must lie inside the slices (this keeps the unsafe call below sound).
    let reach = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs + 1;
    assert!(k == 0 || a.len() >= reach(m, k, rsa, csa), "gemm: a too short");
    assert!(k == 0 || b.len() >= reach(k, n, rsb, csb), "gemm: b too short");
    assert!(c.len() >= m * n, "gemm: c too short");
    // SAFETY: the asserts above keep every element the strides address inside `a`, `b` and `c`; `c` is a
    // distinct, exclusively borrowed slice.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// A multilayer perceptron with ReLU hidden layers and a linear output layer.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseNet {
    sizes: Vec<usize>,
    params: Vec<f32>,
}

/// The activations of one training forward pass, kept for the backward pass.
#[derive(Debug, Clone, Default)]
pub struct Tape {
    /// Output of each layer (after the ReLU for hidden layers).
    outs: Vec<Vec<f32>>,
    /// Two gradient buffers, swapped layer by layer.
    grad: [Vec<f32>; 2],
    n: usize,
}

impl DenseNet {
    /// Builds the network with HAC's initialisation from `rng`: hidden layers' weights and biases `U(±1/√fan_in)`,
    /// the output layer's `U(±3·10⁻³)`; per layer all weights (row-major `input × output`), then the biases.
    pub fn new(input: usize, hidden: &[usize], output: usize, rng: &mut Rng) -> Self {
        Self::with_output_bound(input, hidden, output, None, rng)
    }

    /// [`DenseNet::new`] with the output layer's weights drawn from `U(±out_bound / √fan_in)`, centred over
    /// the inputs of each output, and its bias zero, instead of HAC's `U(±3·10⁻³)` for both (`None`): a network
    /// whose outputs must spread over their range from the start (Lewis proposing actions). The draws are the
    /// burn networks' of older builds, in the same order.
    pub fn with_output_bound(
        input: usize,
        hidden: &[usize],
        output: usize,
        out_bound: Option<f32>,
        rng: &mut Rng,
    ) -> Self {
        let mut sizes = vec![input];
        sizes.extend_from_slice(hidden);
        sizes.push(output);
        let n = sizes.len() - 1;
        let mut params = Vec::new();
        for l in 0..n {
            let (i, o) = (sizes[l], sizes[l + 1]);
            let spread = l + 1 == n && out_bound.is_some();
            let bound = match (l + 1 == n, out_bound) {
                (true, None) => 3e-3,
                (true, Some(c)) => c / (i as f32).sqrt(),
                (false, _) => 1.0 / (i as f32).sqrt(),
            };
            let mut w: Vec<f32> = (0..i * o).map(|_| rng.random_range(-bound..=bound)).collect();
            if spread {
                // Centred over the inputs of each output: the ReLU features below are all positive, and a
                // common-mode part of the weights would only shift the output, not spread it over states.
                for c in 0..o {
                    let mean = (0..i).map(|r| w[r * o + c]).sum::<f32>() / i as f32;
                    (0..i).for_each(|r| w[r * o + c] -= mean);
                }
            }
            params.append(&mut w);
            if spread {
                params.extend(std::iter::repeat_n(0.0, o));
            } else {
                params.extend((0..o).map(|_| rng.random_range(-bound..=bound)));
            }
        }
        Self { sizes, params }
    }

    /// Sets the output layer's weights and biases to zero, so that the network outputs exactly 0 for every
    /// input until it learns (revision 3's Lewis).
    pub fn zero_output_layer(&mut self) {
        let off = Self::param_count(&self.sizes[..self.sizes.len() - 1]);
        self.params[off..].iter_mut().for_each(|p| *p = 0.0);
    }

    /// Layer widths, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Input width.
    pub fn input(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn output(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Every parameter, `[W₀, b₀, W₁, b₁, …]`.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// Every parameter, mutable (an optimiser's step).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Number of parameters a network of these widths has.
    pub fn param_count(sizes: &[usize]) -> usize {
        sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// Replaces every parameter; `params` must have [`DenseNet::param_count`] values.
    pub fn set_params(&mut self, params: Vec<f32>) -> Result<(), RecordError> {
        if params.len() != self.params.len() {
            return Err(RecordError::Count { what: NETWORK, want: self.params.len(), found: params.len() });
        }
        if let Some(index) = params.iter().position(|v| !v.is_finite()) {
            return Err(RecordError::NotFinite { what: NETWORK, index });
        }
        self.params = params;
        Ok(())
    }

    fn layer(&self, l: usize) -> (&[f32], &[f32]) {
        let off: usize = Self::param_count(&self.sizes[..=l]);
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        (&self.params[off..off + i * o], &self.params[off + i * o..off + i * o + o])
    }

    fn layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// `y = x·W + b`, with the ReLU unless `last`; `y` is resized to `n × output`.
    fn apply(&self, l: usize, x: &[f32], n: usize, y: &mut Vec<f32>) {
        let (w, b) = self.layer(l);
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        y.clear();
        for _ in 0..n {
            y.extend_from_slice(b);
        }
        gemm(n, i, o, x, (i, 1), w, (o, 1), 1.0, y);
        if l + 1 < self.layers() {
            // ReLU that keeps NaN (`f32::max` would turn it into 0 and hide a diverged network).
            for v in y.iter_mut() {
                if *v < 0.0 {
                    *v = 0.0;
                }
            }
        }
    }

    /// The network's output for `n` rows of `x` (`x.len() == n·input`), row-major `n × output`.
    pub fn forward(&self, x: &[f32], n: usize) -> Vec<f32> {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        self.apply(0, x, n, &mut a);
        for l in 1..self.layers() {
            self.apply(l, &a, n, &mut b);
            std::mem::swap(&mut a, &mut b);
        }
        a
    }

    /// As [`DenseNet::forward`], keeping the activations in `tape` for [`DenseNet::backward`]; returns the
    /// output.
    pub fn forward_train<'t>(&self, x: &[f32], n: usize, tape: &'t mut Tape) -> &'t [f32] {
        let k = self.layers();
        tape.outs.resize_with(k, Vec::new);
        tape.n = n;
        for l in 0..k {
            let (done, rest) = tape.outs.split_at_mut(l);
            let input = if l == 0 { x } else { &done[l - 1] };
            self.apply(l, input, n, &mut rest[0]);
        }
        &tape.outs[k - 1]
    }

    /// Back-propagates `d_out` (the loss gradient at the output of the pass recorded in `tape`, whose input was
    /// `x`): adds the parameter gradients to `grads` if given (laid out as the parameters), and writes the input
    /// gradient to `d_x` if given.
    pub fn backward(
        &self,
        x: &[f32],
        tape: &mut Tape,
        d_out: &[f32],
        mut grads: Option<&mut [f32]>,
        d_x: Option<&mut Vec<f32>>,
    ) {
        let n = tape.n;
        let k = self.layers();
        let [mut d, mut prev] = std::mem::take(&mut tape.grad);
        d.clear();
        d.extend_from_slice(d_out);
        let want_dx = d_x.is_some();
        for l in (0..k).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let input: &[f32] = if l == 0 { x } else { &tape.outs[l - 1] };
            if let Some(g) = grads.as_deref_mut() {
                let off = Self::param_count(&self.sizes[..=l]);
                let (gw, gb) = g[off..off + i * o + o].split_at_mut(i * o);
                // dW += xᵀ·d (x is n × i row-major: its transpose has strides (1, i)).
                gemm(i, n, o, input, (1, i), &d, (o, 1), 1.0, gw);
                for row in d.chunks_exact(o) {
                    for (s, v) in gb.iter_mut().zip(row) {
                        *s += v;
                    }
                }
            }
            if l > 0 || want_dx {
                let (w, _) = self.layer(l);
                prev.clear();
                prev.resize(n * i, 0.0);
                // dx = d·Wᵀ (W is i × o row-major: its transpose has strides (1, o)).
                gemm(n, o, i, &d, (o, 1), w, (1, o), 0.0, &mut prev);
                if l > 0 {
                    // Through the ReLU that produced this layer's input.
                    for (g, a) in prev.iter_mut().zip(input) {
                        *g = if *a > 0.0 { *g } else { 0.0 };
                    }
                }
                std::mem::swap(&mut d, &mut prev);
            }
        }
        if let Some(dx) = d_x {
            dx.clear();
            dx.extend_from_slice(&d);
        }
        tape.grad = [d, prev];
    }
}

/// Adam as TensorFlow 1 applies it (HAC's optimiser): `β₁ = 0.9`, `β₂ = 0.999`, and
/// `θ ← θ − lr·√(1 − β₂ᵗ)/(1 − β₁ᵗ) · m / (√v + ε)` with `ε = 10⁻⁸`.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
    eps: f32,
}

/// Adam's first-moment decay.
pub const BETA1: f32 = 0.9;
/// Adam's second-moment decay.
pub const BETA2: f32 = 0.999;
/// Adam's ε (added to `√v`).
pub const EPSILON: f32 = 1e-8;

impl Adam {
    /// A fresh state for `len` parameters.
    pub fn new(len: usize) -> Self {
        Self { m: vec![0.0; len], v: vec![0.0; len], t: 0, eps: EPSILON }
    }

    /// As [`Adam::new`] with another ε (tests compare against optimisers that place ε differently).
    pub fn with_epsilon(len: usize, eps: f32) -> Self {
        Self { eps, ..Self::new(len) }
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One step of `params` along `grads` with learning rate `lr`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], lr: f64) {
        self.t += 1;
        let t = self.t.min(i32::MAX as u64) as i32;
        let rate = (lr * (1.0 - f64::from(BETA2).powi(t)).sqrt() / (1.0 - f64::from(BETA1).powi(t))) as f32;
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *p -= rate * *m / (v.sqrt() + self.eps);
        }
    }

    /// Encodes the step count and both moments.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(24 + 8 * self.m.len());
        out.extend_from_slice(ADAM_MAGIC);
        out.extend_from_slice(&self.t.to_le_bytes());
        out.extend_from_slice(&(self.m.len() as u64).to_le_bytes());
        for x in self.m.iter().chain(&self.v) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }

    /// Decodes what [`Adam::to_bytes`] wrote, for `len` parameters.
    pub fn from_bytes(bytes: &[u8], len: usize) -> Result<Self, RecordError> {
        let body = bytes.strip_prefix(ADAM_MAGIC.as_slice()).ok_or_else(|| not_ours(bytes, OPTIMISER))?;
        let word = |i: usize| word(body, i).ok_or(RecordError::Truncated(OPTIMISER));
        let t = word(0)?;
        let n = word(1)? as usize;
        if n != len {
            return Err(RecordError::Count { what: OPTIMISER, want: len, found: n });
        }
        let vals = floats(OPTIMISER, &body[16..], 2 * len)?;
        let (m, v) = vals.split_at(len);
        Ok(Self { m: m.to_vec(), v: v.to_vec(), t, eps: EPSILON })
    }
}

const NET_MAGIC: &[u8; 8] = b"HSKNET\x00\x01";
const ADAM_MAGIC: &[u8; 8] = b"HSKADM\x00\x01";

/// What [`RecordError`]s name: a network, or an optimiser state.
const NETWORK: &str = "network";
const OPTIMISER: &str = "optimiser state";

/// Why stored network or optimiser bytes could not be loaded (each names what it was reading).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// Not bytes this build writes (an older build's burn record, or something else).
    #[error("{0}: not in this build's format")]
    Foreign(&'static str),
    /// This build's magic with a format version it does not know.
    #[error("{0}: unknown format version")]
    Version(&'static str),
    /// The bytes end before their header does.
    #[error("{0}: truncated")]
    Truncated(&'static str),
    /// A different number of parameters than the network has.
    #[error("{what}: expected {want} parameters, found {found}")]
    Count {
        /// Network or optimiser state.
        what: &'static str,
        /// The network's.
        want: usize,
        /// The bytes'.
        found: usize,
    },
    /// Layer widths other than the network's.
    #[error("{what}: widths {found:?}, expected {want:?}")]
    Widths {
        /// What was read, as the record names it (`network`).
        what: &'static str,
        /// The network's.
        want: Vec<usize>,
        /// The bytes'.
        found: Vec<usize>,
    },
    /// A value section of the wrong length.
    #[error("{what}: expected {want} bytes of values, found {found}")]
    Length {
        /// Network or optimiser state.
        what: &'static str,
        /// Bytes expected.
        want: usize,
        /// Bytes found.
        found: usize,
    },
    /// A NaN or infinite parameter.
    #[error("{what}: parameter {index} is not finite")]
    NotFinite {
        /// What was read, as the record names it (`network`).
        what: &'static str,
        /// The parameter's index in the network's flat parameter vector.
        index: usize,
    },
}

fn not_ours(bytes: &[u8], what: &'static str) -> RecordError {
    if !DenseNet::is_native(bytes) { RecordError::Foreign(what) } else { RecordError::Version(what) }
}

/// The `i`-th little-endian `u64` of `body`, if it is there.
fn word(body: &[u8], i: usize) -> Option<u64> {
    body.get(8 * i..8 * i + 8).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes)
}

fn floats(what: &'static str, bytes: &[u8], count: usize) -> Result<Vec<f32>, RecordError> {
    if bytes.len() != 4 * count {
        return Err(RecordError::Length { what, want: 4 * count, found: bytes.len() });
    }
    Ok(bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

impl DenseNet {
    /// Encodes the widths and parameters.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + 8 * self.sizes.len() + 4 * self.params.len());
        out.extend_from_slice(NET_MAGIC);
        out.extend_from_slice(&(self.sizes.len() as u64).to_le_bytes());
        for s in &self.sizes {
            out.extend_from_slice(&(*s as u64).to_le_bytes());
        }
        for p in &self.params {
            out.extend_from_slice(&p.to_le_bytes());
        }
        out
    }

    /// Whether `bytes` are in this build's network format (as opposed to an older build's burn record).
    pub fn is_native(bytes: &[u8]) -> bool {
        bytes.starts_with(b"HSK")
    }

    /// Loads what [`DenseNet::to_bytes`] wrote into this network; the widths must be this network's.
    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        let body = bytes.strip_prefix(NET_MAGIC.as_slice()).ok_or_else(|| not_ours(bytes, NETWORK))?;
        let word = |i: usize| word(body, i).ok_or(RecordError::Truncated(NETWORK));
        let k = word(0)? as usize;
        // The count is checked before the widths are read, so that a corrupt count allocates nothing.
        if k != self.sizes.len() {
            let found = (1..=k.min(self.sizes.len() + 1)).filter_map(|i| word(i).ok()).map(|v| v as usize).collect();
            return Err(RecordError::Widths { what: NETWORK, want: self.sizes.clone(), found });
        }
        let sizes = (1..=k).map(|i| word(i).map(|v| v as usize)).collect::<Result<Vec<_>, _>>()?;
        if sizes != self.sizes {
            return Err(RecordError::Widths { what: NETWORK, want: self.sizes.clone(), found: sizes });
        }
        let vals = floats(NETWORK, &body[8 * (k + 1)..], self.params.len())?;
        self.set_params(vals)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    fn net() -> DenseNet {
        DenseNet::new(5, &[7, 6], 3, &mut make_rng(3, 0, 0))
    }

    fn loss(net: &DenseNet, x: &[f32], n: usize, w: &[f32]) -> f64 {
        net.forward(x, n).iter().zip(w).map(|(y, w)| f64::from(y * w)).sum()
    }

    #[test]
    fn initialisation_bounds_and_layout() {
        let net = net();
        assert_eq!(net.params().len(), DenseNet::param_count(&[5, 7, 6, 3]));
        assert_eq!(net.params().len(), 5 * 7 + 7 + 7 * 6 + 6 + 6 * 3 + 3);
        let b0 = 1.0 / 5f32.sqrt();
        assert!(net.params()[..42].iter().all(|v| v.abs() <= b0));
        assert!(net.params()[42 + 48..].iter().all(|v| v.abs() <= 3e-3));
        // Same stream, same network.
        assert_eq!(net, DenseNet::new(5, &[7, 6], 3, &mut make_rng(3, 0, 0)));
    }

    #[test]
    fn forward_matches_a_naive_evaluation_and_the_training_pass() {
        let net = net();
        let n = 4;
        let x: Vec<f32> = (0..n * 5).map(|i| ((i * 37) % 11) as f32 / 5.0 - 1.0).collect();
        let mut h: Vec<f32> = x.clone();
        for l in 0..3 {
            let (w, b) = net.layer(l);
            let (i, o) = (net.sizes[l], net.sizes[l + 1]);
            let mut y = vec![0.0f32; n * o];
            for r in 0..n {
                for c in 0..o {
                    let mut s = b[c];
                    for j in 0..i {
                        s += h[r * i + j] * w[j * o + c];
                    }
                    y[r * o + c] = if l < 2 { s.max(0.0) } else { s };
                }
            }
            h = y;
        }
        let fast = net.forward(&x, n);
        for (a, b) in fast.iter().zip(&h) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let mut tape = Tape::default();
        assert_eq!(net.forward_train(&x, n, &mut tape), fast.as_slice());
    }

    #[test]
    fn a_nan_weight_reaches_the_output() {
        let mut net = net();
        net.params[0] = f32::NAN;
        let x = vec![0.5f32; 2 * 5];
        assert!(net.forward(&x, 2).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn gradients_match_finite_differences() {
        let net = DenseNet::new(5, &[16, 12], 3, &mut make_rng(4, 0, 0));
        let n = 6;
        let x: Vec<f32> = (0..n * 5).map(|i| ((i * 53) % 13) as f32 / 6.0 - 1.0).collect();
        let w: Vec<f32> = (0..n * 3).map(|i| ((i * 7) % 5) as f32 - 2.5).collect();
        let mut tape = Tape::default();
        net.forward_train(&x, n, &mut tape);
        let mut grads = vec![0.0; net.params().len()];
        let mut dx = Vec::new();
        net.backward(&x, &mut tape, &w, Some(&mut grads), Some(&mut dx));
        // Central differences in f64 are exact for this piecewise-linear loss unless a nudge flips a ReLU, which
        // only a few parameters can do.
        let eps = 1e-3f32;
        let mut off = 0;
        for (p, g) in grads.iter().enumerate() {
            let (mut up, mut down) = (net.clone(), net.clone());
            up.params[p] += eps;
            down.params[p] -= eps;
            let fd = (loss(&up, &x, n, &w) - loss(&down, &x, n, &w)) / (2.0 * f64::from(eps));
            if (fd - f64::from(*g)).abs() > 1e-2 * (1.0 + fd.abs()) {
                off += 1;
            }
        }
        assert!(off <= net.params().len() / 20, "{off} of {} gradients differ", net.params().len());
        let nonzero = grads.iter().filter(|g| **g != 0.0).count();
        assert!(nonzero > net.params().len() / 2, "gradients mostly zero: {nonzero} of {}", net.params().len());
        for j in 0..x.len() {
            let (mut up, mut down) = (x.clone(), x.clone());
            up[j] += eps;
            down[j] -= eps;
            let fd = (loss(&net, &up, n, &w) - loss(&net, &down, n, &w)) / (2.0 * f64::from(eps));
            assert!((fd - f64::from(dx[j])).abs() < 2e-2 * (1.0 + fd.abs()), "input {j}: {} vs {fd}", dx[j]);
        }
        // Gradients accumulate into what `grads` held.
        let mut twice = grads.clone();
        net.forward_train(&x, n, &mut tape);
        net.backward(&x, &mut tape, &w, Some(&mut twice), None);
        for (a, b) in twice.iter().zip(&grads) {
            assert!((a - 2.0 * b).abs() <= 1e-6 * (1.0 + b.abs()));
        }
    }

    #[test]
    fn adam_follows_tensorflow_on_one_parameter() {
        // TF1: lr_t = lr·√(1−β₂ᵗ)/(1−β₁ᵗ); θ −= lr_t·m/(√v + ε). With a constant gradient g, m/√v → sign(g)
        // after bias correction, so each step moves θ by about lr.
        let mut adam = Adam::new(1);
        let mut p = [1.0f32];
        adam.step(&mut p, &[0.5], 1e-3);
        let (m, v) = (0.1 * 0.5, 0.001 * 0.25);
        let rate = 1e-3 * (1.0f64 - 0.999).sqrt() / (1.0 - 0.9);
        let want = 1.0 - rate * m / (f64::sqrt(v) + 1e-8);
        assert!((f64::from(p[0]) - want).abs() < 1e-7, "{} vs {want}", p[0]);
        assert!((f64::from(p[0]) - (1.0 - 1e-3)).abs() < 1e-6);
        for _ in 0..9 {
            adam.step(&mut p, &[0.5], 1e-3);
        }
        assert_eq!(adam.steps(), 10);
        assert!((p[0] - (1.0 - 1e-2)).abs() < 1e-5, "{}", p[0]);
    }

    #[test]
    fn bytes_round_trip_and_bad_bytes_are_refused() {
        let mut a = net();
        let mut adam = Adam::new(a.params().len());
        let g = vec![0.1; a.params().len()];
        adam.step(&mut a.params, &g, 1e-3);
        let mut b = DenseNet::new(5, &[7, 6], 3, &mut make_rng(9, 0, 0));
        b.load_bytes(&a.to_bytes()).unwrap();
        assert_eq!(a, b);
        assert_eq!(Adam::from_bytes(&adam.to_bytes(), a.params().len()).unwrap(), adam);
        let bytes = a.to_bytes();
        let n = a.params().len();
        let short = b.load_bytes(&bytes[..bytes.len() - 1]).unwrap_err();
        assert_eq!(short, RecordError::Length { what: NETWORK, want: 4 * n, found: 4 * n - 1 });
        let mut other = DenseNet::new(5, &[7, 7], 3, &mut make_rng(9, 0, 0));
        let widths = RecordError::Widths { what: NETWORK, want: vec![5, 7, 7, 3], found: vec![5, 7, 6, 3] };
        assert_eq!(other.load_bytes(&bytes).unwrap_err(), widths);
        assert_eq!(b.load_bytes(b"BURNPACK....").unwrap_err(), RecordError::Foreign(NETWORK));
        assert_eq!(b.load_bytes(b"HSKNET\x00\x02....").unwrap_err(), RecordError::Version(NETWORK));
        assert_eq!(b.load_bytes(b"HSKNET\x00\x01\x03").unwrap_err(), RecordError::Truncated(NETWORK));
        let mut deeper = bytes.clone();
        deeper[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(
            matches!(b.load_bytes(&deeper).unwrap_err(), RecordError::Widths { .. }),
            "a huge count allocates nothing"
        );
        let mut nan = bytes.clone();
        let at = nan.len() - 4;
        nan[at..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(b.load_bytes(&nan).unwrap_err(), RecordError::NotFinite { what: NETWORK, index: n - 1 });
        let count = RecordError::Count { what: OPTIMISER, want: 3, found: n };
        assert_eq!(Adam::from_bytes(&adam.to_bytes(), 3).unwrap_err(), count);
        assert_eq!(Adam::from_bytes(&adam.to_bytes()[..12], n).unwrap_err(), RecordError::Truncated(OPTIMISER));
        assert_eq!(count.to_string(), format!("optimiser state: expected 3 parameters, found {n}"));
    }
}
