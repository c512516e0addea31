//! ROS 2 message types of the scooping suite, as serde structs that
//! `ros2-client` sends over DDS.
//!
//! Two kinds of types live here:
//! - the project's own interfaces ([`msg`], [`srv`], [`action`]), whose
//!   canonical definitions are the `.msg` / `.srv` / `.action` files of this
//!   ROS 2 interface package (a ROS 2 Jazzy user `colcon build`s them);
//! - the standard ROS 2 messages the suite uses ([`std_msgs`],
//!   [`sensor_msgs`], ...), declared here because `ros2-client` ships none.
//!
//! Field order and types follow the ROS definitions exactly, since CDR has no
//! field names: `msgs/tests/golden_cdr.rs` checks every type byte for byte
//! against CDR written by the independent `rosbags` serializer.
//! `uint8[]` fields use `serde_bytes` (a VGA image decodes ~50x faster).

pub mod action;
pub mod builtin_interfaces;
pub mod geometry_msgs;
pub mod msg;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod srv;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod trajectory_msgs;
pub mod visualization_msgs;

use ros2_client::{ActionTypeName, MessageTypeName, ServiceTypeName};

/// A message type with its ROS 2 name (`package/msg/Name`).
pub trait RosMessage:
    ros2_client::Message + Clone + PartialEq + std::fmt::Debug + Default + Send + Sync + 'static
{
    const PACKAGE: &'static str;
    /// `msg`, or `srv` / `action` for the messages rosidl generates from a
    /// service or action definition (`MeasureVolume_Request`, ...).
    const INTERFACE: &'static str = "msg";
    const NAME: &'static str;

    /// The ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    fn ros_type_name() -> String {
        format!("{}/{}/{}", Self::PACKAGE, Self::INTERFACE, Self::NAME)
    }

    /// The name `ros2-client` needs to create a topic of this type.
    fn message_type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// A service type: request and response with their ROS 2 name.
pub trait RosService {
    type Request: RosMessage;
    type Response: RosMessage;
    const PACKAGE: &'static str;
    const NAME: &'static str;

    fn service_type_name() -> ServiceTypeName {
        ServiceTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// An action type: goal, result and feedback with their ROS 2 name.
pub trait RosAction {
    type Goal: RosMessage;
    type Result: RosMessage;
    type Feedback: RosMessage;
    const PACKAGE: &'static str;
    const NAME: &'static str;

    fn action_type_name() -> ActionTypeName {
        ActionTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// Implements [`RosMessage`] (and `ros2_client::Message`) for a struct.
macro_rules! ros_message {
    ($ty:ty, $package:literal, $name:literal) => {
        $crate::ros_message!($ty, $package, "msg", $name);
    };
    ($ty:ty, $package:literal, $interface:literal, $name:literal) => {
        impl ros2_client::Message for $ty {}
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $package;
            const INTERFACE: &'static str = $interface;
            const NAME: &'static str = $name;
        }
    };
}
pub(crate) use ros_message;

/// Calls `$callback!(RustType)` for every message type of the
/// crate, so tests and tools can iterate over all of them without a list that
/// drifts. Service requests/responses and action goals/results/feedbacks are
/// included under the names rosidl gives their generated messages.
#[macro_export]
macro_rules! for_each_message_type {
    ($callback:ident) => {
        $callback!($crate::builtin_interfaces::Time);
        $callback!($crate::builtin_interfaces::Duration);
        $callback!($crate::std_msgs::Header);
        $callback!($crate::std_msgs::String);
        $callback!($crate::std_msgs::ColorRgba);
        $callback!($crate::std_msgs::MultiArrayDimension);
        $callback!($crate::std_msgs::MultiArrayLayout);
        $callback!($crate::std_msgs::Float64MultiArray);
        $callback!($crate::geometry_msgs::Point);
        $callback!($crate::geometry_msgs::Quaternion);
        $callback!($crate::geometry_msgs::Vector3);
        $callback!($crate::geometry_msgs::Pose);
        $callback!($crate::geometry_msgs::PoseStamped);
        $callback!($crate::geometry_msgs::Transform);
        $callback!($crate::geometry_msgs::TransformStamped);
        $callback!($crate::geometry_msgs::Wrench);
        $callback!($crate::geometry_msgs::WrenchStamped);
        $callback!($crate::sensor_msgs::Image);
        $callback!($crate::sensor_msgs::CompressedImage);
        $callback!($crate::sensor_msgs::RegionOfInterest);
        $callback!($crate::sensor_msgs::CameraInfo);
        $callback!($crate::sensor_msgs::JointState);
        $callback!($crate::trajectory_msgs::JointTrajectoryPoint);
        $callback!($crate::trajectory_msgs::JointTrajectory);
        $callback!($crate::tf2_msgs::TfMessage);
        $callback!($crate::rosgraph_msgs::Clock);
        $callback!($crate::visualization_msgs::UvCoordinate);
        $callback!($crate::visualization_msgs::MeshFile);
        $callback!($crate::visualization_msgs::Marker);
        $callback!($crate::msg::ScoopAction);
        $callback!($crate::msg::ActionGrid);
        $callback!($crate::msg::PatchBatch);
        $callback!($crate::msg::ScoopPredictions);
        $callback!($crate::msg::ScoopTrajectory);
        $callback!($crate::msg::ScoopResult);
        $callback!($crate::msg::ScoopTruth);
        $callback!($crate::msg::EpisodeStatus);
        $callback!($crate::srv::CaptureObservationRequest);
        $callback!($crate::srv::CaptureObservationResponse);
        $callback!($crate::srv::MeasureVolumeRequest);
        $callback!($crate::srv::MeasureVolumeResponse);
        $callback!($crate::srv::ResetTerrainRequest);
        $callback!($crate::srv::ResetTerrainResponse);
        $callback!($crate::action::ExecuteScoopGoal);
        $callback!($crate::action::ExecuteScoopResult);
        $callback!($crate::action::ExecuteScoopFeedback);
        $callback!($crate::action::RunEpisodeGoal);
        $callback!($crate::action::RunEpisodeResult);
        $callback!($crate::action::RunEpisodeFeedback);
    };
}
