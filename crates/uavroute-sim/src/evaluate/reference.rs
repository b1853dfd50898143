//! Minimum-time reference (SPEC §9): the fastest path of hard-turn arcs and a
//! straight segment that reaches the D_min disk without leaving the area.
//!
//! With speed fixed and curvature bounded by the hard-turn radius, the fastest way
//! to a disk is a turn–straight or turn–turn–straight path (Dubins paths to a point).
//! Arc angles are searched on a grid — turn–straight at 1°, turn–turn at 5° with the
//! arcs' area and disk-entry limits walked incrementally — and the best candidate is
//! refined by zooming grids with every arc checked at 0.5°. The time is continuous
//! (first entry into the disk), a lower bound for any policy whose success is checked
//! at decision steps.
//!
//! In a constant wind (SPEC §10.2) the same search runs in the air frame, where the
//! target moves at −W (Techy & Woolsey 2009; McGee & Hedrick 2005): the air path is
//! still turn–straight or turn–turn–straight at the hard-turn radius, and each pose
//! carries its time so the ground position is the air position plus `W·t`. Arcs become
//! trochoids, sampled as before; a straight leg stays a ground line at `v·u(ψ) + W`.

use crate::config::Config;
use crate::evaluate::approach_reference::{ApproachReference, ALGORITHM as APPROACH_ALGORITHM};
use crate::evaluate::mission_reference;
use crate::sim::flight::{level_arc, FlightState};
use crate::sim::task::{Start, Task};
use serde::{de::DeserializeOwned, Serialize};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

/// Names the search algorithm in the cache key: change it whenever `solve` changes, so
/// cached times of an older algorithm are never read back.
pub const ALGORITHM: &str = "ts1-tts5-zoom0.5-omega_all_maneuvers-wind-v3";

/// Left turns raise ψ (ω > 0), right turns lower it.
const DIRS: [f64; 2] = [1.0, -1.0];

/// The reference problem of a task.
#[derive(Debug, Clone)]
pub struct Reference {
    half: f64,
    d_min: f64,
    v: f64,
    /// Hard-turn rate |ω|, rad/s: the fastest horizontal turn of the library.
    omega: f64,
    /// The task has wind: each episode's comes with its start.
    wind_on: bool,
    /// Ground velocity of the episode's wind (North, East), m/s; zero without wind.
    wind: (f64, f64),
}

/// Best path found: turn `dir` by `phi1`, turn `-dir` by `phi2`, then straight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPath {
    pub dir: f64,
    pub phi1: f64,
    pub phi2: f64,
    /// Time to the first entry into the disk, s.
    pub time: f64,
}

/// A ground position and heading on a candidate path, `t` seconds after its start.
#[derive(Clone, Copy)]
struct Pose {
    x: f64,
    z: f64,
    psi: f64,
    t: f64,
}

impl Reference {
    /// From the task: speed v0 and the fastest horizontal turn of the library (every
    /// maneuver's rate at θ = 0, level or not; config validation refuses a library
    /// that cannot turn).
    pub fn new(task: &Task) -> Reference {
        let omega = task.maneuvers.max_turn_rate(task.v0);
        Reference {
            half: task.half,
            d_min: task.d_min,
            v: task.v0,
            omega,
            wind_on: task.scenario.wind.is_some(),
            wind: (0.0, 0.0),
        }
    }

    /// The problem of one episode: its wind, when the task has one.
    fn with_wind(&self, start: &Start) -> Reference {
        let wind = if self.wind_on {
            start.cond.wind_velocity()
        } else {
            (0.0, 0.0)
        };
        Reference {
            wind,
            ..self.clone()
        }
    }

    fn inside_area(&self, p: Pose) -> bool {
        p.x.abs() <= self.half && p.z.abs() <= self.half
    }

    fn in_disk(&self, p: Pose) -> bool {
        p.x.hypot(p.z) <= self.d_min
    }

    fn turn(&self, p: Pose, dir: f64, phi: f64) -> Pose {
        let s = FlightState {
            x: p.x,
            y: 0.0,
            z: p.z,
            v: self.v,
            theta: 0.0,
            psi: p.psi,
        };
        let dt = phi / self.omega;
        let f = level_arc(&s, dir * self.omega, dt);
        Pose {
            x: f.x + self.wind.0 * dt,
            z: f.z + self.wind.1 * dt,
            psi: f.psi,
            t: p.t + dt,
        }
    }

