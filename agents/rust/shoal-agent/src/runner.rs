//! Run behaviours as agents on the bus: join, declare, sense → behaviour → act.
//!
//! One [`Host`] runs K agents in one process over one Zenoh session; each keeps its own identity
//! on the bus (protocol/SPEC.md §5.1): its own join, its own declared `act/<id>` publisher and
//! its own `alive/<id>` token. The steps, as the Python SDK (`agents/python/runner.py`):
//!
//! 1. join: `get world/join {v, kind, id?, lang: "rust"}` for every agent at once, retried every
//!    0.2 s until a reply arrives or `join_timeout` passes; a refusal stops with its reason.
//!    Each get waits for its reply until then ([`JOIN_QUERY_TIMEOUT`] at least): a world
//!    answering 1000 joins on a loaded machine takes seconds (a retry of a join the world did
//!    take, its reply lost, is answered again: the slot has no token yet). While no world is
//!    reachable (every get of a round came back at once, empty) the next round's gets wait only
//!    [`JOIN_QUERY_TIMEOUT`]: Zenoh keeps a timer task per get for its whole timeout, even
//!    after the get ended, so a host of many agents retrying for minutes grew by a timer per
//!    agent per retry (hundreds of MB);
//! 2. declare the `act/<id>` publishers (BLOCK; DROP in realtime), subscribe to the agents'
//!    senses, errors and delivered frames — per agent for one agent, else one `sense/*`,
//!    `error/*` and `rx/*` subscription for the whole host with each agent's own keys declared
//!    beside them ([`Host::declare_agent_keys`]: without them every sample's route was
//!    recomputed) — *then* declare the tokens, so that no sense after a token is missed. A host
//!    of several agents asks in its joins for their senses bundled (SPEC §4.16: `bundle`, its
//!    Zenoh id); when the world grants it, the host subscribes to its one `senses/<bundle>`
//!    instead of the senses' keys, and reads each sense of a bundle as if it had come alone;
//! 3. every sense runs its agent's behaviour on the host's thread (Zenoh's callbacks only hand
//!    the payload over); a burst of senses is handled in one go and its acts put together
//!    after it (a put into an idle Zenoh pipeline wakes its sending thread each time). A
//!    lockstep tick's bundle of at least [`TWO_THREADS_FROM`] senses with nothing to order
//!    them against runs in two threads, each putting its half's acts (`--threads 2`, the
//!    default: the world leaves a core idle while it waits for them);
//! 4. stop on SIGINT/SIGTERM, when the world's liveliness token `world/alive` is gone
//!    ([`WorldWatch`]: the world stopped or was killed; a world that hangs or is cut off is
//!    waited for, its next tick taken as it is when it returns, and a slot it does not bring
//!    back joined again by id: [`Host::follow_outage`], SPEC §5.1), or when the
//!    launcher that started the process is gone; a host that never saw the token asks
//!    `world/ctl` after [`IDLE_CHECK`] without senses. A `stop` event on `world/events` does
//!    not stop it (anyone can put one): it only skips the grace period once the token is gone.
//!    Tokens are undeclared first, so the world marks the agents dead at once.
//!
//! What it reads is checked (§6.1): a sense, clock, error or rx that does not decode (a foreign
//! `v` included: anyone can put one), names another id, or whose tick the world's clock does not
//! allow (after the agent's last one, at most [`SENSE_AHEAD`] past `world/clock`, and the next
//! one unless the clock shows the agent fell behind) is dropped and counted, the first few
//! reasons printed and the counts printed at exit; it never reaches the behaviour. The clock
//! itself is followed by a [`TickFollower`] (a forged far tick is refused).

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rmpv::Value;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use crate::behaviour::{Action, AgentInfo, Behaviour, Reading};
use crate::protocol::{
    decode, decode_sense, encode, Clock, CtlReply, CtlRequest, ErrorMsg, Eval, Events, JoinReply,
    bundle_parts, JoinRequest, Map, RxMsg, TickFollower, TxMsg,
};
use crate::watch::WorldWatch;

pub const ENCODING: &str = "application/msgpack";
pub const JOIN_RETRY: Duration = Duration::from_millis(200);
/// The shortest wait of one join query for its reply (a get with no world returns at once).
pub const JOIN_QUERY_TIMEOUT: Duration = Duration::from_secs(2);
/// Wall time without any sense after which a host that never saw the world's token asks
/// `world/ctl` whether the world is gone.
pub const IDLE_CHECK: Duration = Duration::from_secs(2);
/// A sense may be at most this many ticks past the world's latest clock: the world puts
/// `sense/<id>` of tick t after `world/clock` of t-1 on the same link, so a forged sense of a
/// later tick is refused (SPEC §6.1).
pub const SENSE_AHEAD: i64 = 1;
/// The largest jump of `world/clock` taken from one message (longer: three in a row).
pub const CLOCK_STEP: i64 = 8;
/// Received frames an agent holds for its next sense; more are dropped (counted).
pub const INBOX_LIMIT: usize = 4096;
/// Seconds without a sense after the world's return before a slot is joined again by id (the
/// world revives a slot it kept within a cycle of seeing the token again).
pub const REJOIN_AFTER: Duration = Duration::from_secs(2);
const REJOIN_TIMEOUT: Duration = Duration::from_secs(5);
const POLL: Duration = Duration::from_millis(250);

/// A host's view of the world's outages (the Rust twin of `agents/python/rejoin.py`).
#[derive(Default)]
struct Outage {
    /// The watch's count of the world's returns, as last acted on.
    returns: u64,
    back_at: Option<Instant>,
    /// Each slot's last tick when the world came back (unchanged since: unserved).
    ticks_at_back: Vec<i64>,
    noted_loss: bool,
}
const REPORTED: u64 = 3;

static SIGNALLED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: i32) {
    SIGNALLED.store(true, Ordering::SeqCst);
}

extern "C" {
    fn signal(signum: i32, handler: extern "C" fn(i32)) -> usize;
}

/// Stop cleanly on SIGINT and SIGTERM (tokens undeclared first) instead of dying mid-put.
pub fn stop_on_signals() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        signal(2, on_signal);
        signal(15, on_signal);
    }
}

