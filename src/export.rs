//! TorchScript export (SPEC §8): a traced module that takes raw observations
//! `[B, 3] = (D_T m, ψ_T rad, ψ rad)`, applies the run's encoding inside, and returns
//! Q-values `[B, A]`; a sidecar JSON records actions, maneuvers, encoding and config.
//! Loading an exported policy back (for `eval`) checks its shape against the sidecar.

use crate::agent::critic::Critic;
use crate::config::{Config, ConfigError, Encoding, ManeuverSpec};
use crate::evaluate::policy::Policy;
use crate::sim::env::{EnvBatch, Task, OBS_DIM};
use crate::sim::maneuvers::default_table;
use crate::training::checkpoint;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use tch::{CModule, Device, Kind, Tensor};

/// Format tag of the sidecar.
pub const FORMAT: &str = "uavroute-policy";

/// The sidecar JSON written beside an exported policy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sidecar {
    pub format: String,
    pub version: u32,
    pub input: String,
    pub output: String,
    pub actions: Vec<String>,
    pub maneuvers: Vec<ManeuverSpec>,
    pub encoding: Encoding,
    /// D_T normaliser (area diagonal), m.
    pub d_max: f64,
    /// The task's constants, so a caller can simulate without parsing the config.
    pub task: TaskInfo,
    /// FNV-1a hash of the config YAML, to match a policy with its run.
    pub config_hash: String,
    pub config: String,
    /// Raw observations and the Rust critic's Q-values on them: a check that any
    /// loader of the module reproduces the critic.
    pub probe: Probe,
}

/// Task constants recorded in the sidecar.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskInfo {
    pub v0: f64,
    pub g: f64,
    pub dt: f64,
    pub d_min: f64,
    pub area_size: f64,
    pub max_steps: u32,
}

/// Fixed raw inputs and the Q-values the Rust critic gives them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Probe {
    pub raw: Vec<[f32; OBS_DIM]>,
    pub q: Vec<Vec<f32>>,
}

/// Q-values of the critic on raw observations through the Rust-side encoding.
fn probe(critic: &Critic, task: &Task) -> Probe {
    let raw: Vec<[f32; OBS_DIM]> = (0..16)
        .map(|i| {
            let f = i as f32;
            [
                1500.0 + 2300.0 * f,
                (0.4 * f) % std::f32::consts::TAU,
                (1.7 * f + 0.3) % std::f32::consts::TAU,
            ]
        })
        .collect();
    let enc: Vec<f32> = raw
        .iter()
        .flat_map(|r| task.encode([r[0] as f64, r[1] as f64, r[2] as f64]))
        .collect();
    let a = critic.n_actions;
    let q = critic
        .q_values(&enc)
        .chunks(a)
        .map(<[f32]>::to_vec)
        .collect();
    Probe { raw, q }
}

/// Path of the sidecar of an exported policy: `policy.pt` → `policy.json`.
pub fn sidecar_path(policy: &Path) -> PathBuf {
    policy.with_extension("json")
}

/// FNV-1a, 64 bit: a stable, dependency-free fingerprint.
pub fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The encoding of SPEC §4 as tensor ops, traced into the exported module. The split
/// into three columns makes any input that is not `[B, 3]` fail with a torch error.
///
/// # Shapes
/// `raw: [B, 3]` → `[B, 3]`.
pub fn encode_tensor(raw: &Tensor, enc: Encoding, d_max: f64) -> Tensor {
    let raw = raw.to_kind(Kind::Float);
    let cols = raw.split_with_sizes([1, 1, 1], 1);
    let d = &cols[0] / d_max;
    match enc {
        Encoding::Paper => Tensor::cat(&[d, &cols[1] / TAU, &cols[2] / TAU], 1),
        Encoding::Relative => {
            let dpsi = &cols[1] - &cols[2];
            Tensor::cat(&[d, dpsi.sin(), dpsi.cos()], 1)
        }
    }
}

/// Rebuilds the online critic of a checkpoint from its config plus weights.
pub fn critic_from_checkpoint(path: &Path) -> Result<(Critic, Config)> {
    let ck = checkpoint::load(path)?;
    let cfg = ck.config.clone();
    let task = Task::from_config(&cfg);
    let mut critic = Critic::new(&cfg.agent.hidden, task.maneuvers.len(), Device::Cpu);
    ck.restore_critic("online", &mut critic)?;
    Ok((critic, cfg))
}

