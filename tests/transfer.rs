//! Motion-level transfer from unpaired clips: the type II cadence, a forward-running
//! root, the channel record, the errors for clips without cycles and mismatched
//! captures, and the anchored poses (`Poses::Anchored`).

mod common;

use idrppo::motion::generate::{run, walk, GaitParams};
use idrppo::motion::{amc, asf, Motion};
use idrppo::transfer::{Pairing, Poses, Timing, Transfer, TransferModel};
use idrppo::{Error, Idrppo, Iterations};

fn quick() -> Transfer {
    let config = Idrppo::builder()
        .latent_learning(Iterations::new(5, 10))
        .refit(Iterations::new(3, 10))
        .type2_mapping(Iterations::new(5, 10))
        .build()
        .unwrap();
    Transfer::builder()
        .config(config)
        .frames_per_cycle(32)
        .pairing(Pairing::Count(3))
        .build()
        .unwrap()
}

fn clips() -> (Motion, Motion, Motion) {
    let w = walk(&GaitParams { noise_deg: 0.2, ..GaitParams::walk() }).unwrap();
    let w2 =
        walk(&GaitParams { noise_deg: 0.2, seed: 7, n_cycles: 3, ..GaitParams::walk() }).unwrap();
    let r = run(&GaitParams { noise_deg: 0.2, ..GaitParams::run() }).unwrap();
    (w, w2, r)
}

/// Frames per cycle of a motion: the lag (8..60 frames, refined by a parabola) at which
/// the left hip's flexion best repeats itself. Independent of the contact rule, which
/// a small slide of the stance foot can fool.
fn frames_per_cycle(m: &Motion) -> f64 {
    let c = m.channel_index("lfemur.rx").unwrap();
    let x = m.data().column(c).to_owned();
    let x = &x - x.mean().unwrap();
    let n = x.len();
    let corr = |lag: usize| -> f64 {
        let (a, b) = (x.slice(ndarray::s![..n - lag]), x.slice(ndarray::s![lag..]));
        a.dot(&b) / (a.dot(&a) * b.dot(&b)).sqrt()
    };
    let best = (8..60.min(n / 2)).max_by(|&a, &b| corr(a).total_cmp(&corr(b))).unwrap();
    let (l, c0, r) = (corr(best - 1), corr(best), corr(best + 1));
    best as f64 + 0.5 * (l - r) / (l - 2.0 * c0 + r)
}

/// The range (max - min) of channel `c` of a motion.
fn channel_range(m: &Motion, c: usize) -> f64 {
    let x = m.data().column(c).to_owned();
    x.fold(f64::MIN, |a, &v| a.max(v)) - x.fold(f64::MAX, |a, &v| a.min(v))
}

/// The Pearson correlation of channel `c` of two motions over their first `frames`
/// frames (fewer when either is shorter).
fn channel_correlation(x: &Motion, y: &Motion, c: usize, frames: usize) -> f64 {
    let span = frames.min(x.n_frames()).min(y.n_frames());
    let (x, y) = (
        x.data().column(c).slice(ndarray::s![..span]).to_owned(),
        y.data().column(c).slice(ndarray::s![..span]).to_owned(),
    );
    let (mx, my) = (x.mean().unwrap(), y.mean().unwrap());
    (&x - mx).dot(&(&y - my)) / ((&x - mx).dot(&(&x - mx)) * (&y - my).dot(&(&y - my))).sqrt()
}

fn forward_distance(m: &Motion) -> f64 {
    let (tx, tz) = (m.channel_index("root.TX").unwrap(), m.channel_index("root.TZ").unwrap());
    let d = m.data();
    let n = m.n_frames() - 1;
    ((d[[n, tx]] - d[[0, tx]]).powi(2) + (d[[n, tz]] - d[[0, tz]]).powi(2)).sqrt()
}

