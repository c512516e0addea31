//! The scoop driven by where an arm actually is, one control period at a
//! time: what the simulator node runs behind its joint-state and wrench
//! topics. Nothing here knows a reference path or its phases; the phase
//! is read from the tool's motion, the same [`ScoopSession`] physics as
//! [`ScoopExecutor::execute`] answers with the contact wrench and changes
//! the terrain, and rigid contacts push back on the arm as a stiff
//! penalty spring (a position-controlled arm pressed against a floor or a
//! jammed obstacle: the joints stop there, the F/T sensor reads the spring).
//!
//! A scoop begins when the tip enters the soil (penetrate), drags while it
//! moves more along than down, closes while the scoop angle rises past
//! its angle at entry, lifts while it rises, and ends (spill, lift loss,
//! berm, relaxation: [`ScoopSession::finish`]) once the tip is back above
//! the surface it entered. A jam ends it at once, as in the executor, and
//! leaves a wall ahead of the blade until the tool leaves the soil: the
//! arm can still turn and lift, not push on.
//!
//! What the scoop holds stays in it until it is carried away to be
//! measured and emptied (the loop's dump, outside the simulation): a
//! blade that rides up out of the soil over a rock and back in keeps its
//! first take and goes on filling; only a scoop that was lifted
//! `dump_height` clear of the soil since enters empty.

use nalgebra::Vector3;
use rand::Rng;
use serde::Deserialize;

use scoop_core::toolpath::{drag_direction, Phase};
use scoop_core::{ImpedanceGains, ScoopStatus};

use crate::scoop::{ScoopExecutor, ScoopOutcome, ScoopSession, ToolSample};
use crate::terrain::Terrain;

/// How tool motion is read and how rigid contacts push back.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolContactParams {
    /// N/m: the penalty spring of rigid contacts (floor, plates, a jammed
    /// obstacle) on a position-controlled arm. Stiff against the
    /// impedance (250-750 N/m), so the tip stops within a few percent of
    /// the contact, yet soft enough for a 100 Hz admittance loop with a
    /// period of delay to stay stable.
    pub rigid_stiffness: f64,
    /// m above the entry surface at which the scoop counts as out of the soil.
    pub exit_height: f64,
    /// deg the scoop angle must rise past its entry angle to count as closing.
    pub close_threshold_deg: f64,
    /// m/s the tip must descend at to start a scoop where it is below the
    /// surface: a blade at rest or turning inside a heap (its own berm,
    /// just deposited) does not begin one.
    pub entry_speed: f64,
    /// m of clearance above the soil beneath it: a scoop lifted this high
    /// since its last scoop has been carried off to be measured and
    /// emptied, and enters the soil again empty; one that comes back in
    /// from lower (a blade riding out over a rock) still holds its take.
    /// Above the few centimetres an obstacle lifts a blade and the path's
    /// 8 cm approach, below the tens of centimetres of a transfer.
    pub dump_height: f64,
}

/// The tool as the arm holds it: tip (tray frame) and orientation in the
/// paper's terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolPose {
    pub tip: Vector3<f64>,
    /// rad, drag direction about tray z.
    pub yaw: f64,
    pub scoop_angle_deg: f64,
}

/// One step's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactStep {
    /// Where rigid contacts let the tip go (the given tip when free).
    pub tip: Vector3<f64>,
    /// N on the tool, tray frame.
    pub force: Vector3<f64>,
    /// N m about the scoop's pitch axis; positive opens the scoop.
    pub torque: f64,
    /// The phase the motion was read as (None: no scoop in progress).
    pub phase: Option<Phase>,
    /// A scoop that ended this step.
    pub ended: Option<ScoopOutcome>,
}

/// A blade stopped against an obstacle: the tip may not pass `point`
/// along `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Wall {
    point: Vector3<f64>,
    dir: Vector3<f64>,
}

