//! Watch an episode in Foxglove, the ecosystem's viewer, without ROS:
//! what the robot saw, the tray map it decided on, the score map, the
//! chosen scoop and its tool path in 3D, the scoop tip, and the predicted
//! against the measured volume per attempt. Served live through the
//! official Foxglove SDK (a WebSocket server speaking the Foxglove
//! protocol) and written to one MCAP file per episode for review.
//!
//! `EpisodeView` takes the suite's own types (frames, tray maps, actions,
//! records), so the in-process loop and the DDS bridge (`scoop view`)
//! feed it the same way. Its methods only queue work for the view's
//! thread (scheduled only on idle CPU time, bounded queue, dropping
//! rather than waiting): the loop never waits for the view.

pub mod config;
pub mod scene;

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::messages::{
    CameraCalibration, FrameTransforms, Grid, Log, PoseInFrame, RawImage, SceneUpdate,
};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, McapCompression, McapWriteOptions, WebSocketServerHandle};
use nalgebra::Isometry3;
use scoop_core::{Action, ActionGrid, RgbdFrame, ScoopRecord};
use scoop_perception::TrayHeightmap;
use scoop_planner::episode::AttemptReport;
use scoop_planner::score_map::ScoreMap;
use scoop_ros::names::frames;

pub use config::ViewConfig;
pub use scene::AttemptSample;

/// The channels the view serves and records (topic, schema), named once:
/// the layout file, the bridge and the tests use these.
pub mod channels {
    /// The frame each observation was made of (the ROS topics of the same
    /// names carry it too), its camera model and, on /tf, its pose.
    pub const OBSERVATION_COLOR: &str = "/scoop/observation/color/image_raw";
    pub const OBSERVATION_DEPTH: &str = "/scoop/observation/depth/image_raw";
    pub const OBSERVATION_CALIBRATION: &str = "/scoop/observation/camera_info";
    pub const TRAY_COLOR: &str = "/scoop/tray_map/color";
    pub const TRAY_HEIGHT: &str = "/scoop/tray_map/height";
    /// The tray map as a coloured grid with elevation, for the 3D panel.
    pub const TERRAIN: &str = "/scoop/terrain";
    pub const SCORE_MAP: &str = "/scoop/score_map";
    /// Tray outline, chosen scoop (arrow, tool path, label).
    pub const SCENE: &str = "/scoop/scene";
    pub const TIP_POSE: &str = "/scoop/tip_pose";
    pub const TF: &str = "/tf";
    /// One `AttemptSample` per attempt, for the plot panel.
    pub const ATTEMPTS: &str = "/scoop/attempts";
    pub const LOG: &str = "/scoop/log";

    /// Every channel with its schema name.
    pub const ALL: [(&str, &str); 12] = [
        (OBSERVATION_COLOR, "foxglove.RawImage"),
        (OBSERVATION_DEPTH, "foxglove.RawImage"),
        (OBSERVATION_CALIBRATION, "foxglove.CameraCalibration"),
        (TRAY_COLOR, "foxglove.RawImage"),
        (TRAY_HEIGHT, "foxglove.RawImage"),
        (TERRAIN, "foxglove.Grid"),
        (SCORE_MAP, "foxglove.RawImage"),
        (SCENE, "foxglove.SceneUpdate"),
        (TIP_POSE, "foxglove.PoseInFrame"),
        (TF, "foxglove.FrameTransforms"),
        (ATTEMPTS, super::ATTEMPT_SCHEMA),
        (LOG, "foxglove.Log"),
    ];
}

/// The schema name `#[derive(foxglove::Encode)]` gives `AttemptSample`.
pub const ATTEMPT_SCHEMA: &str = "attemptsample.AttemptSample";

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("Foxglove WebSocket server on {host}:{port}: {source}")]
    Server {
        host: String,
        port: u16,
        source: foxglove::FoxgloveError,
    },
    #[error("{}: {source}", path.display())]
    Mcap {
        path: PathBuf,
        source: foxglove::FoxgloveError,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the view's thread: {0}")]
    Thread(std::io::Error),
}

/// Where the view goes: a live WebSocket server, MCAP files (one per
/// episode, `<mcap_dir>/<episode id>/view.mcap`), or both.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewSinks {
    pub serve: bool,
    pub mcap_dir: Option<PathBuf>,
}

