//! The auto fill method: its decision on generated walks (short gaps to the spline or
//! the blend, long gaps in a periodic walk to the model), its error never far above the
//! worse of spline and model, observed frames bit-identical, no truth read, the fallback,
//! determinism.

mod common;

use std::ops::Range;

use idrppo::fill::{
    AutoFill, CandidateErrors, FillMethod, Filled, Filler, Gaps, MethodUsed, Window,
};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::{Error, Idrppo};

/// A generated walk of `cycles` cycles (33 frames each, 30 fps) with white noise of
/// `noise_deg` on the moving rotations.
fn noisy_walk(cycles: usize, noise_deg: f64) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = noise_deg;
    p.seed = 7;
    walk(&p).unwrap()
}

fn auto(seed: u64) -> FillMethod {
    FillMethod::Auto(
        AutoFill::builder().model(common::quick_improved()).seed(seed).build().unwrap(),
    )
}

fn fill(m: &Motion, method: FillMethod, gap: Range<usize>) -> Filled {
    let gaps = Gaps::single(m.n_frames(), gap).unwrap();
    Filler::builder().method(method).build().unwrap().fill(m, &gaps).unwrap()
}

/// Mean joint-position error (mm) over the frames of `range` (the library's metric).
fn gap_error(a: &Motion, b: &Motion, range: Range<usize>) -> f64 {
    let (pa, pb) = (joint_positions_mm(a).unwrap(), joint_positions_mm(b).unwrap());
    let frames: Vec<bool> = (0..pa.dim().0).map(|t| range.contains(&t)).collect();
    idrppo::eval::metrics::mean_joint_error(pa.view(), pb.view(), Some(&frames)).unwrap()
}

/// The simulated gaps have the real gap's length, lie in the window in observed frames
/// with observed frames either side, and never overlap the real gap.
fn check_simulated(out: &Filled, gap: &Range<usize>, expected: usize) {
    let r = &out.report.gaps[0];
    let a = r.auto.as_ref().expect("auto report");
    assert_eq!(a.simulated.len(), expected, "{a:?}");
    for s in &a.simulated {
        assert_eq!(s.len(), gap.len());
        assert!(s.start > r.window.start && s.end < r.window.end, "{s:?} in {:?}", r.window);
        assert!(s.end < gap.start || s.start > gap.end, "{s:?} touches the real gap {gap:?}");
    }
    let e = a.errors.expect("measured errors");
    let all = [e.linear, e.spline, e.model, e.model_ends, e.blend];
    assert!(all.iter().all(|v| v.is_finite() && *v >= 0.0), "{e:?}");
    assert!(!a.fallback);
    // The means are the means of the per-simulation errors that the report keeps.
    assert_eq!(a.per_simulation.len(), a.simulated.len());
    let n = a.per_simulation.len() as f64;
    let spline: f64 = a.per_simulation.iter().map(|p| p.spline).sum::<f64>() / n;
    let model: f64 = a.per_simulation.iter().map(|p| p.model).sum::<f64>() / n;
    assert!((spline - e.spline).abs() < 1e-9 && (model - e.model).abs() < 1e-9, "{a:?}");
}

/// The candidates simplest first (the tie rule's order) with their measured errors.
fn ordered(e: &CandidateErrors) -> [(MethodUsed, f64); 5] {
    [
        (MethodUsed::Linear, e.linear),
        (MethodUsed::Spline, e.spline),
        (MethodUsed::Blend, e.blend),
        (MethodUsed::Model, e.model),
        (MethodUsed::ModelMatchedEnds, e.model_ends),
    ]
}

/// The decision's invariant: the chosen candidate is the best measured or a simpler one,
/// and every candidate simpler than the chosen one measured worse than the best.
fn check_choice(method: MethodUsed, e: &CandidateErrors) {
    let o = ordered(e);
    let k = o.iter().position(|c| c.0 == method).expect("a candidate");
    let best = o.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    let b = o.iter().position(|c| c.1 == best).unwrap();
    assert!(k <= b, "a more complex candidate than the best: {method:?} {e:?}");
    assert!(o[..k].iter().all(|c| c.1 > best), "{method:?} {e:?}");
}

