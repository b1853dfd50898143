//! The PyO3 class [`TaskCore`]: the task of one UAV (observation, reward, outcome and
//! the evaluation report) without its flight model, for simulators outside Rust.
//!
//! `uavroute.jsbsim` flies JSBSim's F-16 and hands every decision's pose to this
//! class, so the JSBSim check observes, rewards and ends episodes with the project's
//! own code ([`Observer`], [`Task::succeeded`], [`Task::shaping_reward`], the area test,
//! `max_steps`) in the order [`uavroute_sim::sim::batch::EnvBatch::step`] applies them,
//! and reports with `uavroute eval`'s [`report::report`] and [`report::paired`].

use crate::common::{load_config, obs_fields, start_fields};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use uavroute_sim::config::{Config, Potential};
use uavroute_sim::evaluate::report;
use uavroute_sim::evaluate::roll_reference::{self, Verdict};
use uavroute_sim::policy::RollingShield;
use uavroute_sim::sim::angles::wrap_2pi;
use uavroute_sim::sim::batch::EpisodeEnd;
use uavroute_sim::sim::roll::BankedPose;
use uavroute_sim::sim::rolling_walls::{self, RollingWallLookahead};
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
    /// The rolling wall lookahead, or why this task has none.
    fn rolling_lookahead_of(&self) -> PyResult<RollingWallLookahead> {
        RollingWallLookahead::of(&self.task).ok_or_else(|| {
            PyValueError::new_err(
                "the rolling wall lookahead needs roll dynamics (scenario.roll.enabled: true) and a library of level maneuvers",
            )
        })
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
        let mut c = Conditions::default();
        let mut k = 3;
        if t.scenario.approach.is_some() {
            c.psi_f = row[k];
            k += 1;
        }
        if t.scenario.wind.is_some() {
            if !(0.0..t.v0).contains(&row[k]) {
                return Err(PyValueError::new_err(format!(
                    "start_row: wind_mps = {} must be in [0, v0 = {})",
                    row[k], t.v0
                )));
            }
            c.wind_speed = row[k];
            c.wind_dir = row[k + 1];
        }
        Ok(t.scenario.complete(c))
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
        if config.scenario.route.enabled || config.scenario.zones.enabled {
            return Err(PyValueError::new_err(
                "the JSBSim env flies single-target tasks: scenario.route and scenario.zones are not supported there yet (set their enabled to false)",
            ));
        }
        Ok(TaskCore {
            task: Task::from_config(&config),
            config,
        })
    }

    /// Raw fields and encoded observation of a UAV at North `north`, East `east` (m)
    /// with heading `psi` (rad, from North, positive West), bank (rad, > 0 right wing
    /// down) and roll rate (rad/s; both read only with roll dynamics) in the episode
    /// of `start_row`: float32 arrays of `raw_dim` and `obs_dim`, exactly as the batch
    /// writes them.
    #[pyo3(signature = (north, east, psi, bank, roll_rate, start_row))]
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
    ) -> PyResult<ObsPair<'py>> {
        let c = self.conditions(&start_row)?;
        let t = &self.task;
        let mut raw = vec![0.0f32; t.raw_dim()];
        let mut enc = vec![0.0f32; t.obs_dim()];
        t.observer.observe(
            (north, east, psi),
            (bank, roll_rate),
            &c,
            0,
            &mut raw,
            &mut enc,
        );
        Ok((PyArray1::from_vec(py, raw), PyArray1::from_vec(py, enc)))
    }

    /// Reward and outcome of one decision from (`prev_north`, `prev_east`) to (`north`,
    /// `east`, `psi`), the `steps`-th of its episode (1 on the first), in the episode
    /// of `start_row`: the batch's step rule, in its order — `left_envelope` when
    /// `in_envelope` is false, then `success` (D_min, and the approach heading), then
    /// `left_area` (|x| or |z| beyond half the side), then `timeout` at `max_steps`;
    /// the reward is `reward.success` on success, `reward.failure` on leaving, else the
    /// shaping reward of the potential's change (`prev_psi` is needed with
    /// `reward.potential: dubins`). Returns (reward as float64, outcome name or None).
    #[pyo3(signature = (prev_north, prev_east, north, east, psi, steps, start_row, prev_psi=None, in_envelope=true))]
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
    ) -> PyResult<(f64, Option<&'static str>)> {
        let c = self.conditions(&start_row)?;
        let t = &self.task;
        let psi = wrap_2pi(psi);
        let d = north.hypot(east);
        let (togo_prev, togo) = match t.potential {
            Potential::Distance => (prev_north.hypot(prev_east), d),
            Potential::Dubins => {
                let p = prev_psi.ok_or_else(|| {
                    PyValueError::new_err(
                        "reward.potential is dubins: give prev_psi, the heading before the decision",
                    )
                })?;
                (
                    t.to_go(prev_north, prev_east, wrap_2pi(p), &c),
                    t.to_go(north, east, psi, &c),
                )
            }
        };
        let outcome = t.outcome(in_envelope, false, (north, east, psi), 0, steps, &c);
        let r = t.reward(outcome, togo_prev, togo);
        Ok((r, outcome.map(Outcome::name)))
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

    /// The rolling wall shield's lookahead (`sim::rolling_walls`) for a UAV at North
    /// `north`, East `east` (m), heading `psi`, bank `bank` (rad) and roll rate
    /// `roll_rate` (rad/s): each maneuver's margin, m (≥ 0: after one decision of it
    /// a hard turn's circle still fits inside the walls), with the previous decision's
    /// bank `command` in flight, or when it is None the smallest margin over the
    /// commands the bank and roll rate allow. Needs roll dynamics and a level library.
    #[pyo3(signature = (north, east, psi, bank, roll_rate, command=None))]
    fn rolling_wall_margins(
        &self,
        north: f64,
        east: f64,
        psi: f64,
        bank: f64,
        roll_rate: f64,
        command: Option<f64>,
    ) -> PyResult<Vec<f64>> {
        let w = self.rolling_lookahead_of()?;
        let pose = BankedPose {
            x: north,
            z: east,
            psi,
            bank,
        };
        let mut out = vec![0.0; self.task.maneuvers.maneuvers.len()];
        match command {
            Some(c) => w.margins(pose, c, &mut out),
            None => w.margins_observed(pose, roll_rate, &mut out),
        }
        Ok(out)
    }

    /// The banks (rad) the roll at `bank` (rad) and `roll_rate` (rad/s) may be heading
    /// for, as the rolling wall lookahead reads them (`commands_in_flight`).
    fn commands_in_flight(&self, bank: f64, roll_rate: f64) -> PyResult<Vec<f64>> {
        finite(&[("bank", bank), ("roll_rate", roll_rate)])?;
        let mut out = vec![];
        self.rolling_lookahead_of()?
            .commands_in_flight(bank, roll_rate, &mut out);
        Ok(out)
    }

    /// The rolling wall shield's pursuit continuation (`policy::RollingShield`): the
    /// decisions until pursuit captures the target when maneuver `first` is flown from
    /// North `north`, East `east` (m), heading `psi` and bank `bank` (rad) with the bank
    /// `command` in flight and pursuit after it, by the slowest aircraft of the roll
    /// ranges (`aircraft="slowest"`) or the one at their centre (`"centre"`, the keep
    /// rule's); None when that flight leaves the area or flies `max_steps` decisions.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (north, east, psi, bank, command, first, aircraft="slowest"))]
    fn pursuit_capture(
        &self,
        north: f64,
        east: f64,
        psi: f64,
        bank: f64,
        command: f64,
        first: i64,
        aircraft: &str,
    ) -> PyResult<Option<u32>> {
        finite(&[
            ("north", north),
            ("east", east),
            ("psi", psi),
            ("bank", bank),
            ("command", command),
        ])?;
        let shield = RollingShield::new(&self.task, "the pursuit continuation")
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let n = self.task.maneuvers.maneuvers.len();
        let first = usize::try_from(first)
            .ok()
            .filter(|&a| a < n)
            .ok_or_else(|| {
                PyValueError::new_err(format!("first = {first}: give a maneuver index in 0..{n}"))
            })?;
        let pose = BankedPose {
            x: north,
            z: east,
            psi,
            bank,
        };
        match aircraft {
            "slowest" => Ok(shield.pursuit_capture(pose, command, first)),
            "centre" => Ok(shield.centre_pursuit_capture(pose, command, first)),
            other => Err(PyValueError::new_err(format!(
                "aircraft = '{other}': give 'slowest' or 'centre'"
            ))),
        }
    }

    /// What the rolling wall lookahead assumes, for a graph that restates it: a dict
    /// of `tau`, `max_rate`, `delay` (the aircraft it flies: the slowest of the
    /// configured roll ranges, s and rad/s), `centre_tau`, `centre_max_rate`,
    /// `centre_delay` (the aircraft at their centre, the keep rule's continuation's),
    /// `aim_tau`, `lead_tau` (the lags that read the command in flight, s),
    /// `slowest_limit` (rad/s), `roll_in_s`, `sample_s` (s), `banks` (each maneuver's,
    /// rad) and `hard` (the hardest bank of each side, rad).
    fn rolling_lookahead<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = self.rolling_lookahead_of()?;
        let m = w.model();
        let d = PyDict::new(py);
        d.set_item("tau", m.tau)?;
        d.set_item("max_rate", m.max_rate)?;
        d.set_item("delay", m.delay)?;
        let c = w.centre();
        d.set_item("centre_tau", c.tau)?;
        d.set_item("centre_max_rate", c.max_rate)?;
        d.set_item("centre_delay", c.delay)?;
        let (aim_tau, lead_tau) = w.lags();
        d.set_item("aim_tau", aim_tau)?;
        d.set_item("lead_tau", lead_tau)?;
        d.set_item("slowest_limit", w.slowest_limit())?;
        d.set_item("roll_in_s", rolling_walls::ROLL_IN_S)?;
        d.set_item("sample_s", rolling_walls::SAMPLE_S)?;
        d.set_item("banks", w.banks().to_vec())?;
        d.set_item("hard", w.hard().to_vec())?;
        Ok(d)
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

    /// Scenarios on: approach, wind, roll.
    #[getter]
    fn scenarios(&self) -> Vec<&'static str> {
        let s = &self.task.scenario;
        [
            (s.approach.is_some(), "approach"),
            (s.wind.is_some(), "wind"),
            (s.roll.is_some(), "roll"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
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
}
