//! Acclaim motion (AMC) reader and writer.
//!
//! An AMC file has header lines (`#` comments, `:FULLY-SPECIFIED`, `:DEGREES` or
//! `:RADIANS`), then frames: a line with the frame number, then one line per bone with
//! dofs, `bonename v1 v2 …` in the ASF dof order (the root in its `order`). Lines are
//! keyed by name, in any order. Every bone with channels must appear exactly once per
//! frame; frame numbers must increase by one. Radians are converted to degrees. The
//! frame rate is not stored in AMC files, so it is an argument (CMU: 120; the derived
//! subject-35 files: 30).
//!
//! Values must be finite: [`read_amc`] refuses `nan` and `inf` tokens with a parse error.
//! [`read_amc_with_missing`] reads a `nan` token as a missing value and returns the
//! missing mask. At most [`MAX_FRAMES`] frames are read ([`Error::LimitExceeded`]).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use ndarray::Array2;

use super::{
    check_finite_motion, fmt_f64, limit_error, parse_error, parse_value, shorten, Convention,
    Motion, Skeleton, MAX_FRAMES,
};
use crate::{Error, Result};

/// Read an AMC file for `skeleton` at `fps` frames per second.
pub fn read_amc(path: impl AsRef<Path>, skeleton: &Skeleton, fps: f64) -> Result<Motion> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_amc(&text, skeleton, fps, &super::display_name(path))
}

/// Read an AMC file in which a `nan` value marks a missing value: the motion (missing
/// values replaced by finite placeholders, as [`Motion::with_data_and_missing`] does) and
/// the missing mask, frames × channels. `inf` is still a parse error.
pub fn read_amc_with_missing(
    path: impl AsRef<Path>,
    skeleton: &Skeleton,
    fps: f64,
) -> Result<(Motion, Array2<bool>)> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_amc_with_missing(&text, skeleton, fps, &super::display_name(path))
}

/// Parse AMC text; `file` names the source in error messages.
pub fn parse_amc(text: &str, skeleton: &Skeleton, fps: f64, file: &str) -> Result<Motion> {
    Ok(parse(text, skeleton, fps, file, false)?.0)
}

/// Parse AMC text in which `nan` marks a missing value (see [`read_amc_with_missing`]).
pub fn parse_amc_with_missing(
    text: &str,
    skeleton: &Skeleton,
    fps: f64,
    file: &str,
) -> Result<(Motion, Array2<bool>)> {
    let (motion, mask) = parse(text, skeleton, fps, file, true)?;
    let mask = mask.unwrap_or_else(|| Array2::from_elem(motion.data().dim(), false));
    Ok((motion, mask))
}

fn parse(
    text: &str,
    skeleton: &Skeleton,
    fps: f64,
    file: &str,
    missing: bool,
) -> Result<(Motion, Option<Array2<bool>>)> {
    if skeleton.convention() != Convention::Acclaim {
        return Err(parse_error(file, 1, "AMC needs an Acclaim (ASF) skeleton, not a BVH one"));
    }
    let mut r = Reader::new(skeleton, file, missing);
    let mut last_line = 0;
    for (idx, raw) in text.lines().enumerate() {
        last_line = idx + 1;
        r.line(idx + 1, raw)?;
    }
    let end = last_line.max(1);
    r.finish_frame(end)?;
    if r.n_frames == 0 {
        return Err(parse_error(file, end, "no frames found (expected a frame number line)"));
    }
    let (n, nch) = (r.n_frames, r.row.len());
    let data = Array2::from_shape_vec((n, nch), r.values).map_err(|e| Error::Shape {
        what: "AMC data",
        expected: format!("{n}x{nch}"),
        got: e.to_string(),
    })?;
    Motion::with_skeleton_checked(data, skeleton.clone(), fps, missing)
}

/// The state of an AMC read: values so far, the open frame and its bones.
struct Reader<'a> {
    skeleton: &'a Skeleton,
    file: &'a str,
    missing: bool,
    /// First column of each joint.
    first_col: Vec<usize>,
    names: HashMap<&'a str, usize>,
    /// Joints with channels (each must appear once per frame).
    with_dofs: Vec<usize>,
    values: Vec<f64>,
    radians: bool,
    /// The open frame: (number, line).
    frame: Option<(i64, usize)>,
    seen: Vec<bool>,
    row: Vec<f64>,
    n_frames: usize,
}

