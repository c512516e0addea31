//! Checkpoints: `<dir>/weights.safetensors` (tensor names = VarStore paths,
//! readable with `safetensors.torch.load_file`) and `<dir>/model.json`, the
//! model card (method, configs, seed, dataset provenance, training curve,
//! metrics, kCMD's splits).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::config::{ModelConfig, TrainConfig};
use crate::model::{CnpModel, DeepKernelGp, ImamlModel, Method, SlModel, VolumeModel};

pub const CARD_FORMAT: &str = "kcmd-scoop-model";
pub const CARD_VERSION: u32 = 1;
pub const WEIGHTS_FILE: &str = "weights.safetensors";
pub const CARD_FILE: &str = "model.json";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{path}: not a model card: {error}")]
    Card {
        path: PathBuf,
        error: serde_json::Error,
    },
    #[error("{path}: format `{found}` version {found_version}; this code reads `{CARD_FORMAT}` version {CARD_VERSION}")]
    Format {
        path: PathBuf,
        found: String,
        found_version: u32,
    },
    #[error("{path}: checkpoint was trained with model.{field} = {found}, but the configuration here has {expected}")]
    ConfigMismatch {
        path: PathBuf,
        field: String,
        found: String,
        expected: String,
    },
    #[error("{path}: tensor `{name}`: {reason}")]
    Tensor {
        path: PathBuf,
        name: String,
        reason: String,
    },
    #[error("{path}: {error}")]
    Torch { path: PathBuf, error: tch::TchError },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatchSize {
    pub rows: i64,
    pub cols: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetProvenance {
    pub path: String,
    pub config_hash: String,
    pub seed: u64,
    pub scoops: usize,
    pub tasks: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Which optimisation: "mean", "fold3-mean", "kernel", "meta", ...
    pub stage: String,
    pub epoch: usize,
    pub train_loss: f64,
    pub val_loss: Option<f64>,
}

/// One kCMD split: the reference task, and the tasks on each side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldSplit {
    pub reference: String,
    pub mean_tasks: Vec<String>,
    pub kernel_tasks: Vec<String>,
}

/// The SL checkpoint a kCMD variant took theta_f, theta_m from instead of
/// training them (`scoop train --pretrained-sl`, and `scoop eval
/// --train-missing` where the seed's SL checkpoint exists). Recorded
/// because it changes the model: without the mean's training, the folds
/// draw their splits from another point of the seed's stream, so the same
/// seed trains another kernel than when trained alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PretrainedMean {
    /// The checkpoint folder as given.
    pub checkpoint: String,
    /// sha256 of its weights file, hex.
    pub weights_sha256: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    pub format: String,
    pub version: u32,
    pub method: Method,
    pub model: ModelConfig,
    pub training: TrainConfig,
    pub patch: PatchSize,
    pub seed: u64,
    pub dataset: DatasetProvenance,
    pub curve: Vec<CurvePoint>,
    pub metrics: BTreeMap<String, f64>,
    #[serde(default)]
    pub splits: Vec<FoldSplit>,
    /// None: theta_f, theta_m trained with the rest (and on cards written
    /// before the field existed, which cannot say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pretrained_mean: Option<PretrainedMean>,
    pub train_seconds: f64,
    pub device: String,
    pub created_by: String,
}

