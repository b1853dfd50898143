//! The walls one decision ahead for an aircraft that rolls (SPEC §12.1): the rolling
//! wall shield's margins, the instant-bank [`crate::sim::walls`] test redone with the
//! roll-in.
//!
//! With roll dynamics a hard turn begins only after the command delay and the roll-in,
//! so the circle it settles on lies further ahead than the instant bank's, and the
//! path bulges outward on the way (80–100 m at the F-16's fit, docs/jsbsim.md). The
//! margin of a maneuver is therefore flown, not taken in closed form: the command in
//! flight for the delay, then one decision of the maneuver, then (its own delay after
//! the decision) the hardest turn of either side until the bank has settled
//! ([`ROLL_IN_S`]); the margin is how far inside the walls the better side stays,
//! along that path (every [`SAMPLE_S`]) and on the circle it settles on.
//!
//! Such a circle can be flown for ever, and the next decision's hard-turn branch of the
//! same side is the same flight, so from a state where some maneuver has a margin ≥ 0
//! a maneuver with a margin ≥ 0 leaves a state where one has, for the aircraft flown
//! (the rolling safety filter, `crate::filter`, also allows pursuit's winning choice): the slowest
//! the configured roll ranges allow ([`crate::sim::scenario::Roll::slowest`]: the
//! longest delay and lag, the lowest rate limit), whose roll-in bulges furthest. For it
//! the invariant is exact; for a faster aircraft (the JSBSim F-16 sits near the centre)
//! the margins are pessimistic but not a bound: one that rolls faster into a turn
//! towards a wall can end where the slow one would not.

//!
//! The command in flight is the previous decision's bank: the safety filter
//! (`crate::filter`) remembers it, or is told it by the JSBSim env.

use crate::sim::dubins::Pose;
use crate::sim::roll::{BankedPose, RollModel};
use crate::sim::task::Task;
use crate::sim::walls::circle_clearance;
use crate::sim::zone_paths::{ring_clearance, Circle};

/// How long the lookahead lets a hard turn roll in before it takes the bank as settled
/// and the path as the turn's circle, s: a full reversal of the F-16 fit settles in
/// ≈ 1.8 s (docs/jsbsim.md); 2.5 s leaves the slowest configured aircraft < 0.001 rad.
pub const ROLL_IN_S: f64 = 2.5;

/// Spacing of the path points checked against the walls, s (10 m at 200 m/s: a turn's
/// path bulges < 0.1 m between them).
pub const SAMPLE_S: f64 = 0.1;

/// The rolling lookahead of a task with roll dynamics and a level library.
#[derive(Debug, Clone, PartialEq)]
pub struct RollingWallLookahead {
    /// Half the area's side: the walls are at |x| = half and |z| = half.
    half: f64,
    v0: f64,
    g: f64,
    dt: f64,
    /// Integration substep while the bank moves ([`crate::config::ROLL_STEP_S`]), s.
    step: f64,
    /// Bank command of each maneuver, rad (> 0 right).
    banks: Vec<f64>,
    /// The hardest bank of each side the library has, rad.
    hard: Vec<f64>,
    /// The aircraft flown: the slowest of the ranges ([`Self::at_centre`]: the centre).
    model: RollModel,
    /// The aircraft at the centre of the ranges (the keep rule's).
    centre: RollModel,
}

impl RollingWallLookahead {
    /// The lookahead of `task`: `None` without roll dynamics or with a maneuver that
    /// is no level coordinated turn (the roll model flies only those).
    pub fn of(task: &Task) -> Option<RollingWallLookahead> {
        let roll = task.scenario.roll?;
        let m = &task.maneuvers.maneuvers;
        if m.iter().any(|m| !m.level) {
            return None;
        }
        let banks: Vec<f64> = m.iter().map(|m| m.controls.gamma).collect();
        let right = banks.iter().copied().fold(0.0, f64::max);
        let left = banks.iter().copied().fold(0.0, f64::min);
        Some(RollingWallLookahead {
            half: task.half,
            v0: task.v0,
            g: task.g,
            dt: task.dt,
            step: roll.step,
            hard: [right, left].into_iter().filter(|&b| b != 0.0).collect(),
            banks,
            model: roll.slowest(),
            centre: roll.centre(),
        })
    }

    /// The aircraft the lookahead flies.
    pub fn model(&self) -> RollModel {
        self.model
    }

