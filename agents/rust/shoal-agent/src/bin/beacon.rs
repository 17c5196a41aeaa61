//! `shoal-beacon`: run one beacon agent (see `shoal-beacon --help`).

use clap::Parser;
use shoal_agent::cli::{run, SingleArgs};

/// Join a running shoal world as one agent running the beacon behaviour.
fn main() {
    let args = SingleArgs::parse();
    let kind = args.kind.clone().unwrap_or_else(|| "beacon".to_string());
    std::process::exit(run(&kind, "beacon", &args.agent));
}
