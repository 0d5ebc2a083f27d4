//! The walk -> run transfer protocol: cross-validation over folds of (jog, walks)
//! takes, training on (walk cycle, jog cycle) pairs of the other folds, testing on
//! the fold's walk cycles against its jog cycles at the same phase (root-relative
//! joint-position error, mm). A fold that cannot be scored is reported and left out.

use ndarray::{Array2, Array3, ArrayView2, Axis};

use crate::error::{Error, Result};
use crate::eval::metrics::{flight_share, mean_joint_error_root_relative, FootContact};
use crate::fill::ChannelSelection;
use crate::idrppo::Idrppo;
use crate::motion::cycles::{
    cut_cycles, find_contacts, trim_frozen_end, ContactParams, Cycle, Side,
};
use crate::motion::fk::joint_positions_mm;
use crate::motion::prepare::Interp;
use crate::motion::Motion;

mod method;
mod motion_level;
mod report;

pub use method::TransferMethod;

use motion_level::score_motion_level;

/// A take cut into gait cycles (at left-foot contacts, ankle-speed rule).
#[derive(Debug, Clone)]
pub struct CycleTake {
    /// Name (e.g. `35_17`).
    pub name: String,
    /// The take without its frozen end.
    pub motion: Motion,
    /// Its cycles, each resampled to the same number of frames (may be empty).
    pub cycles: Vec<Cycle>,
}

/// Cut `motion` into cycles of `frames_per_cycle` frames: frozen end trimmed,
/// left-foot contacts found, cycles cut and resampled (cubic). A take too short for
/// two contacts gets no cycle (not an error).
///
/// # Errors
/// As [`find_contacts`] and [`cut_cycles`].
pub fn cut_take(name: &str, motion: &Motion, frames_per_cycle: usize) -> Result<CycleTake> {
    let keep = trim_frozen_end(motion.data(), 1e-9)?;
    let motion = motion.frames(0, keep)?;
    let contacts = find_contacts(&motion, Side::Left, &ContactParams::default())?;
    let cycles = cut_cycles(&motion, &contacts, frames_per_cycle, Interp::Cubic)?;
    Ok(CycleTake { name: name.to_string(), motion, cycles })
}

/// One fold: a jog take and the walk takes tested against it.
#[derive(Debug, Clone)]
pub struct TransferFold {
    /// The jog (type II).
    pub jog: CycleTake,
    /// The walks (type I).
    pub walks: Vec<CycleTake>,
}

/// Options of the transfer protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferOptions {
    /// The methods, in table order (the win counts need `NearestFrame` and `KernelRidge`).
    pub methods: Vec<TransferMethod>,
    /// Training pairs per fold: `None` every pair, `Some(k)` every `len / k`-th pair.
    pub pairs_per_fold: Option<usize>,
    /// Foot joints for the flight share of predicted cycles (each foot its own floor).
    pub feet: Vec<String>,
    /// The IDRPPO configuration of [`TransferMethod::Idrppo`] and [`TransferMethod::Motion`]
    /// (default: the paper's, `Idrppo::default()`, as `Idrppo::builder().build()`).
    pub config: Idrppo,
    /// Inducing points of every GIDRM of the sparse per-fold transfers (default 100).
    pub inducing: usize,
    /// The folds scored (indices; `None` every fold, the default). Each still trains on
    /// every other fold: for a quick look, never for a reported table.
    pub test_folds: Option<Vec<usize>>,
}

impl Default for TransferOptions {
    /// Every method, every pair, flight on `ltoes` and `rtoes`, the paper's IDRPPO.
    fn default() -> Self {
        Self {
            methods: TransferMethod::ALL.to_vec(),
            pairs_per_fold: None,
            feet: vec!["ltoes".into(), "rtoes".into()],
            config: Idrppo::default(),
            inducing: 100,
            test_folds: None,
        }
    }
}

/// The score of one method trained on one pair and tested on one fold.
#[derive(Debug, Clone, PartialEq)]
pub struct PairScore {
    /// Fold index.
    pub fold: usize,
    /// Pair index among the fold's training pairs.
    pub pair: usize,
    /// The method.
    pub method: TransferMethod,
    /// Mean root-relative error over (test walk cycle, true jog cycle) combinations (mm).
    pub error_mm: f64,
    /// Flight share of each predicted cycle.
    pub flight: Vec<f64>,
    /// Fit time (s).
    pub seconds: f64,
    /// Per-fold methods: what the error is made of (`None` for per-pair methods).
    pub diagnosis: Option<Diagnosis>,
}

