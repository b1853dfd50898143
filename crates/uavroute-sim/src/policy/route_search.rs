//! `dubins_route_search`: the disk planner one decision deeper (SPEC §13.1).
//!
//! `dubins_route_disk` chooses a crossing and then tracks the Dubins path to it with
//! the discrete maneuvers, which costs it about 1.3 % over its own path flown exactly
//! (the route reference). This planner instead flies every maneuver one decision
//! ahead, exactly, and takes the one that leaves the shortest way to go: one decision
//! plus the disk planner's cost from the end pose (the Dubins path to the best
//! crossing of the current waypoint's disk, then the turn-then-straight path into the
//! next one; from inside the current disk, which captures it, the next leg alone).
//! That is one step of policy improvement on the planner's cost to go — a rollout
//! in Bertsekas' sense, with the cost to go in closed form. The crossings it weighs
//! are the [`RouteSearchPolicy::SHORTLIST`] best of the disk planner's grid from
//! where the UAV was in the last [`RouteSearchPolicy::REFRESH`] decisions, which keeps
//! a decision near 40 µs and loses nothing measurable (the same time to 0.01
//! decisions on 1000 routes as the whole grid at every decision).
//!
//! It also sees the walls, which every other route planner is blind to: a maneuver
//! counts only if from its end pose one of the two hard-turn circles lies inside the
//! area ([`WallLookahead::margin`] ≥ 0), where the UAV could circle for ever and
//! leave towards any waypoint on a straight line inside the (convex) area. In calm
//! air with an instant bank the circle it flies on stays such a circle, so once one
//! maneuver counts, one always will; when none does (a start heading at a wall) it
//! takes the maneuver with the largest margin. It sees what the observation holds (the current and the next
//! waypoint, and with the `area` encoding, which it needs, the UAV's position) and
//! plans in calm air with an instant bank, as the disk planner does.

use crate::config::ConfigError;
use crate::config::Encoding;
use crate::policy::dubins_route::{crossing_cost, next_waypoint, uav_pose};
use crate::policy::{CrossingGrid, Policy};
use crate::sim::dubins::{reach_disk, Pose};
use crate::sim::observation::Observations;
use crate::sim::task::Task;
use crate::sim::walls::{WallLookahead, MAX_MANEUVERS};

/// A raw row in the frame of the current waypoint: the UAV's pose, the next waypoint
/// (none on the last leg), where the current waypoint lies in the area (the `area`
/// encoding's position) and `waypoints_left`.
pub(super) struct RouteFrame {
    pub uav: Pose,
    pub next: Option<(f64, f64)>,
    pub offset: (f64, f64),
    pub left: f32,
}

/// Of `(margin, way to go)` per maneuver: the least way to go among those with a
/// margin ≥ 0, else the largest margin (the first of equals) — the search's choice,
/// and `zone_route_search`'s.
pub(super) fn least_safe(scored: &[(f64, f64)]) -> usize {
    let safe = scored.iter().any(|s| s.0 >= 0.0);
    let key = |s: &(f64, f64)| if safe { s.1 } else { -s.0 };
    (0..scored.len())
        .filter(|&a| !safe || scored[a].0 >= 0.0)
        .min_by(|&a, &b| key(&scored[a]).total_cmp(&key(&scored[b])))
        .expect("a library has a maneuver")
}

/// `dubins_route_search` (see the module's doc).
pub struct RouteSearchPolicy {
    pub(super) grid: CrossingGrid,
    pub(super) capture: f64,
    pub(super) radius: f64,
    /// One decision of each maneuver (the library is level: exact arcs) and the walls.
    pub(super) walls: WallLookahead,
    lookahead_at: Option<usize>,
    left_at: usize,
    /// Per env: the shortlist, the decision it was made at, and `waypoints_left` then.
    shortlists: Vec<Option<(Vec<Pose>, u32, f32)>>,
}

impl RouteSearchPolicy {
    /// Heading grid of the crossings (the disk planner's 10°).
    pub const HEADINGS: usize = 36;
    /// Ring points, and their distance from the centre in capture radii.
    pub const RING: usize = 16;
    pub const INSET: f64 = 0.9;
    /// Crossings weighed per decision: the best of the grid from the UAV's pose.
    pub const SHORTLIST: usize = 24;
    /// Decisions a shortlist is kept, unless a capture changes the waypoint first.
    pub const REFRESH: u32 = 5;

