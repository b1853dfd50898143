//! The evaluation protocol (SPEC §9, paper §IV.C): greedy episodes from a fixed seed,
//! success with a Wilson interval, failures by cause, steps to success, decision
//! latency, and the gap to the minimum-time reference.

use crate::evaluate::roll_reference::Verdict;
use crate::policy::Policy;
use crate::sim::batch::{EnvBatch, EpisodeEnd};

use crate::sim::task::{Outcome, Start, Task};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Wilson score interval for `k` successes in `n` trials at z = 1.96 (95%).
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, 1.959_964);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// `q`-quantile (0..1) of sorted values, nearest rank.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

/// Summary statistics of a sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Dist {
    pub mean: f64,
    pub median: f64,
    pub p90: f64,
}

fn dist(mut v: Vec<f64>) -> Option<Dist> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(Dist {
        mean: v.iter().sum::<f64>() / v.len() as f64,
        median: quantile(&v, 0.5),
        p90: quantile(&v, 0.9),
    })
}

/// Comparison with the minimum-time reference.
#[derive(Debug, Clone, Serialize)]
pub struct RefGap {
    /// Episodes the reference can win.
    pub winnable: usize,
    pub winnable_fraction: f64,
    /// The policy's success rate among the winnable episodes.
    pub success_among_winnable: f64,
    /// `steps·Ts / reference time` over the policy's wins on winnable episodes.
    pub time_ratio: Option<Dist>,
    /// Mean of `⌈t/Ts⌉·Ts / t` over the same wins: success is checked at decision
    /// steps and the reference time t is continuous, so this is the least mean time
    /// ratio any policy could have on these wins (1.006 on the default evaluation set).
    pub time_ratio_floor: Option<f64>,
    /// Wins on episodes the reference calls unwinnable. Non-zero means the reference
    /// is wrong (it missed a path), never that the policy is better than optimal.
    pub wins_on_unwinnable: usize,
    /// Wins faster than the reference (time ratio < 1): likewise a reference failure,
    /// unless the reference is only a feasible path (`feasible_only`).
    pub faster_than_reference: usize,
    /// The reference is a feasible path, not a lower bound (routes, SPEC §13.1): a
    /// policy may beat it, and `faster_than_reference` counts how often.
    pub feasible_only: bool,
    /// "Winnable" means that some baseline wins the episode (zones, SPEC §13.2), so
    /// `wins_on_unwinnable` counts the wins no baseline has, not reference errors.
    #[serde(default)]
    pub winnable_by_baselines: bool,
    /// "Winnable" means that the joint planner's reference completes the route (routes
    /// with zones): its failures include routes no aircraft can complete.
    #[serde(default)]
    pub winnable_by_planner: bool,
    /// With roll dynamics: the episodes an aircraft that rolls can win
    /// ([`crate::evaluate::roll_reference`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rolling: Option<RollingGap>,
}

/// The reference's winnable episodes less those the lag-aware search proved that no
/// rolling aircraft can win (SPEC §12.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RollingGap {
    /// Episodes a rolling aircraft can win (proven, or undecided).
    pub winnable: usize,
    pub winnable_fraction: f64,
    /// Reference-winnable episodes proven unwinnable with the roll-in.
    pub unwinnable: usize,
    /// Reference-winnable episodes the search left undecided, counted as winnable.
    pub undecided: usize,
    /// The policy's success rate among the `winnable` episodes.
    pub success_among_winnable: f64,
    /// Wins on episodes proven unwinnable. In the simulator and roll model the search
    /// flew, non-zero would mean the search is wrong; on another flight model (JSBSim,
    /// an instant bank) it counts the wins the searched model calls impossible.
    pub wins_on_unwinnable: usize,
}

