//! Angle wrapping, shared by the observation, the scenarios, the policies and the
//! references: headings live in [0, 2π) (SPEC §1: from North, positive towards West),
//! differences of headings in (−π, π].

use std::f64::consts::{PI, TAU};

/// Angle wrapped to [0, 2π).
pub fn wrap_2pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w >= TAU {
        0.0
    } else {
        w
    }
}

/// Angle wrapped to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = PI - (PI - a).rem_euclid(TAU);
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_lands_in_the_half_open_ranges() {
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12, "−π maps to +π");
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-0.25) + 0.25).abs() < 1e-15);
        assert_eq!(wrap_2pi(TAU), 0.0);
        assert!((wrap_2pi(-0.5) - (TAU - 0.5)).abs() < 1e-12);
        // -1e-18 rounds to TAU in rem_euclid: still inside [0, 2π).
        assert!(wrap_2pi(-1e-18) < TAU);
    }
}
