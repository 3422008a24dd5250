//! The recorder: subscribes to Sextant's topics and writes a ROS 2 MCAP bag (`sextant_bag`).
//!
//! Subscriptions drain on one thread; serialisation to CDR happens there, compression and writing
//! on a writer thread fed through a bounded queue, so a slow disk drops (and counts) messages
//! instead of stalling DDS. On SIGINT/SIGTERM the queue is drained and the bag finished (summary
//! and index written).

use crate::graph::{ros_topic_name, topic_of, MsgType, GRAPH};
use crate::runtime::{RosNode, SequenceGaps};
use crate::with_msg_type;
use anyhow::{bail, Context, Result};
use ros2_client::Subscription;
use serde::{Deserialize, Serialize};
use sextant_bag::{cdr, BagWriter, Compression, WriterOptions};
use sextant_msgs::RosMessage;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Configuration of the `recorder` node (and `sextant record`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// The bag. With splitting, `NAME_0.mcap`, `NAME_1.mcap`, ...
    pub output: PathBuf,
    /// Topics to record (absolute names). Empty: the graph's topics at the root namespace, plus
    /// every discovered topic of a type Sextant knows (checked every 0.25 s, so namespaced
    /// side-by-side chains are recorded too).
    pub topics: Vec<String>,
    /// `none`, `lz4` or `zstd` (default).
    pub compression: String,
    /// Start a new file after this many MB of messages (0: never).
    pub split_size_mb: u64,
    /// Start a new file after this many seconds (0: never).
    pub split_duration_s: f64,
    /// Messages queued for the writer before new ones are dropped (and counted).
    pub queue: usize,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        RecorderConfig {
            output: PathBuf::from("sextant.mcap"),
            topics: Vec::new(),
            compression: "zstd".into(),
            split_size_mb: 0,
            split_duration_s: 0.0,
            queue: 64,
        }
    }
}

/// The graph's topics at the root namespace (from [`GRAPH`]).
pub fn default_topics() -> Vec<(String, MsgType)> {
    GRAPH.iter().map(|t| (t.root_name(), t.ty)).collect()
}

/// What was recorded.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordSummary {
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    /// Messages written per topic.
    pub per_topic: Vec<(String, u64)>,
    /// Messages dropped because the writer was behind.
    pub dropped: u64,
    /// Messages the recorder never received, per topic where there were any: gaps in each
    /// publisher's sequence numbers (a reader that fell more than its QoS depth behind). A loss
    /// after a publisher's last message received shows in no gap.
    pub lost: Vec<(String, u64)>,
}

impl RecordSummary {
    /// `", 3 lost before they were received (/star_tracker/image 3)"`, or empty if none was.
    pub fn lost_text(&self) -> String {
        let total: u64 = self.lost.iter().map(|(_, n)| n).sum();
        if total == 0 {
            return String::new();
        }
        let each: Vec<String> = self.lost.iter().map(|(t, n)| format!("{t} {n}")).collect();
        format!(", {total} lost before they were received ({})", each.join(", "))
    }
}

trait Source {
    fn topic(&self) -> &str;
    fn ty(&self) -> MsgType;
    /// Serialized messages waiting on the subscription.
    fn drain(&self, out: &mut Vec<Vec<u8>>);
    /// Messages lost before they were received, so far.
    fn lost(&self) -> u64;
    /// When a message was last taken (or the reader last replaced), for the wedge watch.
    fn last_received(&self) -> Option<Instant>;
    /// Replace the DDS reader by a new one (keeping the counts and the sequence tracking).
    fn resubscribe(&mut self, ros: &mut RosNode) -> Result<()>;
}

struct Typed<M: RosMessage + ros2_client::Message> {
    topic: String,
    ty: MsgType,
    sub: Subscription<M>,
    gaps: std::cell::RefCell<SequenceGaps<ros2_client::Gid>>,
    lost: std::cell::Cell<u64>,
    last_received: std::cell::Cell<Option<Instant>>,
}

