//! sensor_msgs: images, camera calibration, joint states.

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// sensor_msgs/msg/Image. Conversions to typed pixel buffers, with checks of
/// encoding, step and size, live in `scoop_ros::image`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
crate::ros_message!(Image, "sensor_msgs", "Image");

/// sensor_msgs/msg/CompressedImage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
crate::ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");

/// sensor_msgs/msg/RegionOfInterest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}
crate::ros_message!(RegionOfInterest, "sensor_msgs", "RegionOfInterest");

/// sensor_msgs/msg/CameraInfo (Jazzy field names: lower-case d, k, r, p).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3x3: fx 0 cx / 0 fy cy / 0 0 1.
    pub k: [f64; 9],
    /// Rectification rotation, row-major 3x3.
    pub r: [f64; 9],
    /// Projection, row-major 3x4.
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}
crate::ros_message!(CameraInfo, "sensor_msgs", "CameraInfo");

/// sensor_msgs/msg/JointState.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}
crate::ros_message!(JointState, "sensor_msgs", "JointState");
