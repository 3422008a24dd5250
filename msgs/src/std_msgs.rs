//! `std_msgs`.

use crate::builtin_interfaces::Time;
use serde::{Deserialize, Serialize};

/// `std_msgs/msg/Header`: stamp and coordinate frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken (simulation time for Sextant's frames).
    pub stamp: Time,
    /// The coordinate frame of the data (`star_tracker` for images, `icrf` for attitudes).
    pub frame_id: String,
}

crate::ros_message!(Header, "std_msgs", "Header", "../defs/std_msgs/Header.msg", [Time]);
