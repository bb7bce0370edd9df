//! `tissue._core.PeriodicUniaxial`: conversion wrappers around
//! `tissue_core::periodic_uniaxial::PeriodicUniaxial` (the periodic box under uniaxial stress).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{guard, interruptible};
use crate::scene::build_scene;
use crate::{matrix2, PyTissue};
use tissue_core::periodic_uniaxial::{BoxOptions, PeriodicUniaxial};
use tissue_core::Tissue;

#[pyclass(name = "PeriodicUniaxial", module = "tissue._core")]
pub struct PyPeriodicUniaxial {
    inner: PeriodicUniaxial,
    tissue: Tissue,
}

#[pymethods]
impl PyPeriodicUniaxial {
    /// Copies `tissue` (periodic) and relaxes it and its box to the stress-free reference.
    #[new]
    #[pyo3(signature = (tissue, kappa, chi, solver="fire", tol=1e-10, max_iter=1_000_000,
                        t1=true, d_t=0.1, new_length_factor=1.5, t1_mode="sequential",
                        max_transitions_per_solve=10_000, collapse_fraction=0.5,
                        stress_tol=1e-11, box_max_iter=200, max_rel_step=0.02,
                        one_t1_per_box=false))]
    fn new(
        py: Python<'_>,
        tissue: PyRef<'_, PyTissue>,
        kappa: f64,
        chi: f64,
        solver: &str,
        tol: f64,
        max_iter: usize,
        t1: bool,
        d_t: f64,
        new_length_factor: f64,
        t1_mode: &str,
        max_transitions_per_solve: usize,
        collapse_fraction: f64,
        stress_tol: f64,
        box_max_iter: usize,
        max_rel_step: f64,
        one_t1_per_box: bool,
    ) -> PyResult<Self> {
        let mut t = tissue.inner.clone();
        let solver = solver.to_string();
        let t1_mode = t1_mode.to_string();
        py.allow_threads(move || {
            guard(|| {
                let scene = build_scene(kappa, chi, &solver, tol, max_iter, None, t1, d_t, new_length_factor,
                                        &t1_mode, max_transitions_per_solve, collapse_fraction)?;
                let opts = BoxOptions {
                    stress_tol,
                    max_iter: box_max_iter,
                    max_rel_step,
                    one_t1_per_box,
                };
                let inner = PeriodicUniaxial::new(&mut t, scene, opts)?;
                Ok(Self { inner, tissue: t })
            })
        })
    }

    /// (Lx0, Ly0) of the relaxed reference box.
    #[getter]
    fn box0(&self) -> (f64, f64) {
        (self.inner.box0.x, self.inner.box0.y)
    }

    /// Impose Lx = lam Lx0, relax Ly to zero transverse stress (with T1s); returns a dict with
    /// box, stress_sum (2x2), energy, transitions, solves, iterations.
    fn stretch_to<'py>(
        &mut self,
        py: Python<'py>,
        lam: f64,
        step: i64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (inner, t) = (&mut self.inner, &mut self.tissue);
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

    /// A copy of the current tissue.
    fn tissue(&self) -> PyTissue {
        PyTissue {
            inner: self.tissue.clone(),
        }
    }

    /// The transition log as a dict of equal-length arrays (as `Scene.events`).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ev = &self.inner.scene.events;
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&tissue_core::scene::Event) -> f64| -> Vec<f64> {
            ev.iter().map(f).collect()
        };
        d.set_item(
            "step",
            ev.iter()
                .map(|e| e.step)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item("load", col(&|e| e.load).into_pyarray(py))?;
        d.set_item("kind", ev.iter().map(|e| e.kind.name()).collect::<Vec<_>>())?;
        for (i, name) in ["cell_1", "cell_2", "cell_3", "cell_4"].iter().enumerate() {
            d.set_item(
                *name,
                ev.iter()
                    .map(|e| e.cells[i])
                    .collect::<Vec<_>>()
                    .into_pyarray(py),
            )?;
        }
        d.set_item("x", col(&|e| e.position.x).into_pyarray(py))?;
        d.set_item("y", col(&|e| e.position.y).into_pyarray(py))?;
        d.set_item("length", col(&|e| e.length).into_pyarray(py))?;
        Ok(d)
    }
}
