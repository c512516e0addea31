//! The node's parameters (config/sim_node.yaml, a ROS 2 parameter file).

use std::path::Path;

use scoop_core::config::{check_range, ConfigError, Validate};
use scoop_core::ParamFile;
use scoop_ros::camera::DepthEncoding;
use serde::Deserialize;

use crate::{TerrainChoice, WorldError};

/// `sim_node` of the parameter file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimNodeParams {
    /// Hz, colour + depth frames.
    pub camera_rate_hz: f64,
    /// 16UC1 (mm, as RealSense) or 32FC1 (m).
    pub depth_encoding: DepthEncoding,
    /// The terrain at start; `reset_terrain` changes it.
    pub terrain: TerrainParams,
}

/// A terrain as the reset service names one (scoop_msgs/srv/ResetTerrain).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainParams {
    #[serde(default)]
    pub split: String,
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub dataset_seed: u64,
    #[serde(default)]
    pub recipe: String,
    #[serde(default)]
    pub materials: Vec<String>,
    #[serde(default)]
    pub seed: u64,
}

impl TerrainParams {
    pub fn choice(&self) -> Result<TerrainChoice, WorldError> {
        TerrainChoice::from_fields(
            &self.split,
            &self.name,
            self.dataset_seed,
            &self.recipe,
            &self.materials,
            self.seed,
        )
    }
}

impl Validate for SimNodeParams {
    fn validate(&self, source: &str) -> Result<(), ConfigError> {
        check_range(source, "camera_rate_hz", self.camera_rate_hz, 0.1, 60.0)?;
        if self.terrain.split.is_empty() && self.terrain.recipe.is_empty() {
            return Err(ConfigError::invalid(
                source,
                "terrain",
                "{}",
                "needs a split and name, or a recipe",
            ));
        }
        Ok(())
    }
}

impl SimNodeParams {
    /// The `sim_node` parameters of node `node` (fully qualified) in `path`.
    pub fn load(path: &Path, node: &str) -> Result<Self, scoop_core::ParamError> {
        ParamFile::load(path)?.get(node, "sim_node")
    }
}
