//! rosbag2 bags without a ROS install.
//!
//! A bag is what `ros2 bag record` writes: a folder with `metadata.yaml`
//! and its storage files, MCAP (`*.mcap`, Jazzy's default) or sqlite3
//! (`*.db3`); a lone `.mcap` or `.db3` file opens too. Messages are kept as
//! the CDR bytes that went over the wire; [`cdr`] turns them into the
//! suite's message types and back, and [`definitions`] gives each type's
//! `ros2msg` schema and RIHS01 hash as a rosbag2 writer records them.
//!
//! Nothing here talks DDS: `scoop_ros::bag` plays and records over DDS on
//! top of this crate.

pub mod cdr;
pub mod definitions;
pub mod fuzz;
pub mod mcap_storage;
pub mod metadata;
pub mod qos;
pub mod reader;
pub mod sqlite_storage;
pub mod writer;

use std::path::{Path, PathBuf};

pub use qos::BagQos;
pub use reader::{Bag, BagMessage, TopicFilter};
pub use writer::BagWriter;

/// A topic of a bag: its ROS type and the QoS its publishers offered.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    /// `package/msg/Name`.
    pub type_name: String,
    /// `cdr` for every bag ROS 2 writes.
    pub serialization_format: String,
    /// What the recorded publishers offered (empty when the bag has none).
    pub offered_qos: Vec<BagQos>,
    /// RIHS01 hash of the type's description, where the bag records one.
    pub type_hash: Option<String>,
    pub message_count: u64,
}

/// What can go wrong with a bag; every case names the file, and where it
/// applies the topic and the record.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{}: {io}", path.display())]
    Io { path: PathBuf, io: std::io::Error },
    #[error("{}: not a bag: {reason}", path.display())]
    NotABag { path: PathBuf, reason: String },
    #[error("{}: metadata: {reason}", path.display())]
    Metadata { path: PathBuf, reason: String },
    #[error("{}: corrupt or truncated after {records} records: {reason}", path.display())]
    Corrupt {
        path: PathBuf,
        /// Records (messages) read before the damage.
        records: u64,
        reason: String,
    },
    #[error("{}: topic {topic}: {reason}", path.display())]
    Topic {
        path: PathBuf,
        topic: String,
        reason: String,
    },
    #[error("{}: topic {topic}, message {index}: {reason}", path.display())]
    Message {
        path: PathBuf,
        topic: String,
        /// 0-based, counted on that topic.
        index: u64,
        reason: String,
    },
    #[error("{}: topics not in the bag: {missing:?} (it has {available:?})", path.display())]
    MissingTopics {
        path: PathBuf,
        missing: Vec<String>,
        available: Vec<String>,
    },
    #[error("{}: writing: {reason}", path.display())]
    Write { path: PathBuf, reason: String },
}

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> BagError + '_ {
    move |io| BagError::Io {
        path: path.to_path_buf(),
        io,
    }
}
