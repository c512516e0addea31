//! rosbag2's `metadata.yaml`: the storage plugin, the files and every
//! topic with its type, QoS and count. Read for any version rosbag2 has
//! written; written as version 9 (Jazzy).

use std::path::Path;

use serde_yaml_ng::{Mapping, Value};

use crate::qos::{dump_profiles, parse_profile_list};
use crate::{io_error, BagError, TopicInfo};

/// The metadata.yaml version this crate writes (ROS 2 Jazzy's).
pub const WRITE_VERSION: u32 = 9;

#[derive(Clone, Debug, PartialEq)]
pub struct BagMetadata {
    pub version: u32,
    /// `mcap` or `sqlite3`.
    pub storage_identifier: String,
    pub relative_file_paths: Vec<String>,
    pub starting_time_ns: u64,
    pub duration_ns: u64,
    pub message_count: u64,
    pub topics: Vec<TopicInfo>,
    /// `""`, or `zstd` with a `compression_mode` of `file` or `message`:
    /// compressed bags are refused with that reason (none of the suite's
    /// writers compress that way).
    pub compression_format: String,
    pub compression_mode: String,
}

impl BagMetadata {
    pub fn read(path: &Path) -> Result<Self, BagError> {
        let text = std::fs::read_to_string(path).map_err(io_error(path))?;
        Self::parse(&text).map_err(|reason| BagError::Metadata {
            path: path.to_path_buf(),
            reason,
        })
    }

    pub fn parse(text: &str) -> Result<Self, String> {
        let doc: Value = serde_yaml_ng::from_str(text).map_err(|e| e.to_string())?;
        let info = doc
            .get("rosbag2_bagfile_information")
            .ok_or("no rosbag2_bagfile_information")?;
        let get = |v: &Value, path: &[&str]| -> Option<Value> {
            let mut v = v.clone();
            for p in path {
                v = v.get(p)?.clone();
            }
            Some(v)
        };
        let number = |v: &Value, path: &[&str]| -> Result<u64, String> {
            get(v, path)
                .and_then(|v| v.as_u64())
                .ok_or_else(|| format!("{}: a non-negative integer expected", path.join(".")))
        };
        let string = |v: &Value, path: &[&str]| -> Result<String, String> {
            match get(v, path) {
                Some(Value::String(s)) => Ok(s),
                Some(Value::Null) | None => Ok(String::new()),
                Some(other) => Err(format!(
                    "{}: a string expected, found {other:?}",
                    path.join(".")
                )),
            }
        };
        let files = match get(info, &["relative_file_paths"]) {
            Some(Value::Sequence(items)) => items
                .iter()
                .map(|v| {
                    v.as_str()
                        .map(str::to_string)
                        .ok_or("relative_file_paths: strings expected")
                })
                .collect::<Result<Vec<_>, _>>()?,
            _ => return Err("relative_file_paths: a list expected".into()),
        };
        let mut topics = vec![];
        if let Some(Value::Sequence(items)) = get(info, &["topics_with_message_count"]) {
            for (i, item) in items.iter().enumerate() {
                let at = |f: &str| format!("topics_with_message_count[{i}].{f}");
                let meta = item
                    .get("topic_metadata")
                    .ok_or_else(|| at("topic_metadata missing"))?;
                let name = string(meta, &["name"]).map_err(|e| format!("{}: {e}", at("")))?;
                let type_name = string(meta, &["type"]).map_err(|e| format!("{}: {e}", at("")))?;
                if name.is_empty() || type_name.is_empty() {
                    return Err(format!(
                        "{}: a topic needs a name and a type",
                        at("topic_metadata")
                    ));
                }
                let hash = string(meta, &["type_description_hash"]).unwrap_or_default();
                topics.push(TopicInfo {
                    serialization_format: string(meta, &["serialization_format"])?,
                    offered_qos: parse_profile_list(
                        meta.get("offered_qos_profiles").unwrap_or(&Value::Null),
                    )
                    .map_err(|e| format!("topic {name}: {e}"))?,
                    type_hash: (!hash.is_empty()).then_some(hash),
                    message_count: number(item, &["message_count"]).unwrap_or(0),
                    name,
                    type_name,
                });
            }
        }
        Ok(Self {
            version: number(info, &["version"])? as u32,
            storage_identifier: string(info, &["storage_identifier"])?,
            relative_file_paths: files,
            starting_time_ns: number(info, &["starting_time", "nanoseconds_since_epoch"])
                .unwrap_or(0),
            duration_ns: number(info, &["duration", "nanoseconds"]).unwrap_or(0),
            message_count: number(info, &["message_count"]).unwrap_or(0),
            topics,
            compression_format: string(info, &["compression_format"])?,
            compression_mode: string(info, &["compression_mode"])?,
        })
    }

