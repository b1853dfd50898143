//! Observations (paper eq. 4–5, Table III): the raw fields of a UAV's situation and
//! the encodings the critic reads. One home for both, used by the environment batch,
//! the exported TorchScript graph (the trainer's `io::export::encode_tensor`, tested equal to
//! [`Observer::encode`]) and the export sidecar (field names and ranges).
//!
//! Raw fields, in this order: `D_T` (m), `ψ_T` (rad), `ψ` (rad); for the `area`
//! encoding the UAV's position relative to the target `Δx_north`, `Δz_east` (m); with
//! the approach scenario ψ_f (rad); with wind its speed W (m/s) and direction ψ_W
//! (rad, where it blows to); with roll dynamics the bank and roll rate; on a route
//! (where `D_T`, `ψ_T` are those of the current waypoint and the position is the
//! UAV's from the area's centre, the last waypoint) the distance and azimuth of the
//! next `lookahead` waypoints (the last repeated past the end) and the count of
//! waypoints left; with no-fly zones, for the `M` nearest, the distance to the edge,
//! the azimuth of the centre and the radius (a missing zone reads as a zero-radius
//! zone `d_max` away, dead ahead). Angles may come in any range: every encoding wraps
//! them.

use crate::config::{Encoding, ObservationConfig};
use crate::config::{MAX_WAYPOINTS, MAX_ZONES};
use crate::sim::angles::{wrap_2pi, wrap_pi};
use crate::sim::dubins::Pose;
use crate::sim::scenario::{Conditions, Scenario};
use crate::sim::walls::{WallLookahead, MAX_MANEUVERS};
use std::f64::consts::{FRAC_PI_2, TAU};

/// The widest raw observation (`area` with every scenario, the longest lookahead and
/// the most zones).
pub const MAX_RAW_DIM: usize = 10 + 2 * (MAX_WAYPOINTS - 1) + 1 + 3 * MAX_ZONES + MAX_MANEUVERS;

/// Raw field names of the maneuvers' wall margins (`observation.maneuver_margins_m`).
const MARGIN_FIELDS: [&str; MAX_MANEUVERS] = [
    "margin0_m",
    "margin1_m",
    "margin2_m",
    "margin3_m",
    "margin4_m",
    "margin5_m",
    "margin6_m",
    "margin7_m",
    "margin8_m",
    "margin9_m",
    "margin10_m",
    "margin11_m",
    "margin12_m",
    "margin13_m",
    "margin14_m",
    "margin15_m",
];

/// Raw field names of the lookahead waypoints: distance and azimuth of each.
const LOOKAHEAD_FIELDS: [[&str; 2]; MAX_WAYPOINTS - 1] = [
    ["wp1_d_m", "wp1_psi_t_rad"],
    ["wp2_d_m", "wp2_psi_t_rad"],
    ["wp3_d_m", "wp3_psi_t_rad"],
    ["wp4_d_m", "wp4_psi_t_rad"],
    ["wp5_d_m", "wp5_psi_t_rad"],
    ["wp6_d_m", "wp6_psi_t_rad"],
    ["wp7_d_m", "wp7_psi_t_rad"],
];

/// The nearness of the walls on one axis at offset `d` from the centre of an area of
/// half-side `half`: `sign(d)·exp(−(half − |d|)/scale)`, ±1 on a wall, near 0 in the
/// middle, its sign the side of the nearer wall.
pub fn wall_clearance(d: f64, half: f64, scale: f64) -> f64 {
    // sign(0) = 0, as torch's `sign` in the exported graph.
    let side = if d == 0.0 { 0.0 } else { d.signum() };
    side * (-(half - d.abs()).max(0.0) / scale).exp()
}

/// The clearance pair of a zone at `edge` m from its edge, of radius `r`:
/// `[asin(r / (r + edge)) / (π/2), exp(−edge / scale)]`. The first is the half-angle
/// of the headings that lead into the zone (1 on its edge, 0 for a missing zone), the
/// second rises from 0 to 1 over the last few `scale` before the edge. Edge distances
/// below 0 (only in the observation that ends an episode inside) read as 0.
pub fn zone_clearance(edge: f64, r: f64, scale: f64) -> (f64, f64) {
    let e = edge.max(0.0);
    let sin = (r / (r + e).max(1e-9)).clamp(0.0, 1.0);
    (sin.asin() / FRAC_PI_2, (-e / scale).exp())
}

