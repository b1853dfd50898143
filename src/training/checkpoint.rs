//! `.pt` checkpoints (SPEC §8): libtorch's archive of named tensors written with
//! `Tensor::save_multi` (Python opens it with `torch.jit.load(p).state_dict()`),
//! read back with `Tensor::load_multi_with_device` — never `VarStore::load`, which
//! reads `.pt` as pickle.
//!
//! A full checkpoint holds both critics, the replay memory and a JSON `meta` tensor
//! (config, counters, ε/β state, every RNG state, the env batch); a policy checkpoint
//! (`best.pt`, shipped models) holds the online critic and the meta only.
//! Writes are atomic: a temp file in the same folder, fsync, rename, fsync the folder.

use crate::agent::critic::Critic;
use crate::agent::replay::{Replay, ReplayMeta, Transitions};
use crate::config::{Config, ReplayConfig};
use crate::sim::env::BatchState;
use anyhow::{bail, Context, Result};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use tch::{Device, Kind, Tensor};

/// Format version written into every checkpoint.
pub const VERSION: u32 = 1;

/// Counters and state of a training run at the moment of the checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub episodes: usize,
    pub env_steps: u64,
    pub grad_steps: u64,
    /// Env steps not yet spent on a gradient step (K-step schedule).
    pub train_credit: usize,
    /// Outcomes (1 = success) of the last `rolling_window` episodes, oldest first.
    pub recent: Vec<u8>,
    /// Best held-out success rate so far and the episode it was reached at.
    pub best_heldout: Option<(f64, usize)>,
}

/// The JSON side of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Meta {
    pub version: u32,
    /// The run's effective config as YAML.
    pub config: String,
    pub progress: Progress,
    pub learner_rng: Option<ChaCha8Rng>,
    pub replay: Option<ReplayMeta>,
    pub envs: Option<BatchState>,
}

/// Everything a checkpoint file holds, loaded.
pub struct Loaded {
    pub meta: Meta,
    pub config: Config,
    tensors: HashMap<String, Tensor>,
}

/// Writes named tensors atomically to `path`.
pub fn save_atomic(named: &[(String, Tensor)], path: &Path) -> Result<()> {
    crate::atomic::write_with(path, |tmp| Ok(Tensor::save_multi(named, tmp)?))
}

fn meta_tensor(meta: &Meta) -> Tensor {
    let json = serde_json::to_vec(meta).expect("meta serialises");
    Tensor::from_slice(&json)
}

fn critic_tensors(prefix: &str, c: &Critic) -> Vec<(String, Tensor)> {
    c.named_params()
        .into_iter()
        .map(|(n, t)| {
            (
                format!("{prefix}.{n}"),
                t.detach().to_device(Device::Cpu).contiguous(),
            )
        })
        .collect()
}

/// Saves a policy checkpoint: the online critic and the meta.
pub fn save_policy(path: &Path, online: &Critic, meta: &Meta) -> Result<()> {
    let mut named = critic_tensors("online", online);
    named.push(("meta".into(), meta_tensor(meta)));
    save_atomic(&named, path)
}

/// Saves a full training checkpoint.
pub fn save_full(
    path: &Path,
    online: &Critic,
    target: &Critic,
    replay: &Replay,
    meta: &Meta,
) -> Result<()> {
    let mut named = critic_tensors("online", online);
    named.extend(critic_tensors("target", target));
    let d = &replay.data;
    let n = replay.len();
    let rows = |v: &[f32], w: usize| Tensor::from_slice(&v[..n * w]);
    named.push(("replay.obs".into(), rows(&d.obs, 3)));
    named.push(("replay.next_obs".into(), rows(&d.next_obs, 3)));
    named.push(("replay.action".into(), Tensor::from_slice(&d.action[..n])));
    named.push(("replay.reward".into(), rows(&d.reward, 1)));
    named.push(("replay.terminated".into(), rows(&d.terminated, 1)));
    named.push(("replay.truncated".into(), rows(&d.truncated, 1)));
    named.push(("replay.leaves".into(), Tensor::from_slice(&replay.leaves())));
    named.push(("meta".into(), meta_tensor(meta)));
    save_atomic(&named, path)
}

