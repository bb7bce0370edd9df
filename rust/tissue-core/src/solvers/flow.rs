//! The overdamped flow of Eq (3), gamma dr/dt = F, integrated with error control: the
//! reference path between transitions (docs/flow.md). Time is in units of gamma / (K_A A0)
//! (gamma = 1, as for forward Euler).
//!
//! Each step is backward Euler: from x_n, x = x_n + h F(x), which is the minimiser of the
//! proximal energy Phi(x) = E(x) + |x - x_n|^2 / (2h) that the flow reaches (the minimizing
//! movement of the gradient flow). It is found by Newton on Phi with the analytic Hessian,
//! H + I/h over the free DOFs, and a backtracking Armijo search on Phi, so every accepted step
//! lowers the energy: E(x) <= E(x_n) - |x - x_n|^2 / (2h). H + I/h is positive definite
//! whenever h < 1 / |lambda_min(H)|: a factorization that fails means the step outruns the
//! flow's own rate of leaving a saddle, and the step is retried smaller.
//!
//! Local error by step doubling: one step of h against two of h/2, whose difference estimates
//! the error of the single step (and is small for a stiff mode that both damp out, where the
//! explicit estimate (h/2)|F(x) - F(x_n)| would be pessimistic by h lambda / 2); the two halves'
//! result is kept. A step is accepted when the estimate (max over vertices, sqrt(A0)) is below
//! `path_tol`, and the next step is h 0.9 sqrt(path_tol/err), between 0.2 h and 5 h, at most
//! `max_dt`. Close to equilibrium the error vanishes, h grows, and the last approach is
//! Newton's.

use crate::energy::{CellGeometry, VertexModel};
use crate::geometry::Vec2;
use crate::hessian::FreeDofs;
use crate::mesh::Mesh;

use super::newton::Newton;
use super::run::Problem;
use super::vectors::{dot, masked_residual, max_diff};

/// First step of a relaxation where the forces do not give one (the controller grows it by
/// up to 5x per step).
const H_START: f64 = 1e-2;
/// Newton iterations per implicit step before the step is retried smaller.
const MAX_NEWTON: usize = 20;
/// Tries per step (each a smaller h) before the flow gives up.
const MAX_TRIES: usize = 60;
/// Step-size controller: safety factor and bounds of the change per step.
const SAFETY: f64 = 0.9;
const SHRINK_MIN: f64 = 0.2;
const GROW_MAX: f64 = 5.0;
/// An implicit step is solved when its residual |x - x_n - h F(x)| is below this fraction of
/// `path_tol`.
const SOLVE_FRACTION: f64 = 0.01;
/// A kept factorization must cut the residual at least this much per iteration.
const CHORD_CONTRACTION: f64 = 0.25;
/// Largest vertex displacement per Newton iteration (Newton's own cap).
const MAX_MOVE: f64 = 0.1;
const MAX_BACKTRACKS: usize = 40;
const ARMIJO: f64 = 1e-4;

/// The flow's state between steps.
pub(super) struct Flow {
    path_tol: f64,
    max_dt: f64,
    /// Integrate this long (infinite: to equilibrium).
    duration: f64,
    /// Next step size and the time integrated so far.
    h: f64,
    time: f64,
    /// Accepted steps (for the error message).
    steps: usize,
    /// The factorization of H + I/h (its symbolic part shared with Newton's cache).
    lin: Newton,
    /// The shift 1/h of the factorization `lin` holds, if any.
    shift: Option<f64>,
    /// The implicit step's iterate, its masked forces and energy.
    x: Vec<Vec2>,
    f_x: Vec<Vec2>,
    e_x: f64,
    /// Step doubling's single step and half-way point (buffers kept between steps).
    full: Vec<Vec2>,
    mid: Vec<Vec2>,
    f_mid: Vec<Vec2>,
    trial: Vec<Vec2>,
    g: Vec<Vec2>,
    d: Vec<Vec2>,
    geo: CellGeometry,
}

impl Flow {
    pub(super) fn new(path_tol: f64, max_dt: f64, duration: f64) -> Self {
        Self {
            path_tol,
            max_dt,
            duration,
            h: H_START.min(max_dt),
            time: 0.0,
            steps: 0,
            lin: Newton::default(),
            shift: None,
            x: Vec::new(),
            f_x: Vec::new(),
            e_x: 0.0,
            full: Vec::new(),
            mid: Vec::new(),
            f_mid: Vec::new(),
            trial: Vec::new(),
            g: Vec::new(),
            d: Vec::new(),
            geo: CellGeometry::default(),
        }
    }

