//! Missions (SPEC §13): routes of waypoints and no-fly zones.
//!
//! A route's last waypoint is the paper task's target at the origin, and the area is
//! the same square around it, so the walls, the area encoding and the final success
//! rule are unchanged; the earlier waypoints and the start are drawn backwards from
//! it, leg by leg. Zones are circles drawn after the route that cover neither the
//! start nor any capture disk. What an episode draws is a [`Mission`], which travels
//! with the episode's start like the other scenario conditions.

use crate::config::{
    RouteConfig, RoutePotential, ZonePotential, ZonesConfig, MAX_WAYPOINTS, MAX_ZONES,
};
use crate::sim::angles::wrap_2pi;
use crate::sim::zone_paths::{shortest_path, Circle};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Route parameters of a task (degrees become radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Route {
    pub waypoints: usize,
    pub leg: [f64; 2],
    pub turn: [f64; 2],
    /// Capture radius, m.
    pub capture: f64,
    pub lookahead: usize,
    pub bonus: f64,
    pub potential: RoutePotential,
}

/// No-fly zone parameters of a task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zones {
    pub count: usize,
    pub radius: [f64; 2],
    /// Nearest zones in the observation.
    pub observed: usize,
    pub potential: ZonePotential,
    /// Scale of the observed nearness, m (`None`: no clearance features).
    pub clearance: Option<f64>,
}

/// A circular no-fly zone: centre (North, East) and radius, m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Zone {
    pub north: f64,
    pub east: f64,
    pub radius: f64,
}

/// What a mission draws for one episode: the waypoints (the last at the origin) and
/// the zones. Empty without the mission scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Mission {
    #[serde(default)]
    pub n_waypoints: u8,
    #[serde(default)]
    pub waypoints: [[f64; 2]; MAX_WAYPOINTS],
    #[serde(default)]
    pub n_zones: u8,
    #[serde(default)]
    pub zones: [Zone; MAX_ZONES],
}

/// Unit vector of heading ψ (North, East) in the convention of eq. 3.
fn along(psi: f64) -> (f64, f64) {
    (psi.cos(), -psi.sin())
}

fn uniform(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    if lo < hi {
        rng.gen_range(lo..hi)
    } else {
        lo
    }
}

impl Route {
    pub fn from_config(c: &RouteConfig, capture: f64) -> Route {
        Route {
            waypoints: c.waypoints,
            leg: c.leg_m,
            turn: c.turn_deg.map(f64::to_radians),
            capture,
            lookahead: c.lookahead,
            bonus: c.bonus,
            potential: c.potential,
        }
    }

    /// Draws a route and its start position inside the square `|x|, |z| ≤ half −
    /// capture`: the last leg's direction uniform, each earlier leg turned by a
    /// uniform angle to a random side, each length uniform; redrawn until every
    /// point fits. Returns the start (North, East) and the mission's waypoints.
    pub fn draw(&self, half: f64, rng: &mut ChaCha8Rng) -> ((f64, f64), Mission) {
        let fits = |(x, z): (f64, f64)| x.abs().max(z.abs()) <= half - self.capture;
        loop {
            let mut m = Mission {
                n_waypoints: self.waypoints as u8,
                ..Mission::default()
            };
            let mut dir = rng.gen_range(0.0..TAU);
            let mut p = (0.0, 0.0);
            let mut ok = true;
            for k in (0..self.waypoints).rev() {
                m.waypoints[k] = [p.0, p.1];
                let len = uniform(rng, self.leg);
                let u = along(dir);
                p = (p.0 - len * u.0, p.1 - len * u.1);
                ok &= fits(p);
                if k > 0 {
                    let side = if rng.gen::<bool>() { 1.0 } else { -1.0 };
                    dir -= side * uniform(rng, self.turn);
                }
            }
            if ok {
                return (p, m);
            }
        }
    }
}

impl Zones {
    pub fn from_config(c: &ZonesConfig) -> Zones {
        Zones {
            count: c.count,
            radius: c.radius_m,
            observed: c.observed,
            potential: c.potential,
            clearance: c.clearance_m,
        }
    }