/// One agent to host: its kind, the slot asked for (None: the first free one), its behaviour
/// and the `--params` merged over the scenario's.
pub struct AgentSpec {
    pub kind: String,
    pub id: Option<i64>,
    pub behaviour: Box<dyn Behaviour>,
    pub params: Map<Value>,
}

/// How the host runs.
#[derive(Debug, Clone)]
pub struct HostOptions {
    pub sim: String,
    pub join_timeout: Duration,
    /// Simulated seconds between `eval/<id>` reports (0: none).
    pub eval_interval: f64,
    pub quiet: bool,
    /// Subscribe once per stream for the whole host (`sense/*`, ...: `Some(true)`) or to each
    /// hosted agent's own keys (`Some(false)`); None: own keys up to [`SHARED_ABOVE`] agents.
    /// A wildcard brings the host every agent's samples, other hosts' too, and `--secure`
    /// refuses it (an agent may subscribe only its own keys).
    pub shared: Option<bool>,
    /// Ask for the hosted agents' senses in one bundle a tick (SPEC §4.16: `Some(true)`) or
    /// not; None: when hosting more than one agent. A world that declines (a secured one)
    /// sends them on `sense/<id>` as usual.
    pub bundle: Option<bool>,
    /// Threads for the behaviours: 2 runs a lockstep tick's bundled senses in two
    /// ([`Host::senses_in_two`]), 1 all on the host's thread.
    pub threads: u8,
}

/// What the Zenoh callbacks hand to the host's thread: the payload itself (reference-counted,
/// not copied: a copy per sample was a malloc and a free per agent per tick).
enum Inbound {
    Sense(usize, ZBytes),
    /// A `senses/<bundle>` message: several agents' senses, unpacked on the host's thread.
    Senses(ZBytes),
    /// One sense of an unpacked bundle: the slot, which bundle of the burst, its byte range.
    Part(usize, usize, usize, usize),
    Error(usize, ZBytes),
    Rx(usize, ZBytes),
    Clock(ZBytes),
    Events(ZBytes),
}

struct Slot {
    info: AgentInfo,
    behaviour: Box<dyn Behaviour>,
    act: Publisher<'static>,
    tx: Option<Publisher<'static>>,
    eval: Option<Publisher<'static>>,
    last_tick: i64,
    frame: i64,
    next_eval: f64,
    inbox: Vec<RxMsg>,
    errors: u64,
    eval_due: bool,
}

/// Hosts of more agents subscribe through wildcards by default (`--subscriptions auto`).
///
/// Zenoh (1.10) propagates every declared subscription to every other process it routes for,
/// checking it against their declarations: with the 30,000 per-agent subscriptions of four
/// hosts of 2500, the world spent minutes at 90 % of its CPU in that work before the first
/// tick (docs/runtime.md, Scale). A host that large belongs to a swarm of thousands, where
/// three wildcards, with the other hosts' keys declared as they arrive
/// ([`Host::declare_strays`]), cost less than receiving every sense.
pub const SHARED_ABOVE: usize = 1000;

/// K agents in one process: [`Host::join`], then [`Host::run`] until stopped.
pub struct Host {
    session: Session,
    options: HostOptions,
    prefix: String,
    slots: Vec<Slot>,
    tokens: Vec<LivelinessToken>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    /// The hosted agents' own inbound keys, declared ([`Host::declare_agent_keys`]).
    keys: Vec<KeyExpr<'static>>,
    /// Shared subscriptions: other hosts' keys seen on the wildcards, and those not declared yet.
    strays: Arc<Mutex<Strays>>,
    /// The ids the joins asked for (named in messages before the slots exist).
    asked: Vec<i64>,
    /// The bundle name the joins asked for (None: no bundle asked), and whether the world
    /// granted it to every agent, to some, to none.
    bundle: Option<String>,
    granted: Granted,
    /// The slot of each hosted agent id.
    by_id: HashMap<i64, usize>,
    inbound: Option<Receiver<Inbound>>,
    stop: Arc<AtomicBool>,
    launcher: Option<u32>,
    failure: Option<String>,
    /// The world's tick, from `world/clock` (started at the join replies' tick).
    clock: Option<TickFollower>,
    watch: Option<WorldWatch>,
    /// The world's outages as this host follows them (SPEC §5.1).
    outage: Outage,
    /// Bad inbound messages dropped, per stream.
    pub dropped: Vec<(&'static str, u64)>,
    pub senses: u64,
}

/// Whether the world granted the bundle the joins asked for: to some agent, to every one.
#[derive(Default, Clone, Copy)]
struct Granted {
    some: bool,
    all: bool,
}

/// The keys of agents other hosts hold, as a shared host's wildcards bring them.
#[derive(Default)]
struct Strays {
    seen: HashSet<String>,
    pending: Vec<String>,
}

impl Strays {
    fn note(&mut self, key: &str) {
        if !self.seen.contains(key) {
            self.seen.insert(key.to_string());
            self.pending.push(key.to_string());
        }
    }
}

fn zerr(what: &str) -> impl Fn(zenoh::Error) -> String + '_ {
    move |e| format!("{what}: {e}")
}

impl Host {
    pub fn new(session: Session, options: HostOptions) -> Result<Host, String> {
        crate::net::check_sim_name(&options.sim)?;
        let launcher = std::env::var("SHOAL_LAUNCHER_PID").ok().and_then(|s| s.parse().ok());
        Ok(Host {
            prefix: format!("shoal/{}", options.sim),
            session,
            options,
            slots: Vec::new(),
            tokens: Vec::new(),
            subscribers: Vec::new(),
            keys: Vec::new(),
            strays: Arc::default(),
            asked: Vec::new(),
            bundle: None,
            granted: Granted::default(),
            by_id: HashMap::new(),
            inbound: None,
            stop: Arc::new(AtomicBool::new(false)),
            launcher,
            failure: None,
            clock: None,
            watch: None,
            outage: Outage::default(),
            dropped: Vec::new(),
            senses: 0,
        })
    }

    /// True when started by a launcher (`SHOAL_LAUNCHER_PID`) that is no longer our parent.
    pub fn orphaned(&self) -> bool {
        self.launcher.is_some_and(|pid| std::os::unix::process::parent_id() != pid)
    }

