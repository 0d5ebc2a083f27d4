//! The PCA intercorrelation reconstruction of missing channels (Gløersen & Federolf
//! 2016, "Predicting missing marker trajectories in human motion data using marker
//! intercorrelations", PLoS ONE 11(3): e0152616): the baseline that people who clean
//! capture compare a partial-gap filler against.
//!
//! On the same take: every channel is centred and scaled to unit variance over the
//! complete frames; a PCA of those frames keeps the components explaining
//! [`PcaIntercorrelation::variance_kept`] of the variance (never more than a frame's
//! observed channels); each incomplete frame's component scores are the least-squares
//! fit to its observed channels, and its missing channels are the reconstruction from
//! those scores. Then the PCA is redone on every frame (the reconstructed ones
//! included) and the reconstruction repeated, [`PcaIntercorrelation::iterations`]
//! times. The paper's distance weighting of markers has no counterpart for joint-angle
//! channels and is left out.

use ndarray::{Array1, Array2, ArrayView2, Axis};

use crate::error::{Error, Result};
use crate::linalg::{symmetric_eigen_descending, Cholesky};

/// The PCA intercorrelation reconstruction (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcaIntercorrelation {
    /// Share of the variance the kept components explain (0 < v <= 1).
    pub variance_kept: f64,
    /// PCA-and-reconstruction rounds after the first (0 = the complete frames' PCA only).
    pub iterations: usize,
}

impl Default for PcaIntercorrelation {
    /// 99 % of the variance, 5 refinement rounds.
    fn default() -> Self {
        Self { variance_kept: 0.99, iterations: 5 }
    }
}

impl PcaIntercorrelation {
    /// `y` (frames x channels) with its missing entries (`mask`, `true` = missing)
    /// reconstructed; observed entries are returned unchanged and missing ones never read.
    ///
    /// # Errors
    /// [`Error::Shape`] for a mask of another size, [`Error::InvalidParameter`] for a
    /// variance share outside (0, 1], [`Error::InvalidMask`] for a frame with nothing
    /// observed (fill whole missing frames with a gap filler first) or fewer than 2
    /// complete frames.
    pub fn fill(&self, y: ArrayView2<'_, f64>, mask: ArrayView2<'_, bool>) -> Result<Array2<f64>> {
        self.check(y, mask)?;
        let (n, d) = y.dim();
        let complete: Vec<usize> = (0..n).filter(|&t| mask.row(t).iter().all(|m| !*m)).collect();
        let yc = y.select(Axis(0), &complete);
        let mean = yc.mean_axis(Axis(0)).unwrap_or_else(|| Array1::zeros(d));
        let sd = yc.std_axis(Axis(0), 0.0).mapv(|s| if s > 1e-12 { s } else { 1.0 });
        let mut z = (&y - &mean) / &sd;
        for ((t, c), v) in z.indexed_iter_mut() {
            if mask[[t, c]] {
                *v = 0.0;
            }
        }
        let mut basis = components(z.select(Axis(0), &complete).view(), self.variance_kept)?;
        for round in 0..=self.iterations {
            reconstruct(&mut z, mask, basis.view())?;
            if round < self.iterations {
                basis = components(z.view(), self.variance_kept)?;
            }
        }
        let mut out = y.to_owned();
        for ((t, c), v) in out.indexed_iter_mut() {
            if mask[[t, c]] {
                *v = z[[t, c]] * sd[c] + mean[c];
            }
        }
        Ok(out)
    }

    fn check(&self, y: ArrayView2<'_, f64>, mask: ArrayView2<'_, bool>) -> Result<()> {
        if mask.dim() != y.dim() {
            return Err(Error::Shape {
                what: "PCA intercorrelation mask",
                expected: format!("{:?} (frames x channels, as the data)", y.dim()),
                got: format!("{:?}", mask.dim()),
            });
        }
        if !(self.variance_kept > 0.0 && self.variance_kept <= 1.0) {
            return Err(Error::InvalidParameter {
                name: "variance_kept",
                value: self.variance_kept.to_string(),
                reason: "the share of variance kept must be in (0, 1]",
            });
        }
        if let Some(t) = (0..y.nrows()).find(|&t| mask.row(t).iter().all(|m| *m)) {
            return Err(Error::InvalidMask(format!(
                "frame {t} has no observed channel: PCA intercorrelation needs some; fill whole missing frames first"
            )));
        }
        let complete = (0..y.nrows()).filter(|&t| mask.row(t).iter().all(|m| !*m)).count();
        if complete < 2 {
            return Err(Error::InvalidMask(format!(
                "{complete} complete frames: PCA intercorrelation needs at least 2"
            )));
        }
        crate::error::check_input(
            "PCA intercorrelation data (observed entries)",
            {
                let mut v = y.to_owned();
                v.zip_mut_with(&mask, |x, &m| {
                    if m {
                        *x = 0.0;
                    }
                });
                v
            }
            .view(),
        )
    }
}

