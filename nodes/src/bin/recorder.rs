//! `recorder`: records Sextant's topics to a ROS 2 MCAP bag until SIGINT/SIGTERM
//! (`RecorderConfig`; `sextant record` is the same with CLI flags).

use anyhow::Result;
use sextant_nodes::recorder::{record, RecorderConfig};
use sextant_nodes::runtime::{init_logging, names_from_args, parse_args, RosNode};
use sextant_nodes::{config, params};
use std::process::ExitCode;

fn run() -> Result<()> {
    let args = parse_args("recorder", "records Sextant's topics to a ROS 2 MCAP bag")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "recorder")?;
    let loaded: config::Loaded<RecorderConfig> = config::load_node(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", loaded.to_toml()?);
        return Ok(());
    }
    let cfg = loaded.node.clone();
    let options = params::options(&params::for_node(&loaded, &[])?);
    let mut ros = RosNode::start_with(names, options, &loaded.dds)?;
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
