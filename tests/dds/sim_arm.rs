//! The simulated robot in the loop over DDS, in a private network
//! namespace: the controller node (`scoop_controller`) drives the
//! simulator node's arm (`scoop_sim_node`), each its own process, through
//! the platform's ros2_control topics; this test is the ExecuteScoop
//! client, as the planner will be. What the scoop does is checked against
//! the in-process executor on the same terrain, against the simulator's
//! ground truth (/sim/scoop_truth), and against the held scoop's depth
//! image at the measurement pose.

use std::path::PathBuf;
use std::time::Duration;

use futures::StreamExt;
use scoop_controller::{interfaces, Platform};
use scoop_core::{Action, ScoopTrajectoryParams, Stiffness};
use scoop_dataset::protocol::terrains;
use scoop_dataset::{SimAssets, Split};
use scoop_msgs::action::{
    ExecuteScoop, ExecuteScoopFeedback, ExecuteScoopGoal, ExecuteScoopResult,
};
use scoop_msgs::builtin_interfaces::{Duration as RosDuration, Time};
use scoop_msgs::msg::{scoop_status, ScoopTruth};
use scoop_msgs::sensor_msgs::{CameraInfo, Image, JointState};
use scoop_msgs::srv::{ResetTerrain, ResetTerrainRequest};
use scoop_msgs::std_msgs::{Float64MultiArray, Header};
use scoop_msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use scoop_ros::camera::intrinsics_from_camera_info;
use scoop_ros::context::{DiscoveryRange, RosEnvironment};
use scoop_ros::image::to_depth_m;
use scoop_ros::names::{actions, frames, services, topics};
use scoop_ros::{qos, SuiteNode};
use scoop_sim::measure::{empty_scoop_view, volume_between, ScoopView};
use scoop_sim::noise::rng;
use scoop_sim_node::messages::reset_request;
use scoop_sim_node::{SimWorld, TerrainChoice};
use scoop_system_tests as support;
use scoop_system_tests::controller::{
    joint_motion_over_a_second, newest_joints, PlatformFile, UR5E,
};
use scoop_system_tests::rclpy::rclpy_peer;

const WAM: &str = "config/platforms/owlat_wam.yaml";

fn assets() -> SimAssets {
    SimAssets::load(&support::repo_root().join("config")).unwrap()
}

fn recipe(recipe: &str, material: &str, seed: u64) -> TerrainChoice {
    TerrainChoice::Recipe {
        recipe: recipe.into(),
        materials: vec![material.into()],
        seed,
    }
}

/// config/sim_node.yaml with the start terrain and the real-time factor
/// replaced, in a folder of its own.
struct SimParams {
    dir: PathBuf,
    path: PathBuf,
}

