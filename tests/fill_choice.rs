//! Several fits per gap (`IdrppoBuilder::restarts`, `AutoFillBuilder::final_restarts`)
//! and the end mismatch (`fill::end_mismatch`): one start is today's fit; n starts keep
//! the lowest objective among the starts fitted one by one; a perturbed start
//! reproduces; the end mismatch ranks a fill that jumps at the gap's ends above one that
//! joins the observed frames.

mod common;

use std::ops::Range;

use idrppo::fill::{end_mismatch, AutoFill, FillMethod, Filled, Filler, Gaps};
use idrppo::idrppo::IdrppoBuilder;
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::{Error, Idrppo, Iterations};

fn take() -> (Motion, Range<usize>) {
    let mut p = GaitParams::walk();
    p.n_cycles = 3;
    p.noise_deg = 0.2;
    p.seed = 3;
    (walk(&p).unwrap(), 40..52)
}

/// `Idrppo::improved()` with the fill tests' short schedule.
fn quick() -> IdrppoBuilder {
    Idrppo::improved().latent_learning(Iterations::new(10, 10)).refit(Iterations::new(5, 10))
}

fn fill(config: Idrppo) -> Filled {
    let (m, gap) = take();
    let f = Filler::builder().method(FillMethod::Model(config)).build().unwrap();
    f.fill(&m, &Gaps::single(m.n_frames(), gap).unwrap()).unwrap()
}

fn objective(f: &Filled) -> f64 {
    f.report.gaps[0].objective.unwrap()
}

#[test]
fn one_start_is_the_single_fit_and_the_default() {
    assert_eq!(quick().build().unwrap(), quick().restarts(1).first_restart(0).build().unwrap());
    assert_eq!(Idrppo::builder().build().unwrap().restarts(), 1);
    let a = fill(quick().build().unwrap());
    let b = fill(quick().restarts(1).first_restart(0).build().unwrap());
    common::assert_exact(&a.motion, &b.motion);
}

#[test]
fn n_starts_keep_the_lowest_objective_of_the_starts_alone() {
    let alone: Vec<Filled> =
        (0..3).map(|k| fill(quick().restarts(1).first_restart(k).build().unwrap())).collect();
    let objectives: Vec<f64> = alone.iter().map(objective).collect();
    // the perturbed starts are other fits
    assert!(objectives[1] != objectives[0] && objectives[2] != objectives[0], "{objectives:?}");
    let best = (0..3).min_by(|&a, &b| objectives[a].total_cmp(&objectives[b])).unwrap();
    let chosen = fill(quick().restarts(3).build().unwrap());
    assert_eq!(objective(&chosen).to_bits(), objectives[best].to_bits(), "{objectives:?}");
    common::assert_exact(&chosen.motion, &alone[best].motion);
}

#[test]
fn a_seeded_start_reproduces() {
    let a = fill(quick().first_restart(2).build().unwrap());
    let b = fill(quick().first_restart(2).build().unwrap());
    common::assert_exact(&a.motion, &b.motion);
    assert_eq!(objective(&a).to_bits(), objective(&b).to_bits());
}

#[test]
fn restarts_out_of_range_are_refused_by_name() {
    for n in [0, 17] {
        match quick().restarts(n).build() {
            Err(Error::InvalidParameter { name: "restarts", .. }) => {}
            other => panic!("restarts {n}: expected InvalidParameter, got {other:?}"),
        }
        assert!(matches!(
            AutoFill::builder().final_restarts(n).build(),
            Err(Error::InvalidParameter { name: "final_restarts", .. })
        ));
    }
    assert!(matches!(
        quick().first_restart(usize::MAX).build(),
        Err(Error::InvalidParameter { name: "first_restart", .. })
    ));
    assert_eq!(AutoFill::default().final_restarts(), 1);
    assert_eq!(AutoFill::builder().final_restarts(3).build().unwrap().final_restarts(), 3);
    // the simulations keep the model's own starts
    assert_eq!(AutoFill::builder().final_restarts(3).build().unwrap().model().restarts(), 1);
}

#[cfg(feature = "serde")]
#[test]
fn parameters_saved_before_the_restarts_load_with_one_start() {
    let config = quick().restarts(3).first_restart(2).build().unwrap();
    let mut json: serde_json::Value = serde_json::to_value(&config).unwrap();
    let fields = json.as_object_mut().unwrap();
    assert!(fields.remove("restarts").is_some() && fields.remove("first_restart").is_some());
    let old: Idrppo = serde_json::from_value(json).unwrap();
    assert_eq!((old.restarts(), old.first_restart()), (1, 0));
    assert_eq!(old, quick().build().unwrap());
}

#[test]
fn the_end_mismatch_ranks_a_jumping_fill_above_a_smooth_one() {
    let (truth, gap) = take();
    let smooth = end_mismatch(&truth, &gap).unwrap();
    // the same frames moved as a block by 3 cm along the walk: a jump at both ends
    let mut data = truth.data().to_owned();
    let names = truth.channel_names();
    let tx = names
        .iter()
        .position(|c| {
            c.to_ascii_lowercase().starts_with("root") && c.to_ascii_lowercase().ends_with("tx")
        })
        .unwrap();
    for t in gap.clone() {
        data[[t, tx]] += 3.0;
    }
    let jumped = end_mismatch(&truth.with_data(data).unwrap(), &gap).unwrap();
    assert!(smooth < 1.0 && jumped > 3.0 * smooth, "smooth {smooth}, jumped {jumped}");
    for bad in [0..0, 0..truth.n_frames(), 40..500] {
        assert!(matches!(
            end_mismatch(&truth, &bad),
            Err(Error::InvalidParameter { name: "gap", .. })
        ));
    }
}
