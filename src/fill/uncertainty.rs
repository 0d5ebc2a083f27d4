//! The predictive standard deviation of a model-filled entry ([`super::Filled::sd`]):
//! f's posterior variance at the frame's latent point, scaled so that its level matches
//! the error the same prediction makes on occlusions simulated in the window's own
//! complete frames (`variance_scale`), plus the spread a whole missing frame's latent
//! uncertainty adds (`latent_spread`); and its per-gap summary ([`ChannelSd`]). See
//! `docs/model.md` 2.1.

use ndarray::{Array1, Array2, ArrayView2, Axis};

use crate::gidrm::{GidrmModel, LatentSearchCost};
use crate::Result;

/// Most simulated occlusions per window in [`held_out_error`].
const HELD_OUT_BLOCKS: usize = 4;
/// Fewest complete frames the held-out fit keeps besides a simulated occlusion.
const HELD_OUT_MIN_TRAINING: usize = 10;
/// Latent-search steps for a frame of a simulated occlusion.
const HELD_OUT_SEARCH_STEPS: usize = 50;

/// The factor on f's variance (`variance`: f's variance at each working frame's latent
/// point, before the channel scales), per channel of the window model `f1`. With
/// partly observed frames and a held-out check ([`held_out_error`]) that succeeds,
/// one factor shared by every channel: the held-out squared error over the mean of
/// `variance` on the partly observed frames. Else (no partly observed frame, too few
/// complete frames, the check failing, a zero or non-finite error or mean variance)
/// f's leave-one-out calibration per channel ([`loo_scale`]). The held-out error sets
/// the level of the band, f's variance its shape (wider where the latent point is far
/// from the complete frames). Without `check` (`FillerBuilder::sd_check`), the
/// leave-one-out calibration straight away.
pub(super) fn variance_scale(
    f1: &GidrmModel,
    wmask: &Array2<bool>,
    variance: &Array1<f64>,
    check: bool,
    starts: &[usize],
) -> Result<Array1<f64>> {
    if !check {
        return loo_scale(f1);
    }
    let partly: Vec<f64> = (0..wmask.nrows())
        .filter(|&t| wmask.row(t).iter().any(|m| *m) && !wmask.row(t).iter().all(|m| *m))
        .map(|t| variance[t])
        .collect();
    let mean_var = partly.iter().sum::<f64>() / partly.len().max(1) as f64;
    match held_out_factor(held_out_error(f1, wmask, starts), mean_var) {
        Some(k) => Ok(Array1::from_elem(f1.n_channels(), k)),
        None => loo_scale(f1),
    }
}

/// The held-out factor `e2 / mean_var`, or `None` (use the leave-one-out scale) when
/// the check failed or had nothing to check, or the error or the ratio is not a
/// positive finite number: an sd of 0 would claim the fill exact.
fn held_out_factor(check: Result<Option<f64>>, mean_var: f64) -> Option<f64> {
    let e2 = check.ok().flatten()?;
    let k = e2 / mean_var;
    (e2 > 0.0 && mean_var > 0.0 && k.is_finite() && k > 0.0).then_some(k)
}

