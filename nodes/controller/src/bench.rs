//! `scoop bench controller`: how long the controller's work takes on this
//! machine, per platform: planning a goal (IK along its poses, transfer
//! and measurement moves) and one control step (admittance, IK from the
//! last command, guard), measured over whole scoops against the mock arm.
//! A real UR5e takes commands at 500 Hz, so a step must stay well under
//! 2 ms.

use std::fmt::Write as _;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_core::{ActionGrid, ScoopTrajectoryParams};

use crate::execution::{Measurement, ScoopExecution, Step};
use crate::mock_arm::{MockArm, SoilContact};
use crate::platform::Platform;

/// Timings of one platform.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerTimings {
    pub platform: String,
    pub scoops: usize,
    /// s per goal plan, sorted.
    pub plans: Vec<f64>,
    /// s per control step, sorted.
    pub steps: Vec<f64>,
    /// Scoops that did not succeed against the mock arm (should be none).
    pub failures: Vec<String>,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Plans and runs `scoops` random feasible grid actions (seeded) on
/// `platform` against the mock arm in a flat soil, timing every plan and
/// every control step.
pub fn time_controller(
    platform: &Platform,
    grid: &ActionGrid,
    params: &ScoopTrajectoryParams,
    scoops: usize,
    seed: u64,
) -> ControllerTimings {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let surface = platform.config.nominal_surface;
    let dt = 1.0 / platform.config.controller.rate_hz;
    let (mut plans, mut steps, mut failures) = (Vec::new(), Vec::new(), Vec::new());
    let mut tries = 0;
    while plans.len() < scoops && tries < 100 * scoops.max(1) {
        tries += 1;
        let Some(action) = grid.action(rng.random_range(0..grid.len())) else {
            continue;
        };
        let Ok(planned) = platform.timed_trajectory(&action, surface, params) else {
            continue;
        };
        let home = platform.config.home.clone();
        let t = Instant::now();
        let Ok(mut execution) = ScoopExecution::from_timed(platform, &planned, &home) else {
            continue;
        };
        plans.push(t.elapsed().as_secs_f64());
        let mut arm = MockArm::new(
            home,
            0.01,
            Some(SoilContact {
                surface_z: surface,
                stiffness: 150.0,
            }),
        );
        let mut now = 0.0;
        loop {
            execution.joint_state_received(now);
            let (force, torque) = arm.wrench();
            let t = Instant::now();
            let step = execution.step(&Measurement {
                now,
                joints: arm.joints(),
                force,
                torque,
            });
            steps.push(t.elapsed().as_secs_f64());
            match step {
                Step::Command(q) => {
                    arm.command(&q);
                }
                Step::Finished(r) => {
                    if r.outcome != scoop_core::ScoopStatus::Succeeded {
                        failures.push(format!(
                            "action ({:.3}, {:.3}, yaw {:.0} deg, depth {:.3}): {:?}: {}",
                            action.x,
                            action.y,
                            action.yaw.to_degrees(),
                            action.depth,
                            r.outcome,
                            r.reason
                        ));
                    }
                    break;
                }
            }
            arm.step(platform, dt);
            now += dt;
        }
    }
    plans.sort_by(f64::total_cmp);
    steps.sort_by(f64::total_cmp);
    ControllerTimings {
        platform: platform.config.name.clone(),
        scoops: plans.len(),
        plans,
        steps,
        failures,
    }
}

/// The report over several platforms.
pub fn markdown(timings: &[ControllerTimings]) -> String {
    let mut md = String::from(
        "# Controller benchmark\n\nPer platform: random feasible grid actions (seeded), each planned from home (`ScoopExecution::from_timed`: IK along the poses, transfer and measurement moves) and run to its end against the mock arm in a 150 N/m flat soil, every control step timed (admittance law, IK from the last command, the command guard). One thread.\n\n| platform | scoops | plan median (ms) | plan p90 (ms) | steps | step median (us) | step p99 (us) | step max (us) | scoops not succeeded |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for t in timings {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {} | {:.1} | {:.1} | {:.1} | {} |",
            t.platform,
            t.scoops,
            1e3 * quantile(&t.plans, 0.5),
            1e3 * quantile(&t.plans, 0.9),
            t.steps.len(),
            1e6 * quantile(&t.steps, 0.5),
            1e6 * quantile(&t.steps, 0.99),
            1e6 * t.steps.last().copied().unwrap_or(f64::NAN),
            t.failures.len()
        );
    }
    for t in timings.iter().filter(|t| !t.failures.is_empty()) {
        let _ = writeln!(md, "\n{} scoops that did not succeed:\n", t.platform);
        for f in &t.failures {
            let _ = writeln!(md, "- {f}");
        }
    }
    md
}
