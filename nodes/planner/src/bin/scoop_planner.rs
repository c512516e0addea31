//! scoop_planner: the RunEpisode action server, the suite's episode driver.
//!
//! Runs `scoop_planner::run_episode` with every step over DDS: capture
//! (CaptureObservation, then the tray's height map on
//! /scoop/tray_map/height), predictions (/scoop/predictions, waited for
//! until they cover the episode's results), the trajectory of the
//! best-scoring feasible action (ExecuteScoop, announced on
//! /scoop/chosen_action, /scoop/trajectory and an rviz arrow on
//! /scoop/markers), the measurement (MeasureVolume) and the result
//! (/scoop/result, latched with the episode's history, so a restarted
//! model node catches up). After every attempt: RunEpisode feedback, the
//! score map over the tray on /scoop/score_map (and as a PNG with
//! `--out-dir`). One episode at a time; a cancel stops it between steps.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use futures::{FutureExt, StreamExt};
use ros2_client::action::{ActionClient, AsyncActionServer, GoalEndStatus};
use ros2_client::service::Client;
use ros2_client::Publisher;
use scoop_controller::{interfaces, Platform};
use scoop_core::config::load_yaml_section;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig, ScoopRecord, ScoopStatus};
use scoop_msgs::action::{
    ExecuteScoop, ExecuteScoopFeedback, ExecuteScoopGoal, ExecuteScoopResult, RunEpisode,
    RunEpisodeFeedback, RunEpisodeGoal, RunEpisodeResult,
};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use scoop_msgs::msg::{EpisodeStatus, ScoopAction, ScoopPredictions, ScoopResult, ScoopTrajectory};
use scoop_msgs::sensor_msgs::{Image, JointState};
use scoop_msgs::srv::{
    CaptureObservation, CaptureObservationRequest, CaptureObservationResponse, MeasureVolume,
    MeasureVolumeRequest, MeasureVolumeResponse,
};
use scoop_msgs::std_msgs::{ColorRgba, Header};
use scoop_msgs::visualization_msgs::Marker;
use scoop_perception::observation::heightmap_from_image;
use scoop_perception::PerceptionConfig;
use scoop_planner::episode::{
    attempts_markdown, timings_markdown, AttemptReport, Observed, Predicted,
};
use scoop_planner::{
    run_episode, EpisodeGoal, LoopError, PlannedScoop, PlannerConfig, Policy, ScoopLoop,
};
use scoop_ros::clock::SuiteClock;
use scoop_ros::names::{actions, frames, services, topics};
use scoop_ros::runner::{call, next_goal, send_result, NodeRuntime};
use scoop_ros::{convert, qos, SuiteNode};
use tokio::sync::watch;

#[derive(Parser, Debug)]
#[command(
    about = "Planner node: RunEpisode, adaptive scooping by UCB / greedy / Vol-Max / random over the action grid"
)]
struct Args {
    /// Platform file: the arm the feasibility check plans for.
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// Directory the platform's URDF path is relative to (the repository root).
    #[arg(long, default_value = ".")]
    root: PathBuf,
    /// Folder with scoop.yaml, perception.yaml and loop.yaml.
    #[arg(long, default_value = "config")]
    config_dir: PathBuf,
    /// Where each episode's score maps (PNG) and summary go, per episode id.
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// s an ExecuteScoop may take.
    #[arg(long, default_value_t = 120.0)]
    execute_timeout: f64,
    /// s a CaptureObservation or MeasureVolume may take.
    #[arg(long, default_value_t = 60.0)]
    service_timeout: f64,
    #[arg(long, default_value = "/scoop")]
    namespace: String,
    #[arg(long, default_value = "planner")]
    name: String,
    #[arg(long)]
    use_sim_time: bool,
}

fn main() {
    scoop_ros::node_main(run(Args::parse()));
}

