//! Zenoh session configuration from the shared network flags, as `shoal/net.py` builds it.
//!
//! The same flags as every shoal command and Zenoh's examples: `--mode peer|client|router`,
//! `--connect`/`--listen ENDPOINT` (repeatable), `--config FILE` (JSON5, loaded first; the flags
//! patch it), `--discover` (LAN multicast scouting on; off by default), `--sim NAME`.
//!
//! With no `--connect` an agent connects to its simulation's world on this machine: the
//! endpoint a running `shoal run` recorded in its run-state file
//! (`$XDG_RUNTIME_DIR/shoal-<sim>/run.json`, else `/tmp/shoal-<uid>-<sim>/run.json`), else
//! `tcp/127.0.0.1:7447`; it listens on an ephemeral loopback port so gossip can link the peers
//! (of every interface when a `--connect` endpoint is on another host, or with `--discover`).
//! Liveness: a 1000 ms lease with 4 keep-alives (a hung peer is seen gone after ~0.8 s);
//! connect retries from 100 ms. A `--config` file keeps what it sets; shoal's defaults apply only
//! where it left Zenoh's own default.

use std::path::PathBuf;

use zenoh::Config;

pub const DEFAULT_PORT: u16 = 7447;
pub const LOOPBACK: &str = "127.0.0.1";
pub const LEASE_MS: u64 = 1000;
pub const KEEP_ALIVE: u64 = 4;
pub const RETRY: &str = r#"{"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}"#;
pub const MODES: &[&str] = &["peer", "client", "router"];

/// The networking flags of one process.
#[derive(Debug, Clone, Default)]
pub struct NetworkOptions {
    pub mode: Option<String>,
    pub connect: Vec<String>,
    pub listen: Vec<String>,
    pub config: Option<PathBuf>,
    pub discover: bool,
    pub sim: String,
}

/// `sim` if usable as one key chunk (letters, digits, `_ . -`, 1–64 characters).
pub fn check_sim_name(sim: &str) -> Result<(), String> {
    let ok = !sim.is_empty()
        && sim.len() <= 64
        && sim.chars().all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c));
    if ok {
        Ok(())
    } else {
        Err(format!("--sim: expected a name of letters, digits, '_', '.' or '-', got {sim:?}"))
    }
}

/// The directory of `sim`'s run-state file (see `shoal/runstate.py`).
fn run_state_path(sim: &str) -> PathBuf {
    let base = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from).filter(|p| p.is_dir());
    let dir = match base {
        Some(base) => base.join(format!("shoal-{sim}")),
        None => std::env::temp_dir().join(format!("shoal-{}-{sim}", uid())),
    };
    dir.join("run.json")
}

fn uid() -> u32 {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(0)
}

/// The loopback endpoint of `sim`'s world on this machine (run-state, else the default port).
pub fn hub_endpoint(sim: &str) -> String {
    let recorded = std::fs::read_to_string(run_state_path(sim))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|v| v.get("endpoint").and_then(|e| e.as_str()).map(String::from));
    recorded.unwrap_or_else(|| format!("tcp/{LOOPBACK}:{DEFAULT_PORT}"))
}

fn set(config: &mut Config, key: &str, json: &str) -> Result<(), String> {
    config.insert_json5(key, json).map_err(|e| format!("zenoh config {key} = {json}: {e}"))
}

/// Whether any endpoint names a host other than this one's loopback (`shoal.bus.net`'s
/// `reaches_other_hosts`): an agent that connects across hosts then listens on every interface,
/// so that a router on another host can open its link to it.
pub fn reaches_other_hosts(endpoints: &[String]) -> bool {
    endpoints.iter().any(|endpoint| {
        let address = endpoint.split_once('/').map_or("", |(_, rest)| rest);
        let address = address.split('#').next().unwrap_or("");
        let host = address.rsplit_once(':').map_or(address, |(host, _)| host);
        let host = host.trim_start_matches('[').trim_end_matches(']');
        !(host == "localhost" || host == "::1" || host.starts_with("127."))
    })
}

impl NetworkOptions {
    pub fn check(&self) -> Result<(), String> {
        if let Some(mode) = &self.mode {
            if !MODES.contains(&mode.as_str()) {
                return Err(format!("--mode: expected one of {}, got {mode:?}", MODES.join(", ")));
            }
        }
        check_sim_name(&self.sim)?;
        for (flag, endpoints) in [("--connect", &self.connect), ("--listen", &self.listen)] {
            if let Some(bad) = endpoints.iter().find(|e| !e.contains('/')) {
                return Err(format!("{flag}: expected an endpoint like tcp/127.0.0.1:7447, got {bad:?}"));
            }
        }
        Ok(())
    }

    /// The session configuration of an agent process (a member: it connects to the world).
    pub fn session_config(&self) -> Result<Config, String> {
        self.check()?;
        let (mut config, from_file) = match &self.config {
            Some(path) => (
                Config::from_file(path).map_err(|e| format!("--config {}: {e}", path.display()))?,
                true,
            ),
            None => (Config::default(), false),
        };
        let pristine = Config::default();
        let untouched = |config: &Config, key: &str| {
            !from_file || config.get_json(key).ok() == pristine.get_json(key).ok()
        };
        if let Some(mode) = &self.mode {
            set(&mut config, "mode", &format!("{mode:?}"))?;
        }
        let mode = config.get_json("mode").unwrap_or_default();
        if self.discover {
            set(&mut config, "scouting/multicast/enabled", "true")?;
        } else if untouched(&config, "scouting/multicast/enabled") {
            set(&mut config, "scouting/multicast/enabled", "false")?;
        }
        for (key, value) in [("transport/link/tx/lease", LEASE_MS.to_string()),
                             ("transport/link/tx/keep_alive", KEEP_ALIVE.to_string()),
                             ("connect/retry", RETRY.to_string())] {
            if untouched(&config, key) {
                set(&mut config, key, &value)?;
            }
        }
        // reachable from the other hosts' peers (gossip links them; peers do not forward)
        let reached = self.discover || reaches_other_hosts(&self.connect);
        let any_host = if reached { "0.0.0.0" } else { LOOPBACK };
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", &serde_json::to_string(&self.listen).unwrap())?;
        } else if mode.contains("client") {
            if untouched(&config, "listen/endpoints") {
                set(&mut config, "listen/endpoints", "[]")?;
            }
        } else if untouched(&config, "listen/endpoints") {
            set(&mut config, "listen/endpoints", &format!("[\"tcp/{any_host}:0\"]"))?;
        }
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", &serde_json::to_string(&self.connect).unwrap())?;
        } else if !self.discover && untouched(&config, "connect/endpoints") {
            set(&mut config, "connect/endpoints", &format!("[{:?}]", hub_endpoint(&self.sim)))?;
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::reaches_other_hosts;

    #[test]
    fn loopback_in_any_spelling_is_this_host_and_anything_else_another() {
        let one = |e: &str| reaches_other_hosts(&[e.to_string()]);
        for remote in ["tcp/10.0.0.5:7447", "tcp/world.lab:7447", "tcp/[fd00::5]:7447"] {
            assert!(one(remote), "{remote}");
        }
        for local in ["tcp/127.0.0.1:7447", "tcp/localhost:7447", "tcp/[::1]:7447"] {
            assert!(!one(local), "{local}");
        }
        assert!(!reaches_other_hosts(&[]));
    }
}
