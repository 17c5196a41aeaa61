//! Is the world still there? Its liveliness token `world/alive`, as every other role sees it
//! (protocol/SPEC.md §5.1; the Rust twin of the Python SDK's `shoal.worldwatch`).
//!
//! Only the world's token can end a run: a `stop` event on `world/events` is a message anyone
//! can put, so it only lets the watcher skip its grace period once the token is gone too. A
//! token that goes may come back, and how long the watcher waits for it depends on how it went
//! (SPEC §5.1):
//!
//! - **closed**: the world was still talking (its clock arrived less than [`SILENCE`] before
//!   the token went): its session or process ended. "Gone" means: absent for `grace` (0.75 of
//!   the lease) and a fresh liveliness query confirms it.
//! - **lost**: the world fell silent first and the token went when the lease expired: it hangs
//!   or the link is cut, and either can heal (a resumed process or a restored link reconnects
//!   ~0.2 s later). The watcher waits up to [`LOST_WINDOW`]; [`WorldWatch::lost`] is true
//!   meanwhile, and [`WorldWatch::returns`] counts the token's returns so that the host takes
//!   the world's next tick as it is.
//!
//! The host reports the world's clock through the handle of [`WorldWatch::hearing`], on
//! Zenoh's thread as each clock arrives.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::net::LEASE_MS;

pub const GRACE: Duration = Duration::from_millis(LEASE_MS * 3 / 4);
/// Silence before the token went that tells a hung or cut-off world from a closed one.
pub const SILENCE: Duration = Duration::from_millis(LEASE_MS / 2);
/// How long a hung or cut-off world is waited for before the host stops.
pub const LOST_WINDOW: Duration = Duration::from_secs(30);
const CONFIRM_TIMEOUT: Duration = Duration::from_millis(300);

#[derive(Debug, Default)]
struct Token {
    seen: bool,
    present: bool,
    absent_since: Option<Instant>,
    last_heard: Option<Instant>,
    silent_before: Duration,
    returns: u64,
}

/// Reports that the world's stream just arrived (see [`WorldWatch::hearing`]).
#[derive(Clone)]
pub struct Hearing(Arc<Mutex<Token>>);

impl Hearing {
    pub fn heard(&self) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).last_heard = Some(Instant::now());
    }
}

/// Follows `shoal/<sim>/world/alive`; [`WorldWatch::gone`] says when the world has left.
pub struct WorldWatch {
    session: Session,
    key: String,
    grace: Duration,
    token: Arc<Mutex<Token>>,
    stop_announced: bool,
    confirmed_gone: bool,
    subscriber: Option<Subscriber<()>>,
}

impl WorldWatch {
    /// Subscribe (with history, so a token declared before us is seen) to the world's token.
    pub fn new(session: &Session, prefix: &str) -> Result<WorldWatch, String> {
        let key = format!("{prefix}/world/alive");
        let token = Arc::new(Mutex::new(Token::default()));
        let seen = token.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(key.clone())
            .history(true)
            .callback(move |sample: Sample| {
                let mut t = seen.lock().unwrap_or_else(|e| e.into_inner());
                if sample.kind() == SampleKind::Put {
                    if t.seen && !t.present {
                        t.returns += 1;
                    }
                    t.seen = true;
                    t.present = true;
                    t.absent_since = None;
                } else if t.present {
                    let now = Instant::now();
                    t.present = false;
                    t.absent_since = Some(now);
                    t.silent_before = t.last_heard.map_or(Duration::ZERO, |h| now - h);
                }
            })
            .wait()
            .map_err(|e| format!("declare liveliness subscriber {key}: {e}"))?;
        Ok(WorldWatch {
            session: session.clone(),
            key,
            grace: GRACE,
            token,
            stop_announced: false,
            confirmed_gone: false,
            subscriber: Some(subscriber),
        })
    }

    /// The world's token has been seen at least once.
    pub fn seen(&self) -> bool {
        self.lock().seen
    }

    /// A handle that reports the world's stream as it arrives (from any thread).
    pub fn hearing(&self) -> Hearing {
        Hearing(self.token.clone())
    }

    /// How many times the token came back after it had gone.
    pub fn returns(&self) -> u64 {
        self.lock().returns
    }

    fn hung_or_cut(&self, t: &Token) -> bool {
        t.silent_before >= SILENCE && !self.stop_announced
    }

    /// The token is absent past the grace period but may still come back (hung or cut).
    pub fn lost(&self) -> bool {
        let t = self.lock();
        !self.confirmed_gone
            && !t.present
            && t.absent_since.is_some_and(|since| since.elapsed() >= self.grace)
            && self.hung_or_cut(&t)
    }

    /// The wait before a lost world is believed gone.
    pub fn window(&self) -> Duration {
        LOST_WINDOW
    }

    /// The world said it stops (a `stop` event): once its token goes, it is gone at once.
    pub fn announce_stop(&mut self) {
        self.stop_announced = true;
    }

    /// What a role prints as it stops: a run that ended (`stop` event, then the token went) is
    /// not news, a world that vanished without one is.
    pub fn farewell(&self) -> &'static str {
        if self.stop_announced {
            "the run is over"
        } else {
            "the world is gone"
        }
    }

    /// True once the token has been seen and is gone for good (see the module).
    pub fn gone(&mut self) -> bool {
        if self.confirmed_gone {
            return true;
        }
        let (waited, wait) = {
            let t = self.lock();
            let wait = if self.hung_or_cut(&t) { LOST_WINDOW } else { self.grace };
            match t.absent_since {
                Some(since) if t.seen && !t.present => (since.elapsed(), wait),
                _ => return false,
            }
        };
        if waited < wait && !self.stop_announced {
            return false;
        }
        if self.token_listed() {
            let mut t = self.lock(); // back already (its PUT may not have reached us yet)
            t.present = true;
            t.absent_since = None;
            return false;
        }
        self.confirmed_gone = true;
        true
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Token> {
        self.token.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn token_listed(&self) -> bool {
        let Ok(replies) = self.session.liveliness().get(&self.key).timeout(CONFIRM_TIMEOUT).wait() else {
            return false;
        };
        while let Ok(reply) = replies.recv() {
            if reply.result().is_ok() {
                return true;
            }
        }
        false
    }

    pub fn close(&mut self) {
        if let Some(subscriber) = self.subscriber.take() {
            let _ = subscriber.undeclare().wait();
        }
    }
}
