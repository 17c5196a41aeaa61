//! Bytes to a checked MessagePack map and back: the size limit, one whole message, a map.
//!
//! Decoding goes through `rmpv::Value` first because the §6 rules need more than serde gives:
//! a depth bound on hostile nesting, trailing bytes refused, and a reason naming the field path.
//! The checked, canonical value is then turned into the typed struct by serde.

use rmpv::Value;

use super::error::{ProtocolError, Result};

/// Nesting the unpacker accepts before refusing (free-form values are bounded again at
/// [`super::checks::MAX_DEPTH`]; this bound keeps a hostile payload from exhausting the stack).
pub const UNPACK_DEPTH: usize = 256;

/// Unpack one payload of `kind` to a map, enforcing the size limit; no field checks.
pub fn unpack(kind: &str, data: &[u8], max_size: usize) -> Result<Value> {
    if data.len() > max_size {
        return Err(ProtocolError(format!(
            "{kind}: {} bytes exceed the limit of {max_size}",
            data.len()
        )));
    }
    let mut rest = data;
    let value = rmpv::decode::read_value_with_max_depth(&mut rest, UNPACK_DEPTH)
        .map_err(|e| ProtocolError(format!("{kind}: not a MessagePack message ({e})")))?;
    if !rest.is_empty() {
        return Err(ProtocolError(format!(
            "{kind}: not a MessagePack message ({} trailing bytes after one value)",
            rest.len()
        )));
    }
    if !value.is_map() {
        return Err(ProtocolError(format!(
            "{kind}: expected a map, got {}",
            type_name(&value)
        )));
    }
    Ok(value)
}

/// The Python-side type name of a value, so that reasons read the same from both SDKs.
pub fn type_name(value: &Value) -> &'static str {
    match value {
        Value::Nil => "NoneType",
        Value::Boolean(_) => "bool",
        Value::Integer(_) => "int",
        Value::F32(_) | Value::F64(_) => "float",
        Value::String(_) => "str",
        Value::Binary(_) => "bytes",
        Value::Array(_) => "list",
        Value::Map(_) => "dict",
        Value::Ext(..) => "ext",
    }
}

/// A short rendering of a value for a reason (at most 40 characters).
pub fn show(value: &Value) -> String {
    let text = match value {
        Value::Nil => "None".to_string(),
        Value::Boolean(b) => if *b { "True" } else { "False" }.to_string(),
        Value::String(s) => format!("{:?}", s.as_str().unwrap_or("<invalid UTF-8>")),
        Value::F64(x) => python_float(*x),
        Value::F32(x) => python_float(f64::from(*x)),
        other => other.to_string(),
    };
    if text.chars().count() <= 40 {
        text
    } else {
        text.chars().take(37).collect::<String>() + "..."
    }
}

/// A float as Python prints it for the special values (`nan`, `inf`), else Rust's shortest form.
pub fn python_float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else if x == x.trunc() && x.abs() < 1e16 {
        format!("{x:.1}")
    } else {
        format!("{x}")
    }
}

/// The entries of a map value (the caller has checked it is one).
pub fn entries(value: &Value) -> &[(Value, Value)] {
    match value {
        Value::Map(m) => m,
        _ => &[],
    }
}

/// The value under string key `name` of a map, if any.
pub fn get<'a>(map: &'a Value, name: &str) -> Option<&'a Value> {
    entries(map)
        .iter()
        .find(|(k, _)| k.as_str() == Some(name))
        .map(|(_, v)| v)
}
