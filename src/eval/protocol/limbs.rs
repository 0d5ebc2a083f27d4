//! The limb-occlusion protocol (issue 10): one limb at a time (every channel of the
//! joints below a shoulder or a hip) missing over a seeded frame range, filled by the
//! model from the observed channels and by the baselines (PCA intercorrelation, spline,
//! linear); error in mm over the occluded joints' positions (absolute and
//! root-relative) on the occluded frames, and the calibration of the model's
//! predictive standard deviation.

use std::ops::Range;
use std::time::Instant;

use ndarray::{s, Array3, Axis};

use crate::error::{Error, Result};
use crate::eval::metrics::{
    band_counts, per_frame_joint_error, root_relative, summarize, ErrorSummary,
};
use crate::eval::pca_intercorrelation::PcaIntercorrelation;
use crate::eval::protocol::fillers::session_takes;
use crate::eval::protocol::gapfill::Take;
use crate::eval::protocol::gaps::{occlusion_plan, Pool};
use crate::eval::table::Table;
use crate::fill::{FillMethod, Filler, Gaps};
use crate::motion::fk::joint_positions_mm;
use crate::motion::Motion;
use crate::Idrppo;

/// A limb: the joints below a shoulder or a hip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limb {
    /// Below the left shoulder (`lhumerus` and its descendants).
    LeftArm,
    /// Below the right shoulder.
    RightArm,
    /// Below the left hip (`lfemur` and its descendants).
    LeftLeg,
    /// Below the right hip.
    RightLeg,
}

impl Limb {
    /// The four limbs, in the order the protocol cycles through them.
    pub const ALL: [Limb; 4] = [Limb::LeftArm, Limb::RightArm, Limb::LeftLeg, Limb::RightLeg];

    /// The joint the limb hangs from.
    pub fn top_joint(self) -> &'static str {
        match self {
            Limb::LeftArm => "lhumerus",
            Limb::RightArm => "rhumerus",
            Limb::LeftLeg => "lfemur",
            Limb::RightLeg => "rfemur",
        }
    }

    /// Names of the limb's joints in `motion`'s skeleton (the top joint and every
    /// descendant). Errors: [`Error::NotAvailable`] without a skeleton,
    /// [`Error::InvalidMask`] when the skeleton has no such joint.
    pub fn joints(self, motion: &Motion) -> Result<Vec<String>> {
        let sk = motion
            .skeleton()
            .ok_or(Error::NotAvailable("limb occlusion needs a motion with a skeleton"))?;
        let top = sk.joint_index(self.top_joint()).ok_or_else(|| {
            Error::InvalidMask(format!(
                "skeleton '{}' has no joint '{}'",
                sk.name(),
                self.top_joint()
            ))
        })?;
        let mut out = vec![top];
        let mut k = 0;
        while k < out.len() {
            out.extend(sk.children(out[k]));
            k += 1;
        }
        Ok(out.into_iter().map(|j| sk.joints()[j].name.clone()).collect())
    }
}

/// Options of the limb-occlusion protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbOptions {
    /// Occlusion lengths in frames.
    pub lengths: Vec<usize>,
    /// Occlusions per length (cycling through the limbs and the takes).
    pub gaps_per_length: usize,
    /// Seed of the positions.
    pub seed: u64,
    /// Observed frames kept at each end of the take.
    pub margin: usize,
    /// The model that fills (the crate's improved IDRPPO by default).
    pub model: Idrppo,
    /// The PCA intercorrelation baseline's settings.
    pub pca: PcaIntercorrelation,
    /// Whether the model's fill runs its sd's held-out check
    /// ([`crate::fill::FillerBuilder::sd_check`]; default true).
    pub sd_check: bool,
    /// Most frames of the other takes that `model + session takes` learns from besides
    /// the occluded take (whole takes, in the order after the occluded one, while their
    /// frames add up to at most this; default 120: one other walk of subjects 35 and 07).
    pub session_frames: usize,
}