/// Exports the checkpoint's online critic to `out` (TorchScript) plus its sidecar.
pub fn export(checkpoint: &Path, out: &Path) -> Result<Sidecar> {
    let (mut critic, cfg) = critic_from_checkpoint(checkpoint)?;
    critic.freeze();
    let task = Task::from_config(&cfg);
    let (enc, d_max) = (task.encoding, task.d_max);
    let example = Tensor::zeros([2, OBS_DIM as i64], (Kind::Float, Device::Cpu));
    let module = CModule::create_by_tracing("UavPolicy", "forward", &[example], &mut |inputs| {
        vec![critic.forward(&encode_tensor(&inputs[0], enc, d_max))]
    })
    .context("tracing the critic failed")?;
    crate::atomic::write_with(out, |tmp| Ok(module.save(tmp)?))?;
    let yaml = cfg.to_yaml();
    let side = Sidecar {
        format: FORMAT.into(),
        version: 1,
        input: "float32 [B, 3] = (D_T m, psi_T rad, psi rad); psi from North, positive West".into(),
        output: "float32 [B, A] Q-values; act with argmax over dim 1".into(),
        actions: task.maneuvers.names(),
        maneuvers: cfg
            .maneuvers
            .list
            .clone()
            .unwrap_or_else(|| default_table(cfg.maneuvers.ny_max)),
        encoding: enc,
        d_max,
        task: TaskInfo {
            v0: cfg.env.v0,
            g: cfg.env.g,
            dt: cfg.env.dt,
            d_min: cfg.env.d_min,
            area_size: cfg.env.area_size,
            max_steps: cfg.env.max_steps,
        },
        config_hash: fnv1a(yaml.as_bytes()),
        config: yaml,
        probe: probe(&critic, &task),
    };
    crate::atomic::write(
        &sidecar_path(out),
        serde_json::to_string_pretty(&side)?.as_bytes(),
    )?;
    Ok(side)
}

/// An exported policy loaded for evaluation.
pub struct ScriptPolicy {
    module: CModule,
    pub sidecar: Sidecar,
}

impl ScriptPolicy {
    /// Loads `path` and its sidecar, and checks that it maps `[1, 3]` to
    /// `[1, actions]`.
    pub fn load(path: &Path) -> Result<ScriptPolicy> {
        let sp = sidecar_path(path);
        let text = std::fs::read_to_string(&sp).with_context(|| {
            format!(
                "exported policy '{}' needs its sidecar '{}' (written by `uavroute export`)",
                path.display(),
                sp.display()
            )
        })?;
        let sidecar: Sidecar = serde_json::from_str(&text)
            .with_context(|| format!("'{}' is not a uavroute policy sidecar", sp.display()))?;
        if sidecar.format != FORMAT {
            bail!(
                "'{}' has format '{}', expected '{FORMAT}'",
                sp.display(),
                sidecar.format
            );
        }
        let module = CModule::load_on_device(path, Device::Cpu).map_err(|e| {
            anyhow::anyhow!(
                "'{}' is not a TorchScript module: {}",
                path.display(),
                e.to_string().lines().next().unwrap_or("")
            )
        })?;
        let p = ScriptPolicy { module, sidecar };
        let q = p
            .q_values(&Tensor::zeros(
                [1, OBS_DIM as i64],
                (Kind::Float, Device::Cpu),
            ))
            .map_err(|e| {
                ConfigError(format!(
                    "policy '{}' does not take [B, 3] raw observations: {e}",
                    path.display()
                ))
            })?;
        let want = [1, p.sidecar.actions.len() as i64];
        if q.size() != want {
            bail!(ConfigError(format!(
                "policy '{}' returns shape {:?} for one state, its sidecar promises {:?}: wrong action count",
                path.display(),
                q.size(),
                want
            )));
        }
        Ok(p)
    }

    /// The config the policy was trained with.
    pub fn config(&self) -> Result<Config> {
        Config::from_yaml(&self.sidecar.config, &[])
            .map_err(|e| ConfigError(format!("policy sidecar config: {}", e.0)).into())
    }

    /// Q-values of raw observations `[B, 3]`.
    pub fn q_values(&self, raw: &Tensor) -> Result<Tensor> {
        let out = tch::no_grad(|| self.module.forward_ts(&[raw]))?;
        Ok(out)
    }
}

impl Policy for ScriptPolicy {
    fn act(&mut self, batch: &EnvBatch, actions: &mut [usize]) -> Result<()> {
        let raw = Tensor::from_slice(&batch.obs_raw).view([batch.len() as i64, OBS_DIM as i64]);
        let a: Vec<i64> = Vec::try_from(self.q_values(&raw)?.argmax(1, false))?;
        for (dst, src) in actions.iter_mut().zip(a) {
            *dst = src as usize;
        }
        Ok(())
    }

    fn name(&self) -> String {
        "exported".into()
    }
}
