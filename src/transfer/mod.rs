//! Transfer at the level of [`Motion`]s: learn type I -> type II (walking -> running)
//! from unpaired clips of any length, then apply it to a new type I capture.
//!
//! [`Transfer::learn`] finds the gait cycles of every clip (left-foot contacts, frozen
//! end frames trimmed), resamples each to the same number of frames, pairs type I with
//! type II cycles inside the library ([`Pairing`]) and fits the IDRPPO model on the
//! pairs stacked as segments. [`TransferModel::apply`] maps each frame's pose and retimes
//! the result to the type II cadence with a running root path ([`Timing`]).
//!
//! Learn walking -> running from an unpaired walk and jog read from AMC (here generated
//! clips written to temporary files), apply it to the walk, write BVH:
//!
//! ```
//! use idrppo::motion::generate::{cmu_skeleton, run, walk, GaitParams};
//! use idrppo::motion::{amc, bvh};
//! use idrppo::transfer::{Pairing, Transfer};
//! use idrppo::{Idrppo, Iterations};
//! # fn main() -> idrppo::Result<()> {
//! # let dir = std::env::temp_dir().join(format!("idrppo-transfer-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir).map_err(|source| idrppo::Error::Io { path: dir.clone(), source })?;
//! # let (walk_amc, jog_amc) = (dir.join("walk.amc"), dir.join("jog.amc"));
//! # amc::write_amc(&walk_amc, &walk(&GaitParams::walk())?)?;
//! # amc::write_amc(&jog_amc, &run(&GaitParams::run())?)?;
//! let (skeleton, fps) = (cmu_skeleton(), 30.0);
//! let (walk, jog) = (amc::read_amc(&walk_amc, &skeleton, fps)?, amc::read_amc(&jog_amc, &skeleton, fps)?);
//! let quick = Idrppo::builder().latent_learning(Iterations::new(5, 10)).refit(Iterations::new(2, 10)).type2_mapping(Iterations::new(5, 10));
//! let transfer = Transfer::builder().config(quick.build()?).frames_per_cycle(32).pairing(Pairing::Count(2)).build()?;
//! let running = transfer.learn(&[walk.clone()], &[jog])?.apply(&walk)?;
//! bvh::write_bvh(dir.join("running.bvh"), &running)?;
//! assert!(running.n_frames() < walk.n_frames()); // a jog's cycles are shorter
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok(())
//! # }
//! ```

mod anchored;
mod pairing;
mod phase;
mod retime;

use std::time::Instant;

use ndarray::{Array2, ArrayView2};

pub(crate) use anchored::{anchor, anchored};
pub(crate) use pairing::mean_cycle;
pub use pairing::Pairing;
pub use phase::Poses;
pub use retime::Timing;

use crate::fill::root::RootColumns;
use crate::fill::ChannelSelection;
use crate::motion::cycles::{ContactParams, Side};
use crate::motion::prepare::{sample_at, unwrap_angles, wrap_angles, Interp};
use crate::motion::Motion;
use crate::observer::{Observer, Progress, Silent, Stage};
use crate::{Error, Idrppo, Model, Result, TrainingSet};

/// The one call into the IDRPPO pipeline for learning a transfer.
fn fit_pairs(
    config: &Idrppo,
    y1: Array2<f64>,
    starts: Vec<usize>,
    y2: ArrayView2<'_, f64>,
    observer: &mut dyn Observer,
) -> Result<Model> {
    config.fit_with(&TrainingSet::new(y1).with_segments(starts), Some(y2), observer)
}

/// The one call into a fitted model for applying a transfer.
fn map_poses(model: &Model, type1: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
    model.transfer(type1)
}

/// A few iterations of the paper's schedule: the unit tests' quick fits.
#[cfg(test)]
pub(crate) fn quick_config() -> Idrppo {
    use crate::Iterations;
    let quick =
        Idrppo::builder().latent_learning(Iterations::new(5, 10)).refit(Iterations::new(3, 10));
    quick.type2_mapping(Iterations::new(5, 10)).build().expect("a valid schedule")
}

