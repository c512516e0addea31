//! The loop's nodes one at a time, fed by a test or an independent peer
//! as a camera driver or a misbehaving publisher would: each bad input is
//! skipped or refused with its reason and the node goes on; frames from a
//! real ROS 2 camera driver (rclpy) become the patches the perception
//! library makes of them.

use std::path::PathBuf;
use std::time::Duration;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use scoop_core::{ActionGrid, CameraIntrinsics};
use scoop_msgs::msg::{EpisodeStatus, PatchBatch, ScoopPredictions, ScoopResult};
use scoop_msgs::sensor_msgs::{CameraInfo, Image};
use scoop_msgs::srv::{
    CaptureObservation, CaptureObservationRequest, MeasureVolume, MeasureVolumeRequest,
};
use scoop_msgs::std_msgs::Header;
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_ros::names::{frames, services, topics};
use scoop_ros::{qos, DiscoveryRange, RosEnvironment, SuiteNode};
use scoop_system_tests as support;

fn test_grid() -> ActionGrid {
    support::shipped_grid()
}

/// A camera 1 m above the tray's centre looking straight down.
fn camera_over_the_tray() -> Isometry3<f64> {
    let down = Rotation3::from_matrix_unchecked(Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    Isometry3::from_parts(
        Translation3::new(0.45, 0.3, 1.0),
        UnitQuaternion::from_rotation_matrix(&down),
    )
}

/// Frame `seq` of rclpy_peer.py's camera driver, as its messages would
/// arrive (camera_pattern there: bgr8 colour varying with u, v and seq;
/// 16UC1 depth of a floor tilted along u), read by the suite's own
/// conversion.
fn camera_driver_frame(seq: u64) -> scoop_core::RgbdFrame {
    let (w, h) = (160u32, 120u32);
    let mut bgr = Vec::with_capacity((w * h * 3) as usize);
    let mut mm = Vec::with_capacity((w * h * 2) as usize);
    for v in 0..h as u64 {
        for u in 0..w as u64 {
            for c in 0..3u64 {
                bgr.push(((2 * u + 3 * v + 40 * c + seq) % 200 + 20) as u8);
            }
            mm.extend_from_slice(&(950 - (u / 4) as u16).to_le_bytes());
        }
    }
    let image = |encoding: &str, step: u32, data: Vec<u8>| Image {
        height: h,
        width: w,
        encoding: encoding.into(),
        step,
        data,
        ..Default::default()
    };
    let f = 150.0;
    let (cx, cy) = ((w - 1) as f64 / 2.0, (h - 1) as f64 / 2.0);
    let info = CameraInfo {
        height: h,
        width: w,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..Default::default()
    };
    scoop_ros::camera::frame_from_messages(
        &image("bgr8", w * 3, bgr),
        &image("16UC1", w * 2, mm),
        &info,
    )
    .expect("the driver's pattern is a good frame")
}

fn env(domain: u16) -> RosEnvironment {
    RosEnvironment {
        domain_id: domain,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    }
}

/// A folder with the shipped config, loop.yaml edited by `edit`.
fn config_dir(name: &str, edit: &[(&str, &str)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("scoop_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["scoop.yaml", "perception.yaml"] {
        std::fs::copy(support::repo_root().join("config").join(f), dir.join(f)).unwrap();
    }
    let mut loop_yaml =
        std::fs::read_to_string(support::repo_root().join("config/loop.yaml")).unwrap();
    for (from, to) in edit {
        assert!(loop_yaml.contains(from), "{from} in config/loop.yaml");
        loop_yaml = loop_yaml.replace(from, to);
    }
    std::fs::write(dir.join("loop.yaml"), loop_yaml).unwrap();
    dir
}

/// A camera driver (this test) publishing bad frames: the perception node
/// skips each with its reason, never crashes, and a capture that finds no
/// good frame says why; then a good frame is captured.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_perception_node_skips_bad_frames_and_says_why() {
    use scoop_core::RgbdFrame;
    use scoop_ros::camera::{frame_to_messages, DepthEncoding};

    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 97;
    // The node's configuration with a short capture timeout.
    let dir = config_dir(
        "perception_bad",
        &[("capture_timeout_s: 20.0", "capture_timeout_s: 3.0")],
    );
    let _perception = support::spawn_node(
        "scoop_perception_node",
        domain,
        ["--config-dir", dir.to_str().unwrap()],
    );

    let mut node = SuiteNode::new(&env(domain), "/test", "bad_camera").unwrap();
    let colors = node
        .publisher::<Image>(topics::COLOR_IMAGE, qos::default_qos())
        .unwrap();
    let depths = node
        .publisher::<Image>(topics::DEPTH_IMAGE, qos::default_qos())
        .unwrap();
    let infos = node
        .publisher::<CameraInfo>(topics::COLOR_CAMERA_INFO, qos::default_qos())
        .unwrap();
    let statics = node
        .publisher::<TfMessage>(topics::TF_STATIC, qos::latched_qos())
        .unwrap();
    let capture = node
        .service_client::<CaptureObservation>(services::CAPTURE_OBSERVATION)
        .unwrap();
    // A flat floor at 0.05 m.
    let pose = camera_over_the_tray();
    statics
        .async_publish(TfMessage {
            transforms: vec![scoop_ros::convert::transform_stamped(
                &pose,
                Header::new(scoop_msgs::builtin_interfaces::Time::now(), frames::TRAY),
                frames::CAMERA_COLOR_OPTICAL,
            )],
        })
        .await
        .unwrap();
    let k = CameraIntrinsics {
        width: 160,
        height: 120,
        fx: 150.0,
        fy: 150.0,
        cx: 79.5,
        cy: 59.5,
    };
    let frame = |depth: f32| RgbdFrame {
        intrinsics: k,
        rgb: vec![120; 160 * 120 * 3],
        depth: vec![depth; 160 * 120],
    };

    // Publishes `make()`'s frames at 10 Hz while a capture runs.
    async fn capture_during(
        node: &SuiteNode,
        capture: &ros2_client::service::Client<
            CaptureObservationRequest,
            scoop_msgs::srv::CaptureObservationResponse,
        >,
        publish: impl Fn(scoop_msgs::builtin_interfaces::Time) -> (Image, Image, CameraInfo),
        colors: &ros2_client::Publisher<Image>,
        depths: &ros2_client::Publisher<Image>,
        infos: &ros2_client::Publisher<CameraInfo>,
        complete: bool,
    ) -> scoop_msgs::srv::CaptureObservationResponse {
        let call = scoop_ros::runner::call(
            node,
            capture,
            CaptureObservationRequest {
                complete,
                ..Default::default()
            },
            support::DELIVERY_TIMEOUT,
            "capture",
        );
        futures::pin_mut!(call);
        loop {
            tokio::select! {
                r = &mut call => return r.unwrap(),
                _ = tokio::time::sleep(Duration::from_millis(100)) => {
                    let (c, d, i) = publish(scoop_msgs::builtin_interfaces::Time::now());
                    let _ = colors.async_publish(c).await;
                    let _ = depths.async_publish(d).await;
                    let _ = infos.async_publish(i).await;
                }
            }
        }
    }
    let messages = |f: RgbdFrame| {
        move |stamp| {
            let m = frame_to_messages(
                &f,
                Header::new(stamp, frames::CAMERA_COLOR_OPTICAL),
                DepthEncoding::Millimetres,
            );
            (m.color, m.depth, m.info)
        }
    };
    // No depth at all (a covered lens).
    let r = capture_during(
        &node,
        &capture,
        messages(frame(f32::NAN)),
        &colors,
        &depths,
        &infos,
        false,
    )
    .await;
    assert!(
        !r.success && r.message.contains("19200 of 19200 depth pixels"),
        "{r:?}"
    );
    // Depth of another size than the colour image.
    let mismatched = |stamp| {
        let m = frame_to_messages(
            &frame(0.95),
            Header::new(stamp, frames::CAMERA_COLOR_OPTICAL),
            DepthEncoding::Millimetres,
        );
        let mut depth = m.depth.clone();
        depth.width = 80;
        depth.step = 160;
        depth.data.truncate(80 * 120 * 2);
        (m.color, depth, m.info)
    };
    let r = capture_during(&node, &capture, mismatched, &colors, &depths, &infos, false).await;
    assert!(
        !r.success && r.message.contains("the last one skipped"),
        "{r:?}"
    );
    // A good frame: captured, every patch published; the same ground
    // again: a batch of no changed patches on top of it, unless every
    // patch is asked for.
    let patches = support::Heard::<PatchBatch>::listen(&mut node, topics::PATCHES, 4);
    let mut ids = vec![];
    for complete in [false, false, true] {
        let r = capture_during(
            &node,
            &capture,
            messages(frame(0.95)),
            &colors,
            &depths,
            &infos,
            complete,
        )
        .await;
        assert!(r.success && r.observation_id > 0, "{r:?}");
        ids.push(r.observation_id);
    }
    let batch = |id: u64| {
        let patches = &patches;
        async move {
            patches
                .find(|b| b.observation_id == id)
                .await
                .unwrap_or_else(|| panic!("the PatchBatch of observation {id}"))
        }
    };
    let (first, again, complete) = (
        batch(ids[0]).await,
        batch(ids[1]).await,
        batch(ids[2]).await,
    );
    let every = test_grid().patch_count();
    assert_eq!((first.base_observation_id, first.x.len()), (0, every));
    assert_eq!(
        (
            again.base_observation_id,
            again.patch_index.len(),
            again.data.len()
        ),
        (ids[0], 0, 0)
    );
    assert_eq!((complete.base_observation_id, complete.x.len()), (0, every));
    assert!(complete.data == first.data);
    drop((colors, depths, infos, statics, capture));
    node.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
}

/// A camera driver on the real Jazzy stack (rclpy, Fast DDS: bgr8 colour,
/// 16UC1 depth, camera_info, /tf_static, as realsense2_camera publishes
/// them) feeds the perception node: its PatchBatch is the one the
/// perception library makes of the same frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_rclpy_camera_driver_feeds_the_perception_node() {
    use scoop_ros::camera;

    support::require_private_network();
    // Best-effort frames lost here when other tests' nodes cropped on both
    // cores beside it (seen in a full run); the others hold the lock too.
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 99;
    let _perception = support::spawn_node("scoop_perception_node", domain, Vec::<String>::new());
    let mut driver =
        scoop_system_tests::rclpy::rclpy_peer(domain, &["camera-driver", "--seconds", "300"]);
    driver.expect("published").await;

    let mut node = SuiteNode::new(&env(domain), "/test", "camera_check").unwrap();
    let colors = node
        .subscription::<Image>(topics::COLOR_IMAGE, qos::sensor_data_qos())
        .unwrap();
    let depths = node
        .subscription::<Image>(topics::DEPTH_IMAGE, qos::sensor_data_qos())
        .unwrap();
    let infos = node
        .subscription::<CameraInfo>(topics::COLOR_CAMERA_INFO, qos::sensor_data_qos())
        .unwrap();
    let capture = node
        .service_client::<CaptureObservation>(services::CAPTURE_OBSERVATION)
        .unwrap();
    let patches = support::Heard::<PatchBatch>::listen(&mut node, topics::PATCHES, 2);
    // The frames the perception node may take, seen here too, until the
    // captured one (the stamp in the reply).
    let captured = std::sync::atomic::AtomicI64::new(i64::MAX);
    let frames = {
        let (colors, depths, infos, captured) = (&colors, &depths, &infos, &captured);
        async move {
            let mut seen = vec![];
            loop {
                let (c, d, i) = camera::next_frame(colors, depths, infos, 0).await;
                let stamp = c.header.stamp.as_nanos();
                seen.push((stamp, camera::frame_from_messages(&c, &d, &i).unwrap()));
                if seen.len() > 100 {
                    seen.remove(0);
                }
                if captured.load(std::sync::atomic::Ordering::SeqCst) <= stamp {
                    return seen;
                }
            }
        }
    };
    let call = async {
        tokio::time::sleep(Duration::from_secs(1)).await;
        let r = scoop_ros::runner::call(
            &node,
            &capture,
            CaptureObservationRequest::default(),
            support::DELIVERY_TIMEOUT,
            "capture",
        )
        .await
        .unwrap();
        captured.store(r.stamp.as_nanos(), std::sync::atomic::Ordering::SeqCst);
        r
    };
    let (seen, response) = tokio::time::timeout(support::DELIVERY_TIMEOUT * 2, async {
        tokio::join!(frames, call)
    })
    .await
    .expect("a capture and the frames around it");
    assert!(response.success, "{response:?}");
    let stamp = response.stamp.as_nanos();
    // Which frame the driver stamped so: its own log, which (unlike its
    // best-effort topics) loses nothing. A frame lost on the way here but
    // not to the node (seen in a full CI run) is rebuilt from the
    // driver's pattern; every frame that did arrive must equal its rebuild,
    // which keeps the rebuild honest.
    let mut seq_of_stamp = std::collections::HashMap::new();
    while !seq_of_stamp.contains_key(&stamp) {
        let line = driver
            .next_within(support::DELIVERY_TIMEOUT)
            .await
            .unwrap_or_else(|| panic!("the driver's log names no frame stamped {stamp}"));
        if let (Some(n), Some(s)) = (line["published"].as_u64(), line["stamp_ns"].as_i64()) {
            seq_of_stamp.insert(s, n - 1);
        }
    }
    assert!(!seen.is_empty(), "no camera frame arrived here at all");
    for (s, frame) in &seen {
        let Some(&seq) = seq_of_stamp.get(s) else {
            continue;
        };
        assert!(
            *frame == camera_driver_frame(seq),
            "frame {seq} as received differs from the driver's pattern"
        );
    }
    let frame = &camera_driver_frame(seq_of_stamp[&stamp]);
    let batch: PatchBatch = patches
        .find(|b| b.observation_id == response.observation_id)
        .await
        .expect("the captured observation's PatchBatch");

    // The driver's pose (rclpy_peer.py camera-driver).
    let pose = camera_over_the_tray();
    let grid = test_grid();
    let expected =
        support::library_patch_batch(frame, &pose, batch.header.clone(), response.observation_id);
    assert_eq!(
        (batch.x.len(), batch.rows, batch.cols),
        (grid.patch_count(), expected.rows, expected.cols)
    );
    assert_eq!(
        (&batch.x, &batch.y, &batch.yaw),
        (&expected.x, &expected.y, &expected.yaw)
    );
    assert!(
        batch.data == expected.data,
        "the node's patches differ from the library's"
    );
    drop((colors, depths, infos, capture));
    node.shutdown().await;
}

