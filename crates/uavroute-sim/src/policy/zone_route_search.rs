//! `zone_route_search`: the route search around the no-fly zones (SPEC §13.1–13.2),
//! the planner that sees the route, the zones and the walls together.
//!
//! It is `dubins_route_search` — every maneuver flown one decision ahead, exactly, and
//! the one that leaves the least way to go taken: a rollout on the disk planner's cost
//! to go — with that cost made zone-aware and the walls' circle rule extended to the
//! zones:
//! - **Safety.** A maneuver counts only if its arc enters no observed zone and from its
//!   end pose one hard-turn circle lies inside the walls *and* clear of every observed
//!   zone: there the UAV could circle for ever. In calm air with an instant bank the
//!   circle being flown stays such a circle (for the zones it sees), so once one
//!   maneuver counts one always will; when none does it takes the largest margin.
//! - **Cost to go.** Where the line to the goal passes clear of the zones inflated by
//!   [`ZoneWay::MARGIN_M`], the disk planner's: the Dubins path to a
//!   crossing of the current waypoint's disk, then the way into the next one. Where an
//!   inflated zone blocks it, the shortest path around the inflated zones
//!   ([`ZoneWay`], the tangent graph), its first segment replaced by the
//!   turn-then-straight path from the UAV's pose to that segment's end (so the heading
//!   counts), less the capture radius. The leg after each crossing is costed the same
//!   way, so the crossing is chosen for a next leg that goes around the zones.
//!
//! - **Roll dynamics.** With `scenario.roll` the safety is the rolling wall shield's
//!   margins ([`RollingWallLookahead::margins_around`]) with the zones as walls too: the
//!   command in flight for its delay, the decision, the roll-in to either hard turn and
//!   the circle it settles on, path and circle out of the walls and zones, flown by the
//!   slowest aircraft of the ranges; the way to go is taken from where that flight
//!   ends. With the instant-bank rule instead it skirts zones it cannot clear on the
//!   roll-in (97.1–97.5 % of the routes against `zone_gap_route`'s 98.3–98.8 % on 1000
//!   routes of seeds 901–903 with the F-16's roll model).
//!
//! Information: what the observation holds (the current and the next waypoint, the
//! observed zones, the bank with roll dynamics, and with the `area` encoding, which it
//! needs, the UAV's position) and the command it gave last; it plans in calm air.
//! Frames: the current waypoint at the origin, (North, East) m, as the route planners'.

use crate::config::ConfigError;
use crate::policy::route_search::{least_safe, RouteFrame, RouteSearchPolicy};
use crate::policy::zone_avoidance::zones_in;
use crate::policy::Policy;
use crate::sim::dubins::{shortest_length, Pose};
use crate::sim::mission::Zone;
use crate::sim::observation::Observations;
use crate::sim::roll::BankedPose;
use crate::sim::rolling_walls::RollingWallLookahead;
use crate::sim::task::Task;
use crate::sim::zone_paths::{Circle, ZoneWay};

/// `zone_route_search` (see the module's doc).
pub struct ZoneRouteSearchPolicy {
    search: RouteSearchPolicy,
    zones_at: usize,
    n_zones: usize,
    /// With roll dynamics: the rolling lookahead, where the bank sits in a raw row, and
    /// per env the bank command in flight (the previous decision's).
    rolling: Option<(RollingWallLookahead, usize)>,
    commands: Vec<f64>,
    /// Per env: the shortlisted crossings with the zone-aware cost of the leg after
    /// each, the decision they were chosen at, and `waypoints_left` then.
    shortlists: Vec<Option<Shortlist>>,
}

#[derive(Debug, Clone)]
struct Shortlist {
    crossings: Vec<(Pose, f64)>,
    made_at: u32,
    left: f32,
}

impl ZoneRouteSearchPolicy {
    /// Fails where `dubins_route_search` does, and without zones.
    pub fn new(task: &Task) -> Result<ZoneRouteSearchPolicy, ConfigError> {
        let Some(z) = task.scenario.zones else {
            return Err(ConfigError(
                "zone_route_search needs no-fly zones: set scenario.zones.enabled=true (e.g. --config configs/route_zones.yaml)".into(),
            ));
        };
        Ok(ZoneRouteSearchPolicy {
            search: RouteSearchPolicy::new(task)?,
            zones_at: task.observer.zones_at(),
            n_zones: z.observed,
            rolling: RollingWallLookahead::of(task).map(|r| (r, task.observer.bank_at())),
            commands: vec![],
            shortlists: vec![],
        })
    }

