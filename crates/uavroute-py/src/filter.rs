//! The PyO3 class [`SafetyFilter`]: the sim crate's safety filter (`uavroute_sim::filter`)
//! for Python, so a network run in torch (`uavroute.load_policy`) decides behind the
//! same filter, bit for bit, as `uavroute eval` flies it.

use crate::common::load_config;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use uavroute_sim::filter::{self, Cause};
use uavroute_sim::sim::task::Task;

/// The decisions of one call: flown maneuvers, the wrapped policy's own choices, the
/// cause of each change (0 none, 1 mask, 2 prior, 3 keep rule) and whether no
/// maneuver passed the wall test.
type Choices<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<bool>>,
);

/// The safety filter of a config's task (its `filter` section).
#[pyclass(module = "uavroute._native", unsendable)]
pub struct SafetyFilter {
    filter: filter::SafetyFilter,
    raw_dim: usize,
    actions: usize,
}

#[pymethods]
impl SafetyFilter {
    /// `SafetyFilter(config_path=None, config_text=None, overrides=[])`: the filter
    /// the config's `filter` section asks for (ValueError where it is `none` or the
    /// task does not admit it).
    #[new]
    #[pyo3(signature = (config_path=None, config_text=None, overrides=vec![]))]
    fn new(
        config_path: Option<&str>,
        config_text: Option<&str>,
        overrides: Vec<String>,
    ) -> PyResult<SafetyFilter> {
        let config = load_config(config_path, config_text, &overrides)?;
        let task = Task::from_config(&config);
        let f = filter::SafetyFilter::of(&task)
            .map_err(|e| PyValueError::new_err(e.0))?
            .ok_or_else(|| {
                PyValueError::new_err(
                    "the config's filter.walls is none: there is no filter to build",
                )
            })?;
        Ok(SafetyFilter {
            filter: f,
            raw_dim: task.raw_dim(),
            actions: task.maneuvers.len(),
        })
    }

    /// Row i of `raw` (float32, `(n, raw_dim)`) and `scores` (float64, `(n, A)`: the
    /// wrapped policy's Q-values) is env i's decision. `command` (float64, `(n,)`) is
    /// each env's bank command in flight (rad) where the caller knows it; without it
    /// each env's previous decision's bank is in flight (wings level after
    /// `begin_episode`). Returns (actions, the policy's own choices, causes, no safe
    /// action), each `(n,)`.
    #[pyo3(signature = (raw, scores, command=None))]
    fn choose<'py>(
        &mut self,
        py: Python<'py>,
        raw: PyReadonlyArray2<'py, f32>,
        scores: PyReadonlyArray2<'py, f64>,
        command: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Choices<'py>> {
        let (rs, ss) = (raw.shape(), scores.shape());
        let n = rs[0];
        if rs[1] != self.raw_dim || ss != [n, self.actions] {
            return Err(PyValueError::new_err(format!(
                "raw has shape {rs:?} and scores {ss:?}: give (n, {}) and (n, {}) for the same n",
                self.raw_dim, self.actions
            )));
        }
        let (raw, scores) = (raw.as_slice()?, scores.as_slice()?);
        if !raw.iter().all(|v| v.is_finite()) || scores.iter().any(|v| v.is_nan()) {
            return Err(PyValueError::new_err(
                "raw observations must be finite and scores not NaN",
            ));
        }
        let command = command.as_ref().map(|c| c.as_slice()).transpose()?;
        if let Some(c) = command {
            if c.len() != n || !c.iter().all(|v| v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "command has {} entries for {n} rows: give one finite bank (rad) per row",
                    c.len()
                )));
            }
        }
        let (r, k) = (self.raw_dim, self.actions);
        let mut out = (vec![], vec![], vec![], vec![]);
        for i in 0..n {
            let d = self.filter.choose(
                i,
                &raw[i * r..(i + 1) * r],
                &scores[i * k..(i + 1) * k],
                command.map(|c| c[i]),
            );
            out.0.push(d.action as i64);
            out.1.push(d.policy as i64);
            out.2.push(match d.cause {
                None => 0u8,
                Some(Cause::Mask) => 1,
                Some(Cause::Prior) => 2,
                Some(Cause::Keep) => 3,
            });
            out.3.push(d.no_safe_action);
        }
        Ok((
            out.0.into_pyarray(py),
            out.1.into_pyarray(py),
            out.2.into_pyarray(py),
            out.3.into_pyarray(py),
        ))
    }

    /// Env `env` starts an episode: wings level, nothing changed yet.
    fn begin_episode(&mut self, env: usize) {
        self.filter.begin_episode(env);
    }

    /// What the filter changed so far: a dict of `decisions`, `by_mask`, `by_prior`,
    /// `by_keep`, `no_safe_action`, `episodes`, `episodes_changed`.
    fn interventions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.filter.interventions();
        let d = PyDict::new(py);
        for (k, v) in [
            ("decisions", c.decisions),
            ("by_mask", c.by_mask),
            ("by_prior", c.by_prior),
            ("by_keep", c.by_keep),
            ("no_safe_action", c.no_safe_action),
            ("episodes", c.episodes),
            ("episodes_changed", c.episodes_changed),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The filter's wall test and parameters, in words.
    #[getter]
    fn description(&self) -> String {
        self.filter.describe()
    }
}
