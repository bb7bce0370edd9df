//! A scene: what one simulation needs of a tissue — the energy, constraints, named
//! vertex groups (grips), T1 transitions if enabled, and the event log. The engine composes
//! only what the scene asks for: no transition checks unless `t1` is set, no stresses unless a
//! caller asks for them.
//!
//! `solve` is the quasi-static step: relax, find edges shorter than d_T, transform them,
//! relax again, until no edge that can be transformed is short and forces are converged.

use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::constraints::Constraints;
use crate::energy::{CellGeometry, VertexModel};
use crate::error::{bad_param, CoreError, Result};
use crate::geometry::Vec2;
use crate::graph::{CellKey, HalfEdgeKey, Tissue, VertexKey};
use crate::solvers::{relax_positions, EdgeWatch, KeptFactor, RelaxOptions};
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

/// Which transition an edge admits ([`Scene::plan`]), before the scene's flip-flop rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    /// [`Tissue::transition`], with the constraints' vertices held.
    Plain,
    /// [`Tissue::grip_transition`] of `kind` (a grip merge or grip T1): both ends slide on one
    /// grip line, `axis` held.
    Grip { axis: usize, kind: TransitionKind },
    /// [`Tissue::grip_join`]: `gripped` slides on a grip line (`axis` held), the other end is free.
    GripJoin { axis: usize, gripped: VertexKey },
    /// The edge ends at the four-fold vertex `v`, which is split first (the better of its two
    /// splits, [`Scene::fourfold_pull`]), so the edge becomes one between two three-fold ends.
    Resolve { v: VertexKey },
}

/// What the scene does to one short edge: its [`Plan`] under the flip-flop rule
/// ([`Scene::decide`]), done by [`Scene::apply`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Action {
    /// The plan's transition ([`Tissue::transition`]), the constraints' vertices held.
    Transition,
    /// A bulk T1 already undone once in this solve: both topologies shrink the edge, so their
    /// common limit, a four-fold vertex, is the equilibrium ([`Tissue::collapse_edge`]).
    FourFold,
    /// [`Tissue::grip_transition`] with `axis` held; `flip`: a grip T1 (a grip merge is none).
    Grip { axis: usize, flip: bool },
    /// [`Tissue::grip_join`]: the free end joins the grip of `gripped`.
    GripJoin { axis: usize, gripped: VertexKey },
    /// A grip T1 and a grip join undoing each other: both topologies shrink the edge, so it
    /// becomes one four-fold vertex, held on the grip line ([`Scene::collapse_on_grip`]).
    FourFoldOnGrip { axis: usize },
    /// The edge ends at a four-fold vertex: split that first.
    Split(Split),
}

impl Action {
    /// Whether this is a T1 that a later one of the same vertex pair could undo: counted
    /// towards [`FLIPS_BEFORE_FOURFOLD`].
    fn is_flip(self) -> bool {
        matches!(
            self,
            Action::Transition | Action::Grip { flip: true, .. } | Action::GripJoin { .. }
        )
    }
}

/// A split of the four-fold vertex `v`: its split `index` along the unit `direction`
/// ([`Scene::fourfold_pull`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Split {
    v: VertexKey,
    index: usize,
    direction: Vec2,
}

/// What a running solve has done so far, readable from another thread while it runs: the
/// first cascade of a 1e4-cell strip is one solve of hundreds of transitions and an hour of
/// wall time, and a progress line can say how far it got. It is the solve's report so far,
/// published as the solve goes (each solve from zero); nothing reads it back.
#[derive(Debug, Default)]
pub struct SolveProgress {
    transitions: AtomicUsize,
    relaxations: AtomicUsize,
    iterations: AtomicUsize,
}

impl SolveProgress {
    /// Transitions applied so far in the solve running (or the last one).
    pub fn transitions(&self) -> usize {
        self.transitions.load(Ordering::Relaxed)
    }

    /// Relaxations finished so far.
    pub fn relaxations(&self) -> usize {
        self.relaxations.load(Ordering::Relaxed)
    }

    /// Solver iterations of the finished relaxations (flow steps, for the flow).
    pub fn iterations(&self) -> usize {
        self.iterations.load(Ordering::Relaxed)
    }

    /// The counts of `rep`, the running solve's report so far.
    fn publish(&self, rep: &SolveReport) {
        self.transitions.store(rep.transitions, Ordering::Relaxed);
        self.relaxations.store(rep.relaxations, Ordering::Relaxed);
        self.iterations.store(rep.iterations, Ordering::Relaxed);
    }
}

/// What one solve keeps while it runs: the labels of the events it logs and its bookkeeping
/// for four-fold vertices (docs/topology.md). Each solve starts a fresh one.
#[derive(Debug, Clone, Default)]
struct SolveMemory {
    /// The caller's labels of the loading step: its number and the load (e.g. the stretch).
    step: i64,
    load: f64,
    /// Transitions so far of each vertex pair ([`Action::is_flip`]).
    flipped: HashMap<(VertexKey, VertexKey), u32>,
    /// The four-fold vertices already resolved (and their partners).
    resolved: HashSet<VertexKey>,
}

impl SolveMemory {
    fn labelled(step: i64, load: f64) -> Self {
        Self {
            step,
            load,
            ..Self::default()
        }
    }
}

/// The transitions of one batch ([`T1Mode`]): sequential stops after the first; simultaneous
/// skips an edge that shares a cell with one already transformed.
struct Batch {
    mode: T1Mode,
    touched: HashSet<CellKey>,
    done: usize,
    refused: usize,
}

impl Batch {
    fn new(mode: T1Mode) -> Self {
        Self {
            mode,
            touched: HashSet::new(),
            done: 0,
            refused: 0,
        }
    }

    /// Whether an edge with `faces` around it waits for the next batch.
    fn waits(&self, faces: &[Option<CellKey>; 4]) -> bool {
        self.mode == T1Mode::Simultaneous
            && faces.iter().flatten().any(|c| self.touched.contains(c))
    }

