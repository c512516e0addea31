//! config/loop.yaml: what the loop's nodes (perception, model, planner,
//! volume) may be tuned by, one section each.

use std::path::Path;

use scoop_core::config::{check_range, load_yaml_file, ConfigError, Validate};
use scoop_perception::volmax::ScoopShape;
use scoop_perception::volume::VolumeLimits;
use serde::Deserialize;

use crate::scoring::Policy;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// ucb | greedy | volmax | random, when a goal names none.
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
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionNodeConfig {
    /// Share of depth pixels that may be missing before a frame is skipped.
    pub max_invalid_depth: f64,
    /// s between colour and depth stamps that still pair.
    pub pair_tolerance_s: f64,
    /// s a capture waits for a fresh frame.
    pub capture_timeout_s: f64,
    /// s after the request a frame must be stamped (the arm out of view).
    pub settle_s: f64,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelNodeConfig {
    /// Observations whose patches are kept (a result names one of them).
    pub keep_observations: usize,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeNodeConfig {
    pub limits: VolumeLimits,
    /// s a measurement waits for a scoop image taken after the request.
    pub image_timeout_s: f64,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    pub perception: PerceptionNodeConfig,
    pub model: ModelNodeConfig,
    pub planner: PlannerConfig,
    pub volume: VolumeNodeConfig,
}

impl Validate for LoopConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        let p = &self.planner;
        check_range(s, "planner.ucb_gamma", p.ucb_gamma, 0.0, 100.0)?;
        if p.max_attempts == 0 || p.max_attempts > 1000 {
            return Err(ConfigError::invalid(
                s,
                "planner.max_attempts",
                p.max_attempts,
                "must be within [1, 1000]",
            ));
        }
        if p.max_plan_checks == 0 {
            return Err(ConfigError::invalid(
                s,
                "planner.max_plan_checks",
                p.max_plan_checks,
                "must be at least 1",
            ));
        }
        check_range(
            s,
            "planner.scoop_shape.width",
            p.scoop_shape.width,
            0.01,
            0.5,
        )?;
        check_range(
            s,
            "planner.scoop_shape.height",
            p.scoop_shape.height,
            0.005,
            0.3,
        )?;
        check_range(
            s,
            "planner.prediction_timeout_s",
            p.prediction_timeout_s,
            0.1,
            600.0,
        )?;
        let c = &self.perception;
        check_range(
            s,
            "perception.max_invalid_depth",
            c.max_invalid_depth,
            0.0,
            1.0,
        )?;
        check_range(
            s,
            "perception.pair_tolerance_s",
            c.pair_tolerance_s,
            0.0,
            1.0,
        )?;
        check_range(
            s,
            "perception.capture_timeout_s",
            c.capture_timeout_s,
            0.1,
            600.0,
        )?;
        check_range(s, "perception.settle_s", c.settle_s, 0.0, 60.0)?;
        if self.model.keep_observations == 0 {
            return Err(ConfigError::invalid(
                s,
                "model.keep_observations",
                0,
                "must be at least 1",
            ));
        }
        let v = &self.volume;
        check_range(
            s,
            "volume.limits.min_valid_fraction",
            v.limits.min_valid_fraction,
            0.0,
            1.0,
        )?;
        check_range(
            s,
            "volume.limits.negative_floor_cm3",
            v.limits.negative_floor_cm3,
            0.0,
            1000.0,
        )?;
        check_range(s, "volume.image_timeout_s", v.image_timeout_s, 0.1, 600.0)?;
        Ok(())
    }
}

impl LoopConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        load_yaml_file(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo_file() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/loop.yaml")
    }

    #[test]
    fn the_repository_config_loads_and_bad_values_are_named() {
        let c = LoopConfig::load(&repo_file()).unwrap();
        assert_eq!((c.planner.policy, c.planner.ucb_gamma), (Policy::Ucb, 2.0));
        let text = std::fs::read_to_string(repo_file()).unwrap();
        let dir = std::env::temp_dir().join(format!("scoop_loop_cfg_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("loop.yaml");
        std::fs::write(&path, text.replace("ucb_gamma: 2.0", "ucb_gamma: -1.0")).unwrap();
        let e = LoopConfig::load(&path).unwrap_err().to_string();
        assert!(e.contains("planner.ucb_gamma") && e.contains("-1"), "{e}");
        std::fs::write(&path, text.replace("policy: ucb", "policy: best")).unwrap();
        let e = LoopConfig::load(&path).unwrap_err().to_string();
        assert!(e.contains("planner.policy") && e.contains("best"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
