//! Locating the project's shared real data (`../shared` beside the crate), for tests and examples.
//!
//! The folder is found through the environment variable `IDRPPO_SHARED`, or else at
//! `../shared` relative to the crate root. Nothing is ever written into it.

use std::path::PathBuf;

/// The environment variable that points at the shared folder.
pub const SHARED_ENV: &str = "IDRPPO_SHARED";

/// The shared folder (`$IDRPPO_SHARED`, or `../shared` next to the crate), if it exists.
pub fn shared_dir() -> Option<PathBuf> {
    let candidate = match std::env::var_os(SHARED_ENV) {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("shared"),
    };
    candidate.is_dir().then_some(candidate)
}

/// A path inside the shared folder, if the folder and the path both exist.
pub fn shared_path(relative: &str) -> Option<PathBuf> {
    let p = shared_dir()?.join(relative);
    p.exists().then_some(p)
}

/// Read a comma-separated matrix of numbers (no header; one row per line), as the
/// reference CSVs are written. Errors name the file and the 1-based line.
pub fn read_csv_matrix(path: &std::path::Path) -> crate::Result<ndarray::Array2<f64>> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| crate::Error::Io { path: path.to_path_buf(), source })?;
    let mut values = Vec::new();
    let mut ncols = None;
    let mut nrows = 0;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let row: Vec<f64> = line
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| crate::Error::Parse {
                file: path.to_path_buf(),
                line: i + 1,
                message: format!("expected comma-separated numbers: {e}"),
            })?;
        match ncols {
            None => ncols = Some(row.len()),
            Some(c) if c != row.len() => {
                return Err(crate::Error::Parse {
                    file: path.to_path_buf(),
                    line: i + 1,
                    message: format!("expected {c} values, found {}", row.len()),
                })
            }
            _ => {}
        }
        values.extend(row);
        nrows += 1;
    }
    let ncols = ncols.unwrap_or(0);
    ndarray::Array2::from_shape_vec((nrows, ncols), values).map_err(|e| crate::Error::Parse {
        file: path.to_path_buf(),
        line: 0,
        message: e.to_string(),
    })
}
