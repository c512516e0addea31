//! geometry_msgs: points, poses, transforms, wrenches.

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// geometry_msgs/msg/Point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
crate::ros_message!(Point, "geometry_msgs", "Point");

/// geometry_msgs/msg/Quaternion (x, y, z, w order on the wire).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
crate::ros_message!(Quaternion, "geometry_msgs", "Quaternion");

impl Default for Quaternion {
    /// The identity rotation, as the ROS message default is.
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// geometry_msgs/msg/Vector3.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
crate::ros_message!(Vector3, "geometry_msgs", "Vector3");

/// geometry_msgs/msg/Pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}
crate::ros_message!(Pose, "geometry_msgs", "Pose");

/// geometry_msgs/msg/PoseStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
crate::ros_message!(PoseStamped, "geometry_msgs", "PoseStamped");

/// geometry_msgs/msg/Transform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}
crate::ros_message!(Transform, "geometry_msgs", "Transform");

/// geometry_msgs/msg/TransformStamped: `header.frame_id` is the parent,
/// `child_frame_id` the child, as tf2 expects.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
crate::ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");

/// geometry_msgs/msg/Wrench.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}
crate::ros_message!(Wrench, "geometry_msgs", "Wrench");

/// geometry_msgs/msg/WrenchStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}
crate::ros_message!(WrenchStamped, "geometry_msgs", "WrenchStamped");
