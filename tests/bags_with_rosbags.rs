//! rosbag2 bags between this suite and an independent implementation
//! (`rosbags`, tests/peers/bag_peer.py): bags it writes (MCAP and sqlite3;
//! rgb8 and bgr8 colour; 16UC1 and 32FC1 depth) read here message for
//! message, and a bag written here read there with the types taken from
//! the bag's own schemas, their hashes checked and every message decoded.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;

use scoop_bag::qos::{Durability, History, Reliability, DEFAULT_QOS};
use scoop_bag::{cdr, Bag, BagWriter, TopicFilter};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_msgs::RosMessage;
use scoop_ros::names::topics;
use scoop_system_tests as support;
use serde_json::Value;
use sha2::{Digest, Sha256};

fn peer(args: &[&str]) -> Vec<Value> {
    let out = Command::new(support::peer_python())
        .arg(support::repo_root().join("tests/peers/bag_peer.py"))
        .args(args)
        .output()
        .expect("the peers' Python runs (scripts/setup.sh)");
    assert!(
        out.status.success(),
        "bag_peer.py {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoop_bags_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn sha(data: &[u8]) -> String {
    hex::encode(Sha256::digest(data))
}

fn decode<T: RosMessage>(data: &[u8]) -> T {
    cdr::decode::<T>(data).unwrap_or_else(|e| panic!("{}: {e}", T::ros_type_name()))
}

#[test]
fn bags_rosbags_writes_read_here_frame_for_frame() {
    for (storage, colour, depth) in [
        ("mcap", "rgb8", "32FC1"),
        ("sqlite3", "bgr8", "16UC1"),
        ("mcap", "bgr8", "16UC1"),
        ("sqlite3", "rgb8", "32FC1"),
    ] {
        let case = format!("{storage} {colour} {depth}");
        let dir = scratch(&format!("{storage}_{colour}_{depth}"));
        let written = peer(&[
            "write-camera",
            "--out",
            dir.to_str().unwrap(),
            "--storage",
            storage,
            "--colour",
            colour,
            "--depth",
            depth,
            "--frames",
            "3",
        ]);
        let bag = Bag::open(&dir).unwrap_or_else(|e| panic!("{case}: {e}"));
        let counts: BTreeMap<&str, u64> = bag
            .topics()
            .iter()
            .map(|t| (t.name.as_str(), t.message_count))
            .collect();
        assert_eq!(
            counts,
            BTreeMap::from([
                (topics::COLOR_IMAGE, 3),
                (topics::DEPTH_IMAGE, 3),
                (topics::COLOR_CAMERA_INFO, 3),
                (topics::TF_STATIC, 1)
            ]),
            "{case}"
        );
        let latched = &bag.topic(topics::TF_STATIC).unwrap().offered_qos;
        assert_eq!(
            (
                latched[0].reliability,
                latched[0].durability,
                latched[0].history
            ),
            (
                Reliability::Reliable,
                Durability::TransientLocal,
                History::KeepLast(1)
            ),
            "{case}"
        );
        assert_eq!(
            bag.topic(topics::COLOR_IMAGE).unwrap().offered_qos[0].reliability,
            Reliability::BestEffort
        );
        for t in bag.topics() {
            bag.check_schema(&t.name)
                .unwrap_or_else(|e| panic!("{case}: {e}"));
        }
        let mut read = vec![];
        let (mut colours, mut depths, mut infos) = (vec![], vec![], vec![]);
        bag.for_each(&TopicFilter::All, |m| {
            read.push((m.topic.to_string(), m.log_time_ns, sha(m.data)));
            match m.topic {
                t if t == topics::COLOR_IMAGE => colours.push(decode::<Image>(m.data)),
                t if t == topics::DEPTH_IMAGE => depths.push(decode::<Image>(m.data)),
                t if t == topics::COLOR_CAMERA_INFO => infos.push(decode::<CameraInfo>(m.data)),
                _ => {
                    let tf = decode::<TfMessage>(m.data);
                    assert_eq!(
                        tf.transforms[0].child_frame_id,
                        "camera_color_optical_frame"
                    );
                }
            }
            ControlFlow::Continue(())
        })
        .unwrap();
        let expected: Vec<(String, u64, String)> = written
            .iter()
            .map(|w| {
                (
                    w["topic"].as_str().unwrap().to_string(),
                    w["timestamp"].as_u64().unwrap(),
                    w["sha256"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        assert_eq!(
            read, expected,
            "{case}: every message, in order, byte for byte"
        );
        // The frames as the perception node takes them: the pattern of
        // bag_peer.py (depth 950 - u/4 mm; colour (2u + 3v + 40c + seq) % 200 + 20 in BGR).
        for seq in 0..3 {
            let frame =
                scoop_ros::camera::frame_from_messages(&colours[seq], &depths[seq], &infos[seq])
                    .unwrap_or_else(|e| panic!("{case}: {e}"));
            let (u, v) = (37usize, 11usize);
            let at = (v * 160 + u) * 3;
            let bgr = |c: usize| ((2 * u + 3 * v + 40 * c + seq) % 200 + 20) as u8;
            assert_eq!(
                &frame.rgb[at..at + 3],
                &[bgr(2), bgr(1), bgr(0)],
                "{case}: colour in RGB order"
            );
            let want = (950 - u / 4) as f32 / 1000.0;
            assert!(
                (frame.depth[v * 160 + u] - want).abs() < 1e-6,
                "{case}: depth {}",
                frame.depth[v * 160 + u]
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Every topic type of the suite (two golden samples each) in a bag
/// written here, read back by rosbags: types from the bag's schemas, hashes
/// checked, every message decoded and serialized again to the same bytes.
#[test]
fn a_bag_written_here_reads_in_rosbags_message_for_message() {
    let dir = scratch("written_here");
    let mut writer = BagWriter::create(&dir).unwrap();
    let mut wrote: Vec<(String, String, u64, String)> = vec![];
    let mut t = 1_700_000_000_000_000_000u64;
    macro_rules! write_goldens {
        ($ty:ty) => {
            if <$ty as RosMessage>::INTERFACE == "msg" {
                let name = <$ty as RosMessage>::ros_type_name();
                let topic = format!("/golden/{}", name.replace("/msg/", "/"));
                let id = writer.add_topic(&topic, &name, &[DEFAULT_QOS]).unwrap();
                for sample in support::goldens::golden_samples::<$ty>() {
                    let data = cdr::encode(&sample);
                    t += 1_000_000;
                    writer.write(id, t, &data).unwrap();
                    wrote.push((topic.clone(), name.clone(), t, sha(&data)));
                }
            }
        };
    }
    scoop_msgs::for_each_message_type!(write_goldens);
    let metadata = writer.finish().unwrap();
    assert_eq!(metadata.message_count as usize, wrote.len());
    assert_eq!(metadata.topics.len(), 37);

    let lines = peer(&["read", "--bag", dir.to_str().unwrap()]);
    assert_eq!(lines.last(), Some(&serde_json::json!({"done": true})));
    let connections: Vec<&Value> = lines
        .iter()
        .filter(|l| l.get("connection").is_some())
        .collect();
    assert_eq!(connections.len(), 37);
    for c in &connections {
        assert_eq!(c["count"], 2, "{c}");
        assert_eq!(c["qos"][0]["reliability"], "reliable", "{c}");
    }
    let mut read: Vec<(String, String, u64, String)> = vec![];
    for l in lines.iter().filter(|l| l.get("topic").is_some()) {
        assert_eq!(
            l["sha256"], l["reserialized_sha256"],
            "rosbags decoded and re-encoded {l}"
        );
        read.push((
            l["topic"].as_str().unwrap().into(),
            l["type"].as_str().unwrap().into(),
            l["timestamp"].as_u64().unwrap(),
            l["sha256"].as_str().unwrap().into(),
        ));
    }
    assert_eq!(read, wrote);

    // Foxglove's own readers (mcap + mcap_ros2, which parse the ros2msg
    // schemas as Foxglove does) decode every message to the same fields.
    let file = dir.join(&metadata.relative_file_paths[0]);
    let foxglove = peer(&["read-mcap", "--file", file.to_str().unwrap()]);
    assert_eq!(foxglove[0]["profile"], "ros2");
    assert_eq!(foxglove[0]["messages"], wrote.len());
    let decoded: Vec<&Value> = foxglove
        .iter()
        .filter(|l| l.get("schema").is_some())
        .collect();
    assert_eq!(decoded.len(), wrote.len());
    let by_rosbags: Vec<&Value> = lines.iter().filter(|l| l.get("topic").is_some()).collect();
    for (f, r) in decoded.iter().zip(&by_rosbags) {
        assert_eq!(
            (&f["topic"], &f["schema"], &f["encoding"]),
            (&r["topic"], &r["type"], &Value::from("ros2msg"))
        );
        assert_eq!(f["fields"], r["fields"], "{} decoded alike", f["topic"]);
    }

    // And here, as written.
    let bag = Bag::open(&dir).unwrap();
    let mut here = vec![];
    bag.for_each(&TopicFilter::All, |m| {
        here.push((
            m.topic.to_string(),
            m.type_name.to_string(),
            m.log_time_ns,
            sha(m.data),
        ));
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(here, wrote);
    let _ = std::fs::remove_dir_all(&dir);
    let _: &Path = &dir;
}
