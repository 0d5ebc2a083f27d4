//! The command line, as clap types.

use std::ops::Range;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use idrppo::transfer::Pairing;

/// Fill missing frames of motion-capture takes and turn walking into running (IDRPPO).
#[derive(Debug, Parser)]
#[command(name = "idrppo", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fill whole missing frames of a take (observed frames are written back unchanged).
    Fill(FillArgs),
    /// Learn walking -> running from unpaired clips and apply it to a new walk.
    Transfer(TransferArgs),
    /// Print what a file holds: frames, rate, channels, constant channels, gait cycles, gaps.
    Inspect(InspectArgs),
    /// Convert between AMC and BVH (by the output's extension).
    Convert(ConvertArgs),
    /// Joint-position error of a filled take against the truth over some frames, in mm.
    Score(ScoreArgs),
    /// Run the experiments of docs/results.md on the CMU data; write tables and figures.
    Evaluate(EvaluateArgs),
}

/// `idrppo evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Which experiment.
    #[command(subcommand)]
    pub experiment: Experiment,
}

/// The experiments.
#[derive(Debug, Subcommand)]
pub enum Experiment {
    /// Gap filling: every method on the same seeded gaps, per subject and gap length.
    Gapfill(GapfillEvalArgs),
    /// Walking -> running: 8-fold cross-validation on subject 35.
    Transfer(TransferEvalArgs),
}

/// `idrppo evaluate gapfill`.
#[derive(Debug, Args)]
pub struct GapfillEvalArgs {
    /// The CMU folder (laid out as the shared data's data/mocap/cmu); default: the shared data.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Where to write the tables and figures.
    #[arg(long, value_name = "DIR", default_value = "out/gapfill")]
    pub out: PathBuf,
    /// Subjects (35, 07, 16).
    #[arg(long, value_delimiter = ',', default_value = "35,16,07")]
    pub subjects: Vec<String>,
    /// Gap lengths in frames at 30 fps.
    #[arg(long, value_delimiter = ',', default_value = "5,10,15,30,45,60")]
    pub lengths: Vec<usize>,
    /// Gaps per length.
    #[arg(long, default_value_t = 20)]
    pub gaps: usize,
    /// Seed of the gap positions.
    #[arg(long, default_value_t = 2021)]
    pub seed: u64,
    /// Methods (linear, spline, idrnppo, idrppo, improved, auto, landing, improved-takes,
    /// auto-takes: the last two also learn from the subject's other takes).
    #[arg(long, value_delimiter = ',', default_value = "linear,spline,idrnppo,idrppo,improved")]
    pub methods: Vec<String>,
    /// Subject 35's trials.
    #[arg(long, value_delimiter = ',', default_value = "02,05,09,13,03,07")]
    pub takes35: Vec<String>,
    /// Gaps filled at once (0 = one per core); the scores are the same for any number.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
}

/// `idrppo evaluate transfer`.
#[derive(Debug, Args)]
pub struct TransferEvalArgs {
    /// The CMU folder (laid out as the shared data's data/mocap/cmu); default: the shared data.
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Where to write the table and figure.
    #[arg(long, value_name = "DIR", default_value = "out/transfer")]
    pub out: PathBuf,
    /// Frames per resampled gait cycle.
    #[arg(long, default_value_t = 64)]
    pub frames: usize,
    /// Training pairs per fold (default: every pair).
    #[arg(long)]
    pub pairs: Option<usize>,
    /// Methods (oracle, nearest, pca, kernel, idrppo, motion).
    #[arg(long, value_delimiter = ',', default_value = "oracle,nearest,pca,kernel,idrppo,motion")]
    pub methods: Vec<String>,
}

/// How to read an AMC file (ignored for BVH, which carries its own skeleton and rate).
#[derive(Debug, Clone, Args)]
pub struct ReadArgs {
    /// The ASF skeleton, for AMC files.
    #[arg(long, value_name = "S.asf")]
    pub skeleton: Option<PathBuf>,
    /// The frame rate of AMC files (AMC does not store it).
    #[arg(long, value_name = "F", default_value_t = 120.0)]
    pub fps: f64,
}

/// A fill method on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// The crate's improved IDRPPO (`Idrppo::improved()`): the best measured model fill.
    Improved,
    /// The paper's IDRPPO as published (`Idrppo::builder()`).
    Paper,
    /// The paper's ablation without projection (IDRNPPO).
    Ablation,
    /// Per gap, the best of linear, spline, model (plain or with velocity-matched ends)
    /// and a blend of spline and model, measured on simulated gaps of the same length in
    /// the take's observed frames.
    Auto,
    /// Natural cubic spline through the observed frames, per channel.
    Spline,
    /// Linear interpolation between the frames either side, per channel.
    Linear,
}

