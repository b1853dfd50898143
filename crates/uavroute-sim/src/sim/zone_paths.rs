//! Shortest paths around circles (SPEC §13.2): the tangent graph. The shortest path
//! from a point to a point in the plane avoiding open disks is made of straight
//! tangent segments and arcs of the disks' edges; the graph of every tangent point
//! (point–circle tangents and the four bitangents of each pair of circles) with
//! collision-free segments and arcs between neighbouring tangent points on one
//! circle holds it, and Dijkstra finds it. Used by the `tangent_graph` baseline (on
//! circles inflated by a margin), by the zones' reference (on the zones themselves: a
//! lower bound on the path of any aircraft), and through [`ZoneWay`] by
//! `zone_route_search`'s cost to go and the `planner` shaping potential.
//!
//! Coordinates are (North, East) m; angles on a circle are `atan2(East, North)`.

use crate::sim::dubins::{reach_disk, Pose};
use crate::sim::mission::segment_distance;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::TAU;

/// A circle to go around.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub x: f64,
    pub z: f64,
    pub r: f64,
}

/// A piece of a path: a straight segment, or an arc of circle `c` from angle `a0`
/// through `sweep` radians (signed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    Line { from: (f64, f64), to: (f64, f64) },
    Arc { c: Circle, a0: f64, sweep: f64 },
}

impl Piece {
    pub fn length(&self) -> f64 {
        match *self {
            Piece::Line { from, to } => (to.0 - from.0).hypot(to.1 - from.1),
            Piece::Arc { c, sweep, .. } => c.r * sweep.abs(),
        }
    }

    /// The point `s` metres along the piece.
    pub fn at(&self, s: f64) -> (f64, f64) {
        match *self {
            Piece::Line { from, to } => {
                let l = self.length().max(1e-12);
                let t = (s / l).clamp(0.0, 1.0);
                (from.0 + t * (to.0 - from.0), from.1 + t * (to.1 - from.1))
            }
            Piece::Arc { c, a0, sweep } => {
                let a = a0 + sweep.signum() * (s / c.r).clamp(0.0, sweep.abs());
                (c.x + c.r * a.cos(), c.z + c.r * a.sin())
            }
        }
    }
}

/// A shortest path: its pieces from start to goal.
#[derive(Debug, Clone, PartialEq)]
pub struct ZonePath {
    pub pieces: Vec<Piece>,
}

impl ZonePath {
    pub fn length(&self) -> f64 {
        self.pieces.iter().map(Piece::length).sum()
    }

    /// The point `s` metres along the path (the goal beyond its end).
    pub fn at(&self, mut s: f64) -> (f64, f64) {
        for p in &self.pieces {
            let l = p.length();
            if s <= l {
                return p.at(s);
            }
            s -= l;
        }
        self.pieces.last().map_or((0.0, 0.0), |p| p.at(p.length()))
    }
}

/// How far the circle of radius `r` around `centre` stays from the edge of every one of
/// `zones`, m (≥ 0: it enters none; +∞ without zones): the zone side of the safe-circle
/// rules (`zone_route_search`, the rolling margins with zones).
pub fn ring_clearance(centre: (f64, f64), r: f64, zones: &[Circle]) -> f64 {
    zones
        .iter()
        .map(|q| (centre.0 - q.x).hypot(centre.1 - q.z) - r - q.r)
        .fold(f64::INFINITY, f64::min)
}

/// The way to go around no-fly zones inflated by a margin, for a UAV that turns on
/// radius `r` (SPEC §13.2): `zone_route_search`'s cost to go, and the shaping's
/// potential with `scenario.zones.potential = planner`. Where no inflated zone blocks
/// the line, the turn-then-straight path into the goal's disk; where one does, that
/// path to the end of the first segment of the shortest path around the inflated
/// zones, then the rest of that path, less the disk's radius.
#[derive(Debug, Clone)]
pub struct ZoneWay {
    pub zones: Vec<Circle>,
    pub margin: f64,
    pub r: f64,
}

/// The shortest way around the inflated zones from a point to a target: the end of
/// its first (straight) segment, the length of the rest, m, and where its last
/// (straight) segment starts.
#[derive(Debug, Clone, Copy)]
pub struct Around {
    pub first_end: (f64, f64),
    pub rest: f64,
    pub last_from: (f64, f64),
}

impl ZoneWay {
    /// Inflation of the zones, m: chosen for `zone_route_search` on selection seed 711
    /// by a rule written first (docs/notes/route_zones_selection.md).
    pub const MARGIN_M: f64 = 500.0;

