//! Sparse against dense gap filling at N of about 1000 working frames (issue 12) on
//! subject 35's walks (30 fps), the improved IDRPPO (`Window::Whole`, working rate = the
//! capture rate, the frame budget forced) dense and sparse with each `--inducing` M.
//! Gaps are seeded inside the takes (each gap of a length on its own take, at least
//! `--margin` frames from the take's ends). Two modes:
//!
//! - `--segments` (the per-gap protocol): each gap is hidden in its own take alone, and
//!   that take is filled by one fit that also learns from all the other trials as
//!   separate training takes (`FillerBuilder::training_takes`: no dynamics pair spans two
//!   takes, each take's root velocity is its own), so each fit has about 1000 working
//!   frames and no junction. Prints a line per gap and method as it goes, then per gap
//!   length and method the mean and median joint-position error (mm, absolute and
//!   root-relative, `score_gap`) over the gaps, the sparse/dense ratio of the means and of
//!   the medians, and the mean CPU seconds of one fit.
//! - default (the earlier, stacked take): the trials stacked into one take of about 1000
//!   frames, one fit per method and gap length filling that length's gaps together. The
//!   stacked take jumps at the takes' junctions (the root's position most), which
//!   dominates the absolute error there.
//!
//! ```text
//! IDRPPO_SHARED=/work/shared cargo run --release --example sparse_gapfill -- \
//!     [--segments] [--trials 01,02,...,10] [--lengths 15,30,60] [--gaps 5]
//!     [--inducing 100,200] [--seed 2021] [--margin 10] [--root interpolate] [--diagnose]
//! ```
//!
//! The gaps are the same in both modes (the same seed and draws).
//!
//! `--root interpolate`: the root's path by a spline instead of the model's
//! heading-relative velocity (`RootPath::Interpolate`).
//!
//! `--diagnose` (stacked mode only): instead, for the first length's gaps, the IDRPPO
//! pipeline on the moving channels (root translation left out, as the fill's model sees
//! them) dense and sparse, printing f_1's hyperparameters, its reconstruction RMS on the
//! observed frames and the channels it reconstructs worst.

use std::ops::Range;
use std::str::FromStr;

use idrppo::eval::protocol::{score_gap, PlacedGap, Subject};
use idrppo::fill::{FillMethod, Filler, Gaps, RootPath, Window};
use idrppo::gidrm::Approximation;
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::SplitMix64;
use idrppo::motion::Motion;
use idrppo::Idrppo;
use ndarray::{concatenate, Axis};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn list<T: FromStr>(args: &[String], key: &str, default: &str) -> Res<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    let i = args.iter().position(|a| a == key);
    let text = i.and_then(|i| args.get(i + 1)).map_or(default, String::as_str);
    let parse = |s: &str| s.parse::<T>().map_err(|e| format!("{key} {s}: {e}"));
    Ok(text.split(',').map(parse).collect::<Result<_, _>>()?)
}

/// User + system CPU seconds of this process (clock ticks of 10 ms; NaN off Linux).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let after = stat.rsplit(')').next().unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (ticks(11) + ticks(12)) / 100.0
}

/// Subject 35's takes of these trials.
fn takes_of(trials: &[String]) -> Res<Vec<Motion>> {
    Ok(trials.iter().map(|t| Subject::S35.take(t).map(|k| k.motion)).collect::<Result<_, _>>()?)
}

/// The takes stacked into one motion, and where each starts.
fn stacked(takes: &[Motion]) -> Res<(Motion, Vec<Range<usize>>)> {
    let views: Vec<_> = takes.iter().map(|m| m.data()).collect();
    let data = concatenate(Axis(0), &views)?;
    let mut spans = Vec::new();
    let mut at = 0;
    for m in takes {
        spans.push(at..at + m.n_frames());
        at += m.n_frames();
    }
    Ok((takes[0].with_data(data)?, spans))
}

