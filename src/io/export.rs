//! TorchScript export (SPEC §8): a traced module that takes raw observations
//! `[B, R]` (`(D_T m, ψ_T rad, ψ rad)`, plus the position for the `area` encoding,
//! ψ_f with the approach scenario and the wind's speed and direction with wind;
//! angles in any range), applies the run's encoding inside — wrapping the angles —
//! and returns Q-values `[B, A]`; a sidecar JSON records the raw fields and their
//! ranges, actions, maneuvers, encoding and config. Loading an exported policy back
//! (for `eval`) checks its shape against the sidecar.
//!
//! The graph is the network alone. A policy that flies behind the safety filter
//! (`filter.*`, `crate::filter`) names it in the sidecar's `filter` entry (and in its
//! config); `uavroute eval` and Python's `uavroute.load_policy` compose the two.

use crate::agent::critic::Critic;
use crate::config::{Config, ConfigError, Encoding, FilterConfig, ManeuverSpec};
use crate::filter::Scorer;
use crate::fingerprint::fnv1a;
use crate::io::checkpoint;
use crate::sim::maneuvers::default_table;
use crate::sim::observation::{Observations, Observer};
use crate::sim::task::Task;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use tch::{CModule, Device, Kind, Tensor};

/// Format tag of the sidecar.
pub const FORMAT: &str = "uavroute-policy";

/// Sidecar version: 3 since the graph holds the network alone and the sidecar names
/// the safety filter (2 could carry a TorchScript wall shield inside the graph).
pub const VERSION: u32 = 3;

/// The sidecar JSON written beside an exported policy.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sidecar {
    pub format: String,
    pub version: u32,
    pub input: String,
    pub output: String,
    /// Names of the raw input columns, in order.
    pub raw_fields: Vec<String>,
    /// Accepted range of each raw column.
    pub raw_ranges: Vec<String>,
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
    /// The safety filter the policy's decisions are taken behind (the config's
    /// `filter` section; the graph does not apply it).
    #[serde(default)]
    pub filter: FilterConfig,
    /// A version-2 sidecar's TorchScript wall shield (refused on load).
    #[serde(default, skip_serializing)]
    shield: Option<serde_json::Value>,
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
    pub raw: Vec<Vec<f32>>,
    pub q: Vec<Vec<f32>>,
}