/// Where a per-fold method's error is: per joint, how much a phase shift would remove,
/// and each predicted cycle's length and flight (to tell a cutting error from the poses).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Diagnosis {
    /// Mean root-relative error of each joint (mm), over the predicted cycles and true
    /// jog cycles, in the skeleton's joint order.
    pub joint_mm: Vec<f64>,
    /// Joint names, in the same order.
    pub joints: Vec<String>,
    /// The mean error with each predicted cycle circularly shifted to its best phase
    /// against each true cycle (mm): what is left when the phase is right.
    pub best_shift_mm: f64,
    /// The mean best shift (frames of the resampled cycle, |shift| <= half a cycle;
    /// positive: the prediction is late, its frame t + shift matches the truth's t).
    pub mean_shift: f64,
    /// Length of each predicted cycle before resampling (frames of the output).
    pub cycle_frames: Vec<f64>,
    /// Length of each true test jog cycle before resampling (frames).
    pub truth_frames: Vec<f64>,
}

/// A fold that could not be scored, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedFold {
    /// Fold index.
    pub fold: usize,
    /// The reason.
    pub reason: String,
}

/// Everything the transfer protocol measured.
#[derive(Debug, Clone, Default)]
pub struct TransferReport {
    /// Fold names (their jogs).
    pub folds: Vec<String>,
    /// The methods, in table order.
    pub methods: Vec<TransferMethod>,
    /// Scores of the scored folds.
    pub scores: Vec<PairScore>,
    /// Folds left out.
    pub skipped: Vec<SkippedFold>,
    /// Fits or predictions that failed (fold, pair, method, message), left out.
    pub failures: Vec<(usize, usize, TransferMethod, String)>,
    /// Flight share of every true test jog cycle.
    pub truth_flight: Vec<f64>,
}

/// Why fold `fi` cannot be scored, if it cannot.
fn unscorable(folds: &[TransferFold], fi: usize) -> Option<String> {
    let f = &folds[fi];
    if f.jog.cycles.is_empty() {
        return Some(format!(
            "jog {} yields no gait cycle ({} frames)",
            f.jog.name,
            f.jog.motion.n_frames()
        ));
    }
    if f.walks.iter().all(|w| w.cycles.is_empty()) {
        return Some("its walks yield no gait cycle".into());
    }
    None
}

/// The training pairs for fold `fi`: (walk cycle, jog cycle, jog take) of every other fold.
fn training_pairs(folds: &[TransferFold], fi: usize) -> Vec<(&Cycle, &Cycle, &CycleTake)> {
    let mut out = Vec::new();
    for (_, f) in folds.iter().enumerate().filter(|(fj, _)| *fj != fi) {
        for jc in &f.jog.cycles {
            for w in &f.walks {
                out.extend(w.cycles.iter().map(|wc| (wc, jc, &f.jog)));
            }
        }
    }
    out
}

fn subsample(n: usize, k: Option<usize>) -> Vec<usize> {
    match k {
        None => (0..n).collect(),
        Some(k) => (0..n).step_by((n / k.max(1)).max(1)).take(k).collect(),
    }
}

/// Run the cross-validation. Folds whose jog or walks yield no cycle, or with no
/// training pair, are listed in [`TransferReport::skipped`] and never scored;
/// `progress` sees every score.
///
/// # Errors
/// As cycle conversion and forward kinematics; [`Error::InvalidParameter`] when a
/// foot joint of the options is not in the skeleton.
pub fn cross_validate(
    folds: &[TransferFold],
    options: &TransferOptions,
    progress: &mut dyn FnMut(&PairScore),
) -> Result<TransferReport> {
    let mut report = TransferReport {
        folds: folds.iter().map(|f| f.jog.name.clone()).collect(),
        methods: options.methods.clone(),
        ..TransferReport::default()
    };
    let scored = |fi: &usize| options.test_folds.as_ref().is_none_or(|f| f.contains(fi));
    for fi in (0..folds.len()).filter(scored) {
        if let Some(reason) = unscorable(folds, fi) {
            report.skipped.push(SkippedFold { fold: fi, reason });
            continue;
        }
        let pairs = training_pairs(folds, fi);
        if pairs.is_empty() {
            let reason = "no other fold yields a (walk cycle, jog cycle) pair".to_string();
            report.skipped.push(SkippedFold { fold: fi, reason });
            continue;
        }
        score_fold(folds, fi, &pairs, options, &mut report, progress)?;
        let mut learned = Vec::new();
        for &method in options.methods.iter().filter(|m| m.is_motion_level()) {
            match score_motion_level(folds, fi, method, options, &mut learned) {
                Ok(score) => {
                    progress(&score);
                    report.scores.push(score);
                }
                Err(e) => report.failures.push((fi, 0, method, e.to_string())),
            }
        }
    }
    Ok(report)
}