    fn surroundings(&self, uav: Pose, o: &[f32]) -> ZoneWay {
        let zones = zones_in(o, self.zones_at, self.n_zones)
            .into_iter()
            .map(|c| Circle {
                x: c.x + uav.x,
                z: c.z + uav.z,
                r: c.r,
            })
            .collect();
        ZoneWay {
            zones,
            margin: ZoneWay::MARGIN_M,
            r: self.search.radius,
        }
    }

    /// The crossings of the grid with the least way to go from `uav` through them and
    /// on into the next waypoint's disk around the zones, each with that last leg's cost.
    fn shortlist(&self, uav: Pose, next: (f64, f64), s: &ZoneWay) -> Vec<(Pose, f64)> {
        let (cap, r) = (self.search.capture, self.search.radius);
        let grid = self.search.grid.crossings((0.0, 0.0));
        let mut keyed: Vec<(f64, Pose, f64)> = Vec::with_capacity(grid.len());
        let mut way = None;
        let mut at = None;
        for c in grid {
            // The grid lists each point's headings together: one path per point.
            if at != Some((c.x, c.z)) {
                at = Some((c.x, c.z));
                way = s.around((c.x, c.z), next);
            }
            let after = s.leg(c, next, cap, way);
            keyed.push((shortest_length(uav, c, r) + after, c, after));
        }
        let k = RouteSearchPolicy::SHORTLIST.min(keyed.len());
        keyed.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        keyed.truncate(k);
        keyed.into_iter().map(|(_, c, after)| (c, after)).collect()
    }

    /// The way to go from `p` (the current waypoint at the origin), m.
    fn to_go(
        &self,
        p: Pose,
        next: Option<(f64, f64)>,
        crossings: &[(Pose, f64)],
        s: &ZoneWay,
    ) -> f64 {
        let (cap, r) = (self.search.capture, self.search.radius);
        let here = (p.x, p.z);
        let Some(n) = next else {
            return s.leg(p, (0.0, 0.0), cap, s.around(here, (0.0, 0.0)));
        };
        if p.x.hypot(p.z) <= cap {
            return s.leg(p, n, cap, s.around(here, n));
        }
        match s.around(here, (0.0, 0.0)) {
            None => crossings
                .iter()
                .map(|&(c, after)| shortest_length(p, c, r) + after)
                .fold(f64::INFINITY, f64::min),
            way => {
                let now = s.leg(p, (0.0, 0.0), cap, way);
                // Entering the disk on the path's last line, towards the centre.
                let entry = match way {
                    Some(Some(w)) => w.last_from,
                    _ => here,
                };
                let (dx, dz) = (-entry.0, -entry.1);
                let d = dx.hypot(dz).max(1e-9);
                let e = Pose {
                    x: cap * entry.0 / d,
                    z: cap * entry.1 / d,
                    psi: (-dz).atan2(dx),
                };
                now + s.leg(e, n, cap, s.around((e.x, e.z), n))
            }
        }
    }

    /// The maneuver for a UAV at `uav`: the least way to go among the maneuvers that
    /// keep a safe circle (inside the walls, clear of the zones), else the largest
    /// margin (the first of equals).
    fn choose(
        &self,
        uav: Pose,
        next: Option<(f64, f64)>,
        offset: (f64, f64),
        crossings: &[(Pose, f64)],
        s: &ZoneWay,
        attitude: (f64, f64),
    ) -> usize {
        let scored = match &self.rolling {
            Some((r, _)) => self.score_rolling(r, uav, next, offset, crossings, s, attitude),
            None => self.score_instant(uav, next, offset, crossings, s),
        };
        least_safe(&scored)
    }

