//! Per-cell mechanics (issue #23, docs/heterogeneity.md): each cell i may have its own area
//! stiffness k_i, preferred area a0_i, perimeter rigidity kappa_i and shape index chi_i, so that
//!
//!   E = sum_i [ k_i / 2 (a_i - a0_i)^2 + kappa_i / 2 (p_i - chi_i)^2 ],
//!
//! in the reference cell's units: k_i = K_A,i / K_A, a0_i = A0,i / A0,
//! kappa_i = K_P,i / (K_A A0), chi_i = P0,i / sqrt(A0). A parameter a cell does not set comes
//! from the [`VertexModel`] the energy is evaluated with (k = a0 = 1 and the model's kappa and
//! chi), so a tissue with no per-cell values is the scalar model of Eq (2).
//!
//! Bit for bit: with k_i = 1, a0_i = 1, kappa_i = kappa and chi_i = chi every formula here is
//! the scalar one's with exact factors of 1 (1 * x and x - 1 are the same doubles), so a tissue
//! whose per-cell values equal the model's gives the scalar model's results to the last bit; a
//! tissue with none set takes the scalar code path itself (the force kernel unchanged).
//!
//! The values belong to the cell (the graph's `Cell`), so they survive every transition: a T1
//! keeps its four cells, and neither a rupture (an edge with the outside on both sides removed)
//! nor a merge (a short boundary corner removed) creates or deletes a cell; each cell keeps its
//! own values through both.

use serde::{Deserialize, Serialize};

use crate::energy::VertexModel;
use crate::error::{CoreError, Result};

/// A cell's own parameters; `None` means the model's (k = 1, a0 = 1, the model's kappa, chi).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CellParams {
    /// k_i = K_A,i / K_A.
    pub area_stiffness: Option<f64>,
    /// a0_i = A0,i / A0.
    pub area0: Option<f64>,
    /// kappa_i = K_P,i / (K_A A0).
    pub kappa: Option<f64>,
    /// chi_i = P0,i / sqrt(A0).
    pub chi: Option<f64>,
}

/// The names of the four parameters, in the order of [`CellParams::as_array`].
pub const PARAMETER_NAMES: [&str; 4] = ["area_stiffness", "area0", "kappa", "chi"];

impl CellParams {
    /// Whether every parameter comes from the model.
    pub fn is_unset(&self) -> bool {
        self.as_array().iter().all(Option::is_none)
    }

    /// (k, a0, kappa, chi).
    pub fn as_array(&self) -> [Option<f64>; 4] {
        [self.area_stiffness, self.area0, self.kappa, self.chi]
    }

    pub fn from_array(a: [Option<f64>; 4]) -> Self {
        CellParams {
            area_stiffness: a[0],
            area0: a[1],
            kappa: a[2],
            chi: a[3],
        }
    }

    /// Refuse a value that is not finite, a negative one, and a zero preferred area; `cell`
    /// names the cell in the message.
    pub fn validate(&self, cell: usize) -> Result<()> {
        for (name, v) in PARAMETER_NAMES.iter().zip(self.as_array()) {
            let Some(v) = v else { continue };
            let positive = *name == "area0";
            if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
                let need = if positive { "> 0" } else { ">= 0" };
                return Err(CoreError::InvalidParameter(format!(
                    "cell {cell}: {name} must be finite and {need}, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// A cell's parameters resolved against a model: what the formulas use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellModel {
    pub k: f64,
    pub a0: f64,
    pub kappa: f64,
    pub chi: f64,
}

impl CellModel {
    /// The cell's energy k/2 (a - a0)^2 + kappa/2 (p - chi)^2 (Eq 2 with its own parameters).
    #[inline]
    pub fn energy(&self, area: f64, perimeter: f64) -> f64 {
        0.5 * (self.k * (area - self.a0).powi(2) + self.kappa * (perimeter - self.chi).powi(2))
    }

    /// de/da = k (a - a0).
    #[inline]
    pub fn pressure(&self, area: f64) -> f64 {
        self.k * (area - self.a0)
    }

    /// de/dp = kappa (p - chi).
    #[inline]
    pub fn tension(&self, perimeter: f64) -> f64 {
        self.kappa * (perimeter - self.chi)
    }
}

impl VertexModel {
    /// The scalar model as one cell's parameters (k = a0 = 1).
    #[inline]
    pub fn uniform(&self) -> CellModel {
        CellModel {
            k: 1.0,
            a0: 1.0,
            kappa: self.kappa,
            chi: self.chi,
        }
    }

    /// Cell parameters `p` resolved against this model.
    #[inline]
    pub fn resolve(&self, p: &CellParams) -> CellModel {
        CellModel {
            k: p.area_stiffness.unwrap_or(1.0),
            a0: p.area0.unwrap_or(1.0),
            kappa: p.kappa.unwrap_or(self.kappa),
            chi: p.chi.unwrap_or(self.chi),
        }
    }

    /// Cell `c`'s parameters resolved against this model, with `params` a mesh's per-cell
    /// table ([`crate::Mesh::cell_params`]; `None`: the scalar model).
    #[inline]
    pub fn cell_model(&self, params: Option<&[CellParams]>, c: usize) -> CellModel {
        match params {
            None => self.uniform(),
            Some(p) => self.resolve(&p[c]),
        }
    }
}