    /// Time integrated so far, in gamma / (K_A A0).
    pub(super) fn time(&self) -> f64 {
        self.time
    }

    /// Whether the flow has run its `duration`.
    pub(super) fn finished(&self) -> bool {
        self.time >= self.duration
    }

    /// One accepted step from `pos` with masked forces `f` (the geometry `geo` they came from);
    /// returns the largest vertex displacement, or why no step could be taken.
    pub(super) fn step(
        &mut self,
        pb: &Problem,
        pos: &mut [Vec2],
        f: &[Vec2],
        geo: &CellGeometry,
    ) -> std::result::Result<f64, String> {
        let e0 = pb.model.energy_of(geo);
        self.lin.prepare(pb.mesh, &FreeDofs::from_mask(pb.mask));
        if self.steps == 0 && self.h == H_START {
            // The first step moves the fastest vertex by about path_tol (a quasi-static step
            // starts close to equilibrium: a fixed first step would take ~log5(h / H_START)
            // steps to grow); the error control corrects it either way.
            let fmax = f.iter().map(|v| v.norm()).fold(0.0, f64::max);
            if fmax > 0.0 {
                self.h = (self.path_tol / fmax).clamp(1e-6, self.max_dt);
            }
        }
        for _ in 0..MAX_TRIES {
            let h = self.h.min(self.duration - self.time);
            match self.doubled_step(pb, pos, f, e0, h) {
                Some(err) if err <= self.path_tol => {
                    let moved = max_diff(pos, &self.x);
                    pos.copy_from_slice(&self.x);
                    // The last step of a timed run ends exactly at `duration`.
                    self.time = if h == self.duration - self.time {
                        self.duration
                    } else {
                        self.time + h
                    };
                    self.steps += 1;
                    let grow = if err > 0.0 {
                        (SAFETY * (self.path_tol / err).sqrt()).clamp(SHRINK_MIN, GROW_MAX)
                    } else {
                        GROW_MAX
                    };
                    // A step cut short by `duration` does not shrink the next one.
                    self.h = (self.h.max(h) * grow).min(self.max_dt);
                    return Ok(moved);
                }
                Some(err) => {
                    self.h = h * (SAFETY * (self.path_tol / err).sqrt()).max(SHRINK_MIN);
                }
                None => self.h = h * 0.25,
            }
            if !(self.h > 1e-14) {
                break;
            }
        }
        Err(format!(
            "; the flow found no step within path_tol = {:.1e} (step size down to {:.1e} after \
             {} accepted steps): the state may be singular at these parameters",
            self.path_tol, self.h, self.steps
        ))
    }

    /// Step doubling: one backward-Euler step of `h` from `pos` and two of h/2; the two
    /// halves' result in `self.x`, and the local error estimate |x_(h/2,h/2) - x_h| (max over
    /// vertices), or `None` if a step did not converge.
    fn doubled_step(
        &mut self,
        pb: &Problem,
        pos: &[Vec2],
        f: &[Vec2],
        e0: f64,
        h: f64,
    ) -> Option<f64> {
        self.implicit_step(pb, pos, f, e0, h)?;
        std::mem::swap(&mut self.full, &mut self.x);
        self.implicit_step(pb, pos, f, e0, 0.5 * h)?;
        // The half step ends with its forces and energy at x (implicit_step keeps them), and
        // its buffers are lent to the second half.
        let mut mid = std::mem::take(&mut self.mid);
        let mut f_mid = std::mem::take(&mut self.f_mid);
        std::mem::swap(&mut mid, &mut self.x);
        std::mem::swap(&mut f_mid, &mut self.f_x);
        let done = self.implicit_step(pb, &mid, &f_mid, self.e_x, 0.5 * h);
        (self.mid, self.f_mid) = (mid, f_mid);
        done?;
        Some(max_diff(&self.x, &self.full))
    }

