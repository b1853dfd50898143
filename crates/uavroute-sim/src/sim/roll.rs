//! Roll dynamics (SPEC §12.1): the bank φ follows the maneuver's bank command φ_c
//! through a pure delay δ, a first-order lag τ and a roll-rate limit p_max,
//!
//! ```text
//! φ̇ = clamp((φ_c − φ)/τ, −p_max, p_max),
//! ```
//!
//! and the heading turns at the actual bank, `ψ̇ = −g·tan φ / v` (a coordinated level
//! turn; γ > 0 turns right, SPEC §1). The model and its fit to the JSBSim F-16 are in
//! docs/jsbsim.md.
//!
//! φ(t) has a closed form (a rate-limited ramp, then the exponential approach), so the
//! bank is exact; the ground track integrates the turn rate at the exact banks of each
//! substep's ends and middle (Simpson, error O(h⁵) per substep), and once the bank has
//! settled on its command the rest of the decision is one exact arc: the instant-bank
//! limit (τ → 0, p_max → ∞, δ = 0) is SPEC §1's closed form.

use crate::sim::flight::arc_displacement;

/// Bank error below which the bank counts as settled on its command, rad.
const SETTLED: f64 = 1e-6;

/// One episode's roll parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollModel {
    /// Lag time constant τ, s.
    pub tau: f64,
    /// Roll-rate limit p_max, rad/s.
    pub max_rate: f64,
    /// Delay δ of a new command, s.
    pub delay: f64,
}

/// Horizontal pose and bank of a UAV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BankedPose {
    pub x: f64,
    pub z: f64,
    pub psi: f64,
    pub bank: f64,
}

impl RollModel {
    /// The bank `t` seconds after it was `phi` under command `cmd`.
    pub fn bank_after(&self, phi: f64, cmd: f64, t: f64) -> f64 {
        let (e, p, tau) = (cmd - phi, self.max_rate, self.tau);
        let (sign, err) = (e.signum(), e.abs());
        // Rate-limited while the lag would ask for more than p_max: |e| > p_max·τ.
        let ramp = ((err - p * tau) / p).max(0.0);
        if t <= ramp {
            return phi + sign * p * t;
        }
        if tau == 0.0 {
            return cmd;
        }
        let left = err.min(p * tau);
        cmd - sign * left * (-(t - ramp) / tau).exp()
    }

    /// The roll rate at bank `phi` under command `cmd`, rad/s.
    pub fn roll_rate(&self, phi: f64, cmd: f64) -> f64 {
        let e = cmd - phi;
        if e.abs() <= SETTLED {
            0.0
        } else if self.tau == 0.0 {
            e.signum() * self.max_rate
        } else {
            (e / self.tau).clamp(-self.max_rate, self.max_rate)
        }
    }

    /// Length of the rate-limited ramp from `phi` towards `cmd`, s.
    fn ramp_time(&self, phi: f64, cmd: f64) -> f64 {
        (((cmd - phi).abs() - self.max_rate * self.tau) / self.max_rate).max(0.0)
    }

    /// Time until the bank is within [`SETTLED`] of `cmd`, s.
    fn settle_time(&self, phi: f64, cmd: f64) -> f64 {
        let (err, p, tau) = ((cmd - phi).abs(), self.max_rate, self.tau);
        if err <= SETTLED {
            return 0.0;
        }
        let ramp = ((err - p * tau) / p).max(0.0);
        let left = err.min(p * tau);
        if tau == 0.0 || left <= SETTLED {
            ramp
        } else {
            ramp + tau * (left / SETTLED).ln()
        }
    }

    /// Flies `pose` for `duration` s under command `cmd` at speed `v`, with substeps of
    /// at most `h_max` s while the bank moves. In each substep the turn rate
    /// `ω(t) = −g·tan φ(t)/v` is taken at the exact banks of its ends and middle; the
    /// heading is the integral of their quadratic, and the position Simpson's rule on
    /// `v·(cos ψ, −sin ψ)` (both O(h⁵) per substep).
    pub fn fly(&self, pose: &mut BankedPose, cmd: f64, v: f64, g: f64, duration: f64, h_max: f64) {
        self.fly_traced(pose, cmd, v, g, duration, h_max, &mut |_| {});
    }

