//! The trainer's torch-free evaluation for Python: the classical baselines (one at a
//! time, step by step, as the PyO3 class [`Baseline`]), their rollouts over the
//! evaluation episodes with the report of `uavroute eval`, and the minimum-time
//! references. Everything here calls `uavroute_sim`'s own code, so the numbers are
//! `uavroute eval`'s, bit for bit.

use crate::batch::outcome_names;
use crate::common::{config_error, encode_rows, load_config, start_fields, start_row, starts_of};
use numpy::ndarray::Array2;
use numpy::PyUntypedArrayMethods;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use uavroute_sim::config::{Config, RollConfig};
use uavroute_sim::evaluate::roll_reference::{self, Verdict};
use uavroute_sim::evaluate::{mission_reference, reference, report, rollout};
use uavroute_sim::policy::{applicable_baselines, baseline, Policy, BASELINES};
use uavroute_sim::seeding::Domain;
use uavroute_sim::sim::observation::Observations;
use uavroute_sim::sim::task::{episode_starts, Start, Task};

/// Baseline `name` on `task`, or a `ValueError` that says which names there are.
fn make_baseline(name: &str, task: &Task, seed: u64) -> PyResult<Box<dyn Policy>> {
    match baseline(name, task, seed).map_err(config_error)? {
        Some(p) => Ok(p),
        None => Err(PyValueError::new_err(format!(
            "'{name}' is not a baseline: the baselines are {}, and {} apply to this task",
            BASELINES.join(", "),
            applicable_baselines(task).join(", ")
        ))),
    }
}

/// The config `uavroute eval --episodes N --seed S` evaluates under.
fn eval_config(
    path: Option<&str>,
    text: Option<&str>,
    overrides: &[String],
    episodes: Option<usize>,
    seed: Option<u64>,
) -> PyResult<Config> {
    let mut cfg = load_config(path, text, overrides)?;
    if let Some(n) = episodes {
        cfg.eval.episodes = n;
    }
    if let Some(s) = seed {
        cfg.eval.seed = s;
    }
    cfg.validate().map_err(config_error)?;
    Ok(cfg)
}

/// A `ValueError` for a task without a minimum-time reference.
fn require_reference(task: &Task) -> PyResult<()> {
    if reference::exists(task) {
        return Ok(());
    }
    Err(PyValueError::new_err(
        "this task has no reference (missions in wind, an approach heading with a mission, a route with zones that zone_route_search cannot plan with an instant bank: it needs observation.encoding=area and scenario.roll off): evaluate without one",
    ))
}

/// Reference times of `starts`: from the cache folder `cache_dir` when given (the one
/// `uavroute eval` keeps under `<logging.runs_dir>/.reference-cache`), else computed.
fn reference_of(
    cfg: &Config,
    task: &Task,
    starts: &[Start],
    cache_dir: Option<&PathBuf>,
) -> Vec<Option<f64>> {
    match cache_dir {
        Some(dir) => reference::cached_times(dir, cfg, task, cfg.eval.seed, starts, |_| {}),
        None => reference::times(task, starts, |_| {}),
    }
}

fn nan_for_none(v: &[Option<f64>]) -> Vec<f64> {
    v.iter().map(|t| t.unwrap_or(f64::NAN)).collect()
}

/// Names of the built-in baselines that apply to the config's task (pursuit and
/// random always, wind_pursuit with wind, dubins with the approach heading).
#[pyfunction]
#[pyo3(signature = (config_path=None, config_text=None, overrides=vec![]))]
pub fn baselines(
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
) -> PyResult<Vec<&'static str>> {
    let cfg = load_config(config_path, config_text, &overrides)?;
    Ok(applicable_baselines(&Task::from_config(&cfg)))
}

/// Minimum-time reference of every episode, s (NaN where no path can win): the first
/// `episodes` evaluation episodes under `seed` (defaults `eval.episodes`, `eval.seed`),
/// or the rows of `starts` (`start_fields` columns).
#[pyfunction]
#[pyo3(signature = (config_path=None, config_text=None, overrides=vec![], episodes=None, seed=None, starts=None, cache_dir=None))]
#[allow(clippy::too_many_arguments)]
pub fn reference_times<'py>(
    py: Python<'py>,
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    episodes: Option<usize>,
    seed: Option<u64>,
    starts: Option<PyReadonlyArray2<'py, f64>>,
    cache_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let cfg = eval_config(config_path, config_text, &overrides, episodes, seed)?;
    let task = Task::from_config(&cfg);
    require_reference(&task)?;
    let list = match &starts {
        Some(s) => {
            if cache_dir.is_some() {
                return Err(PyValueError::new_err(
                    "cache_dir caches the evaluation episodes only: give starts or cache_dir, not both",
                ));
            }
            starts_of(&task, s)?
        }
        None => episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes),
    };
    let times = py.detach(|| reference_of(&cfg, &task, &list, cache_dir.as_ref()));
    Ok(PyArray1::from_vec(py, nan_for_none(&times)))
}