#[test]
fn transfer_runs_at_the_type2_cadence_and_moves_forward() {
    let (w, w2, r) = clips();
    let model = quick().learn(std::slice::from_ref(&w), std::slice::from_ref(&r)).unwrap();
    let rep = model.report();
    assert_eq!(rep.pairs.len(), 3);
    assert!(rep.type1_cycles[0] >= 2 && rep.type2_cycles[0] >= 2, "{rep:?}");
    let out = model.apply(&w2).unwrap();
    assert_eq!(out.channel_names(), r.channel_names());
    assert_eq!(out.fps(), w2.fps());
    let want = rep.type2_cycle_seconds * w2.fps();
    let got = frames_per_cycle(&out);
    assert!((got - want).abs() <= 1.0, "output cycle {got:.2} frames, type II {want:.2}");
    assert!((got - frames_per_cycle(&w2)).abs() > 5.0, "the walk's cadence was kept");
    // The root runs forward at about the type II speed.
    let seconds = (out.n_frames() - 1) as f64 / out.fps();
    let speed = forward_distance(&out) / seconds;
    assert!(speed > 0.9 * rep.type2_speed && speed < 1.1 * rep.type2_speed, "{speed} vs {rep:?}");
    // At the input's timing: the input's frames and its root path.
    let same = model.clone().with_timing(Timing::Input).apply(&w2).unwrap();
    assert_eq!(same.n_frames(), w2.n_frames());
    let tz = w2.channel_index("root.TZ").unwrap();
    assert!(same.data().column(tz) == w2.data().column(tz));
}

#[test]
fn transfer_errors_name_the_clip_and_the_channels() {
    let (w, _, r) = clips();
    let short = w.frames(0, 12).unwrap();
    match quick().learn(std::slice::from_ref(&w), &[r.clone(), short.clone()]) {
        Err(Error::NoGaitCycle { clip, .. }) => assert_eq!(clip, "type II clip 1"),
        other => panic!("expected NoGaitCycle, got {other:?}"),
    }
    let e = quick().learn(&[short], std::slice::from_ref(&r)).unwrap_err();
    assert!(e.to_string().contains("type I clip 0"), "{e}");
    assert!(matches!(
        quick().learn(&[], std::slice::from_ref(&r)),
        Err(Error::TooFewFrames { .. })
    ));
    let big = Transfer::builder().pairing(Pairing::All).max_frames(100).build().unwrap();
    assert!(matches!(
        big.learn(std::slice::from_ref(&w), std::slice::from_ref(&r)),
        Err(Error::TooLarge { .. })
    ));
    assert!(Transfer::builder().frames_per_cycle(2).build().is_err());
    assert!(Transfer::builder().pairing(Pairing::Count(0)).build().is_err());

    let model = quick().learn(std::slice::from_ref(&w), &[r]).unwrap();
    // A capture with one channel renamed and one dropped.
    let mut names = w.channel_names().to_vec();
    names[10] = "extra.rx".into();
    let keep: Vec<usize> = (0..names.len()).filter(|&c| c != 20).collect();
    let data = w.data().select(ndarray::Axis(1), &keep);
    let names: Vec<String> = keep.iter().map(|&c| names[c].clone()).collect();
    let other = Motion::new(data, names, 30.0).unwrap();
    match model.apply(&other) {
        Err(Error::ChannelMismatch { missing, extra, .. }) => {
            assert_eq!(missing, vec![w.channel_names()[10].clone(), w.channel_names()[20].clone()]);
            assert_eq!(extra, vec!["extra.rx".to_string()]);
        }
        other => panic!("expected ChannelMismatch, got {other:?}"),
    }
}

#[cfg(feature = "serde")]
#[test]
fn a_transfer_model_saves_its_channels() {
    let (w, w2, r) = clips();
    let model = quick().learn(&[w], &[r]).unwrap();
    let back = TransferModel::from_json(&model.to_json().unwrap()).unwrap();
    assert_eq!(back.type1_channels(), model.type1_channels());
    assert!(back.type1_channels().names().contains(&"lfemur.rx"));
    assert!(back.apply(&w2).unwrap().data() == model.apply(&w2).unwrap().data());
    // A channel record that disagrees with the mappings is refused on load.
    let json = model.to_json().unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut bad = v.clone();
    bad["type1_channels"]["kept"].as_array_mut().unwrap().pop();
    let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
    assert!(matches!(err, Error::InvalidModel { .. }), "{err}");
    let mut bad = v;
    bad["type2_channels"]["kept"][0] = serde_json::json!(100_000);
    assert!(matches!(TransferModel::from_json(&bad.to_string()), Err(Error::InvalidModel { .. })));
    assert!(matches!(TransferModel::from_json("{ not json"), Err(Error::MalformedJson { .. })));
}

