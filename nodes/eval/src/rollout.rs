//! The adaptive loop in one process, on the simulator: the same
//! perception, model serving, planner and controller libraries as the
//! nodes, the same PatchBatch and height-map encodings between them, the
//! robot stepped by the controller library (scoop_sim_node::in_process).
//! The nodes' episode and this one differ only in transport and timing.

use std::path::Path;
use std::sync::Arc;

use scoop_controller::Platform;
use scoop_core::config::{load_yaml_section, ConfigError};
use scoop_core::{ActionGrid, RgbdFrame, ScoopRecord, ScoopStatus, ScoopTrajectoryParams};
use scoop_model::checkpoint;
use scoop_model::serving::ModelNodeConfig;
use scoop_model::serving::{GridActions, GridPredictor};
use scoop_perception::node_config::{PerceptionNodeConfig, VolumeNodeConfig};
use scoop_perception::observation::{
    check_frame, grid_poses, heightmap_from_image, patches_from_batch, tray_map_images,
    TrayObserver,
};
use scoop_perception::volume::{measure_volume, EmptyScoop, VolumeLimits};
use scoop_perception::TrayHeightmap;
use scoop_planner::episode::{Observed, Predicted};
use scoop_planner::{EpisodeGoal, LoopError, PlannedScoop, PlannerConfig, ScoopLoop};
use scoop_view::EpisodeView;

/// config/loop.yaml as a whole: each node loads its own section, the
/// in-process episode needs them all.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopConfig {
    pub perception: PerceptionNodeConfig,
    pub model: ModelNodeConfig,
    pub planner: PlannerConfig,
    pub volume: VolumeNodeConfig,
}

impl LoopConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Ok(Self {
            perception: load_yaml_section(path, "perception")?,
            model: load_yaml_section(path, "model")?,
            planner: load_yaml_section(path, "planner")?,
            volume: load_yaml_section(path, "volume")?,
        })
    }
}
use scoop_sim::measure::empty_scoop_view;
use scoop_sim::tool_contact::ToolContact;
use scoop_sim_node::arm::SimArm;
use scoop_sim_node::params::SimNodeParams;
use scoop_sim_node::robot::SimRobot;
use scoop_sim_node::{in_process, SimWorld};

/// The simulator, the robot on it and the served model.
pub struct SimLoop {
    pub world: SimWorld,
    pub robot: SimRobot,
    pub platform: Arc<Platform>,
    pub predictor: Option<GridPredictor>,
    cell: f64,
    observer: TrayObserver,
    max_invalid_depth: f64,
    empty: EmptyScoop,
    limits: VolumeLimits,
    next_observation: u64,
    /// The observation the observer's crops continue from.
    last_observation: Option<u64>,
    /// Every capture's parts, in order.
    pub capture_parts: Vec<CaptureParts>,
    /// Each attempt's tray and scores, where kept (a figure of the trial).
    pub pictures: Option<Vec<crate::trial_figure::AttemptPicture>>,
    /// The last capture's tray map in colour, while pictures are kept.
    seen: Option<TrayHeightmap>,
    /// A Foxglove view of the episode (`with_view`).
    view: Option<Arc<EpisodeView>>,
    grid: ActionGrid,
    /// The last capture's frame, camera pose and colour tray map, shown
    /// once the decision is made (the view's work must not share the CPU
    /// with the decision's).
    view_pending: Option<(RgbdFrame, nalgebra::Isometry3<f64>, TrayHeightmap)>,
    /// ns the view's clock runs ahead of the wall clock: the simulated
    /// time of the executions so far (in process they take milliseconds),
    /// so the view replays a scoop at its own pace.
    view_ahead_ns: u64,
}

/// Where one in-process capture's time went, in seconds: what the
/// perception node and the model node each do with a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaptureParts {
    /// Rendering the frame (the camera's time, not the decision's).
    pub frame_s: f64,
    /// The frame's sizes and depth checked.
    pub check_s: f64,
    /// The tray map from the depth pixels.
    pub map_s: f64,
    /// Which patches the last scoop moved, and their new crops.
    pub crop_s: f64,
    /// PatchBatch and height-map image encoded.
    pub encode_s: f64,
    /// Both decoded (the model's and the planner's side).
    pub decode_s: f64,
    /// The model's tensors and CNN features of the changed patches.
    pub features_s: f64,
    pub cropped: usize,
    /// Patches through the CNN.
    pub featured: usize,
}

