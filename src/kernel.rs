//! The two covariance functions of the GIDRM (paper eqs. 2-3, `docs/model.md` section 2).
//!
//! Kernels are small `Copy` values holding their hyperparameters; they fill matrices
//! into caller-owned buffers so the objective's hot path allocates nothing, and they
//! return the parts (the RBF factor, the squared distances) that the gradient reuses.
//!
//! - Observation: `k_Y(x, x') = exp(-beta1/2 |x - x'|^2) + delta(x, x') / beta2`.
//! - Dynamics: `k_X(x, x') = alpha1 exp(-alpha2/2 |x - x'|^2) + alpha3 x.x' + delta(x, x') / alpha4`.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2};

/// Hyperparameters of the observation kernel (the paper's beta).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ObservationKernel {
    /// beta1: inverse squared width of the RBF.
    pub inv_width: f64,
    /// beta2: noise precision (the noise variance is 1 / beta2).
    pub precision: f64,
}

/// Hyperparameters of the dynamics kernel (the paper's alpha).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DynamicsKernel {
    /// alpha1: amplitude of the RBF part.
    pub rbf_amplitude: f64,
    /// alpha2: inverse squared width of the RBF part.
    pub rbf_inv_width: f64,
    /// alpha3: weight of the linear part.
    pub linear: f64,
    /// alpha4: noise precision.
    pub precision: f64,
}

impl Default for ObservationKernel {
    /// The original GPDM start: beta = [1, e].
    fn default() -> Self {
        Self { inv_width: 1.0, precision: std::f64::consts::E }
    }
}

impl Default for DynamicsKernel {
    /// The original GPDM start: alpha = [0.1, 1, 0.9, e].
    fn default() -> Self {
        Self { rbf_amplitude: 0.1, rbf_inv_width: 1.0, linear: 0.9, precision: std::f64::consts::E }
    }
}

/// Squared Euclidean distance between two rows.
#[inline]
pub fn sq_dist(a: ArrayView1<'_, f64>, b: ArrayView1<'_, f64>) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Fill `r2` (n x n) with the pairwise squared distances of the rows of `x`.
pub fn fill_sq_dists(x: ArrayView2<'_, f64>, r2: &mut Array2<f64>) {
    let (n, q) = x.dim();
    debug_assert_eq!(r2.dim(), (n, n));
    if let (Some(xs), true) = (x.as_slice(), r2.is_standard_layout()) {
        // Hot path: contiguous rows, no bounds checks in the inner loop.
        let out = r2.as_slice_mut().expect("standard layout");
        for i in 0..n {
            let xi = &xs[i * q..(i + 1) * q];
            out[i * n + i] = 0.0;
            for j in (i + 1)..n {
                let xj = &xs[j * q..(j + 1) * q];
                let d: f64 = xi.iter().zip(xj).map(|(a, b)| (a - b) * (a - b)).sum();
                out[i * n + j] = d;
                out[j * n + i] = d;
            }
        }
        return;
    }
    for i in 0..n {
        r2[[i, i]] = 0.0;
        let xi = x.row(i);
        for j in (i + 1)..n {
            let d = sq_dist(xi, x.row(j));
            r2[[i, j]] = d;
            r2[[j, i]] = d;
        }
    }
}

impl ObservationKernel {
    /// The hyperparameters as the vector [beta1, beta2].
    pub fn to_array(&self) -> [f64; 2] {
        [self.inv_width, self.precision]
    }

    /// Build from [beta1, beta2].
    pub fn from_array(b: [f64; 2]) -> Self {
        Self { inv_width: b[0], precision: b[1] }
    }

    /// Fill the kernel matrix `k` and its RBF factor `rbf` from squared distances `r2`.
    pub fn fill_matrix(&self, r2: &Array2<f64>, k: &mut Array2<f64>, rbf: &mut Array2<f64>) {
        let n = r2.nrows();
        let half = -0.5 * self.inv_width;
        for i in 0..n {
            rbf[[i, i]] = 1.0;
            k[[i, i]] = 1.0 + 1.0 / self.precision;
            for j in (i + 1)..n {
                let e = (half * r2[[i, j]]).exp();
                rbf[[i, j]] = e;
                rbf[[j, i]] = e;
                k[[i, j]] = e;
                k[[j, i]] = e;
            }
        }
    }

