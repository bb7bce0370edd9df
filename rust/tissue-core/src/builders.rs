//! Tissue builders: regular hexagonal strips in the paper's orientation, and periodic
//! hexagonal lattices (docs/periodic.md).

use std::collections::HashMap;

use crate::error::{bad_param, Result};
use crate::geometry::Vec2;
use crate::graph::{Shift, Tissue};

/// Memory a built and relaxed tissue needs per cell, bytes: the graph, the flat mesh and the
/// solver's and force kernel's scratch (875 B per cell measured at 1e6 cells,
/// docs/performance.md), rounded up. Builders refuse a request whose estimate cannot be
/// allocated rather than let an allocation failure abort the process.
pub const BYTES_PER_CELL: u64 = 900;

/// The largest lattice the builders make: vertex and half-edge numbers must fit in u32 (about
/// 2 vertices and 6 half-edges per cell), and 5e7 cells already need ~45 GB.
pub const MAX_CELLS: u64 = 50_000_000;

/// `cols * rows` cells, or an error when the product overflows or exceeds [`MAX_CELLS`], or
/// when the memory the tissue would need ([`BYTES_PER_CELL`] per cell) cannot be reserved:
/// `try_reserve` of the whole estimate (given back at once; nothing is touched) fails where a
/// later allocation would abort.
pub fn check_lattice_size(what: &str, cols: usize, rows: usize) -> Result<usize> {
    let cells = (cols as u64).checked_mul(rows as u64);
    let bytes = cells.and_then(|c| c.checked_mul(BYTES_PER_CELL));
    match (cells, bytes) {
        (Some(c), Some(b)) if c <= MAX_CELLS => {
            let mut probe: Vec<u8> = Vec::new();
            if probe.try_reserve_exact(b as usize).is_err() {
                return bad_param(format!(
                    "a {cols} x {rows} {what} ({c} cells) would need about {:.1} GB, which \
                     cannot be allocated here",
                    b as f64 / 1e9
                ));
            }
            Ok(c as usize)
        }
        _ => bad_param(format!(
            "a {cols} x {rows} {what} is too large: at most {MAX_CELLS} cells (about {} GB) are \
             supported",
            MAX_CELLS * BYTES_PER_CELL / 1_000_000_000
        )),
    }
}

/// Edge length of the regular hexagon of unit area: (3 sqrt 3 / 2) d^2 = 1.
pub fn unit_hexagon_edge() -> f64 {
    (2.0 / (3.0 * 3f64.sqrt())).sqrt()
}

/// A `cols` x `rows` patch of unit-area regular hexagons, load axis x across the flats: two
/// edges of every cell are perpendicular to x. Odd rows are shifted by half a cell in +x.
/// Cells are numbered row by row from the bottom left; vertices in order of first use.
pub fn hexagonal_patch(cols: usize, rows: usize) -> Result<Tissue> {
    if cols == 0 || rows == 0 {
        return bad_param(format!(
            "a hexagonal patch needs cols, rows >= 1, got {cols} x {rows}"
        ));
    }
    let n_cells = check_lattice_size("hexagonal patch", cols, rows)?;
    let d = unit_hexagon_edge();
    // Integer lattice: x in units of sqrt(3) d / 2, y in units of d / 2.
    let (ux, uy) = (3f64.sqrt() * d / 2.0, d / 2.0);
    const CORNERS: [(i64, i64); 6] = [(1, 1), (0, 2), (-1, 1), (-1, -1), (0, -2), (1, -1)];
    // Vertex numbers on the lattice points x in [-1, 2 cols], y in [-2, 3 rows - 1]: a dense
    // grid is a quarter of the memory of a hash map and as fast.
    let (w, h) = (2 * cols + 2, 3 * rows + 2);
    let mut index = vec![u32::MAX; w * h];
    let mut verts: Vec<Vec2> = Vec::with_capacity(2 * (n_cells + cols + rows));
    let mut cells: Vec<[usize; 6]> = Vec::with_capacity(n_cells);
    for j in 0..rows as i64 {
        for i in 0..cols as i64 {
            let (cx, cy) = (2 * i + (j & 1), 3 * j);
            cells.push(CORNERS.map(|(dx, dy)| {
                let (x, y) = (cx + dx, cy + dy);
                let slot = &mut index[(x + 1) as usize + w * (y + 2) as usize];
                if *slot == u32::MAX {
                    *slot = verts.len() as u32;
                    verts.push(Vec2::new(x as f64 * ux, y as f64 * uy));
                }
                *slot as usize
            }));
        }
    }
    drop(index);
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
    // Counts beyond MAX_CELLS are refused by size, before a cast could saturate.
    let count = |x: f64| x.round().clamp(1.0, (MAX_CELLS + 1) as f64) as usize;
    let (cols, rows) = (count(length / (3f64.sqrt() * d)), count(width / (1.5 * d)));
    check_lattice_size("strip", cols, rows)?;
    Ok((cols, rows))
}

