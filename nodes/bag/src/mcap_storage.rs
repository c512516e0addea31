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
    topics_in(path, &map(path)?)
}

/// The same of the bytes of an MCAP file (`path` names it in errors).
pub fn topics_in(path: &Path, buf: &[u8]) -> Result<Vec<TopicInfo>, BagError> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(BagError::NotABag {
            path: path.to_path_buf(),
            reason: "no MCAP magic at the start".into(),
        });
    }
    let summary = mcap::Summary::read(buf).ok().flatten();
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
        let mut bad = None;
        let _ = stream(path, buf, &mut |c, _, _| {
            let topic = match found.entry(c.channel.id) {
                std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::btree_map::Entry::Vacant(e) => {
                    let schema = c.schema.as_ref().map(|(name, _, _)| name.as_str());
                    match topic_info(
                        path,
                        &c.channel.topic,
                        schema,
                        &c.channel.message_encoding,
                        &c.channel.metadata,
                        0,
                    ) {
                        Ok(t) => e.insert(t),
                        Err(err) => {
                            bad = Some(err);
                            return ControlFlow::Break(());
                        }
                    }
                }
            };
            topic.message_count += 1;
            ControlFlow::Continue(())
        });
        if let Some(err) = bad {
            return Err(err);
        }
    }
    Ok(found.into_values().collect())
}

/// A channel met in the data, with its schema's name and text.
struct StreamChannel {
    channel: mcap::records::Channel,
    schema: Option<(String, String, Vec<u8>)>,
}

/// The longest record accepted: a record cannot be longer than the file
/// unless a chunk compressed it, and then not by more than 1024 times
/// (plus 64 MiB), at most 4 GiB. mcap's MessageStream reads records inside
/// chunks with no limit and allocates what a record's length claims: a
/// damaged length aborted the process asking for 3 * 10^18 bytes (found by
/// the fuzz pass), so messages are read through its sans-io reader with
/// this limit instead.
fn record_limit(file_len: usize) -> usize {
    ((file_len as u64)
        .saturating_mul(1024)
        .saturating_add(64 << 20))
    .min(4 << 30) as usize
}

/// Every message record of `buf` in file order, with its channel, until
/// `f` breaks; schemas and channels are gathered on the way. Returns the
/// messages read; damage ends the read with an error naming how many.
fn stream(
    path: &Path,
    buf: &[u8],
    f: &mut dyn FnMut(&StreamChannel, &mcap::records::MessageHeader, &[u8]) -> ControlFlow<()>,
) -> Result<u64, BagError> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(record_limit(buf.len())),
    );
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut channels: HashMap<u16, StreamChannel> = HashMap::new();
    let (mut at, mut read) = (0usize, 0u64);
    loop {
        let wanted = match reader.next_event() {
            None => return Ok(read),
            Some(Err(e)) => return Err(corrupt(path, read, e)),
            Some(Ok(LinearReadEvent::ReadRequest(n))) => n,
            Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                match mcap::parse_record(opcode, data).map_err(|e| corrupt(path, read, e))? {
                    Record::Schema { header, data } => {
                        schemas
                            .insert(header.id, (header.name, header.encoding, data.into_owned()));
                    }
                    Record::Channel(channel) => {
                        let schema = schemas.get(&channel.schema_id).cloned();
                        channels.insert(channel.id, StreamChannel { channel, schema });
                    }
                    Record::Message { header, data } => {
                        let channel = channels.get(&header.channel_id).ok_or_else(|| {
                            corrupt(
                                path,
                                read,
                                format!(
                                    "a message on channel {}, never declared",
                                    header.channel_id
                                ),
                            )
                        })?;
                        read += 1;
                        if f(channel, &header, &data).is_break() {
                            return Ok(read);
                        }
                    }
                    _ => {}
                }
                continue;
            }
        };
        let n = wanted.min(buf.len() - at);
        reader.insert(n).copy_from_slice(&buf[at..at + n]);
        reader.notify_read(n);
        at += n;
    }
}

fn topic_of(path: &Path, channel: &mcap::Channel, count: u64) -> Result<TopicInfo, BagError> {
    let schema = channel.schema.as_ref().map(|s| s.name.as_str());
    topic_info(
        path,
        &channel.topic,
        schema,
        &channel.message_encoding,
        &channel.metadata,
        count,
    )
}

fn topic_info(
    path: &Path,
    topic: &str,
    schema: Option<&str>,
    encoding: &str,
    metadata: &BTreeMap<String, String>,
    count: u64,
) -> Result<TopicInfo, BagError> {
    let topic_error = |reason: String| BagError::Topic {
        path: path.to_path_buf(),
        topic: topic.to_string(),
        reason,
    };
    let type_name = schema
        .ok_or_else(|| topic_error("its channel has no schema, so no message type".into()))?;
    let offered_qos = match metadata.get("offered_qos_profiles") {
        Some(yaml) => parse_profiles(yaml).map_err(topic_error)?,
        None => vec![],
    };
    Ok(TopicInfo {
        name: topic.to_string(),
        type_name: type_name.to_string(),
        serialization_format: encoding.to_string(),
        offered_qos,
        type_hash: metadata.get("topic_type_hash").cloned(),
        message_count: count,
    })
}

/// The schema text (`ros2msg`) each type of the file carries.
pub(crate) fn schemas(path: &Path) -> Result<HashMap<String, (String, String)>, BagError> {
    let buf = map(path)?;
    let mut out = HashMap::new();
    let mut add = |name: &str, encoding: &str, data: &[u8]| {
        out.entry(name.to_string()).or_insert_with(|| {
            (
                encoding.to_string(),
                String::from_utf8_lossy(data).into_owned(),
            )
        });
    };
    match mcap::Summary::read(&buf).ok().flatten() {
        Some(summary) if !summary.schemas.is_empty() => summary
            .schemas
            .values()
            .for_each(|s| add(&s.name, &s.encoding, &s.data)),
        _ => {
            let _ = stream(path, &buf, &mut |c, _, _| {
                if let Some((name, encoding, data)) = &c.schema {
                    add(name, encoding, data);
                }
                ControlFlow::Continue(())
            });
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
    for_each_in(path, &map(path)?, filter, f)
}

/// The same over the bytes of an MCAP file (`path` names it in errors).
pub fn for_each_in(
    path: &Path,
    buf: &[u8],
    filter: &TopicFilter,
    f: &mut dyn FnMut(BagMessage<'_>) -> ControlFlow<()>,
) -> Result<u64, BagError> {
    let mut passed = 0u64;
    let mut per_topic: HashMap<u16, u64> = HashMap::new();
    stream(path, buf, &mut |c, header, data| {
        let index = per_topic.entry(c.channel.id).or_insert(0);
        let this = *index;
        *index += 1;
        if !filter.takes(&c.channel.topic) {
            return ControlFlow::Continue(());
        }
        passed += 1;
        f(BagMessage {
            topic: &c.channel.topic,
            type_name: c.schema.as_ref().map_or("", |(name, _, _)| name.as_str()),
            index: this,
            log_time_ns: header.log_time,
            publish_time_ns: header.publish_time,
            data,
        })
    })?;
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
