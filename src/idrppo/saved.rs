//! Saved models (feature `serde`): JSON holding only what defines the model, with a
//! format version; every cache is rebuilt and every part checked on load.
//!
//! Stored: the parameters ([`Idrppo`]), and for f_1 and f_2 the latent points, the
//! hyperparameters, W, the channel means, the observed training frames, the missing
//! mask and the segment starts, lambda and kappa; for g the centres, weights, bias and
//! width. Not stored: Cholesky factors and weight vectors (rebuilt), the completed
//! motion (recomputed from f_1), fit reports.

use ndarray::{Array1, Array2};
use serde::{Deserialize, Serialize};

use super::model::{completion, Model};
use super::params::Idrppo;
use crate::error::{Error, Result};
use crate::gidrm::model::Parts;
use crate::gidrm::GidrmModel;
use crate::rbf::RbfNetwork;

/// The saved-model format this build writes: 2 since models may carry inducing points
/// (a reader of version 1 only then says [`Error::UnsupportedFormat`] rather than
/// misreading a sparse model); this build reads versions 1 and 2.
pub const FORMAT_VERSION: u32 = 2;

/// The oldest format version this build still reads (version 1: no inducing points).
const OLDEST_FORMAT_VERSION: u32 = 1;

/// Hyperparameters beyond these bounds are refused on load (far outside any fit).
const HYPER_RANGE: (f64, f64) = (1e-100, 1e100);

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedRbf {
    centres: Array2<f64>,
    weights: Array2<f64>,
    bias: Option<Array1<f64>>,
    width: f64,
}

/// The saved form of a [`Model`]: what `Model`'s serde goes through, so a model nested
/// in another saved type (a transfer model) is checked the same way on load.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SavedModel {
    format_version: u32,
    config: Idrppo,
    f1: Parts,
    g: SavedRbf,
    f2: Option<Parts>,
}

#[derive(Deserialize)]
struct VersionOnly {
    format_version: Option<u32>,
}

fn malformed(e: serde_json::Error) -> Error {
    Error::MalformedJson { line: e.line(), column: e.column(), message: e.to_string() }
}

/// An error of one part, named in the message.
fn in_part(part: &str, e: Error) -> Error {
    match e {
        Error::InvalidModel { what, reason } => {
            Error::InvalidModel { what: format!("{part}: {what}"), reason }
        }
        other => Error::InvalidModel { what: part.to_string(), reason: other.to_string() },
    }
}

fn gidrm_from(part: &str, parts: Parts) -> Result<GidrmModel> {
    let (lo, hi) = HYPER_RANGE;
    if parts.hyper.to_array().iter().any(|v| !(*v >= lo && *v <= hi)) {
        return Err(Error::InvalidModel {
            what: format!("{part}: hyperparameters"),
            reason: format!("every hyperparameter must lie in [{lo:e}, {hi:e}]"),
        });
    }
    GidrmModel::assemble(parts, None).map_err(|e| in_part(part, e))
}

impl From<Model> for SavedModel {
    fn from(model: Model) -> SavedModel {
        SavedModel {
            format_version: FORMAT_VERSION,
            g: SavedRbf {
                centres: model.g.centres().clone(),
                weights: model.g.weights().clone(),
                bias: model.g.bias().cloned(),
                width: model.g.width(),
            },
            f1: model.f1.parts,
            f2: model.f2.map(|f2| f2.parts),
            config: model.config,
        }
    }
}

impl TryFrom<SavedModel> for Model {
    type Error = Error;

    /// Check every part and rebuild every cache (see [`Model::from_json`]).
    fn try_from(saved: SavedModel) -> Result<Model> {
        if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&saved.format_version) {
            return Err(Error::UnsupportedFormat {
                found: saved.format_version,
                supported: FORMAT_VERSION,
            });
        }
        saved.config.check().map_err(|e| in_part("config", e))?;
        let q = saved.config.gidrm.latent_dim;
        let f1 = gidrm_from("f1", saved.f1)?;
        if f1.latent_dim() != q {
            return Err(Error::InvalidModel {
                what: "f1: latent".into(),
                reason: format!(
                    "{} latent dimensions, the config says latent_dim = {q}",
                    f1.latent_dim()
                ),
            });
        }
        let g =
            RbfNetwork::from_parts(saved.g.centres, saved.g.weights, saved.g.bias, saved.g.width)
                .map_err(|e| in_part("g", e))?;
        if g.input_dim() != f1.n_channels() || g.output_dim() != q {
            return Err(Error::InvalidModel {
                what: "g".into(),
                reason: format!(
                    "maps {} -> {} dimensions, f1 needs {} -> {q}",
                    g.input_dim(),
                    g.output_dim(),
                    f1.n_channels()
                ),
            });
        }
        let f2 = match saved.f2 {
            Some(parts) => {
                let f2 = gidrm_from("f2", parts)?;
                if f2.latent().dim() != f1.latent().dim() {
                    return Err(Error::InvalidModel {
                        what: "f2: latent".into(),
                        reason: format!(
                            "{:?}, f1's latent points are {:?}",
                            f2.latent().dim(),
                            f1.latent().dim()
                        ),
                    });
                }
                Some(f2)
            }
            None => None,
        };
        let completed = completion(&f1, saved.config.placement.boundary_correction())
            .map_err(|e| in_part("f1 completion", e))?;
        Ok(Model::new(saved.config, f1, g, f2, completed, None))
    }
}

impl Model {
    /// The model as JSON (exact: floats round-trip), format [`FORMAT_VERSION`];
    /// [`Error::NotAvailable`] for a model fitted on partly observed frames.
    pub fn to_json(&self) -> Result<String> {
        if self.partly_observed {
            return Err(Error::NotAvailable(
                "a model fitted on partly observed frames cannot be saved in format 1 (their \
                 observed entries are not part of it): save a model fitted on whole frames",
            ));
        }
        serde_json::to_string(&SavedModel::from(self.clone()))
            .map_err(|e| Error::Serde(e.to_string()))
    }

    /// A model from JSON written by [`Model::to_json`], checked completely: sizes
    /// against each other, finite values, positive precisions and widths, masks and
    /// segments in range, latent_dim > 0; every cache rebuilt. Errors:
    /// [`Error::MalformedJson`] (not JSON, a missing or mistyped field),
    /// [`Error::UnsupportedFormat`] (another format version), [`Error::InvalidModel`]
    /// naming the inconsistent part, [`Error::InvalidParameter`] for bad parameters.
    pub fn from_json(json: &str) -> Result<Self> {
        let version: VersionOnly = serde_json::from_str(json).map_err(malformed)?;
        match version.format_version {
            Some(v) if (OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&v) => {}
            found => {
                return Err(Error::UnsupportedFormat {
                    found: found.unwrap_or(0),
                    supported: FORMAT_VERSION,
                })
            }
        }
        let saved: SavedModel = serde_json::from_str(json).map_err(malformed)?;
        Model::try_from(saved)
    }

    /// Save as JSON to `path`.
    pub fn save_json(&self, path: &std::path::Path) -> Result<()> {
        let json = self.to_json()?;
        std::fs::write(path, json).map_err(|source| Error::Io { path: path.to_path_buf(), source })
    }

    /// Load from a JSON file written by [`Model::save_json`] (checked as
    /// [`Model::from_json`]).
    pub fn load_json(path: &std::path::Path) -> Result<Self> {
        let json = std::fs::read_to_string(path)
            .map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        Self::from_json(&json)
    }
}
