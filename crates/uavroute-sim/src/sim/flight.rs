//! Point-mass flight model of paper eq. 3 (SPEC §1).
//!
//! Frame: x North, y Up, z East. Heading ψ is measured from North, positive towards
//! West (counter-clockwise seen from above), so the compass bearing is −ψ and a bank
//! γ > 0 gives dψ/dt < 0: a right turn.

/// Kinematic state `(x, y, z, v, θ, ψ)`: position (m), speed (m/s), flight-path angle
/// θ and heading ψ (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightState {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub v: f64,
    pub theta: f64,
    pub psi: f64,
}

/// Controls `(Nx, Ny, γ)`: tangential and normal load (g) and bank angle (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controls {
    pub nx: f64,
    pub ny: f64,
    pub gamma: f64,
}

/// Why a state lies outside the model's domain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidState {
    #[error("speed v = {0} m/s must be > 0 (eq. 3 divides by v)")]
    NonPositiveSpeed(f64),
    #[error("flight-path angle θ = {0} rad must satisfy |θ| < 90° (eq. 3 divides by cos θ)")]
    Vertical(f64),
    #[error("state has a non-finite component: {0:?}")]
    NonFinite(FlightState),
}

impl FlightState {
    /// Rejects states at the boundary of eq. 3: v ≤ 0, |θ| ≥ 90°, non-finite values.
    pub fn check(&self) -> Result<(), InvalidState> {
        let s = self;
        if ![s.x, s.y, s.z, s.v, s.theta, s.psi]
            .iter()
            .all(|c| c.is_finite())
        {
            return Err(InvalidState::NonFinite(*s));
        }
        if s.v <= 0.0 {
            return Err(InvalidState::NonPositiveSpeed(s.v));
        }
        if s.theta.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(InvalidState::Vertical(s.theta));
        }
        Ok(())
    }

    fn add_scaled(&self, d: &FlightState, h: f64) -> FlightState {
        FlightState {
            x: self.x + h * d.x,
            y: self.y + h * d.y,
            z: self.z + h * d.z,
            v: self.v + h * d.v,
            theta: self.theta + h * d.theta,
            psi: self.psi + h * d.psi,
        }
    }
}

/// Time derivative of the state under constant controls: paper eq. 3.
pub fn derivative(s: &FlightState, c: &Controls, g: f64) -> FlightState {
    let (st, ct) = s.theta.sin_cos();
    let (sp, cp) = s.psi.sin_cos();
    let (sg, cg) = c.gamma.sin_cos();
    FlightState {
        x: s.v * ct * cp,
        y: s.v * st,
        z: -s.v * ct * sp,
        v: (c.nx - st) * g,
        theta: (c.ny * cg - ct) * g / s.v,
        psi: -c.ny * g * sg / (s.v * ct),
    }
}

/// Advances `duration` seconds with `substeps` classic RK4 steps.
pub fn rk4(
    s: &FlightState,
    c: &Controls,
    g: f64,
    duration: f64,
    substeps: u32,
) -> Result<FlightState, InvalidState> {
    s.check()?;
    let h = duration / substeps as f64;
    let mut s = *s;
    for _ in 0..substeps {
        let k1 = derivative(&s, c, g);
        let k2 = derivative(&s.add_scaled(&k1, h / 2.0), c, g);
        let k3 = derivative(&s.add_scaled(&k2, h / 2.0), c, g);
        let k4 = derivative(&s.add_scaled(&k3, h), c, g);
        let d = FlightState {
            x: k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x,
            y: k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y,
            z: k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z,
            v: k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v,
            theta: k1.theta + 2.0 * k2.theta + 2.0 * k3.theta + k4.theta,
            psi: k1.psi + 2.0 * k2.psi + 2.0 * k3.psi + k4.psi,
        };
        s = s.add_scaled(&d, h / 6.0);
        s.check()?;
    }
    Ok(s)
}

/// Turn rate dψ/dt of a level maneuver (θ = 0, Ny·cos γ = 1): `−Ny·g·sin γ / v`.
pub fn level_turn_rate(c: &Controls, v: f64, g: f64) -> f64 {
    -c.ny * g * c.gamma.sin() / v
}

/// Exact motion of a level maneuver over `duration`: a circular arc of rate ω
/// (radius v/|ω|), or a straight line when ω = 0. Speed, θ = 0 and altitude hold.
pub fn level_arc(s: &FlightState, omega: f64, duration: f64) -> FlightState {
    let psi1 = s.psi + omega * duration;
    let (sp0, cp0) = s.psi.sin_cos();
    let (sp1, cp1) = psi1.sin_cos();
    let (dx, dz) = arc_displacement(s.v, omega, duration, (sp0, cp0), (sp1, cp1));
    FlightState {
        x: s.x + dx,
        z: s.z + dz,
        psi: psi1,
        ..*s
    }
}

/// North and East displacement of a level arc from heading (sin, cos) `h0` to `h1`.
/// Shared by [`level_arc`] and the batched environment step, which caches the sines.
#[inline]
pub fn arc_displacement(
    v: f64,
    omega: f64,
    duration: f64,
    h0: (f64, f64),
    h1: (f64, f64),
) -> (f64, f64) {
    if omega.abs() * duration < 1e-9 {
        (v * duration * h0.1, -v * duration * h0.0)
    } else {
        let r = v / omega;
        (r * (h1.0 - h0.0), r * (h1.1 - h0.1))
    }
}