/// Predictions for `observation` within `wait`, if any come.
async fn predictions_for(
    sub: &ros2_client::Subscription<ScoopPredictions>,
    observation: u64,
    support_size: u32,
    wait: Duration,
) -> Option<ScoopPredictions> {
    tokio::time::timeout(wait, async {
        loop {
            if let Ok((p, _)) = sub.async_take().await {
                if p.observation_id == observation && p.support_size == support_size {
                    return p;
                }
            }
        }
    })
    .await
    .ok()
}

/// The model node skips malformed patches and results it cannot use
/// (unknown observation, off the grid, a volume that is no measurement),
/// journals none of them, and goes on serving the good ones.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_model_node_skips_bad_patches_and_results() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 100;
    let dir = config_dir("model_bad", &[]);
    let journal = dir.join("journal.jsonl");
    let mut model = support::spawn_node(
        "scoop_model_node",
        domain,
        [
            "--checkpoint",
            "checkpoints/kcmd-seed0",
            "--journal",
            journal.to_str().unwrap(),
            "--config-dir",
            dir.to_str().unwrap(),
        ],
    );
    let mut node = SuiteNode::new(&env(domain), "/test", "model_feeder").unwrap();
    let patches = node
        .publisher::<PatchBatch>(topics::PATCHES, qos::latched_qos())
        .unwrap();
    let results = node
        .publisher::<ScoopResult>(topics::RESULT, qos::latched_history_qos(100))
        .unwrap();
    let status = node
        .publisher::<EpisodeStatus>(topics::EPISODE_STATUS, qos::latched_qos())
        .unwrap();
    let predictions = node
        .subscription::<ScoopPredictions>(topics::PREDICTIONS, qos::latched_qos())
        .unwrap();
    status
        .async_publish(EpisodeStatus {
            episode_id: "bad-inputs".into(),
            ..Default::default()
        })
        .await
        .unwrap();

    // The grid's poses with one 32x32 patch (a ramp) everywhere.
    let grid = test_grid();
    let poses = scoop_perception::observation::grid_poses(&grid);
    let px = 32 * 32;
    let patch = scoop_perception::Patches {
        geometry: Some(scoop_perception::PatchGeometry {
            rows: 32,
            cols: 32,
            length: 0.16,
            width: 0.12,
        }),
        count: poses.len(),
        rgb: (0..poses.len() * px * 3).map(|i| (i % 251) as u8).collect(),
        depth: (0..poses.len() * px)
            .map(|i| (i % 32) as f32 * -1e-3)
            .collect(),
    };
    let good = |id: u64| {
        scoop_perception::to_patch_batch(
            &patch,
            &poses,
            Header::new(Default::default(), frames::TRAY),
            id,
        )
    };
    let mut cut = good(1);
    cut.data.truncate(cut.data.len() - 7);
    let mut encoding = good(2);
    encoding.encoding = "rgb8".into();
    let mut few = good(3);
    let keep = 100;
    few.x.truncate(keep);
    few.y.truncate(keep);
    few.yaw.truncate(keep);
    few.data.truncate(keep * px * 5);
    for bad in [cut, encoding, few] {
        let id = bad.observation_id;
        patches.async_publish(bad).await.unwrap();
        assert!(
            predictions_for(&predictions, id, 0, Duration::from_secs(3))
                .await
                .is_none(),
            "observation {id} answered"
        );
    }
    patches.async_publish(good(4)).await.unwrap();
    let prior = predictions_for(&predictions, 4, 0, support::DELIVERY_TIMEOUT)
        .await
        .expect("predictions for the good patches");
    assert_eq!(
        (prior.mean.len(), prior.std.len()),
        (grid.len(), grid.len())
    );
    assert!(prior.mean.iter().chain(&prior.std).all(|v| v.is_finite()));

    let result = |attempt: u32, observation_id: u64, grid_index: i32, volume_cm3: f64| {
        let mut r = ScoopResult {
            episode_id: "bad-inputs".into(),
            attempt,
            observation_id,
            volume_cm3,
            status: scoop_core::ScoopStatus::Succeeded.code(),
            ..Default::default()
        };
        r.action.grid_index = grid_index;
        r
    };
    for bad in [
        result(1, 99, 5, 42.0),     // an observation the node never saw
        result(2, 4, 20_000, 42.0), // off the grid
        result(3, 4, -1, 42.0),     // not a grid action
        result(4, 4, 5, f64::NAN),  // no measurement
    ] {
        results.async_publish(bad).await.unwrap();
    }
    results.async_publish(result(5, 4, 5, 42.0)).await.unwrap();
    // The next observation comes with the predictions that include it:
    // here one of no changed patches on top of observation 4; one on top
    // of an observation the node never saw is skipped.
    let on_top = |id: u64, base: u64| {
        scoop_perception::to_patch_delta(
            &patch,
            &poses,
            Header::new(Default::default(), frames::TRAY),
            id,
            base,
            &[],
        )
    };
    patches.async_publish(on_top(6, 77)).await.unwrap();
    assert!(
        predictions_for(&predictions, 6, 1, Duration::from_secs(3))
            .await
            .is_none(),
        "observation 6 on top of an unknown one answered"
    );
    patches.async_publish(on_top(7, 4)).await.unwrap();
    let posterior = predictions_for(&predictions, 7, 1, support::DELIVERY_TIMEOUT)
        .await
        .expect("predictions conditioned on the one good result");
    assert!(
        (posterior.mean[5] - 42.0).abs() < (prior.mean[5] - 42.0).abs(),
        "{} -> {}",
        prior.mean[5],
        posterior.mean[5]
    );
    let (episode, entries) = scoop_model::serving::read_journal(&journal).unwrap();
    assert_eq!(episode, "bad-inputs");
    assert_eq!(entries.iter().map(|e| e.attempt).collect::<Vec<_>>(), [5]);
    assert!(
        model.0.try_wait().unwrap().is_none(),
        "the model node is still up"
    );
    drop((patches, results, status, predictions));
    node.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
}

