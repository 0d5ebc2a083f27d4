//! The gap-filling protocol: every method on the same seeded gaps, one gap at a time,
//! scored by forward kinematics against the truth with each method's own root path.

use std::time::Instant;

use ndarray::{s, Array2, Array3};

use crate::error::{Error, Result};
use crate::eval::metrics::band_counts;
use crate::eval::metrics::ErrorSummary;
use crate::eval::metrics::{
    duplicate_frames, jerk_ratio, per_frame_joint_error, per_frame_joint_error_root_relative,
    summarize, Displacement,
};
use crate::eval::protocol::fillers::{hide_gaps, GapMethod, MotionFiller, ProtocolFiller};
use crate::eval::protocol::gaps::{place_gaps, GapPlan, PlacedGap, SkippedGap};
use crate::eval::table::Table;
use crate::motion::fk::joint_positions_mm;
use crate::motion::Motion;

/// A labelled series of values (a line of a figure).
pub type Series = (String, Vec<f64>);

/// One recorded motion of a subject.
#[derive(Debug, Clone)]
pub struct Take {
    /// Name (e.g. `35_02`).
    pub name: String,
    /// The motion (with its skeleton, for forward kinematics).
    pub motion: Motion,
}

/// Options of the gap-filling protocol.
#[derive(Debug, Clone, PartialEq)]
pub struct GapfillOptions {
    /// Gap lengths in frames. The gaps of a length depend on its position in this list
    /// ([`place_gaps`]): a subset of the default lengths draws other gaps than the
    /// default plan's.
    pub lengths: Vec<usize>,
    /// Gaps per length.
    pub gaps_per_length: usize,
    /// Seed of the gap positions.
    pub seed: u64,
    /// Observed frames kept on each side of a gap.
    pub margin: usize,
    /// The methods, in table order.
    pub methods: Vec<GapMethod>,
    /// Most frames of the other takes a session method ([`GapMethod::learns_from_session`])
    /// learns from besides the filled take (whole takes, in the order after the filled
    /// one, [`super::session_takes`]; default 120, as the limb protocol's).
    pub session_frames: usize,
}

impl Default for GapfillOptions {
    /// Lengths 5/10/15/30/45/60, 20 gaps each, seed 2021, margin 4, every method (the
    /// session and restart methods fit several times per gap: set `methods` to leave them
    /// out), up to 120 frames of other takes for the session methods.
    fn default() -> Self {
        Self {
            lengths: vec![5, 10, 15, 30, 45, 60],
            gaps_per_length: 20,
            seed: 2021,
            margin: 4,
            methods: GapMethod::ALL.to_vec(),
            session_frames: 120,
        }
    }
}

/// The score of one method on one gap.
#[derive(Debug, Clone, PartialEq)]
pub struct GapScore {
    /// The gap.
    pub gap: PlacedGap,
    /// Index of the method (into [`GapfillReport::methods`]).
    pub method: usize,
    /// Mean absolute joint-position error over the gap's frames (mm, world
    /// coordinates, the method's own root path).
    pub absolute_mm: f64,
    /// Mean root-relative joint-position error over the gap's frames (mm, MPJPE).
    pub root_relative_mm: f64,
    /// Per-frame absolute error over the gap's frames (mm).
    pub per_frame_mm: Vec<f64>,
    /// Share of frame-to-frame transitions over the gap (and one frame each side)
    /// in which no joint moves 1 mm: frozen, duplicated frames.
    pub duplicate_rate: f64,
    /// Mean jerk of the filled span (gap and two frames each side) over the true
    /// span's (1 = as smooth as the capture; NaN when the truth has no jerk there).
    pub jerk_ratio: f64,
    /// Wall time of the fill (s).
    pub seconds: f64,
    /// For a fill that carries an sd ([`crate::fill::Filled::sd`]): the gap's entries
    /// with a positive sd, and those within 1 and 1.96 sd of the truth (angles modulo
    /// 360); `None` for a fill without one.
    pub band: Option<[usize; 3]>,
}

