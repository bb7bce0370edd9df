//! Exact saved state for checkpoints: a tissue or a scene as bytes, restored bit for bit.
//!
//! A resumed run must continue exactly as the uninterrupted run would have. Rebuilding the
//! tissue from its polygons is not enough for that: the slotmaps' layout (which half-edge a
//! vertex points at, where each cell's loop starts, the slots left vacant by removals) fixes
//! the order of every sum over a cell or around a vertex, and so the last bits of every result
//! and, through the T1 cascade, which edge goes first. So the graph is saved slot for slot and
//! the mesh compiled again from it (compilation is deterministic). docs/robustness.md.
//!
//! Layout: 8-byte magic, u32 format version, u8 kind, then the bincode encoding (fixed-width
//! little-endian integers, IEEE doubles bit for bit) of the struct. Loading checks all of it
//! and then the graph's invariants, so a truncated or foreign file is an error, not a panic.

use bincode::Options;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::graph::{Cell, HalfEdge, Tissue, Vacated, Vertex};
use crate::scene::Scene;

const MAGIC: &[u8; 8] = b"TISSUEst";
/// Bump when a saved struct changes shape; older files are then refused by name.
pub const FORMAT_VERSION: u32 = 5; // 2: a scene state carries its tissue's fingerprint; 3: cells carry their own parameters; 4: a scene carries the flow's next first step; 5: and where its kept factorization was made
const HEADER: usize = MAGIC.len() + 4 + 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Tissue = 1,
    Scene = 2,
}

fn codec(limit: u64) -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .with_limit(limit)
}

fn encode<T: Serialize>(kind: Kind, value: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.push(kind as u8);
    codec(u64::MAX)
        .serialize_into(&mut out, value)
        .expect("in-memory serialization of plain data cannot fail");
    out
}

fn decode<T: DeserializeOwned>(kind: Kind, bytes: &[u8]) -> Result<T> {
    let name = match kind {
        Kind::Tissue => "tissue",
        Kind::Scene => "scene",
    };
    let bad = |why: String| CoreError::InvalidTissue(format!("not a saved {name} state: {why}"));
    if bytes.len() < HEADER || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("wrong magic bytes (a foreign or truncated file)".into()));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(bad(format!(
            "format version {version}, this build reads version {FORMAT_VERSION}"
        )));
    }
    if bytes[12] != kind as u8 {
        return Err(bad(format!(
            "kind byte {} is not the {name} kind",
            bytes[12]
        )));
    }
    let body = &bytes[HEADER..];
    // The limit bounds what a corrupted length prefix can make the decoder allocate.
    codec(body.len() as u64)
        .deserialize(body)
        .map_err(|e| bad(format!("{e} (truncated or corrupted)")))
}

/// A slotmap slot as slotmap's own serde writes it.
#[derive(Serialize, Deserialize)]
struct WireSlot<T> {
    value: Option<T>,
    version: u32,
}

/// A [`Tissue`] as its serde derive writes it, with the slots of its slotmaps in the open.
#[derive(Serialize, Deserialize)]
struct WireTissue {
    vertices: Vec<WireSlot<Vertex>>,
    halfedges: Vec<WireSlot<HalfEdge>>,
    cells: Vec<WireSlot<Cell>>,
    periodic_box: Option<crate::Vec2>,
    #[serde(default)]
    vacated: Vacated,
}

/// Take back, in the slots a restore will fill and free again (`restore_reuse_order`: the
/// `n` highest vacant slots, the slotmap's free list after loading), the two versions that
/// round trip adds, so that a restored tissue is the saved one to the last bit, vacant slots
/// included: `from_state(to_state(t)).to_state() == t.to_state()` (a pickled tissue is the
/// same bytes).
fn undo_reuse_bump<T>(slots: &mut [WireSlot<T>], n: usize) {
    let vacant = slots
        .iter_mut()
        .skip(1) // the sentinel
        .rev()
        .filter(|s| s.value.is_none())
        .take(n);
    for s in vacant {
        if s.version >= 2 {
            s.version -= 2;
        }
    }
}