    /// The same lookahead flying the aircraft at the centre of the ranges instead of
    /// the slowest (the safety filter's keep rule, `crate::filter`).
    pub fn at_centre(&self) -> RollingWallLookahead {
        RollingWallLookahead {
            model: self.centre,
            ..self.clone()
        }
    }

    /// Bank command of each maneuver, rad.
    pub fn banks(&self) -> &[f64] {
        &self.banks
    }

    /// One decision of bank `cmd` flown by [`Self::model`] from `pose`, with the bank
    /// `pending` in flight for the delay (as the env flies a decision).
    pub fn fly_decision(&self, pose: &mut BankedPose, pending: f64, cmd: f64) {
        let delay = self.model.delay.min(self.dt);
        self.model
            .fly(pose, pending, self.v0, self.g, delay, self.step);
        self.model
            .fly(pose, cmd, self.v0, self.g, self.dt - delay, self.step);
    }

    /// Whether `p` is inside the area (the episode's test at a decision's end).
    pub fn inside(&self, p: &BankedPose) -> bool {
        self.clearance(p, &[]) >= 0.0
    }

    /// Clearance of the walls and of the edges of `zones` at `p`, m (< 0 outside the
    /// area or inside a zone).
    fn clearance(&self, p: &BankedPose, zones: &[Circle]) -> f64 {
        zones
            .iter()
            .map(|c| (p.x - c.x).hypot(p.z - c.z) - c.r)
            .fold(self.half - p.x.abs().max(p.z.abs()), f64::min)
    }

    /// Flies `pose` for `duration` s under `cmd`, returning the smallest clearance at
    /// the points every [`SAMPLE_S`] (the end included).
    fn fly_checked(&self, pose: &mut BankedPose, cmd: f64, duration: f64, zones: &[Circle]) -> f64 {
        let k = (duration / SAMPLE_S).round().max(1.0);
        let h = duration / k;
        let mut worst = f64::INFINITY;
        for _ in 0..k as u32 {
            self.model.fly(pose, cmd, self.v0, self.g, h, self.step);
            worst = worst.min(self.clearance(pose, zones));
        }
        worst
    }

    /// Margin of the hard turn of bank `hard` begun the decision after `pose` (at the
    /// end of the maneuver of bank `cmd`): the path's and the settled circle's
    /// clearance, whichever is smaller.
    fn hard_turn_margin(&self, mut pose: BankedPose, cmd: f64, hard: f64, zones: &[Circle]) -> f64 {
        let mut worst = self.fly_checked(&mut pose, cmd, self.model.delay, zones);
        worst = worst.min(self.fly_checked(&mut pose, hard, ROLL_IN_S, zones));
        let r = self.v0 * self.v0 / (self.g * hard.abs().tan());
        let end = Pose {
            x: pose.x,
            z: pose.z,
            psi: pose.psi,
        };
        // A bank > 0 turns right (side −1): its centre r along the right normal.
        let side = -hard.signum();
        let (s, c) = end.psi.sin_cos();
        let centre = (end.x - side * r * s, end.z - side * r * c);
        worst
            .min(circle_clearance(self.half, end, side, r))
            .min(ring_clearance(centre, r, zones))
    }

    /// Whether every maneuver's margin at `pose` is ≥ 0 without flying them: the
    /// margins fly `dt + delay + ROLL_IN_S` at v0 and then a circle of at most the
    /// gentler hard turn's radius, so a pose further from every wall than that flight
    /// and the circle's diameter (1 m spare for rounding) keeps them all inside. Most
    /// decisions are in the open, where this makes the filter cost nothing.
    pub fn surely_clear(&self, pose: &BankedPose) -> bool {
        if self.hard.is_empty() {
            return false; // no circle to fly: every margin is −∞
        }
        let r = self
            .hard
            .iter()
            .map(|h| self.v0 * self.v0 / (self.g * h.abs().tan()))
            .fold(0.0, f64::max);
        let reach = self.v0 * (self.dt + self.model.delay + ROLL_IN_S) + 2.0 * r + 1.0;
        self.clearance(pose, &[]) > reach
    }

    /// Each maneuver's margin, into `out`, for a UAV at `pose` (its bank included)
    /// whose roll is heading for the bank `command` (the previous decision's, in
    /// flight for the delay): ≥ 0 when after one decision of it the UAV can still turn
    /// onto a circle inside the walls.
    pub fn margins(&self, pose: BankedPose, command: f64, out: &mut [f64]) {
        self.margins_around(pose, command, &[], out);
    }

