//! What a Rust behaviour sees and returns: [`Behaviour`], [`Reading`], [`Action`], messages.
//!
//! The runner calls `setup(info)` once after the agent has joined, then `act(reading)` once per
//! sense (one per tick) and sends the returned [`Action`] on `act/<id>` with the sense's tick.
//! Optional hooks, as in the Python SDK (`shoal.agents.behaviour`):
//!
//! - `evaluate()` — the agent's internal parameters for evaluation mode, published on
//!   `eval/<id>` every `--eval-interval` simulated seconds;
//! - `messages()` — frames to send through the router (`tx/<id>`) after each act;
//! - `on_rx(rx)` — a frame the router delivered (`rx/<id>`), called before the next `act`;
//! - `on_error(error)` — the world or router rejected one of this agent's messages.
//!
//! Readings follow docs/sensors.md (body frame: x forward, y left, z up); actions follow
//! protocol/SPEC.md §4.4 (thrust and fins in [-1, 1], `emit` a switch that keeps its value,
//! `dock` an agent id or -1).

use rmpv::Value;

use crate::protocol::{Act, ErrorMsg, JoinReply, Map, RxMsg, Scalar, Sense, Sensors};

/// The world's join reply: who this agent is and how the world runs.
///
/// `params` merges the scenario group's `params` with `--params` (the latter win);
/// `kind_params` are the kind's physical parameters when the world sends them.
#[derive(Debug, Clone)]
pub struct AgentInfo {
    pub id: i64,
    pub kind: String,
    pub sim: String,
    pub pos: [f64; 3],
    pub heading: f64,
    pub dt: f64,
    pub tick: i64,
    pub mode: String,
    pub sensors: Vec<String>,
    pub params: Map<Value>,
    pub kind_params: Map<Value>,
}

impl AgentInfo {
    /// From a reply the codec has checked (`ok` true, so every "if ok" field is there).
    pub fn from_reply(reply: &JoinReply, extra: &Map<Value>) -> AgentInfo {
        let mut params: Map<Value> = Map::new();
        for (k, v) in reply.params.iter().flat_map(|p| p.iter()) {
            params.insert(k, scalar_value(v));
        }
        for (k, v) in extra.iter() {
            params.insert(k, v.clone());
        }
        AgentInfo {
            id: reply.id.unwrap_or(0),
            kind: reply.kind.clone().unwrap_or_default(),
            sim: reply.sim.clone().unwrap_or_default(),
            pos: reply.pos.unwrap_or_default(),
            heading: reply.heading.unwrap_or(0.0),
            dt: reply.dt.unwrap_or(0.0),
            tick: reply.tick.unwrap_or(0),
            mode: reply.mode.clone().unwrap_or_default(),
            sensors: reply.sensors.clone().unwrap_or_default(),
            params,
            kind_params: reply.kind_params.clone().unwrap_or_default(),
        }
    }
}

fn scalar_value(s: &Scalar) -> Value {
    match s {
        Scalar::Bool(b) => Value::from(*b),
        Scalar::Int(i) => Value::from(*i),
        Scalar::Float(x) => Value::from(*x),
        Scalar::Str(t) => Value::from(t.as_str()),
    }
}

/// One `sense/<id>` message: `tick`, simulated `time` and the sensor readings.
///
/// A sensor field is `None` when the kind does not carry it, `Some(None)` when the reading was
/// lost to dropout: `reading.sensors.pressure.flatten()` is the value or nothing. Sensor keys
/// this SDK does not know (a sensor newer than it, protocol/SPEC.md §4.3) are in `extra`,
/// checked as plain data, as the Python SDK passes them to its behaviour in `reading.sensors`.
#[derive(Debug, Clone, Default)]
pub struct Reading {
    pub id: i64,
    pub tick: i64,
    pub time: f64,
    pub sensors: Sensors,
    pub extra: Map<Value>,
}

impl Reading {
    /// The reading of a decoded sense and its unknown sensor keys ([`crate::protocol::decode_sense`]).
    pub fn from_sense(sense: Sense, extra: Map<Value>) -> Reading {
        Reading { id: sense.id, tick: sense.tick, time: sense.time, sensors: sense.sensors, extra }
    }

    /// The beam ranges (empty when the kind has no sonar).
    pub fn sonar(&self) -> &[f64] {
        self.sensors.sonar.as_deref().unwrap_or(&[])
    }

    /// The detected emitters: `(id, unit direction in the body frame, level dB)`.
    pub fn signals(&self) -> impl Iterator<Item = (i64, [f64; 3], f64)> + '_ {
        let ids = self.sensors.signal_id.as_deref().unwrap_or(&[]);
        let dirs = self.sensors.signal_dir.as_deref().unwrap_or(&[]);
        let levels = self.sensors.signal_strength.as_deref().unwrap_or(&[]);
        ids.iter().zip(dirs).zip(levels).map(|((i, d), l)| (*i, *d, *l))
    }
}

