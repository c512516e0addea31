//! scoop_volume_node: the MeasureVolume service.
//!
//! Measures what the scoop holds from the depth camera's image of it at
//! the measurement pose (`/scoop_camera/depth/image_raw` + camera_info;
//! 16UC1 or 32FC1), against the empty scoop recorded by `scoop volume
//! calibrate`, with the camera's pose from /tf_static. Each request takes
//! the first image stamped after it; a measurement that cannot be trusted
//! (too few scoop pixels, emptier than calibrated, another camera) is
//! answered with success false and the reason.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use scoop_core::config::load_yaml_section;
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::srv::{MeasureVolume, MeasureVolumeResponse};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_perception::node_config::VolumeNodeConfig;
use scoop_perception::volume::{measure_volume, EmptyScoop};
use scoop_ros::camera::{intrinsics_from_camera_info, next_image};
use scoop_ros::image::to_depth_m;
use scoop_ros::names::{frames, services, topics};
use scoop_ros::qos;
use scoop_ros::runner::{next_request, respond, NodeRuntime, StaticPose};

#[derive(Parser, Debug)]
#[command(
    about = "Volume node: the scoop's contents from depth at the measurement pose (MeasureVolume)"
)]
struct Args {
    /// The empty scoop, as `scoop volume calibrate` recorded it.
    #[arg(long, default_value = "out/empty_scoop.json")]
    calibration: PathBuf,
    /// Folder with loop.yaml.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    #[arg(long, default_value = "/scoop")]
    namespace: String,
    #[arg(long, default_value = "volume")]
    name: String,
    #[arg(long)]
    use_sim_time: bool,
}

fn main() {
    scoop_ros::node_main(run(Args::parse()));
}

async fn run(args: Args) -> Result<()> {
    let config: VolumeNodeConfig = load_yaml_section(&args.config_dir.join("loop.yaml"), "volume")?;
    let empty = EmptyScoop::load(&args.calibration)
        .with_context(|| format!("the empty-scoop calibration {}", args.calibration.display()))?;
    let mut rt = NodeRuntime::start(&args.namespace, &args.name, args.use_sim_time)?;
    let node = &mut rt.node;
    let images = node.subscription::<Image>(topics::SCOOP_DEPTH_IMAGE, qos::sensor_data_qos())?;
    let infos =
        node.subscription::<CameraInfo>(topics::SCOOP_DEPTH_CAMERA_INFO, qos::sensor_data_qos())?;
    let statics = node.subscription::<TfMessage>(topics::TF_STATIC, qos::latched_qos())?;
    let server = node.service_server::<MeasureVolume>(services::MEASURE_VOLUME)?;
    log::info!(
        "empty scoop of {} pixels from {}; MeasureVolume on {}",
        empty.pixels(),
        args.calibration.display(),
        services::MEASURE_VOLUME
    );
    let timeout = Duration::from_secs_f64(config.image_timeout_s);
    let mut camera_pose = StaticPose::new(statics, frames::TRAY, frames::CAMERA_COLOR_OPTICAL);
    while let Some((id, request)) = next_request(&server, &rt.shutdown).await {
        let after = rt.clock.now().as_nanos();
        let measured = async {
            let pose = camera_pose.get(timeout).await?;
            let (image, info) = next_image(&images, &infos, after).await;
            let k = intrinsics_from_camera_info(&info)?;
            let depth = to_depth_m(&image)?;
            measure_volume(&empty, &k, &pose, depth.as_raw(), &config.limits)
                .map_err(anyhow::Error::from)
        };
        let response = match tokio::time::timeout(timeout, measured).await {
            Ok(Ok(m)) => {
                log::info!(
                    "episode {:?} attempt {}: {:.1} cm^3 over {} pixels",
                    request.episode_id,
                    request.attempt,
                    m.volume_cm3,
                    m.pixels
                );
                MeasureVolumeResponse {
                    success: true,
                    message: String::new(),
                    volume_cm3: m.volume_cm3,
                }
            }
            Ok(Err(e)) => failed(format!("{e:#}")),
            Err(_) => failed(format!(
                "no scoop image on {} after the request within {:.1} s: is the arm at the measurement pose?",
                topics::SCOOP_DEPTH_IMAGE,
                config.image_timeout_s
            )),
        };
        if !response.success {
            log::warn!("measurement failed: {}", response.message);
        }
        respond(&server, id, response).await;
    }
    drop((server, images, infos, camera_pose));
    rt.finish().await;
    Ok(())
}

fn failed(message: String) -> MeasureVolumeResponse {
    MeasureVolumeResponse {
        success: false,
        message,
        volume_cm3: 0.0,
    }
}
