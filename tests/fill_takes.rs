//! Whole-frame fills that learn from other takes ([`FillerBuilder::training_takes`]):
//! a short take whose gap leaves too little to learn the cycle is filled closer to the
//! truth with another walk of the same skeleton; the sd covers the take's own frames
//! only; the takes count against the frame budget; `auto`'s model candidates learn from
//! them in the simulated gaps too, its spline and linear candidates do not; the filled
//! take itself and the spline with takes are refused.

mod common;

use std::ops::Range;

use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, FillerBuilder, Gaps, Window};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::Error;

/// A generated walk of `cycles` cycles (33 frames each, 30 fps), its noise seeded by
/// `seed`, starting at `phase` of the cycle.
fn walk_of(cycles: usize, seed: u64, phase: f64) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = 0.2;
    p.seed = seed;
    p.phase = phase;
    walk(&p).unwrap()
}

/// The filled take: two cycles with most of one hidden (frames 14..44), so its
/// observed frames hold less than one cycle on each side of the gap.
fn short_take() -> (Motion, Range<usize>) {
    (walk_of(2, 1, 0.0), 14..44)
}

fn builder(method: FillMethod, takes: Vec<Motion>) -> FillerBuilder {
    Filler::builder().method(method).training_takes(takes)
}

fn fill_gap(m: &Motion, gap: Range<usize>, b: FillerBuilder) -> idrppo::Result<Filled> {
    b.build()?.fill(m, &Gaps::single(m.n_frames(), gap)?)
}

/// Mean joint-position error (mm) over the frames of `range` (the library's metric).
fn gap_error(a: &Motion, b: &Motion, range: Range<usize>) -> f64 {
    let (pa, pb) = (joint_positions_mm(a).unwrap(), joint_positions_mm(b).unwrap());
    let frames: Vec<bool> = (0..pa.dim().0).map(|t| range.contains(&t)).collect();
    idrppo::eval::metrics::mean_joint_error(pa.view(), pb.view(), Some(&frames)).unwrap()
}

#[test]
fn another_take_teaches_the_cycle_a_short_take_cannot() {
    let (truth, gap) = short_take();
    let model = || FillMethod::Model(common::quick_improved());
    let alone = fill_gap(&truth, gap.clone(), builder(model(), vec![])).unwrap();
    let other = walk_of(4, 7, 0.3);
    let with = fill_gap(&truth, gap.clone(), builder(model(), vec![other])).unwrap();
    for t in (0..truth.n_frames()).filter(|t| !gap.contains(t)) {
        for (a, b) in with.motion.data().row(t).iter().zip(truth.data().row(t)) {
            assert_eq!(a.to_bits(), b.to_bits(), "observed frame {t} changed");
        }
    }
    let (a, w) =
        (gap_error(&alone.motion, &truth, gap.clone()), gap_error(&with.motion, &truth, gap));
    assert!(w.is_finite() && w < 0.6 * a, "with the other take {w:.1} mm vs alone {a:.1} mm");
}

#[test]
fn a_sparse_fit_learns_from_the_takes_too() {
    use idrppo::gidrm::Approximation;
    let (truth, gap) = short_take();
    let sparse = common::quick_improved()
        .with_approximation(Approximation::Sparse { inducing: 40 })
        .unwrap();
    let b = builder(FillMethod::Model(sparse), vec![walk_of(4, 7, 0.3)]).max_frames(100);
    // 66 frames of the take and 132 of the other: over the dense budget of 100,
    // within the sparse one (N M <= B^2)
    let with = fill_gap(&truth, gap.clone(), b).unwrap();
    let alone =
        fill_gap(&truth, gap.clone(), builder(FillMethod::Model(common::quick_improved()), vec![]))
            .unwrap();
    let (a, w) =
        (gap_error(&alone.motion, &truth, gap.clone()), gap_error(&with.motion, &truth, gap));
    assert!(
        w.is_finite() && w < a,
        "sparse with the other take {w:.1} mm vs dense alone {a:.1} mm"
    );
    assert!(with.sd.unwrap().iter().all(|v| v.is_finite()));
}

#[test]
fn the_sd_covers_the_filled_takes_frames_only() {
    let (truth, gap) = short_take();
    let other = walk_of(4, 7, 0.3);
    let filled = fill_gap(
        &truth,
        gap.clone(),
        builder(FillMethod::Model(common::quick_improved()), vec![other]),
    )
    .unwrap();
    let sd = filled.sd.expect("a model fill carries its sd");
    assert_eq!(sd.dim(), truth.data().dim(), "one sd per entry of the filled take");
    let kept = filled.report.channels.kept().to_vec();
    for t in 0..truth.n_frames() {
        for c in 0..truth.n_channels() {
            let v = sd[[t, c]];
            assert!(v.is_finite() && v >= 0.0, "sd ({t}, {c}) = {v}");
            if gap.contains(&t) && kept.contains(&c) {
                // the takes' rows are all observed (sd 0): read in place of the gap's
                // rows they would show as 0 here
                assert!(v > 0.0, "the gap's sd ({t}, {c}) is 0");
            } else {
                assert_eq!(v, 0.0, "sd ({t}, {c}) outside the gap's filled entries");
            }
        }
    }
}