#[test]
fn a_short_gap_goes_to_the_spline_or_the_blend() {
    // Three frames; on this exactly periodic walk the model is strong from four frames
    // up, but at three the spline and the blend (mostly spline there) still measure
    // better.
    let m = noisy_walk(6, 0.05);
    let gap = 60..63;
    let out = fill(&m, auto(1), gap.clone());
    // A short gap: six simulated gaps (one per round and model fit).
    check_simulated(&out, &gap, 6);
    let r = &out.report.gaps[0];
    assert!(matches!(r.method, MethodUsed::Spline | MethodUsed::Blend), "{r:?}");
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    assert!(e.spline.min(e.blend) < e.model, "the spline should measure better: {e:?}");
    check_choice(r.method, &e);
    // With stronger noise the interpolating spline overshoots between noisy frames and
    // the (smoothing) model measures better, which is then what auto picks.
    let out = fill(&noisy_walk(6, 0.5), auto(1), 100..104);
    let r = &out.report.gaps[0];
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    check_choice(r.method, &e);
    // With a huge tolerance the simplest candidate (linear) always wins; a four-frame gap
    // is short, so its tolerance is the short-gap one.
    let lax =
        AutoFill::builder().model(common::quick_improved()).seed(1).short_gap_tie_tolerance(1e9);
    let lax = lax.build().unwrap();
    let out = fill(&noisy_walk(6, 0.5), FillMethod::Auto(lax), 100..104);
    assert_eq!(out.report.gaps[0].method, MethodUsed::Linear);
}

#[test]
fn on_motion_linear_in_time_the_tie_goes_to_linear_interpolation() {
    // Every channel a ramp in time: linear interpolation and the spline are both exact,
    // and the simpler one is taken.
    let w = noisy_walk(4, 0.0);
    let (n, c) = w.data().dim();
    let data = ndarray::Array2::from_shape_fn((n, c), |(t, j)| 0.01 * (j as f64 + 1.0) * t as f64);
    let m = w.with_data(data).unwrap();
    let out = fill(&m, auto(4), 50..58);
    let r = &out.report.gaps[0];
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    assert!(e.linear < 1e-6 && e.spline < 1e-6, "{e:?}");
    assert_eq!(r.method, MethodUsed::Linear, "{e:?}");
    assert!(gap_error(&out.motion, &m, 50..58) < 1e-6);
}

#[test]
fn a_long_gap_in_a_periodic_walk_goes_to_the_model() {
    let m = noisy_walk(8, 0.5);
    let gap = 110..150; // 40 frames, more than a 33-frame cycle
    let out = fill(&m, auto(1), gap.clone());
    check_simulated(&out, &gap, 3);
    let r = &out.report.gaps[0];
    assert!(
        matches!(r.method, MethodUsed::Model | MethodUsed::Blend | MethodUsed::ModelMatchedEnds),
        "{r:?}"
    );
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    assert!(e.model < 0.5 * e.spline.min(e.linear), "the model should measure far better: {e:?}");
    check_choice(r.method, &e);
    assert!(r.iterations > 0 && r.objective.is_some());
    assert!(out.report.root_path.is_some());
    // The real gap: auto at least as good as the spline there.
    let spline = fill(&m, FillMethod::Spline, gap.clone());
    assert!(gap_error(&out.motion, &m, gap.clone()) < gap_error(&spline.motion, &m, gap));
}

/// The same motion with the gap's values replaced by nonsense.
fn corrupted(motion: &Motion, gap: &Range<usize>) -> Motion {
    let mut data = motion.data().to_owned();
    for t in gap.clone() {
        for c in 0..data.ncols() {
            data[[t, c]] = 1000.0 + 37.0 * c as f64 - 11.0 * t as f64;
        }
    }
    motion.with_data(data).unwrap()
}

