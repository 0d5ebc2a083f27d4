//! The root's horizontal path: which channels hold it, its heading-relative velocity,
//! and the velocity integrated back across a gap with the drift corrected at the far end.

use crate::eval::baselines::{GapFiller, LinearInterpolation};
use crate::motion::{Axis, Channel, Motion};
use crate::Result;
use ndarray::{Array2, ArrayView2};

/// How the root's horizontal translation (which the model of the pose does not see) is
/// filled when the fill method is a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum RootPath {
    /// Natural cubic spline through the observed frames' root translation.
    Interpolate,
    /// The per-frame horizontal root velocity, rotated into the root's heading frame, is
    /// modelled with the pose (two extra channels); across a gap it is integrated from the
    /// frame before and the drift is corrected linearly so the path lands on the frame
    /// after. The default: on real CMU walks it gives the lower absolute joint error at
    /// every gap length measured, with the root's own path 35-50 % closer to the truth
    /// (`examples/root_path.rs`).
    #[default]
    ModelVelocity,
}

/// Columns of the root's horizontal translation and of its heading (rotation about the
/// vertical axis Y), when the motion has them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct RootColumns {
    pub tx: usize,
    pub tz: usize,
    pub yaw: Option<usize>,
}

impl RootColumns {
    /// From the skeleton's layout (the root joint's X and Z translations and Y
    /// rotation), else from the names `root.TX`, `root.TZ`, `root.RY` (any case).
    pub fn of(motion: &Motion) -> Option<RootColumns> {
        let find = |want: Channel| -> Option<usize> {
            match motion.skeleton() {
                Some(s) => {
                    let root = s.joints().iter().position(|j| j.parent.is_none())?;
                    s.channel_layout().iter().position(|&(j, c)| j == root && c == want)
                }
                None => {
                    let name = format!("root.{}", want.acclaim_name(true)).to_ascii_lowercase();
                    motion.channel_names().iter().position(|n| n.to_ascii_lowercase() == name)
                }
            }
        };
        Some(RootColumns {
            tx: find(Channel::Translation(Axis::X))?,
            tz: find(Channel::Translation(Axis::Z))?,
            yaw: find(Channel::Rotation(Axis::Y)),
        })
    }
}

/// Rotate a horizontal vector (x, z) about the vertical axis by `deg`.
fn rotate(x: f64, z: f64, deg: f64) -> (f64, f64) {
    let (s, c) = deg.to_radians().sin_cos();
    (c * x + s * z, -s * x + c * z)
}

/// Heading-relative horizontal velocity per frame (frames x 2): frame t holds the
/// central difference (p[t + 1] − p[t − 1]) / 2, rotated by minus the heading at t (the
/// central difference measured lower errors on real gaps than the backward one: less
/// noise for the model). Frames where t − 1, t or t + 1 is missing (and the first and
/// last frames) get the linear interpolation of the valid ones, so no value depends on
/// a missing frame.
pub(crate) fn heading_velocity(
    pos: ArrayView2<'_, f64>,
    heading: &[f64],
    missing: &[bool],
) -> Result<Array2<f64>> {
    let n = pos.nrows();
    let mut v = Array2::<f64>::zeros((n, 2));
    let mut invalid = vec![true; n];
    for t in 1..n.saturating_sub(1) {
        if !missing[t] && !missing[t - 1] && !missing[t + 1] {
            let (x, z) = rotate(
                0.5 * (pos[[t + 1, 0]] - pos[[t - 1, 0]]),
                0.5 * (pos[[t + 1, 1]] - pos[[t - 1, 1]]),
                -heading[t],
            );
            v[[t, 0]] = x;
            v[[t, 1]] = z;
            invalid[t] = false;
        }
    }
    if invalid.iter().all(|&i| i) {
        return Ok(v);
    }
    LinearInterpolation.fill(v.view(), &invalid)
}

/// Integrate heading-relative velocities across each gap of `missing` (frames with an
/// observed frame on each side), starting from the observed frame before, and correct
/// the drift linearly in time so the path lands on the observed frame after. Writes the
/// gap rows of `pos` (frames x 2); other rows are left as they are.
pub(crate) fn integrate_gaps(
    pos: &mut Array2<f64>,
    velocity: ArrayView2<'_, f64>,
    heading: &[f64],
    missing: &[bool],
) {
    let n = missing.len();
    let mut t = 1;
    while t < n {
        if !missing[t] || missing[t - 1] {
            t += 1;
            continue;
        }
        let a = t;
        let mut b = a;
        while b < n && missing[b] {
            b += 1;
        }
        if b == n {
            break;
        }
        let (mut x, mut z) = (pos[[a - 1, 0]], pos[[a - 1, 1]]);
        let mut path = Vec::with_capacity(b - a + 1);
        for k in a..=b {
            let (dx, dz) = rotate(velocity[[k, 0]], velocity[[k, 1]], heading[k]);
            x += dx;
            z += dz;
            path.push((x, z));
        }
        let (ex, ez) = (pos[[b, 0]] - x, pos[[b, 1]] - z);
        let steps = (b - a + 1) as f64;
        for (i, k) in (a..b).enumerate() {
            let w = (i + 1) as f64 / steps;
            pos[[k, 0]] = path[i].0 + w * ex;
            pos[[k, 1]] = path[i].1 + w * ez;
        }
        t = b + 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path of `n` frames stepping `step` along the heading of each frame.
    fn path(heading: &[f64], step: f64) -> Array2<f64> {
        let mut pos = Array2::<f64>::zeros((heading.len(), 2));
        for t in 1..heading.len() {
            let (dx, dz) = rotate(0.0, step, heading[t]);
            pos[[t, 0]] = pos[[t - 1, 0]] + dx;
            pos[[t, 1]] = pos[[t - 1, 1]] + dz;
        }
        pos
    }

    fn refill(pos: &Array2<f64>, heading: &[f64], missing: &[bool]) -> Array2<f64> {
        let v = heading_velocity(pos.view(), heading, missing).unwrap();
        let mut filled = pos.clone();
        for (t, &m) in missing.iter().enumerate() {
            if m {
                filled.row_mut(t).fill(0.0);
            }
        }
        integrate_gaps(&mut filled, v.view(), heading, missing);
        filled
    }

    #[test]
    fn velocity_integrates_back_to_a_straight_path_in_any_heading() {
        let heading = vec![30.0; 40];
        let pos = path(&heading, 3.0);
        let missing: Vec<bool> = (0..40).map(|t| (15..25).contains(&t)).collect();
        let v = heading_velocity(pos.view(), &heading, &missing).unwrap();
        for t in 1..39 {
            assert!((v[[t, 1]] - 3.0).abs() < 1e-9 && v[[t, 0]].abs() < 1e-9, "t={t}");
        }
        let filled = refill(&pos, &heading, &missing);
        assert!(filled.abs_diff_eq(&pos, 1e-9));
    }

    #[test]
    fn a_turning_path_lands_on_the_far_side_of_the_gap() {
        let heading: Vec<f64> = (0..40).map(|t| 2.0 * t as f64).collect();
        let pos = path(&heading, 3.0);
        let missing: Vec<bool> = (0..40).map(|t| (15..25).contains(&t)).collect();
        let filled = refill(&pos, &heading, &missing);
        for t in 0..40 {
            let e = ((filled[[t, 0]] - pos[[t, 0]]).powi(2)
                + (filled[[t, 1]] - pos[[t, 1]]).powi(2))
            .sqrt();
            assert!(e < 0.2, "t={t}: {e}");
            if !missing[t] {
                assert!(filled.row(t) == pos.row(t));
            }
        }
    }
}