    /// Added to the way to go where no path around the inflated zones exists, m: such
    /// a goal is walled off (or lies in a zone), and the plain distance still orders
    /// the maneuvers.
    pub const WALLED_OFF_M: f64 = 1e7;

    /// The zones inflated by the margin, each inflation shrunk so that `a` and `b` stay
    /// 1 m outside it (as `tangent_graph` does).
    fn inflated(&self, a: (f64, f64), b: (f64, f64)) -> Vec<Circle> {
        self.zones
            .iter()
            .map(|c| {
                let d = |p: (f64, f64)| (p.0 - c.x).hypot(p.1 - c.z);
                let room = d(a).min(d(b)) - 1.0;
                Circle {
                    r: (c.r + self.margin).min(room).max(c.r.min(room)),
                    ..*c
                }
            })
            .collect()
    }

    /// The way around the inflated zones from `a` to `b`: `None` while the line is
    /// clear, `Some(None)` when no path exists.
    pub fn around(&self, a: (f64, f64), b: (f64, f64)) -> Option<Option<Around>> {
        let circles = self.inflated(a, b);
        if !circles.iter().any(|c| c.blocks(a, b)) {
            return None;
        }
        Some(shortest_path(a, b, &circles).map(|p| {
            let line = |k: usize| match p.pieces.get(k) {
                Some(&Piece::Line { from, to }) => Some((from, to)),
                _ => None,
            };
            let first_end = line(0).map_or(b, |l| l.1);
            Around {
                first_end,
                rest: p.length() - (first_end.0 - a.0).hypot(first_end.1 - a.1),
                last_from: line(p.pieces.len() - 1).map_or(a, |l| l.0),
            }
        }))
    }

    /// The way from pose `from` into the disk of radius `rho` around `target`, m,
    /// given [`Self::around`] for the two points.
    pub fn leg(
        &self,
        from: Pose,
        target: (f64, f64),
        rho: f64,
        way: Option<Option<Around>>,
    ) -> f64 {
        match way {
            None => reach_disk(from, target, rho, self.r),
            Some(Some(w)) => reach_disk(from, w.first_end, 0.0, self.r) + w.rest - rho,
            Some(None) => reach_disk(from, target, rho, self.r) + Self::WALLED_OFF_M,
        }
    }
}

/// Slack of the collision tests: a tangent segment touches its own circles.
const TOUCH: f64 = 1e-6;

impl Circle {
    fn point(&self, a: f64) -> (f64, f64) {
        (self.x + self.r * a.cos(), self.z + self.r * a.sin())
    }

    fn angle_of(&self, p: (f64, f64)) -> f64 {
        (p.1 - self.z).atan2(p.0 - self.x)
    }

    /// True when the segment a→b passes strictly inside the circle.
    pub fn blocks(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        segment_distance((self.x, self.z), a, b) < self.r * (1.0 - TOUCH)
    }

    /// Tangent points from outside point p (none from inside).
    fn tangents_from(&self, p: (f64, f64)) -> Vec<(f64, f64)> {
        let d = (p.0 - self.x).hypot(p.1 - self.z);
        if d <= self.r {
            return vec![];
        }
        let base = self.angle_of(p);
        let off = (self.r / d).acos();
        vec![self.point(base + off), self.point(base - off)]
    }
}

/// The four bitangents of two circles (those that exist), as point pairs.
fn bitangents(a: &Circle, b: &Circle) -> Vec<((f64, f64), (f64, f64))> {
    let d = (b.x - a.x).hypot(b.z - a.z);
    let base = (b.z - a.z).atan2(b.x - a.x);
    let mut out = vec![];
    if d > (a.r - b.r).abs() {
        let off = ((a.r - b.r) / d).acos();
        for th in [base + off, base - off] {
            out.push((a.point(th), b.point(th)));
        }
    }
    if d > a.r + b.r {
        let off = ((a.r + b.r) / d).acos();
        for th in [base + off, base - off] {
            out.push((a.point(th), b.point(th + std::f64::consts::PI)));
        }
    }
    out
}

