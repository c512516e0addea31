//! Every message type against golden CDR bytes from an independent serializer
//! (`rosbags`, see msgs/scripts/make_cdr_goldens.py): our encoding must equal
//! the golden bytes, and decoding the golden bytes must give the same value.

use std::collections::BTreeMap;

use byteorder::LittleEndian;
use cdr_encoding::{from_bytes, to_vec};
use scoop_msgs::RosMessage;
use serde_json::Value;

/// The 4-byte encapsulation header of little-endian plain CDR (XCDR1).
const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

struct Golden {
    value: Value,
    cdr: Vec<u8>,
}

fn load_goldens() -> BTreeMap<String, Vec<Golden>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/cdr_golden.json");
    let text = std::fs::read_to_string(path).expect("golden file is part of the repo");
    let doc: Value = serde_json::from_str(&text).expect("golden file is JSON");
    let mut by_type: BTreeMap<String, Vec<Golden>> = BTreeMap::new();
    for case in doc["cases"].as_array().expect("cases array") {
        let cdr = hex::decode(case["cdr_hex"].as_str().expect("cdr_hex")).expect("hex");
        by_type
            .entry(case["type"].as_str().expect("type").to_string())
            .or_default()
            .push(Golden {
                value: case["value"].clone(),
                cdr,
            });
    }
    by_type
}

fn check<T: RosMessage>(goldens: &BTreeMap<String, Vec<Golden>>, failures: &mut Vec<String>) {
    let name = T::ros_type_name();
    let Some(cases) = goldens.get(&name) else {
        failures.push(format!(
            "{name}: no golden case (rerun make_cdr_goldens.py)"
        ));
        return;
    };
    for (i, golden) in cases.iter().enumerate() {
        let expected: T = match serde_json::from_value(golden.value.clone()) {
            Ok(v) => v,
            Err(e) => {
                failures.push(format!(
                    "{name}[{i}]: sample does not fit the Rust type: {e}"
                ));
                continue;
            }
        };
        if golden.cdr[..4] != CDR_LE_HEADER {
            failures.push(format!("{name}[{i}]: golden is not little-endian CDR"));
            continue;
        }
        let body = &golden.cdr[4..];
        let ours = to_vec::<T, LittleEndian>(&expected).expect("serializes");
        if ours != body {
            failures.push(format!(
                "{name}[{i}]: encoding differs\n  ours:   {}\n  golden: {}",
                hex::encode(&ours),
                hex::encode(body)
            ));
        }
        match from_bytes::<T, LittleEndian>(body) {
            Ok((decoded, _)) if decoded == expected => {}
            Ok((decoded, _)) => failures.push(format!(
                "{name}[{i}]: decoded value differs\n  decoded:  {decoded:?}\n  expected: {expected:?}"
            )),
            Err(e) => failures.push(format!("{name}[{i}]: golden bytes do not decode: {e}")),
        }
    }
}

#[test]
fn every_message_type_matches_independent_cdr() {
    let goldens = load_goldens();
    let mut failures = Vec::new();
    let mut checked = Vec::new();
    macro_rules! check_type {
        ($ty:ty) => {
            check::<$ty>(&goldens, &mut failures);
            checked.push(<$ty as RosMessage>::ros_type_name());
        };
    }
    scoop_msgs::for_each_message_type!(check_type);
    // A golden for a type the crate lost is as wrong as a type without golden.
    for name in goldens.keys() {
        if !checked.contains(name) {
            failures.push(format!(
                "{name}: golden exists but the crate has no such type"
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} problems:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(
        checked.len(),
        49,
        "type count changed: update this test and the goldens"
    );
}
