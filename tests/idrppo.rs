//! The IDRPPO pipeline end to end on generated motion: gap filling, transfer, the
//! ablation switch, the report, save/load, and every bad input's error.

use idrppo::fill::ChannelSelection;
use idrppo::idrppo::GapPlacement;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::observer::{Progress, Stage};
use idrppo::projection::Projection;
use idrppo::rbf::{Rbf, Width};
use idrppo::{Error, Gidrm, GidrmModel, Idrppo, Iterations, Model, TrainingSet};
use ndarray::{s, Array2};

struct Pair {
    walk: Array2<f64>,
    run: Array2<f64>,
}

fn pair(cycles: usize, seed: u64) -> Pair {
    let mut wp = GaitParams::walk();
    wp.n_cycles = cycles;
    wp.noise_deg = 0.2;
    wp.seed = seed;
    let (walk, run) = walk_run_pair(&wp, &GaitParams::run()).unwrap();
    Pair { walk: pose_channels(&walk), run: pose_channels(&run) }
}

/// The moving channels of `m` without the root's horizontal translation.
fn pose_channels(m: &idrppo::motion::Motion) -> Array2<f64> {
    ChannelSelection::moving(m, 1e-9).unwrap().without_root_translation(m).select(m).unwrap()
}

fn quick() -> idrppo::idrppo::IdrppoBuilder {
    Idrppo::builder()
        .latent_learning(Iterations::new(15, 10))
        .refit(Iterations::new(5, 10))
        .type2_mapping(Iterations::new(5, 10))
}

/// Linear interpolation of each channel across the gap start..start+len.
fn linear_fill(y: &Array2<f64>, start: usize, len: usize) -> Array2<f64> {
    let (a, b) = (y.row(start - 1), y.row(start + len));
    Array2::from_shape_fn((len, y.ncols()), |(i, c)| {
        let f = (i + 1) as f64 / (len + 1) as f64;
        a[c] * (1.0 - f) + b[c] * f
    })
}

fn gap_mask(n: usize, start: usize, len: usize) -> Vec<bool> {
    (0..n).map(|t| t >= start && t < start + len).collect()
}

fn rms(a: ndarray::ArrayView2<f64>, b: ndarray::ArrayView2<f64>) -> f64 {
    ((&a - &b).mapv(|v| v * v).sum() / a.len() as f64).sqrt()
}

#[test]
fn fills_a_gap_with_distinct_frames_and_keeps_observed_frames() {
    let p = pair(3, 3);
    let n = p.walk.nrows();
    let (start, len) = (40, 15);
    let missing = gap_mask(n, start, len);
    let mut y = p.walk.clone();
    y.slice_mut(s![start..start + len, ..]).fill(f64::NAN); // missing rows carry no values
    let model = quick()
        .build()
        .unwrap()
        .fit(&TrainingSet::new(y.clone()).with_missing(missing.clone()), None)
        .unwrap();
    let out = model.predict();
    assert_eq!(out.dim(), p.walk.dim());
    for (t, &is_missing) in missing.iter().enumerate() {
        if !is_missing {
            assert_eq!(out.row(t), y.row(t), "observed frame {t} changed");
        }
    }
    assert!(out.iter().all(|v| v.is_finite()));
    // No two consecutive filled frames are (nearly) identical: no frozen frames.
    for t in (start - 1)..(start + len) {
        let step = (&out.row(t + 1) - &out.row(t)).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
        assert!(step > 1e-3, "frames {t} and {} are duplicates (max channel change {step})", t + 1);
    }
    // The filled frames beat linear interpolation across the gap.
    let truth = p.walk.slice(s![start..start + len, ..]);
    let filled = out.slice(s![start..start + len, ..]);
    let err = rms(filled, truth);
    let linear = rms(linear_fill(&p.walk, start, len).view(), truth);
    assert!(err < linear, "gap RMS error {err} vs linear interpolation {linear}");
    // The report says what each step did.
    let r = model.report().expect("a fitted model has its report");
    let proj = r.placement.projection.as_ref().expect("projection ran");
    assert_eq!(proj.gaps.len(), 1);
    assert!(proj.gaps[0].objective_after <= proj.gaps[0].objective_before);
    assert!(r.back_mapping.centres >= 1);
    assert!(r.step1.seconds > 0.0 && r.total_seconds >= r.step1.seconds);
    assert!(r.step4.is_none());
}

