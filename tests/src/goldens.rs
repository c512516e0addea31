//! The golden samples of msgs/tests/golden/cdr_golden.json (two per
//! message type, from rosbags): the values every wire test sends, as JSON
//! for the Python peers and as our types.

use std::collections::BTreeMap;

use scoop_msgs::RosMessage;
use serde_json::Value;

use crate::repo_root;

/// The golden samples by ROS type name (`pkg/msg/Name`, `pkg/srv/Name_Request`, ...), two per type.
/// Read once per test binary.
pub fn golden_values() -> &'static BTreeMap<String, Vec<Value>> {
    static GOLDENS: std::sync::OnceLock<BTreeMap<String, Vec<Value>>> = std::sync::OnceLock::new();
    GOLDENS.get_or_init(|| {
        let path = repo_root().join("msgs/tests/golden/cdr_golden.json");
        let text = std::fs::read_to_string(&path).expect("golden file is part of the repo");
        let doc: Value = serde_json::from_str(&text).expect("golden file is JSON");
        let mut out: BTreeMap<String, Vec<Value>> = BTreeMap::new();
        for case in doc["cases"].as_array().expect("cases array") {
            out.entry(case["type"].as_str().expect("type").to_string())
                .or_default()
                .push(case["value"].clone());
        }
        out
    })
}

/// The golden samples of `T`: the JSON the peer builds its message from,
/// and the value our side builds.
pub fn goldens_of<T: RosMessage + serde::de::DeserializeOwned>() -> Vec<(Value, T)> {
    let name = T::ros_type_name();
    golden_values()
        .get(&name)
        .unwrap_or_else(|| panic!("no golden samples of {name}"))
        .iter()
        .cloned()
        .map(|v| {
            let typed = serde_json::from_value(v.clone())
                .unwrap_or_else(|e| panic!("golden {name} does not fit the Rust type: {e}"));
            (v, typed)
        })
        .collect()
}

/// A JSON value the peer printed, read as `T`.
pub fn decode<T: serde::de::DeserializeOwned>(value: &Value) -> T {
    serde_json::from_value(value.clone())
        .unwrap_or_else(|e| panic!("the peer's {value} does not decode: {e}"))
}

/// The golden samples of `T` as our values.
pub fn golden_samples<T: RosMessage + serde::de::DeserializeOwned>() -> Vec<T> {
    goldens_of::<T>().into_iter().map(|(_, t)| t).collect()
}