/// Raw field names of the observed zones: edge distance, azimuth, radius.
const ZONE_FIELDS: [[&str; 3]; MAX_ZONES] = [
    ["zone1_edge_m", "zone1_psi_t_rad", "zone1_radius_m"],
    ["zone2_edge_m", "zone2_psi_t_rad", "zone2_radius_m"],
    ["zone3_edge_m", "zone3_psi_t_rad", "zone3_radius_m"],
    ["zone4_edge_m", "zone4_psi_t_rad", "zone4_radius_m"],
    ["zone5_edge_m", "zone5_psi_t_rad", "zone5_radius_m"],
    ["zone6_edge_m", "zone6_psi_t_rad", "zone6_radius_m"],
    ["zone7_edge_m", "zone7_psi_t_rad", "zone7_radius_m"],
    ["zone8_edge_m", "zone8_psi_t_rad", "zone8_radius_m"],
];

impl Encoding {
    /// Names of the raw fields the base encoding reads, in order.
    pub fn raw_fields(self) -> &'static [&'static str] {
        match self {
            Encoding::Paper | Encoding::Relative => &["d_t_m", "psi_t_rad", "psi_rad"],
            Encoding::Area => &["d_t_m", "psi_t_rad", "psi_rad", "dx_north_m", "dz_east_m"],
        }
    }

    /// Width of the base encoding's raw fields.
    pub fn raw_dim(self) -> usize {
        self.raw_fields().len()
    }

    /// Width of the base encoding's output.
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

/// Relative bearing Δψ = wrap(ψ_T − ψ) ∈ (−π, π]; > 0 means the target is to the left.
pub fn bearing(psi_t: f64, psi: f64) -> f64 {
    wrap_pi(psi_t - psi)
}

/// Turns a UAV's position, heading and episode conditions into raw fields and
/// encodes them (SPEC §4, §10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observer {
    pub encoding: Encoding,
    /// D_T normaliser: the area's diagonal (the paper's D_T^max is not a distance bound).
    pub d_max: f64,
    /// Position normaliser of the `area` encoding: half the area's side.
    pub half: f64,
    /// Wind normaliser v0: the wind enters as `W/v0`.
    pub v0: f64,
    /// ψ_f fields (approach scenario).
    pub approach: bool,
    /// Wind raw fields (wind scenario).
    pub wind: bool,
    /// Wind in the encoding (`scenario.wind.observed`).
    pub wind_observed: bool,
    /// Bank and roll-rate raw fields (roll dynamics).
    pub roll: bool,
    /// Bank and roll rate in the encoding (`scenario.roll.observed`).
    pub roll_observed: bool,
    /// Lookahead waypoints (route scenario).
    pub lookahead: usize,
    /// Waypoints of a route (0 without one).
    pub waypoints: usize,
    /// Zones in the observation (0 without zones).
    pub zones: usize,
    /// Scale of the zones' nearness feature, m (`None`: no clearance features).
    pub zone_clearance: Option<f64>,
    /// Scale of the walls' nearness features, m (`None`: none; `area` encoding only).
    pub wall_clearance: Option<f64>,
    /// Each maneuver's wall margin one decision ahead and its scale, m (`None`: none;
    /// `area` encoding and a level library only).
    pub maneuver_margins: Option<(WallLookahead, f64)>,
}

