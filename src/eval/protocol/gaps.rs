//! Seeded placement of gaps on a set of takes, the same gaps for every method: whole-frame
//! gaps ([`place_gaps`]) and the limb protocol's occlusions (`occlusion_plan`).

use std::ops::Range;

use crate::error::{Error, Result};
use crate::eval::protocol::limbs::{Limb, LimbOptions};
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

/// Observed frames a long take keeps at its start when no protocol take fits a length
/// with [`LimbOptions::margin`] ([`super::run_limb_occlusion_with_long_takes`]): one, the least
/// the spline and linear baselines need (the limb's other channels are observed on
/// every frame, so the model needs none).
pub const LONG_TAKE_MARGIN: usize = 1;

/// The list a planned occlusion's take is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Pool {
    /// The protocol's takes.
    Takes,
    /// The long takes, for lengths no protocol take fits.
    Long,
}

/// One planned occlusion: its take (pool and index), its index k among its length's
/// draws, the limb and the hidden frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Planned {
    pub(super) pool: Pool,
    pub(super) take: usize,
    pub(super) k: usize,
    pub(super) limb: Limb,
    pub(super) frames: Range<usize>,
}

/// The occlusions per length, from the takes' frame counts (`takes`, `long`), as
/// [`super::run_limb_occlusion_with_long_takes`] describes: one seeded draw per occlusion and
/// length in order (also for those left out, so a length's draws do not depend on which
/// earlier ones fit).
pub(super) fn occlusion_plan(
    takes: &[usize],
    long: &[usize],
    options: &LimbOptions,
) -> Vec<(usize, Vec<Planned>)> {
    let mut rng = SplitMix64::new(options.seed);
    let mut out = Vec::new();
    for &len in &options.lengths {
        let fits = takes.iter().any(|&n| n > len + 2 * options.margin);
        let (pool, counts, margin) = match fits || long.is_empty() {
            true => (Pool::Takes, takes, options.margin),
            false => (Pool::Long, long, LONG_TAKE_MARGIN.min(options.margin)),
        };
        let mut planned: Vec<Planned> = Vec::new();
        for k in 0..options.gaps_per_length {
            let u = rng.next_f64();
            let take = k % counts.len().max(1);
            let room = counts.get(take).map_or(0, |n| n.saturating_sub(len + 2 * margin));
            if room == 0 {
                continue;
            }
            let start = margin + ((u * room as f64) as usize).min(room - 1);
            let p = Planned { pool, take, k, limb: Limb::ALL[k % 4], frames: start..start + len };
            let repeat = |q: &Planned| (q.take, q.limb, &q.frames) == (p.take, p.limb, &p.frames);
            // the protocol takes' draws are kept as they were (their rows stay comparable)
            if pool == Pool::Takes || !planned.iter().any(repeat) {
                planned.push(p);
            }
        }
        out.push((len, planned));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{occlusion_plan, LimbOptions, Pool};

    /// Subject 35's six protocol takes, 07's two and 16's one (frames at 30 fps).
    const SUBJECTS: [&[usize]; 3] = [&[102, 107, 96, 114, 107, 90], &[79, 82], &[118]];

    fn options(lengths: Vec<usize>) -> LimbOptions {
        LimbOptions { lengths, ..LimbOptions::default() }
    }

    #[test]
    fn a_long_take_changes_no_length_the_protocol_takes_fit() {
        let o = options(vec![15, 30, 60, 120]);
        // distinct occlusions among the 20 draws at 15 / 30 / 60 frames: the repeats of
        // 07 at 60 and 16 at 30 were scored twice in every earlier run, and still are
        let distinct_per_subject = [[20, 20, 20], [20, 20, 17], [20, 19, 20]];
        for (takes, want) in SUBJECTS.into_iter().zip(distinct_per_subject) {
            let plain = occlusion_plan(takes, &[], &o);
            let long = occlusion_plan(takes, &[125], &o);
            assert_eq!(plain[..3], long[..3]);
            // the seeded draws of 2021 all fit (repeats included, as before)
            assert!(plain[..3].iter().all(|(_, p)| p.len() == 20), "{takes:?}");
            assert!(plain[3].1.is_empty(), "no protocol take fits 120 frames");
            let distinct = |p: &[super::Planned]| {
                let mut v: Vec<_> =
                    p.iter().map(|p| (p.take, p.limb as u8, p.frames.start)).collect();
                v.sort_unstable();
                v.dedup();
                v.len()
            };
            let got: Vec<usize> = plain[..3].iter().map(|(_, p)| distinct(p)).collect();
            assert_eq!(got, want, "{takes:?}");
        }
    }

    #[test]
    fn a_length_no_take_fits_is_drawn_once_per_distinct_occlusion_of_the_long_takes() {
        let plan = occlusion_plan(SUBJECTS[0], &[125], &options(vec![120]));
        let planned = &plan[0].1;
        assert!(!planned.is_empty() && planned.len() <= 20);
        for (i, p) in planned.iter().enumerate() {
            assert_eq!((p.pool, p.take), (Pool::Long, 0));
            assert!(p.frames.start >= 1 && p.frames.end < 125, "{:?}", p.frames);
            assert_eq!(p.frames.len(), 120);
            let same = |q: &&super::Planned| q.limb == p.limb && q.frames == p.frames;
            assert_eq!(planned.iter().filter(same).count(), 1, "occlusion {i} repeats");
        }
        // 4 limbs x 3 starts (frames 1, 2 or 3): more than one start per limb is drawn
        assert!(planned.len() > 4, "{planned:?}");
        // a long take that does not fit either: nothing, as without it
        assert!(occlusion_plan(SUBJECTS[0], &[121], &options(vec![120]))[0].1.is_empty());
    }
}