/// The volume node answers every bad measurement with its reason (no
/// image, not a depth encoding, another camera, the scoop out of view)
/// and measures a good one.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_volume_node_says_why_a_measurement_fails() {
    use scoop_perception::volume::EmptyScoop;
    use scoop_ros::camera::{camera_info, DepthEncoding};

    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 101;
    let dir = config_dir(
        "volume_bad",
        &[("image_timeout_s: 10.0", "image_timeout_s: 3.0")],
    );
    // A scoop camera 0.4 m from the empty scoop's floor (a 32x24 pixel window).
    let k = CameraIntrinsics {
        width: 64,
        height: 48,
        fx: 60.0,
        fy: 60.0,
        cx: 31.5,
        cy: 23.5,
    };
    let scoop_at = |floor: f32| -> Vec<f32> {
        (0..48 * 64)
            .map(|i| {
                let (u, v) = (i % 64, i / 64);
                if (16..48).contains(&u) && (12..36).contains(&v) {
                    floor
                } else {
                    f32::NAN
                }
            })
            .collect()
    };
    let calibration = dir.join("empty_scoop.json");
    EmptyScoop::new(&k, &scoop_at(0.40))
        .unwrap()
        .save(&calibration)
        .unwrap();
    let volume = support::spawn_node(
        "scoop_volume_node",
        domain,
        [
            "--calibration",
            calibration.to_str().unwrap(),
            "--config-dir",
            dir.to_str().unwrap(),
        ],
    );
    let mut volume = volume;
    let mut node = SuiteNode::new(&env(domain), "/test", "scoop_camera").unwrap();
    let images = node
        .publisher::<Image>(topics::SCOOP_DEPTH_IMAGE, qos::default_qos())
        .unwrap();
    let infos = node
        .publisher::<CameraInfo>(topics::SCOOP_DEPTH_CAMERA_INFO, qos::default_qos())
        .unwrap();
    let statics = node
        .publisher::<TfMessage>(topics::TF_STATIC, qos::latched_qos())
        .unwrap();
    let client = node
        .service_client::<MeasureVolume>(services::MEASURE_VOLUME)
        .unwrap();
    statics
        .async_publish(TfMessage {
            transforms: vec![scoop_ros::convert::transform_stamped(
                &camera_over_the_tray(),
                Header::new(scoop_msgs::builtin_interfaces::Time::now(), frames::TRAY),
                frames::CAMERA_COLOR_OPTICAL,
            )],
        })
        .await
        .unwrap();

    // Publishes `image(stamp)` (with `info`) at 10 Hz while a measurement runs.
    type MakeImage = Box<dyn Fn(Header) -> Option<(Image, CameraInfo)>>;
    let measure = |make: MakeImage| {
        let (node, client, images, infos) = (&node, &client, &images, &infos);
        async move {
            let call = scoop_ros::runner::call(
                node,
                client,
                MeasureVolumeRequest {
                    episode_id: "bad".into(),
                    attempt: 1,
                },
                support::DELIVERY_TIMEOUT,
                "measure",
            );
            futures::pin_mut!(call);
            loop {
                tokio::select! {
                    r = &mut call => return r.unwrap(),
                    _ = tokio::time::sleep(Duration::from_millis(100)) => {
                        let header = Header::new(scoop_msgs::builtin_interfaces::Time::now(), "scoop_camera");
                        if let Some((image, info)) = make(header) {
                            let _ = infos.async_publish(info).await;
                            let _ = images.async_publish(image).await;
                        }
                    }
                }
            }
        }
    };
    let depth = move |k: CameraIntrinsics, values: Vec<f32>| -> MakeImage {
        Box::new(move |header: Header| {
            let image = scoop_ros::image::DepthImage::from_raw(k.width, k.height, values.clone())?;
            Some((
                DepthEncoding::Metres.image(&image, header.clone()),
                camera_info(&k, header),
            ))
        })
    };

    let r = measure(Box::new(|_| None)).await;
    assert!(!r.success && r.message.contains("no scoop image"), "{r:?}");
    let colour: MakeImage = Box::new(move |header: Header| {
        let image = Image {
            header: header.clone(),
            height: 48,
            width: 64,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 64 * 3,
            data: vec![100; 64 * 48 * 3],
        };
        Some((image, camera_info(&k, header)))
    });
    let r = measure(colour).await;
    assert!(!r.success && r.message.contains("\"rgb8\""), "{r:?}");
    let small = CameraIntrinsics {
        width: 32,
        height: 24,
        ..k
    };
    let r = measure(depth(small, vec![0.4; 32 * 24])).await;
    assert!(
        !r.success && r.message.contains("32x24, the calibration 64x48"),
        "{r:?}"
    );
    // The small frames' camera_info, stamped before the next request and
    // still queued in the node's reader when it comes (as the last of a
    // measurement's 10 Hz frames can be): it must not describe the next
    // image.
    infos
        .async_publish(camera_info(
            &small,
            Header::new(scoop_msgs::builtin_interfaces::Time::now(), "scoop_camera"),
        ))
        .await
        .unwrap();
    let r = measure(depth(k, vec![f32::NAN; 64 * 48])).await;
    assert!(!r.success && r.message.contains("only 0 of"), "{r:?}");
    // 1 cm of material over the scoop's floor.
    let r = measure(depth(k, scoop_at(0.39))).await;
    assert!(r.success && r.volume_cm3 > 1.0, "{r:?}");
    assert!(
        volume.0.try_wait().unwrap().is_none(),
        "the volume node is still up"
    );
    drop((images, infos, statics, client));
    node.shutdown().await;
    let _ = std::fs::remove_dir_all(&dir);
}
