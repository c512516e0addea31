//! The project's services (`scoop_msgs/srv/*`).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::RosService;

/// scoop_msgs/srv/CaptureObservation: take an RGB-D frame, crop the patches.
pub struct CaptureObservation;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CaptureObservationRequest {
    pub camera_name: String,
    /// Every patch, not only those changed since the last observation
    /// (a reader that missed the last one asks for this).
    pub complete: bool,
}
crate::ros_message!(
    CaptureObservationRequest,
    "scoop_msgs",
    "srv",
    "CaptureObservation_Request"
);

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CaptureObservationResponse {
    pub success: bool,
    pub message: String,
    pub observation_id: u64,
    pub stamp: Time,
}
crate::ros_message!(
    CaptureObservationResponse,
    "scoop_msgs",
    "srv",
    "CaptureObservation_Response"
);

impl RosService for CaptureObservation {
    type Request = CaptureObservationRequest;
    type Response = CaptureObservationResponse;
    const PACKAGE: &'static str = "scoop_msgs";
    const NAME: &'static str = "CaptureObservation";
}

/// scoop_msgs/srv/MeasureVolume: measure the scoop's contents.
pub struct MeasureVolume;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeasureVolumeRequest {
    pub episode_id: String,
    pub attempt: u32,
}
crate::ros_message!(
    MeasureVolumeRequest,
    "scoop_msgs",
    "srv",
    "MeasureVolume_Request"
);

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeasureVolumeResponse {
    pub success: bool,
    pub message: String,
    pub volume_cm3: f64,
}
crate::ros_message!(
    MeasureVolumeResponse,
    "scoop_msgs",
    "srv",
    "MeasureVolume_Response"
);

impl RosService for MeasureVolume {
    type Request = MeasureVolumeRequest;
    type Response = MeasureVolumeResponse;
    const PACKAGE: &'static str = "scoop_msgs";
    const NAME: &'static str = "MeasureVolume";
}

/// scoop_msgs/srv/ResetTerrain: start the simulator on a new terrain.
pub struct ResetTerrain;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetTerrainRequest {
    pub split: String,
    pub name: String,
    pub dataset_seed: u64,
    pub recipe: String,
    pub materials: Vec<String>,
    pub seed: u64,
}
crate::ros_message!(
    ResetTerrainRequest,
    "scoop_msgs",
    "srv",
    "ResetTerrain_Request"
);

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetTerrainResponse {
    pub success: bool,
    pub message: String,
    pub terrain_name: String,
}
crate::ros_message!(
    ResetTerrainResponse,
    "scoop_msgs",
    "srv",
    "ResetTerrain_Response"
);

impl RosService for ResetTerrain {
    type Request = ResetTerrainRequest;
    type Response = ResetTerrainResponse;
    const PACKAGE: &'static str = "scoop_msgs";
    const NAME: &'static str = "ResetTerrain";
}
