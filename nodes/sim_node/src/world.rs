//! A terrain, the camera over it, and how to start over on another one.

use rand_chacha::ChaCha8Rng;
use scoop_core::RgbdFrame;
use scoop_core::{scoop_tool_path, Action, ScoopTrajectoryParams};
use scoop_dataset::generate::GenerateError;
use scoop_dataset::protocol::terrains;
use scoop_dataset::{SimAssets, Split};
use scoop_sim::measure::{contents_repose, scoop_depth_view, ScoopView};
use scoop_sim::noise::rng;
use scoop_sim::render::{render_clean, Camera, CleanImage};
use scoop_sim::scoop::{ScoopExecutor, ScoopOutcome};
use scoop_sim::terrain::Terrain;
use scoop_sim::tool_contact::{ContactStep, ToolContact, ToolPose};

/// Which terrain the simulator holds.
#[derive(Clone, Debug, PartialEq)]
pub enum TerrainChoice {
    /// A terrain of the paper's protocol, by split and name, drawn as
    /// `scoop dataset generate --seed dataset_seed` draws it: the same
    /// terrain and camera as that dataset's.
    Dataset {
        split: Split,
        name: String,
        dataset_seed: u64,
    },
    /// config/terrains/<recipe>.yaml with `materials` (when the recipe names
    /// none), from a terrain seed.
    Recipe {
        recipe: String,
        materials: Vec<String>,
        seed: u64,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("split {0:?}: expected train, test or owlat")]
    Split(String),
    #[error("no terrain {name:?} in the {split} split of dataset seed {dataset_seed}; it has: {available}")]
    UnknownTerrain {
        split: &'static str,
        name: String,
        dataset_seed: u64,
        available: String,
    },
    #[error(transparent)]
    Build(#[from] GenerateError),
}

impl TerrainChoice {
    /// From the fields of a reset request or parameter file: `split` set
    /// means a dataset terrain, else `recipe`.
    pub fn from_fields(
        split: &str,
        name: &str,
        dataset_seed: u64,
        recipe: &str,
        materials: &[String],
        seed: u64,
    ) -> Result<Self, WorldError> {
        if split.is_empty() {
            return Ok(Self::Recipe {
                recipe: recipe.to_string(),
                materials: materials.to_vec(),
                seed,
            });
        }
        Ok(Self::Dataset {
            split: Split::parse(split).ok_or_else(|| WorldError::Split(split.to_string()))?,
            name: name.to_string(),
            dataset_seed,
        })
    }
}

/// A built terrain with its name and seed.
struct Built {
    terrain: Terrain,
    name: String,
    seed: u64,
}

fn build(assets: &SimAssets, choice: &TerrainChoice) -> Result<Built, WorldError> {
    match choice {
        TerrainChoice::Dataset {
            split,
            name,
            dataset_seed,
        } => {
            let specs = terrains(*split, &assets.library, *dataset_seed);
            let spec = specs.iter().find(|s| &s.name == name).ok_or_else(|| {
                WorldError::UnknownTerrain {
                    split: split.name(),
                    name: name.clone(),
                    dataset_seed: *dataset_seed,
                    available: specs
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                }
            })?;
            Ok(Built {
                terrain: assets.build(spec)?,
                name: spec.name.clone(),
                seed: spec.seed,
            })
        }
        TerrainChoice::Recipe {
            recipe,
            materials,
            seed,
        } => Ok(Built {
            terrain: assets.build_recipe(recipe, materials, *seed)?,
            name: format!("{recipe}_{}", materials.join("+")),
            seed: *seed,
        }),
    }
}

/// The simulated world a node serves: terrain, camera, noise streams.
pub struct SimWorld {
    assets: SimAssets,
    terrain: Terrain,
    terrain_name: String,
    camera: Camera,
    render_rng: ChaCha8Rng,
    /// Draws of the scoop physics (force noise, wedging, spill).
    physics_rng: ChaCha8Rng,
    /// The camera's noise-free view of the terrain as it is (None once the
    /// terrain changed): frames of a still terrain only draw noise.
    clean: Option<CleanImage>,
}

impl SimWorld {
    pub fn new(assets: SimAssets, choice: &TerrainChoice) -> Result<Self, WorldError> {
        let built = build(&assets, choice)?;
        let (camera, render_rng) = camera_for(&assets, built.seed);
        Ok(Self {
            assets,
            terrain: built.terrain,
            terrain_name: built.name,
            camera,
            render_rng,
            physics_rng: rng(built.seed, PHYSICS_STREAM),
            clean: None,
        })
    }

