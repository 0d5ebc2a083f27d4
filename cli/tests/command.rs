//! The `idrppo` binary run as a user runs it: on generated takes, and on the shared CMU
//! files when they are present (required when IDRPPO_REQUIRE_SHARED=1).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use idrppo::motion::generate::{self, GaitParams};
use idrppo::motion::{amc, bvh};

fn idrppo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_idrppo")).args(args).output().expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh folder under the target directory for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// A generated walk written as BVH.
fn generated_bvh(dir: &Path) -> PathBuf {
    let walk = generate::walk(&GaitParams::walk()).expect("generated walk");
    let path = dir.join("walk.bvh");
    bvh::write_bvh(&path, &walk).expect("write");
    path
}

fn shared_mocap() -> Option<PathBuf> {
    let dir = idrppo::shared::shared_dir().map(|d| d.join("data/mocap/cmu"));
    match dir {
        Some(d) if d.is_dir() => Some(d),
        _ if std::env::var_os("IDRPPO_REQUIRE_SHARED").is_some() => {
            panic!("IDRPPO_REQUIRE_SHARED is set but the shared CMU data is missing")
        }
        _ => None,
    }
}

#[test]
fn inspect_prints_frames_rate_channels_and_cycles() {
    let dir = scratch("inspect");
    let path = generated_bvh(&dir);
    let o = idrppo(&["inspect", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let walk = generate::walk(&GaitParams::walk()).unwrap();
    assert!(out.contains(&format!("frames:   {}", walk.n_frames())), "{out}");
    assert!(out.contains("fps:      30"), "{out}");
    assert!(out.contains("gait cycles (Left foot): "), "{out}");
    assert!(!out.contains("none found"), "a generated walk has cycles: {out}");
}

#[test]
fn convert_bvh_to_amc_is_refused_with_the_fix_and_amc_to_bvh_round_trips() {
    let dir = scratch("convert");
    let walk = generate::walk(&GaitParams::walk()).unwrap();
    let amc_path = dir.join("walk.amc");
    amc::write_amc(&amc_path, &walk).unwrap();
    let bvh_path = generated_bvh(&dir);
    let o = idrppo(&["convert", bvh_path.to_str().unwrap(), dir.join("x.amc").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("write a .bvh file instead"), "{}", stderr(&o));
    // AMC without its skeleton: a user error naming the fix.
    let o = idrppo(&["convert", amc_path.to_str().unwrap(), dir.join("y.bvh").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--skeleton"), "{}", stderr(&o));
}

#[test]
fn score_prints_mean_and_max_lines_and_is_zero_on_identical_takes() {
    let dir = scratch("score");
    let path = generated_bvh(&dir);
    let p = path.to_str().unwrap();
    let o = idrppo(&["score", p, p, "--frames", "10..20"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let mean = out.lines().find(|l| l.starts_with("mean")).expect("a line starting with mean");
    let max = out.lines().find(|l| l.starts_with("max")).expect("a line starting with max");
    assert!(mean.starts_with("mean 0.000 mm absolute"), "{mean}");
    assert!(max.starts_with("max 0.000 mm absolute"), "{max}");
}

#[test]
fn score_measures_a_changed_frame() {
    let dir = scratch("score_changed");
    let walk = generate::walk(&GaitParams::walk()).unwrap();
    let truth = dir.join("truth.bvh");
    bvh::write_bvh(&truth, &walk).unwrap();
    let mut data = walk.data().to_owned();
    data[[15, 0]] += 100.0; // the root moves 100 units in x at frame 15
    let changed = dir.join("changed.bvh");
    bvh::write_bvh(&changed, &walk.with_data(data).unwrap()).unwrap();
    let o = idrppo(&[
        "score",
        truth.to_str().unwrap(),
        changed.to_str().unwrap(),
        "--frames",
        "15..16",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let mean = out.lines().find(|l| l.starts_with("mean")).unwrap();
    let abs: f64 = mean.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(abs > 1.0, "a moved root is an absolute error: {mean}");
    assert!(mean.contains(" 0.000 mm root-relative"), "the pose itself is unchanged: {mean}");
}

#[test]
fn user_errors_exit_1_and_usage_errors_exit_2() {
    let dir = scratch("errors");
    let path = generated_bvh(&dir);
    let p = path.to_str().unwrap();
    let o = idrppo(&["inspect", dir.join("absent.bvh").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("absent.bvh"), "{}", stderr(&o));
    let o = idrppo(&["inspect", dir.join("notes.txt").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(".bvh"), "{}", stderr(&o));
    let o = idrppo(&["score", p, p, "--frames", "10..100000"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("outside the take"), "{}", stderr(&o));
    let o = idrppo(&["score", p, p, "--frames", "20..10"]);
    assert_eq!(o.status.code(), Some(2), "an empty range is a usage error");
    let o = idrppo(&["score", p, p, "--frames", "ten..20"]);
    assert_eq!(o.status.code(), Some(2));
    let o = idrppo(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn real_files_inspect_and_convert() {
    let Some(cmu) = shared_mocap() else { return };
    let dir = scratch("real");
    let bvh16 = cmu.join("16/16_15.bvh");
    let o = idrppo(&["inspect", bvh16.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("frames:   471"), "{}", stdout(&o));
    let asf = cmu.join("35/35.asf");
    let amc35 = cmu.join("35/derived-30fps/35_02.30fps.amc");
    let out = dir.join("35_02.bvh");
    let o = idrppo(&[
        "convert",
        "--skeleton",
        asf.to_str().unwrap(),
        amc35.to_str().unwrap(),
        out.to_str().unwrap(),
        "--fps",
        "30",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let back = bvh::read_bvh(&out).unwrap();
    assert_eq!(back.n_frames(), 102);
    assert_eq!(back.fps(), 30.0);
}

/// A generated walk (30 fps, a little noise) written as BVH, and the motion.
fn generated_walk_bvh(dir: &Path, name: &str) -> (PathBuf, idrppo::motion::Motion) {
    let walk = generate::walk(&GaitParams { noise_deg: 0.3, ..GaitParams::walk() }).unwrap();
    let path = dir.join(name);
    bvh::write_bvh(&path, &walk).unwrap();
    (path, walk)
}

/// The absolute mean error `idrppo score` prints.
fn scored_mean(truth: &Path, filled: &Path, frames: &str) -> f64 {
    let o =
        idrppo(&["score", truth.to_str().unwrap(), filled.to_str().unwrap(), "--frames", frames]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let mean = out.lines().find(|l| l.starts_with("mean")).unwrap();
    mean.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn fill_writes_observed_frames_unchanged_and_beats_linear_on_a_long_gap() {
    let dir = scratch("fill");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let t = truth.to_str().unwrap();
    let model_out = dir.join("model.bvh");
    let report = dir.join("report.json");
    let sd = dir.join("sd.csv");
    let o = idrppo(&[
        "fill",
        t,
        "--missing",
        "40..64",
        "--out",
        model_out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--sd",
        sd.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // whole missing frames filled by the model carry an sd: 0 on observed frames,
    // positive somewhere on every gap frame
    sd_rows_positive_on(&sd, 40..64);
    let linear_out = dir.join("linear.bvh");
    let o = idrppo(&[
        "fill",
        "--method",
        "linear",
        t,
        "--out",
        linear_out.to_str().unwrap(),
        "--missing",
        "40..64",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let a = bvh::read_bvh(&truth).unwrap();
    let b = bvh::read_bvh(&model_out).unwrap();
    assert_eq!(a.n_frames(), b.n_frames());
    for f in (0..40).chain(64..a.n_frames()) {
        assert_eq!(a.data().row(f), b.data().row(f), "observed frame {f} changed");
    }
    let model = scored_mean(&truth, &model_out, "40..64");
    let linear = scored_mean(&truth, &linear_out, "40..64");
    assert!(model < linear, "model {model} mm should beat linear {linear} mm on a 24-frame gap");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["gaps"].as_array().map(Vec::len), Some(1), "{json}");
    assert_eq!(json["gaps"][0]["gap"]["start"], 40);
    assert!(json["uncertainty"].as_array().is_some_and(|u| !u.is_empty()), "{json}");
    // a linear fill says nothing about its error: --sd is refused before any work
    let r = idrppo(&[
        "fill",
        "--method",
        "linear",
        t,
        "--out",
        linear_out.to_str().unwrap(),
        "--missing",
        "40..64",
        "--sd",
        sd.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    assert!(stderr(&r).contains("--sd"), "{}", stderr(&r));
}

/// The rows of the text of an `--sd` CSV (its header skipped).
fn sd_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

/// The rows of an `--sd` CSV, checked: finite and non-negative, and
/// positive somewhere exactly on the frames of `gap`.
fn sd_rows_positive_on(sd: &Path, gap: Range<usize>) -> Vec<Vec<f64>> {
    let rows = sd_rows(&std::fs::read_to_string(sd).unwrap());
    for (f, row) in rows.iter().enumerate() {
        assert!(row.iter().all(|v| v.is_finite() && *v >= 0.0), "sd row {f}: {row:?}");
        let positive = row.iter().any(|v| *v > 0.0);
        assert_eq!(positive, gap.contains(&f), "sd row {f}: {row:?}");
    }
    rows
}

#[test]
fn fill_by_auto_writes_its_sd_and_the_reports_uncertainty() {
    let dir = scratch("fill_auto_sd");
    let (truth, walk) = generated_walk_bvh(&dir, "walk.bvh");
    let (out, report, sd) = (dir.join("auto.bvh"), dir.join("report.json"), dir.join("sd.csv"));
    let (r, s) = (report.to_str().unwrap(), sd.to_str().unwrap());
    let o = fill_file(&truth, "40..64", &out, &["--method", "auto", "--report", r, "--sd", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(sd_rows_positive_on(&sd, 40..64).len(), walk.n_frames());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert!(json["uncertainty"].as_array().is_some_and(|u| !u.is_empty()), "{json}");
    assert!(json["gaps"][0]["auto"]["simulated"].as_array().is_some_and(|s| !s.is_empty()));
}

#[test]
fn fill_takes_rows_of_nan_as_gaps() {
    let dir = scratch("fill_nan");
    let (truth, walk) = generated_walk_bvh(&dir, "walk.bvh");
    // Frames 30..36 as rows of NaN in the file's motion section.
    let text = std::fs::read_to_string(&truth).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let first = lines.iter().position(|l| l.starts_with("Frame Time")).unwrap() + 1;
    let n_channels = bvh::read_bvh(&truth).unwrap().n_channels();
    assert!(n_channels >= walk.n_channels());
    let nan_row = vec!["nan"; n_channels].join(" ");
    let holed: Vec<String> =
        lines
            .iter()
            .enumerate()
            .map(|(i, l)| {
                if (first + 30..first + 36).contains(&i) {
                    nan_row.clone()
                } else {
                    l.to_string()
                }
            })
            .collect();
    let holed_path = dir.join("holed.bvh");
    std::fs::write(&holed_path, holed.join("\n") + "\n").unwrap();
    let out = dir.join("filled.bvh");
    let o = idrppo(&[
        "fill",
        holed_path.to_str().unwrap(),
        "--method",
        "spline",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let filled = bvh::read_bvh(&out).unwrap();
    assert!(filled.data().iter().all(|v| v.is_finite()));
    let err = scored_mean(&truth, &out, "30..36");
    assert!(err < 30.0, "a 6-frame spline fill is close to the truth: {err} mm");
}

#[test]
fn fill_an_occluded_arm_writes_observed_values_unchanged_and_the_sd() {
    let dir = scratch("fill_arm");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let out = dir.join("arm.bvh");
    let sd = dir.join("sd.csv");
    let report = dir.join("report.json");
    let o = idrppo(&[
        "fill",
        truth.to_str().unwrap(),
        "--missing",
        "40..80:lhumerus,lradius,lwrist,lhand",
        "--missing",
        "55..60",
        "--out",
        out.to_str().unwrap(),
        "--sd",
        sd.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = bvh::read_bvh(&truth).unwrap();
    let b = bvh::read_bvh(&out).unwrap();
    let arm: Vec<usize> = (0..a.n_channels())
        .filter(|&c| {
            ["lhumerus", "lradius", "lwrist", "lhand"]
                .iter()
                .any(|j| a.channel_names()[c].starts_with(&format!("{j}.")))
        })
        .collect();
    assert!(!arm.is_empty(), "{:?}", a.channel_names());
    for f in (0..40).chain(80..a.n_frames()) {
        assert_eq!(a.data().row(f), b.data().row(f), "observed frame {f} changed");
    }
    let other = (0..a.n_channels()).find(|c| !arm.contains(c)).unwrap();
    assert_eq!(a.data()[[45, other]], b.data()[[45, other]], "an observed channel changed");
    let text = std::fs::read_to_string(&sd).unwrap();
    assert_eq!(text.lines().count(), a.n_frames() + 1);
    let row: Vec<f64> =
        text.lines().nth(1 + 70).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    // constant channels hold their value (sd 0); every moving arm channel has an sd
    let moving: Vec<usize> = arm
        .iter()
        .copied()
        .filter(|&c| {
            let col = a.data().column(c).to_vec();
            col.iter().fold(f64::MIN, |m, v| m.max(*v))
                - col.iter().fold(f64::MAX, |m, v| m.min(*v))
                > 1e-9
        })
        .collect();
    assert!(!moving.is_empty());
    assert!(moving.iter().all(|&c| row[c] > 0.0), "sd of the filled arm at frame 70: {row:?}");
    // the report's summary per gap and channel agrees with the CSV
    let sds: Vec<Vec<f64>> = sd_rows(&text);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let summary = json["uncertainty"].as_array().expect("an uncertainty summary");
    let names = a.channel_names();
    for &c in &moving {
        let entry = summary
            .iter()
            .find(|e| e["channel"] == names[c].as_str() && e["gap"]["start"] == 40)
            .unwrap_or_else(|| panic!("no summary of {}: {summary:?}", names[c]));
        let col: Vec<f64> = (40..80).map(|t| sds[t][c]).collect();
        let max = col.iter().fold(0.0_f64, |m, v| m.max(*v));
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        assert_eq!(entry["frames"], 40);
        assert!((entry["max"].as_f64().unwrap() - max).abs() < 1e-5, "{entry}");
        assert!((entry["mean"].as_f64().unwrap() - mean).abs() < 1e-5, "{entry}");
        let at = entry["max_frame"].as_u64().unwrap() as usize;
        assert!((sds[at][c] - max).abs() < 1e-5, "{entry}");
    }
    let r = idrppo(&[
        "fill",
        truth.to_str().unwrap(),
        "--missing",
        "40..80:nose",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("nose"), "{}", stderr(&r));
}

#[test]
fn fill_user_errors_name_the_problem_and_exit_1() {
    let dir = scratch("fill_errors");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let t = truth.to_str().unwrap();
    let out = dir.join("out.bvh");
    let o = out.to_str().unwrap();
    let r = idrppo(&["fill", t, "--missing", "0..10", "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("edge"), "a gap at the start: {}", stderr(&r));
    let r = idrppo(&["fill", t, "--missing", "100..100000", "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("outside the take"), "{}", stderr(&r));
    let r = idrppo(&["fill", t, "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("nothing to fill"), "{}", stderr(&r));
    let r = idrppo(&["fill", t, "--missing", "40..50", "--out", o, "--working-fps", "0"]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("working"), "{}", stderr(&r));
    let r = idrppo(&["fill", t, "--missing", "40..50", "--out", o, "--method", "magic"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(!out.exists(), "no output file after an error");
}

/// A generated walk and jog written as BVH in `dir`, with the walk.
fn walk_and_jog_bvh(dir: &Path) -> (PathBuf, PathBuf, idrppo::motion::Motion) {
    let walk = generate::walk(&GaitParams::walk()).unwrap();
    let jog = generate::run(&GaitParams::run()).unwrap();
    let (w, j) = (dir.join("walk.bvh"), dir.join("jog.bvh"));
    bvh::write_bvh(&w, &walk).unwrap();
    bvh::write_bvh(&j, &jog).unwrap();
    (w, j, walk)
}

/// `idrppo transfer --from W --to J W --out OUT` with `extra` arguments: the generated
/// walk turned into running by a model learned from it and the jog.
fn transfer_walk(w: &Path, j: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "transfer",
        "--from",
        w.to_str().unwrap(),
        "--to",
        j.to_str().unwrap(),
        w.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    idrppo(&args)
}

#[test]
fn transfer_of_a_generated_walk_runs_at_the_jog_cadence() {
    let dir = scratch("transfer");
    let (w, j, walk) = walk_and_jog_bvh(&dir);
    let out = dir.join("running.bvh");
    let o = transfer_walk(&w, &j, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let running = bvh::read_bvh(&out).unwrap();
    // 33-frame walking cycles retimed to 21-frame running cycles.
    let expected = walk.n_frames() as f64 * 21.0 / 33.0;
    assert!(
        (running.n_frames() as f64 - expected).abs() <= 3.0,
        "{} frames, expected about {expected:.0}",
        running.n_frames()
    );
    let o = transfer_walk(&w, &j, &out, &["--keep-timing"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(bvh::read_bvh(&out).unwrap().n_frames(), walk.n_frames());
}

#[test]
fn transfer_pairing_each_cycle_pairs_every_cycle_once_and_bad_values_are_usage_errors() {
    let dir = scratch("transfer_pairing");
    let (w, j, _) = walk_and_jog_bvh(&dir);
    let (out, report) = (dir.join("running.bvh"), dir.join("report.json"));
    let run = |pairing: &str| {
        transfer_walk(&w, &j, &out, &["--pairing", pairing, "--report", report.to_str().unwrap()])
    };
    let o = run("each-cycle");
    assert!(o.status.success(), "{}", stderr(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let count =
        |k: &str| json[k].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum::<u64>();
    let (n1, n2) = (count("type1_cycles"), count("type2_cycles"));
    let pairs = json["pairs"].as_array().expect("pairs in the report").len() as u64;
    assert!(n1 > 1 && n2 > 1, "{n1} walk and {n2} jog cycles");
    assert_eq!(pairs, n1.max(n2), "each cycle once: max({n1}, {n2}) pairs");
    for bad in ["0", "most"] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "--pairing {bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("each-cycle"), "{}", stderr(&o));
    }
}

#[test]
fn real_files_fill_and_transfer() {
    let Some(cmu) = shared_mocap() else { return };
    let dir = scratch("real_fill");
    let asf = cmu.join("35/35.asf");
    let s = asf.to_str().unwrap();
    let take = cmu.join("35/derived-30fps/35_02.30fps.amc");
    let out = dir.join("35_02.filled.amc");
    let o = idrppo(&[
        "fill",
        "--skeleton",
        s,
        "--fps",
        "30",
        take.to_str().unwrap(),
        "--missing",
        "40..70",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = idrppo(&[
        "score",
        "--skeleton",
        s,
        "--fps",
        "30",
        take.to_str().unwrap(),
        out.to_str().unwrap(),
        "--frames",
        "40..70",
    ]);
    let mean: f64 = stdout(&r)
        .lines()
        .find(|l| l.starts_with("mean"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap();
    assert!(mean < 60.0, "a 1-s gap of a real walk: {mean} mm");
    let jog = cmu.join("35/derived-30fps/35_19.30fps.amc");
    let running = dir.join("35_03.running.bvh");
    let o = idrppo(&[
        "transfer",
        "--skeleton",
        s,
        "--fps",
        "30",
        "--from",
        take.to_str().unwrap(),
        "--to",
        jog.to_str().unwrap(),
        cmu.join("35/derived-30fps/35_03.30fps.amc").to_str().unwrap(),
        "--out",
        running.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        bvh::read_bvh(&running).unwrap().n_frames() < 107,
        "retimed to the jog's shorter cycles"
    );
    // A 120-fps BVH of another person fills too (working rate 30 fps).
    let bvh16 = cmu.join("16/16_15.bvh");
    let out16 = dir.join("16_15.filled.bvh");
    let o = idrppo(&[
        "fill",
        bvh16.to_str().unwrap(),
        "--missing",
        "200..260",
        "--out",
        out16.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn evaluate_gapfill_writes_tables_and_figures_and_names_a_missing_folder() {
    let dir = scratch("evaluate");
    let o = idrppo(&[
        "evaluate",
        "gapfill",
        "--data",
        dir.join("absent").to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--subjects",
        "16",
        "--lengths",
        "5",
        "--gaps",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("absent"), "{}", stderr(&o));
    let Some(cmu) = shared_mocap() else { return };
    let o = idrppo(&[
        "evaluate",
        "gapfill",
        "--data",
        cmu.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--subjects",
        "16",
        "--lengths",
        "5,10",
        "--gaps",
        "2",
        "--methods",
        "linear,spline",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(dir.join("gapfill_16.md")).unwrap();
    assert!(md.contains("| natural spline |"), "{md}");
    assert!(dir.join("gapfill_16.tsv").exists());
    assert!(dir.join("gapfill_16_error_vs_length.svg").exists());
    let o = idrppo(&["evaluate", "gapfill", "--methods", "magic", "--out", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unknown method 'magic'"), "{}", stderr(&o));
}

#[test]
fn inducing_fits_the_model_sparse_and_bad_values_name_the_fix() {
    let dir = scratch("fill_sparse");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let t = truth.to_str().unwrap();
    let out = dir.join("sparse.bvh");
    let o = out.to_str().unwrap();
    let r = idrppo(&["fill", t, "--missing", "40..64", "--out", o, "--inducing", "30"]);
    assert!(r.status.success(), "{}", stderr(&r));
    let (a, b) = (bvh::read_bvh(&truth).unwrap(), bvh::read_bvh(&out).unwrap());
    for f in (0..40).chain(64..a.n_frames()) {
        assert_eq!(a.data().row(f), b.data().row(f), "observed frame {f} changed");
    }
    assert!(b.data().iter().all(|v| v.is_finite()));
    assert!(scored_mean(&truth, &out, "40..64").is_finite());
    // The same fill dense: were --inducing ignored, the gap frames would be identical.
    let dense = dir.join("dense.bvh");
    let r = idrppo(&["fill", t, "--missing", "40..64", "--out", dense.to_str().unwrap()]);
    assert!(r.status.success(), "{}", stderr(&r));
    let d = bvh::read_bvh(&dense).unwrap();
    assert!((40..64).any(|f| d.data().row(f) != b.data().row(f)), "--inducing 30 had no effect");
    std::fs::remove_file(&dense).ok();
    std::fs::remove_file(&out).ok();
    let r = idrppo(&["fill", t, "--missing", "40..64", "--out", o, "--inducing", "0"]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("inducing"), "{}", stderr(&r));
    let r = idrppo(&[
        "fill",
        t,
        "--missing",
        "40..64",
        "--out",
        o,
        "--method",
        "spline",
        "--inducing",
        "20",
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("--inducing"), "{}", stderr(&r));
    assert!(!out.exists(), "no output file after an error");
    // Two term threads: the same file as one thread (bitwise the same fit).
    let two = dir.join("two.bvh");
    let (tw, x) = (two.to_str().unwrap(), ["--inducing", "30", "--term-threads", "2"]);
    let r = idrppo(&["fill", t, "--missing", "40..64", "--out", tw, x[0], x[1], x[2], x[3]]);
    assert!(r.status.success(), "{}", stderr(&r));
    let r = idrppo(&["fill", t, "--missing", "40..64", "--out", o, "--inducing", "30"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(bvh::read_bvh(&two).unwrap().data(), bvh::read_bvh(&out).unwrap().data());
    std::fs::remove_file(&two).ok();
    std::fs::remove_file(&out).ok();
    for bad in [["--term-threads", "2"], ["--term-threads", "3"]] {
        let extra: &[&str] = if bad[1] == "3" { &["--inducing", "30"] } else { &[] };
        let args =
            [&["fill", t, "--missing", "40..64", "--out", o, bad[0], bad[1]], extra].concat();
        let r = idrppo(&args);
        assert_eq!(r.status.code(), Some(1));
        assert!(stderr(&r).contains("term"), "{}", stderr(&r));
    }
    let help = idrppo(&["fill", "--help"]);
    assert!(stdout(&help).contains("--inducing <M>"), "{}", stdout(&help));
    let walk = generate::walk(&GaitParams::walk()).unwrap();
    let jog = generate::run(&GaitParams::run()).unwrap();
    let (w, j) = (dir.join("walk.bvh"), dir.join("jog.bvh"));
    bvh::write_bvh(&w, &walk).unwrap();
    bvh::write_bvh(&j, &jog).unwrap();
    let moved = dir.join("running.bvh");
    let (w, j, m) = (w.to_str().unwrap(), j.to_str().unwrap(), moved.to_str().unwrap());
    let r = idrppo(&["transfer", "--from", w, "--to", j, w, "--out", m, "--inducing", "40"]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(bvh::read_bvh(&moved).unwrap().data().iter().all(|v| v.is_finite()));
}

/// Another generated walk (seed 7, `phase` of the cycle) written to `dir/other.bvh`.
fn other_walk_bvh(dir: &Path, phase: f64) -> PathBuf {
    let other =
        generate::walk(&GaitParams { noise_deg: 0.3, seed: 7, phase, ..GaitParams::walk() })
            .expect("another generated walk");
    let path = dir.join("other.bvh");
    bvh::write_bvh(&path, &other).unwrap();
    path
}

/// `idrppo fill TRUTH --missing MISSING --out OUT` and `extra` arguments.
fn fill_file(truth: &Path, missing: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args =
        vec!["fill", truth.to_str().unwrap(), "--missing", missing, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    idrppo(&args)
}

#[test]
fn fill_learns_from_another_take_and_refuses_the_filled_take_itself() {
    let dir = scratch("fill_train_take");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let other_path = other_walk_bvh(&dir, 0.0);
    let fill = |extra: &[&str], out: &Path| {
        let mut args = vec!["--no-sd-check"];
        args.extend_from_slice(extra);
        fill_file(&truth, "40..80:lhumerus,lradius,lwrist,lhand", out, &args)
    };
    let (alone, with_take) = (dir.join("alone.bvh"), dir.join("with_take.bvh"));
    let o = fill(&[], &alone);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fill(&["--train-take", other_path.to_str().unwrap()], &with_take);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (bvh::read_bvh(&alone).unwrap(), bvh::read_bvh(&with_take).unwrap());
    assert!(b.data().iter().all(|v| v.is_finite()));
    assert_eq!(a.data().row(10), b.data().row(10), "observed frames are written back");
    assert_ne!(a.data(), b.data(), "the other take changed nothing: --train-take was ignored");
    // the filled take itself is not another recording
    let o = fill(&["--train-take", truth.to_str().unwrap()], &dir.join("self.bvh"));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("training_takes"), "{}", stderr(&o));
    assert!(stderr(&o).contains("take 0 = "), "the take's file is named: {}", stderr(&o));
}

#[test]
fn fill_learns_from_another_take_on_whole_missing_frames_with_model_and_auto() {
    let dir = scratch("fill_train_take_whole");
    let short = generate::walk(&GaitParams { noise_deg: 0.3, n_cycles: 2, ..GaitParams::walk() })
        .expect("a short generated walk");
    let truth = dir.join("short.bvh");
    bvh::write_bvh(&truth, &short).unwrap();
    let other_path = other_walk_bvh(&dir, 0.3);
    let fill = |extra: &[&str], out: &Path| fill_file(&truth, "25..37", out, extra);
    let take = other_path.to_str().unwrap();
    for method in ["improved", "auto"] {
        let (alone, with) =
            (dir.join(format!("{method}_alone.bvh")), dir.join(format!("{method}_with.bvh")));
        let o = fill(&["--method", method], &alone);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let o = fill(&["--method", method, "--train-take", take], &with);
        assert!(o.status.success(), "{method} with --train-take: {}", stderr(&o));
        let (a, b) = (bvh::read_bvh(&alone).unwrap(), bvh::read_bvh(&with).unwrap());
        assert!(b.data().iter().all(|v| v.is_finite()));
        assert_eq!(a.data().row(10), b.data().row(10), "observed frames are written back");
        if method == "improved" {
            assert_ne!(
                a.data(),
                b.data(),
                "the other take changed nothing: --train-take was ignored"
            );
        }
    }
    for method in ["spline", "linear"] {
        let o = fill(&["--method", method, "--train-take", take], &dir.join("refused.bvh"));
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("--train-take"), "the fix names the option: {}", stderr(&o));
    }
}

#[test]
fn fill_restarts_is_the_librarys_several_start_fit_and_refuses_bad_counts() {
    use idrppo::fill::{FillMethod, Filler, Gaps};
    let dir = scratch("fill_restarts");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let three = dir.join("three.bvh");
    let o = fill_file(&truth, "40..64", &three, &["--restarts", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The same fill through the library: the command's file is its result, written.
    let input = bvh::read_bvh(&truth).unwrap();
    let config = idrppo::Idrppo::improved().restarts(3).build().unwrap();
    let filler = Filler::builder().method(FillMethod::Model(config)).build().unwrap();
    let gap = std::slice::from_ref(&(40..64));
    let gaps = Gaps::new(input.n_frames(), gap).unwrap();
    let library = dir.join("library.bvh");
    bvh::write_bvh(&library, &filler.fill(&input, &gaps).unwrap().motion).unwrap();
    assert_eq!(bvh::read_bvh(&three).unwrap().data(), bvh::read_bvh(&library).unwrap().data());
    for (bad, method) in [("0", "improved"), ("17", "auto"), ("2", "spline")] {
        let r = fill_file(&truth, "40..64", &three, &["--restarts", bad, "--method", method]);
        assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
        assert!(stderr(&r).contains("--restarts"), "{}", stderr(&r));
    }
}

#[test]
fn fill_validation_restarts_fit_autos_simulated_gaps_from_that_many_starts() {
    use idrppo::fill::{AutoFill, FillMethod, Filler, Gaps};
    let dir = scratch("fill_validation_restarts");
    let (truth, _) = generated_walk_bvh(&dir, "walk.bvh");
    let (out, report) = (dir.join("three.bvh"), dir.join("three.json"));
    let args = ["--method", "auto", "--restarts", "3", "--validation-restarts", "3", "--report"];
    let mut args = args.to_vec();
    args.push(report.to_str().unwrap());
    let o = fill_file(&truth, "40..64", &out, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    // The library's auto with the same starts: the command's file is its result and its
    // report's per-simulation model errors are the library's.
    let input = bvh::read_bvh(&truth).unwrap();
    let gaps = Gaps::new(input.n_frames(), std::slice::from_ref(&(40..64))).unwrap();
    let library = |validation: usize| {
        let auto = AutoFill::builder().final_restarts(3).validation_restarts(validation);
        let filler = Filler::builder().method(FillMethod::Auto(auto.build().unwrap()));
        filler.build().unwrap().fill(&input, &gaps).unwrap()
    };
    let (three, one) = (library(3), library(1));
    let written = dir.join("library.bvh");
    bvh::write_bvh(&written, &three.motion).unwrap();
    assert_eq!(bvh::read_bvh(&out).unwrap().data(), bvh::read_bvh(&written).unwrap().data());
    let errors = |f: &idrppo::fill::Filled| -> Vec<f64> {
        f.report.gaps[0].auto.as_ref().unwrap().per_simulation.iter().map(|p| p.model).collect()
    };
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let from_json: Vec<f64> = json["gaps"][0]["auto"]["per_simulation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["model"].as_f64().unwrap())
        .collect();
    assert_eq!(from_json, errors(&three));
    // One start measures other errors here, so a flag that did not reach the validation
    // would fail the line above.
    assert_ne!(errors(&three), errors(&one), "one and three starts measured alike");
    // --thorough is the library's AutoFill::thorough(): the same file as the flags above.
    let thorough = dir.join("thorough.bvh");
    let o = fill_file(&truth, "40..64", &thorough, &["--method", "auto", "--thorough"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(bvh::read_bvh(&thorough).unwrap().data(), bvh::read_bvh(&written).unwrap().data());
    // Refused: with another method (the command's check, status 1) and beside the flags
    // it replaces (clap's conflict, a usage error, status 2).
    let refusals: [(&[&str], i32); 3] = [
        (&["--thorough", "--method", "spline"], 1),
        (&["--thorough", "--method", "auto", "--restarts", "2"], 2),
        (&["--thorough", "--method", "auto", "--validation-restarts", "2"], 2),
    ];
    for (refused, status) in refusals {
        let r = fill_file(&truth, "40..64", &out, refused);
        assert_eq!(r.status.code(), Some(status), "{refused:?}: {}", stderr(&r));
        assert!(stderr(&r).contains("--thorough"), "{}", stderr(&r));
    }
    for (bad, method) in [("2", "improved"), ("17", "auto"), ("0", "auto")] {
        let r =
            fill_file(&truth, "40..64", &out, &["--validation-restarts", bad, "--method", method]);
        assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
        assert!(stderr(&r).contains("--validation-restarts"), "{}", stderr(&r));
    }
}
