//! A scene: what one simulation needs of a tissue — the energy, constraints, named
//! vertex groups (grips), T1 transitions if enabled, and the event log. The engine composes
//! only what the scene asks for: no transition checks unless `t1` is set, no stresses unless a
//! caller asks for them.
//!
//! `solve` is the quasi-static step: relax, find edges shorter than d_T, transform them,
//! relax again, until no edge that can be transformed is short and forces are converged.

use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};

use crate::constraints::Constraints;
use crate::energy::{CellGeometry, VertexModel};
use crate::error::{bad_param, CoreError, Result};
use crate::geometry::Vec2;
use crate::graph::{HalfEdgeKey, Tissue, VertexKey};
use crate::solvers::{relax_positions, EdgeWatch, RelaxOptions};
use crate::topology::{Refusal, Transition, TransitionKind};

/// How the short edges found after one relaxation are transformed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum T1Mode {
    /// The shortest transformable edge only, then relax again (docs/topology.md: the default).
    Sequential,
    /// Every short edge at once, shortest first, skipping edges that share a cell with one
    /// already transformed in this batch; then relax.
    Simultaneous,
}

impl T1Mode {
    /// The name [`T1Mode::from_name`] takes.
    pub fn name(self) -> &'static str {
        match self {
            T1Mode::Sequential => "sequential",
            T1Mode::Simultaneous => "simultaneous",
        }
    }

    /// "sequential" or "simultaneous".
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "sequential" => Ok(T1Mode::Sequential),
            "simultaneous" => Ok(T1Mode::Simultaneous),
            other => bad_param(format!(
                "the T1 mode must be 'sequential' or 'simultaneous', got {other:?}"
            )),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct T1Options {
    /// Threshold edge length d_T (the paper's 0.1).
    pub d_t: f64,
    /// The new edge's length as a multiple of d_T (> 1 so the new edge is not short itself).
    pub new_length_factor: f64,
    pub mode: T1Mode,
    /// Guard against runaway cascades and flip-flop: at most this many transitions per solve.
    pub max_per_solve: usize,
    /// An edge that shrinks below `collapse_fraction * d_t` *during* a relaxation is
    /// transformed at once: under positive line tension it would otherwise collapse to zero
    /// length and the relaxation would never converge. Edges that settle between that and d_T
    /// are transformed at equilibrium (docs/topology.md).
    pub collapse_fraction: f64,
}

impl Default for T1Options {
    fn default() -> Self {
        Self {
            d_t: 0.1,
            new_length_factor: 1.5,
            mode: T1Mode::Sequential,
            max_per_solve: 10_000,
            collapse_fraction: 0.5,
        }
    }
}

impl T1Options {
    pub fn validate(&self) -> Result<()> {
        if !(self.d_t.is_finite() && self.d_t > 0.0) {
            return bad_param(format!("d_t must be finite and > 0, got {}", self.d_t));
        }
        if !(self.collapse_fraction > 0.0 && self.collapse_fraction <= 1.0) {
            return bad_param(format!(
                "collapse_fraction must be in (0, 1], got {}",
                self.collapse_fraction
            ));
        }
        if !(self.new_length_factor.is_finite() && self.new_length_factor > 1.0) {
            return bad_param(format!(
                "new_length_factor must be > 1 (the new edge must be longer than d_t), got {}",
                self.new_length_factor
            ));
        }
        Ok(())
    }
}

/// How the scene transforms an edge ([`Scene::plan`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    /// [`Tissue::transition`], with the constraints' vertices held.
    Plain,
    /// [`Tissue::grip_transition`]: both ends slide on one grip line, `axis` held.
    Grip { axis: usize },
    /// [`Tissue::grip_join`]: `gripped` slides on a grip line (`axis` held), the other end is free.
    GripJoin { axis: usize, gripped: VertexKey },
    /// The edge ends at the four-fold vertex `v`, which is split first (the better of its two
    /// splits, [`Scene::fourfold_pull`]), so the edge becomes one between two three-fold ends.
    Resolve { v: VertexKey },
}

