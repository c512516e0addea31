//! The world's state as a RealSense driver, ros2_control and tf2 publish
//! it, and the simulator's own ground truth.

use nalgebra::Isometry3;
use scoop_controller::interfaces::{self, InterfaceError};
use scoop_controller::Platform;
use scoop_core::{CameraIntrinsics, RgbdFrame};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::geometry_msgs::WrenchStamped;
use scoop_msgs::msg::ScoopTruth;
use scoop_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use scoop_msgs::srv::ResetTerrainRequest;
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::camera::{camera_info, frame_to_messages, CameraMessages, DepthEncoding};
use scoop_ros::convert::transform_stamped;
use scoop_ros::image::DepthImage;
use scoop_ros::names::frames;
use scoop_sim::measure::ScoopView;
use scoop_sim::scoop::ScoopOutcome;

use crate::robot::RobotState;
use crate::{TerrainChoice, WorldError};

use crate::SimWorld;

/// Colour, aligned depth and camera info of one frame, stamped `stamp` in
/// the colour optical frame.
pub fn camera_messages(frame: &RgbdFrame, stamp: Time, depth: DepthEncoding) -> CameraMessages {
    frame_to_messages(
        frame,
        Header::new(stamp, frames::CAMERA_COLOR_OPTICAL),
        depth,
    )
}

/// The fixed frames of the simulated cell, for /tf_static: the world is
/// the tray frame; the camera's optical frame and the arm's base are
/// placed in it.
pub fn static_transforms(world: &SimWorld, platform: &Platform, stamp: Time) -> TfMessage {
    let tray = Header::new(stamp, frames::TRAY);
    TfMessage {
        transforms: vec![
            transform_stamped(
                &nalgebra::Isometry3::identity(),
                Header::new(stamp, frames::WORLD),
                frames::TRAY,
            ),
            transform_stamped(
                &world.camera().tray_from_camera,
                tray.clone(),
                frames::CAMERA_COLOR_OPTICAL,
            ),
            transform_stamped(&platform.tray_from_base, tray, frames::ARM_BASE),
        ],
    }
}

/// The scoop camera's depth image (the held scoop, the background masked:
/// no return) and its camera info, in the colour optical frame.
pub fn scoop_depth_messages(
    view: &ScoopView,
    intrinsics: &CameraIntrinsics,
    stamp: Time,
    depth: DepthEncoding,
) -> (Image, CameraInfo) {
    let header = Header::new(stamp, frames::CAMERA_COLOR_OPTICAL);
    let (w, h) = (intrinsics.width, intrinsics.height);
    let pixels = DepthImage::from_raw(w, h, view.to_image(w as usize, h as usize))
        .expect("a view laid out as a whole image");
    (
        depth.image(&pixels, header.clone()),
        camera_info(intrinsics, header),
    )
}

/// The ground truth of a scoop that ended, for /sim/scoop_truth.
pub fn scoop_truth(
    outcome: &ScoopOutcome,
    world: &SimWorld,
    terrain_lost: f64,
    stamp: Time,
) -> ScoopTruth {
    let library = &world.assets().library;
    ScoopTruth {
        header: Header::new(stamp, frames::TRAY),
        terrain_name: world.terrain_name().to_string(),
        status: outcome.status.code(),
        reason: outcome.reason.clone(),
        materials: library.materials.iter().map(|m| m.name.clone()).collect(),
        contents_cm3: outcome.contents.iter().map(|v| v * 1e6).collect(),
        volume_cm3: outcome.volume * 1e6,
        terrain_lost_cm3: terrain_lost * 1e6,
        achieved_depth: outcome.achieved_depth,
        max_force: outcome.max_force,
        closed_angle_deg: outcome.closed_angle_deg,
    }
}

/// What the arm's drivers publish for one robot state: the joint state,
/// the F/T wrench in `wrench_frame` (an error when that frame is not one
/// of the arm's), and the scoop tip for /tf, all stamped `stamp`.
pub struct ArmMessages {
    pub joint_state: JointState,
    pub wrench: Result<WrenchStamped, InterfaceError>,
    pub tip: TfMessage,
}

pub fn arm_messages(
    platform: &Platform,
    wrench_frame: &str,
    state: &RobotState,
    stamp: Time,
) -> ArmMessages {
    let joint_state = interfaces::joint_state(
        platform,
        &state.joints,
        &state.velocities,
        Header::new(stamp, ""),
    );
    let wrench = interfaces::wrench_from_tray(
        platform,
        frames::TRAY,
        wrench_frame,
        &state.force,
        &state.torque,
        &state.joints,
    )
    .map(|wrench| WrenchStamped {
        header: Header::new(stamp, wrench_frame),
        wrench,
    });
    ArmMessages {
        joint_state,
        wrench,
        tip: tip_transform(&state.tip, stamp),
    }
}

/// The scoop tip in the tray frame, for /tf.
pub fn tip_transform(tip: &Isometry3<f64>, stamp: Time) -> TfMessage {
    TfMessage {
        transforms: vec![transform_stamped(
            tip,
            Header::new(stamp, frames::TRAY),
            frames::SCOOP_TIP,
        )],
    }
}

/// The terrain a /sim/reset_terrain request names.
pub fn choice_from_request(r: &ResetTerrainRequest) -> Result<TerrainChoice, WorldError> {
    TerrainChoice::from_fields(
        &r.split,
        &r.name,
        r.dataset_seed,
        &r.recipe,
        &r.materials,
        r.seed,
    )
}

/// The /sim/reset_terrain request that names `choice`.
pub fn reset_request(choice: &TerrainChoice) -> ResetTerrainRequest {
    match choice {
        TerrainChoice::Recipe {
            recipe,
            materials,
            seed,
        } => ResetTerrainRequest {
            recipe: recipe.clone(),
            materials: materials.clone(),
            seed: *seed,
            ..Default::default()
        },
        TerrainChoice::Dataset {
            split,
            name,
            dataset_seed,
        } => ResetTerrainRequest {
            split: split.name().into(),
            name: name.clone(),
            dataset_seed: *dataset_seed,
            ..Default::default()
        },
    }
}
