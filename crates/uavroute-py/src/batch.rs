//! The PyO3 class [`Batch`]: `n` envs of the Rust batch, stepped in one call.

use crate::common::{
    bounds, load_config, obs_fields, parse_domain, start_fields, start_of, start_row,
};
use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use uavroute_sim::config::Config;
use uavroute_sim::seeding::Domain;
use uavroute_sim::sim::batch::{Autoreset, EnvBatch, StepOut};
use uavroute_sim::sim::task::{episode_starts, Outcome, Task};

/// Low, high, raw low, raw high.
type BoundsArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// Outcome names, indexed by the codes [`Batch::step`] returns (−1: still flying).
pub fn outcome_names() -> Vec<&'static str> {
    Outcome::ALL.iter().map(|o| o.name()).collect()
}

/// Arrays of one batched step: encoded and raw observations, rewards, flags, outcomes.
type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i8>>,
);

/// Encoded and raw observation of one env.
type ObsPair<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>);

/// Encoded and raw observations of the batch, `[n, obs_dim]` and `[n, raw_dim]`.
type BatchObs<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>);

/// One env's step: obs, raw obs, reward, terminated, truncated, outcome name.
type OneStep<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
    f64,
    bool,
    bool,
    Option<&'static str>,
);

/// `n` route-guidance environments stepped in lockstep by Rust.
#[pyclass(module = "uavroute._native")]
pub struct Batch {
    env: EnvBatch,
    out: StepOut,
    actions: Vec<usize>,
    /// Envs that have had a stream (a seed, or entropy on their first reset).
    seeded: Vec<bool>,
    /// Outcome code per env of the last step (−1: not finished).
    outcome: Vec<i8>,
    /// Raw observation of each env that finished in the last step (SAME_STEP's final).
    final_raw: Vec<f32>,
    config: Config,
}

fn parse_autoreset(mode: &str) -> PyResult<Autoreset> {
    match mode {
        "next_step" => Ok(Autoreset::NextStep),
        "same_step" => Ok(Autoreset::SameStep),
        _ => Err(PyValueError::new_err(format!(
            "autoreset mode '{mode}' is not one of next_step, same_step"
        ))),
    }
}

impl Batch {
    fn n(&self) -> usize {
        self.env.len()
    }

    /// Checks every action before any env moves, so a bad call changes nothing.
    fn take_actions(&mut self, actions: &[i64]) -> PyResult<()> {
        let n_actions = self.env.task.maneuvers.len();
        if actions.len() != self.n() {
            return Err(PyValueError::new_err(format!(
                "actions has {} entries; give one per env, shape ({},)",
                actions.len(),
                self.n()
            )));
        }
        for (i, &a) in actions.iter().enumerate() {
            if a < 0 || a as usize >= n_actions {
                return Err(PyValueError::new_err(format!(
                    "action {a} of env {i} is out of range: the maneuver library has {n_actions} maneuvers, actions 0..{}",
                    n_actions - 1
                )));
            }
            self.actions[i] = a as usize;
        }
        Ok(())
    }

    /// Steps the batch on `self.actions`, recording outcome codes and final raw rows.
    fn advance(&mut self) {
        self.env.step(&self.actions, &mut self.out);
        self.outcome.fill(-1);
        let r = self.env.task.raw_dim();
        let mut raw = [0.0; uavroute_sim::sim::observation::MAX_RAW_DIM];
        for e in &self.out.finished {
            self.outcome[e.env] = e.outcome.code() as i8;
            let row = e.env * r..(e.env + 1) * r;
            if self.env.autoreset == Autoreset::NextStep {
                // Not reset yet: the batch's own row is the final one.
                self.final_raw[row.clone()].copy_from_slice(&self.env.obs_raw[row]);
                continue;
            }
            // Reset already: the final row rebuilt from the episode's end record, which
            // holds everything the observer reads (pose, conditions, waypoint leg, and
            // the final bank and roll rate, zero without roll dynamics): the row the
            // step wrote before the reset.
            self.env.task.observer.raw(
                (e.north, e.east, e.psi),
                e.attitude,
                &e.cond,
                e.leg,
                &mut raw,
            );
            for (dst, &src) in self.final_raw[row].iter_mut().zip(&raw) {
                *dst = src as f32;
            }
        }
    }

    /// Observation rows the caller sees after a step: the final observation of a
    /// finished env under SAME_STEP is in `out.next_obs` and `final_raw`; the returned
    /// rows are always the batch's current ones.
    fn obs_arrays<'py>(&self, py: Python<'py>) -> BatchObs<'py> {
        let n = self.n();
        let (d, r) = (self.env.task.obs_dim(), self.env.task.raw_dim());
        let obs = Array2::from_shape_vec((n, d), self.env.obs.clone()).expect("n×d");
        let raw = Array2::from_shape_vec((n, r), self.env.obs_raw.clone()).expect("n×r");
        (obs.into_pyarray(py), raw.into_pyarray(py))
    }

    fn row<'py>(&self, py: Python<'py>, i: usize) -> ObsPair<'py> {
        let (d, r) = (self.env.task.obs_dim(), self.env.task.raw_dim());
        (
            PyArray1::from_slice(py, &self.env.obs[i * d..(i + 1) * d]),
            PyArray1::from_slice(py, &self.env.obs_raw[i * r..(i + 1) * r]),
        )
    }
}