    fn stopping(&self) -> bool {
        SIGNALLED.load(Ordering::SeqCst) || self.stop.load(Ordering::SeqCst)
    }

    /// Join every agent (all queries in flight at once), set the behaviours up and declare
    /// everything. Returns the join infos; an empty list when asked to stop while waiting.
    pub fn join(&mut self, specs: Vec<AgentSpec>) -> Result<Vec<AgentInfo>, String> {
        if specs.is_empty() {
            return Err("no agents to host".into());
        }
        self.asked = specs.iter().filter_map(|s| s.id).collect();
        if self.options.bundle.unwrap_or(specs.len() > 1) {
            self.bundle = Some(self.session.zid().to_string());
        }
        let asks: Vec<(String, Option<i64>)> = specs.iter().map(|s| (s.kind.clone(), s.id)).collect();
        let replies = self.join_replies(&asks)?;
        if replies.is_empty() {
            return Ok(Vec::new());
        }
        let start = replies.iter().filter_map(|r| r.tick).max();
        let bundled = replies.iter().filter(|r| r.bundle.is_some() && r.bundle == self.bundle).count();
        self.granted = Granted { some: bundled > 0, all: bundled == replies.len() };
        self.clock = Some(TickFollower::new(CLOCK_STEP, start));
        let mut infos = Vec::new();
        for (spec, reply) in specs.into_iter().zip(replies) {
            let info = AgentInfo::from_reply(&reply, &spec.params);
            let mut behaviour = spec.behaviour;
            behaviour
                .setup(&info)
                .map_err(|e| format!("agent {} ({}): {e}", info.id, info.kind))?;
            let key = format!("{}/act/{}", self.prefix, info.id);
            let congestion = if info.mode == "realtime" {
                CongestionControl::Drop
            } else {
                CongestionControl::Block
            };
            let act = self
                .session
                .declare_publisher(key)
                .encoding(Encoding::from(ENCODING))
                .congestion_control(congestion)
                .wait()
                .map_err(zerr("declare act publisher"))?;
            infos.push(info.clone());
            self.slots.push(Slot {
                last_tick: -1,
                info,
                behaviour,
                act,
                tx: None,
                eval: None,
                frame: 0,
                next_eval: 0.0,
                inbox: Vec::new(),
                errors: 0,
                eval_due: false,
            });
        }
        self.by_id = self.slots.iter().enumerate().map(|(i, s)| (s.info.id, i)).collect();
        self.declare()?;
        Ok(infos)
    }

    /// The join reply of each `(kind, id)` asked for, in order (empty: asked to stop).
    fn join_replies(&mut self, specs: &[(String, Option<i64>)]) -> Result<Vec<JoinReply>, String> {
        let key = format!("{}/world/join", self.prefix);
        let deadline = Instant::now() + self.options.join_timeout;
        let mut replies: Vec<Option<JoinReply>> = vec![None; specs.len()];
        let mut refusal = String::new();
        let mut no_world = false; // the last round came back at once with nothing
        loop {
            let mut handlers = Vec::new();
            let round = Instant::now();
            let mut heard = false;
            let wait = if no_world {
                JOIN_QUERY_TIMEOUT
            } else {
                deadline.saturating_duration_since(round).max(JOIN_QUERY_TIMEOUT)
            };
            for (i, (kind, id)) in specs.iter().enumerate().filter(|(i, _)| replies[*i].is_none()) {
                let request = JoinRequest {
                    v: 1,
                    kind: kind.clone(),
                    id: *id,
                    lang: Some("rust".into()),
                    bundle: self.bundle.clone(),
                };
                let handler = self
                    .session
                    .get(&key)
                    .payload(encode(&request))
                    .encoding(Encoding::from(ENCODING))
                    .timeout(wait)
                    .wait()
                    .map_err(zerr("join query"))?;
                handlers.push((i, handler));
            }
            for (i, handler) in handlers {
                while let Ok(reply) = handler.recv() {
                    heard = true;
                    let Ok(sample) = reply.result() else { continue };
                    let data = sample.payload().to_bytes();
                    let checked = decode::<JoinReply>(&data).map_err(|e| e.to_string()).and_then(|r| {
                        join_reply_problem(&r, specs[i].1, &specs[i].0, &self.options.sim).map_or(Ok(r), Err)
                    });
                    let reply = match checked {
                        Ok(reply) => reply,
                        Err(reason) => {
                            // A forged or stray answer (any peer may answer a query): dropped and
                            // counted as the Python SDK does; the world's own answer may follow.
                            self.drop("join_reply", &reason);
                            refusal = reason.chars().take(300).collect();
                            continue;
                        }
                    };
                    if !reply.ok {
                        let (kind, id) = &specs[i];
                        let who = id.map_or("an agent".to_string(), |id| format!("agent {id}"));
                        return Err(format!(
                            "{who} of kind {:?}: the world refused the join: {}",
                            kind,
                            reply.error.unwrap_or_else(|| "no reason given".into())
                        ));
                    }
                    replies[i] = Some(reply);
                    break;
                }
            }
            let missing = replies.iter().filter(|r| r.is_none()).count();
            if missing == 0 {
                return Ok(replies.into_iter().flatten().collect());
            }
            if self.stopping() || self.orphaned() {
                return Ok(Vec::new());
            }
            if Instant::now() >= deadline {
                let within = format!(
                    "on {key} within {:?} ({missing} of {} agents not joined)",
                    self.options.join_timeout,
                    specs.len()
                );
                let refused = self.dropped.iter().find(|(k, _)| *k == "join_reply").map_or(0, |e| e.1);
                return Err(if refused > 0 {
                    format!("no valid join reply {within}: {refused} replies were refused as not the answer to these joins, the last: {refusal}")
                } else {
                    format!("no world answered {within}; is `shoal world` running with the same --sim and endpoints?")
                });
            }
            no_world = !heard && round.elapsed() < JOIN_QUERY_TIMEOUT / 2;
            std::thread::sleep(JOIN_RETRY);
        }
    }

