//! uavroute: route guidance for a fixed-wing UAV by PER-DDQN on libtorch.
//!
//! Data flows one way: [`config`] → [`sim`] (flight model, maneuvers, environment
//! batch; no torch: the crate `uavroute-sim`, shared with the Python module) →
//! [`agent`] (replay memory, critic, learner) → [`training`] (training loop, logging,
//! checkpoints) → [`evaluate`] / [`export`]; [`cli`] parses, calls and prints.

pub mod agent;
pub mod atomic;
pub mod cli;
pub mod evaluate;
pub mod export;
pub mod fingerprint;
pub mod runtime;
pub mod training;

/// The torch-free task (crate `uavroute-sim`), re-exported under its old paths.
pub use uavroute_sim::{config, seeding, sim};

pub use agent::replay::Replay;
pub use config::{Config, ConfigError};
pub use evaluate::policy::{Policy, PursuitPolicy, RandomPolicy};
pub use sim::env::{EnvBatch, Outcome, StepOut, Task};
