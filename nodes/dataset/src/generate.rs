//! Dataset generation: the paper's collection protocol run on the simulator.
//!
//! Per terrain: build it from its recipe and seed, place the camera (with
//! tilt jitter), render the initial RGB-D frame, then 100 random scoops
//! (x, y uniform over the action grid's area, one of 8 yaws, depth
//! U(0.03, 0.08) m, random stiffness). Each scoop's patch is cropped from
//! its pre-scoop observation, its start height read from that
//! observation's height map, its trajectory executed by the physics and
//! its volume measured from depth at the measurement pose.
//!
//! Training scoops act on the evolving terrain, each with its own freshly
//! rendered pre-scoop observation, as in the lab. Test and OWLAT scoops are
//! each executed on a fresh copy of the initial terrain, so every recorded
//! reward belongs to the one initial image the simulated deployment crops
//! from: a simulator can do this, a lab cannot.
//!
//! With a platform to plan by (`GenerateOptions::planned_by`), a drawn
//! scoop is kept only if that arm's planner accepts its path from the
//! observation's start height (IK, the tray's floor and walls, the
//! workspace: `Platform::timed_trajectory_from`, as the loop's planner
//! checks every candidate); a refused draw is drawn again, counted by
//! cause in the manifest. A robot collects its data this way, so the
//! database then holds no scoop the loop would refuse to carry out.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use scoop_core::config::ConfigError;
use scoop_core::{scoop_tool_path, Action, ScoopConfig, ScoopStatus, Stiffness};
use scoop_perception::{crop_patches, start_height, PerceptionConfig, TrayHeightmap};
use scoop_sim::config::SimConfig;
use scoop_sim::material::MaterialLibrary;
use scoop_sim::measure::{contents_repose, dominant_material, measure_volume};
use scoop_sim::noise::rng;
use scoop_sim::recipe::{build_terrain, RecipeError, TerrainRecipe};
use scoop_sim::render::{render, render_region, Camera};
use scoop_sim::scoop::ScoopExecutor;
use scoop_sim::terrain::Terrain;

use crate::format::{
    write_split, DatasetError, Manifest, SplitData, SplitEntry, FORMAT_NAME, FORMAT_VERSION,
};
use crate::protocol::{terrains, Split, TerrainSpec};

/// Everything generation reads from config/.
#[derive(Clone, Debug)]
pub struct SimAssets {
    pub config_dir: PathBuf,
    pub library: MaterialLibrary,
    pub sim: SimConfig,
    pub perception: PerceptionConfig,
    pub scoop: ScoopConfig,
    pub config_hash: String,
}

#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Recipe(#[from] RecipeError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{0}")]
    Other(String),
}

