//! Channel gaps (an occluded limb, some whole frames inside): observed entries
//! bit-identical, nothing of the gap's values read, the partly observed frames' fill
//! closer to the truth than a whole-frame fill of the same frames, and the predictive
//! standard deviation growing away from the observed frames.

mod common;

use idrppo::fill::{ChannelSelection, FillMethod, Filler, Gaps};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::Error;
use ndarray::{Array2, Axis};

const LEFT_ARM: [&str; 4] = ["lhumerus", "lradius", "lwrist", "lhand"];

fn generated_walk() -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = 5;
    p.noise_deg = 0.2;
    walk(&p).unwrap()
}

fn model() -> FillMethod {
    FillMethod::Model(common::quick_improved())
}

fn fill(method: FillMethod, m: &Motion, gaps: &Gaps) -> idrppo::fill::Filled {
    Filler::builder().method(method).build().unwrap().fill(m, gaps).unwrap()
}

/// Mean position error (mm) of `joints` over `frames`.
fn joint_error(a: &Motion, b: &Motion, joints: &[&str], frames: std::ops::Range<usize>) -> f64 {
    let sk = a.skeleton().unwrap();
    let idx: Vec<usize> = joints.iter().map(|j| sk.joint_index(j).unwrap()).collect();
    let pa = joint_positions_mm(a).unwrap().select(Axis(1), &idx);
    let pb = joint_positions_mm(b).unwrap().select(Axis(1), &idx);
    let sel: Vec<bool> = (0..a.n_frames()).map(|t| frames.contains(&t)).collect();
    idrppo::eval::metrics::mean_joint_error(pa.view(), pb.view(), Some(&sel)).unwrap()
}

/// The motion with every missing entry replaced by nonsense.
fn corrupted(m: &Motion, mask: &Array2<bool>) -> Motion {
    let mut data = m.data().to_owned();
    for ((t, c), v) in data.indexed_iter_mut() {
        if mask[[t, c]] {
            *v = 500.0 + 3.0 * c as f64 - t as f64;
        }
    }
    m.with_data(data).unwrap()
}

#[test]
fn an_occluded_arm_is_filled_from_the_observed_channels() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let gaps = Gaps::single(n, 80..88).unwrap().with_joints(60..110, &LEFT_ARM, &truth).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let input = corrupted(&truth, &mask);
    let filled = fill(model(), &input, &gaps);
    // observed entries to the bit, missing ones changed
    for ((t, c), v) in filled.motion.data().indexed_iter() {
        if !mask[[t, c]] {
            assert_eq!(v.to_bits(), truth.data()[[t, c]].to_bits(), "observed ({t}, {c}) changed");
        }
    }
    // the partly observed frames' arm against a whole-frame fill of the same frames
    let whole = fill(model(), &truth, &Gaps::single(n, 60..110).unwrap());
    let partial_err = joint_error(&filled.motion, &truth, &LEFT_ARM, 60..80)
        + joint_error(&filled.motion, &truth, &LEFT_ARM, 88..110);
    let whole_err = joint_error(&whole.motion, &truth, &LEFT_ARM, 60..80)
        + joint_error(&whole.motion, &truth, &LEFT_ARM, 88..110);
    assert!(partial_err < whole_err, "partial {partial_err} mm vs whole-frame {whole_err} mm");
    let spline = fill(FillMethod::Spline, &input, &gaps);
    let spline_err = joint_error(&spline.motion, &truth, &LEFT_ARM, 60..110);
    let model_err = joint_error(&filled.motion, &truth, &LEFT_ARM, 60..110);
    assert!(model_err < spline_err, "model {model_err} mm vs spline {spline_err} mm");
    // the uncertainty: 0 where observed, positive where filled
    let sd = filled.sd.expect("a model fill of channel gaps carries its sd");
    assert_eq!(sd.dim(), mask.dim());
    for ((t, c), s) in sd.indexed_iter() {
        assert!(s.is_finite() && *s >= 0.0);
        if !mask[[t, c]] {
            assert_eq!(*s, 0.0);
        }
    }
    assert!(spline.sd.is_none());
}

