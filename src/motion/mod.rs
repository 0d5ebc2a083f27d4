//! Motion data: skeletons, motion clips, file formats, forward kinematics, preparation,
//! gait-cycle cutting and a parametric gait generator.
//!
//! # Public API at a glance
//!
//! * [`Skeleton`], [`Joint`], [`Channel`], [`Axis`], [`Convention`]: a skeleton read from
//!   ASF or BVH, or built in code ([`generate::cmu_skeleton`]).
//! * [`Motion`]: frames × channels (`Array2<f64>`, angles in degrees), channel names,
//!   frame rate and an optional skeleton; finite values only (see below). Accessors [`Motion::data`],
//!   [`Motion::channel_names`], [`Motion::fps`], [`Motion::n_frames`], [`Motion::skeleton`].
//! * [`asf`]: `read_asf(path) -> Result<Skeleton>`, `parse_asf(&str, name) -> Result<Skeleton>`.
//! * [`amc`]: `read_amc(path, &Skeleton, fps) -> Result<Motion>`, `parse_amc(&str, &Skeleton, fps, name)`,
//!   `write_amc(path, &Motion)`, `amc_string(&Motion) -> Result<String>`.
//! * [`bvh`]: `read_bvh(path) -> Result<Motion>`, `read_bvh_with(path, &BvhOptions)`,
//!   `parse_bvh(&str, name, &BvhOptions)`, `write_bvh(path, &Motion)`, `bvh_string(&Motion)`,
//!   `acclaim_to_bvh(&Motion) -> Result<Motion>`.
//! * [`fk`]: `joint_positions_mm(&Motion) -> Result<Array3<f64>>` (frames × joints × 3, mm),
//!   `joint_positions(&Motion)` (file length units), `root_relative(&Array3) -> Array3`,
//!   `joint_names(&Skeleton) -> Vec<String>`.
//! * [`prepare`]: `drop_constant_channels` / [`prepare::ChannelSelection::restore`],
//!   `differentiate_channels` / [`prepare::Differenced::integrate`], `unwrap_angles`,
//!   `wrap_angles`, `resample_to_frames`, `resample_fps`, `sample_at`, channel masks.
//! * [`cycles`]: `find_contacts`, `cut_cycles`, `resample_frames`, `trim_frozen_end`.
//! * [`generate`]: [`generate::GaitParams`], `walk`, `run`, `walk_run_pair`, `cmu_skeleton`.
//!
//! Conventions: Y is up. Angles in a [`Motion`] are degrees. Lengths are in the file's
//! units; [`Skeleton::unit_mm`] converts them to millimetres (ASF: 25.4 / `length`
//! from `:units`, i.e. 56.444 mm for CMU; BVH: 10 by default, centimetres).

//!
//! # Finite data, missing values and reader limits
//!
//! A [`Motion`] holds finite values only: its constructors refuse NaN and infinities with
//! [`Error::NonFiniteMotion`] (frame and channel named), writers and forward kinematics
//! never produce a non-finite number. Missing values enter through one door:
//! [`Motion::with_data_and_missing`] (NaN marks a missing value) and the readers
//! [`bvh::read_bvh_with_missing`] / [`amc::read_amc_with_missing`] (a `nan` token marks
//! one), which return the missing mask beside a motion holding finite placeholders.
//! The readers are linear in the input size and stop at [`Limits`] (nesting depth,
//! joints, frames) with [`Error::LimitExceeded`].

use std::path::Path;

use crate::{Error, Result};

pub mod amc;
pub mod asf;
pub mod bvh;
mod cmu_skeleton;
pub mod cycles;
mod data;
pub mod fk;
pub mod generate;
pub mod prepare;
mod skeleton;

pub use data::Motion;
pub use skeleton::{Axis, Channel, Convention, Joint, Skeleton};

pub(crate) use data::check_finite_motion;

/// Default [`Limits::max_depth`]: joints nested deeper than this are refused (real
/// skeletons are a few tens deep).
pub const MAX_DEPTH: usize = 1_000;
/// Default [`Limits::max_joints`].
pub const MAX_JOINTS: usize = 100_000;
/// Default [`Limits::max_frames`].
pub const MAX_FRAMES: usize = 10_000_000;

/// What the readers accept before refusing a file with [`Error::LimitExceeded`]. The
/// readers are linear in the input size; the limits bound memory and work on hostile
/// input. [`Limits::default`] uses [`MAX_DEPTH`], [`MAX_JOINTS`] and [`MAX_FRAMES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Deepest joint nesting (the root is at depth 1).
    pub max_depth: usize,
    /// Most joints (BVH: end sites included; ASF: bones plus the root).
    pub max_joints: usize,
    /// Most frames.
    pub max_frames: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_depth: MAX_DEPTH, max_joints: MAX_JOINTS, max_frames: MAX_FRAMES }
    }
}

/// The error of a reader limit.
pub(crate) fn limit_error(
    file: &str,
    line: usize,
    limit: &'static str,
    max: usize,
    what: impl Into<String>,
) -> Error {
    Error::LimitExceeded { file: file.into(), line, limit, max, what: what.into() }
}

/// Read a file as text (invalid UTF-8 is replaced, so parsers report it as a bad token).
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes =
        std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
    })
}

/// Write text to a file.
pub(crate) fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}

/// A parse error.
pub(crate) fn parse_error(file: &str, line: usize, message: impl Into<String>) -> Error {
    Error::Parse { file: file.into(), line, message: message.into() }
}

/// Parse a finite number, or say what was expected.
pub(crate) fn parse_number(token: &str, file: &str, line: usize, what: &str) -> Result<f64> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(parse_error(
            file,
            line,
            format!("{what}: expected a finite number, found `{}`", shorten(token)),
        )),
        Err(_) => Err(parse_error(
            file,
            line,
            format!("{what}: expected a number, found `{}`", shorten(token)),
        )),
    }
}

/// Parse a value of a frame: a finite number, or with `missing`, `nan` (any case) for a
/// missing value (NaN).
pub(crate) fn parse_value(
    token: &str,
    file: &str,
    line: usize,
    what: &str,
    missing: bool,
) -> Result<f64> {
    if missing && token.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    parse_number(token, file, line, what)
}

/// At most 40 characters of a token, for messages.
pub(crate) fn shorten(token: &str) -> String {
    if token.chars().count() > 40 {
        let s: String = token.chars().take(40).collect();
        format!("{s}...")
    } else {
        token.to_string()
    }
}

/// Format a float as the shortest text that reads back to the same value.
pub(crate) fn fmt_f64(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// File name for error messages.
pub(crate) fn display_name(path: &Path) -> String {
    path.display().to_string()
}