    /// The YAML text rosbag2 version 9 reads.
    pub fn to_yaml(&self) -> String {
        let ns = |key: &str, v: u64| {
            let mut m = Mapping::new();
            m.insert(key.into(), v.into());
            Value::Mapping(m)
        };
        let topics: Vec<Value> = self
            .topics
            .iter()
            .map(|t| {
                let mut meta = Mapping::new();
                meta.insert("name".into(), t.name.clone().into());
                meta.insert("type".into(), t.type_name.clone().into());
                meta.insert(
                    "serialization_format".into(),
                    t.serialization_format.clone().into(),
                );
                meta.insert(
                    "offered_qos_profiles".into(),
                    dump_profiles(&t.offered_qos, WRITE_VERSION),
                );
                meta.insert(
                    "type_description_hash".into(),
                    t.type_hash.clone().unwrap_or_default().into(),
                );
                let mut item = Mapping::new();
                item.insert("topic_metadata".into(), Value::Mapping(meta));
                item.insert("message_count".into(), t.message_count.into());
                Value::Mapping(item)
            })
            .collect();
        let mut file = Mapping::new();
        file.insert(
            "path".into(),
            self.relative_file_paths
                .first()
                .cloned()
                .unwrap_or_default()
                .into(),
        );
        file.insert(
            "starting_time".into(),
            ns("nanoseconds_since_epoch", self.starting_time_ns),
        );
        file.insert("duration".into(), ns("nanoseconds", self.duration_ns));
        file.insert("message_count".into(), self.message_count.into());
        let mut info = Mapping::new();
        info.insert("version".into(), WRITE_VERSION.into());
        info.insert(
            "storage_identifier".into(),
            self.storage_identifier.clone().into(),
        );
        info.insert(
            "relative_file_paths".into(),
            Value::Sequence(
                self.relative_file_paths
                    .iter()
                    .cloned()
                    .map(Value::from)
                    .collect(),
            ),
        );
        info.insert("duration".into(), ns("nanoseconds", self.duration_ns));
        info.insert(
            "starting_time".into(),
            ns("nanoseconds_since_epoch", self.starting_time_ns),
        );
        info.insert("message_count".into(), self.message_count.into());
        info.insert("topics_with_message_count".into(), Value::Sequence(topics));
        info.insert(
            "compression_format".into(),
            self.compression_format.clone().into(),
        );
        info.insert(
            "compression_mode".into(),
            self.compression_mode.clone().into(),
        );
        info.insert("files".into(), Value::Sequence(vec![Value::Mapping(file)]));
        info.insert("custom_data".into(), Value::Null);
        info.insert("ros_distro".into(), "jazzy".into());
        let mut doc = Mapping::new();
        doc.insert("rosbag2_bagfile_information".into(), Value::Mapping(info));
        serde_yaml_ng::to_string(&Value::Mapping(doc)).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qos::DEFAULT_QOS;

    #[test]
    fn round_trip_and_named_errors() {
        let meta = BagMetadata {
            version: WRITE_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec!["run_0.mcap".into()],
            starting_time_ns: 1_700_000_000_000_000_000,
            duration_ns: 5_000_000_000,
            message_count: 3,
            topics: vec![TopicInfo {
                name: "/camera/color/image_raw".into(),
                type_name: "sensor_msgs/msg/Image".into(),
                serialization_format: "cdr".into(),
                offered_qos: vec![DEFAULT_QOS],
                type_hash: Some("RIHS01_ab".into()),
                message_count: 3,
            }],
            compression_format: String::new(),
            compression_mode: String::new(),
        };
        assert_eq!(BagMetadata::parse(&meta.to_yaml()).unwrap(), meta);
        let err =
            BagMetadata::parse("rosbag2_bagfile_information: {version: 9, relative_file_paths: 3}")
                .unwrap_err();
        assert!(err.contains("relative_file_paths"), "{err}");
        assert!(BagMetadata::parse("foo: 1")
            .unwrap_err()
            .contains("rosbag2_bagfile_information"));
    }
}
