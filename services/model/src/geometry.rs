//! Obstacle geometry: buildings as axis-aligned boxes inflated by
//! `delta_safe`, segment–box intersection, and obstacle-free horizontal
//! paths (shortest path on the visibility graph of the inflated footprints).
//!
//! "Inside" always means the *open* interior: a path may graze an inflated
//! box (touch its boundary) but never enter it. Callers choose a tolerance:
//! the validator shrinks boxes by a micrometre so that round-off on a path
//! that was built to graze does not count, and planners inflate a little
//! more than the validator so their paths pass it robustly.

use nalgebra::{Point2, Point3};
use std::cmp::Ordering;

/// An axis-aligned rectangle in the horizontal plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl Rect {
    pub fn new(x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Self {
        Self {
            x_min,
            y_min,
            x_max,
            y_max,
        }
    }

    /// The rectangle grown by `d` on every side.
    pub fn inflate(&self, d: f64) -> Self {
        Self::new(
            self.x_min - d,
            self.y_min - d,
            self.x_max + d,
            self.y_max + d,
        )
    }

    /// Strictly inside, after shrinking by `tol`.
    pub fn contains_open(&self, p: Point2<f64>, tol: f64) -> bool {
        p.x > self.x_min + tol
            && p.x < self.x_max - tol
            && p.y > self.y_min + tol
            && p.y < self.y_max - tol
    }

    pub fn contains_closed(&self, p: Point2<f64>, tol: f64) -> bool {
        p.x >= self.x_min - tol
            && p.x <= self.x_max + tol
            && p.y >= self.y_min - tol
            && p.y <= self.y_max + tol
    }

    pub fn corners(&self) -> [Point2<f64>; 4] {
        [
            Point2::new(self.x_min, self.y_min),
            Point2::new(self.x_max, self.y_min),
            Point2::new(self.x_max, self.y_max),
            Point2::new(self.x_min, self.y_max),
        ]
    }
}

/// An obstacle: an inflated footprint that blocks everything below `top`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub rect: Rect,
    /// Building height plus the safety margin.
    pub top: f64,
}

/// Clip the parameter interval of `a + t·(b − a)` against the open slab
/// `(lo, hi)` of one axis. Returns false when the interval becomes empty.
#[inline]
fn clip(a: f64, d: f64, lo: f64, hi: f64, t_lo: &mut f64, t_hi: &mut f64) -> bool {
    if d.abs() < 1e-12 {
        return a > lo && a < hi;
    }
    let (mut t1, mut t2) = ((lo - a) / d, (hi - a) / d);
    if t1 > t2 {
        std::mem::swap(&mut t1, &mut t2);
    }
    *t_lo = t_lo.max(t1);
    *t_hi = t_hi.min(t2);
    *t_lo < *t_hi
}

/// Does the horizontal segment `a → b` pass through the open interior of
/// `r` shrunk by `tol`?
pub fn segment_hits_rect(a: Point2<f64>, b: Point2<f64>, r: &Rect, tol: f64) -> bool {
    // Bounding-box rejection first: most pairs are far apart.
    if a.x.max(b.x) <= r.x_min + tol
        || a.x.min(b.x) >= r.x_max - tol
        || a.y.max(b.y) <= r.y_min + tol
        || a.y.min(b.y) >= r.y_max - tol
    {
        return false;
    }
    let (mut t_lo, mut t_hi) = (0.0, 1.0);
    clip(
        a.x,
        b.x - a.x,
        r.x_min + tol,
        r.x_max - tol,
        &mut t_lo,
        &mut t_hi,
    ) && clip(
        a.y,
        b.y - a.y,
        r.y_min + tol,
        r.y_max - tol,
        &mut t_lo,
        &mut t_hi,
    )
}

