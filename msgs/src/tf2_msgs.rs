//! `tf2_msgs`.

use crate::geometry_msgs::TransformStamped;
use serde::{Deserialize, Serialize};

/// `tf2_msgs/msg/TFMessage`: the message of `/tf` and `/tf_static`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The edges.
    pub transforms: Vec<TransformStamped>,
}

crate::ros_message!(TFMessage, "tf2_msgs", "TFMessage", "../defs/tf2_msgs/TFMessage.msg", [TransformStamped]);
