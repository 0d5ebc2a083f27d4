//! Gait cycles of unpaired clips, and the pairs a transfer model is fitted on.

use ndarray::{concatenate, Array2, Axis};

use crate::fill::root::RootColumns;
use crate::fill::ChannelSelection;
use crate::motion::cycles::{cut_cycles, find_contacts, trim_frozen_end, ContactParams, Side};
use crate::motion::prepare::Interp;
use crate::motion::Motion;
use crate::{Error, Result};

/// Which (type I cycle, type II cycle) pairs the model is fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Pairing {
    /// Every type I cycle with every type II cycle.
    All,
    /// This many pairs, evenly spaced over the list of all pairs (type I cycle major,
    /// type II cycle minor), so every type II cycle takes part when there are enough.
    /// All pairs when there are fewer.
    Count(usize),
}

impl Default for Pairing {
    /// Eight pairs.
    fn default() -> Self {
        Pairing::Count(8)
    }
}

/// The cycles of the clips of one type: each resampled to the same number of frames,
/// on unwrapped angles, with the clip each came from and its length in seconds.
#[derive(Debug, Clone)]
pub(crate) struct Cycles {
    pub data: Vec<Array2<f64>>,
    pub seconds: Vec<f64>,
    /// Root horizontal speed over each cycle (file units per second), when the clip has
    /// a root translation.
    pub speed: Vec<f64>,
    pub per_clip: Vec<usize>,
}

/// The root horizontal position (file units) of `motion` at fractional frame `t`.
pub(crate) fn root_xz(motion: &Motion, tx: usize, tz: usize, t: f64) -> (f64, f64) {
    let d = motion.data();
    let last = motion.n_frames().saturating_sub(1);
    let i = (t.floor() as usize).min(last.saturating_sub(1));
    let u = (t - i as f64).clamp(0.0, 1.0);
    let at = |c: usize| d[[i, c]] * (1.0 - u) + d[[(i + 1).min(last), c]] * u;
    (at(tx), at(tz))
}

/// Cut every clip at the contacts of `side` (frozen end frames trimmed first) into
/// cycles of `n` frames.
///
/// # Errors
/// [`Error::NoGaitCycle`] naming the first clip without a complete cycle.
pub(crate) fn cycles_of(
    clips: &[Motion],
    kind: &str,
    n: usize,
    side: Side,
    contacts: &ContactParams,
) -> Result<Cycles> {
    let mut out = Cycles { data: vec![], seconds: vec![], speed: vec![], per_clip: vec![] };
    for (k, clip) in clips.iter().enumerate() {
        let keep = trim_frozen_end(clip.data(), 1e-9);
        let clip = clip.frames(0, keep)?;
        let c = find_contacts(&clip, side, contacts)?;
        if c.len() < 2 {
            return Err(Error::NoGaitCycle { clip: format!("{kind} clip {k}"), found: c.len() });
        }
        let cyc = cut_cycles(&clip, &c, n, Interp::Cubic)?;
        let root = RootColumns::of(&clip);
        for cy in &cyc {
            let seconds = cy.length() / clip.fps();
            let speed = root.map_or(0.0, |r| {
                let (a, b) =
                    (root_xz(&clip, r.tx, r.tz, cy.start), root_xz(&clip, r.tx, r.tz, cy.end));
                ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt() / seconds
            });
            out.data.push(cy.data.clone());
            out.seconds.push(seconds);
            out.speed.push(speed);
        }
        out.per_clip.push(cyc.len());
    }
    Ok(out)
}

/// The indices (type I cycle, type II cycle) of the pairs to fit.
pub(crate) fn choose_pairs(n1: usize, n2: usize, pairing: Pairing) -> Vec<(usize, usize)> {
    let total = n1 * n2;
    let all = (0..total).map(|p| (p / n2, p % n2));
    match pairing {
        Pairing::Count(k) if k < total => {
            (0..k).map(|i| i * total / k).map(|p| (p / n2, p % n2)).collect()
        }
        _ => all.collect(),
    }
}

/// The pairs stacked as segments: type I matrix, segment starts, type II matrix.
pub(crate) fn stack(
    c1: &Cycles,
    c2: &Cycles,
    pairs: &[(usize, usize)],
    ch1: &ChannelSelection,
    ch2: &ChannelSelection,
) -> Result<(Array2<f64>, Vec<usize>, Array2<f64>)> {
    let a: Vec<Array2<f64>> =
        pairs.iter().map(|&(i, _)| c1.data[i].select(Axis(1), ch1.kept())).collect();
    let b: Vec<Array2<f64>> =
        pairs.iter().map(|&(_, j)| c2.data[j].select(Axis(1), ch2.kept())).collect();
    let starts = a.iter().scan(0, |s, m| Some(std::mem::replace(s, *s + m.nrows()))).collect();
    let shape = |e: ndarray::ShapeError| Error::Shape {
        what: "stacked cycles",
        expected: "cycles of one layout".into(),
        got: e.to_string(),
    };
    let va: Vec<_> = a.iter().map(|m| m.view()).collect();
    let vb: Vec<_> = b.iter().map(|m| m.view()).collect();
    let y1 = concatenate(Axis(0), &va).map_err(shape)?;
    let y2 = concatenate(Axis(0), &vb).map_err(shape)?;
    Ok((y1, starts, y2))
}
