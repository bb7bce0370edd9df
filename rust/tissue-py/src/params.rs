//! Parameters as objects: small immutable classes wrapping the core's parameter structs. Each
//! argument left as `None` takes the core's `Default`; the core validates. They compare by
//! value and pickle by their constructor arguments (they travel to process-pool and Dask
//! workers).

use pyo3::prelude::*;
use pyo3::types::PyType;

use crate::convert::{count_arg, real_arg, real_opt, repr};
use crate::errors::guard;
use tissue_core::periodic_uniaxial::BoxOptions;
use tissue_core::scene::{T1Mode, T1Options};
use tissue_core::{RelaxOptions, VertexModel};

/// The energy of Eq (2): rigidity ratio kappa = K_P / (K_A A0), shape index chi = P0 / sqrt(A0).
#[pyclass(name = "VertexModel", module = "tissue._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyVertexModel {
    pub(crate) inner: VertexModel,
}

#[pymethods]
impl PyVertexModel {
    #[new]
    fn new(kappa: Bound<'_, PyAny>, chi: Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| VertexModel::new(real_arg("kappa", &kappa)?, real_arg("chi", &chi)?))
            .map(|inner| Self { inner })
    }

    #[getter]
    fn kappa(&self) -> f64 {
        self.inner.kappa
    }

    #[getter]
    fn chi(&self) -> f64 {
        self.inner.chi
    }

    /// Pickling: the class and its constructor arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, (f64, f64)) {
        (slf.get_type(), slf.get().args())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr(py, "VertexModel", &["kappa", "chi"], self.args())
    }
}

/// How to relax: `solver` "fire" (FIRE, Bitzek et al. 2006; the default), "euler" (forward
/// Euler on Eq 3), "lbfgs" (limited-memory BFGS with an Armijo line search), "newton" (modified
/// Newton on the analytic Hessian, docs/newton.md) or "flow" (the overdamped flow of Eq 3
/// itself, implicit with local-error control: the reference path, docs/flow.md); converged
/// when max |F| over free degrees of freedom < `tol` (K_A A0^(3/2)), after at most `max_iter`
/// iterations; `dt` is the time step (Euler) or initial step (FIRE, dt_max = 10 dt), in
/// gamma / (K_A A0); `path_tol` is the flow's local error per step (sqrt(A0), default 1e-3)
/// and `duration` how long it runs (gamma / K_A A0; None: to equilibrium). A setting left None
/// takes the core's default.
#[pyclass(name = "RelaxOptions", module = "tissue._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyRelaxOptions {
    pub(crate) inner: RelaxOptions,
}

#[pymethods]
impl PyRelaxOptions {
    #[new]
    #[pyo3(signature = (solver=None, tol=None, max_iter=None, dt=None, path_tol=None, duration=None))]
    fn new(
        solver: Option<&str>,
        tol: Option<Bound<'_, PyAny>>,
        max_iter: Option<Bound<'_, PyAny>>,
        dt: Option<Bound<'_, PyAny>>,
        path_tol: Option<Bound<'_, PyAny>>,
        duration: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let max_iter = max_iter.map(|n| count_arg("max_iter", &n)).transpose()?;
            RelaxOptions::from_parts(
                solver,
                real_opt("tol", tol.as_ref())?,
                max_iter,
                real_opt("dt", dt.as_ref())?,
                real_opt("path_tol", path_tol.as_ref())?,
                real_opt("duration", duration.as_ref())?,
            )
        })
        .map(|inner| Self { inner })
    }

    #[getter]
    fn solver(&self) -> &'static str {
        self.inner.solver.name()
    }

    #[getter]
    fn tol(&self) -> f64 {
        self.inner.tol
    }

    #[getter]
    fn max_iter(&self) -> usize {
        self.inner.max_iter
    }

    /// The time step in effect (FIRE: the initial one); None for L-BFGS.
    #[getter]
    fn dt(&self) -> Option<f64> {
        self.inner.solver.dt()
    }

    /// The flow's local error per step (sqrt(A0)); None for the other solvers.
    #[getter]
    fn path_tol(&self) -> Option<f64> {
        self.inner.solver.path_tol()
    }

    /// How long the flow runs (gamma / K_A A0); None to equilibrium and for the other solvers.
    #[getter]
    fn duration(&self) -> Option<f64> {
        self.inner.solver.duration().filter(|t| t.is_finite())
    }

    /// Pickling: the class and its constructor arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, RelaxArgs) {
        (slf.get_type(), slf.get().args())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let (solver, tol, max_iter, dt, path_tol, duration) = self.args();
        if path_tol.is_none() {
            return repr(
                py,
                "RelaxOptions",
                &["solver", "tol", "max_iter", "dt"],
                (solver, tol, max_iter, dt),
            );
        }
        repr(
            py,
            "RelaxOptions",
            &["solver", "tol", "max_iter", "path_tol", "duration"],
            (solver, tol, max_iter, path_tol, duration),
        )
    }
}

/// T1 transitions (docs/topology.md): threshold length d_t (sqrt(A0)), the new edge
/// new_length_factor * d_t long, mode "sequential" or "simultaneous", at most max_per_solve per
/// solve, and edges collapsing below collapse_fraction * d_t during a relaxation transformed at
/// once.
#[pyclass(name = "T1Options", module = "tissue._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyT1Options {
    pub(crate) inner: T1Options,
}

