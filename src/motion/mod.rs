//! Motion data: skeletons, motion clips, file formats, forward kinematics, preparation,
//! gait-cycle cutting and a parametric gait generator.
//!
//! # Public API at a glance
//!
//! * [`Skeleton`], [`Joint`], [`Channel`], [`Axis`], [`Convention`]: a skeleton read from
//!   ASF or BVH, or built in code ([`generate::cmu_skeleton`]).
//! * [`Motion`]: frames × channels (`Array2<f64>`, angles in degrees), channel names,
//!   frame rate and an optional skeleton. Accessors [`Motion::data`], [`Motion::data_mut`],
//!   [`Motion::channel_names`], [`Motion::fps`], [`Motion::n_frames`], [`Motion::skeleton`].
//! * [`asf`]: `read_asf(path) -> Result<Skeleton>`, `parse_asf(&str, name) -> Result<Skeleton>`.
//! * [`amc`]: `read_amc(path, &Skeleton, fps) -> Result<Motion>`, `parse_amc(&str, &Skeleton, fps, name)`,
//!   `write_amc(path, &Motion)`, `amc_string(&Motion) -> Result<String>`.
//! * [`bvh`]: `read_bvh(path) -> Result<Motion>`, `read_bvh_with(path, &BvhOptions)`,
//!   `parse_bvh(&str, name, &BvhOptions)`, `write_bvh(path, &Motion)`, `bvh_string(&Motion)`,
//!   `acclaim_to_bvh(&Motion) -> Result<Motion>`.
//! * [`fk`]: `joint_positions_mm(&Motion) -> Result<Array3<f64>>` (frames × joints × 3, mm),
//!   `joint_positions(&Motion)` (file length units), `root_relative(&Array3) -> Array3`,
//!   `joint_names(&Skeleton) -> Vec<String>`.
//! * [`prepare`]: `drop_constant_channels` / [`prepare::ChannelSelection::restore`],
//!   `differentiate_channels` / [`prepare::Differenced::integrate`], `unwrap_angles`,
//!   `wrap_angles`, `resample_to_frames`, `resample_fps`, `sample_at`, channel masks.
//! * [`cycles`]: `find_contacts`, `cut_cycles`, `resample_frames`, `trim_frozen_end`.
//! * [`generate`]: [`generate::GaitParams`], `walk`, `run`, `walk_run_pair`, `cmu_skeleton`.
//!
//! Conventions: Y is up. Angles in a [`Motion`] are degrees. Lengths are in the file's
//! units; [`Skeleton::unit_mm`] converts them to millimetres (ASF: 25.4 / `length`
//! from `:units`, i.e. 56.444 mm for CMU; BVH: 10 by default, centimetres).

use std::path::Path;

use ndarray::{Array2, ArrayView2, ArrayViewMut2};

use crate::{Error, Result};

pub mod amc;
pub mod asf;
pub mod bvh;
pub mod cycles;
pub mod fk;
pub mod generate;
pub mod prepare;

/// A coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Axis {
    /// X.
    X,
    /// Y (up).
    Y,
    /// Z.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
    fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }
    fn from_letter(c: char) -> Option<Axis> {
        match c.to_ascii_uppercase() {
            'X' => Some(Axis::X),
            'Y' => Some(Axis::Y),
            'Z' => Some(Axis::Z),
            _ => None,
        }
    }
}

/// One degree of freedom of a joint: a translation or a rotation about an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Channel {
    /// Translation along an axis (file length units).
    Translation(Axis),
    /// Rotation about an axis (degrees).
    Rotation(Axis),
}

impl Channel {
    /// The Acclaim root's channels, `TX TY TZ RX RY RZ` (the ASF default `order`).
    pub fn acclaim_root() -> Vec<Channel> {
        vec![
            Channel::Translation(Axis::X),
            Channel::Translation(Axis::Y),
            Channel::Translation(Axis::Z),
            Channel::Rotation(Axis::X),
            Channel::Rotation(Axis::Y),
            Channel::Rotation(Axis::Z),
        ]
    }

