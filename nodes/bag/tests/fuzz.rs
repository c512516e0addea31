//! A short fuzz pass (part of the test suite): mutations of the corpus in
//! tests/corpus/ (bags rosbags wrote, a bag of every type this crate
//! writes, the golden CDR of every message type, metadata.yaml files) and
//! raw bytes, through every reader (scoop_bag::fuzz). Each input must end
//! in a value or an error. SCOOP_FUZZ_CASES sets the cases per target
//! (scripts/fuzz-long.sh runs a million).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use scoop_bag::{cdr, fuzz, BagWriter};
use scoop_msgs::RosMessage;

fn cases(default: u32) -> u32 {
    std::env::var("SCOOP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

use scoop_bag::fuzz::InputCounter as Tried;

fn runner(cases: u32) -> TestRunner {
    TestRunner::new(Config {
        cases,
        // Deterministic: the same inputs every run (a failure is replayed
        // from proptest's own seed file next to this test).
        rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
        failure_persistence: None,
        ..Config::default()
    })
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

fn read(name: &str) -> Vec<u8> {
    std::fs::read(corpus_dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A bag of the default value of every topic type, written by this crate.
fn own_bag() -> &'static Vec<u8> {
    static BAG: OnceLock<Vec<u8>> = OnceLock::new();
    BAG.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("scoop_fuzz_own_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut writer = BagWriter::create(&dir).unwrap();
        let mut t = 1u64;
        macro_rules! put {
            ($ty:ty) => {
                if <$ty as RosMessage>::INTERFACE == "msg" {
                    let name = <$ty as RosMessage>::ros_type_name();
                    let id = writer
                        .add_topic(
                            &format!("/t/{}", <$ty as RosMessage>::NAME),
                            &name,
                            &[scoop_bag::qos::DEFAULT_QOS],
                        )
                        .unwrap();
                    t += 1;
                    writer
                        .write(id, t, &cdr::encode(&<$ty>::default()))
                        .unwrap();
                }
            };
        }
        scoop_msgs::for_each_message_type!(put);
        let meta = writer.finish().unwrap();
        let bytes = std::fs::read(dir.join(&meta.relative_file_paths[0])).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    })
}

/// The golden CDR of every message type (msgs/tests/golden).
fn golden_cdr() -> &'static Vec<Vec<u8>> {
    static CDR: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    CDR.get_or_init(|| {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../msgs/tests/golden/cdr_golden.json");
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        doc["cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                let hex = c["cdr_hex"].as_str().unwrap();
                (0..hex.len() / 2)
                    .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                    .collect()
            })
            .collect()
    })
}

/// Edits that damage a file the way storage, transfers and bugs do.
#[derive(Clone, Debug)]
enum Edit {
    Truncate(prop::sample::Index),
    Flip(prop::sample::Index, u8),
    Overwrite(prop::sample::Index, u32),
    Delete(prop::sample::Index, usize),
    Insert(prop::sample::Index, Vec<u8>),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<prop::sample::Index>().prop_map(Edit::Truncate),
        (any::<prop::sample::Index>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<prop::sample::Index>(), any::<u32>()).prop_map(|(i, v)| Edit::Overwrite(i, v)),
        (any::<prop::sample::Index>(), 1usize..64).prop_map(|(i, n)| Edit::Delete(i, n)),
        (
            any::<prop::sample::Index>(),
            prop::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, b)| Edit::Insert(i, b)),
    ]
}

fn apply(mut data: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        if data.is_empty() {
            break;
        }
        match e {
            Edit::Truncate(i) => data.truncate(i.index(data.len())),
            Edit::Flip(i, b) => {
                let at = i.index(data.len());
                data[at] ^= b;
            }
            Edit::Overwrite(i, v) => {
                let at = i.index(data.len());
                for (k, b) in v.to_le_bytes().iter().enumerate() {
                    if let Some(d) = data.get_mut(at + k) {
                        *d = *b;
                    }
                }
            }
            Edit::Delete(i, n) => {
                let at = i.index(data.len());
                let end = (at + n).min(data.len());
                data.drain(at..end);
            }
            Edit::Insert(i, bytes) => {
                let at = i.index(data.len());
                data.splice(at..at, bytes.iter().copied());
            }
        }
    }
    data
}

fn damaged(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    (
        prop::sample::select(seeds),
        prop::collection::vec(edit(), 1..4),
    )
        .prop_map(|(s, e)| apply(s, &e))
}

#[test]
fn cdr_of_every_type_never_panics() {
    let n = cases(3000);
    let seeds = golden_cdr().clone();
    assert!(seeds.len() >= 90, "{} golden samples", seeds.len());
    // Undamaged, every golden sample decodes as at least its own type.
    for s in &seeds {
        assert!(fuzz::cdr_every_type(s) >= 1);
    }
    let tried = Tried::new("cdr");
    runner(n)
        .run(&damaged(seeds), |data| {
            tried.one();
            fuzz::cdr_every_type(&data);
            Ok(())
        })
        .unwrap();
    runner(n)
        .run(&prop::collection::vec(any::<u8>(), 0..256), |data| {
            tried.one();
            fuzz::cdr_every_type(&data);
            Ok(())
        })
        .unwrap();
}

#[test]
fn mcap_files_never_panic() {
    let seeds = vec![read("camera_rosbags.mcap"), own_bag().clone()];
    let tried = Tried::new("mcap");
    runner(cases(1500))
        .run(&damaged(seeds), |data| {
            tried.one();
            fuzz::mcap_bytes(&data);
            Ok(())
        })
        .unwrap();
}

#[test]
fn bag_files_and_metadata_never_panic() {
    let dir = std::env::temp_dir().join(format!("scoop_fuzz_files_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sqlite = dir.join("fuzz.db3");
    let tried = Tried::new("sqlite3");
    runner(cases(300) / 2)
        .run(&damaged(vec![read("camera_rosbags.db3")]), |data| {
            tried.one();
            fuzz::bag_file(&sqlite, &data);
            Ok(())
        })
        .unwrap();
    let texts: Vec<Vec<u8>> = vec![
        read("camera_rosbags_mcap.metadata.yaml"),
        read("camera_rosbags_sqlite3.metadata.yaml"),
    ];
    drop(tried);
    let tried = Tried::new("metadata");
    runner(cases(1500))
        .run(&damaged(texts), |data| {
            tried.one();
            fuzz::metadata_text(&String::from_utf8_lossy(&data));
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
