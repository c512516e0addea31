//! Executing one scoop trajectory, as the controller node does for an
//! ExecuteScoop goal: plan (IK along the poses, a joint-space transfer from
//! where the arm stands, the move to the measurement pose), then one
//! [`ScoopExecution::step`] per control period with the measured joint
//! state and wrench, which returns the next joint command or the outcome.
//! No DDS here: the node moves messages, this decides.
//!
//! Stages: transfer (joint-space to the first pose) -> track (the poses in
//! time under impedance control) -> measure (joint-space to the platform's
//! measurement pose) -> settle (wait for the arm to arrive).

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use scoop_core::{AdmittanceParams, ImpedanceGains, Phase, ScoopStatus};

use crate::control::{
    ControlError, ImpedanceController, SafetyMonitor, SafetyViolation, RECOVERY_DIP,
};
use crate::kinematics::IkParams;
use crate::platform::{scoop_angles, scoop_orientation, Platform};
use crate::trajectory::{validate_trajectory, TimedTrajectory, TrajectoryRequest};

#[derive(Debug, Clone, PartialEq)]
pub struct ExecutionResult {
    pub outcome: ScoopStatus,
    pub reason: String,
    /// N, largest tool force measured.
    pub max_force: f64,
    /// m, deepest measured tip position below the surface the scoop started at.
    pub achieved_depth: f64,
}

impl ExecutionResult {
    /// An end before anything moved: no force seen, no depth reached.
    pub fn before_motion(outcome: ScoopStatus, reason: impl Into<String>) -> Self {
        Self {
            outcome,
            reason: reason.into(),
            max_force: 0.0,
            achieved_depth: 0.0,
        }
    }

    /// Whether the goal's end must command the arm to stay where it was
    /// last measured, as joint_trajectory_controller holds position on an
    /// abort: every end but a success, which leaves the arm at rest at the
    /// measurement pose. After a jam or a stop the last command may lie
    /// where the arm could not go (inside a rock that blocked the blade),
    /// and left standing it keeps the arm pressing toward it.
    pub fn holds_the_arm(&self) -> bool {
        self.outcome != ScoopStatus::Succeeded
    }
}

/// What the node reports while a scoop runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// 0..1 of the planned duration.
    pub fraction: f64,
    /// N, current tool force magnitude.
    pub force: f64,
    /// Measured scoop tip pose, tray frame.
    pub tip: Isometry3<f64>,
}

/// One control period's measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement<'a> {
    /// s since the execution started, on the controller's clock.
    pub now: f64,
    /// Joint positions in the platform's joint order.
    pub joints: &'a [f64],
    /// Tool force (N) and torque about the scoop tip (N m), tray frame
    /// (`interfaces::wrench_in_tray` makes them from a sensor's wrench).
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Send this joint command (platform joint order).
    Command(Vec<f64>),
    /// The scoop is over; send no more commands for it.
    Finished(ExecutionResult),
}

/// A joint-space move through a few configurations, each segment straight
/// with a smoothstep profile (at rest at every vertex), timed so no joint
/// exceeds its share of the velocity limit at the profile's peak.
#[derive(Debug, Clone, PartialEq)]
struct JointMove {
    vertices: Vec<Vec<f64>>,
    /// s per segment.
    durations: Vec<f64>,
}

impl JointMove {
    fn new(platform: &Platform, vertices: Vec<Vec<f64>>) -> Self {
        let durations = vertices
            .windows(2)
            .map(|w| SMOOTHSTEP_PEAK * platform.joint_move_time(&w[0], &w[1]))
            .collect();
        Self {
            vertices,
            durations,
        }
    }

    fn duration(&self) -> f64 {
        self.durations.iter().sum()
    }

    fn end(&self) -> &[f64] {
        self.vertices.last().expect("a move has vertices")
    }

    fn at(&self, mut t: f64) -> Vec<f64> {
        for (w, d) in self.vertices.windows(2).zip(&self.durations) {
            if t < *d {
                let s = (t / d).clamp(0.0, 1.0);
                let s = s * s * (3.0 - 2.0 * s);
                return w[0]
                    .iter()
                    .zip(&w[1])
                    .map(|(a, b)| a + (b - a) * s)
                    .collect();
            }
            t -= d;
        }
        self.end().to_vec()
    }
}

/// Height above the walls' top to which a move out of the tray lifts the
/// tip, so the wrist can turn without the scoop reaching into the tray (m).
const VIA_HEIGHT: f64 = 0.15;
/// m the lowest point of the scoop is lifted above the walls' top (and
/// their clearance) before it moves across the tray.
const LIFT_MARGIN: f64 = 0.02;
/// m the tip may stray from its straight line while lifted, lowered or
/// carried across above the tray.
const SEGMENT_TOLERANCE: f64 = 0.02;
/// Halvings of such a line before it counts as impossible.
const SEGMENT_SPLITS: u32 = 4;
/// rad between the checked samples of a recovery move (`check_recovery_move`).
const RECOVERY_STEP: f64 = 1e-4;
/// m at least that a recovery move takes the arm inside the guard's rules.
const RECOVERY_MARGIN: f64 = 0.005;
/// Turns about the vertical (deg), least first, that the scoop may make
/// while it is lifted out of the tray from where the arm stands, when its
/// orientation cannot be kept: a compliant arm held after a jam can stand
/// with its wrist at its limits (the WAM's wrist pitch and palm yaw on
/// OWLAT), where no straight lift keeps the scoop's orientation. A turn
/// about the vertical keeps the blade's attack, so the scoop holds what it
/// has, as an operator twists a stuck scoop free.
const RECOVERY_TURNS_DEG: [f64; 7] = [0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0];