    /// Subscriptions (each agent's own keys, or one wildcard per stream), then the tokens.
    fn declare(&mut self) -> Result<(), String> {
        let (sender, receiver) = mpsc::channel::<Inbound>();
        let p = self.prefix.clone();
        let streams = self.streams();
        if let Some(bundle) = self.bundle.clone().filter(|_| self.granted.some) {
            self.subscribe(&format!("{p}/senses/{bundle}"), sender.clone(), |_, data| Some(Inbound::Senses(data)))?;
        }
        if !self.options.shared.unwrap_or(self.slots.len() > SHARED_ABOVE) {
            let ids: Vec<i64> = self.slots.iter().map(|s| s.info.id).collect();
            for (i, id) in ids.into_iter().enumerate() {
                for &(stream, make) in &streams {
                    self.subscribe(&format!("{p}/{stream}/{id}"), sender.clone(), move |_, data| Some(make(i, data)))?;
                }
            }
        } else {
            let index: Arc<HashMap<String, usize>> =
                Arc::new(self.slots.iter().enumerate().map(|(i, s)| (s.info.id.to_string(), i)).collect());
            for &(stream, make) in &streams {
                let (index, strays) = (index.clone(), self.strays.clone());
                self.subscribe(&format!("{p}/{stream}/*"), sender.clone(), move |key, data| {
                    let id = &key[key.rfind('/')? + 1..];
                    let held = index.get(id).map(|i| make(*i, data));
                    if held.is_none() {
                        strays.lock().ok()?.note(key);
                    }
                    held
                })?;
            }
            self.declare_agent_keys()?;
            if !self.granted.all {
                self.declare_other_senses()?;
            }
        }
        let watch = WorldWatch::new(&self.session, &p)?;
        let hearing = watch.hearing();
        self.watch = Some(watch);
        self.subscribe(&format!("{p}/world/clock"), sender.clone(), move |_, data| {
            hearing.heard(); // on arrival: how long the world was silent before an outage
            Some(Inbound::Clock(data))
        })?;
        self.subscribe(&format!("{p}/world/events"), sender, |_, data| Some(Inbound::Events(data)))?;
        self.inbound = Some(receiver);
        let liveliness = self.session.liveliness();
        for slot in &self.slots {
            let token = liveliness
                .declare_token(format!("{p}/alive/{}", slot.info.id))
                .wait()
                .map_err(zerr("declare token"))?;
            self.tokens.push(token);
        }
        Ok(())
    }

    /// Declare every hosted agent's own `sense/<id>`, `error/<id>` and `rx/<id>` key in this
    /// session, after the wildcard subscriptions they feed.
    ///
    /// Zenoh caches a sample's route on the routing-table resource of its exact key. Under the
    /// wildcards alone no such resource exists for `sense/<id>`, so every incoming sense had its
    /// route computed afresh by a walk of the session's table, which holds the host's N
    /// `act/<id>` publishers and N `alive/<id>` tokens: O(N) per sense, O(N²) per cycle, the
    /// largest single cost of a large host (docs/runtime.md). With the key declared, the route
    /// is computed once and the sample reaches the wildcard's callback by the declared id.
    /// Nothing goes on the wire: a key declaration is local to this session and its router.
    fn declare_agent_keys(&mut self) -> Result<(), String> {
        let streams = self.streams();
        for slot in &self.slots {
            for (stream, _) in &streams {
                let key = format!("{}/{stream}/{}", self.prefix, slot.info.id);
                let declared = self.session.declare_keyexpr(key).wait().map_err(zerr("declare key"))?;
                self.keys.push(declared);
            }
        }
        Ok(())
    }

    /// Declare every other agent's `sense/<id>` before the world's first tick (the number of
    /// agents from its `world/ctl` status; none declared when it does not answer): a shared
    /// host receives every agent's senses, and the first of each on an undeclared key had its
    /// route walked while the world's queue to the host filled (at 10,000 agents, longer than
    /// Zenoh waits before it closes the link). [`Host::declare_strays`] catches the rest.
    fn declare_other_senses(&mut self) -> Result<(), String> {
        let agents = self.world_status().and_then(|s| s.get("agents").and_then(Value::as_i64));
        let own: HashSet<i64> = self.slots.iter().map(|s| s.info.id).collect();
        let mut strays = self.strays.lock().map_err(|_| "the stray keys' lock".to_string())?;
        for id in (0..agents.unwrap_or(0)).filter(|id| !own.contains(id)) {
            strays.note(&format!("{}/sense/{id}", self.prefix));
        }
        drop(strays);
        self.declare_strays()
    }

    /// Declare the other hosts' keys a shared host's wildcards brought it, as its own are
    /// ([`Host::declare_agent_keys`]): without, each of their samples (most of a cycle's when
    /// the host holds a few of many agents) had its route walked afresh; with, only the first.
    fn declare_strays(&mut self) -> Result<(), String> {
        let pending = match self.strays.lock() {
            Ok(mut strays) if !strays.pending.is_empty() => std::mem::take(&mut strays.pending),
            _ => return Ok(()),
        };
        for key in pending {
            let declared = self.session.declare_keyexpr(key).wait().map_err(zerr("declare key"))?;
            self.keys.push(declared);
        }
        Ok(())
    }

    /// The per-agent streams to subscribe to: all of [`STREAMS`], but the senses only while
    /// some agent's do not come bundled.
    fn streams(&self) -> Vec<(&'static str, Make)> {
        STREAMS.into_iter().filter(|(stream, _)| *stream != "sense" || !self.granted.all).collect()
    }

