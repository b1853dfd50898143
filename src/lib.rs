//! uavroute: route guidance for a fixed-wing UAV by PER-DDQN on libtorch.
//!
//! Every dependency points down this list:
//! - the crate `uavroute-sim` (no torch; shared with the Python module): [`config`],
//!   [`seeding`], [`sim`] (flight model, task, env batch), [`policy`] (the `Policy`
//!   trait and the baselines), [`evaluate`] (rollouts, references, the report);
//! - [`agent`]: replay memory, the critic (one more `Policy`), the learner;
//! - [`io`]: the file formats — checkpoints, the exported TorchScript policy, and
//!   loading whatever `--policy` names;
//! - [`training`]: the training loop and its logs;
//! - [`cli`]: parses, calls and prints.

pub mod agent;
pub mod cli;
pub mod io;
pub mod runtime;
pub mod training;

/// The torch-free layers below the trainer (crate `uavroute-sim`).
pub use uavroute_sim::{atomic, config, evaluate, filter, fingerprint, policy, seeding, sim};

pub use agent::replay::Replay;
pub use config::{Config, ConfigError};
pub use policy::{Policy, PursuitPolicy, RandomPolicy};
pub use sim::batch::{EnvBatch, StepOut};
pub use sim::task::{Outcome, Task};