    /// Fails for a task without a route, without the `area` encoding, or with a
    /// maneuver that is not level (or more than [`MAX_MANEUVERS`]).
    pub fn new(task: &Task) -> Result<RouteSearchPolicy, ConfigError> {
        let Some(route) = task.scenario.route else {
            return Err(ConfigError(
                "dubins_route_search needs a route: set scenario.route.enabled=true (e.g. --config configs/route.yaml)".into(),
            ));
        };
        if task.observer.encoding != Encoding::Area {
            return Err(ConfigError(
                "dubins_route_search needs the UAV's position to see the walls: set observation.encoding=area".into(),
            ));
        }
        let lib = &task.maneuvers.maneuvers;
        if let Some(m) = lib.iter().find(|m| !m.level) {
            return Err(ConfigError(format!(
                "dubins_route_search flies level maneuvers only, and maneuvers.list has `{}`: use the default library",
                m.name
            )));
        }
        let Some(walls) = task.wall_lookahead() else {
            return Err(ConfigError(format!(
                "dubins_route_search weighs at most {MAX_MANEUVERS} maneuvers, and maneuvers.list has {}: use the default library",
                lib.len()
            )));
        };
        let o = &task.observer;
        Ok(RouteSearchPolicy {
            grid: CrossingGrid::new(Self::HEADINGS, Self::RING, Self::INSET * route.capture),
            capture: route.capture,
            radius: task.turn_radius,
            walls,
            lookahead_at: (route.lookahead > 0).then(|| o.lookahead_at()),
            left_at: o.waypoints_left_at(),
            shortlists: vec![],
        })
    }

