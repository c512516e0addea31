//! `scoop train`: one method, one seed, into a checkpoint directory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::ProgressBar;
use scoop_dataset::Split;
use scoop_model::checkpoint::{self, ModelCard};
use scoop_model::train::{train, TrainSetup};
use scoop_model::{Method, ModelFile, VolumeModel};
use tch::Device;

use crate::load::{load_split, LoadedSplit};
use crate::EvalError;

pub struct TrainRequest {
    pub method: Method,
    pub data: PathBuf,
    pub out: PathBuf,
    pub config: ModelFile,
    pub seed: u64,
    pub device: Device,
    /// kCMD variants: reuse this SL checkpoint (same seed) as theta_f, theta_m.
    pub pretrained_sl: Option<PathBuf>,
    /// kCMD: precomputed task divergences (they depend on the data only).
    pub distances: Option<Vec<Vec<f64>>>,
    pub progress: ProgressBar,
}

pub fn device_name(d: Device) -> String {
    match d {
        Device::Cpu => "cpu".into(),
        Device::Cuda(i) => format!("cuda:{i}"),
        other => format!("{other:?}"),
    }
}

/// Parses `cpu`, `cuda` or `cuda:N`, refusing CUDA where libtorch has none.
pub fn parse_device(s: &str) -> Result<Device, EvalError> {
    let d = match s {
        "cpu" => Device::Cpu,
        "cuda" => Device::Cuda(0),
        s => match s.strip_prefix("cuda:").and_then(|i| i.parse().ok()) {
            Some(i) => Device::Cuda(i),
            None => {
                return Err(EvalError::Data(format!(
                    "device `{s}`: expected cpu, cuda or cuda:N"
                )))
            }
        },
    };
    if d != Device::Cpu && !tch::Cuda::is_available() {
        return Err(EvalError::Data(format!(
            "device `{s}`: libtorch here has no CUDA (build with the GPU libtorch)"
        )));
    }
    Ok(d)
}

pub fn train_to_checkpoint(req: &TrainRequest) -> Result<ModelCard, EvalError> {
    let train_split = load_split(&req.data, Split::Train, &req.config.model)?;
    train_on_split(req, &train_split)
}

/// As [`train_to_checkpoint`], on a train split already loaded from `req.data`
/// (so a run training many models reads it once).
pub fn train_on_split(
    req: &TrainRequest,
    train_split: &LoadedSplit,
) -> Result<ModelCard, EvalError> {
    let started = Instant::now();
    let mut pretrained_mean = None;
    let pretrained: Option<Box<dyn VolumeModel>> = match &req.pretrained_sl {
        Some(dir) => {
            let (m, card) = checkpoint::load(dir, Some(&req.config.model), req.device)?;
            if card.method != Method::Sl
                || card.seed != req.seed
                || card.dataset.config_hash != train_split.provenance.config_hash
            {
                return Err(EvalError::Data(format!(
                    "{}: pretrained mean must be sl with seed {} on this dataset (found {} seed {})",
                    dir.display(),
                    req.seed,
                    card.method,
                    card.seed
                )));
            }
            pretrained_mean = Some(checkpoint::PretrainedMean {
                checkpoint: dir.display().to_string(),
                weights_sha256: weights_sha256(dir)?,
            });
            Some(m)
        }
        None => None,
    };
    let setup = TrainSetup {
        model: &req.config.model,
        training: &req.config.training,
        seed: req.seed,
        device: req.device,
        progress: &req.progress,
        distances: req.distances.as_deref(),
        pretrained_mean: pretrained.as_deref(),
    };
    let outcome = train(req.method, &train_split.samples, &setup)?;
    let card = ModelCard {
        curve: outcome.curve,
        metrics: outcome.metrics,
        splits: outcome.splits,
        pretrained_mean,
        train_seconds: started.elapsed().as_secs_f64(),
        device: device_name(req.device),
        ..ModelCard::new(
            req.method,
            &req.config.model,
            &req.config.training,
            scoop_model::train::patch_size(&train_split.samples),
            req.seed,
            train_split.provenance.clone(),
        )
    };
    checkpoint::save(&req.out, outcome.model.as_ref(), &card)?;
    Ok(card)
}

/// sha256 (hex) of a checkpoint's weights file: which SL a kCMD reused.
fn weights_sha256(dir: &Path) -> Result<String, EvalError> {
    use sha2::{Digest, Sha256};
    let path = dir.join(checkpoint::WEIGHTS_FILE);
    let bytes = std::fs::read(&path).map_err(|error| EvalError::Io { path, error })?;
    Ok(hex::encode(Sha256::digest(&bytes)))
}

/// Checkpoint directory of (method, seed) under `models`.
pub fn checkpoint_dir(models: &Path, method: Method, seed: u64) -> PathBuf {
    models.join(format!("{}-seed{seed}", method.name()))
}

/// The (method, seed) checkpoint under `models`, refused if it was trained
/// under another model config or holds another method.
pub fn load_checkpoint(
    models: &Path,
    method: Method,
    seed: u64,
    config: &scoop_model::ModelConfig,
    device: Device,
) -> Result<(Box<dyn VolumeModel>, ModelCard), EvalError> {
    let dir = checkpoint_dir(models, method, seed);
    let (model, card) = checkpoint::load(&dir, Some(config), device)?;
    if card.method != method {
        return Err(EvalError::Data(format!(
            "{}: holds a {} model, expected {method}",
            dir.display(),
            card.method
        )));
    }
    Ok((model, card))
}
