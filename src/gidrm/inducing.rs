//! Where the inducing points of a sparse fit start: k-means on the starting latent
//! points (the PCA start), so that they cover the latent path where the data are.

use ndarray::{Array2, ArrayView2};

use crate::error::{check_input, Result};
use crate::likelihood::sparse::check_inducing_count;
use crate::numeric::sq_dist;

/// Most Lloyd iterations of [`kmeans_inducing`]; it stops earlier once no point changes
/// cluster.
pub const KMEANS_MAX_ITERATIONS: usize = 50;

/// `m` inducing points by k-means (Lloyd's iterations) on the rows of `latent` (N x q).
/// Deterministic: the centres start at the frames evenly spaced in time
/// (`floor((j + 1/2) N / m)`, which follow the latent path), a cluster that empties keeps
/// its centre, and ties go to the lower centre.
///
/// Errors: [`crate::Error::InvalidParameter`] unless 1 <= m <= N, [`crate::Error::NonFinite`]
/// for a non-finite latent point.
pub fn kmeans_inducing(latent: ArrayView2<'_, f64>, m: usize) -> Result<Array2<f64>> {
    let (n, q) = latent.dim();
    check_inducing_count(m, n)?;
    check_input("latent points for the inducing start", latent)?;
    let mut centres = Array2::zeros((m, q));
    for j in 0..m {
        centres.row_mut(j).assign(&latent.row((2 * j + 1) * n / (2 * m)));
    }
    let mut assignment = vec![usize::MAX; n];
    for _ in 0..KMEANS_MAX_ITERATIONS {
        let mut changed = false;
        for (i, xi) in latent.rows().into_iter().enumerate() {
            let nearest = (0..m)
                .map(|j| (sq_dist(xi, centres.row(j)), j))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                .map_or(0, |(_, j)| j);
            changed |= assignment[i] != nearest;
            assignment[i] = nearest;
        }
        if !changed {
            break;
        }
        let mut sums = Array2::<f64>::zeros((m, q));
        let mut counts = vec![0usize; m];
        for (i, &j) in assignment.iter().enumerate() {
            let mut row = sums.row_mut(j);
            row += &latent.row(i);
            counts[j] += 1;
        }
        for (j, &c) in counts.iter().enumerate() {
            if c > 0 {
                centres.row_mut(j).assign(&(&sums.row(j) / c as f64));
            }
        }
    }
    Ok(centres)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kmeans_finds_separated_clusters_and_is_deterministic() {
        let x = Array2::from_shape_fn((30, 2), |(i, k)| {
            let c = (i / 10) as f64 * 5.0;
            c + 0.01 * ((i * 7 + k * 3) % 5) as f64
        });
        let z = kmeans_inducing(x.view(), 3).unwrap();
        for j in 0..3 {
            assert!((z[[j, 0]] - 5.0 * j as f64).abs() < 0.05, "{z}");
        }
        assert_eq!(z, kmeans_inducing(x.view(), 3).unwrap());
        assert!(kmeans_inducing(x.view(), 0).is_err());
        assert!(kmeans_inducing(x.view(), 31).is_err());
        assert_eq!(kmeans_inducing(x.view(), 30).unwrap(), x);
    }
}
