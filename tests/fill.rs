//! Motion-level gap filling: observed frames bit-identical, no truth leaks, the model
//! beats linear interpolation, gap validation, the working rate and the size guard.

mod common;

use idrppo::fill::{FillMethod, Filler, Gaps, MethodUsed, RootPath, Window};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::{amc, asf, Motion};
use idrppo::observer::{Progress, Stage};
use idrppo::{Error, Idrppo, Iterations};

fn generated_walk(cycles: usize, fps: f64) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = 0.2;
    p.cycle_frames = (33.0 * fps / 30.0).round() as usize;
    p.fps = fps;
    walk(&p).unwrap()
}

fn quick_model() -> FillMethod {
    FillMethod::Model(
        Idrppo::improved()
            .latent_learning(Iterations::new(10, 10))
            .refit(Iterations::new(5, 10))
            .build()
            .unwrap(),
    )
}

fn filler(method: FillMethod, root: RootPath) -> Filler {
    Filler::builder().method(method).root_path(root).build().unwrap()
}

/// Mean joint-position error (mm) over the frames of `range` (the library's metric).
fn gap_error(a: &Motion, b: &Motion, range: std::ops::Range<usize>) -> f64 {
    let (pa, pb) = (joint_positions_mm(a).unwrap(), joint_positions_mm(b).unwrap());
    let frames: Vec<bool> = (0..pa.dim().0).map(|t| range.contains(&t)).collect();
    idrppo::eval::metrics::mean_joint_error(pa.view(), pb.view(), Some(&frames)).unwrap()
}

fn assert_observed_identical(input: &Motion, output: &Motion, gaps: &Gaps) {
    let mask = gaps.mask();
    assert_eq!(input.data().dim(), output.data().dim());
    for t in (0..input.n_frames()).filter(|&t| !mask[t]) {
        assert!(input.data().row(t) == output.data().row(t), "observed frame {t} changed");
    }
}

/// The same motion with the gap's values replaced by nonsense.
fn corrupted(motion: &Motion, gaps: &Gaps) -> Motion {
    let mut data = motion.data().to_owned();
    for r in gaps.ranges() {
        for t in r.clone() {
            for c in 0..data.ncols() {
                data[[t, c]] = 1000.0 + 37.0 * c as f64 - 11.0 * t as f64;
            }
        }
    }
    motion.with_data(data).unwrap()
}

#[test]
fn gaps_are_checked_sorted_and_merged() {
    let g = Gaps::new(100, &[50..60, 10..20, 15..25, 25..30]).unwrap();
    assert_eq!(g.ranges(), &[10..30, 50..60]);
    assert_eq!(g.n_missing(), 30);
    assert_eq!(Gaps::from_mask(&g.mask()).unwrap(), g);
    assert!(matches!(Gaps::single(100, 0..5), Err(Error::GapAtEdge { start: 0, end: 5, .. })));
    assert!(matches!(
        Gaps::single(100, 90..100),
        Err(Error::GapAtEdge { start: 90, end: 100, .. })
    ));
    let e = Gaps::single(100, 90..120).unwrap_err().to_string();
    assert!(e.contains("90..120") && e.contains("100 frames"), "{e}");
    #[allow(clippy::reversed_empty_ranges)]
    let e = Gaps::new(100, &[30..30, 40..35]).unwrap_err().to_string();
    assert!(e.contains("30..30") && e.contains("empty"), "{e}");
    assert!(Gaps::new(100, &[]).unwrap().is_empty());
    let mut mask = vec![false; 10];
    mask[0] = true;
    assert!(matches!(Gaps::from_mask(&mask), Err(Error::GapAtEdge { .. })));
    // Gaps of a motion of another length.
    let m = generated_walk(2, 30.0);
    let f = filler(FillMethod::Spline, RootPath::Interpolate);
    assert!(matches!(f.fill(&m, &Gaps::single(50, 10..20).unwrap()), Err(Error::Shape { .. })));
}

#[test]
fn filler_parameters_are_checked() {
    assert!(Filler::builder().working_fps(0.0).build().is_err());
    assert!(Filler::builder().constant_tolerance(f64::NAN).build().is_err());
    assert!(Filler::builder().window(Window::Frames(0)).build().is_err());
    assert!(Filler::builder().window(Window::Seconds(-1.0)).build().is_err());
    assert!(Filler::builder().max_frames(0).build().is_err());
    // A window so wide its frame count would overflow is refused, not wrapped.
    assert!(matches!(
        Filler::builder().window(Window::Seconds(1e30)).build(),
        Err(Error::InvalidParameter { name: "window seconds", .. })
    ));
    // A window of usize::MAX frames each side saturates to the whole take.
    let m = generated_walk(3, 30.0);
    let gaps = Gaps::single(m.n_frames(), 40..41).unwrap();
    let wide = Filler::builder()
        .method(FillMethod::Spline)
        .window(Window::Frames(usize::MAX))
        .build()
        .unwrap()
        .fill(&m, &gaps)
        .unwrap();
    assert!(wide.motion.data().row(40) != m.data().row(39), "the gap frame was filled");
}

