//! The analytic Hessian of the total energy E = sum_i e_i, Eq (2), with respect to the vertex
//! positions (docs/newton.md).
//!
//! Per cell, with area a (shoelace), perimeter p, pressure P = k (a - a0) and tension
//! T = kappa (p - chi) (the cell's own k, a0, kappa, chi where it has them, crate::cell_params;
//! k = a0 = 1 and the model's kappa, chi otherwise), the dense block over the cell's corners is
//!
//!   H_cell = k ga ga^T + kappa gp gp^T + P Hess(a) + T Hess(p),
//!
//! where ga, gp are the corner gradients of a and p (the same ones Eq (3) is made of),
//! Hess(a) couples each corner to its two neighbours by the constant 2x2 blocks of the shoelace
//! formula, and Hess(p) is the sum over the cell's sides of [[M, -M], [-M, M]] with
//! M = (I - u u^T) / |d| for a side d of unit vector u. Periodic cells use their unwrapped
//! polygon: the image offsets are constants, so each corner's derivatives go to its vertex.
//!
//! DOFs are ordered x0, y0, x1, y1, ... The sparsity pattern (vertices sharing a cell) depends
//! only on the topology: [`HessianPattern`] computes it once per mesh, with a plan of where every
//! cell-block entry goes, and [`HessianPattern::assemble`] refreshes the values. Assembly is a
//! *gather* like the force pass: each vertex's two rows sum the blocks of the cells at that
//! vertex in a fixed order (its corners in ascending order, then the cell's corners in order),
//! so the values are bitwise independent of the thread count.

use rayon::prelude::*;

use crate::constraints::Constraints;
use crate::energy::{CellGeometry, VertexModel, PAR_MIN_LEN};
use crate::geometry::Vec2;
use crate::mesh::Mesh;

/// A sparse matrix in compressed sparse row form: the columns of row `r` are
/// `indices[indptr[r]..indptr[r + 1]]` (sorted, no duplicates), its values the same range of
/// `data`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Csr {
    pub n_rows: usize,
    pub n_cols: usize,
    pub indptr: Vec<usize>,
    pub indices: Vec<u32>,
    pub data: Vec<f64>,
}

impl Csr {
    pub fn nnz(&self) -> usize {
        self.data.len()
    }

    /// y = A x, each row summed left to right.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.n_cols, "vector length");
        (0..self.n_rows)
            .map(|r| {
                let (lo, hi) = (self.indptr[r], self.indptr[r + 1]);
                self.indices[lo..hi]
                    .iter()
                    .zip(&self.data[lo..hi])
                    .map(|(&c, &v)| v * x[c as usize])
                    .sum()
            })
            .collect()
    }

    /// Entry (r, c), zero outside the pattern.
    pub fn get(&self, r: usize, c: usize) -> f64 {
        let (lo, hi) = (self.indptr[r], self.indptr[r + 1]);
        match self.indices[lo..hi].binary_search(&(c as u32)) {
            Ok(k) => self.data[lo + k],
            Err(_) => 0.0,
        }
    }
}

/// What the gather needs of each cell corner: the gradients of the cell's area and perimeter
/// with respect to the corner, and M = (I - u u^T) / |d| of the side leaving it, as (xx, xy, yy).
#[derive(Debug, Clone, Copy, Default)]
struct CornerTerms {
    ga: Vec2,
    gp: Vec2,
    m: [f64; 3],
}

/// Vertices per parallel work item of the gather.
const GATHER_CHUNK: usize = 512;

/// The Hessian's sparsity pattern on one mesh and the plan that sums cell blocks into it.
///
/// Vertex i's rows 2i and 2i+1 have the same columns 2j, 2j+1 for every neighbour j (a vertex
/// sharing a cell with i, i itself included) in ascending order, so vertex i's values are one
/// contiguous run of 4 n_i entries: row 2i then row 2i+1.
#[derive(Debug, Clone)]
pub struct HessianPattern {
    n_vertices: usize,
    /// Neighbours of each vertex (CSR, sorted).
    nbr_offsets: Vec<u32>,
    nbr: Vec<u32>,
    /// Corners at each vertex (CSR over indices into `Mesh::cell_vertices`, ascending).
    corner_offsets: Vec<u32>,
    corners: Vec<u32>,
    /// The cell of each corner.
    corner_cell: Vec<u32>,
    /// For vertex i, each of its corners (c, k) in order and each corner l of c in order: the
    /// position of l's vertex in i's neighbour list. Offsets per vertex.
    slot_offsets: Vec<u32>,
    slots: Vec<u32>,
    /// Topology the pattern was made for (to check that a mesh still matches).
    cell_offsets: Vec<u32>,
    cell_vertices: Vec<u32>,
    /// Scratch: per-corner terms, refreshed by every assembly.
    terms: Vec<CornerTerms>,
    geo: CellGeometry,
}

