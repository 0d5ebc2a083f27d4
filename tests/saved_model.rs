//! Saved models: an exact JSON round trip, one typed error per inconsistent part (every
//! case of the hardening issue), and a fuzz-style suite over mutated, truncated and
//! swapped JSON: loading never panics, and a model that loads predicts finite values or
//! returns an error.
#![cfg(feature = "serde")]

use std::sync::OnceLock;

use idrppo::fill::ChannelSelection;
use idrppo::idrppo::FORMAT_VERSION;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::{Error, Idrppo, Iterations, Model, TrainingSet};
use ndarray::Array2;
use proptest::prelude::*;
use serde_json::Value;

/// The moving channels of `m` without the root's horizontal translation.
fn pose_channels(m: &idrppo::motion::Motion) -> Array2<f64> {
    ChannelSelection::moving(m, 1e-9).unwrap().without_root_translation(m).select(m).unwrap()
}

struct Fixture {
    json: String,
    probe: Array2<f64>,
}

/// One small fitted model (with a gap and a type II motion), fitted once.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let mut wp = GaitParams::walk();
        wp.n_cycles = 1;
        let (walk, run) = walk_run_pair(&wp, &GaitParams::run()).unwrap();
        let (y1, y2) = (pose_channels(&walk), pose_channels(&run));
        let n = y1.nrows();
        let missing: Vec<bool> = (0..n).map(|t| (10..16).contains(&t)).collect();
        let model = Idrppo::builder()
            .latent_learning(Iterations::new(5, 5))
            .refit(Iterations::new(3, 5))
            .type2_mapping(Iterations::new(3, 5))
            .build()
            .unwrap()
            .fit(&TrainingSet::new(y1.clone()).with_missing(missing), Some(y2.view()))
            .unwrap();
        Fixture { json: model.to_json().unwrap(), probe: y1.slice(ndarray::s![..8, ..]).to_owned() }
    })
}

fn value() -> Value {
    serde_json::from_str(&fixture().json).unwrap()
}

fn load(v: &Value) -> idrppo::Result<Model> {
    Model::from_json(&serde_json::to_string(v).unwrap())
}

/// Drop the last `k` rows of the 2-D array at `path`.
fn drop_rows(v: &mut Value, path: &[&str], k: usize) {
    let a = at(v, path);
    let dim = a["dim"].as_array().unwrap().clone();
    let (r, c) = (dim[0].as_u64().unwrap() as usize, dim[1].as_u64().unwrap() as usize);
    a["dim"] = serde_json::json!([r - k, c]);
    let data = a["data"].as_array_mut().unwrap();
    data.truncate((r - k) * c);
}

/// Drop the last entry of the 1-D array at `path`.
fn drop_last(v: &mut Value, path: &[&str]) {
    let a = at(v, path);
    let n = a["dim"][0].as_u64().unwrap() as usize;
    a["dim"] = serde_json::json!([n - 1]);
    a["data"].as_array_mut().unwrap().pop();
}

fn at<'a>(v: &'a mut Value, path: &[&str]) -> &'a mut Value {
    path.iter().fold(v, |v, k| &mut v[*k])
}

fn assert_invalid(r: idrppo::Result<Model>, part: &str) {
    match r {
        Err(Error::InvalidModel { what, reason }) => {
            assert!(what.starts_with(part), "error names {what:?} ({reason}), expected {part:?}")
        }
        Err(other) => panic!("expected InvalidModel for {part}, got {other:?}"),
        Ok(_) => panic!("an inconsistent {part} loaded"),
    }
}

#[test]
fn json_round_trip_is_exact() {
    let f = fixture();
    let model = Model::from_json(&f.json).unwrap();
    assert_eq!(model.to_json().unwrap(), f.json, "save(load(json)) == json");
    let again = Model::from_json(&model.to_json().unwrap()).unwrap();
    assert_eq!(again.predict(), model.predict());
    assert_eq!(again.transfer(f.probe.view()).unwrap(), model.transfer(f.probe.view()).unwrap());
    assert!(model.report().is_none(), "fit reports are not saved");
    let v = value();
    assert_eq!(v["format_version"], FORMAT_VERSION);
}

