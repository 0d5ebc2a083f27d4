//! Acclaim motion (AMC) reader and writer.
//!
//! An AMC file has header lines (`#` comments, `:FULLY-SPECIFIED`, `:DEGREES` or
//! `:RADIANS`), then frames: a line with the frame number, then one line per bone with
//! dofs, `bonename v1 v2 …` in the ASF dof order (the root in its `order`). Lines are
//! keyed by name, in any order. Every bone with channels must appear exactly once per
//! frame; frame numbers must increase by one. Radians are converted to degrees. The
//! frame rate is not stored in AMC files, so it is an argument (CMU: 120; the derived
//! subject-35 files: 30).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use ndarray::Array2;

use super::{fmt_f64, parse_error, parse_number, shorten, Convention, Motion, Skeleton};
use crate::{Error, Result};

/// Read an AMC file for `skeleton` at `fps` frames per second.
pub fn read_amc(path: impl AsRef<Path>, skeleton: &Skeleton, fps: f64) -> Result<Motion> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_amc(&text, skeleton, fps, &super::display_name(path))
}

/// Parse AMC text; `file` names the source in error messages.
pub fn parse_amc(text: &str, skeleton: &Skeleton, fps: f64, file: &str) -> Result<Motion> {
    if skeleton.convention() != Convention::Acclaim {
        return Err(parse_error(file, 1, "AMC needs an Acclaim (ASF) skeleton, not a BVH one"));
    }
    let layout_cols: Vec<usize> = {
        let mut v = Vec::with_capacity(skeleton.n_joints());
        let mut c = 0;
        for j in skeleton.joints() {
            v.push(c);
            c += j.channels.len();
        }
        v
    };
    let nch = skeleton.n_channels();
    let names: HashMap<&str, usize> =
        skeleton.joints().iter().enumerate().map(|(i, j)| (j.name.as_str(), i)).collect();
    let with_dofs: Vec<usize> =
        (0..skeleton.n_joints()).filter(|&i| !skeleton.joints()[i].channels.is_empty()).collect();

    let mut values: Vec<f64> = Vec::new();
    let mut radians = false;
    let mut frame: Option<(i64, usize)> = None; // (number, line)
    let mut seen = vec![false; skeleton.n_joints()];
    let mut row = vec![0.0; nch];
    let mut n_frames = 0usize;

    let finish = |frame: Option<(i64, usize)>,
                  seen: &mut Vec<bool>,
                  row: &mut Vec<f64>,
                  values: &mut Vec<f64>,
                  at_line: usize|
     -> Result<()> {
        if let Some((num, fline)) = frame {
            if let Some(&missing) = with_dofs.iter().find(|&&i| !seen[i]) {
                return Err(parse_error(
                    file,
                    at_line,
                    format!(
                        "frame {num} (line {fline}) has no line for bone `{}` (truncated file?)",
                        skeleton.joints()[missing].name
                    ),
                ));
            }
            values.extend_from_slice(row);
            seen.iter_mut().for_each(|s| *s = false);
        }
        Ok(())
    };

    let mut last_line = 0;
    for (idx, raw) in text.lines().enumerate() {
        let line = idx + 1;
        last_line = line;
        let mut toks = raw.split_whitespace();
        let Some(first) = toks.next() else { continue };
        if first.starts_with('#') {
            continue;
        }
        if let Some(kw) = first.strip_prefix(':') {
            if frame.is_some() {
                return Err(parse_error(
                    file,
                    line,
                    format!("unexpected header keyword `:{}` after the first frame", shorten(kw)),
                ));
            }
            match kw.to_ascii_uppercase().as_str() {
                "DEGREES" => radians = false,
                "RADIANS" => radians = true,
                _ => {}
            }
            continue;
        }
        if first.bytes().all(|b| b.is_ascii_digit()) {
            if toks.next().is_some() {
                return Err(parse_error(
                    file,
                    line,
                    "frame number line: expected only the frame number",
                ));
            }
            let num: i64 = first.parse().map_err(|_| {
                parse_error(file, line, format!("frame number `{}` is too large", shorten(first)))
            })?;
            finish(frame, &mut seen, &mut row, &mut values, line)?;
            if let Some((prev, _)) = frame {
                if prev.checked_add(1) != Some(num) {
                    return Err(parse_error(
                        file,
                        line,
                        format!("expected frame number {}, found {num}", prev.saturating_add(1)),
                    ));
                }
            }
            frame = Some((num, line));
            n_frames += 1;
            continue;
        }
        let Some(&ji) = names.get(first) else {
            return Err(parse_error(
                file,
                line,
                if frame.is_none() {
                    format!("expected a frame number, found `{}`", shorten(first))
                } else {
                    format!("unknown bone `{}` (not in the skeleton)", shorten(first))
                },
            ));
        };
        let Some((num, _)) = frame else {
            return Err(parse_error(
                file,
                line,
                format!("expected a frame number before bone `{}`", shorten(first)),
            ));
        };
        let joint = &skeleton.joints()[ji];
        if seen[ji] {
            return Err(parse_error(
                file,
                line,
                format!("bone `{first}` appears twice in frame {num}"),
            ));
        }
        seen[ji] = true;
        let base = layout_cols[ji];
        let mut count = 0;
        for t in toks {
            if count >= joint.channels.len() {
                count += 1;
                continue;
            }
            let mut v =
                parse_number(t, file, line, &format!("bone `{first}` value {}", count + 1))?;
            if radians && joint.channels[count].is_rotation() {
                v = v.to_degrees();
            }
            row[base + count] = v;
            count += 1;
        }
        if count != joint.channels.len() {
            return Err(parse_error(
                file,
                line,
                format!("bone `{first}`: expected {} values, found {count}", joint.channels.len()),
            ));
        }
    }
    finish(frame, &mut seen, &mut row, &mut values, last_line.max(1))?;
    if n_frames == 0 {
        return Err(parse_error(
            file,
            last_line.max(1),
            "no frames found (expected a frame number line)",
        ));
    }
    let data = Array2::from_shape_vec((n_frames, nch), values).map_err(|e| Error::Shape {
        what: "AMC data",
        expected: format!("{n_frames}x{nch}"),
        got: e.to_string(),
    })?;
    Motion::with_skeleton(data, skeleton.clone(), fps)
}

/// The motion as AMC text (`:FULLY-SPECIFIED`, `:DEGREES`, frames numbered from 1, bones
/// in skeleton order, values as shortest round-trip decimals so reading back is exact).
pub fn amc_string(motion: &Motion) -> Result<String> {
    let skel = motion
        .skeleton()
        .filter(|s| s.convention() == Convention::Acclaim)
        .ok_or(Error::NotAvailable("writing AMC needs a motion with an Acclaim (ASF) skeleton"))?;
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
