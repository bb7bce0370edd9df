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

/// Distance from `p` to the closed segment [a, b].
pub fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + s * ab)).norm()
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
/// bucketed into every bin their bounding box touches, so a check only compares items that
/// share a bin. The grid is sparse (only occupied bins exist), with bins of ~2 `scale` counted
/// from the bounding box's corner: pieces far apart do not share one coarse grid, and bin
/// numbers never saturate.
pub(crate) struct Grid {
    origin: Vec2,
    h: f64,
}

/// Items per occupied bin as CSR over the bins in (row, column) order: bin `keys[k]` holds
/// `items[offsets[k]..offsets[k + 1]]`, ascending ids.
pub(crate) struct Buckets {
    keys: Vec<(u64, u64)>,
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    /// The items of every occupied bin, bin by bin.
    pub(crate) fn groups(&self) -> impl Iterator<Item = &[u32]> + '_ {
        self.offsets
            .windows(2)
            .map(|w| &self.items[w[0] as usize..w[1] as usize])
    }

    /// The items of every bin that the box [lo, hi] touches, bin by bin (an item in several
    /// of them comes once per bin).
    pub(crate) fn in_box<'a>(
        &'a self,
        grid: &Grid,
        lo: Vec2,
        hi: Vec2,
    ) -> impl Iterator<Item = &'a u32> + 'a {
        let ((j0, i0), (j1, i1)) = (grid.cell(lo), grid.cell(hi));
        (j0..=j1)
            .flat_map(move |j| (i0..=i1).map(move |i| (j, i)))
            .filter_map(move |key| self.keys.binary_search(&key).ok())
            .flat_map(move |k| &self.items[self.offsets[k] as usize..self.offsets[k + 1] as usize])
    }

    /// The items in the bin of `p` (none if that bin is empty).
    pub(crate) fn at(&self, grid: &Grid, p: Vec2) -> &[u32] {
        match self.keys.binary_search(&grid.cell(p)) {
            Ok(k) => &self.items[self.offsets[k] as usize..self.offsets[k + 1] as usize],
            Err(_) => &[],
        }
    }
}

impl Grid {
    /// Bins of side ~2 `scale` over the bounding box of `pos`, coarsened (doubled) until the
    /// boxes `fit` touch at most ~4 bins each on average, so the buckets stay O(items). Bin
    /// numbers stay below 2^41 per axis (the side is at least 2^-40 of the extent).
    pub(crate) fn around(
        pos: &[Vec2],
        scale: f64,
        fit: impl Iterator<Item = (Vec2, Vec2)> + Clone,
    ) -> Grid {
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
        let h = (2.0 * scale).max(extent * (-40f64).exp2()).max(1e-9);
        let mut grid = Grid { origin: lo, h };
        let n = fit.clone().count() as f64;
        while grid.touched(fit.clone()) > 4.0 * n + 64.0 && grid.h < extent {
            grid.h *= 2.0;
        }
        grid
    }

    /// The side of a bin.
    pub(crate) fn side(&self) -> f64 {
        self.h
    }

    /// How many (bin, item) pairs bucketing `boxes` would make.
    fn touched(&self, boxes: impl Iterator<Item = (Vec2, Vec2)>) -> f64 {
        boxes
            .map(|(lo, hi)| {
                let ((j0, i0), (j1, i1)) = (self.cell(lo), self.cell(hi));
                (i1 - i0 + 1) as f64 * (j1 - j0 + 1) as f64
            })
            .sum()
    }

    /// (row, column) of the bin holding `p`.
    fn cell(&self, p: Vec2) -> (u64, u64) {
        let c = |x: f64| (x / self.h).floor().max(0.0) as u64;
        (c(p.y - self.origin.y), c(p.x - self.origin.x))
    }

    pub(crate) fn bucket(&self, boxes: impl Iterator<Item = (Vec2, Vec2)>) -> Buckets {
        let mut pairs: Vec<((u64, u64), u32)> = Vec::new();
        for (id, (lo, hi)) in boxes.enumerate() {
            let ((j0, i0), (j1, i1)) = (self.cell(lo), self.cell(hi));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    pairs.push(((j, i), id as u32));
                }
            }
        }
        pairs.sort_unstable();
        let (mut keys, mut offsets) = (Vec::new(), vec![0u32]);
        let items = pairs
            .iter()
            .enumerate()
            .map(|(k, &(key, id))| {
                if keys.last() != Some(&key) {
                    if k > 0 {
                        offsets.push(k as u32);
                    }
                    keys.push(key);
                }
                id
            })
            .collect::<Vec<u32>>();
        if !items.is_empty() {
            offsets.push(items.len() as u32);
        }
        Buckets {
            keys,
            offsets,
            items,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 100 x 100 point clouds 1e11 apart: bins stay of the clouds' spacing (no shared
    /// coarse grid, no saturated bin numbers), so no bin holds more than a few points.
    #[test]
    fn far_apart_clusters_get_fine_bins() {
        let cloud = |o: f64| {
            (0..10_000).map(move |i| Vec2::new(o + (i % 100) as f64, o + (i / 100) as f64))
        };
        let pos: Vec<Vec2> = cloud(0.0).chain(cloud(1e11)).collect();
        let boxes = pos.iter().map(|&p| (p, p));
        let grid = Grid::around(&pos, 1.0, boxes.clone());
        let b = grid.bucket(boxes);
        let largest = b.groups().map(<[u32]>::len).max().unwrap();
        assert!(largest <= 4, "a bin holds {largest} points");
        let here = b.at(&grid, pos[12_345]);
        assert!(here.contains(&12_345) && here.len() <= 4);
        assert!(b.at(&grid, Vec2::new(5e10, 5e10)).is_empty());
    }

    /// A few items spanning the whole extent coarsen the grid instead of filling ~1e22 bins.
    #[test]
    fn huge_items_coarsen_the_grid() {
        let pos = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1e11, 1e11),
            Vec2::new(1.0, 1.0),
        ];
        let boxes = [(pos[0], pos[1]), (pos[2], pos[2])].into_iter();
        let grid = Grid::around(&pos, 0.5, boxes.clone());
        let b = grid.bucket(boxes);
        assert!(b.groups().map(<[u32]>::len).sum::<usize>() <= 4 * 2 + 64);
    }
}
