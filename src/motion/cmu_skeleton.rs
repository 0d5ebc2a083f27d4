//! The CMU-like skeleton of the gait generator (bone names, `:bonedata` order, dof layout
//! of CMU subject 35, rounded symmetric lengths).

use super::generate::UNIT_MM;
use super::{Channel, Convention, Joint, Skeleton};

/// (name, parent, direction, length, axis, dofs) of the CMU-like bones, in CMU
/// `:bonedata` order.
#[allow(clippy::type_complexity)]
fn bone_table() -> Vec<(String, String, [f64; 3], f64, [f64; 3], &'static str)> {
    let mut v = Vec::new();
    let o = |a: &str| a.to_string();
    for (s, sx) in [("l", 1.0), ("r", -1.0)] {
        let n = |b: &str| format!("{s}{b}");
        v.push((n("hipjoint"), o("root"), [0.65 * sx, -0.73, 0.19], 2.55, [0.0; 3], ""));
        v.push((
            n("femur"),
            n("hipjoint"),
            [0.342 * sx, -0.94, 0.0],
            7.5,
            [0.0, 0.0, 20.0 * sx],
            "rx ry rz",
        ));
        v.push((
            n("tibia"),
            n("femur"),
            [0.342 * sx, -0.94, 0.0],
            7.95,
            [0.0, 0.0, 20.0 * sx],
            "rx",
        ));
        v.push((
            n("foot"),
            n("tibia"),
            [0.09 * sx, -0.26, 0.96],
            2.3,
            [-90.0, 0.0, 20.0 * sx],
            "rx rz",
        ));
        v.push((n("toes"), n("foot"), [0.0, 0.0, 1.0], 1.15, [-90.0, 0.0, 20.0 * sx], "rx"));
    }
    v.push((o("lowerback"), o("root"), [0.0, 0.994, -0.11], 2.03, [0.0; 3], "rx ry rz"));
    v.push((o("upperback"), o("lowerback"), [0.0, 1.0, 0.0], 2.03, [0.0; 3], "rx ry rz"));
    v.push((o("thorax"), o("upperback"), [0.0, 0.998, 0.056], 2.06, [0.0; 3], "rx ry rz"));
    v.push((o("lowerneck"), o("thorax"), [0.0, 0.993, 0.12], 1.72, [0.0; 3], "rx ry rz"));
    v.push((o("upperneck"), o("lowerneck"), [0.0, 0.992, -0.127], 1.74, [0.0; 3], "rx ry rz"));
    v.push((o("head"), o("upperneck"), [0.0, 0.998, -0.056], 1.74, [0.0; 3], "rx ry rz"));
    for (s, sx) in [("l", 1.0), ("r", -1.0)] {
        let n = |b: &str| format!("{s}{b}");
        v.push((n("clavicle"), o("thorax"), [0.95 * sx, 0.25, -0.15], 3.6, [0.0; 3], "ry rz"));
        v.push((
            n("humerus"),
            n("clavicle"),
            [sx, 0.0, 0.0],
            5.2,
            [180.0, -30.0 * sx, -90.0 * sx],
            "rx ry rz",
        ));
        v.push((
            n("radius"),
            n("humerus"),
            [sx, 0.0, 0.0],
            3.6,
            [180.0, -30.0 * sx, -90.0 * sx],
            "rx",
        ));
        v.push((n("wrist"), n("radius"), [sx, 0.0, 0.0], 1.8, [0.0, 90.0 * sx, 90.0 * sx], "ry"));
        v.push((n("hand"), n("wrist"), [sx, 0.0, 0.0], 0.55, [0.0, 90.0 * sx, 90.0 * sx], "rx rz"));
        v.push((n("fingers"), n("hand"), [sx, 0.0, 0.0], 0.45, [0.0, 90.0 * sx, 90.0 * sx], "rx"));
        v.push((
            n("thumb"),
            n("hand"),
            [0.707 * sx, 0.0, 0.707],
            0.64,
            [-90.0, 45.0 * sx, 0.0],
            "rx rz",
        ));
    }
    v
}

/// The CMU-like skeleton (Acclaim convention, 31 joints, 62 channels).
pub fn cmu_skeleton() -> Skeleton {
    let table = bone_table();
    let mut root = Joint::new("root", None);
    root.channels = Channel::acclaim_root();
    let mut joints = vec![root];
    for (name, parent, dir, len, axis, dofs) in &table {
        let p = joints.iter().position(|j| j.name == *parent).unwrap_or(0);
        let norm = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let mut j = Joint::new(name.clone(), Some(p));
        j.offset = [dir[0] / norm * len, dir[1] / norm * len, dir[2] / norm * len];
        j.axis = *axis;
        j.channels = dofs.split_whitespace().filter_map(Channel::parse).collect();
        joints.push(j);
    }
    Skeleton::new("generated-cmu", Convention::Acclaim, joints, UNIT_MM)
        .expect("the built-in skeleton is valid")
}
