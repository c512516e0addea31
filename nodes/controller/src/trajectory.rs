//! Timed scoop trajectories: the joint path of a feasible action, timed so
//! no joint exceeds a fraction of its velocity limit and the tip keeps to a
//! per-phase speed; and the validation every incoming trajectory passes
//! before the controller will track it.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use scoop_core::{Action, Phase, ScoopTrajectoryParams};

use crate::feasibility::Infeasible;
use crate::kinematics::IkParams;
use crate::platform::Platform;

/// Share of each joint's velocity limit a planned trajectory may use; the
/// rest is headroom for the impedance offsets.
pub const VELOCITY_SHARE: f64 = 0.5;
/// Tip speed (m/s) in soil (penetrate, drag, close, lift) and in free air.
pub const SOIL_SPEED: f64 = 0.03;
pub const AIR_SPEED: f64 = 0.15;

/// A reference the controller tracks: tip poses in the tray frame with
/// their times, joint positions from IK, phases and the action's stiffness.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedTrajectory {
    pub poses: Vec<Isometry3<f64>>,
    pub joints: Vec<Vec<f64>>,
    /// s from the start, strictly increasing, first 0.
    pub times: Vec<f64>,
    pub phases: Vec<Phase>,
    pub linear_stiffness: f64,
    pub torsional_stiffness: f64,
}

impl TimedTrajectory {
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }
}

impl Platform {
    /// The IK target (base frame) of a trajectory pose (tray frame): the
    /// one expression both the planner and the controller use.
    pub fn pose_target(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        self.tray_from_base.inverse() * pose
    }

    /// s a straight joint-space move from `a` to `b` takes with no joint
    /// above its `VELOCITY_SHARE` of the velocity limit.
    pub fn joint_move_time(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(self.arm.limits())
            .map(|((x, y), l)| (y - x).abs() / (l.velocity * VELOCITY_SHARE))
            .fold(0.0, f64::max)
    }

    /// Plans and times the scoop of `action` with the surface at `surface_z`.
    pub fn timed_trajectory(
        &self,
        action: &Action,
        surface_z: f64,
        params: &ScoopTrajectoryParams,
    ) -> Result<TimedTrajectory, Infeasible> {
        self.timed_trajectory_from(action, surface_z, params, None)
    }

    /// The same with the IK seeded first from the arm's joints `start`, as
    /// the controller solves the poses it is sent
    /// (`ScoopExecution::plan`): its joints are then the ones the arm
    /// will follow, so `ScoopExecution::from_planned` can check the
    /// scoop from them without solving again.
    pub fn timed_trajectory_from(
        &self,
        action: &Action,
        surface_z: f64,
        params: &ScoopTrajectoryParams,
        start: Option<&[f64]>,
    ) -> Result<TimedTrajectory, Infeasible> {
        // The poses are the targets (not where their IK solutions put the
        // tip), solved as the controller solves the poses it is sent, to
        // the bit (`Platform::pose_target`): from the same seeds it finds
        // the same joints. A pose off by the IK tolerance, or a target off
        // by a rounding, can land another solution, and the moves between
        // scoops that follow from it can differ in feasibility.
        let planned = self.path_targets(action, surface_z, params);
        let poses: Vec<Isometry3<f64>> = planned
            .iter()
            .map(|(target, _, _)| self.tray_from_base * target)
            .collect();
        let targets: Vec<(Isometry3<f64>, usize, Phase)> = planned
            .iter()
            .zip(&poses)
            .map(|((_, waypoint, phase), pose)| (self.pose_target(pose), *waypoint, *phase))
            .collect();
        // Seeded as the controller seeds it (`Platform::start_state`); a
        // start it refuses is its to refuse.
        let start = start.map(|q| self.start_state(q).unwrap_or_else(|_| q.to_vec()));
        let seeds = start.iter().chain(self.ik_seeds());
        let path = self.solve_targets(&targets, seeds, &IkParams::for_feasibility())?;
        let mut times = vec![0.0];
        for i in 1..path.waypoints.len() {
            let joint_time = self.joint_move_time(&path.waypoints[i - 1], &path.waypoints[i]);
            let speed = match path.phases[i] {
                Phase::Approach | Phase::Retreat | Phase::Measure => AIR_SPEED,
                _ => SOIL_SPEED,
            };
            let tip_time =
                (poses[i].translation.vector - poses[i - 1].translation.vector).norm() / speed;
            times.push(times[i - 1] + joint_time.max(tip_time).max(0.01));
        }
        Ok(TimedTrajectory {
            poses,
            joints: path.waypoints,
            times,
            phases: path.phases,
            linear_stiffness: action.gains.linear,
            torsional_stiffness: action.gains.torsional,
        })
    }
}

