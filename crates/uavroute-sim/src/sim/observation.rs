//! Observations (paper eq. 4–5, Table III): the raw fields of a UAV's situation and
//! the encodings the critic reads. One home for both, used by the environment batch,
//! the exported TorchScript graph (`export::encode_tensor`, tested equal to
//! [`Observer::encode`]) and the export sidecar (field names and ranges).
//!
//! Raw fields, in this order: `D_T` (m), `ψ_T` (rad), `ψ` (rad) and, for the `area`
//! encoding, the UAV's position relative to the target `Δx_north`, `Δz_east` (m).
//! Angles may come in any range: every encoding wraps them itself.

use crate::config::Encoding;
use std::f64::consts::{PI, TAU};

/// The widest raw observation (the `area` encoding's).
pub const MAX_RAW_DIM: usize = 5;

impl Encoding {
    /// Names of the raw fields this encoding reads, in order (the sidecar's `raw_fields`).
    pub fn raw_fields(self) -> &'static [&'static str] {
        match self {
            Encoding::Paper | Encoding::Relative => &["d_t_m", "psi_t_rad", "psi_rad"],
            Encoding::Area => &["d_t_m", "psi_t_rad", "psi_rad", "dx_north_m", "dz_east_m"],
        }
    }

    /// Width of the raw observation.
    pub fn raw_dim(self) -> usize {
        self.raw_fields().len()
    }

    /// Width of the encoded observation (the critic's input).
    pub fn dim(self) -> usize {
        match self {
            Encoding::Paper | Encoding::Relative => 3,
            Encoding::Area => 5,
        }
    }
}

/// Target azimuth ψ_T ∈ [0, 2π) of the line of sight UAV→target at the origin, in the
/// heading convention (`atan2(−Δz, Δx)`; eq. 5's arccos would lose the side).
pub fn target_azimuth(x: f64, z: f64) -> f64 {
    wrap_2pi(z.atan2(-x))
}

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

/// Relative bearing Δψ = wrap(ψ_T − ψ) ∈ (−π, π]; > 0 means the target is to the left.
pub fn bearing(psi_t: f64, psi: f64) -> f64 {
    wrap_pi(psi_t - psi)
}

/// Turns a UAV's position and heading into raw fields and encodes them (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observer {
    pub encoding: Encoding,
    /// D_T normaliser: the area's diagonal (the paper's D_T^max is not a distance bound).
    pub d_max: f64,
    /// Position normaliser of the `area` encoding: half the area's side.
    pub half: f64,
}

impl Observer {
    /// The observer of a square area of side `area_size` centred on the target.
    pub fn new(encoding: Encoding, area_size: f64) -> Observer {
        Observer {
            encoding,
            d_max: area_size * std::f64::consts::SQRT_2,
            half: area_size / 2.0,
        }
    }

    /// Raw fields (eq. 4) of a UAV at North `x`, East `z` with heading ψ, into `raw`
    /// (`raw_dim` values).
    pub fn raw(&self, x: f64, z: f64, psi: f64, raw: &mut [f64]) {
        raw[0] = x.hypot(z);
        raw[1] = target_azimuth(x, z);
        raw[2] = wrap_2pi(psi);
        if self.encoding == Encoding::Area {
            raw[3] = x;
            raw[4] = z;
        }
    }

    /// Encodes raw fields (any angle range) into `out` (`dim` values):
    /// - `paper`: `[D_T/D_max, wrap(ψ_T)/2π, wrap(ψ)/2π]` (Table III),
    /// - `relative`: `[D_T/D_max, sin Δψ, cos Δψ]`,
    /// - `area`: `relative` plus `[Δx/(L/2), Δz/(L/2)]`, so the walls are visible.
    pub fn encode(&self, raw: &[f64], out: &mut [f32]) {
        out[0] = (raw[0] / self.d_max) as f32;
        match self.encoding {
            Encoding::Paper => {
                out[1] = (wrap_2pi(raw[1]) / TAU) as f32;
                out[2] = (wrap_2pi(raw[2]) / TAU) as f32;
            }
            Encoding::Relative | Encoding::Area => {
                let (s, c) = (raw[1] - raw[2]).sin_cos();
                out[1] = s as f32;
                out[2] = c as f32;
            }
        }
        if self.encoding == Encoding::Area {
            out[3] = (raw[3] / self.half) as f32;
            out[4] = (raw[4] / self.half) as f32;
        }
    }

    /// Raw fields and encoding of one UAV, into the rows of a batch's two arrays.
    pub fn observe(&self, x: f64, z: f64, psi: f64, raw_row: &mut [f32], enc_row: &mut [f32]) {
        let mut raw = [0.0; MAX_RAW_DIM];
        self.raw(x, z, psi, &mut raw);
        self.encode(&raw, enc_row);
        for (dst, &src) in raw_row.iter_mut().zip(&raw) {
            *dst = src as f32;
        }
    }