    /// Backward Euler from `x0` (forces `f0`, energy `e0`) with step `h` into `self.x`, or
    /// `None` if Newton did not converge (the caller retries with a smaller h).
    fn implicit_step(
        &mut self,
        pb: &Problem,
        x0: &[Vec2],
        f0: &[Vec2],
        e0: f64,
        h: f64,
    ) -> Option<()> {
        let n = x0.len();
        self.x.clear();
        self.x.extend_from_slice(x0);
        self.f_x.clear();
        self.f_x.extend_from_slice(f0);
        self.g.resize(n, Vec2::zeros());
        self.d.resize(n, Vec2::zeros());
        let mut phi = e0;
        self.e_x = e0;
        // Solved to the accuracy the step needs, after at least one Newton iteration, so a
        // state within h |F| < path_tol of equilibrium still moves towards it (and the forces
        // fall as (I + hH)^-1 F per step until the loop's tol is met).
        let solve_tol = SOLVE_FRACTION * self.path_tol / h;
        // A factorization of the same shift from the last step is kept as the chord.
        let mut factored = self.shift == Some(1.0 / h);
        let mut last = f64::INFINITY;
        for k in 0..MAX_NEWTON {
            // -grad Phi = F(x) - (x - x0) / h (held components: F is masked, x = x0 there).
            for ((g, (x, a)), fx) in self.g.iter_mut().zip(self.x.iter().zip(x0)).zip(&self.f_x) {
                *g = fx - (x - a) / h;
            }
            let gmax = self.g.iter().map(|g| g.norm()).fold(0.0, f64::max);
            if !gmax.is_finite() {
                return None;
            }
            if gmax == 0.0 || (k > 0 && gmax <= solve_tol) {
                return Some(());
            }
            // Chord iterations: the factorization is kept while it still contracts the
            // residual fast (the Hessian changes little within a step).
            if !factored || gmax > CHORD_CONTRACTION * last {
                self.shift = None;
                if !self
                    .lin
                    .factorize_shifted(pb.model, pb.mesh, &self.x, 1.0 / h)
                {
                    return None;
                }
                self.shift = Some(1.0 / h);
                factored = true;
            }
            last = gmax;
            if !self.lin.solve_factored(&self.g, &mut self.d) {
                return None;
            }
            phi = self.line_search(pb, x0, phi, h)?;
            pb.model
                .forces(pb.mesh, &self.x, &mut self.geo, &mut self.f_x);
            masked_residual(&mut self.f_x, pb.mask);
            self.e_x = pb.model.energy_of(&self.geo);
        }
        None
    }

    /// Backtracking Armijo search on Phi along `self.d` from `self.x` (Phi = `phi`); moves
    /// `self.x` and returns the new Phi, or `None` if no step lowers it without inverting a
    /// cell.
    fn line_search(&mut self, pb: &Problem, x0: &[Vec2], phi: f64, h: f64) -> Option<f64> {
        let (mesh, model): (&Mesh, &VertexModel) = (pb.mesh, pb.model);
        let dmax = self.d.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let slope = -dot(&self.g, &self.d);
        if !(dmax > 0.0 && dmax.is_finite() && slope < 0.0) {
            return None;
        }
        let mut t = (MAX_MOVE / dmax).min(1.0);
        // No edge shortens by more than half its length in one iteration, so the collapse
        // watch sees every edge that passes its threshold (as in Newton).
        for e in 0..mesh.edges.len() {
            let [a, b] = mesh.edges[e];
            let dd = (self.d[b as usize] - self.d[a as usize]).norm();
            if dd > 0.0 {
                t = t.min(0.5 * mesh.edge_vector(e, &self.x).norm() / dd);
            }
        }
        // Round-off slack of the energy, as in Newton.
        let slack = 1e-12 * phi.abs().max(1e-300);
        self.trial.resize(self.x.len(), Vec2::zeros());
        for _ in 0..MAX_BACKTRACKS {
            for ((y, x), d) in self.trial.iter_mut().zip(&self.x).zip(&self.d) {
                *y = x + t * d;
            }
            self.geo.update(mesh, &self.trial);
            let dist2: f64 = self
                .trial
                .iter()
                .zip(x0)
                .map(|(y, a)| (y - a).norm_squared())
                .sum();
            let value = model.energy_of(&self.geo) + 0.5 * dist2 / h;
            let positive = self.geo.area.iter().all(|&a| a > 0.0);
            if positive && value <= phi + ARMIJO * t * slope + slack {
                std::mem::swap(&mut self.x, &mut self.trial);
                return Some(value);
            }
            t *= 0.5;
        }
        None
    }
}