impl<M: RosMessage + ros2_client::Message + 'static> Source for Typed<M> {
    fn topic(&self) -> &str {
        &self.topic
    }
    fn ty(&self) -> MsgType {
        self.ty
    }
    fn drain(&self, out: &mut Vec<Vec<u8>>) {
        for _ in 0..64 {
            match self.sub.take() {
                Ok(Some((m, info))) => {
                    let Some(missing) = self.gaps.borrow_mut().observe(info.publisher_gid(), info.sequence_number())
                    else {
                        continue; // recorded already (a replaced reader can be sent it again)
                    };
                    if missing > 0 {
                        self.lost.set(self.lost.get() + missing);
                        log::warn!("{}: {missing} message(s) lost before they were received", self.topic);
                    }
                    self.last_received.set(Some(Instant::now()));
                    match cdr::encode(&m) {
                        Ok(b) => out.push(b),
                        Err(e) => log::warn!("{}: cannot serialise a message: {e}", self.topic),
                    }
                }
                Ok(None) => break,
                Err(e) => log::warn!("{}: unreadable message skipped: {e:?}", self.topic),
            }
        }
    }
    fn lost(&self) -> u64 {
        self.lost.get()
    }
    fn last_received(&self) -> Option<Instant> {
        self.last_received.get()
    }
    fn resubscribe(&mut self, ros: &mut RosNode) -> Result<()> {
        self.sub = ros.subscription::<M>(&self.topic, self.ty.qos())?;
        self.last_received.set(Some(Instant::now()));
        Ok(())
    }
}

/// How long an image topic may be silent while the other topics flow before its reader is
/// replaced: rustdds 0.15.1's reliable reader of 2 MiB frames can wedge for good after the
/// process was starved of CPU (docs/nodes.md, "Topics"); a new reader matches afresh.
const WEDGED_AFTER: Duration = Duration::from_secs(2);

/// The image sources that look wedged: silent for [`WEDGED_AFTER`] after having received,
/// while some other source received within the last half second.
fn wedged(kinds: &[(MsgType, Option<Instant>)], now: Instant) -> Vec<usize> {
    let others_flowing = kinds.iter().any(|(ty, last)| {
        *ty != MsgType::Image && last.is_some_and(|t| now.duration_since(t) < Duration::from_millis(500))
    });
    if !others_flowing {
        return Vec::new();
    }
    kinds
        .iter()
        .enumerate()
        .filter(|(_, (ty, last))| *ty == MsgType::Image && last.is_some_and(|t| now.duration_since(t) > WEDGED_AFTER))
        .map(|(i, _)| i)
        .collect()
}

fn subscribe(ros: &mut RosNode, topic: &str, ty: MsgType) -> Result<Box<dyn Source>> {
    with_msg_type!(ty, T => {
        let sub = ros.subscription::<T>(topic, ty.qos())?;
        let (gaps, lost, last_received) = Default::default();
        Ok(Box::new(Typed::<T> { topic: topic.to_string(), ty, sub, gaps, lost, last_received }) as Box<dyn Source>)
    })
}

struct Item {
    topic: String,
    ty: MsgType,
    time_ns: u64,
    data: Vec<u8>,
}

fn file_name(base: &Path, index: usize, split: bool) -> PathBuf {
    if !split {
        return base.to_path_buf();
    }
    let stem = base.file_stem().and_then(|s| s.to_str()).unwrap_or("sextant");
    base.with_file_name(format!("{stem}_{index}.mcap"))
}

fn writer_thread(cfg: RecorderConfig, rx: Receiver<Item>) -> Result<(Vec<PathBuf>, HashMap<String, u64>)> {
    let compression: Compression = cfg.compression.parse().map_err(anyhow::Error::msg)?;
    let opts = WriterOptions { compression, ..Default::default() };
    let split = cfg.split_size_mb > 0 || cfg.split_duration_s > 0.0;
    let mut files = vec![file_name(&cfg.output, 0, split)];
    let mut w = BagWriter::create(&files[0], &opts)?;
    let mut opened = Instant::now();
    let mut counts: HashMap<String, u64> = HashMap::new();
    for item in rx {
        let too_big = cfg.split_size_mb > 0 && w.bytes_written() >= cfg.split_size_mb * 1_000_000;
        let too_old = cfg.split_duration_s > 0.0 && opened.elapsed().as_secs_f64() >= cfg.split_duration_s;
        if too_big || too_old {
            w.finish()?;
            let next = file_name(&cfg.output, files.len(), true);
            log::info!("split: now writing {}", next.display());
            w = BagWriter::create(&next, &opts)?;
            files.push(next);
            opened = Instant::now();
        }
        with_msg_type!(item.ty, T => w.add_topic::<T>(&item.topic, item.ty.bag_qos()))?;
        w.write_serialized(&item.topic, item.time_ns, item.time_ns, &item.data)?;
        *counts.entry(item.topic).or_default() += 1;
    }
    w.finish()?;
    Ok((files, counts))
}

