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
/// (`floor((j + 1/2) N / m)`, which follow the latent path), a cluster that empties is
/// re-seeded at the point farthest from its centre (so centres that start equal, as on a
/// static pose, separate while there are distinct points left), and ties go to the lower
/// centre and the lower point.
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
        changed |= reseed_empty_clusters(latent, &mut centres, &mut assignment);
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

/// Move, for each empty cluster in turn, the point farthest from its centre into it
/// (the centre becomes that point); a cluster stays empty when every point sits on its
/// centre. Returns whether any point moved.
fn reseed_empty_clusters(
    latent: ArrayView2<'_, f64>,
    centres: &mut Array2<f64>,
    assignment: &mut [usize],
) -> bool {
    let m = centres.nrows();
    let mut counts = vec![0usize; m];
    for &j in assignment.iter() {
        counts[j] += 1;
    }
    let mut moved = false;
    for j in 0..m {
        if counts[j] > 0 {
            continue;
        }
        let farthest = (0..latent.nrows())
            .map(|i| (sq_dist(latent.row(i), centres.row(assignment[i])), i))
            .filter(|&(d, i)| d > 0.0 && counts[assignment[i]] > 1)
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
        if let Some((_, i)) = farthest {
            counts[assignment[i]] -= 1;
            counts[j] = 1;
            assignment[i] = j;
            centres.row_mut(j).assign(&latent.row(i));
            moved = true;
        }
    }
    moved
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

    /// Frames that stand still (a static pose) give equal starting centres; they must
    /// separate while there are enough distinct points.
    #[test]
    fn static_segment_gives_distinct_centres() {
        let x = Array2::from_shape_fn((40, 2), |(i, k)| {
            if i < 24 {
                0.5 * k as f64
            } else {
                ((i - 24) as f64 * 0.3 + k as f64).sin()
            }
        });
        let m = 10;
        let z = kmeans_inducing(x.view(), m).unwrap();
        for a in 0..m {
            for b in 0..a {
                assert!(sq_dist(z.row(a), z.row(b)) > 1e-12, "centres {a} and {b} equal: {z}");
            }
        }
        assert_eq!(z, kmeans_inducing(x.view(), m).unwrap());
    }
}
