//! BVH reader and writer.
//!
//! Both flavours in the CMU data are read by one general parser:
//! * MotionBuilder (`16_15.bvh`): root channels `Xposition Yposition Zposition Zrotation
//!   Xrotation Yrotation`, joints `Zrotation Xrotation Yrotation`, centimetres;
//! * cgspeed / B. Hahne: `Zrotation Yrotation Xrotation`, lengths in ASF units, and an
//!   inserted reference pose as frame 1. Use [`BvhOptions::cgspeed`] (unit 56.444 mm,
//!   `skip_first_frame`) to drop it and get the right unit; nothing is dropped silently.
//!
//! Rotations are composed in listed channel order (R = R_first·R_second·R_third); joints
//! sit at parent + R_world(parent)·OFFSET; a root with position channels sits at those
//! values (its OFFSET is not added). An `End Site` becomes a joint named `<parent>_End`
//! with no channels. The frame rate is 1 / `Frame Time`, rounded to an integer when
//! within 10⁻⁵ relative of one (`0.00833333` gives 120).

use std::fmt::Write as _;
use std::path::Path;

use ndarray::Array2;

use super::fk::{euler_listed, mat_mul, transpose, Fk, IDENTITY};
use super::{
    fmt_f64, parse_error, parse_number, shorten, Axis, Channel, Convention, Joint, Motion, Skeleton,
};
use crate::{Error, Result};

/// Options for reading BVH.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhOptions {
    /// Millimetres per file length unit (10 for centimetres, the default).
    pub unit_mm: f64,
    /// Drop the first frame (the cgspeed conversions insert a reference pose there).
    pub skip_first_frame: bool,
}

impl Default for BvhOptions {
    fn default() -> Self {
        BvhOptions { unit_mm: 10.0, skip_first_frame: false }
    }
}

impl BvhOptions {
    /// The cgspeed / B. Hahne CMU conversion: ASF length units (56.444 mm) and an inserted
    /// reference pose in frame 1, which is skipped.
    pub fn cgspeed() -> Self {
        BvhOptions { unit_mm: 25.4 / 0.45, skip_first_frame: true }
    }
}

/// Read a BVH file with default options (centimetres, all frames).
pub fn read_bvh(path: impl AsRef<Path>) -> Result<Motion> {
    read_bvh_with(path, &BvhOptions::default())
}

/// Read a BVH file.
pub fn read_bvh_with(path: impl AsRef<Path>, options: &BvhOptions) -> Result<Motion> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_bvh(&text, &super::display_name(path), options)
}

/// The most channels one joint may have.
const MAX_CHANNELS: usize = 6;

