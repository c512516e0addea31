//! The controller node (`scoop_controller`) against the mock arm driver
//! (`scoop_mock_arm`), each its own process, over DDS in a private network
//! namespace; this test is the ExecuteScoop client, as the planner will be.
//! The UR5e streams JointTrajectory commands; the WAM, switched to a
//! forward_position_controller by its platform file only, Float64MultiArray.

use std::time::Duration;

use futures::StreamExt;
use nalgebra::Vector3;
use scoop_controller::Platform;
use scoop_msgs::action::{
    ExecuteScoop, ExecuteScoopFeedback, ExecuteScoopGoal, ExecuteScoopResult,
};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::msg::{scoop_status, ScoopTrajectory};
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::std_msgs::{Float64MultiArray, Header};
use scoop_msgs::trajectory_msgs::JointTrajectory;
use scoop_ros::context::{DiscoveryRange, RosEnvironment};
use scoop_ros::names::{actions, frames};
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests::controller::{
    joint_motion_over_a_second, newest_joints, scoop_goal, PlatformFile, SOIL, UR5E,
};
use scoop_system_tests::{self as support, ChildGuard};

/// A mock arm and the controller node, as processes on a shipped platform
/// file (with `edits`), and a client connected to both.
struct Suite {
    c: Client,
    file: PlatformFile,
    _processes: [ChildGuard; 2],
}

impl Suite {
    /// Checks first that this runs in the private network namespace.
    async fn start(shipped: &str, edits: &[(&str, &str)], domain: u16, arm_args: &[&str]) -> Self {
        support::require_private_network();
        support::init_logging();
        let file = PlatformFile::new(shipped, domain, edits);
        let processes = file.spawn_arm_and_controller(domain, arm_args);
        let c = connect(domain, &file.platform).await;
        Self {
            c,
            file,
            _processes: processes,
        }
    }

    /// The client leaves first, then the processes are stopped.
    async fn shutdown(self) {
        self.c.shutdown().await;
    }
}

struct Client {
    node: SuiteNode,
    client: ros2_client::action::ActionClient<
        ExecuteScoopGoal,
        ExecuteScoopResult,
        ExecuteScoopFeedback,
    >,
    joint_states: ros2_client::Subscription<JointState>,
    trajectories: ros2_client::Subscription<JointTrajectory>,
    forwards: ros2_client::Subscription<Float64MultiArray>,
}

