//! The PER-DDQN agent: the sum-tree and prioritized replay memory (eq. 12–16), the
//! critic network, and the learner (Double-DQN targets and loss, eq. 17–21).

pub mod adam;
pub mod critic;
pub mod learner;
pub mod nstep;
pub mod replay;
pub mod sumtree;
