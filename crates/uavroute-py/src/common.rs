//! What every binding shares: the config from Python's arguments, episode domains,
//! start rows (the columns `start_fields`), and the observation layout of a task
//! (field names, dims and the bounds of the Gymnasium spaces).

use numpy::PyReadonlyArray2;
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};
use std::path::Path;
use uavroute_sim::config::{Config, ConfigError, Encoding};
use uavroute_sim::seeding::Domain;
use uavroute_sim::sim::task::{Start, Task};

pub fn config_error(e: ConfigError) -> PyErr {
    PyValueError::new_err(e.0)
}

/// The config from a YAML file or YAML text (JSON is YAML), with `key.path=value`
/// overrides, validated exactly as `uavroute train --config … --set …` does.
pub fn load_config(
    path: Option<&str>,
    text: Option<&str>,
    overrides: &[String],
) -> PyResult<Config> {
    match (path, text) {
        (Some(p), _) => {
            if !Path::new(p).is_file() {
                return Err(PyFileNotFoundError::new_err(format!(
                    "config file '{p}' does not exist (give a YAML file such as configs/default.yaml, a dict, or None for the defaults)"
                )));
            }
            Config::load(Path::new(p), overrides).map_err(config_error)
        }
        (None, t) => Config::from_yaml(t.unwrap_or(""), overrides).map_err(config_error),
    }
}

pub fn parse_domain(name: &str) -> PyResult<Domain> {
    match name {
        "eval" => Ok(Domain::Eval),
        "heldout" => Ok(Domain::HeldOut),
        "train" => Ok(Domain::TrainEnvs),
        _ => Err(PyValueError::new_err(format!(
            "episode domain '{name}' is not one of eval (uavroute eval), heldout (the held-out set of training), train"
        ))),
    }
}

/// Columns of a start row: the pose, then what the scenarios draw per episode — on a
/// route the waypoints before the last (which is the target at the origin), with
/// zones each zone's centre and radius.
pub fn start_fields(task: &Task) -> Vec<String> {
    let sc = &task.scenario;
    let mut f: Vec<String> = ["north_m", "east_m", "heading_rad"]
        .map(String::from)
        .to_vec();
    if sc.approach.is_some() {
        f.push("psi_f_rad".into());
    }
    if sc.wind.is_some() {
        f.extend(["wind_mps".into(), "wind_dir_rad".into()]);
    }
    if let Some(r) = sc.route {
        for k in 1..r.waypoints {
            f.extend([format!("wp{k}_north_m"), format!("wp{k}_east_m")]);
        }
    }
    if let Some(z) = sc.zones {
        for k in 1..=z.count {
            f.extend([
                format!("zone{k}_north_m"),
                format!("zone{k}_east_m"),
                format!("zone{k}_radius_m"),
            ]);
        }
    }
    f
}

/// A start's row in [`start_fields`] order.
pub fn start_row(task: &Task, s: &Start) -> Vec<f64> {
    let sc = &task.scenario;
    let mut row = vec![s.x, s.z, s.psi];
    if sc.approach.is_some() {
        row.push(s.cond.psi_f);
    }
    if sc.wind.is_some() {
        row.extend([s.cond.wind_speed, s.cond.wind_dir]);
    }
    let m = &s.cond.mission;
    if let Some(r) = sc.route {
        for k in 0..r.waypoints - 1 {
            row.extend(m.waypoints[k]);
        }
    }
    if sc.zones.is_some() {
        for z in m.zones() {
            row.extend([z.north, z.east, z.radius]);
        }
    }
    row
}

/// Reads the mission columns of a start row from `row[k..]` into `s` (checked: radii
/// positive; the rest is the caller's geometry).
fn mission_of(task: &Task, row: &[f64], mut k: usize, s: &mut Start, i: usize) -> PyResult<()> {
    let m = &mut s.cond.mission;
    if let Some(r) = task.scenario.route {
        m.n_waypoints = r.waypoints as u8;
        for w in 0..r.waypoints - 1 {
            m.waypoints[w] = [row[k], row[k + 1]];
            k += 2;
        }
    }
    if let Some(z) = task.scenario.zones {
        m.n_zones = z.count as u8;
        for j in 0..z.count {
            if row[k + 2] <= 0.0 {
                return Err(PyValueError::new_err(format!(
                    "start {i}: zone{}_radius_m = {} must be > 0",
                    j + 1,
                    row[k + 2]
                )));
            }
            m.zones[j] = uavroute_sim::sim::mission::Zone {
                north: row[k],
                east: row[k + 1],
                radius: row[k + 2],
            };
            k += 3;
        }
    }
    Ok(())
}

