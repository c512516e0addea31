//! The project's messages (`scoop_msgs/msg/*`); the `.msg` files in
//! `msgs/msg/` are the definitions, these structs mirror them field by field.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::Pose;
use crate::std_msgs::Header;

/// scoop_msgs/msg/ScoopAction: one scoop, in the tray frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoopAction {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub depth: f64,
    pub stiffness: u8,
    pub linear_stiffness: f64,
    pub torsional_stiffness: f64,
    pub grid_index: i32,
}
crate::ros_message!(ScoopAction, "scoop_msgs", "ScoopAction");

impl ScoopAction {
    pub const STIFFNESS_SOFT: u8 = 0;
    pub const STIFFNESS_HARD: u8 = 1;
    /// `grid_index` of an action that is not on the grid.
    pub const OFF_GRID: i32 = -1;
}

/// scoop_msgs/msg/ActionGrid: the candidate set, see the .msg for the index order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ActionGrid {
    pub frame_id: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub yaw: Vec<f64>,
    pub depth: Vec<f64>,
    pub linear_stiffness: Vec<f64>,
    pub torsional_stiffness: Vec<f64>,
}
crate::ros_message!(ActionGrid, "scoop_msgs", "ActionGrid");

/// scoop_msgs/msg/PatchBatch: the RGB-D patches of one observation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PatchBatch {
    pub header: Header,
    pub observation_id: u64,
    /// 0: every patch of the grid; else the patches not here are that
    /// observation's.
    pub base_observation_id: u64,
    /// Grid position of each patch here; empty: every patch in grid order.
    pub patch_index: Vec<u32>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub yaw: Vec<f64>,
    pub rows: u32,
    pub cols: u32,
    pub length: f64,
    pub width: f64,
    pub encoding: String,
    pub depth_scale: f32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
crate::ros_message!(PatchBatch, "scoop_msgs", "PatchBatch");

impl PatchBatch {
    pub const ENCODING_RGB8_DEPTH16: &'static str = "rgb8_depth16";
}

/// scoop_msgs/msg/ScoopPredictions: mean and std for every grid action.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoopPredictions {
    pub header: Header,
    pub observation_id: u64,
    pub episode_id: String,
    pub model_id: String,
    pub support_size: u32,
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}
crate::ros_message!(ScoopPredictions, "scoop_msgs", "ScoopPredictions");

/// scoop_msgs/msg/ScoopTrajectory: timed scoop-tip poses plus stiffness.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoopTrajectory {
    pub header: Header,
    pub action: ScoopAction,
    pub poses: Vec<Pose>,
    pub time_from_start: Vec<Duration>,
    #[serde(with = "serde_bytes")]
    pub phase: Vec<u8>,
    pub linear_stiffness: f64,
    pub torsional_stiffness: f64,
}
crate::ros_message!(ScoopTrajectory, "scoop_msgs", "ScoopTrajectory");

impl ScoopTrajectory {
    pub const PHASE_APPROACH: u8 = 0;
    pub const PHASE_PENETRATE: u8 = 1;
    pub const PHASE_DRAG: u8 = 2;
    pub const PHASE_CLOSE: u8 = 3;
    pub const PHASE_LIFT: u8 = 4;
    pub const PHASE_RETREAT: u8 = 5;
    pub const PHASE_MEASURE: u8 = 6;
}

/// Outcome codes shared by ScoopResult.status and ExecuteScoop's result.
pub mod scoop_status {
    pub const SUCCEEDED: u8 = 0;
    pub const JAMMED: u8 = 1;
    pub const UNREACHABLE: u8 = 2;
    pub const TIMEOUT: u8 = 3;
    pub const ABORTED: u8 = 4;
    pub const MEASUREMENT_FAILED: u8 = 5;
}

/// scoop_msgs/msg/ScoopResult: one scoop's outcome.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoopResult {
    pub header: Header,
    pub episode_id: String,
    pub attempt: u32,
    pub observation_id: u64,
    pub action: ScoopAction,
    pub predicted_mean_cm3: f64,
    pub predicted_std_cm3: f64,
    pub volume_cm3: f64,
    pub status: u8,
    pub reason: String,
}
crate::ros_message!(ScoopResult, "scoop_msgs", "ScoopResult");

/// scoop_msgs/msg/ScoopTruth: the simulator's ground truth of one scoop.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoopTruth {
    pub header: Header,
    pub terrain_name: String,
    pub status: u8,
    pub reason: String,
    pub materials: Vec<String>,
    pub contents_cm3: Vec<f64>,
    pub volume_cm3: f64,
    pub terrain_lost_cm3: f64,
    pub achieved_depth: f64,
    pub max_force: f64,
    pub closed_angle_deg: f64,
}
crate::ros_message!(ScoopTruth, "scoop_msgs", "ScoopTruth");

/// scoop_msgs/msg/EpisodeStatus: where an episode stands.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStatus {
    pub header: Header,
    pub episode_id: String,
    pub state: u8,
    pub attempt: u32,
    pub max_attempts: u32,
    pub threshold_cm3: f64,
    pub best_volume_cm3: f64,
    pub message: String,
}
crate::ros_message!(EpisodeStatus, "scoop_msgs", "EpisodeStatus");

impl EpisodeStatus {
    pub const STATE_IDLE: u8 = 0;
    pub const STATE_CAPTURING: u8 = 1;
    pub const STATE_PREDICTING: u8 = 2;
    pub const STATE_PLANNING: u8 = 3;
    pub const STATE_EXECUTING: u8 = 4;
    pub const STATE_MEASURING: u8 = 5;
    pub const STATE_SUCCEEDED: u8 = 6;
    pub const STATE_FAILED: u8 = 7;
}
