//! The PyO3 class [`TaskCore`]: the task of one UAV (observation, reward, outcome and
//! the evaluation report) without its flight model, for simulators outside Rust.
//!
//! `uavroute.jsbsim` flies JSBSim's F-16 and hands every decision's pose to this
//! class, so the JSBSim check observes, rewards and ends episodes with the project's
//! own code ([`Observer`], [`Task::succeeded`], [`Task::shaping_reward`], the area test,
//! `max_steps`) in the order [`uavroute_sim::sim::batch::EnvBatch::step`] applies them,
//! and reports with `uavroute eval`'s [`report::report`] and [`report::paired`].

use crate::common::{load_config, obs_fields, start_fields, start_of_row};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use uavroute_sim::config::{Config, Potential, RoutePotential};
use uavroute_sim::evaluate::report;
use uavroute_sim::evaluate::roll_reference::{self, Verdict};
use uavroute_sim::sim::angles::wrap_2pi;
use uavroute_sim::sim::batch::EpisodeEnd;
use uavroute_sim::sim::scenario::Conditions;
use uavroute_sim::sim::task::{Outcome, Task};

/// Raw (`raw_dim`) and encoded (`obs_dim`) observation of one UAV, float32.
type ObsPair<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>);

/// One policy's episodes for [`TaskCore::evaluation_report`]: name, outcome names,
/// decisions per episode, return per episode.
type Run = (String, Vec<String>, Vec<u32>, Vec<f64>);

/// The task of one UAV: what the Rust batch does around its flight model.
#[pyclass(module = "uavroute._native", frozen)]
pub struct TaskCore {
    task: Task,
    config: Config,
}

fn outcome_of(name: &str) -> PyResult<Outcome> {
    Outcome::ALL
        .iter()
        .copied()
        .find(|o| o.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = Outcome::ALL.iter().map(|o| o.name()).collect();
            PyValueError::new_err(format!(
                "outcome '{name}' is not one of {}",
                names.join(", ")
            ))
        })
}

/// `n` lag-aware verdicts from their Python names (`None` where the reference cannot
/// win).
fn verdicts_of(names: &[Option<String>], n: usize) -> PyResult<Vec<Option<Verdict>>> {
    if names.len() != n {
        return Err(PyValueError::new_err(format!(
            "{} rolling verdicts for {n} episodes",
            names.len()
        )));
    }
    names
        .iter()
        .map(|v| {
            v.as_ref()
                .map(|s| {
                    serde_json::from_value::<Verdict>(serde_json::Value::String(s.clone()))
                        .map_err(|_| {
                            PyValueError::new_err(format!(
                                "rolling verdict '{s}': expected winnable, unwinnable, undecided or None"
                            ))
                        })
                })
                .transpose()
        })
        .collect()
}

/// Episode ends carrying what the report reads (outcome, steps, return).
fn ends_of(run: &Run) -> PyResult<Vec<EpisodeEnd>> {
    let (name, outcomes, steps, returns) = run;
    if outcomes.len() != steps.len() || outcomes.len() != returns.len() {
        return Err(PyValueError::new_err(format!(
            "policy '{name}': {} outcomes, {} steps, {} returns; give one of each per episode",
            outcomes.len(),
            steps.len(),
            returns.len()
        )));
    }
    outcomes
        .iter()
        .zip(steps)
        .zip(returns)
        .enumerate()
        .map(|(i, ((o, &s), &r))| {
            Ok(EpisodeEnd {
                env: 0,
                outcome: outcome_of(o)?,
                ret: r,
                steps: s,
                episode: i,
                north: 0.0,
                east: 0.0,
                psi: 0.0,
                cond: Conditions::default(),
                attitude: (0.0, 0.0),
                leg: 0,
            })
        })
        .collect()
}

/// An error naming the first of `values` that is not finite.
fn finite(values: &[(&str, f64)]) -> PyResult<()> {
    match values.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(PyValueError::new_err(format!(
            "{name} = {v}: give a finite value"
        ))),
        None => Ok(()),
    }
}

