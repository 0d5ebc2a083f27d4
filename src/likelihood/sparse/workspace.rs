//! The buffers of one sparse evaluation, allocated once per `SparseObjective`: every
//! one is N x M, N x q, N x D or M x M, so memory is O(N M + N D). Per term there are
//! two N x M matrices (the kernel's RBF factor here, K_nm and then A in the bound);
//! distances, inner products and dF/dK_nm are never stored whole (the cross matrices'
//! row loops recompute the first two, dF/dK_nm goes through one block of rows).
//!
//! The two terms own disjoint buffers ([`TermScratch`] each) and only read the shared
//! [`Geometry`], so they can run on two threads; each leaves its gradient contributions
//! in its own buffers, summed into `gradx` and `gradz` afterwards in one fixed order.

use ndarray::Array2;

use super::bound::DtcBound;
use super::GRADIENT_BLOCK_ROWS;
use crate::kernel::CrossSums;

/// The points both terms read: X, the inducing points Z and their M x M geometry.
#[derive(Debug)]
pub(super) struct Geometry {
    pub(super) x: Array2<f64>,
    pub(super) z: Array2<f64>,
    pub(super) zt: Array2<f64>, // q x M
    pub(super) r2_mm: Array2<f64>,
    pub(super) gram_mm: Array2<f64>,
}

/// One term's scratch for its chain rule, and its two dL/dZ contributions (through
/// K_nm and through K_mm), kept apart so that they are added in the one-thread order.
#[derive(Debug)]
pub(super) struct TermScratch {
    pub(super) rbf_mm: Array2<f64>,   // unit RBF factor of the term's K_mm
    pub(super) dz_cross: Array2<f64>, // M x q
    pub(super) dz_inducing: Array2<f64>, // M x q
    pub(super) gz: Array2<f64>,       // M x q
    pub(super) g_block: Array2<f64>,  // GRADIENT_BLOCK_ROWS x M, one block of dF/dK_nm
    pub(super) sums: CrossSums,
}

impl TermScratch {
    fn new(rows: usize, m: usize, q: usize) -> Self {
        let z = |r, c| Array2::<f64>::zeros((r, c));
        Self {
            rbf_mm: z(m, m),
            dz_cross: z(m, q),
            dz_inducing: z(m, q),
            gz: z(m, q),
            g_block: z(GRADIENT_BLOCK_ROWS.min(rows), m),
            sums: CrossSums::new(m, q),
        }
    }
}

/// The observation term's buffers (No x M unless noted).
#[derive(Debug)]
pub(super) struct ObservationBuffers {
    pub(super) xo: Array2<f64>, // No x q
    pub(super) e_o: Array2<f64>,
    pub(super) dx_o: Array2<f64>, // No x q
    pub(super) bound: DtcBound,
    pub(super) s: TermScratch,
}

/// The dynamics term's buffers (Np x M unless noted).
#[derive(Debug)]
pub(super) struct DynamicsBuffers {
    pub(super) xin: Array2<f64>,  // Np x q
    pub(super) xout: Array2<f64>, // Np x q
    pub(super) e_x: Array2<f64>,
    pub(super) dx_in: Array2<f64>, // Np x q
    pub(super) bound: DtcBound,
    pub(super) s: TermScratch,
}

/// Preallocated buffers for one sparse evaluation (sizes fixed by the layout and M).
#[derive(Debug)]
pub(super) struct SparseWorkspace {
    pub(super) geo: Geometry,
    pub(super) gradx: Array2<f64>, // N x q
    pub(super) gradz: Array2<f64>, // M x q
    pub(super) obs: ObservationBuffers,
    pub(super) dynamics: DynamicsBuffers,
    pub(super) max_jitter: f64,
}

impl SparseWorkspace {
    /// Buffers for N = `base_x.nrows()` frames, `m` inducing points, `no` observed frames,
    /// `np` dynamics pairs and D = `d` channels.
    pub(super) fn new(base_x: &Array2<f64>, m: usize, no: usize, np: usize, d: usize) -> Self {
        let (n, q) = base_x.dim();
        let z = |r, c| Array2::<f64>::zeros((r, c));
        SparseWorkspace {
            geo: Geometry {
                x: base_x.clone(),
                z: z(m, q),
                zt: z(q, m),
                r2_mm: z(m, m),
                gram_mm: z(m, m),
            },
            gradx: z(n, q),
            gradz: z(m, q),
            obs: ObservationBuffers {
                xo: z(no, q),
                e_o: z(no, m),
                dx_o: z(no, q),
                bound: DtcBound::new(no, m, d),
                s: TermScratch::new(no, m, q),
            },
            dynamics: DynamicsBuffers {
                xin: z(np, q),
                xout: z(np, q),
                e_x: z(np, m),
                dx_in: z(np, q),
                bound: DtcBound::new(np, m, q),
                s: TermScratch::new(np, m, q),
            },
            max_jitter: 0.0,
        }
    }
}
