//! The planner's section of config/loop.yaml.

use scoop_core::config::{check_range, ConfigError, Validate};
use scoop_perception::volmax::ScoopShape;
use serde::{Deserialize, Serialize};

use crate::scoring::Policy;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// ucb | greedy | reach | volmax | random, when a goal names none.
    pub policy: Policy,
    /// UCB's exploration weight (the paper's gamma = 2).
    pub ucb_gamma: f64,
    /// The budget when a goal gives 0.
    pub max_attempts: u32,
    /// Candidates tried in score order before an attempt gives up.
    pub max_plan_checks: usize,
    /// Seed of the random policy's draws (per episode, with its id).
    pub random_seed: u64,
    /// The scoop Vol-Max sweeps.
    pub scoop_shape: ScoopShape,
    /// s to wait for predictions of an observation before capturing anew.
    pub prediction_timeout_s: f64,
    /// Observations an attempt captures before it gives up on predictions.
    pub prediction_captures: u32,
    /// What the loop makes of a scoop the arm's protective stop ended.
    pub stopped_ground: StoppedGround,
}

/// A jam is the arm's protective stop: the blade met something the
/// force limit would not let it push through (a rock, a buried layer), and
/// what stopped it stays where it was, since a stopped blade lifts
/// nothing. With `avoid`, the rest of the episode passes over scoops that
/// sweep the same ground (`scoop_core::toolpath::sweep_the_same_ground`)
/// at least as deep, less `depth_tolerance_m`: they would meet it again.
/// Shallower scoops there, and every scoop elsewhere, stay candidates; if
/// nothing else can be planned, the ground is tried again.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoppedGround {
    pub avoid: bool,
    pub depth_tolerance_m: f64,
}

impl StoppedGround {
    /// Whether `candidate` would meet again what stopped `jammed`.
    pub fn meets_again(
        &self,
        jammed: &scoop_core::Action,
        candidate: &scoop_core::Action,
        drag_length_m: f64,
    ) -> bool {
        candidate.depth >= jammed.depth - self.depth_tolerance_m
            && scoop_core::toolpath::sweep_the_same_ground(jammed, candidate, drag_length_m)
    }
}

impl Validate for PlannerConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        let p = self;
        check_range(s, "ucb_gamma", p.ucb_gamma, 0.0, 100.0)?;
        if p.max_attempts == 0 || p.max_attempts > 1000 {
            return Err(ConfigError::invalid(
                s,
                "max_attempts",
                p.max_attempts,
                "must be within [1, 1000]",
            ));
        }
        if p.max_plan_checks == 0 {
            return Err(ConfigError::invalid(
                s,
                "max_plan_checks",
                p.max_plan_checks,
                "must be at least 1",
            ));
        }
        check_range(s, "scoop_shape.width", p.scoop_shape.width, 0.01, 0.5)?;
        check_range(s, "scoop_shape.height", p.scoop_shape.height, 0.005, 0.3)?;
        check_range(
            s,
            "prediction_timeout_s",
            p.prediction_timeout_s,
            0.1,
            600.0,
        )?;
        if p.prediction_captures == 0 || p.prediction_captures > 100 {
            return Err(ConfigError::invalid(
                s,
                "prediction_captures",
                p.prediction_captures,
                "must be within [1, 100]",
            ));
        }
        check_range(
            s,
            "stopped_ground.depth_tolerance_m",
            p.stopped_ground.depth_tolerance_m,
            0.0,
            0.1,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_core::config::load_yaml_section;
    use std::path::Path;

    fn repo_file() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/loop.yaml")
    }

    #[test]
    fn the_repository_config_loads_and_bad_values_are_named() {
        let c: PlannerConfig = load_yaml_section(&repo_file(), "planner").unwrap();
        assert_eq!((c.policy, c.ucb_gamma), (Policy::Ucb, 2.0));
        let text = std::fs::read_to_string(repo_file()).unwrap();
        let dir = std::env::temp_dir().join(format!("scoop_loop_cfg_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("loop.yaml");
        std::fs::write(&path, text.replace("ucb_gamma: 2.0", "ucb_gamma: -1.0")).unwrap();
        let e = load_yaml_section::<PlannerConfig>(&path, "planner")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ucb_gamma") && e.contains("-1"), "{e}");
        std::fs::write(&path, text.replace("policy: ucb", "policy: best")).unwrap();
        let e = load_yaml_section::<PlannerConfig>(&path, "planner")
            .unwrap_err()
            .to_string();
        assert!(e.contains("policy") && e.contains("best"), "{e}");
        std::fs::write(
            &path,
            text.replace("depth_tolerance_m: 0.005", "depth_tolerance_m: -0.01"),
        )
        .unwrap();
        let e = load_yaml_section::<PlannerConfig>(&path, "planner")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stopped_ground.depth_tolerance_m") && e.contains("-0.01"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
