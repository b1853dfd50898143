//! Evaluation (paper section IV.C): policies (critic and classical baselines),
//! rollouts over fixed episodes, the minimum-time reference, and the report.

pub mod approach_reference;
#[cfg(test)]
mod brute_force;
pub mod eval;
pub mod load;
pub mod policy;
pub mod reference;
pub mod rollout;