async fn connect(domain: u16, platform: &Platform) -> Client {
    let env = RosEnvironment {
        domain_id: domain,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    };
    let c = &platform.config.controller;
    let mut node = SuiteNode::new(&env, "/test", "scoop_client").unwrap();
    let client = node
        .action_client::<ExecuteScoop>(actions::EXECUTE_SCOOP)
        .unwrap();
    let joint_states = node
        .subscription::<JointState>(&c.joint_states_topic, qos::sensor_data_qos())
        .unwrap();
    let trajectories = node
        .subscription::<JointTrajectory>(&c.joint_trajectory_topic, qos::default_qos())
        .unwrap();
    let forwards = node
        .subscription::<Float64MultiArray>(&c.forward_position_topic, qos::default_qos())
        .unwrap();
    // Which waits finished, for the message if discovery times out.
    let done = std::sync::Mutex::new(Vec::new());
    let mark = |what: &'static str| done.lock().unwrap().push(what);
    let ready = async {
        futures::join!(
            async {
                node.wait_for_action_server(&client).await;
                mark("action server")
            },
            // The arm is up once its joint states arrive.
            async {
                joint_states.async_take().await.expect("joint state");
                mark("joint states")
            },
        );
        // Give the controller a moment to have joint states too.
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    if tokio::time::timeout(support::DELIVERY_TIMEOUT, ready)
        .await
        .is_err()
    {
        panic!(
            "controller, arm and client did not discover each other; done: {:?}",
            done.lock().unwrap()
        );
    }
    Client {
        node,
        client,
        joint_states,
        trajectories,
        forwards,
    }
}

/// What one goal produced, as the client saw it.
struct Seen {
    result: ExecuteScoopResult,
    progress: Vec<f32>,
    /// Positions of every streamed command, per interface.
    trajectory_commands: Vec<Vec<f64>>,
    forward_commands: Vec<Vec<f64>>,
}

impl Client {
    /// Sends a goal and follows it to its result.
    async fn execute(&self, goal: ExecuteScoopGoal) -> Seen {
        let (goal_id, response) =
            tokio::time::timeout(support::DELIVERY_TIMEOUT, self.client.async_send_goal(goal))
                .await
                .expect("goal response")
                .expect("goal sent");
        assert!(response.accepted, "goal rejected");
        let feedback = self.client.feedback_stream(goal_id);
        let trajectories = self.trajectories.async_stream();
        let forwards = self.forwards.async_stream();
        let result = self.client.async_request_result(goal_id);
        futures::pin_mut!(feedback, trajectories, forwards, result);
        let mut seen = Seen {
            result: Default::default(),
            progress: Vec::new(),
            trajectory_commands: Vec::new(),
            forward_commands: Vec::new(),
        };
        let deadline = tokio::time::sleep(Duration::from_secs(90));
        tokio::pin!(deadline);
        loop {
            tokio::select! {
                r = &mut result => {
                    seen.result = r.expect("result").1;
                    return seen;
                }
                Some(Ok(f)) = feedback.next() => seen.progress.push(f.progress),
                Some(Ok((cmd, _))) = trajectories.next() => {
                    assert_eq!(cmd.points.len(), 1, "one point per streamed command");
                    seen.trajectory_commands.push(cmd.points[0].positions.clone());
                }
                Some(Ok((cmd, _))) = forwards.next() => seen.forward_commands.push(cmd.data),
                _ = &mut deadline => panic!("no result within 90 s"),
            }
        }
    }

    async fn newest_joints(&self, platform: &Platform) -> Vec<f64> {
        newest_joints(&self.joint_states, platform).await
    }

    async fn shutdown(self) {
        drop((
            self.client,
            self.joint_states,
            self.trajectories,
            self.forwards,
        ));
        self.node.shutdown().await;
    }
}

/// A scoop against the mock soil succeeds at the depth the impedance and
/// the soil balance at, every streamed command is within the joint limits,
/// and the arm ends at the measurement pose.
fn check_scoop(platform: &Platform, seen: &Seen, commands: &[Vec<f64>], final_joints: &[f64]) {
    let r = &seen.result;
    assert_eq!(r.status, scoop_status::SUCCEEDED, "{r:?}");
    // Hard impedance (750 N/m) against 150 N/m of soil: the tip settles at
    // 0.05 * 750 / 900 = 41.7 mm, as in-process (nodes/controller/tests/execution.rs).
    assert!(
        (r.achieved_depth - 0.0417).abs() < 3e-3,
        "depth {}",
        r.achieved_depth
    );
    assert!(r.max_force > 1.0, "{r:?}");
    assert!(
        seen.progress.len() >= 20,
        "{} feedback messages",
        seen.progress.len()
    );
    assert!(
        seen.progress.windows(2).all(|w| w[1] >= w[0]),
        "progress went back: {:?}",
        seen.progress
    );
    assert!(*seen.progress.last().unwrap() > 0.9, "{:?}", seen.progress);
    assert!(commands.len() > 500, "{} commands", commands.len());
    for q in commands {
        assert!(
            platform.arm.within_limits(q),
            "command {q:?} outside the joint limits"
        );
    }
    let tip = platform.tray_from_base * platform.arm.fk(final_joints).unwrap();
    let m = &platform.config.measurement_pose;
    assert!(
        (tip.translation.vector - Vector3::from(m.xyz)).norm() < 0.015,
        "arm ended at {}",
        tip.translation.vector
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_node_scoops_on_a_mock_ur5e_and_refuses_a_malformed_goal() {
    let s = Suite::start(UR5E, &[], 41, &SOIL).await;
    let (c, platform) = (&s.c, &s.file.platform);

    // While the scoop runs, a second goal is rejected at once.
    let (seen, second) = futures::join!(c.execute(scoop_goal(platform)), async {
        tokio::time::sleep(Duration::from_secs(2)).await;
        tokio::time::timeout(
            Duration::from_secs(5),
            c.client.async_send_goal(scoop_goal(platform)),
        )
        .await
    });
    let (_, second) = second
        .expect("a prompt answer to the second goal")
        .expect("second goal sent");
    assert!(
        !second.accepted,
        "a second goal was accepted while a scoop ran"
    );
    assert!(
        seen.forward_commands.is_empty(),
        "the UR5e platform streams trajectories only"
    );
    check_scoop(
        platform,
        &seen,
        &seen.trajectory_commands,
        &c.newest_joints(platform).await,
    );

    // A malformed goal is accepted and ends at once, aborted with the reason.
    let empty = ExecuteScoopGoal {
        trajectory: ScoopTrajectory {
            header: Header::new(Time::now(), frames::TRAY),
            ..Default::default()
        },
    };
    let r = c.execute(empty).await.result;
    assert_eq!(r.status, scoop_status::ABORTED);
    assert!(
        r.reason.contains("malformed trajectory") && r.reason.contains("no poses"),
        "{}",
        r.reason
    );
    s.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_node_drives_a_mock_wam_through_a_forward_position_controller() {
    let s = Suite::start(
        "config/platforms/owlat_wam.yaml",
        &[(
            "command_interface: joint_trajectory",
            "command_interface: forward_position",
        )],
        43,
        &SOIL,
    )
    .await;
    let (c, platform) = (&s.c, &s.file.platform);
    let seen = c.execute(scoop_goal(platform)).await;
    assert!(
        seen.trajectory_commands.is_empty(),
        "forward_position streams Float64MultiArray only"
    );
    assert!(seen.forward_commands.iter().all(|q| q.len() == 7));
    check_scoop(
        platform,
        &seen,
        &seen.forward_commands,
        &c.newest_joints(platform).await,
    );
    s.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_controller_node_stops_when_the_arm_stops_reporting() {
    // The driver hangs 4 s after it starts: joint states stop.
    let s = Suite::start(UR5E, &[], 42, &["--stall-after", "4"]).await;
    let (c, platform) = (&s.c, &s.file.platform);
    let r = c.execute(scoop_goal(platform)).await.result;
    assert_eq!(r.status, scoop_status::ABORTED, "{r:?}");
    assert!(r.reason.contains("stale"), "{}", r.reason);
    s.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_canceled_scoop_stops_and_holds_the_arm() {
    let s = Suite::start(UR5E, &[], 44, &SOIL).await;
    let (c, platform) = (&s.c, &s.file.platform);
    let (goal_id, response) = tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        c.client.async_send_goal(scoop_goal(platform)),
    )
    .await
    .expect("goal response")
    .expect("goal sent");
    assert!(response.accepted);
    tokio::time::sleep(Duration::from_secs(3)).await;
    let cancel = tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        c.client
            .async_cancel_goal(goal_id, ros2_client::builtin_interfaces::Time::ZERO),
    )
    .await
    .expect("cancel response")
    .expect("cancel sent");
    assert_eq!(cancel.goals_canceling.len(), 1, "{cancel:?}");
    let (status, r) = tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        c.client.async_request_result(goal_id),
    )
    .await
    .expect("result")
    .expect("result");
    assert_eq!(status, ros2_client::action_msgs::GoalStatusEnum::Canceled);
    assert!(r.reason.contains("canceled"), "{}", r.reason);
    // Held: the arm no longer moves once it has caught up with the hold command.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let moved = joint_motion_over_a_second(&c.joint_states, platform).await;
    assert!(moved < 1e-4, "the arm moved {moved} rad after the cancel");
    s.shutdown().await;
}
