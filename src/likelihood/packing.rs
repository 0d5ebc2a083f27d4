//! The parameter vector's shared bookkeeping: which latent rows are free, the checks
//! before an evaluation, and packing the free rows and ln hyperparameters (the head of
//! the dense and of the sparse objective's vector alike).

use ndarray::{Array2, ArrayView2};

use super::{Hyperparameters, N_HYPER};
use crate::error::{Error, Result};

/// Position of each latent row in the parameter vector (`None` = fixed), from the free
/// rows. Errors: [`Error::InvalidMask`] for a repeated row or one not below `n`.
pub(super) fn row_slots(free_rows: &[usize], n: usize) -> Result<Vec<Option<usize>>> {
    let mut row_slot = vec![None; n];
    for (k, &r) in free_rows.iter().enumerate() {
        match row_slot.get_mut(r) {
            Some(slot @ None) => *slot = Some(k),
            _ => {
                return Err(Error::InvalidMask(format!(
                    "free latent row {r} is repeated or not below {n} frames"
                )))
            }
        }
    }
    Ok(row_slot)
}

/// [`Error::Shape`] unless the parameter vector has `n_params` entries.
pub(super) fn check_len(n_params: usize, theta: &[f64]) -> Result<()> {
    if theta.len() != n_params {
        return Err(Error::Shape {
            what: "parameter vector",
            expected: format!("{n_params}"),
            got: format!("{}", theta.len()),
        });
    }
    Ok(())
}

/// The checks before an evaluation: the vector's length, the gradient buffer's, and
/// every parameter finite.
pub(super) fn check_theta_and_grad(
    n_params: usize,
    theta: &[f64],
    grad: Option<&[f64]>,
) -> Result<()> {
    check_len(n_params, theta)?;
    if let Some(g) = grad {
        if g.len() != theta.len() {
            return Err(Error::Shape {
                what: "gradient buffer",
                expected: format!("{}", theta.len()),
                got: format!("{}", g.len()),
            });
        }
    }
    if let Some(i) = theta.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "parameter vector", row: i, col: 0 });
    }
    Ok(())
}

/// Append the free latent rows of `x` (row-major) and ln of the hyperparameters: the
/// head of every GIDRM parameter vector.
pub(super) fn pack_rows_and_hyper(
    free_rows: &[usize],
    x: ArrayView2<'_, f64>,
    hyper: &Hyperparameters,
    theta: &mut Vec<f64>,
) {
    for &r in free_rows {
        theta.extend(x.row(r).iter());
    }
    theta.extend(hyper.to_array().iter().map(|v| v.ln()));
}

/// The inverse of [`pack_rows_and_hyper`]: writes the free rows into `x`, returns the
/// hyperparameters.
pub(super) fn unpack_rows_and_hyper(
    free_rows: &[usize],
    theta: &[f64],
    x: &mut Array2<f64>,
) -> Hyperparameters {
    let q = x.ncols();
    for (k, &r) in free_rows.iter().enumerate() {
        for j in 0..q {
            x[[r, j]] = theta[k * q + j];
        }
    }
    let off = free_rows.len() * q;
    let mut h = [0.0; N_HYPER];
    for (i, v) in h.iter_mut().enumerate() {
        *v = theta[off + i].exp();
    }
    Hyperparameters::from_array(h)
}
