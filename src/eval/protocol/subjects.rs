//! The CMU subjects of the shared data (`data/mocap/` under [`crate::shared`]), every
//! take at 30 fps: subject 35's derived 30-fps walks and jogs, subjects 07 and 16's
//! 120-fps walks resampled to 30 fps.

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

    /// One take at 30 fps (`trial` two digits, e.g. `"02"`).
    ///
    /// # Errors
    /// [`Error::NotAvailable`] when the shared data is not found; as the readers.
    pub fn take(self, trial: &str) -> Result<Take> {
        let dir = format!("data/mocap/cmu/{}", self.number());
        let missing = Error::NotAvailable("shared CMU data not found (set IDRPPO_SHARED)");
        let skel_path = shared_path(&format!("{dir}/{}.asf", self.number())).ok_or(missing)?;
        let skeleton = asf::read_asf(&skel_path)?;
        let name = format!("{}_{trial}", self.number());
        let motion: Motion = match self {
            Self::S35 => {
                let p = shared_path(&format!("{dir}/derived-30fps/{name}.30fps.amc"))
                    .ok_or(Error::NotAvailable("subject 35 take not in the shared data"))?;
                amc::read_amc(&p, &skeleton, 30.0)?
            }
            Self::S07 | Self::S16 => {
                let p = shared_path(&format!("{dir}/{name}.amc"))
                    .ok_or(Error::NotAvailable("subject 07/16 take not in the shared data"))?;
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
}

/// Subject 35's transfer folds ([`CMU35_FOLDS`]), every take cut into cycles of
/// `frames_per_cycle` frames.
///
/// # Errors
/// As [`Subject::take`] and [`cut_take`].
pub fn cmu35_folds(frames_per_cycle: usize) -> Result<Vec<TransferFold>> {
    let cut = |t: &str| {
        let take = Subject::S35.take(t)?;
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
