//! Feet: contact, skating, flight (the crate's one definition) and cadence.

use ndarray::{Array2, ArrayView3};

use super::{check_axis, check_joint_index, check_joints, check_nonneg, check_positive};
use crate::error::{Error, Result};

/// How foot contact is decided: a foot joint is in contact with the ground when
/// its height (coordinate `vertical_axis`) is at most `floor + height_threshold`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootContact {
    /// Index of the vertical axis (0, 1 or 2). Default 1 (Y up, as in CMU data).
    pub vertical_axis: usize,
    /// Height above the floor below which a foot is in contact (same units as the
    /// positions). Default 30 mm, which also makes "flight" (no foot in contact)
    /// the both-feet-above-30-mm rule of the transfer protocol.
    pub height_threshold: f64,
    /// The floor height. `None` (default) estimates it as the lowest height of any
    /// given foot joint over the sequence, so all foot joints should be of the same
    /// kind (e.g. both ankles, or both toes).
    pub floor: Option<f64>,
    /// With `floor: None`, estimate one floor per foot joint (its own lowest height
    /// over the sequence) instead of one for all: robust to feet of different
    /// heights (a skeleton's left and right toes). Default `false`.
    pub floor_per_foot: bool,
}

impl Default for FootContact {
    fn default() -> Self {
        Self { vertical_axis: 1, height_threshold: 30.0, floor: None, floor_per_foot: false }
    }
}

