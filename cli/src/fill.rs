//! `idrppo fill`: read a take, fill its gaps with the library's [`Filler`], write it.

use std::ops::Range;
use std::path::Path;

use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, Gaps, Window};
use idrppo::gidrm::Approximation;
use idrppo::idrppo::GapPlacement;
use idrppo::motion::Motion;
use idrppo::observer::Progress;
use idrppo::Idrppo;
use ndarray::Array2;

use crate::args::{FillArgs, MethodArg};
use crate::files::{read_motion, read_motion_with_gaps, write_motion};
use crate::progress::Bar;

/// The fits' starts of the command line: `--restarts`, `--validation-restarts`, or
/// `--thorough` (auto only: `AutoFill::thorough()`; clap keeps it apart from the other
/// two).
#[derive(Debug, Clone, Copy)]
pub struct Starts {
    /// Each gap's (for auto: the real gap's) fit.
    pub restarts: usize,
    /// Auto's simulated gaps' fits.
    pub validation: usize,
    /// `AutoFill::thorough()`'s starts instead of the two above.
    pub thorough: bool,
}

/// The library's fill method for a command-line method, its model fitted sparse with
/// `inducing` points when given (model methods only), one sparse evaluation on
/// `term_threads` threads, its fits from `starts`.
pub fn method(
    m: MethodArg,
    inducing: Option<usize>,
    term_threads: usize,
    starts: Starts,
) -> Result<FillMethod, String> {
    let Starts { restarts, validation: validation_restarts, thorough } = starts;
    if thorough && !matches!(m, MethodArg::Auto) {
        return Err("--thorough: it sets auto's starts; drop it, or use --method auto".to_string());
    }
    if validation_restarts != 1 && !matches!(m, MethodArg::Auto) {
        return Err("--validation-restarts: only auto simulates gaps to validate its choice; \
                    drop it, or use --method auto"
            .to_string());
    }
    if restarts != 1 && matches!(m, MethodArg::Spline | MethodArg::Linear) {
        return Err("--restarts: only the model methods (improved, paper, ablation, auto) fit \
                    a model; drop it for --method spline or linear"
            .to_string());
    }
    if term_threads != 1 && inducing.is_none() {
        return Err("--term-threads: only a sparse fit (--inducing M) runs its terms on two \
                    threads; add --inducing or drop --term-threads"
            .to_string());
    }
    let approximation = match inducing {
        Some(m) => Approximation::Sparse { inducing: m },
        None => Approximation::Dense,
    };
    let sparse = |c: Idrppo| {
        let c = c.with_approximation(approximation)?;
        c.with_term_threads(term_threads)
    };
    let model = |b: idrppo::idrppo::IdrppoBuilder| {
        b.restarts(restarts).build().and_then(sparse).map(FillMethod::Model)
    };
    match m {
        MethodArg::Improved => model(Idrppo::improved()),
        MethodArg::Paper => model(Idrppo::builder()),
        MethodArg::Ablation => model(Idrppo::builder().gap_placement(GapPlacement::None)),
        MethodArg::Auto => AutoFill::default_model()
            .and_then(sparse)
            .and_then(|c| {
                let b = if thorough {
                    AutoFill::thorough()
                } else {
                    AutoFill::builder()
                        .final_restarts(restarts)
                        .validation_restarts(validation_restarts)
                };
                b.model(c).build()
            })
            .map(FillMethod::Auto),
        MethodArg::Spline | MethodArg::Linear if inducing.is_some() => {
            return Err("--inducing: only the model methods (improved, paper, ablation, auto) \
                        fit a model; drop it for --method spline or linear"
                .to_string())
        }
        MethodArg::Spline => Ok(FillMethod::Spline),
        MethodArg::Linear => Ok(FillMethod::Linear),
    }
    .map_err(|e| match e.to_string() {
        s if s.contains("term_threads") => format!("--term-threads: {s}"),
        s if s.contains("validation_restarts") => format!("--validation-restarts: {s}"),
        s if s.contains("restarts") => format!("--restarts: {s}"),
        s if inducing.is_some() => format!("--inducing: {s}"),
        s => s,
    })
}

/// The `--train-take` files, read like the input (same AMC options).
fn read_training_takes(a: &FillArgs) -> Result<Vec<Motion>, String> {
    a.train_takes
        .iter()
        .map(|p| read_motion(p, &a.read).map_err(|e| format!("--train-take {}: {e}", p.display())))
        .collect()
}

/// When an error names a training take by its index, which `--train-take` file that is.
fn take_files(a: &FillArgs, message: &str) -> String {
    if a.train_takes.is_empty() || !message.contains("take") {
        return String::new();
    }
    let files: Vec<String> = a
        .train_takes
        .iter()
        .enumerate()
        .map(|(i, p)| format!("take {i} = {}", p.display()))
        .collect();
    format!(" (--train-take files in order: {})", files.join(", "))
}