    /// The kernel matrix of the rows of `x` (noise on the diagonal).
    pub fn matrix(&self, x: ArrayView2<'_, f64>) -> Array2<f64> {
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x, &mut r2);
        let mut k = Array2::zeros((n, n));
        let mut rbf = Array2::zeros((n, n));
        self.fill_matrix(&r2, &mut k, &mut rbf);
        k
    }

    /// Cross-covariances k(a_i, b_j) between distinct points (no noise term).
    pub fn cross(&self, a: ArrayView2<'_, f64>, b: ArrayView2<'_, f64>) -> Array2<f64> {
        let half = -0.5 * self.inv_width;
        Array2::from_shape_fn((a.nrows(), b.nrows()), |(i, j)| (half * sq_dist(a.row(i), b.row(j))).exp())
    }

    /// k(x, x) including the noise: 1 + 1/beta2.
    pub fn self_covariance(&self) -> f64 {
        1.0 + 1.0 / self.precision
    }
}

impl DynamicsKernel {
    /// The hyperparameters as the vector [alpha1, alpha2, alpha3, alpha4].
    pub fn to_array(&self) -> [f64; 4] {
        [self.rbf_amplitude, self.rbf_inv_width, self.linear, self.precision]
    }

    /// Build from [alpha1, alpha2, alpha3, alpha4].
    pub fn from_array(a: [f64; 4]) -> Self {
        Self { rbf_amplitude: a[0], rbf_inv_width: a[1], linear: a[2], precision: a[3] }
    }

    /// Fill the kernel matrix `k`, the unit RBF factor `rbf` (exp(-alpha2/2 r^2)) and the
    /// Gram matrix `gram` (x_i . x_j) of the rows of `x`, given their squared distances.
    pub fn fill_matrix(
        &self,
        x: ArrayView2<'_, f64>,
        r2: &Array2<f64>,
        k: &mut Array2<f64>,
        rbf: &mut Array2<f64>,
        gram: &mut Array2<f64>,
    ) {
        let n = x.nrows();
        let half = -0.5 * self.rbf_inv_width;
        ndarray::linalg::general_mat_mul(1.0, &x, &x.t(), 0.0, gram);
        let noise = 1.0 / self.precision;
        for i in 0..n {
            rbf[[i, i]] = 1.0;
            k[[i, i]] = self.rbf_amplitude + self.linear * gram[[i, i]] + noise;
            for j in (i + 1)..n {
                let e = (half * r2[[i, j]]).exp();
                let v = self.rbf_amplitude * e + self.linear * gram[[i, j]];
                rbf[[i, j]] = e;
                rbf[[j, i]] = e;
                k[[i, j]] = v;
                k[[j, i]] = v;
            }
        }
    }

    /// The kernel matrix of the rows of `x` (noise on the diagonal).
    pub fn matrix(&self, x: ArrayView2<'_, f64>) -> Array2<f64> {
        let n = x.nrows();
        let mut r2 = Array2::zeros((n, n));
        fill_sq_dists(x, &mut r2);
        let (mut k, mut rbf, mut gram) = (Array2::zeros((n, n)), Array2::zeros((n, n)), Array2::zeros((n, n)));
        self.fill_matrix(x, &r2, &mut k, &mut rbf, &mut gram);
        k
    }

    /// Cross-covariances k(x, b_j) of one point against the rows of `b` (no noise term).
    pub fn cross_one(&self, x: ArrayView1<'_, f64>, b: ArrayView2<'_, f64>) -> Array1<f64> {
        let half = -0.5 * self.rbf_inv_width;
        Array1::from_iter(
            b.rows()
                .into_iter()
                .map(|bj| self.rbf_amplitude * (half * sq_dist(x, bj)).exp() + self.linear * x.dot(&bj)),
        )
    }
}