/// Parse BVH text; `file` names the source in error messages.
pub fn parse_bvh(text: &str, file: &str, options: &BvhOptions) -> Result<Motion> {
    let lines: Vec<&str> = text.lines().collect();
    let last_line = lines.len().max(1);
    // Hierarchy tokens up to the MOTION line.
    let mut tokens: Vec<(usize, &str)> = Vec::new();
    let mut motion_line: Option<usize> = None;
    for (i, l) in lines.iter().enumerate() {
        let mut toks = l.split_whitespace().peekable();
        if toks.peek() == Some(&"MOTION") {
            motion_line = Some(i);
            break;
        }
        tokens.extend(toks.map(|t| (i + 1, t)));
    }
    let mut cur = 0usize;
    let mut next = |what: &str| -> Result<(usize, &str)> {
        let t = tokens.get(cur).copied().ok_or_else(|| {
            parse_error(
                file,
                last_line,
                format!("file ends in the hierarchy: expected {what} (truncated?)"),
            )
        })?;
        cur += 1;
        Ok(t)
    };
    let (l, t) = next("HIERARCHY")?;
    if t != "HIERARCHY" {
        return Err(parse_error(file, l, format!("expected HIERARCHY, found `{}`", shorten(t))));
    }
    let mut joints: Vec<Joint> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    loop {
        let (l, t) =
            next(if stack.is_empty() { "ROOT" } else { "JOINT, End Site, OFFSET, CHANNELS or }" })?;
        match t {
            "ROOT" | "JOINT" | "End" => {
                if t == "ROOT" && !joints.is_empty() {
                    return Err(parse_error(file, l, "only one ROOT is supported"));
                }
                if t != "ROOT" && stack.is_empty() {
                    return Err(parse_error(file, l, format!("expected ROOT, found `{t}`")));
                }
                let parent = stack.last().copied();
                if let Some(p) = parent {
                    if joints[p].end_site {
                        return Err(parse_error(file, l, "an End Site cannot have children"));
                    }
                }
                let (name, end_site) = if t == "End" {
                    let (l2, s) = next("Site")?;
                    if s != "Site" {
                        return Err(parse_error(
                            file,
                            l2,
                            format!("expected `Site` after `End`, found `{}`", shorten(s)),
                        ));
                    }
                    let p = parent.unwrap_or(0);
                    (format!("{}_End", joints[p].name), true)
                } else {
                    let (l2, n) = next("a joint name")?;
                    if n == "{" || n == "}" {
                        return Err(parse_error(
                            file,
                            l2,
                            format!("expected a joint name after {t}, found `{n}`"),
                        ));
                    }
                    (n.to_string(), false)
                };
                let (l3, b) = next("{")?;
                if b != "{" {
                    return Err(parse_error(
                        file,
                        l3,
                        format!("expected `{{` after `{}`, found `{}`", shorten(&name), shorten(b)),
                    ));
                }
                if joints.iter().any(|j| j.name == name) {
                    return Err(parse_error(
                        file,
                        l,
                        format!("joint name `{}` used twice", shorten(&name)),
                    ));
                }
                let mut j = Joint::new(name, parent);
                j.end_site = end_site;
                joints.push(j);
                stack.push(joints.len() - 1);
            }
            "OFFSET" => {
                let Some(&top) = stack.last() else {
                    return Err(parse_error(file, l, "OFFSET outside a joint"));
                };
                let mut o = [0.0; 3];
                for v in &mut o {
                    let (lv, tv) = next("an OFFSET value")?;
                    *v = parse_number(tv, file, lv, "OFFSET")?;
                }
                joints[top].offset = o;
            }
            "CHANNELS" => {
                let Some(&top) = stack.last() else {
                    return Err(parse_error(file, l, "CHANNELS outside a joint"));
                };
                if joints[top].end_site {
                    return Err(parse_error(file, l, "an End Site cannot have CHANNELS"));
                }
                let (ln, tn) = next("the channel count")?;
                let n: usize = tn.parse().ok().filter(|&n| n <= MAX_CHANNELS).ok_or_else(|| {
                    parse_error(
                        file,
                        ln,
                        format!(
                            "CHANNELS: expected a count 0..={MAX_CHANNELS}, found `{}`",
                            shorten(tn)
                        ),
                    )
                })?;
                let mut chans = Vec::with_capacity(n);
                for _ in 0..n {
                    let (lc, tc) = next("a channel name")?;
                    let c = Channel::parse(tc).filter(|_| tc.len() == 9).ok_or_else(|| {
                        parse_error(
                            file,
                            lc,
                            format!(
                                "expected a channel name such as Zrotation, found `{}`",
                                shorten(tc)
                            ),
                        )
                    })?;
                    if chans.contains(&c) {
                        return Err(parse_error(file, lc, format!("channel `{tc}` repeated")));
                    }
                    chans.push(c);
                }
                joints[top].channels = chans;
            }
            "}" => {
                if stack.pop().is_none() {
                    return Err(parse_error(file, l, "unbalanced `}`"));
                }
                if stack.is_empty() {
                    break;
                }
            }
            other => {
                return Err(parse_error(
                    file,
                    l,
                    format!(
                        "expected JOINT, End Site, OFFSET, CHANNELS or `}}`, found `{}`",
                        shorten(other)
                    ),
                ));
            }
        }
    }
    if let Some(&(l, t)) = tokens.get(cur) {
        return Err(parse_error(
            file,
            l,
            format!("expected MOTION after the hierarchy, found `{}`", shorten(t)),
        ));
    }
    let Some(ml) = motion_line else {
        return Err(parse_error(file, last_line, "no MOTION section (truncated?)"));
    };
    let root_name = joints[0].name.clone();
    let skeleton = Skeleton::new(root_name, Convention::Bvh, joints, options.unit_mm)
        .map_err(|e| parse_error(file, ml + 1, e.to_string()))?;
    let nch = skeleton.n_channels();

    // MOTION section.
    let mut rest = lines.iter().enumerate().skip(ml + 1).filter(|(_, l)| !l.trim().is_empty());
    let (fl, frames_line) = rest.next().ok_or_else(|| {
        parse_error(file, last_line, "expected `Frames: N` after MOTION (truncated?)")
    })?;
    let ft: Vec<&str> = frames_line.split_whitespace().collect();
    let n_frames: usize = match ft.as_slice() {
        ["Frames:", n] => n.parse().ok(),
        _ => None,
    }
    .ok_or_else(|| {
        parse_error(
            file,
            fl + 1,
            format!("expected `Frames: N`, found `{}`", shorten(frames_line.trim())),
        )
    })?;
    let (tl, time_line) = rest
        .next()
        .ok_or_else(|| parse_error(file, last_line, "expected `Frame Time: T` (truncated?)"))?;
    let tt: Vec<&str> = time_line.split_whitespace().collect();
    let frame_time = match tt.as_slice() {
        ["Frame", "Time:", t] => parse_number(t, file, tl + 1, "Frame Time")?,
        _ => {
            return Err(parse_error(
                file,
                tl + 1,
                format!("expected `Frame Time: T`, found `{}`", shorten(time_line.trim())),
            ));
        }
    };
    if frame_time <= 0.0 {
        return Err(parse_error(file, tl + 1, "Frame Time: expected a positive number"));
    }
    let mut fps = 1.0 / frame_time;
    if !fps.is_finite() {
        return Err(parse_error(file, tl + 1, "Frame Time is too small"));
    }
    if (fps - fps.round()).abs() <= 1e-5 * fps && fps.round() > 0.0 {
        fps = fps.round();
    }
    let mut values: Vec<f64> = Vec::new();
    let mut got = 0usize;
    for (i, l) in rest {
        if got == n_frames {
            return Err(parse_error(
                file,
                i + 1,
                format!("more frame lines than the header's `Frames: {n_frames}`"),
            ));
        }
        let mut count = 0;
        for t in l.split_whitespace() {
            count += 1;
            if count <= nch {
                values.push(parse_number(
                    t,
                    file,
                    i + 1,
                    &format!("frame {} value {count}", got + 1),
                )?);
            }
        }
        if count != nch {
            return Err(parse_error(
                file,
                i + 1,
                format!("frame {}: expected {nch} values, found {count}", got + 1),
            ));
        }
        got += 1;
    }
    if got != n_frames {
        return Err(parse_error(
            file,
            last_line,
            format!(
                "header says `Frames: {n_frames}` but the file has {got} frame lines (truncated?)"
            ),
        ));
    }
    let mut data = Array2::from_shape_vec((got, nch), values).map_err(|e| Error::Shape {
        what: "BVH data",
        expected: format!("{got}x{nch}"),
        got: e.to_string(),
    })?;
    if options.skip_first_frame && got > 0 {
        data = data.slice(ndarray::s![1.., ..]).to_owned();
    }
    Motion::with_skeleton(data, skeleton, fps)
}

