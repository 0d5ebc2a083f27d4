//! `idrppo fill`.
use crate::args::FillArgs;

pub fn run(_a: FillArgs) -> Result<(), String> {
    Err("not yet".into())
}