/// One logged transition, in the dense indices of the moment it happened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// The caller's labels of the loading step: its number and the load (e.g. the stretch).
    pub step: i64,
    pub load: f64,
    pub kind: TransitionKind,
    pub vertices: [u32; 2],
    /// [C1, C2, C3, C4] as dense cell indices, -1 for the outside.
    pub cells: [i64; 4],
    pub position: Vec2,
    pub length: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveReport {
    /// Solver iterations summed over the relaxations.
    pub iterations: usize,
    pub relaxations: usize,
    pub residual: f64,
    pub transitions: usize,
    /// Short edges left alone (triangles, clamped ends), at the end of the solve.
    pub refused: usize,
}

/// Skips the edge scan when no edge can have crossed d_T since the last one: an edge shrinks
/// by at most twice the largest vertex displacement.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct EdgeMonitor {
    anchor: Vec<Vec2>,
    slack: f64,
}

impl EdgeMonitor {
    fn can_skip(&self, pos: &[Vec2]) -> bool {
        if self.anchor.len() != pos.len() {
            return false;
        }
        let max_disp = self
            .anchor
            .iter()
            .zip(pos)
            .map(|(a, p)| (p - a).norm_squared())
            .fold(0.0, f64::max)
            .sqrt();
        2.0 * max_disp < self.slack
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scene {
    pub model: VertexModel,
    pub constraints: Constraints,
    pub relax: RelaxOptions,
    pub t1: Option<T1Options>,
    pub events: Vec<Event>,
    groups: BTreeMap<String, Vec<VertexKey>>,
    monitor: EdgeMonitor,
    /// This solve's bookkeeping for four-fold vertices (docs/topology.md): the vertex pairs
    /// already given a T1, and the vertices already resolved; both emptied at each solve.
    #[serde(skip)]
    flipped: HashMap<(VertexKey, VertexKey), u32>,
    #[serde(skip)]
    resolved: HashSet<VertexKey>,
}

/// A four-fold vertex resolves when its pull exceeds the new edge's line tension by more than
/// this (K_A A0^(3/2)): well above round-off, far below any force that moves a vertex.
const RESOLVE_MARGIN: f64 = 1e-9;

/// The T1 of a vertex pair that had this many already in one solve shrinks its edge to a
/// four-fold vertex instead: a pair flipped A -> B -> A and shrinking again is a flip-flop
/// (both topologies collapse the edge); fewer repeats are ordinary cascades (docs/topology.md).
const FLIPS_BEFORE_FOURFOLD: u32 = 2;

/// The unordered pair of vertex keys.
fn pair(a: VertexKey, b: VertexKey) -> (VertexKey, VertexKey) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

impl Scene {
    /// A scene for one tissue: groups and constraints refer to that tissue's vertices, so every
    /// method must be given the same tissue.
    pub fn new(model: VertexModel, relax: RelaxOptions, t1: Option<T1Options>) -> Result<Self> {
        relax.validate()?;
        if let Some(t) = &t1 {
            t.validate()?;
        }
        Ok(Self {
            model,
            constraints: Constraints::new(),
            relax,
            t1,
            events: Vec::new(),
            groups: BTreeMap::new(),
            monitor: EdgeMonitor::default(),
            flipped: HashMap::new(),
            resolved: HashSet::new(),
        })
    }

    /// Every vertex key the scene holds (groups, constraints) belongs to `tissue`.
    pub fn check_keys(&self, tissue: &Tissue) -> Result<()> {
        for (name, keys) in &self.groups {
            if let Some(k) = keys.iter().find(|&&k| !tissue.vertices.contains_key(k)) {
                return Err(CoreError::InvalidTissue(format!(
                    "group {name:?} refers to vertex {k:?}, which this tissue does not have"
                )));
            }
        }
        if let Some(k) = self
            .constraints
            .keys()
            .find(|&k| !tissue.vertices.contains_key(k))
        {
            return Err(CoreError::InvalidTissue(format!(
                "a constraint refers to vertex {k:?}, which this tissue does not have"
            )));
        }
        Ok(())
    }

    /// Name a set of vertices (dense indices of the current mesh), e.g. a grip.
    pub fn set_group(&mut self, tissue: &Tissue, name: &str, vertices: &[usize]) -> Result<()> {
        let keys = &tissue.mesh().vertex_keys;
        let mut out = Vec::with_capacity(vertices.len());
        for &v in vertices {
            match keys.get(v) {
                Some(&k) => out.push(k),
                None => {
                    return bad_param(format!(
                        "group {name:?}: vertex {v} out of range ({} vertices)",
                        keys.len()
                    ))
                }
            }
        }
        self.groups.insert(name.to_string(), out);
        Ok(())
    }

    fn group(&self, name: &str) -> Result<&[VertexKey]> {
        self.groups
            .get(name)
            .map(|g| g.as_slice())
            .ok_or_else(|| CoreError::InvalidParameter(format!("no vertex group named {name:?}")))
    }

    /// Group members as dense indices of the current mesh.
    pub fn group_indices(&self, tissue: &Tissue, name: &str) -> Result<Vec<usize>> {
        let idx = &tissue.mesh().vertex_index;
        Ok(self.group(name)?.iter().map(|&k| idx[k] as usize).collect())
    }

    /// Hold (or release) a group's coordinates.
    pub fn fix_group(&mut self, name: &str, x: bool, y: bool) -> Result<()> {
        let keys = self.group(name)?.to_vec();
        for k in keys {
            self.constraints.fix(k, x, y);
        }
        Ok(())
    }

    /// Rigidly translate a group (the displacement-controlled load).
    pub fn move_group(&self, tissue: &mut Tissue, name: &str, d: Vec2) -> Result<()> {
        for &k in self.group(name)? {
            let p = tissue.vertex(k).pos;
            tissue.set_position(k, p + d);
        }
        Ok(())
    }

    /// Force the surroundings exert on a group to hold it in place: sum of -F over its
    /// vertices (F the internal vertex force). Zero for a group that carries no load.
    pub fn group_reaction(&self, tissue: &Tissue, name: &str) -> Result<Vec2> {
        let f = self.forces(tissue);
        let idx = &tissue.mesh().vertex_index;
        Ok(self.group(name)?.iter().map(|&k| -f[idx[k] as usize]).sum())
    }

    /// Whether two groups still lie in one connected piece of tissue.
    pub fn groups_connected(&self, tissue: &Tissue, a: &str, b: &str) -> Result<bool> {
        let (ga, gb) = (
            self.group_indices(tissue, a)?,
            self.group_indices(tissue, b)?,
        );
        let comp = tissue.components();
        let ca: HashSet<usize> = ga.iter().map(|&v| comp[v]).collect();
        Ok(gb.iter().any(|&v| ca.contains(&comp[v])))
    }

    pub fn forces(&self, tissue: &Tissue) -> Vec<Vec2> {
        let mut f = vec![Vec2::zeros(); tissue.n_vertices()];
        self.model.forces(
            tissue.mesh(),
            &tissue.positions(),
            &mut CellGeometry::default(),
            &mut f,
        );
        f
    }

    pub fn energy(&self, tissue: &Tissue) -> f64 {
        self.model.energy(tissue.mesh(), &tissue.positions())
    }

    /// Relax to equilibrium with transitions (if enabled) until nothing changes, then check
    /// that the equilibrium is still a planar tissue ([`CoreError::Folded`] if not; about
    /// 1 us per cell, a no-op for a periodic tissue).
    /// `step` and `load` only label the events logged on the way (e.g. the loading step
    /// and the stretch of a tensile test). A tissue without the scene's vertex keys (groups,
    /// constraints) is refused.
    pub fn solve(
        &mut self,
        tissue: &mut Tissue,
        step: i64,
        load: f64,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<SolveReport> {
        self.check_keys(tissue)?;
        let rep = self.relax_with_transitions(tissue, step, load, interrupt)?;
        tissue
            .check_planar()
            .map_err(|e| CoreError::Folded(e.to_string()))?;
        Ok(rep)
    }

    fn relax_with_transitions(
        &mut self,
        tissue: &mut Tissue,
        step: i64,
        load: f64,
        interrupt: &mut dyn FnMut() -> bool,
    ) -> Result<SolveReport> {
        let mut rep = SolveReport::default();
        self.relax.validate()?;
        self.flipped.clear();
        self.resolved.clear();
        loop {
            let watch = self
                .t1
                .map(|o| self.watch_list(tissue, o.collapse_fraction * o.d_t));
            let mut pos = tissue.positions();
            let r = relax_positions(
                tissue.mesh(),
                &mut pos,
                &self.model,
                &self.constraints,
                &self.relax,
                watch.as_ref(),
                interrupt,
            );
            tissue.set_positions(&pos);
            let r = r?;
            rep.iterations += r.iterations;
            rep.relaxations += 1;
            rep.residual = r.residual;
            let Some(opts) = self.t1 else { return Ok(rep) };
            if r.collapsed_edge.is_some() {
                self.monitor = EdgeMonitor::default();
            }
            let (mut done, refused) = self.transform_short_edges(tissue, &opts, step, load)?;
            rep.refused = refused;
            if done == 0 && r.collapsed_edge.is_none() {
                // At equilibrium: split the four-fold vertices that are pulled apart.
                done = self.resolve_fourfold(tissue, &opts, step, load)?;
            }
            if done == 0 {
                if r.collapsed_edge.is_some() {
                    return Err(CoreError::Topology(
                        "internal: a watched edge collapsed but no transition was possible".into(),
                    ));
                }
                return Ok(rep);
            }
            rep.transitions += done;
            if rep.transitions > opts.max_per_solve {
                return Err(CoreError::Topology(format!(
                    "more than {} transitions in one loading step (step {step}): a runaway \
                     cascade or T1 flip-flop; lower the load step or raise new_length_factor",
                    opts.max_per_solve
                )));
            }
        }
    }

    /// The edges a transition could be applied to (not refused), to watch for collapse.
    fn watch_list(&self, tissue: &Tissue, threshold: f64) -> EdgeWatch {
        let mesh = tissue.mesh();
        let edges = (0..mesh.edges.len() as u32)
            .filter(|&e| self.plan(tissue, mesh.edge_halfedges[e as usize]).is_ok())
            .collect();
        EdgeWatch { edges, threshold }
    }

    /// What a transition of the edge of `h` would be, or why there is none: a grip transition
    /// if both ends slide on one grip line, else the ordinary one.
    fn plan(&self, tissue: &Tissue, h: HalfEdgeKey) -> std::result::Result<Plan, Refusal> {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        if let Some(axis) = self.grip_line(a, b) {
            return tissue.classify_grip_edge(h).map(|_| Plan::Grip { axis });
        }
        if let Some((axis, gripped)) = self.grip_end(a, b) {
            return tissue
                .classify_grip_join(h, gripped)
                .map(|_| Plan::GripJoin { axis, gripped });
        }
        let cons = &self.constraints;
        let held = |v: VertexKey| cons.get(v) != [false, false];
        match tissue.classify_edge(h, &held) {
            Ok(_) => Ok(Plan::Plain),
            // Resolved once in this solve, it stays four-fold (its edges refused) until the next:
            // a split that collapses again would otherwise cycle to the transition cap.
            Err(Refusal::Degree(v, 4))
                if tissue.periodic_box.is_none()
                    && !held(a)
                    && !held(b)
                    && !self.resolved.contains(&v) =>
            {
                Ok(Plan::Resolve { v })
            }
            Err(r) => Err(r),
        }
    }

    /// The held axis if `a` and `b` both slide on one grip line: held in the same single
    /// coordinate and members of the same groups (so two grips are never joined).
    fn grip_line(&self, a: VertexKey, b: VertexKey) -> Option<usize> {
        let axis = match self.constraints.get(a) {
            [true, false] => 0,
            [false, true] => 1,
            _ => return None,
        };
        let same_groups = self
            .groups
            .values()
            .all(|g| g.contains(&a) == g.contains(&b));
        (self.constraints.get(b) == self.constraints.get(a) && same_groups).then_some(axis)
    }

    /// (held axis, gripped end) if one end slides on a grip line (held in one coordinate only,
    /// a member of some group) and the other is free: an edge from the grip face inwards.
    fn grip_end(&self, a: VertexKey, b: VertexKey) -> Option<(usize, VertexKey)> {
        let sliding = |v: VertexKey| match self.constraints.get(v) {
            [true, false] => Some(0),
            [false, true] => Some(1),
            _ => None,
        };
        let free = |v: VertexKey| self.constraints.get(v) == [false, false];
        let grouped = |v: VertexKey| self.groups.values().any(|g| g.contains(&v));
        [(a, b), (b, a)].into_iter().find_map(|(g, o)| {
            sliding(g)
                .filter(|_| free(o) && grouped(g))
                .map(|axis| (axis, g))
        })
    }

    /// A vertex that joins the grip of `gripped` (the free end of a grip join): held as it is
    /// and a member of its groups, so a grip is always exactly the vertices on its line.
    fn join(&mut self, v: VertexKey, gripped: VertexKey) {
        let [x, y] = self.constraints.get(gripped);
        self.constraints.fix(v, x, y);
        for g in self.groups.values_mut() {
            if g.contains(&gripped) && !g.contains(&v) {
                g.push(v);
            }
        }
    }

    /// A vertex that left its grip (removed by a merge, or released inside the tissue by a
    /// grip T1): no constraint holds it and no group counts it, so a grip is always exactly
    /// the vertices on its line.
    fn release(&mut self, v: VertexKey) {
        self.constraints.fix(v, false, false);
        for g in self.groups.values_mut() {
            g.retain(|&k| k != v);
        }
    }

    /// Whether the grip transition of the edge of `h` (a grip T1 or a grip join) would be the
    /// [`FLIPS_BEFORE_FOURFOLD`]-th of its vertex pair in this solve, between two three-fold
    /// ends (a merge of a degree-2 corner never flip-flops).
    fn grip_flip_flop(&self, tissue: &Tissue, h: HalfEdgeKey) -> bool {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        tissue.degree(a) == 3 && tissue.degree(b) == 3 && self.repeated(tissue, h)
    }

    /// Whether the vertex pair of the edge of `h` had [`FLIPS_BEFORE_FOURFOLD`] transitions
    /// already in this solve.
    fn repeated(&self, tissue: &Tissue, h: HalfEdgeKey) -> bool {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        self.flipped
            .get(&pair(a, b))
            .is_some_and(|&n| n >= FLIPS_BEFORE_FOURFOLD)
    }

    /// Count a transition of the vertex pair of the edge of `h` (before it is made).
    fn count_flip(&mut self, tissue: &Tissue, h: HalfEdgeKey) {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        *self.flipped.entry(pair(a, b)).or_default() += 1;
    }

    /// Shrink a grip edge (a face edge, or one from the face inwards) to a four-fold vertex
    /// kept on the grip line: the gripped end is kept (for a face edge either is), at the
    /// old midpoint with its held coordinate on the line; the other end leaves the scene.
    fn collapse_on_grip(
        &mut self,
        tissue: &mut Tissue,
        h: HalfEdgeKey,
        axis: usize,
    ) -> Result<Transition> {
        let t = tissue.halfedge(h).twin;
        let a = tissue.halfedge(h).origin;
        let h = if self.constraints.get(a) == [false, false] {
            t
        } else {
            h
        };
        let keep = tissue.halfedge(h).origin;
        let line = tissue.vertex(keep).pos[axis];
        let tr = tissue.collapse_edge(h)?;
        let mut p = tissue.vertex(keep).pos;
        p[axis] = line;
        tissue.set_position(keep, p);
        self.release(tr.vertices[1]);
        Ok(tr)
    }

    /// Whether the edge of `h` would be a bulk T1 of a vertex pair that had
    /// [`FLIPS_BEFORE_FOURFOLD`] already in this solve, on a tissue with a free boundary (a
    /// periodic tissue keeps the plain rule). Only in the bulk: at a four-fold boundary vertex
    /// nothing in the energy keeps the outside's angle open, and the two boundary cells beside
    /// it swing into each other (measured: docs/topology.md).
    fn undone_before(&self, tissue: &Tissue, h: HalfEdgeKey) -> bool {
        tissue.periodic_box.is_none()
            && self.repeated(tissue, h)
            && tissue.classify_edge(h, &|_| false) == Ok(TransitionKind::Bulk)
    }

    /// How the four-fold vertex `v` would resolve: for each of its two splits, the pull
    /// q = (F_a - F_b) / 2 on the two new vertices placed together at `v` (the new edge, of
    /// zero length, adds no force) against the new edge's line tension Lambda = T_C3 + T_C4
    /// (T = kappa (p - chi), the outside 0). To first order in the split s, the energy changes by
    /// Lambda |s| - q.s, so the split lowers it iff |q| > Lambda, fastest along q.
    /// Returns (split index, unit direction, |q| - Lambda) of the better split.
    fn fourfold_pull(&self, tissue: &Tissue, v: VertexKey) -> Option<(usize, Vec2, f64)> {
        let p = tissue.vertex(v).pos;
        let mut best: Option<(usize, Vec2, f64)> = None;
        for i in 0..2 {
            let mut trial = tissue.clone();
            let (tr, b) = trial.split_fourfold(v, i, p, p).ok()?;
            let mesh = trial.mesh();
            let mut geo = CellGeometry::default();
            let mut f = vec![Vec2::zeros(); mesh.n_vertices()];
            self.model
                .forces(mesh, &trial.positions(), &mut geo, &mut f);
            let q = 0.5 * (f[mesh.vertex_index[v] as usize] - f[mesh.vertex_index[b] as usize]);
            let lambda: f64 = [tr.cells[2], tr.cells[3]]
                .into_iter()
                .flatten()
                .map(|c| {
                    self.model.kappa * (geo.perimeter[mesh.cell_index[c] as usize] - self.model.chi)
                })
                .sum();
            let margin = q.norm() - lambda;
            if best.is_none_or(|(_, _, m)| margin > m) {
                best = Some((
                    i,
                    q.try_normalize(0.0).unwrap_or_else(|| Vec2::new(1.0, 0.0)),
                    margin,
                ));
            }
        }
        best
    }

    /// Split every four-fold vertex whose pull beats its line tension ([`Scene::fourfold_pull`])
    /// along the pull, into an edge of the T1's new length; each vertex at most once per
    /// solve (a split that collapses again stays four-fold until the next solve). Returns
    /// the number of splits.
    fn resolve_fourfold(
        &mut self,
        tissue: &mut Tissue,
        opts: &T1Options,
        step: i64,
        load: f64,
    ) -> Result<usize> {
        if tissue.periodic_box.is_some() {
            return Ok(0);
        }
        let mesh = tissue.mesh();
        let fourfold: Vec<VertexKey> = (0..mesh.n_vertices())
            .filter(|&i| mesh.vertex_edge_list(i).len() == 4)
            .map(|i| mesh.vertex_keys[i])
            .filter(|&v| !self.resolved.contains(&v) && self.constraints.get(v) == [false, false])
            .collect();
        let mut done = 0;
        for v in fourfold {
            let Some((i, u, margin)) = self.fourfold_pull(tissue, v) else {
                continue;
            };
            if margin <= RESOLVE_MARGIN {
                continue;
            }
            self.split(tissue, v, (i, u), opts, (step, load))?;
            done += 1;
        }
        Ok(done)
    }

    /// Split the four-fold vertex `v` by its split `i` along `u` (from [`Scene::fourfold_pull`])
    /// into an edge of the T1's new length about its position, and log it with the caller's
    /// (step, load); returns the transition.
    fn split(
        &mut self,
        tissue: &mut Tissue,
        v: VertexKey,
        (i, u): (usize, Vec2),
        opts: &T1Options,
        (step, load): (i64, f64),
    ) -> Result<Transition> {
        let p = tissue.vertex(v).pos;
        let half = 0.5 * opts.new_length_factor * opts.d_t * u;
        let (tr, b) = tissue.split_fourfold(v, i, p + half, p - half)?;
        self.resolved.extend([v, b]);
        // Collapsing again in this solve, the new edge becomes four-fold at once.
        self.flipped.insert(pair(v, b), FLIPS_BEFORE_FOURFOLD);
        self.monitor = EdgeMonitor::default();
        let mesh = tissue.mesh();
        let vertices = [mesh.vertex_index[v], mesh.vertex_index[b]];
        self.events.push(event(mesh, vertices, &tr, step, load));
        Ok(tr)
    }

    /// Short edges (< d_T) as (length, edge index), shortest first; ties by index.
    pub fn short_edges(tissue: &Tissue, d_t: f64) -> Vec<(f64, usize)> {
        let mesh = tissue.mesh();
        let pos = tissue.positions();
        let mut out: Vec<(f64, usize)> = (0..mesh.edges.len())
            .filter_map(|e| {
                let l = mesh.edge_vector(e, &pos).norm(); // through the box if periodic
                (l < d_t).then_some((l, e))
            })
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }

    /// One batch of transitions; returns (done, refused).
    fn transform_short_edges(
        &mut self,
        tissue: &mut Tissue,
        opts: &T1Options,
        step: i64,
        load: f64,
    ) -> Result<(usize, usize)> {
        let pos = tissue.positions();
        if self.monitor.can_skip(&pos) {
            return Ok((0, 0));
        }
        let short = Self::short_edges(tissue, opts.d_t);
        if short.is_empty() {
            let mesh = tissue.mesh();
            let min_len = (0..mesh.edges.len())
                .map(|e| mesh.edge_vector(e, &pos).norm())
                .fold(f64::INFINITY, f64::min);
            self.monitor = EdgeMonitor {
                anchor: pos,
                slack: min_len - opts.d_t,
            };
            return Ok((0, 0));
        }
        self.monitor = EdgeMonitor::default();
        let hkeys: Vec<_> = short
            .iter()
            .map(|&(_, e)| tissue.mesh().edge_halfedges[e])
            .collect();
        let (mut done, mut refused) = (0, 0);
        let mut touched = HashSet::new();
        for h in hkeys {
            if !tissue.halfedges.contains_key(h) {
                continue; // removed by an earlier transition of this batch
            }
            let Ok(plan) = self.plan(tissue, h) else {
                refused += 1;
                continue;
            };
            let faces = tissue.faces_around_edge(h);
            if opts.mode == T1Mode::Simultaneous
                && faces.iter().flatten().any(|c| touched.contains(c))
            {
                continue;
            }
            let vertices = {
                let (mesh, he) = (tissue.mesh(), tissue.halfedge(h));
                [
                    mesh.vertex_index[he.origin],
                    mesh.vertex_index[tissue.dest(h)],
                ]
            };
            let new_length = opts.new_length_factor * opts.d_t;
            let tr = match plan {
                Plan::Plain if self.undone_before(tissue, h) => {
                    // Its T1 was undone once already in this solve: both topologies shrink
                    // the edge, so their common limit, a four-fold vertex, is the equilibrium.
                    let tr = tissue.collapse_edge(h)?;
                    self.release(tr.vertices[1]);
                    tr
                }
                Plan::Plain => {
                    self.count_flip(tissue, h);
                    let cons = &self.constraints;
                    let held = |v: VertexKey| cons.get(v) != [false, false];
                    let tr = tissue.transition(h, new_length, &held)?;
                    // A merge removes a vertex: no group may keep it.
                    for v in tr.vertices {
                        if !tissue.vertices.contains_key(v) {
                            self.release(v);
                        }
                    }
                    tr
                }
                Plan::Grip { axis } | Plan::GripJoin { axis, .. }
                    if self.grip_flip_flop(tissue, h) =>
                {
                    // A grip T1 and a grip join undoing each other: both topologies shrink the
                    // edge, so it becomes one four-fold vertex, held on the grip line.
                    self.collapse_on_grip(tissue, h, axis)?
                }
                Plan::Grip { axis } => {
                    if tissue.classify_grip_edge(h) == Ok(TransitionKind::GripT1) {
                        self.count_flip(tissue, h);
                    }
                    let (tr, released) = tissue.grip_transition(h, axis, new_length)?;
                    self.release(released);
                    tr
                }
                Plan::Resolve { v } => {
                    let Some((i, u, _)) = self.fourfold_pull(tissue, v) else {
                        refused += 1;
                        continue;
                    };
                    let tr = self.split(tissue, v, (i, u), opts, (step, load))?;
                    touched.extend(tr.cells.into_iter().flatten()); // all four faces around v
                    done += 1;
                    if opts.mode == T1Mode::Sequential {
                        break;
                    }
                    continue;
                }
                Plan::GripJoin { axis, gripped } => {
                    self.count_flip(tissue, h);
                    let (tr, joining) = tissue.grip_join(h, gripped, axis, new_length)?;
                    self.join(joining, gripped);
                    tr
                }
            };
            self.events
                .push(event(tissue.mesh(), vertices, &tr, step, load));
            touched.extend(faces.into_iter().flatten());
            done += 1;
            if opts.mode == T1Mode::Sequential {
                break;
            }
        }
        Ok((done, refused))
    }
}

/// The log entry of transition `tr` of the edge `vertices`, in the dense indices of `mesh` (the
/// mesh after the transition).
pub(crate) fn event(
    mesh: &crate::mesh::Mesh,
    vertices: [u32; 2],
    tr: &Transition,
    step: i64,
    load: f64,
) -> Event {
    let cell = |c: Option<crate::graph::CellKey>| c.map_or(-1, |c| mesh.cell_index[c] as i64);
    Event {
        step,
        load,
        kind: tr.kind,
        vertices,
        cells: [
            cell(tr.cells[0]),
            cell(tr.cells[1]),
            cell(tr.cells[2]),
            cell(tr.cells[3]),
        ],
        position: tr.position,
        length: tr.length,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 x 2 grid of unequal quadrilaterals: a four-fold vertex (index 4) with no symmetry.
    fn cross() -> Tissue {
        let jitter = [0.0, 0.07, -0.04, 0.05, 0.0, -0.06, 0.03, -0.02, 0.08];
        let pts: Vec<Vec2> = (0..9)
            .map(|i| {
                let (x, y) = ((i % 3) as f64, (i / 3) as f64);
                Vec2::new(x * 1.1 + jitter[i], y * 0.95 - 0.6 * jitter[(i + 4) % 9])
            })
            .collect();
        let cells: Vec<Vec<i64>> = (0..2)
            .flat_map(|y| (0..2).map(move |x| 3 * y + x))
            .map(|c| vec![c, c + 1, c + 4, c + 3])
            .collect();
        Tissue::from_polygons(&pts, &cells).unwrap()
    }

    #[test]
    fn the_fourfold_pull_is_the_energy_slope_of_its_split() {
        // Splitting by eps along the chosen direction changes the energy by -margin eps to
        // first order (Lambda |s| - q.s with s = eps u, u along q): a central difference of
        // the energy against the analytic pull and line tension.
        let t = cross();
        let v = t.mesh().vertex_keys[4];
        assert_eq!(t.degree(v), 4);
        let scene = Scene::new(
            VertexModel::new(0.16, 3.5).unwrap(),
            RelaxOptions::default(),
            None,
        )
        .unwrap();
        let (i, u, margin) = scene.fourfold_pull(&t, v).unwrap();
        let e0 = scene.energy(&t);
        let p = t.vertex(v).pos;
        let slope = |eps: f64| {
            let mut s = t.clone();
            s.split_fourfold(v, i, p + 0.5 * eps * u, p - 0.5 * eps * u)
                .unwrap();
            (scene.energy(&s) - e0) / eps
        };
        // One-sided: the |s| term has a kink at 0. Richardson on the O(eps) remainder.
        let (d1, d2) = (slope(1e-5), slope(2e-5));
        let d0 = 2.0 * d1 - d2;
        assert!(
            (d0 + margin).abs() < 1e-6 * (1.0 + margin.abs()),
            "slope {d0} vs -margin {}",
            -margin
        );
        // The other direction along the same split costs energy at rate margin + 2 |q|... at
        // least it does not lower it faster.
        let mut s = t.clone();
        s.split_fourfold(v, i, p - 0.5e-5 * u, p + 0.5e-5 * u)
            .unwrap();
        assert!((scene.energy(&s) - e0) / 1e-5 > d0);
    }

    #[test]
    fn a_split_and_its_collapse_are_inverse() {
        // Either split of the four-fold vertex leaves a valid tissue of three-fold vertices;
        // collapsing its new edge gives back one four-fold vertex with the same cell loops.
        let t = cross();
        let v = t.mesh().vertex_keys[4];
        // Each cell's loop from its lowest vertex (the loop may start elsewhere after the surgery).
        let loops = |t: &Tissue| -> Vec<Vec<u32>> {
            let m = t.mesh();
            (0..m.n_cells())
                .map(|c| {
                    let mut l = m.cell_vertices
                        [m.cell_offsets[c] as usize..m.cell_offsets[c + 1] as usize]
                        .to_vec();
                    let k = (0..l.len()).min_by_key(|&k| l[k]).unwrap();
                    l.rotate_left(k);
                    l
                })
                .collect()
        };
        let before = loops(&t);
        for i in 0..2 {
            let mut s = t.clone();
            let p = s.vertex(v).pos;
            let (tr, b) = s
                .split_fourfold(v, i, p + Vec2::new(0.05, 0.0), p - Vec2::new(0.05, 0.0))
                .unwrap();
            s.check_topology().unwrap();
            assert_eq!((s.degree(v), s.degree(b)), (3, 3));
            s.collapse_edge(tr.halfedge).unwrap();
            s.check_topology().unwrap();
            assert_eq!(s.degree(v), 4);
            assert_eq!(loops(&s), before);
        }
    }
}
