//! The route-guidance task (SPEC §3–5): starts, termination, success and reward —
//! everything about one episode that does not depend on how many envs fly at once.
//! [`crate::sim::batch`] steps many of them in lockstep.

use crate::config::{
    Config, FilterConfig, Integrator, Potential, RoutePotential, Shaping, ZonePotential,
};
use crate::seeding::{stream_rng, Domain};
use crate::sim::dubins::{shortest_length, Pose};
use crate::sim::maneuvers::ManeuverLibrary;
use crate::sim::mission::{Mission, Zone};
use crate::sim::observation::Observer;
use crate::sim::scenario::{Approach, Conditions, Scenario};
use crate::sim::walls::WallLookahead;
use crate::sim::zone_paths::ZoneWay;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Reached D_min.
    Success,
    /// Left the square flight area (terminal failure).
    LeftArea,
    /// Left the domain of eq. 3 (v ≤ 0 or |θ| ≥ 90°): only custom libraries with climbs
    /// or dives can do this; a terminal failure.
    LeftEnvelope,
    /// `max_steps` decisions without success (a failure, but a time limit for learning).
    Timeout,
    /// Flew into a no-fly zone (SPEC §13.2; a terminal failure).
    EnteredZone,
}

impl Outcome {
    /// All outcomes, in report order.
    /// The zone failure comes last so the older codes keep their numbers.
    pub const ALL: [Outcome; 5] = [
        Outcome::Success,
        Outcome::LeftArea,
        Outcome::LeftEnvelope,
        Outcome::Timeout,
        Outcome::EnteredZone,
    ];

    /// Index in [`Outcome::ALL`]: the code logged in TensorBoard and returned to Python.
    pub fn code(self) -> usize {
        Outcome::ALL
            .iter()
            .position(|&o| o == self)
            .expect("every outcome is listed")
    }

    /// Name used in logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::LeftArea => "left_area",
            Outcome::LeftEnvelope => "left_envelope",
            Outcome::Timeout => "timeout",
            Outcome::EnteredZone => "entered_zone",
        }
    }
}

/// Start of an episode: horizontal position (North, East) and heading, θ = 0, v = v0,
/// and what the scenarios drew for it (ψ_f, wind; zero without scenarios).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Start {
    pub x: f64,
    pub z: f64,
    pub psi: f64,
    #[serde(default, flatten)]
    pub cond: Conditions,
}

impl Start {
    /// A start at North `x`, East `z`, heading ψ, without scenario conditions.
    pub fn at(x: f64, z: f64, psi: f64) -> Start {
        Start {
            x,
            z,
            psi,
            cond: Conditions::default(),
        }
    }
}

/// Everything about the task that the config fixes, precomputed for the hot loop.
#[derive(Debug, Clone)]
pub struct Task {
    pub half: f64,
    pub d_min: f64,
    /// Radius of the disk that ends the episode: D_min, or the waypoints' capture
    /// radius on a route.
    pub goal_radius: f64,
    /// Decisions before a time-out: `env.max_steps`, times N on a route of N
    /// waypoints (SPEC §13.1).
    pub max_steps: u32,
    pub dt: f64,
    pub substeps: u32,
    pub integrator: Integrator,
    pub v0: f64,
    pub g: f64,
    pub shaping: Shaping,
    pub r_success: f64,
    pub r_failure: f64,
    /// `v_max·Ts` of eq. 8.
    pub step_scale: f64,
    /// Cost of every non-terminal decision.
    pub step_cost: f64,
    /// Share of stream (training) starts drawn near the target, and their radius, m.
    pub near_start: (f64, f64),
    /// Share of stream starts drawn in the band along the walls, and its width, m.
    pub edge_start: (f64, f64),
    /// What the shaping's progress is measured in.
    pub potential: Potential,
    /// Hard-turn radius v0/|ω_max|, m (the Dubins potential's curvature bound).
    pub turn_radius: f64,
    /// Raw fields and their encoding (SPEC §4, §10).
    pub observer: Observer,
    /// Approach heading and wind (SPEC §10), when on.
    pub scenario: Scenario,
    pub maneuvers: ManeuverLibrary,
    /// The safety filter's parameters (`crate::filter`).
    pub filter: FilterConfig,
}