/// What the view's thread is asked to show.
enum Job {
    Episode {
        t: u64,
        id: String,
        threshold_cm3: f64,
    },
    Observation {
        t: u64,
        frame: RgbdFrame,
        tray_from_camera: Option<Isometry3<f64>>,
    },
    TrayMap {
        t: u64,
        map: TrayHeightmap,
    },
    ScoreMap {
        t: u64,
        map: ScoreMap,
    },
    Chosen {
        t: u64,
        action: Action,
        path: Vec<[f64; 3]>,
    },
    Tip {
        t: u64,
        tip: Isometry3<f64>,
    },
    Transforms {
        t: u64,
        list: Vec<(String, String, Isometry3<f64>)>,
    },
    Result {
        t: u64,
        record: ScoopRecord,
    },
    Flush(SyncSender<()>),
}

/// An episode's live view and recording.
pub struct EpisodeView {
    jobs: Option<SyncSender<Job>>,
    worker: Option<JoinHandle<()>>,
    server: Option<WebSocketServerHandle>,
    host: String,
    subscribed: Arc<Subscribed>,
    channel_ids: Vec<u64>,
    dropped: AtomicU64,
    tip_period_ns: u64,
    last_tip_ns: AtomicU64,
    /// The server's own runtime (`start_blocking`).
    runtime: Option<tokio::runtime::Runtime>,
}

impl EpisodeView {
    /// Starts the view's thread and, if asked, the WebSocket server on the
    /// caller's tokio runtime. `tray_size`: x, y extent and wall height
    /// (the platform's tray).
    pub async fn start(
        config: &ViewConfig,
        sinks: &ViewSinks,
        tray_size: [f64; 3],
    ) -> Result<Self, ViewError> {
        let parts = Parts::new();
        let server = if sinks.serve {
            Some(parts.serve(config).await?)
        } else {
            None
        };
        Self::with(config, sinks, tray_size, parts, server, None)
    }

    /// The same from code that runs no tokio runtime: the server runs on
    /// one thread of its own, on idle CPU time like the view's thread.
    /// Panics inside an async context: use `start`.
    pub fn start_blocking(
        config: &ViewConfig,
        sinks: &ViewSinks,
        tray_size: [f64; 3],
    ) -> Result<Self, ViewError> {
        let parts = Parts::new();
        let (server, runtime) = if sinks.serve {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .thread_name("scoop-view-server")
                .on_thread_start(yield_to_the_loop)
                .enable_all()
                .build()
                .map_err(ViewError::Thread)?;
            let server = rt.block_on(parts.serve(config))?;
            (Some(server), Some(rt))
        } else {
            (None, None)
        };
        Self::with(config, sinks, tray_size, parts, server, runtime)
    }

    fn with(
        config: &ViewConfig,
        sinks: &ViewSinks,
        tray_size: [f64; 3],
        parts: Parts,
        server: Option<WebSocketServerHandle>,
        runtime: Option<tokio::runtime::Runtime>,
    ) -> Result<Self, ViewError> {
        let Parts {
            ctx,
            channels,
            subscribed,
        } = parts;
        let channel_ids = channels.ids();
        let (jobs, rx) = sync_channel(config.queue);
        let worker = Worker {
            ctx,
            channels,
            mcap_dir: sinks.mcap_dir.clone(),
            mcap: None,
            tray_size,
            episode_id: String::new(),
            threshold_cm3: f64::NAN,
            map: None,
            results: 0,
        };
        let worker = std::thread::Builder::new()
            .name("scoop-view".into())
            .spawn(move || worker.run(rx))
            .map_err(ViewError::Thread)?;
        if let Some(s) = &server {
            log::info!(
                "Foxglove view on ws://{}:{} (open it in Foxglove: Open connection, Foxglove WebSocket)",
                config.host,
                s.port()
            );
        }
        Ok(Self {
            jobs: Some(jobs),
            worker: Some(worker),
            server,
            host: config.host.clone(),
            subscribed,
            channel_ids,
            dropped: AtomicU64::new(0),
            tip_period_ns: (1e9 / config.tip_hz) as u64,
            last_tip_ns: AtomicU64::new(0),
            runtime,
        })
    }

    /// The WebSocket server's port, if it serves.
    pub fn port(&self) -> Option<u16> {
        self.server.as_ref().map(|s| s.port())
    }

    /// ws://host:port, if it serves.
    pub fn url(&self) -> Option<String> {
        self.port().map(|p| format!("ws://{}:{p}", self.host))
    }