#[test]
fn auto_is_near_the_better_candidate_keeps_observed_frames_and_is_seeded() {
    let m = noisy_walk(6, 0.5);
    let gap = 95..110;
    let out = fill(&m, auto(3), gap.clone());
    let e_auto = gap_error(&out.motion, &m, gap.clone());
    let spline = fill(&m, FillMethod::Spline, gap.clone());
    let model = fill(&m, FillMethod::Model(common::quick_improved()), gap.clone());
    let (e_s, e_m) =
        (gap_error(&spline.motion, &m, gap.clone()), gap_error(&model.motion, &m, gap.clone()));
    // Near the better of the two on the real gap (the choice is made on simulated gaps,
    // so it can miss by a little), and clearly below the worse.
    assert!(
        e_auto <= 1.1 * e_s.min(e_m) + 0.5 && e_auto < e_s.max(e_m),
        "auto {e_auto:.1}, spline {e_s:.1}, model {e_m:.1}"
    );
    // What was chosen is what fills the gap: the spline's or the model's own fill.
    let linear = fill(&m, FillMethod::Linear, gap.clone());
    let chosen = match out.report.gaps[0].method {
        MethodUsed::Linear => Some(&linear),
        MethodUsed::Spline => Some(&spline),
        MethodUsed::Model => Some(&model),
        _ => None,
    };
    if let Some(c) = chosen {
        let d = (&c.motion.data() - &out.motion.data()).mapv(f64::abs);
        assert!(d.iter().all(|&v| v < 1e-9), "differs from the chosen method by {}", d.sum());
    }
    // Observed frames bit-identical, the gap's truth never read, same seed same output.
    for t in (0..m.n_frames()).filter(|t| !gap.contains(t)) {
        assert!(m.data().row(t) == out.motion.data().row(t), "observed frame {t} changed");
    }
    let again = fill(&corrupted(&m, &gap), auto(3), gap.clone());
    assert!(again.motion.data() == out.motion.data(), "truth leaked or not deterministic");
    let (a, b) = (&again.report.gaps[0], &out.report.gaps[0]);
    assert_eq!(
        (a.method, &a.auto.as_ref().unwrap().simulated),
        (b.method, &b.auto.as_ref().unwrap().simulated)
    );
    assert_eq!(a.auto.as_ref().unwrap().errors, b.auto.as_ref().unwrap().errors);
}

#[test]
fn with_no_room_to_simulate_long_gaps_go_to_the_fallback_and_short_ones_to_the_spline() {
    let m = noisy_walk(3, 0.5);
    let gaps = Gaps::new(m.n_frames(), &[20..25, 60..80]).unwrap();
    let with = |fallback: Option<MethodUsed>| {
        let mut b = AutoFill::builder().model(common::quick_improved()).seed(1);
        if let Some(f) = fallback {
            b = b.long_gap_fallback(f);
        }
        let method = FillMethod::Auto(b.build().unwrap());
        let f = Filler::builder().method(method).window(Window::Frames(10)).build().unwrap();
        f.fill(&m, &gaps).unwrap()
    };
    let out = with(None);
    let r = &out.report.gaps;
    assert_eq!((r[0].method, r[1].method), (MethodUsed::Spline, MethodUsed::Blend), "{r:?}");
    for g in r {
        let a = g.auto.as_ref().unwrap();
        assert!(a.fallback && a.errors.is_none() && a.simulated.is_empty(), "{a:?}");
        assert!(a.per_simulation.is_empty());
    }
    // The other fallbacks are what they say: the model alone, and the mean of the model
    // and linear interpolation (halfway between the two fills at every entry of the pose;
    // the root's path is the filler's own).
    let model = with(Some(MethodUsed::Model));
    assert_eq!(model.report.gaps[1].method, MethodUsed::Model);
    let mean = with(Some(MethodUsed::ModelLinearMean));
    assert_eq!(mean.report.gaps[1].method, MethodUsed::ModelLinearMean);
    let linear = Filler::builder().method(FillMethod::Linear).build().unwrap();
    let linear = linear.fill(&m, &gaps).unwrap();
    let (dm, dl, dh) = (model.motion.data(), linear.motion.data(), mean.motion.data());
    let pose: Vec<usize> = (0..dh.ncols())
        .filter(|&c| !m.channel_names()[c].to_ascii_lowercase().starts_with("root"))
        .collect();
    let off = (60..80)
        .flat_map(|t| pose.iter().map(move |&c| (t, c)))
        .map(|(t, c)| (dh[[t, c]] - 0.5 * (dm[[t, c]] + dl[[t, c]])).abs())
        .fold(0.0, f64::max);
    assert!(off < 1e-9, "the mean is off by {off}");
    assert!((&model.motion.data() - &out.motion.data()).iter().any(|v| v.abs() > 1e-6));
    let spline = Filler::builder().method(FillMethod::Spline).build().unwrap().fill(&m, &gaps);
    let spline = spline.unwrap();
    assert!(
        (20..25).all(|t| spline.motion.data().row(t) == out.motion.data().row(t)),
        "the short gap is the spline's"
    );
}

