//! Every message of protocol/SPEC.md §4 as a serde struct, fields in the canonical order.
//!
//! Encoded with `rmp_serde::to_vec_named` they give the bytes of `protocol/vectors/` exactly:
//! `f64` for every float, `serde_bytes` for every `bin`, absent options skipped. Sensor readings
//! are `Option<Option<T>>`: absent (the kind has no such sensor) against `nil` (dropout).

use rmpv::Value;
use serde::{Deserialize, Deserializer, Serialize};
use serde_bytes::ByteBuf;

pub use super::map::Map;

/// A value of a `params` or `eval` map: a boolean, an integer, a finite float or a string.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Scalar {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
}

impl Scalar {
    /// The number (an integer widened), if this is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Scalar::Int(i) => Some(*i as f64),
            Scalar::Float(x) => Some(*x),
            _ => None,
        }
    }
}

impl From<f64> for Scalar {
    fn from(x: f64) -> Self {
        Scalar::Float(x)
    }
}
impl From<i64> for Scalar {
    fn from(x: i64) -> Self {
        Scalar::Int(x)
    }
}
impl From<bool> for Scalar {
    fn from(x: bool) -> Self {
        Scalar::Bool(x)
    }
}
impl From<&str> for Scalar {
    fn from(x: &str) -> Self {
        Scalar::Str(x.to_string())
    }
}
impl From<String> for Scalar {
    fn from(x: String) -> Self {
        Scalar::Str(x)
    }
}

/// A present key, `nil` or not: `Some(None)` is a reading lost to dropout.
fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<Option<T>>, D::Error> {
    Option::<T>::deserialize(d).map(Some)
}

macro_rules! message {
    ($(#[$meta:meta])* $name:ident { $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        pub struct $name { $( $(#[$fmeta])* pub $field: $ty ),* }
    };
}

message!(
    /// §4.1 `join_request`, the query payload on `world/join`.
    JoinRequest {
        v: i64,
        kind: String,
        #[serde(default, skip_serializing_if = "Option::is_none")] id: Option<i64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] lang: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] bundle: Option<String>,
    }
);

message!(
    /// §4.2 `join_reply`, the world's answer to a join.
    JoinReply {
        v: i64,
        ok: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")] id: Option<i64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] kind: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] sim: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] pos: Option<[f64; 3]>,
        #[serde(default, skip_serializing_if = "Option::is_none")] heading: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] dt: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] tick: Option<i64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] mode: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] sensors: Option<Vec<String>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] params: Option<Map<Scalar>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] kind_params: Option<Map<Value>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] error: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] bundle: Option<String>,
    }
);

message!(
    /// The `sensors` map of a `sense` message (SPEC §4.3; meaning and units in docs/sensors.md).
    #[derive(Default)]
    Sensors {
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] chemical: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] slick: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] temperature: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] pressure: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] conductance: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] flow: Option<Option<[f64; 3]>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] dvl: Option<Option<[f64; 3]>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] battery: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] battery_j: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] accelerometer: Option<Option<[f64; 3]>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] compass: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] compass_pitch: Option<Option<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] collision: Option<Option<bool>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] collision_normal: Option<Option<[f64; 3]>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] sonar: Option<Vec<f64>>,
        #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")] dissolved: Option<Option<f64>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] signal_id: Option<Vec<i64>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] signal_dir: Option<Vec<[f64; 3]>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] signal_strength: Option<Vec<f64>>,
    }
);

message!(
    /// §4.3 `sense`, world to agent once per tick.
    Sense { v: i64, id: i64, tick: i64, time: f64, sensors: Sensors }
);

message!(
    /// §4.4 `act`, agent to world, at most one per tick.
    #[derive(Default)]
    Act {
        v: i64,
        id: i64,
        tick: i64,
        #[serde(default, skip_serializing_if = "Option::is_none")] thrust: Option<[f64; 3]>,
        #[serde(default, skip_serializing_if = "Option::is_none")] fins: Option<[f64; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")] emit: Option<bool>,
        #[serde(default, skip_serializing_if = "Option::is_none")] dock: Option<i64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] sonar_ping: Option<bool>,
        #[serde(default, skip_serializing_if = "Option::is_none")] sonar_steer: Option<[f64; 2]>,
        #[serde(default, skip_serializing_if = "Option::is_none")] skim: Option<bool>,
        #[serde(default, skip_serializing_if = "Option::is_none")] disperse: Option<bool>,
    }
);

