//! The world's message loop in Rust: `shoal.world.runtime._native`, a Python extension (PyO3).
//!
//! The world's model, sensors, packing of the sense messages and step stay in Python and numba;
//! this module only carries bytes. zenoh-python costs ~2-3 µs of the world's thread per put and
//! ~1 µs per act taken off its channel (docs/runtime.md, Performance), so at 1000 agents the
//! message loop alone was ~4 ms of a cycle. [`WorldLink`] does it natively:
//!
//! - [`WorldLink::put_senses`] puts every `sense/<id>` of a tick in one call, from the packed
//!   buffer the numba writer fills (`world/runtime/sense_writer.py`) and its offsets, with the
//!   GIL released: the same bytes, on the same keys, with the same encoding and congestion
//!   control as the Python path's declared publishers;
//! - [`WorldLink::put`] puts `world/state`, `world/clock` and `world/events`, so that every
//!   per-tick stream leaves on the one link in the order the world puts them;
//! - with `acts` (what the world asks for), an `act/*` subscriber appends each act to one buffer
//!   (payloads, offsets, the agent id read from the key), which [`WorldLink::take_acts`] hands
//!   over in one call; the world's batch reader (`world/runtime/act_wire.py`) and its general
//!   path then take them exactly as the Python path's (so every rejection, reply and counter is
//!   the same).
//!
//! It opens a Zenoh session of its own (a second copy of Zenoh cannot share zenoh-python's), and
//! that session is the world's *front*: opened from the world's own configuration (pinned id,
//! endpoints, credentials, TLS, access control, scouting; `shoal.world.runtime.native` derives
//! it), so the agents, the router and the analyzer connect to it and the senses and acts go
//! straight between it and them. The world's Python session is its client over a private
//! loopback listener (or, when the world is itself a Zenoh client, a second client of the same
//! hub), carrying the low-rate traffic: joins, ctl, liveliness, error replies. Keys are
//! declared once and put with `session.put`, not with declared publishers: in a client (the hub
//! layout) a publisher filters by the subscriptions the router has announced, and a freshly
//! joined agent's `sense/<id>` subscription could then still be on its way when the world puts
//! that agent's first sense. [`WorldLink::admin`] reads the session's own admin space, where the
//! ports the kernel gave its port-0 listeners show.

use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample};
use zenoh::{Config, Session, Wait};

const ENCODING: &str = "application/msgpack";
/// Acts held before the subscriber waits for the world to drain them (as the Python path's
/// `FifoChannel(ACT_QUEUE)` does: back-pressure, never a silent drop).
const QUEUE_LIMIT: usize = 1 << 16;

/// The acts received since the last drain: payloads back to back, and per act its end offset,
/// its agent id (-1: the key is not `act/<id>` of an agent of this world) and, for those, the key.
#[derive(Default)]
struct Batch {
    data: Vec<u8>,
    ends: Vec<i64>,
    ids: Vec<i64>,
    odd: Vec<(usize, String)>,
    woken: bool,
    /// The world's thread is blocked in [`Inbox::take`]: only then is an arrival signalled (a
    /// condvar's notify is a futex call even with nobody waiting, once per act otherwise, and
    /// each woke the world's thread for a batch of one)
    waiting: bool,
}

struct Inbox {
    batch: Mutex<Batch>,
    arrived: Condvar,
    drained: Condvar,
    prefix: String,
    wake_key: String,
    n_agents: i64,
}

impl Inbox {
    /// The id of a key `<prefix><id>`: decimal digits without leading zeros, below the agent
    /// count (`shoal.protocol.keys.parse_id`'s rule); -1 for any other key.
    fn agent_id(&self, key: &str) -> i64 {
        let Some(tail) = key.strip_prefix(self.prefix.as_str()) else { return -1 };
        let digits = tail.as_bytes();
        if digits.is_empty() || digits.len() > 10 || !digits.iter().all(u8::is_ascii_digit) {
            return -1;
        }
        if digits.len() > 1 && digits[0] == b'0' {
            return -1;
        }
        match tail.parse::<i64>() {
            Ok(id) if id < self.n_agents => id,
            _ => -1,
        }
    }

    fn receive(&self, sample: &Sample) {
        let key = sample.key_expr().as_str();
        if key == self.wake_key {
            return;
        }
        let id = self.agent_id(key);
        let payload = sample.payload().to_bytes();
        let mut batch = self.batch.lock().unwrap();
        while batch.ids.len() >= QUEUE_LIMIT {
            batch = self.drained.wait(batch).unwrap();
        }
        batch.data.extend_from_slice(&payload);
        let end = batch.data.len() as i64;
        batch.ends.push(end);
        if id < 0 {
            let index = batch.ids.len();
            batch.odd.push((index, key.to_string()));
        }
        batch.ids.push(id);
        let waiting = std::mem::replace(&mut batch.waiting, false);
        drop(batch);
        if waiting {
            self.arrived.notify_one();
        }
    }
}