/// One tick's actuation. `thrust` (x, y, z) and `fins` (yaw, pitch) in [-1, 1].
///
/// `emit` None leaves the emitter as it is; `dock` None (or -1) docks with nobody.
/// `sonar_ping` Some(true) pings the sonar (the echo is in the next reading, at the kind's
/// `sonar_ping_energy` J); sending it at all puts the sonar under the behaviour's command, so
/// it reads only after pings (None, the default: the always-on sonar). `sonar_steer` (yaw,
/// pitch) in [-1, 1] turns the fan by that fraction of `sonar_steer_max` for the next reading
/// (SPEC §4.4, docs/sensors.md "The sonar as an actuator").
/// `skim` / `disperse` true run the kind's skimmer / dispersant this tick (sent only when
/// true: absent means off, SPEC §4.4).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Action {
    pub thrust: [f64; 3],
    pub fins: [f64; 2],
    pub emit: Option<bool>,
    pub dock: Option<i64>,
    pub sonar_ping: Option<bool>,
    pub sonar_steer: Option<[f64; 2]>,
    pub skim: bool,
    pub disperse: bool,
}

impl Action {
    pub fn thrust(thrust: [f64; 3]) -> Action {
        Action { thrust, ..Action::default() }
    }

    /// The `act` message (values clipped to [-1, 1], non-finite ones sent as 0), as the Python
    /// SDK writes it: thrust always, fins only when not centred.
    pub fn message(&self, id: i64, tick: i64) -> Act {
        let [fy, fp] = self.fins;
        Act {
            v: 1,
            id,
            tick,
            thrust: Some(self.thrust.map(unit)),
            fins: (fy != 0.0 || fp != 0.0).then(|| [unit(fy), unit(fp)]),
            emit: self.emit,
            dock: self.dock,
            sonar_ping: self.sonar_ping,
            sonar_steer: self.sonar_steer.map(|s| s.map(unit)),
            skim: self.skim.then_some(true),
            disperse: self.disperse.then_some(true),
        }
    }
}

/// `x` in [-1, 1]; a non-finite value becomes 0 (never sent as NaN).
fn unit(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-1.0, 1.0)
    }
}

/// A frame to send through the router: `medium` acoustic|optical, `dst` -1 for everyone.
#[derive(Debug, Clone, PartialEq)]
pub struct Tx {
    pub data: Vec<u8>,
    pub dst: i64,
    pub medium: String,
}

impl Tx {
    pub fn broadcast(data: impl Into<Vec<u8>>) -> Tx {
        Tx { data: data.into(), dst: -1, medium: "acoustic".into() }
    }
}

/// A frame the router delivered, with what the modem measured (SPEC §4.12).
pub type Rx = RxMsg;

/// The values of an `eval/<id>` report.
pub type EvalValues = Map<Scalar>;

/// An agent's decision-making. Only `act` is required.
pub trait Behaviour: Send {
    /// Called once after joining; `info.params` holds the scenario's parameters. An `Err`
    /// (e.g. a parameter of the wrong type) stops the agent with that message.
    fn setup(&mut self, _info: &AgentInfo) -> Result<(), String> {
        Ok(())
    }

    /// The action for this reading's tick.
    fn act(&mut self, reading: &Reading) -> Action;

    /// Internal parameters for evaluation mode (`eval/<id>`), or None for none.
    fn evaluate(&mut self) -> Option<EvalValues> {
        None
    }

    /// Frames to send after this tick's act.
    fn messages(&mut self) -> Vec<Tx> {
        Vec::new()
    }

    /// A delivered frame (runs before the next `act`).
    fn on_rx(&mut self, _rx: &Rx) {}

    /// The world or the router rejected one of this agent's messages (SPEC §4.10).
    ///
    /// The runner has already printed the first few reasons (and counts them all), so the
    /// default does nothing: printing here too showed every error twice.
    fn on_error(&mut self, _error: &ErrorMsg) {}
}

/// Typed access to behaviour parameters, with errors naming the parameter (`params.range`).
pub trait Params {
    fn f64_or(&self, name: &str, default: f64) -> Result<f64, String>;
    fn i64_or(&self, name: &str, default: i64) -> Result<i64, String>;
    fn bool_or(&self, name: &str, default: bool) -> Result<bool, String>;
    fn str_or(&self, name: &str, default: &str) -> Result<String, String>;
}

impl Params for Map<Value> {
    fn f64_or(&self, name: &str, default: f64) -> Result<f64, String> {
        match self.get(name) {
            None => Ok(default),
            Some(Value::F64(x)) => Ok(*x),
            Some(Value::Integer(i)) => i.as_f64().ok_or_else(|| format!("params.{name}: {i}")),
            Some(other) => Err(format!("params.{name}: expected a float, got {other}")),
        }
    }

    fn i64_or(&self, name: &str, default: i64) -> Result<i64, String> {
        match self.get(name) {
            None => Ok(default),
            Some(Value::Integer(i)) => i.as_i64().ok_or_else(|| format!("params.{name}: {i}")),
            Some(Value::F64(x)) if x.is_finite() => Ok(x.trunc() as i64),
            Some(other) => Err(format!("params.{name}: expected an int, got {other}")),
        }
    }

    fn bool_or(&self, name: &str, default: bool) -> Result<bool, String> {
        match self.get(name) {
            None => Ok(default),
            Some(Value::Boolean(b)) => Ok(*b),
            Some(other) => Err(format!("params.{name}: expected true or false, got {other}")),
        }
    }

    fn str_or(&self, name: &str, default: &str) -> Result<String, String> {
        match self.get(name) {
            None => Ok(default.to_string()),
            Some(Value::String(s)) if s.is_str() => Ok(s.as_str().unwrap().to_string()),
            Some(other) => Ok(other.to_string()),
        }
    }
}
