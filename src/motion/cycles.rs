//! Gait cycles: foot contacts, cutting, trimming and resampling.
//!
//! The contact rule that works on CMU subject 35 (walks and jogs, 30 and 120 fps): a
//! contact of a foot is where its ankle's horizontal speed falls below
//! [`ContactParams::low_mps`] (1.0 m/s) after having been above
//! [`ContactParams::high_mps`] (2.0 m/s, the swing). Speeds are frame differences placed
//! half-way between frames, and the crossing is interpolated linearly, so contacts are
//! fractional frame times. A cycle runs from one contact of the chosen foot to the next.

use ndarray::{Array2, ArrayView2};

use super::prepare::{check_frame_count, check_tolerance, sample_at, unwrap_angles, Interp};
use super::{Convention, Motion, Skeleton};
use crate::error::check_finite;
use crate::{Error, Result};

pub use super::prepare::resample_to_frames as resample_frames;

/// Which foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Left.
    Left,
    /// Right.
    Right,
}

/// Thresholds of the contact rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// The ankle must first exceed this horizontal speed (m/s).
    pub high_mps: f64,
    /// A contact is where the speed then falls below this (m/s).
    pub low_mps: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams { high_mps: 2.0, low_mps: 1.0 }
    }
}

/// The ankle joint of a side: the end of `ltibia`/`rtibia` for Acclaim skeletons; the
/// joint `lfoot`/`rfoot` (or `LeftFoot`/`RightFoot`) for BVH ones.
pub fn ankle_joint(skeleton: &Skeleton, side: Side) -> Option<usize> {
    let names: &[&str] = match (skeleton.convention(), side) {
        (Convention::Acclaim, Side::Left) => &["ltibia"],
        (Convention::Acclaim, Side::Right) => &["rtibia"],
        (Convention::Bvh, Side::Left) => &["lfoot", "LeftFoot"],
        (Convention::Bvh, Side::Right) => &["rfoot", "RightFoot"],
    };
    names.iter().find_map(|n| skeleton.joint_index(n))
}

/// Horizontal speed (m/s) of a joint between consecutive frames (n − 1 values; value k
/// belongs to time k + 0.5).
pub fn horizontal_speed(motion: &Motion, joint: usize) -> Result<Vec<f64>> {
    let skel =
        motion.skeleton().ok_or(Error::NotAvailable("contacts need a motion with a skeleton"))?;
    if joint >= skel.n_joints() {
        return Err(Error::InvalidParameter {
            name: "joint",
            value: joint.to_string(),
            reason: "beyond the number of joints",
        });
    }
    let p = super::fk::joint_positions_mm(motion)?;
    let fps = motion.fps();
    Ok((1..motion.n_frames())
        .map(|t| {
            let dx = p[[t, joint, 0]] - p[[t - 1, joint, 0]];
            let dz = p[[t, joint, 2]] - p[[t - 1, joint, 2]];
            (dx * dx + dz * dz).sqrt() * fps / 1000.0
        })
        .collect())
}

/// Contact times (fractional frames, 0-based) of one foot.
pub fn find_contacts(motion: &Motion, side: Side, params: &ContactParams) -> Result<Vec<f64>> {
    let skel =
        motion.skeleton().ok_or(Error::NotAvailable("contacts need a motion with a skeleton"))?;
    let joint = ankle_joint(skel, side).ok_or(Error::NotAvailable(
        "no ankle joint (ltibia/rtibia, lfoot/rfoot or LeftFoot/RightFoot) in the skeleton",
    ))?;
    find_contacts_of_joint(motion, joint, params)
}

/// Contact times of any joint by the same rule.
pub fn find_contacts_of_joint(
    motion: &Motion,
    joint: usize,
    params: &ContactParams,
) -> Result<Vec<f64>> {
    if params.low_mps.partial_cmp(&params.high_mps) != Some(std::cmp::Ordering::Less) {
        return Err(Error::InvalidParameter {
            name: "ContactParams",
            value: format!("low {} high {}", params.low_mps, params.high_mps),
            reason: "low_mps must be below high_mps",
        });
    }
    let v = horizontal_speed(motion, joint)?;
    let mut armed = false;
    let mut out = Vec::new();
    for k in 0..v.len() {
        if v[k] > params.high_mps {
            armed = true;
        } else if armed && v[k] < params.low_mps && k > 0 {
            let (a, b) = (v[k - 1], v[k]);
            let frac = if a > b { (a - params.low_mps) / (a - b) } else { 1.0 };
            out.push((k - 1) as f64 + 0.5 + frac.clamp(0.0, 1.0));
            armed = false;
        }
    }
    Ok(out)
}

/// Number of frames to keep after removing frozen repeated frames at the end (frames whose
/// values all equal the previous frame's within `tolerance`; the first of the run stays).
/// `tolerance` must be finite and not negative, `data` finite.
pub fn trim_frozen_end(data: ArrayView2<'_, f64>, tolerance: f64) -> Result<usize> {
    check_tolerance(tolerance)?;
    check_finite("trim_frozen_end data", data)?;
    let mut n = data.nrows();
    while n >= 2 {
        let same = data
            .row(n - 1)
            .iter()
            .zip(data.row(n - 2).iter())
            .all(|(a, b)| (a - b).abs() <= tolerance);
        if !same {
            break;
        }
        n -= 1;
    }
    Ok(n)
}

/// One gait cycle resampled to a fixed number of frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// Start (fractional frame of the source motion).
    pub start: f64,
    /// End: the next contact (not included in `data`).
    pub end: f64,
    /// n × channels, sampled at start + (end − start)·j/n, j = 0..n, on unwrapped angles.
    pub data: Array2<f64>,
}

impl Cycle {
    /// Length in source frames.
    pub fn length(&self) -> f64 {
        self.end - self.start
    }
    /// The cycle as a motion with the template's layout, at the frame rate that keeps
    /// its duration.
    pub fn to_motion(&self, template: &Motion) -> Result<Motion> {
        let n = self.data.nrows() as f64;
        template.with_data(self.data.clone())?.with_fps(template.fps() * n / self.length())
    }
}

/// Cut the motion between consecutive contacts and resample each cycle to `n` frames
/// (periodic sampling: the end contact is the next cycle's first frame), so cycles of a
/// walk and a run pair frame by frame. Rotation channels are unwrapped first.
pub fn cut_cycles(
    motion: &Motion,
    contacts: &[f64],
    n: usize,
    interp: Interp,
) -> Result<Vec<Cycle>> {
    check_frame_count("n", n)?;
    let mut data = motion.data().to_owned();
    unwrap_angles(&mut data, &motion.rotation_channels())?;
    let mut out = Vec::new();
    for w in contacts.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::InvalidParameter {
                name: "contacts",
                value: format!("{a} then {b}"),
                reason: "must be increasing",
            });
        }
        let times: Vec<f64> = (0..n).map(|j| a + (b - a) * j as f64 / n as f64).collect();
        out.push(Cycle { start: a, end: b, data: sample_at(data.view(), &times, interp)? });
    }
    Ok(out)
}
