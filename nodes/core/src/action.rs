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

    /// The paper's gains for this level (config/scoop.yaml ships the same).
    pub fn paper_gains(self) -> ImpedanceGains {
        match self {
            Self::Soft => ImpedanceGains::PAPER_SOFT,
            Self::Hard => ImpedanceGains::PAPER_HARD,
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

/// The stiffness levels, in the order of the file. On file they map level
/// names to gains (`levels: {soft: {linear: 250.0, torsional: 6.0}, ...}`),
/// not a list of mappings: rcl (and so rclpy's `--params-file`) accepts
/// only scalars and lists of scalars as parameter values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StiffnessConfig {
    #[serde(with = "levels_by_name")]
    pub levels: Vec<StiffnessLevel>,
}

mod levels_by_name {
    use super::{ImpedanceGains, Stiffness, StiffnessLevel};
    use serde::de::{MapAccess, Visitor};
    use serde::ser::SerializeMap;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(levels: &[StiffnessLevel], s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(levels.len()))?;
        for level in levels {
            map.serialize_entry(&level.name, &level.gains)?;
        }
        map.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<StiffnessLevel>, D::Error> {
        struct InOrder;
        impl<'de> Visitor<'de> for InOrder {
            type Value = Vec<StiffnessLevel>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a mapping from stiffness level (soft, hard) to {linear, torsional}")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut levels = Vec::new();
                while let Some(name) = map.next_key::<Stiffness>()? {
                    let gains = map.next_value::<ImpedanceGains>()?;
                    levels.push(StiffnessLevel { name, gains });
                }
                Ok(levels)
            }
        }
        d.deserialize_map(InOrder)
    }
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
                "{}",
                "needs at least one level",
            ));
        }
        for (i, level) in self.levels.iter().enumerate() {
            let name = level.name.name();
            if self.levels[..i].iter().any(|l| l.name == level.name) {
                return Err(ConfigError::invalid(
                    source_name,
                    &format!("levels.{name}"),
                    name,
                    "listed twice",
                ));
            }
            check_range(
                source_name,
                &format!("levels.{name}.linear"),
                level.gains.linear,
                1.0,
                1e5,
            )?;
            check_range(
                source_name,
                &format!("levels.{name}.torsional"),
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

impl Action {
    /// An action off the grid at the paper's gains for `stiffness`.
    pub fn with_paper_gains(x: f64, y: f64, yaw: f64, depth: f64, stiffness: Stiffness) -> Self {
        Self {
            x,
            y,
            yaw,
            depth,
            stiffness,
            gains: stiffness.paper_gains(),
            grid_index: None,
        }
    }
}