#[test]
fn the_sd_is_larger_in_the_middle_of_a_long_gap_than_at_its_ends() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let gaps = Gaps::single(n, 60..100).unwrap();
    // a whole-frame stretch inside a channel gap: the latent points there are placed by
    // the dynamics, away from the observed frames
    let gaps = gaps.with_joints(55..105, &LEFT_ARM, &truth).unwrap();
    let filled = fill(model(), &truth, &gaps);
    let sd = filled.sd.unwrap();
    let c = truth.channel_index("lhumerus.rx").unwrap();
    let mean_sd =
        |r: std::ops::Range<usize>| r.clone().map(|t| sd[[t, c]]).sum::<f64>() / r.len() as f64;
    let (ends, middle) = ((mean_sd(60..63) + mean_sd(97..100)) / 2.0, mean_sd(75..85));
    assert!(middle > ends, "sd in the middle {middle} vs next to observed frames {ends}");
}

#[test]
fn the_95_percent_band_holds_about_95_percent_of_the_hidden_values() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let (mut inside, mut inside_68, mut total) = (0usize, 0usize, 0usize);
    for (k, start) in [30, 70, 110].into_iter().enumerate() {
        let limb = [&LEFT_ARM[..], &["rfemur", "rtibia", "rfoot", "rtoes"][..]][k % 2];
        let frames = start..start + 30;
        let gaps = Gaps::new(n, &[]).unwrap().with_joints(frames.clone(), limb, &truth).unwrap();
        let mask = gaps.entry_mask(truth.n_channels()).unwrap();
        let filled = fill(model(), &corrupted(&truth, &mask), &gaps);
        let sd = filled.sd.unwrap();
        let rows: Vec<usize> = (0..n).filter(|t| !frames.contains(t)).collect();
        let moving = ChannelSelection::moving_on(&truth, &rows, 1e-9).unwrap();
        for ((t, c), &m) in mask.indexed_iter() {
            if m && moving.kept().contains(&c) {
                assert!(sd[[t, c]] > 0.0, "hidden entry ({t}, {c}) of a moving channel has sd 0");
                let z = (filled.motion.data()[[t, c]] - truth.data()[[t, c]]).abs() / sd[[t, c]];
                total += 1;
                inside += usize::from(z <= 1.96);
                inside_68 += usize::from(z <= 1.0);
            }
        }
    }
    let (share, share_68) = (inside as f64 / total as f64, inside_68 as f64 / total as f64);
    assert!(total > 500, "{total} filled entries");
    assert!((0.85..=0.995).contains(&share), "95 % band holds {share} of {total}");
    assert!((0.5..=0.9).contains(&share_68), "68 % band holds {share_68} of {total}");
}

#[test]
fn spline_fills_each_channel_over_its_own_frames_and_reads_no_gap_value() {
    let truth = generated_walk();
    let gaps = Gaps::new(truth.n_frames(), &[]).unwrap().with_channels(40..60, &[10, 11]).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let a = fill(FillMethod::Spline, &truth, &gaps);
    let b = fill(FillMethod::Spline, &corrupted(&truth, &mask), &gaps);
    assert_eq!(a.motion.data(), b.motion.data());
    assert_eq!(a.motion.data().column(12), truth.data().column(12));
    assert!(a.motion.data()[[50, 10]] != 500.0 + 30.0 - 50.0);
}

#[test]
fn bad_channel_gaps_are_typed_errors() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let e = Gaps::new(n, &[]).unwrap().with_joints(10..20, &["nose"], &truth).unwrap_err();
    assert!(e.to_string().contains("nose"), "{e}");
    let e = Gaps::new(n, &[]).unwrap().with_channels(0..5, &[1]).unwrap_err();
    assert!(matches!(e, Error::GapAtEdge { .. }), "{e}");
    let e = Gaps::new(n, &[]).unwrap().with_channels(5..9, &[]).unwrap_err();
    assert!(matches!(e, Error::InvalidMask(_)), "{e}");
    let gaps = Gaps::new(n, &[]).unwrap().with_channels(5..9, &[9999]).unwrap();
    let e = Filler::builder().method(FillMethod::Spline).build().unwrap().fill(&truth, &gaps);
    assert!(matches!(e, Err(Error::InvalidMask(_))), "{e:?}");
}