#[test]
fn auto_settings_are_checked() {
    assert!(matches!(
        AutoFill::builder().simulations(0).build(),
        Err(Error::InvalidParameter { name: "simulations", .. })
    ));
    assert!(AutoFill::builder().blend_seconds(0.0).build().is_err());
    assert!(AutoFill::builder().long_gap_seconds(f64::NAN).build().is_err());
    assert!(AutoFill::builder().tie_tolerance(-0.1).build().is_err());
    assert!(AutoFill::builder().short_gap_seconds(f64::INFINITY).build().is_err());
    assert!(AutoFill::builder().short_gap_simulations(0).build().is_err());
    assert!(matches!(
        AutoFill::builder().short_gap_tie_tolerance(f64::NAN).build(),
        Err(Error::InvalidParameter { name: "short_gap_tie_tolerance", .. })
    ));
    let d = AutoFill::default();
    assert_eq!((d.long_gap_fallback(), d.short_gap_tie_tolerance()), (MethodUsed::Blend, 0.1));
    let a = AutoFill::builder().simulations(5).seed(9).tie_tolerance(0.1).build().unwrap();
    assert_eq!((a.simulations(), a.seed(), a.tie_tolerance()), (5, 9, 0.1));
    assert_eq!(AutoFill::default().short_gap_simulations(), 6);
    assert_eq!(
        a.model(),
        &Idrppo::improved().bridge_candidates(Idrppo::LANDING_BRIDGES).build().unwrap()
    );
}

#[test]
fn without_a_skeleton_channels_are_scored_and_the_report_round_trips() {
    let w = noisy_walk(6, 0.5);
    let m = Motion::new(w.data().to_owned(), w.channel_names().to_vec(), 30.0).unwrap();
    let out = fill(&m, auto(2), 80..120);
    let r = &out.report.gaps[0];
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    assert_eq!(e.metric, idrppo::fill::AutoMetric::ScaledChannels);
    assert!(e.model < e.spline, "a 40-frame gap of a periodic walk: {e:?}");
    assert_ne!(r.method, MethodUsed::Spline);
    #[cfg(feature = "serde")]
    {
        let json = serde_json::to_string(&out.report).unwrap();
        let back: idrppo::fill::FillReport = serde_json::from_str(&json).unwrap();
        assert_eq!(back, out.report);
        // An auto report written before the sd's calibration fields existed reads as
        // having none.
        let mut old: serde_json::Value = serde_json::from_str(&json).unwrap();
        let auto = old["gaps"][0]["auto"].as_object_mut().unwrap();
        assert!(auto.remove("sd_calibration").is_some() && auto.remove("sd_scale").is_some());
        let back: idrppo::fill::FillReport = serde_json::from_value(old).unwrap();
        let a = back.gaps[0].auto.as_ref().unwrap();
        assert!(a.sd_calibration.is_empty() && a.sd_scale.is_none(), "{a:?}");
        // A report written before the auto field existed still reads.
        let spline = fill(&m, FillMethod::Spline, 80..120).report;
        let json = serde_json::to_string(&spline).unwrap();
        assert!(json.contains(",\"auto\":null"));
        let old = json.replace(",\"auto\":null", "");
        let back: idrppo::fill::FillReport = serde_json::from_str(&old).unwrap();
        assert_eq!(back, spline);
    }
}

#[test]
fn the_short_gap_tolerance_applies_to_short_gaps_only() {
    // One fit, two gaps: four frames (short) and forty (long) in a periodic walk. A huge
    // tolerance for short gaps sends the short one to the simplest candidate (linear)
    // and leaves the long one to the default rule, which takes a model candidate there.
    let m = noisy_walk(8, 0.5);
    let gaps = Gaps::new(m.n_frames(), &[40..44, 150..190]).unwrap();
    let a =
        AutoFill::builder().model(common::quick_improved()).seed(1).short_gap_tie_tolerance(1e9);
    let f = Filler::builder().method(FillMethod::Auto(a.build().unwrap())).build().unwrap();
    let out = f.fill(&m, &gaps).unwrap();
    let r = &out.report.gaps;
    assert_eq!(r[0].method, MethodUsed::Linear, "{:?}", r[0]);
    let e = r[1].auto.as_ref().unwrap().errors.expect("the long gap is validated");
    assert!(
        matches!(r[1].method, MethodUsed::Model | MethodUsed::Blend | MethodUsed::ModelMatchedEnds),
        "{:?}",
        r[1]
    );
    check_choice(r[1].method, &e);
}

