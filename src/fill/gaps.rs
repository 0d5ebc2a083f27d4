//! Whole-frame gaps of a motion: checked frame ranges.

use std::ops::Range;

use crate::{Error, Result};

/// The missing stretches of a motion: 0-based frame ranges, end exclusive, sorted and
/// merged (overlapping or touching ranges become one), each non-empty, inside the motion
/// and with an observed frame on each side.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "GapsRepr", into = "GapsRepr")
)]
pub struct Gaps {
    n_frames: usize,
    ranges: Vec<Range<usize>>,
}

/// The serialised form of [`Gaps`], checked by [`Gaps::new`] on the way in.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct GapsRepr {
    n_frames: usize,
    ranges: Vec<Range<usize>>,
}

#[cfg(feature = "serde")]
impl TryFrom<GapsRepr> for Gaps {
    type Error = Error;
    fn try_from(r: GapsRepr) -> Result<Gaps> {
        Gaps::new(r.n_frames, &r.ranges)
    }
}

#[cfg(feature = "serde")]
impl From<Gaps> for GapsRepr {
    fn from(g: Gaps) -> GapsRepr {
        GapsRepr { n_frames: g.n_frames, ranges: g.ranges }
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
        Ok(Gaps { n_frames, ranges: merged })
    }

    /// One gap, with the checks of [`Gaps::new`].
    pub fn single(n_frames: usize, range: Range<usize>) -> Result<Gaps> {
        Gaps::new(n_frames, std::slice::from_ref(&range))
    }

    /// Gaps from a per-frame mask (`true` = missing), with the checks of [`Gaps::new`].
    pub fn from_mask(mask: &[bool]) -> Result<Gaps> {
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
        Gaps::new(mask.len(), &ranges)
    }

    /// Whole-frame gaps from a per-entry mask (frames x channels, `true` = missing), as
    /// returned for a capture with NaN entries: a frame is missing when all its entries
    /// are.
    ///
    /// # Errors
    /// [`Error::InvalidMask`] naming the first frame with only some channels missing
    /// (partial gaps are not supported: mark the whole frame missing), and the errors
    /// of [`Gaps::new`].
    pub fn from_entry_mask(mask: ndarray::ArrayView2<'_, bool>) -> Result<Gaps> {
        let mut frames = Vec::with_capacity(mask.nrows());
        for (t, row) in mask.rows().into_iter().enumerate() {
            let missing = row.iter().filter(|&&m| m).count();
            if missing > 0 && missing < row.len() {
                return Err(Error::InvalidMask(format!(
                    "frame {t} has {missing} of {} channels missing: only whole missing frames can be filled; mark the whole frame missing",
                    row.len()
                )));
            }
            frames.push(missing > 0);
        }
        Gaps::from_mask(&frames)
    }

    /// The gaps, sorted and merged.
    pub fn ranges(&self) -> &[Range<usize>] {
        &self.ranges
    }

    /// One entry per frame, `true` where the frame is missing.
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

    /// Number of missing frames.
    pub fn n_missing(&self) -> usize {
        self.ranges.iter().map(|r| r.len()).sum()
    }

    /// True when no frame is missing.
    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }
}
