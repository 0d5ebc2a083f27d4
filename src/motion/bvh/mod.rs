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
//!
//! Values must be finite: [`read_bvh`] refuses `nan` and `inf` tokens with a parse error.
//! [`read_bvh_with_missing`] reads a `nan` token as a missing value and returns the
//! missing mask (see [`Motion::with_data_and_missing`]). Reading is linear in the file
//! size and stops at [`BvhOptions::limits`] ([`Error::LimitExceeded`]).

use std::collections::HashSet;
use std::path::Path;

use ndarray::Array2;

use super::{
    limit_error, parse_error, parse_number, parse_value, shorten, Channel, Convention, Joint,
    Limits, Motion, Skeleton,
};
use crate::{Error, Result};

mod write;

pub use write::{acclaim_to_bvh, bvh_string, write_bvh};

/// Options for reading BVH.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhOptions {
    /// Millimetres per file length unit (10 for centimetres, the default).
    pub unit_mm: f64,
    /// Drop the first frame (the cgspeed conversions insert a reference pose there).
    pub skip_first_frame: bool,
    /// Nesting depth, joint and frame limits ([`Limits::default`]).
    pub limits: Limits,
}

impl Default for BvhOptions {
    fn default() -> Self {
        BvhOptions { unit_mm: 10.0, skip_first_frame: false, limits: Limits::default() }
    }
}

impl BvhOptions {
    /// The cgspeed / B. Hahne CMU conversion: ASF length units (56.444 mm) and an inserted
    /// reference pose in frame 1, which is skipped.
    pub fn cgspeed() -> Self {
        BvhOptions { unit_mm: 25.4 / 0.45, skip_first_frame: true, limits: Limits::default() }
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

/// Read a BVH file in which a `nan` value marks a missing value: the motion (missing
/// values replaced by finite placeholders, as [`Motion::with_data_and_missing`] does) and
/// the missing mask, frames × channels. `inf` is still a parse error.
pub fn read_bvh_with_missing(
    path: impl AsRef<Path>,
    options: &BvhOptions,
) -> Result<(Motion, Array2<bool>)> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_bvh_with_missing(&text, &super::display_name(path), options)
}

/// Parse BVH text; `file` names the source in error messages.
pub fn parse_bvh(text: &str, file: &str, options: &BvhOptions) -> Result<Motion> {
    Ok(parse(text, file, options, false)?.0)
}

/// Parse BVH text in which `nan` marks a missing value (see [`read_bvh_with_missing`]).
pub fn parse_bvh_with_missing(
    text: &str,
    file: &str,
    options: &BvhOptions,
) -> Result<(Motion, Array2<bool>)> {
    let (motion, mask) = parse(text, file, options, true)?;
    let mask = mask.unwrap_or_else(|| Array2::from_elem(motion.data().dim(), false));
    Ok((motion, mask))
}

/// The most channels one joint may have.
const MAX_CHANNELS: usize = 6;

fn parse(
    text: &str,
    file: &str,
    options: &BvhOptions,
    missing: bool,
) -> Result<(Motion, Option<Array2<bool>>)> {
    let lines: Vec<&str> = text.lines().collect();
    let last_line = lines.len().max(1);
    let motion_line = lines
        .iter()
        .position(|l| l.split_whitespace().next() == Some("MOTION"))
        .unwrap_or(lines.len());
    let tokens: Vec<(usize, &str)> = lines[..motion_line]
        .iter()
        .enumerate()
        .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
        .collect();
    let mut toks = Tokens { tokens, cur: 0, file, last_line };
    let joints = parse_hierarchy(&mut toks, &options.limits)?;
    if let Some(&(l, t)) = toks.tokens.get(toks.cur) {
        let message = format!("expected MOTION after the hierarchy, found `{}`", shorten(t));
        return Err(parse_error(file, l, message));
    }
    if motion_line == lines.len() {
        return Err(parse_error(file, last_line, "no MOTION section (truncated?)"));
    }
    let root_name = joints[0].name.clone();
    let skeleton = Skeleton::new(root_name, Convention::Bvh, joints, options.unit_mm)
        .map_err(|e| parse_error(file, motion_line + 1, e.to_string()))?;
    let nch = skeleton.n_channels();
    let section = MotionSection { lines: &lines, file, nch, limits: &options.limits, missing };
    let (fps, mut data) = section.parse(motion_line)?;
    if options.skip_first_frame && data.nrows() > 0 {
        data = data.slice(ndarray::s![1.., ..]).to_owned();
    }
    Motion::with_skeleton_checked(data, skeleton, fps, missing)
}

/// The hierarchy's tokens (line, token) and a cursor.
struct Tokens<'a> {
    tokens: Vec<(usize, &'a str)>,
    cur: usize,
    file: &'a str,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn next(&mut self, what: &str) -> Result<(usize, &'a str)> {
        let t = self.tokens.get(self.cur).copied().ok_or_else(|| {
            let message = format!("file ends in the hierarchy: expected {what} (truncated?)");
            parse_error(self.file, self.last_line, message)
        })?;
        self.cur += 1;
        Ok(t)
    }
    /// The next token, which must be `expected`.
    fn expect(&mut self, expected: &str, after: &str) -> Result<()> {
        let (l, t) = self.next(expected)?;
        if t == expected {
            return Ok(());
        }
        let message = format!("expected `{expected}` after `{}`, found `{}`", after, shorten(t));
        Err(parse_error(self.file, l, message))
    }
}