/// Whether each evaluation episode (`episodes` under `seed`, the defaults
/// `eval.episodes`, `eval.seed`) is lost on the way: `"lost"` when every sequence of the
/// task's maneuvers enters a zone or leaves the area within `horizon` decisions
/// (`mission_reference::lost_on_the_way`), `"not_proven"` when one survives them,
/// `"undecided"` past `budget` decisions searched (`mission_reference::searchable` tasks).
#[pyfunction]
#[pyo3(signature = (config_path=None, config_text=None, overrides=vec![], episodes=None, seed=None, horizon=25, budget=10_000_000))]
#[allow(clippy::too_many_arguments)]
pub fn lost_on_the_way(
    py: Python<'_>,
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    episodes: Option<usize>,
    seed: Option<u64>,
    horizon: u32,
    budget: usize,
) -> PyResult<Vec<&'static str>> {
    let cfg = eval_config(config_path, config_text, &overrides, episodes, seed)?;
    let task = Task::from_config(&cfg);
    if !mission_reference::searchable(&task) {
        return Err(PyValueError::new_err(
            "lost_on_the_way searches the exact level arcs: use a level library, env.integrator=auto, scenario.wind.enabled=false and scenario.roll.enabled=false",
        ));
    }
    let starts = episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes);
    let verdicts = py.detach(|| {
        reference::chunked(
            &starts,
            |s| mission_reference::lost_on_the_way(&task, s, horizon, budget),
            &mut |_| {},
        )
    });
    Ok(verdicts
        .into_iter()
        .map(|v| match v {
            Some(true) => "lost",
            Some(false) => "not_proven",
            None => "undecided",
        })
        .collect())
}

/// The lag-aware reference (`uavroute eval`'s with roll dynamics): for each
/// evaluation episode `"winnable"`, `"unwinnable"` (no rolling aircraft can win it) or
/// `"undecided"`, and `None` where the minimum-time reference cannot win it. The roll
/// model is the config's `scenario.roll` (`fitted=False`, which must be on), or the
/// fit to the JSBSim F-16 (`fitted=True`: the block's defaults, every episode alike,
/// whatever the config says). `cache_dir` as in `reference_times`.
#[pyfunction]
#[pyo3(signature = (config_path=None, config_text=None, overrides=vec![], episodes=None, seed=None, fitted=false, cache_dir=None))]
#[allow(clippy::too_many_arguments)]
pub fn rolling_verdicts(
    py: Python<'_>,
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    episodes: Option<usize>,
    seed: Option<u64>,
    fitted: bool,
    cache_dir: Option<PathBuf>,
) -> PyResult<Vec<Option<String>>> {
    let cfg = eval_config(config_path, config_text, &overrides, episodes, seed)?;
    let task = Task::from_config(&cfg);
    let (rolling_cfg, rolling_task) = rolling_task_of(&cfg, fitted)?;
    require_reference(&task)?;
    let starts = episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes);
    let rolling_starts = episode_starts(
        &rolling_task,
        cfg.eval.seed,
        Domain::Eval,
        cfg.eval.episodes,
    );
    let verdicts = py.detach(|| {
        let times = reference_of(&cfg, &task, &starts, cache_dir.as_ref());
        match &cache_dir {
            Some(dir) => roll_reference::cached_verdicts(
                dir,
                &rolling_cfg,
                &rolling_task,
                cfg.eval.seed,
                &rolling_starts,
                &times,
            ),
            None => roll_reference::verdicts(&rolling_task, &rolling_starts, &times),
        }
    });
    Ok(verdicts.into_iter().map(|v| v.map(verdict_name)).collect())
}

/// The config and task the lag-aware search flies: `cfg`'s own roll dynamics, or with
/// `fitted` the fit to the F-16 (validated again); an error where it does not apply.
fn rolling_task_of(cfg: &Config, fitted: bool) -> PyResult<(Config, Task)> {
    let mut rolling_cfg = cfg.clone();
    if fitted {
        rolling_cfg.scenario.roll = RollConfig {
            enabled: true,
            ..RollConfig::default()
        };
        rolling_cfg.validate().map_err(config_error)?;
    }
    let rolling_task = Task::from_config(&rolling_cfg);
    if !roll_reference::applies(&rolling_task) {
        return Err(PyValueError::new_err(
            "the lag-aware reference needs roll dynamics on a single target (no route, no zones): set scenario.roll.enabled=true, or fly the F-16's fit (fitted=True; the JSBSim eval's --rolling-reference fit)",
        ));
    }
    Ok((rolling_cfg, rolling_task))
}

