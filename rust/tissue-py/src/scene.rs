//! `tissue._core.Scene`: conversion wrappers around `tissue_core::scene::Scene`.

use std::collections::HashMap;

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors::{guard, interruptible};
use crate::{solver_options, PyTissue};
use tissue_core::scene::{Scene, T1Mode, T1Options};
use tissue_core::{CoreError, Vec2, VertexModel};

/// A core scene from the binding's keyword arguments (shared by `Scene` and the periodic driver).
pub(crate) fn build_scene(
    kappa: f64,
    chi: f64,
    solver: &str,
    tol: f64,
    max_iter: usize,
    dt: Option<f64>,
    t1: bool,
    d_t: f64,
    new_length_factor: f64,
    t1_mode: &str,
    max_transitions_per_solve: usize,
    collapse_fraction: f64,
) -> Result<Scene, CoreError> {
    let model = VertexModel::new(kappa, chi)?;
    let relax = solver_options(solver, tol, max_iter, dt)?;
    let mode = T1Mode::from_name(t1_mode)?;
    let t1 = t1.then_some(T1Options {
        d_t,
        new_length_factor,
        mode,
        max_per_solve: max_transitions_per_solve,
        collapse_fraction,
    });
    Scene::new(model, relax, t1)
}

#[pyclass(name = "Scene", module = "tissue._core")]
pub struct PyScene {
    inner: Scene,
}

#[pymethods]
impl PyScene {
    #[new]
    #[pyo3(signature = (kappa, chi, solver="fire", tol=1e-8, max_iter=1_000_000, dt=None,
                        t1=true, d_t=0.1, new_length_factor=1.5, t1_mode="sequential",
                        max_transitions_per_solve=10_000, collapse_fraction=0.5))]
    fn new(
        kappa: f64,
        chi: f64,
        solver: &str,
        tol: f64,
        max_iter: usize,
        dt: Option<f64>,
        t1: bool,
        d_t: f64,
        new_length_factor: f64,
        t1_mode: &str,
        max_transitions_per_solve: usize,
        collapse_fraction: f64,
    ) -> PyResult<Self> {
        guard(|| {
            build_scene(kappa, chi, solver, tol, max_iter, dt, t1, d_t, new_length_factor, t1_mode,
                        max_transitions_per_solve, collapse_fraction)
            .map(|inner| Self { inner })
        })
    }

    /// The exact scene state as bytes (checkpoints; tissue_core::state).
    fn to_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_state())
    }

    /// A scene saved by `to_state`, checked against the tissue restored with it.
    #[staticmethod]
    fn from_state(state: &[u8], tissue: PyRef<'_, PyTissue>) -> PyResult<Self> {
        guard(|| Scene::from_state(state, &tissue.inner)).map(|inner| Self { inner })
    }

    fn set_group(&mut self, tissue: PyRef<'_, PyTissue>, name: &str, vertices: Vec<usize>) -> PyResult<()> {
        guard(|| self.inner.set_group(&tissue.inner, name, &vertices))
    }

    fn group(&self, tissue: PyRef<'_, PyTissue>, name: &str) -> PyResult<Vec<usize>> {
        guard(|| self.inner.group_indices(&tissue.inner, name))
    }

    fn fix_group(&mut self, name: &str, x: bool, y: bool) -> PyResult<()> {
        guard(|| self.inner.fix_group(name, x, y))
    }

    fn move_group(&self, mut tissue: PyRefMut<'_, PyTissue>, name: &str, dx: f64, dy: f64) -> PyResult<()> {
        guard(|| self.inner.move_group(&mut tissue.inner, name, Vec2::new(dx, dy)))
    }

    fn reaction(&self, tissue: PyRef<'_, PyTissue>, name: &str) -> PyResult<(f64, f64)> {
        guard(|| self.inner.group_reaction(&tissue.inner, name).map(|f| (f.x, f.y)))
    }

    fn connected(&self, tissue: PyRef<'_, PyTissue>, a: &str, b: &str) -> PyResult<bool> {
        guard(|| self.inner.groups_connected(&tissue.inner, a, b))
    }

    fn energy(&self, tissue: PyRef<'_, PyTissue>) -> f64 {
        self.inner.energy(&tissue.inner)
    }

    /// Quasi-static solve; returns a dict with iterations, relaxations, residual,
    /// transitions and refused.
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        mut tissue: PyRefMut<'_, PyTissue>,
        step: i64,
        load: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let scene = &mut self.inner;
        let t = &mut tissue.inner;
        let rep = interruptible(py, |poll| scene.solve(t, step, load, poll))?;
        let d = PyDict::new(py);
        d.set_item("iterations", rep.iterations)?;
        d.set_item("relaxations", rep.relaxations)?;
        d.set_item("residual", rep.residual)?;
        d.set_item("transitions", rep.transitions)?;
        d.set_item("refused", rep.refused)?;
        Ok(d)
    }

    #[getter]
    fn kappa(&self) -> f64 {
        self.inner.model.kappa
    }

    #[getter]
    fn chi(&self) -> f64 {
        self.inner.model.chi
    }

    /// The T1 threshold, or None when transitions are off.
    #[getter]
    fn d_t(&self) -> Option<f64> {
        self.inner.t1.map(|o| o.d_t)
    }

    #[getter]
    fn n_events(&self) -> usize {
        self.inner.events.len()
    }

    /// The event log as a dict of equal-length arrays (one row per transition).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ev = &self.inner.events;
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&tissue_core::scene::Event) -> f64| -> Vec<f64> { ev.iter().map(f).collect() };
        d.set_item("step", ev.iter().map(|e| e.step).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("load", col(&|e| e.load).into_pyarray(py))?;
        d.set_item("kind", ev.iter().map(|e| e.kind.name()).collect::<Vec<_>>())?;
        for (i, name) in ["vertex_a", "vertex_b"].iter().enumerate() {
            d.set_item(*name, ev.iter().map(|e| e.vertices[i] as i64).collect::<Vec<_>>().into_pyarray(py))?;
        }
        for (i, name) in ["cell_1", "cell_2", "cell_3", "cell_4"].iter().enumerate() {
            d.set_item(*name, ev.iter().map(|e| e.cells[i]).collect::<Vec<_>>().into_pyarray(py))?;
        }
        d.set_item("x", col(&|e| e.position.x).into_pyarray(py))?;
        d.set_item("y", col(&|e| e.position.y).into_pyarray(py))?;
        d.set_item("length", col(&|e| e.length).into_pyarray(py))?;
        Ok(d)
    }

    /// Count of logged transitions by kind.
    fn event_counts(&self) -> HashMap<&'static str, usize> {
        let mut m = HashMap::new();
        for e in &self.inner.events {
            *m.entry(e.kind.name()).or_default() += 1;
        }
        m
    }

    /// Drop the log (e.g. after the stress-free relaxation).
    fn clear_events(&mut self) {
        self.inner.events.clear();
    }

    #[allow(clippy::type_complexity)]
    fn short_edges<'py>(&self, py: Python<'py>, tissue: PyRef<'_, PyTissue>, d_t: f64) -> Bound<'py, PyArray1<i64>> {
        Scene::short_edges(&tissue.inner, d_t)
            .into_iter()
            .map(|(_, e)| e as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }
}