/// A model saved before the mean cycle existed loads and maps; asked for the mean at the
/// walk's phase it says what is missing; a mean cycle without frames or with a NaN is
/// refused on load (no division by a zero-length cycle at apply).
#[cfg(feature = "serde")]
#[test]
fn a_saved_mean_cycle_is_optional_and_checked() {
    use idrppo::transfer::Poses;
    let (w, w2, r) = clips();
    let model = quick().learn(&[w], &[r]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&model.to_json().unwrap()).unwrap();
    let mut old = v.clone();
    let object = old.as_object_mut().unwrap();
    assert!(object.remove("type2_mean").is_some() && object.remove("poses").is_some());
    let back = TransferModel::from_json(&old.to_string()).unwrap();
    assert!(back.apply(&w2).unwrap().data() == model.apply(&w2).unwrap().data());
    let err = back.with_poses(Poses::PhaseMean).apply(&w2).unwrap_err();
    assert!(matches!(err, Error::InvalidModel { .. }), "{err}");
    let cols = v["type2_mean"]["dim"][1].clone();
    for data in [serde_json::json!([]), serde_json::json!([f64::NAN])] {
        let mut bad = v.clone();
        let rows = if data.as_array().unwrap().is_empty() { 0 } else { 1 };
        bad["type2_mean"] = serde_json::json!({"v": 1, "dim": [rows, cols], "data": data});
        let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
        assert!(matches!(err, Error::InvalidModel { .. } | Error::MalformedJson { .. }), "{err}");
    }
}

#[test]
fn real_walk_to_jog_on_cmu_35() {
    let (Some(asf_path), Some(dir)) = (
        common::shared_or_skip("data/mocap/cmu/35/35.asf"),
        common::shared_or_skip("data/mocap/cmu/35/derived-30fps"),
    ) else {
        return;
    };
    let skel = asf::read_asf(asf_path).unwrap();
    let read = |t: &str| amc::read_amc(dir.join(format!("35_{t}.30fps.amc")), &skel, 30.0).unwrap();
    let model = quick().learn(&[read("01"), read("02")], &[read("17"), read("18")]).unwrap();
    let rep = model.report();
    // Real walks are about 34 frames a cycle, jogs about 22 (findings).
    assert!((rep.type1_cycle_seconds * 30.0 - 34.3).abs() < 3.0, "{rep:?}");
    assert!((rep.type2_cycle_seconds * 30.0 - 22.3).abs() < 2.0, "{rep:?}");
    let test_walk = read("05");
    let out = model.apply(&test_walk).unwrap();
    let got = frames_per_cycle(&out);
    assert!((got - rep.type2_cycle_seconds * 30.0).abs() <= 1.0, "{got} vs {rep:?}");
    // The jog runs faster than the walk it came from.
    let speed = |m: &Motion| forward_distance(m) * m.fps() / (m.n_frames() - 1) as f64;
    assert!(speed(&out) > 1.3 * speed(&test_walk), "{} vs {}", speed(&out), speed(&test_walk));
}

#[test]
fn the_running_root_follows_the_input_direction() {
    let (w, w2, r) = clips();
    let model = quick().learn(std::slice::from_ref(&w), std::slice::from_ref(&r)).unwrap();
    // The test walk turned by 90 degrees: it travels along +X.
    let (tx, tz, ry) = (
        w2.channel_index("root.TX").unwrap(),
        w2.channel_index("root.TZ").unwrap(),
        w2.channel_index("root.RY").unwrap(),
    );
    let mut d = w2.data().to_owned();
    for t in 0..d.nrows() {
        let (x, z) = (d[[t, tx]], d[[t, tz]]);
        d[[t, tx]] = z;
        d[[t, tz]] = -x;
        d[[t, ry]] += 90.0;
    }
    let turned = w2.with_data(d).unwrap();
    let out = model.apply(&turned).unwrap();
    let o = out.data();
    let n = out.n_frames() - 1;
    let (dx, dz) = (o[[n, tx]] - o[[0, tx]], o[[n, tz]] - o[[0, tz]]);
    assert!(dx > 0.0 && dz.abs() < 0.1 * dx, "output travels ({dx:.1}, {dz:.1})");
    // It faces the input's heading: the mean yaw turned with the input.
    let mean = |m: &Motion| m.data().column(ry).mean().unwrap();
    let plain = model.apply(&w2).unwrap();
    assert!((mean(&out) - mean(&plain) - 90.0).abs() < 5.0, "{} {}", mean(&out), mean(&plain));
    // And the pose does not depend on the direction (at the input's timing, which does
    // not depend on the contacts found).
    let input_timing = model.with_timing(Timing::Input);
    let (a, b) = (input_timing.apply(&turned).unwrap(), input_timing.apply(&w2).unwrap());
    let femur = w2.channel_index("lfemur.rx").unwrap();
    for (a, b) in a.data().column(femur).iter().zip(b.data().column(femur)) {
        assert!((a - b).abs() < 1.0, "{a} vs {b}");
    }
}

