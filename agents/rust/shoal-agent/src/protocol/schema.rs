//! The message schemas of protocol/SPEC.md §4 (the same tables as `shoal/protocol/schema.py`):
//! field order is the canonical key order on the wire, and `validate` returns a message's known
//! fields in that order, checked, with unknown keys dropped.

use std::sync::OnceLock;

use rmpv::Value;

use super::checks::Check::{self, *};
use super::error::{ProtocolError, Result};
use super::wire::{entries, get};

pub const VERSION: i64 = 1;
pub const MAX_ID: i64 = (1 << 31) - 1;
pub const MAX_TICK: i64 = i64::MAX;
pub const MAX_BEAMS: usize = 1024;
pub const MAX_EMITTERS: usize = 4096;
pub const MAX_TX_DATA: usize = 4096;
pub const MODES: &[&str] = &["lockstep", "realtime"];
pub const MEDIA: &[&str] = &["acoustic", "optical"];
pub const CTL_COMMANDS: &[&str] = &["status", "pause", "resume", "step", "stop", "set"];
const KIB: usize = 1024;
const MIB: usize = 1024 * KIB;

/// One map entry: its key, its rule, whether it must be present.
#[derive(Debug, Clone)]
pub struct Field {
    pub name: &'static str,
    pub check: Check,
    pub required: bool,
}

type Post = fn(&[(Value, Value)], &str) -> Result<()>;

/// A message kind: its size limit and fields in canonical order.
#[derive(Debug)]
pub struct MessageSpec {
    pub kind: &'static str,
    pub max_size: usize,
    pub fields: Vec<Field>,
    post: Option<Post>,
    sensors: bool,
}

fn req(name: &'static str, check: Check) -> Field {
    Field { name, check, required: true }
}

fn opt(name: &'static str, check: Check) -> Field {
    Field { name, check, required: false }
}

fn id() -> Check {
    Int(0, MAX_ID)
}

fn tick() -> Check {
    Int(0, MAX_TICK)
}

fn params() -> Check {
    MapOf(Box::new(Scalar(256)), 64, 64)
}

fn spec(kind: &'static str, max_size: usize, fields: Vec<Field>, post: Option<Post>) -> MessageSpec {
    let mut all = vec![req("v", Int(0, 1 << 31))];
    all.extend(fields);
    MessageSpec { kind, max_size, fields: all, post, sensors: kind == "sense" }
}

