//! The command line: one file per subcommand, clap derive, `--set key=value` overrides.

mod eval;
mod export;
mod simulate;
mod train;

use crate::config::{Config, ConfigError};
use crate::io::load::{load_policy, LoadedPolicy};
use crate::policy::BASELINES;
use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Route guidance for a fixed-wing UAV by PER-DDQN on libtorch.
#[derive(Debug, Parser)]
#[command(name = "uavroute", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train a PER-DDQN policy (or resume a run).
    Train(train::TrainArgs),
    /// Evaluate a policy (checkpoint, exported, pursuit, random) on fixed episodes.
    Eval(eval::EvalArgs),
    /// Export a checkpoint's critic as a TorchScript policy for Python.
    Export(export::ExportArgs),
    /// Fly one episode with a baseline or a trained policy and write its trajectory.
    Simulate(simulate::SimulateArgs),
}

/// Config file plus overrides, shared by the subcommands.
#[derive(Debug, Clone, Args)]
pub struct ConfigArgs {
    /// YAML config file [default: configs/default.yaml]. Not read for a learned policy
    /// or a resume, which fly their run's own config (a note says so).
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. `--set replay.alpha=0.7 --set env.num_envs=16`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ConfigArgs {
    /// The config file: `--config`, else `configs/default.yaml`.
    pub fn path(&self) -> PathBuf {
        self.config
            .clone()
            .unwrap_or_else(|| PathBuf::from("configs/default.yaml"))
    }

    /// Loads and validates the effective config.
    pub fn load(&self) -> Result<Config, ConfigError> {
        Config::load(&self.path(), &self.set)
    }

    /// Says on stderr that an explicit `--config` is not read, and why.
    pub fn note_ignored(&self, why: &str) {
        if let Some(p) = &self.config {
            eprintln!("note: --config {} is ignored: {why}", p.display());
        }
    }

    /// Resolves a `--policy`: a baseline flies this config; a learned policy flies its
    /// own run's config with these `--set` overrides on top.
    pub fn policy(&self, spec: &str) -> Result<LoadedPolicy> {
        let base = if BASELINES.contains(&spec) {
            self.load()?
        } else {
            self.note_ignored(
                "a learned policy flies the task of its own run (the config saved with it); change that task with --set",
            );
            Config::default()
        };
        load_policy(spec, &base, &self.set)
    }
}

/// Parses the process arguments and runs the subcommand.
pub fn run() -> Result<()> {
    let cli = Cli::parse();
    // Every subcommand runs torch on this thread: the same float mode for training,
    // its held-out evaluations, `eval` and `export`.
    crate::runtime::flush_denormals();
    if !matches!(cli.command, Command::Train(_)) {
        default_sigpipe();
    }
    match cli.command {
        Command::Train(a) => train::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Export(a) => export::run(a),
        Command::Simulate(a) => simulate::run(a),
    }
}

/// Behave like other command-line tools when the reader of stdout goes away
/// (`uavroute eval ... | head`): end quietly instead of panicking on a write. Not for
/// `train`, which keeps SIGPIPE ignored: a dead `--progress-json` reader is a clean stop
/// that still writes the checkpoint (`training::progress`).
fn default_sigpipe() {
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// 2 when the error chain holds a [`ConfigError`] (the user can fix the input), else 1.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.chain().any(|c| c.downcast_ref::<ConfigError>().is_some()) {
        2
    } else {
        1
    }
}
