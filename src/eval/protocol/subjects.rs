//! The CMU subjects of the shared data (`data/mocap/` under [`crate::shared`]), every
//! take at 30 fps: subject 35's derived 30-fps walks and jogs, subjects 07 and 16's
//! 120-fps walks resampled to 30 fps.

use std::path::Path;

use crate::error::{Error, Result};
use crate::eval::protocol::gapfill::Take;
use crate::eval::protocol::transfer::{cut_take, TransferFold};
use crate::motion::prepare::{resample_fps, Interp};
use crate::motion::{amc, asf, Motion};
use crate::shared::shared_path;

/// A subject of the shared CMU data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Subject {
    /// Subject 35 (walks and jogs, derived 30-fps AMC, skeleton `35.asf`).
    S35,
    /// Subject 07 (walks 07_01, 07_02 at 120 fps, skeleton `07.asf`).
    S07,
    /// Subject 16 (walk 16_15 at 120 fps, skeleton `16.asf`).
    S16,
}

/// The transfer folds of subject 35: (jog, test walks), as in the project's findings.
pub const CMU35_FOLDS: [(&str, &[&str]); 8] = [
    ("17", &["01", "09", "28"]),
    ("18", &["02", "10", "29"]),
    ("19", &["03", "11", "30"]),
    ("20", &["04", "12", "31"]),
    ("21", &["05", "13", "32"]),
    ("22", &["06", "14", "33"]),
    ("23", &["07", "15"]),
    ("24", &["08", "16"]),
];

impl Subject {
    /// Every subject.
    pub const ALL: [Subject; 3] = [Self::S35, Self::S07, Self::S16];

    /// Two-digit CMU number.
    pub fn number(self) -> &'static str {
        match self {
            Self::S35 => "35",
            Self::S07 => "07",
            Self::S16 => "16",
        }
    }

    /// The subject with this number (`"35"`, `"07"`, `"16"`).
    pub fn from_number(n: &str) -> Option<Subject> {
        Self::ALL.into_iter().find(|s| s.number() == n)
    }

    /// The walk trials used for gap filling (two-digit trial numbers).
    pub fn walk_trials(self) -> &'static [&'static str] {
        match self {
            Self::S35 => &["02", "05", "09", "13", "03", "07"],
            Self::S07 => &["01", "02"],
            Self::S16 => &["15"],
        }
    }

    /// One take at 30 fps (`trial` two digits, e.g. `"02"`) from the shared data.
    ///
    /// # Errors
    /// [`Error::NotAvailable`] when the shared data is not found; as the readers.
    pub fn take(self, trial: &str) -> Result<Take> {
        let cmu = shared_path("data/mocap/cmu")
            .ok_or(Error::NotAvailable("shared CMU data not found (set IDRPPO_SHARED)"))?;
        self.take_in(&cmu, trial)
    }

    /// One take at 30 fps from a folder laid out as the shared data's `data/mocap/cmu`
    /// (`NN/NN.asf`, subject 35's `35/derived-30fps/35_TT.30fps.amc`, the others'
    /// `NN/NN_TT.amc` at 120 fps).
    ///
    /// # Errors
    /// [`Error::Io`] naming the missing file; as the readers.
    pub fn take_in(self, cmu: &Path, trial: &str) -> Result<Take> {
        let dir = cmu.join(self.number());
        let skeleton = asf::read_asf(dir.join(format!("{}.asf", self.number())))?;
        let name = format!("{}_{trial}", self.number());
        let motion: Motion = match self {
            Self::S35 => {
                let p = dir.join("derived-30fps").join(format!("{name}.30fps.amc"));
                amc::read_amc(&p, &skeleton, 30.0)?
            }
            Self::S07 | Self::S16 => {
                let p = dir.join(format!("{name}.amc"));
                resample_fps(&amc::read_amc(&p, &skeleton, 120.0)?, 30.0, Interp::Linear)?
            }
        };
        Ok(Take { name, motion })
    }

    /// The walk takes of [`walk_trials`](Self::walk_trials), or of `trials` when given.
    ///
    /// # Errors
    /// As [`take`](Self::take).
    pub fn walks(self, trials: Option<&[&str]>) -> Result<Vec<Take>> {
        trials.unwrap_or(self.walk_trials()).iter().map(|t| self.take(t)).collect()
    }

    /// [`walks`](Self::walks) from a folder (see [`take_in`](Self::take_in)).
    ///
    /// # Errors
    /// As [`take_in`](Self::take_in).
    pub fn walks_in(self, cmu: &Path, trials: Option<&[&str]>) -> Result<Vec<Take>> {
        trials.unwrap_or(self.walk_trials()).iter().map(|t| self.take_in(cmu, t)).collect()
    }
}

/// Subject 35's transfer folds ([`CMU35_FOLDS`]), every take cut into cycles of
/// `frames_per_cycle` frames.
///
/// # Errors
/// As [`Subject::take`] and [`cut_take`].
pub fn cmu35_folds(frames_per_cycle: usize) -> Result<Vec<TransferFold>> {
    let cmu = shared_path("data/mocap/cmu")
        .ok_or(Error::NotAvailable("shared CMU data not found (set IDRPPO_SHARED)"))?;
    cmu35_folds_in(&cmu, frames_per_cycle)
}

/// [`cmu35_folds`] from a folder laid out as the shared data's `data/mocap/cmu`.
///
/// # Errors
/// As [`Subject::take_in`] and [`cut_take`].
pub fn cmu35_folds_in(cmu: &Path, frames_per_cycle: usize) -> Result<Vec<TransferFold>> {
    let cut = |t: &str| {
        let take = Subject::S35.take_in(cmu, t)?;
        cut_take(&take.name, &take.motion, frames_per_cycle)
    };
    CMU35_FOLDS
        .iter()
        .map(|(jog, walks)| {
            Ok(TransferFold {
                jog: cut(jog)?,
                walks: walks.iter().map(|w| cut(w)).collect::<Result<_>>()?,
            })
        })
        .collect()
}
