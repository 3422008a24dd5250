//! `/diagnostics` for every node, in the `diagnostic_updater` conventions: one
//! `diagnostic_msgs/DiagnosticArray` a second, one `DiagnosticStatus` per node named
//! `"<node>: <task>"` with `hardware_id` the node's fully qualified name, a one-line message, and
//! the figures as key/value pairs (`frame rate (Hz)`, `frames`, `frames dropped`, `processing
//! time mean (ms)`, `processing time max (ms)`, plus what the node adds). Levels:
//!
//! * `OK`: frames arrive and are processed;
//! * `WARN`: no frame in the last [`STALE_AFTER_S`] seconds, frames dropped in the last window,
//!   or what the node reports ([`Health::warn`]: the estimator when lost in space has failed on
//!   [`Health::WARN_AFTER_FAILURES`] frames in a row);
//! * `ERROR`: the DDS event loop stopped ([`crate::runtime::dds_failure`]) or the node says so.
//!
//! [`Health`] is the pure part (counts in, status out, tested here); [`spawn`] publishes it.

use crate::graph;
use crate::runtime::{dds_failure, publish_or_log, wall_stamp, RosNode};
use anyhow::Result;
use sextant_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use sextant_msgs::std_msgs::Header;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Publication period of `/diagnostics`.
pub const PERIOD: Duration = Duration::from_secs(1);
/// No frame for this long is a warning.
pub const STALE_AFTER_S: f64 = 3.0;

/// A node's health, updated by its loop and read by the publisher.
#[derive(Debug)]
pub struct Health {
    task: String,
    started: Instant,
    frames: u64,
    dropped: u64,
    last_frame: Option<Instant>,
    window_start: Instant,
    window_frames: u64,
    window_dropped: u64,
    window_ms_sum: f64,
    window_ms_max: f64,
    /// Rate, processing time and drops of the last complete window.
    last_window: Window,
    warn: Option<String>,
    error: Option<String>,
    extra: Vec<(String, String)>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Window {
    rate_hz: f64,
    mean_ms: f64,
    max_ms: f64,
    dropped: u64,
}

impl Health {
    /// Consecutive lost-in-space failures after which the estimator warns.
    pub const WARN_AFTER_FAILURES: u32 = 5;

    /// A node doing `task` ("frames rendered", "images centroided", "attitude solutions").
    pub fn new(task: &str, now: Instant) -> Health {
        Health {
            task: task.to_string(),
            started: now,
            frames: 0,
            dropped: 0,
            last_frame: None,
            window_start: now,
            window_frames: 0,
            window_dropped: 0,
            window_ms_sum: 0.0,
            window_ms_max: 0.0,
            last_window: Window::default(),
            warn: None,
            error: None,
            extra: Vec::new(),
        }
    }

    /// One frame processed in `processing_ms`.
    pub fn frame(&mut self, processing_ms: f64, now: Instant) {
        self.frames += 1;
        self.window_frames += 1;
        self.last_frame = Some(now);
        if processing_ms.is_finite() {
            self.window_ms_sum += processing_ms;
            self.window_ms_max = self.window_ms_max.max(processing_ms);
        }
    }

    /// `n` frames lost or skipped.
    pub fn dropped(&mut self, n: u64) {
        self.dropped += n;
        self.window_dropped += n;
    }

    /// A warning the node raises (`None` clears it).
    pub fn warn(&mut self, why: Option<String>) {
        self.warn = why;
    }

    /// An error the node raises (`None` clears it).
    pub fn error(&mut self, why: Option<String>) {
        self.error = why;
    }

    /// A figure of the node's own (replaces one of the same key).
    pub fn set(&mut self, key: &str, value: impl ToString) {
        let value = value.to_string();
        match self.extra.iter_mut().find(|(k, _)| k == key) {
            Some(kv) => kv.1 = value,
            None => self.extra.push((key.to_string(), value)),
        }
    }

    /// Close the current window at `now` (the publisher does, once a period).
    fn roll(&mut self, now: Instant) {
        let span = now.saturating_duration_since(self.window_start).as_secs_f64();
        self.last_window = Window {
            rate_hz: if span > 0.0 { self.window_frames as f64 / span } else { 0.0 },
            mean_ms: if self.window_frames > 0 { self.window_ms_sum / self.window_frames as f64 } else { 0.0 },
            max_ms: self.window_ms_max,
            dropped: self.window_dropped,
        };
        self.window_start = now;
        self.window_frames = 0;
        self.window_dropped = 0;
        self.window_ms_sum = 0.0;
        self.window_ms_max = 0.0;
    }

