//! Tissue builders: regular hexagonal strips in the paper's orientation.

use std::collections::HashMap;

use crate::error::{bad_param, Result};
use crate::geometry::Vec2;
use crate::graph::Tissue;

/// Edge length of the regular hexagon of unit area: (3 sqrt 3 / 2) d^2 = 1.
pub fn unit_hexagon_edge() -> f64 {
    (2.0 / (3.0 * 3f64.sqrt())).sqrt()
}

/// A `cols` x `rows` patch of unit-area regular hexagons, load axis x across the flats: two
/// edges of every cell are perpendicular to x. Odd rows are shifted by half a cell in +x.
/// Cells are numbered row by row from the bottom left; vertices in order of first use.
pub fn hexagonal_patch(cols: usize, rows: usize) -> Result<Tissue> {
    if cols == 0 || rows == 0 {
        return bad_param(format!("a hexagonal patch needs cols, rows >= 1, got {cols} x {rows}"));
    }
    let d = unit_hexagon_edge();
    // Integer lattice: x in units of sqrt(3) d / 2, y in units of d / 2.
    let (ux, uy) = (3f64.sqrt() * d / 2.0, d / 2.0);
    const CORNERS: [(i64, i64); 6] = [(1, 1), (0, 2), (-1, 1), (-1, -1), (0, -2), (1, -1)];
    let mut index: HashMap<(i64, i64), usize> = HashMap::new();
    let mut verts: Vec<Vec2> = Vec::new();
    let mut cells: Vec<Vec<usize>> = Vec::with_capacity(cols * rows);
    for j in 0..rows as i64 {
        for i in 0..cols as i64 {
            let (cx, cy) = (2 * i + (j & 1), 3 * j);
            let cell = CORNERS
                .iter()
                .map(|&(dx, dy)| {
                    let key = (cx + dx, cy + dy);
                    *index.entry(key).or_insert_with(|| {
                        verts.push(Vec2::new(key.0 as f64 * ux, key.1 as f64 * uy));
                        verts.len() - 1
                    })
                })
                .collect();
            cells.push(cell);
        }
    }
    Tissue::build(&verts, &cells)
}

/// A strip of length `length` (along x, the load axis) and width `width`, in sqrt(A0): the
/// hexagonal patch whose column and row counts come closest, i.e. round(L / sqrt(3) d) cells
/// per row and round(W / 1.5 d) rows, with d the unit hexagon's edge.
pub fn hexagonal_strip(length: f64, width: f64) -> Result<Tissue> {
    let (cols, rows) = strip_shape(length, width)?;
    hexagonal_patch(cols, rows)
}

/// Column and row counts of [`hexagonal_strip`].
pub fn strip_shape(length: f64, width: f64) -> Result<(usize, usize)> {
    for (name, v) in [("length", length), ("width", width)] {
        if !(v.is_finite() && v > 0.0) {
            return bad_param(format!("{name} must be finite and > 0, got {v}"));
        }
    }
    let d = unit_hexagon_edge();
    let cols = (length / (3f64.sqrt() * d)).round().max(1.0) as usize;
    let rows = (width / (1.5 * d)).round().max(1.0) as usize;
    if cols * rows > 50_000_000 {
        return bad_param(format!("a {cols} x {rows} strip is too large"));
    }
    Ok((cols, rows))
}
