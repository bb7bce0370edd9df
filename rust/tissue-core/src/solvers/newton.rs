//! One iteration of the modified Newton relaxation (docs/newton.md).
//!
//! The direction solves (H + tau I) d = F over the free DOFs, H the analytic Hessian
//! ([`crate::hessian`]), by a sparse Cholesky factorization (faer, AMD ordering, sequential so
//! the bits do not depend on the thread count). tau starts at a tiny floor (which keeps the
//! rigid-body null modes of a free tissue out of the step) and is raised until the
//! factorization succeeds, as in Nocedal & Wright's Alg. 3.3, so d is always a descent
//! direction: an indefinite H (near the necking bifurcation, in T1 cascades) gives a damped
//! step instead of one towards a saddle. A backtracking Armijo line search on the energy,
//! rejecting steps that invert a cell, then sets the step; no vertex moves by more than
//! `max_step` and no edge shortens by more than half its length in one step, so the collapse
//! watch of `relax_positions` sees every edge that passes its threshold. If the line search
//! fails, a steepest-descent step with the same search is tried; if that fails too the
//! positions are kept and the shift is raised, and the caller's loop goes on to `max_iter`.
//!
//! The symbolic factorization (ordering and fill pattern) is kept while the topology and the
//! constraints are unchanged; only the values are refreshed per iteration. It is also kept
//! between relaxations, in a per-thread cache: a quasi-static loading step calls
//! `relax_positions` anew, and most steps change neither the topology nor the constraints.
//! The cache holds nothing that changes results (the ordering is a deterministic function of
//! the pattern), so a relaxation gives the same bits whether or not it finds it warm.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

use std::cell::RefCell;

use faer::sparse::linalg::SupernodalThreshold;

use crate::energy::{CellGeometry, VertexModel};
use crate::geometry::Vec2;
use crate::hessian::{FreeDofs, HessianPattern, ReducedPattern};
use crate::mesh::Mesh;

use super::krylov::Cg;
use super::vectors::dot;

/// The shift never goes below this fraction of the mean diagonal entry.
const SHIFT_FLOOR: f64 = 1e-10;
/// Factorization attempts per iteration before the step falls back to steepest descent (the
/// shift grows by 4x per attempt: 30 attempts span 18 decades above `min_shift`).
const MAX_FACTORIZATIONS: usize = 30;
/// Step halvings per line search.
const MAX_BACKTRACKS: usize = 40;
/// Armijo constant.
const ARMIJO: f64 = 1e-4;
/// Consecutive iterations without an energy-lowering step before the run is given up.
const MAX_STALLS: usize = 8;

thread_local! {
    /// The structure of the last Newton relaxation on this thread.
    static CACHED: RefCell<Option<Structure>> = const { RefCell::new(None) };
}

/// Free the structure cached by the last Newton relaxation on this thread (its sparsity
/// pattern, ordering and symbolic factor: a few times the memory of the Hessian).
pub fn release_cached_structure() {
    CACHED.with(|c| c.borrow_mut().take());
}

/// The symbolic part that depends only on topology and constraints.
struct Structure {
    pattern: HessianPattern,
    reduced: ReducedPattern,
    symbolic: SymbolicCholesky<u32>,
    mem: MemBuffer,
}

/// Newton state between iterations (also kept between relaxations on the same topology).
#[derive(Default)]
pub(super) struct Newton {
    structure: Option<Structure>,
    full: Vec<f64>,
    values: Vec<f64>,
    shifted: Vec<f64>,
    factor: Vec<f64>,
    rhs: Vec<f64>,
    dir: Vec<Vec2>,
    trial: Vec<Vec2>,
    geo: CellGeometry,
    /// Shift of the last successful factorization, relative to the mean diagonal.
    tau: f64,
    /// After a stalled step: start the next shift sequence above the floor.
    skip_floor: bool,
    /// Consecutive steps that found no energy-lowering move.
    stalls: usize,
    /// The shifted system is solved by conjugate gradients, not factorized.
    krylov: bool,
    cg: Cg,
    /// CG's solution over the free DOFs.
    dir_dofs: Vec<f64>,
    /// Numeric factorizations (the solver's report).
    factorizations: usize,
    /// `factor` holds the values of the last successful [`Newton::set_up_shifted`]
    /// factorization (or of a loaded one): what the flow may keep for the next relaxation.
    factor_ok: bool,
}

