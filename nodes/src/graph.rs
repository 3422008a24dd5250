//! The graph, in one table: every topic Sextant's nodes use, with its message type, QoS, who
//! publishes and who subscribes. The node binaries, the recorder, the player and the Rerun bridge
//! take names, types and QoS from here (never a string literal of their own), and
//! `docs/nodes.md`'s topic table is checked against [`GRAPH`] by a test.
//!
//! Names are ROS 2 names: a relative one (`star_tracker/image`) resolves against the node's
//! namespace (so side-by-side chains under `/alg/NAME` get their own), an absolute one (`/clock`)
//! does not ([`crate::names`]).
//!
//! # QoS (chosen once, per message type; docs/nodes.md gives the reasons)
//! All data topics are **reliable** (a best-effort writer never matches a reliable reader, so a
//! reliable writer is the one that works with every ROS 2 subscriber) and **volatile**, with a
//! shallow keep-last history so a slow reader loses old frames rather than stalling the writer.

use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;
use sextant_bag::Qos;
use sextant_msgs::RosMessage;
use std::time::Duration;

/// A message type Sextant's graph carries.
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
    /// sensor_msgs/msg/CompressedImage
    CompressedImage,
    /// geometry_msgs/msg/PoseWithCovarianceStamped
    PoseWithCovarianceStamped,
    /// tf2_msgs/msg/TFMessage
    TfMessage,
    /// diagnostic_msgs/msg/DiagnosticArray
    DiagnosticArray,
    /// sensor_msgs/msg/Imu
    Imu,
    /// nav_msgs/msg/Odometry
    Odometry,
}

/// Expand `$body` with `$t` bound to the Rust type of `$ty`.
#[macro_export]
macro_rules! with_msg_type {
    ($ty:expr, $t:ident => $body:expr) => {{
        use sextant_msgs::{
            diagnostic_msgs as d, geometry_msgs as g, nav_msgs as n, rosgraph_msgs as r, sensor_msgs as s,
            sextant as x, tf2_msgs as t,
        };
        match $ty {
            $crate::graph::MsgType::Image => {
                type $t = s::Image;
                $body
            }
            $crate::graph::MsgType::CameraInfo => {
                type $t = s::CameraInfo;
                $body
            }
            $crate::graph::MsgType::SkyTruth => {
                type $t = x::SkyTruth;
                $body
            }
            $crate::graph::MsgType::StarObservations => {
                type $t = x::StarObservations;
                $body
            }
            $crate::graph::MsgType::AttitudeSolution => {
                type $t = x::AttitudeSolution;
                $body
            }
            $crate::graph::MsgType::AttitudeError => {
                type $t = x::AttitudeError;
                $body
            }
            $crate::graph::MsgType::CentroidError => {
                type $t = x::CentroidError;
                $body
            }
            $crate::graph::MsgType::QuaternionStamped => {
                type $t = g::QuaternionStamped;
                $body
            }
            $crate::graph::MsgType::PoseStamped => {
                type $t = g::PoseStamped;
                $body
            }
            $crate::graph::MsgType::Clock => {
                type $t = r::Clock;
                $body
            }
            $crate::graph::MsgType::CompressedImage => {
                type $t = s::CompressedImage;
                $body
            }
            $crate::graph::MsgType::PoseWithCovarianceStamped => {
                type $t = g::PoseWithCovarianceStamped;
                $body
            }
            $crate::graph::MsgType::TfMessage => {
                type $t = t::TFMessage;
                $body
            }
            $crate::graph::MsgType::DiagnosticArray => {
                type $t = d::DiagnosticArray;
                $body
            }
            $crate::graph::MsgType::Imu => {
                type $t = s::Imu;
                $body
            }
            $crate::graph::MsgType::Odometry => {
                type $t = n::Odometry;
                $body
            }
        }
    }};
}

