//! Gap filling at the level of a [`Motion`]: a capture and its missing frames in, the
//! completed capture out, every channel filled from observed frames only.
//!
//! - The channels that move (on the observed frames) are filled by the [`FillMethod`]:
//!   a model ([`crate::Idrppo`]) fitted on a local [`Window`] around each gap at a
//!   working rate, or a natural cubic spline, or linear interpolation, or, per gap,
//!   whichever of linear interpolation, the spline, the model (plain or with
//!   velocity-matched ends) and a blend of spline and model measured best on gaps of
//!   the same length simulated in the take's observed frames ([`FillMethod::Auto`]).
//! - The root's horizontal translation, which the model of the pose does not see, is
//!   filled as [`RootPath`] says (spline and linear methods fill it like every other
//!   channel).
//! - Constant channels hold their observed value; observed frames come out
//!   bit-identical; the values of the input inside a gap are never read.
//!
//! Fill two gaps of a capture read from AMC (here a generated walk written to a
//! temporary file) and write the result:
//!
//! ```
//! use idrppo::fill::{FillMethod, Filler, Gaps};
//! use idrppo::motion::{amc, generate};
//! use idrppo::{Idrppo, Iterations};
//! # fn main() -> idrppo::Result<()> {
//! # let dir = std::env::temp_dir().join(format!("idrppo-fill-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir).map_err(|source| idrppo::Error::Io { path: dir.clone(), source })?;
//! # let path = dir.join("walk.amc");
//! # amc::write_amc(&path, &generate::walk(&generate::GaitParams::walk())?)?;
//! let motion = amc::read_amc(&path, &generate::cmu_skeleton(), 30.0)?;
//! let gaps = Gaps::new(motion.n_frames(), &[40..60, 90..100])?;
//! let quick = Idrppo::improved().latent_learning(Iterations::new(10, 10)).refit(Iterations::new(5, 10)).build()?;
//! let filled = Filler::builder().method(FillMethod::Model(quick)).build()?.fill(&motion, &gaps)?;
//! amc::write_amc(dir.join("filled.amc"), &filled.motion)?;
//! assert_eq!(filled.motion.data().row(39), motion.data().row(39)); // observed: unchanged
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok(())
//! # }
//! ```

mod auto;
mod channels;
mod choice;
mod extra;
mod gaps;
#[cfg(feature = "plot")]
pub(crate) use gaps::true_runs;
mod model;
mod parallel;
mod partial;
pub(crate) use partial::held_and_unwrapped;
pub(crate) mod root;
mod uncertainty;
mod window;

pub(crate) use parallel::resolve_threads;

use std::ops::Range;
use std::time::Instant;

use ndarray::{Array2, Axis};

pub use auto::{AutoFill, AutoFillBuilder, AutoMetric, AutoReport, CandidateErrors};
pub use channels::ChannelSelection;
pub use choice::end_mismatch;
pub use gaps::{ChannelGap, Gaps};
pub use root::RootPath;
pub use uncertainty::ChannelSd;
pub use window::Window;

use crate::eval::baselines::{GapFiller, LinearInterpolation, NaturalCubicSpline};
use crate::motion::prepare::unwrap_angles;
use crate::motion::Motion;
use crate::observer::{Observer, Silent};
use crate::{Error, Idrppo, Result};

/// What fills the moving channels.
// The model's parameters are a few hundred bytes held once per filler: not worth a Box
// in the user's way.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum FillMethod {
    /// A model of the motion, fitted on the observed frames of a window around each gap.
    Model(Idrppo),
    /// Natural cubic spline through the observed frames, every channel.
    Spline,
    /// Linear interpolation between the frames on each side, every channel.
    Linear,
    /// Per gap, linear interpolation, the spline, the model (plain or with matched ends)
    /// or a blend of spline and model, whichever measured best on gaps of the same
    /// length simulated in the take's observed frames ([`AutoFill`]).
    Auto(AutoFill),
}

