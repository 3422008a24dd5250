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

/// `geometry_msgs/msg/Transform`: `translation` then `rotation` (parent_from_child, ROS's
/// convention: the child frame's axes expressed in the parent frame).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Origin of the child frame in the parent frame, metres.
    pub translation: Vector3,
    /// Orientation of the child frame in the parent frame.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: one edge of the TF tree, `header.frame_id` (parent) to
/// `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// parent_from_child.
    pub transform: Transform,
}

/// `geometry_msgs/msg/PoseWithCovariance`: a pose and its 6x6 covariance, row-major, over
/// `(x, y, z, rotation about X, rotation about Y, rotation about Z)`: the rotations are the
/// small-angle error of the orientation about the parent (here ICRF) axes, rad². Sextant fills the
/// orientation block (rows/columns 3-5) and marks the position unknown with `-1` on the position
/// diagonal (the `sensor_msgs/Imu` convention for "not estimated"), zero elsewhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// 6x6 row-major covariance.
    #[serde(with = "fixed_array_36")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        PoseWithCovariance { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
}

/// serde for `float64[36]`: a fixed-size array is a tuple (CDR writes its elements, no length),
/// which serde's derive only provides up to 32 elements.
mod fixed_array_36 {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(a: &[f64; 36], s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(36)?;
        for v in a {
            t.serialize_element(v)?;
        }
        t.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 36], D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = [f64; 36];
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; 36], A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(out)
            }
        }
        d.deserialize_tuple(36, V)
    }
}

crate::ros_message!(
    Transform,
    "geometry_msgs",
    "Transform",
    "../defs/geometry_msgs/Transform.msg",
    [Vector3, Quaternion]
);
crate::ros_message!(
    TransformStamped,
    "geometry_msgs",
    "TransformStamped",
    "../defs/geometry_msgs/TransformStamped.msg",
    [Header, Transform]
);
crate::ros_message!(
    PoseWithCovariance,
    "geometry_msgs",
    "PoseWithCovariance",
    "../defs/geometry_msgs/PoseWithCovariance.msg",
    [Pose]
);
crate::ros_message!(
    PoseWithCovarianceStamped,
    "geometry_msgs",
    "PoseWithCovarianceStamped",
    "../defs/geometry_msgs/PoseWithCovarianceStamped.msg",
    [Header, PoseWithCovariance]
);

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity.
    pub linear: Vector3,
    /// Angular velocity.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovariance`: a twist and its 6x6 row-major covariance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The twist.
    pub twist: Twist,
    /// 6x6 row-major covariance over (vx, vy, vz, wx, wy, wz).
    #[serde(with = "fixed_array_36")]
    pub covariance: [f64; 36],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        TwistWithCovariance { twist: Twist::default(), covariance: [0.0; 36] }
    }
}

crate::ros_message!(Twist, "geometry_msgs", "Twist", "../defs/geometry_msgs/Twist.msg", [Vector3]);
crate::ros_message!(
    TwistWithCovariance,
    "geometry_msgs",
    "TwistWithCovariance",
    "../defs/geometry_msgs/TwistWithCovariance.msg",
    [Twist]
);
