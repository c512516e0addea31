//! The world's state as a RealSense driver and tf2 publish it.

use scoop_controller::Platform;
use scoop_core::RgbdFrame;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::camera::{frame_to_messages, CameraMessages, DepthEncoding};
use scoop_ros::convert::transform_stamped;
use scoop_ros::names::frames;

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
