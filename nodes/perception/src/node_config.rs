//! The perception and volume nodes' sections of config/loop.yaml.

use scoop_core::config::{check_range, ConfigError, Validate};
use serde::Deserialize;

use crate::volume::VolumeLimits;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionNodeConfig {
    /// Share of depth pixels that may be missing before a frame is skipped.
    pub max_invalid_depth: f64,
    /// s a capture waits for a fresh frame.
    pub capture_timeout_s: f64,
    /// s after the request a frame must be stamped (the arm out of view).
    pub settle_s: f64,
    /// When ground counts as moved, so the patches over it are cropped again.
    pub recrop: crate::observation::ChangeThresholds,
}

impl Validate for PerceptionNodeConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_range(s, "max_invalid_depth", self.max_invalid_depth, 0.0, 1.0)?;
        check_range(s, "capture_timeout_s", self.capture_timeout_s, 0.1, 600.0)?;
        check_range(s, "settle_s", self.settle_s, 0.0, 60.0)?;
        check_range(s, "recrop.height_m", self.recrop.height_m, 0.0, 0.1)?;
        check_range(s, "recrop.colour", self.recrop.colour, 0.0, 255.0)?;
        if self.recrop.window % 2 == 0 || self.recrop.window > 51 {
            return Err(ConfigError::invalid(
                s,
                "recrop.window",
                self.recrop.window,
                "must be odd and at most 51 cells",
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeNodeConfig {
    pub limits: VolumeLimits,
    /// s a measurement waits for a scoop image taken after the request.
    pub image_timeout_s: f64,
}

impl Validate for VolumeNodeConfig {
    fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_range(
            s,
            "limits.min_valid_fraction",
            self.limits.min_valid_fraction,
            0.0,
            1.0,
        )?;
        check_range(
            s,
            "limits.negative_floor_cm3",
            self.limits.negative_floor_cm3,
            0.0,
            1000.0,
        )?;
        check_range(s, "image_timeout_s", self.image_timeout_s, 0.1, 600.0)
    }
}
