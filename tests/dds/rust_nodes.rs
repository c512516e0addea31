//! Two Rust nodes exchange every message type of scoop_msgs over real DDS,
//! and call a service, in a private network namespace.

use std::pin::Pin;
use std::time::Duration;

use futures::Future;
use ros2_client::{Publisher, Subscription};
use scoop_msgs::srv::{MeasureVolume, MeasureVolumeRequest, MeasureVolumeResponse};
use scoop_msgs::RosMessage;
use scoop_ros::context::{DiscoveryRange, RosEnvironment};
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests as support;
use scoop_system_tests::goldens::golden_samples;

type Exchange = Pin<Box<dyn Future<Output = Result<String, String>> + Send>>;

/// Publishes all samples until each has arrived on the other node.
async fn exchange<T: RosMessage>(
    publisher: Publisher<T>,
    subscription: Subscription<T>,
    samples: Vec<T>,
) -> Result<String, String> {
    let name = T::ros_type_name();
    assert!(!samples.is_empty(), "{name}: no samples");
    let mut seen = vec![false; samples.len()];
    let mut tick = tokio::time::interval(Duration::from_millis(250));
    let deadline = tokio::time::sleep(support::DELIVERY_TIMEOUT);
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            _ = tick.tick() => {
                for s in &samples {
                    publisher.async_publish(s.clone()).await.map_err(|e| format!("{name}: publish: {e:?}"))?;
                }
            }
            received = subscription.async_take() => {
                let (msg, _info) = received.map_err(|e| format!("{name}: receive: {e:?}"))?;
                match samples.iter().position(|s| *s == msg) {
                    Some(i) => seen[i] = true,
                    None => return Err(format!("{name}: received a value that was never sent: {msg:?}")),
                }
                if seen.iter().all(|s| *s) {
                    return Ok(name);
                }
            }
            _ = &mut deadline => return Err(format!("{name}: not all samples arrived ({seen:?})")),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_message_type_crosses_dds_between_two_nodes() {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 11,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    };
    let mut talker = SuiteNode::new(&env, "/test", "talker").unwrap();
    let mut listener = SuiteNode::new(&env, "/test", "listener").unwrap();

    let mut exchanges: Vec<Exchange> = Vec::new();
    macro_rules! add_exchange {
        ($ty:ty) => {{
            let topic = format!(
                "/test/{}",
                <$ty as RosMessage>::ros_type_name().replace('/', "_")
            );
            let publisher = talker.publisher::<$ty>(&topic, qos::default_qos()).unwrap();
            let subscription = listener
                .subscription::<$ty>(&topic, qos::default_qos())
                .unwrap();
            exchanges.push(Box::pin(exchange(
                publisher,
                subscription,
                golden_samples::<$ty>(),
            )));
        }};
    }
    scoop_msgs::for_each_message_type!(add_exchange);
    assert_eq!(exchanges.len(), 49);

    let results = futures::future::join_all(exchanges).await;
    let failures: Vec<&String> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    assert!(
        failures.is_empty(),
        "{} types failed:\n{failures:#?}",
        failures.len()
    );

    talker.shutdown().await;
    listener.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measure_volume_service_round_trip() {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 12,
        ..Default::default()
    };
    let mut server_node = SuiteNode::new(&env, "/test", "volume_server").unwrap();
    let mut client_node = SuiteNode::new(&env, "/test", "volume_client").unwrap();
    let server = server_node
        .service_server::<MeasureVolume>("/test/measure_volume")
        .unwrap();
    let client = client_node
        .service_client::<MeasureVolume>("/test/measure_volume")
        .unwrap();

    let serve = async {
        loop {
            let (id, request) = server.async_receive_request().await.expect("request");
            let response = MeasureVolumeResponse {
                success: true,
                message: format!("{}#{}", request.episode_id, request.attempt),
                volume_cm3: 12.5 * request.attempt as f64,
            };
            server
                .async_send_response(id, response)
                .await
                .expect("response");
        }
    };
    let call = async {
        tokio::time::timeout(
            support::DELIVERY_TIMEOUT,
            client_node.wait_for_service(&client),
        )
        .await
        .expect("service discovered");
        let request = MeasureVolumeRequest {
            episode_id: "ep7".into(),
            attempt: 3,
        };
        tokio::time::timeout(
            support::DELIVERY_TIMEOUT,
            client.async_call_service(request),
        )
        .await
        .expect("answer in time")
        .expect("call")
    };
    let response = tokio::select! {
        r = call => r,
        _ = serve => unreachable!("server loop never ends"),
    };
    assert_eq!(
        response,
        MeasureVolumeResponse {
            success: true,
            message: "ep7#3".into(),
            volume_cm3: 37.5
        }
    );
    drop((server, client));
    server_node.shutdown().await;
    client_node.shutdown().await;
}

