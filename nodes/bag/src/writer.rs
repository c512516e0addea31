//! Writing a bag: a folder with one MCAP file and metadata.yaml, as
//! `ros2 bag record` does on Jazzy.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::definitions::definition;
use crate::mcap_storage::McapFileWriter;
use crate::metadata::{BagMetadata, WRITE_VERSION};
use crate::qos::BagQos;
use crate::{io_error, BagError, TopicInfo};

/// A topic added to a [`BagWriter`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TopicId(usize);

pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    file: Option<McapFileWriter>,
    topics: Vec<(TopicInfo, u16)>,
    by_name: HashMap<String, TopicId>,
    span: Option<(u64, u64)>,
}

impl BagWriter {
    /// Creates the bag folder `dir` (which must not exist yet, or be
    /// empty) and its `<name>_0.mcap`.
    pub fn create(dir: &Path) -> Result<Self, BagError> {
        if dir.exists() {
            let empty = std::fs::read_dir(dir)
                .map_err(io_error(dir))?
                .next()
                .is_none();
            if !empty {
                return Err(BagError::Write {
                    path: dir.to_path_buf(),
                    reason: "the bag folder exists and is not empty".into(),
                });
            }
        }
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| !n.is_empty())
            .unwrap_or("bag");
        let file_name = format!("{name}_0.mcap");
        let file = McapFileWriter::create(&dir.join(&file_name))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file_name,
            file: Some(file),
            topics: vec![],
            by_name: HashMap::new(),
            span: None,
        })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds `topic` of a type the suite knows (its schema and hash from
    /// [`definition`]), offered with `qos`.
    pub fn add_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: &[BagQos],
    ) -> Result<TopicId, BagError> {
        let def = definition(type_name).ok_or_else(|| BagError::Topic {
            path: self.dir.clone(),
            topic: topic.to_string(),
            reason: format!("message type {type_name} has no definition in the suite"),
        })?;
        self.add_topic_with_definition(topic, type_name, &def.msgdef, Some(&def.rihs01), qos)
    }

    /// Adds `topic` with a schema given by the caller (a type the suite
    /// does not know, copied from another bag).
    pub fn add_topic_with_definition(
        &mut self,
        topic: &str,
        type_name: &str,
        msgdef: &str,
        type_hash: Option<&str>,
        qos: &[BagQos],
    ) -> Result<TopicId, BagError> {
        if let Some(&id) = self.by_name.get(topic) {
            if self.topics[id.0].0.type_name != type_name {
                return Err(BagError::Topic {
                    path: self.dir.clone(),
                    topic: topic.to_string(),
                    reason: format!(
                        "added as {} before, now as {type_name}",
                        self.topics[id.0].0.type_name
                    ),
                });
            }
            return Ok(id);
        }
        let file = self.file.as_mut().ok_or_else(|| BagError::Write {
            path: self.dir.clone(),
            reason: "the bag is finished".into(),
        })?;
        let channel = file.add_channel(topic, type_name, msgdef, type_hash, qos, WRITE_VERSION)?;
        let id = TopicId(self.topics.len());
        self.topics.push((
            TopicInfo {
                name: topic.to_string(),
                type_name: type_name.to_string(),
                serialization_format: "cdr".into(),
                offered_qos: qos.to_vec(),
                type_hash: type_hash.map(str::to_string),
                message_count: 0,
            },
            channel,
        ));
        self.by_name.insert(topic.to_string(), id);
        Ok(id)
    }

    /// One message: CDR bytes with their encapsulation header, received at
    /// `log_time_ns`.
    pub fn write(&mut self, topic: TopicId, log_time_ns: u64, data: &[u8]) -> Result<(), BagError> {
        let file = self.file.as_mut().ok_or_else(|| BagError::Write {
            path: self.dir.clone(),
            reason: "the bag is finished".into(),
        })?;
        let (info, channel) = self
            .topics
            .get_mut(topic.0)
            .ok_or_else(|| BagError::Write {
                path: self.dir.clone(),
                reason: format!("no topic {topic:?}"),
            })?;
        file.write(*channel, log_time_ns, log_time_ns, data)?;
        info.message_count += 1;
        self.span = Some(self.span.map_or((log_time_ns, log_time_ns), |(a, b)| {
            (a.min(log_time_ns), b.max(log_time_ns))
        }));
        Ok(())
    }

    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|(t, _)| t.message_count).sum()
    }

    /// Closes the MCAP file and writes metadata.yaml.
    pub fn finish(mut self) -> Result<BagMetadata, BagError> {
        let (start, end) = self.span.unwrap_or((0, 0));
        let metadata = BagMetadata {
            version: WRITE_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec![self.file_name.clone()],
            starting_time_ns: start,
            duration_ns: end - start,
            message_count: self.message_count(),
            topics: self.topics.iter().map(|(t, _)| t.clone()).collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
        };
        let yaml = metadata.to_yaml();
        if let Some(file) = self.file.take() {
            // rosbag2 stores the information section alone in the file.
            let info = serde_yaml_ng::from_str::<serde_yaml_ng::Value>(&yaml)
                .ok()
                .and_then(|v| v.get("rosbag2_bagfile_information").cloned())
                .and_then(|v| serde_yaml_ng::to_string(&v).ok())
                .unwrap_or_default();
            file.finish(&info)?;
        }
        let path = self.dir.join("metadata.yaml");
        std::fs::write(&path, yaml).map_err(io_error(&path))?;
        Ok(metadata)
    }
}
