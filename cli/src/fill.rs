//! `idrppo fill`: read a take, fill its gaps with the library's [`Filler`], write it.

use idrppo::fill::{AutoFill, FillMethod, Filler, Gaps, Window};
use idrppo::idrppo::GapPlacement;
use idrppo::observer::Progress;
use idrppo::Idrppo;

use crate::args::{FillArgs, MethodArg};
use crate::files::{read_motion_with_gaps, write_motion};
use crate::progress::Bar;

/// The library's fill method for a command-line method.
pub fn method(m: MethodArg) -> Result<FillMethod, String> {
    let model = |b: idrppo::idrppo::IdrppoBuilder| b.build().map(FillMethod::Model);
    match m {
        MethodArg::Improved => model(Idrppo::improved()),
        MethodArg::Paper => model(Idrppo::builder()),
        MethodArg::Ablation => model(Idrppo::builder().gap_placement(GapPlacement::None)),
        MethodArg::Auto => Ok(FillMethod::Auto(AutoFill::default())),
        MethodArg::Spline => Ok(FillMethod::Spline),
        MethodArg::Linear => Ok(FillMethod::Linear),
    }
    .map_err(|e| e.to_string())
}

/// Run `idrppo fill`.
pub fn run(a: FillArgs) -> Result<(), String> {
    let (motion, nan_gaps) = read_motion_with_gaps(&a.input, &a.read)?;
    let n = motion.n_frames();
    let mut mask = crate::commands::frame_mask(&a.missing, n, "--missing")?;
    for (m, g) in mask.iter_mut().zip(&nan_gaps) {
        *m |= *g;
    }
    if !mask.iter().any(|&m| m) {
        return Err(format!(
            "{}: nothing to fill: give the missing frames with --missing A..B (0-based, end exclusive), or mark them as rows of NaN",
            a.input.display()
        ));
    }
    let gaps = Gaps::from_mask(&mask).map_err(|e| format!("{}: {e}", a.input.display()))?;
    let mut builder = Filler::builder()
        .method(method(a.method)?)
        .working_fps(a.working_fps)
        .force(a.force)
        .threads(a.threads);
    if let Some(s) = a.window {
        builder = builder.window(Window::Seconds(s));
    }
    let filler = builder.build().map_err(|e| e.to_string())?;
    let mut bar = Bar::new(gaps.ranges().len() as u64, "fill");
    let filled = filler
        .fill_with(&motion, &gaps, &mut |p: &Progress| bar.observe(p))
        .map_err(|e| format!("{}: {e}", a.input.display()))?;
    bar.finish();
    write_motion(&a.out, &filled.motion)?;
    if let Some(path) = &a.report {
        let json = serde_json::to_string_pretty(&filled.report).map_err(|e| e.to_string())?;
        std::fs::write(path, json).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    eprintln!(
        "filled {} frames in {} gaps of {} in {:.2} s; wrote {}",
        gaps.n_missing(),
        gaps.ranges().len(),
        a.input.display(),
        filled.report.seconds,
        a.out.display()
    );
    Ok(())
}