/// Most control periods of execution time one step may advance.
const MAX_TICK_PERIODS: f64 = 2.0;
/// Peak over mean speed of the smoothstep profile.
const SMOOTHSTEP_PEAK: f64 = 1.5;
/// Joint-space samples per radian of the largest joint motion when a
/// transfer is checked for clearance.
const TRANSFER_CHECKS_PER_RAD: f64 = 10.0;
/// Halvings of a stretch between two samples of a joint move before a
/// move that grazes the guard's limits is refused (down to about
/// 0.1 / 2^12 rad, 25 um of travel per metre of reach).
const MOVE_HALVINGS: u32 = 12;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Transfer,
    Track,
    Measure,
    Settle,
}

pub struct ScoopExecution<'p> {
    platform: &'p Platform,
    poses: Vec<Isometry3<f64>>,
    times: Vec<f64>,
    phases: Vec<Phase>,
    transfer: JointMove,
    to_measure: JointMove,
    controller: ImpedanceController,
    monitor: SafetyMonitor,
    stage: Stage,
    /// Execution time (s): advances with the controller's clock but by at
    /// most `MAX_TICK_PERIODS` control periods per step, so a late tick
    /// slows the scoop down instead of making the arm jump.
    clock: f64,
    last_now: Option<f64>,
    stage_start: f64,
    /// Execution time already spent in the stages before this one, for progress.
    stages_before: f64,
    surface_z: f64,
    max_force: f64,
    achieved_depth: f64,
    last_command: Vec<f64>,
    total: f64,
    last_progress: Option<Progress>,
}

fn unreachable(reason: String) -> ExecutionResult {
    ExecutionResult::before_motion(ScoopStatus::Unreachable, reason)
}

/// What the scoop tracks: tip poses (tray frame) at their times, in their
/// phases, under the action's gains.
struct Reference {
    poses: Vec<Isometry3<f64>>,
    times: Vec<f64>,
    phases: Vec<Phase>,
    gains: ImpedanceGains,
}

fn check_start(platform: &Platform, start: &[f64]) -> Result<Vec<f64>, ExecutionResult> {
    platform.start_state(start).map_err(unreachable)
}

impl Platform {
    /// The configuration to plan from when the arm stands at `q`: `q`
    /// itself within the joint limits; a joint past a limit by at most
    /// `safety.start_bounds_tolerance` put on it (a compliant arm can
    /// yield a little past a limit under the soil's force before its
    /// protective stop holds it; MoveIt's start-state bounds fix does the
    /// same); anything else refused with the joint, value and limit.
    pub fn start_state(&self, q: &[f64]) -> Result<Vec<f64>, String> {
        let n = self.arm.dof();
        if q.len() != n || q.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "joint state {q:?} is not a valid {n}-joint configuration"
            ));
        }
        let tolerance = self.config.safety.start_bounds_tolerance;
        q.iter()
            .zip(self.arm.limits())
            .zip(self.arm.joint_names())
            .map(|((v, l), name)| {
                if *v < l.lower - tolerance || *v > l.upper + tolerance {
                    Err(format!(
                        "joint state {q:?}: {name} at {v:.4} rad is past its limits [{:.4}, {:.4}] by more than {tolerance} rad",
                        l.lower, l.upper
                    ))
                } else {
                    Ok(v.clamp(l.lower, l.upper))
                }
            })
            .collect()
    }
}

impl<'p> ScoopExecution<'p> {
    /// Plans the scoop of `poses` (tray frame, at `times` s from the start,
    /// each in its phase) from the arm's joint state `start`. An error is
    /// the outcome (unreachable) with its reason; nothing has moved.
    pub fn plan(
        platform: &'p Platform,
        poses: Vec<Isometry3<f64>>,
        times: Vec<f64>,
        phases: Vec<Phase>,
        gains: ImpedanceGains,
        start: &[f64],
    ) -> Result<Self, ExecutionResult> {
        let start = &check_start(platform, start)?;
        if poses.is_empty() || poses.len() != times.len() || poses.len() != phases.len() {
            return Err(unreachable("empty or inconsistent trajectory".into()));
        }
        let targets: Vec<(Isometry3<f64>, usize, Phase)> = poses
            .iter()
            .zip(&phases)
            .enumerate()
            .map(|(i, (p, ph))| (platform.pose_target(p), i, *ph))
            .collect();
        let start_vec = start.to_vec();
        let seeds = std::iter::once(&start_vec).chain(platform.ik_seeds());
        let path = platform
            .solve_targets(&targets, seeds, &IkParams::for_feasibility())
            .map_err(|e| unreachable(e.to_string()))?;
        let reference = Reference {
            poses,
            times,
            phases,
            gains,
        };
        Self::along(platform, reference, start, path.waypoints)
    }