    /// Accepted range of every raw field, as the sidecar states it.
    pub fn raw_ranges(&self) -> Vec<String> {
        self.encoding
            .raw_fields()
            .iter()
            .map(|f| match *f {
                "d_t_m" => format!("[0, {}] m", self.d_max),
                "psi_t_rad" | "psi_rad" => "any angle in rad (wrapped inside the graph)".into(),
                _ => format!("[-{h}, {h}] m (inside the area)", h = self.half),
            })
            .collect()
    }
}

/// A batch's observations as policies see them: `n` rows of raw fields and of the
/// encoded critic input.
#[derive(Debug, Clone, Copy)]
pub struct Observations<'a> {
    pub n: usize,
    /// `[n, raw_dim]`: D_T m, ψ_T rad, ψ rad (and the position for `area`).
    pub raw: &'a [f32],
    pub raw_dim: usize,
    /// `[n, dim]`, the critic's input.
    pub encoded: &'a [f32],
    pub dim: usize,
}

impl Observations<'_> {
    /// Raw row of env i.
    pub fn raw_row(&self, i: usize) -> &[f32] {
        &self.raw[i * self.raw_dim..(i + 1) * self.raw_dim]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AREA: f64 = 50_000.0;

    #[test]
    fn azimuth_points_at_the_target_in_heading_convention() {
        // The target is at the origin; the UAV sits on the opposite side.
        assert!(
            target_azimuth(-5000.0, 0.0).abs() < 1e-12,
            "target due North"
        );
        assert!(
            (target_azimuth(0.0, 5000.0) - PI / 2.0).abs() < 1e-12,
            "due West"
        );
        assert!(
            (target_azimuth(5000.0, 0.0) - PI).abs() < 1e-12,
            "due South"
        );
        assert!(
            (target_azimuth(0.0, -5000.0) - 1.5 * PI).abs() < 1e-12,
            "due East"
        );
    }

    #[test]
    fn bearing_wraps_and_is_positive_to_the_left() {
        assert!((bearing(PI / 2.0, 0.0) - PI / 2.0).abs() < 1e-12);
        assert!((bearing(3.0 * PI / 2.0, 0.0) + PI / 2.0).abs() < 1e-12);
        assert!((bearing(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
        assert!((bearing(TAU - 0.1, 0.1) + 0.2).abs() < 1e-12);
        assert!((bearing(PI, 0.0) - PI).abs() < 1e-12, "dead astern is +π");
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
    }

    fn enc(e: Encoding, raw: &[f64]) -> Vec<f32> {
        let mut out = vec![0.0; e.dim()];
        Observer::new(e, AREA).encode(raw, &mut out);
        out
    }

    #[test]
    fn encodings_match_spec() {
        let d_max = AREA * std::f64::consts::SQRT_2;
        let raw = [10_000.0, PI / 2.0, PI, -3000.0, 12_500.0];
        let rel = enc(Encoding::Relative, &raw);
        assert!((rel[0] as f64 - 10_000.0 / d_max).abs() < 1e-7);
        assert!((rel[1] as f64 - (-PI / 2.0).sin()).abs() < 1e-7);
        assert!((rel[2] as f64 - (-PI / 2.0).cos()).abs() < 1e-7);
        let p = enc(Encoding::Paper, &raw);
        assert!((p[1] - 0.25).abs() < 1e-7 && (p[2] - 0.5).abs() < 1e-7);
        let a = enc(Encoding::Area, &raw);
        assert_eq!(a[..3], rel[..]);
        assert!((a[3] + 0.12).abs() < 1e-7 && (a[4] - 0.5).abs() < 1e-7);
    }

    #[test]
    fn every_encoding_is_periodic_in_both_angles() {
        // ψ = −π/2 straight from atan2 must encode as 3π/2 does (0.75 for `paper`).
        let p = enc(Encoding::Paper, &[5000.0, 0.0, -PI / 2.0]);
        assert!((p[2] - 0.75).abs() < 1e-7, "{p:?}");
        for e in [Encoding::Paper, Encoding::Relative, Encoding::Area] {
            let raw = [7000.0, 2.0, 5.5, 4000.0, -6000.0];
            let base = enc(e, &raw);
            for (k, shift) in [(1, TAU), (1, -TAU), (2, TAU), (2, -TAU), (2, -2.0 * TAU)] {
                let mut r = raw;
                r[k] += shift;
                let got = enc(e, &r);
                for (a, b) in got.iter().zip(&base) {
                    assert!(
                        (a - b).abs() < 1e-6,
                        "{e:?} field {k} + {shift}: {got:?} vs {base:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn raw_fields_come_from_the_position() {
        let o = Observer::new(Encoding::Area, AREA);
        let mut raw = [0.0; MAX_RAW_DIM];
        o.raw(-5000.0, 2000.0, -0.5, &mut raw);
        assert!((raw[0] - 5000f64.hypot(2000.0)).abs() < 1e-9);
        assert!((raw[1] - target_azimuth(-5000.0, 2000.0)).abs() < 1e-12);
        assert!((raw[2] - (TAU - 0.5)).abs() < 1e-12);
        assert_eq!((raw[3], raw[4]), (-5000.0, 2000.0));
        assert_eq!(Encoding::Area.raw_fields().len(), Encoding::Area.raw_dim());
    }
}