/// A method that returned an error on a gap: reported, left out of the tables.
#[derive(Debug, Clone, PartialEq)]
pub struct GapFailure {
    /// The gap.
    pub gap: PlacedGap,
    /// Index of the method.
    pub method: usize,
    /// The error message.
    pub message: String,
}

/// Everything the protocol measured.
#[derive(Debug, Clone, Default)]
pub struct GapfillReport {
    /// Method labels, by method index.
    pub methods: Vec<String>,
    /// Gap lengths, in the order asked for.
    pub lengths: Vec<usize>,
    /// One score per (gap, method) that succeeded.
    pub scores: Vec<GapScore>,
    /// Gaps that did not fit their take.
    pub skipped: Vec<SkippedGap>,
    /// Fills that failed.
    pub failures: Vec<GapFailure>,
}

/// Summary of one method at one gap length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthSummary {
    /// Gap length.
    pub length: usize,
    /// Method index.
    pub method: usize,
    /// Absolute error per gap (mean over each gap's frames), summarised over gaps.
    pub absolute: ErrorSummary,
    /// Root-relative error per gap, summarised over gaps.
    pub root_relative: ErrorSummary,
    /// Largest per-frame absolute error of any gap.
    pub max_frame_mm: f64,
    /// Mean fill time per gap (s).
    pub mean_seconds: f64,
    /// Mean duplicate-frame rate over gaps.
    pub duplicate_rate: f64,
    /// Median jerk ratio over gaps (NaN when none is defined).
    pub jerk_ratio: f64,
}

/// Score a filled motion on one gap against the truth's joint positions (mm): the
/// errors over the gap's frames, the duplicate-frame rate over the gap and one frame
/// each side (transitions moving less than 1 mm), and the jerk ratio over the gap and
/// two frames each side (NaN where the true span has no jerk). The returned score has
/// method 0 and time 0; the caller sets them.
///
/// # Errors
/// [`Error::Shape`] when the filled motion's shape differs from the truth's; as
/// forward kinematics and the metrics.
pub fn score_gap(filled: &Motion, truth_joints: &Array3<f64>, gap: &PlacedGap) -> Result<GapScore> {
    let pred = joint_positions_mm(filled)?;
    if pred.dim() != truth_joints.dim() {
        return Err(Error::Shape {
            what: "filled motion (joint positions)",
            expected: format!("{:?}", truth_joints.dim()),
            got: format!("{:?}", pred.dim()),
        });
    }
    let n = pred.dim().0;
    let span = |k: usize| gap.frames.start.saturating_sub(k)..(gap.frames.end + k).min(n);
    let (p, q) = (
        pred.slice(s![gap.frames.clone(), .., ..]),
        truth_joints.slice(s![gap.frames.clone(), .., ..]),
    );
    let per_frame_mm = per_frame_joint_error(p, q)?.to_vec();
    let rr = per_frame_joint_error_root_relative(p, q, 0)?;
    let duplicate_rate =
        duplicate_frames(pred.slice(s![span(1), .., ..]), 1.0, Displacement::MaxJoint)?.rate;
    let (pj, tj) = (pred.slice(s![span(2), .., ..]), truth_joints.slice(s![span(2), .., ..]));
    let jerk_ratio = jerk_ratio(pj, filled.fps(), tj, filled.fps()).unwrap_or(f64::NAN);
    Ok(GapScore {
        gap: gap.clone(),
        method: 0,
        absolute_mm: mean(&per_frame_mm),
        root_relative_mm: rr.mean().unwrap_or(f64::NAN),
        per_frame_mm,
        duplicate_rate,
        jerk_ratio,
        seconds: 0.0,
        band: None,
    })
}

