//! The controller's messages (scoop_msgs, plain serde types: no DDS here):
//! goals in, joint states and wrenches in, joint commands, feedback and
//! results out, in ros2_control's conventions.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use scoop_msgs::action::{ExecuteScoopFeedback, ExecuteScoopResult};
use scoop_msgs::builtin_interfaces::Duration;
use scoop_msgs::geometry_msgs::{self, Point, Pose, Wrench};
use scoop_msgs::msg::ScoopTrajectory;
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::{Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout};
use scoop_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};

use crate::execution::{ExecutionResult, Progress};
use crate::platform::{CommandInterface, Platform};
use crate::trajectory::{TimedTrajectory, TrajectoryRequest};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InterfaceError {
    #[error("joint state lacks joint `{0}`")]
    MissingJoint(String),
    #[error("joint state: {names} names but {positions} positions")]
    Ragged { names: usize, positions: usize },
    #[error("wrench frame `{0}` is neither the tray frame, the arm's base nor a link of the arm")]
    UnknownFrame(String),
}

/// A planned trajectory as the goal of an ExecuteScoop action.
pub fn trajectory_msg(
    t: &TimedTrajectory,
    action: &scoop_msgs::msg::ScoopAction,
    header: Header,
) -> ScoopTrajectory {
    ScoopTrajectory {
        header,
        action: action.clone(),
        poses: t.poses.iter().map(pose_msg).collect(),
        time_from_start: t
            .times
            .iter()
            .map(|s| Duration::from_secs_f64(*s))
            .collect(),
        phase: t.phases.iter().map(|p| p.code()).collect(),
        linear_stiffness: t.linear_stiffness,
        torsional_stiffness: t.torsional_stiffness,
    }
}

/// A goal's trajectory as the validator takes it.
pub fn trajectory_request(t: &ScoopTrajectory) -> TrajectoryRequest {
    TrajectoryRequest {
        frame_id: t.header.frame_id.clone(),
        poses: t
            .poses
            .iter()
            .map(|p| {
                (
                    [p.position.x, p.position.y, p.position.z],
                    [
                        p.orientation.x,
                        p.orientation.y,
                        p.orientation.z,
                        p.orientation.w,
                    ],
                )
            })
            .collect(),
        time_from_start: t
            .time_from_start
            .iter()
            .map(Duration::as_secs_f64)
            .collect(),
        phase: t.phase.clone(),
        linear_stiffness: t.linear_stiffness,
        torsional_stiffness: t.torsional_stiffness,
    }
}

pub fn pose_msg(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.into_inner().coords; // (i, j, k, w)
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: geometry_msgs::Quaternion {
            x: q.x,
            y: q.y,
            z: q.z,
            w: q.w,
        },
    }
}

pub fn pose_from_msg(p: &Pose) -> Isometry3<f64> {
    let o = p.orientation;
    Isometry3::from_parts(
        Translation3::new(p.position.x, p.position.y, p.position.z),
        UnitQuaternion::from_quaternion(Quaternion::new(o.w, o.x, o.y, o.z)),
    )
}

/// Joint positions of a `JointState`, in the platform's joint order
/// (ros2_control's joint_state_broadcaster publishes in its own order).
pub fn joints_in_order(
    platform: &Platform,
    state: &JointState,
) -> Result<Vec<f64>, InterfaceError> {
    if state.name.len() != state.position.len() {
        return Err(InterfaceError::Ragged {
            names: state.name.len(),
            positions: state.position.len(),
        });
    }
    platform
        .arm
        .joint_names()
        .iter()
        .map(|j| {
            state
                .name
                .iter()
                .position(|n| n == j)
                .map(|i| state.position[i])
                .ok_or_else(|| InterfaceError::MissingJoint(j.clone()))
        })
        .collect()
}

/// A joint state of the platform's arm (what a driver publishes).
pub fn joint_state(platform: &Platform, q: &[f64], velocity: &[f64], header: Header) -> JointState {
    JointState {
        header,
        name: platform.arm.joint_names().to_vec(),
        position: q.to_vec(),
        velocity: velocity.to_vec(),
        effort: Vec::new(),
    }
}

/// Pose tray <- `frame_id` at joint state `q`. Frames: the tray, the URDF
/// root (arm base) or any link of the arm's chain (a wrist F/T sensor).
pub fn frame_pose(
    platform: &Platform,
    tray_frame: &str,
    frame_id: &str,
    q: &[f64],
) -> Result<Isometry3<f64>, InterfaceError> {
    if frame_id == tray_frame {
        return Ok(Isometry3::identity());
    }
    if frame_id == platform.arm.base_link() {
        return Ok(platform.tray_from_base);
    }
    let unknown = || InterfaceError::UnknownFrame(frame_id.into());
    let i = platform
        .arm
        .link_names()
        .iter()
        .position(|n| n == frame_id)
        .ok_or_else(unknown)?;
    let poses = platform.arm.link_poses(q).map_err(|_| unknown())?;
    Ok(platform.tray_from_base * poses[i])
}

