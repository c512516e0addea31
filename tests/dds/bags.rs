//! Bags over DDS: a camera bag written by an independent writer (rosbags)
//! played by `scoop bag play` into the perception node, whose PatchBatch is
//! the one the perception library makes of the same frame read from the
//! bag; and `scoop bag record` recording the player's topics, read back.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Duration;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use scoop_bag::{cdr, Bag, TopicFilter};
use scoop_msgs::msg::PatchBatch;
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::srv::{CaptureObservation, CaptureObservationRequest};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::names::{services, topics};
use scoop_ros::{DiscoveryRange, RosEnvironment, SuiteNode};
use scoop_system_tests as support;

fn env(domain: u16) -> RosEnvironment {
    RosEnvironment {
        domain_id: domain,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    }
}

fn camera_bag(name: &str, storage: &str, colour: &str, depth: &str, frames: usize) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoop_dds_bag_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(support::peer_python())
        .arg(support::repo_root().join("tests/peers/bag_peer.py"))
        .args([
            "write-camera",
            "--out",
            dir.to_str().unwrap(),
            "--storage",
            storage,
        ])
        .args([
            "--colour",
            colour,
            "--depth",
            depth,
            "--frames",
            &frames.to_string(),
        ])
        .output()
        .expect("the peers' Python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

/// `scoop <args>` as a process in `domain`.
fn scoop(domain: u16, args: &[&str]) -> support::ChildGuard {
    let child = std::process::Command::new(support::workspace_bin("scoop"))
        .current_dir(support::repo_root())
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env("RUST_LOG", "info,rustdds=error,ros2_client=error")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("start scoop");
    support::ChildGuard(child)
}

/// The frame of the bag stamped `stamp_ns`, and the camera pose of its
/// /tf_static, as perception takes them.
fn frame_in_bag(bag: &Path, stamp_ns: i64) -> (scoop_core::RgbdFrame, Isometry3<f64>) {
    let bag = Bag::open(bag).unwrap();
    let (mut colour, mut depth, mut info, mut pose) = (None, None, None, None);
    bag.for_each(&TopicFilter::All, |m| {
        let at = |h: &scoop_msgs::std_msgs::Header| h.stamp.as_nanos() == stamp_ns;
        match m.topic {
            t if t == topics::COLOR_IMAGE => {
                let i: Image = cdr::decode(m.data).unwrap();
                if at(&i.header) {
                    colour = Some(i);
                }
            }
            t if t == topics::DEPTH_IMAGE => {
                let i: Image = cdr::decode(m.data).unwrap();
                if at(&i.header) {
                    depth = Some(i);
                }
            }
            t if t == topics::COLOR_CAMERA_INFO => {
                let i: CameraInfo = cdr::decode(m.data).unwrap();
                if at(&i.header) {
                    info = Some(i);
                }
            }
            _ => {
                let tf: TfMessage = cdr::decode(m.data).unwrap();
                let t = &tf.transforms[0].transform;
                pose = Some(Isometry3::from_parts(
                    Translation3::new(t.translation.x, t.translation.y, t.translation.z),
                    UnitQuaternion::from_quaternion(Quaternion::new(
                        t.rotation.w,
                        t.rotation.x,
                        t.rotation.y,
                        t.rotation.z,
                    )),
                ));
            }
        }
        ControlFlow::Continue(())
    })
    .unwrap();
    let frame = scoop_ros::camera::frame_from_messages(
        &colour.expect("the colour image"),
        &depth.expect("the depth image"),
        &info.expect("the camera info"),
    )
    .unwrap();
    (frame, pose.expect("/tf_static"))
}

/// rgb8 + 32FC1 from MCAP, then bgr8 + 16UC1 from sqlite3, each played
/// (with /clock, the perception node on use_sim_time) while the node
/// captures: the node's patches equal the library's of the bag's frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_played_bag_feeds_the_perception_node() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    for (case, (storage, colour, depth)) in
        [("mcap", "rgb8", "32FC1"), ("sqlite3", "bgr8", "16UC1")]
            .into_iter()
            .enumerate()
    {
        let domain = 97 - case as u16;
        let bag = camera_bag(storage, storage, colour, depth, 60);
        let _perception = support::spawn_node("scoop_perception_node", domain, ["--use-sim-time"]);
        let mut node = SuiteNode::new(&env(domain), "/test", "bag_check").unwrap();
        let capture = node
            .service_client::<CaptureObservation>(services::CAPTURE_OBSERVATION)
            .unwrap();
        let patches = support::Heard::<PatchBatch>::listen(&mut node, topics::PATCHES, 2);
        tokio::time::timeout(support::DELIVERY_TIMEOUT, node.wait_for_service(&capture))
            .await
            .expect("the perception node's service");
        let _player = scoop(
            domain,
            &[
                "bag",
                "play",
                bag.to_str().unwrap(),
                "--clock",
                "--delay",
                "1.5",
            ],
        );
        // Into the bag's 6 s of frames.
        tokio::time::sleep(Duration::from_secs(3)).await;
        let response = scoop_ros::runner::call(
            &node,
            &capture,
            CaptureObservationRequest::default(),
            support::DELIVERY_TIMEOUT,
            "capture",
        )
        .await
        .unwrap();
        assert!(response.success, "{storage}: {response:?}");
        let batch = patches
            .find(|b| b.observation_id == response.observation_id)
            .await
            .expect("the captured observation's PatchBatch");

        let (frame, pose) = frame_in_bag(&bag, response.stamp.as_nanos());
        let grid = support::shipped_grid();
        let expected = support::library_patch_batch(
            &frame,
            &pose,
            batch.header.clone(),
            response.observation_id,
        );
        assert_eq!(
            (batch.x.len(), batch.rows, batch.cols),
            (grid.patch_count(), expected.rows, expected.cols)
        );
        assert!(
            batch.data == expected.data,
            "{storage} {colour} {depth}: the node's patches differ from the library's"
        );
        let _ = std::fs::remove_dir_all(&bag);
    }
    // `node` and the children stop as they drop.
}
