//! Where a fit starts: the whitened PCA of the observed frames, missing frames'
//! latent points interpolated between their observed neighbours.

use ndarray::{s, Array1, Array2, ArrayView2};

use super::training::segment_ranges;
use crate::error::{Error, Result};
use crate::linalg::symmetric_eigen_descending;

/// Whitened PCA of the rows of `yc` (already centred): q columns of unit variance
/// (sample variance, divisor N - 1, as the original code's `cov`).
///
/// Errors: [`Error::TooFewFrames`] for fewer than 2 rows, [`Error::InvalidParameter`]
/// for q = 0 or more components than channels, [`Error::NonFinite`].
pub fn whitened_pca(yc: ArrayView2<'_, f64>, q: usize) -> Result<Array2<f64>> {
    let n = yc.nrows();
    if n < 2 {
        return Err(Error::TooFewFrames { what: "PCA", needed: 2, got: n });
    }
    if q == 0 || q > yc.ncols() {
        return Err(Error::InvalidParameter {
            name: "latent_dim",
            value: q.to_string(),
            reason: "PCA needs 1 <= q <= the number of channels",
        });
    }
    crate::error::check_finite("PCA input", yc)?;
    let cov = yc.t().dot(&yc) / (n as f64 - 1.0);
    let (vals, vecs) = symmetric_eigen_descending(cov.view())?;
    let mut x = yc.dot(&vecs.slice(s![.., ..q]));
    for j in 0..q {
        let v = vals[j].max(1e-12 * vals[0].abs().max(1e-300));
        x.column_mut(j).mapv_inplace(|e| e / v.sqrt());
    }
    Ok(x)
}

/// Latent points for every frame from the points of the observed ones: missing frames
/// are interpolated linearly between the nearest observed frames of their segment (held
/// at the nearest one at a segment's edge). `observed_latent` has one row per observed
/// frame, in order.
///
/// Errors: [`Error::Shape`] for a row count that is not the number of observed frames,
/// [`Error::InvalidMask`] for bad segment starts.
pub fn interpolate_missing_latent(
    observed_latent: ArrayView2<'_, f64>,
    missing: &[bool],
    segment_starts: &[usize],
) -> Result<Array2<f64>> {
    let n = missing.len();
    let q = observed_latent.ncols();
    let n_obs = missing.iter().filter(|m| !**m).count();
    if observed_latent.nrows() != n_obs {
        return Err(Error::Shape {
            what: "latent points of the observed frames",
            expected: format!("{n_obs} rows (one per observed frame)"),
            got: format!("{}x{}", observed_latent.nrows(), q),
        });
    }
    let segments = segment_ranges(n, segment_starts)?;
    let mut x = Array2::zeros((n, q));
    let mut k = 0;
    for (i, &is_missing) in missing.iter().enumerate() {
        if !is_missing {
            x.row_mut(i).assign(&observed_latent.row(k));
            k += 1;
        }
    }
    for (start, end) in segments {
        let mut t = start;
        while t < end {
            if !missing[t] {
                t += 1;
                continue;
            }
            let gap_start = t;
            while t < end && missing[t] {
                t += 1;
            }
            let before = (gap_start > start).then(|| gap_start - 1);
            let after = (t < end).then_some(t);
            for i in gap_start..t {
                let row = match (before, after) {
                    (Some(a), Some(b)) => {
                        let f = (i - a) as f64 / (b - a) as f64;
                        &x.row(a) * (1.0 - f) + &x.row(b) * f
                    }
                    (Some(a), None) => x.row(a).to_owned(),
                    (None, Some(b)) => x.row(b).to_owned(),
                    (None, None) => Array1::zeros(q),
                };
                x.row_mut(i).assign(&row);
            }
        }
    }
    Ok(x)
}
/// Starting latent points for data with an entry mask (`true` = missing): complete
/// frames at `complete_latent` (one row per complete frame, in order), each partly
/// observed frame at the point of the complete frame nearest to it in its observed
/// channels (a straight line through latent space would cut across the motion's cycle),
/// whole missing frames interpolated between their neighbours.
///
/// Errors: as [`interpolate_missing_latent`]; [`Error::Shape`] for a mask of another size.
pub fn start_with_entry_mask(
    complete_latent: ArrayView2<'_, f64>,
    y: ArrayView2<'_, f64>,
    mask: ndarray::ArrayView2<'_, bool>,
    segment_starts: &[usize],
) -> Result<Array2<f64>> {
    if mask.dim() != y.dim() {
        return Err(Error::Shape {
            what: "entry mask",
            expected: format!("{}x{} (frames x channels)", y.nrows(), y.ncols()),
            got: format!("{}x{}", mask.nrows(), mask.ncols()),
        });
    }
    let incomplete: Vec<bool> = mask.rows().into_iter().map(|r| r.iter().any(|m| *m)).collect();
    let whole: Vec<bool> = mask.rows().into_iter().map(|r| r.iter().all(|m| *m)).collect();
    let mut x = interpolate_missing_latent(complete_latent, &incomplete, segment_starts)?;
    let complete: Vec<usize> = (0..y.nrows()).filter(|&t| !incomplete[t]).collect();
    for t in (0..y.nrows()).filter(|&t| incomplete[t] && !whole[t]) {
        let distance = |r: usize| -> f64 {
            (0..y.ncols()).filter(|&c| !mask[[t, c]]).map(|c| (y[[t, c]] - y[[r, c]]).powi(2)).sum()
        };
        let nearest = complete.iter().copied().min_by(|&a, &b| distance(a).total_cmp(&distance(b)));
        if let Some(r) = nearest {
            let row = x.row(r).to_owned();
            x.row_mut(t).assign(&row);
        }
    }
    let kept: Vec<usize> = (0..y.nrows()).filter(|&t| !whole[t]).collect();
    interpolate_missing_latent(x.select(ndarray::Axis(0), &kept).view(), &whole, segment_starts)
}
