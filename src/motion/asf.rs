//! Acclaim skeleton (ASF) reader.
//!
//! Reads `:units` (`length`, `angle`), `:root` (`order`, `axis`, `position`,
//! `orientation`), `:bonedata` (`begin … end` blocks with `name`, `direction`, `length`,
//! `axis … ORDER`, `dof`, `limits`) and `:hierarchy`. Other sections (`:version`,
//! `:name`, `:documentation`, unknown ones) are skipped; unknown keys inside a bone
//! (`id`, `bodymass`, `cofmass`) are ignored. Tokens are split on whitespace, so CRLF and
//! trailing spaces are fine. The skeleton's joints are the root followed by the bones in
//! `:bonedata` order; [`Skeleton::unit_mm`] is 25.4 / `length` (56.444 mm for CMU).
//! Angles given in radians (`angle rad`) are converted to degrees. Reading is linear in
//! the file size; at most [`MAX_JOINTS`] joints nested at most [`MAX_DEPTH`] deep are
//! accepted ([`crate::Error::LimitExceeded`]).

use std::collections::HashMap;
use std::path::Path;

use super::{
    limit_error, parse_error, parse_number, shorten, Axis, Channel, Convention, Joint, Skeleton,
    MAX_DEPTH, MAX_JOINTS,
};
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
    let mut p = Parser::new(file);
    for (idx, raw) in text.lines().enumerate() {
        p.last_line = idx + 1;
        let toks: Vec<&str> = raw.split_whitespace().collect();
        p.line(idx + 1, &toks)?;
    }
    p.finish()
}

/// The state of an ASF read.
struct Parser<'a> {
    file: &'a str,
    section: Section,
    length_unit: f64,
    radians: bool,
    name: String,
    root: Joint,
    root_seen: bool,
    bonedata_seen: bool,
    bones: Vec<BoneBuild>,
    current: Option<BoneBuild>,
    in_limits: bool,
    /// `:hierarchy` lines: (line, parent and children).
    hierarchy: Vec<(usize, Vec<String>)>,
    /// 0 before `begin`, 1 inside, 2 after `end`.
    hier_state: u8,
    last_line: usize,
}