impl SimLoop {
    /// `sim` gives the arm's contact model (config/sim_node.yaml).
    pub fn new(
        world: SimWorld,
        platform: Arc<Platform>,
        grid: &ActionGrid,
        predictor: Option<GridPredictor>,
        sim: &SimNodeParams,
        config: &LoopConfig,
    ) -> Result<Self, LoopError> {
        let perception = world.assets().perception;
        let k = world.camera().intrinsics;
        let empty_view = empty_scoop_view(&world.assets().sim, world.camera());
        let empty = EmptyScoop::new(
            &k,
            &empty_view.to_image(k.width as usize, k.height as usize),
        )
        .map_err(|e| LoopError::step("calibrating the empty scoop", e))?;
        let robot = Self::robot(&world, &platform, sim);
        Ok(Self {
            world,
            robot,
            platform,
            predictor,
            cell: perception.heightmap.cell,
            observer: TrayObserver::new(perception, grid_poses(grid), config.perception.recrop),
            max_invalid_depth: config.perception.max_invalid_depth,
            empty,
            limits: config.volume.limits,
            next_observation: 1,
            last_observation: None,
            capture_parts: vec![],
            pictures: None,
            seen: None,
            view: None,
            view_pending: None,
            grid: grid.clone(),
            view_ahead_ns: 0,
        })
    }

    /// Shows the episode in a Foxglove view: each observation's frame and
    /// tray map, the chosen scoop, the scoop tip while it executes, each
    /// attempt's score map and result. Only queues work for the view's
    /// own thread.
    pub fn with_view(mut self, view: Arc<EpisodeView>) -> Self {
        self.view = Some(view);
        self
    }

    fn view_now(&self) -> u64 {
        scoop_ros::clock::wall_ns() + self.view_ahead_ns
    }

    /// The simulated arm at home with its scoop, as the sim node builds it.
    pub fn robot(world: &SimWorld, platform: &Platform, sim: &SimNodeParams) -> SimRobot {
        let materials = world.assets().library.materials.len();
        let close = ScoopTrajectoryParams::paper_defaults().close_angle_deg;
        SimRobot::new(
            SimArm::new(platform.config.home.clone(), sim.arm.speed_tolerance),
            ToolContact::new(
                sim.arm.contact,
                sim.arm.default_stiffness.paper_gains(),
                close,
                materials,
            ),
        )
    }

    pub fn load_sim_params(path: &Path) -> Result<SimNodeParams, LoopError> {
        SimNodeParams::load(path, "/sim/simulator")
            .map_err(|e| LoopError::step("simulator parameters", e))
    }
}

impl ScoopLoop for SimLoop {
    async fn attempted(&mut self, report: &scoop_planner::episode::AttemptReport<'_>) {
        if let Some(view) = &self.view {
            view.attempt(self.view_now(), &self.grid, report);
        }
        if let Some(pictures) = &mut self.pictures {
            let seen = self.seen.take().unwrap_or_else(|| report.map.clone());
            pictures.push(crate::trial_figure::AttemptPicture::of(report, seen));
        }
    }

    async fn start(&mut self, goal: &EpisodeGoal) -> Result<(), LoopError> {
        self.observer.reset();
        self.last_observation = None;
        if let Some(view) = &self.view {
            view.episode(self.view_now(), &goal.episode_id, goal.threshold_cm3);
        }
        if let Some(p) = &mut self.predictor {
            p.start_episode(&goal.episode_id)
                .map_err(|e| LoopError::step("model", e))?;
        }
        Ok(())
    }