impl HessianPattern {
    pub fn new(mesh: &Mesh) -> Self {
        let nv = mesh.n_vertices();
        let nc = mesh.n_cells();
        let mut corner_cell = Vec::with_capacity(mesh.cell_vertices.len());
        for c in 0..nc {
            corner_cell.extend(std::iter::repeat_n(c as u32, mesh.cell(c).len()));
        }
        // Corners at each vertex, by counting sort (ascending corner index per vertex).
        let mut corner_offsets = vec![0u32; nv + 1];
        for &v in &mesh.cell_vertices {
            corner_offsets[v as usize + 1] += 1;
        }
        for v in 0..nv {
            corner_offsets[v + 1] += corner_offsets[v];
        }
        let mut fill = corner_offsets.clone();
        let mut corners = vec![0u32; mesh.cell_vertices.len()];
        for (g, &v) in mesh.cell_vertices.iter().enumerate() {
            corners[fill[v as usize] as usize] = g as u32;
            fill[v as usize] += 1;
        }
        let corners_of =
            |v: usize| &corners[corner_offsets[v] as usize..corner_offsets[v + 1] as usize];
        let mut nbr_offsets = Vec::with_capacity(nv + 1);
        let mut nbr = Vec::new();
        let mut slot_offsets = Vec::with_capacity(nv + 1);
        let mut slots = Vec::new();
        nbr_offsets.push(0u32);
        slot_offsets.push(0u32);
        let mut row: Vec<u32> = Vec::new();
        for v in 0..nv {
            row.clear();
            for &g in corners_of(v) {
                row.extend_from_slice(mesh.cell(corner_cell[g as usize] as usize));
            }
            row.sort_unstable();
            row.dedup();
            for &g in corners_of(v) {
                for &w in mesh.cell(corner_cell[g as usize] as usize) {
                    slots.push(
                        row.binary_search(&w)
                            .expect("a cell's vertex is a neighbour")
                            as u32,
                    );
                }
            }
            nbr.extend_from_slice(&row);
            nbr_offsets.push(nbr.len() as u32);
            slot_offsets.push(slots.len() as u32);
        }
        HessianPattern {
            n_vertices: nv,
            nbr_offsets,
            nbr,
            corner_offsets,
            corners,
            corner_cell,
            slot_offsets,
            slots,
            cell_offsets: mesh.cell_offsets.clone(),
            cell_vertices: mesh.cell_vertices.clone(),
            terms: Vec::new(),
            geo: CellGeometry::default(),
        }
    }

    /// Whether `mesh` has the topology this pattern was made for.
    pub fn matches(&self, mesh: &Mesh) -> bool {
        self.cell_offsets == mesh.cell_offsets && self.cell_vertices == mesh.cell_vertices
    }

    /// Number of DOFs, 2 per vertex.
    pub fn n_dofs(&self) -> usize {
        2 * self.n_vertices
    }

    /// Number of stored entries (both triangles).
    pub fn nnz(&self) -> usize {
        4 * self.nbr.len()
    }

    /// Row pointers of the full 2V x 2V matrix.
    pub fn indptr(&self) -> Vec<usize> {
        let mut out = Vec::with_capacity(2 * self.n_vertices + 1);
        for v in 0..self.n_vertices {
            let (lo, hi) = (
                self.nbr_offsets[v] as usize,
                self.nbr_offsets[v + 1] as usize,
            );
            out.push(4 * lo);
            out.push(4 * lo + 2 * (hi - lo));
        }
        out.push(self.nnz());
        out
    }

