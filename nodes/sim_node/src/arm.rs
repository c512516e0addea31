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
    /// limiter judges the commanded motion (a lagging arm is not a reason
    /// to refuse), or against where the arm is if that is nearer: a command
    /// to stay where a blocked arm stands asks for no motion, however far
    /// its previous command lay inside what blocked it.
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

    /// The last accepted command: where the arm is moving to.
    pub fn target(&self) -> &[f64] {
        &self.target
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
        for ((((v, previous), now), l), joint) in q
            .iter()
            .zip(&self.target)
            .zip(&self.q)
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
            let speed = (v - previous).abs().min((v - now).abs()) / time;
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

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_msgs::builtin_interfaces::Duration;
    use scoop_msgs::std_msgs::Float64MultiArray;
    use scoop_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
    use std::path::Path;

    fn ur5e() -> Platform {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), &root).unwrap()
    }

    fn trajectory(names: &[String], q: &[f64], seconds: f64) -> JointCommand {
        JointCommand::Trajectory(JointTrajectory {
            joint_names: names.to_vec(),
            points: vec![JointTrajectoryPoint {
                positions: q.to_vec(),
                time_from_start: Duration::from_secs_f64(seconds),
                ..Default::default()
            }],
            ..Default::default()
        })
    }

    #[test]
    fn tracks_at_the_velocity_limit_and_refuses_what_a_driver_would() {
        let p = ur5e();
        let names = p.arm.joint_names().to_vec();
        let home = p.config.home.clone();
        let limit = p.arm.limits()[0].velocity;
        let mut arm = SimArm::new(home.clone(), 2.0);
        // 0.5 rad over 0.25 s asks for 2 rad/s: taken; the arm moves at
        // most at its 3.14 rad/s limit whatever a command asks.
        let mut target = home.clone();
        target[0] += 0.5;
        arm.command(&p, &trajectory(&names, &target, 0.25), 0.01)
            .unwrap();
        arm.step(&p, 0.1);
        assert!((arm.joints()[0] - home[0] - limit * 0.1).abs() < 1e-12);
        assert!((arm.velocities()[0] - limit).abs() < 1e-9);
        arm.step(&p, 0.1);
        assert_eq!(arm.joints()[0], target[0], "arrived");
        arm.step(&p, 0.1);
        assert_eq!(
            (arm.joints()[0], arm.velocities()[0]),
            (target[0], 0.0),
            "holds"
        );

        let here = arm.joints().to_vec();
        let refused = |arm: &mut SimArm, c: JointCommand| {
            let e = arm.command(&p, &c, 0.01).unwrap_err().to_string();
            arm.step(&p, 0.1);
            assert_eq!(arm.joints(), &here[..], "held still after: {e}");
            e
        };
        let mut wrong = names.clone();
        wrong[2] = "elbow".into();
        assert!(refused(&mut arm, trajectory(&wrong, &here, 0.01)).contains("elbow_joint"));
        let mut nan = here.clone();
        nan[4] = f64::NAN;
        let e = refused(&mut arm, trajectory(&names, &nan, 0.01));
        assert!(
            e.contains("wrist_2_joint") && e.contains("not finite"),
            "{e}"
        );
        let mut beyond = here.clone();
        beyond[1] = p.arm.limits()[1].upper + 0.1;
        let e = refused(&mut arm, trajectory(&names, &beyond, 0.01));
        assert!(
            e.contains("shoulder_lift_joint") && e.contains("outside"),
            "{e}"
        );
        let mut jump = here.clone();
        jump[5] += 0.1; // 10 rad/s over 10 ms
        let e = refused(&mut arm, trajectory(&names, &jump, 0.01));
        assert!(
            e.contains("wrist_3_joint") && e.contains("10.00 rad/s"),
            "{e}"
        );
        let short = JointCommand::Forward(Float64MultiArray {
            data: here[..4].to_vec(),
            ..Default::default()
        });
        assert!(refused(&mut arm, short).contains("4 positions"));
        // The same jump, given the time it needs, is taken.
        arm.command(&p, &trajectory(&names, &jump, 0.1), 0.01)
            .unwrap();
    }

    /// A rigid contact held the tip back while the last command lay deep
    /// in what blocked it: a command to stay where the arm stands is taken
    /// (it asks for no motion), a jump as far the other way is not.
    #[test]
    fn a_blocked_arm_may_be_told_to_stay_where_it_stands() {
        let p = ur5e();
        let names = p.arm.joint_names().to_vec();
        let mut arm = SimArm::new(p.config.home.clone(), 2.0);
        let pressed = arm.target().to_vec();
        for _ in 0..10 {
            arm.yield_tip(&p, &nalgebra::Vector3::new(0.0, 0.0, 0.01), 0.008);
        }
        let here = arm.joints().to_vec();
        let (joint, gap) = here
            .iter()
            .zip(&pressed)
            .map(|(q, t)| q - t)
            .enumerate()
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap();
        let period = 0.008;
        assert!(
            gap.abs() / period > 2.0 * p.arm.limits()[joint].velocity,
            "the tip was pushed only {gap:.4} rad from its command on joint {joint}"
        );
        arm.command(&p, &trajectory(&names, &here, period), period)
            .unwrap();
        assert_eq!(arm.target(), &here[..]);
        let mut beyond = here.clone();
        beyond[joint] += gap;
        let e = arm
            .command(&p, &trajectory(&names, &beyond, period), period)
            .unwrap_err();
        assert!(e.to_string().contains(&names[joint]), "{e}");
    }

    #[test]
    fn a_blocked_tip_moves_the_joints_back_by_the_shift() {
        let p = ur5e();
        let mut arm = SimArm::new(p.config.home.clone(), 2.0);
        let tip = |arm: &SimArm| {
            (p.tray_from_base * p.arm.fk(arm.joints()).unwrap())
                .translation
                .vector
        };
        let before = tip(&arm);
        let shift = nalgebra::Vector3::new(0.0, 0.0, 0.004);
        arm.yield_tip(&p, &shift, 0.01);
        let moved = tip(&arm) - before;
        assert!((moved - shift).norm() < 1e-4, "moved {moved} for {shift}");
    }
}