/// Run `idrppo fill`.
pub fn run(a: FillArgs) -> Result<(), String> {
    let (motion, nan_entries) = read_motion_with_gaps(&a.input, &a.read)?;
    let gaps =
        gaps_of(&a, &motion, nan_entries).map_err(|e| format!("{}: {e}", a.input.display()))?;
    let starts =
        Starts { restarts: a.restarts, validation: a.validation_restarts, thorough: a.thorough };
    let mut builder = Filler::builder()
        .method(method(a.method, a.inducing, a.term_threads, starts)?)
        .working_fps(a.working_fps)
        .force(a.force)
        .threads(a.threads)
        .sd_check(!a.no_sd_check)
        .training_takes(read_training_takes(&a)?);
    if let Some(s) = a.window {
        builder = builder.window(Window::Seconds(s));
    }
    let filler = builder.build().map_err(|e| e.to_string())?;
    if !a.train_takes.is_empty() && matches!(a.method, MethodArg::Spline | MethodArg::Linear) {
        return Err("--train-take: only the model methods (improved, paper, ablation, auto) \
                    learn from other takes; drop --train-take or choose one of them"
            .to_string());
    }
    if a.sd.is_some() && matches!(a.method, MethodArg::Spline | MethodArg::Linear) {
        return Err("--sd: only the model methods (improved, paper, ablation) and auto carry a \
                    standard deviation; drop --sd or choose one of them"
            .to_string());
    }
    let mut bar = Bar::new(gaps.ranges().len() as u64, "fill");
    let filled = filler
        .fill_with(&motion, &gaps, &mut |p: &Progress| bar.observe(p))
        .map_err(|e| format!("{}: {e}{}", a.input.display(), take_files(&a, &e.to_string())))?;
    bar.finish();
    write_motion(&a.out, &filled.motion)?;
    if let Some(path) = &a.sd {
        let sd = filled.sd.as_ref().ok_or_else(|| {
            "--sd: this fill carries no standard deviation (only model and auto fills do)"
                .to_string()
        })?;
        write_sd(path, &motion, sd)?;
    }
    if let Some(path) = &a.report {
        write_report(path, &filled)?;
    }
    eprintln!(
        "filled {} whole frames in {} gaps and {} channel gaps of {} in {:.2} s; wrote {}",
        gaps.n_missing(),
        gaps.ranges().len(),
        gaps.channel_gaps().len(),
        a.input.display(),
        filled.report.seconds,
        a.out.display()
    );
    Ok(())
}

/// The gaps: the whole-frame and joint `--missing` values and the NaN entries of the file.
fn gaps_of(a: &FillArgs, motion: &Motion, mut entries: Array2<bool>) -> Result<Gaps, String> {
    let n = motion.n_frames();
    let whole: Vec<Range<usize>> =
        a.missing.iter().filter(|m| m.joints.is_empty()).map(|m| m.frames.clone()).collect();
    let rows = crate::commands::frame_mask(&whole, n, "--missing")?;
    for (t, &m) in rows.iter().enumerate() {
        if m {
            entries.row_mut(t).fill(true);
        }
    }
    let mut gaps = Gaps::from_entry_mask(entries.view()).map_err(|e| e.to_string())?;
    for m in a.missing.iter().filter(|m| !m.joints.is_empty()) {
        crate::commands::frame_mask(std::slice::from_ref(&m.frames), n, "--missing")?;
        let joints: Vec<&str> = m.joints.iter().map(String::as_str).collect();
        gaps = gaps.with_joints(m.frames.clone(), &joints, motion).map_err(|e| e.to_string())?;
    }
    if gaps.is_empty() && !gaps.has_channel_gaps() {
        return Err("nothing to fill: give the missing frames with --missing A..B (0-based, end exclusive) or A..B:JOINT,JOINT, or mark them as NaN".into());
    }
    Ok(gaps)
}

/// Write the JSON report: the library's [`FillReport`](idrppo::fill::FillReport) and,
/// for a fill with an sd, `uncertainty`: per gap and per filled channel the mean and the
/// largest sd and where it is ([`idrppo::fill::ChannelSd`]), the summary someone
/// cleaning capture scans for the stretch to check first (every entry is in `--sd`).
fn write_report(path: &Path, filled: &Filled) -> Result<(), String> {
    let mut json = serde_json::to_value(&filled.report).map_err(|e| e.to_string())?;
    if let (Some(summary), Some(object)) = (filled.sd_summary(), json.as_object_mut()) {
        let value = serde_json::to_value(summary).map_err(|e| e.to_string())?;
        object.insert("uncertainty".to_string(), value);
    }
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Write the standard deviations as CSV: a header of channel names, one row per frame.
fn write_sd(path: &Path, motion: &Motion, sd: &Array2<f64>) -> Result<(), String> {
    let mut text = motion.channel_names().join(",");
    text.push('\n');
    for row in sd.rows() {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}
