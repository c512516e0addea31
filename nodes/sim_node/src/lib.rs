//! The simulator as the robot's world over DDS (docs/ARCHITECTURE.md): the
//! library behind `scoop_sim_node`. [`SimWorld`] holds a terrain of the
//! simulator and the overhead camera looking at it, renders frames with
//! sensor noise, steps the scoop in the terrain, and is reset to another
//! terrain on request; [`robot::SimRobot`] is the arm holding the scoop
//! ([`arm::SimArm`] tracking joint commands, `scoop_sim::tool_contact`
//! answering with the wrench); [`clock::SimClock`] is simulated time;
//! [`messages`] turns the state into what a RealSense driver, ros2_control
//! and tf2 publish. The binary only moves these onto topics and services;
//! [`in_process`] runs the controller library against the robot without
//! the wire (tests, [`bench`]).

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