#[test]
fn the_takes_count_against_the_frame_budget() {
    let (truth, gap) = short_take();
    let other = walk_of(4, 7, 0.3);
    let n = truth.n_frames();
    let budget = n + 5;
    let methods = [
        FillMethod::Model(common::quick_improved()),
        FillMethod::Auto(AutoFill::builder().model(common::quick_improved()).build().unwrap()),
    ];
    for method in methods {
        let b = builder(method, vec![other.clone()]).window(Window::Whole).max_frames(budget);
        match fill_gap(&truth, gap.clone(), b) {
            Err(Error::TooLarge { frames, budget: b, .. }) => {
                assert_eq!(b, budget);
                assert_eq!(frames, n + other.n_frames(), "the window's and the take's frames");
            }
            other => panic!("expected TooLarge, got {other:?}"),
        }
    }
}

#[test]
fn auto_validates_its_model_candidates_with_the_takes_and_not_its_interpolations() {
    // room for simulated gaps of the real gap's length beside it
    let (truth, gap) = (walk_of(3, 1, 0.0), 40..55);
    let auto = || {
        FillMethod::Auto(
            AutoFill::builder().model(common::quick_improved()).seed(3).build().unwrap(),
        )
    };
    let alone = fill_gap(&truth, gap.clone(), builder(auto(), vec![])).unwrap();
    let with = fill_gap(&truth, gap.clone(), builder(auto(), vec![walk_of(4, 7, 0.3)])).unwrap();
    let (a, w) = (&alone.report.gaps[0], &with.report.gaps[0]);
    let (a, w) = (a.auto.as_ref().unwrap(), w.auto.as_ref().unwrap());
    assert_eq!(a.simulated, w.simulated, "the simulated gaps are placed in the filled take");
    assert!(!w.simulated.is_empty());
    for s in &w.simulated {
        assert!(s.end <= truth.n_frames() && (s.end < gap.start || s.start > gap.end), "{s:?}");
    }
    let (ea, ew) = (a.errors.unwrap(), w.errors.unwrap());
    assert_eq!(ea.spline.to_bits(), ew.spline.to_bits(), "the spline learns nothing from takes");
    assert_eq!(ea.linear.to_bits(), ew.linear.to_bits(), "nor does linear interpolation");
    assert_ne!(ea.model, ew.model, "the simulated gaps' model fits ignored the take");
    assert!(with.motion.data().iter().all(|v| v.is_finite()));
}

#[test]
fn the_filled_take_itself_and_interpolation_with_takes_are_refused() {
    let (truth, gap) = short_take();
    let methods = [
        FillMethod::Model(common::quick_improved()),
        FillMethod::Auto(AutoFill::builder().model(common::quick_improved()).build().unwrap()),
    ];
    for method in methods {
        let e = fill_gap(&truth, gap.clone(), builder(method, vec![truth.clone()])).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { name: "training_takes", .. }), "{e}");
        assert!(e.to_string().contains("take 0"), "{e}");
    }
    for method in [FillMethod::Spline, FillMethod::Linear] {
        let e =
            fill_gap(&truth, gap.clone(), builder(method, vec![walk_of(4, 7, 0.3)])).unwrap_err();
        assert!(matches!(e, Error::NotAvailable(_)), "{e}");
        assert!(e.to_string().contains("FillMethod::Model"), "the error names the fix: {e}");
    }
}

#[test]
fn the_gap_fill_protocol_learns_from_the_other_take_and_equals_the_plain_row_alone() {
    use idrppo::eval::protocol::{run_gapfill, GapMethod, GapfillOptions, Take};
    let take = |name: &str, seed: u64, phase: f64| Take {
        name: name.into(),
        motion: walk_of(2, seed, phase),
    };
    let options = GapfillOptions {
        lengths: vec![20],
        gaps_per_length: 2,
        methods: vec![GapMethod::Improved, GapMethod::ImprovedTakes],
        ..GapfillOptions::default()
    };
    let absolute = |takes: &[Take]| {
        let r = run_gapfill(takes, &options, &mut |_| {}).unwrap();
        assert!(r.failures.is_empty(), "{:?}", r.failures);
        let of = |m: usize| r.scores_of(20, m).iter().map(|s| s.absolute_mm).collect::<Vec<_>>();
        (of(0), of(1))
    };
    // two takes: each gap's session fill learns from the other take
    let (plain, session) = absolute(&[take("a", 1, 0.0), take("b", 7, 0.3)]);
    assert_eq!(plain.len(), 2);
    assert!(plain.iter().zip(&session).all(|(p, s)| p != s), "{plain:?} {session:?}");
    // one take (subject 16): nothing else to learn from, the session row is the plain row
    let (plain, session) = absolute(&[take("a", 1, 0.0)]);
    assert_eq!(plain, session);
}