#[pymethods]
impl Batch {
    /// `Batch(num_envs, config_path=None, config_text=None, overrides=[], autoreset="next_step")`.
    #[new]
    #[pyo3(signature = (num_envs, config_path=None, config_text=None, overrides=vec![], autoreset="next_step"))]
    fn new(
        num_envs: usize,
        config_path: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
        autoreset: &str,
    ) -> PyResult<Batch> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let cfg = load_config(config_path, config_text, &overrides)?;
        let task = Task::from_config(&cfg);
        let r = task.raw_dim();
        let mut env = EnvBatch::with_streams(task, num_envs, 0);
        env.autoreset = parse_autoreset(autoreset)?;
        Ok(Batch {
            out: StepOut::default(),
            actions: vec![0; num_envs],
            seeded: vec![false; num_envs],
            outcome: vec![-1; num_envs],
            final_raw: vec![0.0; num_envs * r],
            config: cfg,
            env,
        })
    }

    /// Resets the envs where `mask` is true (all if None): env i takes stream 0 of
    /// `seeds[i]` when given (the episodes of a one-env Rust batch with that seed),
    /// an entropy seed on its first reset otherwise, and starts at `starts[i]`
    /// (north_m, east_m, heading_rad) when given, else at its stream's next start.
    #[pyo3(signature = (seeds, starts=None, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        starts: Option<PyReadonlyArray2<'py, f64>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<BatchObs<'py>> {
        let n = self.n();
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} envs: give one per env (or an int, or None)",
                seeds.len()
            )));
        }
        if let Some(s) = &starts {
            let fields = start_fields(&self.env.task);
            if s.shape() != [n, fields.len()] {
                return Err(PyValueError::new_err(format!(
                    "starts has shape {:?}; give ({n}, {}): {} per env",
                    s.shape(),
                    fields.len(),
                    fields.join(", ")
                )));
            }
        }
        let mask = mask.unwrap_or_else(|| vec![true; n]);
        if mask.len() != n {
            return Err(PyValueError::new_err(format!(
                "reset_mask must have shape ({n},)"
            )));
        }
        let mut chosen = vec![None; n];
        if let Some(s) = &starts {
            for (i, c) in chosen.iter_mut().enumerate().filter(|(i, _)| mask[*i]) {
                *c = Some(start_of(&self.env.task, s, i)?);
            }
        }
        for i in (0..n).filter(|&i| mask[i]) {
            match seeds[i] {
                Some(s) => self.env.reseed(i, s),
                None if !self.seeded[i] => self.env.reseed(i, rand::random()),
                None => true,
            };
            self.seeded[i] = true;
            self.env.restart(i, chosen[i]);
        }
        Ok(self.obs_arrays(py))
    }

    /// One lockstep step: `actions` int64 of shape (num_envs,). Returns encoded obs,
    /// raw obs, rewards, terminated, truncated, outcome codes (−1 while flying).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<StepArrays<'py>> {
        self.take_actions(actions.as_slice()?)?;
        if self.n() >= 64 {
            py.detach(|| self.advance());
        } else {
            self.advance();
        }
        let (obs, raw) = self.obs_arrays(py);
        let o = &self.out;
        let reward: Array1<f64> = o.reward.iter().map(|&r| f64::from(r)).collect();
        Ok((
            obs,
            raw,
            reward.into_pyarray(py),
            PyArray1::from_slice(py, &o.terminated),
            PyArray1::from_slice(py, &o.truncated),
            PyArray1::from_slice(py, &self.outcome),
        ))
    }

    /// One step of a one-env batch: (obs, raw, reward, terminated, truncated, outcome
    /// name or None), without array arguments (the single env's fast path).
    fn step_one<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<OneStep<'py>> {
        self.take_actions(&[action])?;
        self.advance();
        let (obs, raw) = self.row(py, 0);
        let code = self.outcome[0];
        let o = &self.out;
        Ok((
            obs,
            raw,
            f64::from(o.reward[0]),
            o.terminated[0],
            o.truncated[0],
            (code >= 0).then(|| Outcome::ALL[code as usize].name()),
        ))
    }

    /// Final encoded and raw observations of the envs that finished in the last step
    /// (meaningful under SAME_STEP, where the batch has already reset them).
    fn final_obs<'py>(&self, py: Python<'py>) -> BatchObs<'py> {
        let n = self.n();
        let (d, r) = (self.env.task.obs_dim(), self.env.task.raw_dim());
        let obs = Array2::from_shape_vec((n, d), self.out.next_obs.clone()).expect("n×d");
        let raw = Array2::from_shape_vec((n, r), self.final_raw.clone()).expect("n×r");
        (obs.into_pyarray(py), raw.into_pyarray(py))
    }

    /// Flight state `[north_m, east_m, altitude_m, speed, theta, psi]` per env.
    fn flight_states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let s = &self.env.state;
        let rows: Vec<f64> = (0..self.n())
            .flat_map(|i| [s.x[i], s.z[i], s.y[i], s.v[i], s.theta[i], s.psi[i]])
            .collect();
        Array2::from_shape_vec((self.n(), 6), rows)
            .expect("n×6")
            .into_pyarray(py)
    }

    /// Decisions taken in each env's current episode.
    fn episode_steps(&self) -> Vec<u32> {
        self.env.state.steps.clone()
    }

    /// `n` episode starts (`start_fields` columns: north_m, east_m, heading_rad, then
    /// the scenarios' psi_f_rad, wind_mps, wind_dir_rad) of `domain` under `seed`:
    /// with domain "eval" and `eval.seed`, the episodes `uavroute eval` runs.
    #[pyo3(signature = (n, seed, domain="eval"))]
    fn episode_starts<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        seed: u64,
        domain: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let starts = episode_starts(&self.env.task, seed, parse_domain(domain)?, n);
        let task = &self.env.task;
        let w = start_fields(task).len();
        let rows: Vec<f64> = starts.iter().flat_map(|s| start_row(task, s)).collect();
        Ok(Array2::from_shape_vec((n, w), rows)
            .expect("n rows of start_fields")
            .into_pyarray(py))
    }

    /// Column names of a start row (`episode_starts`, `reset(starts=…)`).
    #[getter(start_fields)]
    fn start_fields_py(&self) -> Vec<String> {
        start_fields(&self.env.task)
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.n()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.task.obs_dim()
    }

    #[getter]
    fn raw_dim(&self) -> usize {
        self.env.task.raw_dim()
    }

    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.env.task.maneuvers.names()
    }

    #[getter]
    fn raw_fields(&self) -> Vec<&'static str> {
        self.env.task.observer.raw_fields()
    }

    /// Names of the encoded observation's entries (the critic's input), in order.
    #[getter]
    fn obs_fields(&self) -> Vec<String> {
        obs_fields(&self.env.task)
    }

    /// Bounds of one env's observations: `(low, high, raw_low, raw_high)`, float64
    /// arrays of `obs_dim` and `raw_dim` entries (inf where unbounded), the limits of
    /// the Gymnasium spaces.
    fn observation_bounds<'py>(&self, py: Python<'py>) -> BoundsArrays<'py> {
        let b = bounds(&self.env.task);
        (
            PyArray1::from_vec(py, b.low),
            PyArray1::from_vec(py, b.high),
            PyArray1::from_vec(py, b.raw_low),
            PyArray1::from_vec(py, b.raw_high),
        )
    }

    #[getter]
    fn encoding(&self) -> String {
        format!("{:?}", self.env.task.observer.encoding).to_lowercase()
    }

    /// The validated config tree, as YAML (every key, defaults filled in).
    #[getter]
    fn config_yaml(&self) -> String {
        self.config.to_yaml()
    }

    /// The config's seed of an episode domain: `eval.seed`, `training.heldout_seed`
    /// or the run's `seed`.
    fn default_seed(&self, domain: &str) -> PyResult<u64> {
        Ok(match parse_domain(domain)? {
            Domain::Eval => self.config.eval.seed,
            Domain::HeldOut => self.config.training.heldout_seed,
            _ => self.config.seed,
        })
    }

    #[getter]
    fn autoreset(&self) -> &'static str {
        match self.env.autoreset {
            Autoreset::NextStep => "next_step",
            Autoreset::SameStep => "same_step",
        }
    }

    /// Task constants: half side, D_min, max steps, dt, v0, D normaliser, hard-turn
    /// radius, scenarios.
    #[getter]
    fn task<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let t = &self.env.task;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("area_half_m", t.half)?;
        d.set_item("d_min_m", t.d_min)?;
        d.set_item("max_steps", t.max_steps)?;
        d.set_item("dt_s", t.dt)?;
        d.set_item("v0_mps", t.v0)?;
        d.set_item("d_max_m", t.observer.d_max)?;
        d.set_item("turn_radius_m", t.turn_radius)?;
        d.set_item("approach", t.scenario.approach.is_some())?;
        d.set_item("wind", t.scenario.wind.is_some())?;
        d.set_item("wind_observed", t.observer.wind_observed)?;
        let w_max = t
            .scenario
            .wind
            .map_or(0.0, |w| w.speed.unwrap_or(w.max_speed));
        d.set_item("wind_max_mps", w_max)?;
        Ok(d)
    }
}