message!(
    /// §4.5 `clock`, on `world/clock` once per tick.
    Clock { v: i64, tick: i64, time: f64, dt: f64, mode: String, running: bool }
);

message!(
    /// §4.6 `state`, on `world/state` once per tick (arrays as little-endian `bin`).
    State {
        v: i64,
        tick: i64,
        time: f64,
        n: i64,
        kinds: Vec<String>,
        kind: ByteBuf,
        pos: ByteBuf,
        vel: ByteBuf,
        heading: ByteBuf,
        battery: ByteBuf,
        alive: ByteBuf,
        emitting: ByteBuf,
        #[serde(default, skip_serializing_if = "Option::is_none")] droplets: Option<ByteBuf>,
        #[serde(default, skip_serializing_if = "Option::is_none")] slick: Option<ByteBuf>,
        #[serde(default, skip_serializing_if = "Option::is_none")] slick_radius: Option<ByteBuf>,
        #[serde(default, skip_serializing_if = "Option::is_none")] oil_surfaced: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] oil_recovered: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] oil_dispersed: Option<f64>,
    }
);

message!(
    /// §4.7 `events`, on `world/events`: free-form maps, each with a `type`.
    Events { v: i64, tick: i64, time: f64, events: Vec<Map<Value>> }
);

message!(
    /// §4.8 `terrain`, the reply of `world/terrain`.
    Terrain { v: i64, nx: i64, ny: i64, origin: [f64; 2], spacing: [f64; 2], heights: ByteBuf }
);

message!(
    /// §4.9 `ctl_request` on `world/ctl`.
    CtlRequest {
        v: i64,
        cmd: String,
        #[serde(default, skip_serializing_if = "Option::is_none")] n: Option<i64>,
        #[serde(default, skip_serializing_if = "Option::is_none")] param: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")] value: Option<Scalar>,
    }
);

message!(
    /// §4.9 `ctl_reply`.
    CtlReply {
        v: i64,
        ok: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")] status: Option<Map<Value>>,
        #[serde(default, skip_serializing_if = "Option::is_none")] error: Option<String>,
    }
);

message!(
    /// §4.10 `error`, world or router to agent: why a message of the agent was rejected.
    ErrorMsg { v: i64, id: i64, tick: i64, key: String, reason: String }
);

message!(
    /// §4.11 `tx`, agent to router.
    TxMsg {
        v: i64,
        id: i64,
        frame: i64,
        medium: String,
        dst: i64,
        data: ByteBuf,
        #[serde(default, skip_serializing_if = "Option::is_none")] tick: Option<i64>,
    }
);

message!(
    /// §4.12 `rx`, router to agent: a delivered frame with what the modem measured.
    RxMsg {
        v: i64,
        id: i64,
        src: i64,
        frame: i64,
        medium: String,
        data: ByteBuf,
        time_sent: f64,
        time: f64,
        snr_db: f64,
        level_db: f64,
        corrupted: bool,
    }
);

message!(
    /// §4.13 `eval`, agent to analyzer.
    Eval { v: i64, id: i64, tick: i64, params: Map<Scalar> }
);

message!(
    /// §4.14 `metrics`, analyzer to everyone.
    Metrics { v: i64, tick: i64, time: f64, values: Map<Option<f64>> }
);

message!(
    /// §4.15 `links`, router to analyzer.
    Links { v: i64, tick: i64, time: f64, src: ByteBuf, dst: ByteBuf, snr_db: ByteBuf, delivered: ByteBuf }
);

message!(
    /// §4.16 `senses`, world to one host: its agents' senses of a tick back to back in `data`,
    /// sense k ending at `ends[k]` (int32) and being agent `ids[k]`'s (int32).
    Senses { v: i64, tick: i64, ids: ByteBuf, ends: ByteBuf, data: ByteBuf }
);

