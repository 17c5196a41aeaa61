//! `shoal-supporter`: run one supporter agent (see `shoal-supporter --help`).

use clap::Parser;
use shoal_agent::cli::{run, SingleArgs};

/// Join a running shoal world as one agent running the supporter behaviour.
fn main() {
    let args = SingleArgs::parse();
    let kind = args.kind.clone().unwrap_or_else(|| "supporter".to_string());
    std::process::exit(run(&kind, "supporter", &args.agent));
}