    /// Draws the zones into `m`: centres uniform in the area, radii uniform, each
    /// redrawn while it covers the start or comes within `capture` of a waypoint (the
    /// origin without a route).
    pub fn draw(
        &self,
        half: f64,
        start: (f64, f64),
        capture: f64,
        m: &mut Mission,
        rng: &mut ChaCha8Rng,
    ) {
        let targets: Vec<[f64; 2]> = if m.n_waypoints == 0 {
            vec![[0.0, 0.0]]
        } else {
            m.waypoints().to_vec()
        };
        for k in 0..self.count {
            m.zones[k] = loop {
                let z = Zone {
                    north: rng.gen_range(-half..half),
                    east: rng.gen_range(-half..half),
                    radius: uniform(rng, self.radius),
                };
                let clear_start = z.edge_distance(start.0, start.1) > 0.0;
                let clear_disks = targets
                    .iter()
                    .all(|w| z.edge_distance(w[0], w[1]) > capture);
                if clear_start && clear_disks {
                    break z;
                }
            };
        }
        m.n_zones = self.count as u8;
    }
}

impl Mission {
    /// True without any mission scenario (nothing to serialise).
    pub fn is_empty(&self) -> bool {
        self.n_waypoints == 0 && self.n_zones == 0
    }

    /// The route's waypoints, in order (empty without a route).
    pub fn waypoints(&self) -> &[[f64; 2]] {
        &self.waypoints[..usize::from(self.n_waypoints)]
    }

    /// The episode's zones.
    pub fn zones(&self) -> &[Zone] {
        &self.zones[..usize::from(self.n_zones)]
    }

    /// Waypoint `k` (North, East), clamped to the last; the origin without a route.
    pub fn waypoint(&self, k: usize) -> (f64, f64) {
        match self.waypoints().len() {
            0 => (0.0, 0.0),
            n => {
                let w = self.waypoints[k.min(n - 1)];
                (w[0], w[1])
            }
        }
    }

    /// Length of the route through the waypoint centres from waypoint `k` to the
    /// last, m (0 at the last and without a route).
    pub fn route_after(&self, k: usize) -> f64 {
        self.waypoints()
            .windows(2)
            .skip(k)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    /// Length of the shortest path from `a` to `b` around the zones, m (SPEC §13.2):
    /// the straight distance when no zone stands on the line (checked first: it is
    /// the common case and needs no graph); `None` when a zone holds either end.
    pub fn around_zones(&self, a: (f64, f64), b: (f64, f64)) -> Option<f64> {
        if !self.zones().iter().any(|z| z.circle().blocks(a, b)) {
            return Some((b.0 - a.0).hypot(b.1 - a.1));
        }
        let circles: Vec<Circle> = self.zones().iter().map(Zone::circle).collect();
        shortest_path(a, b, &circles).map(|p| p.length())
    }

    /// Indices of the zones nearest to (x, z) by edge distance, nearest first, at most
    /// `m` of them.
    pub fn nearest_zones(&self, x: f64, z: f64, m: usize) -> ([usize; MAX_ZONES], usize) {
        let zones = self.zones();
        let mut idx = [0; MAX_ZONES];
        for (k, slot) in idx.iter_mut().enumerate().take(zones.len()) {
            *slot = k;
        }
        let order = &mut idx[..zones.len()];
        order.sort_by(|&a, &b| {
            zones[a]
                .edge_distance(x, z)
                .total_cmp(&zones[b].edge_distance(x, z))
        });
        (idx, zones.len().min(m))
    }
}

/// Distance from point `p` to the segment a→b (all (North, East), m): the zone test,
/// the tangent graph's collision test and `zone_pursuit`'s line-of-sight test.
pub fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dz) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dz * dz;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a.0 + t * dx - p.0).hypot(a.1 + t * dz - p.1)
}

impl Zone {
    /// The zone as a circle of the tangent graph.
    pub fn circle(&self) -> Circle {
        Circle {
            x: self.north,
            z: self.east,
            r: self.radius,
        }
    }

    /// Distance from (x, z) to the zone's edge, m (< 0 inside).
    pub fn edge_distance(&self, x: f64, z: f64) -> f64 {
        (x - self.north).hypot(z - self.east) - self.radius
    }

    /// True when the segment a→b comes strictly inside the zone.
    pub fn segment_enters(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        segment_distance((self.north, self.east), a, b) < self.radius
    }

