//! `uavroute export`: a checkpoint's critic as TorchScript for Python.

use crate::io::export::{export, export_encoder, sidecar_path};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// Checkpoint to export (a run's best.pt or checkpoint.pt).
    #[arg(
        long,
        required_unless_present = "encoder_of",
        conflicts_with = "encoder_of"
    )]
    pub checkpoint: Option<PathBuf>,
    /// Instead, write the observation encoder alone (raw `[B, R]` → encoded `[B, D]`) of
    /// this exported policy's task: what scripts/ensemble.py stacks its members behind.
    #[arg(long, value_name = "POLICY.pt")]
    pub encoder_of: Option<PathBuf>,
    /// TorchScript file to write; the sidecar goes beside it as .json.
    #[arg(long, default_value = "policy.pt")]
    pub out: PathBuf,
}

pub fn run(a: ExportArgs) -> Result<()> {
    let Some(checkpoint) = &a.checkpoint else {
        let policy = a.encoder_of.as_ref().expect("clap requires one of the two");
        let (raw, dim) = export_encoder(policy, &a.out)?;
        println!(
            "encoder of {} -> {}: raw [B, {raw}] -> encoded [B, {dim}]",
            policy.display(),
            a.out.display()
        );
        return Ok(());
    };
    let side = export(checkpoint, &a.out)?;
    println!(
        "exported {} -> {} (+ {}): raw [B, {}] ({}) -> Q [B, {}], encoding {}",
        checkpoint.display(),
        a.out.display(),
        sidecar_path(&a.out).display(),
        side.raw_fields.len(),
        side.raw_fields.join(", "),
        side.actions.len(),
        serde_yaml::to_string(&side.encoding)?.trim()
    );
    Ok(())
}
