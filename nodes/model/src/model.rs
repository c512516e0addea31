//! Volume models behind one interface: given a query batch and an online
//! support set (possibly empty), predict mean and variance of the scooped
//! volume. kCMD, DKMT and the kCMD split ablations are a [`DeepKernelGp`];
//! SL is its mean alone; CNP and iMAML are their own models.

use tch::nn::{self, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use crate::config::{ModelConfig, TrainConfig};
use crate::data::ScoopInputs;
use crate::gp::{self, softplus_positive, GpError};
use crate::net::{FeatureExtractor, MeanNet, Mlp};
use crate::train::SplitRule;

/// Training methods (`scoop train --method ...`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Sl,
    Kcmd,
    KcmdRandom,
    KcmdManual,
    /// Beyond the paper: kCMD (OT splits) whose kernel adds a constant, a
    /// shift shared by every scoop of a terrain, learned with the rest of
    /// the kernel on the fold models' residuals.
    KcmdOffset,
    /// Beyond the paper (its future work): kCMD (OT splits, trained the
    /// same way) whose kernel's output scale and noise are fitted again to
    /// each episode's support set when predicting: the MAP under a
    /// log-normal prior around the trained values (`ONLINE_PRIOR_SD`), over
    /// a grid of factors. The features, mean and lengthscale stay.
    KcmdAdapt,
    /// Beyond the paper: kCMD (OT splits, trained the same way) whose
    /// residual is a terrain-wide shift (kcmd-offset's constant) plus a
    /// part that two scoops share only if they look alike and lie close:
    /// the look's RBF times an RBF of the scoops' distance on the tray,
    /// its lengthscale learned with the rest of the kernel. What is hidden
    /// in a terrain is either all of it (a material unlike the training
    /// ones) or in a place (what lies beneath a patch), not shared by
    /// every far patch that looks the same (#13's ranking diagnosis).
    KcmdSpatial,
    /// Beyond the paper: kCMD (OT splits, trained the same way) whose
    /// residual adds to the look's part and kcmd-offset's terrain-wide
    /// shift a part that two scoops share because they lie close, whatever
    /// they look like: an RBF of their distance on the tray with its own
    /// scale and lengthscale, learned with the rest of the kernel. What a
    /// failed scoop says about the ground beneath it holds nearby (the
    /// hidden arrangement a camera cannot see is fixed in place), not at
    /// every far patch that looks the same.
    KcmdPlace,
    /// Beyond the paper: kcmd-place with the ground a scoop sweeps as its
    /// place: the RBF compares the start points and the end points of the
    /// two drags (start + drag length along the yaw), so scoops share it
    /// only where they drag over the same ground. The residual study found
    /// a terrain's residuals correlated between close scoops that drag the
    /// same way and not between close scoops that drag apart.
    KcmdPath,
    /// Beyond the paper: kCMD (OT splits, trained the same way) whose
    /// kernel compares only what two patches look like, not the depth and
    /// stiffness of the scoops (the paper's kernel takes the mean's
    /// features and both). The residual study found kCMD's kernel organised
    /// by the action: far scoops of another depth linked at +0.48 against
    /// +0.63 for the same action, while their residuals differ by 0.05, and
    /// scoops on another material linked as those on the same one, while
    /// theirs differ by 0.13. Without the action the kernel can only link
    /// by the look; every action at a patch shares one embedding.
    KcmdLook,
    /// Beyond the paper: kcmd-offset whose terrain-wide shift also depends
    /// on how the scoop presses: its kernel adds an RBF over the scoop's
    /// depth and stiffness alone, with its own scale and lengthscale,
    /// learned with the rest of the kernel. What lies under a terrain's
    /// surface (a buried layer, rock among the grains, compaction) is met
    /// by every scoop that digs as deep and as stiffly, wherever it digs
    /// and whatever the surface looks like: on a terrain whose deep hard
    /// scoops stop on the arm's force limit, a jam says so of every deep
    /// hard scoop, and the shallow or compliant ones keep their promise.
    KcmdPress,
    /// Beyond the paper: kCMD (OT splits, trained the same way) whose
    /// likelihood expects failed scoops: an outcome is either a failure
    /// (a jam, or a blade that came up empty: about 0 cm^3, a third of the
    /// training scoops) or the GP's Gaussian around the volume the patch
    /// promises. A support scoop counts towards the residual as much as
    /// the Gaussian, not the failure, explains it (`failure_weights`), so
    /// one empty scoop on a rock-looking patch does not lower every patch
    /// that looks like it (the deployment's Rock terrains: #13's
    /// diagnosis, a bimodal outcome a Gaussian cannot express).
    KcmdJam,
    Dkmt,
    Cnp,
    Imaml,
}

impl Method {
    pub const ALL: [Method; 15] = [
        Method::Kcmd,
        Method::Sl,
        Method::Dkmt,
        Method::Cnp,
        Method::Imaml,
        Method::KcmdRandom,
        Method::KcmdManual,
        Method::KcmdOffset,
        Method::KcmdAdapt,
        Method::KcmdSpatial,
        Method::KcmdPlace,
        Method::KcmdPath,
        Method::KcmdLook,
        Method::KcmdPress,
        Method::KcmdJam,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Sl => "sl",
            Method::Kcmd => "kcmd",
            Method::KcmdRandom => "kcmd-random",
            Method::KcmdManual => "kcmd-manual",
            Method::KcmdOffset => "kcmd-offset",
            Method::KcmdAdapt => "kcmd-adapt",
            Method::KcmdSpatial => "kcmd-spatial",
            Method::KcmdPlace => "kcmd-place",
            Method::KcmdPath => "kcmd-path",
            Method::KcmdLook => "kcmd-look",
            Method::KcmdPress => "kcmd-press",
            Method::KcmdJam => "kcmd-jam",
            Method::Dkmt => "dkmt",
            Method::Cnp => "cnp",
            Method::Imaml => "imaml",
        }
    }

    pub fn parse(s: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == s)
    }

    /// Whether the model adapts to the online support set (UCB) or not (greedy).
    pub fn adapts(self) -> bool {
        self != Method::Sl
    }

    pub fn is_deep_kernel_gp(self) -> bool {
        self.is_kcmd() || self == Method::Dkmt
    }

    /// kCMD and its variants: a deep kernel trained on fold residuals.
    pub fn is_kcmd(self) -> bool {
        self.kcmd_split().is_some()
    }

    /// How a kCMD variant divides each fold's tasks (None for the other
    /// methods).
    pub fn kcmd_split(self) -> Option<SplitRule> {
        match self {
            Method::Kcmd
            | Method::KcmdOffset
            | Method::KcmdAdapt
            | Method::KcmdSpatial
            | Method::KcmdPlace
            | Method::KcmdPath
            | Method::KcmdLook
            | Method::KcmdPress
            | Method::KcmdJam => Some(SplitRule::OptimalTransport),
            Method::KcmdRandom => Some(SplitRule::Random),
            Method::KcmdManual => Some(SplitRule::Material),
            Method::Sl | Method::Dkmt | Method::Cnp | Method::Imaml => None,
        }
    }

    /// Whether the kernel's scales are fitted again to each support set.
    pub fn adapts_kernel_online(self) -> bool {
        self == Method::KcmdAdapt
    }

    /// Whether the likelihood expects failed scoops (`failure_weights`).
    pub fn expects_failures(self) -> bool {
        self == Method::KcmdJam
    }

    /// Whether the kernel's embedding takes the scoop's depth and stiffness
    /// beside the patch's features (all but kcmd-look).
    pub fn kernel_sees_action(self) -> bool {
        self != Method::KcmdLook
    }

    /// Whether the kernel has a terrain-wide constant component.
    pub fn has_terrain_offset(self) -> bool {
        matches!(
            self,
            Method::KcmdOffset
                | Method::KcmdSpatial
                | Method::KcmdPlace
                | Method::KcmdPath
                | Method::KcmdPress
        )
    }

    /// How the kernel asks where two scoops are.
    pub fn place_term(self) -> PlaceTerm {
        match self {
            Method::KcmdSpatial => PlaceTerm::Product,
            Method::KcmdPlace => PlaceTerm::Additive,
            Method::KcmdPath => PlaceTerm::Path,
            Method::KcmdPress => PlaceTerm::Press,
            _ => PlaceTerm::None,
        }
    }
}

