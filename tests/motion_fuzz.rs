//! Robustness of the ASF, AMC and BVH parsers: they must return `Ok` or `Err`, never
//! panic, on any input. This is a stand-in for cargo-fuzz, which needs a nightly
//! toolchain that this project's machines do not have. proptest feeds (a) random bytes
//! and (b) random mutations (byte flips, truncations, line deletions and duplications,
//! token insertions) of small valid ASF/AMC/BVH texts to every parser, and checks that
//! successful parses of the mutated text also survive forward kinematics and writing.
//! Specific malformed inputs are checked for precise error messages below.
//!
//! A second suite feeds the `Motion` constructors random shapes and values (normal,
//! NaN, ±inf, ±f64::MAX, huge, any bit pattern): they never panic, an `Ok` motion holds
//! exactly the finite input, `with_data_and_missing` returns the NaN mask with finite
//! placeholders, and forward kinematics, the writers and the preparation functions on
//! such motions never panic and never return a non-finite number as `Ok`.
//!
//! Case counts: 4 parser properties × 2000 cases, 4 constructor properties × 1000 cases
//! (16,000 cases in all).

use idrppo::motion::prepare::{self, Interp};
use idrppo::motion::{amc, asf, bvh, fk, Motion, Skeleton};
use idrppo::Error;
use ndarray::Array2;
use proptest::prelude::*;

const ASF: &str = "# small test skeleton
:version 1.10
:name TEST
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  free text : with a colon
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lhipjoint
     direction 0.6 -0.7 0.2
     length 2.6
     axis 0 0 0  XYZ
  end
  begin
     id 2
     name lfemur
     direction 0.34202 -0.939693 0
     length 7.4
     axis 0 0 20  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 3
     name ltibia
     direction 0.34202 -0.939693 0
     length 7.9
     axis 0 0 20  XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root lhipjoint
    lhipjoint lfemur
    lfemur ltibia
  end
";

const AMC: &str = ":FULLY-SPECIFIED
:DEGREES
1
root 4.4 17.9 -21.1 -0.9 -8.4 -7.4
lfemur -28.0 -4.5 -9.0
ltibia 22.6
2
root 4.41 17.88 -20.9 -0.86 -8.41 -7.5
ltibia 22.0
lfemur -27.5 -4.4 -9.1
";

fn skeleton() -> Skeleton {
    asf::parse_asf(ASF, "test.asf").unwrap()
}

fn bvh_text() -> String {
    let m = amc::parse_amc(AMC, &skeleton(), 120.0, "test.amc").unwrap();
    bvh::bvh_string(&m).unwrap()
}

/// Exercise everything downstream of a successful parse.
fn downstream(m: &idrppo::motion::Motion) {
    let _ = fk::joint_positions_mm(m);
    let _ = amc::amc_string(m);
    let _ = bvh::bvh_string(m);
}

fn all_parsers(text: &str, skel: &Skeleton) {
    if let Ok(s) = asf::parse_asf(text, "fuzz.asf") {
        let _ = s.channel_names();
        let _ = amc::parse_amc(AMC, &s, 120.0, "fuzz.amc").map(|m| downstream(&m));
    }
    if let Ok(m) = amc::parse_amc(text, skel, 120.0, "fuzz.amc") {
        downstream(&m);
    }
    for opt in [bvh::BvhOptions::default(), bvh::BvhOptions::cgspeed()] {
        if let Ok(m) = bvh::parse_bvh(text, "fuzz.bvh", &opt) {
            downstream(&m);
        }
    }
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Truncate(usize),
    DeleteLine(usize),
    DuplicateLine(usize),
    Insert(usize, String),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (
            any::<usize>(),
            prop::sample::select(vec![
                "{",
                "}",
                "JOINT x",
                "End Site",
                "begin",
                "end",
                ":root",
                "1",
                "NaN",
                "1e999",
                "-",
                "(",
                "\n",
                "CHANNELS 9",
                "Frames: 99999999999"
            ])
        )
            .prop_map(|(i, t)| Mutation::Insert(i, format!(" {t} "))),
    ]
}