fn build() -> Vec<MessageSpec> {
    let kind_name = || Str(64, &[]);
    let bin = |n: usize| Bin(n);
    vec![
        spec("join_request", KIB, vec![
            req("kind", kind_name()), opt("id", id()), opt("lang", Str(32, &[])),
            opt("bundle", Str(64, &[])),
        ], None),
        spec("join_reply", 64 * KIB, vec![
            req("ok", Bool), opt("id", id()), opt("kind", kind_name()), opt("sim", Str(128, &[])),
            opt("pos", Vector(3, false)), opt("heading", Num), opt("dt", Num), opt("tick", tick()),
            opt("mode", Str(16, MODES)), opt("sensors", ArrayOf(Box::new(Str(64, &[])), 64)),
            opt("params", params()), opt("kind_params", MapOf(Box::new(Any(64)), 64, 64)),
            opt("error", Str(1024, &[])), opt("bundle", Str(64, &[])),
        ], Some(post_join_reply)),
        spec("sense", 256 * KIB, vec![
            req("id", id()), req("tick", tick()), req("time", Num), req("sensors", Any(0)),
        ], None),
        spec("act", KIB, vec![
            req("id", id()), req("tick", tick()), opt("thrust", Vector(3, false)),
            opt("fins", Vector(2, false)), opt("emit", Bool), opt("dock", Int(-1, MAX_ID)),
            opt("sonar_ping", Bool), opt("sonar_steer", Vector(2, false)),
            opt("skim", Bool), opt("disperse", Bool),
        ], None),
        spec("clock", KIB, vec![
            req("tick", tick()), req("time", Num), req("dt", Num), req("mode", Str(16, MODES)),
            req("running", Bool),
        ], None),
        spec("state", 256 * MIB, vec![
            req("tick", tick()), req("time", Num), req("n", Int(0, MAX_ID)),
            req("kinds", ArrayOf(Box::new(kind_name()), 1024)), req("kind", bin(256 * MIB)),
            req("pos", bin(256 * MIB)), req("vel", bin(256 * MIB)), req("heading", bin(256 * MIB)),
            req("battery", bin(256 * MIB)), req("alive", bin(256 * MIB)),
            req("emitting", bin(256 * MIB)), opt("droplets", bin(256 * MIB)),
            opt("slick", bin(256 * MIB)), opt("slick_radius", bin(256 * MIB)),
            opt("oil_surfaced", Num), opt("oil_recovered", Num), opt("oil_dispersed", Num),
        ], Some(post_state)),
        spec("events", 4 * MIB, vec![
            req("tick", tick()), req("time", Num),
            req("events", ArrayOf(Box::new(MapOf(Box::new(Any(1024)), 64, 64)), 100_000)),
        ], Some(post_events)),
        spec("terrain", 512 * MIB, vec![
            req("nx", Int(2, 1 << 16)), req("ny", Int(2, 1 << 16)), req("origin", Vector(2, false)),
            req("spacing", Vector(2, false)), req("heights", bin(512 * MIB)),
        ], Some(post_terrain)),
        spec("ctl_request", KIB, vec![
            req("cmd", Str(16, CTL_COMMANDS)), opt("n", Int(1, 1 << 40)),
            opt("param", Str(128, &[])), opt("value", Scalar(256)),
        ], Some(post_ctl_request)),
        spec("ctl_reply", MIB, vec![
            req("ok", Bool), opt("status", MapOf(Box::new(Any(4096)), 256, 64)),
            opt("error", Str(1024, &[])),
        ], None),
        spec("error", 8 * KIB, vec![
            req("id", id()), req("tick", tick()), req("key", Str(512, &[])),
            req("reason", Str(1024, &[])),
        ], None),
        spec("tx", 8 * KIB, vec![
            req("id", id()), req("frame", Int(0, MAX_TICK)), req("medium", Str(16, MEDIA)),
            req("dst", Int(-1, MAX_ID)), req("data", bin(MAX_TX_DATA)), opt("tick", tick()),
        ], None),
        spec("rx", 8 * KIB, vec![
            req("id", id()), req("src", id()), req("frame", Int(0, MAX_TICK)),
            req("medium", Str(16, MEDIA)), req("data", bin(MAX_TX_DATA)), req("time_sent", Num),
            req("time", Num), req("snr_db", Num), req("level_db", Num), req("corrupted", Bool),
        ], None),
        spec("eval", 8 * KIB, vec![req("id", id()), req("tick", tick()), req("params", params())], None),
        spec("metrics", 256 * KIB, vec![
            req("tick", tick()), req("time", Num),
            req("values", MapOf(Box::new(OptNum), 4096, 128)),
        ], None),
        spec("links", 64 * MIB, vec![
            req("tick", tick()), req("time", Num), req("src", bin(64 * MIB)),
            req("dst", bin(64 * MIB)), req("snr_db", bin(64 * MIB)),
            req("delivered", bin(64 * MIB)),
        ], Some(post_links)),
        spec("senses", 16 * MIB, vec![
            req("tick", tick()), req("ids", bin(16 * MIB)), req("ends", bin(16 * MIB)),
            req("data", bin(16 * MIB)),
        ], Some(post_senses)),
    ]
}

/// Every message kind's schema.
pub fn specs() -> &'static [MessageSpec] {
    static SPECS: OnceLock<Vec<MessageSpec>> = OnceLock::new();
    SPECS.get_or_init(build)
}

/// The schema of `kind`.
pub fn spec_of(kind: &str) -> Result<&'static MessageSpec> {
    specs().iter().find(|s| s.kind == kind).ok_or_else(|| {
        let known: Vec<&str> = specs().iter().map(|s| s.kind).collect();
        ProtocolError(format!("unknown message kind {kind:?}; known: {}", known.join(", ")))
    })
}

