//! References of the mission scenarios (SPEC §13).
//!
//! - **Routes**: the disk planner's path in continuous time on a fine grid — the
//!   crossing of each waypoint chosen as `dubins_route_disk` chooses it (the current
//!   and the next waypoint), the Dubins path to it flown exactly until the UAV enters
//!   the capture disk, then the next choice from there; the last waypoint by the
//!   shortest turn-then-straight path into its disk. A feasible path, not a bound: a
//!   policy may beat it, and the report counts how often. A route whose start is
//!   [`lost_to_a_wall`] has none: no aircraft can complete it.
//! - **Zones** (single target): the shortest path around the zones into the target's
//!   disk over v0, a lower bound on the time of any aircraft; an episode is winnable
//!   when some baseline wins it (pursuit, `zone_pursuit`, `tangent_graph`).
//!
//! - **Routes with zones**: the fastest of three feasible paths — `zone_route_search`
//!   deciding every [`FINE_DT_S`] s and every decision period, both flown in the
//!   simulation itself (so they enter no zone and leave no wall), and the route
//!   reference's path where it passes clear of the zones and walls. All three, because
//!   none is always the fastest: around a zone the planner's cost to go is a
//!   heuristic, not a value function, and a greedy step on it depends on the step
//!   (300 routes of seed 11: the 1 s flight ahead of the 0.1 s one by 1.2 s or more on
//!   a quarter of them, behind on another quarter), and far from the zones both fly
//!   the coarser crossing grid of the search (0.8 % over the route reference's path,
//!   median of 100 routes). A feasible path, not a bound; an episode is winnable when
//!   one of them completes it. Only where `zone_route_search` applies (the `area`
//!   encoding, a level library) with an instant bank.
//!
//! Routes with an approach heading have no reference; on any mission in calm air
//! [`lost_on_the_way`] proves a start lost to the zones and walls (the headroom of
//! `scripts/headroom.py`).

use crate::config::Integrator;
use crate::evaluate::rollout;
use crate::policy::{baseline, CrossingGrid, ZoneRouteSearchPolicy};
use crate::sim::angles::wrap_2pi;
use crate::sim::dubins::{fly_segment, reach_disk_path, shortest, Pose, Seg};
use crate::sim::flight::arc_displacement;
use crate::sim::mission::Zone;
use crate::sim::task::{Outcome, Start, Task};
use crate::sim::zone_paths::{shortest_path, Circle};
use std::f64::consts::FRAC_PI_2;

/// Version of these algorithms, part of the reference cache key.
pub const ALGORITHM: &str = "mission-v3";

/// The reference's grid: 5° headings, 32 ring points just inside the capture radius.
fn fine_grid(capture: f64) -> CrossingGrid {
    CrossingGrid::new(72, 32, 0.98 * capture)
}

/// Reference time of one route, s (see the module's doc); `None` when the start is
/// lost to a wall.
pub fn route_time(task: &Task, start: &Start) -> Option<f64> {
    task.scenario.route?;
    if task.scenario.approach.is_some() || task.scenario.zones.is_some() {
        return None;
    }
    if lost_to_a_wall(task, start) {
        return None;
    }
    Some(disk_path(task, start, None)? / task.v0)
}