    /// (margin, way to go) of each maneuver with roll dynamics: the rolling lookahead's
    /// margins with the zones as walls too (the command in flight for its delay, the
    /// decision, the roll-in to either hard turn and its circle: path and circle out of
    /// the walls and zones), the way to go from where that flight ends.
    #[allow(clippy::too_many_arguments)]
    fn score_rolling(
        &self,
        r: &RollingWallLookahead,
        uav: Pose,
        next: Option<(f64, f64)>,
        offset: (f64, f64),
        crossings: &[(Pose, f64)],
        s: &ZoneWay,
        (bank, command): (f64, f64),
    ) -> Vec<(f64, f64)> {
        let here = BankedPose {
            x: uav.x + offset.0,
            z: uav.z + offset.1,
            psi: uav.psi,
            bank,
        };
        let zones: Vec<Circle> = s
            .zones
            .iter()
            .map(|c| Circle {
                x: c.x + offset.0,
                z: c.z + offset.1,
                r: c.r,
            })
            .collect();
        let mut margins = vec![0.0; r.banks().len()];
        r.margins_around(here, command, &zones, &mut margins);
        r.banks()
            .iter()
            .zip(margins)
            .map(|(&cmd, m)| {
                let mut e = here;
                r.fly_decision(&mut e, command, cmd);
                let p = Pose {
                    x: e.x - offset.0,
                    z: e.z - offset.1,
                    psi: e.psi,
                };
                (m, self.to_go(p, next, crossings, s))
            })
            .collect()
    }

    /// (margin, way to go) of each maneuver with an instant bank: the walls' and zones'
    /// margin one decision ahead ([`crate::sim::walls::WallLookahead::margins_after_around`]: −∞ when the
    /// arc enters a zone), the way to go from the arc's end.
    fn score_instant(
        &self,
        uav: Pose,
        next: Option<(f64, f64)>,
        offset: (f64, f64),
        crossings: &[(Pose, f64)],
        s: &ZoneWay,
    ) -> Vec<(f64, f64)> {
        let walls = &self.search.walls;
        let zones: Vec<Zone> = s
            .zones
            .iter()
            .map(|c| Zone {
                north: c.x + offset.0,
                east: c.z + offset.1,
                radius: c.r,
            })
            .collect();
        let abs = Pose {
            x: uav.x + offset.0,
            z: uav.z + offset.1,
            psi: uav.psi,
        };
        let mut margins = vec![0.0; walls.omegas().len()];
        walls.margins_after_around(abs, &zones, &mut margins);
        walls
            .omegas()
            .iter()
            .zip(margins)
            .map(|(&w, m)| (m, self.to_go(walls.fly(uav, w), next, crossings, s)))
            .collect()
    }

    fn act_one(&mut self, i: usize, k: u32, o: &[f32]) -> usize {
        let RouteFrame {
            uav,
            next,
            offset,
            left,
        } = self.search.frame(o);
        let s = self.surroundings(uav, o);
        let stale = self.shortlists[i].as_ref().is_none_or(|l| {
            l.left != left || k.saturating_sub(l.made_at) >= RouteSearchPolicy::REFRESH
        });
        if stale {
            let crossings = next.map_or(vec![], |n| self.shortlist(uav, n, &s));
            self.shortlists[i] = Some(Shortlist {
                crossings,
                made_at: k,
                left,
            });
        }
        let crossings = &self.shortlists[i].as_ref().expect("made above").crossings;
        let bank = self
            .rolling
            .as_ref()
            .map_or(0.0, |&(_, at)| f64::from(o[at]));
        let a = self.choose(uav, next, offset, crossings, &s, (bank, self.commands[i]));
        if let Some((r, _)) = &self.rolling {
            self.commands[i] = r.banks()[a];
        }
        a
    }
}

impl Policy for ZoneRouteSearchPolicy {
    fn begin_episode(&mut self, env: usize) {
        if let Some(s) = self.shortlists.get_mut(env) {
            *s = None;
        }
        if let Some(c) = self.commands.get_mut(env) {
            *c = 0.0;
        }
    }

    fn act(&mut self, obs: &Observations, actions: &mut [usize]) -> anyhow::Result<()> {
        self.shortlists.resize(obs.n, None);
        self.commands.resize(obs.n, 0.0);
        for (i, a) in actions.iter_mut().enumerate() {
            *a = self.act_one(i, obs.steps[i], obs.raw_row(i));
        }
        Ok(())
    }

    fn name(&self) -> String {
        "zone_route_search".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Encoding};
    use crate::evaluate::mission_reference::lost_on_the_way;
    use crate::evaluate::rollout;
    use crate::policy::ZoneGapRoutePolicy;
    use crate::seeding::Domain;
    use crate::sim::task::{episode_starts, Outcome};
    use rand::{Rng, SeedableRng};
    use std::f64::consts::TAU;

