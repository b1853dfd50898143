//! uavroute: route guidance for a fixed-wing UAV by PER-DDQN on libtorch.
//!
//! Data flows one way: [`config`] → [`flight`] & [`maneuvers`] → [`env`] →
//! agent ([`critic`], [`replay`], [`learner`]) → [`train`] (logging, checkpoints) →
//! [`eval`] / [`export`].

pub mod atomic;
pub mod checkpoint;
pub mod cli;
pub mod config;
pub mod critic;
pub mod env;
pub mod eval;
pub mod export;
pub mod flight;
pub mod learner;
pub mod logging;
pub mod maneuvers;
pub mod policy;
pub mod reference;
pub mod replay;
pub mod rollout;
pub mod seeding;
pub mod sumtree;
pub mod train;

pub use config::{Config, ConfigError};
pub use env::{EnvBatch, Outcome, StepOut, Task};
pub use policy::{Policy, PursuitPolicy, RandomPolicy};
pub use replay::Replay;