    /// `plan` with the joints of the poses already solved (`waypoints`,
    /// one per pose, from IK seeded first by `start`).
    fn along(
        platform: &'p Platform,
        reference: Reference,
        start: &[f64],
        waypoints: Vec<Vec<f64>>,
    ) -> Result<Self, ExecutionResult> {
        let Reference {
            poses,
            times,
            phases,
            gains,
        } = reference;
        let transfer = platform
            .joint_route(start, &waypoints[0])
            .map_err(|e| unreachable(format!("transfer to the first pose: {e}")))?;
        let transfer = JointMove::new(platform, transfer);

        let last = waypoints.last().cloned().unwrap_or_else(|| start.to_vec());
        let to_measure = platform
            .route_to_measurement(&last)
            .map_err(|e| unreachable(e.into()))?;
        let to_measure = JointMove::new(platform, to_measure);

        let controller = ImpedanceController::new(
            gains,
            AdmittanceParams::default(),
            1.0 / platform.config.controller.rate_hz,
            waypoints[0].clone(),
        )
        .map_err(|e| unreachable(format!("impedance gains: {e}")))?;
        // The surface: where the approach ends and the blade enters the soil.
        let surface_z = phases
            .iter()
            .position(|p| *p != Phase::Approach)
            .and_then(|i| i.checked_sub(1))
            .map_or(poses[0].translation.z, |i| poses[i].translation.z);
        let track = times.last().copied().unwrap_or(0.0) - times[0];
        let total = transfer.duration() + to_measure.duration() + track;
        Ok(Self {
            platform,
            poses,
            times,
            phases,
            transfer,
            to_measure,
            controller,
            monitor: SafetyMonitor::new(&platform.config.safety),
            stage: Stage::Transfer,
            clock: 0.0,
            last_now: None,
            stage_start: 0.0,
            stages_before: 0.0,
            surface_z,
            max_force: 0.0,
            achieved_depth: 0.0,
            last_command: start.to_vec(),
            total: total.max(1e-6),
            last_progress: None,
        })
    }

    /// An ExecuteScoop goal's trajectory: a malformed one ends at once
    /// (aborted, with the validator's reason).
    pub fn from_request(
        platform: &'p Platform,
        request: &TrajectoryRequest,
        tray_frame: &str,
        start: &[f64],
    ) -> Result<Self, ExecutionResult> {
        let (poses, phases) = validate_trajectory(request, tray_frame).map_err(|e| {
            ExecutionResult::before_motion(
                ScoopStatus::Aborted,
                format!("malformed trajectory: {e}"),
            )
        })?;
        let gains = ImpedanceGains {
            linear: request.linear_stiffness,
            torsional: request.torsional_stiffness,
        };
        Self::plan(
            platform,
            poses,
            request.time_from_start.clone(),
            phases,
            gains,
            start,
        )
    }

    /// A trajectory planned in-process (`Platform::timed_trajectory`).
    pub fn from_timed(
        platform: &'p Platform,
        t: &TimedTrajectory,
        start: &[f64],
    ) -> Result<Self, ExecutionResult> {
        let gains = ImpedanceGains {
            linear: t.linear_stiffness,
            torsional: t.torsional_stiffness,
        };
        Self::plan(
            platform,
            t.poses.clone(),
            t.times.clone(),
            t.phases.clone(),
            gains,
            start,
        )
    }

    /// A trajectory planned in-process from the arm's joints `start`
    /// (`Platform::timed_trajectory_from`): its joints are taken as the
    /// path, not solved again, so a planner checking candidates pays for
    /// one IK per pose. The controller node, sent only the poses, solves
    /// them from the same seeds and arrives at the same joints.
    pub fn from_planned(
        platform: &'p Platform,
        t: &TimedTrajectory,
        start: &[f64],
    ) -> Result<Self, ExecutionResult> {
        let start = &check_start(platform, start)?;
        if t.joints.len() != t.poses.len() || t.poses.len() != t.times.len() || t.poses.is_empty() {
            return Err(unreachable("empty or inconsistent trajectory".into()));
        }
        let reference = Reference {
            poses: t.poses.clone(),
            times: t.times.clone(),
            phases: t.phases.clone(),
            gains: ImpedanceGains {
                linear: t.linear_stiffness,
                torsional: t.torsional_stiffness,
            },
        };
        Self::along(platform, reference, start, t.joints.clone())
    }

    /// Planned duration (s) of all commanded motion.
    pub fn planned_duration(&self) -> f64 {
        self.total
    }

    /// Tells the watchdog a joint state arrived at `now` (controller clock).
    pub fn joint_state_received(&mut self, now: f64) {
        self.monitor.joint_state_received(now);
    }

    pub fn progress(&self) -> Option<&Progress> {
        self.last_progress.as_ref()
    }

    /// The scoop's end now, for `reason`, with the force and depth seen so
    /// far: also what the node reports when it stops a scoop from outside
    /// (a cancel, shutdown, a bad wrench message).
    pub fn end(&self, outcome: ScoopStatus, reason: impl Into<String>) -> ExecutionResult {
        ExecutionResult {
            outcome,
            reason: reason.into(),
            max_force: self.max_force,
            achieved_depth: self.achieved_depth,
        }
    }

