//! Mission scenarios (SPEC §13): waypoint routes and no-fly zones, the `scenario.route`
//! and `scenario.zones` sections. Both off by default; with both off nothing is drawn
//! and the task is the paper's, bit for bit.

use super::{bad, finite, Config, ConfigError};
use serde::{Deserialize, Serialize};

/// Most waypoints of a route (and so most lookahead + 1).
pub const MAX_WAYPOINTS: usize = 8;
/// Most no-fly zones of an episode.
pub const MAX_ZONES: usize = 8;

/// Waypoint routes (SPEC §13.1): N ordered waypoints, the last one at the centre of
/// the area (the target of the paper's task), captured in order within `capture_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RouteConfig {
    pub enabled: bool,
    /// Waypoints N per route, 2..=8 (the start is not one).
    pub waypoints: usize,
    /// Leg lengths (start → first waypoint, then between waypoints), uniform per leg, m.
    pub leg_m: [f64; 2],
    /// Turn of the route at each waypoint but the last (the change of leg direction),
    /// uniform in this range, degrees, to a random side.
    pub turn_deg: [f64; 2],
    /// Capture radius of every waypoint, m (`null`: env.d_min).
    pub capture_m: Option<f64>,
    /// Waypoints after the current one in the observation, 0..N−1.
    pub lookahead: usize,
    /// Reward for each waypoint reached before the last (whose reward is
    /// reward.success).
    pub bonus: f64,
    /// What the shaping's distance is measured to along the route.
    pub potential: RoutePotential,
}

/// The potential of the route's shaping (SPEC §5's progress, eq. 8, on a route).
///
/// With `leg` it restarts at each waypoint, so the shaping earned on a leg is the
/// distance from the point of capture to the next waypoint: capturing on the near side
/// of a disk, as the best planners do, shortens the next leg and with it the shaping
/// paid for it, which outweighs the step cost saved (per step a straight approach
/// earns 1 of progress and pays `reward.step_cost` < 1). With `route` the potential is
/// the distance to the current waypoint plus the rest of the route through the
/// waypoint centres: the capture step pays the potential's drop, the episode's
/// shaping telescopes to a constant, and only the step cost ranks paths by time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoutePotential {
    Leg,
    Route,
}

impl Default for RouteConfig {
    fn default() -> Self {
        RouteConfig {
            enabled: false,
            waypoints: 3,
            leg_m: [5000.0, 15000.0],
            turn_deg: [0.0, 150.0],
            capture_m: None,
            lookahead: 1,
            bonus: 1.0,
            potential: RoutePotential::Leg,
        }
    }
}

/// No-fly zones (SPEC §13.2): K circles per episode that the flown path must never
/// enter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZonesConfig {
    pub enabled: bool,
    /// Zones K per episode, 1..=8.
    pub count: usize,
    /// Zone radius, uniform per zone, m.
    pub radius_m: [f64; 2],
    /// Nearest zones in the observation, M in 1..=8 (padded when K < M).
    pub observed: usize,
    /// What the shaping's distance to the goal goes around.
    pub potential: ZonePotential,
    /// Adds to each observed zone's encoding the half-angle it subtends and
    /// exp(−edge / `clearance_m`), m (`null`: neither). Near a zone the edge distance
    /// over L/2 moves by 0.008 a decision, too little for the critic to resolve the
    /// one decision that enters it; these two read the collision geometry directly.
    pub clearance_m: Option<f64>,
}

/// The potential of the shaping (SPEC §5's progress, eq. 8) with no-fly zones.
///
/// With `straight` it is the straight-line distance to the goal, so the shaping pays
/// for flying at a zone that stands on the line, and a detour around it earns less
/// than the step cost: the zones are learned from the failures alone. With `around`
/// it is the shortest path to the goal around the zones (the tangent graph of
/// [`crate::sim::zone_paths`], the same as the zones' reference): flying along the
/// way round earns full progress, flying at a zone's centre only the cosine of the
/// half-angle it subtends (0 on its edge), and the episode's shaping still
/// telescopes to a constant. With `planner` it is `zone_route_search`'s way to go on
/// the current leg: the turn-then-straight path from the UAV's pose into the
/// waypoint's disk, around the zones inflated by the planner's 500 m where they
/// block the line ([`crate::sim::zone_paths::ZoneWay`]); it counts the heading, so
/// turning towards the way round pays before the turn is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZonePotential {
    Straight,
    Around,
    Planner,
}

impl Default for ZonesConfig {
    fn default() -> Self {
        ZonesConfig {
            enabled: false,
            count: 3,
            radius_m: [2000.0, 5000.0],
            observed: 3,
            potential: ZonePotential::Straight,
            clearance_m: None,
        }
    }
}

