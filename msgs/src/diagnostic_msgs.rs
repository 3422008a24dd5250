//! `diagnostic_msgs`: the `/diagnostics` topic, as `diagnostic_updater` publishes it.

use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Name of the value.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: one component's state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    /// `"<node name>: <task>"` (diagnostic_updater's naming).
    pub name: String,
    /// One line summary.
    pub message: String,
    /// The hardware (Sextant: the node's fully qualified name).
    pub hardware_id: String,
    /// Details.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// All well.
    pub const OK: u8 = 0;
    /// Working, with a problem.
    pub const WARN: u8 = 1;
    /// Not working.
    pub const ERROR: u8 = 2;
    /// No recent data.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp of the report.
    pub header: Header,
    /// The components.
    pub status: Vec<DiagnosticStatus>,
}

crate::ros_message!(KeyValue, "diagnostic_msgs", "KeyValue", "../defs/diagnostic_msgs/KeyValue.msg", []);
crate::ros_message!(
    DiagnosticStatus,
    "diagnostic_msgs",
    "DiagnosticStatus",
    "../defs/diagnostic_msgs/DiagnosticStatus.msg",
    [KeyValue]
);
crate::ros_message!(
    DiagnosticArray,
    "diagnostic_msgs",
    "DiagnosticArray",
    "../defs/diagnostic_msgs/DiagnosticArray.msg",
    [Header, DiagnosticStatus]
);
