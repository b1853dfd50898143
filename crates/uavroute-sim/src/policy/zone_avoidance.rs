//! The no-fly-zone baselines (SPEC §13.2): `zone_pursuit` and `tangent_graph`. Both
//! read the zones from the observation (the nearest `scenario.zones.observed`) and
//! fly to the current goal (the target, or the current waypoint of a route).
//!
//! Frames: everything is relative to the UAV at the origin, (North, East) m.

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::mission::segment_distance;
use crate::sim::observation::{bearing, Observations};
use crate::sim::task::Task;
use crate::sim::zone_paths::{shortest_path, Circle};
use std::f64::consts::FRAC_PI_2;

/// (North, East) of a point `d` away on azimuth ψ_T from the UAV.
fn ahead(d: f64, psi_t: f64) -> (f64, f64) {
    (d * psi_t.cos(), -d * psi_t.sin())
}

/// Azimuth (heading convention) of the point `p` seen from the UAV.
fn azimuth(p: (f64, f64)) -> f64 {
    (-p.1).atan2(p.0)
}

/// The zones in one raw row, relative to the UAV (zero-radius padding left out).
fn zones_in(o: &[f32], at: usize, n: usize) -> Vec<Circle> {
    (0..n)
        .map(|k| {
            let f = &o[at + 3 * k..at + 3 * k + 3];
            let (edge, psi_t, r) = (f[0] as f64, f[1] as f64, f[2] as f64);
            let (x, z) = ahead(edge + r, psi_t);
            Circle { x, z, r }
        })
        .filter(|c| c.r > 0.0)
        .collect()
}

/// What both baselines share: where the zones sit in the raw row.
struct ZoneView {
    pursuit: PursuitPolicy,
    at: usize,
    n: usize,
    /// One decision's flight, m.
    step_len: f64,
}

impl ZoneView {
    fn new(task: &Task, name: &str) -> Result<ZoneView, ConfigError> {
        let Some(z) = task.scenario.zones else {
            return Err(ConfigError(format!(
                "{name} needs no-fly zones: set scenario.zones.enabled=true (e.g. --config configs/zones.yaml)"
            )));
        };
        Ok(ZoneView {
            pursuit: PursuitPolicy::new(task),
            at: task.observer.zones_at(),
            n: z.observed,
            step_len: task.v0 * task.dt,
        })
    }

    fn turn_to(&self, azimuth: f64, psi: f64) -> usize {
        self.pursuit.action_for(bearing(azimuth, psi))
    }
}

/// `zone_pursuit`: pursuit of the goal, except while the line to it passes within a
/// margin (one decision's flight) of a zone: then it flies the tangent of the nearest
/// such zone on the side nearer the line of sight.
pub struct ZonePursuitPolicy {
    view: ZoneView,
}

impl ZonePursuitPolicy {
    pub fn new(task: &Task) -> Result<ZonePursuitPolicy, ConfigError> {
        Ok(ZonePursuitPolicy {
            view: ZoneView::new(task, "zone_pursuit")?,
        })
    }

    /// Azimuth to fly from raw row `o`.
    fn aim(&self, o: &[f32]) -> f64 {
        let (d, psi_t) = (o[0] as f64, o[1] as f64);
        let goal = ahead(d, psi_t);
        let margin = self.view.step_len;
        let blocking = zones_in(o, self.view.at, self.view.n)
            .into_iter()
            .map(|c| Circle {
                r: c.r + margin,
                ..c
            })
            .find(|c| segment_distance((c.x, c.z), (0.0, 0.0), goal) < c.r);
        let Some(c) = blocking else {
            return psi_t;
        };
        let dist = c.x.hypot(c.z);
        let half = if dist <= c.r {
            FRAC_PI_2
        } else {
            (c.r / dist).asin()
        };
        let centre = azimuth((c.x, c.z));
        let (a, b) = (centre + half, centre - half);
        if bearing(psi_t, a).abs() <= bearing(psi_t, b).abs() {
            a
        } else {
            b
        }
    }
}

impl Policy for ZonePursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = self.view.turn_to(self.aim(o), o[2] as f64);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "zone_pursuit".into()
    }
}

/// `tangent_graph`: each decision, the shortest path to the goal around the zones
/// inflated by the hard-turn radius ([`shortest_path`]; an inflation shrinks where
/// the UAV or the goal would be inside it), tracked by pursuit of the point one
/// decision's flight along it. Where no path exists it flies pursuit.
pub struct TangentGraphPolicy {
    view: ZoneView,
    inflation: f64,
}

impl TangentGraphPolicy {
    pub fn new(task: &Task) -> Result<TangentGraphPolicy, ConfigError> {
        Ok(TangentGraphPolicy {
            view: ZoneView::new(task, "tangent_graph")?,
            inflation: task.turn_radius,
        })
    }

    fn aim(&self, o: &[f32]) -> f64 {
        let (d, psi_t) = (o[0] as f64, o[1] as f64);
        let goal = ahead(d, psi_t);
        // 1 m of clearance keeps the UAV and the goal outside every inflated circle.
        let circles: Vec<Circle> = zones_in(o, self.view.at, self.view.n)
            .into_iter()
            .map(|c| {
                let room = c.x.hypot(c.z).min((c.x - goal.0).hypot(c.z - goal.1)) - 1.0;
                Circle {
                    r: (c.r + self.inflation).min(room).max(c.r.min(room)),
                    ..c
                }
            })
            .collect();
        match shortest_path((0.0, 0.0), goal, &circles) {
            Some(p) => azimuth(p.at(self.view.step_len)),
            None => psi_t,
        }
    }
}

impl Policy for TangentGraphPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = self.view.turn_to(self.aim(o), o[2] as f64);
        }
        Ok(())
    }

    fn name(&self) -> String {
        "tangent_graph".into()
    }
}