    /// The disk planner's way to go from `p`, m, through one of `crossings` of the
    /// current waypoint (at the origin) into the disk of the next (none on the last
    /// leg); from inside the current disk, which captures it, the next leg alone.
    pub fn to_go(&self, p: Pose, next: Option<(f64, f64)>, crossings: &[Pose]) -> f64 {
        let (cap, r) = (self.capture, self.radius);
        match next {
            None => reach_disk(p, (0.0, 0.0), cap, r),
            Some(n) if p.x.hypot(p.z) <= cap => reach_disk(p, n, cap, r),
            Some(n) => crossings
                .iter()
                .map(|&c| crossing_cost(p, c, n, cap, r))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// The maneuver for a UAV at `uav` (the current waypoint at the origin), the next
    /// waypoint `next`, and the current waypoint at `offset` in the area's frame: the
    /// least way to go among the maneuvers that keep a circle inside the walls, else
    /// the largest wall margin (the first of equals).
    pub fn choose(
        &self,
        uav: Pose,
        next: Option<(f64, f64)>,
        offset: (f64, f64),
        crossings: &[Pose],
    ) -> usize {
        let scored: Vec<(f64, f64)> = self
            .walls
            .omegas()
            .iter()
            .map(|&w| {
                let p = self.walls.fly(uav, w);
                let margin = self.walls.margin(Pose {
                    x: p.x + offset.0,
                    z: p.z + offset.1,
                    psi: p.psi,
                });
                (margin, self.to_go(p, next, crossings))
            })
            .collect();
        least_safe(&scored)
    }

    /// The [`Self::SHORTLIST`] crossings of the grid with the least way to go from `uav`.
    pub fn shortlist(&self, uav: Pose, next: Option<(f64, f64)>) -> Vec<Pose> {
        let Some(n) = next else { return vec![] };
        let (cap, r) = (self.capture, self.radius);
        let mut keyed: Vec<(f64, Pose)> = self
            .grid
            .crossings((0.0, 0.0))
            .into_iter()
            .map(|c| (crossing_cost(uav, c, n, cap, r), c))
            .collect();
        let k = Self::SHORTLIST.min(keyed.len());
        keyed.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        keyed.truncate(k);
        keyed.into_iter().map(|(_, c)| c).collect()
    }

    /// What a raw row says in the frame of the current waypoint (the disk planner's).
    pub(super) fn frame(&self, o: &[f32]) -> RouteFrame {
        let uav = uav_pose(o);
        let left = o[self.left_at];
        let next = self
            .lookahead_at
            .filter(|_| left > 1.0)
            .map(|at| next_waypoint(uav, o, at));
        RouteFrame {
            uav,
            next,
            offset: (o[3] as f64 - uav.x, o[4] as f64 - uav.z),
            left,
        }
    }

    fn act_one(&mut self, i: usize, k: u32, o: &[f32]) -> usize {
        let RouteFrame {
            uav,
            next,
            offset,
            left,
        } = self.frame(o);
        let stale = self.shortlists[i]
            .as_ref()
            .is_none_or(|s| s.2 != left || k.saturating_sub(s.1) >= Self::REFRESH);
        if stale {
            self.shortlists[i] = Some((self.shortlist(uav, next), k, left));
        }
        let crossings = &self.shortlists[i].as_ref().expect("made above").0;
        self.choose(uav, next, offset, crossings)
    }
}

impl Policy for RouteSearchPolicy {
    fn begin_episode(&mut self, env: usize) {
        if let Some(s) = self.shortlists.get_mut(env) {
            *s = None;
        }
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.shortlists.resize(obs.n, None);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.act_one(i, obs.steps[i], obs.raw_row(i));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "dubins_route_search".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::evaluate::mission_reference::lost_to_a_wall;
    use crate::evaluate::rollout;
    use crate::policy::DubinsRoutePolicy;
    use crate::seeding::Domain;
    use crate::sim::task::{episode_starts, Outcome};
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    fn route_task() -> Task {
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.observation.encoding = Encoding::Area;
        c.validate().unwrap();
        Task::from_config(&c)
    }

    /// From any pose whose circle fits inside the walls, the chosen maneuver ends where
    /// a circle still fits: the search never flies into a wall it could have avoided.
    #[test]
    fn a_pose_with_a_circle_inside_the_walls_keeps_one() {
        let t = route_task();
        let p = RouteSearchPolicy::new(&t).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut checked = 0;
        while checked < 2000 {
            let at = |rng: &mut rand_chacha::ChaCha8Rng| rng.gen_range(-t.half..t.half);
            let abs = Pose {
                x: at(&mut rng),
                z: at(&mut rng),
                psi: rng.gen_range(0.0..TAU),
            };
            if p.walls.margin(abs) < 0.0 {
                continue;
            }
            // The current waypoint anywhere, the next one anywhere or none.
            let w = (at(&mut rng), at(&mut rng));
            let uav = Pose {
                x: abs.x - w.0,
                z: abs.z - w.1,
                psi: abs.psi,
            };
            let next = rng
                .gen_bool(0.7)
                .then(|| (at(&mut rng) - w.0, at(&mut rng) - w.1));
            let a = p.choose(uav, next, w, &p.shortlist(uav, next));
            let end = p.walls.fly(abs, p.walls.omegas()[a]);
            assert!(p.walls.margin(end) >= 0.0, "{abs:?} -> {a}");
            checked += 1;
        }
    }

    /// On 300 routes the search completes every route not lost to a wall, which is at
    /// least what the disk planner completes, and is no slower than it on the routes
    /// both complete.
    #[test]
    fn the_search_completes_every_route_not_lost_and_is_no_slower_than_the_disk_planner() {
        let t = route_task();
        let starts = episode_starts(&t, 11, Domain::Eval, 300);
        let fly = |p: &mut dyn Policy| {
            let r = rollout::run(&t, p, starts.clone(), 32, &[]).unwrap();
            let mut won = vec![None; starts.len()];
            for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
                won[e.episode] = Some(f64::from(e.steps));
            }
            won
        };
        let search = fly(&mut RouteSearchPolicy::new(&t).unwrap());
        let disk = fly(&mut DubinsRoutePolicy::new(&t, true).unwrap());
        for (i, s) in starts.iter().enumerate() {
            assert_eq!(search[i].is_some(), !lost_to_a_wall(&t, s), "route {i}");
            assert!(search[i].is_some() || disk[i].is_none(), "route {i}");
        }
        let both: Vec<(f64, f64)> = search
            .iter()
            .zip(&disk)
            .filter_map(|(a, b)| Some(((*a)?, (*b)?)))
            .collect();
        let mean = |f: fn(&(f64, f64)) -> f64| both.iter().map(f).sum::<f64>() / both.len() as f64;
        let (a, b) = (mean(|p| p.0), mean(|p| p.1));
        assert!(both.len() > 290 && a <= b, "{a} vs {b} on {}", both.len());
    }

    /// It needs a route and the `area` encoding, and says which key to set.
    #[test]
    fn it_refuses_a_task_it_cannot_plan() {
        let mut c = Config::default();
        let e = RouteSearchPolicy::new(&Task::from_config(&c))
            .err()
            .unwrap();
        assert!(e.0.contains("scenario.route.enabled"), "{}", e.0);
        c.scenario.route.enabled = true;
        c.observation.encoding = Encoding::Relative;
        let e = RouteSearchPolicy::new(&Task::from_config(&c))
            .err()
            .unwrap();
        assert!(e.0.contains("observation.encoding=area"), "{}", e.0);
    }
}
