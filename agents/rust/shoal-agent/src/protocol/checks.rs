//! Value checks for the message schemas of protocol/SPEC.md §4, the same rules and reasons as
//! the Python codec (`shoal/protocol/checks.py`): each returns the value in canonical form
//! (an integer where a float is expected becomes a float) or a reason starting with the path.

use rmpv::Value;

use super::error::{ProtocolError, Result};
use super::wire::{show, type_name};

/// How deeply free-form values (unknown sensors, event details, ctl status) may nest.
pub const MAX_DEPTH: usize = 16;

/// One field's rule.
#[derive(Debug, Clone)]
pub enum Check {
    /// An integer (not a bool) within `[lo, hi]`.
    Int(i64, i64),
    /// A finite float64; integers are accepted and widened.
    Num,
    /// A finite float64 or nil (a reading lost to dropout, an undefined metric).
    OptNum,
    Bool,
    OptBool,
    /// A UTF-8 string of at most `max` characters, one of `choices` when not empty.
    Str(usize, &'static [&'static str]),
    /// A msgpack bin of at most `max` bytes.
    Bin(usize),
    /// Exactly `n` finite numbers (nil too when the flag is set).
    Vector(usize, bool),
    /// At most `max` finite numbers.
    Numbers(usize),
    /// At most `max` integers within `[lo, hi]`.
    Integers(i64, i64, usize),
    /// At most `max` items, each checked.
    ArrayOf(Box<Check>, usize),
    /// A map with string keys of at most `max_key` characters, at most `max` entries.
    MapOf(Box<Check>, usize, usize),
    /// A finite number, a boolean, or a string of at most `max` characters.
    Scalar(usize),
    /// Any plain value, finite, nested at most [`MAX_DEPTH`] deep, containers of at most `max`.
    Any(usize),
}

pub fn fail(path: &str, expected: &str, value: &Value) -> ProtocolError {
    ProtocolError(format!(
        "{path}: expected {expected}, got {} {}",
        type_name(value),
        show(value)
    ))
}

fn finite(x: f64, path: &str) -> Result<Value> {
    if x.is_finite() {
        Ok(Value::F64(x))
    } else {
        Err(ProtocolError(format!(
            "{path}: expected a finite number, got {}",
            super::wire::python_float(x)
        )))
    }
}

/// A finite number as a float value (integers widened).
pub fn as_float(value: &Value, path: &str) -> Result<Value> {
    match value {
        Value::F64(x) => finite(*x, path),
        Value::F32(x) => finite(f64::from(*x), path),
        Value::Integer(i) => Ok(Value::F64(i.as_f64().unwrap_or(f64::NAN))),
        _ => Err(fail(path, "a finite number", value)),
    }
}

fn integer(value: &Value, lo: i64, hi: i64, path: &str) -> Result<Value> {
    let Value::Integer(i) = value else {
        return Err(fail(path, "an integer", value));
    };
    match i.as_i64() {
        Some(n) if n >= lo && n <= hi => Ok(value.clone()),
        _ => Err(ProtocolError(format!("{path}: {i} is outside [{lo}, {hi}]"))),
    }
}

fn string(value: &Value, max: usize, choices: &[&str], path: &str) -> Result<Value> {
    let Some(text) = value.as_str() else {
        return Err(fail(path, "a string", value));
    };
    let n = text.chars().count();
    if n > max {
        return Err(ProtocolError(format!(
            "{path}: string of {n} characters exceeds {max}"
        )));
    }
    if !choices.is_empty() && !choices.contains(&text) {
        let mut sorted: Vec<&str> = choices.to_vec();
        sorted.sort_unstable();
        return Err(ProtocolError(format!(
            "{path}: {} is not one of {sorted:?}",
            show(value)
        )));
    }
    Ok(value.clone())
}

fn items<'a>(value: &'a Value, max: usize, what: &str, path: &str) -> Result<&'a [Value]> {
    let Value::Array(list) = value else {
        return Err(fail(path, what, value));
    };
    if list.len() > max {
        return Err(ProtocolError(format!(
            "{path}: {} items exceed the limit of {max}",
            list.len()
        )));
    }
    Ok(list)
}

/// Check every item; the item's own index goes into the path only when it fails (formatting a
/// path per element cost more than the checks themselves).
fn each(list: &[Value], path: &str, f: impl Fn(&Value, &str) -> Result<Value>) -> Result<Value> {
    let mut out = Vec::with_capacity(list.len());
    for (i, x) in list.iter().enumerate() {
        match f(x, path) {
            Ok(v) => out.push(v),
            Err(_) => return Err(f(x, &format!("{path}[{i}]")).expect_err("fails again")),
        }
    }
    Ok(Value::Array(out))
}