impl Newton {
    /// Make sure the symbolic structure fits `mesh` and `free`.
    pub(super) fn prepare(&mut self, mesh: &Mesh, free: &FreeDofs) {
        if self.structure.is_none() {
            self.structure = CACHED.with(|c| c.borrow_mut().take());
        }
        let fits = self
            .structure
            .as_ref()
            .is_some_and(|s| s.pattern.matches(mesh) && s.reduced.free == *free);
        if fits {
            if let Some(s) = &self.structure {
                self.factor.resize(s.symbolic.len_val(), 0.0);
            }
            return;
        }
        self.structure = None;
        let pattern = HessianPattern::new(mesh);
        let reduced = ReducedPattern::new(&pattern, free.clone(), true);
        let n = reduced.free.len();
        // Upper triangle by rows = lower triangle by columns.
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &reduced.indptr, None, &reduced.indices);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Lower,
            SymmetricOrdering::Amd,
            // Supernodal even where faer's flop heuristic picks simplicial: 1.5-2x faster
            // numeric factorizations from 1e3 DOFs up (docs/newton.md).
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .expect("symbolic Cholesky factorization");
        let req = symbolic
            .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        let mem = MemBuffer::new(req);
        self.factor.resize(symbolic.len_val(), 0.0);
        self.factor_ok = false;
        self.tau = 0.0;
        self.structure = Some(Structure {
            pattern,
            reduced,
            symbolic,
            mem,
        });
    }

    /// One iteration from `pos` with masked forces `f` and energy `e0`; returns the largest
    /// vertex displacement, or the reason to give up: no direction lowered the energy
    /// [`MAX_STALLS`] times in a row, so the residual is at its round-off floor for this tol
    /// (said now rather than after `max_iter` factorizations).
    pub(super) fn step(
        &mut self,
        mesh: &Mesh,
        pos: &mut [Vec2],
        f: &[Vec2],
        mask: &[Vec2],
        e0: f64,
        model: &VertexModel,
        max_step: f64,
        min_shift: f64,
    ) -> std::result::Result<f64, String> {
        let moved = self.iterate(mesh, pos, f, mask, e0, model, max_step, min_shift);
        self.stalls = if moved == 0.0 { self.stalls + 1 } else { 0 };
        if self.stalls >= MAX_STALLS {
            return Err(stall_verdict(mesh, pos, f));
        }
        Ok(moved)
    }

    /// One iteration: the shifted Newton direction and its line search, else steepest
    /// descent, else a stall (positions kept, the next shift raised); returns the largest
    /// vertex displacement (0 on a stall).
    fn iterate(
        &mut self,
        mesh: &Mesh,
        pos: &mut [Vec2],
        f: &[Vec2],
        mask: &[Vec2],
        e0: f64,
        model: &VertexModel,
        max_step: f64,
        min_shift: f64,
    ) -> f64 {
        let free = FreeDofs::from_mask(mask);
        self.prepare(mesh, &free);
        self.dir.resize(pos.len(), Vec2::zeros());
        self.dir.iter_mut().for_each(|d| *d = Vec2::zeros());
        let solved = self.newton_direction(model, mesh, pos, f, min_shift);
        let slope = -dot(f, &self.dir);
        if solved && slope < 0.0 {
            if let Some(moved) = self.line_search(mesh, pos, model, e0, slope, max_step) {
                return moved;
            }
        }
        // Fallback: steepest descent, the same search.
        self.dir.copy_from_slice(f);
        let slope = -dot(f, f);
        if slope < 0.0 {
            if let Some(moved) = self.line_search(mesh, pos, model, e0, slope, max_step) {
                return moved;
            }
        }
        // Nothing lowers the energy (round-off floor, or a broken state the caller's checks
        // will report): keep the positions and damp the next direction harder.
        self.tau = (16.0 * self.tau).max(min_shift);
        self.skip_floor = true;
        0.0
    }

    /// Solve (H + tau I) d = F for the smallest tau of the sequence that factorizes; the step
    /// goes into `self.dir`. False if no shift worked (non-finite Hessian).
    fn newton_direction(
        &mut self,
        model: &VertexModel,
        mesh: &Mesh,
        pos: &[Vec2],
        f: &[Vec2],
        min_shift: f64,
    ) -> bool {
        let s = self.structure.as_mut().expect("prepared");
        self.full.resize(s.pattern.nnz(), 0.0);
        s.pattern.assemble(model, mesh, pos, &mut self.full);
        s.reduced.gather(&self.full, &mut self.values);
        let n = s.reduced.free.len();
        if n == 0 {
            return false;
        }
        let diag_mean = s
            .reduced
            .diagonal
            .iter()
            .map(|&k| self.values[k as usize].abs())
            .sum::<f64>()
            / n as f64;
        if !(diag_mean.is_finite() && diag_mean > 0.0) {
            return false;
        }
        // Pure Newton (the floor) first; if H is not positive definite, the sequence resumes
        // from a quarter of the last shift that worked (the Hessian changes little between
        // iterations), at least `min_shift`, growing 4x per failure. Trying the floor first costs
        // one failed factorization while H is indefinite but lets the iteration return to full
        // Newton steps as soon as it is not, instead of decaying the shift over several steps.
        let resume = (self.tau / 4.0).max(min_shift);
        let mut tau = if std::mem::take(&mut self.skip_floor) {
            resume
        } else {
            SHIFT_FLOOR
        };
        let stack = MemStack::new(&mut s.mem);
        let a_col_ptr = &s.reduced.indptr;
        let a_row_idx = &s.reduced.indices;
        for _ in 0..MAX_FACTORIZATIONS {
            self.shifted.clone_from(&self.values);
            for &k in &s.reduced.diagonal {
                self.shifted[k as usize] += tau * diag_mean;
            }
            let a = SparseColMatRef::new(
                SymbolicSparseColMatRef::new_checked(n, n, a_col_ptr, None, a_row_idx),
                &self.shifted,
            );
            self.factorizations += 1;
            self.factor_ok = false; // Newton's own shifted factors are not kept
            let llt = s.symbolic.factorize_numeric_llt::<f64>(
                &mut self.factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            );
            match llt {
                Ok(llt) => {
                    self.tau = tau;
                    self.rhs.clear();
                    self.rhs.extend(
                        s.reduced
                            .free
                            .dofs
                            .iter()
                            .map(|&d| f[d as usize / 2][d as usize % 2]),
                    );
                    llt.solve_in_place_with_conj(
                        Conj::No,
                        MatMut::from_column_major_slice_mut(&mut self.rhs, n, 1),
                        Par::Seq,
                        stack,
                    );
                    for (&d, &x) in s.reduced.free.dofs.iter().zip(&self.rhs) {
                        self.dir[d as usize / 2][d as usize % 2] = x;
                    }
                    return self.rhs.iter().all(|x| x.is_finite());
                }
                Err(_) if tau < resume => tau = resume,
                Err(_) => tau *= 4.0,
            }
        }
        false
    }

    /// Backtracking Armijo search along `self.dir` (slope = g . dir < 0); on success moves
    /// `pos` and returns the largest vertex displacement.
    fn line_search(
        &mut self,
        mesh: &Mesh,
        pos: &mut [Vec2],
        model: &VertexModel,
        e0: f64,
        slope: f64,
        max_step: f64,
    ) -> Option<f64> {
        let dir = &self.dir;
        let dmax = dir.iter().map(|v| v.norm()).fold(0.0, f64::max);
        if !(dmax > 0.0 && dmax.is_finite()) {
            return None;
        }
        let mut t = (max_step / dmax).min(1.0);
        // No edge shortens by more than half its length in one step: t |D_b - D_a| <= |d| / 2.
        for e in 0..mesh.edges.len() {
            let [a, b] = mesh.edges[e];
            let dd = (dir[b as usize] - dir[a as usize]).norm();
            if dd > 0.0 {
                t = t.min(0.5 * mesh.edge_vector(e, pos).norm() / dd);
            }
        }
        // The relative slack absorbs round-off of the energy near convergence.
        let slack = 1e-12 * e0.abs().max(1e-300);
        self.trial.resize(pos.len(), Vec2::zeros());
        for _ in 0..MAX_BACKTRACKS {
            for ((x, p), d) in self.trial.iter_mut().zip(pos.iter()).zip(dir) {
                *x = p + t * d;
            }
            self.geo.update(mesh, &self.trial);
            let e = model.energy_of(&self.geo);
            let positive = self.geo.area.iter().all(|&a| a > 0.0);
            if positive && e <= e0 + ARMIJO * t * slope + slack {
                pos.copy_from_slice(&self.trial);
                return Some(t * dmax);
            }
            t *= 0.5;
        }
        None
    }
}