#[test]
fn the_limb_protocol_scores_every_method_on_generated_walks() {
    use idrppo::eval::protocol::{run_limb_occlusion, LimbOptions, Take, LIMB_METHODS};
    let take = Take { name: "generated".into(), motion: generated_walk() };
    let options = LimbOptions {
        lengths: vec![20, 100_000],
        gaps_per_length: 4,
        model: common::quick_improved(),
        ..LimbOptions::default()
    };
    let report = run_limb_occlusion(&[take], &options).unwrap();
    let (len, scores) = &report.scores[0];
    assert_eq!((*len, scores.len()), (20, 4));
    assert!(report.scores[1].1.is_empty(), "an occlusion longer than the take is left out");
    for s in scores {
        assert_eq!(s.absolute.len(), LIMB_METHODS.len());
        assert!(s.absolute.iter().chain(&s.root_relative).all(|e| e.is_finite() && *e >= 0.0));
        assert!(s.calibration[0] > 0 && s.calibration[2] <= s.calibration[0]);
        assert!(s.calibration[1] <= s.calibration[2]);
    }
    let mean = |m: usize| scores.iter().map(|s| s.absolute[m]).sum::<f64>() / 4.0;
    assert!(mean(0) < mean(3), "model {} mm vs spline {} mm", mean(0), mean(3));
    assert_eq!(mean(1), mean(0), "one take: the session row is the model's fill");
    let table = report.table().unwrap().to_string();
    assert!(table.contains("PCA intercorrelation"), "{table}");
}

#[test]
fn a_faster_capture_is_filled_at_the_working_rate_and_brought_back() {
    let mut p = GaitParams::walk();
    p.n_cycles = 4;
    p.noise_deg = 0.2;
    p.fps = 120.0;
    p.cycle_frames = 132;
    let truth = walk(&p).unwrap();
    let gaps =
        Gaps::new(truth.n_frames(), &[]).unwrap().with_joints(200..320, &LEFT_ARM, &truth).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let filled = fill(model(), &corrupted(&truth, &mask), &gaps);
    assert_eq!(filled.report.gaps[0].working_fps, 30.0);
    for ((t, c), v) in filled.motion.data().indexed_iter() {
        if !mask[[t, c]] {
            assert_eq!(v.to_bits(), truth.data()[[t, c]].to_bits(), "observed ({t}, {c}) changed");
        }
    }
    let sd = filled.sd.unwrap();
    let c = truth.channel_index("lhumerus.rx").unwrap();
    assert!((200..320).all(|t| sd[[t, c]] > 0.0 && sd[[t, c]].is_finite()));
    let spline = fill(FillMethod::Spline, &corrupted(&truth, &mask), &gaps);
    let (m, s) = (
        joint_error(&filled.motion, &truth, &LEFT_ARM, 200..320),
        joint_error(&spline.motion, &truth, &LEFT_ARM, 200..320),
    );
    assert!(m < s, "model {m} mm vs spline {s} mm");
}

#[test]
fn without_the_sd_check_the_fill_is_the_same_and_keeps_a_loo_sd() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let gaps = Gaps::new(n, &[]).unwrap().with_joints(70..100, &LEFT_ARM, &truth).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let input = corrupted(&truth, &mask);
    let run = |check: bool| {
        let filler = Filler::builder().method(model()).sd_check(check).build().unwrap();
        filler.fill(&input, &gaps).unwrap()
    };
    let (with, without) = (run(true), run(false));
    assert_eq!(with.motion.data(), without.motion.data());
    let (a, b) = (with.sd.unwrap(), without.sd.unwrap());
    let c = truth.channel_index("lhumerus.rx").unwrap();
    assert!((70..100).all(|t| b[[t, c]] > 0.0 && b[[t, c]].is_finite()));
    assert!((70..100).any(|t| a[[t, c]] != b[[t, c]]), "the check set the sd's level");
}