/// The window's own check of the fill's error on the channels its partly observed
/// frames miss. Simulated occlusions are runs of consecutive complete frames
/// ([`held_out_blocks`]) taken out of f; each of their frames gets its latent point
/// from its other channels alone (nearest remaining frame, then the weighted latent
/// search, without the dynamics), and the hidden channels are predicted there by f
/// rebuilt without those frames (same latent points, hyperparameters and W: those were
/// fitted with the frames in). Returns the mean squared residual in f's scaled units,
/// `(y - mu)^2 w_d^2`, over those entries: the error of a prediction like the fill's
/// from the observed channels, latent-point error and f's misfit included, somewhat
/// optimistic (the hyperparameters saw those frames). Nothing inside the gap is read
/// (the blocks are complete frames). `None` when the window has no partly observed
/// frame or too few complete frames.
fn held_out_error(f1: &GidrmModel, wmask: &Array2<bool>, starts: &[usize]) -> Result<Option<f64>> {
    let (n, d) = wmask.dim();
    let count = |t: usize| wmask.row(t).iter().filter(|m| **m).count();
    let partly: Vec<usize> = (0..n).filter(|&t| (1..d).contains(&count(t))).collect();
    let hidden: Vec<usize> = (0..d).filter(|&c| partly.iter().any(|&t| wmask[[t, c]])).collect();
    let shown: Vec<usize> = (0..d).filter(|c| !hidden.contains(c)).collect();
    if hidden.is_empty() || shown.is_empty() {
        return Ok(None);
    }
    let Some((block, firsts)) = held_out_blocks(wmask, starts) else {
        return Ok(None);
    };
    let (mut squared, mut entries) = (0.0, 0usize);
    for first in firsts {
        let held: Vec<usize> = (first..first + block).collect();
        let (full, shown_only, y_held) = f1.without_frames(&held, &shown)?;
        if y_held.nrows() != held.len() {
            return Ok(None); // f1 does not count these frames as observed: no check
        }
        let y_shown = y_held.select(Axis(1), &shown);
        let start =
            shown_only.nearest_training_latent(y_shown.view(), LatentSearchCost::Weighted)?;
        let x = shown_only.latent_search(
            y_shown.view(),
            start.view(),
            HELD_OUT_SEARCH_STEPS,
            LatentSearchCost::Weighted,
        )?;
        let pred = full.predict(x.view())?;
        for i in 0..held.len() {
            for &c in &hidden {
                let e = y_held[[i, c]] - pred.mean[[i, c]];
                squared += e * e * f1.w()[c].powi(2);
                entries += 1;
            }
        }
    }
    Ok((entries > 0 && squared.is_finite()).then(|| squared / entries as f64))
}

/// The longest run of consecutive frames with a missing entry.
fn longest_incomplete_run(wmask: &Array2<bool>) -> usize {
    let (mut best, mut run) = (0, 0);
    for row in wmask.rows() {
        run = if row.iter().any(|m| *m) { run + 1 } else { 0 };
        best = best.max(run);
    }
    best
}

/// The simulated occlusions of [`held_out_error`]: their length and first frames, each
/// block a run of consecutive complete frames (never straddling a gap), at most
/// [`HELD_OUT_BLOCKS`] of them spread evenly over the possible starts (overlapping when
/// the complete runs are short). The length is the longest incomplete run, capped at
/// half the complete frames (a window with 20 complete frames around a 60-frame gap
/// simulates 10-frame blocks) and, when no complete run is that long, shortened to the longest
/// complete run. `None` when fewer than [`HELD_OUT_MIN_TRAINING`] complete frames would
/// remain besides a block.
fn held_out_blocks(wmask: &Array2<bool>, starts: &[usize]) -> Option<(usize, Vec<usize>)> {
    let complete: Vec<bool> = wmask.rows().into_iter().map(|r| !r.iter().any(|m| *m)).collect();
    let n_complete = complete.iter().filter(|c| **c).count();
    let runs = complete_runs(&complete, starts);
    let longest = runs.iter().map(|r| r.len()).max()?;
    let block = longest_incomplete_run(wmask).min(n_complete / 2).min(longest).max(1);
    if n_complete < block + HELD_OUT_MIN_TRAINING {
        return None;
    }
    let candidates: Vec<usize> =
        runs.iter().filter(|r| r.len() >= block).flat_map(|r| r.start..=r.end - block).collect();
    let blocks = HELD_OUT_BLOCKS.min(candidates.len());
    let starts =
        (0..blocks).map(|b| candidates[b * (candidates.len() - 1) / (blocks - 1).max(1)]).collect();
    Some((block, starts))
}

/// The runs of consecutive complete frames, split where a segment starts (the frames
/// either side of a segment start are not consecutive).
fn complete_runs(complete: &[bool], starts: &[usize]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    for r in super::gaps::true_runs(complete) {
        let mut first = r.start;
        for &s in starts.iter().filter(|&&s| s > r.start && s < r.end) {
            out.push(first..s);
            first = s;
        }
        out.push(first..r.end);
    }
    out
}

/// Per channel, f's mean squared standardised leave-one-out residual
/// ([`GidrmModel::loo_standardised_residuals`], dense or sparse), at least 1: it scales
/// f's variance so that it matches f's own errors on the frames it knows, and never
/// narrows the band. When the calibration cannot be computed (a leave-one-out precision
/// not positive, which rounding can give on a degenerate fit), 1 per channel: f's own
/// variance, uncalibrated, rather than no sd.
pub(super) fn loo_scale(f1: &GidrmModel) -> Result<Array1<f64>> {
    Ok(match f1.loo_standardised_residuals() {
        Ok(z2) => z2.mapv(|z2| z2.max(1.0)),
        Err(_) => Array1::ones(f1.n_channels()),
    })
}

