//! The simulated robot: the arm ([`SimArm`]) holding the scoop in the
//! terrain ([`ToolContact`]), stepped one control period at a time. What
//! the node publishes as /joint_states and the F/T wrench comes from here;
//! tests drive it in process with the controller library the same way.

use nalgebra::{Isometry3, Vector3};
use scoop_controller::platform::scoop_angles;
use scoop_controller::Platform;
use scoop_sim::scoop::ScoopOutcome;
use scoop_sim::tool_contact::{ToolContact, ToolPose};

use crate::arm::SimArm;
use crate::SimWorld;

/// The robot's state after a step, as its drivers report it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    pub joints: Vec<f64>,
    pub velocities: Vec<f64>,
    /// Scoop tip, tray frame.
    pub tip: Isometry3<f64>,
    /// N and N m on the tool at the tip, tray frame (what
    /// `interfaces::wrench_from_tray` turns into the sensor's reading).
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

pub struct SimRobot {
    pub arm: SimArm,
    pub contact: ToolContact,
}

impl SimRobot {
    pub fn new(arm: SimArm, contact: ToolContact) -> Self {
        Self { arm, contact }
    }

    /// The scoop tip where the joints put it.
    pub fn tip(&self, platform: &Platform) -> Isometry3<f64> {
        platform
            .arm
            .fk(self.arm.joints())
            .map(|p| platform.tray_from_base * p)
            .unwrap_or_else(|_| platform.tray_from_base)
    }

    /// Advances `dt` s: the arm moves, the terrain answers, rigid contacts
    /// hold the tip back. Returns the state and a scoop that ended.
    pub fn step(
        &mut self,
        platform: &Platform,
        world: &mut SimWorld,
        dt: f64,
    ) -> (RobotState, Option<ScoopOutcome>) {
        self.arm.step(platform, dt);
        let mut tip = self.tip(platform);
        let (yaw, scoop_angle_deg) = scoop_angles(&tip.rotation);
        let pose = ToolPose {
            tip: tip.translation.vector,
            yaw,
            scoop_angle_deg,
        };
        let answer = world.step_contact(&mut self.contact, &pose, dt);
        let shift = answer.tip - pose.tip;
        if shift.norm() > 1e-9 {
            self.arm.yield_tip(platform, &shift, dt);
            tip = self.tip(platform);
        }
        // The session's pitch torque opens the scoop: about the blade's
        // lateral axis reversed (the controller reads torque . lateral).
        let lateral = tip.rotation * Vector3::x();
        let state = RobotState {
            joints: self.arm.joints().to_vec(),
            velocities: self.arm.velocities().to_vec(),
            tip,
            force: answer.force,
            torque: -lateral * answer.torque,
        };
        (state, answer.ended)
    }
}

/// Whether the robot holds the scoop at the platform's measurement pose,
/// still: the tip within `position_tolerance` (m) and the scoop angle and
/// yaw within `angle_tolerance_deg`, every joint slower than `still_speed`.
pub fn at_measurement_pose(
    platform: &Platform,
    state: &RobotState,
    position_tolerance: f64,
    angle_tolerance_deg: f64,
    still_speed: f64,
) -> bool {
    let m = &platform.config.measurement_pose;
    let (yaw, angle) = scoop_angles(&state.tip.rotation);
    let yaw_error = (yaw.to_degrees() - m.yaw_deg + 180.0).rem_euclid(360.0) - 180.0;
    (state.tip.translation.vector - Vector3::from(m.xyz)).norm() <= position_tolerance
        && (angle - m.scoop_angle_deg).abs() <= angle_tolerance_deg
        && yaw_error.abs() <= angle_tolerance_deg
        && state.velocities.iter().all(|v| v.abs() < still_speed)
}
