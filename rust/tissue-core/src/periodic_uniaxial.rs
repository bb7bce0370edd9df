//! A periodic box under uniaxial stress: the homogeneous constitutive test of Sec 4.1
//! (docs/periodic.md).
//!
//! The tissue tiles a periodic box L = (Lx, Ly). The load is the box length: Lx = lambda Lx0 is
//! imposed, and Ly is found so that the transverse load vanishes, s' = 0, which for a box is
//! sum_i a_i sigma_i,yy = 0 (the force conjugate to Ly at fixed scaled coordinates is
//! -sum_i a_i sigma_i,yy / Ly; see [`crate::stress`]). Ly is found by a safeguarded secant
//! iteration whose every iterate is a quasi-static [`Scene::solve`] at a fixed box, the
//! vertices following the box affinely. Transitions alternate with that iteration
//! ([`PeriodicUniaxial::stretch_to`]): short edges are transformed only in equilibrium states
//! with s' = 0. The scene measures every edge through the box (`Mesh::edge_vector`), so a
//! short edge is found whatever its image shift; the images are rebased before each solve only
//! to keep the stored positions near the box.
//!
//! Nominal stress (force per initial width, as in Eq 17): s = (sum_i a_i sigma_i,xx / Lx) / Ly0
//! with (Lx0, Ly0) the relaxed reference box; lateral stretch lambda' = Ly / Ly0.

use nalgebra::{Matrix2, Vector2};

use crate::error::{bad_param, CoreError, Result};
use crate::geometry::Vec2;
use crate::graph::{CellKey, Tissue, VertexKey};
use crate::scene::{self, Scene, T1Options};

/// Convergence of the box: |sum_i a_i sigma_i,yy| / (Lx Ly) below `stress_tol` (K_A A0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxOptions {
    pub stress_tol: f64,
    /// Most secant iterations (scene solves) per loading step.
    pub max_iter: usize,
    /// Largest relative change of a box length per iteration.
    pub max_rel_step: f64,
    /// Re-relax the box after every single T1 (the shortest short edge), instead of letting
    /// the scene run its whole cascade at a fixed box.
    pub one_t1_per_box: bool,
}

impl Default for BoxOptions {
    fn default() -> Self {
        Self {
            stress_tol: 1e-10,
            max_iter: 200,
            max_rel_step: 0.02,
            one_t1_per_box: false,
        }
    }
}

impl BoxOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.stress_tol.is_finite() && self.stress_tol > 0.0) {
            return bad_param(format!(
                "stress_tol must be finite and > 0, got {}",
                self.stress_tol
            ));
        }
        if self.max_iter == 0 {
            return bad_param("max_iter (box iterations per step) must be >= 1, got 0");
        }
        if !(self.max_rel_step > 0.0 && self.max_rel_step < 1.0) {
            return bad_param(format!(
                "max_rel_step must be in (0, 1), got {}",
                self.max_rel_step
            ));
        }
        Ok(())
    }
}

/// One equilibrium state of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxState {
    pub box_len: Vec2,
    /// sum_i a_i sigma_i (K_A A0^2).
    pub stress_sum: Matrix2<f64>,
    pub energy: f64,
    /// Transitions during this step (all solves).
    pub transitions: usize,
    /// Scene solves (box iterations) and relaxation iterations spent.
    pub solves: usize,
    pub iterations: usize,
}

/// The uniaxial periodic test: a scene (energy, T1 settings, event log) plus the relaxed
/// reference box and the secant state carried from step to step.
#[derive(Debug, Clone)]
pub struct PeriodicUniaxial {
    pub scene: Scene,
    /// The scene's copy for phase (A) of [`PeriodicUniaxial::stretch_to`]: T1s only for edges
    /// collapsing below collapse_fraction d_T. A separate scene, because a scene's edge monitor
    /// is only valid for its own threshold.
    collapse: Scene,
    pub opts: BoxOptions,
    /// Relaxed reference box (Lx0, Ly0): both box stresses zero.
    pub box0: Vec2,
    /// d(sum a sigma_yy)/dLy from the last step, the first secant slope of the next.
    slope: Option<f64>,
    /// (lambda, Ly) of the last two steps without transitions, for the predictor.
    history: Vec<(f64, f64)>,
    /// Solves and relaxation iterations spent in the current step's box iterations.
    solves: usize,
    iterations: usize,
    /// The cells of the tissue under test (a periodic tissue keeps all its cells for life),
    /// to refuse another tissue.
    cells: Vec<CellKey>,
}

