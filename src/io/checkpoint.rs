//! The `.pt` checkpoint format (SPEC §8): libtorch's archive of named tensors written
//! with `Tensor::save_multi` (Python opens it with `torch.jit.load(p).state_dict()`),
//! read back with `Tensor::load_multi_with_device` — never `VarStore::load`, which
//! reads `.pt` as pickle.
//!
//! A checkpoint is either a *policy* (`best.pt`, shipped models: the online critic)
//! or a *full* run state (`checkpoint.pt`: both critics, Adam's moments, the replay
//! memory, the env batch, the n-step queues, every RNG and counter), each component's
//! state as that component gives it. A JSON `meta` tensor holds the config and the
//! scalar state; a `checksum` tensor (FNV-1a over every other tensor's bytes) turns a
//! flipped byte anywhere into a load error. Writes are atomic (`atomic.rs`).

use crate::agent::adam::AdamState;
use crate::agent::critic::Critic;
use crate::agent::learner::{LearnerCounters, LearnerState};
use crate::agent::nstep::NStep;
use crate::agent::replay::{ReplayMeta, ReplayState, Transitions};
use crate::config::Config;
use crate::fingerprint::{fnv1a_update, FNV1A_START};
use crate::sim::batch::BatchState;

use crate::sim::task::Task;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::path::Path;
use tch::{Device, Kind, Tensor};

/// Format version written into every checkpoint.
pub const VERSION: u32 = 2;

/// The trainer's own counters at the moment of the checkpoint.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Progress {
    pub episodes: usize,
    pub env_steps: u64,
    /// Env steps not yet spent on a gradient step (K-step schedule).
    pub train_credit: usize,
    /// Outcomes (1 = success) of the last `rolling_window` episodes, oldest first.
    pub recent: VecDeque<u8>,
    /// Best held-out success rate so far and the episode it was reached at.
    pub best_heldout: Option<(f64, usize)>,
    /// Mean decisions per held-out episode of that evaluation (`training.best_by`'s
    /// tie-break); absent from checkpoints written before it existed.
    #[serde(default)]
    pub best_heldout_steps: Option<f64>,
    /// Learner scalars summed since the last `learner.csv` row.
    pub learn_acc: LearnAcc,
    /// The episode at which the rolling success first reached 90 % over a full window
    /// (kept across a resume, so it is reported once); absent from older checkpoints.
    #[serde(default)]
    pub reached_90: Option<usize>,
    /// Episodes the `replay.demonstrations` demonstrator flew into the memory and how
    /// many it won (kept across a resume for the summary; 0 without demonstrations and
    /// in older checkpoints).
    #[serde(default)]
    pub demonstration_episodes: usize,
    #[serde(default)]
    pub demonstration_successes: usize,
}

/// Running sums of learner scalars between two log rows (part of the progress, so a
/// resumed run logs the same rows as an uninterrupted one).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LearnAcc {
    pub n: u32,
    pub loss: f64,
    pub td: f64,
    pub q: f64,
}

/// A policy checkpoint: the online critic's weights.
#[derive(Debug)]
pub struct PolicyCheckpoint {
    pub config: Config,
    pub progress: Progress,
    pub online: Vec<(String, Tensor)>,
}

/// A full run state: everything a resumed run is built from.
#[derive(Debug)]
pub struct RunState {
    pub config: Config,
    pub progress: Progress,
    pub learner: LearnerState,
    pub replay: ReplayState,
    pub envs: BatchState,
    pub nstep: NStep,
}

/// What a `.pt` file of this project holds.
#[derive(Debug)]
pub enum Checkpoint {
    Policy(Box<PolicyCheckpoint>),
    Full(Box<RunState>),
}

impl Checkpoint {
    /// The config the checkpoint was made with.
    pub fn config(&self) -> &Config {
        match self {
            Checkpoint::Policy(p) => &p.config,
            Checkpoint::Full(r) => &r.config,
        }
    }

    /// The online critic's weights.
    pub fn online(&self) -> &[(String, Tensor)] {
        match self {
            Checkpoint::Policy(p) => &p.online,
            Checkpoint::Full(r) => &r.learner.online,
        }
    }
}

/// The JSON side of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Meta {
    version: u32,
    /// The run's effective config as YAML.
    config: String,
    progress: Progress,
    /// Present in full checkpoints only.
    full: Option<FullMeta>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct FullMeta {
    learner: LearnerCounters,
    adam_step: Option<i64>,
    replay: ReplayMeta,
    obs_dim: usize,
    envs: BatchState,
    nstep: NStep,
}