/// Auto's model candidate is the plain model fill of the same gap: with no room to
/// simulate and the model as the long-gap fallback, auto's output equals
/// `FillMethod::Model` of the same config bit for bit, at the input rate and decimated
/// to the working rate, the root's path included.
#[test]
fn the_model_candidate_is_the_plain_model_fill_bit_for_bit() {
    let mut p = GaitParams::walk();
    p.n_cycles = 2;
    p.noise_deg = 0.5;
    p.seed = 11;
    let at30 = walk(&p).unwrap();
    p.fps = 120.0;
    p.cycle_frames = 132;
    let at120 = walk(&p).unwrap();
    for (m, gap) in [(&at30, 18..48), (&at120, 72..192)] {
        let a = AutoFill::builder()
            .model(common::quick_improved())
            .long_gap_fallback(MethodUsed::Model);
        let auto = fill(m, FillMethod::Auto(a.build().unwrap()), gap.clone());
        let r = &auto.report.gaps[0];
        assert_eq!(r.method, MethodUsed::Model, "{r:?}");
        assert!(r.auto.as_ref().is_some_and(|a| a.fallback), "{r:?}");
        let plain = fill(m, FillMethod::Model(common::quick_improved()), gap.clone());
        assert_eq!(plain.report.gaps[0].working_fps, r.working_fps);
        assert_eq!(auto.motion.data(), plain.motion.data(), "{} fps, gap {gap:?}", m.fps());
    }
}

/// Observed frames from `s` to the window's edge or the real gap on each side, the
/// shorter first (`AutoFillBuilder::match_context`'s measure, uncapped).
fn context(window: &Range<usize>, gap: &Range<usize>, s: &Range<usize>) -> [usize; 2] {
    let left = if gap.end <= s.start { gap.end } else { window.start };
    let right = if gap.start >= s.end { gap.start } else { window.end };
    let (a, b) = (s.start - left, right - s.end);
    [a.min(b), a.max(b)]
}

#[test]
fn simulated_gaps_keep_the_real_gaps_observed_context() {
    // Four cycles (132 frames, one window) and a 15-frame gap: each simulated gap keeps
    // at least the 7-frame margin (half its length) from the window's edges and the
    // real gap; placed to match the real gap's context, counted up to 15 frames a side.
    let m = noisy_walk(4, 0.5);
    assert!(!AutoFill::default().match_context(), "off by default (docs/results.md 1.11)");
    let placed = |gap: Range<usize>, on: bool| {
        let b = AutoFill::builder().model(common::quick_improved()).seed(5).match_context(on);
        let out = fill(&m, FillMethod::Auto(b.build().unwrap()), gap.clone());
        check_simulated(&out, &gap, 3);
        let r = &out.report.gaps[0];
        let sims = r.auto.as_ref().unwrap().simulated.clone();
        let ctx: Vec<[usize; 2]> = sims.iter().map(|s| context(&r.window, &gap, s)).collect();
        (sims, ctx)
    };
    // In the middle (58 and 59 observed frames beside it) the real gap has 15 frames or
    // more on each side, and so has every simulated gap (there is room on both sides);
    // no two are at the same place.
    let (sims, ctx) = placed(58..73, true);
    assert!(ctx.iter().all(|c| c[0] >= 15), "{sims:?}: {ctx:?}");
    assert!((1..sims.len()).all(|i| !sims[..i].contains(&sims[i])), "{sims:?}");
    // Near the take's start (5 frames before it): the simulated gaps keep one short side
    // too, as short as the margin allows (7: two positions, beside the real gap and at
    // the window's end; the third takes 8, since a position is never used twice), and 15
    // or more on the other.
    let (sims, ctx) = placed(5..20, true);
    assert!(ctx.iter().all(|c| (7..=8).contains(&c[0]) && c[1] >= 15), "{sims:?}: {ctx:?}");
    assert_eq!(ctx.iter().filter(|c| c[0] == 7).count(), 2, "{sims:?}: {ctx:?}");
    // Spread over the window instead (the earlier placement), the middle gap's
    // simulations are drawn from each third of the free positions, the first from the
    // third nearest the window's start: that share's starts are 7..=26.
    let (sims, _) = placed(58..73, false);
    assert!(sims[0].start < 27, "{sims:?}");
}

/// The model's error on each simulated gap of `out`'s first gap, refitted outside auto:
/// `FillMethod::Model` of `config` on the window's frames with the real gap and that
/// simulated gap hidden (what a validation fit is), scored on the simulated gap.
fn refitted_model_errors(
    m: &Motion,
    out: &Filled,
    gap: &Range<usize>,
    config: &Idrppo,
) -> Vec<f64> {
    let r = &out.report.gaps[0];
    let w = r.window.clone();
    let slice = m.frames(w.start, w.end).unwrap();
    let rel = |g: &Range<usize>| g.start - w.start..g.end - w.start;
    let sims = &r.auto.as_ref().unwrap().simulated;
    let model = FillMethod::Model(config.clone());
    let f = Filler::builder().method(model).window(Window::Whole).build().unwrap();
    sims.iter()
        .map(|s| {
            let gaps = Gaps::new(slice.n_frames(), &[rel(gap), rel(s)]).unwrap();
            gap_error(&f.fill(&slice, &gaps).unwrap().motion, &slice, rel(s))
        })
        .collect()
}

