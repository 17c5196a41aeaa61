//! Reading a `senses` bundle (protocol/SPEC.md §4.16) without copying its senses.
//!
//! [`decode`](super::decode) unpacks a message to a `Value` tree and then into owned buffers:
//! for a bundle of a thousand senses that was three copies of every sense before the host read
//! one, and a fifth of the host's time a tick went to copying memory. [`bundle_parts`] reads the
//! map with serde straight from the payload (the `bin` fields borrowed), checks what the
//! general decoder checks of a bundle, and returns where each sense lies in the payload. As
//! for the sense hot path, anything it does not take (a bundle whose `data` does not end the
//! payload, as the world writes it, included) goes through the general decoder, which
//! gives the exact reason, or (a bundle that is fine after all) the senses from its own copy.

use serde::Deserialize;

use super::error::Result;
use super::messages::Senses;
use super::schema::VERSION;

/// The most a bundle may be (SPEC §7).
const MAX_SIZE: usize = 16 * 1024 * 1024;

#[derive(Deserialize)]
struct Borrowed<'a> {
    v: i64,
    tick: i64,
    #[serde(borrow)]
    ids: &'a serde_bytes::Bytes,
    #[serde(borrow)]
    ends: &'a serde_bytes::Bytes,
    #[serde(borrow)]
    data: &'a serde_bytes::Bytes,
}

/// Where the senses of a bundle lie: each sense's agent id and byte range, in order, in
/// `data`, or, when the general decoder took the bundle, in its own copy `owned`.
pub struct BundleParts {
    pub tick: i64,
    pub senses: Vec<(i64, usize, usize)>,
    pub owned: Option<Vec<u8>>,
}

/// The little-endian int32 array of a `bin` (`ids`, `ends`), widened.
pub(crate) fn ints(bytes: &[u8]) -> impl Iterator<Item = i64> + '_ {
    bytes.chunks_exact(4).map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as i64)
}

/// The senses of one `senses` payload, or the §6 reason it is refused.
pub fn bundle_parts(data: &[u8]) -> Result<BundleParts> {
    if let Some(parts) = fast(data) {
        return Ok(parts);
    }
    let bundle = super::decode::<Senses>(data)?;
    let mut senses = Vec::new();
    let mut start = 0;
    for (id, end) in ints(&bundle.ids).zip(ints(&bundle.ends)) {
        senses.push((id, start, end as usize));
        start = end as usize;
    }
    Ok(BundleParts { tick: bundle.tick, senses, owned: Some(bundle.data.into_vec()) })
}

/// The borrowed reading: None for anything unusual (left to the general decoder).
fn fast(data: &[u8]) -> Option<BundleParts> {
    if data.len() > MAX_SIZE {
        return None;
    }
    let mut de = rmp_serde::Deserializer::from_read_ref(data);
    let msg = Borrowed::deserialize(&mut de).ok()?;
    let (ids, ends, body) = (&msg.ids[..], &msg.ends[..], &msg.data[..]);
    let base = body.as_ptr() as usize - data.as_ptr() as usize;
    // `data` last, as the world writes it, ending the payload: no trailing bytes
    if base + body.len() != data.len() || msg.v != VERSION || msg.tick < 0 {
        return None;
    }
    if ids.len() % 4 != 0 || ends.len() != ids.len() {
        return None;
    }
    let mut senses = Vec::with_capacity(ids.len() / 4);
    let mut start = 0usize;
    for (id, end) in ints(ids).zip(ints(ends)) {
        let end = usize::try_from(end).ok().filter(|&e| e >= start && e <= body.len())?;
        senses.push((id, base + start, base + end));
        start = end;
    }
    (start == body.len()).then_some(BundleParts { tick: msg.tick, senses, owned: None })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::encode;
    use serde_bytes::ByteBuf;

    fn bundle(senses: &[(i32, &[u8])]) -> Senses {
        let mut ends = Vec::new();
        let mut data = Vec::new();
        for (_, sense) in senses {
            data.extend_from_slice(sense);
            ends.extend_from_slice(&(data.len() as i32).to_le_bytes());
        }
        let ids: Vec<u8> = senses.iter().flat_map(|(id, _)| id.to_le_bytes()).collect();
        Senses { v: 1, tick: 4, ids: ByteBuf::from(ids), ends: ByteBuf::from(ends), data: ByteBuf::from(data) }
    }

    #[test]
    fn the_worlds_bundles_are_read_in_place() {
        let payload = encode(&bundle(&[(3, b"abc"), (5, b""), (9, b"defgh")]));
        let parts = fast(&payload).expect("the borrowed reading takes the canonical form");
        let got: Vec<(i64, &[u8])> = parts.senses.iter().map(|&(id, lo, hi)| (id, &payload[lo..hi])).collect();
        assert_eq!(got, vec![(3, &b"abc"[..]), (5, &b""[..]), (9, &b"defgh"[..])]);
        assert_eq!(parts.tick, 4);
    }

    #[test]
    fn anything_else_gets_the_general_decoders_answer() {
        let mut bad = bundle(&[(3, b"abc")]);
        bad.ends = ByteBuf::from(9i32.to_le_bytes().to_vec()); // past the data
        let payload = encode(&bad);
        assert!(fast(&payload).is_none());
        let reason = bundle_parts(&payload).err().expect("refused").0;
        assert!(reason.starts_with("senses.ends"), "{reason}");
        let mut trailing = encode(&bundle(&[(3, b"abc")]));
        trailing.push(0xc0);
        assert!(bundle_parts(&trailing).err().expect("refused").0.contains("trailing"));
        let mut foreign = bundle(&[(3, b"abc")]);
        foreign.v = 2;
        assert!(bundle_parts(&encode(&foreign)).is_err());
    }
}
