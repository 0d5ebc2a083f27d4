//! Gap filling on real walks (CMU subject 35 at 30 fps; generated walks when the shared
//! data is absent): every method on the same seeded gaps, per gap length.
//!
//! ```text
//! cargo run --release --example gapfill_experiment -- [OUTDIR]
//! ```
//! Environment knobs (defaults are what `docs/results.md` reports):
//! `GAPS` gaps per length (20), `LENGTHS` (5,10,15,30,45,60), `TRIALS` (02,05,09,13,03,07),
//! `METHODS` (comma list of method keys, default all but obs-bridge-fix; `docs/results.md` ran
//! idrnppo,idrppo,bridge,obs-bridge,obs-bridge-bc,obs-bridge-opt-bc,obs-bridge-seg-bc,obs-bridge-seg), `S1`, `S3` (outer iterations of
//! steps 1 and 3, inner 10; defaults 20 and 10), `EXTRA` extra trials given to the
//! `+seg` methods as extra segments (1).
//!
//! Writes `gapfill.md` (tables), `gapfill_per_gap.tsv`, and SVG figures under OUTDIR
//! (default `out/`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use idrppo::eval::{
    channel_rms, duplicate_frames, jerk_ratio, per_frame_joint_error, Displacement, GapFiller,
    LinearInterpolation, ModelChannels, NaturalCubicSpline, ZeroVelocity,
};
use idrppo::gidrm::DynamicsWeight;
use idrppo::idrppo::GapPlacement;
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{self, GaitParams, SplitMix64};
use idrppo::motion::{amc, asf, Motion};
use idrppo::plot;
use idrppo::Iterations;
use idrppo::{Gidrm, Idrppo, TrainingSet};
use ndarray::{s, Array2, Axis};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn env_or(key: &str, default: &str) -> String {
    std::env::var(key).unwrap_or_else(|_| default.to_string())
}

/// A learned method: key, label, configuration, whether it gets extra segments.
struct Learned {
    key: &'static str,
    label: &'static str,
    config: Idrppo,
    extra: bool,
}

fn learned_methods(s1: usize, s3: usize) -> Res<Vec<Learned>> {
    let base = || {
        Idrppo::builder()
            .latent_learning(Iterations::new(s1, 10))
            .refit(Iterations::new(s3, 10))
            .gidrm(
                Gidrm::builder().dynamics_weight(DynamicsWeight::Balanced).build().expect("valid"),
            )
    };
    let bridge = |iterations, boundary_correction| GapPlacement::ObservedBridge {
        iterations,
        boundary_correction,
    };
    Ok(vec![
        Learned {
            key: "idrnppo",
            label: "IDRNPPO (no projection)",
            config: base().gap_placement(GapPlacement::None).build()?,
            extra: false,
        },
        Learned {
            key: "idrppo",
            label: "IDRPPO (paper, projection)",
            config: base().build()?,
            extra: false,
        },
        Learned {
            key: "obs-bridge",
            label: "observed-only dynamics bridge",
            config: base().gap_placement(bridge(0, false)).build()?,
            extra: false,
        },
        Learned {
            key: "obs-bridge-bc",
            label: "observed bridge + boundary correction",
            config: base().gap_placement(bridge(0, true)).build()?,
            extra: false,
        },
        Learned {
            key: "obs-bridge-opt-bc",
            label: "observed bridge, optimised + boundary corr.",
            config: base().gap_placement(bridge(50, true)).build()?,
            extra: false,
        },
        Learned {
            key: "obs-bridge-seg-bc",
            label: "observed bridge + other trial + boundary corr.",
            config: base().gap_placement(bridge(0, true)).refit_moves_missing(false).build()?,
            extra: true,
        },
        Learned {
            key: "obs-bridge-fix",
            label: "observed bridge, refit holds gap",
            config: base().gap_placement(bridge(0, false)).refit_moves_missing(false).build()?,
            extra: false,
        },
        Learned {
            key: "obs-bridge-seg",
            label: "observed bridge + other trial",
            config: base().gap_placement(bridge(0, false)).refit_moves_missing(false).build()?,
            extra: true,
        },
    ])
}

struct Gap {
    trial: usize,
    start: usize,
    len: usize,
}

#[derive(Default, Clone)]
struct Row {
    err: f64,
    max: f64,
    secs: f64,
    dup: f64,
    jerk: f64,
    deg: f64,
}

/// Per-gap outcome of one method plus the data for figures.
struct Outcome {
    row: Row,
    per_frame: Vec<f64>,
    joints: ndarray::Array3<f64>,
    latent: Option<Array2<f64>>,
}