/// Does the 3D segment `a → b` pass through the open interior of the box
/// `r × [ground, top)` shrunk by `tol`? The box extends below the ground so
/// that a point at h = 0 inside the footprint counts as inside.
pub fn segment_hits_box(a: Point3<f64>, b: Point3<f64>, ob: &Obstacle, tol: f64) -> bool {
    let r = &ob.rect;
    let (mut t_lo, mut t_hi) = (0.0, 1.0);
    clip(
        a.x,
        b.x - a.x,
        r.x_min + tol,
        r.x_max - tol,
        &mut t_lo,
        &mut t_hi,
    ) && clip(
        a.y,
        b.y - a.y,
        r.y_min + tol,
        r.y_max - tol,
        &mut t_lo,
        &mut t_hi,
    ) && clip(a.z, b.z - a.z, -1.0e9, ob.top - tol, &mut t_lo, &mut t_hi)
}

/// The paper's quick estimate of a detour around blocking footprints: the
/// Manhattan distance `|Δx| + |Δy|` (an upper bound on the free path around a
/// single box between points on opposite sides, exact for an L-shaped
/// corridor). Planners use it only as an estimate; the flown path comes
/// from [`VisibilityGraph`].
pub fn manhattan_estimate(a: Point2<f64>, b: Point2<f64>) -> f64 {
    (b.x - a.x).abs() + (b.y - a.y).abs()
}

/// A horizontal polyline and its length.
#[derive(Clone, Debug, PartialEq)]
pub struct Path2 {
    pub points: Vec<Point2<f64>>,
    pub length: f64,
}

impl Path2 {
    pub fn straight(a: Point2<f64>, b: Point2<f64>) -> Self {
        Self {
            points: vec![a, b],
            length: (b - a).norm(),
        }
    }
}

/// The visibility graph of a set of blocking rectangles: corners pushed
/// `margin` outward, linked when the straight segment between them is free.
/// Shortest paths on it are the shortest obstacle-free horizontal paths
/// (up to the margin), which is what a UAV detouring at one altitude flies.
#[derive(Clone, Debug)]
pub struct VisibilityGraph {
    rects: Vec<Rect>,
    bounds: Rect,
    nodes: Vec<Point2<f64>>,
    /// Dense adjacency: `dist[i * n + j]`, `f64::INFINITY` if not visible.
    dist: Vec<f64>,
}

impl VisibilityGraph {
    /// `rects` block; paths stay inside `bounds` (the map).
    pub fn new(rects: Vec<Rect>, bounds: Rect, margin: f64) -> Self {
        let mut nodes = Vec::new();
        for r in &rects {
            for c in r.inflate(margin).corners() {
                // A corner on another box's boundary is still usable (paths
                // may graze); one strictly inside another box is not.
                if bounds.contains_closed(c, 0.0) && !rects.iter().any(|o| o.contains_open(c, 0.0))
                {
                    nodes.push(c);
                }
            }
        }
        let n = nodes.len();
        let mut dist = vec![f64::INFINITY; n * n];
        for i in 0..n {
            dist[i * n + i] = 0.0;
            for j in (i + 1)..n {
                if Self::free_with(&rects, nodes[i], nodes[j]) {
                    let d = (nodes[j] - nodes[i]).norm();
                    dist[i * n + j] = d;
                    dist[j * n + i] = d;
                }
            }
        }
        Self {
            rects,
            bounds,
            nodes,
            dist,
        }
    }

    fn free_with(rects: &[Rect], a: Point2<f64>, b: Point2<f64>) -> bool {
        !rects.iter().any(|r| segment_hits_rect(a, b, r, 0.0))
    }

    /// Is the straight segment free of every blocking rectangle?
    pub fn is_free(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        Self::free_with(&self.rects, a, b)
    }

