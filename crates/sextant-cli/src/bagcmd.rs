//! `sextant record` and `sextant play`: the recorder and player of `sextant-nodes` with CLI flags.
//! Both join the DDS domain of `ROS_DOMAIN_ID`: on a shared machine run them inside
//! `launch-scripts/isolated` with the graph.

use crate::args::{PlayArgs, RecordArgs};
use anyhow::Result;
use ros2_client::NodeOptions;
use sextant_nodes::names::Names;
use sextant_nodes::player::{play as play_bag, PlayOptions};
use sextant_nodes::recorder::{record as record_bag, RecorderConfig};
use sextant_nodes::runtime::{init_logging, RosNode};
use std::time::Instant;

/// `sextant record`.
pub fn record(a: &RecordArgs) -> Result<()> {
    init_logging(None);
    let cfg = RecorderConfig {
        output: a.output.clone(),
        topics: a.topics.clone(),
        compression: a.compression.clone(),
        split_size_mb: a.split_size_mb,
        split_duration_s: a.split_duration_s,
        ..Default::default()
    };
    let mut ros = RosNode::start(Names::new("/", "sextant_record", vec![])?, NodeOptions::new())?;
    let t0 = Instant::now();
    let limit = a.duration;
    let s = record_bag(&mut ros, &cfg, || limit.is_some_and(|d| t0.elapsed().as_secs_f64() >= d))?;
    for (topic, n) in &s.per_topic {
        eprintln!("  {topic}: {n}");
    }
    eprintln!(
        "wrote {} ({} messages dropped by a slow writer{})",
        s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
        s.dropped,
        s.lost_text()
    );
    Ok(())
}

/// `sextant play`.
pub fn play(a: &PlayArgs) -> Result<()> {
    init_logging(None);
    let opts = PlayOptions {
        rate: a.rate,
        looping: a.looping,
        topics: a.topics.clone(),
        start_s: a.start,
        duration_s: a.duration,
    };
    let mut ros = RosNode::start(Names::new("/", "sextant_play", vec![])?, NodeOptions::new())?;
    // Give subscribers a moment to match before the first message.
    std::thread::sleep(std::time::Duration::from_millis(500));
    let s = play_bag(&mut ros, &a.bag, &opts)?;
    eprintln!("published {} messages in {} pass(es); {} skipped", s.published, s.passes, s.skipped);
    if !s.unacknowledged.is_empty() {
        eprintln!("not acknowledged by every subscriber: {}", s.unacknowledged.join(", "));
    }
    Ok(())
}
