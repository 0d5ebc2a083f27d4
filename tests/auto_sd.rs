//! The sd of auto fills: finite, 0 on observed frames, positive in a gap with simulated
//! gaps and larger in its middle than next to the observed frames; its 95 % band holds
//! most of the hidden truth over several gaps of a generated noisy walk; it never reads
//! the real gap's truth; a fallback gap filled by a model candidate takes the model's own
//! sd scaled by its calibration on shorter simulated gaps, which moves no filled value,
//! reads no hidden value, and widens an sd too small for the fill.

mod common;

use std::ops::Range;

use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, Gaps, MethodUsed, Window};
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use ndarray::Array2;

/// A generated walk of `cycles` cycles (33 frames each, 30 fps) with white noise of
/// `noise_deg` on the moving rotations, seeded by `seed`.
fn noisy_walk(cycles: usize, noise_deg: f64, seed: u64) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = noise_deg;
    p.seed = seed;
    walk(&p).unwrap()
}

fn auto_fill(m: &Motion, gaps: &Gaps) -> Filled {
    fill_by(AutoFill::builder().model(common::quick_improved()).seed(5).build().unwrap(), m, gaps)
}

fn fill_by(auto: AutoFill, m: &Motion, gaps: &Gaps) -> Filled {
    let filler = Filler::builder().method(FillMethod::Auto(auto)).build().unwrap();
    filler.fill(m, gaps).unwrap()
}

/// The entries of `frames` with a positive sd, and those whose error (angles modulo
/// 360) is within 1 and 1.96 sd.
fn band(filled: &Filled, truth: &Motion, frames: Range<usize>) -> [usize; 3] {
    let sd = filled.sd.as_ref().expect("an auto fill carries an sd");
    let rotations = truth.rotation_channels();
    let mut out = [0; 3];
    for t in frames {
        for c in 0..sd.ncols() {
            if sd[[t, c]] <= 0.0 {
                continue;
            }
            let mut e = filled.motion.data()[[t, c]] - truth.data()[[t, c]];
            if rotations.contains(&c) {
                e = (e + 180.0).rem_euclid(360.0) - 180.0;
            }
            let z = e.abs() / sd[[t, c]];
            out[0] += 1;
            out[1] += usize::from(z <= 1.0);
            out[2] += usize::from(z <= 1.96);
        }
    }
    out
}

/// Mean sd over the channels at frame `t`.
fn mean_sd(filled: &Filled, t: usize) -> f64 {
    let sd = filled.sd.as_ref().unwrap();
    sd.row(t).sum() / sd.ncols() as f64
}

