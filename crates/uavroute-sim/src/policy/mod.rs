//! Policies (SPEC §9): the interface that the learned critic (in the trainer, above
//! this crate) and the classical baselines share, and the baselines themselves.

mod dubins;
mod dubins_route;
mod pursuit;
mod random;
mod route_search;
mod shielded_pursuit;
mod wind_pursuit;
mod zone_avoidance;
mod zone_route_search;

pub use dubins::DubinsPolicy;
pub use dubins_route::{CrossingGrid, DubinsRoutePolicy};
pub use pursuit::PursuitPolicy;
pub use random::RandomPolicy;
pub use route_search::RouteSearchPolicy;
pub use shielded_pursuit::shielded_pursuit;
pub use wind_pursuit::WindPursuitPolicy;
pub use zone_avoidance::{
    TangentGraphPolicy, ZoneGapPursuitPolicy, ZoneGapRoutePolicy, ZonePursuitPolicy,
};
pub use zone_route_search::ZoneRouteSearchPolicy;

use crate::config::{ConfigError, Encoding};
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
    /// The safety filter around the policy, described, and what it changed so far
    /// (`None`: no filter).
    fn interventions(&self) -> Option<(String, crate::filter::Interventions)> {
        None
    }
}

/// Names of the built-in baselines, in report order: of those that apply to a task the
/// strongest comes first, the one a learned policy's headline is compared with
/// (`shielded_pursuit` with roll dynamics, `dubins_route_search` on a route without
/// zones, `zone_route_search` on a route with zones (`zone_gap_route` without the `area`
/// encoding), `zone_gap_pursuit` with zones on one
/// target, `dubins` with an approach heading, `wind_pursuit` in wind; docs/results.md).
pub const BASELINES: [&str; 14] = [
    "shielded_pursuit",
    "dubins_route_search",
    "zone_route_search",
    "zone_gap_route",
    "zone_gap_pursuit",
    "tangent_graph",
    "zone_pursuit",
    "dubins",
    "wind_pursuit",
    "dubins_route_disk",
    "dubins_route",
    "pursuit",
    "waypoint_pursuit",
    "random",
];

/// The baselines that apply to `task` (SPEC §9, §10, §12, §13): pursuit (named
/// `waypoint_pursuit` on a route) and random always, wind-corrected pursuit with
/// wind, pursuit behind the rolling wall shield with roll dynamics on a single target
/// in calm air without an approach heading or zones (it is blind to them),
/// the Dubins follower with the approach heading on a single target, the route
/// planners on a route (the search, which sees the walls, with the `area` encoding and
/// without zones), the zone baselines with zones (`zone_gap_route` on a route, and
/// `zone_route_search` there with the `area` encoding).
pub fn applicable_baselines(task: &Task) -> Vec<&'static str> {
    let sc = &task.scenario;
    let route = sc.route.is_some();
    BASELINES
        .into_iter()
        .filter(|&b| match b {
            "pursuit" => !route,
            "waypoint_pursuit" | "dubins_route" | "dubins_route_disk" => route,
            "dubins_route_search" => {
                route && sc.zones.is_none() && task.observer.encoding == Encoding::Area
            }
            "wind_pursuit" => sc.wind.is_some() && !route,
            "shielded_pursuit" => sc.zones.is_none() && shielded_pursuit(task).is_ok(),
            "dubins" => sc.approach.is_some() && !route,
            "zone_gap_pursuit" | "zone_pursuit" | "tangent_graph" => sc.zones.is_some(),
            "zone_gap_route" => sc.zones.is_some() && route,
            "zone_route_search" => {
                sc.zones.is_some() && route && task.observer.encoding == Encoding::Area
            }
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
        "pursuit" | "waypoint_pursuit" => {
            if (name == "waypoint_pursuit") != task.scenario.route.is_some() {
                return Err(ConfigError(format!(
                    "{name} does not apply here: pursuit flies a single target, waypoint_pursuit a route (scenario.route.enabled)"
                )));
            }
            Box::new(PursuitPolicy::new(task))
        }
        "random" => Box::new(RandomPolicy::new(task.maneuvers.len(), seed)),
        "shielded_pursuit" => Box::new(shielded_pursuit(task)?),
        "wind_pursuit" => Box::new(WindPursuitPolicy::new(task)?),
        "dubins" => Box::new(DubinsPolicy::new(task)?),
        "dubins_route" => Box::new(DubinsRoutePolicy::new(task, false)?),
        "dubins_route_disk" => Box::new(DubinsRoutePolicy::new(task, true)?),
        "dubins_route_search" => Box::new(RouteSearchPolicy::new(task)?),
        "zone_gap_pursuit" => Box::new(ZoneGapPursuitPolicy::new(task)?),
        "zone_gap_route" => Box::new(ZoneGapRoutePolicy::new(task)?),
        "zone_route_search" => Box::new(ZoneRouteSearchPolicy::new(task)?),
        "zone_pursuit" => Box::new(ZonePursuitPolicy::new(task)?),
        "tangent_graph" => Box::new(TangentGraphPolicy::new(task)?),
        _ => return Ok(None),
    }))
}
