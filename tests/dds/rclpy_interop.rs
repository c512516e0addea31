//! The suite against the ROS 2 users actually run: rclpy 7.1 (Jazzy) on
//! rmw_fastrtps_cpp, with scoop_msgs colcon-built from msgs/
//! (tests/peers/rclpy_peer.py through scripts/jazzy-run), in a private
//! network namespace. Our side uses the Fast DDS service mapping, as it does
//! by default.
//!
//! Messages, QoS profiles, services, actions (against the controller node
//! and against an rclpy action server) and parameter files.

use std::collections::BTreeSet;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::action_msgs::GoalStatusEnum;
use scoop_msgs::action::{ExecuteScoop, ExecuteScoopGoal, RunEpisode};
use scoop_msgs::builtin_interfaces::Time;
use scoop_msgs::msg::{scoop_status, ScoopTrajectory};
use scoop_msgs::sensor_msgs::JointState;
use scoop_msgs::srv::{CaptureObservation, MeasureVolume, ResetTerrain};
use scoop_msgs::std_msgs::{Header, String as StringMsg};
use scoop_msgs::{RosAction, RosMessage, RosService};
use scoop_ros::context::RosEnvironment;
use scoop_ros::names::{actions, frames, services};
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests::controller::{
    joint_motion_over_a_second, scoop_goal, PlatformFile, SOIL, UR5E,
};
use scoop_system_tests::goldens::{decode, golden_samples, goldens_of};
use scoop_system_tests::rclpy::rclpy_peer;
use scoop_system_tests::{self as support};
use serde_json::Value;
use tokio::sync::mpsc;

fn start(domain: u16, name: &str) -> SuiteNode {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: domain,
        ..Default::default()
    };
    SuiteNode::new(&env, "/test", name).unwrap()
}

// --- every message type, both ways -------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Direction {
    RclpyToRust,
    RustToRclpy,
}

/// Which golden case of a type arrived, or what arrived instead.
type Arrival = (String, Direction, Result<usize, String>);

/// One message type's crossing: a subscription checking what rclpy sends,
/// a publisher sending both golden cases, and a check of what rclpy got.
struct Crossing {
    tasks: [tokio::task::JoinHandle<()>; 2],
    peer_received: Box<dyn Fn(&Value) -> Result<usize, String> + Send>,
}

