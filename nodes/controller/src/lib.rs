//! The arm side of the suite. Today: URDF kinematics for the UR5e and the
//! Barrett WAM with the scoop (`urdf/`), checked against the arms' DH
//! tables. The scoop trajectory timing, feasibility checks, impedance
//! controller and its ROS node build on this (issue #5).

pub mod bench;
pub mod collision;
pub mod control;
pub mod execution;
pub mod feasibility;
pub mod interfaces;
pub mod kinematics;
pub mod mock_arm;
pub mod platform;
pub mod reachability;
pub mod trajectory;

pub use feasibility::{Infeasible, JointPath};
pub use kinematics::{ArmKinematics, IkError, IkParams, JointLimit, KinematicsError};
pub use platform::{Platform, PlatformConfig, PlatformError};

/// `urdf/<file>` of this repository.
pub fn urdf_path(file: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../urdf")
        .join(file)
}
