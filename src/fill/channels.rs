//! Which channels of a capture a model sees, recorded with the model.

use ndarray::{Array2, Axis};

use crate::fill::root::RootColumns;
use crate::motion::Motion;
use crate::{Error, Result};

/// The channels a model sees, by name, with the full channel list and the skeleton's
/// joint names of the capture it was chosen on. It is saved with what a fill or a
/// transfer fits, and [`ChannelSelection::select`] refuses a capture whose channels
/// differ ([`Error::ChannelMismatch`]). Channels are looked up by name, so a capture with
/// the same channels in another order is accepted.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ChannelSelection {
    channel_names: Vec<String>,
    joint_names: Vec<String>,
    kept: Vec<usize>,
}

fn joint_names(motion: &Motion) -> Vec<String> {
    motion
        .skeleton()
        .map(|s| s.joints().iter().map(|j| j.name.clone()).collect())
        .unwrap_or_default()
}

impl ChannelSelection {
    /// The channels of `motion` given by column index.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for an index beyond the motion's channels.
    pub fn from_indices(motion: &Motion, kept: &[usize]) -> Result<ChannelSelection> {
        if let Some(&c) = kept.iter().find(|&&c| c >= motion.n_channels()) {
            return Err(Error::InvalidParameter {
                name: "channel index",
                value: format!("{c} (the motion has {} channels)", motion.n_channels()),
                reason: "must be below the number of channels",
            });
        }
        let mut kept = kept.to_vec();
        kept.sort_unstable();
        kept.dedup();
        Ok(ChannelSelection {
            channel_names: motion.channel_names().to_vec(),
            joint_names: joint_names(motion),
            kept,
        })
    }

    /// The channels of `motion` given by name.
    ///
    /// # Errors
    /// [`Error::ChannelMismatch`] naming the channels the motion does not have.
    pub fn from_names(motion: &Motion, names: &[&str]) -> Result<ChannelSelection> {
        let missing: Vec<String> = names
            .iter()
            .filter(|n| motion.channel_index(n).is_none())
            .map(|n| n.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(Error::ChannelMismatch {
                what: "channel selection",
                missing,
                extra: vec![],
            });
        }
        let kept: Vec<usize> = names.iter().filter_map(|n| motion.channel_index(n)).collect();
        Self::from_indices(motion, &kept)
    }