/// What [`WorldLink::take_acts`] hands over: payloads, end offsets and ids (int64, native
/// endian), and (index, key) of each act whose key names no agent.
type Acts = (Vec<u8>, Vec<i64>, Vec<i64>, Vec<(usize, String)>);

/// The world's per-tick puts and its act intake, on a Zenoh client session of its own.
///
/// Frozen (every method takes `&self`): a death or a stop calls [`WorldLink::wake`] from another
/// thread while the world's thread waits in [`WorldLink::take_acts`].
#[pyclass(module = "shoal.world.runtime._native", frozen)]
pub struct WorldLink {
    session: Session,
    senses: Vec<KeyExpr<'static>>,
    named: Vec<KeyExpr<'static>>,
    inbox: Arc<Inbox>,
    subscriber: Mutex<Option<Subscriber<()>>>,
    takes_acts: bool,
    _act_keys: Vec<KeyExpr<'static>>,
    encoding: Encoding,
}

fn zerr(what: &'static str) -> impl Fn(zenoh::Error) -> PyErr {
    move |e| PyRuntimeError::new_err(format!("native world link: {what}: {e}"))
}

fn ints(py: Python<'_>, name: &str, array: &Bound<'_, PyAny>) -> PyResult<Vec<i64>> {
    let buffer = PyBuffer::<i64>::get(array)
        .map_err(|e| PyValueError::new_err(format!("{name}: expected an int64 array: {e}")))?;
    buffer.to_vec(py)
}

fn bytes_of<'a>(buffer: &'a PyBuffer<u8>) -> PyResult<&'a [u8]> {
    if !buffer.is_c_contiguous() {
        return Err(PyValueError::new_err("buffer: expected a contiguous uint8 array"));
    }
    // SAFETY: the view is held (and the exporter's memory with it) for as long as `buffer`
    // lives, it is contiguous, and it is only read
    Ok(unsafe { std::slice::from_raw_parts(buffer.buf_ptr() as *const u8, buffer.len_bytes()) })
}

#[pymethods]
impl WorldLink {
    /// Open the client session from `config_json` (a whole Zenoh configuration as JSON), declare
    /// `<root>/sense/<id>` for ids 0..n_agents and the `named` keys (put by index with
    /// [`WorldLink::put`]), and with `acts` subscribe to `<root>/act/*`, ignoring `wake_key`.
    #[new]
    #[pyo3(signature = (config_json, root, n_agents, named, wake_key, acts = false))]
    fn new(py: Python<'_>, config_json: &str, root: &str, n_agents: usize, named: Vec<String>,
           wake_key: String, acts: bool) -> PyResult<Self> {
        let config = Config::from_json5(config_json)
            .map_err(|e| PyValueError::new_err(format!("native world link: config: {e}")))?;
        let root = root.to_string();
        py.detach(move || {
            let session = zenoh::open(config).wait().map_err(zerr("open session"))?;
            let declare = |key: String| session.declare_keyexpr(key).wait();
            let senses = (0..n_agents)
                .map(|i| declare(format!("{root}/sense/{i}")))
                .collect::<Result<Vec<_>, _>>()
                .map_err(zerr("declare sense keys"))?;
            let named = named.into_iter().map(declare).collect::<Result<Vec<_>, _>>()
                .map_err(zerr("declare keys"))?;
            let inbox = Arc::new(Inbox {
                batch: Mutex::new(Batch::default()),
                arrived: Condvar::new(),
                drained: Condvar::new(),
                prefix: format!("{root}/act/"),
                wake_key,
                n_agents: n_agents as i64,
            });
            // with the acts, their keys too: an act reaching this client then finds its route
            // cached on its own key's resource instead of a walk over the N sense keys
            let act_keys = if acts {
                (0..n_agents)
                    .map(|i| declare(format!("{root}/act/{i}")))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(zerr("declare act keys"))?
            } else {
                Vec::new()
            };
            let sink = inbox.clone();
            let subscriber = if acts {
                Some(session
                    .declare_subscriber(format!("{root}/act/*"))
                    .callback(move |sample: Sample| sink.receive(&sample))
                    .wait()
                    .map_err(zerr("declare act subscriber"))?)
            } else {
                None
            };
            Ok(WorldLink {
                session,
                senses,
                named,
                inbox,
                subscriber: Mutex::new(subscriber),
                takes_acts: acts,
                _act_keys: act_keys,
                encoding: Encoding::from(ENCODING),
            })
        })
    }

