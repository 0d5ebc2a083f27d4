//! BVH writer and the Acclaim → BVH conversion.

use std::fmt::Write as _;
use std::path::Path;

use ndarray::Array2;

use super::super::fk::{euler_listed, mat_mul, transpose, Fk, IDENTITY};
use super::super::{
    check_finite_motion, fmt_f64, Axis, Channel, Convention, Joint, Motion, Skeleton,
};
use crate::{Error, Result};

/// Deepest indentation written (two spaces a level): deeper joints are written at this
/// indentation, so the text stays linear in the number of joints.
const MAX_INDENT: usize = 32;

/// The motion as BVH text. A BVH skeleton is written as it is (values as shortest
/// round-trip decimals, so reading back is exact); an Acclaim one is first converted with
/// [`acclaim_to_bvh`]. A non-finite value (which a [`Motion`] cannot hold) is an error,
/// never written.
pub fn bvh_string(motion: &Motion) -> Result<String> {
    let skel = motion
        .skeleton()
        .ok_or(Error::NotAvailable("writing BVH needs a motion with a skeleton"))?;
    if skel.convention() == Convention::Acclaim {
        return bvh_string(&acclaim_to_bvh(motion)?);
    }
    check_finite_motion("BVH output", motion.data(), motion.channel_names())?;
    let mut out = String::from("HIERARCHY\n");
    write_hierarchy(&mut out, skel);
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {}",
        motion.n_frames(),
        fmt_f64(1.0 / motion.fps())
    );
    write_frames(&mut out, motion, skel);
    Ok(out)
}

/// The `HIERARCHY` joints, depth first, with an explicit stack of open/close events.
fn write_hierarchy(out: &mut String, skel: &Skeleton) {
    enum Ev {
        Open(usize, usize),
        Close(usize),
    }
    let joints = skel.joints();
    let children = skel.child_lists();
    let indent = |depth: usize| "  ".repeat(depth.min(MAX_INDENT));
    let mut stack = vec![Ev::Open(0, 0)];
    while let Some(ev) = stack.pop() {
        match ev {
            Ev::Open(i, depth) => {
                let ind = indent(depth);
                let j = &joints[i];
                if j.end_site {
                    let _ = writeln!(out, "{ind}End Site");
                } else if j.parent.is_none() {
                    let _ = writeln!(out, "{ind}ROOT {}", j.name);
                } else {
                    let _ = writeln!(out, "{ind}JOINT {}", j.name);
                }
                let _ = writeln!(out, "{ind}{{");
                let [x, y, z] = j.offset.map(fmt_f64);
                let _ = writeln!(out, "{ind}  OFFSET {x} {y} {z}");
                if !j.end_site {
                    let names: Vec<String> = j.channels.iter().map(|c| c.bvh_name()).collect();
                    let _ = writeln!(out, "{ind}  CHANNELS {} {}", names.len(), names.join(" "));
                }
                stack.push(Ev::Close(depth));
                for &c in children[i].iter().rev() {
                    stack.push(Ev::Open(c, depth + 1));
                }
            }
            Ev::Close(depth) => {
                let _ = writeln!(out, "{}}}", indent(depth));
            }
        }
    }
}

