//! The overdamped flow of Eq (3), gamma dr/dt = F, integrated with error control: the
//! reference path between transitions (docs/flow.md). Time is in units of gamma / (K_A A0)
//! (gamma = 1, as for forward Euler).
//!
//! Each step is TR-BDF2 (Bank et al. 1985; Hosea & Shampine 1996): a trapezoidal stage to
//! t + gamma h, then a BDF2 stage to t + h, gamma = 2 - sqrt 2; second order and L-stable, so
//! a stiff mode is damped, not reflected. Both stages solve x = c + d h F(x) (d = gamma / 2)
//! about their own center c, which is the minimiser of the proximal energy
//! Phi(x) = E(x) + |x - c|^2 / (2 d h) (a minimizing movement). It is found by Newton on Phi
//! with the analytic Hessian, H + I/(d h) over the free DOFs, the same matrix for both stages,
//! and a backtracking Armijo search on Phi, from the stage's explicit-Euler prediction where
//! that lowers Phi; a step that would raise the energy is retried smaller, so the energy never
//! rises along the flow. H + I/(d h) is positive definite
//! whenever d h < 1 / |lambda_min(H)|: a factorization that fails means the step outruns the
//! flow's own rate of leaving a saddle, and the step is retried smaller.
//!
//! Local error from the embedded third-order pair, filtered by (I + d h H)^-1 so that a stiff
//! mode that both damp out does not inflate it. A step is accepted when the estimate (max
//! over vertices, sqrt(A0)) is below `path_tol`, and the next step is
//! h 0.9 (path_tol/err)^(1/3), between 0.2 h and 5 h, at most `max_dt`. To equilibrium (the
//! quasi-static step) the error is that of the path, not of its timing (`path_error`). Close
//! to equilibrium the error vanishes, h grows, and the last approach is Newton's.

use std::sync::Arc;

use crate::energy::{CellGeometry, VertexModel};
use crate::geometry::Vec2;
use crate::hessian::FreeDofs;
use crate::mesh::Mesh;

use super::kept::{fingerprint, KeptFactor, MAX_REUSE};
use super::newton::Newton;
use super::run::Problem;
use super::vectors::{dot, masked_residual, max_diff};

/// First step of a relaxation where the forces do not give one (the controller grows it by
/// up to 5x per step).
const H_START: f64 = 1e-2;
/// TR-BDF2's constants: gamma = 2 - sqrt 2, d = gamma / 2, w = sqrt 2 / 4; the BDF2 stage's
/// center weight w / d = (1 + sqrt 2) / 2; the error weights b^ - b of the embedded pair,
/// ((1 - 4w) / 3, 1 / 3, -2d / 3).
const TR_D: f64 = 1.0 - std::f64::consts::FRAC_1_SQRT_2;
const TR_W_OVER_D: f64 = 0.5 + std::f64::consts::FRAC_1_SQRT_2;
const TR_E0: f64 = (1.0 - std::f64::consts::SQRT_2) / 3.0;
const TR_E1: f64 = 1.0 / 3.0;
const TR_E2: f64 = -2.0 * TR_D / 3.0;
/// Local error ~ h^3: the controller's exponent.
const ERROR_EXPONENT: f64 = 1.0 / 3.0;
/// Newton iterations per implicit step before the step is retried smaller.
const MAX_NEWTON: usize = 20;
/// Tries per step (each a smaller h) before the flow gives up.
const MAX_TRIES: usize = 60;
/// Step-size controller: safety factor and bounds of the change per step.
const SAFETY: f64 = 0.9;
const SHRINK_MIN: f64 = 0.2;
const GROW_MAX: f64 = 5.0;
/// An implicit stage is solved when its residual |x - c - d h F(x)| (c its center) is below
/// this fraction of `path_tol`: CVODE's default nonlinear convergence coefficient. Its error in the state is
/// then ~0.03 path_tol per stage, far below the local error the step is accepted on; 0.01
/// gave the same default run to 4e-8 in stress at 18 % more wall time (docs/performance.md).
const SOLVE_FRACTION: f64 = 0.1;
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
    /// The step size proposed after the first accepted step (the next relaxation's start,
    /// [`Flow::new`]).
    first_proposal: Option<f64>,
    /// The first step's size given by the caller, if any.
    start: Option<f64>,
    /// H + I/(d h), factorized or kept for conjugate gradients (the factorization's symbolic
    /// part shared with Newton's cache).
    lin: Newton,
    /// The shift 1/(d h) of the system `lin` holds, if any.
    shift: Option<f64>,
    /// The last relaxation's factorization, offered as the first stage's chord (taken at the
    /// first step, used if its shift and fingerprint fit).
    offered: Option<KeptFactor>,
    /// Where and with which shift the factor `lin` holds was made (what [`Flow::keep`] hands
    /// on).
    factor_at: Vec<Vec2>,
    factor_shift: Option<f64>,
    /// Relaxations that factor has served before this one (0: made here).
    factor_age: u32,
    /// The problem's [`fingerprint`], once asked for (constant over a relaxation).
    problem_print: Option<u64>,
    /// A stage's iterate, its masked forces and energy.
    x: Vec<Vec2>,
    f_x: Vec<Vec2>,
    e_x: f64,
    /// A stage's center, the first stage's result and its forces (buffers kept between steps).
    center: Vec<Vec2>,
    mid: Vec<Vec2>,
    f_mid: Vec<Vec2>,
    trial: Vec<Vec2>,
    g: Vec<Vec2>,
    d: Vec<Vec2>,
    geo: CellGeometry,
}

