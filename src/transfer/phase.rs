//! Where a transfer's type II poses come from: the model's mapping of each input pose,
//! the mean type II cycle at each input frame's gait phase, or that cycle plus the
//! model's difference between the input and the type I training cycles (anchored), or
//! the mean type II cycle at the phase the model reads (aligned).

use ndarray::{concatenate, Array2, ArrayView2, Axis};

use super::anchored::{anchor, anchored};
use super::pairing::{mean_cycle, Cycles};
use super::{map_poses, TransferModel};
use crate::fill::ChannelSelection;
use crate::gidrm::training::segment_ranges;
use crate::idrppo::align::align_segment;
use crate::motion::cycles::{find_contacts, ContactParams, Side};
use crate::motion::Motion;
use crate::{Error, Result};

/// The source of the type II poses (and root velocity) of [`TransferModel::apply`](super::TransferModel::apply).
/// (`PartialEq` but not `Eq`: [`Poses::Anchored`] holds an `f64`.)
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Poses {
    /// The paper's transfer: each input pose mapped to the latent space by the
    /// back-mapping g and out by f_2. The default.
    #[default]
    Mapped,
    /// The mean of the type II training cycles (poses and root velocity, frame by frame
    /// at the same phase) at each input frame's gait phase, the phase read from the
    /// input's left-foot contacts (linear between them, continued at the mean input
    /// cycle before the first and after the last). From unpaired clips nothing ties one
    /// type II cycle to one type I pose, so the mean at the right phase is the type II
    /// prediction with the least expected squared error; the input gives its timing and
    /// path, not its pose. Needs two left-foot contacts in the input.
    PhaseMean,
    /// The anchored (difference) transfer: [`Poses::PhaseMean`]'s mean type II cycle
    /// J at each input frame's phase plus `residual` times the model's difference
    /// between the input pose's mapping f_2(g(y_t)) and W_f, the mean mapping of the
    /// type I training cycles at the same phase: J(phi) + residual (f_2(g(y_t)) -
    /// W_f(phi)). Meant to cancel the mapping's phase-dependent bias while the input's
    /// pose still moves the output; the type I training cycles at their own phases
    /// return J on average (exactly only for a single one). `residual` within [0, 1]; 1 is the method
    /// ([`Poses::ANCHORED`]), 0 equals [`Poses::PhaseMean`]. Needs two left-foot
    /// contacts in the input.
    Anchored {
        /// The scale of the model's difference (1: the method).
        residual: f64,
    },
    /// The aligned transfer: the input's phase read through the model, not from its
    /// foot contacts. The input's poses are mapped by g and aligned by dynamic
    /// programming to each type I training cycle's latent path separately (monotone,
    /// cyclic: as [`Model::aligned_frames`](crate::Model::aligned_frames) on one
    /// segment); the output at each input frame is the mean over the training cycles of
    /// f_2 at the aligned point, poses and root velocity (the mean at the right phase,
    /// as [`Poses::PhaseMean`] argues, the phase here from the model). Needs no foot
    /// contact in the input.
    Aligned,
}

impl Poses {
    /// The anchored transfer with the full residual (scale 1).
    pub const ANCHORED: Poses = Poses::Anchored { residual: 1.0 };
}

impl TransferModel {
    /// The type II poses (f_2's layout) of the input `motion`, whose model channels
    /// (unwrapped, yaw about its running mean) are `x`.
    pub(super) fn type2_poses(
        &self,
        motion: &Motion,
        x: ArrayView2<'_, f64>,
    ) -> Result<Array2<f64>> {
        let missing = |what: &str| Error::InvalidModel {
            what: "transfer model".into(),
            reason: format!(
                "saved without the {what} {:?} reads: learn it again, or apply with Poses::Mapped",
                self.poses
            ),
        };
        match self.poses {
            Poses::Mapped => map_poses(&self.model, x),
            Poses::PhaseMean | Poses::Anchored { residual: 0.0 } => {
                let mean = self.type2_mean.as_ref().ok_or_else(|| missing("mean type II cycle"))?;
                Ok(sample_periodic(mean, &phases(motion)?))
            }
            Poses::Anchored { residual } => {
                let j = self.type2_mean.as_ref().ok_or_else(|| missing("mean type II cycle"))?;
                let w = self.type1_mapped_mean.as_ref();
                let w = w.ok_or_else(|| missing("mean mapped type I cycle"))?;
                let at = sample_periodic(&anchor(j, w, residual)?, &phases(motion)?);
                anchored(at, map_poses(&self.model, x)?.view(), residual)
            }
            Poses::Aligned => {
                let rotations = self.type2_channels.kept().iter().enumerate();
                let rotations: Vec<usize> = rotations
                    .filter(|(_, c)| self.type2_frame.rotation_channels().contains(c))
                    .map(|(k, _)| k)
                    .collect();
                aligned_mean(&self.model, x, &rotations)
            }
        }
    }
}