impl MsgType {
    /// Every known type.
    pub const ALL: [MsgType; 16] = [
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
        MsgType::CompressedImage,
        MsgType::PoseWithCovarianceStamped,
        MsgType::TfMessage,
        MsgType::DiagnosticArray,
        MsgType::Imu,
        MsgType::Odometry,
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

    /// The QoS class of this type.
    pub fn qos_class(self) -> QosClass {
        match self {
            MsgType::Image | MsgType::CompressedImage => QosClass::Image,
            MsgType::CameraInfo => QosClass::CameraInfo,
            MsgType::TfMessage => QosClass::Tf,
            MsgType::Clock => QosClass::Clock,
            _ => QosClass::Results,
        }
    }

    /// The QoS Sextant's nodes use for this type.
    pub fn qos(self) -> QosProfile {
        self.qos_class().profile()
    }

    /// The same, as stored in a bag.
    pub fn bag_qos(self) -> Qos {
        self.qos_class().bag_qos()
    }
}

/// The QoS classes of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QosClass {
    /// `star_tracker/image`: 2 MiB frames. Depth 4: a reader stalled for up to three frame
    /// periods still gets every frame; one that falls further behind loses the oldest, and the
    /// centroider skips to the newest of what it has (and counts what it skipped), so latency
    /// stays bounded.
    Image,
    /// `star_tracker/camera_info`: transient-local, so a late joiner gets the current calibration.
    CameraInfo,
    /// Per-frame results (`truth`, `stars`, `attitude`, errors, `/attitude/command`): small
    /// messages, depth 10 so short bursts are not lost.
    Results,
    /// `/clock`: newest only (ROS 2's clock QoS depth); reliable so it matches every reader.
    Clock,
    /// `/tf` and `/tf_static`: transient-local, keep last 1, tf2's static-broadcaster QoS, so a
    /// late `tf2` listener gets the sensor mount; a volatile `/tf` listener matches it too.
    Tf,
}

impl QosClass {
    /// How `docs/nodes.md` words the profile.
    pub fn describe(self) -> String {
        format!(
            "reliable, {}, keep last {}",
            if self.transient_local() { "transient local" } else { "volatile" },
            self.depth()
        )
    }

    /// History depth.
    pub const fn depth(self) -> usize {
        match self {
            QosClass::Image => 4,
            QosClass::CameraInfo | QosClass::Clock | QosClass::Tf => 1,
            QosClass::Results => 10,
        }
    }

    /// Transient-local durability (else volatile).
    pub const fn transient_local(self) -> bool {
        matches!(self, QosClass::CameraInfo | QosClass::Tf)
    }

    /// The writer's (and a default reader's) profile.
    pub fn profile(self) -> QosProfile {
        QosProfile::publisher_default()
            .reliability(Reliability::Reliable { when_full: WhenFull::Wait(Duration::from_millis(100)) })
            .durability(if self.transient_local() { Durability::TransientLocal } else { Durability::Volatile })
            .history(History::KeepLast { depth: self.depth() as _ })
    }

    /// A reliable reader of this class that queues `depth` samples (the writer keeps
    /// [`QosClass::depth`]): the centroider's image reader when it must process every frame.
    pub fn deep_reader(self, depth: usize) -> QosProfile {
        self.profile().history(History::KeepLast { depth: depth as _ })
    }

    /// A best-effort reader of this class (it matches the reliable writer): the live
    /// centroider's image reader.
    pub fn best_effort_reader(self) -> QosProfile {
        self.profile().reliability(Reliability::BestEffort)
    }

    /// The profile as a bag stores it.
    pub const fn bag_qos(self) -> Qos {
        Qos { reliable: true, transient_local: self.transient_local(), depth: self.depth() as u32 }
    }
}

/// One topic of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topic {
    /// ROS 2 name (relative ones resolve against the node's namespace).
    pub name: &'static str,
    /// Message type.
    pub ty: MsgType,
    /// Nodes that publish it (by default name).
    pub publishers: &'static [&'static str],
    /// Nodes that subscribe to it.
    pub subscribers: &'static [&'static str],
}

impl Topic {
    /// The QoS of its writers.
    pub fn qos(&self) -> QosProfile {
        self.ty.qos()
    }

    /// Its name in namespace `ns` (`/alg/iwcog` gives `/alg/iwcog/star_tracker/stars`; `/` or
    /// the empty string is the root); absolute names (`/clock`) stay as they are.
    pub fn under(&self, ns: &str) -> String {
        if self.name.starts_with('/') {
            self.name.to_string()
        } else {
            format!("{}/{}", ns.trim_end_matches('/'), self.name)
        }
    }

    /// Its name at the root namespace (`/star_tracker/image`).
    pub fn root_name(&self) -> String {
        self.under("/")
    }

    /// Whether the absolute topic `abs` is this topic in some namespace (relative names) or
    /// exactly (absolute names).
    pub fn matches(&self, abs: &str) -> bool {
        if self.name.starts_with('/') {
            abs == self.name
        } else {
            abs.strip_suffix(self.name).is_some_and(|ns| ns.ends_with('/'))
        }
    }
}