/// Joints in depth-first pre-order (the order a BVH file lists them).
fn dfs_order(skel: &Skeleton) -> Vec<usize> {
    let n = skel.n_joints();
    let mut children = vec![Vec::new(); n];
    for (i, j) in skel.joints().iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
    }
    order
}

/// The motion as BVH text. A BVH skeleton is written as it is (values as shortest
/// round-trip decimals, so reading back is exact); an Acclaim one is first converted with
/// [`acclaim_to_bvh`].
pub fn bvh_string(motion: &Motion) -> Result<String> {
    let skel = motion
        .skeleton()
        .ok_or(Error::NotAvailable("writing BVH needs a motion with a skeleton"))?;
    if skel.convention() == Convention::Acclaim {
        return bvh_string(&acclaim_to_bvh(motion)?);
    }
    let n = skel.n_joints();
    let joints = skel.joints();
    let mut children = vec![Vec::new(); n];
    for (i, j) in joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut out = String::from("HIERARCHY\n");
    // Iterative DFS with explicit open/close events.
    enum Ev {
        Open(usize, usize),
        Close(usize),
    }
    let mut stack = vec![Ev::Open(0, 0)];
    while let Some(ev) = stack.pop() {
        match ev {
            Ev::Open(i, depth) => {
                let ind = "  ".repeat(depth);
                let j = &joints[i];
                if j.end_site {
                    let _ = writeln!(out, "{ind}End Site");
                } else if j.parent.is_none() {
                    let _ = writeln!(out, "{ind}ROOT {}", j.name);
                } else {
                    let _ = writeln!(out, "{ind}JOINT {}", j.name);
                }
                let _ = writeln!(out, "{ind}{{");
                let _ = writeln!(
                    out,
                    "{ind}  OFFSET {} {} {}",
                    fmt_f64(j.offset[0]),
                    fmt_f64(j.offset[1]),
                    fmt_f64(j.offset[2])
                );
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
                let _ = writeln!(out, "{}}}", "  ".repeat(depth));
            }
        }
    }
    // Data columns in DFS joint order.
    let mut first = Vec::with_capacity(n);
    let mut col = 0;
    for j in joints {
        first.push(col);
        col += j.channels.len();
    }
    let cols: Vec<usize> = dfs_order(skel)
        .into_iter()
        .flat_map(|i| first[i]..first[i] + joints[i].channels.len())
        .collect();
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {}",
        motion.n_frames(),
        fmt_f64(1.0 / motion.fps())
    );
    let data = motion.data();
    for row in data.rows() {
        let line: Vec<String> = cols.iter().map(|&c| fmt_f64(row[c])).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    Ok(out)
}