impl Task {
    /// Derives the task from a validated config.
    pub fn from_config(cfg: &Config) -> Task {
        let e = &cfg.env;
        let scenario = Scenario::from_config(&cfg.scenario, cfg.capture_radius());
        let maneuvers = ManeuverLibrary::from_config(&cfg.maneuvers, e.g);
        let legs = scenario.route.map_or(1, |r| r.waypoints as u32);
        Task {
            half: e.area_size / 2.0,
            d_min: e.d_min,
            goal_radius: scenario.route.map_or(e.d_min, |r| r.capture),
            max_steps: e.max_steps.saturating_mul(legs),
            dt: e.dt,
            substeps: e.substeps,
            integrator: e.integrator,
            v0: e.v0,
            g: e.g,
            shaping: cfg.reward.shaping,
            r_success: cfg.reward.success,
            r_failure: cfg.reward.failure,
            step_scale: cfg.reward.v_max * e.dt,
            step_cost: cfg.reward.step_cost,
            near_start: (e.near_start_fraction, crate::config::NEAR_START_RADIUS_M),
            edge_start: (e.edge_start_fraction, crate::config::EDGE_START_WIDTH_M),
            potential: cfg.reward.potential,
            turn_radius: e.v0 / maneuvers.max_turn_rate(e.v0),
            observer: Observer::new(
                &cfg.observation,
                e.area_size,
                e.v0,
                &scenario,
                WallLookahead::of(&maneuvers, e.area_size / 2.0, e.v0, e.dt),
            ),
            scenario,
            maneuvers,
            filter: cfg.filter.clone(),
        }
    }

    /// The same task deciding every `dt` s (the same flight time before a time-out):
    /// what the routes-with-zones reference flies its planner in, near continuous time.
    pub fn with_decision_period(&self, dt: f64) -> Task {
        let ratio = self.dt / dt;
        let mut t = self.clone();
        t.dt = dt;
        t.max_steps = (f64::from(self.max_steps) * ratio).round() as u32;
        t.step_scale = self.step_scale / ratio;
        if let Some((_, scale)) = self.observer.maneuver_margins {
            t.observer.maneuver_margins = t.wall_lookahead().map(|w| (w, scale));
        }
        t
    }

    /// One decision of each maneuver and the walls, for a library of at most
    /// [`crate::sim::walls::MAX_MANEUVERS`] level maneuvers (`None` for any other).
    pub fn wall_lookahead(&self) -> Option<WallLookahead> {
        WallLookahead::of(&self.maneuvers, self.half, self.v0, self.dt)
    }

    /// The potential of eq. 8's shaping at a pose relative to the current goal: D_T,
    /// or the shortest Dubins path to the approach line's aim point.
    pub fn to_go(&self, x: f64, z: f64, psi: f64, cond: &Conditions) -> f64 {
        match self.potential {
            Potential::Distance => x.hypot(z),
            Potential::Dubins => shortest_length(
                Pose { x, z, psi },
                Approach::aim(cond.psi_f, self.d_min),
                self.turn_radius,
            ),
        }
    }

    /// Uniform start in the area outside the D_min disk, uniform heading (SPEC §3),
    /// then the scenarios' draws (none for the paper task). On a route the start is
    /// the route's first point ([`crate::sim::mission::Route::draw`]).
    pub fn sample_start(&self, rng: &mut ChaCha8Rng) -> Start {
        if let Some(route) = self.scenario.route {
            let ((x, z), mission) = route.draw(self.half, rng);
            let psi = rng.gen_range(0.0..TAU);
            return self.with_conditions(x, z, psi, mission, rng);
        }
        let (x, z, psi) = loop {
            let x = rng.gen_range(-self.half..self.half);
            let z = rng.gen_range(-self.half..self.half);
            let psi = rng.gen_range(0.0..TAU);
            if x.hypot(z) > self.d_min {
                break (x, z, psi);
            }
        };
        self.with_conditions(x, z, psi, Mission::default(), rng)
    }