#[test]
fn a_loaded_model_predicts_what_the_fitted_one_did() {
    let mut wp = GaitParams::walk();
    wp.n_cycles = 1;
    let (walk, run) = walk_run_pair(&wp, &GaitParams::run()).unwrap();
    let (y1, y2) = (pose_channels(&walk), pose_channels(&run));
    let missing: Vec<bool> = (0..y1.nrows()).map(|t| (12..18).contains(&t)).collect();
    let model = Idrppo::improved()
        .latent_learning(Iterations::new(4, 5))
        .refit(Iterations::new(2, 5))
        .type2_mapping(Iterations::new(2, 5))
        .build()
        .unwrap()
        .fit(&TrainingSet::new(y1.clone()).with_missing(missing), Some(y2.view()))
        .unwrap();
    let path = std::env::temp_dir().join(format!("idrppo_saved_{}.json", std::process::id()));
    model.save_json(&path).unwrap();
    let loaded = Model::load_json(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(loaded.predict(), model.predict(), "boundary correction recomputed exactly");
    assert_eq!(loaded.transfer(y1.view()).unwrap(), model.transfer(y1.view()).unwrap());
    assert_eq!(loaded.config(), model.config());
}

#[test]
fn g_weights_a_row_short() {
    let mut v = value();
    drop_rows(&mut v, &["g", "weights"], 1);
    assert_invalid(load(&v), "g");
}

#[test]
fn weights_x_of_the_wrong_size_are_refused() {
    // The dynamics weights are a cache rebuilt on load: a file carrying them is refused,
    // and a latent matrix that does not match the config's latent_dim is named.
    let mut v = value();
    v["f1"]["weights_x"] = serde_json::json!({"v": 1, "dim": [2, 2], "data": [1.0, 2.0, 3.0, 4.0]});
    assert!(matches!(load(&v), Err(Error::MalformedJson { .. })), "{:?}", load(&v).err());
    let mut v = value();
    v["config"]["gidrm"]["latent_dim"] = serde_json::json!(2);
    assert_invalid(load(&v), "f1");
}

#[test]
fn f1_mean_short() {
    let mut v = value();
    drop_last(&mut v, &["f1", "mean"]);
    assert_invalid(load(&v), "f1");
}

#[test]
fn f1_w_short() {
    let mut v = value();
    drop_last(&mut v, &["f1", "w"]);
    assert_invalid(load(&v), "f1");
}

#[test]
fn out_of_range_segment_starts() {
    let mut v = value();
    v["f1"]["segment_starts"] = serde_json::json!([0, 100000]);
    assert_invalid(load(&v), "f1");
    let mut v = value();
    v["f2"]["segment_starts"] = serde_json::json!([5]);
    assert_invalid(load(&v), "f2");
}

#[test]
fn short_missing_mask() {
    let mut v = value();
    v["f1"]["missing"].as_array_mut().unwrap().pop();
    assert_invalid(load(&v), "f1");
}

#[test]
fn negative_precision() {
    let mut v = value();
    v["f1"]["hyper"]["observation"]["precision"] = serde_json::json!(-1.0);
    assert_invalid(load(&v), "f1");
    let mut v = value();
    v["f2"]["hyper"]["dynamics"]["precision"] = serde_json::json!(0.0);
    assert_invalid(load(&v), "f2");
}

#[test]
fn latent_dim_zero() {
    let mut v = value();
    v["config"]["gidrm"]["latent_dim"] = serde_json::json!(0);
    assert_invalid(load(&v), "config");
    let mut v = value();
    let n = v["f1"]["latent"]["dim"][0].clone();
    v["f1"]["latent"] = serde_json::json!({"v": 1, "dim": [n, 0], "data": []});
    assert_invalid(load(&v), "f1");
}

#[test]
fn rbf_width_negative() {
    let mut v = value();
    v["g"]["width"] = serde_json::json!(-1.0);
    assert_invalid(load(&v), "g");
}

#[test]
fn unknown_version() {
    let mut v = value();
    // Version 1 files (written before the format carried inducing points) still load.
    v["format_version"] = serde_json::json!(1);
    assert!(load(&v).is_ok());
    v["format_version"] = serde_json::json!(99);
    assert!(matches!(load(&v), Err(Error::UnsupportedFormat { found: 99, supported: 2 })));
    let mut v = value();
    v.as_object_mut().unwrap().remove("format_version");
    assert!(matches!(load(&v), Err(Error::UnsupportedFormat { found: 0, .. })));
}

#[test]
fn malformed_json_says_where() {
    match Model::from_json("{not json") {
        Err(Error::MalformedJson { line: 1, column, message }) => {
            assert!(column >= 1, "{message}");
        }
        other => panic!("{other:?}"),
    }
    let truncated = &fixture().json[..fixture().json.len() / 2];
    assert!(matches!(Model::from_json(truncated), Err(Error::MalformedJson { .. })));
    let mut v = value();
    v["f1"].as_object_mut().unwrap().remove("w");
    assert!(matches!(load(&v), Err(Error::MalformedJson { .. })));
}

/// Every numeric leaf of the JSON, by path.
fn numeric_paths(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Number(_) => out.push(path.clone()),
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                numeric_paths(x, path, out);
                path.pop();
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                path.push(k.clone());
                numeric_paths(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at_path<'a>(v: &'a mut Value, path: &[String]) -> &'a mut Value {
    path.iter().fold(v, |v, k| match v {
        Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        other => &mut other[k.as_str()],
    })
}

/// The arrays that can be swapped with each other.
const ARRAYS: [&[&str]; 8] = [
    &["f1", "latent"],
    &["f1", "w"],
    &["f1", "mean"],
    &["f1", "y_observed"],
    &["f2", "latent"],
    &["f2", "w"],
    &["g", "centres"],
    &["g", "weights"],
];

fn check_loaded(json: &str) -> Result<(), TestCaseError> {
    if let Ok(model) = Model::from_json(json) {
        prop_assert!(model.predict().iter().all(|v| v.is_finite()), "completed motion not finite");
        if let Ok(out) = model.transfer(fixture().probe.view()) {
            prop_assert!(out.iter().all(|v| v.is_finite()), "transfer returned non-finite values");
        }
        if let Ok(x) = model.back_map(fixture().probe.view()) {
            prop_assert!(x.iter().all(|v| v.is_finite()));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_number_never_panics(pick in any::<prop::sample::Index>(),
                                     new in prop_oneof![
                                         Just(0.0), Just(-1.0), Just(1e300), Just(-1e300),
                                         Just(1e-300), Just(1e9), -10.0f64..10.0, Just(3.0)
                                     ]) {
        let mut v = value();
        let mut paths = Vec::new();
        numeric_paths(&v, &mut Vec::new(), &mut paths);
        let path = &paths[pick.index(paths.len())];
        *at_path(&mut v, path) = serde_json::json!(new);
        check_loaded(&serde_json::to_string(&v).unwrap())?;
    }

    #[test]
    fn a_truncated_file_never_panics(cut in 0.0f64..1.0) {
        let json = &fixture().json;
        let k = (cut * json.len() as f64) as usize;
        let r = Model::from_json(&json[..k]);
        prop_assert!(matches!(r, Err(Error::MalformedJson { .. }) | Err(Error::UnsupportedFormat { .. })), "{:?}", r.err());
    }

    #[test]
    fn swapped_arrays_never_panic(a in 0usize..ARRAYS.len(), b in 0usize..ARRAYS.len()) {
        let mut v = value();
        let x = at(&mut v, ARRAYS[a]).clone();
        let y = at(&mut v, ARRAYS[b]).clone();
        *at(&mut v, ARRAYS[a]) = y;
        *at(&mut v, ARRAYS[b]) = x;
        check_loaded(&serde_json::to_string(&v).unwrap())?;
    }

    #[test]
    fn a_removed_field_never_panics(pick in any::<prop::sample::Index>()) {
        let mut v = value();
        let mut paths = Vec::new();
        numeric_paths(&v, &mut Vec::new(), &mut paths);
        let path = &paths[pick.index(paths.len())];
        let (last, parent) = path.split_last().unwrap();
        match at_path(&mut v, parent) {
            Value::Array(a) => { a.remove(last.parse::<usize>().unwrap()); }
            Value::Object(o) => { o.remove(last); }
            _ => {}
        }
        check_loaded(&serde_json::to_string(&v).unwrap())?;
    }
}

/// One small sparse model (M = 12, a gap, a type II motion), saved once.
fn sparse_json() -> &'static (String, Array2<f64>) {
    static F: OnceLock<(String, Array2<f64>)> = OnceLock::new();
    F.get_or_init(|| {
        let mut wp = GaitParams::walk();
        wp.n_cycles = 1;
        let (walk, run) = walk_run_pair(&wp, &GaitParams::run()).unwrap();
        let (y1, y2) = (pose_channels(&walk), pose_channels(&run));
        let missing: Vec<bool> = (0..y1.nrows()).map(|t| (10..16).contains(&t)).collect();
        let model = Idrppo::builder()
            .latent_learning(Iterations::new(5, 5))
            .refit(Iterations::new(3, 5))
            .type2_mapping(Iterations::new(3, 5))
            .build()
            .unwrap()
            .with_approximation(idrppo::gidrm::Approximation::Sparse { inducing: 12 })
            .unwrap()
            .fit(&TrainingSet::new(y1.clone()).with_missing(missing), Some(y2.view()))
            .unwrap();
        (model.to_json().unwrap(), y1.slice(ndarray::s![..8, ..]).to_owned())
    })
}

#[test]
fn a_sparse_model_round_trips_bit_for_bit() {
    use idrppo::gidrm::Approximation;
    let (json, probe) = sparse_json();
    let model = Model::from_json(json).unwrap();
    assert_eq!(model.f1().approximation(), Approximation::Sparse { inducing: 12 });
    assert_eq!(model.f2().unwrap().approximation(), Approximation::Sparse { inducing: 12 });
    assert_eq!(&model.to_json().unwrap(), json, "save(load(json)) == json");
    let again = Model::from_json(&model.to_json().unwrap()).unwrap();
    assert_eq!(again.predict(), model.predict());
    assert_eq!(again.transfer(probe.view()).unwrap(), model.transfer(probe.view()).unwrap());
    let x = model.f1().latent().to_owned();
    let (a, b) = (model.f1().predict(x.view()).unwrap(), again.f1().predict(x.view()).unwrap());
    assert_eq!((a.mean, a.variance), (b.mean, b.variance));
}

#[test]
fn a_dense_model_without_the_inducing_field_loads_as_dense() {
    let v = value();
    assert!(v["f1"].get("inducing").is_none(), "a dense model writes no inducing field");
    let model = load(&v).unwrap();
    assert_eq!(model.f1().approximation(), idrppo::gidrm::Approximation::Dense);
    let mut with_null = v.clone();
    with_null["f1"]["inducing"] = Value::Null;
    assert_eq!(load(&with_null).unwrap().predict(), model.predict());
}

#[test]
fn inconsistent_inducing_points_are_refused() {
    let (json, _) = sparse_json();
    let v: Value = serde_json::from_str(json).unwrap();
    // a column short: M x (q - 1)
    let mut short = v.clone();
    let z = at(&mut short, &["f1", "inducing"]);
    let (m, q) = (z["dim"][0].as_u64().unwrap() as usize, z["dim"][1].as_u64().unwrap() as usize);
    z["dim"] = serde_json::json!([m, q - 1]);
    z["data"].as_array_mut().unwrap().truncate(m * (q - 1));
    assert_invalid(load(&short), "f1");
    // no rows
    let mut empty = v.clone();
    at(&mut empty, &["f2", "inducing"])["dim"] = serde_json::json!([0, q]);
    at(&mut empty, &["f2", "inducing"])["data"] = serde_json::json!([]);
    assert_invalid(load(&empty), "f2");
    // an overflowing value (JSON has no NaN)
    let mut huge = v.clone();
    at(&mut huge, &["f1", "inducing"])["data"][0] = serde_json::json!(1e200);
    assert_invalid(load(&huge), "f1");
    // a NaN written as null is malformed JSON for a number
    let mut nan = v;
    at(&mut nan, &["f1", "inducing"])["data"][0] = Value::Null;
    assert!(matches!(load(&nan), Err(Error::MalformedJson { .. })));
}

#[test]
fn a_model_saved_before_term_threads_loads_with_one_thread_and_a_bad_count_is_refused() {
    let v = value();
    assert_eq!(v["config"]["gidrm"]["term_threads"], serde_json::json!(1), "the field is written");
    let mut old = v.clone();
    assert!(old["config"]["gidrm"].as_object_mut().unwrap().remove("term_threads").is_some());
    let model = load(&old).unwrap();
    assert_eq!(model.config().gidrm().term_threads(), 1);
    assert_eq!(model.predict(), load(&v).unwrap().predict());
    for bad in [0, 3] {
        let mut w = v.clone();
        w["config"]["gidrm"]["term_threads"] = serde_json::json!(bad);
        assert_invalid(load(&w), "config");
    }
}
