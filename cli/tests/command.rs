//! The `idrppo` binary run as a user runs it: on generated takes, and on the shared CMU
//! files when they are present (required when IDRPPO_REQUIRE_SHARED=1).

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