fn cross<T: RosMessage>(
    node: &mut SuiteNode,
    arrivals: mpsc::UnboundedSender<Arrival>,
) -> Crossing {
    let name = T::ros_type_name();
    let topic = |direction: &str| format!("/interop/{direction}/{}/{}", T::PACKAGE, T::NAME);
    let cases: Vec<T> = golden_samples::<T>();
    let which = {
        let cases = cases.clone();
        move |msg: &T| {
            cases
                .iter()
                .position(|c| c == msg)
                .ok_or_else(|| format!("{msg:?} is neither golden case"))
        }
    };
    let subscription = node
        .subscription::<T>(&topic("to_rust"), qos::default_qos())
        .unwrap();
    let publisher = node
        .publisher::<T>(&topic("to_rclpy"), qos::default_qos())
        .unwrap();
    let receive = tokio::spawn({
        let (name, which) = (name.clone(), which.clone());
        async move {
            loop {
                let arrival = match subscription.async_take().await {
                    Ok((msg, _)) => which(&msg),
                    Err(e) => Err(format!("receive: {e:?}")),
                };
                if arrivals
                    .send((name.clone(), Direction::RclpyToRust, arrival))
                    .is_err()
                {
                    break;
                }
            }
        }
    });
    let send = tokio::spawn(async move {
        for i in 0.. {
            if let Err(e) = publisher
                .async_publish(cases[i % cases.len()].clone())
                .await
            {
                log::warn!("publish {}: {e:?}", T::ros_type_name());
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
    });
    Crossing {
        tasks: [receive, send],
        peer_received: Box::new(move |v| {
            which(&serde_json::from_value(v.clone()).map_err(|e| e.to_string())?)
        }),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_message_type_crosses_between_rclpy_and_rust_both_ways() {
    let mut node = start(61, "interop_messages");
    let (tx, mut arrivals) = mpsc::unbounded_channel();
    let mut crossings = std::collections::BTreeMap::new();
    macro_rules! add {
        ($ty:ty) => {
            // Service and action messages cross in their own tests.
            if <$ty as RosMessage>::INTERFACE == "msg" {
                crossings.insert(
                    <$ty as RosMessage>::ros_type_name(),
                    cross::<$ty>(&mut node, tx.clone()),
                );
            }
        };
    }
    scoop_msgs::for_each_message_type!(add);
    assert_eq!(crossings.len(), 37, "message types (project + standard)");

    let goldens = support::repo_root().join("msgs/tests/golden/cdr_golden.json");
    let mut peer = rclpy_peer(61, &["topics", "--goldens", goldens.to_str().unwrap()]);
    let mut missing: BTreeSet<(String, Direction, usize)> = crossings
        .keys()
        .flat_map(|t| {
            [Direction::RclpyToRust, Direction::RustToRclpy]
                .into_iter()
                .flat_map(move |d| (0..2).map(move |i| (t.clone(), d, i)))
        })
        .collect();
    let mut failures = Vec::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(90);
    while !missing.is_empty() && tokio::time::Instant::now() < deadline {
        let arrival = tokio::select! {
            Some(a) = arrivals.recv() => a,
            Some(line) = peer.next_within(Duration::from_secs(5)) => {
                let (Some(t), Some(v)) = (line["type"].as_str(), line.get("value")) else { continue };
                let check = crossings.get(t).map(|c| (c.peer_received)(v))
                    .unwrap_or_else(|| Err(format!("rclpy received a type we never sent: {t}")));
                (t.to_string(), Direction::RustToRclpy, check)
            }
            _ = tokio::time::sleep(Duration::from_secs(1)) => continue,
        };
        match arrival {
            (t, d, Ok(i)) => {
                missing.remove(&(t, d, i));
            }
            (t, d, Err(e)) => failures.push(format!("{t} {d:?}: {e}")),
        }
    }
    for c in crossings.into_values() {
        for task in c.tasks {
            task.abort();
            let _ = task.await;
        }
    }
    drop(arrivals);
    node.shutdown().await;
    assert!(
        failures.is_empty(),
        "{} wrong messages:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(
        missing.is_empty(),
        "{} never arrived: {missing:?}",
        missing.len()
    );
}

// --- QoS profiles ---------------------------------------------------------------

fn text(data: &str) -> StringMsg {
    StringMsg { data: data.into() }
}

/// Strings that arrive on `subscription` within `window`.
async fn receive_for(
    subscription: &ros2_client::Subscription<StringMsg>,
    window: Duration,
) -> Vec<String> {
    let stream = subscription.async_stream();
    futures::pin_mut!(stream);
    let mut got = Vec::new();
    let end = tokio::time::sleep(window);
    tokio::pin!(end);
    loop {
        tokio::select! {
            Some(Ok((m, _))) = stream.next() => got.push(m.data),
            _ = &mut end => return got,
        }
    }
}

/// The first `n` strings on `subscription`, within the delivery timeout.
async fn receive_n(subscription: &ros2_client::Subscription<StringMsg>, n: usize) -> Vec<String> {
    let stream = subscription.async_stream().take(n);
    tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        stream.map(|r| r.expect("receive").0.data).collect(),
    )
    .await
    .unwrap_or_else(|_| {
        panic!(
            "fewer than {n} messages within {:?}",
            support::DELIVERY_TIMEOUT
        )
    })
}

/// Publishes `data` every 100 ms until the returned task is aborted.
fn keep_publishing(
    publisher: ros2_client::Publisher<StringMsg>,
    data: &'static str,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            let _ = publisher.async_publish(text(data)).await;
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
}

async fn stop(task: tokio::task::JoinHandle<()>) {
    task.abort();
    let _ = task.await;
}

/// Our writer with `writer_qos` against an rclpy subscriber with
/// `profile` on `topic`: rclpy reports the incompatible `policy` (so the
/// endpoints did discover each other) and receives nothing.
async fn our_writer_never_reaches_rclpy(
    node: &mut SuiteNode,
    domain: u16,
    topic: &str,
    writer_qos: ros2_client::QosProfile,
    profile: &str,
    policy: &str,
) {
    let mut subscriber = rclpy_peer(
        domain,
        &["qos-subscribe", "--profile", profile, "--topic", topic],
    );
    let task = keep_publishing(
        node.publisher::<StringMsg>(topic, writer_qos).unwrap(),
        "must not arrive",
    );
    let event = subscriber.expect("event").await;
    assert_eq!(event["event"], "incompatible_qos");
    assert!(
        event["policy"].as_str().unwrap().contains(policy),
        "{event}"
    );
    while let Some(line) = subscriber.next_within(Duration::from_secs(3)).await {
        assert!(
            line.get("data").is_none(),
            "our writer reached rclpy's {profile} reader on {topic}: {line}"
        );
    }
    stop(task).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rclpy_default_and_sensor_data_profiles_match_ours_both_ways() {
    let mut node = start(62, "interop_qos");
    // rclpy publishers -> our subscribers.
    let default_in = node
        .subscription::<StringMsg>("/interop/qos/default_in", qos::default_qos())
        .unwrap();
    let sensor_in = node
        .subscription::<StringMsg>("/interop/qos/sensor_in", qos::sensor_data_qos())
        .unwrap();
    let _p1 = rclpy_peer(
        62,
        &[
            "qos-publish",
            "--profile",
            "default",
            "--topic",
            "/interop/qos/default_in",
        ],
    );
    let _p2 = rclpy_peer(
        62,
        &[
            "qos-publish",
            "--profile",
            "sensor_data",
            "--topic",
            "/interop/qos/sensor_in",
        ],
    );
    let (a, b) = futures::join!(receive_n(&default_in, 3), receive_n(&sensor_in, 3));
    assert!(
        a.iter().all(|m| m.starts_with("/interop/qos/default_in#")),
        "{a:?}"
    );
    assert!(
        b.iter().all(|m| m.starts_with("/interop/qos/sensor_in#")),
        "{b:?}"
    );

    // Our publishers -> rclpy subscribers.
    let mut s1 = rclpy_peer(
        62,
        &[
            "qos-subscribe",
            "--profile",
            "default",
            "--topic",
            "/interop/qos/default_out",
        ],
    );
    let mut s2 = rclpy_peer(
        62,
        &[
            "qos-subscribe",
            "--profile",
            "sensor_data",
            "--topic",
            "/interop/qos/sensor_out",
        ],
    );
    let t1 = keep_publishing(
        node.publisher::<StringMsg>("/interop/qos/default_out", qos::default_qos())
            .unwrap(),
        "reliable from rust",
    );
    let t2 = keep_publishing(
        node.publisher::<StringMsg>("/interop/qos/sensor_out", qos::sensor_data_qos())
            .unwrap(),
        "best effort from rust",
    );
    let (l1, l2) = futures::join!(s1.expect("data"), s2.expect("data"));
    assert_eq!(l1["data"], "reliable from rust");
    assert_eq!(l2["data"], "best effort from rust");
    stop(t1).await;
    stop(t2).await;
    drop((default_in, sensor_in));
    node.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn best_effort_writers_never_reach_reliable_readers_either_way() {
    let mut node = start(63, "interop_qos_mismatch");
    // rclpy's sensor-data publisher vs our reliable subscriber: rclpy sees
    // our reader and reports the incompatible reliability; nothing arrives.
    let reliable_in = node
        .subscription::<StringMsg>("/interop/qos/mismatch_in", qos::default_qos())
        .unwrap();
    let mut publisher = rclpy_peer(
        63,
        &[
            "qos-publish",
            "--profile",
            "sensor_data",
            "--topic",
            "/interop/qos/mismatch_in",
        ],
    );
    let event = publisher.expect("event").await;
    assert_eq!(event["event"], "incompatible_qos");
    assert!(
        event["policy"].as_str().unwrap().contains("RELIABILITY"),
        "{event}"
    );
    let got = receive_for(&reliable_in, Duration::from_secs(3)).await;
    assert!(
        got.is_empty(),
        "a BEST_EFFORT rclpy writer reached a RELIABLE reader: {got:?}"
    );

    // Our sensor-data publisher vs rclpy's default (reliable) subscriber.
    our_writer_never_reaches_rclpy(
        &mut node,
        63,
        "/interop/qos/mismatch_out",
        qos::sensor_data_qos(),
        "default",
        "RELIABILITY",
    )
    .await;
    drop(reliable_in);
    node.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn latched_samples_reach_late_joiners_both_ways_and_volatile_writers_do_not_match() {
    let mut node = start(64, "interop_latched");
    // Ours latched, published once; rclpy's TRANSIENT_LOCAL subscriber joins late.
    let latched_out = node
        .publisher::<StringMsg>("/interop/qos/latched_out", qos::latched_qos())
        .unwrap();
    latched_out
        .async_publish(text("latched from rust"))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let mut late = rclpy_peer(
        64,
        &[
            "qos-subscribe",
            "--profile",
            "latched",
            "--topic",
            "/interop/qos/latched_out",
        ],
    );
    assert_eq!(late.expect("data").await["data"], "latched from rust");

    // rclpy's latched publisher sends once; our latched subscriber joins late.
    let mut publisher = rclpy_peer(
        64,
        &[
            "qos-publish",
            "--profile",
            "latched",
            "--topic",
            "/interop/qos/latched_in",
            "--count",
            "1",
        ],
    );
    publisher.expect("published").await;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let latched_in = node
        .subscription::<StringMsg>("/interop/qos/latched_in", qos::latched_qos())
        .unwrap();
    assert_eq!(
        receive_n(&latched_in, 1).await,
        ["/interop/qos/latched_in#0"]
    );

    // A VOLATILE writer cannot serve a TRANSIENT_LOCAL reader.
    our_writer_never_reaches_rclpy(
        &mut node,
        64,
        "/interop/qos/volatile_out",
        qos::default_qos(),
        "latched",
        "DURABILITY",
    )
    .await;
    drop((latched_out, latched_in));
    node.shutdown().await;
}

// --- services ------------------------------------------------------------------------

/// `S` both ways: an rclpy server answers our client (golden case 0), and
/// our server answers an rclpy client (golden case 1); each side checks
/// every field of what it received.
async fn service_round_trips<S: RosService>(domain: u16, service: &str) {
    let requests = goldens_of::<S::Request>();
    let responses = goldens_of::<S::Response>();
    let type_name = format!("{}/srv/{}", S::PACKAGE, S::NAME);
    let mut node = start(domain, "interop_service");

    // rclpy server, our client.
    let mut server = rclpy_peer(
        domain,
        &[
            "service-server",
            "--service",
            service,
            "--type",
            &type_name,
            "--response",
            &responses[0].0.to_string(),
        ],
    );
    let client = node.service_client::<S>(service).unwrap();
    tokio::time::timeout(support::DELIVERY_TIMEOUT, node.wait_for_service(&client))
        .await
        .expect("rclpy's server discovered");
    let response = tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        client.async_call_service(requests[0].1.clone()),
    )
    .await
    .expect("a response in time")
    .expect("a response");
    assert_eq!(response, responses[0].1, "{type_name} response from rclpy");
    let served = server.expect("request").await;
    assert_eq!(
        decode::<S::Request>(&served["request"]),
        requests[0].1,
        "{type_name} request at rclpy"
    );
    drop((server, client));

    // Our server, rclpy client.
    let ours = node
        .service_server::<S>(&format!("{service}_rust"))
        .unwrap();
    let answer = responses[1].1.clone();
    let serve = async {
        let (id, request) = ours.async_receive_request().await.expect("request");
        ours.async_send_response(id, answer)
            .await
            .expect("response sent");
        request
    };
    let mut client = rclpy_peer(
        domain,
        &[
            "service-client",
            "--service",
            &format!("{service}_rust"),
            "--type",
            &type_name,
            "--request",
            &requests[1].0.to_string(),
        ],
    );
    let request = tokio::time::timeout(support::DELIVERY_TIMEOUT, serve)
        .await
        .expect("rclpy's request");
    assert_eq!(request, requests[1].1, "{type_name} request from rclpy");
    let answered = client.expect("response").await;
    assert_eq!(
        decode::<S::Response>(&answered["response"]),
        responses[1].1,
        "{type_name} response at rclpy"
    );
    drop(ours);
    node.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn capture_observation_round_trips_with_rclpy_both_ways() {
    service_round_trips::<CaptureObservation>(65, services::CAPTURE_OBSERVATION).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measure_volume_round_trips_with_rclpy_both_ways() {
    service_round_trips::<MeasureVolume>(66, services::MEASURE_VOLUME).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reset_terrain_round_trips_with_rclpy_both_ways() {
    service_round_trips::<ResetTerrain>(71, services::RESET_TERRAIN).await;
}

// --- actions -------------------------------------------------------------------------

/// rclpy's GoalStatus codes (action_msgs/msg/GoalStatus).
const GOAL_SUCCEEDED: i64 = 4;
const GOAL_CANCELED: i64 = 5;
const GOAL_ABORTED: i64 = 6;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_rclpy_action_client_drives_the_controller_node() {
    let domain = 67;
    let mut node = start(domain, "interop_arm_watch");
    let file = PlatformFile::new(UR5E, domain, &[]);
    let _processes = file.spawn_arm_and_controller(domain, &SOIL);
    let platform = &file.platform;
    let joint_states = node
        .subscription::<JointState>(
            &platform.config.controller.joint_states_topic,
            qos::sensor_data_qos(),
        )
        .unwrap();
    tokio::time::timeout(support::DELIVERY_TIMEOUT, joint_states.async_take())
        .await
        .expect("the arm is up")
        .expect("joint state");

    // Goals as rclpy reads them: the JSON of our messages.
    let goal_file = |name: &str, goal: &ExecuteScoopGoal| {
        let path =
            std::env::temp_dir().join(format!("rclpy_goal_{}_{name}.json", std::process::id()));
        std::fs::write(&path, serde_json::to_string(goal).unwrap()).unwrap();
        path.to_str().unwrap().to_string()
    };
    let valid = goal_file("valid", &scoop_goal(platform));
    let malformed = goal_file(
        "malformed",
        &ExecuteScoopGoal {
            trajectory: ScoopTrajectory {
                header: Header::new(Time::now(), frames::TRAY),
                ..Default::default()
            },
        },
    );
    // The same scoop again, canceled 3 s after it is sent.
    let canceled = format!("{valid}@3");
    let mut client = rclpy_peer(
        domain,
        &[
            "action-client",
            "--action",
            actions::EXECUTE_SCOOP,
            "--type",
            "scoop_msgs/action/ExecuteScoop",
            "--goal",
            &valid,
            "--goal",
            &malformed,
            "--goal",
            &canceled,
        ],
    );

    // Run 0: succeeds, with feedback all along.
    let mut progress = Vec::new();
    let outcome = loop {
        let line = client.expect("run").await;
        assert_eq!(line["run"], 0, "{line}");
        if let Some(accepted) = line.get("accepted") {
            assert_eq!(accepted, true);
        } else if let Some(f) = line.get("feedback") {
            progress.push(f["progress"].as_f64().unwrap());
        } else if line.get("status").is_some() {
            break line;
        }
    };
    assert_eq!(outcome["status"], GOAL_SUCCEEDED, "{outcome}");
    let result = &outcome["result"];
    assert_eq!(result["status"], scoop_status::SUCCEEDED, "{result}");
    // Hard impedance against 150 N/m of mock soil: 41.7 mm, as over our own client.
    assert!(
        (result["achieved_depth"].as_f64().unwrap() - 0.0417).abs() < 3e-3,
        "{result}"
    );
    assert!(progress.len() >= 20, "{} feedback messages", progress.len());
    assert!(progress.windows(2).all(|w| w[1] >= w[0]), "{progress:?}");

    // Run 1: accepted, then aborted with the reason.
    let outcome = client.expect("status").await;
    assert_eq!(
        (outcome["run"].as_i64(), outcome["status"].as_i64()),
        (Some(1), Some(GOAL_ABORTED)),
        "{outcome}"
    );
    let reason = outcome["result"]["reason"].as_str().unwrap();
    assert!(
        reason.contains("malformed trajectory") && reason.contains("no poses"),
        "{reason}"
    );

    // Run 2: the cancel is accepted, the goal ends canceled and the arm holds.
    let cancel = client.expect("cancel").await;
    assert_eq!(cancel["cancel"]["return_code"], 0, "{cancel}");
    assert_eq!(cancel["cancel"]["goals_canceling"], 1, "{cancel}");
    let outcome = client.expect("status").await;
    assert_eq!(
        (outcome["run"].as_i64(), outcome["status"].as_i64()),
        (Some(2), Some(GOAL_CANCELED)),
        "{outcome}"
    );
    assert!(
        outcome["result"]["reason"]
            .as_str()
            .unwrap()
            .contains("canceled"),
        "{outcome}"
    );
    tokio::time::sleep(Duration::from_millis(300)).await;
    let moved = joint_motion_over_a_second(&joint_states, platform).await;
    assert!(
        moved < 1e-4,
        "the arm moved {moved} rad after rclpy's cancel"
    );
    drop(joint_states);
    node.shutdown().await;
}

/// Our action client sends `A`'s golden goal to an rclpy action server,
/// which checks nothing and answers with golden feedback and result; both
/// sides' receipts are compared field by field.
async fn our_action_client_against_rclpy<A: RosAction>(domain: u16, action: &str) {
    let goals = goldens_of::<A::Goal>();
    let feedbacks = goldens_of::<A::Feedback>();
    let results = goldens_of::<A::Result>();
    let mut node = start(domain, "interop_action_client");
    let mut server = rclpy_peer(
        domain,
        &[
            "action-server",
            "--action",
            action,
            "--type",
            &format!("{}/action/{}", A::PACKAGE, A::NAME),
            "--feedback",
            &feedbacks[0].0.to_string(),
            "--result",
            &results[0].0.to_string(),
            "--feedback-count",
            "20",
        ],
    );
    let client = node.action_client::<A>(action).unwrap();
    tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        node.wait_for_action_server(&client),
    )
    .await
    .expect("rclpy's action server discovered");
    let (goal_id, response) = tokio::time::timeout(
        support::DELIVERY_TIMEOUT,
        client.async_send_goal(goals[0].1.clone()),
    )
    .await
    .expect("goal response in time")
    .expect("goal sent");
    assert!(response.accepted);
    let feedback: Vec<A::Feedback> = {
        let stream = client.feedback_stream(goal_id);
        let result = client.async_request_result(goal_id);
        futures::pin_mut!(stream, result);
        let mut got = Vec::new();
        let (status, value) = loop {
            tokio::select! {
                Some(Ok(f)) = stream.next() => got.push(f),
                r = &mut result => break r.expect("result"),
                _ = tokio::time::sleep(support::DELIVERY_TIMEOUT) => panic!("no result from rclpy"),
            }
        };
        assert_eq!(status, GoalStatusEnum::Succeeded);
        assert_eq!(value, results[0].1, "result from rclpy");
        got
    };
    assert!(!feedback.is_empty(), "no feedback from rclpy");
    assert!(
        feedback.iter().all(|f| *f == feedbacks[0].1),
        "feedback from rclpy: {feedback:?}"
    );
    let goal = server.expect("goal").await;
    assert_eq!(
        decode::<A::Goal>(&goal["goal"]),
        goals[0].1,
        "goal at rclpy"
    );
    drop(client);
    node.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn our_action_clients_run_goals_on_rclpy_action_servers() {
    our_action_client_against_rclpy::<ExecuteScoop>(68, actions::EXECUTE_SCOOP).await;
    our_action_client_against_rclpy::<RunEpisode>(69, actions::RUN_EPISODE).await;
}

// --- parameters ----------------------------------------------------------------------

/// Parameters every rclpy node declares itself, whatever the file says.
const RCLPY_NODE_PARAMETERS: [&str; 2] = ["use_sim_time", "start_type_description_service"];

/// What rclpy declares from `file` for `node`, against ours.
async fn same_parameters_as_rclpy(file: &std::path::Path, node: &str) -> usize {
    let ours = scoop_core::ParamFile::load(file)
        .unwrap()
        .declared_parameters(node);
    let mut peer = rclpy_peer(
        70,
        &[
            "params",
            "--params-file",
            file.to_str().unwrap(),
            "--node",
            node,
        ],
    );
    let line = peer.expect("parameters").await;
    let theirs = line["parameters"].as_object().unwrap();
    for (name, value) in &ours {
        let expected =
            serde_json::json!({"type": value.type_name(), "value": parameter_json(value)});
        assert_eq!(
            theirs.get(name),
            Some(&expected),
            "{} for {node}: {name}",
            file.display()
        );
    }
    for name in theirs.keys() {
        assert!(
            ours.contains_key(name) || RCLPY_NODE_PARAMETERS.contains(&name.as_str()),
            "rclpy has {name} for {node}, we do not"
        );
    }
    ours.len()
}

fn parameter_json(value: &scoop_core::params::ParameterValue) -> Value {
    use scoop_core::params::ParameterValue::*;
    match value {
        Bool(b) => (*b).into(),
        Integer(i) => (*i).into(),
        Double(d) => (*d).into(),
        String(s) => s.clone().into(),
        BoolArray(v) => v.clone().into(),
        IntegerArray(v) => v.clone().into(),
        DoubleArray(v) => v.clone().into(),
        StringArray(v) => v.clone().into(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rclpy_reads_our_parameter_files_as_our_nodes_do() {
    support::require_private_network();
    support::init_logging();
    // The shipped file, for a node of the suite: every value and type alike,
    // and the config our nodes build from it.
    let shipped = support::repo_root().join("config/scoop.yaml");
    let count = same_parameters_as_rclpy(&shipped, "/scoop/planner").await;
    assert!(count >= 20, "{count} parameters");
    let config: scoop_core::ScoopConfig = scoop_core::ParamFile::load(&shipped)
        .unwrap()
        .get("/scoop/planner", "scoop")
        .unwrap();
    assert_eq!(config, scoop_core::ScoopConfig::paper_defaults());

    // rcl's matching rules: wildcards, namespaces, file order.
    let file = std::env::temp_dir().join(format!("rclpy_params_{}.yaml", std::process::id()));
    std::fs::write(
        &file,
        "/**:\n  ros__parameters:\n    rate: 10.0\n    grid: {a: 1, b: 2}\n    names: [a, b]\n\
         /scoop/planner:\n  ros__parameters:\n    rate: 30.0\n    grid: {b: 3}\n    flags: [true, false]\n\
         /*/model:\n  ros__parameters:\n    frame: tray\n\
         scoop:\n  perception:\n    ros__parameters:\n      rate: 5.0\n      ids: [1, 2, 3]\n",
    )
    .unwrap();
    for node in [
        "/scoop/planner",
        "/scoop/model",
        "/scoop/perception",
        "/other",
    ] {
        same_parameters_as_rclpy(&file, node).await;
    }
    let _ = std::fs::remove_file(&file);
}