impl TaskCore {
    /// An error unless `leg` is a waypoint of the task's route (0 without one).
    fn check_leg(&self, leg: usize) -> PyResult<()> {
        let last = self.task.last_leg();
        if leg > last {
            return Err(PyValueError::new_err(format!(
                "leg = {leg}: the route has waypoints 0..={last} (0 on a single target)"
            )));
        }
        Ok(())
    }

    /// Whether the polyline `from` → `track` → `to` enters a zone of the episode
    /// (every position finite, else a ValueError).
    fn entered_zone(
        &self,
        from: (f64, f64),
        track: Option<&[(f64, f64)]>,
        to: (f64, f64),
        c: &Conditions,
    ) -> PyResult<bool> {
        let zones = c.mission.zones();
        let mut points = vec![from];
        points.extend_from_slice(track.unwrap_or_default());
        points.push(to);
        if let Some(k) = points
            .iter()
            .position(|p| !(p.0.is_finite() && p.1.is_finite()))
        {
            return Err(PyValueError::new_err(format!(
                "track point {k} = {:?}: give finite positions (North, East) m",
                points[k]
            )));
        }
        Ok(points
            .windows(2)
            .any(|w| zones.iter().any(|z| z.segment_enters(w[0], w[1]))))
    }

    /// The episode conditions of a start row (`start_fields` columns), checked as a
    /// reset to that start is, completed as the batch completes a start made by hand.
    fn conditions(&self, row: &[f64]) -> PyResult<Conditions> {
        let t = &self.task;
        let fields = start_fields(t);
        if row.len() != fields.len() || !row.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "start_row = {row:?}: give {} finite values ({})",
                fields.len(),
                fields.join(", ")
            )));
        }
        Ok(t.scenario.complete(start_of_row(t, row, 0)?.cond))
    }
}

#[pymethods]
impl TaskCore {
    /// `TaskCore(config_path=None, config_text=None, overrides=[])`: the task of the
    /// config, validated as `uavroute train --config … --set …` does.
    #[new]
    #[pyo3(signature = (config_path=None, config_text=None, overrides=vec![]))]
    fn new(
        config_path: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
    ) -> PyResult<TaskCore> {
        let config = load_config(config_path, config_text, &overrides)?;
        Ok(TaskCore {
            task: Task::from_config(&config),
            config,
        })
    }

