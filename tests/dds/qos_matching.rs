//! QoS matching behaves as in ROS 2: a BEST_EFFORT writer never matches a
//! RELIABLE reader, while a RELIABLE writer serves a BEST_EFFORT reader.

use std::time::Duration;

use ros2_client::QosProfile;
use scoop_msgs::std_msgs::String as RosString;
use scoop_ros::context::RosEnvironment;
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests as support;

/// Publishes for `window` and reports whether anything arrived.
async fn delivers(
    env: &RosEnvironment,
    topic: &str,
    writer: QosProfile,
    reader: QosProfile,
    window: Duration,
) -> bool {
    let mut a = SuiteNode::new(env, "/test", "qos_writer").unwrap();
    let mut b = SuiteNode::new(env, "/test", "qos_reader").unwrap();
    let publisher = a.publisher::<RosString>(topic, writer).unwrap();
    let subscription = b.subscription::<RosString>(topic, reader).unwrap();
    let got = {
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        let deadline = tokio::time::sleep(window);
        tokio::pin!(deadline);
        loop {
            tokio::select! {
                _ = tick.tick() => { let _ = publisher.async_publish(RosString { data: "hello".into() }).await; }
                Ok((msg, _)) = subscription.async_take() => break msg.data == "hello",
                _ = &mut deadline => break false,
            }
        }
    };
    drop((publisher, subscription));
    a.shutdown().await;
    b.shutdown().await;
    got
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn best_effort_writer_does_not_match_reliable_reader() {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 21,
        ..Default::default()
    };
    // Control first: the same setup with compatible QoS delivers, so a
    // silent result below is the QoS rule, not a broken setup.
    assert!(
        delivers(
            &env,
            "/test/qos_control",
            qos::sensor_data_qos(),
            qos::sensor_data_qos(),
            support::DELIVERY_TIMEOUT
        )
        .await
    );
    assert!(
        !delivers(
            &env,
            "/test/qos_mismatch",
            qos::sensor_data_qos(),
            qos::default_qos(),
            Duration::from_secs(6)
        )
        .await
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reliable_writer_serves_best_effort_reader() {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 22,
        ..Default::default()
    };
    assert!(
        delivers(
            &env,
            "/test/qos_downgrade",
            qos::default_qos(),
            qos::sensor_data_qos(),
            support::DELIVERY_TIMEOUT
        )
        .await
    );
}