impl SimAssets {
    /// Loads config/materials.yaml, sim.yaml, perception.yaml, scoop.yaml
    /// (the `scoop` section of its ROS parameters) from `dir`, and hashes
    /// them together with every terrain recipe.
    pub fn load(dir: &Path) -> Result<Self, GenerateError> {
        let library = MaterialLibrary::load(&dir.join("materials.yaml"))?;
        let sim = SimConfig::load(&dir.join("sim.yaml"))?;
        let perception = PerceptionConfig::load(&dir.join("perception.yaml"))?;
        // Read as the nodes read it: a ROS 2 parameter file, for a node of
        // the suite's namespace.
        let scoop: ScoopConfig = scoop_core::ParamFile::load(&dir.join("scoop.yaml"))
            .and_then(|p| p.get("/scoop/dataset", "scoop"))
            .map_err(|e| match e {
                scoop_core::ParamError::Config(c) => GenerateError::Config(c),
                other => GenerateError::Other(other.to_string()),
            })?;
        let mut files: Vec<PathBuf> = [
            "materials.yaml",
            "sim.yaml",
            "perception.yaml",
            "scoop.yaml",
        ]
        .iter()
        .map(|f| dir.join(f))
        .collect();
        let mut recipes: Vec<PathBuf> = std::fs::read_dir(dir.join("terrains"))
            .map_err(|e| GenerateError::Other(format!("{}: {e}", dir.join("terrains").display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
            .collect();
        recipes.sort();
        files.extend(recipes);
        let mut hasher = Sha256::new();
        for f in &files {
            let bytes = std::fs::read(f)
                .map_err(|e| GenerateError::Other(format!("{}: {e}", f.display())))?;
            hasher.update(
                f.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
                    .as_bytes(),
            );
            hasher.update(&bytes);
        }
        Ok(Self {
            config_dir: dir.to_path_buf(),
            library,
            sim,
            perception,
            scoop,
            config_hash: hex::encode(hasher.finalize()),
        })
    }

    pub fn recipe_for(&self, spec: &TerrainSpec) -> Result<TerrainRecipe, GenerateError> {
        self.recipe_named(&spec.recipe, &spec.materials)
    }

    /// config/terrains/<recipe>.yaml, with `materials` when the recipe
    /// names none. `recipe` is a file stem: letters, digits, `_` and `-`.
    pub fn recipe_named(
        &self,
        recipe: &str,
        materials: &[String],
    ) -> Result<TerrainRecipe, GenerateError> {
        if recipe.is_empty()
            || !recipe
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(GenerateError::Other(format!(
                "terrain recipe {recipe:?}: not a recipe name (a file stem of {})",
                self.config_dir.join("terrains").display()
            )));
        }
        let loaded = TerrainRecipe::load(
            &self
                .config_dir
                .join("terrains")
                .join(format!("{recipe}.yaml")),
        )?;
        Ok(if loaded.materials.is_empty() {
            loaded.with_materials(&materials.iter().map(String::as_str).collect::<Vec<_>>())
        } else {
            loaded
        })
    }

    /// The terrain `recipe` (see [`SimAssets::recipe_named`]) builds from `seed`.
    pub fn build_recipe(
        &self,
        recipe: &str,
        materials: &[String],
        seed: u64,
    ) -> Result<Terrain, GenerateError> {
        Ok(build_terrain(
            &self.recipe_named(recipe, materials)?,
            &self.library,
            &self.sim,
            seed,
        )?)
    }

    pub fn build(&self, spec: &TerrainSpec) -> Result<Terrain, GenerateError> {
        self.build_recipe(&spec.recipe, &spec.materials, spec.seed)
    }

    /// The area dataset actions are drawn from: the action grid's extent
    /// plus half a grid step, so the paths stay inside the tray.
    pub fn action_area(&self) -> ([f64; 2], [f64; 2]) {
        let g = &self.scoop.action_grid;
        let half = |a: &scoop_core::AxisSpec| {
            if a.count > 1 {
                (a.stop - a.start) / (a.count - 1) as f64 / 2.0
            } else {
                0.0
            }
        };
        (
            [g.x.start - half(&g.x), g.x.stop + half(&g.x)],
            [g.y.start - half(&g.y), g.y.stop + half(&g.y)],
        )
    }
}

#[derive(Clone, Debug)]
pub struct GenerateOptions {
    pub out: PathBuf,
    pub seed: u64,
    pub splits: Vec<Split>,
    pub scoops_per_terrain: usize,
    /// An ablation of the protocol: training scoops, too, each from the
    /// initial terrain instead of on the terrain as earlier scoops left it
    /// (the test split's way; the manifest records it per split).
    pub fresh_train_terrain: bool,
    /// How the training split's scoops are drawn (the paper's: each on
    /// its own; test and OWLAT splits always are).
    pub train_sampling: ScoopSampling,
    /// Collect only scoops an arm can plan: the platform per split (None:
    /// every drawn scoop runs through the physics, the default protocol).
    pub planned_by: Option<SplitPlatforms>,
    pub progress: bool,
}

/// The arm whose planner a split's scoops must pass: the lab's arm for
/// training and test, the testbed's for OWLAT. Held as files: a
/// `Platform`'s kinematic chain keeps joint state and cannot be shared by
/// the threads that collect terrains, so each terrain loads its own.
#[derive(Clone, Debug)]
pub struct SplitPlatforms {
    pub lab: PathBuf,
    pub owlat: PathBuf,
    /// The repository root the platforms' URDF paths are relative to.
    pub root: PathBuf,
    /// The platforms' names (lab, OWLAT), read when they were first loaded.
    names: [String; 2],
}

impl SplitPlatforms {
    /// `<config_dir>/platforms/uiuc_ur5e.yaml` and `owlat_wam.yaml`, their
    /// URDFs relative to `root` (the repository's); both loaded once here,
    /// so a bad file is an error before any terrain is collected.
    pub fn new(config_dir: &Path, root: &Path) -> Result<Self, GenerateError> {
        let mut platforms = Self {
            lab: config_dir.join("platforms/uiuc_ur5e.yaml"),
            owlat: config_dir.join("platforms/owlat_wam.yaml"),
            root: root.to_path_buf(),
            names: Default::default(),
        };
        platforms.names = [
            platforms.load(Split::Train)?.config.name,
            platforms.load(Split::Owlat)?.config.name,
        ];
        Ok(platforms)
    }

    /// The platform `split`'s scoops are planned by.
    pub fn load(&self, split: Split) -> Result<scoop_controller::Platform, GenerateError> {
        let path = match split {
            Split::Owlat => &self.owlat,
            Split::Train | Split::Test => &self.lab,
        };
        scoop_controller::Platform::load(path, &self.root)
            .map_err(|e| GenerateError::Other(format!("{}: {e}", path.display())))
    }

    /// The name of the platform `split`'s scoops are planned by.
    pub fn name(&self, split: Split) -> &str {
        match split {
            Split::Owlat => &self.names[1],
            Split::Train | Split::Test => &self.names[0],
        }
    }
}

/// Most draws for one scoop before a terrain is given up as unplannable.
/// The paper draws "until planning is successful"; this only bounds a
/// terrain that has nothing plannable left. A training terrain dug by 90
/// scoops can refuse most draws (seen: 200 in a row on a Partition
/// terrain, the fill under the blade too thin), so the bound is generous.
pub const MAX_DRAWS_PER_SCOOP: usize = 2000;

/// Whether `platform`'s planner accepts the scoop's path from the start
/// height `map` gives it.
pub fn plan_check(
    platform: &scoop_controller::Platform,
    assets: &SimAssets,
    map: &TrayHeightmap,
    action: &Action,
) -> Result<(), scoop_planner::Refusal> {
    platform
        .timed_trajectory_from(
            action,
            start_height(map, action.x, action.y),
            &assets.scoop.trajectory,
            None,
        )
        .map(|_| ())
        .map_err(scoop_planner::Refusal::Path)
}

/// How a terrain's scoops are drawn: in groups that sweep the same ground
/// (one drag direction, starts within `spread_m` of the group's first in
/// x and in y; depth and stiffness drawn per scoop), or each on its own
/// (`group` 1, the paper's protocol). An ablation of the training
/// protocol: 100 independent scoops give a scoop on average 0.4 others
/// over its ground, too few to learn from that outcomes there are shared.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoopSampling {
    pub group: usize,
    pub spread_m: f64,
}

impl Default for ScoopSampling {
    fn default() -> Self {
        Self::INDEPENDENT
    }
}

impl ScoopSampling {
    pub const INDEPENDENT: Self = Self {
        group: 1,
        spread_m: 0.0,
    };

