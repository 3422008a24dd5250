//! `nav_msgs`.

use crate::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `nav_msgs/msg/Odometry`: a position and velocity estimate. The pose is in `header.frame_id`,
/// the twist in `child_frame_id` (REP 105). Sextant reads it as the spacecraft's orbit state
/// (`orbit/odometry`; `sextant_pipeline::odometry` has the frames it accepts).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and the pose's frame.
    pub header: Header,
    /// The twist's frame (and the pose's child).
    pub child_frame_id: String,
    /// Position and orientation of `child_frame_id` in `header.frame_id`.
    pub pose: PoseWithCovariance,
    /// Velocity, in `child_frame_id`'s axes.
    pub twist: TwistWithCovariance,
}

crate::ros_message!(
    Odometry,
    "nav_msgs",
    "Odometry",
    "../defs/nav_msgs/Odometry.msg",
    [Header, PoseWithCovariance, TwistWithCovariance]
);
