//! ScoopExecution in-process against the mock arm: what the controller node
//! does for an ExecuteScoop goal, without DDS. Every outcome is reached
//! for its reason: success at the measurement pose, compliance in soil
//! (soft yields more than hard), force limit, jam, stale joint states,
//! malformed and unreachable trajectories.

use nalgebra::Vector3;
use scoop_controller::execution::{ExecutionResult, Measurement, ScoopExecution, Step};
use scoop_controller::mock_arm::{MockArm, SoilContact};
use scoop_controller::trajectory::TrajectoryRequest;
use scoop_controller::Platform;
use scoop_core::{Action, ImpedanceGains, ScoopConfig, ScoopStatus};

mod common;
use common::{ur5e as platform, SURFACE};

/// A deep scoop in the middle of the tray, dragging along the tray.
fn action(gains: ImpedanceGains) -> Action {
    let (grid, _) = common::paper_grid();
    let mut a = grid.action(0).unwrap();
    (a.x, a.y, a.yaw, a.depth, a.gains) = (0.40, 0.30, 0.0, 0.05, gains);
    a
}

struct Run {
    result: ExecutionResult,
    progress: Vec<f64>,
    final_joints: Vec<f64>,
}

/// Steps the execution at the platform's rate; the arm follows unless
/// `frozen`, joint states stop "arriving" after `stale_after` s.
fn run(
    platform: &Platform,
    mut exec: ScoopExecution,
    arm: &mut MockArm,
    frozen: bool,
    stale_after: Option<f64>,
) -> Run {
    let dt = 1.0 / platform.config.controller.rate_hz;
    let mut now = 0.0;
    let mut progress = Vec::new();
    loop {
        if stale_after.is_none_or(|s| now < s) {
            exec.joint_state_received(now);
        }
        let (force, torque) = arm.wrench();
        let step = exec.step(&Measurement {
            now,
            joints: arm.joints(),
            force,
            torque,
        });
        if let Some(p) = exec.progress() {
            progress.push(p.fraction);
        }
        match step {
            Step::Command(q) => assert!(arm.command(&q), "command {q:?} refused by the arm"),
            Step::Finished(result) => {
                return Run {
                    result,
                    progress,
                    final_joints: arm.joints().to_vec(),
                }
            }
        }
        if !frozen {
            arm.step(platform, dt);
        }
        now += dt;
        assert!(now < 120.0, "execution never finished");
    }
}

fn scoop(platform: &Platform, gains: ImpedanceGains, soil: Option<SoilContact>) -> Run {
    scoop_with(platform, gains, soil, false, None)
}

/// The test action's planned scoop from home, with the arm `frozen` or its
/// joint states stopping after `stale_after` s.
fn scoop_with(
    platform: &Platform,
    gains: ImpedanceGains,
    soil: Option<SoilContact>,
    frozen: bool,
    stale_after: Option<f64>,
) -> Run {
    let config = ScoopConfig::paper_defaults();
    let t = platform
        .timed_trajectory(&action(gains), SURFACE, &config.trajectory)
        .unwrap();
    let home = platform.config.home.clone();
    let exec = ScoopExecution::from_timed(platform, &t, &home).unwrap();
    let mut arm = MockArm::new(home, 0.01, soil);
    run(platform, exec, &mut arm, frozen, stale_after)
}

const SOFT: ImpedanceGains = ImpedanceGains::PAPER_SOFT;
const HARD: ImpedanceGains = ImpedanceGains::PAPER_HARD;

#[test]
fn a_scoop_in_air_reaches_its_depth_and_ends_at_the_measurement_pose() {
    let p = platform();
    let r = scoop(&p, HARD, None);
    assert_eq!(
        r.result.outcome,
        ScoopStatus::Succeeded,
        "{}",
        r.result.reason
    );
    // No force: the tip follows its reference to the full depth.
    assert!(
        (r.result.achieved_depth - 0.05).abs() < 2e-3,
        "depth {}",
        r.result.achieved_depth
    );
    assert_eq!(r.result.max_force, 0.0);
    assert!(
        r.progress.windows(2).all(|w| w[1] >= w[0]),
        "progress went back"
    );
    assert!((r.progress.last().unwrap() - 1.0).abs() < 1e-9);
    let tip = p.tray_from_base * p.arm.fk(&r.final_joints).unwrap();
    let m = &p.config.measurement_pose;
    assert!(
        (tip.translation.vector - Vector3::from(m.xyz)).norm() < 0.01,
        "ended at {}",
        tip.translation.vector
    );
}