impl Default for LimbOptions {
    /// Lengths 15/30/60/120, 20 occlusions each, seed 2021, margin 4, improved IDRPPO,
    /// PCA with its defaults, the sd check on, up to 120 frames of other takes.
    fn default() -> Self {
        Self {
            lengths: vec![15, 30, 60, 120],
            gaps_per_length: 20,
            seed: 2021,
            margin: 4,
            model: Idrppo::improved().build().unwrap_or_default(),
            pca: PcaIntercorrelation::default(),
            sd_check: true,
            session_frames: 120,
        }
    }
}

/// The methods compared, in table order: `model` learns from the occluded take's own
/// window, `model + session takes` also from other takes of the same subject and
/// session ([`crate::fill::FillerBuilder::training_takes`], [`LimbOptions::session_frames`];
/// with no other take it is the same fill as `model`, which is not run twice).
pub const LIMB_METHODS: [&str; 5] =
    ["model", "model + session takes", "PCA intercorrelation", "spline", "linear"];

/// One occlusion's scores.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbScore {
    /// Take name.
    pub take: String,
    /// The limb.
    pub limb: Limb,
    /// The occluded frames.
    pub frames: Range<usize>,
    /// Per method ([`LIMB_METHODS`]): mean error (mm) over the occluded joints and
    /// frames, absolute.
    pub absolute: Vec<f64>,
    /// The same, root-relative.
    pub root_relative: Vec<f64>,
    /// Seconds per method.
    pub seconds: Vec<f64>,
    /// Model entries filled, and those within 1 and 1.96 sd of the truth.
    pub calibration: [usize; 3],
    /// The same for `model + session takes`.
    pub session_calibration: [usize; 3],
    /// Frames of other takes `model + session takes` learned from (0: none, the same
    /// fill as `model`).
    pub session_frames: usize,
}

/// Every occlusion of the protocol.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LimbReport {
    /// Per length, its scores.
    pub scores: Vec<(usize, Vec<LimbScore>)>,
}

/// Run the protocol on `takes`: occlusion k of each length is limb `k % 4` of take
/// `k % takes.len()` at a seeded start. An occlusion that does not fit its take (with
/// the margin) is left out.
/// Nothing of the occluded entries reaches a method: `model + session takes` learns
/// from other takes (other recordings), never from the occluded one's hidden values.
///
/// # Errors
/// [`Error::Empty`] without takes; the errors of the fills and forward kinematics.
pub fn run_limb_occlusion(takes: &[Take], options: &LimbOptions) -> Result<LimbReport> {
    run_limb_occlusion_with_long_takes(takes, &[], options)
}

/// As [`run_limb_occlusion`], with `long` takes occluded only at the lengths that no
/// take of `takes` fits with [`LimbOptions::margin`] (subject 35's 125-frame 35_29 for
/// 120-frame occlusions: the protocol's walks have at most 114 frames): occlusion k of
/// such a length is limb `k % 4` of long take `k % long.len()`, keeping
/// [`super::LONG_TAKE_MARGIN`] observed frames at its start (at least one more at its
/// end), and its `model + session takes` learns from `takes` (from take
/// `k % takes.len()` on, within [`LimbOptions::session_frames`]). A long take's draw
/// that repeats one already drawn (same limb and frames: the same fill) is left out, so
/// its `n` counts distinct occlusions (a 120-frame occlusion of a 125-frame take has 3
/// starts per limb). Every other length's occlusions are exactly those of
/// [`run_limb_occlusion`] on `takes` (the same seeded draws), so its rows stay
/// comparable.
///
/// # Errors
/// As [`run_limb_occlusion`].
pub fn run_limb_occlusion_with_long_takes(
    takes: &[Take],
    long: &[Take],
    options: &LimbOptions,
) -> Result<LimbReport> {
    if takes.is_empty() {
        return Err(Error::Empty { what: "limb-occlusion takes" });
    }
    let frames = |t: &[Take]| t.iter().map(|t| t.motion.n_frames()).collect::<Vec<_>>();
    let mut report = LimbReport::default();
    for (len, planned) in occlusion_plan(&frames(takes), &frames(long), options) {
        let mut scores = Vec::new();
        for p in planned {
            let (take, first) = match p.pool {
                Pool::Takes => (&takes[p.take], p.take + 1),
                Pool::Long => (&long[p.take], p.k),
            };
            let others = session_takes(takes, take, first, options.session_frames);
            scores.push(score_occlusion(take, &others, p.limb, p.frames, options)?);
        }
        report.scores.push((len, scores));
    }
    Ok(report)
}

