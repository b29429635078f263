//! The burn networks of older builds: DDPG's up to commit 302c573, the surprise explorer's up to its native
//! Lewis and Clark. Their checkpoints still load their weights (`eval`, `inspect`, `plot-episode`) in a build
//! with the `burn-checkpoints` feature; without it, such a checkpoint is refused with a message naming the
//! feature, and burn is not built at all. The tests keep the burn implementations as references.

#[cfg(any(test, feature = "burn-checkpoints"))]
mod burn_nets {
    use burn::module::{Module, Param};
    use burn::nn::{Linear, LinearConfig};
    use burn::prelude::*;
    #[cfg(feature = "burn-checkpoints")]
    use burn::store::ModuleRecord;
    #[cfg(feature = "burn-checkpoints")]
    use burn::tensor::Bytes;
    use burn::tensor::TensorData;
    use burn::tensor::activation::relu;
    use rand::RngExt;

    use hacesak_env::Rng;

    #[cfg(feature = "burn-checkpoints")]
    use crate::dense::DenseNet;

    /// A multilayer perceptron with ReLU hidden layers and a linear output.
    #[derive(Module, Debug)]
    pub struct Mlp {
        layers: Vec<Linear>,
    }

    impl Mlp {
        /// Builds the network with HAC's initialisation drawn from `rng`.
        pub fn new(input: usize, hidden: &[usize], output: usize, rng: &mut Rng, device: &Device) -> Self {
            Self::with_output_bound(input, hidden, output, None, rng, device)
        }

        /// [`Mlp::new`] with the output layer's weights drawn from `U(±out_bound / √fan_in)` and its bias zero,
        /// instead of HAC's `U(±3·10⁻³)` for both (`None`): a network whose outputs must spread from the start
        /// (Lewis proposing actions).
        pub fn with_output_bound(
            input: usize,
            hidden: &[usize],
            output: usize,
            out_bound: Option<f32>,
            rng: &mut Rng,
            device: &Device,
        ) -> Self {
            let mut sizes = vec![input];
            sizes.extend_from_slice(hidden);
            sizes.push(output);
            let n = sizes.len() - 1;
            let layers = (0..n)
                .map(|l| {
                    let (i, o) = (sizes[l], sizes[l + 1]);
                    let bound = match (l + 1 == n, out_bound) {
                        (true, None) => 3e-3,
                        (true, Some(c)) => c / (i as f32).sqrt(),
                        (false, _) => 1.0 / (i as f32).sqrt(),
                    };
                    let mut draw =
                        |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-bound..=bound)).collect() };
                    let mut lin = LinearConfig::new(i, o).init(device);
                    let mut w = draw(i * o);
                    if l + 1 == n && out_bound.is_some() {
                        // Centred over the inputs of each output: the ReLU features below are all positive, and a
                        // common-mode part of the weights would only shift the output, not spread it over states.
                        for c in 0..o {
                            let mean = (0..i).map(|r| w[r * o + c]).sum::<f32>() / i as f32;
                            (0..i).for_each(|r| w[r * o + c] -= mean);
                        }
                    }
                    lin.weight = Param::from_data(TensorData::new(w, [i, o]), device);
                    // A spread-out output layer starts without bias, so that no output starts pinned to one side.
                    let bias = if l + 1 == n && out_bound.is_some() { vec![0.0; o] } else { draw(o) };
                    lin.bias = Some(Param::from_data(TensorData::new(bias, [o]), device));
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

    /// The weights of a burn-record network shaped like `like` (checkpoints of commit 302c573 and older).
    #[cfg(feature = "burn-checkpoints")]
    pub fn legacy_weights(like: &DenseNet, bytes: &[u8]) -> Result<Vec<f32>, String> {
        let s = like.sizes();
        let hidden = &s[1..s.len() - 1];
        // The draws only shape the network; the record replaces them.
        let shape = Mlp::new(like.input(), hidden, like.output(), &mut hacesak_env::make_rng(0, 0, 0), &Device::flex());
        let rec = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
            .map_err(|e| format!("neither this build's format nor a burn record ({e:?})"))?;
        let m = shape.try_load_record(rec).map_err(|e| format!("burn record does not fit {s:?}: {e:?}"))?;
        Ok(m.parameters())
    }

    #[cfg(all(test, feature = "burn-checkpoints"))]
    fn record_err(e: burn::store::RecordError) -> String {
        format!("{e:?}")
    }

    /// Encodes two networks and their Adam states as `[net₀, net₁, opt₀, opt₁]` (burnpack bytes).
    #[cfg(all(test, feature = "burn-checkpoints"))]
    pub(crate) fn encode_pair(nets: [(&Mlp, &burn::optim::ModuleOptimizer); 2]) -> Result<[Vec<u8>; 4], String> {
        let net = |m: &Mlp| m.clone().into_record().into_bytes().map(|b| b.to_vec()).map_err(record_err);
        let opt = |o: &burn::optim::ModuleOptimizer| o.into_bytes().map(|b| b.to_vec()).map_err(record_err);
        Ok([net(nets[0].0)?, net(nets[1].0)?, opt(nets[0].1)?, opt(nets[1].1)?])
    }
}

#[cfg(any(test, feature = "burn-checkpoints"))]
pub use burn_nets::Mlp;
#[cfg(all(test, feature = "burn-checkpoints"))]
pub(crate) use burn_nets::encode_pair;
#[cfg(feature = "burn-checkpoints")]
pub use burn_nets::legacy_weights;

/// Without the `burn-checkpoints` feature: the refusal of a burn-format network.
#[cfg(not(feature = "burn-checkpoints"))]
pub fn legacy_weights(_like: &crate::dense::DenseNet, _bytes: &[u8]) -> Result<Vec<f32>, String> {
    Err(NO_FEATURE.to_string())
}

/// What a build without the `burn-checkpoints` feature says of a burn-format network.
pub const NO_FEATURE: &str = "not in this build's format: a network of an older build (burn), readable by a build \
     with the `burn-checkpoints` feature (`cargo build --release --features burn-checkpoints`)";

#[cfg(test)]
mod tests {
    /// Without the feature, a burn-format network is refused with a message that names the feature; with it,
    /// it loads (`nets::tests::checkpoints_of_the_burn_networks_load_their_weights_only`).
    #[cfg(not(feature = "burn-checkpoints"))]
    #[test]
    fn without_the_feature_burn_networks_are_refused_naming_it() {
        let like = crate::dense::DenseNet::new(3, &[4], 2, &mut hacesak_env::make_rng(0, 0, 0));
        let e = super::legacy_weights(&like, b"burnpack bytes").unwrap_err();
        assert!(e.contains("--features burn-checkpoints"), "{e}");
        let mut d = crate::nets::Ddpg::new(
            crate::nets::NetSpec {
                state: 1,
                goal: 1,
                action: 1,
                action_low: vec![-1.0],
                action_high: vec![1.0],
                hidden: vec![4],
                q_bound: 5.0,
                gamma: 0.9,
                lr_actor: 1e-3,
                lr_critic: 1e-3,
                action_l2: 0.0,
            },
            &mut hacesak_env::make_rng(0, 0, 0),
        );
        let e = d.load_bytes(&[b"old".to_vec(), b"old".to_vec(), vec![], vec![]]).unwrap_err().to_string();
        assert!(e.contains("burn-checkpoints"), "{e}");
    }
}
