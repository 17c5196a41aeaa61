//! Every record of `protocol/vectors/`: valid ones decode to their `message` and re-encode to
//! the same bytes (or to `canonical_hex`); `must_fail` ones are rejected with their `reason`.

use std::path::PathBuf;

use rmpv::Value;
use serde_json::{json, Value as Json};
use shoal_agent::protocol::*;

fn vectors_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../protocol/vectors")
}

fn unhex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).expect("hex"))
        .collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The vectors' JSON form of a msgpack value (`bin` as `{"$bin": hex}`).
fn to_json(value: &Value) -> Json {
    match value {
        Value::Nil => Json::Null,
        Value::Boolean(b) => json!(b),
        Value::Integer(i) => match i.as_i64() {
            Some(n) => json!(n),
            None => json!(i.as_u64().unwrap()),
        },
        Value::F64(x) => json!(x),
        Value::F32(x) => json!(f64::from(*x)),
        Value::String(s) => json!(s.as_str().unwrap()),
        Value::Binary(b) => json!({"$bin": hex(b)}),
        Value::Array(a) => Json::Array(a.iter().map(to_json).collect()),
        Value::Map(m) => {
            Json::Object(m.iter().map(|(k, v)| (k.as_str().unwrap().to_string(), to_json(v))).collect())
        }
        Value::Ext(..) => panic!("no ext values in shoal"),
    }
}

/// Decode as the kind's struct and re-encode; the decoder's error otherwise.
fn roundtrip(kind: &str, data: &[u8]) -> Result<Vec<u8>> {
    fn go<T: Message>(data: &[u8]) -> Result<Vec<u8>> {
        Ok(encode(&decode::<T>(data)?))
    }
    match kind {
        "join_request" => go::<JoinRequest>(data),
        "join_reply" => go::<JoinReply>(data),
        "sense" => go::<Sense>(data),
        "act" => go::<Act>(data),
        "clock" => go::<Clock>(data),
        "state" => go::<State>(data),
        "events" => go::<Events>(data),
        "terrain" => go::<Terrain>(data),
        "ctl_request" => go::<CtlRequest>(data),
        "ctl_reply" => go::<CtlReply>(data),
        "error" => go::<ErrorMsg>(data),
        "tx" => go::<TxMsg>(data),
        "rx" => go::<RxMsg>(data),
        "eval" => go::<Eval>(data),
        "metrics" => go::<Metrics>(data),
        "links" => go::<Links>(data),
        "senses" => go::<Senses>(data),
        other => panic!("a vector of unknown kind {other}"),
    }
}

fn records() -> Vec<Json> {
    let mut files: Vec<_> = std::fs::read_dir(vectors_dir())
        .expect("protocol/vectors")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 16, "expected a vector file per message kind, found {}", files.len());
    files
        .iter()
        .flat_map(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            serde_json::from_str::<Vec<Json>>(&text).unwrap()
        })
        .collect()
}

#[test]
fn valid_vectors_decode_and_reencode_byte_for_byte() {
    let mut count = 0;
    for record in records().iter().filter(|r| r.get("must_fail").is_none()) {
        let name = record["name"].as_str().unwrap();
        let kind = record["kind"].as_str().unwrap();
        let input = unhex(record["hex"].as_str().unwrap());
        let want = record.get("canonical_hex").unwrap_or(&record["hex"]).as_str().unwrap();
        let bytes = roundtrip(kind, &input).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(hex(&bytes), want, "{name}: re-encoded bytes differ");
        let decoded = rmpv::decode::read_value(&mut bytes.as_slice()).unwrap();
        assert_eq!(to_json(&decoded), record["message"], "{name}: decoded message differs");
        count += 1;
    }
    assert!(count >= 25, "only {count} valid vectors");
}

#[test]
fn must_fail_vectors_are_rejected_with_their_reason() {
    let mut count = 0;
    for record in records().iter().filter(|r| r.get("must_fail").is_some()) {
        let name = record["name"].as_str().unwrap();
        let kind = record["kind"].as_str().unwrap();
        let reason = record["reason"].as_str().unwrap();
        match roundtrip(kind, &unhex(record["hex"].as_str().unwrap())) {
            Ok(_) => panic!("{name}: decoded although it must fail ({reason})"),
            Err(e) => assert!(e.reason().contains(reason), "{name}: reason {e:?} lacks {reason:?}"),
        }
        count += 1;
    }
    assert!(count >= 40, "only {count} must-fail vectors");
}

/// The sense hot path (`decode_sense`, no value tree) answers every sense vector as the general
/// decoder does: the same message, or an error with the record's reason.
#[test]
fn the_fast_sense_path_agrees_with_the_general_decoder_on_every_sense_vector() {
    let mut count = 0;
    for record in records().iter().filter(|r| r["kind"] == "sense") {
        let name = record["name"].as_str().unwrap();
        let input = unhex(record["hex"].as_str().unwrap());
        match (decode_sense(&input), record["reason"].as_str()) {
            (Ok((sense, extra)), None) => {
                assert_eq!(sense, decode::<Sense>(&input).unwrap(), "{name}");
                assert!(extra.is_empty(), "{name}: no unknown sensors in the vectors");
            }
            (Err(e), Some(reason)) => assert!(e.reason().contains(reason), "{name}: {e:?}"),
            (got, want) => panic!("{name}: got {got:?}, want the reason {want:?}"),
        }
        count += 1;
    }
    assert!(count >= 9, "only {count} sense vectors");
}

/// The SDK's `Action` with the skimmer on writes the `act_skim` vector's bytes: the tool
/// switches are sent only when on, after `dock` (SPEC §4.4).
#[test]
fn an_action_with_the_skimmer_on_is_the_act_skim_vector() {
    let record = records().into_iter().find(|r| r["name"] == "act_skim").expect("act_skim");
    let action = shoal_agent::behaviour::Action {
        thrust: [0.0, 0.0, 0.25],
        skim: true,
        ..Default::default()
    };
    assert_eq!(hex(&encode(&action.message(5, 900))), record["hex"].as_str().unwrap());
    let off = shoal_agent::behaviour::Action::default().message(5, 900);
    assert_eq!((off.skim, off.disperse), (None, None));
}

/// The bundle hot path (`bundle_parts`, borrowed) answers every `senses` vector as the general
/// decoder does: the same senses, or an error with the record's reason.
#[test]
fn the_borrowed_bundle_reader_agrees_with_the_general_decoder_on_every_senses_vector() {
    let mut count = 0;
    for record in records().iter().filter(|r| r["kind"] == "senses") {
        let name = record["name"].as_str().unwrap();
        let input = unhex(record["hex"].as_str().unwrap());
        match (bundle_parts(&input), record["reason"].as_str()) {
            (Ok(parts), None) => {
                let general = decode::<Senses>(&input).unwrap();
                assert_eq!(parts.tick, general.tick, "{name}");
                assert_eq!(parts.senses.len() * 4, general.ids.len(), "{name}");
                let data = parts.owned.as_deref().unwrap_or(&input);
                let joined: Vec<u8> = parts.senses.iter().flat_map(|&(_, lo, hi)| data[lo..hi].to_vec()).collect();
                assert_eq!(joined, general.data.to_vec(), "{name}");
            }
            (Err(e), Some(reason)) => assert!(e.reason().contains(reason), "{name}: {e:?}"),
            (got, want) => panic!("{name}: got ok={}, want the reason {want:?}", got.is_ok()),
        }
        count += 1;
    }
    assert!(count >= 4, "only {count} senses vectors");
}
