//! One control step of the scoop impedance controller, and the guard that
//! every joint command passes before it leaves the controller.
//!
//! Each step advances the shared admittance law (scoop_core::impedance,
//! the one the simulator uses) with the measured tool wrench, offsets the
//! reference tip pose by the resulting deviation (translation, and pitch
//! about the scoop's lateral axis), solves IK from the last command, and
//! rate-limits the joint step to the velocity limits. A command that would
//! still leave the joint limits or put the scoop outside the tray
//! workspace is never emitted: the step fails and the caller stops.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use scoop_core::impedance::ImpedanceError;
use scoop_core::{AdmittanceParams, AdmittanceState, ImpedanceGains};

use crate::collision::BodyPoints;
use crate::kinematics::IkParams;
use crate::platform::Platform;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyViolation {
    #[error("joint `{joint}` command {value:.4} rad outside [{lower:.4}, {upper:.4}]")]
    JointLimit {
        joint: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("joint `{joint}` would move at {speed:.3} rad/s, limit {limit:.3}")]
    Velocity {
        joint: String,
        speed: f64,
        limit: f64,
    },
    #[error("scoop point ({x:.3}, {y:.3}, {z:.3}) m leaves the tray workspace")]
    Workspace { x: f64, y: f64, z: f64 },
    #[error("{0}")]
    Collision(crate::collision::Clearance),
    #[error("command is not finite or has {got} joints (expected {expected})")]
    Malformed { got: usize, expected: usize },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error(transparent)]
    Unsafe(#[from] SafetyViolation),
    #[error(transparent)]
    Impedance(#[from] ImpedanceError),
    #[error("no IK solution for the compliant target: {0}")]
    Ik(String),
    #[error("wrench is not finite")]
    BadWrench,
}

/// m a command in recovery may stand deeper than the one before it: the
/// planner samples a recovery move finely enough that its slack never
/// dips this much between commands.
pub const RECOVERY_DIP: f64 = 2e-4;

impl Platform {
    /// Every check a joint command must pass, given the previous command
    /// and the control period.
    pub fn guard_command(
        &self,
        q: &[f64],
        previous: &[f64],
        dt: f64,
    ) -> Result<(), SafetyViolation> {
        let n = self.arm.dof();
        if previous.len() != n || previous.iter().any(|v| !v.is_finite()) {
            return Err(SafetyViolation::Malformed {
                got: previous.len(),
                expected: n,
            });
        }
        if let Err(v) = self.guard_configuration(q) {
            if !self.recovers(q, previous, &v) {
                return Err(v);
            }
        }
        for (((v, p), l), name) in q
            .iter()
            .zip(previous)
            .zip(self.arm.limits())
            .zip(self.arm.joint_names())
        {
            let speed = (v - p).abs() / dt;
            // A hair of slack for the rounding of the rate limiter itself.
            if speed > l.velocity * (1.0 + 1e-9) {
                return Err(SafetyViolation::Velocity {
                    joint: name.clone(),
                    speed,
                    limit: l.velocity,
                });
            }
        }
        Ok(())
    }

    /// A command that breaks the workspace or clearance rules is still
    /// taken while the arm is being moved back inside them: it stands at
    /// most `safety.recovery_tolerance` past them and no deeper than the
    /// previous command (to `RECOVERY_DIP`). Only an arm that already
    /// stood outside (pushed there by the soil while compliant) can be in
    /// recovery: from a command inside the rules, any step out is deeper.
    fn recovers(&self, q: &[f64], previous: &[f64], violation: &SafetyViolation) -> bool {
        if !matches!(
            violation,
            SafetyViolation::Workspace { .. } | SafetyViolation::Collision(_)
        ) {
            return false;
        }
        match (self.least_slack(q), self.least_slack(previous)) {
            (Ok(now), Ok(before)) => {
                before < 0.0
                    && now >= -self.config.safety.recovery_tolerance
                    && now >= before - RECOVERY_DIP
            }
            _ => false,
        }
    }

    /// The least slack of the arm and scoop at `q` (`guard_slack`), negative
    /// where a point breaks the workspace or clearance rules (m).
    pub fn least_slack(&self, q: &[f64]) -> Result<f64, SafetyViolation> {
        let body = self
            .body_points(q)
            .map_err(|_| SafetyViolation::Malformed {
                got: q.len(),
                expected: self.arm.dof(),
            })?;
        Ok(self
            .guard_slack(&body)
            .into_iter()
            .fold(f64::INFINITY, f64::min))
    }

    /// The checks on a configuration alone: joint limits, the scoop inside
    /// the workspace box, arm and scoop clear of the tray. Joint moves are
    /// checked with this before they start, so the guard does not stop
    /// them halfway.
    pub fn guard_configuration(&self, q: &[f64]) -> Result<(), SafetyViolation> {
        self.check_configuration(q, 0.0)
    }

    /// `guard_configuration` with the arm kept `collision.planning_padding`
    /// further from the tray: the check of a scoop's compliant path. The
    /// impedance controller lets the arm yield from its plan under the
    /// soil's force, and a plan that grazes the guard's limit would be
    /// stopped by the guard midway.
    pub fn plan_configuration(&self, q: &[f64]) -> Result<(), SafetyViolation> {
        self.check_configuration(q, self.config.collision.planning_padding)
    }

    /// Per point of `body` (the scoop's, then the arm's, as
    /// `clearance_slack`), how far it can move before the guard's
    /// workspace or clearance rules refuse the configuration (m).
    pub fn guard_slack(&self, body: &BodyPoints) -> Vec<f64> {
        let workspace = &self.config.safety.workspace;
        let mut slack = self.clearance_slack(body);
        for (s, p) in slack.iter_mut().zip(&body.scoop) {
            *s = s.min(workspace.slack(p));
        }
        slack
    }

    fn check_configuration(&self, q: &[f64], padding: f64) -> Result<(), SafetyViolation> {
        let n = self.arm.dof();
        if q.len() != n || q.iter().any(|v| !v.is_finite()) {
            return Err(SafetyViolation::Malformed {
                got: q.len(),
                expected: n,
            });
        }
        for ((v, l), name) in q.iter().zip(self.arm.limits()).zip(self.arm.joint_names()) {
            if *v < l.lower || *v > l.upper {
                return Err(SafetyViolation::JointLimit {
                    joint: name.clone(),
                    value: *v,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
        }
        let body = self
            .body_points(q)
            .map_err(|_| SafetyViolation::Malformed {
                got: q.len(),
                expected: n,
            })?;
        for p in &body.scoop {
            if !self.config.safety.workspace.contains(p) {
                return Err(SafetyViolation::Workspace {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                });
            }
        }
        self.check_clearance_padded(&body, padding)
            .map_err(SafetyViolation::Collision)
    }
}

/// The controller's state across steps of one scoop.
pub struct ImpedanceController {
    pub gains: ImpedanceGains,
    pub params: AdmittanceParams,
    pub dt: f64,
    pub state: AdmittanceState,
    pub last_command: Vec<f64>,
    ik: IkParams,
}

impl ImpedanceController {
    /// Starts at joint configuration `start`; refuses a period the law
    /// would be unstable at.
    pub fn new(
        gains: ImpedanceGains,
        params: AdmittanceParams,
        dt: f64,
        start: Vec<f64>,
    ) -> Result<Self, ControlError> {
        params.check_stable(&gains, dt)?;
        Ok(Self {
            gains,
            params,
            dt,
            state: AdmittanceState::default(),
            last_command: start,
            ik: IkParams {
                max_iterations: 50,
                ..IkParams::for_feasibility()
            },
        })
    }

    /// One step: reference tip pose (tray frame), measured force (N, tray
    /// frame) and pitch torque (N m) on the scoop -> the next joint command.
    pub fn step(
        &mut self,
        platform: &Platform,
        reference: &Isometry3<f64>,
        force: &Vector3<f64>,
        torque: f64,
    ) -> Result<Vec<f64>, ControlError> {
        if !force.iter().all(|v| v.is_finite()) || !torque.is_finite() {
            return Err(ControlError::BadWrench);
        }
        self.state
            .step(&self.gains, &self.params, force, torque, self.dt);
        // Pitch about the scoop's lateral axis (tool x, horizontal by construction).
        let lateral = reference.rotation * Vector3::x_axis();
        let pitch = UnitQuaternion::from_axis_angle(&lateral, self.state.pitch_offset);
        let mut target = *reference;
        target.translation.vector += self.state.offset;
        target.rotation = pitch * target.rotation;
        let in_base = platform.tray_from_base.inverse() * target;
        let q = match platform.arm.ik(&in_base, &self.last_command, &self.ik) {
            Ok(q) => q,
            // Not reached within this step's iterations: hold position (safe);
            // the episode's progress timeout catches a target that stays out of reach.
            Err(crate::kinematics::IkError::NotConverged { .. }) => self.last_command.clone(),
            Err(other) => return Err(ControlError::Ik(other.to_string())),
        };
        // Rate-limit every joint to its velocity limit.
        let limited: Vec<f64> = q
            .iter()
            .zip(&self.last_command)
            .zip(platform.arm.limits())
            .map(|((v, p), l)| {
                let max = l.velocity * self.dt;
                (p + (v - p).clamp(-max, max)).clamp(l.lower, l.upper)
            })
            .collect();
        platform.guard_command(&limited, &self.last_command, self.dt)?;
        self.last_command = limited.clone();
        Ok(limited)
    }
}

/// Why the controller stops a scoop on its own.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StopReason {
    #[error("no joint state received yet")]
    NoJointStates,
    #[error("joint states are stale: last one {age:.3} s ago (limit {limit:.3} s)")]
    StaleJointStates { age: f64, limit: f64 },
    #[error("tool force {force:.1} N exceeds the limit {limit:.1} N")]
    ForceLimit { force: f64, limit: f64 },
    #[error("tool wrench is not finite")]
    BadWrench,
}

/// Watchdog on joint-state freshness and a limit on the tool force,
/// checked before every control step (times in seconds on one clock,
/// e.g. /clock in simulation).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyMonitor {
    pub joint_state_timeout: f64,
    pub force_limit: f64,
    last_joint_state: Option<f64>,
}

impl SafetyMonitor {
    pub fn new(config: &crate::platform::SafetyConfig) -> Self {
        Self {
            joint_state_timeout: config.joint_state_timeout,
            force_limit: config.force_limit,
            last_joint_state: None,
        }
    }

    pub fn joint_state_received(&mut self, stamp: f64) {
        self.last_joint_state = Some(self.last_joint_state.map_or(stamp, |t| t.max(stamp)));
    }

    pub fn check(&self, now: f64, force: &Vector3<f64>) -> Result<(), StopReason> {
        let last = self.last_joint_state.ok_or(StopReason::NoJointStates)?;
        let age = now - last;
        if age > self.joint_state_timeout {
            return Err(StopReason::StaleJointStates {
                age,
                limit: self.joint_state_timeout,
            });
        }
        if !force.iter().all(|v| v.is_finite()) {
            return Err(StopReason::BadWrench);
        }
        if force.norm() > self.force_limit {
            return Err(StopReason::ForceLimit {
                force: force.norm(),
                limit: self.force_limit,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::platform::SafetyConfig;

    #[test]
    fn watchdog_and_force_limit_stop_with_a_reason() {
        let mut m = SafetyMonitor::new(&SafetyConfig {
            joint_state_timeout: 0.1,
            force_limit: 150.0,
            start_bounds_tolerance: 0.05,
            recovery_tolerance: 0.02,
            workspace: crate::platform::WorkspaceBox {
                min: [0.0; 3],
                max: [1.0; 3],
            },
        });
        let calm = Vector3::new(0.0, 10.0, -20.0);
        assert_eq!(m.check(0.0, &calm), Err(StopReason::NoJointStates));
        m.joint_state_received(1.0);
        assert_eq!(m.check(1.05, &calm), Ok(()));
        // An old stamp arriving late does not refresh the watchdog.
        m.joint_state_received(0.5);
        let err = m.check(1.2, &calm).unwrap_err();
        assert!(
            matches!(err, StopReason::StaleJointStates { .. })
                && err.to_string().contains("0.200 s ago"),
            "{err}"
        );
        m.joint_state_received(1.2);
        let err = m.check(1.2, &Vector3::new(100.0, 0.0, 120.0)).unwrap_err();
        assert!(
            err.to_string()
                .contains("156.2 N exceeds the limit 150.0 N"),
            "{err}"
        );
        assert_eq!(
            m.check(1.2, &Vector3::new(f64::NAN, 0.0, 0.0)),
            Err(StopReason::BadWrench)
        );
    }
}
