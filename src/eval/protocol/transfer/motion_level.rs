//! The per-fold methods of the transfer protocol: the Motion-level transfers (learned
//! from the other folds' whole takes, applied to the fold's walks) and the mean training
//! jog cycle, each scored once per fold with a [`Diagnosis`] of its error.

use std::time::Instant;

use ndarray::{Array3, ArrayView3, Axis};

use super::{
    cut_take, cycle_joints, foot_indices, CycleTake, Diagnosis, PairScore, TransferFold,
    TransferMethod, TransferOptions,
};
use crate::error::{Error, Result};
use crate::eval::metrics::{flight_share, root_relative, FootContact};
use crate::gidrm::Approximation;
use crate::motion::cycles::Cycle;
use crate::motion::Motion;
use crate::transfer::{mean_cycle, Pairing, Poses, Transfer, TransferModel};

/// The Transfer of a Motion-level `method`: [`TransferMethod::Motion`] the builder's
/// defaults on `options.config`; the others sparse on `options.inducing` points, each
/// with its pairing.
fn motion_transfer(
    method: TransferMethod,
    options: &TransferOptions,
    frames: usize,
) -> Result<Transfer> {
    let builder = Transfer::builder().frames_per_cycle(frames);
    let pairing = match method {
        TransferMethod::MotionAll
        | TransferMethod::MotionPhase
        | TransferMethod::MotionAnchored
        | TransferMethod::MotionAnchoredHalf
        | TransferMethod::MotionAligned => Pairing::EachCycle,
        TransferMethod::MotionMean => Pairing::MeanTypeII,
        TransferMethod::MotionSparse8 => Pairing::default(),
        _ => return builder.config(options.config.clone()).build(),
    };
    let sparse = Approximation::Sparse { inducing: options.inducing };
    // The sparse fit is what makes the stacked frames affordable: past the dense budget.
    builder.config(options.config.with_approximation(sparse)?).pairing(pairing).force(true).build()
}

/// The poses a Motion-level `method` applies its fitted model with.
fn poses_of(method: TransferMethod) -> Poses {
    match method {
        TransferMethod::MotionPhase => Poses::PhaseMean,
        TransferMethod::MotionAnchored | TransferMethod::MotionAnchored8 => Poses::ANCHORED,
        TransferMethod::MotionAnchoredHalf => Poses::Anchored { residual: 0.5 },
        TransferMethod::MotionAligned => Poses::Aligned,
        _ => Poses::Mapped,
    }
}

/// The other folds' takes with cycles (Transfer refuses a take without one).
fn training_takes(folds: &[TransferFold], fi: usize) -> (Vec<&CycleTake>, Vec<&CycleTake>) {
    let others = folds.iter().enumerate().filter(|(fj, _)| *fj != fi).map(|(_, f)| f);
    let with_cycles = |t: &&CycleTake| !t.cycles.is_empty();
    let walks = others.clone().flat_map(|f| f.walks.iter()).filter(with_cycles).collect();
    let jogs = others.map(|f| &f.jog).filter(with_cycles).collect();
    (walks, jogs)
}

