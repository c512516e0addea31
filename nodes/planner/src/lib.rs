//! The adaptive-scooping episode (paper, "Adaptive Scooping"): score every
//! action of the grid from the model's predictions (UCB, greedy) or from
//! the height map (Vol-Max) or not at all (random), plan the best-scoring
//! feasible one ("the next action that has the highest score ... until
//! planning succeeds"), execute, measure, condition, until a scoop reaches
//! B or the budget runs out. `episode::run_episode` drives it over a
//! `ScoopLoop`, which the planner node implements over DDS and the
//! in-process rollouts over the simulator: one driver for both.

pub mod config;
pub mod episode;
pub mod score_map;
pub mod scoring;

pub use config::{PlannerConfig, StoppedGround};
pub use episode::{run_episode, EpisodeGoal, EpisodeOutcome, LoopError, Observed, ScoopLoop};
pub use scoring::{
    plan_best, scores, PlanError, PlannedScoop, Policy, Refusal, RefusalCause, RefusalCounts,
};