    /// Shortest free path from `a` to `b`, or `None` if `b` cannot be reached
    /// (enclosed, or an endpoint lies inside an obstacle or off the map).
    pub fn shortest_path(&self, a: Point2<f64>, b: Point2<f64>) -> Option<Path2> {
        if !self.bounds.contains_closed(a, 1e-9) || !self.bounds.contains_closed(b, 1e-9) {
            return None;
        }
        if self
            .rects
            .iter()
            .any(|r| r.contains_open(a, 0.0) || r.contains_open(b, 0.0))
        {
            return None;
        }
        if self.is_free(a, b) {
            return Some(Path2::straight(a, b));
        }
        let n = self.nodes.len();
        // A* over the corners (straight-line distance to `b` is an admissible
        // heuristic), with `a` as the source and `b` reached from any corner
        // that sees it; visibility to `b` is tested only for settled corners.
        let mut best = vec![f64::INFINITY; n];
        let mut prev = vec![usize::MAX; n];
        let mut done = vec![false; n];
        let h: Vec<f64> = self.nodes.iter().map(|&c| (b - c).norm()).collect();
        for (j, &c) in self.nodes.iter().enumerate() {
            if self.is_free(a, c) {
                best[j] = (c - a).norm();
            }
        }
        let mut goal = f64::INFINITY;
        let mut goal_from = usize::MAX;
        loop {
            let mut u = usize::MAX;
            let mut fu = f64::INFINITY;
            for j in 0..n {
                if !done[j] && best[j] + h[j] < fu {
                    fu = best[j] + h[j];
                    u = j;
                }
            }
            if u == usize::MAX || fu >= goal {
                break;
            }
            done[u] = true;
            let du = best[u];
            if du + h[u] < goal && self.is_free(self.nodes[u], b) {
                goal = du + h[u];
                goal_from = u;
            }
            let row = &self.dist[u * n..(u + 1) * n];
            for j in 0..n {
                if !done[j] {
                    let nd = du + row[j];
                    if nd < best[j] {
                        best[j] = nd;
                        prev[j] = u;
                    }
                }
            }
        }
        if goal_from == usize::MAX {
            return None;
        }
        let mut rev = vec![b];
        let mut k = goal_from;
        while k != usize::MAX {
            rev.push(self.nodes[k]);
            k = prev[k];
        }
        rev.push(a);
        rev.reverse();
        Some(Path2 {
            points: rev,
            length: goal,
        })
    }
}

/// Two paths whose lengths differ by no more than this tie: which of them
/// A* returns rests on round-off, so [`VisibilityGraph::path_via`] leaves
/// such cases to A*. Far above the round-off of a sum of a few dozen legs of
/// some kilometres (~1e-10 m), far below any length that matters.
const TIE_M: f64 = 1e-6;

/// Which end of every path a [`PathTree`] holds fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TreeEnd {
    /// The root is where the paths start.
    Start,
    /// The root is where the paths end.
    End,
}

/// Shortest paths between one fixed point (a stop) and every corner of a
/// [`VisibilityGraph`], so that a path between the root and a new point
/// needs only the new point's visibility to a few corners instead of an A*
/// search (Type-III alerts: legs from and to the stops of the plan).
#[derive(Clone, Debug)]
pub struct PathTree {
    root: Point2<f64>,
    end: TreeEnd,
    /// Shortest distance between the root and each corner, summed from the
    /// root outwards; `f64::INFINITY` where no path exists.
    dist: Vec<f64>,
    /// The next corner towards the root, `usize::MAX` for the root itself.
    link: Vec<usize>,
    /// The tree's path between the root and this corner is shorter than
    /// every other one by more than [`TIE_M`].
    unique: Vec<bool>,
}

impl PathTree {
    pub fn root(&self) -> Point2<f64> {
        self.root
    }

    pub fn end(&self) -> TreeEnd {
        self.end
    }
}

/// What a [`PathTree`] knows about one path.
#[derive(Clone, Debug, PartialEq)]
pub enum TreePath {
    /// Exactly what [`VisibilityGraph::shortest_path`] returns.
    Found(Option<Path2>),
    /// Two paths tie within [`TIE_M`]: ask [`VisibilityGraph::shortest_path`].
    Tie,
}

/// The first window of lengths [`VisibilityGraph::path_via`] orders (then
/// twice as wide each time): on s3 the first corner visible from a point
/// is most often within a few hundred metres of the shortest way round.
const WINDOW_M: f64 = 128.0;

