//! ROS 2 parameter files (`<node>: ros__parameters: {...}`), read the way
//! rcl reads them, so one file serves our nodes and rclpy tools alike.
//! Plain YAML, no DDS: offline tools (dataset generation) read the same
//! files through the same rules as the nodes.
//!
//! Node keys may be fully qualified (`/scoop/planner`), relative (`planner`,
//! taken as `/planner`), nested by namespace (`scoop: planner:
//! ros__parameters:`), or wildcards (`/**` any namespaces, `*` one token).
//! Every matching entry applies in file order; later values override
//! earlier ones, nested mappings merge.

use std::path::{Path, PathBuf};

use crate::config::{from_value, read_yaml_value, ConfigError, Validate};
use serde::de::DeserializeOwned;
use serde_yaml_ng::{Mapping, Value};

const PARAMS_KEY: &str = "ros__parameters";

#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{file}: {reason}")]
    Structure { file: String, reason: String },
    #[error("{file}: no parameter `{key}` for node {node}")]
    Missing {
        file: String,
        node: String,
        key: String,
    },
}

/// A parsed parameter file: (node pattern, parameters) in file order.
#[derive(Clone, Debug)]
pub struct ParamFile {
    path: PathBuf,
    entries: Vec<(String, Mapping)>,
}

impl ParamFile {
    pub fn load(path: &Path) -> Result<Self, ParamError> {
        let root = read_yaml_value(path)?;
        Self::from_value(path, root)
    }

