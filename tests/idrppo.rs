//! The IDRPPO pipeline end to end on generated motion: gap filling, transfer, the
//! ablation switch, the report, save/load, and every bad input's error.

use idrppo::eval::ModelChannels;
use idrppo::idrppo::GapPlacement;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::rbf::Width;
use idrppo::{Error, Idrppo, TrainingSet};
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
    let wc = ModelChannels::of(&walk, None, 1e-9, true);
    let rc = ModelChannels::of(&run, None, 1e-9, true);
    Pair { walk: wc.select(&walk), run: rc.select(&run) }
}

fn quick() -> idrppo::idrppo::IdrppoBuilder {
    Idrppo::builder().step1_iterations(15, 10).step3_iterations(5, 10).step4_iterations(5, 10)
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
    // The error stays bounded: below the spread of the motion itself.
    let truth = p.walk.slice(s![start..start + len, ..]);
    let filled = out.slice(s![start..start + len, ..]);
    let spread = p.walk.std_axis(ndarray::Axis(0), 0.0).mapv(|v| v * v).mean().unwrap().sqrt();
    let err = rms(filled, truth);
    assert!(err < 1.5 * spread, "gap RMS error {err} vs motion spread {spread}");
    // The report says what each step did.
    let r = model.report();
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
    let without = quick().projection(false).build().unwrap().fit(&data, None).unwrap();
    assert!(with.report().placement.projection.is_some());
    assert!(without.report().placement.projection.is_none());
    assert_eq!(without.config().placement(), GapPlacement::None);
    // Step 1 is identical for both: the same start and the same fit.
    assert_eq!(with.report().step1.fit.final_objective, without.report().step1.fit.final_objective);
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
    assert!(model.report().step4.is_some());
}

#[cfg(feature = "serde")]
#[test]
fn saved_model_predicts_exactly_what_the_original_did() {
    let p = pair(2, 6);
    let n = p.walk.nrows();
    let data = TrainingSet::new(p.walk.clone()).with_missing(gap_mask(n, 20, 6));
    let model = quick().build().unwrap().fit(&data, Some(p.run.view())).unwrap();
    let path = std::env::temp_dir().join(format!("idrppo_model_{}.json", std::process::id()));
    model.save_json(&path).unwrap();
    let loaded = idrppo::Model::load_json(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(loaded.predict(), model.predict());
    let probe = p.walk.slice(s![..10, ..]);
    assert_eq!(loaded.transfer(probe).unwrap(), model.transfer(probe).unwrap());
    assert_eq!(loaded.report(), model.report());
    assert!(matches!(idrppo::Model::from_json("{not json"), Err(Error::Serde(_))));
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
        Idrppo::builder().projection_iterations(0).build(),
        Idrppo::builder().offset(-1.0).build(),
        Idrppo::builder().epsilon1(f64::NAN).build(),
        Idrppo::builder().width(Width::Fixed(0.0)).build(),
        Idrppo::builder().max_centres(0).build(),
        Idrppo::builder().step1_iterations(0, 10).build(),
        Idrppo::builder().step4_iterations(5, 0).build(),
        Idrppo::builder().kappa(-1.0).build(),
        Idrppo::builder().latent_dim(0).build(),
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
    assert_eq!(model.report().placement.projection.as_ref().unwrap().gaps.len(), 2);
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
        .step1_iterations(15, 10)
        .step3_iterations(5, 10)
        .build()
        .unwrap()
        .fit(&data, None)
        .unwrap();
    assert_eq!(model.config().placement(), GapPlacement::ObservedBridge);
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
        .iterations(10, 10)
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
            let h = 1e-6;
            let mut xp = x.clone();
            xp[b] += h;
            let mut xm = x.clone();
            xm[b] -= h;
            let fd = (model.dynamics_mean(xp.view()).unwrap()
                - model.dynamics_mean(xm.view()).unwrap())
                / (2.0 * h);
            for a in 0..q {
                assert!(
                    (fd[a] - jac[[a, b]]).abs() < 1e-6 * (1.0 + jac[[a, b]].abs()),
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
    let model = Idrppo::improved()
        .step1_iterations(10, 10)
        .step3_iterations(5, 10)
        .bridge_iterations(20)
        .build()
        .unwrap()
        .fit(&data, None)
        .unwrap();
    assert!(model.predict().iter().all(|v| v.is_finite()));
}
