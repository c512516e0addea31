//! The controller node (`scoop_controller`) against the mock arm driver
//! (`scoop_mock_arm`), each its own process, over DDS in a private network
//! namespace; this test is the ExecuteScoop client, as the planner will be.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use futures::StreamExt;
use nalgebra::Vector3;
use scoop_controller::interfaces;
use scoop_controller::Platform;
use scoop_core::{ActionGrid, ImpedanceGains, ScoopConfig};
use scoop_msgs::action::{ExecuteScoop, ExecuteScoopGoal, ExecuteScoopResult};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::msg::{scoop_status, ScoopTrajectory};
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::Header;
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_ros::context::{DiscoveryRange, RosEnvironment};
use scoop_ros::names::{actions, frames};
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests::{self as support, ChildGuard};

const PLATFORM: &str = "config/platforms/uiuc_ur5e.yaml";

fn spawn(bin: &str, domain: u16, args: &[&str]) -> ChildGuard {
    let child = Command::new(support::workspace_bin(bin))
        .current_dir(support::repo_root())
        .args(["--platform", PLATFORM])
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_LOCALHOST_ONLY", "1")
        .env("RUST_LOG", "info,rustdds=error,ros2_client=error")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("start {bin}: {e}"));
    ChildGuard(child)
}

fn platform() -> Platform {
    let root = support::repo_root();
    Platform::load(&root.join(PLATFORM), Path::new(&root)).unwrap()
}

/// The planned scoop of a deep, hard action in the middle of the tray.
fn scoop_goal(platform: &Platform) -> ExecuteScoopGoal {
    let config = ScoopConfig::paper_defaults();
    let grid = ActionGrid::new(&config.action_grid, &config.stiffness).unwrap();
    let mut a = grid.action(0).unwrap();
    (a.x, a.y, a.yaw, a.depth, a.gains) = (
        0.40,
        0.30,
        0.0,
        0.05,
        ImpedanceGains {
            linear: 750.0,
            torsional: 20.0,
        },
    );
    let t = platform
        .timed_trajectory(&a, 0.10, &config.trajectory)
        .unwrap();
    let header = Header::new(Time::now(), frames::TRAY);
    ExecuteScoopGoal {
        trajectory: interfaces::trajectory_msg(&t, &scoop_ros::convert::action_to_msg(&a), header),
    }
}

struct Client {
    node: SuiteNode,
    client: ros2_client::action::ActionClient<
        ExecuteScoopGoal,
        ExecuteScoopResult,
        scoop_msgs::action::ExecuteScoopFeedback,
    >,
    joint_states: ros2_client::Subscription<JointState>,
    commands: ros2_client::Subscription<JointTrajectory>,
}

