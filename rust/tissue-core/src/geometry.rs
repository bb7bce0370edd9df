//! Small planar-geometry helpers shared by validation, energy and topology.

use nalgebra::Vector2;

pub type Vec2 = Vector2<f64>;

/// Signed area of a polygon (positive when counterclockwise), shoelace formula taken about the
/// first vertex so that far-from-origin tissues lose no digits.
pub fn signed_area(pts: &[Vec2]) -> f64 {
    let o = pts[0];
    let mut twice = 0.0;
    for i in 1..pts.len().saturating_sub(1) {
        let a = pts[i] - o;
        let b = pts[i + 1] - o;
        twice += a.x * b.y - a.y * b.x;
    }
    0.5 * twice
}

/// Area centroid of a polygon, by the shoelace sums about the origin: with q_k = p_(k+1 mod n)
/// and c_k = p_k x q_k, a = (sum c_k) / 2 and x = sum (p_k + q_k) c_k / (6 a), each sum taken
/// in order from k = 0. The same operations in the same order as the NumPy version this
/// replaced (`np.bincount` sums), so the results are bitwise the same.
pub fn centroid(pts: &[Vec2]) -> Vec2 {
    let n = pts.len();
    let (mut a, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (p, q) = (pts[k], pts[(k + 1) % n]);
        let cross = p.x * q.y - q.x * p.y;
        a += cross;
        sx += (p.x + q.x) * cross;
        sy += (p.y + q.y) * cross;
    }
    let a = a / 2.0;
    Vec2::new(sx / (6.0 * a), sy / (6.0 * a))
}

pub fn perimeter(pts: &[Vec2]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| (pts[(i + 1) % n] - pts[i]).norm()).sum()
}

/// z-component of (b - a) x (c - a).
#[inline]
pub fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// Whether closed segments [p1, p2] and [q1, q2] share any point (touching and collinear overlap
/// included). Exact predicates are not needed: validation tolerances are far above round-off.
pub fn segments_intersect(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool {
    let d1 = orient(q1, q2, p1);
    let d2 = orient(q1, q2, p2);
    let d3 = orient(p1, p2, q1);
    let d4 = orient(p1, p2, q2);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |a: Vec2, b: Vec2, p: Vec2, d: f64| {
        d == 0.0
            && p.x >= a.x.min(b.x)
            && p.x <= a.x.max(b.x)
            && p.y >= a.y.min(b.y)
            && p.y <= a.y.max(b.y)
    };
    on(q1, q2, p1, d1) || on(q1, q2, p2, d2) || on(p1, p2, q1, d3) || on(p1, p2, q2, d4)
}

/// Whether `p` lies strictly inside the polygon (crossing-number rule; points on the boundary
/// count as inside for validation, which wants to refuse touching too).
pub fn point_in_polygon(p: Vec2, pts: &[Vec2]) -> bool {
    let n = pts.len();
    let mut inside = false;
    for i in 0..n {
        let a = pts[i];
        let b = pts[(i + 1) % n];
        if orient(a, b, p) == 0.0
            && p.x >= a.x.min(b.x)
            && p.x <= a.x.max(b.x)
            && p.y >= a.y.min(b.y)
            && p.y <= a.y.max(b.y)
        {
            return true;
        }
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Counterclockwise rotation by 90 degrees.
#[inline]
pub fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// A uniform grid over a point set for the planar checks: items (edges, cell boxes) are
/// bucketed by counting sort into every bin their bounding box touches, so a check only
/// compares items that share a bin.
pub(crate) struct Grid {
    origin: Vec2,
    h: f64,
    nx: usize,
    ny: usize,
}

/// Items per bin as CSR (bin `b` holds `items[offsets[b]..offsets[b + 1]]`, ascending ids).
pub(crate) struct Buckets {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    pub(crate) fn items(&self, b: usize) -> &[u32] {
        &self.items[self.offsets[b] as usize..self.offsets[b + 1] as usize]
    }
}

impl Grid {
    /// Bins of side ~2 `scale` over the bounding box of `pos` (at most ~4 bins per point).
    pub(crate) fn around(pos: &[Vec2], scale: f64) -> Grid {
        let (lo, hi) = pos.iter().fold(
            (Vec2::repeat(f64::INFINITY), Vec2::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        );
        let (lo, hi) = if pos.is_empty() {
            (Vec2::zeros(), Vec2::zeros())
        } else {
            (lo, hi)
        };
        let extent = (hi - lo).max();
        let cap = (4 * pos.len()).max(1) as f64; // bins per axis bounded so the grid stays O(V)
        let h = (2.0 * scale).max(extent / cap.sqrt()).max(1e-9);
        let n = |d: f64| ((d / h).floor() as usize + 1).max(1);
        Grid {
            origin: lo,
            h,
            nx: n(hi.x - lo.x),
            ny: n(hi.y - lo.y),
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.nx * self.ny
    }

    fn cell(&self, p: Vec2) -> (usize, usize) {
        let c = |x: f64, n: usize| (((x / self.h).floor().max(0.0)) as usize).min(n - 1);
        (
            c(p.x - self.origin.x, self.nx),
            c(p.y - self.origin.y, self.ny),
        )
    }

    pub(crate) fn bin(&self, p: Vec2) -> usize {
        let (i, j) = self.cell(p);
        j * self.nx + i
    }

    pub(crate) fn bucket(&self, boxes: impl Iterator<Item = (Vec2, Vec2)> + Clone) -> Buckets {
        let mut offsets = vec![0u32; self.len() + 1];
        let each = |f: &mut dyn FnMut(usize, u32)| {
            for (id, (lo, hi)) in boxes.clone().enumerate() {
                let ((i0, j0), (i1, j1)) = (self.cell(lo), self.cell(hi));
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        f(j * self.nx + i, id as u32);
                    }
                }
            }
        };
        each(&mut |b, _| offsets[b + 1] += 1);
        for b in 0..self.len() {
            offsets[b + 1] += offsets[b];
        }
        let mut fill = offsets.clone();
        let mut items = vec![0u32; offsets[self.len()] as usize];
        each(&mut |b, id| {
            items[fill[b] as usize] = id;
            fill[b] += 1;
        });
        Buckets { offsets, items }
    }
}