/// Whether and how a deep kernel compares where two scoops lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaceTerm {
    /// The look alone.
    None,
    /// The look's RBF times the place's: alike only if they look alike
    /// and lie close (kcmd-spatial).
    Product,
    /// The look's RBF plus the place's, each with its own scale: alike if
    /// they look alike or lie close (kcmd-place).
    Additive,
    /// Additive over the ground a scoop sweeps: its drag's start and end
    /// points (kcmd-path).
    Path,
    /// Additive over how the scoop presses, not where: its depth and
    /// stiffness features (kcmd-press).
    Press,
}

impl PlaceTerm {
    /// Whether the place has its own additive RBF.
    pub fn is_additive(self) -> bool {
        matches!(
            self,
            PlaceTerm::Additive | PlaceTerm::Path | PlaceTerm::Press
        )
    }

    /// The columns the place's RBF sees.
    pub fn dims(self) -> i64 {
        match self {
            PlaceTerm::Path => 4,
            _ => 2,
        }
    }

    /// The term's lengthscale before training: metres on the tray, or the
    /// action features' units for `Press` (depth spans [-1, 1], hard and
    /// soft lie 2 apart: they start at a correlation of e^-2).
    fn initial_lengthscale(self) -> f64 {
        match self {
            PlaceTerm::Press => PRESS_LENGTHSCALE_INIT,
            _ => PLACE_LENGTHSCALE_INIT_M,
        }
    }