/// Joint positions (mm) of every cycle of a take.
pub(super) fn cycle_joints(take: &CycleTake) -> Result<Vec<Array3<f64>>> {
    take.cycles.iter().map(|c| joint_positions_mm(&c.to_motion(&take.motion)?)).collect()
}

fn score_fold(
    folds: &[TransferFold],
    fi: usize,
    pairs: &[(&Cycle, &Cycle, &CycleTake)],
    options: &TransferOptions,
    report: &mut TransferReport,
    progress: &mut dyn FnMut(&PairScore),
) -> Result<()> {
    let fold = &folds[fi];
    let jog_take = pairs[0].2;
    let train_walk = folds.iter().enumerate().find_map(|(fj, f)| {
        (fj != fi).then(|| f.walks.iter().find(|w| !w.cycles.is_empty())).flatten()
    });
    let Some(train_walk) = train_walk else { return Ok(()) };
    let walk_ch = ChannelSelection::moving(&train_walk.motion, 1e-6)?
        .without_root_translation(&train_walk.motion);
    let jog_ch = ChannelSelection::moving(&jog_take.motion, 1e-6)?
        .without_root_translation(&jog_take.motion);
    let feet = foot_indices(&fold.jog.motion, &options.feet)?;
    let fc = FootContact { floor_per_foot: true, ..FootContact::default() };
    let truths = cycle_joints(&fold.jog)?;
    for t in &truths {
        report.truth_flight.push(flight_share(t.view(), &feet, &fc)?);
    }
    let tests: Vec<Array2<f64>> = fold
        .walks
        .iter()
        .flat_map(|w| w.cycles.iter().map(|c| c.data.select(Axis(1), walk_ch.kept())))
        .collect();
    for pi in subsample(pairs.len(), options.pairs_per_fold) {
        let (wc, jc, jt) = pairs[pi];
        let template = jc.to_motion(&jt.motion)?;
        let w = wc.data.select(Axis(1), walk_ch.kept());
        let j = jog_ch.select(&template)?;
        let mut fitted = None;
        for &method in options.methods.iter().filter(|m| !m.is_motion_level()) {
            let fit = method.fit(w.view(), j.view(), &options.config, &mut fitted);
            let outcome = fit.and_then(|(map, seconds)| {
                let mut errs = Vec::new();
                let mut flight = Vec::new();
                for x in &tests {
                    let pred = in_layout(&jog_ch, map(x.view())?.view(), &template)?;
                    let pj = joint_positions_mm(&pred)?;
                    flight.push(flight_share(pj.view(), &feet, &fc)?);
                    for t in &truths {
                        errs.push(mean_joint_error_root_relative(pj.view(), t.view(), 0, None)?);
                    }
                }
                let error_mm = errs.iter().sum::<f64>() / errs.len().max(1) as f64;
                Ok(PairScore {
                    fold: fi,
                    pair: pi,
                    method,
                    error_mm,
                    flight,
                    seconds,
                    diagnosis: None,
                })
            });
            match outcome {
                Ok(score) => {
                    progress(&score);
                    report.scores.push(score);
                }
                Err(e) => report.failures.push((fi, pi, method, e.to_string())),
            }
        }
    }
    Ok(())
}

/// A motion in `template`'s layout and frame rate whose `channels` hold `poses` (frames x
/// the kept channels) and whose other channels hold the template's first frame: its
/// constant channels and a fixed root position (the root's horizontal translation is not
/// modelled; root-relative errors and flight, which read heights, do not depend on it).
fn in_layout(
    channels: &ChannelSelection,
    poses: ArrayView2<'_, f64>,
    template: &Motion,
) -> Result<Motion> {
    let cols = channels.columns_in(template)?;
    if poses.ncols() != cols.len() {
        return Err(Error::Shape {
            what: "mapped poses",
            expected: format!("{} channels", cols.len()),
            got: format!("{}x{}", poses.nrows(), poses.ncols()),
        });
    }
    let first = template.data().row(0).to_owned();
    let mut data = Array2::from_shape_fn((poses.nrows(), first.len()), |(_, c)| first[c]);
    for (k, &c) in cols.iter().enumerate() {
        data.column_mut(c).assign(&poses.column(k));
    }
    template.with_data(data)
}

pub(super) fn foot_indices(motion: &Motion, feet: &[String]) -> Result<Vec<usize>> {
    let skel =
        motion.skeleton().ok_or(Error::NotAvailable("transfer needs motions with a skeleton"))?;
    feet.iter()
        .map(|f| {
            skel.joint_index(f).ok_or(Error::InvalidParameter {
                name: "feet",
                value: f.clone(),
                reason: "no such joint in the skeleton",
            })
        })
        .collect()
}