/// Q-values of the critic on raw observations through the Rust-side encoding.
fn probe(critic: &Critic, task: &Task) -> Probe {
    let o = task.observer;
    // Angles spread over (−2π, 2π): the probe also checks the graph's wrapping.
    let raw: Vec<Vec<f32>> = (0..16)
        .map(|i| {
            let f = i as f32;
            let all = [
                1500.0 + 2300.0 * f,
                (0.4 * f) % std::f32::consts::TAU - 3.0,
                (1.7 * f + 0.3) % (2.0 * std::f32::consts::TAU) - std::f32::consts::TAU,
                -20_000.0 + 2600.0 * f,
                15_000.0 - 1900.0 * f,
            ];
            let scenario = [
                (2.1 * f) % 9.0 - 4.0,
                (o.v0 as f32 * 0.06 * f) % (o.v0 as f32 * 0.9),
                5.0 - 0.83 * f,
                (0.37 * f) % 2.4 - 1.2,
                (0.61 * f) % 3.4 - 1.7,
            ];
            let mut row = all[..o.encoding.raw_dim()].to_vec();
            if o.approach {
                row.push(scenario[0]);
            }
            if o.wind {
                row.extend(&scenario[1..3]);
            }
            if o.roll {
                row.extend(&scenario[3..]);
            }
            if o.waypoints > 0 {
                for j in 0..o.lookahead {
                    row.extend([5000.0 + 700.0 * f + j as f32, (0.9 * f) % 6.0 - 3.0]);
                }
                row.push(1.0 + (i % o.waypoints) as f32);
            }
            for j in 0..o.zones {
                let g = f + j as f32;
                row.extend([
                    300.0 + 450.0 * g,
                    (1.3 * g) % 6.0 - 3.0,
                    2000.0 + 150.0 * j as f32,
                ]);
            }
            if let Some((walls, _)) = o.maneuver_margins {
                // The observer's margins at the row's pose.
                let mut m = vec![0.0; o.margins_dim()];
                let p = crate::sim::dubins::Pose {
                    x: f64::from(row[3]),
                    z: f64::from(row[4]),
                    psi: crate::sim::angles::wrap_2pi(f64::from(row[2])),
                };
                walls.margins_after(p, &mut m);
                row.extend(m.iter().map(|&v| v as f32));
            }
            row
        })
        .collect();
    let mut enc = vec![0f32; raw.len() * o.dim()];
    for (r, out) in raw.iter().zip(enc.chunks_mut(o.dim())) {
        let r64: Vec<f64> = r.iter().map(|&v| v as f64).collect();
        o.encode(&r64, out);
    }
    let a = critic.n_actions();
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

/// [`Observer::encode`] as tensor ops, traced into the exported module: angles are
/// wrapped with `remainder` (to [0, 2π) for `paper`; `sin`/`cos` need none), so raw
/// angles may come in any range. The split into `R` columns makes an input of any
/// other width fail with a torch error.
///
/// # Shapes
/// `raw: [B, R]` → `[B, D]` (R, D: the observer's `raw_dim`, `dim`).
pub fn encode_tensor(raw: &Tensor, o: &Observer) -> Tensor {
    let raw = raw.to_kind(Kind::Float);
    let widths = vec![1i64; o.raw_dim()];
    let cols = raw.split_with_sizes(widths.as_slice(), 1);
    let d = &cols[0] / o.d_max;
    let turn = |a: &Tensor| a.remainder(TAU) / TAU;
    let mut out = match o.encoding {
        Encoding::Paper => vec![d, turn(&cols[1]), turn(&cols[2])],
        Encoding::Relative | Encoding::Area => {
            let dpsi = &cols[1] - &cols[2];
            vec![d, dpsi.sin(), dpsi.cos()]
        }
    };
    if o.encoding == Encoding::Area {
        out.extend([&cols[3] / o.half, &cols[4] / o.half]);
    }
    if let Some(scale) = o.wall_clearance {
        // wall_clearance on each axis, as tensor ops.
        for d in [&cols[3], &cols[4]] {
            let gap = (-d.abs() + o.half).clamp_min(0.0);
            out.push(d.sign() * (-gap / scale).exp());
        }
    }
    if let Some((_, scale)) = o.maneuver_margins {
        // The margins are raw fields, computed by the sim crate's observer.
        let at = o.margins_raw_at();
        out.extend((0..o.margins_dim()).map(|k| (&cols[at + k] / scale).clamp(-1.0, 1.0)));
    }
    if o.approach {
        let psi_f = &cols[o.psi_f_at()];
        for a in [psi_f - &cols[2], psi_f - &cols[1]] {
            out.extend([a.sin(), a.cos()]);
        }
    }
    if o.wind_observed {
        let w = &cols[o.wind_at()] / o.v0;
        let rel = &cols[o.wind_at() + 1] - &cols[2];
        out.extend([&w * rel.cos(), &w * rel.sin()]);
    }
    if o.roll_observed {
        let quarter_turn = std::f64::consts::FRAC_PI_2;
        out.extend([
            &cols[o.bank_at()] / quarter_turn,
            &cols[o.bank_at() + 1] / quarter_turn,
        ]);
    }
    if o.waypoints > 0 {
        let at = o.lookahead_at();
        for j in 0..o.lookahead {
            let rel = &cols[at + 2 * j + 1] - &cols[2];
            out.extend([&cols[at + 2 * j] / o.d_max, rel.sin(), rel.cos()]);
        }
        out.push(&cols[o.waypoints_left_at()] / o.waypoints as f64);
    }
    for j in 0..o.zones {
        let at = o.zones_at() + 3 * j;
        let rel = &cols[at + 1] - &cols[2];
        out.extend([
            &cols[at] / o.half,
            rel.sin(),
            rel.cos(),
            &cols[at + 2] / o.half,
        ]);
        if let Some(scale) = o.zone_clearance {
            // zone_clearance's two features, as tensor ops.
            let (e, r) = (cols[at].clamp_min(0.0), &cols[at + 2]);
            let sin = (r / (r + &e).clamp_min(1e-9)).clamp(0.0, 1.0);
            out.extend([sin.asin() / std::f64::consts::FRAC_PI_2, (-e / scale).exp()]);
        }
    }
    Tensor::cat(&out, 1)
}

pub fn export(checkpoint: &Path, out: &Path) -> Result<Sidecar> {
    let (mut critic, cfg) = checkpoint::load_critic(checkpoint)?;
    critic.freeze();
    let task = Task::from_config(&cfg);
    let o = task.observer;
    let example = Tensor::zeros([2, task.raw_dim() as i64], (Kind::Float, Device::Cpu));
    let module = CModule::create_by_tracing("UavPolicy", "forward", &[example], &mut |inputs| {
        vec![critic.forward(&encode_tensor(&inputs[0], &o))]
    })
    .context("tracing the critic failed")?;
    crate::atomic::write_with(out, |tmp| Ok(module.save(tmp)?))?;
    let yaml = cfg.to_yaml();
    let side = Sidecar {
        format: FORMAT.into(),
        version: VERSION,
        input: format!(
            "float32 [B, {}] = ({}); angles from North, positive West, any range",
            task.raw_dim(),
            o.raw_fields().join(", ")
        ),
        output: if cfg.filter.walls == crate::config::WallTest::None {
            "float32 [B, A] Q-values; act with argmax over dim 1".into()
        } else {
            "float32 [B, A] Q-values of the network alone; the policy acts behind the safety filter named in `filter` (uavroute.load_policy composes both)".into()
        },
        raw_fields: o.raw_fields().iter().map(|s| s.to_string()).collect(),
        raw_ranges: o.raw_ranges(),
        actions: task.maneuvers.names(),
        maneuvers: cfg
            .maneuvers
            .list
            .clone()
            .unwrap_or_else(|| default_table(cfg.maneuvers.ny_max)),
        encoding: o.encoding,
        d_max: o.d_max,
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
        filter: cfg.filter.clone(),
        shield: None,
    };
    crate::atomic::write(
        &sidecar_path(out),
        serde_json::to_string_pretty(&side)?.as_bytes(),
    )?;
    Ok(side)
}

/// The observation encoder of the exported policy `policy`'s task ([`encode_tensor`],
/// traced) into `out`: the shared front of a stacked ensemble (scripts/ensemble.py).
/// Returns the raw and encoded widths.
pub fn export_encoder(policy: &Path, out: &Path) -> Result<(usize, usize)> {
    let p = ScriptPolicy::load(policy)?;
    let task = Task::from_config(&p.config()?);
    let o = task.observer;
    let example = Tensor::zeros([2, task.raw_dim() as i64], (Kind::Float, Device::Cpu));
    let module = CModule::create_by_tracing("UavEncoder", "forward", &[example], &mut |inputs| {
        vec![encode_tensor(&inputs[0], &o)]
    })
    .context("tracing the encoder failed")?;
    crate::atomic::write_with(out, |tmp| Ok(module.save(tmp)?))?;
    Ok((task.raw_dim(), task.obs_dim()))
}

/// The raw width the sidecar's task has today (its config's observer).
fn sidecar_raw_dim(side: &Sidecar) -> Result<usize> {
    let cfg = Config::from_yaml(&side.config, &[])
        .map_err(|e| ConfigError(format!("policy sidecar config: {}", e.0)))?;
    Ok(Task::from_config(&cfg).raw_dim())
}

/// An exported policy loaded for evaluation.
pub struct ScriptPolicy {
    module: CModule,
    pub sidecar: Sidecar,
}

impl ScriptPolicy {
    /// Loads `path` and its sidecar, and checks that it maps `[1, R]` to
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
        if let Some(shield) = &sidecar.shield {
            let prior = shield
                .get("pursuit_prior")
                .and_then(|v| v.as_f64())
                .unwrap_or(0.0);
            let keep = shield
                .get("keep_winning_pursuit")
                .and_then(|v| v.as_bool())
                .unwrap_or(false);
            bail!(ConfigError(format!(
                "'{}' is a version-{} policy with the TorchScript wall shield inside its graph, which this version no longer builds: rebuild it from its members with scripts/ensemble.py --set filter.walls=rolling --set filter.pursuit_prior={prior} --set filter.keep_winning_pursuit={keep} (docs/checkpoints.md)",
                sp.display(),
                sidecar.version
            )));
        }
        if sidecar.version < VERSION && sidecar.raw_fields.len() != sidecar_raw_dim(&sidecar)? {
            bail!(ConfigError(format!(
                "'{}' is a version-{} export whose graph computes the maneuver margins itself (since version {VERSION} they are raw fields, and a shielded run's mask is no longer traced in): export it again from its checkpoint with `uavroute export`",
                sp.display(),
                sidecar.version
            )));
        }
        let module = CModule::load_on_device(path, Device::Cpu).map_err(|e| {
            anyhow::anyhow!(
                "'{}' is not a TorchScript module: {}",
                path.display(),
                e.to_string().lines().next().unwrap_or("")
            )
        })?;
        let p = ScriptPolicy { module, sidecar };
        let r = p.raw_dim() as i64;
        let q = p
            .q_values(&Tensor::zeros([1, r], (Kind::Float, Device::Cpu)))
            .map_err(|e| {
                ConfigError(format!(
                    "policy '{}' does not take [B, {r}] raw observations: {e}",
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

    /// The config the policy flies with (its `filter` the sidecar's).
    pub fn config(&self) -> Result<Config> {
        let cfg = Config::from_yaml(&self.sidecar.config, &[])
            .map_err(|e| ConfigError(format!("policy sidecar config: {}", e.0)))?;
        if self.sidecar.version >= VERSION && cfg.filter != self.sidecar.filter {
            bail!(ConfigError(
                "policy sidecar: its `filter` entry and its config's `filter` section disagree: export it again".into()
            ));
        }
        Ok(cfg)
    }

    /// Width of the raw input: the sidecar's raw fields.
    pub fn raw_dim(&self) -> usize {
        self.sidecar.raw_fields.len()
    }

    /// Q-values of raw observations `[B, R]`.
    pub fn q_values(&self, raw: &Tensor) -> Result<Tensor> {
        let out = tch::no_grad(|| self.module.forward_ts(&[raw]))?;
        Ok(out)
    }
}

/// The network's Q-values are the scores the safety filter chooses among.
impl Scorer for ScriptPolicy {
    fn scores(&mut self, obs: &Observations, out: &mut [f64]) -> Result<()> {
        if obs.raw_dim != self.raw_dim() {
            bail!(
                "the exported policy reads {} raw fields, the environment gives {}",
                self.raw_dim(),
                obs.raw_dim
            );
        }
        let raw = Tensor::from_slice(obs.raw).view([obs.n as i64, obs.raw_dim as i64]);
        let q: Vec<f32> = Vec::try_from(self.q_values(&raw)?.flatten(0, -1))?;
        for (dst, &src) in out.iter_mut().zip(&q) {
            *dst = f64::from(src);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "exported".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::checkpoint::{save_policy, Progress};
    use std::f32::consts::TAU as TAU32;

    /// Raw rows with angles far outside [0, 2π), positions inside the area, and the
    /// scenario fields of observer `o`.
    fn raw_rows(o: &Observer) -> Vec<f32> {
        (0..40)
            .flat_map(|i| {
                let f = i as f32;
                let all = [
                    800.0 + 1700.0 * f,
                    -9.0 + 0.47 * f,
                    7.5 - 0.61 * f,
                    -24_000.0 + 1200.0 * f,
                    20_000.0 - 1000.0 * f,
                ];
                let mut row = all[..o.encoding.raw_dim()].to_vec();
                if o.approach {
                    row.push(8.0 - 0.53 * f);
                }
                if o.wind {
                    row.extend([1.2 * f, -6.0 + 0.37 * f]);
                }
                if o.roll {
                    row.extend([-1.2 + 0.06 * f, 1.7 - 0.085 * f]);
                }
                if o.waypoints > 0 {
                    for j in 0..o.lookahead {
                        row.extend([9000.0 - 300.0 * f + j as f32, 2.0 - 0.3 * f]);
                    }
                    row.push(1.0 + (f as usize % o.waypoints) as f32);
                }
                for j in 0..o.zones {
                    let g = f + j as f32;
                    row.extend([500.0 + 100.0 * g, -3.0 + 0.4 * g, 2000.0 + 50.0 * g]);
                }
                // Any values: the encoding only scales and clips them.
                row.extend((0..o.margins_dim()).map(|k| -3000.0 + 260.0 * f + 90.0 * k as f32));
                row
            })
            .collect()
    }

    /// Every encoding, alone and with the scenarios (wind observed and hidden).
    fn configs() -> Vec<Config> {
        let mut out = vec![];
        for enc in [Encoding::Paper, Encoding::Relative, Encoding::Area] {
            for (approach, wind, observed) in [
                (false, false, true),
                (true, false, true),
                (false, true, true),
                (true, true, false),
            ] {
                let mut c = Config::default();
                c.observation.encoding = enc;
                c.scenario.approach.enabled = approach;
                c.scenario.wind.enabled = wind;
                c.scenario.wind.observed = observed;
                out.push(c);
            }
            // Routes and zones, apart and together.
            for (route, zones) in [(true, false), (false, true), (true, true)] {
                let mut c = Config::default();
                c.observation.encoding = enc;
                c.scenario.route.enabled = route;
                c.scenario.route.lookahead = 2;
                c.scenario.zones.enabled = zones;
                out.push(c.clone());
                if zones {
                    c.scenario.zones.clearance_m = Some(1000.0);
                    if enc == Encoding::Area {
                        c.observation.wall_clearance_m = Some(1000.0);
                    }
                    out.push(c);
                }
            }
            // The maneuver margins and the wall shield on a route.
            if enc == Encoding::Area {
                let mut c = Config::default();
                c.observation.encoding = enc;
                c.scenario.route.enabled = true;
                c.observation.wall_clearance_m = Some(1000.0);
                c.observation.maneuver_margins_m = Some(1000.0);
                c.filter.walls = crate::config::WallTest::Instant;
                c.validate().unwrap();
                out.push(c);
            }
            // Roll dynamics, alone and with wind.
            for (wind, observed) in [(false, true), (true, true), (false, false)] {
                let mut c = Config::default();
                c.observation.encoding = enc;
                c.scenario.roll.enabled = true;
                c.scenario.roll.observed = observed;
                c.scenario.wind.enabled = wind;
                out.push(c);
            }
        }
        out
    }

    /// The angle columns of observer `o`'s raw fields.
    fn angle_cols(o: &Observer) -> Vec<usize> {
        let mut cols = vec![1, 2];
        if o.approach {
            cols.push(o.psi_f_at());
        }
        if o.wind {
            cols.push(o.wind_at() + 1);
        }
        cols.extend((0..o.lookahead).map(|j| o.lookahead_at() + 2 * j + 1));
        cols.extend((0..o.zones).map(|j| o.zones_at() + 3 * j + 1));
        cols
    }

    #[test]
    fn the_graph_encodes_as_the_observer_does_for_every_encoding() {
        for cfg in configs() {
            let o = Task::from_config(&cfg).observer;
            let (r, dim) = (o.raw_dim(), o.dim());
            let raw = raw_rows(&o);
            let n = (raw.len() / r) as i64;
            let t = encode_tensor(&Tensor::from_slice(&raw).view([n, r as i64]), &o);
            assert_eq!(t.size(), [n, dim as i64]);
            let got: Vec<f32> = Vec::try_from(t.flatten(0, -1)).unwrap();
            for (row, g) in raw.chunks(r).zip(got.chunks(dim)) {
                let r64: Vec<f64> = row.iter().map(|&v| v as f64).collect();
                let mut want = vec![0f32; dim];
                o.encode(&r64, &mut want);
                for (a, b) in g.iter().zip(&want) {
                    assert!((a - b).abs() < 2e-6, "{o:?}: {g:?} vs {want:?} for {row:?}");
                }
            }
        }
    }

    #[test]
    fn exported_q_values_are_periodic_in_the_angles_for_every_encoding() {
        let d = tempfile::tempdir().unwrap();
        for (k, mut cfg) in configs().into_iter().enumerate() {
            cfg.agent.dueling = cfg.observation.encoding == Encoding::Area;
            cfg.agent.hidden = vec![16];
            let task = Task::from_config(&cfg);
            let o = task.observer;
            let r = o.raw_dim();
            let critic = Critic::new(
                o.dim(),
                &[16],
                task.maneuvers.len(),
                cfg.agent.dueling,
                Device::Cpu,
            );
            let ck = d.path().join(format!("{k}.pt"));
            save_policy(&ck, &cfg, &Progress::default(), &critic).unwrap();
            let out = d.path().join(format!("{k}-policy.pt"));
            let side = export(&ck, &out).unwrap();
            assert_eq!(side.raw_fields, o.raw_fields());
            let p = ScriptPolicy::load(&out).unwrap();
            let raw = raw_rows(&o);
            let n = (raw.len() / r) as i64;
            let q = |rows: &[f32]| -> Vec<f32> {
                let t = Tensor::from_slice(rows).view([n, r as i64]);
                Vec::try_from(p.q_values(&t).unwrap().flatten(0, -1)).unwrap()
            };
            let base = q(&raw);
            if cfg.filter.walls != crate::config::WallTest::None {
                // The graph is the network alone: rows 0.7–1.5 km from the North wall,
                // heading a little either side of it, get the critic's own Q-values,
                // none masked.
                let mut near = raw.clone();
                for (i, row) in near.chunks_mut(r).enumerate() {
                    let f = i as f32;
                    row[2] = 0.8 - 0.1 * f;
                    row[3] = o.half as f32 - 700.0 - 50.0 * f;
                }
                let mut enc = vec![0f32; near.len() / r * o.dim()];
                for (row, e) in near.chunks(r).zip(enc.chunks_mut(o.dim())) {
                    o.encode(&row.iter().map(|&v| v as f64).collect::<Vec<_>>(), e);
                }
                for (a, b) in q(&near).iter().zip(critic.q_values(&enc)) {
                    assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
                }
                assert_eq!(side.filter, cfg.filter);
            }
            for col in angle_cols(&o) {
                for shift in [TAU32, -2.0 * TAU32] {
                    let mut shifted = raw.clone();
                    for row in shifted.chunks_mut(r) {
                        row[col] += shift;
                    }
                    for (a, b) in q(&shifted).iter().zip(&base) {
                        assert!(
                            (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                            "{o:?} col {col} + {shift}"
                        );
                    }
                }
            }
            // ψ = −π/2 straight from atan2 encodes as 3π/2 does.
            let mut a = raw[..r].to_vec();
            let mut b = a.clone();
            a[2] = -std::f32::consts::FRAC_PI_2;
            b[2] = 1.5 * std::f32::consts::PI;
            let one = |row: &[f32]| {
                p.q_values(&Tensor::from_slice(row).view([1, r as i64]))
                    .unwrap()
            };
            let diff = (one(&a) - one(&b)).abs().max().double_value(&[]);
            assert!(diff < 1e-4, "{o:?}: {diff}");
        }
    }
}
