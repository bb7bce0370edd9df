//! Which degrees of freedom are held: a clamp holds both components of a vertex, a roller
//! one. Keyed by vertex, so they survive topology changes; the solvers and the Hessian see
//! them as a dense mask over the mesh's vertices.

use serde::{Deserialize, Serialize};
use slotmap::SecondaryMap;

use crate::geometry::Vec2;
use crate::graph::VertexKey;
use crate::mesh::Mesh;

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
    /// Whether `other` holds the same vertices along the same axes.
    pub(crate) fn same_as(&self, other: &Constraints) -> bool {
        self.fixed.len() == other.fixed.len()
            && self
                .fixed
                .iter()
                .all(|(k, v)| other.fixed.get(k) == Some(v))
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
