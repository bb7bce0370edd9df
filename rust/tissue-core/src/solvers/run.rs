//! The relaxation loop: one convergence norm for every solver, the largest force magnitude
//! over free degrees of freedom, max_v |F_v| with held components removed, in K_A A0^(3/2);
//! a run stops when that norm is below `tol`.

use crate::constraints::Constraints;
use crate::energy::{CellGeometry, VertexModel};
use crate::error::{CoreError, Result};
use crate::geometry::Vec2;
use crate::graph::Tissue;
use crate::mesh::Mesh;

use super::euler::Euler;
use super::fire::Fire;
use super::flow::Flow;
use super::kept::KeptFactor;
use super::lbfgs::Lbfgs;
use super::newton::Newton;
use super::options::{RelaxOptions, Solver};
use super::vectors::masked_residual;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxReport {
    pub iterations: usize,
    /// Final convergence norm.
    pub residual: f64,
    /// Set when the run stopped early because a watched edge got shorter than the watch
    /// threshold (index into [`EdgeWatch::edges`]); the state is then not converged.
    pub collapsed_edge: Option<usize>,
    /// Physical time integrated (the flow's, in gamma / (K_A A0)); 0 for the minimisers.
    pub time: f64,
    /// The linear algebra spent (Newton and the flow): numeric factorizations and
    /// conjugate-gradient matrix products.
    pub factorizations: usize,
    pub cg_products: usize,
    /// The step size the flow proposed after its first accepted step: a start for the next
    /// relaxation of the same kind (`flow_start` of [`relax_positions`]). `None` for the
    /// minimisers, or if no step was taken.
    pub first_proposal: Option<f64>,
}

/// Edges to watch during relaxation: the run stops as soon as one is shorter than
/// `threshold`. Cheap: the edges are only measured when the accumulated vertex displacement
/// since the last measurement could have closed the smallest gap (an edge shortens by at most
/// twice the largest displacement).
#[derive(Debug, Clone, Default)]
pub struct EdgeWatch {
    /// Edge indices of the mesh the relaxation runs on.
    pub edges: Vec<u32>,
    pub threshold: f64,
}

impl EdgeWatch {
    /// (index of the shortest edge, min length - threshold); periodic edges are measured
    /// through the box.
    fn scan(&self, mesh: &Mesh, pos: &[Vec2]) -> (usize, f64) {
        let mut best = (usize::MAX, f64::INFINITY);
        for (i, &e) in self.edges.iter().enumerate() {
            let l = mesh.edge_vector(e as usize, pos).norm();
            if l < best.1 {
                best = (i, l);
            }
        }
        (best.0, best.1 - self.threshold)
    }
}

/// How often the caller's interrupt hook is polled: by wall time, so that a large tissue
/// (13 ms per FIRE iteration at 3e5 cells) reacts to Ctrl-C within a fraction of a second and
/// a small one does not pay a poll per iteration. Reading the clock costs ~25 ns.
const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(50);

