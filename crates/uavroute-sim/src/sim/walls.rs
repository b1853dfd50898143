//! The walls one decision ahead (any `area` task): where each maneuver of a level
//! library leaves the UAV, and whether it can still circle inside the area there.
//!
//! A UAV whose hard-turn circle lies inside the (square, convex) area can circle there
//! for ever and leave towards any point of the area on a straight line inside it, so
//! such a pose is never lost to a wall. In calm air with an instant bank the circle
//! being flown stays such a circle, so from a pose with one, some maneuver always
//! ends at a pose with one: the invariant that `dubins_route_search` keeps, that the
//! observation's `maneuver_margins_m` features show the critic, and that the agent's
//! `filter.walls: instant` enforces (`crate::filter`).

use crate::sim::dubins::Pose;
use crate::sim::flight::arc_displacement;
use crate::sim::maneuvers::ManeuverLibrary;
use crate::sim::mission::Zone;
use crate::sim::zone_paths::{ring_clearance, Circle};

/// How far inside the walls |x|, |z| ≤ `half` the circle of radius `r` flown from `p`
/// stays, m: a left turn for `side` = +1, a right one for −1.
pub fn circle_clearance(half: f64, p: Pose, side: f64, r: f64) -> f64 {
    let (s, c) = p.psi.sin_cos();
    // Turn centre: side·r along the left normal (−sin ψ, −cos ψ).
    let (cx, cz) = (p.x - side * r * s, p.z - side * r * c);
    half - r - cx.abs().max(cz.abs())
}

pub use crate::config::MAX_MANEUVERS;

/// One decision of every maneuver of a level library, and the walls of the area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallLookahead {
    /// Half the area's side: the walls are at |x| = half and |z| = half.
    half: f64,
    v0: f64,
    dt: f64,
    /// Turn rate of each maneuver at v0, rad/s (> 0 turns left).
    omegas: [f64; MAX_MANEUVERS],
    n: usize,
    /// (side, radius) of the library's fastest left (+1) and right (−1) turns, where
    /// it has them: the circles the UAV can fly for ever.
    circles: [(f64, f64); 2],
    n_circles: usize,
}

impl WallLookahead {
    /// The lookahead of a level library of turn rates `omegas` (rad/s at `v0`, at most
    /// [`MAX_MANEUVERS`]) in an area of half-side `half`, deciding every `dt` s.
    pub fn new(half: f64, v0: f64, dt: f64, omegas: &[f64]) -> WallLookahead {
        assert!(omegas.len() <= MAX_MANEUVERS, "validated by the config");
        let mut w = WallLookahead {
            half,
            v0,
            dt,
            omegas: [0.0; MAX_MANEUVERS],
            n: omegas.len(),
            circles: [(0.0, 0.0); 2],
            n_circles: 0,
        };
        w.omegas[..omegas.len()].copy_from_slice(omegas);
        let left = omegas.iter().copied().fold(0.0, f64::max);
        let right = omegas.iter().copied().fold(0.0, f64::min);
        for (side, rate) in [(1.0, left), (-1.0, -right)] {
            if rate > 0.0 {
                w.circles[w.n_circles] = (side, v0 / rate);
                w.n_circles += 1;
            }
        }
        w
    }

    /// The lookahead of `lib` in an area of half-side `half`: `None` unless every
    /// maneuver is level (else its flight is no arc) and there are at most
    /// [`MAX_MANEUVERS`].
    pub fn of(lib: &ManeuverLibrary, half: f64, v0: f64, dt: f64) -> Option<WallLookahead> {
        let m = &lib.maneuvers;
        if m.len() > MAX_MANEUVERS || m.iter().any(|m| !m.level) {
            return None;
        }
        let omegas: Vec<f64> = m.iter().map(|m| m.turn_accel / v0).collect();
        Some(WallLookahead::new(half, v0, dt, &omegas))
    }

    /// Half the area's side, m.
    pub fn half(&self) -> f64 {
        self.half
    }

    /// Speed and decision period: one decision's flight.
    pub fn v0_dt(&self) -> (f64, f64) {
        (self.v0, self.dt)
    }

    /// Turn rate of each maneuver, rad/s.
    pub fn omegas(&self) -> &[f64] {
        &self.omegas[..self.n]
    }

    /// (side, radius) of the circles the UAV can fly for ever.
    pub fn circles(&self) -> &[(f64, f64)] {
        &self.circles[..self.n_circles]
    }

    /// Pose after one decision of a level maneuver of turn rate `omega`.
    pub fn fly(&self, p: Pose, omega: f64) -> Pose {
        let psi = p.psi + omega * self.dt;
        let (dx, dz) = arc_displacement(self.v0, omega, self.dt, p.psi.sin_cos(), psi.sin_cos());
        Pose {
            x: p.x + dx,
            z: p.z + dz,
            psi,
        }
    }

