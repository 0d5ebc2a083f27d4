//! `idrppo transfer`.
use crate::args::TransferArgs;

pub fn run(_a: TransferArgs) -> Result<(), String> {
    Err("not yet".into())
}
