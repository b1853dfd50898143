//! The uavroute task and everything that judges it, free of torch.
//!
//! Layers, each using only those above it in this list: [`config`] (the one config
//! tree) and [`seeding`] (named RNG streams) → [`sim`] (flight model, maneuvers,
//! observations, scenarios, the task, the env batch) → [`policy`] (the `Policy`
//! trait and the classical baselines) and [`filter`] (the safety filter any policy
//! can fly behind; the two use each other: the filter's prior follows pursuit, and
//! `shielded_pursuit` is pursuit behind the filter) → [`evaluate`] (rollouts, minimum-time
//! references, the report); [`atomic`] and [`fingerprint`] are leaf helpers.
//!
//! The trainer (`uavroute`, on libtorch) builds its critic as one more [`Policy`] on
//! top of this crate, and the Python module (`uavroute-py`) exposes the same task,
//! baselines and references, so `import uavroute` never needs libtorch and both see
//! the same numbers, bit for bit.

pub mod atomic;
pub mod config;
pub mod evaluate;
pub mod filter;
pub mod fingerprint;
pub mod policy;
pub mod seeding;
pub mod sim;

pub use config::{Config, ConfigError};
pub use policy::Policy;
pub use sim::batch::{EnvBatch, StepOut};
pub use sim::task::{Outcome, Task};