#[test]
fn validation_restarts_fit_every_simulated_gap_as_the_real_gap_is_fitted() {
    // The long gap of a periodic walk: auto's measured model error on each simulated gap
    // is the error of a model fit of that gap from the same starts, the lowest objective
    // kept; with one start (the default) the single-start fit's, which ends in another
    // optimum on at least one of them (else this test could not tell the two apart).
    let m = noisy_walk(8, 0.5);
    let gap = 110..150;
    assert_eq!(AutoFill::default().validation_restarts(), 1, "one start by default");
    let quick = |n: usize| {
        Idrppo::improved()
            .latent_learning(idrppo::Iterations::new(10, 10))
            .refit(idrppo::Iterations::new(5, 10))
            .restarts(n)
            .build()
            .unwrap()
    };
    assert_eq!(quick(1), common::quick_improved());
    let with = |n: Option<usize>| {
        let mut b = AutoFill::builder().model(quick(1)).seed(1).final_restarts(3);
        if let Some(n) = n {
            b = b.validation_restarts(n);
        }
        let a = b.build().unwrap();
        assert_eq!((a.validation_restarts(), a.final_restarts()), (n.unwrap_or(1), 3));
        fill(&m, FillMethod::Auto(a), gap.clone())
    };
    let (one, three) = (with(None), with(Some(3)));
    let measured = |f: &Filled| -> Vec<f64> {
        f.report.gaps[0].auto.as_ref().unwrap().per_simulation.iter().map(|p| p.model).collect()
    };
    let (m1, m3) = (measured(&one), measured(&three));
    // The same positions (the seed), three simulated gaps each.
    let sims = |f: &Filled| f.report.gaps[0].auto.as_ref().unwrap().simulated.clone();
    assert_eq!(sims(&one), sims(&three));
    check_simulated(&three, &gap, 3);
    for (measured, n) in [(&m1, 1), (&m3, 3)] {
        let refit = refitted_model_errors(&m, if n == 1 { &one } else { &three }, &gap, &quick(n));
        for (a, b) in measured.iter().zip(&refit) {
            assert!((a - b).abs() <= 1e-6 * b.max(1.0), "{n} starts: {measured:?} vs {refit:?}");
        }
    }
    assert!(m1.iter().zip(&m3).any(|(a, b)| (a - b).abs() > 1e-3), "{m1:?} {m3:?}");
    // The fill: a model candidate, measured and real, below the spline on the real gap.
    let r = &three.report.gaps[0];
    let e = r.auto.as_ref().unwrap().errors.unwrap();
    check_choice(r.method, &e);
    assert!(!matches!(r.method, MethodUsed::Spline | MethodUsed::Linear), "{e:?}");
    let spline = fill(&m, FillMethod::Spline, gap.clone());
    assert!(gap_error(&three.motion, &m, gap.clone()) < gap_error(&spline.motion, &m, gap.clone()));
    // Out of range like the real fit's starts.
    for bad in [0, 17] {
        let b = AutoFill::builder().validation_restarts(bad).build();
        let named = matches!(b, Err(Error::InvalidParameter { name: "validation_restarts", .. }));
        assert!(named, "{bad}");
    }
}

#[test]
fn the_thorough_preset_is_the_defaults_with_three_starts_of_every_fit() {
    // The preset changes the starts and nothing else: every other setting is the default's.
    let t = AutoFill::thorough().build().unwrap();
    let d = AutoFill::default();
    assert_eq!(AutoFill::THOROUGH_RESTARTS, 3);
    assert_eq!((t.final_restarts(), t.validation_restarts()), (3, 3));
    assert_eq!((d.final_restarts(), d.validation_restarts()), (1, 1));
    let with_defaults =
        AutoFill::builder().final_restarts(3).validation_restarts(3).build().unwrap();
    assert_eq!(t, with_defaults);
    // Still checked like any builder: a bad value after the preset is refused by name.
    let bad = AutoFill::thorough().simulations(0).build();
    assert!(matches!(bad, Err(Error::InvalidParameter { name: "simulations", .. })), "{bad:?}");
}
