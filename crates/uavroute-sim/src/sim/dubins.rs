//! Dubins paths (Dubins 1957): the shortest paths of bounded curvature between two
//! poses are one of six words of arcs (L, R) at the minimum radius and straight
//! segments (S): LSL, RSR, LSR, RSL, RLR, LRL. The closed forms follow Shkel &
//! Lumelsky (2001, "Classification of the Dubins set"), in the normalised frame where
//! the start is at the origin of the line to the goal.
//!
//! Used by the approach scenario (SPEC §10.1): the Dubins follower baseline and the
//! approach reference. Poses are in the task's frame (x North, z East, ψ from North,
//! positive West; left turns raise ψ); internally the plane is `(X, Y) = (x, −z)`, in
//! which ψ is the usual counter-clockwise angle from +X.

use std::f64::consts::TAU;

/// A horizontal pose: North, East (m) and heading ψ (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub z: f64,
    pub psi: f64,
}

/// Turn direction of an arc, or a straight segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seg {
    /// Left: ψ grows.
    L,
    /// Straight.
    S,
    /// Right: ψ falls.
    R,
}

impl Seg {
    /// Sign of dψ/ds: +1 left, −1 right, 0 straight.
    fn sign(self) -> f64 {
        match self {
            Seg::L => 1.0,
            Seg::S => 0.0,
            Seg::R => -1.0,
        }
    }
}

/// The six Dubins words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Word {
    Lsl,
    Rsr,
    Lsr,
    Rsl,
    Rlr,
    Lrl,
}

impl Word {
    pub const ALL: [Word; 6] = [
        Word::Lsl,
        Word::Rsr,
        Word::Lsr,
        Word::Rsl,
        Word::Rlr,
        Word::Lrl,
    ];

    /// The word's three segments.
    pub fn segs(self) -> [Seg; 3] {
        use Seg::*;
        match self {
            Word::Lsl => [L, S, L],
            Word::Rsr => [R, S, R],
            Word::Lsr => [L, S, R],
            Word::Rsl => [R, S, L],
            Word::Rlr => [R, L, R],
            Word::Lrl => [L, R, L],
        }
    }
}

/// One Dubins path: a word, its three segment lengths in units of the radius (arc
/// angles in rad for arcs), and the radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Path {
    pub start: Pose,
    pub word: Word,
    pub lengths: [f64; 3],
    pub radius: f64,
}

/// Rounding slack of the closed forms: a goal exactly one arc away gives a straight
/// segment of squared length ±1e-16, which must count as zero, not as no solution.
const EPS: f64 = 1e-9;

fn mod2pi(a: f64) -> f64 {
    a.rem_euclid(TAU)
}

/// A start–goal pair in the normalised frame: headings α, β relative to the line from
/// start to goal, their distance d in radii, and the trigonometry every word shares.
struct Frame {
    a: f64,
    b: f64,
    d: f64,
    sa: f64,
    ca: f64,
    sb: f64,
    cb: f64,
    cab: f64,
}

impl Frame {
    fn new(from: Pose, to: Pose, r: f64) -> Frame {
        let (dx, dy) = (to.x - from.x, -(to.z - from.z));
        let phi = dy.atan2(dx);
        let (a, b) = (mod2pi(from.psi - phi), mod2pi(to.psi - phi));
        Frame {
            a,
            b,
            d: dx.hypot(dy) / r,
            sa: a.sin(),
            ca: a.cos(),
            sb: b.sin(),
            cb: b.cos(),
            cab: (a - b).cos(),
        }
    }
}