/// The disk planner's path of a route in continuous time (the route reference's):
/// its length, m, with its points every `visit.0` metres handed to `visit.1`.
fn disk_path(
    task: &Task,
    start: &Start,
    mut visit: Option<(f64, &mut dyn FnMut(Pose))>,
) -> Option<f64> {
    let route = task.scenario.route?;
    let grid = fine_grid(route.capture);
    let (r, cap) = (task.turn_radius, route.capture);
    let m = &start.cond.mission;
    let mut pose = Pose {
        x: start.x,
        z: start.z,
        psi: start.psi,
    };
    let mut length = 0.0;
    let mut trace = |len: f64, at: &dyn Fn(f64) -> Pose| {
        if let Some((step, f)) = visit.as_mut() {
            let n = (len / *step).ceil() as usize;
            (0..=n).for_each(|k| f(at(len * k as f64 / n.max(1) as f64)));
        }
    };
    for leg in 0..route.waypoints - 1 {
        let w = m.waypoint(leg);
        let (c, _) = grid.best(pose, w, m.waypoint(leg + 1), cap, r);
        let path = shortest(pose, c, r);
        let s = path.first_entry(w, cap);
        trace(s, &|q| path.pose_at(q));
        length += s;
        pose = path.pose_at(s);
    }
    if let Some((turn, arc, straight)) =
        reach_disk_path(pose, m.waypoint(route.waypoints - 1), cap, r)
    {
        let bend = fly_segment(pose, turn, arc, r);
        trace(arc + straight, &|q| {
            if q <= arc {
                fly_segment(pose, turn, q, r)
            } else {
                fly_segment(bend, Seg::S, q - arc, r)
            }
        });
        length += arc + straight;
    }
    Some(length)
}

/// The route reference's path on a route with zones, s, where it is feasible there:
/// every point of it, every [`TRACE_STEP_M`], at least 1 m outside every zone and
/// inside the walls (between two points 10 m apart a path bows less than 0.01 m
/// towards a zone of 2 km or more).
fn disk_path_time_clear_of_zones(task: &Task, start: &Start) -> Option<f64> {
    let zones = start.cond.mission.zones();
    let mut clear = true;
    let mut check = |p: Pose| {
        clear &= p.x.abs().max(p.z.abs()) <= task.half - 1.0
            && zones.iter().all(|z| z.edge_distance(p.x, p.z) >= 1.0);
    };
    let length = disk_path(task, start, Some((TRACE_STEP_M, &mut check)))?;
    clear.then_some(length / task.v0)
}

/// Spacing of the points at which [`disk_path_time_clear_of_zones`] checks, m.
const TRACE_STEP_M: f64 = 10.0;

/// Decision period of the routes-with-zones reference, s.
pub const FINE_DT_S: f64 = 0.1;

/// Whether routes with zones have a reference on `task`: where `zone_route_search`
/// can plan it, with an instant bank (a 0.1 s decision would cut the roll model's
/// command delay to 0.1 s: another aircraft, so no feasible path for this one).
pub fn route_zones_reference_exists(task: &Task) -> bool {
    task.scenario.roll.is_none() && ZoneRouteSearchPolicy::new(task).is_ok()
}

/// Reference times of routes with zones, s (see the module's doc): the fastest of the
/// planner's flights deciding every [`FINE_DT_S`] s and every decision period and the
/// route reference's path where it is clear of the zones; `None` where none completes
/// the route. The starts are split over the cores (each route is independent).
pub fn route_zones_times(task: &Task, starts: &[Start]) -> Vec<Option<f64>> {
    if !route_zones_reference_exists(task) {
        return vec![None; starts.len()];
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let part = starts.len().div_ceil(cores).max(1);
    std::thread::scope(|sc| {
        let handles: Vec<_> = starts
            .chunks(part)
            .map(|c| sc.spawn(move || route_zones_part(task, c)))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a reference thread panicked"))
            .collect()
    })
}

/// [`route_zones_times`] on one part of the starts.
fn route_zones_part(task: &Task, starts: &[Start]) -> Vec<Option<f64>> {
    let fine = task.with_decision_period(FINE_DT_S.min(task.dt));
    let mut times = vec![None; starts.len()];
    for t in [&fine, task] {
        let Ok(mut planner) = ZoneRouteSearchPolicy::new(t) else {
            return vec![None; starts.len()];
        };
        let r = rollout::run(t, &mut planner, starts.to_vec(), 64, &[])
            .expect("the planner never fails to act");
        for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
            let time = f64::from(e.steps) * t.dt;
            let best: &mut Option<f64> = &mut times[e.episode];
            *best = Some(best.map_or(time, |b| b.min(time)));
        }
    }
    for (t, s) in times.iter_mut().zip(starts) {
        if let Some(d) = disk_path_time_clear_of_zones(task, s) {
            *t = Some(t.map_or(d, |b| b.min(d)));
        }
    }
    times
}