    fn finish(&self, outcome: ScoopStatus, reason: String) -> Step {
        Step::Finished(self.end(outcome, reason))
    }

    /// Reference pose and phase `t` s into the tracked poses.
    fn reference(&self, t: f64) -> (Isometry3<f64>, Phase, bool) {
        let t = t + self.times[0];
        let last = self.times.len() - 1;
        if t >= self.times[last] {
            return (self.poses[last], self.phases[last], true);
        }
        let i = self.times.partition_point(|x| *x <= t).max(1);
        let s = (t - self.times[i - 1]) / (self.times[i] - self.times[i - 1]);
        (
            self.poses[i - 1].lerp_slerp(&self.poses[i], s),
            self.phases[i],
            false,
        )
    }

    /// One control period.
    pub fn step(&mut self, m: &Measurement) -> Step {
        if m.joints.len() != self.platform.arm.dof() || m.joints.iter().any(|v| !v.is_finite()) {
            return self.finish(
                ScoopStatus::Aborted,
                format!(
                    "joint state has {} values, not {} finite ones",
                    m.joints.len(),
                    self.platform.arm.dof()
                ),
            );
        }
        let force = m.force.norm();
        if force.is_finite() {
            self.max_force = self.max_force.max(force);
        }
        let tip = match self.platform.arm.fk(m.joints) {
            Ok(pose) => self.platform.tray_from_base * pose,
            Err(e) => return self.finish(ScoopStatus::Aborted, format!("joint state: {e}")),
        };
        self.achieved_depth = self.achieved_depth.max(self.surface_z - tip.translation.z);
        if let Err(stop) = self.monitor.check(m.now, &m.force) {
            return self.finish(ScoopStatus::Aborted, stop.to_string());
        }
        let period = 1.0 / self.platform.config.controller.rate_hz;
        let tick = self.last_now.map_or(0.0, |last| {
            (m.now - last).clamp(0.0, MAX_TICK_PERIODS * period)
        });
        self.last_now = Some(m.now);
        self.clock += tick;
        let t = self.clock - self.stage_start;
        let stage_length = self.stage_length();
        self.last_progress = Some(Progress {
            fraction: ((self.stages_before + t.min(stage_length)) / self.total).clamp(0.0, 1.0),
            force,
            tip,
        });

        let stage = self.stage;
        let command = match stage {
            Stage::Transfer | Stage::Measure => {
                let (q, next) = match stage {
                    Stage::Transfer => (self.transfer.at(t), Stage::Track),
                    _ => (self.to_measure.at(t), Stage::Settle),
                };
                // Tracking starts from where the transfer left the arm.
                self.controller.last_command = q.clone();
                if t >= stage_length {
                    self.advance(next);
                }
                q
            }
            Stage::Track => {
                let (reference, phase, done) = self.reference(t);
                if phase.in_soil() {
                    // Trailing along the drag, as the simulator judges a
                    // stall: the yield the impedance is for (up, out of
                    // dense soil; soft far more than hard) is not a jam.
                    let (yaw, _) = scoop_angles(&reference.rotation);
                    let drag = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
                    let lag = (reference.translation.vector - tip.translation.vector).dot(&drag);
                    if lag > self.platform.config.controller.jam_lag {
                        return self.finish(
                            ScoopStatus::Jammed,
                            format!(
                                "tip {lag:.3} m behind its reference along the drag in {phase:?} (limit {:.3} m)",
                                self.platform.config.controller.jam_lag
                            ),
                        );
                    }
                }
                // The torque that pitches the scoop: about its lateral axis.
                let lateral = reference.rotation * Vector3::x();
                let q = match self.controller.step(
                    self.platform,
                    &reference,
                    &m.force,
                    m.torque.dot(&lateral),
                ) {
                    Ok(q) => q,
                    Err(ControlError::Unsafe(v)) => {
                        return self
                            .finish(ScoopStatus::Aborted, format!("refused unsafe command: {v}"))
                    }
                    Err(e) => return self.finish(ScoopStatus::Aborted, e.to_string()),
                };
                if done {
                    // Re-plan the measurement move from where the compliant track ended.
                    let mut vertices = std::mem::take(&mut self.to_measure.vertices);
                    vertices[0] = q.clone();
                    self.to_measure = JointMove::new(self.platform, vertices);
                    self.advance(Stage::Measure);
                }
                q
            }
            Stage::Settle => {
                let tolerance = self.platform.config.controller.settle_tolerance;
                let error = m
                    .joints
                    .iter()
                    .zip(&self.last_command)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if error <= tolerance {
                    return self.finish(ScoopStatus::Succeeded, "at the measurement pose".into());
                }
                if t > self.platform.config.controller.settle_timeout {
                    return self.finish(
                        ScoopStatus::Timeout,
                        format!("arm {error:.4} rad from the last command {t:.2} s after it (tolerance {tolerance} rad)"),
                    );
                }
                self.last_command.clone()
            }
        };
        // Joint-space moves go through the same guard as the tracked
        // commands (the stage's last command too, after it advanced).
        if stage != Stage::Track {
            if let Err(v) =
                self.platform
                    .guard_command(&command, &self.last_command, tick.max(period))
            {
                return self.finish(ScoopStatus::Aborted, format!("refused unsafe command: {v}"));
            }
        }
        self.last_command = command.clone();
        Step::Command(command)
    }

