//! The Foxglove view (scoop_view) at the edges: `--view` options of the
//! in-process commands, and `scoop view`, which follows the node suite's
//! topics over DDS and shows them, as foxglove_bridge would for any ROS
//! graph but with the suite's own panels (terrain grid, chosen scoop,
//! attempts).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use futures::StreamExt;
use nalgebra::Isometry3;
use scoop_msgs::msg::{EpisodeStatus, ScoopResult, ScoopTrajectory};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_perception::observation::tray_map_from_images;
use scoop_perception::PerceptionConfig;
use scoop_planner::score_map::ScoreMap;
use scoop_ros::clock::wall_ns;
use scoop_ros::names::{frames, topics};
use scoop_ros::runner::NodeRuntime;
use scoop_ros::{camera, convert, qos};
use scoop_view::{EpisodeView, ViewConfig, ViewSinks};

/// `--view` and its options, for commands that run episodes in process.
#[derive(clap::Args, Debug, Clone)]
pub struct ViewArgs {
    /// Serve a live Foxglove view of the episodes (address and port in
    /// --view-config; open it in Foxglove as a Foxglove WebSocket connection).
    #[arg(long)]
    pub view: bool,
    /// Write each episode's view to DIR/<episode id>/view.mcap.
    #[arg(long, value_name = "DIR")]
    pub view_mcap: Option<PathBuf>,
    /// The view server's port instead of the config's (0: any free port).
    #[arg(long)]
    pub view_port: Option<u16>,
    /// Before the first episode, wait up to this many seconds for a viewer
    /// to subscribe to every channel.
    #[arg(long, default_value_t = 0.0)]
    pub view_wait: f64,
    #[arg(long, default_value = "config/view.yaml")]
    pub view_config: PathBuf,
}

impl ViewArgs {
    /// The view these options ask for (None: neither --view nor
    /// --view-mcap), started outside any async runtime.
    pub fn start(&self, tray_size: [f64; 3]) -> Result<Option<Arc<EpisodeView>>> {
        if !self.view && self.view_mcap.is_none() {
            return Ok(None);
        }
        let config = load_config(&self.view_config, self.view_port, None)?;
        let sinks = ViewSinks {
            serve: self.view,
            mcap_dir: self.view_mcap.clone(),
        };
        let view = EpisodeView::start_blocking(&config, &sinks, tray_size)?;
        announce(&view);
        if self.view_wait > 0.0 && view.port().is_some() {
            println!("waiting up to {:.0} s for a viewer", self.view_wait);
            if !view.wait_for_viewer(Duration::from_secs_f64(self.view_wait)) {
                log::warn!(
                    "no viewer subscribed within {:.0} s; going on",
                    self.view_wait
                );
            }
        }
        Ok(Some(Arc::new(view)))
    }
}

/// Closes a view the in-process command is done with: everything queued
/// shown, the MCAP file closed, viewers given a moment for the last messages.
pub fn finish(view: Option<Arc<EpisodeView>>) {
    if let Some(view) = view {
        match Arc::try_unwrap(view) {
            Ok(v) => v.close(Duration::from_millis(500)),
            Err(v) => v.flush(),
        }
    }
}

fn load_config(path: &Path, port: Option<u16>, host: Option<String>) -> Result<ViewConfig> {
    let mut config =
        ViewConfig::load(path).with_context(|| format!("loading {}", path.display()))?;
    if let Some(p) = port {
        config.port = p;
    }
    if let Some(h) = host {
        config.host = h;
    }
    Ok(config)
}

/// The server's address on stdout, where scripts and tests read it.
fn announce(view: &EpisodeView) {
    use std::io::Write;
    if let Some(url) = view.url() {
        println!("view: {url}");
        let _ = std::io::stdout().flush();
    }
}

#[derive(clap::Args, Debug)]
pub struct BridgeArgs {
    #[arg(long, default_value = "config/view.yaml")]
    config: PathBuf,
    /// The server's port instead of the config's (0: any free port).
    #[arg(long)]
    port: Option<u16>,
    /// The server's address instead of the config's.
    #[arg(long)]
    host: Option<String>,
    /// Write each episode's view to DIR/<episode id>/view.mcap.
    #[arg(long, value_name = "DIR")]
    mcap_dir: Option<PathBuf>,
    /// Record only: no WebSocket server.
    #[arg(long)]
    no_server: bool,
    /// The platform (its tray's size).
    #[arg(long, default_value = "config/platforms/uiuc_ur5e.yaml")]
    platform: PathBuf,
    /// The perception config (the tray map's cell size).
    #[arg(long, default_value = "config/perception.yaml")]
    perception: PathBuf,
    /// Stop after this many seconds (default: at SIGINT / SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
}