#[test]
fn the_ablation_skips_the_projection_from_the_same_start() {
    let p = pair(3, 4);
    let n = p.walk.nrows();
    let missing = gap_mask(n, 30, 10);
    let data = TrainingSet::new(p.walk.clone()).with_missing(missing);
    let with = quick().build().unwrap().fit(&data, None).unwrap();
    let without =
        quick().gap_placement(GapPlacement::None).build().unwrap().fit(&data, None).unwrap();
    let (rw, ro) = (with.report().unwrap(), without.report().unwrap());
    assert!(rw.placement.projection.is_some());
    assert!(ro.placement.projection.is_none());
    assert_eq!(without.config().placement(), GapPlacement::None);
    // Step 1 is identical for both: the same start and the same fit.
    assert_eq!(rw.step1.fit.final_objective, ro.step1.fit.final_objective);
}

#[test]
fn transfer_of_training_poses_returns_the_paired_poses() {
    let p = pair(2, 5);
    let model = quick()
        .build()
        .unwrap()
        .fit(&TrainingSet::new(p.walk.clone()), Some(p.run.view()))
        .unwrap();
    let out = model.transfer(p.walk.view()).unwrap();
    assert_eq!(out.dim(), p.run.dim());
    let spread = p.run.std_axis(ndarray::Axis(0), 0.0).mapv(|v| v * v).mean().unwrap().sqrt();
    let err = rms(out.view(), p.run.view());
    assert!(err < 0.05 * spread, "transfer RMS error {err} vs run spread {spread}");
    let one = model.transfer_one(p.walk.row(3)).unwrap();
    assert!((&one - &out.row(3)).mapv(f64::abs).iter().all(|v| *v < 1e-9));
    assert!(model.report().unwrap().step4.is_some());
}

#[test]
fn bad_inputs_give_clear_errors() {
    let p = pair(2, 7);
    let n = p.walk.nrows();
    let cfg = quick().build().unwrap();
    // Type II with another frame count: the error names both sizes.
    let short = p.run.slice(s![..n - 3, ..]).to_owned();
    match cfg.fit(&TrainingSet::new(p.walk.clone()), Some(short.view())) {
        Err(Error::Shape { expected, got, .. }) => {
            assert!(
                expected.contains(&n.to_string()) && got.contains(&(n - 3).to_string()),
                "{expected} / {got}"
            );
        }
        other => panic!("expected a shape error, got {other:?}"),
    }
    // Transfer without a type II motion.
    let model = cfg.fit(&TrainingSet::new(p.walk.clone()), None).unwrap();
    assert!(matches!(model.transfer(p.walk.view()), Err(Error::NotAvailable(_))));
    // Gaps at a sequence's edge.
    for mask in [gap_mask(n, 0, 5), gap_mask(n, n - 5, 5)] {
        let r = cfg.fit(&TrainingSet::new(p.walk.clone()).with_missing(mask), None);
        assert!(matches!(r, Err(Error::GapAtEdge { .. })), "{r:?}");
    }
    // Transfer of poses with the wrong channel count.
    let model = cfg.fit(&TrainingSet::new(p.walk.clone()), Some(p.run.view())).unwrap();
    let wrong = Array2::<f64>::zeros((2, p.walk.ncols() + 1));
    assert!(matches!(model.transfer(wrong.view()), Err(Error::Shape { .. })));
    let nan = Array2::from_elem((1, p.walk.ncols()), f64::NAN);
    assert!(matches!(model.transfer(nan.view()), Err(Error::NonFinite { .. })));
    // A non-finite type II motion.
    let mut bad = p.run.clone();
    bad[[3, 2]] = f64::INFINITY;
    assert!(matches!(
        cfg.fit(&TrainingSet::new(p.walk.clone()), Some(bad.view())),
        Err(Error::NonFinite { .. })
    ));
    // Invalid settings are caught before any work.
    let invalid = [
        Projection::builder().offset(-1.0).build().map(|_| ()),
        Rbf::builder().epsilon(f64::NAN).build().map(|_| ()),
        Rbf::builder().width(Width::Fixed(0.0)).build().map(|_| ()),
        Rbf::builder().max_centres(0).build().map(|_| ()),
        Idrppo::builder().latent_learning(Iterations::new(0, 10)).build().map(|_| ()),
        Idrppo::builder().type2_mapping(Iterations::new(5, 0)).build().map(|_| ()),
        Gidrm::builder().kappa(-1.0).build().map(|_| ()),
        Gidrm::builder().latent_dim(0).build().map(|_| ()),
    ];
    for r in invalid {
        assert!(matches!(r, Err(Error::InvalidParameter { .. })), "{r:?}");
    }
}

