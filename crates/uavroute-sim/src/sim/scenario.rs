//! Scenarios beyond the paper (SPEC §10, §12, §13): a required approach heading, a
//! constant wind, roll dynamics, routes and no-fly zones. All are config data
//! (`scenario:`), off by default and combinable; what they draw per episode travels
//! with the episode's start ([`Conditions`]), so evaluation lists, checkpoints and
//! Python resets carry it.

use crate::config::ScenarioConfig;
use crate::sim::angles::wrap_pi;
use crate::sim::dubins::Pose;
use crate::sim::mission::{Mission, Route, Zones};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Required arrival heading (SPEC §10.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// Fixed ψ_f (rad), or `None` for a uniform draw per episode.
    pub heading: Option<f64>,
    /// Accepted |wrap(ψ − ψ_f)|, rad.
    pub tolerance: f64,
}

/// Constant horizontal wind (SPEC §10.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    /// Upper bound of the per-episode speed draw, m/s.
    pub max_speed: f64,
    /// Fixed speed, m/s, instead of the draw.
    pub speed: Option<f64>,
    /// Fixed direction the wind blows towards (rad, heading convention).
    pub direction: Option<f64>,
    /// Whether the critic's encoding contains the wind.
    pub observed: bool,
}

/// Roll dynamics (SPEC §12.1): ranges of the per-episode draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roll {
    /// Lag time constant τ, s.
    pub tau: [f64; 2],
    /// Roll-rate limit, rad/s.
    pub max_rate: [f64; 2],
    /// Command delay, s.
    pub delay: [f64; 2],
    /// Whether the critic's encoding contains the bank and the roll rate.
    pub observed: bool,
    /// Integration substep while the bank moves, s.
    pub step: f64,
}

impl Roll {
    /// The aircraft at the centre of every configured range: what a start made by hand
    /// flies.
    pub fn centre(&self) -> crate::sim::roll::RollModel {
        let mid = |[lo, hi]: [f64; 2]| 0.5 * (lo + hi);
        crate::sim::roll::RollModel {
            tau: mid(self.tau),
            max_rate: mid(self.max_rate),
            delay: mid(self.delay),
        }
    }

    /// The slowest aircraft the ranges allow: the longest delay and lag and the lowest
    /// rate limit, whose roll-in bulges furthest (what the rolling wall shield flies).
    pub fn slowest(&self) -> crate::sim::roll::RollModel {
        crate::sim::roll::RollModel {
            tau: self.tau[1],
            max_rate: self.max_rate[0],
            delay: self.delay[1],
        }
    }
}

/// The scenarios a task runs with.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Scenario {
    pub approach: Option<Approach>,
    pub wind: Option<Wind>,
    pub roll: Option<Roll>,
    pub route: Option<Route>,
    pub zones: Option<Zones>,
}

/// What one episode draws beyond its start pose: ψ_f, the wind, the roll parameters,
/// the route and the zones. All zero when the scenarios are off.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Conditions {
    /// Required arrival heading ψ_f, rad.
    #[serde(default)]
    pub psi_f: f64,
    /// Wind speed W, m/s.
    #[serde(default)]
    pub wind_speed: f64,
    /// Direction ψ_W the wind blows towards, rad (heading convention).
    #[serde(default)]
    pub wind_dir: f64,
    /// Roll dynamics of the episode: lag τ (s), rate limit (rad/s), delay (s).
    #[serde(default)]
    pub roll_tau: f64,
    #[serde(default)]
    pub roll_rate: f64,
    #[serde(default)]
    pub roll_delay: f64,
    /// Waypoints and no-fly zones (SPEC §13).
    #[serde(default, skip_serializing_if = "Mission::is_empty")]
    pub mission: Mission,
}

impl Conditions {
    /// The episode's roll model (meaningful with the roll scenario on).
    pub fn roll_model(&self) -> crate::sim::roll::RollModel {
        crate::sim::roll::RollModel {
            tau: self.roll_tau,
            max_rate: self.roll_rate,
            delay: self.roll_delay,
        }
    }

    /// Ground velocity of the wind (North, East), m/s: `W·(cos ψ_W, −sin ψ_W)`, the
    /// heading convention of eq. 3.
    pub fn wind_velocity(&self) -> (f64, f64) {
        let (s, c) = self.wind_dir.sin_cos();
        (self.wind_speed * c, -self.wind_speed * s)
    }
}

impl Approach {
    /// Where approach guidance aims: the point of the approach line 0.9·D_min before
    /// the target, heading ψ_f, so a path to it runs its last metres inside the disk
    /// on ψ_f (used by the Dubins follower and the Dubins potential).
    pub fn aim(psi_f: f64, d_min: f64) -> Pose {
        let lead = 0.9 * d_min;
        Pose {
            x: -lead * psi_f.cos(),
            z: lead * psi_f.sin(),
            psi: psi_f,
        }
    }
}