/// Run the protocol with the methods of `options` (see [`run_gapfill_with`]).
///
/// # Errors
/// As [`place_gaps`], [`GapMethod::filler`] and [`run_gapfill_with`].
pub fn run_gapfill(
    takes: &[Take],
    options: &GapfillOptions,
    progress: &mut dyn FnMut(&GapScore),
) -> Result<GapfillReport> {
    let plan = plan_for(takes, options)?;
    let fillers = protocol_fillers(takes, options)?;
    let named: Vec<(&str, &dyn MotionFiller)> = options
        .methods
        .iter()
        .zip(&fillers)
        .map(|(m, f)| (m.label(), f as &dyn MotionFiller))
        .collect();
    run_gapfill_with(takes, &options.lengths, &plan, &named, progress)
}

/// The fillers of `options`' methods on `takes` ([`GapMethod::protocol_filler`]).
///
/// # Errors
/// As [`GapMethod::filler`].
pub fn protocol_fillers(takes: &[Take], options: &GapfillOptions) -> Result<Vec<ProtocolFiller>> {
    options.methods.iter().map(|m| m.protocol_filler(takes, options.session_frames)).collect()
}

/// The gaps of the protocol on `takes`.
///
/// # Errors
/// As [`place_gaps`].
pub fn plan_for(takes: &[Take], options: &GapfillOptions) -> Result<GapPlan> {
    let frames: Vec<usize> = takes.iter().map(|t| t.motion.n_frames()).collect();
    place_gaps(&frames, &options.lengths, options.gaps_per_length, options.seed, options.margin)
}

/// Run any labelled fillers on the gaps of `plan`: each filler gets the take with
/// the gap's frames hidden ([`hide_gaps`]), the gap and the take's number
/// ([`MotionFiller::fill_take`]); the filled motion is scored
/// against the truth. A fill that fails is recorded in
/// [`GapfillReport::failures`]; `progress` sees every score.
///
/// # Errors
/// [`Error::InvalidParameter`] when a gap names a take that does not exist; as forward
/// kinematics of the truth.
pub fn run_gapfill_with(
    takes: &[Take],
    lengths: &[usize],
    plan: &GapPlan,
    fillers: &[(&str, &dyn MotionFiller)],
    progress: &mut dyn FnMut(&GapScore),
) -> Result<GapfillReport> {
    let truths: Vec<Array3<f64>> =
        takes.iter().map(|t| joint_positions_mm(&t.motion)).collect::<Result<_>>()?;
    let mut report = GapfillReport {
        methods: fillers.iter().map(|(l, _)| l.to_string()).collect(),
        lengths: lengths.to_vec(),
        skipped: plan.skipped.clone(),
        ..GapfillReport::default()
    };
    for gap in &plan.gaps {
        let take = takes.get(gap.take).ok_or(Error::InvalidParameter {
            name: "plan",
            value: gap.take.to_string(),
            reason: "gap on a take that does not exist",
        })?;
        let ranges = [gap.frames.clone()];
        let hidden = hide_gaps(&take.motion, &ranges)?;
        for (method, (_, filler)) in fillers.iter().enumerate() {
            let clock = Instant::now();
            let outcome = filler.fill_take(gap.take, &hidden, &ranges).and_then(|(filled, sd)| {
                let seconds = clock.elapsed().as_secs_f64();
                let mut score = score_gap(&filled, &truths[gap.take], gap)?;
                score.band = sd.map(|sd| {
                    let mask = Array2::from_shape_fn(sd.dim(), |(t, _)| gap.frames.contains(&t));
                    band_counts(&filled, &take.motion, &mask, &sd)
                });
                Ok((score, seconds))
            });
            match outcome {
                Ok((mut score, seconds)) => {
                    score.method = method;
                    score.seconds = seconds;
                    progress(&score);
                    report.scores.push(score);
                }
                Err(e) => report.failures.push(GapFailure {
                    gap: gap.clone(),
                    method,
                    message: e.to_string(),
                }),
            }
        }
    }
    Ok(report)
}

