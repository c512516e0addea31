//! The QoS a bag records for each topic (`offered_qos_profiles`): what
//! the recorded publishers offered, as rosbag2 writes it (version 9: names
//! such as `reliable`; version 8 and older: rmw's enum numbers).

use serde_yaml_ng::{Mapping, Value};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reliability {
    Reliable,
    BestEffort,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    Volatile,
    TransientLocal,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum History {
    KeepLast(u32),
    KeepAll,
}

/// One offered profile; what a player needs to publish as the recording
/// did (deadlines, lifespans and liveliness are written as unset).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BagQos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub history: History,
}

impl BagQos {
    pub const fn new(reliability: Reliability, durability: Durability, history: History) -> Self {
        Self {
            reliability,
            durability,
            history,
        }
    }

    /// The profile a player offers for topics recorded with `offered`:
    /// rosbag2's rule, reliable and transient-local only when every
    /// recorded publisher was, so that every recorded subscriber matches.
    pub fn for_playback(offered: &[BagQos], depth: u32) -> Option<BagQos> {
        let first = offered.first()?;
        let all = |f: &dyn Fn(&BagQos) -> bool| offered.iter().all(f);
        Some(BagQos {
            reliability: if all(&|q| q.reliability == Reliability::Reliable) {
                Reliability::Reliable
            } else {
                Reliability::BestEffort
            },
            durability: if all(&|q| q.durability == Durability::TransientLocal) {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            },
            history: match first.history {
                History::KeepAll => History::KeepAll,
                History::KeepLast(n) => History::KeepLast(n.max(depth)),
            },
        })
    }
}

/// What rclcpp offers by default: reliable, volatile, keep last 10.
pub const DEFAULT_QOS: BagQos = BagQos::new(
    Reliability::Reliable,
    Durability::Volatile,
    History::KeepLast(10),
);

/// Profiles from the YAML a bag stores (a list of mappings; an empty
/// string is none).
pub fn parse_profiles(yaml: &str) -> Result<Vec<BagQos>, String> {
    if yaml.trim().is_empty() {
        return Ok(vec![]);
    }
    let value: Value =
        serde_yaml_ng::from_str(yaml).map_err(|e| format!("offered_qos_profiles: {e}"))?;
    match value {
        // A string holding a string is no list (and would recurse).
        Value::String(s) => Err(format!(
            "offered_qos_profiles: a list expected, found {s:?}"
        )),
        v => parse_profile_list(&v),
    }
}

/// The same from a YAML value already parsed (metadata.yaml version 9
/// keeps the list inline; older versions keep a YAML string).
pub fn parse_profile_list(value: &Value) -> Result<Vec<BagQos>, String> {
    match value {
        Value::String(s) => parse_profiles(s),
        Value::Null => Ok(vec![]),
        Value::Sequence(items) => items
            .iter()
            .enumerate()
            .map(|(i, v)| parse_one(i, v))
            .collect(),
        other => Err(format!(
            "offered_qos_profiles: a list expected, found {other:?}"
        )),
    }
}

fn parse_one(i: usize, v: &Value) -> Result<BagQos, String> {
    let field = |name: &str| v.get(name);
    // rmw's enum numbers (version <= 8) or their lower-case names (9).
    let choice = |name: &str, options: &[(u64, &str)]| -> Result<u64, String> {
        let bad = || format!("offered_qos_profiles[{i}].{name}: {:?}", field(name));
        match field(name) {
            Some(Value::Number(n)) => n.as_u64().ok_or_else(bad),
            Some(Value::String(s)) => options
                .iter()
                .find(|(_, o)| o.eq_ignore_ascii_case(s))
                .map(|(n, _)| *n)
                .ok_or_else(bad),
            _ => Err(bad()),
        }
    };
    let reliability = match choice(
        "reliability",
        &[(0, "system_default"), (1, "reliable"), (2, "best_effort")],
    )? {
        2 => Reliability::BestEffort,
        _ => Reliability::Reliable,
    };
    let durability = match choice(
        "durability",
        &[
            (0, "system_default"),
            (1, "transient_local"),
            (2, "volatile"),
        ],
    )? {
        1 => Durability::TransientLocal,
        _ => Durability::Volatile,
    };
    let depth = field("depth").and_then(Value::as_u64).unwrap_or(0) as u32;
    let history = match choice(
        "history",
        &[(0, "system_default"), (1, "keep_last"), (2, "keep_all")],
    )? {
        2 => History::KeepAll,
        _ => History::KeepLast(depth.max(1)),
    };
    Ok(BagQos {
        reliability,
        durability,
        history,
    })
}

