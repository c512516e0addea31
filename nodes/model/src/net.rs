//! The networks: a CNN feature extractor over RGB-D patches and fully
//! connected heads. Parameters live in a `tch::nn::VarStore` under fixed
//! path names (`feature.*`, `mean.*`, `kernel.*`, `cnp.*`), which are the
//! tensor names of a checkpoint.

use tch::nn::{self, Module};
use tch::Tensor;

use crate::config::ModelConfig;

/// Conv(3x3, stride 2, ReLU) x n, flatten, FC + ReLU to `feature_dim`.
#[derive(Debug)]
pub struct FeatureExtractor {
    convs: Vec<nn::Conv2D>,
    fc: nn::Linear,
}

impl FeatureExtractor {
    pub fn new(p: nn::Path, config: &ModelConfig, rows: i64, cols: i64) -> Self {
        let mut convs = Vec::new();
        let mut c_in = 4;
        let (mut h, mut w) = (rows, cols);
        for (i, &c) in config.conv_channels.iter().enumerate() {
            let cfg = nn::ConvConfig {
                stride: 2,
                padding: 1,
                ..Default::default()
            };
            convs.push(nn::conv2d(&p / format!("conv{i}"), c_in, c, 3, cfg));
            c_in = c;
            h = (h + 1) / 2;
            w = (w + 1) / 2;
        }
        let fc = nn::linear(
            &p / "fc",
            c_in * h * w,
            config.feature_dim,
            Default::default(),
        );
        Self { convs, fc }
    }

    pub fn forward(&self, patches: &Tensor) -> Tensor {
        let mut x = patches.shallow_clone();
        for conv in &self.convs {
            x = conv.forward(&x).relu();
        }
        self.fc.forward(&x.flatten(1, -1)).relu()
    }

    /// `forward` without gradients, in batches of `INFERENCE_BATCH`
    /// patches: a whole grid's activations (1,440 patches: ~24 MB a layer)
    /// overflow the CPU's caches, and measured on two cores 128 at a time
    /// takes half as long (32 ms against 71 for 1,440). The last batch is
    /// padded with zero patches to a multiple of `BATCH_STEP`: oneDNN
    /// compiles a convolution for each new batch size it meets (measured:
    /// 2-9 ms the first time, against 0.5-5 for the same size again), and
    /// the changed patches of an episode's observations come in every
    /// count, so unpadded almost every decision paid for a compile.
    pub fn features(&self, patches: &Tensor) -> Tensor {
        let _guard = tch::no_grad_guard();
        let parts: Vec<Tensor> = patches
            .split(Self::INFERENCE_BATCH, 0)
            .iter()
            .map(|p| {
                let n = p.size()[0];
                let padded = (n + Self::BATCH_STEP - 1) / Self::BATCH_STEP * Self::BATCH_STEP;
                if padded == n {
                    return self.forward(p);
                }
                // Each patch's features depend on that patch alone, so the
                // padding changes no real row.
                let zeros = zero_patches_like(p, padded - n);
                self.forward(&Tensor::cat(&[p.shallow_clone(), zeros], 0))
                    .narrow(0, 0, n)
            })
            .collect();
        Tensor::cat(&parts, 0)
    }

    pub const INFERENCE_BATCH: i64 = 128;
    /// Batch sizes are multiples of this (`features`).
    pub const BATCH_STEP: i64 = 32;

    /// Every batch size `features` runs the network at.
    pub fn batch_sizes() -> impl Iterator<Item = i64> {
        (Self::BATCH_STEP..=Self::INFERENCE_BATCH).step_by(Self::BATCH_STEP as usize)
    }
}

/// `n` zero patches in the memory layout of `p` ([N, C, H, W], either
/// contiguous or channels-last), so a batch built from both keeps it.
fn zero_patches_like(p: &Tensor, n: i64) -> Tensor {
    let (s, opts) = (p.size(), (p.kind(), p.device()));
    if p.dim() == 4 && p.stride()[1] == 1 && s[1] > 1 {
        Tensor::zeros([n, s[2], s[3], s[1]], opts).permute([0, 3, 1, 2])
    } else {
        let mut shape = s;
        shape[0] = n;
        Tensor::zeros(&shape, opts)
    }
}

/// Linear layers with ReLU between them (none after the last).
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
}

impl Mlp {
    pub fn new(p: nn::Path, input: i64, hidden: &[i64], output: i64) -> Self {
        let mut layers = Vec::new();
        let mut d = input;
        for (i, &h) in hidden.iter().chain(std::iter::once(&output)).enumerate() {
            layers.push(nn::linear(&p / format!("fc{i}"), d, h, Default::default()));
            d = h;
        }
        Self { layers }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_from(1, self.layers[0].forward(x))
    }

