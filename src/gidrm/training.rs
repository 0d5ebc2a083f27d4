//! The data of a fit: [`TrainingSet`], and the one validation of segment starts.

use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result, MAX_INPUT_MAGNITUDE};

/// Motion data for a fit: frames x channels, with an optional missing mask (whole
/// frames, or entry by entry) and segment starts (several sequences stacked in time order).
#[derive(Debug, Clone)]
pub struct TrainingSet {
    y: Array2<f64>,
    /// Frames with nothing observed.
    missing: Vec<bool>,
    /// The entry-wise mask (`true` = missing), when some frame is partly observed.
    entries: Option<Array2<bool>>,
    segment_starts: Vec<usize>,
}

impl TrainingSet {
    /// One sequence, all frames observed. Rows are frames in time order.
    pub fn new(y: Array2<f64>) -> Self {
        let n = y.nrows();
        Self { y, missing: vec![false; n], entries: None, segment_starts: vec![0] }
    }

    /// Mark missing frames (`true` = missing). Missing rows' values are ignored (they may be NaN).
    /// Replaces an entry mask set before.
    pub fn with_missing(mut self, missing: Vec<bool>) -> Self {
        self.missing = missing;
        self.entries = None;
        self
    }

    /// Mark missing entries, frames x channels (`true` = missing): some channels of a
    /// frame may be missing (an occluded limb). Missing values are ignored (they may be
    /// NaN). A frame with every entry missing is a missing frame ([`TrainingSet::missing`]);
    /// a mask of whole frames only is the same as [`TrainingSet::with_missing`].
    pub fn with_entry_mask(mut self, mask: Array2<bool>) -> Self {
        let rows: Vec<bool> = mask.rows().into_iter().map(|r| r.iter().all(|m| *m)).collect();
        let partial =
            mask.rows().into_iter().any(|r| r.iter().any(|m| *m) && !r.iter().all(|m| *m));
        self.missing = rows;
        self.entries = partial.then_some(mask);
        self
    }

    /// Several sequences: the first frame of each, ascending, starting at 0.
    pub fn with_segments(mut self, segment_starts: Vec<usize>) -> Self {
        self.segment_starts = segment_starts;
        self
    }

    /// The motion matrix.
    pub fn y(&self) -> ArrayView2<'_, f64> {
        self.y.view()
    }

    /// The missing-frame mask: frames with nothing observed.
    pub fn missing(&self) -> &[bool] {
        &self.missing
    }

    /// The entry-wise mask (`true` = missing) when some frame is partly observed, else
    /// `None` (whole frames only: [`TrainingSet::missing`] says it all).
    pub fn entry_mask(&self) -> Option<ArrayView2<'_, bool>> {
        self.entries.as_ref().map(|m| m.view())
    }

    /// Frames with at least one missing entry (partly observed or missing).
    pub fn incomplete(&self) -> Vec<bool> {
        match &self.entries {
            Some(m) => m.rows().into_iter().map(|r| r.iter().any(|v| *v)).collect(),
            None => self.missing.clone(),
        }
    }

    /// The segment starts.
    pub fn segment_starts(&self) -> &[usize] {
        &self.segment_starts
    }

    /// Indices of completely observed frames (every channel observed).
    pub fn observed(&self) -> Vec<usize> {
        let incomplete = self.incomplete();
        (0..self.y.nrows()).filter(|&i| !incomplete.get(i).copied().unwrap_or(false)).collect()
    }

    /// Whether entry (frame, channel) is observed.
    fn is_observed(&self, frame: usize, channel: usize) -> bool {
        match &self.entries {
            Some(m) => !m[[frame, channel]],
            None => !self.missing[frame],
        }
    }

    /// Check the data against latent dimension q: sizes, mask, segments (each of at
    /// least 2 frames), observed values finite and of usable magnitude.
    pub fn validate(&self, q: usize) -> Result<()> {
        let (n, d) = self.y.dim();
        if d == 0 {
            return Err(Error::Empty {
                what: "motion channels (the training motion has 0 columns)",
            });
        }
        if n < q + 2 {
            return Err(Error::TooFewFrames {
                what: "GIDRM fit (q + 2 frames)",
                needed: q + 2,
                got: n,
            });
        }
        if q == 0 || q >= d {
            return Err(Error::InvalidParameter {
                name: "latent_dim",
                value: q.to_string(),
                reason: "the latent dimension q must satisfy 0 < q < D (number of channels)",
            });
        }
        if self.missing.len() != n {
            return Err(Error::Shape {
                what: "missing-frame mask",
                expected: format!("{n} entries (one per frame)"),
                got: format!("{}", self.missing.len()),
            });
        }
        let n_obs = self.observed().len();
        if n_obs < 2 {
            return Err(Error::InvalidMask(format!(
                "{n_obs} of {n} frames completely observed; at least 2 are needed"
            )));
        }
        if let Some(m) = &self.entries {
            if m.dim() != (n, d) {
                return Err(Error::Shape {
                    what: "entry mask",
                    expected: format!("{n}x{d} (frames x channels)"),
                    got: format!("{}x{}", m.nrows(), m.ncols()),
                });
            }
        }
        for (s, e) in segment_ranges(n, &self.segment_starts)? {
            if e - s < 2 {
                return Err(Error::InvalidMask(format!(
                    "segment at frame {s} has fewer than 2 frames ({s}..{e})"
                )));
            }
        }
        for (i, row) in self.y.rows().into_iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !self.is_observed(i, j) {
                    continue;
                }
                if !v.is_finite() {
                    return Err(Error::NonFinite {
                        what: "motion (observed frames)",
                        row: i,
                        col: j,
                    });
                }
                if v.abs() > MAX_INPUT_MAGNITUDE {
                    return Err(Error::InvalidParameter {
                        name: "motion (observed frames)",
                        value: format!("{v:e} at frame {i}, channel {j}"),
                        reason: "values beyond 1e150 in magnitude overflow the kernels; rescale the data",
                    });
                }
            }
        }
        Ok(())
    }
}

/// The segments `(start, end)` (end exclusive) of `n` frames from their starts: the one
/// check of a segment list. Starts must be non-empty, begin at 0, increase strictly and
/// stay below `n`. Errors: [`Error::InvalidMask`].
pub(crate) fn segment_ranges(n: usize, starts: &[usize]) -> Result<Vec<(usize, usize)>> {
    if starts.first() != Some(&0) {
        return Err(Error::InvalidMask(format!(
            "segment starts must begin with frame 0, got {starts:?}"
        )));
    }
    if starts.windows(2).any(|w| w[1] <= w[0]) || starts.iter().any(|&s| s >= n) {
        return Err(Error::InvalidMask(format!(
            "segment starts must be strictly increasing and below {n} frames, got {starts:?}"
        )));
    }
    Ok(starts
        .iter()
        .enumerate()
        .map(|(i, &s)| (s, starts.get(i + 1).copied().unwrap_or(n)))
        .collect())
}
