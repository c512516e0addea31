//! Scores over the grid and the best feasible action.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scoop_controller::execution::ScoopExecution;
use scoop_controller::trajectory::TimedTrajectory;
use scoop_controller::{Infeasible, Platform};
use scoop_core::{Action, ActionGrid, ScoopTrajectoryParams};
use scoop_perception::volmax::{swept_intersections, ScoopShape};
use scoop_perception::{start_height, TrayHeightmap};
use serde::Deserialize;

/// How an episode picks its next scoop (the paper's methods at deployment).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Policy {
    /// mean + gamma std (kCMD and the adaptive baselines).
    Ucb,
    /// The mean alone (SL).
    Greedy,
    /// Beyond the paper: the chance that the scoop reaches the episode's
    /// threshold B under the model's Gaussian predictive, Phi((mean - B) /
    /// std) (std of a new measurement, noise included), which is what an
    /// episode is judged by: below B it pays to be uncertain, above B to
    /// be sure. Ranked by its argument; a model without a variance (SL)
    /// ranks by the mean.
    Reach,
    /// The swept volume's intersection with the terrain (no model).
    #[serde(rename = "volmax")]
    VolMax,
    /// Uniform over the grid (no model).
    Random,
}

impl Policy {
    pub const ALL: [Policy; 5] = [
        Policy::Ucb,
        Policy::Greedy,
        Policy::Reach,
        Policy::VolMax,
        Policy::Random,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Policy::Ucb => "ucb",
            Policy::Greedy => "greedy",
            Policy::Reach => "reach",
            Policy::VolMax => "volmax",
            Policy::Random => "random",
        }
    }

    pub fn parse(s: &str) -> Option<Policy> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    /// Whether the policy scores with the model's predictions.
    pub fn uses_model(self) -> bool {
        matches!(self, Policy::Ucb | Policy::Greedy | Policy::Reach)
    }
}

/// The smallest std `Policy::Reach` divides by (cm^3): a point estimate
/// then ranks by its mean.
pub const REACH_MIN_STD_CM3: f64 = 1e-3;

/// One action's score under a model-scoring policy (`uses_model`) from
/// its predicted mean and std (cm^3) and the episode's B; None for the
/// policies that score without a model.
pub fn model_score(
    policy: Policy,
    gamma: f64,
    threshold_cm3: f64,
    mean: f32,
    std: f32,
) -> Option<f64> {
    let (m, s) = (mean as f64, std as f64);
    match policy {
        Policy::Ucb => Some(m + gamma * s),
        Policy::Greedy => Some(m),
        Policy::Reach => Some((m - threshold_cm3) / s.max(REACH_MIN_STD_CM3)),
        Policy::VolMax | Policy::Random => None,
    }
}

impl std::fmt::Display for Policy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a policy scores from.
pub enum ScoreInputs<'a> {
    Model {
        mean: &'a [f32],
        std: &'a [f32],
        /// The episode's B (Reach scores against it).
        threshold_cm3: f64,
    },
    Map(&'a TrayHeightmap),
    None,
}