/// Adds the lag-aware reference to `rep` (which has the instant-bank reference):
/// `verdicts[i]` is the search's verdict on episode i, `None` where the reference
/// cannot win it.
pub fn add_rolling(rep: &mut Report, ends: &[EpisodeEnd], verdicts: &[Option<Verdict>]) {
    let Some(g) = rep.reference.as_mut() else {
        return;
    };
    let count = |v: Verdict| verdicts.iter().filter(|&&x| x == Some(v)).count();
    let can: Vec<usize> = (0..ends.len())
        .filter(|&i| matches!(verdicts[i], Some(Verdict::Winnable | Verdict::Undecided)))
        .collect();
    let won = |i: &&usize| ends[**i].outcome == Outcome::Success;
    g.rolling = Some(RollingGap {
        winnable: can.len(),
        winnable_fraction: can.len() as f64 / ends.len().max(1) as f64,
        unwinnable: count(Verdict::Unwinnable),
        undecided: count(Verdict::Undecided),
        success_among_winnable: can.iter().filter(won).count() as f64 / can.len().max(1) as f64,
        wins_on_unwinnable: (0..ends.len())
            .filter(|&i| verdicts[i] == Some(Verdict::Unwinnable))
            .filter(|&i| ends[i].outcome == Outcome::Success)
            .count(),
    });
}

/// Decision cost of the policy.
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// One state, forward + argmax, after warm-up, µs.
    pub single_p50_us: f64,
    pub single_p99_us: f64,
    /// The slowest single-state decision measured, µs.
    pub single_max_us: f64,
    /// Batch size of the batched measurement.
    pub batch: usize,
    pub batched_decisions_per_s: f64,
}

/// The full report of one policy on one episode list.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub policy: String,
    pub episodes: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub success_ci95: (f64, f64),
    pub failures: BTreeMap<String, usize>,
    pub steps_to_success: Option<Dist>,
    pub mean_return: f64,
    pub reference: Option<RefGap>,
    pub latency: Option<Latency>,
    /// For a baseline evaluated beside a policy: the policy against it, episode by
    /// episode (`eval --baselines`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paired: Option<Paired>,
    /// For a policy behind a safety filter: what the filter changed (`crate::filter`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filter: Option<FilterReport>,
}

/// What a safety filter changed over an evaluation: the share of decisions and of
/// episodes where the flown maneuver is not the wrapped policy's, by cause.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FilterReport {
    /// The filter's wall test and parameters.
    pub filter: String,
    #[serde(flatten)]
    pub counts: crate::filter::Interventions,
    /// Changed decisions over all decisions.
    pub changed_share: f64,
    /// Episodes with a changed decision over all episodes.
    pub episodes_changed_share: f64,
}

impl FilterReport {
    /// The report of `counts` for the filter described as `filter`.
    pub fn new(filter: String, counts: crate::filter::Interventions) -> FilterReport {
        let share = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        FilterReport {
            filter,
            changed_share: share(counts.changed(), counts.decisions),
            episodes_changed_share: share(counts.episodes_changed, counts.episodes),
            counts,
        }
    }
}

/// Two policies on the same episodes (SPEC §11): the episodes only one of them wins,
/// McNemar's exact test on those, and the times on the episodes both win.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Paired {
    /// The policy (`a`) the row compares with (`b`, the report's own policy).
    pub against: String,
    pub both_win: usize,
    pub only_a_wins: usize,
    pub only_b_wins: usize,
    /// Two-sided exact p-value of "a and b win equally often" given the discordant
    /// episodes.
    pub mcnemar_p: f64,
    /// Mean decisions to success of a and of b on the episodes both win.
    pub mean_steps_both: Option<(f64, f64)>,
}

/// Two-sided exact McNemar p-value for `b` and `c` discordant episodes: under the null
/// each discordant episode goes either way with probability ½, so it is the binomial
/// test `min(1, 2·P(X ≤ min(b, c)))`, X ~ Bin(b + c, ½).
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    // P(X = k) in logs: ln C(n, k) − n ln 2, summed from k = 0.
    let ln_fact = |m: usize| (1..=m).map(|i| (i as f64).ln()).sum::<f64>();
    let (ln_n, ln2) = (ln_fact(n), std::f64::consts::LN_2);
    let tail: f64 = (0..=b.min(c))
        .map(|k| (ln_n - ln_fact(k) - ln_fact(n - k) - n as f64 * ln2).exp())
        .sum();
    (2.0 * tail).min(1.0)
}

