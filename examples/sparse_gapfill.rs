//! Sparse against dense gap filling at N of about 1000 working frames (issue 12): subject
//! 35's walks (30 fps) stacked into one take of about 1000 frames, gaps seeded inside
//! the original takes (each gap of a length on its own take, at least `--margin` frames
//! from the take's ends), and the improved IDRPPO fitted on the whole stacked take
//! (`Window::Whole`, working rate = capture rate) dense and sparse with each `--inducing`
//! M. One fit per method and gap length fills that length's gaps together (N stays about
//! 1000 per fit; a per-gap protocol would need one dense N = 1000 fit per gap). Prints,
//! per gap length and method, the mean and median joint-position error (mm, absolute and
//! root-relative) over the gaps and the fit's CPU seconds.
//!
//! ```text
//! IDRPPO_SHARED=/work/shared cargo run --release --example sparse_gapfill -- \
//!     [--trials 01,02,...,10] [--lengths 15,30,60] [--gaps 5] [--inducing 100,200]
//!     [--seed 2021] [--margin 10] [--root interpolate] [--diagnose]
//! ```
//!
//! `--root interpolate`: the root's path by a spline instead of the model's
//! heading-relative velocity (`RootPath::Interpolate`).
//!
//! `--diagnose`: instead, for the first length's gaps, the IDRPPO pipeline on the moving
//! channels (root translation left out, as the fill's model sees them) dense and sparse,
//! printing f_1's hyperparameters, its reconstruction RMS on the observed frames and the
//! channels it reconstructs worst.
//!
//! The stacked take jumps at the takes' junctions (the root's position most): gaps stay
//! `--margin` frames away from them, and the root-relative error leaves the root path out.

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

/// The takes stacked into one motion, and where each starts.
fn stacked(trials: &[String]) -> Res<(Motion, Vec<Range<usize>>)> {
    let takes: Vec<Motion> =
        trials.iter().map(|t| Subject::S35.take(t).map(|k| k.motion)).collect::<Result<_, _>>()?;
    let views: Vec<_> = takes.iter().map(|m| m.data()).collect();
    let data = concatenate(Axis(0), &views)?;
    let mut spans = Vec::new();
    let mut at = 0;
    for m in &takes {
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

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let trials = list::<String>(&args, "--trials", "01,02,03,04,05,06,07,08,09,10")?;
    let lengths = list::<usize>(&args, "--lengths", "15,30,60")?;
    let per_length = list::<usize>(&args, "--gaps", "5")?[0];
    let inducing = list::<usize>(&args, "--inducing", "100,200")?;
    let seed = list::<u64>(&args, "--seed", "2021")?[0];
    let margin = list::<usize>(&args, "--margin", "10")?[0];
    let (motion, spans) = stacked(&trials)?;
    let truth = joint_positions_mm(&motion)?;
    println!("subject 35 trials {trials:?} stacked: N = {} frames at 30 fps", motion.n_frames());
    let dense = Idrppo::improved().build()?;
    let mut methods = vec![("dense".to_string(), dense.clone())];
    for &m in &inducing {
        let sparse = dense.with_approximation(Approximation::Sparse { inducing: m })?;
        methods.push((format!("sparse M = {m}"), sparse));
    }
    let root = match list::<String>(&args, "--root", "velocity")?[0].as_str() {
        "interpolate" => RootPath::Interpolate,
        _ => RootPath::ModelVelocity,
    };
    let mut rng = SplitMix64::new(seed);
    if args.iter().any(|a| a == "--diagnose") {
        let ranges = gaps_of(&spans, lengths[0], 0, per_length, margin, &mut rng);
        return diagnose(&motion, &ranges, &methods);
    }
    println!("| gap | method | gaps | mean mm | median mm | mean root-rel mm | median root-rel mm | CPU s |");
    println!("|---|---|---|---|---|---|---|---|");
    for (which, &length) in lengths.iter().enumerate() {
        let ranges = gaps_of(&spans, length, which, per_length, margin, &mut rng);
        let gaps = Gaps::new(motion.n_frames(), &ranges)?;
        for (label, config) in &methods {
            let filler = Filler::builder()
                .method(FillMethod::Model(config.clone()))
                .window(Window::Whole)
                .root_path(root)
                .working_fps(motion.fps())
                .max_frames(10_000)
                .threads(1)
                .build()?;
            let cpu0 = cpu_seconds();
            let filled = filler.fill(&motion, &gaps)?;
            let cpu = cpu_seconds() - cpu0;
            let (mut abs, mut rel) = (Vec::new(), Vec::new());
            for (index, r) in ranges.iter().enumerate() {
                let gap = PlacedGap { index, take: 0, frames: r.clone() };
                let s = score_gap(&filled.motion, &truth, &gap)?;
                abs.push(s.absolute_mm);
                rel.push(s.root_relative_mm);
            }
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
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
