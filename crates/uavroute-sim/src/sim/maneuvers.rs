//! The maneuver library: the action space (paper Table I as corrected by SPEC §2).
//!
//! Table I read literally cannot fly (Ny = 0 dives; γ = 0 at Ny_max pulls up), so the
//! default library is five coordinated level maneuvers: straight, hard right, hard
//! left, slight right, slight left, with the slight turns at half the hard rate.

use crate::config::{ManeuverConfig, ManeuverSpec};
use crate::sim::flight::{level_turn_rate, Controls};

use crate::config::LEVEL_TOL;

/// One action: named constant controls.
#[derive(Debug, Clone, PartialEq)]
pub struct Maneuver {
    pub name: String,
    pub controls: Controls,
    /// Holds θ = 0 and v constant, so the motion is an exact arc (closed form applies).
    pub level: bool,
    /// `−Ny·g·sin γ`: the horizontal turn rate times speed at θ = 0 (eq. 3:
    /// ω = this / v), for every maneuver, level or not.
    pub turn_accel: f64,
}

/// The action space: an ordered list of maneuvers.
#[derive(Debug, Clone, PartialEq)]
pub struct ManeuverLibrary {
    pub maneuvers: Vec<Maneuver>,
}

impl Maneuver {
    fn new(name: &str, controls: Controls, g: f64) -> Maneuver {
        let level = controls.nx.abs() < LEVEL_TOL
            && (controls.ny * controls.gamma.cos() - 1.0).abs() < LEVEL_TOL;
        Maneuver {
            name: name.to_string(),
            controls,
            level,
            // The level turn rate at unit speed is rate × v, constant for the maneuver.
            turn_accel: level_turn_rate(&controls, 1.0, g),
        }
    }
}

impl ManeuverLibrary {
    /// Builds the library from config: the explicit list, or the corrected Table I.
    pub fn from_config(cfg: &ManeuverConfig, g: f64) -> ManeuverLibrary {
        let specs = cfg
            .list
            .clone()
            .unwrap_or_else(|| default_table(cfg.ny_max));
        let maneuvers = specs
            .iter()
            .map(|s| {
                let c = Controls {
                    nx: s.nx,
                    ny: s.ny,
                    gamma: s.gamma_deg.to_radians(),
                };
                Maneuver::new(&s.name, c, g)
            })
            .collect();
        ManeuverLibrary { maneuvers }
    }

    /// Number of actions (the critic's output width).
    pub fn len(&self) -> usize {
        self.maneuvers.len()
    }

    /// Always false for a validated config; here for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.maneuvers.is_empty()
    }

    /// The fastest horizontal turn rate of the library at speed `v`, rad/s: every
    /// maneuver's rate at θ = 0, level or not (validation refuses a library that cannot
    /// turn). Fixes the hard-turn radius of the references and Dubins paths.
    pub fn max_turn_rate(&self, v: f64) -> f64 {
        self.maneuvers
            .iter()
            .map(|m| (m.turn_accel / v).abs())
            .fold(0.0, f64::max)
    }

    /// Action names in order.
    pub fn names(&self) -> Vec<String> {
        self.maneuvers.iter().map(|m| m.name.clone()).collect()
    }
}

/// SPEC §2 table: level, hard right/left at Ny_max, slight right/left at half the rate.
pub fn default_table(ny_max: f64) -> Vec<ManeuverSpec> {
    let hard_gamma = (1.0 / ny_max).acos().to_degrees();
    let k = (ny_max * ny_max - 1.0).sqrt();
    let slight_ny = (1.0 + 0.25 * (ny_max * ny_max - 1.0)).sqrt();
    let slight_gamma = (0.5 * k).atan().to_degrees();
    let spec = |name: &str, ny: f64, gamma_deg: f64| ManeuverSpec {
        name: name.into(),
        nx: 0.0,
        ny,
        gamma_deg,
    };
    vec![
        spec("level", 1.0, 0.0),
        spec("right", ny_max, hard_gamma),
        spec("left", ny_max, -hard_gamma),
        spec("slight_right", slight_ny, slight_gamma),
        spec("slight_left", slight_ny, -slight_gamma),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::flight::{rk4, FlightState};

    fn lib() -> ManeuverLibrary {
        ManeuverLibrary::from_config(&ManeuverConfig::default(), 9.81)
    }

    #[test]
    fn default_table_is_five_level_maneuvers() {
        let l = lib();
        assert_eq!(
            l.names(),
            ["level", "right", "left", "slight_right", "slight_left"]
        );
        assert!(l.maneuvers.iter().all(|m| m.level));
        assert!((l.maneuvers[1].controls.gamma.to_degrees() - 70.528_779).abs() < 1e-5);
    }

    #[test]
    fn slight_turn_has_half_the_hard_rate() {
        let l = lib();
        let m = &l.maneuvers;
        assert!((m[3].turn_accel / m[1].turn_accel - 0.5).abs() < 1e-12);
        assert!((m[4].turn_accel / m[2].turn_accel - 0.5).abs() < 1e-12);
        assert!(
            m[1].turn_accel < 0.0 && m[2].turn_accel > 0.0,
            "right turns lower ψ"
        );
        assert_eq!(m[0].turn_accel, 0.0);
    }

    #[test]
    fn slight_turn_rate_integrates_to_half() {
        let l = lib();
        let s = FlightState {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            v: 200.0,
            theta: 0.0,
            psi: 0.0,
        };
        let hard = rk4(&s, &l.maneuvers[2].controls, 9.81, 10.0, 100).unwrap();
        let slight = rk4(&s, &l.maneuvers[4].controls, 9.81, 10.0, 100).unwrap();
        assert!((slight.psi / hard.psi - 0.5).abs() < 1e-9);
        assert!(slight.theta.abs() < 1e-12);
    }

    #[test]
    fn explicit_list_loads_a_climb_as_non_level() {
        let cfg = ManeuverConfig {
            ny_max: 3.0,
            list: Some(vec![
                ManeuverSpec {
                    name: "level".into(),
                    nx: 0.0,
                    ny: 1.0,
                    gamma_deg: 0.0,
                },
                ManeuverSpec {
                    name: "climb".into(),
                    nx: 0.0,
                    ny: 2.0,
                    gamma_deg: 0.0,
                },
            ]),
        };
        let l = ManeuverLibrary::from_config(&cfg, 9.81);
        assert_eq!(l.len(), 2);
        assert!(l.maneuvers[0].level && !l.maneuvers[1].level);
    }

    #[test]
    fn a_library_written_with_rounded_angles_stays_level() {
        // The default table as a user writes it in YAML: γ to 6 decimals.
        let round = |x: f64| (x * 1e6).round() / 1e6;
        let list = default_table(3.0)
            .into_iter()
            .map(|mut s| {
                s.ny = round(s.ny);
                s.gamma_deg = round(s.gamma_deg);
                s
            })
            .collect();
        let cfg = ManeuverConfig {
            ny_max: 3.0,
            list: Some(list),
        };
        let rounded = ManeuverLibrary::from_config(&cfg, 9.81);
        let exact = lib();
        for (r, e) in rounded.maneuvers.iter().zip(&exact.maneuvers) {
            assert!(r.level, "{} must stay level", r.name);
            assert!((r.turn_accel - e.turn_accel).abs() < 1e-4, "{}", r.name);
        }
    }
}
