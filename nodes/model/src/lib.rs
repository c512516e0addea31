//! Models of scooped volume on libtorch (via tch): the deep-kernel Gaussian
//! process of kCMD and every baseline of the paper (SL, DKMT, CNP, iMAML,
//! kCMD with random and material splits), their training, checkpoints,
//! and the Sinkhorn task distances kCMD splits by.
//!
//! A model is a struct with a config and a forward ([`model`]); training
//! ([`train`]) and checkpoints ([`checkpoint`]) work on `dyn VolumeModel`.

pub mod checkpoint;
pub mod config;
pub mod cpu;
pub mod data;
pub mod gp;
pub mod model;
pub mod net;
pub mod serving;
pub mod train;
pub mod transport;

pub use checkpoint::{CheckpointError, ModelCard};
pub use config::{ModelConfig, ModelFile, TrainConfig};
pub use data::{SampleSource, ScoopInputs, ScoopSamples};
pub use gp::{
    negative_log_marginal_likelihood, posterior, rbf_kernel, softplus_positive, ExtraTerms, GpError,
};
pub use model::{DeepKernelGp, Method, PlaceTerm, Prediction, QueryBatch, Support, VolumeModel};
