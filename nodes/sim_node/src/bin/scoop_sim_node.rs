//! scoop_sim_node: the simulated cell as its hardware drivers publish it.
//! The tray as a RealSense camera sees it (realsense2_camera's topics); the
//! arm as ros2_control exposes it (joint commands in, /joint_states and the
//! F/T wrench out), its scoop in the terrain stepped every control period
//! (scoop_sim::tool_contact); /tf for the scoop tip and the cell's fixed
//! frames on /tf_static; the held scoop's depth image at the measurement
//! pose; /clock at the configured real-time factor; the ground truth of
//! each scoop; a service to start over on another terrain.
//!
//! Started from the repository root with no arguments it serves the default
//! terrain of config/sim_node.yaml with the UIUC UR5e platform.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use futures::StreamExt;
use ros2_client::Publisher;
use scoop_controller::interfaces::{self, JointCommand};
use scoop_controller::platform::scoop_angles;
use scoop_controller::Platform;
use scoop_core::{ImpedanceGains, ScoopTrajectoryParams};
use scoop_dataset::SimAssets;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::geometry_msgs::WrenchStamped;
use scoop_msgs::msg::{ScoopTrajectory, ScoopTruth};
use scoop_msgs::rosgraph_msgs::Clock;
use scoop_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use scoop_msgs::srv::{ResetTerrain, ResetTerrainRequest, ResetTerrainResponse};
use scoop_msgs::std_msgs::{Float64MultiArray, String as StringMsg};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_ros::camera::DepthEncoding;
use scoop_ros::names::{frames, services, topics};
use scoop_ros::qos;
use scoop_ros::runner::{respond, NodeRuntime};
use scoop_sim::tool_contact::ToolContact;
use scoop_sim_node::arm::SimArm;
use scoop_sim_node::clock::SimClock;
use scoop_sim_node::messages::{
    arm_messages, camera_messages, choice_from_request, scoop_depth_messages, scoop_truth,
    static_transforms,
};
use scoop_sim_node::robot::{at_measurement_pose, RobotState, SimRobot};
use scoop_sim_node::{SimNodeParams, SimWorld};

#[derive(Parser, Debug)]
#[command(
    about = "The simulated cell over DDS: RealSense RGB-D camera, ros2_control arm with F/T sensor in the terrain, scoop camera, /clock, terrain resets"
)]
struct Args {
    /// ROS 2 parameter file with this node's `sim_node` parameters.
    #[arg(long, default_value = "config/sim_node.yaml")]
    params: PathBuf,
    /// The simulator's configuration: materials, sim.yaml, terrains/.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    /// Platform file: the arm (URDF, base in the tray frame, topics, measurement pose).
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Directory the platform's URDF path is relative to (the repository root).
    #[arg(long, default_value = ".")]
    root: PathBuf,
    #[arg(long, default_value = "/sim")]
    namespace: String,
    #[arg(long, default_value = "simulator")]
    name: String,
}

fn main() {
    let args = Args::parse();
    scoop_ros::node_main(run(args));
}

struct Camera {
    color: ros2_client::Publisher<Image>,
    depth: ros2_client::Publisher<Image>,
    color_info: ros2_client::Publisher<CameraInfo>,
    depth_info: ros2_client::Publisher<CameraInfo>,
}