impl Flow {
    /// A flow to `duration`. Its first step is sized from the forces, or, with a `start` (the
    /// step size the last loading step's first step proposed, kept by the scene), the larger
    /// of the two; a `kept` factorization of the last relaxation is its first stage's chord
    /// where it fits (`kept.rs`).
    pub(super) fn new(
        path_tol: f64,
        max_dt: f64,
        duration: f64,
        start: Option<f64>,
        kept: Option<KeptFactor>,
    ) -> Self {
        Self {
            path_tol,
            max_dt,
            duration,
            h: H_START.min(max_dt),
            time: 0.0,
            steps: 0,
            first_proposal: None,
            start: start.filter(|h| *h > 0.0).map(|h| h.min(max_dt)),
            lin: Newton::default(),
            shift: None,
            offered: kept,
            factor_at: Vec::new(),
            factor_shift: None,
            factor_age: 0,
            problem_print: None,
            x: Vec::new(),
            f_x: Vec::new(),
            e_x: 0.0,
            center: Vec::new(),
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

    /// The step size the flow proposed after its first accepted step, if it took one.
    pub(super) fn first_proposal(&self) -> Option<f64> {
        self.first_proposal
    }

    /// (numeric factorizations, conjugate-gradient products) so far.
    pub(super) fn linear_work(&self) -> (usize, usize) {
        self.lin.linear_work()
    }

    /// The factorization to hand on to the next relaxation on this problem: the last one made
    /// (or taken over), with where it was made; if it made and took none, the one it was
    /// offered (a relaxation that starts at equilibrium). Taken: the flow is done.
    pub(super) fn keep(&mut self, pb: &Problem) -> Option<KeptFactor> {
        let Some(shift) = self.factor_shift.take() else {
            return self.offered.take();
        };
        let values = self.lin.take_factor()?;
        Some(KeptFactor {
            positions: std::mem::take(&mut self.factor_at),
            shift,
            fingerprint: self.problem_print(pb, &FreeDofs::from_mask(pb.mask)),
            age: self.factor_age,
            values: Some(Arc::new(values)),
        })
    }

    /// Take over the offered factorization as the system of shift `shift` if it was made with
    /// that shift on this problem and has not served [`MAX_REUSE`] relaxations yet: its
    /// values, or, after a restore, the same factorization made again where it was made (bit
    /// for bit what the unbroken run holds).
    fn take_offered(&mut self, pb: &Problem, free: &FreeDofs, shift: f64) {
        let fits = match &self.offered {
            Some(k) => {
                k.shift == shift
                    && k.age < MAX_REUSE
                    && k.positions.len() == pb.mesh.n_vertices()
                    && k.fingerprint == self.problem_print(pb, free)
            }
            None => false,
        };
        // (One that does not fit stays offered: a relaxation that makes no factorization hands
        // it on as it came.)
        let Some(k) = self.offered.take_if(|_| fits) else {
            return;
        };
        let loaded = match &k.values {
            Some(values) => self.lin.load_factor(values),
            None => {
                self.lin
                    .set_up_shifted(pb.model, pb.mesh, &k.positions, shift)
                    && self.lin.factorized()
            }
        };
        if loaded {
            self.shift = Some(shift);
            self.factor_shift = Some(shift);
            self.factor_age = k.age + 1;
            self.factor_at = k.positions;
        }
    }

    /// The [`fingerprint`] of this relaxation's problem, computed once.
    fn problem_print(&mut self, pb: &Problem, free: &FreeDofs) -> u64 {
        *self
            .problem_print
            .get_or_insert_with(|| fingerprint(pb.mesh, free, pb.model))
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
        let free = FreeDofs::from_mask(pb.mask);
        self.lin.prepare(pb.mesh, &free);
        // The first step moves the fastest vertex by about path_tol (a quasi-static step
        // starts close to equilibrium: a fixed first step would take ~log5(h / H_START) steps
        // to grow); the error control corrects it either way. A carried start (the scene's
        // `flow_start`) is taken where it is larger; after a failed try the next is at most the
        // forces' size, not a shrinking series from the carried one.
        let from_forces = (self.steps == 0 && self.h == H_START)
            .then(|| f.iter().map(|v| v.norm()).fold(0.0, f64::max))
            .filter(|&fmax| fmax > 0.0)
            .map(|fmax| (self.path_tol / fmax).clamp(1e-6, self.max_dt));
        if let Some(h) = from_forces {
            self.h = self.start.map_or(h, |s| s.max(h));
        }
        if self.steps == 0 && self.offered.is_some() {
            let h = self.h.min(self.duration - self.time);
            self.take_offered(pb, &free, 1.0 / (TR_D * h));
        }
        for _ in 0..MAX_TRIES {
            let h = self.h.min(self.duration - self.time);
            match self.tr_bdf2_step(pb, pos, f, e0, h) {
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
                        (SAFETY * (self.path_tol / err).powf(ERROR_EXPONENT))
                            .clamp(SHRINK_MIN, GROW_MAX)
                    } else {
                        GROW_MAX
                    };
                    // A step cut short by `duration` does not shrink the next one.
                    self.h = (self.h.max(h) * grow).min(self.max_dt);
                    if self.steps == 1 {
                        self.first_proposal = Some(self.h);
                    }
                    return Ok(moved);
                }
                Some(err) => {
                    self.h =
                        h * (SAFETY * (self.path_tol / err).powf(ERROR_EXPONENT)).max(SHRINK_MIN);
                }
                None => self.h = h * 0.25,
            }
            // (Without a carried start the shrunk size is below the forces' already.)
            if let Some(h) = from_forces {
                self.h = self.h.min(h);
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

    /// One TR-BDF2 step of `h` from `pos` (forces `f`, energy `e0`; Bank et al. 1985, Hosea &
    /// Shampine 1996): a trapezoidal stage to t + gamma h, then BDF2 to t + h. Both stages are
    /// implicit with the same matrix H + I/(d h), d = gamma/2, and each is a minimizing movement
    /// about its own center. The result in `self.x`; returns the local error estimate (max over
    /// vertices, sqrt(A0); to equilibrium: of the path, `path_error`), infinite if the step
    /// would raise the energy, or `None` if a stage did not converge.
    fn tr_bdf2_step(
        &mut self,
        pb: &Problem,
        pos: &[Vec2],
        f: &[Vec2],
        e0: f64,
        h: f64,
    ) -> Option<f64> {
        let dh = TR_D * h;
        // Stage 1, y_g = y_n + dh (F(y_n) + F(y_g)): the proximal point about y_n + dh F(y_n).
        let mut c = std::mem::take(&mut self.center);
        c.clear();
        c.extend(pos.iter().zip(f).map(|(x, g)| x + dh * g));
        let stage1 = self.proximal_solve(pb, pos, f, e0, &c, dh, 2.0 * dh);
        let (mut mid, mut f_mid) = (
            std::mem::take(&mut self.mid),
            std::mem::take(&mut self.f_mid),
        );
        std::mem::swap(&mut mid, &mut self.x);
        std::mem::swap(&mut f_mid, &mut self.f_x);
        let e_mid = self.e_x;
        // Stage 2, y = y_n + (w/d) (y_g - y_n) + dh F(y) (BDF2 through y_n, y_g, y), from y_g.
        let stage2 = stage1.and_then(|()| {
            c.clear();
            c.extend(pos.iter().zip(&mid).map(|(x, g)| x + TR_W_OVER_D * (g - x)));
            self.proximal_solve(pb, &mid, &f_mid, e_mid, &c, dh, h - 2.0 * dh)
        });
        let estimate = stage2.and_then(|()| {
            // h (b^ - b).(F_n, F_g, F) of the embedded third-order pair, filtered by
            // (I + dh H)^-1 = (H + I/dh)^-1 / dh so that a stiff mode's estimate is not
            // inflated (Hosea & Shampine).
            for (((e, a), b), c3) in c.iter_mut().zip(f).zip(&f_mid).zip(&self.f_x) {
                *e = h * (TR_E0 * a + TR_E1 * b + TR_E2 * c3);
            }
            if !(self.e_x <= e0 + 1e-12 * e0.abs().max(1e-300)) {
                return Some(f64::INFINITY); // rejected before the estimate's solve
            }
            self.trial.resize(pos.len(), Vec2::zeros());
            self.lin.solve_shifted(&c, &mut self.trial).then_some(())?;
            self.trial.iter_mut().for_each(|e| *e /= dh);
            Some(if self.duration.is_infinite() {
                path_error(pos, &self.x, &self.trial)
            } else {
                self.trial.iter().map(|e| e.norm()).fold(0.0, f64::max)
            })
        });
        (self.center, self.mid, self.f_mid) = (c, mid, f_mid);
        estimate
    }

    /// The minimiser of Phi(x) = E(x) + |x - c|^2 / (2h) (x = c + h F(x)): an implicit stage
    /// that advances the flow by `lead` from `x0` (forces `f0`, energy `e0`), reached by Newton
    /// on Phi, into `self.x` with its forces and energy; `None` if Newton did not converge (the
    /// caller retries with a smaller h).
    ///
    /// Newton starts from the explicit-Euler prediction x0 + lead F(x0) if that inverts no cell
    /// and lowers Phi, else from `x0`. Along a relaxation the stiff modes sit on the slow
    /// manifold, where the forces are the path's velocity, so the prediction is first-order
    /// close and most stages need one Newton iteration; where it overshoots a stiff mode
    /// (after a transition), Phi rises and x0 is taken (docs/performance.md, "Session 16").
    /// The prediction is capped as a Newton iteration is ([`move_cap`]), so no edge passes
    /// through zero length unseen by the collapse watch (an adversarial review's point). The
    /// stage's solution does not depend on its start beyond the solve tolerance.
    #[allow(clippy::too_many_arguments)]
    fn proximal_solve(
        &mut self,
        pb: &Problem,
        x0: &[Vec2],
        f0: &[Vec2],
        e0: f64,
        c: &[Vec2],
        h: f64,
        lead: f64,
    ) -> Option<()> {
        let n = x0.len();
        let lead = lead * move_cap(pb.mesh, x0, f0, lead);
        self.x.clear();
        self.x.extend(x0.iter().zip(f0).map(|(x, g)| x + lead * g));
        self.f_x.resize(n, Vec2::zeros());
        pb.model
            .forces(pb.mesh, &self.x, &mut self.geo, &mut self.f_x);
        let fmax = masked_residual(&mut self.f_x, pb.mask);
        self.e_x = pb.model.energy_of(&self.geo);
        let phi0 = e0 + 0.5 * dist2(x0, c) / h;
        let mut phi = self.e_x + 0.5 * dist2(&self.x, c) / h;
        if !(phi < phi0 && fmax.is_finite() && self.geo.area.iter().all(|&a| a > 0.0)) {
            self.x.clear();
            self.x.extend_from_slice(x0);
            self.f_x.clear();
            self.f_x.extend_from_slice(f0);
            (self.e_x, phi) = (e0, phi0);
        }
        self.g.resize(n, Vec2::zeros());
        self.d.resize(n, Vec2::zeros());
        // Solved to the accuracy the step needs, after at least one Newton iteration, so a
        // state within h |F| < path_tol of equilibrium still moves towards it (and the forces
        // fall as (I + hH)^-1 F per step until the loop's tol is met). From a prediction too:
        // accepting a prediction that already met the tolerance cost the trajectory 2-4x its
        // accuracy at path_tol 1e-2 to 1e-3 (its stage errors no longer fall far below the
        // tolerance, as a Newton iteration's do), for no time saved (docs/performance.md).
        let solve_tol = SOLVE_FRACTION * self.path_tol / h;
        // A factorization of the same shift from the last step is kept as the chord.
        let mut factored = self.shift == Some(1.0 / h);
        let mut last = f64::INFINITY;
        for k in 0..MAX_NEWTON {
            // -grad Phi = F(x) - (x - c) / h (held components: F is masked, x = c there).
            for ((g, (x, a)), fx) in self.g.iter_mut().zip(self.x.iter().zip(c)).zip(&self.f_x) {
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
                if !self.set_up(pb, 1.0 / h) {
                    return None;
                }
                factored = true;
            }
            last = gmax;
            if !self.lin.solve_shifted(&self.g, &mut self.d) {
                return None;
            }
            phi = self.line_search(pb, c, phi, h)?;
            pb.model
                .forces(pb.mesh, &self.x, &mut self.geo, &mut self.f_x);
            masked_residual(&mut self.f_x, pb.mask);
            self.e_x = pb.model.energy_of(&self.geo);
        }
        None
    }

    /// Set up H + shift I at `self.x` (factorized, or kept for conjugate gradients), noting
    /// where a factorization was made (what [`Flow::keep`] hands on); false if it failed.
    fn set_up(&mut self, pb: &Problem, shift: f64) -> bool {
        self.shift = None;
        if !self.lin.set_up_shifted(pb.model, pb.mesh, &self.x, shift) {
            return false;
        }
        self.shift = Some(shift);
        if self.lin.factorized() {
            self.factor_at.clear();
            self.factor_at.extend_from_slice(&self.x);
            self.factor_shift = Some(shift);
            self.factor_age = 0;
        }
        true
    }

    /// Backtracking Armijo search on Phi along `self.d` from `self.x` (Phi = `phi`); moves
    /// `self.x` and returns the new Phi, or `None` if no step lowers it without inverting a
    /// cell.
    fn line_search(&mut self, pb: &Problem, c: &[Vec2], phi: f64, h: f64) -> Option<f64> {
        let (mesh, model): (&Mesh, &VertexModel) = (pb.mesh, pb.model);
        let dmax = self.d.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let slope = -dot(&self.g, &self.d);
        if !(dmax > 0.0 && dmax.is_finite() && slope < 0.0) {
            return None;
        }
        let mut t = move_cap(mesh, &self.x, &self.d, 1.0);
        // Round-off slack of the energy, as in Newton.
        let slack = 1e-12 * phi.abs().max(1e-300);
        self.trial.resize(self.x.len(), Vec2::zeros());
        for _ in 0..MAX_BACKTRACKS {
            for ((y, x), d) in self.trial.iter_mut().zip(&self.x).zip(&self.d) {
                *y = x + t * d;
            }
            self.geo.update(mesh, &self.trial);
            let value = model.energy_of(&self.geo) + 0.5 * dist2(&self.trial, c) / h;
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

/// The largest t <= 1 for which the move x + t s d shortens no edge by more than half its
/// length, with t s d at most `MAX_MOVE` at any vertex: the caps of a Newton iteration, so
/// that the collapse watch sees every edge that passes its threshold (as in Newton).
fn move_cap(mesh: &Mesh, x: &[Vec2], d: &[Vec2], s: f64) -> f64 {
    let dmax = s * d.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let mut edges = f64::INFINITY;
    for e in 0..mesh.edges.len() {
        let [a, b] = mesh.edges[e];
        let dd = (d[b as usize] - d[a as usize]).norm();
        if dd > 0.0 {
            edges = edges.min(0.5 * mesh.edge_vector(e, x).norm() / dd);
        }
    }
    let t = if dmax > MAX_MOVE {
        MAX_MOVE / dmax
    } else {
        1.0
    };
    t.min(edges / s)
}

/// |x - c|^2 over all vertices, left to right: Phi's proximal term.
fn dist2(x: &[Vec2], c: &[Vec2]) -> f64 {
    x.iter().zip(c).map(|(y, a)| (y - a).norm_squared()).sum()
}

/// The local error `err` of the step x0 -> x as a deviation of the path, not of its timing:
/// its component along the step (x - x0, over all vertices) removed, max over vertices. A
/// quasi-static relaxation ends where the flow's path ends, which the time taken along the
/// path does not change; relaxing along one slow mode, a step's error is almost all along the
/// path (docs/flow.md, "Path, not time").
fn path_error(x0: &[Vec2], x: &[Vec2], err: &[Vec2]) -> f64 {
    let (mut along, mut norm2) = (0.0, 0.0);
    for ((a, b), e) in x0.iter().zip(x).zip(err) {
        let u = b - a;
        along += e.dot(&u);
        norm2 += u.norm_squared();
    }
    let k = if norm2 > 0.0 { along / norm2 } else { 0.0 };
    x0.iter()
        .zip(x)
        .zip(err)
        .map(|((a, b), e)| (e - k * (b - a)).norm())
        .fold(0.0, f64::max)
}