/// Policy `a` (`a_name`) against `b` on the same episodes, in list order.
pub fn paired(a_name: &str, a: &[EpisodeEnd], b: &[EpisodeEnd]) -> Paired {
    assert_eq!(a.len(), b.len(), "paired episodes");
    let won = |e: &EpisodeEnd| e.outcome == Outcome::Success;
    let both: Vec<(u32, u32)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| won(x) && won(y))
        .map(|(x, y)| (x.steps, y.steps))
        .collect();
    let only_a = a.iter().zip(b).filter(|(x, y)| won(x) && !won(y)).count();
    let only_b = a.iter().zip(b).filter(|(x, y)| !won(x) && won(y)).count();
    let k = both.len() as f64;
    Paired {
        against: a_name.to_string(),
        both_win: both.len(),
        only_a_wins: only_a,
        only_b_wins: only_b,
        mcnemar_p: mcnemar_exact(only_a, only_b),
        mean_steps_both: (!both.is_empty()).then(|| {
            (
                both.iter().map(|p| f64::from(p.0)).sum::<f64>() / k,
                both.iter().map(|p| f64::from(p.1)).sum::<f64>() / k,
            )
        }),
    }
}

/// The `eval.json` document: which policy, on which episodes, and one report per policy.
#[derive(Debug, Clone, Serialize)]
pub struct EvalDoc {
    pub policy: String,
    pub seed: u64,
    pub episodes: usize,
    /// FNV-1a of the effective config's YAML.
    pub config_hash: String,
    pub reports: Vec<Report>,
}

impl EvalDoc {
    /// The document of `reports` made under `cfg`.
    pub fn new(policy: &str, cfg: &crate::config::Config, reports: Vec<Report>) -> EvalDoc {
        EvalDoc {
            policy: policy.to_string(),
            seed: cfg.eval.seed,
            episodes: cfg.eval.episodes,
            config_hash: crate::fingerprint::fnv1a(cfg.to_yaml().as_bytes()),
            reports,
        }
    }
}

/// [`report`] for `task`'s episodes: its decision period, and on a route a reference
/// marked as only feasible.
pub fn report_for(
    task: &crate::sim::task::Task,
    policy: &str,
    ends: &[EpisodeEnd],
    reference: Option<&[Option<f64>]>,
) -> Report {
    let mut rep = report(policy, ends, task.dt, reference);
    if let Some(g) = rep.reference.as_mut() {
        g.feasible_only = task.scenario.route.is_some();
        let zones = task.scenario.zones.is_some();
        g.winnable_by_baselines = zones && task.scenario.route.is_none();
        g.winnable_by_planner = zones && task.scenario.route.is_some();
    }
    rep
}

