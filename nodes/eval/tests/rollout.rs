//! The adaptive loop in process on the simulator (what the nodes run over
//! DDS): an episode with the shipped kCMD checkpoint reaches B on a
//! training-like terrain, and conditioning is what the model sees.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use futures::executor::block_on;
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ParamFile, ScoopConfig};
use scoop_dataset::SimAssets;
use scoop_eval::rollout::{LoopConfig, SimLoop};
use scoop_model::checkpoint;
use scoop_model::serving::{GridActions, GridPredictor};
use scoop_planner::{run_episode, EpisodeGoal, Policy};
use scoop_sim_node::{SimWorld, TerrainChoice};
use tch::Device;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Setup {
    grid: ActionGrid,
    scoop: ScoopConfig,
    config: LoopConfig,
    platform: Arc<Platform>,
}

fn setup() -> Setup {
    let params = ParamFile::load(&root().join("config/scoop.yaml")).unwrap();
    let scoop: ScoopConfig = params.get("/scoop/planner", "scoop").unwrap();
    let grid = ActionGrid::new(&scoop.action_grid, &scoop.stiffness).unwrap();
    Setup {
        grid,
        scoop,
        config: LoopConfig::load(&root().join("config/loop.yaml")).unwrap(),
        platform: Arc::new(
            Platform::load(&root().join("config/platforms/uiuc_ur5e.yaml"), &root()).unwrap(),
        ),
    }
}

fn predictor(grid: &ActionGrid, journal: Option<PathBuf>) -> GridPredictor {
    let (model, card) =
        checkpoint::load(&root().join("checkpoints/kcmd-seed0"), None, Device::Cpu).unwrap();
    let actions = GridActions {
        depths_m: grid.depth.iter().map(|&d| d as f32).collect(),
        stiffness: grid.stiffness.iter().map(|s| s.code() as f32).collect(),
        patches: grid.patch_count(),
    };
    GridPredictor::new(
        model,
        actions,
        (card.patch.rows as usize, card.patch.cols as usize),
        8,
        journal,
        Device::Cpu,
    )
    .unwrap()
}

fn world(recipe: &str, materials: &[&str], seed: u64) -> SimWorld {
    let assets = SimAssets::load(&root().join("config")).unwrap();
    let choice = TerrainChoice::Recipe {
        recipe: recipe.into(),
        materials: materials.iter().map(|m| m.to_string()).collect(),
        seed,
    };
    SimWorld::new(assets, &choice).unwrap()
}

#[test]
fn a_kcmd_episode_on_the_simulator_reaches_the_threshold() {
    let s = setup();
    let sim = SimLoop::load_sim_params(&root().join("config/sim_node.yaml")).unwrap();
    let mut lp = SimLoop::new(
        world("single", &["sand"], 3),
        s.platform.clone(),
        &s.grid,
        Some(predictor(&s.grid, None)),
        &sim,
        &s.config,
    )
    .unwrap();
    let goal = EpisodeGoal {
        episode_id: "test".into(),
        threshold_cm3: 60.0,
        max_attempts: 8,
        policy: Policy::Ucb,
        ucb_gamma: 2.0,
    };
    let outcome = block_on(run_episode(
        &mut lp,
        &s.platform,
        &s.grid,
        &s.scoop.trajectory,
        &s.config.planner,
        &goal,
    ))
    .unwrap();
    println!(
        "{}",
        scoop_planner::episode::attempts_markdown(&outcome.records)
    );
    assert!(outcome.success, "{}", outcome.message);
}