impl Tissue {
    /// The whole graph as bytes, slot for slot (see the module doc).
    pub fn to_state(&self) -> Vec<u8> {
        encode(Kind::Tissue, self)
    }

    /// The tissue saved by [`Tissue::to_state`], after checking its invariants.
    pub fn from_state(bytes: &[u8]) -> Result<Tissue> {
        let mut wire: WireTissue = decode(Kind::Tissue, bytes)?;
        undo_reuse_bump(&mut wire.vertices, wire.vacated.vertices.len());
        undo_reuse_bump(&mut wire.halfedges, wire.vacated.halfedges.len());
        let body = codec(u64::MAX)
            .serialize(&wire)
            .expect("in-memory serialization of plain data cannot fail");
        let mut t: Tissue = codec(body.len() as u64).deserialize(&body).map_err(|e| {
            CoreError::InvalidTissue(format!(
                "not a saved tissue state: {e} (truncated or corrupted)"
            ))
        })?;
        t.check_topology()?;
        t.restore_reuse_order();
        if let Some((v, _)) = t
            .vertices
            .iter()
            .find(|(_, v)| !(v.pos.x.is_finite() && v.pos.y.is_finite()))
        {
            return Err(CoreError::InvalidTissue(format!(
                "saved tissue state has a non-finite position at vertex {v:?}"
            )));
        }
        Ok(t)
    }
}

/// FNV-1a (64 bit) of the tissue's live state: every vertex, half-edge and cell with its key,
/// positions bit for bit, and the box. Vacant slots are left out: a restore refills and frees
/// them (`restore_reuse_order`), which changes their versions and nothing else.
fn fingerprint(tissue: &Tissue) -> u64 {
    let live = (
        tissue.vertices.iter().collect::<Vec<_>>(),
        tissue.halfedges.iter().collect::<Vec<_>>(),
        tissue.cells.iter().collect::<Vec<_>>(),
        tissue.periodic_box,
    );
    let bytes = codec(u64::MAX)
        .serialize(&live)
        .expect("in-memory serialization of plain data cannot fail");
    fnv1a(0xcbf2_9ce4_8422_2325, &bytes)
}

/// FNV-1a (64 bit) of `bytes` continued from `h` (start at 0xcbf2_9ce4_8422_2325): the
/// fingerprints of saved states and of the flow's kept factorization.
pub(crate) fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

impl Scene {
    /// Model, constraints, solver and T1 settings, groups, event log, edge monitor, the flow's
    /// carried first step and where its kept factorization was made (not its values: a
    /// restored scene makes it again), with the fingerprint of `tissue`, the tissue the scene acts on in
    /// the state it is saved in.
    pub fn to_state(&self, tissue: &Tissue) -> Vec<u8> {
        encode(Kind::Scene, &(fingerprint(tissue), self))
    }

    /// The scene saved by [`Scene::to_state`], for the tissue it was saved with (restored from
    /// the same checkpoint). Another tissue, or the same one moved or changed since, is
    /// refused: the scene refers to its vertex keys, and its edge monitor to its positions, so
    /// a tissue whose keys merely match would be driven silently wrong.
    pub fn from_state(bytes: &[u8], tissue: &Tissue) -> Result<Scene> {
        let (saved_with, s): (u64, Scene) = decode(Kind::Scene, bytes)?;
        if saved_with != fingerprint(tissue) {
            return Err(CoreError::InvalidTissue(
                "this scene state was saved with another tissue (or this one in another state): \
                 restore it with the tissue state saved together with it"
                    .into(),
            ));
        }
        s.relax.validate()?;
        if let Some(t1) = &s.t1 {
            t1.validate()?;
        }
        s.check_keys(tissue)?;
        s.check_flow_factor(tissue)?;
        Ok(s)
    }
}