/// Relax `tissue` to equilibrium under `model` with `constraints` held.
///
/// Errors: [`CoreError::Convergence`] with the residual and iteration count when `max_iter`
/// is reached; [`CoreError::NonFinite`] / [`CoreError::InvertedCell`] naming the vertex or cell
/// as soon as a NaN or an inverted cell appears; [`CoreError::Interrupted`] when
/// `interrupt()` returns true; [`CoreError::Folded`] when the equilibrium reached is not a
/// planar tissue (the energy does not see overlaps: [`Tissue::check_planar`], as
/// `Scene::solve` does). The positions reached are kept in every case.
pub fn relax(
    tissue: &mut Tissue,
    model: &VertexModel,
    constraints: &Constraints,
    opts: &RelaxOptions,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<RelaxReport> {
    opts.validate()?;
    let mut pos = tissue.positions();
    let result = relax_positions(
        tissue.mesh(),
        &mut pos,
        model,
        constraints,
        opts,
        None,
        None,
        None,
        interrupt,
    );
    tissue.set_positions(&pos);
    let report = result?;
    tissue
        .check_planar()
        .map_err(|e| CoreError::Folded(e.to_string()))?;
    Ok(report)
}

/// The solver loop on dense positions (the graph is untouched until the end), stopping early
/// if an edge of `watch` collapses. The loop owns the convergence norm, the state checks, the
/// watch and the interrupt; each solver only steps ([`Stepper`]). `flow_start` is the flow's
/// first step size if larger than the forces' (a [`RelaxReport::first_proposal`] of an
/// earlier relaxation). `kept` offers the flow the factorization an earlier relaxation left
/// in it (used where it fits, `kept.rs`), and holds this relaxation's last one when it ends
/// (None for the minimisers, or if it made none).
#[allow(clippy::too_many_arguments)]
pub fn relax_positions(
    mesh: &Mesh,
    pos: &mut [Vec2],
    model: &VertexModel,
    constraints: &Constraints,
    opts: &RelaxOptions,
    watch: Option<&EdgeWatch>,
    flow_start: Option<f64>,
    mut kept: Option<&mut Option<KeptFactor>>,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<RelaxReport> {
    let n = mesh.n_vertices();
    let mask = constraints.free_mask(mesh);
    let mut geo = CellGeometry::default();
    let mut f = vec![Vec2::zeros(); n];
    let offered = kept.as_deref_mut().and_then(Option::take);
    let mut stepper = Stepper::new(&opts.solver, n, flow_start, offered);
    // A relaxation that ends hands its last factorization on.
    let mut end = |stepper: &mut Stepper, report: RelaxReport| {
        if let Some(slot) = kept.as_deref_mut() {
            *slot = stepper.keep(&Problem {
                mesh,
                model,
                mask: &mask,
            });
        }
        Ok(report)
    };
    let mut it = 0usize;
    // Watch bookkeeping: gap to the threshold at the last scan, displacement since.
    let (mut gap, mut moved) = (f64::NEG_INFINITY, 0.0);
    let mut last_poll = std::time::Instant::now();
    loop {
        if let Some(w) = watch.filter(|w| !w.edges.is_empty()) {
            if 2.0 * moved >= gap {
                let (e, g) = w.scan(mesh, pos);
                if g < 0.0 {
                    let report = stepper.report(it, f64::NAN, Some(e));
                    return end(&mut stepper, report);
                }
                (gap, moved) = (g, 0.0);
            }
        }
        model.forces(mesh, pos, &mut geo, &mut f);
        let residual = masked_residual(&mut f, &mask);
        check_state(&geo, &f, residual, it, &opts.solver)?;
        if residual < opts.tol || stepper.finished() {
            let report = stepper.report(it, residual, None);
            return end(&mut stepper, report);
        }
        let give_up = |hint: String| CoreError::Convergence {
            residual,
            tol: opts.tol,
            iterations: it,
            hint,
        };
        if it >= opts.max_iter {
            return Err(give_up(String::new()));
        }
        if last_poll.elapsed() >= POLL_INTERVAL {
            last_poll = std::time::Instant::now();
            if interrupt() {
                return Err(CoreError::Interrupted);
            }
        }
        let problem = Problem {
            mesh,
            model,
            mask: &mask,
        };
        moved += stepper.step(&problem, pos, &f, &geo).map_err(give_up)?;
        it += 1;
    }
}

/// What every step sees: the mesh, the energy and the free-DOF mask (1.0 free, 0.0 held).
pub(super) struct Problem<'a> {
    pub mesh: &'a Mesh,
    pub model: &'a VertexModel,
    pub mask: &'a [Vec2],
}

/// One solver's state between iterations; a new solver is a new variant and a new file.
enum Stepper {
    Euler(Euler),
    Fire(Fire),
    Lbfgs(Lbfgs, usize, f64),
    Newton(Box<Newton>, f64, f64),
    Flow(Box<Flow>),
}

impl Stepper {
    fn new(
        solver: &Solver,
        n_vertices: usize,
        flow_start: Option<f64>,
        kept: Option<KeptFactor>,
    ) -> Self {
        match *solver {
            Solver::Euler { dt } => Stepper::Euler(Euler { dt }),
            Solver::Fire(p) => Stepper::Fire(Fire::new(p, n_vertices)),
            Solver::Lbfgs { memory, max_step } => {
                Stepper::Lbfgs(Lbfgs::default(), memory, max_step)
            }
            Solver::Newton {
                max_step,
                min_shift,
            } => Stepper::Newton(Box::default(), max_step, min_shift),
            Solver::Flow {
                path_tol,
                max_dt,
                duration,
            } => Stepper::Flow(Box::new(Flow::new(
                path_tol, max_dt, duration, flow_start, kept,
            ))),
        }
    }

    /// The flow's last factorization, to offer the next relaxation; None for the minimisers.
    fn keep(&mut self, pb: &Problem) -> Option<KeptFactor> {
        match self {
            Stepper::Flow(s) => s.keep(pb),
            _ => None,
        }
    }

    /// Whether a timed run (the flow for a finite duration) has run its time.
    fn finished(&self) -> bool {
        matches!(self, Stepper::Flow(s) if s.finished())
    }

    /// Physical time integrated, in gamma / (K_A A0): the flow's; 0 for the minimisers, whose
    /// iterations are not time.
    fn time(&self) -> f64 {
        match self {
            Stepper::Flow(s) => s.time(),
            _ => 0.0,
        }
    }

    /// The report of a relaxation that ends after `iterations` with `residual`: the time and
    /// the linear algebra (numeric factorizations, conjugate-gradient products) spent, and the
    /// flow's proposed start for the next relaxation.
    fn report(
        &self,
        iterations: usize,
        residual: f64,
        collapsed_edge: Option<usize>,
    ) -> RelaxReport {
        let ((factorizations, cg_products), first_proposal) = match self {
            Stepper::Flow(s) => (s.linear_work(), s.first_proposal()),
            Stepper::Newton(s, ..) => (s.linear_work(), None),
            _ => ((0, 0), None),
        };
        RelaxReport {
            iterations,
            residual,
            collapsed_edge,
            time: self.time(),
            factorizations,
            cg_products,
            first_proposal,
        }
    }

    /// One iteration from `pos` with masked forces `f` (and the geometry they came from);
    /// returns the largest vertex displacement, or why the solver gives up (a hint for the
    /// convergence error).
    fn step(
        &mut self,
        pb: &Problem,
        pos: &mut [Vec2],
        f: &[Vec2],
        geo: &CellGeometry,
    ) -> std::result::Result<f64, String> {
        match self {
            Stepper::Euler(s) => Ok(s.step(pos, f)),
            Stepper::Fire(s) => Ok(s.step(pos, f, pb.mask)),
            Stepper::Lbfgs(s, memory, max_step) => {
                let e0 = pb.model.energy_of(geo);
                Ok(s.step(pb.mesh, pos, f, pb.mask, e0, pb.model, *memory, *max_step))
            }
            Stepper::Newton(s, max_step, min_shift) => {
                let e0 = pb.model.energy_of(geo);
                s.step(
                    pb.mesh, pos, f, pb.mask, e0, pb.model, *max_step, *min_shift,
                )
            }
            Stepper::Flow(s) => s.step(pb, pos, f, geo),
        }
    }
}

fn check_state(
    geo: &CellGeometry,
    f: &[Vec2],
    residual: f64,
    it: usize,
    solver: &Solver,
) -> Result<()> {
    // What to try, for the solver in use (no "use FIRE" to a FIRE run).
    let remedy = match solver {
        Solver::Euler { .. } => "the step may be too large for stability (lower dt or use FIRE)",
        Solver::Fire(_) => "the step may be too large for stability (lower dt)",
        Solver::Flow { .. } => "the state may be singular at these parameters (lower path_tol)",
        Solver::Lbfgs { .. } | Solver::Newton { .. } => {
            "the state may be unstable at these parameters (try FIRE with a small dt)"
        }
    };
    if let Some((c, &a)) = geo
        .area
        .iter()
        .enumerate()
        .find(|(_, &a)| !(a > 0.0) && !a.is_nan())
    {
        return Err(CoreError::InvertedCell {
            cell: c,
            area: a,
            iterations: it,
            hint: format!("; {remedy}, or the load too abrupt"),
        });
    }
    if !residual.is_finite() {
        let v = f
            .iter()
            .position(|g| !(g.x.is_finite() && g.y.is_finite()))
            .unwrap_or(0);
        return Err(CoreError::NonFinite {
            vertex: v,
            iterations: it,
            hint: format!("; {remedy}"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builders::hexagonal_patch;
    use crate::solvers::FireParams;

    /// The hook is polled by wall time, not every 1024 iterations: a run that would take a
    /// million iterations stops once the hook says so.
    #[test]
    fn interrupt_is_polled_and_obeyed() {
        let mut t = hexagonal_patch(4, 4).unwrap();
        let model = VertexModel::new(0.16, 3.7).unwrap();
        let opts = RelaxOptions {
            tol: 1e-300,
            ..RelaxOptions::default()
        };
        let mut polls = 0;
        let r = relax(&mut t, &model, &Constraints::new(), &opts, &mut || {
            polls += 1;
            polls >= 2
        });
        assert_eq!(r, Err(CoreError::Interrupted));
        assert_eq!(polls, 2);
    }

    #[test]
    fn hints_fit_the_solver() {
        let geo = CellGeometry::default();
        let f = vec![Vec2::new(f64::NAN, 0.0)];
        let msg = |s: Solver| {
            check_state(&geo, &f, f64::NAN, 3, &s)
                .unwrap_err()
                .to_string()
        };
        assert!(msg(Solver::Euler { dt: 1.0 }).contains("use FIRE"));
        assert!(!msg(Solver::Fire(FireParams::default())).contains("use FIRE"));
        assert!(msg(Solver::Fire(FireParams::default())).contains("lower dt"));
        assert!(!msg(Solver::lbfgs()).contains("lower dt"));
    }
}
