//! Training runs: the training loop (paper Table II), its logs (TensorBoard and CSV)
//! and its checkpoints (the `.pt` format).

pub mod checkpoint;
pub mod logging;
pub mod progress;
pub mod tensorboard;
pub mod train;
