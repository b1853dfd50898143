//! The route planners (SPEC §13.1): `dubins_route` (the classical planner, through
//! the waypoint centres) and `dubins_route_disk` (anywhere in each capture disk, the
//! strongest planner).
//!
//! When a waypoint becomes current, the planner chooses where and on which heading
//! to cross it by dynamic programming over the waypoints it sees — the current one
//! and the next (`lookahead ≥ 1`; SPEC §13.1 measured that a longer horizon gains
//! nothing): the crossing pose `c` minimising `Dubins(UAV → c) + reach(c → next)`,
//! with the next waypoint's cost the shortest turn-then-straight path into its disk
//! ([`reach_disk`]; its centre for the centre planner). It then tracks the Dubins
//! path to `c` with the discrete maneuvers as the approach follower does
//! ([`crate::policy::DubinsPolicy`]): each decision turns towards the plan's heading
//! one decision ahead, choosing again when more than [`DubinsRoutePolicy::REPLAN_M`]
//! off it. On the last waypoint (or without a
//! lookahead) it flies pursuit, which is the shortest path into a disk once the turn
//! is done. Plans are made in calm air: in wind the tracking corrects the drift.

use crate::config::ConfigError;
use crate::policy::{Policy, PursuitPolicy};
use crate::sim::dubins::{reach_disk, shortest, shortest_length, Path, Pose};
use crate::sim::observation::{bearing, Observations};
use crate::sim::task::Task;
use std::f64::consts::TAU;

/// Crossing poses a planner considers at a waypoint, as offsets from its centre:
/// the centre and `ring` points at `inset`·capture on a circle, each with `headings`
/// headings.
#[derive(Debug, Clone)]
pub struct CrossingGrid {
    offsets: Vec<Pose>,
}

impl CrossingGrid {
    /// The centre only (`dubins_route`).
    pub fn centre(headings: usize) -> CrossingGrid {
        Self::new(headings, 0, 0.0)
    }

    /// The centre and a ring of `ring` points at `radius` from it.
    pub fn new(headings: usize, ring: usize, radius: f64) -> CrossingGrid {
        let mut points = vec![(0.0, 0.0)];
        points.extend((0..ring).map(|j| {
            let a = TAU * j as f64 / ring as f64;
            (radius * a.cos(), radius * a.sin())
        }));
        let offsets = points
            .iter()
            .flat_map(|&(x, z)| {
                (0..headings).map(move |h| Pose {
                    x,
                    z,
                    psi: TAU * h as f64 / headings as f64,
                })
            })
            .collect();
        CrossingGrid { offsets }
    }

    /// The grid's crossing poses at waypoint `w`.
    pub fn crossings(&self, w: (f64, f64)) -> Vec<Pose> {
        self.offsets
            .iter()
            .map(|o| Pose {
                x: w.0 + o.x,
                z: w.1 + o.z,
                psi: o.psi,
            })
            .collect()
    }

