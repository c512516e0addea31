//! The fixed shape of the paper's scoop trajectory.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError, Validate};

/// Parameters the paper fixes because they barely change the outcome:
/// the scoop penetrates at `attack_angle_deg`, drags `drag_length`, closes to
/// `close_angle_deg` and lifts `lift_height`. Angles are the scoop's pitch
/// measured as in the paper's Fig. 3A.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoopTrajectoryParams {
    pub attack_angle_deg: f64,
    /// m.
    pub drag_length: f64,
    pub close_angle_deg: f64,
    /// m.
    pub lift_height: f64,
}

impl ScoopTrajectoryParams {
    pub fn paper_defaults() -> Self {
        Self {
            attack_angle_deg: 135.0,
            drag_length: 0.06,
            close_angle_deg: 190.0,
            lift_height: 0.02,
        }
    }
}

impl Validate for ScoopTrajectoryParams {
    fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        check_range(
            source_name,
            "attack_angle_deg",
            self.attack_angle_deg,
            90.0,
            180.0,
        )?;
        check_range(source_name, "drag_length", self.drag_length, 0.0, 0.5)?;
        check_range(
            source_name,
            "close_angle_deg",
            self.close_angle_deg,
            self.attack_angle_deg,
            270.0,
        )?;
        check_range(source_name, "lift_height", self.lift_height, 0.0, 0.5)?;
        Ok(())
    }
}
