//! Glue for experiments on real or generated motion: which channels the model sees, how
//! model output goes back to a full motion for forward kinematics, and the IDRPPO
//! variants as [`GapFiller`]s so they run side by side with the baselines on the same gaps.

use ndarray::{Array2, ArrayView2, Axis};

use crate::error::{Error, Result};
use crate::eval::baselines::GapFiller;
use crate::gidrm::TrainingSet;
use crate::idrppo::{Idrppo, Model};
use crate::motion::Motion;

/// The channels a model is fitted on: every channel that moves (range above a tolerance),
/// optionally without the root's horizontal translation (TX, TZ), which drifts with the
/// walk and is not periodic. [`ModelChannels::restore`] takes the other channels from a
/// template motion: pass the original motion and the gap gets its true root path (the
/// protocols of [`crate::eval::protocol`] fill through [`crate::fill::Filler`] instead).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelChannels {
    kept: Vec<usize>,
    n_full: usize,
}

impl ModelChannels {
    /// Channels of `motion` (frames `rows`, all when `None`) whose range exceeds
    /// `tolerance`, without `root.TX` / `root.TZ` when `drop_root_horizontal`.
    pub fn of(
        motion: &Motion,
        rows: Option<&[usize]>,
        tolerance: f64,
        drop_root_horizontal: bool,
    ) -> Self {
        let data = motion.data();
        let names = motion.channel_names();
        let kept = (0..data.ncols())
            .filter(|&c| {
                let name = names[c].to_ascii_lowercase();
                if drop_root_horizontal && (name == "root.tx" || name == "root.tz") {
                    return false;
                }
                let col = data.column(c);
                let vals: Vec<f64> = match rows {
                    Some(r) => r.iter().map(|&i| col[i]).collect(),
                    None => col.to_vec(),
                };
                let (lo, hi) = vals
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
                hi - lo > tolerance
            })
            .collect();
        Self { kept, n_full: data.ncols() }
    }

    /// Indices of the kept channels in the full layout.
    pub fn kept(&self) -> &[usize] {
        &self.kept
    }

    /// The model's matrix (frames x kept channels).
    pub fn select(&self, motion: &Motion) -> Array2<f64> {
        motion.data().select(Axis(1), &self.kept)
    }

    /// A full motion whose kept channels come from `model_data` and the others from
    /// `template` (frame by frame: the true root translation, the constant channels).
    pub fn restore(&self, model_data: ArrayView2<'_, f64>, template: &Motion) -> Result<Motion> {
        if model_data.ncols() != self.kept.len() || model_data.nrows() != template.n_frames() {
            return Err(Error::Shape {
                what: "model output",
                expected: format!("{} x {}", template.n_frames(), self.kept.len()),
                got: format!("{}x{}", model_data.nrows(), model_data.ncols()),
            });
        }
        if template.data().ncols() != self.n_full {
            return Err(Error::Shape {
                what: "template motion",
                expected: format!("{} channels", self.n_full),
                got: format!("{}", template.data().ncols()),
            });
        }
        let mut full = template.data().to_owned();
        for (k, &c) in self.kept.iter().enumerate() {
            full.column_mut(c).assign(&model_data.column(k));
        }
        template.with_data(full)
    }
}

/// An IDRPPO configuration used as a gap filler (type I motion only).
#[derive(Debug, Clone)]
pub struct IdrppoFiller {
    name: String,
    config: Idrppo,
}

impl IdrppoFiller {
    /// A named gap filler running `config`.
    pub fn new(name: impl Into<String>, config: Idrppo) -> Self {
        Self { name: name.into(), config }
    }

    /// Fit and return the whole model (for its latent points and report).
    pub fn fit(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Model> {
        let data = TrainingSet::new(y.to_owned()).with_missing(missing.to_vec());
        self.config.fit(&data, None)
    }
}

impl GapFiller for IdrppoFiller {
    fn name(&self) -> &str {
        &self.name
    }

    fn fill(&self, y: ArrayView2<'_, f64>, missing: &[bool]) -> Result<Array2<f64>> {
        Ok(self.fit(y, missing)?.predict().to_owned())
    }
}
