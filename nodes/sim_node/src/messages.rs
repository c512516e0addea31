//! The world's state as a RealSense driver, ros2_control and tf2 publish
//! it, and the simulator's own ground truth.

use nalgebra::Isometry3;
use scoop_controller::Platform;
use scoop_core::{CameraIntrinsics, RgbdFrame};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::msg::ScoopTruth;
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::camera::{camera_info, frame_to_messages, CameraMessages, DepthEncoding};
use scoop_ros::convert::transform_stamped;
use scoop_ros::image::{self, DepthImage};
use scoop_ros::names::frames;
use scoop_sim::measure::ScoopView;
use scoop_sim::scoop::ScoopOutcome;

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
    let image = match depth {
        DepthEncoding::Millimetres => image::from_depth_m_as_mm(&pixels, header.clone()),
        DepthEncoding::Metres => image::from_depth_m(&pixels, header.clone()),
    };
    (image, camera_info(intrinsics, header))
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
