//! `tissue._core.Scene`: conversion wrappers around `tissue_core::scene::Scene`.

use std::collections::BTreeMap;

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::convert::events_dict;
use crate::errors::{guard, interruptible};
use crate::params::{PyRelaxOptions, PyT1Options, PyVertexModel};
use crate::tissue::PyTissue;
use tissue_core::scene::Scene;
use tissue_core::Vec2;

#[pyclass(name = "Scene", module = "tissue._core")]
pub struct PyScene {
    inner: Scene,
}

#[pymethods]
impl PyScene {
    /// A scene with the energy `model`, relaxation `relax` and T1 transitions `t1` (None: off).
    #[new]
    #[pyo3(signature = (model, relax, t1))]
    fn new(model: PyVertexModel, relax: PyRelaxOptions, t1: Option<PyT1Options>) -> PyResult<Self> {
        guard(|| Scene::new(model.inner, relax.inner, t1.map(|t| t.inner)))
            .map(|inner| Self { inner })
    }

    /// The exact scene state as bytes, with the fingerprint of `tissue`, the tissue it acts on
    /// (checkpoints; tissue_core::state).
    fn to_state<'py>(&self, py: Python<'py>, tissue: PyRef<'_, PyTissue>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_state(&tissue.inner))
    }

    /// A scene saved by `to_state`, checked against the tissue restored with it.
    #[staticmethod]
    fn from_state(state: &[u8], tissue: PyRef<'_, PyTissue>) -> PyResult<Self> {
        guard(|| Scene::from_state(state, &tissue.inner)).map(|inner| Self { inner })
    }

    fn set_group(
        &mut self,
        tissue: PyRef<'_, PyTissue>,
        name: &str,
        vertices: Vec<usize>,
    ) -> PyResult<()> {
        guard(|| self.inner.set_group(&tissue.inner, name, &vertices))
    }

    fn group(&self, tissue: PyRef<'_, PyTissue>, name: &str) -> PyResult<Vec<usize>> {
        guard(|| self.inner.group_indices(&tissue.inner, name))
    }

    fn fix_group(&mut self, name: &str, x: bool, y: bool) -> PyResult<()> {
        guard(|| self.inner.fix_group(name, x, y))
    }

    fn move_group(
        &self,
        mut tissue: PyRefMut<'_, PyTissue>,
        name: &str,
        dx: f64,
        dy: f64,
    ) -> PyResult<()> {
        guard(|| {
            self.inner
                .move_group(&mut tissue.inner, name, Vec2::new(dx, dy))
        })
    }

    fn reaction(&self, tissue: PyRef<'_, PyTissue>, name: &str) -> PyResult<(f64, f64)> {
        guard(|| {
            self.inner
                .group_reaction(&tissue.inner, name)
                .map(|f| (f.x, f.y))
        })
    }

    fn connected(&self, tissue: PyRef<'_, PyTissue>, a: &str, b: &str) -> PyResult<bool> {
        guard(|| self.inner.groups_connected(&tissue.inner, a, b))
    }

    fn energy(&self, tissue: PyRef<'_, PyTissue>) -> PyResult<f64> {
        guard(|| Ok(self.inner.energy(&tissue.inner)))
    }

    /// Quasi-static solve (or a timed flow); `step` and `load` label the events logged. Returns a
    /// dict with iterations, relaxations, time, residual, transitions and refused.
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
        d.set_item("time", rep.time)?;
        d.set_item("residual", rep.residual)?;
        d.set_item("transitions", rep.transitions)?;
        d.set_item("refused", rep.refused)?;
        Ok(d)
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

    fn short_edges<'py>(
        &self,
        py: Python<'py>,
        tissue: PyRef<'_, PyTissue>,
        d_t: f64,
    ) -> Bound<'py, PyArray1<i64>> {
        Scene::short_edges(&tissue.inner, d_t)
            .into_iter()
            .map(|(_, e)| e as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }
}
