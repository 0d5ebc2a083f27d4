//! Local windows around gaps and the working rate of the model.

use std::ops::Range;

use super::Gaps;
use crate::{Error, Result};

/// How much of the capture around each gap a model is fitted on. Gaps whose windows
/// overlap share one window (one fit), so the cost grows with the number of gaps, not
/// with the length of the take.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Window {
    /// [`Window::AUTO_SECONDS`] seconds each side of the gap (about three walking
    /// cycles). The default.
    #[default]
    Auto,
    /// This many seconds each side of the gap.
    Seconds(f64),
    /// This many frames (of the input) each side of the gap.
    Frames(usize),
    /// The whole take, every gap in one fit.
    Whole,
}

impl Window {
    /// Seconds each side of a gap for [`Window::Auto`].
    pub const AUTO_SECONDS: f64 = 3.0;
    /// The largest [`Window::Seconds`] accepted (one day).
    pub const MAX_SECONDS: f64 = 86_400.0;

    pub(crate) fn check(self) -> Result<Window> {
        match self {
            Window::Seconds(s) if !(s.is_finite() && s > 0.0 && s <= Self::MAX_SECONDS) => {
                Err(Error::InvalidParameter {
                    name: "window seconds",
                    value: s.to_string(),
                    reason: "must be positive and at most Window::MAX_SECONDS (one day); use Window::Whole for the whole take",
                })
            }
            Window::Frames(0) => Err(Error::InvalidParameter {
                name: "window frames",
                value: "0".into(),
                reason: "must be at least 1 (a gap needs an observed frame on each side)",
            }),
            w => Ok(w),
        }
    }

    /// Frames each side at `fps` (`None` for the whole take).
    fn margin(self, fps: f64) -> Option<usize> {
        match self {
            Window::Auto => Some((Self::AUTO_SECONDS * fps).ceil() as usize),
            Window::Seconds(s) => Some((s * fps).ceil().max(1.0) as usize),
            Window::Frames(f) => Some(f),
            Window::Whole => None,
        }
    }
}

/// One fit: the input frames it covers, the gaps inside, and the working frames (a
/// subset of the input frames, every `step`-th from the window's start).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Group {
    pub frames: Range<usize>,
    pub gaps: Vec<Range<usize>>,
    pub step: usize,
    pub working: Vec<usize>,
}

/// The decimation step that brings `fps` to about `working_fps` (1 when the input is
/// not faster), so working frames are input frames and never interpolated.
pub(crate) fn working_step(fps: f64, working_fps: f64) -> usize {
    if working_fps >= fps {
        1
    } else {
        ((fps / working_fps).round() as usize).max(1)
    }
}

/// Windows around the gaps, merged where they overlap.
pub(crate) fn groups(gaps: &Gaps, fps: f64, window: Window, step: usize) -> Vec<Group> {
    let n = gaps.n_frames();
    let mut out: Vec<Group> = Vec::new();
    for g in gaps.ranges() {
        let frames = match window.margin(fps) {
            Some(m) => g.start.saturating_sub(m)..g.end.saturating_add(m).min(n),
            None => 0..n,
        };
        match out.last_mut() {
            Some(last) if frames.start <= last.frames.end => {
                last.frames.end = last.frames.end.max(frames.end);
                last.gaps.push(g.clone());
            }
            _ => out.push(Group { frames, gaps: vec![g.clone()], step, working: vec![] }),
        }
    }
    for grp in &mut out {
        grp.working = working_frames(grp, gaps, step);
    }
    out
}

/// Every `step`-th frame of the window; step 1 when that grid would start or end in a
/// gap (a gap needs an observed working frame on each side).
fn working_frames(group: &mut Group, gaps: &Gaps, step: usize) -> Vec<usize> {
    let grid: Vec<usize> = group.frames.clone().step_by(step).collect();
    let missing = |t: usize| gaps.ranges().iter().any(|r| r.contains(&t));
    let edge_ok =
        grid.first().is_some_and(|&t| !missing(t)) && grid.last().is_some_and(|&t| !missing(t));
    if step > 1 && edge_ok {
        grid
    } else {
        group.step = 1;
        group.frames.clone().collect()
    }
}