/// The planner's endpoints.
struct Wire {
    capture: Client<CaptureObservationRequest, CaptureObservationResponse>,
    measure: Client<MeasureVolumeRequest, MeasureVolumeResponse>,
    execute: ActionClient<ExecuteScoopGoal, ExecuteScoopResult, ExecuteScoopFeedback>,
    heights: watch::Receiver<Option<Image>>,
    joints: watch::Receiver<Option<JointState>>,
    predictions: watch::Receiver<Option<ScoopPredictions>>,
    results: Publisher<ScoopResult>,
    status: Publisher<EpisodeStatus>,
    chosen: Publisher<ScoopAction>,
    trajectory: Publisher<ScoopTrajectory>,
    scores: Publisher<Image>,
    markers: Publisher<Marker>,
}

/// One episode's ScoopLoop over DDS.
struct DdsLoop<'a> {
    node: &'a SuiteNode,
    wire: &'a mut Wire,
    clock: &'a SuiteClock,
    server: &'a AsyncActionServer<RunEpisodeGoal, RunEpisodeResult, RunEpisodeFeedback>,
    handle: ros2_client::action::ExecutingGoalHandle<RunEpisodeGoal>,
    goal: EpisodeGoal,
    cell: f64,
    grid: &'a ActionGrid,
    platform: &'a Platform,
    args: &'a Args,
    config: &'a PlannerConfig,
    attempt: u32,
    best: f64,
}

impl DdsLoop<'_> {
    async fn status(&self, state: u8, message: impl Into<String>) {
        let s = EpisodeStatus {
            header: Header::new(self.clock.now(), frames::TRAY),
            episode_id: self.goal.episode_id.clone(),
            state,
            attempt: self.attempt,
            max_attempts: self.goal.max_attempts,
            threshold_cm3: self.goal.threshold_cm3,
            best_volume_cm3: self.best,
            message: message.into(),
        };
        warn_unsent("episode status", self.wire.status.async_publish(s).await);
    }

    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.args.service_timeout)
    }
}

fn warn_unsent<E: std::fmt::Debug>(what: &str, r: Result<(), E>) {
    if let Err(e) = r {
        log::warn!("{what} not published: {e:?}");
    }
}

