//! Solvers and relaxation options by name, for callers that configure a run from text (the
//! Python binding, command lines): every default is the core's own, written once here or in
//! the `Default` impls of [`RelaxOptions`] and [`FireParams`].

use crate::error::{bad_param, Result};
use crate::relax::{FireParams, RelaxOptions, Solver};

/// Default step of the forward Euler scheme on Eq (3), in units of gamma / (K_A A0).
pub const EULER_DT: f64 = 0.1;

/// The solver names [`Solver::from_name`] accepts.
pub const SOLVER_NAMES: [&str; 4] = ["fire", "euler", "lbfgs", "newton"];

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
        }
    }

    /// The time step in effect: Euler's dt, FIRE's initial dt_start; `None` for L-BFGS and
    /// Newton.
    pub fn dt(&self) -> Option<f64> {
        match self {
            Solver::Euler { dt } => Some(*dt),
            Solver::Fire(p) => Some(p.dt_start),
            Solver::Lbfgs { .. } | Solver::Newton { .. } => None,
        }
    }
}

impl RelaxOptions {
    /// Options from a solver name and values, each `None` taking the default of
    /// [`RelaxOptions::default`] (FIRE, tol 1e-8, max_iter 1e6) or of the solver (see
    /// [`Solver::from_name`]); validated.
    pub fn from_parts(
        solver: Option<&str>,
        tol: Option<f64>,
        max_iter: Option<usize>,
        dt: Option<f64>,
    ) -> Result<Self> {
        let d = Self::default();
        let solver = match solver {
            Some(name) => Solver::from_name(name, dt)?,
            None => Solver::from_name(d.solver.name(), dt)?,
        };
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
        let o = RelaxOptions::from_parts(None, None, None, None).unwrap();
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
        let e = RelaxOptions::from_parts(None, Some(0.0), None, None).unwrap_err();
        assert!(e.to_string().contains("tol must be finite and > 0, got 0"));
    }
}
