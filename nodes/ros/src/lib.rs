//! ROS 2 plumbing of the scooping suite, in one place: a context built from
//! the standard ROS environment variables (ros2-client ignores them), QoS
//! profiles equal to rclpy's, topic / service / frame names, ROS 2 parameter
//! files, a node handle that shuts down cleanly on SIGINT / SIGTERM, and
//! validated conversions between `sensor_msgs/Image` and pixel buffers.
//!
//! Node binaries use this crate and the domain libraries; nothing else in the
//! workspace talks to DDS.

pub mod context;
pub mod convert;
pub mod echo;
pub mod image;
pub mod names;
pub mod node;
/// Parameter files live in scoop_core (no DDS needed); re-exported here
/// because nodes reach for them with the rest of the plumbing.
pub mod params {
    pub use scoop_core::params::*;
}
pub mod qos;
pub mod shutdown;

pub use context::{DiscoveryRange, RosEnvironment, ServiceMappingChoice};
pub use node::{RosError, SuiteNode};
pub use params::{ParamError, ParamFile};
pub use shutdown::ShutdownSignal;
