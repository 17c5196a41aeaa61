//! The command line of every Rust agent binary: the same flags as `shoal agent` (Python) and
//! Zenoh's examples, parsed with clap.
//!
//! `shoal-host KIND --id N --count K` hosts K agents (ids N..N+K-1) in one process;
//! `shoal-explorer`, `shoal-supporter`, `shoal-beacon` and `shoal-tender` run one agent of their
//! behaviour (the kind defaults to the behaviour's name). What the launcher appends to a
//! scenario group's `command` (`--id N --connect ENDPOINT --sim NAME`) works with each.

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use rmpv::Value;
use zenoh::Wait;

use crate::agents;
use crate::behaviour::Behaviour;
use crate::net::NetworkOptions;
use crate::protocol::Map;
use crate::runner::{stop_on_signals, AgentSpec, Host, HostOptions};

/// The default scenario's `[simulation] name` (what `shoal world` uses with no scenario).
pub const DEFAULT_SIM: &str = "explorer_supporters";

#[derive(Parser, Debug, Clone)]
pub struct AgentArgs {
    /// The slot to take (default: the first free slot of the kind)
    #[arg(long, value_name = "N")]
    pub id: Option<i64>,
    /// Host K agents in this process, ids N..N+K-1
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub count: i64,
    /// Behaviour parameters as a JSON object, merged over the scenario's
    #[arg(long, value_name = "JSON")]
    pub params: Option<String>,
    /// Give up when no world answers within S seconds
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub join_timeout: f64,
    /// Simulated seconds between eval/<id> reports (0: none)
    #[arg(long, value_name = "S", default_value_t = 0.1)]
    pub eval_interval: f64,
    /// No start line on stdout
    #[arg(long)]
    pub quiet: bool,
    /// Subscribe to each hosted agent's own sense/<id>, error/<id>, rx/<id> (per-agent), or
    /// to sense/*, error/*, rx/* once for the whole host (shared: it then receives every
    /// agent's senses, other hosts' too; refused under --secure); auto: per-agent up to 1000
    /// agents in the host
    #[arg(long, value_name = "HOW", default_value = "auto",
          value_parser = ["auto", "per-agent", "shared"])]
    pub subscriptions: String,
    /// How the hosted agents' senses come: bundled (one senses/<bundle> message a tick for the
    /// whole host, protocol/SPEC.md §4.16; a world that declines, a secured one, sends them one
    /// by one instead), per-agent (one sense/<id> message each); auto: bundled when hosting
    /// more than one agent
    #[arg(long, value_name = "HOW", default_value = "auto",
          value_parser = ["auto", "bundled", "per-agent"])]
    pub senses: String,
    /// Threads that run the hosted agents' behaviours: 2 splits a lockstep tick's bundled
    /// senses (at least 64) between two threads, which use the core the world leaves idle
    /// while it waits for the acts; 1 runs every agent on the host's thread
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
    /// Zenoh's I/O threads: zenoh (its own pools: 2 receiving, 1 sending, 3 more) or one (a
    /// single thread for all of them: less CPU per message, more latency; what `shoal run`
    /// gives a realtime run's hosts). An explicit ZENOH_RUNTIME in the environment wins
    #[arg(long, value_name = "HOW", default_value = "zenoh", value_parser = ["zenoh", "one"])]
    pub io_threads: String,
    /// Zenoh session mode: peer, client or router (default peer)
    #[arg(long = "mode", visible_alias = "zenoh-mode", value_name = "MODE",
          value_parser = ["peer", "client", "router"], help_heading = "Networking (Zenoh)")]
    pub zenoh_mode: Option<String>,
    /// Endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable; default: the local world)
    #[arg(long, value_name = "ENDPOINT", help_heading = "Networking (Zenoh)")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7448 (repeatable)
    #[arg(long, value_name = "ENDPOINT", help_heading = "Networking (Zenoh)")]
    pub listen: Vec<String>,
    /// Zenoh JSON5 configuration file (loaded first; the flags patch it)
    #[arg(long, value_name = "FILE", help_heading = "Networking (Zenoh)")]
    pub config: Option<PathBuf>,
    /// Turn LAN multicast scouting on (several machines, no endpoints needed)
    #[arg(long, help_heading = "Networking (Zenoh)")]
    pub discover: bool,
    /// Simulation name: keys live under shoal/NAME/ (default $SHOAL_SIM or explorer_supporters)
    #[arg(long, value_name = "NAME", help_heading = "Networking (Zenoh)")]
    pub sim: Option<String>,
}

/// `shoal-host`: many agents of one kind in one process.
#[derive(Parser, Debug)]
#[command(name = "shoal-host", version,
          about = "Join a running shoal world as K agents of KIND in one process (one Zenoh \
                   session, each agent its own join, act publisher and token)")]
pub struct HostArgs {
    /// The agent kind, a [kinds.<name>] of the world's scenario
    pub kind: String,
    /// The behaviour: explorer, supporter, beacon, tender (default: the kind's packaged one;
    /// node kinds run the beacon, auv kinds the tender)
    #[arg(long, value_name = "NAME")]
    pub behaviour: Option<String>,
    #[command(flatten)]
    pub agent: AgentArgs,
}