    /// The axis.
    pub fn axis(self) -> Axis {
        match self {
            Channel::Translation(a) | Channel::Rotation(a) => a,
        }
    }
    /// True for rotations.
    pub fn is_rotation(self) -> bool {
        matches!(self, Channel::Rotation(_))
    }
    /// The Acclaim spelling: `TX`.. for translations, `rx`.. for rotations (root uses `RX`..).
    pub fn acclaim_name(self, root: bool) -> String {
        match self {
            Channel::Translation(a) => format!("T{}", a.letter()),
            Channel::Rotation(a) if root => format!("R{}", a.letter()),
            Channel::Rotation(a) => format!("r{}", a.letter().to_ascii_lowercase()),
        }
    }
    /// The BVH spelling: `Xposition`, `Zrotation`, ...
    pub fn bvh_name(self) -> String {
        match self {
            Channel::Translation(a) => format!("{}position", a.letter()),
            Channel::Rotation(a) => format!("{}rotation", a.letter()),
        }
    }
    /// Parse an Acclaim dof (`rx`, `TX`, `l` is not supported) or a BVH channel name.
    pub fn parse(token: &str) -> Option<Channel> {
        let lower = token.to_ascii_lowercase();
        let mut chars = lower.chars();
        match lower.len() {
            2 => {
                let k = chars.next()?;
                let a = Axis::from_letter(chars.next()?)?;
                match k {
                    't' => Some(Channel::Translation(a)),
                    'r' => Some(Channel::Rotation(a)),
                    _ => None,
                }
            }
            9 => {
                let a = Axis::from_letter(chars.next()?)?;
                match lower.get(1..)? {
                    "position" => Some(Channel::Translation(a)),
                    "rotation" => Some(Channel::Rotation(a)),
                    _ => None,
                }
            }
            _ => None,
        }
    }
}

/// How a skeleton's joints and channels are to be interpreted by forward kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Convention {
    /// Acclaim ASF/AMC: each joint is a bone with a global rest `direction`·`length` and
    /// an `axis` frame C; R_world = R_world(parent)·C·M·C⁻¹, with M composed so that the
    /// first listed dof is applied first; positions are bone **ends**.
    Acclaim,
    /// BVH: each joint has an `OFFSET` in its parent's frame; rotations are composed in
    /// listed order (R = R_first·R_second·R_third); positions are joint **starts**.
    Bvh,
}

/// One joint (ASF bone or BVH joint / end site).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Joint {
    /// Name (`root` for the ASF root).
    pub name: String,
    /// Index of the parent joint; `None` for the root.
    pub parent: Option<usize>,
    /// Acclaim: the bone vector `length·direction` in the global rest frame.
    /// BVH: the `OFFSET` from the parent joint, in the parent's frame.
    /// For the Acclaim root: the `position` of `:root`.
    pub offset: [f64; 3],
    /// Acclaim `axis` angles in degrees (the root: its `orientation`); zero for BVH.
    pub axis: [f64; 3],
    /// Order in which the `axis` angles (and, for the Acclaim root, the root rotations)
    /// are applied, first applied first.
    pub axis_order: [Axis; 3],
    /// The joint's channels, in file order.
    pub channels: Vec<Channel>,
    /// Acclaim `limits`, one pair per channel (empty if none were given).
    pub limits: Vec<(f64, f64)>,
    /// True for a BVH `End Site`.
    pub end_site: bool,
}

impl Joint {
    /// A joint with no channels, zero offset and zero axis.
    pub fn new(name: impl Into<String>, parent: Option<usize>) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset: [0.0; 3],
            axis: [0.0; 3],
            axis_order: [Axis::X, Axis::Y, Axis::Z],
            channels: Vec::new(),
            limits: Vec::new(),
            end_site: false,
        }
    }
}

/// A skeleton: joints (root first), their channels and the length unit.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Skeleton {
    name: String,
    convention: Convention,
    joints: Vec<Joint>,
    unit_mm: f64,
    /// A topological order (parents before children).
    topo: Vec<usize>,
}

