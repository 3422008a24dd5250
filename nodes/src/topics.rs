//! The message types Sextant's graph carries, by name: what the recorder can subscribe to and the
//! player can publish. A bag topic of any other type is skipped with a warning.

use crate::qos;
use ros2_client::QosProfile;
use sextant_bag::Qos;
use sextant_msgs::RosMessage;

/// A known message type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MsgType {
    /// sensor_msgs/msg/Image
    Image,
    /// sensor_msgs/msg/CameraInfo
    CameraInfo,
    /// sextant_msgs/msg/SkyTruth
    SkyTruth,
    /// sextant_msgs/msg/StarObservations
    StarObservations,
    /// sextant_msgs/msg/AttitudeSolution
    AttitudeSolution,
    /// sextant_msgs/msg/AttitudeError
    AttitudeError,
    /// sextant_msgs/msg/CentroidError
    CentroidError,
    /// geometry_msgs/msg/QuaternionStamped
    QuaternionStamped,
    /// geometry_msgs/msg/PoseStamped
    PoseStamped,
    /// rosgraph_msgs/msg/Clock
    Clock,
}

/// Expand `$body` with `$t` bound to the Rust type of `$ty`.
#[macro_export]
macro_rules! with_msg_type {
    ($ty:expr, $t:ident => $body:expr) => {{
        use sextant_msgs::{geometry_msgs as g, rosgraph_msgs as r, sensor_msgs as s, sextant as x};
        match $ty {
            $crate::topics::MsgType::Image => {
                type $t = s::Image;
                $body
            }
            $crate::topics::MsgType::CameraInfo => {
                type $t = s::CameraInfo;
                $body
            }
            $crate::topics::MsgType::SkyTruth => {
                type $t = x::SkyTruth;
                $body
            }
            $crate::topics::MsgType::StarObservations => {
                type $t = x::StarObservations;
                $body
            }
            $crate::topics::MsgType::AttitudeSolution => {
                type $t = x::AttitudeSolution;
                $body
            }
            $crate::topics::MsgType::AttitudeError => {
                type $t = x::AttitudeError;
                $body
            }
            $crate::topics::MsgType::CentroidError => {
                type $t = x::CentroidError;
                $body
            }
            $crate::topics::MsgType::QuaternionStamped => {
                type $t = g::QuaternionStamped;
                $body
            }
            $crate::topics::MsgType::PoseStamped => {
                type $t = g::PoseStamped;
                $body
            }
            $crate::topics::MsgType::Clock => {
                type $t = r::Clock;
                $body
            }
        }
    }};
}

impl MsgType {
    /// Every known type.
    pub const ALL: [MsgType; 10] = [
        MsgType::Image,
        MsgType::CameraInfo,
        MsgType::SkyTruth,
        MsgType::StarObservations,
        MsgType::AttitudeSolution,
        MsgType::AttitudeError,
        MsgType::CentroidError,
        MsgType::QuaternionStamped,
        MsgType::PoseStamped,
        MsgType::Clock,
    ];

    /// `package/msg/Name`.
    pub fn ros_name(self) -> String {
        with_msg_type!(self, T => <T as RosMessage>::ros_name())
    }

    /// The type of a ROS name (`sensor_msgs/msg/Image` or `sensor_msgs/Image`) or a DDS type name
    /// (`sensor_msgs::msg::dds_::Image_`).
    pub fn from_name(name: &str) -> Option<MsgType> {
        let norm = name.replace("::msg::dds_::", "/msg/").trim_end_matches('_').replace("/msg/", "/");
        MsgType::ALL.into_iter().find(|t| t.ros_name().replace("/msg/", "/") == norm)
    }

    /// The QoS Sextant's nodes use for this type.
    pub fn qos(self) -> QosProfile {
        match self {
            MsgType::Image => qos::image(),
            MsgType::CameraInfo => qos::camera_info(),
            MsgType::Clock => qos::clock(),
            _ => qos::results(),
        }
    }

    /// The same, as stored in a bag.
    pub fn bag_qos(self) -> Qos {
        match self {
            MsgType::Image => Qos { reliable: true, transient_local: false, depth: 4 },
            MsgType::CameraInfo => Qos { reliable: true, transient_local: true, depth: 1 },
            MsgType::Clock => Qos { reliable: true, transient_local: false, depth: 1 },
            _ => Qos { reliable: true, transient_local: false, depth: 10 },
        }
    }
}

/// A DDS topic name (`rt/star_tracker/image`) as the ROS name (`/star_tracker/image`); `None` for
/// DDS-internal topics (services, discovery).
pub fn ros_topic_name(dds: &str) -> Option<String> {
    dds.strip_prefix("rt/").map(|rest| format!("/{rest}")).or_else(|| dds.starts_with('/').then(|| dds.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_map_both_ways() {
        for t in MsgType::ALL {
            assert_eq!(MsgType::from_name(&t.ros_name()), Some(t));
        }
        assert_eq!(MsgType::from_name("sensor_msgs::msg::dds_::Image_"), Some(MsgType::Image));
        assert_eq!(MsgType::from_name("sensor_msgs/Image"), Some(MsgType::Image));
        assert_eq!(MsgType::from_name("std_msgs/msg/String"), None);
        assert_eq!(ros_topic_name("rt/star_tracker/image").as_deref(), Some("/star_tracker/image"));
        assert_eq!(ros_topic_name("rq/centroider/get_parametersRequest"), None);
    }
}