/// Segment lengths (in radii) of `word` in frame `f`; `None` where the word has no
/// solution.
fn word_lengths(word: Word, f: &Frame) -> Option<[f64; 3]> {
    let Frame {
        a,
        b,
        d,
        sa,
        ca,
        sb,
        cb,
        cab,
    } = *f;
    match word {
        Word::Lsl => {
            let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb);
            if p2 < -EPS {
                return None;
            }
            let th = (cb - ca).atan2(d + sa - sb);
            Some([mod2pi(th - a), p2.max(0.0).sqrt(), mod2pi(b - th)])
        }
        Word::Rsr => {
            let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa);
            if p2 < -EPS {
                return None;
            }
            let th = (ca - cb).atan2(d - sa + sb);
            Some([mod2pi(a - th), p2.max(0.0).sqrt(), mod2pi(th - b)])
        }
        Word::Lsr => {
            let p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb);
            if p2 < -EPS {
                return None;
            }
            let p = p2.max(0.0).sqrt();
            let th = (-ca - cb).atan2(d + sa + sb) - (-2.0f64).atan2(p);
            Some([mod2pi(th - a), p, mod2pi(th - b)])
        }
        Word::Rsl => {
            let p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb);
            if p2 < -EPS {
                return None;
            }
            let p = p2.max(0.0).sqrt();
            let th = (ca + cb).atan2(d - sa - sb) - 2.0f64.atan2(p);
            Some([mod2pi(a - th), p, mod2pi(b - th)])
        }
        Word::Rlr => {
            let c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0;
            if c.abs() > 1.0 + EPS {
                return None;
            }
            let p = mod2pi(TAU - c.clamp(-1.0, 1.0).acos());
            let t = mod2pi(a - (ca - cb).atan2(d - sa + sb) + p / 2.0);
            Some([t, p, mod2pi(a - b - t + p)])
        }
        Word::Lrl => {
            let c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0;
            if c.abs() > 1.0 + EPS {
                return None;
            }
            let p = mod2pi(TAU - c.clamp(-1.0, 1.0).acos());
            let t = mod2pi(-a - (ca - cb).atan2(d + sa - sb) + p / 2.0);
            Some([t, p, mod2pi(b - a - t + p)])
        }
    }
}

/// The path of `word` from `from` to `to` at radius `r`, if the word has one.
pub fn word_path(word: Word, from: Pose, to: Pose, r: f64) -> Option<Path> {
    word_lengths(word, &Frame::new(from, to, r)).map(|lengths| Path {
        start: from,
        word,
        lengths,
        radius: r,
    })
}

/// Length of the shortest Dubins path from `from` to `to` at radius `r`, m, without
/// building the path (the references' inner loop).
pub fn shortest_length(from: Pose, to: Pose, r: f64) -> f64 {
    let f = Frame::new(from, to, r);
    Word::ALL
        .iter()
        .filter_map(|&w| word_lengths(w, &f))
        .map(|l| l.iter().sum::<f64>())
        .fold(f64::INFINITY, f64::min)
        * r
}

/// Every word's path from `from` to `to`, shortest first.
pub fn all_paths(from: Pose, to: Pose, r: f64) -> Vec<Path> {
    let mut v: Vec<Path> = Word::ALL
        .iter()
        .filter_map(|&w| word_path(w, from, to, r))
        .collect();
    v.sort_by(|p, q| p.length().total_cmp(&q.length()));
    v
}

/// The shortest Dubins path from `from` to `to` at radius `r` (one always exists).
pub fn shortest(from: Pose, to: Pose, r: f64) -> Path {
    all_paths(from, to, r)
        .into_iter()
        .next()
        .expect("LSL or RSR exists for every pair of poses")
}

/// Pose after flying `len` (m) on segment `seg` of radius `r` from `p`.
pub fn fly_segment(p: Pose, seg: Seg, len: f64, r: f64) -> Pose {
    let (s0, c0) = p.psi.sin_cos();
    match seg {
        Seg::S => Pose {
            x: p.x + len * c0,
            z: p.z - len * s0,
            psi: p.psi,
        },
        _ => {
            let k = seg.sign();
            let psi1 = p.psi + k * len / r;
            let (s1, c1) = psi1.sin_cos();
            // In (X, Y) = (x, −z): P + k·r·(sin ψ1 − sin ψ0, cos ψ0 − cos ψ1).
            Pose {
                x: p.x + k * r * (s1 - s0),
                z: p.z - k * r * (c0 - c1),
                psi: psi1,
            }
        }
    }
}