    async fn capture(&mut self, _attempt: u32, complete: bool) -> Result<Observed, LoopError> {
        let mut parts = CaptureParts::default();
        let mut clock = std::time::Instant::now();
        let mut lap = |into: &mut f64| {
            *into = clock.elapsed().as_secs_f64();
            clock = std::time::Instant::now();
        };
        let frame = self.world.capture();
        lap(&mut parts.frame_s);
        check_frame(&frame, self.max_invalid_depth)
            .map_err(|e| LoopError::step("perception", e))?;
        lap(&mut parts.check_s);
        let pose = self.world.camera().tray_from_camera;
        let map = self.observer.tray_map(&frame, &pose);
        lap(&mut parts.map_s);
        let (observation, stats) = self.observer.observe_map(map);
        parts.cropped = stats.cropped;
        lap(&mut parts.crop_s);
        let id = self.next_observation;
        self.next_observation += 1;
        // Through the messages the nodes exchange, so both see the same bytes.
        let header = scoop_msgs::std_msgs::Header::default();
        let base = self.last_observation.filter(|_| !complete);
        let batch = observation.batch(self.observer.poses(), header.clone(), id, base);
        self.last_observation = Some(id);
        let (heights, _) = tray_map_images(&observation.map, header);
        lap(&mut parts.encode_s);
        if self.pictures.is_some() {
            // The planner's map carries heights only; the figure shows colour.
            self.seen = Some(observation.map.clone());
        }
        let map = heightmap_from_image(&heights, self.cell)
            .map_err(|e| LoopError::step("perception", e))?;
        if let Some(p) = &mut self.predictor {
            let decoded = patches_from_batch(&batch).map_err(|e| LoopError::step("model", e))?;
            lap(&mut parts.decode_s);
            let patches = decoded.patches;
            parts.featured = match &decoded.delta {
                None => p.observe(id, patches.rgb, patches.depth),
                Some(d) => p.observe_changed(id, d.base, &d.index, &patches.rgb, &patches.depth),
            }
            .map_err(|e| LoopError::step("model", e))?;
            lap(&mut parts.features_s);
        }
        self.capture_parts.push(parts);
        if self.view.is_some() {
            // Moved, not copied.
            self.view_pending = Some((frame, pose, observation.map));
        }
        Ok(Observed {
            observation_id: id,
            map,
            frame_s: parts.frame_s,
        })
    }

    async fn predict(
        &mut self,
        _episode_id: &str,
        observation_id: u64,
        support_size: usize,
    ) -> Result<Option<Predicted>, LoopError> {
        let p = self
            .predictor
            .as_ref()
            .ok_or_else(|| LoopError::step("model", "this policy needs a model; none is loaded"))?;
        if p.support().len() != support_size {
            return Err(LoopError::step(
                "model",
                format!(
                    "conditioned on {} results, the episode has {support_size}",
                    p.support().len()
                ),
            ));
        }
        let prediction = p
            .predict(observation_id)
            .map_err(|e| LoopError::step("model", e))?;
        Ok(Some(Predicted {
            std: prediction.std_cm3(),
            mean: prediction.mean_cm3,
        }))
    }

    async fn arm_joints(&mut self) -> Result<Option<Vec<f64>>, LoopError> {
        Ok(Some(self.robot.arm.joints().to_vec()))
    }

    async fn execute(
        &mut self,
        planned: &PlannedScoop,
    ) -> Result<(ScoopStatus, String), LoopError> {
        // What the controller announces on /scoop/executing_trajectory.
        self.robot.contact.gains = planned.action.gains;
        let start = self.view_now();
        if let Some(view) = &self.view {
            if let Some((frame, pose, map)) = self.view_pending.take() {
                view.observation(start, frame, Some(pose));
                view.tray_map(start, map);
            }
            let path = scoop_view::tool_path(&planned.trajectory.poses);
            view.chosen(start, planned.action, path);
        }
        let view = self.view.clone();
        let run = in_process::execute(
            &self.platform,
            &mut self.world,
            &mut self.robot,
            &planned.trajectory,
            |_, _, state, sim_s, _| {
                if let Some(view) = &view {
                    view.tip(start + (sim_s * 1e9) as u64, state.tip);
                }
            },
        );
        self.view_ahead_ns += (run.seconds * 1e9) as u64;
        if run.ended.len() > 1 {
            // A blade that rode out of the soil and back in: the scoop
            // carries the earlier take into the later contact.
            log::debug!(
                "{} soil contacts in one goal ({:?}): (status, depth m, cm^3) {:?}",
                run.ended.len(),
                run.result.outcome,
                run.ended
                    .iter()
                    .map(|o| (o.status, o.achieved_depth, o.volume * 1e6))
                    .collect::<Vec<_>>()
            );
        }
        Ok((run.result.outcome, run.result.reason))
    }

