//! `scoop execute`: plan one grid action on a platform and send it to the
//! controller node as an ExecuteScoop goal, printing feedback and result
//! (what the planner node will do for every attempt). The surface under the
//! action comes from the command line, the platform's nominal surface, or
//! the camera (`--surface-from-camera`: one RGB-D frame and /tf_static
//! through the perception library). Against the simulator it also prints
//! the simulator's ground truth of the scoop (/sim/scoop_truth).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use scoop_controller::{interfaces, Platform};
use scoop_msgs::action::{ExecuteScoop, ExecuteScoopGoal};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::msg::ScoopTruth;
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::names::{actions, frames, topics};
use scoop_ros::{convert, qos, RosEnvironment, ShutdownSignal, SuiteNode};

use crate::ConfigArgs;

#[derive(clap::Args, Debug)]
pub struct ExecuteArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Platform file: the trajectory is planned for this arm and placement.
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Grid index of the action (`scoop grid` lists them).
    #[arg(long)]
    index: usize,
    /// Surface height under the action's start point, tray frame (m);
    /// default: the platform's nominal surface.
    #[arg(long, conflicts_with = "surface_from_camera")]
    surface: Option<f64>,
    /// Measure the surface under the action from the camera topics (one
    /// colour + aligned depth frame, camera_info, the camera's pose on
    /// /tf_static), as the planner will.
    #[arg(long)]
    surface_from_camera: bool,
    /// Perception parameters for --surface-from-camera.
    #[arg(long, default_value = "config/perception.yaml")]
    perception: PathBuf,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
    /// ExecuteScoop action name.
    #[arg(long, default_value = actions::EXECUTE_SCOOP)]
    action: String,
}

