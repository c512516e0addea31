//! What the controller's integration tests share: the shipped platforms,
//! the paper's action grid, and feasibility over the nominal surface.

// Each test file uses its own part of this.
#![allow(dead_code)]

use std::path::Path;

use rand::Rng;
use scoop_controller::feasibility::{Infeasible, JointPath};
use scoop_controller::{IkParams, Platform};
use scoop_core::{Action, ActionGrid, ScoopConfig};

/// The platform files shipped in config/platforms, both arms.
pub const ARMS: [&str; 2] = ["uiuc_ur5e.yaml", "owlat_wam.yaml"];

/// The surface height the tests scoop at (the platforms' nominal surface).
pub const SURFACE: f64 = 0.10;

pub fn repo_root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// A platform file shipped in config/platforms, URDF paths from the repo.
pub fn shipped_platform(file: &str) -> Platform {
    Platform::load(
        &repo_root().join("config/platforms").join(file),
        repo_root(),
    )
    .unwrap()
}

pub fn ur5e() -> Platform {
    shipped_platform(ARMS[0])
}

/// The paper's grid and the config it comes from.
pub fn paper_grid() -> (ActionGrid, ScoopConfig) {
    let config = ScoopConfig::paper_defaults();
    (
        ActionGrid::new(&config.action_grid, &config.stiffness).unwrap(),
        config,
    )
}

/// The feasibility verdict on `action` at [`SURFACE`].
pub fn check(
    platform: &Platform,
    config: &ScoopConfig,
    action: &Action,
) -> Result<JointPath, Infeasible> {
    platform.check_action(
        action,
        SURFACE,
        &config.trajectory,
        &IkParams::for_feasibility(),
    )
}

/// The joint paths of random grid actions drawn with `rng`, the feasible
/// ones only, without end.
pub fn random_feasible_paths<'a>(
    platform: &'a Platform,
    grid: &'a ActionGrid,
    config: &'a ScoopConfig,
    rng: &'a mut impl Rng,
) -> impl Iterator<Item = JointPath> + 'a {
    std::iter::repeat_with(move || grid.action(rng.random_range(0..grid.len())).unwrap())
        .filter_map(move |a| check(platform, config, &a).ok())
}

/// A shallow scoop in the middle of the tray, dragging away from the arm
/// (+y): feasible on both arms.
pub fn centre_drag_action(grid: &ActionGrid) -> Action {
    let mut a = grid.action(0).unwrap();
    (a.x, a.y, a.yaw, a.depth) = (0.45, 0.3, std::f64::consts::FRAC_PI_2, 0.03);
    a
}