#[pymethods]
impl PyT1Options {
    #[new]
    #[pyo3(signature = (d_t=None, new_length_factor=None, mode=None, max_per_solve=None, collapse_fraction=None))]
    fn new(
        d_t: Option<Bound<'_, PyAny>>,
        new_length_factor: Option<Bound<'_, PyAny>>,
        mode: Option<&str>,
        max_per_solve: Option<Bound<'_, PyAny>>,
        collapse_fraction: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        guard(|| {
            let d = T1Options::default();
            let collapse_fraction = real_opt("collapse_fraction", collapse_fraction.as_ref())?;
            let o = T1Options {
                d_t: real_opt("d_t", d_t.as_ref())?.unwrap_or(d.d_t),
                new_length_factor: real_opt("new_length_factor", new_length_factor.as_ref())?
                    .unwrap_or(d.new_length_factor),
                mode: mode.map(T1Mode::from_name).transpose()?.unwrap_or(d.mode),
                max_per_solve: max_per_solve
                    .map(|n| count_arg("max_per_solve", &n))
                    .transpose()?
                    .unwrap_or(d.max_per_solve),
                collapse_fraction: collapse_fraction.unwrap_or(d.collapse_fraction),
            };
            o.validate()?;
            Ok(Self { inner: o })
        })
    }

    #[getter]
    fn d_t(&self) -> f64 {
        self.inner.d_t
    }

    #[getter]
    fn new_length_factor(&self) -> f64 {
        self.inner.new_length_factor
    }

    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.mode.name()
    }

    #[getter]
    fn max_per_solve(&self) -> usize {
        self.inner.max_per_solve
    }

    #[getter]
    fn collapse_fraction(&self) -> f64 {
        self.inner.collapse_fraction
    }

    /// Pickling: the class and its constructor arguments.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> (Bound<'py, PyType>, (f64, f64, &'static str, usize, f64)) {
        (slf.get_type(), slf.get().args())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr(
            py,
            "T1Options",
            &[
                "d_t",
                "new_length_factor",
                "mode",
                "max_per_solve",
                "collapse_fraction",
            ],
            self.args(),
        )
    }
}

/// The periodic box of `PeriodicUniaxial`: converged when |sum_i a_i sigma_i,yy| / (Lx Ly) <
/// stress_tol (K_A A0), at most max_iter box iterations per step, box lengths changed by at
/// most max_rel_step per iteration; one_t1_per_box re-relaxes the box after every T1.
#[pyclass(name = "BoxOptions", module = "tissue._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyBoxOptions {
    pub(crate) inner: BoxOptions,
}

#[pymethods]
impl PyBoxOptions {
    #[new]
    #[pyo3(signature = (stress_tol=None, max_iter=None, max_rel_step=None, one_t1_per_box=None))]
    fn new(
        stress_tol: Option<Bound<'_, PyAny>>,
        max_iter: Option<Bound<'_, PyAny>>,
        max_rel_step: Option<Bound<'_, PyAny>>,
        one_t1_per_box: Option<bool>,
    ) -> PyResult<Self> {
        guard(|| {
            let d = BoxOptions::default();
            let max_rel_step = real_opt("max_rel_step", max_rel_step.as_ref())?;
            let o = BoxOptions {
                stress_tol: real_opt("stress_tol", stress_tol.as_ref())?.unwrap_or(d.stress_tol),
                max_iter: max_iter
                    .map(|n| count_arg("max_iter", &n))
                    .transpose()?
                    .unwrap_or(d.max_iter),
                max_rel_step: max_rel_step.unwrap_or(d.max_rel_step),
                one_t1_per_box: one_t1_per_box.unwrap_or(d.one_t1_per_box),
            };
            o.validate()?;
            Ok(Self { inner: o })
        })
    }

    #[getter]
    fn stress_tol(&self) -> f64 {
        self.inner.stress_tol
    }

    #[getter]
    fn max_iter(&self) -> usize {
        self.inner.max_iter
    }

    #[getter]
    fn max_rel_step(&self) -> f64 {
        self.inner.max_rel_step
    }

    #[getter]
    fn one_t1_per_box(&self) -> bool {
        self.inner.one_t1_per_box
    }

    /// Pickling: the class and its constructor arguments.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, (f64, usize, f64, bool)) {
        (slf.get_type(), slf.get().args())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        repr(
            py,
            "BoxOptions",
            &["stress_tol", "max_iter", "max_rel_step", "one_t1_per_box"],
            self.args(),
        )
    }
}

impl PyVertexModel {
    /// The constructor arguments that rebuild this value.
    fn args(&self) -> (f64, f64) {
        (self.inner.kappa, self.inner.chi)
    }
}

/// RelaxOptions' constructor arguments: solver, tol, max_iter, dt, path_tol, duration.
type RelaxArgs = (
    &'static str,
    f64,
    usize,
    Option<f64>,
    Option<f64>,
    Option<f64>,
);

impl PyRelaxOptions {
    /// The constructor arguments that rebuild this value.
    fn args(&self) -> RelaxArgs {
        (
            self.inner.solver.name(),
            self.inner.tol,
            self.inner.max_iter,
            self.inner.solver.dt(),
            self.path_tol(),
            self.duration(),
        )
    }
}

impl PyT1Options {
    /// The constructor arguments that rebuild this value.
    fn args(&self) -> (f64, f64, &'static str, usize, f64) {
        let o = &self.inner;
        (
            o.d_t,
            o.new_length_factor,
            o.mode.name(),
            o.max_per_solve,
            o.collapse_fraction,
        )
    }
}

impl PyBoxOptions {
    /// The constructor arguments that rebuild this value.
    fn args(&self) -> (f64, usize, f64, bool) {
        let o = &self.inner;
        (o.stress_tol, o.max_iter, o.max_rel_step, o.one_t1_per_box)
    }
}
