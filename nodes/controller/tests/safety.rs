//! Safety of the impedance controller's commands: over 100,000 control
//! steps along random feasible scoops with random wrenches and stiffness,
//! every command it emits is inside the joint limits, within the velocity
//! limits and keeps the scoop in the tray workspace (checked here with
//! independent arithmetic, not with the controller's own guard).

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_controller::control::{ControlError, ImpedanceController, WORKSPACE_HEADROOM};
use scoop_controller::{IkParams, Platform};
use scoop_core::{ActionGrid, AdmittanceParams, ImpedanceGains, ScoopConfig};
use std::path::Path;

const SOFT: ImpedanceGains = ImpedanceGains {
    linear: 250.0,
    torsional: 6.0,
};
const HARD: ImpedanceGains = ImpedanceGains {
    linear: 750.0,
    torsional: 20.0,
};
const DT: f64 = 0.002; // 500 Hz

#[test]
fn no_command_leaves_the_limits_or_the_workspace() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let platform = Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), root).unwrap();
    let config = ScoopConfig::paper_defaults();
    let grid = ActionGrid::new(&config.action_grid, &config.stiffness).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    // Feasible scoops to follow.
    let mut paths = Vec::new();
    while paths.len() < 40 {
        let a = grid.action(rng.random_range(0..grid.len())).unwrap();
        if let Ok(p) =
            platform.check_action(&a, 0.1, &config.trajectory, &IkParams::for_feasibility())
        {
            paths.push(p);
        }
    }
    let (mut steps, mut emitted, mut refused) = (0usize, 0usize, 0usize);
    let [sx, sy, wall] = platform.config.tray.size;
    while steps < 100_000 {
        let path = &paths[rng.random_range(0..paths.len())];
        let gains = if rng.random_bool(0.5) { SOFT } else { HARD };
        let mut c = ImpedanceController::new(
            gains,
            AdmittanceParams::default(),
            DT,
            path.waypoints[0].clone(),
        )
        .unwrap();
        let mut force = Vector3::zeros();
        let mut torque = 0.0;
        'episode: for w in path.waypoints.windows(2) {
            let (a, b) = (
                platform.arm.fk(&w[0]).unwrap(),
                platform.arm.fk(&w[1]).unwrap(),
            );
            for k in 1..=20 {
                // Reference between the two path points; a random-walk wrench,
                // with rare shocks far beyond what soil exerts.
                let reference = platform.tray_from_base * a.lerp_slerp(&b, k as f64 / 20.0);
                force += Vector3::new(
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-20.0..20.0),
                    rng.random_range(-20.0..20.0),
                );
                torque += rng.random_range(-2.0..2.0);
                if rng.random_bool(0.002) {
                    force = Vector3::new(
                        rng.random_range(-2000.0..2000.0),
                        rng.random_range(-2000.0..2000.0),
                        rng.random_range(-2000.0..2000.0),
                    );
                }
                force = force.map(|v: f64| v.clamp(-3000.0, 3000.0));
                torque = f64::clamp(torque, -100.0, 100.0);
                let previous = c.last_command.clone();
                steps += 1;
                match c.step(&platform, &reference, &force, torque) {
                    Ok(q) => {
                        emitted += 1;
                        for ((v, p), l) in q.iter().zip(&previous).zip(platform.arm.limits()) {
                            assert!(
                                *v >= l.lower && *v <= l.upper,
                                "joint command {v} outside [{}, {}]",
                                l.lower,
                                l.upper
                            );
                            assert!(
                                (v - p).abs() <= l.velocity * DT * (1.0 + 1e-9),
                                "joint step {} over {} rad/s",
                                (v - p).abs() / DT,
                                l.velocity
                            );
                        }
                        // The scoop's links straight from the URDF chain, every 1 cm between them.
                        let poses = platform.arm.link_poses(&q).unwrap();
                        let link = |name: &str| {
                            let i = platform
                                .arm
                                .link_names()
                                .iter()
                                .position(|n| n == name)
                                .unwrap();
                            Point3::from((platform.tray_from_base * poses[i]).translation.vector)
                        };
                        let (flange, heel, lip) =
                            (link("tool0"), link("scoop_heel"), link("scoop_tip"));
                        for (a, b) in [(flange, heel), (heel, lip)] {
                            for k in 0..=20 {
                                let p = a + (b - a) * (k as f64 / 20.0);
                                assert!(
                                    p.x >= 0.0
                                        && p.x <= sx
                                        && p.y >= 0.0
                                        && p.y <= sy
                                        && p.z >= 0.0
                                        && p.z <= wall + WORKSPACE_HEADROOM,
                                    "scoop point {p} outside the workspace"
                                );
                            }
                        }
                    }
                    Err(ControlError::Unsafe(_)) => {
                        refused += 1;
                        break 'episode; // the controller stops the scoop
                    }
                    Err(e) => panic!("unexpected control error: {e}"),
                }
            }
        }
    }
    eprintln!("{steps} steps: {emitted} commands emitted, {refused} scoops stopped by the guard");
    // Not vacuous: nearly every step yields a command, and the shocks do trip the guard.
    assert!(emitted as f64 > 0.95 * steps as f64, "{emitted} of {steps}");
    assert!(
        refused > 0,
        "no step was ever refused: the shocks should push some scoops out"
    );
}