    /// `forward` of every concatenation `[rows[p], cols[a]]`, in p-major
    /// order ([P * A, output]): the first layer's product with each part
    /// is taken once and summed per pair, so P rows meet A columns for the
    /// cost of P + A products instead of P * A.
    pub fn forward_pairs(&self, rows: &Tensor, cols: &Tensor) -> Tensor {
        let first = &self.layers[0];
        let split = rows.size()[1];
        let w_rows = first.ws.narrow(1, 0, split);
        let w_cols = first.ws.narrow(1, split, first.ws.size()[1] - split);
        let from_rows = rows.matmul(&w_rows.tr());
        let mut from_cols = cols.matmul(&w_cols.tr());
        if let Some(b) = &first.bs {
            from_cols += b;
        }
        let (p, a) = (rows.size()[0], cols.size()[0]);
        let sums = (from_rows.unsqueeze(1) + from_cols.unsqueeze(0)).reshape([p * a, -1]);
        self.forward_from(1, sums)
    }

    /// The layers from `start` on, `x` being layer `start - 1`'s output
    /// before its ReLU.
    fn forward_from(&self, start: usize, mut x: Tensor) -> Tensor {
        for l in &self.layers[start..] {
            x = l.forward(&x.relu());
        }
        x
    }
}

/// Feature extractor + deep mean head: the SL model, kCMD's theta_f and
/// theta_m, and the network iMAML adapts.
#[derive(Debug)]
pub struct MeanNet {
    pub feature: FeatureExtractor,
    pub head: Mlp,
}

impl MeanNet {
    pub fn new(p: &nn::Path, config: &ModelConfig, rows: i64, cols: i64) -> Self {
        Self {
            feature: FeatureExtractor::new(p / "feature", config, rows, cols),
            head: Mlp::new(p / "mean", config.feature_dim + 2, &config.mean_hidden, 1),
        }
    }

    /// Mean from precomputed features [N, F] and action features [N, 2].
    pub fn mean_from_features(&self, features: &Tensor, action: &Tensor) -> Tensor {
        self.head
            .forward(&Tensor::cat(&[features, action], 1))
            .squeeze_dim(1)
    }

    pub fn forward(&self, patches: &Tensor, action: &Tensor) -> Tensor {
        self.mean_from_features(&self.feature.forward(patches), action)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn pairs_share_the_first_layer_and_match_the_concatenations() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let mlp = Mlp::new(vs.root(), 5, &[7, 6], 3);
        let rows = Tensor::randn([4, 3], (tch::Kind::Float, tch::Device::Cpu));
        let cols = Tensor::randn([2, 2], (tch::Kind::Float, tch::Device::Cpu));
        let pairs = tch::no_grad(|| mlp.forward_pairs(&rows, &cols));
        assert_eq!(pairs.size(), [8, 3]);
        for p in 0..4 {
            for a in 0..2 {
                let x = Tensor::cat(&[rows.get(p), cols.get(a)], 0).unsqueeze(0);
                let want = tch::no_grad(|| mlp.forward(&x)).squeeze_dim(0);
                let got = pairs.get(p * 2 + a);
                assert!(got.allclose(&want, 1e-5, 1e-6, false), "pair ({p}, {a})");
            }
        }
    }

    #[test]
    fn features_in_batches_equal_one_forward_pass() {
        let config = crate::ModelFile::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
        )
        .unwrap()
        .model;
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let net = FeatureExtractor::new(vs.root(), &config, 32, 32);
        // A last batch that needs padding, and one that needs none.
        for n in [
            FeatureExtractor::INFERENCE_BATCH * 2 + 5,
            FeatureExtractor::INFERENCE_BATCH + FeatureExtractor::BATCH_STEP,
            3,
        ] {
            let x = Tensor::rand([n, 4, 32, 32], (tch::Kind::Float, tch::Device::Cpu));
            let whole = tch::no_grad(|| net.forward(&x));
            let batched = net.features(&x);
            assert_eq!(batched.size(), whole.size());
            assert!(batched.allclose(&whole, 1e-6, 1e-6, false), "{n} patches");
            assert!(!batched.requires_grad());
            // Channels-last, as the model node serves them.
            let last = x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]);
            assert!(
                net.features(&last).allclose(&whole, 1e-5, 1e-6, false),
                "{n} channels-last"
            );
        }
    }
}