/// The sensor keys of SPEC §4.3 in table order, with their rules.
pub fn sensor_fields() -> &'static [(&'static str, Check)] {
    static FIELDS: OnceLock<Vec<(&'static str, Check)>> = OnceLock::new();
    FIELDS.get_or_init(|| {
        vec![
            ("chemical", OptNum), ("slick", OptNum), ("temperature", OptNum),
            ("pressure", OptNum), ("conductance", OptNum), ("flow", Vector(3, true)),
            ("dvl", Vector(3, true)),
            ("battery", OptNum), ("battery_j", OptNum), ("accelerometer", Vector(3, true)),
            ("compass", OptNum), ("compass_pitch", OptNum), ("collision", OptBool),
            ("collision_normal", Vector(3, true)), ("sonar", Numbers(MAX_BEAMS)),
            ("dissolved", OptNum),
            ("signal_id", Integers(0, MAX_ID, MAX_EMITTERS)),
            ("signal_dir", ArrayOf(Box::new(Vector(3, false)), MAX_EMITTERS)),
            ("signal_strength", Numbers(MAX_EMITTERS)),
        ]
    })
}

fn check_version(kind: &str, v: Option<&Value>) -> Result<()> {
    match v {
        Some(Value::Integer(i)) if i.as_i64() == Some(VERSION) => Ok(()),
        None | Some(Value::Nil) => Err(ProtocolError(format!(
            "{kind}.v: required (protocol major version {VERSION})"
        ))),
        Some(other) => Err(ProtocolError(format!(
            "{kind}.v: unsupported protocol version {} (this side speaks {VERSION})",
            super::wire::show(other)
        ))),
    }
}

/// Check the `sensors` map: known keys checked, in table order, then unknown ones (new
/// sensors) checked as plain data (bounded nesting) and passed through, as the Python codec
/// does; `signal_dir` and `signal_strength` as long as `signal_id`.
pub fn check_sensors(value: &Value, path: &str) -> Result<Value> {
    let Value::Map(map) = value else {
        return Err(super::checks::fail(path, "a map of sensor readings", value));
    };
    let known = sensor_fields();
    let mut out: Vec<(usize, Value, Value)> = Vec::with_capacity(map.len());
    for (key, item) in map {
        let Some(name) = key.as_str() else {
            return Err(ProtocolError(format!("{path}: sensor names must be strings")));
        };
        let item_path = || format!("{path}.{name}");
        match known.iter().position(|(k, _)| *k == name) {
            Some(i) => {
                let rule = &known[i].1;
                // the reason's path is formatted only for a failure (see checks::each)
                let value = rule.check(item, path).or_else(|_| rule.check(item, &item_path()))?;
                out.push((i, key.clone(), value));
            }
            None => {
                // a sensor this side does not know: kept, checked as plain data (§4.3)
                out.push((known.len(), key.clone(), Any(MAX_BEAMS).check(item, &item_path())?));
            }
        }
    }
    out.sort_by_key(|(i, ..)| *i);
    let out: Vec<(Value, Value)> = out.into_iter().map(|(_, k, v)| (k, v)).collect();
    let count = |name: &str| {
        out.iter()
            .find(|(k, _)| k.as_str() == Some(name))
            .and_then(|(_, v)| v.as_array().map(Vec::len))
    };
    let n = count("signal_id").unwrap_or(0);
    for name in ["signal_dir", "signal_strength"] {
        if let Some(m) = count(name) {
            if m != n {
                return Err(ProtocolError(format!(
                    "{path}.{name}: {m} entries but signal_id has {n}"
                )));
            }
        }
    }
    Ok(Value::Map(out))
}

impl MessageSpec {
    /// Check a message map; its known fields, canonical, in spec order.
    pub fn validate(&self, msg: &Value) -> Result<Vec<(Value, Value)>> {
        let kind = self.kind;
        check_version(kind, get(msg, "v"))?;
        let mut out = Vec::with_capacity(self.fields.len());
        for field in &self.fields {
            let path = || format!("{kind}.{}", field.name);
            match get(msg, field.name) {
                None if field.required => return Err(ProtocolError(format!("{}: required", path()))),
                None => continue,
                Some(Value::Nil) if !field.required => continue, // nil means absent (None)
                Some(value) => {
                    let checked = if self.sensors && field.name == "sensors" {
                        check_sensors(value, &path())?
                    } else {
                        field.check.check(value, kind).or_else(|_| field.check.check(value, &path()))?
                    };
                    out.push((Value::from(field.name), checked));
                }
            }
        }
        if let Some(post) = self.post {
            post(&out, kind)?;
        }
        Ok(out)
    }
}

fn field<'a>(msg: &'a [(Value, Value)], name: &str) -> Option<&'a Value> {
    msg.iter().find(|(k, _)| k.as_str() == Some(name)).map(|(_, v)| v)
}

fn int(msg: &[(Value, Value)], name: &str) -> i64 {
    field(msg, name).and_then(Value::as_i64).unwrap_or(0)
}

fn post_join_reply(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    if field(msg, "ok").and_then(Value::as_bool) == Some(true) {
        for name in ["id", "kind", "sim", "pos", "heading", "dt", "tick", "mode", "sensors"] {
            if field(msg, name).is_none() {
                return Err(ProtocolError(format!("{kind}.{name}: required when ok is true")));
            }
        }
    } else if field(msg, "error").is_none() {
        return Err(ProtocolError(format!("{kind}.error: required when ok is false")));
    }
    Ok(())
}

fn need_bin(msg: &[(Value, Value)], kind: &str, name: &str, nbytes: i64, what: &str) -> Result<()> {
    if let Some(Value::Binary(b)) = field(msg, name) {
        if b.len() as i64 != nbytes {
            return Err(ProtocolError(format!(
                "{kind}.{name}: {} bytes, expected {nbytes} ({what})",
                b.len()
            )));
        }
    }
    Ok(())
}