/// Reads a checkpoint, with errors that name the file and what to do.
pub fn load(path: &Path) -> Result<Loaded> {
    if !path.is_file() {
        bail!(
            "checkpoint '{}' does not exist (train first with `uavroute train`, or give a run's checkpoint.pt / best.pt)",
            path.display()
        );
    }
    let list = Tensor::load_multi_with_device(path, Device::Cpu).map_err(|e| {
        anyhow::anyhow!(
            "checkpoint '{}' is truncated or not a uavroute checkpoint ({}); use another checkpoint of the run (best.pt or checkpoint.pt) or retrain",
            path.display(),
            first_line(&e.to_string())
        )
    })?;
    let tensors: HashMap<String, Tensor> = list.into_iter().collect();
    let meta_t = tensors.get("meta").with_context(|| {
        format!(
            "'{}' holds no uavroute meta: not a uavroute checkpoint",
            path.display()
        )
    })?;
    let bytes: Vec<u8> = Vec::try_from(meta_t).context("meta tensor is not bytes")?;
    let meta: Meta = serde_json::from_slice(&bytes)
        .with_context(|| format!("'{}': corrupt meta", path.display()))?;
    if meta.version != VERSION {
        bail!(
            "checkpoint '{}' has format version {}, this uavroute reads version {VERSION}; retrain or use the uavroute that wrote it",
            path.display(),
            meta.version
        );
    }
    let config = Config::from_yaml(&meta.config, &[]).map_err(|e| {
        anyhow::anyhow!(
            "checkpoint '{}': its config is invalid: {}",
            path.display(),
            e.0
        )
    })?;
    Ok(Loaded {
        meta,
        config,
        tensors,
    })
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or(s)
}

impl Loaded {
    /// Copies the saved weights under `prefix` (`online`, `target`) into `critic`,
    /// checking that every variable is there with its shape.
    pub fn restore_critic(&self, prefix: &str, critic: &mut Critic) -> Result<()> {
        tch::no_grad(|| -> Result<()> {
            for (name, mut var) in critic.named_params() {
                let key = format!("{prefix}.{name}");
                let t = self
                    .tensors
                    .get(&key)
                    .with_context(|| format!("checkpoint lacks '{key}'"))?;
                if t.size() != var.size() {
                    bail!(
                        "checkpoint '{key}' has shape {:?}, the critic expects {:?}: config and weights disagree",
                        t.size(),
                        var.size()
                    );
                }
                var.copy_(&t.to_device(var.device()));
            }
            Ok(())
        })
    }

    /// True when the file holds a replay memory (a full checkpoint).
    pub fn has_replay(&self) -> bool {
        self.tensors.contains_key("replay.leaves")
    }

    /// Rebuilds the replay memory of a full checkpoint.
    pub fn restore_replay(&self, cfg: &ReplayConfig) -> Result<Replay> {
        let meta = self
            .meta
            .replay
            .clone()
            .context("checkpoint holds no replay state")?;
        let f = |k: &str| -> Result<Vec<f32>> {
            let t = self
                .tensors
                .get(k)
                .with_context(|| format!("checkpoint lacks '{k}'"))?;
            Ok(Vec::try_from(t.to_kind(Kind::Float))?)
        };
        let c = cfg.capacity;
        let pad = |mut v: Vec<f32>, w: usize| {
            v.resize(c * w, 0.0);
            v
        };
        let action_t = self
            .tensors
            .get("replay.action")
            .context("checkpoint lacks 'replay.action'")?;
        let mut action: Vec<i64> = Vec::try_from(action_t)?;
        action.resize(c, 0);
        let data = Transitions {
            obs: pad(f("replay.obs")?, 3),
            next_obs: pad(f("replay.next_obs")?, 3),
            action,
            reward: pad(f("replay.reward")?, 1),
            terminated: pad(f("replay.terminated")?, 1),
            truncated: pad(f("replay.truncated")?, 1),
        };
        let leaves_t = self
            .tensors
            .get("replay.leaves")
            .context("checkpoint lacks 'replay.leaves'")?;
        let leaves: Vec<f64> = Vec::try_from(leaves_t)?;
        if meta.len > c {
            bail!(
                "checkpoint holds {} transitions, more than replay.capacity = {c}",
                meta.len
            );
        }
        Ok(Replay::from_parts(cfg, data, &leaves, meta))
    }
}
