//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};
use uavroute::Config;

/// A config small enough that a run takes about a second.
pub fn tiny_config() -> Config {
    let o: Vec<String> = [
        "training.episodes=30",
        "training.checkpoint_every=10",
        "training.heldout_every=15",
        "training.heldout_episodes=20",
        "env.num_envs=4",
        "env.max_steps=200",
        "agent.warmup_steps=200",
        "logging.learner_every=20",
        "eval.num_envs=20",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    Config::from_yaml("", &o).expect("tiny config is valid")
}

/// Runs the release binary with `args` from the repository root.
pub fn uavroute(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uavroute"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("binary runs")
}

/// stderr of a run as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Writes `text` to `dir/name` and returns the path as a string.
pub fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}