/// Builds the report from episode ends (in list order) and optional reference times.
pub fn report(
    name: &str,
    ends: &[EpisodeEnd],
    dt: f64,
    reference: Option<&[Option<f64>]>,
) -> Report {
    let n = ends.len();
    let wins: Vec<&EpisodeEnd> = ends
        .iter()
        .filter(|e| e.outcome == Outcome::Success)
        .collect();
    let mut failures = BTreeMap::new();
    for o in Outcome::ALL.iter().filter(|&&o| o != Outcome::Success) {
        failures.insert(
            o.name().to_string(),
            ends.iter().filter(|e| e.outcome == *o).count(),
        );
    }
    let gap = reference.map(|r| {
        let winnable: Vec<usize> = (0..n).filter(|&i| r[i].is_some()).collect();
        let won: Vec<usize> = winnable
            .iter()
            .copied()
            .filter(|&i| ends[i].outcome == Outcome::Success)
            .collect();
        let won_times: Vec<(f64, f64)> = won
            .iter()
            .filter_map(|&i| r[i].filter(|&t| t > 0.0).map(|t| (ends[i].steps as f64, t)))
            .collect();
        let ratios: Vec<f64> = won_times.iter().map(|&(k, t)| k * dt / t).collect();
        // 1e-9 of slack: a reference time of exactly k decisions needs k of them.
        let floors: Vec<f64> = won_times
            .iter()
            .map(|&(_, t)| (t / dt - 1e-9).ceil() * dt / t)
            .collect();
        RefGap {
            winnable: winnable.len(),
            winnable_fraction: winnable.len() as f64 / n.max(1) as f64,
            success_among_winnable: won.len() as f64 / winnable.len().max(1) as f64,
            wins_on_unwinnable: (0..n)
                .filter(|&i| r[i].is_none() && ends[i].outcome == Outcome::Success)
                .count(),
            // Decision times are whole steps, the reference's continuous: 1e-9 of slack.
            faster_than_reference: ratios.iter().filter(|&&q| q < 1.0 - 1e-9).count(),
            feasible_only: false,
            winnable_by_baselines: false,
            winnable_by_planner: false,
            rolling: None,
            time_ratio: dist(ratios),
            time_ratio_floor: (!floors.is_empty())
                .then(|| floors.iter().sum::<f64>() / floors.len() as f64),
        }
    });
    Report {
        policy: name.to_string(),
        episodes: n,
        successes: wins.len(),
        success_rate: wins.len() as f64 / n.max(1) as f64,
        success_ci95: wilson(wins.len(), n),
        failures,
        steps_to_success: dist(wins.iter().map(|e| e.steps as f64).collect()),
        mean_return: ends.iter().map(|e| e.ret).sum::<f64>() / n.max(1) as f64,
        reference: gap,
        latency: None,
        paired: None,
        filter: None,
    }
}

