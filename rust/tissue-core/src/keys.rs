//! The keys of the half-edge graph's slotmaps and the image shifts of a periodic tissue: the
//! vocabulary the graph ([`crate::graph`]) and its flat snapshot ([`crate::mesh`]) share, so
//! that neither module needs the other's.

use slotmap::new_key_type;

use crate::geometry::Vec2;

new_key_type! {
    pub struct VertexKey;
    pub struct HalfEdgeKey;
    pub struct CellKey;
}

/// Integer image shift of a half-edge in units of the periodic box.
pub type Shift = [i32; 2];

#[inline]
pub(crate) fn shift_add(a: Shift, b: Shift) -> Shift {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline]
pub(crate) fn shift_neg(a: Shift) -> Shift {
    [-a[0], -a[1]]
}

/// S L (componentwise).
#[inline]
pub fn shift_offset(s: Shift, l: Vec2) -> Vec2 {
    Vec2::new(f64::from(s[0]) * l.x, f64::from(s[1]) * l.y)
}