fn multiple(msg: &[(Value, Value)], kind: &str, name: &str, unit: usize, what: &str) -> Result<()> {
    if let Some(Value::Binary(b)) = field(msg, name) {
        if b.len() % unit != 0 {
            return Err(ProtocolError(format!(
                "{kind}.{name}: {} bytes is not a multiple of {unit} ({what})",
                b.len()
            )));
        }
    }
    Ok(())
}

fn post_state(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    let n = int(msg, "n");
    need_bin(msg, kind, "kind", 2 * n, "int16 per agent")?;
    for name in ["pos", "vel"] {
        need_bin(msg, kind, name, 24 * n, "3 float64 per agent")?;
    }
    for name in ["heading", "battery"] {
        need_bin(msg, kind, name, 8 * n, "float64 per agent")?;
    }
    for name in ["alive", "emitting"] {
        need_bin(msg, kind, name, n, "uint8 per agent")?;
    }
    multiple(msg, kind, "droplets", 24, "x, y, z float64 per droplet")?;
    multiple(msg, kind, "slick", 24, "x, y, thickness float64 per slick node")?;
    if let Some(Value::Binary(r)) = field(msg, "slick_radius") {
        let nodes = match field(msg, "slick") {
            Some(Value::Binary(s)) => s.len() / 24,
            _ => 0,
        };
        if r.len() != 8 * nodes {
            return Err(ProtocolError(format!(
                "{kind}.slick_radius: {} bytes for {nodes} slick nodes (float64 per node)",
                r.len()
            )));
        }
    }
    Ok(())
}

fn post_terrain(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    need_bin(msg, kind, "heights", 8 * int(msg, "nx") * int(msg, "ny"), "ny*nx float64")?;
    let positive = field(msg, "spacing")
        .and_then(Value::as_array)
        .is_some_and(|s| s.iter().all(|x| x.as_f64().is_some_and(|x| x > 0.0)));
    if !positive {
        return Err(ProtocolError(format!("{kind}.spacing: spacings must be positive")));
    }
    Ok(())
}

fn post_links(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    let n = match field(msg, "delivered") {
        Some(Value::Binary(b)) => b.len() as i64,
        _ => 0,
    };
    need_bin(msg, kind, "src", 4 * n, "int32 per link, as many as delivered")?;
    need_bin(msg, kind, "dst", 4 * n, "int32 per link, as many as delivered")?;
    need_bin(msg, kind, "snr_db", 8 * n, "float64 per link, as many as delivered")
}

fn post_senses(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    let bin = |name| match field(msg, name) {
        Some(Value::Binary(b)) => b.as_slice(),
        _ => &[],
    };
    let (ids, ends, data) = (bin("ids"), bin("ends"), bin("data"));
    if ids.len() % 4 != 0 {
        return Err(ProtocolError(format!(
            "{kind}.ids: {} bytes is not a multiple of 4 (int32 per sense)",
            ids.len()
        )));
    }
    need_bin(msg, kind, "ends", ids.len() as i64, "int32 per sense, as many as ids")?;
    let ends: Vec<i64> = super::bundle::ints(ends).collect();
    let ordered = ends.first().is_none_or(|&e| e >= 0) && ends.windows(2).all(|w| w[0] <= w[1]);
    if !ends.is_empty() && (!ordered || *ends.last().unwrap() != data.len() as i64) {
        return Err(ProtocolError(format!(
            "{kind}.ends: expected non-decreasing offsets ending at the {} bytes of data",
            data.len()
        )));
    }
    if ends.is_empty() && !data.is_empty() {
        return Err(ProtocolError(format!("{kind}.data: {} bytes for no sense", data.len())));
    }
    Ok(())
}

fn post_ctl_request(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    if field(msg, "cmd").and_then(Value::as_str) == Some("set") {
        for name in ["param", "value"] {
            if field(msg, name).is_none() {
                return Err(ProtocolError(format!("{kind}.{name}: required for cmd 'set'")));
            }
        }
    }
    Ok(())
}

fn post_events(msg: &[(Value, Value)], kind: &str) -> Result<()> {
    let events = field(msg, "events").and_then(Value::as_array).map(Vec::as_slice).unwrap_or(&[]);
    for (i, event) in events.iter().enumerate() {
        if get(event, "type").and_then(Value::as_str).is_none() {
            return Err(ProtocolError(format!("{kind}.events[{i}].type: required string")));
        }
        if let Some(id) = get(event, "id") {
            if id.as_i64().is_none_or(|n| n < 0) {
                return Err(ProtocolError(format!(
                    "{kind}.events[{i}].id: expected a non-negative integer"
                )));
            }
        }
    }
    let _ = entries;
    Ok(())
}