    /// Waits until viewers have subscribed to every channel (a person
    /// opening Foxglove before the episode starts), at most `timeout`;
    /// whether they did.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        let start = std::time::Instant::now();
        while start.elapsed() < timeout {
            if self.subscribed.all(&self.channel_ids) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    /// Jobs dropped because the view's thread was behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn send(&self, job: Job) {
        let Some(jobs) = &self.jobs else { return };
        match jobs.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                let n = self.dropped.fetch_add(1, Ordering::Relaxed) + 1;
                if n == 1 || n.is_multiple_of(100) {
                    log::warn!("view: {n} updates dropped so far (its thread is behind the loop)");
                }
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// A new episode: a new MCAP file, if recording.
    pub fn episode(&self, t_ns: u64, episode_id: &str, threshold_cm3: f64) {
        self.send(Job::Episode {
            t: t_ns,
            id: episode_id.into(),
            threshold_cm3,
        });
    }

    /// The frame an observation was made of and where the camera was, if
    /// known.
    pub fn observation(
        &self,
        t_ns: u64,
        frame: RgbdFrame,
        tray_from_camera: Option<Isometry3<f64>>,
    ) {
        self.send(Job::Observation {
            t: t_ns,
            frame,
            tray_from_camera,
        });
    }

    /// The tray map an attempt was decided on (with its colour).
    pub fn tray_map(&self, t_ns: u64, map: TrayHeightmap) {
        self.send(Job::TrayMap { t: t_ns, map });
    }

    pub fn score_map(&self, t_ns: u64, map: ScoreMap) {
        self.send(Job::ScoreMap { t: t_ns, map });
    }

    /// The scoop about to be executed and its tool path (tray frame).
    pub fn chosen(&self, t_ns: u64, action: Action, path: Vec<[f64; 3]>) {
        self.send(Job::Chosen {
            t: t_ns,
            action,
            path,
        });
    }

    /// The scoop tip in the tray frame; at most `tip_hz` of them pass.
    pub fn tip(&self, t_ns: u64, tip: Isometry3<f64>) {
        let last = self.last_tip_ns.load(Ordering::Relaxed);
        if last != 0 && t_ns >= last && t_ns - last < self.tip_period_ns {
            return;
        }
        self.last_tip_ns.store(t_ns, Ordering::Relaxed);
        self.send(Job::Tip { t: t_ns, tip });
    }

    /// Transforms (parent, child, child in parent) for the 3D panel.
    pub fn transforms(&self, t_ns: u64, list: Vec<(String, String, Isometry3<f64>)>) {
        self.send(Job::Transforms { t: t_ns, list });
    }

    /// An attempt's measured result.
    pub fn result(&self, t_ns: u64, record: ScoopRecord) {
        self.send(Job::Result { t: t_ns, record });
    }

    /// After an attempt in process: its score map (the planner's, chosen
    /// action ringed, infeasible ones masked) and its result.
    pub fn attempt(&self, t_ns: u64, grid: &ActionGrid, report: &AttemptReport<'_>) {
        self.score_map(t_ns, report.score_map(grid));
        self.result(t_ns, report.record.clone());
    }

    /// Waits until the view's thread has shown everything sent before.
    pub fn flush(&self) {
        let Some(jobs) = &self.jobs else { return };
        let (done, wait) = sync_channel(1);
        if jobs.send(Job::Flush(done)).is_ok() {
            let _ = wait.recv();
        }
    }

    /// Shows what is queued, closes the episode's MCAP file, gives viewers
    /// `grace` to receive the last messages, and stops the server.
    pub fn close(mut self, grace: Duration) {
        self.flush();
        self.stop_worker();
        if let Some(server) = self.server.take() {
            if server.client_count() > 0 {
                std::thread::sleep(grace);
            }
            drop(server.stop());
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }

    fn stop_worker(&mut self) {
        self.jobs = None;
        if let Some(worker) = self.worker.take() {
            let _ = worker.join();
        }
    }
}

impl Drop for EpisodeView {
    fn drop(&mut self) {
        self.stop_worker();
    }
}

/// The SDK context with the view's channels, and who subscribed to them.
struct Parts {
    ctx: Arc<Context>,
    channels: Channels,
    subscribed: Arc<Subscribed>,
}

impl Parts {
    fn new() -> Self {
        let ctx = Context::new();
        let channels = Channels::new(&ctx);
        Self {
            ctx,
            channels,
            subscribed: Arc::new(Subscribed::default()),
        }
    }

    /// The Foxglove WebSocket server on the current tokio runtime.
    async fn serve(&self, config: &ViewConfig) -> Result<WebSocketServerHandle, ViewError> {
        self.ctx
            .websocket_server()
            .name("scoop")
            .bind(config.host.clone(), config.port)
            .listener(self.subscribed.clone())
            .start()
            .await
            .map_err(|source| ViewError::Server {
                host: config.host.clone(),
                port: config.port,
                source,
            })
    }
}

/// Channel ids with a subscriber now.
#[derive(Default)]
struct Subscribed(Mutex<HashSet<u64>>);

impl Subscribed {
    fn all(&self, ids: &[u64]) -> bool {
        let s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        ids.iter().all(|id| s.contains(id))
    }
}

impl ServerListener for Subscribed {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.insert(u64::from(channel.id()));
    }
}

struct Channels {
    color: Channel<RawImage>,
    depth: Channel<RawImage>,
    calibration: Channel<CameraCalibration>,
    tray_color: Channel<RawImage>,
    tray_height: Channel<RawImage>,
    terrain: Channel<Grid>,
    score_map: Channel<RawImage>,
    scene: Channel<SceneUpdate>,
    tip: Channel<PoseInFrame>,
    tf: Channel<FrameTransforms>,
    attempts: Channel<AttemptSample>,
    log: Channel<Log>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Self {
        use channels::*;
        Self {
            color: ctx.channel_builder(OBSERVATION_COLOR).build(),
            depth: ctx.channel_builder(OBSERVATION_DEPTH).build(),
            calibration: ctx.channel_builder(OBSERVATION_CALIBRATION).build(),
            tray_color: ctx.channel_builder(TRAY_COLOR).build(),
            tray_height: ctx.channel_builder(TRAY_HEIGHT).build(),
            terrain: ctx.channel_builder(TERRAIN).build(),
            score_map: ctx.channel_builder(SCORE_MAP).build(),
            scene: ctx.channel_builder(SCENE).build(),
            tip: ctx.channel_builder(TIP_POSE).build(),
            tf: ctx.channel_builder(TF).build(),
            attempts: ctx.channel_builder(ATTEMPTS).build(),
            log: ctx.channel_builder(LOG).build(),
        }
    }

