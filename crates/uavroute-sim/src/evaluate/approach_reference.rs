//! Minimum-time reference of the approach scenario (SPEC §10.1): the shortest Dubins
//! path (hard-turn radius, speed v0) that ends inside the D_min disk with a heading
//! within the tolerance of ψ_f, and stays inside the area.
//!
//! A first success either enters the disk with the heading inside the window, or
//! turns into the window while inside the disk; the end pose of each is searched on a
//! grid (edge points every 3° × 11 headings; the window's two edges × 10 radii × every
//! 10°) and the three best candidates of each are refined by zooming grids. For each end pose the six
//! Dubins words are tried shortest first and the first whose path stays in the area
//! counts. The time is continuous, a lower bound for any policy whose success is
//! checked at decision steps.
//!
//! In wind the search runs in the air frame, where the target drifts at −W: the time
//! is the first T at which a path of length ≤ v·T reaches the success set as it stands
//! at T (the disk centred at −W·T), scanned and bisected over T; the area test uses the
//! ground positions `air + W·t`.

use crate::sim::dubins::{all_paths, shortest_length, Path, Pose};
use crate::sim::task::{Start, Task};

/// Names the search in the cache key (see `reference::ALGORITHM`).
pub const ALGORITHM: &str = "approach-dubins-edge3x11-in10x36-zoom3+3x6-windscan1s-v4";

/// The approach reference problem of a task.
#[derive(Debug, Clone)]
pub struct ApproachReference {
    half: f64,
    d_min: f64,
    v: f64,
    /// Hard-turn radius v/|ω|, m.
    radius: f64,
    tolerance: f64,
    wind_on: bool,
    /// The episode's time limit, s: no later arrival counts.
    t_max: f64,
}

/// One episode's problem: its ψ_f and wind, and (in wind) the arrival time whose
/// air-frame success set is searched.
struct Episode {
    start: Pose,
    psi_f: f64,
    wind: (f64, f64),
    at: f64,
}

/// End pose of a candidate: radius fraction of D_min, bearing from the target, and
/// heading offset from ψ_f.
#[derive(Debug, Clone, Copy)]
struct End {
    r: f64,
    beta: f64,
    delta: f64,
}

impl ApproachReference {
    /// From the task; `None` without the approach scenario.
    pub fn new(task: &Task) -> Option<ApproachReference> {
        let a = task.scenario.approach?;
        Some(ApproachReference {
            half: task.half,
            d_min: task.d_min,
            v: task.v0,
            radius: task.turn_radius,
            tolerance: a.tolerance,
            wind_on: task.scenario.wind.is_some(),
            t_max: task.max_steps as f64 * task.dt,
        })
    }

    /// The minimum time from `start` to an accepted arrival, or `None` if every path
    /// leaves the area.
    pub fn solve(&self, start: Start) -> Option<f64> {
        let ep = Episode {
            start: Pose {
                x: start.x,
                z: start.z,
                psi: start.psi,
            },
            psi_f: start.cond.psi_f,
            wind: if self.wind_on {
                start.cond.wind_velocity()
            } else {
                (0.0, 0.0)
            },
            at: 0.0,
        };
        let inside = start.x.hypot(start.z) <= self.d_min;
        let aligned = crate::sim::angles::wrap_pi(start.psi - ep.psi_f).abs() <= self.tolerance;
        if inside && aligned {
            return Some(0.0);
        }
        if ep.wind == (0.0, 0.0) {
            self.best(&ep, true)
        } else {
            self.first_arrival(ep)
        }
    }

