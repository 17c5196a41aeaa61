//! `shoal-tender`: run one tender agent (see `shoal-tender --help`).

use clap::Parser;
use shoal_agent::cli::{run, SingleArgs};

/// Join a running shoal world as one agent running the tender behaviour.
fn main() {
    let args = SingleArgs::parse();
    let kind = args.kind.clone().unwrap_or_else(|| "tender".to_string());
    std::process::exit(run(&kind, "tender", &args.agent));
}