    /// Time of straight flight from `p` to the disk's edge, if the ground line (at
    /// `v·u(ψ) + W`) meets the disk inside the area (the square is convex: both
    /// segment ends inside suffices).
    fn straight(&self, p: Pose) -> Option<f64> {
        let gx = self.v * p.psi.cos() + self.wind.0;
        let gz = -self.v * p.psi.sin() + self.wind.1;
        let a = gx * gx + gz * gz;
        let b = p.x * gx + p.z * gz;
        let c = p.x * p.x + p.z * p.z - self.d_min * self.d_min;
        if c <= 0.0 {
            return Some(0.0);
        }
        let disc = b * b - a * c;
        if disc < 0.0 || b >= 0.0 {
            return None;
        }
        let tau = (-b - disc.sqrt()) / a;
        let end = Pose {
            x: p.x + tau * gx,
            z: p.z + tau * gz,
            ..p
        };
        self.inside_area(end).then_some(tau)
    }

    /// Walks an arc from `p` in steps of `step` rad up to a full turn: the last angle
    /// still inside the area, and the first angle inside the disk (refined by bisection).
    fn arc_limits(&self, p: Pose, dir: f64, step: f64) -> (f64, Option<f64>) {
        let n = (TAU / step).ceil() as usize;
        for k in 1..=n {
            let phi = k as f64 * step;
            let q = self.turn(p, dir, phi);
            if self.in_disk(q) {
                let (mut lo, mut hi) = (phi - step, phi);
                for _ in 0..40 {
                    let mid = 0.5 * (lo + hi);
                    if self.in_disk(self.turn(p, dir, mid)) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return (phi - step, Some(hi));
            }
            if !self.inside_area(q) {
                return ((k - 1) as f64 * step, None);
            }
        }
        (TAU, None)
    }

    /// Exact check of one candidate: arcs sampled at 0.5°, first entry into the disk.
    fn path_time(&self, start: Pose, dir: f64, phi1: f64, phi2: f64) -> Option<f64> {
        let fine = 0.5f64.to_radians();
        let (lim1, entry1) = self.arc_limits(start, dir, fine);
        if let Some(e) = entry1.filter(|&e| e <= phi1) {
            return Some(e / self.omega);
        }
        if phi1 > lim1 + 1e-12 {
            return None;
        }
        let mid = self.turn(start, dir, phi1);
        let mut arcs = phi1;
        if phi2 > 0.0 {
            let (lim2, entry2) = self.arc_limits(mid, -dir, fine);
            if let Some(e) = entry2.filter(|&e| e <= phi2) {
                return Some((phi1 + e) / self.omega);
            }
            if phi2 > lim2 + 1e-12 {
                return None;
            }
            arcs += phi2;
        }
        let end = self.turn(mid, -dir, phi2);
        self.straight(end).map(|s| arcs / self.omega + s)
    }

    /// The minimum-time path from `start` (in its wind, when the task has wind), or
    /// `None` if no path reaches the disk without leaving the area.
    pub fn solve(&self, start: Start) -> Option<RefPath> {
        self.with_wind(&start).solve_in_wind(start)
    }

    fn solve_in_wind(&self, start: Start) -> Option<RefPath> {
        let p0 = Pose {
            x: start.x,
            z: start.z,
            psi: start.psi,
            t: 0.0,
        };
        if self.in_disk(p0) {
            return Some(RefPath {
                dir: 1.0,
                phi1: 0.0,
                phi2: 0.0,
                time: 0.0,
            });
        }
        let mut best: Option<RefPath> = None;
        let mut offer = |c: RefPath| {
            if best.is_none_or(|b| c.time < b.time) {
                best = Some(c);
            }
        };
        if let Some(s) = self.straight(p0) {
            offer(RefPath {
                dir: 1.0,
                phi1: 0.0,
                phi2: 0.0,
                time: s,
            });
        }
        let (d1, d5) = (1f64.to_radians(), 5f64.to_radians());
        for dir in DIRS {
            let (lim1, entry1) = self.arc_limits(p0, dir, d1);
            if let Some(e) = entry1 {
                offer(RefPath {
                    dir,
                    phi1: e,
                    phi2: 0.0,
                    time: e / self.omega,
                });
            }
            let mut phi1 = d1;
            while phi1 <= lim1 {
                if let Some(s) = self.straight(self.turn(p0, dir, phi1)) {
                    offer(RefPath {
                        dir,
                        phi1,
                        phi2: 0.0,
                        time: phi1 / self.omega + s,
                    });
                }
                phi1 += d1;
            }
            let mut phi1 = 0.0;
            while phi1 <= lim1 {
                let mid = self.turn(p0, dir, phi1);
                let (lim2, entry2) = self.arc_limits(mid, -dir, d5);
                if let Some(e) = entry2 {
                    offer(RefPath {
                        dir,
                        phi1,
                        phi2: e,
                        time: (phi1 + e) / self.omega,
                    });
                }
                let mut phi2 = d5;
                while phi2 <= lim2 {
                    if let Some(s) = self.straight(self.turn(mid, -dir, phi2)) {
                        let t = (phi1 + phi2) / self.omega + s;
                        offer(RefPath {
                            dir,
                            phi1,
                            phi2,
                            time: t,
                        });
                    }
                    phi2 += d5;
                }
                phi1 += d5;
            }
        }
        best.map(|b| self.refine(p0, b))
    }

    /// Zooms a grid around the best candidate, re-checking every path exactly.
    fn refine(&self, p0: Pose, mut best: RefPath) -> RefPath {
        let mut span = if best.phi2 > 0.0 { 5f64 } else { 1f64 }.to_radians();
        let two = best.phi2 > 0.0;
        for _ in 0..4 {
            let n = 8;
            let centre = best;
            for i in -n..=n {
                let phi1 = centre.phi1 + span * i as f64 / n as f64;
                if phi1 < 0.0 {
                    continue;
                }
                for j in if two { -n..=n } else { 0..=0 } {
                    let phi2 = if two {
                        centre.phi2 + span * j as f64 / n as f64
                    } else {
                        0.0
                    };
                    if phi2 < 0.0 {
                        continue;
                    }
                    if let Some(t) = self.path_time(p0, centre.dir, phi1, phi2) {
                        if t < best.time {
                            best = RefPath {
                                dir: centre.dir,
                                phi1,
                                phi2,
                                time: t,
                            };
                        }
                    }
                }
            }
            span /= 4.0;
        }
        best
    }
}

/// False for the tasks without a reference: missions in wind or with an approach
/// heading, a route with zones that `zone_route_search` cannot plan (the mission
/// references are calm-air: [`crate::evaluate::mission_reference`]); their reports
/// leave it out.
pub fn exists(task: &Task) -> bool {
    let sc = &task.scenario;
    let mission = sc.route.is_some() || sc.zones.is_some();
    !(mission && (sc.wind.is_some() || sc.approach.is_some()))
        && !(sc.route.is_some()
            && sc.zones.is_some()
            && !mission_reference::route_zones_reference_exists(task))
}

/// Reference times of every start (None where no path can win): on a route with zones
/// the joint planner's path in near continuous time, on a route the disk planner's
/// path, with zones the bound where a baseline wins
/// ([`crate::evaluate::mission_reference`]), with the approach scenario the approach
/// reference, else the point reference; computed in chunks with `progress(done)`
/// after each.
pub fn times(task: &Task, starts: &[Start], mut progress: impl FnMut(usize)) -> Vec<Option<f64>> {
    if task.scenario.route.is_some() && task.scenario.zones.is_some() {
        let v = mission_reference::route_zones_times(task, starts);
        progress(v.len());
        return v;
    }
    if task.scenario.route.is_some() {
        let v = chunked(
            starts,
            |s| mission_reference::route_time(task, s),
            &mut progress,
        );
        return v;
    }
    if task.scenario.zones.is_some() {
        let v = mission_reference::zone_times(task, starts);
        progress(v.len());
        return v;
    }
    let point = Reference::new(task);
    let approach = ApproachReference::new(task);
    let solve = |s: &Start| match &approach {
        Some(a) => a.solve(*s),
        None => point.solve(*s).map(|p| p.time),
    };
    chunked(starts, solve, &mut progress)
}

/// `solve` on every start: blocks of 100 per core on scoped threads (episodes are
/// independent), `progress(done)` after each round.
pub fn chunked<T: Sync, R: Send>(
    starts: &[T],
    solve: impl Fn(&T) -> R + Sync,
    progress: &mut impl FnMut(usize),
) -> Vec<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = Vec::with_capacity(starts.len());
    for block in starts.chunks(100 * cores) {
        let parts: Vec<Vec<R>> = std::thread::scope(|sc| {
            // 64 MiB stacks: the lag-aware search recurses once per decision.
            let handles: Vec<_> = block
                .chunks(100)
                .map(|c| {
                    std::thread::Builder::new()
                        .stack_size(64 << 20)
                        .spawn_scoped(sc, || c.iter().map(&solve).collect::<Vec<_>>())
                        .expect("a reference thread")
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a reference thread panicked"))
                .collect()
        });
        out.extend(parts.into_iter().flatten());
        progress(out.len());
    }
    out
}

/// [`times`], cached under `cache_dir` by a hash of the algorithm, the task
/// (env and maneuvers) and the episode list. The cache is an optimisation: an
/// unreadable or unwritable cache folder never fails the evaluation.
pub fn cached_times(
    cache_dir: &Path,
    cfg: &Config,
    task: &Task,
    eval_seed: u64,
    starts: &[Start],
    progress: impl FnMut(usize),
) -> Vec<Option<f64>> {
    let key = format!(
        "{ALGORITHM}|{APPROACH_ALGORITHM}|{}",
        mission_reference::ALGORITHM
    );
    cached(
        &cache_file(cache_dir, &key, cfg, eval_seed, starts.len()),
        starts.len(),
        || times(task, starts, progress),
    )
}

/// The cache file of results keyed by `algorithm`, the config's env, maneuvers and
/// scenarios, and the episode list (`eval_seed`, `n`).
pub(crate) fn cache_file(
    cache_dir: &Path,
    algorithm: &str,
    cfg: &Config,
    eval_seed: u64,
    n: usize,
) -> PathBuf {
    let key = format!(
        "{algorithm}|{}|{}|{}|{eval_seed}|{n}",
        serde_yaml::to_string(&cfg.env).unwrap_or_default(),
        serde_yaml::to_string(&cfg.maneuvers).unwrap_or_default(),
        serde_yaml::to_string(&cfg.scenario).unwrap_or_default(),
    );
    cache_dir.join(format!(
        "{}.json",
        crate::fingerprint::fnv1a(key.as_bytes())
    ))
}

/// The `n` results cached in `path`, or `compute()`'s, written there (best effort).
pub(crate) fn cached<T: Serialize + DeserializeOwned>(
    path: &Path,
    n: usize,
    compute: impl FnOnce() -> Vec<T>,
) -> Vec<T> {
    if let Some(v) = std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice::<Vec<T>>(&b).ok())
    {
        if v.len() == n {
            return v;
        }
    }
    let v = compute();
    if let Ok(text) = serde_json::to_string(&v) {
        let _ = crate::atomic::write(path, text.as_bytes());
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::evaluate::brute_force::{brute_force_full, brute_force_structured, check};
    use crate::seeding::Domain;
    use crate::sim::observation::{bearing, target_azimuth};
    use crate::sim::task::episode_starts;

    fn task(area: f64) -> Task {
        let mut c = Config::default();
        c.env.area_size = area;
        Task::from_config(&c)
    }

    /// The reference against turn / opposite turn / straight sequences on `near` and
    /// against every sequence on `ahead` (starts whose optimum is within 14 steps).
    fn check_against_brute_force(t: &Task, near: &[Start], ahead: &[Start]) {
        let r = Reference::new(t);
        for &s in near {
            let bf = brute_force_structured(t, s);
            check(
                r.solve(s).map(|p| p.time),
                bf,
                t.dt,
                "structured brute force",
                s,
            );
        }
        for &s in ahead {
            let bf = brute_force_full(t, s, 14);
            check(r.solve(s).map(|p| p.time), bf, t.dt, "full brute force", s);
        }
    }

    #[test]
    fn matches_brute_force_on_small_cases() {
        // A 12 km area keeps the cases small and makes the walls matter.
        let t = task(12_000.0);
        let starts = episode_starts(&t, 5, Domain::Eval, 400);
        let near: Vec<Start> = starts
            .into_iter()
            .filter(|s| s.x.hypot(s.z) < 5000.0)
            .take(16)
            .collect();
        assert!(near.len() >= 12);
        // Every sequence, for starts the target is ahead of (optimum within 14 steps):
        // a dedicated set, so the count of cases checked is known.
        let ahead: Vec<Start> = episode_starts(&t, 11, Domain::Eval, 20_000)
            .into_iter()
            .filter(|s| {
                let (d, psi_t) = (s.x.hypot(s.z), target_azimuth(s.x, s.z));
                bearing(psi_t, s.psi).abs() < 1.0 && d < 3500.0
            })
            .take(10)
            .collect();
        assert_eq!(ahead.len(), 10, "enough cases for the full brute force");
        check_against_brute_force(&t, &near, &ahead);
    }

    #[test]
    fn matches_brute_force_in_wind_on_small_cases() {
        let mut c = Config::default();
        c.env.area_size = 12_000.0;
        c.scenario.wind.enabled = true;
        let t = Task::from_config(&c);
        let r = Reference::new(&t);
        let near: Vec<Start> = episode_starts(&t, 6, Domain::Eval, 400)
            .into_iter()
            .filter(|s| s.x.hypot(s.z) < 5000.0 && s.cond.wind_speed > 25.0)
            .take(12)
            .collect();
        assert_eq!(near.len(), 12);
        let ahead: Vec<Start> = episode_starts(&t, 12, Domain::Eval, 20_000)
            .into_iter()
            .filter(|s| {
                let (d, psi_t) = (s.x.hypot(s.z), target_azimuth(s.x, s.z));
                bearing(psi_t, s.psi).abs() < 1.0 && d < 3500.0 && s.cond.wind_speed > 25.0
            })
            // Optimum within the depth: the discrete one is at most 3 steps slower.
            .filter(|&s| r.solve(s).is_some_and(|p| p.time <= 11.0))
            .take(8)
            .collect();
        assert_eq!(ahead.len(), 8);
        check_against_brute_force(&t, &near, &ahead);
    }

    #[test]
    fn a_tail_wind_shortens_and_a_head_wind_lengthens_the_straight_run_exactly() {
        let mut c = Config::default();
        c.scenario.wind.enabled = true;
        let t = Task::from_config(&c);
        let r = Reference::new(&t);
        // 10 km South heading North: 9 km to the disk at 200 ± 50 m/s over the ground.
        for (dir, speed) in [(0.0, 250.0), (std::f64::consts::PI, 150.0)] {
            let mut s = Start::at(-10_000.0, 0.0, 0.0);
            s.cond.wind_speed = 50.0;
            s.cond.wind_dir = dir;
            let p = r.solve(s).unwrap();
            assert!((p.time - 9000.0 / speed).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn straight_ahead_is_distance_over_speed() {
        let t = task(50_000.0);
        let r = Reference::new(&t);
        // 10 km South, heading North: 9 km to the disk edge at 200 m/s.
        let p = r.solve(Start::at(-10_000.0, 0.0, 0.0)).unwrap();
        assert!((p.time - 45.0).abs() < 1e-9, "{p:?}");
        // Heading South instead: a half turn first, so slower than the straight case
        // but no slower than a half turn plus the diagonal run back.
        let back = r
            .solve(Start::at(-10_000.0, 0.0, std::f64::consts::PI))
            .unwrap();
        let omega = 9.81 * 8f64.sqrt() / 200.0;
        // Half turn (π/ω) then ≈ √(10² + 2.9²) km − 1 km back at 200 m/s ≈ 47 s.
        assert!(
            back.time > 45.0 + 10.0 && back.time < std::f64::consts::PI / omega + 47.1,
            "{back:?}"
        );
    }

    #[test]
    fn heading_out_at_the_wall_cannot_win() {
        let t = task(50_000.0);
        let r = Reference::new(&t);
        // 200 m from the North edge heading North: the hard-turn radius (1442 m)
        // carries the UAV out of the area whichever way it turns.
        assert!(r.solve(Start::at(24_800.0, 0.0, 0.0)).is_none());
    }

    #[test]
    fn the_turn_rate_comes_from_every_maneuver_and_rounded_libraries_agree() {
        let exact = task(50_000.0);
        let mut c = Config::default();
        let round = |x: f64| (x * 1e6).round() / 1e6;
        c.maneuvers.list = Some(
            crate::sim::maneuvers::default_table(3.0)
                .into_iter()
                .map(|mut s| {
                    s.gamma_deg = round(s.gamma_deg);
                    s
                })
                .collect(),
        );
        let rounded = Task::from_config(&c);
        let (a, b) = (Reference::new(&exact), Reference::new(&rounded));
        assert!(
            (a.omega - b.omega).abs() < 1e-7,
            "{} vs {}",
            a.omega,
            b.omega
        );
        let hard = 9.81 * 8f64.sqrt() / 200.0;
        assert!((a.omega - hard).abs() < 1e-12);
        // A climbing turn is not level but still turns: the reference uses its rate.
        c.maneuvers.list = Some(vec![
            crate::config::ManeuverSpec {
                name: "level".into(),
                nx: 0.0,
                ny: 1.0,
                gamma_deg: 0.0,
            },
            crate::config::ManeuverSpec {
                name: "climb_right".into(),
                nx: 0.0,
                ny: 3.2,
                gamma_deg: 70.0,
            },
        ]);
        let climb = Reference::new(&Task::from_config(&c));
        let want = 3.2 * 9.81 * 70f64.to_radians().sin() / 200.0;
        assert!((climb.omega - want).abs() < 1e-12);
    }
}
