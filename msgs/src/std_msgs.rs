//! std_msgs: headers, strings, colours, multi-arrays.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// std_msgs/msg/Header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: std::string::String,
}
crate::ros_message!(Header, "std_msgs", "Header");

impl Header {
    pub fn new(stamp: Time, frame_id: impl Into<std::string::String>) -> Self {
        Self {
            stamp,
            frame_id: frame_id.into(),
        }
    }
}

/// std_msgs/msg/String.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct String {
    pub data: std::string::String,
}
crate::ros_message!(String, "std_msgs", "String");

/// std_msgs/msg/ColorRGBA, components in 0..1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    pub r: f32,
    pub g: f32,
    pub b: f32,
    pub a: f32,
}
crate::ros_message!(ColorRgba, "std_msgs", "ColorRGBA");

/// std_msgs/msg/MultiArrayDimension.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: std::string::String,
    pub size: u32,
    pub stride: u32,
}
crate::ros_message!(MultiArrayDimension, "std_msgs", "MultiArrayDimension");

/// std_msgs/msg/MultiArrayLayout.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}
crate::ros_message!(MultiArrayLayout, "std_msgs", "MultiArrayLayout");

/// std_msgs/msg/Float64MultiArray, what ros2_control's
/// forward_position_controller takes as its command.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}
crate::ros_message!(Float64MultiArray, "std_msgs", "Float64MultiArray");