/// The largest absolute entry: the unit tests' distance between two arrays.
#[cfg(test)]
pub(crate) fn max_abs(m: &Array2<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// Builder of [`Transfer`]; [`TransferBuilder::build`] checks every value.
#[derive(Debug, Clone)]
pub struct TransferBuilder {
    config: Idrppo,
    frames_per_cycle: usize,
    pairing: Pairing,
    timing: Timing,
    poses: Poses,
    constant_tolerance: f64,
    max_frames: usize,
    force: bool,
}

impl Default for TransferBuilder {
    fn default() -> Self {
        TransferBuilder {
            config: Idrppo::default(),
            frames_per_cycle: 64,
            pairing: Pairing::default(),
            timing: Timing::default(),
            poses: Poses::default(),
            constant_tolerance: 1e-6,
            max_frames: 1000,
            force: false,
        }
    }
}

impl TransferBuilder {
    /// The IDRPPO configuration fitted on the pairs (default: the paper's,
    /// [`Idrppo::builder`]).
    pub fn config(mut self, config: Idrppo) -> Self {
        self.config = config;
        self
    }
    /// Frames each cycle is resampled to (default 64).
    pub fn frames_per_cycle(mut self, n: usize) -> Self {
        self.frames_per_cycle = n;
        self
    }
    /// Which cycle pairs are fitted (default [`Pairing::Count`] of 8).
    pub fn pairing(mut self, pairing: Pairing) -> Self {
        self.pairing = pairing;
        self
    }
    /// The output's timing (default [`Timing::TypeII`]).
    pub fn timing(mut self, timing: Timing) -> Self {
        self.timing = timing;
        self
    }
    /// Where the output's poses come from (default [`Poses::Mapped`], the paper's).
    pub fn poses(mut self, poses: Poses) -> Self {
        self.poses = poses;
        self
    }
    /// A channel whose range over a type's clips is at most this is constant (default
    /// 1e-6): the model does not see it, and the output holds the type II value.
    pub fn constant_tolerance(mut self, tolerance: f64) -> Self {
        self.constant_tolerance = tolerance;
        self
    }
    /// The largest number of stacked frames (pairs x frames per cycle) of the fit
    /// (default 1000); a larger fit is refused with [`Error::TooLarge`].
    pub fn max_frames(mut self, frames: usize) -> Self {
        self.max_frames = frames;
        self
    }
    /// Run fits larger than the budget anyway (default false).
    pub fn force(mut self, force: bool) -> Self {
        self.force = force;
        self
    }
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for fewer than 4 frames per cycle, zero pairs, a
    /// negative or non-finite tolerance, a zero budget or an anchored residual scale
    /// outside [0, 1].
    pub fn build(self) -> Result<Transfer> {
        let bad =
            |name, value: String, reason| Err(Error::InvalidParameter { name, value, reason });
        if !(4..=10_000).contains(&self.frames_per_cycle) {
            return bad(
                "frames_per_cycle",
                self.frames_per_cycle.to_string(),
                "must be between 4 and 10,000 (64 works for gait at 30-120 fps)",
            );
        }
        if self.pairing == Pairing::Count(0) {
            return bad("pairing", "Count(0)".into(), "must fit at least one pair");
        }
        if !(self.constant_tolerance.is_finite() && self.constant_tolerance >= 0.0) {
            return bad(
                "constant_tolerance",
                self.constant_tolerance.to_string(),
                "must be finite and non-negative",
            );
        }
        if self.max_frames == 0 {
            return bad("max_frames", "0".into(), "must be at least 1");
        }
        if let Poses::Anchored { residual } = self.poses {
            anchored::check_residual(residual)?;
        }
        Ok(Transfer {
            config: self.config,
            frames_per_cycle: self.frames_per_cycle,
            pairing: self.pairing,
            timing: self.timing,
            poses: self.poses,
            constant_tolerance: self.constant_tolerance,
            max_frames: self.max_frames,
            force: self.force,
        })
    }
}

/// Checked transfer parameters. Build with [`Transfer::builder`], then
/// [`Transfer::learn`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    pub(crate) config: Idrppo,
    pub(crate) frames_per_cycle: usize,
    pub(crate) pairing: Pairing,
    pub(crate) timing: Timing,
    pub(crate) poses: Poses,
    pub(crate) constant_tolerance: f64,
    pub(crate) max_frames: usize,
    pub(crate) force: bool,
}