    /// How far inside the walls the better of the hard-turn circles through `p` (in
    /// the area's frame, its centre at the origin) stays, m: ≥ 0 when the UAV can
    /// circle there.
    pub fn margin(&self, p: Pose) -> f64 {
        self.circles()
            .iter()
            .map(|&(k, r)| circle_clearance(self.half, p, k, r))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The [`Self::margin`] after one decision of each maneuver, into `out` (one value
    /// per maneuver).
    pub fn margins_after(&self, p: Pose, out: &mut [f64]) {
        for (m, &w) in out.iter_mut().zip(self.omegas()) {
            *m = self.margin(self.fly(p, w));
        }
    }

    /// [`Self::margins_after`] with no-fly zones as well (SPEC §13): how far the better
    /// hard-turn circle from the end of each maneuver stays inside the walls and out
    /// of every one of `zones`, m, and −∞ where the maneuver's own arc enters a zone.
    /// ≥ 0 where the UAV could circle for ever clear of them: the rule
    /// `zone_route_search` keeps with an instant bank.
    pub fn margins_after_around(&self, p: Pose, zones: &[Zone], out: &mut [f64]) {
        let circles: Vec<Circle> = zones.iter().map(Zone::circle).collect();
        for (m, &w) in out.iter_mut().zip(self.omegas()) {
            if zones
                .iter()
                .any(|z| z.arc_enters((p.x, p.z, p.psi), self.v0, w, self.dt))
            {
                *m = f64::NEG_INFINITY;
                continue;
            }
            let e = self.fly(p, w);
            let (s, c) = e.psi.sin_cos();
            *m = self
                .circles()
                .iter()
                .map(|&(k, r)| {
                    let centre = (e.x - k * r * s, e.z - k * r * c);
                    circle_clearance(self.half, e, k, r).min(ring_clearance(centre, r, &circles))
                })
                .fold(f64::NEG_INFINITY, f64::max);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::flight::{rk4, FlightState};
    use std::f64::consts::{FRAC_PI_2, PI};

    /// 60 km area, 200 m/s, 1 s decisions; straight, ±0.1 rad/s (2 km circles) and a
    /// gentle left turn.
    fn walls() -> WallLookahead {
        WallLookahead::new(30_000.0, 200.0, 1.0, &[0.0, 0.1, -0.1, 0.05])
    }

    #[test]
    fn the_circles_are_the_fastest_turn_of_each_side() {
        assert_eq!(walls().circles(), &[(1.0, 2000.0), (-1.0, 2000.0)]);
        let left_only = WallLookahead::new(30_000.0, 200.0, 1.0, &[0.0, 0.05]);
        assert_eq!(left_only.circles(), &[(1.0, 4000.0)]);
    }

    /// At the centre both circles are one radius off it, so the margin is half − 2r;
    /// 100 m from the North wall heading West (ψ = π/2) the left circle (to the South)
    /// stays 100 m inside, and heading East the right one does.
    #[test]
    fn the_margin_is_the_better_circles_clearance() {
        let w = walls();
        let at = |x, z, psi| w.margin(Pose { x, z, psi });
        assert!((at(0.0, 0.0, 0.0) - (30_000.0 - 4000.0)).abs() < 1e-9);
        assert!((at(29_900.0, 0.0, FRAC_PI_2) - 100.0).abs() < 1e-9);
        assert!((at(29_900.0, 0.0, -FRAC_PI_2) - 100.0).abs() < 1e-9);
        // Heading straight at the wall: both circles are centred 100 m from it, so
        // they reach 1900 m beyond it.
        assert!((at(29_900.0, 0.0, 0.0) + 1900.0).abs() < 1e-9);
    }

    /// One decision of a turn is an arc: straight flight moves v·dt along ψ, a full
    /// half-turn at ω = π/dt moves one diameter sideways; and for every maneuver of
    /// the default library it is where RK4 on eq. 3 flies the UAV.
    #[test]
    fn one_decision_is_the_closed_form_arc() {
        let w = walls();
        let p = Pose {
            x: 0.0,
            z: 0.0,
            psi: 0.0,
        };
        let s = w.fly(p, 0.0);
        assert!((s.x - 200.0).abs() < 1e-9 && s.z.abs() < 1e-9);
        let half_turn = w.fly(p, PI);
        let diameter = 2.0 * 200.0 / PI;
        assert!(half_turn.x.abs() < 1e-9, "{half_turn:?}");
        assert!(
            (half_turn.z + diameter).abs() < 1e-9,
            "left of North is West"
        );
        let lib = ManeuverLibrary::from_config(&crate::config::ManeuverConfig::default(), 9.81);
        let w = WallLookahead::of(&lib, 30_000.0, 200.0, 1.0).unwrap();
        let start = FlightState {
            x: 1000.0,
            y: 0.0,
            z: -2000.0,
            v: 200.0,
            theta: 0.0,
            psi: 0.7,
        };
        for (m, &omega) in lib.maneuvers.iter().zip(w.omegas()) {
            let s = rk4(&start, &m.controls, 9.81, 1.0, 200).unwrap();
            let p = w.fly(
                Pose {
                    x: 1000.0,
                    z: -2000.0,
                    psi: 0.7,
                },
                omega,
            );
            let err = (p.x - s.x).hypot(p.z - s.z) + (p.psi - s.psi).abs();
            assert!(err < 1e-6, "{}: {p:?} vs {s:?}", m.name);
        }
    }

    /// Against brute force on 500 random poses among three random zones (one just ahead): a maneuver
    /// whose arc (sampled every 2 m) enters a zone is −∞; any other's margin, where ≥ 0,
    /// is the better hard-turn circle's clearance of the walls and zones (its disk
    /// sampled on five rings of 720 points), and where < 0 every circle's disk comes
    /// within 2 m of a zone or a wall. Without zones
    /// it is [`WallLookahead::margins_after`].
    #[test]
    fn the_margins_around_zones_match_a_brute_force_over_the_arc_and_the_circles() {
        use rand::{Rng, SeedableRng};
        let w = walls();
        let (v0, dt) = w.v0_dt();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut entered, mut safe) = (0, 0);
        for _ in 0..500 {
            let p = Pose {
                x: rng.gen_range(-29_000.0..29_000.0),
                z: rng.gen_range(-29_000.0..29_000.0),
                psi: rng.gen_range(0.0..2.0 * PI),
            };
            // Zones near the pose, none holding it; the first one just ahead.
            let zones: Vec<Zone> = (0..3)
                .map(|j| loop {
                    let radius = rng.gen_range(500.0..4000.0);
                    let (ahead, side) = if j == 0 {
                        (
                            radius + rng.gen_range(0.0..300.0),
                            rng.gen_range(-radius..radius),
                        )
                    } else {
                        (
                            rng.gen_range(-8000.0..8000.0),
                            rng.gen_range(-8000.0..8000.0),
                        )
                    };
                    let (s, c) = p.psi.sin_cos();
                    let z = Zone {
                        north: p.x + ahead * c + side * s,
                        east: p.z - ahead * s + side * c,
                        radius,
                    };
                    if z.edge_distance(p.x, p.z) > 0.0 {
                        break z;
                    }
                })
                .collect();
            let mut m = [0.0; 4];
            w.margins_after_around(p, &zones, &mut m);
            for (&omega, &got) in w.omegas().iter().zip(&m) {
                let inside = (0..=100).any(|k| {
                    let q = WallLookahead::new(w.half, v0, dt * k as f64 / 100.0, &[omega])
                        .fly(p, omega);
                    zones.iter().any(|z| z.edge_distance(q.x, q.z) < -1e-6)
                });
                if got == f64::NEG_INFINITY {
                    entered += 1;
                    // Exact where sampling may miss a graze: within a metre.
                    let near = (0..=1000).any(|k| {
                        let q = WallLookahead::new(w.half, v0, dt * k as f64 / 1000.0, &[omega])
                            .fly(p, omega);
                        zones.iter().any(|z| z.edge_distance(q.x, q.z) < 1.0)
                    });
                    assert!(near, "{p:?} ω {omega}: −∞ but the arc stays clear");
                    continue;
                }
                assert!(
                    !inside,
                    "{p:?} ω {omega}: the arc enters a zone, margin {got}"
                );
                let e = w.fly(p, omega);
                // The circle counts as its disk (a zone inside the ring is not clear of
                // it): walls sampled on the ring, zones on five rings filling the disk.
                let brute = w
                    .circles()
                    .iter()
                    .map(|&(side, r)| {
                        let (s, c) = e.psi.sin_cos();
                        let (cx, cz) = (e.x - side * r * s, e.z - side * r * c);
                        let mut worst = f64::INFINITY;
                        for j in 1..=5 {
                            let rj = r * j as f64 / 5.0;
                            for k in 0..720 {
                                let a = 2.0 * PI * k as f64 / 720.0;
                                let (x, z) = (cx + rj * a.cos(), cz + rj * a.sin());
                                if j == 5 {
                                    worst = worst.min(w.half - x.abs().max(z.abs()));
                                }
                                for zn in &zones {
                                    worst = worst.min(zn.edge_distance(x, z));
                                }
                            }
                        }
                        worst
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                if got >= 0.0 {
                    assert!(
                        (got - brute).abs() < 2.0,
                        "{p:?} ω {omega}: {got} vs {brute}"
                    );
                } else {
                    assert!(
                        brute < 2.0,
                        "{p:?} ω {omega}: {got} but a circle is clear by {brute}"
                    );
                }
                safe += usize::from(got >= 0.0);
            }
            let mut plain = [0.0; 4];
            w.margins_after(p, &mut plain);
            let mut none = [0.0; 4];
            w.margins_after_around(p, &[], &mut none);
            assert_eq!(plain, none);
        }
        assert!(
            entered > 200 && safe > 200,
            "{entered} entering, {safe} safe"
        );
    }
}