impl ScoopLoop for DdsLoop<'_> {
    async fn start(&mut self, _goal: &EpisodeGoal) -> Result<(), LoopError> {
        // The model node starts an empty support set on a new episode id.
        self.status(EpisodeStatus::STATE_IDLE, "starting").await;
        Ok(())
    }

    async fn capture(&mut self, attempt: u32, complete: bool) -> Result<Observed, LoopError> {
        self.attempt = attempt;
        self.status(EpisodeStatus::STATE_CAPTURING, "capturing")
            .await;
        let requested = self.clock.now().as_nanos();
        let r = call(
            self.node,
            &self.wire.capture,
            CaptureObservationRequest {
                complete,
                ..Default::default()
            },
            self.timeout(),
            services::CAPTURE_OBSERVATION,
        )
        .await
        .map_err(|e| LoopError::step("capture", e))?;
        if !r.success {
            return Err(LoopError::step("capture", r.message));
        }
        // The height map of that frame (same stamp), published just before the reply.
        let stamp = r.stamp.as_nanos();
        let limit = self.timeout();
        let image = wait_for(&mut self.wire.heights, limit, |m| {
            m.header.stamp.as_nanos() == stamp
        })
        .await
        .ok_or_else(|| {
            LoopError::step(
                "capture",
                format!(
                    "no height map stamped {stamp} on {}",
                    topics::TRAY_HEIGHT_MAP
                ),
            )
        })?;
        let map =
            heightmap_from_image(&image, self.cell).map_err(|e| LoopError::step("capture", e))?;
        Ok(Observed {
            observation_id: r.observation_id,
            map,
            // On the suite's clock (the simulator's, which runs at wall speed).
            frame_s: ((stamp - requested) as f64 * 1e-9).max(0.0),
        })
    }

    async fn predict(
        &mut self,
        episode_id: &str,
        observation_id: u64,
        support_size: usize,
    ) -> Result<Option<Predicted>, LoopError> {
        self.status(EpisodeStatus::STATE_PREDICTING, "waiting for predictions")
            .await;
        let wait = Duration::from_secs_f64(self.config.prediction_timeout_s);
        let p = wait_for(&mut self.wire.predictions, wait, |p| {
            p.observation_id == observation_id
                && p.episode_id == episode_id
                && p.support_size as usize == support_size
        })
        .await;
        Ok(p.map(|p| Predicted {
            mean: p.mean,
            std: p.std,
        }))
    }

    async fn arm_joints(&mut self) -> Result<Option<Vec<f64>>, LoopError> {
        let latest = self.wire.joints.borrow().clone();
        Ok(latest.and_then(|m| interfaces::joints_in_order(self.platform, &m).ok()))
    }

    async fn execute(
        &mut self,
        planned: &PlannedScoop,
    ) -> Result<(ScoopStatus, String), LoopError> {
        self.status(
            EpisodeStatus::STATE_EXECUTING,
            format!("executing action {}", planned.index),
        )
        .await;
        let header = Header::new(self.clock.now(), frames::TRAY);
        let action = convert::action_to_msg(&planned.action);
        let trajectory = interfaces::trajectory_msg(&planned.trajectory, &action, header.clone());
        warn_unsent(
            "chosen action",
            self.wire.chosen.async_publish(action).await,
        );
        warn_unsent(
            "trajectory",
            self.wire.trajectory.async_publish(trajectory.clone()).await,
        );
        warn_unsent(
            "marker",
            self.wire
                .markers
                .async_publish(arrow(planned, header))
                .await,
        );
        let goal = ExecuteScoopGoal { trajectory };
        let limit = Duration::from_secs_f64(self.args.execute_timeout);
        let run = async {
            self.node.wait_for_action_server(&self.wire.execute).await;
            let (goal_id, response) = self
                .wire
                .execute
                .async_send_goal(goal)
                .await
                .map_err(|e| format!("sending the goal: {e:?}"))?;
            if !response.accepted {
                return Ok::<_, String>((
                    ScoopStatus::Aborted,
                    "the controller rejected the goal".to_string(),
                ));
            }
            let (_, r) = self
                .wire
                .execute
                .async_request_result(goal_id)
                .await
                .map_err(|e| format!("result: {e:?}"))?;
            let status = ScoopStatus::from_code(r.status).unwrap_or(ScoopStatus::Aborted);
            Ok((status, r.reason))
        };
        match tokio::time::timeout(limit, run).await {
            Ok(Ok(r)) => Ok(r),
            Ok(Err(e)) => Err(LoopError::step("execute", e)),
            Err(_) => Ok((
                ScoopStatus::Timeout,
                format!("no result from {} within {limit:?}", actions::EXECUTE_SCOOP),
            )),
        }
    }

    async fn measure(
        &mut self,
        episode_id: &str,
        attempt: u32,
    ) -> Result<Result<f64, String>, LoopError> {
        self.status(EpisodeStatus::STATE_MEASURING, "measuring")
            .await;
        let r = call(
            self.node,
            &self.wire.measure,
            MeasureVolumeRequest {
                episode_id: episode_id.to_string(),
                attempt,
            },
            self.timeout(),
            services::MEASURE_VOLUME,
        )
        .await
        .map_err(|e| LoopError::step("measure", e))?;
        Ok(if r.success {
            Ok(r.volume_cm3)
        } else {
            Err(r.message)
        })
    }

    async fn record(&mut self, record: &ScoopRecord) -> Result<(), LoopError> {
        self.best = self.best.max(record.volume_cm3);
        let msg = convert::record_to_msg(record, Header::new(self.clock.now(), frames::TRAY));
        self.wire
            .results
            .async_publish(msg)
            .await
            .map_err(|e| LoopError::step("record", format!("{e:?}")))
    }

    async fn attempted(&mut self, report: &AttemptReport<'_>) {
        let r = report.record;
        log::info!(
            "attempt {}: decided in {:.0} ms from the frame ({:.0} ms after the request; capture {:.0}, predict {:.0}, plan {:.0} over {} checks; passed over: {})",
            r.attempt,
            1e3 * report.timings.decision_s(),
            1e3 * report.timings.frame_s,
            1e3 * report.timings.capture_s,
            1e3 * report.timings.predict_s,
            1e3 * report.timings.plan_s,
            report.timings.plan_checks,
            report.timings.refusals
        );
        log::info!(
            "attempt {}: action {:?} predicted {:.1} +- {:.1}, measured {:.1} cm^3 ({:?}{}{})",
            r.attempt,
            r.action.grid_index,
            r.predicted_mean_cm3,
            r.predicted_std_cm3,
            r.volume_cm3,
            r.status,
            if r.reason.is_empty() { "" } else { ": " },
            r.reason
        );
        let map = report.score_map(self.grid);
        if let Some(dir) = &self.args.out_dir {
            let dir = dir.join(&self.goal.episode_id);
            let path = dir.join(format!("score_map_{:02}.png", r.attempt));
            if let Err(e) = std::fs::create_dir_all(&dir)
                .map_err(|e| e.to_string())
                .and_then(|_| map.save_png(&path).map_err(|e| e.to_string()))
            {
                log::warn!("{}: {e}", path.display());
            }
        }
        let image = Image {
            header: Header::new(self.clock.now(), frames::TRAY),
            height: map.height,
            width: map.width,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: map.width * 3,
            data: map.rgb,
        };
        warn_unsent("score map", self.wire.scores.async_publish(image).await);
        let feedback = RunEpisodeFeedback {
            status: EpisodeStatus {
                header: Header::new(self.clock.now(), frames::TRAY),
                episode_id: self.goal.episode_id.clone(),
                state: EpisodeStatus::STATE_PLANNING,
                attempt: r.attempt,
                max_attempts: self.goal.max_attempts,
                threshold_cm3: self.goal.threshold_cm3,
                best_volume_cm3: self.best,
                message: format!("attempt {} done", r.attempt),
            },
            last_result: convert::record_to_msg(r, Header::new(self.clock.now(), frames::TRAY)),
        };
        if let Err(e) = self
            .server
            .publish_feedback(self.handle.clone(), feedback)
            .await
        {
            log::warn!("feedback not sent: {e:?}");
        }
    }
}

