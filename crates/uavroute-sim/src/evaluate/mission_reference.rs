//! References of the mission scenarios (SPEC §13).
//!
//! - **Routes**: the disk planner's path in continuous time on a fine grid — the
//!   crossing of each waypoint chosen as `dubins_route_disk` chooses it (the current
//!   and the next waypoint), the Dubins path to it flown exactly until the UAV enters
//!   the capture disk, then the next choice from there; the last waypoint by the
//!   shortest turn-then-straight path into its disk. A feasible path, not a bound: a
//!   policy may beat it, and the report counts how often.
//! - **Zones** (single target): the shortest path around the zones into the target's
//!   disk over v0, a lower bound on the time of any aircraft; an episode is winnable
//!   when some baseline wins it (pursuit, `zone_pursuit`, `tangent_graph`).
//!
//! Routes with zones, and routes with an approach heading, have no reference.

use crate::evaluate::rollout;
use crate::policy::{baseline, CrossingGrid};
use crate::sim::dubins::{reach_disk, shortest, Pose};
use crate::sim::mission::Zone;
use crate::sim::task::{Outcome, Start, Task};
use crate::sim::zone_paths::{shortest_path, Circle};

/// Version of these algorithms, part of the reference cache key.
pub const ALGORITHM: &str = "mission-v1";

/// The reference's grid: 5° headings, 32 ring points just inside the capture radius.
fn fine_grid(capture: f64) -> CrossingGrid {
    CrossingGrid::new(72, 32, 0.98 * capture)
}

/// Reference time of one route, s (see the module's doc).
pub fn route_time(task: &Task, start: &Start) -> Option<f64> {
    let route = task.scenario.route?;
    if task.scenario.approach.is_some() || task.scenario.zones.is_some() {
        return None;
    }
    let grid = fine_grid(route.capture);
    let (r, cap) = (task.turn_radius, route.capture);
    let m = &start.cond.mission;
    let mut pose = Pose {
        x: start.x,
        z: start.z,
        psi: start.psi,
    };
    let mut length = 0.0;
    for leg in 0..route.waypoints - 1 {
        let w = m.waypoint(leg);
        let (c, _) = grid.best(pose, w, m.waypoint(leg + 1), cap, r);
        let path = shortest(pose, c, r);
        let s = first_entry(|s| path.pose_at(s), path.length(), w, cap);
        length += s;
        pose = path.pose_at(s);
    }
    length += reach_disk(pose, m.waypoint(route.waypoints - 1), cap, r);
    Some(length / task.v0)
}

/// The first arc length in [0, len] where `at(s)` is within `rho` of `w`: scanned
/// every 10 m, then bisected to a millimetre (`len` when it never is, which the grid's
/// crossing inside the disk rules out).
fn first_entry(at: impl Fn(f64) -> Pose, len: f64, w: (f64, f64), rho: f64) -> f64 {
    let inside = |s: f64| {
        let p = at(s);
        (p.x - w.0).hypot(p.z - w.1) <= rho
    };
    let n = ((len / 10.0).ceil() as usize).max(1);
    let mut lo = 0.0;
    for k in 1..=n {
        let hi = len * k as f64 / n as f64;
        if inside(hi) {
            let (mut a, mut b) = (lo, hi);
            while b - a > 1e-3 {
                let mid = 0.5 * (a + b);
                if inside(mid) {
                    b = mid;
                } else {
                    a = mid;
                }
            }
            return b;
        }
        lo = hi;
    }
    len
}

/// Lower bound on the time of one zones episode, s: the shortest path around the
/// zones to the target's centre less D_min, over v0.
pub fn zone_bound(task: &Task, start: &Start) -> Option<f64> {
    let circles: Vec<Circle> = start
        .cond
        .mission
        .zones()
        .iter()
        .map(Zone::circle)
        .collect();
    let p = shortest_path((start.x, start.z), (0.0, 0.0), &circles)?;
    Some((p.length() - task.goal_radius).max(0.0) / task.v0)
}

/// Zone references of every start: the lower bound where some baseline wins the
/// episode, else `None` (unwinnable as far as anyone knows).
pub fn zone_times(task: &Task, starts: &[Start]) -> Vec<Option<f64>> {
    let mut won = vec![false; starts.len()];
    for name in ["pursuit", "zone_pursuit", "tangent_graph"] {
        let mut p = baseline(name, task, 0)
            .expect("zone baselines apply with zones")
            .expect("a baseline name");
        let r = rollout::run(task, p.as_mut(), starts.to_vec(), 64, &[])
            .expect("a baseline never fails to act");
        for e in &r.ends {
            won[e.episode] |= e.outcome == Outcome::Success;
        }
    }
    starts
        .iter()
        .zip(won)
        .map(|(s, w)| if w { zone_bound(task, s) } else { None })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::policy::DubinsRoutePolicy;
    use crate::seeding::Domain;
    use crate::sim::task::episode_starts;

    fn task(f: impl Fn(&mut Config)) -> Task {
        let mut c = Config::default();
        f(&mut c);
        c.validate().unwrap();
        Task::from_config(&c)
    }

    /// On a straight route the reference is the straight line: start to the first
    /// disk, then on to the last one's edge.
    #[test]
    fn a_straight_route_takes_the_straight_line() {
        let t = task(|c| {
            c.scenario.route.enabled = true;
            c.scenario.route.waypoints = 2;
        });
        let mut s = Start::at(-10_000.0, 0.0, 0.0);
        s.cond.mission.n_waypoints = 2;
        s.cond.mission.waypoints[0] = [-5000.0, 0.0];
        let got = route_time(&t, &s).unwrap();
        assert!((got - 9000.0 / 200.0).abs() < 0.01, "{got}");
    }

    /// The reference is feasible: the disk planner's own tracked flight, whole
    /// decisions and all, is slower than it on most routes and never by far faster.
    #[test]
    fn the_route_reference_is_close_to_the_disk_planner_and_mostly_faster() {
        let t = task(|c| c.scenario.route.enabled = true);
        let starts = episode_starts(&t, 5, Domain::Eval, 200);
        let mut p = DubinsRoutePolicy::new(&t, true).unwrap();
        let r = rollout::run(&t, &mut p, starts.clone(), 32, &[]).unwrap();
        let (mut faster, mut ratios) = (0, vec![]);
        for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
            let reference = route_time(&t, &starts[e.episode]).unwrap();
            let q = f64::from(e.steps) * t.dt / reference;
            faster += usize::from(q < 1.0);
            ratios.push(q);
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        assert!(ratios.len() > 190, "the planner completes its routes");
        assert!((1.0..1.05).contains(&mean), "mean ratio {mean}");
        assert!(
            faster * 10 < ratios.len(),
            "{faster} of {} faster",
            ratios.len()
        );
    }

    /// The zone bound is never beaten by any baseline's win.
    #[test]
    fn no_baseline_beats_the_zone_bound() {
        let t = task(|c| c.scenario.zones.enabled = true);
        let starts = episode_starts(&t, 6, Domain::Eval, 200);
        let refs = zone_times(&t, &starts);
        let mut wins = 0;
        for name in ["pursuit", "zone_pursuit", "tangent_graph"] {
            let mut p = baseline(name, &t, 0).unwrap().unwrap();
            let r = rollout::run(&t, p.as_mut(), starts.clone(), 32, &[]).unwrap();
            for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
                let bound = refs[e.episode].expect("a won episode is winnable");
                assert!(
                    f64::from(e.steps) * t.dt >= bound - 1e-9,
                    "{name} ep {}",
                    e.episode
                );
                wins += 1;
            }
        }
        assert!(wins > 300, "{wins}");
    }
}