/// Measures decision latency: single-state p50/p99/max over `reps` calls (over the first
/// 256 starts' states in turn) after warm-up,
/// and batched decisions per second at batch size `batch`.
pub fn latency(
    task: &Task,
    policy: &mut dyn Policy,
    starts: &[Start],
    batch: usize,
    reps: usize,
) -> anyhow::Result<Latency> {
    // One state per call, in turn over the first starts: a filter's cost depends on the
    // state (a flight near a wall, a continuation), so one state would say little.
    let ones: Vec<EnvBatch> = starts
        .iter()
        .take(256)
        .map(|s| EnvBatch::with_starts(task.clone(), 1, vec![*s]))
        .collect();
    let mut a = [0usize];
    for one in ones.iter().cycle().take(200) {
        policy.act(&one.observations(), &mut a)?;
    }
    let mut times = Vec::with_capacity(reps);
    for one in ones.iter().cycle().take(reps) {
        let t = Instant::now();
        policy.act(&one.observations(), &mut a)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    let many: Vec<Start> = (0..batch).map(|i| starts[i % starts.len()]).collect();
    let big = EnvBatch::with_starts(task.clone(), batch, many);
    let mut acts = vec![0usize; batch];
    policy.act(&big.observations(), &mut acts)?;
    let rounds = (200_000 / batch).clamp(5, 2000);
    let t = Instant::now();
    for _ in 0..rounds {
        policy.act(&big.observations(), &mut acts)?;
    }
    let per_s = (rounds * batch) as f64 / t.elapsed().as_secs_f64();
    Ok(Latency {
        single_p50_us: quantile(&times, 0.5),
        single_p99_us: quantile(&times, 0.99),
        single_max_us: times.iter().copied().fold(0.0, f64::max),
        batch,
        batched_decisions_per_s: per_s,
    })
}

fn rolling(r: &Report) -> Option<&RollingGap> {
    r.reference.as_ref().and_then(|g| g.rolling.as_ref())
}

/// The terminal table of several reports side by side.
pub fn table(reports: &[Report]) -> String {
    let mut rows: Vec<(String, Vec<String>)> = vec![];
    let pct = |x: f64| format!("{:.2}%", 100.0 * x);
    let opt = |d: Option<Dist>, f: &dyn Fn(&Dist) -> f64, prec: usize| {
        d.map(|d| format!("{:.*}", prec, f(&d)))
            .unwrap_or_else(|| "-".into())
    };
    let mut add = |name: &str, f: &dyn Fn(&Report) -> String| {
        rows.push((name.to_string(), reports.iter().map(f).collect()));
    };
    add("episodes", &|r| r.episodes.to_string());
    add("success", &|r| pct(r.success_rate));
    add("  95% CI", &|r| {
        format!(
            "{:.2}–{:.2}%",
            100.0 * r.success_ci95.0,
            100.0 * r.success_ci95.1
        )
    });
    for cause in ["left_area", "left_envelope", "timeout", "entered_zone"] {
        add(&format!("  {cause}"), &|r| {
            r.failures.get(cause).copied().unwrap_or(0).to_string()
        });
    }
    add("steps to success: mean", &|r| {
        opt(r.steps_to_success, &|d| d.mean, 1)
    });
    add("  median", &|r| opt(r.steps_to_success, &|d| d.median, 0));
    add("  p90", &|r| opt(r.steps_to_success, &|d| d.p90, 0));
    add("mean return", &|r| format!("{:.3}", r.mean_return));
    // One word, one meaning: the denominator is named by what decides it.
    let denominator = match reports.iter().find_map(|r| r.reference.as_ref()) {
        Some(g) if g.winnable_by_baselines => "won by some baseline",
        Some(g) if g.winnable_by_planner => "completed by the reference",
        Some(g) if g.feasible_only => "not lost to a wall",
        _ => "reference-winnable",
    };
    add(denominator, &|r| {
        r.reference
            .as_ref()
            .map(|g| pct(g.winnable_fraction))
            .unwrap_or("-".into())
    });
    add(&format!("success where {denominator}"), &|r| {
        r.reference
            .as_ref()
            .map(|g| pct(g.success_among_winnable))
            .unwrap_or("-".into())
    });
    add("reference failures", &|r| {
        r.reference
            .as_ref()
            .map(|g| match (g.feasible_only, g.winnable_by_baselines) {
                (true, _) => format!(
                    "{} won unwinnable; {} faster (feasible path, not a bound)",
                    g.wins_on_unwinnable, g.faster_than_reference
                ),
                (false, true) => format!(
                    "{} wins no baseline has; {} faster",
                    g.wins_on_unwinnable, g.faster_than_reference
                ),
                (false, false) => format!(
                    "{} won unwinnable, {} faster",
                    g.wins_on_unwinnable, g.faster_than_reference
                ),
            })
            .unwrap_or("-".into())
    });
    if reports.iter().any(|r| rolling(r).is_some()) {
        add("rolling aircraft can win", &|r| {
            rolling(r)
                .map(|g| {
                    format!(
                        "{} ({} proven not, {} undecided)",
                        pct(g.winnable_fraction),
                        g.unwinnable,
                        g.undecided
                    )
                })
                .unwrap_or("-".into())
        });
        add("success where it can win", &|r| {
            rolling(r)
                .map(|g| pct(g.success_among_winnable))
                .unwrap_or("-".into())
        });
    }
    add("time / reference: mean", &|r| {
        r.reference
            .as_ref()
            .map(|g| opt(g.time_ratio, &|d| d.mean, 4))
            .unwrap_or("-".into())
    });
    add("  p90", &|r| {
        r.reference
            .as_ref()
            .map(|g| opt(g.time_ratio, &|d| d.p90, 4))
            .unwrap_or("-".into())
    });
    add("  floor (whole decisions)", &|r| {
        r.reference
            .as_ref()
            .and_then(|g| g.time_ratio_floor)
            .map(|f| format!("{f:.4}"))
            .unwrap_or("-".into())
    });
    let paired =
        |r: &Report, f: &dyn Fn(&Paired) -> String| r.paired.as_ref().map(f).unwrap_or("-".into());
    add("paired: policy-only / this-only wins", &|r| {
        paired(r, &|p| format!("{} / {}", p.only_a_wins, p.only_b_wins))
    });
    add("  McNemar exact p", &|r| {
        paired(r, &|p| format!("{:.3}", p.mcnemar_p))
    });
    add("  steps on both-won: policy / this", &|r| {
        paired(r, &|p| {
            p.mean_steps_both
                .map(|(a, b)| format!("{a:.2} / {b:.2}"))
                .unwrap_or("-".into())
        })
    });
    if reports.iter().any(|r| r.filter.is_some()) {
        let filt = |r: &Report, f: &dyn Fn(&FilterReport) -> String| {
            r.filter.as_ref().map(f).unwrap_or("-".into())
        };
        let share = |x: f64| format!("{:.3}%", 100.0 * x);
        add("filter changed: decisions", &|r| {
            filt(r, &|f| {
                format!("{} ({})", f.counts.changed(), share(f.changed_share))
            })
        });
        add("  by mask / prior / keep rule", &|r| {
            filt(r, &|f| {
                format!(
                    "{} / {} / {}",
                    f.counts.by_mask, f.counts.by_prior, f.counts.by_keep
                )
            })
        });
        add("  episodes", &|r| {
            filt(r, &|f| {
                format!(
                    "{} ({})",
                    f.counts.episodes_changed,
                    share(f.episodes_changed_share)
                )
            })
        });
        add("  no safe action (all let through)", &|r| {
            filt(r, &|f| f.counts.no_safe_action.to_string())
        });
    }
    add("latency p50 (µs)", &|r| {
        r.latency
            .as_ref()
            .map(|l| format!("{:.1}", l.single_p50_us))
            .unwrap_or("-".into())
    });
    add("latency p99 (µs)", &|r| {
        r.latency
            .as_ref()
            .map(|l| format!("{:.1}", l.single_p99_us))
            .unwrap_or("-".into())
    });
    add("latency max (µs)", &|r| {
        r.latency
            .as_ref()
            .map(|l| format!("{:.1}", l.single_max_us))
            .unwrap_or("-".into())
    });
    add("batched decisions/s", &|r| {
        r.latency
            .as_ref()
            .map(|l| format!("{:.3e} (B={})", l.batched_decisions_per_s, l.batch))
            .unwrap_or("-".into())
    });
    let w0 = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let wc: Vec<usize> = (0..reports.len())
        .map(|j| {
            rows.iter()
                .map(|r| r.1[j].chars().count())
                .max()
                .unwrap_or(0)
                .max(reports[j].policy.len())
        })
        .collect();
    let mut s = format!("{:w0$}", "");
    for (j, r) in reports.iter().enumerate() {
        s += &format!("  {:>w$}", r.policy, w = wc[j]);
    }
    s.push('\n');
    for (name, cells) in rows {
        s += &format!("{name:w0$}");
        for (j, c) in cells.iter().enumerate() {
            s += &format!("  {c:>w$}", w = wc[j]);
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 91.28% of 5000 (the paper's figure): 95% interval ≈ [90.46%, 92.04%].
        let (lo, hi) = wilson(4564, 5000);
        assert!(
            (lo - 0.9046).abs() < 5e-4 && (hi - 0.9204).abs() < 5e-4,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 10);
        assert!(lo.abs() < 1e-12 && (hi - 0.2775).abs() < 1e-3);
        let (lo, hi) = wilson(10, 10);
        assert!((hi - 1.0).abs() < 1e-12 && (lo - 0.7225).abs() < 1e-3);
    }

    #[test]
    fn mcnemar_matches_the_binomial_test() {
        // scipy.stats.binomtest(k, n, 0.5).pvalue: (2, 10) -> 0.109375 (= 2·56/1024),
        // (0, 5) -> 0.0625, (8, 12) -> 0.5034446716308594.
        assert!((mcnemar_exact(2, 8) - 0.109375).abs() < 1e-12);
        assert!((mcnemar_exact(8, 2) - 0.109375).abs() < 1e-12, "symmetric");
        assert!((mcnemar_exact(0, 5) - 0.0625).abs() < 1e-12);
        assert!((mcnemar_exact(8, 12) - 0.503_444_671_630_859_4).abs() < 1e-12);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
    }

    #[test]
    fn paired_counts_the_discordant_episodes_and_the_shared_wins() {
        let a = [
            end(Outcome::Success, 10),
            end(Outcome::Success, 20),
            end(Outcome::LeftArea, 5),
            end(Outcome::Timeout, 1000),
        ];
        let b = [
            end(Outcome::Success, 12),
            end(Outcome::LeftArea, 7),
            end(Outcome::Success, 30),
            end(Outcome::Timeout, 1000),
        ];
        let p = paired("a", &a, &b);
        assert_eq!((p.both_win, p.only_a_wins, p.only_b_wins), (1, 1, 1));
        assert_eq!(p.mean_steps_both, Some((10.0, 12.0)));
        assert_eq!(p.mcnemar_p, 1.0);
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 5.0);
        assert_eq!(quantile(&v, 0.9), 9.0);
        assert_eq!(quantile(&v, 1.0), 10.0);
    }

    fn end(outcome: Outcome, steps: u32) -> EpisodeEnd {
        EpisodeEnd {
            env: 0,
            outcome,
            ret: 0.0,
            steps,
            episode: 0,
            north: 0.0,
            east: 0.0,
            psi: 0.0,
            cond: Default::default(),
            attitude: (0.0, 0.0),
            leg: 0,
        }
    }

    #[test]
    fn reference_failures_are_counted_not_hidden() {
        let ends = [
            end(Outcome::Success, 10), // reference 12 s: faster than optimal
            end(Outcome::Success, 20), // reference says unwinnable
            end(Outcome::Success, 30), // reference 25 s: fine
            end(Outcome::Timeout, 1000),
        ];
        let refs = [Some(12.0), None, Some(25.0), Some(40.0)];
        let g = report("x", &ends, 1.0, Some(&refs)).reference.unwrap();
        assert_eq!((g.wins_on_unwinnable, g.faster_than_reference), (1, 1));
        assert_eq!(g.winnable, 3);
        assert!((g.success_among_winnable - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn the_rolling_reference_drops_the_proven_unwinnable_episodes() {
        // Five episodes the reference can win (one proven unwinnable with the roll-in,
        // one undecided, which counts as winnable) and one it cannot.
        let ends = [
            end(Outcome::Success, 10),
            end(Outcome::LeftArea, 3),
            end(Outcome::LeftArea, 4),
            end(Outcome::Success, 20),
            end(Outcome::Timeout, 100),
            end(Outcome::LeftArea, 2),
        ];
        let refs = [
            Some(9.0),
            Some(5.0),
            Some(7.0),
            Some(19.0),
            Some(30.0),
            None,
        ];
        let (w, u, d) = (Verdict::Winnable, Verdict::Unwinnable, Verdict::Undecided);
        let verdicts = [Some(w), Some(u), Some(d), Some(w), Some(w), None];
        let mut rep = report("x", &ends, 1.0, Some(&refs));
        add_rolling(&mut rep, &ends, &verdicts);
        let g = rep.reference.as_ref().unwrap().rolling.clone().unwrap();
        let want = RollingGap {
            winnable: 4,
            winnable_fraction: 4.0 / 6.0,
            unwinnable: 1,
            undecided: 1,
            success_among_winnable: 0.5,
            wins_on_unwinnable: 0,
        };
        assert_eq!(g, want);
        assert!(table(&[rep]).contains("66.67% (1 proven not, 1 undecided)"));
        // Without roll dynamics the table has no such rows.
        assert!(!table(&[report("x", &ends, 1.0, Some(&refs))]).contains("rolling"));
    }

    #[test]
    fn the_time_floor_rounds_each_win_up_to_whole_decisions() {
        // Wins in 13 and 26 decisions of 1 s on references of 12.5 s and 25 s: the
        // floors are 13/12.5 and 25/25 (an integral reference needs no rounding); the
        // loss and the unwinnable win do not count.
        let ends = [
            end(Outcome::Success, 13),
            end(Outcome::Success, 26),
            end(Outcome::LeftArea, 5),
            end(Outcome::Success, 30),
        ];
        let refs = [Some(12.5), Some(25.0), Some(3.0), None];
        let g = report("x", &ends, 1.0, Some(&refs)).reference.unwrap();
        let want = (13.0 / 12.5 + 1.0) / 2.0;
        assert!((g.time_ratio_floor.unwrap() - want).abs() < 1e-12);
        assert!((g.time_ratio.unwrap().mean - (13.0 / 12.5 + 26.0 / 25.0) / 2.0).abs() < 1e-12);
        // With Ts = 0.5 s the same reference of 12.5 s is 25 whole decisions.
        let half = report("x", &ends[..1], 0.5, Some(&refs[..1]))
            .reference
            .unwrap();
        assert!((half.time_ratio_floor.unwrap() - 1.0).abs() < 1e-12);
    }

    /// Every baseline of the task on 300 fixed episodes against its reference, both
    /// ways: no win on an episode the reference calls unwinnable and no time ratio
    /// below 1 (the reference is a lower bound), and the best baseline wins nearly
    /// every winnable episode at most `slack`× the reference time on average (the
    /// bound is tight, not merely low: a reference that called hopeless episodes
    /// winnable or times far too long would fail here).
    fn the_reference_bounds_every_baseline_tightly(cfg: &crate::config::Config, slack: f64) {
        use crate::evaluate::rollout;
        use crate::policy::{applicable_baselines, baseline};
        use crate::seeding::Domain;
        use crate::sim::task::episode_starts;
        let task = Task::from_config(cfg);
        let starts = episode_starts(&task, 4242, Domain::Eval, 300);
        let refs = crate::evaluate::reference::times(&task, &starts, |_| {});
        let mut best: Option<RefGap> = None;
        for name in &applicable_baselines(&task) {
            let mut p = baseline(name, &task, 7).unwrap().unwrap();
            let r = rollout::run(&task, p.as_mut(), starts.clone(), 100, &[]).unwrap();
            let g = report(name, &r.ends, task.dt, Some(&refs))
                .reference
                .unwrap();
            assert_eq!(g.wins_on_unwinnable, 0, "{name}");
            assert_eq!(g.faster_than_reference, 0, "{name}");
            if best
                .as_ref()
                .is_none_or(|b| g.success_among_winnable > b.success_among_winnable)
            {
                best = Some(g);
            }
        }
        let best = best.expect("a baseline");
        assert!(best.success_among_winnable >= 0.95, "{best:?}");
        let ratio = best.time_ratio.expect("wins").mean;
        assert!(
            ratio <= slack,
            "best baseline at {ratio}× the reference: {best:?}"
        );
    }

    #[test]
    fn no_baseline_beats_the_reference_on_a_fixed_set() {
        the_reference_bounds_every_baseline_tightly(&crate::config::Config::default(), 1.03);
    }

    #[test]
    fn no_baseline_beats_the_wind_reference_on_a_fixed_set() {
        let mut c = crate::config::Config::default();
        c.scenario.wind.enabled = true;
        c.scenario.wind.max_speed = 90.0;
        the_reference_bounds_every_baseline_tightly(&c, 1.05);
    }

    #[test]
    fn no_baseline_beats_the_approach_reference_on_a_fixed_set() {
        let mut c = crate::config::Config::default();
        c.scenario.approach.enabled = true;
        the_reference_bounds_every_baseline_tightly(&c, 1.25);
        c.scenario.wind.enabled = true;
        the_reference_bounds_every_baseline_tightly(&c, 1.25);
    }
}
