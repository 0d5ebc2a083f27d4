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
    /// A dense fit larger than the frame budget was refused before it started.
    #[error("{what}: a dense fit on {frames} frames exceeds the budget of {budget} frames; {fix}")]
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
