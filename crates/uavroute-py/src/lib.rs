//! `uavroute._native`: the trainer's torch-free core (`uavroute-sim`) for Python.
//!
//! - [`batch::Batch`]: the Rust environment batch; one call steps every env, numpy
//!   arrays in and out, so the Python wrappers (`uavroute.envs`, `uavroute.sb3`) add a
//!   fixed cost per call, not per env. It also states the observation layout (field
//!   names, dims, the bounds of the Gymnasium spaces).
//! - [`policies`]: the classical baselines (`Baseline`, step by step), their rollouts
//!   over the evaluation episodes with `uavroute eval`'s report (`evaluate`), and the
//!   minimum-time references (`reference_times`, and the lag-aware
//!   `rolling_verdicts`).
//! - [`filter::SafetyFilter`]: the safety filter (`uavroute_sim::filter`) that
//!   `uavroute.load_policy` puts between a network's Q-values and the maneuver flown.
//!
//! Config errors surface as `ValueError` with the trainer's message (same config
//! tree, same validation); bad actions are rejected before any env moves, so the
//! batch stays usable. No torch here: `import uavroute` needs no libtorch.

mod batch;
mod common;
mod filter;
mod policies;
mod task_core;

use pyo3::prelude::*;

/// `fingerprint(text)`: the FNV-1a hash of a config's YAML text, as `uavroute export`
/// writes it into a sidecar's `config_hash`.
#[pyfunction]
fn fingerprint(text: &str) -> String {
    uavroute_sim::fingerprint::fnv1a(text.as_bytes())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<batch::Batch>()?;
    m.add_class::<policies::Baseline>()?;
    m.add_class::<task_core::TaskCore>()?;
    m.add_class::<filter::SafetyFilter>()?;
    m.add_function(wrap_pyfunction!(fingerprint, m)?)?;
    m.add_function(wrap_pyfunction!(policies::baselines, m)?)?;
    m.add_function(wrap_pyfunction!(policies::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(policies::reference_times, m)?)?;
    m.add_function(wrap_pyfunction!(policies::lost_on_the_way, m)?)?;
    m.add_function(wrap_pyfunction!(policies::rolling_verdicts, m)?)?;
    m.add_function(wrap_pyfunction!(policies::rolling_witness, m)?)?;
    m.add("OUTCOMES", batch::outcome_names())?;
    m.add("BASELINES", uavroute_sim::policy::BASELINES.to_vec())?;
    m.add(
        "POLICY_MEANING_KEYS",
        uavroute_sim::config::POLICY_MEANING_KEYS.to_vec(),
    )?;
    Ok(())
}
