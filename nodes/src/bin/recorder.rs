//! `recorder`: records Sextant's topics to a ROS 2 MCAP bag until SIGINT/SIGTERM
//! (`RecorderConfig`; `sextant record` is the same with CLI flags).

use anyhow::Result;
use ros2_client::NodeOptions;
use sextant_nodes::config;
use sextant_nodes::recorder::{record, RecorderConfig};
use sextant_nodes::runtime::{init_logging, names_from_args, parse_args, RosNode};
use std::process::ExitCode;

fn run() -> Result<()> {
    let args = parse_args("recorder", "records Sextant's topics to a ROS 2 MCAP bag")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "recorder")?;
    let cfg: RecorderConfig = config::load(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", toml::to_string_pretty(&cfg)?);
        return Ok(());
    }
    let mut ros = RosNode::start(names, NodeOptions::new())?;
    log::info!("recording to {}", cfg.output.display());
    let s = record(&mut ros, &cfg, || false)?;
    let total: u64 = s.per_topic.iter().map(|(_, n)| n).sum();
    log::info!(
        "wrote {total} messages on {} topics to {} ({} dropped{})",
        s.per_topic.len(),
        s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
        s.dropped,
        s.lost_text()
    );
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("recorder", run())
}