/// The lag-aware search on evaluation episode `episode` (of `seed`, default
/// `eval.seed`): its verdict and, when winnable, the witness — the actions, one per
/// decision, that win it in the searched roll model (to fly elsewhere, e.g. in the
/// JSBSim env). The search runs whether or not the minimum-time reference can win.
#[pyfunction]
#[pyo3(signature = (episode, config_path=None, config_text=None, overrides=vec![], seed=None, fitted=false))]
pub fn rolling_witness(
    py: Python<'_>,
    episode: usize,
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    seed: Option<u64>,
    fitted: bool,
) -> PyResult<(String, Option<Vec<usize>>)> {
    let cfg = eval_config(
        config_path,
        config_text,
        &overrides,
        Some(episode + 1),
        seed,
    )?;
    let (_, task) = rolling_task_of(&cfg, fitted)?;
    let start = episode_starts(&task, cfg.eval.seed, Domain::Eval, episode + 1)[episode];
    let (v, w) = py.detach(|| roll_reference::search(&task, start, roll_reference::NODE_BUDGET));
    Ok((verdict_name(v), w))
}

/// The Python name of a verdict: its serde name (`winnable`, `unwinnable`, `undecided`).
fn verdict_name(v: Verdict) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_owned))
        .expect("a verdict serialises to its name")
}

/// Flies baseline `policy` on the evaluation episodes as `uavroute eval --policy NAME
/// --episodes N --seed S` does (`eval.num_envs` envs in lockstep) and returns its
/// report (the fields of an `eval.json` report, without latency) with the episodes:
/// `seed`, `config_hash`, `outcome_codes`, `steps`, `returns`, `reference_times`
/// (NaN = unwinnable; None without the reference) and `starts`.
#[pyfunction]
#[pyo3(signature = (policy, config_path=None, config_text=None, overrides=vec![], episodes=None, seed=None, reference=true, cache_dir=None))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<'py>(
    py: Python<'py>,
    policy: &str,
    config_path: Option<&str>,
    config_text: Option<&str>,
    overrides: Vec<String>,
    episodes: Option<usize>,
    seed: Option<u64>,
    reference: bool,
    cache_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = eval_config(config_path, config_text, &overrides, episodes, seed)?;
    let task = Task::from_config(&cfg);
    make_baseline(policy, &task, cfg.eval.seed)?;
    let starts = episode_starts(&task, cfg.eval.seed, Domain::Eval, cfg.eval.episodes);
    let (rep, ends, refs) = py.detach(|| -> PyResult<_> {
        let refs = (reference && reference::exists(&task))
            .then(|| reference_of(&cfg, &task, &starts, cache_dir.as_ref()));
        let mut p = make_baseline(policy, &task, cfg.eval.seed)?;
        let r = rollout::run(&task, p.as_mut(), starts.clone(), cfg.eval.num_envs, &[])
            .map_err(|e| PyRuntimeError::new_err(format!("{e:#}")))?;
        let rep = report::report_for(&task, &p.name(), &r.ends, refs.as_deref());
        Ok((rep, r.ends, refs))
    })?;
    let text =
        serde_json::to_string(&rep).map_err(|e| PyRuntimeError::new_err(format!("report: {e}")))?;
    let d = py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyDict>()?;
    d.set_item("seed", cfg.eval.seed)?;
    d.set_item(
        "config_hash",
        uavroute_sim::fingerprint::fnv1a(cfg.to_yaml().as_bytes()),
    )?;
    let codes: Vec<i8> = ends.iter().map(|e| e.outcome.code() as i8).collect();
    d.set_item("outcome_codes", PyArray1::from_vec(py, codes))?;
    let steps: Vec<i64> = ends.iter().map(|e| i64::from(e.steps)).collect();
    d.set_item("steps", PyArray1::from_vec(py, steps))?;
    let rets: Vec<f64> = ends.iter().map(|e| e.ret).collect();
    d.set_item("returns", PyArray1::from_vec(py, rets))?;
    d.set_item(
        "reference_times",
        refs.map(|r| PyArray1::from_vec(py, nan_for_none(&r))),
    )?;
    let w = start_fields(&task).len();
    let rows: Vec<f64> = starts.iter().flat_map(|s| start_row(&task, s)).collect();
    let starts_arr: Bound<'_, PyArray2<f64>> = Array2::from_shape_vec((starts.len(), w), rows)
        .expect("rows of start_fields")
        .into_pyarray(py);
    d.set_item("starts", starts_arr)?;
    d.set_item("start_fields", start_fields(&task))?;
    d.set_item("outcome_names", outcome_names())?;
    Ok(d)
}

