//! Feasibility verdicts for every action of the grid on a platform.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

use scoop_core::{ActionGrid, ScoopTrajectoryParams};

use crate::kinematics::IkParams;
use crate::platform::Platform;

pub struct GridReachability {
    pub platform: String,
    /// Per grid index: None when feasible, else the failure's category.
    pub verdicts: Vec<Option<&'static str>>,
    pub seconds: f64,
    /// Distinct feasibility checks run.
    pub checks: usize,
    /// s spent on the checks that passed, and on those that failed.
    pub seconds_feasible: f64,
    pub seconds_infeasible: f64,
}

impl GridReachability {
    pub fn feasible(&self) -> usize {
        self.verdicts.iter().filter(|v| v.is_none()).count()
    }

    pub fn fraction(&self) -> f64 {
        self.feasible() as f64 / self.verdicts.len().max(1) as f64
    }

    pub fn by_reason(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for v in self.verdicts.iter().flatten() {
            *m.entry(*v).or_insert(0) += 1;
        }
        m
    }

    pub fn markdown(&self, grid: &ActionGrid) -> String {
        let mut md = format!(
            "# Reachability of the action grid: {}\n\n{} of {} actions feasible ({:.1} %), at the nominal surface height. {} distinct checks (stiffness does not change the kinematics) in {:.2} s: {:.0} checks/s on one thread.\n\n| verdict | actions |\n|---|---|\n| feasible | {} |\n",
            self.platform,
            self.feasible(),
            self.verdicts.len(),
            100.0 * self.fraction(),
            self.checks,
            self.seconds,
            self.checks as f64 / self.seconds.max(1e-9),
            self.feasible()
        );
        for (k, n) in self.by_reason() {
            let _ = writeln!(md, "| {k} | {n} |");
        }
        let n_stiff = (self.verdicts.len() / self.checks.max(1)).max(1);
        let passed = self.feasible() / n_stiff;
        let failed = self.checks - passed.min(self.checks);
        let _ = writeln!(
            md,
            "\nFor the planner, which tests candidates in score order until one passes: a feasible action is confirmed in {:.2} ms on average, an infeasible one refused in {:.2} ms (every distinct IK solution of its first pose is tried).",
            1e3 * self.seconds_feasible / passed.max(1) as f64,
            1e3 * self.seconds_infeasible / failed.max(1) as f64
        );
        md += "\n## Feasible fraction per yaw\n\n| yaw (deg) | feasible |\n|---|---|\n";
        let per_yaw = grid.depth.len() * grid.stiffness.len();
        for (iyaw, yaw) in grid.yaw.iter().enumerate() {
            let (mut ok, mut n) = (0, 0);
            for (i, v) in self.verdicts.iter().enumerate() {
                if (i / per_yaw) % grid.yaw.len() == iyaw {
                    n += 1;
                    ok += v.is_none() as usize;
                }
            }
            let _ = writeln!(
                md,
                "| {:.0} | {:.1} % |",
                yaw.to_degrees(),
                100.0 * ok as f64 / n.max(1) as f64
            );
        }
        md
    }
}

/// Checks every grid action at the platform's nominal surface height.
/// Stiffness does not change the kinematics, so each (x, y, yaw, depth) is
/// checked once and the verdict shared by its stiffness levels.
pub fn grid_reachability(
    platform: &Platform,
    grid: &ActionGrid,
    params: &ScoopTrajectoryParams,
    ik: &IkParams,
) -> GridReachability {
    let start = Instant::now();
    let n_stiff = grid.stiffness.len().max(1);
    let mut verdicts = Vec::with_capacity(grid.len());
    let mut checks = 0;
    let (mut seconds_feasible, mut seconds_infeasible) = (0.0, 0.0);
    for i in (0..grid.len()).step_by(n_stiff) {
        checks += 1;
        let t = Instant::now();
        let verdict = match grid.action(i) {
            Some(action) => platform
                .check_action(&action, platform.config.nominal_surface, params, ik)
                .err()
                .map(|e| e.kind()),
            None => Some("not in grid"),
        };
        if verdict.is_none() {
            seconds_feasible += t.elapsed().as_secs_f64();
        } else {
            seconds_infeasible += t.elapsed().as_secs_f64();
        }
        verdicts.extend(std::iter::repeat_n(verdict, n_stiff.min(grid.len() - i)));
    }
    GridReachability {
        platform: platform.config.name.clone(),
        verdicts,
        seconds: start.elapsed().as_secs_f64(),
        checks,
        seconds_feasible,
        seconds_infeasible,
    }
}