    /// The names its hyperparameters go by in model cards and logs.
    fn hyperparameter_names(self) -> (&'static str, &'static str) {
        match self {
            PlaceTerm::Press => ("press_lengthscale", "press_outputscale"),
            _ => ("place_lengthscale_m", "place_outputscale"),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Gp(#[from] GpError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("support set: {0}")]
    Support(String),
}

/// A query: `patch_of[i]` picks row i's patch from `patches`, so a whole
/// action grid shares 1,440 patches (one CNN pass each) among 11,520 actions.
pub struct QueryBatch {
    /// [P, 4, rows, cols].
    pub patches: Tensor,
    /// [Q] i64 into `patches`.
    pub patch_of: Tensor,
    /// [Q, 2] action features (see `data::action_features`).
    pub action: Tensor,
    /// [P, 2] where each patch is (tray-frame x, y in m): what a kernel
    /// with a place term (kcmd-spatial) compares besides the look.
    pub location: Tensor,
    /// [P, F] the patches' features where the caller has them already
    /// (`VolumeModel::patch_features` of this model, e.g. cached for the
    /// patches a scoop left alone); the CNN runs on `patches` otherwise.
    pub features: Option<Tensor>,
    /// [A, 2] where the batch is an action grid (`for_grid`): row `i` is
    /// patch `i / A` with action row `i % A`, so the heads can share the
    /// first layer's product with a patch's features among its A actions.
    pub grid_actions: Option<Tensor>,
}

impl QueryBatch {
    /// One patch per query row.
    pub fn from_inputs(inputs: &ScoopInputs) -> Self {
        let n = inputs.len();
        Self {
            patches: inputs.patches.shallow_clone(),
            patch_of: Tensor::arange(n, (Kind::Int64, inputs.patches.device())),
            action: inputs.action.shallow_clone(),
            location: inputs.location.shallow_clone(),
            features: None,
            grid_actions: None,
        }
    }

    /// An action grid over `patches` (one per (x, y, yaw), in grid order,
    /// at `location` [P, 2]): every patch with every (depth, stiffness)
    /// pair, stiffness fastest, so row `i` is grid action `i` and uses
    /// patch `i / (depths x stiffness)`. `stiffness` holds 0 (soft) / 1
    /// (hard) per level.
    pub fn for_grid(
        patches: Tensor,
        location: Tensor,
        depths_m: &[f32],
        stiffness: &[f32],
        config: &ModelConfig,
    ) -> Self {
        let p = patches.size()[0];
        let per_patch = (depths_m.len() * stiffness.len()) as i64;
        let (mut d, mut s) = (Vec::new(), Vec::new());
        for &depth in depths_m {
            for &stiff in stiffness {
                d.push(depth);
                s.push(stiff);
            }
        }
        let device = patches.device();
        let levels = crate::data::action_features(&d, &s, config).to_device(device);
        let action = levels.repeat([p, 1]);
        let patch_of = Tensor::arange(p * per_patch, (Kind::Int64, device))
            .divide_scalar_mode(per_patch, "floor");
        Self {
            patches,
            patch_of,
            action,
            location: location.to_device(device),
            features: None,
            grid_actions: Some(levels),
        }
    }

    /// An action grid over patches whose features (`[P, F]`, from this
    /// model's `VolumeModel::patch_features`) are known: no CNN pass, and
    /// no patches (`patches` is empty; a model without fixed features,
    /// iMAML, needs `for_grid`).
    pub fn for_grid_features(
        features: Tensor,
        location: Tensor,
        depths_m: &[f32],
        stiffness: &[f32],
        config: &ModelConfig,
    ) -> Self {
        let device = features.device();
        let mut q = Self::for_grid(features, location, depths_m, stiffness, config);
        q.features = Some(std::mem::replace(
            &mut q.patches,
            Tensor::zeros([0], (Kind::Float, device)),
        ));
        q
    }

    /// Per-patch features: the given ones, or `extractor` on the patches.
    fn patch_features(&self, extractor: &FeatureExtractor) -> Tensor {
        match &self.features {
            Some(f) => f.shallow_clone(),
            None => extractor.forward(&self.patches),
        }
    }

    /// Per-row poses [Q, 3].
    fn row_locations(&self) -> Tensor {
        self.location.index_select(0, &self.patch_of)
    }

    /// Per-row features.
    fn row_features(&self, extractor: &FeatureExtractor) -> Tensor {
        self.patch_features(extractor)
            .index_select(0, &self.patch_of)
    }

    /// `head` (a mean or kernel head over [features, action]) of every row:
    /// on a grid, each patch's share of the first layer once for all its
    /// actions (an 11,520-action grid: 1,440 products instead of 11,520);
    /// row by row otherwise. The two agree to float rounding.
    fn head_rows(&self, head: &Mlp, patch_features: &Tensor) -> Tensor {
        match &self.grid_actions {
            Some(levels) => head.forward_pairs(patch_features, levels),
            None => head.forward(&Tensor::cat(
                &[
                    patch_features.index_select(0, &self.patch_of),
                    self.action.shallow_clone(),
                ],
                1,
            )),
        }
    }

    pub fn len(&self) -> i64 {
        self.patch_of.size()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The online support set: inputs and observed volumes (cm^3).
pub struct Support {
    pub inputs: ScoopInputs,
    pub volume_cm3: Vec<f32>,
}

impl Support {
    pub fn empty(like: &ScoopInputs) -> Self {
        let idx = Tensor::zeros([0], (Kind::Int64, like.patches.device()));
        Self {
            inputs: like.select(&idx),
            volume_cm3: vec![],
        }
    }

    pub fn len(&self) -> usize {
        self.volume_cm3.len()
    }

    pub fn is_empty(&self) -> bool {
        self.volume_cm3.is_empty()
    }

    fn target(&self, config: &ModelConfig) -> Tensor {
        (Tensor::from_slice(&self.volume_cm3) / config.volume_scale)
            .to_kind(Kind::Float)
            .to_device(self.inputs.patches.device())
    }

    fn check(&self) -> Result<(), ModelError> {
        if self.inputs.len() as usize != self.volume_cm3.len() {
            return Err(ModelError::Support(format!(
                "{} inputs but {} volumes",
                self.inputs.len(),
                self.volume_cm3.len()
            )));
        }
        if let Some(v) = self.volume_cm3.iter().find(|v| !v.is_finite()) {
            return Err(ModelError::Support(format!(
                "volume_cm3 = {v} is not finite"
            )));
        }
        Ok(())
    }
}

/// Predicted scooped volume for each query row, in cm^3 (variance in cm^6,
/// of a new noisy observation; 0 where a model has no notion of it).
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub mean_cm3: Vec<f32>,
    pub variance_cm6: Vec<f32>,
}

impl Prediction {
    fn from_scaled(mean: &Tensor, var: &Tensor, config: &ModelConfig) -> Result<Self, ModelError> {
        let s = config.volume_scale;
        let mean: Vec<f32> = Vec::try_from((mean * s).to_kind(Kind::Float).to_device(Device::Cpu))?;
        let var: Vec<f32> =
            Vec::try_from((var * (s * s)).to_kind(Kind::Float).to_device(Device::Cpu))?;
        Ok(Self {
            mean_cm3: mean,
            variance_cm6: var,
        })
    }

    pub fn std_cm3(&self) -> Vec<f32> {
        self.variance_cm6
            .iter()
            .map(|v| v.max(0.0).sqrt())
            .collect()
    }
}

/// `config`, `var_store` and `var_store_mut` of a `VolumeModel` struct
/// with `config` and `vs` fields (every model here, and test models
/// elsewhere: `scoop_model::store_accessors!();`).
#[macro_export]
macro_rules! store_accessors {
    () => {
        fn config(&self) -> &$crate::ModelConfig {
            &self.config
        }
        fn var_store(&self) -> &::tch::nn::VarStore {
            &self.vs
        }
        fn var_store_mut(&mut self) -> &mut ::tch::nn::VarStore {
            &mut self.vs
        }
    };
}

/// Everything a trained model can do at deployment.
pub trait VolumeModel {
    fn method(&self) -> Method;
    fn config(&self) -> &ModelConfig;
    fn var_store(&self) -> &nn::VarStore;
    fn var_store_mut(&mut self) -> &mut nn::VarStore;
    /// Condition on `support` (may be empty) and predict `query`.
    fn predict(&self, query: &QueryBatch, support: &Support) -> Result<Prediction, ModelError>;
    /// Features of `patches` ([P, 4, rows, cols] -> [P, F]) that no
    /// support set changes, for `QueryBatch::for_grid_features`; None where
    /// adaptation changes the feature extractor itself (iMAML).
    fn patch_features(&self, patches: &Tensor) -> Option<Tensor>;
}

/// kcmd-adapt: the factors tried on the trained output scale and noise
/// (1/8 to 8, doubling), the prior's standard deviation of their natural
/// logarithms (a factor of e is one standard deviation), and the support
/// size from which they are fitted (with one scoop, the likelihood cannot
/// tell signal from noise).
pub const ONLINE_FACTORS: [f64; 7] = [0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
pub const ONLINE_PRIOR_SD: f64 = 1.0;
pub const ONLINE_MIN_SUPPORT: i64 = 2;

/// kcmd-jam: the prior share of failed scoops, those that collect under
/// 1 cm^3 (jams and blades that come up empty: 34 % of the training split,
/// reports/dataset/stats.md), and how far a failure's measured volume
/// spreads around 0 (cm^3; about the depth noise an empty scoop's volume
/// measurement reads, config/loop.yaml's `negative_floor_cm3` being its
/// bound).
pub const FAILURE_PRIOR: f64 = 0.34;
pub const FAILURE_SPREAD_CM3: f64 = 2.5;

/// kcmd-jam: how much each support scoop counts towards the residual, the
/// posterior probability that the Gaussian around the model's mean, not a
/// failure, made its outcome. `y` and `mean` [n] are scaled volumes (the
/// outcome and the model's 0-shot mean), `prior_variance` the GP's
/// predictive variance before any shot, `failure_sd` the failure's spread
/// (scaled). Weights in [1e-3, 1], double: a scoop of weight w enters the
/// GP with its noise divided by w (the EM step of a two-component
/// likelihood, each scoop's responsibility taken under the prior
/// predictive: no order, no iteration). An outcome near 0 that the mean
/// did not expect is mostly a failure; one the mean expected, or any
/// outcome a few spreads above 0, counts in full.
pub fn failure_weights(y: &Tensor, mean: &Tensor, prior_variance: f64, failure_sd: f64) -> Tensor {
    let (y, mean) = (y.to_kind(Kind::Double), mean.to_kind(Kind::Double));
    let log_normal = |x: &Tensor, var: f64| {
        x.square() * (-0.5 / var) - 0.5 * (2.0 * std::f64::consts::PI * var).ln()
    };
    let failure = log_normal(&y, failure_sd * failure_sd) + FAILURE_PRIOR.ln();
    let gaussian = log_normal(&(&y - &mean), prior_variance) + (1.0 - FAILURE_PRIOR).ln();
    (gaussian - failure).sigmoid().clamp_min(1e-3)
}

/// A kernel's constrained hyperparameters as double tensors.
struct TrainedScales {
    lengthscale: Tensor,
    outputscale: Tensor,
    noise: Tensor,
    offset: Option<Tensor>,
    /// The additive place term's (lengthscale, outputscale, columns).
    place: Option<(Tensor, Tensor, i64)>,
}

impl TrainedScales {
    fn extra(&self) -> gp::ExtraTerms<'_> {
        gp::ExtraTerms {
            offset: self.offset.as_ref(),
            place: self.place.as_ref().map(|(l, s, k)| (l, s, *k)),
        }
    }
}

/// GP hyperparameters and the deep kernel's head (`kernel.*`).
#[derive(Debug)]
pub struct KernelNet {
    pub head: Mlp,
    raw_lengthscale: Tensor,
    raw_outputscale: Tensor,
    raw_noise: Tensor,
    /// The constant component's variance (raw), where the method has one.
    raw_offset: Option<Tensor>,
    /// The place term's lengthscale in metres (raw), where the method has
    /// one: the kernel is then the look's RBF times the place's
    /// (`PlaceTerm::Product`) or plus it (`PlaceTerm::Additive`).
    raw_place: Option<Tensor>,
    /// The additive place term's output scale (raw).
    raw_place_scale: Option<Tensor>,
    place_term: PlaceTerm,
    /// Whether the head takes the depth and stiffness beside the features.
    sees_action: bool,
    /// config.drag_length_m: where a swept path ends (PlaceTerm::Path).
    drag_length_m: f64,
    noise_floor: f64,
}

/// The place lengthscale before training (m; kcmd-spatial, kcmd-place):
/// about the reach of a scoop's own footprint, where the simulator's
/// repeatability study found most of an outcome's location-bound share.
pub const PLACE_LENGTHSCALE_INIT_M: f64 = 0.05;

/// kcmd-press's lengthscale before training, in the action features'
/// units (`data::action_features`).
pub const PRESS_LENGTHSCALE_INIT: f64 = 1.0;

impl KernelNet {
    pub fn new(
        p: &nn::Path,
        config: &ModelConfig,
        terrain_offset: bool,
        place_term: PlaceTerm,
        sees_action: bool,
    ) -> Self {
        let place = place_term != PlaceTerm::None;
        let p = p / "kernel";
        // softplus^-1 of the initial place lengthscale.
        let raw_place_init = place_term.initial_lengthscale().exp_m1().ln();
        // Raw 0 -> softplus 0.693: GPyTorch's initial lengthscale, outputscale, noise.
        Self {
            head: Mlp::new(
                &p / "head",
                config.feature_dim + if sees_action { 2 } else { 0 },
                &config.kernel_hidden,
                config.kernel_dim,
            ),
            sees_action,
            raw_lengthscale: p.zeros("raw_lengthscale", &[1]),
            raw_outputscale: p.zeros("raw_outputscale", &[1]),
            raw_noise: p.zeros("raw_noise", &[1]),
            raw_offset: terrain_offset.then(|| p.zeros("raw_offset", &[1])),
            raw_place: place.then(|| p.var("raw_place", &[1], nn::Init::Const(raw_place_init))),
            raw_place_scale: place_term
                .is_additive()
                .then(|| p.zeros("raw_place_scale", &[1])),
            place_term,
            drag_length_m: config.drag_length_m,
            noise_floor: config.noise_floor,
        }
    }

    /// The variance of the shift every scoop of a terrain shares, if the
    /// kernel has that component.
    pub fn offset(&self) -> Option<Tensor> {
        self.raw_offset
            .as_ref()
            .map(|r| softplus_positive(r, 0.0).squeeze())
    }

    /// `embed` of every row of `query` from its patches' features: a head
    /// that sees the action through `QueryBatch::head_rows`, one that does
    /// not once per patch.
    fn embed_query(&self, query: &QueryBatch, patch_features: &Tensor) -> Tensor {
        if self.sees_action {
            query.head_rows(&self.head, patch_features)
        } else {
            self.head
                .forward(patch_features)
                .index_select(0, &query.patch_of)
        }
    }

    pub fn embed(&self, features: &Tensor, action: &Tensor) -> Tensor {
        if self.sees_action {
            self.head.forward(&Tensor::cat(&[features, action], 1))
        } else {
            self.head.forward(features)
        }
    }

    /// The place term's lengthscale (m), if the kernel has one.
    pub fn place_lengthscale(&self) -> Option<Tensor> {
        self.raw_place
            .as_ref()
            .map(|r| softplus_positive(r, 0.0).squeeze())
    }

    /// The additive place term's output scale, if the kernel has one.
    pub fn place_outputscale(&self) -> Option<Tensor> {
        self.raw_place_scale
            .as_ref()
            .map(|r| softplus_positive(r, 0.0).squeeze())
    }

    /// Embeddings `z` [n, d] of scoops at `location` [n, 3] (x, y in m,
    /// yaw in rad) doing `action` [n, 2] as the kernel sees them. A
    /// product place term appends the start point scaled by the look's
    /// over the place's lengthscale, so one RBF of lengthscale l is
    /// exp(-|dz|^2 / 2 l^2) exp(-|dx|^2 / 2 rho^2): two scoops are alike
    /// only if they look alike and lie close. An additive one appends the
    /// start point as it is, for the place's own RBF over the last columns
    /// (`gp::ExtraTerms::place`); a path one the start and the end of the
    /// drag; a press one the action. Without one, `z` itself.
    pub fn kernel_inputs(&self, z: &Tensor, location: &Tensor, action: &Tensor) -> Tensor {
        let start = location.narrow(1, 0, 2);
        match (self.place_term, self.place_lengthscale()) {
            (PlaceTerm::Product, Some(rho)) => {
                let scale = self.lengthscale() / rho;
                Tensor::cat(&[z.shallow_clone(), start.to_kind(z.kind()) * scale], 1)
            }
            (PlaceTerm::Additive, Some(_)) => {
                Tensor::cat(&[z.shallow_clone(), start.to_kind(z.kind())], 1)
            }
            (PlaceTerm::Path, Some(_)) => {
                let yaw = location.narrow(1, 2, 1);
                let end = Tensor::cat(&[yaw.cos(), yaw.sin()], 1) * self.drag_length_m + &start;
                Tensor::cat(
                    &[
                        z.shallow_clone(),
                        start.to_kind(z.kind()),
                        end.to_kind(z.kind()),
                    ],
                    1,
                )
            }
            (PlaceTerm::Press, Some(_)) => {
                Tensor::cat(&[z.shallow_clone(), action.to_kind(z.kind())], 1)
            }
            _ => z.shallow_clone(),
        }
    }

    pub fn lengthscale(&self) -> Tensor {
        softplus_positive(&self.raw_lengthscale, 0.0).squeeze()
    }

    pub fn outputscale(&self) -> Tensor {
        softplus_positive(&self.raw_outputscale, 0.0).squeeze()
    }

    pub fn noise(&self) -> Tensor {
        softplus_positive(&self.raw_noise, self.noise_floor).squeeze()
    }

    /// The factors (on the output scale, on the noise) that maximise the
    /// support's marginal likelihood under independent log-normal priors of
    /// standard deviation `ONLINE_PRIOR_SD` around 1 (the trained values),
    /// over `ONLINE_FACTORS` x `ONLINE_FACTORS`; ties keep the first (the
    /// grid runs from small to large). `zs` [n, d] and `rs` [n] in double.
    pub fn online_scales(&self, zs: &Tensor, rs: &Tensor) -> Result<(f64, f64), GpError> {
        self.fit_online(&self.trained(), zs, rs)
    }

    /// The additive place term's (lengthscale, outputscale, columns), if
    /// any (its output scale exists only for an additive term).
    fn additive_place(&self) -> Option<(Tensor, Tensor, i64)> {
        let (l, s) = self.place_lengthscale().zip(self.place_outputscale())?;
        Some((l, s, self.place_term.dims()))
    }

    /// The trained lengthscale, output scale, noise, offset and additive
    /// place term, in double.
    fn trained(&self) -> TrainedScales {
        let d = |t: &Tensor| t.to_kind(Kind::Double);
        TrainedScales {
            lengthscale: d(&self.lengthscale()),
            outputscale: d(&self.outputscale()),
            noise: d(&self.noise()),
            offset: self.offset().map(|c| d(&c)),
            place: self.additive_place().map(|(l, s, k)| (d(&l), d(&s), k)),
        }
    }

    fn fit_online(
        &self,
        t: &TrainedScales,
        zs: &Tensor,
        rs: &Tensor,
    ) -> Result<(f64, f64), GpError> {
        let zero = rs.zeros_like();
        let mut best: Option<(f64, f64, f64)> = None;
        for &a in &ONLINE_FACTORS {
            for &b in &ONLINE_FACTORS {
                let nlml = gp::negative_log_marginal_likelihood(
                    zs,
                    rs,
                    &zero,
                    &t.lengthscale,
                    &(&t.outputscale * a),
                    &(&t.noise * b),
                    t.extra(),
                )?;
                let nlml = f64::try_from(&nlml).map_err(|e| GpError::Shape(e.to_string()))?;
                let prior = (a.ln().powi(2) + b.ln().powi(2)) / (2.0 * ONLINE_PRIOR_SD.powi(2));
                let objective = nlml + prior;
                if objective.is_finite() && best.is_none_or(|(o, _, _)| objective < o) {
                    best = Some((objective, a, b));
                }
            }
        }
        Ok(best.map_or((1.0, 1.0), |(_, a, b)| (a, b)))
    }

    /// The constrained values, for model cards and logs.
    pub fn hyperparameters(&self) -> Result<Vec<(&'static str, f64)>, tch::TchError> {
        let mut out = vec![
            ("lengthscale", f64::try_from(&self.lengthscale())?),
            ("outputscale", f64::try_from(&self.outputscale())?),
            ("noise", f64::try_from(&self.noise())?),
        ];
        if let Some(c) = self.offset() {
            out.push(("offset", f64::try_from(&c)?));
        }
        let (lengthscale_name, outputscale_name) = self.place_term.hyperparameter_names();
        if let Some(rho) = self.place_lengthscale() {
            out.push((lengthscale_name, f64::try_from(&rho)?));
        }
        if let Some(sp) = self.place_outputscale() {
            out.push((outputscale_name, f64::try_from(&sp)?));
        }
        Ok(out)
    }

    /// Per-point NLML (GPyTorch's ExactMarginalLogLikelihood, negated) of
    /// targets `y` with prior mean `mean` at embeddings `z`.
    pub fn nlml_per_point(&self, z: &Tensor, y: &Tensor, mean: &Tensor) -> Result<Tensor, GpError> {
        let n = z.size()[0] as f64;
        let (offset, place) = (self.offset(), self.additive_place());
        let total = gp::negative_log_marginal_likelihood(
            z,
            y,
            mean,
            &self.lengthscale(),
            &self.outputscale(),
            &self.noise(),
            gp::ExtraTerms {
                offset: offset.as_ref(),
                place: place.as_ref().map(|(l, s, k)| (l, s, *k)),
            },
        )?;
        Ok(total / n)
    }

    /// Posterior of residuals at `zq` given support embeddings and residuals,
    /// in double precision; variance includes the observation noise.
    /// With `online`, the output scale and noise are first fitted to the
    /// support (`online_scales`).
    pub fn posterior(
        &self,
        zs: &Tensor,
        rs: &Tensor,
        zq: &Tensor,
        online: bool,
    ) -> Result<(Tensor, Tensor), GpError> {
        self.posterior_weighted(zs, rs, zq, online, None)
    }

    /// The predictive variance before any shot (scaled units): the
    /// kernel's prior variance plus the noise.
    pub fn prior_variance(&self) -> Result<f64, tch::TchError> {
        let t = self.trained();
        let mut v = &t.outputscale + &t.noise;
        if let Some(e) = t.extra().prior_variance() {
            v += e;
        }
        f64::try_from(&v)
    }

    /// `posterior` with support scoop i's noise divided by `weights[i]`
    /// ([n] in (0, 1], kcmd-jam's `failure_weights`); a query's variance
    /// keeps the trained noise.
    pub fn posterior_weighted(
        &self,
        zs: &Tensor,
        rs: &Tensor,
        zq: &Tensor,
        online: bool,
        weights: Option<&Tensor>,
    ) -> Result<(Tensor, Tensor), GpError> {
        let d = |t: &Tensor| t.to_kind(Kind::Double);
        let trained = self.trained();
        let (mut s, mut noise) = (
            trained.outputscale.shallow_clone(),
            trained.noise.shallow_clone(),
        );
        if online && zs.size()[0] >= ONLINE_MIN_SUPPORT {
            let (a, b) = self.fit_online(&trained, &d(zs), &d(rs))?;
            s *= a;
            noise *= b;
        }
        let extra = trained.extra();
        if zs.size()[0] == 0 {
            let m = zq.size()[0];
            let mut prior = &s + &noise;
            if let Some(e) = extra.prior_variance() {
                prior += e;
            }
            return Ok((
                Tensor::zeros([m], (Kind::Double, zq.device())),
                prior.expand([m], false),
            ));
        }
        // [n] per-scoop noise on the diagonal (`eye * noise` broadcasts).
        let support_noise = match weights {
            Some(w) => &noise / d(w),
            None => noise.shallow_clone(),
        };
        let (mean, var) = gp::posterior(
            &d(zs),
            &d(rs),
            &d(zq),
            &trained.lengthscale,
            &s,
            &support_noise,
            extra,
        )?;
        Ok((mean, var + noise))
    }
}

/// Shared feature extractor, deep mean and deep kernel (kCMD, DKMT).
pub struct DeepKernelGp {
    pub method: Method,
    pub config: ModelConfig,
    pub vs: nn::VarStore,
    pub mean_net: MeanNet,
    pub kernel: KernelNet,
}

impl DeepKernelGp {
    pub fn new(method: Method, config: &ModelConfig, rows: i64, cols: i64, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mean_net = MeanNet::new(&vs.root(), config, rows, cols);
        // The kernel's parameters form optimizer group 1 (the kernel's learning rate).
        let kernel = KernelNet::new(
            &vs.root().set_group(1),
            config,
            method.has_terrain_offset(),
            method.place_term(),
            method.kernel_sees_action(),
        );
        Self {
            method,
            config: config.clone(),
            vs,
            mean_net,
            kernel,
        }
    }

    /// Adam with the paper's rates: mean_lr for the CNN and mean, kernel_lr for the kernel.
    pub fn optimizer(&self, train: &TrainConfig) -> Result<nn::Optimizer, tch::TchError> {
        let mut opt = nn::Adam::default().build(&self.vs, train.mean_lr)?;
        opt.set_lr_group(0, train.mean_lr);
        opt.set_lr_group(1, train.kernel_lr);
        Ok(opt)
    }
}

impl VolumeModel for DeepKernelGp {
    fn method(&self) -> Method {
        self.method
    }
    store_accessors!();

    fn predict(&self, query: &QueryBatch, support: &Support) -> Result<Prediction, ModelError> {
        support.check()?;
        let _guard = tch::no_grad_guard();
        let fq = query.patch_features(&self.mean_net.feature);
        let mq = query.head_rows(&self.mean_net.head, &fq).squeeze_dim(1);
        let zq = self.kernel.kernel_inputs(
            &self.kernel.embed_query(query, &fq),
            &query.row_locations(),
            &query.action,
        );
        let (zs, rs, weights) = if support.is_empty() {
            (zq.narrow(0, 0, 0), mq.narrow(0, 0, 0), None)
        } else {
            let fs = self.mean_net.feature.forward(&support.inputs.patches);
            let ms = self
                .mean_net
                .mean_from_features(&fs, &support.inputs.action);
            let ys = support.target(&self.config);
            let weights = if self.method.expects_failures() {
                let v0 = self.kernel.prior_variance()?;
                let sd = FAILURE_SPREAD_CM3 / self.config.volume_scale;
                Some(failure_weights(&ys, &ms, v0, sd))
            } else {
                None
            };
            (
                self.kernel.kernel_inputs(
                    &self.kernel.embed(&fs, &support.inputs.action),
                    &support.inputs.location,
                    &support.inputs.action,
                ),
                ys - ms,
                weights,
            )
        };
        let (resid, var) = self.kernel.posterior_weighted(
            &zs,
            &rs,
            &zq,
            self.method.adapts_kernel_online(),
            weights.as_ref(),
        )?;
        Prediction::from_scaled(&(mq.to_kind(Kind::Double) + resid), &var, &self.config)
    }

    fn patch_features(&self, patches: &Tensor) -> Option<Tensor> {
        Some(self.mean_net.feature.features(patches))
    }
}

/// Supervised learning: the deep mean alone, no adaptation.
pub struct SlModel {
    pub config: ModelConfig,
    pub vs: nn::VarStore,
    pub mean_net: MeanNet,
}

impl SlModel {
    pub fn new(config: &ModelConfig, rows: i64, cols: i64, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let mean_net = MeanNet::new(&vs.root(), config, rows, cols);
        Self {
            config: config.clone(),
            vs,
            mean_net,
        }
    }
}

impl VolumeModel for SlModel {
    fn method(&self) -> Method {
        Method::Sl
    }
    store_accessors!();

    fn predict(&self, query: &QueryBatch, support: &Support) -> Result<Prediction, ModelError> {
        support.check()?;
        let _guard = tch::no_grad_guard();
        let f = query.patch_features(&self.mean_net.feature);
        let m = query.head_rows(&self.mean_net.head, &f).squeeze_dim(1);
        Prediction::from_scaled(&m, &m.zeros_like(), &self.config)
    }

    fn patch_features(&self, patches: &Tensor) -> Option<Tensor> {
        Some(self.mean_net.feature.features(patches))
    }
}

/// Conditional neural process (Garnelo et al. 2018) on the same patch
/// encoder: context points (features, action, volume) are encoded and
/// averaged into a task representation r; the decoder maps (features,
/// action, r) to a Gaussian over the volume.
pub struct CnpModel {
    pub config: ModelConfig,
    pub vs: nn::VarStore,
    pub feature: FeatureExtractor,
    pub encoder: Mlp,
    pub decoder: Mlp,
}

impl CnpModel {
    pub fn new(config: &ModelConfig, rows: i64, cols: i64, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let root = vs.root();
        let feature = FeatureExtractor::new(&root / "feature", config, rows, cols);
        let p = &root / "cnp";
        let encoder = Mlp::new(
            &p / "encoder",
            config.feature_dim + 3,
            &config.cnp_hidden,
            config.cnp_latent,
        );
        let decoder = Mlp::new(
            &p / "decoder",
            config.feature_dim + 2 + config.cnp_latent,
            &config.cnp_hidden,
            2,
        );
        Self {
            config: config.clone(),
            vs,
            feature,
            encoder,
            decoder,
        }
    }

    /// Mean and variance (scaled units) for target features given context
    /// features, actions and scaled targets (any may have zero rows).
    pub fn forward(
        &self,
        ctx_f: &Tensor,
        ctx_a: &Tensor,
        ctx_y: &Tensor,
        tgt_f: &Tensor,
        tgt_a: &Tensor,
    ) -> (Tensor, Tensor) {
        let r = if ctx_f.size()[0] == 0 {
            Tensor::zeros([1, self.config.cnp_latent], (Kind::Float, tgt_f.device()))
        } else {
            self.encoder
                .forward(&Tensor::cat(&[ctx_f, ctx_a, &ctx_y.unsqueeze(1)], 1))
                .mean_dim([0i64].as_slice(), true, None::<Kind>)
        };
        let m = tgt_f.size()[0];
        let out = self
            .decoder
            .forward(&Tensor::cat(&[tgt_f, tgt_a, &r.expand([m, -1], false)], 1));
        let mean = out.select(1, 0);
        // Bounded below as in Le et al.'s CNP recipe, so the NLL cannot blow up.
        let std = out.select(1, 1).softplus() * 0.9 + 0.1;
        (mean, std.square())
    }
}

impl VolumeModel for CnpModel {
    fn method(&self) -> Method {
        Method::Cnp
    }
    store_accessors!();

    fn predict(&self, query: &QueryBatch, support: &Support) -> Result<Prediction, ModelError> {
        support.check()?;
        let _guard = tch::no_grad_guard();
        let fq = query.row_features(&self.feature);
        let fs = self.feature.forward(&support.inputs.patches);
        let (mean, var) = self.forward(
            &fs,
            &support.inputs.action,
            &support.target(&self.config),
            &fq,
            &query.action,
        );
        Prediction::from_scaled(&mean, &var, &self.config)
    }

    fn patch_features(&self, patches: &Tensor) -> Option<Tensor> {
        Some(self.feature.features(patches))
    }
}

/// iMAML (Rajeswaran et al. 2019) on the SL architecture: meta-learned
/// initial weights, adapted at deployment by a few proximal gradient steps
/// on the support set. It predicts a point estimate only (variance 0), so
/// UCB on it ranks by the adapted mean.
pub struct ImamlModel {
    pub config: ModelConfig,
    pub train: TrainConfig,
    pub vs: nn::VarStore,
    pub mean_net: MeanNet,
    rows: i64,
    cols: i64,
}

impl ImamlModel {
    pub fn new(
        config: &ModelConfig,
        train: &TrainConfig,
        rows: i64,
        cols: i64,
        device: Device,
    ) -> Self {
        let vs = nn::VarStore::new(device);
        let mean_net = MeanNet::new(&vs.root(), config, rows, cols);
        Self {
            config: config.clone(),
            train: train.clone(),
            vs,
            mean_net,
            rows,
            cols,
        }
    }

    /// A copy of the network with the same weights (the fast weights phi).
    pub fn fast_copy(&self) -> Result<(nn::VarStore, MeanNet), tch::TchError> {
        let mut vs = nn::VarStore::new(self.vs.device());
        let net = MeanNet::new(&vs.root(), &self.config, self.rows, self.cols);
        vs.copy(&self.vs)?;
        Ok((vs, net))
    }

    /// Inner loop: gradient descent from theta on
    /// `mse(support) + lambda/2 |phi - theta|^2`, gradient norm clipped.
    pub fn adapt(
        &self,
        phi_vs: &nn::VarStore,
        phi: &MeanNet,
        inputs: &ScoopInputs,
        target: &Tensor,
    ) -> Result<(), tch::TchError> {
        let theta: Vec<Tensor> = self
            .vs
            .trainable_variables()
            .iter()
            .map(|t| t.detach())
            .collect();
        let params = phi_vs.trainable_variables();
        for _ in 0..self.train.imaml_inner_steps {
            let loss = phi
                .forward(&inputs.patches, &inputs.action)
                .mse_loss(target, tch::Reduction::Mean)
                + proximal(&params, &theta) * (self.train.imaml_lambda / 2.0);
            let grads = Tensor::f_run_backward(&[loss], &params, false, false)?;
            let _guard = tch::no_grad_guard();
            // Plain GD on a CNN diverges on some real tasks at a useful rate;
            // clipping the step's gradient norm keeps every step bounded.
            let norm: f64 = grads
                .iter()
                .map(|g| f64::try_from(g.square().sum(Kind::Double)).unwrap_or(f64::NAN))
                .sum::<f64>()
                .sqrt();
            let scale = if norm.is_finite() && norm > self.train.imaml_inner_clip {
                self.train.imaml_inner_clip / norm
            } else {
                1.0
            };
            for (p, g) in params.iter().zip(&grads) {
                let mut p = p.shallow_clone();
                let _ = p.f_sub_(&(g * (self.train.imaml_inner_lr * scale)))?;
            }
        }
        Ok(())
    }
}

/// `sum |phi - theta|^2` over matching parameter lists.
pub fn proximal(phi: &[Tensor], theta: &[Tensor]) -> Tensor {
    phi.iter()
        .zip(theta)
        .map(|(p, t)| (p - t).square().sum(Kind::Float))
        .fold(Tensor::from(0f32), |a, b| a + b)
}

impl VolumeModel for ImamlModel {
    fn method(&self) -> Method {
        Method::Imaml
    }
    store_accessors!();

    /// Ignores `query.features`: the adapted copy has its own extractor.
    fn predict(&self, query: &QueryBatch, support: &Support) -> Result<Prediction, ModelError> {
        support.check()?;
        let predict_with = |net: &MeanNet| -> Result<Prediction, ModelError> {
            let _guard = tch::no_grad_guard();
            let f = net
                .feature
                .forward(&query.patches)
                .index_select(0, &query.patch_of);
            let m = net.mean_from_features(&f, &query.action);
            Prediction::from_scaled(&m, &m.zeros_like(), &self.config)
        };
        if support.is_empty() {
            return predict_with(&self.mean_net);
        }
        let (phi_vs, phi) = self.fast_copy()?;
        self.adapt(
            &phi_vs,
            &phi,
            &support.inputs,
            &support.target(&self.config),
        )?;
        predict_with(&phi)
    }

    fn patch_features(&self, _patches: &Tensor) -> Option<Tensor> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kernel_with(place: PlaceTerm) -> KernelNet {
        let config = crate::ModelFile::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
        )
        .unwrap()
        .model;
        let vs = nn::VarStore::new(Device::Cpu);
        KernelNet::new(&vs.root(), &config, false, place, true)
    }

    fn kernel() -> KernelNet {
        kernel_with(PlaceTerm::None)
    }

    /// Actions for kernels that do not look at them.
    fn any_action(n: i64) -> Tensor {
        Tensor::zeros([n, 2], (Kind::Double, Device::Cpu))
    }

    /// The posterior means and variances of kernel inputs `zp`'s rows
    /// after the first, given a residual of -1 at the first, and the
    /// kernel's hyperparameters by name.
    fn after_one_residual(
        k: &KernelNet,
        zp: &Tensor,
    ) -> (
        Vec<f64>,
        Vec<f64>,
        std::collections::HashMap<&'static str, f64>,
    ) {
        let n = zp.size()[0];
        let r = Tensor::from_slice(&[-1.0f64]);
        let (m, var) = k
            .posterior(&zp.narrow(0, 0, 1), &r, &zp.narrow(0, 1, n - 1), false)
            .unwrap();
        let hp = k.hyperparameters().unwrap().into_iter().collect();
        (Vec::try_from(m).unwrap(), Vec::try_from(var).unwrap(), hp)
    }

    #[test]
    fn a_press_term_carries_a_residual_to_every_scoop_that_presses_alike() {
        let opts = (Kind::Double, Device::Cpu);
        // A deep hard support scoop that collected less than promised, and
        // three queries that look nothing like it, 30 cm away: deep and
        // hard, deep and soft, shallow and hard.
        let z = Tensor::zeros([4, 16], opts);
        let _ = z.narrow(0, 1, 3).fill_(100.0);
        let at = Tensor::from_slice(&[
            0.1f64, 0.1, 0.0, 0.4, 0.1, 0.0, 0.4, 0.1, 0.0, 0.4, 0.1, 0.0,
        ])
        .view([4, 3]);
        let action =
            Tensor::from_slice(&[1.0f64, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, 1.0]).view([4, 2]);
        let k = kernel_with(PlaceTerm::Press);
        let zp = k.kernel_inputs(&z, &at, &action);
        assert_eq!(zp.size(), [4, 18]);
        let (m, var, hp) = after_one_residual(&k, &zp);
        let (sp, l, s, noise) = (
            hp["press_outputscale"],
            hp["press_lengthscale"],
            hp["outputscale"],
            hp["noise"],
        );
        assert!((l - PRESS_LENGTHSCALE_INIT).abs() < 1e-6, "{hp:?}");
        assert!(!hp.contains_key("place_lengthscale_m"), "{hp:?}");
        // The same press far away moves by sp / (s + sp + noise) of the
        // residual; another stiffness or depth (2 apart) by e^-2 of that.
        let same = -sp / (s + sp + noise);
        assert!((m[0] - same).abs() < 1e-6, "{m:?}");
        let apart = same * (-0.5f64 * 4.0 / (l * l)).exp();
        assert!(
            (m[1] - apart).abs() < 1e-6 && (m[2] - apart).abs() < 1e-6,
            "{m:?}"
        );
        // The prior variance holds both scales and the noise.
        let explained = sp * sp / (s + sp + noise);
        assert!(
            (var[0] - (s + sp + noise - explained)).abs() < 1e-6,
            "{var:?}"
        );
        // Where the scoops lie is not looked at.
        let moved = Tensor::from_slice(&[0.0f64; 12]).view([4, 3]);
        assert!(k.kernel_inputs(&z, &moved, &action).equal(&zp));
    }

    #[test]
    fn kcmd_look_embeds_every_action_at_a_patch_alike() {
        let config = crate::ModelFile::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/model.yaml"),
        )
        .unwrap()
        .model;
        let vs = nn::VarStore::new(Device::Cpu);
        tch::manual_seed(5);
        let look = KernelNet::new(
            &vs.root(),
            &config,
            false,
            PlaceTerm::None,
            Method::KcmdLook.kernel_sees_action(),
        );
        let both = kernel();
        // One patch's features with two different (depth, stiffness) pairs.
        let features =
            Tensor::randn([1, config.feature_dim], (Kind::Float, Device::Cpu)).repeat([2, 1]);
        let action = Tensor::from_slice(&[-1.0f32, -1.0, 1.0, 1.0]).reshape([2, 2]);
        let z = look.embed(&features, &action);
        assert!(z.get(0).equal(&z.get(1)));
        let z = both.embed(&features, &action);
        assert!(!z.get(0).allclose(&z.get(1), 1e-6, 1e-6, false));
        assert!(Method::ALL
            .iter()
            .all(|m| m.kernel_sees_action() == (*m != Method::KcmdLook)));
    }

    #[test]
    fn a_place_term_keeps_a_residual_near_where_it_was_measured() {
        let opts = (Kind::Double, Device::Cpu);
        // One support scoop and two queries that look exactly like it:
        // one 1 cm away, one 30 cm away.
        let z = Tensor::ones([3, 16], opts);
        let at = Tensor::from_slice(&[0.10f64, 0.10, 0.0, 0.11, 0.10, 0.0, 0.40, 0.10, 0.0])
            .view([3, 3]);
        let r = Tensor::from_slice(&[-1.0f64]);
        let moved = |k: &KernelNet| -> Vec<f64> {
            let z = k.kernel_inputs(&z, &at, &any_action(3));
            let (m, _) = k
                .posterior(&z.narrow(0, 0, 1), &r, &z.narrow(0, 1, 2), false)
                .unwrap();
            Vec::try_from(m).unwrap()
        };
        let spatial = kernel_with(PlaceTerm::Product);
        let rho = f64::try_from(spatial.place_lengthscale().unwrap()).unwrap();
        assert!(
            (rho - PLACE_LENGTHSCALE_INIT_M).abs() < 1e-6,
            "initial rho {rho}"
        );
        let (near, far) = (moved(&spatial)[0], moved(&spatial)[1]);
        // The look alone: both move by s / (s + noise) of the residual.
        let look = moved(&kernel());
        assert!(
            (look[0] - look[1]).abs() < 1e-12 && look[0] < -0.4,
            "{look:?}"
        );
        // With the place term: exp(-1/50) of that nearby, ~0 far away.
        assert!((near - look[0] * (-0.5f64 * 0.01 * 0.01 / (rho * rho)).exp()).abs() < 1e-6);
        assert!(far.abs() < 1e-6, "far query moved by {far}");
        // Without a place term the location is not looked at.
        assert!(kernel().kernel_inputs(&z, &at, &any_action(3)).equal(&z));
    }

    #[test]
    fn an_additive_place_term_carries_a_residual_to_close_scoops_that_look_different() {
        let opts = (Kind::Double, Device::Cpu);
        // One support scoop; two queries that look nothing like it (their
        // look's RBF to it ~0): one 1 cm away, one 30 cm away.
        let z = Tensor::zeros([3, 16], opts);
        let _ = z.narrow(0, 1, 2).fill_(100.0);
        let at = Tensor::from_slice(&[0.10f64, 0.10, 0.0, 0.11, 0.10, 0.0, 0.40, 0.10, 0.0])
            .view([3, 3]);
        let r = Tensor::from_slice(&[-1.0f64]);
        let k = kernel_with(PlaceTerm::Additive);
        let zp = k.kernel_inputs(&z, &at, &any_action(3));
        assert_eq!(zp.size(), [3, 18]);
        let (m, var, hp) = after_one_residual(&k, &zp);
        let (sp, rho) = (hp["place_outputscale"], hp["place_lengthscale_m"]);
        let (s, noise) = (hp["outputscale"], hp["noise"]);
        assert!((rho - PLACE_LENGTHSCALE_INIT_M).abs() < 1e-6);
        // The near query moves by its place covariance over the support's
        // prior variance (look + place + noise); the far one not at all.
        let k_near = sp * (-0.5f64 * 0.01 * 0.01 / (rho * rho)).exp();
        assert!((m[0] + k_near / (s + sp + noise)).abs() < 1e-6, "{m:?}");
        assert!(m[1].abs() < 1e-6, "{m:?}");
        // Prior variance of a far query: both scales and the noise.
        assert!((var[1] - (s + sp + noise)).abs() < 1e-6, "{var:?}");
        // The look-only and product kernels see none of it.
        let plain = kernel();
        let (m0, _) = plain
            .posterior(&z.narrow(0, 0, 1), &r, &z.narrow(0, 1, 2), false)
            .unwrap();
        assert!(f64::try_from(m0.abs().max()).unwrap() < 1e-9);
    }

    #[test]
    fn a_path_term_links_scoops_that_drag_over_the_same_ground() {
        let opts = (Kind::Double, Device::Cpu);
        // A support scoop and three queries that look nothing like it, all
        // starting at its start point: dragging the same way, a quarter
        // turn away, and the opposite way.
        let z = Tensor::zeros([4, 16], opts);
        let _ = z.narrow(0, 1, 3).fill_(100.0);
        let quarter = std::f64::consts::FRAC_PI_2;
        let at = Tensor::from_slice(&[
            0.1f64,
            0.1,
            0.0,
            0.1,
            0.1,
            0.0,
            0.1,
            0.1,
            quarter,
            0.1,
            0.1,
            2.0 * quarter,
        ])
        .view([4, 3]);
        let k = kernel_with(PlaceTerm::Path);
        let zp = k.kernel_inputs(&z, &at, &any_action(4));
        assert_eq!(zp.size(), [4, 20]);
        // The appended end point of the quarter turn: 6 cm along y.
        let end: Vec<f64> = Vec::try_from(zp.get(2).narrow(0, 18, 2)).unwrap();
        assert!(
            (end[0] - 0.1).abs() < 1e-9 && (end[1] - 0.16).abs() < 1e-9,
            "{end:?}"
        );
        let (m, _, hp) = after_one_residual(&k, &zp);
        let (sp, rho, s, noise) = (
            hp["place_outputscale"],
            hp["place_lengthscale_m"],
            hp["outputscale"],
            hp["noise"],
        );
        let moved = |end_apart: f64| {
            -sp * (-0.5 * end_apart * end_apart / (rho * rho)).exp() / (s + sp + noise)
        };
        assert!((m[0] - moved(0.0)).abs() < 1e-6, "{m:?}");
        assert!((m[1] - moved(0.06 * 2f64.sqrt())).abs() < 1e-6, "{m:?}");
        assert!((m[2] - moved(0.12)).abs() < 1e-6, "{m:?}");
        assert!(m[0] < 2.0 * m[1] && m[1] < m[2], "{m:?}");
    }

    #[test]
    fn an_unexpected_empty_scoop_counts_little_and_an_expected_one_in_full() {
        let scale = 50.0;
        let (v0, sd) = (0.69, FAILURE_SPREAD_CM3 / scale);
        // Scaled outcomes and means: an empty scoop where 60 cm^3 was
        // predicted, an empty one where 1 cm^3 was, 30 cm^3 where 60
        // were, and 15 cm^3 where 70 were (far below, yet no failure).
        let y = Tensor::from_slice(&[0.0f32, 0.0, 0.6, 0.3]);
        let m = Tensor::from_slice(&[1.2f32, 0.02, 1.2, 1.4]);
        let w: Vec<f64> = Vec::try_from(failure_weights(&y, &m, v0, sd)).unwrap();
        assert!(w[0] < 0.05, "{w:?}");
        assert!(w[2] > 0.999 && w[3] > 0.99, "{w:?}");
        // An empty scoop the mean expected still reads mostly as a
        // failure (a failure's density at 0 is far the higher), but more
        // of it counts than of the surprising one.
        assert!(w[1] > w[0] && w[1] < 0.5, "{w:?}");
        assert!(w.iter().all(|&w| (1e-3..=1.0).contains(&w)), "{w:?}");

        // In the posterior: an empty scoop of weight w moves a look-alike
        // query as a Gaussian observation with noise / w does, far less
        // than the same scoop at full weight.
        let k = kernel();
        let opts = (Kind::Double, Device::Cpu);
        let z = Tensor::ones([2, 16], opts);
        let r = Tensor::from_slice(&[-1.2f64]);
        let (zs, zq) = (z.narrow(0, 0, 1), z.narrow(0, 1, 1));
        let (full, _) = k.posterior(&zs, &r, &zq, false).unwrap();
        let wt = Tensor::from_slice(&[w[0]]);
        let (weighted, var) = k
            .posterior_weighted(&zs, &r, &zq, false, Some(&wt))
            .unwrap();
        let hp: std::collections::HashMap<_, _> =
            k.hyperparameters().unwrap().into_iter().collect();
        let (s, noise) = (hp["outputscale"], hp["noise"]);
        let expected = -1.2 * s / (s + noise / w[0]);
        let (full, weighted) = (
            f64::try_from(full).unwrap(),
            f64::try_from(weighted).unwrap(),
        );
        assert!(
            (weighted - expected).abs() < 1e-9,
            "{weighted} vs {expected}"
        );
        assert!(weighted.abs() < 0.2 * full.abs(), "{weighted} vs {full}");
        // The query's variance keeps the trained noise.
        let var = f64::try_from(var).unwrap();
        let latent = s - s * s / (s + noise / w[0]);
        assert!((var - (latent + noise)).abs() < 1e-9, "{var}");
        assert!(Method::ALL
            .iter()
            .all(|m| m.expects_failures() == (*m == Method::KcmdJam)));
    }

    #[test]
    fn online_scales_follow_what_the_support_residuals_show() {
        tch::manual_seed(5);
        let k = kernel();
        let opts = (Kind::Double, Device::Cpu);
        let zs = Tensor::randn([12, 16], opts) * 3.0;
        // Residuals far larger than the trained scales (0.69 each) allow:
        // a larger output scale or noise explains them better.
        let loud = Tensor::randn([12], opts) * 6.0;
        let (a, b) = k.online_scales(&zs, &loud).unwrap();
        assert!(a * b > 4.0, "loud residuals: factors {a}, {b}");
        // Residuals near zero: smaller scales.
        let quiet = Tensor::randn([12], opts) * 0.05;
        let (a, b) = k.online_scales(&zs, &quiet).unwrap();
        assert!(a < 1.0 && b < 1.0, "quiet residuals: factors {a}, {b}");
        // Online off, or too few scoops: the trained posterior.
        let zq = Tensor::randn([3, 16], opts);
        let (m0, v0) = k.posterior(&zs, &loud, &zq, false).unwrap();
        let (m1, v1) = k.posterior(&zs, &loud, &zq, true).unwrap();
        assert!(!v1.allclose(&v0, 1e-9, 1e-9, false));
        let one = |t: &Tensor| t.narrow(0, 0, 1);
        let (m2, v2) = k.posterior(&one(&zs), &one(&loud), &zq, true).unwrap();
        let (m3, v3) = k.posterior(&one(&zs), &one(&loud), &zq, false).unwrap();
        assert!(m2.equal(&m3) && v2.equal(&v3));
        assert!(m0.size() == m1.size());
    }
}
