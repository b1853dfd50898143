//! `uavroute simulate`: fly one episode with any policy `eval` takes, write its
//! trajectory, and optionally draw it (`scripts/plot_trajectories.py`).

use super::ConfigArgs;
use crate::evaluate::rollout;
use crate::io::load::LoadedPolicy;
use crate::seeding::Domain;
use crate::sim::task::{episode_starts, Start, Task};
use anyhow::{bail, Context, Result};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// A checkpoint (checkpoint.pt, best.pt), an exported policy (with its .json
    /// sidecar), or a baseline: `pursuit`, `random`, `wind_pursuit`, `dubins`.
    #[arg(long, default_value = "pursuit")]
    pub policy: String,
    /// Seed of the random start (ignored with --start).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start as `north_m,east_m,heading_deg` (heading from North, positive West).
    #[arg(long, value_name = "N,E,DEG", allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Required arrival heading ψ_f, degrees (approach scenario; default: the seed's
    /// draw, or scenario.approach.heading_deg).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub arrival_heading: Option<f64>,
    /// Wind as `speed_mps,direction_deg` (where it blows to; wind scenario; default:
    /// the seed's draw, or the config's fixed wind).
    #[arg(long, value_name = "W,DEG", allow_hyphen_values = true)]
    pub wind: Option<String>,
    /// Trajectory CSV to write.
    #[arg(long, default_value = "trajectory.csv")]
    pub out: PathBuf,
    /// Also draw the episode into this PNG (and an SVG beside it), with
    /// scripts/plot_trajectories.py run by `.venv/bin/python` (or $UAVROUTE_PYTHON).
    #[arg(long, value_name = "PNG")]
    pub plot: Option<PathBuf>,
}

/// `--arrival-heading` and `--wind` on top of the episode's drawn conditions.
fn set_conditions(a: &SimulateArgs, task: &Task, start: &mut Start) -> Result<()> {
    let usage = |m: String| crate::config::ConfigError(m);
    if let Some(h) = a.arrival_heading {
        if task.scenario.approach.is_none() || !h.is_finite() {
            bail!(usage(format!(
                "--arrival-heading {h} needs a finite angle and the approach scenario (scenario.approach.enabled=true)"
            )));
        }
        start.cond.psi_f = h.to_radians();
    }
    if let Some(w) = &a.wind {
        let v: Vec<f64> = w.split(',').filter_map(|p| p.trim().parse().ok()).collect();
        let ok = v.len() == 2 && v.iter().all(|x| x.is_finite()) && (0.0..task.v0).contains(&v[0]);
        if task.scenario.wind.is_none() || !ok {
            bail!(usage(format!(
                "--wind '{w}' must be speed_mps,direction_deg with 0 <= speed < v0 = {}, and needs the wind scenario (scenario.wind.enabled=true)",
                task.v0
            )));
        }
        start.cond.wind_speed = v[0];
        start.cond.wind_dir = v[1].to_radians();
    }
    Ok(())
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
    Ok(Start::at(v[0], v[1], v[2].to_radians()))
}

pub fn run(a: SimulateArgs) -> Result<()> {
    let LoadedPolicy {
        mut policy,
        config: cfg,
        ..
    } = a.cfg.policy(&a.policy)?;
    let task = Task::from_config(&cfg);
    let drawn = episode_starts(&task, a.seed, Domain::Eval, 1)[0];
    let mut start = match &a.start {
        Some(s) => Start {
            cond: drawn.cond,
            ..parse_start(s)?
        },
        None => drawn,
    };
    set_conditions(&a, &task, &mut start)?;
    let r = rollout::run(&task, policy.as_mut(), vec![start], 1, &[0])?;
    let end = r.ends[0];
    let names = task.maneuvers.names();
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&a.out)
            .with_context(|| format!("cannot write '{}'", a.out.display()))?,
    );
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
    if let Some(png) = &a.plot {
        let json = a.out.with_extension("json");
        let doc = rollout::trajectories_json(&task, &r, &[0], None);
        crate::atomic::write(&json, serde_json::to_string(&doc)?.as_bytes())?;
        plot(&json, png)?;
        println!("figure: {}", png.display());
    }
    Ok(())
}

/// The plotting script's path inside the repository.
const PLOT_SCRIPT: &str = "scripts/plot_trajectories.py";

/// The repository that holds the plotting script, found at run time (a binary may have
/// been built elsewhere or moved): `UAVROUTE_ROOT`, else the nearest folder above the
/// executable, else above the working directory, that holds [`PLOT_SCRIPT`].
fn project_root() -> Result<PathBuf> {
    if let Some(root) = std::env::var_os("UAVROUTE_ROOT") {
        return Ok(PathBuf::from(root));
    }
    let exe = std::env::current_exe().ok();
    let cwd = std::env::current_dir().ok();
    [exe, cwd]
        .into_iter()
        .flatten()
        .find_map(|p| {
            p.ancestors()
                .find(|d| d.join(PLOT_SCRIPT).is_file())
                .map(Path::to_path_buf)
        })
        .ok_or_else(|| {
            anyhow::anyhow!(
                "--plot cannot find {PLOT_SCRIPT} above the executable or the working directory: run from the repository, or set UAVROUTE_ROOT to it"
            )
        })
}

/// Draws a trajectories file with the project's plotting script.
fn plot(json: &Path, png: &Path) -> Result<()> {
    let root = project_root()?;
    let python = std::env::var_os("UAVROUTE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    let stem = png.with_extension("");
    let out = std::process::Command::new(&python)
        .arg(root.join(PLOT_SCRIPT))
        .arg(json)
        .arg("--out")
        .arg(&stem)
        .arg("--n")
        .arg("1")
        .output()
        .with_context(|| {
            format!(
                "--plot needs Python with matplotlib: '{}' did not start (run scripts/setup.sh, or set UAVROUTE_PYTHON)",
                python.display()
            )
        })?;
    if !out.status.success() {
        bail!(
            "scripts/plot_trajectories.py failed: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    Ok(())
}
