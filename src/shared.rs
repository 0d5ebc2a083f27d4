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