/// The mean squared step per dimension of the latent path `x` between consecutive
/// `complete` frames of one segment (no step into a frame of `starts`), pooled over every
/// segment (the window's and the training takes'); `None` without such a step.
fn latent_step_variance(x: ArrayView2<f64>, complete: &[bool], starts: &[usize]) -> Option<f64> {
    let q = x.ncols() as f64;
    let steps: Vec<f64> = (1..x.nrows())
        .filter(|&t| complete[t] && complete[t - 1] && !starts.contains(&t))
        .map(|t| (&x.row(t) - &x.row(t - 1)).mapv(|v| v * v).sum() / q)
        .collect();
    (!steps.is_empty()).then(|| steps.iter().sum::<f64>() / steps.len() as f64)
}

/// The variance a whole missing frame's latent uncertainty adds to each channel, by
/// linearisation: the frame k steps into a run of m - 1 whole missing frames is a
/// random-walk bridge between the frames around the run, its latent variance
/// `s2 k (m - k) / m` per dimension, mapped through f's Jacobian (central differences).
/// `s2` is the mean squared step of the latent path between consecutive complete frames
/// per dimension (the learned dynamics noise 1/alpha4 is far smaller: it measured
/// overconfident). 0 for partly observed frames: their observed channels pin the point.
pub(super) fn latent_spread(
    f1: &GidrmModel,
    wmask: &Array2<bool>,
    starts: &[usize],
) -> Result<Array2<f64>> {
    let (n, d) = wmask.dim();
    let whole: Vec<bool> = wmask.rows().into_iter().map(|r| r.iter().all(|m| *m)).collect();
    let x = f1.latent();
    let q = x.ncols();
    let complete: Vec<bool> = wmask.rows().into_iter().map(|r| !r.iter().any(|m| *m)).collect();
    let noise = latent_step_variance(x.view(), &complete, starts)
        .unwrap_or(1.0 / f1.dynamics_kernel().precision);
    let mut out = Array2::zeros((n, d));
    let mut t = 0;
    while t < n {
        if !whole[t] {
            t += 1;
            continue;
        }
        let start = t;
        while t < n && whole[t] {
            t += 1;
        }
        let m = (t - start + 1) as f64;
        for j in start..t {
            let k = (j - start + 1) as f64;
            let var_x = noise * k * (m - k) / m;
            let mut probes = Array2::zeros((2 * q, q));
            for dim in 0..q {
                let h = 1e-4 * (1.0 + x[[j, dim]].abs());
                for (p, sign) in [(2 * dim, 1.0), (2 * dim + 1, -1.0)] {
                    probes.row_mut(p).assign(&x.row(j));
                    probes[[p, dim]] += sign * h;
                }
            }
            let f = f1.predict_mean(probes.view())?;
            for dim in 0..q {
                let h = 1e-4 * (1.0 + x[[j, dim]].abs());
                for c in 0..d {
                    let slope = (f[[2 * dim, c]] - f[[2 * dim + 1, c]]) / (2.0 * h);
                    out[[j, c]] += var_x * slope * slope;
                }
            }
        }
    }
    Ok(out)
}

/// The uncertainty of one channel over one gap of a fill: what someone cleaning
/// capture reads to see which filled stretch deserves a look (in the channel's units:
/// degrees for rotations, the file's length unit for translations).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ChannelSd {
    /// The gap, as in [`super::GapReport::gap`] (input frames).
    pub gap: std::ops::Range<usize>,
    /// The channel's name.
    pub channel: String,
    /// Frames of the gap where this channel was filled with an sd.
    pub frames: usize,
    /// Mean sd over those frames.
    pub mean: f64,
    /// Largest sd over those frames.
    pub max: f64,
    /// The frame of the largest sd.
    pub max_frame: usize,
}