impl Skeleton {
    /// Build and validate a skeleton. Joint 0 must be the only root; every parent index
    /// must exist; the hierarchy must be a tree (no cycles); names must be unique.
    pub fn new(
        name: impl Into<String>,
        convention: Convention,
        joints: Vec<Joint>,
        unit_mm: f64,
    ) -> Result<Skeleton> {
        let bad = |reason: &'static str, value: String| Error::InvalidParameter {
            name: "skeleton",
            value,
            reason,
        };
        if joints.is_empty() {
            return Err(bad("a skeleton needs at least a root joint", "0 joints".into()));
        }
        if !(unit_mm.is_finite() && unit_mm > 0.0) {
            return Err(Error::InvalidParameter {
                name: "unit_mm",
                value: unit_mm.to_string(),
                reason: "must be finite and positive",
            });
        }
        let n = joints.len();
        let mut children = vec![Vec::new(); n];
        let mut names = std::collections::HashSet::new();
        for (i, j) in joints.iter().enumerate() {
            if !names.insert(j.name.as_str()) {
                return Err(bad("duplicate joint name", j.name.clone()));
            }
            match j.parent {
                None if i != 0 => return Err(bad("only joint 0 may be the root", j.name.clone())),
                Some(_) if i == 0 => return Err(bad("joint 0 must be the root", j.name.clone())),
                Some(p) if p >= n || p == i => {
                    return Err(bad("parent index out of range", j.name.clone()))
                }
                Some(p) => children[p].push(i),
                None => {}
            }
            if !j.limits.is_empty() && j.limits.len() != j.channels.len() {
                return Err(bad("limits must have one pair per channel", j.name.clone()));
            }
        }
        let mut topo = Vec::with_capacity(n);
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            topo.push(i);
            stack.extend(children[i].iter().rev());
        }
        if topo.len() != n {
            let mut seen = vec![false; n];
            for &i in &topo {
                seen[i] = true;
            }
            let first = seen.iter().position(|s| !s).unwrap_or(0);
            return Err(bad(
                "joint is not connected to the root (cycle in the hierarchy)",
                joints[first].name.clone(),
            ));
        }
        Ok(Skeleton { name: name.into(), convention, joints, unit_mm, topo })
    }

    /// The skeleton's name (ASF `:name`, BVH root name or given).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The FK convention.
    pub fn convention(&self) -> Convention {
        self.convention
    }
    /// The joints, root first.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.joints.len()
    }
    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }
    /// Millimetres per file length unit.
    pub fn unit_mm(&self) -> f64 {
        self.unit_mm
    }
    /// Change the length unit (millimetres per file unit).
    pub fn set_unit_mm(&mut self, unit_mm: f64) -> Result<()> {
        if !(unit_mm.is_finite() && unit_mm > 0.0) {
            return Err(Error::InvalidParameter {
                name: "unit_mm",
                value: unit_mm.to_string(),
                reason: "must be finite and positive",
            });
        }
        self.unit_mm = unit_mm;
        Ok(())
    }
    /// Joint indices with parents before children.
    pub fn topological_order(&self) -> &[usize] {
        &self.topo
    }
    /// Children of a joint, in joint order.
    pub fn children(&self, joint: usize) -> Vec<usize> {
        (0..self.joints.len()).filter(|&i| self.joints[i].parent == Some(joint)).collect()
    }
    /// Every channel as (joint index, channel), joints in order, each joint's channels in
    /// file order. This is the column layout of a [`Motion`] with this skeleton.
    pub fn channel_layout(&self) -> Vec<(usize, Channel)> {
        self.joints
            .iter()
            .enumerate()
            .flat_map(|(i, j)| j.channels.iter().map(move |&c| (i, c)))
            .collect()
    }
    /// Total number of channels.
    pub fn n_channels(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }
    /// Channel names `joint.channel` (`root.TX`, `lfemur.rx` for Acclaim;
    /// `root.Xposition` for BVH), in [`Skeleton::channel_layout`] order.
    pub fn channel_names(&self) -> Vec<String> {
        self.channel_layout()
            .into_iter()
            .map(|(i, c)| {
                let j = &self.joints[i];
                let cname = match self.convention {
                    Convention::Acclaim => c.acclaim_name(j.parent.is_none()),
                    Convention::Bvh => c.bvh_name(),
                };
                format!("{}.{}", j.name, cname)
            })
            .collect()
    }
}

/// A motion clip: frames × channels, angles in degrees.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Motion {
    data: Array2<f64>,
    channel_names: Vec<String>,
    fps: f64,
    skeleton: Option<Skeleton>,
}

impl Motion {
    /// A motion with explicit channel names and no skeleton.
    pub fn new(data: Array2<f64>, channel_names: Vec<String>, fps: f64) -> Result<Motion> {
        check_fps(fps)?;
        if data.ncols() != channel_names.len() {
            return Err(Error::Shape {
                what: "motion data",
                expected: format!("{} columns (one per channel name)", channel_names.len()),
                got: format!("{}x{}", data.nrows(), data.ncols()),
            });
        }
        Ok(Motion { data, channel_names, fps, skeleton: None })
    }

    /// A motion whose columns follow [`Skeleton::channel_layout`].
    pub fn with_skeleton(data: Array2<f64>, skeleton: Skeleton, fps: f64) -> Result<Motion> {
        check_fps(fps)?;
        let names = skeleton.channel_names();
        if data.ncols() != names.len() {
            return Err(Error::Shape {
                what: "motion data",
                expected: format!("{} columns (the skeleton's channels)", names.len()),
                got: format!("{}x{}", data.nrows(), data.ncols()),
            });
        }
        Ok(Motion { data, channel_names: names, fps, skeleton: Some(skeleton) })
    }

