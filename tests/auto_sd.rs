//! The sd of auto fills: finite, 0 on observed frames, positive in a gap with simulated
//! gaps and larger in its middle than next to the observed frames; its 95 % band holds
//! most of the hidden truth over several gaps of a generated noisy walk; it never reads
//! the real gap's truth; a fallback gap filled by the model takes the model's own sd.

mod common;

use std::ops::Range;

use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, Gaps, MethodUsed, Window};
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;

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

#[test]
fn the_sd_never_reads_the_real_gaps_truth() {
    let m = noisy_walk(6, 0.5, 7);
    let gap = 95..110;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let out = auto_fill(&m, &gaps);
    let mut data = m.data().to_owned();
    for t in gap.clone() {
        for c in 0..data.ncols() {
            data[[t, c]] = 500.0 - 3.0 * c as f64 + 7.0 * t as f64;
        }
    }
    let again = auto_fill(&m.with_data(data).unwrap(), &gaps);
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

#[test]
fn a_fallback_gap_takes_the_models_sd_and_a_spline_fallback_none() {
    // No room to simulate: the long gap goes to the blend (a model candidate), whose sd
    // is the model's own; the short gap to the spline, not estimated (0).
    let m = noisy_walk(3, 0.5, 7);
    let gaps = Gaps::new(m.n_frames(), &[20..25, 60..80]).unwrap();
    let auto = AutoFill::builder().model(common::quick_improved()).seed(1).build().unwrap();
    let filler = Filler::builder()
        .method(FillMethod::Auto(auto))
        .window(Window::Frames(10))
        .build()
        .unwrap();
    let out = filler.fill(&m, &gaps).unwrap();
    let r = &out.report.gaps;
    assert_eq!((r[0].method, r[1].method), (MethodUsed::Spline, MethodUsed::Blend));
    let sd = out.sd.as_ref().unwrap();
    assert!((20..25).all(|t| sd.row(t).iter().all(|&v| v == 0.0)));
    assert!((60..80).all(|t| sd.row(t).iter().any(|&v| v > 0.0)));
    let model = Filler::builder()
        .method(FillMethod::Model(common::quick_improved()))
        .window(Window::Frames(10))
        .build()
        .unwrap()
        .fill(&m, &Gaps::single(m.n_frames(), 60..80).unwrap())
        .unwrap();
    let model_sd = model.sd.unwrap();
    let d = (60..80)
        .flat_map(|t| (0..sd.ncols()).map(move |c| (t, c)))
        .map(|(t, c)| (sd[[t, c]] - model_sd[[t, c]]).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-9, "the fallback's sd differs from the model's by {d}");
}
