//! The node's parameters (config/sim_node.yaml, a ROS 2 parameter file).

use std::path::Path;

use scoop_core::config::{check_range, ConfigError, Validate};
use scoop_core::{ParamFile, Stiffness};
use scoop_ros::camera::DepthEncoding;
use scoop_sim::tool_contact::ToolContactParams;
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
    /// Simulated seconds per wall-clock second (/clock runs this fast).
    pub real_time_factor: f64,
    pub arm: ArmParams,
}

/// The simulated arm and its scoop.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmParams {
    /// Hz of the physics, /joint_states, the wrench, /tf and /clock.
    pub control_rate_hz: f64,
    /// A joint command may ask for this many times a joint's velocity limit
    /// over its time (the arm then moves at the limit); more is refused.
    pub speed_tolerance: f64,
    /// The impedance the arm is assumed to yield with until a controller
    /// announces its goal's (on the executing-trajectory topic).
    pub default_stiffness: Stiffness,
    /// Link whose frame the F/T wrench is published in.
    pub wrench_frame: String,
    pub contact: ToolContactParams,
    /// The arm is at the measurement pose when the scoop tip is within
    /// this distance (m) and angle (deg) of it and every joint is slower
    /// than `still_speed` (rad/s): then the scoop camera publishes.
    pub measurement_position_tolerance: f64,
    pub measurement_angle_tolerance_deg: f64,
    pub still_speed: f64,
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
        check_range(
            source,
            "real_time_factor",
            self.real_time_factor,
            0.01,
            100.0,
        )?;
        let a = &self.arm;
        check_range(
            source,
            "arm.control_rate_hz",
            a.control_rate_hz,
            10.0,
            2000.0,
        )?;
        check_range(source, "arm.speed_tolerance", a.speed_tolerance, 1.0, 10.0)?;
        check_range(
            source,
            "arm.contact.rigid_stiffness",
            a.contact.rigid_stiffness,
            100.0,
            1e6,
        )?;
        check_range(
            source,
            "arm.contact.exit_height",
            a.contact.exit_height,
            0.0,
            0.1,
        )?;
        check_range(
            source,
            "arm.contact.dump_height",
            a.contact.dump_height,
            0.01,
            1.0,
        )?;
        check_range(
            source,
            "arm.contact.close_threshold_deg",
            a.contact.close_threshold_deg,
            0.1,
            30.0,
        )?;
        check_range(
            source,
            "arm.measurement_position_tolerance",
            a.measurement_position_tolerance,
            1e-4,
            0.1,
        )?;
        check_range(
            source,
            "arm.measurement_angle_tolerance_deg",
            a.measurement_angle_tolerance_deg,
            0.01,
            20.0,
        )?;
        check_range(source, "arm.still_speed", a.still_speed, 1e-4, 1.0)?;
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
