//! The no-fly-zone baselines (SPEC §13.2): `zone_gap_pursuit`, `zone_pursuit`,
//! `tangent_graph`, and on routes `zone_gap_route`. All read the zones from the
//! observation (the nearest `scenario.zones.observed`) and fly to the current goal (the target, or the current waypoint of a route; the route
//! planner of `zone_gap_route` to its chosen crossing of the waypoint's disk).
//!
//! Frames: everything is relative to the UAV at the origin, (North, East) m.

use crate::config::ConfigError;
use crate::policy::{DubinsRoutePolicy, Policy, PursuitPolicy};
use crate::sim::mission::segment_distance;
use crate::sim::observation::{bearing, Observations};
use crate::sim::task::Task;
use crate::sim::zone_paths::{shortest_path, Circle};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// (North, East) of a point `d` away on azimuth ψ_T from the UAV.
fn ahead(d: f64, psi_t: f64) -> (f64, f64) {
    (d * psi_t.cos(), -d * psi_t.sin())
}

/// Azimuth (heading convention) of the point `p` seen from the UAV.
fn azimuth(p: (f64, f64)) -> f64 {
    (-p.1).atan2(p.0)
}

/// The zones in one raw row, relative to the UAV (zero-radius padding left out).
pub(super) fn zones_in(o: &[f32], at: usize, n: usize) -> Vec<Circle> {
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

    /// Each env's maneuver towards the azimuth `aim` gives for its raw row.
    fn steer(&self, obs: &Observations, actions: &mut [usize], aim: impl Fn(&[f32]) -> f64) {
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = self.turn_to(aim(o), o[2] as f64);
        }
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
        self.view.steer(obs, actions, |o| self.aim(o));
        Ok(())
    }

    fn name(&self) -> String {
        "zone_pursuit".into()
    }
}

/// `zone_gap_pursuit`: pursuit of the goal through the gaps between the zones. Every
/// zone nearer than the goal, inflated by [`GAP_MARGIN_M`], blocks the azimuths of its
/// tangent cone; where the goal's azimuth is blocked it flies the nearer edge (from the
/// current heading) of the union of blocked azimuths that holds it. Unlike
/// `zone_pursuit` it sees every observed zone at once (two overlapping cones are one
/// obstacle, so it does not steer into a second zone beside the first) and picks the
/// edge nearer its own heading, which keeps it on the side it has turned to.
pub struct ZoneGapPursuitPolicy {
    view: ZoneView,
}

/// Inflation of each zone, m: chosen on selection seeds by a rule written first
/// (docs/notes/route_zones_selection.md).
pub const GAP_MARGIN_M: f64 = 1000.0;

impl ZoneGapPursuitPolicy {
    pub fn new(task: &Task) -> Result<ZoneGapPursuitPolicy, ConfigError> {
        Ok(ZoneGapPursuitPolicy {
            view: ZoneView::new(task, "zone_gap_pursuit")?,
        })
    }

    /// Azimuth to fly from raw row `o`.
    fn aim(&self, o: &[f32]) -> f64 {
        self.detour(o).unwrap_or(o[1] as f64)
    }

    /// The edge to fly while the goal's azimuth is blocked; `None` while it is clear
    /// (or every azimuth is blocked: then nothing is gained by turning).
    fn detour(&self, o: &[f32]) -> Option<f64> {
        let (d, psi_t, psi) = (o[0] as f64, o[1] as f64, o[2] as f64);
        let cones: Vec<(f64, f64)> = zones_in(o, self.view.at, self.view.n)
            .into_iter()
            .filter_map(|c| blocked_cone(c, GAP_MARGIN_M, ahead(d, psi_t)))
            .map(|(centre, half)| (wrap(centre - psi_t), half))
            .collect();
        let (lo, hi) = blocked_span(&cones).filter(|(lo, hi)| hi - lo < TAU)?;
        let (left, right) = (psi_t + hi, psi_t + lo);
        Some(if bearing(left, psi).abs() <= bearing(right, psi).abs() {
            left
        } else {
            right
        })
    }
}

/// The cone of azimuths (centre, half-width) that zone `c` inflated by `margin` blocks,
/// or `None` when all of it lies beyond the goal (`goal`'s distance). The inflation
/// shrinks where the goal would fall inside it (1 m of clearance kept), so the goal's
/// own azimuth is never blocked by a zone it lies beside. Inside the inflated zone, the
/// half-plane towards its centre.
fn blocked_cone(c: Circle, margin: f64, goal: (f64, f64)) -> Option<(f64, f64)> {
    let goal_dist = goal.0.hypot(goal.1);
    let goal_edge = (goal.0 - c.x).hypot(goal.1 - c.z) - c.r;
    let r = c.r + margin.min(goal_edge - 1.0).max(0.0);
    let dist = c.x.hypot(c.z);
    if dist - r >= goal_dist {
        return None;
    }
    let half = if dist <= r {
        FRAC_PI_2
    } else {
        (r / dist).asin()
    };
    Some((azimuth((c.x, c.z)), half))
}

/// Angle wrapped to (-π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