impl FootContact {
    fn validate(&self) -> Result<()> {
        check_axis(self.vertical_axis)?;
        check_nonneg("height_threshold", self.height_threshold)?;
        if let Some(f) = self.floor {
            if !f.is_finite() {
                return Err(Error::InvalidParameter {
                    name: "floor",
                    value: f.to_string(),
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }
}

/// Contact flags `frames x feet` (`true` = in contact), and the floor height used.
fn contacts(
    joints: &ArrayView3<'_, f64>,
    feet: &[usize],
    cfg: &FootContact,
) -> Result<(Array2<bool>, f64)> {
    check_joints("joints", joints)?;
    cfg.validate()?;
    let (n, j, _) = joints.dim();
    if feet.is_empty() {
        return Err(Error::InvalidParameter {
            name: "feet",
            value: "[]".into(),
            reason: "at least one foot joint is needed",
        });
    }
    for &f in feet {
        check_joint_index("foot joint", f, j)?;
    }
    if n == 0 {
        return Err(Error::TooFewFrames { what: "foot contact", needed: 1, got: 0 });
    }
    let v = cfg.vertical_axis;
    let lowest = |f: usize| (0..n).map(|t| joints[[t, f, v]]).fold(f64::INFINITY, f64::min);
    let floors: Vec<f64> = match cfg.floor {
        Some(f) => vec![f; feet.len()],
        None if cfg.floor_per_foot => feet.iter().map(|&f| lowest(f)).collect(),
        None => vec![feet.iter().map(|&f| lowest(f)).fold(f64::INFINITY, f64::min); feet.len()],
    };
    let floor = floors.iter().copied().fold(f64::INFINITY, f64::min);
    let flags = Array2::from_shape_fn((n, feet.len()), |(t, i)| {
        joints[[t, feet[i], v]] <= floors[i] + cfg.height_threshold
    });
    Ok((flags, floor))
}

/// Foot contact flags, `frames x feet` (`true` = foot `feet[i]` is in contact at
/// that frame; see [`FootContact`]).
///
/// # Errors
/// [`Error::Shape`], [`Error::NonFinite`], [`Error::InvalidParameter`] for an empty
/// or out-of-range foot list or a bad configuration, [`Error::TooFewFrames`] for no frames.
pub fn foot_contacts(
    joints: ArrayView3<'_, f64>,
    feet: &[usize],
    cfg: &FootContact,
) -> Result<Array2<bool>> {
    contacts(&joints, feet, cfg).map(|(c, _)| c)
}

/// Foot skating result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootSkating {
    /// Mean horizontal speed (units per second, e.g. mm/s) of the feet over the
    /// transitions in which the foot is in contact at both frames; 0 when there is
    /// no such transition (see `contact_transitions`).
    pub mean_speed: f64,
    /// Number of (foot, transition) pairs in contact that were averaged.
    pub contact_transitions: usize,
    /// The floor height used.
    pub floor: f64,
}

/// Foot skating: mean horizontal foot speed while the foot is in contact (at both
/// ends of a frame-to-frame transition). Horizontal = the two axes other than
/// `cfg.vertical_axis`; speed = displacement x `fps`. Feet that stay planted give 0.
///
/// # Errors
/// As [`foot_contacts`]; [`Error::InvalidParameter`] unless `fps` is finite and positive.
pub fn foot_skating(
    joints: ArrayView3<'_, f64>,
    feet: &[usize],
    fps: f64,
    cfg: &FootContact,
) -> Result<FootSkating> {
    check_positive("fps", fps)?;
    let (c, floor) = contacts(&joints, feet, cfg)?;
    let v = cfg.vertical_axis;
    let horiz: Vec<usize> = (0..3).filter(|&a| a != v).collect();
    let n = joints.dim().0;
    let mut sum = 0.0;
    let mut count = 0usize;
    for t in 0..n.saturating_sub(1) {
        for (i, &f) in feet.iter().enumerate() {
            if c[[t, i]] && c[[t + 1, i]] {
                let d2: f64 = horiz
                    .iter()
                    .map(|&a| (joints[[t + 1, f, a]] - joints[[t, f, a]]).powi(2))
                    .sum();
                sum += d2.sqrt() * fps;
                count += 1;
            }
        }
    }
    Ok(FootSkating {
        mean_speed: if count > 0 { sum / count as f64 } else { 0.0 },
        contact_transitions: count,
        floor,
    })
}

/// Flight frames: `true` where every given foot is above its floor plus
/// `height_threshold` (no foot in contact; see [`FootContact`]). The one definition of
/// flight in the crate: with the default [`FootContact`] it is the transfer protocol's
/// "both feet above 30 mm" rule; [`crate::motion::generate::flight_frames`] calls it with
/// the floor at the ground (y = 0).
///
/// # Errors
/// As [`foot_contacts`].
pub fn flight_frames(
    joints: ArrayView3<'_, f64>,
    feet: &[usize],
    cfg: &FootContact,
) -> Result<Vec<bool>> {
    let (c, _) = contacts(&joints, feet, cfg)?;
    Ok(c.outer_iter().map(|row| row.iter().all(|&x| !x)).collect())
}

/// Flight-phase share: the share of [`flight_frames`]. With the default
/// [`FootContact`] this is the "both feet above 30 mm" rule: about 0.29 of a real
/// jog cycle, 0 for walks.
///
/// # Errors
/// As [`foot_contacts`].
pub fn flight_share(joints: ArrayView3<'_, f64>, feet: &[usize], cfg: &FootContact) -> Result<f64> {
    let f = flight_frames(joints, feet, cfg)?;
    Ok(f.iter().filter(|&&x| x).count() as f64 / f.len() as f64)
}

/// Cadence estimated from foot contacts.
#[derive(Debug, Clone, PartialEq)]
pub struct Cadence {
    /// For each foot, the touch-down frames: frames `t >= 1` where the foot is in
    /// contact and was not at `t - 1` (a foot already down at frame 0 is not counted).
    pub touchdowns: Vec<Vec<usize>>,
    /// Gait cycles per second: `fps / mean interval between consecutive touch-downs
    /// of the same foot` (pooled over feet); `None` when no foot touches down twice.
    pub cycles_per_second: Option<f64>,
    /// Steps per second: `feet.len() x cycles_per_second` (each foot steps once per
    /// cycle); `None` when `cycles_per_second` is.
    pub steps_per_second: Option<f64>,
    /// Touch-downs of all feet per second of motion (`count x fps / frames`): a
    /// count-based step rate usable on short sequences.
    pub touchdowns_per_second: f64,
}

/// Cadence from foot contacts (see [`Cadence`]). No debouncing is done: a foot
/// hovering around the threshold produces extra touch-downs, so choose a threshold
/// clear of the swing height.
///
/// # Errors
/// As [`foot_skating`].
pub fn cadence(
    joints: ArrayView3<'_, f64>,
    feet: &[usize],
    fps: f64,
    cfg: &FootContact,
) -> Result<Cadence> {
    check_positive("fps", fps)?;
    let (c, _) = contacts(&joints, feet, cfg)?;
    let n = c.nrows();
    let mut touchdowns = vec![Vec::new(); feet.len()];
    for (i, td) in touchdowns.iter_mut().enumerate() {
        for t in 1..n {
            if c[[t, i]] && !c[[t - 1, i]] {
                td.push(t);
            }
        }
    }
    let (sum, count) = touchdowns
        .iter()
        .flat_map(|td| td.windows(2).map(|w| (w[1] - w[0]) as f64))
        .fold((0.0, 0usize), |(s, k), d| (s + d, k + 1));
    let cycles_per_second = (count > 0).then(|| fps / (sum / count as f64));
    let total: usize = touchdowns.iter().map(Vec::len).sum();
    Ok(Cadence {
        steps_per_second: cycles_per_second.map(|c| c * feet.len() as f64),
        cycles_per_second,
        touchdowns_per_second: total as f64 * fps / n as f64,
        touchdowns,
    })
}
