//! scoop_perception_node: RGB-D frames in, the grid's patches out.
//!
//! Subscribes the camera as realsense2_camera publishes it (colour, aligned
//! depth, camera_info; rgb8/bgr8, 16UC1/32FC1) and takes the camera's pose
//! in the tray frame from /tf_static. Each `CaptureObservation` takes the
//! first good frame stamped after the request (plus `settle_s`, so the arm
//! has left the view), builds the tray map, crops the patch of every
//! (x, y, yaw) of the grid and publishes the PatchBatch and the tray map
//! as images
//! (heights 32FC1 and colour rgb8, tray frame, one pixel per map cell).
//! Within an episode a batch carries only the patches cropped again (over
//! ground the last scoop moved) on top of the observation before, unless
//! the request asks for every patch (`complete`: a reader missed one).
//! A bad frame is skipped with its reason logged; the node never stops
//! on one.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Parser;
use scoop_core::config::load_yaml_section;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig};
use scoop_msgs::msg::{EpisodeStatus, PatchBatch};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::srv::{CaptureObservation, CaptureObservationResponse};
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_perception::node_config::PerceptionNodeConfig;
use scoop_perception::observation::{check_frame, grid_poses, tray_map_images, TrayObserver};
use scoop_perception::PerceptionConfig;
use scoop_ros::names::{frames, services, topics};
use scoop_ros::runner::{next_request, respond, NodeRuntime, StaticPose};
use scoop_ros::{camera, qos};

#[derive(Parser, Debug)]
#[command(
    about = "Perception node: RGB-D frames to the action grid's patches (CaptureObservation)"
)]
struct Args {
    /// Folder with scoop.yaml, perception.yaml and loop.yaml.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, default_value = "/scoop")]
    namespace: String,
    #[arg(long, default_value = "perception")]
    name: String,
    /// Run on /clock (a simulator's time).
    #[arg(long)]
    use_sim_time: bool,
}

fn main() {
    scoop_ros::node_main(run(Args::parse()));
}

