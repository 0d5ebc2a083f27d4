//! The anchored transfer (`Poses::Anchored`) at the Motion level: the defaults stay the
//! paper's, residual 0 is the phase mean, the output reads the input's pose, bad scales
//! are refused by name, and a saved model round-trips (an older one says what it lacks).

use idrppo::motion::generate::{run, walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::transfer::{Pairing, Poses, Transfer, TransferModel};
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

fn learned() -> (TransferModel, Motion) {
    let w = walk(&GaitParams { noise_deg: 0.2, ..GaitParams::walk() }).unwrap();
    let w2 =
        walk(&GaitParams { noise_deg: 0.2, seed: 7, n_cycles: 3, ..GaitParams::walk() }).unwrap();
    let r = run(&GaitParams { noise_deg: 0.2, ..GaitParams::run() }).unwrap();
    (quick().learn(&[w], &[r]).unwrap(), w2)
}

fn worst(a: &Motion, b: &Motion) -> f64 {
    assert_eq!(a.data().dim(), b.data().dim());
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
    let (model, w2) = learned();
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
    let (model, w2) = learned();
    let model = model.with_poses(Poses::Anchored { residual: 0.5 });
    let json = model.to_json().unwrap();
    let back = TransferModel::from_json(&json).unwrap();
    assert!(back.apply(&w2).unwrap().data() == model.apply(&w2).unwrap().data());
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let mut old = v.clone();
    assert!(old.as_object_mut().unwrap().remove("type1_mapped_mean").is_some());
    let back = TransferModel::from_json(&old.to_string()).unwrap();
    let mapped = back.clone().with_poses(Poses::Mapped).apply(&w2).unwrap();
    assert!(mapped.data() == model.clone().with_poses(Poses::Mapped).apply(&w2).unwrap().data());
    let err = back.apply(&w2).unwrap_err();
    assert!(
        matches!(err, Error::InvalidModel { ref reason, .. } if reason.contains("mapped type I")),
        "{err}"
    );
    let cols = v["type1_mapped_mean"]["dim"][1].as_u64().unwrap() as usize;
    let rows = v["type1_mapped_mean"]["dim"][0].as_u64().unwrap() as usize;
    let short =
        serde_json::json!({"v": 1, "dim": [rows - 1, cols], "data": vec![0.0; (rows - 1) * cols]});
    let nan = serde_json::json!({"v": 1, "dim": [1, 1], "data": [f64::NAN]});
    for w in [short, nan] {
        let mut bad = v.clone();
        bad["type1_mapped_mean"] = w;
        let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
        assert!(matches!(err, Error::InvalidModel { .. } | Error::MalformedJson { .. }), "{err}");
    }
    let mut bad = v;
    bad["poses"] = serde_json::json!({"Anchored": {"residual": 2.0}});
    let err = TransferModel::from_json(&bad.to_string()).unwrap_err();
    assert!(matches!(err, Error::InvalidModel { .. }), "{err}");
}