/// The principal directions (channels x k) of the rows of `z` (already centred and
/// scaled) explaining `share` of the variance.
fn components(z: ArrayView2<'_, f64>, share: f64) -> Result<Array2<f64>> {
    let cov = z.t().dot(&z) / z.nrows().max(1) as f64;
    let (values, vectors) = symmetric_eigen_descending(cov.view())?;
    let total: f64 = values.iter().map(|v| v.max(0.0)).sum();
    let mut k = 0;
    let mut acc = 0.0;
    while k < values.len() && (acc < share * total || k == 0) {
        acc += values[k].max(0.0);
        k += 1;
    }
    Ok(vectors.slice(ndarray::s![.., ..k]).to_owned())
}

/// Each incomplete row of `z`: scores by least squares on its observed channels (at
/// most as many components as observed channels), missing channels from the scores.
fn reconstruct(
    z: &mut Array2<f64>,
    mask: ArrayView2<'_, bool>,
    basis: ArrayView2<'_, f64>,
) -> Result<()> {
    for t in 0..z.nrows() {
        let obs: Vec<usize> = (0..z.ncols()).filter(|&c| !mask[[t, c]]).collect();
        if obs.len() == z.ncols() {
            continue;
        }
        let k = basis.ncols().min(obs.len());
        let p = basis.select(Axis(0), &obs).slice(ndarray::s![.., ..k]).to_owned();
        let yo = Array1::from_iter(obs.iter().map(|&c| z[[t, c]]));
        let mut normal = p.t().dot(&p);
        normal.diag_mut().mapv_inplace(|v| v + 1e-9);
        let scores = Cholesky::factor(normal.view(), "PCA intercorrelation normal equations")?
            .solve_vec(&p.t().dot(&yo))?;
        for c in (0..z.ncols()).filter(|&c| mask[[t, c]]) {
            z[[t, c]] = basis.row(c).slice(ndarray::s![..k]).dot(&scores);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Channels that are linear mixtures of two sources: a missing channel is recovered
    /// from the others almost exactly, far better than its mean.
    #[test]
    fn recovers_a_channel_of_a_low_rank_motion() {
        let n = 200;
        let y = Array2::from_shape_fn((n, 6), |(t, c)| {
            let (a, b) = ((t as f64 * 0.1).sin(), (t as f64 * 0.037).cos());
            (c as f64 + 1.0) * a + (3.0 - c as f64) * b + 0.5 * c as f64
        });
        let mut mask = Array2::from_elem((n, 6), false);
        for t in 50..120 {
            mask[[t, 2]] = true;
            mask[[t, 5]] = true;
        }
        let out = PcaIntercorrelation::default().fill(y.view(), mask.view()).unwrap();
        let err: f64 = (50..120).map(|t| (out[[t, 2]] - y[[t, 2]]).abs()).fold(0.0, f64::max);
        assert!(err < 1e-3, "largest error {err}");
        assert_eq!(out.row(10), y.row(10));
        assert_eq!(out[[60, 0]].to_bits(), y[[60, 0]].to_bits());
    }

    #[test]
    fn a_frame_with_nothing_observed_is_refused() {
        let y = Array2::<f64>::zeros((10, 3));
        let mut mask = Array2::from_elem((10, 3), false);
        mask.row_mut(4).fill(true);
        let e = PcaIntercorrelation::default().fill(y.view(), mask.view()).unwrap_err();
        assert!(e.to_string().contains("frame 4"), "{e}");
    }
}