impl SimParams {
    fn new(domain: u16, terrain: &str, real_time_factor: f64) -> Self {
        let shipped = support::repo_root().join("config/sim_node.yaml");
        let mut text = std::fs::read_to_string(shipped).unwrap();
        let start = text.find("      terrain:\n").expect("a terrain section");
        let end = start
            + text[start..]
                .find("      # Simulated seconds")
                .expect("then the rtf");
        text.replace_range(start..end, &format!("      terrain:\n{terrain}"));
        let rtf = "      real_time_factor: 1.0";
        assert!(text.contains(rtf));
        text = text.replace(rtf, &format!("      real_time_factor: {real_time_factor}"));
        let dir =
            std::env::temp_dir().join(format!("scoop_sim_arm_{}_{domain}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sim_node.yaml");
        std::fs::write(&path, text).unwrap();
        Self { dir, path }
    }
}

impl Drop for SimParams {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The test's node: the ExecuteScoop client and the simulator's outputs.
struct Client {
    node: SuiteNode,
    action: ros2_client::action::ActionClient<
        ExecuteScoopGoal,
        ExecuteScoopResult,
        ExecuteScoopFeedback,
    >,
    resets: ros2_client::Client<ResetTerrainRequest, scoop_msgs::srv::ResetTerrainResponse>,
    truth: ros2_client::Subscription<ScoopTruth>,
    scoop_depth: ros2_client::Subscription<Image>,
    scoop_info: ros2_client::Subscription<CameraInfo>,
    joint_states: ros2_client::Subscription<JointState>,
    trajectories: ros2_client::Publisher<JointTrajectory>,
    forwards: ros2_client::Publisher<Float64MultiArray>,
}

impl Client {
    async fn connect(domain: u16, platform: &Platform, with_controller: bool) -> Self {
        let env = RosEnvironment {
            domain_id: domain,
            discovery: DiscoveryRange::Localhost,
            ..Default::default()
        };
        let c = &platform.config.controller;
        let mut node = SuiteNode::new(&env, "/test", "sim_arm_client").unwrap();
        let action = node
            .action_client::<ExecuteScoop>(actions::EXECUTE_SCOOP)
            .unwrap();
        let resets = node
            .service_client::<ResetTerrain>(services::RESET_TERRAIN)
            .unwrap();
        let truth = node
            .subscription(topics::SCOOP_TRUTH, qos::latched_qos())
            .unwrap();
        let scoop_depth = node
            .subscription(topics::SCOOP_DEPTH_IMAGE, qos::sensor_data_qos())
            .unwrap();
        let scoop_info = node
            .subscription(topics::SCOOP_DEPTH_CAMERA_INFO, qos::sensor_data_qos())
            .unwrap();
        let joint_states = node
            .subscription(&c.joint_states_topic, qos::sensor_data_qos())
            .unwrap();
        let trajectories = node
            .publisher(&c.joint_trajectory_topic, qos::default_qos())
            .unwrap();
        let forwards = node
            .publisher(&c.forward_position_topic, qos::default_qos())
            .unwrap();
        let ready = async {
            if with_controller {
                node.wait_for_action_server(&action).await;
            }
            node.wait_for_service(&resets).await;
            joint_states.async_take().await.expect("joint state");
            // Give the controller a moment to have joint states too.
            tokio::time::sleep(Duration::from_millis(500)).await;
        };
        tokio::time::timeout(support::DELIVERY_TIMEOUT, ready)
            .await
            .expect("simulator, controller and client discover each other");
        Self {
            node,
            action,
            resets,
            truth,
            scoop_depth,
            scoop_info,
            joint_states,
            trajectories,
            forwards,
        }
    }

    async fn execute(&self, goal: ExecuteScoopGoal) -> ExecuteScoopResult {
        let (goal_id, response) =
            tokio::time::timeout(support::DELIVERY_TIMEOUT, self.action.async_send_goal(goal))
                .await
                .expect("goal response")
                .expect("goal sent");
        assert!(response.accepted, "goal rejected");
        tokio::time::timeout(
            Duration::from_secs(120),
            self.action.async_request_result(goal_id),
        )
        .await
        .expect("a result within 120 s")
        .expect("result")
        .1
    }

    /// The ground truth of the scoop that ended last, stamped after `after`.
    async fn truth_after(&self, after: i64) -> ScoopTruth {
        let stream = self.truth.async_stream();
        futures::pin_mut!(stream);
        tokio::time::timeout(support::DELIVERY_TIMEOUT, async {
            loop {
                if let Some(Ok((t, _))) = stream.next().await {
                    if t.header.stamp.as_nanos() > after {
                        return t;
                    }
                }
            }
        })
        .await
        .expect("the scoop's ground truth")
    }

    async fn reset(&self, request: ResetTerrainRequest) {
        let id = self.resets.async_send_request(request).await.unwrap();
        let r = tokio::time::timeout(
            support::DELIVERY_TIMEOUT,
            self.resets.async_receive_response(id),
        )
        .await
        .expect("reset response")
        .unwrap();
        assert!(r.success, "{}", r.message);
    }

