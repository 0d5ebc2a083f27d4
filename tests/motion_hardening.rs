//! Hardening of the motion module (issue 13): a `Motion` holds finite values only,
//! missing values enter through `with_data_and_missing` and the `*_with_missing` readers,
//! writers and forward kinematics never produce a non-finite number, preparation refuses
//! bad values and sizes, and the readers are linear with limits. Every test asserts the
//! typed error variant (or the correct result).

mod common;

use idrppo::motion::cycles::{self, Cycle};
use idrppo::motion::generate::{self, GaitParams};
use idrppo::motion::prepare::{self, Differenced, Interp};
use idrppo::motion::{
    amc, asf, bvh, fk, Convention, Joint, Limits, Motion, Skeleton, MAX_DEPTH, MAX_FRAMES,
};
use idrppo::Error;
use ndarray::{array, Array2};

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("j{i}.rx")).collect()
}

fn walk() -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = 1;
    generate::walk(&p).unwrap()
}

#[track_caller]
fn assert_non_finite_motion(e: Error, frame: usize, channel: &str) {
    match e {
        Error::NonFiniteMotion { frame: f, channel: c, .. } => {
            assert_eq!((f, c.as_str()), (frame, channel));
        }
        other => panic!("expected NonFiniteMotion, got {other}"),
    }
}

#[track_caller]
fn assert_limit(e: Error, limit: &str) {
    match e {
        Error::LimitExceeded { limit: l, file, .. } => {
            assert_eq!(l, limit);
            assert!(!file.as_os_str().is_empty());
        }
        other => panic!("expected LimitExceeded {limit}, got {other}"),
    }
}

#[track_caller]
fn assert_invalid(e: Error, name: &str) {
    match e {
        Error::InvalidParameter { name: n, .. } => assert_eq!(n, name),
        other => panic!("expected InvalidParameter {name}, got {other}"),
    }
}

#[track_caller]
fn assert_non_finite(e: Error) {
    assert!(matches!(e, Error::NonFinite { .. }), "expected NonFinite, got {e}");
}

// ---- One rule: finite data only -------------------------------------------------------

#[test]
fn constructors_refuse_non_finite_values_naming_frame_and_channel() {
    let mut d = Array2::<f64>::zeros((4, 3));
    d[[2, 1]] = f64::NAN;
    assert_non_finite_motion(Motion::new(d.clone(), names(3), 30.0).unwrap_err(), 2, "j1.rx");
    let good = Motion::new(Array2::zeros((4, 3)), names(3), 30.0).unwrap();
    assert_non_finite_motion(good.with_data(d).unwrap_err(), 2, "j1.rx");
    let mut d = Array2::<f64>::zeros((4, 3));
    d[[3, 2]] = f64::NEG_INFINITY;
    assert_non_finite_motion(good.with_data(d).unwrap_err(), 3, "j2.rx");
    let m = walk();
    let mut d = m.data().to_owned();
    d[[5, 6]] = f64::INFINITY;
    let skel = m.skeleton().unwrap().clone();
    assert_non_finite_motion(
        Motion::with_skeleton(d.clone(), skel, 30.0).unwrap_err(),
        5,
        "lfemur.rx",
    );
    assert_non_finite_motion(m.with_data(d).unwrap_err(), 5, "lfemur.rx");
}

