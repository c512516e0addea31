//! rosgraph_msgs: /clock, the simulated time nodes with use_sim_time follow.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// rosgraph_msgs/msg/Clock.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}
crate::ros_message!(Clock, "rosgraph_msgs", "Clock");
