//! The project's actions (`scoop_msgs/action/*`). `ros2-client` wraps these
//! goal / result / feedback structs in the standard action protocol types.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::Pose;
use crate::msg::{EpisodeStatus, ScoopResult, ScoopTrajectory};
use crate::RosAction;

/// scoop_msgs/action/ExecuteScoop: track a scoop trajectory under impedance control.
pub struct ExecuteScoop;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ExecuteScoopGoal {
    pub trajectory: ScoopTrajectory,
}
crate::ros_message!(
    ExecuteScoopGoal,
    "scoop_msgs",
    "action",
    "ExecuteScoop_Goal"
);

/// Status codes are those of [`crate::msg::scoop_status`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ExecuteScoopResult {
    pub status: u8,
    pub reason: String,
    pub max_force: f64,
    pub achieved_depth: f64,
}
crate::ros_message!(
    ExecuteScoopResult,
    "scoop_msgs",
    "action",
    "ExecuteScoop_Result"
);

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ExecuteScoopFeedback {
    pub progress: f32,
    pub force: f64,
    pub tip_pose: Pose,
}
crate::ros_message!(
    ExecuteScoopFeedback,
    "scoop_msgs",
    "action",
    "ExecuteScoop_Feedback"
);

impl RosAction for ExecuteScoop {
    type Goal = ExecuteScoopGoal;
    type Result = ExecuteScoopResult;
    type Feedback = ExecuteScoopFeedback;
    const PACKAGE: &'static str = "scoop_msgs";
    const NAME: &'static str = "ExecuteScoop";
}

/// scoop_msgs/action/RunEpisode: scoop adaptively until the threshold is met.
pub struct RunEpisode;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunEpisodeGoal {
    pub episode_id: String,
    pub threshold_cm3: f64,
    pub max_attempts: u32,
    pub policy: String,
    pub ucb_gamma: f64,
}
crate::ros_message!(RunEpisodeGoal, "scoop_msgs", "action", "RunEpisode_Goal");

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunEpisodeResult {
    pub success: bool,
    pub attempts: u32,
    pub results: Vec<ScoopResult>,
    pub message: String,
}
crate::ros_message!(
    RunEpisodeResult,
    "scoop_msgs",
    "action",
    "RunEpisode_Result"
);

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunEpisodeFeedback {
    pub status: EpisodeStatus,
    pub last_result: ScoopResult,
}
crate::ros_message!(
    RunEpisodeFeedback,
    "scoop_msgs",
    "action",
    "RunEpisode_Feedback"
);

impl RosAction for RunEpisode {
    type Goal = RunEpisodeGoal;
    type Result = RunEpisodeResult;
    type Feedback = RunEpisodeFeedback;
    const PACKAGE: &'static str = "scoop_msgs";
    const NAME: &'static str = "RunEpisode";
}