impl Camera {
    async fn publish(&self, world: &mut SimWorld, params: &SimNodeParams, stamp: Time) {
        // Rendering takes ~15 ms on two threads: keep it off the async workers' queue.
        let frame = tokio::task::block_in_place(|| world.capture());
        let m = camera_messages(&frame, stamp, params.depth_encoding);
        let fmt = |r: Result<(), String>| r.err();
        let failures: Vec<String> = [
            fmt(self
                .color
                .async_publish(m.color)
                .await
                .map_err(|e| format!("colour: {e:?}"))),
            fmt(self
                .depth
                .async_publish(m.depth)
                .await
                .map_err(|e| format!("depth: {e:?}"))),
            fmt(self
                .color_info
                .async_publish(m.info.clone())
                .await
                .map_err(|e| format!("colour info: {e:?}"))),
            fmt(self
                .depth_info
                .async_publish(m.info)
                .await
                .map_err(|e| format!("depth info: {e:?}"))),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !failures.is_empty() {
            log::warn!("camera frame not fully sent: {}", failures.join("; "));
        }
    }
}

fn reset(world: &mut SimWorld, r: &ResetTerrainRequest) -> ResetTerrainResponse {
    let outcome = choice_from_request(r).and_then(|choice| world.reset(&choice));
    match outcome {
        Ok(()) => {
            log::info!("terrain reset: {}", world.terrain_name());
            ResetTerrainResponse {
                success: true,
                message: String::new(),
                terrain_name: world.terrain_name().to_string(),
            }
        }
        Err(e) => {
            log::warn!(
                "terrain reset refused ({r:?}): {e}; keeping {}",
                world.terrain_name()
            );
            ResetTerrainResponse {
                success: false,
                message: e.to_string(),
                terrain_name: world.terrain_name().to_string(),
            }
        }
    }
}

/// What the arm side publishes.
struct ArmOutputs {
    joint_states: Publisher<JointState>,
    wrench: Publisher<WrenchStamped>,
    tf: Publisher<TfMessage>,
    clock: Publisher<Clock>,
    truth: Publisher<ScoopTruth>,
    /// The arm's protective stop when the blade jams, with the reason.
    protective_stop: Publisher<StringMsg>,
    scoop_depth: Publisher<Image>,
    scoop_info: Publisher<CameraInfo>,
}

fn warn_unsent<E: std::fmt::Debug>(what: &str, r: Result<(), E>) {
    if let Err(e) = r {
        log::warn!("{what} not sent: {e:?}");
    }
}

impl ArmOutputs {
    async fn publish_state(
        &self,
        platform: &Platform,
        wrench_frame: &str,
        state: &RobotState,
        stamp: Time,
    ) {
        let m = arm_messages(platform, wrench_frame, state, stamp);
        warn_unsent(
            "joint state",
            self.joint_states.async_publish(m.joint_state).await,
        );
        match m.wrench {
            Ok(wrench) => warn_unsent("wrench", self.wrench.async_publish(wrench).await),
            Err(e) => log::warn!("wrench not computed: {e}"),
        }
        warn_unsent("/tf", self.tf.async_publish(m.tip).await);
    }
}

/// The impedance and closing angle of a trajectory a controller announced.
fn announced(t: &ScoopTrajectory) -> Option<(ImpedanceGains, f64)> {
    let gains = ImpedanceGains {
        linear: t.linear_stiffness,
        torsional: t.torsional_stiffness,
    };
    let valid = |v: f64| v.is_finite() && v > 0.0;
    if !valid(gains.linear) || !valid(gains.torsional) {
        return None;
    }
    let close = t
        .poses
        .iter()
        .map(|p| scoop_angles(&interfaces::pose_from_msg(p).rotation).1)
        .fold(f64::NEG_INFINITY, f64::max);
    close.is_finite().then_some((gains, close))
}

async fn run(args: Args) -> Result<()> {
    let fq_name = format!("{}/{}", args.namespace.trim_end_matches('/'), args.name);
    let params = SimNodeParams::load(&args.params, &fq_name)
        .with_context(|| format!("parameters of {fq_name} in {}", args.params.display()))?;
    let assets = SimAssets::load(&args.config_dir)
        .with_context(|| format!("simulator config in {}", args.config_dir.display()))?;
    let platform = Platform::load(&args.platform, &args.root)
        .with_context(|| format!("loading platform {}", args.platform.display()))?;
    let arm_params = params.arm.clone();
    interfaces::frame_pose(
        &platform,
        frames::TRAY,
        &arm_params.wrench_frame,
        &platform.config.home,
    )
    .with_context(|| format!("sim_node.arm.wrench_frame {}", arm_params.wrench_frame))?;
    let mut world =
        SimWorld::new(assets, &params.terrain.choice()?).context("building the start terrain")?;
    let materials = world.assets().library.materials.len();
    let close_deg = ScoopTrajectoryParams::paper_defaults().close_angle_deg;
    let new_contact = |gains| ToolContact::new(arm_params.contact, gains, close_deg, materials);
    let mut robot = SimRobot::new(
        SimArm::new(platform.config.home.clone(), arm_params.speed_tolerance),
        new_contact(arm_params.default_stiffness.paper_gains()),
    );

    // The simulator is the suite's clock (/clock): it runs on the wall's.
    let mut rt = NodeRuntime::start(&args.namespace, &args.name, false)?;
    let shutdown = rt.shutdown.clone();
    let node = &mut rt.node;
    // RELIABLE, as realsense2_camera's default: reliable and best-effort
    // subscribers both match.
    let camera = Camera {
        color: node.publisher(topics::COLOR_IMAGE, qos::default_qos())?,
        depth: node.publisher(topics::DEPTH_IMAGE, qos::default_qos())?,
        color_info: node.publisher(topics::COLOR_CAMERA_INFO, qos::default_qos())?,
        depth_info: node.publisher(topics::DEPTH_CAMERA_INFO, qos::default_qos())?,
    };
    let c = &platform.config.controller;
    let outputs = ArmOutputs {
        joint_states: node.publisher(&c.joint_states_topic, qos::default_qos())?,
        wrench: node.publisher(&c.wrench_topic, qos::default_qos())?,
        tf: node.publisher(topics::TF, qos::default_qos())?,
        clock: node.publisher(topics::CLOCK, qos::default_qos())?,
        truth: node.publisher(topics::SCOOP_TRUTH, qos::latched_qos())?,
        protective_stop: node.publisher(&c.protective_stop_topic, qos::default_qos())?,
        scoop_depth: node.publisher(topics::SCOOP_DEPTH_IMAGE, qos::default_qos())?,
        scoop_info: node.publisher(topics::SCOOP_DEPTH_CAMERA_INFO, qos::default_qos())?,
    };
    let trajectories =
        node.subscription::<JointTrajectory>(&c.joint_trajectory_topic, qos::default_qos())?;
    let forwards =
        node.subscription::<Float64MultiArray>(&c.forward_position_topic, qos::default_qos())?;
    let executing =
        node.subscription::<ScoopTrajectory>(topics::EXECUTING_TRAJECTORY, qos::latched_qos())?;
    let tf_static = node.publisher::<TfMessage>(topics::TF_STATIC, qos::latched_qos())?;
    let resets = node.service_server::<ResetTerrain>(services::RESET_TERRAIN)?;

    let period = 1.0 / arm_params.control_rate_hz;
    let mut clock = SimClock::new(Time::now(), period, params.real_time_factor);
    let static_frames = |world: &SimWorld, stamp| static_transforms(world, &platform, stamp);
    tf_static
        .async_publish(static_frames(&world, clock.now()))
        .await?;
    log::info!(
        "{}: {} on {} ({} Hz, depth {}); {} at home, {} Hz, commands on {} and {}; {}x real time; reset on {}",
        fq_name,
        world.terrain_name(),
        topics::COLOR_IMAGE,
        params.camera_rate_hz,
        params.depth_encoding.as_str(),
        platform.config.name,
        arm_params.control_rate_hz,
        c.joint_trajectory_topic,
        c.forward_position_topic,
        params.real_time_factor,
        services::RESET_TERRAIN
    );

    let camera_period = 1.0 / params.camera_rate_hz;
    let mut next_frame = 0.0;
    let mut terrain_before = world.terrain_volume();
    let mut last_report = (std::time::Instant::now(), 0.0);
    let mut last_behind = None;
    {
        let trajectory_stream = trajectories.async_stream();
        let forward_stream = forwards.async_stream();
        let executing_stream = executing.async_stream();
        futures::pin_mut!(trajectory_stream, forward_stream, executing_stream);
        loop {
            let (deadline, rebased) = clock.next_deadline(Duration::from_secs(1));
            if rebased
                && last_behind
                    .is_none_or(|t: std::time::Instant| t.elapsed() > Duration::from_secs(30))
            {
                log::warn!(
                    "more than 1 s behind the {}x pace: the machine cannot keep it; pacing afresh (said at most every 30 s)",
                    params.real_time_factor
                );
                last_behind = Some(std::time::Instant::now());
            }
            let command = tokio::select! {
                biased;
                _ = shutdown.requested() => break,
                Some(m) = trajectory_stream.next() => m.map(|(m, _)| JointCommand::Trajectory(m)).map_err(|e| format!("{e:?}")),
                Some(m) = forward_stream.next() => m.map(|(m, _)| JointCommand::Forward(m)).map_err(|e| format!("{e:?}")),
                Some(m) = executing_stream.next() => {
                    match m {
                        Ok((t, _)) => match announced(&t) {
                            Some((gains, close)) => {
                                log::info!("controller executing a trajectory at {} N/m, {} N m/rad, closing to {close:.1} deg", gains.linear, gains.torsional);
                                robot.contact.gains = gains;
                                robot.contact.planned_close_deg = close;
                            }
                            None => log::warn!("ignoring an executing trajectory without valid stiffness or poses"),
                        },
                        Err(e) => log::warn!("executing trajectory unreadable: {e:?}"),
                    }
                    continue;
                }
                request = resets.async_receive_request() => {
                    match request {
                        Ok((id, r)) => {
                            let response = tokio::task::block_in_place(|| reset(&mut world, &r));
                            if response.success {
                                // A new terrain: no scoop in progress, an empty scoop.
                                robot.contact = new_contact(robot.contact.gains);
                                robot.arm.hold();
                                terrain_before = world.terrain_volume();
                                // The camera of a new terrain has its own small tilt.
                                warn_unsent("/tf_static", tf_static.async_publish(static_frames(&world, clock.now())).await);
                            }
                            respond(&resets, id, response).await;
                        }
                        Err(e) => log::warn!("reset request unreadable: {e:?}"),
                    }
                    continue;
                }
                _ = tokio::time::sleep_until(deadline.into()) => {
                    let at_pose = step(&mut clock, &mut robot, &platform, &mut world, &outputs, &arm_params, &mut terrain_before).await;
                    if clock.elapsed() + 1e-9 >= next_frame {
                        next_frame += camera_period;
                        camera.publish(&mut world, &params, clock.now()).await;
                        if at_pose {
                            publish_scoop_view(&mut world, &robot, &outputs, params.depth_encoding, clock.now()).await;
                        }
                    }
                    if last_report.0.elapsed() >= Duration::from_secs(10) {
                        let wall = last_report.0.elapsed().as_secs_f64();
                        log::info!("real-time factor achieved: {:.2}", (clock.elapsed() - last_report.1) / wall);
                        last_report = (std::time::Instant::now(), clock.elapsed());
                    }
                    continue;
                }
            };
            match command {
                Ok(command) => {
                    if let Err(e) = robot.arm.command(&platform, &command, period) {
                        log::warn!("joint command refused, holding still: {e}");
                    }
                }
                Err(e) => log::warn!("joint command unreadable, ignored: {e}"),
            }
        }
    }
    drop((
        camera,
        outputs,
        tf_static,
        resets,
        trajectories,
        forwards,
        executing,
    ));
    rt.finish().await;
    Ok(())
}

/// One control period: the arm moves, the terrain answers, the state goes
/// out; a scoop that ended is published as ground truth; at the
/// measurement pose the scoop camera sees the held contents.
#[allow(clippy::too_many_arguments)]
async fn step(
    clock: &mut SimClock,
    robot: &mut SimRobot,
    platform: &Platform,
    world: &mut SimWorld,
    outputs: &ArmOutputs,
    params: &scoop_sim_node::params::ArmParams,
    terrain_before: &mut f64,
) -> bool {
    clock.advance();
    let stamp = clock.now();
    let (state, ended) = tokio::task::block_in_place(|| robot.step(platform, world, clock.period));
    warn_unsent(
        "/clock",
        outputs.clock.async_publish(Clock { clock: stamp }).await,
    );
    outputs
        .publish_state(platform, &params.wrench_frame, &state, stamp)
        .await;
    if let Some(outcome) = ended {
        let lost = *terrain_before - world.terrain_volume();
        log::info!(
            "scoop ended {:?}{}: holds {:.1} cm^3, the terrain lost {:.1} cm^3, depth {:.1} mm, max force {:.1} N",
            outcome.status,
            if outcome.reason.is_empty() { String::new() } else { format!(" ({})", outcome.reason) },
            outcome.volume * 1e6,
            lost * 1e6,
            outcome.achieved_depth * 1e3,
            outcome.max_force
        );
        if outcome.status == scoop_core::ScoopStatus::Jammed {
            // What a real arm's safety system does when the blade jams; the
            // controller ends the scoop on it.
            let stop = StringMsg {
                data: outcome.reason.clone(),
            };
            warn_unsent(
                "protective stop",
                outputs.protective_stop.async_publish(stop).await,
            );
        }
        let truth = scoop_truth(&outcome, world, lost, stamp);
        warn_unsent("scoop truth", outputs.truth.async_publish(truth).await);
        // The terrain only changes in a scoop (and a reset): as the next finds it.
        *terrain_before = world.terrain_volume();
    }
    at_measurement_pose(
        platform,
        &state,
        params.measurement_position_tolerance,
        params.measurement_angle_tolerance_deg,
        params.still_speed,
    )
}

/// The held scoop as the camera measures it, for the volume node.
async fn publish_scoop_view(
    world: &mut SimWorld,
    robot: &SimRobot,
    outputs: &ArmOutputs,
    encoding: DepthEncoding,
    stamp: Time,
) {
    let view = tokio::task::block_in_place(|| world.scoop_view(robot.contact.held()));
    let k = world.camera().intrinsics;
    let (image, info) = scoop_depth_messages(&view, &k, stamp, encoding);
    warn_unsent(
        "scoop depth",
        outputs.scoop_depth.async_publish(image).await,
    );
    warn_unsent(
        "scoop camera info",
        outputs.scoop_info.async_publish(info).await,
    );
}