/// Which other takes the session methods learned from, per filled take.
fn session_note(takes: &[Take], budget: usize) -> String {
    let each: Vec<String> = takes
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let others = super::session_takes(takes, t, i + 1, budget);
            let frames: usize = others.iter().map(Motion::n_frames).sum();
            match others.len() {
                0 => format!("{}: none (its session rows are its plain rows)", t.name),
                k => format!("{}: {k} other take(s), {frames} frames", t.name),
            }
        })
        .collect();
    format!(
        "Session takes (the other takes a `+ session takes` method learns from, whole, up to {budget} frames, never the filled take): {}.\n\n",
        each.join("; ")
    )
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

impl GapfillReport {
    /// The scores of one method at one length, in gap order.
    pub fn scores_of(&self, length: usize, method: usize) -> Vec<&GapScore> {
        self.scores.iter().filter(|s| s.gap.length() == length && s.method == method).collect()
    }

    /// Summary of one method at one length; `None` when it has no score there.
    pub fn summary(&self, length: usize, method: usize) -> Option<LengthSummary> {
        let s = self.scores_of(length, method);
        let abs: Vec<f64> = s.iter().map(|x| x.absolute_mm).collect();
        let rr: Vec<f64> = s.iter().map(|x| x.root_relative_mm).collect();
        Some(LengthSummary {
            length,
            method,
            absolute: summarize(&abs).ok()?,
            root_relative: summarize(&rr).ok()?,
            max_frame_mm: s.iter().flat_map(|x| x.per_frame_mm.iter().copied()).fold(0.0, f64::max),
            mean_seconds: mean(&s.iter().map(|x| x.seconds).collect::<Vec<_>>()),
            duplicate_rate: mean(&s.iter().map(|x| x.duplicate_rate).collect::<Vec<_>>()),
            jerk_ratio: {
                let j: Vec<f64> =
                    s.iter().map(|x| x.jerk_ratio).filter(|j| j.is_finite()).collect();
                summarize(&j).map_or(f64::NAN, |j| j.median)
            },
        })
    }

    /// The band coverage of one method at one length, summed over its gaps: entries
    /// with an sd, and those within 1 and 1.96 sd; `None` when its fills carry no sd.
    pub fn band(&self, length: usize, method: usize) -> Option<[usize; 3]> {
        let bands: Vec<[usize; 3]> =
            self.scores_of(length, method).iter().filter_map(|s| s.band).collect();
        (!bands.is_empty())
            .then(|| bands.iter().fold([0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]))
    }

    /// Per length and method whose fills carry an sd: the entries scored and the share
    /// inside the 68 % and 95 % bands (the calibration of [`crate::fill::Filled::sd`]).
    pub fn band_table(&self) -> Table {
        let header = ["L", "method", "entries", "in 68 % band", "in 95 % band"];
        let mut t = Table::new(header.map(String::from).to_vec());
        for &l in &self.lengths {
            for (m, label) in self.methods.iter().enumerate() {
                if let Some([n, one, two]) = self.band(l, m).filter(|b| b[0] > 0) {
                    let pct = |k: usize| format!("{:.1} %", 100.0 * k as f64 / n as f64);
                    t.push(vec![l.to_string(), label.clone(), n.to_string(), pct(one), pct(two)]);
                }
            }
        }
        t
    }

    /// Per-gap wins of method `a` over method `b` at a length: (gaps where `a`'s
    /// absolute error is lower, gaps both scored).
    pub fn wins(&self, length: usize, a: usize, b: usize) -> (usize, usize) {
        let sa = self.scores_of(length, a);
        let sb = self.scores_of(length, b);
        let pairs: Vec<(f64, f64)> = sa
            .iter()
            .filter_map(|x| {
                sb.iter().find(|y| y.gap == x.gap).map(|y| (x.absolute_mm, y.absolute_mm))
            })
            .collect();
        (pairs.iter().filter(|(x, y)| x < y).count(), pairs.len())
    }

