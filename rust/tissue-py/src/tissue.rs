//! `tissue._core.Tissue`: conversion wrappers around the core graph and what it knows
//! (geometry, energy, forces, stresses, transitions, relaxation).

use std::collections::HashSet;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::convert::{from_vec2, matrices, matrix2, to_vec2};
use crate::errors::{guard, interruptible};
use crate::params::{PyRelaxOptions, PyVertexModel};
use tissue_core::hessian::hessian_csr;
use tissue_core::{builders, CellGeometry, CoreError, HalfEdgeKey, Shift, Tissue, Vec2, VertexKey};
use tissue_core::{relax, Constraints};

fn check_rows(name: &str, n: usize, expected: usize) -> Result<(), CoreError> {
    if n != expected {
        return Err(CoreError::InvalidParameter(format!(
            "{name} has {n} rows but the tissue has {expected} vertices"
        )));
    }
    Ok(())
}

fn edge_key(t: &Tissue, edge: usize) -> Result<HalfEdgeKey, CoreError> {
    t.edge_halfedge(edge).ok_or_else(|| {
        CoreError::InvalidParameter(format!("edge {edge} out of range ({} edges)", t.n_edges()))
    })
}

fn held_set(t: &Tissue, fixed: Option<&[usize]>) -> Result<HashSet<VertexKey>, CoreError> {
    let keys = &t.mesh().vertex_keys;
    fixed
        .unwrap_or(&[])
        .iter()
        .map(|&v| {
            keys.get(v).copied().ok_or_else(|| {
                CoreError::InvalidParameter(format!(
                    "fixed vertex {v} out of range ({} vertices)",
                    keys.len()
                ))
            })
        })
        .collect()
}

/// (offsets, flat indices) of a CSR list (cells' vertices or edges).
type CsrIndices<'py> = (Bound<'py, PyArray1<u32>>, Bound<'py, PyArray1<u32>>);
/// (offsets, points) of a CSR list of points (cells' polygons).
type CsrPoints<'py> = (Bound<'py, PyArray1<u32>>, Bound<'py, PyArray2<f64>>);

/// A vertex-model tissue (the core graph). Use `tissue.Tissue`, which wraps this.
#[pyclass(name = "Tissue", module = "tissue._core")]
#[derive(Clone)]
pub struct PyTissue {
    pub(crate) inner: Tissue,
}

impl PyTissue {
    fn geometry(&self) -> CellGeometry {
        let mut g = CellGeometry::default();
        g.update(self.inner.mesh(), &self.inner.positions());
        g
    }
}

#[pymethods]
impl PyTissue {
    #[staticmethod]
    fn from_polygons(
        py: Python<'_>,
        vertices: PyReadonlyArray2<'_, f64>,
        cells: Vec<Vec<i64>>,
    ) -> PyResult<Self> {
        let v = guard(|| to_vec2("vertices", &vertices))?;
        // Validating a large input takes seconds: without the GIL, and Ctrl-C stops it.
        interruptible(py, |poll| {
            Tissue::from_polygons_interruptible(&v, &cells, poll)
        })
        .map(|inner| Self { inner })
    }

    #[staticmethod]
    fn hexagonal_patch(cols: usize, rows: usize) -> PyResult<Self> {
        guard(|| builders::hexagonal_patch(cols, rows)).map(|inner| Self { inner })
    }

    #[staticmethod]
    fn hexagonal_strip(length: f64, width: f64) -> PyResult<Self> {
        guard(|| builders::hexagonal_strip(length, width)).map(|inner| Self { inner })
    }

    /// Periodic tissue: corner j of cell c is vertex cells[c][j] in image images[c][j].
    #[staticmethod]
    fn from_periodic_polygons(
        vertices: PyReadonlyArray2<'_, f64>,
        cells: Vec<Vec<i64>>,
        images: Vec<Vec<Shift>>,
        box_len: (f64, f64),
    ) -> PyResult<Self> {
        let l = Vec2::new(box_len.0, box_len.1);
        guard(|| {
            Tissue::from_periodic_polygons(&to_vec2("vertices", &vertices)?, &cells, &images, l)
        })
        .map(|inner| Self { inner })
    }

    #[staticmethod]
    fn hexagonal_periodic(cols: usize, rows: usize) -> PyResult<Self> {
        guard(|| builders::hexagonal_periodic(cols, rows)).map(|inner| Self { inner })
    }

    #[staticmethod]
    fn hexagonal_periodic_rotated(cols: usize, rows: usize) -> PyResult<Self> {
        guard(|| builders::hexagonal_periodic_rotated(cols, rows)).map(|inner| Self { inner })
    }