    fn stage_length(&self) -> f64 {
        match self.stage {
            Stage::Transfer => self.transfer.duration(),
            Stage::Track => self.times[self.times.len() - 1] - self.times[0],
            Stage::Measure => self.to_measure.duration(),
            Stage::Settle => 0.0,
        }
    }

    fn advance(&mut self, stage: Stage) {
        self.stages_before += self.stage_length();
        self.stage = stage;
        self.stage_start = self.clock;
    }
}

impl Platform {
    /// A collision-free joint-space route from `from` to the measurement
    /// pose (the scoop held before the depth camera), its IK solved from
    /// `from` first, then from the platform's seeds.
    pub fn route_to_measurement(&self, from: &[f64]) -> Result<Vec<Vec<f64>>, &'static str> {
        let m = &self.config.measurement_pose;
        let measure_pose = Isometry3::from_parts(
            Vector3::from(m.xyz).into(),
            scoop_orientation(m.yaw_deg.to_radians(), m.scoop_angle_deg),
        );
        let target = self.pose_target(&measure_pose);
        let from_vec = from.to_vec();
        let goals: Vec<Vec<f64>> = std::iter::once(&from_vec)
            .chain(self.ik_seeds())
            .filter_map(|s| self.arm.ik(&target, s, &IkParams::for_feasibility()).ok())
            .collect();
        // Every goal with the scoop's orientation kept before any turn.
        let (kept, turned) = RECOVERY_TURNS_DEG.split_at(1);
        [kept, turned]
            .into_iter()
            .find_map(|turns| {
                goals
                    .iter()
                    .find_map(|q| self.joint_route_turning(from, q, turns).ok())
            })
            .ok_or("no collision-free move to the measurement pose")
    }

    /// A collision-free joint-space route from `from` to `to` that keeps
    /// the scoop out of the tray's contents: straight if the whole move
    /// stays above them, else the tip lifted straight up from `from` to
    /// `VIA_HEIGHT` above the walls (or just clear of them), carried to
    /// above `to` (the wrist turning on the way) and lowered straight onto
    /// it, each line followed by IK where joint moves stray. Straight
    /// joint moves that only cleared the walls swung the scoop through the
    /// soil (a wrist turning near the surface): in the simulator a second
    /// scoop on the way to the measurement pose, whose contents were
    /// measured instead of the first's. No such route is a planning
    /// failure, as a motion planner's would be.
    ///
    /// An arm standing past the guard's workspace or clearance rules by at
    /// most `safety.recovery_tolerance` (the soil pushed the compliant
    /// scoop into a wall) is first moved back inside them
    /// (`Platform::recovery_move`).
    pub fn joint_route(&self, from: &[f64], to: &[f64]) -> Result<Vec<Vec<f64>>, String> {
        self.joint_route_turning(from, to, &RECOVERY_TURNS_DEG)
    }

    /// `joint_route` with the lift from `from` turned by the first of
    /// `turns_deg` that plans, the orientation kept (a turn of 0) at both
    /// lift heights before any turn.
    fn joint_route_turning(
        &self,
        from: &[f64],
        to: &[f64],
        turns_deg: &[f64],
    ) -> Result<Vec<Vec<f64>>, String> {
        let free = self.recovery_move(from)?;
        let start = free.as_deref().unwrap_or(from);
        let mut route = self
            .route_over_contents(start, to, turns_deg)
            .map_err(|why| format!("no route above the tray's contents: {why}"))?;
        if free.is_some() {
            route.insert(0, from.to_vec());
        }
        Ok(route)
    }

    /// Where to move an arm that stands past the guard's workspace or
    /// clearance rules first: None when it stands inside them; else the
    /// nearest configuration back inside, reached by a straight joint move
    /// that never takes the arm deeper (what the guard lets through in
    /// recovery). The tip moves straight by how far the arm stands out
    /// plus the planning padding, in the first of the horizontal
    /// directions and up that works (the one leaving the most room), the
    /// scoop's orientation kept or turned about the vertical
    /// (`RECOVERY_TURNS_DEG`).
    pub fn recovery_move(&self, q: &[f64]) -> Result<Option<Vec<f64>>, String> {
        let Err(violation) = self.guard_configuration(q) else {
            return Ok(None);
        };
        let held = self.least_slack(q).map_err(|e| e.to_string())?;
        let tolerance = self.config.safety.recovery_tolerance;
        let recoverable = matches!(
            violation,
            SafetyViolation::Workspace { .. } | SafetyViolation::Collision(_)
        ) && held >= -tolerance;
        if !recoverable {
            return Err(format!(
                "the arm stands outside the guard's rules ({violation}), {:.3} m deep, past the recovery tolerance {tolerance} m",
                -held.min(0.0)
            ));
        }
        let pose = self.tip_pose(q)?;
        let distance = -held + self.config.collision.planning_padding.max(RECOVERY_MARGIN);
        let directions: Vec<Vector3<f64>> = (0..8)
            .map(|k| {
                let a = f64::from(k) * std::f64::consts::FRAC_PI_4;
                Vector3::new(a.cos(), a.sin(), 0.0)
            })
            .chain([Vector3::z()])
            .collect();
        for turn in RECOVERY_TURNS_DEG {
            let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn.to_radians())
                * pose.rotation;
            let best = directions
                .iter()
                .filter_map(|d| {
                    let target = Isometry3::from_parts(
                        (pose.translation.vector + d * distance).into(),
                        rotation,
                    );
                    let free = self.ik_tray(&target, q).ok()?;
                    self.guard_configuration(&free).ok()?;
                    self.check_recovery_move(q, &free).ok()?;
                    Some((self.least_slack(&free).ok()?, free))
                })
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, free)) = best {
                return Ok(Some(free));
            }
        }
        Err(format!(
            "the arm stands {:.3} m outside the guard's rules ({violation}) and no straight move of the tip by {distance:.3} m brings it back inside",
            -held
        ))
    }

    /// A straight joint move from `from` (outside the guard's rules) to
    /// `to` (inside them) that the guard lets through: sampled at
    /// `RECOVERY_STEP` rad, each sample outside the rules stands no deeper
    /// than the one before (to a tenth of the guard's `RECOVERY_DIP`), and
    /// from the first inside them the move is checked as any other.
    fn check_recovery_move(&self, from: &[f64], to: &[f64]) -> Result<(), String> {
        let largest = from
            .iter()
            .zip(to)
            .map(|(a, b)| (b - a).abs())
            .fold(0.0, f64::max);
        let n = (largest / RECOVERY_STEP).ceil().max(1.0) as usize;
        let mut before = self.least_slack(from).map_err(|e| e.to_string())?;
        for i in 1..=n {
            let s = i as f64 / n as f64;
            let q: Vec<f64> = from.iter().zip(to).map(|(a, b)| a + (b - a) * s).collect();
            if self.guard_configuration(&q).is_ok() {
                return self.check_joint_move(&q, to);
            }
            let now = self.least_slack(&q).map_err(|e| e.to_string())?;
            if now < before - 0.1 * RECOVERY_DIP {
                return Err(format!(
                    "the recovery move goes deeper, {:.4} m past the rules at {:.0} % of it",
                    -now,
                    100.0 * s
                ));
            }
            before = now;
        }
        Err("the recovery move ends outside the guard's rules".into())
    }

    fn route_over_contents(
        &self,
        from: &[f64],
        to: &[f64],
        turns_deg: &[f64],
    ) -> Result<Vec<Vec<f64>>, String> {
        if self.check_joint_move(from, to).is_ok() && self.check_over_contents(from, to).is_ok() {
            return Ok(vec![from.to_vec(), to.to_vec()]);
        }
        // High first (room for the wrist to turn), else just clear; the
        // scoop's orientation kept at either before it is turned.
        let wall = self.config.tray.size[2];
        let mut why = String::new();
        let at_zero = turns_deg.iter().take_while(|t| **t == 0.0).count();
        let (kept, turned) = turns_deg.split_at(at_zero);
        for (turns, floor) in [
            (kept, wall + VIA_HEIGHT),
            (kept, wall),
            (turned, wall + VIA_HEIGHT),
            (turned, wall),
        ] {
            if turns.is_empty() {
                continue;
            }
            let attempt = || -> Result<Vec<Vec<f64>>, String> {
                let (up, top_from) = self.lift(from, floor, turns)?;
                let (down, top_to) = self.lift(to, floor, &[0.0])?;
                let a = up.last().map_or(from, |q| q.as_slice());
                let b = down.last().map_or(to, |q| q.as_slice());
                let mut route = vec![from.to_vec()];
                route.extend(up.iter().cloned());
                route.extend(self.across(a, b, &top_from, &top_to)?);
                route.extend(down.into_iter().rev().skip(1));
                route.push(to.to_vec());
                route.dedup();
                Ok(route)
            };
            match attempt() {
                Ok(route) => return Ok(route),
                // The orientation kept is the reason worth reporting.
                Err(e) if turns == kept || why.is_empty() => why = e,
                Err(_) => {}
            }
        }
        Err(why)
    }

    /// The configurations after `a` up to `b` (tips at `pa`, `pb`, both
    /// clear of the walls) that carry the scoop across above the tray's
    /// contents: along the line between them, or where the wrist cannot
    /// turn that way (a joint limit, the workspace), by way of the home
    /// configuration, parked high beside the arm.
    fn across(
        &self,
        a: &[f64],
        b: &[f64],
        pa: &Isometry3<f64>,
        pb: &Isometry3<f64>,
    ) -> Result<Vec<Vec<f64>>, String> {
        let mut path = Vec::new();
        let direct = match self.straight_segment(a, b, pa, pb, true, SEGMENT_SPLITS, &mut path) {
            Ok(()) => return Ok(path),
            Err(e) => e,
        };
        let home = &self.config.home;
        let ph = self.tip_pose(home)?;
        let mut path = Vec::new();
        self.straight_segment(a, home, pa, &ph, true, SEGMENT_SPLITS, &mut path)
            .and_then(|()| self.straight_segment(home, b, &ph, pb, true, SEGMENT_SPLITS, &mut path))
            .map(|()| path)
            .map_err(|_| direct)
    }

    /// The configurations after `q` that lift its tip straight up to
    /// `floor`, and higher if the scoop hangs lower than `LIFT_MARGIN` above
    /// the walls there; with the tip pose at the top. None when the tip is
    /// already that high. The orientation is kept, or where it cannot be,
    /// turned about the vertical by the first of `turns_deg` that plans.
    fn lift(
        &self,
        q: &[f64],
        floor: f64,
        turns_deg: &[f64],
    ) -> Result<(Vec<Vec<f64>>, Isometry3<f64>), String> {
        let pose = self.tip_pose(q)?;
        let lowest = self
            .body_points(q)
            .map_err(|e| e.to_string())?
            .scoop
            .iter()
            .map(|p| p.z)
            .fold(pose.translation.z, f64::min);
        let clear = self.config.tray.size[2] + self.config.tray.wall_clearance + LIFT_MARGIN;
        let height = floor.max(pose.translation.z + clear - lowest);
        if pose.translation.z >= height {
            return Ok((Vec::new(), pose));
        }
        let mut why = String::from("no turn to try");
        for (i, turn) in turns_deg.iter().enumerate() {
            let mut top = pose;
            top.translation.z = height;
            top.rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn.to_radians())
                * pose.rotation;
            let attempt = || -> Result<Vec<Vec<f64>>, String> {
                let top_q = self.ik_tray(&top, q)?;
                let mut path = Vec::new();
                self.straight_segment(q, &top_q, &pose, &top, false, SEGMENT_SPLITS, &mut path)?;
                Ok(path)
            };
            match attempt() {
                Ok(path) => return Ok((path, top)),
                // The least turn's reason is the one reported.
                Err(e) if i == 0 => why = e,
                Err(_) => {}
            }
        }
        Err(why)
    }

    /// Appends the configurations after `a` up to `b` (tips at `pa`, `pb`)
    /// to `path` such that straight joint moves between them pass the
    /// command guard and either keep the scoop above the tray's contents
    /// (`over_contents`) or keep the tip within `SEGMENT_TOLERANCE` of the
    /// line from `pa` to `pb`: a move that does not is split at an IK
    /// solution of the pose halfway (position and orientation), `splits`
    /// deep.
    #[allow(clippy::too_many_arguments)]
    fn straight_segment(
        &self,
        a: &[f64],
        b: &[f64],
        pa: &Isometry3<f64>,
        pb: &Isometry3<f64>,
        over_contents: bool,
        splits: u32,
        path: &mut Vec<Vec<f64>>,
    ) -> Result<(), String> {
        // Above the contents the line is only where to split: any path
        // that keeps the scoop above them will do.
        let line = (!over_contents).then_some((pa.translation.vector, pb.translation.vector));
        let problem = self.segment_problem(a, b, line);
        let Some(why) = problem else {
            path.push(b.to_vec());
            return Ok(());
        };
        if splits == 0 {
            return Err(why);
        }
        let mid = pa.lerp_slerp(pb, 0.5);
        let mid_q = self.ik_tray(&mid, a)?;
        self.straight_segment(a, &mid_q, pa, &mid, over_contents, splits - 1, path)?;
        self.straight_segment(&mid_q, b, &mid, pb, over_contents, splits - 1, path)
    }

    /// What is wrong with the straight joint move `a` -> `b`, if anything:
    /// the command guard's verdict, and either the tip's distance from
    /// `line` (from, to) or, without one, the scoop's clearance of the
    /// tray's contents.
    fn segment_problem(
        &self,
        a: &[f64],
        b: &[f64],
        line: Option<(Vector3<f64>, Vector3<f64>)>,
    ) -> Option<String> {
        if let Some((p0, p1)) = line {
            let d = p1 - p0;
            let off_line = |p: &Vector3<f64>| {
                let s = if d.norm_squared() > 0.0 {
                    ((p - p0).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (p0 + d * s)).norm()
            };
            for q in joint_samples(a, b) {
                match self.tip_pose(&q) {
                    Ok(tip) => {
                        let off = off_line(&tip.translation.vector);
                        if off > SEGMENT_TOLERANCE {
                            return Some(format!(
                                "the tip strays {off:.3} m from its straight line"
                            ));
                        }
                    }
                    Err(e) => return Some(e),
                }
            }
        }
        if let Err(e) = self.check_joint_move(a, b) {
            return Some(e);
        }
        if line.is_none() {
            return self.check_over_contents(a, b).err();
        }
        None
    }

    fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, String> {
        self.arm
            .fk(q)
            .map(|p| self.tray_from_base * p)
            .map_err(|e| e.to_string())
    }

    fn ik_tray(&self, pose: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, String> {
        self.arm
            .ik(&self.pose_target(pose), seed, &IkParams::for_feasibility())
            .map_err(|e| format!("tip at z = {:.3} m: {e}", pose.translation.z))
    }

    /// A straight joint-space move from `from` to `to` keeps every point
    /// of the scoop above the tray's walls (plus their clearance) while
    /// over the tray: the contents may reach the walls' top anywhere.
    pub fn check_over_contents(&self, from: &[f64], to: &[f64]) -> Result<(), String> {
        let [sx, sy, wall] = self.config.tray.size;
        let c = self.config.tray.wall_clearance;
        for q in joint_samples(from, to) {
            let body = self.body_points(&q).map_err(|e| e.to_string())?;
            let low = body.scoop.iter().find(|p| {
                (-c..=sx + c).contains(&p.x) && (-c..=sy + c).contains(&p.y) && p.z < wall + c
            });
            if let Some(p) = low {
                return Err(format!(
                    "the scoop passes over the tray at z = {:.3} m (x {:.3}, y {:.3}), below the walls' top {:.3} m",
                    p.z, p.x, p.y, wall + c
                ));
            }
        }
        Ok(())
    }

    /// A straight joint-space move from `from` to `to` passes the command
    /// guard's configuration checks (limits, workspace, clearance) all
    /// along it, not only at its samples: the guard checks every command
    /// the move is streamed as, wherever those fall. A point of the body
    /// whose slack (how far it can move before a rule fails, 1-Lipschitz)
    /// is `sa` and `sb` at two checked configurations, and which travels
    /// at most `d` between them (`Platform::joint_lever_arms`), keeps a
    /// slack of at least `(sa + sb - d) / 2` all the way, so the stretch
    /// is safe when `sa + sb >= d`; where that fails it is halved and the
    /// configuration halfway checked, as conservative advancement does in
    /// continuous collision checking. A move that grazes a limit so
    /// closely that `MOVE_HALVINGS` halvings do not settle it is refused.
    /// (The body is its points, as the guard checks it.)
    pub fn check_joint_move(&self, from: &[f64], to: &[f64]) -> Result<(), String> {
        let checked: Vec<CheckedConfiguration> = joint_samples(from, to)
            .map(|q| self.checked_configuration(q))
            .collect::<Result<_, _>>()?;
        let levers = self.joint_lever_arms(from).map_err(|e| e.to_string())?;
        checked
            .windows(2)
            .try_for_each(|w| self.check_between(&levers, &w[0], &w[1], MOVE_HALVINGS))
    }

    fn checked_configuration(&self, q: Vec<f64>) -> Result<CheckedConfiguration, String> {
        self.guard_configuration(&q).map_err(|e| e.to_string())?;
        let body = self.body_points(&q).map_err(|e| e.to_string())?;
        let slack = self.guard_slack(&body);
        let points = body.scoop.into_iter().chain(body.arm).collect();
        Ok(CheckedConfiguration { q, points, slack })
    }

    fn check_between(
        &self,
        levers: &[Vec<f64>],
        a: &CheckedConfiguration,
        b: &CheckedConfiguration,
        halvings: u32,
    ) -> Result<(), String> {
        debug_assert_eq!(a.points.len(), levers.len());
        let dq: Vec<f64> = a.q.iter().zip(&b.q).map(|(x, y)| (x - y).abs()).collect();
        let tight = a
            .points
            .iter()
            .zip(levers)
            .zip(a.slack.iter().zip(&b.slack))
            .find(|((_, lever), (sa, sb))| {
                let travel: f64 = lever.iter().zip(&dq).map(|(l, d)| l * d).sum();
                *sa + *sb < travel
            });
        // (The body has the same points at every configuration, in the
        // same order: its polylines' segments are rigid links.)
        let Some(((p, _), _)) = tight else {
            return Ok(());
        };
        if halvings == 0 {
            return Err(format!(
                "the move grazes the guard's limits near ({:.3}, {:.3}, {:.3}) m between configurations {:.1e} rad apart",
                p.x,
                p.y,
                p.z,
                dq.iter().copied().fold(0.0, f64::max)
            ));
        }
        let mid = a.q.iter().zip(&b.q).map(|(x, y)| 0.5 * (x + y)).collect();
        let mid = self.checked_configuration(mid)?;
        self.check_between(levers, a, &mid, halvings - 1)?;
        self.check_between(levers, &mid, b, halvings - 1)
    }
}

/// A configuration the guard passed, with its body's points (scoop, then
/// arm) and their slack.
struct CheckedConfiguration {
    q: Vec<f64>,
    points: Vec<Point3<f64>>,
    slack: Vec<f64>,
}

/// Configurations along the straight joint move `from` -> `to`, both ends
/// included, `TRANSFER_CHECKS_PER_RAD` per radian of its largest joint
/// motion.
fn joint_samples<'a>(from: &'a [f64], to: &'a [f64]) -> impl Iterator<Item = Vec<f64>> + 'a {
    let largest = from
        .iter()
        .zip(to)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    let n = (largest * TRANSFER_CHECKS_PER_RAD).ceil().max(1.0) as usize;
    (0..=n).map(move |k| {
        let s = k as f64 / n as f64;
        from.iter().zip(to).map(|(a, b)| a + (b - a) * s).collect()
    })
}