/// The scoop tip's position at `q`, tray frame.
fn tip_position(platform: &Platform, q: &[f64]) -> Result<Vector3<f64>, InterfaceError> {
    let pose = platform
        .arm
        .fk(q)
        .map_err(|_| InterfaceError::UnknownFrame(platform.config.tip_link.clone()))?;
    Ok((platform.tray_from_base * pose).translation.vector)
}

fn vector(v: &geometry_msgs::Vector3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn vector_msg(v: &Vector3<f64>) -> geometry_msgs::Vector3 {
    geometry_msgs::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A measured wrench in `frame_id` (torque about that frame's origin, as
/// geometry_msgs/WrenchStamped has it) -> force and torque about the scoop
/// tip, both in the tray frame: what the admittance law takes. A wrist
/// sensor sees the tip force's moment about itself; that moment is moved
/// to the tip, so a push at the tip does not pitch the scoop.
pub fn wrench_in_tray(
    platform: &Platform,
    tray_frame: &str,
    frame_id: &str,
    wrench: &Wrench,
    q: &[f64],
) -> Result<(Vector3<f64>, Vector3<f64>), InterfaceError> {
    let frame = frame_pose(platform, tray_frame, frame_id, q)?;
    let force = frame.rotation * vector(&wrench.force);
    let torque_at_origin = frame.rotation * vector(&wrench.torque);
    let lever = frame.translation.vector - tip_position(platform, q)?;
    Ok((force, torque_at_origin + lever.cross(&force)))
}

/// The inverse of [`wrench_in_tray`]: a tray-frame force and torque about
/// the tip, expressed in `frame_id` about its origin.
pub fn wrench_from_tray(
    platform: &Platform,
    tray_frame: &str,
    frame_id: &str,
    force: &Vector3<f64>,
    torque: &Vector3<f64>,
    q: &[f64],
) -> Result<Wrench, InterfaceError> {
    let frame = frame_pose(platform, tray_frame, frame_id, q)?;
    let lever = tip_position(platform, q)? - frame.translation.vector;
    let torque_at_origin = torque + lever.cross(force);
    let r = frame.rotation.inverse();
    Ok(Wrench {
        force: vector_msg(&(r * force)),
        torque: vector_msg(&(r * torque_at_origin)),
    })
}

/// One streamed joint command, as the platform's controller takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum JointCommand {
    /// To a joint_trajectory_controller: a one-point trajectory reached
    /// one control period from now (how streaming servo nodes drive it).
    Trajectory(JointTrajectory),
    /// To a forward_position_controller: positions in its joint order.
    Forward(Float64MultiArray),
}

/// The command for the platform's `command_interface`.
pub fn joint_command(platform: &Platform, q: &[f64], header: Header) -> JointCommand {
    match platform.config.controller.command_interface {
        CommandInterface::JointTrajectory => {
            JointCommand::Trajectory(trajectory_command(platform, q, header))
        }
        CommandInterface::ForwardPosition => JointCommand::Forward(forward_command(q)),
    }
}

/// A one-point trajectory reached one control period from now.
pub fn trajectory_command(platform: &Platform, q: &[f64], header: Header) -> JointTrajectory {
    JointTrajectory {
        header,
        joint_names: platform.arm.joint_names().to_vec(),
        points: vec![JointTrajectoryPoint {
            positions: q.to_vec(),
            time_from_start: Duration::from_secs_f64(1.0 / platform.config.controller.rate_hz),
            ..Default::default()
        }],
    }
}

/// Positions in the platform's joint order, as a forward_position_controller takes them.
pub fn forward_command(q: &[f64]) -> Float64MultiArray {
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: "joints".into(),
                size: q.len() as u32,
                stride: q.len() as u32,
            }],
            data_offset: 0,
        },
        data: q.to_vec(),
    }
}

/// The positions a received command asks for, in the platform's joint order.
pub fn command_positions(
    platform: &Platform,
    command: &JointCommand,
) -> Result<Vec<f64>, InterfaceError> {
    match command {
        JointCommand::Forward(m) => {
            if m.data.len() != platform.arm.dof() {
                return Err(InterfaceError::Ragged {
                    names: platform.arm.dof(),
                    positions: m.data.len(),
                });
            }
            Ok(m.data.clone())
        }
        JointCommand::Trajectory(t) => {
            let point = t.points.last().ok_or(InterfaceError::Ragged {
                names: t.joint_names.len(),
                positions: 0,
            })?;
            let state = JointState {
                name: t.joint_names.clone(),
                position: point.positions.clone(),
                ..Default::default()
            };
            joints_in_order(platform, &state)
        }
    }
}

pub fn feedback_msg(p: &Progress) -> ExecuteScoopFeedback {
    ExecuteScoopFeedback {
        progress: p.fraction as f32,
        force: p.force,
        tip_pose: pose_msg(&p.tip),
    }
}