    async fn shutdown(self) {
        drop((
            self.action,
            self.resets,
            self.truth,
            self.scoop_depth,
            self.scoop_info,
            self.joint_states,
            self.trajectories,
            self.forwards,
        ));
        self.node.shutdown().await;
    }
}

fn action(x: f64, y: f64, yaw: f64, depth: f64, stiffness: Stiffness) -> Action {
    Action::with_paper_gains(x, y, yaw, depth, stiffness)
}

/// The goal for `a` planned on the true surface of `world`.
fn goal(platform: &Platform, world: &SimWorld, a: &Action) -> ExecuteScoopGoal {
    let surface = world.terrain().surface_at(a.x, a.y);
    let t = platform
        .timed_trajectory(a, surface, &ScoopTrajectoryParams::paper_defaults())
        .unwrap();
    let header = Header::new(Time::now(), frames::TRAY);
    ExecuteScoopGoal {
        trajectory: interfaces::trajectory_msg(&t, &scoop_ros::convert::action_to_msg(a), header),
    }
}

/// Mean volume (m^3) and achieved depth (m) of the in-process executor on
/// `world`'s terrain over five draws.
fn executor_means(world: &SimWorld, a: &Action) -> (f64, f64) {
    let params = ScoopTrajectoryParams::paper_defaults();
    let (mut volume, mut depth) = (0.0, 0.0);
    for seed in 0..5 {
        let o = world.executor_outcome(a, &params, &mut rng(seed, 11));
        volume += o.volume / 5.0;
        depth += o.achieved_depth / 5.0;
    }
    (volume, depth)
}

/// One grid-sized scoop over DDS against the in-process executor, the
/// ground truth and the scoop camera; then soft against hard; then a jam.
/// The bounds are closed_loop.rs's (nodes/sim_node/tests), where the same
/// loop runs in process: same physics, different timing; over DDS the
/// timing varies further with delivery.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_scoops_the_simulated_terrain_as_in_process_and_conserves_mass() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 91;
    let sand = recipe("single", "sand", 5);
    let params = SimParams::new(
        domain,
        "        recipe: single\n        materials: [sand]\n        seed: 5\n",
        1.0,
    );
    let file = PlatformFile::new(UR5E, domain, &[]);
    let p = &file.platform;
    let _sim = file.spawn(
        "scoop_sim_node",
        domain,
        &["--params", params.path.to_str().unwrap()],
    );
    let _controller = file.spawn("scoop_controller", domain, &[]);
    let client = Client::connect(domain, p, true).await;
    let world = SimWorld::new(assets(), &sand).unwrap();

    // Hard, 4 cm, on sand.
    let hard = action(0.40, 0.30, 0.0, 0.04, Stiffness::Hard);
    let started = Time::now().as_nanos();
    let r = client.execute(goal(p, &world, &hard)).await;
    assert_eq!(r.status, scoop_status::SUCCEEDED, "{r:?}");
    let truth = client.truth_after(started).await;
    assert_eq!(truth.status, scoop_status::SUCCEEDED, "{truth:?}");
    let (volume, depth) = executor_means(&world, &hard);
    assert!(
        (truth.volume_cm3 - volume * 1e6).abs() < 0.25 * volume * 1e6,
        "over DDS {:.1} cm^3, in process {:.1} cm^3",
        truth.volume_cm3,
        volume * 1e6
    );
    // The hard impedance yields (commanded - executor depth, ~5 mm here)
    // under the soil's force; over DDS the wrench it yields to arrives a
    // control period or more late, so the scoop can only go deeper, at most
    // to the commanded depth (+1 mm of tracking), and shallower by no more
    // than the in-process loop's 4 mm.
    assert!(
        truth.achieved_depth > depth - 0.004 && truth.achieved_depth < hard.depth + 0.001,
        "over DDS {:.4} m, in process {depth:.4} m, commanded {:.4} m",
        truth.achieved_depth,
        hard.depth
    );
    // Mass across the wire: what the terrain lost is what the scoop holds.
    assert!(
        (truth.terrain_lost_cm3 - truth.volume_cm3).abs() < 0.01,
        "{truth:?}"
    );
    let held: f64 = truth.contents_cm3.iter().sum();
    assert!((held - truth.volume_cm3).abs() < 1e-9);
    let sand_index = truth.materials.iter().position(|m| m == "sand").unwrap();
    assert_eq!(truth.contents_cm3[sand_index], truth.volume_cm3);