    /// The status at `now` (closing the window), with `dds_error` the DDS failure if any.
    pub fn status(&mut self, hardware_id: &str, now: Instant, dds_error: Option<&str>) -> DiagnosticStatus {
        self.roll(now);
        let idle_s = now.saturating_duration_since(self.last_frame.unwrap_or(self.started)).as_secs_f64();
        let w = self.last_window;
        let (level, message) = if let Some(e) = dds_error.map(str::to_string).or_else(|| self.error.clone()) {
            (DiagnosticStatus::ERROR, e)
        } else if let Some(w) = &self.warn {
            (DiagnosticStatus::WARN, w.clone())
        } else if idle_s > STALE_AFTER_S {
            (DiagnosticStatus::WARN, format!("no frame for {idle_s:.1} s"))
        } else if w.dropped > 0 {
            (
                DiagnosticStatus::WARN,
                format!("{} frame(s) dropped in the last {:.0} s", w.dropped, PERIOD.as_secs_f64()),
            )
        } else {
            (DiagnosticStatus::OK, format!("{:.1} Hz", w.rate_hz))
        };
        let mut values = vec![
            kv("frame rate (Hz)", format!("{:.2}", w.rate_hz)),
            kv("frames", self.frames),
            kv("frames dropped", self.dropped),
            kv("frames dropped (last window)", w.dropped),
            kv("processing time mean (ms)", format!("{:.3}", w.mean_ms)),
            kv("processing time max (ms)", format!("{:.3}", w.max_ms)),
            kv("seconds since last frame", format!("{idle_s:.2}")),
        ];
        values.extend(self.extra.iter().map(|(k, v)| kv(k, v)));
        let node = hardware_id.rsplit('/').next().unwrap_or(hardware_id);
        DiagnosticStatus {
            level,
            name: format!("{node}: {}", self.task),
            message,
            hardware_id: hardware_id.to_string(),
            values,
        }
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue { key: key.to_string(), value: value.to_string() }
}

/// A node's health, shared between its loop and the publisher thread.
pub type SharedHealth = Arc<Mutex<Health>>;

/// Start publishing `health` on `/diagnostics` every [`PERIOD`] from a thread of its own (so a
/// node whose loop waits for frames still reports). Stamps are wall-clock time.
pub fn spawn(ros: &mut RosNode, health: SharedHealth) -> Result<()> {
    let publisher = ros.publisher_on::<DiagnosticArray>(&graph::DIAGNOSTICS)?;
    let hardware_id = ros.names.fully_qualified();
    let shutdown = ros.shutdown.clone();
    std::thread::Builder::new().name("diagnostics".into()).spawn(move || {
        while !shutdown.requested() {
            std::thread::sleep(PERIOD);
            let status = match health.lock() {
                Ok(mut h) => h.status(&hardware_id, Instant::now(), dds_failure()),
                Err(_) => break,
            };
            let stamp = wall_stamp();
            let msg = DiagnosticArray { header: Header { stamp, frame_id: String::new() }, status: vec![status] };
            publish_or_log(&publisher, msg, "diagnostics");
        }
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        &s.values.iter().find(|kv| kv.key == key).unwrap_or_else(|| panic!("{key} missing")).value
    }

    #[test]
    fn a_steady_stream_is_ok_with_its_rate_and_times() {
        let t0 = Instant::now();
        let mut h = Health::new("images centroided", t0);
        for i in 1..=10u32 {
            h.frame(2.0 + f64::from(i) * 0.1, t0 + Duration::from_millis(100 * u64::from(i)));
        }
        let s = h.status("/alg/centroider", t0 + Duration::from_secs(1), None);
        assert_eq!(s.level, DiagnosticStatus::OK, "{s:?}");
        assert_eq!(s.name, "centroider: images centroided");
        assert_eq!(s.hardware_id, "/alg/centroider");
        assert_eq!(value(&s, "frame rate (Hz)"), "10.00");
        assert_eq!(value(&s, "processing time max (ms)"), "3.000");
        assert_eq!(value(&s, "processing time mean (ms)"), "2.550");
        assert_eq!(value(&s, "frames"), "10");
    }

    #[test]
    fn drops_silence_node_warnings_and_dds_failure_raise_the_level() {
        let t0 = Instant::now();
        let mut h = Health::new("x", t0);
        h.frame(1.0, t0);
        h.dropped(2);
        let s = h.status("/x", t0 + Duration::from_secs(1), None);
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert!(s.message.contains("2 frame(s) dropped"), "{}", s.message);
        // The next window has no drop but no frame for 4 s: stale warning.
        let s = h.status("/x", t0 + Duration::from_secs(4), None);
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert!(s.message.contains("no frame for 4.0 s"), "{}", s.message);
        h.frame(1.0, t0 + Duration::from_secs(4));
        h.warn(Some("lost in space failed on 5 frames in a row".into()));
        let s = h.status("/x", t0 + Duration::from_secs(5), None);
        assert_eq!(
            (s.level, s.message.as_str()),
            (DiagnosticStatus::WARN, "lost in space failed on 5 frames in a row")
        );
        let s = h.status("/x", t0 + Duration::from_secs(5), Some("a DDS event loop stopped"));
        assert_eq!(s.level, DiagnosticStatus::ERROR);
        h.warn(None);
        h.frame(1.0, t0 + Duration::from_secs(6));
        h.set("solved", 7);
        h.set("solved", 8);
        let s = h.status("/x", t0 + Duration::from_secs(6), None);
        assert_eq!(s.level, DiagnosticStatus::OK, "{s:?}");
        assert_eq!(value(&s, "solved"), "8");
        assert_eq!(s.values.iter().filter(|kv| kv.key == "solved").count(), 1);
    }
}