/// A score for every grid action (higher is better). Vol-Max scores in
/// cm^3 of swept terrain; random draws from `rng`.
pub fn scores(
    policy: Policy,
    gamma: f64,
    inputs: &ScoreInputs<'_>,
    grid: &ActionGrid,
    params: &ScoopTrajectoryParams,
    shape: &ScoopShape,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<f64>, PlanError> {
    let n = grid.len();
    match (policy, inputs) {
        (
            Policy::Ucb | Policy::Greedy | Policy::Reach,
            ScoreInputs::Model {
                mean,
                std,
                threshold_cm3,
            },
        ) => {
            if mean.len() != n || std.len() != n {
                return Err(PlanError::Predictions {
                    mean: mean.len(),
                    std: std.len(),
                    actions: n,
                });
            }
            Ok(mean
                .iter()
                .zip(*std)
                .filter_map(|(&m, &s)| model_score(policy, gamma, *threshold_cm3, m, s))
                .collect())
        }
        (Policy::VolMax, ScoreInputs::Map(map)) => {
            let actions: Vec<_> = grid.actions().collect();
            let v: Vec<f64> = swept_intersections(map, &actions, params, shape)
                .into_iter()
                .map(|v| v * 1e6)
                .collect();
            if log::log_enabled!(log::Level::Debug) {
                let top = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                log::debug!(
                    "Vol-Max: best {top:.3} cm^3, {} actions within 1e-9 of it",
                    v.iter()
                        .filter(|&&x| (top - x).abs() <= 1e-9 * top.abs())
                        .count()
                );
            }
            Ok(v)
        }
        (Policy::Random, _) => Ok((0..n).map(|_| rng.random::<f64>()).collect()),
        (p, _) => Err(PlanError::MissingInputs(p)),
    }
}

/// The random policy's generator for an episode: the configured seed and
/// the episode's id, so reruns repeat and episodes differ.
pub fn episode_rng(seed: u64, episode_id: &str) -> ChaCha8Rng {
    // FNV-1a: stable across platforms and Rust versions, unlike DefaultHasher.
    let mut h: u64 = 0xcbf29ce484222325;
    for b in episode_id.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    ChaCha8Rng::seed_from_u64(seed ^ h)
}

/// Action indices from the best score down; equal scores in grid order.
pub fn ranked(scores: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| {
        let (sa, sb) = (scores[a], scores[b]);
        // NaN ranks last.
        let key = |s: f64| if s.is_nan() { f64::NEG_INFINITY } else { s };
        key(sb).total_cmp(&key(sa)).then(a.cmp(&b))
    });
    order
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("predictions have {mean} means and {std} stds for {actions} actions")]
    Predictions {
        mean: usize,
        std: usize,
        actions: usize,
    },
    #[error("policy {0} has nothing to score with")]
    MissingInputs(Policy),
    #[error("none of the {tried} best-scoring actions can be planned (first: {first})")]
    NothingFeasible { tried: usize, first: String },
}

/// Why planning passed over a better-scoring action.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Its path was already refused at another stiffness (action `first`).
    #[error("the path of action {first} (another stiffness), rejected")]
    SamePath { first: usize },
    /// The scoop's own path: IK, the tray, the workspace.
    #[error(transparent)]
    Path(#[from] Infeasible),
    /// The controller's check from the arm's joints: the transfer there,
    /// the move to the measurement pose.
    #[error("{0}")]
    Route(String),
}

/// What a refusal comes down to, for counting by cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RefusalCause {
    /// The blade's commanded path dips below the tray floor: a deep scoop
    /// where the fill is thin (met by the clearance rules, or first by the
    /// workspace box, whose floor is the tray's).
    ScoopBelowFloor,
    ScoopOutsideTray,
    ArmNearWall,
    ArmNearFloor,
    Unreachable,
    OutsideWorkspace,
    Route,
    SamePath,
}

impl RefusalCause {
    pub const ALL: [RefusalCause; 8] = [
        RefusalCause::ScoopBelowFloor,
        RefusalCause::ScoopOutsideTray,
        RefusalCause::ArmNearWall,
        RefusalCause::ArmNearFloor,
        RefusalCause::Unreachable,
        RefusalCause::OutsideWorkspace,
        RefusalCause::Route,
        RefusalCause::SamePath,
    ];

    /// A column name for reports.
    pub fn name(self) -> &'static str {
        match self {
            RefusalCause::ScoopBelowFloor => "scoop_below_floor",
            RefusalCause::ScoopOutsideTray => "scoop_outside_tray",
            RefusalCause::ArmNearWall => "arm_near_wall",
            RefusalCause::ArmNearFloor => "arm_near_floor",
            RefusalCause::Unreachable => "unreachable",
            RefusalCause::OutsideWorkspace => "outside_workspace",
            RefusalCause::Route => "route",
            RefusalCause::SamePath => "same_path",
        }
    }
}