struct Active {
    session: ScoopSession,
    phase: Phase,
    start_surface: f64,
    entry_angle: f64,
    yaw: f64,
    /// deg, the scoop angle at the last physics step (the session keeps its tip).
    prev_angle: f64,
    /// Largest scoop angle seen while closing.
    reached: f64,
    /// The soil's force and torque of the last physics step, held until
    /// the next (as the executor holds them over its control periods).
    soil_force: Vector3<f64>,
    torque: f64,
    /// Where the blade met an obstacle it rides over (tip when the ride
    /// began): the obstacle's face is climbed at `RIDE_SLOPE`.
    ride_start: Option<Vector3<f64>>,
}

/// Rise per metre of travel of the face the blade climbs when it rides
/// over an obstacle. The executor lifts its admittance offset onto the
/// obstacle in one step; an arm under position control is lifted by the
/// face as it advances, so a jump of the floor would read as a spike of
/// the contact spring instead.
const RIDE_SLOPE: f64 = 1.0;

/// The scoop in the terrain, driven by measured tool poses.
pub struct ToolContact {
    pub params: ToolContactParams,
    /// Stiffness the arm's controller yields with: what decides whether
    /// the blade rides over an obstacle or pushes it (the executor's model).
    pub gains: ImpedanceGains,
    /// deg, the closing angle the scoop is meant to reach: lift loss grows
    /// when closing falls short of it.
    pub planned_close_deg: f64,
    active: Option<Active>,
    wall: Option<(Wall, f64)>,
    /// The tip at the last step, scoop or not: a blade only starts a scoop
    /// moving into the soil, not rising through a heap.
    last_tip: Option<Vector3<f64>>,
    /// m^3 per material the scoop holds after its last scoop.
    held: Vec<f64>,
    /// m, the most the tip has cleared the surface beneath it since the
    /// last scoop ended: whether the scoop was carried away (emptied).
    clearance: Option<f64>,
}

impl ToolContact {
    pub fn new(
        params: ToolContactParams,
        gains: ImpedanceGains,
        planned_close_deg: f64,
        materials: usize,
    ) -> Self {
        Self {
            params,
            gains,
            planned_close_deg,
            active: None,
            wall: None,
            last_tip: None,
            held: vec![0.0; materials],
            clearance: None,
        }
    }

    /// m^3 per material in the scoop (what the last finished scoop kept).
    pub fn held(&self) -> &[f64] {
        &self.held
    }

    /// Empties the scoop (dumped outside the tray); returns what it held.
    pub fn empty(&mut self) -> Vec<f64> {
        let n = self.held.len();
        self.clearance = None;
        std::mem::replace(&mut self.held, vec![0.0; n])
    }

    /// Whether the scoop was lifted `dump_height` clear of the soil since
    /// its last scoop: carried off and emptied before it comes back.
    fn carried_away(&self) -> bool {
        self.clearance.is_none_or(|c| c > self.params.dump_height)
    }

    /// Whether a scoop is in progress.
    pub fn in_soil(&self) -> bool {
        self.active.is_some()
    }