/// The raw bytes of a CPU tensor, for the checksum.
fn tensor_bytes(t: &Tensor) -> Vec<u8> {
    let flat = t.contiguous().view_dtype(Kind::Uint8).flatten(0, -1);
    let n = flat.numel();
    let mut v = vec![0u8; n];
    flat.copy_data_u8(&mut v, n);
    v
}

/// FNV-1a over every tensor's name and bytes, in name order.
fn checksum(named: &[(String, Tensor)]) -> String {
    let mut sorted: Vec<&(String, Tensor)> = named.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    let mut h = FNV1A_START;
    for (name, t) in sorted {
        h = fnv1a_update(h, name.as_bytes());
        h = fnv1a_update(h, &tensor_bytes(t));
    }
    format!("{h:016x}")
}

fn bytes_tensor(b: &[u8]) -> Tensor {
    Tensor::from_slice(b)
}

fn prefixed(prefix: &str, named: &[(String, Tensor)]) -> Vec<(String, Tensor)> {
    named
        .iter()
        .map(|(n, t)| (format!("{prefix}.{n}"), t.shallow_clone()))
        .collect()
}

/// Writes named tensors plus `meta` and `checksum`, atomically.
fn write(path: &Path, mut named: Vec<(String, Tensor)>, meta: &Meta) -> Result<()> {
    let json = serde_json::to_vec(meta).context("checkpoint meta does not serialise")?;
    named.push(("meta".into(), bytes_tensor(&json)));
    let sum = checksum(&named);
    named.push(("checksum".into(), bytes_tensor(sum.as_bytes())));
    crate::atomic::write_with(path, |tmp| Ok(Tensor::save_multi(&named, tmp)?))
}

/// Saves a policy checkpoint: the online critic, the config and the progress.
pub fn save_policy(
    path: &Path,
    config: &Config,
    progress: &Progress,
    online: &Critic,
) -> Result<()> {
    let meta = Meta {
        version: VERSION,
        config: config.to_yaml(),
        progress: progress.clone(),
        full: None,
    };
    write(path, prefixed("online", &online.named_copy()), &meta)
}

/// Saves a full run state.
pub fn save_full(path: &Path, s: &RunState) -> Result<()> {
    let mut named = prefixed("online", &s.learner.online);
    named.extend(prefixed("target", &s.learner.target));
    if let Some(a) = &s.learner.adam {
        named.push(("adam.exp_avg".into(), a.exp_avg.shallow_clone()));
        named.push(("adam.exp_avg_sq".into(), a.exp_avg_sq.shallow_clone()));
    }
    let d = &s.replay.data;
    named.push(("replay.obs".into(), Tensor::from_slice(&d.obs)));
    named.push(("replay.next_obs".into(), Tensor::from_slice(&d.next_obs)));
    named.push(("replay.action".into(), Tensor::from_slice(&d.action)));
    named.push(("replay.reward".into(), Tensor::from_slice(&d.reward)));
    named.push(("replay.discount".into(), Tensor::from_slice(&d.discount)));
    named.push(("replay.leaves".into(), Tensor::from_slice(&s.replay.leaves)));
    let meta = Meta {
        version: VERSION,
        config: s.config.to_yaml(),
        progress: s.progress.clone(),
        full: Some(FullMeta {
            learner: s.learner.counters.clone(),
            adam_step: s.learner.adam.as_ref().map(|a| a.step),
            replay: s.replay.meta.clone(),
            obs_dim: s.replay.obs_dim,
            envs: s.envs.clone(),
            nstep: s.nstep.clone(),
        }),
    };
    write(path, named, &meta)
}

/// The tensors of a file, keyed by name.
struct Archive<'a> {
    path: &'a Path,
    tensors: HashMap<String, Tensor>,
}

impl Archive<'_> {
    fn get(&self, key: &str) -> Result<&Tensor> {
        self.tensors.get(key).with_context(|| {
            format!(
                "checkpoint '{}' lacks '{key}': not a checkpoint of this uavroute",
                self.path.display()
            )
        })
    }

    fn take(&mut self, key: &str) -> Result<Tensor> {
        self.get(key)?;
        Ok(self.tensors.remove(key).expect("just checked"))
    }

    fn vec<T: tch::kind::Element>(&self, key: &str) -> Result<Vec<T>>
    where
        Vec<T>: for<'t> TryFrom<&'t Tensor, Error = tch::TchError>,
    {
        Vec::<T>::try_from(self.get(key)?)
            .with_context(|| format!("'{}': '{key}' has the wrong type", self.path.display()))
    }

    /// Every `prefix.*` tensor with the prefix stripped.
    fn critic(&mut self, prefix: &str) -> Vec<(String, Tensor)> {
        let p = format!("{prefix}.");
        let keys: Vec<String> = self
            .tensors
            .keys()
            .filter(|k| k.starts_with(&p))
            .cloned()
            .collect();
        let mut v: Vec<(String, Tensor)> = keys
            .into_iter()
            .map(|k| {
                let t = self.tensors.remove(&k).expect("listed");
                (k[p.len()..].to_string(), t)
            })
            .collect();
        // The order `Critic::named_params` gives: by layer, weight before bias.
        let key = |n: &str| {
            let (layer, part) = n.split_once('.').unwrap_or((n, ""));
            let k: usize = layer.trim_start_matches('l').parse().unwrap_or(usize::MAX);
            (k, part != "weight", n.to_string())
        };
        v.sort_by_key(|(n, _)| key(n));
        v
    }
}