/// True when no aircraft of the task's turn rate can keep its decisions inside the
/// area from `start` (calm air): the hard turn away from some wall is outside it at a
/// decision before that turn has swung the heading straight away from the wall.
///
/// Why that is a proof. Let θ be the heading's angle towards the wall from the
/// along-wall direction nearer to it (θ₀ ∈ (0, π/2] at the start), ω the fastest turn
/// rate. Any path has θ(t) ≥ θ₀ − ωt, and while θ₀ − ωt ≥ −π/2 every reachable θ in
/// [θ₀ − ωt, θ₀ + ωt] has sin θ ≥ sin(θ₀ − ωt) (sin θ below it would need
/// θ > π − θ₀ + ωt). The speed towards the wall, v·sin θ, is therefore least on the
/// hard turn at every instant, so every path is at least as close to the wall as the
/// hard turn at every decision of that window; if the hard turn is outside at one,
/// so is every path. The bank's roll-in only slows the turn, so this holds with roll
/// dynamics too. It needs a level library (constant speed) and a last waypoint
/// farther than the window's flight, so that no success comes first (false
/// otherwise: not proven). A test checks it against every maneuver sequence of short
/// cases.
pub fn lost_to_a_wall(task: &Task, start: &Start) -> bool {
    if task.maneuvers.maneuvers.iter().any(|m| !m.level) {
        return false;
    }
    let omega = task.v0 / task.turn_radius;
    let last = start.cond.mission.waypoint(task.last_leg());
    let to_last = (start.x - last.0).hypot(start.z - last.1) - task.goal_radius;
    let (sp, cp) = start.psi.sin_cos();
    // Unit velocity (North, East) = (cos ψ, −sin ψ); a left turn (ψ rising) turns it
    // towards (−sin ψ, −cos ψ).
    let walls = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)];
    walls.iter().any(|&(nx, nz)| {
        let towards = cp * nx - sp * nz;
        if towards <= 0.0 {
            return false;
        }
        let left_turns_away = -sp * nx - cp * nz < 0.0;
        let w = if left_turns_away { omega } else { -omega };
        let window = (towards.asin() + FRAC_PI_2) / omega;
        if task.v0 * window >= to_last {
            return false;
        }
        (1..)
            .map(|k| f64::from(k) * task.dt)
            .take_while(|&t| t <= window)
            .any(|t| {
                let psi = start.psi + w * t;
                let (dx, dz) = arc_displacement(task.v0, w, t, (sp, cp), psi.sin_cos());
                (start.x + dx) * nx + (start.z + dz) * nz > task.half
            })
    })
}

/// Whether a mission start is lost: every sequence of the task's maneuvers, flown at
/// its decision period from `start`, enters a no-fly zone or leaves the area within
/// `horizon` decisions without completing the route — so no policy of this task
/// completes it. `Some(false)` when some sequence survives the horizon (not proven lost;
/// it may still be lost later), `None` when the search needed more than `budget`
/// decisions flown. A depth-first search over the exact level arcs the simulation flies
/// (checked against the simulation itself on every sequence of short horizons); only
/// where [`searchable`] (`None` otherwise).
pub fn lost_on_the_way(task: &Task, start: &Start, horizon: u32, budget: usize) -> Option<bool> {
    if !searchable(task) {
        return None;
    }
    let mut left = budget;
    let pose = (start.x, start.z, wrap_2pi(start.psi));
    survives(task, start, pose, 0, horizon, &mut left).map(|s| !s)
}

/// Whether [`lost_on_the_way`] can search `task`: the simulation flies its maneuvers as
/// exact level arcs (a level library, `env.integrator: auto`, calm air, instant bank).
pub fn searchable(task: &Task) -> bool {
    task.maneuvers.maneuvers.iter().all(|m| m.level)
        && task.integrator == Integrator::Auto
        && task.scenario.wind.is_none()
        && task.scenario.roll.is_none()
}

