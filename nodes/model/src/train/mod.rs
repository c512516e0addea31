//! Training every method of the paper. One entry point, [`train`]; the
//! stages (mean training with validation early stopping, per-task
//! meta-training with training-loss early stopping) are shared.

mod kcmd;
mod mean;
mod meta;
pub mod splits;

use std::collections::BTreeMap;

use indicatif::ProgressBar;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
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
    PatchSize {
        rows: s[2],
        cols: s[3],
    }
}

/// Trains `method` on the tasks of `data` (the training split).
pub fn train(
    method: Method,
    data: &ScoopSamples,
    setup: &TrainSetup<'_>,
) -> Result<TrainOutcome, TrainError> {
    if data.tasks.len() < 2 {
        return Err(TrainError::Data(format!(
            "{} tasks; meta-training needs at least 2",
            data.tasks.len()
        )));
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
    if let Some(rule) = method.kcmd_split() {
        return kcmd::train_kcmd(data, setup, rule, method, &mut rng);
    }
    match method {
        Method::Sl => mean::train_sl(data, setup, &mut rng),
        Method::Dkmt => meta::train_dkmt(data, setup, &mut rng),
        Method::Cnp => meta::train_cnp(data, setup, &mut rng),
        Method::Imaml => meta::train_imaml(data, setup, &mut rng),
        kcmd => unreachable!("{kcmd} has a split rule: trained above"),
    }
}

/// Copies of every variable, to restore the best epoch.
pub(crate) fn snapshot(vs: &nn::VarStore) -> Vec<(String, Tensor)> {
    let _guard = tch::no_grad_guard();
    vs.variables()
        .into_iter()
        .map(|(k, v)| (k, v.copy()))
        .collect()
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

/// Epochs over `count` items (tasks) in a fresh random order each, one
/// `step(item) -> loss` per item, early stopping on the epoch's mean loss
/// (patience `train_loss_patience`, cap `max_meta_epochs`), best restored.
/// Serves kCMD's kernel and the per-task baselines (DKMT, CNP, iMAML).
pub(crate) fn per_task_epochs(
    stage: &str,
    vs: &nn::VarStore,
    count: usize,
    setup: &TrainSetup<'_>,
    rng: &mut impl Rng,
    curve: &mut Vec<CurvePoint>,
    mut step: impl FnMut(usize, &mut dyn rand::RngCore) -> Result<f64, TrainError>,
) -> Result<f64, TrainError> {
    let mut stop = EarlyStop::new(setup.training.train_loss_patience);
    let mut best = snapshot(vs);
    let mut order: Vec<usize> = (0..count).collect();
    for epoch in 1..=setup.training.max_meta_epochs {
        order.shuffle(rng);
        let mut sum = 0.0;
        for &t in &order {
            sum += step(t, rng)?;
        }
        let loss = sum / order.len().max(1) as f64;
        curve.push(CurvePoint {
            stage: stage.into(),
            epoch,
            train_loss: loss,
            val_loss: None,
        });
        setup
            .progress
            .set_message(format!("{stage} epoch {epoch}: loss {loss:.4}"));
        setup.progress.tick();
        if stop.record(epoch, loss) {
            best = snapshot(vs);
        }
        if stop.should_stop() {
            break;
        }
    }
    restore(vs, &best)?;
    Ok(stop.best)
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
        Self {
            best: f64::INFINITY,
            best_epoch: 0,
            patience,
            since: 0,
        }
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