/// Record until shutdown (or until `stop` returns true). Returns what was written.
pub fn record(ros: &mut RosNode, cfg: &RecorderConfig, mut stop: impl FnMut() -> bool) -> Result<RecordSummary> {
    let _: Compression = cfg.compression.parse().map_err(anyhow::Error::msg)?;
    if cfg.queue == 0 {
        bail!("queue must be at least 1");
    }
    if let Some(dir) = cfg.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let (tx, rx): (SyncSender<Item>, Receiver<Item>) = sync_channel(cfg.queue);
    let wcfg = cfg.clone();
    let writer = std::thread::Builder::new().name("bag writer".into()).spawn(move || writer_thread(wcfg, rx))?;
    let mut sources: Vec<Box<dyn Source>> = Vec::new();
    let mut known: HashMap<String, MsgType> = HashMap::new();
    for t in &cfg.topics {
        // The type from the graph's table: the topic in any namespace (relative names) or exactly.
        let ty = topic_of(t).map(|g| g.ty).with_context(|| {
            format!("topic {t} is not one of the graph's (nodes/src/graph.rs); record it by discovery (topics = [])")
        })?;
        sources.push(subscribe(ros, t, ty)?);
        known.insert(t.clone(), ty);
    }
    let discover = cfg.topics.is_empty();
    if discover {
        // The graph's own topics from the start (before discovery sees them: no first frame lost);
        // everything else (namespaced chains) as discovery finds its writers, which the nodes
        // create at start-up, well before the first frame.
        for (t, ty) in default_topics() {
            sources.push(subscribe(ros, &t, ty)?);
            known.insert(t, ty);
        }
    }
    let mut last_discovery = Instant::now() - Duration::from_secs(10);
    let mut last_wedge_check = Instant::now();
    let mut buf = Vec::new();
    let mut dropped = 0u64;
    let mut writer_gone = false;
    while !ros.shutdown.requested() && !stop() && !writer_gone {
        if discover && last_discovery.elapsed() > Duration::from_millis(250) {
            last_discovery = Instant::now();
            for t in ros.context.discovered_topics() {
                let (Some(name), Some(ty)) = (ros_topic_name(&t.name), MsgType::from_name(&t.type_name)) else {
                    continue;
                };
                if name == "/rosout" || name == "/parameter_events" || known.contains_key(&name) {
                    continue;
                }
                log::info!("recording {name} ({})", ty.ros_name());
                sources.push(subscribe(ros, &name, ty)?);
                known.insert(name, ty);
            }
        }
        if last_wedge_check.elapsed() > Duration::from_millis(500) {
            let now = Instant::now();
            last_wedge_check = now;
            let kinds: Vec<(MsgType, Option<Instant>)> = sources.iter().map(|s| (s.ty(), s.last_received())).collect();
            for i in wedged(&kinds, now) {
                log::warn!(
                    "{}: nothing for {} s while the other topics flow; replacing its reader (a wedged \
                     rustdds reliable reader, docs/nodes.md)",
                    sources[i].topic(),
                    WEDGED_AFTER.as_secs()
                );
                sources[i].resubscribe(ros)?;
            }
        }
        let mut any = false;
        for s in &sources {
            s.drain(&mut buf);
            if buf.is_empty() {
                continue;
            }
            any = true;
            let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_nanos() as u64;
            for data in buf.drain(..) {
                match tx.try_send(Item { topic: s.topic().to_string(), ty: s.ty(), time_ns: now, data }) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => {
                        dropped += 1;
                        if dropped.is_power_of_two() {
                            log::warn!("the bag writer is behind: {dropped} message(s) dropped so far");
                        }
                    }
                    Err(TrySendError::Disconnected(_)) => writer_gone = true,
                }
            }
        }
        if !any {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    // Whatever arrived before the stop.
    for s in &sources {
        s.drain(&mut buf);
        let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default().as_nanos() as u64;
        for data in buf.drain(..) {
            let _ = tx.send(Item { topic: s.topic().to_string(), ty: s.ty(), time_ns: now, data });
        }
    }
    drop(tx);
    let (files, counts) = writer.join().map_err(|_| anyhow::anyhow!("the bag writer thread panicked"))??;
    let mut per_topic: Vec<(String, u64)> = counts.into_iter().collect();
    per_topic.sort();
    let mut lost: Vec<(String, u64)> =
        sources.iter().filter(|s| s.lost() > 0).map(|s| (s.topic().to_string(), s.lost())).collect();
    lost.sort();
    Ok(RecordSummary { files, per_topic, dropped, lost })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_bag::{read_bag, Flow};
    use sextant_msgs::sensor_msgs::Image;

    #[test]
    fn the_writer_splits_by_size_and_every_file_is_complete() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = RecorderConfig {
            output: dir.path().join("run.mcap"),
            split_size_mb: 3,
            compression: "lz4".into(),
            ..Default::default()
        };
        let (tx, rx) = sync_channel(4);
        let w = std::thread::spawn(move || writer_thread(cfg, rx));
        let img = Image {
            width: 1024,
            height: 1024,
            step: 2048,
            encoding: "mono16".into(),
            data: vec![7; 2 << 20],
            ..Default::default()
        };
        for k in 0..5u64 {
            let data = cdr::encode(&img).unwrap();
            tx.send(Item { topic: "/star_tracker/image".into(), ty: MsgType::Image, time_ns: k, data }).unwrap();
        }
        drop(tx);
        let (files, counts) = w.join().unwrap().unwrap();
        assert_eq!(counts["/star_tracker/image"], 5);
        // 2 MiB per message, a new file once 3 MB are written: 2 + 2 + 1 messages.
        assert_eq!(files.len(), 3, "{files:?}");
        assert!(files[0].ends_with("run_0.mcap") && files[2].ends_with("run_2.mcap"));
        let mut total = 0;
        for f in &files {
            let report = read_bag(f, |m| {
                assert_eq!(m.schema_name, "sensor_msgs/msg/Image");
                total += 1;
                Flow::Continue
            })
            .unwrap();
            assert!(report.problems.is_empty() && !report.truncated, "{f:?}: {report:?}");
        }
        assert_eq!(total, 5);
    }

    #[test]
    fn an_image_topic_silent_while_others_flow_counts_as_wedged() {
        let now = Instant::now() + Duration::from_secs(10);
        let ago = |ms: u64| Some(now - Duration::from_millis(ms));
        let truth = (MsgType::SkyTruth, ago(100));
        // Silent for 3 s while truth flows: wedged.
        assert_eq!(wedged(&[(MsgType::Image, ago(3000)), truth], now), vec![0]);
        // Silent for 1 s: not yet.
        assert!(wedged(&[(MsgType::Image, ago(1000)), truth], now).is_empty());
        // Everything silent (the run ended): not wedged.
        assert!(wedged(&[(MsgType::Image, ago(3000)), (MsgType::SkyTruth, ago(2900))], now).is_empty());
        // Never received anything: not wedged (nothing published yet).
        assert!(wedged(&[(MsgType::Image, None), truth], now).is_empty());
        // Only image topics are watched.
        assert!(wedged(&[(MsgType::SkyTruth, ago(3000)), (MsgType::Clock, ago(10))], now).is_empty());
    }

    #[test]
    fn the_summary_names_what_was_lost_per_topic() {
        let mut s = RecordSummary::default();
        assert_eq!(s.lost_text(), "");
        s.lost = vec![("/star_tracker/image".into(), 3), ("/star_tracker/truth".into(), 1)];
        assert_eq!(s.lost_text(), ", 4 lost before they were received (/star_tracker/image 3, /star_tracker/truth 1)");
    }

    #[test]
    fn bad_settings_are_refused() {
        let (tx, rx) = sync_channel::<Item>(1);
        drop(tx);
        let cfg = RecorderConfig { compression: "gzip".into(), ..Default::default() };
        assert!(writer_thread(cfg, rx).unwrap_err().to_string().contains("not one of none, lz4, zstd"));
    }
}
