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
}

/// One executed scoop: the action, its measured volume and how it ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScoopRecord {
    /// Terrain or episode the scoop belongs to.
    pub episode_id: String,
    /// 1-based attempt number within the episode.
    pub attempt: u32,
    pub action: Action,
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