    fn route_zones_task() -> Task {
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.scenario.zones.enabled = true;
        c.observation.encoding = Encoding::Area;
        c.validate().unwrap();
        Task::from_config(&c)
    }

    /// True when the circle of `side` flown from `p` (the area's frame) stays inside
    /// the walls and out of every zone, checked on 720 points of it (1 m slack).
    fn circle_is_safe(t: &Task, p: Pose, side: f64, zones: &[Circle]) -> bool {
        let (s, c) = p.psi.sin_cos();
        let r = t.turn_radius;
        let (cx, cz) = (p.x - side * r * s, p.z - side * r * c);
        (0..720).all(|k| {
            let a = TAU * k as f64 / 720.0;
            let (x, z) = (cx + r * a.cos(), cz + r * a.sin());
            x.abs().max(z.abs()) <= t.half + 1.0
                && zones.iter().all(|q| (x - q.x).hypot(z - q.z) >= q.r - 1.0)
        })
    }

    /// From any pose with a circle inside the walls and clear of the zones, the chosen
    /// maneuver flies through no zone (its arc checked every 2 m) and ends where such
    /// a circle still exists: the search never enters a zone or a wall it could avoid.
    #[test]
    fn a_pose_with_a_safe_circle_keeps_one() {
        let t = route_zones_task();
        let p = ZoneRouteSearchPolicy::new(&t).unwrap();
        let walls = &p.search.walls;
        let fine =
            crate::sim::walls::WallLookahead::new(t.half, t.v0, t.dt / 100.0, walls.omegas());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let (mut checked, mut detours) = (0, 0);
        while checked < 1000 {
            let at = |rng: &mut rand_chacha::ChaCha8Rng| rng.gen_range(-t.half..t.half);
            let abs = Pose {
                x: at(&mut rng),
                z: at(&mut rng),
                psi: rng.gen_range(0.0..TAU),
            };
            // Zones near the UAV, so that they matter.
            let zones: Vec<Circle> = (0..3)
                .map(|_| {
                    let (d, a) = (rng.gen_range(2_000.0..9_000.0), rng.gen_range(0.0..TAU));
                    Circle {
                        x: abs.x + d * a.cos(),
                        z: abs.z + d * a.sin(),
                        r: rng.gen_range(1_000.0..4_000.0),
                    }
                })
                .collect();
            if ![1.0, -1.0]
                .iter()
                .any(|&k| circle_is_safe(&t, abs, k, &zones))
            {
                continue;
            }
            let w = (at(&mut rng), at(&mut rng));
            if zones
                .iter()
                .any(|c| (w.0 - c.x).hypot(w.1 - c.z) < c.r + 1_000.0)
            {
                continue;
            }
            let shift = |c: &Circle| Circle {
                x: c.x - w.0,
                z: c.z - w.1,
                r: c.r,
            };
            let s = ZoneWay {
                zones: zones.iter().map(shift).collect(),
                margin: ZoneWay::MARGIN_M,
                r: t.turn_radius,
            };
            let uav = Pose {
                x: abs.x - w.0,
                z: abs.z - w.1,
                psi: abs.psi,
            };
            let next = rng
                .gen_bool(0.7)
                .then(|| (at(&mut rng) - w.0, at(&mut rng) - w.1));
            let crossings = next.map_or(vec![], |n| p.shortlist(uav, n, &s));
            let a = p.choose(uav, next, w, &crossings, &s, (0.0, 0.0));
            let omega = walls.omegas()[a];
            let mut q = abs;
            for _ in 0..100 {
                q = fine.fly(q, omega);
                assert!(
                    zones.iter().all(|c| (q.x - c.x).hypot(q.z - c.z) >= c.r),
                    "{abs:?} -> {a} enters a zone"
                );
            }
            assert!(
                [1.0, -1.0]
                    .iter()
                    .any(|&k| circle_is_safe(&t, q, k, &zones)),
                "{abs:?} -> {a}: no safe circle after it"
            );
            detours += s.around((uav.x, uav.z), (0.0, 0.0)).is_some() as usize;
            checked += 1;
        }
        assert!(detours > 100, "{detours} states with a zone on the line");
    }