#[test]
fn the_sd_is_zero_on_observed_frames_positive_in_the_gap_and_largest_in_its_middle() {
    // A huge tie tolerance makes auto take linear interpolation, whose error grows
    // towards the middle of a 40-frame gap in a walk. (The model's error there is the
    // walk's white noise, flat over the gap, and so is the sd auto gives it.)
    let m = noisy_walk(8, 0.5, 7);
    let gap = 120..160;
    let lax = AutoFill::builder().model(common::quick_improved()).seed(5).tie_tolerance(1e9);
    let out = fill_by(lax.build().unwrap(), &m, &Gaps::single(m.n_frames(), gap.clone()).unwrap());
    assert_eq!(out.report.gaps[0].method, MethodUsed::Linear);
    let sd = out.sd.as_ref().expect("an auto fill carries an sd");
    assert_eq!(sd.dim(), m.data().dim());
    assert!(sd.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(!out.report.gaps[0].auto.as_ref().unwrap().simulated.is_empty());
    for t in (0..m.n_frames()).filter(|t| !gap.contains(t)) {
        assert!(sd.row(t).iter().all(|&v| v == 0.0), "observed frame {t} has an sd");
    }
    // Every channel that moves gets an sd in every frame of the gap; held channels none.
    let moving = &out.report.channels;
    for t in gap.clone() {
        for c in 0..sd.ncols() {
            let held = m.data().column(c).iter().all(|&v| v == m.data()[[0, c]]);
            if held {
                assert_eq!(sd[[t, c]], 0.0, "held channel {c} at {t}");
            } else if moving.kept().contains(&c) {
                assert!(sd[[t, c]] > 0.0, "channel {c} at frame {t}: {}", sd[[t, c]]);
            }
        }
    }
    let middle = mean_sd(&out, gap.start + gap.len() / 2);
    let (first, last) = (mean_sd(&out, gap.start), mean_sd(&out, gap.end - 1));
    assert!(middle > 1.2 * first.max(last), "middle {middle}, ends {first} {last}");
}

/// `m` with nonsense in the frames of `gap`: what a fill must not read.
fn with_gap_overwritten(m: &Motion, gap: Range<usize>) -> Motion {
    let mut data = m.data().to_owned();
    for t in gap {
        for c in 0..data.ncols() {
            data[[t, c]] = 500.0 - 3.0 * c as f64 + 7.0 * t as f64;
        }
    }
    m.with_data(data).unwrap()
}

#[test]
fn the_sd_never_reads_the_real_gaps_truth() {
    let m = noisy_walk(6, 0.5, 7);
    let gap = 95..110;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let out = auto_fill(&m, &gaps);
    let again = auto_fill(&with_gap_overwritten(&m, gap.clone()), &gaps);
    assert!(again.motion.data() == out.motion.data());
    assert!(again.sd == out.sd, "the sd changed with the gap's hidden values");
    assert!(out.sd.unwrap().iter().any(|&v| v > 0.0));
}

#[test]
fn the_95_percent_band_holds_most_of_the_truth_over_several_gaps() {
    // Six gaps of 10-45 frames in three generated noisy walks; the band of each gap is
    // built from three to six simulated gaps of its take, so it is itself noisy: over
    // all of them, between 91 % and 99 % of the hidden values lie within 1.96 sd and
    // between 64 % and 85 % within 1 sd (a Gaussian error: 95 % and 68 %).
    let mut total = [0usize; 3];
    for (seed, gaps) in
        [(3, [60..70, 150..180]), (11, [40..55, 130..175]), (19, [80..100, 170..190])]
    {
        let m = noisy_walk(8, 0.8, seed);
        let out = auto_fill(&m, &Gaps::new(m.n_frames(), &gaps).unwrap());
        for (k, g) in gaps.into_iter().enumerate() {
            // Every gap validated: the band is the empirical sd's, not a fallback's.
            let auto = out.report.gaps[k].auto.as_ref().expect("an auto report");
            assert!(!auto.simulated.is_empty(), "gap {g:?} of seed {seed} had no simulation");
            let b = band(&out, &m, g);
            (0..3).for_each(|i| total[i] += b[i]);
        }
    }
    let (one, two) = (total[1] as f64 / total[0] as f64, total[2] as f64 / total[0] as f64);
    assert!(total[0] > 1000, "{total:?}");
    // Measured 0.953 and 0.745 (seeded); the ranges leave about 4 points for rounding.
    assert!((0.91..=0.99).contains(&two), "95 % band holds {two:.3} ({total:?})");
    assert!((0.64..=0.85).contains(&one), "68 % band holds {one:.3} ({total:?})");
}

/// A filler of `auto` on windows of `window`.
fn auto_filler(auto: AutoFill, window: Window) -> Filler {
    Filler::builder().method(FillMethod::Auto(auto)).window(window).build().unwrap()
}

/// The model's own fill of `gap` alone, with the same model and window.
fn model_fill(m: &Motion, gap: Range<usize>, window: Window) -> Filled {
    let filler = Filler::builder()
        .method(FillMethod::Model(common::quick_improved()))
        .window(window)
        .build()
        .unwrap();
    filler.fill(m, &Gaps::single(m.n_frames(), gap).unwrap()).unwrap()
}

/// The one factor `sd = c * model_sd` over the entries of `frames` where the model's sd
/// is positive; panics when the entries disagree on it or `sd` is positive elsewhere.
fn common_factor(sd: &Array2<f64>, model_sd: &Array2<f64>, frames: Range<usize>) -> f64 {
    let mut c = None;
    for t in frames {
        for k in 0..sd.ncols() {
            if model_sd[[t, k]] > 0.0 {
                let r = sd[[t, k]] / model_sd[[t, k]];
                let c = *c.get_or_insert(r);
                assert!((r - c).abs() < 1e-9 * c, "factor {r} at ({t}, {k}), {c} elsewhere");
            } else {
                assert_eq!(sd[[t, k]], 0.0, "({t}, {k}) has an sd the model does not give");
            }
        }
    }
    c.expect("the model gave an sd")
}

#[test]
fn a_fallback_gap_takes_the_models_sd_scaled_by_its_calibration_and_a_spline_fallback_none() {
    // No room to simulate the gap's own 20 frames: the long gap goes to the blend (a
    // model candidate), whose sd is the model's own times one factor measured on shorter
    // simulated gaps; the short gap to the spline, not estimated (0).
    let m = noisy_walk(3, 0.5, 7);
    let gaps = Gaps::new(m.n_frames(), &[20..25, 60..80]).unwrap();
    let auto = AutoFill::builder().model(common::quick_improved()).seed(1).build().unwrap();
    let out = auto_filler(auto, Window::Frames(10)).fill(&m, &gaps).unwrap();
    let r = &out.report.gaps;
    assert_eq!((r[0].method, r[1].method), (MethodUsed::Spline, MethodUsed::Blend));
    let sd = out.sd.as_ref().unwrap();
    assert!((20..25).all(|t| sd.row(t).iter().all(|&v| v == 0.0)));
    let auto = r[1].auto.as_ref().unwrap();
    assert!(auto.fallback && auto.simulated.is_empty());
    assert!(r[0].auto.as_ref().unwrap().sd_calibration.is_empty());
    // Calibration gaps: shorter than the gap, in observed frames of its window.
    assert!(!auto.sd_calibration.is_empty());
    for c in &auto.sd_calibration {
        assert!(c.len() < 20 && c.start >= r[1].window.start && c.end <= r[1].window.end);
        assert!(c.end <= 60 || c.start >= 80, "calibration gap {c:?} overlaps the gap");
    }
    let model_sd = model_fill(&m, 60..80, Window::Frames(10)).sd.unwrap();
    let c = common_factor(sd, &model_sd, 60..80);
    assert!((c - auto.sd_scale.unwrap()).abs() < 1e-9 * c, "{c} {:?}", auto.sd_scale);
    assert!(c.is_finite() && c >= 1.0, "the calibration never narrows the band: {c}");
    assert!((60..80).all(|t| sd.row(t).iter().all(|v| v.is_finite() && *v >= 0.0)));
    assert!((60..80).all(|t| sd.row(t).iter().any(|&v| v > 0.0)));
}

#[test]
fn the_calibration_changes_no_filled_value_never_narrows_and_never_reads_the_gaps_truth() {
    // A 30-frame gap with 40 and 29 observed frames beside it: no simulated gap of 30
    // frames fits, shorter ones do. With the model as the fallback the fill is the model
    // fill's bit for bit; the calibrated sd is finite, positive wherever the model's is,
    // 0 on observed frames; overwriting the gap's hidden values changes neither.
    let m = noisy_walk(3, 0.5, 7);
    let gap = 40..70;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let auto = || {
        let b = AutoFill::builder().model(common::quick_improved()).seed(3);
        b.long_gap_fallback(MethodUsed::Model).build().unwrap()
    };
    let out = auto_filler(auto(), Window::Whole).fill(&m, &gaps).unwrap();
    let report = out.report.gaps[0].auto.as_ref().unwrap();
    assert!(report.fallback && !report.sd_calibration.is_empty());
    assert!(report.sd_calibration.iter().all(|c| c.len() < gap.len()));
    let model = model_fill(&m, gap.clone(), Window::Whole);
    assert!(out.motion.data() == model.motion.data(), "the calibration moved the fill");
    let sd = out.sd.as_ref().unwrap();
    let c = common_factor(sd, model.sd.as_ref().unwrap(), gap.clone());
    assert!(c.is_finite() && c >= 1.0 && report.sd_scale.is_some());
    // On this walk the model's errors on the shorter calibration gaps are below its sd:
    // the factor is held at 1 (the calibration never narrows), the model's own sd.
    assert_eq!(report.sd_scale, Some(1.0));
    assert!(sd.iter().all(|v| v.is_finite() && *v >= 0.0));
    for t in (0..m.n_frames()).filter(|t| !gap.contains(t)) {
        assert!(sd.row(t).iter().all(|&v| v == 0.0), "observed frame {t} has an sd");
    }
    let again = auto_filler(auto(), Window::Whole).fill(&with_gap_overwritten(&m, gap), &gaps);
    let again = again.unwrap();
    assert!(again.motion.data() == out.motion.data());
    assert!(again.sd == out.sd, "the sd changed with the gap's hidden values");
}

#[test]
fn the_blend_and_matched_ends_are_calibrated_on_the_models_errors() {
    // Their fill is the model beyond a fixed ramp, which covers most of a short
    // calibration gap: the factor is the model's, from the same calibration fits.
    let m = noisy_walk(3, 0.5, 7);
    let gaps = Gaps::single(m.n_frames(), 40..70).unwrap();
    let scale = |fallback: MethodUsed| {
        let b = AutoFill::builder().model(common::quick_improved()).seed(3);
        let out = auto_filler(b.long_gap_fallback(fallback).build().unwrap(), Window::Whole)
            .fill(&m, &gaps)
            .unwrap();
        assert_eq!(out.report.gaps[0].method, fallback);
        out.report.gaps[0].auto.as_ref().unwrap().sd_scale.expect("calibrated")
    };
    let model = scale(MethodUsed::Model);
    assert_eq!(scale(MethodUsed::Blend), model);
    assert_eq!(scale(MethodUsed::ModelMatchedEnds), model);
    // The hedge's own errors are not the model's.
    assert!((scale(MethodUsed::ModelLinearMean) - model).abs() > 1e-6 * model);
}

#[test]
fn the_calibration_widens_a_model_sd_that_is_too_small_for_the_fill() {
    // The hedge (the mean of the model and linear interpolation) takes the model's sd,
    // which describes the model's error; on a walk the hedge's error over a 30-frame gap
    // is half linear interpolation's across most of a cycle, above it. The calibration
    // measures the hedge on a shorter gap (20 frames) and widens the sd: its 95 % band
    // then holds more of the truth than the model's own.
    let m = noisy_walk(3, 0.2, 7);
    let gap = 40..70;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let b = AutoFill::builder().model(common::quick_improved()).seed(3);
    let auto = b.long_gap_fallback(MethodUsed::ModelLinearMean).build().unwrap();
    let out = auto_filler(auto.clone(), Window::Whole).fill(&m, &gaps).unwrap();
    assert_eq!(out.report.gaps[0].method, MethodUsed::ModelLinearMean);
    let model = model_fill(&m, gap.clone(), Window::Whole);
    let c = common_factor(out.sd.as_ref().unwrap(), model.sd.as_ref().unwrap(), gap.clone());
    let uncalibrated = Filled { sd: model.sd.clone(), ..out.clone() };
    let (wide, narrow) = (band(&out, &m, gap.clone()), band(&uncalibrated, &m, gap.clone()));
    // The construction: the model's own sd holds well under 90 % of the hedge's errors
    // (measured 78.8 %, seeded); calibrated (factor 1.39) it holds more (86.3 %).
    assert!((narrow[2] as f64) < 0.9 * narrow[0] as f64, "the model's own sd {narrow:?}");
    assert!(c > 1.2, "the hedge's sd was widened by only {c}");
    assert!(wide[2] > narrow[2], "calibrated {wide:?}, the model's own {narrow:?}");
    // A factor above 1 is measured on observed frames only: the gap's hidden values
    // change neither it nor the sd.
    let again = auto_filler(auto, Window::Whole).fill(&with_gap_overwritten(&m, gap), &gaps);
    let again = again.unwrap();
    let scale = |f: &Filled| f.report.gaps[0].auto.as_ref().unwrap().sd_scale;
    assert_eq!(scale(&again), scale(&out));
    assert!(again.sd == out.sd && again.motion.data() == out.motion.data());
}
