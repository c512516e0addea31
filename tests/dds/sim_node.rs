//! The simulator node (`scoop_sim_node`, its own process) as the camera
//! over the tray, over DDS in a private network namespace: what it
//! publishes passes the perception library's checks and maps to the
//! simulator's true heightfield; terrain resets; the real ROS 2 Jazzy
//! (rclpy) and Cyclone DDS receive its camera streams and joint states
//! intact. The arm in the loop: dds/sim_arm.rs.

use std::collections::HashMap;
use std::time::Duration;

use futures::StreamExt;
use nalgebra::Isometry3;
use scoop_dataset::SimAssets;
use scoop_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use scoop_msgs::srv::{ResetTerrain, ResetTerrainRequest};
use scoop_msgs::tf2_msgs::TfMessage;
use scoop_perception::TrayHeightmap;
use scoop_ros::camera::{frame_from_messages, next_frame};
use scoop_ros::context::{DiscoveryRange, RosEnvironment};
use scoop_ros::convert::transform_from_msg;
use scoop_ros::names::{frames, services, topics};
use scoop_ros::{qos, SuiteNode};
use scoop_sim_node::{SimNodeParams, SimWorld, TerrainChoice};
use scoop_system_tests::peer::cyclone_peer;
use scoop_system_tests::rclpy::rclpy_peer;
use scoop_system_tests::{self as support, ChildGuard};
use sha2::{Digest, Sha256};

fn spawn_sim(domain: u16) -> ChildGuard {
    support::spawn_node("scoop_sim_node", domain, std::iter::empty::<&str>())
}

/// Our side: the camera topics and /tf_static, as a perception node reads them.
struct Listener {
    node: SuiteNode,
    color: ros2_client::Subscription<Image>,
    depth: ros2_client::Subscription<Image>,
    info: ros2_client::Subscription<CameraInfo>,
    tf_static: ros2_client::Subscription<TfMessage>,
}

impl Listener {
    fn new(domain: u16) -> Self {
        support::require_private_network();
        support::init_logging();
        let env = RosEnvironment {
            domain_id: domain,
            discovery: DiscoveryRange::Localhost,
            ..Default::default()
        };
        let mut node = SuiteNode::new(&env, "/test", "camera_listener").unwrap();
        // Best effort, as a perception node reads a camera (it matches the
        // sim's reliable writers).
        let color = node
            .subscription(topics::COLOR_IMAGE, qos::sensor_data_qos())
            .unwrap();
        let depth = node
            .subscription(topics::DEPTH_IMAGE, qos::sensor_data_qos())
            .unwrap();
        let info = node
            .subscription(topics::COLOR_CAMERA_INFO, qos::sensor_data_qos())
            .unwrap();
        let tf_static = node
            .subscription(topics::TF_STATIC, qos::latched_qos())
            .unwrap();
        Self {
            node,
            color,
            depth,
            info,
            tf_static,
        }
    }

    /// The next colour and depth image with one stamp, and a camera info,
    /// all stamped at or after `after_ns`.
    async fn frame(&self, after_ns: i64) -> (Image, Image, CameraInfo) {
        let found = next_frame(&self.color, &self.depth, &self.info, after_ns);
        tokio::time::timeout(support::DELIVERY_TIMEOUT, found)
            .await
            .expect("a colour + depth pair with one stamp, and camera_info")
    }

    /// The camera pose in the tray frame from the newest /tf_static
    /// message (the node republishes it when a reset moves the camera).
    async fn camera_pose(&self) -> Isometry3<f64> {
        let mut tf = tokio::time::timeout(support::DELIVERY_TIMEOUT, self.tf_static.async_take())
            .await
            .expect("/tf_static is latched")
            .expect("tf message")
            .0;
        while let Ok(Ok((newer, _))) =
            tokio::time::timeout(Duration::from_millis(500), self.tf_static.async_take()).await
        {
            tf = newer;
        }
        let children: Vec<(&str, &str)> = tf
            .transforms
            .iter()
            .map(|t| (t.header.frame_id.as_str(), t.child_frame_id.as_str()))
            .collect();
        for pair in [
            (frames::WORLD, frames::TRAY),
            (frames::TRAY, frames::CAMERA_COLOR_OPTICAL),
            (frames::TRAY, frames::ARM_BASE),
        ] {
            assert!(
                children.contains(&pair),
                "/tf_static lacks {pair:?}: {children:?}"
            );
        }
        let camera = tf
            .transforms
            .iter()
            .find(|t| t.child_frame_id == frames::CAMERA_COLOR_OPTICAL)
            .unwrap();
        transform_from_msg(camera).unwrap()
    }