#[derive(Debug, Clone, Copy)]
struct Node {
    p: (f64, f64),
    /// The circle the point lies on (None for start and goal).
    circle: Option<usize>,
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0)
    }
}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The shortest path from `start` to `goal` that enters no circle, or `None` when
/// the circles wall the goal off (or one holds the start or the goal).
pub fn shortest_path(start: (f64, f64), goal: (f64, f64), circles: &[Circle]) -> Option<ZonePath> {
    let inside = |p: (f64, f64)| circles.iter().any(|c| (p.0 - c.x).hypot(p.1 - c.z) < c.r);
    if inside(start) || inside(goal) {
        return None;
    }
    let clear = |a, b| !circles.iter().any(|c| c.blocks(a, b));
    let mut nodes = vec![
        Node {
            p: start,
            circle: None,
        },
        Node {
            p: goal,
            circle: None,
        },
    ];
    let mut edges: Vec<Vec<(usize, Piece)>> = vec![vec![], vec![]];
    let add_node = |nodes: &mut Vec<Node>, edges: &mut Vec<Vec<_>>, n: Node| {
        nodes.push(n);
        edges.push(vec![]);
        nodes.len() - 1
    };
    let link = |edges: &mut Vec<Vec<(usize, Piece)>>, i: usize, j: usize, a, b| {
        edges[i].push((j, Piece::Line { from: a, to: b }));
        edges[j].push((i, Piece::Line { from: b, to: a }));
    };
    if clear(start, goal) {
        link(&mut edges, 0, 1, start, goal);
    }
    for (ci, c) in circles.iter().enumerate() {
        for (end, p) in [(0, start), (1, goal)] {
            for t in c.tangents_from(p) {
                if clear(p, t) {
                    let k = add_node(
                        &mut nodes,
                        &mut edges,
                        Node {
                            p: t,
                            circle: Some(ci),
                        },
                    );
                    link(&mut edges, end, k, p, t);
                }
            }
        }
        for (cj, other) in circles.iter().enumerate().skip(ci + 1) {
            for (ta, tb) in bitangents(c, other) {
                if clear(ta, tb) {
                    let a = add_node(
                        &mut nodes,
                        &mut edges,
                        Node {
                            p: ta,
                            circle: Some(ci),
                        },
                    );
                    let b = add_node(
                        &mut nodes,
                        &mut edges,
                        Node {
                            p: tb,
                            circle: Some(cj),
                        },
                    );
                    link(&mut edges, a, b, ta, tb);
                }
            }
        }
    }
    add_arcs(&nodes, &mut edges, circles);
    dijkstra(&edges, 0, 1)
}

/// Arcs between neighbouring tangent points on each circle, both ways, where no other
/// circle covers them (checked every 2°).
fn add_arcs(nodes: &[Node], edges: &mut [Vec<(usize, Piece)>], circles: &[Circle]) {
    for (ci, c) in circles.iter().enumerate() {
        let mut on: Vec<(f64, usize)> = nodes
            .iter()
            .enumerate()
            .filter(|(_, n)| n.circle == Some(ci))
            .map(|(k, n)| (c.angle_of(n.p).rem_euclid(TAU), k))
            .collect();
        on.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = on.len();
        for w in 0..n {
            let ((a0, i), (a1, j)) = (on[w], on[(w + 1) % n]);
            let sweep = if n == 1 {
                0.0
            } else {
                (a1 - a0).rem_euclid(TAU)
            };
            let arc = Piece::Arc { c: *c, a0, sweep };
            let steps = ((sweep / 2f64.to_radians()).ceil() as usize).max(1);
            let covered = (0..=steps).any(|s| {
                let p = c.point(a0 + sweep * s as f64 / steps as f64);
                circles
                    .iter()
                    .enumerate()
                    .any(|(k, o)| k != ci && (p.0 - o.x).hypot(p.1 - o.z) < o.r * (1.0 - TOUCH))
            });
            if !covered && i != j {
                edges[i].push((j, arc));
                edges[j].push((
                    i,
                    Piece::Arc {
                        c: *c,
                        a0: a1,
                        sweep: -sweep,
                    },
                ));
            }
        }
    }
}

