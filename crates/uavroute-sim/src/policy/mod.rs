//! Policies (SPEC §9): the interface that the learned critic (in the trainer, above
//! this crate) and the classical baselines share, and the baselines themselves.

mod dubins;
mod pursuit;
mod random;
mod wind_pursuit;

pub use dubins::DubinsPolicy;
pub use pursuit::PursuitPolicy;
pub use random::RandomPolicy;
pub use wind_pursuit::WindPursuitPolicy;

use crate::config::ConfigError;
use crate::sim::observation::Observations;
use crate::sim::task::Task;

/// Picks one action per env of a batch from its current observations.
pub trait Policy {
    /// Env `env` starts a new episode: whoever resets an env calls this before the
    /// episode's first [`Policy::act`], so a policy with per-episode state (a plan)
    /// never has to guess from the step count. Stateless policies ignore it.
    fn begin_episode(&mut self, _env: usize) {}
    /// Writes `actions[i]` for every env i (idle envs may get any action).
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()>;
    /// Name for reports.
    fn name(&self) -> String;
}

/// Names of the built-in baselines, in report order.
pub const BASELINES: [&str; 4] = ["pursuit", "random", "wind_pursuit", "dubins"];

/// The baselines that apply to `task` (SPEC §9, §10): pursuit and random always,
/// wind-corrected pursuit with wind, the Dubins follower with the approach heading.
pub fn applicable_baselines(task: &Task) -> Vec<&'static str> {
    let sc = &task.scenario;
    BASELINES
        .into_iter()
        .filter(|&b| match b {
            "wind_pursuit" => sc.wind.is_some(),
            "dubins" => sc.approach.is_some(),
            _ => true,
        })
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
        "dubins" => Box::new(DubinsPolicy::new(task)?),
        _ => return Ok(None),
    }))
}