/// The commanded attitude (GNC loop or user → simulator).
pub const ATTITUDE_COMMAND: Topic = Topic {
    name: "attitude/command",
    ty: MsgType::QuaternionStamped,
    publishers: &["gnc_loop"],
    subscribers: &["sky_simulator"],
};
/// Frames, `mono16`, 10-bit values.
pub const IMAGE: Topic = Topic {
    name: "star_tracker/image",
    ty: MsgType::Image,
    publishers: &["sky_simulator"],
    subscribers: &["centroider", "recorder", "rerun_bridge"],
};
/// The camera calibration (`plumb_bob`).
pub const CAMERA_INFO: Topic = Topic {
    name: "star_tracker/camera_info",
    ty: MsgType::CameraInfo,
    publishers: &["sky_simulator"],
    subscribers: &["centroider", "attitude_estimator", "recorder"],
};
/// A gyro's body rate (`angular_velocity`, rad/s, in the body or the sensor frame), for smear
/// prediction and tracking; optional (without it the rate is estimated: docs/streaks.md).
pub const IMU: Topic = Topic {
    name: "imu",
    ty: MsgType::Imu,
    publishers: &["gnc_loop"],
    subscribers: &["centroider", "attitude_estimator", "recorder"],
};
/// The spacecraft's orbit state from a GNC simulator that propagates it (`nav_msgs/Odometry`:
/// position and velocity in `gcrf`), with `environment.orbit.kind = "external"`; optional.
pub const ODOMETRY: Topic = Topic {
    name: "orbit/odometry",
    ty: MsgType::Odometry,
    publishers: &["gnc_loop"],
    subscribers: &["sky_simulator", "attitude_estimator", "recorder"],
};
/// The simulator's truth per frame.
pub const TRUTH: Topic = Topic {
    name: "star_tracker/truth",
    ty: MsgType::SkyTruth,
    publishers: &["sky_simulator"],
    subscribers: &["evaluator", "recorder", "rerun_bridge"],
};
/// Simulation time.
pub const CLOCK: Topic =
    Topic { name: "/clock", ty: MsgType::Clock, publishers: &["sky_simulator"], subscribers: &["recorder"] };
/// The centroider's star list per frame.
pub const STARS: Topic = Topic {
    name: "star_tracker/stars",
    ty: MsgType::StarObservations,
    publishers: &["centroider"],
    subscribers: &["attitude_estimator", "evaluator", "recorder", "rerun_bridge"],
};
/// The attitude solution per frame.
pub const ATTITUDE: Topic = Topic {
    name: "star_tracker/attitude",
    ty: MsgType::AttitudeSolution,
    publishers: &["attitude_estimator"],
    subscribers: &["centroider", "gnc_loop", "evaluator", "recorder", "rerun_bridge"],
};
/// The solution as a pose (orientation only) for viewers.
pub const POSE: Topic = Topic {
    name: "star_tracker/pose",
    ty: MsgType::PoseStamped,
    publishers: &["attitude_estimator"],
    subscribers: &["recorder"],
};
/// The solution as a pose with its covariance (orientation block; position marked unknown).
pub const POSE_WITH_COVARIANCE: Topic = Topic {
    name: "star_tracker/pose_with_covariance",
    ty: MsgType::PoseWithCovarianceStamped,
    publishers: &["attitude_estimator"],
    subscribers: &["recorder"],
};
/// The frames as 16-bit PNG (image_transport's `compressed`), when `publish_compressed` is on.
pub const IMAGE_COMPRESSED: Topic = Topic {
    name: "star_tracker/image/compressed",
    ty: MsgType::CompressedImage,
    publishers: &["sky_simulator"],
    subscribers: &["recorder"],
};
/// The estimate as the TF edge `icrf` → sensor frame.
pub const TF: Topic =
    Topic { name: "/tf", ty: MsgType::TfMessage, publishers: &["attitude_estimator"], subscribers: &["recorder"] };