/// An rviz arrow along the chosen scoop's drag, from its start point.
fn arrow(planned: &PlannedScoop, header: Header) -> Marker {
    let a = &planned.action;
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, a.yaw);
    Marker {
        header,
        ns: "chosen_scoop".into(),
        id: 0,
        marker_type: Marker::ARROW,
        action: Marker::ADD,
        pose: Pose {
            position: Point {
                x: a.x,
                y: a.y,
                z: planned.surface_z + 0.01,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
        scale: Vector3 {
            x: 0.06,
            y: 0.01,
            z: 0.01,
        },
        color: ColorRgba {
            r: 1.0,
            g: 0.2,
            b: 0.1,
            a: 1.0,
        },
        ..Default::default()
    }
}

/// The first value of `rx` (the current one included) that `want`s,
/// within `limit`.
async fn wait_for<T: Clone>(
    rx: &mut watch::Receiver<Option<T>>,
    limit: Duration,
    want: impl Fn(&T) -> bool,
) -> Option<T> {
    tokio::time::timeout(limit, async {
        loop {
            if let Some(v) = rx.borrow_and_update().as_ref().filter(|v| want(v)) {
                return Some(v.clone());
            }
            if rx.changed().await.is_err() {
                return None;
            }
        }
    })
    .await
    .ok()
    .flatten()
}

/// Keeps the latest sample of `sub` in a watch channel.
fn latest<T>(
    sub: ros2_client::Subscription<T>,
    shutdown: scoop_ros::ShutdownSignal,
) -> watch::Receiver<Option<T>>
where
    T: ros2_client::Message + Send + Sync + 'static,
{
    let (tx, rx) = watch::channel(None);
    tokio::spawn(async move {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        loop {
            tokio::select! {
                _ = shutdown.requested() => break,
                Some(m) = stream.next() => match m {
                    Ok((v, _)) => { let _ = tx.send(Some(v)); }
                    Err(e) => log::warn!("unreadable sample: {e:?}"),
                },
            }
        }
    });
    rx
}

async fn run(args: Args) -> Result<()> {
    let dir = &args.config_dir;
    let config: PlannerConfig = load_yaml_section(&dir.join("loop.yaml"), "planner")?;
    let perception = PerceptionConfig::load(&dir.join("perception.yaml"))?;
    let fq_name = format!("{}/{}", args.namespace.trim_end_matches('/'), args.name);
    let scoop: ScoopConfig = ParamFile::load(&dir.join("scoop.yaml"))?.get(&fq_name, "scoop")?;
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness)?;
    let platform = Arc::new(
        Platform::load(&args.platform, &args.root)
            .with_context(|| format!("loading platform {}", args.platform.display()))?,
    );
    let mut rt = NodeRuntime::start(&args.namespace, &args.name, args.use_sim_time)?;
    let node = &mut rt.node;
    let heights = node.subscription::<Image>(topics::TRAY_HEIGHT_MAP, qos::latched_qos())?;
    // The controller plans its transfer from the arm's joints: so does the
    // feasibility check.
    let joint_states = node.subscription::<JointState>(
        &platform.config.controller.joint_states_topic,
        qos::sensor_data_qos(),
    )?;
    let predictions =
        node.subscription::<ScoopPredictions>(topics::PREDICTIONS, qos::latched_qos())?;
    let mut wire = Wire {
        capture: node.service_client::<CaptureObservation>(services::CAPTURE_OBSERVATION)?,
        measure: node.service_client::<MeasureVolume>(services::MEASURE_VOLUME)?,
        execute: node.action_client::<ExecuteScoop>(actions::EXECUTE_SCOOP)?,
        heights: latest(heights, rt.shutdown.clone()),
        joints: latest(joint_states, rt.shutdown.clone()),
        predictions: latest(predictions, rt.shutdown.clone()),
        results: node.publisher(topics::RESULT, qos::latched_history_qos(100))?,
        status: node.publisher(topics::EPISODE_STATUS, qos::latched_qos())?,
        chosen: node.publisher(topics::CHOSEN_ACTION, qos::latched_qos())?,
        trajectory: node.publisher(topics::TRAJECTORY, qos::latched_qos())?,
        scores: node.publisher(topics::SCORE_MAP, qos::latched_qos())?,
        markers: node.publisher(topics::MARKERS, qos::latched_qos())?,
    };
    let server = AsyncActionServer::new(node.action_server::<RunEpisode>(actions::RUN_EPISODE)?);
    log::info!(
        "{} on {}: RunEpisode on {}, policy {} (gamma {}) unless a goal says otherwise",
        grid.len(),
        platform.config.name,
        actions::RUN_EPISODE,
        config.policy,
        config.ucb_gamma
    );
    let check = |g: RunEpisodeGoal| episode_goal(&g, &config);
    while let Some((episode, executing)) = next_goal(&server, &rt.shutdown, check).await {
        log::info!(
            "episode {:?}: B = {:.1} cm^3, at most {} attempts, {} (gamma {})",
            episode.episode_id,
            episode.threshold_cm3,
            episode.max_attempts,
            episode.policy,
            episode.ucb_gamma
        );
        let mut world = DdsLoop {
            node: &rt.node,
            wire: &mut wire,
            clock: &rt.clock,
            server: &server,
            handle: executing.clone(),
            goal: episode.clone(),
            cell: perception.heightmap.cell,
            grid: &grid,
            platform: &platform,
            args: &args,
            config: &config,
            attempt: 0,
            best: 0.0,
        };
        let cancels = server.receive_cancel_request().fuse();
        futures::pin_mut!(cancels);
        let outcome = tokio::select! {
            o = run_episode(&mut world, &platform, &grid, &scoop.trajectory, &config, &episode) => o,
            _ = rt.shutdown.requested() => Err(LoopError::Cancelled),
            c = &mut cancels => {
                if let Ok(c) = c {
                    let _ = server.respond_to_cancel_requests(&c, std::iter::once(executing.goal_id())).await;
                }
                Err(LoopError::Cancelled)
            }
        };
        let (status, result) = match outcome {
            Ok(o) => {
                let state = if o.success {
                    EpisodeStatus::STATE_SUCCEEDED
                } else {
                    EpisodeStatus::STATE_FAILED
                };
                world.best = o.best_volume_cm3();
                world.status(state, o.message.clone()).await;
                log::info!("episode {:?}: {}", episode.episode_id, o.message);
                if let Some(dir) = &args.out_dir {
                    let path = dir.join(&episode.episode_id).join("summary.md");
                    let text = format!(
                        "# Episode {}\n\npolicy {} (gamma {}), B = {:.1} cm^3, budget {}: {}\n\n{}",
                        episode.episode_id,
                        episode.policy,
                        episode.ucb_gamma,
                        episode.threshold_cm3,
                        episode.max_attempts,
                        o.message,
                        attempts_markdown(&o.records)
                    ) + "\n## Time per attempt (wall clock, over DDS)\n\n"
                        + &timings_markdown(&o.timings);
                    if let Err(e) = std::fs::create_dir_all(path.parent().expect("has a parent"))
                        .and_then(|_| std::fs::write(&path, text))
                    {
                        log::warn!("{}: {e}", path.display());
                    }
                }
                let results: Vec<ScoopResult> = o
                    .records
                    .iter()
                    .map(|r| convert::record_to_msg(r, Header::new(Time::default(), frames::TRAY)))
                    .collect();
                (
                    if o.success {
                        GoalEndStatus::Succeeded
                    } else {
                        GoalEndStatus::Aborted
                    },
                    RunEpisodeResult {
                        success: o.success,
                        attempts: results.len() as u32,
                        results,
                        message: o.message,
                    },
                )
            }
            Err(e) => {
                let message = format!("episode {:?}: {e}", episode.episode_id);
                log::warn!("{message}");
                world
                    .status(EpisodeStatus::STATE_FAILED, message.clone())
                    .await;
                let status = if matches!(e, LoopError::Cancelled) {
                    GoalEndStatus::Canceled
                } else {
                    GoalEndStatus::Aborted
                };
                (
                    status,
                    RunEpisodeResult {
                        success: false,
                        attempts: world.attempt,
                        results: vec![],
                        message,
                    },
                )
            }
        };
        send_result(&server, executing, status, result).await;
    }
    drop(server);
    drop(wire);
    rt.finish().await;
    Ok(())
}

