//! The per-tick hot path: a `sense` payload straight into the typed [`Sense`], no `rmpv::Value`.
//!
//! [`decode`](super::decode) unpacks every message to a `Value` tree, checks it and hands it to
//! serde: right for every kind, but for the one message every agent gets every tick it
//! allocates a node per reading. [`decode_sense`] reads the msgpack markers directly into the
//! struct's fields with the same rules (protocol/SPEC.md §4.3 and §6: the size limit, one whole
//! map, `v`, ranges, finite floats, integers widened, `nil` only where a reading may be lost,
//! the array limits, the signal lengths). Anything it does not take — a malformed message, a
//! repeated key, or a case it does not handle — goes through the general decoder, which gives
//! the exact reason (the vectors' `reason` texts) or, where the message is fine after all, the
//! same result. So the fast path may only refuse more, never accept more; the unit tests below
//! and `tests/vectors.rs` hold both paths to the same answers.
//!
//! Unknown sensor keys are not dropped: they come back as `extra` (checked as plain data,
//! bounded nesting), as the Python SDK passes them to its behaviour. Unknown top-level keys are
//! skipped.

use rmp::Marker;
use rmpv::Value;

use super::checks::Check;
use super::error::Result;
use super::map::Map;
use super::messages::{Sense, Sensors};
use super::schema::{spec_of, MAX_BEAMS, MAX_EMITTERS, MAX_ID, VERSION};
use super::wire::UNPACK_DEPTH;

/// Decode a `sense` payload: the message and its unknown sensor readings, or the §6 reason.
pub fn decode_sense(data: &[u8]) -> Result<(Sense, Map<Value>)> {
    if let Some(done) = fast(data) {
        return Ok(done);
    }
    general(data)
}

/// The general path: the checked `Value` (unknown sensors kept after the known ones), then serde.
pub fn general(data: &[u8]) -> Result<(Sense, Map<Value>)> {
    let value = super::validate("sense", data)?;
    let known = super::schema::sensor_fields();
    let mut extra = Map::new();
    if let Some(Value::Map(sensors)) = super::wire::get(&value, "sensors") {
        for (k, v) in sensors {
            let Some(name) = k.as_str() else { continue };
            if !known.iter().any(|(n, _)| *n == name) {
                extra.insert(name, v.clone());
            }
        }
    }
    let sense = rmpv::ext::from_value(value)
        .map_err(|e| super::ProtocolError(format!("sense: {e}")))?;
    Ok((sense, extra))
}

struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn marker(&mut self) -> Option<Marker> {
        let (&b, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(Marker::from_u8(b))
    }

    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.0.len() < n {
            return None;
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Some(head)
    }

    fn be<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N).map(|b| b.try_into().expect("N bytes"))
    }

    fn len16(&mut self) -> Option<usize> {
        self.be::<2>().map(|b| u16::from_be_bytes(b) as usize)
    }

    fn len32(&mut self) -> Option<usize> {
        self.be::<4>().map(|b| u32::from_be_bytes(b) as usize)
    }

    fn map_len(&mut self, first: Marker) -> Option<usize> {
        match first {
            Marker::FixMap(n) => Some(n as usize),
            Marker::Map16 => self.len16(),
            Marker::Map32 => self.len32(),
            _ => None,
        }
    }

    fn array_len(&mut self) -> Option<usize> {
        match self.marker()? {
            Marker::FixArray(n) => Some(n as usize),
            Marker::Array16 => self.len16(),
            Marker::Array32 => self.len32(),
            _ => None,
        }
    }

    fn str(&mut self) -> Option<&'a str> {
        let n = match self.marker()? {
            Marker::FixStr(n) => n as usize,
            Marker::Str8 => self.be::<1>()?[0] as usize,
            Marker::Str16 => self.len16()?,
            Marker::Str32 => self.len32()?,
            _ => return None,
        };
        std::str::from_utf8(self.take(n)?).ok()
    }

    /// An integer of any width after its marker (a u64 beyond i64: None).
    fn int_after(&mut self, m: Marker) -> Option<i64> {
        Some(match m {
            Marker::FixPos(n) => i64::from(n),
            Marker::FixNeg(n) => i64::from(n),
            Marker::U8 => i64::from(self.be::<1>()?[0]),
            Marker::U16 => i64::from(u16::from_be_bytes(self.be()?)),
            Marker::U32 => i64::from(u32::from_be_bytes(self.be()?)),
            Marker::U64 => i64::try_from(u64::from_be_bytes(self.be()?)).ok()?,
            Marker::I8 => i64::from(i8::from_be_bytes(self.be()?)),
            Marker::I16 => i64::from(i16::from_be_bytes(self.be()?)),
            Marker::I32 => i64::from(i32::from_be_bytes(self.be()?)),
            Marker::I64 => i64::from_be_bytes(self.be()?),
            _ => return None,
        })
    }

    fn int(&mut self, lo: i64, hi: i64) -> Option<i64> {
        let m = self.marker()?;
        self.int_after(m).filter(|n| (lo..=hi).contains(n))
    }

    /// A finite number after its marker (integers widened as the general path does).
    fn num_after(&mut self, m: Marker) -> Option<f64> {
        let x = match m {
            Marker::F64 => f64::from_be_bytes(self.be()?),
            Marker::F32 => f64::from(f32::from_be_bytes(self.be()?)),
            other => self.int_after(other)? as f64,
        };
        x.is_finite().then_some(x)
    }

    fn num(&mut self) -> Option<f64> {
        let m = self.marker()?;
        self.num_after(m)
    }

    /// A number or `nil`: `Some(None)` is a reading lost to dropout.
    fn opt_num(&mut self) -> Option<Option<f64>> {
        match self.marker()? {
            Marker::Null => Some(None),
            m => self.num_after(m).map(Some),
        }
    }

    fn vec3(&mut self) -> Option<[f64; 3]> {
        if self.array_len()? != 3 {
            return None;
        }
        Some([self.num()?, self.num()?, self.num()?])
    }

    fn opt_vec3(&mut self) -> Option<Option<[f64; 3]>> {
        if self.0.first() == Some(&0xc0) {
            self.0 = &self.0[1..];
            return Some(None);
        }
        self.vec3().map(Some)
    }

    fn opt_bool(&mut self) -> Option<Option<bool>> {
        match self.marker()? {
            Marker::Null => Some(None),
            Marker::True => Some(Some(true)),
            Marker::False => Some(Some(false)),
            _ => None,
        }
    }

    fn list<T>(&mut self, max: usize, mut item: impl FnMut(&mut Self) -> Option<T>) -> Option<Vec<T>> {
        let n = self.array_len()?;
        if n > max {
            return None;
        }
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(item(self)?);
        }
        Some(out)
    }

    /// Any value (an unknown key's), depth-bounded like the general unpacker.
    fn value(&mut self) -> Option<Value> {
        rmpv::decode::read_value_with_max_depth(&mut self.0, UNPACK_DEPTH).ok()
    }
}

