//! Quasi-static relaxation to mechanical equilibrium.
//!
//! Two solvers share one convergence norm: the largest force magnitude over free degrees of
//! freedom, max_v |F_v| with constrained components removed, in K_A A0^(3/2). A run stops when
//! that norm is below `tol`.
//!
//! - Forward Euler on Eq (3), gamma = 1: r <- r + dt F (the paper's scheme).
//! - FIRE, Bitzek et al., PRL 97, 170201 (2006), with their recommended constants.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use slotmap::SecondaryMap;

use crate::energy::{CellGeometry, VertexModel, PAR_MIN_LEN};
use crate::error::{bad_param, CoreError, Result};
use crate::geometry::Vec2;
use crate::graph::{Tissue, VertexKey};
use crate::mesh::Mesh;
use crate::newton::Newton;

/// Per-vertex, per-axis constraints, keyed by vertex so they survive topology changes.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Constraints {
    fixed: SecondaryMap<VertexKey, [bool; 2]>,
}

impl Constraints {
    pub fn new() -> Self {
        Self::default()
    }
    /// Fix `v` along x and/or y (a clamp holds both; a roller one).
    pub fn fix(&mut self, v: VertexKey, x: bool, y: bool) {
        if x || y {
            self.fixed.insert(v, [x, y]);
        } else {
            self.fixed.remove(v);
        }
    }
    pub fn get(&self, v: VertexKey) -> [bool; 2] {
        self.fixed.get(v).copied().unwrap_or([false, false])
    }
    pub fn is_empty(&self) -> bool {
        self.fixed.is_empty()
    }
    pub fn keys(&self) -> impl Iterator<Item = VertexKey> + '_ {
        self.fixed.keys()
    }
    /// Dense mask: 1.0 where a component is free, 0.0 where it is fixed.
    pub fn free_mask(&self, mesh: &Mesh) -> Vec<Vec2> {
        mesh.vertex_keys
            .iter()
            .map(|&k| {
                let [fx, fy] = self.get(k);
                Vec2::new(if fx { 0.0 } else { 1.0 }, if fy { 0.0 } else { 1.0 })
            })
            .collect()
    }
}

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
            _ => Ok(()),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxReport {
    pub iterations: usize,
    /// Final convergence norm.
    pub residual: f64,
    /// Set when the run stopped early because a watched edge got shorter than the watch
    /// threshold (index into [`EdgeWatch::edges`]); the state is then not converged.
    pub collapsed_edge: Option<usize>,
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

/// Consecutive Newton iterations without an energy-lowering step before the run is given up.
const NEWTON_MAX_STALLS: usize = 8;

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
/// if an edge of `watch` collapses.
pub fn relax_positions(
    mesh: &Mesh,
    pos: &mut [Vec2],
    model: &VertexModel,
    constraints: &Constraints,
    opts: &RelaxOptions,
    watch: Option<&EdgeWatch>,
    interrupt: &mut dyn FnMut() -> bool,
) -> Result<RelaxReport> {
    let n = mesh.n_vertices();
    let mask = constraints.free_mask(mesh);
    let mut geo = CellGeometry::default();
    let mut f = vec![Vec2::zeros(); n];
    let mut vel = vec![Vec2::zeros(); n];
    let (mut dt, mut alpha, mut since_neg) = match opts.solver {
        Solver::Euler { dt } => (dt, 0.0, 0usize),
        Solver::Fire(p) => (p.dt_start, p.alpha_start, 0usize),
        Solver::Lbfgs { .. } | Solver::Newton { .. } => (0.0, 0.0, 0usize),
    };
    let mut lbfgs = Lbfgs::default();
    let mut newton = Newton::default();
    let mut stalls = 0usize;
    let mut it = 0usize;
    // Watch bookkeeping: gap to the threshold at the last scan, displacement since.
    let (mut gap, mut moved) = (f64::NEG_INFINITY, 0.0);
    let mut last_poll = std::time::Instant::now();
    loop {
        if let Some(w) = watch.filter(|w| !w.edges.is_empty()) {
            if 2.0 * moved >= gap {
                let (e, g) = w.scan(mesh, pos);
                if g < 0.0 {
                    return Ok(RelaxReport {
                        iterations: it,
                        residual: f64::NAN,
                        collapsed_edge: Some(e),
                    });
                }
                (gap, moved) = (g, 0.0);
            }
        }
        model.forces(mesh, pos, &mut geo, &mut f);
        let residual = masked_residual(&mut f, &mask);
        check_state(&geo, &f, residual, it, &opts.solver)?;
        if residual < opts.tol {
            return Ok(RelaxReport {
                iterations: it,
                residual,
                collapsed_edge: None,
            });
        }
        if it >= opts.max_iter {
            return Err(CoreError::Convergence {
                residual,
                tol: opts.tol,
                iterations: it,
                hint: String::new(),
            });
        }
        if last_poll.elapsed() >= POLL_INTERVAL {
            last_poll = std::time::Instant::now();
            if interrupt() {
                return Err(CoreError::Interrupted);
            }
        }
        match opts.solver {
            Solver::Euler { .. } => {
                let step2 = max_over(pos, &f, |x, g| {
                    *x += dt * g;
                    g.norm_squared()
                });
                moved += dt * step2.sqrt();
            }
            Solver::Fire(p) => {
                // Power P = F.v decides whether to accelerate or to stop and restart.
                let [power, vv, ff] = fire_sums(&vel, &f);
                if power > 0.0 {
                    let scale = alpha * (vv / ff).sqrt();
                    let mix = |v: &mut Vec2, g: &Vec2| *v = (1.0 - alpha) * *v + scale * g;
                    if vel.len() < PAR_MIN_LEN {
                        vel.iter_mut().zip(&f).for_each(|(v, g)| mix(v, g));
                    } else {
                        vel.par_iter_mut()
                            .zip(&f)
                            .with_min_len(PAR_MIN_LEN)
                            .for_each(|(v, g)| mix(v, g));
                    }
                    since_neg += 1;
                    if since_neg > p.n_min {
                        dt = (dt * p.f_inc).min(p.dt_max);
                        alpha *= p.f_alpha;
                    }
                } else {
                    since_neg = 0;
                    dt *= p.f_dec;
                    alpha = p.alpha_start;
                    vel.iter_mut().for_each(|v| *v = Vec2::zeros());
                }
                // Semi-implicit Euler (unit mass); fixed components have F = 0 and v = 0.
                let step2 = max_over4(pos, &mut vel, &f, &mask, |x, v, g, m| {
                    *v += dt * g;
                    *v = v.component_mul(m);
                    *x += dt * *v;
                    v.norm_squared()
                });
                moved += dt * step2.sqrt();
            }
            Solver::Lbfgs { memory, max_step } => {
                let e0 = model.energy_of(&geo);
                moved += lbfgs.step(mesh, pos, &f, &mask, e0, model, memory, max_step);
            }
            Solver::Newton {
                max_step,
                min_shift,
            } => {
                let e0 = model.energy_of(&geo);
                let step = newton.step(mesh, pos, &f, &mask, e0, model, max_step, min_shift);
                // No direction lowers the energy: the residual is at its round-off floor for
                // this tol. Say so now rather than after max_iter factorizations.
                stalls = if step == 0.0 { stalls + 1 } else { 0 };
                if stalls >= NEWTON_MAX_STALLS {
                    return Err(CoreError::Convergence {
                        residual,
                        tol: opts.tol,
                        iterations: it,
                        hint: format!(
                            "; Newton found no step that lowers the energy {NEWTON_MAX_STALLS} times in a row: \
                             the residual is at round-off for this tissue (raise tol)"
                        ),
                    });
                }
                moved += step;
            }
        }
        it += 1;
    }
}

/// L-BFGS state between iterations: correction pairs (s, y, 1 / s.y), newest last, and the
/// previous point's gradient.
#[derive(Default)]
struct Lbfgs {
    pairs: std::collections::VecDeque<(Vec<Vec2>, Vec<Vec2>, f64)>,
    last: Option<(Vec<Vec2>, Vec<Vec2>)>, // (step taken, gradient before it)
    trial: Vec<Vec2>,
    geo: CellGeometry,
}

fn dot(a: &[Vec2], b: &[Vec2]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

impl Lbfgs {
    /// One iteration from `pos` with forces `f` (already masked) and energy `e0`; returns the
    /// largest vertex displacement.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        mesh: &Mesh,
        pos: &mut [Vec2],
        f: &[Vec2],
        mask: &[Vec2],
        e0: f64,
        model: &VertexModel,
        memory: usize,
        max_step: f64,
    ) -> f64 {
        let g: Vec<Vec2> = f.iter().map(|v| -v).collect();
        if let Some((s, g_prev)) = self.last.take() {
            let y: Vec<Vec2> = g.iter().zip(&g_prev).map(|(a, b)| a - b).collect();
            let sy = dot(&s, &y);
            if sy > 1e-300 {
                self.pairs.push_back((s, y, 1.0 / sy));
                if self.pairs.len() > memory {
                    self.pairs.pop_front();
                }
            }
        }
        // Two-loop recursion: d = -H g.
        let mut q = g.clone();
        let mut alphas = Vec::with_capacity(self.pairs.len());
        for (s, y, rho) in self.pairs.iter().rev() {
            let a = rho * dot(s, &q);
            q.iter_mut().zip(y).for_each(|(qi, yi)| *qi -= a * yi);
            alphas.push(a);
        }
        let gamma = match self.pairs.back() {
            Some((s, y, _)) => dot(s, y) / dot(y, y),
            None => 0.1, // the first step is a small steepest-descent step
        };
        q.iter_mut().for_each(|qi| *qi *= gamma);
        for ((s, y, rho), a) in self.pairs.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            q.iter_mut().zip(s).for_each(|(qi, si)| *qi += (a - b) * si);
        }
        let mut d: Vec<Vec2> = q
            .iter()
            .zip(mask)
            .map(|(qi, m)| -qi.component_mul(m))
            .collect();
        let mut slope = dot(&g, &d);
        if !(slope < 0.0) {
            // Not a descent direction: forget the curvature history.
            self.pairs.clear();
            d = f.iter().map(|v| 0.1 * v).collect();
            slope = dot(&g, &d);
        }
        let dmax = d.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let mut t = if dmax > max_step {
            max_step / dmax
        } else {
            1.0
        };
        // Backtracking Armijo; the relative slack absorbs round-off near convergence.
        let slack = 1e-12 * e0.abs().max(1e-300);
        self.trial.resize(pos.len(), Vec2::zeros());
        for _ in 0..30 {
            for ((x, p), di) in self.trial.iter_mut().zip(pos.iter()).zip(&d) {
                *x = p + t * di;
            }
            self.geo.update(mesh, &self.trial);
            let e = model.energy_of(&self.geo);
            let positive = self.geo.area.iter().all(|&a| a > 0.0);
            if positive && e <= e0 + 1e-4 * t * slope + slack {
                break;
            }
            t *= 0.5;
        }
        let step: Vec<Vec2> = d.iter().map(|di| t * di).collect();
        pos.copy_from_slice(&self.trial);
        self.last = Some((step, g));
        t * dmax
    }
}

