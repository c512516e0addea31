//! The paper's experiments on the simulated test database, as library
//! calls behind `scoop train` and `scoop eval ...`: training methods into
//! checkpoints, simulated deployment (attempts until reward >= B), k-shot
//! prediction accuracy (MAE), the split ablation, and their Markdown / CSV /
//! PNG reports.

pub mod bench;
pub mod execution_gap;
pub mod experiments;
pub mod explained;
pub mod intervals;
pub mod load;
pub mod owlat;
pub mod report;
pub mod residuals;
pub mod rollout;
pub mod rollouts;
pub mod suite;
pub mod training;
pub mod trial_figure;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Dataset(#[from] scoop_dataset::DatasetError),
    #[error(transparent)]
    Checkpoint(#[from] scoop_model::CheckpointError),
    #[error(transparent)]
    Train(#[from] scoop_model::train::TrainError),
    #[error(transparent)]
    Model(#[from] scoop_model::model::ModelError),
    #[error("{0}")]
    Data(String),
    #[error("{path}: {error}")]
    Io {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    #[error("plot {path}: {reason}")]
    Plot {
        path: std::path::PathBuf,
        reason: String,
    },
}
