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
use serde_json::Value;

type Exchange = Pin<Box<dyn Future<Output = Result<String, String>> + Send>>;

/// Sample values of `T`: the golden CDR cases, which cover every type.
fn samples<T: RosMessage>(goldens: &Value) -> Vec<T> {
    let name = T::ros_type_name();
    goldens["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .filter(|c| c["type"] == name.as_str())
        .map(|c| serde_json::from_value(c["value"].clone()).expect("golden value fits"))
        .collect()
}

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

    let goldens: Value = serde_json::from_str(
        &std::fs::read_to_string(support::repo_root().join("msgs/tests/golden/cdr_golden.json"))
            .unwrap(),
    )
    .unwrap();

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
                samples::<$ty>(&goldens),
            )));
        }};
    }
    scoop_msgs::for_each_message_type!(add_exchange);
    assert_eq!(exchanges.len(), 45);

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