#[test]
fn unstable_periods_and_bad_wrenches_are_refused() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let platform = Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), root).unwrap();
    let err = ImpedanceController::new(
        HARD,
        AdmittanceParams::default(),
        0.5,
        platform.config.home.clone(),
    )
    .err()
    .expect("refused");
    assert!(err.to_string().contains("too long"), "{err}");
    let mut c = ImpedanceController::new(
        SOFT,
        AdmittanceParams::default(),
        DT,
        platform.config.home.clone(),
    )
    .unwrap();
    let reference = platform.tray_from_base * platform.arm.fk(&platform.config.home).unwrap();
    let err = c
        .step(
            &platform,
            &reference,
            &Vector3::new(f64::NAN, 0.0, 0.0),
            0.0,
        )
        .unwrap_err();
    assert_eq!(err, ControlError::BadWrench);
}

#[test]
fn soft_yields_three_times_as_far_as_hard_under_a_steady_push() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let platform = Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), root).unwrap();
    let config = ScoopConfig::paper_defaults();
    let grid = ActionGrid::new(&config.action_grid, &config.stiffness).unwrap();
    let mut a = grid.action(0).unwrap();
    (a.x, a.y, a.yaw, a.depth) = (0.45, 0.3, std::f64::consts::FRAC_PI_2, 0.03);
    let path = platform
        .check_action(&a, 0.1, &config.trajectory, &IkParams::for_feasibility())
        .unwrap();
    // Hold the drag's start point as the reference and push back along -y with 10 N.
    let q0 = path.waypoints[path
        .phases
        .iter()
        .position(|p| *p == scoop_core::Phase::Drag)
        .unwrap()]
    .clone();
    let reference = platform.tray_from_base * platform.arm.fk(&q0).unwrap();
    let yield_of = |gains: ImpedanceGains| {
        let mut c =
            ImpedanceController::new(gains, AdmittanceParams::default(), DT, q0.clone()).unwrap();
        let mut q = q0.clone();
        for _ in 0..2000 {
            q = c
                .step(&platform, &reference, &Vector3::new(0.0, -10.0, 0.0), 0.0)
                .unwrap();
        }
        let tip = platform.tray_from_base * platform.arm.fk(&q).unwrap();
        reference.translation.vector.y - tip.translation.vector.y
    };
    let (soft, hard) = (yield_of(SOFT), yield_of(HARD));
    // F/k: 10/250 = 40 mm soft, 10/750 = 13.3 mm hard.
    assert!((soft - 0.04).abs() < 1e-3, "soft yielded {soft}");
    assert!((hard - 0.04 / 3.0).abs() < 1e-3, "hard yielded {hard}");
}