impl Observer {
    /// The observer of a square area of side `area_size` centred on the target, for a
    /// UAV of speed `v0` under `scenario`, whose library looks ahead as `walls` (read
    /// only with `observation.maneuver_margins_m`).
    pub fn new(
        obs: &ObservationConfig,
        area_size: f64,
        v0: f64,
        scenario: &Scenario,
        walls: Option<WallLookahead>,
    ) -> Observer {
        Observer {
            encoding: obs.encoding,
            d_max: area_size * std::f64::consts::SQRT_2,
            half: area_size / 2.0,
            v0,
            approach: scenario.approach.is_some(),
            wind: scenario.wind.is_some(),
            wind_observed: scenario.wind.is_some_and(|w| w.observed),
            roll: scenario.roll.is_some(),
            roll_observed: scenario.roll.is_some_and(|r| r.observed),
            lookahead: scenario.route.map_or(0, |r| r.lookahead),
            waypoints: scenario.route.map_or(0, |r| r.waypoints),
            zones: scenario.zones.map_or(0, |z| z.observed),
            zone_clearance: scenario.zones.and_then(|z| z.clearance),
            wall_clearance: obs.wall_clearance_m,
            maneuver_margins: obs
                .maneuver_margins_m
                .map(|scale| (walls.expect("validated: a level library"), scale)),
        }
    }

    /// Encoded maneuver margins (one per maneuver; 0 without them).
    pub fn margins_dim(&self) -> usize {
        self.maneuver_margins.map_or(0, |(w, _)| w.omegas().len())
    }

    /// Index of the first maneuver margin in the encoding (`maneuver_margins_m`).
    pub fn margins_at(&self) -> usize {
        self.encoding.dim() + 2 * usize::from(self.wall_clearance.is_some())
    }

