//! `sextant`: the command-line face of Sextant.
//!
//! `main` parses arguments and calls [`run`]; errors print with their whole context chain and
//! exit with status 1 (2 for usage errors, from clap).

mod args;
mod bagcmd;
mod eval;
mod montecarlo;
mod plot;
mod render;
mod solve;

use clap::Parser;

fn main() {
    let cli = args::Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(1);
    }
}

fn run(cli: args::Cli) -> anyhow::Result<()> {
    match cli.command {
        args::Command::Montecarlo(a) => montecarlo::run(&a),
        args::Command::Render(a) => render::run(&a),
        args::Command::Solve(a) => solve::run(&a),
        args::Command::Eval(a) => eval::run(&a),
        args::Command::Record(a) => bagcmd::record(&a),
        args::Command::Play(a) => bagcmd::play(&a),
    }
}
