//! `ros2 topic echo` for the suite's message types, without a ROS install:
//! subscribe by ROS type name and render each message as JSON.

use ros2_client::QosProfile;
use scoop_msgs::RosMessage;
use serde_json::Value;

use crate::node::{RosError, SuiteNode};

/// Every ROS type name this crate can subscribe to.
pub fn known_types() -> Vec<String> {
    let mut names = Vec::new();
    macro_rules! push {
        ($ty:ty) => {
            names.push(<$ty as RosMessage>::ros_type_name());
        };
    }
    scoop_msgs::for_each_message_type!(push);
    names
}

/// Arrays longer than this print as a summary unless `full` is asked for,
/// like `ros2 topic echo --no-arr` but keeping short arrays readable.
const MAX_ARRAY: usize = 16;

/// Renders a message as JSON, summarising long arrays unless `full`.
pub fn render<T: RosMessage>(msg: &T, full: bool) -> String {
    let mut value = serde_json::to_value(msg).unwrap_or(Value::Null);
    if !full {
        summarise_arrays(&mut value);
    }
    value.to_string()
}

fn summarise_arrays(value: &mut Value) {
    match value {
        Value::Array(items) if items.len() > MAX_ARRAY => {
            *value = Value::String(format!("<array of {} values>", items.len()));
        }
        Value::Array(items) => items.iter_mut().for_each(summarise_arrays),
        Value::Object(map) => map.values_mut().for_each(summarise_arrays),
        _ => {}
    }
}

async fn echo_typed<T: RosMessage>(
    node: &mut SuiteNode,
    topic: &str,
    qos: QosProfile,
    count: Option<usize>,
    full: bool,
    out: &mut (dyn FnMut(String) + Send),
) -> Result<usize, RosError> {
    let subscription = node.subscription::<T>(topic, qos)?;
    let mut received = 0;
    while count.is_none_or(|c| received < c) {
        let (msg, _info) = subscription
            .async_take()
            .await
            .map_err(|e| RosError::Receive {
                topic: topic.to_string(),
                reason: format!("{e:?}"),
            })?;
        out(render(&msg, full));
        received += 1;
    }
    Ok(received)
}

/// Subscribes to `topic` as `type_name` (e.g. `scoop_msgs/msg/ScoopAction`)
/// and passes each message, rendered as JSON, to `out`, until `count`
/// messages arrived (forever if None).
pub async fn echo(
    node: &mut SuiteNode,
    topic: &str,
    type_name: &str,
    qos: QosProfile,
    count: Option<usize>,
    full: bool,
    out: &mut (dyn FnMut(String) + Send),
) -> Result<usize, RosError> {
    macro_rules! try_type {
        ($ty:ty) => {
            if <$ty as RosMessage>::ros_type_name() == type_name {
                return echo_typed::<$ty>(node, topic, qos, count, full, out).await;
            }
        };
    }
    scoop_msgs::for_each_message_type!(try_type);
    Err(RosError::Name {
        name: type_name.to_string(),
        reason: format!("unknown message type; known: {}", known_types().join(", ")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use scoop_msgs::sensor_msgs::Image;

    #[test]
    fn long_arrays_are_summarised_unless_full() {
        let img = Image {
            width: 2,
            height: 20,
            data: vec![7; 120],
            ..Default::default()
        };
        let short = render(&img, false);
        assert!(short.contains("<array of 120 values>"), "{short}");
        let full = render(&img, true);
        assert!(full.contains("[7,7,7"), "{full}");
    }

    #[test]
    fn every_type_is_listed() {
        let types = known_types();
        assert_eq!(types.len(), 49);
        assert!(types.contains(&"scoop_msgs/msg/ScoopAction".to_string()));
        assert!(types.contains(&"scoop_msgs/action/ExecuteScoop_Goal".to_string()));
    }
}