    /// True when the level arc flown from (x, z) on heading ψ at speed v with turn
    /// rate ω for `t` seconds comes strictly inside the zone — exact, not sampled: the
    /// arc's nearest point to the centre is either the foot of the centre on the turn
    /// circle, when the arc sweeps over it, or an end point.
    pub fn arc_enters(&self, (x, z, psi): (f64, f64, f64), v: f64, omega: f64, t: f64) -> bool {
        if omega.abs() * t < 1e-9 {
            let u = along(psi);
            return self.segment_enters((x, z), (x + v * t * u.0, z + v * t * u.1));
        }
        // p(s) = C + (v/ω)(sin ψ(s), cos ψ(s)), ψ(s) = ψ + ωs.
        let k = v / omega;
        let (sp, cp) = psi.sin_cos();
        let (cx, cz) = (x - k * sp, z - k * cp);
        let (qx, qz) = (self.north - cx, self.east - cz);
        let q = qx.hypot(qz);
        let psi1 = psi + omega * t;
        let end = (cx + k * psi1.sin(), cz + k * psi1.cos());
        if self.edge_distance(x, z) < 0.0 || self.edge_distance(end.0, end.1) < 0.0 {
            return true;
        }
        if q == 0.0 {
            return k.abs() < self.radius;
        }
        // The circle's point nearest the centre: (sin ψ*, cos ψ*) = sign(k)·q/|q|.
        let sgn = k.signum();
        let psi_star = (sgn * qx).atan2(sgn * qz);
        let swept = wrap_2pi((psi_star - psi) * omega.signum());
        swept <= omega.abs() * t && (q - k.abs()).abs() < self.radius
    }

