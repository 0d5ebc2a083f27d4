//! Reading and writing takes by their extension: `.bvh`, or `.amc` with an ASF skeleton.

use std::path::Path;

use idrppo::motion::{amc, asf, bvh, Motion};

use crate::args::ReadArgs;

/// The kinds of file the command reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Biovision hierarchy (skeleton and rate inside).
    Bvh,
    /// Acclaim motion (needs its ASF skeleton and a frame rate).
    Amc,
}

/// The format of a path, from its extension.
pub fn format_of(path: &Path) -> Result<Format, String> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("bvh") => Ok(Format::Bvh),
        Some("amc") => Ok(Format::Amc),
        _ => Err(format!(
            "{}: unknown file type; use a .bvh file, or an .amc file with --skeleton S.asf",
            path.display()
        )),
    }
}

/// Read a take.
pub fn read_motion(path: &Path, read: &ReadArgs) -> Result<Motion, String> {
    match format_of(path)? {
        Format::Bvh => bvh::read_bvh(path).map_err(|e| e.to_string()),
        Format::Amc => {
            let skeleton = read_skeleton(path, read)?;
            amc::read_amc(path, &skeleton, read.fps).map_err(|e| e.to_string())
        }
    }
}

/// Read a take whose missing values may be NaN; returns the motion (NaN replaced by
/// placeholders the fill never reads) and the frames x channels mask of the NaN entries.
pub fn read_motion_with_gaps(
    path: &Path,
    read: &ReadArgs,
) -> Result<(Motion, ndarray::Array2<bool>), String> {
    Ok(match format_of(path)? {
        Format::Bvh => bvh::read_bvh_with_missing(path, &bvh::BvhOptions::default())
            .map_err(|e| e.to_string())?,
        Format::Amc => {
            let skeleton = read_skeleton(path, read)?;
            amc::read_amc_with_missing(path, &skeleton, read.fps).map_err(|e| e.to_string())?
        }
    })
}

fn read_skeleton(path: &Path, read: &ReadArgs) -> Result<idrppo::motion::Skeleton, String> {
    let skel_path = read.skeleton.as_ref().ok_or_else(|| {
        format!("{}: an AMC file needs its skeleton: add --skeleton S.asf", path.display())
    })?;
    asf::read_asf(skel_path).map_err(|e| e.to_string())
}

/// Write a take, creating the parent folder.
pub fn write_motion(path: &Path, motion: &Motion) -> Result<(), String> {
    let format = format_of(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    match format {
        Format::Bvh => bvh::write_bvh(path, motion).map_err(|e| e.to_string()),
        Format::Amc => amc::write_amc(path, motion).map_err(|e| {
            format!(
                "{}: {e} (AMC keeps an ASF skeleton's channels: write a .bvh file instead)",
                path.display()
            )
        }),
    }
}