/// Fill one occlusion by every method and score it (`others`: the takes `model +
/// session takes` learns from besides the occluded one).
fn score_occlusion(
    take: &Take,
    others: &[Motion],
    limb: Limb,
    frames: Range<usize>,
    options: &LimbOptions,
) -> Result<LimbScore> {
    let truth = &take.motion;
    let (names, gaps, mask, input) = occlude(truth, limb, frames.clone())?;
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let sk = truth.skeleton().ok_or(Error::NotAvailable("limb occlusion needs a skeleton"))?;
    let joints: Vec<usize> = refs.iter().filter_map(|j| sk.joint_index(j)).collect();
    let truth_pos = joint_positions_mm(truth)?;
    let mut score = LimbScore {
        take: take.name.clone(),
        limb,
        frames: frames.clone(),
        absolute: Vec::new(),
        root_relative: Vec::new(),
        seconds: Vec::new(),
        calibration: [0; 3],
        session_calibration: [0; 3],
        session_frames: others.iter().map(Motion::n_frames).sum(),
    };
    let mut model_fill: Option<(Motion, f64)> = None;
    for method in LIMB_METHODS {
        let clock = Instant::now();
        let seconds = || clock.elapsed().as_secs_f64();
        let (filled, secs) = match method {
            "model" => {
                let (out, c) = model_fill_of(options, &input, &gaps, (truth, &mask), &[])?;
                score.calibration = c;
                let secs = seconds();
                model_fill = Some((out.clone(), secs));
                (out, secs)
            }
            "model + session takes" => match (others.is_empty(), &model_fill) {
                // no other take: the same fill as `model`
                (true, Some(fill)) => {
                    score.session_calibration = score.calibration;
                    fill.clone()
                }
                _ => {
                    let (out, c) = model_fill_of(options, &input, &gaps, (truth, &mask), others)?;
                    score.session_calibration = c;
                    (out, seconds())
                }
            },
            "PCA intercorrelation" => (pca_fill(&options.pca, &input, &mask)?, seconds()),
            "spline" => {
                let out =
                    Filler::builder().method(FillMethod::Spline).build()?.fill(&input, &gaps)?;
                (out.motion, seconds())
            }
            _ => {
                let out =
                    Filler::builder().method(FillMethod::Linear).build()?.fill(&input, &gaps)?;
                (out.motion, seconds())
            }
        };
        score.seconds.push(secs);
        let pos = joint_positions_mm(&filled)?;
        let (a, r) = limb_errors(&pos, &truth_pos, &joints, &frames)?;
        score.absolute.push(a);
        score.root_relative.push(r);
    }
    Ok(score)
}

/// The model's fill of `gaps` in `input`, learning also from `others` (training takes),
/// and its calibration against `truth` on the hidden entries `mask`.
fn model_fill_of(
    options: &LimbOptions,
    input: &Motion,
    gaps: &Gaps,
    (truth, mask): (&Motion, &ndarray::Array2<bool>),
    others: &[Motion],
) -> Result<(Motion, [usize; 3])> {
    let filler = Filler::builder()
        .method(FillMethod::Model(options.model.clone()))
        .sd_check(options.sd_check)
        .training_takes(others.to_vec())
        .build()?;
    let out = filler.fill(input, gaps)?;
    let c = out.sd.as_ref().map_or([0; 3], |sd| band_counts(&out.motion, truth, mask, sd));
    Ok((out.motion, c))
}