/// What a transfer learned from.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TransferReport {
    /// Complete cycles found in each type I clip.
    pub type1_cycles: Vec<usize>,
    /// Complete cycles found in each type II clip.
    pub type2_cycles: Vec<usize>,
    /// The (type I cycle, type II cycle) pairs fitted, counting cycles over all clips
    /// (with [`Pairing::MeanTypeII`], type II index = the number of type II cycles: their
    /// mean).
    pub pairs: Vec<(usize, usize)>,
    /// Mean type I cycle duration, seconds.
    pub type1_cycle_seconds: f64,
    /// Mean type II cycle duration, seconds.
    pub type2_cycle_seconds: f64,
    /// Mean type II forward speed of the root (file units per second).
    pub type2_speed: f64,
    /// Seconds of the whole learning.
    pub seconds: f64,
}

/// A learned type I -> type II transfer: the fitted model, the channels it was fitted
/// on for each type, and the type II cadence and speed.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TransferModel {
    model: Model,
    type1_channels: ChannelSelection,
    type2_channels: ChannelSelection,
    /// One frame of a type II clip: its layout, skeleton and constant channels.
    type2_frame: Motion,
    timing: Timing,
    /// Where [`TransferModel::apply`]'s poses come from.
    #[cfg_attr(feature = "serde", serde(default))]
    poses: Poses,
    /// The mean type II training cycle in f_2's layout (kept channels, root velocity),
    /// for [`Poses::PhaseMean`] (absent from models saved before it existed).
    #[cfg_attr(feature = "serde", serde(default))]
    type2_mean: Option<Array2<f64>>,
    /// W_f: the mean over the type I training cycles of the model's mapping, frame by
    /// frame, in f_2's layout, for [`Poses::Anchored`] (absent from models saved before
    /// it existed).
    #[cfg_attr(feature = "serde", serde(default))]
    type1_mapped_mean: Option<Array2<f64>>,
    report: TransferReport,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The channels that move in any clip of one type, without the root translation.
fn type_channels(clips: &[Motion], kind: &'static str, tol: f64) -> Result<ChannelSelection> {
    let first = clips.first().ok_or(Error::TooFewFrames { what: kind, needed: 1, got: 0 })?;
    let mut kept = Vec::new();
    for clip in clips {
        ChannelSelection::from_indices(first, &[])?.check(clip).map_err(|e| match e {
            Error::ChannelMismatch { missing, extra, .. } => {
                Error::ChannelMismatch { what: kind, missing, extra }
            }
            e => e,
        })?;
        // The cycles are cut and stacked by column: every clip in the first one's order.
        if clip.channel_names() != first.channel_names() {
            return Err(Error::Shape {
                what: kind,
                expected: "every clip with the first clip's channels in the same order".into(),
                got: "a clip with the same channels in another order: write the clips with one skeleton".into(),
            });
        }
        let sel = ChannelSelection::moving(clip, tol)?;
        kept.extend(sel.names().iter().filter_map(|n| first.channel_index(n)));
    }
    let root: Vec<usize> = RootColumns::of(first).map(|r| vec![r.tx, r.tz]).unwrap_or_default();
    Ok(ChannelSelection::from_indices(first, &kept)?.without(&root))
}

impl Transfer {
    /// A builder with the defaults.
    pub fn builder() -> TransferBuilder {
        TransferBuilder::default()
    }
    /// The IDRPPO configuration.
    pub fn config(&self) -> &Idrppo {
        &self.config
    }
    /// Frames per resampled cycle.
    pub fn frames_per_cycle(&self) -> usize {
        self.frames_per_cycle
    }
    /// The pairing.
    pub fn pairing(&self) -> Pairing {
        self.pairing
    }
    /// The output timing.
    pub fn timing(&self) -> Timing {
        self.timing
    }
    /// Where the output's poses come from.
    pub fn poses(&self) -> Poses {
        self.poses
    }