/// A one-behaviour binary (`shoal-supporter`, ...).
#[derive(Parser, Debug)]
pub struct SingleArgs {
    /// The agent kind (default: the behaviour's name)
    #[arg(long, value_name = "KIND")]
    pub kind: Option<String>,
    #[command(flatten)]
    pub agent: AgentArgs,
}

/// `--params` as a map (a JSON object; arrays and numbers kept as msgpack values).
pub fn parse_params(text: Option<&str>) -> Result<Map<Value>, String> {
    let Some(text) = text.filter(|t| !t.is_empty()) else {
        return Ok(Map::new());
    };
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("--params: not JSON: {e}"))?;
    let serde_json::Value::Object(object) = value else {
        return Err(format!("--params: expected a JSON object, got {text}"));
    };
    Ok(object.into_iter().map(|(k, v)| (k, json_value(v))).collect())
}

fn json_value(v: serde_json::Value) -> Value {
    match v {
        serde_json::Value::Null => Value::Nil,
        serde_json::Value::Bool(b) => Value::from(b),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => Value::from(i),
            None => Value::from(n.as_f64().unwrap_or(f64::NAN)),
        },
        serde_json::Value::String(s) => Value::from(s),
        serde_json::Value::Array(a) => Value::Array(a.into_iter().map(json_value).collect()),
        serde_json::Value::Object(o) => {
            Value::Map(o.into_iter().map(|(k, v)| (Value::from(k), json_value(v))).collect())
        }
    }
}

impl AgentArgs {
    pub fn network(&self) -> NetworkOptions {
        let sim = self.sim.clone()
            .or_else(|| std::env::var("SHOAL_SIM").ok().filter(|s| !s.is_empty()))
            .unwrap_or_else(|| DEFAULT_SIM.to_string());
        NetworkOptions {
            mode: self.zenoh_mode.clone(),
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            config: self.config.clone(),
            discover: self.discover,
            sim,
        }
    }
}

/// Join `count` agents of `kind` running the packaged behaviour `behaviour` and serve them
/// until stopped. The exit status: 0 after a clean stop, 1 after a failure, 2 for bad arguments.
pub fn run(kind: &str, behaviour: &str, args: &AgentArgs) -> i32 {
    run_with(kind, behaviour, args, || agents::by_name(behaviour))
}

/// As [`run`], with behaviours made by `make` (one per hosted agent): what a custom agent's
/// `main` calls (agents/rust/README.md).
pub fn run_with<F>(kind: &str, label: &str, args: &AgentArgs, make: F) -> i32
where
    F: Fn() -> Result<Box<dyn Behaviour>, String>,
{
    match try_run(kind, label, args, &make) {
        Ok(code) => code,
        Err((code, message)) => {
            eprintln!("shoal agent: {message}");
            code
        }
    }
}

type Make<'a> = &'a dyn Fn() -> Result<Box<dyn Behaviour>, String>;

fn try_run(kind: &str, behaviour: &str, args: &AgentArgs, make: Make) -> Result<i32, (i32, String)> {
    let usage = |e: String| (2, e);
    let params = parse_params(args.params.as_deref()).map_err(usage)?;
    if args.count < 1 {
        return Err(usage(format!("--count: expected at least 1, got {}", args.count)));
    }
    if !(args.join_timeout > 0.0) || !args.eval_interval.is_finite() || args.eval_interval < 0.0 {
        return Err(usage("--join-timeout must be positive and --eval-interval >= 0".into()));
    }
    if args.id.is_some_and(|id| id < 0) {
        return Err(usage(format!("--id: expected an agent id >= 0, got {}", args.id.unwrap())));
    }
    let mut specs = Vec::new();
    for k in 0..args.count {
        specs.push(AgentSpec {
            kind: kind.to_string(),
            id: args.id.map(|id| id + k),
            behaviour: make().map_err(usage)?,
            params: params.clone(),
        });
    }
    let network = args.network();
    let config = network.session_config().map_err(usage)?;
    if args.io_threads == "one" {
        crate::iothreads::one_runtime_thread();
    }
    stop_on_signals();
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| (2, format!("cannot open a Zenoh session: {e}")))?;
    let options = HostOptions {
        sim: network.sim.clone(),
        join_timeout: Duration::from_secs_f64(args.join_timeout),
        eval_interval: args.eval_interval,
        quiet: args.quiet,
        shared: match args.subscriptions.as_str() {
            "shared" => Some(true),
            "per-agent" => Some(false),
            _ => None,
        },
        threads: args.threads,
        bundle: match args.senses.as_str() {
            "bundled" => Some(true),
            "per-agent" => Some(false),
            _ => None,
        },
    };

    let mut host = Host::new(session, options).map_err(usage)?;
    let infos = match host.join(specs) {
        Ok(infos) => infos,
        Err(e) => {
            host.close();
            return Err((1, e));
        }
    };
    if infos.is_empty() {
        host.close();
        return Ok(0); // stopped while waiting for the world
    }
    if !args.quiet {
        println!("agents {} ({kind}, {behaviour}, Rust) joined {} ({}, dt {} s)",
                 host.id_text(), network.sim, infos[0].mode, infos[0].dt);
    }
    let outcome = host.run();
    host.close();
    outcome.map(|_| 0).map_err(|e| (1, e))
}