#[test]
fn soil_pushes_back_and_the_soft_scoop_yields_more() {
    let p = platform();
    let soil = Some(SoilContact {
        surface_z: SURFACE,
        stiffness: 150.0,
    });
    let soft = scoop(&p, SOFT, soil);
    let hard = scoop(&p, HARD, soil);
    for r in [&soft, &hard] {
        assert_eq!(
            r.result.outcome,
            ScoopStatus::Succeeded,
            "{}",
            r.result.reason
        );
        assert!(r.result.max_force > 1.0);
    }
    // Spring soil against the spring of the impedance: the tip settles
    // where the two balance, d k_c / (k_c + k_s) (seen: 32.1 and 41.9 mm).
    for (r, k) in [(&soft, SOFT.linear), (&hard, HARD.linear)] {
        let expected = 0.05 * k / (k + 150.0);
        assert!(
            (r.result.achieved_depth - expected).abs() < 2e-3,
            "k {k}: depth {} m, expected {expected} m",
            r.result.achieved_depth
        );
    }
    assert!(soft.result.achieved_depth < hard.result.achieved_depth - 5e-3);
}

/// Rock-hard ground (a 20 kN/m spring): the impedance yields up and the
/// blade skims the surface instead of digging. The yield is not a jam (a
/// jam is the tip trailing along the drag, as the simulator judges it: see
/// nodes/sim_node/tests/closed_loop.rs for one); the force stays below the
/// safety limit.
#[test]
fn stiff_ground_is_skimmed_not_dug_into() {
    let p = platform();
    let r = scoop(
        &p,
        HARD,
        Some(SoilContact {
            surface_z: SURFACE,
            stiffness: 20_000.0,
        }),
    );
    assert_eq!(r.result.outcome, ScoopStatus::Succeeded, "{:?}", r.result);
    assert!(
        r.result.achieved_depth < 0.005,
        "{}",
        r.result.achieved_depth
    );
    assert!(
        r.result.max_force > 30.0 && r.result.max_force < p.config.safety.force_limit,
        "the impedance presses with ~k d: {} N",
        r.result.max_force
    );
}

#[test]
fn an_arm_that_does_not_follow_is_caught() {
    let p = platform();
    let r = scoop_with(&p, HARD, None, true, None);
    assert_eq!(r.result.outcome, ScoopStatus::Jammed, "{:?}", r.result);
}

#[test]
fn stale_joint_states_abort_the_scoop() {
    let p = platform();
    let r = scoop_with(&p, HARD, None, false, Some(1.0));
    assert_eq!(r.result.outcome, ScoopStatus::Aborted);
    assert!(r.result.reason.contains("stale"), "{}", r.result.reason);
}

fn request(t: &scoop_controller::trajectory::TimedTrajectory) -> TrajectoryRequest {
    TrajectoryRequest {
        frame_id: "tray".into(),
        poses: t
            .poses
            .iter()
            .map(|p| {
                let q = p.rotation.into_inner().coords;
                (p.translation.vector.into(), [q.x, q.y, q.z, q.w])
            })
            .collect(),
        time_from_start: t.times.clone(),
        phase: t.phases.iter().map(|p| p.code()).collect(),
        linear_stiffness: t.linear_stiffness,
        torsional_stiffness: t.torsional_stiffness,
    }
}

#[test]
fn malformed_and_unreachable_trajectories_end_before_anything_moves() {
    let p = platform();
    let config = ScoopConfig::paper_defaults();
    let t = p
        .timed_trajectory(&action(HARD), SURFACE, &config.trajectory)
        .unwrap();
    let home = p.config.home.clone();
    let good = request(&t);
    assert!(ScoopExecution::from_request(&p, &good, "tray", &home).is_ok());

    let mut bad = good.clone();
    bad.time_from_start[3] = bad.time_from_start[2];
    let err = ScoopExecution::from_request(&p, &bad, "tray", &home)
        .err()
        .expect("refused");
    assert_eq!(err.outcome, ScoopStatus::Aborted);
    assert!(
        err.reason.contains("malformed trajectory") && err.reason.contains("strictly increasing"),
        "{}",
        err.reason
    );

    let mut wrong = good.clone();
    wrong.frame_id = "base_link".into();
    let err = ScoopExecution::from_request(&p, &wrong, "tray", &home)
        .err()
        .expect("refused");
    assert!(err.reason.contains("`base_link`"), "{}", err.reason);

    // The same scoop 2 m to the side: out of reach.
    let mut far = good.clone();
    for (xyz, _) in &mut far.poses {
        xyz[0] += 2.0;
    }
    let err = ScoopExecution::from_request(&p, &far, "tray", &home)
        .err()
        .expect("refused");
    assert_eq!(err.outcome, ScoopStatus::Unreachable);
    assert!(err.reason.contains("waypoint 0"), "{}", err.reason);

    let err = ScoopExecution::from_request(&p, &good, "tray", &[0.0; 3])
        .err()
        .expect("refused");
    assert_eq!(err.outcome, ScoopStatus::Unreachable);
    assert!(err.reason.contains("joint state"), "{}", err.reason);
}

