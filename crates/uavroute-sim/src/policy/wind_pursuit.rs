//! The `wind_pursuit` baseline (SPEC §10.2): pursuit of the ground track.

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::observation::{bearing, Observations};
use crate::sim::task::Task;

/// Wind-corrected pursuit (SPEC §10.2): points the ground track, not the nose, at the
/// target. The air heading that cancels the wind's cross-track part `W·sin(ψ_W − ψ_T)`
/// is `ψ_a = ψ_T − asin(W·sin(ψ_W − ψ_T) / v)` (the crab angle); it then turns like
/// [`PursuitPolicy`] towards ψ_a. Reads the wind from the raw fields, which carry it
/// whether or not the critic observes it.
pub struct WindPursuitPolicy {
    pursuit: PursuitPolicy,
    v: f64,
    /// Index of the wind speed in the raw fields (direction follows).
    wind_at: usize,
}

impl WindPursuitPolicy {
    /// Fails for a task without wind (the raw fields hold none).
    pub fn new(task: &Task) -> Result<WindPursuitPolicy, ConfigError> {
        if task.scenario.wind.is_none() {
            return Err(ConfigError(
                "wind_pursuit needs a task with wind: set scenario.wind.enabled=true (e.g. --config configs/wind.yaml)".into(),
            ));
        }
        Ok(WindPursuitPolicy {
            pursuit: PursuitPolicy::new(task),
            v: task.v0,
            wind_at: task.observer.wind_at(),
        })
    }

    /// Air heading whose ground track points at azimuth ψ_T in wind (W, ψ_W).
    pub fn crab_heading(&self, psi_t: f64, w: f64, psi_w: f64) -> f64 {
        let cross = (w * (psi_w - psi_t).sin() / self.v).clamp(-1.0, 1.0);
        psi_t - cross.asin()
    }
}

impl Policy for WindPursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            let (w, psi_w) = (o[self.wind_at] as f64, o[self.wind_at + 1] as f64);
            let psi_a = self.crab_heading(o[1] as f64, w, psi_w);
            *a = self.pursuit.action_for(bearing(psi_a, o[2] as f64));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "wind_pursuit".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::policy::applicable_baselines;

    #[test]
    fn the_crab_heading_cancels_the_cross_wind() {
        let mut c = Config::default();
        c.scenario.wind.enabled = true;
        let task = Task::from_config(&c);
        let p = WindPursuitPolicy::new(&task).unwrap();
        for (psi_t, w, psi_w) in [
            (0.0, 50.0, 1.0),
            (2.0, 30.0, 5.0),
            (4.0, 49.0, 4.0),
            (1.0, 0.0, 0.3),
        ] {
            let psi_a = p.crab_heading(psi_t, w, psi_w);
            // Ground velocity v·u(ψ_a) + W has no component across the line of sight
            // and a positive one along it.
            let gx = 200.0 * psi_a.cos() + w * psi_w.cos();
            let gz = -200.0 * psi_a.sin() - w * psi_w.sin();
            let (ux, uz) = (psi_t.cos(), -psi_t.sin());
            assert!((gx * uz - gz * ux).abs() < 1e-9, "cross-track at {psi_t}");
            assert!(gx * ux + gz * uz > 0.0);
        }
        assert!(WindPursuitPolicy::new(&Task::from_config(&Config::default())).is_err());
        assert_eq!(
            applicable_baselines(&task),
            ["wind_pursuit", "pursuit", "random"],
            "the strongest first"
        );
        assert_eq!(
            applicable_baselines(&Task::from_config(&Config::default())),
            ["pursuit", "random"]
        );
    }
}
