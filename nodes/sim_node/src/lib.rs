//! The simulator as the robot's world over DDS (docs/ARCHITECTURE.md): the
//! library behind `scoop_sim_node`. [`SimWorld`] holds a terrain of the
//! simulator and the overhead camera looking at it, renders frames with
//! sensor noise, and is reset to another terrain on request; [`messages`]
//! turns its state into what a RealSense driver and tf2 publish. The
//! binary only moves these onto topics and services.
//!
//! Today the camera side runs over DDS; the arm (joint states, wrench, the
//! scoop's contents from stepwise physics) is still in-process only
//! (`scoop_sim::scoop::ScoopExecutor`).

pub mod arm;
pub mod bench;
pub mod clock;
pub mod in_process;
pub mod messages;
pub mod params;
pub mod robot;
pub mod world;

pub use params::SimNodeParams;
pub use world::{SimWorld, TerrainChoice, WorldError};