impl Refusal {
    pub fn cause(&self) -> RefusalCause {
        use scoop_controller::collision::Clearance;
        use scoop_controller::control::SafetyViolation;
        match self {
            Refusal::SamePath { .. } => RefusalCause::SamePath,
            Refusal::Route(_) => RefusalCause::Route,
            Refusal::Path(Infeasible::Unreachable { .. }) => RefusalCause::Unreachable,
            // The workspace box's pre-check meets a blade below the tray
            // floor (z < 0 in the tray frame) before the clearance rules do.
            Refusal::Path(Infeasible::Unsafe {
                what: SafetyViolation::Workspace { z, .. },
                ..
            }) if *z < 0.0 => RefusalCause::ScoopBelowFloor,
            Refusal::Path(Infeasible::Unsafe { .. }) => RefusalCause::OutsideWorkspace,
            Refusal::Path(Infeasible::TrayCollision { what, .. }) => match what {
                Clearance::ScoopBelowFloor { .. } => RefusalCause::ScoopBelowFloor,
                Clearance::ScoopOutsideInterior { .. } => RefusalCause::ScoopOutsideTray,
                Clearance::ArmNearWall { .. } => RefusalCause::ArmNearWall,
                Clearance::ArmNearFloor { .. } => RefusalCause::ArmNearFloor,
            },
        }
    }
}

/// How many candidates were passed over for each cause.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RefusalCounts([u32; RefusalCause::ALL.len()]);

impl RefusalCounts {
    pub fn of<'a>(refusals: impl IntoIterator<Item = &'a Refusal>) -> Self {
        let mut counts = Self::default();
        for r in refusals {
            counts.0[r.cause() as usize] += 1;
        }
        counts
    }

    pub fn get(&self, cause: RefusalCause) -> u32 {
        self.0[cause as usize]
    }

    pub fn total(&self) -> u32 {
        self.0.iter().sum()
    }
}

/// As a map from cause name to count.
impl serde::Serialize for RefusalCounts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(RefusalCause::ALL.len()))?;
        for cause in RefusalCause::ALL {
            map.serialize_entry(cause.name(), &self.get(cause))?;
        }
        map.end()
    }
}

/// "none", or the causes that occurred with their counts ("20
/// scoop_below_floor, 16 same_path"), for logs.
impl std::fmt::Display for RefusalCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = RefusalCause::ALL
            .iter()
            .filter(|c| self.get(**c) > 0)
            .map(|c| format!("{} {}", self.get(*c), c.name()))
            .collect();
        if parts.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

/// The action to execute, its trajectory and what was passed over.
#[derive(Debug, Clone)]
pub struct PlannedScoop {
    pub index: usize,
    pub action: Action,
    pub score: f64,
    /// The surface under the start point, from the observation's map.
    pub surface_z: f64,
    pub trajectory: TimedTrajectory,
    /// Better-scoring actions the arm could not carry out, and why.
    pub rejected: Vec<(usize, Refusal)>,
    /// Trajectories planned to find it (this one included): an action
    /// whose path was already rejected at another stiffness is not planned
    /// again.
    pub checks: usize,
}