/// Profiles as YAML for a bag of `version` (9: names; else numbers).
pub fn dump_profiles(profiles: &[BagQos], version: u32) -> Value {
    let infinite = || {
        let mut m = Mapping::new();
        m.insert("sec".into(), 9_223_372_036u64.into());
        m.insert("nsec".into(), 854_775_807u64.into());
        Value::Mapping(m)
    };
    let named = version >= 9;
    let pick = |n: u64, name: &str| -> Value {
        if named {
            name.into()
        } else {
            n.into()
        }
    };
    Value::Sequence(
        profiles
            .iter()
            .map(|q| {
                let (history, depth) = match q.history {
                    History::KeepLast(n) => (pick(1, "keep_last"), n),
                    History::KeepAll => (pick(2, "keep_all"), 0),
                };
                let mut m = Mapping::new();
                m.insert("history".into(), history);
                m.insert("depth".into(), depth.into());
                m.insert(
                    "reliability".into(),
                    match q.reliability {
                        Reliability::Reliable => pick(1, "reliable"),
                        Reliability::BestEffort => pick(2, "best_effort"),
                    },
                );
                m.insert(
                    "durability".into(),
                    match q.durability {
                        Durability::TransientLocal => pick(1, "transient_local"),
                        Durability::Volatile => pick(2, "volatile"),
                    },
                );
                m.insert("deadline".into(), infinite());
                m.insert("lifespan".into(), infinite());
                m.insert("liveliness".into(), pick(1, "automatic"));
                m.insert("liveliness_lease_duration".into(), infinite());
                m.insert("avoid_ros_namespace_conventions".into(), false.into());
                Value::Mapping(m)
            })
            .collect(),
    )
}

/// The same as the YAML text MCAP channel metadata and sqlite3 topics keep.
pub fn dump_profiles_text(profiles: &[BagQos], version: u32) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    serde_yaml_ng::to_string(&dump_profiles(profiles, version))
        .map(|s| s.trim_end().to_string())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_versions_round_trip() {
        let qos = [
            BagQos::new(
                Reliability::Reliable,
                Durability::TransientLocal,
                History::KeepLast(1),
            ),
            BagQos::new(
                Reliability::BestEffort,
                Durability::Volatile,
                History::KeepAll,
            ),
        ];
        for version in [8, 9] {
            let text = dump_profiles_text(&qos, version);
            assert_eq!(parse_profiles(&text).unwrap(), qos, "v{version}: {text}");
        }
        assert!(dump_profiles_text(&qos, 9).contains("transient_local"));
        assert_eq!(parse_profiles("").unwrap(), vec![]);
        let bad = parse_profiles("- {history: 1, depth: 1, reliability: sometimes, durability: 2}");
        assert!(bad.unwrap_err().contains("reliability"));
        // Found by the fuzz pass: a plain word recursed without end.
        assert!(parse_profiles("reliable")
            .unwrap_err()
            .contains("a list expected"));
    }

    #[test]
    fn playback_offers_what_every_recorded_publisher_did() {
        let latched = BagQos::new(
            Reliability::Reliable,
            Durability::TransientLocal,
            History::KeepLast(1),
        );
        let sensor = BagQos::new(
            Reliability::BestEffort,
            Durability::Volatile,
            History::KeepLast(5),
        );
        assert_eq!(
            BagQos::for_playback(&[latched], 10).unwrap().history,
            History::KeepLast(10)
        );
        let mixed = BagQos::for_playback(&[latched, sensor], 1).unwrap();
        assert_eq!(
            (mixed.reliability, mixed.durability),
            (Reliability::BestEffort, Durability::Volatile)
        );
        assert_eq!(BagQos::for_playback(&[], 1), None);
    }
}