/// Zero the constrained components of `f`; return max |F| over free DOFs (NaN if any is NaN).
pub fn masked_residual(f: &mut [Vec2], mask: &[Vec2]) -> f64 {
    let mask_one = |g: &mut Vec2, m: &Vec2| {
        *g = g.component_mul(m);
        g.norm_squared()
    };
    let max2 = if f.len() < PAR_MIN_LEN {
        f.iter_mut()
            .zip(mask)
            .map(|(g, m)| mask_one(g, m))
            .fold(0.0, max_or_nan)
    } else {
        f.par_iter_mut()
            .zip(mask)
            .with_min_len(PAR_MIN_LEN)
            .map(|(g, m)| mask_one(g, m))
            .reduce(|| 0.0, max_or_nan)
    };
    max2.sqrt()
}

// The vector updates of an iteration run in parallel on large meshes (serially below
// PAR_MIN_LEN vertices, where a rayon split costs more than it saves). Maxima are exact in any
// order; sums go through `fire_sums`, so every result is bitwise independent of the thread count.

/// max(a, b), or NaN if either is NaN (the order of a reduction cannot hide a NaN).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Apply `op` to every (x, g) pair and return the largest value it gives (0 if none).
fn max_over(xs: &mut [Vec2], gs: &[Vec2], op: impl Fn(&mut Vec2, &Vec2) -> f64 + Sync) -> f64 {
    if xs.len() < PAR_MIN_LEN {
        xs.iter_mut()
            .zip(gs)
            .map(|(x, g)| op(x, g))
            .fold(0.0, max_or_nan)
    } else {
        xs.par_iter_mut()
            .zip(gs)
            .with_min_len(PAR_MIN_LEN)
            .map(|(x, g)| op(x, g))
            .reduce(|| 0.0, max_or_nan)
    }
}

