//! scoop_mock_arm: a stand-in arm driver (scoop_controller::mock_arm) on
//! the platform's ros2_control topics: takes JointTrajectory and
//! Float64MultiArray commands, publishes /joint_states and the tool wrench
//! (in a wrist frame, as an F/T sensor broadcaster does). For testing the
//! controller node and for trying the suite without an arm.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use futures::StreamExt;
use scoop_controller::interfaces::{self, JointCommand};
use scoop_controller::mock_arm::{MockArm, SoilContact};
use scoop_controller::Platform;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::geometry_msgs::WrenchStamped;
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::{Float64MultiArray, Header};
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_ros::names::frames;
use scoop_ros::{qos, RosEnvironment, ShutdownSignal, SuiteNode};

#[derive(Parser, Debug)]
#[command(
    about = "A mock arm driver: follows joint commands with a lag, feels a flat soil, publishes joint states and the tool wrench"
)]
struct Args {
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Directory the platform's URDF path is relative to (the repository root).
    #[arg(long, default_value = ".")]
    root: PathBuf,
    /// Hz of joint-state and wrench publication.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// s of the joints' first-order lag behind the command.
    #[arg(long, default_value_t = 0.02)]
    time_constant: f64,
    /// Tray-frame height of a flat soil surface (none: the scoop moves in air).
    #[arg(long)]
    soil_surface: Option<f64>,
    /// N per m of tip depth below the soil surface.
    #[arg(long, default_value_t = 150.0)]
    soil_stiffness: f64,
    /// Link whose frame the wrench is published in (a wrist F/T sensor).
    #[arg(long, default_value = "tool0")]
    wrench_frame: String,
    /// Stop publishing joint states after this many seconds (a driver that
    /// hangs: what the controller's watchdog is for).
    #[arg(long)]
    stall_after: Option<f64>,
}

fn main() {
    let args = Args::parse();
    scoop_ros::node_main(run(args));
}

async fn run(args: Args) -> Result<()> {
    anyhow::ensure!(
        args.rate > 0.0 && args.rate.is_finite(),
        "--rate {}: must be positive",
        args.rate
    );
    anyhow::ensure!(
        args.time_constant >= 0.0,
        "--time-constant {}: must not be negative",
        args.time_constant
    );
    let platform = Platform::load(&args.platform, &args.root)
        .with_context(|| format!("loading platform {}", args.platform.display()))?;
    interfaces::frame_pose(
        &platform,
        frames::TRAY,
        &args.wrench_frame,
        &platform.config.home,
    )
    .with_context(|| format!("--wrench-frame {}", args.wrench_frame))?;
    let soil = args.soil_surface.map(|surface_z| SoilContact {
        surface_z,
        stiffness: args.soil_stiffness,
    });
    let mut arm = MockArm::new(platform.config.home.clone(), args.time_constant, soil);
    let c = &platform.config.controller;

    let env = RosEnvironment::from_env()?;
    let shutdown = ShutdownSignal::from_os_signals()?;
    let mut node = SuiteNode::new(&env, "/", "mock_arm")?;
    let trajectories =
        node.subscription::<JointTrajectory>(&c.joint_trajectory_topic, qos::default_qos())?;
    let forwards =
        node.subscription::<Float64MultiArray>(&c.forward_position_topic, qos::default_qos())?;
    let joint_states = node.publisher::<JointState>(&c.joint_states_topic, qos::default_qos())?;
    let wrenches = node.publisher::<WrenchStamped>(&c.wrench_topic, qos::default_qos())?;
    log::info!(
        "mock {} at home, publishing {} and {} at {} Hz",
        platform.config.name,
        c.joint_states_topic,
        c.wrench_topic,
        args.rate
    );
    {
        let trajectory_stream = trajectories.async_stream();
        let forward_stream = forwards.async_stream();
        futures::pin_mut!(trajectory_stream, forward_stream);
        let period = Duration::from_secs_f64(1.0 / args.rate);
        let mut tick = tokio::time::interval(period);
        let started = Instant::now();
        let mut last = Instant::now();
        loop {
            let command = tokio::select! {
                _ = shutdown.requested() => break,
                Some(Ok((m, _))) = trajectory_stream.next() => Some(JointCommand::Trajectory(m)),
                Some(Ok((m, _))) = forward_stream.next() => Some(JointCommand::Forward(m)),
                _ = tick.tick() => None,
            };
            if let Some(command) = command {
                match interfaces::command_positions(&platform, &command) {
                    Ok(q) if arm.command(&q) => {}
                    Ok(q) => log::warn!("refused a non-finite command {q:?}"),
                    Err(e) => log::warn!("refused a command: {e}"),
                }
                continue;
            }
            let dt = last.elapsed().as_secs_f64();
            last = Instant::now();
            arm.step(&platform, dt);
            if args
                .stall_after
                .is_some_and(|s| started.elapsed().as_secs_f64() > s)
            {
                continue;
            }
            let header = Header::new(Time::now(), "");
            let state =
                interfaces::joint_state(&platform, arm.joints(), arm.velocities(), header.clone());
            let (force, torque) = arm.wrench();
            let wrench = interfaces::wrench_from_tray(
                &platform,
                frames::TRAY,
                &args.wrench_frame,
                &force,
                &torque,
                arm.joints(),
            )?;
            let stamped = WrenchStamped {
                header: Header::new(header.stamp, args.wrench_frame.clone()),
                wrench,
            };
            if let Err(e) = joint_states.async_publish(state).await {
                log::warn!("joint state not sent: {e:?}");
            }
            if let Err(e) = wrenches.async_publish(stamped).await {
                log::warn!("wrench not sent: {e:?}");
            }
        }
    }
    drop((trajectories, forwards, joint_states, wrenches));
    node.shutdown().await;
    Ok(())
}