    /// One transition done, which changed `cells`.
    fn record(&mut self, cells: [Option<CellKey>; 4]) {
        self.touched.extend(cells.into_iter().flatten());
        self.done += 1;
    }

    fn is_full(&self) -> bool {
        self.mode == T1Mode::Sequential && self.done > 0
    }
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
    /// Physical time integrated by a flow (gamma / K_A A0); 0 for the minimisers.
    pub time: f64,
    /// Numeric factorizations and conjugate-gradient products (Newton, the flow), summed.
    pub factorizations: usize,
    pub cg_products: usize,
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
    /// The flow's first step in the next solve, where larger than the forces suggest: the
    /// step size the last solve's first step proposed. A quasi-static step resembles the one
    /// before it, so its relaxation starts at the scale the last one reached instead of
    /// growing to it again (1.8 flow steps per elastic step at 1e4 cells, 1.05 with it;
    /// docs/performance.md). The error control decides either way. Saved, so a resumed run
    /// starts each step as the unbroken one did.
    flow_start: Option<f64>,
    /// The last relaxation's last factorization, the next solve's first chord where it fits
    /// (`solvers/kept.rs`: an elastic step then costs solves, not a factorization). Saved with
    /// where it was made, not its values, so a restored scene makes the same factor again.
    flow_factor: Option<KeptFactor>,
    /// Set by each solve, not saved (a solve starts afresh).
    #[serde(skip)]
    this_solve: SolveMemory,
    /// The last watch list with what it depends on (mesh id, constraints, groups). A cache,
    /// not saved.
    #[serde(skip)]
    watch_cache: Option<WatchCache>,
}