    /// [`Self::margins`] with the no-fly `zones` (the area's frame) as walls too: the
    /// path and the settled circle must stay out of them as well (`zone_route_search`
    /// with roll dynamics).
    pub fn margins_around(
        &self,
        pose: BankedPose,
        command: f64,
        zones: &[Circle],
        out: &mut [f64],
    ) {
        assert_eq!(out.len(), self.banks.len(), "one margin per maneuver");
        // The delay within one decision, as the env flies it (`fly_decision`).
        let delay = self.model.delay.min(self.dt);
        let mut start = pose;
        let before = self.fly_checked(&mut start, command, delay, zones);
        for (m, &cmd) in out.iter_mut().zip(&self.banks) {
            let mut end = start;
            let during = self.fly_checked(&mut end, cmd, self.dt - delay, zones);
            let after = self
                .hard
                .iter()
                .map(|&h| self.hard_turn_margin(end, cmd, h, zones))
                .fold(f64::NEG_INFINITY, f64::max);
            *m = before.min(during).min(after);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::sim::batch::{EnvBatch, StepOut};
    use crate::sim::task::{Outcome, Start};
    use rand::{Rng, SeedableRng};

    /// configs/f16.yaml's roll ranges (the lookahead flies their slowest aircraft).
    fn f16_config() -> Config {
        let mut c = Config::default();
        c.scenario.roll.enabled = true;
        c.scenario.roll.tau_s = [0.09, 0.16];
        c.scenario.roll.max_rate_deg_s = [85.0, 110.0];
        c.scenario.roll.delay_s = [0.20, 0.34];
        c
    }

    fn lookahead() -> RollingWallLookahead {
        RollingWallLookahead::of(&Task::from_config(&f16_config())).unwrap()
    }

    #[test]
    fn it_applies_only_with_roll_dynamics() {
        assert!(RollingWallLookahead::of(&Task::from_config(&Config::default())).is_none());
        let w = lookahead();
        let m = w.model();
        assert!((m.tau - 0.16).abs() < 1e-12 && (m.delay - 0.34).abs() < 1e-12);
        assert!((m.max_rate - 85f64.to_radians()).abs() < 1e-12);
    }

    /// The shortcut never says "clear" where a flown margin is < 0: on poses whose
    /// clearance lies around the bound, every one it passes has every margin ≥ 0.
    #[test]
    fn surely_clear_poses_have_every_margin_nonnegative() {
        let w = lookahead();
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let (mut clear, mut out) = (0, vec![0.0; w.banks.len()]);
        for _ in 0..2000 {
            let inset = rng.gen_range(0.0..6000.0);
            let pose = BankedPose {
                x: w.half - inset,
                z: rng.gen_range(-0.5..0.5) * w.half,
                psi: rng.gen_range(0.0..std::f64::consts::TAU),
                bank: w.banks[rng.gen_range(0..w.banks.len())],
            };
            if w.surely_clear(&pose) {
                clear += 1;
                w.margins(pose, w.banks[rng.gen_range(0..w.banks.len())], &mut out);
                assert!(out.iter().all(|&m| m >= 0.0), "{pose:?}: {out:?}");
            }
        }
        assert!(clear > 300 && clear < 1900, "{clear}");
    }

    /// Far from the walls every margin is the area less a hard circle and the flight
    /// to it; heading at a wall from 500 m, no maneuver leaves a circle inside, and
    /// flying along it, the turn away from it does.
    #[test]
    fn the_margins_see_the_roll_in() {
        let w = lookahead();
        let mut out = vec![0.0; w.banks.len()];
        let at = |x, z, psi, bank| BankedPose { x, z, psi, bank };
        w.margins(at(0.0, 0.0, 0.3, 0.0), 0.0, &mut out);
        assert!(
            out.iter().all(|&m| m > w.half - 4000.0 && m < w.half),
            "{out:?}"
        );
        w.margins(at(w.half - 500.0, 0.0, 0.0, 0.0), 0.0, &mut out);
        assert!(
            out.iter().all(|&m| m < 0.0),
            "heading North at the North wall: {out:?}"
        );
        // Heading West along the North wall, 1500 m inside: the hard left turn
        // (towards the South, ψ increasing) keeps the circle inside; the right
        // one would cross the wall.
        w.margins(
            at(w.half - 1500.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0),
            0.0,
            &mut out,
        );
        let (right, left) = (1, 2);
        assert!(out[left] > 0.0, "{out:?}");
        assert!(out[right] < out[left], "{out:?}");
    }

    /// 6 km from a wall, heading at it, every maneuver's margin with the roll-in is
    /// smaller than the instant bank's by about the roll-in's bulge (50–500 m).
    #[test]
    fn the_roll_in_costs_margin_over_the_instant_bank() {
        let t = Task::from_config(&f16_config());
        let w = RollingWallLookahead::of(&t).unwrap();
        let level = t.wall_lookahead().unwrap();
        let p = crate::sim::dubins::Pose {
            x: w.half - 6000.0,
            z: 0.0,
            psi: 0.0,
        };
        let mut instant = vec![0.0; w.banks.len()];
        level.margins_after(p, &mut instant);
        let mut rolling = vec![0.0; w.banks.len()];
        w.margins(
            BankedPose {
                x: p.x,
                z: p.z,
                psi: p.psi,
                bank: 0.0,
            },
            0.0,
            &mut rolling,
        );
        for (a, (&i, &r)) in instant.iter().zip(&rolling).enumerate() {
            let lost = i - r;
            assert!(
                lost > 50.0 && lost < 500.0,
                "maneuver {a}: {i} instant vs {r} rolling"
            );
        }
    }

    /// The shield's invariant, in the env itself (flying the aircraft the lookahead
    /// assumes) with the command in flight known (the previous decision's, as
    /// `shielded_pursuit` knows it; what a policy of raw rows reads is
    /// `the_command_in_flight_is_read_from_bank_and_roll_rate`): from random
    /// starts near a wall where some maneuver has a margin ≥ 0, a random such maneuver
    /// leaves a state whose best margin is ≥ 0 but for the difference of the two
    /// flights' samples (< 1 m), and the UAV never leaves the area, over 60 decisions.
    #[test]
    fn a_shielded_flight_never_leaves_the_area() {
        let mut cfg = f16_config();
        // Every episode flies the slowest aircraft of configs/f16.yaml's ranges.
        cfg.scenario.roll.tau_s = [0.16, 0.16];
        cfg.scenario.roll.max_rate_deg_s = [85.0, 85.0];
        cfg.scenario.roll.delay_s = [0.34, 0.34];
        cfg.env.d_min = 1.0; // a pass near the target does not end the flight
        let task = Task::from_config(&cfg);
        let w = RollingWallLookahead::of(&task).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut margins = vec![0.0; w.banks.len()];
        // The maneuvers with a margin ≥ 0, and the best margin.
        let mut allowed = |b: &EnvBatch, command: f64| {
            let (bank, _) = b.attitude(0);
            let s = b.flight_state(0);
            let pose = BankedPose {
                x: s.x,
                z: s.z,
                psi: s.psi,
                bank,
            };
            w.margins(pose, command, &mut margins);
            // Where none is (the two flights' samples differ by < 1 m), the one with
            // the most room: what this test's policy flies.
            let best = margins.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let ok: Vec<usize> = (0..margins.len())
                .filter(|&a| margins[a] >= best.min(0.0))
                .collect();
            (ok, best)
        };
        let (mut flights, mut decisions) = (0, 0);
        while flights < 100 {
            let along = rng.gen_range(-1.0..1.0) * (w.half - 300.0);
            let across =
                (w.half - rng.gen_range(300.0..3000.0)) * if rng.gen() { 1.0 } else { -1.0 };
            let (x, z) = if rng.gen() {
                (along, across)
            } else {
                (across, along)
            };
            let start = Start::at(x, z, rng.gen_range(0.0..std::f64::consts::TAU));
            let mut b = EnvBatch::with_starts(task.clone(), 1, vec![start]);
            if allowed(&b, 0.0).1 < 0.0 {
                continue;
            }
            flights += 1;
            let (mut out, mut command) = (StepOut::default(), 0.0);
            for k in 0..60 {
                let (ok, best) = allowed(&b, command);
                assert!(
                    best > -1.0,
                    "flight {flights}, decision {k}: best margin {best} m"
                );
                let a = ok[rng.gen_range(0..ok.len())];
                b.step(&[a], &mut out);
                command = w.banks[a];
                decisions += 1;
                if let Some(end) = out.finished.first() {
                    assert_eq!(
                        end.outcome,
                        Outcome::Success,
                        "flight {flights}, decision {k}"
                    );
                    break;
                }
            }
        }
        assert!(decisions > 3000, "{decisions} shielded decisions");
    }
}