    async fn shutdown(self) {
        drop((self.color, self.depth, self.info, self.tf_static));
        self.node.shutdown().await;
    }
}

fn assets() -> SimAssets {
    SimAssets::load(&support::repo_root().join("config")).unwrap()
}

/// How far the height map from the wire lies from the simulator's true
/// surface, in metres: (median, 95th percentile) of |error| over the
/// cells of the action area.
fn height_errors(
    frame: (&Image, &Image, &CameraInfo),
    camera: &Isometry3<f64>,
    truth: &SimWorld,
) -> (f64, f64) {
    let rgbd = frame_from_messages(frame.0, frame.1, frame.2)
        .expect("the frame passes perception's checks");
    let a = truth.assets();
    let map = TrayHeightmap::from_rgbd(&rgbd, camera, &a.perception.heightmap);
    let (xs, ys) = a.action_area();
    let terrain = truth.terrain();
    let mut errors = Vec::new();
    for j in 0..map.ny {
        for i in 0..map.nx {
            let x = map.origin[0] + (i as f64 + 0.5) * map.cell;
            let y = map.origin[1] + (j as f64 + 0.5) * map.cell;
            if x < xs[0] || x > xs[1] || y < ys[0] || y > ys[1] {
                continue;
            }
            let Some((ci, cj)) = terrain.cell_of(x, y) else {
                continue;
            };
            let (truth_h, _) = terrain.visible_height_at_cell(ci, cj);
            errors.push((map.height_at(x, y) as f64 - truth_h).abs());
        }
    }
    errors.sort_by(f64::total_cmp);
    let q = |p: f64| errors[((errors.len() - 1) as f64 * p) as usize];
    (q(0.5), q(0.95))
}