/// Stacked on every cycle (each walk cycle once, every jog cycle at least once), every
/// GIDRM sparse on fewer inducing points than frames: it learns and applies, the output
/// is finite and runs at the jog's cadence.
#[test]
fn every_cycle_sparse_transfer_runs_at_the_type2_cadence() {
    let (w, w2, r) = clips();
    let config = quick()
        .config()
        .with_approximation(idrppo::gidrm::Approximation::Sparse { inducing: 24 })
        .unwrap();
    let stacked = Transfer::builder()
        .config(config)
        .frames_per_cycle(32)
        .pairing(Pairing::EachCycle)
        .build()
        .unwrap();
    let model = stacked.learn(&[w.clone(), w2.clone()], std::slice::from_ref(&r)).unwrap();
    let rep = model.report();
    let (n1, n2) = (rep.type1_cycles.iter().sum::<usize>(), rep.type2_cycles[0]);
    assert!(n1 >= 3 && n2 >= 2, "{rep:?}");
    assert_eq!(rep.pairs.len(), n1.max(n2), "{rep:?}");
    for i in 0..n1 {
        assert_eq!(rep.pairs.iter().filter(|p| p.0 == i).count(), 1, "walk cycle {i}: {rep:?}");
    }
    for j in 0..n2 {
        assert!(rep.pairs.iter().any(|p| p.1 == j), "jog cycle {j}: {rep:?}");
    }
    let sparse = idrppo::gidrm::Approximation::Sparse { inducing: 24 };
    assert_eq!(model.model().f1().approximation(), sparse);
    let out = model.apply(&w).unwrap();
    assert!(out.data().iter().all(|v| v.is_finite()));
    let want = rep.type2_cycle_seconds * w.fps();
    let got = frames_per_cycle(&out);
    assert!((got - want).abs() <= 1.0, "output cycle {got:.2} frames, type II {want:.2}");
    assert!((got - frames_per_cycle(&w)).abs() > 5.0, "the walk's cadence was kept");
}

/// Paired with the mean jog cycle, two jogs whose elbows differ by 40 degrees give an
/// output whose elbow sits at their mean (not at either jog's), and every walk cycle is
/// paired once with the mean (type II index = the number of jog cycles).
#[test]
fn mean_type2_pairing_maps_to_the_mean_jog() {
    let (w, w2, _) = clips();
    let jog = |elbow_deg, seed| {
        run(&GaitParams { noise_deg: 0.2, elbow_deg, seed, ..GaitParams::run() }).unwrap()
    };
    let (ra, rb) = (jog(60.0, 3), jog(100.0, 4));
    let model = Transfer::builder()
        .config(quick().config().clone())
        .frames_per_cycle(32)
        .pairing(Pairing::MeanTypeII)
        .build()
        .unwrap()
        .learn(&[w.clone(), w2], &[ra.clone(), rb.clone()])
        .unwrap();
    let rep = model.report();
    let (n1, n2) = (rep.type1_cycles.iter().sum::<usize>(), rep.type2_cycles.iter().sum());
    assert_eq!(rep.pairs, (0..n1).map(|k| (k, n2)).collect::<Vec<_>>(), "{rep:?}");
    let out = model.apply(&w).unwrap();
    let c = out.channel_index("lradius.rx").unwrap();
    let mean = |m: &Motion| m.data().column(c).mean().unwrap();
    let (a, b, got) = (mean(&ra), mean(&rb), mean(&out));
    let middle = 0.5 * (a + b);
    assert!((got - middle).abs() < 0.25 * (b - a).abs(), "elbow {got:.1}: jogs {a:.1}, {b:.1}");
}