    fn subscribe(
        &mut self,
        key: &str,
        sender: Sender<Inbound>,
        route: impl Fn(&str, ZBytes) -> Option<Inbound> + Send + Sync + 'static,
    ) -> Result<(), String> {
        let subscriber = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |sample: Sample| {
                if let Some(event) = route(sample.key_expr().as_str(), sample.payload().clone()) {
                    let _ = sender.send(event);
                }
            })
            .wait()
            .map_err(zerr("declare subscriber"))?;
        self.subscribers.push(subscriber);
        Ok(())
    }

    /// Serve senses until stopped: Ok after a clean stop, Err with the reason after a failure.
    pub fn run(&mut self) -> Result<(), String> {
        let Some(inbound) = self.inbound.take() else {
            return Err("run() before join()".into());
        };
        let mut last_sense = Instant::now();
        let mut batch = Vec::new();
        // the links are up (the joins went through them): Zenoh's I/O threads stop preempting
        // the host's thread at every put (crate::iothreads)
        crate::iothreads::batch_zenoh_threads();
        while !self.stopping() {
            if self.orphaned() {
                self.note("the launcher is gone; stopping");
                break;
            }
            match inbound.recv_timeout(POLL) {
                Ok(first) => {
                    batch.push(first);
                    batch.extend(inbound.try_iter().take(1 << 16));
                    let before = self.senses;
                    self.handle(&mut batch)?;
                    self.declare_strays()?;
                    if self.senses > before {
                        last_sense = Instant::now();
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            if self.world_left(&mut last_sense) {
                let said = self.watch.as_ref().map_or("the world is gone", |w| w.farewell());
                self.note(&format!("{said}; stopping"));
                break;
            }
            self.follow_outage();
        }
        if !self.dropped.is_empty() {
            let total: u64 = self.dropped.iter().map(|(_, n)| n).sum();
            let counts: Vec<String> = self.dropped.iter().map(|(k, n)| format!("{k} {n}")).collect();
            self.note(&format!("dropped {total} bad messages ({})", counts.join(", ")));
        }
        match self.failure.take() {
            Some(reason) => Err(reason),
            None => Ok(()),
        }
    }

    /// The world's token is gone (or, never having seen it, `world/ctl` says so after a while
    /// without senses).
    fn world_left(&mut self, last_sense: &mut Instant) -> bool {
        if let Some(watch) = self.watch.as_mut().filter(|w| w.seen()) {
            return watch.gone();
        }
        if last_sense.elapsed() > IDLE_CHECK {
            *last_sense = Instant::now();
            return self.world_gone();
        }
        false
    }

    /// The world's token came back after an outage (its returns counted on Zenoh's thread
    /// before the next clock or sense was handed on): take its next tick as it is.
    fn world_back(&mut self) {
        let returns = self.watch.as_ref().map_or(0, |w| w.returns());
        if returns == self.outage.returns {
            return;
        }
        self.outage.returns = returns;
        if let Some(clock) = self.clock.as_mut() {
            clock.forget();
        }
        self.outage.back_at = Some(Instant::now());
        self.outage.ticks_at_back = self.slots.iter().map(|s| s.last_tick).collect();
        self.outage.noted_loss = false;
        self.note("the world is back; following its clock from the next tick");
    }

    /// While the world is lost, say so once; after its return, join again by id each slot it
    /// did not bring back within [`REJOIN_AFTER`] (SPEC §5.1).
    fn follow_outage(&mut self) {
        let lost = self.watch.as_ref().is_some_and(|w| w.lost());
        if lost && !self.outage.noted_loss {
            self.outage.noted_loss = true;
            let window = self.watch.as_ref().map_or(Duration::ZERO, |w| w.window());
            self.note(&format!(
                "the world fell silent and its token went (it hangs or the link is cut); keeping the slots and waiting up to {} s for it",
                window.as_secs()
            ));
        }
        self.world_back();
        let Some(back) = self.outage.back_at else { return };
        if back.elapsed() < REJOIN_AFTER {
            return;
        }
        self.outage.back_at = None;
        let unserved: Vec<usize> = (0..self.slots.len())
            .filter(|&i| self.outage.ticks_at_back.get(i) == Some(&self.slots[i].last_tick))
            .collect();
        for i in unserved {
            let (kind, id) = (self.slots[i].info.kind.clone(), self.slots[i].info.id);
            let timeout = std::mem::replace(&mut self.options.join_timeout, REJOIN_TIMEOUT);
            let joined = self.join_replies(&[(kind, Some(id))]);
            self.options.join_timeout = timeout;
            match joined {
                Ok(replies) if !replies.is_empty() => {
                    self.slots[i].last_tick = -1; // a join: the next sense is the first one
                    if let Some(clock) = self.clock.as_mut() {
                        clock.forget();
                    }
                    let tick = replies[0].tick.unwrap_or(0);
                    self.note(&format!(
                        "agent {id}: no sense since the world came back; joined slot {id} again by id (world tick {tick})"
                    ));
                }
                Ok(_) => {}
                Err(e) => self.note(&format!(
                    "agent {id}: no sense since the world came back, and joining the slot again failed: {e}"
                )),
            }
        }
    }

    fn note(&self, text: &str) {
        eprintln!("agents {}: {text}", self.id_text());
    }

    /// Handle one burst of inbound messages, then put the acts it made.
    fn handle(&mut self, batch: &mut Vec<Inbound>) -> Result<(), String> {
        self.world_back();
        let mut bundles: Vec<Vec<u8>> = Vec::new();
        if batch.iter().any(|e| matches!(e, Inbound::Senses(_))) {
            self.unbundle(batch, &mut bundles);
        }
        let realtime = self.slots.first().is_some_and(|s| s.info.mode == "realtime");
        let mut latest: HashMap<usize, usize> = HashMap::new();
        if realtime {
            // in realtime only the newest sense of each agent is worth answering (SPEC §5.3)
            for (k, event) in batch.iter().enumerate() {
                if let Inbound::Sense(slot, _) | Inbound::Part(slot, ..) = event {
                    latest.insert(*slot, k);
                }
            }
        }
        // the clocks first, as the Python SDK reads them on Zenoh's thread as they arrive: a
        // sense is then judged against the newest clock (SPEC §6.1), however the batch fell
        for event in batch.iter() {
            if let Inbound::Clock(data) = event {
                self.on_clock(&data.to_bytes());
            }
        }
        if !realtime && self.two_threads(batch, &bundles)? {
            return Ok(());
        }
        let mut acts: Vec<(usize, Vec<u8>)> = Vec::new();
        for (k, event) in batch.drain(..).enumerate() {
            match event {
                Inbound::Sense(slot, data) => {
                    if realtime && latest.get(&slot) != Some(&k) {
                        continue;
                    }
                    if let Some(act) = self.sense(slot, &data.to_bytes())? {
                        acts.push((slot, act));
                    }
                }
                Inbound::Part(slot, bundle, lo, hi) => {
                    if realtime && latest.get(&slot) != Some(&k) {
                        continue;
                    }
                    if let Some(act) = self.sense(slot, &bundles[bundle][lo..hi])? {
                        acts.push((slot, act));
                    }
                }
                Inbound::Error(slot, data) => self.error(slot, &data.to_bytes()),
                Inbound::Rx(slot, data) => self.rx(slot, &data.to_bytes()),
                Inbound::Clock(_) | Inbound::Senses(_) => {}
                Inbound::Events(data) => self.events(&data.to_bytes()),
            }
        }
        let mut acted = Vec::with_capacity(acts.len());
        for (slot, act) in acts {
            if let Err(e) = self.slots[slot].act.put(act).wait() {
                return Err(format!("agent {}: put act: {e}", self.slots[slot].info.id));
            }
            acted.push(slot);
        }
        for slot in acted {
            self.after_act(slot)?;
        }
        Ok(())
    }

    /// Handle `batch` with [`Host::senses_in_two`] when it is a lockstep tick's bundled senses
    /// and nothing that must be ordered against them (the clocks are read already, a `stop`
    /// event only shortens a wait): true when it did.
    fn two_threads(&mut self, batch: &mut Vec<Inbound>, bundles: &[Vec<u8>]) -> Result<bool, String> {
        let alone = |e: &Inbound| matches!(e, Inbound::Part(..) | Inbound::Clock(_) | Inbound::Events(_));
        if self.options.threads < 2 || !batch.iter().all(alone) {
            return Ok(false);
        }
        let mut tasks: Vec<(usize, &[u8])> = batch
            .iter()
            .filter_map(|e| match *e {
                Inbound::Part(slot, b, lo, hi) => Some((slot, &bundles[b][lo..hi])),
                _ => None,
            })
            .collect();
        tasks.sort_by_key(|t| t.0);
        if tasks.len() < TWO_THREADS_FROM || tasks.windows(2).any(|w| w[0].0 == w[1].0) {
            return Ok(false);
        }
        for event in batch.drain(..) {
            if let Inbound::Events(data) = event {
                self.events(&data.to_bytes());
            }
        }
        for slot in self.senses_in_two(&tasks)? {
            self.after_act(slot)?;
        }
        Ok(true)
    }

    /// Replace each `senses` bundle of `batch` by its senses, in place, as if each had come on
    /// its own `sense/<id>` (SPEC §4.16): each a [`Inbound::Part`] of the bundle's bytes, kept
    /// in `bundles` (one copy of the payload, none per sense). A bundle that does not decode
    /// is dropped and counted whole; a sense of an agent this host does not hold is skipped.
    fn unbundle(&mut self, batch: &mut Vec<Inbound>, bundles: &mut Vec<Vec<u8>>) {
        let mut out = Vec::with_capacity(batch.len() + self.slots.len());
        for event in batch.drain(..) {
            let Inbound::Senses(data) = event else {
                out.push(event);
                continue;
            };
            let bytes = data.to_bytes().into_owned();
            match bundle_parts(&bytes) {
                Ok(parts) => {
                    let b = bundles.len();
                    out.extend(parts.senses.iter().filter_map(|&(id, lo, hi)| {
                        self.by_id.get(&id).map(|&i| Inbound::Part(i, b, lo, hi))
                    }));
                    bundles.push(parts.owned.unwrap_or(bytes));
                }
                Err(e) => self.drop("senses", &e.0),
            }
        }
        *batch = out;
    }

    /// One sense: check it, run the behaviour; the act's bytes (None: the sense was dropped).
    fn sense(&mut self, index: usize, data: &[u8]) -> Result<Option<Vec<u8>>, String> {
        let clock = self.clock.as_ref().and_then(|c| c.tick);
        let mut dropped = None;
        let act = sense_on(&mut self.slots[index], data, clock, self.options.eval_interval, &mut dropped);
        match dropped {
            Some(reason) => self.drop("sense", &reason),
            None if act.is_some() => self.senses += 1,
            None => {}
        }
        Ok(act)
    }

    /// The senses of a burst with nothing else to order them against (no frame or error
    /// among them, each agent once), in two threads: each runs its half of the agents'
    /// behaviours and puts their acts, while the world, which waits for those acts, leaves
    /// its core idle. The slots acted for, in order.
    fn senses_in_two(&mut self, tasks: &[(usize, &[u8])]) -> Result<Vec<usize>, String> {
        let clock = self.clock.as_ref().and_then(|c| c.tick);
        let eval = self.options.eval_interval;
        let mid = tasks.len() / 2;
        let split = tasks[mid].0;
        let (low, high) = self.slots.split_at_mut(split);
        let (first, second) = tasks.split_at(mid);
        let (a, b) = std::thread::scope(|scope| {
            let other = scope.spawn(move || run_half(high, split, second, clock, eval));
            let mine = run_half(low, 0, first, clock, eval);
            (mine, other.join())
        });
        let b = b.map_err(|_| "a behaviour panicked in the host's second thread".to_string())?;
        let mut acted = Vec::with_capacity(tasks.len());
        for half in [a, b] {
            for reason in &half.dropped {
                self.drop("sense", reason);
            }
            self.senses += half.acted.len() as u64;
            acted.extend(half.acted);
            if let Some(e) = half.failure {
                return Err(e);
            }
        }
        Ok(acted)
    }

    /// Count one bad inbound message; print the first few reasons.
    fn drop(&mut self, stream: &'static str, reason: &str) {
        let count = match self.dropped.iter_mut().find(|(k, _)| *k == stream) {
            Some(entry) => {
                entry.1 += 1;
                entry.1
            }
            None => {
                self.dropped.push((stream, 1));
                1
            }
        };
        let total: u64 = self.dropped.iter().map(|(_, n)| n).sum();
        if total <= REPORTED {
            let reason: String = reason.chars().take(300).collect();
            self.note(&format!("dropped a bad {stream} message ({count} so far): {reason}"));
        }
    }

    fn on_clock(&mut self, data: &[u8]) {
        let tick = match decode::<Clock>(data) {
            Ok(clock) => clock.tick,
            Err(e) => return self.drop("clock", &e.0),
        };
        let Some(clock) = self.clock.as_mut() else { return };
        if clock.tick != Some(tick) {
            if let Some(problem) = clock.check(tick) {
                self.drop("clock", &format!("clock.tick: {problem}"));
            }
        }
    }

    fn rx(&mut self, index: usize, data: &[u8]) {
        let id = self.slots[index].info.id;
        match decode::<RxMsg>(data) {
            Ok(rx) if rx.id != id => self.drop("rx", &format!("rx.id: {} does not match the key's id {id}", rx.id)),
            Ok(_) if self.slots[index].inbox.len() >= INBOX_LIMIT => {
                self.drop("rx", &format!("rx: {INBOX_LIMIT} frames wait for the next sense"))
            }
            Ok(rx) => self.slots[index].inbox.push(rx),
            Err(e) => self.drop("rx", &e.0),
        }
    }

    fn error(&mut self, index: usize, data: &[u8]) {
        let id = self.slots[index].info.id;
        match decode::<ErrorMsg>(data) {
            Ok(error) if error.id != id => {
                self.drop("error", &format!("error.id: {} does not match the key's id {id}", error.id))
            }
            Ok(error) => {
                let slot = &mut self.slots[index];
                slot.errors += 1;
                if slot.errors <= REPORTED {
                    eprintln!("agent {}: the world rejected a message: {}", slot.info.id, error.reason);
                }
                slot.behaviour.on_error(&error);
            }
            Err(e) => self.drop("error", &e.0),
        }
    }

    /// A `stop` event only shortens the wait once the world's token is gone (anyone can put
    /// one, SPEC §5.1).
    fn events(&mut self, data: &[u8]) {
        if !data.windows(4).any(|w| w == b"stop") {
            return;
        }
        let Ok(events) = decode::<Events>(data) else { return };
        if events.events.iter().any(|e| e.get("type").and_then(Value::as_str) == Some("stop")) {
            if let Some(watch) = self.watch.as_mut() {
                watch.announce_stop();
            }
        }
    }

    /// The eval report due at this tick (published after the act, as the Python SDK does).
    fn eval(&mut self, index: usize) -> Result<(), String> {
        let slot = &mut self.slots[index];
        let tick = slot.last_tick;
        let Some(values) = slot.behaviour.evaluate().filter(|v| !v.is_empty()) else {
            return Ok(());
        };
        let id = slot.info.id;
        let msg = Eval { v: 1, id, tick, params: values };
        if self.slots[index].eval.is_none() {
            let publisher = self.declare_stream("eval", id)?;
            self.slots[index].eval = Some(publisher);
        }
        let publisher = self.slots[index].eval.as_ref().expect("declared above");
        publisher.put(encode(&msg)).wait().map_err(zerr("put eval"))
    }

    fn declare_stream(&self, stream: &str, id: i64) -> Result<Publisher<'static>, String> {
        self.session
            .declare_publisher(format!("{}/{stream}/{id}", self.prefix))
            .encoding(Encoding::from(ENCODING))
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr("declare publisher"))
    }

    /// Frames the behaviour wants to send after its act (`tx/<id>`, tagged with the tick).
    fn after_act(&mut self, index: usize) -> Result<(), String> {
        let frames = self.slots[index].behaviour.messages();
        for tx in frames {
            let id = self.slots[index].info.id;
            if self.slots[index].tx.is_none() {
                let publisher = self.declare_stream("tx", id)?;
                self.slots[index].tx = Some(publisher);
            }
            let slot = &mut self.slots[index];
            slot.frame += 1;
            let msg = TxMsg {
                v: 1,
                id,
                frame: slot.frame,
                medium: tx.medium,
                dst: tx.dst,
                data: serde_bytes::ByteBuf::from(tx.data),
                tick: Some(slot.last_tick),
            };
            slot.tx.as_ref().unwrap().put(encode(&msg)).wait().map_err(zerr("put tx"))?;
        }
        if std::mem::take(&mut self.slots[index].eval_due) {
            self.eval(index)?;
        }
        Ok(())
    }

    /// True when `world/ctl` gives no status, or one saying the world has stopped.
    pub fn world_gone(&self) -> bool {
        let Some(status) = self.world_status() else { return true };
        let flag = |k: &str| status.get(k).and_then(Value::as_bool).unwrap_or(false);
        flag("started") && !flag("running") && !flag("paused")
    }

    /// The world's `world/ctl` status: None when no world answered, empty for a reply that
    /// does not decode (someone answered, saying nothing).
    fn world_status(&self) -> Option<Map<Value>> {
        let request = CtlRequest { v: 1, cmd: "status".into(), n: None, param: None, value: None };
        let replies = self
            .session
            .get(format!("{}/world/ctl", self.prefix))
            .payload(encode(&request))
            .timeout(Duration::from_secs(1))
            .wait()
            .ok()?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let reply = decode::<CtlReply>(&sample.payload().to_bytes()).ok();
            return Some(reply.and_then(|r| r.status).unwrap_or_default());
        }
        None
    }

    /// The hosted ids, `1..10` for a contiguous range.
    pub fn id_text(&self) -> String {
        let mut ids: Vec<i64> = self.slots.iter().map(|s| s.info.id).collect();
        if ids.is_empty() {
            ids = self.asked.clone(); // still joining: the ids asked for
        }
        let contiguous = ids.windows(2).all(|w| w[1] == w[0] + 1);
        if ids.len() > 3 && contiguous {
            format!("{}..{}", ids[0], ids[ids.len() - 1])
        } else {
            ids.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",")
        }
    }

    /// Undeclare the tokens (the world marks the agents dead), then everything else.
    pub fn close(mut self) {
        for token in self.tokens.drain(..) {
            let _ = token.undeclare().wait();
        }
        for subscriber in self.subscribers.drain(..) {
            let _ = subscriber.undeclare().wait();
        }
        if let Some(watch) = self.watch.as_mut() {
            watch.close();
        }
        for slot in self.slots.drain(..) {
            let _ = slot.act.undeclare().wait();
        }
        let _ = self.session.close().wait();
    }
}