    // At the measurement pose the scoop camera sees the contents: its depth
    // image, against the empty scoop's, integrates to what the scoop holds.
    let (image, info) = {
        let images = client.scoop_depth.async_stream();
        let infos = client.scoop_info.async_stream();
        futures::pin_mut!(images, infos);
        tokio::time::timeout(support::DELIVERY_TIMEOUT, async {
            let image = loop {
                if let Some(Ok((m, _))) = images.next().await {
                    break m;
                }
            };
            let info = loop {
                if let Some(Ok((m, _))) = infos.next().await {
                    break m;
                }
            };
            (image, info)
        })
        .await
        .expect("the scoop camera publishes at the measurement pose")
    };
    let k = intrinsics_from_camera_info(&info).unwrap();
    assert_eq!(k, world.camera().intrinsics);
    assert_eq!(image.header.frame_id, frames::CAMERA_COLOR_OPTICAL);
    let depth_m = to_depth_m(&image).unwrap();
    let empty = empty_scoop_view(&world.assets().sim, world.camera());
    let seen = ScoopView::from_image(&empty, depth_m.as_raw(), k.width as usize).unwrap();
    let measured = volume_between(world.camera(), &empty, &seen) * 1e6;
    assert!(
        (measured - truth.volume_cm3).abs() < 0.08 * truth.volume_cm3 + 3.0,
        "the scoop camera shows {measured:.1} cm^3, the scoop holds {:.1} cm^3",
        truth.volume_cm3
    );

    // Soft on the same fresh terrain: shallower, by about the executor's ratio.
    client.reset(reset_request(&sand)).await;
    let soft = action(0.40, 0.30, 0.0, 0.04, Stiffness::Soft);
    let started = Time::now().as_nanos();
    let r = client.execute(goal(p, &world, &soft)).await;
    assert_eq!(r.status, scoop_status::SUCCEEDED, "{r:?}");
    let soft_truth = client.truth_after(started).await;
    let (_, soft_depth) = executor_means(&world, &soft);
    let (ratio, expected) = (
        soft_truth.achieved_depth / truth.achieved_depth,
        soft_depth / depth,
    );
    // One scoop each, so the ratio carries both depths' timing noise: seen
    // 0.76-0.91 over DDS against 0.87 in process (0.78 over the in-process
    // loop, where 0.15 holds).
    assert!(
        ratio < 1.0 && (ratio - expected).abs() < 0.2,
        "soft/hard depth over DDS {ratio:.2}, in process {expected:.2}"
    );

    // Hard and deep into a bed of rocks (the executor jams in 15 of 16
    // draws, closed_loop.rs): the blade stops, the controller reports a jam.
    let rocks = recipe("single", "rock", 5);
    client.reset(reset_request(&rocks)).await;
    let rock_world = SimWorld::new(assets(), &rocks).unwrap();
    let started = Time::now().as_nanos();
    let deep_hard = action(0.40, 0.30, 0.0, 0.06, Stiffness::Hard);
    let r = client.execute(goal(p, &rock_world, &deep_hard)).await;
    assert_eq!(r.status, scoop_status::JAMMED, "{r:?}");
    // The simulated arm's protective stop, or the blade trailing its reference.
    assert!(
        r.reason.contains("protective stop: force")
            || r.reason.contains("behind its reference along the drag"),
        "{}",
        r.reason
    );
    let jam = client.truth_after(started).await;
    assert_eq!(jam.status, scoop_status::JAMMED, "{jam:?}");
    assert!(jam.reason.contains("exceeded"), "{}", jam.reason);
    assert_eq!(jam.volume_cm3, 0.0);