    /// Summary table: one row per method, one column per length, cells
    /// "mean / median" of the absolute (`root_relative = false`) or root-relative error.
    pub fn summary_table(&self, root_relative: bool) -> Table {
        let mut header = vec!["method".to_string()];
        header.extend(self.lengths.iter().map(|l| format!("L={l}")));
        let mut t = Table::new(header);
        for (m, label) in self.methods.iter().enumerate() {
            let mut row = vec![label.clone()];
            for &l in &self.lengths {
                row.push(match self.summary(l, m) {
                    Some(s) => {
                        let e = if root_relative { s.root_relative } else { s.absolute };
                        format!("{:.1} / {:.1}", e.mean, e.median)
                    }
                    None => "-".into(),
                });
            }
            t.push(row);
        }
        t
    }

    /// Full table: per length and method, absolute and root-relative mean and
    /// median, largest frame error, time per gap, number of gaps scored.
    pub fn full_table(&self) -> Table {
        let mut t = Table::new(
            [
                "L",
                "method",
                "abs mean",
                "abs median",
                "rel mean",
                "rel median",
                "max frame",
                "s / gap",
                "dup rate",
                "jerk ratio",
                "n",
            ]
            .map(String::from)
            .to_vec(),
        );
        for &l in &self.lengths {
            for (m, label) in self.methods.iter().enumerate() {
                if let Some(s) = self.summary(l, m) {
                    t.push(vec![
                        l.to_string(),
                        label.clone(),
                        format!("{:.1}", s.absolute.mean),
                        format!("{:.1}", s.absolute.median),
                        format!("{:.1}", s.root_relative.mean),
                        format!("{:.1}", s.root_relative.median),
                        format!("{:.0}", s.max_frame_mm),
                        format!("{:.3}", s.mean_seconds),
                        format!("{:.3}", s.duplicate_rate),
                        format!("{:.2}", s.jerk_ratio),
                        s.absolute.n.to_string(),
                    ]);
                }
            }
        }
        t
    }

    /// Mean (`median = false`) or median absolute error per length of each method,
    /// NaN where a method has no score: the series of the error-vs-length figure.
    pub fn series(&self, median: bool) -> Vec<Series> {
        let pick = |s: LengthSummary| if median { s.absolute.median } else { s.absolute.mean };
        self.methods
            .iter()
            .enumerate()
            .map(|(m, label)| {
                let v = self.lengths.iter().map(|&l| self.summary(l, m).map_or(f64::NAN, pick));
                (label.clone(), v.collect())
            })
            .collect()
    }

    /// Per-gap wins (lower absolute error on the same gap) of every method against each
    /// method of `references` (indices), per length.
    pub fn wins_table(&self, references: &[usize]) -> Table {
        let mut header = vec!["L".to_string(), "method".to_string()];
        header.extend(references.iter().map(|&r| format!("beats {}", self.methods[r])));
        let mut t = Table::new(header);
        for &l in &self.lengths {
            for (m, label) in self.methods.iter().enumerate() {
                let mut row = vec![l.to_string(), label.clone()];
                row.extend(references.iter().map(|&r| match (r == m, self.wins(l, m, r)) {
                    (true, _) | (_, (_, 0)) => "-".to_string(),
                    (false, (w, n)) => format!("{w}/{n}"),
                }));
                t.push(row);
            }
        }
        t
    }

    /// The per-frame error curves of every method on the first gap of `length`
    /// (the paper's Fig. 6), with that gap.
    pub fn per_frame_curves(&self, length: usize) -> Option<(PlacedGap, Vec<Series>)> {
        let first = self.scores.iter().find(|s| s.gap.length() == length)?;
        let curves = self
            .scores
            .iter()
            .filter(|s| s.gap == first.gap)
            .map(|s| (self.methods[s.method].clone(), s.per_frame_mm.clone()))
            .collect();
        Some((first.gap.clone(), curves))
    }