/// The best-scoring action whose trajectory the platform can carry out,
/// trying at most `max_checks` in score order; `excluded` actions (the
/// controller could not carry them out this episode) are passed over.
/// With the arm's joints `start`, the check is the controller's own: the
/// transfer from there, the scoop, the move to the measurement pose.
#[allow(clippy::too_many_arguments)]
pub fn plan_best(
    platform: &Platform,
    grid: &ActionGrid,
    scores: &[f64],
    excluded: &std::collections::BTreeSet<usize>,
    map: &TrayHeightmap,
    params: &ScoopTrajectoryParams,
    max_checks: usize,
    start: Option<&[f64]>,
) -> Result<PlannedScoop, PlanError> {
    let mut rejected = Vec::new();
    // The stiffness sets the controller's gains, not the path: an action
    // whose path failed at one stiffness fails at every other. Grid
    // indices run over the stiffness levels fastest.
    let levels = grid.stiffness.len().max(1);
    let mut failed_paths: std::collections::HashMap<usize, usize> = Default::default();
    let mut checks = 0;
    let candidates = ranked(scores).into_iter().filter(|i| !excluded.contains(i));
    for index in candidates.take(max_checks) {
        let Some(action) = grid.action(index) else {
            continue;
        };
        if let Some(&first) = failed_paths.get(&(index / levels)) {
            rejected.push((index, Refusal::SamePath { first }));
            continue;
        }
        checks += 1;
        let surface_z = start_height(map, action.x, action.y);
        // IK once per pose: seeded from the arm's joints as the controller
        // seeds it, then checked from those joints.
        let planned = platform
            .timed_trajectory_from(&action, surface_z, params, start)
            .map_err(Refusal::Path)
            .and_then(|t| match start {
                Some(q) => ScoopExecution::from_planned(platform, &t, q)
                    .map(|_| t)
                    .map_err(|r| Refusal::Route(r.reason)),
                None => Ok(t),
            });
        match planned {
            Ok(trajectory) => {
                return Ok(PlannedScoop {
                    index,
                    action,
                    score: scores[index],
                    surface_z,
                    trajectory,
                    rejected,
                    checks,
                })
            }
            Err(why) => {
                log::debug!("action {index} rejected: {why}");
                failed_paths.insert(index / levels, index);
                rejected.push((index, why))
            }
        }
    }
    Err(PlanError::NothingFeasible {
        tried: rejected.len(),
        first: rejected
            .first()
            .map(|(i, why)| format!("action {i}: {why}"))
            .unwrap_or_else(|| "no action on the grid".into()),
    })
}