/// The sensor mount `base_link` → sensor frame (configurable), once, transient-local.
pub const TF_STATIC: Topic = Topic {
    name: "/tf_static",
    ty: MsgType::TfMessage,
    publishers: &["attitude_estimator"],
    subscribers: &["recorder"],
};
/// Every node's health (diagnostic_updater conventions), once a second.
pub const DIAGNOSTICS: Topic = Topic {
    name: "/diagnostics",
    ty: MsgType::DiagnosticArray,
    publishers: &["sky_simulator", "centroider", "attitude_estimator"],
    subscribers: &["recorder"],
};
/// The attitude score per frame.
pub const ATTITUDE_ERROR: Topic = Topic {
    name: "star_tracker/attitude_error",
    ty: MsgType::AttitudeError,
    publishers: &["evaluator"],
    subscribers: &["recorder", "rerun_bridge"],
};
/// The star-list score per frame.
pub const CENTROID_ERROR: Topic = Topic {
    name: "star_tracker/centroid_error",
    ty: MsgType::CentroidError,
    publishers: &["evaluator"],
    subscribers: &["recorder", "rerun_bridge"],
};

/// Every topic of the graph.
pub const GRAPH: [Topic; 17] = [
    ATTITUDE_COMMAND,
    IMU,
    ODOMETRY,
    IMAGE,
    IMAGE_COMPRESSED,
    CAMERA_INFO,
    TRUTH,
    CLOCK,
    STARS,
    ATTITUDE,
    POSE,
    POSE_WITH_COVARIANCE,
    TF,
    TF_STATIC,
    DIAGNOSTICS,
    ATTITUDE_ERROR,
    CENTROID_ERROR,
];

/// The topic table of `docs/nodes.md`, as [`GRAPH`] says it (a test keeps the two equal).
pub fn docs_table() -> String {
    let mut out = String::from("| topic | type | QoS | publishers | subscribers |\n|---|---|---|---|---|\n");
    for t in &GRAPH {
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            t.name,
            t.ty.ros_name(),
            t.ty.qos_class().describe(),
            t.publishers.join(", "),
            t.subscribers.join(", ")
        ));
    }
    out
}

/// The graph topic an absolute name is (in any namespace, for relative names).
pub fn topic_of(abs: &str) -> Option<&'static Topic> {
    GRAPH.iter().find(|t| t.matches(abs))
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

    #[test]
    fn topics_are_found_in_any_namespace() {
        assert_eq!(topic_of("/star_tracker/stars"), Some(&STARS));
        assert_eq!(topic_of("/alg/iwcog/star_tracker/stars"), Some(&STARS));
        assert_eq!(topic_of("/clock"), Some(&CLOCK));
        assert_eq!(topic_of("/ns/clock"), None, "absolute names do not move");
        assert_eq!(topic_of("/my_star_tracker/stars"), None, "a whole name segment must match");
        assert_eq!(CLOCK.root_name(), "/clock");
        assert_eq!(IMAGE.root_name(), "/star_tracker/image");
        assert_eq!(STARS.under("/alg/iwcog/"), "/alg/iwcog/star_tracker/stars");
        assert_eq!(CLOCK.under("/alg/iwcog"), "/clock");
    }

    #[test]
    fn every_topic_has_a_publisher_and_a_subscriber_and_a_unique_name() {
        for (i, t) in GRAPH.iter().enumerate() {
            assert!(!t.publishers.is_empty() && !t.subscribers.is_empty(), "{}", t.name);
            assert!(GRAPH[i + 1..].iter().all(|o| o.name != t.name), "{} twice", t.name);
        }
    }

    /// docs/nodes.md's topic table is the graph's: regenerate it from [`docs_table`] (the
    /// failure message prints it) when the graph changes.
    #[test]
    fn docs_topic_table_is_the_graph() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/nodes.md");
        let text = std::fs::read_to_string(path).unwrap();
        let expected = docs_table();
        let header = expected.lines().next().unwrap();
        let start = text.find(header).expect("docs/nodes.md has no graph topic table");
        let table: String =
            text[start..].lines().take_while(|l| l.starts_with('|')).map(|l| format!("{l}\n")).collect();
        assert_eq!(
            table, expected,
            "docs/nodes.md's topic table differs from nodes/src/graph.rs; it should read:\n{expected}"
        );
    }

    /// The profiles the previous per-topic functions gave, unchanged.
    #[test]
    fn qos_classes_keep_their_depths_and_durability() {
        assert_eq!(MsgType::Image.bag_qos(), Qos { reliable: true, transient_local: false, depth: 4 });
        assert_eq!(MsgType::CameraInfo.bag_qos(), Qos { reliable: true, transient_local: true, depth: 1 });
        assert_eq!(MsgType::Clock.bag_qos(), Qos { reliable: true, transient_local: false, depth: 1 });
        assert_eq!(MsgType::SkyTruth.bag_qos(), Qos { reliable: true, transient_local: false, depth: 10 });
    }
}