type Make = fn(usize, ZBytes) -> Inbound;

/// The per-agent streams a host subscribes to, and what each sample becomes.
const STREAMS: [(&str, Make); 3] = [
    ("error", Inbound::Error),
    ("rx", Inbound::Rx),
    ("sense", Inbound::Sense),
];

/// One sense of one agent: check it (a reason in `dropped` when refused), run the behaviour;
/// the act's bytes, None when the sense was dropped or a duplicate.
fn sense_on(slot: &mut Slot, data: &[u8], clock: Option<i64>, eval_interval: f64,
            dropped: &mut Option<String>) -> Option<Vec<u8>> {
    let (msg, extra) = match decode_sense(data) {
        Ok(decoded) => decoded,
        Err(e) => {
            *dropped = Some(e.0);
            return None;
        }
    };
    if msg.id != slot.info.id {
        *dropped = Some(format!("sense.id: {} does not match the key's id {}", msg.id, slot.info.id));
        return None;
    }
    if msg.tick <= slot.last_tick {
        return None; // a duplicate: already acted on
    }
    if let Some(problem) = tick_problem(msg.tick, slot.last_tick, clock) {
        *dropped = Some(problem);
        return None;
    }
    slot.last_tick = msg.tick;
    for rx in std::mem::take(&mut slot.inbox) {
        slot.behaviour.on_rx(&rx);
    }
    let reading = Reading::from_sense(msg, extra);
    let action: Action = slot.behaviour.act(&reading);
    if eval_interval > 0.0 && reading.time >= slot.next_eval {
        slot.next_eval = reading.time + eval_interval;
        slot.eval_due = true;
    }
    Some(encode(&action.message(reading.id, reading.tick)))
}