    /// Column indices of the full matrix, in the order of [`HessianPattern::indptr`].
    pub fn indices(&self) -> Vec<u32> {
        let mut out = Vec::with_capacity(self.nnz());
        for v in 0..self.n_vertices {
            let row = &self.nbr[self.nbr_offsets[v] as usize..self.nbr_offsets[v + 1] as usize];
            for _axis in 0..2 {
                for &w in row {
                    out.extend_from_slice(&[2 * w, 2 * w + 1]);
                }
            }
        }
        out
    }

    /// The Hessian's values at `pos` into `data` (length [`HessianPattern::nnz`]), in the
    /// order of [`HessianPattern::indices`].
    pub fn assemble(&mut self, model: &VertexModel, mesh: &Mesh, pos: &[Vec2], data: &mut [f64]) {
        assert!(
            self.matches(mesh),
            "the Hessian pattern was made for another mesh"
        );
        assert_eq!(data.len(), self.nnz(), "Hessian value buffer length");
        self.geo.update(mesh, pos);
        self.update_terms(mesh, pos);
        let (geo, terms) = (&self.geo, &self.terms);
        let pat = &*self;
        // Contiguous runs of GATHER_CHUNK vertices' values, one work item each.
        let mut chunks: Vec<(usize, &mut [f64])> =
            Vec::with_capacity(pat.n_vertices / GATHER_CHUNK + 1);
        let mut rest = data;
        let mut v0 = 0;
        while v0 < pat.n_vertices {
            let v1 = (v0 + GATHER_CHUNK).min(pat.n_vertices);
            let len = 4 * (pat.nbr_offsets[v1] - pat.nbr_offsets[v0]) as usize;
            let (head, tail) = rest.split_at_mut(len);
            chunks.push((v0, head));
            rest = tail;
            v0 = v1;
        }
        let gather = |(v0, out): (usize, &mut [f64])| {
            let base = 4 * pat.nbr_offsets[v0] as usize;
            let v1 = (v0 + GATHER_CHUNK).min(pat.n_vertices);
            for v in v0..v1 {
                let lo = 4 * pat.nbr_offsets[v] as usize - base;
                let nb = (pat.nbr_offsets[v + 1] - pat.nbr_offsets[v]) as usize;
                pat.gather_vertex(model, mesh, geo, terms, v, &mut out[lo..lo + 4 * nb], nb);
            }
        };
        if pat.n_vertices < PAR_MIN_LEN {
            chunks.into_iter().for_each(gather);
        } else {
            chunks.into_par_iter().for_each(gather);
        }
    }