    /// The fastest candidate path to the success set as it stands at `ep.at` (grid,
    /// then the three best in-area candidates of each family zoomed; `fine` = the full
    /// grid).
    fn best(&self, ep: &Episode, fine: bool) -> Option<f64> {
        let cands = self.grid(ep, fine);
        let mut seeds = vec![];
        for edge in [true, false] {
            let family = cands.iter().filter(|c| (c.1.r == 1.0) == edge);
            seeds.extend(
                family
                    .filter_map(|&(_, e)| self.time_to(ep, e, f64::INFINITY).map(|t| (t, e)))
                    .take(3),
            );
        }
        seeds
            .into_iter()
            .map(|(t, e)| self.zoom(ep, t, e))
            .min_by(f64::total_cmp)
    }

    /// In wind: the first time T at which a path of length ≤ v·T reaches the success
    /// set as it stands at T in the air frame (the disk centred at −W·T). Scanned in
    /// 1 s steps from the straight-line bound on the coarse grid, then bisected with
    /// the full grid and the zoom over the last two steps (stepping back while the zoom still arrives).
    /// Taking "≤ v·T" rather than "= v·T" lets a path that arrives early stretch itself, so the time is a lower bound.
    fn first_arrival(&self, mut ep: Episode) -> Option<f64> {
        let arrives = |ep: &mut Episode, t: f64, zoomed: bool| {
            ep.at = t;
            if zoomed {
                return self.best(ep, true).is_some_and(|l| l <= t);
            }
            // Candidates in order of their shortest (area-blind) time: the first that
            // is short enough and stays inside decides.
            self.grid(ep, false)
                .into_iter()
                .take_while(|c| c.0 <= t)
                .any(|(_, e)| self.time_to(ep, e, t + 1e-12).is_some())
        };
        let t0 = self.straight_line_bound(&ep);
        let mut t = t0;
        while t <= self.t_max {
            if arrives(&mut ep, t, false) {
                // The zoom finds arrivals the grid misses: step back while it does.
                let mut lo = (t - 2.0).max(t0);
                while lo > t0 && arrives(&mut ep, lo, true) {
                    lo = (lo - 2.0).max(t0);
                }
                let mut hi = t;
                for _ in 0..10 {
                    let mid = 0.5 * (lo + hi);
                    if arrives(&mut ep, mid, true) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            t += 1.0;
        }
        None
    }

    /// No arrival before the air-frame disk is within straight flight: the smallest
    /// T ≥ 0 with `|p0 + W·T| − D_min ≤ v·T`.
    fn straight_line_bound(&self, ep: &Episode) -> f64 {
        let (px, pz) = (ep.start.x, ep.start.z);
        let (wx, wz) = ep.wind;
        let gap = |t: f64| (px + wx * t).hypot(pz + wz * t) - self.d_min - self.v * t;
        // gap falls at least at rate v − W: bisect its first zero.
        let (mut lo, mut hi) = (0.0, 1.0);
        while gap(hi) > 0.0 {
            (lo, hi) = (hi, 2.0 * hi);
        }
        if gap(0.0) <= 0.0 {
            return 0.0;
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if gap(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The coarse search over the two ways a first success happens (SPEC §10.1):
    /// entering the disk with the heading inside the window (edge points every 3°,
    /// 11 headings), or turning into the window while inside the disk (the heading
    /// at a window edge, points at 10 radii every 10°).
    fn grid(&self, ep: &Episode, fine: bool) -> Vec<(f64, End)> {
        let tol = self.tolerance;
        let (edge_deg, headings, radii, inner_deg) =
            if fine { (3, 5, 10, 10) } else { (6, 2, 5, 20) };
        let mut out = vec![];
        let mut offer = |e: End| out.push((self.shortest_time(ep, e), e));
        for k in 0..360 / edge_deg {
            for j in -headings..=headings {
                offer(End {
                    r: 1.0,
                    beta: ((edge_deg * k) as f64).to_radians(),
                    delta: tol * j as f64 / headings as f64,
                });
            }
        }
        for k in 0..360 / inner_deg {
            for i in 0..radii {
                for delta in [-tol, tol] {
                    offer(End {
                        r: (i as f64 + 0.5) / radii as f64,
                        beta: ((inner_deg * k) as f64).to_radians(),
                        delta,
                    });
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// Zooms a 5×5 grid around candidate `e` in its family's two free parameters
    /// (bearing and heading on the edge; bearing and radius inside), six times.
    fn zoom(&self, ep: &Episode, mut t: f64, mut e: End) -> f64 {
        let tol = self.tolerance;
        let edge = e.r == 1.0;
        let (mut sb, mut sw) = if edge {
            (3f64.to_radians(), tol / 5.0)
        } else {
            (10f64.to_radians(), 0.1)
        };
        for _ in 0..6 {
            let c = e;
            for i in -2..=2 {
                for j in -2..=2 {
                    let w = sw * j as f64 / 2.0;
                    let cand = End {
                        beta: c.beta + sb * i as f64 / 2.0,
                        r: if edge { 1.0 } else { (c.r + w).clamp(0.0, 1.0) },
                        delta: if edge {
                            (c.delta + w).clamp(-tol, tol)
                        } else {
                            c.delta
                        },
                    };
                    if let Some(tc) = self.time_to(ep, cand, t) {
                        (t, e) = (tc, cand);
                    }
                }
            }
            (sb, sw) = (sb / 2.5, sw / 2.5);
        }
        t
    }

    /// Ground end point and heading of a candidate.
    fn end_pose(&self, ep: &Episode, e: End) -> Pose {
        let d = e.r * self.d_min;
        Pose {
            x: d * e.beta.cos(),
            z: -d * e.beta.sin(),
            psi: ep.psi_f + e.delta,
        }
    }

    /// The air-frame goal of candidate `e` at `ep.at` (the disk centred at −W·at).
    fn goal(&self, ep: &Episode, e: End) -> Pose {
        let g = self.end_pose(ep, e);
        Pose {
            x: g.x - ep.wind.0 * ep.at,
            z: g.z - ep.wind.1 * ep.at,
            psi: g.psi,
        }
    }

    /// Time of the shortest path to candidate `e`, area or not: a lower bound of
    /// [`Self::time_to`], for ordering candidates.
    fn shortest_time(&self, ep: &Episode, e: End) -> f64 {
        shortest_length(ep.start, self.goal(ep, e), self.radius) / self.v
    }

    /// Time of the shortest in-area path to candidate `e`, if one is faster than
    /// `below` (the area is only checked for paths that could improve on it).
    fn time_to(&self, ep: &Episode, e: End, below: f64) -> Option<f64> {
        let goal = self.goal(ep, e);
        let len = shortest_length(ep.start, goal, self.radius);
        if len / self.v >= below {
            return None;
        }
        if self.surely_inside(ep.start, len, ep.wind) {
            return Some(len / self.v);
        }
        all_paths(ep.start, goal, self.radius)
            .into_iter()
            .take_while(|p| p.length() / self.v < below)
            .find(|p| self.stays_inside(p, ep.wind))
            .map(|p| p.length() / self.v)
    }

    /// Every path of length `len` from `start` stays inside the area: the disk of that
    /// radius (plus the drift) around the start fits in the square.
    fn surely_inside(&self, start: Pose, len: f64, wind: (f64, f64)) -> bool {
        let reach = len * (1.0 + wind.0.hypot(wind.1) / self.v);
        start.x.abs() + reach <= self.half && start.z.abs() + reach <= self.half
    }

    /// The path's ground track (air pose plus `W·t`) stays inside the area: at once
    /// when even the disk of its length (plus drift) around the start fits, else with
    /// arcs sampled every 5° (a sagitta of 1.4 m at the hard-turn radius) and straight
    /// segments by their ends (the square is convex).
    fn stays_inside(&self, p: &Path, wind: (f64, f64)) -> bool {
        if self.surely_inside(p.start, p.length(), wind) {
            return true;
        }
        p.samples(5f64.to_radians()).iter().all(|&(s, q)| {
            let t = s / self.v;
            (q.x + wind.0 * t).abs() <= self.half && (q.z + wind.1 * t).abs() <= self.half
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::evaluate::brute_force::{brute_force_full, brute_force_structured};
    use crate::seeding::Domain;
    use crate::sim::task::episode_starts;

    fn task(area: f64, wind: bool) -> Task {
        let mut c = Config::default();
        c.env.area_size = area;
        c.scenario.approach.enabled = true;
        c.scenario.wind.enabled = wind;
        Task::from_config(&c)
    }

    /// Small cases, where every action sequence can be tried: the reference is never
    /// slower than the best sequence and at most 3 decisions faster (success is only
    /// checked at decisions).
    fn matches_brute_force(wind: bool, seed: u64) {
        let t = task(12_000.0, wind);
        let r = ApproachReference::new(&t).unwrap();
        let cases: Vec<(Start, Option<f64>)> = episode_starts(&t, seed, Domain::Eval, 4000)
            .into_iter()
            .filter(|s| s.x.hypot(s.z) < 4000.0)
            .map(|s| (s, r.solve(s)))
            .filter(|(_, rt)| rt.is_some_and(|x| x <= 11.0))
            .take(10)
            .collect();
        assert_eq!(cases.len(), 10);
        // The heading window can cost a discrete policy more than the 3 decisions of
        // the point task (a path that grazes the window needs a loop when whole
        // decisions miss it): the reference must bound every sequence from below, and
        // be within 3 decisions of the best one on most cases.
        let mut tight = 0;
        for &(s, rt) in &cases {
            let rt = rt.expect("filtered");
            if let Some(bs) = brute_force_full(&t, s, 14) {
                let bt = bs as f64 * t.dt;
                assert!(
                    rt <= bt + 1e-6,
                    "reference {rt} s slower than {bt} s at {s:?}"
                );
                tight += usize::from(bt <= rt + 3.0 * t.dt);
            }
        }
        assert!(tight >= 7, "only {tight} of 10 cases within 3 decisions");
        // Longer cases against turn / opposite turn / straight sequences: the reference
        // must never be slower than any of them.
        let longer: Vec<Start> = episode_starts(&t, seed + 1, Domain::Eval, 400)
            .into_iter()
            .filter(|s| s.x.hypot(s.z) < 5000.0)
            .take(10)
            .collect();
        for &s in &longer {
            if let Some(bs) = brute_force_structured(&t, s) {
                let rt = r.solve(s).expect("a sequence wins, so the reference must");
                assert!(rt <= bs as f64 * t.dt + 1e-6, "{rt} vs {bs} at {s:?}");
            }
        }
    }

    #[test]
    fn matches_brute_force_on_small_cases() {
        matches_brute_force(false, 21);
    }

    #[test]
    fn matches_brute_force_in_wind_on_small_cases() {
        matches_brute_force(true, 23);
    }

    #[test]
    fn an_aligned_start_inside_the_disk_takes_no_time_and_a_reversal_takes_a_turn() {
        let t = task(50_000.0, false);
        let r = ApproachReference::new(&t).unwrap();
        let mut s = Start::at(-500.0, 0.0, 0.2);
        assert_eq!(r.solve(s), Some(0.0));
        // 10 km South heading North with ψ_f = 0: straight in, 9 km at 200 m/s.
        s = Start::at(-10_000.0, 0.0, 0.0);
        assert!((r.solve(s).unwrap() - 45.0).abs() < 1e-6);
        // ψ_f = π: at least 150° of hard turn (radius 1442 m) on top of the 9 km run.
        s.cond.psi_f = std::f64::consts::PI;
        let turn = 150f64.to_radians() * r.radius / 200.0;
        let rt = r.solve(s).unwrap();
        assert!(rt > 45.0 + 5.0 && rt > turn && rt < 80.0, "{rt}");
    }
}
