//! `sextant`: the command-line face of Sextant.
//!
//! `main` parses arguments and calls [`run`]; errors print with their whole context chain and
//! exit with status 1 (2 for usage errors, from clap).

mod args;
#[cfg(feature = "dds")]
mod bagcmd;
mod calibrate;
mod campaign;
mod detect;
mod eval;
mod heads;
mod montecarlo;
mod plot;
mod render;
mod solve;

use clap::Parser;

fn main() {
    quiet_on_closed_stdout();
    let cli = args::Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

/// A reader that goes away (`sextant eval BAG | head -1`) closes stdout, and `print!` then
/// panics ("failed printing to stdout: Broken pipe"): exit quietly with status 141, as a Unix
/// tool killed by SIGPIPE does, instead of a panic and a backtrace. Every other panic is
/// reported as before.
fn quiet_on_closed_stdout() {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message =
            payload.downcast_ref::<String>().map(String::as_str).or_else(|| payload.downcast_ref::<&str>().copied());
        if message.is_some_and(|m| m.starts_with("failed printing to stdout") && m.contains("Broken pipe")) {
            std::process::exit(141);
        }
        default_hook(info);
    }));
}

fn run(cli: args::Cli) -> anyhow::Result<()> {
    match cli.command {
        args::Command::Montecarlo(a) => montecarlo::run(&a),
        args::Command::Render(a) => render::run(&a),
        args::Command::Solve(a) => solve::run(&a),
        args::Command::Detect(a) => detect::run(&a),
        args::Command::Calibrate(a) => calibrate::run(&a),
        args::Command::Eval(a) => eval::run(&a),
        args::Command::Campaign(a) => campaign::run(&a),
        args::Command::Heads(a) => heads::run(&a),
        #[cfg(feature = "dds")]
        args::Command::Record(a) => bagcmd::record(&a),
        #[cfg(feature = "dds")]
        args::Command::Play(a) => bagcmd::play(&a),
        #[cfg(not(feature = "dds"))]
        args::Command::Record(_) | args::Command::Play(_) => Err(missing_feature("record and play", "dds")),
    }
}

/// Refuse a `--rerun FILE` output up front when this build has no Rerun.
pub(crate) fn no_rerun_in_this_build(rerun: Option<&std::path::Path>) -> anyhow::Result<()> {
    match rerun {
        Some(path) if !cfg!(feature = "rerun") => Err(missing_feature(&format!("--rerun {}", path.display()), "rerun")),
        _ => Ok(()),
    }
}

/// The error of a command or output this build leaves out (the default build has no DDS and no
/// Rerun, so `sextant montecarlo` builds in a couple of minutes).
pub(crate) fn missing_feature(what: &str, feature: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{what} need(s) the `{feature}` feature, which this build of `sextant` leaves out: \
         cargo build --release -p sextant-cli --features {feature} (or --features full for everything)"
    )
}
