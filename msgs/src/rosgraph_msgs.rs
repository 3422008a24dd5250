//! `rosgraph_msgs`.

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// `rosgraph_msgs/msg/Clock`, published on `/clock` so nodes on `use_sim_time` follow the
/// simulation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// The current simulation time.
    pub clock: Time,
}

crate::ros_message!(Clock, "rosgraph_msgs", "Clock", "../defs/rosgraph_msgs/Clock.msg", [Time]);