#[test]
fn random_feasible_scoops_all_succeed_on_both_arms() {
    // What `scoop bench controller` runs, as a check: every feasible
    // action's planned scoop executes to the measurement pose.
    let (grid, config) = common::paper_grid();
    for file in common::ARMS {
        let platform = common::shipped_platform(file);
        let t =
            scoop_controller::bench::time_controller(&platform, &grid, &config.trajectory, 15, 3);
        assert_eq!(t.scoops, 15);
        assert!(t.failures.is_empty(), "{file}: {:?}", t.failures);
    }
}

/// The planner checks a candidate from the joints its trajectory was
/// solved with (`from_planned`, one IK per pose); the controller, sent
/// the poses alone, solves them again from the arm's joints
/// (`from_timed`). Seeded alike, both arrive at the same plan: the same
/// verdict and the same transfer, scoop and move to the measurement pose.
/// (Poses that were the IK solutions' own, off the targets by the IK
/// tolerance, gave another verdict for about one action in 200: the moves
/// between scoops are that sensitive to the last joints.)
#[test]
fn a_scoop_checked_from_its_planned_joints_is_the_one_the_controller_plans_from_its_poses() {
    let platform = platform();
    let config = ScoopConfig::paper_defaults();
    let (grid, _) = common::paper_grid();
    // From the measurement pose, where the arm waits between scoops.
    let start = platform
        .route_to_measurement(&platform.config.home)
        .unwrap()
        .pop()
        .unwrap();
    let (mut both, mut compared) = (0, 0);
    for index in (0..grid.len()).step_by(97) {
        let a = grid.action(index).unwrap();
        let Ok(t) = platform.timed_trajectory_from(&a, SURFACE, &config.trajectory, Some(&start))
        else {
            continue;
        };
        compared += 1;
        let planned = ScoopExecution::from_planned(&platform, &t, &start);
        let solved = ScoopExecution::from_timed(&platform, &t, &start);
        match (planned, solved) {
            (Ok(p), Ok(s)) => {
                both += 1;
                // To the bit: the same targets from the same seeds.
                assert_eq!(
                    p.planned_duration(),
                    s.planned_duration(),
                    "action {index}: from the planned joints, solved again"
                );
            }
            (Err(p), Err(s)) => assert_eq!(p.outcome, s.outcome, "action {index}"),
            (p, s) => panic!(
                "action {index}: from the planned joints {:?}, solved again {:?}",
                p.err().map(|r| r.reason),
                s.err().map(|r| r.reason)
            ),
        }
    }
    assert!(
        compared >= 80 && both >= 40,
        "{both} of {compared} plannable"
    );
}

/// A compliant arm can yield a hair past a joint limit under the soil's
/// force before its protective stop holds it there. The next scoop is
/// planned from the limit (as MoveIt's start-state bounds fix does), not
/// refused as a start outside the limits (the WAM's palm yaw stood 1.2
/// mrad past its limit after jams on OWLAT terrains). Further past, the
/// joint state is refused by name.
#[test]
fn an_arm_a_hair_past_a_joint_limit_is_planned_from_the_limit() {
    let platform = common::shipped_platform("owlat_wam.yaml");
    let config = ScoopConfig::paper_defaults();
    let t = platform
        .timed_trajectory(&action(HARD), SURFACE, &config.trajectory)
        .unwrap();
    let elbow = platform
        .arm
        .joint_names()
        .iter()
        .position(|n| n == "elbow_pitch_joint")
        .unwrap();
    let upper = platform.arm.limits()[elbow].upper;
    let mut past = platform.config.home.clone();
    past[elbow] = upper + 1e-3;
    let admitted = platform.start_state(&past).unwrap();
    assert_eq!(admitted[elbow], upper);
    for (j, (a, p)) in admitted.iter().zip(&past).enumerate() {
        if j != elbow {
            assert_eq!(a, p, "joint {j}");
        }
    }
    let exec = ScoopExecution::from_timed(&platform, &t, &past);
    assert!(exec.is_ok(), "{:?}", exec.err().map(|e| e.reason));
    past[elbow] = upper + 0.1;
    let err = ScoopExecution::from_timed(&platform, &t, &past)
        .err()
        .expect("refused");
    assert_eq!(err.outcome, ScoopStatus::Unreachable);
    assert!(
        err.reason.contains("elbow_pitch_joint") && err.reason.contains("past its limits"),
        "{}",
        err.reason
    );
}