#[test]
fn several_gaps_and_segments() {
    let a = pair(2, 8);
    let b = pair(2, 9);
    let n = a.walk.nrows();
    let y = ndarray::concatenate![ndarray::Axis(0), a.walk, b.walk];
    let mut missing = gap_mask(2 * n, 10, 5);
    missing[(n + 20)..(n + 26)].fill(true);
    let data = TrainingSet::new(y).with_missing(missing.clone()).with_segments(vec![0, n]);
    let model = quick().build().unwrap().fit(&data, None).unwrap();
    assert_eq!(model.report().unwrap().placement.projection.as_ref().unwrap().gaps.len(), 2);
    assert!(model.predict().iter().all(|v| v.is_finite()));
    // A gap that starts a segment is an edge gap even in the middle of the data.
    let mut edge = vec![false; 2 * n];
    edge[n..n + 3].fill(true);
    let data = TrainingSet::new(ndarray::concatenate![ndarray::Axis(0), a.walk, b.walk])
        .with_missing(edge)
        .with_segments(vec![0, n]);
    assert!(matches!(quick().build().unwrap().fit(&data, None), Err(Error::GapAtEdge { .. })));
}

#[test]
fn improved_variant_fills_distinct_frames_that_meet_the_gap_ends() {
    let p = pair(3, 10);
    let n = p.walk.nrows();
    let (start, len) = (35, 20);
    let missing = gap_mask(n, start, len);
    let data = TrainingSet::new(p.walk.clone()).with_missing(missing);
    let model = Idrppo::improved()
        .latent_learning(Iterations::new(15, 10))
        .refit(Iterations::new(5, 10))
        .build()
        .unwrap()
        .fit(&data, None)
        .unwrap();
    assert_eq!(
        model.config().placement(),
        GapPlacement::ObservedBridge { iterations: 50, boundary_correction: true }
    );
    let out = model.predict();
    for t in (start - 1)..(start + len) {
        let step = (&out.row(t + 1) - &out.row(t)).mapv(f64::abs).fold(0.0f64, |m, &v| m.max(v));
        assert!(step > 1e-3, "frames {t} and {} are duplicates", t + 1);
    }
    // With the boundary correction the first and last filled frames continue from the
    // observed neighbours about as smoothly as the motion moves in one frame.
    let typical = (1..n)
        .map(|t| rms(p.walk.slice(s![t - 1..t, ..]), p.walk.slice(s![t..t + 1, ..])))
        .fold(0.0, f64::max);
    let entry = rms(out.slice(s![start - 1..start, ..]), out.slice(s![start..start + 1, ..]));
    let exit = rms(
        out.slice(s![start + len - 1..start + len, ..]),
        out.slice(s![start + len..start + len + 1, ..]),
    );
    assert!(
        entry < 2.0 * typical && exit < 2.0 * typical,
        "entry {entry}, exit {exit}, largest real step {typical}"
    );
}