/// `idrppo fill`.
#[derive(Debug, Args)]
pub struct FillArgs {
    /// The take to fill (.bvh, or .amc with --skeleton).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Missing frames a..b: 0-based, end exclusive, in the input's frames; repeat for
    /// several gaps (e.g. --missing 400..520 --missing 900..960). A..B:JOINT,JOINT names
    /// joints of the skeleton missing over those frames, all their channels (an occluded
    /// limb: --missing 400..520:lhumerus,lradius,lwrist,lhand). NaN entries in the file
    /// are missing too.
    #[arg(long = "missing", value_name = "A..B[:JOINTS]", value_parser = parse_missing)]
    pub missing: Vec<MissingArg>,
    /// Where to write the filled take (.bvh or .amc).
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
    /// How to fill.
    #[arg(long, value_enum, default_value_t = MethodArg::Improved)]
    pub method: MethodArg,
    /// The rate the model works at; the result comes back at the input's rate.
    #[arg(long, value_name = "FPS", default_value_t = 30.0)]
    pub working_fps: f64,
    /// Seconds of observed motion either side of a gap that the model learns from.
    #[arg(long, value_name = "SECONDS")]
    pub window: Option<f64>,
    /// Fit even when a dense fit is larger than the size guard allows.
    #[arg(long)]
    pub force: bool,
    /// Fit the model sparse with M inducing points (the variational sparse GPDM, for long
    /// windows: cost grows as N M^2 instead of N^3); absent = dense. A window with no more
    /// working frames than M is fitted dense, and so is every fit that sees partly
    /// observed frames (channel gaps; a first fit on the complete frames alone follows
    /// --inducing). Model methods only (improved, paper, ablation, auto).
    #[arg(long, value_name = "M")]
    pub inducing: Option<usize>,
    /// Threads for one evaluation of a sparse fit (1 or 2; with --inducing): 2 computes
    /// the mapping's and the dynamics' terms at once, with the same result. Meant for one long
    /// window with a free physical core (it was not faster on a 2-vCPU VM); --threads
    /// already runs windows side by side.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub term_threads: usize,
    /// Windows fitted at once (0 = one per core); the result is the same for any number.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Fit each gap's model from N seeded starts and keep the lowest objective (model
    /// methods; for auto, the real gap's fit only, its simulations keep one start unless
    /// --validation-restarts says otherwise): it
    /// avoids most of the bad optima that fill a long gap at the wrong gait phase, for N
    /// times the fit's cost (3 measured on real walks, `docs/results.md` 1.9).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub restarts: usize,
    /// For auto: fit each simulated gap's model (the validation that chooses among auto's
    /// candidates, and the fallback sd's calibration) from N seeded starts too, the lowest
    /// objective kept, so that with --restarts N the validation measures the method the
    /// real gap gets; about N times the validation's cost. Other methods refuse it; 1 to
    /// 16. On the shared walks (3, with --restarts 3) it helped at 10-15 frames on
    /// subjects 16 and 35 and made 07 at 15 frames worse (`docs/results.md` 1.12).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub validation_restarts: usize,
    /// For auto: the library's `AutoFill::thorough()`, the same as --restarts 3
    /// --validation-restarts 3 (about three times auto's cost). With the session's other
    /// takes (--train-take) where the subject has them, it is the one setting measured to
    /// meet every whole-frame gap target on all three shared subjects (`docs/results.md`
    /// 1.13). Other methods refuse it.
    #[arg(long, conflicts_with_all = ["restarts", "validation_restarts"])]
    pub thorough: bool,
    /// Write a JSON report (per gap: method, window, iterations, objective, seconds; for
    /// a fill by a model method or auto, `uncertainty`: per gap and channel the mean and
    /// largest predictive sd and its frame).
    #[arg(long, value_name = "R.json")]
    pub report: Option<PathBuf>,
    /// Write the predictive standard deviation of every value as CSV (frames x
    /// channels; 0 where observed and, for the model methods, on the root's horizontal
    /// path, whose sd is not estimated), for the model methods (improved, paper,
    /// ablation) and auto (its candidate's error on gaps of the same length simulated in
    /// the take's observed frames, root path included; where the take has no room to
    /// simulate, the model's own sd scaled up by its error on the longest shorter gaps
    /// simulated there, 0 on the root's path, or 0 where such a short gap went to the
    /// spline).
    #[arg(long, value_name = "SD.csv")]
    pub sd: Option<PathBuf>,
    /// Another take of the same performer, skeleton and rate (another recording, every
    /// frame observed) that the model also learns from, for whole missing frames and for
    /// joints missing over frames (A..B:JOINTS) alike; repeat for several. With --method
    /// auto its model candidates learn from it too (the spline and linear do not: they
    /// refuse it). It matters when a long gap or occlusion leaves few complete frames in
    /// the take. Its frames count against the size guard.
    #[arg(long = "train-take", value_name = "FILE")]
    pub train_takes: Vec<PathBuf>,
    /// Skip the held-out check that calibrates --sd of joints missing over frames
    /// (A..B:JOINTS; simulated occlusions of complete frames; whole missing frames always
    /// use the leave-one-out level): faster, but the sd falls back to f's leave-one-out
    /// level, which measured
    /// overconfident on real walks (70-87 % of hidden values in the 95 % band).
    #[arg(long)]
    pub no_sd_check: bool,
    /// How to read AMC.
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `idrppo transfer`.
#[derive(Debug, Args)]
pub struct TransferArgs {
    /// Type I clips to learn from (e.g. walks); repeat for several.
    #[arg(long = "from", value_name = "WALK", required = true)]
    pub from: Vec<PathBuf>,
    /// Type II clips to learn from (e.g. jogs); repeat for several.
    #[arg(long = "to", value_name = "JOG", required = true)]
    pub to: Vec<PathBuf>,
    /// The type I take to turn into type II.
    #[arg(value_name = "INPUT")]
    pub input: PathBuf,
    /// Where to write the result (.bvh or .amc).
    #[arg(long, value_name = "OUT")]
    pub out: PathBuf,
    /// Keep the input's timing instead of the type II cadence.
    #[arg(long)]
    pub keep_timing: bool,
    /// Fit the transfer's GIDRMs sparse with M inducing points (dense when the paired
    /// cycles have no more frames than M); absent = dense.
    #[arg(long, value_name = "M")]
    pub inducing: Option<usize>,
    /// Which (type I cycle, type II cycle) pairs the model learns from: `each-cycle`
    /// (every cycle once: what beat the nearest-frame baseline, with --inducing 100 and
    /// --force), `all` (every pair) or a number of pairs (default 8).
    #[arg(long, value_name = "each-cycle|all|K", value_parser = parse_pairing)]
    pub pairing: Option<Pairing>,
    /// Fit even when the paired cycles have more frames than the size guard allows.
    #[arg(long)]
    pub force: bool,
    /// Write a JSON report.
    #[arg(long, value_name = "R.json")]
    pub report: Option<PathBuf>,
    /// How to read AMC.
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `idrppo inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The file to inspect (.bvh, or .amc with --skeleton).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// How to read AMC.
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `idrppo convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The file to read (.bvh, or .amc with --skeleton).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// The file to write (.bvh or .amc).
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// How to read AMC.
    #[command(flatten)]
    pub read: ReadArgs,
}

/// `idrppo score`.
#[derive(Debug, Args)]
pub struct ScoreArgs {
    /// The true take.
    #[arg(value_name = "TRUTH")]
    pub truth: PathBuf,
    /// The filled take (same skeleton and frames).
    #[arg(value_name = "FILLED")]
    pub filled: PathBuf,
    /// Frames to score a..b (0-based, end exclusive); repeat for several ranges.
    #[arg(long = "frames", value_name = "A..B", value_parser = parse_range, required = true)]
    pub frames: Vec<Range<usize>>,
    /// How to read AMC.
    #[command(flatten)]
    pub read: ReadArgs,
}

/// One `--missing` value: frames, and the joints missing there (none = whole frames).
#[derive(Debug, Clone, PartialEq)]
pub struct MissingArg {
    /// The frames, 0-based, end exclusive.
    pub frames: Range<usize>,
    /// Joint names; empty for whole missing frames.
    pub joints: Vec<String>,
}

/// `each-cycle`, `all` or a positive number of pairs.
pub fn parse_pairing(s: &str) -> Result<Pairing, String> {
    match s {
        "each-cycle" => Ok(Pairing::EachCycle),
        "all" => Ok(Pairing::All),
        k => match k.parse::<usize>() {
            Ok(n) if n > 0 => Ok(Pairing::Count(n)),
            _ => Err(format!("`{k}`: expected each-cycle, all or a number of pairs above 0")),
        },
    }
}

/// `A..B` or `A..B:JOINT,JOINT`.
pub fn parse_missing(s: &str) -> Result<MissingArg, String> {
    let (range, joints) = match s.split_once(':') {
        Some((r, j)) => (r, j.split(',').map(|x| x.trim().to_string()).collect::<Vec<_>>()),
        None => (s, Vec::new()),
    };
    if joints.iter().any(String::is_empty) {
        return Err(format!(
            "'{s}': empty joint name: write A..B:JOINT,JOINT, e.g. 400..520:lhumerus,lradius"
        ));
    }
    Ok(MissingArg { frames: parse_range(range)?, joints })
}

/// Parse `a..b` (0-based, end exclusive).
pub fn parse_range(s: &str) -> Result<Range<usize>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("'{s}' is not a frame range: write A..B, e.g. 400..520"))?;
    let a: usize = a.trim().parse().map_err(|_| format!("'{a}' in '{s}' is not a frame number"))?;
    let b: usize = b.trim().parse().map_err(|_| format!("'{b}' in '{s}' is not a frame number"))?;
    if b <= a {
        return Err(format!("'{s}' is empty: the end (exclusive) must be after the start"));
    }
    Ok(a..b)
}
