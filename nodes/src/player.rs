//! The player: republishes a bag with its recorded timing, like `ros2 bag play`.

use crate::graph::MsgType;
use crate::runtime::RosNode;
use crate::with_msg_type;
use anyhow::{ensure, Result};
use ros2_client::Publisher;
use sextant_bag::{cdr, read_bag, Flow};
use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Playback settings.
#[derive(Clone, Debug, PartialEq)]
pub struct PlayOptions {
    /// Speed factor (2 = twice as fast).
    pub rate: f64,
    /// Start over at the end, until stopped.
    pub looping: bool,
    /// Only these topics (empty: all).
    pub topics: Vec<String>,
    /// Skip the first `start_s` seconds of the bag.
    pub start_s: f64,
    /// Play at most this long (bag time), s; `None`: to the end.
    pub duration_s: Option<f64>,
}

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions { rate: 1.0, looping: false, topics: Vec::new(), start_s: 0.0, duration_s: None }
    }
}

/// What was played.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlaySummary {
    /// Messages published.
    pub published: u64,
    /// Messages of unknown types or that did not decode.
    pub skipped: u64,
    /// Passes over the bag.
    pub passes: u32,
    /// Topics whose reliable subscribers had not acknowledged every message [`ACK_WAIT`] after
    /// the last one (they may have missed some).
    pub unacknowledged: Vec<String>,
}

/// How long the end of a play waits for reliable subscribers to acknowledge the last messages.
pub const ACK_WAIT: Duration = Duration::from_secs(10);

/// A publisher of any of the graph's types, fed serialized messages.
trait ReplayPublisher {
    /// Decode a serialized message and publish it.
    fn publish_serialized(&self, data: &[u8]) -> Result<()>;
    /// Wait until every reliable subscriber acknowledged all published messages (false: timed
    /// out).
    fn wait_for_acknowledgments(&self, max_wait: Duration) -> bool;
}

impl<T: serde::Serialize + serde::de::DeserializeOwned> ReplayPublisher for Publisher<T> {
    fn publish_serialized(&self, data: &[u8]) -> Result<()> {
        let m: T = cdr::decode(data)?;
        self.publish(m).map_err(|e| anyhow::anyhow!("publishing: {e}"))
    }

    fn wait_for_acknowledgments(&self, max_wait: Duration) -> bool {
        Publisher::wait_for_acknowledgments(self, max_wait).unwrap_or(false)
    }
}

fn publisher(ros: &mut RosNode, topic: &str, ty: MsgType) -> Result<Box<dyn ReplayPublisher>> {
    with_msg_type!(ty, T => {
        let p: Publisher<T> = ros.publisher::<T>(topic, ty.qos())?;
        Ok(Box::new(p))
    })
}

/// Play `bag` on `ros` until its end (or shutdown).
pub fn play(ros: &mut RosNode, bag: &Path, opts: &PlayOptions) -> Result<PlaySummary> {
    ensure!(opts.rate.is_finite() && opts.rate > 0.0, "--rate must be > 0");
    ensure!(opts.start_s.is_finite() && opts.start_s >= 0.0, "--start must be >= 0");
    let mut pubs: HashMap<String, Option<Box<dyn ReplayPublisher>>> = HashMap::new();
    // Every topic's publisher first, then a moment for subscribers to match them: a volatile
    // publisher created at its first message would lose it.
    let mut topics: Vec<(String, String)> = Vec::new();
    read_bag(bag, |m| {
        if (opts.topics.is_empty() || opts.topics.contains(&m.topic)) && !topics.iter().any(|(t, _)| *t == m.topic) {
            topics.push((m.topic.clone(), m.schema_name.clone()));
        }
        Flow::Continue
    })?;
    for (topic, schema) in &topics {
        let p = match MsgType::from_name(schema) {
            Some(ty) => match publisher(ros, topic, ty) {
                Ok(p) => Some(p),
                Err(e) => {
                    log::warn!("{topic}: {e:#}");
                    None
                }
            },
            None => {
                log::warn!("{topic}: type '{schema}' is not one Sextant can publish; skipped");
                None
            }
        };
        pubs.insert(topic.clone(), p);
    }
    let t_match = Instant::now();
    while t_match.elapsed() < Duration::from_secs(2)
        && !topics.iter().all(|(t, _)| ros.node.subscription_count(t) > 0)
        && !ros.shutdown.requested()
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let mut summary = PlaySummary::default();
    loop {
        summary.passes += 1;
        let mut t0: Option<u64> = None;
        let mut wall0 = Instant::now();
        let mut err = None;
        let report = read_bag(bag, |m| {
            if ros.shutdown.requested() {
                return Flow::Stop;
            }
            if !opts.topics.is_empty() && !opts.topics.contains(&m.topic) {
                return Flow::Continue;
            }
            let first = *t0.get_or_insert(m.log_time_ns);
            let since_s = m.log_time_ns.saturating_sub(first) as f64 * 1e-9;
            if since_s < opts.start_s {
                return Flow::Continue;
            }
            if opts.duration_s.is_some_and(|d| since_s > opts.start_s + d) {
                return Flow::Stop;
            }
            let target = Duration::from_secs_f64((since_s - opts.start_s) / opts.rate);
            if summary.published == 0 && summary.skipped == 0 {
                wall0 = Instant::now();
            }
            if let Some(wait) = target.checked_sub(wall0.elapsed()) {
                std::thread::sleep(wait);
            }
            let entry = pubs.get(&m.topic).and_then(|p| p.as_ref());
            match entry {
                Some(p) => match p.publish_serialized(&m.data) {
                    Ok(()) => summary.published += 1,
                    Err(e) => {
                        summary.skipped += 1;
                        log::warn!("{} at {:.3} s: {e:#}", m.topic, since_s);
                    }
                },
                None => summary.skipped += 1,
            }
            Flow::Continue
        });
        match report {
            Ok(r) if !r.problems.is_empty() => {
                log::warn!("{}: {}; {}", bag.display(), r.summary(), r.problems.join("; "))
            }
            Ok(_) => {}
            Err(e) => err = Some(e),
        }
        if let Some(e) = err {
            return Err(e.into());
        }
        if !opts.looping || ros.shutdown.requested() {
            break;
        }
    }
    // The process may exit next: a reliable subscriber still repairing the last messages
    // would lose them.
    let deadline = Instant::now() + ACK_WAIT;
    for (topic, p) in &pubs {
        if let Some(p) = p {
            if !p.wait_for_acknowledgments(deadline.saturating_duration_since(Instant::now())) {
                summary.unacknowledged.push(topic.clone());
                log::warn!("{topic}: a subscriber had not acknowledged every message after {ACK_WAIT:?}");
            }
        }
    }
    summary.unacknowledged.sort();
    Ok(summary)
}