/// The shifted Hessian as a linear solver for others (the implicit flow): H + shift I over
/// the free DOFs at `pos`, set up once and solved against many right-hand sides, by
/// conjugate gradients where the shift dominates H ([`Cg::accepts`]), else factorized.
impl Newton {
    /// Assemble H at `pos` and set up H + `shift` I (an absolute shift) for
    /// [`Newton::solve_shifted`]; false if that is not positive definite or not finite.
    /// [`Newton::prepare`] first.
    pub(super) fn set_up_shifted(
        &mut self,
        model: &VertexModel,
        mesh: &Mesh,
        pos: &[Vec2],
        shift: f64,
    ) -> bool {
        let s = self.structure.as_mut().expect("prepared");
        self.full.resize(s.pattern.nnz(), 0.0);
        s.pattern.assemble(model, mesh, pos, &mut self.full);
        s.reduced.gather(&self.full, &mut self.shifted);
        let n = s.reduced.free.len();
        if n == 0 || !self.shifted.iter().all(|x| x.is_finite()) {
            return false;
        }
        for &k in &s.reduced.diagonal {
            self.shifted[k as usize] += shift;
        }
        let r = &s.reduced;
        self.krylov = self
            .cg
            .accepts(&r.indptr, &r.indices, &r.diagonal, &self.shifted);
        if self.krylov {
            return true;
        }
        self.factorizations += 1;
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n, n, &r.indptr, None, &r.indices),
            &self.shifted,
        );
        self.factor_ok = s
            .symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut s.mem),
                Default::default(),
            )
            .is_ok();
        self.factor_ok
    }

    /// Whether the last set-up was a numeric factorization that succeeded (not conjugate
    /// gradients, not a failed factorization).
    pub(super) fn factorized(&self) -> bool {
        self.factor_ok && !self.krylov
    }

    /// Take the values of a factorization made elsewhere on the same pattern (a kept
    /// factor) as the system to solve with; false, changing nothing, if their length does not
    /// fit the prepared structure.
    pub(super) fn load_factor(&mut self, values: &[f64]) -> bool {
        let fits = self
            .structure
            .as_ref()
            .is_some_and(|s| s.symbolic.len_val() == values.len());
        if fits {
            self.factor.clear();
            self.factor.extend_from_slice(values);
            self.krylov = false;
            self.factor_ok = true;
        }
        fits
    }

    /// The values of the last successful factorization, if any (taken: the next set-up
    /// makes new ones).
    pub(super) fn take_factor(&mut self) -> Option<Vec<f64>> {
        std::mem::take(&mut self.factor_ok).then(|| std::mem::take(&mut self.factor))
    }

    /// Solve with the system of the last [`Newton::set_up_shifted`]: `out` = (H + shift I)^-1
    /// `rhs` on the free DOFs, 0 on the held ones; false if the solution is not finite (or
    /// conjugate gradients did not converge: the caller treats it as a failed step).
    pub(super) fn solve_shifted(&mut self, rhs: &[Vec2], out: &mut [Vec2]) -> bool {
        let s = self.structure.as_mut().expect("prepared");
        let n = s.reduced.free.len();
        self.rhs.clear();
        self.rhs.extend(
            s.reduced
                .free
                .dofs
                .iter()
                .map(|&d| rhs[d as usize / 2][d as usize % 2]),
        );
        let solved = if self.krylov {
            let r = &s.reduced;
            self.dir_dofs.resize(n, 0.0);
            let ok = self.cg.solve(
                &r.indptr,
                &r.indices,
                &self.shifted,
                &self.rhs,
                &mut self.dir_dofs,
            );
            std::mem::swap(&mut self.rhs, &mut self.dir_dofs);
            ok
        } else {
            let llt = LltRef::<u32, f64>::new(&s.symbolic, &self.factor);
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut self.rhs, n, 1),
                Par::Seq,
                MemStack::new(&mut s.mem),
            );
            true
        };
        out.iter_mut().for_each(|d| *d = Vec2::zeros());
        for (&d, &x) in s.reduced.free.dofs.iter().zip(&self.rhs) {
            out[d as usize / 2][d as usize % 2] = x;
        }
        solved && self.rhs.iter().all(|x| x.is_finite())
    }

    /// (numeric factorizations, conjugate-gradient products) spent.
    pub(super) fn linear_work(&self) -> (usize, usize) {
        (self.factorizations, self.cg.products)
    }
}