impl<'a> Parser<'a> {
    fn new(file: &'a str) -> Parser<'a> {
        Parser {
            file,
            section: Section::None,
            length_unit: 1.0,
            radians: false,
            name: String::from("asf"),
            root: Joint::new("root", None),
            root_seen: false,
            bonedata_seen: false,
            bones: Vec::new(),
            current: None,
            in_limits: false,
            hierarchy: Vec::new(),
            hier_state: 0,
            last_line: 0,
        }
    }

    fn line(&mut self, line: usize, toks: &[&str]) -> Result<()> {
        let Some(&first) = toks.first() else { return Ok(()) };
        if first.starts_with('#') {
            return Ok(());
        }
        if let Some(kw) = first.strip_prefix(':') {
            return self.keyword(line, kw, toks);
        }
        match self.section {
            Section::None | Section::Skip => Ok(()),
            Section::Units => self.units_line(line, toks),
            Section::Root => self.root_line(line, toks),
            Section::Bonedata => self.bonedata_line(line, toks),
            Section::Hierarchy => self.hierarchy_line(line, toks),
        }
    }

    /// A `:section` line.
    fn keyword(&mut self, line: usize, kw: &str, toks: &[&str]) -> Result<()> {
        if let Some(b) = self.current.take() {
            let message = format!(
                "expected `end` closing the bone block opened at line {}, found `:{}`",
                b.line,
                shorten(kw)
            );
            return Err(parse_error(self.file, line, message));
        }
        self.in_limits = false;
        self.section = match kw {
            "units" => Section::Units,
            "root" => {
                self.root_seen = true;
                Section::Root
            }
            "bonedata" => {
                self.bonedata_seen = true;
                Section::Bonedata
            }
            "hierarchy" => Section::Hierarchy,
            "name" => {
                if let Some(n) = toks.get(1) {
                    self.name = n.to_string();
                }
                Section::Skip
            }
            _ => Section::Skip,
        };
        Ok(())
    }

    fn units_line(&mut self, line: usize, toks: &[&str]) -> Result<()> {
        let file = self.file;
        match toks[0] {
            "length" => {
                let [v] = numbers::<1>(&toks[1..], file, line, "units length")?;
                if v <= 0.0 {
                    return Err(parse_error(
                        file,
                        line,
                        "units length: expected a positive number",
                    ));
                }
                self.length_unit = v;
            }
            "angle" => match toks.get(1).map(|s| s.to_ascii_lowercase()).as_deref() {
                Some("deg") | Some("degree") | Some("degrees") => self.radians = false,
                Some("rad") | Some("radian") | Some("radians") => self.radians = true,
                other => {
                    let message = format!(
                        "units angle: expected `deg` or `rad`, found `{}`",
                        shorten(other.unwrap_or("nothing"))
                    );
                    return Err(parse_error(file, line, message));
                }
            },
            _ => {}
        }
        Ok(())
    }

    fn root_line(&mut self, line: usize, toks: &[&str]) -> Result<()> {
        let file = self.file;
        match toks[0] {
            "order" => self.root.channels = root_order(&toks[1..], file, line)?,
            "axis" => {
                self.root.axis_order =
                    toks.get(1).and_then(|t| parse_order(t)).ok_or_else(|| {
                        parse_error(file, line, "root axis: expected an order such as XYZ")
                    })?;
            }
            "position" => self.root.offset = numbers::<3>(&toks[1..], file, line, "root position")?,
            "orientation" => {
                let o = numbers::<3>(&toks[1..], file, line, "root orientation")?;
                self.root.axis = self.degrees(o);
            }
            _ => {}
        }
        Ok(())
    }

    /// Angles in degrees (converted when the file says `angle rad`).
    fn degrees(&self, a: [f64; 3]) -> [f64; 3] {
        if self.radians {
            a.map(f64::to_degrees)
        } else {
            a
        }
    }

    fn bonedata_line(&mut self, line: usize, toks: &[&str]) -> Result<()> {
        let file = self.file;
        let first = toks[0];
        if first == "begin" {
            if let Some(b) = &self.current {
                let message = format!(
                    "expected `end` closing the bone block opened at line {}, found `begin`",
                    b.line
                );
                return Err(parse_error(file, line, message));
            }
            if self.bones.len() + 1 >= MAX_JOINTS {
                let what = format!("more than {MAX_JOINTS} joints");
                return Err(limit_error(file, line, "max_joints", MAX_JOINTS, what));
            }
            self.current = Some(BoneBuild::new(line));
            self.in_limits = false;
            return Ok(());
        }
        if first == "end" {
            return self.end_bone(line);
        }
        let radians = self.radians;
        let Some(b) = self.current.as_mut() else {
            let message = format!("expected `begin` of a bone block, found `{}`", shorten(first));
            return Err(parse_error(file, line, message));
        };
        if self.in_limits && first.starts_with('(') {
            return push_limits(toks, &mut b.limits, file, line);
        }
        self.in_limits = first == "limits";
        b.key(toks, file, line, radians)
    }

    /// `end` of a bone block: the bone must be complete.
    fn end_bone(&mut self, line: usize) -> Result<()> {
        let file = self.file;
        let Some(b) = self.current.take() else {
            return Err(parse_error(file, line, "expected `begin` of a bone block, found `end`"));
        };
        let Some(name) = b.name.as_deref() else {
            let message = format!("bone block opened at line {} has no `name`", b.line);
            return Err(parse_error(file, line, message));
        };
        if b.direction.is_none() || b.length.is_none() {
            let message =
                format!("bone block opened at line {} needs `direction` and `length`", b.line);
            return Err(parse_error(file, line, message));
        }
        if !b.limits.is_empty() && b.limits.len() != 2 * b.dofs.len() {
            let message = format!(
                "bone `{name}`: expected {} limit pairs (one per dof), found {} numbers",
                b.dofs.len(),
                b.limits.len()
            );
            return Err(parse_error(file, line, message));
        }
        self.bones.push(b);
        self.in_limits = false;
        Ok(())
    }

    fn hierarchy_line(&mut self, line: usize, toks: &[&str]) -> Result<()> {
        let first = toks[0];
        let message = match (self.hier_state, first) {
            (0, "begin") => {
                self.hier_state = 1;
                return Ok(());
            }
            (1, "end") => {
                self.hier_state = 2;
                return Ok(());
            }
            (1, _) => {
                self.hierarchy.push((line, toks.iter().map(|s| s.to_string()).collect()));
                return Ok(());
            }
            (0, _) => format!("hierarchy: expected `begin`, found `{}`", shorten(first)),
            _ => format!("hierarchy: unexpected `{}` after `end`", shorten(first)),
        };
        Err(parse_error(self.file, line, message))
    }

    /// After the last line: check completeness, link the hierarchy, build the skeleton.
    fn finish(mut self) -> Result<Skeleton> {
        let file = self.file;
        let end_line = self.last_line.max(1);
        if let Some(b) = &self.current {
            let message =
                format!("file ends inside the bone block opened at line {} (truncated?)", b.line);
            return Err(parse_error(file, end_line, message));
        }
        if !self.root_seen {
            return Err(parse_error(file, end_line, "no `:root` section"));
        }
        if !self.bonedata_seen {
            return Err(parse_error(file, end_line, "no `:bonedata` section"));
        }
        if self.hier_state == 1 {
            let message = "file ends inside `:hierarchy` (expected `end`; truncated?)";
            return Err(parse_error(file, end_line, message));
        }
        if self.root.channels.is_empty() {
            self.root.channels = Channel::acclaim_root();
        }
        let parent = self.parents()?;
        let joints = self.joints(&parent)?;
        check_tree(&joints, file, self.hierarchy.first().map_or(end_line, |h| h.0))?;
        let unit_mm = 25.4 / self.length_unit;
        Skeleton::new(self.name, Convention::Acclaim, joints, unit_mm)
            .map_err(|e| parse_error(file, end_line, e.to_string()))
    }

    /// Parent of each joint (root 0, bones 1.. in `:bonedata` order) from `:hierarchy`.
    fn parents(&self) -> Result<Vec<Option<usize>>> {
        let file = self.file;
        let mut index: HashMap<&str, usize> = HashMap::new();
        index.insert("root", 0);
        for (k, b) in self.bones.iter().enumerate() {
            let n = b.name.as_deref().unwrap_or_default();
            if index.insert(n, k + 1).is_some() {
                let message = format!("bone name `{}` defined twice", shorten(n));
                return Err(parse_error(file, b.line, message));
            }
        }
        let mut parent: Vec<Option<usize>> = vec![None; self.bones.len() + 1];
        for (line, toks) in &self.hierarchy {
            let line = *line;
            let p = *index.get(toks[0].as_str()).ok_or_else(|| {
                let message = format!("hierarchy: unknown parent bone `{}`", shorten(&toks[0]));
                parse_error(file, line, message)
            })?;
            for c in &toks[1..] {
                let ci = *index.get(c.as_str()).ok_or_else(|| {
                    let message = format!("hierarchy: unknown child bone `{}`", shorten(c));
                    parse_error(file, line, message)
                })?;
                let problem = if ci == 0 {
                    Some("the root cannot be a child".to_string())
                } else if ci == p {
                    Some(format!("bone `{}` is its own parent", shorten(c)))
                } else if parent[ci].is_some() {
                    Some(format!("bone `{}` has two parents", shorten(c)))
                } else {
                    None
                };
                if let Some(problem) = problem {
                    return Err(parse_error(file, line, format!("hierarchy: {problem}")));
                }
                parent[ci] = Some(p);
            }
        }
        Ok(parent)
    }

    /// The root followed by the bones, with their parents.
    fn joints(&mut self, parent: &[Option<usize>]) -> Result<Vec<Joint>> {
        let mut joints = vec![self.root.clone()];
        for (k, b) in std::mem::take(&mut self.bones).into_iter().enumerate() {
            let name = b.name.unwrap_or_default();
            let Some(p) = parent.get(k + 1).copied().flatten() else {
                let message = format!("bone `{}` has no parent in `:hierarchy`", shorten(&name));
                return Err(parse_error(self.file, b.line, message));
            };
            let d = b.direction.unwrap_or([0.0; 3]);
            let len = b.length.unwrap_or(0.0);
            let mut j = Joint::new(name, Some(p));
            j.offset = d.map(|v| v * len);
            j.axis = b.axis;
            j.axis_order = b.axis_order;
            j.limits =
                b.limits.chunks(2).map(|c| (c[0], c.get(1).copied().unwrap_or(c[0]))).collect();
            j.channels = b.dofs;
            joints.push(j);
        }
        Ok(joints)
    }
}

/// Every bone reachable from the root (no cycle) and nested at most [`MAX_DEPTH`] deep;
/// one depth-first walk, linear in the number of joints.
fn check_tree(joints: &[Joint], file: &str, line: usize) -> Result<()> {
    let mut children = vec![Vec::new(); joints.len()];
    for (i, j) in joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut reached = vec![false; joints.len()];
    let mut stack = vec![(0usize, 1usize)];
    while let Some((i, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            let what = format!("bone nesting deeper than {MAX_DEPTH}");
            return Err(limit_error(file, line, "max_depth", MAX_DEPTH, what));
        }
        reached[i] = true;
        stack.extend(children[i].iter().map(|&c| (c, depth + 1)));
    }
    if let Some(i) = reached.iter().position(|r| !r) {
        let message = format!(
            "hierarchy: bone `{}` is not connected to the root (cycle)",
            shorten(&joints[i].name)
        );
        return Err(parse_error(file, line, message));
    }
    Ok(())
}

/// The root's `order` tokens (`TX TY TZ RX RY RZ`).
fn root_order(toks: &[&str], file: &str, line: usize) -> Result<Vec<Channel>> {
    let mut channels = Vec::new();
    for t in toks {
        let c = Channel::parse(t).ok_or_else(|| {
            let message =
                format!("root order: expected TX TY TZ RX RY RZ tokens, found `{}`", shorten(t));
            parse_error(file, line, message)
        })?;
        if channels.contains(&c) {
            return Err(parse_error(file, line, format!("root order: `{}` repeated", shorten(t))));
        }
        channels.push(c);
    }
    Ok(channels)
}

impl BoneBuild {
    fn new(line: usize) -> BoneBuild {
        BoneBuild {
            line,
            name: None,
            direction: None,
            length: None,
            axis: [0.0; 3],
            axis_order: [Axis::X, Axis::Y, Axis::Z],
            dofs: Vec::new(),
            limits: Vec::new(),
        }
    }

