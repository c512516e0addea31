//! Topic, service, action and frame names, defined once.
//!
//! Camera topics follow realsense2_camera (`/camera/color/image_raw`,
//! `/camera/aligned_depth_to_color/image_raw`) so a real L515 / D415 or a
//! recorded bag drops in; the arm follows ros2_control conventions.

/// Topics.
pub mod topics {
    pub const COLOR_IMAGE: &str = "/camera/color/image_raw";
    pub const COLOR_CAMERA_INFO: &str = "/camera/color/camera_info";
    pub const DEPTH_IMAGE: &str = "/camera/aligned_depth_to_color/image_raw";
    pub const DEPTH_CAMERA_INFO: &str = "/camera/aligned_depth_to_color/camera_info";

    pub const PATCHES: &str = "/scoop/patches";
    pub const PREDICTIONS: &str = "/scoop/predictions";
    pub const CHOSEN_ACTION: &str = "/scoop/chosen_action";
    pub const CHOSEN_POSE: &str = "/scoop/chosen_pose";
    pub const TRAJECTORY: &str = "/scoop/trajectory";
    pub const SCORE_MAP: &str = "/scoop/score_map";
    /// The tray map of the latest observation, tray frame, one pixel per
    /// map cell: heights (32FC1, m) and colour (rgb8).
    pub const TRAY_HEIGHT_MAP: &str = "/scoop/tray_map/height";
    pub const TRAY_COLOR_MAP: &str = "/scoop/tray_map/color";
    /// The camera frame an observation was made of (latched, the latest),
    /// stamped as the observation: what the robot saw when it chose, kept
    /// in an episode's bag where the camera streams are not (colour rgb8,
    /// depth 32FC1 in metres, camera info).
    pub const OBSERVATION_COLOR: &str = "/scoop/observation/color/image_raw";
    pub const OBSERVATION_DEPTH: &str = "/scoop/observation/depth/image_raw";
    pub const OBSERVATION_CAMERA_INFO: &str = "/scoop/observation/camera_info";
    pub const RESULT: &str = "/scoop/result";
    pub const EPISODE_STATUS: &str = "/scoop/episode_status";
    pub const ACTION_GRID: &str = "/scoop/action_grid";
    pub const MARKERS: &str = "/scoop/markers";
    /// The trajectory the controller is executing (latched), with its
    /// impedance: what the simulator takes the arm's compliance from.
    pub const EXECUTING_TRAJECTORY: &str = "/scoop/executing_trajectory";

    /// The held scoop as the depth camera sees it at the measurement pose
    /// (the simulator's; on a robot, the camera's depth image masked to
    /// the scoop's region), with its camera info.
    pub const SCOOP_DEPTH_IMAGE: &str = "/scoop_camera/depth/image_raw";
    pub const SCOOP_DEPTH_CAMERA_INFO: &str = "/scoop_camera/depth/camera_info";
    /// The simulator's ground truth of each scoop (scoop_msgs/ScoopTruth).
    pub const SCOOP_TRUTH: &str = "/sim/scoop_truth";

    pub const JOINT_STATES: &str = "/joint_states";
    /// Tool force/torque, as ros2_control's force_torque_sensor_broadcaster.
    pub const TOOL_WRENCH: &str = "/force_torque_sensor_broadcaster/wrench";
    pub const JOINT_TRAJECTORY_COMMAND: &str = "/joint_trajectory_controller/joint_trajectory";
    pub const FORWARD_POSITION_COMMAND: &str = "/forward_position_controller/commands";

    pub const TF: &str = "/tf";
    pub const TF_STATIC: &str = "/tf_static";
    pub const CLOCK: &str = "/clock";
}

/// Services.
pub mod services {
    pub const CAPTURE_OBSERVATION: &str = "/scoop/capture_observation";
    pub const MEASURE_VOLUME: &str = "/scoop/measure_volume";
    /// The simulator's terrain reset (scoop_sim_node).
    pub const RESET_TERRAIN: &str = "/sim/reset_terrain";
}

/// Actions.
pub mod actions {
    pub const EXECUTE_SCOOP: &str = "/scoop/execute_scoop";
    pub const RUN_EPISODE: &str = "/scoop/run_episode";
}

/// Frame ids (REP 105 / REP 103 conventions).
pub mod frames {
    pub const WORLD: &str = "world";
    /// Tray corner on the floor, x along the long side, z up.
    pub const TRAY: &str = "tray";
    pub const CAMERA_LINK: &str = "camera_link";
    pub const CAMERA_COLOR_OPTICAL: &str = "camera_color_optical_frame";
    pub const ARM_BASE: &str = "base_link";
    pub const SCOOP_TIP: &str = "scoop_tip";
}
