//! The QoS of every topic, chosen once here (docs/nodes.md has the table and the reasons).
//!
//! All data topics are **reliable** (a best-effort writer never matches a reliable reader, so a
//! reliable writer is the one that works with every ROS 2 subscriber) and **volatile**, with a
//! shallow keep-last history so a slow reader loses old frames rather than stalling the writer.

use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;
use std::time::Duration;

fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::Wait(Duration::from_millis(100)) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// `star_tracker/image`: 2 MiB frames. Depth 4: a reader stalled for up to three frame periods
/// still gets every frame; one that falls further behind loses the oldest, and the centroider
/// skips to the newest of what it has (and counts what it skipped), so latency stays bounded.
pub fn image() -> QosProfile {
    reliable(4)
}

/// Readers of `star_tracker/image`: best effort (it matches the reliable writer), depth 4.
pub fn image_reader() -> QosProfile {
    image().reliability(Reliability::BestEffort)
}

/// `star_tracker/camera_info`: transient-local, so a late joiner gets the current calibration.
pub fn camera_info() -> QosProfile {
    reliable(1).durability(Durability::TransientLocal)
}

/// Per-frame results (`truth`, `stars`, `attitude`, errors, `/attitude/command`): small messages,
/// depth 10 so short bursts are not lost.
pub fn results() -> QosProfile {
    reliable(10)
}

/// `/clock`: newest only (ROS 2's clock QoS depth); reliable so it matches every reader.
pub fn clock() -> QosProfile {
    reliable(1)
}
