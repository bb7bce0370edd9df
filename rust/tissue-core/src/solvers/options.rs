//! Solver parameters in one place: which solver, its constants, the convergence threshold.
//! Every default is the core's own, written once here (the `Default` impls and the
//! constructors), and solvers are also built from their names for callers that configure a
//! run from text (the Python binding, command lines).

use serde::{Deserialize, Serialize};

use crate::error::{bad_param, Result};

/// Default step of the forward Euler scheme on Eq (3), in units of gamma / (K_A A0).
pub const EULER_DT: f64 = 0.1;

/// The solver names [`Solver::from_name`] accepts.
pub const SOLVER_NAMES: [&str; 5] = ["fire", "euler", "lbfgs", "newton", "flow"];

/// Default local error per step of the flow, in sqrt(A0) (docs/flow.md).
pub const FLOW_PATH_TOL: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FireParams {
    pub dt_start: f64,
    pub dt_max: f64,
    pub n_min: usize,
    pub f_inc: f64,
    pub f_dec: f64,
    pub alpha_start: f64,
    pub f_alpha: f64,
}

impl Default for FireParams {
    /// Bitzek et al. (2006): N_min = 5, f_inc = 1.1, f_dec = 0.5, alpha_start = 0.1,
    /// f_alpha = 0.99; dt_max = 10 dt_start. Time steps in units of gamma / K_A A0.
    fn default() -> Self {
        Self {
            dt_start: 0.05,
            dt_max: 0.5,
            n_min: 5,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.1,
            f_alpha: 0.99,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Solver {
    /// Overdamped forward Euler on Eq (3) with step `dt` (gamma = 1).
    Euler {
        dt: f64,
    },
    Fire(FireParams),
    /// Limited-memory BFGS (Nocedal 1980; Nocedal & Wright, Numerical Optimization, Alg. 7.4)
    /// with `memory` correction pairs, a backtracking Armijo line search on the energy, and no
    /// vertex moved by more than `max_step` per iteration.
    Lbfgs {
        memory: usize,
        max_step: f64,
    },
    /// Modified Newton on the analytic Hessian (docs/newton.md): a sparse Cholesky of
    /// H + tau I over the free DOFs, tau raised from a tiny floor in steps of 4x (starting at
    /// `min_shift` times the mean diagonal) until the factorization succeeds; a backtracking
    /// Armijo line search on the energy that rejects inverted cells; no vertex moved by more
    /// than `max_step` per iteration. Last variant, so the serialized tags of the others stay.
    Newton {
        max_step: f64,
        min_shift: f64,
    },
    /// The overdamped flow of Eq (3) integrated by backward Euler with local-error control
    /// (`solvers::flow`, docs/flow.md): each step's filtered local error below `path_tol`
    /// (sqrt(A0)), steps of at most `max_dt` (gamma / K_A A0), for a time `duration`
    /// (infinite: to equilibrium, the quasi-static step).
    Flow {
        path_tol: f64,
        max_dt: f64,
        duration: f64,
    },
}

impl FireParams {
    /// Bitzek et al.'s constants with the initial step `dt` and dt_max = 10 dt (the ratio of
    /// the defaults).
    pub fn with_dt(dt: f64) -> Self {
        Self {
            dt_start: dt,
            dt_max: 10.0 * dt,
            ..Self::default()
        }
    }
}

impl Solver {
    pub fn lbfgs() -> Self {
        Solver::Lbfgs {
            memory: 10,
            max_step: 0.05,
        }
    }

    /// Newton with `max_step` 0.1 (a sixth of the unit hexagon's edge) and `min_shift` 1e-3
    /// (Nocedal & Wright's beta, relative to the mean diagonal of the Hessian).
    pub fn newton() -> Self {
        Solver::Newton {
            max_step: 0.1,
            min_shift: 1e-3,
        }
    }

    /// The flow to equilibrium with local error `path_tol` per step and steps up to 1e4.
    pub fn flow(path_tol: f64) -> Self {
        Solver::Flow {
            path_tol,
            max_dt: 1e4,
            duration: f64::INFINITY,
        }
    }

    /// "fire", "euler", "lbfgs" or "newton", with the time step `dt` (`None`: the solver's
    /// default, FIRE's dt_start 0.05 or Euler's [`EULER_DT`]). L-BFGS and Newton have no time
    /// step (they step by a line search) and refuse one.
    pub fn from_name(name: &str, dt: Option<f64>) -> Result<Self> {
        if let Some(dt) = dt {
            if !(dt.is_finite() && dt > 0.0) {
                return bad_param(format!("dt must be finite and > 0, got {dt}"));
            }
        }
        match name {
            "fire" => Ok(Solver::Fire(
                dt.map_or_else(FireParams::default, FireParams::with_dt),
            )),
            "euler" => Ok(Solver::Euler {
                dt: dt.unwrap_or(EULER_DT),
            }),
            "lbfgs" if dt.is_some() => bad_param(format!(
                "L-BFGS takes no dt (it steps by a line search), got dt={}",
                dt.unwrap_or_default()
            )),
            "lbfgs" => Ok(Solver::lbfgs()),
            "newton" if dt.is_some() => bad_param(format!(
                "Newton takes no dt (it steps by a line search), got dt={}",
                dt.unwrap_or_default()
            )),
            "newton" => Ok(Solver::newton()),
            "flow" if dt.is_some() => bad_param(format!(
                "the flow takes no dt (its steps follow from path_tol), got dt={}",
                dt.unwrap_or_default()
            )),
            "flow" => Ok(Solver::flow(FLOW_PATH_TOL)),
            other => bad_param(format!(
                "solver must be one of '{}', got {other:?}",
                SOLVER_NAMES.join("', '")
            )),
        }
    }

    /// The name [`Solver::from_name`] takes.
    pub fn name(&self) -> &'static str {
        match self {
            Solver::Euler { .. } => "euler",
            Solver::Fire(_) => "fire",
            Solver::Lbfgs { .. } => "lbfgs",
            Solver::Newton { .. } => "newton",
            Solver::Flow { .. } => "flow",
        }
    }

    /// The flow's local error per step, `None` for the other solvers.
    pub fn path_tol(&self) -> Option<f64> {
        match self {
            Solver::Flow { path_tol, .. } => Some(*path_tol),
            _ => None,
        }
    }

    /// The flow's duration (infinite: to equilibrium), `None` for the other solvers.
    pub fn duration(&self) -> Option<f64> {
        match self {
            Solver::Flow { duration, .. } => Some(*duration),
            _ => None,
        }
    }

    /// This solver run for `duration` (the flow; the minimisers, which have no time, as they
    /// are).
    pub fn with_duration(self, duration: f64) -> Self {
        match self {
            Solver::Flow {
                path_tol, max_dt, ..
            } => Solver::Flow {
                path_tol,
                max_dt,
                duration,
            },
            other => other,
        }
    }

    /// The time step in effect: Euler's dt, FIRE's initial dt_start; `None` for L-BFGS and
    /// Newton.
    pub fn dt(&self) -> Option<f64> {
        match self {
            Solver::Euler { dt } => Some(*dt),
            Solver::Fire(p) => Some(p.dt_start),
            Solver::Lbfgs { .. } | Solver::Newton { .. } | Solver::Flow { .. } => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxOptions {
    pub solver: Solver,
    /// Convergence norm threshold: max |F| over free degrees of freedom.
    pub tol: f64,
    pub max_iter: usize,
}

impl Default for RelaxOptions {
    fn default() -> Self {
        Self {
            solver: Solver::Fire(FireParams::default()),
            tol: 1e-8,
            max_iter: 1_000_000,
        }
    }
}

impl RelaxOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return bad_param(format!("tol must be finite and > 0, got {}", self.tol));
        }
        if self.max_iter == 0 {
            return bad_param("max_iter must be >= 1");
        }
        match self.solver {
            Solver::Euler { dt } if !(dt.is_finite() && dt > 0.0) => {
                bad_param(format!("Euler dt must be finite and > 0, got {dt}"))
            }
            Solver::Fire(p)
                if !(p.dt_start > 0.0 && p.dt_max >= p.dt_start && p.dt_max.is_finite()) =>
            {
                bad_param(format!(
                    "FIRE needs 0 < dt_start <= dt_max < inf, got dt_start={} dt_max={}",
                    p.dt_start, p.dt_max
                ))
            }
            Solver::Lbfgs { memory, max_step } if memory == 0 || !(max_step > 0.0 && max_step.is_finite()) => {
                bad_param(format!(
                    "L-BFGS needs memory >= 1 and a finite max_step > 0, got {memory}, {max_step}"
                ))
            }
            Solver::Newton { max_step, min_shift }
                if !(max_step > 0.0 && max_step.is_finite() && min_shift > 0.0 && min_shift.is_finite()) =>
            {
                bad_param(format!(
                    "Newton needs a finite max_step > 0 and a finite min_shift > 0, got {max_step}, {min_shift}"
                ))
            }
            Solver::Flow {
                path_tol,
                max_dt,
                duration,
            } if !(path_tol > 0.0
                && path_tol.is_finite()
                && max_dt > 0.0
                && max_dt.is_finite()
                && duration > 0.0) =>
            {
                bad_param(format!(
                    "the flow needs a finite path_tol > 0, a finite max_dt > 0 and a duration > 0, \
                     got {path_tol}, {max_dt}, {duration}"
                ))
            }
            _ => Ok(()),
        }
    }

    /// Options from a solver name and values, each `None` taking the default of
    /// [`RelaxOptions::default`] (FIRE, tol 1e-8, max_iter 1e6) or of the solver (see
    /// [`Solver::from_name`]); `path_tol` and `duration` belong to the flow only; validated.
    pub fn from_parts(
        solver: Option<&str>,
        tol: Option<f64>,
        max_iter: Option<usize>,
        dt: Option<f64>,
        path_tol: Option<f64>,
        duration: Option<f64>,
    ) -> Result<Self> {
        let d = Self::default();
        let mut solver = match solver {
            Some(name) => Solver::from_name(name, dt)?,
            None => Solver::from_name(d.solver.name(), dt)?,
        };
        match &mut solver {
            Solver::Flow {
                path_tol: p,
                duration: t,
                ..
            } => {
                *p = path_tol.unwrap_or(*p);
                *t = duration.unwrap_or(*t);
            }
            other if path_tol.is_some() || duration.is_some() => {
                return bad_param(format!(
                    "path_tol and duration belong to the flow (solver='flow'), not to {:?}",
                    other.name()
                ))
            }
            _ => {}
        }
        let opts = Self {
            solver,
            tol: tol.unwrap_or(d.tol),
            max_iter: max_iter.unwrap_or(d.max_iter),
        };
        opts.validate()?;
        Ok(opts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_cores() {
        let o = RelaxOptions::from_parts(None, None, None, None, None, None).unwrap();
        assert_eq!(o, RelaxOptions::default());
        assert_eq!(
            Solver::from_name("fire", Some(0.05)).unwrap(),
            RelaxOptions::default().solver
        );
        assert_eq!(
            Solver::from_name("euler", None).unwrap().dt(),
            Some(EULER_DT)
        );
        assert_eq!(Solver::from_name("lbfgs", None).unwrap(), Solver::lbfgs());
        for name in SOLVER_NAMES {
            assert_eq!(Solver::from_name(name, None).unwrap().name(), name);
        }
    }

    #[test]
    fn refusals_name_the_value() {
        let msg = |r: Result<Solver>| r.unwrap_err().to_string();
        assert!(msg(Solver::from_name("newton2", None)).contains("\"newton2\""));
        assert!(msg(Solver::from_name("lbfgs", Some(0.1))).contains("L-BFGS takes no dt"));
        assert!(msg(Solver::from_name("euler", Some(-1.0)))
            .contains("dt must be finite and > 0, got -1"));
        let e = RelaxOptions::from_parts(None, Some(0.0), None, None, None, None).unwrap_err();
        assert!(e.to_string().contains("tol must be finite and > 0, got 0"));
        let e = RelaxOptions::from_parts(Some("fire"), None, None, None, Some(1e-3), None);
        assert!(msg(e.map(|o| o.solver)).contains("belong to the flow"));
        let o = RelaxOptions::from_parts(Some("flow"), None, None, None, Some(1e-4), None).unwrap();
        assert_eq!(o.solver.path_tol(), Some(1e-4));
        assert_eq!(o.solver.duration(), Some(f64::INFINITY));
    }
}