/// Where the WAM stood, held by its protective stop, after a jam on an
/// OWLAT terrain (seed 4): the scoop in the soil, pushed 1 mm into the
/// near wall (1.1 cm past the guard's clearance), the palm yaw 1.2 mrad
/// past its limit and the wrist pitch near its own. Nothing could be
/// planned from there (the start broke the guard's rules, and no straight
/// lift keeping the scoop's orientation exists: the wrist would pass its
/// limits), so every next scoop was refused and the episode ended. Now the
/// arm is moved back inside the rules by a move that never goes deeper
/// (the guard's recovery), then lifted out with the scoop turned about the
/// vertical, its attack kept; the next scoop runs to the measurement pose
/// with every command through the guard.
#[test]
fn a_wam_held_in_a_wall_at_its_wrist_limits_recovers_and_scoops_again() {
    use scoop_controller::platform::scoop_angles;
    use scoop_controller::IkParams;
    let platform = common::shipped_platform("owlat_wam.yaml");
    let held = vec![
        -1.1150475898124437,
        1.8243887200055877,
        0.954937520212911,
        2.6221330807075396,
        -2.149926409252251,
        1.3345074733859843,
        2.9511577735112877,
    ];
    let start = platform.start_state(&held).unwrap();
    let tip = |q: &[f64]| platform.tray_from_base * platform.arm.fk(q).unwrap();
    let at_start = tip(&start);
    let wall = platform.config.tray.size[2];
    assert!(at_start.translation.z < wall, "the scoop is in the tray");
    let deep = -platform.least_slack(&start).unwrap();
    assert!(
        platform.guard_configuration(&start).is_err() && deep > 0.005,
        "the held arm breaks the guard's rules ({deep:.4} m)"
    );
    // The orientation-kept lift does not exist: the turn is needed.
    let mut straight_up = at_start;
    straight_up.translation.z = wall + 0.03;
    assert!(platform
        .arm
        .ik(
            &platform.pose_target(&straight_up),
            &start,
            &IkParams::for_feasibility()
        )
        .is_err());

    let route = platform
        .joint_route(&start, &platform.config.home)
        .expect("a route home from the held pose");
    let free = platform.recovery_move(&start).unwrap().expect("a recovery");
    assert_eq!(route[..2], [start.clone(), free.clone()]);
    let moved = (tip(&free).translation.vector - at_start.translation.vector).norm();
    assert!(
        moved < deep + 0.01,
        "the recovery moves the tip {moved:.3} m"
    );
    let (_, attack) = scoop_angles(&at_start.rotation);
    let mut out_of_the_tray = false;
    for w in route[1..].windows(2) {
        platform.check_joint_move(&w[0], &w[1]).unwrap();
        let p = tip(&w[1]);
        if !out_of_the_tray {
            // Up out of the soil, near where it stood, the attack kept.
            let sideways = (p.translation.vector - at_start.translation.vector)
                .xy()
                .norm();
            assert!(sideways < 0.04, "the tip strays {sideways:.3} m sideways");
            let (_, a) = scoop_angles(&p.rotation);
            assert!(
                (a - attack).abs() < 1.0,
                "attack {a:.1} deg, was {attack:.1}"
            );
            out_of_the_tray = p.translation.z > wall;
        }
    }
    assert!(out_of_the_tray, "the lift leaves the tray");

    // The next scoop: planned from the held joints and run on the arm
    // standing there, through the guard (a refused command aborts).
    let config = ScoopConfig::paper_defaults();
    let (grid, _) = common::paper_grid();
    let next = (0..grid.len()).step_by(97).find_map(|i| {
        let a = grid.action(i).unwrap();
        let t = platform
            .timed_trajectory_from(&a, SURFACE, &config.trajectory, Some(&start))
            .ok()?;
        ScoopExecution::from_planned(&platform, &t, &start).ok()
    });
    let exec = next.expect("a scoop plannable from the held pose");
    let mut arm = MockArm::new(held, 0.01, None);
    let r = run(&platform, exec, &mut arm, false, None);
    assert_eq!(
        r.result.outcome,
        ScoopStatus::Succeeded,
        "{}",
        r.result.reason
    );

    // The guard's recovery lets the arm out, never deeper in: a step along
    // the recovery move passes, the same step back refused.
    let dt = 1.0 / platform.config.controller.rate_hz;
    let step: Vec<f64> = start
        .iter()
        .zip(&free)
        .map(|(a, b)| a + (b - a) * 0.01)
        .collect();
    platform.guard_command(&step, &start, dt).unwrap();
    let back: Vec<f64> = start
        .iter()
        .zip(&free)
        .map(|(a, b)| a - (b - a) * 0.01)
        .collect();
    assert!(platform.least_slack(&back).unwrap() < -deep);
    assert!(platform.guard_command(&back, &start, dt).is_err());
    // Further out than the tolerance, nothing is planned from it.
    let mut strict = common::shipped_platform("owlat_wam.yaml");
    strict.config.safety.recovery_tolerance = 0.5 * deep;
    let why = strict.joint_route(&start, &strict.config.home).unwrap_err();
    assert!(why.contains("recovery tolerance"), "{why}");
}
