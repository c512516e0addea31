//! MCAP storage as rosbag2_storage_mcap writes it: profile `ros2`, one
//! `ros2msg` schema per type, `cdr` channels whose metadata holds the
//! offered QoS, zstd chunks, and a `rosbag2` metadata record carrying the
//! bag's metadata.yaml so a lone .mcap file plays too.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::qos::{dump_profiles_text, parse_profiles, BagQos};
use crate::reader::{BagMessage, TopicFilter};
use crate::{io_error, BagError, TopicInfo};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The file mapped read-only (a bag of camera frames is gigabytes; only
/// the pages read are loaded).
pub(crate) fn map(path: &Path) -> Result<memmap2::Mmap, BagError> {
    let file = File::open(path).map_err(io_error(path))?;
    // SAFETY: the map is read-only and private to this reader; a bag being
    // rewritten underneath while read is outside what rosbag2 supports.
    unsafe { memmap2::Mmap::map(&file) }.map_err(io_error(path))
}

fn corrupt(path: &Path, records: u64, reason: impl ToString) -> BagError {
    BagError::Corrupt {
        path: path.to_path_buf(),
        records,
        reason: reason.to_string(),
    }
}

/// The topics of an MCAP file: from its summary, or where the summary is
/// missing (a recording cut short) from the channels met in its data.
pub(crate) fn topics(path: &Path) -> Result<Vec<TopicInfo>, BagError> {
    let buf = map(path)?;
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(BagError::NotABag {
            path: path.to_path_buf(),
            reason: "no MCAP magic at the start".into(),
        });
    }
    let summary = mcap::Summary::read(&buf).ok().flatten();
    let mut found: BTreeMap<u16, TopicInfo> = BTreeMap::new();
    if let Some(summary) = summary.filter(|s| !s.channels.is_empty()) {
        let counts = summary
            .stats
            .as_ref()
            .map(|s| s.channel_message_counts.clone());
        for (id, channel) in &summary.channels {
            let count = counts
                .as_ref()
                .and_then(|c| c.get(id).copied())
                .unwrap_or(0);
            found.insert(*id, topic_of(path, channel, count)?);
        }
    } else {
        // Count what is there up to the damage; the damage itself is
        // reported when the messages are read.
        for message in mcap::MessageStream::new(&buf).map_err(|e| corrupt(path, 0, e))? {
            let Ok(message) = message else { break };
            let topic = match found.entry(message.channel.id) {
                std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::btree_map::Entry::Vacant(e) => {
                    e.insert(topic_of(path, &message.channel, 0)?)
                }
            };
            topic.message_count += 1;
        }
    }
    Ok(found.into_values().collect())
}

fn topic_of(path: &Path, channel: &mcap::Channel, count: u64) -> Result<TopicInfo, BagError> {
    let topic_error = |reason: String| BagError::Topic {
        path: path.to_path_buf(),
        topic: channel.topic.clone(),
        reason,
    };
    let schema = channel
        .schema
        .as_ref()
        .ok_or_else(|| topic_error("its channel has no schema, so no message type".into()))?;
    let offered_qos = match channel.metadata.get("offered_qos_profiles") {
        Some(yaml) => parse_profiles(yaml).map_err(topic_error)?,
        None => vec![],
    };
    Ok(TopicInfo {
        name: channel.topic.clone(),
        type_name: schema.name.clone(),
        serialization_format: channel.message_encoding.clone(),
        offered_qos,
        type_hash: channel.metadata.get("topic_type_hash").cloned(),
        message_count: count,
    })
}

/// The schema text (`ros2msg`) each type of the file carries.
pub(crate) fn schemas(path: &Path) -> Result<HashMap<String, (String, String)>, BagError> {
    let buf = map(path)?;
    let mut out = HashMap::new();
    let mut add = |s: &mcap::Schema| {
        out.entry(s.name.clone()).or_insert_with(|| {
            (
                s.encoding.clone(),
                String::from_utf8_lossy(&s.data).into_owned(),
            )
        });
    };
    match mcap::Summary::read(&buf).ok().flatten() {
        Some(summary) if !summary.schemas.is_empty() => {
            summary.schemas.values().for_each(|s| add(s))
        }
        _ => {
            for message in mcap::MessageStream::new(&buf).map_err(|e| corrupt(path, 0, e))? {
                let Ok(message) = message else { break };
                if let Some(s) = &message.channel.schema {
                    add(s);
                }
            }
        }
    }
    Ok(out)
}

/// Every message of the file on a topic `filter` takes, in file order.
/// Returns how many were passed on.
pub(crate) fn for_each(
    path: &Path,
    filter: &TopicFilter,
    f: &mut dyn FnMut(BagMessage<'_>) -> ControlFlow<()>,
) -> Result<u64, BagError> {
    let buf = map(path)?;
    let stream = mcap::MessageStream::new(&buf).map_err(|e| corrupt(path, 0, e))?;
    let (mut read, mut passed) = (0u64, 0u64);
    let mut per_topic: HashMap<u16, u64> = HashMap::new();
    for message in stream {
        let message = message.map_err(|e| corrupt(path, read, e))?;
        read += 1;
        let channel = &message.channel;
        let index = per_topic.entry(channel.id).or_insert(0);
        let this = *index;
        *index += 1;
        if !filter.takes(&channel.topic) {
            continue;
        }
        let type_name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
        passed += 1;
        let flow = f(BagMessage {
            topic: &channel.topic,
            type_name,
            index: this,
            log_time_ns: message.log_time,
            publish_time_ns: message.publish_time,
            data: &message.data,
        });
        if flow.is_break() {
            break;
        }
    }
    Ok(passed)
}

/// Writes one MCAP file of a bag.
pub(crate) struct McapFileWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    sequence: u32,
}

impl McapFileWriter {
    pub(crate) fn create(path: &Path) -> Result<Self, BagError> {
        let file = File::create(path).map_err(io_error(path))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("scoop_bag ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| write_error(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            schemas: HashMap::new(),
            sequence: 0,
        })
    }

    /// A channel for `topic`; its type's schema is written once.
    pub(crate) fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        msgdef: &str,
        type_hash: Option<&str>,
        qos: &[BagQos],
        version: u32,
    ) -> Result<u16, BagError> {
        let schema = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(type_name, "ros2msg", msgdef.as_bytes())
                    .map_err(|e| write_error(&self.path, e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "offered_qos_profiles".to_string(),
            dump_profiles_text(qos, version),
        );
        if let Some(hash) = type_hash {
            metadata.insert("topic_type_hash".to_string(), hash.to_string());
        }
        self.writer
            .add_channel(schema, topic, "cdr", &metadata)
            .map_err(|e| write_error(&self.path, e))
    }

    pub(crate) fn write(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), BagError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| write_error(&self.path, e))
    }

    /// Closes the file with the bag's metadata (rosbag2's `rosbag2`
    /// record, `serialized_metadata`) and the MCAP summary.
    pub(crate) fn finish(mut self, serialized_metadata: &str) -> Result<(), BagError> {
        let mut metadata = BTreeMap::new();
        metadata.insert(
            "serialized_metadata".to_string(),
            serialized_metadata.to_string(),
        );
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "rosbag2".into(),
                metadata,
            })
            .map_err(|e| write_error(&self.path, e))?;
        self.writer
            .finish()
            .map_err(|e| write_error(&self.path, e))?;
        Ok(())
    }
}

fn write_error(path: &Path, e: impl ToString) -> BagError {
    BagError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}
