//! Periodic images (docs/periodic.md): the box, image shifts and edge vectors through the box,
//! changing the box, and re-choosing the stored images of the vertices.

use super::{shift_add, shift_neg, shift_offset, HalfEdgeKey, Shift, Tissue};
use crate::error::{bad_param, Result};
use crate::geometry::Vec2;

impl Tissue {
    /// The periodic box (Lx, Ly), or `None` for a tissue with free boundaries.
    #[inline]
    pub fn periodic_box(&self) -> Option<Vec2> {
        self.periodic_box
    }

    /// Image shift S of a half-edge (dest image - origin image); [0, 0] if not periodic.
    #[inline]
    pub fn shift(&self, h: HalfEdgeKey) -> Shift {
        self.halfedges[h].shift
    }

    /// The vector of half-edge `h`: r_dest - r_origin (+ S L on a periodic tissue).
    pub fn edge_vector(&self, h: HalfEdgeKey) -> Vec2 {
        let he = &self.halfedges[h];
        let d = self.vertices[self.dest(h)].pos - self.vertices[he.origin].pos;
        match self.periodic_box {
            Some(l) => d + shift_offset(he.shift, l),
            None => d,
        }
    }

    /// Change the periodic box to `box_len`. With `affine`, every vertex moves with the box
    /// (fixed scaled coordinates r / L), so every edge vector is stretched componentwise by
    /// L_new / L_old; otherwise positions stay and only the wrapped edges change.
    pub fn set_box(&mut self, box_len: Vec2, affine: bool) -> Result<()> {
        let Some(old) = self.periodic_box else {
            return bad_param("set_box: the tissue is not periodic");
        };
        if !(box_len.x.is_finite() && box_len.y.is_finite() && box_len.x > 0.0 && box_len.y > 0.0) {
            return bad_param(format!(
                "the periodic box must be finite and positive, got ({}, {})",
                box_len.x, box_len.y
            ));
        }
        if affine {
            let (fx, fy) = (box_len.x / old.x, box_len.y / old.y);
            for v in self.vertices.values_mut() {
                v.pos = Vec2::new(v.pos.x * fx, v.pos.y * fy);
            }
        }
        self.periodic_box = Some(box_len);
        if let Some(m) = self.mesh.get_mut() {
            m.set_box(box_len);
        }
        Ok(())
    }

    /// Re-choose the image of every vertex (r -> r + n L, shifts adjusted so no edge vector
    /// changes) so that the edges of a minimum spanning tree by length, and hence all short
    /// edges, have shift zero; the first vertex is wrapped into the box. Code that measures an
    /// edge as r_dest - r_origin is then right for every edge shorter than the shortest
    /// non-contractible cycle's longest edge. No-op for a non-periodic tissue.
    pub fn rebase_images(&mut self) {
        let Some(l) = self.periodic_box else { return };
        let mesh = self.mesh();
        let pos = self.positions();
        let nv = mesh.n_vertices();
        let mut order: Vec<(f64, usize)> = (0..mesh.edges.len())
            .map(|e| (mesh.edge_vector(e, &pos).norm(), e))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut parent: Vec<usize> = (0..nv).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        // Tree adjacency: (neighbour, shift from this vertex to it).
        let mut adj: Vec<Vec<(usize, Shift)>> = vec![Vec::new(); nv];
        for &(_, e) in &order {
            let [a, b] = mesh.edges[e];
            let (a, b) = (a as usize, b as usize);
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra == rb {
                continue;
            }
            parent[ra.max(rb)] = ra.min(rb);
            let s = self.halfedges[mesh.edge_halfedges[e]].shift;
            adj[a].push((b, s));
            adj[b].push((a, shift_neg(s)));
        }
        // Integer images along the tree: n_b = n_a + S(a->b).
        let mut img: Vec<Option<Shift>> = vec![None; nv];
        let p0 = pos[0];
        let root = [-(p0.x / l.x).floor() as i32, -(p0.y / l.y).floor() as i32];
        for start in 0..nv {
            if img[start].is_some() {
                continue;
            }
            img[start] = Some(if start == 0 { root } else { [0, 0] });
            let mut stack = vec![start];
            while let Some(a) = stack.pop() {
                let na = img[a].expect("visited");
                for &(b, s) in &adj[a] {
                    if img[b].is_none() {
                        img[b] = Some(shift_add(na, s));
                        stack.push(b);
                    }
                }
            }
        }
        let keys = mesh.vertex_keys.clone();
        let index = mesh.vertex_index.clone();
        for (i, k) in keys.iter().enumerate() {
            let n = img[i].expect("every vertex visited");
            if n != [0, 0] {
                self.vertices[*k].pos += shift_offset(n, l);
            }
        }
        // S'(a->b) = S + n_a - n_b, exact in integers.
        let shifts: Vec<(HalfEdgeKey, Shift)> = self
            .halfedges
            .iter()
            .map(|(h, he)| {
                let na = img[index[he.origin] as usize].expect("visited");
                let nb = img[index[self.dest(h)] as usize].expect("visited");
                (
                    h,
                    [he.shift[0] + na[0] - nb[0], he.shift[1] + na[1] - nb[1]],
                )
            })
            .collect();
        for (h, s) in shifts {
            self.halfedges[h].shift = s;
        }
        self.topology_changed();
    }
}