    // What the demo runs: `scoop sim reset` and `scoop execute` with the
    // surface from the camera, printing the simulator's truth.
    let scoop = |args: &[&str]| {
        let out = std::process::Command::new(support::workspace_bin("scoop"))
            .current_dir(support::repo_root())
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_LOCALHOST_ONLY", "1")
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        (out.status.success(), text)
    };
    let (ok, text) = scoop(&[
        "sim",
        "reset",
        "--split",
        "test",
        "--name",
        "no_such_terrain",
    ]);
    assert!(
        !ok && text.contains("no terrain \"no_such_terrain\""),
        "{text}"
    );
    let (ok, text) = scoop(&[
        "sim",
        "reset",
        "--recipe",
        "single",
        "--materials",
        "sand",
        "--seed",
        "5",
    ]);
    assert!(
        ok && text.contains("the simulator is on single_sand"),
        "{text}"
    );
    let (ok, text) = scoop(&[
        "execute",
        "--platform",
        file.path.to_str().unwrap(),
        "--index",
        "5698",
        "--surface-from-camera",
        "--timeout",
        "90",
    ]);
    assert!(ok, "{text}");
    let surface = world.terrain().surface_at(0.45, 0.29);
    let seen: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("surface under (0.450, 0.290) from the camera: "))
        .and_then(|v| v.trim_end_matches(" m").parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        (seen - surface).abs() < 0.004,
        "camera {seen} m, true surface {surface} m"
    );
    assert!(text.contains("status 0: at the measurement pose"), "{text}");
    assert!(
        text.contains("simulator (single_sand): the scoop holds"),
        "{text}"
    );
    client.shutdown().await;
}

fn one_point(names: &[String], q: &[f64], seconds: f64) -> JointTrajectory {
    JointTrajectory {
        header: Header::default(),
        joint_names: names.to_vec(),
        points: vec![JointTrajectoryPoint {
            positions: q.to_vec(),
            time_from_start: RosDuration::from_secs_f64(seconds),
            ..Default::default()
        }],
    }
}

/// Commands a driver must refuse: each is refused (the node logs why), the
/// arm holds still and the node keeps serving; then a good command moves it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_joint_commands_leave_the_simulated_arm_holding_still() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 92;
    let file = PlatformFile::new(UR5E, domain, &[]);
    let p = &file.platform;
    let mut sim = file.spawn("scoop_sim_node", domain, &[]);
    let client = Client::connect(domain, p, false).await;
    let names = p.arm.joint_names().to_vec();
    let home = newest_joints(&client.joint_states, p).await;
    let mut nan = home.clone();
    nan[1] = f64::NAN;
    let mut beyond = home.clone();
    beyond[2] = p.arm.limits()[2].upper + 0.5;
    let mut jump = home.clone();
    jump[0] += 1.0; // in 10 ms: 100 rad/s
    let mut wrong = names.clone();
    wrong[3] = "no_such_joint".into();
    let bad = [
        ("a joint it does not have", one_point(&wrong, &home, 0.01)),
        ("too few joints", one_point(&names[..5], &home[..5], 0.01)),
        ("a NaN", one_point(&names, &nan, 0.01)),
        ("beyond a joint limit", one_point(&names, &beyond, 0.01)),
        ("too fast", one_point(&names, &jump, 0.01)),
    ];
    for (what, command) in bad {
        client.trajectories.async_publish(command).await.unwrap();
        let motion = joint_motion_over_a_second(&client.joint_states, p).await;
        assert!(motion < 1e-9, "after {what} the arm moved {motion} rad");
        let now = newest_joints(&client.joint_states, p).await;
        assert_eq!(now, home, "after {what}");
        assert!(
            sim.0.try_wait().unwrap().is_none(),
            "the node survives {what}"
        );
    }
    let short = Float64MultiArray {
        data: home[..3].to_vec(),
        ..Default::default()
    };
    client.forwards.async_publish(short).await.unwrap();
    let motion = joint_motion_over_a_second(&client.joint_states, p).await;
    assert!(
        motion < 1e-9,
        "after a short forward command the arm moved {motion} rad"
    );

    // A good command, 0.05 rad over 0.1 s, is followed.
    let mut step = home.clone();
    step[0] += 0.05;
    client
        .trajectories
        .async_publish(one_point(&names, &step, 0.1))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let now = newest_joints(&client.joint_states, p).await;
    assert!((now[0] - step[0]).abs() < 1e-9, "{now:?} vs {step:?}");
    client.shutdown().await;
}

