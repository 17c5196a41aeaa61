//! A custom behaviour in Rust: cruise forward at 20 m depth.
//! Build: cargo build --release --manifest-path agents/rust/Cargo.toml --example diver
use clap::Parser;
use shoal_agent::cli::{run_with, SingleArgs};
use shoal_agent::frames::depth_from_pressure;
use shoal_agent::{Action, Behaviour, Reading};

/// Cruise forward at 20 m depth (needs a kind that carries the pressure sensor).
struct Diver;

impl Behaviour for Diver {
    fn act(&mut self, reading: &Reading) -> Action {
        // None: the kind has no pressure sensor or the reading dropped out
        let Some(pressure) = reading.sensors.pressure.flatten() else {
            return Action::thrust([0.3, 0.0, 0.0]);
        };
        let down = depth_from_pressure(pressure) < 20.0; // body frame: x forward, y left, z up
        Action::thrust([0.3, 0.0, if down { -1.0 } else { 1.0 }])
    }
}

fn main() {
    let args = SingleArgs::parse(); // --id, --sim, --connect, ... as every shoal agent
    let kind = args.kind.clone().unwrap_or_else(|| "supporter".into());
    std::process::exit(run_with(&kind, "diver", &args.agent, || Ok(Box::new(Diver))));
}
