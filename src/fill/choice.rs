//! Choosing among several fills of the same gap without its truth: the end mismatch,
//! how far the filled frames next to each observed neighbour leave the path the
//! observed frames were on (`docs/model.md` 2.1.3).

use std::ops::Range;

use ndarray::{s, Array3, ArrayView2};

use crate::motion::fk::joint_positions_mm;
use crate::motion::Motion;
use crate::{Error, Result};

/// The end mismatch of the fill of `gap` in `motion` (with a skeleton): at each end of
/// the gap with two frames of the motion beside it (taken as observed: a neighbouring
/// gap's fill is used as it is), the mean joint distance (world positions) between the
/// filled frame next to the neighbour and that frame extrapolated at constant velocity
/// from the two frames beside it, summed over those ends (one or two) and divided by
/// the neighbours' mean joint motion per frame there. Forward kinematics runs on the
/// whole motion: pass a slice around the gap when the motion is long. 0 is a
/// fill that leaves the observed path smoothly (position and velocity); a bad optimum's
/// fill jumps or turns at an end, which shows here without the truth. Unitless.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `gap` when it is empty, outside the motion or has
/// fewer than two observed frames on both sides; as forward kinematics.
pub fn end_mismatch(motion: &Motion, gap: &Range<usize>) -> Result<f64> {
    let n = motion.n_frames();
    let (a, b) = (gap.start, gap.end);
    let before = a >= 2;
    let after = n.checked_sub(2).is_some_and(|last| b <= last);
    if gap.is_empty() || b > n || !(before || after) {
        return Err(Error::InvalidParameter {
            name: "gap",
            value: format!("{gap:?} of {n} frames"),
            reason: "must be non-empty, inside the motion, with two observed frames on one side",
        });
    }
    let p = joint_positions_mm(motion)?;
    let (mut jump, mut motion_mm) = (0.0, 0.0);
    if before {
        jump += extrapolation_error(&p, a - 2, a - 1, a);
        motion_mm += mean_distance(p.slice(s![a - 1, .., ..]), p.slice(s![a - 2, .., ..]));
    }
    if after {
        jump += extrapolation_error(&p, b + 1, b, b - 1);
        motion_mm += mean_distance(p.slice(s![b, .., ..]), p.slice(s![b + 1, .., ..]));
    }
    // A still pose has no motion to compare with: 1 mm per frame keeps the ratio finite.
    Ok(jump / motion_mm.max(1.0))
}

/// Mean joint distance between frame `t` of `p` and frame `u1` extrapolated from
/// frames `u0`, `u1` at constant velocity (`2 p[u1] - p[u0]`).
fn extrapolation_error(p: &Array3<f64>, u0: usize, u1: usize, t: usize) -> f64 {
    let guess = 2.0 * &p.slice(s![u1, .., ..]) - p.slice(s![u0, .., ..]);
    mean_distance(p.slice(s![t, .., ..]), guess.view())
}

/// Mean over joints of the distance between two joints x 3 position arrays.
fn mean_distance(x: ArrayView2<'_, f64>, y: ArrayView2<'_, f64>) -> f64 {
    let n = x.nrows().max(1) as f64;
    x.rows().into_iter().zip(y.rows()).map(|(u, v)| (&u - &v).pow2().sum().sqrt()).sum::<f64>() / n
}
