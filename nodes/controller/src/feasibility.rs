//! Can an action be executed on a platform? IK for every waypoint of its
//! tool path (each seeded from the previous solution, the first from the
//! platform's home), joint limits, and the scoop kept clear of the tray
//! walls. The planner tests candidates in score order until one passes,
//! as the paper does, so this must be fast (see `scoop reachability`).

use nalgebra::{Isometry3, Translation3, Vector3};
use scoop_core::toolpath::{scoop_tool_path, Phase};
use scoop_core::{Action, ScoopTrajectoryParams};

use crate::control::SafetyViolation;
use crate::kinematics::IkParams;
use crate::platform::{scoop_orientation, Platform};

/// Joint-space interpolation points checked between two path points.
const SEGMENT_CHECKS: usize = 2;
/// Largest tool-path step between two solved path points.
pub const MAX_STEP_M: f64 = 0.02;
pub const MAX_STEP_DEG: f64 = 10.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Infeasible {
    #[error("waypoint {waypoint} ({phase:?}): no IK solution: {reason}")]
    Unreachable {
        waypoint: usize,
        phase: Phase,
        reason: String,
    },
    #[error("waypoint {waypoint} ({phase:?}): arm or scoop would hit the tray ({what})")]
    TrayCollision {
        waypoint: usize,
        phase: Phase,
        what: crate::collision::Clearance,
    },
    #[error("waypoint {waypoint} ({phase:?}): {what}")]
    Unsafe {
        waypoint: usize,
        phase: Phase,
        what: SafetyViolation,
    },
}

impl Infeasible {
    /// The tool-path waypoint the check failed at.
    pub fn waypoint(&self) -> usize {
        match self {
            Infeasible::Unreachable { waypoint, .. }
            | Infeasible::TrayCollision { waypoint, .. }
            | Infeasible::Unsafe { waypoint, .. } => *waypoint,
        }
    }

    /// Short category for reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Infeasible::Unreachable { .. } => "unreachable",
            Infeasible::TrayCollision { .. } => "tray collision",
            Infeasible::Unsafe { .. } => "outside the workspace",
        }
    }
}

/// A feasible action's joint path: the tool path's poses and the
/// intermediate poses between them, with the phase each belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPath {
    pub waypoints: Vec<Vec<f64>>,
    pub phases: Vec<Phase>,
}

impl Platform {
    /// Tool pose (tray frame) -> scoop tip pose in the arm base frame.
    pub fn tip_target(
        &self,
        position: &Vector3<f64>,
        yaw: f64,
        scoop_angle_deg: f64,
    ) -> Isometry3<f64> {
        let tray_pose = Isometry3::from_parts(
            Translation3::from(*position),
            scoop_orientation(yaw, scoop_angle_deg),
        );
        self.pose_target(&tray_pose)
    }

    /// The verdict on one action with the surface at `surface_z` under it.
    /// Consecutive tool poses are joined by intermediate poses (at most
    /// `MAX_STEP_M` apart and `MAX_STEP_DEG` of scoop angle), each solved
    /// from the previous solution, so the joint path tracks the tool path.
    /// The first pose may be far from home and has several IK solutions
    /// (elbow up or down, wrist flipped), only some of which carry the
    /// whole path clear of the tray: each distinct one found from the
    /// platform's fixed seeds (home first) is followed in turn.
    pub fn check_action(
        &self,
        action: &Action,
        surface_z: f64,
        params: &ScoopTrajectoryParams,
        ik: &IkParams,
    ) -> Result<JointPath, Infeasible> {
        let targets = self.path_targets(action, surface_z, params);
        self.solve_targets(&targets, self.ik_seeds(), ik)
    }