/// `per_length` gaps of `length` frames: gap k on take `(2 k + which) mod takes`, at a
/// seeded start at least `margin` frames from that take's ends.
fn gaps_of(
    spans: &[Range<usize>],
    length: usize,
    which: usize,
    per_length: usize,
    margin: usize,
    rng: &mut SplitMix64,
) -> Vec<Range<usize>> {
    let mut out: Vec<Range<usize>> = Vec::new();
    for k in 0..per_length {
        let span = &spans[(2 * k + which) % spans.len()];
        let room = span.len().saturating_sub(length + 2 * margin);
        let start = span.start + margin + (rng.next_u64() as usize) % (room + 1);
        let gap = start..start + length;
        if span.len() >= length + 2 * margin
            && !out.iter().any(|g| g.start < gap.end && gap.start < g.end)
        {
            out.push(gap);
        }
    }
    out.sort_by_key(|g| g.start);
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The command line's choices shared by both modes.
struct Plan {
    lengths: Vec<usize>,
    per_length: usize,
    margin: usize,
    root: RootPath,
    methods: Vec<(String, Idrppo)>,
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials = list::<String>(&args, "--trials", "01,02,03,04,05,06,07,08,09,10")?;
    let seed = list::<u64>(&args, "--seed", "2021")?[0];
    let dense = Idrppo::improved().build()?;
    let mut methods = vec![("dense".to_string(), dense.clone())];
    for &m in &list::<usize>(&args, "--inducing", "100,200")? {
        let sparse = dense.with_approximation(Approximation::Sparse { inducing: m })?;
        methods.push((format!("sparse M = {m}"), sparse));
    }
    let plan = Plan {
        lengths: list::<usize>(&args, "--lengths", "15,30,60")?,
        per_length: list::<usize>(&args, "--gaps", "5")?[0],
        margin: list::<usize>(&args, "--margin", "10")?[0],
        root: match list::<String>(&args, "--root", "velocity")?[0].as_str() {
            "interpolate" => RootPath::Interpolate,
            _ => RootPath::ModelVelocity,
        },
        methods,
    };
    let takes = takes_of(&trials)?;
    let (motion, spans) = stacked(&takes)?;
    let mut rng = SplitMix64::new(seed);
    if args.iter().any(|a| a == "--segments") {
        println!(
            "subject 35 trials {trials:?}: {} frames in all at 30 fps, one take filled per gap",
            motion.n_frames()
        );
        return segments(&takes, &spans, &plan, &mut rng);
    }
    println!("subject 35 trials {trials:?} stacked: N = {} frames at 30 fps", motion.n_frames());
    if args.iter().any(|a| a == "--diagnose") {
        let ranges = gaps_of(&spans, plan.lengths[0], 0, plan.per_length, plan.margin, &mut rng);
        return diagnose(&motion, &ranges, &plan.methods);
    }
    stacked_run(&motion, &spans, &plan, &mut rng)
}

/// The filler of one method: the whole take, the capture's rate, the budget forced.
fn filler(plan: &Plan, config: &Idrppo, fps: f64, takes: Vec<Motion>) -> Res<Filler> {
    Ok(Filler::builder()
        .method(FillMethod::Model(config.clone()))
        .window(Window::Whole)
        .root_path(plan.root)
        .working_fps(fps)
        .max_frames(10_000)
        .force(true)
        .training_takes(takes)
        .threads(1)
        .build()?)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The earlier mode: one fit per method and length on the stacked take.
fn stacked_run(
    motion: &Motion,
    spans: &[Range<usize>],
    plan: &Plan,
    rng: &mut SplitMix64,
) -> Res<()> {
    let truth = joint_positions_mm(motion)?;
    println!("| gap | method | gaps | mean mm | median mm | mean root-rel mm | median root-rel mm | CPU s |");
    println!("|---|---|---|---|---|---|---|---|");
    for (which, &length) in plan.lengths.iter().enumerate() {
        let ranges = gaps_of(spans, length, which, plan.per_length, plan.margin, rng);
        let gaps = Gaps::new(motion.n_frames(), &ranges)?;
        for (label, config) in &plan.methods {
            let filler = filler(plan, config, motion.fps(), Vec::new())?;
            let cpu0 = cpu_seconds();
            let filled = filler.fill(motion, &gaps)?;
            let cpu = cpu_seconds() - cpu0;
            let (mut abs, mut rel) = (Vec::new(), Vec::new());
            for (index, r) in ranges.iter().enumerate() {
                let gap = PlacedGap { index, take: 0, frames: r.clone() };
                let s = score_gap(&filled.motion, &truth, &gap)?;
                abs.push(s.absolute_mm);
                rel.push(s.root_relative_mm);
            }
            println!(
                "| {length} | {label} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {cpu:.1} |",
                ranges.len(),
                mean(&abs),
                median(abs.clone()),
                mean(&rel),
                median(rel.clone()),
            );
        }
    }
    Ok(())
}

/// One gap's score by one method: (absolute mm, root-relative mm, CPU s).
type Score = (f64, f64, f64);

/// The per-gap protocol (`--segments`): each gap filled in its own take, the other
/// takes as training takes. Gap-major order, so a run cut short has every length.
fn segments(
    takes: &[Motion],
    spans: &[Range<usize>],
    plan: &Plan,
    rng: &mut SplitMix64,
) -> Res<()> {
    let placed: Vec<Vec<(usize, Range<usize>)>> = (plan.lengths.iter().enumerate())
        .map(|(which, &length)| {
            let ranges = gaps_of(spans, length, which, plan.per_length, plan.margin, rng);
            let local = |r: Range<usize>| {
                let k = spans.iter().position(|s| s.contains(&r.start)).unwrap_or(0);
                (k, r.start - spans[k].start..r.end - spans[k].start)
            };
            ranges.into_iter().map(local).collect()
        })
        .collect();
    let most = placed.iter().map(Vec::len).max().unwrap_or(0);
    // scores[length][method] = per-gap scores
    let mut scores = vec![vec![Vec::<Score>::new(); plan.methods.len()]; plan.lengths.len()];
    println!("| gap | take | frames | method | abs mm | root-rel mm | CPU s |");
    println!("|---|---|---|---|---|---|---|");
    for index in 0..most {
        for (li, gaps) in placed.iter().enumerate() {
            let Some((k, frames)) = gaps.get(index) else { continue };
            let take = &takes[*k];
            let others: Vec<Motion> =
                (0..takes.len()).filter(|j| j != k).map(|j| takes[j].clone()).collect();
            let truth = joint_positions_mm(take)?;
            let hidden = Gaps::new(take.n_frames(), std::slice::from_ref(frames))?;
            for (mi, (label, config)) in plan.methods.iter().enumerate() {
                let filler = filler(plan, config, take.fps(), others.clone())?;
                let cpu0 = cpu_seconds();
                let filled = filler.fill(take, &hidden)?;
                let cpu = cpu_seconds() - cpu0;
                let gap = PlacedGap { index, take: *k, frames: frames.clone() };
                let s = score_gap(&filled.motion, &truth, &gap)?;
                println!(
                    "| {} | {k} | {frames:?} | {label} | {:.1} | {:.1} | {cpu:.1} |",
                    plan.lengths[li], s.absolute_mm, s.root_relative_mm
                );
                scores[li][mi].push((s.absolute_mm, s.root_relative_mm, cpu));
            }
        }
    }
    summary(plan, &scores);
    Ok(())
}

/// Per length and method: mean / median over the gaps, the ratio to dense, CPU s.
fn summary(plan: &Plan, scores: &[Vec<Vec<Score>>]) {
    println!();
    println!("| gap | method | gaps | mean / median abs mm | mean / median root-rel mm | / dense: abs mean, median | / dense: root-rel mean, median | CPU s per fit |");
    println!("|---|---|---|---|---|---|---|---|");
    for (li, &length) in plan.lengths.iter().enumerate() {
        let stats = |v: &[Score]| {
            let (a, r): (Vec<f64>, Vec<f64>) = v.iter().map(|s| (s.0, s.1)).unzip();
            let cpu: Vec<f64> = v.iter().map(|s| s.2).collect();
            [mean(&a), median(a), mean(&r), median(r), mean(&cpu)]
        };
        let dense = stats(&scores[li][0]);
        for (mi, (label, _)) in plan.methods.iter().enumerate() {
            let s = stats(&scores[li][mi]);
            println!(
                "| {length} | {label} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.3}, {:.3} | {:.3}, {:.3} | {:.1} |",
                scores[li][mi].len(),
                s[0],
                s[1],
                s[2],
                s[3],
                s[0] / dense[0],
                s[1] / dense[1],
                s[2] / dense[2],
                s[3] / dense[3],
                s[4]
            );
        }
    }
}

/// f_1's fit on the first length's gaps, dense and sparse (see `--diagnose`).
fn diagnose(motion: &Motion, ranges: &[Range<usize>], methods: &[(String, Idrppo)]) -> Res<()> {
    use idrppo::fill::ChannelSelection;
    use idrppo::TrainingSet;
    let sel = ChannelSelection::moving(motion, 1e-9)?.without_root_translation(motion);
    let (names, y) = (sel.names(), sel.select(motion)?);
    let missing: Vec<bool> =
        (0..y.nrows()).map(|t| ranges.iter().any(|r| r.contains(&t))).collect();
    for (label, config) in methods {
        let model = config.fit(&TrainingSet::new(y.clone()).with_missing(missing.clone()), None)?;
        let f1 = model.f1();
        let pred = f1.predict_mean(f1.latent())?;
        let obs: Vec<usize> = (0..y.nrows()).filter(|&t| !missing[t]).collect();
        let gap: Vec<usize> = (0..y.nrows()).filter(|&t| missing[t]).collect();
        let rms = |rows: &[usize], c: usize| {
            let s: f64 = rows.iter().map(|&t| (pred[[t, c]] - y[[t, c]]).powi(2)).sum();
            (s / rows.len().max(1) as f64).sqrt()
        };
        let mut worst: Vec<(f64, usize)> = (0..y.ncols()).map(|c| (rms(&obs, c), c)).collect();
        worst.sort_by(|a, b| b.0.total_cmp(&a.0));
        let total =
            |rows: &[usize]| (0..y.ncols()).map(|c| rms(rows, c).powi(2)).sum::<f64>().sqrt();
        println!(
            "{label}: {:?}, hyper {:?}, objective {:.1}, observed RMS {:.3}, gap RMS {:.3}",
            f1.approximation(),
            f1.hyperparameters().to_array().map(|v| (v * 1e3).round() / 1e3),
            f1.objective(),
            total(&obs),
            total(&gap)
        );
        let top: Vec<String> = worst
            .iter()
            .take(5)
            .map(|(r, c)| format!("{} {r:.2} (gap {:.2})", names[*c], rms(&gap, *c)))
            .collect();
        println!("  worst observed channels: {}", top.join(", "));
    }
    Ok(())
}