/// `HIERARCHY` up to the root's closing brace: the joints in file order. Iterative (an
/// explicit stack), linear in the number of tokens.
fn parse_hierarchy(toks: &mut Tokens<'_>, limits: &Limits) -> Result<Vec<Joint>> {
    let file = toks.file;
    let (l, t) = toks.next("HIERARCHY")?;
    if t != "HIERARCHY" {
        return Err(parse_error(file, l, format!("expected HIERARCHY, found `{}`", shorten(t))));
    }
    let mut h = Hierarchy::default();
    loop {
        let what =
            if h.stack.is_empty() { "ROOT" } else { "JOINT, End Site, OFFSET, CHANNELS or }" };
        let (l, t) = toks.next(what)?;
        match t {
            "ROOT" | "JOINT" | "End" => h.open(toks, l, t, limits)?,
            "OFFSET" => {
                let top = h.top(file, l, "OFFSET")?;
                let mut o = [0.0; 3];
                for v in &mut o {
                    let (lv, tv) = toks.next("an OFFSET value")?;
                    *v = parse_number(tv, file, lv, "OFFSET")?;
                }
                h.joints[top].offset = o;
            }
            "CHANNELS" => {
                let top = h.top(file, l, "CHANNELS")?;
                if h.joints[top].end_site {
                    return Err(parse_error(file, l, "an End Site cannot have CHANNELS"));
                }
                h.joints[top].channels = parse_channels(toks)?;
            }
            "}" => {
                if h.stack.pop().is_none() {
                    return Err(parse_error(file, l, "unbalanced `}`"));
                }
                if h.stack.is_empty() {
                    return Ok(h.joints);
                }
            }
            other => {
                let message = format!(
                    "expected JOINT, End Site, OFFSET, CHANNELS or `}}`, found `{}`",
                    shorten(other)
                );
                return Err(parse_error(file, l, message));
            }
        }
    }
}

/// Joints read so far, the open ones (a stack) and the names used.
#[derive(Default)]
struct Hierarchy {
    joints: Vec<Joint>,
    stack: Vec<usize>,
    names: HashSet<String>,
}

impl Hierarchy {
    /// The innermost open joint, for a keyword that must be inside one.
    fn top(&self, file: &str, line: usize, keyword: &str) -> Result<usize> {
        self.stack
            .last()
            .copied()
            .ok_or_else(|| parse_error(file, line, format!("{keyword} outside a joint")))
    }

    /// `ROOT name {`, `JOINT name {` or `End Site {` (the keyword already read).
    fn open(&mut self, toks: &mut Tokens<'_>, l: usize, t: &str, limits: &Limits) -> Result<()> {
        let file = toks.file;
        if t == "ROOT" && !self.joints.is_empty() {
            return Err(parse_error(file, l, "only one ROOT is supported"));
        }
        let parent = self.stack.last().copied();
        if t != "ROOT" && parent.is_none() {
            return Err(parse_error(file, l, format!("expected ROOT, found `{t}`")));
        }
        if let Some(p) = parent.filter(|&p| self.joints[p].end_site) {
            let message = format!("an End Site cannot have children (`{}`)", self.joints[p].name);
            return Err(parse_error(file, l, message));
        }
        if self.stack.len() >= limits.max_depth {
            let what = format!("joint nesting deeper than {}", limits.max_depth);
            return Err(limit_error(file, l, "max_depth", limits.max_depth, what));
        }
        if self.joints.len() >= limits.max_joints {
            let what = format!("more than {} joints", limits.max_joints);
            return Err(limit_error(file, l, "max_joints", limits.max_joints, what));
        }
        let (name, end_site) = match (t, parent) {
            ("End", Some(p)) => {
                toks.expect("Site", "End")?;
                (format!("{}_End", self.joints[p].name), true)
            }
            _ => {
                let (l2, n) = toks.next("a joint name")?;
                if n == "{" || n == "}" {
                    let message = format!("expected a joint name after {t}, found `{n}`");
                    return Err(parse_error(file, l2, message));
                }
                (n.to_string(), false)
            }
        };
        toks.expect("{", &shorten(&name))?;
        if !self.names.insert(name.clone()) {
            return Err(parse_error(
                file,
                l,
                format!("joint name `{}` used twice", shorten(&name)),
            ));
        }
        let mut j = Joint::new(name, parent);
        j.end_site = end_site;
        self.joints.push(j);
        self.stack.push(self.joints.len() - 1);
        Ok(())
    }
}

