//! Can an action be executed on a platform? IK for every waypoint of its
//! tool path (each seeded from the previous solution, the first from the
//! platform's home), joint limits, and the scoop kept clear of the tray
//! walls. The planner tests candidates in score order until one passes,
//! as the paper does, so this must be fast (see `scoop reachability`).

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use scoop_core::toolpath::{scoop_tool_path, Phase};
use scoop_core::{Action, ScoopTrajectoryParams};

use crate::kinematics::IkParams;
use crate::platform::{scoop_orientation, Platform};

/// Distance from the flange to the scoop tip along the tool z axis (m);
/// the segment between them is what the wall check keeps inside the tray.
pub const SCOOP_LENGTH: f64 = 0.20;
/// Joint-space interpolation points checked between two path points.
const SEGMENT_CHECKS: usize = 2;
/// Largest tool-path step between two solved path points.
pub const MAX_STEP_M: f64 = 0.02;
pub const MAX_STEP_DEG: f64 = 10.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Infeasible {
    #[error("waypoint {waypoint} ({phase:?}): no IK solution: {reason}")]
    Unreachable { waypoint: usize, phase: Phase, reason: String },
    #[error("waypoint {waypoint} ({phase:?}): the scoop would hit the tray wall ({what})")]
    TrayCollision { waypoint: usize, phase: Phase, what: String },
}

impl Infeasible {
    /// Short category for reports.
    pub fn kind(&self) -> &'static str {
        match self {
            Infeasible::Unreachable { .. } => "unreachable",
            Infeasible::TrayCollision { .. } => "tray wall",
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
    pub fn tip_target(&self, position: &Vector3<f64>, yaw: f64, scoop_angle_deg: f64) -> Isometry3<f64> {
        let tray_pose = Isometry3::from_parts(Translation3::from(*position), scoop_orientation(yaw, scoop_angle_deg));
        self.tray_from_base.inverse() * tray_pose
    }

    /// Where a point of the scoop segment is, in the tray frame, at `q`.
    pub(crate) fn scoop_segment(&self, q: &[f64]) -> Option<[Point3<f64>; 3]> {
        let tip = self.tray_from_base * self.arm.fk(q).ok()?;
        let p = |s: f64| tip * Point3::new(0.0, 0.0, -s);
        Some([p(0.0), p(SCOOP_LENGTH / 2.0), p(SCOOP_LENGTH)])
    }

    /// Inside the tray (with clearance), or above its walls.
    fn clear_of_walls(&self, points: &[Point3<f64>]) -> Result<(), String> {
        let [sx, sy, wall] = self.config.tray.size;
        let c = self.config.tray.wall_clearance;
        for p in points {
            let inside = p.x > c && p.x < sx - c && p.y > c && p.y < sy - c;
            if p.z < wall + c && !inside {
                return Err(format!("point ({:.3}, {:.3}, {:.3}) m below the wall top outside the tray interior", p.x, p.y, p.z));
            }
            if p.z < 0.0 {
                return Err(format!("point ({:.3}, {:.3}, {:.3}) m below the tray floor", p.x, p.y, p.z));
            }
        }
        Ok(())
    }

    /// The verdict on one action with the surface at `surface_z` under it.
    /// Consecutive tool poses are joined by intermediate poses (at most
    /// `MAX_STEP_M` apart and `MAX_STEP_DEG` of scoop angle), each solved
    /// from the previous solution, so the joint path tracks the tool path.
    pub fn check_action(&self, action: &Action, surface_z: f64, params: &ScoopTrajectoryParams, ik: &IkParams) -> Result<JointPath, Infeasible> {
        let path = scoop_tool_path(action, surface_z, params);
        let mut out = JointPath { waypoints: Vec::with_capacity(4 * path.len()), phases: Vec::with_capacity(4 * path.len()) };
        for (i, pose) in path.iter().enumerate() {
            let steps = match i {
                0 => 1,
                _ => {
                    let prev = &path[i - 1];
                    let d = (pose.position - prev.position).norm() / MAX_STEP_M;
                    let a = (pose.scoop_angle_deg - prev.scoop_angle_deg).abs() / MAX_STEP_DEG;
                    d.max(a).ceil().max(1.0) as usize
                }
            };
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                let (position, angle) = match i {
                    0 => (pose.position, pose.scoop_angle_deg),
                    _ => {
                        let prev = &path[i - 1];
                        (prev.position + (pose.position - prev.position) * t, prev.scoop_angle_deg + (pose.scoop_angle_deg - prev.scoop_angle_deg) * t)
                    }
                };
                let target = self.tip_target(&position, pose.yaw, angle);
                let solved = match out.waypoints.last() {
                    Some(seed) => self.arm.ik(&target, seed, ik).map_err(|e| e.to_string()),
                    // The first pose may be far from home: multi-start over the
                    // platform's fixed seed set, home first.
                    None => {
                        let mut last = String::new();
                        let mut found = None;
                        for s in std::iter::once(&self.config.home).chain(self.extra_seeds.iter()) {
                            match self.arm.ik(&target, s, ik) {
                                Ok(q) => {
                                    found = Some(q);
                                    break;
                                }
                                Err(e) => last = e.to_string(),
                            }
                        }
                        found.ok_or(last)
                    }
                };
                let q = solved.map_err(|reason| Infeasible::Unreachable { waypoint: i, phase: pose.phase, reason })?;
                let from = out.waypoints.last().cloned().unwrap_or_else(|| q.clone());
                for c in 1..=SEGMENT_CHECKS {
                    let s = c as f64 / SEGMENT_CHECKS as f64;
                    let qi: Vec<f64> = from.iter().zip(&q).map(|(a, b)| a + (b - a) * s).collect();
                    let points = self
                        .scoop_segment(&qi)
                        .ok_or_else(|| Infeasible::Unreachable { waypoint: i, phase: pose.phase, reason: "FK failed".into() })?;
                    self.clear_of_walls(&points).map_err(|what| Infeasible::TrayCollision { waypoint: i, phase: pose.phase, what })?;
                }
                out.waypoints.push(q);
                out.phases.push(pose.phase);
            }
        }
        Ok(out)
    }
}
