//! Other takes as extra training segments of a channel-gap fill
//! ([`super::FillerBuilder::training_takes`]): other recordings of the same performer
//! and skeleton, every frame complete, stacked after each window's frames as segments
//! of their own (no dynamics pair joins them to the window or to each other).

use ndarray::{s, Array2, Axis};

use crate::motion::prepare::unwrap_angles;
use crate::motion::Motion;
use crate::{Error, Result};

/// The other takes at the working rate, every channel of the filled motion's layout,
/// rotations unwrapped within each take.
#[derive(Debug, Clone)]
pub(super) struct ExtraFrames {
    /// Frames of every take, stacked (working rate).
    data: Array2<f64>,
    /// First row of each take in `data`.
    starts: Vec<usize>,
    /// The rotation channels.
    rotations: Vec<usize>,
}

impl ExtraFrames {
    /// `takes` at every `step`-th frame, checked against `motion`: the same channel
    /// names and rate, at least 2 working frames each (a [`Motion`] holds finite values
    /// only). `None` without takes.
    ///
    /// # Errors
    /// [`Error::ChannelMismatch`] for another channel layout, [`Error::InvalidParameter`]
    /// for another rate, [`Error::TooFewFrames`] for a take under 2 working frames.
    pub(super) fn prepare(takes: &[Motion], motion: &Motion, step: usize) -> Result<Option<Self>> {
        if takes.is_empty() {
            return Ok(None);
        }
        let step = step.max(1);
        let rotations = motion.rotation_channels();
        let mut starts = Vec::new();
        let mut rows = 0;
        for take in takes {
            check_layout(take, motion)?;
            if take.n_frames() <= step {
                return Err(Error::TooFewFrames {
                    what: "training take of a fill (FillerBuilder::training_takes)",
                    needed: step + 1,
                    got: take.n_frames(),
                });
            }
            starts.push(rows);
            rows += take.n_frames().div_ceil(step);
        }
        let mut data = Array2::zeros((rows, motion.n_channels()));
        for (take, &first) in takes.iter().zip(&starts) {
            let idx: Vec<usize> = (0..take.n_frames()).step_by(step).collect();
            let mut part = take.data().select(Axis(0), &idx);
            unwrap_angles(&mut part, &rotations)?;
            data.slice_mut(s![first..first + idx.len(), ..]).assign(&part);
        }
        Ok(Some(ExtraFrames { data, starts, rotations }))
    }

    /// Frames of the takes.
    pub(super) fn n_frames(&self) -> usize {
        self.data.nrows()
    }

    /// The window's training data with the takes stacked after it: `y` (the window's
    /// working frames of `cols`), its mask `wmask` (`true` = missing), and the takes'
    /// frames of `cols`, each rotation channel of a take shifted by the multiple of 360
    /// that brings its mean nearest the window's observed mean (unwrapping is per take:
    /// the same pose must carry the same number). Returns the stacked data, the stacked
    /// mask (the takes' entries observed) and the segment starts (0, then the takes').
    pub(super) fn stack(
        &self,
        y: &Array2<f64>,
        wmask: &Array2<bool>,
        cols: &[usize],
    ) -> (Array2<f64>, Array2<bool>, Vec<usize>) {
        let n = y.nrows();
        let mut extra = self.data.select(Axis(1), cols);
        for (k, c) in cols.iter().enumerate() {
            if !self.rotations.contains(c) {
                continue;
            }
            let seen: Vec<f64> = (0..n).filter(|&t| !wmask[[t, k]]).map(|t| y[[t, k]]).collect();
            if seen.is_empty() {
                continue;
            }
            let target = seen.iter().sum::<f64>() / seen.len() as f64;
            for (s, &first) in self.starts.iter().enumerate() {
                let end = self.starts.get(s + 1).copied().unwrap_or(self.n_frames());
                let mean = (first..end).map(|t| extra[[t, k]]).sum::<f64>() / (end - first) as f64;
                let shift = 360.0 * ((target - mean) / 360.0).round();
                (first..end).for_each(|t| extra[[t, k]] += shift);
            }
        }
        let mut data = Array2::zeros((n + extra.nrows(), cols.len()));
        data.slice_mut(s![..n, ..]).assign(y);
        data.slice_mut(s![n.., ..]).assign(&extra);
        let mut mask = Array2::from_elem(data.dim(), false);
        mask.slice_mut(s![..n, ..]).assign(wmask);
        let starts = std::iter::once(0).chain(self.starts.iter().map(|s| s + n)).collect();
        (data, mask, starts)
    }
}

/// [`Error::ChannelMismatch`] unless `take` has `motion`'s channel names in its order,
/// [`Error::InvalidParameter`] unless it has the same rate.
fn check_layout(take: &Motion, motion: &Motion) -> Result<()> {
    if take.channel_names() != motion.channel_names() {
        let has = |m: &Motion, c: &String| m.channel_names().contains(c);
        return Err(Error::ChannelMismatch {
            what: "training take of a fill (FillerBuilder::training_takes: same skeleton and channel order)",
            missing: motion.channel_names().iter().filter(|c| !has(take, c)).cloned().collect(),
            extra: take.channel_names().iter().filter(|c| !has(motion, c)).cloned().collect(),
        });
    }
    if (take.fps() - motion.fps()).abs() > 1e-9 * motion.fps() {
        return Err(Error::InvalidParameter {
            name: "training take fps",
            value: take.fps().to_string(),
            reason: "a training take must have the filled motion's rate (resample it first)",
        });
    }
    Ok(())
}
