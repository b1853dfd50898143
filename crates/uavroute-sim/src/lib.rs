//! The uavroute task, free of torch: the one config tree ([`config`]), reproducible
//! RNG streams ([`seeding`]) and the simulation ([`sim`]: flight model, maneuvers,
//! observations, vectorised environment batch).
//!
//! Both the trainer (`uavroute`, on libtorch) and the Python module (`uavroute-py`,
//! Gymnasium envs) build on this crate, so `import uavroute` in Python never needs
//! libtorch and both see the same task, bit for bit.

pub mod config;
pub mod seeding;
pub mod sim;
