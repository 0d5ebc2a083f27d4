//! Tests of the evaluation building blocks: metrics with known answers, the
//! gap-filling and transfer baselines, and the SVG plots.
// Gap lists are written as arrays of ranges, some with one gap.
#![allow(clippy::single_range_in_vec_init)]

use approx::assert_abs_diff_eq;
use idrppo::eval::*;
use idrppo::Error;
use ndarray::{s, Array2, Array3, Axis};

/// Deterministic pseudo-random numbers in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize, scale: f64) -> Array2<f64> {
        Array2::from_shape_fn((r, c), |_| scale * self.next())
    }
}

/// A small moving skeleton: frames x 5 joints x 3 (mm).
fn skeleton(n: usize) -> Array3<f64> {
    let mut rng = Lcg(7);
    let base = rng.matrix(5, 3, 300.0);
    Array3::from_shape_fn((n, 5, 3), |(t, j, c)| {
        base[[j, c]] + 10.0 * t as f64 * (c as f64 + 1.0) + 20.0 * ((t + j) as f64 * 0.3).sin()
    })
}

// ---------------------------------------------------------------------------
// Metrics
// ---------------------------------------------------------------------------

#[test]
fn shifted_skeleton_absolute_error_is_shift_and_root_relative_is_zero() {
    let truth = skeleton(12);
    let mut pred = truth.clone();
    for mut p in pred.lanes_mut(Axis(2)) {
        p[0] += 3.0;
        p[1] += 4.0;
        p[2] += 12.0;
    }
    let e = per_frame_joint_error(pred.view(), truth.view()).unwrap();
    assert_eq!(e.len(), 12);
    for v in &e {
        assert_abs_diff_eq!(*v, 13.0, epsilon = 1e-9);
    }
    assert_abs_diff_eq!(
        mean_joint_error(pred.view(), truth.view(), None).unwrap(),
        13.0,
        epsilon = 1e-9
    );
    for root in [0, 3] {
        let r = per_frame_joint_error_root_relative(pred.view(), truth.view(), root).unwrap();
        assert!(r.iter().all(|v| v.abs() < 1e-9));
        let m = mean_joint_error_root_relative(pred.view(), truth.view(), root, None).unwrap();
        assert!(m.abs() < 1e-9);
    }
}

#[test]
fn root_relative_puts_root_at_origin_and_keeps_offsets() {
    let j = skeleton(4);
    let r = root_relative(j.view(), 2).unwrap();
    for t in 0..4 {
        for c in 0..3 {
            assert_eq!(r[[t, 2, c]], 0.0);
            assert_abs_diff_eq!(r[[t, 4, c]], j[[t, 4, c]] - j[[t, 2, c]], epsilon = 1e-12);
        }
    }
    assert!(matches!(root_relative(j.view(), 5), Err(Error::InvalidParameter { .. })));
}

#[test]
fn masked_mean_joint_error_uses_selected_frames_only() {
    let truth = skeleton(6);
    let mut pred = truth.clone();
    // frame t: joint 0 displaced by t mm along x -> per-frame error t / 5
    for t in 0..6 {
        pred[[t, 0, 0]] += t as f64;
    }
    let mask = [false, true, false, true, false, false];
    let m = mean_joint_error(pred.view(), truth.view(), Some(&mask)).unwrap();
    assert_abs_diff_eq!(m, (1.0 + 3.0) / 2.0 / 5.0, epsilon = 1e-12);
    // root-relative with root 0: every other joint appears displaced by -t
    let r = mean_joint_error_root_relative(pred.view(), truth.view(), 0, Some(&mask)).unwrap();
    assert_abs_diff_eq!(r, (1.0 + 3.0) / 2.0 * 4.0 / 5.0, epsilon = 1e-12);
    assert!(matches!(
        mean_joint_error(pred.view(), truth.view(), Some(&[false; 6])),
        Err(Error::TooFewFrames { .. })
    ));
    assert!(matches!(
        mean_joint_error(pred.view(), truth.view(), Some(&[true; 5])),
        Err(Error::Shape { .. })
    ));
}

#[test]
fn joint_error_shape_and_finiteness_checks() {
    let a = skeleton(5);
    let b = skeleton(6);
    assert!(matches!(per_frame_joint_error(a.view(), b.view()), Err(Error::Shape { .. })));
    let two = Array3::<f64>::zeros((5, 5, 2));
    assert!(matches!(per_frame_joint_error(two.view(), two.view()), Err(Error::Shape { .. })));
    let mut nan = a.clone();
    nan[[2, 1, 0]] = f64::NAN;
    assert!(matches!(
        per_frame_joint_error(nan.view(), a.view()),
        Err(Error::NonFinite { row: 2, col: 1, .. })
    ));
}