#[test]
fn deserialised_gaps_are_checked_as_built_ones() {
    let edge = r#"{"n_frames": 100, "ranges": [{"start": 0, "end": 10}]}"#;
    assert!(serde_json::from_str::<Gaps>(edge).is_err(), "a gap at frame 0 has no frame before it");
    let outside = r#"{"n_frames": 100, "ranges": [{"start": 90, "end": 200}]}"#;
    assert!(serde_json::from_str::<Gaps>(outside).is_err());
    let fine = r#"{"n_frames": 100, "ranges": [{"start": 20, "end": 30}]}"#;
    assert_eq!(serde_json::from_str::<Gaps>(fine).unwrap(), Gaps::single(100, 20..30).unwrap());
}

#[test]
fn spline_and_linear_keep_observed_frames_and_read_no_truth() {
    let m = generated_walk(3, 30.0);
    let gaps = Gaps::new(m.n_frames(), &[20..32, 60..75]).unwrap();
    for method in [FillMethod::Spline, FillMethod::Linear] {
        let f = filler(method, RootPath::Interpolate);
        let a = f.fill(&m, &gaps).unwrap();
        assert_observed_identical(&m, &a.motion, &gaps);
        let b = f.fill(&corrupted(&m, &gaps), &gaps).unwrap();
        assert!(a.motion.data() == b.motion.data(), "the gap's true values changed the output");
        assert_eq!(a.report.gaps.len(), 2);
        // The root moves forward through the gap: the filled root is not frozen.
        let tz = m.channel_index("root.TZ").unwrap();
        let d = a.motion.data();
        assert!((d[[70, tz]] - d[[60, tz]]).abs() > 1.0);
    }
}

#[test]
fn the_model_keeps_observed_frames_reads_no_truth_and_beats_linear() {
    let m = generated_walk(3, 30.0);
    let gaps = Gaps::single(m.n_frames(), 40..62).unwrap();
    let linear = filler(FillMethod::Linear, RootPath::Interpolate).fill(&m, &gaps).unwrap();
    let e_lin = gap_error(&linear.motion, &m, 40..62);
    for root in [RootPath::ModelVelocity, RootPath::Interpolate] {
        let f = filler(quick_model(), root);
        let a = f.fill(&m, &gaps).unwrap();
        assert_observed_identical(&m, &a.motion, &gaps);
        let b = f.fill(&corrupted(&m, &gaps), &gaps).unwrap();
        assert!(a.motion.data() == b.motion.data(), "{root:?}: the gap's true values leaked");
        let e = gap_error(&a.motion, &m, 40..62);
        assert!(e < 0.8 * e_lin, "{root:?}: model {e:.1} mm vs linear {e_lin:.1} mm");
        let r = &a.report.gaps[0];
        assert_eq!(r.method, MethodUsed::Model);
        assert!(r.iterations > 0 && r.objective.is_some_and(f64::is_finite));
        assert_eq!(a.report.root_path, Some(root));
        assert!(!a.report.channels.names().contains(&"root.TX"));
    }
}

#[test]
fn a_fast_capture_is_filled_at_the_working_rate_in_local_windows() {
    let m = generated_walk(6, 120.0);
    let n = m.n_frames();
    let gaps = Gaps::new(n, &[100..160, 170..200, 600..680]).unwrap();
    let f = Filler::builder().method(quick_model()).window(Window::Seconds(1.0)).build().unwrap();
    let mut seen = Vec::new();
    let out = f
        .fill_with(&m, &gaps, &mut |p: &Progress| {
            if let Stage::Window { index, of } = p.stage {
                seen.push((index, of));
            } else {
                // The window's own fits report between the window events.
                assert!(
                    matches!(
                        p.stage,
                        Stage::LatentLearning
                            | Stage::Placement
                            | Stage::Refit
                            | Stage::BackMapping
                            | Stage::Bridge
                    ),
                    "{p:?}"
                );
            }
        })
        .unwrap();
    assert_observed_identical(&m, &out.motion, &gaps);
    let r = &out.report.gaps;
    assert_eq!(r.len(), 3);
    // The two near gaps share a window; the far one has its own.
    assert_eq!(r[0].window, r[1].window);
    assert_ne!(r[0].window, r[2].window);
    assert!(r.iter().all(|g| (g.working_fps - 30.0).abs() < 1e-9), "{r:?}");
    assert!(r[2].window.len() < n / 2);
    assert_eq!(seen, vec![(0, 2), (1, 2)]);
    let lin = filler(FillMethod::Linear, RootPath::Interpolate).fill(&m, &gaps).unwrap();
    assert!(gap_error(&out.motion, &m, 600..680) < gap_error(&lin.motion, &m, 600..680));
    // The whole take as one dense fit is refused before it starts.
    let whole = Filler::builder()
        .method(quick_model())
        .window(Window::Whole)
        .working_fps(120.0)
        .max_frames(500)
        .build()
        .unwrap();
    let e = whole.fill(&m, &gaps).unwrap_err();
    assert!(matches!(e, Error::TooLarge { budget: 500, .. }), "{e}");
    assert!(e.to_string().contains("window"), "{e}");
}

