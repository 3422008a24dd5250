//! Sextant's ROS 2 messages as serde structs, field for field in `.msg` order, so that the CDR
//! serialiser of ros2-client (or any other CDR encoder) writes exactly what a ROS 2 node expects.
//!
//! * [`sextant`]: the `sextant_msgs` interface package (`msgs/msg/*.msg`, built by `colcon` for
//!   ROS 2 users).
//! * [`builtin_interfaces`], [`std_msgs`], [`sensor_msgs`], [`geometry_msgs`], [`rosgraph_msgs`],
//!   [`tf2_msgs`], [`diagnostic_msgs`], [`nav_msgs`]: the
//!   standard types Sextant uses, with their definitions in `msgs/defs/`.
//!
//! Every type implements [`RosMessage`]: its ROS name (`package/msg/Name`, the one place that holds
//! it), its `.msg` text and the types it depends on, from which [`RosMessage::schema_text`] builds the
//! `ros2msg` schema of an MCAP channel. `uint8[]` payloads use `serde_bytes` (one copy, not one
//! call per element).
//!
//! Conventions (pixels, frames, quaternions, units) are the project's: `docs/conventions.md`.

pub mod builtin_interfaces;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod sextant;
pub mod std_msgs;
pub mod tf2_msgs;

/// A ROS 2 message type: its name and definition.
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned + 'static {
    /// Interface package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `Image`.
    const NAME: &'static str;
    /// The `.msg` text.
    const DEFINITION: &'static str;
    /// `(package/msg/Name, definition)` of every type this one uses, directly or not, each once,
    /// in depth-first order of first use.
    fn dependencies() -> Vec<(String, &'static str)>;

    /// `package/msg/Name`, as used by MCAP schemas and `ros2 topic info`.
    fn ros_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// The DDS type name ROS 2 uses on the wire: `package::msg::dds_::Name_`.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }

    /// The full `ros2msg` schema: the definition, then each dependency after a line of 80 `=` and
    /// `MSG: package/msg/Name` (the layout rosbag2 writes and ROS 2 bag readers expect).
    fn schema_text() -> String {
        let mut text = Self::DEFINITION.trim_end().to_string();
        text.push('\n');
        for (name, def) in Self::dependencies() {
            text.push_str(&"=".repeat(80));
            text.push_str("\nMSG: ");
            text.push_str(&name);
            text.push('\n');
            text.push_str(def.trim_end());
            text.push('\n');
        }
        text
    }
}

/// Collect `T` and its dependencies into `out` (no duplicates).
#[doc(hidden)]
pub fn push_dependency<T: RosMessage>(out: &mut Vec<(String, &'static str)>) {
    let name = T::ros_name();
    if out.iter().any(|(n, _)| *n == name) {
        return;
    }
    out.push((name, T::DEFINITION));
    for dep in T::dependencies() {
        if !out.iter().any(|(n, _)| *n == dep.0) {
            out.push(dep);
        }
    }
}

/// Implement [`RosMessage`] (and, with the `ros2` feature, `ros2_client::Message`).
macro_rules! ros_message {
    ($ty:ty, $pkg:literal, $name:literal, $file:literal, [$($dep:ty),* $(,)?]) => {
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const DEFINITION: &'static str = include_str!($file);
            #[allow(unused_mut)]
            fn dependencies() -> Vec<(String, &'static str)> {
                let mut out = Vec::new();
                $($crate::push_dependency::<$dep>(&mut out);)*
                out
            }
        }
        #[cfg(feature = "ros2")]
        impl ros2_client::Message for $ty {}
    };
}
pub(crate) use ros_message;

/// Every message type of this crate: `(ros_name, definition)`; the interface test walks it.
pub fn all_definitions() -> Vec<(String, &'static str)> {
    fn entry<T: RosMessage>() -> (String, &'static str) {
        (T::ros_name(), T::DEFINITION)
    }
    vec![
        entry::<builtin_interfaces::Time>(),
        entry::<std_msgs::Header>(),
        entry::<sensor_msgs::Image>(),
        entry::<sensor_msgs::RegionOfInterest>(),
        entry::<sensor_msgs::CameraInfo>(),
        entry::<geometry_msgs::Vector3>(),
        entry::<geometry_msgs::Point>(),
        entry::<geometry_msgs::Quaternion>(),
        entry::<geometry_msgs::QuaternionStamped>(),
        entry::<geometry_msgs::Pose>(),
        entry::<geometry_msgs::PoseStamped>(),
        entry::<rosgraph_msgs::Clock>(),
        entry::<sensor_msgs::CompressedImage>(),
        entry::<sensor_msgs::Imu>(),
        entry::<geometry_msgs::Transform>(),
        entry::<geometry_msgs::TransformStamped>(),
        entry::<geometry_msgs::PoseWithCovariance>(),
        entry::<geometry_msgs::PoseWithCovarianceStamped>(),
        entry::<geometry_msgs::Twist>(),
        entry::<geometry_msgs::TwistWithCovariance>(),
        entry::<nav_msgs::Odometry>(),
        entry::<tf2_msgs::TFMessage>(),
        entry::<diagnostic_msgs::KeyValue>(),
        entry::<diagnostic_msgs::DiagnosticStatus>(),
        entry::<diagnostic_msgs::DiagnosticArray>(),
        entry::<sextant::TrueStar>(),
        entry::<sextant::TruePlanet>(),
        entry::<sextant::SkyTruth>(),
        entry::<sextant::StarObservation>(),
        entry::<sextant::StarObservations>(),
        entry::<sextant::AttitudeSolution>(),
        entry::<sextant::AttitudeError>(),
        entry::<sextant::CentroidError>(),
    ]
}
