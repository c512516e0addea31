//! Training every method of the paper. One entry point, [`train`]; the
//! stages (mean training with validation early stopping, per-task
//! meta-training with training-loss early stopping) are shared.

mod kcmd;
mod mean;
mod meta;
pub mod splits;

use std::collections::BTreeMap;

use indicatif::ProgressBar;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tch::{nn, Device, Tensor};

use crate::checkpoint::{CurvePoint, FoldSplit, PatchSize};
use crate::config::{ModelConfig, TrainConfig};
use crate::data::ScoopSamples;
use crate::model::{Method, ModelError, VolumeModel};

pub use kcmd::task_distances as kcmd_task_distances;
pub use mean::train_mean;
pub use splits::{SplitRule, TaskSplit};

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error(transparent)]
    Gp(#[from] crate::gp::GpError),
    #[error("training data: {0}")]
    Data(String),
}

/// What training needs besides the data.
pub struct TrainSetup<'a> {
    pub model: &'a ModelConfig,
    pub training: &'a TrainConfig,
    pub seed: u64,
    pub device: Device,
    /// Shows stage and epoch; `ProgressBar::hidden()` for none.
    pub progress: &'a ProgressBar,
    /// kCMD: task-to-task Sinkhorn divergences (row per task). Computed
    /// from the data when absent.
    pub distances: Option<&'a [Vec<f64>]>,
    /// kCMD: a trained SL model of the same seed to reuse as theta_f, theta_m
    /// (Algorithm 1, line 2), instead of training it again.
    pub pretrained_mean: Option<&'a dyn VolumeModel>,
}

pub struct TrainOutcome {
    pub model: Box<dyn VolumeModel>,
    pub curve: Vec<CurvePoint>,
    pub splits: Vec<FoldSplit>,
    pub metrics: BTreeMap<String, f64>,
}

pub fn patch_size(data: &ScoopSamples) -> PatchSize {
    let s = data.inputs.patches.size();
    PatchSize { rows: s[2], cols: s[3] }
}

/// Trains `method` on the tasks of `data` (the training split).
pub fn train(method: Method, data: &ScoopSamples, setup: &TrainSetup<'_>) -> Result<TrainOutcome, TrainError> {
    if data.tasks.len() < 2 {
        return Err(TrainError::Data(format!("{} tasks; meta-training needs at least 2", data.tasks.len())));
    }
    tch::manual_seed(setup.seed as i64);
    let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
    let data_dev;
    let data = if setup.device != Device::Cpu {
        data_dev = data.to_device(setup.device);
        &data_dev
    } else {
        data
    };
    match method {
        Method::Sl => mean::train_sl(data, setup, &mut rng),
        Method::Kcmd => kcmd::train_kcmd(data, setup, SplitRule::OptimalTransport, &mut rng),
        Method::KcmdRandom => kcmd::train_kcmd(data, setup, SplitRule::Random, &mut rng),
        Method::KcmdManual => kcmd::train_kcmd(data, setup, SplitRule::Material, &mut rng),
        Method::Dkmt => meta::train_dkmt(data, setup, &mut rng),
        Method::Cnp => meta::train_cnp(data, setup, &mut rng),
        Method::Imaml => meta::train_imaml(data, setup, &mut rng),
    }
}

/// Copies of every variable, to restore the best epoch.
pub(crate) fn snapshot(vs: &nn::VarStore) -> Vec<(String, Tensor)> {
    let _guard = tch::no_grad_guard();
    vs.variables().into_iter().map(|(k, v)| (k, v.copy())).collect()
}

pub(crate) fn restore(vs: &nn::VarStore, snap: &[(String, Tensor)]) -> Result<(), tch::TchError> {
    let _guard = tch::no_grad_guard();
    let vars = vs.variables();
    for (k, v) in snap {
        if let Some(dst) = vars.get(k) {
            dst.shallow_clone().f_copy_(v)?;
        }
    }
    Ok(())
}

/// Copies the variables `dst` shares by name with `src` (e.g. an SL
/// model's `feature.*` and `mean.*` into a deep-kernel GP).
pub(crate) fn copy_shared(dst: &nn::VarStore, src: &nn::VarStore) -> Result<usize, tch::TchError> {
    let _guard = tch::no_grad_guard();
    let s = src.variables();
    let mut n = 0;
    for (k, v) in dst.variables() {
        if let Some(sv) = s.get(&k) {
            v.shallow_clone().f_copy_(sv)?;
            n += 1;
        }
    }
    Ok(n)
}

/// Early stopping: tracks the best loss and how long since it improved.
pub(crate) struct EarlyStop {
    pub best: f64,
    pub best_epoch: usize,
    patience: usize,
    since: usize,
}

impl EarlyStop {
    pub fn new(patience: usize) -> Self {
        Self { best: f64::INFINITY, best_epoch: 0, patience, since: 0 }
    }

    /// Records an epoch's loss; true when it is the best so far.
    pub fn record(&mut self, epoch: usize, loss: f64) -> bool {
        if loss < self.best {
            self.best = loss;
            self.best_epoch = epoch;
            self.since = 0;
            true
        } else {
            self.since += 1;
            false
        }
    }

    pub fn should_stop(&self) -> bool {
        self.since >= self.patience
    }
}