    /// The same test for an arc that drifts with a ground wind `w` (North, East,
    /// m/s): chords at most `chord` metres long, each tested exactly. A chord lies
    /// inside its arc by at most chord²/(8·radius) (0.05 m for 25 m chords on the
    /// hard-turn circle).
    pub fn drifting_arc_enters(
        &self,
        (x, z, psi): (f64, f64, f64),
        v: f64,
        omega: f64,
        t: f64,
        w: (f64, f64),
        chord: f64,
    ) -> bool {
        let speed = v + w.0.hypot(w.1);
        let n = ((speed * t / chord).ceil() as usize).max(1);
        let at = |s: f64| {
            let (dx, dz) = if omega.abs() * s < 1e-9 {
                let u = along(psi);
                (v * s * u.0, v * s * u.1)
            } else {
                let k = v / omega;
                let p1 = psi + omega * s;
                (k * (p1.sin() - psi.sin()), k * (p1.cos() - psi.cos()))
            };
            (x + dx + w.0 * s, z + dz + w.1 * s)
        };
        let mut a = at(0.0);
        (1..=n).any(|i| {
            let b = at(t * i as f64 / n as f64);
            let hit = self.segment_enters(a, b);
            a = b;
            hit
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeding::{stream_rng, Domain};

    fn route(c: &RouteConfig) -> Route {
        Route::from_config(c, 1000.0)
    }

    #[test]
    fn routes_have_their_legs_and_turns_and_fit_the_area() {
        let c = RouteConfig {
            enabled: true,
            turn_deg: [30.0, 120.0],
            ..RouteConfig::default()
        };
        let r = route(&c);
        let mut rng = stream_rng(3, Domain::Eval, 0);
        for _ in 0..500 {
            let (s, m) = r.draw(25_000.0, &mut rng);
            let mut pts = vec![s];
            pts.extend(m.waypoints().iter().map(|w| (w[0], w[1])));
            assert_eq!(pts.len(), 4);
            assert_eq!(
                *pts.last().unwrap(),
                (0.0, 0.0),
                "the last waypoint is the target"
            );
            for p in &pts {
                assert!(p.0.abs().max(p.1.abs()) <= 24_000.0);
            }
            for l in pts.windows(2) {
                let len = (l[1].0 - l[0].0).hypot(l[1].1 - l[0].1);
                assert!((5000.0..=15000.0).contains(&len), "leg {len}");
            }
            for l in pts.windows(3) {
                let d1 = (l[1].1 - l[0].1).atan2(l[1].0 - l[0].0);
                let d2 = (l[2].1 - l[1].1).atan2(l[2].0 - l[1].0);
                let turn = crate::sim::angles::wrap_pi(d2 - d1).abs().to_degrees();
                assert!((30.0 - 1e-6..=120.0 + 1e-6).contains(&turn), "turn {turn}");
            }
        }
    }

    #[test]
    fn zones_cover_neither_the_start_nor_a_capture_disk() {
        let r = route(&RouteConfig {
            enabled: true,
            ..RouteConfig::default()
        });
        let z = Zones::from_config(&ZonesConfig {
            enabled: true,
            count: 5,
            ..ZonesConfig::default()
        });
        let mut rng = stream_rng(4, Domain::Eval, 0);
        for _ in 0..300 {
            let (s, mut m) = r.draw(25_000.0, &mut rng);
            z.draw(25_000.0, s, 1000.0, &mut m, &mut rng);
            assert_eq!(m.zones().len(), 5);
            for zone in m.zones() {
                assert!((2000.0..=5000.0).contains(&zone.radius));
                assert!(zone.edge_distance(s.0, s.1) > 0.0);
                for w in m.waypoints() {
                    assert!(zone.edge_distance(w[0], w[1]) > 1000.0);
                }
            }
        }
    }

    /// The exact arc test against a dense sampling of the same arc (1 mm steps of
    /// heading would be overkill: 20 000 points, margins of 1 m either side).
    #[test]
    fn the_arc_test_agrees_with_dense_sampling() {
        let mut rng = stream_rng(5, Domain::Eval, 0);
        let (mut hits, mut checked) = (0, 0);
        for _ in 0..3000 {
            let zone = Zone {
                north: rng.gen_range(-600.0..600.0),
                east: rng.gen_range(-600.0..600.0),
                radius: rng.gen_range(20.0..400.0),
            };
            let pose = (0.0, 0.0, rng.gen_range(0.0..TAU));
            let omega = [0.0, 0.1387, -0.1387, 0.05, -0.05][rng.gen_range(0..5)];
            let (v, t) = (200.0, rng.gen_range(0.5..8.0));
            let sampled_min = (0..=20_000)
                .map(|i| {
                    let s = t * i as f64 / 20_000.0;
                    let st = crate::sim::flight::FlightState {
                        x: pose.0,
                        y: 0.0,
                        z: pose.1,
                        v,
                        theta: 0.0,
                        psi: pose.2,
                    };
                    let f = crate::sim::flight::level_arc(&st, omega, s);
                    zone.edge_distance(f.x, f.z)
                })
                .fold(f64::INFINITY, f64::min);
            if sampled_min.abs() < 1.0 {
                continue;
            }
            checked += 1;
            let exact = zone.arc_enters(pose, v, omega, t);
            assert_eq!(exact, sampled_min < 0.0, "{zone:?} ω {omega} t {t}");
            let drift = zone.drifting_arc_enters(pose, v, omega, t, (0.0, 0.0), 25.0);
            assert_eq!(drift, exact);
            hits += usize::from(exact);
        }
        assert!(hits > 300 && checked - hits > 300, "{hits} of {checked}");
    }

    #[test]
    fn a_straight_line_through_a_zone_enters_it_and_one_beside_does_not() {
        let zone = Zone {
            north: 1000.0,
            east: 0.0,
            radius: 300.0,
        };
        // Heading North through the centre between two decisions: both ends outside.
        assert!(zone.arc_enters((0.0, 0.0, 0.0), 200.0, 0.0, 10.0));
        assert!(zone.edge_distance(0.0, 0.0) > 0.0 && zone.edge_distance(2000.0, 0.0) > 0.0);
        assert!(!zone.arc_enters((0.0, 301.0, 0.0), 200.0, 0.0, 10.0));
        assert!(zone.arc_enters((0.0, 299.0, 0.0), 200.0, 0.0, 10.0));
    }

    #[test]
    fn nearest_zones_are_sorted_by_edge_distance() {
        let mut m = Mission {
            n_zones: 3,
            ..Mission::default()
        };
        m.zones[0] = Zone {
            north: 10_000.0,
            east: 0.0,
            radius: 1000.0,
        };
        m.zones[1] = Zone {
            north: 0.0,
            east: 6000.0,
            radius: 4000.0,
        };
        m.zones[2] = Zone {
            north: -5000.0,
            east: 0.0,
            radius: 1000.0,
        };
        let (idx, n) = m.nearest_zones(0.0, 0.0, 2);
        assert_eq!((n, &idx[..3]), (2, &[1, 2, 0][..]));
    }
}