fn load_walks() -> Res<(String, Vec<(String, Motion)>)> {
    if let (Some(asf_path), Some(dir)) = (
        idrppo::shared::shared_path("data/mocap/cmu/35/35.asf"),
        idrppo::shared::shared_path("data/mocap/cmu/35/derived-30fps"),
    ) {
        let skel = asf::read_asf(&asf_path)?;
        let trials = env_or("TRIALS", "02,05,09,13,03,07");
        let mut out = Vec::new();
        for t in trials.split(',') {
            let p = dir.join(format!("35_{t}.30fps.amc"));
            out.push((format!("35_{t}"), amc::read_amc(&p, &skel, 30.0)?));
        }
        return Ok(("CMU subject 35, derived 30-fps walks".into(), out));
    }
    let mut out = Vec::new();
    for seed in 0..4u64 {
        let mut p = GaitParams::walk();
        p.noise_deg = 0.3;
        p.seed = 11 + seed;
        p.phase = 0.23 * seed as f64;
        out.push((format!("generated walk seed {}", p.seed), generate::walk(&p)?));
    }
    Ok(("generated walks (shared data not found)".into(), out))
}

fn bones(motion: &Motion) -> Vec<(usize, usize)> {
    let skel = motion.skeleton().expect("skeleton");
    skel.joints().iter().enumerate().filter_map(|(j, joint)| joint.parent.map(|p| (p, j))).collect()
}

#[allow(clippy::too_many_arguments)]
fn score(
    filled_model: &Array2<f64>,
    ch: &ModelChannels,
    motion: &Motion,
    truth: &ndarray::Array3<f64>,
    missing: &[bool],
    gap: &Gap,
    secs: f64,
) -> Res<(Row, Vec<f64>, ndarray::Array3<f64>)> {
    let restored = ch.restore(filled_model.view(), motion)?;
    let pred = joint_positions_mm(&restored)?;
    let pf = per_frame_joint_error(pred.view(), truth.view())?;
    let gap_pf: Vec<f64> = (gap.start..gap.start + gap.len).map(|t| pf[t]).collect();
    let err = gap_pf.iter().sum::<f64>() / gap_pf.len() as f64;
    let max = gap_pf.iter().cloned().fold(0.0, f64::max);
    // Plausibility over the gap with one observed frame each side (two for jerk).
    let a = gap.start - 1;
    let b = gap.start + gap.len + 1;
    let dup = duplicate_frames(pred.slice(s![a..b, .., ..]), 1.0, Displacement::MaxJoint)?.rate;
    let ja = gap.start.saturating_sub(2);
    let jb = (gap.start + gap.len + 2).min(pred.dim().0);
    let jerk = jerk_ratio(
        pred.slice(s![ja..jb, .., ..]),
        motion.fps(),
        truth.slice(s![ja..jb, .., ..]),
        motion.fps(),
    )?;
    // Channel RMS (degrees) over the modelled rotation channels, missing frames.
    let rot: Vec<usize> = {
        let r = motion.rotation_channels();
        ch.kept().iter().copied().filter(|c| r.contains(c)).collect()
    };
    let deg = channel_rms(
        restored.data().select(Axis(1), &rot).view(),
        motion.data().select(Axis(1), &rot).view(),
        Some(missing),
    )?;
    Ok((Row { err, max, secs, dup, jerk, deg }, gap_pf, pred))
}

