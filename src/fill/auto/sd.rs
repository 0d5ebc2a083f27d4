//! The auto method's predictive sd: empirical, from the errors its chosen candidate made
//! on the simulated gaps of the real gap's length (the take's own observed frames), as
//! a per-channel level times a profile over the relative position in the gap; and the
//! factor that calibrates a fallback's model sd on shorter simulated gaps.

use std::ops::Range;

use ndarray::Array2;

use super::decide::Candidate;
use super::simulate::{calibration_rounds, gap_rounds, measure_round, Simulated};
use super::Ctx;
use crate::fill::window::Group;

/// Exponents `a` of the profile family `(4 u (1 - u))^a` tried by [`empirical_sd`]: 0 is
/// flat, 1 the variance of a Brownian bridge, 2 and more an error that is pinned with
/// its slope at both ends (spline- and model-like fills of smooth motion).
const EXPONENTS: [f64; 9] = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0];

/// The sd of a gap of `len` frames (`len` x channels) from `residuals`, the chosen
/// candidate's errors (fill minus hidden truth, channel units) on simulated gaps of the
/// same length, each `len` x channels. Channel `k`'s level `r_k` is its RMS error over
/// all simulated entries; the profile over relative position `u = (i + 1) / (len + 1)`
/// is the member of `(4 u (1 - u))^a` (normalised to a mean square of 1 over the gap)
/// that best fits, by least squares, the squared errors pooled over simulations and
/// channels (each divided by `r_k^2`): a few simulations give too few values per frame
/// for a free profile, and pooling over channels keeps the shape stable. The sd is
/// `r_k` times the profile: 0 for a channel every simulation filled exactly. `None`
/// without residuals or when their shapes disagree.
pub(super) fn empirical_sd(residuals: &[&Array2<f64>]) -> Option<Array2<f64>> {
    let first = residuals.first()?;
    let (len, d) = first.dim();
    if len == 0 || residuals.iter().any(|r| r.dim() != (len, d)) {
        return None;
    }
    let level: Vec<f64> = (0..d)
        .map(|k| {
            let ss: f64 = residuals.iter().flat_map(|r| r.column(k).to_vec()).map(|e| e * e).sum();
            (ss / (len * residuals.len()) as f64).sqrt()
        })
        .collect();
    let pooled = pooled_profile(residuals, &level);
    let profile = best_profile(&pooled);
    Some(Array2::from_shape_fn((len, d), |(i, k)| level[k] * profile[i].sqrt()))
}

/// Mean over simulations and channels (of positive level) of the squared error divided
/// by the channel's squared level, per frame of the gap (1 everywhere when no channel
/// has a positive level).
fn pooled_profile(residuals: &[&Array2<f64>], level: &[f64]) -> Vec<f64> {
    let len = residuals[0].nrows();
    let live: Vec<usize> = (0..level.len()).filter(|&k| level[k] > 0.0).collect();
    if live.is_empty() {
        return vec![1.0; len];
    }
    let count = (live.len() * residuals.len()) as f64;
    (0..len)
        .map(|i| {
            let s: f64 = residuals
                .iter()
                .flat_map(|r| live.iter().map(move |&k| (r[[i, k]] / level[k]).powi(2)))
                .sum();
            s / count
        })
        .collect()
}

/// The normalised member of the profile family (squared sd per frame, mean 1) closest
/// to `pooled` in least squares.
fn best_profile(pooled: &[f64]) -> Vec<f64> {
    let mut best = (f64::INFINITY, vec![1.0; pooled.len()]);
    for a in EXPONENTS {
        let q = profile(pooled.len(), a);
        let loss: f64 = q.iter().zip(pooled).map(|(q, p)| (q - p).powi(2)).sum();
        if loss < best.0 {
            best = (loss, q);
        }
    }
    best.1
}

/// `(4 u (1 - u))^a` at `u = (i + 1) / (len + 1)`, scaled to a mean of 1 over the gap.
fn profile(len: usize, a: f64) -> Vec<f64> {
    let raw: Vec<f64> = (0..len)
        .map(|i| {
            let u = (i + 1) as f64 / (len + 1) as f64;
            (4.0 * u * (1.0 - u)).powf(a)
        })
        .collect();
    let mean = raw.iter().sum::<f64>() / len.max(1) as f64;
    raw.iter().map(|v| v / mean).collect()
}