impl<'a> Reader<'a> {
    fn new(skeleton: &'a Skeleton, file: &'a str, missing: bool) -> Reader<'a> {
        let joints = skeleton.joints();
        let mut first_col = Vec::with_capacity(joints.len());
        let mut c = 0;
        for j in joints {
            first_col.push(c);
            c += j.channels.len();
        }
        Reader {
            skeleton,
            file,
            missing,
            first_col,
            names: joints.iter().enumerate().map(|(i, j)| (j.name.as_str(), i)).collect(),
            with_dofs: (0..joints.len()).filter(|&i| !joints[i].channels.is_empty()).collect(),
            values: Vec::new(),
            radians: false,
            frame: None,
            seen: vec![false; joints.len()],
            row: vec![0.0; c],
            n_frames: 0,
        }
    }

    fn line(&mut self, line: usize, raw: &str) -> Result<()> {
        let file = self.file;
        let mut toks = raw.split_whitespace();
        let Some(first) = toks.next() else { return Ok(()) };
        if first.starts_with('#') {
            return Ok(());
        }
        if let Some(kw) = first.strip_prefix(':') {
            if self.frame.is_some() {
                let message =
                    format!("unexpected header keyword `:{}` after the first frame", shorten(kw));
                return Err(parse_error(file, line, message));
            }
            match kw.to_ascii_uppercase().as_str() {
                "DEGREES" => self.radians = false,
                "RADIANS" => self.radians = true,
                _ => {}
            }
            return Ok(());
        }
        if first.bytes().all(|b| b.is_ascii_digit()) {
            if toks.next().is_some() {
                let message = "frame number line: expected only the frame number";
                return Err(parse_error(file, line, message));
            }
            return self.frame_number(line, first);
        }
        self.bone_line(line, first, toks)
    }

    /// A frame number line: closes the open frame, opens the next.
    fn frame_number(&mut self, line: usize, token: &str) -> Result<()> {
        let file = self.file;
        let num: i64 = token.parse().map_err(|_| {
            parse_error(file, line, format!("frame number `{}` is too large", shorten(token)))
        })?;
        self.finish_frame(line)?;
        if let Some((prev, _)) = self.frame {
            if prev.checked_add(1) != Some(num) {
                let message =
                    format!("expected frame number {}, found {num}", prev.saturating_add(1));
                return Err(parse_error(file, line, message));
            }
        }
        let max = MAX_FRAMES;
        if self.n_frames >= max {
            return Err(limit_error(
                file,
                line,
                "max_frames",
                max,
                format!("more than {max} frames"),
            ));
        }
        self.frame = Some((num, line));
        self.n_frames += 1;
        Ok(())
    }

    /// `bone v1 v2 ..` inside a frame.
    fn bone_line<'t>(
        &mut self,
        line: usize,
        bone: &str,
        toks: impl Iterator<Item = &'t str>,
    ) -> Result<()> {
        let file = self.file;
        let Some(&ji) = self.names.get(bone) else {
            let message = if self.frame.is_none() {
                format!("expected a frame number, found `{}`", shorten(bone))
            } else {
                format!("unknown bone `{}` (not in the skeleton)", shorten(bone))
            };
            return Err(parse_error(file, line, message));
        };
        let Some((num, _)) = self.frame else {
            let message = format!("expected a frame number before bone `{}`", shorten(bone));
            return Err(parse_error(file, line, message));
        };
        if self.seen[ji] {
            return Err(parse_error(
                file,
                line,
                format!("bone `{bone}` appears twice in frame {num}"),
            ));
        }
        self.seen[ji] = true;
        let channels = &self.skeleton.joints()[ji].channels;
        let base = self.first_col[ji];
        let mut count = 0;
        for t in toks {
            if count < channels.len() {
                let what = format!("bone `{bone}` value {}", count + 1);
                let mut v = parse_value(t, file, line, &what, self.missing)?;
                if self.radians && channels[count].is_rotation() {
                    v = v.to_degrees();
                }
                self.row[base + count] = v;
            }
            count += 1;
        }
        if count != channels.len() {
            let message =
                format!("bone `{bone}`: expected {} values, found {count}", channels.len());
            return Err(parse_error(file, line, message));
        }
        Ok(())
    }

    /// Close the open frame (if any): every bone with dofs must have had its line.
    fn finish_frame(&mut self, at_line: usize) -> Result<()> {
        let Some((num, fline)) = self.frame else { return Ok(()) };
        if let Some(&missing) = self.with_dofs.iter().find(|&&i| !self.seen[i]) {
            let message = format!(
                "frame {num} (line {fline}) has no line for bone `{}` (truncated file?)",
                self.skeleton.joints()[missing].name
            );
            return Err(parse_error(self.file, at_line, message));
        }
        self.values.extend_from_slice(&self.row);
        self.seen.iter_mut().for_each(|s| *s = false);
        Ok(())
    }
}

/// The motion as AMC text (`:FULLY-SPECIFIED`, `:DEGREES`, frames numbered from 1, bones
/// in skeleton order, values as shortest round-trip decimals so reading back is exact). A
/// non-finite value (which a [`Motion`] cannot hold) is an error, never written.
pub fn amc_string(motion: &Motion) -> Result<String> {
    let skel = motion
        .skeleton()
        .filter(|s| s.convention() == Convention::Acclaim)
        .ok_or(Error::NotAvailable("writing AMC needs a motion with an Acclaim (ASF) skeleton"))?;
    check_finite_motion("AMC output", motion.data(), motion.channel_names())?;
    let mut out = String::with_capacity(motion.n_frames() * motion.n_channels() * 12);
    out.push_str("# written by idrppo\n:FULLY-SPECIFIED\n:DEGREES\n");
    let data = motion.data();
    for (f, row) in data.rows().into_iter().enumerate() {
        let _ = writeln!(out, "{}", f + 1);
        let mut col = 0;
        for j in skel.joints() {
            if j.channels.is_empty() {
                continue;
            }
            out.push_str(&j.name);
            for _ in &j.channels {
                out.push(' ');
                out.push_str(&fmt_f64(row[col]));
                col += 1;
            }
            out.push('\n');
        }
    }
    Ok(out)
}

/// Write the motion as an AMC file (see [`amc_string`]).
pub fn write_amc(path: impl AsRef<Path>, motion: &Motion) -> Result<()> {
    let text = amc_string(motion)?;
    super::write_text(path.as_ref(), &text)
}
