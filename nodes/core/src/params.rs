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
//!
//! Values follow rcl's rules too: a parameter is a scalar (bool, integer,
//! double, string) or a list of one scalar type; nested mappings name
//! parameters with dots (`scoop.action_grid.x.start`). A file rclpy would
//! refuse (a list of mappings, a list mixing integers and doubles) is
//! refused at load with the parameter's name.

use std::collections::BTreeMap;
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
        for (pattern, params) in &entries {
            flatten(params).map_err(|reason| ParamError::Structure {
                file: file.clone(),
                reason: format!("node `{pattern}`: {reason}"),
            })?;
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

    /// The parameters `node` has once it loads this file, by their dotted
    /// ROS names and typed as rcl types them: what `ros2 param dump` shows
    /// for an rclpy node started with `--params-file`.
    pub fn declared_parameters(&self, node: &str) -> BTreeMap<String, ParameterValue> {
        // Every entry was checked at load, and merging keeps values whole.
        flatten(&self.parameters_for(node)).unwrap_or_default()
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

/// A parameter value, typed as rcl types YAML scalars.
#[derive(Clone, Debug, PartialEq)]
pub enum ParameterValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParameterValue {
    /// The rcl_interfaces/ParameterType name (`PARAMETER_` left off), as
    /// rclpy's `Parameter.Type` spells it.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Bool(_) => "BOOL",
            Self::Integer(_) => "INTEGER",
            Self::Double(_) => "DOUBLE",
            Self::String(_) => "STRING",
            Self::BoolArray(_) => "BOOL_ARRAY",
            Self::IntegerArray(_) => "INTEGER_ARRAY",
            Self::DoubleArray(_) => "DOUBLE_ARRAY",
            Self::StringArray(_) => "STRING_ARRAY",
        }
    }

    fn from_yaml(value: &Value) -> Result<Self, String> {
        match value {
            Value::Sequence(items) => {
                let scalars = items
                    .iter()
                    .map(Self::scalar)
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| format!("a list item is {e}; lists hold scalars only"))?;
                let kind = scalars
                    .first()
                    .ok_or("an empty list has no parameter type")?
                    .type_name();
                if let Some(other) = scalars.iter().find(|v| v.type_name() != kind) {
                    return Err(format!(
                        "the list mixes {} and {} items; rcl needs one type",
                        kind.to_lowercase(),
                        other.type_name().to_lowercase()
                    ));
                }
                macro_rules! array {
                    ($array:ident, $scalar:ident) => {
                        Self::$array(
                            scalars
                                .into_iter()
                                .filter_map(|v| match v {
                                    Self::$scalar(x) => Some(x),
                                    _ => None,
                                })
                                .collect(),
                        )
                    };
                }
                Ok(match kind {
                    "BOOL" => array!(BoolArray, Bool),
                    "INTEGER" => array!(IntegerArray, Integer),
                    "DOUBLE" => array!(DoubleArray, Double),
                    _ => array!(StringArray, String),
                })
            }
            other => Self::scalar(other),
        }
    }

    fn scalar(value: &Value) -> Result<Self, String> {
        match value {
            Value::Bool(b) => Ok(Self::Bool(*b)),
            Value::Number(n) => n
                .as_i64()
                .map(Self::Integer)
                .or_else(|| n.is_f64().then(|| n.as_f64().map(Self::Double)).flatten())
                .ok_or_else(|| format!("{n} is outside rcl's 64-bit integer range")),
            Value::String(s) => Ok(Self::String(s.clone())),
            other => Err(describe(other).to_string()),
        }
    }
}

/// Nested mappings -> dotted names, each value typed; the first value rcl
/// would refuse is an error naming the parameter.
fn flatten(params: &Mapping) -> Result<BTreeMap<String, ParameterValue>, String> {
    fn walk(
        prefix: &str,
        map: &Mapping,
        out: &mut BTreeMap<String, ParameterValue>,
    ) -> Result<(), String> {
        for (key, value) in map {
            let key = key.as_str().ok_or_else(|| {
                format!("parameter name {key:?} under `{prefix}` is not a string")
            })?;
            let name = if prefix.is_empty() {
                key.to_string()
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                Value::Mapping(child) => walk(&name, child, out)?,
                Value::Sequence(items) if items.iter().any(|i| matches!(i, Value::Mapping(_))) => {
                    return Err(format!(
                        "`{name}` is a list of mappings, which is not a ROS 2 parameter \
                         (rcl accepts scalars and lists of one scalar type)"
                    ))
                }
                other => {
                    let typed = ParameterValue::from_yaml(other)
                        .map_err(|reason| format!("`{name}`: {reason}"))?;
                    out.insert(name, typed);
                }
            }
        }
        Ok(())
    }
    let mut out = BTreeMap::new();
    walk("", params, &mut out)?;
    Ok(out)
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
    fn parameters_are_typed_and_named_as_rcl_does() {
        let f = file(
            "/**:\n  ros__parameters:\n    grid: {x: {start: 0.24, count: 15}, names: [soft, hard]}\n    \
             flags: [true, false]\n    frame: tray\n    ids: [1, 2]\n    xyz: [0.5, -0.1, 0.3]\n",
        );
        let p = f.declared_parameters("/scoop/planner");
        let expect = [
            ("flags", ParameterValue::BoolArray(vec![true, false])),
            ("frame", ParameterValue::String("tray".into())),
            (
                "grid.names",
                ParameterValue::StringArray(vec!["soft".into(), "hard".into()]),
            ),
            ("grid.x.count", ParameterValue::Integer(15)),
            ("grid.x.start", ParameterValue::Double(0.24)),
            ("ids", ParameterValue::IntegerArray(vec![1, 2])),
            ("xyz", ParameterValue::DoubleArray(vec![0.5, -0.1, 0.3])),
        ];
        assert_eq!(
            p.into_iter().collect::<Vec<_>>(),
            expect.map(|(k, v)| (k.to_string(), v))
        );
    }

    #[test]
    fn values_rcl_refuses_are_refused_with_their_name() {
        for (yaml, expect) in [
            (
                "levels: [{name: soft}, {name: hard}]",
                "`scoop.levels` is a list of mappings",
            ),
            (
                "xyz: [0, 0.5]",
                "`scoop.xyz`: the list mixes integer and double",
            ),
            ("none: ~", "`scoop.none`: null"),
            ("empty: []", "`scoop.empty`: an empty list"),
            (
                "nested: [[1], [2]]",
                "`scoop.nested`: a list item is a list",
            ),
        ] {
            let text = format!("/**:\n  ros__parameters:\n    scoop:\n      {yaml}\n");
            let err =
                ParamFile::from_value(Path::new("p.yaml"), serde_yaml_ng::from_str(&text).unwrap())
                    .unwrap_err()
                    .to_string();
            assert!(
                err.contains("p.yaml") && err.contains(expect),
                "{yaml}: {err}"
            );
        }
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