/// The per-fold `method` on fold `fi`: learned from the other folds' takes (nothing of
/// fold `fi`), its predicted cycles scored against the true jog cycles. `learned` holds
/// the fold's models learned so far: a method whose transfer was learned already (as
/// [`TransferMethod::MotionPhase`], [`TransferMethod::MotionAnchored`] or
/// [`TransferMethod::MotionAligned`] after
/// [`TransferMethod::MotionAll`], [`TransferMethod::MotionAnchored8`] after
/// [`TransferMethod::Motion`]) applies that one.
pub(super) fn score_motion_level(
    folds: &[TransferFold],
    fi: usize,
    method: TransferMethod,
    options: &TransferOptions,
    learned: &mut Vec<(Transfer, TransferModel)>,
) -> Result<PairScore> {
    let fold = &folds[fi];
    let (walks, jogs) = training_takes(folds, fi);
    let frames = fold.jog.cycles[0].data.nrows();
    let clock = Instant::now();
    let predicted: Vec<CycleTake> = if method == TransferMethod::MeanJog {
        vec![mean_jog(&jogs)?]
    } else if method == TransferMethod::PhasePair {
        one_pair_phase(folds, fi, options, frames)?
    } else {
        let walks: Vec<Motion> = walks.iter().map(|w| w.motion.clone()).collect();
        let jogs: Vec<Motion> = jogs.iter().map(|j| j.motion.clone()).collect();
        let transfer = motion_transfer(method, options, frames)?;
        let model = match learned.iter().find(|(t, _)| *t == transfer) {
            Some((_, model)) => model.clone(),
            None => {
                let model = transfer.learn(&walks, &jogs)?;
                learned.push((transfer, model.clone()));
                model
            }
        };
        let model = model.with_poses(poses_of(method));
        let out =
            fold.walks.iter().map(|w| cut_take("transferred", &model.apply(&w.motion)?, frames));
        out.collect::<Result<_>>()?
    };
    let seconds = clock.elapsed().as_secs_f64();
    let feet = foot_indices(&fold.jog.motion, &options.feet)?;
    let fc = FootContact { floor_per_foot: true, ..FootContact::default() };
    let truths = cycle_joints(&fold.jog)?;
    let mut d = Accumulated::default();
    let mut flight = Vec::new();
    for take in &predicted {
        for (pj, c) in cycle_joints(take)?.iter().zip(&take.cycles) {
            flight.push(flight_share(pj.view(), &feet, &fc)?);
            d.cycle_frames.push(c.length());
            for t in &truths {
                d.add(pj.view(), t.view())?;
            }
        }
    }
    if d.n == 0 {
        return Err(Error::NotAvailable("the transferred motions yield no gait cycle"));
    }
    let skeleton = fold.jog.motion.skeleton();
    let joints = skeleton.map(|s| s.joints().iter().map(|j| j.name.clone()).collect());
    let truth_frames = fold.jog.cycles.iter().map(|c| c.length()).collect();
    let (error_mm, diagnosis) = d.finish(joints.unwrap_or_default(), truth_frames);
    Ok(PairScore { fold: fi, pair: 0, method, error_mm, flight, seconds, diagnosis })
}

/// [`TransferMethod::PhasePair`]: for each other fold, a one-pair transfer (its first
/// walk take with cycles, its jog) applied with `Poses::PhaseMean` to fold `fi`'s walks.
fn one_pair_phase(
    folds: &[TransferFold],
    fi: usize,
    options: &TransferOptions,
    frames: usize,
) -> Result<Vec<CycleTake>> {
    let transfer = Transfer::builder()
        .frames_per_cycle(frames)
        .config(options.config.clone())
        .pairing(Pairing::Count(1))
        .poses(Poses::PhaseMean)
        .build()?;
    let mut out = Vec::new();
    for (_, f) in folds.iter().enumerate().filter(|(fj, _)| *fj != fi) {
        let Some(walk) = f.walks.iter().find(|w| !w.cycles.is_empty()) else { continue };
        if f.jog.cycles.is_empty() {
            continue;
        }
        let (walk, jog) = (std::slice::from_ref(&walk.motion), std::slice::from_ref(&f.jog.motion));
        let model = transfer.learn(walk, jog)?;
        for w in &folds[fi].walks {
            out.push(cut_take("transferred", &model.apply(&w.motion)?, frames)?);
        }
    }
    Ok(out)
}

/// The mean of the training jog cycles (poses averaged frame by frame, each rotation
/// channel first shifted by whole turns to the first cycle's), as one take with one
/// cycle in the first jog's layout.
fn mean_jog(jogs: &[&CycleTake]) -> Result<CycleTake> {
    let cycles: Vec<_> = jogs.iter().flat_map(|j| j.cycles.iter()).collect();
    let data: Vec<_> = cycles.iter().map(|c| &c.data).collect();
    let rotations = jogs.first().map(|j| j.motion.rotation_channels()).unwrap_or_default();
    let mean = mean_cycle(&data, &rotations)
        .ok_or(Error::NotAvailable("the mean jog cycle needs a training jog with a cycle"))?;
    let length = cycles.iter().map(|c| c.length()).sum::<f64>() / cycles.len() as f64;
    let cycle = Cycle { start: 0.0, end: length, data: mean };
    Ok(CycleTake { name: "mean jog".into(), motion: jogs[0].motion.clone(), cycles: vec![cycle] })
}

