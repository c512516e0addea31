//! Platforms load; both give every grid action a verdict and reach most
//! of the grid; scoop tool poses become consistent tip targets; the
//! clearance rules refuse an arm in a wall or a scoop under the floor.

use scoop_controller::feasibility::Infeasible;
use scoop_controller::platform::scoop_orientation;
use scoop_controller::reachability::grid_reachability;
use scoop_controller::{IkParams, Platform};

mod common;
use common::{paper_grid, repo_root as root, shipped_platform, ur5e};

#[test]
fn every_grid_action_gets_a_verdict_and_most_are_feasible_on_both_arms() {
    let (grid, config) = paper_grid();
    // Seen: UR5e 94.9 %, WAM 93.1 % (reports/reachability_*.md).
    for (file, least) in common::ARMS.into_iter().zip([0.9, 0.85]) {
        let platform = shipped_platform(file);
        let r = grid_reachability(
            &platform,
            &grid,
            &config.trajectory,
            &IkParams::for_feasibility(),
        );
        assert_eq!(r.verdicts.len(), grid.len());
        eprintln!(
            "{file}: {:.1} % feasible, {:?}, {:.2} s",
            100.0 * r.fraction(),
            r.by_reason(),
            r.seconds
        );
        assert!(
            r.fraction() >= least,
            "{file}: only {:.1} % of the grid is feasible",
            100.0 * r.fraction()
        );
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
    let (grid, config) = paper_grid();
    let platform = ur5e();
    let path = common::check(&platform, &config, &common::centre_drag_action(&grid)).unwrap();
    assert!(path.waypoints.len() >= 7 && path.waypoints.len() == path.phases.len());
    for q in &path.waypoints {
        assert!(platform.arm.within_limits(q));
    }
    // The last point is the retreat pose above the drag end.
    let end = platform.tray_from_base * platform.arm.fk(path.waypoints.last().unwrap()).unwrap();
    assert!(
        (end.translation.vector - nalgebra::Vector3::new(0.45, 0.39, 0.18)).norm() < 1e-3,
        "{}",
        end.translation.vector
    );
}

#[test]
fn an_action_outside_the_tray_is_refused_with_its_waypoint() {
    let (grid, config) = paper_grid();
    let platform = ur5e();
    let mut action = grid.action(0).unwrap();
    action.x = 0.02; // at the wall
    action.yaw = std::f64::consts::PI; // dragging into it
    let err = common::check(&platform, &config, &action).unwrap_err();
    // Dragging through the wall takes the scoop out of the workspace box,
    // which is refused before IK; otherwise the arm or scoop meets the wall.
    assert!(
        matches!(
            err,
            Infeasible::TrayCollision { .. }
                | Infeasible::Unreachable { .. }
                | Infeasible::Unsafe { .. }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("waypoint"), "{err}");
}

#[test]
fn clearance_refuses_an_arm_in_a_wall_and_a_scoop_under_the_floor() {
    use nalgebra::Point3;
    use scoop_controller::collision::{BodyPoints, Clearance};
    let platform = ur5e();
    let inside = vec![Point3::new(0.45, 0.3, 0.15), Point3::new(0.45, 0.35, 0.05)];
    let high_arm = vec![Point3::new(0.45, -0.1, 0.4), Point3::new(0.45, 0.2, 0.4)];
    assert_eq!(
        platform.check_clearance(&BodyPoints {
            scoop: inside.clone(),
            arm: high_arm.clone()
        }),
        Ok(())
    );
    // A wrist 3 cm from the top of the y = 0 wall (radius 5 cm).
    let low_arm = vec![Point3::new(0.45, -0.1, 0.4), Point3::new(0.45, 0.0, 0.23)];
    let low = BodyPoints {
        scoop: inside.clone(),
        arm: low_arm,
    };
    assert!((platform.arm_clearance(&low) - 0.03).abs() < 1e-12);
    let err = platform.check_clearance(&low).unwrap_err().to_string();
    assert!(
        err.contains("arm point (0.450, 0.000, 0.230)") && err.contains("0.030 m from a tray wall"),
        "{err}"
    );
    // A forearm beside the tray, far from any wall, is fine.
    let beside = vec![Point3::new(0.45, -0.3, 0.1)];
    assert_eq!(
        platform.check_clearance(&BodyPoints {
            scoop: inside.clone(),
            arm: beside
        }),
        Ok(())
    );
    let err = platform
        .check_clearance(&BodyPoints {
            scoop: vec![Point3::new(0.45, 0.3, -0.01)],
            arm: high_arm.clone(),
        })
        .unwrap_err();
    assert!(
        matches!(err, Clearance::ScoopBelowFloor { z, .. } if z == -0.01),
        "{err}"
    );
    assert!(err.to_string().contains("below the tray floor"), "{err}");
    let err = platform
        .check_clearance(&BodyPoints {
            scoop: vec![Point3::new(0.95, 0.3, 0.1)],
            arm: high_arm.clone(),
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the tray interior"), "{err}");
    // A blade edge from inside the tray over the y = 0 wall's top, both
    // ends allowed: the segment between them passes through the wall.
    let err = platform
        .check_clearance(&BodyPoints {
            scoop: vec![
                Point3::new(0.45, 0.02, 0.15),
                Point3::new(0.45, -0.10, 0.27),
            ],
            arm: high_arm.clone(),
        })
        .unwrap_err();
    assert!(
        matches!(err, Clearance::ScoopOutsideInterior { y, .. } if (y + 0.04).abs() < 1e-9),
        "{err}"
    );
    // The corner of the walls: distance to the nearest wall edge.
    assert!((platform.distance_to_walls(&Point3::new(-0.03, -0.04, 0.1)) - 0.05).abs() < 1e-12);
    assert!((platform.distance_to_walls(&Point3::new(0.45, 0.3, 0.2)) - 0.3).abs() < 1e-12);
}

#[test]
fn body_points_follow_the_urdf_scoop() {
    let platform = ur5e();
    let q = &platform.config.home;
    let body = platform.body_points(q).unwrap();
    let tip = platform.tray_from_base * platform.arm.fk(q).unwrap();
    // The scoop polyline ends at the lip, starts 0.12 + 0.10 m of bent scoop away.
    let lip = body.scoop.last().unwrap();
    assert!((lip.coords - tip.translation.vector).norm() < 1e-12);
    let flange = body.scoop[0];
    let d = (flange - lip).norm();
    let expected =
        (0.12f64.powi(2) + 0.10f64.powi(2) + 2.0 * 0.12 * 0.10 * 45f64.to_radians().cos()).sqrt();
    assert!(
        (d - expected).abs() < 1e-9,
        "flange to lip {d} m, expected {expected} m"
    );
    // The arm polyline runs from the base to the flange.
    assert!((body.arm[0].coords - platform.tray_from_base.translation.vector).norm() < 1e-12);
    assert!((body.arm.last().unwrap() - flange).norm() < 1e-12);
}

#[test]
fn the_wam_platform_loads_with_its_seven_joints() {
    let platform = shipped_platform("owlat_wam.yaml");
    assert_eq!(platform.arm.dof(), 7);
    assert_eq!(platform.arm.joint_names()[0], "base_yaw_joint");
}

#[test]
fn bad_platform_files_name_the_field() {
    let text = std::fs::read_to_string(root().join("config/platforms/uiuc_ur5e.yaml")).unwrap();
    let dir = std::env::temp_dir().join(format!("scoop_platform_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.yaml");
    // The shipped file with one line changed: the load's error.
    let refused = |from: &str, to: &str| {
        std::fs::write(&path, text.replace(from, to)).unwrap();
        Platform::load(&path, root())
            .err()
            .expect("refused")
            .to_string()
    };
    let err = refused(
        "home: [-0.896, -2.023, 2.035, 1.56, 1.571, -0.896]",
        "home: [-0.896, -2.023, 2.035]",
    );
    assert!(
        err.contains("platform.home") && err.contains('3') && err.contains('6'),
        "{err}"
    );
    let err = refused(
        "scoop_links: [tool0, scoop_heel, scoop_tip]",
        "scoop_links: [tool0, spoon_tip]",
    );
    assert!(
        err.contains("platform.collision.scoop_links") && err.contains("`spoon_tip` is not a link"),
        "{err}"
    );
    let err = refused(
        "scoop_links: [tool0, scoop_heel, scoop_tip]",
        "scoop_links: [scoop_tip, tool0]",
    );
    assert!(err.contains("chain order"), "{err}");
    // A scoop that starts before the wrist's last joint would bend with it.
    let err = refused(
        "scoop_links: [tool0, scoop_heel, scoop_tip]",
        "scoop_links: [link_5, scoop_heel, scoop_tip]",
    );
    assert!(
        err.contains("joint `wrist_3_joint` moves the scoop's links")
            && err.contains("before `link_5`"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn paths_refused_before_ik_are_exactly_those_the_full_check_refuses() {
    // A thin fill (surface 3 cm above the floor) puts the deep scoops
    // through the floor; the nominal surface keeps most paths feasible.
    let (grid, config) = paper_grid();
    let ik = IkParams::for_feasibility();
    for file in common::ARMS {
        let fast = shipped_platform(file);
        assert!(
            fast.scoop_in_tip.is_some(),
            "{file}: the scoop is bolted to the flange"
        );
        let mut full = shipped_platform(file);
        full.scoop_in_tip = None;
        let mut refused_early = 0;
        for surface in [0.03, fast.config.nominal_surface] {
            for i in (0..grid.len()).step_by(grid.stiffness.len() * 37) {
                let action = grid.action(i).unwrap();
                let (t0, a) = (
                    std::time::Instant::now(),
                    fast.check_action(&action, surface, &config.trajectory, &ik),
                );
                let quick = t0.elapsed();
                let b = full.check_action(&action, surface, &config.trajectory, &ik);
                assert_eq!(
                    a.is_ok(),
                    b.is_ok(),
                    "{file} action {i} at {surface}: {a:?} vs {b:?}"
                );
                if let (Ok(a), Ok(b)) = (&a, &b) {
                    assert_eq!(a, b);
                }
                if let Err(Infeasible::Unsafe { what, .. }) = &a {
                    if what.to_string().contains("leaves the tray workspace")
                        && quick.as_secs_f64() < 1e-3
                    {
                        refused_early += 1;
                    }
                }
            }
        }
        assert!(
            refused_early > 5,
            "{file}: {refused_early} paths refused before IK"
        );
    }
}

#[test]
fn a_plan_keeps_the_planning_padding_that_the_command_guard_does_not_ask() {
    use scoop_controller::collision::Clearance;
    let (grid, config) = paper_grid();
    let mut platform = ur5e();
    platform.config.collision.planning_padding = 0.0;
    let ik = IkParams::for_feasibility();
    let radius = platform.config.collision.arm_radius;
    // The feasible action whose path brings the arm closest to the tray.
    let (action, path, least) = (0..grid.len())
        .step_by(97)
        .filter_map(|i| grid.action(i))
        .filter_map(|a| {
            let path = platform
                .check_action(&a, common::SURFACE, &config.trajectory, &ik)
                .ok()?;
            let least = path
                .waypoints
                .iter()
                .map(|q| platform.arm_clearance(&platform.body_points(q).unwrap()))
                .fold(f64::INFINITY, f64::min);
            Some((a, path, least))
        })
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .expect("a feasible action");
    assert!(least >= radius && least < radius + 0.1, "{least}");
    // Pad beyond that clearance: the plan is refused for the arm, naming
    // the padded radius, while the guard still lets each configuration of
    // the old path through.
    let padding = least - radius + 0.005;
    platform.config.collision.planning_padding = padding;
    let err = platform
        .check_action(&action, common::SURFACE, &config.trajectory, &ik)
        .unwrap_err();
    match &err {
        Infeasible::TrayCollision {
            what:
                Clearance::ArmNearWall { radius: r, .. } | Clearance::ArmNearFloor { radius: r, .. },
            ..
        } => assert!((r - (radius + padding)).abs() < 1e-12, "{err}"),
        other => panic!("refused for another reason: {other}"),
    }
    for q in &path.waypoints {
        assert_eq!(platform.guard_configuration(q), Ok(()));
    }
    assert!(path
        .waypoints
        .iter()
        .any(|q| platform.plan_configuration(q).is_err()));
}