    /// Put message k of `buffer` (bytes `bounds[k]..bounds[k+1]`) on `sense/<ids[k]>`, in order,
    /// with the GIL released; reliable, congestion control BLOCK (protocol/SPEC.md §3). A
    /// negative `ids[k]` skips message k: that agent's sense goes in its host's bundle
    /// ([`WorldLink::put_parts`], SPEC §4.16).
    ///
    /// The span of the messages put is copied once and each message put as a slice of that copy
    /// (a host's agents whose senses went in its bundle are skipped, and not copied). The puts go to
    /// remote subscribers only: nothing in this session subscribes to `sense/*`, and a local
    /// destination would match every put against the session's own subscribers first.
    fn put_senses(&self, py: Python<'_>, buffer: &Bound<'_, PyAny>, bounds: &Bound<'_, PyAny>,
                  ids: &Bound<'_, PyAny>) -> PyResult<usize> {
        let view = PyBuffer::<u8>::get(buffer)?;
        let data = bytes_of(&view)?;
        let bounds = ints(py, "bounds", bounds)?;
        let ids = ints(py, "ids", ids)?;
        if bounds.len() != ids.len() + 1 {
            return Err(PyValueError::new_err(format!(
                "put_senses: {} bounds for {} messages (expected one more)", bounds.len(),
                ids.len())));
        }
        for k in 0..ids.len() {
            let (lo, hi) = (bounds[k], bounds[k + 1]);
            if lo < 0 || hi < lo || hi as usize > data.len() {
                return Err(PyValueError::new_err(format!(
                    "put_senses: message {k} spans {lo}..{hi} of a {}-byte buffer", data.len())));
            }
            if ids[k] >= self.senses.len() as i64 {
                return Err(PyValueError::new_err(format!(
                    "put_senses: no agent {} (ids are 0..{})", ids[k], self.senses.len())));
            }
        }
        let session = self.session()?;
        let put: Vec<usize> = (0..ids.len()).filter(|&k| ids[k] >= 0).collect();
        let (Some(&first), Some(&last)) = (put.first(), put.last()) else { return Ok(0) };
        let base = bounds[first] as usize;
        py.detach(|| {
            let span = bytes::Bytes::copy_from_slice(&data[base..bounds[last + 1] as usize]);
            for &k in &put {
                let id = ids[k];
                let message = span.slice(bounds[k] as usize - base..bounds[k + 1] as usize - base);
                session
                    .put(&self.senses[id as usize], message)
                    .encoding(self.encoding.clone())
                    .congestion_control(CongestionControl::Block)
                    .allowed_destination(Locality::Remote)
                    .wait()
                    .map_err(zerr("put sense"))?;
            }
            Ok(put.len())
        })
    }