async fn run(args: Args) -> Result<()> {
    let dir = &args.config_dir;
    let perception = PerceptionConfig::load(&dir.join("perception.yaml"))?;
    let node_config: PerceptionNodeConfig =
        load_yaml_section(&dir.join("loop.yaml"), "perception")?;
    let params = ParamFile::load(&dir.join("scoop.yaml"))?;
    let fq_name = format!("{}/{}", args.namespace.trim_end_matches('/'), args.name);
    let scoop: ScoopConfig = params.get(&fq_name, "scoop")?;
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness)?;
    let mut observer = TrayObserver::new(perception, grid_poses(&grid), node_config.recrop);

    let mut rt = NodeRuntime::start(&args.namespace, &args.name, args.use_sim_time)?;
    let node = &mut rt.node;
    let colors = node.subscription::<Image>(topics::COLOR_IMAGE, qos::sensor_data_qos())?;
    let depths = node.subscription::<Image>(topics::DEPTH_IMAGE, qos::sensor_data_qos())?;
    let infos =
        node.subscription::<CameraInfo>(topics::COLOR_CAMERA_INFO, qos::sensor_data_qos())?;
    let statics = node.subscription::<TfMessage>(topics::TF_STATIC, qos::latched_qos())?;
    let episodes =
        node.subscription::<EpisodeStatus>(topics::EPISODE_STATUS, qos::latched_qos())?;
    let mut episode_id = String::new();
    // Latched, the latest only: a late reader takes it from the history
    // (7.4 MB); the model node spools what it needs of older ones.
    let patches_out = node.publisher::<PatchBatch>(topics::PATCHES, qos::latched_qos())?;
    let heights_out = node.publisher::<Image>(topics::TRAY_HEIGHT_MAP, qos::latched_qos())?;
    let colour_out = node.publisher::<Image>(topics::TRAY_COLOR_MAP, qos::latched_qos())?;
    let frame_out = (
        node.publisher::<Image>(topics::OBSERVATION_COLOR, qos::latched_qos())?,
        node.publisher::<Image>(topics::OBSERVATION_DEPTH, qos::latched_qos())?,
        node.publisher::<CameraInfo>(topics::OBSERVATION_CAMERA_INFO, qos::latched_qos())?,
    );
    let server = node.service_server::<CaptureObservation>(services::CAPTURE_OBSERVATION)?;
    log::info!(
        "{} patches of {}x{} per observation; CaptureObservation on {}",
        observer.poses().len(),
        perception.patch.rows,
        perception.patch.cols,
        services::CAPTURE_OBSERVATION
    );

    let mut camera_pose = StaticPose::new(statics, frames::TRAY, frames::CAMERA_COLOR_OPTICAL);
    // Why the last frame was skipped: a failed capture says it.
    let skipped = std::sync::Mutex::new(None::<String>);
    // The observation the observer's crops continue from: the next batch
    // need carry only what changed since it.
    let mut last_observation: Option<u64> = None;
    while let Some((id, request)) = next_request(&server, &rt.shutdown).await {
        if let Ok(mut s) = skipped.lock() {
            *s = None;
        }
        // Crops are kept within an episode: a new one may be on a new terrain.
        while let Ok(Some((status, _))) = episodes.take() {
            if !status.episode_id.is_empty() && status.episode_id != episode_id {
                log::info!(
                    "episode {:?}: every patch cropped afresh",
                    status.episode_id
                );
                episode_id = status.episode_id;
                observer.reset();
                last_observation = None;
            }
        }
        let skip = |why: String| {
            log::warn!("skipping a frame: {why}");
            if let Ok(mut s) = skipped.lock() {
                *s = Some(why);
            }
        };
        let requested = rt.clock.now().as_nanos();
        let after = requested + (node_config.settle_s * 1e9) as i64;
        let deadline = Duration::from_secs_f64(node_config.capture_timeout_s);
        let attempt = async {
            let pose = camera_pose.get(deadline).await?;
            loop {
                let (color, depth, info) =
                    camera::next_frame(&colors, &depths, &infos, after).await;
                let frame = match camera::frame_from_messages(&color, &depth, &info) {
                    Ok(f) => f,
                    Err(e) => {
                        skip(e.to_string());
                        continue;
                    }
                };
                if let Err(e) = check_frame(&frame, node_config.max_invalid_depth) {
                    skip(e.to_string());
                    continue;
                }
                return anyhow::Ok((frame, pose, color.header));
            }
        };
        let mut observed_frame = None;
        let response = match tokio::time::timeout(deadline, attempt).await {
            Ok(Ok((frame, pose, camera_header))) => {
                let stamp = camera_header.stamp;
                let started = std::time::Instant::now();
                let (observation, stats) =
                    tokio::task::block_in_place(|| observer.observe(&frame, &pose));
                let observed_s = started.elapsed().as_secs_f64();
                // The stamp names the observation: unique per frame, and
                // the same on the patches and the maps.
                let observation_id = stamp.as_nanos() as u64;
                let header = Header::new(stamp, frames::TRAY);
                let base = last_observation.filter(|_| !request.complete);
                let batch =
                    observation.batch(observer.poses(), header.clone(), observation_id, base);
                last_observation = Some(observation_id);
                let (heights, colour) = tray_map_images(&observation.map, header);
                let encoded_s = started.elapsed().as_secs_f64();
                // The patches first, so the model starts on them while the
                // maps go out; the planner reads the maps once it has the
                // reply, which follows all three.
                let sent = [
                    patches_out
                        .async_publish(batch)
                        .await
                        .map_err(|e| format!("{e:?}")),
                    heights_out
                        .async_publish(heights)
                        .await
                        .map_err(|e| format!("{e:?}")),
                    colour_out
                        .async_publish(colour)
                        .await
                        .map_err(|e| format!("{e:?}")),
                ];
                for e in sent.into_iter().filter_map(Result::err) {
                    log::warn!("observation {observation_id} not fully published: {e}");
                }
                log::info!(
                    "observation {observation_id}: {} patches, {} cropped from this frame; map and crops {:.0} ms, encoded {:.0} ms, published {:.0} ms",
                    stats.patches,
                    stats.cropped,
                    observed_s * 1e3,
                    (encoded_s - observed_s) * 1e3,
                    (started.elapsed().as_secs_f64() - encoded_s) * 1e3
                );
                observed_frame = Some((frame, camera_header));
                CaptureObservationResponse {
                    success: true,
                    message: String::new(),
                    observation_id,
                    stamp,
                }
            }
            Ok(Err(e)) => failure(format!("{e:#}")),
            Err(_) => failure(format!(
                "no good frame on {} stamped after the request within {:.1} s{}",
                topics::COLOR_IMAGE,
                node_config.capture_timeout_s,
                match skipped.lock().ok().and_then(|s| s.clone()) {
                    Some(why) => format!(" (the last one skipped: {why})"),
                    None => String::new(),
                }
            )),
        };
        if !response.success {
            log::warn!("capture failed: {}", response.message);
        }
        respond(&server, id, response).await;
        // After the reply, off the decision's path.
        if let Some((frame, header)) = observed_frame {
            let m = camera::frame_to_messages(&frame, header, camera::DepthEncoding::Metres);
            let sent = [
                frame_out
                    .0
                    .async_publish(m.color)
                    .await
                    .map_err(|e| format!("{e:?}")),
                frame_out
                    .1
                    .async_publish(m.depth)
                    .await
                    .map_err(|e| format!("{e:?}")),
                frame_out
                    .2
                    .async_publish(m.info)
                    .await
                    .map_err(|e| format!("{e:?}")),
            ];
            for e in sent.into_iter().filter_map(Result::err) {
                log::warn!("the observation's frame not fully published: {e}");
            }
        }
    }
    drop((
        server,
        episodes,
        colors,
        depths,
        infos,
        camera_pose,
        patches_out,
        heights_out,
        colour_out,
        frame_out,
    ));
    rt.finish().await;
    Ok(())
}

fn failure(message: String) -> CaptureObservationResponse {
    CaptureObservationResponse {
        success: false,
        message,
        observation_id: 0,
        stamp: Default::default(),
    }
}