/// True when some continuation of `pose` on waypoint `leg` lives `depth` more decisions
/// (or completes the route); `None` when the budget ran out.
fn survives(
    task: &Task,
    start: &Start,
    pose: (f64, f64, f64),
    leg: usize,
    depth: u32,
    left: &mut usize,
) -> Option<bool> {
    if depth == 0 {
        return Some(true);
    }
    for m in &task.maneuvers.maneuvers {
        if *left == 0 {
            return None;
        }
        *left -= 1;
        let omega = m.turn_accel / task.v0;
        let zones = start.cond.mission.zones();
        if zones
            .iter()
            .any(|z| z.arc_enters(pose, task.v0, omega, task.dt))
        {
            continue;
        }
        let psi1 = pose.2 + omega * task.dt;
        let (dx, dz) = arc_displacement(task.v0, omega, task.dt, pose.2.sin_cos(), psi1.sin_cos());
        let psi = wrap_2pi(psi1);
        let (x, z) = (pose.0 + dx, pose.1 + dz);
        let (gx, gz) = task.goal(&start.cond, leg);
        let dist = (x - gx).hypot(z - gz);
        if leg == task.last_leg() && task.succeeded(x.hypot(z), psi, &start.cond) {
            return Some(true);
        }
        if x.abs() > task.half || z.abs() > task.half {
            continue;
        }
        let next = if task.captures(leg, dist) {
            leg + 1
        } else {
            leg
        };
        if survives(task, start, (x, z, psi), next, depth - 1, left)? {
            return Some(true);
        }
    }
    Some(false)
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

    /// True when every sequence of the library's maneuvers leaves the area at one of
    /// the first `depth` decisions (depth-first, a branch ends where it leaves).
    fn every_sequence_leaves(t: &Task, x: f64, z: f64, psi: f64, depth: u32) -> bool {
        if x.abs() > t.half || z.abs() > t.half {
            return true;
        }
        depth > 0
            && t.maneuvers.maneuvers.iter().all(|m| {
                let w = m.turn_accel / t.v0;
                let psi1 = psi + w * t.dt;
                let (dx, dz) = arc_displacement(t.v0, w, t.dt, psi.sin_cos(), psi1.sin_cos());
                every_sequence_leaves(t, x + dx, z + dz, psi1, depth - 1)
            })
    }

    /// The wall proof against brute force: starts 200–1400 m from the North wall,
    /// heading 20–90° into it, lost exactly when every maneuver sequence of 11
    /// decisions leaves the area (all these hard turns are out, if at all, by then).
    #[test]
    fn a_start_is_lost_to_a_wall_exactly_when_every_maneuver_sequence_leaves() {
        let t = task(|c| c.scenario.route.enabled = true);
        let (mut lost, mut kept) = (0, 0);
        for d in [200.0, 500.0, 800.0, 1100.0, 1400.0] {
            for deg in [20.0f64, 50.0, 80.0, 90.0] {
                for side in [1.0, -1.0] {
                    // ψ from North, positive West: North is 0, East −90°.
                    let psi = side * (90.0 - deg).to_radians();
                    let s = Start::at(t.half - d, 3000.0, psi);
                    let brute = every_sequence_leaves(&t, s.x, s.z, s.psi, 11);
                    assert_eq!(lost_to_a_wall(&t, &s), brute, "{d} m, {deg}°, side {side}");
                    lost += usize::from(brute);
                    kept += usize::from(!brute);
                }
            }
        }
        assert!(lost >= 6 && kept >= 6, "{lost} lost, {kept} kept");
    }

    /// A route whose start is lost has no reference time; one heading away has.
    #[test]
    fn a_route_lost_to_a_wall_has_no_reference() {
        let t = task(|c| c.scenario.route.enabled = true);
        let mut s = Start::at(t.half - 300.0, 0.0, 0.0);
        s.cond.mission.n_waypoints = 3;
        s.cond.mission.waypoints[0] = [10_000.0, 0.0];
        s.cond.mission.waypoints[1] = [5000.0, 5000.0];
        assert!(lost_to_a_wall(&t, &s) && route_time(&t, &s).is_none());
        s.psi = std::f64::consts::PI;
        assert!(!lost_to_a_wall(&t, &s) && route_time(&t, &s).is_some());
    }

    /// Every maneuver sequence of a short horizon flown by the simulation itself (one
    /// env per sequence): a start is lost exactly when every sequence fails (a zone or
    /// the walls) within the horizon; on random route-with-zone starts, the search
    /// agrees, and both answers occur.
    #[test]
    fn a_start_is_lost_when_every_maneuver_sequence_fails() {
        use crate::sim::batch::{EnvBatch, StepOut};
        let t = task(|c| {
            c.scenario.route.enabled = true;
            c.scenario.zones.enabled = true;
            c.scenario.zones.count = 8;
        });
        let horizon = 4u32;
        let k = t.maneuvers.len();
        let n = k.pow(horizon);
        let starts = episode_starts(&t, 8, Domain::Eval, 4000);
        let (mut lost, mut kept) = (0, 0);
        for start in starts {
            // Near a zone, so that both answers occur: the others survive trivially.
            let near = start
                .cond
                .mission
                .zones()
                .iter()
                .any(|z| z.edge_distance(start.x, start.z) < 1500.0);
            if !near {
                continue;
            }
            let mut b = EnvBatch::with_starts(t.clone(), n, vec![start; n]);
            let mut out = StepOut::default();
            let mut failed = vec![false; n];
            for step in 0..horizon {
                let actions: Vec<usize> = (0..n).map(|i| i / k.pow(step) % k).collect();
                b.step(&actions, &mut out);
                for e in &out.finished {
                    failed[e.env] |= e.outcome != Outcome::Success && e.steps <= horizon;
                }
            }
            let every = failed.iter().all(|&f| f);
            assert_eq!(
                lost_on_the_way(&t, &start, horizon, usize::MAX),
                Some(every),
                "{start:?}"
            );
            if every {
                lost += 1;
            } else {
                kept += 1;
            }
        }
        assert!(lost >= 3 && kept >= 20, "{lost} lost, {kept} kept");
    }

    /// A budget too small for the search is no answer; the walls' proof implies this one.
    #[test]
    fn the_search_answers_only_within_its_budget_and_agrees_with_the_wall_proof() {
        let t = task(|c| {
            c.scenario.route.enabled = true;
            c.observation.encoding = crate::config::Encoding::Area;
        });
        let mut wall_lost = 0;
        for s in episode_starts(&t, 9, Domain::Eval, 3000) {
            if lost_to_a_wall(&t, &s) {
                wall_lost += 1;
                assert_eq!(lost_on_the_way(&t, &s, 40, usize::MAX), Some(true), "{s:?}");
            }
        }
        assert!(wall_lost > 0);
        let s = episode_starts(&t, 9, Domain::Eval, 1).remove(0);
        assert_eq!(lost_on_the_way(&t, &s, 40, 10), None);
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

    /// The route reference's path counts on a route with zones exactly where it passes
    /// 1 m clear of them: far from every zone it is the route reference, a zone whose
    /// edge comes 0.5 m from one of its points rules it out, one 3 m off does not (the
    /// path's points 1 m apart).
    #[test]
    fn the_route_path_counts_with_zones_only_where_it_is_clear_of_them() {
        let area = |c: &mut Config| {
            c.scenario.route.enabled = true;
            c.observation.encoding = crate::config::Encoding::Area;
        };
        let routes = task(area);
        let with_zones = task(|c| {
            area(c);
            c.scenario.zones.enabled = true;
        });
        let starts = episode_starts(&routes, 5, Domain::Eval, 40);
        let zoned = |s: &Start, z: Zone| {
            let mut s = *s;
            s.cond.mission.n_zones = 1;
            s.cond.mission.zones[0] = z;
            s
        };
        let far = Zone {
            north: 1e6,
            east: 1e6,
            radius: 2000.0,
        };
        let mut compared = 0;
        for (i, s) in starts.iter().enumerate() {
            let Some(want) = route_time(&routes, s) else {
                continue;
            };
            let got = disk_path_time_clear_of_zones(&with_zones, &zoned(s, far));
            assert_eq!(got, Some(want), "route {i}");
            // A zone beside a point halfway along, its edge 0.5 m or 3 m from it.
            let mut points = vec![];
            disk_path(&routes, s, Some((1.0, &mut |p: Pose| points.push(p)))).unwrap();
            let p = points[points.len() / 2];
            let beside = |gap: f64| {
                let (u, r) = ((p.psi.cos(), -p.psi.sin()), 2000.0);
                Zone {
                    north: p.x - u.1 * (r + gap),
                    east: p.z + u.0 * (r + gap),
                    radius: r,
                }
            };
            let near = disk_path_time_clear_of_zones(&with_zones, &zoned(s, beside(0.5)));
            assert_eq!(near, None, "route {i}");
            let off = disk_path_time_clear_of_zones(&with_zones, &zoned(s, beside(3.0)));
            assert_eq!(
                off.is_some(),
                points
                    .iter()
                    .all(|q| beside(3.0).edge_distance(q.x, q.z) >= 1.0)
            );
            compared += 1;
        }
        assert!(compared > 35, "{compared}");
    }

    /// Around the zones the reference is feasible and never below a bound: it holds
    /// every route `zone_route_search` completes at its decision period; it is never
    /// faster than the straight line from the start into the last waypoint's disk;
    /// and the 0.1 s flights it is made of stay out of every zone on the routes they
    /// complete (their recorded tracks checked point by point against the zones'
    /// radii, not by the simulation's own zone test); none with roll dynamics.
    #[test]
    fn the_route_zones_reference_completes_what_the_planner_completes() {
        let area = |c: &mut Config| {
            c.scenario.route.enabled = true;
            c.scenario.zones.enabled = true;
            c.observation.encoding = crate::config::Encoding::Area;
        };
        let t = task(area);
        let starts = episode_starts(&t, 6, Domain::Eval, 150);
        let refs = route_zones_times(&t, &starts);
        let mut planner = ZoneRouteSearchPolicy::new(&t).unwrap();
        let r = rollout::run(&t, &mut planner, starts.clone(), 64, &[]).unwrap();
        let mut won = 0;
        for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
            let reference = refs[e.episode].expect("the reference completes it");
            let s = &starts[e.episode];
            let line = (s.x.hypot(s.z) - t.goal_radius) / t.v0;
            assert!(
                reference >= line - 1e-9,
                "route {}: {reference} s",
                e.episode
            );
            won += 1;
        }
        assert!(won > 140, "{won}");
        let fine = t.with_decision_period(FINE_DT_S);
        let mut p = ZoneRouteSearchPolicy::new(&fine).unwrap();
        let record: Vec<usize> = (0..20).collect();
        let flown = rollout::run(&fine, &mut p, starts[..20].to_vec(), 20, &record).unwrap();
        let completed: Vec<usize> = flown
            .ends
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .map(|e| e.episode)
            .collect();
        assert!(completed.len() > 15, "{completed:?}");
        for i in completed {
            let zones = starts[i].cond.mission.zones();
            for q in &flown.trajectories[&i] {
                assert!(
                    zones
                        .iter()
                        .all(|z| z.edge_distance(q.north, q.east) >= 0.0),
                    "route {i} at {q:?}"
                );
            }
        }
        let rolling = task(|c| {
            area(c);
            c.scenario.roll.enabled = true;
        });
        assert!(route_zones_times(&rolling, &starts[..3])
            .iter()
            .all(Option::is_none));
    }
}
