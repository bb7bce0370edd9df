//! Reading and setting the cells' own parameters (crate::cell_params).

use crate::cell_params::{CellParams, PARAMETER_NAMES};
use crate::error::{CoreError, Result};

use super::Tissue;

impl Tissue {
    /// Every cell's own parameters, in dense cell order.
    pub fn cell_params(&self) -> Vec<CellParams> {
        self.cells.values().map(|c| c.params).collect()
    }

    /// Parameter `which` (0 k, 1 a0, 2 kappa, 3 chi; [`PARAMETER_NAMES`]) of every cell, in
    /// dense cell order: `Some(v)` sets it, `None` returns that cell's to the model's; no
    /// `values` at all returns every cell's. Bad values are refused naming the cell, and then
    /// nothing changes.
    pub fn set_cell_param(&mut self, which: usize, values: Option<&[Option<f64>]>) -> Result<()> {
        let Some(name) = PARAMETER_NAMES.get(which) else {
            return Err(CoreError::InvalidParameter(format!(
                "no cell parameter number {which} (0..4: {PARAMETER_NAMES:?})"
            )));
        };
        let n = self.cells.len();
        if let Some(v) = values {
            if v.len() != n {
                return Err(CoreError::InvalidParameter(format!(
                    "{name} has {} values but the tissue has {n} cells",
                    v.len()
                )));
            }
        }
        let mut all = self.cell_params();
        for (c, p) in all.iter_mut().enumerate() {
            let mut a = p.as_array();
            a[which] = values.and_then(|v| v[c]);
            *p = CellParams::from_array(a);
            p.validate(c)?;
        }
        for (cell, p) in self.cells.values_mut().zip(all) {
            cell.params = p;
        }
        // Only the mesh's parameter table changes: the topology and its dense order do not.
        let table = super::compile::cell_param_table(self);
        if let Some(m) = self.mesh.get_mut() {
            m.cell_params = table;
        }
        Ok(())
    }
}
