//! Other takes as extra training segments of a model fill, channel gaps and whole
//! missing frames alike ([`super::FillerBuilder::training_takes`]): other recordings of
//! the same performer and skeleton, every frame complete, stacked after each window's
//! frames as segments of their own (no dynamics pair joins them to the window or to each
//! other).

use ndarray::{s, Array2, Axis};

use super::rewrap;
use super::root::{heading_velocity, RootColumns};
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
    /// `takes` at every `step`-th frame, checked against `motion` (its hidden entries
    /// `mask`, `true` = missing): the same channel names, skeleton (when both carry one)
    /// and rate, not the filled motion itself, at least 2 working frames each (a
    /// [`Motion`] holds finite values only). Each take is unwrapped at its full rate,
    /// then decimated, as the window is. `None` without takes.
    ///
    /// # Errors
    /// Each naming the take's index: [`Error::ChannelMismatch`] for another channel
    /// layout, [`Error::InvalidParameter`] for another skeleton or rate or for a take
    /// whose data equal `motion`'s observed entries (the occluded take itself or its
    /// original), [`Error::TooFewFrames`] for a take under 2 working frames.
    pub(super) fn prepare(
        takes: &[Motion],
        motion: &Motion,
        mask: &Array2<bool>,
        step: usize,
    ) -> Result<Option<Self>> {
        if takes.is_empty() {
            return Ok(None);
        }
        let step = step.max(1);
        let rotations = motion.rotation_channels();
        let mut starts = Vec::new();
        let mut rows = 0;
        for (i, take) in takes.iter().enumerate() {
            check_layout(i, take, motion)?;
            check_not_filled(i, take, motion, mask)?;
            if take.n_frames() <= step {
                return Err(Error::TooFewFrames {
                    what: label(&TOO_SHORT, i),
                    needed: step + 1,
                    got: take.n_frames(),
                });
            }
            starts.push(rows);
            rows += take.n_frames().div_ceil(step);
        }
        let mut data = Array2::zeros((rows, motion.n_channels()));
        for (take, &first) in takes.iter().zip(&starts) {
            let mut full = take.data().to_owned();
            unwrap_angles(&mut full, &rotations)?;
            let idx: Vec<usize> = (0..take.n_frames()).step_by(step).collect();
            data.slice_mut(s![first..first + idx.len(), ..]).assign(&full.select(Axis(0), &idx));
        }
        Ok(Some(ExtraFrames { data, starts, rotations }))
    }

    /// Frames of the takes.
    pub(super) fn n_frames(&self) -> usize {
        self.data.nrows()
    }

    /// The takes' heading-relative root velocity (frames x 2, the root-velocity channels
    /// of [`super::RootPath::ModelVelocity`]), each take on its own: no difference spans
    /// two takes, as no dynamics pair does.
    pub(super) fn heading_velocity(&self, root: RootColumns) -> Result<Array2<f64>> {
        let mut out = Array2::zeros((self.n_frames(), 2));
        for (s, &first) in self.starts.iter().enumerate() {
            let end = self.starts.get(s + 1).copied().unwrap_or(self.n_frames());
            let pos = self.data.slice(s![first..end, ..]).select(Axis(1), &[root.tx, root.tz]);
            let heading: Vec<f64> =
                (first..end).map(|t| root.yaw.map_or(0.0, |c| self.data[[t, c]])).collect();
            let v = heading_velocity(pos.view(), &heading, &vec![false; end - first])?;
            out.slice_mut(s![first..end, ..]).assign(&v);
        }
        Ok(out)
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
                let shift = rewrap(mean, target, false) - mean;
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

/// `what` of take `i`'s error: its label in `labels` (the last one for a later take).
fn label(labels: &[&'static str], i: usize) -> &'static str {
    labels[i.min(labels.len() - 1)]
}

/// The labels of [`Error::TooFewFrames`] and [`Error::ChannelMismatch`] for takes
/// 0, 1, ... (their `what` is a static string).
macro_rules! take_labels {
    ($rest:literal) => {
        [
            concat!("training take 0 (FillerBuilder::training_takes index 0) ", $rest),
            concat!("training take 1 (FillerBuilder::training_takes index 1) ", $rest),
            concat!("training take 2 (FillerBuilder::training_takes index 2) ", $rest),
            concat!("training take 3 (FillerBuilder::training_takes index 3) ", $rest),
            concat!("training take 4 (FillerBuilder::training_takes index 4) ", $rest),
            concat!("training take 5 (FillerBuilder::training_takes index 5) ", $rest),
            concat!("training take 6 (FillerBuilder::training_takes index 6) ", $rest),
            concat!("training take 7 (FillerBuilder::training_takes index 7) ", $rest),
            concat!("a training take at index 8 or later (FillerBuilder::training_takes) ", $rest),
        ]
    };
}

const TOO_SHORT: [&str; 9] =
    take_labels!("of a fill: drop it or lower the working rate (FillerBuilder::working_fps)");
const OTHER_LAYOUT: [&str; 9] =
    take_labels!("of a fill: give takes of the filled motion's skeleton, in its channel order");

/// [`Error::ChannelMismatch`] unless take `i` has `motion`'s channel names in its order,
/// [`Error::InvalidParameter`] unless it has the same skeleton (when both carry one) and
/// the same rate.
fn check_layout(i: usize, take: &Motion, motion: &Motion) -> Result<()> {
    if take.channel_names() != motion.channel_names() {
        let has = |m: &Motion, c: &String| m.channel_names().contains(c);
        return Err(Error::ChannelMismatch {
            what: label(&OTHER_LAYOUT, i),
            missing: motion.channel_names().iter().filter(|c| !has(take, c)).cloned().collect(),
            extra: take.channel_names().iter().filter(|c| !has(motion, c)).cloned().collect(),
        });
    }
    if let (Some(a), Some(b)) = (take.skeleton(), motion.skeleton()) {
        if a != b {
            return Err(Error::InvalidParameter {
                name: "training_takes",
                value: format!("take {i}: skeleton {:?}, the filled motion's {:?}", a.name(), b.name()),
                reason: "a training take must have the filled motion's skeleton (the same joints, offsets and axes): drop it or give a take of this skeleton",
            });
        }
    }
    if (take.fps() - motion.fps()).abs() > 1e-9 * motion.fps() {
        return Err(Error::InvalidParameter {
            name: "training_takes",
            value: format!("take {i}: {} fps, the filled motion's {}", take.fps(), motion.fps()),
            reason: "a training take must have the filled motion's rate: resample it first",
        });
    }
    Ok(())
}

/// [`Error::InvalidParameter`] when take `i` has `motion`'s frames and equals it on every
/// observed entry (`mask` `false`; to 1e-9 relative): the occluded take itself or its
/// unoccluded original, whose hidden values would leak into the fill.
fn check_not_filled(i: usize, take: &Motion, motion: &Motion, mask: &Array2<bool>) -> Result<()> {
    if take.data().dim() != motion.data().dim() || mask.dim() != motion.data().dim() {
        return Ok(());
    }
    let same = take
        .data()
        .iter()
        .zip(motion.data().iter())
        .zip(mask.iter())
        .all(|((a, b), hidden)| *hidden || (a - b).abs() <= 1e-9 * (1.0 + b.abs()));
    if same {
        return Err(Error::InvalidParameter {
            name: "training_takes",
            value: format!("take {i}: equals the filled motion on its observed entries"),
            reason: "a training take must be another recording: the filled take itself (or its original) would leak the hidden values into the fill; drop it",
        });
    }
    Ok(())
}
