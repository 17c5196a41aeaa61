//! Ticks that only move forward, by a bounded step: how an agent follows `world/clock`
//! (protocol/SPEC.md §6.1; the same rule as the Python SDK's `shoal.protocol.ticks`).
//!
//! Any peer can put on `world/clock` or `sense/<id>`. A reader that believed any larger tick
//! was stalled by one message (a forged tick 2⁶² made every real one look old).
//! [`TickFollower`] takes a tick only when it is newer than the one it follows and at most
//! `step` ahead of it. A real longer jump (a reader that was stopped, or began from a forged
//! first message) is taken only when nothing was taken for `settle` and `confirm` messages in a
//! row agree on it, each within `step` after the one before.

use std::time::{Duration, Instant};

/// The latest accepted tick of one stream (`None` before the first).
#[derive(Debug, Clone)]
pub struct TickFollower {
    pub tick: Option<i64>,
    step: i64,
    confirm: u32,
    settle: Duration,
    chain: Option<i64>,
    chain_len: u32,
    taken_at: Instant,
}

impl TickFollower {
    /// Follow from `start` with jumps of at most `step` (3 in a row after 0.5 s for longer).
    pub fn new(step: i64, start: Option<i64>) -> TickFollower {
        TickFollower {
            tick: start,
            step: step.max(1),
            confirm: 3,
            settle: Duration::from_millis(500),
            chain: None,
            chain_len: 0,
            taken_at: Instant::now(),
        }
    }

    /// Take the next tick as it is: the stream's source came back after an outage (the
    /// world's liveliness token went and returned). The bounded step guards every later tick.
    pub fn forget(&mut self) {
        self.tick = None;
        self.chain = None;
        self.chain_len = 0;
    }

    /// Why `tick` is not taken (None: it is taken and is now [`TickFollower::tick`]).
    pub fn check(&mut self, tick: i64) -> Option<String> {
        let ahead = |from: i64| from < tick && tick <= from.saturating_add(self.step);
        let Some(current) = self.tick else {
            self.take(tick);
            return None;
        };
        if ahead(current) {
            self.take(tick);
            return None;
        }
        if self.chain.is_some_and(ahead) {
            self.chain_len += 1;
        } else {
            self.chain_len = 1;
        }
        self.chain = Some(tick);
        if self.chain_len >= self.confirm && self.taken_at.elapsed() >= self.settle {
            self.take(tick);
            return None;
        }
        if tick <= current {
            Some(format!("tick {tick} is not after {current}"))
        } else {
            Some(format!("tick {tick} is more than {} ahead of {current}", self.step))
        }
    }

    fn take(&mut self, tick: i64) {
        self.tick = Some(tick);
        self.chain = None;
        self.chain_len = 0;
        self.taken_at = Instant::now();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forged_far_tick_is_refused_and_the_real_stream_goes_on() {
        let mut clock = TickFollower::new(8, Some(5));
        assert!(clock.check(1 << 62).is_some());
        assert_eq!(clock.tick, Some(5));
        assert!(clock.check(6).is_none());
        assert!(clock.check(6).is_some(), "a repeated tick is not after the last");
        assert!(clock.check(14).is_none(), "8 ahead is within the step");
    }

    #[test]
    fn a_long_jump_needs_three_in_a_row_after_the_settle_time() {
        let mut clock = TickFollower::new(8, Some(0));
        clock.settle = Duration::ZERO;
        assert!(clock.check(100).is_some());
        assert!(clock.check(101).is_some());
        assert!(clock.check(102).is_none());
        assert_eq!(clock.tick, Some(102));
    }
}
