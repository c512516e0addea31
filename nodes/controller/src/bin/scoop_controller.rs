//! scoop_controller: the ExecuteScoop action server of the suite.
//!
//! Reads the arm's joint states and tool wrench, and for each goal runs
//! `ScoopExecution` (scoop_controller::execution) at the platform's
//! control rate, streaming joint commands in the platform's ros2_control
//! interface (JointTrajectory or Float64MultiArray). Feedback: progress,
//! tool force and the measured tip pose; result: status and reason. One
//! goal at a time; a cancel request stops the scoop and holds the arm.
//! Each accepted goal's trajectory is republished (latched) on
//! /scoop/executing_trajectory, for displays and for the simulator's
//! model of the arm's compliance. With `--use-sim-time` the loop ticks,
//! stamps and judges freshness on /clock.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use futures::{FutureExt, StreamExt};
use nalgebra::Vector3;
use ros2_client::action::{AsyncActionServer, ExecutingGoalHandle, GoalEndStatus};
use ros2_client::Publisher;
use scoop_controller::execution::{ExecutionResult, Measurement, ScoopExecution, Step};
use scoop_controller::interfaces;
use scoop_controller::platform::CommandInterface;
use scoop_controller::Platform;
use scoop_core::ScoopStatus;
use scoop_msgs::action::{
    ExecuteScoop, ExecuteScoopFeedback, ExecuteScoopGoal, ExecuteScoopResult,
};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::geometry_msgs::WrenchStamped;
use scoop_msgs::msg::ScoopTrajectory;
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::{Float64MultiArray, Header, String as StringMsg};
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_ros::clock::SuiteClock;
use scoop_ros::names::{actions, frames, topics};
use scoop_ros::runner::{next_goal, send_result, NodeRuntime};
use scoop_ros::{qos, ShutdownSignal};

#[derive(Parser, Debug)]
#[command(
    about = "ExecuteScoop action server: impedance control of a scoop trajectory on a UR5e or WAM (ros2_control interfaces)"
)]
struct Args {
    /// Platform file: arm URDF, base pose, topics, command interface, safety limits.
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Directory the platform's URDF path is relative to (the repository root).
    #[arg(long, default_value = ".")]
    root: PathBuf,
    /// Node namespace.
    #[arg(long, default_value = "/scoop")]
    namespace: String,
    /// Action name.
    #[arg(long, default_value = actions::EXECUTE_SCOOP)]
    action: String,
    /// How often feedback is published (Hz).
    #[arg(long, default_value_t = 10.0)]
    feedback_rate: f64,
    /// Run on /clock (a simulator's time) instead of the wall clock.
    #[arg(long)]
    use_sim_time: bool,
}

/// The latest measurements, written by the subscription task.
#[derive(Default)]
struct Sensors {
    /// Joint positions in the platform's order, and when they arrived
    /// (ns on the node's clock).
    joints: Option<(Vec<f64>, i64)>,
    wrench: Option<WrenchStamped>,
    /// The driver's last protective stop: its reason and arrival (ns).
    protective_stop: Option<(String, i64)>,
}

enum CommandPublisher {
    Trajectory(Publisher<JointTrajectory>),
    Forward(Publisher<Float64MultiArray>),
}

impl CommandPublisher {
    async fn send(&self, platform: &Platform, q: &[f64]) {
        let sent = match self {
            CommandPublisher::Trajectory(p) => {
                let m =
                    interfaces::trajectory_command(platform, q, Header::new(Time::default(), ""));
                p.async_publish(m).await.map_err(|e| format!("{e:?}"))
            }
            CommandPublisher::Forward(p) => p
                .async_publish(interfaces::forward_command(q))
                .await
                .map_err(|e| format!("{e:?}")),
        };
        if let Err(e) = sent {
            log::warn!("joint command not sent: {e}");
        }
    }
}

fn main() {
    let args = Args::parse();
    scoop_ros::node_main(run(args));
}