/// Write the motion as a BVH file (see [`bvh_string`]).
pub fn write_bvh(path: impl AsRef<Path>, motion: &Motion) -> Result<()> {
    let text = bvh_string(motion)?;
    super::write_text(path.as_ref(), &text)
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
    let aj = skel.joints();
    let order = dfs_order(skel);
    let zxy = [Axis::Z, Axis::X, Axis::Y];
    let rot_ch = |a| Channel::Rotation(a);
    let mut joints: Vec<Joint> = Vec::new();
    // (source joint, is end site) per BVH joint.
    let mut source: Vec<(usize, bool)> = Vec::new();
    let mut bvh_index = vec![0usize; aj.len()];
    for &i in &order {
        let a = &aj[i];
        let parent = a.parent.map(|p| bvh_index[p]);
        let mut j = Joint::new(a.name.clone(), parent);
        match a.parent {
            None => {
                j.channels = vec![
                    Channel::Translation(Axis::X),
                    Channel::Translation(Axis::Y),
                    Channel::Translation(Axis::Z),
                    rot_ch(Axis::Z),
                    rot_ch(Axis::X),
                    rot_ch(Axis::Y),
                ];
            }
            Some(p) => {
                let o = if aj[p].parent.is_none() { [0.0; 3] } else { aj[p].offset };
                j.offset = [o[0] * scale, o[1] * scale, o[2] * scale];
                j.channels = zxy.iter().map(|&a| rot_ch(a)).collect();
            }
        }
        bvh_index[i] = joints.len();
        joints.push(j);
        source.push((i, false));
        let is_leaf = !aj.iter().any(|c| c.parent == Some(i));
        if is_leaf && a.parent.is_some() {
            let mut e = Joint::new(format!("{}_End", a.name), Some(bvh_index[i]));
            e.end_site = true;
            e.offset = [a.offset[0] * scale, a.offset[1] * scale, a.offset[2] * scale];
            joints.push(e);
            source.push((i, true));
        }
    }
    let bskel = Skeleton::new(skel.name().to_string(), Convention::Bvh, joints, 10.0)?;
    let nch = bskel.n_channels();
    let mut data = Array2::<f64>::zeros((motion.n_frames(), nch));
    let fk = Fk::new(skel);
    let mut pos = vec![[0.0; 3]; aj.len()];
    let mut rot = vec![IDENTITY; aj.len()];
    for (f, row) in motion.data().rows().into_iter().enumerate() {
        fk.frame(row, &mut pos, &mut rot);
        let mut col = 0;
        for &(i, end) in &source {
            if end {
                continue;
            }
            let local = match aj[i].parent {
                None => {
                    for d in 0..3 {
                        data[[f, col + d]] = pos[i][d] * scale;
                    }
                    col += 3;
                    rot[i]
                }
                Some(p) => mat_mul(&transpose(&rot[p]), &rot[i]),
            };
            let e = euler_listed(&local, zxy);
            for (k, v) in e.iter().enumerate() {
                data[[f, col + k]] = *v;
            }
            col += 3;
        }
    }
    Motion::with_skeleton(data, bskel, motion.fps())
}