    /// Start of a training (stream) episode: with probability `env.near_start_fraction`
    /// near the target, with probability `env.edge_start_fraction` in the band along
    /// the walls, else [`Task::sample_start`]. Draws nothing extra when both shares are
    /// 0, so default streams are unchanged.
    pub fn sample_training_start(&self, rng: &mut ChaCha8Rng) -> Start {
        let ((near, radius), (edge, width)) = (self.near_start, self.edge_start);
        if near == 0.0 && edge == 0.0 {
            return self.sample_start(rng);
        }
        let u = rng.gen::<f64>();
        let (x, z, psi) = if u < near {
            self.near_pose(radius, rng)
        } else if u < near + edge {
            self.edge_pose(width, rng)
        } else {
            return self.sample_start(rng);
        };
        self.with_conditions(x, z, psi, Mission::default(), rng)
    }

    /// A start at (x, z, ψ) with the scenarios' draws after the pose: ψ_f, wind and
    /// roll ([`Scenario::draw`]), then the zones, which must clear the start.
    fn with_conditions(
        &self,
        x: f64,
        z: f64,
        psi: f64,
        mut mission: Mission,
        rng: &mut ChaCha8Rng,
    ) -> Start {
        let mut cond = self.scenario.draw(rng);
        if let Some(zones) = self.scenario.zones {
            zones.draw(self.half, (x, z), self.goal_radius, &mut mission, rng);
        }
        cond.mission = mission;
        Start { x, z, psi, cond }
    }

    /// Uniform over the annulus D_min < D < `radius`, uniform heading.
    fn near_pose(&self, radius: f64, rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
        let (r0, r1) = (self.d_min, radius);
        // Uniform over the annulus area: r² uniform in [r0², r1²].
        let r = (r0 * r0 + rng.gen::<f64>() * (r1 * r1 - r0 * r0)).sqrt();
        let bearing = rng.gen_range(0.0..TAU);
        let psi = rng.gen_range(0.0..TAU);
        (r * bearing.cos(), r * bearing.sin(), psi)
    }

    /// Uniform over the band within `width` of the walls (rejection from the square:
    /// a 3 km band is 23 % of a 50 km area), uniform heading.
    fn edge_pose(&self, width: f64, rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
        let inner = self.half - width;
        loop {
            let x = rng.gen_range(-self.half..self.half);
            let z = rng.gen_range(-self.half..self.half);
            if x.abs().max(z.abs()) > inner {
                return (x, z, rng.gen_range(0.0..TAU));
            }
        }
    }

    /// Success rule (SPEC §3, §10.1, §13.1): `dist` from the target (the last
    /// waypoint) inside the goal disk, and on the required heading when the approach
    /// scenario is on.
    pub fn succeeded(&self, dist: f64, psi: f64, cond: &Conditions) -> bool {
        dist <= self.goal_radius && self.scenario.heading_ok(psi, cond)
    }

    /// Index of the route's last waypoint (0 without a route: the target).
    pub fn last_leg(&self) -> usize {
        self.scenario.route.map_or(0, |r| r.waypoints - 1)
    }

    /// The shaping potential at pose `(x, z, ψ)`, distance `d` from waypoint `leg` of a
    /// mission: `d`; the way around the zones with `scenario.zones.potential = around`;
    /// `zone_route_search`'s way to go into the waypoint's disk with `planner`
    /// ([`crate::config::ZonePotential`]); plus the rest of the route through the
    /// centres with `scenario.route.potential = route`
    /// ([`crate::config::RoutePotential`]).
    pub fn mission_to_go(
        &self,
        (x, z, psi): (f64, f64, f64),
        d: f64,
        cond: &Conditions,
        leg: usize,
    ) -> f64 {
        let goal = self.goal(cond, leg);
        let d = match self.scenario.zones.map(|z| z.potential) {
            Some(ZonePotential::Around) => cond
                .mission
                .around_zones((x, z), goal)
                // Inside a zone the episode has failed: its reward is the failure's.
                .unwrap_or(d),
            Some(ZonePotential::Planner) => self.planner_to_go(Pose { x, z, psi }, goal, cond),
            _ => d,
        };
        match self.scenario.route {
            Some(r) if r.potential == RoutePotential::Route => d + cond.mission.route_after(leg),
            _ => d,
        }
    }

    /// True when the shaping's potential depends on the heading (the Dubins one, the
    /// planner's way around the zones), not only on the position.
    pub fn potential_needs_heading(&self) -> bool {
        self.potential == Potential::Dubins
            || self
                .scenario
                .zones
                .is_some_and(|z| z.potential == ZonePotential::Planner)
    }