/// The keys of a free-form map must be strings (of at most `max_key` characters).
fn key_text<'a>(key: &'a Value, max_key: usize, path: &str) -> Result<&'a str> {
    match key.as_str() {
        Some(k) if k.chars().count() <= max_key => Ok(k),
        _ => Err(ProtocolError(format!(
            "{path}: keys must be strings of at most {max_key} characters"
        ))),
    }
}

fn walk(value: &Value, max: usize, path: &str, depth: usize) -> Result<Value> {
    match value {
        Value::Nil | Value::Boolean(_) | Value::Integer(_) | Value::Binary(_) => Ok(value.clone()),
        Value::String(s) if s.is_str() => Ok(value.clone()),
        Value::F64(_) | Value::F32(_) => as_float(value, path),
        Value::Array(list) => {
            deep(list.len(), max, path, depth)?;
            each(list, path, |x, p| walk(x, max, p, depth + 1))
        }
        Value::Map(map) => {
            deep(map.len(), max, path, depth)?;
            let mut out = Vec::with_capacity(map.len());
            for (k, v) in map {
                let Some(name) = k.as_str() else {
                    return Err(ProtocolError(format!("{path}: keys must be strings")));
                };
                out.push((k.clone(), walk(v, max, &format!("{path}.{name}"), depth + 1)?));
            }
            Ok(Value::Map(out))
        }
        _ => Err(fail(path, "plain data (nil, bool, number, string, bin, array, map)", value)),
    }
}

fn deep(len: usize, max: usize, path: &str, depth: usize) -> Result<()> {
    if depth >= MAX_DEPTH {
        return Err(ProtocolError(format!(
            "{path}: nested deeper than {MAX_DEPTH} levels"
        )));
    }
    if len > max {
        return Err(ProtocolError(format!(
            "{path}: {len} items exceed the limit of {max}"
        )));
    }
    Ok(())
}

impl Check {
    /// Check `value` at `path`; the canonical value, or the reason.
    pub fn check(&self, value: &Value, path: &str) -> Result<Value> {
        match self {
            Check::Int(lo, hi) => integer(value, *lo, *hi, path),
            Check::Num => as_float(value, path),
            Check::OptNum if value.is_nil() => Ok(Value::Nil),
            Check::OptNum => as_float(value, path),
            Check::Bool | Check::OptBool if value.is_bool() => Ok(value.clone()),
            Check::OptBool if value.is_nil() => Ok(Value::Nil),
            Check::Bool | Check::OptBool => Err(fail(path, "a boolean", value)),
            Check::Str(max, choices) => string(value, *max, choices, path),
            Check::Bin(max) => match value {
                Value::Binary(b) if b.len() > *max => Err(ProtocolError(format!(
                    "{path}: {} bytes exceed the limit of {max}",
                    b.len()
                ))),
                Value::Binary(_) => Ok(value.clone()),
                _ => Err(fail(path, "binary (msgpack bin)", value)),
            },
            Check::Vector(_, true) if value.is_nil() => Ok(Value::Nil),
            Check::Vector(n, _) => {
                let Value::Array(list) = value else {
                    return Err(fail(path, &format!("an array of {n} numbers"), value));
                };
                if list.len() != *n {
                    return Err(ProtocolError(format!(
                        "{path}: expected {n} numbers, got {}",
                        list.len()
                    )));
                }
                each(list, path, as_float)
            }
            Check::Numbers(max) => each(items(value, *max, "an array of numbers", path)?, path, as_float),
            Check::Integers(lo, hi, max) => {
                let list = items(value, *max, "an array of integers", path)?;
                each(list, path, |x, p| integer(x, *lo, *hi, p))
            }
            Check::ArrayOf(item, max) => {
                let list = items(value, *max, "an array", path)?;
                each(list, path, |x, p| item.check(x, p))
            }
            Check::MapOf(item, max, max_key) => {
                let Value::Map(map) = value else {
                    return Err(fail(path, "a map", value));
                };
                if map.len() > *max {
                    return Err(ProtocolError(format!(
                        "{path}: {} entries exceed the limit of {max}",
                        map.len()
                    )));
                }
                let mut out = Vec::with_capacity(map.len());
                for (k, v) in map {
                    let name = key_text(k, *max_key, path)?;
                    out.push((k.clone(), item.check(v, &format!("{path}.{name}"))?));
                }
                Ok(Value::Map(out))
            }
            Check::Scalar(max) => match value {
                Value::Boolean(_) | Value::Integer(_) => Ok(value.clone()),
                Value::String(_) => string(value, *max, &[], path),
                _ => as_float(value, path),
            },
            Check::Any(max) => walk(value, *max, path, 0),
        }
    }
}
