//! ROS 2 plumbing of the scooping suite, in one place: a context built from
//! the standard ROS environment variables (ros2-client ignores them), QoS
//! profiles equal to rclpy's, topic / service / frame names, ROS 2 parameter
//! files, a node handle that shuts down cleanly on SIGINT / SIGTERM, and
//! validated conversions between `sensor_msgs/Image` and pixel buffers, and
//! between RGB-D frames and a camera driver's topics.
//!
//! Node binaries use this crate and the domain libraries; nothing else in the
//! workspace talks to DDS.

pub mod bag;
pub mod camera;
pub mod clock;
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
pub mod process;
pub mod qos;
pub mod runner;
pub mod shutdown;

/// The log filter the suite's binaries start with (`RUST_LOG` overrides
/// it): RustDDS warns on every datagram over 1500 bytes, and ros2-client on
/// every service request from a RustDDS peer (no related sample identity).
/// RustDDS's discovery database logs an error for a topic seen with two
/// types, which every ros2-client node causes once a real /clock exists:
/// ros2-client 0.12's spinner declares /clock as builtin_interfaces/Time,
/// ROS 2 (and the simulator) as rosgraph_msgs/Clock, the same bytes on the
/// wire; endpoints of each type still match their own.
/// k (the URDF kinematics) logs every link of every arm it loads at info.
pub const DEFAULT_LOG_FILTER: &str = "info,k=warn,rustdds=error,rustdds::discovery::discovery_db=off,ros2_client=warn,ros2_client::service::wrappers=error";

/// The body of a node binary's `main`: logging with [`DEFAULT_LOG_FILTER`],
/// a two-worker tokio runtime, `run` on it; on error, the error's chain on
/// stderr and exit status 1.
pub fn node_main<E: std::fmt::Display>(run: impl std::future::Future<Output = Result<(), E>>) {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(DEFAULT_LOG_FILTER))
        .init();
    process::keep_freed_heap();
    let outcome = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))
        .and_then(|runtime| runtime.block_on(run).map_err(|e| format!("{e:#}")));
    if let Err(e) = outcome {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

pub use context::{DiscoveryRange, RosEnvironment, ServiceMappingChoice};
pub use node::{RosError, SuiteNode};
pub use params::{ParamError, ParamFile};
pub use shutdown::ShutdownSignal;