    /// Learn from type I clips and type II clips (unpaired, any lengths, each with a
    /// skeleton and at least one complete gait cycle).
    ///
    /// # Errors
    /// [`Error::TooFewFrames`] for an empty list, [`Error::ChannelMismatch`] when the
    /// clips of one type have different channels, [`Error::NoGaitCycle`] naming a clip
    /// without a complete cycle, [`Error::TooLarge`] when the stacked pairs exceed the
    /// budget (checked before the fit), and the errors of the fit and of mapping every
    /// type I training cycle through it (W_f, kept for [`Poses::Anchored`] whatever
    /// the poses: one transfer per cycle, small beside the fit).
    pub fn learn(&self, type1: &[Motion], type2: &[Motion]) -> Result<TransferModel> {
        self.learn_with(type1, type2, &mut Silent)
    }

    /// [`Transfer::learn`], reporting to `observer`.
    pub fn learn_with(
        &self,
        type1: &[Motion],
        type2: &[Motion],
        observer: &mut dyn Observer,
    ) -> Result<TransferModel> {
        let clock = Instant::now();
        let ch1 = type_channels(type1, "type I clips", self.constant_tolerance)?;
        let ch2 = type_channels(type2, "type II clips", self.constant_tolerance)?;
        let (n, side, contacts) = (self.frames_per_cycle, Side::Left, ContactParams::default());
        let c1 = pairing::cycles_of(type1, "type I", n, side, &contacts)?;
        let c2 = pairing::cycles_of(type2, "type II", n, side, &contacts)?;
        let pairs = pairing::choose_pairs(c1.data.len(), c2.data.len(), self.pairing);
        let type2_mean = phase::mean_output_cycle(&c2, &ch2, &type2[0].rotation_channels())?;
        let c2 = match self.pairing {
            Pairing::MeanTypeII => pairing::with_mean(c2, &type2[0].rotation_channels()),
            _ => c2,
        };
        let frames = pairs.len().saturating_mul(n);
        if frames > self.max_frames && !self.force {
            return Err(Error::TooLarge {
                what: format!("transfer fit on {} pairs of {n} frames", pairs.len()),
                frames,
                budget: self.max_frames,
                fix: "fit fewer pairs (Pairing::Count, --pairing K), fewer frames per cycle, \
                      or force it (TransferBuilder::force, --force; with sparse GIDRMs, \
                      --inducing M, the GIDRM fits cost O(N M), the back-mapping g O(N^2))",
            });
        }
        let (y1, starts, y2) = pairing::stack(&c1, &c2, &pairs, &ch1, &ch2)?;
        observer.observe(&Progress {
            stage: Stage::Pairing,
            iteration: pairs.len(),
            max_iterations: frames,
            objective: 0.0,
        });
        let model = fit_pairs(&self.config, y1, starts, y2.view(), observer)?;
        let type1_mapped_mean = Some(anchored::mapped_mean(&model, &c1, &ch1)?);
        Ok(TransferModel {
            model,
            type1_channels: ch1,
            type2_channels: ch2,
            type2_frame: type2[0].frames(0, 1)?,
            timing: self.timing,
            poses: self.poses,
            type2_mean: Some(type2_mean),
            type1_mapped_mean,
            report: TransferReport {
                type1_cycles: c1.per_clip,
                type2_cycles: c2.per_clip,
                pairs,
                type1_cycle_seconds: mean(&c1.seconds),
                type2_cycle_seconds: mean(&c2.seconds),
                type2_speed: mean(&c2.speed),
                seconds: clock.elapsed().as_secs_f64(),
            },
        })
    }
}