/// ros2-client's service wait hears of a match only through a discovery
/// event on a channel of eight that drops when full. Here both waits are
/// armed, then left unpolled while twelve publishers match this node's
/// subscriptions (events the request writer's wait ignores, filling its
/// channel) and then the server appears: its event is dropped. ros2-client's
/// wait then never resolves (checked, so the test knows it exercised the
/// loss); the suite's re-arming wait must.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_service_wait_survives_a_dropped_discovery_event() {
    use scoop_msgs::std_msgs::Float64MultiArray;
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 13,
        discovery: DiscoveryRange::Localhost,
        ..Default::default()
    };
    let mut client_node = SuiteNode::new(&env, "/test", "flooded_client").unwrap();
    let mut server_node = SuiteNode::new(&env, "/test", "flooding_server").unwrap();
    let client = client_node
        .service_client::<MeasureVolume>("/test/flooded_volume")
        .unwrap();
    let topics: Vec<String> = (0..12).map(|i| format!("/test/flood_{i}")).collect();
    let subscriptions: Vec<Subscription<Float64MultiArray>> = topics
        .iter()
        .map(|t| {
            client_node
                .subscription::<Float64MultiArray>(t, qos::default_qos())
                .unwrap()
        })
        .collect();
    // Let the two participants' own discovery settle first, so that nothing
    // but the flood reaches the armed waits.
    tokio::time::sleep(Duration::from_secs(2)).await;

    // The waits borrow the node: they end inside this block.
    let (server, publishers) = {
        let ours = client_node.wait_for_service(&client);
        let bare = client.wait_for_service(client_node.node());
        tokio::pin!(ours, bare);
        assert!(futures::poll!(&mut ours).is_pending(), "no server yet");
        assert!(futures::poll!(&mut bare).is_pending(), "no server yet");

        let publishers: Vec<Publisher<Float64MultiArray>> = topics
            .iter()
            .map(|t| {
                server_node
                    .publisher::<Float64MultiArray>(t, qos::default_qos())
                    .unwrap()
            })
            .collect();
        let all_matched = async {
            while subscriptions
                .iter()
                .any(|s| s.get_publisher_count(client_node.node()) == 0)
            {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        };
        tokio::time::timeout(support::DELIVERY_TIMEOUT, all_matched)
            .await
            .expect("the flood's publishers matched");
        let server = server_node
            .service_server::<MeasureVolume>("/test/flooded_volume")
            .unwrap();
        // A fresh wait reads the match table at once: the server is matched.
        tokio::time::timeout(
            support::DELIVERY_TIMEOUT,
            client_node.wait_for_service(&client),
        )
        .await
        .expect("server discovered");

        assert!(
            tokio::time::timeout(Duration::from_secs(2), &mut bare)
                .await
                .is_err(),
            "ros2-client's wait resolved: the flood did not drop its event, so this \
             test no longer exercises the loss (if ros2-client now re-checks, the \
             re-arm in SuiteNode::wait_for_service can go)"
        );
        tokio::time::timeout(2 * scoop_ros::node::DISCOVERY_RECHECK, &mut ours)
            .await
            .expect("the re-arming wait resolves once the server is matched");
        (server, publishers)
    };
    drop((server, client, publishers, subscriptions));
    server_node.shutdown().await;
    client_node.shutdown().await;
}