    async fn measure(
        &mut self,
        _episode_id: &str,
        _attempt: u32,
    ) -> Result<Result<f64, String>, LoopError> {
        let k = self.world.camera().intrinsics;
        let view = self.world.scoop_view(self.robot.contact.held());
        let image = view.to_image(k.width as usize, k.height as usize);
        let pose = self.world.camera().tray_from_camera;
        Ok(measure_volume(&self.empty, &k, &pose, &image, &self.limits)
            .map(|m| m.volume_cm3)
            .map_err(|e| e.to_string()))
    }

    async fn record(&mut self, record: &ScoopRecord) -> Result<(), LoopError> {
        if let (Some(p), true) = (&mut self.predictor, record.status.is_observation()) {
            let index = record.action.grid_index.ok_or_else(|| {
                LoopError::step(
                    "model",
                    format!("attempt {}: an action off the grid", record.attempt),
                )
            })?;
            p.condition(
                record.attempt,
                record.observation_id,
                index,
                record.volume_cm3 as f32,
            )
            .map_err(|e| LoopError::step("model", e))?;
        }
        Ok(())
    }
}

/// A checkpoint served over `grid`, as the model node serves it.
pub fn predictor_from_checkpoint(
    dir: &Path,
    grid: &ActionGrid,
    keep: usize,
    journal: Option<std::path::PathBuf>,
) -> Result<GridPredictor, LoopError> {
    let (model, card) =
        checkpoint::load(dir, None, tch::Device::Cpu).map_err(|e| LoopError::step("model", e))?;
    GridPredictor::new(
        model,
        GridActions::from_grid(grid),
        (card.patch.rows as usize, card.patch.cols as usize),
        keep,
        journal,
        tch::Device::Cpu,
    )
    .map_err(|e| LoopError::step("model", e))
}

