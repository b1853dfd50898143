//! What `--policy` names: a baseline (`pursuit`, `random`, `wind_pursuit`), a checkpoint of either kind
//! (`checkpoint.pt`, `best.pt`), or an exported TorchScript policy with its sidecar;
//! and the config of the task it was made for (plus the caller's overrides).

use crate::config::{Config, ConfigError, POLICY_MEANING_KEYS};
use crate::filter::{Filtered, SafetyFilter, Scorer};
use crate::io::checkpoint;
use crate::io::export::{sidecar_path, ScriptPolicy};
use crate::policy::{baseline, Policy, BASELINES};
use crate::sim::task::Task;
use anyhow::Result;
use std::path::Path;

/// A policy and the config of its task.
pub struct LoadedPolicy {
    pub policy: Box<dyn Policy>,
    pub config: Config,
    /// Whether it is a learned network (whose filter can be taken off), not a baseline.
    pub learned: bool,
}

/// Overrides that take a learned policy's safety filter off: its network alone.
pub const FILTER_OFF: [&str; 3] = [
    "filter.walls=none",
    "filter.pursuit_prior=0",
    "filter.keep_winning_pursuit=false",
];

/// `scorer` behind the safety filter `cfg` asks for.
fn filtered(scorer: Box<dyn Scorer>, cfg: Config) -> Result<LoadedPolicy> {
    let task = Task::from_config(&cfg);
    let filter = SafetyFilter::of(&task)?;
    let name = scorer.name();
    let name = match &filter {
        Some(f) => format!("{name} + filter ({})", f.describe()),
        None => name,
    };
    Ok(LoadedPolicy {
        policy: Box::new(Filtered::new(scorer, filter, task.maneuvers.len(), name)),
        config: cfg,
        learned: true,
    })
}

/// The learned policy's own config with the caller's `--set` overrides, refusing those
/// that change what its inputs or outputs mean.
fn policy_config(own: Config, overrides: &[String]) -> Result<Config> {
    let cfg = Config::from_yaml(&own.to_yaml(), overrides)?;
    if let Some((key, was, asked)) = own.first_difference(&cfg, POLICY_MEANING_KEYS) {
        return Err(ConfigError(format!(
            "a learned policy cannot fly with a different '{key}' (trained with: {was}, asked: {asked}): its network reads its inputs and names its actions in the trained meaning; drop that --set, or train a policy for that task"
        ))
        .into());
    }
    Ok(cfg)
}

/// Resolves `spec`. Baselines fly the task of `base` (the caller's config); learned
/// policies fly their own run's task with `overrides` applied on top.
pub fn load_policy(spec: &str, base: &Config, overrides: &[String]) -> Result<LoadedPolicy> {
    let with_overrides = |c: Config| policy_config(c, overrides);
    if let Some(policy) = baseline(spec, &Task::from_config(base), base.eval.seed)? {
        return Ok(LoadedPolicy {
            policy,
            config: base.clone(),
            learned: false,
        });
    }
    let path = Path::new(spec);
    if !path.is_file() {
        return Err(ConfigError(format!(
            "--policy '{spec}' is neither {} nor an existing file (a checkpoint .pt or an exported policy)",
            BASELINES.join(", ")
        ))
        .into());
    }
    // One read decides: a file that loads as a checkpoint is one; otherwise a file with
    // a sidecar is an exported policy; otherwise the checkpoint's error explains.
    match checkpoint::load_critic(path) {
        Ok((critic, cfg)) => filtered(Box::new(critic), with_overrides(cfg)?),
        Err(e) if !sidecar_path(path).is_file() => Err(e),
        Err(_) => {
            let p = ScriptPolicy::load(path)?;
            let cfg = with_overrides(p.config()?)?;
            filtered(Box::new(p), cfg)
        }
    }
}