#[test]
fn with_data_and_missing_round_trip() {
    let m = Motion::new(Array2::zeros((6, 3)), names(3), 30.0).unwrap();
    let nan = f64::NAN;
    let d = array![
        [nan, 1.5, 0.1],
        [2.0, nan, 0.2],
        [nan, nan, 0.3],
        [4.0, 3.0, 0.4],
        [nan, 7.25, 0.5],
        [nan, 8.0, nan],
    ];
    let (filled, mask) = m.with_data_and_missing(d.clone()).unwrap();
    // The mask is exactly where the input was NaN.
    assert_eq!(mask, d.mapv(f64::is_nan));
    // Observed values are bit-identical, every value is finite.
    for ((i, j), v) in d.indexed_iter() {
        let f = filled.data()[[i, j]];
        assert!(f.is_finite());
        if !v.is_nan() {
            assert_eq!(f.to_bits(), v.to_bits());
        }
    }
    // Placeholders: held before the first / after the last observed frame, linear between.
    let c0 = filled.data().column(0).to_vec();
    assert_eq!(c0, vec![2.0, 2.0, 3.0, 4.0, 4.0, 4.0]);
    let c1 = filled.data().column(1).to_vec();
    assert_eq!(c1, vec![1.5, 1.5 + 1.5 / 3.0, 1.5 + 3.0 / 3.0, 3.0, 7.25, 8.0]);
    assert_eq!(filled.data()[[5, 2]], 0.5);
    assert_eq!(filled.channel_names(), m.channel_names());
    // Without missing values it is with_data, with an all-false mask.
    let (same, mask) = m.with_data_and_missing(Array2::ones((2, 3))).unwrap();
    assert!(mask.iter().all(|&b| !b));
    common::assert_exact(&same, &m.with_data(Array2::ones((2, 3))).unwrap());
    // Placeholders stay finite between extreme values.
    let (ext, _) =
        m.with_data_and_missing(array![[-1e308, 0., 0.], [nan, 0., 0.], [1e308, 0., 0.]]).unwrap();
    assert!(ext.data().iter().all(|v| v.is_finite()));
}

#[test]
fn with_data_and_missing_refuses_empty_channels_and_infinities() {
    let m = Motion::new(Array2::zeros((3, 2)), names(2), 30.0).unwrap();
    let d = array![[1.0, f64::NAN], [2.0, f64::NAN], [3.0, f64::NAN]];
    match m.with_data_and_missing(d).unwrap_err() {
        Error::NoObservedValue { channel, frames } => {
            assert_eq!((channel.as_str(), frames), ("j1.rx", 3))
        }
        other => panic!("expected NoObservedValue, got {other}"),
    }
    let d = array![[1.0, f64::NAN], [f64::INFINITY, 2.0]];
    assert_non_finite_motion(m.with_data_and_missing(d).unwrap_err(), 1, "j0.rx");
    assert!(matches!(
        m.with_data_and_missing(Array2::zeros((2, 3))).unwrap_err(),
        Error::Shape { .. }
    ));
}

#[test]
fn skeletons_refuse_non_finite_offsets() {
    let mut j = Joint::new("a", Some(0));
    j.offset = [0.0, f64::NAN, 0.0];
    let e = Skeleton::new("s", Convention::Bvh, vec![Joint::new("root", None), j], 10.0);
    assert_invalid(e.unwrap_err(), "skeleton");
}

#[cfg(feature = "serde")]
#[test]
fn deserialised_motions_and_skeletons_are_checked() {
    let m = walk();
    let json = serde_json::to_string(&m).unwrap();
    let back: Motion = serde_json::from_str(&json).unwrap();
    common::assert_exact(&m, &back);
    let bad = json.replace("\"fps\":30.0", "\"fps\":-1.0");
    assert_ne!(bad, json);
    assert!(serde_json::from_str::<Motion>(&bad).is_err());
    // A skeleton whose parent index points past the joints is refused on load.
    let skel = serde_json::to_string(m.skeleton().unwrap()).unwrap();
    let bad = skel.replacen("\"parent\":0", "\"parent\":999", 1);
    assert_ne!(bad, skel);
    assert!(serde_json::from_str::<Skeleton>(&bad).is_err());
}

// ---- Readers: nan / inf tokens ----------------------------------------------------------

fn small_bvh(value: &str) -> String {
    format!(
        "HIERARCHY\nROOT hips\n{{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zrotation\n  \
         JOINT knee\n  {{\n    OFFSET 0 -1 0\n    CHANNELS 1 Xrotation\n    End Site\n    {{\n      \
         OFFSET 0 -1 0\n    }}\n  }}\n}}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n\
         1 2 3 4\n1 {value} 3 5\n1 2 3 6\n"
    )
}

