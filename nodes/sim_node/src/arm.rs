//! The simulated arm as ros2_control's position interfaces drive it: each
//! joint moves toward its last accepted command at no more than its
//! velocity limit; a rigid contact stops the tip where it is (the joints
//! are moved back along the tip's constraint). A command the hardware
//! would refuse (wrong joints, not finite, outside the limits, a jump from
//! the previous command too fast for its time) is refused with a reason
//! and the arm holds still.

use nalgebra::{DMatrix, Vector3};
use scoop_controller::interfaces::{self, JointCommand};
use scoop_controller::Platform;

/// Why a joint command was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRefused {
    #[error("{0}")]
    Interface(#[from] interfaces::InterfaceError),
    #[error("joint `{joint}` command {value} is not finite")]
    NotFinite { joint: String, value: f64 },
    #[error("joint `{joint}` command {value:.4} rad outside its limits [{lower:.4}, {upper:.4}]")]
    OutOfLimits {
        joint: String,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("joint `{joint}` would have to move at {speed:.2} rad/s to reach its command in {time:.3} s; limit {limit:.2} rad/s (x{factor} tolerated)")]
    TooFast {
        joint: String,
        speed: f64,
        time: f64,
        limit: f64,
        factor: f64,
    },
}

/// Joint positions, velocities and the held command of the simulated arm.
pub struct SimArm {
    q: Vec<f64>,
    velocity: Vec<f64>,
    /// The last accepted command, the arm's target.
    target: Vec<f64>,
    /// A command may step from the previous one at up to this many times
    /// the velocity limit over its time (the arm then moves at the limit);
    /// more is refused. Judged against the previous command, as a joint
    /// limiter judges the commanded motion, not against where the arm has
    /// got to: a lagging arm is not a reason to refuse.
    pub speed_tolerance: f64,
}

impl SimArm {
    pub fn new(start: Vec<f64>, speed_tolerance: f64) -> Self {
        Self {
            velocity: vec![0.0; start.len()],
            target: start.clone(),
            q: start,
            speed_tolerance,
        }
    }

    pub fn joints(&self) -> &[f64] {
        &self.q
    }

    pub fn velocities(&self) -> &[f64] {
        &self.velocity
    }

    /// Holds where it is (what a refused command and a reset leave).
    pub fn hold(&mut self) {
        self.target = self.q.clone();
    }

    /// Puts the arm at `q` at rest (a reset of the simulation).
    pub fn place(&mut self, q: Vec<f64>) {
        self.velocity = vec![0.0; q.len()];
        self.target = q.clone();
        self.q = q;
    }

    /// Takes a command arriving through the platform's interface; `period`
    /// (s) is the control period, the time a command without its own
    /// (forward position, or a trajectory point due now) has.
    pub fn command(
        &mut self,
        platform: &Platform,
        command: &JointCommand,
        period: f64,
    ) -> Result<(), CommandRefused> {
        let outcome = self.check(platform, command, period);
        match &outcome {
            Ok(q) => self.target = q.clone(),
            Err(_) => self.hold(),
        }
        outcome.map(|_| ())
    }

    fn check(
        &self,
        platform: &Platform,
        command: &JointCommand,
        period: f64,
    ) -> Result<Vec<f64>, CommandRefused> {
        let q = interfaces::command_positions(platform, command)?;
        let time = match command {
            JointCommand::Trajectory(t) => t
                .points
                .last()
                .map_or(0.0, |p| p.time_from_start.as_secs_f64()),
            JointCommand::Forward(_) => 0.0f64,
        }
        .max(period);
        let names = platform.arm.joint_names();
        for (((v, previous), l), joint) in q
            .iter()
            .zip(&self.target)
            .zip(platform.arm.limits())
            .zip(names)
        {
            if !v.is_finite() {
                return Err(CommandRefused::NotFinite {
                    joint: joint.clone(),
                    value: *v,
                });
            }
            if *v < l.lower || *v > l.upper {
                return Err(CommandRefused::OutOfLimits {
                    joint: joint.clone(),
                    value: *v,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            let speed = (v - previous).abs() / time;
            if speed > l.velocity * self.speed_tolerance {
                return Err(CommandRefused::TooFast {
                    joint: joint.clone(),
                    speed,
                    time,
                    limit: l.velocity,
                    factor: self.speed_tolerance,
                });
            }
        }
        Ok(q)
    }

    /// Advances `dt` s toward the held command at up to each joint's
    /// velocity limit.
    pub fn step(&mut self, platform: &Platform, dt: f64) {
        for (((q, t), v), l) in self
            .q
            .iter_mut()
            .zip(&self.target)
            .zip(self.velocity.iter_mut())
            .zip(platform.arm.limits())
        {
            let dq = (t - *q).clamp(-l.velocity * dt, l.velocity * dt);
            *q += dq;
            *v = if dt > 0.0 { dq / dt } else { 0.0 };
        }
    }

    /// A rigid contact held the tip `shift` (m, tray frame) away from where
    /// the joints took it: the joints give way by the damped least-squares
    /// step that moves the tip by `shift` (the translation rows of the
    /// Jacobian), as a stiff servo pressed against a surface ends up.
    pub fn yield_tip(&mut self, platform: &Platform, shift: &Vector3<f64>, dt: f64) {
        if shift.norm() < 1e-9 {
            return;
        }
        let Ok(j) = platform.arm.jacobian(&self.q) else {
            return;
        };
        let jv: DMatrix<f64> = j.rows(0, 3).into_owned();
        let in_base = platform.tray_from_base.rotation.inverse() * shift;
        let damping = 1e-4;
        let jjt = &jv * jv.transpose() + DMatrix::identity(3, 3) * damping;
        let Some(inv) = jjt.try_inverse() else {
            return;
        };
        let rhs = DMatrix::from_column_slice(3, 1, in_base.as_slice());
        let dq = jv.transpose() * inv * rhs;
        for ((q, v), d) in self
            .q
            .iter_mut()
            .zip(self.velocity.iter_mut())
            .zip(dq.iter())
        {
            *q += d;
            if dt > 0.0 {
                *v += d / dt;
            }
        }
    }
}
