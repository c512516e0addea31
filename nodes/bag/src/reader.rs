//! Opening a bag and reading its messages.

use std::collections::{BTreeSet, HashMap};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::definitions::{base_field_lines, definition};
use crate::metadata::BagMetadata;
use crate::{mcap_storage, sqlite_storage, BagError, TopicInfo};

/// One message as stored: the CDR bytes of `type_name` on `topic`.
#[derive(Clone, Copy, Debug)]
pub struct BagMessage<'a> {
    pub topic: &'a str,
    pub type_name: &'a str,
    /// 0-based, counted on that topic.
    pub index: u64,
    /// When the recorder received it, ns since the epoch (or sim time).
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: &'a [u8],
}

impl BagMessage<'_> {
    /// An error about this message of the bag at `path`, naming its topic
    /// and index.
    pub fn error(&self, path: &Path, reason: impl ToString) -> BagError {
        BagError::Message {
            path: path.to_path_buf(),
            topic: self.topic.to_string(),
            index: self.index,
            reason: reason.to_string(),
        }
    }
}

/// Which topics a read passes on.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum TopicFilter {
    #[default]
    All,
    Only(BTreeSet<String>),
}

impl TopicFilter {
    pub fn only<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        Self::Only(topics.into_iter().map(Into::into).collect())
    }

    pub fn takes(&self, topic: &str) -> bool {
        match self {
            Self::All => true,
            Self::Only(set) => set.contains(topic),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StorageKind {
    Mcap,
    Sqlite3,
}

/// An opened bag: its storage files in order and its topics.
#[derive(Debug)]
pub struct Bag {
    path: PathBuf,
    kind: StorageKind,
    files: Vec<PathBuf>,
    topics: Vec<TopicInfo>,
    metadata: Option<BagMetadata>,
    /// The files' schemas, read on first use (`check_schema` of every
    /// topic without a type hash needs them).
    schemas: std::sync::OnceLock<HashMap<String, (String, String)>>,
}

impl Bag {
    /// A bag folder (metadata.yaml and its files), or one `.mcap` / `.db3`
    /// file.
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let not_a_bag = |reason: String| BagError::NotABag {
            path: path.to_path_buf(),
            reason,
        };
        if path.is_dir() {
            let meta_path = path.join("metadata.yaml");
            if !meta_path.exists() {
                return Err(not_a_bag("a folder without metadata.yaml".into()));
            }
            let metadata = BagMetadata::read(&meta_path)?;
            if !metadata.compression_mode.is_empty() {
                return Err(BagError::Metadata {
                    path: meta_path,
                    reason: format!(
                        "compression mode {:?} ({}) is not supported: decompress with `ros2 bag convert` first",
                        metadata.compression_mode, metadata.compression_format
                    ),
                });
            }
            let kind = match metadata.storage_identifier.as_str() {
                "mcap" => StorageKind::Mcap,
                "sqlite3" => StorageKind::Sqlite3,
                other => {
                    return Err(BagError::Metadata {
                        path: meta_path,
                        reason: format!(
                            "storage_identifier {other:?}: only mcap and sqlite3 are read"
                        ),
                    })
                }
            };
            if metadata.relative_file_paths.is_empty() {
                return Err(BagError::Metadata {
                    path: meta_path,
                    reason: "relative_file_paths is empty".into(),
                });
            }
            let mut files = vec![];
            for f in &metadata.relative_file_paths {
                // Jazzy writes names relative to the folder; some older
                // versions wrote the folder in front.
                let direct = path.join(f);
                let file = if direct.exists() {
                    direct
                } else {
                    let name = Path::new(f).file_name().map(|n| path.join(n));
                    name.filter(|p| p.exists())
                        .ok_or_else(|| BagError::Metadata {
                            path: path.join("metadata.yaml"),
                            reason: format!("relative_file_paths names {f:?}, which is not there"),
                        })?
                };
                files.push(file);
            }
            // metadata.yaml's topics and counts, with each file's own
            // channels where metadata.yaml lacks a topic.
            let mut topics = metadata.topics.clone();
            if topics.is_empty() {
                topics = Self::file_topics(kind, &files)?;
            }
            return Ok(Self {
                path: path.to_path_buf(),
                kind,
                files,
                topics,
                metadata: Some(metadata),
                schemas: Default::default(),
            });
        }
        if !path.exists() {
            return Err(BagError::Io {
                path: path.to_path_buf(),
                io: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            });
        }
        let kind = match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") => StorageKind::Mcap,
            Some("db3") => StorageKind::Sqlite3,
            _ => {
                return Err(not_a_bag(
                    "expected a bag folder, a .mcap or a .db3 file".into(),
                ))
            }
        };
        let files = vec![path.to_path_buf()];
        Ok(Self {
            path: path.to_path_buf(),
            topics: Self::file_topics(kind, &files)?,
            kind,
            files,
            metadata: None,
            schemas: Default::default(),
        })
    }

    fn file_topics(kind: StorageKind, files: &[PathBuf]) -> Result<Vec<TopicInfo>, BagError> {
        let mut merged: Vec<TopicInfo> = vec![];
        for f in files {
            let topics = match kind {
                StorageKind::Mcap => mcap_storage::topics(f)?,
                StorageKind::Sqlite3 => sqlite_storage::topics(f)?,
            };
            for t in topics {
                match merged
                    .iter_mut()
                    .find(|m| m.name == t.name && m.type_name == t.type_name)
                {
                    Some(m) => m.message_count += t.message_count,
                    None => merged.push(t),
                }
            }
        }
        Ok(merged)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn storage(&self) -> StorageKind {
        self.kind
    }

    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }

    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.metadata.as_ref()
    }

    /// An error naming every topic of `wanted` the bag does not have.
    pub fn require_topics(&self, wanted: &[&str]) -> Result<(), BagError> {
        let missing: Vec<String> = wanted
            .iter()
            .filter(|w| self.topic(w).is_none())
            .map(|w| w.to_string())
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        Err(BagError::MissingTopics {
            path: self.path.clone(),
            missing,
            available: self.topics.iter().map(|t| t.name.clone()).collect(),
        })
    }

    /// Checks that `topic` holds a type this suite decodes, recorded with
    /// the same definition: the bag's RIHS01 hash where it has one, else
    /// the fields of the schema the bag carries.
    pub fn check_schema(&self, topic: &str) -> Result<(), BagError> {
        let topic_error = |reason: String| BagError::Topic {
            path: self.path.clone(),
            topic: topic.to_string(),
            reason,
        };
        let info = self.topic(topic).ok_or_else(|| BagError::MissingTopics {
            path: self.path.clone(),
            missing: vec![topic.to_string()],
            available: self.topics.iter().map(|t| t.name.clone()).collect(),
        })?;
        if info.serialization_format != "cdr" {
            return Err(topic_error(format!(
                "serialization format {:?}: only cdr is read",
                info.serialization_format
            )));
        }
        let ours = definition(&info.type_name).ok_or_else(|| {
            topic_error(format!(
                "message type {} is not one the suite knows",
                info.type_name
            ))
        })?;
        if let Some(hash) = info
            .type_hash
            .as_deref()
            .filter(|h| h.starts_with("RIHS01_"))
        {
            if hash != ours.rihs01 {
                return Err(topic_error(format!(
                    "{} recorded with another definition (type hash {hash}, the suite's {})",
                    info.type_name, ours.rihs01
                )));
            }
            return Ok(());
        }
        if let Some((encoding, text)) = self.schemas()?.get(&info.type_name) {
            if encoding == "ros2msg" && !text.trim().is_empty() {
                let (theirs, mine) = (base_field_lines(text), base_field_lines(&ours.msgdef));
                if theirs != mine {
                    return Err(topic_error(format!(
                        "{} recorded with other fields ({theirs:?}; the suite's are {mine:?})",
                        info.type_name
                    )));
                }
            }
        }
        Ok(())
    }

    /// Type name -> (schema encoding, text) as the storage files carry them.
    pub fn schemas(&self) -> Result<&HashMap<String, (String, String)>, BagError> {
        if let Some(s) = self.schemas.get() {
            return Ok(s);
        }
        let mut out = HashMap::new();
        for f in &self.files {
            let s = match self.kind {
                StorageKind::Mcap => mcap_storage::schemas(f)?,
                StorageKind::Sqlite3 => sqlite_storage::schemas(f)?,
            };
            for (k, v) in s {
                out.entry(k).or_insert(v);
            }
        }
        Ok(self.schemas.get_or_init(|| out))
    }

    /// Passes every message on a topic `filter` takes to `f`, file by file
    /// (MCAP: in the order recorded; sqlite3: by timestamp), until `f`
    /// breaks. A damaged file ends the read with an error naming it and
    /// the records read before the damage. Returns the messages passed.
    pub fn for_each(
        &self,
        filter: &TopicFilter,
        mut f: impl FnMut(BagMessage<'_>) -> ControlFlow<()>,
    ) -> Result<u64, BagError> {
        let mut total = 0;
        let mut stopped = false;
        for file in &self.files {
            let mut g = |m: BagMessage<'_>| {
                let flow = f(m);
                stopped |= flow.is_break();
                flow
            };
            total += match self.kind {
                StorageKind::Mcap => mcap_storage::for_each(file, filter, &mut g)?,
                StorageKind::Sqlite3 => sqlite_storage::for_each(file, filter, &mut g)?,
            };
            if stopped {
                break;
            }
        }
        Ok(total)
    }

    /// The first and last log time of the messages on `filter`'s topics.
    pub fn time_span(&self, filter: &TopicFilter) -> Result<Option<(u64, u64)>, BagError> {
        let mut span: Option<(u64, u64)> = None;
        self.for_each(filter, |m| {
            let t = m.log_time_ns;
            span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            ControlFlow::Continue(())
        })?;
        Ok(span)
    }
}