/// The factor that brings the model's own sd to the level of the error it describes,
/// from calibration gaps (simulated gaps shorter than a fallback gap, which has no room
/// for its own length): `pairs` holds, per calibration gap, the chosen candidate's errors
/// (fill minus hidden truth) and the model fit's own sd there, both frames x channels.
/// With `E_k` and `P_k` channel `k`'s sums of squared errors and of squared sd over every
/// calibration gap, the factor is `sqrt(mean over k of E_k / P_k)`, over the channels with
/// `P_k > 0` (the sd's shape over channels and frames is the model's; only its level is
/// measured, each channel's ratio unit-free and counted once). `None` without such a
/// channel, when the shapes disagree, or when the factor is zero or not finite (an sd of 0
/// would claim the fill exact).
pub(super) fn calibration_factor(pairs: &[(&Array2<f64>, &Array2<f64>)]) -> Option<f64> {
    let d = pairs.first()?.0.ncols();
    if pairs.iter().any(|(e, p)| e.dim() != p.dim() || e.ncols() != d) {
        return None;
    }
    let ratios: Vec<f64> = (0..d)
        .filter_map(|k| {
            let square_sum = |a: &Array2<f64>| a.column(k).iter().map(|v| v * v).sum::<f64>();
            let e: f64 = pairs.iter().map(|(e, _)| square_sum(e)).sum();
            let p: f64 = pairs.iter().map(|(_, p)| square_sum(p)).sum();
            (p > 0.0).then(|| e / p)
        })
        .collect();
    if ratios.is_empty() {
        return None;
    }
    let c = (ratios.iter().sum::<f64>() / ratios.len() as f64).sqrt();
    (c.is_finite() && c > 0.0).then_some(c)
}

/// What calibrated a fallback gap's model sd.
pub(super) struct Calibration {
    /// The calibration gaps (input frames, shorter than the real gap).
    pub simulated: Vec<Range<usize>>,
    /// The factor of the model's sd ([`calibration_factor`]); `None`: not calibrated.
    pub factor: Option<f64>,
}

/// Calibrate, per real gap of window `g`, the model sd of a fallback gap: `choices[i]`
/// is the candidate that fills gap `i` when it had no simulated gap of its own length
/// (`None` otherwise). A model candidate's gap gets calibration gaps
/// ([`calibration_rounds`]), each filled by the plain model (the hedge: by the hedge;
/// the blend's and matched ends' fixed ramps would cover most of a short calibration
/// gap) from a model fit with it
/// hidden (the take's observed frames only), and the factor of the errors there against
/// the model's own sd, at least 1: the calibration gaps are shorter than the real gap,
/// and shorter gaps are easier relative to the model's sd, so a factor below 1 is not
/// evidence that the real gap's band is too wide (as f's leave-one-out level, it never
/// narrows the band). An error inside a calibration round never aborts the fill: the
/// round is left out (and without any round the gap's sd stays the model's own).
pub(super) fn calibrate(ctx: &Ctx, g: &Group, choices: &[Option<Candidate>]) -> Vec<Calibration> {
    let fallback: Vec<bool> =
        choices.iter().map(|c| c.is_some_and(Candidate::needs_model)).collect();
    let rounds = calibration_rounds(ctx, g, &fallback);
    let mut per_gap: Vec<Vec<Simulated>> = (0..g.gaps.len()).map(|_| Vec::new()).collect();
    for round in &rounds {
        for sim in measure_round(ctx, g, round).into_iter().flatten() {
            per_gap[sim.gap].push(sim);
        }
    }
    per_gap
        .iter()
        .zip(choices)
        .enumerate()
        .map(|(k, (sims, choice))| {
            let pairs: Vec<(Array2<f64>, Array2<f64>)> = sims
                .iter()
                .filter_map(|s| Some((residual(s, (*choice)?)?, s.model_sd.clone()?)))
                .collect();
            let refs: Vec<_> = pairs.iter().map(|(e, p)| (e, p)).collect();
            Calibration {
                simulated: gap_rounds(&rounds, k),
                factor: calibration_factor(&refs).map(|c| c.max(1.0)),
            }
        })
        .collect()
}