    /// The report as markdown: the takes and the protocol's settings, the absolute and
    /// root-relative summary tables, the full table (folded) and the notes.
    pub fn to_markdown(&self, takes: &[Take], options: &GapfillOptions) -> String {
        let names: Vec<String> =
            takes.iter().map(|t| format!("{} ({} frames)", t.name, t.motion.n_frames())).collect();
        let mut md = format!(
            "Takes at 30 fps: {}.
",
            names.join(", ")
        );
        md += &format!(
            "{} gaps per length (seed {}; gap k on take k mod {}; >= {} observed frames each side); {} scores, {} gaps skipped, {} fills failed.\n\n",
            options.gaps_per_length,
            options.seed,
            takes.len(),
            options.margin,
            self.scores.len(),
            self.skipped.len(),
            self.failures.len()
        );
        md += &format!(
            "Absolute joint-position error (mm, each method's own root path), mean / median over gaps:\n\n{}\n",
            self.summary_table(false)
        );
        md += &format!(
            "Root-relative joint-position error (mm, MPJPE), mean / median over gaps:\n\n{}\n",
            self.summary_table(true)
        );
        let refs: Vec<usize> = [GapMethod::Linear, GapMethod::Spline]
            .iter()
            .filter_map(|r| options.methods.iter().position(|m| m == r))
            .collect();
        md += &format!(
            "<details><summary>Full table and per-gap wins</summary>\n\n{}\nmax frame: the largest per-frame error of any gap; dup rate: share of transitions (gap and one frame each side) in which no joint moves 1 mm; jerk ratio: median over gaps of the filled span's mean jerk (gap and two frames each side) over the true span's.\n\n{}\n</details>\n\n",
            self.full_table(),
            self.wins_table(&refs)
        );
        let bands = self.band_table();
        if !bands.rows().is_empty() {
            md += &format!(
                "Calibration of the fills' sd (model and auto fills; every filled entry with an sd, angles modulo 360):\n\n{bands}\n"
            );
        }
        if options.methods.iter().any(|m| m.learns_from_session()) {
            md += &session_note(takes, options.session_frames);
        }
        for note in self.notes(takes) {
            md += &format!("- {note}\n");
        }
        md
    }

    /// Every score as tab-separated values (one line per gap and method, with a
    /// header): the raw data behind the tables.
    pub fn to_tsv(&self, takes: &[Take]) -> String {
        let mut out = String::from(
            "length\tindex\ttake\tstart\tmethod\tabsolute_mm\troot_relative_mm\tmax_frame_mm\tduplicate_rate\tjerk_ratio\tseconds\n",
        );
        for s in &self.scores {
            let max = s.per_frame_mm.iter().copied().fold(0.0, f64::max);
            out += &format!(
                "{}\t{}\t{}\t{}\t{}\t{:.3}\t{:.3}\t{max:.3}\t{:.4}\t{:.4}\t{:.4}\n",
                s.gap.length(),
                s.gap.index,
                takes.get(s.gap.take).map_or("?", |t| t.name.as_str()),
                s.gap.frames.start,
                self.methods[s.method],
                s.absolute_mm,
                s.root_relative_mm,
                s.duplicate_rate,
                s.jerk_ratio,
                s.seconds
            );
        }
        out
    }

    /// Lines describing the skipped gaps and failed fills (empty when none).
    pub fn notes(&self, takes: &[Take]) -> Vec<String> {
        let name = |i: usize| takes.get(i).map_or("?", |t| t.name.as_str()).to_string();
        let mut out: Vec<String> = self
            .skipped
            .iter()
            .map(|s| {
                format!(
                    "skipped: gap {} of length {} on {} ({} frames; needs {})",
                    s.index,
                    s.length,
                    name(s.take),
                    s.take_frames,
                    s.needed_frames
                )
            })
            .collect();
        out.extend(self.failures.iter().map(|f| {
            format!(
                "failed: {} on {} frames {:?}: {}",
                self.methods.get(f.method).map_or("?", |s| s.as_str()),
                name(f.gap.take),
                f.gap.frames,
                f.message
            )
        }));
        out
    }
}