fn apply(text: &str, muts: &[Mutation]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for m in muts {
        let n = bytes.len().max(1);
        match m {
            Mutation::Flip(i, b) => {
                if !bytes.is_empty() {
                    bytes[i % n] ^= b;
                }
            }
            Mutation::Truncate(i) => bytes.truncate(i % n),
            Mutation::DeleteLine(i) | Mutation::DuplicateLine(i) => {
                let s = String::from_utf8_lossy(&bytes).into_owned();
                let mut lines: Vec<&str> = s.split('\n').collect();
                let k = i % lines.len();
                if matches!(m, Mutation::DeleteLine(_)) {
                    lines.remove(k);
                } else {
                    lines.insert(k, lines[k]);
                }
                bytes = lines.join("\n").into_bytes();
            }
            Mutation::Insert(i, t) => {
                let k = i % n.max(1);
                let k = k.min(bytes.len());
                bytes.splice(k..k, t.bytes());
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        let text = String::from_utf8_lossy(&bytes);
        all_parsers(&text, &skeleton());
    }

    #[test]
    fn mutated_asf_never_panics(muts in prop::collection::vec(mutation(), 1..8)) {
        all_parsers(&apply(ASF, &muts), &skeleton());
    }

    #[test]
    fn mutated_amc_never_panics(muts in prop::collection::vec(mutation(), 1..8)) {
        all_parsers(&apply(AMC, &muts), &skeleton());
    }

    #[test]
    fn mutated_bvh_never_panics(muts in prop::collection::vec(mutation(), 1..8)) {
        all_parsers(&apply(&bvh_text(), &muts), &skeleton());
    }
}

fn parse_message(e: Error) -> (String, usize, String) {
    match e {
        Error::Parse { file, line, message } => (file.display().to_string(), line, message),
        other => panic!("expected a parse error, got {other}"),
    }
}

#[test]
fn error_messages_name_file_line_and_expectation() {
    let skel = skeleton();
    // Unknown bone.
    let bad = AMC.replace("ltibia 22.0", "lknee 22.0");
    let (f, l, m) = parse_message(amc::parse_amc(&bad, &skel, 120.0, "a.amc").unwrap_err());
    assert_eq!((f.as_str(), l), ("a.amc", 9));
    assert!(m.contains("unknown bone `lknee`"), "{m}");
    // Wrong value count.
    let bad = AMC.replace("lfemur -27.5 -4.4 -9.1", "lfemur -27.5 -4.4");
    let (_, l, m) = parse_message(amc::parse_amc(&bad, &skel, 120.0, "a.amc").unwrap_err());
    assert_eq!(l, 10);
    assert!(m.contains("expected 3 values, found 2"), "{m}");
    // Non-numeric value.
    let bad = AMC.replace("22.6", "abc");
    let (_, l, m) = parse_message(amc::parse_amc(&bad, &skel, 120.0, "a.amc").unwrap_err());
    assert_eq!(l, 6);
    assert!(m.contains("expected a number, found `abc`"), "{m}");
    // Truncated AMC (frame 2 lacks lfemur).
    let cut = &AMC[..AMC.find("lfemur -27.5").unwrap()];
    let (_, _, m) = parse_message(amc::parse_amc(cut, &skel, 120.0, "a.amc").unwrap_err());
    assert!(m.contains("no line for bone `lfemur`"), "{m}");
    // ASF: unknown parent and a cycle.
    let bad = ASF.replace("lfemur ltibia\n", "lknee ltibia\n");
    let (_, l, m) = parse_message(asf::parse_asf(&bad, "s.asf").unwrap_err());
    assert!(m.contains("unknown parent bone `lknee`") && l > 40, "{l}: {m}");
    let bad = ASF
        .replace("root lhipjoint\n    lhipjoint lfemur", "ltibia lhipjoint\n    lhipjoint lfemur");
    let (_, _, m) = parse_message(asf::parse_asf(&bad, "s.asf").unwrap_err());
    assert!(m.contains("not connected to the root"), "{m}");
    // Truncated ASF.
    let cut = &ASF[..ASF.find("dof rx\n").unwrap()];
    let (_, _, m) = parse_message(asf::parse_asf(cut, "s.asf").unwrap_err());
    assert!(m.contains("truncated"), "{m}");
    // BVH: frame count disagrees with the header; truncated hierarchy; wrong value count.
    let text = bvh_text();
    let bad = text.replace("Frames: 2", "Frames: 3");
    let (_, _, m) = parse_message(bvh::parse_bvh(&bad, "b.bvh", &Default::default()).unwrap_err());
    assert!(m.contains("`Frames: 3` but the file has 2"), "{m}");
    let cut = &text[..text.find("MOTION").unwrap() - 4];
    let (_, _, m) = parse_message(bvh::parse_bvh(cut, "b.bvh", &Default::default()).unwrap_err());
    assert!(m.contains("truncated"), "{m}");
    let mut lines: Vec<&str> = text.lines().collect();
    let last = lines.pop().unwrap();
    let shorter = last.rsplit_once(' ').unwrap().0;
    lines.push(shorter);
    let bad = lines.join("\n");
    let (_, l, m) = parse_message(bvh::parse_bvh(&bad, "b.bvh", &Default::default()).unwrap_err());
    assert_eq!(l, lines.len());
    assert!(m.contains("expected 15 values, found 14"), "{m}");
}

#[test]
fn cgspeed_option_skips_the_reference_frame() {
    let text = bvh_text();
    let all = bvh::parse_bvh(&text, "b.bvh", &Default::default()).unwrap();
    let skip = bvh::parse_bvh(&text, "b.bvh", &bvh::BvhOptions::cgspeed()).unwrap();
    assert_eq!(skip.n_frames(), all.n_frames() - 1);
    assert_eq!(skip.data().row(0), all.data().row(1));
    assert!((skip.skeleton().unwrap().unit_mm() - 56.444).abs() < 1e-3);
}

// ---- Motion constructors ----------------------------------------------------------------

/// Any value a user might pass: mostly ordinary numbers, often hostile ones.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1e3..1e3f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => 1e300..1e308f64,
        1 => any::<f64>(),
    ]
}