impl Default for FillMethod {
    /// The crate's improved IDRPPO ([`Idrppo::improved`]), the best measured filler.
    fn default() -> Self {
        FillMethod::Model(Idrppo::improved().build().unwrap_or_default())
    }
}

/// Which method filled a gap, as recorded in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MethodUsed {
    /// A model fit.
    Model,
    /// The natural cubic spline.
    Spline,
    /// Linear interpolation.
    Linear,
    /// The spline near the gap's ends and the model in its middle ([`AutoFill`]).
    Blend,
    /// The model with a correction that joins it to the observed frames with their
    /// position and velocity ([`AutoFill`]).
    ModelMatchedEnds,
    /// The mean of the model's fill and linear interpolation: [`AutoFill`]'s hedge for a
    /// long gap no simulated gap could validate (never worse than the worse of the two,
    /// better than both when they err apart).
    ModelLinearMean,
}

/// Builder of [`Filler`]; [`FillerBuilder::build`] checks every value.
#[derive(Debug, Clone)]
pub struct FillerBuilder {
    method: FillMethod,
    root_path: RootPath,
    constant_tolerance: f64,
    working_fps: f64,
    window: Window,
    max_frames: usize,
    force: bool,
    threads: usize,
    sd_check: bool,
    training_takes: Vec<Motion>,
}

impl Default for FillerBuilder {
    fn default() -> Self {
        FillerBuilder {
            method: FillMethod::default(),
            root_path: RootPath::default(),
            constant_tolerance: 1e-9,
            working_fps: 30.0,
            window: Window::Auto,
            max_frames: 1000,
            force: false,
            threads: 1,
            sd_check: true,
            training_takes: Vec::new(),
        }
    }
}

impl FillerBuilder {
    /// What fills the moving channels (default: [`FillMethod::default`]).
    pub fn method(mut self, method: FillMethod) -> Self {
        self.method = method;
        self
    }
    /// How the root's horizontal path is filled by a model method (default
    /// [`RootPath::ModelVelocity`]).
    pub fn root_path(mut self, root_path: RootPath) -> Self {
        self.root_path = root_path;
        self
    }
    /// A channel whose range over the observed frames is at most this is constant and
    /// holds its observed value (default 1e-9).
    pub fn constant_tolerance(mut self, tolerance: f64) -> Self {
        self.constant_tolerance = tolerance;
        self
    }
    /// The rate the model works at (default 30 fps). A faster capture is decimated to
    /// about this rate (every k-th frame, k = round(input / working)) for the model, and
    /// the filled frames are brought back to the input rate by a spline through the
    /// observed frames and the model's frames.
    pub fn working_fps(mut self, fps: f64) -> Self {
        self.working_fps = fps;
        self
    }
    /// The window around each gap the model is fitted on (default [`Window::Auto`]).
    pub fn window(mut self, window: Window) -> Self {
        self.window = window;
        self
    }
    /// The largest number of (working) frames of one dense fit (default 1000, about
    /// 100 s for the default model); a larger fit is refused with [`Error::TooLarge`].
    pub fn max_frames(mut self, frames: usize) -> Self {
        self.max_frames = frames;
        self
    }
    /// Run fits larger than [`FillerBuilder::max_frames`] anyway (default false).
    pub fn force(mut self, force: bool) -> Self {
        self.force = force;
        self
    }
    /// How many windows are fitted at once (default 1: one after another; 0: one per
    /// core). Each window's fit runs on one thread (two with
    /// [`crate::gidrm::GidrmBuilder::term_threads`] on a sparse fit); the filled data, the reports and the
    /// progress an observer sees are the same for every thread count (progress comes
    /// window by window once the windows are done). Gaps that name channels
    /// ([`Gaps::with_channels`]) are fitted one window after another.
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Whether a model fill of channel gaps sets its sd's level ([`Filled::sd`]) by the
    /// held-out check on occlusions simulated in each window's complete frames (default
    /// true; `docs/model.md` 2.1). Off, the level is f's leave-one-out calibration,
    /// which measured overconfident on real walks (70-87 % in the 95 % band), and the
    /// fill saves the check's cost: up to 8 GP rebuilds and a latent search per
    /// held-out frame per window (`docs/results.md` section 4).
    pub fn sd_check(mut self, check: bool) -> Self {
        self.sd_check = check;
        self
    }

