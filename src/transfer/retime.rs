//! The output's timing and root path.

use ndarray::{Array1, ArrayView2};

use super::pairing::{across, root_xz};
use crate::fill::root::RootColumns;
use crate::motion::cycles::{find_contacts, ContactParams, Side};
use crate::motion::Motion;

/// The timing of a transferred motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Timing {
    /// Retimed to the type II cadence (the mean duration of the type II training
    /// cycles), at the input's frame rate, with the root running along the input's
    /// direction of travel at the type II root velocity, which the model learns with
    /// the type II poses (so the speed varies within a cycle as the poses do). The
    /// default.
    #[default]
    TypeII,
    /// The input's frames and timing, with the input's own root path.
    Input,
}

/// Mean cycle duration (seconds) of a motion from its contacts, if it has a cycle.
pub(crate) fn cycle_seconds(motion: &Motion, side: Side, params: &ContactParams) -> Option<f64> {
    let c = find_contacts(motion, side, params).ok()?;
    (c.len() >= 2).then(|| (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64 / motion.fps())
}

/// Input times (fractional frames) of the output frames when the output's cycles last
/// `ratio` times the input's: frame k shows input time k / ratio.
pub(crate) fn retimed_times(n: usize, ratio: f64) -> Vec<f64> {
    let last = n.saturating_sub(1) as f64;
    let m = (last * ratio + 1e-9).floor() as usize + 1;
    (0..m).map(|k| (k as f64 / ratio).min(last)).collect()
}

/// The root's horizontal path at the output frames: from the input's first position,
/// each frame stepping by `velocity` (file units per second along and across the
/// direction of travel, as learned from the type II cycles) over one output frame
/// (1 / fps), turned to the input's direction of travel at that frame's input time (the
/// displacement over `half_window` frames each side; the last direction found where the
/// input stands still, +Z before any).
pub(crate) fn running_path(
    motion: &Motion,
    root: RootColumns,
    times: &[f64],
    half_window: f64,
    velocity: ArrayView2<'_, f64>,
) -> Vec<(f64, f64)> {
    let last = motion.n_frames().saturating_sub(1) as f64;
    let dt = 1.0 / motion.fps();
    let mut dir = (0.0, 1.0);
    let mut pos = root_xz(motion, root.tx, root.tz, 0.0);
    let mut out = Vec::with_capacity(times.len());
    for (k, &t) in times.iter().enumerate() {
        if k > 0 {
            let side = across(dir);
            let (f, s) = (velocity[[k - 1, 0]] * dt, velocity[[k - 1, 1]] * dt);
            pos = (pos.0 + f * dir.0 + s * side.0, pos.1 + f * dir.1 + s * side.1);
        }
        let a = root_xz(motion, root.tx, root.tz, (t - half_window).max(0.0));
        let b = root_xz(motion, root.tx, root.tz, (t + half_window).min(last));
        let (dx, dz) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dz * dz).sqrt();
        if len > 1e-9 {
            dir = (dx / len, dz / len);
        }
        out.push(pos);
    }
    out
}

/// The running mean of a column over a window of `half_window` frames each side,
/// shifted inside the column at its ends (so it always spans the same time).
pub(crate) fn running_mean(col: ndarray::ArrayView1<'_, f64>, half_window: f64) -> Array1<f64> {
    let n = col.len();
    let width = (2 * half_window.round().max(0.0) as usize + 1).min(n);
    Array1::from_shape_fn(n, |t| {
        let a = t.saturating_sub(width / 2).min(n - width);
        col.slice(ndarray::s![a..a + width]).sum() / width as f64
    })
}
