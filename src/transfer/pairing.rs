//! Gait cycles of unpaired clips, and the pairs a transfer model is fitted on.

use ndarray::{concatenate, Array2, Axis};

use crate::fill::root::RootColumns;
use crate::fill::ChannelSelection;
use crate::motion::cycles::{
    cut_cycles, find_contacts, trim_frozen_end, ContactParams, Cycle, Side,
};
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
    /// Every cycle of both types exactly as often as needed to take part once: max(n_I,
    /// n_II) pairs, pair k of type I cycle k mod n_I and type II cycle k mod n_II. Stacks
    /// every training cycle without the n_I x n_II repeats of [`Pairing::All`].
    EachCycle,
    /// Every type I cycle once, each with the mean type II cycle (the type II cycles
    /// averaged frame by frame at the same phase, and their root velocities). The clips
    /// are unpaired, so which type II cycle goes with a type I cycle is arbitrary: fitted
    /// on arbitrary pairs, f_2 must explain type II differences that no type I pose
    /// predicts (as noise, shrinking its output to the mean pose); the mean cycle is the
    /// one target every type I cycle agrees on. Its index in
    /// [`TransferReport::pairs`](super::TransferReport::pairs) is the number of type II
    /// cycles (one past the last).
    MeanTypeII,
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
    /// Per frame of each cycle, the root's horizontal velocity (file units per second)
    /// along and across the cycle's direction of travel (zero without a root).
    pub velocity: Vec<Array2<f64>>,
    pub per_clip: Vec<usize>,
}

/// The unit vector across a direction of travel, used both ways (learning and
/// applying), so the side of a sideways velocity is kept.
pub(crate) fn across(d: (f64, f64)) -> (f64, f64) {
    (d.1, -d.0)
}

