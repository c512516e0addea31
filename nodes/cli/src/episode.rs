//! `scoop episode`: run one adaptive episode through the planner node
//! (RunEpisode), following its feedback and printing the per-attempt
//! table; `scoop volume calibrate`: move the arm to the measurement pose
//! with the scoop empty and record what the depth camera sees of it, for
//! the volume node.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use futures::StreamExt;
use scoop_controller::platform::CommandInterface;
use scoop_controller::{interfaces, Platform};
use scoop_core::ScoopRecord;
use scoop_msgs::action::{RunEpisode, RunEpisodeGoal};
use scoop_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use scoop_msgs::std_msgs::{Float64MultiArray, Header};
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_perception::volume::EmptyScoop;
use scoop_planner::episode::attempts_markdown;
use scoop_ros::camera::intrinsics_from_camera_info;
use scoop_ros::image::to_depth_m;
use scoop_ros::names::{actions, topics};
use scoop_ros::{convert, qos, RosEnvironment, ShutdownSignal, SuiteNode};

#[derive(clap::Args, Debug)]
pub struct EpisodeArgs {
    /// Episode id (a new id starts the model's support set empty); default
    /// episode-<unix time>.
    #[arg(long)]
    episode_id: Option<String>,
    /// Success threshold B (cm^3).
    #[arg(long)]
    threshold: f64,
    /// Budget of attempts (0: the planner's configured one).
    #[arg(long, default_value_t = 0)]
    max_attempts: u32,
    /// ucb, greedy, reach, volmax or random (default: the planner's configured one).
    #[arg(long, default_value = "")]
    policy: String,
    /// UCB's gamma (default: the planner's configured one).
    #[arg(long)]
    gamma: Option<f64>,
    /// Also write the per-attempt table here (Markdown).
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 900.0)]
    timeout: f64,
}

pub fn episode(args: EpisodeArgs) -> Result<()> {
    anyhow::ensure!(
        args.threshold.is_finite() && args.threshold > 0.0,
        "--threshold {}: must be positive",
        args.threshold
    );
    let episode_id = args.episode_id.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        format!("episode-{secs}")
    });
    crate::runtime()?.block_on(async move {
        let env = RosEnvironment::from_env()?;
        let mut node = SuiteNode::new(&env, "/scoop", &format!("episode_{}", std::process::id()))?;
        let client = node.action_client::<RunEpisode>(actions::RUN_EPISODE)?;
        let shutdown = ShutdownSignal::from_os_signals()?;
        let goal = RunEpisodeGoal {
            episode_id: episode_id.clone(),
            threshold_cm3: args.threshold,
            max_attempts: args.max_attempts,
            policy: args.policy.clone(),
            ucb_gamma: args.gamma.unwrap_or(-1.0),
        };
        let limit = Duration::from_secs_f64(args.timeout.max(0.0));
        println!("episode {episode_id}: B = {:.1} cm^3", args.threshold);
        let run = scoop_ros::runner::run_action(&node, &client, goal, |f| {
            let r = &f.last_result;
            let a = &r.action;
            println!(
                "  attempt {:2}: x {:.2} y {:.2} yaw {:3.0} deg depth {:.3} m {}  predicted {:6.1} +- {:5.1}  measured {:6.1} cm^3  {}",
                r.attempt, a.x, a.y, a.yaw.to_degrees(), a.depth,
                if a.stiffness == 0 { "soft" } else { "hard" },
                r.predicted_mean_cm3, r.predicted_std_cm3, r.volume_cm3, r.reason
            );
        });
        let outcome = tokio::select! {
            r = run => r.map_err(|e| anyhow::anyhow!("{e} (the planner's log says why)")),
            _ = shutdown.requested() => Err(anyhow::anyhow!("interrupted")),
            _ = tokio::time::sleep(limit) => Err(anyhow::anyhow!("no result within {limit:?}: are the suite's nodes running on this ROS domain?")),
        };
        drop(client);
        node.shutdown().await;
        let r = outcome?;
        let records: Vec<ScoopRecord> = r
            .results
            .iter()
            .filter_map(|m| convert::record_from_msg(m).ok())
            .collect();
        let table = attempts_markdown(&records);
        println!("\n{table}\n{}: {}", if r.success { "success" } else { "failure" }, r.message);
        if let Some(path) = &args.summary {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)?;
            }
            std::fs::write(
                path,
                format!("# Episode {episode_id}\n\nB = {:.1} cm^3: {}\n\n{table}", args.threshold, r.message),
            )
            .with_context(|| format!("writing {}", path.display()))?;
        }
        anyhow::ensure!(r.success, "the episode did not reach B");
        Ok(())
    })
}