/// `Poses::PhaseMean` takes the phase, not the pose, of the input: bending the input's
/// elbows (which moves no ankle, so no contact) changes the mapped output but not this
/// one; its hip swings as the jog's does, at the jog's cadence; an input without two
/// contacts gets a typed error naming it.
#[test]
fn phase_mean_poses_follow_the_input_phase_not_its_pose() {
    let (w, w2, r) = clips();
    let model = quick().learn(&[w.clone(), w2], std::slice::from_ref(&r)).unwrap();
    let phase = model.clone().with_poses(Poses::PhaseMean);
    let mut bent = w.data().to_owned();
    let elbow = w.channel_index("lradius.rx").unwrap();
    bent.column_mut(elbow).mapv_inplace(|v| v + 30.0);
    let bent = w.with_data(bent).unwrap();
    let (a, b) = (phase.apply(&w).unwrap(), phase.apply(&bent).unwrap());
    assert_eq!(a.data(), b.data(), "the phase-mean output read the input's pose");
    let (ma, mb) = (model.apply(&w).unwrap(), model.apply(&bent).unwrap());
    assert_ne!(ma.data(), mb.data(), "the mapped output should read the pose");
    let want = model.report().type2_cycle_seconds * w.fps();
    let got = frames_per_cycle(&a);
    assert!((got - want).abs() <= 1.0, "output cycle {got:.2} frames, type II {want:.2}");
    let hip = r.channel_index("lfemur.rx").unwrap();
    let (rr, ra) = (channel_range(&r, hip), channel_range(&a, hip));
    assert!((ra - rr).abs() < 0.1 * rr, "hip range {ra:.1} vs the jog's {rr:.1}");
    let short = w.frames(0, 10).unwrap();
    assert!(matches!(phase.apply(&short), Err(Error::NoGaitCycle { .. })));
    // The phase is read from the input: the walk started half a cycle later gives a
    // running hip in opposite phase over the first output cycle (a phase ignored or a
    // constant offset would give the same curve, correlation +1).
    let half = (frames_per_cycle(&w) / 2.0).round() as usize;
    let later = phase.apply(&w.frames(half, w.n_frames()).unwrap()).unwrap();
    let corr = channel_correlation(&a, &later, hip, want.round() as usize);
    assert!(corr < -0.5, "hip of the walk started half a cycle later: correlation {corr:.2}");
}

/// The mean-jog row: folds whose jogs are one generated run score (almost) nothing, as
/// the mean of identical cycles is the cycle, and so does the one-pair phase-mean
/// transfer; only the folds asked for are scored.
#[test]
fn the_mean_jog_of_identical_jogs_scores_zero_on_the_folds_asked_for() {
    use idrppo::eval::protocol::TransferOptions;
    use idrppo::eval::protocol::{cross_validate, cut_take, TransferFold, TransferMethod};
    let (w, _, _) = clips();
    let r = run(&GaitParams { noise_deg: 0.0, ..GaitParams::run() }).unwrap();
    let fold = || TransferFold {
        jog: cut_take("run", &r, 32).unwrap(),
        walks: vec![cut_take("walk", &w, 32).unwrap()],
    };
    let folds = vec![fold(), fold(), fold()];
    let options = TransferOptions {
        methods: vec![
            TransferMethod::NearestFrame,
            TransferMethod::MeanJog,
            TransferMethod::PhasePair,
        ],
        test_folds: Some(vec![0, 2]),
        config: quick().config().clone(),
        ..TransferOptions::default()
    };
    let report = cross_validate(&folds, &options, &mut |_| {}).unwrap();
    assert!(report.fold_mean(TransferMethod::MeanJog, 1).is_none(), "fold 1 was not asked for");
    for f in [0, 2] {
        let e = report.fold_mean(TransferMethod::MeanJog, f).unwrap();
        assert!(e < 0.5, "fold {f}: {e} mm");
    }
    // One pair at a time, the phase-mean output of identical jogs is that jog, retimed
    // and cut again (a few mm).
    for f in [0, 2] {
        let e = report.fold_mean(TransferMethod::PhasePair, f).unwrap();
        assert!(e < 10.0, "phase-pair fold {f}: {e} mm");
    }
    assert!(report.fold_mean(TransferMethod::PhasePair, 1).is_none());
    let d = report.scores.iter().find_map(|s| s.diagnosis.as_ref()).unwrap();
    assert!(d.best_shift_mm < 0.5 && d.mean_shift == 0.0, "{d:?}");
    assert_eq!(d.joints.len(), d.joint_mm.len());
    assert!(report.to_markdown(&folds).contains("Diagnosis, mean training jog cycle"));
}