    /// Other takes of the same performer, skeleton and rate (other recordings, every
    /// frame observed) that a model fill also learns from (default none): each window's
    /// fit stacks their frames (at the working rate) after its own as separate segments,
    /// so f and the dynamics learn from many more complete frames, which matters when a
    /// long gap leaves few in the take; the fill, the root path and the sd read only the
    /// window's rows. Their frames count against [`FillerBuilder::max_frames`] in every
    /// window. Used by [`FillMethod::Model`] (channel gaps and whole frames) and by
    /// [`FillMethod::Auto`]'s model candidates (in the simulated gaps too, which lie in
    /// the filled take only); the spline and linear interpolation refuse them
    /// ([`Error::NotAvailable`]). A take of another channel layout, skeleton or rate, or
    /// the filled take itself, is refused ([`Error::ChannelMismatch`],
    /// [`Error::InvalidParameter`]). A take keeps its own heading (root yaw): only
    /// multiples of 360 are aligned (`docs/model.md` 2.1, 2.1.1).
    pub fn training_takes(mut self, takes: Vec<Motion>) -> Self {
        self.training_takes = takes;
        self
    }

    /// Check the values.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite tolerance, a working rate
    /// that is not finite and positive, an empty window, or a zero frame budget.
    pub fn build(self) -> Result<Filler> {
        if !(self.constant_tolerance.is_finite() && self.constant_tolerance >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "constant_tolerance",
                value: self.constant_tolerance.to_string(),
                reason: "must be finite and non-negative",
            });
        }
        if !(self.working_fps.is_finite() && self.working_fps > 0.0) {
            return Err(Error::InvalidParameter {
                name: "working_fps",
                value: self.working_fps.to_string(),
                reason: "must be finite and positive",
            });
        }
        if self.max_frames == 0 {
            return Err(Error::InvalidParameter {
                name: "max_frames",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        Ok(Filler {
            method: self.method,
            root_path: self.root_path,
            constant_tolerance: self.constant_tolerance,
            working_fps: self.working_fps,
            window: self.window.check()?,
            max_frames: self.max_frames,
            force: self.force,
            threads: self.threads,
            sd_check: self.sd_check,
            training_takes: self.training_takes,
        })
    }
}

/// Checked gap-filling parameters. Build with [`Filler::builder`], then
/// [`Filler::fill`].
#[derive(Debug, Clone, PartialEq)]
pub struct Filler {
    pub(crate) method: FillMethod,
    pub(crate) root_path: RootPath,
    pub(crate) constant_tolerance: f64,
    pub(crate) working_fps: f64,
    pub(crate) window: Window,
    pub(crate) max_frames: usize,
    pub(crate) force: bool,
    pub(crate) threads: usize,
    pub(crate) sd_check: bool,
    pub(crate) training_takes: Vec<Motion>,
}

/// What one gap's fill did.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GapReport {
    /// The gap (input frames).
    pub gap: Range<usize>,
    /// The method that filled it.
    pub method: MethodUsed,
    /// The input frames the fit used (shared by the gaps of one window).
    pub window: Range<usize>,
    /// The rate the model worked at (the input rate when not decimated).
    pub working_fps: f64,
    /// Optimiser iterations of the window's fit (0 for spline and linear).
    pub iterations: usize,
    /// Final objective of the window's fit (`None` for spline and linear).
    pub objective: Option<f64>,
    /// Seconds of the window's fit.
    pub seconds: f64,
    /// What [`FillMethod::Auto`] measured and chose (`None` for the other methods).
    #[cfg_attr(feature = "serde", serde(default))]
    pub auto: Option<AutoReport>,
}