/// What one thread of [`Host::senses_in_two`] did.
#[derive(Default)]
struct Half {
    acted: Vec<usize>,
    dropped: Vec<String>,
    failure: Option<String>,
}

/// The senses `tasks` (slot index, bytes) of the slots `slots` (the host's from `offset`):
/// each agent's act is put as soon as it is made.
fn run_half(slots: &mut [Slot], offset: usize, tasks: &[(usize, &[u8])], clock: Option<i64>,
            eval_interval: f64) -> Half {
    let mut half = Half::default();
    for &(index, data) in tasks {
        let slot = &mut slots[index - offset];
        let mut dropped = None;
        if let Some(act) = sense_on(slot, data, clock, eval_interval, &mut dropped) {
            if let Err(e) = slot.act.put(act).wait() {
                half.failure = Some(format!("agent {}: put act: {e}", slot.info.id));
                break;
            }
            half.acted.push(index);
        }
        half.dropped.extend(dropped);
    }
    half
}

/// Bursts of at least this many senses and nothing to order them against are run in two
/// threads ([`Host::senses_in_two`]); smaller ones are not worth a thread's start.
const TWO_THREADS_FROM: usize = 64;

/// Why a sense of `tick` is not believed after one of `last`, the world at `clock` (SPEC §6.1).
///
/// The world puts the sense of tick t after its clock of t-1, to every live agent every tick,
/// so the next sense is `last + 1` and at most [`SENSE_AHEAD`] past the clock. Another tick is
/// believed only when the clock shows the agent fell behind (it is at `last + 2` or later: the
/// agent was away, or lags in realtime); so a forged next-tick sense put just before the real
/// one is refused.
pub fn tick_problem(tick: i64, last: i64, clock: Option<i64>) -> Option<String> {
    let clock = clock?;
    if tick > clock.saturating_add(SENSE_AHEAD) {
        return Some(format!("sense.tick: {tick} is ahead of the world's clock ({clock})"));
    }
    if tick != last + 1 && clock < last + 2 {
        return Some(format!(
            "sense.tick: {tick} skips tick {} (the world's clock is at {clock}, so that one is \
             still coming)",
            last + 1
        ));
    }
    None
}