#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    /// Platform file: the arm, its command interface, the measurement pose.
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Where the empty scoop goes (the volume node's --calibration).
    #[arg(long, default_value = "out/empty_scoop.json")]
    out: PathBuf,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 120.0)]
    timeout: f64,
}

/// Moves the arm (the scoop must be empty) to the measurement pose through the
/// platform's command interface, then records the scoop camera's image.
pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    let platform = Platform::load(&args.platform, std::path::Path::new("."))?;
    crate::runtime()?.block_on(async move {
        let env = RosEnvironment::from_env()?;
        let mut node = SuiteNode::new(&env, "/scoop", &format!("volume_calibrate_{}", std::process::id()))?;
        let c = &platform.config.controller;
        let states = node.subscription::<JointState>(&c.joint_states_topic, qos::sensor_data_qos())?;
        let images = node.subscription::<Image>(topics::SCOOP_DEPTH_IMAGE, qos::sensor_data_qos())?;
        let infos = node.subscription::<CameraInfo>(topics::SCOOP_DEPTH_CAMERA_INFO, qos::sensor_data_qos())?;
        let trajectory = node.publisher::<JointTrajectory>(c.command_topic(), qos::default_qos())?;
        let forward = node.publisher::<Float64MultiArray>(c.command_topic(), qos::default_qos())?;
        let limit = Duration::from_secs_f64(args.timeout.max(0.0));
        let work = async {
            let joints = |m: &JointState| interfaces::joints_in_order(&platform, m).ok();
            let stream = states.async_stream();
            futures::pin_mut!(stream);
            let mut q = loop {
                if let Some(Ok((m, _))) = stream.next().await {
                    if let Some(q) = joints(&m) {
                        break q;
                    }
                }
            };
            let route = platform
                .route_to_measurement(&q)
                .map_err(|e| anyhow::anyhow!("{}: {e}", platform.config.name))?;
            println!("moving {} to the measurement pose ({} waypoints)", platform.config.name, route.len());
            let period = 1.0 / c.rate_hz;
            let mut ticker = tokio::time::interval(Duration::from_secs_f64(period));
            for target in route.iter().skip(1) {
                let time = platform.joint_move_time(&q, target).max(period);
                let steps = (time / period).ceil() as usize;
                let from = q.clone();
                for s in 1..=steps {
                    ticker.tick().await;
                    let f = s as f64 / steps as f64;
                    q = from.iter().zip(target).map(|(a, b)| a + (b - a) * f).collect();
                    let sent = match c.command_interface {
                        CommandInterface::JointTrajectory => trajectory
                            .async_publish(interfaces::trajectory_command(&platform, &q, Header::default()))
                            .await
                            .map_err(|e| format!("{e:?}")),
                        CommandInterface::ForwardPosition => forward
                            .async_publish(interfaces::forward_command(&q))
                            .await
                            .map_err(|e| format!("{e:?}")),
                    };
                    if let Err(e) = sent {
                        anyhow::bail!("joint command not sent: {e}");
                    }
                }
            }
            // Settled: the arm's own state is at the target and still.
            let arrived = std::time::Instant::now();
            let target = route.last().cloned().unwrap_or(q);
            loop {
                if let Some(Ok((m, _))) = stream.next().await {
                    if let Some(now) = joints(&m) {
                        let err = now.iter().zip(&target).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                        if err < 1e-3 && m.velocity.iter().all(|v| v.abs() < 0.01) {
                            break;
                        }
                    }
                }
            }
            log::info!("at the measurement pose after {:.1} s", arrived.elapsed().as_secs_f64());
            let (images, infos) = (images.async_stream(), infos.async_stream());
            futures::pin_mut!(images, infos);
            let mut info = None;
            let image = loop {
                tokio::select! {
                    Some(Ok((m, _))) = infos.next() => info = Some(m),
                    Some(Ok((m, _))) = images.next() => {
                        // The camera sees the scoop only at the measurement
                        // pose: any image now is of the settled, empty scoop.
                        if info.is_some() {
                            break m;
                        }
                    }
                }
            };
            let info = info.expect("checked above");
            let k = intrinsics_from_camera_info(&info)?;
            let depth = to_depth_m(&image)?;
            let empty = EmptyScoop::new(&k, depth.as_raw())?;
            empty.save(&args.out)?;
            println!("empty scoop: {} pixels, written to {}", empty.pixels(), args.out.display());
            anyhow::Ok(())
        };
        let outcome = tokio::time::timeout(limit, work)
            .await
            .map_err(|_| anyhow::anyhow!("not calibrated within {limit:?}: is the arm (or scoop_sim_node) up on this ROS domain?"));
        drop((states, images, infos, trajectory, forward));
        node.shutdown().await;
        outcome?
    })
}
