//! Gaps of a motion: checked frame ranges of whole missing frames, and channels (or
//! whole joints) missing over a frame range.

use std::ops::Range;

use ndarray::Array2;

use crate::motion::Motion;
use crate::{Error, Result};

/// Some channels missing over a frame range: an occluded limb.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ChannelGap {
    /// The frames, 0-based, end exclusive.
    pub frames: Range<usize>,
    /// The missing channels (column indices of the motion), ascending, distinct.
    pub channels: Vec<usize>,
}

/// The missing stretches of a motion: whole-frame ranges (0-based, end exclusive, sorted
/// and merged: overlapping or touching ranges become one), each non-empty, inside the
/// motion and with an observed frame on each side; and [`ChannelGap`]s, some channels
/// missing over a range with the same rules ([`Gaps::with_channels`],
/// [`Gaps::with_joints`]). A frame of a channel gap keeps its other channels: a model
/// fits its latent point from them.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "GapsRepr", into = "GapsRepr")
)]
pub struct Gaps {
    n_frames: usize,
    ranges: Vec<Range<usize>>,
    partial: Vec<ChannelGap>,
}

/// The serialised form of [`Gaps`], checked by [`Gaps::new`] on the way in.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct GapsRepr {
    n_frames: usize,
    ranges: Vec<Range<usize>>,
    #[serde(default)]
    partial: Vec<ChannelGap>,
}

#[cfg(feature = "serde")]
impl TryFrom<GapsRepr> for Gaps {
    type Error = Error;
    fn try_from(r: GapsRepr) -> Result<Gaps> {
        r.partial.into_iter().try_fold(Gaps::new(r.n_frames, &r.ranges)?, |g, p| {
            g.with_channels(p.frames, &p.channels)
        })
    }
}

#[cfg(feature = "serde")]
impl From<Gaps> for GapsRepr {
    fn from(g: Gaps) -> GapsRepr {
        GapsRepr { n_frames: g.n_frames, ranges: g.ranges, partial: g.partial }
    }
}

impl Gaps {
    /// Gaps of a motion of `n_frames` frames.
    ///
    /// # Errors
    /// [`Error::InvalidMask`] for an empty range or one that ends beyond the motion,
    /// [`Error::GapAtEdge`] for a gap that starts at frame 0 or ends at the last frame
    /// (it has no observed frame on one side; trim the motion instead).
    pub fn new(n_frames: usize, ranges: &[Range<usize>]) -> Result<Gaps> {
        let merged = checked_ranges(n_frames, ranges)?;
        Ok(Gaps { n_frames, ranges: merged, partial: Vec::new() })
    }

    /// These gaps and `channels` missing over `frames` (the checks of [`Gaps::new`] on
    /// the range). Channel indices are checked against the motion by the fill.
    ///
    /// # Errors
    /// [`Error::InvalidMask`] for no channel or a range out of the motion,
    /// [`Error::GapAtEdge`] for a range touching the first or last frame.
    pub fn with_channels(mut self, frames: Range<usize>, channels: &[usize]) -> Result<Gaps> {
        checked_ranges(self.n_frames, std::slice::from_ref(&frames))?;
        let mut channels = channels.to_vec();
        channels.sort_unstable();
        channels.dedup();
        if channels.is_empty() {
            return Err(Error::InvalidMask(format!(
                "channel gap {}..{} names no channel: give at least one",
                frames.start, frames.end
            )));
        }
        self.partial.push(ChannelGap { frames, channels });
        Ok(self)
    }

    /// These gaps and every channel of the named `joints` of `motion`'s skeleton missing
    /// over `frames` (`lhumerus`, `lradius`, ...: an occluded limb).
    ///
    /// # Errors
    /// [`Error::NotAvailable`] for a motion without a skeleton, [`Error::InvalidMask`]
    /// for an unknown joint name or a joint without channels, and the errors of
    /// [`Gaps::with_channels`].
    pub fn with_joints(
        self,
        frames: Range<usize>,
        joints: &[&str],
        motion: &Motion,
    ) -> Result<Gaps> {
        let sk = motion.skeleton().ok_or(Error::NotAvailable(
            "joint names need a motion with a skeleton: name the channels (Gaps::with_channels)",
        ))?;
        let layout = sk.channel_layout();
        let mut channels = Vec::new();
        for name in joints {
            let j = sk.joint_index(name).ok_or_else(|| {
                Error::InvalidMask(format!(
                    "no joint '{name}' in skeleton '{}': use one of its joint names",
                    sk.name()
                ))
            })?;
            let before = channels.len();
            channels.extend((0..layout.len()).filter(|&c| layout[c].0 == j));
            if channels.len() == before {
                return Err(Error::InvalidMask(format!(
                    "joint '{name}' has no channel: it cannot be missing"
                )));
            }
        }
        self.with_channels(frames, &channels)
    }

    /// The channel gaps, in the order added.
    pub fn channel_gaps(&self) -> &[ChannelGap] {
        &self.partial
    }

    /// Whether some gap names channels (not whole frames).
    pub fn has_channel_gaps(&self) -> bool {
        !self.partial.is_empty()
    }

