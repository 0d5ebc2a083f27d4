//! [`Motion`]: frames × channels of finite values, with their names, frame rate and
//! skeleton; and the one entry point that accepts missing (NaN) values.

use ndarray::{Array2, ArrayView2};

use super::Skeleton;
use crate::{Error, Result};

/// A motion clip: frames × channels, angles in degrees.
///
/// **A `Motion` holds finite values only.** Every constructor ([`Motion::new`],
/// [`Motion::with_skeleton`], [`Motion::with_data`], deserialisation) refuses a NaN or
/// infinite value with [`Error::NonFiniteMotion`], naming the frame and the channel.
/// Missing values are marked NaN and given to [`Motion::with_data_and_missing`] (or read
/// with `read_bvh_with_missing` / `read_amc_with_missing`), which returns the missing
/// mask beside a motion whose missing entries hold finite placeholders.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "MotionRepr"))]
pub struct Motion {
    data: Array2<f64>,
    channel_names: Vec<String>,
    fps: f64,
    skeleton: Option<Skeleton>,
}

impl Motion {
    /// A motion with explicit channel names and no skeleton. Every value must be finite.
    pub fn new(data: Array2<f64>, channel_names: Vec<String>, fps: f64) -> Result<Motion> {
        check_fps(fps)?;
        check_columns(&data, channel_names.len(), "one per channel name")?;
        check_finite_motion("motion data", data.view(), &channel_names)?;
        Ok(Motion { data, channel_names, fps, skeleton: None })
    }

    /// A motion whose columns follow [`Skeleton::channel_layout`]. Every value must be
    /// finite.
    pub fn with_skeleton(data: Array2<f64>, skeleton: Skeleton, fps: f64) -> Result<Motion> {
        let (motion, mask) = Motion::with_skeleton_checked(data, skeleton, fps, false)?;
        debug_assert!(mask.is_none());
        Ok(motion)
    }

    /// [`Motion::with_skeleton`], or with `missing`, [`Motion::with_data_and_missing`]'s
    /// rule (NaN marks a missing value; the mask is returned).
    pub(crate) fn with_skeleton_checked(
        data: Array2<f64>,
        skeleton: Skeleton,
        fps: f64,
        missing: bool,
    ) -> Result<(Motion, Option<Array2<bool>>)> {
        check_fps(fps)?;
        let names = skeleton.channel_names();
        check_columns(&data, names.len(), "the skeleton's channels")?;
        let (data, mask) = if missing {
            let (d, m) = fill_missing(data, &names)?;
            (d, Some(m))
        } else {
            check_finite_motion("motion data", data.view(), &names)?;
            (data, None)
        };
        Ok((Motion { data, channel_names: names, fps, skeleton: Some(skeleton) }, mask))
    }

    /// The same layout, skeleton and frame rate with other data (same number of columns).
    /// Every value must be finite; use [`Motion::with_data_and_missing`] for data with
    /// missing values.
    pub fn with_data(&self, data: Array2<f64>) -> Result<Motion> {
        check_columns(&data, self.channel_names.len(), "one per channel")?;
        check_finite_motion("motion data", data.view(), &self.channel_names)?;
        Ok(self.same_layout(data))
    }

    /// The same layout with data in which NaN marks a missing value (the entry point of
    /// gap filling). Returns the motion and the missing mask (frames × channels, `true`
    /// where the value was NaN). In the motion each missing value is replaced by a finite
    /// placeholder: per channel, linear interpolation between the nearest observed frames,
    /// held constant before the first and after the last observed frame. Observed values
    /// are kept bit for bit.
    ///
    /// Errors: [`Error::Shape`] for a wrong number of columns, [`Error::NonFiniteMotion`]
    /// for an infinite value (only NaN means missing), [`Error::NoObservedValue`] for a
    /// channel with missing values and no observed one.
    pub fn with_data_and_missing(&self, data: Array2<f64>) -> Result<(Motion, Array2<bool>)> {
        check_columns(&data, self.channel_names.len(), "one per channel")?;
        let (data, mask) = fill_missing(data, &self.channel_names)?;
        Ok((self.same_layout(data), mask))
    }

    /// This motion's names, rate and skeleton with `data`, already checked.
    fn same_layout(&self, data: Array2<f64>) -> Motion {
        Motion {
            data,
            channel_names: self.channel_names.clone(),
            fps: self.fps,
            skeleton: self.skeleton.clone(),
        }
    }