/// Radius of a coordinated level turn at load n: `v²/(g·√(n²−1))`.
pub fn turn_radius(v: f64, n: f64, g: f64) -> f64 {
    v * v / (g * (n * n - 1.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const G: f64 = 9.81;

    fn start(psi: f64) -> FlightState {
        FlightState {
            x: 100.0,
            y: 3000.0,
            z: -50.0,
            v: 200.0,
            theta: 0.0,
            psi,
        }
    }

    fn hard(n: f64, right: bool) -> Controls {
        let g = (1.0 / n).acos();
        Controls {
            nx: 0.0,
            ny: n,
            gamma: if right { g } else { -g },
        }
    }

    #[test]
    fn level_flight_keeps_speed_angle_and_altitude() {
        let c = Controls {
            nx: 0.0,
            ny: 1.0,
            gamma: 0.0,
        };
        let s1 = rk4(&start(0.3), &c, G, 50.0, 500).unwrap();
        assert!((s1.v - 200.0).abs() < 1e-9);
        assert!(s1.theta.abs() < 1e-12);
        assert!((s1.y - 3000.0).abs() < 1e-9);
        assert!((s1.psi - 0.3).abs() < 1e-12);
        let d = ((s1.x - 100.0).powi(2) + (s1.z + 50.0).powi(2)).sqrt();
        assert!((d - 200.0 * 50.0).abs() < 1e-6);
    }

    #[test]
    fn heading_north_moves_north_and_west_moves_west() {
        let c = Controls {
            nx: 0.0,
            ny: 1.0,
            gamma: 0.0,
        };
        let n = rk4(&start(0.0), &c, G, 1.0, 10).unwrap();
        assert!(n.x > 100.0 && (n.z + 50.0).abs() < 1e-9);
        let w = rk4(&start(PI / 2.0), &c, G, 1.0, 10).unwrap();
        assert!(w.z < -50.0 - 199.0 && (w.x - 100.0).abs() < 1e-9);
    }

    #[test]
    fn hard_right_turn_is_clockwise_from_above() {
        // Heading North, a right turn swings the nose towards East (z grows) and ψ falls.
        let s1 = rk4(&start(0.0), &hard(3.0, true), G, 5.0, 50).unwrap();
        assert!(s1.psi < 0.0);
        assert!(s1.z > -50.0, "moved East: z = {}", s1.z);
        let s2 = rk4(&start(0.0), &hard(3.0, false), G, 5.0, 50).unwrap();
        assert!(s2.psi > 0.0 && s2.z < -50.0);
    }

    #[test]
    fn turn_rate_and_radius_match_closed_form() {
        for n in [1.5, 2.0, 3.0, 5.0] {
            let c = hard(n, true);
            let t = 20.0;
            let s1 = rk4(&start(0.0), &c, G, t, 200).unwrap();
            let rate = (s1.psi - 0.0).abs() / t;
            let expect = G * (n * n - 1.0).sqrt() / 200.0;
            assert!(
                (rate / expect - 1.0).abs() < 0.005,
                "n={n}: {rate} vs {expect}"
            );
            // Radius from the chord: chord = 2R sin(Δψ/2).
            let chord = ((s1.x - 100.0).powi(2) + (s1.z + 50.0).powi(2)).sqrt();
            let r = chord / (2.0 * (rate * t / 2.0).sin());
            let r0 = turn_radius(200.0, n, G);
            assert!((r / r0 - 1.0).abs() < 0.005, "n={n}: {r} vs {r0}");
            assert!((s1.y - 3000.0).abs() < 1e-6 && (s1.v - 200.0).abs() < 1e-9);
        }
        assert!((turn_radius(200.0, 3.0, G) - 1441.7).abs() < 0.1);
    }

    #[test]
    fn rk4_matches_closed_form_arc() {
        for (c, psi0) in [(hard(3.0, true), 0.4), (hard(2.0, false), 2.0)] {
            let s0 = start(psi0);
            let omega = level_turn_rate(&c, s0.v, G);
            let a = level_arc(&s0, omega, 1.0);
            let b = rk4(&s0, &c, G, 1.0, 10).unwrap();
            assert!((a.x - b.x).abs() < 1e-4 && (a.z - b.z).abs() < 1e-4);
            assert!((a.psi - b.psi).abs() < 1e-9);
        }
        let s0 = start(1.0);
        let a = level_arc(&s0, 0.0, 3.0);
        assert!((a.x - (100.0 + 600.0 * 1f64.cos())).abs() < 1e-9);
        assert!((a.z - (-50.0 - 600.0 * 1f64.sin())).abs() < 1e-9);
    }

    #[test]
    fn invalid_states_are_rejected() {
        let c = hard(3.0, true);
        let mut s = start(0.0);
        s.v = 0.0;
        assert!(matches!(
            rk4(&s, &c, G, 1.0, 10),
            Err(InvalidState::NonPositiveSpeed(_))
        ));
        let mut s = start(0.0);
        s.theta = PI / 2.0;
        assert!(matches!(
            rk4(&s, &c, G, 1.0, 10),
            Err(InvalidState::Vertical(_))
        ));
        let mut s = start(0.0);
        s.x = f64::NAN;
        assert!(matches!(
            rk4(&s, &c, G, 1.0, 10),
            Err(InvalidState::NonFinite(_))
        ));
    }
}
