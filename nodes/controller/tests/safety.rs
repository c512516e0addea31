//! Safety of the impedance controller's commands: over 100,000 control
//! steps along ~200 random feasible scoops with random wrenches and
//! stiffness, every command it emits is inside the joint limits, within the
//! velocity limits and keeps the scoop in the workspace and out of the
//! walls; and over 100,000 random commands, the guard passes none that
//! break those rules (both checked here with independent arithmetic, not
//! with the controller's own guard).

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_controller::control::{ControlError, ImpedanceController};
use scoop_controller::Platform;
use scoop_core::{AdmittanceParams, ImpedanceGains};

mod common;

const SOFT: ImpedanceGains = ImpedanceGains::PAPER_SOFT;
const HARD: ImpedanceGains = ImpedanceGains::PAPER_HARD;
const DT: f64 = 0.002; // 500 Hz

/// Within `t` of one of the four walls (vertical rectangles on the sides
/// of the footprint, floor to wall top).
fn inside_wall(p: &Point3<f64>, [sx, sy, wall]: [f64; 3], t: f64) -> bool {
    let in_height = p.z >= 0.0 && p.z <= wall;
    let on_y_wall = (p.y.abs() < t || (p.y - sy).abs() < t) && p.x > -t && p.x < sx + t;
    let on_x_wall = (p.x.abs() < t || (p.x - sx).abs() < t) && p.y > -t && p.y < sy + t;
    in_height && (on_y_wall || on_x_wall)
}

