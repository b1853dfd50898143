//! The trainer's file formats: the `.pt` checkpoint (everything to resume, or a bare
//! network), the exported TorchScript policy with its sidecar, and loading whatever
//! `--policy` names.

pub mod checkpoint;
pub mod export;
pub mod load;
