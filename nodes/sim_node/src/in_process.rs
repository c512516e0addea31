//! The controller library driving the simulated robot in process, exactly
//! as the two nodes do over DDS, without the wire: one `ScoopExecution`
//! step per control period from the robot's last reported state (a period
//! of delay, as the controller reads the state the arm published), then
//! the robot stepped under the command. Tests compare it with the
//! executor; the benchmark times the simulator's side of it.

use scoop_controller::execution::{ExecutionResult, Measurement, ScoopExecution, Step};
use scoop_controller::interfaces::{self, JointCommand};
use scoop_controller::trajectory::TimedTrajectory;
use scoop_controller::Platform;
use scoop_core::ScoopStatus;
use scoop_msgs::std_msgs::Header;
use scoop_sim::scoop::ScoopOutcome;

use crate::robot::{RobotState, SimRobot};
use crate::SimWorld;

/// What one goal did.
#[derive(Debug, Clone)]
pub struct LoopRun {
    /// The controller's result.
    pub result: ExecutionResult,
    /// Scoops that ended in the terrain meanwhile (usually one).
    pub ended: Vec<ScoopOutcome>,
    /// s of simulated time the goal took.
    pub seconds: f64,
}

/// Runs `plan` to its end from where the robot stands, a control period
/// (the platform's rate) at a time; `after_step` sees every robot step
/// with the simulated time since the start and the wall-clock seconds the
/// robot's step took.
pub fn execute(
    platform: &Platform,
    world: &mut SimWorld,
    robot: &mut SimRobot,
    plan: &TimedTrajectory,
    mut after_step: impl FnMut(&mut SimWorld, &SimRobot, &RobotState, f64, f64),
) -> LoopRun {
    let dt = 1.0 / platform.config.controller.rate_hz;
    let (mut state, first) = robot.step(platform, world, dt);
    let mut ended: Vec<ScoopOutcome> = first.into_iter().collect();
    let mut execution = match ScoopExecution::from_timed(platform, plan, &state.joints) {
        Ok(e) => e,
        Err(result) => {
            return LoopRun {
                result,
                ended,
                seconds: 0.0,
            }
        }
    };
    let mut now = 0.0;
    let send = |robot: &mut SimRobot, q: &[f64]| {
        let command = interfaces::trajectory_command(platform, q, Header::default());
        if let Err(e) = robot
            .arm
            .command(platform, &JointCommand::Trajectory(command), dt)
        {
            log::warn!("the simulated arm refused the controller's command: {e}");
        }
    };
    let result = loop {
        execution.joint_state_received(now);
        let step = execution.step(&Measurement {
            now,
            joints: &state.joints,
            force: state.force,
            torque: state.torque,
        });
        match step {
            Step::Command(q) => send(robot, &q),
            Step::Finished(r) => break r,
        }
        let started = std::time::Instant::now();
        let (s, scoop) = robot.step(platform, world, dt);
        let took = started.elapsed().as_secs_f64();
        state = s;
        // A jam is the arm's protective stop, which the sim node publishes
        // and the controller node ends the scoop on.
        let stop = scoop
            .as_ref()
            .filter(|o| o.status == ScoopStatus::Jammed)
            .map(|o| o.reason.clone());
        ended.extend(scoop);
        now += dt;
        after_step(world, robot, &state, now, took);
        if let Some(why) = stop {
            break execution.end(
                ScoopStatus::Jammed,
                format!("the arm's protective stop: {why}"),
            );
        }
    };
    // As the controller node ends a goal.
    if result.holds_the_arm() {
        send(robot, &state.joints);
    }
    LoopRun {
        result,
        ended,
        seconds: now,
    }
}