fn range(key: &str, [lo, hi]: [f64; 2], min: f64, max: f64) -> Result<(), ConfigError> {
    if lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max {
        Ok(())
    } else {
        Err(bad(format!(
            "{key} = [{lo}, {hi}] must be a range [lo, hi] with {min} <= lo <= hi <= {max}"
        )))
    }
}

fn count(key: &str, v: usize, lo: usize, hi: usize) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(bad(format!("{key} = {v} must be in {lo}..={hi}")))
    }
}

impl Config {
    /// The capture radius of route waypoints, m.
    pub fn capture_radius(&self) -> f64 {
        self.scenario.route.capture_m.unwrap_or(self.env.d_min)
    }

    pub(super) fn validate_missions(&self) -> Result<(), ConfigError> {
        let (r, z) = (&self.scenario.route, &self.scenario.zones);
        let half = self.env.area_size / 2.0;
        if r.enabled {
            count("scenario.route.waypoints", r.waypoints, 2, MAX_WAYPOINTS)?;
            range("scenario.route.leg_m", r.leg_m, 1.0, half)?;
            range("scenario.route.turn_deg", r.turn_deg, 0.0, 180.0)?;
            let cap = self.capture_radius();
            if !(cap > 0.0 && cap < r.leg_m[0] / 2.0) {
                return Err(bad(format!(
                    "scenario.route.capture_m = {cap} must be in (0, scenario.route.leg_m[0] / 2 = {}): capture disks must not touch",
                    r.leg_m[0] / 2.0
                )));
            }
            // A straight route of the shortest legs fits along an axis: the backwards
            // draw then always has routes to find (else it would redraw for ever).
            let room = half - cap;
            if r.waypoints as f64 * r.leg_m[0] > room {
                return Err(bad(format!(
                    "scenario.route.waypoints × scenario.route.leg_m[0] = {} × {} m exceeds the room of the area ({room} m = env.area_size / 2 − capture radius): fewer waypoints, shorter legs or a larger area",
                    r.waypoints, r.leg_m[0]
                )));
            }
            count("scenario.route.lookahead", r.lookahead, 0, r.waypoints - 1)?;
            finite("scenario.route.bonus", r.bonus)?;
            if self.env.near_start_fraction > 0.0 || self.env.edge_start_fraction > 0.0 {
                return Err(bad(
                    "scenario.route draws every start from the route: set env.near_start_fraction and env.edge_start_fraction to 0",
                ));
            }
            if self.reward.potential != super::Potential::Distance {
                return Err(bad(
                    "scenario.route shapes on the distance to the current waypoint: set reward.potential = distance",
                ));
            }
        }
        if z.enabled {
            count("scenario.zones.count", z.count, 1, MAX_ZONES)?;
            count("scenario.zones.observed", z.observed, 1, MAX_ZONES)?;
            // Start and waypoints (at most 9 disks of radius r + capture) then cover
            // less than the area, so every draw has centres to find.
            let cap = if r.enabled {
                self.capture_radius()
            } else {
                self.env.d_min
            };
            range("scenario.zones.radius_m", z.radius_m, 1.0, half / 4.0 - cap)?;
            if let Some(c) = z.clearance_m {
                if !(c.is_finite() && c > 0.0) {
                    return Err(bad(format!(
                        "scenario.zones.clearance_m = {c} must be a positive length in m (or null)"
                    )));
                }
            }
            let name = match z.potential {
                ZonePotential::Straight => "straight",
                ZonePotential::Around => "around",
                ZonePotential::Planner => "planner",
            };
            if z.potential != ZonePotential::Straight
                && self.reward.potential != super::Potential::Distance
            {
                return Err(bad(format!(
                    "scenario.zones.potential = {name} measures the way around the zones: set reward.potential = distance (or scenario.zones.potential = straight)"
                )));
            }
            if z.potential == ZonePotential::Planner
                && r.enabled
                && r.potential == RoutePotential::Route
            {
                // The planner's way ends at the disk's edge and the rest of the route is
                // counted from the centre: the potential would drop by the capture
                // radius at every capture.
                return Err(bad(
                    "scenario.zones.potential = planner measures the way into the current waypoint's disk, scenario.route.potential = route the rest from its centre: set scenario.route.potential = leg (or scenario.zones.potential = around)",
                ));
            }
            if self.maneuvers.list.as_ref().is_some_and(|l| {
                l.iter().any(|m| {
                    m.nx != 0.0 || (m.ny * m.gamma_deg.to_radians().cos() - 1.0).abs() > 1e-9
                })
            }) {
                return Err(bad(
                    "scenario.zones needs a library of level maneuvers (nx = 0, ny·cos γ = 1): the zone test follows level arcs",
                ));
            }
        }
        Ok(())
    }
}