    /// Starts over on another terrain; on error the current one stays.
    pub fn reset(&mut self, choice: &TerrainChoice) -> Result<(), WorldError> {
        let built = build(&self.assets, choice)?;
        (self.camera, self.render_rng) = camera_for(&self.assets, built.seed);
        self.physics_rng = rng(built.seed, PHYSICS_STREAM);
        self.terrain = built.terrain;
        self.clean = None;
        self.terrain_name = built.name;
        Ok(())
    }

    /// The next camera frame, with fresh sensor noise (as
    /// scoop_sim::render::render draws it).
    pub fn capture(&mut self) -> RgbdFrame {
        let (terrain, assets, camera) = (&self.terrain, &self.assets, &self.camera);
        let clean = self.clean.get_or_insert_with(|| {
            render_clean(terrain, &assets.library, camera, &assets.sim, None)
        });
        clean.with_noise(&self.assets.sim.camera, &mut self.render_rng)
    }

    /// One control period (`dt` s) of the scoop in the terrain, the tool
    /// at `pose`.
    pub fn step_contact(
        &mut self,
        contact: &mut ToolContact,
        pose: &ToolPose,
        dt: f64,
    ) -> ContactStep {
        let executor = ScoopExecutor::new(&self.assets.sim, &self.assets.library);
        let step = contact.step(
            &executor,
            &mut self.terrain,
            pose,
            dt,
            &mut self.physics_rng,
        );
        // A scoop in progress carves; one that ended left a berm.
        if step.phase.is_some() || step.ended.is_some() {
            self.clean = None;
        }
        step
    }

    /// The scoop holding `contents` (m^3 per material) at the measurement
    /// pose, as the camera measures it (fresh noise).
    pub fn scoop_view(&mut self, contents: &[f64]) -> ScoopView {
        let volume = contents.iter().sum();
        let repose = contents_repose(&self.terrain, contents);
        scoop_depth_view(
            &self.assets.sim,
            &self.camera,
            volume,
            repose,
            &mut self.render_rng,
        )
    }

    /// What the in-process executor (dataset generation's physics along
    /// the reference path) makes of `action` on a copy of this terrain,
    /// the surface under it taken from the terrain; the world is unchanged.
    pub fn executor_outcome<R: rand::Rng>(
        &self,
        action: &Action,
        params: &ScoopTrajectoryParams,
        rng: &mut R,
    ) -> ScoopOutcome {
        let mut terrain = self.terrain.clone();
        let surface = terrain.surface_at(action.x, action.y);
        let path = scoop_tool_path(action, surface, params);
        ScoopExecutor::new(&self.assets.sim, &self.assets.library).execute(
            &mut terrain,
            &path,
            &action.gains,
            rng,
        )
    }

    /// Terrain volume (m^3) of every material together.
    pub fn terrain_volume(&self) -> f64 {
        self.terrain
            .material_volumes(&self.assets.library)
            .iter()
            .sum()
    }

    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The terrain, to build a scenario by hand (a rock placed, a plate).
    pub fn terrain_mut(&mut self) -> &mut Terrain {
        self.clean = None;
        &mut self.terrain
    }

    pub fn terrain_name(&self) -> &str {
        &self.terrain_name
    }

    pub fn assets(&self) -> &SimAssets {
        &self.assets
    }
}

/// The terrain seed's stream for scoop physics, as dataset generation
/// draws it (the draws per scoop differ: the node steps per control period).
const PHYSICS_STREAM: u64 = 5;

/// Camera and sensor-noise stream as dataset generation draws them for a
/// terrain seed (scoop_dataset::generate::collect_terrain), so the first
/// frame on a dataset terrain is that dataset's initial frame.
fn camera_for(assets: &SimAssets, seed: u64) -> (Camera, ChaCha8Rng) {
    (
        Camera::from_config(&assets.sim.camera, &mut rng(seed, 2)),
        rng(seed, 3),
    )
}