impl PeriodicUniaxial {
    /// Relax `tissue` (periodic) and its box to the stress-free reference: Newton on (Lx, Ly)
    /// with a finite-difference Jacobian until |sum a sigma_xx|, |sum a sigma_yy| / (Lx Ly) <
    /// `stress_tol`.
    pub fn new(tissue: &mut Tissue, scene: Scene, opts: BoxOptions) -> Result<Self> {
        opts.validate()?;
        if tissue.periodic_box().is_none() {
            return bad_param("a periodic uniaxial test needs a periodic tissue");
        }
        let mut collapse = scene.clone();
        collapse.events.clear();
        collapse.t1 = scene.t1.map(|o| T1Options {
            d_t: o.collapse_fraction * o.d_t,
            collapse_fraction: 1.0,
            new_length_factor: o.new_length_factor / o.collapse_fraction,
            ..o
        });
        let mut me = Self {
            scene,
            collapse,
            opts,
            box0: Vec2::zeros(),
            slope: None,
            history: Vec::new(),
            solves: 0,
            iterations: 0,
            cells: tissue.cell_keys().collect(),
        };
        me.box0 = me.relax_reference(tissue)?;
        Ok(me)
    }

    /// Solve at the current box with the main scene, or with `collapse` the phase (A) one;
    /// returns (sum a sigma, transitions, iterations).
    fn solve_at(
        &mut self,
        tissue: &mut Tissue,
        collapse: bool,
        step: i64,
        lambda: f64,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<(Matrix2<f64>, usize, usize)> {
        let scene = if collapse {
            &mut self.collapse
        } else {
            &mut self.scene
        };
        // Keeps the stored positions near the box; the scene measures edges through it anyway.
        tissue.rebase_images();
        let rep = scene.solve(tissue, step, lambda, interrupt)?;
        let s = scene.model.stress_sum(tissue.mesh(), &tissue.positions());
        if collapse {
            self.scene.events.append(&mut self.collapse.events);
        }
        Ok((s, rep.transitions, rep.iterations))
    }

    fn relax_reference(&mut self, tissue: &mut Tissue) -> Result<Vec2> {
        let mut never = || false;
        let mut l = tissue.periodic_box().expect("periodic");
        for _ in 0..self.opts.max_iter {
            tissue.set_box(l, true)?;
            let (s, _, _) = self.solve_at(tissue, false, -1, 1.0, &mut never)?;
            let g = Vector2::new(s[(0, 0)], s[(1, 1)]);
            if g.abs().max() < self.opts.stress_tol * l.x * l.y {
                return Ok(l);
            }
            // Finite-difference Jacobian d(sum a sigma_xx, sum a sigma_yy)/d(Lx, Ly).
            let mut jac = Matrix2::zeros();
            for ax in 0..2 {
                let mut lp = l;
                let h = 1e-6 * l[ax];
                lp[ax] += h;
                tissue.set_box(lp, true)?;
                let (sp, _, _) = self.solve_at(tissue, false, -1, 1.0, &mut never)?;
                jac[(0, ax)] = (sp[(0, 0)] - g.x) / h;
                jac[(1, ax)] = (sp[(1, 1)] - g.y) / h;
                tissue.set_box(l, true)?;
            }
            let dl = jac
                .try_inverse()
                .map(|j| -(j * g))
                .ok_or_else(|| CoreError::Convergence {
                    residual: g.abs().max(),
                    tol: self.opts.stress_tol,
                    iterations: 0,
                    hint: ": singular box stiffness while relaxing the reference box".into(),
                })?;
            let cap = self.opts.max_rel_step;
            let dl = Vec2::new(
                dl.x.clamp(-cap * l.x, cap * l.x),
                dl.y.clamp(-cap * l.y, cap * l.y),
            );
            l += dl;
        }
        Err(CoreError::Convergence {
            residual: f64::NAN,
            tol: self.opts.stress_tol,
            iterations: self.opts.max_iter,
            hint: ": the reference box did not relax".into(),
        })
    }

    /// Impose Lx = `lambda` Lx0 and find Ly with sum a sigma_yy = 0, with T1s as the scene
    /// allows. `step` labels the scene's events.
    ///
    /// With T1s enabled the step alternates (docs/periodic.md): (A) relax the vertices and Ly
    /// at the current topology (only collapsing edges are transformed, as the scene does during
    /// a relaxation); (B) at that equilibrium, transform short edges: the
    /// scene's quasi-static solve at the fixed box (its T1 mode, cascade and collapse watch),
    /// or with [`BoxOptions::one_t1_per_box`] only the shortest short edge. Repeat until (B)
    /// finds nothing to do. So the first T1 happens in the first equilibrium state (s' = 0) with
    /// an edge below d_T, never in a trial box of the secant iteration.
    pub fn stretch_to(
        &mut self,
        tissue: &mut Tissue,
        lambda: f64,
        step: i64,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<BoxState> {
        self.check_tissue(tissue)?;
        if !(lambda.is_finite() && lambda > 0.0) {
            return bad_param(format!("the stretch must be finite and > 0, got {lambda}"));
        }
        let lx = lambda * self.box0.x;
        let cur = tissue.periodic_box().expect("periodic");
        // Predictor: linear in lambda through the last two steps without transitions.
        let mut ly = match self.history.as_slice() {
            [.., (l1, y1), (l2, y2)] if (l2 - l1).abs() > 0.0 => {
                y2 + (y2 - y1) * (lambda - l2) / (l2 - l1)
            }
            _ => cur.y,
        };
        if ly.is_nan() || ly <= 0.0 {
            ly = cur.y;
        }
        let t1 = self.scene.t1;
        let mut total = BoxState {
            box_len: Vec2::new(lx, ly),
            stress_sum: Matrix2::zeros(),
            energy: 0.0,
            transitions: 0,
            solves: 0,
            iterations: 0,
        };
        let mut rounds = 0usize;
        loop {
            // (A) box and vertices at the current topology. Only the scene's collapse rule acts:
            // an edge shrinking below collapse_fraction d_T during a relaxation is transformed
            // at once (new edge still new_length_factor d_T long); shorter-than-d_T edges that
            // settle above that wait for (B).
            let (l, s, collapsed) = self.converge_box(tissue, lx, ly, step, lambda, interrupt)?;
            ly = l;
            total.transitions += collapsed;
            total.box_len = Vec2::new(lx, ly);
            total.stress_sum = s;
            let Some(opts) = t1 else { break };
            // (B) transitions at that equilibrium.
            let done = if self.opts.one_t1_per_box {
                usize::from(self.shortest_t1(tissue, &opts, step, lambda)?)
            } else {
                let (_, tr, it) = self.solve_at(tissue, false, step, lambda, interrupt)?;
                total.iterations += it;
                total.solves += 1;
                tr
            };
            if done == 0 {
                break;
            }
            total.transitions += done;
            rounds += 1;
            if total.transitions > opts.max_per_solve || rounds > opts.max_per_solve {
                return Err(CoreError::Topology(format!(
                    "more than {} transitions in one loading step (stretch {lambda}): a runaway \
                     cascade or T1 flip-flop",
                    opts.max_per_solve
                )));
            }
        }
        total.solves += self.solves;
        total.iterations += self.iterations;
        (self.solves, self.iterations) = (0, 0);
        if total.transitions == 0 {
            self.history.push((lambda, ly));
            if self.history.len() > 2 {
                self.history.remove(0);
            }
        } else {
            self.history.clear();
        }
        total.energy = self.scene.energy(tissue);
        Ok(total)
    }

    /// `tissue` is the one this test was built on (or a copy of it): periodic, with the same
    /// cells, and the keys of the scene valid in it.
    pub fn check_tissue(&self, tissue: &Tissue) -> Result<()> {
        let same = tissue.periodic_box().is_some()
            && tissue.n_cells() == self.cells.len()
            && self.cells.iter().all(|&c| tissue.cells.contains_key(c));
        if !same {
            return Err(CoreError::InvalidTissue(format!(
                "this periodic uniaxial test was built on another tissue ({} cells, periodic); \
                 got one with {} cells{}",
                self.cells.len(),
                tissue.n_cells(),
                if tissue.periodic_box().is_some() {
                    ""
                } else {
                    ", not periodic"
                }
            )));
        }
        self.scene.check_keys(tissue)
    }

    /// Transform the shortest transformable edge below d_T (true periodic lengths) and log it;
    /// false if there is none.
    fn shortest_t1(
        &mut self,
        tissue: &mut Tissue,
        opts: &T1Options,
        step: i64,
        lambda: f64,
    ) -> Result<bool> {
        let cons = &self.scene.constraints;
        let held = |v: VertexKey| cons.get(v) != [false, false];
        let mesh = tissue.mesh();
        let pos = tissue.positions();
        let mut best: Option<(f64, usize)> = None;
        for e in 0..mesh.edges.len() {
            let l = mesh.edge_vector(e, &pos).norm();
            let shorter = match best {
                Some((b, _)) => l < b,
                None => true,
            };
            if l < opts.d_t
                && shorter
                && tissue.classify_edge(mesh.edge_halfedges[e], &held).is_ok()
            {
                best = Some((l, e));
            }
        }
        let Some((_, e)) = best else { return Ok(false) };
        let h = mesh.edge_halfedges[e];
        let vertices = [mesh.edges[e][0], mesh.edges[e][1]];
        let tr = tissue.transition(h, opts.new_length_factor * opts.d_t, &held)?;
        self.scene
            .events
            .push(scene::event(tissue.mesh(), vertices, &tr, step, lambda));
        Ok(true)
    }

    /// Secant iteration on Ly at Lx = `lx` from `ly`, each iterate a solve of the phase (A)
    /// scene at a fixed box; returns the converged Ly, sum a sigma there and the transitions.
    fn converge_box(
        &mut self,
        tissue: &mut Tissue,
        lx: f64,
        mut ly: f64,
        step: i64,
        lambda: f64,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<(f64, Matrix2<f64>, usize)> {
        let mut prev: Option<(f64, f64)> = None; // (Ly, g) of the last solve, no transitions since
        let mut slope = self.slope;
        let mut transitions = 0;
        for _ in 0..self.opts.max_iter {
            tissue.set_box(Vec2::new(lx, ly), true)?;
            let (s, tr, iters) = self.solve_at(tissue, true, step, lambda, interrupt)?;
            self.solves += 1;
            self.iterations += iters;
            transitions += tr;
            let g = s[(1, 1)];
            if g.abs() < self.opts.stress_tol * lx * ly {
                self.slope = slope;
                return Ok((ly, s, transitions));
            }
            if tr > 0 {
                prev = None; // the residual jumped: the old point is on another branch
            }
            if let Some((ly0, g0)) = prev {
                let k = (g - g0) / (ly - ly0);
                if k.is_finite() && k > 0.0 {
                    slope = Some(k);
                }
            }
            let dly = match slope {
                Some(k) => -g / k,
                None => -g.signum() * 1e-4 * ly, // a small probe to get the first secant
            };
            let cap = self.opts.max_rel_step * ly;
            prev = Some((ly, g));
            ly += dly.clamp(-cap, cap);
        }
        Err(CoreError::Convergence {
            residual: f64::NAN,
            tol: self.opts.stress_tol,
            iterations: self.opts.max_iter,
            hint: format!(": the box width did not converge at stretch {lambda}"),
        })
    }
}
