//! `Model::transfer_aligned` and `Model::aligned_frames`: the input's phase read by a
//! monotone alignment of g(y) to the training latent path. A model's own training walk
//! returns its training jog, a circularly shifted walk the shifted jog, a slower walk
//! advances at its speed; errors are named.

use idrppo::fill::ChannelSelection;
use idrppo::motion::generate::{walk, walk_run_pair, GaitParams};
use idrppo::motion::Motion;
use idrppo::{Error, Idrppo, Iterations, Model, TrainingSet};
use ndarray::{Array2, Axis};

const N: usize = 32;

fn quick() -> Idrppo {
    Idrppo::builder()
        .latent_learning(Iterations::new(5, 10))
        .refit(Iterations::new(3, 10))
        .type2_mapping(Iterations::new(5, 10))
        .build()
        .unwrap()
}

/// The moving rotation channels of a generated clip (the walk's selection for both
/// walks, so a slower walk has the same columns).
fn poses(m: &Motion, channels: &ChannelSelection) -> Array2<f64> {
    m.data().select(Axis(1), channels.kept())
}

/// One walk cycle of N frames paired frame by frame with one run cycle, fitted as one
/// cycle (the per-pair protocol's), and the walk's channel selection.
fn fitted() -> (Model, Array2<f64>, Array2<f64>, ChannelSelection) {
    let walk_params = GaitParams { cycle_frames: N, n_cycles: 1, ..GaitParams::walk() };
    let (w, r) = walk_run_pair(&walk_params, &GaitParams::run()).unwrap();
    let ch = ChannelSelection::moving(&w, 1e-6).unwrap().without_root_translation(&w);
    let chr = ChannelSelection::moving(&r, 1e-6).unwrap().without_root_translation(&r);
    let (y1, y2) = (poses(&w, &ch), poses(&r, &chr));
    assert_eq!((y1.nrows(), y2.nrows()), (N, N));
    let model = quick().fit(&TrainingSet::new(y1.clone()), Some(y2.view())).unwrap();
    (model, y1, y2, ch)
}

fn rolled(a: &Array2<f64>, k: usize) -> Array2<f64> {
    let n = a.nrows();
    a.select(Axis(0), &(0..n).map(|t| (t + k) % n).collect::<Vec<_>>())
}

fn worst(a: &Array2<f64>) -> f64 {
    a.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The training walk follows its own latent path frame by frame, so the output is f_2
/// on X_1: the training jog up to the GP's fit. Rolled by k frames (cyclic), the walk
/// aligns k frames on, wrapping past the cycle's end, and returns the rolled jog.
#[test]
fn the_training_walk_returns_the_training_jog_and_a_shift_the_shifted_jog() {
    let (model, y1, y2, _) = fitted();
    let identity: Vec<usize> = (0..N).collect();
    assert_eq!(model.aligned_frames(y1.view(), true).unwrap(), identity);
    let out = model.transfer_aligned(y1.view(), true).unwrap();
    let on_path = model.f2().unwrap().predict_mean(model.latent()).unwrap();
    assert!(worst(&(&out - &on_path)) < 1e-12);
    let range = worst(&y2);
    let err = worst(&(&out - &y2));
    assert!(err < 0.05 * range, "training walk: jog error {err:.3} of range {range:.1}");
    for k in [5, 19] {
        let frames = model.aligned_frames(rolled(&y1, k).view(), true).unwrap();
        let want: Vec<usize> = (0..N).map(|t| (t + k) % N).collect();
        assert_eq!(frames, want, "shift {k}");
        let out = model.transfer_aligned(rolled(&y1, k).view(), true).unwrap();
        assert!(worst(&(&out - &rolled(&on_path, k))) < 1e-12, "shift {k}");
    }
    // Without the wrap the rolled walk cannot pass the cycle's end: it never steps back
    // and stays on the cycle, so it is neither the training order nor the rolled one.
    let frames = model.aligned_frames(rolled(&y1, 19).view(), false).unwrap();
    assert!(frames.windows(2).all(|w| w[1] >= w[0]), "{frames:?}");
    assert_ne!(frames, identity);
    let rolled_jog = rolled(&on_path, 19);
    let unwrapped = model.transfer_aligned(rolled(&y1, 19).view(), false).unwrap();
    assert!(worst(&(&unwrapped - &rolled_jog)) > 1e-6, "the rolled jog without the wrap");
}

/// A walk of the same gait 1.5 times slower (48 frames per cycle): the aligned frames
/// advance by 0, 1 or 2 modulo the cycle, never stall twice running, and follow the
/// phase t / 1.5 within two frames.
#[test]
fn a_slower_walk_advances_at_its_speed() {
    let (model, _, _, ch) = fitted();
    let slow = walk(&GaitParams { cycle_frames: 48, n_cycles: 1, ..GaitParams::walk() }).unwrap();
    let frames = model.aligned_frames(poses(&slow, &ch).view(), true).unwrap();
    assert_eq!(frames.len(), 48);
    let mut last = 1;
    for w in frames.windows(2) {
        let step = (w[1] + N - w[0]) % N;
        assert!(step <= 2 && !(step == 0 && last == 0), "{frames:?}");
        last = step;
    }
    for (t, &a) in frames.iter().enumerate() {
        let phase = t as f64 * N as f64 / 48.0;
        let d = (a as f64 - phase).rem_euclid(N as f64);
        assert!(d.min(N as f64 - d) <= 2.0, "frame {t}: aligned {a}, phase {phase:.1}");
    }
}

/// No pose, the wrong width, a non-finite pose and a model without f_2 are refused by
/// name (the latter only for the transfer: the frames need no type II motion).
#[test]
fn bad_input_is_named() {
    let (model, y1, _, _) = fitted();
    let none = Array2::<f64>::zeros((0, y1.ncols()));
    assert!(matches!(
        model.transfer_aligned(none.view(), true),
        Err(Error::TooFewFrames { what: "poses to align", .. })
    ));
    let wide = Array2::<f64>::zeros((3, y1.ncols() + 1));
    assert!(matches!(
        model.transfer_aligned(wide.view(), true),
        Err(Error::Shape { what: "type I poses", .. })
    ));
    let mut nan = y1.clone();
    nan[[2, 1]] = f64::NAN;
    assert!(matches!(
        model.aligned_frames(nan.view(), true),
        Err(Error::NonFinite { what: "type I poses", row: 2, col: 1 })
    ));
    let type1_only = quick().fit(&TrainingSet::new(y1.clone()), None).unwrap();
    assert!(matches!(type1_only.transfer_aligned(y1.view(), true), Err(Error::NotAvailable(_))));
    assert_eq!(type1_only.aligned_frames(y1.view(), true).unwrap().len(), N);
}
