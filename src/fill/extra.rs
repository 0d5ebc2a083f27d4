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
    /// Every frame of every take, unwrapped, stacked (input rate), and the first row of
    /// each: a window that falls back to the input rate ([`super::window`]) takes the
    /// takes at that rate too ([`Self::at_step`]).
    full: Array2<f64>,
    full_starts: Vec<usize>,
    /// The decimation of `data`.
    step: usize,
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
        let mut full_starts = Vec::new();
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
            full_starts.push(rows);
            rows += take.n_frames();
        }
        let mut full = Array2::zeros((rows, motion.n_channels()));
        for (take, &first) in takes.iter().zip(&full_starts) {
            let mut data = take.data().to_owned();
            unwrap_angles(&mut data, &rotations)?;
            full.slice_mut(s![first..first + take.n_frames(), ..]).assign(&data);
        }
        let (data, starts) = decimate(&full, &full_starts, step);
        Ok(Some(ExtraFrames { data, starts, rotations, full, full_starts, step }))
    }

    /// Frames of the takes.
    pub(super) fn n_frames(&self) -> usize {
        self.data.nrows()
    }

    /// Frames of the takes at every `step`-th input frame (what [`Self::at_step`] holds).
    pub(super) fn n_frames_at(&self, step: usize) -> usize {
        let ends = self.full_starts.iter().skip(1).copied().chain([self.full.nrows()]);
        self.full_starts.iter().zip(ends).map(|(a, b)| (b - a).div_ceil(step.max(1))).sum()
    }

    /// The takes at every `step`-th input frame: the rate of a window whose working
    /// frames are every `step`-th (step 1 for a window that falls back to the input rate).
    pub(super) fn at_step(&self, step: usize) -> std::borrow::Cow<'_, ExtraFrames> {
        let step = step.max(1);
        if step == self.step {
            return std::borrow::Cow::Borrowed(self);
        }
        let (data, starts) = decimate(&self.full, &self.full_starts, step);
        std::borrow::Cow::Owned(ExtraFrames {
            data,
            starts,
            rotations: self.rotations.clone(),
            full: self.full.clone(),
            full_starts: self.full_starts.clone(),
            step,
        })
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

/// Every `step`-th frame of each take of `full` (takes starting at `starts`), stacked,
/// and the first row of each.
fn decimate(full: &Array2<f64>, starts: &[usize], step: usize) -> (Array2<f64>, Vec<usize>) {
    let ends = starts.iter().skip(1).copied().chain([full.nrows()]);
    let mut rows = Vec::new();
    let mut firsts = Vec::new();
    for (&a, b) in starts.iter().zip(ends) {
        firsts.push(rows.len());
        rows.extend((a..b).step_by(step));
    }
    (full.select(Axis(0), &rows), firsts)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::generate::{walk, GaitParams};

    /// A 120-fps take and a filled 120-fps motion (another seed), no entry hidden.
    fn takes() -> (Vec<Motion>, Motion, Array2<bool>) {
        let at = |seed, cycles| {
            walk(&GaitParams {
                fps: 120.0,
                cycle_frames: 132,
                n_cycles: cycles,
                seed,
                ..GaitParams::walk()
            })
            .unwrap()
        };
        let motion = at(1, 2);
        let mask = Array2::from_elem(motion.data().dim(), false);
        (vec![at(2, 1), at(3, 1)], motion, mask)
    }

    /// A window that falls back to the input rate (step 1) gets the takes at that rate:
    /// every frame of each take, unwrapped, in order, with the take boundaries kept; a
    /// window at the working step gets what `prepare` decimated, and the frame counts the
    /// budget reads agree with both.
    #[test]
    fn the_takes_follow_the_rate_of_the_window() {
        let (takes, motion, mask) = takes();
        let e = ExtraFrames::prepare(&takes, &motion, &mask, 4).unwrap().unwrap();
        let lens: Vec<usize> = takes.iter().map(Motion::n_frames).collect();
        assert_eq!(e.n_frames(), lens.iter().map(|n| n.div_ceil(4)).sum::<usize>());
        assert_eq!(e.n_frames_at(4), e.n_frames());
        assert!(matches!(e.at_step(4), std::borrow::Cow::Borrowed(_)));
        let full = e.at_step(1);
        assert_eq!(full.n_frames(), lens.iter().sum::<usize>());
        assert_eq!(full.n_frames_at(1), full.n_frames());
        assert_eq!(full.starts, vec![0, lens[0]]);
        let rotations = motion.rotation_channels();
        for (take, &first) in takes.iter().zip(&full.starts) {
            let mut data = take.data().to_owned();
            unwrap_angles(&mut data, &rotations).unwrap();
            assert_eq!(full.data.slice(s![first..first + take.n_frames(), ..]), data);
        }
        // every 4th frame of the full-rate takes is what the working step holds
        let back = full.at_step(4);
        assert_eq!(back.data, e.data);
        assert_eq!(back.starts, e.starts);
    }
}