impl GapReport {
    /// The report of a gap filled without a model fit (no iterations, no objective).
    pub(crate) fn simple(
        gap: std::ops::Range<usize>,
        method: MethodUsed,
        window: std::ops::Range<usize>,
        working_fps: f64,
        seconds: f64,
    ) -> GapReport {
        GapReport {
            gap,
            method,
            window,
            working_fps,
            iterations: 0,
            objective: None,
            seconds,
            auto: None,
        }
    }
}

impl FillMethod {
    /// The per-channel filler of `Linear`, else the spline (what `Spline` uses, and the
    /// per-channel stand-in of the model methods).
    fn per_channel(&self) -> (MethodUsed, &'static dyn GapFiller) {
        match self {
            FillMethod::Linear => (MethodUsed::Linear, &LinearInterpolation),
            _ => (MethodUsed::Spline, &NaturalCubicSpline),
        }
    }
}

/// What a fill did, gap by gap.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FillReport {
    /// One entry per gap, in order.
    pub gaps: Vec<GapReport>,
    /// The channels the method filled (the moving channels; for a model, without the
    /// root's horizontal translation, which [`FillReport::root_path`] filled).
    pub channels: ChannelSelection,
    /// How the root's horizontal path was filled (`None` for spline and linear, which
    /// fill it like every channel, or without a root translation).
    pub root_path: Option<RootPath>,
    /// Seconds of the whole fill.
    pub seconds: f64,
}

/// A completed motion and what was done to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Filled {
    /// The input with its gaps filled (observed frames bit-identical).
    pub motion: Motion,
    /// Per-gap report.
    pub report: FillReport,
    /// For a fill by [`FillMethod::Model`]: the predictive standard deviation of every
    /// entry (frames x channels, in the channel's units): f's posterior at the frame's
    /// latent point plus, in whole missing frames, the spread of the latent bridge; for
    /// channel gaps its level checked on occlusions simulated in the window's complete
    /// frames, for whole-frame gaps f's leave-one-out level (`docs/model.md` 2.1 and
    /// 2.1.1; summarised per gap by [`Filled::sd_summary`]). 0 where the value is
    /// observed or held constant, on the root's horizontal path (its sd is not
    /// estimated) and in a gap the spline alone filled. For a fill by
    /// [`FillMethod::Auto`]: the error its chosen candidate made on the simulated gaps of
    /// the real gap's length, per channel and relative position in the gap (the root's
    /// horizontal path included; its validation fits from `validation_restarts` starts,
    /// by default the model's own (1 in `AutoFill::default_model`), whatever
    /// `final_restarts` is; `docs/model.md` 2.1.2); in a gap without simulations (the
    /// fallback) the model's own sd when a model candidate filled it, scaled to the
    /// error that candidate made on the longest shorter gaps that fit (0 on the root's
    /// horizontal path), else 0 (not estimated). `None` for spline and linear fills.
    pub sd: Option<Array2<f64>>,
}

impl Filler {
    /// A builder with the defaults.
    pub fn builder() -> FillerBuilder {
        FillerBuilder::default()
    }
    /// The fill method.
    pub fn method(&self) -> &FillMethod {
        &self.method
    }
    /// The root path of a model method.
    pub fn root_path(&self) -> RootPath {
        self.root_path
    }
    /// The constant-channel tolerance.
    pub fn constant_tolerance(&self) -> f64 {
        self.constant_tolerance
    }
    /// The working rate.
    pub fn working_fps(&self) -> f64 {
        self.working_fps
    }
    /// The window.
    pub fn window(&self) -> Window {
        self.window
    }
    /// The frame budget of one fit.
    pub fn max_frames(&self) -> usize {
        self.max_frames
    }
    /// How many windows are fitted at once (0: one per core).
    pub fn threads(&self) -> usize {
        self.threads
    }
    /// Whether fits over the budget run anyway.
    pub fn force(&self) -> bool {
        self.force
    }
    /// The other takes a model fill learns from ([`FillerBuilder::training_takes`]).
    pub fn training_takes(&self) -> &[Motion] {
        &self.training_takes
    }