    /// [`ZoneWay`]'s way from `p` into the disk around `goal`, the zones inflated by the
    /// planner's margin; where the inflated zones wall the goal off (a pocket), the
    /// turn-then-straight way that ignores them: the planner's 10⁷ m penalty orders
    /// maneuvers, and as a reward it would dwarf every other term.
    fn planner_to_go(&self, p: Pose, goal: (f64, f64), cond: &Conditions) -> f64 {
        let way = ZoneWay {
            zones: cond.mission.zones().iter().map(Zone::circle).collect(),
            margin: ZoneWay::MARGIN_M,
            r: self.turn_radius,
        };
        match way.around((p.x, p.z), goal) {
            Some(None) => way.leg(p, goal, self.goal_radius, None),
            around => way.leg(p, goal, self.goal_radius, around),
        }
    }

    /// The position of the current waypoint `leg` (the target at the origin without
    /// a route).
    pub fn goal(&self, cond: &Conditions, leg: usize) -> (f64, f64) {
        cond.mission.waypoint(leg)
    }

    /// True when a decision ending `dist` from waypoint `leg` captures it and the
    /// route goes on (SPEC §13.1; the last waypoint ends the episode instead).
    pub fn captures(&self, leg: usize, dist: f64) -> bool {
        leg < self.last_leg() && dist <= self.goal_radius
    }

    /// How a decision that ended at `(x, z, ψ)` (North, East, heading) on waypoint
    /// `leg` after `steps` decisions ends the episode, if it does (SPEC §3, §13):
    /// leaving the model's domain, then entering a zone on the way, then success,
    /// then leaving the area, then the time limit.
    pub fn outcome(
        &self,
        in_envelope: bool,
        entered_zone: bool,
        (x, z, psi): (f64, f64, f64),
        leg: usize,
        steps: u32,
        cond: &Conditions,
    ) -> Option<Outcome> {
        if !in_envelope {
            Some(Outcome::LeftEnvelope)
        } else if entered_zone {
            Some(Outcome::EnteredZone)
        } else if leg == self.last_leg() && self.succeeded(x.hypot(z), psi, cond) {
            Some(Outcome::Success)
        } else if x.abs() > self.half || z.abs() > self.half {
            Some(Outcome::LeftArea)
        } else if steps >= self.max_steps {
            Some(Outcome::Timeout)
        } else {
            None
        }
    }

    /// The reward of a decision with `outcome` whose shaping potential went from
    /// `togo_prev` to `togo` (eq. 8–9): the terminal reward, else the shaping (a
    /// time-out keeps the shaping: it is a time limit, not a failure state).
    pub fn reward(&self, outcome: Option<Outcome>, togo_prev: f64, togo: f64) -> f64 {
        match outcome {
            Some(Outcome::Success) => self.r_success,
            Some(Outcome::LeftArea | Outcome::LeftEnvelope | Outcome::EnteredZone) => {
                self.r_failure
            }
            _ => self.shaping_reward(togo_prev, togo),
        }
    }

    /// Reward of one non-terminal step: the shaping of paper eq. 8 (SPEC §5) minus the
    /// step cost.
    pub fn shaping_reward(&self, d_prev: f64, d_next: f64) -> f64 {
        let progress = (d_prev - d_next) / self.step_scale;
        let shaped = match self.shaping {
            Shaping::Paper => (progress + 1.0) / 2.0,
            Shaping::Centered => progress,
        };
        shaped - self.step_cost
    }

    /// Width of the raw observation.
    pub fn raw_dim(&self) -> usize {
        self.observer.raw_dim()
    }

    /// Width of the encoded observation (the critic's input).
    pub fn obs_dim(&self) -> usize {
        self.observer.dim()
    }
}

/// Episode `j`'s start comes from stream `j` of `(seed, domain)`, so the list is the
/// same whatever the batch size and whichever policy runs on it.
pub fn episode_starts(task: &Task, seed: u64, domain: Domain, n: usize) -> Vec<Start> {
    (0..n)
        .map(|j| task.sample_start(&mut stream_rng(seed, domain, j as u64)))
        .collect()
}