/// The cycle's root velocity along and across its travel, per resampled frame.
fn cycle_velocity(clip: &Motion, cy: &Cycle, root: RootColumns) -> (f64, Array2<f64>) {
    let n = cy.data.nrows();
    let seconds = cy.length() / clip.fps();
    let p = |j: usize| {
        if j < n {
            (cy.data[[j, root.tx]], cy.data[[j, root.tz]])
        } else {
            root_xz(clip, root.tx, root.tz, cy.end)
        }
    };
    let (a, b) = (p(0), p(n));
    let dist = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let dir = if dist > 1e-12 { ((b.0 - a.0) / dist, (b.1 - a.1) / dist) } else { (0.0, 1.0) };
    let side = across(dir);
    let rate = n as f64 / seconds;
    let v = Array2::from_shape_fn((n, 2), |(j, k)| {
        let (dx, dz) = ((p(j + 1).0 - p(j).0) * rate, (p(j + 1).1 - p(j).1) * rate);
        let axis = if k == 0 { dir } else { side };
        dx * axis.0 + dz * axis.1
    });
    (dist / seconds, v)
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
    let mut out =
        Cycles { data: vec![], seconds: vec![], speed: vec![], velocity: vec![], per_clip: vec![] };
    for (k, clip) in clips.iter().enumerate() {
        let keep = trim_frozen_end(clip.data(), 1e-9)?;
        let clip = clip.frames(0, keep)?;
        let c = find_contacts(&clip, side, contacts)?;
        if c.len() < 2 {
            return Err(Error::NoGaitCycle { clip: format!("{kind} clip {k}"), found: c.len() });
        }
        let cyc = cut_cycles(&clip, &c, n, Interp::Cubic)?;
        let root = RootColumns::of(&clip);
        for cy in &cyc {
            let seconds = cy.length() / clip.fps();
            let (speed, velocity) =
                root.map_or((0.0, Array2::zeros((n, 2))), |r| cycle_velocity(&clip, cy, r));
            let mut data = cy.data.clone();
            // Each cycle's yaw about its mean: the heading is not the type's business.
            if let Some(y) = root.and_then(|r| r.yaw) {
                let m = data.column(y).sum() / data.nrows() as f64;
                data.column_mut(y).mapv_inplace(|v| v - m);
            }
            out.data.push(data);
            out.seconds.push(seconds);
            out.speed.push(speed);
            out.velocity.push(velocity);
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
        Pairing::EachCycle if total > 0 => (0..n1.max(n2)).map(|k| (k % n1, k % n2)).collect(),
        Pairing::MeanTypeII if total > 0 => (0..n1).map(|k| (k, n2)).collect(),
        _ => all.collect(),
    }
}

/// The mean of equally long cycles (frames x channels), frame by frame, each rotation
/// channel (`rotations`, degrees) of each cycle first shifted by whole turns to the
/// first cycle's mean (clips are unwrapped one by one, so one angle may differ by 360
/// between them). `None` for no cycle.
pub(crate) fn mean_cycle(cycles: &[&Array2<f64>], rotations: &[usize]) -> Option<Array2<f64>> {
    let first = cycles.first()?;
    let col_mean = |m: &Array2<f64>, c: usize| m.column(c).mean().unwrap_or(0.0);
    let mut mean = Array2::<f64>::zeros(first.raw_dim());
    for &cy in cycles {
        let mut cy = cy.clone();
        for &c in rotations {
            let turns = ((col_mean(first, c) - col_mean(&cy, c)) / 360.0).round();
            cy.column_mut(c).mapv_inplace(|v| v + 360.0 * turns);
        }
        mean += &cy;
    }
    Some(mean / cycles.len() as f64)
}

/// `cycles` with their [`mean_cycle`] appended (index `cycles.data.len()` before the
/// call), its root velocity, duration and speed the means of theirs.
pub(crate) fn with_mean(mut cycles: Cycles, rotations: &[usize]) -> Cycles {
    let data: Vec<&Array2<f64>> = cycles.data.iter().collect();
    let Some(mean) = mean_cycle(&data, rotations) else { return cycles };
    let velocity: Vec<&Array2<f64>> = cycles.velocity.iter().collect();
    let velocity = mean_cycle(&velocity, &[]).unwrap_or_else(|| Array2::zeros((0, 2)));
    let n = cycles.data.len() as f64;
    let seconds = cycles.seconds.iter().sum::<f64>() / n;
    let speed = cycles.speed.iter().sum::<f64>() / n;
    cycles.data.push(mean);
    cycles.velocity.push(velocity);
    cycles.seconds.push(seconds);
    cycles.speed.push(speed);
    cycles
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
    let b: Vec<Array2<f64>> = pairs
        .iter()
        .map(|&(_, j)| {
            let poses = c2.data[j].select(Axis(1), ch2.kept());
            concatenate(Axis(1), &[poses.view(), c2.velocity[j].view()])
        })
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| Error::Shape {
            what: "type II cycles",
            expected: "one row of velocity per frame".into(),
            got: e.to_string(),
        })?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cycles(data: Vec<Array2<f64>>) -> Cycles {
        let n = data.len();
        let velocity = (0..n).map(|k| Array2::from_elem((4, 2), k as f64)).collect();
        Cycles {
            data,
            seconds: (0..n).map(|k| 1.0 + k as f64).collect(),
            speed: vec![2.0; n],
            velocity,
            per_clip: vec![n],
        }
    }

    /// A rotation a whole turn away from the first cycle's counts as the same angle; a
    /// translation 360 away is averaged as it is.
    #[test]
    fn the_mean_cycle_shifts_rotations_by_whole_turns_only() {
        let a = Array2::from_shape_fn((4, 2), |(t, _)| 10.0 + t as f64);
        let b = &a + 360.0;
        let mean = mean_cycle(&[&a, &b], &[0]).unwrap();
        for t in 0..4 {
            assert!((mean[[t, 0]] - a[[t, 0]]).abs() < 1e-12, "rotation {}", mean[[t, 0]]);
            assert!((mean[[t, 1]] - a[[t, 1]] - 180.0).abs() < 1e-12, "other {}", mean[[t, 1]]);
        }
        assert!(mean_cycle(&[], &[0]).is_none());
    }

    /// MeanTypeII pairs every type I cycle once with the appended mean (index n_II), whose
    /// poses, velocity and duration are the type II cycles' means.
    #[test]
    fn mean_type2_pairs_each_type1_cycle_with_the_appended_mean() {
        let pairs = choose_pairs(5, 3, Pairing::MeanTypeII);
        assert_eq!(pairs, (0..5).map(|k| (k, 3)).collect::<Vec<_>>());
        let a = Array2::from_elem((4, 2), 1.0);
        let c = with_mean(cycles(vec![a.clone(), &a * 2.0, &a * 6.0]), &[]);
        assert_eq!(c.data.len(), 4);
        assert!(c.data[3].iter().all(|&v| (v - 3.0).abs() < 1e-12), "{:?}", c.data[3]);
        assert!(c.velocity[3].iter().all(|&v| (v - 1.0).abs() < 1e-12), "{:?}", c.velocity[3]);
        assert!((c.seconds[3] - 2.0).abs() < 1e-12 && (c.speed[3] - 2.0).abs() < 1e-12);
    }
}
