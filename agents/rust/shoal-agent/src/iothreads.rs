//! Keep Zenoh's I/O threads from preempting the host's own thread at every wake-up (the Rust
//! twin of the Python SDK's `shoal.iothreads`, where the measurement behind it is told).
//!
//! Zenoh runs its transport on threads named `app-0`, `acc-0`, `tx-0`, `rx-0`, `net-0`, ... A
//! put into an idle link wakes the `tx` thread, and Linux lets a woken thread preempt the one
//! that woke it: the host thread putting a burst of acts is pushed off its core once per put
//! until the puts outrun the writes. [`batch_zenoh_threads`] gives those threads the
//! `SCHED_BATCH` policy (same nice value, no privilege needed): a woken batch thread does not
//! preempt the running one, so it runs on the other core or when the host waits, and a burst
//! leaves in fewer writes. Linux only; elsewhere, and for a thread the kernel refuses, it does
//! nothing (this is tuning, never a reason to fail).
//!
//! [`one_runtime_thread`] goes further for a host that must be cheap rather than quick (the
//! `--io-threads one` of a realtime run): Zenoh's five runtimes handed over to one, so a
//! message's read, routing and the act's write all run on one thread instead of waking three.

const PREFIXES: [&str; 5] = ["app-", "acc-", "tx-", "rx-", "net-"];
const SCHED_BATCH: i32 = 3;

/// Zenoh's runtimes (`rx`, `tx`, `acc`, `net`) handed over to `app`, which gets one worker.
pub const ONE_THREAD: &str =
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app), app: (worker_threads: 1))";

/// Run all of Zenoh's I/O on one thread in this process, unless `ZENOH_RUNTIME` is set (the
/// user's choice wins). Call it before the first Zenoh session opens: Zenoh reads the variable
/// once, when it builds its runtimes.
///
/// Why: a one-agent host gets two or three messages a tick (its clock, its sense, now and
/// then an event) and puts one or two. With Zenoh's own pools each crosses threads (a
/// receiving worker wakes a second to steal work, the sending thread is woken per put), and
/// those wake-ups, not the agent, were most of the host's CPU (docs/runtime.md). The price is
/// latency: every hop waits for the one thread, which lowers a lockstep run's cycle rate, so
/// `shoal run` asks for it only in realtime, where the CPU a tick costs is what counts.
pub fn one_runtime_thread() {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        // no other thread yet: the process has not opened a session
        std::env::set_var("ZENOH_RUNTIME", ONE_THREAD);
    }
}

#[repr(C)]
struct SchedParam {
    priority: i32,
}

extern "C" {
    fn sched_setscheduler(pid: i32, policy: i32, param: *const SchedParam) -> i32;
}

/// Give every Zenoh runtime thread of this process `SCHED_BATCH`; the names it set.
///
/// Call it once the session has its links (Zenoh starts the `tx` and `rx` threads with the
/// first link). Calling it again is harmless.
pub fn batch_zenoh_threads() -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut done = Vec::new();
    for task in tasks.flatten() {
        let Some(tid) = task.file_name().to_str().and_then(|t| t.parse::<i32>().ok()) else {
            continue;
        };
        let Ok(name) = std::fs::read_to_string(task.path().join("comm")) else { continue };
        let name = name.trim();
        if !PREFIXES.iter().any(|p| name.starts_with(p)) {
            continue;
        }
        let param = SchedParam { priority: 0 };
        // SAFETY: a plain syscall on a thread id of this process with a valid parameter block.
        if unsafe { sched_setscheduler(tid, SCHED_BATCH, &param) } == 0 {
            done.push(name.to_string());
        }
    }
    done
}

#[cfg(test)]
mod tests {
    #[test]
    fn only_zenoh_threads_are_touched() {
        // no session in this test process: no Zenoh thread to set, and the test thread untouched
        assert!(super::batch_zenoh_threads().iter().all(|n| super::PREFIXES.iter().any(|p| n.starts_with(p))));
    }
}