/// The largest absolute difference of two motions of one shape.
fn worst(a: &Motion, b: &Motion) -> f64 {
    assert_eq!(a.data().dim(), b.data().dim(), "the two outputs' shapes");
    (&a.data() - &b.data()).iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The defaults are unchanged: `Poses::Mapped` (the paper's), and `Poses::ANCHORED`
/// is residual 1.
#[test]
fn the_defaults_stay_the_papers_mapping() {
    assert_eq!(Poses::default(), Poses::Mapped);
    assert_eq!(Transfer::builder().build().unwrap().poses(), Poses::Mapped);
    assert_eq!(Poses::ANCHORED, Poses::Anchored { residual: 1.0 });
}

/// Residual 0 is the phase mean; the full residual reads the pose (bent elbows move
/// the output, by the model's difference) and differs from both the phase mean and the
/// mapping; scales outside [0, 1] are refused by name, in the builder and at apply.
#[test]
fn anchored_poses_read_the_pose_about_the_phase_mean() {
    let (w, w2, r) = clips();
    let model = quick().learn(&[w], &[r]).unwrap();
    let phase = model.clone().with_poses(Poses::PhaseMean).apply(&w2).unwrap();
    let zero = model.clone().with_poses(Poses::Anchored { residual: 0.0 }).apply(&w2).unwrap();
    assert!(worst(&phase, &zero) < 1e-9, "residual 0 is the phase mean");
    let anchored = model.clone().with_poses(Poses::ANCHORED);
    let full = anchored.apply(&w2).unwrap();
    let mapped = model.apply(&w2).unwrap();
    assert!(worst(&full, &phase) > 1e-3 && worst(&full, &mapped) > 1e-3);
    let elbow = w2.channel_index("lradius.rx").unwrap();
    let mut bent = w2.data().to_owned();
    bent.column_mut(elbow).mapv_inplace(|v| v + 30.0);
    let bent = w2.with_data(bent).unwrap();
    // The anchor depends on the phase only (no ankle moved): the change of the output
    // is the change of the mapped output, frame by frame.
    let (fa, fb) = (anchored.apply(&bent).unwrap(), model.apply(&bent).unwrap());
    assert!(worst(&fa, &full) > 1e-3, "the anchored output should read the pose");
    let d_anchored = &fa.data() - &full.data();
    let d_mapped = &fb.data() - &mapped.data();
    let gap = (&d_anchored - &d_mapped).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(gap < 1e-6, "the anchored change is the mapping's change: {gap}");
    for bad in [-0.5, 1.01, f64::NAN] {
        let err =
            model.clone().with_poses(Poses::Anchored { residual: bad }).apply(&w2).unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { name: "residual", .. }), "{err}");
        let err = Transfer::builder().poses(Poses::Anchored { residual: bad }).build().unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { name: "residual", .. }), "{err}");
    }
    let short = w2.frames(0, 10).unwrap();
    assert!(matches!(anchored.apply(&short), Err(Error::NoGaitCycle { .. })));
}