/// PCA intercorrelation on `input` as the fills see it: missing entries hold the frame
/// before, angles unwrapped.
fn pca_fill(
    pca: &PcaIntercorrelation,
    input: &Motion,
    mask: &ndarray::Array2<bool>,
) -> Result<Motion> {
    let data = crate::fill::held_and_unwrapped(input, mask)?;
    input.with_data(pca.fill(data.view(), mask.view())?)
}

/// Mean error (mm) of `joints` over `frames`, absolute and root-relative (joint 0).
fn limb_errors(
    pred: &Array3<f64>,
    truth: &Array3<f64>,
    joints: &[usize],
    frames: &Range<usize>,
) -> Result<(f64, f64)> {
    let pick = |a: &Array3<f64>| a.slice(s![frames.clone(), .., ..]).select(Axis(1), joints);
    let abs = per_frame_joint_error(pick(pred).view(), pick(truth).view())?;
    let (rp, rt) = (root_relative(pred.view(), 0)?, root_relative(truth.view(), 0)?);
    let rel = per_frame_joint_error(pick(&rp).view(), pick(&rt).view())?;
    Ok((abs.mean().unwrap_or(0.0), rel.mean().unwrap_or(0.0)))
}

/// The occlusion of `limb` over `frames` of `truth`: the limb's joint names, the gaps,
/// their entry mask and the input the methods see (the occluded entries hold nonsense:
/// nothing of the truth reaches a method).
fn occlude(
    truth: &Motion,
    limb: Limb,
    frames: Range<usize>,
) -> Result<(Vec<String>, Gaps, ndarray::Array2<bool>, Motion)> {
    let names = limb.joints(truth)?;
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let gaps = Gaps::new(truth.n_frames(), &[])?.with_joints(frames, &refs, truth)?;
    let mask = gaps.entry_mask(truth.n_channels())?;
    let mut hidden = truth.data().to_owned();
    hidden.zip_mut_with(&mask, |v, &m| {
        if m {
            *v = 1.0e3;
        }
    });
    let input = truth.with_data(hidden)?;
    Ok((names, gaps, mask, input))
}

impl LimbReport {
    /// Per length and method: mean and median error (absolute and root-relative) and
    /// seconds per occlusion; the model's band coverage.
    pub fn table(&self) -> Result<Table> {
        let mut t = Table::new(
            [
                "frames",
                "method",
                "n",
                "mean mm",
                "median mm",
                "mean rr mm",
                "median rr mm",
                "s/gap",
                "in 68 % band",
                "in 95 % band",
            ]
            .map(String::from)
            .to_vec(),
        );
        for (len, scores) in &self.scores {
            if scores.is_empty() {
                continue;
            }
            for (m, name) in LIMB_METHODS.iter().enumerate() {
                let abs: ErrorSummary =
                    summarize(&scores.iter().map(|s| s.absolute[m]).collect::<Vec<_>>())?;
                let rel =
                    summarize(&scores.iter().map(|s| s.root_relative[m]).collect::<Vec<_>>())?;
                let secs = scores.iter().map(|s| s.seconds[m]).sum::<f64>() / scores.len() as f64;
                let band = |i: usize| {
                    let of = |s: &LimbScore| match m {
                        0 => s.calibration,
                        1 => s.session_calibration,
                        _ => [0; 3],
                    };
                    let total: usize = scores.iter().map(|s| of(s)[0]).sum();
                    let inside: usize = scores.iter().map(|s| of(s)[i]).sum();
                    match total {
                        0 => "-".to_string(),
                        _ => format!("{:.1} %", 100.0 * inside as f64 / total as f64),
                    }
                };
                t.push(vec![
                    len.to_string(),
                    name.to_string(),
                    abs.n.to_string(),
                    format!("{:.1}", abs.mean),
                    format!("{:.1}", abs.median),
                    format!("{:.1}", rel.mean),
                    format!("{:.1}", rel.median),
                    format!("{secs:.2}"),
                    band(1),
                    band(2),
                ]);
            }
        }
        Ok(t)
    }
}