    /// [`Self::fly`], handing each [`Piece`] of the track to `visit` in flight order:
    /// the zone test of SPEC §13.2 on the rolling track reads them.
    #[allow(clippy::too_many_arguments)]
    pub fn fly_traced(
        &self,
        pose: &mut BankedPose,
        cmd: f64,
        v: f64,
        g: f64,
        duration: f64,
        h_max: f64,
        visit: &mut impl FnMut(Piece),
    ) {
        let moving = self.settle_time(pose.bank, cmd).min(duration);
        if moving > 0.0 {
            let (phi0, p, tau) = (pose.bank, self.max_rate, self.tau);
            let sign = (cmd - phi0).signum();
            // The bank has a kink where the ramp ends: substeps never straddle it.
            let ramp = self.ramp_time(phi0, cmd).min(moving);
            let mut clock = Clock {
                t: 0.0,
                v,
                g,
                visit,
            };
            if ramp > 0.0 {
                let (k, h) = substeps(ramp, h_max);
                clock.simpson_steps(pose, |i| phi0 + sign * p * 0.5 * h * f64::from(i), k, h);
            }
            if moving > ramp {
                // φ = cmd − sign·left·e^(−(t − ramp)/τ): smooth, so twice the substep;
                // the exponential at the half-steps is a geometric sequence.
                let left = (cmd - phi0).abs().min(p * tau);
                let (k, h) = substeps(moving - ramp, 2.0 * h_max);
                let q = (-0.5 * h / tau).exp();
                clock.simpson_steps(pose, |i| cmd - sign * left * q.powi(i as i32), k, h);
            }
            pose.bank = self.bank_after(phi0, cmd, moving);
        }
        let rest = duration - moving;
        if rest > 0.0 {
            pose.bank = cmd;
            let omega = -g * cmd.tan() / v;
            visit(Piece::Arc {
                start: (pose.x, pose.z, pose.psi),
                omega,
                t0: moving,
                t: rest,
            });
            let h0 = pose.psi.sin_cos();
            let psi1 = pose.psi + omega * rest;
            let (dx, dz) = arc_displacement(v, omega, rest, h0, psi1.sin_cos());
            pose.x += dx;
            pose.z += dz;
            pose.psi = psi1;
        }
    }
}

/// A piece of a flown track, air-relative, `t0` s after the flight began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// A substep of `h` s while the bank moves, as the chord between its ends
    /// (North, East). The track bows from its chord by at most `a·h²/8`, `a` the
    /// largest lateral acceleration `g·tan φ` on it (0.9 m for a 0.5 s substep at 3 g).
    Chord {
        from: (f64, f64),
        to: (f64, f64),
        t0: f64,
        h: f64,
    },
    /// The settled rest: the exact level arc from `start` (North, East, ψ) at turn rate
    /// `omega` for `t` s.
    Arc {
        start: (f64, f64, f64),
        omega: f64,
        t0: f64,
        t: f64,
    },
}

/// The time since a traced flight began, and where its pieces go.
struct Clock<'a, F: FnMut(Piece)> {
    t: f64,
    v: f64,
    g: f64,
    visit: &'a mut F,
}

impl<F: FnMut(Piece)> Clock<'_, F> {
    /// Flies `pose` for `k` substeps of `h` s, the bank at half-step `i` being
    /// `bank(i)`: the heading integrates the quadratic through the turn rates
    /// `−g·tan φ/v` at each substep's ends and middle, the position is Simpson's rule
    /// on `v·(cos ψ, −sin ψ)`. Each substep is one [`Piece::Chord`].
    fn simpson_steps(&mut self, pose: &mut BankedPose, bank: impl Fn(u32) -> f64, k: u32, h: f64) {
        let (v, g) = (self.v, self.g);
        let rate = |i: u32| -g * bank(i).tan() / v;
        let mut w0 = rate(0);
        let (mut s0, mut c0) = pose.psi.sin_cos();
        for j in 0..k {
            let (wm, w1) = (rate(2 * j + 1), rate(2 * j + 2));
            let psi_m = pose.psi + h * (5.0 * w0 + 8.0 * wm - w1) / 24.0;
            let psi_1 = pose.psi + h * (w0 + 4.0 * wm + w1) / 6.0;
            let ((sm, cm), (s1, c1)) = (psi_m.sin_cos(), psi_1.sin_cos());
            let from = (pose.x, pose.z);
            pose.x += v * h * (c0 + 4.0 * cm + c1) / 6.0;
            pose.z -= v * h * (s0 + 4.0 * sm + s1) / 6.0;
            pose.psi = psi_1;
            (self.visit)(Piece::Chord {
                from,
                to: (pose.x, pose.z),
                t0: self.t,
                h,
            });
            self.t += h;
            (w0, s0, c0) = (w1, s1, c1);
        }
    }
}