    /// (Lx, Ly) of a periodic tissue, else None.
    fn periodic_box(&self) -> PyResult<Option<(f64, f64)>> {
        guard(|| Ok(self.inner.periodic_box().map(|l| (l.x, l.y))))
    }

    #[pyo3(signature = (lx, ly, affine=true))]
    fn set_box(&mut self, lx: f64, ly: f64, affine: bool) -> PyResult<()> {
        guard(|| self.inner.set_box(Vec2::new(lx, ly), affine))
    }

    fn rebase_images(&mut self) -> PyResult<()> {
        guard(|| {
            self.inner.rebase_images();
            Ok(())
        })
    }

    /// (E, 2) edge vectors r_dest - r_origin (+ S L if periodic), edges as in `edges()`.
    fn edge_vectors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<Vec2> = guard(|| {
            let (m, pos) = (self.inner.mesh(), self.inner.positions());
            Ok((0..m.edges.len()).map(|e| m.edge_vector(e, &pos)).collect())
        })?;
        Ok(from_vec2(py, &v))
    }

    /// (E, 2) integer image shifts of the edges (zeros if not periodic).
    fn edge_shifts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        let a = guard(|| {
            let m = self.inner.mesh();
            Ok(match &m.periodic {
                Some(p) => Array2::from_shape_fn((m.edges.len(), 2), |(i, j)| p.edge_shift[i][j]),
                None => Array2::zeros((m.edges.len(), 2)),
            })
        })?;
        Ok(a.into_pyarray(py))
    }

    /// (offsets, (sum of sides, 2) corners): cell c's polygon is corners[offsets[c]:offsets[c+1]],
    /// unwrapped on a periodic tissue (from the stored position of its first vertex).
    fn cell_polygons<'py>(&self, py: Python<'py>) -> PyResult<CsrPoints<'py>> {
        let (offsets, pts) = guard(|| {
            let (m, pos) = (self.inner.mesh(), self.inner.positions());
            let pts: Vec<Vec2> = (0..m.n_cells())
                .flat_map(|c| m.cell_polygon(c, &pos))
                .collect();
            Ok((m.cell_offsets.clone(), pts))
        })?;
        Ok((offsets.into_pyarray(py), from_vec2(py, &pts)))
    }

    /// (offsets, flat edge indices): the edge leaving each corner of each cell.
    fn cell_edges_csr<'py>(&self, py: Python<'py>) -> PyResult<CsrIndices<'py>> {
        let (o, e) = guard(|| {
            let m = self.inner.mesh();
            Ok((m.cell_offsets.clone(), m.cell_edges.clone()))
        })?;
        Ok((o.into_pyarray(py), e.into_pyarray(py)))
    }

    fn copy(&self) -> PyResult<Self> {
        guard(|| Ok(self.clone()))
    }

    /// The exact graph state as bytes (checkpoints; tissue_core::state).
    fn to_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let state = guard(|| Ok(self.inner.to_state()))?;
        Ok(PyBytes::new(py, &state))
    }

    #[staticmethod]
    fn from_state(state: &[u8]) -> PyResult<Self> {
        guard(|| Tissue::from_state(state)).map(|inner| Self { inner })
    }

    #[getter]
    fn n_vertices(&self) -> PyResult<usize> {
        guard(|| Ok(self.inner.n_vertices()))
    }
    #[getter]
    fn n_cells(&self) -> PyResult<usize> {
        guard(|| Ok(self.inner.n_cells()))
    }
    #[getter]
    fn n_edges(&self) -> PyResult<usize> {
        guard(|| Ok(self.inner.n_edges()))
    }

    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = guard(|| Ok(self.inner.positions()))?;
        Ok(from_vec2(py, &v))
    }

    fn set_vertices(&mut self, vertices: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        guard(|| {
            let v = to_vec2("vertices", &vertices)?;
            check_rows("vertices", v.len(), self.inner.n_vertices())?;
            self.inner.set_positions(&v);
            Ok(())
        })
    }

    /// Parameter `which` (0 area_stiffness, 1 area0, 2 kappa, 3 chi) of every cell, in cell
    /// order, NaN for a cell that takes the model's; None returns every cell's to the model's.
    /// Bad values are refused naming the cell.
    #[pyo3(signature = (which, values=None))]
    fn set_cell_param(
        &mut self,
        which: usize,
        values: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<()> {
        guard(|| {
            let v: Option<Vec<Option<f64>>> = values.as_ref().map(|a| {
                a.as_array()
                    .iter()
                    .map(|&x| (!x.is_nan()).then_some(x))
                    .collect()
            });
            self.inner.set_cell_param(which, v.as_deref())
        })
    }

    /// (4, C) the cells' own area_stiffness, area0, kappa, chi; NaN where the model's is used.
    fn cell_params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let p = self.inner.cell_params();
        let mut out = Array2::from_elem((4, p.len()), f64::NAN);
        for (c, q) in p.iter().enumerate() {
            for (j, v) in q.as_array().into_iter().enumerate() {
                out[(j, c)] = v.unwrap_or(f64::NAN);
            }
        }
        out.into_pyarray(py)
    }

    /// (offsets, flat vertex indices): cell c is flat[offsets[c]:offsets[c+1]].
    fn cells_csr<'py>(&self, py: Python<'py>) -> PyResult<CsrIndices<'py>> {
        let (o, v) = guard(|| {
            let m = self.inner.mesh();
            Ok((m.cell_offsets.clone(), m.cell_vertices.clone()))
        })?;
        Ok((o.into_pyarray(py), v.into_pyarray(py)))
    }

    /// (E, 2) vertex indices of every edge.
    fn edges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let a = guard(|| {
            let e = &self.inner.mesh().edges;
            Ok(Array2::from_shape_fn((e.len(), 2), |(i, j)| e[i][j]))
        })?;
        Ok(a.into_pyarray(py))
    }

    /// (E, 2) left and right cell of every edge as oriented in `edges()`, -1 for the outside.
    fn edge_cells<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let a = guard(|| {
            let m = self.inner.mesh();
            let outside = m.n_cells() as u32;
            let cell = |c: u32| if c == outside { -1 } else { i64::from(c) };
            Ok(Array2::from_shape_fn((m.edge_cells.len(), 2), |(i, j)| {
                cell(m.edge_cells[i][j])
            }))
        })?;
        Ok(a.into_pyarray(py))
    }

    fn boundary_vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let b = guard(|| Ok(self.inner.mesh().on_boundary.clone()))?;
        Ok(b.into_pyarray(py))
    }

    fn areas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = guard(|| Ok(self.geometry()))?;
        Ok(g.area.into_pyarray(py))
    }

    fn perimeters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let g = guard(|| Ok(self.geometry()))?;
        Ok(g.perimeter.into_pyarray(py))
    }

    /// (C, 2) area centroids of the cells (of the unwrapped polygons if periodic).
    fn centroids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let c = guard(|| Ok(self.inner.mesh().cell_centroids(&self.inner.positions())))?;
        Ok(from_vec2(py, &c))
    }

    /// Total energy, Eq (2), in K_A A0^2.
    fn energy(&self, model: PyVertexModel) -> PyResult<f64> {
        guard(|| {
            Ok(model
                .inner
                .energy(self.inner.mesh(), &self.inner.positions()))
        })
    }

    /// (C,) each cell's energy e_i, with its own parameters where it has them.
    fn cell_energies<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let e = guard(|| {
            Ok(model
                .inner
                .cell_energies(self.inner.mesh(), &self.inner.positions()))
        })?;
        Ok(e.into_pyarray(py))
    }

    /// (V, 2) vertex forces F = -grad E, Eq (3).
    fn forces<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = guard(|| {
            let mut f = vec![Vec2::zeros(); self.inner.n_vertices()];
            model.inner.forces(
                self.inner.mesh(),
                &self.inner.positions(),
                &mut CellGeometry::default(),
                &mut f,
            );
            Ok(f)
        })?;
        Ok(from_vec2(py, &f))
    }

    /// (C, 2, 2) Eq (6) stress per cell.
    fn cell_stress<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let s = guard(|| {
            Ok(model
                .inner
                .cell_stresses(self.inner.mesh(), &self.inner.positions()))
        })?;
        Ok(matrices(py, &s))
    }

    /// (C, 2, 2) Eq (5) stress per cell (vertex-force form; equals Eq (6)).
    fn cell_stress_eq5<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let s = guard(|| {
            Ok(model
                .inner
                .cell_stresses_eq5(self.inner.mesh(), &self.inner.positions()))
        })?;
        Ok(matrices(py, &s))
    }

    /// (2, 2) sum_i a_i sigma_i (Eq 6; the box virial of a periodic tissue), in K_A A0^2.
    fn stress_sum<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = guard(|| {
            Ok(model
                .inner
                .stress_sum(self.inner.mesh(), &self.inner.positions()))
        })?;
        Ok(matrix2(py, &s))
    }

    /// The Hessian of the total energy of Eq (2) as CSR arrays (indptr, indices, data) of the
    /// 2V x 2V matrix, DOFs x0, y0, x1, y1, ..., columns sorted; K_A A0 (energy / length^2).
    #[allow(clippy::type_complexity)]
    fn hessian<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<i64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (t, m) = (&self.inner, model.inner);
        let h = py.allow_threads(|| guard(|| Ok(hessian_csr(&m, t.mesh(), &t.positions()))))?;
        let indptr: Vec<i64> = h.indptr.iter().map(|&i| i as i64).collect();
        let indices: Vec<i64> = h.indices.iter().map(|&i| i64::from(i)).collect();
        Ok((
            indptr.into_pyarray(py),
            indices.into_pyarray(py),
            h.data.into_pyarray(py),
        ))
    }

    /// (2, 2) area-weighted tissue stress sum_i a_i sigma_i / sum_i a_i, in K_A A0.
    fn tissue_stress<'py>(
        &self,
        py: Python<'py>,
        model: PyVertexModel,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = guard(|| {
            Ok(model
                .inner
                .tissue_stress(self.inner.mesh(), &self.inner.positions())
                .0)
        })?;
        Ok(matrix2(py, &s))
    }

    /// What a transition of edge `edge` (dense index) would be: its kind, or the reason it is
    /// refused ("refused: ...").
    #[pyo3(signature = (edge, fixed=None))]
    fn classify_edge(&self, edge: usize, fixed: Option<Vec<usize>>) -> PyResult<String> {
        guard(|| {
            let h = edge_key(&self.inner, edge)?;
            let held = held_set(&self.inner, fixed.as_deref())?;
            Ok(match self.inner.classify_edge(h, &|v| held.contains(&v)) {
                Ok(k) => k.name().to_string(),
                Err(r) => format!("refused: {r}"),
            })
        })
    }

    /// Apply the transition of edge `edge`: a T1 whose new edge has length `new_length`, a
    /// rupture, or a merge of a boundary corner. Returns (kind, [C1, C2, C3, C4]) with -1 for
    /// the outside. `fixed` lists vertices that must not move (clamps).
    #[pyo3(signature = (edge, new_length, fixed=None))]
    fn transition(
        &mut self,
        edge: usize,
        new_length: f64,
        fixed: Option<Vec<usize>>,
    ) -> PyResult<(String, Vec<i64>)> {
        guard(|| {
            let h = edge_key(&self.inner, edge)?;
            let held = held_set(&self.inner, fixed.as_deref())?;
            let tr = self
                .inner
                .transition_checked(h, new_length, &|v| held.contains(&v))?;
            let m = self.inner.mesh();
            let cells = tr
                .cells
                .iter()
                .map(|c| c.map_or(-1, |c| m.cell_index[c] as i64))
                .collect();
            Ok((tr.kind.name().to_string(), cells))
        })
    }

    /// Raise TopologyError naming the first broken invariant (`geometry`: also areas > 0).
    #[pyo3(signature = (geometry=true))]
    fn check(&self, geometry: bool) -> PyResult<()> {
        guard(|| {
            if geometry {
                self.inner.check()
            } else {
                self.inner.check_topology()
            }
        })
    }

    /// Raise InvalidTissueError for crossing edges, overlapping or inverted cells.
    fn check_planar(&self) -> PyResult<()> {
        guard(|| self.inner.check_planar())
    }

    /// (pieces, holes).
    fn topology(&self) -> PyResult<(usize, usize)> {
        guard(|| {
            let s = self.inner.topology_summary();
            Ok((s.pieces, s.holes))
        })
    }

    /// Relax to equilibrium under `model` with `options`; `fixed` is a (V, 2) bool array (True
    /// = component held). Returns (iterations, residual).
    #[pyo3(signature = (model, options, fixed=None))]
    fn relax(
        &mut self,
        py: Python<'_>,
        model: PyVertexModel,
        options: PyRelaxOptions,
        fixed: Option<PyReadonlyArray2<'_, bool>>,
    ) -> PyResult<(usize, f64)> {
        let fixed: Option<Vec<[bool; 2]>> = match fixed {
            Some(a) if a.as_array().ncols() != 2 => {
                return Err(crate::errors::to_pyerr(CoreError::InvalidParameter(
                    format!(
                        "fixed must be a (V, 2) bool array, got {} columns",
                        a.as_array().ncols()
                    ),
                )))
            }
            Some(a) => Some(
                a.as_array()
                    .rows()
                    .into_iter()
                    .map(|r| [r[0], r[1]])
                    .collect(),
            ),
            None => None,
        };
        let inner = &mut self.inner;
        interruptible(py, |poll| {
            let mut cons = Constraints::new();
            if let Some(fx) = &fixed {
                check_rows("fixed", fx.len(), inner.n_vertices())?;
                let keys = inner.mesh().vertex_keys.clone();
                for (k, m) in keys.iter().zip(fx) {
                    cons.fix(*k, m[0], m[1]);
                }
            }
            relax(inner, &model.inner, &cons, &options.inner, poll)
                .map(|r| (r.iterations, r.residual))
        })
    }
}
