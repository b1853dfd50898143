//! `uavroute export`: a checkpoint's critic as TorchScript for Python.

use crate::io::export::{export, sidecar_path};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Checkpoint to export (a run's best.pt or checkpoint.pt).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// TorchScript file to write; the sidecar goes beside it as .json.
    #[arg(long, default_value = "policy.pt")]
    pub out: PathBuf,
}

pub fn run(a: ExportArgs) -> Result<()> {
    let side = export(&a.checkpoint, &a.out)?;
    println!(
        "exported {} -> {} (+ {}): raw [B, {}] ({}) -> Q [B, {}], encoding {}",
        a.checkpoint.display(),
        a.out.display(),
        sidecar_path(&a.out).display(),
        side.raw_fields.len(),
        side.raw_fields.join(", "),
        side.actions.len(),
        serde_yaml::to_string(&side.encoding)?.trim()
    );
    Ok(())
}