/// The errors on simulated gap `sim` that calibrate the sd of a gap filled by `choice`:
/// the plain model's for the model, the blend and the matched ends (the last two are the
/// model beyond a ramp of fixed length, which covers most of a short calibration gap and
/// little of the long real one, so their errors on the short gap are not the long gap's),
/// the hedge's own (the mean of the model's and linear interpolation's, as it fills).
fn residual(sim: &Simulated, choice: Candidate) -> Option<Array2<f64>> {
    let of = |c: Candidate| {
        Candidate::ALL.iter().position(|&x| x == c).and_then(|i| sim.residuals.get(i))
    };
    match choice {
        Candidate::Hedge => Some((of(Candidate::Model)? + of(Candidate::Linear)?) * 0.5),
        Candidate::Blend | Candidate::ModelEnds | Candidate::Model => of(Candidate::Model).cloned(),
        c => of(c).cloned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_level_is_each_channels_rms_and_the_profile_follows_the_pooled_errors() {
        // Errors shaped exactly like the a = 2 member, channel 1 three times channel 0,
        // two simulations of opposite sign.
        let len = 21;
        let q = profile(len, 2.0);
        let a = Array2::from_shape_fn((len, 2), |(i, k)| q[i].sqrt() * [1.0, 3.0][k]);
        let b = a.mapv(|v| -v);
        let sd = empirical_sd(&[&a, &b]).unwrap();
        for i in 0..len {
            assert!((sd[[i, 0]] - a[[i, 0]]).abs() < 1e-12, "{i}: {}", sd[[i, 0]]);
            assert!((sd[[i, 1]] - 3.0 * sd[[i, 0]]).abs() < 1e-12);
        }
        // The mean square of each channel's sd equals its mean squared error.
        let ms = sd.column(1).iter().map(|v| v * v).sum::<f64>() / len as f64;
        assert!((ms - 9.0).abs() < 1e-9, "{ms}");
        // Flat errors give a flat profile; the middle of the bridge shape is above its ends.
        let flat = Array2::from_elem((len, 1), 2.0);
        let sd = empirical_sd(&[&flat]).unwrap();
        assert!(sd.iter().all(|v| (v - 2.0).abs() < 1e-12));
        let q = profile(len, 1.0);
        assert!(q[len / 2] > 2.0 * q[0]);
    }

    #[test]
    fn the_calibration_factor_is_the_mean_channel_ratio_of_error_to_predicted_variance() {
        // Channel 0's errors are twice its predicted sd, channel 1's three times, over two
        // gaps of different lengths and levels; channel 2 has no predicted sd (the root's
        // path) and is left out however large its errors.
        let pred = |len: usize, level: f64| {
            Array2::from_shape_fn(
                (len, 3),
                |(i, k)| if k == 2 { 0.0 } else { level * (1.0 + i as f64) },
            )
        };
        let err = |p: &Array2<f64>| {
            Array2::from_shape_fn(p.dim(), |(i, k)| {
                [2.0, -3.0, 1e6][k] * p[[i, k]].max(f64::from(k == 2))
            })
        };
        let (p1, p2) = (pred(4, 0.5), pred(7, 2.0));
        let (e1, e2) = (err(&p1), err(&p2));
        let c = calibration_factor(&[(&e1, &p1), (&e2, &p2)]).unwrap();
        assert!((c - (6.5f64).sqrt()).abs() < 1e-12, "{c}");
        // The factor scales with the errors and against the sd.
        let c2 = calibration_factor(&[(&(&e1 * 3.0), &p1), (&(&e2 * 3.0), &p2)]).unwrap();
        assert!((c2 - 3.0 * c).abs() < 1e-12);
        let c3 = calibration_factor(&[(&e1, &(&p1 * 4.0)), (&e2, &(&p2 * 4.0))]).unwrap();
        assert!((c3 - c / 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_calibration_without_evidence_is_none() {
        let p = Array2::from_elem((5, 2), 1.0);
        assert!(calibration_factor(&[]).is_none());
        // Exact fills: a factor of 0 would claim the fill exact.
        assert!(calibration_factor(&[(&Array2::zeros((5, 2)), &p)]).is_none());
        // No predicted sd anywhere, or shapes that disagree.
        assert!(calibration_factor(&[(&p, &Array2::zeros((5, 2)))]).is_none());
        assert!(calibration_factor(&[(&p, &Array2::zeros((4, 2)))]).is_none());
        let nan = Array2::from_elem((5, 2), f64::NAN);
        assert!(calibration_factor(&[(&nan, &p)]).is_none());
    }

    #[test]
    fn each_candidate_is_calibrated_on_the_errors_its_sd_describes() {
        let of = |v: f64| Array2::from_elem((3, 2), v);
        // Candidate::ALL order: linear, spline, blend, model, matched ends.
        let sim = Simulated {
            gap: 0,
            errors: [0.0; 5],
            residuals: vec![of(4.0), of(3.0), of(2.0), of(1.0), of(5.0)],
            model_sd: None,
        };
        for c in [Candidate::Model, Candidate::Blend, Candidate::ModelEnds] {
            assert_eq!(residual(&sim, c), Some(of(1.0)), "{c:?}");
        }
        assert_eq!(residual(&sim, Candidate::Hedge), Some(of(2.5)));
        assert_eq!(residual(&sim, Candidate::Spline), Some(of(3.0)));
    }

    #[test]
    fn nothing_to_estimate_gives_none_or_zero() {
        assert!(empirical_sd(&[]).is_none());
        let (a, b) = (Array2::zeros((4, 2)), Array2::zeros((5, 2)));
        assert!(empirical_sd(&[&a, &b]).is_none());
        let sd = empirical_sd(&[&a]).unwrap();
        assert!(sd.iter().all(|&v| v == 0.0));
    }
}