pub fn result_msg(r: &ExecutionResult) -> ExecuteScoopResult {
    ExecuteScoopResult {
        status: r.outcome.code(),
        reason: r.reason.clone(),
        max_force: r.max_force,
        achieved_depth: r.achieved_depth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn platform() -> Platform {
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), root).unwrap()
    }

    #[test]
    fn joint_states_are_reordered_by_name_and_gaps_named() {
        let p = platform();
        let mut names = p.arm.joint_names().to_vec();
        names.reverse();
        let state = JointState {
            name: names,
            position: vec![6.0, 5.0, 4.0, 3.0, 2.0, 1.0],
            ..Default::default()
        };
        assert_eq!(
            joints_in_order(&p, &state).unwrap(),
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
        let short = JointState {
            name: p.arm.joint_names()[..5].to_vec(),
            position: vec![0.0; 5],
            ..Default::default()
        };
        assert_eq!(
            joints_in_order(&p, &short),
            Err(InterfaceError::MissingJoint("wrist_3_joint".into()))
        );
        let ragged = JointState {
            name: p.arm.joint_names().to_vec(),
            position: vec![0.0; 5],
            ..Default::default()
        };
        assert!(matches!(
            joints_in_order(&p, &ragged),
            Err(InterfaceError::Ragged { .. })
        ));
    }

    #[test]
    fn wrenches_turn_into_the_tray_frame_about_the_tip_and_back() {
        let p = platform();
        let q = p.config.home.clone();
        let tip = (p.tray_from_base * p.arm.fk(&q).unwrap())
            .translation
            .vector;
        let w = Wrench {
            force: geometry_msgs::Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            torque: geometry_msgs::Vector3 {
                x: -1.0,
                y: 0.5,
                z: 0.0,
            },
        };
        let f_tray = Vector3::new(1.0, 2.0, 3.0);
        // In the tray frame the torque is about the tray's origin.
        let (f, t) = wrench_in_tray(&p, "tray", "tray", &w, &q).unwrap();
        assert_eq!(f, f_tray);
        assert!(
            (t - (Vector3::new(-1.0, 0.5, 0.0) + (-tip).cross(&f_tray))).norm() < 1e-12,
            "{t}"
        );
        // The base is turned 90 deg about z in the tray: base x is tray y.
        let (f, _) = wrench_in_tray(&p, "tray", "base_link", &w, &q).unwrap();
        assert!((f - Vector3::new(-2.0, 1.0, 3.0)).norm() < 1e-12, "{f}");
        // A pure push at the tip, seen by a wrist sensor: no torque about the tip.
        let push = Vector3::new(20.0, 5.0, -10.0);
        for frame in ["tool0", "flange", "scoop_tip"] {
            let at_sensor =
                wrench_from_tray(&p, "tray", frame, &push, &Vector3::zeros(), &q).unwrap();
            if frame != "scoop_tip" {
                assert!(
                    vector(&at_sensor.torque).norm() > 1.0,
                    "{frame}: the sensor sees the push's moment"
                );
            }
            let (f, t) = wrench_in_tray(&p, "tray", frame, &at_sensor, &q).unwrap();
            assert!(
                (f - push).norm() < 1e-12 && t.norm() < 1e-12,
                "{frame}: {f} {t}"
            );
            // And any wrench goes there and back unchanged.
            let (f, t) = wrench_in_tray(&p, "tray", frame, &w, &q).unwrap();
            let back = wrench_from_tray(&p, "tray", frame, &f, &t, &q).unwrap();
            assert!(
                (vector(&back.force) - vector(&w.force)).norm()
                    + (vector(&back.torque) - vector(&w.torque)).norm()
                    < 1e-12,
                "{back:?}"
            );
        }
        assert_eq!(
            wrench_in_tray(&p, "tray", "camera_link", &w, &q),
            Err(InterfaceError::UnknownFrame("camera_link".into()))
        );
    }

    #[test]
    fn commands_follow_the_platform_interface() {
        let mut p = platform();
        let q = vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        let JointCommand::Trajectory(t) = joint_command(&p, &q, Header::default()) else {
            panic!("UR5e streams trajectories")
        };
        assert_eq!(t.joint_names[0], "shoulder_pan_joint");
        assert_eq!(t.points.len(), 1);
        assert!((t.points[0].time_from_start.as_secs_f64() - 0.01).abs() < 1e-9);
        assert_eq!(
            command_positions(&p, &JointCommand::Trajectory(t)).unwrap(),
            q
        );
        p.config.controller.command_interface = CommandInterface::ForwardPosition;
        let c = joint_command(&p, &q, Header::default());
        assert!(matches!(&c, JointCommand::Forward(m) if m.data == q));
        assert_eq!(command_positions(&p, &c).unwrap(), q);
    }
}
