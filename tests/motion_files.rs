//! Motion readers, writers and forward kinematics on the real CMU files in the shared
//! folder (`data/mocap`). Each test skips when the data is missing.

mod common;

use std::path::{Path, PathBuf};

use idrppo::motion::{amc, asf, bvh, fk};

fn mocap() -> Option<PathBuf> {
    common::shared_or_skip("data/mocap/MANIFEST.tsv").map(|p| p.parent().unwrap().to_path_buf())
}

/// (relative path, fps, frames) for every asf/amc/bvh row of the manifest.
fn manifest(root: &Path) -> Vec<(String, String, Option<usize>)> {
    let text = std::fs::read_to_string(root.join("MANIFEST.tsv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cp, cf, cn) = (col("path"), col("fps"), col("frames"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            (f[cp].to_string(), f[cf].to_string(), f[cn].parse().ok())
        })
        .filter(|(p, _, _)| p.ends_with(".asf") || p.ends_with(".amc") || p.ends_with(".bvh"))
        .collect()
}

/// The ASF of an AMC: the `NN.asf` of the subject folder (`cmu/35/35.asf` also for
/// `cmu/35/derived-30fps/*.amc`).
fn skeleton_for(root: &Path, amc_rel: &str) -> PathBuf {
    let parts: Vec<&str> = amc_rel.split('/').collect();
    root.join(parts[0]).join(parts[1]).join(format!("{}.asf", parts[1]))
}