/// The frame lines, columns in depth-first joint order (the hierarchy's order).
fn write_frames(out: &mut String, motion: &Motion, skel: &Skeleton) {
    let joints = skel.joints();
    let mut first = Vec::with_capacity(joints.len());
    let mut col = 0;
    for j in joints {
        first.push(col);
        col += j.channels.len();
    }
    let cols: Vec<usize> = skel
        .topological_order()
        .iter()
        .flat_map(|&i| first[i]..first[i] + joints[i].channels.len())
        .collect();
    for row in motion.data().rows() {
        let line: Vec<String> = cols.iter().map(|&c| fmt_f64(row[c])).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
}

/// Write the motion as a BVH file (see [`bvh_string`]).
pub fn write_bvh(path: impl AsRef<Path>, motion: &Motion) -> Result<()> {
    let text = bvh_string(motion)?;
    super::super::write_text(path.as_ref(), &text)
}

/// Convert an Acclaim (ASF/AMC) motion to a BVH skeleton and channels, in centimetres,
/// MotionBuilder style: root `Xposition Yposition Zposition Zrotation Xrotation
/// Yrotation`, every bone `Zrotation Xrotation Yrotation` (hip joints included, with zero
/// rotation), a BVH joint at the start of the ASF bone of the same name and an
/// `End Site` (`<bone>_End`) at the end of each leaf bone. World joint positions are
/// preserved; angles are re-expressed and lie in (−180°, 180°].
pub fn acclaim_to_bvh(motion: &Motion) -> Result<Motion> {
    let skel = motion
        .skeleton()
        .filter(|s| s.convention() == Convention::Acclaim)
        .ok_or(Error::NotAvailable("acclaim_to_bvh needs a motion with an Acclaim skeleton"))?;
    let scale = skel.unit_mm() / 10.0;
    let (joints, source) = bvh_joints(skel, scale);
    let bskel = Skeleton::new(skel.name().to_string(), Convention::Bvh, joints, 10.0)?;
    let nch = bskel.n_channels();
    let aj = skel.joints();
    let mut data = Array2::<f64>::zeros((motion.n_frames(), nch));
    let fk = Fk::new(skel);
    let mut pos = vec![[0.0; 3]; aj.len()];
    let mut rot = vec![IDENTITY; aj.len()];
    for (f, row) in motion.data().rows().into_iter().enumerate() {
        fk.frame(f, row, &mut pos, &mut rot)?;
        let mut out = data.row_mut(f);
        let mut col = 0;
        for &(i, end) in &source {
            if end {
                continue;
            }
            let local = match aj[i].parent {
                None => {
                    let p = pos[i].map(|v| v * scale);
                    if !p.iter().all(|v| v.is_finite()) {
                        return Err(Error::FkOverflow { frame: f, joint: aj[i].name.clone() });
                    }
                    for (d, v) in p.into_iter().enumerate() {
                        out[col + d] = v;
                    }
                    col += 3;
                    rot[i]
                }
                Some(p) => mat_mul(&transpose(&rot[p]), &rot[i]),
            };
            for (k, v) in euler_listed(&local, ZXY).iter().enumerate() {
                out[col + k] = *v;
            }
            col += 3;
        }
    }
    Motion::with_skeleton(data, bskel, motion.fps())
}

/// The BVH rotation order of [`acclaim_to_bvh`].
const ZXY: [Axis; 3] = [Axis::Z, Axis::X, Axis::Y];

/// The BVH joints of an Acclaim skeleton (depth first) and, per BVH joint, its source
/// joint and whether it is an end site.
fn bvh_joints(skel: &Skeleton, scale: f64) -> (Vec<Joint>, Vec<(usize, bool)>) {
    let aj = skel.joints();
    let children = skel.child_lists();
    let mut joints: Vec<Joint> = Vec::new();
    let mut source: Vec<(usize, bool)> = Vec::new();
    let mut bvh_index = vec![0usize; aj.len()];
    let scaled = |o: [f64; 3]| o.map(|v| v * scale);
    for &i in skel.topological_order() {
        let a = &aj[i];
        let parent = a.parent.map(|p| bvh_index[p]);
        let mut j = Joint::new(a.name.clone(), parent);
        match a.parent {
            None => {
                j.channels = Channel::acclaim_root()[..3].to_vec();
                j.channels.extend(ZXY.map(Channel::Rotation));
            }
            Some(p) => {
                j.offset = if aj[p].parent.is_none() { [0.0; 3] } else { scaled(aj[p].offset) };
                j.channels = ZXY.map(Channel::Rotation).to_vec();
            }
        }
        bvh_index[i] = joints.len();
        joints.push(j);
        source.push((i, false));
        if children[i].is_empty() && a.parent.is_some() {
            let mut e = Joint::new(format!("{}_End", a.name), Some(bvh_index[i]));
            e.end_site = true;
            e.offset = scaled(a.offset);
            joints.push(e);
            source.push((i, true));
        }
    }
    (joints, source)
}