    /// The tool is at `pose` after a control period of `dt` s; the terrain
    /// answers.
    pub fn step<R: Rng>(
        &mut self,
        ex: &ScoopExecutor,
        terrain: &mut Terrain,
        pose: &ToolPose,
        dt: f64,
        rng: &mut R,
    ) -> ContactStep {
        let p = self.params;
        let mut force = Vector3::zeros();
        let mut tip = pose.tip;
        // A jammed blade's wall stands until the tool is out of the soil.
        if let Some((wall, surface)) = self.wall {
            if tip.z > surface + p.exit_height {
                self.wall = None;
            } else {
                let past = (tip - wall.point).dot(&wall.dir);
                if past > 0.0 {
                    tip -= wall.dir * past;
                    force -= wall.dir * (p.rigid_stiffness * past);
                }
            }
        }
        let last_tip = self.last_tip.replace(pose.tip);
        if self.active.is_none() {
            // Out of the soil: how far the scoop has been carried clear.
            if let Some(c) = &mut self.clearance {
                *c = c.max(pose.tip.z - terrain.surface_at(pose.tip.x, pose.tip.y));
            }
            let surface = terrain.surface_at(tip.x, tip.y);
            let descending =
                last_tip.is_some_and(|l| l.z - pose.tip.z > p.entry_speed * dt.max(1e-6));
            if self.wall.is_some() || tip.z >= surface || !descending {
                let floor = terrain.rigid_floor_at(tip.x, tip.y);
                if tip.z < floor {
                    force.z += p.rigid_stiffness * (floor - tip.z);
                    tip.z = floor;
                }
                return ContactStep {
                    tip,
                    force,
                    torque: 0.0,
                    phase: None,
                    ended: None,
                };
            }
            let held: f64 = self.held.iter().sum();
            let mut session = ex.begin_at(surface, pose.scoop_angle_deg, &self.gains, rng);
            if held > 0.0 && !self.carried_away() {
                log::debug!(
                    "the blade comes back into the soil holding {:.1} cm^3 and keeps it",
                    held * 1e6
                );
                session.hold(&self.empty());
            } else if held > 0.0 {
                // The loop's dump after its measurement, done here: the
                // normal way back in for a scoop that held anything.
                log::debug!(
                    "the scoop enters the soil holding {:.1} cm^3 it was not emptied of: emptied first",
                    held * 1e6
                );
                self.empty();
            }
            // The blade sweeps from the session's previous tip: here, at entry.
            session.prev_tip = tip + session.repeat;
            self.active = Some(Active {
                phase: Phase::Penetrate,
                start_surface: surface,
                entry_angle: pose.scoop_angle_deg,
                yaw: pose.yaw,
                prev_angle: pose.scoop_angle_deg,
                reached: pose.scoop_angle_deg,
                soil_force: Vector3::zeros(),
                torque: 0.0,
                ride_start: None,
                session,
            });
        }
        let a = self.active.as_mut().expect("a scoop is in progress");
        // The arm's repeatability: the blade is off where the joints say.
        let free = tip + a.session.repeat;
        let mut phys_tip = free;
        let motion = phys_tip - a.session.prev_tip;
        let step_length = motion.norm();
        let along = motion.dot(&drag_direction(a.yaw));
        let rising = pose.scoop_angle_deg - a.prev_angle;
        let before = a.phase;
        a.phase = next_phase(
            a.phase,
            along,
            motion.z,
            pose.scoop_angle_deg - a.entry_angle,
            rising,
            p.close_threshold_deg,
        );
        if phys_tip.z > a.start_surface + p.exit_height {
            return self.finish(ex, terrain, tip, force, rng);
        }
        let mut floor = a.session.rigid_floor(terrain, phys_tip.x, phys_tip.y);
        if floor > terrain.rigid_floor_at(phys_tip.x, phys_tip.y) + 1e-9 {
            let start = *a.ride_start.get_or_insert(phys_tip);
            let climbed = (phys_tip - start).xy().norm() * RIDE_SLOPE;
            floor = floor.min(start.z + climbed);
        } else {
            a.ride_start = None;
        }
        if phys_tip.z < floor {
            force.z += p.rigid_stiffness * (floor - phys_tip.z);
            phys_tip.z = floor;
        }
        // The soil is resolved per substep of blade travel, as the
        // executor steps it: the surface is sampled at the tip, and a
        // finer step would find it already carved to the tip's height.
        let cutting = matches!(a.phase, Phase::Penetrate | Phase::Drag);
        if cutting && a.phase == before && step_length < ex.config.physics.substep {
            return ContactStep {
                tip: tip + (phys_tip - free),
                force: force + a.soil_force,
                torque: a.torque,
                phase: Some(a.phase),
                ended: None,
            };
        }
        a.session.advance(step_length);
        let rigid = force;
        let tool = ToolSample {
            phase: a.phase,
            tip: phys_tip,
            scoop_angle_deg: pose.scoop_angle_deg,
            yaw: a.yaw,
            motion: motion.try_normalize(1e-12).unwrap_or_default(),
            step_length,
        };
        let (force, torque) = a.session.contact(ex, terrain, &tool, force);
        (a.soil_force, a.torque) = (force - rigid, torque);
        if a.phase == Phase::Close {
            a.reached = a.reached.max(pose.scoop_angle_deg);
        }
        let jammed = a
            .session
            .record(ex, &tool, phys_tip, force, torque, floor, a.reached, None);
        a.prev_angle = pose.scoop_angle_deg;
        let phase = Some(a.phase);
        // Exactly the given tip where nothing rigid held it.
        let tip = tip + (phys_tip - free);
        if jammed {
            let dir = drag_direction(a.yaw);
            self.wall = Some((Wall { point: tip, dir }, a.start_surface));
            let mut step = self.finish(ex, terrain, tip, force, rng);
            step.torque = torque;
            step.phase = phase;
            return step;
        }
        ContactStep {
            tip,
            force,
            torque,
            phase,
            ended: None,
        }
    }