/// `scoop view`: the suite's topics, as they come, into the view. The
/// whole process runs on idle CPU time only: every thread it starts
/// inherits the main thread's scheduling.
pub fn bridge(args: BridgeArgs) -> Result<()> {
    scoop_view::yield_to_the_loop();
    let platform = scoop_controller::Platform::load(&args.platform, Path::new("."))
        .with_context(|| format!("loading platform {}", args.platform.display()))?;
    let perception = PerceptionConfig::load(&args.perception)?;
    let config = load_config(&args.config, args.port, args.host.clone())?;
    let sinks = ViewSinks {
        serve: !args.no_server,
        mcap_dir: args.mcap_dir.clone(),
    };
    crate::runtime()?.block_on(async move {
        let view = EpisodeView::start(&config, &sinks, platform.config.tray.size).await?;
        announce(&view);
        let name = format!("scoop_view_{}", std::process::id());
        let mut rt = NodeRuntime::start("/", &name, false)?;
        rt.stop_after(args.duration);
        let outcome = follow(&mut rt, &view, perception.heightmap.cell).await;
        rt.finish().await;
        let view = tokio::task::spawn_blocking(move || view.close(Duration::from_millis(500)));
        let _ = view.await;
        outcome
    })
}

/// What the bridge pairs up before the view can take it.
#[derive(Default)]
struct Pending {
    colour: Option<Image>,
    depth: Option<Image>,
    info: Option<CameraInfo>,
    map_height: Option<Image>,
    map_colour: Option<Image>,
    camera_pose: Option<Isometry3<f64>>,
    /// /tf_static as heard so far: each episode's file starts with it.
    statics: Vec<(String, String, Isometry3<f64>)>,
    episode: Option<String>,
    last_attempt: u32,
}

/// Follows the topics until shutdown. Everything is stamped with the
/// time it arrived here, so the recording is in the order it was seen.
async fn follow(rt: &mut NodeRuntime, view: &EpisodeView, cell: f64) -> Result<()> {
    let node = &mut rt.node;
    let latched = qos::latched_qos;
    let colours = node.subscription::<Image>(topics::OBSERVATION_COLOR, latched())?;
    let depths = node.subscription::<Image>(topics::OBSERVATION_DEPTH, latched())?;
    let infos = node.subscription::<CameraInfo>(topics::OBSERVATION_CAMERA_INFO, latched())?;
    let heights = node.subscription::<Image>(topics::TRAY_HEIGHT_MAP, latched())?;
    let map_colours = node.subscription::<Image>(topics::TRAY_COLOR_MAP, latched())?;
    let scores = node.subscription::<Image>(topics::SCORE_MAP, latched())?;
    let trajectories = node.subscription::<ScoopTrajectory>(topics::TRAJECTORY, latched())?;
    let results =
        node.subscription::<ScoopResult>(topics::RESULT, qos::latched_history_qos(100))?;
    let statuses = node.subscription::<EpisodeStatus>(topics::EPISODE_STATUS, latched())?;
    let tf = node.subscription::<TfMessage>(topics::TF, qos::default_qos())?;
    let tf_static = node.subscription::<TfMessage>(topics::TF_STATIC, latched())?;
    let colours = colours.async_stream();
    let depths = depths.async_stream();
    let infos = infos.async_stream();
    let heights = heights.async_stream();
    let map_colours = map_colours.async_stream();
    let scores = scores.async_stream();
    let trajectories = trajectories.async_stream();
    let results = results.async_stream();
    let statuses = statuses.async_stream();
    let tf = tf.async_stream();
    let tf_static = tf_static.async_stream();
    futures::pin_mut!(
        colours,
        depths,
        infos,
        heights,
        map_colours,
        scores,
        trajectories,
        results,
        statuses,
        tf,
        tf_static
    );
    let mut p = Pending::default();
    log::info!("following the suite's topics");
    loop {
        tokio::select! {
            _ = rt.shutdown.requested() => break,
            Some(Ok((m, _))) = colours.next() => { p.colour = Some(m); p.observation(view); }
            Some(Ok((m, _))) = depths.next() => { p.depth = Some(m); p.observation(view); }
            Some(Ok((m, _))) = infos.next() => { p.info = Some(m); p.observation(view); }
            Some(Ok((m, _))) = heights.next() => { p.map_height = Some(m); p.tray_map(view, cell); }
            Some(Ok((m, _))) = map_colours.next() => { p.map_colour = Some(m); p.tray_map(view, cell); }
            Some(Ok((m, _))) = scores.next() => score_map(view, &m),
            Some(Ok((m, _))) = trajectories.next() => chosen(view, &m),
            Some(Ok((m, _))) = results.next() => p.result(view, &m),
            Some(Ok((m, _))) = statuses.next() => p.status(view, &m),
            Some(Ok((m, _))) = tf.next() => p.transforms(view, &m, false),
            Some(Ok((m, _))) = tf_static.next() => p.transforms(view, &m, true),
            else => break,
        }
    }
    Ok(())
}