/// Bounds from the noise model (config/sim.yaml: axial sd 1.2 mm + 1.9 mm
/// (z - 0.4 m)^2, about 1.9 mm per pixel at the tray's ~1 m depth, 1 mm
/// quantisation, several pixels averaged per map cell, so well under a
/// pixel's sd per cell): median within 1.5 mm, 95 % within 4 mm (cells on
/// rock flanks and ridges, where a cell's mean and the surface at its
/// centre differ, make the tail). Seen on the default terrain: 0.63 mm and
/// 1.87 mm.
const MEDIAN_ERROR: f64 = 0.0015;
const P95_ERROR: f64 = 0.004;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sim_node_is_a_realsense_camera_over_the_true_terrain() {
    let domain = 81;
    let listener = Listener::new(domain);
    let _sim = spawn_sim(domain);
    let (color, depth, info) = listener.frame(0).await;
    assert_eq!(
        (color.encoding.as_str(), depth.encoding.as_str()),
        ("rgb8", "16UC1")
    );
    assert_eq!((color.width, color.height), (640, 480));
    for header in [&color.header, &depth.header, &info.header] {
        assert_eq!(header.frame_id, frames::CAMERA_COLOR_OPTICAL);
    }
    assert_eq!(
        color.header.stamp, depth.header.stamp,
        "colour and depth share a stamp"
    );
    let camera = listener.camera_pose().await;

    // The truth: the same terrain, built here as the node builds it.
    let params = SimNodeParams::load(
        &support::repo_root().join("config/sim_node.yaml"),
        "/sim/simulator",
    )
    .unwrap();
    let truth = SimWorld::new(assets(), &params.terrain.choice().unwrap()).unwrap();
    let pose_error =
        (camera.to_homogeneous() - truth.camera().tray_from_camera.to_homogeneous()).norm();
    assert!(
        pose_error < 1e-9,
        "camera pose on /tf_static differs by {pose_error}"
    );
    assert_eq!(info.k[0], truth.camera().intrinsics.fx);
    let (median, p95) = height_errors((&color, &depth, &info), &camera, &truth);
    eprintln!(
        "height map from the wire vs the true surface: median {:.2} mm, 95 % {:.2} mm",
        median * 1e3,
        p95 * 1e3
    );
    assert!(
        median <= MEDIAN_ERROR && p95 <= P95_ERROR,
        "median {median} m, 95th percentile {p95} m"
    );
    listener.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn terrain_resets_take_effect_and_bad_ones_are_refused() {
    let domain = 82;
    let mut listener = Listener::new(domain);
    let _sim = spawn_sim(domain);
    let client = listener
        .node
        .service_client::<ResetTerrain>(services::RESET_TERRAIN)
        .unwrap();
    tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        listener.node.wait_for_service(&client),
    )
    .await
    .expect("the reset service is up");
    let first = listener.frame(0).await;
    let call = |r: ResetTerrainRequest| async {
        tokio::time::timeout(support::DELIVERY_TIMEOUT, client.async_call_service(r))
            .await
            .expect("a reset response in time")
            .expect("a reset response")
    };

    // Refused with the reason; the node keeps publishing the same terrain.
    let bad = call(ResetTerrainRequest {
        recipe: "single".into(),
        materials: vec!["moon_dust".into()],
        seed: 3,
        ..Default::default()
    })
    .await;
    assert!(!bad.success && bad.message.contains("moon_dust"), "{bad:?}");
    let unknown = call(ResetTerrainRequest {
        split: "test".into(),
        name: "no_such_terrain".into(),
        ..Default::default()
    })
    .await;
    assert!(
        !unknown.success && unknown.message.contains("no terrain"),
        "{unknown:?}"
    );
    let still = listener.frame(first.0.header.stamp.as_nanos() + 1).await;
    assert_eq!(
        still.0.width, 640,
        "frames keep coming after a refused reset"
    );

    // A recipe terrain: the frames after the reset show it.
    let request = ResetTerrainRequest {
        recipe: "single".into(),
        materials: vec!["gravel".into()],
        seed: 11,
        ..Default::default()
    };
    let ok = call(request.clone()).await;
    let answered_at = scoop_msgs::builtin_interfaces::Time::now().as_nanos();
    assert!(ok.success, "{ok:?}");
    assert_eq!(ok.terrain_name, "single_gravel");
    // The node renders and resets in one loop: a frame stamped after the
    // response was rendered after the reset; its camera has its own tilt,
    // republished on /tf_static.
    let after = listener.frame(answered_at).await;
    let camera = listener.camera_pose().await;
    let truth = SimWorld::new(
        assets(),
        &TerrainChoice::Recipe {
            recipe: request.recipe,
            materials: request.materials,
            seed: request.seed,
        },
    )
    .unwrap();
    let pose_error =
        (camera.to_homogeneous() - truth.camera().tray_from_camera.to_homogeneous()).norm();
    assert!(
        pose_error < 1e-9,
        "camera pose after the reset differs by {pose_error}"
    );
    let (median, p95) = height_errors((&after.0, &after.1, &after.2), &camera, &truth);
    assert!(
        median <= MEDIAN_ERROR && p95 <= P95_ERROR,
        "after the reset: median {median} m, 95th percentile {p95} m"
    );
    drop(client);
    listener.shutdown().await;
}

fn summary(topic: &str, image: &Image) -> serde_json::Value {
    serde_json::json!({
        "topic": topic,
        "stamp_ns": image.header.stamp.as_nanos(),
        "frame_id": image.header.frame_id,
        "width": image.width,
        "height": image.height,
        "encoding": image.encoding,
        "step": image.step,
        "sha256": hex_digest(&image.data),
    })
}