/// A trajectory as it arrives (scoop_msgs/ScoopTrajectory, unpacked).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryRequest {
    pub frame_id: String,
    /// Position (m) and quaternion (x, y, z, w) per pose.
    pub poses: Vec<([f64; 3], [f64; 4])>,
    pub time_from_start: Vec<f64>,
    pub phase: Vec<u8>,
    pub linear_stiffness: f64,
    pub torsional_stiffness: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("trajectory has no poses")]
    Empty,
    #[error("frame_id `{got}`: trajectories must be in `{expected}`")]
    WrongFrame { got: String, expected: String },
    #[error("{field} has {got} entries for {poses} poses")]
    Length {
        field: &'static str,
        got: usize,
        poses: usize,
    },
    #[error("pose {index}: {reason}")]
    BadPose { index: usize, reason: String },
    #[error("time_from_start[{index}] = {value}: {reason}")]
    BadTime {
        index: usize,
        value: f64,
        reason: &'static str,
    },
    #[error("phase[{index}] = {value}: not a PHASE_* code")]
    BadPhase { index: usize, value: u8 },
    #[error("{field} = {value}: must be finite and positive")]
    BadStiffness { field: &'static str, value: f64 },
}

/// Checks a request and returns its poses and phases, or the first problem.
pub fn validate_trajectory(
    t: &TrajectoryRequest,
    expected_frame: &str,
) -> Result<(Vec<Isometry3<f64>>, Vec<Phase>), TrajectoryError> {
    if t.poses.is_empty() {
        return Err(TrajectoryError::Empty);
    }
    if t.frame_id != expected_frame {
        return Err(TrajectoryError::WrongFrame {
            got: t.frame_id.clone(),
            expected: expected_frame.into(),
        });
    }
    let n = t.poses.len();
    for (field, got) in [
        ("time_from_start", t.time_from_start.len()),
        ("phase", t.phase.len()),
    ] {
        if got != n {
            return Err(TrajectoryError::Length {
                field,
                got,
                poses: n,
            });
        }
    }
    for (field, value) in [
        ("linear_stiffness", t.linear_stiffness),
        ("torsional_stiffness", t.torsional_stiffness),
    ] {
        if !value.is_finite() || value <= 0.0 {
            return Err(TrajectoryError::BadStiffness { field, value });
        }
    }
    let mut poses = Vec::with_capacity(n);
    for (index, (p, q)) in t.poses.iter().enumerate() {
        if p.iter().chain(q).any(|v| !v.is_finite()) {
            return Err(TrajectoryError::BadPose {
                index,
                reason: format!("not finite: {p:?} {q:?}"),
            });
        }
        let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
        if (quat.norm() - 1.0).abs() > 1e-3 {
            return Err(TrajectoryError::BadPose {
                index,
                reason: format!("quaternion norm {:.4}, expected 1", quat.norm()),
            });
        }
        poses.push(Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(quat),
        ));
    }
    for (index, &value) in t.time_from_start.iter().enumerate() {
        if !value.is_finite() || value < 0.0 {
            return Err(TrajectoryError::BadTime {
                index,
                value,
                reason: "must be finite and non-negative",
            });
        }
        if index > 0 && value <= t.time_from_start[index - 1] {
            return Err(TrajectoryError::BadTime {
                index,
                value,
                reason: "must be strictly increasing",
            });
        }
    }
    let all = [
        Phase::Approach,
        Phase::Penetrate,
        Phase::Drag,
        Phase::Close,
        Phase::Lift,
        Phase::Retreat,
        Phase::Measure,
    ];
    let mut phases = Vec::with_capacity(n);
    for (index, &value) in t.phase.iter().enumerate() {
        let phase = all
            .iter()
            .find(|p| p.code() == value)
            .ok_or(TrajectoryError::BadPhase { index, value })?;
        phases.push(*phase);
    }
    Ok((poses, phases))
}
