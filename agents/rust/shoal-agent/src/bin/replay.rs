//! `shoal-replay`: run a recorded sense stream through a Rust behaviour, with no network.
//!
//! Reads MessagePack values concatenated on stdin — a `join_reply` first, then `sense`
//! messages — and writes one `act` message per sense to stdout (concatenated), exactly what
//! the agent would have put on `act/<id>`. For checking a behaviour offline against a recording
//! or against the same behaviour in another language (tests/integration/test_rust_parity.py).

use std::io::{Read, Write};

use clap::Parser;
use shoal_agent::agents;
use shoal_agent::cli::parse_params;
use shoal_agent::protocol::{decode, decode_sense, encode, JoinReply};
use shoal_agent::{AgentInfo, Reading};

#[derive(Parser, Debug)]
#[command(name = "shoal-replay", version,
          about = "Run a recorded sense stream (stdin: join_reply, then sense messages, msgpack) \
                   through a Rust behaviour; write the acts (msgpack) to stdout")]
struct Args {
    /// The behaviour: explorer, supporter, beacon, tender
    behaviour: String,
    /// Behaviour parameters as a JSON object, merged over the join reply's
    #[arg(long, value_name = "JSON")]
    params: Option<String>,
}

fn next_message(rest: &mut &[u8]) -> Result<Option<Vec<u8>>, String> {
    if rest.is_empty() {
        return Ok(None);
    }
    let before = *rest;
    rmpv::decode::read_value_with_max_depth(rest, shoal_agent::protocol::wire::UNPACK_DEPTH).map_err(|e| format!("stdin: {e}"))?;
    Ok(Some(before[..before.len() - rest.len()].to_vec()))
}

fn replay(args: &Args) -> Result<(), String> {
    let mut input = Vec::new();
    std::io::stdin().read_to_end(&mut input).map_err(|e| format!("stdin: {e}"))?;
    let mut rest = input.as_slice();
    let first = next_message(&mut rest)?.ok_or("stdin: empty (expected a join_reply first)")?;
    let reply: JoinReply = decode(&first).map_err(|e| e.to_string())?;
    if !reply.ok {
        return Err("the join_reply says ok = false".into());
    }
    let info = AgentInfo::from_reply(&reply, &parse_params(args.params.as_deref())?);
    let mut behaviour = agents::by_name(&args.behaviour)?;
    behaviour.setup(&info)?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    while let Some(bytes) = next_message(&mut rest)? {
        let (sense, extra) = decode_sense(&bytes).map_err(|e| e.to_string())?;
        let reading = Reading::from_sense(sense, extra);
        let act = behaviour.act(&reading).message(reading.id, reading.tick);
        out.write_all(&encode(&act)).map_err(|e| format!("stdout: {e}"))?;
    }
    out.flush().map_err(|e| format!("stdout: {e}"))
}

fn main() {
    let args = Args::parse();
    if let Err(e) = replay(&args) {
        eprintln!("shoal-replay: {e}");
        std::process::exit(1);
    }
}
