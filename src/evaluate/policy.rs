//! The policy interface shared by the learned critic and the baselines (SPEC §9).

use crate::config::ConfigError;
use crate::seeding::{stream_rng, Domain};
use crate::sim::env::Task;
use crate::sim::observation::{bearing, Observations};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Picks one action per env of a batch from its current observations.
pub trait Policy {
    /// Writes `actions[i]` for every env i (idle envs may get any action).
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()>;
    /// Name for reports.
    fn name(&self) -> String;
}

/// Uniformly random maneuvers from a seeded stream.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
    n_actions: usize,
}

impl RandomPolicy {
    pub fn new(n_actions: usize, seed: u64) -> RandomPolicy {
        RandomPolicy {
            rng: stream_rng(seed, Domain::Baseline, 0),
            n_actions,
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for a in actions.iter_mut() {
            *a = self.rng.gen_range(0..self.n_actions);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "random".into()
    }
}

/// Geometric pursuit: the maneuver whose one-step heading change best matches the
/// bearing to the target. With the default library this turns hard while
/// |Δψ| exceeds ¾ of a hard step, slightly down to ¼ of one, and flies level inside.
pub struct PursuitPolicy {
    /// Heading change of each maneuver over one decision at v0, rad.
    step_turn: Vec<f64>,
}

impl PursuitPolicy {
    pub fn new(task: &Task) -> PursuitPolicy {
        let step_turn = task
            .maneuvers
            .maneuvers
            .iter()
            .map(|m| m.turn_accel / task.v0 * task.dt)
            .collect();
        PursuitPolicy { step_turn }
    }

    /// Action for bearing Δψ (rad, > 0 = target to the left).
    pub fn action_for(&self, dpsi: f64) -> usize {
        let mut best = 0;
        for (a, &turn) in self.step_turn.iter().enumerate() {
            if (dpsi - turn).abs() < (dpsi - self.step_turn[best]).abs() {
                best = a;
            }
        }
        best
    }
}

impl Policy for PursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = self.action_for(bearing(o[1] as f64, o[2] as f64));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "pursuit".into()
    }
}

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

/// Names of the built-in baselines, in report order.
pub const BASELINES: [&str; 3] = ["pursuit", "random", "wind_pursuit"];

/// The baselines that apply to `task` (SPEC §9, §10): pursuit and random always,
/// wind-corrected pursuit with wind.
pub fn applicable_baselines(task: &Task) -> Vec<&'static str> {
    BASELINES
        .into_iter()
        .filter(|&b| b != "wind_pursuit" || task.scenario.wind.is_some())
        .collect()
}

/// Baseline `name` on `task` (`seed` for the random one); `None` for a name that is
/// not a baseline, an error for one that does not apply to the task.
pub fn baseline(
    name: &str,
    task: &Task,
    seed: u64,
) -> Result<Option<Box<dyn Policy>>, ConfigError> {
    Ok(Some(match name {
        "pursuit" => Box::new(PursuitPolicy::new(task)),
        "random" => Box::new(RandomPolicy::new(task.maneuvers.len(), seed)),
        "wind_pursuit" => Box::new(WindPursuitPolicy::new(task)?),
        _ => return Ok(None),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn pursuit_turns_towards_the_target_by_thresholds() {
        let p = PursuitPolicy::new(&Task::from_config(&Config::default()));
        let hard = 9.81 * 8f64.sqrt() / 200.0; // rad per 1 s step
        assert_eq!(p.action_for(0.0), 0, "on course: level");
        assert_eq!(p.action_for(1.0), 2, "far left: hard left");
        assert_eq!(p.action_for(-1.0), 1, "far right: hard right");
        assert_eq!(p.action_for(0.5 * hard), 4, "a little left: slight left");
        assert_eq!(p.action_for(-0.5 * hard), 3);
        assert_eq!(p.action_for(0.2 * hard), 0);
    }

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
        assert_eq!(applicable_baselines(&task), BASELINES);
        assert_eq!(
            applicable_baselines(&Task::from_config(&Config::default())),
            ["pursuit", "random"]
        );
    }
}