fn hex_digest(data: &[u8]) -> String {
    hex::encode(Sha256::digest(data))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rclpy_and_cyclone_dds_receive_the_camera_streams_and_joint_states_intact() {
    let domain = 83;
    let mut listener = Listener::new(domain);
    let joint_states = listener
        .node
        .subscription::<JointState>(topics::JOINT_STATES, qos::sensor_data_qos())
        .unwrap();
    let _sim = spawn_sim(domain);
    let camera_topics = [
        topics::COLOR_IMAGE,
        topics::DEPTH_IMAGE,
        topics::COLOR_CAMERA_INFO,
        topics::JOINT_STATES,
    ];
    let rclpy_args: Vec<&str> = std::iter::once("camera")
        .chain(camera_topics.iter().flat_map(|t| ["--topic", *t]))
        .collect();
    let domain_arg = domain.to_string();
    let mut peers = [
        rclpy_peer(domain, &rclpy_args),
        cyclone_peer(&["receive-camera", "--domain", &domain_arg]),
    ];

    // What we receive, by (topic, stamp).
    let mut ours: HashMap<(String, i64), serde_json::Value> = HashMap::new();
    {
        let (colors, depths, infos, joints) = (
            listener.color.async_stream(),
            listener.depth.async_stream(),
            listener.info.async_stream(),
            joint_states.async_stream(),
        );
        futures::pin_mut!(colors, depths, infos, joints);
        // Per peer: topics for which a message matched one of ours exactly.
        let mut matched: [Vec<String>; 2] = [Vec::new(), Vec::new()];
        let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
        let [rclpy, cyclone] = &mut peers;
        while matched.iter().any(|m| m.len() < camera_topics.len()) {
            assert!(
                tokio::time::Instant::now() < deadline,
                "peers matched only {matched:?}"
            );
            let (which, line) = tokio::select! {
                Some(Ok((m, _))) = colors.next() => { ours.insert((topics::COLOR_IMAGE.into(), m.header.stamp.as_nanos()), summary(topics::COLOR_IMAGE, &m)); continue }
                Some(Ok((m, _))) = depths.next() => { ours.insert((topics::DEPTH_IMAGE.into(), m.header.stamp.as_nanos()), summary(topics::DEPTH_IMAGE, &m)); continue }
                Some(Ok((m, _))) = infos.next() => {
                    let v = serde_json::json!({
                        "topic": topics::COLOR_CAMERA_INFO, "stamp_ns": m.header.stamp.as_nanos(),
                        "frame_id": m.header.frame_id, "width": m.width, "height": m.height,
                        "k": m.k.to_vec(), "distortion_model": m.distortion_model,
                    });
                    ours.insert((topics::COLOR_CAMERA_INFO.into(), m.header.stamp.as_nanos()), v);
                    continue
                }
                Some(Ok((m, _))) = joints.next() => {
                    let v = serde_json::json!({
                        "topic": topics::JOINT_STATES, "stamp_ns": m.header.stamp.as_nanos(),
                        "name": m.name, "position": m.position,
                    });
                    ours.insert((topics::JOINT_STATES.into(), m.header.stamp.as_nanos()), v);
                    continue
                }
                Some(line) = rclpy.next_within(Duration::from_secs(1)) => (0, line),
                Some(line) = cyclone.next_within(Duration::from_secs(1)) => (1, line),
                _ = tokio::time::sleep(Duration::from_millis(200)) => continue,
            };
            let (Some(topic), Some(stamp)) = (line["topic"].as_str(), line["stamp_ns"].as_i64())
            else {
                continue;
            };
            // Our own copy may still be on its way; the peers see every frame,
            // so a later one will match.
            if let Some(expected) = ours.get(&(topic.to_string(), stamp)) {
                assert_eq!(&line, expected, "peer {which} received {topic} differently");
                if !matched[which].iter().any(|t| t == topic) {
                    matched[which].push(topic.to_string());
                }
            }
        }
    }
    drop(peers);
    drop(joint_states);
    listener.shutdown().await;
}