    /// The same layout, skeleton and frame rate with other data (same number of columns).
    pub fn with_data(&self, data: Array2<f64>) -> Result<Motion> {
        if data.ncols() != self.channel_names.len() {
            return Err(Error::Shape {
                what: "motion data",
                expected: format!("{} columns", self.channel_names.len()),
                got: format!("{}x{}", data.nrows(), data.ncols()),
            });
        }
        Ok(Motion {
            data,
            channel_names: self.channel_names.clone(),
            fps: self.fps,
            skeleton: self.skeleton.clone(),
        })
    }

    /// The same motion at another frame rate label (data unchanged).
    pub fn with_fps(mut self, fps: f64) -> Result<Motion> {
        check_fps(fps)?;
        self.fps = fps;
        Ok(self)
    }

    /// Frames × channels.
    pub fn data(&self) -> ArrayView2<'_, f64> {
        self.data.view()
    }
    /// Mutable view of the values (the shape cannot change).
    pub fn data_mut(&mut self) -> ArrayViewMut2<'_, f64> {
        self.data.view_mut()
    }
    /// The data matrix, consuming the motion.
    pub fn into_data(self) -> Array2<f64> {
        self.data
    }
    /// Channel names, one per column.
    pub fn channel_names(&self) -> &[String] {
        &self.channel_names
    }
    /// Column of a channel by name (`lfemur.rx`).
    pub fn channel_index(&self, name: &str) -> Option<usize> {
        self.channel_names.iter().position(|c| c == name)
    }
    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.fps
    }
    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.data.nrows()
    }
    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.data.ncols()
    }
    /// The skeleton, if known.
    pub fn skeleton(&self) -> Option<&Skeleton> {
        self.skeleton.as_ref()
    }
    /// Columns holding rotations (from the skeleton; without one, names ending in
    /// `rotation` or `.r?`/`.R?`).
    pub fn rotation_channels(&self) -> Vec<usize> {
        match &self.skeleton {
            Some(s) => s
                .channel_layout()
                .iter()
                .enumerate()
                .filter(|(_, (_, c))| c.is_rotation())
                .map(|(k, _)| k)
                .collect(),
            None => self
                .channel_names
                .iter()
                .enumerate()
                .filter(|(_, n)| {
                    let last = n.rsplit('.').next().unwrap_or("");
                    last.ends_with("rotation")
                        || (last.len() == 2 && last.to_ascii_lowercase().starts_with('r'))
                })
                .map(|(k, _)| k)
                .collect(),
        }
    }
    /// Frames `start..end` as a new motion.
    pub fn frames(&self, start: usize, end: usize) -> Result<Motion> {
        if start > end || end > self.n_frames() {
            return Err(Error::InvalidParameter {
                name: "frame range",
                value: format!("{start}..{end} of {}", self.n_frames()),
                reason: "must lie within the motion",
            });
        }
        self.with_data(self.data.slice(ndarray::s![start..end, ..]).to_owned())
    }
}

fn check_fps(fps: f64) -> Result<()> {
    if fps.is_finite() && fps > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name: "fps",
            value: fps.to_string(),
            reason: "must be finite and positive",
        })
    }
}

/// Read a file as text (invalid UTF-8 is replaced, so parsers report it as a bad token).
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes =
        std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
    })
}

/// Write text to a file.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}

/// A parse error.
pub(crate) fn parse_error(file: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Parse { file: file.into(), line, message: message.into() }
}

/// Parse a finite number, or say what was expected.
pub(crate) fn parse_number(token: &str, file: &str, line: usize, what: &str) -> Result<f64> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(parse_error(
            file,
            line,
            format!("{what}: expected a finite number, found `{}`", shorten(token)),
        )),
        Err(_) => Err(parse_error(
            file,
            line,
            format!("{what}: expected a number, found `{}`", shorten(token)),
        )),
    }
}

/// At most 40 characters of a token, for messages.
pub(crate) fn shorten(token: &str) -> String {
    if token.chars().count() > 40 {
        let s: String = token.chars().take(40).collect();
        format!("{s}...")
    } else {
        token.to_string()
    }
}

/// Format a float as the shortest text that reads back to the same value.
pub(crate) fn fmt_f64(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// File name for error messages.
pub(crate) fn display_name(path: &Path) -> String {
    path.display().to_string()
}
