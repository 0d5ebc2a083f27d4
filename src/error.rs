//! The crate's error type: every failure says what was wrong, with sizes or values.

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A matrix or vector had the wrong shape.
    #[error("shape mismatch for {what}: expected {expected}, got {got}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// The expected shape, in words.
        expected: String,
        /// The shape received.
        got: String,
    },
    /// Too few frames for what was asked.
    #[error("too few frames: {what} needs at least {needed}, got {got}")]
    TooFewFrames {
        /// What needed them.
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// What was given.
        got: usize,
    },
    /// A NaN or infinite value in the input.
    #[error("non-finite value in {what} at row {row}, column {col}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row of the first offending value.
        row: usize,
        /// Column of the first offending value.
        col: usize,
    },
    /// A configuration value outside its valid range (checked before any work starts).
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The value given, printed.
        value: String,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The missing-frame mask or the segment list is unusable.
    #[error("invalid missing-frame mask or segments: {0}")]
    InvalidMask(String),
    /// A gap touches the start or end of a sequence, so it has no observed frame on one side.
    #[error("gap of frames {start}..{end} touches the edge of its sequence (frames {seg_start}..{seg_end}): it needs an observed frame on each side")]
    GapAtEdge {
        /// First missing frame.
        start: usize,
        /// One past the last missing frame.
        end: usize,
        /// First frame of the sequence.
        seg_start: usize,
        /// One past the last frame of the sequence.
        seg_end: usize,
    },
    /// A Cholesky factorisation failed even after adding the largest allowed jitter.
    #[error(
        "Cholesky factorisation of {what} ({n}x{n}) failed, even with jitter up to {max_jitter:e}"
    )]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// Its size.
        n: usize,
        /// The largest jitter tried.
        max_jitter: f64,
    },
    /// The optimiser produced a non-finite objective or parameters.
    #[error("fit diverged at outer iteration {outer}: {reason}")]
    Diverged {
        /// Outer iteration (0-based).
        outer: usize,
        /// What was non-finite.
        reason: String,
    },
    /// A computation outside any iteration loop produced a non-finite value.
    #[error("non-finite result: {what}")]
    NonFiniteResult {
        /// What became non-finite, and where.
        what: String,
    },
    /// The optimiser itself failed.
    #[error("optimiser failed at outer iteration {outer}: {message}")]
    Optimizer {
        /// Outer iteration (0-based).
        outer: usize,
        /// The optimiser's message.
        message: String,
    },
    /// The operation needs something the model was not fitted with.
    #[error("{0}")]
    NotAvailable(&'static str),
    /// A malformed motion or skeleton file.
    #[error("{}:{line}: {message}", file.display())]
    Parse {
        /// The file (or `<memory>`).
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was expected and what was found.
        message: String,
    },
    /// An I/O error, with the path involved.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Serialisation of a model failed.
    #[error("serialisation failed: {0}")]
    Serde(String),
    /// A capture's channels differ from those a model was fitted on.
    #[error("{what}: the capture's channels differ from the model's: missing {missing:?}, extra {extra:?} (apply the model to captures of the skeleton it was fitted on, or fit it on this one)")]
    ChannelMismatch {
        /// What was being applied.
        what: &'static str,
        /// Channels the model needs that the capture lacks.
        missing: Vec<String>,
        /// Channels of the capture the model does not know.
        extra: Vec<String>,
    },
    /// A fit larger than its frame budget was refused before it started.
    #[error("{what}: a fit on {frames} frames exceeds the budget of {budget} frames; {fix}")]
    TooLarge {
        /// Which fit.
        what: String,
        /// Frames the fit would use.
        frames: usize,
        /// The budget.
        budget: usize,
        /// What to do instead.
        fix: &'static str,
    },
    /// A clip has no complete gait cycle.
    #[error("{clip}: no complete gait cycle found ({found} foot contacts; a cycle needs two contacts of the same foot): give a longer clip of steady walking or running")]
    NoGaitCycle {
        /// Which clip (for instance `type I clip 2`).
        clip: String,
        /// Contacts found.
        found: usize,
    },
    /// A NaN or infinite value given as motion data: a `Motion` holds finite values only.
    #[error("non-finite value {value} in {what} at frame {frame}, channel `{channel}`: a Motion holds finite values only (mark missing values NaN and use Motion::with_data_and_missing or a read_*_with_missing reader)")]
    NonFiniteMotion {
        /// Which input.
        what: &'static str,
        /// Frame (row, 0-based) of the first offending value.
        frame: usize,
        /// Name of its channel.
        channel: String,
        /// The value.
        value: f64,
    },
    /// A channel with missing values has no observed value to fill them from.
    #[error("channel `{channel}` has no observed value (all {frames} frames missing): nothing to fill it from; drop the channel or give at least one value")]
    NoObservedValue {
        /// The channel's name.
        channel: String,
        /// Number of frames.
        frames: usize,
    },
    /// Forward kinematics produced a non-finite position (channel values too large).
    #[error("forward kinematics gives a non-finite position at frame {frame}, joint `{joint}`: the motion's values or the skeleton's offsets are too large")]
    FkOverflow {
        /// Frame (0-based).
        frame: usize,
        /// The joint's name.
        joint: String,
    },
    /// A motion or skeleton file exceeds one of the readers' limits.
    #[error("{}:{line}: {what} exceeds the reader limit {limit} = {max}; {fix}", file.display())]
    LimitExceeded {
        /// The file (or `<memory>`).
        file: PathBuf,
        /// 1-based line number where the limit was reached.
        line: usize,
        /// The limit's name (`max_depth`, `max_joints`, `max_frames`).
        limit: &'static str,
        /// Its value.
        max: usize,
        /// What exceeded it.
        what: String,
        /// What to do about it.
        fix: &'static str,
    },
    /// A saved model is not well-formed JSON, or lacks a field or has one of the wrong type.
    #[error("malformed model JSON at line {line}, column {column}: {message}")]
    MalformedJson {
        /// 1-based line of the problem.
        line: usize,
        /// 1-based column of the problem.
        column: usize,
        /// What the JSON reader found.
        message: String,
    },
    /// A saved model is well-formed JSON but does not describe a usable model.
    #[error("invalid saved model: {what}: {reason}")]
    InvalidModel {
        /// Which part of the model.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A saved model of a format version this build does not read.
    #[error("unsupported model format version {found}: this build reads version {supported}")]
    UnsupportedFormat {
        /// The version in the file.
        found: u32,
        /// The version this build reads and writes.
        supported: u32,
    },
    /// A numerical routine (eigensolver, ...) failed to converge.
    #[error("{what} did not converge")]
    NoConvergence {
        /// Which routine, on what.
        what: &'static str,
    },
    /// An input that must not be empty was empty (no joints, no channels, ...).
    #[error("{what} is empty")]
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// A figure could not be drawn or written.
    #[error("plot {}: {message}", path.display())]
    Plot {
        /// The figure's path.
        path: PathBuf,
        /// What the plotting backend reported.
        message: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Check that every value of a matrix is finite.
pub(crate) fn check_finite(what: &'static str, a: ndarray::ArrayView2<'_, f64>) -> Result<()> {
    for ((row, col), v) in a.indexed_iter() {
        if !v.is_finite() {
            return Err(Error::NonFinite { what, row, col });
        }
    }
    Ok(())
}

/// Largest magnitude accepted in input data: beyond it squares and kernel sums overflow
/// (1e150 squared is 1e300), so such a value is refused naming the input.
pub(crate) const MAX_INPUT_MAGNITUDE: f64 = 1e150;

/// Check that every value of an input matrix is finite and below [`MAX_INPUT_MAGNITUDE`]
/// in magnitude (values beyond it overflow inside the fit).
pub(crate) fn check_input(what: &'static str, a: ndarray::ArrayView2<'_, f64>) -> Result<()> {
    for ((row, col), v) in a.indexed_iter() {
        if !v.is_finite() {
            return Err(Error::NonFinite { what, row, col });
        }
        if v.abs() > MAX_INPUT_MAGNITUDE {
            return Err(Error::InvalidParameter {
                name: what,
                value: format!("{v:e} at row {row}, column {col}"),
                reason: "input values beyond 1e150 in magnitude overflow the kernels; rescale the data (e.g. to mm or degrees)",
            });
        }
    }
    Ok(())
}