/// `N name1 .. nameN` after `CHANNELS`.
fn parse_channels(toks: &mut Tokens<'_>) -> Result<Vec<Channel>> {
    let file = toks.file;
    let (ln, tn) = toks.next("the channel count")?;
    let n: usize = tn.parse().ok().filter(|&n| n <= MAX_CHANNELS).ok_or_else(|| {
        let message =
            format!("CHANNELS: expected a count 0..={MAX_CHANNELS}, found `{}`", shorten(tn));
        parse_error(file, ln, message)
    })?;
    let mut chans = Vec::with_capacity(n);
    for _ in 0..n {
        let (lc, tc) = toks.next("a channel name")?;
        let c = Channel::parse(tc).filter(|_| tc.len() == 9).ok_or_else(|| {
            let message =
                format!("expected a channel name such as Zrotation, found `{}`", shorten(tc));
            parse_error(file, lc, message)
        })?;
        if chans.contains(&c) {
            return Err(parse_error(file, lc, format!("channel `{tc}` repeated")));
        }
        chans.push(c);
    }
    Ok(chans)
}

/// The `MOTION` section: frame count, frame time and the frame lines.
struct MotionSection<'a> {
    lines: &'a [&'a str],
    file: &'a str,
    nch: usize,
    limits: &'a Limits,
    missing: bool,
}

impl MotionSection<'_> {
    /// Frame rate and frames × channels, from the lines after `MOTION` (at `motion_line`).
    fn parse(&self, motion_line: usize) -> Result<(f64, Array2<f64>)> {
        let file = self.file;
        let last_line = self.lines.len().max(1);
        let mut rest = self
            .lines
            .iter()
            .enumerate()
            .skip(motion_line + 1)
            .filter(|(_, l)| !l.trim().is_empty());
        let (fl, frames_line) = rest.next().ok_or_else(|| {
            parse_error(file, last_line, "expected `Frames: N` after MOTION (truncated?)")
        })?;
        let n_frames = self.frame_count(fl + 1, frames_line)?;
        let (tl, time_line) = rest
            .next()
            .ok_or_else(|| parse_error(file, last_line, "expected `Frame Time: T` (truncated?)"))?;
        let fps = frame_rate(file, tl + 1, time_line)?;
        let mut values: Vec<f64> = Vec::new();
        let mut got = 0usize;
        for (i, l) in rest {
            if got == n_frames {
                let message = format!("more frame lines than the header's `Frames: {n_frames}`");
                return Err(parse_error(file, i + 1, message));
            }
            self.frame_line(i + 1, l, got + 1, &mut values)?;
            got += 1;
        }
        if got != n_frames {
            let message = format!(
                "header says `Frames: {n_frames}` but the file has {got} frame lines (truncated?)"
            );
            return Err(parse_error(file, last_line, message));
        }
        let data = Array2::from_shape_vec((got, self.nch), values).map_err(|e| Error::Shape {
            what: "BVH data",
            expected: format!("{got}x{}", self.nch),
            got: e.to_string(),
        })?;
        Ok((fps, data))
    }

    /// `Frames: N`, within the frame limit.
    fn frame_count(&self, line: usize, text: &str) -> Result<usize> {
        let ft: Vec<&str> = text.split_whitespace().collect();
        let n: usize = match ft.as_slice() {
            ["Frames:", n] => n.parse().ok(),
            _ => None,
        }
        .ok_or_else(|| {
            let message = format!("expected `Frames: N`, found `{}`", shorten(text.trim()));
            parse_error(self.file, line, message)
        })?;
        let max = self.limits.max_frames;
        if n > max {
            return Err(limit_error(self.file, line, "max_frames", max, format!("`Frames: {n}`")));
        }
        Ok(n)
    }

    /// One frame line (1-based `frame`): exactly `nch` values appended to `values`.
    fn frame_line(
        &self,
        line: usize,
        text: &str,
        frame: usize,
        values: &mut Vec<f64>,
    ) -> Result<()> {
        let mut count = 0;
        for t in text.split_whitespace() {
            count += 1;
            if count <= self.nch {
                let what = format!("frame {frame} value {count}");
                values.push(parse_value(t, self.file, line, &what, self.missing)?);
            }
        }
        if count != self.nch {
            let message = format!("frame {frame}: expected {} values, found {count}", self.nch);
            return Err(parse_error(self.file, line, message));
        }
        Ok(())
    }
}

/// `Frame Time: T` as frames per second (rounded to an integer within 10⁻⁵ relative).
fn frame_rate(file: &str, line: usize, text: &str) -> Result<f64> {
    let tt: Vec<&str> = text.split_whitespace().collect();
    let frame_time = match tt.as_slice() {
        ["Frame", "Time:", t] => parse_number(t, file, line, "Frame Time")?,
        _ => {
            let message = format!("expected `Frame Time: T`, found `{}`", shorten(text.trim()));
            return Err(parse_error(file, line, message));
        }
    };
    if frame_time <= 0.0 {
        return Err(parse_error(file, line, "Frame Time: expected a positive number"));
    }
    let mut fps = 1.0 / frame_time;
    if !fps.is_finite() {
        return Err(parse_error(file, line, "Frame Time is too small"));
    }
    if (fps - fps.round()).abs() <= 1e-5 * fps && fps.round() > 0.0 {
        fps = fps.round();
    }
    Ok(fps)
}