#[test]
fn summary_statistics() {
    let s = summarize(&[4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!(s.n, 4);
    assert_abs_diff_eq!(s.mean, 2.5);
    assert_abs_diff_eq!(s.median, 2.5);
    assert_eq!((s.min, s.max), (1.0, 4.0));
    assert_abs_diff_eq!(s.std, (5.0f64 / 3.0).sqrt(), epsilon = 1e-12);
    assert_eq!(summarize(&[7.0]).unwrap().median, 7.0);
    assert!(summarize(&[]).is_err());
    assert!(summarize(&[1.0, f64::NAN]).is_err());
}

#[test]
fn channel_rms_over_all_and_masked_frames() {
    let mut rng = Lcg(3);
    let truth = rng.matrix(8, 4, 30.0);
    let mut pred = truth.clone();
    let mask = [false, false, true, true, true, false, false, false];
    for t in 2..5 {
        pred.row_mut(t).mapv_inplace(|v| v + 2.0);
    }
    assert_abs_diff_eq!(
        channel_rms(pred.view(), truth.view(), Some(&mask)).unwrap(),
        2.0,
        epsilon = 1e-12
    );
    assert_abs_diff_eq!(
        channel_rms(pred.view(), truth.view(), None).unwrap(),
        (4.0f64 * 3.0 / 8.0).sqrt(),
        epsilon = 1e-12
    );
    let wrong = rng.matrix(8, 3, 1.0);
    assert!(matches!(channel_rms(wrong.view(), truth.view(), None), Err(Error::Shape { .. })));
}

#[test]
fn frozen_sequence_has_duplicate_rate_one() {
    let one = skeleton(1);
    let frozen = one.broadcast((7, 5, 3)).unwrap().to_owned();
    let d = duplicate_frames(frozen.view(), 1e-6, Displacement::MaxJoint).unwrap();
    assert_eq!(d.duplicates, 6);
    assert_eq!(d.rate, 1.0);
    assert_eq!(d.longest_run, 7);

    // moving, then frames 3..=6 frozen (4 frames, 3 frozen transitions), then moving
    let mut m = skeleton(10);
    for t in 4..=6 {
        let f = m.index_axis(Axis(0), 3).to_owned();
        m.index_axis_mut(Axis(0), t).assign(&f);
    }
    let d = duplicate_frames(m.view(), 1e-6, Displacement::MaxJoint).unwrap();
    assert_eq!(d.duplicates, 3);
    assert_abs_diff_eq!(d.rate, 3.0 / 9.0);
    assert_eq!(d.longest_run, 4);

    let moving = duplicate_frames(skeleton(10).view(), 1e-6, Displacement::MeanJoint).unwrap();
    assert_eq!((moving.duplicates, moving.longest_run), (0, 0));
}

#[test]
fn duplicate_criterion_max_versus_mean() {
    // one of 4 joints moves 1 mm per frame, the rest stand still
    let mut j = Array3::<f64>::zeros((5, 4, 3));
    for t in 0..5 {
        j[[t, 0, 0]] = t as f64;
    }
    let max = duplicate_frames(j.view(), 0.5, Displacement::MaxJoint).unwrap();
    let mean = duplicate_frames(j.view(), 0.5, Displacement::MeanJoint).unwrap();
    assert_eq!(max.rate, 0.0);
    assert_eq!(mean.rate, 1.0);
    // the same on channels
    let y = Array2::from_shape_fn((5, 4), |(t, c)| if c == 0 { t as f64 } else { 0.0 });
    assert_eq!(duplicate_frames_channels(y.view(), 0.5, Displacement::MaxJoint).unwrap().rate, 0.0);
    assert_eq!(
        duplicate_frames_channels(y.view(), 0.5, Displacement::MeanJoint).unwrap().rate,
        1.0
    );
    assert!(duplicate_frames(j.view(), 0.0, Displacement::MaxJoint).is_err());
    assert!(duplicate_frames(j.slice(s![..1, .., ..]), 0.1, Displacement::MaxJoint).is_err());
}

#[test]
fn cubic_motion_has_constant_jerk() {
    // x(t) = c s^3 with s = t / fps has third derivative 6 c; the scaled third
    // difference is exact for a cubic.
    let fps = 30.0;
    let c = 1000.0; // mm / s^3
    let n = 20;
    let mut rng = Lcg(11);
    let offs = rng.matrix(4, 3, 100.0);
    let dir = [0.6, 0.0, 0.8]; // unit vector
    let j = Array3::from_shape_fn((n, 4, 3), |(t, k, a)| {
        let s = t as f64 / fps;
        offs[[k, a]] + dir[a] * c * s * s * s + 50.0 * s * s - 7.0 * s // + quadratic part
    });
    let per = jerk_per_frame(j.view(), fps).unwrap();
    assert_eq!(per.len(), n - 3);
    for v in &per {
        assert_abs_diff_eq!(*v, 6.0 * c, epsilon = 1e-6);
    }
    assert_abs_diff_eq!(mean_jerk(j.view(), fps).unwrap(), 6.0 * c, epsilon = 1e-6);
    // twice the cubic amplitude -> jerk ratio 2
    let j2 = Array3::from_shape_fn((n, 4, 3), |(t, k, a)| {
        let s = t as f64 / fps;
        offs[[k, a]] + dir[a] * 2.0 * c * s * s * s
    });
    assert_abs_diff_eq!(jerk_ratio(j2.view(), fps, j.view(), fps).unwrap(), 2.0, epsilon = 1e-9);
    // quadratic motion: zero jerk, so it cannot be a reference
    let q = Array3::from_shape_fn((n, 4, 3), |(t, _, _)| (t * t) as f64);
    assert!(mean_jerk(q.view(), fps).unwrap().abs() < 1e-6);
    assert!(jerk_ratio(j.view(), fps, q.view(), fps).is_err());
    assert!(jerk_per_frame(j.slice(s![..3, .., ..]), fps).is_err());
}

#[test]
fn bone_lengths_invariant_under_rigid_motion() {
    let bones = [(0, 1), (1, 2), (2, 3), (1, 4)];
    let base = skeleton(1).index_axis(Axis(0), 0).to_owned();
    let n = 9;
    let mut j = Array3::<f64>::zeros((n, 5, 3));
    for t in 0..n {
        let a = 0.4 * t as f64;
        let (cs, sn) = (a.cos(), a.sin());
        for k in 0..5 {
            let p = base.row(k);
            // rotation about the vertical axis plus a translation
            j[[t, k, 0]] = cs * p[0] + sn * p[2] + 15.0 * t as f64;
            j[[t, k, 1]] = p[1] + 2.0;
            j[[t, k, 2]] = -sn * p[0] + cs * p[2] - 4.0 * t as f64;
        }
    }
    let l = bone_lengths(j.view(), &bones).unwrap();
    assert_eq!(l.dim(), (n, 4));
    assert!(bone_length_drift(j.view(), &bones).unwrap() < 1e-9);
    // the error metrics are then zero between a motion and itself, whatever the root
    assert_eq!(mean_joint_error(j.view(), j.view(), None).unwrap(), 0.0);
    // stretch bone (2, 3) by 5 mm along its direction in one frame
    let mut st = j.clone();
    let d = &st.slice(s![4, 3, ..]) - &st.slice(s![4, 2, ..]);
    let len = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    let add = d.mapv(|v| v / len * 5.0);
    let mut p3 = st.slice_mut(s![4, 3, ..]);
    p3 += &add;
    assert_abs_diff_eq!(bone_length_drift(st.view(), &bones).unwrap(), 5.0, epsilon = 1e-9);
    assert!(bone_lengths(j.view(), &[(0, 5)]).is_err());
}

/// Two feet (joints 0 and 1) with given heights (Y) and x positions.
fn feet(heights: &[[f64; 2]], xs: &[[f64; 2]]) -> Array3<f64> {
    let n = heights.len();
    Array3::from_shape_fn((n, 2, 3), |(t, f, a)| match a {
        0 => xs[t][f],
        1 => heights[t][f],
        _ => 0.0,
    })
}

#[test]
fn foot_skating_measures_sliding_in_contact_only() {
    let fps = 30.0;
    // foot 0 planted at floor height 10 and sliding 2 mm per frame; foot 1 high and fast
    let heights: Vec<[f64; 2]> = (0..10).map(|_| [10.0, 200.0]).collect();
    let xs: Vec<[f64; 2]> = (0..10).map(|t| [2.0 * t as f64, 50.0 * t as f64]).collect();
    let j = feet(&heights, &xs);
    let cfg = FootContact::default();
    let s = foot_skating(j.view(), &[0, 1], fps, &cfg).unwrap();
    assert_eq!(s.floor, 10.0);
    assert_eq!(s.contact_transitions, 9);
    assert_abs_diff_eq!(s.mean_speed, 60.0, epsilon = 1e-9);
    // planted foot: no skating
    let still: Vec<[f64; 2]> = (0..10).map(|t| [0.0, 50.0 * t as f64]).collect();
    let j = feet(&heights, &still);
    let s = foot_skating(j.view(), &[0, 1], fps, &cfg).unwrap();
    assert_eq!(s.mean_speed, 0.0);
    // the vertical axis is a parameter: with Z up (all zero) every foot is in contact
    let z_up = FootContact { vertical_axis: 2, ..FootContact::default() };
    let s = foot_skating(j.view(), &[0, 1], fps, &z_up).unwrap();
    assert_eq!(s.contact_transitions, 18);
    assert_abs_diff_eq!(s.mean_speed, 50.0 * fps / 2.0, epsilon = 1e-9);
    assert!(foot_skating(j.view(), &[2], fps, &cfg).is_err());
    assert!(foot_skating(j.view(), &[], fps, &cfg).is_err());
}

#[test]
fn flight_share_counts_frames_with_both_feet_up() {
    let h = [
        [0.0, 0.0],
        [40.0, 0.0],
        [40.0, 40.0],
        [45.0, 31.0],
        [0.0, 40.0],
        [29.0, 60.0],
        [50.0, 50.0],
        [0.0, 0.0],
    ];
    let xs = [[0.0; 2]; 8];
    let j = feet(&h, &xs);
    let cfg = FootContact::default();
    assert_abs_diff_eq!(flight_share(j.view(), &[0, 1], &cfg).unwrap(), 3.0 / 8.0, epsilon = 1e-12);
    // with a given floor at 10 (limit 40) only frame 6 is in flight
    let low = FootContact { floor: Some(10.0), ..FootContact::default() };
    assert_abs_diff_eq!(flight_share(j.view(), &[0, 1], &low).unwrap(), 1.0 / 8.0, epsilon = 1e-12);
    let contacts = foot_contacts(j.view(), &[0, 1], &cfg).unwrap();
    assert_eq!(contacts.dim(), (8, 2));
    assert!(contacts[[0, 0]] && !contacts[[1, 0]] && contacts[[1, 1]]);
}

#[test]
fn cadence_from_periodic_contacts() {
    let fps = 30.0;
    // each foot is down for 5 frames of every 10, the feet half a cycle apart
    let h: Vec<[f64; 2]> = (0..45)
        .map(|t| {
            let up = |p: usize| if p % 10 < 5 { 0.0 } else { 100.0 };
            [up(t), up(t + 5)]
        })
        .collect();
    let j = feet(&h, &vec![[0.0; 2]; 45]);
    let c = cadence(j.view(), &[0, 1], fps, &FootContact::default()).unwrap();
    assert_eq!(c.touchdowns[0], vec![10, 20, 30, 40]);
    assert_eq!(c.touchdowns[1], vec![5, 15, 25, 35]);
    assert_abs_diff_eq!(c.cycles_per_second.unwrap(), 3.0, epsilon = 1e-12);
    assert_abs_diff_eq!(c.steps_per_second.unwrap(), 6.0, epsilon = 1e-12);
    assert_abs_diff_eq!(c.touchdowns_per_second, 8.0 * fps / 45.0, epsilon = 1e-12);
    // a single touch-down per foot: no interval, no cycle rate
    let c = cadence(j.slice(s![..12, .., ..]), &[0, 1], fps, &FootContact::default()).unwrap();
    assert!(c.cycles_per_second.is_none() && c.steps_per_second.is_none());
}

// ---------------------------------------------------------------------------
// Gap-filling baselines
// ---------------------------------------------------------------------------

fn fillers() -> Vec<Box<dyn GapFiller>> {
    vec![
        Box::new(ZeroVelocity),
        Box::new(MeanPose),
        Box::new(LinearInterpolation),
        Box::new(NaturalCubicSpline),
        Box::new(CatmullRom),
    ]
}

fn mask_from(n: usize, missing: &[std::ops::Range<usize>]) -> Vec<bool> {
    let mut m = vec![false; n];
    for r in missing {
        for t in r.clone() {
            m[t] = true;
        }
    }
    m
}

#[test]
fn observed_frames_unchanged_and_nan_in_gaps_ignored() {
    let mut rng = Lcg(5);
    let y = rng.matrix(30, 4, 50.0);
    let missing = mask_from(30, &[0..2, 7..12, 15..16, 20..23, 28..30]);
    let mut with_nan = y.clone();
    for (t, &m) in missing.iter().enumerate() {
        if m {
            with_nan.row_mut(t).fill(f64::NAN);
        }
    }
    for f in fillers() {
        let out = f.fill(with_nan.view(), &missing).unwrap();
        assert_eq!(out.dim(), y.dim(), "{}", f.name());
        assert!(out.iter().all(|v| v.is_finite()), "{}", f.name());
        for (t, &m) in missing.iter().enumerate() {
            if !m {
                assert_eq!(out.row(t), y.row(t), "{} frame {t}", f.name());
            }
        }
    }
}

#[test]
fn filler_input_checks() {
    let y = Array2::<f64>::zeros((6, 2));
    for f in fillers() {
        assert!(matches!(f.fill(y.view(), &[true; 6]), Err(Error::InvalidMask(_))));
        assert!(matches!(f.fill(y.view(), &[false; 5]), Err(Error::Shape { .. })));
        let mut bad = y.clone();
        bad[[2, 1]] = f64::INFINITY;
        assert!(matches!(
            f.fill(bad.view(), &[false; 6]),
            Err(Error::NonFinite { row: 2, col: 1, .. })
        ));
        // nothing missing: a copy
        assert_eq!(f.fill(y.view(), &[false; 6]).unwrap(), y);
    }
}

#[test]
fn zero_velocity_holds_last_observed_frame() {
    let y = Array2::from_shape_fn((12, 3), |(t, c)| (t * 10 + c) as f64);
    let missing = mask_from(12, &[0..2, 4..8, 11..12]);
    let out = ZeroVelocity.fill(y.view(), &missing).unwrap();
    for t in 0..2 {
        assert_eq!(out.row(t), y.row(2)); // start: first observed frame
    }
    for t in 4..8 {
        assert_eq!(out.row(t), y.row(3));
    }
    assert_eq!(out.row(11), y.row(10));
    let mean = MeanPose.fill(y.view(), &missing).unwrap();
    // observed frames 2, 3, 8, 9, 10 -> mean t = 6.4
    assert_abs_diff_eq!(mean[[5, 0]], 64.0, epsilon = 1e-12);
}

#[test]
fn interpolators_reproduce_linear_motion_and_hold_at_edges() {
    let y =
        Array2::from_shape_fn((40, 3), |(t, c)| 5.0 * c as f64 - 1.5 * t as f64 * (c as f64 - 1.0));
    let missing = mask_from(40, &[0..3, 5..6, 9..20, 24..26, 36..40]);
    let interps: Vec<Box<dyn GapFiller>> =
        vec![Box::new(LinearInterpolation), Box::new(NaturalCubicSpline), Box::new(CatmullRom)];
    for f in interps {
        let out = f.fill(y.view(), &missing).unwrap();
        for t in 3..36 {
            for c in 0..3 {
                assert_abs_diff_eq!(out[[t, c]], y[[t, c]], epsilon = 1e-9);
            }
        }
        for t in 0..3 {
            assert_eq!(out.row(t), y.row(3), "{}: hold at start", f.name());
        }
        for t in 36..40 {
            assert_eq!(out.row(t), y.row(35), "{}: hold at end", f.name());
        }
    }
}

#[test]
fn natural_spline_matches_closed_form_with_uneven_knots() {
    // knots 0, 4, 10 with values 0, 1, 0: M1 = -1/8 and
    // S(x) = M1 x^3 / 24 + (1/4 - 4 M1 / 6) x on [0, 4],
    // S(x) = M1 u^3 / 36 + (1/6 - M1) u with u = 10 - x on [4, 10].
    let mut y = Array2::<f64>::zeros((11, 2));
    y[[4, 0]] = 1.0;
    y[[4, 1]] = -3.0; // second channel: scaled by -3
    let mut missing = vec![true; 11];
    for t in [0, 4, 10] {
        missing[t] = false;
    }
    let out = NaturalCubicSpline.fill(y.view(), &missing).unwrap();
    let m1 = -0.125;
    for t in 0..=10 {
        let x = t as f64;
        let expect = if x <= 4.0 {
            m1 * x.powi(3) / 24.0 + (0.25 - 4.0 * m1 / 6.0) * x
        } else {
            let u = 10.0 - x;
            m1 * u.powi(3) / 36.0 + (1.0 / 6.0 - m1) * u
        };
        assert_abs_diff_eq!(out[[t, 0]], expect, epsilon = 1e-12);
        assert_abs_diff_eq!(out[[t, 1]], -3.0 * expect, epsilon = 1e-12);
    }
    // two observed frames only: linear interpolation
    let mut m2 = vec![true; 11];
    m2[0] = false;
    m2[4] = false;
    let out = NaturalCubicSpline.fill(y.view(), &m2).unwrap();
    assert_abs_diff_eq!(out[[2, 0]], 0.5, epsilon = 1e-12);
    assert_eq!(out.row(8), y.row(4));
}

#[test]
fn spline_beats_linear_on_smooth_motion() {
    // a smooth periodic channel with one 8-frame gap
    let y = Array2::from_shape_fn((60, 2), |(t, c)| 30.0 * (t as f64 * 0.15 + c as f64).sin());
    let missing = mask_from(60, &[26..34]);
    let truth_err = |f: &dyn GapFiller| {
        let out = f.fill(y.view(), &missing).unwrap();
        channel_rms(out.view(), y.view(), Some(&missing)).unwrap()
    };
    let lin = truth_err(&LinearInterpolation);
    let spl = truth_err(&NaturalCubicSpline);
    let cr = truth_err(&CatmullRom);
    assert!(spl < 0.2 * lin, "spline {spl} vs linear {lin}");
    assert!(cr < lin, "Catmull-Rom {cr} vs linear {lin}");
}

#[test]
fn catmull_rom_reproduces_quadratics_with_uneven_gaps() {
    let y = Array2::from_shape_fn((30, 2), |(t, c)| {
        let x = t as f64;
        0.3 * x * x - 2.0 * x + 1.0 + 10.0 * c as f64 * x
    });
    let missing = mask_from(30, &[1..3, 5..11, 13..14, 17..25, 27..29]);
    let out = CatmullRom.fill(y.view(), &missing).unwrap();
    for t in 0..30 {
        for c in 0..2 {
            assert_abs_diff_eq!(out[[t, c]], y[[t, c]], epsilon = 1e-9);
        }
    }
}

// ---------------------------------------------------------------------------
// Transfer baselines
// ---------------------------------------------------------------------------

#[test]
fn nearest_frame_returns_the_pair_on_training_inputs() {
    let mut rng = Lcg(21);
    let xi = rng.matrix(25, 6, 40.0);
    let xii = rng.matrix(25, 4, 40.0);
    for standardize in [false, true] {
        let m = NearestFrame::fit_with(xi.view(), xii.view(), standardize).unwrap();
        assert_eq!(m.predict(xi.view()).unwrap(), xii);
        assert_eq!(m.nearest(xi.view()).unwrap(), (0..25).collect::<Vec<_>>());
    }
    // a perturbed input still finds its frame
    let m = NearestFrame::fit(xi.view(), xii.view()).unwrap();
    let q = &xi.slice(s![7..8, ..]) + 0.01;
    assert_eq!(m.predict(q.view()).unwrap().row(0), xii.row(7));
    assert!(matches!(m.predict(rng.matrix(2, 5, 1.0).view()), Err(Error::Shape { .. })));
    assert!(matches!(
        NearestFrame::fit(xi.view(), xii.slice(s![..24, ..])),
        Err(Error::Shape { .. })
    ));
}

#[test]
fn standardised_nearest_frame_ignores_channel_scale() {
    // channel 1 has a huge scale but carries no information about the pairing
    let xi = Array2::from_shape_fn((4, 2), |(t, c)| {
        if c == 0 {
            t as f64
        } else {
            [0.0, 1000.0, 0.0, 1000.0][t]
        }
    });
    let xii = Array2::from_shape_fn((4, 1), |(t, _)| t as f64);
    let raw = NearestFrame::fit(xi.view(), xii.view()).unwrap();
    let std = NearestFrame::fit_with(xi.view(), xii.view(), true).unwrap();
    let q = ndarray::array![[0.9, 900.0]];
    assert_eq!(raw.nearest(q.view()).unwrap(), vec![1]);
    assert_eq!(std.nearest(q.view()).unwrap(), vec![1]);
    // raw distances are dominated by the wide channel; standardised ones are not
    let q = ndarray::array![[1.9, 520.0]];
    assert_eq!(raw.nearest(q.view()).unwrap(), vec![1]);
    assert_eq!(std.nearest(q.view()).unwrap(), vec![2]);
}

#[test]
fn pca_ridge_full_rank_reproduces_a_linear_map() {
    let mut rng = Lcg(33);
    let xi = rng.matrix(40, 5, 30.0);
    let a = rng.matrix(5, 3, 2.0);
    let b = ndarray::array![10.0, -20.0, 5.0];
    let xii = xi.dot(&a) + &b;
    let m = PcaRidge::fit(xi.view(), xii.view(), 5, 1e-9).unwrap();
    assert_eq!(m.components(), 5);
    assert_abs_diff_eq!(m.explained_variance_ratio().sum(), 1.0, epsilon = 1e-12);
    let test = rng.matrix(10, 5, 30.0);
    let pred = m.predict(test.view()).unwrap();
    let expect = test.dot(&a) + &b;
    for (p, e) in pred.iter().zip(expect.iter()) {
        assert_abs_diff_eq!(*p, *e, epsilon = 1e-6);
    }
    // type I data of rank 2 in 5 channels: 2 components suffice
    let z = rng.matrix(40, 2, 30.0);
    let w = rng.matrix(2, 5, 1.0);
    let xi2 = z.dot(&w) + 7.0;
    let xii2 = xi2.dot(&a) + &b;
    let m2 = PcaRidge::fit(xi2.view(), xii2.view(), 2, 1e-9).unwrap();
    let pred2 = m2.predict(xi2.view()).unwrap();
    for (p, e) in pred2.iter().zip(xii2.iter()) {
        assert_abs_diff_eq!(*p, *e, epsilon = 1e-6);
    }
    // a huge lambda shrinks towards the mean type II pose
    let m3 = PcaRidge::fit(xi.view(), xii.view(), 5, 1e15).unwrap();
    let mean = xii.mean_axis(Axis(0)).unwrap();
    let p3 = m3.predict(test.view()).unwrap();
    for r in p3.rows() {
        for (p, e) in r.iter().zip(mean.iter()) {
            assert_abs_diff_eq!(*p, *e, epsilon = 1e-3);
        }
    }
    assert!(PcaRidge::fit(xi.view(), xii.view(), 0, 1.0).is_err());
    assert!(PcaRidge::fit(xi.view(), xii.view(), 6, 1.0).is_err());
    assert!(PcaRidge::fit(xi.view(), xii.view(), 2, -1.0).is_err());
}

#[test]
fn kernel_ridge_with_tiny_lambda_interpolates_training_pairs() {
    let mut rng = Lcg(44);
    let xi = rng.matrix(20, 3, 50.0);
    let xii = rng.matrix(20, 4, 50.0);
    let m = KernelRidge::fit(xi.view(), xii.view(), 1e-10).unwrap();
    assert!(m.width() > 0.0);
    assert_abs_diff_eq!(m.width(), KernelRidge::median_width(xi.view()).unwrap(), epsilon = 0.0);
    let pred = m.predict(xi.view()).unwrap();
    for (p, e) in pred.iter().zip(xii.iter()) {
        assert_abs_diff_eq!(*p, *e, epsilon = 1e-4);
    }
    // far from the data: the mean type II pose
    let far = ndarray::Array2::from_elem((1, 3), 1e6);
    let pf = m.predict(far.view()).unwrap();
    let mean = xii.mean_axis(Axis(0)).unwrap();
    for (p, e) in pf.iter().zip(mean.iter()) {
        assert_abs_diff_eq!(*p, *e, epsilon = 1e-9);
    }
    assert!(KernelRidge::fit_with_width(xi.view(), xii.view(), 0.0, 1.0).is_err());
    let same = Array2::<f64>::ones((5, 3));
    assert!(KernelRidge::fit(same.view(), xii.slice(s![..5, ..]), 1.0).is_err());
}

#[test]
fn median_width_of_known_points() {
    // points 0, 1, 3 on a line: distances 1, 2, 3 -> median 2
    let x = ndarray::array![[0.0], [1.0], [3.0]];
    assert_abs_diff_eq!(KernelRidge::median_width(x.view()).unwrap(), 2.0);
}

#[test]
fn pose_maps_as_trait_objects() {
    let mut rng = Lcg(55);
    let xi = rng.matrix(15, 3, 10.0);
    let xii = rng.matrix(15, 2, 10.0);
    let maps: Vec<Box<dyn PoseMap>> = vec![
        Box::new(NearestFrame::fit(xi.view(), xii.view()).unwrap()),
        Box::new(PcaRidge::fit(xi.view(), xii.view(), 2, 0.1).unwrap()),
        Box::new(KernelRidge::fit(xi.view(), xii.view(), 0.1).unwrap()),
    ];
    for m in &maps {
        let p = m.predict(xi.slice(s![..4, ..])).unwrap();
        assert_eq!(p.dim(), (4, 2), "{}", m.name());
        assert!(p.iter().all(|v| v.is_finite()));
    }
}

// ---------------------------------------------------------------------------
// Plots
// ---------------------------------------------------------------------------

#[cfg(feature = "plot")]
mod plots {
    use super::*;
    use idrppo::plot::*;
    use std::path::PathBuf;

    /// A scratch folder in the system temp dir; every file name carries the process id
    /// (see `Scratch::join`) and is removed once checked.
    struct Scratch(PathBuf);
    impl Scratch {
        fn join(&self, name: &str) -> PathBuf {
            self.0.join(format!("{}_{name}", std::process::id()))
        }
    }

    fn out_dir() -> Scratch {
        let d = std::env::temp_dir().join("idrppo_eval_plots");
        std::fs::create_dir_all(&d).unwrap();
        Scratch(d)
    }

    /// The drawn elements of an SVG written by plotters.
    struct Svg {
        /// (stroke colour, points) of every polyline.
        polylines: Vec<(String, Vec<(f64, f64)>)>,
        /// (x, y, content) of every text.
        texts: Vec<(f64, f64, String)>,
        /// (fill colour, x, y) of every circle.
        circles: Vec<(String, f64, f64)>,
        /// Width of the document.
        width: f64,
    }

    fn attr(tag: &str, name: &str) -> Option<String> {
        let key = format!(" {name}=\"");
        let i = tag.find(&key)? + key.len();
        Some(tag[i..].split('"').next()?.to_string())
    }

    fn num(tag: &str, name: &str) -> f64 {
        attr(tag, name).unwrap().parse().unwrap()
    }

    fn elements<'a>(s: &'a str, open: &str) -> Vec<&'a str> {
        s.match_indices(open).map(|(i, _)| &s[i..i + s[i..].find('>').unwrap()]).collect()
    }

    /// Read an SVG, check it is one, parse what was drawn, remove the file.
    fn read_svg(p: &std::path::Path) -> Svg {
        let s = std::fs::read_to_string(p).unwrap();
        std::fs::remove_file(p).unwrap();
        assert!(s.starts_with("<svg"), "{} is not SVG", p.display());
        let polylines = elements(&s, "<polyline")
            .into_iter()
            .map(|t| {
                let pts = attr(t, "points").unwrap();
                let pts = pts
                    .split_whitespace()
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect();
                (attr(t, "stroke").unwrap(), pts)
            })
            .collect();
        let texts = s
            .match_indices("<text")
            .map(|(i, _)| {
                let tag = &s[i..i + s[i..].find('>').unwrap()];
                let body = &s[i + tag.len() + 1..];
                let content = body[..body.find("</text>").unwrap()].trim().to_string();
                (num(tag, "x"), num(tag, "y"), content)
            })
            .collect();
        let circles = elements(&s, "<circle")
            .into_iter()
            .map(|t| (attr(t, "fill").unwrap(), num(t, "cx"), num(t, "cy")))
            .collect();
        let width = num(elements(&s, "<svg")[0], "width");
        Svg { polylines, texts, circles, width }
    }

    impl Svg {
        /// The data lines: polylines in a colour (axes and ticks are black).
        fn series(&self) -> Vec<&(String, Vec<(f64, f64)>)> {
            self.polylines.iter().filter(|(c, _)| c != "#000000").collect()
        }
        /// The plot area: the box spanned by the black axis lines.
        fn plot_box(&self) -> (f64, f64, f64, f64) {
            let axes: Vec<(f64, f64)> = self
                .polylines
                .iter()
                .filter(|(c, p)| c == "#000000" && p.len() == 2)
                .flat_map(|(_, p)| p.iter().copied())
                .collect();
            let f = |g: fn(&(f64, f64)) -> f64, min: bool| {
                axes.iter().map(g).fold(if min { f64::INFINITY } else { 0.0 }, |a, b| {
                    if min {
                        a.min(b)
                    } else {
                        a.max(b)
                    }
                })
            };
            (f(|p| p.0, true), f(|p| p.0, false), f(|p| p.1, true), f(|p| p.1, false))
        }
        fn text_x(&self, content: &str) -> f64 {
            self.texts
                .iter()
                .find(|t| t.2 == content)
                .unwrap_or_else(|| panic!("no text {content}"))
                .0
        }
    }

    /// A line chart: one coloured polyline per series (colours all different), every
    /// data point inside the axes' box, every legend label right of that box.
    fn assert_line_chart(svg: &Svg, labels: &[&str]) {
        let series = svg.series();
        assert_eq!(series.len(), labels.len(), "one polyline per series");
        let colours: std::collections::BTreeSet<&String> = series.iter().map(|s| &s.0).collect();
        assert_eq!(colours.len(), labels.len(), "every series has its own colour");
        let (x0, x1, y0, y1) = svg.plot_box();
        for (_, pts) in &series {
            for &(x, y) in pts {
                assert!(x >= x0 && x <= x1 && y >= y0 && y <= y1, "({x}, {y}) outside the plot");
            }
        }
        for l in labels {
            let x = svg.text_x(l);
            assert!(x > x1 && x < svg.width, "legend label {l} at x = {x} is over the plot");
        }
    }

    #[test]
    fn latent_plots_write_svg() {
        let d = out_dir();
        let n = 60;
        let lat = Array2::from_shape_fn((n, 3), |(t, c)| {
            let a = t as f64 * 0.2;
            [a.cos(), a.sin(), 0.1 * a][c]
        });
        let missing = mask_from(n, &[20..30]);
        let p1 = d.join("latent.svg");
        latent_trajectory(&p1, lat.view(), &missing, "IDRPPO", LatentProjection::First2).unwrap();
        let svg = read_svg(&p1);
        // One grey trajectory line through all points, a dot per frame plus two legend dots.
        let grey: Vec<_> = svg.polylines.iter().filter(|(c, _)| c == "#969696").collect();
        assert_eq!(grey.len(), 1);
        assert_eq!(grey[0].1.len(), n);
        assert_eq!(svg.circles.len(), n + 2);
        let red = svg.circles.iter().filter(|c| c.0 == "#D62728").count();
        assert_eq!(red, 10 + 1, "ten missing frames and the legend's dot");
        let (_, x1, _, _) = svg.plot_box();
        assert!(
            svg.text_x("observed") > x1 && svg.text_x("missing") > x1,
            "legend beside the plot"
        );
        assert!(svg.texts.iter().any(|t| t.2 == "IDRPPO"));
        let p2 = d.join("latent_side.svg");
        let lat2 = &lat * 0.5;
        latent_trajectories_side_by_side(
            &p2,
            &[("IDRPPO", lat.view(), &missing), ("IDRNPPO", lat2.view(), &missing)],
            LatentProjection::Oblique,
        )
        .unwrap();
        let svg = read_svg(&p2);
        assert_eq!(svg.polylines.iter().filter(|(c, _)| c == "#969696").count(), 2);
        assert!(svg.texts.iter().any(|t| t.2 == "IDRNPPO"));
        assert!(matches!(
            latent_trajectory(&p1, lat.view(), &missing[..5], "x", LatentProjection::First2),
            Err(Error::Shape { .. })
        ));
        // an unwritable path is a plot error naming the path
        let bad = d.join("no_such_dir").join("x.svg"); // the folder does not exist
        assert!(matches!(
            latent_trajectory(&bad, lat.view(), &missing, "x", LatentProjection::First2),
            Err(Error::Plot { .. })
        ));
    }

    #[test]
    fn stick_figure_strip_writes_svg() {
        let d = out_dir();
        let bones = [(0, 1), (1, 2), (2, 3), (1, 4)];
        let truth = skeleton(12);
        let gen = &truth + 5.0;
        let p = d.join("sticks.svg");
        stick_figure_strip(
            &p,
            &[("generated", gen.slice(s![..;3, .., ..])), ("true", truth.slice(s![..;3, .., ..]))],
            &bones,
            StickView::default(),
        )
        .unwrap();
        let svg = read_svg(&p);
        // 4 frames per row, 4 bones per frame, each row in its own colour.
        let bones_drawn = svg.series();
        assert_eq!(bones_drawn.len(), 2 * 4 * bones.len());
        let colours: std::collections::BTreeSet<&String> =
            bones_drawn.iter().map(|b| &b.0).collect();
        assert_eq!(colours.len(), 2);
        assert!(
            svg.texts.iter().any(|t| t.2 == "generated") && svg.texts.iter().any(|t| t.2 == "true")
        );
        let bad_view = StickView { horizontal: 1, vertical: 1, center_joint: None };
        assert!(stick_figure_strip(&p, &[("t", truth.view())], &bones, bad_view).is_err());
        assert!(stick_figure_strip(&p, &[("t", truth.view())], &[(0, 9)], StickView::default())
            .is_err());
    }

    #[test]
    fn error_plots_write_svg() {
        let d = out_dir();
        let mut a: Vec<f64> = (0..50).map(|t| (t as f64 * 0.1).sin().abs() * 40.0).collect();
        a[10] = f64::NAN; // a gap in the line
        let b: Vec<f64> = (0..50).map(|t| t as f64).collect();
        let p = d.join("curves.svg");
        error_curves(&p, &[("IDRPPO", a), ("spline", b)], "per-frame error", "frame", "error (mm)")
            .unwrap();
        let svg = read_svg(&p);
        // The NaN splits IDRPPO's line in two: three polylines, two colours.
        assert_eq!(svg.series().len(), 3);
        let colours: std::collections::BTreeSet<&String> =
            svg.series().iter().map(|s| &s.0).collect();
        assert_eq!(colours.len(), 2);
        let (_, x1, _, _) = svg.plot_box();
        assert!(svg.text_x("IDRPPO") > x1 && svg.text_x("spline") > x1);
        let p2 = d.join("vs_length.svg");
        let lengths = [5, 15, 30, 60];
        error_vs_length(
            &p2,
            &lengths,
            &[
                ("linear", vec![15.0, 68.0, 134.0, 200.0]),
                ("spline", vec![11.0, 39.0, 106.0, 190.0]),
                ("IDRPPO", vec![20.0, 63.0, 116.0, 104.0]),
            ],
            "gap filling",
            "mean error (mm)",
        )
        .unwrap();
        let svg = read_svg(&p2);
        assert_line_chart(&svg, &["linear", "spline", "IDRPPO"]);
        assert!(svg.series().iter().all(|s| s.1.len() == lengths.len()));
        // Eleven methods (the old figure's count) still get eleven colours.
        let many: Vec<(String, Vec<f64>)> =
            (0..11).map(|k| (format!("m{k}"), vec![k as f64, 1.0 + k as f64, 2.0, 3.0])).collect();
        error_vs_length(&p2, &lengths, &many, "", "mm").unwrap();
        let labels: Vec<String> = (0..11).map(|k| format!("m{k}")).collect();
        let labels: Vec<&str> = labels.iter().map(|s| s.as_str()).collect();
        assert_line_chart(&read_svg(&p2), &labels);
        assert!(matches!(
            error_vs_length(&p2, &lengths, &[("x", vec![1.0])], "", "mm"),
            Err(Error::Shape { .. })
        ));
        let empty: [(&str, Vec<f64>); 0] = [];
        assert!(error_curves(&p, &empty, "", "x", "y").is_err());
    }

    /// A drawn polygon: fill colour, opacity, corners.
    type Polygon = (String, f64, Vec<(f64, f64)>);

    /// Every polygon of an SVG.
    fn polygons(s: &str) -> Vec<Polygon> {
        elements(s, "<polygon")
            .into_iter()
            .map(|t| {
                let pts = attr(t, "points").unwrap();
                let pts = pts
                    .split_whitespace()
                    .map(|xy| {
                        let (x, y) = xy.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect();
                (attr(t, "fill").unwrap(), num(t, "opacity"), pts)
            })
            .collect()
    }

    #[test]
    fn band_plot_draws_the_bands_the_fill_and_the_truth_over_the_gap() {
        let d = out_dir();
        let n = 60;
        let missing = mask_from(n, &[20..40]);
        let truth: Vec<f64> = (0..n).map(|t| (t as f64 * 0.2).sin() * 30.0).collect();
        let filled: Vec<f64> =
            truth.iter().enumerate().map(|(t, v)| v + if missing[t] { 4.0 } else { 0.0 }).collect();
        let sd: Vec<f64> =
            (0..n).map(|t| if missing[t] { 1.0 + (t % 7) as f64 } else { 0.0 }).collect();
        let channel = BandChannel {
            first_frame: 100,
            truth: &truth,
            filled: &filled,
            sd: &sd,
            missing: &missing,
        };
        let p = d.join("band.svg");
        fill_band(&p, channel, "lhumerus.rx", "degrees").unwrap();
        let raw = std::fs::read_to_string(&p).unwrap();
        let svg = read_svg(&p);
        // the x axis counts from the first frame (100..159; the values stay within +-60)
        let label = |t: &(f64, f64, String)| t.2.parse::<f64>().ok();
        assert!(
            svg.texts.iter().filter_map(label).any(|v| v >= 100.0),
            "no x label from 100: {:?}",
            svg.texts
        );
        // two bands over the one gap, the 95 % one lighter
        let bands = polygons(&raw);
        assert_eq!(bands.len(), 2, "{bands:?}");
        assert!(bands[0].1 < bands[1].1, "the 95 % band is the lighter one");
        // summed over the gap's frames, the 95 % band is 1.96 times as tall as the 68 %
        // one (upper edge left to right, then the lower edge back)
        let height = |b: &Polygon| {
            let k = b.2.len();
            (0..k / 2).map(|i| b.2[k - 1 - i].1 - b.2[i].1).sum::<f64>()
        };
        let ratio = height(&bands[0]) / height(&bands[1]);
        assert!((1.85..2.07).contains(&ratio), "95 % / 68 % band height {ratio}");
        let (x0, x1, y0, y1) = svg.plot_box();
        for (_, _, pts) in &bands {
            // the band spans exactly the gap's 20 frames: 2 x 20 corners
            assert_eq!(pts.len(), 40);
            assert!(pts.iter().all(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1));
        }
        // the truth and the filled line over the gap and one frame each side, a dot per
        // observed frame and one in the legend
        let lines = svg.series();
        assert_eq!(lines.len(), 2);
        assert!(lines.iter().all(|l| l.1.len() == 22));
        assert_eq!(svg.circles.len(), 40 + 1);
        for l in ["observed", "filled", "68 % band (1 sd)", "95 % band (1.96 sd)"] {
            assert!(svg.text_x(l) > x1, "legend {l} beside the plot");
        }
        // bad input is a typed error, nothing drawn
        let short = BandChannel { sd: &sd[..10], ..channel };
        assert!(matches!(fill_band(&p, short, "", "deg"), Err(Error::Shape { .. })));
        let none = vec![false; n];
        let observed = BandChannel { missing: &none, ..channel };
        assert!(matches!(fill_band(&p, observed, "", "deg"), Err(Error::InvalidParameter { .. })));
        let mut bad = sd.clone();
        bad[25] = -1.0;
        let negative = BandChannel { sd: &bad, ..channel };
        assert!(matches!(
            fill_band(&p, negative, "", "deg"),
            Err(Error::NonFinite { row: 25, .. })
        ));
        assert!(!p.exists());
    }
}

// ---------------------------------------------------------------------------
// Protocols
// ---------------------------------------------------------------------------

mod protocols {
    use super::*;
    use idrppo::eval::protocol::*;
    use idrppo::motion::generate::{self, GaitParams};
    use idrppo::motion::Motion;
    use std::ops::Range;

    fn walk(seed: u64, cycles: usize) -> Motion {
        let mut p = GaitParams::walk();
        p.n_cycles = cycles;
        p.noise_deg = 0.3;
        p.seed = seed;
        generate::walk(&p).unwrap()
    }

    fn takes() -> Vec<Take> {
        (0..2).map(|k| Take { name: format!("walk{k}"), motion: walk(11 + k, 2) }).collect()
    }

    #[test]
    fn seeded_gaps_are_reproducible_and_inside_the_take() {
        let frames = [90, 120, 75];
        let a = place_gaps(&frames, &[5, 30, 60], 20, 2021, 4).unwrap();
        assert_eq!(a, place_gaps(&frames, &[5, 30, 60], 20, 2021, 4).unwrap());
        assert_ne!(a.gaps, place_gaps(&frames, &[5, 30, 60], 20, 7, 4).unwrap().gaps);
        assert_eq!(a.gaps.len(), 60);
        assert!(a.skipped.is_empty());
        for g in &a.gaps {
            assert_eq!(g.take, g.index % frames.len());
            assert!(g.frames.start >= 4, "{g:?}");
            assert!(g.frames.end + 4 <= frames[g.take], "{g:?}");
        }
        // The starts spread over the take, not one position.
        let starts: std::collections::BTreeSet<usize> =
            a.gaps.iter().filter(|g| g.length() == 5).map(|g| g.frames.start).collect();
        assert!(starts.len() >= 10, "{starts:?}");
    }

    #[test]
    fn a_gap_that_does_not_fit_its_take_is_skipped_and_reported() {
        let plan = place_gaps(&[30, 100], &[10, 40], 6, 1, 4).unwrap();
        // Length 40 needs 48 frames: the three gaps on the 30-frame take are skipped.
        assert_eq!(plan.skipped.len(), 3);
        for s in &plan.skipped {
            assert_eq!((s.length, s.take, s.take_frames, s.needed_frames), (40, 0, 30, 48));
        }
        assert_eq!(plan.gaps.len(), 9);
        // A skipped gap moves no other: the placed gaps of length 40 are the same with a
        // take long enough for all of them.
        let all = place_gaps(&[300, 100], &[10, 40], 6, 1, 4).unwrap();
        let on1 = |p: &GapPlan| -> Vec<PlacedGap> {
            p.gaps.iter().filter(|g| g.take == 1).cloned().collect()
        };
        assert_eq!(on1(&plan), on1(&all));
        assert!(place_gaps(&[30], &[0], 1, 1, 4).is_err());
        assert!(place_gaps(&[30], &[5], 1, 1, 0).is_err());
        assert!(place_gaps(&[], &[5], 1, 1, 4).is_err());
    }

    #[test]
    fn the_protocol_reports_skipped_gaps_and_scores_the_rest() {
        let takes = takes();
        let n = takes[0].motion.n_frames();
        let options = GapfillOptions {
            lengths: vec![5, 15, n],
            gaps_per_length: 4,
            methods: vec![GapMethod::Linear, GapMethod::Spline],
            ..GapfillOptions::default()
        };
        let mut seen = 0;
        let report = run_gapfill(&takes, &options, &mut |_| seen += 1).unwrap();
        assert_eq!(report.skipped.len(), 4, "a gap as long as the take fits nowhere");
        assert_eq!(report.scores.len(), 2 * 8);
        assert_eq!(seen, report.scores.len());
        assert!(report.failures.is_empty());
        for s in &report.scores {
            assert_eq!(s.per_frame_mm.len(), s.gap.length());
            assert!(s.absolute_mm.is_finite() && s.absolute_mm > 0.0);
            assert!(s.root_relative_mm.is_finite());
            assert!((0.0..=1.0).contains(&s.duplicate_rate));
            assert!(s.jerk_ratio.is_finite() && s.jerk_ratio > 0.0);
        }
        assert!(report.summary(n, 0).is_none());
        let notes = report.notes(&takes);
        assert_eq!(notes.len(), 4);
        assert!(notes[0].contains("skipped") && notes[0].contains(&format!("length {n}")));
        // The spline beats linear on a smooth generated walk at 5 frames.
        let (lin, spl) = (report.summary(5, 0).unwrap(), report.summary(5, 1).unwrap());
        assert!(spl.absolute.mean < lin.absolute.mean, "{spl:?} vs {lin:?}");
        // The tables: a row per method, a column per length ("-" where nothing scored).
        let t = report.summary_table(false);
        assert_eq!(t.rows().len(), 2);
        assert_eq!(t.rows()[0].last().unwrap(), "-");
        let md = t.to_string();
        assert!(md.starts_with("| method | L=5 | L=15 |"), "{md}");
        assert_eq!(md.lines().count(), 4);
        let full = report.full_table();
        assert_eq!(full.rows().len(), 4);
        assert!(full.rows().iter().all(|r| r.len() == full.header().len()));
        assert!(report.summary_table(true).rows().iter().all(|r| r.len() == 4));
        let tsv = report.to_tsv(&takes);
        assert_eq!(tsv.lines().count(), 1 + report.scores.len());
        assert!(tsv.lines().all(|l| l.split('\t').count() == 11));
        let wins = report.wins_table(&[0]);
        assert_eq!(wins.rows().len(), 3 * 2);
        assert_eq!(wins.rows()[0][2], "-", "a method against itself");
        let (w, n) = report.wins(5, 1, 0);
        assert_eq!(wins.rows()[1][2], format!("{w}/{n}"));
        assert_eq!(n, 4);
        let series = report.series(false);
        assert!(series.iter().all(|(_, v)| v.len() == 3 && v[2].is_nan()));
    }

    #[test]
    fn no_truth_reaches_a_filler_and_the_root_path_is_the_methods_own() {
        let truth = walk(3, 2);
        let gap: Range<usize> = 30..50;
        let tz = truth.channel_index("root.TZ").unwrap();
        let tx = truth.channel_index("root.TX").unwrap();
        let knee = truth.channel_index("ltibia.rx").unwrap();
        // The truth altered only inside the gap: a 0.5 m detour of the root and a bent knee.
        let mut altered = truth.data().to_owned();
        for t in gap.clone() {
            altered[[t, tz]] += 500.0 / truth.skeleton().unwrap().unit_mm();
            altered[[t, tx]] -= 300.0 / truth.skeleton().unwrap().unit_mm();
            altered[[t, knee]] += 20.0;
        }
        let altered = truth.with_data(altered).unwrap();
        let takes = vec![
            Take { name: "truth".into(), motion: truth.clone() },
            Take { name: "altered".into(), motion: altered.clone() },
        ];
        let plan = GapPlan {
            gaps: vec![
                PlacedGap { index: 0, take: 0, frames: gap.clone() },
                PlacedGap { index: 0, take: 1, frames: gap.clone() },
            ],
            skipped: vec![],
        };
        // A spy: what it is given inside the gap must be the same for both takes.
        let given = std::cell::RefCell::new(Vec::new());
        let spy = |m: &Motion, g: &[Range<usize>]| -> idrppo::Result<Motion> {
            given.borrow_mut().push(m.data().slice(s![g[0].clone(), ..]).to_owned());
            Ok(m.clone())
        };
        let spline = GapMethod::Spline.filler().unwrap();
        let model = GapMethod::Idrppo.filler().unwrap();
        let (spline, model): (&dyn MotionFiller, &dyn MotionFiller) = (&spline, &model);
        let fillers: Vec<(&str, &dyn MotionFiller)> =
            vec![("spy", &spy), ("spline", spline), ("idrppo", model)];
        let report = run_gapfill_with(&takes, &[20], &plan, &fillers, &mut |_| {}).unwrap();
        assert!(report.failures.is_empty(), "{:?}", report.failures);
        let given = given.into_inner();
        assert_eq!(given[0], given[1], "the filler saw the truth inside the gap");
        // Filled motions are the same for the true and the altered take, so the root
        // path of the filled gap is the method's own: far from the detour.
        for method in [spline, model] {
            let g = std::slice::from_ref(&gap);
            let a = method.fill(&hide_gaps(&truth, g).unwrap(), g);
            let b = method.fill(&hide_gaps(&altered, g).unwrap(), g);
            let (a, b) = (a.unwrap(), b.unwrap());
            assert_eq!(a.data(), b.data());
            // On every gap frame the filled root is nearer the true path than the detour.
            let dist = |m: &Motion, t: usize| {
                let (dx, dz) =
                    (b.data()[[t, tx]] - m.data()[[t, tx]], b.data()[[t, tz]] - m.data()[[t, tz]]);
                (dx * dx + dz * dz).sqrt()
            };
            for t in gap.clone() {
                assert!(dist(&altered, t) > dist(&truth, t), "frame {t}");
            }
            // Observed frames come out as they went in.
            assert_eq!(
                a.data().slice(s![..gap.start, ..]),
                truth.data().slice(s![..gap.start, ..])
            );
        }
        // On the altered take the absolute error (own root path) exceeds the
        // root-relative one by about the detour.
        for m in 1..3 {
            let on = |take: usize| {
                report.scores.iter().find(|s| s.method == m && s.gap.take == take).unwrap()
            };
            assert!(on(1).absolute_mm > on(1).root_relative_mm + 400.0, "{:?}", on(1));
            assert!(on(1).absolute_mm > on(0).absolute_mm + 300.0);
        }
        // Only the model's fill carries an sd: its band counts every modelled entry of
        // the gap, and the table reports it for that method alone.
        for s in &report.scores {
            match s.method {
                2 => {
                    let [n, one, two] = s.band.expect("the model's fill carries an sd");
                    assert!(n > 0 && one <= two && two <= n, "{:?}", s.band);
                }
                _ => assert_eq!(s.band, None),
            }
        }
        let bands = report.band_table();
        assert_eq!(bands.rows().len(), 1, "{bands}");
        assert_eq!(bands.rows()[0][1], "idrppo");
    }

    #[test]
    fn hide_gaps_keeps_observed_frames_and_refuses_bad_gaps() {
        let m = walk(5, 1);
        let h = hide_gaps(&m, &[10..20]).unwrap();
        for t in 10..20 {
            assert_eq!(h.data().row(t), m.data().row(9));
        }
        assert_eq!(h.data().slice(s![20.., ..]), m.data().slice(s![20.., ..]));
        assert!(hide_gaps(&m, &[10..10]).is_err());
        assert!(hide_gaps(&m, &[0..m.n_frames() + 1]).is_err());
        assert!(hide_gaps(&m, &[0..m.n_frames()]).is_err());
    }

    #[test]
    fn methods_are_typed_keys() {
        for m in GapMethod::ALL {
            assert_eq!(GapMethod::from_key(m.key()), Some(m));
        }
        assert_eq!(GapMethod::from_key("idrppo-ish"), None);
        for m in TransferMethod::ALL {
            assert_eq!(TransferMethod::from_key(m.key()), Some(m));
        }
    }

    fn cycle_take(name: &str, m: &Motion) -> CycleTake {
        cut_take(name, m, 32).unwrap()
    }

    #[test]
    fn a_fold_whose_jog_has_no_cycle_is_reported_not_scored_as_zero() {
        let mut folds = Vec::new();
        for k in 0..3u64 {
            let mut wp = GaitParams::walk();
            wp.n_cycles = 3;
            wp.seed = 20 + k;
            wp.noise_deg = 0.2;
            let mut rp = GaitParams::run();
            rp.n_cycles = 3;
            rp.seed = 30 + k;
            rp.noise_deg = 0.5;
            let (w, r) = generate::walk_run_pair(&wp, &rp).unwrap();
            folds.push(TransferFold {
                jog: cycle_take(&format!("run{k}"), &r),
                walks: vec![cycle_take(&format!("walk{k}"), &w)],
            });
        }
        for f in &folds {
            assert!(!f.jog.cycles.is_empty() && !f.walks[0].cycles.is_empty(), "generated cycles");
        }
        // Fold 1's jog is a few frames only: no gait cycle.
        let short = folds[1].jog.motion.frames(0, 6).unwrap();
        folds[1].jog = cycle_take("short run", &short);
        assert!(folds[1].jog.cycles.is_empty());
        let options = TransferOptions {
            methods: vec![
                TransferMethod::Oracle,
                TransferMethod::NearestFrame,
                TransferMethod::KernelRidge,
                TransferMethod::Motion,
            ],
            pairs_per_fold: Some(2),
            config: idrppo::Idrppo::builder()
                .latent_learning(idrppo::Iterations::new(5, 10))
                .refit(idrppo::Iterations::new(2, 10))
                .type2_mapping(idrppo::Iterations::new(5, 10))
                .build()
                .unwrap(),
            ..TransferOptions::default()
        };
        let report = cross_validate(&folds, &options, &mut |_| {}).unwrap();
        // The Motion-level transfer is scored or, when its output yields no cycle,
        // reported as failed, once per scored fold; never a zero.
        assert!(
            report.failures.iter().all(|f| f.2 == TransferMethod::Motion),
            "{:?}",
            report.failures
        );
        let motion_scores =
            report.scores.iter().filter(|s| s.method == TransferMethod::Motion).count();
        assert_eq!(motion_scores + report.failures.len(), 2);
        assert_eq!(report.skipped.len(), 1);
        assert_eq!(report.skipped[0].fold, 1);
        assert!(report.skipped[0].reason.contains("no gait cycle"), "{}", report.skipped[0].reason);
        assert!(report.scores.iter().all(|s| s.fold != 1));
        assert!(report.scores.iter().all(|s| s.error_mm > 0.0 && s.error_mm.is_finite()));
        assert!(report.fold_mean(TransferMethod::NearestFrame, 1).is_none());
        assert!(report.fold_mean(TransferMethod::NearestFrame, 0).is_some());
        let ft = report.fold_table();
        assert!(ft.rows()[1][1].starts_with("left out"), "{:?}", ft.rows()[1]);
        let t = report.table();
        assert_eq!(t.rows().len(), 3 + usize::from(motion_scores > 0));
        // Pairs: folds 0 and 2, two pairs each; the Motion-level transfer once per fold.
        assert_eq!(t.rows()[1][4], "4");
        if motion_scores > 0 {
            assert_eq!(t.rows()[3][4], motion_scores.to_string());
            assert_eq!(t.rows()[3][6], "-", "no per-pair wins for a per-fold method");
        }
        // Flight of every true test jog cycle of the scored folds, none of the skipped one.
        let cycles = folds[0].jog.cycles.len() + folds[2].jog.cycles.len();
        assert_eq!(report.truth_flight.len(), cycles);
        assert!(!t.to_string().contains("| 0.0 |"));
    }

    #[test]
    fn one_flight_definition() {
        let mut rp = GaitParams::run();
        rp.n_cycles = 2;
        let r = generate::run(&rp).unwrap();
        let j = idrppo::motion::fk::joint_positions_mm(&r).unwrap();
        let skel = r.skeleton().unwrap();
        let feet: Vec<usize> = ["ltibia", "lfoot", "ltoes", "rtibia", "rfoot", "rtoes"]
            .iter()
            .map(|n| skel.joint_index(n).unwrap())
            .collect();
        let cfg =
            FootContact { height_threshold: 20.0, floor: Some(0.0), ..FootContact::default() };
        let f = flight_frames(j.view(), &feet, &cfg).unwrap();
        assert_eq!(f, generate::flight_frames(&r, 20.0).unwrap());
        assert!(f.iter().any(|&x| x) && f.iter().any(|&x| !x));
        let share = flight_share(j.view(), &feet, &cfg).unwrap();
        assert_abs_diff_eq!(share, f.iter().filter(|&&x| x).count() as f64 / f.len() as f64);
    }

    #[test]
    fn floor_per_foot_uses_each_foot_s_lowest_height() {
        // Foot 0 planted on a 50 mm step, foot 1 on the ground lifts 40 mm at frame 1:
        // with one floor for both, foot 0 never touches and frame 1 is "flight".
        let j = super::feet(&[[50.0, 0.0], [50.0, 40.0], [50.0, 0.0]], &[[0.0, 0.0]; 3]);
        let common = FootContact::default();
        let own = FootContact { floor_per_foot: true, ..FootContact::default() };
        assert_eq!(flight_frames(j.view(), &[0, 1], &common).unwrap(), vec![false, true, false]);
        assert_eq!(flight_frames(j.view(), &[0, 1], &own).unwrap(), vec![false, false, false]);
    }

    #[test]
    fn root_relative_has_one_definition() {
        let j = skeleton(6);
        let a = idrppo::motion::fk::root_relative(&j);
        let b = root_relative(j.view(), 0).unwrap();
        assert_eq!(a, b);
    }
}