    /// The channels of `motion` that move on frames `rows` (range above `tolerance`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a row beyond the motion or a negative or non-finite
    /// tolerance, [`Error::TooFewFrames`] when `rows` is empty.
    pub fn moving_on(motion: &Motion, rows: &[usize], tolerance: f64) -> Result<ChannelSelection> {
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "constant-channel tolerance",
                value: tolerance.to_string(),
                reason: "must be finite and non-negative",
            });
        }
        if let Some(&r) = rows.iter().find(|&&r| r >= motion.n_frames()) {
            return Err(Error::InvalidParameter {
                name: "row",
                value: format!("{r} (the motion has {} frames)", motion.n_frames()),
                reason: "must be below the number of frames",
            });
        }
        if rows.is_empty() {
            return Err(Error::TooFewFrames { what: "channel selection", needed: 1, got: 0 });
        }
        let data = motion.data();
        let kept: Vec<usize> = (0..data.ncols())
            .filter(|&c| {
                let (lo, hi) =
                    rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &r| {
                        (l.min(data[[r, c]]), h.max(data[[r, c]]))
                    });
                hi - lo > tolerance
            })
            .collect();
        Self::from_indices(motion, &kept)
    }

    /// The channels of `motion` that move over all its frames.
    pub fn moving(motion: &Motion, tolerance: f64) -> Result<ChannelSelection> {
        let rows: Vec<usize> = (0..motion.n_frames()).collect();
        Self::moving_on(motion, &rows, tolerance)
    }

    /// The same selection without the given columns (of the full layout).
    pub fn without(mut self, columns: &[usize]) -> ChannelSelection {
        self.kept.retain(|c| !columns.contains(c));
        self
    }

    /// The same selection without the root's horizontal translation (its X and Z
    /// translation channels, which drift with the walk and are not periodic), when
    /// `motion` has them: found from its skeleton's root joint, else by the names
    /// `root.TX` and `root.TZ` (any case), and dropped by name. A motion without them
    /// leaves the selection as it is.
    ///
    /// ```
    /// use idrppo::fill::ChannelSelection;
    /// use idrppo::motion::generate::{walk, GaitParams};
    /// # fn main() -> idrppo::Result<()> {
    /// let motion = walk(&GaitParams::walk())?;
    /// let moving = ChannelSelection::moving(&motion, 1e-9)?;
    /// let pose = moving.clone().without_root_translation(&motion);
    /// assert_eq!(pose.len(), moving.len() - 2);
    /// assert!(!pose.names().contains(&"root.TX"));
    /// # Ok(())
    /// # }
    /// ```
    pub fn without_root_translation(mut self, motion: &Motion) -> ChannelSelection {
        if let Some(r) = RootColumns::of(motion) {
            let root = [&motion.channel_names()[r.tx], &motion.channel_names()[r.tz]];
            self.kept.retain(|&c| !root.contains(&&self.channel_names[c]));
        }
        self
    }

    /// Column indices of the kept channels in the layout the selection was chosen on.
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }

    /// Names of the kept channels.
    pub fn names(&self) -> Vec<&str> {
        self.kept.iter().map(|&c| self.channel_names[c].as_str()).collect()
    }

    /// Every channel of the capture the selection was chosen on.
    pub fn channel_names(&self) -> &[String] {
        &self.channel_names
    }

    /// The joints of that capture's skeleton (empty without a skeleton).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Number of kept channels.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    /// True when no channel is kept.
    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    /// Check that `motion` has exactly the channels the selection was chosen on.
    ///
    /// # Errors
    /// [`Error::ChannelMismatch`] naming the missing and the extra channels.
    pub fn check(&self, motion: &Motion) -> Result<()> {
        let missing: Vec<String> = self
            .channel_names
            .iter()
            .filter(|n| motion.channel_index(n).is_none())
            .cloned()
            .collect();
        let extra: Vec<String> = motion
            .channel_names()
            .iter()
            .filter(|n| !self.channel_names.contains(n))
            .cloned()
            .collect();
        if missing.is_empty() && extra.is_empty() {
            Ok(())
        } else {
            Err(Error::ChannelMismatch { what: "channel selection", missing, extra })
        }
    }

    /// Columns of `motion` holding the kept channels, looked up by name.
    pub fn columns_in(&self, motion: &Motion) -> Result<Vec<usize>> {
        self.check(motion)?;
        Ok(self.names().iter().filter_map(|n| motion.channel_index(n)).collect())
    }

    /// The kept channels of `motion` (frames x kept channels), after [`Self::check`].
    pub fn select(&self, motion: &Motion) -> Result<Array2<f64>> {
        let cols = self.columns_in(motion)?;
        Ok(motion.data().select(Axis(1), &cols))
    }
}

#[cfg(test)]
mod tests {
    use ndarray::Array2;

    use super::*;
    use crate::motion::generate::{walk, GaitParams};

    #[test]
    fn without_root_translation_drops_the_skeleton_roots_tx_and_tz_only() {
        let motion = walk(&GaitParams::walk()).unwrap();
        let moving = ChannelSelection::moving(&motion, 1e-9).unwrap();
        let names = moving.names();
        assert!(names.contains(&"root.TX") && names.contains(&"root.TZ"));
        let pose = moving.clone().without_root_translation(&motion);
        let expected: Vec<&str> =
            names.iter().copied().filter(|n| *n != "root.TX" && *n != "root.TZ").collect();
        assert_eq!(pose.names(), expected);
        assert!(pose.names().contains(&"root.TY"));
        assert_eq!(pose.channel_names(), moving.channel_names());
        // Idempotent.
        assert_eq!(pose.clone().without_root_translation(&motion), pose);
    }

    #[test]
    fn without_root_translation_finds_the_root_by_name_without_a_skeleton() {
        let names: Vec<String> =
            ["a.RX", "Root.tz", "ROOT.TX", "root.TY"].iter().map(|s| s.to_string()).collect();
        let data = Array2::from_shape_fn((5, 4), |(t, c)| (t * (c + 1)) as f64);
        let motion = Motion::new(data, names, 30.0).unwrap();
        let sel = ChannelSelection::moving(&motion, 0.0).unwrap();
        assert_eq!(sel.len(), 4);
        let pose = sel.without_root_translation(&motion);
        assert_eq!(pose.names(), vec!["a.RX", "root.TY"]);
        assert_eq!(pose.kept(), &[0, 3]);
    }

    #[test]
    fn without_root_translation_keeps_everything_without_a_root_translation() {
        let names: Vec<String> = ["a.RX", "root.TY"].iter().map(|s| s.to_string()).collect();
        let data = Array2::from_shape_fn((5, 2), |(t, c)| (t + c) as f64);
        let motion = Motion::new(data, names, 30.0).unwrap();
        let sel = ChannelSelection::moving(&motion, 0.0).unwrap();
        assert_eq!(sel.clone().without_root_translation(&motion), sel);
    }
}