impl Pending {
    /// The observation's three messages, once all are of one stamp.
    fn observation(&mut self, view: &EpisodeView) {
        let (Some(c), Some(d), Some(i)) = (&self.colour, &self.depth, &self.info) else {
            return;
        };
        let stamp = c.header.stamp;
        if d.header.stamp != stamp || i.header.stamp != stamp {
            return;
        }
        match camera::frame_from_messages(c, d, i) {
            Ok(frame) => view.observation(wall_ns(), frame, self.camera_pose),
            Err(e) => log::warn!("observation frame not shown: {e}"),
        }
        (self.colour, self.depth, self.info) = (None, None, None);
    }

    fn tray_map(&mut self, view: &EpisodeView, cell: f64) {
        let (Some(h), Some(c)) = (&self.map_height, &self.map_colour) else {
            return;
        };
        if h.header.stamp != c.header.stamp {
            return;
        }
        match tray_map_from_images(h, c, cell) {
            Ok(map) => view.tray_map(wall_ns(), map),
            Err(e) => log::warn!("tray map not shown: {e}"),
        }
        (self.map_height, self.map_colour) = (None, None);
    }

    fn status(&mut self, view: &EpisodeView, m: &EpisodeStatus) {
        if m.episode_id.is_empty() || self.episode.as_deref() == Some(m.episode_id.as_str()) {
            return;
        }
        let t = wall_ns();
        view.episode(t, &m.episode_id, m.threshold_cm3);
        if !self.statics.is_empty() {
            view.transforms(t, self.statics.clone());
        }
        self.episode = Some(m.episode_id.clone());
        self.last_attempt = 0;
    }

    /// Results of the current episode, each once (the topic's history
    /// hands a new reader the earlier ones again).
    fn result(&mut self, view: &EpisodeView, m: &ScoopResult) {
        if self.episode.as_deref() != Some(m.episode_id.as_str()) || m.attempt <= self.last_attempt
        {
            return;
        }
        match convert::record_from_msg(m) {
            Ok(record) => {
                self.last_attempt = m.attempt;
                view.result(wall_ns(), record);
            }
            Err(e) => log::warn!("result not shown: {e}"),
        }
    }

    fn transforms(&mut self, view: &EpisodeView, m: &TfMessage, is_static: bool) {
        let t = wall_ns();
        let mut others = vec![];
        for ts in &m.transforms {
            let Ok(iso) = convert::transform_from_msg(ts) else {
                log::warn!(
                    "transform {} -> {} not shown: not a rigid transform",
                    ts.header.frame_id,
                    ts.child_frame_id
                );
                continue;
            };
            let (parent, child) = (ts.header.frame_id.as_str(), ts.child_frame_id.as_str());
            if !is_static && parent == frames::TRAY && child == frames::SCOOP_TIP {
                view.tip(t, iso);
                continue;
            }
            if is_static && parent == frames::TRAY && child == frames::CAMERA_COLOR_OPTICAL {
                self.camera_pose = Some(iso);
            }
            others.push((parent.to_string(), child.to_string(), iso));
        }
        if is_static {
            // Each static broadcaster latches its own message: keep all,
            // the newest per child frame.
            for s in &others {
                self.statics.retain(|(_, child, _)| *child != s.1);
                self.statics.push(s.clone());
            }
        }
        if !others.is_empty() {
            view.transforms(t, others);
        }
    }
}

fn score_map(view: &EpisodeView, m: &Image) {
    match scoop_ros::image::to_rgb8(m) {
        Ok(rgb) => view.score_map(
            wall_ns(),
            ScoreMap {
                width: rgb.width(),
                height: rgb.height(),
                rgb: rgb.into_raw(),
            },
        ),
        Err(e) => log::warn!("score map not shown: {e}"),
    }
}

fn chosen(view: &EpisodeView, m: &ScoopTrajectory) {
    if m.header.frame_id != frames::TRAY {
        log::warn!(
            "trajectory in frame {:?} not shown: the view draws in {}",
            m.header.frame_id,
            frames::TRAY
        );
        return;
    }
    match convert::action_from_msg(&m.action) {
        Ok(action) => {
            let path = m
                .poses
                .iter()
                .map(|p| [p.position.x, p.position.y, p.position.z])
                .collect();
            view.chosen(wall_ns(), action, path);
        }
        Err(e) => log::warn!("chosen scoop not shown: {e}"),
    }
}
