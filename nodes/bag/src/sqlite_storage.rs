//! sqlite3 storage, rosbag2's format before Jazzy made MCAP the default:
//! a `topics` table (name, type, serialization format, offered QoS as
//! YAML, and from version 9 the type hash) and a `messages` table of
//! (topic id, timestamp, CDR bytes). Read only: the suite records MCAP.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::Path;

use rusqlite::{Connection, OpenFlags};

use crate::qos::parse_profiles;
use crate::reader::{BagMessage, TopicFilter};
use crate::{BagError, TopicInfo};

fn open(path: &Path) -> Result<Connection, BagError> {
    let db = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| not_a_bag(path, e))?;
    // sqlite opens lazily: a file that is not a database fails here.
    let tables: Vec<String> = db
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
        .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
        .map_err(|e| not_a_bag(path, e))?;
    for needed in ["topics", "messages"] {
        if !tables.iter().any(|t| t == needed) {
            return Err(BagError::NotABag {
                path: path.to_path_buf(),
                reason: format!("sqlite3 database without a `{needed}` table (has {tables:?})"),
            });
        }
    }
    Ok(db)
}

fn not_a_bag(path: &Path, e: rusqlite::Error) -> BagError {
    BagError::NotABag {
        path: path.to_path_buf(),
        reason: format!("sqlite3: {e}"),
    }
}

fn corrupt(path: &Path, records: u64, e: impl ToString) -> BagError {
    BagError::Corrupt {
        path: path.to_path_buf(),
        records,
        reason: format!("sqlite3: {}", e.to_string()),
    }
}

struct TopicRow {
    id: i64,
    info: TopicInfo,
}

fn topic_rows(path: &Path, db: &Connection) -> Result<Vec<TopicRow>, BagError> {
    let has_hash = db
        .prepare("SELECT type_description_hash FROM topics LIMIT 0")
        .is_ok();
    let sql = if has_hash {
        "SELECT id, name, type, serialization_format, offered_qos_profiles, type_description_hash FROM topics ORDER BY id"
    } else {
        "SELECT id, name, type, serialization_format, offered_qos_profiles, '' FROM topics ORDER BY id"
    };
    let mut stmt = db.prepare(sql).map_err(|e| corrupt(path, 0, e))?;
    // id, name, type, serialization format, offered QoS, type hash.
    type Row = (i64, String, String, String, Option<String>, Option<String>);
    let rows: Vec<Row> = stmt
        .query_map([], |r| {
            Ok((
                r.get(0)?,
                r.get(1)?,
                r.get(2)?,
                r.get(3)?,
                r.get(4)?,
                r.get(5)?,
            ))
        })
        .and_then(|rows| rows.collect())
        .map_err(|e| corrupt(path, 0, e))?;
    let mut counts: HashMap<i64, u64> = HashMap::new();
    let mut count = db
        .prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")
        .map_err(|e| corrupt(path, 0, e))?;
    for row in count
        .query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, i64>(1)?)))
        .map_err(|e| corrupt(path, 0, e))?
    {
        let (id, n) = row.map_err(|e| corrupt(path, 0, e))?;
        counts.insert(id, n.max(0) as u64);
    }
    rows.into_iter()
        .map(|(id, name, type_name, format, qos, hash)| {
            let offered_qos =
                parse_profiles(qos.as_deref().unwrap_or("")).map_err(|reason| BagError::Topic {
                    path: path.to_path_buf(),
                    topic: name.clone(),
                    reason,
                })?;
            Ok(TopicRow {
                id,
                info: TopicInfo {
                    message_count: counts.get(&id).copied().unwrap_or(0),
                    name,
                    type_name,
                    serialization_format: format,
                    offered_qos,
                    type_hash: hash.filter(|h| !h.is_empty()),
                },
            })
        })
        .collect()
}

pub(crate) fn topics(path: &Path) -> Result<Vec<TopicInfo>, BagError> {
    let db = open(path)?;
    Ok(topic_rows(path, &db)?.into_iter().map(|t| t.info).collect())
}

/// The `message_definitions` table of version 9 bags (type -> encoding, text).
pub(crate) fn schemas(path: &Path) -> Result<HashMap<String, (String, String)>, BagError> {
    let db = open(path)?;
    let mut out = HashMap::new();
    let Ok(mut stmt) = db.prepare(
        "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
    ) else {
        return Ok(out);
    };
    let rows = stmt
        .query_map([], |r| {
            Ok((
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
            ))
        })
        .map_err(|e| corrupt(path, 0, e))?;
    for row in rows {
        let (name, encoding, text) = row.map_err(|e| corrupt(path, 0, e))?;
        out.insert(name, (encoding, text));
    }
    Ok(out)
}

/// Every message on a topic `filter` takes, in timestamp order.
pub(crate) fn for_each(
    path: &Path,
    filter: &TopicFilter,
    f: &mut dyn FnMut(BagMessage<'_>) -> ControlFlow<()>,
) -> Result<u64, BagError> {
    let db = open(path)?;
    let topics: HashMap<i64, TopicInfo> = topic_rows(path, &db)?
        .into_iter()
        .map(|t| (t.id, t.info))
        .collect();
    let mut stmt = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(|e| corrupt(path, 0, e))?;
    let mut rows = stmt.query([]).map_err(|e| corrupt(path, 0, e))?;
    let (mut read, mut passed) = (0u64, 0u64);
    let mut per_topic: HashMap<i64, u64> = HashMap::new();
    while let Some(row) = rows.next().map_err(|e| corrupt(path, read, e))? {
        let topic_id: i64 = row.get(0).map_err(|e| corrupt(path, read, e))?;
        let stamp: i64 = row.get(1).map_err(|e| corrupt(path, read, e))?;
        let data = row
            .get_ref(2)
            .and_then(|v| Ok(v.as_blob()?))
            .map_err(|e| corrupt(path, read, e))?;
        read += 1;
        let topic = topics.get(&topic_id).ok_or_else(|| {
            corrupt(
                path,
                read - 1,
                format!("a message of topic id {topic_id}, which the topics table lacks"),
            )
        })?;
        let index = per_topic.entry(topic_id).or_insert(0);
        let this = *index;
        *index += 1;
        if !filter.takes(&topic.name) {
            continue;
        }
        passed += 1;
        let stamp = stamp.max(0) as u64;
        if f(BagMessage {
            topic: &topic.name,
            type_name: &topic.type_name,
            index: this,
            log_time_ns: stamp,
            publish_time_ns: stamp,
            data,
        })
        .is_break()
        {
            break;
        }
    }
    Ok(passed)
}
