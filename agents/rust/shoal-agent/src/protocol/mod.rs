//! The wire protocol of protocol/SPEC.md: typed messages, their checks and the codec.
//!
//! `decode::<Act>(bytes)` checks the size limit, unpacks one MessagePack map (depth-bounded, no
//! trailing bytes), checks the version and every known field (§6: non-finite floats, wrong types,
//! missing required keys), drops unknown keys and builds the struct with serde. `encode(&msg)`
//! writes `rmp_serde::to_vec_named`, the canonical bytes of the test vectors.

pub mod bundle;
pub mod checks;
pub mod error;
pub mod map;
pub mod messages;
pub mod schema;
pub mod sense;
pub mod ticks;
pub mod wire;

use rmpv::Value;
use serde::de::DeserializeOwned;
use serde::Serialize;

pub use error::{ProtocolError, Result};
pub use messages::*;
pub use schema::VERSION;
pub use bundle::bundle_parts;
pub use sense::decode_sense;
pub use ticks::TickFollower;

/// A message type and the SPEC kind name its payloads are checked as.
pub trait Message: Serialize + DeserializeOwned {
    const KIND: &'static str;
}

macro_rules! kinds {
    ($($ty:ty => $kind:literal),* $(,)?) => { $(impl Message for $ty { const KIND: &'static str = $kind; })* };
}

kinds!(
    JoinRequest => "join_request", JoinReply => "join_reply", Sense => "sense", Act => "act",
    Clock => "clock", State => "state", Events => "events", Terrain => "terrain",
    CtlRequest => "ctl_request", CtlReply => "ctl_reply", ErrorMsg => "error", TxMsg => "tx",
    RxMsg => "rx", Eval => "eval", Metrics => "metrics", Links => "links",
    Senses => "senses",
);

/// Unpack and check a payload of SPEC kind `kind`: its known fields, canonical, in spec order.
pub fn validate(kind: &str, data: &[u8]) -> Result<Value> {
    let spec = schema::spec_of(kind)?;
    let raw = wire::unpack(kind, data, spec.max_size)?;
    Ok(Value::Map(spec.validate(&raw)?))
}

/// Decode a payload as message type `T`, with the §6 rejections.
pub fn decode<T: Message>(data: &[u8]) -> Result<T> {
    let value = validate(T::KIND, data)?;
    rmpv::ext::from_value(value)
        .map_err(|e| ProtocolError(format!("{}: {e}", T::KIND)))
}

/// Encode a message: a msgpack map with string keys in field order (`rmp_serde::to_vec_named`).
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    rmp_serde::to_vec_named(msg).expect("shoal messages always serialize")
}