impl super::Filled {
    /// Per gap of the report and per channel with a positive sd there, the mean and the
    /// largest sd ([`ChannelSd`]), gaps in order, channels in the motion's order; `None`
    /// when the fill has no sd ([`super::Filled::sd`]).
    pub fn sd_summary(&self) -> Option<Vec<ChannelSd>> {
        let sd = self.sd.as_ref()?;
        let names = self.motion.channel_names();
        let mut out = Vec::new();
        for g in &self.report.gaps {
            for (c, name) in names.iter().enumerate() {
                let col = sd.column(c);
                let filled: Vec<usize> = g.gap.clone().filter(|&t| col[t] > 0.0).collect();
                let Some(&max_frame) = filled.iter().max_by(|a, b| col[**a].total_cmp(&col[**b]))
                else {
                    continue;
                };
                out.push(ChannelSd {
                    gap: g.gap.clone(),
                    channel: name.to_string(),
                    frames: filled.len(),
                    mean: filled.iter().map(|&t| col[t]).sum::<f64>() / filled.len() as f64,
                    max: col[max_frame],
                    max_frame,
                });
            }
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A window of `n` frames, channel 0 missing on `gap` frames.
    fn mask(n: usize, gap: std::ops::Range<usize>) -> Array2<bool> {
        Array2::from_shape_fn((n, 3), |(t, c)| c == 0 && gap.contains(&t))
    }

    #[test]
    fn simulated_occlusions_are_runs_of_consecutive_complete_frames() {
        for (n, gap) in [(60, 20..40), (60, 5..25), (40, 3..23), (100, 40..60), (31, 1..21)] {
            let m = mask(n, gap.clone());
            let Some((block, starts)) = held_out_blocks(&m, &[0]) else {
                continue;
            };
            assert!(!starts.is_empty());
            for s in starts {
                assert!(s + block <= n);
                assert!((s..s + block).all(|t| !gap.contains(&t)), "{gap:?}: block at {s}+{block}");
            }
        }
    }

    #[test]
    fn blocks_are_capped_at_half_the_complete_frames_and_the_longest_run() {
        // 60 frames, 20-frame gap in the middle: 40 complete frames, runs of 20
        assert_eq!(held_out_blocks(&mask(60, 20..40), &[0]).unwrap().0, 20);
        // 40 frames, 20-frame gap: 20 complete, capped at 10
        assert_eq!(held_out_blocks(&mask(40, 10..30), &[0]).unwrap().0, 10);
        // 70 frames, gap 30..60: runs of 30 and 10, cap 20 fits the 30-frame run
        let (block, starts) = held_out_blocks(&mask(70, 30..60), &[0]).unwrap();
        assert_eq!(block, 20);
        assert!(starts.iter().all(|&s| s + 20 <= 30));
        // too few complete frames besides a block
        assert!(held_out_blocks(&mask(25, 5..20), &[0]).is_none());
    }

    #[test]
    fn simulated_occlusions_never_straddle_a_segment_start() {
        // 40 window frames (gap 10..30) then a 30-frame training take: without the
        // segment start, 30..70 would be one run and a block could start at 30
        let m = Array2::from_shape_fn((70, 3), |(t, c)| c == 0 && (10..30).contains(&t));
        assert_eq!(complete_runs(&[true; 6], &[0, 4]), vec![0..4, 4..6]);
        let (block, firsts) = held_out_blocks(&m, &[0, 40]).unwrap();
        assert_eq!(block, 20);
        for f in firsts {
            assert!(f >= 40 && f + block <= 70, "block {f}+{block} crosses frame 40");
        }
    }

    #[test]
    fn the_latent_step_is_taken_within_a_segment() {
        // steps of 1 within each segment, a jump of 100 where the take starts (frame 3)
        let x = ndarray::array![[0.0], [1.0], [2.0], [102.0], [103.0]];
        let complete = [true; 5];
        assert_eq!(latent_step_variance(x.view(), &complete, &[0, 3]), Some(1.0));
        assert_eq!(
            latent_step_variance(x.view(), &[true, false, true, true, false], &[0, 3]),
            None
        );
    }

    #[test]
    fn a_failed_zero_or_non_finite_check_falls_back() {
        assert_eq!(held_out_factor(Ok(Some(2.0)), 4.0), Some(0.5));
        assert_eq!(held_out_factor(Err(crate::Error::NotAvailable("test")), 4.0), None);
        assert_eq!(held_out_factor(Ok(None), 4.0), None);
        assert_eq!(held_out_factor(Ok(Some(0.0)), 4.0), None);
        assert_eq!(held_out_factor(Ok(Some(2.0)), 0.0), None);
        assert_eq!(held_out_factor(Ok(Some(f64::NAN)), 4.0), None);
        assert_eq!(held_out_factor(Ok(Some(1e300)), 1e-300), None);
    }
}