    fn finish<R: Rng>(
        &mut self,
        ex: &ScoopExecutor,
        terrain: &mut Terrain,
        tip: Vector3<f64>,
        force: Vector3<f64>,
        rng: &mut R,
    ) -> ContactStep {
        let a = self.active.take().expect("a scoop is in progress");
        let outcome = a.session.finish(
            ex,
            terrain,
            self.planned_close_deg,
            drag_direction(a.yaw),
            rng,
        );
        if outcome.status == ScoopStatus::Succeeded {
            self.held = outcome.contents.clone();
        }
        self.clearance = Some(0.0);
        ContactStep {
            tip,
            force,
            torque: 0.0,
            phase: None,
            ended: Some(outcome),
        }
    }
}

/// The phase a scoop is in after a step that moved the blade `along` (m,
/// along the drag direction) and `up` (m), with the scoop angle `opened`
/// deg past its entry angle and `rising` deg since the last step. Phases
/// only move forward, as the paper's path does.
fn next_phase(
    phase: Phase,
    along: f64,
    up: f64,
    opened: f64,
    rising: f64,
    close_threshold: f64,
) -> Phase {
    match phase {
        Phase::Penetrate | Phase::Drag if opened > close_threshold => Phase::Close,
        Phase::Penetrate if along > 0.0 && along > 2.0 * (-up).max(0.0) => Phase::Drag,
        Phase::Close if rising <= 1e-3 && up > 0.0 => Phase::Lift,
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_follow_the_motion_forward_only() {
        let t = 3.0;
        assert_eq!(
            next_phase(Phase::Penetrate, 0.001, -0.001, 0.0, 0.0, t),
            Phase::Penetrate,
            "descending along the 45 deg attack line"
        );
        assert_eq!(
            next_phase(Phase::Penetrate, 0.001, 0.0, 0.0, 0.0, t),
            Phase::Drag
        );
        assert_eq!(
            next_phase(Phase::Drag, 0.0, -0.001, 0.0, 0.0, t),
            Phase::Drag,
            "no way back to penetrating"
        );
        assert_eq!(next_phase(Phase::Drag, 0.0, 0.0, 4.0, 0.5, t), Phase::Close);
        assert_eq!(
            next_phase(Phase::Close, 0.0, 0.001, 50.0, 0.5, t),
            Phase::Close,
            "still turning"
        );
        assert_eq!(
            next_phase(Phase::Close, 0.0, 0.001, 55.0, 0.0, t),
            Phase::Lift
        );
        assert_eq!(
            next_phase(Phase::Lift, 0.001, -0.001, 0.0, -1.0, t),
            Phase::Lift
        );
    }
}