    /// Fill `gaps` of `motion`: whole missing frames, and channel gaps (some channels
    /// missing, e.g. [`Gaps::with_joints`]), whose frames keep their observed channels.
    /// A model or auto fill carries a predictive sd of every entry ([`Filled::sd`]);
    /// [`FillMethod::Auto`] takes whole-frame gaps only ([`Error::NotAvailable`] for
    /// channel gaps).
    ///
    /// # Errors
    /// [`Error::Shape`] when the gaps belong to a motion of another length,
    /// [`Error::TooLarge`] when a model fit would exceed the frame budget (checked before
    /// any fit starts; the training takes' frames count), and the errors of the model fit.
    /// With training takes ([`FillerBuilder::training_takes`]), before any fit:
    /// [`Error::NotAvailable`] for [`FillMethod::Spline`] and [`FillMethod::Linear`]
    /// (drop the takes or use a model); and, each naming the take's index in
    /// [`FillerBuilder::training_takes`]: [`Error::ChannelMismatch`] for a take of
    /// other channels or another channel order, [`Error::InvalidParameter`] (`training_takes`)
    /// for a take of another skeleton or rate (resample it), or whose data equal the filled
    /// motion's observed entries (the filled take itself or its original: drop it), and
    /// [`Error::TooFewFrames`] for a take under 2 frames at the working rate (drop it or
    /// lower the working rate, [`FillerBuilder::working_fps`]).
    pub fn fill(&self, motion: &Motion, gaps: &Gaps) -> Result<Filled> {
        self.fill_with(motion, gaps, &mut Silent)
    }

    /// [`Filler::fill`], reporting to `observer`: the stages of each window's model fits,
    /// then [`Stage::Window`](crate::observer::Stage::Window) when the window is done
    /// (`Auto` fits its candidates silently and reports only the windows).
    ///
    /// When any gap names channels, every gap of the motion takes the channel-gap path:
    /// the root's horizontal path is interpolated (whatever [`FillerBuilder::root_path`]
    /// says) and f's mean is used without the boundary correction.
    pub fn fill_with(
        &self,
        motion: &Motion,
        gaps: &Gaps,
        observer: &mut dyn Observer,
    ) -> Result<Filled> {
        let clock = Instant::now();
        let n = motion.n_frames();
        if gaps.n_frames() != n {
            return Err(Error::Shape {
                what: "gaps",
                expected: format!("gaps of a motion of {n} frames"),
                got: format!("gaps of {} frames", gaps.n_frames()),
            });
        }
        let learns = matches!(self.method, FillMethod::Model(_) | FillMethod::Auto(_));
        if !learns && !self.training_takes.is_empty() {
            return Err(Error::NotAvailable(
                "training takes (FillerBuilder::training_takes) are learned from by a model (FillMethod::Model or FillMethod::Auto); the spline and linear interpolation learn nothing: drop the takes or use FillMethod::Model / FillMethod::Auto",
            ));
        }
        if gaps.has_channel_gaps() {
            return partial::fill_partial(self, motion, gaps, observer);
        }
        let mask = gaps.mask();
        let observed: Vec<usize> = (0..n).filter(|&t| !mask[t]).collect();
        let moving = ChannelSelection::moving_on(motion, &observed, self.constant_tolerance)?;
        let free = observed_only(motion, gaps)?;
        let mut filled = free.clone();
        let (channels, root_path, reports, sd) = match &self.method {
            FillMethod::Spline | FillMethod::Linear => {
                let (used, filler) = self.method.per_channel();
                let t = Instant::now();
                fill_columns(&mut filled, 0..n, moving.kept(), &mask, filler)?;
                let secs = t.elapsed().as_secs_f64();
                let reports = gaps
                    .ranges()
                    .iter()
                    .map(|g| GapReport::simple(g.clone(), used, 0..n, motion.fps(), secs))
                    .collect();
                (moving, None, reports, None)
            }
            FillMethod::Model(config) => {
                let extra = model::whole_frame_extra(self, motion, gaps)?;
                let with = (config, extra.as_ref());
                model::fill_model(self, with, motion, gaps, &moving, &mut filled, observer)?
            }
            FillMethod::Auto(auto) => {
                let (c, r, g, sd) =
                    auto::fill_auto(self, auto, motion, gaps, &moving, &mut filled, observer)?;
                (c, r, g, Some(sd))
            }
        };
        let out = write_gaps(motion, gaps, &filled, channels.kept(), &root_translation(motion))?;
        Ok(Filled {
            motion: out,
            report: FillReport {
                gaps: reports,
                channels,
                root_path,
                seconds: clock.elapsed().as_secs_f64(),
            },
            sd,
        })
    }
}