impl Drop for Newton {
    fn drop(&mut self) {
        if let Some(s) = self.structure.take() {
            CACHED.with(|c| *c.borrow_mut() = Some(s));
        }
    }
}

/// Forces below this (K_A A0^(3/2)) are at the round-off floor of a tissue's energy: a
/// stall there means tol asks for more than doubles hold.
const ROUND_OFF_FORCE: f64 = 1e-8;

/// Why Newton stalled: at round-off (raise tol), or, with forces far above it, a state whose
/// energy is not smooth where it stands (the shortest edge named: a zero-length edge makes
/// the edge's direction, and so its force, undefined).
fn stall_verdict(mesh: &Mesh, pos: &[Vec2], f: &[Vec2]) -> String {
    let residual = f.iter().map(|v| v.norm()).fold(0.0, f64::max);
    if residual <= ROUND_OFF_FORCE {
        return format!(
            "; Newton found no step that lowers the energy {MAX_STALLS} times in a row at max |F| = \
             {residual:.1e}: the residual is at round-off for this tissue (raise tol)"
        );
    }
    let (edge, length) = (0..mesh.edges.len())
        .map(|e| (e, mesh.edge_vector(e, pos).norm()))
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    format!(
        "; Newton found no step that lowers the energy {MAX_STALLS} times in a row at max |F| = \
         {residual:.1e}, far above round-off: the energy is not smooth where the tissue stands \
         (its shortest edge, from vertex {} to {}, has length {length:.1e}; an edge near zero length has no \
         direction); transform it (a T1, t1 on) or relax with FIRE",
        mesh.edges[edge][0],
        mesh.edges[edge][1]
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builders::hexagonal_patch;

    /// "At round-off" only where the forces are: a stall at max |F| = 4e-3 beside a short edge
    /// names the edge instead (it once said "round-off" there too).
    #[test]
    fn a_stall_says_round_off_only_at_round_off() {
        let t = hexagonal_patch(3, 3).unwrap();
        let mesh = t.mesh().clone();
        let mut pos = t.positions();
        let [a, b] = mesh.edges[4];
        pos[b as usize] = pos[a as usize] + Vec2::new(1e-12, 0.0);
        let small = vec![Vec2::new(1e-10, 0.0); pos.len()];
        let large = vec![Vec2::new(4e-3, 0.0); pos.len()];
        let quiet = stall_verdict(&mesh, &pos, &small);
        assert!(quiet.contains("at round-off"), "{quiet}");
        let loud = stall_verdict(&mesh, &pos, &large);
        assert!(
            !loud.contains("at round-off") && loud.contains("far above round-off"),
            "{loud}"
        );
        assert!(loud.contains(&format!("from vertex {a} to {b}")), "{loud}");
        assert!(loud.contains("1.0e-12"), "{loud}");
    }
}
