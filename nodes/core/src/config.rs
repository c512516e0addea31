//! Loading configuration from YAML with errors that say where and what.
//!
//! Every error names the source (a file path, or a section of a ROS 2
//! parameter file), the dotted field path and, for validation failures, the
//! offending value. Deserialization goes through `serde_path_to_error` so a
//! type error deep inside a nested struct still reports its full path.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::Deserialize;

use crate::action::StiffnessConfig;
use crate::grid::ActionGridConfig;
use crate::trajectory::ScoopTrajectoryParams;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{source_name}: cannot read: {error}")]
    Io {
        source_name: String,
        error: std::io::Error,
    },
    #[error("{source_name}: not valid YAML: {error}")]
    Syntax {
        source_name: String,
        error: serde_yaml_ng::Error,
    },
    #[error("{source_name}: field `{field}`: {message}")]
    Field {
        source_name: String,
        field: String,
        message: String,
    },
    #[error("{source_name}: field `{field}` = {value}: {reason}")]
    Invalid {
        source_name: String,
        field: String,
        value: String,
        reason: String,
    },
}

impl ConfigError {
    /// A validation failure of one field's value.
    pub fn invalid(
        source_name: &str,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            source_name: source_name.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// The same error, reported against a field nested under `prefix`.
    pub fn within(self, prefix: &str) -> Self {
        let join = |f: String| {
            if f.is_empty() || f == "." {
                prefix.to_string()
            } else {
                format!("{prefix}.{f}")
            }
        };
        match self {
            Self::Field {
                source_name,
                field,
                message,
            } => Self::Field {
                source_name,
                field: join(field),
                message,
            },
            Self::Invalid {
                source_name,
                field,
                value,
                reason,
            } => Self::Invalid {
                source_name,
                field: join(field),
                value,
                reason,
            },
            other => other,
        }
    }
}

/// Types that check their values after deserialization.
pub trait Validate {
    fn validate(&self, source_name: &str) -> Result<(), ConfigError>;
}

/// Deserializes `T` from an already parsed YAML value, then validates it.
pub fn from_value<T: DeserializeOwned + Validate>(
    value: serde_yaml_ng::Value,
    source_name: &str,
) -> Result<T, ConfigError> {
    let parsed: T = serde_path_to_error::deserialize(value).map_err(|e| ConfigError::Field {
        source_name: source_name.to_string(),
        field: e.path().to_string(),
        message: e.inner().to_string(),
    })?;
    parsed.validate(source_name)?;
    Ok(parsed)
}

/// Reads a YAML file into a value, with the file named in any error.
pub fn read_yaml_value(path: &Path) -> Result<serde_yaml_ng::Value, ConfigError> {
    let source_name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
        source_name: source_name.clone(),
        error,
    })?;
    serde_yaml_ng::from_str(&text).map_err(|error| ConfigError::Syntax { source_name, error })
}

/// Loads and validates a plain YAML file.
pub fn load_yaml_file<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigError> {
    from_value(read_yaml_value(path)?, &path.display().to_string())
}

/// Loads and validates the section `key` of a YAML file (one node's part
/// of a file several nodes share); errors name `key.field`.
pub fn load_yaml_section<T: DeserializeOwned + Validate>(
    path: &Path,
    key: &str,
) -> Result<T, ConfigError> {
    let source_name = path.display().to_string();
    let value = read_yaml_value(path)?;
    let section = value.get(key).cloned().ok_or_else(|| ConfigError::Field {
        source_name: source_name.clone(),
        field: key.to_string(),
        message: "missing section".into(),
    })?;
    from_value(section, &source_name).map_err(|e| e.within(key))
}

/// The scooping parameters every component shares: the action grid, the
/// fixed trajectory shape and the stiffness levels (config/scoop.yaml).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoopConfig {
    pub action_grid: ActionGridConfig,
    pub trajectory: ScoopTrajectoryParams,
    pub stiffness: StiffnessConfig,
}

impl Validate for ScoopConfig {
    fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        self.action_grid
            .validate(source_name)
            .map_err(|e| e.within("action_grid"))?;
        self.trajectory
            .validate(source_name)
            .map_err(|e| e.within("trajectory"))?;
        self.stiffness
            .validate(source_name)
            .map_err(|e| e.within("stiffness"))?;
        if self.action_grid.stiffness_levels.len() != self.stiffness.levels.len()
            || self
                .action_grid
                .stiffness_levels
                .iter()
                .any(|name| !self.stiffness.levels.iter().any(|l| &l.name == name))
        {
            return Err(ConfigError::invalid(
                source_name,
                "action_grid.stiffness_levels",
                format!("{:?}", self.action_grid.stiffness_levels),
                format!(
                    "must name each level of stiffness.levels exactly once ({:?})",
                    self.stiffness
                        .levels
                        .iter()
                        .map(|l| l.name.name())
                        .collect::<Vec<_>>()
                ),
            ));
        }
        Ok(())
    }
}

impl ScoopConfig {
    /// The paper's values (also what config/scoop.yaml ships).
    pub fn paper_defaults() -> Self {
        Self {
            action_grid: ActionGridConfig::paper_defaults(),
            trajectory: ScoopTrajectoryParams::paper_defaults(),
            stiffness: StiffnessConfig::paper_defaults(),
        }
    }
}

/// Checks that a float is finite and inside `[lo, hi]`.
pub fn check_range(
    source_name: &str,
    field: &str,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<(), ConfigError> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(ConfigError::invalid(
            source_name,
            field,
            value,
            format!("must be within [{lo}, {hi}]"),
        ));
    }
    Ok(())
}
