//! `uavroute simulate`: explore the environment with a baseline.

use super::ConfigArgs;
use crate::evaluate::policy::{Policy, PursuitPolicy, RandomPolicy};
use crate::evaluate::rollout::{self, episode_starts};
use crate::seeding::Domain;
use crate::sim::env::{Start, Task};
use anyhow::{bail, Result};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// `pursuit` or `random`.
    #[arg(long, default_value = "pursuit")]
    pub policy: String,
    /// Seed of the random start (ignored with --start).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start as `north_m,east_m,heading_deg` (heading from North, positive West).
    #[arg(long, value_name = "N,E,DEG", allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Trajectory CSV to write.
    #[arg(long, default_value = "trajectory.csv")]
    pub out: PathBuf,
}

fn parse_start(s: &str) -> Result<Start> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            crate::config::ConfigError(format!(
                "--start '{s}' must be three numbers north_m,east_m,heading_deg"
            ))
        })?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!(crate::config::ConfigError(format!(
            "--start '{s}' must be three finite numbers north_m,east_m,heading_deg"
        )));
    }
    Ok(Start {
        x: v[0],
        z: v[1],
        psi: v[2].to_radians(),
    })
}

pub fn run(a: SimulateArgs) -> Result<()> {
    let cfg = a.cfg.load()?;
    let task = Task::from_config(&cfg);
    let start = match &a.start {
        Some(s) => parse_start(s)?,
        None => episode_starts(&task, a.seed, Domain::Eval, 1)[0],
    };
    let mut policy: Box<dyn Policy> = match a.policy.as_str() {
        "pursuit" => Box::new(PursuitPolicy::new(&task)),
        "random" => Box::new(RandomPolicy::new(task.maneuvers.len(), a.seed)),
        p => bail!(crate::config::ConfigError(format!(
            "--policy '{p}' is not one of: pursuit, random"
        ))),
    };
    let r = rollout::run(&task, policy.as_mut(), vec![start], 1, &[0])?;
    let end = r.ends[0];
    let names = task.maneuvers.names();
    let mut f = std::io::BufWriter::new(std::fs::File::create(&a.out)?);
    writeln!(f, "step,north_m,east_m,psi_rad,action,reward")?;
    for (k, p) in r.trajectories[&0].iter().enumerate() {
        let act = names.get(p.action).map(String::as_str).unwrap_or("start");
        writeln!(
            f,
            "{k},{:.3},{:.3},{:.6},{act},{:.6}",
            p.north, p.east, p.psi, p.reward
        )?;
    }
    f.flush()?;
    println!(
        "{}: {} after {} steps, return {:.3}; trajectory in {}",
        policy.name(),
        end.outcome.name(),
        end.steps,
        end.ret,
        a.out.display()
    );
    Ok(())
}