pub fn execute(args: ExecuteArgs) -> Result<()> {
    let (scoop, grid) = args.config.load()?;
    let platform = Platform::load(&args.platform, std::path::Path::new("."))?;
    let action = grid.action(args.index).with_context(|| {
        format!(
            "--index {}: the grid has {} actions",
            args.index,
            grid.len()
        )
    })?;
    let perception = scoop_perception::PerceptionConfig::load(&args.perception)
        .with_context(|| format!("--perception {}", args.perception.display()))?;
    crate::runtime()?.block_on(async move {
        let env = RosEnvironment::from_env()?;
        let mut node = SuiteNode::new(&env, "/scoop", &format!("execute_{}", std::process::id()))?;
        let client = node.action_client::<ExecuteScoop>(&args.action)?;
        let truths = node.subscription::<ScoopTruth>(topics::SCOOP_TRUTH, qos::latched_qos())?;
        let shutdown = ShutdownSignal::from_os_signals()?;
        let limit = Duration::from_secs_f64(args.timeout.max(0.0));
        let surface = match (args.surface, args.surface_from_camera) {
            (Some(z), _) => z,
            (None, false) => platform.config.nominal_surface,
            (None, true) => {
                let map = tokio::time::timeout(limit, camera_heightmap(&mut node, &perception))
                    .await
                    .map_err(|_| anyhow::anyhow!("no camera frame within {limit:?}: is a camera (or scoop_sim_node) publishing on this ROS domain?"))??;
                let z = scoop_perception::start_height(&map, action.x, action.y);
                println!("surface under ({:.3}, {:.3}) from the camera: {:.4} m", action.x, action.y, z);
                z
            }
        };
        let planned = platform
            .timed_trajectory(&action, surface, &scoop.trajectory)
            .with_context(|| {
                format!(
                    "action {} is not feasible on {}",
                    args.index, platform.config.name
                )
            })?;
        println!(
            "action {}: x {:.3} y {:.3} yaw {:.0} deg depth {:.3} m, {} poses over {:.1} s on {}",
            args.index,
            action.x,
            action.y,
            action.yaw.to_degrees(),
            action.depth,
            planned.poses.len(),
            planned.duration(),
            platform.config.name
        );
        let goal = ExecuteScoopGoal {
            trajectory: interfaces::trajectory_msg(
                &planned,
                &convert::action_to_msg(&action),
                Header::new(Time::now(), frames::TRAY),
            ),
        };
        // What the simulator said of earlier scoops (latched) is not this one's.
        let run = async {
            node.wait_for_action_server(&client).await;
            while let Ok(Some(_)) = truths.take() {}
            let mut last_decile = -1;
            scoop_ros::runner::run_action(&node, &client, goal, |f| {
                let decile = (f.progress * 10.0).floor() as i32;
                if decile > last_decile {
                    last_decile = decile;
                    let p = f.tip_pose.position;
                    println!("  {:3.0} %  force {:5.1} N  tip ({:.3}, {:.3}, {:.3}) m", 100.0 * f.progress, f.force, p.x, p.y, p.z);
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))
        };
        let outcome = tokio::select! {
            r = run => r,
            _ = shutdown.requested() => Err(anyhow::anyhow!("interrupted")),
            _ = tokio::time::sleep(limit) => Err(anyhow::anyhow!("no result within {limit:?}: is scoop_controller running on this ROS domain?")),
        };
        // Against the simulator: its ground truth of the scoop (published
        // when the scoop left the soil, before the arm reached the measurement pose).
        let truth = match &outcome {
            Ok(_) => tokio::time::timeout(Duration::from_secs(1), async {
                loop {
                    match truths.take() {
                        Ok(Some((t, _))) => break Some(t),
                        _ => tokio::time::sleep(Duration::from_millis(20)).await,
                    }
                }
            })
            .await
            .ok()
            .flatten(),
            Err(_) => None,
        };
        drop((client, truths));
        node.shutdown().await;
        let r = outcome?;
        println!("status {}: {} (max force {:.1} N, depth reached {:.1} mm)", r.status, r.reason, r.max_force, 1e3 * r.achieved_depth);
        if let Some(t) = truth {
            let held: Vec<String> = t
                .materials
                .iter()
                .zip(&t.contents_cm3)
                .filter(|(_, v)| **v > 0.0)
                .map(|(m, v)| format!("{v:.1} cm^3 {m}"))
                .collect();
            println!(
                "simulator ({}): the scoop holds {:.1} cm^3{}; the terrain lost {:.1} cm^3; {}depth {:.1} mm below the entry surface, max contact force {:.1} N",
                t.terrain_name,
                t.volume_cm3,
                if held.is_empty() { String::new() } else { format!(" ({})", held.join(", ")) },
                // Rounded first: -1e-10 would print as -0.0.
                (t.terrain_lost_cm3 * 10.0).round() / 10.0 + 0.0,
                if t.reason.is_empty() { String::new() } else { format!("{}; ", t.reason) },
                1e3 * t.achieved_depth,
                t.max_force
            );
        }
        anyhow::ensure!(r.status == scoop_msgs::msg::scoop_status::SUCCEEDED, "the scoop did not succeed");
        Ok(())
    })
}

/// The tray height map from the next camera frame: colour, aligned depth
/// and camera_info with one stamp, the camera's pose from /tf_static.
async fn camera_heightmap(
    node: &mut SuiteNode,
    perception: &scoop_perception::PerceptionConfig,
) -> Result<scoop_perception::TrayHeightmap> {
    let colors = node.subscription::<Image>(topics::COLOR_IMAGE, qos::sensor_data_qos())?;
    let depths = node.subscription::<Image>(topics::DEPTH_IMAGE, qos::sensor_data_qos())?;
    let infos =
        node.subscription::<CameraInfo>(topics::COLOR_CAMERA_INFO, qos::sensor_data_qos())?;
    let statics = node.subscription::<TfMessage>(topics::TF_STATIC, qos::latched_qos())?;
    let camera = loop {
        let (m, _) = statics
            .async_take()
            .await
            .map_err(|e| anyhow::anyhow!("/tf_static: {e:?}"))?;
        if let Some(t) = m.transforms.iter().find(|t| {
            t.header.frame_id == frames::TRAY && t.child_frame_id == frames::CAMERA_COLOR_OPTICAL
        }) {
            break convert::transform_from_msg(t)?;
        }
    };
    let (color, depth, info) = scoop_ros::camera::next_frame(&colors, &depths, &infos, 0).await;
    let frame = scoop_ros::camera::frame_from_messages(&color, &depth, &info)?;
    Ok(scoop_perception::TrayHeightmap::from_rgbd(
        &frame,
        &camera,
        &perception.heightmap,
    ))
}

/// `scoop sim reset`: the simulator node's /sim/reset_terrain service.
pub fn reset_terrain(request: scoop_msgs::srv::ResetTerrainRequest, timeout: f64) -> Result<()> {
    crate::runtime()?.block_on(async move {
        let env = RosEnvironment::from_env()?;
        let mut node =
            SuiteNode::new(&env, "/scoop", &format!("sim_reset_{}", std::process::id()))?;
        let client = node.service_client::<scoop_msgs::srv::ResetTerrain>(
            scoop_ros::names::services::RESET_TERRAIN,
        )?;
        let limit = Duration::from_secs_f64(timeout.max(0.0));
        let call = async {
            node.wait_for_service(&client).await;
            let id = client
                .async_send_request(request)
                .await
                .map_err(|e| anyhow::anyhow!("sending the request: {e:?}"))?;
            client
                .async_receive_response(id)
                .await
                .map_err(|e| anyhow::anyhow!("response: {e:?}"))
        };
        let outcome = tokio::time::timeout(limit, call).await.map_err(|_| {
            anyhow::anyhow!(
                "no response within {limit:?}: is scoop_sim_node running on this ROS domain?"
            )
        });
        drop(client);
        node.shutdown().await;
        let response = outcome??;
        anyhow::ensure!(
            response.success,
            "the simulator refused: {} (it keeps {})",
            response.message,
            response.terrain_name
        );
        println!("the simulator is on {}", response.terrain_name);
        Ok(())
    })
}