    /// Corner gradients and side matrices of every cell, from the sides d_k = q_{k+1} - q_k of
    /// its (unwrapped) polygon.
    fn update_terms(&mut self, mesh: &Mesh, pos: &[Vec2]) {
        self.terms
            .resize(mesh.cell_vertices.len(), CornerTerms::default());
        let geo = &self.geo;
        let corner_cell = &self.corner_cell;
        let side = |g: usize| -> Vec2 {
            match &mesh.periodic {
                Some(p) => p.cell_edge_sign[g] * geo.edge_vec[mesh.cell_edges[g] as usize],
                None => {
                    let c = corner_cell[g] as usize;
                    let (lo, hi) = (
                        mesh.cell_offsets[c] as usize,
                        mesh.cell_offsets[c + 1] as usize,
                    );
                    let next = if g + 1 == hi { lo } else { g + 1 };
                    pos[mesh.cell_vertices[next] as usize] - pos[mesh.cell_vertices[g] as usize]
                }
            }
        };
        self.terms
            .par_iter_mut()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(g, t)| {
                let c = corner_cell[g] as usize;
                let lo = mesh.cell_offsets[c] as usize;
                let prev = if g == lo {
                    mesh.cell_offsets[c + 1] as usize - 1
                } else {
                    g - 1
                };
                let (d0, d1) = (side(prev), side(g));
                let (l0, l1) = (
                    d0.norm().max(f64::MIN_POSITIVE),
                    d1.norm().max(f64::MIN_POSITIVE),
                );
                let (u0, u1) = (d0 / l0, d1 / l1);
                // da/dq_k = 1/2 perp^T (q_{k+1} - q_{k-1}); dp/dq_k = u_{k-1} - u_k (Eq 3).
                let e = d0 + d1;
                t.ga = 0.5 * Vec2::new(e.y, -e.x);
                t.gp = u0 - u1;
                t.m = [
                    (1.0 - u1.x * u1.x) / l1,
                    -u1.x * u1.y / l1,
                    (1.0 - u1.y * u1.y) / l1,
                ];
            });
    }

    /// Vertex `v`'s two rows (`out`: row 2v then row 2v+1, `nb` blocks each).
    #[inline]
    fn gather_vertex(
        &self,
        model: &VertexModel,
        mesh: &Mesh,
        geo: &CellGeometry,
        terms: &[CornerTerms],
        v: usize,
        out: &mut [f64],
        nb: usize,
    ) {
        out.fill(0.0);
        let (row_x, row_y) = out.split_at_mut(2 * nb);
        let params = mesh.cell_param_table();
        let mut s = self.slot_offsets[v] as usize;
        for &g in
            &self.corners[self.corner_offsets[v] as usize..self.corner_offsets[v + 1] as usize]
        {
            let g = g as usize;
            let c = self.corner_cell[g] as usize;
            let (lo, hi) = (
                mesh.cell_offsets[c] as usize,
                mesh.cell_offsets[c + 1] as usize,
            );
            let n = hi - lo;
            let k = g - lo;
            let cm = model.cell_model(params, c);
            let (k_a, kappa) = (cm.k, cm.kappa);
            let pressure = cm.pressure(geo.area[c]);
            let tension = cm.tension(geo.perimeter[c]);
            let tk = terms[g];
            let (next, prev) = ((k + 1) % n, (k + n - 1) % n);
            let m_prev = terms[lo + prev].m;
            let cell_terms = &terms[lo..hi];
            for (l, tl) in cell_terms.iter().enumerate() {
                // Gauss-Newton part: k ga_k ga_l^T + kappa gp_k gp_l^T (k and kappa applied last,
                // so block (l, k) is bitwise the transpose of block (k, l); k = 1 is exact).
                let mut b = [
                    k_a * (tk.ga.x * tl.ga.x) + kappa * (tk.gp.x * tl.gp.x),
                    k_a * (tk.ga.x * tl.ga.y) + kappa * (tk.gp.x * tl.gp.y),
                    k_a * (tk.ga.y * tl.ga.x) + kappa * (tk.gp.y * tl.gp.x),
                    k_a * (tk.ga.y * tl.ga.y) + kappa * (tk.gp.y * tl.gp.y),
                ];
                // Curvature part: P Hess(a) + T Hess(p), nonzero for l = k and its neighbours.
                if l == k {
                    let m = tk.m;
                    b[0] += tension * (m_prev[0] + m[0]);
                    b[1] += tension * (m_prev[1] + m[1]);
                    b[2] += tension * (m_prev[1] + m[1]);
                    b[3] += tension * (m_prev[2] + m[2]);
                }
                if l == next {
                    // d2a / dx_k dy_{k+1} = 1/2, d2a / dy_k dx_{k+1} = -1/2.
                    let m = tk.m;
                    b[0] -= tension * m[0];
                    b[1] += 0.5 * pressure - tension * m[1];
                    b[2] += -0.5 * pressure - tension * m[1];
                    b[3] -= tension * m[2];
                }
                if l == prev {
                    b[0] -= tension * m_prev[0];
                    b[1] += -0.5 * pressure - tension * m_prev[1];
                    b[2] += 0.5 * pressure - tension * m_prev[1];
                    b[3] -= tension * m_prev[2];
                }
                let q = 2 * self.slots[s] as usize;
                s += 1;
                row_x[q] += b[0];
                row_x[q + 1] += b[1];
                row_y[q] += b[2];
                row_y[q + 1] += b[3];
            }
        }
    }

    /// The full Hessian as a [`Csr`] (values at `pos`).
    pub fn to_csr(&mut self, model: &VertexModel, mesh: &Mesh, pos: &[Vec2]) -> Csr {
        let mut data = vec![0.0; self.nnz()];
        self.assemble(model, mesh, pos, &mut data);
        Csr {
            n_rows: self.n_dofs(),
            n_cols: self.n_dofs(),
            indptr: self.indptr(),
            indices: self.indices(),
            data,
        }
    }
}

/// The full Hessian of the total energy at `pos`: 2V x 2V, DOFs x0, y0, x1, y1, ...
pub fn hessian_csr(model: &VertexModel, mesh: &Mesh, pos: &[Vec2]) -> Csr {
    HessianPattern::new(mesh).to_csr(model, mesh, pos)
}