    /// Joint path through `targets` (base frame, with their tool-path
    /// waypoint and phase): each distinct IK solution of the first target
    /// found from `seeds` is followed in turn until one carries the whole
    /// path within limits and clear of the tray.
    pub fn solve_targets<'a>(
        &self,
        targets: &[(Isometry3<f64>, usize, Phase)],
        seeds: impl Iterator<Item = &'a Vec<f64>>,
        ik: &IkParams,
    ) -> Result<JointPath, Infeasible> {
        let Some((first, _, phase0)) = targets.first() else {
            return Err(Infeasible::Unreachable {
                waypoint: 0,
                phase: Phase::Approach,
                reason: "empty path".into(),
            });
        };
        let phase0 = *phase0;
        if let Some(outside) = self.scoop_certainly_outside(targets, ik) {
            return Err(outside);
        }
        let mut starts: Vec<Vec<f64>> = Vec::new();
        let mut failure = None;
        for seed in seeds {
            let q0 = match self.arm.ik(first, seed, ik) {
                Ok(q) => q,
                Err(e) => {
                    failure.get_or_insert(Infeasible::Unreachable {
                        waypoint: 0,
                        phase: phase0,
                        reason: e.to_string(),
                    });
                    continue;
                }
            };
            if starts
                .iter()
                .any(|s| s.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-3))
            {
                continue;
            }
            starts.push(q0.clone());
            match self.follow(targets, q0, ik) {
                Ok(path) => return Ok(path),
                // Keep the attempt that got furthest along the path: its reason is the telling one.
                Err(e) => {
                    if failure
                        .as_ref()
                        .is_none_or(|f| f.waypoint() <= e.waypoint())
                    {
                        failure = Some(e);
                    }
                }
            }
        }
        Err(failure.unwrap_or(Infeasible::Unreachable {
            waypoint: 0,
            phase: phase0,
            reason: "no IK seed".into(),
        }))
    }

    /// The first target at which the scoop would be outside the workspace
    /// box whatever IK solution reaches it: the scoop's points follow from
    /// the tip pose (`scoop_in_tip`), and a solution lies within the IK
    /// tolerances of its target, so a point further out than they allow
    /// fails the guard on every path `follow` could find. Such a path
    /// (a deep scoop where the fill is thin, below the tray floor) is
    /// refused here in microseconds instead of after IK from every seed.
    fn scoop_certainly_outside(
        &self,
        targets: &[(Isometry3<f64>, usize, Phase)],
        ik: &IkParams,
    ) -> Option<Infeasible> {
        let in_tip = self.scoop_in_tip.as_ref()?;
        let lever = in_tip
            .iter()
            .map(|p| p.translation.vector.norm())
            .fold(0.0, f64::max);
        let slack = ik.position_tolerance + ik.orientation_tolerance * lever + 1e-9;
        let workspace = &self.config.safety.workspace;
        targets.iter().find_map(|(target, waypoint, phase)| {
            in_tip.iter().find_map(|link| {
                let p = nalgebra::Point3::from(
                    (self.tray_from_base * target * link).translation.vector,
                );
                let outside = (0..3)
                    .any(|i| p[i] < workspace.min[i] - slack || p[i] > workspace.max[i] + slack);
                outside.then(|| Infeasible::Unsafe {
                    waypoint: *waypoint,
                    phase: *phase,
                    what: SafetyViolation::Workspace {
                        x: p.x,
                        y: p.y,
                        z: p.z,
                    },
                })
            })
        })
    }

    /// The densified tool path as IK targets in the base frame, with the
    /// tool-path waypoint and phase each belongs to.
    pub fn path_targets(
        &self,
        action: &Action,
        surface_z: f64,
        params: &ScoopTrajectoryParams,
    ) -> Vec<(Isometry3<f64>, usize, Phase)> {
        let path = scoop_tool_path(action, surface_z, params);
        let mut out = Vec::with_capacity(4 * path.len());
        for (i, pose) in path.iter().enumerate() {
            if i == 0 {
                out.push((
                    self.tip_target(&pose.position, pose.yaw, pose.scoop_angle_deg),
                    i,
                    pose.phase,
                ));
                continue;
            }
            let prev = &path[i - 1];
            let d = (pose.position - prev.position).norm() / MAX_STEP_M;
            let a = (pose.scoop_angle_deg - prev.scoop_angle_deg).abs() / MAX_STEP_DEG;
            let steps = d.max(a).ceil().max(1.0) as usize;
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                let position = prev.position + (pose.position - prev.position) * t;
                let angle =
                    prev.scoop_angle_deg + (pose.scoop_angle_deg - prev.scoop_angle_deg) * t;
                out.push((self.tip_target(&position, pose.yaw, angle), i, pose.phase));
            }
        }
        out
    }

    /// Follows the targets from the first one's solution `q0`, each solved
    /// from the previous; every solution and the joint-space midpoints
    /// between them must clear the tray.
    fn follow(
        &self,
        targets: &[(Isometry3<f64>, usize, Phase)],
        q0: Vec<f64>,
        ik: &IkParams,
    ) -> Result<JointPath, Infeasible> {
        let mut out = JointPath {
            waypoints: Vec::with_capacity(targets.len()),
            phases: Vec::with_capacity(targets.len()),
        };
        for (n, (target, waypoint, phase)) in targets.iter().enumerate() {
            let (waypoint, phase) = (*waypoint, *phase);
            let q = match out.waypoints.last() {
                None => q0.clone(),
                Some(seed) => {
                    self.arm
                        .ik(target, seed, ik)
                        .map_err(|e| Infeasible::Unreachable {
                            waypoint,
                            phase,
                            reason: e.to_string(),
                        })?
                }
            };
            let from = if n == 0 {
                q.clone()
            } else {
                out.waypoints[n - 1].clone()
            };
            for c in 1..=SEGMENT_CHECKS {
                let s = c as f64 / SEGMENT_CHECKS as f64;
                let qi: Vec<f64> = from.iter().zip(&q).map(|(a, b)| a + (b - a) * s).collect();
                // The command guard's own configuration checks with the
                // planning padding, so the guard lets a feasible path
                // through even where the compliant track strays from it.
                self.plan_configuration(&qi).map_err(|v| match v {
                    SafetyViolation::Collision(what) => Infeasible::TrayCollision {
                        waypoint,
                        phase,
                        what,
                    },
                    other => Infeasible::Unsafe {
                        waypoint,
                        phase,
                        what: other,
                    },
                })?;
            }
            out.waypoints.push(q);
            out.phases.push(phase);
        }
        Ok(out)
    }
}
