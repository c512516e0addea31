//! Platforms load; the UR5e gives every grid action a verdict and reaches
//! most of the grid; scoop tool poses become consistent tip targets.

use scoop_controller::feasibility::Infeasible;
use scoop_controller::platform::scoop_orientation;
use scoop_controller::reachability::grid_reachability;
use scoop_controller::{IkParams, Platform};
use scoop_core::{ActionGrid, ScoopConfig};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn grid() -> (ActionGrid, ScoopConfig) {
    let config = ScoopConfig::paper_defaults();
    (ActionGrid::new(&config.action_grid, &config.stiffness).unwrap(), config)
}

#[test]
fn every_grid_action_gets_a_verdict_and_most_are_feasible_on_the_ur5e() {
    let (grid, config) = grid();
    // The WAM platform loads, but its placement does not reach the grid yet
    // (config/platforms/owlat_wam.yaml, issue #5), so only the UR5e is held
    // to a reachable fraction here.
    for (file, least) in [("uiuc_ur5e.yaml", 0.5)] {
        let platform = Platform::load(&root().join("config/platforms").join(file), root()).unwrap();
        let r = grid_reachability(&platform, &grid, &config.trajectory, &IkParams::for_feasibility());
        assert_eq!(r.verdicts.len(), grid.len());
        eprintln!("{file}: {:.1} % feasible, {:?}, {:.2} s", 100.0 * r.fraction(), r.by_reason(), r.seconds);
        assert!(r.fraction() >= least, "{file}: only {:.1} % of the grid is feasible", 100.0 * r.fraction());
    }
}

#[test]
fn blade_orientation_follows_the_scoop_angle() {
    // Attack 135 deg: the blade points 45 deg down along the drag direction.
    let q = scoop_orientation(0.0, 135.0);
    let z = q * nalgebra::Vector3::z();
    assert!((z - nalgebra::Vector3::new(0.5f64.sqrt(), 0.0, -(0.5f64.sqrt()))).norm() < 1e-12);
    // Roll 0: the tool x axis stays horizontal.
    assert!((q * nalgebra::Vector3::x()).z.abs() < 1e-12);
}

#[test]
fn a_feasible_action_has_a_joint_path_inside_the_limits() {
    let (grid, config) = grid();
    let platform = Platform::load(&root().join("config/platforms/uiuc_ur5e.yaml"), root()).unwrap();
    // Centre of the grid, dragging away from the arm, shallow.
    let mut action = grid.action(0).unwrap();
    (action.x, action.y, action.yaw, action.depth) = (0.45, 0.3, std::f64::consts::FRAC_PI_2, 0.03);
    let path = platform.check_action(&action, 0.1, &config.trajectory, &IkParams::for_feasibility()).unwrap();
    assert!(path.waypoints.len() >= 7 && path.waypoints.len() == path.phases.len());
    for q in &path.waypoints {
        assert!(platform.arm.within_limits(q));
    }
    // The last point is the retreat pose above the drag end.
    let end = platform.tray_from_base * platform.arm.fk(path.waypoints.last().unwrap()).unwrap();
    assert!((end.translation.vector - nalgebra::Vector3::new(0.45, 0.39, 0.18)).norm() < 1e-3, "{}", end.translation.vector);
}

#[test]
fn an_action_outside_the_tray_is_refused_with_its_waypoint() {
    let (grid, config) = grid();
    let platform = Platform::load(&root().join("config/platforms/uiuc_ur5e.yaml"), root()).unwrap();
    let mut action = grid.action(0).unwrap();
    action.x = 0.02; // at the wall
    action.yaw = std::f64::consts::PI; // dragging into it
    let err = platform.check_action(&action, 0.1, &config.trajectory, &IkParams::for_feasibility()).unwrap_err();
    assert!(matches!(err, Infeasible::TrayCollision { .. } | Infeasible::Unreachable { .. }), "{err}");
    assert!(err.to_string().contains("waypoint"), "{err}");
}

#[test]
fn the_wam_platform_loads_with_its_seven_joints() {
    let platform = Platform::load(&root().join("config/platforms/owlat_wam.yaml"), root()).unwrap();
    assert_eq!(platform.arm.dof(), 7);
    assert_eq!(platform.arm.joint_names()[0], "base_yaw_joint");
}

#[test]
fn bad_platform_files_name_the_field() {
    let text = std::fs::read_to_string(root().join("config/platforms/uiuc_ur5e.yaml")).unwrap();
    let dir = std::env::temp_dir().join(format!("scoop_platform_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.yaml");
    std::fs::write(&path, text.replace("home: [0.0, -1.3, 1.6, -1.87, -1.5708, 0.0]", "home: [0.0, -1.3, 1.6]")).unwrap();
    let err = Platform::load(&path, root()).err().expect("refused").to_string();
    assert!(err.contains("platform.home") && err.contains('3') && err.contains('6'), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