#[test]
fn dynamics_jacobian_matches_central_differences_and_the_bridge_lowers_its_energy() {
    let p = pair(2, 11);
    let model = idrppo::Gidrm::builder()
        .iterations(Iterations::new(10, 10))
        .build()
        .unwrap()
        .fit(&TrainingSet::new(p.walk.clone()))
        .unwrap();
    let q = model.latent_dim();
    for t in [3usize, 17, 40] {
        let x = model.latent().row(t).to_owned();
        let (mean, jac) = model.dynamics_mean_jacobian(x.view()).unwrap();
        assert!((&mean - &model.dynamics_mean(x.view()).unwrap()).iter().all(|v| v.abs() < 1e-12));
        for b in 0..q {
            // The step where truncation (h^2) and the mean's rounding (amplified by the
            // dynamics kernel's conditioning, divided by h) balance: on one fit the error
            // was 3e-9 at h = 1e-4 and 1e-6 at h = 1e-6 (rounding), so 1e-4, and a
            // tolerance tighter than the old one's.
            let h = 1e-4;
            let mut xp = x.clone();
            xp[b] += h;
            let mut xm = x.clone();
            xm[b] -= h;
            let fd = (model.dynamics_mean(xp.view()).unwrap()
                - model.dynamics_mean(xm.view()).unwrap())
                / (2.0 * h);
            for a in 0..q {
                assert!(
                    (fd[a] - jac[[a, b]]).abs() < 1e-7 * (1.0 + jac[[a, b]].abs()),
                    "J[{a}][{b}] = {} vs {}",
                    jac[[a, b]],
                    fd[a]
                );
            }
        }
    }
    let (a, b) = (model.latent().row(10).to_owned(), model.latent().row(31).to_owned());
    let start = idrppo::idrppo::dynamics_bridge(&model, a.view(), b.view(), 20).unwrap();
    let (points, before, after) =
        idrppo::idrppo::optimise_bridge(&model, a.view(), b.view(), start.view(), 50).unwrap();
    assert_eq!(points.dim(), (20, q));
    assert!(after <= before && after.is_finite(), "energy {before} -> {after}");
    let wrong = ndarray::Array2::<f64>::zeros((20, q + 1));
    assert!(matches!(
        idrppo::idrppo::optimise_bridge(&model, a.view(), b.view(), wrong.view(), 5),
        Err(Error::Shape { .. })
    ));
}

#[test]
fn observed_bridge_accepts_a_single_observed_frame_between_gaps() {
    let p = pair(3, 12);
    let n = p.walk.nrows();
    // frame 0 observed, 1..4 missing, 5 observed alone, 6..9 missing, then observed.
    let mut missing = vec![false; n];
    missing[1..5].fill(true);
    missing[6..10].fill(true);
    let data = TrainingSet::new(p.walk.clone()).with_missing(missing);
    let model = Idrppo::builder()
        .gap_placement(GapPlacement::ObservedBridge { iterations: 20, boundary_correction: true })
        .latent_learning(Iterations::new(10, 10))
        .refit(Iterations::new(5, 10))
        .build()
        .unwrap()
        .fit(&data, None)
        .unwrap();
    assert!(model.predict().iter().all(|v| v.is_finite()));
}