/// Length of the shortest turn-then-straight (CS) path of radius `r` from `from` into
/// the disk of radius `rho` around (x, z), any arrival heading, m (0 from inside it).
///
/// The straight part of such a path ends on the disk's edge aimed at its centre
/// (first-order optimality for a disk goal), so per turn direction it is the arc to
/// the heading of the tangent from the turn circle through the centre, then the
/// tangent less ρ. A side whose turn circle holds the centre has no CS path and is
/// skipped (the other side always has one). A feasible length, not a bound: if the
/// arc itself crosses the disk the UAV is captured earlier. Used by the route
/// planners (SPEC §13.1) as the cost of the last waypoint they see.
pub fn reach_disk(from: Pose, target: (f64, f64), rho: f64, r: f64) -> f64 {
    reach_disk_path(from, target, rho, r).map_or(0.0, |(_, arc, straight)| arc + straight)
}

/// The path of [`reach_disk`]: the turn (L or R), its length and the straight
/// length, m; `None` when `from` is already in the disk.
pub fn reach_disk_path(
    from: Pose,
    (x, z): (f64, f64),
    rho: f64,
    r: f64,
) -> Option<(Seg, f64, f64)> {
    if (x - from.x).hypot(z - from.z) <= rho {
        return None;
    }
    let (sp, cp) = from.psi.sin_cos();
    let mut best = (Seg::L, f64::INFINITY, 0.0);
    for (seg, k) in [(Seg::L, 1.0), (Seg::R, -1.0)] {
        // Turn centre: k·r along the left normal u(ψ + π/2) = (−sin ψ, −cos ψ).
        let (dx, dz) = (x - (from.x - k * r * sp), z - (from.z - k * r * cp));
        let delta = dx.hypot(dz);
        if delta < r {
            continue;
        }
        let beta = (-dz).atan2(dx);
        let phi = beta + k * (r / delta).asin();
        let arc = r * mod2pi(k * (phi - from.psi));
        let straight = ((delta * delta - r * r).sqrt() - rho).max(0.0);
        if arc + straight < best.1 + best.2 {
            best = (seg, arc, straight);
        }
    }
    Some(best)
}

impl Path {
    /// Total length, m.
    pub fn length(&self) -> f64 {
        self.lengths.iter().sum::<f64>() * self.radius
    }

    /// Pose after `s` metres along the path (clamped to its ends).
    pub fn pose_at(&self, s: f64) -> Pose {
        let mut p = self.start;
        let mut left = s.max(0.0);
        for (seg, &l) in self.word.segs().iter().zip(&self.lengths) {
            let len = l * self.radius;
            if left <= len {
                return fly_segment(p, *seg, left, self.radius);
            }
            p = fly_segment(p, *seg, len, self.radius);
            left -= len;
        }
        p
    }

    /// The first arc length where the path is within `rho` of `w`: scanned every
    /// 10 m, then bisected to a millimetre; the length when it never is. The route
    /// reference flies a planned path only until it enters the capture disk.
    pub fn first_entry(&self, w: (f64, f64), rho: f64) -> f64 {
        let inside = |s: f64| {
            let p = self.pose_at(s);
            (p.x - w.0).hypot(p.z - w.1) <= rho
        };
        let len = self.length();
        let n = ((len / 10.0).ceil() as usize).max(1);
        let mut lo = 0.0;
        for k in 1..=n {
            let hi = len * k as f64 / n as f64;
            if inside(hi) {
                let (mut a, mut b) = (lo, hi);
                while b - a > 1e-3 {
                    let mid = 0.5 * (a + b);
                    if inside(mid) {
                        b = mid;
                    } else {
                        a = mid;
                    }
                }
                return b;
            }
            lo = hi;
        }
        len
    }