/// A generated walk of `cycles` cycles with its own noise seed (another recording of
/// the same performer and skeleton).
fn other_walk(cycles: usize, seed: u64) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = 0.2;
    p.seed = seed;
    p.phase = 0.3;
    walk(&p).unwrap()
}

#[test]
fn other_takes_as_training_segments_help_where_few_complete_frames_remain() {
    // a short take whose arm is hidden over most of it: the window alone has few
    // complete frames to learn the arm from
    let mut p = GaitParams::walk();
    p.n_cycles = 2;
    p.noise_deg = 0.2;
    let truth = walk(&p).unwrap();
    let n = truth.n_frames();
    let frames = 6..n - 6;
    let gaps = Gaps::new(n, &[]).unwrap().with_joints(frames.clone(), &LEFT_ARM, &truth).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let input = corrupted(&truth, &mask);
    let alone = fill(model(), &input, &gaps);
    let other = other_walk(2, 7);
    let filler = Filler::builder().method(model()).training_takes(vec![other]).build().unwrap();
    assert_eq!(filler.training_takes().len(), 1);
    let with = filler.fill(&input, &gaps).unwrap();
    for ((t, c), v) in with.motion.data().indexed_iter() {
        if !mask[[t, c]] {
            assert_eq!(v.to_bits(), truth.data()[[t, c]].to_bits(), "observed ({t}, {c}) changed");
        }
    }
    let sd = with.sd.unwrap();
    assert!(sd.iter().all(|s| s.is_finite() && *s >= 0.0));
    let c = truth.channel_index("lhumerus.rx").unwrap();
    assert!(frames.clone().all(|t| sd[[t, c]] > 0.0));
    let (a, w) = (
        joint_error(&alone.motion, &truth, &LEFT_ARM, frames.clone()),
        joint_error(&with.motion, &truth, &LEFT_ARM, frames),
    );
    assert!(w < a, "with the other take {w} mm vs alone {a} mm");
}

#[test]
fn training_takes_of_another_layout_rate_or_use_are_typed_errors() {
    let truth = generated_walk();
    let n = truth.n_frames();
    let gaps = Gaps::new(n, &[]).unwrap().with_joints(40..60, &LEFT_ARM, &truth).unwrap();
    let fill_with = |method: FillMethod, take: Motion, gaps: &Gaps| {
        Filler::builder()
            .method(method)
            .training_takes(vec![take])
            .build()
            .unwrap()
            .fill(&truth, gaps)
    };
    let fast = other_walk(2, 3).with_fps(120.0).unwrap();
    let e = fill_with(model(), fast, &gaps).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { name: "training_takes", .. }), "{e}");
    assert!(e.to_string().contains("take 0"), "{e}");
    let other = other_walk(2, 3);
    let fewer = Motion::new(
        other.data().slice(ndarray::s![.., 1..]).to_owned(),
        other.channel_names()[1..].to_vec(),
        other.fps(),
    )
    .unwrap();
    let e = fill_with(model(), fewer, &gaps).unwrap_err();
    assert!(matches!(e, Error::ChannelMismatch { .. }), "{e}");
    assert!(e.to_string().contains("index 0"), "{e}");
    let e = fill_with(FillMethod::Spline, other_walk(2, 3), &gaps).unwrap_err();
    assert!(matches!(e, Error::NotAvailable(_)), "{e}");
    let whole = Gaps::single(n, 40..60).unwrap();
    let e = fill_with(FillMethod::Linear, other_walk(2, 3), &whole).unwrap_err();
    assert!(matches!(e, Error::NotAvailable(_)), "{e}");
    assert!(e.to_string().contains("FillMethod::Model"), "the error names the fix: {e}");
}