/// The free degrees of freedom of a constrained mesh: `dofs[r]` is the full DOF index
/// (2 v + axis) of reduced DOF r, in ascending order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FreeDofs {
    pub dofs: Vec<u32>,
    /// Full DOF -> reduced DOF, `u32::MAX` for a fixed one.
    pub reduced: Vec<u32>,
}

impl FreeDofs {
    /// From a dense mask as [`Constraints::free_mask`] gives it (1.0 free, 0.0 fixed).
    pub fn from_mask(mask: &[Vec2]) -> Self {
        let mut dofs = Vec::new();
        let mut reduced = vec![u32::MAX; 2 * mask.len()];
        for (v, m) in mask.iter().enumerate() {
            for axis in 0..2 {
                if m[axis] != 0.0 {
                    reduced[2 * v + axis] = dofs.len() as u32;
                    dofs.push((2 * v + axis) as u32);
                }
            }
        }
        FreeDofs { dofs, reduced }
    }

    pub fn len(&self) -> usize {
        self.dofs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.dofs.is_empty()
    }
}

/// The pattern of the Hessian restricted to free DOFs (rows and columns of fixed DOFs
/// eliminated), with where each of its entries sits in the full matrix's values.
#[derive(Debug, Clone)]
pub struct ReducedPattern {
    pub free: FreeDofs,
    /// CSR of the reduced matrix (one triangle or both, see [`ReducedPattern::new`]).
    pub indptr: Vec<u32>,
    pub indices: Vec<u32>,
    /// Index into the full matrix's values of each reduced entry.
    pub source: Vec<u32>,
    /// Position of each row's diagonal entry in `indices`.
    pub diagonal: Vec<u32>,
}

impl ReducedPattern {
    /// The reduced pattern of `pattern` for the free DOFs; with `upper_only`, only the entries
    /// on or above the diagonal (which, read as compressed columns, is the lower triangle).
    pub fn new(pattern: &HessianPattern, free: FreeDofs, upper_only: bool) -> Self {
        let full_ptr = pattern.indptr();
        let full_idx = pattern.indices();
        let mut indptr = Vec::with_capacity(free.len() + 1);
        let (mut indices, mut source, mut diagonal) =
            (Vec::new(), Vec::new(), Vec::with_capacity(free.len()));
        indptr.push(0u32);
        for (r, &dof) in free.dofs.iter().enumerate() {
            let (lo, hi) = (full_ptr[dof as usize], full_ptr[dof as usize + 1]);
            for k in lo..hi {
                let c = free.reduced[full_idx[k] as usize];
                if c == u32::MAX || (upper_only && (c as usize) < r) {
                    continue;
                }
                if c as usize == r {
                    diagonal.push(indices.len() as u32);
                }
                indices.push(c);
                source.push(k as u32);
            }
            indptr.push(indices.len() as u32);
        }
        ReducedPattern {
            free,
            indptr,
            indices,
            source,
            diagonal,
        }
    }

    /// The reduced values from the full matrix's values.
    pub fn gather(&self, full: &[f64], out: &mut Vec<f64>) {
        out.resize(self.source.len(), 0.0);
        out.par_iter_mut()
            .zip(self.source.par_iter())
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(o, &k)| *o = full[k as usize]);
    }
}

/// The Hessian over the free DOFs of `constraints` (both triangles), and the DOF map.
pub fn reduced_hessian_csr(
    model: &VertexModel,
    mesh: &Mesh,
    pos: &[Vec2],
    constraints: &Constraints,
) -> (Csr, FreeDofs) {
    let mut pattern = HessianPattern::new(mesh);
    let mut full = vec![0.0; pattern.nnz()];
    pattern.assemble(model, mesh, pos, &mut full);
    let free = FreeDofs::from_mask(&constraints.free_mask(mesh));
    let red = ReducedPattern::new(&pattern, free, false);
    let mut data = Vec::new();
    red.gather(&full, &mut data);
    let n = red.free.len();
    let csr = Csr {
        n_rows: n,
        n_cols: n,
        indptr: red.indptr.iter().map(|&p| p as usize).collect(),
        indices: red.indices,
        data,
    };
    (csr, red.free)
}
