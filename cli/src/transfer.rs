//! `idrppo transfer`: learn type I -> type II from unpaired clips with the library's
//! [`Transfer`], apply it to a new type I take, write the result.

use idrppo::gidrm::Approximation;
use idrppo::observer::Progress;
use idrppo::transfer::{Timing, Transfer};

use crate::args::TransferArgs;
use crate::files::{read_motion, write_motion};
use crate::progress::Bar;

/// Run `idrppo transfer`.
pub fn run(a: TransferArgs) -> Result<(), String> {
    let read_all = |paths: &[std::path::PathBuf]| -> Result<Vec<_>, String> {
        paths.iter().map(|p| read_motion(p, &a.read)).collect()
    };
    let type1 = read_all(&a.from)?;
    let type2 = read_all(&a.to)?;
    let input = read_motion(&a.input, &a.read)?;
    let timing = if a.keep_timing { Timing::Input } else { Timing::TypeII };
    let mut builder = Transfer::builder().timing(timing);
    if let Some(m) = a.inducing {
        let config = idrppo::Idrppo::default()
            .with_approximation(Approximation::Sparse { inducing: m })
            .map_err(|e| format!("--inducing: {e}"))?;
        builder = builder.config(config);
    }
    if let Some(p) = a.pairing {
        builder = builder.pairing(p);
    }
    let transfer = builder.force(a.force).build().map_err(|e| e.to_string())?;
    let mut bar = Bar::new(1, "transfer");
    let model = transfer
        .learn_with(&type1, &type2, &mut |p: &Progress| bar.observe(p))
        .map_err(|e| e.to_string())?;
    bar.finish();
    let out = model.apply(&input).map_err(|e| format!("{}: {e}", a.input.display()))?;
    write_motion(&a.out, &out)?;
    if let Some(path) = &a.report {
        let json = serde_json::to_string_pretty(model.report()).map_err(|e| e.to_string())?;
        std::fs::write(path, json).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let r = model.report();
    eprintln!(
        "learned from {} type I and {} type II cycles ({} pairs) in {:.2} s; wrote {} ({} frames)",
        r.type1_cycles.iter().sum::<usize>(),
        r.type2_cycles.iter().sum::<usize>(),
        r.pairs.len(),
        r.seconds,
        a.out.display(),
        out.n_frames()
    );
    Ok(())
}
