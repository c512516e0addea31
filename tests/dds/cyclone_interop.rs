//! Interop with an independent ROS 2 peer: Eclipse Cyclone DDS from Python
//! (tests/peers/cyclone_peer.py), in a private network namespace.

use std::time::Duration;

use scoop_msgs::msg::ScoopAction;
use scoop_msgs::sensor_msgs::Image;
use scoop_ros::context::RosEnvironment;
use scoop_ros::names::topics;
use scoop_ros::{qos, SuiteNode};
use scoop_system_tests as support;
use scoop_system_tests::peer::cyclone_peer;

/// The peer's pixel rule: channel c of (u, v) = (3u + 7v + 11c + seq) mod 256.
fn expected_pixels(seq: u32) -> Vec<u8> {
    let mut data = Vec::with_capacity(640 * 480 * 3);
    for v in 0..480u32 {
        for u in 0..640u32 {
            for c in 0..3u32 {
                data.push(((3 * u + 7 * v + 11 * c + seq) % 256) as u8);
            }
        }
    }
    data
}

fn check_image(msg: &Image) -> Result<(), String> {
    let seq = (msg.header.stamp.sec - 1000) as u32;
    let fields = (
        msg.height,
        msg.width,
        msg.encoding.as_str(),
        msg.is_bigendian,
        msg.step,
    );
    if fields != (480, 640, "rgb8", 0, 1920)
        || msg.header.frame_id != "camera_color_optical_frame"
        || msg.header.stamp.nanosec != 500_000_000
    {
        return Err(format!("header fields differ: {fields:?} {:?}", msg.header));
    }
    if msg.data != expected_pixels(seq) {
        return Err(format!("pixel data of frame {seq} differs"));
    }
    // The suite's own conversion accepts it as well.
    scoop_ros::image::to_rgb8(msg).map_err(|e| e.to_string())?;
    Ok(())
}

/// Frames that arrive from the peer within `window`, each checked.
async fn receive_images(
    domain: u16,
    best_effort_writer: bool,
    window: Duration,
    enough: usize,
) -> Result<usize, String> {
    let env = RosEnvironment {
        domain_id: domain,
        ..Default::default()
    };
    let mut node = SuiteNode::new(&env, "/test", "image_listener").unwrap();
    let subscription = node
        .subscription::<Image>(topics::COLOR_IMAGE, qos::default_qos())
        .unwrap();
    let seconds = format!("{}", window.as_secs_f64() + 5.0);
    let domain_arg = domain.to_string();
    let mut args = vec![
        "publish-image",
        "--domain",
        &domain_arg,
        "--seconds",
        &seconds,
    ];
    if best_effort_writer {
        args.push("--best-effort");
    }
    let _peer = cyclone_peer(&args);
    let mut count = 0;
    let result = {
        let deadline = tokio::time::sleep(window);
        tokio::pin!(deadline);
        loop {
            tokio::select! {
                item = subscription.async_take() => match item {
                    Ok((msg, _)) => {
                        if let Err(e) = check_image(&msg) { break Err(e); }
                        count += 1;
                        if count >= enough { break Ok(count); }
                    }
                    Err(e) => break Err(format!("receive: {e:?}")),
                },
                _ = &mut deadline => break Ok(count),
            }
        }
    };
    drop(subscription);
    node.shutdown().await;
    result
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cyclone_image_arrives_intact() {
    support::require_private_network();
    support::init_logging();
    let got = receive_images(31, false, support::DELIVERY_TIMEOUT, 3)
        .await
        .unwrap();
    assert_eq!(
        got, 3,
        "expected 3 intact 640x480 rgb8 frames from the Cyclone peer"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cyclone_best_effort_writer_does_not_reach_reliable_reader() {
    support::require_private_network();
    support::init_logging();
    let got = receive_images(32, true, Duration::from_secs(8), 1)
        .await
        .unwrap();
    assert_eq!(
        got, 0,
        "a BEST_EFFORT writer must not match a RELIABLE reader"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cyclone_receives_chosen_action_field_by_field() {
    support::require_private_network();
    support::init_logging();
    let env = RosEnvironment {
        domain_id: 33,
        ..Default::default()
    };
    let mut node = SuiteNode::new(&env, "/test", "planner_stub").unwrap();
    let publisher = node
        .publisher::<ScoopAction>(topics::CHOSEN_ACTION, qos::default_qos())
        .unwrap();
    let action = ScoopAction {
        x: 0.27,
        y: -0.19,
        yaw: std::f64::consts::FRAC_PI_4 * 3.0,
        depth: 0.0466,
        stiffness: ScoopAction::STIFFNESS_HARD,
        linear_stiffness: 750.0,
        torsional_stiffness: 20.0,
        grid_index: 11_519,
    };

    let mut peer = cyclone_peer(&["receive-action", "--domain", "33", "--seconds", "30"]);
    // Publish until the peer prints what it received.
    let got = {
        let received = peer.expect("x");
        tokio::pin!(received);
        let mut tick = tokio::time::interval(Duration::from_millis(200));
        loop {
            tokio::select! {
                _ = tick.tick() => publisher.async_publish(action.clone()).await.expect("publish"),
                line = &mut received => break line,
            }
        }
    };
    assert_eq!(got["x"].as_f64(), Some(action.x));
    assert_eq!(got["y"].as_f64(), Some(action.y));
    assert_eq!(got["yaw"].as_f64(), Some(action.yaw));
    assert_eq!(got["depth"].as_f64(), Some(action.depth));
    assert_eq!(got["stiffness"].as_u64(), Some(action.stiffness as u64));
    assert_eq!(
        got["linear_stiffness"].as_f64(),
        Some(action.linear_stiffness)
    );
    assert_eq!(
        got["torsional_stiffness"].as_f64(),
        Some(action.torsional_stiffness)
    );
    assert_eq!(got["grid_index"].as_i64(), Some(action.grid_index as i64));
    drop(publisher);
    node.shutdown().await;
}
