//! `tissue._core.Scene`: conversion wrappers around `tissue_core::scene::Scene`.
//!
//! The scene holds the one tissue it acts on (given to the constructor, or to `from_state`):
//! its groups and constraints name that tissue's vertices, so it is never handed another.

use std::collections::BTreeMap;
use std::sync::Arc;

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::convert::events_dict;
use crate::errors::{guard, interruptible};
use crate::params::{PyRelaxOptions, PyT1Options, PyVertexModel};
use crate::tissue::PyTissue;
use tissue_core::scene::{Scene, SolveProgress};
use tissue_core::Vec2;

#[pyclass(name = "Scene", module = "tissue._core")]
pub struct PyScene {
    inner: Scene,
    tissue: Py<PyTissue>,
    /// What the running solve has done so far ([`PySolveProgress`]); each scene its own.
    progress: Arc<SolveProgress>,
}

/// `tissue._core.SolveProgress`: what a scene's running solve has done so far (its last
/// solve's totals once it returns), read from another thread while it runs. The scene is
/// borrowed by the solve, this handle is not: take it (`Scene.progress`) before the solve.
#[pyclass(name = "SolveProgress", module = "tissue._core", frozen)]
pub struct PySolveProgress(Arc<SolveProgress>);

#[pymethods]
impl PySolveProgress {
    /// Transitions applied so far.
    #[getter]
    fn transitions(&self) -> usize {
        self.0.transitions()
    }

    /// Relaxations finished so far.
    #[getter]
    fn relaxations(&self) -> usize {
        self.0.relaxations()
    }

    /// Solver iterations (flow steps, for the flow) of the finished relaxations.
    #[getter]
    fn iterations(&self) -> usize {
        self.0.iterations()
    }

    fn __repr__(&self) -> String {
        format!(
            "SolveProgress(transitions={}, relaxations={}, iterations={})",
            self.0.transitions(),
            self.0.relaxations(),
            self.0.iterations()
        )
    }
}

impl PyScene {
    fn with_tissue(inner: Scene, tissue: Py<PyTissue>) -> Self {
        Self {
            inner,
            tissue,
            progress: Arc::default(),
        }
    }
}

#[pymethods]
impl PyScene {
    /// A scene on `tissue` with the energy `model`, relaxation `relax` and T1 transitions `t1`
    /// (None: off).
    #[new]
    #[pyo3(signature = (tissue, model, relax, t1))]
    fn new(
        tissue: Py<PyTissue>,
        model: PyVertexModel,
        relax: PyRelaxOptions,
        t1: Option<PyT1Options>,
    ) -> PyResult<Self> {
        guard(|| Scene::new(model.inner, relax.inner, t1.map(|t| t.inner)))
            .map(|inner| Self::with_tissue(inner, tissue))
    }

    /// The tissue the scene acts on.
    #[getter]
    fn tissue(&self, py: Python<'_>) -> Py<PyTissue> {
        self.tissue.clone_ref(py)
    }