/// Reads a checkpoint of either kind, with errors that name the file and what to do.
pub fn load(path: &Path) -> Result<Checkpoint> {
    if !path.is_file() {
        bail!(
            "checkpoint '{}' does not exist (train first with `uavroute train`, or give a run's checkpoint.pt / best.pt)",
            path.display()
        );
    }
    let corrupt = |what: &str| {
        anyhow::anyhow!(
            "checkpoint '{}' is truncated, corrupt or not a uavroute checkpoint ({what}); use another checkpoint of the run (best.pt or checkpoint.pt) or retrain",
            path.display()
        )
    };
    let mut named = Tensor::load_multi_with_device(path, Device::Cpu).map_err(|e| {
        let msg = e.to_string();
        let first = msg
            .split(['.', '\n'])
            .next()
            .unwrap_or("unreadable")
            .to_string();
        corrupt(&first)
    })?;
    let take = |named: &mut Vec<(String, Tensor)>, key: &str| -> Result<Vec<u8>> {
        let pos = named
            .iter()
            .position(|(n, _)| n == key)
            .ok_or_else(|| corrupt(&format!("no '{key}'")))?;
        Vec::<u8>::try_from(&named.remove(pos).1).map_err(|_| corrupt(key))
    };
    let meta_bytes = take(&mut named, "meta")?;
    let meta: Meta = serde_json::from_slice(&meta_bytes).map_err(|_| corrupt("meta"))?;
    if meta.version != VERSION {
        bail!(
            "checkpoint '{}' has format version {}, this uavroute reads version {VERSION}; retrain or use the uavroute that wrote it",
            path.display(),
            meta.version
        );
    }
    let sum = take(&mut named, "checksum")?;
    named.push(("meta".into(), bytes_tensor(&meta_bytes)));
    if sum != checksum(&named).into_bytes() {
        return Err(corrupt(
            "checksum mismatch: its bytes changed after it was written",
        ));
    }
    let mut ar = Archive {
        path,
        tensors: named.into_iter().collect(),
    };
    let config = Config::from_yaml(&meta.config, &[]).map_err(|e| {
        anyhow::anyhow!(
            "checkpoint '{}': its config is invalid: {}",
            path.display(),
            e.0
        )
    })?;
    let online = ar.critic("online");
    let Some(full) = meta.full else {
        return Ok(Checkpoint::Policy(Box::new(PolicyCheckpoint {
            config,
            progress: meta.progress,
            online,
        })));
    };
    let target = ar.critic("target");
    let adam = match full.adam_step {
        Some(step) => Some(AdamState {
            step,
            exp_avg: ar.take("adam.exp_avg")?,
            exp_avg_sq: ar.take("adam.exp_avg_sq")?,
        }),
        None => None,
    };
    let replay = ReplayState {
        obs_dim: full.obs_dim,
        data: Transitions {
            obs: ar.vec("replay.obs")?,
            action: ar.vec("replay.action")?,
            reward: ar.vec("replay.reward")?,
            next_obs: ar.vec("replay.next_obs")?,
            discount: ar.vec("replay.discount")?,
        },
        leaves: ar.vec("replay.leaves")?,
        meta: full.replay,
    };
    Ok(Checkpoint::Full(Box::new(RunState {
        config,
        progress: meta.progress,
        learner: LearnerState {
            online,
            target,
            adam,
            counters: full.learner,
        },
        replay,
        envs: full.envs,
        nstep: full.nstep,
    })))
}

/// Rebuilds the online critic of a checkpoint (either kind) from its config plus
/// weights.
pub fn load_critic(path: &Path) -> Result<(Critic, Config)> {
    let ck = load(path)?;
    let cfg = ck.config().clone();
    let task = Task::from_config(&cfg);
    let mut critic = Critic::new(
        task.obs_dim(),
        &cfg.agent.hidden,
        task.maneuvers.len(),
        cfg.agent.dueling,
        Device::Cpu,
    );
    critic
        .load_named(ck.online())
        .with_context(|| format!("checkpoint '{}'", path.display()))?;
    Ok((critic, cfg))
}
