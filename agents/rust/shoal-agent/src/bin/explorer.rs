//! `shoal-explorer`: run one explorer agent (see `shoal-explorer --help`).

use clap::Parser;
use shoal_agent::cli::{run, SingleArgs};

/// Join a running shoal world as one agent running the explorer behaviour.
fn main() {
    let args = SingleArgs::parse();
    let kind = args.kind.clone().unwrap_or_else(|| "explorer".to_string());
    std::process::exit(run(&kind, "explorer", &args.agent));
}