    /// Frames x channels, `true` where an entry is missing (whole frames and channel
    /// gaps), for a motion of `n_channels` channels.
    ///
    /// # Errors
    /// [`Error::InvalidMask`] for a channel gap naming a channel beyond `n_channels`.
    pub fn entry_mask(&self, n_channels: usize) -> Result<Array2<bool>> {
        let mut m = Array2::from_elem((self.n_frames, n_channels), false);
        for r in &self.ranges {
            m.slice_mut(ndarray::s![r.clone(), ..]).fill(true);
        }
        for p in &self.partial {
            if let Some(&c) = p.channels.iter().find(|&&c| c >= n_channels) {
                return Err(Error::InvalidMask(format!(
                    "channel gap {}..{} names channel {c}, the motion has {n_channels} channels",
                    p.frames.start, p.frames.end
                )));
            }
            for &c in &p.channels {
                m.slice_mut(ndarray::s![p.frames.clone(), c]).fill(true);
            }
        }
        Ok(m)
    }

    /// Frames with at least one missing entry (whole gaps and channel gaps).
    pub fn incomplete(&self) -> Vec<bool> {
        let mut m = self.mask();
        for p in &self.partial {
            m[p.frames.clone()].iter_mut().for_each(|v| *v = true);
        }
        m
    }
}

/// The checks of [`Gaps::new`]: ranges non-empty, inside, sorted, merged, off the edges.
fn checked_ranges(n_frames: usize, ranges: &[Range<usize>]) -> Result<Vec<Range<usize>>> {
    {
        for r in ranges {
            if r.start >= r.end {
                return Err(Error::InvalidMask(format!(
                    "gap {}..{} is empty: give start..end (0-based, end exclusive) with end > start",
                    r.start, r.end
                )));
            }
            if r.end > n_frames {
                return Err(Error::InvalidMask(format!(
                    "gap {}..{} ends beyond the motion's {n_frames} frames (0-based, end exclusive): the last frame is {}",
                    r.start,
                    r.end,
                    n_frames.saturating_sub(1)
                )));
            }
        }
        let mut sorted: Vec<Range<usize>> = ranges.to_vec();
        sorted.sort_by_key(|r| (r.start, r.end));
        let mut merged: Vec<Range<usize>> = Vec::with_capacity(sorted.len());
        for r in sorted {
            match merged.last_mut() {
                Some(last) if r.start <= last.end => last.end = last.end.max(r.end),
                _ => merged.push(r),
            }
        }
        for r in &merged {
            if r.start == 0 || r.end == n_frames {
                return Err(Error::GapAtEdge {
                    start: r.start,
                    end: r.end,
                    seg_start: 0,
                    seg_end: n_frames,
                });
            }
        }
        Ok(merged)
    }
}

impl Gaps {
    /// One gap, with the checks of [`Gaps::new`].
    pub fn single(n_frames: usize, range: Range<usize>) -> Result<Gaps> {
        Gaps::new(n_frames, std::slice::from_ref(&range))
    }

    /// Gaps from a per-frame mask (`true` = missing), with the checks of [`Gaps::new`].
    pub fn from_mask(mask: &[bool]) -> Result<Gaps> {
        Gaps::new(mask.len(), &true_runs(mask))
    }

    /// Gaps from a per-entry mask (frames x channels, `true` = missing), as returned for
    /// a capture with NaN entries: a frame with every entry missing is a whole missing
    /// frame; in the others, each channel's runs of missing frames become channel gaps
    /// (runs over the same frames share one [`ChannelGap`]).
    ///
    /// # Errors
    /// The errors of [`Gaps::new`] and [`Gaps::with_channels`] (a run touching the first
    /// or last frame: trim the motion).
    pub fn from_entry_mask(mask: ndarray::ArrayView2<'_, bool>) -> Result<Gaps> {
        let whole: Vec<bool> = mask.rows().into_iter().map(|r| r.iter().all(|&m| m)).collect();
        let mut gaps = Gaps::from_mask(&whole)?;
        let mut runs: Vec<(Range<usize>, Vec<usize>)> = Vec::new();
        for (c, col) in mask.columns().into_iter().enumerate() {
            let partial: Vec<bool> = (0..col.len()).map(|t| col[t] && !whole[t]).collect();
            for r in true_runs(&partial) {
                match runs.iter_mut().find(|(f, _)| *f == r) {
                    Some((_, chans)) => chans.push(c),
                    None => runs.push((r, vec![c])),
                }
            }
        }
        runs.sort_by_key(|(r, _)| (r.start, r.end));
        for (frames, channels) in runs {
            gaps = gaps.with_channels(frames, &channels)?;
        }
        Ok(gaps)
    }

    /// The whole-frame gaps, sorted and merged.
    pub fn ranges(&self) -> &[Range<usize>] {
        &self.ranges
    }

    /// One entry per frame, `true` where the whole frame is missing (see
    /// [`Gaps::incomplete`] for frames with any entry missing).
    pub fn mask(&self) -> Vec<bool> {
        let mut m = vec![false; self.n_frames];
        for r in &self.ranges {
            m[r.clone()].iter_mut().for_each(|v| *v = true);
        }
        m
    }

    /// Frames of the motion the gaps belong to.
    pub fn n_frames(&self) -> usize {
        self.n_frames
    }

    /// Number of whole missing frames (channel gaps aside).
    pub fn n_missing(&self) -> usize {
        self.ranges.iter().map(|r| r.len()).sum()
    }

    /// True when no whole frame is missing (there may still be channel gaps:
    /// [`Gaps::has_channel_gaps`]).
    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }
}

/// The maximal runs of `true` in a mask.
pub(crate) fn true_runs(mask: &[bool]) -> Vec<Range<usize>> {
    let mut ranges = Vec::new();
    let mut start = None;
    for (t, &m) in mask.iter().enumerate() {
        match (m, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                ranges.push(s..t);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        ranges.push(s..mask.len());
    }
    ranges
}