/// One baseline, acting on the raw observations of a batch of envs from Python.
#[pyclass(module = "uavroute._native", unsendable)]
pub struct Baseline {
    policy: Box<dyn Policy>,
    task: Task,
    /// Decisions into each env's episode (given, or counted since `begin_episode`).
    steps: Vec<u32>,
    encoded: Vec<f32>,
    actions: Vec<usize>,
}

#[pymethods]
impl Baseline {
    /// `Baseline(name, config_path=None, config_text=None, overrides=[], seed=None)`:
    /// `seed` (default `eval.seed`) seeds the random baseline.
    #[new]
    #[pyo3(signature = (name, config_path=None, config_text=None, overrides=vec![], seed=None))]
    fn new(
        name: &str,
        config_path: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
        seed: Option<u64>,
    ) -> PyResult<Baseline> {
        let cfg = load_config(config_path, config_text, &overrides)?;
        let task = Task::from_config(&cfg);
        let policy = make_baseline(name, &task, seed.unwrap_or(cfg.eval.seed))?;
        Ok(Baseline {
            policy,
            task,
            steps: vec![],
            encoded: vec![],
            actions: vec![],
        })
    }

    /// Actions (int64, one per row) for raw observations `raw` (float32, `(n,
    /// raw_dim)`). `steps[i]` (uint32) is the number of decisions env i has taken in its
    /// episode; a 0 starts a new episode (as `begin_episode`). Without `steps` the
    /// policy counts the calls since each env's `begin_episode`.
    #[pyo3(signature = (raw, steps=None))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        raw: PyReadonlyArray2<'py, f32>,
        steps: Option<PyReadonlyArray1<'py, u32>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let r = self.task.raw_dim();
        let shape = raw.shape();
        if shape[1] != r || shape[0] == 0 {
            return Err(PyValueError::new_err(format!(
                "raw observations have shape {shape:?}; give (n, {r}) with n >= 1: {} per env",
                self.task.observer.raw_fields().join(", ")
            )));
        }
        let n = shape[0];
        let raw = raw.as_slice()?;
        if !raw.iter().all(|v| v.is_finite()) {
            return Err(PyValueError::new_err(
                "raw observations must be finite".to_string(),
            ));
        }
        self.steps.resize(n, 0);
        if let Some(s) = &steps {
            let s = s.as_slice()?;
            if s.len() != n {
                return Err(PyValueError::new_err(format!(
                    "steps has {} entries for {n} rows of raw observations: give one per env",
                    s.len()
                )));
            }
            for (i, &k) in s.iter().enumerate() {
                if k == 0 {
                    self.policy.begin_episode(i);
                }
            }
            self.steps.copy_from_slice(s);
        }
        encode_rows(&self.task, raw, &mut self.encoded);
        self.actions.resize(n, 0);
        let active = vec![true; n];
        let obs = Observations {
            active: &active,
            n,
            steps: &self.steps,
            raw,
            raw_dim: r,
            encoded: &self.encoded,
            dim: self.task.obs_dim(),
        };
        self.policy
            .act(&obs, &mut self.actions)
            .map_err(|e| PyRuntimeError::new_err(format!("{e:#}")))?;
        for k in &mut self.steps {
            *k = k.saturating_add(1);
        }
        let out: Vec<i64> = self.actions.iter().map(|&a| a as i64).collect();
        Ok(out.into_pyarray(py))
    }

    /// Env `env` starts a new episode: call before its first `act` (a planning
    /// baseline drops its plan; the step count restarts at 0).
    fn begin_episode(&mut self, env: usize) {
        if self.steps.len() <= env {
            self.steps.resize(env + 1, 0);
        }
        self.steps[env] = 0;
        self.policy.begin_episode(env);
    }

    /// The baseline's name, as reports write it.
    #[getter]
    fn name(&self) -> String {
        self.policy.name()
    }

    #[getter]
    fn raw_fields(&self) -> Vec<&'static str> {
        self.task.observer.raw_fields()
    }

    #[getter]
    fn raw_dim(&self) -> usize {
        self.task.raw_dim()
    }

    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.task.maneuvers.names()
    }
}
