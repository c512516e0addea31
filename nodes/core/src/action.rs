//! A scoop action and the impedance it is executed with.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, ConfigError, Validate};

/// Cartesian impedance of the controller during a scoop.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceGains {
    /// N/m, translational stiffness.
    pub linear: f64,
    /// N m/rad, torsional stiffness about the scoop's pitch axis.
    pub torsional: f64,
}

impl ImpedanceGains {
    /// The paper's soft setting: 250 N/m, 6 N m/rad.
    pub const PAPER_SOFT: Self = Self {
        linear: 250.0,
        torsional: 6.0,
    };
    /// The paper's hard setting: 750 N/m, 20 N m/rad.
    pub const PAPER_HARD: Self = Self {
        linear: 750.0,
        torsional: 20.0,
    };
}

/// The stiffness options of the action space (paper: soft and hard).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stiffness {
    Soft,
    Hard,
}

impl Stiffness {
    pub fn name(self) -> &'static str {
        match self {
            Self::Soft => "soft",
            Self::Hard => "hard",
        }
    }

    /// The wire code of scoop_msgs/ScoopAction.stiffness.
    pub fn code(self) -> u8 {
        match self {
            Self::Soft => 0,
            Self::Hard => 1,
        }
    }

    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Soft),
            1 => Some(Self::Hard),
            _ => None,
        }
    }
}

/// One stiffness level with its gains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessLevel {
    pub name: Stiffness,
    pub gains: ImpedanceGains,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessConfig {
    pub levels: Vec<StiffnessLevel>,
}

impl StiffnessConfig {
    /// Paper: soft 250 N/m, 6 N m/rad; hard 750 N/m, 20 N m/rad.
    pub fn paper_defaults() -> Self {
        Self {
            levels: vec![
                StiffnessLevel {
                    name: Stiffness::Soft,
                    gains: ImpedanceGains::PAPER_SOFT,
                },
                StiffnessLevel {
                    name: Stiffness::Hard,
                    gains: ImpedanceGains::PAPER_HARD,
                },
            ],
        }
    }

    pub fn gains(&self, stiffness: Stiffness) -> Option<ImpedanceGains> {
        self.levels
            .iter()
            .find(|l| l.name == stiffness)
            .map(|l| l.gains)
    }
}

impl Validate for StiffnessConfig {
    fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        if self.levels.is_empty() {
            return Err(ConfigError::invalid(
                source_name,
                "levels",
                "[]",
                "needs at least one level",
            ));
        }
        for (i, level) in self.levels.iter().enumerate() {
            if self.levels[..i].iter().any(|l| l.name == level.name) {
                return Err(ConfigError::invalid(
                    source_name,
                    &format!("levels[{i}].name"),
                    level.name.name(),
                    "listed twice",
                ));
            }
            check_range(
                source_name,
                &format!("levels[{i}].gains.linear"),
                level.gains.linear,
                1.0,
                1e5,
            )?;
            check_range(
                source_name,
                &format!("levels[{i}].gains.torsional"),
                level.gains.torsional,
                0.01,
                1e4,
            )?;
        }
        Ok(())
    }
}

/// One scoop: start point and drag direction in the tray frame, depth below
/// the surface, and the impedance to execute it with.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// m, tray frame.
    pub x: f64,
    /// m, tray frame.
    pub y: f64,
    /// rad, drag direction about the tray z axis.
    pub yaw: f64,
    /// m, penetration depth below the surface at (x, y).
    pub depth: f64,
    pub stiffness: Stiffness,
    pub gains: ImpedanceGains,
    /// Position in the action grid, if the action is on it.
    pub grid_index: Option<usize>,
}
