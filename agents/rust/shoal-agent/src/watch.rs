//! Is the world still there? Its liveliness token `world/alive`, as every other role sees it
//! (protocol/SPEC.md §5.1; the Rust twin of the Python SDK's `shoal.worldwatch`).
//!
//! Only the world's token can end a run: a `stop` event on `world/events` is a message anyone
//! can put, so it only lets the watcher skip its grace period once the token is gone too. A
//! token that goes may come back (a process resumed after SIGSTOP reconnects ~0.2 s later), so
//! "gone" means: seen once, absent for `grace` (0.75 of the lease), and a fresh liveliness
//! query confirms it.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::net::LEASE_MS;

pub const GRACE: Duration = Duration::from_millis(LEASE_MS * 3 / 4);
const CONFIRM_TIMEOUT: Duration = Duration::from_millis(300);

#[derive(Debug, Default)]
struct Token {
    seen: bool,
    present: bool,
    absent_since: Option<Instant>,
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
                    *t = Token { seen: true, present: true, absent_since: None };
                } else if t.present {
                    t.present = false;
                    t.absent_since = Some(Instant::now());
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

    /// The world said it stops (a `stop` event): once its token goes, it is gone at once.
    pub fn announce_stop(&mut self) {
        self.stop_announced = true;
    }

    /// True once the token has been seen and is gone for good (see the module).
    pub fn gone(&mut self) -> bool {
        if self.confirmed_gone {
            return true;
        }
        let waited = {
            let t = self.lock();
            match t.absent_since {
                Some(since) if t.seen && !t.present => since.elapsed(),
                _ => return false,
            }
        };
        if waited < self.grace && !self.stop_announced {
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
