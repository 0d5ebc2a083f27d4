//! Skeletons: axes, channels, joints and the validated joint tree.

use crate::{Error, Result};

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
    pub(crate) fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
            Axis::Z => 'Z',
        }
    }
    pub(crate) fn from_letter(c: char) -> Option<Axis> {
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
#[cfg_attr(feature = "serde", serde(try_from = "SkeletonRepr"))]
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
            if !j.offset.iter().chain(&j.axis).all(|v| v.is_finite()) {
                return Err(bad("offset and axis values must be finite", j.name.clone()));
            }
            if j.limits.iter().any(|(lo, hi)| lo.is_nan() || hi.is_nan()) {
                return Err(bad(
                    "limits must not be NaN (infinite bounds are fine)",
                    j.name.clone(),
                ));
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
    /// Joint indices with parents before children: depth first, children in joint order
    /// (the order a BVH file lists them).
    pub fn topological_order(&self) -> &[usize] {
        &self.topo
    }
    /// Children of every joint, in joint order (linear in the number of joints).
    pub(crate) fn child_lists(&self) -> Vec<Vec<usize>> {
        let mut children = vec![Vec::new(); self.joints.len()];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        children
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

/// The serialised form of a [`Skeleton`]; deserialising goes through [`Skeleton::new`], so
/// a loaded skeleton is checked (and its topological order recomputed) like a built one.
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct SkeletonRepr {
    name: String,
    convention: Convention,
    joints: Vec<Joint>,
    unit_mm: f64,
}

#[cfg(feature = "serde")]
impl TryFrom<SkeletonRepr> for Skeleton {
    type Error = Error;
    fn try_from(r: SkeletonRepr) -> Result<Skeleton> {
        Skeleton::new(r.name, r.convention, r.joints, r.unit_mm)
    }
}
