//! Training runs: the training loop (paper Table II) and its logs (TensorBoard and
//! CSV); their checkpoints are [`crate::io::checkpoint`]'s.

pub mod demonstrations;
pub mod logging;
pub mod progress;
pub mod seeds;
pub mod tensorboard;
pub mod train;