std::thread_local! {
    /// The corners [`VisibilityGraph::path_via`] orders, kept between calls.
    static THROUGH: std::cell::RefCell<Vec<Through>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// What one point sees of a graph's corners ([`VisibilityGraph::sight`]):
/// its distance to each, and, once tested, whether each is visible from it.
#[derive(Clone, Debug)]
pub struct Sight {
    other: Point2<f64>,
    end: TreeEnd,
    dist: Vec<f64>,
    seen: Vec<Seen>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    Unknown,
    Visible,
    Hidden,
}

/// A corner `.1` and the length `.0` of the path through it, ordered by
/// length (total order), then corner.
#[derive(Clone, Copy, Debug)]
struct Through(f64, usize);

impl PartialEq for Through {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Through {}

impl PartialOrd for Through {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Through {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

impl VisibilityGraph {
    /// Is the corner `c` visible from the root, tested in the direction A*
    /// tests it (from the path's start to its end)?
    fn sees(&self, root: Point2<f64>, end: TreeEnd, c: Point2<f64>) -> bool {
        match end {
            TreeEnd::Start => self.is_free(root, c),
            TreeEnd::End => self.is_free(c, root),
        }
    }

    /// The shortest-path tree between `root` and every corner (Dijkstra),
    /// with the corners whose path is unique beyond round-off marked.
    pub fn tree(&self, root: Point2<f64>, end: TreeEnd) -> PathTree {
        let n = self.nodes.len();
        // The same expressions A* evaluates, so that equal paths give
        // bit-equal sums.
        let direct: Vec<f64> = self
            .nodes
            .iter()
            .map(|&c| {
                if !self.sees(root, end, c) {
                    f64::INFINITY
                } else {
                    match end {
                        TreeEnd::Start => (c - root).norm(),
                        TreeEnd::End => (root - c).norm(),
                    }
                }
            })
            .collect();
        let mut dist = direct.clone();
        let mut link = vec![usize::MAX; n];
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        loop {
            let mut u = usize::MAX;
            let mut du = f64::INFINITY;
            for j in 0..n {
                if !done[j] && dist[j] < du {
                    du = dist[j];
                    u = j;
                }
            }
            if u == usize::MAX {
                break;
            }
            done[u] = true;
            order.push(u);
            let row = &self.dist[u * n..(u + 1) * n];
            for j in 0..n {
                if !done[j] {
                    let nd = du + row[j];
                    if nd < dist[j] {
                        dist[j] = nd;
                        link[j] = u;
                    }
                }
            }
        }
        // A corner's path is unique when no other last hop (the root itself
        // or another corner) comes within TIE_M and the path of its next
        // corner towards the root is unique too; `order` lists every
        // corner after the ones on its path.
        let mut unique = vec![false; n];
        for &x in &order {
            let limit = dist[x] + TIE_M;
            let mut close = usize::from(direct[x] <= limit);
            for (p, &dp) in dist.iter().enumerate() {
                if p != x && dp + self.dist[p * n + x] <= limit {
                    close += 1;
                }
            }
            unique[x] = close == 1 && (link[x] == usize::MAX || unique[link[x]]);
        }
        PathTree {
            root,
            end,
            dist,
            link,
            unique,
        }
    }

    /// The shortest free path between the tree's root and `other` (from the
    /// root if the tree's paths start there, else to it): the same path and
    /// the same length, bit for bit, as [`VisibilityGraph::shortest_path`],
    /// or [`TreePath::Tie`] where A*'s choice would rest on round-off.
    /// Costs `other`'s visibility to the few corners that could be on the
    /// path instead of a search.
    pub fn path_via(&self, tree: &PathTree, other: Point2<f64>) -> TreePath {
        self.path_via_sight(tree, &mut self.sight(other, tree.end))
    }

    /// What `other` sees of this graph's corners, for the paths of many
    /// trees whose paths `end` there ([`TreeEnd::Start`]: they start at
    /// the root and end at `other`): [`VisibilityGraph::path_via_sight`].
    pub fn sight(&self, other: Point2<f64>, end: TreeEnd) -> Sight {
        let dist = self
            .nodes
            .iter()
            .map(|&c| match end {
                TreeEnd::Start => (other - c).norm(),
                TreeEnd::End => (c - other).norm(),
            })
            .collect();
        Sight {
            other,
            end,
            dist,
            seen: vec![Seen::Unknown; self.nodes.len()],
        }
    }

    /// [`VisibilityGraph::path_via`] to or from `sight`'s point, with what
    /// it has seen of the corners: a Module C decision asks for the paths
    /// between one alert and many stops, and the corners an alert sees and
    /// their distances to it are the same for every stop (the same answer
    /// as `path_via`, bit for bit).
    ///
    /// # Panics
    /// If `sight` is of another graph or another end than `tree`.
    pub fn path_via_sight(&self, tree: &PathTree, sight: &mut Sight) -> TreePath {
        assert!(
            sight.end == tree.end && sight.dist.len() == self.nodes.len(),
            "a sight of another graph or end"
        );
        let other = sight.other;
        let (a, b) = match tree.end {
            TreeEnd::Start => (tree.root, other),
            TreeEnd::End => (other, tree.root),
        };
        // The checks of `shortest_path`, in its order.
        if !self.bounds.contains_closed(a, 1e-9) || !self.bounds.contains_closed(b, 1e-9) {
            return TreePath::Found(None);
        }
        if self
            .rects
            .iter()
            .any(|r| r.contains_open(a, 0.0) || r.contains_open(b, 0.0))
        {
            return TreePath::Found(None);
        }
        if self.is_free(a, b) {
            return TreePath::Found(Some(Path2::straight(a, b)));
        }
        // The length through each corner next to `other`; the corners are
        // tested for visibility from `other` in increasing order of it
        // (then of index: the order in which a repeated `min_by`, first of
        // equal minima, would visit them), until one is visible and none
        // other within TIE_M can be. A few looks each time, over every
        // corner: the order is made a window of lengths at a time, so that
        // the many corners never looked at are never ordered (a heap of
        // them all was a quarter of a Module C decision). A corner `other`
        // does not see changes nothing: it is left out.
        let found = THROUGH.with_borrow_mut(|all| {
            all.clear();
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (j, (&d, &e)) in tree.dist.iter().zip(&sight.dist).enumerate() {
                // A corner the root cannot reach is never on the path.
                if !d.is_finite() || sight.seen[j] == Seen::Hidden {
                    continue;
                }
                let len = match tree.end {
                    TreeEnd::Start => d + e,
                    TreeEnd::End => e + d,
                };
                lo = lo.min(len);
                hi = hi.max(len);
                all.push(Through(len, j));
            }
            let mut found: Option<(f64, usize)> = None;
            let mut rest = &mut all[..];
            let mut width = WINDOW_M;
            while !rest.is_empty() {
                // The corners up to `limit` to the front, in order; the
                // last window takes the rest (whatever its lengths are).
                let limit = lo + width;
                let k = if limit >= hi {
                    rest.len()
                } else {
                    let mut k = 0;
                    for i in 0..rest.len() {
                        if rest[i].0 <= limit {
                            rest.swap(i, k);
                            k += 1;
                        }
                    }
                    k
                };
                let (window, later) = std::mem::take(&mut rest).split_at_mut(k);
                window.sort_unstable();
                for &Through(len, j) in window.iter() {
                    if found.is_some_and(|(best, _)| len > best + TIE_M) {
                        return Some(found);
                    }
                    let visible = match sight.seen[j] {
                        Seen::Visible => true,
                        Seen::Hidden => false,
                        Seen::Unknown => {
                            // Tested in the direction A* tests it.
                            let v = match tree.end {
                                TreeEnd::Start => self.is_free(self.nodes[j], b),
                                TreeEnd::End => self.is_free(a, self.nodes[j]),
                            };
                            sight.seen[j] = if v { Seen::Visible } else { Seen::Hidden };
                            v
                        }
                    };
                    if visible {
                        if found.is_some() {
                            return None;
                        }
                        found = Some((len, j));
                    }
                }
                rest = later;
                lo = limit;
                width *= 2.0;
            }
            Some(found)
        });
        // Two visible corners within TIE_M: a tie.
        let Some(found) = found else {
            return TreePath::Tie;
        };
        let Some((_, u)) = found else {
            return TreePath::Found(None);
        };
        if !tree.unique[u] {
            return TreePath::Tie;
        }
        let mut corners = Vec::new();
        let mut k = u;
        while k != usize::MAX {
            corners.push(k);
            k = tree.link[k];
        }
        if tree.end == TreeEnd::Start {
            corners.reverse();
        }
        TreePath::Found(Some(self.polyline(a, &corners, b)))
    }

    /// The path `a → corners → b` with its length summed as A* sums it:
    /// from `a`, edge by edge, with the graph's own edge lengths.
    fn polyline(&self, a: Point2<f64>, corners: &[usize], b: Point2<f64>) -> Path2 {
        let n = self.nodes.len();
        let mut points = Vec::with_capacity(corners.len() + 2);
        points.push(a);
        let mut length = 0.0;
        let mut prev = usize::MAX;
        for &c in corners {
            length = if prev == usize::MAX {
                (self.nodes[c] - a).norm()
            } else {
                length + self.dist[prev * n + c]
            };
            points.push(self.nodes[c]);
            prev = c;
        }
        length += (b - self.nodes[prev]).norm();
        points.push(b);
        Path2 { points, length }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2<f64> {
        Point2::new(x, y)
    }

    #[test]
    fn segment_through_box_is_blocked() {
        let r = Rect::new(10.0, 10.0, 20.0, 20.0);
        assert!(segment_hits_rect(p(0.0, 15.0), p(30.0, 15.0), &r, 0.0));
        assert!(!segment_hits_rect(p(0.0, 25.0), p(30.0, 25.0), &r, 0.0));
        // Ends inside: blocked.
        assert!(segment_hits_rect(p(0.0, 15.0), p(15.0, 15.0), &r, 0.0));
        // Stops short of the box: free.
        assert!(!segment_hits_rect(p(0.0, 15.0), p(9.99, 15.0), &r, 0.0));
    }

    #[test]
    fn grazing_is_free_but_entering_is_not() {
        let r = Rect::new(10.0, 10.0, 20.0, 20.0);
        // Along the top edge exactly: grazes.
        assert!(!segment_hits_rect(p(0.0, 20.0), p(30.0, 20.0), &r, 0.0));
        // Through a corner diagonally: x + y = 40 touches (20, 20) only.
        assert!(!segment_hits_rect(p(0.0, 40.0), p(40.0, 0.0), &r, 0.0));
        // x + y = 30 cuts the box through (15, 15).
        assert!(segment_hits_rect(p(0.0, 30.0), p(30.0, 0.0), &r, 0.0));
        // A hair inside the edge: enters.
        assert!(segment_hits_rect(p(0.0, 19.999), p(30.0, 19.999), &r, 0.0));
        // ... but not once the box is shrunk by a tolerance larger than that.
        assert!(!segment_hits_rect(
            p(0.0, 19.999),
            p(30.0, 19.999),
            &r,
            0.01
        ));
    }

    #[test]
    fn box_height_matters() {
        let ob = Obstacle {
            rect: Rect::new(10.0, 10.0, 20.0, 20.0),
            top: 100.0,
        };
        let a = Point3::new(0.0, 15.0, 120.0);
        let b = Point3::new(30.0, 15.0, 120.0);
        assert!(!segment_hits_box(a, b, &ob, 0.0));
        let a = Point3::new(0.0, 15.0, 99.0);
        let b = Point3::new(30.0, 15.0, 99.0);
        assert!(segment_hits_box(a, b, &ob, 0.0));
        // Exactly at the top: grazes.
        let a = Point3::new(0.0, 15.0, 100.0);
        let b = Point3::new(30.0, 15.0, 100.0);
        assert!(!segment_hits_box(a, b, &ob, 0.0));
        // A vertical climb inside the footprint.
        let a = Point3::new(15.0, 15.0, 0.0);
        let b = Point3::new(15.0, 15.0, 150.0);
        assert!(segment_hits_box(a, b, &ob, 0.0));
        // A vertical climb beside it.
        let a = Point3::new(25.0, 15.0, 0.0);
        let b = Point3::new(25.0, 15.0, 150.0);
        assert!(!segment_hits_box(a, b, &ob, 0.0));
    }

    #[test]
    fn detour_around_one_box_has_the_right_length() {
        // Box [10,20]x[0,20] blocks the line y = 10 from (0,10) to (30,10).
        // With margin 0 the shortest path goes over the top corners
        // (10,20) and (20,20): sqrt(10²+10²) + 10 + sqrt(10²+10²).
        let r = Rect::new(10.0, 0.0, 20.0, 20.0);
        let bounds = Rect::new(-100.0, -100.0, 100.0, 100.0);
        let g = VisibilityGraph::new(vec![r], bounds, 0.0);
        let path = g.shortest_path(p(0.0, 10.0), p(30.0, 10.0)).unwrap();
        let expect = 2.0 * 200f64.sqrt() + 10.0;
        assert!((path.length - expect).abs() < 1e-9, "{}", path.length);
        assert_eq!(path.points.len(), 4);
        // Every leg of the path is free (grazing allowed).
        for w in path.points.windows(2) {
            assert!(!segment_hits_rect(w[0], w[1], &r, 1e-9));
        }
        // The Manhattan estimate bounds the true detour from above here.
        assert!(manhattan_estimate(p(0.0, 10.0), p(30.0, 10.0)) <= path.length + 20.0);
    }

    #[test]
    fn detour_with_margin_stays_outside() {
        let r = Rect::new(10.0, 0.0, 20.0, 20.0);
        let bounds = Rect::new(-100.0, -100.0, 100.0, 100.0);
        let g = VisibilityGraph::new(vec![r], bounds, 1.0);
        let path = g.shortest_path(p(0.0, 10.0), p(30.0, 10.0)).unwrap();
        for w in path.points.windows(2) {
            assert!(!segment_hits_rect(w[0], w[1], &r.inflate(0.5), 0.0));
        }
        assert!(path.length > 2.0 * 200f64.sqrt() + 10.0);
    }

    #[test]
    fn enclosed_target_is_unreachable() {
        // Four walls around (50,50).
        let rects = vec![
            Rect::new(40.0, 40.0, 60.0, 42.0),
            Rect::new(40.0, 58.0, 60.0, 60.0),
            Rect::new(40.0, 40.0, 42.0, 60.0),
            Rect::new(58.0, 40.0, 60.0, 60.0),
        ];
        let bounds = Rect::new(0.0, 0.0, 100.0, 100.0);
        let g = VisibilityGraph::new(rects, bounds, 0.5);
        assert!(g.shortest_path(p(5.0, 5.0), p(50.0, 50.0)).is_none());
        assert!(g.shortest_path(p(5.0, 5.0), p(95.0, 95.0)).is_some());
    }

    #[test]
    fn path_avoids_two_boxes() {
        let rects = vec![
            Rect::new(10.0, -50.0, 20.0, 30.0),
            Rect::new(40.0, -30.0, 50.0, 50.0),
        ];
        let bounds = Rect::new(-100.0, -100.0, 100.0, 100.0);
        let g = VisibilityGraph::new(rects.clone(), bounds, 1.0);
        let path = g.shortest_path(p(0.0, 0.0), p(60.0, 0.0)).unwrap();
        for w in path.points.windows(2) {
            for r in &rects {
                assert!(!segment_hits_rect(w[0], w[1], r, 0.0));
            }
        }
        assert!(path.length > 60.0);
    }

    /// A random layout: boxes (overlapping ones too) on a map, on a 10 m
    /// grid when `grid` is set so that corners line up and paths tie.
    fn layout(seed: u64, boxes: usize, grid: bool) -> (Vec<Rect>, Rect) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut snap = |lo: f64, hi: f64| {
            let v: f64 = rng.random_range(lo..hi);
            if grid { (v / 10.0).round() * 10.0 } else { v }
        };
        let rects = (0..boxes)
            .map(|_| {
                let (x, y) = (snap(0.0, 900.0), snap(0.0, 900.0));
                Rect::new(x, y, x + snap(10.0, 200.0), y + snap(10.0, 200.0))
            })
            .collect();
        (rects, Rect::new(0.0, 0.0, 1000.0, 1000.0))
    }

    /// Both trees of `root` against A* for a path to and from `other`;
    /// the number of ties (answers left to A*).
    fn check_trees(g: &VisibilityGraph, root: Point2<f64>, others: &[Point2<f64>]) -> usize {
        let mut ties = 0;
        let start = g.tree(root, TreeEnd::Start);
        let end = g.tree(root, TreeEnd::End);
        for &o in others {
            for (tree, a, b) in [(&start, root, o), (&end, o, root)] {
                match g.path_via(tree, o) {
                    TreePath::Found(p) => assert_eq!(p, g.shortest_path(a, b), "{a} → {b}"),
                    TreePath::Tie => ties += 1,
                }
            }
        }
        ties
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// The tree gives A*'s path, points and length bit for bit, on
        /// random layouts (on a grid too, where corners are collinear and
        /// paths tie), from points anywhere on the map or off it.
        #[test]
        fn tree_paths_equal_a_star(
            seed in proptest::prelude::any::<u64>(),
            boxes in 1usize..14,
            grid in proptest::prelude::any::<bool>(),
            margin in proptest::prop_oneof![proptest::strategy::Just(0.0), proptest::strategy::Just(1.0), 0.0f64..5.0],
            pts in proptest::collection::vec((-20.0f64..1020.0, -20.0f64..1020.0), 2..10),
        ) {
            let (rects, bounds) = layout(seed, boxes, grid);
            let g = VisibilityGraph::new(rects, bounds, margin);
            // On the grid the points too: symmetric detours tie exactly.
            let snap = |v: f64| if grid { (v / 10.0).round() * 10.0 } else { v };
            let pts: Vec<Point2<f64>> = pts.iter().map(|&(x, y)| p(snap(x), snap(y))).collect();
            // Roots at stops and at corners (the points ties come from).
            for &root in pts.iter().take(3).chain(g.nodes.iter().take(2)) {
                check_trees(&g, root, &pts);
                check_trees(&g, root, &g.nodes[..g.nodes.len().min(6)]);
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(128))]

        /// One point's sight, shared by the trees of many roots and used in
        /// any order, answers as a fresh one does for each (what it has
        /// seen of the corners changes no path, and no tie).
        #[test]
        fn a_shared_sight_answers_as_a_fresh_one(
            seed in proptest::prelude::any::<u64>(),
            boxes in 1usize..14,
            grid in proptest::prelude::any::<bool>(),
            pts in proptest::collection::vec((-20.0f64..1020.0, -20.0f64..1020.0), 3..10),
        ) {
            let (rects, bounds) = layout(seed, boxes, grid);
            let g = VisibilityGraph::new(rects, bounds, 1.0);
            let snap = |v: f64| if grid { (v / 10.0).round() * 10.0 } else { v };
            let pts: Vec<Point2<f64>> = pts.iter().map(|&(x, y)| p(snap(x), snap(y))).collect();
            let (other, roots) = (pts[0], &pts[1..]);
            for end in [TreeEnd::Start, TreeEnd::End] {
                let mut sight = g.sight(other, end);
                for &root in roots.iter().chain(g.nodes.iter().take(3)).chain(roots.iter().rev()) {
                    let tree = g.tree(root, end);
                    proptest::prop_assert_eq!(
                        g.path_via_sight(&tree, &mut sight),
                        g.path_via(&tree, other),
                        "{:?} {} {}", end, root, other
                    );
                }
            }
        }
    }

    /// Off a grid ties are rare: the trees answer nearly every query
    /// themselves (else the test above would pass with nothing to check).
    #[test]
    fn trees_rarely_defer_to_a_star() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut queries, mut ties, mut detours) = (0, 0, 0);
        for seed in 0..20 {
            let (rects, bounds) = layout(seed, 12, false);
            let g = VisibilityGraph::new(rects, bounds, 1.0);
            let pts: Vec<Point2<f64>> = (0..30)
                .map(|_| p(rng.random_range(0.0..1000.0), rng.random_range(0.0..1000.0)))
                .collect();
            for &root in &pts[..4] {
                ties += check_trees(&g, root, &pts);
                queries += 2 * pts.len();
                detours += pts
                    .iter()
                    .filter(|&&o| g.shortest_path(root, o).is_some_and(|q| q.points.len() > 2))
                    .count();
            }
        }
        eprintln!("{detours} detours, {ties} ties in {queries} queries");
        assert!(
            detours * 10 >= queries / 2,
            "{detours} detours in {queries} queries"
        );
        assert!(ties * 100 <= queries, "{ties} ties in {queries} queries");
    }
}