/// A matrix of up to `max_rows` × `max_cols` values.
fn matrix(max_rows: usize, max_cols: usize) -> impl Strategy<Value = Array2<f64>> {
    (0..=max_rows, 0..=max_cols).prop_flat_map(|(r, c)| {
        prop::collection::vec(value(), r * c)
            .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
    })
}

/// Finite values, ordinary or extreme.
fn finite_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => -1e3..1e3f64,
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => 1e300..1e308f64,
        1 => Just(0.0),
    ]
}

/// Rows as a matrix, with at most one entry replaced by any value.
fn poisoned(
    rows: &[Vec<f64>],
    cols: usize,
    poison: Option<(prop::sample::Index, f64)>,
) -> Array2<f64> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let mut d = Array2::from_shape_vec((rows.len(), cols), flat).unwrap();
    if let (Some((i, v)), false) = (poison, d.is_empty()) {
        let k = i.index(d.len());
        d[[k / cols, k % cols]] = v;
    }
    d
}

fn fps() -> impl Strategy<Value = f64> {
    prop_oneof![8 => 1.0..240.0f64, 1 => Just(0.0), 1 => Just(-30.0), 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)]
}

fn bit_identical(a: ndarray::ArrayView2<'_, f64>, b: ndarray::ArrayView2<'_, f64>) -> bool {
    a.shape() == b.shape() && a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Forward kinematics, writers and preparation on a valid motion: never a panic, never a
/// non-finite number as `Ok`.
fn downstream_finite(m: &Motion, tolerance: f64, n: usize) {
    if let Ok(p) = fk::joint_positions_mm(m) {
        assert!(p.iter().all(|v| v.is_finite()), "FK returned a non-finite position");
    }
    for text in [amc::amc_string(m), bvh::bvh_string(m)].into_iter().flatten() {
        for tok in text.split_whitespace() {
            if let Ok(v) = tok.parse::<f64>() {
                assert!(v.is_finite(), "writer wrote `{tok}`");
            }
        }
    }
    if let Ok((r, sel)) = prepare::drop_constant_channels(m.data(), tolerance) {
        assert!(r.iter().all(|v| v.is_finite()));
        assert!(sel.restore(r.view()).is_ok());
    }
    for interp in [Interp::Linear, Interp::Cubic] {
        if let Ok(r) = prepare::resample_to_frames(m.data(), n, interp) {
            assert_eq!(r.nrows(), n);
            assert!(r.iter().all(|v| v.is_finite()), "resample returned a non-finite value");
        }
    }
    let cols: Vec<usize> = (0..m.n_channels()).collect();
    if let Ok((d, info)) = prepare::differentiate_channels(m.data(), &cols) {
        assert!(d.iter().all(|v| v.is_finite()));
        if let Ok(back) = info.integrate(d.view()) {
            assert!(back.iter().all(|v| v.is_finite()));
        }
    }
    let mut u = m.data().to_owned();
    if prepare::unwrap_angles(&mut u, &m.rotation_channels()).is_ok() {
        assert!(u.iter().all(|v| v.is_finite()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    #[test]
    fn motion_new_holds_exactly_the_finite_input(
        data in matrix(8, 5),
        extra_names in 0..2usize,
        fps in fps(),
    ) {
        let names: Vec<String> = (0..data.ncols() + extra_names).map(|i| format!("c{i}.rx")).collect();
        let valid = fps.is_finite() && fps > 0.0 && extra_names == 0
            && data.iter().all(|v| v.is_finite());
        match Motion::new(data.clone(), names, fps) {
            Ok(m) => {
                prop_assert!(valid);
                prop_assert!(bit_identical(m.data(), data.view()));
                // with_data follows the same rule.
                let again = m.with_data(data.clone()).unwrap();
                prop_assert!(bit_identical(again.data(), data.view()));
            }
            Err(e) => {
                prop_assert!(!valid);
                let ok_kind = matches!(
                    e,
                    Error::NonFiniteMotion { .. } | Error::Shape { .. } | Error::InvalidParameter { .. }
                );
                prop_assert!(ok_kind, "{}", e);
            }
        }
    }

    #[test]
    fn with_data_and_missing_masks_nan_and_fills_finite(data in matrix(10, 4)) {
        let names: Vec<String> = (0..data.ncols()).map(|i| format!("c{i}.TX")).collect();
        let template = Motion::new(Array2::zeros((0, data.ncols())), names, 30.0).unwrap();
        let has_inf = data.iter().any(|v| v.is_infinite());
        let empty_channel = data.nrows() > 0
            && data.columns().into_iter().any(|c| c.iter().all(|v| v.is_nan()));
        match template.with_data_and_missing(data.clone()) {
            Ok((m, mask)) => {
                prop_assert!(!has_inf && !empty_channel);
                prop_assert_eq!(&mask, &data.mapv(f64::is_nan));
                for (c, col) in data.columns().into_iter().enumerate() {
                    let observed: Vec<f64> = col.iter().copied().filter(|v| !v.is_nan()).collect();
                    let lo = observed.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = observed.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    for (t, &v) in col.iter().enumerate() {
                        let f = m.data()[[t, c]];
                        prop_assert!(f.is_finite());
                        if v.is_nan() {
                            prop_assert!(lo <= f && f <= hi, "placeholder {} outside [{}, {}]", f, lo, hi);
                        } else {
                            prop_assert_eq!(f.to_bits(), v.to_bits());
                        }
                    }
                }
            }
            Err(e) => {
                prop_assert!(has_inf || empty_channel, "{}", e);
                let ok_kind = matches!(e, Error::NonFiniteMotion { .. } | Error::NoObservedValue { .. });
                prop_assert!(ok_kind, "{}", e);
            }
        }
    }

    #[test]
    fn acclaim_motions_downstream_never_panic_or_go_non_finite(
        rows in prop::collection::vec(prop::collection::vec(finite_value(), 10), 0..6),
        poison in prop::option::of((any::<prop::sample::Index>(), value())),
        tolerance in value(),
        n in 0..12usize,
    ) {
        // 10 channels: the test skeleton's layout.
        let d = poisoned(&rows, 10, poison);
        let expect_ok = d.iter().all(|v| v.is_finite());
        let r = Motion::with_skeleton(d, skeleton(), 120.0);
        prop_assert_eq!(r.is_ok(), expect_ok);
        if let Ok(m) = r {
            downstream_finite(&m, tolerance, n);
            if let Ok(text) = amc::amc_string(&m) {
                let back = amc::parse_amc(&text, &skeleton(), 120.0, "back.amc");
                // A motion with no frames writes a file with no frames, which AMC refuses.
                if m.n_frames() > 0 {
                    prop_assert!(bit_identical(back.unwrap().data(), m.data()));
                }
            }
        }
    }

    #[test]
    fn bvh_motions_downstream_never_panic_or_go_non_finite(
        rows in prop::collection::vec(prop::collection::vec(finite_value(), 15), 0..6),
        poison in prop::option::of((any::<prop::sample::Index>(), value())),
        tolerance in value(),
        n in 0..12usize,
    ) {
        let base = bvh::parse_bvh(&bvh_text(), "t.bvh", &Default::default()).unwrap();
        let d = poisoned(&rows, 15, poison);
        let expect_ok = d.iter().all(|v| v.is_finite());
        let r = base.with_data(d);
        prop_assert_eq!(r.is_ok(), expect_ok);
        if let Ok(m) = r {
            downstream_finite(&m, tolerance, n);
            if let Ok(text) = bvh::bvh_string(&m) {
                let back = bvh::parse_bvh(&text, "back.bvh", &Default::default()).unwrap();
                prop_assert!(bit_identical(back.data(), m.data()));
            }
        }
    }
}
