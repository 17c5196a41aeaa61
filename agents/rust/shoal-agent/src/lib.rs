//! shoal-agent: write shoal agents in Rust.
//!
//! - [`protocol`]: every message of protocol/SPEC.md as a serde struct, with the checks of §6;
//! - [`behaviour`]: the [`Behaviour`](behaviour::Behaviour) trait an agent implements,
//!   [`Reading`](behaviour::Reading), [`Action`](behaviour::Action), [`AgentInfo`](behaviour::AgentInfo);
//! - [`runner`]: join, declare, sense → act in both clock modes, for one agent or many in one
//!   process sharing a Zenoh session (`shoal-host`);
//! - [`agents`]: the paper's Explorer and Supporter, the Beacon and the Tender;
//! - [`frames`], [`rng`]: the geometry and the numpy-identical random streams they use;
//! - [`net`], [`cli`]: the network flags and command line shared by every binary.

pub mod agents;
pub mod behaviour;
pub mod cli;
pub mod frames;
pub mod iothreads;
pub mod net;
pub mod protocol;
pub mod rng;
pub mod runner;
pub mod watch;

pub use behaviour::{Action, AgentInfo, Behaviour, EvalValues, Params, Reading, Rx, Tx};