fn root_translation(motion: &Motion) -> Vec<usize> {
    root::RootColumns::of(motion).map(|r| vec![r.tx, r.tz]).unwrap_or_default()
}

/// The motion's data with each gap's rows replaced by the frame before the gap, and
/// rotation channels unwrapped: nothing of a gap's own values survives.
fn observed_only(motion: &Motion, gaps: &Gaps) -> Result<Array2<f64>> {
    let mut data = motion.data().to_owned();
    for g in gaps.ranges() {
        let before = data.row(g.start - 1).to_owned();
        for t in g.clone() {
            data.row_mut(t).assign(&before);
        }
    }
    unwrap_angles(&mut data, &motion.rotation_channels())?;
    Ok(data)
}

/// Fill `columns` of `data` over the frames `rows` where `missing` (indexed like
/// `data`'s rows) is true, by `filler`.
fn fill_columns(
    data: &mut Array2<f64>,
    rows: Range<usize>,
    columns: &[usize],
    missing: &[bool],
    filler: &dyn GapFiller,
) -> Result<()> {
    if columns.is_empty() || !missing[rows.clone()].iter().any(|&m| m) {
        return Ok(());
    }
    let idx: Vec<usize> = rows.clone().collect();
    let sub = data.select(Axis(0), &idx).select(Axis(1), columns);
    let out = filler.fill(sub.view(), &missing[rows.clone()])?;
    for (i, t) in rows.enumerate() {
        if missing[t] {
            for (k, &c) in columns.iter().enumerate() {
                data[[t, c]] = out[[i, k]];
            }
        }
    }
    Ok(())
}

/// The output: the input's data with the gap rows of the filled channels (`kept` and
/// the root translation) from `filled`, rotations brought back next to the previous
/// frame's value, and every other channel holding its value at the frame before.
fn write_gaps(
    motion: &Motion,
    gaps: &Gaps,
    filled: &Array2<f64>,
    kept: &[usize],
    root: &[usize],
) -> Result<Motion> {
    let mut out = motion.data().to_owned();
    let rotations = motion.rotation_channels();
    let mask = gaps.mask();
    for c in 0..out.ncols() {
        let is_filled = kept.contains(&c) || root.contains(&c);
        let is_rotation = rotations.contains(&c);
        let wrapped = is_rotation
            && motion.data().column(c).iter().zip(&mask).all(|(v, &m)| m || v.abs() <= 180.0);
        for g in gaps.ranges() {
            for t in g.clone() {
                out[[t, c]] = if !is_filled {
                    out[[t - 1, c]]
                } else if is_rotation {
                    rewrap(filled[[t, c]], out[[t - 1, c]], wrapped)
                } else {
                    filled[[t, c]]
                };
            }
        }
    }
    motion.with_data(out)
}

/// A filled rotation `v` (degrees) brought within 180 of the previous frame's value, and
/// into [-180, 180] when the channel was `wrapped` there.
fn rewrap(v: f64, previous: f64, wrapped: bool) -> f64 {
    let mut w = v - 360.0 * ((v - previous) / 360.0).round();
    if wrapped && w.abs() > 180.0 {
        w -= 360.0 * (w / 360.0).round();
    }
    w
}