#[test]
fn gaps_from_an_entry_mask_split_whole_frames_and_channel_gaps() {
    let mut m = ndarray::Array2::from_elem((10, 3), false);
    m.row_mut(4).fill(true);
    m.row_mut(5).fill(true);
    assert_eq!(Gaps::from_entry_mask(m.view()).unwrap(), Gaps::single(10, 4..6).unwrap());
    m[[7, 1]] = true;
    m[[8, 1]] = true;
    let g = Gaps::from_entry_mask(m.view()).unwrap();
    assert_eq!(g.ranges(), Gaps::single(10, 4..6).unwrap().ranges());
    assert_eq!(g.channel_gaps(), &[idrppo::fill::ChannelGap { frames: 7..9, channels: vec![1] }]);
    assert_eq!(g.entry_mask(3).unwrap(), m);
    m[[9, 2]] = true; // touches the last frame
    assert!(matches!(Gaps::from_entry_mask(m.view()), Err(Error::GapAtEdge { .. })));
}

#[test]
fn real_walk_gap_on_cmu_35_is_filled_honestly() {
    let (Some(asf_path), Some(amc_path)) = (
        common::shared_or_skip("data/mocap/cmu/35/35.asf"),
        common::shared_or_skip("data/mocap/cmu/35/derived-30fps/35_02.30fps.amc"),
    ) else {
        return;
    };
    let m = amc::read_amc(amc_path, &asf::read_asf(asf_path).unwrap(), 30.0).unwrap();
    let gaps = Gaps::single(m.n_frames(), 40..70).unwrap();
    let model = Filler::builder().build().unwrap().fill(&m, &gaps).unwrap();
    assert_observed_identical(&m, &model.motion, &gaps);
    let b = Filler::builder().build().unwrap().fill(&corrupted(&m, &gaps), &gaps).unwrap();
    assert!(model.motion.data() == b.motion.data(), "the gap's true values leaked");
    let e_model = gap_error(&model.motion, &m, 40..70);
    for method in [FillMethod::Linear, FillMethod::Spline] {
        let other = filler(method.clone(), RootPath::Interpolate).fill(&m, &gaps).unwrap();
        let e = gap_error(&other.motion, &m, 40..70);
        assert!(e_model < 0.8 * e, "{method:?}: model {e_model:.1} mm vs {e:.1} mm");
    }
    assert_eq!(model.report.root_path, Some(RootPath::ModelVelocity));
}

#[test]
fn channel_selection_checks_rows_names_and_captures() {
    use idrppo::fill::ChannelSelection;
    let m = generated_walk(2, 30.0);
    let n = m.n_frames();
    assert!(matches!(
        ChannelSelection::moving_on(&m, &[0, n], 1e-9),
        Err(Error::InvalidParameter { name: "row", .. })
    ));
    assert!(ChannelSelection::from_indices(&m, &[m.n_channels()]).is_err());
    match ChannelSelection::from_names(&m, &["lfemur.rx", "nose.rx"]) {
        Err(Error::ChannelMismatch { missing, .. }) => assert_eq!(missing, vec!["nose.rx"]),
        other => panic!("expected ChannelMismatch, got {other:?}"),
    }
    let sel = ChannelSelection::moving(&m, 1e-9).unwrap();
    assert!(sel.names().contains(&"lfemur.rx") && sel.len() < m.n_channels());
    assert_eq!(sel.joint_names()[0], "root");
    assert_eq!(sel.select(&m).unwrap().ncols(), sel.len());
    let shorter = Motion::new(
        m.data().slice(ndarray::s![.., 1..]).to_owned(),
        m.channel_names()[1..].to_vec(),
        30.0,
    )
    .unwrap();
    match sel.select(&shorter) {
        Err(Error::ChannelMismatch { missing, extra, .. }) => {
            assert_eq!(missing, vec![m.channel_names()[0].clone()]);
            assert!(extra.is_empty());
        }
        other => panic!("expected ChannelMismatch, got {other:?}"),
    }
}