/// The union of the cones (centres relative to the goal's azimuth, half-widths) that
/// holds azimuth 0, as (lo, hi) relative to it; `None` when no cone holds it. A span of
/// 2π or more means every azimuth is blocked.
fn blocked_span(cones: &[(f64, f64)]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = cones
        .iter()
        .filter(|(c, h)| c.abs() < *h)
        .map(|(c, h)| (c - h, c + h))
        .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))?;
    loop {
        let mut grew = false;
        for &(c, h) in cones {
            for shift in [-TAU, 0.0, TAU] {
                let (a, b) = (c + shift - h, c + shift + h);
                if a <= hi && b >= lo && (a < lo || b > hi) {
                    (lo, hi) = (lo.min(a), hi.max(b));
                    grew = true;
                }
            }
        }
        if !grew || hi - lo >= TAU {
            return Some((lo, hi));
        }
    }
}

impl Policy for ZoneGapPursuitPolicy {
    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.view.steer(obs, actions, |o| self.aim(o));
        Ok(())
    }

    fn name(&self) -> String {
        "zone_gap_pursuit".into()
    }
}

/// `zone_gap_route`, on routes with zones: the disk planner (`dubins_route_disk`: the
/// crossing of each disk chosen for the next waypoint) while the line to the current
/// waypoint is clear of the inflated zones, `zone_gap_pursuit`'s detour while one
/// blocks it. The planner replans when it is handed back a UAV off its path. It reads
/// what the observation holds: the current and the next waypoint and the observed zones.
pub struct ZoneGapRoutePolicy {
    gap: ZoneGapPursuitPolicy,
    disk: DubinsRoutePolicy,
    disk_actions: Vec<usize>,
}

impl ZoneGapRoutePolicy {
    pub fn new(task: &Task) -> Result<ZoneGapRoutePolicy, ConfigError> {
        Ok(ZoneGapRoutePolicy {
            gap: ZoneGapPursuitPolicy::new(task)?,
            disk: DubinsRoutePolicy::new(task, true)?,
            disk_actions: vec![],
        })
    }
}

impl Policy for ZoneGapRoutePolicy {
    fn begin_episode(&mut self, env: usize) {
        self.disk.begin_episode(env);
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.disk_actions.resize(actions.len(), 0);
        self.disk.act(obs, &mut self.disk_actions)?;
        for (i, a) in actions.iter_mut().enumerate() {
            let o = obs.raw_row(i);
            *a = match self.gap.detour(o) {
                Some(aim) => self.gap.view.turn_to(aim, o[2] as f64),
                None => self.disk_actions[i],
            };
        }
        Ok(())
    }

    fn name(&self) -> String {
        "zone_gap_route".into()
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
        self.view.steer(obs, actions, |o| self.aim(o));
        Ok(())
    }

