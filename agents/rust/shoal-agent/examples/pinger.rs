//! A custom behaviour in Rust that uses the sonar as an actuator: cruise forward and ping
//! every third tick, the fan swept left and right by its full yaw (SPEC §4.4).
//! Build: cargo build --release --manifest-path agents/rust/Cargo.toml --example pinger
use clap::Parser;
use shoal_agent::cli::{run_with, SingleArgs};
use shoal_agent::{Action, Behaviour, Reading};

/// Ping every `EVERY` ticks; between pings the sonar says "no reading" (`max_range` per beam).
struct Pinger {
    /// The latest echo straight ahead, m (the sense after each ping carries it).
    ahead: Option<f64>,
}

const EVERY: i64 = 3;

impl Behaviour for Pinger {
    fn act(&mut self, reading: &Reading) -> Action {
        if reading.tick % EVERY == 1 {
            self.ahead = reading.sonar().first().copied(); // the echo of the last act's ping
        }
        let ping = reading.tick % EVERY == 0;
        let sweep = if reading.tick % (2 * EVERY) == 0 { 1.0 } else { -1.0 };
        let slow = self.ahead.is_some_and(|range| range < 5.0);
        Action {
            thrust: [if slow { 0.0 } else { 0.3 }, 0.0, 0.0],
            sonar_ping: Some(ping),
            sonar_steer: Some([sweep, 0.0]),
            ..Action::default()
        }
    }
}

fn main() {
    let args = SingleArgs::parse(); // --id, --sim, --connect, ... as every shoal agent
    let kind = args.kind.clone().unwrap_or_else(|| "supporter".into());
    let make = || Ok(Box::new(Pinger { ahead: None }) as Box<dyn Behaviour>);
    std::process::exit(run_with(&kind, "pinger", &args.agent, make));
}
