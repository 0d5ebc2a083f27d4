//! Acclaim skeleton (ASF) reader.
//!
//! Reads `:units` (`length`, `angle`), `:root` (`order`, `axis`, `position`,
//! `orientation`), `:bonedata` (`begin … end` blocks with `name`, `direction`, `length`,
//! `axis … ORDER`, `dof`, `limits`) and `:hierarchy`. Other sections (`:version`,
//! `:name`, `:documentation`, unknown ones) are skipped; unknown keys inside a bone
//! (`id`, `bodymass`, `cofmass`) are ignored. Tokens are split on whitespace, so CRLF and
//! trailing spaces are fine. The skeleton's joints are the root followed by the bones in
//! `:bonedata` order; [`Skeleton::unit_mm`] is 25.4 / `length` (56.444 mm for CMU).
//! Angles given in radians (`angle rad`) are converted to degrees.

use std::collections::HashMap;
use std::path::Path;

use super::{parse_error, parse_number, shorten, Axis, Channel, Convention, Joint, Skeleton};
use crate::Result;

/// Read an ASF file.
pub fn read_asf(path: impl AsRef<Path>) -> Result<Skeleton> {
    let path = path.as_ref();
    let text = super::read_text(path)?;
    parse_asf(&text, &super::display_name(path))
}

fn parse_order(token: &str) -> Option<[Axis; 3]> {
    let mut chars = token.chars();
    let a = Axis::from_letter(chars.next()?)?;
    let b = Axis::from_letter(chars.next()?)?;
    let c = Axis::from_letter(chars.next()?)?;
    if chars.next().is_some() || a == b || b == c || a == c {
        return None;
    }
    Some([a, b, c])
}

#[derive(PartialEq, Clone, Copy)]
enum Section {
    None,
    Units,
    Root,
    Bonedata,
    Hierarchy,
    Skip,
}

struct BoneBuild {
    line: usize,
    name: Option<String>,
    direction: Option<[f64; 3]>,
    length: Option<f64>,
    axis: [f64; 3],
    axis_order: [Axis; 3],
    dofs: Vec<Channel>,
    limits: Vec<f64>,
}

fn numbers<const N: usize>(toks: &[&str], file: &str, line: usize, what: &str) -> Result<[f64; N]> {
    if toks.len() < N {
        return Err(parse_error(
            file,
            line,
            format!("{what}: expected {N} numbers, found {}", toks.len()),
        ));
    }
    let mut out = [0.0; N];
    for (o, t) in out.iter_mut().zip(toks) {
        *o = parse_number(t, file, line, what)?;
    }
    Ok(out)
}

