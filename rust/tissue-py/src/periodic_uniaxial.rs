//! `tissue._core.PeriodicUniaxial`: conversion wrappers around
//! `tissue_core::periodic_uniaxial::PeriodicUniaxial` (the periodic box under uniaxial stress).

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{events_dict, matrix2};
use crate::errors::interruptible;
use crate::params::{PyBoxOptions, PyRelaxOptions, PyT1Options, PyVertexModel};
use crate::tissue::PyTissue;
use tissue_core::periodic_uniaxial::PeriodicUniaxial;
use tissue_core::scene::Scene;

#[pyclass(name = "PeriodicUniaxial", module = "tissue._core")]
pub struct PyPeriodicUniaxial {
    inner: PeriodicUniaxial,
    /// The tissue the test acts on, and no other.
    tissue: Py<PyTissue>,
}

#[pymethods]
impl PyPeriodicUniaxial {
    /// Relaxes `tissue` (periodic) and its box in place to the stress-free reference; the test
    /// then acts on that tissue, which it holds.
    #[new]
    #[pyo3(signature = (tissue, model, relax, t1, r#box))]
    fn new(
        py: Python<'_>,
        tissue: Py<PyTissue>,
        model: PyVertexModel,
        relax: PyRelaxOptions,
        t1: Option<PyT1Options>,
        r#box: PyBoxOptions,
    ) -> PyResult<Self> {
        let inner = {
            let mut held = tissue.bind(py).try_borrow_mut()?;
            let t = &mut held.inner;
            interruptible(py, |_| {
                let scene = Scene::new(model.inner, relax.inner, t1.map(|o| o.inner))?;
                PeriodicUniaxial::new(t, scene, r#box.inner)
            })?
        };
        Ok(Self { inner, tissue })
    }

    /// The tissue the test acts on.
    #[getter]
    fn tissue(&self, py: Python<'_>) -> Py<PyTissue> {
        self.tissue.clone_ref(py)
    }

    /// (Lx0, Ly0) of the relaxed reference box.
    #[getter]
    fn box0(&self) -> (f64, f64) {
        (self.inner.box0.x, self.inner.box0.y)
    }

    /// Impose Lx = lam Lx0 on the test's tissue and relax Ly to zero transverse stress, with
    /// T1s; returns a dict with box, stress_sum (2x2), energy, transitions, solves, iterations.
    /// `step` labels the events.
    fn stretch_to<'py>(
        &mut self,
        py: Python<'py>,
        lam: f64,
        step: i64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut tissue = self.tissue.bind(py).try_borrow_mut()?;
        let (inner, t) = (&mut self.inner, &mut tissue.inner);
        let st = interruptible(py, |poll| inner.stretch_to(t, lam, step, poll))?;
        let d = PyDict::new(py);
        d.set_item("box", (st.box_len.x, st.box_len.y))?;
        d.set_item("stress_sum", matrix2(py, &st.stress_sum))?;
        d.set_item("energy", st.energy)?;
        d.set_item("transitions", st.transitions)?;
        d.set_item("solves", st.solves)?;
        d.set_item("iterations", st.iterations)?;
        Ok(d)
    }

    /// The transition log as a dict of equal-length columns (as `Scene.events`).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        events_dict(py, &self.inner.scene.events)
    }
}