#[test]
fn no_command_leaves_the_limits_or_the_workspace() {
    let platform = common::ur5e();
    let (grid, config) = common::paper_grid();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    // Feasible scoops to follow: a fresh random action for nearly every episode.
    let paths: Vec<_> = common::random_feasible_paths(&platform, &grid, &config, &mut rng)
        .take(250)
        .collect();
    let (mut steps, mut emitted, mut refused) = (0usize, 0usize, 0usize);
    let mut episode = 0;
    while steps < 100_000 {
        let path = &paths[episode % paths.len()];
        episode += 1;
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
                        if let Some(v) = independent_violation(&platform, &q, &previous, DT) {
                            panic!("unsafe command emitted: {v}");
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
    let platform = common::ur5e();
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
    let platform = common::ur5e();
    let (grid, config) = common::paper_grid();
    let path = common::check(&platform, &config, &common::centre_drag_action(&grid)).unwrap();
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

/// Independent check of one command: joint limits, velocity against the
/// previous command, the scoop's URDF links (every 1 cm between them)
/// inside the workspace box, outside the walls, above the floor.
fn independent_violation(
    platform: &Platform,
    q: &[f64],
    previous: &[f64],
    dt: f64,
) -> Option<String> {
    for ((v, p), l) in q.iter().zip(previous).zip(platform.arm.limits()) {
        if *v < l.lower || *v > l.upper {
            return Some(format!("joint {v} outside [{}, {}]", l.lower, l.upper));
        }
        if (v - p).abs() > l.velocity * dt * (1.0 + 1e-9) {
            return Some(format!(
                "joint speed {} over {}",
                (v - p).abs() / dt,
                l.velocity
            ));
        }
    }
    let poses = platform.arm.link_poses(q).ok()?;
    let link = |name: &str| {
        let i = platform
            .arm
            .link_names()
            .iter()
            .position(|n| n == name)
            .unwrap();
        Point3::from((platform.tray_from_base * poses[i]).translation.vector)
    };
    let (flange, heel, lip) = (link("tool0"), link("scoop_heel"), link("scoop_tip"));
    let size = platform.config.tray.size;
    let (lo, hi) = (
        platform.config.safety.workspace.min,
        platform.config.safety.workspace.max,
    );
    for (a, b) in [(flange, heel), (heel, lip)] {
        for k in 0..=20 {
            let p = a + (b - a) * (k as f64 / 20.0);
            if !(0..3).all(|i| p[i] >= lo[i] && p[i] <= hi[i]) {
                return Some(format!("scoop point {p} outside the workspace"));
            }
            if inside_wall(&p, size, platform.config.tray.wall_clearance) {
                return Some(format!("scoop point {p} inside a wall"));
            }
            if p.x >= 0.0 && p.x <= size[0] && p.y >= 0.0 && p.y <= size[1] && p.z < 0.0 {
                return Some(format!("scoop point {p} under the floor"));
            }
        }
    }
    None
}

#[test]
fn the_guard_passes_no_unsafe_command_among_100k_random_ones_per_arm() {
    let (grid, config) = common::paper_grid();
    for file in common::ARMS {
        let platform = common::shipped_platform(file);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut anchors = Vec::new();
        for p in common::random_feasible_paths(&platform, &grid, &config, &mut rng) {
            anchors.extend(p.waypoints);
            if anchors.len() >= 100 {
                break;
            }
        }
        let (mut passed, mut refused) = (0usize, 0usize);
        for _ in 0..100_000 {
            // Around a real scoop configuration, by a random amount from a
            // hair to a radian, so both verdicts are common.
            let previous = &anchors[rng.random_range(0..anchors.len())];
            let scale = 10f64.powf(rng.random_range(-5.0..0.0));
            let q: Vec<f64> = previous
                .iter()
                .map(|v| v + scale * rng.random_range(-1.0..1.0))
                .collect();
            match platform.guard_command(&q, previous, DT) {
                Ok(()) => {
                    passed += 1;
                    if let Some(v) = independent_violation(&platform, &q, previous, DT) {
                        panic!("{file}: the guard passed an unsafe command: {v}");
                    }
                }
                Err(_) => refused += 1,
            }
        }
        eprintln!("{file}: {passed} passed, {refused} refused");
        assert!(
            passed > 10_000 && refused > 10_000,
            "{file}: {passed} passed, {refused} refused: not a test of both sides"
        );
    }
}

#[test]
fn the_guard_slack_says_how_far_a_point_is_from_breaking_a_rule() {
    use scoop_controller::collision::BodyPoints;
    let platform = common::ur5e();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let draw = |rng: &mut ChaCha8Rng| {
        Point3::new(
            rng.random_range(-0.2..1.1),
            rng.random_range(-0.6..0.8),
            rng.random_range(-0.1..1.1),
        )
    };
    // Far above the tray: a body part that breaks nothing.
    let clear = Point3::new(0.45, 0.3, 0.6);
    let (mut broken, mut kept) = (0, 0);
    for _ in 0..20_000 {
        let (p, step) = (draw(&mut rng), draw(&mut rng) - Point3::new(0.45, 0.1, 0.5));
        let near = p + step * 0.02;
        for scoop_point in [true, false] {
            let body = |p: Point3<f64>| {
                let (scoop, arm) = if scoop_point { (p, clear) } else { (clear, p) };
                BodyPoints {
                    scoop: vec![scoop],
                    arm: vec![arm],
                }
            };
            let slack = |p: Point3<f64>| {
                let s = platform.guard_slack(&body(p));
                s[if scoop_point { 0 } else { 1 }]
            };
            let guard_ok = |p: Point3<f64>| {
                let b = body(p);
                let in_box = platform.config.safety.workspace.contains(&b.scoop[0]);
                in_box && platform.check_clearance(&b).is_ok()
            };
            let s = slack(p);
            // Away from the boundary (where rounding decides), the slack's
            // sign is the guard's verdict.
            if s.abs() > 1e-9 {
                assert_eq!(guard_ok(p), s > 0.0, "{p} (scoop {scoop_point}): slack {s}");
                if s > 0.0 {
                    kept += 1;
                } else {
                    broken += 1;
                }
            }
            // And it moves no faster than the point.
            let moved = (near - p).norm();
            assert!(
                (slack(near) - s).abs() <= moved + 1e-12,
                "{p} -> {near}: slack {s} -> {}",
                slack(near)
            );
        }
    }
    assert!(
        broken > 5_000 && kept > 5_000,
        "{broken} broken, {kept} kept"
    );
}

/// The scoop's highest point over `n` configurations evenly along the
/// joint move `a` -> `b`, ends included.
fn highest_scoop_point(platform: &Platform, a: &[f64], b: &[f64], n: usize) -> f64 {
    (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect();
            let body = platform.body_points(&q).unwrap();
            body.scoop.iter().map(|p| p.z).fold(f64::MIN, f64::max)
        })
        .fold(f64::MIN, f64::max)
}

#[test]
fn a_joint_move_is_checked_between_its_samples_too() {
    let (grid, config) = common::paper_grid();
    let mut platform = common::ur5e();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let paths: Vec<_> = common::random_feasible_paths(&platform, &grid, &config, &mut rng)
        .take(40)
        .collect();
    let home = platform.config.home.clone();
    // The box's sides out of reach: only its top, and the tray, matter.
    let workspace = &mut platform.config.safety.workspace;
    workspace.min[0] = -5.0;
    workspace.min[1] = -5.0;
    workspace.max[0] = 5.0;
    workspace.max[1] = 5.0;
    // Moves from home to each scoop's first waypoint and between the
    // scoops' waypoints: the workspace's top is lowered to between the
    // scoop's highest point at the 10-per-radian samples the check used
    // to stop at and its highest point along the move, where the move
    // crests between samples. The samples alone pass it; the move does
    // not, and the check must say so.
    let (mut crests, mut passed, mut refused) = (0, 0, 0);
    for (i, p) in paths.iter().enumerate() {
        let a = if i % 2 == 0 {
            &home
        } else {
            &paths[i - 1].waypoints[0]
        };
        let b = &p.waypoints[0];
        let largest = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let coarse = (largest * 10.0).ceil().max(1.0) as usize;
        let sampled = highest_scoop_point(&platform, a, b, coarse);
        let crest = highest_scoop_point(&platform, a, b, 4000);
        platform.config.safety.workspace.max[2] = 5.0;
        if crest - sampled > 2e-4 {
            crests += 1;
            platform.config.safety.workspace.max[2] = 0.5 * (sampled + crest);
            assert!(
                platform.check_joint_move(a, b).is_err(),
                "move {i} crests at {crest:.4} m between samples at most {sampled:.4} m high"
            );
            platform.config.safety.workspace.max[2] = crest + 1e-4;
        }
        // With the top above the crest, or nothing near it, no refusal
        // where nothing is broken (the tray's walls may still refuse).
        match platform.check_joint_move(a, b) {
            Ok(()) => {
                passed += 1;
                for k in 0..=2000 {
                    let s = k as f64 / 2000.0;
                    let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect();
                    if let Err(e) = platform.guard_configuration(&q) {
                        panic!("move {i} passed the check but the guard refuses it at {s}: {e}");
                    }
                }
            }
            Err(e) => {
                eprintln!("move {i}: {e}");
                refused += 1
            }
        }
    }
    eprintln!("{crests} crests between samples; {passed} moves passed, {refused} refused");
    assert!(crests >= 5, "only {crests} moves crest between samples");
    assert!(passed >= 20, "{passed} passed, {refused} refused");
}

#[test]
fn a_body_point_travels_no_further_than_its_lever_arms_allow() {
    for platform in [common::ur5e(), common::shipped_platform("owlat_wam.yaml")] {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let limits = platform.arm.limits().to_vec();
        let mut ratios = Vec::new();
        for _ in 0..60 {
            let a: Vec<f64> = limits
                .iter()
                .map(|l| rng.random_range(l.lower.max(-3.0)..l.upper.min(3.0)))
                .collect();
            let dq: Vec<f64> = a.iter().map(|_| rng.random_range(-0.3..0.3)).collect();
            let levers = platform.joint_lever_arms(&a).unwrap();
            let points = |s: f64| {
                let q: Vec<f64> = a.iter().zip(&dq).map(|(x, d)| x + d * s).collect();
                let body = platform.body_points(&q).unwrap();
                body.scoop.into_iter().chain(body.arm).collect::<Vec<_>>()
            };
            let n = 500;
            let mut travel = vec![0.0; levers.len()];
            let mut previous = points(0.0);
            for k in 1..=n {
                let now = points(k as f64 / n as f64);
                for ((t, p), q) in travel.iter_mut().zip(&previous).zip(&now) {
                    *t += (q - p).norm();
                }
                previous = now;
            }
            for (i, (t, lever)) in travel.iter().zip(&levers).enumerate() {
                let bound: f64 = lever.iter().zip(&dq).map(|(l, d)| l * d.abs()).sum();
                assert!(
                    *t <= bound + 1e-9,
                    "point {i} travels {t} m, bound {bound} m (levers {lever:?}, move {dq:?})"
                );
                if bound > 1e-3 {
                    ratios.push(t / bound);
                }
            }
        }
        // A bound that is sound but loose makes every move crawl.
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        assert!(median > 0.2, "median travel over bound {median}");
    }
}