    /// The pose at the end of the path.
    pub fn end(&self) -> Pose {
        self.pose_at(self.length())
    }

    /// Poses along the path: segment ends, and arcs every `step` rad.
    pub fn samples(&self, step: f64) -> Vec<(f64, Pose)> {
        let mut out = vec![(0.0, self.start)];
        let (mut p, mut s0) = (self.start, 0.0);
        for (seg, &l) in self.word.segs().iter().zip(&self.lengths) {
            let len = l * self.radius;
            let n = if *seg == Seg::S {
                1
            } else {
                ((l / step).ceil() as usize).max(1)
            };
            for k in 1..=n {
                let s = len * k as f64 / n as f64;
                out.push((s0 + s, fly_segment(p, *seg, s, self.radius)));
            }
            p = fly_segment(p, *seg, len, self.radius);
            s0 += len;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::angles::wrap_pi;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::{FRAC_PI_2, PI};

    const R: f64 = 1441.7;

    /// A pose given in the (X, Y) = (x, −z) plane.
    fn xy(x: f64, y: f64, psi: f64) -> Pose {
        Pose { x, z: -y, psi }
    }

    fn same_pose(a: Pose, b: Pose) -> bool {
        (a.x - b.x).abs() < 1e-6 && (a.z - b.z).abs() < 1e-6 && wrap_pi(a.psi - b.psi).abs() < 1e-9
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn each_word_solves_its_hand_checked_case() {
        let o = xy(0.0, 0.0, 0.0);
        let h = FRAC_PI_2;
        // LSL: quarter left to (R, R) heading +Y, 2R straight, quarter left to (0, 4R).
        // LSR: … quarter right instead, to (2R, 4R) heading +X. R-words mirror in Y.
        // LRL: quarter left, half circle right over the top, quarter left to (4R, 0).
        let cases = [
            (Word::Lsl, xy(0.0, 4.0 * R, PI), [h, 2.0, h]),
            (Word::Rsr, xy(0.0, -4.0 * R, PI), [h, 2.0, h]),
            (Word::Lsr, xy(2.0 * R, 4.0 * R, 0.0), [h, 2.0, h]),
            (Word::Rsl, xy(2.0 * R, -4.0 * R, 0.0), [h, 2.0, h]),
            (Word::Lrl, xy(4.0 * R, 0.0, 0.0), [h, PI, h]),
            (Word::Rlr, xy(4.0 * R, 0.0, 0.0), [h, PI, h]),
        ];
        for (w, goal, want) in cases {
            let p = word_path(w, o, goal, R).unwrap_or_else(|| panic!("{w:?} has a path"));
            assert!(close(p.lengths, want), "{w:?}: {:?} vs {want:?}", p.lengths);
            assert!(same_pose(p.end(), goal), "{w:?} ends at {:?}", p.end());
        }
        // Straight ahead: the shortest path is a line (LSL or RSR with empty arcs).
        let p = shortest(o, xy(3.0 * R, 0.0, 0.0), R);
        assert!((p.length() - 3.0 * R).abs() < 1e-6, "{p:?}");
        // A goal exactly one arc away (zero straight, in rounding): that arc.
        for (k, turn) in [(1.0, Seg::L), (-1.0, Seg::R)] {
            for angle in [0.3, 0.832, 2.0] {
                let from = Pose {
                    x: 1229.5,
                    z: 1579.4,
                    psi: 2.36,
                };
                let goal = fly_segment(from, turn, angle * R, R);
                let p = shortest(from, goal, R);
                assert!((p.length() - angle * R).abs() < 1e-6, "{k}: {p:?}");
            }
        }
    }

    #[test]
    fn every_word_that_has_a_solution_ends_at_the_goal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut found = [0usize; 6];
        for _ in 0..3000 {
            let from = Pose {
                x: rng.gen_range(-4.0..4.0) * R,
                z: rng.gen_range(-4.0..4.0) * R,
                psi: rng.gen_range(-7.0..7.0),
            };
            let to = Pose {
                x: rng.gen_range(-4.0..4.0) * R,
                z: rng.gen_range(-4.0..4.0) * R,
                psi: rng.gen_range(-7.0..7.0),
            };
            for (k, w) in Word::ALL.iter().enumerate() {
                if let Some(p) = word_path(*w, from, to, R) {
                    found[k] += 1;
                    assert!(same_pose(p.end(), to), "{w:?}: {:?} vs {to:?}", p.end());
                    assert!(p.lengths.iter().all(|&l| l >= 0.0));
                }
            }
        }
        assert!(found.iter().all(|&n| n > 100), "{found:?}");
    }

    /// Brute force, independent of the closed forms: scan the first arc's angle
    /// finely; for CSC the last arc's angle follows from the headings and the straight
    /// must join the two arcs (a root of the cross-track error), for CCC the middle
    /// circle must touch the last one (a root of the centre distance − 2R). Roots are
    /// bisected; the shortest consistent path over all of them is returned.
    fn brute_force_length(from: Pose, to: Pose, r: f64) -> f64 {
        let centre = |p: Pose, k: f64| {
            // Left (k = 1) centre lies at ψ + 90°: in (x, z) that is r·(−sin ψ, −cos ψ)·k.
            (p.x - k * r * p.psi.sin(), p.z - k * r * p.psi.cos())
        };
        let mut best = f64::INFINITY;
        let n = 20_000;
        for d1 in [1.0, -1.0] {
            let seg1 = if d1 > 0.0 { Seg::L } else { Seg::R };
            let at = |t: f64| fly_segment(from, seg1, t * r, r);
            // CSC, last arc d3.
            for d3 in [1.0, -1.0] {
                let seg3 = if d3 > 0.0 { Seg::L } else { Seg::R };
                let parts = |t: f64| {
                    let p1 = at(t);
                    let q = mod2pi(d3 * (to.psi - p1.psi));
                    // Start of the last arc: fly it backwards from the goal.
                    let back = fly_segment(Pose { psi: to.psi, ..to }, seg3, -q * r, r);
                    let (ex, ez) = (back.x - p1.x, back.z - p1.z);
                    let (ux, uz) = (p1.psi.cos(), -p1.psi.sin());
                    (ux * ez - uz * ex, ux * ex + uz * ez, q)
                };
                scan(
                    n,
                    |t| parts(t).0,
                    |t| {
                        let (_, along, q) = parts(t);
                        if along >= -1e-6 {
                            best = best.min(t * r + along.max(0.0) + q * r);
                        }
                    },
                );
            }
            // CCC: d1, −d1, d1.
            let c3 = centre(to, d1);
            let gap = |t: f64| {
                let c2 = centre(at(t), -d1);
                (c2.0 - c3.0).hypot(c2.1 - c3.1) - 2.0 * r
            };
            scan(n, gap, |t| {
                let p1 = at(t);
                let c2 = centre(p1, -d1);
                let m = ((c2.0 + c3.0) / 2.0, (c2.1 + c3.1) / 2.0);
                // Middle arc from p1 to the touching point m, last arc from m to the goal.
                let ang = |c: (f64, f64), a: (f64, f64), b: (f64, f64), k: f64| {
                    let (ax, ay) = (a.0 - c.0, -(a.1 - c.1));
                    let (bx, by) = (b.0 - c.0, -(b.1 - c.1));
                    mod2pi(k * (by.atan2(bx) - ay.atan2(ax)))
                };
                let p = ang(c2, (p1.x, p1.z), m, -d1);
                let q = ang(c3, m, (to.x, to.z), d1);
                let mid = fly_segment(p1, if d1 > 0.0 { Seg::R } else { Seg::L }, p * r, r);
                let end = fly_segment(mid, seg1, q * r, r);
                if (end.x - to.x).hypot(end.z - to.z) < 1e-3
                    && wrap_pi(end.psi - to.psi).abs() < 1e-6
                {
                    best = best.min((t + p + q) * r);
                }
            });
        }
        best
    }

    /// Calls `root(t)` at every sign change of `f` over t ∈ [0, 2π], bisected.
    fn scan(n: usize, f: impl Fn(f64) -> f64, mut root: impl FnMut(f64)) {
        let step = TAU / n as f64;
        let mut prev = f(0.0);
        if prev == 0.0 {
            root(0.0);
        }
        for k in 1..=n {
            let t = k as f64 * step;
            let cur = f(t);
            if prev.signum() != cur.signum() && (prev - cur).abs() < 1.0 * 1e3 {
                let (mut lo, mut hi) = (t - step, t);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if f(mid).signum() == f(lo).signum() {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                root(0.5 * (lo + hi));
            }
            prev = cur;
        }
    }

    #[test]
    fn the_shortest_word_matches_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut words = std::collections::HashSet::new();
        for _ in 0..60 {
            let from = Pose {
                x: rng.gen_range(-3.0..3.0) * R,
                z: rng.gen_range(-3.0..3.0) * R,
                psi: rng.gen_range(0.0..TAU),
            };
            let to = Pose {
                x: rng.gen_range(-3.0..3.0) * R,
                z: rng.gen_range(-3.0..3.0) * R,
                psi: rng.gen_range(0.0..TAU),
            };
            let p = shortest(from, to, R);
            assert!((shortest_length(from, to, R) - p.length()).abs() < 1e-9);
            words.insert(format!("{:?}", p.word));
            let b = brute_force_length(from, to, R);
            assert!(
                (p.length() - b).abs() < 1e-3,
                "{:?} {} vs brute force {b} from {from:?} to {to:?}",
                p.word,
                p.length()
            );
        }
        assert!(words.len() >= 4, "cases cover several words: {words:?}");
    }

    /// The closed form against a brute force over the CS family: every arc angle on
    /// a 0.01° grid in both directions, then a straight ray until it meets the disk.
    #[test]
    fn reach_disk_matches_a_brute_force_over_turn_then_straight_paths() {
        let r = 1441.0;
        let mut worst: f64 = 0.0;
        for (k, (x, z, psi, rho)) in [
            (8000.0, 3000.0, 0.3, 1000.0),
            (-6000.0, -2000.0, 0.0, 1000.0),
            (500.0, 2500.0, 2.0, 300.0),
            (0.0, -9000.0, 4.0, 50.0),
            (3000.0, 0.0, 3.1, 1000.0),
        ]
        .into_iter()
        .enumerate()
        {
            let from = Pose {
                x: 0.0,
                z: 0.0,
                psi,
            };
            let got = reach_disk(from, (x, z), rho, r);
            let mut brute = f64::INFINITY;
            for seg in [Seg::L, Seg::R] {
                for i in 0..36_000 {
                    let arc = TAU * i as f64 / 36_000.0;
                    let p = fly_segment(from, seg, arc * r, r);
                    let (ux, uz) = (p.psi.cos(), -p.psi.sin());
                    let (qx, qz) = (x - p.x, z - p.z);
                    let along = qx * ux + qz * uz;
                    let off2 = qx * qx + qz * qz - along * along;
                    if along > 0.0 && off2 <= rho * rho {
                        let entry = along - (rho * rho - off2).max(0.0).sqrt();
                        brute = brute.min(arc * r + entry.max(0.0));
                    }
                }
            }
            worst = worst.max((got - brute).abs());
            assert!((got - brute).abs() < 1.0, "case {k}: {got} vs {brute}");
        }
        assert!(worst < 1.0);
        let inside = Pose {
            x: 0.0,
            z: 0.0,
            psi: 0.0,
        };
        assert_eq!(reach_disk(inside, (300.0, 0.0), 1000.0, r), 0.0);
    }
}