    /// A sampling of groups of `group` scoops within `spread_m`; names the
    /// value that is out of range.
    pub fn grouped(group: usize, spread_m: f64) -> Result<Self, GenerateError> {
        if group == 0 {
            return Err(GenerateError::Other(format!(
                "train group size {group}: at least 1 scoop per group"
            )));
        }
        if !(0.0..=0.2).contains(&spread_m) {
            return Err(GenerateError::Other(format!(
                "train group spread {spread_m} m: expected 0 to 0.2 m"
            )));
        }
        Ok(Self { group, spread_m })
    }

    /// Scoop `k` of a terrain. `group_first` carries the first scoop of
    /// the current group from one call to the next (None before the first).
    pub fn draw<R: Rng>(
        &self,
        assets: &SimAssets,
        k: usize,
        group_first: &mut Option<Action>,
        r: &mut R,
    ) -> Action {
        let mut action = random_action(assets, r);
        match group_first {
            Some(first) if !k.is_multiple_of(self.group.max(1)) => {
                let (xr, yr) = assets.action_area();
                let spread = self.spread_m;
                let (dx, dy) = if spread > 0.0 {
                    (
                        r.random_range(-spread..=spread),
                        r.random_range(-spread..=spread),
                    )
                } else {
                    (0.0, 0.0)
                };
                action.x = (first.x + dx).clamp(xr[0], xr[1]);
                action.y = (first.y + dy).clamp(yr[0], yr[1]);
                action.yaw = first.yaw;
            }
            _ => *group_first = Some(action),
        }
        action
    }
}

/// One recorded scoop.
#[derive(Clone, Debug)]
pub struct ScoopRow {
    pub action: [f32; 5],
    pub volume_cm3: f32,
    pub true_volume_cm3: f32,
    pub status: ScoopStatus,
    pub reason: String,
    pub dominant_material: i32,
    pub patch_rgb: Vec<u8>,
    pub patch_depth: Vec<f32>,
}

/// One terrain's initial observation and scoops.
#[derive(Clone, Debug)]
pub struct TerrainData {
    pub frame: scoop_core::RgbdFrame,
    pub camera: Camera,
    pub scoops: Vec<ScoopRow>,
    /// Draws the planner refused, by cause (empty without one).
    pub refused_draws: std::collections::BTreeMap<String, usize>,
}

/// The tray box a scoop's patch lies in, with a margin for bilinear
/// sampling and hole filling at its edge.
pub fn patch_window(assets: &SimAssets, action: &Action) -> (f64, f64, f64, f64) {
    let g = &assets.perception.patch;
    let r = g.length.hypot(g.width / 2.0) + 3.0 * assets.perception.heightmap.cell + 0.01;
    (action.x - r, action.y - r, action.x + r, action.y + r)
}

/// Draws a random dataset action.
pub fn random_action<R: Rng>(assets: &SimAssets, r: &mut R) -> Action {
    let (xr, yr) = assets.action_area();
    let yaws = assets.scoop.action_grid.yaw_deg.values();
    let stiffness = if r.random::<bool>() {
        Stiffness::Hard
    } else {
        Stiffness::Soft
    };
    let gains = assets
        .scoop
        .stiffness
        .gains(stiffness)
        .expect("validated config has both levels");
    Action {
        x: r.random_range(xr[0]..xr[1]),
        y: r.random_range(yr[0]..yr[1]),
        yaw: yaws[r.random_range(0..yaws.len())].to_radians(),
        depth: r.random_range(0.03..0.08),
        stiffness,
        gains,
        grid_index: None,
    }
}

/// The patch a dataset row keeps for a scoop at `(x, y, yaw)`, cropped
/// from the observation's map by the perception library.
pub fn scoop_patch(
    map: &TrayHeightmap,
    pose: (f64, f64, f64),
    patch: &scoop_perception::PatchGeometry,
) -> scoop_perception::Patches {
    crop_patches(map, &[pose], patch)
}

/// Executes one scoop from an observation: crop, plan from the measured
/// start height, run the physics, measure. Returns the row and the outcome.
pub fn scoop_from_observation<R: Rng>(
    assets: &SimAssets,
    terrain: &mut Terrain,
    map: &TrayHeightmap,
    camera: &Camera,
    action: &Action,
    r: &mut R,
) -> (ScoopRow, scoop_sim::scoop::ScoopOutcome) {
    let patch = scoop_patch(
        map,
        (action.x, action.y, action.yaw),
        &assets.perception.patch,
    );
    let path = scoop_tool_path(
        action,
        start_height(map, action.x, action.y),
        &assets.scoop.trajectory,
    );
    let outcome =
        ScoopExecutor::new(&assets.sim, &assets.library).execute(terrain, &path, &action.gains, r);
    let dominant = dominant_material(&outcome.contents).map_or(-1, |m| m as i32);
    let repose = contents_repose(terrain, &outcome.contents);
    let measured = if outcome.volume > 0.0 {
        measure_volume(&assets.sim, camera, outcome.volume, repose, r).max(0.0)
    } else {
        0.0
    };
    let row = ScoopRow {
        action: [
            action.x as f32,
            action.y as f32,
            action.yaw as f32,
            action.depth as f32,
            action.stiffness.code() as f32,
        ],
        volume_cm3: (measured * 1e6) as f32,
        true_volume_cm3: (outcome.volume * 1e6) as f32,
        status: outcome.status,
        reason: outcome.reason.clone(),
        dominant_material: dominant,
        patch_rgb: patch.rgb,
        patch_depth: patch.depth,
    };
    (row, outcome)
}

/// Collects one terrain's data (deterministic in `spec.seed`).
pub fn collect_terrain(
    assets: &SimAssets,
    spec: &TerrainSpec,
    split: Split,
    scoops: usize,
    progress: &ProgressBar,
) -> Result<TerrainData, GenerateError> {
    collect_terrain_as(
        assets,
        spec,
        split.fresh_terrain_per_scoop(),
        ScoopSampling::INDEPENDENT,
        None,
        scoops,
        progress,
    )
}

/// `collect_terrain` with each scoop from the initial terrain (`fresh`)
/// or on the terrain as the earlier scoops left it, and only scoops
/// `planner` accepts (when given).
pub fn collect_terrain_as(
    assets: &SimAssets,
    spec: &TerrainSpec,
    fresh: bool,
    sampling: ScoopSampling,
    planner: Option<&scoop_controller::Platform>,
    scoops: usize,
    progress: &ProgressBar,
) -> Result<TerrainData, GenerateError> {
    let mut terrain = assets.build(spec)?;
    let initial = terrain.clone();
    let camera = Camera::from_config(&assets.sim.camera, &mut rng(spec.seed, 2));
    let mut r_render = rng(spec.seed, 3);
    let mut r_action = rng(spec.seed, 4);
    let mut r_physics = rng(spec.seed, 5);
    let frame = render(
        &terrain,
        &assets.library,
        &camera,
        &assets.sim,
        &mut r_render,
    );
    let initial_map = TrayHeightmap::from_rgbd(
        &frame,
        &camera.tray_from_camera,
        &assets.perception.heightmap,
    );
    let mut rows = Vec::with_capacity(scoops);
    let mut refused_draws = std::collections::BTreeMap::new();
    let mut group_first: Option<Action> = None;
    for k in 0..scoops {
        let mut draws = 0;
        let (action, window_map) = loop {
            let action = sampling.draw(assets, k, &mut group_first, &mut r_action);
            // Only the patch is kept of a training observation, so only the
            // part of the frame that sees it is rendered and mapped (the
            // same pixels and cells as a full frame there; tested).
            let window_map = (!fresh).then(|| {
                let window = patch_window(assets, &action);
                if k == 0 {
                    TrayHeightmap::from_rgbd_window(
                        &frame,
                        &camera.tray_from_camera,
                        &assets.perception.heightmap,
                        window,
                    )
                } else {
                    let observation = render_region(
                        &terrain,
                        &assets.library,
                        &camera,
                        &assets.sim,
                        Some(window),
                        &mut r_render,
                    );
                    TrayHeightmap::from_rgbd_window(
                        &observation,
                        &camera.tray_from_camera,
                        &assets.perception.heightmap,
                        window,
                    )
                }
            });
            let Some(platform) = planner else {
                break (action, window_map);
            };
            let map = window_map.as_ref().unwrap_or(&initial_map);
            match plan_check(platform, assets, map, &action) {
                Ok(()) => break (action, window_map),
                Err(refusal) => {
                    *refused_draws
                        .entry(refusal.cause().name().to_string())
                        .or_insert(0) += 1;
                    draws += 1;
                    if draws >= MAX_DRAWS_PER_SCOOP {
                        return Err(GenerateError::Other(format!(
                            "terrain {} (seed {}): {} draws for scoop {k} refused by the {} planner (last: {refusal})",
                            spec.recipe, spec.seed, draws, platform.config.name
                        )));
                    }
                }
            }
        };
        let row = match window_map {
            None => {
                let (row, outcome) = scoop_from_observation(
                    assets,
                    &mut terrain,
                    &initial_map,
                    &camera,
                    &action,
                    &mut r_physics,
                );
                terrain.restore_window(&initial, outcome.window);
                row
            }
            Some(map) => {
                scoop_from_observation(assets, &mut terrain, &map, &camera, &action, &mut r_physics)
                    .0
            }
        };
        rows.push(row);
        progress.inc(1);
    }
    Ok(TerrainData {
        frame,
        camera,
        scoops: rows,
        refused_draws,
    })
}

fn pack(datas: &[TerrainData]) -> (SplitData, Vec<String>) {
    let mut s = SplitData::default();
    let mut reasons = Vec::new();
    for (t, d) in datas.iter().enumerate() {
        let k = d.frame.intrinsics;
        s.frame_size = (k.width as usize, k.height as usize);
        s.frame_rgb.extend_from_slice(&d.frame.rgb);
        s.frame_depth.extend_from_slice(&d.frame.depth);
        s.camera_k.push([k.fx, k.fy, k.cx, k.cy]);
        let m = d.camera.tray_from_camera.to_homogeneous();
        let mut pose = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                pose[r * 4 + c] = m[(r, c)];
            }
        }
        s.tray_from_camera.push(pose);
        for row in &d.scoops {
            s.actions.push(row.action);
            s.volume_cm3.push(row.volume_cm3);
            s.true_volume_cm3.push(row.true_volume_cm3);
            s.status.push(row.status.code());
            s.terrain.push(t as i32);
            s.dominant_material.push(row.dominant_material);
            s.patch_rgb.extend_from_slice(&row.patch_rgb);
            s.patch_depth.extend_from_slice(&row.patch_depth);
            reasons.push(row.reason.clone());
        }
    }
    (s, reasons)
}