async fn connect(domain: u16, platform: &Platform) -> Client {
    let env = RosEnvironment {
        domain_id: domain,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    };
    let mut node = SuiteNode::new(&env, "/test", "scoop_client").unwrap();
    let client = node
        .action_client::<ExecuteScoop>(actions::EXECUTE_SCOOP)
        .unwrap();
    let joint_states = node
        .subscription::<JointState>(
            &platform.config.controller.joint_states_topic,
            qos::sensor_data_qos(),
        )
        .unwrap();
    let commands = node
        .subscription::<JointTrajectory>(
            &platform.config.controller.joint_trajectory_topic,
            qos::default_qos(),
        )
        .unwrap();
    let ready = async {
        futures::join!(
            client.goal_client().wait_for_service(node.node()),
            client.result_client().wait_for_service(node.node())
        );
        // The arm is up once its joint states arrive; give the controller
        // a moment to have them too.
        joint_states.async_take().await.expect("joint state");
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    tokio::time::timeout(support::DELIVERY_TIMEOUT, ready)
        .await
        .expect("controller, arm and client discover each other");
    Client {
        node,
        client,
        joint_states,
        commands,
    }
}

impl Client {
    async fn shutdown(self) {
        drop((self.client, self.joint_states, self.commands));
        self.node.shutdown().await;
    }
}

/// Sends a goal; returns the result, the feedback progress seen and every
/// streamed joint command seen (positions).
async fn execute(
    c: &Client,
    goal: ExecuteScoopGoal,
) -> (ExecuteScoopResult, Vec<f32>, Vec<Vec<f64>>) {
    let (goal_id, response) =
        tokio::time::timeout(support::DELIVERY_TIMEOUT, c.client.async_send_goal(goal))
            .await
            .expect("goal response")
            .expect("goal sent");
    assert!(response.accepted, "goal rejected");
    let feedback = c.client.feedback_stream(goal_id);
    let commands = c.commands.async_stream();
    let result = c.client.async_request_result(goal_id);
    futures::pin_mut!(feedback, commands, result);
    let (mut progress, mut seen) = (Vec::new(), Vec::new());
    let deadline = tokio::time::sleep(Duration::from_secs(90));
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            r = &mut result => {
                let (_status, r) = r.expect("result");
                return (r, progress, seen);
            }
            Some(Ok(f)) = feedback.next() => progress.push(f.progress),
            Some(Ok((cmd, _))) = commands.next() => {
                assert_eq!(cmd.points.len(), 1, "one point per streamed command");
                seen.push(cmd.points[0].positions.clone());
            }
            _ = &mut deadline => panic!("no result within 90 s"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_node_scoops_on_the_mock_arm_and_refuses_a_malformed_goal() {
    support::require_private_network();
    support::init_logging();
    const DOMAIN: u16 = 41;
    let _arm = spawn(
        "scoop_mock_arm",
        DOMAIN,
        &["--soil-surface", "0.10", "--soil-stiffness", "150"],
    );
    let _controller = spawn("scoop_controller", DOMAIN, &[]);
    let platform = platform();
    let c = connect(DOMAIN, &platform).await;

    let (result, progress, commands) = execute(&c, scoop_goal(&platform)).await;
    assert_eq!(result.status, scoop_status::SUCCEEDED, "{result:?}");
    // Hard impedance (750 N/m) against 150 N/m of soil: the tip settles at
    // 0.05 * 750 / 900 = 41.7 mm, as in-process (tests/execution.rs).
    assert!(
        (result.achieved_depth - 0.0417).abs() < 3e-3,
        "depth {}",
        result.achieved_depth
    );
    assert!(result.max_force > 1.0, "{result:?}");
    assert!(progress.len() >= 20, "{} feedback messages", progress.len());
    assert!(
        progress.windows(2).all(|w| w[1] >= w[0]),
        "progress went back: {progress:?}"
    );
    assert!(*progress.last().unwrap() > 0.9, "{progress:?}");
    // Every command that crossed the wire is inside the joint limits.
    assert!(commands.len() > 500, "{} commands", commands.len());
    for q in &commands {
        assert!(
            platform.arm.within_limits(q),
            "command {q:?} outside the joint limits"
        );
    }
    // The arm ends at the measurement pose.
    // The newest joint state: read for half a second past the queued ones.
    let state = {
        let stream = c.joint_states.async_stream();
        futures::pin_mut!(stream);
        let mut newest = None;
        let window = tokio::time::sleep(Duration::from_millis(500));
        tokio::pin!(window);
        loop {
            tokio::select! {
                Some(Ok((s, _))) = stream.next() => newest = Some(s),
                _ = &mut window => break,
            }
        }
        newest.expect("joint states keep coming")
    };
    let q = interfaces::joints_in_order(&platform, &state).unwrap();
    let tip = platform.tray_from_base * platform.arm.fk(&q).unwrap();
    let m = &platform.config.measurement_pose;
    assert!(
        (tip.translation.vector - Vector3::from(m.xyz)).norm() < 0.015,
        "arm ended at {}",
        tip.translation.vector
    );

    // A malformed goal is accepted and ends at once, aborted with the reason.
    let empty = ExecuteScoopGoal {
        trajectory: ScoopTrajectory {
            header: Header::new(Time::now(), frames::TRAY),
            ..Default::default()
        },
    };
    let (result, _, _) = execute(&c, empty).await;
    assert_eq!(result.status, scoop_status::ABORTED);
    assert!(
        result.reason.contains("malformed trajectory") && result.reason.contains("no poses"),
        "{}",
        result.reason
    );
    c.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_node_stops_when_the_arm_stops_reporting() {
    support::require_private_network();
    support::init_logging();
    const DOMAIN: u16 = 42;
    // The driver hangs 4 s after it starts: joint states stop.
    let _arm = spawn("scoop_mock_arm", DOMAIN, &["--stall-after", "4"]);
    let _controller = spawn("scoop_controller", DOMAIN, &[]);
    let platform = platform();
    let c = connect(DOMAIN, &platform).await;
    let (result, _, _) = execute(&c, scoop_goal(&platform)).await;
    assert_eq!(result.status, scoop_status::ABORTED, "{result:?}");
    assert!(result.reason.contains("stale"), "{}", result.reason);
    c.shutdown().await;
}