    fn ids(&self) -> Vec<u64> {
        [
            self.color.id(),
            self.depth.id(),
            self.calibration.id(),
            self.tray_color.id(),
            self.tray_height.id(),
            self.terrain.id(),
            self.score_map.id(),
            self.scene.id(),
            self.tip.id(),
            self.tf.id(),
            self.attempts.id(),
            self.log.id(),
        ]
        .into_iter()
        .map(u64::from)
        .collect()
    }
}

type McapFile = foxglove::McapWriterHandle<std::io::BufWriter<std::fs::File>>;

/// The view's thread: turns jobs into Foxglove messages and logs them to
/// every sink (the server's clients, the episode's MCAP file).
struct Worker {
    ctx: Arc<Context>,
    channels: Channels,
    mcap_dir: Option<PathBuf>,
    mcap: Option<(PathBuf, McapFile)>,
    tray_size: [f64; 3],
    episode_id: String,
    threshold_cm3: f64,
    /// The latest tray map: the chosen scoop's arrow stands on it.
    map: Option<TrayHeightmap>,
    /// Results seen this episode: the next chosen scoop is attempt + 1.
    results: u32,
}

impl Worker {
    fn run(mut self, jobs: Receiver<Job>) {
        yield_to_the_loop();
        for job in jobs {
            self.show(job);
        }
        self.close_mcap();
    }