/// Set a field once: a repeated key sends the message to the general path.
fn once<T>(slot: &mut Option<T>, value: Option<T>) -> Option<()> {
    if slot.is_some() {
        return None;
    }
    *slot = Some(value?);
    Some(())
}

fn fast(data: &[u8]) -> Option<(Sense, Map<Value>)> {
    if data.len() > spec_of("sense").ok()?.max_size {
        return None;
    }
    let mut c = Cursor(data);
    let first = c.marker()?;
    let n = c.map_len(first)?;
    let (mut v, mut id, mut tick, mut time, mut sensors) = (None, None, None, None, None);
    for _ in 0..n {
        match c.str()? {
            "v" => once(&mut v, c.int(VERSION, VERSION))?,
            "id" => once(&mut id, c.int(0, MAX_ID))?,
            "tick" => once(&mut tick, c.int(0, i64::MAX))?,
            "time" => once(&mut time, c.num())?,
            "sensors" => once(&mut sensors, fast_sensors(&mut c))?,
            _ => {
                c.value()?;
            }
        }
    }
    if !c.0.is_empty() {
        return None;
    }
    let (sensors, extra) = sensors?;
    let sense = Sense { v: v?, id: id?, tick: tick?, time: time?, sensors };
    Some((sense, extra))
}