    /// Put `data` on the `index`-th of the `named` keys (reliable, BLOCK).
    fn put(&self, py: Python<'_>, index: usize, data: &[u8]) -> PyResult<()> {
        let key = self.named.get(index).ok_or_else(|| {
            PyValueError::new_err(format!("put: no key {index} (0..{})", self.named.len()))
        })?;
        let session = self.session()?;
        let message = data.to_vec();
        py.detach(|| {
            session
                .put(key, message)
                .encoding(self.encoding.clone())
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zerr("put"))
        })
    }

    /// Put `header` followed by the bytes of `data` (a contiguous uint8 array) on `key`,
    /// reliable, BLOCK: a host's `senses/<bundle>` (SPEC §4.16), whose senses are copied once,
    /// straight from the packed buffer. Not a declared key: the bundles come and go with the
    /// joins, and one put a tick per host is not worth a declaration.
    fn put_parts(&self, py: Python<'_>, key: &str, header: &[u8], data: &Bound<'_, PyAny>)
                 -> PyResult<()> {
        let key = KeyExpr::try_from(key.to_string())
            .map_err(|e| PyValueError::new_err(format!("put_parts: {key:?}: {e}")))?;
        let view = PyBuffer::<u8>::get(data)?;
        let data = bytes_of(&view)?;
        let session = self.session()?;
        let mut whole = Vec::with_capacity(header.len() + data.len());
        whole.extend_from_slice(header);
        whole.extend_from_slice(data);
        let message = bytes::Bytes::from(whole);
        py.detach(|| {
            session
                .put(key, message)
                .encoding(self.encoding.clone())
                .congestion_control(CongestionControl::Block)
                .allowed_destination(Locality::Remote)
                .wait()
                .map_err(zerr("put bundle"))
        })
    }

    /// Every act received since the last call, or None if none came within `timeout` seconds
    /// (the first `spin` of them polling, yielding the core, then blocked), or a
    /// [`WorldLink::wake`] ended the wait. The GIL is released while waiting.
    ///
    /// Returns `(payloads, ends, ids, odd)`: `payloads` back to back as bytes, `ends` and `ids`
    /// as int64 bytes (message k ends at `ends[k]`; `ids[k]` -1 when its key names no agent
    /// of this world) and `odd` the `(k, key)` of those.
    fn take_acts<'py>(&self, py: Python<'py>, timeout: f64, spin: f64)
                      -> PyResult<Option<Bound<'py, PyAny>>> {
        let inbox = self.inbox.clone();
        let taken: Option<Acts> = py.detach(move || inbox.take(timeout, spin));
        let Some((data, ends, ids, odd)) = taken else { return Ok(None) };
        let as_bytes = |v: &[i64]| v.iter().flat_map(|x| x.to_ne_bytes()).collect::<Vec<u8>>();
        let out = (PyBytes::new(py, &data), PyBytes::new(py, &as_bytes(&ends)),
                   PyBytes::new(py, &as_bytes(&ids)), odd);
        Ok(Some(out.into_pyobject(py)?.into_any()))
    }

    /// This session's own admin-space entry (`@/<zid>/<whatami>`, JSON: its Zenoh id, mode and
    /// the locators it listens on, with the ports the kernel gave), or None when its admin space
    /// is off. The world reads the ports its front session bound from it (`net.bound_endpoints`'
    /// rule), as zenoh-python's session would from its own.
    fn admin(&self, py: Python<'_>) -> PyResult<Option<String>> {
        let session = self.session()?;
        py.detach(|| {
            let key = format!("@/{}/*", session.zid());
            let replies = session.get(key).timeout(Duration::from_secs(2)).wait()
                .map_err(zerr("admin query"))?;
            while let Ok(reply) = replies.recv() {
                if let Ok(sample) = reply.result() {
                    let text = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                    if text.contains("\"locators\"") {
                        return Ok(Some(text));
                    }
                }
            }
            Ok(None)
        })
    }

    /// This session's Zenoh id (the one peers see: the world's).
    #[getter]
    fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// Whether this link collects the acts (opened with `acts`).
    #[getter]
    fn takes_acts(&self) -> bool {
        self.takes_acts
    }

    /// End a blocked [`WorldLink::take_acts`] now (a death, a stop, the deadline).
    fn wake(&self) {
        let mut batch = self.inbox.batch.lock().unwrap();
        batch.woken = true;
        drop(batch);
        self.inbox.arrived.notify_all();
    }

    /// Undeclare the subscriber and close the session (idempotent).
    fn close(&self, py: Python<'_>) -> PyResult<()> {
        let subscriber = self.subscriber.lock().unwrap().take();
        // a subscriber callback blocked on a full queue is let go first
        *self.inbox.batch.lock().unwrap() = Batch::default();
        self.inbox.drained.notify_all();
        py.detach(move || {
            if let Some(subscriber) = subscriber {
                subscriber.undeclare().wait().map_err(zerr("undeclare act subscriber"))?;
            }
            if !self.session.is_closed() {
                self.session.close().wait().map_err(zerr("close session"))?;
            }
            Ok(())
        })
    }
}

impl WorldLink {
    fn session(&self) -> PyResult<&Session> {
        if self.session.is_closed() {
            return Err(PyRuntimeError::new_err("native world link: closed"));
        }
        Ok(&self.session)
    }
}

impl Inbox {
    fn take(&self, timeout: f64, spin: f64) -> Option<Acts> {
        let start = Instant::now();
        let deadline = start + Duration::from_secs_f64(timeout.max(0.0));
        let spin_until = start + Duration::from_secs_f64(spin.clamp(0.0, timeout.max(0.0)));
        let mut batch = self.batch.lock().unwrap();
        loop {
            if !batch.ids.is_empty() {
                let taken = std::mem::take(&mut *batch);
                drop(batch);
                self.drained.notify_all();
                return Some((taken.data, taken.ends, taken.ids, taken.odd));
            }
            if batch.woken {
                batch.woken = false;
                return None;
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            if now < spin_until {
                drop(batch);
                std::thread::yield_now();
                batch = self.batch.lock().unwrap();
            } else {
                batch.waiting = true;
                batch = self.arrived.wait_timeout(batch, deadline - now).unwrap().0;
                batch.waiting = false;
            }
        }
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<WorldLink>()?;
    Ok(())
}