#[test]
fn bvh_nan_and_inf_tokens() {
    let opt = bvh::BvhOptions::default();
    for tok in ["nan", "NaN", "inf", "-inf", "infinity"] {
        let e = bvh::parse_bvh(&small_bvh(tok), "t.bvh", &opt).unwrap_err();
        match e {
            Error::Parse { line, message, .. } => {
                assert_eq!(line, 20, "{message}");
                assert!(message.contains("finite"), "{message}");
            }
            other => panic!("expected Parse, got {other}"),
        }
    }
    let (m, mask) = bvh::parse_bvh_with_missing(&small_bvh("NaN"), "t.bvh", &opt).unwrap();
    assert_eq!(mask.iter().filter(|&&b| b).count(), 1);
    assert!(mask[[1, 1]]);
    assert_eq!(m.data()[[1, 1]], 2.0); // linear between the neighbours, both 2
    assert!(matches!(
        bvh::parse_bvh_with_missing(&small_bvh("inf"), "t.bvh", &opt).unwrap_err(),
        Error::Parse { .. }
    ));
    // Without a NaN it is the ordinary reader.
    let (m2, mask) = bvh::parse_bvh_with_missing(&small_bvh("2"), "t.bvh", &opt).unwrap();
    assert!(mask.iter().all(|&b| !b));
    common::assert_exact(&m2, &bvh::parse_bvh(&small_bvh("2"), "t.bvh", &opt).unwrap());
    // Through a file.
    let path = std::env::temp_dir().join(format!("idrppo_missing_{}.bvh", std::process::id()));
    std::fs::write(&path, small_bvh("nan")).unwrap();
    let (m3, _) = bvh::read_bvh_with_missing(&path, &opt).unwrap();
    common::assert_exact(&m, &m3);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn amc_nan_and_inf_tokens() {
    let m = walk();
    let skel = m.skeleton().unwrap();
    let text = amc::amc_string(&m).unwrap();
    let root_line = text.lines().position(|l| l.starts_with("root ")).unwrap();
    let with = |tok: &str| {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let mut parts: Vec<String> = lines[root_line].split(' ').map(String::from).collect();
        parts[2] = tok.to_string(); // root TY of frame 1
        lines[root_line] = parts.join(" ");
        lines.join("\n")
    };
    for tok in ["nan", "inf"] {
        let e = amc::parse_amc(&with(tok), skel, 30.0, "w.amc").unwrap_err();
        assert!(matches!(e, Error::Parse { line, .. } if line == root_line + 1), "{e}");
    }
    let (filled, mask) = amc::parse_amc_with_missing(&with("NAN"), skel, 30.0, "w.amc").unwrap();
    assert!(mask[[0, 1]]);
    assert_eq!(mask.iter().filter(|&&b| b).count(), 1);
    // Frame 0 is the first frame: the placeholder holds the next observed value.
    assert_eq!(filled.data()[[0, 1]].to_bits(), m.data()[[1, 1]].to_bits());
    assert!(amc::parse_amc_with_missing(&with("inf"), skel, 30.0, "w.amc").is_err());
}

// ---- Writers and forward kinematics -------------------------------------------------------

#[test]
fn writers_never_write_non_finite_numbers() {
    let m = walk();
    for text in [amc::amc_string(&m).unwrap(), bvh::bvh_string(&m).unwrap()] {
        let lower = text.to_ascii_lowercase();
        assert!(!lower.contains("nan") && !lower.contains("inf"));
    }
    // Values so large that the Acclaim -> BVH conversion overflows: an error, no file text.
    let mut d = m.data().to_owned();
    d[[3, 0]] = f64::MAX;
    let huge = m.with_data(d).unwrap();
    assert!(amc::amc_string(&huge).is_ok()); // AMC writes the values as they are
    assert!(matches!(bvh::bvh_string(&huge).unwrap_err(), Error::FkOverflow { frame: 3, .. }));
    let path = std::env::temp_dir().join(format!("idrppo_never_{}.bvh", std::process::id()));
    assert!(bvh::write_bvh(&path, &huge).is_err());
    assert!(!path.exists());
}

#[test]
fn forward_kinematics_errs_instead_of_returning_non_finite_positions() {
    // BVH: a child offset of 1e308 on top of a root height of 1e308 overflows.
    let text = small_bvh("1e308").replacen("OFFSET 0 -1 0", "OFFSET 0 1e308 0", 1);
    let m = bvh::parse_bvh(&text, "t.bvh", &Default::default()).unwrap();
    match fk::joint_positions(&m).unwrap_err() {
        Error::FkOverflow { frame, joint } => assert_eq!((frame, joint.as_str()), (1, "knee")),
        other => panic!("expected FkOverflow, got {other}"),
    }
    // Acclaim: representable positions that overflow only when converted to mm.
    let w = walk();
    let mut d = w.data().to_owned();
    d[[2, 0]] = f64::MAX;
    let huge = w.with_data(d).unwrap();
    assert!(fk::joint_positions(&huge).unwrap().iter().all(|v| v.is_finite()));
    match fk::joint_positions_mm(&huge).unwrap_err() {
        Error::FkOverflow { frame, joint } => assert_eq!((frame, joint.as_str()), (2, "root")),
        other => panic!("expected FkOverflow, got {other}"),
    }
    // Ordinary motions: finite positions.
    assert!(fk::joint_positions_mm(&w).unwrap().iter().all(|v| v.is_finite()));
}

// ---- Preparation --------------------------------------------------------------------------

#[test]
fn resample_to_frames_refuses_nan_data_and_absurd_sizes() {
    let mut d = Array2::<f64>::zeros((10, 2));
    d[[4, 1]] = f64::NAN;
    for interp in [Interp::Linear, Interp::Cubic] {
        assert_non_finite(prepare::resample_to_frames(d.view(), 20, interp).unwrap_err());
    }
    let ok = Array2::<f64>::zeros((10, 2));
    assert_invalid(prepare::resample_to_frames(ok.view(), 0, Interp::Cubic).unwrap_err(), "n");
    assert_invalid(
        prepare::resample_to_frames(ok.view(), usize::MAX, Interp::Cubic).unwrap_err(),
        "n",
    );
    assert_invalid(
        prepare::resample_to_frames(ok.view(), MAX_FRAMES + 1, Interp::Linear).unwrap_err(),
        "n",
    );
    // Values too large to interpolate: an error, not inf.
    let extreme = array![[f64::MAX], [-f64::MAX], [f64::MAX], [-f64::MAX]];
    assert_non_finite(prepare::resample_to_frames(extreme.view(), 9, Interp::Cubic).unwrap_err());
    assert_non_finite(prepare::sample_at(d.view(), &[1.5], Interp::Linear).unwrap_err());
    assert_invalid(
        prepare::sample_at(ok.view(), &[f64::NAN], Interp::Linear).unwrap_err(),
        "sample time",
    );
}

#[test]
fn drop_constant_channels_refuses_bad_tolerances_and_nan_data() {
    let d = array![[1.0, 5.0], [1.0, 6.0]];
    for tol in [f64::NAN, -1e-9, f64::INFINITY] {
        assert_invalid(prepare::drop_constant_channels(d.view(), tol).unwrap_err(), "tolerance");
    }
    let nan = array![[1.0, f64::NAN], [1.0, 6.0]];
    assert_non_finite(prepare::drop_constant_channels(nan.view(), 1e-9).unwrap_err());
    let (r, sel) = prepare::drop_constant_channels(d.view(), 0.0).unwrap();
    assert_eq!((r.ncols(), sel.dropped()), (1, vec![0]));
}

#[test]
fn other_preparation_functions_refuse_bad_values_and_sizes() {
    let nan = array![[1.0, f64::NAN], [2.0, 3.0]];
    assert_non_finite(prepare::differentiate_channels(nan.view(), &[0]).unwrap_err());
    let mut a = nan.clone();
    assert_non_finite(prepare::unwrap_angles(&mut a, &[0]).unwrap_err());
    assert_non_finite(prepare::wrap_angles(&mut a, &[0]).unwrap_err());
    // Overflowing differences and unwrapping: errors, and the data left unchanged.
    let big = array![[f64::MAX], [-f64::MAX]];
    assert_non_finite(prepare::differentiate_channels(big.view(), &[0]).unwrap_err());
    let mut b = array![[0.0], [f64::MAX], [-f64::MAX]];
    let before = b.clone();
    assert_non_finite(prepare::unwrap_angles(&mut b, &[0]).unwrap_err());
    assert_eq!(b, before);
    // Inconsistent Differenced (public fields).
    let info = Differenced { columns: vec![0, 1], initial: vec![0.0] };
    assert!(matches!(info.integrate(array![[1.0, 2.0]].view()).unwrap_err(), Error::Shape { .. }));
    let info = Differenced { columns: vec![0], initial: vec![f64::NAN] };
    assert_non_finite(info.integrate(array![[1.0, 2.0]].view()).unwrap_err());
    // Selections: non-finite fill values and reduced data.
    assert_non_finite(
        prepare::ChannelSelection::from_mask(&[true, false], vec![0.0, f64::NAN]).unwrap_err(),
    );
    let sel = prepare::ChannelSelection::from_mask(&[true, false], vec![0.0, 1.0]).unwrap();
    assert_non_finite(sel.restore(array![[f64::NAN]].view()).unwrap_err());
    // Frame-rate conversion to an absurd rate.
    let m = walk();
    assert_invalid(prepare::resample_fps(&m, 1e300, Interp::Linear).unwrap_err(), "fps");
    assert_invalid(prepare::resample_fps(&m, f64::NAN, Interp::Linear).unwrap_err(), "fps");
}

#[test]
fn cycle_functions_refuse_bad_values_and_sizes() {
    let m = walk();
    for tol in [f64::NAN, -1.0] {
        assert_invalid(cycles::trim_frozen_end(m.data(), tol).unwrap_err(), "tolerance");
    }
    assert_eq!(cycles::trim_frozen_end(m.data(), 1e-9).unwrap(), m.n_frames());
    assert_invalid(
        cycles::cut_cycles(&m, &[1.0, 20.0], usize::MAX, Interp::Cubic).unwrap_err(),
        "n",
    );
    assert_invalid(
        cycles::cut_cycles(&m, &[1.0, f64::NAN], 8, Interp::Cubic).unwrap_err(),
        "contacts",
    );
    assert_invalid(
        cycles::cut_cycles(&m, &[1.0, 1e9], 8, Interp::Cubic).unwrap_err(),
        "sample time",
    );
    let bad = cycles::ContactParams { high_mps: f64::NAN, low_mps: 1.0 };
    assert_invalid(
        cycles::find_contacts(&m, cycles::Side::Left, &bad).unwrap_err(),
        "ContactParams",
    );
    // A cycle of zero length cannot become a motion (its frame rate would be infinite).
    let c = Cycle { start: 3.0, end: 3.0, data: m.data().slice(ndarray::s![0..4, ..]).to_owned() };
    assert_invalid(c.to_motion(&m).unwrap_err(), "fps");
    let mut p = GaitParams::walk();
    p.n_cycles = usize::MAX;
    assert_invalid(generate::walk(&p).unwrap_err(), "cycle_frames x n_cycles");
}

// ---- Readers: linear, with limits ---------------------------------------------------------

/// A BVH chain `depth` joints deep (the last an End Site), one rotation channel a joint.
fn deep_bvh(depth: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n");
    for i in 1..depth - 1 {
        s.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n"));
    }
    s.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    s.push_str(&"}\n".repeat(depth - 1));
    s.push_str("MOTION\nFrames: 1\nFrame Time: 0.0333333\n");
    s.push_str(&vec!["0"; depth - 1].join(" "));
    s.push('\n');
    s
}

#[test]
fn a_100000_deep_bvh_hits_the_depth_limit() {
    let e = bvh::parse_bvh(&deep_bvh(100_000), "deep.bvh", &Default::default()).unwrap_err();
    assert_limit(e, "max_depth");
    match bvh::parse_bvh(&deep_bvh(MAX_DEPTH + 1), "deep.bvh", &Default::default()) {
        Err(Error::LimitExceeded { line, max, .. }) => {
            assert_eq!(max, MAX_DEPTH);
            assert!(line > 4 * MAX_DEPTH, "line {line}");
        }
        other => panic!("expected the depth limit, got {other:?}"),
    }
    assert!(bvh::parse_bvh(&deep_bvh(MAX_DEPTH), "deep.bvh", &Default::default()).is_ok());
}

#[test]
fn a_16000_deep_bvh_within_raised_limits_parses_and_round_trips() {
    let opt = bvh::BvhOptions {
        limits: Limits { max_depth: 20_000, ..Limits::default() },
        ..Default::default()
    };
    let m = bvh::parse_bvh(&deep_bvh(16_000), "deep.bvh", &opt).unwrap();
    assert_eq!(m.skeleton().unwrap().n_joints(), 16_000);
    assert_eq!(m.n_channels(), 15_999);
    // Forward kinematics is iterative: the chain ends 15,999 units up.
    let p = fk::joint_positions(&m).unwrap();
    assert_eq!(p[[0, 15_999, 1]], 15_999.0);
    // The writer's text stays linear (indentation is capped) and reads back exactly.
    let text = bvh::bvh_string(&m).unwrap();
    assert!(text.len() < 500 * 16_000, "{} bytes", text.len());
    common::assert_exact(&m, &bvh::parse_bvh(&text, "back.bvh", &opt).unwrap());
    // The 100,000-deep file parses too once the limit allows it (the reader is linear).
    let opt = bvh::BvhOptions {
        limits: Limits { max_depth: 200_000, ..Limits::default() },
        ..Default::default()
    };
    assert_eq!(bvh::parse_bvh(&deep_bvh(100_000), "deep.bvh", &opt).unwrap().n_frames(), 1);
}

#[test]
fn joint_and_frame_limits() {
    let few = bvh::BvhOptions {
        limits: Limits { max_joints: 10, ..Limits::default() },
        ..Default::default()
    };
    assert_limit(bvh::parse_bvh(&deep_bvh(50), "j.bvh", &few).unwrap_err(), "max_joints");
    let huge = small_bvh("2").replace("Frames: 3", "Frames: 99999999999");
    assert_limit(bvh::parse_bvh(&huge, "f.bvh", &Default::default()).unwrap_err(), "max_frames");
    let short = bvh::BvhOptions {
        limits: Limits { max_frames: 2, ..Limits::default() },
        ..Default::default()
    };
    assert_limit(bvh::parse_bvh(&small_bvh("2"), "f.bvh", &short).unwrap_err(), "max_frames");
}

/// An ASF whose bones form one chain `n` long, listed leaf first (the order that made the
/// old reachability loop quadratic).
fn chain_asf(n: usize) -> String {
    let mut s = String::from(":version 1.10\n:name chain\n:units\n  length 0.45\n  angle deg\n:root\n   order TX TY TZ RX RY RZ\n   axis XYZ\n   position 0 0 0\n   orientation 0 0 0\n:bonedata\n");
    for i in (1..=n).rev() {
        s.push_str(&format!(
            "  begin\n    name b{i}\n    direction 0 1 0\n    length 1\n    axis 0 0 0 XYZ\n    dof rx\n  end\n"
        ));
    }
    s.push_str(":hierarchy\n  begin\n    root b1\n");
    for i in 1..n {
        s.push_str(&format!("    b{i} b{}\n", i + 1));
    }
    s.push_str("  end\n");
    s
}

#[test]
fn asf_depth_limit_and_a_deep_chain_within_it() {
    let s = asf::parse_asf(&chain_asf(MAX_DEPTH - 1), "chain.asf").unwrap();
    assert_eq!(s.n_joints(), MAX_DEPTH);
    assert_limit(asf::parse_asf(&chain_asf(MAX_DEPTH), "chain.asf").unwrap_err(), "max_depth");
    assert_limit(asf::parse_asf(&chain_asf(20_000), "chain.asf").unwrap_err(), "max_depth");
}
