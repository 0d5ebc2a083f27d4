//! The buffers of one sparse evaluation, allocated once per `SparseObjective`: every
//! one is N x M, N x q, N x D or M x M, so memory is O(N M + N D). Per term there are
//! two N x M matrices (the kernel's RBF factor here, K_nm and then A in the bound);
//! distances, inner products and dF/dK_nm are never stored whole (the cross matrices'
//! row loops recompute the first two, dF/dK_nm goes through one block of rows).

use ndarray::Array2;

use super::bound::DtcBound;
use super::GRADIENT_BLOCK_ROWS;
use crate::kernel::CrossSums;

/// Preallocated buffers for one sparse evaluation (sizes fixed by the layout and M).
#[derive(Debug)]
pub(super) struct SparseWorkspace {
    pub(super) x: Array2<f64>,
    pub(super) z: Array2<f64>,
    pub(super) zt: Array2<f64>,    // q x M
    pub(super) gradx: Array2<f64>, // N x q
    pub(super) gradz: Array2<f64>, // M x q
    // the inducing points (M x M unless noted)
    pub(super) r2_mm: Array2<f64>,
    pub(super) gram_mm: Array2<f64>,
    pub(super) rbf_mm: Array2<f64>, // unit RBF factor of the term being evaluated
    pub(super) h_mm: Array2<f64>,
    pub(super) dz: Array2<f64>, // M x q
    pub(super) gz: Array2<f64>, // M x q
    // observation term (No x M unless noted)
    pub(super) xo: Array2<f64>, // No x q
    pub(super) e_o: Array2<f64>,
    pub(super) dx_o: Array2<f64>, // No x q
    pub(super) obs: DtcBound,
    // dynamics term (Np x M unless noted)
    pub(super) xin: Array2<f64>,  // Np x q
    pub(super) xout: Array2<f64>, // Np x q
    pub(super) e_x: Array2<f64>,
    pub(super) dx_in: Array2<f64>, // Np x q
    pub(super) dynb: DtcBound,
    // the chain rule through either cross matrix
    pub(super) g_block: Array2<f64>, // GRADIENT_BLOCK_ROWS x M, one block of dF/dK_nm
    pub(super) sums: CrossSums,
    pub(super) max_jitter: f64,
}

impl SparseWorkspace {
    /// Buffers for N = `base_x.nrows()` frames, `m` inducing points, `no` observed frames,
    /// `np` dynamics pairs and D = `d` channels.
    pub(super) fn new(base_x: &Array2<f64>, m: usize, no: usize, np: usize, d: usize) -> Self {
        let (n, q) = base_x.dim();
        let z = |r, c| Array2::<f64>::zeros((r, c));
        SparseWorkspace {
            x: base_x.clone(),
            z: z(m, q),
            zt: z(q, m),
            gradx: z(n, q),
            gradz: z(m, q),
            r2_mm: z(m, m),
            gram_mm: z(m, m),
            rbf_mm: z(m, m),
            h_mm: z(m, m),
            dz: z(m, q),
            gz: z(m, q),
            xo: z(no, q),
            e_o: z(no, m),
            dx_o: z(no, q),
            obs: DtcBound::new(no, m, d),
            xin: z(np, q),
            xout: z(np, q),
            e_x: z(np, m),
            dx_in: z(np, q),
            dynb: DtcBound::new(np, m, q),
            g_block: z(GRADIENT_BLOCK_ROWS.min(no.max(np)), m),
            sums: CrossSums::new(m, q),
            max_jitter: 0.0,
        }
    }
}
