//! `cargo bench --bench sense_decode`: the sense hot path (`decode_sense`, msgpack markers
//! straight into `Sense`) against the general decoder (`decode::<Sense>`: a value tree, the
//! schema checks, then serde), on a Supporter's full sense (every sensor of its suite, three
//! detected emitters, five sonar beams, one unknown sensor key).
//!
//! Prints ns per decode for both (median of 15 rounds) and their ratio, with the load average:
//! on a shared machine the absolute figures move with the load, the ratio much less.

use std::hint::black_box;
use std::time::Instant;

use rmpv::Value;
use shoal_agent::protocol::{decode, decode_sense, Sense};

fn floats(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|x| Value::from(*x)).collect())
}

fn supporter_sense() -> Vec<u8> {
    let sensors: Vec<(&str, Value)> = vec![
        ("temperature", Value::from(11.75)),
        ("pressure", Value::from(20.13)),
        ("flow", floats(&[0.125, -0.5, 0.0])),
        ("battery", Value::from(0.975)),
        ("battery_j", Value::from(351000.0)),
        ("accelerometer", floats(&[0.0, 0.0, 9.81])),
        ("compass", Value::from(271.5)),
        ("compass_pitch", Value::from(-1.25)),
        ("collision", Value::from(false)),
        ("collision_normal", floats(&[0.0, 0.0, 0.0])),
        ("sonar", floats(&[50.0, 21.5, 12.25, 50.0, 50.0])),
        ("signal_id", Value::Array(vec![Value::from(0), Value::from(4), Value::from(7)])),
        ("signal_dir", Value::Array(vec![
            floats(&[0.6, 0.8, 0.0]), floats(&[0.0, -1.0, 0.0]), floats(&[0.28, 0.0, -0.96]),
        ])),
        ("signal_strength", floats(&[-40.5, -52.25, -61.0])),
        ("turbidity", Value::from(0.5)),
    ];
    let msg = Value::Map(vec![
        (Value::from("v"), Value::from(1)),
        (Value::from("id"), Value::from(3)),
        (Value::from("tick"), Value::from(123456)),
        (Value::from("time"), Value::from(1234.56)),
        (Value::from("sensors"), Value::Map(sensors.into_iter().map(|(k, v)| (Value::from(k), v)).collect())),
    ]);
    let mut out = Vec::new();
    rmpv::encode::write_value(&mut out, &msg).unwrap();
    out
}

/// Median ns per call of `f` over 15 rounds of `n` calls.
fn time(n: u32, mut f: impl FnMut()) -> f64 {
    let mut rounds: Vec<f64> = (0..15)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_nanos() as f64 / f64::from(n)
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    rounds[rounds.len() / 2]
}

fn main() {
    let data = supporter_sense();
    assert_eq!(decode_sense(&data).unwrap().0, decode::<Sense>(&data).unwrap());
    let n = 20_000;
    let general = time(n, || {
        black_box(decode::<Sense>(black_box(&data)).unwrap());
    });
    let direct = time(n, || {
        black_box(decode_sense(black_box(&data)).unwrap());
    });
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load = load.split_whitespace().next().unwrap_or("?");
    println!("sense of {} bytes (a Supporter's full suite, 3 emitters, 5 beams, 1 unknown key)", data.len());
    println!("  general decoder (value tree, checks, serde): {general:8.0} ns");
    println!("  decode_sense (markers straight into Sense): {direct:8.0} ns");
    println!("  direct / general: {:.2}x faster; at 1000 agents {:.2} ms of each cycle saved", general / direct, (general - direct) * 1000.0 / 1e6);
    println!("  load average {load} (2 cores, shared: figures under load move with it)");
}
