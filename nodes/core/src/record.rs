//! What one scoop produced.

use serde::{Deserialize, Serialize};

use crate::action::Action;

/// Outcome of a scoop; codes equal scoop_msgs' STATUS_* constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoopStatus {
    Succeeded,
    Jammed,
    Unreachable,
    Timeout,
    Aborted,
    MeasurementFailed,
}

impl ScoopStatus {
    pub const ALL: [ScoopStatus; 6] = [
        Self::Succeeded,
        Self::Jammed,
        Self::Unreachable,
        Self::Timeout,
        Self::Aborted,
        Self::MeasurementFailed,
    ];

    pub fn code(self) -> u8 {
        self as u8
    }

    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }

    /// Whether a scoop that ended so is an observation of the terrain a
    /// model conditions on: a measured scoop, or a jam (the blade stopped
    /// in the soil and lifted nothing: 0 cm^3). Unreachable, timed-out,
    /// aborted and unmeasured scoops say nothing about the terrain.
    pub fn is_observation(self) -> bool {
        matches!(self, Self::Succeeded | Self::Jammed)
    }
}

/// One executed scoop: the action, its measured volume and how it ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoopRecord {
    /// Terrain or episode the scoop belongs to.
    pub episode_id: String,
    /// 1-based attempt number within the episode.
    pub attempt: u32,
    /// The observation the action was chosen on (0 where none).
    pub observation_id: u64,
    pub action: Action,
    /// What the model predicted for the action when it was chosen (cm^3;
    /// NaN where the policy used no model).
    pub predicted_mean_cm3: f64,
    pub predicted_std_cm3: f64,
    /// cm^3.
    pub volume_cm3: f64,
    pub status: ScoopStatus,
    pub reason: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_codes_round_trip() {
        for s in ScoopStatus::ALL {
            assert_eq!(ScoopStatus::from_code(s.code()), Some(s));
        }
        assert_eq!(ScoopStatus::from_code(6), None);
        assert_eq!(ScoopStatus::MeasurementFailed.code(), 5);
    }
}
