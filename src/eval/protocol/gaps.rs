//! Seeded placement of whole-frame gaps on a set of takes, the same gaps for every method.

use std::ops::Range;

use crate::error::{Error, Result};
use crate::motion::generate::SplitMix64;

/// One gap placed on one take.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlacedGap {
    /// Index of the gap among the gaps of its length (`0..gaps_per_length`).
    pub index: usize,
    /// Index of the take (into the takes the plan was made for).
    pub take: usize,
    /// The missing frames (0-based, end exclusive).
    pub frames: Range<usize>,
}

impl PlacedGap {
    /// Number of missing frames.
    pub fn length(&self) -> usize {
        self.frames.len()
    }
}

/// A gap that was not placed because its length does not fit its take with the
/// required observed frames on each side. It is reported, never scored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedGap {
    /// Gap length (frames).
    pub length: usize,
    /// Index of the gap among the gaps of its length.
    pub index: usize,
    /// The take it would have gone on.
    pub take: usize,
    /// Frames of that take.
    pub take_frames: usize,
    /// Frames the gap needs: its length plus the margin on both sides.
    pub needed_frames: usize,
}

/// Gaps placed by [`place_gaps`]: the placed ones and the skipped ones.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct GapPlan {
    /// Placed gaps, by length (in the order of the lengths asked for), then index.
    pub gaps: Vec<PlacedGap>,
    /// Gaps that did not fit their take.
    pub skipped: Vec<SkippedGap>,
}

/// Place `per_length` gaps of each length: gap `k` of a length goes on take
/// `k mod takes`, its start drawn uniformly (SplitMix64 seeded with `seed`, one draw
/// per gap whether placed or not, so a skipped gap moves no other) so that at least
/// `margin` observed frames remain on each side. A gap whose length does not fit its
/// take (`frames < length + 2 margin`) is skipped and listed in [`GapPlan::skipped`].
///
/// The draws run through `lengths` in order, so the gaps of a length depend on its
/// position in the list: `[30]` gets the draws `[5, 10, 15, 30, 45, 60]` gives its
/// 5-frame gaps, not that plan's 30-frame gaps. Compare methods on one plan (one run,
/// or the same `lengths`), never a subset's numbers with the full plan's.
///
/// # Errors
/// [`Error::InvalidParameter`] for no take, no length, a zero length or a zero margin
/// (a gap needs an observed frame on each side).
pub fn place_gaps(
    take_frames: &[usize],
    lengths: &[usize],
    per_length: usize,
    seed: u64,
    margin: usize,
) -> Result<GapPlan> {
    let bad = |name, value: String, reason| Err(Error::InvalidParameter { name, value, reason });
    if take_frames.is_empty() {
        return bad("take_frames", "[]".into(), "at least one take is needed");
    }
    if lengths.is_empty() || lengths.contains(&0) {
        return bad("lengths", format!("{lengths:?}"), "at least one length, every length >= 1");
    }
    if margin == 0 {
        return bad("margin", "0".into(), "a gap needs at least one observed frame each side");
    }
    let mut rng = SplitMix64::new(seed);
    let mut plan = GapPlan::default();
    for &length in lengths {
        for index in 0..per_length {
            let take = index % take_frames.len();
            let n = take_frames[take];
            let draw = rng.next_u64();
            let needed_frames = length + 2 * margin;
            if n < needed_frames {
                plan.skipped.push(SkippedGap {
                    length,
                    index,
                    take,
                    take_frames: n,
                    needed_frames,
                });
                continue;
            }
            let choices = (n - needed_frames + 1) as u64;
            let start = margin + (draw % choices) as usize;
            plan.gaps.push(PlacedGap { index, take, frames: start..start + length });
        }
    }
    Ok(plan)
}