    /// The crossing pose at waypoint `w` minimising the path from `from` through it
    /// into the disk of radius `rho` around `next`, and that cost, m.
    pub fn best(
        &self,
        from: Pose,
        w: (f64, f64),
        next: (f64, f64),
        rho: f64,
        r: f64,
    ) -> (Pose, f64) {
        self.crossings(w)
            .into_iter()
            .map(|c| (c, crossing_cost(from, c, next, rho, r)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("a grid has the centre")
    }
}

/// The route planners' cost of crossing at `c`, m: the Dubins path from `from` to it,
/// then the turn-then-straight path into the disk of radius `rho` around `next`.
pub fn crossing_cost(from: Pose, c: Pose, next: (f64, f64), rho: f64, r: f64) -> f64 {
    shortest_length(from, c, r) + reach_disk(c, next, rho, r)
}

/// The UAV's pose in the frame centred on the current waypoint, from a raw row.
pub fn uav_pose(o: &[f32]) -> Pose {
    let (d, psi_t) = (o[0] as f64, o[1] as f64);
    Pose {
        x: -d * psi_t.cos(),
        z: d * psi_t.sin(),
        psi: o[2] as f64,
    }
}

/// The next waypoint in that frame, from the lookahead fields at `at` of a raw row.
pub fn next_waypoint(uav: Pose, o: &[f32], at: usize) -> (f64, f64) {
    let (d1, psi_t1) = (o[at] as f64, o[at + 1] as f64);
    (uav.x + d1 * psi_t1.cos(), uav.z - d1 * psi_t1.sin())
}

/// A route planner's current plan, in the frame centred on the current waypoint.
#[derive(Debug, Clone)]
struct Plan {
    path: Path,
    /// Decision the path starts at.
    k0: u32,
    /// `waypoints_left` when the crossing was chosen: a capture changes it.
    left: f32,
}

/// `dubins_route` and `dubins_route_disk` (see the module's doc).
pub struct DubinsRoutePolicy {
    name: &'static str,
    pursuit: PursuitPolicy,
    grid: CrossingGrid,
    /// Radius of the next waypoint's disk in the cost: capture (disk) or 0 (centres).
    rho_next: f64,
    radius: f64,
    step_len: f64,
    lookahead_at: Option<usize>,
    left_at: usize,
    plans: Vec<Option<Plan>>,
}

impl DubinsRoutePolicy {
    /// Drift from the path that triggers a new path to the same crossing, m.
    pub const REPLAN_M: f64 = 100.0;
    /// Heading grid of both planners (10°).
    pub const HEADINGS: usize = 36;
    /// Ring points of the disk planner, and their distance from the centre in capture
    /// radii: inside by a margin for the tracking error of whole decisions (at 0.95
    /// the tracked path misses the disk by tens of metres on some routes and loops
    /// back: 1.061× the reference on 1000 routes of seed 777, against 1.0135× at 0.9
    /// and 1.016× at 0.85).
    pub const RING: usize = 16;
    pub const INSET: f64 = 0.9;

    /// `disk`: the disk planner; fails for a task without a route.
    pub fn new(task: &Task, disk: bool) -> Result<DubinsRoutePolicy, ConfigError> {
        let Some(route) = task.scenario.route else {
            return Err(ConfigError(
                "dubins_route and dubins_route_disk need a route: set scenario.route.enabled=true (e.g. --config configs/route.yaml)".into(),
            ));
        };
        let o = &task.observer;
        Ok(DubinsRoutePolicy {
            name: if disk {
                "dubins_route_disk"
            } else {
                "dubins_route"
            },
            pursuit: PursuitPolicy::new(task),
            grid: if disk {
                CrossingGrid::new(Self::HEADINGS, Self::RING, Self::INSET * route.capture)
            } else {
                CrossingGrid::centre(Self::HEADINGS)
            },
            rho_next: if disk { route.capture } else { 0.0 },
            radius: task.turn_radius,
            step_len: task.v0 * task.dt,
            lookahead_at: (route.lookahead > 0).then(|| o.lookahead_at()),
            left_at: o.waypoints_left_at(),
            plans: vec![],
        })
    }

    fn act_one(&mut self, i: usize, k: u32, o: &[f32]) -> usize {
        let (psi_t, psi) = (o[1] as f64, o[2] as f64);
        let left = o[self.left_at];
        let Some(at) = self.lookahead_at.filter(|_| left > 1.0) else {
            return self.pursuit.action_for(bearing(psi_t, psi));
        };
        let uav = uav_pose(o);
        let next = next_waypoint(uav, o, at);
        let flown = |p: &Plan| self.step_len * f64::from(k.saturating_sub(p.k0));
        let stale = self.plans[i].as_ref().is_none_or(|p| {
            let q = p.path.pose_at(flown(p));
            p.left != left
                || flown(p) > p.path.length() + self.step_len
                || (q.x - uav.x).hypot(q.z - uav.z) > Self::REPLAN_M
        });
        if stale {
            // A new choice, not a new path to the old crossing: near its end, a path
            // to a pose a little off needs a whole loop.
            let (crossing, _) = self
                .grid
                .best(uav, (0.0, 0.0), next, self.rho_next, self.radius);
            self.plans[i] = Some(Plan {
                path: shortest(uav, crossing, self.radius),
                k0: k,
                left,
            });
        }
        let p = self.plans[i].as_ref().expect("planned above");
        let want = p.path.pose_at(flown(p) + self.step_len).psi;
        self.pursuit.action_for(bearing(want, psi))
    }
}

impl Policy for DubinsRoutePolicy {
    fn begin_episode(&mut self, env: usize) {
        if let Some(p) = self.plans.get_mut(env) {
            *p = None;
        }
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.plans.resize(obs.n, None);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.act_one(i, obs.steps[i], obs.raw_row(i));
        }
        Ok(())
    }

    fn name(&self) -> String {
        self.name.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::dubins::shortest_length;

    /// The DP's choice is the brute-force minimum over its own candidates, and the
    /// disk grid (which holds the centre grid) is never worse.
    #[test]
    fn the_disk_grid_contains_the_centre_grid_and_is_never_worse() {
        let r = 1441.0;
        let centre = CrossingGrid::centre(36);
        let disk = CrossingGrid::new(36, 16, 950.0);
        for (k, (x, z, psi, nx, nz)) in [
            (-8000.0, 2000.0, 0.5, 6000.0, 5000.0),
            (-3000.0, -7000.0, 2.0, -9000.0, 1000.0),
            (9000.0, 9000.0, 4.0, 0.0, 12000.0),
        ]
        .into_iter()
        .enumerate()
        {
            let from = Pose { x, z, psi };
            let (c0, l0) = centre.best(from, (0.0, 0.0), (nx, nz), 1000.0, r);
            let (c1, l1) = disk.best(from, (0.0, 0.0), (nx, nz), 1000.0, r);
            assert!(l1 <= l0 + 1e-9, "case {k}");
            let direct = shortest_length(from, c1, r) + reach_disk(c1, (nx, nz), 1000.0, r);
            assert!((direct - l1).abs() < 1e-9);
            let brute = (0..36)
                .map(|h| {
                    let c = Pose {
                        x: 0.0,
                        z: 0.0,
                        psi: TAU * h as f64 / 36.0,
                    };
                    shortest_length(from, c, r) + reach_disk(c, (nx, nz), 1000.0, r)
                })
                .fold(f64::INFINITY, f64::min);
            assert!((brute - l0).abs() < 1e-9 && c0.x == 0.0 && c0.z == 0.0);
        }
    }
}