    fn show(&mut self, job: Job) {
        let c = &self.channels;
        match job {
            Job::Episode {
                t,
                id,
                threshold_cm3,
            } => {
                self.close_mcap();
                self.episode_id = id;
                self.threshold_cm3 = threshold_cm3;
                self.map = None;
                self.results = 0;
                if let Some(dir) = self.mcap_dir.clone() {
                    if let Err(e) = self.open_mcap(&dir) {
                        log::warn!("view: not recording this episode: {e}");
                    }
                }
                self.scene(t, scene::tray_entity(t, self.tray_size));
                self.channels.log.log_with_time(
                    &scene::log_line(
                        t,
                        false,
                        format!(
                            "episode {}: B = {:.1} cm^3",
                            self.episode_id, self.threshold_cm3
                        ),
                    ),
                    t,
                );
            }
            Job::Observation {
                t,
                frame,
                tray_from_camera,
            } => {
                let k = frame.intrinsics;
                let (colour, depth) = scene::camera_images(t, frame);
                c.color.log_with_time(&colour, t);
                c.depth.log_with_time(&depth, t);
                c.calibration.log_with_time(&scene::calibration(t, &k), t);
                if let Some(pose) = tray_from_camera {
                    self.transform(t, frames::CAMERA_COLOR_OPTICAL, &pose);
                }
            }
            Job::TrayMap { t, map } => {
                let (colour, height) = scene::tray_map_images(t, &map);
                c.tray_color.log_with_time(&colour, t);
                c.tray_height.log_with_time(&height, t);
                c.terrain.log_with_time(&scene::terrain_grid(t, &map), t);
                // Again with every map: a viewer that joins late gets it.
                self.scene(t, scene::tray_entity(t, self.tray_size));
                self.map = Some(map);
            }
            Job::ScoreMap { t, map } => c.score_map.log_with_time(&scene::score_image(t, map), t),
            Job::Chosen { t, action, path } => {
                let surface_z = match &self.map {
                    Some(m) => scoop_perception::start_height(m, action.x, action.y),
                    None => path.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min),
                };
                let entity = scene::chosen_entity(t, self.results + 1, &action, surface_z, &path);
                self.scene(t, entity);
            }
            Job::Tip { t, tip } => {
                c.tip.log_with_time(&scene::tip_pose(t, &tip), t);
                self.transform(t, frames::SCOOP_TIP, &tip);
            }
            Job::Transforms { t, list } => {
                let list = list
                    .iter()
                    .map(|(parent, child, iso)| scene::transform(t, parent, child, iso))
                    .collect();
                c.tf.log_with_time(&scene::transforms(list), t);
            }
            Job::Result { t, record } => {
                self.results = self.results.max(record.attempt);
                c.attempts
                    .log_with_time(&scene::attempt_sample(t, &record, self.threshold_cm3), t);
                let warning = !record.status.is_observation();
                c.log.log_with_time(
                    &scene::log_line(t, warning, scene::result_line(&record, self.threshold_cm3)),
                    t,
                );
            }
            Job::Flush(done) => {
                if let Some((path, file)) = &self.mcap {
                    if let Err(e) = file.flush() {
                        log::warn!("view: {}: {e}", path.display());
                    }
                }
                let _ = done.send(());
            }
        }
    }

    fn scene(&self, t: u64, entity: foxglove::messages::SceneEntity) {
        let update = SceneUpdate {
            deletions: vec![],
            entities: vec![entity],
        };
        self.channels.scene.log_with_time(&update, t);
    }

    /// `child` in the tray frame, on /tf.
    fn transform(&self, t: u64, child: &str, iso: &Isometry3<f64>) {
        let one = scene::transforms(vec![scene::transform(t, frames::TRAY, child, iso)]);
        self.channels.tf.log_with_time(&one, t);
    }

    fn open_mcap(&mut self, dir: &Path) -> Result<(), ViewError> {
        let folder = dir.join(sanitized(&self.episode_id));
        std::fs::create_dir_all(&folder).map_err(|source| ViewError::Io {
            path: folder.clone(),
            source,
        })?;
        let path = folder.join("view.mcap");
        // lz4: a tenth of zstd's CPU for images, on a machine the loop
        // needs both cores of.
        let options = McapWriteOptions::default().compression(Some(McapCompression::Lz4));
        let file = self
            .ctx
            .mcap_writer_with_options(options)
            .create_new_buffered_file(&path)
            .map_err(|source| ViewError::Mcap {
                path: path.clone(),
                source,
            })?;
        log::info!(
            "view: recording episode {} to {}",
            self.episode_id,
            path.display()
        );
        self.mcap = Some((path, file));
        Ok(())
    }

    fn close_mcap(&mut self) {
        if let Some((path, file)) = self.mcap.take() {
            if let Err(e) = file.close() {
                log::warn!("view: {}: {e}", path.display());
            }
        }
    }
}

/// An episode id as a folder name.
fn sanitized(id: &str) -> String {
    let s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.+".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with('.') {
        format!("episode{s}")
    } else {
        s
    }
}

/// The view yields to the loop: this thread (and threads it starts)
/// runs only on CPU time nothing else wants (SCHED_IDLE; nice 19 where
/// that is refused). Linux schedules threads, so only the caller's
/// thread changes.
pub fn yield_to_the_loop() {
    // SAFETY: plain syscalls on the calling thread (pid 0 / its own tid).
    unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        if libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) != 0 {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, 19);
        }
    }
}

/// The view's path of a planned scoop: its reference tool path's
/// positions.
pub fn tool_path(poses: &[Isometry3<f64>]) -> Vec<[f64; 3]> {
    poses
        .iter()
        .map(|p| {
            let t = p.translation.vector;
            [t.x, t.y, t.z]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_ids_become_folder_names() {
        assert_eq!(sanitized("demo-1766"), "demo-1766");
        assert_eq!(sanitized("a/b c"), "a_b_c");
        assert_eq!(sanitized("../x"), "episode.._x");
        assert_eq!(sanitized(""), "episode");
    }
}