    /// The same motion at another frame rate label (data unchanged).
    pub fn with_fps(mut self, fps: f64) -> Result<Motion> {
        check_fps(fps)?;
        self.fps = fps;
        Ok(self)
    }

    /// Frames × channels (finite values). To change values, build a new motion with
    /// [`Motion::with_data`], which checks them.
    pub fn data(&self) -> ArrayView2<'_, f64> {
        self.data.view()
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
        Ok(self.same_layout(self.data.slice(ndarray::s![start..end, ..]).to_owned()))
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

fn check_columns(data: &Array2<f64>, n: usize, which: &str) -> Result<()> {
    if data.ncols() == n {
        return Ok(());
    }
    Err(Error::Shape {
        what: "motion data",
        expected: format!("{n} columns ({which})"),
        got: format!("{}x{}", data.nrows(), data.ncols()),
    })
}

/// The first non-finite value, as an error naming its frame and channel.
pub(crate) fn check_finite_motion(
    what: &'static str,
    data: ArrayView2<'_, f64>,
    names: &[String],
) -> Result<()> {
    match data.indexed_iter().find(|(_, v)| !v.is_finite()) {
        None => Ok(()),
        Some(((frame, col), &value)) => Err(Error::NonFiniteMotion {
            what,
            frame,
            channel: names.get(col).cloned().unwrap_or_else(|| format!("column {col}")),
            value,
        }),
    }
}

/// NaN entries become the mask and finite placeholders (per channel: linear between the
/// nearest observed frames, held at the ends); infinities and all-missing channels are
/// errors.
fn fill_missing(mut data: Array2<f64>, names: &[String]) -> Result<(Array2<f64>, Array2<bool>)> {
    let channel = |c: usize| names.get(c).cloned().unwrap_or_else(|| format!("column {c}"));
    if let Some(((frame, c), &value)) = data.indexed_iter().find(|(_, v)| v.is_infinite()) {
        return Err(Error::NonFiniteMotion {
            what: "motion data with missing values (only NaN marks a missing value)",
            frame,
            channel: channel(c),
            value,
        });
    }
    let mask = data.mapv(f64::is_nan);
    let n = data.nrows();
    for (c, mut col) in data.columns_mut().into_iter().enumerate() {
        let mut prev: Option<usize> = None;
        let mut t = 0;
        while t < n {
            if !col[t].is_nan() {
                prev = Some(t);
                t += 1;
                continue;
            }
            // A run of missing frames t..end.
            let end = (t..n).find(|&k| !col[k].is_nan()).unwrap_or(n);
            match (prev, end < n) {
                (None, false) => {
                    return Err(Error::NoObservedValue { channel: channel(c), frames: n })
                }
                (Some(p), false) => (t..end).for_each(|k| col[k] = col[p]),
                (None, true) => (t..end).for_each(|k| col[k] = col[end]),
                (Some(p), true) => {
                    // (1 − u)·a + u·b stays finite for any finite a and b.
                    let (a, b) = (col[p], col[end]);
                    let span = (end - p) as f64;
                    for k in t..end {
                        let u = (k - p) as f64 / span;
                        col[k] = (1.0 - u) * a + u * b;
                    }
                }
            }
            t = end;
        }
    }
    Ok((data, mask))
}

/// The serialised form of a [`Motion`]; deserialising goes through the checks of the
/// constructors (finite values, shapes, frame rate).
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct MotionRepr {
    data: Array2<f64>,
    channel_names: Vec<String>,
    fps: f64,
    skeleton: Option<Skeleton>,
}

#[cfg(feature = "serde")]
impl TryFrom<MotionRepr> for Motion {
    type Error = Error;
    fn try_from(r: MotionRepr) -> Result<Motion> {
        match r.skeleton {
            Some(s) => {
                let m = Motion::with_skeleton(r.data, s, r.fps)?;
                if m.channel_names != r.channel_names {
                    return Err(Error::InvalidParameter {
                        name: "channel_names",
                        value: format!("{} names", r.channel_names.len()),
                        reason: "must be the skeleton's channel names",
                    });
                }
                Ok(m)
            }
            None => Motion::new(r.data, r.channel_names, r.fps),
        }
    }
}