/// A short take with the left arm hidden over most of it, its gaps, mask and input.
fn short_occluded_take() -> (Motion, Gaps, Array2<bool>, Motion) {
    let mut p = GaitParams::walk();
    p.n_cycles = 2;
    p.noise_deg = 0.2;
    let truth = walk(&p).unwrap();
    let n = truth.n_frames();
    let gaps = Gaps::new(n, &[]).unwrap().with_joints(6..n - 6, &LEFT_ARM, &truth).unwrap();
    let mask = gaps.entry_mask(truth.n_channels()).unwrap();
    let input = corrupted(&truth, &mask);
    (truth, gaps, mask, input)
}

fn fill_with_takes(input: &Motion, gaps: &Gaps, takes: Vec<Motion>) -> idrppo::Result<Motion> {
    let filler = Filler::builder().method(model()).training_takes(takes).build()?;
    Ok(filler.fill(input, gaps)?.motion)
}

fn max_diff(a: &Motion, b: &Motion) -> f64 {
    (&a.data() - &b.data()).iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

#[test]
fn a_take_shifted_by_360_and_other_hidden_values_give_the_same_fill() {
    let (truth, gaps, mask, input) = short_occluded_take();
    // the arm's rotation on a grid of 2^-10 degrees, where adding and taking off 360 is
    // exact: the fill must then not move at all
    let take = other_walk(2, 7);
    let c = take.channel_index("lhumerus.rx").unwrap();
    let mut grid = take.data().to_owned();
    grid.column_mut(c).mapv_inplace(|v| (v * 1024.0).round() / 1024.0);
    let take = take.with_data(grid).unwrap();
    let base = fill_with_takes(&input, &gaps, vec![take.clone()]).unwrap();
    // +360 on a rotation column the fill learns (the hidden arm's): the same poses
    let mut shifted = take.data().to_owned();
    shifted.column_mut(c).mapv_inplace(|v| v + 360.0);
    let shifted = fill_with_takes(&input, &gaps, vec![take.with_data(shifted).unwrap()]).unwrap();
    assert!(max_diff(&base, &shifted) < 1e-9, "{}", max_diff(&base, &shifted));
    // other values in the hidden entries: nothing of them is read
    let mut other = input.data().to_owned();
    for ((t, c), v) in other.indexed_iter_mut() {
        if mask[[t, c]] {
            *v = -200.0 + (7 * t + c) as f64 % 40.0;
        }
    }
    let other = fill_with_takes(&truth.with_data(other).unwrap(), &gaps, vec![take]).unwrap();
    assert_eq!(base.data(), other.data());
}

#[test]
fn the_filled_take_or_its_original_is_refused_as_a_training_take() {
    let (truth, gaps, _, input) = short_occluded_take();
    for takes in [vec![truth.clone()], vec![other_walk(2, 7), input.clone()]] {
        let index = takes.len() - 1;
        let e = fill_with_takes(&input, &gaps, takes).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { name: "training_takes", .. }), "{e}");
        assert!(e.to_string().contains(&format!("take {index}")), "{e}");
    }
}