impl TransferModel {
    /// The fitted IDRPPO model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The type I channels the model reads.
    pub fn type1_channels(&self) -> &ChannelSelection {
        &self.type1_channels
    }
    /// The type II channels the model writes.
    pub fn type2_channels(&self) -> &ChannelSelection {
        &self.type2_channels
    }
    /// What was learned from.
    pub fn report(&self) -> &TransferReport {
        &self.report
    }
    /// The transfer model as JSON (exact: floats round-trip), channel record included.
    #[cfg(feature = "serde")]
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(|e| Error::Serde(e.to_string()))
    }

    /// A transfer model from JSON written by [`TransferModel::to_json`], checked: the
    /// nested [`Model`] completely (as [`Model::from_json`]), and the channel records
    /// against its mappings and the type II layout.
    ///
    /// # Errors
    /// [`Error::MalformedJson`], [`Error::UnsupportedFormat`], [`Error::InvalidModel`].
    #[cfg(feature = "serde")]
    pub fn from_json(json: &str) -> Result<TransferModel> {
        let model: TransferModel = serde_json::from_str(json).map_err(|e| {
            match e.to_string() {
                // The nested model's own check failed: its message says which part.
                m if e.classify() == serde_json::error::Category::Data => {
                    Error::InvalidModel { what: "transfer model".into(), reason: m }
                }
                m => Error::MalformedJson { line: e.line(), column: e.column(), message: m },
            }
        })?;
        model.check()?;
        Ok(model)
    }

    /// The channel records agree with the mappings and the type II layout.
    #[cfg(feature = "serde")]
    fn check(&self) -> Result<()> {
        let invalid = |what: &str, reason: String| {
            Err(Error::InvalidModel { what: format!("transfer model: {what}"), reason })
        };
        for (what, ch) in
            [("type I channels", &self.type1_channels), ("type II channels", &self.type2_channels)]
        {
            if let Some(&c) = ch.kept().iter().find(|&&c| c >= ch.channel_names().len()) {
                return invalid(
                    what,
                    format!("column {c} of {} channels", ch.channel_names().len()),
                );
            }
        }
        let d1 = self.model.f1().n_channels();
        if self.type1_channels.len() != d1 {
            return invalid(
                "type I channels",
                format!("{} kept, f_1 maps {d1}", self.type1_channels.len()),
            );
        }
        let d2 = self.model.f2().map_or(0, |f2| f2.n_channels());
        if self.type2_channels.len() + 2 != d2 {
            return invalid(
                "type II channels",
                format!("{} kept plus the root velocity, f_2 maps {d2}", self.type2_channels.len()),
            );
        }
        let means = [
            ("mean type II cycle", &self.type2_mean),
            ("mean mapped type I cycle", &self.type1_mapped_mean),
        ];
        for (what, m) in means.into_iter().filter_map(|(w, m)| Some((w, m.as_ref()?))) {
            if m.ncols() != d2 {
                return invalid(what, format!("{} columns, f_2 maps {d2}", m.ncols()));
            }
            if m.nrows() < 2 || m.iter().any(|v| !v.is_finite()) {
                return invalid(
                    what,
                    format!("{} frames, finite: {}", m.nrows(), m.iter().all(|v| v.is_finite())),
                );
            }
        }
        if let (Some(j), Some(w)) = (&self.type2_mean, &self.type1_mapped_mean) {
            if j.nrows() != w.nrows() {
                let rows = format!("{} frames, the mean type II cycle {}", w.nrows(), j.nrows());
                return invalid("mean mapped type I cycle", rows);
            }
        }
        if let Poses::Anchored { residual } = self.poses {
            anchored::check_residual(residual).or_else(|e| invalid("poses", e.to_string()))?;
        }
        let needs = match self.poses {
            Poses::Mapped => (false, false),
            Poses::PhaseMean => (true, false),
            Poses::Anchored { .. } => (true, true),
            Poses::Aligned => (false, false),
        };
        if needs.0 && self.type2_mean.is_none() || needs.1 && self.type1_mapped_mean.is_none() {
            let reason = format!(
                "{:?} reads the mean type II cycle{}, which this file lacks: learn it again",
                self.poses,
                if needs.1 { " and the mean mapped type I cycle" } else { "" }
            );
            return invalid("poses", reason);
        }
        self.type2_channels
            .check(&self.type2_frame)
            .or_else(|e| invalid("type II frame", e.to_string()))
    }

    /// The same model with its poses from another source.
    pub fn with_poses(mut self, poses: Poses) -> TransferModel {
        self.poses = poses;
        self
    }

    /// The same model with another output timing.
    pub fn with_timing(mut self, timing: Timing) -> TransferModel {
        self.timing = timing;
        self
    }

    /// The type II motion for a type I capture (same skeleton and channels as the type I
    /// clips learned from), at the input's frame rate, in the type II clips' layout.
    ///
    /// # Errors
    /// [`Error::ChannelMismatch`] naming the missing and extra channels when the capture's
    /// channels differ from the type I clips', and the errors of the mapping.
    pub fn apply(&self, motion: &Motion) -> Result<Motion> {
        let cols = self.type1_channels.columns_in(motion).map_err(|e| match e {
            Error::ChannelMismatch { missing, extra, .. } => {
                Error::ChannelMismatch { what: "transfer input", missing, extra }
            }
            e => e,
        })?;
        let mut data = motion.data().to_owned();
        unwrap_angles(&mut data, &motion.rotation_channels())?;
        let n = motion.n_frames();
        let in_cycle = retime::cycle_seconds(motion, Side::Left, &ContactParams::default())
            .unwrap_or(self.report.type1_cycle_seconds);
        let half = 0.5 * in_cycle * motion.fps();
        // The model sees the yaw's swing about its running mean (as it was trained on
        // each cycle's yaw about its mean), so the transfer holds in any direction.
        let r_in = RootColumns::of(motion);
        let heading = r_in.and_then(|r| r.yaw).map(|yi| {
            let h = retime::running_mean(data.column(yi), half);
            data.column_mut(yi).zip_mut_with(&h, |v, m| *v -= m);
            h
        });
        let x = data.select(ndarray::Axis(1), &cols);
        let y = self.type2_poses(motion, x.view())?;
        let times: Vec<f64> = match self.timing {
            Timing::TypeII => retime::retimed_times(n, self.report.type2_cycle_seconds / in_cycle),
            Timing::Input => (0..n).map(|t| t as f64).collect(),
        };
        let y = sample_at(y.view(), &times, Interp::Cubic)?;
        let template = &self.type2_frame;
        let mut out = Array2::from_shape_fn((times.len(), template.n_channels()), |(_, c)| {
            template.data()[[0, c]]
        });
        for (k, &c) in self.type2_channels.kept().iter().enumerate() {
            out.column_mut(c).assign(&y.column(k));
        }
        if let (Some(r_in), Some(r_out)) = (r_in, RootColumns::of(template)) {
            let velocity = y.slice(ndarray::s![.., self.type2_channels.len()..]);
            let path = match self.timing {
                Timing::TypeII => retime::running_path(motion, r_in, &times, half, velocity),
                Timing::Input => {
                    times.iter().map(|&t| pairing::root_xz(motion, r_in.tx, r_in.tz, t)).collect()
                }
            };
            self.root_path(&path, heading, &times, r_out, &mut out)?;
        }
        wrap_angles(&mut out, &template.rotation_channels())?;
        template.with_data(out)?.with_fps(motion.fps())
    }

    /// Write the output root: the horizontal `path`, and the yaw facing the input's
    /// heading (the running mean of its yaw) plus the model's yaw swing.
    fn root_path(
        &self,
        path: &[(f64, f64)],
        heading: Option<ndarray::Array1<f64>>,
        times: &[f64],
        r_out: RootColumns,
        out: &mut Array2<f64>,
    ) -> Result<()> {
        for (k, p) in path.iter().enumerate() {
            out[[k, r_out.tx]] = p.0;
            out[[k, r_out.tz]] = p.1;
        }
        if let (Some(h), Some(yo)) = (heading, r_out.yaw) {
            let h = sample_at(h.insert_axis(ndarray::Axis(1)).view(), times, Interp::Linear)?;
            let modelled = self.type2_channels.kept().contains(&yo);
            for k in 0..out.nrows() {
                out[[k, yo]] = h[[k, 0]] + if modelled { out[[k, yo]] } else { 0.0 };
            }
        }
        Ok(())
    }
}
