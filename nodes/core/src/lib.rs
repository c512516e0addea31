//! Domain types of the adaptive scooping suite, free of ROS and of any model
//! framework: what a scoop action is, the discrete action grid, the fixed
//! parameters of the scoop trajectory, impedance gains, observations and
//! scoop records, and configuration loading with errors that name the file,
//! the field and the bad value.

pub mod action;
pub mod config;
pub mod grid;
pub mod impedance;
pub mod observation;
pub mod params;
pub mod record;
pub mod toolpath;
pub mod trajectory;

pub use action::{Action, ImpedanceGains, Stiffness, StiffnessConfig};
pub use config::{ConfigError, ScoopConfig};
pub use grid::{ActionGrid, ActionGridConfig, AxisSpec, GridIndex};
pub use impedance::{AdmittanceParams, AdmittanceState};
pub use observation::{CameraIntrinsics, Observation, RgbdFrame};
pub use params::{ParamError, ParamFile};
pub use record::{ScoopRecord, ScoopStatus};
pub use toolpath::{scoop_tool_path, Phase, ToolPose};
pub use trajectory::ScoopTrajectoryParams;