    fn name(&self) -> String {
        "tangent_graph".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use rand::{Rng, SeedableRng};

    fn zones_task() -> Task {
        let mut c = Config::default();
        c.scenario.zones.enabled = true;
        c.validate().unwrap();
        Task::from_config(&c)
    }

    /// A raw row: the goal `d` away on azimuth ψ_T, heading ψ, and the zones (edge
    /// distance, azimuth, radius).
    fn row(task: &Task, (d, psi_t, psi): (f64, f64, f64), zones: &[(f64, f64, f64)]) -> Vec<f32> {
        let mut o = vec![0f32; task.raw_dim()];
        (o[0], o[1], o[2]) = (d as f32, psi_t as f32, psi as f32);
        let at = task.observer.zones_at();
        for (k, &(edge, az, r)) in zones.iter().enumerate() {
            o[at + 3 * k..at + 3 * k + 3].copy_from_slice(&[edge as f32, az as f32, r as f32]);
        }
        o
    }

    fn random_state(task: &Task, rng: &mut impl Rng) -> Vec<f32> {
        let mut a = || rng.gen_range(-PI..PI);
        let goal = (20_000.0, a(), a());
        let zones: Vec<(f64, f64, f64)> = (0..3)
            .map(|_| {
                (
                    rng.gen_range(-500.0..8_000.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(2_000.0..5_000.0),
                )
            })
            .collect();
        row(task, goal, &zones)
    }

    /// Brute force over 0.01° of azimuth: the span holds 0 exactly when a cone does,
    /// every azimuth inside it is in some cone, and just outside it none is.
    #[test]
    fn the_blocked_span_is_the_union_of_cones_that_holds_the_goal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let inside =
            |cones: &[(f64, f64)], a: f64| cones.iter().any(|&(c, h)| wrap(a - c).abs() < h);
        for _ in 0..2000 {
            let cones: Vec<(f64, f64)> = (0..rng.gen_range(0..5))
                .map(|_| (rng.gen_range(-PI..PI), rng.gen_range(0.05..FRAC_PI_2)))
                .collect();
            let span = blocked_span(&cones);
            assert_eq!(span.is_some(), inside(&cones, 0.0), "{cones:?}");
            let Some((lo, hi)) = span else { continue };
            if hi - lo >= TAU {
                continue;
            }
            let n = ((hi - lo) / 1.745e-4) as usize;
            for k in 1..n {
                let a = lo + (hi - lo) * k as f64 / n as f64;
                assert!(inside(&cones, a), "{cones:?}: {a} in ({lo}, {hi})");
            }
            assert!(
                !inside(&cones, lo - 1e-9) && !inside(&cones, hi + 1e-9),
                "{cones:?}"
            );
        }
    }

    /// Where some azimuth is free, the aim lies in no inflated cone, and a zone that
    /// blocks nothing changes nothing: the aim is the goal's azimuth.
    #[test]
    fn it_never_aims_into_a_zone_it_sees() {
        let task = zones_task();
        let p = ZoneGapPursuitPolicy::new(&task).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut detours = 0;
        for _ in 0..5000 {
            let o = random_state(&task, &mut rng);
            let aim = p.aim(&o);
            let cones: Vec<(f64, f64)> = zones_in(&o, p.view.at, p.view.n)
                .into_iter()
                .filter_map(|c| blocked_cone(c, GAP_MARGIN_M, ahead(o[0] as f64, o[1] as f64)))
                .collect();
            let blocked = |a: f64| cones.iter().any(|&(c, h)| wrap(a - c).abs() < h - 1e-9);
            if blocked(o[1] as f64) {
                detours += 1;
                assert!(!blocked(aim), "{o:?}: aims at {aim}");
            } else {
                assert_eq!(aim, o[1] as f64);
            }
        }
        assert!(detours > 500, "{detours}");
    }

    /// The task is mirror-symmetric (East ↔ West): so is the rule. The mirrored state
    /// (every azimuth negated) gets the mirrored aim and the mirrored maneuver.
    #[test]
    fn it_turns_away_from_a_zone_on_either_side() {
        let task = zones_task();
        let p = ZoneGapPursuitPolicy::new(&task).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mirror = |o: &[f32]| {
            let mut m = o.to_vec();
            (m[1], m[2]) = (-m[1], -m[2]);
            let at = task.observer.zones_at();
            for k in 0..3 {
                m[at + 3 * k + 1] = -m[at + 3 * k + 1];
            }
            m
        };
        for _ in 0..5000 {
            let o = random_state(&task, &mut rng);
            let (a, b) = (p.aim(&o), p.aim(&mirror(&o)));
            assert!(wrap(a + b).abs() < 1e-5, "{o:?}: {a} and mirrored {b}");
        }
        // A zone ahead, its centre 20° left of the line to the goal: it turns right
        // (East, a negative azimuth); mirrored, left.
        let o = row(&task, (20_000.0, 0.0, 0.0), &[(3_000.0, 0.35, 3_000.0)]);
        let m = mirror(&o);
        assert!(p.aim(&o) < 0.0 && p.aim(&m) > 0.0);
        let (right, left) = (
            p.view.turn_to(p.aim(&o), 0.0),
            p.view.turn_to(p.aim(&m), 0.0),
        );
        assert_ne!(right, left);
        assert_eq!(p.view.pursuit.action_for(-1.0), right);
        assert_eq!(p.view.pursuit.action_for(1.0), left);
    }

    /// On routes with zones: each decision is the disk planner's where the line to the
    /// waypoint is clear, the gap detour where a zone blocks it, and both occur.
    #[test]
    fn zone_gap_route_is_the_disk_planner_until_a_zone_blocks_the_line() {
        use crate::seeding::Domain;
        use crate::sim::batch::{EnvBatch, StepOut};
        use crate::sim::task::episode_starts;
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.scenario.zones.enabled = true;
        c.validate().unwrap();
        let task = Task::from_config(&c);
        let starts = episode_starts(&task, 711, Domain::Eval, 64);
        let mut b = EnvBatch::with_starts(task.clone(), 64, starts);
        let mut hybrid = ZoneGapRoutePolicy::new(&task).unwrap();
        let mut disk = DubinsRoutePolicy::new(&task, true).unwrap();
        let gap = ZoneGapPursuitPolicy::new(&task).unwrap();
        for i in 0..64 {
            hybrid.begin_episode(i);
            disk.begin_episode(i);
        }
        let (mut a, mut d, mut out) = (vec![0; 64], vec![0; 64], StepOut::default());
        let (mut planned, mut detoured) = (0, 0);
        while b.any_active() {
            let obs = b.observations();
            hybrid.act(&obs, &mut a).unwrap();
            disk.act(&obs, &mut d).unwrap();
            for i in (0..64).filter(|&i| obs.active[i]) {
                let o = obs.raw_row(i);
                match gap.detour(o) {
                    Some(aim) => {
                        assert_eq!(a[i], gap.view.turn_to(aim, o[2] as f64));
                        detoured += 1;
                    }
                    None => {
                        assert_eq!(a[i], d[i]);
                        planned += 1;
                    }
                }
            }
            b.step(&a, &mut out);
            for e in &out.finished {
                hybrid.begin_episode(e.env);
                disk.begin_episode(e.env);
            }
        }
        assert!(
            planned > 1000 && detoured > 100,
            "{planned} planned, {detoured} detours"
        );
    }
}