    /// A `key values..` line inside `begin .. end`.
    fn key(&mut self, toks: &[&str], file: &str, line: usize, radians: bool) -> Result<()> {
        match toks[0] {
            "name" => {
                let n = toks
                    .get(1)
                    .ok_or_else(|| parse_error(file, line, "name: expected a bone name"))?;
                self.name = Some(n.to_string());
            }
            "direction" => {
                self.direction = Some(numbers::<3>(&toks[1..], file, line, "direction")?)
            }
            "length" => {
                let [v] = numbers::<1>(&toks[1..], file, line, "length")?;
                self.length = Some(v);
            }
            "axis" => {
                let a = numbers::<3>(&toks[1..], file, line, "axis")?;
                self.axis = if radians { a.map(f64::to_degrees) } else { a };
                if let Some(t) = toks.get(4) {
                    self.axis_order = parse_order(t).ok_or_else(|| {
                        let message =
                            format!("axis: expected an order such as XYZ, found `{}`", shorten(t));
                        parse_error(file, line, message)
                    })?;
                }
            }
            "dof" => bone_dofs(&toks[1..], &mut self.dofs, file, line)?,
            "limits" => {
                self.limits.clear();
                push_limits(&toks[1..], &mut self.limits, file, line)?;
            }
            _ => {}
        }
        Ok(())
    }
}

/// A bone's `dof` tokens (rotations only), appended to `dofs`.
fn bone_dofs(toks: &[&str], dofs: &mut Vec<Channel>, file: &str, line: usize) -> Result<()> {
    for t in toks {
        let c = match Channel::parse(t) {
            Some(c @ Channel::Rotation(_)) => c,
            _ => {
                let message = format!(
                    "dof: expected rx, ry or rz, found `{}` (translation dofs are not supported)",
                    shorten(t)
                );
                return Err(parse_error(file, line, message));
            }
        };
        if dofs.contains(&c) {
            return Err(parse_error(file, line, format!("dof: `{}` repeated", shorten(t))));
        }
        dofs.push(c);
    }
    Ok(())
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
