//! scoop_sim_node: the simulated tray as a RealSense camera sees it, on the
//! topics realsense2_camera uses, with the cell's fixed frames on
//! /tf_static and a service to start over on another terrain.
//!
//! Started from the repository root with no arguments it serves the default
//! terrain of config/sim_node.yaml beside the UIUC UR5e platform.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use scoop_controller::Platform;
use scoop_dataset::SimAssets;
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::srv::{ResetTerrain, ResetTerrainRequest, ResetTerrainResponse};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::names::{services, topics};
use scoop_ros::{qos, RosEnvironment, ShutdownSignal, SuiteNode};
use scoop_sim_node::messages::{camera_messages, static_transforms};
use scoop_sim_node::{SimNodeParams, SimWorld, TerrainChoice};

#[derive(Parser, Debug)]
#[command(about = "The simulated tray as a RealSense RGB-D camera over DDS, with terrain resets")]
struct Args {
    /// ROS 2 parameter file with this node's `sim_node` parameters.
    #[arg(long, default_value = "config/sim_node.yaml")]
    params: PathBuf,
    /// The simulator's configuration: materials, sim.yaml, terrains/.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    /// Platform file: where the arm's base stands in the tray frame.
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
    async fn publish(&self, world: &mut SimWorld, params: &SimNodeParams) {
        // Rendering takes ~15 ms on two threads: keep it off the async workers' queue.
        let frame = tokio::task::block_in_place(|| world.capture());
        let m = camera_messages(&frame, Time::now(), params.depth_encoding);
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
    let outcome = TerrainChoice::from_fields(
        &r.split,
        &r.name,
        r.dataset_seed,
        &r.recipe,
        &r.materials,
        r.seed,
    )
    .and_then(|choice| world.reset(&choice));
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

async fn run(args: Args) -> Result<()> {
    let fq_name = format!("{}/{}", args.namespace.trim_end_matches('/'), args.name);
    let params = SimNodeParams::load(&args.params, &fq_name)
        .with_context(|| format!("parameters of {fq_name} in {}", args.params.display()))?;
    let assets = SimAssets::load(&args.config_dir)
        .with_context(|| format!("simulator config in {}", args.config_dir.display()))?;
    let platform = Platform::load(&args.platform, &args.root)
        .with_context(|| format!("loading platform {}", args.platform.display()))?;
    let mut world =
        SimWorld::new(assets, &params.terrain.choice()?).context("building the start terrain")?;

    let env = RosEnvironment::from_env()?;
    let shutdown = ShutdownSignal::from_os_signals()?;
    let mut node = SuiteNode::new(&env, &args.namespace, &args.name)?;
    // RELIABLE, as realsense2_camera's default: reliable and best-effort
    // subscribers both match.
    let camera = Camera {
        color: node.publisher(topics::COLOR_IMAGE, qos::default_qos())?,
        depth: node.publisher(topics::DEPTH_IMAGE, qos::default_qos())?,
        color_info: node.publisher(topics::COLOR_CAMERA_INFO, qos::default_qos())?,
        depth_info: node.publisher(topics::DEPTH_CAMERA_INFO, qos::default_qos())?,
    };
    let tf_static = node.publisher::<TfMessage>(topics::TF_STATIC, qos::latched_qos())?;
    let resets = node.service_server::<ResetTerrain>(services::RESET_TERRAIN)?;
    let static_frames = |world: &SimWorld| static_transforms(world, &platform, Time::now());
    tf_static.async_publish(static_frames(&world)).await?;
    log::info!(
        "{}: {} on {} ({} Hz, depth {}), reset on {}",
        fq_name,
        world.terrain_name(),
        topics::COLOR_IMAGE,
        params.camera_rate_hz,
        params.depth_encoding.as_str(),
        services::RESET_TERRAIN
    );

    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / params.camera_rate_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = shutdown.requested() => break,
            _ = tick.tick() => camera.publish(&mut world, &params).await,
            request = resets.async_receive_request() => match request {
                Ok((id, r)) => {
                    let response = tokio::task::block_in_place(|| reset(&mut world, &r));
                    if response.success {
                        // The camera of a new terrain has its own small tilt.
                        if let Err(e) = tf_static.async_publish(static_frames(&world)).await {
                            log::warn!("/tf_static not republished: {e:?}");
                        }
                    }
                    if let Err(e) = resets.async_send_response(id, response).await {
                        log::warn!("reset response not sent: {e:?}");
                    }
                }
                Err(e) => log::warn!("reset request unreadable: {e:?}"),
            },
        }
    }
    drop((camera, tf_static, resets));
    node.shutdown().await;
    Ok(())
}