fn fast_sensors(c: &mut Cursor) -> Option<(Sensors, Map<Value>)> {
    let first = c.marker()?;
    let n = c.map_len(first)?;
    let mut s = Sensors::default();
    let mut extra = Map::new();
    for _ in 0..n {
        match c.str()? {
            "chemical" => once(&mut s.chemical, c.opt_num())?,
            "slick" => once(&mut s.slick, c.opt_num())?,
            "temperature" => once(&mut s.temperature, c.opt_num())?,
            "pressure" => once(&mut s.pressure, c.opt_num())?,
            "conductance" => once(&mut s.conductance, c.opt_num())?,
            "flow" => once(&mut s.flow, c.opt_vec3())?,
            "dvl" => once(&mut s.dvl, c.opt_vec3())?,
            "battery" => once(&mut s.battery, c.opt_num())?,
            "battery_j" => once(&mut s.battery_j, c.opt_num())?,
            "accelerometer" => once(&mut s.accelerometer, c.opt_vec3())?,
            "compass" => once(&mut s.compass, c.opt_num())?,
            "compass_pitch" => once(&mut s.compass_pitch, c.opt_num())?,
            "collision" => once(&mut s.collision, c.opt_bool())?,
            "collision_normal" => once(&mut s.collision_normal, c.opt_vec3())?,
            "sonar" => once(&mut s.sonar, c.list(MAX_BEAMS, Cursor::num))?,
            "dissolved" => once(&mut s.dissolved, c.opt_num())?,
            "signal_id" => once(&mut s.signal_id, c.list(MAX_EMITTERS, |c| c.int(0, MAX_ID)))?,
            "signal_dir" => once(&mut s.signal_dir, c.list(MAX_EMITTERS, Cursor::vec3))?,
            "signal_strength" => once(&mut s.signal_strength, c.list(MAX_EMITTERS, Cursor::num))?,
            name => {
                if extra.get(name).is_some() {
                    return None;
                }
                let raw = c.value()?;
                let checked = Check::Any(MAX_BEAMS).check(&raw, "sense.sensors").ok()?;
                extra.insert(name, checked);
            }
        }
    }
    let emitters = s.signal_id.as_ref().map_or(0, Vec::len);
    let same = |list: Option<usize>| list.is_none_or(|m| m == emitters);
    if !same(s.signal_dir.as_ref().map(Vec::len)) || !same(s.signal_strength.as_ref().map(Vec::len)) {
        return None;
    }
    Some((s, extra))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::decode;

    fn pack(value: &Value) -> Vec<u8> {
        let mut out = Vec::new();
        rmpv::encode::write_value(&mut out, value).unwrap();
        out
    }

    fn sense(sensors: Vec<(&str, Value)>, top: Vec<(&str, Value)>) -> Vec<u8> {
        let mut map = vec![
            (Value::from("v"), Value::from(1)),
            (Value::from("id"), Value::from(3)),
            (Value::from("tick"), Value::from(10)),
            (Value::from("time"), Value::from(0.5)),
            (
                Value::from("sensors"),
                Value::Map(sensors.into_iter().map(|(k, v)| (Value::from(k), v)).collect()),
            ),
        ];
        for (k, v) in top {
            match map.iter_mut().find(|(key, _)| key.as_str() == Some(k)) {
                Some(entry) => entry.1 = v,
                None => map.push((Value::from(k), v)),
            }
        }
        pack(&Value::Map(map))
    }

    fn floats(xs: &[f64]) -> Value {
        Value::Array(xs.iter().map(|x| Value::from(*x)).collect())
    }

    #[test]
    fn the_fast_path_takes_a_full_sense_and_agrees_with_the_general_one() {
        let data = sense(
            vec![
                ("pressure", Value::from(12)), // an integer, widened
                ("chemical", Value::Nil),
                ("flow", floats(&[0.1, -0.2, 0.0])),
                ("collision", Value::from(false)),
                ("sonar", floats(&[50.0, 1.5])),
                ("signal_id", Value::Array(vec![Value::from(4)])),
                ("signal_dir", Value::Array(vec![floats(&[1.0, 0.0, 0.0])])),
                ("signal_strength", floats(&[-40.0])),
                ("new_sensor", Value::Array(vec![Value::from(1), Value::from("x")])),
            ],
            vec![("unknown_top", Value::from("ignored"))],
        );
        let quick = fast(&data).expect("the fast path takes it");
        assert_eq!(quick, general(&data).unwrap());
        assert_eq!(quick.0.sensors.pressure, Some(Some(12.0)));
        assert_eq!(quick.0.sensors.chemical, Some(None));
        assert_eq!(quick.1.get("new_sensor"), Some(&Value::Array(vec![Value::from(1), Value::from("x")])));
        assert_eq!(quick.1.len(), 1, "unknown top-level keys are not sensors");
    }

    #[test]
    fn what_the_general_path_refuses_the_fast_path_refuses_too() {
        let bad = [
            sense(vec![("pressure", Value::from(f64::NAN))], vec![]),
            sense(vec![("sonar", Value::Nil)], vec![]),
            sense(vec![("flow", floats(&[1.0, 2.0]))], vec![]),
            sense(vec![("signal_id", Value::Array(vec![Value::from(1)])), ("signal_strength", floats(&[]))], vec![]),
            sense(vec![("collision", Value::from(1))], vec![]),
            sense(vec![], vec![("v", Value::from(2))]),
            sense(vec![], vec![("time", Value::from(f64::INFINITY))]),
            sense(vec![], vec![("id", Value::from(-1))]),
        ];
        for (i, data) in bad.iter().enumerate() {
            assert!(fast(data).is_none(), "case {i}");
            assert!(decode_sense(data).is_err(), "case {i}");
        }
        let mut trailing = sense(vec![], vec![]);
        trailing.push(0xc0);
        assert!(fast(&trailing).is_none() && decode_sense(&trailing).is_err());
    }

    #[test]
    fn a_refused_sense_gets_the_general_reason() {
        let data = sense(vec![("pressure", Value::from(f64::NAN))], vec![]);
        let reason = decode_sense(&data).unwrap_err().0;
        assert_eq!(reason, decode::<Sense>(&data).unwrap_err().0);
        assert!(reason.starts_with("sense.sensors.pressure"), "{reason}");
    }
}