/// Parse ASF text; `file` names the source in error messages.
pub fn parse_asf(text: &str, file: &str) -> Result<Skeleton> {
    let mut section = Section::None;
    let mut length_unit = 1.0;
    let mut radians = false;
    let mut name = String::from("asf");
    let mut root = Joint::new("root", None);
    let mut root_seen = false;
    let mut bones: Vec<BoneBuild> = Vec::new();
    let mut current: Option<BoneBuild> = None;
    let mut in_limits = false;
    let mut hierarchy: Vec<(usize, Vec<String>)> = Vec::new();
    let mut hier_state = 0; // 0 before begin, 1 inside, 2 after end
    let mut bonedata_seen = false;
    let mut last_line = 0;

    for (idx, raw) in text.lines().enumerate() {
        let line = idx + 1;
        last_line = line;
        let toks: Vec<&str> = raw.split_whitespace().collect();
        let Some(&first) = toks.first() else {
            continue;
        };
        if first.starts_with('#') {
            continue;
        }
        if let Some(kw) = first.strip_prefix(':') {
            if let Some(b) = current.take() {
                return Err(parse_error(
                    file,
                    line,
                    format!(
                        "expected `end` closing the bone block opened at line {}, found `:{}`",
                        b.line,
                        shorten(kw)
                    ),
                ));
            }
            in_limits = false;
            section = match kw {
                "units" => Section::Units,
                "root" => {
                    root_seen = true;
                    Section::Root
                }
                "bonedata" => {
                    bonedata_seen = true;
                    Section::Bonedata
                }
                "hierarchy" => Section::Hierarchy,
                "name" => {
                    if let Some(n) = toks.get(1) {
                        name = n.to_string();
                    }
                    Section::Skip
                }
                _ => Section::Skip,
            };
            continue;
        }
        match section {
            Section::None | Section::Skip => {}
            Section::Units => match first {
                "length" => {
                    let [v] = numbers::<1>(&toks[1..], file, line, "units length")?;
                    if v <= 0.0 {
                        return Err(parse_error(
                            file,
                            line,
                            "units length: expected a positive number",
                        ));
                    }
                    length_unit = v;
                }
                "angle" => match toks.get(1).map(|s| s.to_ascii_lowercase()).as_deref() {
                    Some("deg") | Some("degree") | Some("degrees") => radians = false,
                    Some("rad") | Some("radian") | Some("radians") => radians = true,
                    other => {
                        return Err(parse_error(
                            file,
                            line,
                            format!(
                                "units angle: expected `deg` or `rad`, found `{}`",
                                shorten(other.unwrap_or("nothing"))
                            ),
                        ))
                    }
                },
                _ => {}
            },
            Section::Root => match first {
                "order" => {
                    root.channels.clear();
                    for t in &toks[1..] {
                        let c = Channel::parse(t).ok_or_else(|| {
                            parse_error(
                                file,
                                line,
                                format!(
                                    "root order: expected TX TY TZ RX RY RZ tokens, found `{}`",
                                    shorten(t)
                                ),
                            )
                        })?;
                        if root.channels.contains(&c) {
                            return Err(parse_error(
                                file,
                                line,
                                format!("root order: `{}` repeated", shorten(t)),
                            ));
                        }
                        root.channels.push(c);
                    }
                }
                "axis" => {
                    root.axis_order =
                        toks.get(1).and_then(|t| parse_order(t)).ok_or_else(|| {
                            parse_error(file, line, "root axis: expected an order such as XYZ")
                        })?;
                }
                "position" => root.offset = numbers::<3>(&toks[1..], file, line, "root position")?,
                "orientation" => {
                    let mut o = numbers::<3>(&toks[1..], file, line, "root orientation")?;
                    if radians {
                        o.iter_mut().for_each(|v| *v = v.to_degrees());
                    }
                    root.axis = o;
                }
                _ => {}
            },
            Section::Bonedata => {
                if first == "begin" {
                    if let Some(b) = &current {
                        return Err(parse_error(file, line, format!("expected `end` closing the bone block opened at line {}, found `begin`", b.line)));
                    }
                    current = Some(BoneBuild {
                        line,
                        name: None,
                        direction: None,
                        length: None,
                        axis: [0.0; 3],
                        axis_order: [Axis::X, Axis::Y, Axis::Z],
                        dofs: Vec::new(),
                        limits: Vec::new(),
                    });
                    in_limits = false;
                    continue;
                }
                let Some(b) = current.as_mut() else {
                    return Err(parse_error(
                        file,
                        line,
                        format!("expected `begin` of a bone block, found `{}`", shorten(first)),
                    ));
                };
                if first == "end" {
                    let b = current.take().expect("checked above");
                    if b.name.is_none() {
                        return Err(parse_error(
                            file,
                            line,
                            format!("bone block opened at line {} has no `name`", b.line),
                        ));
                    }
                    if b.direction.is_none() || b.length.is_none() {
                        return Err(parse_error(
                            file,
                            line,
                            format!(
                                "bone block opened at line {} needs `direction` and `length`",
                                b.line
                            ),
                        ));
                    }
                    if !b.limits.is_empty() && b.limits.len() != 2 * b.dofs.len() {
                        return Err(parse_error(
                            file,
                            line,
                            format!("bone `{}`: expected {} limit pairs (one per dof), found {} numbers", b.name.as_deref().unwrap_or(""), b.dofs.len(), b.limits.len()),
                        ));
                    }
                    bones.push(b);
                    in_limits = false;
                    continue;
                }
                if in_limits && first.starts_with('(') {
                    push_limits(&toks, &mut b.limits, file, line)?;
                    continue;
                }
                in_limits = false;
                match first {
                    "name" => {
                        let n = toks
                            .get(1)
                            .ok_or_else(|| parse_error(file, line, "name: expected a bone name"))?;
                        b.name = Some(n.to_string());
                    }
                    "direction" => {
                        b.direction = Some(numbers::<3>(&toks[1..], file, line, "direction")?)
                    }
                    "length" => {
                        let [v] = numbers::<1>(&toks[1..], file, line, "length")?;
                        b.length = Some(v);
                    }
                    "axis" => {
                        let mut a = numbers::<3>(&toks[1..], file, line, "axis")?;
                        if radians {
                            a.iter_mut().for_each(|v| *v = v.to_degrees());
                        }
                        b.axis = a;
                        if let Some(t) = toks.get(4) {
                            b.axis_order = parse_order(t).ok_or_else(|| {
                                parse_error(
                                    file,
                                    line,
                                    format!(
                                        "axis: expected an order such as XYZ, found `{}`",
                                        shorten(t)
                                    ),
                                )
                            })?;
                        }
                    }
                    "dof" => {
                        for t in &toks[1..] {
                            let c = match Channel::parse(t) {
                                Some(c @ Channel::Rotation(_)) => c,
                                _ => {
                                    return Err(parse_error(file, line, format!("dof: expected rx, ry or rz, found `{}` (translation dofs are not supported)", shorten(t))))
                                }
                            };
                            if b.dofs.contains(&c) {
                                return Err(parse_error(
                                    file,
                                    line,
                                    format!("dof: `{}` repeated", shorten(t)),
                                ));
                            }
                            b.dofs.push(c);
                        }
                    }
                    "limits" => {
                        b.limits.clear();
                        push_limits(&toks[1..], &mut b.limits, file, line)?;
                        in_limits = true;
                    }
                    _ => {}
                }
            }
            Section::Hierarchy => match (hier_state, first) {
                (0, "begin") => hier_state = 1,
                (0, _) => {
                    return Err(parse_error(
                        file,
                        line,
                        format!("hierarchy: expected `begin`, found `{}`", shorten(first)),
                    ))
                }
                (1, "end") => hier_state = 2,
                (1, _) => hierarchy.push((line, toks.iter().map(|s| s.to_string()).collect())),
                _ => {
                    return Err(parse_error(
                        file,
                        line,
                        format!("hierarchy: unexpected `{}` after `end`", shorten(first)),
                    ))
                }
            },
        }
    }
    let end_line = last_line.max(1);
    if let Some(b) = current {
        return Err(parse_error(
            file,
            end_line,
            format!("file ends inside the bone block opened at line {} (truncated?)", b.line),
        ));
    }
    if !root_seen {
        return Err(parse_error(file, end_line, "no `:root` section"));
    }
    if !bonedata_seen {
        return Err(parse_error(file, end_line, "no `:bonedata` section"));
    }
    if hier_state == 1 {
        return Err(parse_error(
            file,
            end_line,
            "file ends inside `:hierarchy` (expected `end`; truncated?)",
        ));
    }
    if root.channels.is_empty() {
        root.channels = Channel::acclaim_root();
    }

    // Indices: root 0, bones 1.. in bonedata order.
    let mut index: HashMap<String, usize> = HashMap::new();
    index.insert("root".into(), 0);
    for (k, b) in bones.iter().enumerate() {
        let n = b.name.clone().unwrap_or_default();
        if index.insert(n.clone(), k + 1).is_some() {
            return Err(parse_error(
                file,
                b.line,
                format!("bone name `{}` defined twice", shorten(&n)),
            ));
        }
    }
    let mut parent: Vec<Option<usize>> = vec![None; bones.len() + 1];
    for (line, toks) in &hierarchy {
        let p = *index.get(&toks[0]).ok_or_else(|| {
            parse_error(
                file,
                *line,
                format!("hierarchy: unknown parent bone `{}`", shorten(&toks[0])),
            )
        })?;
        for c in &toks[1..] {
            let ci = *index.get(c).ok_or_else(|| {
                parse_error(file, *line, format!("hierarchy: unknown child bone `{}`", shorten(c)))
            })?;
            if ci == 0 {
                return Err(parse_error(file, *line, "hierarchy: the root cannot be a child"));
            }
            if ci == p {
                return Err(parse_error(
                    file,
                    *line,
                    format!("hierarchy: bone `{}` is its own parent", shorten(c)),
                ));
            }
            if parent[ci].is_some() {
                return Err(parse_error(
                    file,
                    *line,
                    format!("hierarchy: bone `{}` has two parents", shorten(c)),
                ));
            }
            parent[ci] = Some(p);
        }
    }
    let mut joints = vec![root];
    for (k, b) in bones.into_iter().enumerate() {
        let name = b.name.unwrap_or_default();
        let Some(p) = parent[k + 1] else {
            return Err(parse_error(
                file,
                b.line,
                format!("bone `{}` has no parent in `:hierarchy`", shorten(&name)),
            ));
        };
        let d = b.direction.unwrap_or([0.0; 3]);
        let len = b.length.unwrap_or(0.0);
        let mut j = Joint::new(name, Some(p));
        j.offset = [d[0] * len, d[1] * len, d[2] * len];
        j.axis = b.axis;
        j.axis_order = b.axis_order;
        j.limits = b.limits.chunks(2).map(|c| (c[0], c.get(1).copied().unwrap_or(c[0]))).collect();
        j.channels = b.dofs;
        joints.push(j);
    }
    // Cycles: every bone must be reachable from the root.
    let n = joints.len();
    let mut reach = vec![false; n];
    reach[0] = true;
    let mut changed = true;
    while changed {
        changed = false;
        for i in 1..n {
            if let Some(p) = joints[i].parent {
                if reach[p] && !reach[i] {
                    reach[i] = true;
                    changed = true;
                }
            }
        }
    }
    if let Some(i) = reach.iter().position(|r| !r) {
        let line = hierarchy.first().map(|h| h.0).unwrap_or(end_line);
        return Err(parse_error(
            file,
            line,
            format!(
                "hierarchy: bone `{}` is not connected to the root (cycle)",
                shorten(&joints[i].name)
            ),
        ));
    }
    let unit_mm = 25.4 / length_unit;
    Skeleton::new(name, Convention::Acclaim, joints, unit_mm)
        .map_err(|e| parse_error(file, end_line, e.to_string()))
}

fn push_limits(toks: &[&str], out: &mut Vec<f64>, file: &str, line: usize) -> Result<()> {
    for t in toks {
        let s = t.trim_start_matches('(').trim_end_matches(')');
        if s.is_empty() {
            continue;
        }
        let v = match s.to_ascii_lowercase().as_str() {
            "inf" | "+inf" => f64::INFINITY,
            "-inf" => f64::NEG_INFINITY,
            _ => parse_number(s, file, line, "limits")?,
        };
        out.push(v);
    }
    Ok(())
}