/// [`max_over`] for the FIRE update, which touches positions and velocities together.
fn max_over4(
    xs: &mut [Vec2],
    vs: &mut [Vec2],
    gs: &[Vec2],
    ms: &[Vec2],
    op: impl Fn(&mut Vec2, &mut Vec2, &Vec2, &Vec2) -> f64 + Sync,
) -> f64 {
    if xs.len() < PAR_MIN_LEN {
        xs.iter_mut()
            .zip(vs.iter_mut())
            .zip(gs.iter().zip(ms))
            .map(|((x, v), (g, m))| op(x, v, g, m))
            .fold(0.0, max_or_nan)
    } else {
        xs.par_iter_mut()
            .zip(vs.par_iter_mut())
            .zip(gs.par_iter().zip(ms))
            .with_min_len(PAR_MIN_LEN)
            .map(|((x, v), (g, m))| op(x, v, g, m))
            .reduce(|| 0.0, max_or_nan)
    }
}

/// FIRE's [F.v, v.v, F.F], summed in fixed chunks of PAR_MIN_LEN vertices (each left to right
/// from 0, the partial sums then in chunk order): the same bits for any thread count, and for
/// meshes of one chunk exactly the plain serial sums.
fn fire_sums(vel: &[Vec2], f: &[Vec2]) -> [f64; 3] {
    let chunk = |(v, g): (&[Vec2], &[Vec2])| {
        let mut s = [0.0; 3];
        for (v, g) in v.iter().zip(g) {
            s[0] += v.dot(g);
            s[1] += v.norm_squared();
            s[2] += g.norm_squared();
        }
        s
    };
    let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    if vel.len() <= PAR_MIN_LEN {
        return chunk((vel, f));
    }
    let partial: Vec<[f64; 3]> = vel
        .par_chunks(PAR_MIN_LEN)
        .zip(f.par_chunks(PAR_MIN_LEN))
        .map(chunk)
        .collect();
    partial.into_iter().fold([0.0; 3], add)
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
