//! `uavroute eval`: the evaluation protocol of SPEC §9 on any policy.

use super::ConfigArgs;
use crate::config::Config;
use crate::evaluate::reference;
use crate::evaluate::report::{self, EvalDoc, FilterReport, Report};
use crate::evaluate::roll_reference::{self, Verdict};
use crate::evaluate::rollout;
use crate::io::load::{LoadedPolicy, FILTER_OFF};
use crate::policy::{applicable_baselines, baseline, Policy};
use crate::seeding::Domain;
use crate::sim::task::{episode_starts, Start, Task};
use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Arguments of `eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// A checkpoint (checkpoint.pt, best.pt), an exported policy (with its .json
    /// sidecar), or a baseline: `pursuit`, `random`, `wind_pursuit` (tasks with wind),
    /// `dubins` (tasks with an approach heading), `shielded_pursuit` (roll
    /// dynamics: pursuit behind the rolling wall shield); on a route `waypoint_pursuit`,
    /// `dubins_route`, `dubins_route_disk`, `dubins_route_search` (with the `area`
    /// encoding); with no-fly zones `zone_gap_pursuit`, `tangent_graph`, `zone_pursuit` (and on a
    /// route `zone_gap_route`, and with the `area` encoding `zone_route_search`).
    #[arg(long)]
    pub policy: String,
    /// Episodes (default: eval.episodes).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Evaluation seed (default: eval.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also evaluate every baseline that applies to the task on the same episodes
    /// (pursuit and random; wind_pursuit with wind; dubins with an approach heading;
    /// the route planners on a route, the zone baselines with zones),
    /// each compared with the policy episode by episode (McNemar's exact test).
    #[arg(long)]
    pub baselines: bool,
    /// Skip the minimum-time reference.
    #[arg(long)]
    pub no_reference: bool,
    /// Report file.
    #[arg(long, default_value = "eval.json")]
    pub out: PathBuf,
    /// Write the trajectories of the first N episodes to trajectories.json beside the
    /// report, for scripts/plot_trajectories.py (whose `--episodes` picks among them).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub trajectories: usize,
}

fn rep_has_filter(r: &Report) -> bool {
    r.filter.is_some()
}

/// The network-alone row's name: with the instant filter the network was trained
/// behind it, so with it off the network meets states it never learned from.
fn alone_note(cfg: &Config) -> String {
    if cfg.filter.walls == crate::config::WallTest::Instant {
        " (network alone; trained behind the filter, so off its training distribution)".into()
    } else {
        " (network alone)".into()
    }
}

/// The references of the episodes: the minimum-time reference, and with roll
/// dynamics the lag-aware verdicts on its winnable episodes.
struct References {
    times: Vec<Option<f64>>,
    rolling: Option<Vec<Option<Verdict>>>,
}

fn evaluate(
    policy: &mut dyn Policy,
    task: &Task,
    starts: &[Start],
    refs: Option<&References>,
    cfg: &Config,
    record: &[usize],
) -> Result<(Report, rollout::Rollout)> {
    let r = rollout::run(task, policy, starts.to_vec(), cfg.eval.num_envs, record)?;
    let times = refs.map(|r| r.times.as_slice());
    let mut rep = report::report_for(task, &policy.name(), &r.ends, times);
    // Counted before the latency runs add decisions of their own.
    rep.filter = policy
        .interventions()
        .map(|(name, c)| FilterReport::new(name, c));
    if let Some(v) = refs.and_then(|r| r.rolling.as_deref()) {
        report::add_rolling(&mut rep, &r.ends, v);
    }
    crate::runtime::configure_torch(1);
    rep.latency = Some(report::latency(
        task,
        policy,
        starts,
        1024.min(starts.len().max(1)),
        5000,
    )?);
    Ok((rep, r))
}

pub fn run(a: EvalArgs) -> Result<()> {
    // --episodes and --seed are overrides like any --set, applied before the policy is
    // built, so a seeded baseline (random) draws from the asked seed too.
    let mut args = a.cfg.clone();
    if let Some(n) = a.episodes {
        args.set.push(format!("eval.episodes={n}"));
    }
    if let Some(s) = a.seed {
        args.set.push(format!("eval.seed={s}"));
    }
    let LoadedPolicy {
        mut policy,
        config: cfg,
        learned,
    } = args.policy(&a.policy)?;
    cfg.validate()?;
    let task = Task::from_config(&cfg);
    let starts = episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes);
    let refs = if a.no_reference || !reference::exists(&task) {
        None
    } else {
        Some(cached_reference(&cfg, &task, &starts))
    };
    let record: Vec<usize> = (0..a.trajectories.min(starts.len())).collect();
    let mut reports = vec![];
    let (rep, roll) = evaluate(
        policy.as_mut(),
        &task,
        &starts,
        refs.as_ref(),
        &cfg,
        &record,
    )?;
    let name = rep.policy.clone();
    reports.push(rep);
    if learned && !rep_has_filter(&reports[0]) {
        // Nothing on top: the network decides every action, and the column says so.
        reports[0].policy = format!("{name} (network alone: no filter)");
    }
    if learned && rep_has_filter(&reports[0]) {
        // What decided: the same network with the filter off, on the same episodes.
        let mut alone = args.clone();
        alone.set.extend(FILTER_OFF.iter().map(|s| s.to_string()));
        let mut p = alone.policy(&a.policy)?.policy;
        let (mut rep, r) = evaluate(p.as_mut(), &task, &starts, refs.as_ref(), &cfg, &[])?;
        rep.policy = format!("{}{}", p.name(), alone_note(&cfg));
        rep.paired = Some(report::paired(&name, &roll.ends, &r.ends));
        reports.push(rep);
    }
    if a.baselines {
        for b in applicable_baselines(&task) {
            let mut p = baseline(b, &task, cfg.eval.seed)?.expect("a listed baseline");
            let (mut rep, r) = evaluate(p.as_mut(), &task, &starts, refs.as_ref(), &cfg, &[])?;
            rep.paired = Some(report::paired(&name, &roll.ends, &r.ends));
            reports.push(rep);
        }
    }
    print!("{}", report::table(&reports));
    let doc = EvalDoc::new(&a.policy, &cfg, reports);
    crate::atomic::write(&a.out, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    println!("report: {}", a.out.display());
    if a.trajectories > 0 {
        let path = a.out.with_file_name("trajectories.json");
        let doc = rollout::trajectories_json(
            &task,
            &roll,
            &record,
            refs.as_ref().map(|r| r.times.as_slice()),
        );
        crate::atomic::write(&path, serde_json::to_string(&doc)?.as_bytes())?;
        println!("trajectories: {}", path.display());
    }
    Ok(())
}

/// The references depend only on the task and the episode list: cached in
/// `<logging.runs_dir>/.reference-cache/`, with a progress bar on a terminal.
fn cached_reference(cfg: &Config, task: &Task, starts: &[Start]) -> References {
    let pb = if std::io::stderr().is_terminal() {
        ProgressBar::new(starts.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("minimum-time reference [{bar:30}] {pos}/{len} ETA {eta}")
            .expect("template"),
    );
    let dir = Path::new(&cfg.logging.runs_dir).join(".reference-cache");
    let times = reference::cached_times(&dir, cfg, task, cfg.eval.seed, starts, |done| {
        pb.set_position(done as u64)
    });
    pb.finish_and_clear();
    let rolling = roll_reference::applies(task)
        .then(|| roll_reference::cached_verdicts(&dir, cfg, task, cfg.eval.seed, starts, &times));
    References { times, rolling }
}