/// Generates the requested splits into `options.out`; returns the manifest.
pub fn generate(assets: &SimAssets, options: &GenerateOptions) -> Result<Manifest, GenerateError> {
    std::fs::create_dir_all(&options.out).map_err(|error| DatasetError::Io {
        path: options.out.clone(),
        error,
    })?;
    let plans: Vec<(Split, Vec<TerrainSpec>)> = options
        .splits
        .iter()
        .map(|s| (*s, terrains(*s, &assets.library, options.seed)))
        .collect();
    let total: usize = plans
        .iter()
        .map(|(_, t)| t.len() * options.scoops_per_terrain)
        .sum();
    let progress = if options.progress {
        ProgressBar::new(total as u64)
    } else {
        ProgressBar::hidden()
    };
    progress.set_style(
        ProgressStyle::with_template(
            "{msg:>6} [{bar:40}] {pos}/{len} scoops  {per_sec}  eta {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut manifest = empty_manifest(assets, options.seed, options.scoops_per_terrain);
    for (split, specs) in plans {
        progress.set_message(split.name());
        let fresh = split.fresh_terrain_per_scoop()
            || (options.fresh_train_terrain && split == Split::Train);
        let sampling = if split == Split::Train {
            options.train_sampling
        } else {
            ScoopSampling::INDEPENDENT
        };
        let planner = options.planned_by.as_ref();
        let datas = specs
            .par_iter()
            .map(|spec| {
                let platform = planner.map(|p| p.load(split)).transpose()?;
                collect_terrain_as(
                    assets,
                    spec,
                    fresh,
                    sampling,
                    platform.as_ref(),
                    options.scoops_per_terrain,
                    &progress,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        write_terrains(
            &options.out,
            &mut manifest,
            split.name(),
            specs,
            &datas,
            fresh,
            sampling,
            planner.map(|p| p.name(split)),
        )?;
    }
    progress.finish_and_clear();
    write_manifest(&options.out, &manifest)?;
    Ok(manifest)
}

/// A manifest of no splits yet, for data made with `assets`.
pub fn empty_manifest(assets: &SimAssets, seed: u64, scoops_per_terrain: usize) -> Manifest {
    Manifest {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        seed,
        config_hash: assets.config_hash.clone(),
        scoops_per_terrain,
        patch: assets.perception.patch,
        material_names: assets
            .library
            .materials
            .iter()
            .map(|m| m.name.clone())
            .collect(),
        splits: Default::default(),
    }
}

/// Writes the terrains' scoops as split `name` (`<out>/<name>.safetensors`)
/// and enters it in `manifest`: the writer of generated splits and of
/// recorded sessions (`sessions`).
pub fn write_terrains(
    out: &Path,
    manifest: &mut Manifest,
    name: &str,
    specs: Vec<TerrainSpec>,
    datas: &[TerrainData],
    fresh_terrain_per_scoop: bool,
    sampling: ScoopSampling,
    planned_by: Option<&str>,
) -> Result<(), GenerateError> {
    let (data, reasons) = pack(datas);
    let planned_by = planned_by.map(|platform| {
        let mut refused_draws = std::collections::BTreeMap::new();
        for d in datas {
            for (cause, n) in &d.refused_draws {
                *refused_draws.entry(cause.clone()).or_insert(0) += n;
            }
        }
        crate::format::PlannedCollection {
            platform: platform.to_string(),
            refused_draws,
        }
    });
    let file = format!("{name}.safetensors");
    write_split(&out.join(&file), &data, &manifest.patch)?;
    manifest.splits.insert(
        name.to_string(),
        SplitEntry {
            file,
            scoops: data.len(),
            terrains: specs,
            reasons,
            fresh_terrain_per_scoop,
            sampling,
            planned_by,
        },
    );
    Ok(())
}

/// `<out>/manifest.json`.
pub fn write_manifest(out: &Path, manifest: &Manifest) -> Result<(), GenerateError> {
    let path = out.join("manifest.json");
    let text =
        serde_json::to_string_pretty(manifest).map_err(|e| GenerateError::Other(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|error| DatasetError::Io { path, error })?;
    Ok(())
}
