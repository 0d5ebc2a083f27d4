//! The buffers of one objective evaluation, allocated once per `Objective` and reused
//! (the factors too), so repeated evaluations allocate nothing.

use ndarray::{Array2, ShapeBuilder};

use crate::linalg::Cholesky;

/// Preallocated buffers for one evaluation (sizes fixed by the layout).
#[derive(Debug)]
pub(super) struct Workspace {
    pub(super) x: Array2<f64>,
    // observation part (No x No unless noted)
    pub(super) xo: Array2<f64>,
    pub(super) r2: Array2<f64>,
    pub(super) rbf: Array2<f64>, // K_Y without its noise diagonal (added on the factor's copy)
    pub(super) chol: Cholesky,   // factor of K_Y, buffer reused across evaluations
    pub(super) g: Array2<f64>,   // G = dL/dK_Y (its upper triangle is what is read)
    pub(super) hx_o: Array2<f64>, // H Xo (No x q)
    pub(super) a: Array2<f64>,   // No x D, column-major (read so by the inverse's kernel)
    // dynamics part (Np x Np unless noted)
    pub(super) xin: Array2<f64>,
    pub(super) xout: Array2<f64>,
    pub(super) r2x: Array2<f64>,
    pub(super) kx: Array2<f64>, // K_X without its noise diagonal
    pub(super) rbfx: Array2<f64>,
    pub(super) gram: Array2<f64>,
    pub(super) cholx: Cholesky,    // factor of K_X
    pub(super) gx: Array2<f64>,    // Gx = dL/dK_X (upper triangle, as `g`)
    pub(super) hx_in: Array2<f64>, // Hx Xin (Np x q)
    pub(super) gx_in: Array2<f64>, // Gx Xin (Np x q)
    pub(super) b: Array2<f64>,     // Np x q, column-major as `a`
    pub(super) gradx: Array2<f64>, // N x q
    pub(super) max_jitter: f64,
    /// The latent geometry (gathered rows, squared distances, Gram matrix) is filled
    /// and, with every latent row fixed, never changes again.
    pub(super) geometry_ready: bool,
}

impl Workspace {
    /// Buffers for N = `base_x.nrows()` frames, `no` observed, `np` dynamics pairs, D = `d`.
    pub(super) fn new(base_x: &Array2<f64>, no: usize, np: usize, d: usize) -> Self {
        let (n, q) = base_x.dim();
        let z = |r, c| Array2::<f64>::zeros((r, c));
        Workspace {
            x: base_x.clone(),
            xo: z(no, q),
            r2: z(no, no),
            rbf: z(no, no),
            chol: Cholesky::empty(),
            g: z(no, no),
            hx_o: z(no, q),
            a: Array2::zeros((no, d).f()),
            xin: z(np, q),
            xout: z(np, q),
            r2x: z(np, np),
            kx: z(np, np),
            rbfx: z(np, np),
            gram: z(np, np),
            cholx: Cholesky::empty(),
            gx: z(np, np),
            hx_in: z(np, q),
            gx_in: z(np, q),
            b: Array2::zeros((np, q).f()),
            gradx: z(n, q),
            max_jitter: 0.0,
            geometry_ready: false,
        }
    }
}
