//! The scoop's reference tool path for an action, in the tray frame.
//!
//! The paper's parameterised scoop (Fig. 3A): start at the terrain surface
//! at (x, y), penetrate along the attack direction to depth d, drag a
//! straight line of length l, close the scoop to the closing angle, lift by
//! h. The scoop stays in the vertical plane of its yaw with zero roll.
//!
//! Angles follow the paper: the attack angle (135 deg) is measured between
//! the drag direction reversed and the scoop's blade, so the blade points
//! 45 deg below the horizontal during penetration and drag; closing rotates
//! it to 190 deg, 10 deg past level, which holds the load. This one function
//! serves the simulator (in process) and the controller (as waypoints to
//! time and track), so both execute the same path.

use nalgebra::Vector3;

use crate::action::Action;
use crate::trajectory::ScoopTrajectoryParams;

/// Which part of the scoop a waypoint belongs to (codes equal
/// scoop_msgs/ScoopTrajectory PHASE_*).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Phase {
    Approach,
    Penetrate,
    Drag,
    Close,
    Lift,
    Retreat,
    Measure,
}

impl Phase {
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The phases in which the blade is meant to be in the soil, from its
    /// entry to its lift out: where the physics acts, the controller
    /// judges a jam and the arm yields to the soil.
    pub fn in_soil(self) -> bool {
        matches!(
            self,
            Phase::Penetrate | Phase::Drag | Phase::Close | Phase::Lift
        )
    }
}

/// One reference pose of the scoop tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolPose {
    /// m, scoop tip in the tray frame.
    pub position: Vector3<f64>,
    /// rad, drag direction about tray z.
    pub yaw: f64,
    /// deg, scoop angle in the paper's convention (attack 135, closed 190).
    pub scoop_angle_deg: f64,
    /// Phase of the segment that ends at this pose.
    pub phase: Phase,
}

/// Clearance above the start point for approach and retreat.
pub const APPROACH_HEIGHT: f64 = 0.08;

/// Horizontal unit vector of the drag direction.
pub fn drag_direction(yaw: f64) -> Vector3<f64> {
    Vector3::new(yaw.cos(), yaw.sin(), 0.0)
}

/// Where the middle of `action`'s drag lies on the tray (x, y, m): the
/// ground the blade sweeps, `drag_length_m` long from the start point.
pub fn drag_midpoint(action: &Action, drag_length_m: f64) -> (f64, f64) {
    let d = drag_direction(action.yaw) * (0.5 * drag_length_m);
    (action.x + d.x, action.y + d.y)
}

/// Whether two scoops sweep the same ground: their drags' midpoints lie
/// within one drag length of each other (so the blades' paths overlap).
pub fn sweep_the_same_ground(a: &Action, b: &Action, drag_length_m: f64) -> bool {
    let ((ax, ay), (bx, by)) = (
        drag_midpoint(a, drag_length_m),
        drag_midpoint(b, drag_length_m),
    );
    (ax - bx).hypot(ay - by) < drag_length_m
}

/// The reference tool path of `action`, starting at the measured surface
/// height `surface_z` under (x, y). Ends above the start point; the move to
/// the measurement pose is the controller's (`Phase::Measure`).
pub fn scoop_tool_path(
    action: &Action,
    surface_z: f64,
    params: &ScoopTrajectoryParams,
) -> Vec<ToolPose> {
    let dir = drag_direction(action.yaw);
    let start = Vector3::new(action.x, action.y, surface_z);
    // The blade descends at (180 - attack) below the horizontal.
    let descent = (180.0 - params.attack_angle_deg).to_radians();
    let forward = if descent.tan().abs() > 1e-9 {
        action.depth / descent.tan()
    } else {
        0.0
    };
    let bottom = start + dir * forward - Vector3::z() * action.depth;
    let drag_end = bottom + dir * params.drag_length;
    let lifted = drag_end + Vector3::z() * params.lift_height;
    let above_end = Vector3::new(drag_end.x, drag_end.y, surface_z + APPROACH_HEIGHT);
    let pose = |position, angle, phase| ToolPose {
        position,
        yaw: action.yaw,
        scoop_angle_deg: angle,
        phase,
    };
    let attack = params.attack_angle_deg;
    vec![
        pose(
            start + Vector3::z() * APPROACH_HEIGHT,
            attack,
            Phase::Approach,
        ),
        pose(start, attack, Phase::Approach),
        pose(bottom, attack, Phase::Penetrate),
        pose(drag_end, attack, Phase::Drag),
        pose(drag_end, params.close_angle_deg, Phase::Close),
        pose(lifted, params.close_angle_deg, Phase::Lift),
        pose(above_end, params.close_angle_deg, Phase::Retreat),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::{ImpedanceGains, Stiffness};

    fn action(yaw: f64, depth: f64) -> Action {
        Action {
            x: 0.4,
            y: 0.3,
            yaw,
            depth,
            stiffness: Stiffness::Soft,
            gains: ImpedanceGains {
                linear: 250.0,
                torsional: 6.0,
            },
            grid_index: None,
        }
    }

    #[test]
    fn path_follows_the_papers_parameters() {
        let params = ScoopTrajectoryParams::paper_defaults();
        let path = scoop_tool_path(&action(std::f64::consts::FRAC_PI_2, 0.05), 0.1, &params);
        let phases: Vec<Phase> = path.iter().map(|p| p.phase).collect();
        assert_eq!(
            phases[2..6],
            [Phase::Penetrate, Phase::Drag, Phase::Close, Phase::Lift]
        );
        let (start, bottom, drag_end, lifted) = (
            path[1].position,
            path[2].position,
            path[3].position,
            path[5].position,
        );
        assert!((start - Vector3::new(0.4, 0.3, 0.1)).norm() < 1e-12);
        // 45 deg descent: as far forward as down, along +y for yaw 90 deg.
        assert!((bottom - Vector3::new(0.4, 0.35, 0.05)).norm() < 1e-12);
        assert!(((drag_end - bottom).norm() - 0.06).abs() < 1e-12);
        assert!((drag_end.z - 0.05).abs() < 1e-12);
        assert!((lifted.z - drag_end.z - 0.02).abs() < 1e-12);
        assert_eq!(path[4].scoop_angle_deg, 190.0);
        assert_eq!(path[3].scoop_angle_deg, 135.0);
    }
}