    /// Raw fields and encoded observation of a UAV at North `north`, East `east` (m)
    /// with heading `psi` (rad, from North, positive West), bank (rad, > 0 right wing
    /// down) and roll rate (rad/s; both read only with roll dynamics) in the episode
    /// of `start_row`: float32 arrays of `raw_dim` and `obs_dim`, exactly as the batch
    /// writes them, on waypoint `leg` of a route (0: the first; the leg
    /// [`TaskCore::reward_and_outcome`] returns). Every value must be finite (ValueError
    /// naming the first that is not).
    #[pyo3(signature = (north, east, psi, bank, roll_rate, start_row, leg=0))]
    #[allow(clippy::too_many_arguments)]
    fn observe<'py>(
        &self,
        py: Python<'py>,
        north: f64,
        east: f64,
        psi: f64,
        bank: f64,
        roll_rate: f64,
        start_row: Vec<f64>,
        leg: usize,
    ) -> PyResult<ObsPair<'py>> {
        finite(&[
            ("north", north),
            ("east", east),
            ("psi", psi),
            ("bank", bank),
            ("roll_rate", roll_rate),
        ])?;
        let c = self.conditions(&start_row)?;
        let t = &self.task;
        self.check_leg(leg)?;
        let mut raw = vec![0.0f32; t.raw_dim()];
        let mut enc = vec![0.0f32; t.obs_dim()];
        t.observer.observe(
            (north, east, psi),
            (bank, roll_rate),
            &c,
            leg,
            &mut raw,
            &mut enc,
        );
        Ok((PyArray1::from_vec(py, raw), PyArray1::from_vec(py, enc)))
    }

    /// Reward and outcome of one decision from (`prev_north`, `prev_east`) to (`north`,
    /// `east`, `psi`), the `steps`-th of its episode (1 on the first), on waypoint `leg`
    /// of the episode of `start_row`: the batch's step rule, in its order —
    /// `left_envelope` when `in_envelope` is false, then `entered_zone` (the polyline
    /// from the previous position through `track`, the positions flown between, to the
    /// new one, tested exactly against every zone), then `success` (the goal's disk, and
    /// the approach heading; on a route the last waypoint's), then `left_area` (|x| or
    /// |z| beyond half the side), then `timeout` at `max_steps`; a decision that ends
    /// inside the current waypoint's capture disk and fails none of these (a time-out
    /// still captures, as in the batch) captures it (the next leg). The reward is `reward.success` on success, `reward.failure` on a failure,
    /// else the shaping reward of the potential's change (`prev_psi` is needed with
    /// `reward.potential: dubins` and with `scenario.zones.potential: planner`), plus `scenario.route.bonus` at a capture. Returns
    /// (reward as float64, outcome name or None, the leg after the decision). Poses must
    /// be finite (ValueError naming the first that is not): a flight that failed passes
    /// its last finite pose with `in_envelope=False`.
    #[pyo3(signature = (prev_north, prev_east, north, east, psi, steps, start_row, prev_psi=None, in_envelope=true, leg=0, track=None))]
    #[allow(clippy::too_many_arguments)]
    fn reward_and_outcome(
        &self,
        prev_north: f64,
        prev_east: f64,
        north: f64,
        east: f64,
        psi: f64,
        steps: u32,
        start_row: Vec<f64>,
        prev_psi: Option<f64>,
        in_envelope: bool,
        leg: usize,
        track: Option<Vec<(f64, f64)>>,
    ) -> PyResult<(f64, Option<&'static str>, usize)> {
        // A non-finite pose would give a NaN reward and no outcome (every comparison
        // false): an episode that never ends. A failed flight is `in_envelope=False`
        // with the last finite pose.
        finite(&[
            ("prev_north", prev_north),
            ("prev_east", prev_east),
            ("north", north),
            ("east", east),
            ("psi", psi),
        ])?;
        if let Some(p) = prev_psi {
            finite(&[("prev_psi", p)])?;
        }
        let c = self.conditions(&start_row)?;
        self.check_leg(leg)?;
        let t = &self.task;
        let psi = wrap_2pi(psi);
        let heading = |psi: Option<f64>| {
            psi.map(wrap_2pi).ok_or_else(|| {
                PyValueError::new_err(
                    "the shaping's potential needs the heading (reward.potential = dubins or scenario.zones.potential = planner): give prev_psi, the heading before the decision",
                )
            })
        };
        let to_go = |(x, z): (f64, f64), psi: Option<f64>, leg: usize| -> PyResult<f64> {
            let (gx, gz) = t.goal(&c, leg);
            let d = (x - gx).hypot(z - gz);
            Ok(match t.potential {
                Potential::Distance if !t.potential_needs_heading() => {
                    t.mission_to_go((x, z, 0.0), d, &c, leg)
                }
                Potential::Distance => t.mission_to_go((x, z, heading(psi)?), d, &c, leg),
                Potential::Dubins => t.to_go(x - gx, z - gz, heading(psi)?, &c),
            })
        };
        let togo_prev = to_go((prev_north, prev_east), prev_psi, leg)?;
        let togo = to_go((north, east), Some(psi), leg)?;
        let entered =
            self.entered_zone((prev_north, prev_east), track.as_deref(), (north, east), &c)?;
        let outcome = t.outcome(in_envelope, entered, (north, east, psi), leg, steps, &c);
        let (gx, gz) = t.goal(&c, leg);
        if t.captures(leg, (north - gx).hypot(east - gz))
            && matches!(outcome, None | Some(Outcome::Timeout))
        {
            // The batch's capture: the progress paid to the potential the step ends on
            // (the restarted one on a route potential), then the bonus.
            let next = to_go((north, east), Some(psi), leg + 1)?;
            let paid = match t.scenario.route.map(|r| r.potential) {
                Some(RoutePotential::Route) => next,
                _ => togo,
            };
            let bonus = t.scenario.route.map_or(0.0, |r| r.bonus);
            return Ok((
                t.reward(outcome, togo_prev, paid) + bonus,
                outcome.map(Outcome::name),
                leg + 1,
            ));
        }
        let r = t.reward(outcome, togo_prev, togo);
        Ok((r, outcome.map(Outcome::name), leg))
    }

    /// Bank γ of every action (rad, > 0 a right turn), in action order.
    fn maneuver_banks(&self) -> Vec<f64> {
        self.task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.controls.gamma)
            .collect()
    }

    /// Whether each action is a level coordinated turn (nx = 0, ny·cos γ = 1): the
    /// maneuvers an autopilot holding a bank at constant altitude and speed can fly.
    fn maneuver_level(&self) -> Vec<bool> {
        self.task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.level)
            .collect()
    }

    /// Point-mass turn rate of every action at speed v0, rad/s (task sign: < 0 right).
    fn maneuver_turn_rates(&self) -> Vec<f64> {
        let v0 = self.task.v0;
        self.task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.turn_accel / v0)
            .collect()
    }

    /// Reports of `uavroute eval` on episodes flown elsewhere: `runs` is a list of
    /// `(name, outcome names, steps, returns)`, one per policy, episodes in the same
    /// order for all; `reference_times` (s, NaN = unwinnable) the minimum-time
    /// reference of each episode. Every run after the first is paired with the first
    /// (McNemar's exact test), as `uavroute eval --baselines` pairs the baselines with
    /// the policy. `rolling` (`uavroute.rolling_verdicts`'s list) adds the lag-aware
    /// reference. Returns (list of report dicts, the terminal table).
    #[pyo3(signature = (runs, reference_times=None, rolling=None))]
    fn evaluation_report<'py>(
        &self,
        py: Python<'py>,
        runs: Vec<Run>,
        reference_times: Option<Vec<f64>>,
        rolling: Option<Vec<Option<String>>>,
    ) -> PyResult<(Bound<'py, PyList>, String)> {
        let Some(first) = runs.first() else {
            return Err(PyValueError::new_err(
                "runs is empty: give one run per policy",
            ));
        };
        let n = first.1.len();
        let refs: Option<Vec<Option<f64>>> =
            reference_times.map(|v| v.iter().map(|&t| t.is_finite().then_some(t)).collect());
        if let Some(r) = &refs {
            if r.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{} reference times for {n} episodes",
                    r.len()
                )));
            }
        }
        let rolling = rolling.map(|v| verdicts_of(&v, n)).transpose()?;
        if let Some(v) = &rolling {
            match &refs {
                None => {
                    return Err(PyValueError::new_err(
                        "rolling refines the reference: give reference_times too",
                    ))
                }
                Some(r) if !roll_reference::decides_the_winnable(v, r) => {
                    return Err(PyValueError::new_err(
                        "rolling has a verdict where the reference cannot win, or none where it can: give the verdicts of these reference times",
                    ))
                }
                Some(_) => {}
            }
        }
        let first_ends = ends_of(first)?;
        let mut reports = vec![];
        for (k, run) in runs.iter().enumerate() {
            let ends = ends_of(run)?;
            if ends.len() != n {
                return Err(PyValueError::new_err(format!(
                    "policy '{}' has {} episodes, '{}' {n}: pair runs on the same episodes",
                    run.0,
                    ends.len(),
                    first.0
                )));
            }
            let mut rep = report::report_for(&self.task, &run.0, &ends, refs.as_deref());
            if let Some(v) = &rolling {
                report::add_rolling(&mut rep, &ends, v);
            }
            if k > 0 {
                rep.paired = Some(report::paired(&first.0, &first_ends, &ends));
            }
            reports.push(rep);
        }
        let table = report::table(&reports);
        let json = py.import("json")?;
        let list = PyList::empty(py);
        for rep in &reports {
            let text = serde_json::to_string(rep)
                .map_err(|e| PyRuntimeError::new_err(format!("report: {e}")))?;
            list.append(json.call_method1("loads", (text,))?.cast_into::<PyDict>()?)?;
        }
        Ok((list, table))
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.task.dt
    }

    #[getter]
    fn v0(&self) -> f64 {
        self.task.v0
    }

    #[getter]
    fn g(&self) -> f64 {
        self.task.g
    }

    /// Half the side of the square flight area, m.
    #[getter]
    fn half(&self) -> f64 {
        self.task.half
    }

    #[getter]
    fn d_min(&self) -> f64 {
        self.task.d_min
    }

    #[getter]
    fn max_steps(&self) -> u32 {
        self.task.max_steps
    }

    #[getter]
    fn r_success(&self) -> f64 {
        self.task.r_success
    }

    #[getter]
    fn r_failure(&self) -> f64 {
        self.task.r_failure
    }

    #[getter]
    fn raw_dim(&self) -> usize {
        self.task.raw_dim()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    #[getter]
    fn raw_fields(&self) -> Vec<&'static str> {
        self.task.observer.raw_fields()
    }

    /// Names of the encoded observation's entries, in order.
    #[getter]
    fn obs_fields(&self) -> Vec<String> {
        obs_fields(&self.task)
    }

    /// Columns of a start row (`start_row` of `observe` and `reward_and_outcome`).
    #[getter(start_fields)]
    fn start_fields_py(&self) -> Vec<String> {
        start_fields(&self.task)
    }

    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.task.maneuvers.names()
    }

    /// `reward.potential`: "distance" or "dubins".
    #[getter]
    fn potential(&self) -> &'static str {
        match self.task.potential {
            Potential::Distance => "distance",
            Potential::Dubins => "dubins",
        }
    }

    /// Scenarios on: approach, wind, roll, route, zones.
    #[getter]
    fn scenarios(&self) -> Vec<&'static str> {
        let s = &self.task.scenario;
        [
            (s.approach.is_some(), "approach"),
            (s.wind.is_some(), "wind"),
            (s.roll.is_some(), "roll"),
            (s.route.is_some(), "route"),
            (s.zones.is_some(), "zones"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }

    /// Whether the task has a minimum-time (or feasible-path) reference
    /// (`uavroute.reference_times` refuses the others: missions in wind or with an
    /// approach heading, routes with zones with roll dynamics or without the `area`
    /// encoding).
    #[getter]
    fn has_reference(&self) -> bool {
        uavroute_sim::evaluate::reference::exists(&self.task)
    }

    /// `eval.seed` of the config.
    #[getter]
    fn eval_seed(&self) -> u64 {
        self.config.eval.seed
    }

    /// `eval.episodes` of the config.
    #[getter]
    fn eval_episodes(&self) -> usize {
        self.config.eval.episodes
    }

    /// The validated config tree, as YAML (every key, defaults filled in).
    #[getter]
    fn config_yaml(&self) -> String {
        self.config.to_yaml()
    }

    /// FNV-1a (64 bit, 16 hex digits; `uavroute_sim::fingerprint`) of `config_yaml`:
    /// the `config_hash` of `uavroute eval`'s report and of `uavroute export`'s sidecar.
    #[getter]
    fn config_hash(&self) -> String {
        uavroute_sim::fingerprint::fnv1a(self.config.to_yaml().as_bytes())
    }

    /// Two-sided exact McNemar p-value for `b` and `c` discordant episodes (the ones
    /// only one of two policies wins): `uavroute eval`'s paired test
    /// (`report::mcnemar_exact`), `min(1, 2·P(X ≤ min(b, c)))`, X ~ Bin(b + c, ½).
    #[staticmethod]
    fn mcnemar_exact(b: usize, c: usize) -> f64 {
        report::mcnemar_exact(b, c)
    }
}