/// `scoop bench loop`: in-process episodes (kCMD, UCB) on training-like
/// terrains, `attempts` each (B out of reach); where each attempt's
/// decision time goes, the first attempt on a terrain (every patch new)
/// apart from the later ones (only the patches over moved ground).
/// Markdown.
#[allow(clippy::too_many_arguments)]
pub fn bench(
    assets_dir: &Path,
    checkpoint_dir: &Path,
    platform: Arc<Platform>,
    grid: &ActionGrid,
    trajectory: &ScoopTrajectoryParams,
    sim: &SimNodeParams,
    config: &LoopConfig,
    terrains: &[(&str, u64)],
    attempts: u32,
    view: Option<Arc<EpisodeView>>,
) -> Result<String, LoopError> {
    use scoop_planner::episode::{timings_markdown, AttemptTimings};
    use scoop_planner::{run_episode, Policy};
    let mut all: Vec<AttemptTimings> = vec![];
    let mut first: Vec<AttemptTimings> = vec![];
    let mut later: Vec<AttemptTimings> = vec![];
    let (mut first_parts, mut later_parts) = (vec![], vec![]);
    let mut lines = String::new();
    for &(material, seed) in terrains {
        let assets = scoop_dataset::SimAssets::load(assets_dir)
            .map_err(|e| LoopError::step("simulator config", e))?;
        let choice = scoop_sim_node::TerrainChoice::Recipe {
            recipe: "single".into(),
            materials: vec![material.into()],
            seed,
        };
        let world = SimWorld::new(assets, &choice).map_err(|e| LoopError::step("terrain", e))?;
        let predictor =
            predictor_from_checkpoint(checkpoint_dir, grid, config.model.keep_observations, None)?;
        let mut lp = SimLoop::new(world, platform.clone(), grid, Some(predictor), sim, config)?;
        if let Some(v) = &view {
            lp = lp.with_view(v.clone());
        }
        let goal = EpisodeGoal {
            episode_id: format!("bench-{material}-{seed}"),
            threshold_cm3: 1e9,
            max_attempts: attempts,
            policy: Policy::Ucb,
            ucb_gamma: config.planner.ucb_gamma,
        };
        let o = futures::executor::block_on(run_episode(
            &mut lp,
            &platform,
            grid,
            trajectory,
            &config.planner,
            &goal,
        ))?;
        let volumes: Vec<String> = o
            .records
            .iter()
            .map(|r| format!("{:.1}", r.volume_cm3))
            .collect();
        lines.push_str(&format!(
            "- single {material} (seed {seed}): {} attempts, {} cm^3\n",
            o.records.len(),
            volumes.join(", ")
        ));
        if let Some((one, rest)) = o.timings.split_first() {
            first.push(one.clone());
            later.extend(rest.iter().cloned());
        }
        if let Some((one, rest)) = lp.capture_parts.split_first() {
            first_parts.push(*one);
            later_parts.extend_from_slice(rest);
        }
        all.extend(o.timings);
    }
    let median = |of: &[AttemptTimings], f: &dyn Fn(&AttemptTimings) -> f64| median_of(of, f) * 1e3;
    let mut md = format!(
        "# The adaptive loop in one process\n\n`scoop bench loop`: kCMD (UCB, gamma {}) episodes on the simulator, {attempts} attempts each (B out of reach); {} attempts. The same libraries and encodings as the nodes (PatchBatch and height map through their messages), no transport. Foxglove view: {}.\n\n",
        config.planner.ucb_gamma,
        all.len(),
        match &view {
            Some(v) => format!("on ({} updates dropped)", v.dropped()),
            None => "off".into(),
        }
    );
    md.push_str(&lines);
    md.push_str("\nMedian per attempt, ms. Frame: rendering it (the camera's time, not the decision's). From the frame: capture (tray map, the patches over moved ground cropped again, PatchBatch encode + decode, the model's tensors and CNN features of the changed patches), predict (11,520 actions), plan (scores + feasibility); decision = capture + predict + plan (target <= 40 ms).\n\n| attempts | n | frame | capture | predict | plan | decision |\n|---|---|---|---|---|---|---|\n");
    for (name, of) in [
        ("first on a terrain", &first),
        ("later", &later),
        ("all", &all),
    ] {
        md.push_str(&format!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |\n",
            of.len(),
            median(of, &|t| t.frame_s),
            median(of, &|t| t.capture_s),
            median(of, &|t| t.predict_s),
            median(of, &|t| t.plan_s),
            median(of, &|t| t.decision_s()),
        ));
    }
    md.push('\n');
    md.push_str(&parts_markdown(&first_parts, &later_parts));
    md.push('\n');
    md.push_str(&timings_markdown(&all));
    Ok(md)
}

/// The capture's parts, medians in ms, the first attempt on a terrain and
/// the later ones in columns.
fn parts_markdown(first: &[CaptureParts], later: &[CaptureParts]) -> String {
    let rows: [(&str, &dyn Fn(&CaptureParts) -> f64, f64); 8] = [
        ("frame checked (sizes, invalid depth)", &|p| p.check_s, 1e3),
        ("tray map from the depth pixels", &|p| p.map_s, 1e3),
        (
            "moved ground found, its patches cropped again",
            &|p| p.crop_s,
            1e3,
        ),
        (
            "PatchBatch and height-map image encoded",
            &|p| p.encode_s,
            1e3,
        ),
        ("both decoded", &|p| p.decode_s, 1e3),
        (
            "model: tensors and CNN features of changed patches",
            &|p| p.features_s,
            1e3,
        ),
        ("patches cropped (count)", &|p| p.cropped as f64, 1.0),
        (
            "patches through the CNN (count)",
            &|p| p.featured as f64,
            1.0,
        ),
    ];
    let mut md = format!(
        "The capture's parts (median, ms unless a count; first attempts: {}, later: {}):\n\n| part | first on a terrain | later |\n|---|---|---|\n",
        first.len(),
        later.len()
    );
    for (name, f, scale) in rows {
        md.push_str(&format!(
            "| {name} | {:.1} | {:.1} |\n",
            median_of(first, f) * scale,
            median_of(later, f) * scale
        ));
    }
    md
}

/// The upper median of `f` over `of` (NaN when empty).
fn median_of<T>(of: &[T], f: &dyn Fn(&T) -> f64) -> f64 {
    let mut v: Vec<f64> = of.iter().map(f).collect();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}