    /// The exact scene state as bytes, with the fingerprint of its tissue (checkpoints;
    /// tissue_core::state).
    fn to_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let t = self.tissue.bind(py).try_borrow()?;
        let state = guard(|| Ok(self.inner.to_state(&t.inner)))?;
        Ok(PyBytes::new(py, &state))
    }

    /// An independent copy of the scene with a copy of its tissue, bit for bit: a rollback
    /// point kept in memory (a tensile test takes one per loading step), without the
    /// serialization and fingerprint of `to_state`.
    fn duplicate(&self, py: Python<'_>) -> PyResult<Self> {
        let tissue = self.tissue.bind(py).try_borrow()?.clone();
        Ok(Self::with_tissue(self.inner.clone(), Py::new(py, tissue)?))
    }

    /// A scene saved by `to_state`, on `tissue`, the tissue restored with it (checked).
    #[staticmethod]
    fn from_state(py: Python<'_>, state: &[u8], tissue: Py<PyTissue>) -> PyResult<Self> {
        let inner = {
            let t = tissue.bind(py).try_borrow()?;
            guard(|| Scene::from_state(state, &t.inner))?
        };
        Ok(Self::with_tissue(inner, tissue))
    }

    fn set_group(&mut self, py: Python<'_>, name: &str, vertices: Vec<usize>) -> PyResult<()> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| self.inner.set_group(&t.inner, name, &vertices))
    }

    fn group(&self, py: Python<'_>, name: &str) -> PyResult<Vec<usize>> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| self.inner.group_indices(&t.inner, name))
    }

    fn fix_group(&mut self, py: Python<'_>, name: &str, x: bool, y: bool) -> PyResult<()> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| {
            // Checked against the tissue as every other call on the group's vertices.
            self.inner.group_indices(&t.inner, name)?;
            self.inner.fix_group(name, x, y)
        })
    }

    fn move_group(&self, py: Python<'_>, name: &str, dx: f64, dy: f64) -> PyResult<()> {
        let mut t = self.tissue.bind(py).try_borrow_mut()?;
        guard(|| self.inner.move_group(&mut t.inner, name, Vec2::new(dx, dy)))
    }

    fn reaction(&self, py: Python<'_>, name: &str) -> PyResult<(f64, f64)> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| {
            self.inner
                .group_reaction(&t.inner, name)
                .map(|f| (f.x, f.y))
        })
    }

    fn connected(&self, py: Python<'_>, a: &str, b: &str) -> PyResult<bool> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| self.inner.groups_connected(&t.inner, a, b))
    }

    fn energy(&self, py: Python<'_>) -> PyResult<f64> {
        let t = self.tissue.bind(py).try_borrow()?;
        guard(|| Ok(self.inner.energy(&t.inner)))
    }

    /// Quasi-static solve (or a timed flow); `step` and `load` label the events logged. Returns a
    /// dict with iterations, relaxations, time, residual, transitions, refused, factorizations
    /// and cg_products.
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        step: i64,
        load: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut tissue = self.tissue.bind(py).try_borrow_mut()?;
        let scene = &mut self.inner;
        let t = &mut tissue.inner;
        let progress = &*self.progress;
        let rep = interruptible(py, |poll| {
            scene.solve_reporting(t, step, load, poll, progress)
        })?;
        let d = PyDict::new(py);
        d.set_item("iterations", rep.iterations)?;
        d.set_item("relaxations", rep.relaxations)?;
        d.set_item("time", rep.time)?;
        d.set_item("residual", rep.residual)?;
        d.set_item("transitions", rep.transitions)?;
        d.set_item("refused", rep.refused)?;
        d.set_item("factorizations", rep.factorizations)?;
        d.set_item("cg_products", rep.cg_products)?;
        Ok(d)
    }

    /// The handle on what this scene's solves have done so far ([`PySolveProgress`]); taken
    /// before a solve, it can be read while the solve runs.
    #[getter]
    fn progress(&self) -> PySolveProgress {
        PySolveProgress(self.progress.clone())
    }

    #[getter]
    fn model(&self) -> PyVertexModel {
        PyVertexModel {
            inner: self.inner.model,
        }
    }

    #[getter]
    fn relax(&self) -> PyRelaxOptions {
        PyRelaxOptions {
            inner: self.inner.relax,
        }
    }

    /// The T1 settings, or None when transitions are off.
    #[getter]
    fn t1(&self) -> Option<PyT1Options> {
        self.inner.t1.map(|inner| PyT1Options { inner })
    }

    #[getter]
    fn n_events(&self) -> usize {
        self.inner.events.len()
    }

    /// The event log as a dict of equal-length columns (one row per transition).
    /// Events `start..` of the log (all by default): the tensile driver reads only each
    /// step's new ones, so its bookkeeping stays O(new events).
    #[pyo3(signature = (start=0))]
    fn events<'py>(&self, py: Python<'py>, start: usize) -> PyResult<Bound<'py, PyDict>> {
        let ev = &self.inner.events;
        events_dict(py, &ev[start.min(ev.len())..])
    }

    /// Count of logged transitions by kind.
    fn event_counts(&self) -> BTreeMap<&'static str, usize> {
        let mut m = BTreeMap::new();
        for e in &self.inner.events {
            *m.entry(e.kind.name()).or_default() += 1;
        }
        m
    }

    /// Drop the log (e.g. after the stress-free relaxation).
    fn clear_events(&mut self) {
        self.inner.events.clear();
    }

    fn short_edges<'py>(&self, py: Python<'py>, d_t: f64) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let t = self.tissue.bind(py).try_borrow()?;
        let edges = guard(|| {
            Ok(Scene::short_edges(&t.inner, d_t)
                .into_iter()
                .map(|(_, e)| e as i64)
                .collect::<Vec<_>>())
        })?;
        Ok(edges.into_pyarray(py))
    }
}