#[test]
fn observed_bridge_with_one_observed_frame_each_side_says_what_is_wrong() {
    let p = pair(1, 13);
    let n = p.walk.nrows();
    // Only frames 0 and n - 1 observed: no run of 2 consecutive observed frames.
    let mut missing = vec![true; n];
    missing[0] = false;
    missing[n - 1] = false;
    let data = TrainingSet::new(p.walk.clone()).with_missing(missing);
    let err = Idrppo::improved().build().unwrap().fit(&data, None).unwrap_err();
    match err {
        Error::InvalidMask(msg) => {
            assert!(
                msg.contains("ObservedBridge") && msg.contains("GapPlacement::Projection"),
                "{msg}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_type2_motion_without_channels_fails_before_any_fit() {
    let p = pair(2, 14);
    let n = p.walk.nrows();
    let empty = Array2::<f64>::zeros((n, 0));
    let mut stages = Vec::new();
    let r = Idrppo::builder().build().unwrap().fit_with(
        &TrainingSet::new(p.walk.clone()),
        Some(empty.view()),
        &mut |p: &Progress| stages.push(p.stage),
    );
    assert!(matches!(r, Err(Error::Shape { what: "type II motion", .. })), "{r:?}");
    assert!(stages.is_empty(), "steps ran before the check: {stages:?}");
}

#[test]
fn every_step_reports_its_stage() {
    let p = pair(2, 15);
    let n = p.walk.nrows();
    let data = TrainingSet::new(p.walk.clone()).with_missing(gap_mask(n, 20, 6));
    let mut stages: Vec<Stage> = Vec::new();
    quick()
        .build()
        .unwrap()
        .fit_with(&data, Some(p.run.view()), &mut |p: &Progress| {
            assert!(p.iteration < p.max_iterations && p.objective.is_finite(), "{p:?}");
            if stages.last() != Some(&p.stage) {
                stages.push(p.stage);
            }
        })
        .unwrap();
    assert_eq!(
        stages,
        [
            Stage::LatentLearning,
            Stage::Placement,
            Stage::Refit,
            Stage::BackMapping,
            Stage::Type2Mapping
        ]
    );
    let mut stages: Vec<Stage> = Vec::new();
    Idrppo::improved()
        .latent_learning(Iterations::new(3, 5))
        .refit(Iterations::new(2, 5))
        .build()
        .unwrap()
        .fit_with(&data, None, &mut |p: &Progress| {
            if stages.last() != Some(&p.stage) {
                stages.push(p.stage);
            }
        })
        .unwrap();
    assert_eq!(stages, [Stage::LatentLearning, Stage::Bridge, Stage::Refit, Stage::BackMapping]);
}

#[test]
fn a_model_from_a_gidrm_fitted_alone_transfers_like_the_pipeline() {
    let p = pair(2, 16);
    let f1: GidrmModel = Gidrm::builder()
        .iterations(Iterations::new(10, 10))
        .build()
        .unwrap()
        .fit(&TrainingSet::new(p.walk.clone()))
        .unwrap();
    let config = quick().build().unwrap();
    let model = Model::from_gidrm(f1, p.run.view(), &config).unwrap();
    assert!(model.report().is_none());
    assert_eq!(model.predict(), p.walk.view());
    let out = model.transfer(p.walk.view()).unwrap();
    let spread = p.run.std_axis(ndarray::Axis(0), 0.0).mapv(|v| v * v).mean().unwrap().sqrt();
    let err = rms(out.view(), p.run.view());
    assert!(err < 0.05 * spread, "transfer RMS error {err} vs run spread {spread}");
    // A type II motion of another length or without channels is refused.
    let f1 = model.f1().clone();
    let short = p.run.slice(s![..10, ..]);
    assert!(matches!(Model::from_gidrm(f1.clone(), short, &config), Err(Error::Shape { .. })));
    let none = Array2::<f64>::zeros((p.run.nrows(), 0));
    assert!(matches!(Model::from_gidrm(f1, none.view(), &config), Err(Error::Shape { .. })));
}

#[test]
fn landing_bridges_choose_among_rollout_durations_and_one_is_the_single_rollout() {
    let p = pair(6, 3);
    let n = p.walk.nrows();
    let (start, len) = (60, 40);
    let data = TrainingSet::new(p.walk.clone()).with_missing(gap_mask(n, start, len));
    let fit = |k: usize| {
        Idrppo::improved()
            .latent_learning(Iterations::new(15, 10))
            .refit(Iterations::new(5, 10))
            .bridge_candidates(k)
            .build()
            .unwrap()
            .fit(&data, None)
            .unwrap()
    };
    let (one, nine) = (fit(1), fit(9));
    assert_eq!((one.config().bridge_candidates(), nine.config().bridge_candidates()), (1, 9));
    assert_eq!(Idrppo::improved().build().unwrap().bridge_candidates(), 1);
    let gap = s![start..start + len, ..];
    let err = |m: &Model| rms(m.predict().slice(gap), p.walk.slice(gap));
    let lin = linear_fill(&p.walk, start, len);
    let e_lin = rms(lin.view(), p.walk.slice(gap));
    assert!(err(&nine).is_finite() && err(&nine) < e_lin, "{} vs linear {e_lin}", err(&nine));
    assert!(err(&one) < e_lin);
    assert!(matches!(
        Idrppo::improved().bridge_candidates(0).build(),
        Err(Error::InvalidParameter { name: "bridge_candidates", .. })
    ));
    assert!(Idrppo::improved().bridge_candidates(65).build().is_err());
}

#[test]
fn partly_observed_frames_keep_their_observed_entries_and_are_not_saved() {
    let p = pair(3, 11);
    let (n, d) = p.walk.dim();
    let mut mask = Array2::from_elem((n, d), false);
    // The first three channels hidden on frames 30..45: partly observed frames.
    mask.slice_mut(s![30..45, 0..3]).fill(true);
    let mut y = p.walk.clone();
    y.slice_mut(s![30..45, 0..3]).fill(f64::NAN);
    let model = quick()
        .build()
        .unwrap()
        .fit(&TrainingSet::new(y).with_entry_mask(mask.clone()), None)
        .unwrap();
    let completed = model.predict();
    for ((t, c), &missing) in mask.indexed_iter() {
        if missing {
            assert!(completed[[t, c]].is_finite());
        } else {
            assert_eq!(completed[[t, c]], p.walk[[t, c]], "observed entry ({t}, {c}) changed");
        }
    }
    assert!(matches!(model.to_json(), Err(Error::NotAvailable(_))));
}