async fn run(args: Args) -> Result<()> {
    anyhow::ensure!(
        args.feedback_rate > 0.0 && args.feedback_rate.is_finite(),
        "--feedback-rate {}: must be positive",
        args.feedback_rate
    );
    let platform = Arc::new(
        Platform::load(&args.platform, &args.root)
            .with_context(|| format!("loading platform {}", args.platform.display()))?,
    );
    let c = platform.config.controller.clone();
    let mut rt = NodeRuntime::start(&args.namespace, "controller", args.use_sim_time)?;
    let (shutdown, clock) = (rt.shutdown.clone(), rt.clock.clone());
    let node = &mut rt.node;
    // Sensor-data QoS reads both BEST_EFFORT and RELIABLE publishers.
    let joint_states =
        node.subscription::<JointState>(&c.joint_states_topic, qos::sensor_data_qos())?;
    let wrenches = node.subscription::<WrenchStamped>(&c.wrench_topic, qos::sensor_data_qos())?;
    let stops = node.subscription::<StringMsg>(&c.protective_stop_topic, qos::default_qos())?;
    let commands = match c.command_interface {
        CommandInterface::JointTrajectory => {
            CommandPublisher::Trajectory(node.publisher(c.command_topic(), qos::default_qos())?)
        }
        CommandInterface::ForwardPosition => {
            CommandPublisher::Forward(node.publisher(c.command_topic(), qos::default_qos())?)
        }
    };
    let server = AsyncActionServer::new(node.action_server::<ExecuteScoop>(&args.action)?);
    let executing =
        node.publisher::<ScoopTrajectory>(topics::EXECUTING_TRAJECTORY, qos::latched_qos())?;
    log::info!(
        "{}: {} joints, commands on {} ({:?}) at {} Hz; action {}; {} time",
        platform.config.name,
        platform.arm.dof(),
        c.command_topic(),
        c.command_interface,
        c.rate_hz,
        args.action,
        if clock.is_sim() { "/clock" } else { "wall" }
    );

    let sensors = Arc::new(Mutex::new(Sensors::default()));
    let reader = tokio::spawn(read_sensors(
        platform.clone(),
        joint_states,
        wrenches,
        stops,
        sensors.clone(),
        clock.clone(),
        shutdown.clone(),
    ));
    let feedback_period = Duration::from_secs_f64(1.0 / args.feedback_rate);
    while let Some((goal, handle)) = next_goal(&server, &shutdown, Ok).await {
        // Before the first command: the simulator models the arm's
        // compliance from it.
        if let Err(e) = executing.async_publish(goal.trajectory.clone()).await {
            log::warn!("executing trajectory not announced: {e:?}");
        }
        let (status, result) = execute(
            &platform,
            &server,
            handle.clone(),
            goal,
            &sensors,
            &commands,
            &clock,
            &shutdown,
            feedback_period,
        )
        .await;
        log::info!("scoop ended: {:?}: {}", result.outcome, result.reason);
        send_result(&server, handle, status, interfaces::result_msg(&result)).await;
    }
    shutdown.request();
    let _ = reader.await;
    drop((commands, executing, server));
    rt.finish().await;
    Ok(())
}

async fn read_sensors(
    platform: Arc<Platform>,
    joint_states: ros2_client::Subscription<JointState>,
    wrenches: ros2_client::Subscription<WrenchStamped>,
    stops: ros2_client::Subscription<StringMsg>,
    sensors: Arc<Mutex<Sensors>>,
    clock: SuiteClock,
    shutdown: ShutdownSignal,
) {
    let joint_stream = joint_states.async_stream();
    let wrench_stream = wrenches.async_stream();
    let stop_stream = stops.async_stream();
    futures::pin_mut!(joint_stream, wrench_stream, stop_stream);
    let mut warned = false;
    loop {
        tokio::select! {
            _ = shutdown.requested() => break,
            Some(msg) = joint_stream.next() => match msg {
                Ok((state, _)) => match interfaces::joints_in_order(&platform, &state) {
                    Ok(q) => {
                        if let Ok(mut s) = sensors.lock() {
                            s.joints = Some((q, clock.now().as_nanos()));
                        }
                    }
                    Err(e) if !warned => {
                        log::warn!("ignoring joint states: {e}");
                        warned = true;
                    }
                    Err(_) => {}
                },
                Err(e) => log::warn!("joint state: {e:?}"),
            },
            Some(msg) = stop_stream.next() => match msg {
                Ok((m, _)) => {
                    log::warn!("the arm reports a protective stop: {}", m.data);
                    if let Ok(mut s) = sensors.lock() {
                        s.protective_stop = Some((m.data, clock.now().as_nanos()));
                    }
                }
                Err(e) => log::warn!("protective stop: {e:?}"),
            },
            Some(msg) = wrench_stream.next() => match msg {
                Ok((w, _)) => {
                    if let Ok(mut s) = sensors.lock() {
                        s.wrench = Some(w);
                    }
                }
                Err(e) => log::warn!("wrench: {e:?}"),
            },
        }
    }
}

