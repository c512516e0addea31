//! `scoop bench sim-node`: what the simulator node's work costs on this
//! machine, and so how fast than real time it can run. Whole scoops of
//! random feasible grid actions (seeded) are run through the in-process
//! loop ([`crate::in_process`]: the controller library driving the
//! simulated robot); each control step of the robot (arm, stepwise
//! physics, the messages it publishes) is timed, and every camera period
//! a frame is rendered and turned into its messages, as the node does.
//! The achievable real-time factor is simulated time over the node's work;
//! DDS delivery is not in it (the node logs the factor it achieves).

use std::fmt::Write as _;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_controller::kinematics::IkParams;
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ScoopTrajectoryParams};
use scoop_msgs::builtin_interfaces::Time;
use scoop_sim::tool_contact::{ToolContact, ToolContactParams};

use crate::arm::SimArm;
use crate::messages::{arm_messages, camera_messages, scoop_depth_messages};
use crate::robot::{at_measurement_pose, SimRobot};
use crate::{in_process, SimNodeParams, SimWorld};

#[derive(Debug, Clone, PartialEq)]
pub struct SimNodeTimings {
    pub platform: String,
    pub terrain: String,
    pub scoops: usize,
    /// s of simulated time run.
    pub simulated: f64,
    /// s per control step (arm, physics, state messages), sorted; and
    /// those of steps with the scoop in the soil.
    pub steps: Vec<f64>,
    pub steps_in_soil: Vec<f64>,
    /// s per camera frame (render + messages), sorted.
    pub frames: Vec<f64>,
    /// s per scoop-camera image at the measurement pose, sorted.
    pub scoop_views: Vec<f64>,
    pub camera_rate_hz: f64,
    /// m per scoop: the arm's least clearance from the tray (walls, floor)
    /// over the soil-contact part of its plan, less that over the steps it
    /// was in the soil, sorted. What the compliant track took from the
    /// plan's margin: the planning padding must cover it.
    pub clearance_lost: Vec<f64>,
    /// m: the platform's `collision.planning_padding`.
    pub planning_padding: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

impl SimNodeTimings {
    /// Simulated seconds per second of the node's work: with the camera at
    /// its rate, and with no camera.
    pub fn real_time_factors(&self) -> (f64, f64) {
        let steps: f64 = self.steps.iter().sum();
        let camera: f64 = self.frames.iter().sum::<f64>() + self.scoop_views.iter().sum::<f64>();
        (self.simulated / (steps + camera), self.simulated / steps)
    }
}

/// Runs `scoops` random feasible grid actions on `world` (which keeps
/// what the scoops did to it), timing the node's work.
pub fn time_sim_node(
    world: &mut SimWorld,
    platform: &Platform,
    params: &SimNodeParams,
    grid: &ActionGrid,
    trajectory: &ScoopTrajectoryParams,
    scoops: usize,
    seed: u64,
) -> SimNodeTimings {
    let contact: ToolContactParams = params.arm.contact;
    let gains = scoop_core::ImpedanceGains::PAPER_HARD;
    let materials = world.assets().library.materials.len();
    let mut robot = SimRobot::new(
        SimArm::new(platform.config.home.clone(), params.arm.speed_tolerance),
        ToolContact::new(contact, gains, trajectory.close_angle_deg, materials),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let camera_period = 1.0 / params.camera_rate_hz;
    let mut t = SimNodeTimings {
        platform: platform.config.name.clone(),
        terrain: world.terrain_name().to_string(),
        scoops: 0,
        simulated: 0.0,
        steps: Vec::new(),
        steps_in_soil: Vec::new(),
        frames: Vec::new(),
        scoop_views: Vec::new(),
        camera_rate_hz: params.camera_rate_hz,
        clearance_lost: Vec::new(),
        planning_padding: platform.config.collision.planning_padding,
    };
    let mut tries = 0;
    while t.scoops < scoops && tries < 100 * scoops.max(1) {
        tries += 1;
        let Some(action) = grid.action(rng.random_range(0..grid.len())) else {
            continue;
        };
        let surface = world.terrain().surface_at(action.x, action.y);
        let Ok(plan) = platform.timed_trajectory(&action, surface, trajectory) else {
            continue;
        };
        robot.contact.gains = action.gains;
        let planned_clearance =
            planned_contact_clearance(platform, &action, surface, trajectory, robot.arm.joints());
        let mut executed_clearance = f64::INFINITY;
        let mut next_frame = 0.0;
        let run = in_process::execute(
            platform,
            world,
            &mut robot,
            &plan,
            |world, robot, state, now, took| {
                // The step just taken, with the state messages the node builds.
                let start = Instant::now();
                let stamp = Time::from_nanos((now * 1e9) as i64);
                let _ = arm_messages(platform, &params.arm.wrench_frame, state, stamp);
                let step = took + start.elapsed().as_secs_f64();
                t.steps.push(step);
                if robot.contact.in_soil() {
                    t.steps_in_soil.push(step);
                    if let Ok(body) = platform.body_points(&state.joints) {
                        executed_clearance = executed_clearance.min(platform.arm_clearance(&body));
                    }
                }
                if now + 1e-9 >= next_frame {
                    next_frame += camera_period;
                    let start = Instant::now();
                    let frame = world.capture();
                    let _ = camera_messages(&frame, stamp, params.depth_encoding);
                    t.frames.push(start.elapsed().as_secs_f64());
                    if at_measurement_pose(
                        platform,
                        state,
                        params.arm.measurement_position_tolerance,
                        params.arm.measurement_angle_tolerance_deg,
                        params.arm.still_speed,
                    ) {
                        let start = Instant::now();
                        let view = world.scoop_view(robot.contact.held());
                        let k = world.camera().intrinsics;
                        let _ = scoop_depth_messages(&view, &k, stamp, params.depth_encoding);
                        t.scoop_views.push(start.elapsed().as_secs_f64());
                    }
                }
            },
        );
        t.simulated += run.seconds;
        t.scoops += 1;
        if let Some(planned) = planned_clearance.filter(|_| executed_clearance.is_finite()) {
            log::debug!(
                "action {action:?}: arm clearance {planned:.4} m planned, {executed_clearance:.4} m in the soil, ended {:?}",
                run.result.outcome
            );
            t.clearance_lost.push(planned - executed_clearance);
        }
    }
    for v in [
        &mut t.clearance_lost,
        &mut t.steps,
        &mut t.steps_in_soil,
        &mut t.frames,
        &mut t.scoop_views,
    ] {
        v.sort_by(f64::total_cmp);
    }
    t
}

/// The arm's least clearance from the tray over the densified path's
/// points that touch the soil (penetrate to lift), solved from the arm's
/// joints `start` first, as the controller will solve the scoop.
fn planned_contact_clearance(
    platform: &Platform,
    action: &scoop_core::Action,
    surface: f64,
    trajectory: &ScoopTrajectoryParams,
    start: &[f64],
) -> Option<f64> {
    let targets = platform.path_targets(action, surface, trajectory);
    let start = start.to_vec();
    let seeds = std::iter::once(&start).chain(platform.ik_seeds());
    let path = platform
        .solve_targets(&targets, seeds, &IkParams::for_feasibility())
        .ok()?;
    path.waypoints
        .iter()
        .zip(&path.phases)
        .filter(|(_, phase)| phase.in_soil())
        .filter_map(|(q, _)| platform.body_points(q).ok())
        .map(|body| platform.arm_clearance(&body))
        .reduce(f64::min)
}

/// The report.
pub fn markdown(t: &SimNodeTimings) -> String {
    let us = |v: &[f64], q| quantile(v, q) * 1e6;
    let ms = |v: &[f64], q| quantile(v, q) * 1e3;
    let (with_camera, without) = t.real_time_factors();
    let mut s = String::new();
    let _ = writeln!(s, "# Simulator node benchmark\n");
    let _ = writeln!(
        s,
        "The node's work in process (`scoop_sim_node::bench`): {} random feasible grid scoops of the {} on `{}`, driven by the controller library at its control rate through the simulated robot; every control step of the robot (arm, stepwise physics, the joint-state, wrench and /tf messages) timed, a camera frame rendered and packed every {:.0} ms of simulated time, the scoop camera's image at the measurement pose. Physics on one thread, rendering on the machine's cores (rayon), as in the node; DDS delivery not included (the node logs the factor it achieves).\n",
        t.scoops,
        t.platform,
        t.terrain,
        1e3 / t.camera_rate_hz
    );
    let _ = writeln!(s, "| | median | p99 | max | count |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (name, v, unit) in [
        ("control step (us)", &t.steps, "us"),
        (
            "control step, scoop in the soil (us)",
            &t.steps_in_soil,
            "us",
        ),
        ("camera frame: render + messages (ms)", &t.frames, "ms"),
        ("scoop camera image (ms)", &t.scoop_views, "ms"),
    ] {
        let f = if unit == "us" { us } else { ms };
        let _ = writeln!(
            s,
            "| {name} | {:.1} | {:.1} | {:.1} | {} |",
            f(v, 0.5),
            f(v, 0.99),
            f(v, 1.0),
            v.len()
        );
    }
    let _ = writeln!(
        s,
        "\n{:.1} s simulated. Achievable real-time factor: **{with_camera:.1}x** with the camera at {} Hz, {without:.1}x without it.",
        t.simulated, t.camera_rate_hz
    );
    let mm = |q| quantile(&t.clearance_lost, q) * 1e3;
    let _ = writeln!(
        s,
        "\nClearance the compliant track took from the plan (the arm's least distance to the tray's walls and floor over the plan's soil-contact waypoints, less that over the steps in the soil; {} scoops): median {:.2} mm, p90 {:.2} mm, p99 {:.2} mm, max {:.2} mm. The platform's `collision.planning_padding` is {:.1} mm.",
        t.clearance_lost.len(),
        mm(0.5),
        mm(0.9),
        mm(0.99),
        mm(1.0),
        t.planning_padding * 1e3
    );
    s
}