/// A periodic `cols` x `rows` lattice of unit-area regular hexagons in the paper's orientation
/// (two edges of every cell perpendicular to x; odd rows shifted by half a cell in +x) on the
/// box (cols sqrt(3) d, rows 1.5 d), d the unit hexagon's edge. `rows` must be even (the row
/// shift repeats every two rows) and `cols`, `rows` >= 2. The box boundaries are placed so that
/// only oblique edges cross them: the edges perpendicular to x, which shorten under load along
/// x, all have image shift zero. Cells are numbered row by row from the bottom left.
pub fn hexagonal_periodic(cols: usize, rows: usize) -> Result<Tissue> {
    periodic_lattice(cols, rows, false)
}

/// The same lattice turned by 90 degrees: two edges of every cell *parallel* to x (the lattice
/// after the zigzag-to-armchair transition, Sec 4.1.3). `cols` columns of cells along x (even,
/// adjacent columns offset by half a cell in y), `rows` cells per column (>= 2), box
/// (cols 1.5 d, rows sqrt(3) d).
pub fn hexagonal_periodic_rotated(cols: usize, rows: usize) -> Result<Tissue> {
    periodic_lattice(rows, cols, true)
}

/// The periodic lattice on the integer grid of [`hexagonal_patch`]; `rotated` maps the paper
/// orientation (X, Y) to (Y, X) and reverses each cell so it stays counterclockwise.
fn periodic_lattice(cols: usize, rows: usize, rotated: bool) -> Result<Tissue> {
    let (what, c_name, r_name) = if rotated {
        ("rotated periodic", "rows", "cols")
    } else {
        ("periodic", "cols", "rows")
    };
    if cols < 2 || rows < 2 || rows & 1 == 1 {
        return bad_param(format!(
            "a {what} hexagonal lattice needs {c_name} >= 2 and an even {r_name} >= 2, got \
             {c_name} = {cols}, {r_name} = {rows}"
        ));
    }
    let n_cells = check_lattice_size(&format!("{what} lattice"), cols, rows)?;
    let d = unit_hexagon_edge();
    let (ux, uy) = (3f64.sqrt() * d / 2.0, d / 2.0);
    let (px, py) = (2 * cols as i64, 3 * rows as i64); // periods on the integer grid
    const CORNERS: [(i64, i64); 6] = [(1, 1), (0, 2), (-1, 1), (-1, -1), (0, -2), (1, -1)];
    let mut index: HashMap<(i64, i64), usize> = HashMap::new();
    let mut verts: Vec<Vec2> = Vec::new();
    let mut cells: Vec<Vec<i64>> = Vec::with_capacity(n_cells);
    let mut images: Vec<Vec<Shift>> = Vec::with_capacity(n_cells);
    for j in 0..rows as i64 {
        for i in 0..cols as i64 {
            let (cx, cy) = (2 * i + (j & 1), 3 * j);
            let mut cell = Vec::with_capacity(6);
            let mut img = Vec::with_capacity(6);
            for &(dx, dy) in &CORNERS {
                let (kx, ky) = (cx + dx, cy + dy);
                // x wraps on [0, px) (vertical edges sit at integer x, so none crosses), y on
                // [-1, py - 1) (the cut at y = -1.5 crosses oblique edges only).
                let (ix, iy) = (kx.div_euclid(px), (ky + 1).div_euclid(py));
                let key = (kx - ix * px, ky - iy * py);
                let v = *index.entry(key).or_insert_with(|| {
                    verts.push(Vec2::new(key.0 as f64 * ux, key.1 as f64 * uy));
                    verts.len() - 1
                });
                cell.push(v as i64);
                img.push([ix as i32, iy as i32]);
            }
            cells.push(cell);
            images.push(img);
        }
    }
    let mut box_len = Vec2::new(px as f64 * ux, py as f64 * uy);
    if rotated {
        for v in &mut verts {
            *v = Vec2::new(v.y, v.x);
        }
        for (c, img) in cells.iter_mut().zip(&mut images) {
            c.reverse();
            img.reverse();
            for s in img.iter_mut() {
                *s = [s[1], s[0]];
            }
        }
        box_len = Vec2::new(box_len.y, box_len.x);
    }
    Tissue::from_periodic_polygons(&verts, &cells, &images, box_len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_that_overflow_or_exceed_the_cap_are_errors() {
        for (c, r) in [
            (usize::MAX, 2),
            (1 << 32, 1 << 32),
            (100_000, 100_000),
            (MAX_CELLS as usize + 1, 1),
        ] {
            assert!(hexagonal_patch(c, r).is_err(), "{c} x {r}");
        }
        assert!(hexagonal_periodic(1 << 32, 1 << 32).is_err());
        assert!(strip_shape(1e300, 1e300).is_err());
        assert!(strip_shape(f64::MAX, 1.0).is_err());
        assert_eq!(check_lattice_size("patch", 3, 4).unwrap(), 12);
    }
}