fn median(v: &mut [f64]) -> f64 {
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
    let clock = Instant::now();
    let outdir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out".into()));
    std::fs::create_dir_all(&outdir)?;
    let gaps_per: usize = env_or("GAPS", "20").parse()?;
    let lengths: Vec<usize> = env_or("LENGTHS", "5,10,15,30,45,60")
        .split(',')
        .map(|v| v.parse())
        .collect::<Result<_, _>>()?;
    let s1: usize = env_or("S1", "20").parse()?;
    let s3: usize = env_or("S3", "10").parse()?;
    let n_extra: usize = env_or("EXTRA", "1").parse()?;
    let method_filter = std::env::var("METHODS").ok();
    let (source, walks) = load_walks()?;
    let learned: Vec<Learned> = learned_methods(s1, s3)?
        .into_iter()
        .filter(|m| match &method_filter {
            Some(f) => f.split(',').any(|k| k == m.key),
            None => m.key != "obs-bridge-fix",
        })
        .collect();
    let baselines: Vec<(&str, Box<dyn GapFiller>)> = vec![
        ("zero-velocity", Box::new(ZeroVelocity)),
        ("linear", Box::new(LinearInterpolation)),
        ("natural spline", Box::new(NaturalCubicSpline)),
    ];
    let mut labels: Vec<String> = baselines.iter().map(|(n, _)| n.to_string()).collect();
    labels.extend(learned.iter().map(|m| m.label.to_string()));
    println!(
        "data: {source}: {}",
        walks
            .iter()
            .map(|(n, m)| format!("{n} ({} frames)", m.n_frames()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("iterations: step 1 {s1} x 10, projection 100, step 3 {s3} x 10; q = 3, lambda = D/q; {gaps_per} gaps per length; extra segments for +seg: {n_extra} trial(s)");

    // Seeded gaps: gap k of a length on trial k mod T, start uniform with >= 4 observed frames each side.
    let margin = 4;
    let mut rng = SplitMix64::new(2021);
    let mut gaps: Vec<Gap> = Vec::new();
    for &len in &lengths {
        for k in 0..gaps_per {
            let trial = k % walks.len();
            let n = walks[trial].1.n_frames();
            let lo = margin;
            let hi = n - margin - len; // inclusive
            let start = lo + (rng.next_u64() as usize) % (hi - lo + 1);
            gaps.push(Gap { trial, start, len });
        }
    }
    let truths: Vec<ndarray::Array3<f64>> =
        walks.iter().map(|(_, m)| joint_positions_mm(m)).collect::<Result<_, _>>()?;
    let jerk_ref_len = 30usize;
    let figure_len = if lengths.contains(&30) { 30 } else { lengths[lengths.len() / 2] };
    let mut results: BTreeMap<(usize, usize), Vec<Row>> = BTreeMap::new(); // (length, method) -> rows
    let mut tsv = String::from(
        "length\tgap\ttrial\tstart\tmethod\tmm\tmax_mm\tseconds\tdup\tjerk_ratio\tdeg\n",
    );
    let mut figure: Option<(usize, Vec<(String, Outcome)>)> = None;
    let mut failures = 0usize;
    let _ = jerk_ref_len;
    for (gi, gap) in gaps.iter().enumerate() {
        let (tname, motion) = &walks[gap.trial];
        let n = motion.n_frames();
        let missing: Vec<bool> =
            (0..n).map(|t| t >= gap.start && t < gap.start + gap.len).collect();
        let observed: Vec<usize> = (0..n).filter(|&t| !missing[t]).collect();
        let ch = ModelChannels::of(motion, Some(&observed), 1e-9, true);
        let y = ch.select(motion);
        let mut y_gappy = y.clone();
        y_gappy.slice_mut(s![gap.start..gap.start + gap.len, ..]).fill(f64::NAN);
        let want_figure = figure.is_none() && gap.len == figure_len;
        let mut outcomes: Vec<(String, Outcome)> = Vec::new();
        for (mi, (name, filler)) in baselines.iter().enumerate() {
            let t = Instant::now();
            let filled = filler.fill(y_gappy.view(), &missing)?;
            let secs = t.elapsed().as_secs_f64();
            let (row, pf, joints) =
                score(&filled, &ch, motion, &truths[gap.trial], &missing, gap, secs)?;
            outcomes.push((
                name.to_string(),
                Outcome { row: row.clone(), per_frame: pf, joints, latent: None },
            ));
            results.entry((gap.len, mi)).or_default().push(row);
        }
        for (li, m) in learned.iter().enumerate() {
            let mi = baselines.len() + li;
            let t = Instant::now();
            let fitted = if m.extra {
                // The trial with the gap first, then the next trial(s) of the list as extra segments.
                let mut stacked = y_gappy.clone();
                let mut starts = vec![0];
                for e in 1..=n_extra {
                    let other = &walks[(gap.trial + e) % walks.len()].1;
                    starts.push(stacked.nrows());
                    let oy = ch.select(other);
                    stacked = ndarray::concatenate(Axis(0), &[stacked.view(), oy.view()])?;
                }
                let mut mask = missing.clone();
                mask.resize(stacked.nrows(), false);
                let data = TrainingSet::new(stacked).with_missing(mask).with_segments(starts);
                m.config.fit(&data, None).map(|model| {
                    (
                        model.predict().slice(s![..n, ..]).to_owned(),
                        model.latent().slice(s![..n, ..]).to_owned(),
                    )
                })
            } else {
                let data = TrainingSet::new(y_gappy.clone()).with_missing(missing.clone());
                m.config
                    .fit(&data, None)
                    .map(|model| (model.predict().to_owned(), model.latent().to_owned()))
            };
            let secs = t.elapsed().as_secs_f64();
            match fitted {
                Ok((filled, latent)) => {
                    let (row, pf, joints) =
                        score(&filled, &ch, motion, &truths[gap.trial], &missing, gap, secs)?;
                    let _ = writeln!(
                        tsv,
                        "{}\t{gi}\t{tname}\t{}\t{}\t{:.2}\t{:.2}\t{:.3}\t{:.3}\t{:.3}\t{:.3}",
                        gap.len,
                        gap.start,
                        m.key,
                        row.err,
                        row.max,
                        row.secs,
                        row.dup,
                        row.jerk,
                        row.deg
                    );
                    outcomes.push((
                        m.label.to_string(),
                        Outcome { row: row.clone(), per_frame: pf, joints, latent: Some(latent) },
                    ));
                    results.entry((gap.len, mi)).or_default().push(row);
                }
                Err(e) => {
                    failures += 1;
                    eprintln!(
                        "gap {gi} ({tname} {}+{}) {}: fit failed: {e}",
                        gap.start, gap.len, m.key
                    );
                }
            }
        }
        for (name, o) in &outcomes[..baselines.len()] {
            let r = &o.row;
            let _ = writeln!(
                tsv,
                "{}\t{gi}\t{tname}\t{}\t{name}\t{:.2}\t{:.2}\t{:.6}\t{:.3}\t{:.3}\t{:.3}",
                gap.len, gap.start, r.err, r.max, r.secs, r.dup, r.jerk, r.deg
            );
        }
        eprintln!(
            "[{:>6.1}s] gap {gi:>3} {tname} L={:>2} at {:>3}: {}",
            clock.elapsed().as_secs_f64(),
            gap.len,
            gap.start,
            outcomes
                .iter()
                .map(|(n, o)| format!(
                    "{}={:.0}",
                    n.chars().take(12).collect::<String>(),
                    o.row.err
                ))
                .collect::<Vec<_>>()
                .join(" ")
        );
        if want_figure {
            figure = Some((gi, outcomes));
        }
    }

    // Tables.
    let nm = labels.len();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Data: {source}: {}.",
        walks
            .iter()
            .map(|(n, m)| format!("{n} ({} frames)", m.n_frames()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        md,
        "{gaps_per} seeded gaps per length (seed 2021; gap k on trial k mod {}; >= {margin} observed frames each side); one gap at a time. Learned methods: q = 3, lambda = D/q, step 1 {s1} x 10, projection S21 = 100, step 3 {s3} x 10 iterations. Fit failures: {failures}. Total run time {:.0} s.\n",
        walks.len(),
        clock.elapsed().as_secs_f64()
    );
    let _ = writeln!(md, "| L | method | mean mm | median mm | max mm | deg RMS | s / gap | dup rate | jerk ratio | n |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    let mut mean_by_method: Vec<Vec<f64>> = vec![Vec::new(); nm];
    let mut median_by_method: Vec<Vec<f64>> = vec![Vec::new(); nm];
    for &len in &lengths {
        for (mi, label) in labels.iter().enumerate() {
            let rows = results.get(&(len, mi)).cloned().unwrap_or_default();
            let k = rows.len().max(1) as f64;
            let mean = rows.iter().map(|r| r.err).sum::<f64>() / k;
            let mut errs: Vec<f64> = rows.iter().map(|r| r.err).collect();
            let med = median(&mut errs);
            let max = rows.iter().map(|r| r.max).fold(0.0, f64::max);
            let deg = rows.iter().map(|r| r.deg).sum::<f64>() / k;
            let secs = rows.iter().map(|r| r.secs).sum::<f64>() / k;
            let dup = rows.iter().map(|r| r.dup).sum::<f64>() / k;
            let mut jr: Vec<f64> = rows.iter().map(|r| r.jerk).collect();
            let jerk = median(&mut jr);
            mean_by_method[mi].push(mean);
            median_by_method[mi].push(med);
            let _ = writeln!(
                md,
                "| {len} | {label} | {mean:.1} | {med:.1} | {max:.0} | {deg:.2} | {secs:.3} | {dup:.3} | {jerk:.2} | {} |",
                rows.len()
            );
        }
    }
    // Head-to-head on the same gaps: wins of each learned method against IDRNPPO, linear, spline.
    let _ = writeln!(md, "\nJerk ratio: median over gaps of the mean jerk of the filled span (gap +- 2 frames) over the true one. dup rate: share of consecutive frames (gap +- 1) moving < 1 mm.\n");
    let _ = writeln!(md, "Per-gap wins (same gaps; lower error):\n");
    let _ = writeln!(md, "| L | method | beats linear | beats spline | beats IDRNPPO |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    let idx = |label_prefix: &str| labels.iter().position(|l| l.starts_with(label_prefix));
    let (lin, spl, nppo) = (idx("linear"), idx("natural spline"), idx("IDRNPPO"));
    for &len in &lengths {
        #[allow(clippy::needless_range_loop)] // mi indexes results and labels together
        for mi in baselines.len()..nm {
            let mine = results.get(&(len, mi)).cloned().unwrap_or_default();
            let cmp = |other: Option<usize>| -> String {
                let Some(o) = other else { return "-".into() };
                let theirs = results.get(&(len, o)).cloned().unwrap_or_default();
                if theirs.len() != mine.len() {
                    return "n/a".into();
                }
                let w = mine.iter().zip(&theirs).filter(|(a, b)| a.err < b.err).count();
                format!("{w}/{}", mine.len())
            };
            let _ = writeln!(
                md,
                "| {len} | {} | {} | {} | {} |",
                labels[mi],
                cmp(lin),
                cmp(spl),
                if Some(mi) == nppo { "-".into() } else { cmp(nppo) }
            );
        }
    }
    std::fs::write(outdir.join("gapfill.md"), &md)?;
    std::fs::write(outdir.join("gapfill_per_gap.tsv"), &tsv)?;
    println!("{md}");

    // Figures.
    let series: Vec<(String, Vec<f64>)> =
        labels.iter().cloned().zip(mean_by_method.iter().cloned()).collect();
    plot::error_vs_length(
        outdir.join("gapfill_error_vs_length.svg"),
        &lengths,
        &series,
        "mean joint-position error over the gap",
        "mm",
    )?;
    let series: Vec<(String, Vec<f64>)> =
        labels.iter().cloned().zip(median_by_method.iter().cloned()).collect();
    plot::error_vs_length(
        outdir.join("gapfill_median_vs_length.svg"),
        &lengths,
        &series,
        "median joint-position error over the gap",
        "mm",
    )?;
    if let Some((gi, outcomes)) = figure {
        let gap = &gaps[gi];
        let (tname, motion) = &walks[gap.trial];
        let curves: Vec<(String, Vec<f64>)> =
            outcomes.iter().map(|(n, o)| (n.clone(), o.per_frame.clone())).collect();
        plot::error_curves(
            outdir.join("gapfill_per_frame_error.svg"),
            &curves,
            &format!(
                "{tname}, gap frames {}..{} ({} frames)",
                gap.start,
                gap.start + gap.len,
                gap.len
            ),
            "frame in gap",
            "joint-position error (mm)",
        )?;
        let n = motion.n_frames();
        let missing: Vec<bool> =
            (0..n).map(|t| t >= gap.start && t < gap.start + gap.len).collect();
        let panels: Vec<(&str, ndarray::ArrayView2<f64>, &[bool])> = outcomes
            .iter()
            .filter(|(n, _)| {
                n.starts_with("IDRPPO (paper")
                    || n.starts_with("IDRNPPO")
                    || n.as_str() == "IDRPPO + dynamics bridge"
            })
            .filter_map(|(n, o)| {
                o.latent.as_ref().map(|l| (n.as_str(), l.view(), missing.as_slice()))
            })
            .collect();
        if !panels.is_empty() {
            plot::latent_trajectories_side_by_side(
                outdir.join("gapfill_latent.svg"),
                &panels,
                plot::LatentProjection::First2,
            )?;
        }
        let truth = &truths[gap.trial];
        let sl = s![gap.start..gap.start + gap.len;3, .., ..];
        let mut rows: Vec<(String, ndarray::ArrayView3<f64>)> =
            vec![("true".to_string(), truth.slice(sl))];
        for (n, o) in &outcomes {
            if n == "natural spline" || n.starts_with("IDRPPO") || n.starts_with("IDRNPPO") {
                rows.push((n.clone(), o.joints.slice(sl)));
            }
        }
        let rows_ref: Vec<(&str, ndarray::ArrayView3<f64>)> =
            rows.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        plot::stick_figure_strip(
            outdir.join("gapfill_sticks.svg"),
            &rows_ref,
            &bones(motion),
            plot::StickView { horizontal: 2, ..Default::default() },
        )?;
    }
    println!(
        "wrote {}/gapfill.md, gapfill_per_gap.tsv and SVG figures; total {:.1} s",
        outdir.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}