/// A model with the anchored poses round-trips exactly; one saved before W_f existed
/// loads and maps, and asked for the anchored poses says what is missing; a W_f of the
/// wrong length or with a NaN, or a saved residual outside [0, 1], is refused on load.
#[cfg(feature = "serde")]
#[test]
fn an_anchored_transfer_round_trips_and_old_ones_say_what_they_lack() {
    let (w, w2, r) = clips();
    let model = quick().learn(&[w], &[r]).unwrap();
    let model = model.with_poses(Poses::Anchored { residual: 0.5 });
    let json = model.to_json().unwrap();
    let back = TransferModel::from_json(&json).unwrap();
    assert!(back.apply(&w2).unwrap().data() == model.apply(&w2).unwrap().data());
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut old = v.clone();
    assert!(old.as_object_mut().unwrap().remove("type1_mapped_mean").is_some());
    // Saved asking for the anchored poses without W_f: refused on load, naming it.
    let err = TransferModel::from_json(&old.to_string()).unwrap_err();
    assert!(
        matches!(err, Error::InvalidModel { ref reason, .. } if reason.contains("mapped type I")),
        "{err}"
    );
    // The same file asking for the paper's mapping loads and maps as before; switched to
    // the anchored poses afterwards it says what is missing when applied.
    old["poses"] = serde_json::to_value(Poses::Mapped).unwrap();
    let back = TransferModel::from_json(&old.to_string()).unwrap();
    let mapped = back.clone().apply(&w2).unwrap();
    assert!(mapped.data() == model.clone().with_poses(Poses::Mapped).apply(&w2).unwrap().data());
    let err = back.with_poses(Poses::ANCHORED).apply(&w2).unwrap_err();
    assert!(
        matches!(err, Error::InvalidModel { ref reason, .. } if reason.contains("mapped type I")),
        "{err}"
    );
    let cols = v["type1_mapped_mean"]["dim"][1].as_u64().unwrap() as usize;
    let rows = v["type1_mapped_mean"]["dim"][0].as_u64().unwrap() as usize;
    let short =
        serde_json::json!({"v": 1, "dim": [rows - 1, cols], "data": vec![0.0; (rows - 1) * cols]});
    // JSON has no NaN: a null of the right shape is refused by name, not a panic.
    let mut null_entry = vec![serde_json::json!(0.0); rows * cols];
    null_entry[cols + 1] = serde_json::Value::Null;
    let null = serde_json::json!({"v": 1, "dim": [rows, cols], "data": null_entry});
    for (w, short_one) in [(short, true), (null, false)] {
        let mut bad = v.clone();
        bad["type1_mapped_mean"] = w;
        let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
        if short_one {
            assert!(
                matches!(err, Error::InvalidModel { ref reason, .. } if reason.contains("frames")),
                "{err}"
            );
        } else {
            let typed = matches!(err, Error::InvalidModel { .. } | Error::MalformedJson { .. });
            assert!(typed && err.to_string().contains("null"), "{err}");
        }
    }
    let mut bad = v;
    bad["poses"] = serde_json::json!({"Anchored": {"residual": 2.0}});
    let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
    assert!(matches!(err, Error::InvalidModel { .. }), "{err}");
}

/// `Poses::Aligned` reads the input's phase through the model, not its contacts: the
/// output runs at the jog's cadence with the jog's hip range and follows the hip of
/// `Poses::PhaseMean` (both the mean jog at the phase; on clean generated walks the two
/// phases agree); the walk started half a cycle later gives the hip in opposite phase;
/// an input too short for two contacts is still transferred; the poses survive a save.
#[test]
fn aligned_poses_read_the_phase_through_the_model() {
    let (w, w2, r) = clips();
    let model = quick().learn(&[w.clone(), w2.clone()], std::slice::from_ref(&r)).unwrap();
    let aligned = model.clone().with_poses(Poses::Aligned);
    let a = aligned.apply(&w).unwrap();
    assert!(a.data().iter().all(|v| v.is_finite()));
    let want = model.report().type2_cycle_seconds * w.fps();
    let got = frames_per_cycle(&a);
    assert!((got - want).abs() <= 1.0, "output cycle {got:.2} frames, type II {want:.2}");
    let hip = r.channel_index("lfemur.rx").unwrap();
    let (rr, ra) = (channel_range(&r, hip), channel_range(&a, hip));
    assert!((ra - rr).abs() < 0.15 * rr, "hip range {ra:.1} vs the jog's {rr:.1}");
    let phase_mean = model.clone().with_poses(Poses::PhaseMean);
    let phase = phase_mean.apply(&w).unwrap();
    let c = channel_correlation(&a, &phase, hip, usize::MAX);
    assert!(c > 0.9, "hip against the phase mean's: correlation {c:.2}");
    let half = (frames_per_cycle(&w) / 2.0).round() as usize;
    let later = aligned.apply(&w.frames(half, w.n_frames()).unwrap()).unwrap();
    let c = channel_correlation(&a, &later, hip, want.round() as usize);
    assert!(c < -0.5, "hip of the walk started half a cycle later: correlation {c:.2}");
    // Ten frames hold no two contacts: PhaseMean refuses them, Aligned transfers them.
    let short = w.frames(0, 10).unwrap();
    assert!(matches!(phase_mean.apply(&short), Err(Error::NoGaitCycle { .. })));
    let short = aligned.apply(&short).unwrap();
    assert!(short.n_frames() > 0 && short.data().iter().all(|v| v.is_finite()));
    let back = TransferModel::from_json(&aligned.to_json().unwrap()).unwrap();
    assert!(back.apply(&w2).unwrap().data() == aligned.apply(&w2).unwrap().data());
}
