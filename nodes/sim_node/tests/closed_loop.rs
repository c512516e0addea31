//! The controller library driving the simulated robot in process, as the
//! two nodes do over DDS: one ScoopExecution step per control period from
//! the robot's last reported state (a period of delay), the robot stepped
//! under the command. Against ScoopExecutor::execute on the same terrain.

use std::path::{Path, PathBuf};

use scoop_controller::Platform;
use scoop_core::{Action, ScoopStatus, ScoopTrajectoryParams, Stiffness};
use scoop_dataset::SimAssets;
use scoop_sim::noise::rng;
use scoop_sim::scoop::ScoopOutcome;
use scoop_sim::tool_contact::{ToolContact, ToolContactParams};
use scoop_sim_node::arm::SimArm;
use scoop_sim_node::in_process;
use scoop_sim_node::robot::SimRobot;
use scoop_sim_node::{SimWorld, TerrainChoice};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const CONTACT: ToolContactParams = ToolContactParams {
    rigid_stiffness: 5000.0,
    exit_height: 0.01,
    close_threshold_deg: 3.0,
    entry_speed: 0.005,
    dump_height: 0.10,
};

struct Run {
    result: scoop_controller::execution::ExecutionResult,
    outcome: Option<ScoopOutcome>,
    terrain_lost: f64,
    held: f64,
    /// Where the arm ended, and the command it was left moving toward.
    joints: Vec<f64>,
    command: Vec<f64>,
}

fn over_the_loop(world: &mut SimWorld, platform: &Platform, action: &Action) -> Run {
    let params = ScoopTrajectoryParams::paper_defaults();
    let surface = world.terrain().surface_at(action.x, action.y);
    let before = world.terrain_volume();
    let plan = platform.timed_trajectory(action, surface, &params).unwrap();
    let n = world.assets().library.materials.len();
    let mut robot = SimRobot::new(
        SimArm::new(platform.config.home.clone(), 2.0),
        ToolContact::new(CONTACT, action.gains, params.close_angle_deg, n),
    );
    let run = in_process::execute(platform, world, &mut robot, &plan, |_, _, _, _, _| {});
    Run {
        result: run.result,
        outcome: run.ended.last().cloned(),
        terrain_lost: before - world.terrain_volume(),
        held: robot.contact.held().iter().sum(),
        joints: robot.arm.joints().to_vec(),
        command: robot.arm.target().to_vec(),
    }
}

fn in_process(world: &SimWorld, action: &Action, seed: u64) -> ScoopOutcome {
    world.executor_outcome(
        action,
        &ScoopTrajectoryParams::paper_defaults(),
        &mut rng(seed, 11),
    )
}

fn action(x: f64, y: f64, yaw: f64, depth: f64, stiffness: Stiffness) -> Action {
    Action::with_paper_gains(x, y, yaw, depth, stiffness)
}

fn world(recipe: &str, material: &str, seed: u64) -> SimWorld {
    let assets = SimAssets::load(&root().join("config")).unwrap();
    let choice = TerrainChoice::Recipe {
        recipe: recipe.into(),
        materials: vec![material.into()],
        seed,
    };
    SimWorld::new(assets, &choice).unwrap()
}

