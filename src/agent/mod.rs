//! The PER-DDQN agent: the sum-tree and prioritized replay memory (eq. 12–16), the
//! critic network, the learner (Double-DQN targets and loss, eq. 17–21) and the
//! wall shield that can restrict its choices.

pub mod adam;
pub mod critic;
pub mod learner;
pub mod nstep;
pub mod replay;
pub mod shield;
pub mod stacked;
pub mod sumtree;