/// The real ROS 2 Jazzy drives the simulated arm: an rclpy node streams
/// one-point JointTrajectory commands on the platform's topic.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rclpy_joint_commands_move_the_simulated_arm() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 93;
    let file = PlatformFile::new(UR5E, domain, &[]);
    let p = &file.platform;
    let _sim = file.spawn("scoop_sim_node", domain, &[]);
    let client = Client::connect(domain, p, false).await;
    let home = newest_joints(&client.joint_states, p).await;
    // `--start=...`: argparse would take a leading minus for an option.
    let start = format!(
        "--start={}",
        home.iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    // 0.2 rad/s for a second: well inside the 3.14 rad/s limit.
    let mut peer = rclpy_peer(
        domain,
        &[
            "joint-command",
            "--topic",
            &p.config.controller.joint_trajectory_topic,
            "--names",
            &p.arm.joint_names().join(","),
            &start,
            "--step",
            "0.002",
            "--count",
            "100",
        ],
    );
    let sent = peer.expect("sent").await;
    let final_q: Vec<f64> = sent["final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let now = newest_joints(&client.joint_states, p).await;
    assert!(
        (now[0] - final_q[0]).abs() < 1e-6 && (now[0] - home[0] - 0.2).abs() < 1e-6,
        "joint 0 at {} rad; rclpy sent it to {} from {}",
        now[0],
        final_q[0],
        home[0]
    );
    for j in 1..now.len() {
        assert!((now[j] - home[j]).abs() < 1e-12, "joint {j} moved");
    }
    drop(peer);
    client.shutdown().await;
}

/// Swapping the arm is configuration only: the same two nodes with the
/// OWLAT WAM platform file, on the OWLAT terrain, here on simulated time
/// at twice real time (the controller follows /clock).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_wam_scoops_the_owlat_terrain_on_simulated_time() {
    support::require_private_network();
    let _alone = support::timing_sensitive();
    support::init_logging();
    let domain = 94;
    let a = assets();
    let owlat = terrains(Split::Owlat, &a.library, 0).remove(0);
    let choice = TerrainChoice::Dataset {
        split: Split::Owlat,
        name: owlat.name.clone(),
        dataset_seed: 0,
    };
    let params = SimParams::new(
        domain,
        &format!(
            "        split: owlat\n        name: {}\n        dataset_seed: 0\n",
            owlat.name
        ),
        2.0,
    );
    let file = PlatformFile::new(WAM, domain, &[]);
    let p = &file.platform;
    let _sim = file.spawn(
        "scoop_sim_node",
        domain,
        &["--params", params.path.to_str().unwrap()],
    );
    let _controller = file.spawn("scoop_controller", domain, &["--use-sim-time"]);
    let client = Client::connect(domain, p, true).await;
    let world = SimWorld::new(a, &choice).unwrap();
    // A hard scoop near the middle of the tray that the WAM can make on
    // this terrain's surface.
    let hard = [0.45, 0.40, 0.50, 0.35]
        .into_iter()
        .flat_map(|x| [0.04, 0.03, 0.02].map(|d| action(x, 0.30, 0.0, d, Stiffness::Hard)))
        .find(|a| {
            let surface = world.terrain().surface_at(a.x, a.y);
            p.timed_trajectory(a, surface, &ScoopTrajectoryParams::paper_defaults())
                .is_ok()
        })
        .expect("a feasible scoop for the WAM");
    let started = Time::now().as_nanos();
    let r = client.execute(goal(p, &world, &hard)).await;
    assert_eq!(r.status, scoop_status::SUCCEEDED, "{r:?}");
    let truth = client.truth_after(started).await;
    assert_eq!(truth.terrain_name, owlat.name);
    assert!(truth.volume_cm3 > 1.0, "{truth:?}");
    assert!((truth.terrain_lost_cm3 - truth.volume_cm3).abs() < 0.01);
    client.shutdown().await;
}
