//! tf2_msgs: what /tf and /tf_static carry.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;

/// tf2_msgs/msg/TFMessage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
crate::ros_message!(TfMessage, "tf2_msgs", "TFMessage");