/// The goal with the planner's defaults filled in, or why it is refused.
fn episode_goal(goal: &RunEpisodeGoal, config: &PlannerConfig) -> Result<EpisodeGoal, String> {
    if goal.episode_id.is_empty() {
        return Err("episode_id is empty".into());
    }
    if !(goal.threshold_cm3.is_finite() && goal.threshold_cm3 > 0.0) {
        return Err(format!(
            "threshold_cm3 = {}: must be positive",
            goal.threshold_cm3
        ));
    }
    let policy = if goal.policy.is_empty() {
        config.policy
    } else {
        Policy::parse(&goal.policy).ok_or_else(|| {
            format!(
                "policy {:?}: ucb, greedy, reach, volmax or random",
                goal.policy
            )
        })?
    };
    let ucb_gamma = if goal.ucb_gamma < 0.0 {
        config.ucb_gamma
    } else {
        goal.ucb_gamma
    };
    if !ucb_gamma.is_finite() {
        return Err(format!("ucb_gamma = {}", goal.ucb_gamma));
    }
    Ok(EpisodeGoal {
        episode_id: goal.episode_id.clone(),
        threshold_cm3: goal.threshold_cm3,
        max_attempts: if goal.max_attempts == 0 {
            config.max_attempts
        } else {
            goal.max_attempts
        },
        policy,
        ucb_gamma,
    })
}
