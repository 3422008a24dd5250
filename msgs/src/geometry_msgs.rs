//! `geometry_msgs`.

use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Vector3 { x, y, z }
    }
}

impl From<Vector3> for [f64; 3] {
    fn from(v: Vector3) -> Self {
        [v.x, v.y, v.z]
    }
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`, ROS order `(x, y, z, w)`. Sextant's attitudes are
/// `inertial_from_sensor`: the orientation of the sensor frame in ICRF.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (scalar part).
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as the `.msg` default (`w 1`).
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl From<[f64; 4]> for Quaternion {
    fn from([x, y, z, w]: [f64; 4]) -> Self {
        Quaternion { x, y, z, w }
    }
}

impl From<Quaternion> for [f64; 4] {
    fn from(q: Quaternion) -> Self {
        [q.x, q.y, q.z, q.w]
    }
}

/// `geometry_msgs/msg/QuaternionStamped`: the attitude command.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QuaternionStamped {
    /// Stamp (the time the attitude is for) and frame (`icrf`).
    pub header: Header,
    /// The orientation.
    pub quaternion: Quaternion,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position (Sextant leaves it at the origin).
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: the attitude mirrored for viewers that understand poses.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame (`icrf`).
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

crate::ros_message!(Vector3, "geometry_msgs", "Vector3", "../defs/geometry_msgs/Vector3.msg", []);
crate::ros_message!(Point, "geometry_msgs", "Point", "../defs/geometry_msgs/Point.msg", []);
crate::ros_message!(Quaternion, "geometry_msgs", "Quaternion", "../defs/geometry_msgs/Quaternion.msg", []);
crate::ros_message!(
    QuaternionStamped,
    "geometry_msgs",
    "QuaternionStamped",
    "../defs/geometry_msgs/QuaternionStamped.msg",
    [Header, Quaternion]
);
crate::ros_message!(Pose, "geometry_msgs", "Pose", "../defs/geometry_msgs/Pose.msg", [Point, Quaternion]);
crate::ros_message!(
    PoseStamped,
    "geometry_msgs",
    "PoseStamped",
    "../defs/geometry_msgs/PoseStamped.msg",
    [Header, Pose]
);