/// What [`limb_band_figure`] drew.
#[derive(Debug, Clone, PartialEq)]
pub struct LimbBand {
    /// The channel drawn (of the limb's top two joints, the channel that moves most on
    /// the observed frames).
    pub channel: String,
    /// The frames drawn (the occlusion and up to 30 observed frames each side).
    pub frames: Range<usize>,
    /// Of the channel's hidden values with a positive sd, the share inside the 68 % and
    /// the 95 % band (angle errors modulo 360, as the protocol's calibration).
    pub inside: [f64; 2],
}

/// Occlude `limb` of `take` over `frames` (as the protocol does), fill it with `model`
/// and draw the channel of its top two joints (shoulder and elbow, hip and knee) that
/// moves most on the observed frames: its filled
/// values with their 68 % and 95 % bands, the hidden truth and the observed frames
/// ([`crate::plot::fill_band`]), to `path` (SVG).
///
/// # Errors
/// As [`run_limb_occlusion`] and the plot ([`Error::Plot`]); [`Error::NotAvailable`]
/// when the fill carries no sd.
#[cfg(feature = "plot")]
pub fn limb_band_figure(
    path: impl AsRef<std::path::Path>,
    take: &Take,
    limb: Limb,
    frames: Range<usize>,
    model: &Idrppo,
) -> Result<LimbBand> {
    let truth = &take.motion;
    let (names, gaps, mask, input) = occlude(truth, limb, frames.clone())?;
    let filler = Filler::builder().method(FillMethod::Model(model.clone())).build()?;
    let out = filler.fill(&input, &gaps)?;
    let sd = out.sd.ok_or(Error::NotAvailable("the limb fill carried no sd"))?;
    let observed_range = |c: usize| {
        let v: Vec<f64> = (0..truth.n_frames())
            .filter(|&t| !mask[[t, c]])
            .map(|t| truth.data()[[t, c]])
            .collect();
        v.iter().fold(f64::MIN, |m, x| m.max(*x)) - v.iter().fold(f64::MAX, |m, x| m.min(*x))
    };
    // the shoulder's or hip's channels and the elbow's or knee's: the limb's big motion
    let big = |c: usize| {
        names.iter().take(2).any(|j| truth.channel_names()[c].starts_with(&format!("{j}.")))
    };
    let c = (0..truth.n_channels())
        .filter(|&c| big(c) && mask[[frames.start, c]] && sd[[frames.start, c]] > 0.0)
        .max_by(|&a, &b| observed_range(a).total_cmp(&observed_range(b)))
        .ok_or(Error::NotAvailable("the occluded limb has no filled channel"))?;
    let shown = frames.start.saturating_sub(30)..(frames.end + 30).min(truth.n_frames());
    let column = |m: &Motion| m.data().column(c).slice(s![shown.clone()]).to_vec();
    let (truth_c, filled_c) = (column(truth), column(&out.motion));
    let sd_c = sd.column(c).slice(s![shown.clone()]).to_vec();
    let missing: Vec<bool> = shown.clone().map(|t| mask[[t, c]]).collect();
    let name = truth.channel_names()[c].clone();
    let channel = crate::plot::BandChannel {
        first_frame: shown.start,
        truth: &truth_c,
        filled: &filled_c,
        sd: &sd_c,
        missing: &missing,
    };
    let title =
        format!("{}: {name} hidden over frames {}..{}", take.name, frames.start, frames.end);
    crate::plot::fill_band(path, channel, &title, "degrees")?;
    let rotation = truth.rotation_channels().contains(&c);
    let z: Vec<f64> = (0..missing.len())
        .filter(|&i| missing[i])
        .filter_map(|i| crate::eval::metrics::z_score(filled_c[i], truth_c[i], sd_c[i], rotation))
        .collect();
    let share = |k: f64| z.iter().filter(|&&v| v <= k).count() as f64 / z.len().max(1) as f64;
    Ok(LimbBand { channel: name, frames: shown, inside: [share(1.0), share(1.96)] })
}