/// `k` equal substeps of at most `h_max` covering `span`, and their length.
fn substeps(span: f64, h_max: f64) -> (u32, f64) {
    let k = (span / h_max).ceil().max(1.0);
    (k as u32, span / k)
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;
    const V: f64 = 200.0;

    fn f16() -> RollModel {
        RollModel {
            tau: 0.12,
            max_rate: 97f64.to_radians(),
            delay: 0.0,
        }
    }

    /// Euler integration of φ̇ = clamp((φ_c − φ)/τ, ±p) and of the pose at 1 µs.
    fn by_hand(m: &RollModel, start: BankedPose, cmd: f64, t: f64) -> BankedPose {
        let (mut p, dt) = (start, 1e-6);
        for _ in 0..(t / dt).round() as u64 {
            let rate = ((cmd - p.bank) / m.tau).clamp(-m.max_rate, m.max_rate);
            let omega = -G * p.bank.tan() / V;
            p.x += V * p.psi.cos() * dt;
            p.z -= V * p.psi.sin() * dt;
            p.psi += omega * dt;
            p.bank += rate * dt;
        }
        p
    }

    #[test]
    fn step_responses_match_hand_integration() {
        let hard = (1.0f64 / 3.0).acos();
        let start = |bank| BankedPose {
            x: 0.0,
            z: 0.0,
            psi: 0.3,
            bank,
        };
        for (from, to) in [(0.0, hard), (-hard, hard), (hard, 0.0), (0.0, -0.5 * hard)] {
            let m = f16();
            for t in [0.1, 0.5, 1.0, 2.0] {
                let want = by_hand(&m, start(from), to, t);
                let phi = m.bank_after(from, to, t);
                assert!(
                    (phi - want.bank).abs() < 1e-5,
                    "{from}->{to} at {t}: {phi} vs {}",
                    want.bank
                );
                let mut got = start(from);
                m.fly(&mut got, to, V, G, t, 0.25);
                assert!((got.bank - want.bank).abs() < 1e-5);
                assert!((got.psi - want.psi).abs() < 2e-4, "ψ {from}->{to} at {t}");
                let off = (got.x - want.x).hypot(got.z - want.z);
                assert!(off < 0.05, "{from}->{to} at {t}: {off} m");
            }
        }
    }

    #[test]
    fn the_roll_rate_never_exceeds_its_limit() {
        let m = f16();
        let hard = (1.0f64 / 3.0).acos();
        for (from, to) in [(-hard, hard), (hard, -hard), (0.0, hard), (0.3, 0.31)] {
            let (mut prev, dt) = (from, 1e-3);
            for k in 1..4000 {
                let phi = m.bank_after(from, to, f64::from(k) * dt);
                assert!((phi - prev).abs() <= m.max_rate * dt * (1.0 + 1e-9));
                assert!(m.roll_rate(phi, to).abs() <= m.max_rate);
                prev = phi;
            }
            assert!((prev - to).abs() < 1e-6, "settles on the command");
        }
    }

    #[test]
    fn the_instant_limit_is_the_closed_form_arc() {
        let m = RollModel {
            tau: 0.0,
            max_rate: 1e12,
            delay: 0.0,
        };
        let hard = (1.0f64 / 3.0).acos();
        let mut p = BankedPose {
            x: 100.0,
            z: -50.0,
            psi: 1.0,
            bank: -hard,
        };
        m.fly(&mut p, hard, V, G, 1.0, 0.25);
        let omega = -G * hard.tan() / V;
        let (dx, dz) = arc_displacement(V, omega, 1.0, 1f64.sin_cos(), (1.0 + omega).sin_cos());
        assert!((p.x - 100.0 - dx).abs() < 1e-6 && (p.z + 50.0 - dz).abs() < 1e-6);
        assert_eq!(p.bank, hard);
    }
}
