//! Evaluation (SPEC §9, paper §IV.C): rollouts of any [`crate::policy::Policy`] over
//! fixed episodes, the minimum-time references (and the missions' references), and
//! the report.

pub mod approach_reference;
#[cfg(test)]
mod brute_force;
pub mod mission_reference;
pub mod reference;
pub mod report;
pub mod roll_reference;
pub mod rollout;
