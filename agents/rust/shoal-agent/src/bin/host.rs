//! `shoal-host`: many agents of one kind in one process (see `shoal-host --help`).

use clap::Parser;
use shoal_agent::cli::{run, HostArgs};

fn main() {
    let args = HostArgs::parse();
    let behaviour = args.behaviour.clone().unwrap_or_else(|| args.kind.clone());
    std::process::exit(run(&args.kind, &behaviour, &args.agent));
}