fn dijkstra(edges: &[Vec<(usize, Piece)>], from: usize, to: usize) -> Option<ZonePath> {
    let n = edges.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut prev: Vec<Option<(usize, Piece)>> = vec![None; n];
    dist[from] = 0.0;
    let mut heap = BinaryHeap::from([Item(0.0, from)]);
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        if u == to {
            break;
        }
        for &(v, piece) in &edges[u] {
            let nd = d + piece.length();
            if nd < dist[v] {
                dist[v] = nd;
                prev[v] = Some((u, piece));
                heap.push(Item(nd, v));
            }
        }
    }
    if !dist[to].is_finite() {
        return None;
    }
    let mut pieces = vec![];
    let mut at = to;
    while let Some((u, piece)) = prev[at] {
        pieces.push(piece);
        at = u;
    }
    pieces.reverse();
    Some(ZonePath { pieces })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn around_one_circle_the_path_is_two_tangents_and_an_arc() {
        // From (−d, 0) to (d, 0) around a circle of radius r at the origin: 2·√(d²−r²)
        // + r·(π − 2·acos(r/d)).
        let (d, r) = (5000.0, 3000.0);
        let p = shortest_path((-d, 0.0), (d, 0.0), &[Circle { x: 0.0, z: 0.0, r }]).unwrap();
        let want = 2.0 * (d * d - r * r).sqrt() + r * (PI - 2.0 * (r / d).acos());
        assert!((p.length() - want).abs() < 1e-6, "{} vs {want}", p.length());
        assert_eq!(p.pieces.len(), 3);
        // Nothing in the way: the straight line.
        let free =
            shortest_path((-d, 5000.0), (d, 5000.0), &[Circle { x: 0.0, z: 0.0, r }]).unwrap();
        assert!((free.length() - 2.0 * d).abs() < 1e-9);
    }

    /// Against a brute force on a grid graph (8-connected, 25 m cells, with the
    /// diagonal's length): the tangent path is never longer and at most 8.3 % shorter
    /// (the grid's bias for 8 directions is ≤ 8.2 %).
    #[test]
    fn matches_a_grid_search_on_small_cases() {
        let circles = [
            Circle {
                x: 0.0,
                z: 0.0,
                r: 800.0,
            },
            Circle {
                x: 600.0,
                z: 1500.0,
                r: 500.0,
            },
            Circle {
                x: -1200.0,
                z: 1200.0,
                r: 400.0,
            },
        ];
        for (s, g) in [
            ((-2000.0, -1500.0), (2000.0, 2500.0)),
            ((-2500.0, 1000.0), (2500.0, 500.0)),
            ((0.0, -2000.0), (0.0, 2800.0)),
        ] {
            let exact = shortest_path(s, g, &circles).unwrap().length();
            let grid = grid_search(s, g, &circles, 25.0);
            assert!(exact <= grid + 5.0, "{exact} vs grid {grid}");
            assert!(exact > grid / 1.083, "{exact} vs grid {grid}");
        }
    }

    fn grid_search(s: (f64, f64), g: (f64, f64), circles: &[Circle], h: f64) -> f64 {
        let (x0, z0, n) = (-3000.0, -3000.0, (6500.0 / h) as usize);
        let cell = |p: (f64, f64)| {
            (
                ((p.0 - x0) / h).round() as usize,
                ((p.1 - z0) / h).round() as usize,
            )
        };
        let free = |i: usize, j: usize| {
            let p = (x0 + i as f64 * h, z0 + j as f64 * h);
            circles.iter().all(|c| (p.0 - c.x).hypot(p.1 - c.z) >= c.r)
        };
        let mut dist = vec![f64::INFINITY; n * n];
        let (si, sj) = cell(s);
        let (gi, gj) = cell(g);
        dist[si * n + sj] = 0.0;
        let mut heap = BinaryHeap::from([Item(0.0, si * n + sj)]);
        while let Some(Item(d, u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            let (i, j) = (u / n, u % n);
            for (di, dj) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let (a, b) = (i as i64 + di, j as i64 + dj);
                if a < 0 || b < 0 || a >= n as i64 || b >= n as i64 || !free(a as usize, b as usize)
                {
                    continue;
                }
                let v = a as usize * n + b as usize;
                let nd = d + h * ((di * di + dj * dj) as f64).sqrt();
                if nd < dist[v] {
                    dist[v] = nd;
                    heap.push(Item(nd, v));
                }
            }
        }
        dist[gi * n + gj]
    }

    #[test]
    fn points_along_the_path_never_enter_a_circle() {
        let circles = [
            Circle {
                x: 0.0,
                z: 0.0,
                r: 2000.0,
            },
            Circle {
                x: 3000.0,
                z: 3500.0,
                r: 1500.0,
            },
        ];
        let p = shortest_path((-6000.0, 500.0), (7000.0, 4000.0), &circles).unwrap();
        let len = p.length();
        for k in 0..=2000 {
            let q = p.at(len * k as f64 / 2000.0);
            for c in &circles {
                assert!((q.0 - c.x).hypot(q.1 - c.z) >= c.r - 1e-6);
            }
        }
        assert_eq!(p.at(len + 10.0), (7000.0, 4000.0));
    }
}