impl Scenario {
    /// The scenarios of a validated config (degrees become radians); `capture` is the
    /// waypoints' capture radius.
    pub fn from_config(cfg: &ScenarioConfig, capture: f64) -> Scenario {
        let a = &cfg.approach;
        let w = &cfg.wind;
        Scenario {
            approach: a.enabled.then(|| Approach {
                heading: a.heading_deg.map(f64::to_radians),
                tolerance: a.tolerance_deg.to_radians(),
            }),
            wind: w.enabled.then(|| Wind {
                max_speed: w.max_speed,
                speed: w.speed,
                direction: w.direction_deg.map(f64::to_radians),
                observed: w.observed,
            }),
            roll: cfg.roll.enabled.then(|| Roll {
                tau: cfg.roll.tau_s,
                max_rate: cfg.roll.max_rate_deg_s.map(f64::to_radians),
                delay: cfg.roll.delay_s,
                observed: cfg.roll.observed,
                step: crate::config::ROLL_STEP_S,
            }),
            route: cfg
                .route
                .enabled
                .then(|| Route::from_config(&cfg.route, capture)),
            zones: cfg.zones.enabled.then(|| Zones::from_config(&cfg.zones)),
        }
    }

    /// Draws an episode's conditions after its start pose: ψ_f first, then wind speed
    /// and direction, each only when the scenario is on and the value is not fixed, so
    /// the paper task's stream is untouched.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> Conditions {
        let mut c = Conditions::default();
        if let Some(a) = self.approach {
            c.psi_f = a.heading.unwrap_or_else(|| rng.gen_range(0.0..TAU));
        }
        if let Some(w) = self.wind {
            c.wind_speed = w.speed.unwrap_or_else(|| rng.gen::<f64>() * w.max_speed);
            c.wind_dir = w.direction.unwrap_or_else(|| rng.gen_range(0.0..TAU));
        }
        if let Some(r) = self.roll {
            let mut draw = |[lo, hi]: [f64; 2]| if lo < hi { rng.gen_range(lo..hi) } else { lo };
            c.roll_tau = draw(r.tau);
            c.roll_rate = draw(r.max_rate);
            c.roll_delay = draw(r.delay);
        }
        c
    }

    /// `c` with roll parameters where it has none (a start made by hand, not drawn:
    /// `Start::at`, `simulate --start`, a Python reset to a given start): the centre of
    /// each configured range. Unchanged without roll dynamics.
    pub fn complete(&self, mut c: Conditions) -> Conditions {
        if let Some(r) = self.roll {
            if c.roll_rate <= 0.0 {
                let m = r.centre();
                (c.roll_tau, c.roll_rate, c.roll_delay) = (m.tau, m.max_rate, m.delay);
            }
        }
        c
    }

    /// The success rule's heading part: true without the approach scenario, else
    /// `|wrap(ψ − ψ_f)| ≤ tol` (wrap-around at 0/2π included).
    pub fn heading_ok(&self, psi: f64, c: &Conditions) -> bool {
        self.approach
            .is_none_or(|a| wrap_pi(psi - c.psi_f).abs() <= a.tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::seeding::{stream_rng, Domain};

    fn approach(tol_deg: f64) -> Scenario {
        let mut c = Config::default().scenario;
        c.approach.enabled = true;
        c.approach.tolerance_deg = tol_deg;
        Scenario::from_config(&c, 1000.0)
    }

    #[test]
    fn the_heading_test_holds_at_the_tolerance_edges_and_wraps_at_0_and_2pi() {
        let s = approach(30.0);
        let tol = 30f64.to_radians();
        let at = |psi_f: f64| Conditions {
            psi_f,
            ..Default::default()
        };
        for psi_f in [0.0, 1.0, TAU - 1e-9, 3.0] {
            let c = at(psi_f);
            assert!(s.heading_ok(psi_f + tol - 1e-9, &c));
            assert!(s.heading_ok(psi_f - tol + 1e-9, &c));
            assert!(!s.heading_ok(psi_f + tol + 1e-6, &c));
            assert!(!s.heading_ok(psi_f - tol - 1e-6, &c));
            // The same headings one turn away.
            assert!(s.heading_ok(psi_f + tol - 1e-9 + TAU, &c));
            assert!(!s.heading_ok(psi_f - tol - 1e-6 - TAU, &c));
        }
        // ψ_f = 10°, ψ = 350°: 20° apart across North.
        let c = at(10f64.to_radians());
        assert!(s.heading_ok(350f64.to_radians(), &c));
        assert!(!approach(15.0).heading_ok(350f64.to_radians(), &c));
        assert!(
            Scenario::default().heading_ok(2.0, &c),
            "no approach: any heading"
        );
    }

    #[test]
    fn draws_stay_in_range_and_fixed_values_draw_nothing() {
        let mut c = Config::default().scenario;
        c.approach.enabled = true;
        c.wind.enabled = true;
        let s = Scenario::from_config(&c, 1000.0);
        let mut rng = stream_rng(1, Domain::TrainEnvs, 0);
        for _ in 0..2000 {
            let d = s.draw(&mut rng);
            assert!((0.0..TAU).contains(&d.psi_f) && (0.0..TAU).contains(&d.wind_dir));
            assert!((0.0..50.0).contains(&d.wind_speed));
        }
        c.approach.heading_deg = Some(90.0);
        c.wind.speed = Some(20.0);
        c.wind.direction_deg = Some(180.0);
        let s = Scenario::from_config(&c, 1000.0);
        let mut a = stream_rng(1, Domain::TrainEnvs, 0);
        let b = a.clone();
        let d = s.draw(&mut a);
        assert_eq!(a, b, "fixed values consume no randomness");
        assert!((d.psi_f - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let (wx, wz) = d.wind_velocity();
        assert!(
            (wx + 20.0).abs() < 1e-12 && wz.abs() < 1e-9,
            "blowing South"
        );
    }
}