/// Checks that `starts` is `(n, len(start_fields))` (any `n` when `n` is None).
pub fn check_starts_shape(
    task: &Task,
    starts: &PyReadonlyArray2<f64>,
    n: Option<usize>,
) -> PyResult<()> {
    use numpy::PyUntypedArrayMethods;
    let fields = start_fields(task);
    let shape = starts.shape();
    if shape[1] != fields.len() || n.is_some_and(|n| shape[0] != n) {
        let rows = n.map_or("n".to_string(), |n| n.to_string());
        return Err(PyValueError::new_err(format!(
            "starts has shape {shape:?}; give ({rows}, {}): {} per episode",
            fields.len(),
            fields.join(", ")
        )));
    }
    Ok(())
}

/// Row `i` of `starts` as a [`Start`], checked.
pub fn start_of(task: &Task, starts: &PyReadonlyArray2<f64>, i: usize) -> PyResult<Start> {
    start_of_row(task, &starts.as_array().row(i).to_vec(), i)
}

/// A start row (`start_fields` columns, `i` its number in messages) as a [`Start`],
/// checked: finite, the wind below v0, zone radii positive.
pub fn start_of_row(task: &Task, row: &[f64], i: usize) -> PyResult<Start> {
    let fields = start_fields(task);
    if !row.iter().all(|v| v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "start {i} = {row:?} must be finite ({})",
            fields.join(", ")
        )));
    }
    let mut s = Start::at(row[0], row[1], row[2]);
    let mut k = 3;
    if task.scenario.approach.is_some() {
        s.cond.psi_f = row[k];
        k += 1;
    }
    if let Some(w) = task.scenario.wind {
        let limit = task.v0;
        if !(0.0..limit).contains(&row[k]) {
            return Err(PyValueError::new_err(format!(
                "start {i}: wind_mps = {} must be in [0, v0 = {limit}) (max_speed of the config: {})",
                row[k], w.max_speed
            )));
        }
        s.cond.wind_speed = row[k];
        s.cond.wind_dir = row[k + 1];
        k += 2;
    }
    mission_of(task, row, k, &mut s, i)?;
    Ok(s)
}

/// Every row of `starts` (shape checked first).
pub fn starts_of(task: &Task, starts: &PyReadonlyArray2<f64>) -> PyResult<Vec<Start>> {
    use numpy::PyUntypedArrayMethods;
    check_starts_shape(task, starts, None)?;
    (0..starts.shape()[0])
        .map(|i| start_of(task, starts, i))
        .collect()
}

/// Names of the encoded observation's entries (the critic's input), in order, as
/// [`uavroute_sim::sim::observation::Observer::encode`] writes them.
pub fn obs_fields(task: &Task) -> Vec<String> {
    let o = &task.observer;
    let mut f: Vec<String> = base_obs_fields(o).into_iter().map(String::from).collect();
    // The maneuver margins follow the walls' nearness (before the scenario fields).
    let margins = task.maneuvers.names().into_iter().take(o.margins_dim());
    let at = o.margins_at();
    f.splice(at..at, margins.map(|m| format!("margin_{m}")));
    for k in 1..=o.lookahead {
        f.extend(["d_norm", "sin_dpsi", "cos_dpsi"].map(|x| format!("wp{k}_{x}")));
    }
    if o.waypoints > 0 {
        f.push("waypoints_left_share".into());
    }
    for k in 1..=o.zones {
        f.extend(
            ["edge_norm", "sin_dpsi", "cos_dpsi", "radius_norm"].map(|x| format!("zone{k}_{x}")),
        );
        if o.zone_clearance.is_some() {
            f.extend(["half_angle_norm", "near"].map(|x| format!("zone{k}_{x}")));
        }
    }
    debug_assert_eq!(f.len(), o.dim());
    f
}

/// The encoded fields before the mission ones, but the maneuver margins.
fn base_obs_fields(o: &uavroute_sim::sim::observation::Observer) -> Vec<&'static str> {
    let mut f = match o.encoding {
        Encoding::Paper => vec!["d_t_norm", "psi_t_turns", "psi_turns"],
        Encoding::Relative => vec!["d_t_norm", "sin_dpsi", "cos_dpsi"],
        Encoding::Area => vec![
            "d_t_norm",
            "sin_dpsi",
            "cos_dpsi",
            "dx_north_norm",
            "dz_east_norm",
        ],
    };
    if o.wall_clearance.is_some() {
        f.extend(["wall_north_near", "wall_east_near"]);
    }
    if o.approach {
        f.extend([
            "sin_psi_f_minus_psi",
            "cos_psi_f_minus_psi",
            "sin_psi_f_minus_psi_t",
            "cos_psi_f_minus_psi_t",
        ]);
    }
    if o.wind_observed {
        f.extend(["wind_tail", "wind_left"]);
    }
    if o.roll_observed {
        f.extend(["bank_norm", "roll_rate_norm"]);
    }
    f
}

/// Bounds of the encoded observation (`low`, `high`) and of the raw one, per field.
pub struct Bounds {
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    pub raw_low: Vec<f64>,
    pub raw_high: Vec<f64>,
}