    /// On 300 routes with zones it completes every route that is not proven lost
    /// (every maneuver sequence enters a zone or leaves the area within 25 decisions),
    /// and every route `zone_gap_route` completes.
    #[test]
    fn it_completes_every_route_not_proven_lost() {
        let t = route_zones_task();
        let starts = episode_starts(&t, 11, Domain::Eval, 300);
        let fly = |p: &mut dyn Policy| {
            let r = rollout::run(&t, p, starts.clone(), 32, &[]).unwrap();
            let mut won = vec![false; starts.len()];
            for e in r.ends.iter().filter(|e| e.outcome == Outcome::Success) {
                won[e.episode] = true;
            }
            won
        };
        let search = fly(&mut ZoneRouteSearchPolicy::new(&t).unwrap());
        let gap = fly(&mut ZoneGapRoutePolicy::new(&t).unwrap());
        let mut lost = 0;
        for (i, s) in starts.iter().enumerate() {
            if !search[i] {
                assert_eq!(
                    lost_on_the_way(&t, s, 25, 10_000_000),
                    Some(true),
                    "route {i}"
                );
                lost += 1;
            }
            assert!(search[i] || !gap[i], "route {i}");
        }
        assert!(lost < 10, "{lost} lost");
    }

    /// With roll dynamics (one aircraft: the ranges a point, so the lookahead flies the
    /// aircraft flown) the rolling margins keep the invariant: on 300 routes, every
    /// route whose start has a maneuver with a margin ≥ 0 (path and circle clear of the
    /// walls and every zone) ends neither in a zone nor outside the area.
    #[test]
    fn with_roll_dynamics_a_safe_start_never_ends_in_a_zone_or_a_wall() {
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.scenario.zones.enabled = true;
        c.observation.encoding = Encoding::Area;
        c.scenario.roll.enabled = true;
        c.scenario.roll.tau_s = [0.16, 0.16];
        c.scenario.roll.max_rate_deg_s = [85.0, 85.0];
        c.scenario.roll.delay_s = [0.34, 0.34];
        c.validate().unwrap();
        let t = Task::from_config(&c);
        let starts = episode_starts(&t, 12, Domain::Eval, 300);
        let mut p = ZoneRouteSearchPolicy::new(&t).unwrap();
        let r = rollout::run(&t, &mut p, starts.clone(), 32, &[]).unwrap();
        let look = RollingWallLookahead::of(&t).unwrap();
        let (mut safe, mut won) = (0, 0);
        for e in &r.ends {
            let s = &starts[e.episode];
            let zones: Vec<Circle> = s.cond.mission.zones().iter().map(Zone::circle).collect();
            let mut m = vec![0.0; look.banks().len()];
            let here = BankedPose {
                x: s.x,
                z: s.z,
                psi: s.psi,
                bank: 0.0,
            };
            look.margins_around(here, 0.0, &zones, &mut m);
            if m.iter().any(|&v| v >= 0.0) {
                safe += 1;
                assert!(
                    !matches!(e.outcome, Outcome::EnteredZone | Outcome::LeftArea),
                    "route {}: {:?}",
                    e.episode,
                    e.outcome
                );
            }
            won += (e.outcome == Outcome::Success) as usize;
        }
        assert!(
            safe > 280 && won > 290,
            "{safe} safe starts, {won} completed"
        );
    }

    /// The strongest first: listed first on routes with zones, with roll dynamics too
    /// (where it flies the rolling margins), absent without the `area` encoding.
    #[test]
    fn it_is_listed_first_on_routes_with_zones() {
        use crate::policy::applicable_baselines;
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.scenario.zones.enabled = true;
        c.observation.encoding = Encoding::Area;
        let first_two = |c: &Config| applicable_baselines(&Task::from_config(c))[..2].to_vec();
        assert_eq!(first_two(&c), ["zone_route_search", "zone_gap_route"]);
        c.scenario.roll.enabled = true;
        assert_eq!(first_two(&c), ["zone_route_search", "zone_gap_route"]);
        c.observation.encoding = Encoding::Relative;
        let listed = applicable_baselines(&Task::from_config(&c));
        assert!(!listed.contains(&"zone_route_search"), "{listed:?}");
    }

    /// It needs zones (and what `dubins_route_search` needs), and says which key to set.
    #[test]
    fn it_refuses_a_route_without_zones() {
        let mut c = Config::default();
        c.scenario.route.enabled = true;
        c.observation.encoding = Encoding::Area;
        let e = ZoneRouteSearchPolicy::new(&Task::from_config(&c))
            .err()
            .unwrap();
        assert!(e.0.contains("scenario.zones.enabled"), "{}", e.0);
    }
}