/// Why an accepted join reply is not the answer to a join of `kind` (slot `id`, if one was asked
/// for) in simulation `sim` (None: it is).
///
/// The same checks as the Python SDK's: the slot asked for, the kind asked for, this simulation.
fn join_reply_problem(reply: &JoinReply, id: Option<i64>, kind: &str, sim: &str) -> Option<String> {
    if !reply.ok {
        return None;
    }
    if let (Some(asked), got) = (id, reply.id) {
        if got != Some(asked) {
            let got = got.map_or("missing".to_string(), |g| g.to_string());
            return Some(format!("join_reply.id: {got} is not the slot asked for, {asked}"));
        }
    }
    if reply.kind.as_deref() != Some(kind) {
        let got: String = format!("{:?}", reply.kind).chars().take(70).collect();
        return Some(format!("join_reply.kind: {got} is not the kind asked for, {kind:?}"));
    }
    if reply.sim.as_deref() != Some(sim) {
        let got: String = format!("{:?}", reply.sim).chars().take(70).collect();
        return Some(format!("join_reply.sim: {got} is not {sim:?}"));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(id: i64, kind: &str, sim: &str) -> JoinReply {
        let map = rmpv::Value::Map(vec![
            ("v".into(), 1.into()),
            ("ok".into(), true.into()),
            ("id".into(), id.into()),
            ("kind".into(), kind.into()),
            ("sim".into(), sim.into()),
        ]);
        rmpv::ext::from_value(map).expect("a join reply")
    }

    #[test]
    fn the_answer_to_this_join_is_taken() {
        assert_eq!(join_reply_problem(&reply(3, "supporter", "sim"), Some(3), "supporter", "sim"), None);
        assert_eq!(join_reply_problem(&reply(7, "supporter", "sim"), None, "supporter", "sim"), None);
    }

    #[test]
    fn another_slot_kind_or_simulation_is_refused_with_its_path() {
        let slot = join_reply_problem(&reply(4, "supporter", "sim"), Some(3), "supporter", "sim");
        assert!(slot.unwrap().starts_with("join_reply.id: "));
        let kind = join_reply_problem(&reply(3, "explorer", "sim"), Some(3), "supporter", "sim");
        assert!(kind.unwrap().starts_with("join_reply.kind: "));
        let sim = join_reply_problem(&reply(3, "supporter", "other"), Some(3), "supporter", "sim");
        assert!(sim.unwrap().starts_with("join_reply.sim: "));
    }
}
