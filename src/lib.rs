//! uavroute: route guidance for a fixed-wing UAV by PER-DDQN on libtorch.
//!
//! Data flows one way: [`config`] → [`flight`] & [`maneuvers`] → [`env`] →
//! agent ([`critic`], [`replay`], [`learner`]) → [`train`] (logging, checkpoints) →
//! [`eval`] / [`export`].

pub mod config;
pub mod env;
pub mod flight;
pub mod maneuvers;
pub mod policy;
pub mod replay;
pub mod seeding;
pub mod sumtree;

pub use config::{Config, ConfigError};
pub use env::{EnvBatch, Outcome, StepOut, Task};
pub use policy::{Policy, PursuitPolicy, RandomPolicy};
pub use replay::Replay;
