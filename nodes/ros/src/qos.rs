//! QoS profiles, declared once and equal to rclpy's.
//!
//! ros2-client's own defaults differ (publisher RELIABLE depth 1, subscriber
//! BEST_EFFORT depth 1); a BEST_EFFORT writer never matches a RELIABLE
//! reader, so every endpoint of the suite takes its profile from here.

use std::time::Duration;

use ros2_client::action::{ActionClientQosPolicies, ActionServerQosPolicies};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;

/// How long a reliable publish may wait for window space: long enough for a
/// VGA image burst, short enough that a stuck reader cannot stall a node.
const RELIABLE_BLOCKING: WhenFull = WhenFull::Wait(Duration::from_millis(500));

/// rclpy's default (`QoSProfile(depth=10)`): RELIABLE, VOLATILE, KEEP_LAST 10.
pub fn default_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: RELIABLE_BLOCKING,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// rclpy's `qos_profile_sensor_data`: BEST_EFFORT, VOLATILE, KEEP_LAST 5.
pub fn sensor_data_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Latched topics (/tf_static, robot description): RELIABLE, TRANSIENT_LOCAL,
/// KEEP_LAST 1, as tf2_ros' StaticTransformBroadcaster.
pub fn latched_qos() -> QosProfile {
    default_qos()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Latched with a history: a late or restarted reader gets the last
/// `depth` samples (the loop's patches and results, so a restarted model
/// node catches up on its own).
pub fn latched_history_qos(depth: usize) -> QosProfile {
    default_qos()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth })
}

/// rclpy's `qos_profile_services_default`: RELIABLE, VOLATILE, KEEP_LAST 10.
pub fn services_qos() -> QosProfile {
    default_qos()
}

/// Action endpoints as rclpy's ActionServer creates them: services and
/// feedback VOLATILE, status TRANSIENT_LOCAL depth 1.
pub fn action_server_qos() -> ActionServerQosPolicies {
    ActionServerQosPolicies {
        goal_service: services_qos(),
        result_service: services_qos(),
        cancel_service: services_qos(),
        feedback_publisher: default_qos(),
        status_publisher: latched_qos(),
    }
}

/// The client side of [`action_server_qos`].
pub fn action_client_qos() -> ActionClientQosPolicies {
    ActionClientQosPolicies {
        goal_service: services_qos(),
        result_service: services_qos(),
        cancel_service: services_qos(),
        feedback_subscription: default_qos(),
        status_subscription: latched_qos(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_match_rclpy() {
        let d = default_qos();
        assert!(matches!(d.reliability, Reliability::Reliable { .. }));
        assert_eq!(
            (d.durability, d.history),
            (Durability::Volatile, History::KeepLast { depth: 10 })
        );
        let s = sensor_data_qos();
        assert_eq!(
            (s.reliability, s.durability, s.history),
            (
                Reliability::BestEffort,
                Durability::Volatile,
                History::KeepLast { depth: 5 }
            )
        );
        let l = latched_qos();
        assert_eq!(
            (l.durability, l.history),
            (Durability::TransientLocal, History::KeepLast { depth: 1 })
        );
    }
}