/// [`Poses::Aligned`]: g(x) aligned (cyclic) to each training segment's latent path
/// of `model`, and at each input frame the mean over the segments of f_2's mean at the
/// aligned point (each rotation column, `rotations`, shifted by whole turns to the
/// first segment's as [`mean_cycle`] does).
///
/// # Errors
/// [`Error::NotAvailable`] without f_2, and the errors of g and the alignment.
pub(crate) fn aligned_mean(
    model: &crate::Model,
    x: ArrayView2<'_, f64>,
    rotations: &[usize],
) -> Result<Array2<f64>> {
    let f2 = model.f2().ok_or(Error::NotAvailable("the aligned transfer needs f_2"))?;
    let z = model.back_map(x)?;
    let path = model.latent();
    let f2_path = f2.predict_mean(path)?;
    let per_segment = segment_ranges(path.nrows(), model.f1().segment_starts())?
        .into_iter()
        .map(|(a, b)| {
            let found = align_segment(z.view(), path.slice(ndarray::s![a..b, ..]), true)?;
            let rows: Vec<usize> = found.frames.iter().map(|f| f + a).collect();
            Ok(f2_path.select(Axis(0), &rows))
        })
        .collect::<Result<Vec<_>>>()?;
    let refs: Vec<&Array2<f64>> = per_segment.iter().collect();
    mean_cycle(&refs, rotations).ok_or(Error::TooFewFrames {
        what: "training segments",
        needed: 1,
        got: 0,
    })
}

/// The mean type II cycle in the model's output layout: the kept type II channels, then
/// the root velocity (along, across the travel).
pub(crate) fn mean_output_cycle(
    c2: &Cycles,
    ch2: &ChannelSelection,
    rotations: &[usize],
) -> Result<Array2<f64>> {
    let data: Vec<&Array2<f64>> = c2.data.iter().collect();
    let velocity: Vec<&Array2<f64>> = c2.velocity.iter().collect();
    let none = || Error::TooFewFrames { what: "type II cycles", needed: 1, got: 0 };
    let poses = mean_cycle(&data, rotations).ok_or_else(none)?.select(Axis(1), ch2.kept());
    let velocity = mean_cycle(&velocity, &[]).ok_or_else(none)?;
    concatenate(Axis(1), &[poses.view(), velocity.view()]).map_err(|e| Error::Shape {
        what: "mean type II cycle",
        expected: "one row of velocity per frame".into(),
        got: e.to_string(),
    })
}

/// The gait phase (cycles, fractional, increasing) of every frame of `motion`.
///
/// # Errors
/// [`Error::NoGaitCycle`] when the input has fewer than two left-foot contacts.
pub(crate) fn phases(motion: &Motion) -> Result<Vec<f64>> {
    let c = find_contacts(motion, Side::Left, &ContactParams::default())?;
    if c.len() < 2 {
        return Err(Error::NoGaitCycle {
            clip: "transfer input (Poses::PhaseMean and Poses::Anchored read its phase; Poses::Mapped does not)"
                .into(),
            found: c.len(),
        });
    }
    let m = c.len() - 1;
    let mean_len = (c[m] - c[0]) / m as f64;
    Ok((0..motion.n_frames())
        .map(|t| {
            let t = t as f64;
            match c.iter().rposition(|&ci| ci <= t) {
                None => (t - c[0]) / mean_len,
                Some(i) if i == m => m as f64 + (t - c[m]) / mean_len,
                Some(i) => i as f64 + (t - c[i]) / (c[i + 1] - c[i]),
            }
        })
        .collect())
}

/// `cycle` (n frames of one period, frame j at phase j / n) at each of `phases`, by a
/// periodic Catmull-Rom spline: continuous across the cycle's end.
pub(crate) fn sample_periodic(cycle: &Array2<f64>, phases: &[f64]) -> Array2<f64> {
    let n = cycle.nrows() as i64;
    let row = |j: i64| cycle.row(j.rem_euclid(n) as usize);
    let mut out = Array2::zeros((phases.len(), cycle.ncols()));
    for (k, &p) in phases.iter().enumerate() {
        let s = p.rem_euclid(1.0) * n as f64;
        let (j, u) = (s.floor() as i64, s - s.floor());
        let (a, b, c, d) = (row(j - 1), row(j), row(j + 1), row(j + 2));
        for ch in 0..cycle.ncols() {
            let (p0, p1, p2, p3) = (a[ch], b[ch], c[ch], d[ch]);
            out[[k, ch]] = p1
                + 0.5
                    * u
                    * (p2 - p0
                        + u * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3
                            + u * (3.0 * (p1 - p2) + p3 - p0)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spline passes through the cycle's frames, wraps at its end, and reproduces a
    /// sampled sinusoid between frames.
    #[test]
    fn periodic_sampling_interpolates_and_wraps() {
        let n = 32;
        let f = |p: f64| (std::f64::consts::TAU * p).sin();
        let cycle = Array2::from_shape_fn((n, 1), |(j, _)| f(j as f64 / n as f64));
        let at: Vec<f64> = vec![0.0, 0.25, 1.0, 2.5, -0.25, 0.1234, 0.77];
        let got = sample_periodic(&cycle, &at);
        for (k, &p) in at.iter().enumerate() {
            assert!((got[[k, 0]] - f(p)).abs() < 1e-3, "phase {p}: {} vs {}", got[[k, 0]], f(p));
        }
    }
}