/// The paper's tray (0.9 x 0.6 m at 4 mm), flat at `z`.
#[cfg(test)]
pub(crate) fn flat_tray_map(z: f32) -> TrayHeightmap {
    TrayHeightmap {
        origin: [0.0, 0.0],
        nx: 225,
        ny: 150,
        cell: 0.004,
        height: vec![z; 225 * 150],
        rgb: vec![[0; 3]; 225 * 150],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::ScoopConfig;

    fn grid() -> ActionGrid {
        let c = ScoopConfig::paper_defaults();
        ActionGrid::new(&c.action_grid, &c.stiffness).unwrap()
    }

    const SHAPE: ScoopShape = ScoopShape {
        width: 0.08,
        height: 0.035,
    };

    #[test]
    fn ucb_adds_gamma_std_greedy_ignores_it_and_ranks_break_ties_by_index() {
        let g = grid();
        let n = g.len();
        let mean: Vec<f32> = (0..n).map(|i| (i % 7) as f32).collect();
        let std: Vec<f32> = (0..n).map(|i| (i % 3) as f32).collect();
        let params = ScoopConfig::paper_defaults().trajectory;
        let mut rng = episode_rng(0, "e");
        let inputs = ScoreInputs::Model {
            mean: &mean,
            std: &std,
            threshold_cm3: 4.0,
        };
        let ucb = scores(Policy::Ucb, 2.0, &inputs, &g, &params, &SHAPE, &mut rng).unwrap();
        let greedy = scores(Policy::Greedy, 2.0, &inputs, &g, &params, &SHAPE, &mut rng).unwrap();
        assert_eq!((ucb[5], greedy[5]), (5.0 + 2.0 * 2.0, 5.0));
        // Reach: (mean - B) / std.
        let reach = scores(Policy::Reach, 2.0, &inputs, &g, &params, &SHAPE, &mut rng).unwrap();
        assert_eq!((reach[5], reach[7]), ((5.0 - 4.0) / 2.0, (0.0 - 4.0) / 1.0));
        assert_eq!(ranked(&[1.0, 3.0, 3.0, f64::NAN, 2.0]), vec![1, 2, 4, 0, 3]);
        let e = scores(
            Policy::Ucb,
            2.0,
            &ScoreInputs::Model {
                mean: &mean[1..],
                std: &std,
                threshold_cm3: 4.0,
            },
            &g,
            &params,
            &SHAPE,
            &mut rng,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("11519 means"), "{e}");
        let e = scores(
            Policy::VolMax,
            2.0,
            &ScoreInputs::None,
            &g,
            &params,
            &SHAPE,
            &mut rng,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("volmax"), "{e}");
    }

    #[test]
    fn reach_prefers_doubt_below_the_threshold_and_certainty_above_it() {
        let score = |m: f32, s: f32| model_score(Policy::Reach, 2.0, 100.0, m, s).unwrap();
        // Both below B: the uncertain one is likelier to reach it.
        assert!(score(80.0, 30.0) > score(80.0, 10.0));
        // Both above B: the sure one.
        assert!(score(120.0, 10.0) > score(120.0, 30.0));
        // Closer to B below it beats farther, at the same std.
        assert!(score(90.0, 10.0) > score(70.0, 10.0));
        // A point estimate (std 0) ranks by the mean, finitely.
        assert!(score(101.0, 0.0) > score(99.0, 0.0) && score(99.0, 0.0).is_finite());
        assert_eq!(model_score(Policy::VolMax, 2.0, 100.0, 1.0, 1.0), None);
        assert_eq!(Policy::parse("reach"), Some(Policy::Reach));
        assert!(Policy::Reach.uses_model());
    }

    #[test]
    fn the_random_policy_repeats_per_episode_and_differs_between_episodes() {
        let g = grid();
        let params = ScoopConfig::paper_defaults().trajectory;
        let draw = |id: &str| {
            let mut rng = episode_rng(7, id);
            scores(
                Policy::Random,
                0.0,
                &ScoreInputs::None,
                &g,
                &params,
                &SHAPE,
                &mut rng,
            )
            .unwrap()
        };
        assert_eq!(draw("a"), draw("a"));
        assert_ne!(draw("a"), draw("b"));
    }

    #[test]
    fn vol_max_prefers_the_mound() {
        let g = grid();
        let params = ScoopConfig::paper_defaults().trajectory;
        let (nx, ny, cell) = (225, 150, 0.004);
        let mut height = vec![0.1f32; nx * ny];
        // A 4 cm mound around (0.45, 0.30).
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = ((i as f64 + 0.5) * cell, (j as f64 + 0.5) * cell);
                let r2 = (x - 0.45).powi(2) + (y - 0.30).powi(2);
                height[j * nx + i] += (0.04 * (-r2 / 0.003).exp()) as f32;
            }
        }
        let map = TrayHeightmap {
            origin: [0.0, 0.0],
            nx,
            ny,
            cell,
            height,
            rgb: vec![[0; 3]; nx * ny],
        };
        let mut rng = episode_rng(0, "e");
        let s = scores(
            Policy::VolMax,
            0.0,
            &ScoreInputs::Map(&map),
            &g,
            &params,
            &SHAPE,
            &mut rng,
        )
        .unwrap();
        let best = g.action(ranked(&s)[0]).unwrap();
        assert!(
            ((best.x - 0.45).powi(2) + (best.y - 0.30).powi(2)).sqrt() < 0.1,
            "{best:?}"
        );
    }

    #[test]
    fn a_blade_under_the_floor_counts_as_such_whichever_check_meets_it() {
        use scoop_controller::collision::Clearance;
        use scoop_controller::control::SafetyViolation;
        use scoop_core::Phase;
        let workspace = |z| {
            Refusal::Path(Infeasible::Unsafe {
                waypoint: 2,
                phase: Phase::Drag,
                what: SafetyViolation::Workspace { x: 0.4, y: 0.3, z },
            })
        };
        let clearance = Refusal::Path(Infeasible::TrayCollision {
            waypoint: 2,
            phase: Phase::Drag,
            what: Clearance::ScoopBelowFloor {
                x: 0.4,
                y: 0.3,
                z: -0.001,
            },
        });
        assert_eq!(workspace(-0.02).cause(), RefusalCause::ScoopBelowFloor);
        assert_eq!(clearance.cause(), RefusalCause::ScoopBelowFloor);
        assert_eq!(workspace(1.2).cause(), RefusalCause::OutsideWorkspace);
        let counts = RefusalCounts::of(&[workspace(-0.02), clearance, workspace(1.2)]);
        assert_eq!(
            counts.to_string(),
            "2 scoop_below_floor, 1 outside_workspace"
        );
        assert_eq!(
            serde_json::to_value(counts).unwrap()["scoop_below_floor"],
            serde_json::json!(2)
        );
    }

    #[test]
    fn planning_skips_what_the_arm_cannot_do() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let platform =
            Platform::load(&root.join("config/platforms/uiuc_ur5e.yaml"), &root).unwrap();
        let g = grid();
        let params = ScoopConfig::paper_defaults().trajectory;
        let map = flat_tray_map(0.1);
        let mut s: Vec<f64> = (0..g.len()).map(|i| -(i as f64)).collect();
        let plan = |scores: &[f64]| {
            let start = Some(platform.config.home.as_slice());
            plan_best(
                &platform,
                &g,
                scores,
                &Default::default(),
                &map,
                &params,
                200,
                start,
            )
            .unwrap()
        };
        let unranked = plan(&s);
        assert!((unranked.surface_z - 0.1).abs() < 1e-6);
        // Scores fall with the index: what was passed over is exactly 0..index.
        assert_eq!(unranked.index, unranked.rejected.len());
        let unranked_same_path = RefusalCounts::of(unranked.rejected.iter().map(|(_, r)| r))
            .get(RefusalCause::SamePath) as usize;
        // Ranked first, the actions of three patches the arm cannot scoop:
        // each of their paths is planned once, whatever its stiffness.
        let per_patch = g.actions_per_patch();
        let unreachable: Vec<usize> = (0..g.patch_count())
            .filter(|p| {
                (p * per_patch..(p + 1) * per_patch).all(|i| {
                    let a = g.action(i).unwrap();
                    platform.timed_trajectory(&a, 0.1, &params).is_err()
                })
            })
            .take(3)
            .collect();
        assert_eq!(unreachable.len(), 3, "the tray has unreachable patches");
        let mut ranked_first = s.clone();
        for (k, p) in unreachable.iter().enumerate() {
            for i in p * per_patch..(p + 1) * per_patch {
                ranked_first[i] = 1e6 - (k * per_patch + i % per_patch) as f64;
            }
        }
        let planned = plan(&ranked_first);
        let levels = g.stiffness.len();
        let paths = 3 * per_patch / levels;
        // Then what the unranked grid passed over before its first plan.
        assert_eq!(planned.index, unranked.index);
        assert_eq!(
            planned.rejected.len(),
            3 * per_patch + unranked.rejected.len()
        );
        assert_eq!(planned.checks, paths + unranked.checks);
        for (i, why) in &planned.rejected {
            if i % levels != 0 {
                assert_eq!(
                    why,
                    &Refusal::SamePath {
                        first: i - i % levels
                    },
                    "{i}"
                );
            } else {
                assert_ne!(why.cause(), RefusalCause::SamePath, "{i}: {why}");
            }
        }
        let counts = RefusalCounts::of(planned.rejected.iter().map(|(_, r)| r));
        assert_eq!(counts.total() as usize, planned.rejected.len());
        let same_path = 3 * per_patch - paths + unranked_same_path;
        assert_eq!(counts.get(RefusalCause::SamePath) as usize, same_path);
        assert!(
            counts
                .to_string()
                .contains(&format!("{same_path} same_path")),
            "{counts}"
        );
        assert_eq!(RefusalCounts::default().to_string(), "none");
        // A surface far above the tray is out of the arm's reach everywhere.
        let high = TrayHeightmap {
            height: vec![2.0; 225 * 150],
            ..map
        };
        s[0] = 1.0;
        let e = plan_best(
            &platform,
            &g,
            &s,
            &Default::default(),
            &high,
            &params,
            5,
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("none of the 5 best-scoring actions") && e.contains("action 0"),
            "{e}"
        );
    }
}