/// A watch list ([`Scene::watch_list`]) and what it was made from.
#[derive(Debug, Clone)]
struct WatchCache {
    mesh: u64,
    constraints: Constraints,
    groups: BTreeMap<String, Vec<VertexKey>>,
    edges: Vec<u32>,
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
            flow_start: None,
            flow_factor: None,
            this_solve: SolveMemory::default(),
            watch_cache: None,
        })
    }

    /// The flow's kept factorization, if any, was made for `tissue`'s vertices, at finite
    /// positions with a finite shift (a restored state that is not is damaged).
    pub(crate) fn check_flow_factor(&self, tissue: &Tissue) -> Result<()> {
        match &self.flow_factor {
            Some(k) => k
                .check(tissue.n_vertices())
                .map_err(|e| CoreError::InvalidTissue(format!("{e}: the scene state is damaged"))),
            None => Ok(()),
        }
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

    /// The rule of every method that acts on the tissue through the scene's vertices: the
    /// tissue still has every one of them. Groups and constraints follow the scene's own
    /// transitions; only a transition made outside the scene (`Tissue::transition` on the same
    /// tissue) can remove one, and then the scene says so instead of acting on a vertex that
    /// is gone.
    fn check_current(&self, tissue: &Tissue) -> Result<()> {
        self.check_keys(tissue).map_err(|e| {
            CoreError::Topology(format!(
                "the tissue changed under this scene: {e} (a transition made outside the scene, e.g. \
                 Tissue.t1, removed it); name the group again (Scene.set_group) or build a new Scene"
            ))
        })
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
        self.check_current(tissue)?;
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
        self.check_current(tissue)?;
        for &k in self.group(name)? {
            let p = tissue.vertex(k).pos;
            tissue.set_position(k, p + d);
        }
        Ok(())
    }

    /// Force the surroundings exert on a group to hold it in place: sum of -F over its
    /// vertices (F the internal vertex force). Zero for a group that carries no load.
    pub fn group_reaction(&self, tissue: &Tissue, name: &str) -> Result<Vec2> {
        self.check_current(tissue)?;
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
        self.solve_reporting(tissue, step, load, interrupt, &SolveProgress::default())
    }

    /// [`Scene::solve`], counting what it has done in `progress` as it goes (for a progress
    /// line from another thread; the solve is the same).
    pub fn solve_reporting(
        &mut self,
        tissue: &mut Tissue,
        step: i64,
        load: f64,
        interrupt: &mut dyn FnMut() -> bool,
        progress: &SolveProgress,
    ) -> Result<SolveReport> {
        progress.publish(&SolveReport::default());
        self.check_current(tissue)?;
        self.this_solve = SolveMemory::labelled(step, load);
        let rep = self.relax_with_transitions(tissue, interrupt, progress)?;
        tissue
            .check_planar()
            .map_err(|e| CoreError::Folded(e.to_string()))?;
        Ok(rep)
    }

    fn relax_with_transitions(
        &mut self,
        tissue: &mut Tissue,
        interrupt: &mut dyn FnMut() -> bool,
        progress: &SolveProgress,
    ) -> Result<SolveReport> {
        let mut rep = SolveReport::default();
        self.relax.validate()?;
        // A timed flow (a finite loading rate) spends its duration once per solve, across the
        // relaxations between transitions; what is short when it has run out is transformed
        // and relaxes in the next solve (the next loading step).
        let budget = self.relax.solver.duration().filter(|t| t.is_finite());
        let mut relax = self.relax;
        loop {
            if let Some(total) = budget {
                relax.solver = relax.solver.with_duration(total - rep.time);
            }
            let watch = self
                .t1
                .map(|o| o.collapse_fraction * o.d_t)
                .map(|threshold| self.watch_list(tissue, threshold));
            let mut pos = tissue.positions();
            // Only a quasi-static solve's first relaxation starts at the carried step: after
            // a transition the flow starts small, at the scale of the new edge's forces, and a
            // timed solve (a finite rate) may begin mid-relaxation, where the last one's time
            // ran out (measured only quasi-statically; docs/performance.md).
            let first = rep.relaxations == 0 && budget.is_none();
            // The same for the kept factorization: a timed solve neither uses nor keeps one.
            // Each relaxation of a quasi-static solve hands its last one on (after a
            // transition the topology is new, so only the last is of use to the next solve).
            let mut kept = budget.is_none().then(|| self.flow_factor.take());
            let r = relax_positions(
                tissue.mesh(),
                &mut pos,
                &self.model,
                &self.constraints,
                &relax,
                watch.as_ref(),
                self.flow_start.filter(|_| first),
                kept.as_mut(),
                interrupt,
            );
            if let Some(k) = kept {
                self.flow_factor = k;
            }
            tissue.set_positions(&pos);
            let r = r?;
            if let Some(h) = r.first_proposal.filter(|_| first) {
                self.flow_start = Some(h);
            }
            rep.iterations += r.iterations;
            rep.relaxations += 1;
            rep.residual = r.residual;
            rep.time += r.time;
            rep.factorizations += r.factorizations;
            rep.cg_products += r.cg_products;
            progress.publish(&rep);
            // (to round-off: the windows' times add up to the budget, not always bitwise)
            let out_of_time = budget.is_some_and(|total| rep.time >= total * (1.0 - 1e-12));
            let Some(opts) = self.t1 else { return Ok(rep) };
            if r.collapsed_edge.is_some() {
                self.monitor = EdgeMonitor::default();
            }
            let (mut done, refused) = self.transform_short_edges(tissue)?;
            rep.refused = refused;
            if done == 0 && r.collapsed_edge.is_none() {
                // At equilibrium: split the four-fold vertices that are pulled apart.
                done = self.resolve_fourfold(tissue)?;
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
            progress.publish(&rep);
            if out_of_time {
                return Ok(rep);
            }
            if rep.transitions > opts.max_per_solve {
                return Err(CoreError::Topology(format!(
                    "more than {} transitions in one loading step (step {}): a runaway \
                     cascade or T1 flip-flop; lower the load step or raise new_length_factor",
                    opts.max_per_solve, self.this_solve.step
                )));
            }
        }
    }

    /// The edges a transition could be applied to (not refused), to watch for collapse. Which
    /// edges those are depends on the topology, the constraints and the groups (and on the
    /// four-fold vertices resolved in this solve), not on the positions: the list is kept
    /// for the next relaxation of the same mesh under the same holds.
    fn watch_list(&mut self, tissue: &Tissue, threshold: f64) -> EdgeWatch {
        let mesh = tissue.mesh();
        // (A four-fold vertex resolved in this solve refuses its edges: no cache then.)
        let cacheable = self.this_solve.resolved.is_empty();
        if let Some(c) = self.watch_cache.as_ref().filter(|c| {
            cacheable
                && c.mesh == mesh.id
                && c.constraints.same_as(&self.constraints)
                && c.groups == self.groups
        }) {
            return EdgeWatch {
                edges: c.edges.clone(),
                threshold,
            };
        }
        let edges: Vec<u32> = (0..mesh.edges.len() as u32)
            .filter(|&e| self.plan(tissue, mesh.edge_halfedges[e as usize]).is_ok())
            .collect();
        self.watch_cache = cacheable.then(|| WatchCache {
            mesh: mesh.id,
            constraints: self.constraints.clone(),
            groups: self.groups.clone(),
            edges: edges.clone(),
        });
        EdgeWatch { edges, threshold }
    }

    /// What a transition of the edge of `h` would be, or why there is none: a grip transition
    /// if both ends slide on one grip line, else the ordinary one.
    fn plan(&self, tissue: &Tissue, h: HalfEdgeKey) -> std::result::Result<Plan, Refusal> {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        if let Some(axis) = self.grip_line(a, b) {
            return tissue
                .classify_grip_edge(h)
                .map(|kind| Plan::Grip { axis, kind });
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
                    && !self.this_solve.resolved.contains(&v) =>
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
        self.this_solve
            .flipped
            .get(&pair(a, b))
            .is_some_and(|&n| n >= FLIPS_BEFORE_FOURFOLD)
    }

    /// Count a transition of the vertex pair of the edge of `h` (before it is made).
    fn count_flip(&mut self, tissue: &Tissue, h: HalfEdgeKey) {
        let (a, b) = (tissue.halfedge(h).origin, tissue.dest(h));
        *self.this_solve.flipped.entry(pair(a, b)).or_default() += 1;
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
                .map(|c| geo.tension()[mesh.cell_index[c] as usize])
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
    fn resolve_fourfold(&mut self, tissue: &mut Tissue) -> Result<usize> {
        if tissue.periodic_box.is_some() {
            return Ok(0);
        }
        let mesh = tissue.mesh();
        let fourfold: Vec<VertexKey> = (0..mesh.n_vertices())
            .filter(|&i| mesh.vertex_edge_list(i).len() == 4)
            .map(|i| mesh.vertex_keys[i])
            .filter(|&v| {
                !self.this_solve.resolved.contains(&v) && self.constraints.get(v) == [false, false]
            })
            .collect();
        let mut done = 0;
        for v in fourfold {
            let Some(split) = self.resolving_split(tissue, v) else {
                continue;
            };
            let tr = self.split(tissue, split)?;
            self.log(tissue, &tr, None);
            done += 1;
        }
        Ok(done)
    }

    /// The better split of the four-fold vertex `v` ([`Scene::fourfold_pull`]), if it lowers
    /// the energy by more than round-off ([`RESOLVE_MARGIN`]).
    fn resolving_split(&self, tissue: &Tissue, v: VertexKey) -> Option<Split> {
        let (index, direction, margin) = self.fourfold_pull(tissue, v)?;
        if margin <= RESOLVE_MARGIN {
            return None;
        }
        Some(Split {
            v,
            index,
            direction,
        })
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

    /// The short edges to transform, shortest first ([`Scene::short_edges`]); none, without a
    /// scan, while no edge can have crossed d_T since a scan found none ([`EdgeMonitor`]).
    fn edges_to_transform(&mut self, tissue: &Tissue, d_t: f64) -> Vec<HalfEdgeKey> {
        let pos = tissue.positions();
        if self.monitor.can_skip(&pos) {
            return Vec::new();
        }
        let short = Self::short_edges(tissue, d_t);
        let mesh = tissue.mesh();
        if short.is_empty() {
            let min_len = (0..mesh.edges.len())
                .map(|e| mesh.edge_vector(e, &pos).norm())
                .fold(f64::INFINITY, f64::min);
            self.monitor = EdgeMonitor {
                anchor: pos,
                slack: min_len - d_t,
            };
            return Vec::new();
        }
        self.monitor = EdgeMonitor::default();
        short.iter().map(|&(_, e)| mesh.edge_halfedges[e]).collect()
    }

    /// One batch of transitions of the short edges: for each, plan, decide, apply, log.
    /// Returns (done, refused).
    fn transform_short_edges(&mut self, tissue: &mut Tissue) -> Result<(usize, usize)> {
        let opts = self.t1_options()?;
        let mut batch = Batch::new(opts.mode);
        for h in self.edges_to_transform(tissue, opts.d_t) {
            if !tissue.halfedges.contains_key(h) {
                continue; // removed by an earlier transition of this batch
            }
            let Ok(plan) = self.plan(tissue, h) else {
                batch.refused += 1;
                continue;
            };
            let faces = tissue.faces_around_edge(h);
            if batch.waits(&faces) {
                continue;
            }
            let Some(action) = self.decide(tissue, h, plan) else {
                batch.refused += 1;
                continue;
            };
            let ends = match action {
                Action::Split(_) => None, // its event names the new edge's ends
                _ => Some(dense_ends(tissue, h)),
            };
            let tr = self.apply(tissue, h, action)?;
            self.log(tissue, &tr, ends);
            batch.record(match action {
                Action::Split(_) => tr.cells, // all four faces around the vertex
                _ => faces,
            });
            if batch.is_full() {
                break;
            }
        }
        Ok((batch.done, batch.refused))
    }

    /// What to do with the edge of `h`, which admits `plan`: the flip-flop rule (a pair whose
    /// transition was undone already in this solve shrinks to a four-fold vertex instead) and,
    /// at a four-fold end, the split that resolves it (`None` if it has none). Changes nothing.
    fn decide(&self, tissue: &Tissue, h: HalfEdgeKey, plan: Plan) -> Option<Action> {
        Some(match plan {
            Plan::Plain if self.undone_before(tissue, h) => Action::FourFold,
            Plan::Plain => Action::Transition,
            Plan::Grip { axis, .. } | Plan::GripJoin { axis, .. }
                if self.grip_flip_flop(tissue, h) =>
            {
                Action::FourFoldOnGrip { axis }
            }
            Plan::Grip { axis, kind } => Action::Grip {
                axis,
                flip: kind == TransitionKind::GripT1,
            },
            Plan::GripJoin { axis, gripped } => Action::GripJoin { axis, gripped },
            Plan::Resolve { v } => {
                let (index, direction, _) = self.fourfold_pull(tissue, v)?;
                Action::Split(Split {
                    v,
                    index,
                    direction,
                })
            }
        })
    }

    /// Do `action` to the edge of `h`, keeping the scene's grips and flip counts with the
    /// tissue; returns the transition.
    fn apply(&mut self, tissue: &mut Tissue, h: HalfEdgeKey, action: Action) -> Result<Transition> {
        let opts = self.t1_options()?;
        let new_length = opts.new_length_factor * opts.d_t;
        if action.is_flip() {
            self.count_flip(tissue, h); // the pair as it is before the transition
        }
        Ok(match action {
            Action::Transition => {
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
            Action::FourFold => {
                let tr = tissue.collapse_edge(h)?;
                self.release(tr.vertices[1]);
                tr
            }
            Action::Grip { axis, .. } => {
                let (tr, released) = tissue.grip_transition(h, axis, new_length)?;
                self.release(released);
                tr
            }
            Action::GripJoin { axis, gripped } => {
                let (tr, joining) = tissue.grip_join(h, gripped, axis, new_length)?;
                self.join(joining, gripped);
                tr
            }
            Action::FourFoldOnGrip { axis } => self.collapse_on_grip(tissue, h, axis)?,
            Action::Split(split) => self.split(tissue, split)?,
        })
    }

    /// Split a four-fold vertex into an edge of the T1's new length about its position; returns
    /// the transition (its vertices: the split vertex and the new one).
    fn split(&mut self, tissue: &mut Tissue, split: Split) -> Result<Transition> {
        let opts = self.t1_options()?;
        let Split {
            v,
            index,
            direction: u,
        } = split;
        let p = tissue.vertex(v).pos;
        let half = 0.5 * opts.new_length_factor * opts.d_t * u;
        let (tr, b) = tissue.split_fourfold(v, index, p + half, p - half)?;
        self.this_solve.resolved.extend([v, b]);
        // Collapsing again in this solve, the new edge becomes four-fold at once.
        self.this_solve
            .flipped
            .insert(pair(v, b), FLIPS_BEFORE_FOURFOLD);
        self.monitor = EdgeMonitor::default();
        Ok(tr)
    }

    /// Log `tr` with this solve's labels. `ends`: the dense indices of the transformed edge's
    /// ends before the transition; `None` for a split, whose event names its new edge's ends.
    fn log(&mut self, tissue: &Tissue, tr: &Transition, ends: Option<[u32; 2]>) {
        let mesh = tissue.mesh();
        let vertices = ends.unwrap_or_else(|| tr.vertices.map(|k| mesh.vertex_index[k]));
        let (step, load) = (self.this_solve.step, self.this_solve.load);
        self.events.push(event(mesh, vertices, tr, step, load));
    }

    /// The scene's T1 options (the transition steps run only in a scene with transitions).
    fn t1_options(&self) -> Result<T1Options> {
        self.t1.ok_or_else(|| {
            CoreError::Topology("internal: a transition in a scene without T1 options".into())
        })
    }
}

/// The dense indices of the ends of the edge of `h` (origin first).
fn dense_ends(tissue: &Tissue, h: HalfEdgeKey) -> [u32; 2] {
    let mesh = tissue.mesh();
    [
        mesh.vertex_index[tissue.halfedge(h).origin],
        mesh.vertex_index[tissue.dest(h)],
    ]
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

    /// The kept watch list is the one a fresh classification gives, after the holds change and
    /// after a transition (a new mesh), and it is kept when nothing it depends on changed.
    #[test]
    fn the_watch_list_follows_the_holds_and_the_topology() {
        let mut t = crate::builders::hexagonal_patch(5, 4).unwrap();
        let mut s = Scene::new(
            VertexModel::new(0.16, 3.7).unwrap(),
            RelaxOptions::default(),
            Some(T1Options::default()),
        )
        .unwrap();
        let fresh = |s: &Scene, t: &Tissue| -> Vec<u32> {
            let mesh = t.mesh();
            (0..mesh.edges.len() as u32)
                .filter(|&e| s.plan(t, mesh.edge_halfedges[e as usize]).is_ok())
                .collect()
        };
        let first = s.watch_list(&t, 0.01).edges;
        assert_eq!(first, fresh(&s, &t));
        assert!(s.watch_cache.is_some());
        assert_eq!(s.watch_list(&t, 0.01).edges, first);
        // Hold an end of a watched edge: its edges leave the list.
        let e = first[first.len() / 2] as usize;
        let v = t.mesh().vertex_keys[t.mesh().edges[e][0] as usize];
        s.constraints.fix(v, true, false);
        let held = s.watch_list(&t, 0.01).edges;
        assert_eq!(held, fresh(&s, &t));
        assert!(held.len() < first.len());
        s.constraints.fix(v, false, false);
        assert_eq!(s.watch_list(&t, 0.01).edges, first);
        // A T1 compiles a new mesh: the list is made again for it.
        let h = t.mesh().edge_halfedges[e];
        t.transition(h, 0.1, &|_| false).unwrap();
        assert_eq!(s.watch_list(&t, 0.01).edges, fresh(&s, &t));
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

    // The flip-flop / four-fold rule (docs/topology.md), one batch at a time: each test shrinks
    // an edge by hand, as a relaxation would, and lets the scene transform it.

    fn scene_with_t1(model: VertexModel) -> Scene {
        Scene::new(model, RelaxOptions::default(), Some(T1Options::default())).unwrap()
    }

    /// Move the ends of the edge of `h` to `length` apart about its midpoint, along it.
    fn shrink(t: &mut Tissue, h: HalfEdgeKey, length: f64) {
        let (a, b) = (t.halfedge(h).origin, t.dest(h));
        let (pa, pb) = (t.vertex(a).pos, t.vertex(b).pos);
        let (mid, u) = (0.5 * (pa + pb), (pb - pa).normalize());
        t.set_position(a, mid - 0.5 * length * u);
        t.set_position(b, mid + 0.5 * length * u);
    }

    /// Move `moving` to `length` from `keep`, along the edge between them.
    fn shrink_towards(t: &mut Tissue, keep: VertexKey, moving: VertexKey, length: f64) {
        let (pk, pm) = (t.vertex(keep).pos, t.vertex(moving).pos);
        t.set_position(moving, pk + length * (pm - pk).normalize());
    }

    fn first_edge(t: &Tissue, pred: impl Fn(HalfEdgeKey) -> bool) -> HalfEdgeKey {
        (0..t.n_edges())
            .map(|e| t.edge_halfedge(e).unwrap())
            .find(|&h| pred(h))
            .expect("an edge of the kind the test needs")
    }

    fn kinds(s: &Scene) -> Vec<TransitionKind> {
        s.events.iter().map(|e| e.kind).collect()
    }

    /// Shrink the edge of `h` to 0.05 and run one batch: exactly one transition.
    fn shrink_and_transform(s: &mut Scene, t: &mut Tissue, h: HalfEdgeKey) {
        shrink(t, h, 0.05);
        assert_eq!(s.transform_short_edges(t).unwrap(), (1, 0));
        t.check_topology().unwrap();
    }

    #[test]
    fn a_bulk_pair_flipped_twice_in_one_solve_shrinks_to_a_fourfold_vertex() {
        let mut t = crate::builders::hexagonal_patch(4, 4).unwrap();
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        s.this_solve = SolveMemory::labelled(7, 1.25);
        let h = first_edge(&t, |h| {
            t.classify_edge(h, &|_| false) == Ok(TransitionKind::Bulk)
        });
        let (a, b) = (t.halfedge(h).origin, t.dest(h));
        // A -> B, B -> A: ordinary T1s of the pair (the edge, a to b, survives each).
        for _ in 0..2 {
            shrink_and_transform(&mut s, &mut t, h);
            assert_eq!((t.halfedge(h).origin, t.dest(h)), (a, b));
        }
        // The third: both topologies shrink the edge, so it becomes one four-fold vertex.
        shrink_and_transform(&mut s, &mut t, h);
        use TransitionKind::*;
        assert_eq!(kinds(&s), [Bulk, Bulk, FourFold]);
        assert_eq!(t.degree(a), 4);
        assert!(!t.vertices.contains_key(b));
        t.check().unwrap();
        assert!(s.events.iter().all(|e| (e.step, e.load) == (7, 1.25)));
        // A new solve forgets the flips: the same pair's T1 would be an ordinary one again.
        s.this_solve = SolveMemory::labelled(8, 1.5);
        assert!(s.this_solve.flipped.is_empty());
    }

    #[test]
    fn a_boundary_pair_and_a_periodic_pair_keep_flipping() {
        // At a four-fold boundary vertex nothing holds the outside's angle open, and a periodic
        // tissue keeps the plain rule: their third T1 is an ordinary one.
        use TransitionKind::*;
        let mut t = crate::builders::hexagonal_patch(4, 4).unwrap();
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        s.this_solve = SolveMemory::labelled(0, 0.0);
        let h = first_edge(&t, |h| t.classify_edge(h, &|_| false) == Ok(BoundaryEdge));
        for _ in 0..3 {
            shrink_and_transform(&mut s, &mut t, h);
        }
        assert_eq!(kinds(&s), [BoundaryEdge, BoundaryEnd, BoundaryEdge]);

        let mut t = crate::builders::hexagonal_periodic(4, 4).unwrap();
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        s.this_solve = SolveMemory::labelled(0, 0.0);
        // An edge inside the box, so that moving its ends keeps their frames.
        let h = first_edge(&t, |h| {
            let (pa, pb) = (t.vertex(t.halfedge(h).origin).pos, t.vertex(t.dest(h)).pos);
            (t.edge_vector(h) - (pb - pa)).norm() < 1e-12
        });
        for _ in 0..3 {
            shrink_and_transform(&mut s, &mut t, h);
        }
        assert_eq!(kinds(&s), [Bulk, Bulk, Bulk]);
    }

    #[test]
    fn a_grip_t1_and_a_grip_join_undoing_each_other_leave_a_fourfold_vertex_on_the_grip_line() {
        use TransitionKind::*;
        let mut t = crate::builders::hexagonal_patch(4, 5).unwrap();
        let x_min = t
            .vertex_keys()
            .map(|v| t.vertex(v).pos.x)
            .fold(f64::INFINITY, f64::min);
        // A face edge of the left end between two three-fold vertices, on a grip line x = const.
        let h = first_edge(&t, |h| {
            let (a, b) = (t.vertex(t.halfedge(h).origin).pos, t.vertex(t.dest(h)).pos);
            a.x == b.x && a.x < x_min + 0.6 && t.classify_grip_edge(h) == Ok(GripT1)
        });
        let line = t.vertex(t.halfedge(h).origin).pos.x;
        let (a, b) = (t.halfedge(h).origin, t.dest(h));
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        let dense = |t: &Tissue, v: VertexKey| t.mesh().vertex_index[v] as usize;
        s.set_group(&t, "left", &[dense(&t, a), dense(&t, b)])
            .unwrap();
        s.fix_group("left", true, false).unwrap();
        s.this_solve = SolveMemory::labelled(0, 0.0);
        let gripped = |s: &Scene, v: VertexKey| {
            s.constraints.get(v) == [true, false] && s.groups["left"].contains(&v)
        };

        // A grip T1: the outer end stays on the line, the inner one leaves the grip.
        shrink_and_transform(&mut s, &mut t, h);
        let (outer, inner) = if gripped(&s, a) { (a, b) } else { (b, a) };
        assert!(gripped(&s, outer) && !gripped(&s, inner));
        assert_eq!(s.constraints.get(inner), [false, false]);
        // The edge from the face inwards shrinks: a grip join puts the inner end back on it.
        shrink_towards(&mut t, outer, inner, 0.05);
        assert_eq!(s.transform_short_edges(&mut t).unwrap(), (1, 0));
        assert!(gripped(&s, a) && gripped(&s, b));
        // The face edge shrinks again: the third transition of the pair is a four-fold vertex
        // held on the grip line, in the grip; the other end leaves the scene.
        shrink_and_transform(&mut s, &mut t, h);
        assert_eq!(kinds(&s), [GripT1, GripJoin, FourFold]);
        let (kept, gone) = if t.vertices.contains_key(a) {
            (a, b)
        } else {
            (b, a)
        };
        assert!(!t.vertices.contains_key(gone));
        assert_eq!(t.degree(kept), 4);
        assert_eq!(t.vertex(kept).pos.x, line);
        assert!(gripped(&s, kept) && !s.groups["left"].contains(&gone));
        s.check_keys(&t).unwrap();
        t.check().unwrap();
        // Held, it is not split at equilibrium.
        assert_eq!(s.resolve_fourfold(&mut t).unwrap(), 0);
    }

    /// A 2 x 2 grid of unit squares: a four-fold vertex (index 4), cells of area 1, perimeter 4.
    fn square_cross() -> Tissue {
        let pts: Vec<Vec2> = (0..9)
            .map(|i| Vec2::new((i % 3) as f64, (i / 3) as f64))
            .collect();
        let cells: Vec<Vec<i64>> = (0..2)
            .flat_map(|y| (0..2).map(move |x| 3 * y + x))
            .map(|c| vec![c, c + 1, c + 4, c + 3])
            .collect();
        Tissue::from_polygons(&pts, &cells).unwrap()
    }

    #[test]
    fn a_fourfold_vertex_splits_when_its_pull_beats_the_line_tension() {
        let opts = T1Options::default();
        let new_length = opts.new_length_factor * opts.d_t;
        let mut t = cross();
        let v = t.mesh().vertex_keys[4];
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        s.this_solve = SolveMemory::labelled(3, 0.5);
        let (_, u, margin) = s.fourfold_pull(&t, v).unwrap();
        assert!(margin > RESOLVE_MARGIN, "|q| - Lambda = {margin}");
        // Held, it stays.
        s.constraints.fix(v, true, true);
        assert_eq!(s.resolve_fourfold(&mut t).unwrap(), 0);
        s.constraints.fix(v, false, false);
        assert_eq!(s.resolve_fourfold(&mut t).unwrap(), 1);
        t.check().unwrap();
        assert!(t.vertex_keys().all(|k| t.degree(k) <= 3));
        let e = s.events[0];
        assert_eq!((e.kind, e.step, e.load), (TransitionKind::Resolve, 3, 0.5));
        // The new edge, of the T1's new length, along the pull.
        let idx = |k: VertexKey| t.mesh().vertex_index[k];
        let b = t.vertex_keys().find(|&k| idx(k) == e.vertices[1]).unwrap();
        assert_eq!(idx(v), e.vertices[0]);
        let d = t.vertex(v).pos - t.vertex(b).pos;
        assert!((d.norm() - new_length).abs() < 1e-12);
        assert!((d / d.norm() - u).norm() < 1e-12);
        // Collapsing again in this solve, the new edge would become four-fold at once.
        let h = first_edge(&t, |h| pair(t.halfedge(h).origin, t.dest(h)) == pair(v, b));
        assert_eq!(s.decide(&t, h, Plan::Plain), Some(Action::FourFold));
    }

    #[test]
    fn a_fourfold_vertex_nothing_pulls_apart_stays() {
        // Unit squares at chi = 4: no pressure, no tension, so no pull (|q| = Lambda = 0).
        let mut t = square_cross();
        let mut s = scene_with_t1(VertexModel::new(0.16, 4.0).unwrap());
        s.this_solve = SolveMemory::labelled(0, 0.0);
        let v = t.mesh().vertex_keys[4];
        assert_eq!(s.fourfold_pull(&t, v).unwrap().2, 0.0);
        assert_eq!(s.resolve_fourfold(&mut t).unwrap(), 0);
        assert_eq!(t.degree(v), 4);
    }

    #[test]
    fn a_square_cross_resolves_along_a_diagonal_in_one_solve() {
        // Split into two adjacent edges per side, each side is pulled by sqrt(2) Lambda along
        // their bisector against the new edge's Lambda; by the mirror symmetry the new edge
        // stays on a diagonal.
        let mut t = square_cross();
        let relax = RelaxOptions {
            tol: 1e-9,
            ..RelaxOptions::default()
        };
        let model = VertexModel::new(0.16, 3.5).unwrap();
        let mut s = Scene::new(model, relax, Some(T1Options::default())).unwrap();
        s.solve(&mut t, 0, 0.0, &mut || false).unwrap();
        assert_eq!(kinds(&s), [TransitionKind::Resolve]);
        assert!(t.vertex_keys().all(|k| t.degree(k) <= 3));
        let m = t.mesh();
        let [a, b] = s.events[0].vertices.map(|i| m.vertex_keys[i as usize]);
        let d = t.vertex(a).pos - t.vertex(b).pos;
        assert!((d.x.abs() - d.y.abs()).abs() < 1e-6 * d.norm(), "{d:?}");
        t.check().unwrap();
    }

    #[test]
    fn a_solve_counts_its_progress_as_it_goes_and_afresh_each_time() {
        let mut t = crate::builders::hexagonal_patch(4, 4).unwrap();
        let mut s = scene_with_t1(VertexModel::new(0.16, 3.5).unwrap());
        let h = first_edge(&t, |h| {
            t.classify_edge(h, &|_| false) == Ok(TransitionKind::Bulk)
        });
        // Below the collapse watch's threshold (0.5 d_T): transformed before it can reopen.
        shrink(&mut t, h, 0.02);
        let progress = SolveProgress::default();
        let counts = |p: &SolveProgress| (p.transitions(), p.relaxations(), p.iterations());
        let rep = s
            .solve_reporting(&mut t, 1, 0.0, &mut || false, &progress)
            .unwrap();
        assert!(rep.transitions >= 1);
        assert_eq!(
            counts(&progress),
            (rep.transitions, rep.relaxations, rep.iterations)
        );
        // A solve stopped by its transition cap returns no report: what the counts say then
        // was counted as the solve went.
        let mut stopped = t.clone();
        shrink(&mut stopped, h, 0.02);
        let mut capped = Scene::new(
            s.model,
            s.relax,
            Some(T1Options {
                max_per_solve: 0,
                ..T1Options::default()
            }),
        )
        .unwrap();
        assert!(capped
            .solve_reporting(&mut stopped, 2, 0.0, &mut || false, &progress)
            .is_err());
        assert_eq!((progress.transitions(), progress.relaxations()), (1, 1));
        // At equilibrium with nothing short: one relaxation, no transition, counted from zero.
        let rep = s
            .solve_reporting(&mut t, 2, 0.0, &mut || false, &progress)
            .unwrap();
        assert_eq!((rep.transitions, rep.relaxations), (0, 1));
        assert_eq!(counts(&progress), (0, 1, rep.iterations));
    }

    /// A strip in sliding grips under the flow, relaxed at its first stretch.
    fn flow_strip() -> (Tissue, Scene) {
        let t = crate::builders::hexagonal_strip(12.0, 5.0).unwrap();
        let relax = RelaxOptions {
            solver: crate::solvers::Solver::flow(1e-3),
            ..RelaxOptions::default()
        };
        let mut s = Scene::new(VertexModel::new(0.16, 3.7).unwrap(), relax, None).unwrap();
        let x = t.positions();
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.x), b.max(p.x))
            });
        let end = |at: f64| -> Vec<usize> {
            (0..x.len())
                .filter(|&v| (x[v].x - at).abs() < 0.3)
                .collect()
        };
        s.set_group(&t, "left", &end(lo)).unwrap();
        s.set_group(&t, "right", &end(hi)).unwrap();
        s.fix_group("left", true, false).unwrap();
        s.fix_group("right", true, false).unwrap();
        (t, s)
    }

    /// Stretch by `du` and solve; the positions after it.
    fn pull(t: &mut Tissue, s: &mut Scene, du: f64) -> Vec<Vec2> {
        s.move_group(t, "right", Vec2::new(du, 0.0)).unwrap();
        s.solve(t, 1, 0.0, &mut || false).unwrap();
        t.positions()
    }

    /// The flow starts a loading step at the step size the last one's first step proposed
    /// (where larger than the forces suggest), and that start is part of the saved state: a
    /// scene restored between two steps takes the next one bit for bit as the unbroken scene
    /// does, and one that forgot the start does not.
    #[test]
    fn the_flows_carried_start_is_saved_with_the_scene() {
        let (mut t, mut s) = flow_strip();
        pull(&mut t, &mut s, 0.0);
        pull(&mut t, &mut s, 0.02);
        let carried = s
            .flow_start
            .expect("the flow's first step proposed a start");
        assert!(carried > 0.0);
        let (tissue_state, scene_state) = (t.to_state(), s.to_state(&t));
        let unbroken = pull(&mut t, &mut s, 0.02);
        let mut t2 = Tissue::from_state(&tissue_state).unwrap();
        let mut s2 = Scene::from_state(&scene_state, &t2).unwrap();
        assert_eq!(s2.flow_start, Some(carried));
        assert_eq!(pull(&mut t2, &mut s2, 0.02), unbroken);
        let mut t3 = Tissue::from_state(&tissue_state).unwrap();
        let mut s3 = Scene::from_state(&scene_state, &t3).unwrap();
        s3.flow_start = None;
        assert_ne!(pull(&mut t3, &mut s3, 0.02), unbroken);
    }

    /// An elastic step's flow takes the last step's factorization as its first chord, and
    /// what it was made from is saved with the scene: a restored scene, which has no factor
    /// values, makes the same one again (one factorization) and takes the step bit for bit as
    /// the unbroken scene does without factorizing; one that forgot the factor takes another
    /// path.
    #[test]
    fn the_kept_factorization_is_made_again_after_a_restore() {
        let (mut t, mut s) = flow_strip();
        // Loading steps as the tensile driver takes them: the last two equilibria extrapolated
        // (the grips move by exactly their step), then relaxed.
        let step = |t: &mut Tissue, s: &mut Scene, before: &[Vec2]| {
            let now = t.positions();
            let next: Vec<Vec2> = now.iter().zip(before).map(|(x, y)| 2.0 * x - y).collect();
            t.set_positions(&next);
            let rep = s.solve(t, 1, 0.0, &mut || false).unwrap();
            (t.positions(), rep.factorizations)
        };
        let mut before = t.positions();
        pull(&mut t, &mut s, 0.005);
        // Up to the first step that factorizes nothing: its chord is the kept factor.
        let mut made = Vec::new();
        let saved = loop {
            assert!(made.len() < 30, "no step used the kept factor: {made:?}");
            let saved = (t.to_state(), s.to_state(&t), before.clone());
            let now = t.positions();
            let (_, m) = step(&mut t, &mut s, &before);
            before = now;
            made.push(m);
            if m == 0 {
                break saved;
            }
        };
        let unbroken_state = s.to_state(&t);
        let now = t.positions();
        let unbroken_next = step(&mut t, &mut s, &before).0;
        before = now;
        // Restored: no values, the same factor made again (one factorization), the same step.
        let (tissue_state, scene_state, before0) = saved;
        let mut t2 = Tissue::from_state(&tissue_state).unwrap();
        let mut s2 = Scene::from_state(&scene_state, &t2).unwrap();
        assert!(s2.flow_factor.as_ref().is_some_and(|k| !k.has_values()));
        let now = t2.positions();
        let (_, m2) = step(&mut t2, &mut s2, &before0);
        assert_eq!(m2, 1);
        // ... which hands on what the unbroken scene hands on, and takes the next step alike.
        assert_eq!(s2.to_state(&t2), unbroken_state);
        assert_eq!(step(&mut t2, &mut s2, &now).0, unbroken_next);
        // A scene that forgot the factor takes another path.
        let mut t3 = Tissue::from_state(&tissue_state).unwrap();
        let mut s3 = Scene::from_state(&scene_state, &t3).unwrap();
        s3.flow_factor = None;
        let now3 = t3.positions();
        step(&mut t3, &mut s3, &before0);
        assert_ne!(step(&mut t3, &mut s3, &now3).0, unbroken_next);
        // A factor serves at most MAX_REUSE steps, then the state is factorized again.
        let ages: Vec<u32> = (0..2 * crate::solvers::MAX_REUSE)
            .map(|_| {
                let now = t.positions();
                step(&mut t, &mut s, &before);
                before = now;
                s.flow_factor.as_ref().map_or(0, |k| k.age())
            })
            .collect();
        // (Every elastic step of this strip takes the factor over: the ages run 0 ..= MAX_REUSE.)
        let cycle = crate::solvers::MAX_REUSE + 1;
        assert!(
            ages.windows(2).all(|w| w[1] == (w[0] + 1) % cycle) && ages.contains(&(cycle - 1)),
            "{ages:?}"
        );
    }

    /// A damaged scene state whose kept factorization does not fit its tissue is refused.
    #[test]
    fn a_kept_factorization_for_another_tissue_is_refused() {
        let (mut t, mut s) = flow_strip();
        pull(&mut t, &mut s, 0.005);
        pull(&mut t, &mut s, 0.005);
        let k = s.flow_factor.as_mut().expect("a kept factorization");
        k.positions.pop();
        let err = Scene::from_state(&s.to_state(&t), &t).unwrap_err();
        assert!(err.to_string().contains("kept factorization"), "{err}");
    }

    /// A timed solve (a finite loading rate) neither uses nor keeps a carried start: its first
    /// step is sized from the forces, as before the start was carried.
    #[test]
    fn a_timed_solve_ignores_the_carried_start() {
        let relax = RelaxOptions {
            solver: crate::solvers::Solver::flow(1e-3).with_duration(5.0),
            ..RelaxOptions::default()
        };
        let (mut t, mut s) = flow_strip();
        s.relax = relax;
        let (mut t2, mut s2) = (t.clone(), s.clone());
        s.flow_start = Some(1.0);
        let with_start = pull(&mut t, &mut s, 0.02);
        assert_eq!(s.flow_start, Some(1.0));
        assert_eq!(pull(&mut t2, &mut s2, 0.02), with_start);
        assert_eq!(s2.flow_start, None);
        // Nor a kept factorization: it makes none for the next solve.
        assert!(s.flow_factor.is_none() && s2.flow_factor.is_none());
    }
}
