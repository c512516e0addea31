//! Scoop datasets made by the simulator with the paper's protocol, stored
//! in a documented, versioned format readable from Python (safetensors +
//! JSON manifest, see docs/DATASET.md), plus the loader later stages use,
//! the calibration report, the gallery and the benchmarks.

pub mod bench;
pub mod format;
pub mod gallery;
pub mod generate;
pub mod protocol;
pub mod repeatability;
pub mod sessions;
pub mod stats;
pub mod swept_ground;

pub use format::{Dataset, DatasetError, Manifest, SplitData};
pub use generate::{generate, GenerateOptions, ScoopSampling, SimAssets, SplitPlatforms};
pub use protocol::{Split, TerrainSpec};