    /// Names of the raw fields, in order (the sidecar's `raw_fields`).
    pub fn raw_fields(&self) -> Vec<&'static str> {
        let mut f = self.encoding.raw_fields().to_vec();
        if self.approach {
            f.push("psi_f_rad");
        }
        if self.wind {
            f.extend(["wind_mps", "wind_dir_rad"]);
        }
        if self.roll {
            f.extend(["bank_rad", "roll_rate_rad_s"]);
        }
        if self.waypoints > 0 {
            f.extend(LOOKAHEAD_FIELDS[..self.lookahead].iter().flatten());
            f.push("waypoints_left");
        }
        f.extend(ZONE_FIELDS[..self.zones].iter().flatten());
        f.extend(&MARGIN_FIELDS[..self.margins_dim()]);
        f
    }

    /// Width of the raw observation.
    pub fn raw_dim(&self) -> usize {
        self.encoding.raw_dim()
            + usize::from(self.approach)
            + 2 * usize::from(self.wind)
            + 2 * usize::from(self.roll)
            + self.route_raw_dim()
            + 3 * self.zones
            + self.margins_dim()
    }

    /// Index of the first maneuver margin in the raw fields (the last fields): the
    /// margins are computed once, here in the sim crate, and every consumer (the
    /// encoding, the exported graph, Python) reads them.
    pub fn margins_raw_at(&self) -> usize {
        self.zones_at() + 3 * self.zones
    }

    /// Raw width of the route fields.
    fn route_raw_dim(&self) -> usize {
        if self.waypoints > 0 {
            2 * self.lookahead + 1
        } else {
            0
        }
    }

    /// Width of the encoded observation (the critic's input).
    pub fn dim(&self) -> usize {
        self.margins_at()
            + self.margins_dim()
            + 4 * usize::from(self.approach)
            + 2 * usize::from(self.wind_observed)
            + 2 * usize::from(self.roll_observed)
            + if self.waypoints > 0 {
                3 * self.lookahead + 1
            } else {
                0
            }
            + self.zone_dim() * self.zones
    }

    /// Encoded width of one observed zone.
    pub fn zone_dim(&self) -> usize {
        4 + 2 * usize::from(self.zone_clearance.is_some())
    }

    /// Index of ψ_f in the raw fields (approach scenario).
    pub fn psi_f_at(&self) -> usize {
        self.encoding.raw_dim()
    }

    /// Index of the wind speed in the raw fields (wind scenario; direction follows).
    pub fn wind_at(&self) -> usize {
        self.encoding.raw_dim() + usize::from(self.approach)
    }

    /// Index of the bank in the raw fields (roll dynamics; the roll rate follows).
    pub fn bank_at(&self) -> usize {
        self.wind_at() + 2 * usize::from(self.wind)
    }

    /// Index of the first lookahead waypoint's distance in the raw fields (route
    /// scenario; its azimuth follows, then the next waypoint's, then
    /// `waypoints_left`).
    pub fn lookahead_at(&self) -> usize {
        self.bank_at() + 2 * usize::from(self.roll)
    }

    /// Index of `waypoints_left` in the raw fields (route scenario).
    pub fn waypoints_left_at(&self) -> usize {
        self.lookahead_at() + 2 * self.lookahead
    }

    /// Index of the nearest zone's edge distance in the raw fields (zones scenario;
    /// azimuth and radius follow, then the next zone's).
    pub fn zones_at(&self) -> usize {
        self.lookahead_at() + self.route_raw_dim()
    }

    /// Raw fields (eq. 4, SPEC §10, §12.1, §13) of a UAV at North `x`, East `z` with
    /// heading ψ, bank φ and roll rate p under conditions `c`, flying to waypoint
    /// `leg` (0 without a route), into `raw` (`raw_dim` values).
    pub fn raw(
        &self,
        (x, z, psi): (f64, f64, f64),
        (bank, roll_rate): (f64, f64),
        c: &Conditions,
        leg: usize,
        raw: &mut [f64],
    ) {
        let (gx, gz) = c.mission.waypoint(leg);
        raw[0] = (x - gx).hypot(z - gz);
        raw[1] = target_azimuth(x - gx, z - gz);
        raw[2] = wrap_2pi(psi);
        if self.encoding == Encoding::Area {
            raw[3] = x;
            raw[4] = z;
        }
        if self.approach {
            raw[self.psi_f_at()] = wrap_2pi(c.psi_f);
        }
        if self.wind {
            raw[self.wind_at()] = c.wind_speed;
            raw[self.wind_at() + 1] = wrap_2pi(c.wind_dir);
        }
        if self.roll {
            raw[self.bank_at()] = bank;
            raw[self.bank_at() + 1] = roll_rate;
        }
        if self.waypoints > 0 {
            let at = self.lookahead_at();
            for k in 0..self.lookahead {
                let (wx, wz) = c.mission.waypoint(leg + 1 + k);
                raw[at + 2 * k] = (x - wx).hypot(z - wz);
                raw[at + 2 * k + 1] = target_azimuth(x - wx, z - wz);
            }
            raw[self.waypoints_left_at()] = self.waypoints.saturating_sub(leg) as f64;
        }
        if self.zones > 0 {
            self.zone_raw((x, z, psi), c, &mut raw[self.zones_at()..]);
        }
        if let Some((walls, _)) = self.maneuver_margins {
            let at = self.margins_raw_at();
            let p = Pose { x, z, psi: raw[2] };
            walls.margins_after(p, &mut raw[at..at + self.margins_dim()]);
        }
    }

    /// The nearest zones' raw fields, padded with zero-radius zones `d_max` ahead.
    fn zone_raw(&self, (x, z, psi): (f64, f64, f64), c: &Conditions, raw: &mut [f64]) {
        let (order, n) = c.mission.nearest_zones(x, z, self.zones);
        let zones = c.mission.zones();
        for k in 0..self.zones {
            let f = &mut raw[3 * k..3 * k + 3];
            if k < n {
                let zone = &zones[order[k]];
                f[0] = zone.edge_distance(x, z);
                f[1] = target_azimuth(x - zone.north, z - zone.east);
                f[2] = zone.radius;
            } else {
                f.copy_from_slice(&[self.d_max, wrap_2pi(psi), 0.0]);
            }
        }
    }

    /// Encodes raw fields (any angle range) into `out` (`dim` values):
    /// - `paper`: `[D_T/D_max, wrap(ψ_T)/2π, wrap(ψ)/2π]` (Table III),
    /// - `relative`: `[D_T/D_max, sin Δψ, cos Δψ]`,
    /// - `area`: `relative` plus `[Δx/(L/2), Δz/(L/2)]`, so the walls are visible,
    ///   and with `observation.wall_clearance_m` the two [`wall_clearance`]s, and with
    ///   `observation.maneuver_margins_m` each maneuver's [`WallLookahead::margin`]
    ///   one decision ahead over the scale, clipped to [−1, 1] (its sign kept: ≥ 0
    ///   where the UAV could still circle inside the walls);
    ///
    /// then, with the approach scenario, `sin, cos` of `ψ_f − ψ` and of `ψ_f − ψ_T`, and
    /// with observed wind `W/v0 · (cos, sin)` of `ψ_W − ψ` (the wind in the UAV's frame),
    /// with observed roll dynamics `φ/(π/2)` and `p/(π/2 per s)`; on a route, per
    /// lookahead waypoint `[D/D_max, sin, cos of ψ_T − ψ]` and the share of waypoints
    /// left; per observed zone `[edge/(L/2), sin, cos of ψ_T − ψ, radius/(L/2)]`, and
    /// with `scenario.zones.clearance_m` the [`zone_clearance`] pair.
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
        let mut k = self.encoding.dim();
        if let Some(scale) = self.wall_clearance {
            out[k] = wall_clearance(raw[3], self.half, scale) as f32;
            out[k + 1] = wall_clearance(raw[4], self.half, scale) as f32;
            k += 2;
        }
        if let Some((_, scale)) = self.maneuver_margins {
            let (n, at) = (self.margins_dim(), self.margins_raw_at());
            for (dst, &v) in out[k..k + n].iter_mut().zip(&raw[at..at + n]) {
                *dst = (v / scale).clamp(-1.0, 1.0) as f32;
            }
            k += n;
        }
        if self.approach {
            let psi_f = raw[self.psi_f_at()];
            for a in [psi_f - raw[2], psi_f - raw[1]] {
                let (s, c) = a.sin_cos();
                out[k] = s as f32;
                out[k + 1] = c as f32;
                k += 2;
            }
        }
        if self.wind_observed {
            let (w, dir) = (raw[self.wind_at()], raw[self.wind_at() + 1]);
            let (s, c) = (dir - raw[2]).sin_cos();
            out[k] = (w / self.v0 * c) as f32;
            out[k + 1] = (w / self.v0 * s) as f32;
            k += 2;
        }
        if self.roll_observed {
            out[k] = (raw[self.bank_at()] / FRAC_PI_2) as f32;
            out[k + 1] = (raw[self.bank_at() + 1] / FRAC_PI_2) as f32;
            k += 2;
        }
        if self.waypoints > 0 {
            let at = self.lookahead_at();
            for j in 0..self.lookahead {
                let (s, c) = (raw[at + 2 * j + 1] - raw[2]).sin_cos();
                out[k..k + 3].copy_from_slice(&[
                    (raw[at + 2 * j] / self.d_max) as f32,
                    s as f32,
                    c as f32,
                ]);
                k += 3;
            }
            out[k] = (raw[self.waypoints_left_at()] / self.waypoints as f64) as f32;
            k += 1;
        }
        let at = self.zones_at();
        for j in 0..self.zones {
            let f = &raw[at + 3 * j..at + 3 * j + 3];
            let (s, c) = (f[1] - raw[2]).sin_cos();
            out[k..k + 4].copy_from_slice(&[
                (f[0] / self.half) as f32,
                s as f32,
                c as f32,
                (f[2] / self.half) as f32,
            ]);
            k += 4;
            if let Some(scale) = self.zone_clearance {
                let (half_angle, near) = zone_clearance(f[0], f[2], scale);
                out[k] = half_angle as f32;
                out[k + 1] = near as f32;
                k += 2;
            }
        }
    }

    /// Raw fields and encoding of one UAV, into the rows of a batch's two arrays.
    pub fn observe(
        &self,
        pose: (f64, f64, f64),
        attitude: (f64, f64),
        c: &Conditions,
        leg: usize,
        raw_row: &mut [f32],
        enc_row: &mut [f32],
    ) {
        let mut raw = [0.0; MAX_RAW_DIM];
        self.raw(pose, attitude, c, leg, &mut raw);
        self.encode(&raw, enc_row);
        for (dst, &src) in raw_row.iter_mut().zip(&raw) {
            *dst = src as f32;
        }
    }

    /// Accepted range of every raw field, as the sidecar states it.
    pub fn raw_ranges(&self) -> Vec<String> {
        self.raw_fields()
            .iter()
            .map(|f| match *f {
                "d_t_m" => format!("[0, {}] m", self.d_max),
                "psi_t_rad" | "psi_rad" | "psi_f_rad" => {
                    "any angle in rad (wrapped inside the graph)".into()
                }
                "wind_mps" if !self.wind_observed => {
                    "wind speed, m/s (not read: the wind is hidden from this policy)".into()
                }
                "wind_dir_rad" if !self.wind_observed => {
                    "any angle in rad (not read: the wind is hidden from this policy)".into()
                }
                "wind_mps" => format!("[0, {}) m/s", self.v0),
                "wind_dir_rad" => {
                    "any angle in rad, where the wind blows to (wrapped inside the graph)".into()
                }
                "bank_rad" => "bank, rad, > 0 right wing down, in (-pi/2, pi/2)".into(),
                "roll_rate_rad_s" => "roll rate, rad/s, > 0 rolling right".into(),
                "waypoints_left" => format!(
                    "waypoints still to capture, the current one included, 1..={}",
                    self.waypoints
                ),
                f if f.ends_with("_psi_t_rad") => {
                    "any angle in rad (wrapped inside the graph)".into()
                }
                f if f.starts_with("wp") => format!("[0, {}] m", self.d_max),
                f if f.ends_with("_edge_m") => format!(
                    "distance to the zone's edge, m, up to {} for a missing zone (negative only in the observation that ends an episode inside the zone)",
                    self.d_max
                ),
                f if f.ends_with("_radius_m") => "zone radius, m (0 for a missing zone)".into(),
                f if f.starts_with("margin") => "how far inside the walls the better hard-turn circle lies after one decision of this maneuver, m (>= 0: the UAV can still circle inside)".into(),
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
    /// Decisions taken so far in each env's episode (0 right after a reset): lets a
    /// planning baseline tell a new episode from the next decision of the last one.
    pub steps: &'a [u32],
    /// Whether each env is in an episode (an idle one, whose list of starts is
    /// exhausted, gets an action that is never flown).
    pub active: &'a [bool],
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
    use std::f64::consts::PI;

    const AREA: f64 = 50_000.0;

    /// The paper task's observer (no scenario).
    fn plain(encoding: Encoding) -> Observer {
        Observer::new(
            &ObservationConfig {
                encoding,
                wall_clearance_m: None,
                maneuver_margins_m: None,
            },
            AREA,
            1.0,
            &Scenario::default(),
            None,
        )
    }

    #[test]
    fn wall_clearance_is_signed_by_the_side_and_one_on_the_wall() {
        assert_eq!(wall_clearance(25_000.0, 25_000.0, 1000.0), 1.0);
        assert_eq!(wall_clearance(-25_000.0, 25_000.0, 1000.0), -1.0);
        assert_eq!(wall_clearance(-25_100.0, 25_000.0, 1000.0), -1.0, "beyond");
        let e = wall_clearance(23_000.0, 25_000.0, 1000.0);
        assert!((e - (-2.0f64).exp()).abs() < 1e-15);
        assert!(wall_clearance(0.5, 25_000.0, 1000.0) < 1e-10, "the middle");
        let mut c = crate::config::Config::default();
        c.observation.encoding = Encoding::Area;
        c.observation.wall_clearance_m = Some(1000.0);
        let o = crate::sim::task::Task::from_config(&c).observer;
        assert_eq!(o.dim(), 7);
        let mut raw = [0.0; MAX_RAW_DIM];
        o.raw(
            (-24_000.0, 500.0, 0.0),
            (0.0, 0.0),
            &Conditions::default(),
            0,
            &mut raw,
        );
        let mut out = [0f32; 7];
        o.encode(&raw[..o.raw_dim()], &mut out);
        assert!((out[5] as f64 + (-1.0f64).exp()).abs() < 1e-7, "{out:?}");
        assert!((out[6] as f64 - (-24.5f64).exp()).abs() < 1e-7, "{out:?}");
    }

    /// The margins follow the wall features, one per maneuver, each the lookahead's
    /// margin one decision ahead over the scale, clipped, its sign kept.
    #[test]
    fn maneuver_margins_are_the_clipped_margins_one_decision_ahead() {
        let mut c = crate::config::Config::default();
        c.observation.encoding = Encoding::Area;
        c.observation.wall_clearance_m = Some(1000.0);
        c.observation.maneuver_margins_m = Some(1000.0);
        let task = crate::sim::task::Task::from_config(&c);
        let (o, walls) = (task.observer, task.wall_lookahead().unwrap());
        let n = task.maneuvers.len();
        assert_eq!((o.margins_at(), o.margins_dim(), o.dim()), (7, n, 7 + n));
        let (mut raw, mut out) = ([0.0; MAX_RAW_DIM], vec![0f32; o.dim()]);
        // 1.2 km from the North wall heading a little West of North: the hard left
        // turn keeps its circle 44 m inside, flying on straight does not.
        let pose = (o.half - 1200.0, 300.0, 0.2);
        o.raw(pose, (0.0, 0.0), &Conditions::default(), 0, &mut raw);
        o.encode(&raw[..o.raw_dim()], &mut out);
        let (mut safe, mut unsafe_) = (0, 0);
        for (a, &w) in walls.omegas().iter().enumerate() {
            let end = walls.fly(
                Pose {
                    x: pose.0,
                    z: pose.1,
                    psi: pose.2,
                },
                w,
            );
            let want = (walls.margin(end) / 1000.0).clamp(-1.0, 1.0);
            assert!((f64::from(out[7 + a]) - want).abs() < 1e-6, "{a}: {out:?}");
            if want >= 0.0 {
                safe += 1
            } else {
                unsafe_ += 1
            }
        }
        assert!(safe > 0 && unsafe_ > 0, "both kinds: {out:?}");
        // Clipped: at the centre every circle is km inside, beyond a wall km outside.
        for (x, want) in [(0.0, 1.0), (o.half + 3000.0, -1.0)] {
            o.raw(
                (x, 0.0, 0.0),
                (0.0, 0.0),
                &Conditions::default(),
                0,
                &mut raw,
            );
            o.encode(&raw[..o.raw_dim()], &mut out);
            assert!(out[7..7 + n].iter().all(|&v| v == want), "{x}: {out:?}");
        }
    }

    #[test]
    fn zone_clearance_is_the_subtended_half_angle_and_the_nearness() {
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
        assert!(
            close(zone_clearance(0.0, 2000.0, 1000.0), (1.0, 1.0)),
            "on the edge"
        );
        assert!(
            close(zone_clearance(-30.0, 2000.0, 1000.0), (1.0, 1.0)),
            "inside"
        );
        // Seen from 1 km outside a 1 km zone, its centre 2 km away: asin(1/2) = π/6.
        let (a, n) = zone_clearance(1000.0, 1000.0, 1000.0);
        assert!(close((a, n), (1.0 / 3.0, (-1.0f64).exp())), "{a} {n}");
        // A missing zone (radius 0) blocks no heading.
        assert_eq!(zone_clearance(70_000.0, 0.0, 1000.0).0, 0.0);
        // A ray from the UAV at the cone's edge grazes the zone; 1° inside, it enters;
        // 1° outside, it misses (the zone at the origin, the UAV r + e North of it).
        let (r, e) = (3000.0, 1700.0);
        let half = zone_clearance(e, r, 500.0).0 * FRAC_PI_2;
        let ray_miss = |off: f64| {
            let a = std::f64::consts::PI + half + off.to_radians();
            let far = (r + e + 20_000.0 * a.cos(), 20_000.0 * a.sin());
            crate::sim::mission::segment_distance((0.0, 0.0), (r + e, 0.0), far) - r
        };
        assert!(ray_miss(0.0).abs() < 1e-6, "{}", ray_miss(0.0));
        assert!(ray_miss(-1.0) < -1.0 && ray_miss(1.0) > 1.0);
    }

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
    }

    fn enc(e: Encoding, raw: &[f64]) -> Vec<f32> {
        let mut out = vec![0.0; e.dim()];
        plain(e).encode(raw, &mut out);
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
    fn every_encoding_is_periodic_in_its_angles() {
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
            let o = both(e, true);
            let raw = &[7000.0, 2.0, 5.5, 4000.0, -6000.0, 0.3, 40.0, 4.0][..];
            let raw = [&raw[..e.raw_dim()], &raw[5..]].concat();
            let mut base = vec![0.0; o.dim()];
            o.encode(&raw, &mut base);
            for k in [1, 2, o.psi_f_at(), o.wind_at() + 1] {
                let mut r = raw.clone();
                r[k] -= 3.0 * TAU;
                let mut got = vec![0.0; o.dim()];
                o.encode(&r, &mut got);
                assert!(
                    got.iter().zip(&base).all(|(a, b)| (a - b).abs() < 1e-5),
                    "{e:?} field {k}"
                );
            }
        }
    }

    #[test]
    fn raw_fields_come_from_the_position() {
        let o = plain(Encoding::Area);
        let mut raw = [0.0; MAX_RAW_DIM];
        o.raw(
            (-5000.0, 2000.0, -0.5),
            (0.0, 0.0),
            &Conditions::default(),
            0,
            &mut raw,
        );
        assert!((raw[0] - 5000f64.hypot(2000.0)).abs() < 1e-9);
        assert!((raw[1] - target_azimuth(-5000.0, 2000.0)).abs() < 1e-12);
        assert!((raw[2] - (TAU - 0.5)).abs() < 1e-12);
        assert_eq!((raw[3], raw[4]), (-5000.0, 2000.0));
        assert_eq!(Encoding::Area.raw_fields().len(), Encoding::Area.raw_dim());
    }

    fn both(encoding: Encoding, observed: bool) -> Observer {
        let mut c = crate::config::Config::default().scenario;
        c.approach.enabled = true;
        c.wind.enabled = true;
        c.wind.observed = observed;
        Observer::new(
            &ObservationConfig {
                encoding,
                wall_clearance_m: None,
                maneuver_margins_m: None,
            },
            AREA,
            200.0,
            &Scenario::from_config(&c, 1000.0),
            None,
        )
    }

    #[test]
    fn scenario_fields_follow_the_base_fields_and_encode_as_the_spec_says() {
        let o = both(Encoding::Relative, true);
        assert_eq!(
            o.raw_fields(),
            [
                "d_t_m",
                "psi_t_rad",
                "psi_rad",
                "psi_f_rad",
                "wind_mps",
                "wind_dir_rad"
            ]
        );
        assert_eq!((o.raw_dim(), o.dim()), (6, 9));
        let c = Conditions {
            psi_f: 1.0,
            wind_speed: 50.0,
            wind_dir: PI,
            ..Conditions::default()
        };
        let mut raw = [0.0; MAX_RAW_DIM];
        // 5 km South of the target (ψ_T = 0), heading West (ψ = π/2).
        o.raw((-5000.0, 0.0, PI / 2.0), (0.0, 0.0), &c, 0, &mut raw);
        assert_eq!(&raw[3..6], &[1.0, 50.0, PI]);
        let mut enc = vec![0.0; o.dim()];
        o.encode(&raw[..o.raw_dim()], &mut enc);
        let close = |a: f32, b: f64| (a as f64 - b).abs() < 1e-6;
        assert!(close(enc[3], (1.0 - PI / 2.0).sin()) && close(enc[4], (1.0 - PI / 2.0).cos()));
        assert!(close(enc[5], 1f64.sin()) && close(enc[6], 1f64.cos()));
        // Wind blowing South seen from a UAV heading West: across, towards its left
        // (ψ_W − ψ = +90°), 0.25·v0.
        assert!(close(enc[7], 0.0) && close(enc[8], 0.25), "{enc:?}");
        let hidden = both(Encoding::Area, false);
        assert_eq!((hidden.raw_dim(), hidden.dim()), (8, 9));
        assert!(hidden.raw_ranges()[7].contains("not read"));
    }
}