#[test]
fn every_manifest_file_parses_with_its_frame_count() {
    let Some(root) = mocap() else { return };
    let rows = manifest(&root);
    assert!(rows.len() >= 30, "manifest rows: {}", rows.len());
    let mut counted = 0;
    for (rel, fps, frames) in rows {
        let path = root.join(&rel);
        if rel.ends_with(".asf") {
            let s = asf::read_asf(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.n_joints(), 31, "{rel}");
            assert_eq!(s.n_channels(), 62, "{rel}");
            continue;
        }
        let fps: f64 = fps.parse().unwrap();
        let m = if rel.ends_with(".amc") {
            let skel = asf::read_asf(skeleton_for(&root, &rel)).unwrap();
            let m = amc::read_amc(&path, &skel, fps).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(m.n_channels(), 62, "{rel}");
            m
        } else {
            let m = bvh::read_bvh(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!((m.fps() - fps).abs() < 1e-9, "{rel}: fps {}", m.fps());
            m
        };
        assert_eq!(Some(m.n_frames()), frames, "{rel}");
        counted += 1;
    }
    assert!(counted >= 30, "motion files checked: {counted}");
}

#[test]
fn fk_35_01_frame_1_matches_readme_reference() {
    let Some(root) = mocap() else { return };
    let skel = asf::read_asf(root.join("cmu/35/35.asf")).unwrap();
    let m = amc::read_amc(root.join("cmu/35/35_01.amc"), &skel, 120.0).unwrap();
    let first = m.frames(0, 1).unwrap();
    let pos = fk::joint_positions(&first).unwrap();
    let names = fk::joint_names(&skel);
    let reference: [(&str, [f64; 3]); 10] = [
        ("root", [4.4005, 17.8934, -21.0986]),
        ("lfemur", [5.4398, 9.3886, -16.6532]),
        ("ltibia", [5.7265, 1.5418, -15.5767]),
        ("lfoot", [5.5520, 1.5691, -13.2970]),
        ("rfemur", [3.4126, 8.6786, -20.9058]),
        ("rtibia", [4.1117, 1.5489, -24.4479]),
        ("rfoot", [4.1418, 0.5952, -22.3099]),
        ("head", [4.6920, 29.0909, -20.0365]),
        ("lhand", [8.8101, 14.4749, -19.6845]),
        ("rhand", [-0.5000, 14.8701, -17.2813]),
    ];
    for (bone, want) in reference {
        let j = names.iter().position(|n| n == bone).unwrap();
        for d in 0..3 {
            let got = pos[[0, j, d]];
            assert!((got - want[d]).abs() < 0.01, "{bone}[{d}]: {got} vs {want:?}");
        }
    }
    // Millimetres: 56.444 mm per unit.
    let mm = fk::joint_positions_mm(&first).unwrap();
    assert!((mm[[0, 0, 1]] - 17.8934 * 56.444).abs() < 1.0);
}

#[test]
fn amc_and_bvh_of_16_15_agree_on_every_4th_frame() {
    let Some(root) = mocap() else { return };
    let skel = asf::read_asf(root.join("cmu/16/16.asf")).unwrap();
    let a = amc::read_amc(root.join("cmu/16/16_15.amc"), &skel, 120.0).unwrap();
    let b = bvh::read_bvh(root.join("cmu/16/16_15.bvh")).unwrap();
    assert_eq!(a.n_frames(), b.n_frames());
    let pa = fk::root_relative(&fk::joint_positions(&a).unwrap());
    let pb = fk::root_relative(&fk::joint_positions(&b).unwrap());
    let bskel = b.skeleton().unwrap();
    let cm_per_unit = skel.unit_mm() / 10.0;
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (jb, joint) in bskel.joints().iter().enumerate() {
        if joint.end_site {
            continue;
        }
        // A BVH joint sits at the start of the ASF bone of the same name = its parent's end.
        let ja = skel.joint_index(&joint.name).unwrap_or_else(|| panic!("{}", joint.name));
        let at = skel.joints()[ja].parent.unwrap_or(0);
        compared += 1;
        for f in (0..a.n_frames()).step_by(4) {
            for d in 0..3 {
                let diff = (pa[[f, at, d]] * cm_per_unit - pb[[f, jb, d]]).abs();
                worst = worst.max(diff);
            }
        }
    }
    assert!(compared >= 28);
    assert!(worst < 0.01, "worst difference {worst} cm");
}

#[test]
fn amc_write_read_round_trip_is_exact() {
    let Some(root) = mocap() else { return };
    let skel = asf::read_asf(root.join("cmu/35/35.asf")).unwrap();
    let m = amc::read_amc(root.join("cmu/35/35_01.amc"), &skel, 120.0).unwrap();
    let text = amc::amc_string(&m).unwrap();
    let back = amc::parse_amc(&text, &skel, 120.0, "<memory>").unwrap();
    common::assert_exact(&m, &back);
}

#[test]
fn bvh_write_read_round_trip_is_exact() {
    let Some(root) = mocap() else { return };
    let m = bvh::read_bvh(root.join("cmu/16/16_15.bvh")).unwrap();
    let text = bvh::bvh_string(&m).unwrap();
    let back = bvh::parse_bvh(&text, "<memory>", &bvh::BvhOptions::default()).unwrap();
    common::assert_exact(&m, &back);
    assert_eq!(m.skeleton(), back.skeleton());
    assert!((m.fps() - back.fps()).abs() < 1e-9);
}

#[test]
fn acclaim_to_bvh_conversion_keeps_joint_positions() {
    let Some(root) = mocap() else { return };
    let skel = asf::read_asf(root.join("cmu/35/35.asf")).unwrap();
    let m = amc::read_amc(root.join("cmu/35/derived-30fps/35_17.30fps.amc"), &skel, 30.0).unwrap();
    let b = bvh::acclaim_to_bvh(&m).unwrap();
    let text = bvh::bvh_string(&b).unwrap();
    let b = bvh::parse_bvh(&text, "<memory>", &bvh::BvhOptions::default()).unwrap();
    let pa = fk::joint_positions_mm(&m).unwrap();
    let pb = fk::joint_positions_mm(&b).unwrap();
    let bskel = b.skeleton().unwrap();
    let mut worst = 0.0f64;
    for (jb, joint) in bskel.joints().iter().enumerate() {
        let at = if joint.end_site {
            skel.joint_index(joint.name.trim_end_matches("_End")).unwrap()
        } else {
            let ja = skel.joint_index(&joint.name).unwrap();
            skel.joints()[ja].parent.unwrap_or(0)
        };
        for f in 0..m.n_frames() {
            for d in 0..3 {
                worst = worst.max((pa[[f, at, d]] - pb[[f, jb, d]]).abs());
            }
        }
    }
    assert!(worst < 1e-3, "worst {worst} mm");
}

#[test]
fn cmu_35_cycles_and_frozen_frames() {
    use idrppo::motion::cycles::{self, ContactParams, Side};
    use idrppo::motion::prepare::Interp;
    let Some(root) = mocap() else { return };
    let skel = asf::read_asf(root.join("cmu/35/35.asf")).unwrap();
    let d = root.join("cmu/35/derived-30fps");
    for (trial, lo, hi) in
        [("01", 28.0, 45.0), ("29", 28.0, 45.0), ("17", 18.0, 26.0), ("22", 18.0, 26.0)]
    {
        let m = amc::read_amc(d.join(format!("35_{trial}.30fps.amc")), &skel, 30.0).unwrap();
        let keep = cycles::trim_frozen_end(m.data(), 1e-9).unwrap();
        if trial == "22" {
            assert!(keep < m.n_frames(), "35_22 ends with frozen frames");
        }
        let m = m.frames(0, keep).unwrap();
        let c = cycles::find_contacts(&m, Side::Left, &ContactParams::default()).unwrap();
        assert!(!c.is_empty(), "35_{trial}: no contacts");
        for w in c.windows(2) {
            let len = w[1] - w[0];
            assert!(len > lo && len < hi, "35_{trial}: cycle length {len} ({c:?})");
        }
        let cyc = cycles::cut_cycles(&m, &c, 32, Interp::Cubic).unwrap();
        assert_eq!(cyc.len(), c.len().saturating_sub(1));
    }
}