impl ModelCard {
    /// A card of this format for a model not yet trained: no curve, metrics
    /// or splits, on the CPU, written by this version.
    pub fn new(
        method: Method,
        model: &ModelConfig,
        training: &TrainConfig,
        patch: PatchSize,
        seed: u64,
        dataset: DatasetProvenance,
    ) -> Self {
        Self {
            format: CARD_FORMAT.into(),
            version: CARD_VERSION,
            method,
            model: model.clone(),
            training: training.clone(),
            patch,
            seed,
            dataset,
            curve: vec![],
            metrics: BTreeMap::new(),
            splits: vec![],
            pretrained_mean: None,
            train_seconds: 0.0,
            device: "cpu".into(),
            created_by: format!("scoop {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

/// Builds an untrained model of `method` (weights initialised from the
/// current tch seed).
pub fn build_model(
    method: Method,
    model: &ModelConfig,
    training: &TrainConfig,
    patch: &PatchSize,
    device: Device,
) -> Box<dyn VolumeModel> {
    let (r, c) = (patch.rows, patch.cols);
    match method {
        Method::Sl => Box::new(SlModel::new(model, r, c, device)),
        Method::Cnp => Box::new(CnpModel::new(model, r, c, device)),
        Method::Imaml => Box::new(ImamlModel::new(model, training, r, c, device)),
        m => Box::new(DeepKernelGp::new(m, model, r, c, device)),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    }
}

pub fn save(dir: &Path, model: &dyn VolumeModel, card: &ModelCard) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let weights = dir.join(WEIGHTS_FILE);
    // CPU tensors in a fixed (sorted) order: the same model gives the same bytes.
    let vars: BTreeMap<String, Tensor> = model.var_store().variables().into_iter().collect();
    let named: Vec<(String, Tensor)> = vars
        .into_iter()
        .map(|(k, v)| (k, v.to_device(Device::Cpu).contiguous()))
        .collect();
    Tensor::write_safetensors(&named, &weights).map_err(|error| CheckpointError::Torch {
        path: weights.clone(),
        error,
    })?;
    let card_path = dir.join(CARD_FILE);
    let text = serde_json::to_string_pretty(card).map_err(|error| CheckpointError::Card {
        path: card_path.clone(),
        error,
    })?;
    std::fs::write(&card_path, text + "\n").map_err(io(&card_path))
}

pub fn read_card(dir: &Path) -> Result<ModelCard, CheckpointError> {
    let path = dir.join(CARD_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|error| CheckpointError::Card {
            path: path.clone(),
            error,
        })?;
    let found = value
        .get("format")
        .and_then(|v| v.as_str())
        .unwrap_or("<none>")
        .to_string();
    let found_version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0) as u32;
    if found != CARD_FORMAT || found_version != CARD_VERSION {
        return Err(CheckpointError::Format {
            path,
            found,
            found_version,
        });
    }
    serde_json::from_value(value).map_err(|error| CheckpointError::Card { path, error })
}

/// The first field where two model configs differ, as (field, a, b).
fn first_difference(a: &ModelConfig, b: &ModelConfig) -> Option<(String, String, String)> {
    let (serde_json::Value::Object(a), serde_json::Value::Object(b)) =
        (serde_json::to_value(a).ok()?, serde_json::to_value(b).ok()?)
    else {
        return None;
    };
    a.iter().find_map(|(k, va)| {
        let vb = b.get(k)?;
        (va != vb).then(|| (k.clone(), va.to_string(), vb.to_string()))
    })
}

/// Loads a checkpoint; with `expected`, refuses one trained under another
/// model configuration, naming the first field that differs.
pub fn load(
    dir: &Path,
    expected: Option<&ModelConfig>,
    device: Device,
) -> Result<(Box<dyn VolumeModel>, ModelCard), CheckpointError> {
    let card = read_card(dir)?;
    if let Some(expected) = expected {
        if let Some((field, found, wanted)) = first_difference(&card.model, expected) {
            return Err(CheckpointError::ConfigMismatch {
                path: dir.join(CARD_FILE),
                field,
                found,
                expected: wanted,
            });
        }
    }
    let mut model = build_model(
        card.method,
        &card.model,
        &card.training,
        &card.patch,
        device,
    );
    let path = dir.join(WEIGHTS_FILE);
    let stored: BTreeMap<String, Tensor> = Tensor::read_safetensors(&path)
        .map_err(|error| CheckpointError::Torch {
            path: path.clone(),
            error,
        })?
        .into_iter()
        .collect();
    let vars: BTreeMap<String, Tensor> = model.var_store_mut().variables().into_iter().collect();
    for name in stored.keys() {
        if !vars.contains_key(name) {
            return Err(CheckpointError::Tensor {
                path,
                name: name.clone(),
                reason: format!("not part of a {} model", card.method),
            });
        }
    }
    let _guard = tch::no_grad_guard();
    for (name, var) in vars {
        let Some(src) = stored.get(&name) else {
            return Err(CheckpointError::Tensor {
                path,
                name,
                reason: "missing from the file".into(),
            });
        };
        if src.size() != var.size() || src.kind() != var.kind() {
            return Err(CheckpointError::Tensor {
                path,
                name,
                reason: format!(
                    "stored {:?} {:?}, model needs {:?} {:?}",
                    src.kind(),
                    src.size(),
                    var.kind(),
                    var.size()
                ),
            });
        }
        let mut var = var;
        var.f_copy_(src).map_err(|error| CheckpointError::Torch {
            path: path.clone(),
            error,
        })?;
    }
    Ok((model, card))
}