#[test]
fn a_take_of_another_skeleton_or_too_short_or_too_large_is_a_typed_error() {
    use idrppo::motion::Skeleton;
    let (_, gaps, _, input) = short_occluded_take();
    let take = other_walk(2, 7);
    let sk = take.skeleton().unwrap();
    let mut joints = sk.joints().to_vec();
    joints[1].offset[0] += 10.0;
    let sk2 = Skeleton::new(sk.name(), sk.convention(), joints, sk.unit_mm()).unwrap();
    let longer = Motion::with_skeleton(take.data().to_owned(), sk2, take.fps()).unwrap();
    assert_eq!(longer.channel_names(), take.channel_names());
    let e = fill_with_takes(&input, &gaps, vec![take.clone(), longer]).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { name: "training_takes", .. }), "{e}");
    assert!(e.to_string().contains("take 1") && e.to_string().contains("skeleton"), "{e}");
    // one frame: under 2 working frames
    let one = take.with_data(take.data().slice(ndarray::s![..1, ..]).to_owned()).unwrap();
    let e = fill_with_takes(&input, &gaps, vec![one]).unwrap_err();
    assert!(matches!(e, Error::TooFewFrames { needed: 2, got: 1, .. }), "{e}");
    assert!(e.to_string().contains("index 0") && e.to_string().contains("drop it"), "{e}");
    // the window alone fits the budget, the take's frames take it over
    let budget = input.n_frames() + 5;
    let filler = |takes: Vec<Motion>| {
        Filler::builder()
            .method(model())
            .window(idrppo::fill::Window::Whole)
            .max_frames(budget)
            .training_takes(takes)
            .build()
            .unwrap()
    };
    let e = filler(vec![take]).fill(&input, &gaps).unwrap_err();
    assert!(matches!(e, Error::TooLarge { budget: b, .. } if b == budget), "{e}");
}

#[test]
fn the_limb_protocol_learns_from_the_other_take_of_a_session() {
    use idrppo::eval::protocol::{run_limb_occlusion, LimbOptions, Take};
    let takes = vec![
        Take { name: "a".into(), motion: other_walk(3, 1) },
        Take { name: "b".into(), motion: other_walk(3, 2) },
    ];
    let options = LimbOptions {
        lengths: vec![20],
        gaps_per_length: 2,
        session_frames: 100_000,
        model: common::quick_improved(),
        ..LimbOptions::default()
    };
    let report = run_limb_occlusion(&takes, &options).unwrap();
    let scores = &report.scores[0].1;
    assert_eq!(scores.len(), 2);
    for s in scores {
        let other = takes.iter().find(|t| t.name != s.take).unwrap();
        assert_eq!(s.session_frames, other.motion.n_frames(), "{}: the other take only", s.take);
        assert!(s.absolute[1].is_finite() && s.absolute[1] != s.absolute[0]);
        assert!(s.session_calibration[0] > 0);
    }
}

#[test]
fn a_length_no_protocol_take_fits_is_occluded_on_the_long_take_learning_from_the_others() {
    use idrppo::eval::protocol::{
        run_limb_occlusion_with_long_takes, LimbOptions, Take, LONG_TAKE_MARGIN,
    };
    let takes = vec![Take { name: "short".into(), motion: other_walk(3, 1) }];
    let long = vec![Take { name: "long".into(), motion: other_walk(4, 2) }];
    let n = long[0].motion.n_frames();
    // fits the long take with 1 frame observed before and 2 after, no take with the margin of 4
    let len = n - 2 * LONG_TAKE_MARGIN - 1;
    assert!(takes[0].motion.n_frames() <= len + 8);
    let options = LimbOptions {
        lengths: vec![20, len],
        gaps_per_length: 2,
        model: common::quick_improved(),
        ..LimbOptions::default()
    };
    let report = run_limb_occlusion_with_long_takes(&takes, &long, &options).unwrap();
    assert!(report.scores[0].1.iter().all(|s| s.take == "short"), "the take fits 20 frames");
    let scores = &report.scores[1].1;
    assert_eq!(scores.len(), 2, "one occlusion per limb drawn");
    for s in scores {
        assert_eq!(s.take, "long");
        assert_eq!((s.frames.start, s.frames.len()), (LONG_TAKE_MARGIN, len));
        assert_eq!(s.session_frames, takes[0].motion.n_frames(), "learns from the short take");
        assert!(s.absolute.iter().all(|e| e.is_finite() && *e >= 0.0));
        assert!(s.session_calibration[0] > 0 && s.calibration[0] > 0);
        // the short take teaches the limb the long take hides on all but 3 frames
        assert!(
            s.absolute[1] < s.absolute[0],
            "session {} vs model {}",
            s.absolute[1],
            s.absolute[0]
        );
    }
}