/// Sums over (predicted cycle, true cycle) combinations.
#[derive(Default)]
struct Accumulated {
    n: usize,
    error: f64,
    best: f64,
    shift: f64,
    joint: Vec<f64>,
    cycle_frames: Vec<f64>,
}

/// Root-relative distance of every (frame, joint), mm.
fn distances(
    pred: ArrayView3<'_, f64>,
    truth: ArrayView3<'_, f64>,
) -> Result<ndarray::Array2<f64>> {
    if pred.dim() != truth.dim() {
        return Err(Error::Shape {
            what: "predicted cycle joints",
            expected: format!("{:?} (the true cycle's)", truth.dim()),
            got: format!("{:?}", pred.dim()),
        });
    }
    let (p, q): (Array3<f64>, Array3<f64>) = (root_relative(pred, 0)?, root_relative(truth, 0)?);
    let diff = p - q;
    Ok(diff.map_axis(Axis(2), |v| v.dot(&v).sqrt()))
}

impl Accumulated {
    /// Add one combination: its error, per joint, and at the best circular shift.
    fn add(&mut self, pred: ArrayView3<'_, f64>, truth: ArrayView3<'_, f64>) -> Result<()> {
        let dist = distances(pred, truth)?;
        let per_joint = dist.mean_axis(Axis(0)).ok_or(Error::TooFewFrames {
            what: "predicted cycle",
            needed: 1,
            got: 0,
        })?;
        if self.joint.is_empty() {
            self.joint = vec![0.0; per_joint.len()];
        }
        self.joint.iter_mut().zip(&per_joint).for_each(|(a, b)| *a += b);
        self.error += per_joint.mean().unwrap_or(0.0);
        let n = pred.dim().0;
        let (mut best, mut at) = (f64::INFINITY, 0i64);
        for s in 0..n {
            let mut rolled = pred.to_owned();
            for t in 0..n {
                rolled.index_axis_mut(Axis(0), t).assign(&pred.index_axis(Axis(0), (t + s) % n));
            }
            let e = distances(rolled.view(), truth)?.mean().unwrap_or(0.0);
            if e < best {
                let half = (n / 2) as i64;
                (best, at) = (e, if s as i64 > half { s as i64 - n as i64 } else { s as i64 });
            }
        }
        self.best += best;
        self.shift += at as f64;
        self.n += 1;
        Ok(())
    }

    /// The mean error and the diagnosis.
    fn finish(self, joints: Vec<String>, truth_frames: Vec<f64>) -> (f64, Option<Diagnosis>) {
        let n = self.n.max(1) as f64;
        let diagnosis = Diagnosis {
            joint_mm: self.joint.iter().map(|v| v / n).collect(),
            joints,
            best_shift_mm: self.best / n,
            mean_shift: self.shift / n,
            cycle_frames: self.cycle_frames,
            truth_frames,
        };
        (self.error / n, Some(diagnosis))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prediction that is the truth a few frames late scores its full error, nothing
    /// at the best shift, and the shift itself (signed, within half a cycle).
    #[test]
    fn the_best_shift_undoes_a_phase_lag() {
        let n = 16;
        let truth = Array3::from_shape_fn((n, 3, 3), |(t, j, k)| {
            let a = std::f64::consts::TAU * t as f64 / n as f64;
            if j == 0 {
                0.0
            } else {
                100.0 * (a + (j + k) as f64).sin()
            }
        });
        for lag in [3i64, -5] {
            let pred = Array3::from_shape_fn((n, 3, 3), |(t, j, k)| {
                truth[[(t as i64 - lag).rem_euclid(n as i64) as usize, j, k]]
            });
            let mut acc = Accumulated::default();
            acc.add(pred.view(), truth.view()).unwrap();
            let (error, d) = acc.finish(vec![], vec![]);
            let d = d.unwrap();
            assert!(error > 10.0, "lag {lag}: error {error}");
            assert!(d.best_shift_mm < 1e-9, "lag {lag}: best {}", d.best_shift_mm);
            assert_eq!(d.mean_shift, lag as f64, "lag {lag}");
            assert_eq!(d.joint_mm[0], 0.0, "the root is the origin");
        }
    }
}