#[test]
fn a_bvh_capture_has_its_root_path_filled_too() {
    let m = idrppo::motion::bvh::acclaim_to_bvh(&generated_walk(3, 30.0)).unwrap();
    let gaps = Gaps::single(m.n_frames(), 40..60).unwrap();
    let out = filler(quick_model(), RootPath::ModelVelocity).fill(&m, &gaps).unwrap();
    assert_observed_identical(&m, &out.motion, &gaps);
    assert_eq!(out.report.root_path, Some(RootPath::ModelVelocity), "{:?}", m.channel_names());
    let lin = filler(FillMethod::Linear, RootPath::Interpolate).fill(&m, &gaps).unwrap();
    assert!(gap_error(&out.motion, &m, 40..60) < gap_error(&lin.motion, &m, 40..60));
}

/// Share of the model-filled entries (positive sd) of `range` within 1.96 sd of the truth.
fn band_95(filled: &idrppo::fill::Filled, truth: &Motion, range: std::ops::Range<usize>) -> f64 {
    let sd = filled.sd.as_ref().expect("a model fill carries an sd");
    let (mut n, mut inside) = (0usize, 0usize);
    for t in range {
        for c in 0..truth.n_channels() {
            if sd[[t, c]] > 0.0 {
                n += 1;
                let e = (filled.motion.data()[[t, c]] - truth.data()[[t, c]]).abs();
                inside += usize::from(e <= 1.96 * sd[[t, c]]);
            }
        }
    }
    assert!(n > 0, "no entry carries an sd");
    inside as f64 / n as f64
}

#[test]
fn a_whole_frame_model_fill_carries_an_sd_that_grows_into_the_gap() {
    let m = generated_walk(3, 30.0);
    let gap = 40..62;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let out = filler(quick_model(), RootPath::Interpolate).fill(&m, &gaps).unwrap();
    let sd = out.sd.as_ref().expect("a model fill of whole frames carries an sd");
    assert_eq!(sd.dim(), m.data().dim());
    assert!(sd.iter().all(|v| v.is_finite() && *v >= 0.0));
    let observed = (0..m.n_frames()).filter(|t| !gap.contains(t));
    assert!(
        observed.clone().all(|t| sd.row(t).iter().all(|v| *v == 0.0)),
        "sd on an observed frame"
    );
    for name in out.report.channels.names() {
        let c = m.channel_names().iter().position(|n| n == name).unwrap();
        assert!(gap.clone().all(|t| sd[[t, c]] > 0.0), "{name}: a filled entry without an sd");
    }
    let mean_sd = |t: usize| sd.row(t).sum() / sd.ncols() as f64;
    assert!(mean_sd(51) > 1.5 * mean_sd(40), "middle {} vs end {}", mean_sd(51), mean_sd(40));
    assert!(mean_sd(51) > 1.5 * mean_sd(61), "middle {} vs end {}", mean_sd(51), mean_sd(61));
    let cover = band_95(&out, &m, gap.clone());
    assert!((0.6..=1.0).contains(&cover), "95 % band holds {cover:.3}");
    // spline and linear fills say nothing about their error
    let spline = filler(FillMethod::Spline, RootPath::Interpolate).fill(&m, &gaps).unwrap();
    assert!(spline.sd.is_none());
}

#[test]
fn a_decimated_fill_gives_the_frames_between_working_frames_an_sd() {
    let m = generated_walk(3, 120.0);
    let gap = 160..240;
    let gaps = Gaps::single(m.n_frames(), gap.clone()).unwrap();
    let out = filler(quick_model(), RootPath::Interpolate).fill(&m, &gaps).unwrap();
    assert!((out.report.gaps[0].working_fps - 30.0).abs() < 1e-9);
    let sd = out.sd.as_ref().unwrap();
    let c = m.channel_names().iter().position(|n| n == out.report.channels.names()[0]).unwrap();
    assert!(gap.clone().all(|t| sd[[t, c]] > 0.0), "{:?}", sd.column(c).slice(ndarray::s![gap]));
    // a gap shorter than the working step holds no working frame: the spline alone
    // fills it, and it borrows no other gap's sd
    let gaps = Gaps::new(m.n_frames(), &[gap.clone(), 301..303]).unwrap();
    let out = filler(quick_model(), RootPath::Interpolate).fill(&m, &gaps).unwrap();
    assert_eq!(out.report.gaps[1].method, MethodUsed::Spline);
    let sd = out.sd.as_ref().unwrap();
    assert!((301..303).all(|t| sd.row(t).iter().all(|v| *v == 0.0)), "{:?}", sd.row(301));
    assert!(gap.clone().all(|t| sd[[t, c]] > 0.0));
}