/// The bounds of `task`'s observations (the Gymnasium spaces). An episode ends in the
/// decision that leaves the area, so positions stay within one decision's flight
/// (`(v0 + W_max)·dt`, the wind's drift included) of it while every maneuver is level;
/// a library with climbs or speed changes gets unbounded distances and positions.
/// Angles are wrapped to [0, 2π), sines and cosines in [−1, 1], the observed wind
/// within `W_max/v0`, the bank within ±π/2 and the roll rate within its limit.
pub fn bounds(task: &Task) -> Bounds {
    let o = &task.observer;
    let w_max = task
        .scenario
        .wind
        .map_or(0.0, |w| w.speed.unwrap_or(w.max_speed));
    let all_level = task.maneuvers.maneuvers.iter().all(|m| m.level);
    let p = if all_level {
        (task.half + (task.v0 + w_max) * task.dt) * (1.0 + 1e-6)
    } else {
        f64::INFINITY
    };
    // From the centre, or (on a route, to a zone) between two points of the area.
    let d = p.hypot(p);
    let far = 2.0 * d;
    let d = if o.waypoints > 0 { far } else { d };
    let area = o.encoding == Encoding::Area;
    let mut raw_low = vec![0.0, 0.0, 0.0];
    let mut raw_high = vec![d, TAU, TAU];
    let dn = d / o.d_max;
    let (mut low, mut high) = match o.encoding {
        Encoding::Paper => (vec![0.0, 0.0, 0.0], vec![dn, 1.0, 1.0]),
        Encoding::Relative | Encoding::Area => (vec![0.0, -1.0, -1.0], vec![dn, 1.0, 1.0]),
    };
    if area {
        let pn = p / o.half;
        raw_low.extend([-p, -p]);
        raw_high.extend([p, p]);
        low.extend([-pn, -pn]);
        high.extend([pn, pn]);
    }
    if o.wall_clearance.is_some() {
        low.extend([-1.0, -1.0]);
        high.extend([1.0, 1.0]);
    }
    low.extend(vec![-1.0; o.margins_dim()]);
    high.extend(vec![1.0; o.margins_dim()]);
    if o.approach {
        raw_low.push(0.0);
        raw_high.push(TAU);
        low.extend([-1.0; 4]);
        high.extend([1.0; 4]);
    }
    if o.wind {
        raw_low.extend([0.0, 0.0]);
        raw_high.extend([w_max, TAU]);
    }
    if o.wind_observed {
        let wn = w_max / o.v0;
        low.extend([-wn, -wn]);
        high.extend([wn, wn]);
    }
    // Roll dynamics: the bank stays within ±π/2, the roll rate within the fastest
    // rate limit the episodes draw; the encoding divides both by π/2.
    let rate = task
        .scenario
        .roll
        .map_or(0.0, |r| r.max_rate[0].max(r.max_rate[1]));
    if o.roll {
        raw_low.extend([-FRAC_PI_2, -rate]);
        raw_high.extend([FRAC_PI_2, rate]);
    }
    if o.roll_observed {
        let rn = rate / FRAC_PI_2;
        low.extend([-1.0, -rn]);
        high.extend([1.0, rn]);
    }
    if o.waypoints > 0 {
        for _ in 0..o.lookahead {
            raw_low.extend([0.0, 0.0]);
            raw_high.extend([d, TAU]);
            low.extend([0.0, -1.0, -1.0]);
            high.extend([dn, 1.0, 1.0]);
        }
        raw_low.push(1.0);
        raw_high.push(o.waypoints as f64);
        low.push(1.0 / o.waypoints as f64);
        high.push(1.0);
    }
    // The edge distance is negative in the observation that ends an episode inside a
    // zone (at most one radius).
    let r_max = task.scenario.zones.map_or(0.0, |z| z.radius[1]);
    for _ in 0..o.zones {
        raw_low.extend([-r_max, 0.0, 0.0]);
        raw_high.extend([far, TAU, r_max]);
        low.extend([-r_max / o.half, -1.0, -1.0, 0.0]);
        high.extend([far / o.half, 1.0, 1.0, r_max / o.half]);
        if o.zone_clearance.is_some() {
            low.extend([0.0, 0.0]);
            high.extend([1.0, 1.0]);
        }
    }
    debug_assert_eq!((low.len(), raw_low.len()), (o.dim(), o.raw_dim()));
    Bounds {
        low,
        high,
        raw_low,
        raw_high,
    }
}

/// Encodes `n` raw rows (f32, `raw_dim` wide) into `out` (`n·dim`).
pub fn encode_rows(task: &Task, raw: &[f32], out: &mut Vec<f32>) {
    let (r, d) = (task.raw_dim(), task.obs_dim());
    let n = raw.len() / r;
    out.resize(n * d, 0.0);
    let mut row = [0.0f64; uavroute_sim::sim::observation::MAX_RAW_DIM];
    for i in 0..n {
        for (dst, &src) in row.iter_mut().zip(&raw[i * r..(i + 1) * r]) {
            *dst = f64::from(src);
        }
        task.observer
            .encode(&row[..r], &mut out[i * d..(i + 1) * d]);
    }
}
