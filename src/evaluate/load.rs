//! What `--policy` names: a baseline (`pursuit`, `random`, `wind_pursuit`), a checkpoint of either kind
//! (`checkpoint.pt`, `best.pt`), or an exported TorchScript policy with its sidecar;
//! and the config of the task it was made for (plus the caller's overrides).

use crate::config::{Config, ConfigError};
use crate::evaluate::policy::{baseline, Policy, BASELINES};
use crate::export::{sidecar_path, ScriptPolicy};
use crate::sim::env::Task;
use crate::training::checkpoint;
use anyhow::Result;
use std::path::Path;

/// A policy and the config of its task.
pub struct LoadedPolicy {
    pub policy: Box<dyn Policy>,
    pub config: Config,
}

/// Resolves `spec`. Baselines fly the task of `base` (the caller's config); learned
/// policies fly their own run's task with `overrides` applied on top.
pub fn load_policy(spec: &str, base: &Config, overrides: &[String]) -> Result<LoadedPolicy> {
    let with_overrides =
        |c: Config| -> Result<Config> { Ok(Config::from_yaml(&c.to_yaml(), overrides)?) };
    if let Some(policy) = baseline(spec, &Task::from_config(base), base.eval.seed)? {
        return Ok(LoadedPolicy {
            policy,
            config: base.clone(),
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
        Ok((critic, cfg)) => Ok(LoadedPolicy {
            policy: Box::new(critic),
            config: with_overrides(cfg)?,
        }),
        Err(e) if !sidecar_path(path).is_file() => Err(e),
        Err(_) => {
            let p = ScriptPolicy::load(path)?;
            let cfg = with_overrides(p.config()?)?;
            Ok(LoadedPolicy {
                policy: Box::new(p),
                config: cfg,
            })
        }
    }
}