/// Runs one goal to its end; returns the action's end status and the result.
#[allow(clippy::too_many_arguments)]
async fn execute(
    platform: &Platform,
    server: &AsyncActionServer<ExecuteScoopGoal, ExecuteScoopResult, ExecuteScoopFeedback>,
    goal_handle: ExecutingGoalHandle<ExecuteScoopGoal>,
    goal: ExecuteScoopGoal,
    sensors: &Mutex<Sensors>,
    commands: &CommandPublisher,
    clock: &SuiteClock,
    shutdown: &ShutdownSignal,
    feedback_period: Duration,
) -> (GoalEndStatus, ExecutionResult) {
    let epoch = clock.now().as_nanos();
    let since_epoch = |ns: i64| (ns - epoch) as f64 * 1e-9;
    let snapshot = || {
        sensors
            .lock()
            .map(|s| (s.joints.clone(), s.wrench.clone()))
            .unwrap_or((None, None))
    };
    // A protective stop during this goal ends it: the arm will not move on.
    let stopped = || {
        sensors.lock().ok().and_then(|s| {
            s.protective_stop
                .as_ref()
                .filter(|(_, at)| *at >= epoch)
                .map(|(why, _)| why.clone())
        })
    };
    // Planned from the latest joint state; whether it is fresh is the
    // execution's watchdog's to judge, before its first command.
    let Some((start, _)) = snapshot().0 else {
        let reason = format!(
            "no joint state on {} yet",
            platform.config.controller.joint_states_topic
        );
        return (
            GoalEndStatus::Aborted,
            ExecutionResult::before_motion(ScoopStatus::Aborted, reason),
        );
    };
    let request = interfaces::trajectory_request(&goal.trajectory);
    let mut execution = match ScoopExecution::from_request(platform, &request, frames::TRAY, &start)
    {
        Ok(e) => e,
        Err(result) => return (GoalEndStatus::Aborted, result),
    };
    log::info!(
        "executing a scoop of {} poses, {:.1} s planned",
        request.poses.len(),
        execution.planned_duration()
    );
    let mut tick = clock.ticker(Duration::from_secs_f64(
        1.0 / platform.config.controller.rate_hz,
    ));
    let mut last_feedback: Option<f64> = None;
    let mut warned_wrench = false;
    let mut last_joints = start;
    let cancel_requests = server.receive_cancel_request().fuse();
    // One scoop at a time: goals arriving meanwhile are rejected at once
    // rather than left waiting for their goal response.
    let new_goals = server.receive_new_goal().fuse();
    futures::pin_mut!(cancel_requests, new_goals);
    let result = loop {
        tokio::select! {
            _ = shutdown.requested() => break execution.end(ScoopStatus::Aborted, "controller shutting down"),
            handle = &mut new_goals => {
                if let Ok(handle) = handle {
                    log::warn!("a scoop is running: rejecting goal {:?}", handle.goal_id());
                    if let Err(e) = server.reject_goal(handle).await {
                        log::warn!("rejecting a goal failed: {e:?}");
                    }
                }
                new_goals.set(server.receive_new_goal().fuse());
            }
            cancel = &mut cancel_requests => {
                let cancel = match cancel {
                    Ok(c) => c,
                    Err(e) => {
                        log::warn!("receiving a cancel request failed: {e:?}");
                        cancel_requests.set(server.receive_cancel_request().fuse());
                        continue;
                    }
                };
                if cancel.contains_goal(&goal_handle.goal_id()) {
                    let _ = server.respond_to_cancel_requests(&cancel, std::iter::once(goal_handle.goal_id())).await;
                    commands.send(platform, &last_joints).await;
                    return (GoalEndStatus::Canceled, execution.end(ScoopStatus::Aborted, "canceled by the client; holding position"));
                }
                cancel_requests.set(server.receive_cancel_request().fuse());
            }
            ticked = tick.tick() => {
                if let Some(why) = stopped() {
                    break execution.end(ScoopStatus::Jammed, format!("the arm's protective stop: {why}"));
                }
                let (joints, wrench) = snapshot();
                let now = since_epoch(ticked.as_nanos());
                let Some((q, arrived)) = joints else { break execution.end(ScoopStatus::Aborted, "joint states vanished") };
                // On the execution's clock; a state older than the goal is negative.
                execution.joint_state_received(since_epoch(arrived));
                let (force, torque) = match &wrench {
                    Some(w) => match interfaces::wrench_in_tray(platform, frames::TRAY, &w.header.frame_id, &w.wrench, &q) {
                        Ok(ft) => ft,
                        Err(e) => break execution.end(ScoopStatus::Aborted, format!("wrench: {e}")),
                    },
                    None => {
                        if !warned_wrench {
                            log::warn!("no wrench on {}: controlling as if no force acts", platform.config.controller.wrench_topic);
                            warned_wrench = true;
                        }
                        (Vector3::zeros(), Vector3::zeros())
                    }
                };
                last_joints = q.clone();
                match execution.step(&Measurement { now, joints: &q, force, torque }) {
                    Step::Command(command) => commands.send(platform, &command).await,
                    Step::Finished(result) => break result,
                }
                if last_feedback.is_none_or(|t| now - t >= feedback_period.as_secs_f64()) {
                    if let Some(p) = execution.progress() {
                        let _ = server.publish_feedback(goal_handle.clone(), interfaces::feedback_msg(p)).await;
                    }
                    last_feedback = Some(now);
                }
            }
        }
    };
    if result.holds_the_arm() {
        commands.send(platform, &last_joints).await;
    }
    let status = if result.outcome == ScoopStatus::Succeeded {
        GoalEndStatus::Succeeded
    } else {
        GoalEndStatus::Aborted
    };
    (status, result)
}