    pub fn from_value(path: &Path, root: Value) -> Result<Self, ParamError> {
        let file = path.display().to_string();
        let Value::Mapping(root) = root else {
            return Err(ParamError::Structure {
                file,
                reason: "top level must map node names to `ros__parameters`".into(),
            });
        };
        let mut entries = Vec::new();
        collect_entries(&file, "", &root, &mut entries)?;
        if entries.is_empty() {
            return Err(ParamError::Structure {
                file,
                reason: "no `ros__parameters` section found".into(),
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// All parameters that apply to the node with fully qualified name
    /// `node` (e.g. `/scoop/planner`), merged.
    pub fn parameters_for(&self, node: &str) -> Mapping {
        let mut merged = Mapping::new();
        for (pattern, params) in &self.entries {
            if node_matches(pattern, node) {
                merge_into(&mut merged, params);
            }
        }
        merged
    }

    /// The raw value at `key` (dots separate nested mappings) for `node`.
    pub fn value(&self, node: &str, key: &str) -> Result<Value, ParamError> {
        let mut current = Value::Mapping(self.parameters_for(node));
        for part in key.split('.') {
            current = match current {
                Value::Mapping(mut m) => m.remove(part),
                _ => None,
            }
            .ok_or_else(|| ParamError::Missing {
                file: self.path.display().to_string(),
                node: node.to_string(),
                key: key.to_string(),
            })?;
        }
        Ok(current)
    }

    /// The typed, validated value at `key` for `node`; errors name the file,
    /// the full field path and the bad value.
    pub fn get<T: DeserializeOwned + Validate>(
        &self,
        node: &str,
        key: &str,
    ) -> Result<T, ParamError> {
        let value = self.value(node, key)?;
        from_value(value, &self.path.display().to_string())
            .map_err(|e| ParamError::Config(e.within(key)))
    }

    /// A plain typed value (number, string, list) without extra validation.
    pub fn get_plain<T: DeserializeOwned>(&self, node: &str, key: &str) -> Result<T, ParamError> {
        let value = self.value(node, key)?;
        deserialize_plain(value).map_err(|message| {
            ParamError::Config(ConfigError::Field {
                source_name: self.path.display().to_string(),
                field: key.to_string(),
                message,
            })
        })
    }
}

fn deserialize_plain<T: DeserializeOwned>(value: Value) -> Result<T, String> {
    serde_yaml_ng::from_value(value).map_err(|e| e.to_string())
}

fn collect_entries(
    file: &str,
    prefix: &str,
    map: &Mapping,
    out: &mut Vec<(String, Mapping)>,
) -> Result<(), ParamError> {
    for (key, value) in map {
        let Some(key) = key.as_str() else {
            return Err(ParamError::Structure {
                file: file.to_string(),
                reason: format!("node key {key:?} is not a string"),
            });
        };
        if key == PARAMS_KEY {
            let Value::Mapping(params) = value else {
                return Err(ParamError::Structure {
                    file: file.to_string(),
                    reason: format!("`{prefix}: {PARAMS_KEY}` must be a mapping"),
                });
            };
            let pattern = if prefix.is_empty() {
                "/".to_string()
            } else {
                prefix.to_string()
            };
            out.push((pattern, params.clone()));
            continue;
        }
        let Value::Mapping(child) = value else {
            return Err(ParamError::Structure {
                file: file.to_string(),
                reason: format!(
                    "`{key}` must map to a node or `{PARAMS_KEY}`, found {}",
                    describe(value)
                ),
            });
        };
        let path = format!(
            "{}/{}",
            prefix.trim_end_matches('/'),
            key.trim_start_matches('/').trim_end_matches('/')
        );
        collect_entries(file, &path, child, out)?;
    }
    Ok(())
}

fn describe(value: &Value) -> &'static str {
    match value {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a mapping",
        Value::Tagged(_) => "a tagged value",
    }
}

/// rcl's node-name matching: `**` spans any number of tokens, `*` one.
fn node_matches(pattern: &str, node: &str) -> bool {
    let pattern: Vec<&str> = pattern.split('/').filter(|t| !t.is_empty()).collect();
    let node: Vec<&str> = node.split('/').filter(|t| !t.is_empty()).collect();
    glob(&pattern, &node)
}

fn glob(pattern: &[&str], tokens: &[&str]) -> bool {
    match pattern.split_first() {
        None => tokens.is_empty(),
        Some((&"**", rest)) => (0..=tokens.len()).any(|skip| glob(rest, &tokens[skip..])),
        Some((p, rest)) => match tokens.split_first() {
            Some((t, tail)) if *p == "*" || p == t => glob(rest, tail),
            _ => false,
        },
    }
}

fn merge_into(target: &mut Mapping, source: &Mapping) {
    for (k, v) in source {
        match (target.get_mut(k), v) {
            (Some(Value::Mapping(t)), Value::Mapping(s)) => merge_into(t, s),
            _ => {
                target.insert(k.clone(), v.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ScoopConfig;

    fn file(text: &str) -> ParamFile {
        ParamFile::from_value(
            Path::new("test.yaml"),
            serde_yaml_ng::from_str(text).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn wildcards_and_specific_entries_merge_in_file_order() {
        let f = file(
            "/**:\n  ros__parameters:\n    rate: 10.0\n    grid: {a: 1, b: 2}\n\
             /scoop/planner:\n  ros__parameters:\n    rate: 30.0\n    grid: {b: 3}\n\
             scoop:\n  perception:\n    ros__parameters:\n      rate: 5.0\n",
        );
        assert_eq!(f.get_plain::<f64>("/scoop/planner", "rate").unwrap(), 30.0);
        assert_eq!(f.get_plain::<i64>("/scoop/planner", "grid.a").unwrap(), 1);
        assert_eq!(f.get_plain::<i64>("/scoop/planner", "grid.b").unwrap(), 3);
        assert_eq!(
            f.get_plain::<f64>("/scoop/perception", "rate").unwrap(),
            5.0
        );
        assert_eq!(f.get_plain::<f64>("/other", "rate").unwrap(), 10.0);
    }

    #[test]
    fn glob_rules() {
        assert!(node_matches("/**", "/a/b/c"));
        assert!(node_matches("/**/planner", "/scoop/planner"));
        assert!(node_matches("/**/planner", "/planner"));
        assert!(node_matches("/*/planner", "/scoop/planner"));
        assert!(!node_matches("/*/planner", "/planner"));
        assert!(node_matches("planner", "/planner"));
        assert!(!node_matches("/scoop/planner", "/scoop/model"));
    }

    #[test]
    fn shipped_scoop_config_loads_as_paper_defaults() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/scoop.yaml"
        ));
        let params = ParamFile::load(path).unwrap();
        let config: ScoopConfig = params.get("/scoop/planner", "scoop").unwrap();
        assert_eq!(config, ScoopConfig::paper_defaults());
    }

    #[test]
    fn bad_values_name_file_field_and_value() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/scoop.yaml"
        ))
        .unwrap();
        let bad = text.replace("count: 15", "count: 0");
        assert_ne!(
            bad, text,
            "the shipped file has the 15 x values this test edits"
        );
        // The error of reading `text`, as if from a file `name`.
        let scoop_error = |name: &str, text: &str| {
            ParamFile::from_value(Path::new(name), serde_yaml_ng::from_str(text).unwrap())
                .unwrap()
                .get::<ScoopConfig>("/scoop/planner", "scoop")
                .unwrap_err()
                .to_string()
        };
        let err = scoop_error("bad_scoop.yaml", &bad);
        assert!(
            err.contains("bad_scoop.yaml")
                && err.contains("scoop.action_grid.x.count")
                && err.contains("= 0"),
            "{err}"
        );

        let typo = text.replace("drag_length", "drag_lenght");
        let err = scoop_error("typo.yaml", &typo);
        assert!(
            err.contains("typo.yaml") && err.contains("drag_lenght"),
            "{err}"
        );

        let wrong_type = text.replace("lift_height: 0.02", "lift_height: two centimetres");
        let err = scoop_error("t.yaml", &wrong_type);
        assert!(
            err.contains("scoop.trajectory.lift_height") && err.contains("two centimetres"),
            "{err}"
        );
    }

    #[test]
    fn structure_errors_are_reported() {
        let err = ParamFile::from_value(
            Path::new("x.yaml"),
            serde_yaml_ng::from_str("a: 1").unwrap(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("x.yaml"), "{err}");
        let f = file("/**:\n  ros__parameters:\n    a: 1\n");
        let err = f.get_plain::<f64>("/n", "b").unwrap_err().to_string();
        assert!(err.contains("no parameter `b`"), "{err}");
    }
}