fn ur5e() -> Platform {
    Platform::load(&root().join("config/platforms/uiuc_ur5e.yaml"), &root()).unwrap()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// The loop and the executor run one physics (ScoopSession) under one
/// admittance law; what differs is timing: the controller's 100 Hz with a
/// period of delay and its own path timing (3 cm/s in soil, not 5), the
/// soil resolved per 2 mm of actual travel rather than of reference path,
/// the scoop angle the arm really holds (the executor uses the
/// reference's), and other noise draws. Seen on sand: the loop holds 15 %
/// less than the executor's mean over five seeds (whose own spread is
/// 4 %), and reaches the same depth within 2 mm; the bounds are 25 % and
/// 4 mm.
#[test]
fn the_controller_and_simulated_arm_scoop_what_the_executor_scoops_and_conserve_mass() {
    let platform = ur5e();
    let mut w = world("single", "sand", 5);
    let a = action(0.40, 0.30, 0.0, 0.04, Stiffness::Hard);
    let executor: Vec<ScoopOutcome> = (0..5).map(|s| in_process(&w, &a, s)).collect();
    let before = w.capture();
    let run = over_the_loop(&mut w, &platform, &a);
    // The camera sees the scoop's trench (its noise-free view is rendered
    // afresh once the terrain changed).
    let after = w.capture();
    let deeper = before
        .depth
        .iter()
        .zip(&after.depth)
        .filter(|(b, a)| **a - **b > 0.01)
        .count();
    assert!(deeper > 200, "{deeper} pixels see the trench");
    assert_eq!(
        run.result.outcome,
        ScoopStatus::Succeeded,
        "{}",
        run.result.reason
    );
    let o = run.outcome.expect("the scoop ended in the terrain");
    assert_eq!(o.status, ScoopStatus::Succeeded, "{}", o.reason);
    let expected = mean(executor.iter().map(|e| e.volume));
    assert!(
        (o.volume - expected).abs() < 0.25 * expected,
        "loop {:.1} cm^3, executor {:.1} cm^3",
        o.volume * 1e6,
        expected * 1e6
    );
    let depth = mean(executor.iter().map(|e| e.achieved_depth));
    assert!(
        (o.achieved_depth - depth).abs() < 0.004,
        "loop {:.4} m, executor {depth:.4} m",
        o.achieved_depth
    );
    // What left the terrain is in the scoop; the spill went back to it.
    assert!(run.held > 0.0);
    assert!(
        (run.terrain_lost - run.held).abs() < 1e-9,
        "terrain lost {} m^3, scoop holds {} m^3",
        run.terrain_lost,
        run.held
    );
}

#[test]
fn soft_digs_shallower_than_hard_by_roughly_the_executors_ratio() {
    let platform = ur5e();
    let depth_of = |stiffness| {
        let mut w = world("single", "sand", 5);
        let a = action(0.40, 0.30, 0.0, 0.04, stiffness);
        let executor = mean((0..5).map(|s| in_process(&w, &a, s).achieved_depth));
        let run = over_the_loop(&mut w, &platform, &a);
        (run.outcome.expect("ended").achieved_depth, executor)
    };
    let (soft, soft_executor) = depth_of(Stiffness::Soft);
    let (hard, hard_executor) = depth_of(Stiffness::Hard);
    assert!(soft < hard, "soft {soft:.4} m, hard {hard:.4} m");
    let (ratio, expected) = (soft / hard, soft_executor / hard_executor);
    assert!(
        (ratio - expected).abs() < 0.15,
        "soft/hard depth over the loop {ratio:.2}, in the executor {expected:.2}"
    );
}

/// A hard scoop into a bed of rocks (the paper's Single Rock terrain):
/// the executor jams in most draws, on the force of rocks wedged against
/// the blade (the arm's protective stop); over the loop the blade stops
/// against them, and the arm's protective stop or the controller seeing
/// the tip fall behind its reference ends the scoop as jammed, with the
/// reason.
#[test]
fn a_hard_scoop_into_a_rock_bed_ends_jammed_with_a_reason() {
    let platform = ur5e();
    let w = world("single", "rock", 5);
    // Whether a scoop jams is set by the rocks and buried clusters where it
    // goes (fixed in the terrain), all but the arm's 1 mm repeatability:
    // a spot of the bed where the executor jams in 15 of 16 draws.
    let jams = |a: &Action| {
        (0..16)
            .filter(|s| in_process(&w, a, *s).status == ScoopStatus::Jammed)
            .count()
    };
    let candidates = [0.40, 0.35, 0.45, 0.30, 0.50];
    let counts: Vec<usize> = candidates
        .iter()
        .map(|x| jams(&action(*x, 0.30, 0.0, 0.06, Stiffness::Hard)))
        .collect();
    // Over the loop the tip follows the controller's path, not the
    // executor's reference, and may pass other clusters: the first
    // reliable spot where the loop's scoop jams too.
    let reliable: Vec<f64> = candidates
        .iter()
        .zip(&counts)
        .filter(|(_, n)| **n >= 15)
        .map(|(x, _)| *x)
        .collect();
    assert!(
        !reliable.is_empty(),
        "no spot of the rock bed jams reliably: {counts:?} of 16"
    );
    let run = reliable
        .iter()
        .map(|x| {
            let a = action(*x, 0.30, 0.0, 0.06, Stiffness::Hard);
            over_the_loop(&mut world("single", "rock", 5), &platform, &a)
        })
        .find(|run| {
            run.outcome
                .as_ref()
                .is_some_and(|o| o.status == ScoopStatus::Jammed)
        })
        .unwrap_or_else(|| panic!("over the loop no reliable spot {reliable:?} jammed"));
    let o = run.outcome.expect("the scoop met the terrain");
    assert_eq!(o.status, ScoopStatus::Jammed, "{}", o.reason);
    assert!(o.reason.contains("exceeded"), "{}", o.reason);
    assert!(
        o.volume == 0.0 && run.held == 0.0,
        "a jammed scoop holds nothing"
    );
    assert_eq!(
        run.result.outcome,
        ScoopStatus::Jammed,
        "{}",
        run.result.reason
    );
    // Whichever comes first: the arm's protective stop on the force, or
    // the controller's own reading of the tip trailing its reference.
    assert!(
        run.result.reason.contains("protective stop: force")
            || run
                .result
                .reason
                .contains("behind its reference along the drag"),
        "{}",
        run.result.reason
    );
    // The goal's end holds the arm where the rocks stopped it, as the
    // controller node does: its last command lay past them.
    assert_eq!(
        run.command, run.joints,
        "left pressing toward its last command"
    );
}

/// The arm's moves between scoops stay out of the soil: a scoop in every
/// drag direction across one terrain, the arm carried from each to the
/// next as a rollout carries it, touches the ground once per goal, and
/// what the scoop holds at the measurement pose is what that scoop took.
/// (Straight joint moves to the measurement pose once swung the blade
/// back through the soil, and the second scoop's contents were measured.)
#[test]
fn between_scoops_the_arm_keeps_out_of_the_soil_and_the_scoop_holds_its_own_take() {
    let platform = ur5e();
    let mut w = world("single", "sand", 5);
    let params = ScoopTrajectoryParams::paper_defaults();
    let n = w.assets().library.materials.len();
    let mut robot = SimRobot::new(
        SimArm::new(platform.config.home.clone(), 2.0),
        ToolContact::new(
            CONTACT,
            Stiffness::Hard.paper_gains(),
            params.close_angle_deg,
            n,
        ),
    );
    let mut executed = 0;
    let spots = [(0.30, 0.25), (0.45, 0.33), (0.60, 0.27), (0.70, 0.21)];
    for (i, k) in (0..spots.len()).flat_map(|i| (0..8).map(move |k| (i, k))) {
        let yaw = k as f64 * std::f64::consts::FRAC_PI_4;
        let (x, y) = spots[i];
        let a = action(x, y, yaw, 0.05, Stiffness::Hard);
        let surface = w.terrain().surface_at(a.x, a.y);
        let Ok(plan) = platform.timed_trajectory(&a, surface, &params) else {
            continue;
        };
        let run = in_process::execute(&platform, &mut w, &mut robot, &plan, |_, _, _, _, _| {});
        if run.result.outcome == ScoopStatus::Unreachable {
            continue;
        }
        executed += 1;
        let contacts: Vec<(ScoopStatus, f64)> = run
            .ended
            .iter()
            .map(|o| (o.status, o.volume * 1e6))
            .collect();
        assert_eq!(
            contacts.len(),
            1,
            "at ({x}, {y}), yaw {k} x 45 deg: soil contacts {contacts:?}"
        );
        if run.ended[0].status == ScoopStatus::Succeeded {
            let held: f64 = robot.contact.held().iter().sum();
            assert!(
                (held - run.ended[0].volume).abs() < 1e-12,
                "at ({x}, {y}), yaw {k} x 45 deg: holds {:.1} cm^3, the scoop took {:.1}",
                held * 1e6,
                run.ended[0].volume * 1e6
            );
        }
    }
    // 21 today: three are infeasible at (0.70, 0.21), and eight transfers
    // from the measurement pose find a wrist limit or the workspace box in
    // the way (22 of 32 with straight moves that ploughed the soil).
    assert!(
        executed >= 20,
        "only {executed} of 32 scoops could be planned"
    );
}
