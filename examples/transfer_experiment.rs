//! Walking -> running transfer on CMU subject 35 (30 fps), the protocol of
//! `docs/evaluation.md`: cycles cut at left-foot contact (ankle-speed rule), resampled to
//! 64 frames; 8-fold cross-validation over the jog trials with the folds of
//! `findings.md`; training on (walk cycle, jog cycle) pairs of the other folds, testing
//! on the fold's walk cycles against its jog cycle at the same phase (root-relative
//! joint-position error, mm).
//!
//! ```text
//! cargo run --release --example transfer_experiment -- [OUTDIR]
//! ```
//! Env: `PAIRS` training pairs per fold for IDRPPO (deterministic subsample, default 6;
//! the baselines run on every pair and on the same subsample), `STACK` (1: also fit one
//! model per fold on one pair per training jog stacked as segments), `S1`, `S3`, `S4`
//! outer iterations (x 10) of steps 1, 3 and 4 (defaults 20, 10, 20), `PROJ_ITERS`
//! L-BFGS steps of the projected back-mappings (`Model::transfer_projected_with`: weighted,
//! likelihood and unweighted costs, g or nearest-frame starts; default 50).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use idrppo::eval::{
    cadence, foot_contacts, mean_joint_error_root_relative, FootContact, KernelRidge,
    ModelChannels, NearestFrame, PcaRidge, PoseMap,
};
use idrppo::gidrm::LatentSearchCost;
use idrppo::idrppo::SearchStart;
use idrppo::motion::cycles::{self, ContactParams, Cycle, Side};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::prepare::Interp;
use idrppo::motion::{amc, asf, Motion};
use idrppo::{Idrppo, Iterations, TrainingSet};
use ndarray::{Array2, ArrayView2, Axis};

type Res<T> = Result<T, Box<dyn std::error::Error>>;
/// A map from walk poses to predicted jog poses (one method of the comparison).
type PoseFn<'a> = dyn Fn(ArrayView2<'_, f64>) -> Res<Array2<f64>> + 'a;

const FOLDS: [(&str, &[&str]); 8] = [
    ("17", &["01", "09", "28"]),
    ("18", &["02", "10", "29"]),
    ("19", &["03", "11", "30"]),
    ("20", &["04", "12", "31"]),
    ("21", &["05", "13", "32"]),
    ("22", &["06", "14", "33"]),
    ("23", &["07", "15"]),
    ("24", &["08", "16"]),
];
const N: usize = 64;

fn env_or(key: &str, default: &str) -> String {
    std::env::var(key).unwrap_or_else(|_| default.to_string())
}

struct Trial {
    motion: Motion,
    cycles: Vec<Cycle>,
}

fn load(dir: &std::path::Path, skel: &idrppo::motion::Skeleton, t: &str) -> Res<Trial> {
    let m = amc::read_amc(dir.join(format!("35_{t}.30fps.amc")), skel, 30.0)?;
    let keep = cycles::trim_frozen_end(m.data(), 1e-9)?;
    let m = m.frames(0, keep)?;
    let c = cycles::find_contacts(&m, Side::Left, &ContactParams::default())?;
    let cyc = cycles::cut_cycles(&m, &c, N, Interp::Cubic)?;
    Ok(Trial { motion: m, cycles: cyc })
}

/// Flight share: frames where every foot is above its own lowest height in the cycle + 30 mm.
fn flight(j: ndarray::ArrayView3<'_, f64>, feet: &[usize], fc: &FootContact) -> Res<f64> {
    let n = j.dim().0;
    let per: Vec<ndarray::Array2<bool>> =
        feet.iter().map(|&f| foot_contacts(j, &[f], fc)).collect::<Result<_, _>>()?;
    Ok((0..n).filter(|&t| per.iter().all(|c| !c[[t, 0]])).count() as f64 / n as f64)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}
fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
}

/// Root-relative error of predicted jog channels against a true jog cycle.
fn rr_error(
    pred: ArrayView2<'_, f64>,
    jog_ch: &ModelChannels,
    truth: &Motion,
    truth_joints: &ndarray::Array3<f64>,
) -> Res<(f64, ndarray::Array3<f64>)> {
    let m = jog_ch.restore(pred, truth)?;
    let j = joint_positions_mm(&m)?;
    Ok((mean_joint_error_root_relative(j.view(), truth_joints.view(), 0, None)?, j))
}

fn main() -> Res<()> {
    let clock = Instant::now();
    let outdir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out".into()));
    std::fs::create_dir_all(&outdir)?;
    let (Some(asf_path), Some(dir)) = (
        idrppo::shared::shared_path("data/mocap/cmu/35/35.asf"),
        idrppo::shared::shared_path("data/mocap/cmu/35/derived-30fps"),
    ) else {
        println!(
            "shared CMU data not found: this experiment needs ../shared/data/mocap (subject 35)"
        );
        return Ok(());
    };
    let pairs_per_fold: usize = env_or("PAIRS", "6").parse()?;
    let stack = env_or("STACK", "1") == "1";
    let s1: usize = env_or("S1", "20").parse()?;
    let s3: usize = env_or("S3", "10").parse()?;
    let s4: usize = env_or("S4", "20").parse()?;
    let proj_iters: usize = env_or("PROJ_ITERS", "50").parse()?;
    let skel = asf::read_asf(&asf_path)?;
    let mut folds = Vec::new();
    for (jog, walks) in FOLDS {
        let j = load(&dir, &skel, jog)?;
        let w: Vec<Trial> = walks.iter().map(|t| load(&dir, &skel, t)).collect::<Result<_, _>>()?;
        folds.push((jog, j, w));
    }
    let walk_ch = ModelChannels::of(&folds[0].2[0].motion, None, 1e-6, true);
    let jog_ch = ModelChannels::of(&folds[0].1.motion, None, 1e-6, true);
    let config = Idrppo::builder()
        .latent_learning(Iterations::new(s1, 10))
        .refit(Iterations::new(s3, 10))
        .type2_mapping(Iterations::new(s4, 10))
        .build()?;
    let feet_env = env_or("FEET", "ltoes,rtoes");
    let ankles: Vec<usize> = feet_env.split(',').filter_map(|n| skel.joint_index(n)).collect();
    let fc = FootContact::default();
    let mut log = String::new();
    let _ = writeln!(
        log,
        "cycles per trial: {}",
        folds
            .iter()
            .map(|(j, jt, w)| format!(
                "jog {j}: {} / walks {}",
                jt.cycles.len(),
                w.iter().map(|t| t.cycles.len().to_string()).collect::<Vec<_>>().join(",")
            ))
            .collect::<Vec<_>>()
            .join("; ")
    );
    let _ = writeln!(log, "channels: walk {} jog {}; IDRPPO: q = 3, lambda = D/q, steps 1/3/4 {s1}/{s3}/{s4} x 10; {pairs_per_fold} pairs per fold for IDRPPO", walk_ch.kept().len(), jog_ch.kept().len());
    print!("{log}");

    // Per method: per (fold, pair) mean error over the fold's test walk cycles.
    // The projected back-mappings (beyond the paper): name, cost, start.
    let variants: [(&str, LatentSearchCost, SearchStart); 6] = [
        ("IDRPPO, g + projection (weighted)", LatentSearchCost::Weighted, SearchStart::BackMapping),
        (
            "IDRPPO, projection (weighted) from best of g / nearest frame",
            LatentSearchCost::Weighted,
            SearchStart::Best,
        ),
        (
            "IDRPPO, projection (weighted) from nearest frame",
            LatentSearchCost::Weighted,
            SearchStart::NearestFrame,
        ),
        (
            "IDRPPO, g + likelihood projection",
            LatentSearchCost::Likelihood,
            SearchStart::BackMapping,
        ),
        (
            "IDRPPO, g + unweighted projection",
            LatentSearchCost::Unweighted,
            SearchStart::BackMapping,
        ),
        (
            "IDRPPO, unweighted projection from nearest frame",
            LatentSearchCost::Unweighted,
            SearchStart::NearestFrame,
        ),
    ];
    let mut names: Vec<&str> = vec![
        "oracle phase",
        "nearest frame",
        "PCA ridge",
        "kernel ridge",
        "IDRPPO transfer (paper's g)",
    ];
    names.extend(variants.iter().map(|v| v.0));
    let m_all = names.len();
    let mut all_pairs: Vec<Vec<(usize, f64)>> = vec![Vec::new(); 4]; // baselines on every pair
    let mut sub: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m_all]; // the subsample, all methods
    let mut stacked: Vec<Vec<(usize, f64)>> = vec![Vec::new(); m_all];
    let mut flights: Vec<Vec<f64>> = vec![Vec::new(); m_all];
    let mut cad: Vec<Vec<f64>> = vec![Vec::new(); m_all];
    let mut fit_secs = Vec::new();
    let mut truth_flight = Vec::new();
    for (fi, (jog, jtrial, wtrials)) in folds.iter().enumerate() {
        let test_walks: Vec<Array2<f64>> = wtrials
            .iter()
            .flat_map(|t| t.cycles.iter().map(|c| c.data.select(Axis(1), walk_ch.kept())))
            .collect();
        // Truths: every cycle of the test jog (errors averaged over them).
        let truths: Vec<(Motion, ndarray::Array3<f64>)> = jtrial
            .cycles
            .iter()
            .map(|c| {
                let m = c.to_motion(&jtrial.motion)?;
                let j = joint_positions_mm(&m)?;
                Ok::<_, idrppo::Error>((m, j))
            })
            .collect::<Result<_, _>>()?;
        for (_, j) in &truths {
            truth_flight.push(flight(j.view(), &ankles, &fc)?);
        }
        let mut pairs: Vec<(Array2<f64>, Array2<f64>)> = Vec::new();
        for (fj, (_, oj, ow)) in folds.iter().enumerate() {
            if fj == fi {
                continue;
            }
            for jc in &oj.cycles {
                for wt in ow {
                    for wc in &wt.cycles {
                        pairs.push((
                            wc.data.select(Axis(1), walk_ch.kept()),
                            jc.data.select(Axis(1), jog_ch.kept()),
                        ));
                    }
                }
            }
        }
        let step = (pairs.len() / pairs_per_fold.max(1)).max(1);
        let chosen: Vec<usize> = (0..pairs.len()).step_by(step).take(pairs_per_fold).collect();
        let evaluate = |map: &dyn Fn(ArrayView2<'_, f64>) -> Res<Array2<f64>>,
                        keep: Option<(&mut Vec<f64>, &mut Vec<f64>)>|
         -> Res<f64> {
            let mut errs = Vec::new();
            let mut fl = Vec::new();
            let mut cd = Vec::new();
            for w in &test_walks {
                let pred = map(w.view())?;
                for (tm, tj) in &truths {
                    let (e, j) = rr_error(pred.view(), &jog_ch, tm, tj)?;
                    errs.push(e);
                    if keep.is_some() {
                        fl.push(flight(j.view(), &ankles, &fc)?);
                        cd.push(cadence(j.view(), &ankles, tm.fps(), &fc)?.touchdowns_per_second);
                    }
                }
            }
            if let Some((f, c)) = keep {
                f.extend(fl);
                c.extend(cd);
            }
            Ok(mean(&errs))
        };
        for (pi, (tw, tj)) in pairs.iter().enumerate() {
            let in_sub = chosen.contains(&pi);
            let nf = NearestFrame::fit(tw.view(), tj.view())?;
            let pr = PcaRidge::fit(tw.view(), tj.view(), 8, 1e-3)?;
            let kr = KernelRidge::fit(tw.view(), tj.view(), 1e-3)?;
            let maps: [&PoseFn; 4] =
                [&|_w| Ok(tj.clone()), &|w| Ok(nf.predict(w)?), &|w| Ok(pr.predict(w)?), &|w| {
                    Ok(kr.predict(w)?)
                }];
            for (mi, map) in maps.iter().enumerate() {
                let (f, c) = (&mut flights[mi], &mut cad[mi]);
                let e = evaluate(*map, if in_sub { Some((f, c)) } else { None })?;
                all_pairs[mi].push((fi, e));
                if in_sub {
                    sub[mi].push((fi, e));
                }
            }
            if in_sub {
                let t = Instant::now();
                let model = config.fit(&TrainingSet::new(tw.clone()), Some(tj.view()))?;
                fit_secs.push(t.elapsed().as_secs_f64());
                let (f, c) = (&mut flights[4], &mut cad[4]);
                let e = evaluate(&|w| Ok(model.transfer(w)?), Some((f, c)))?;
                sub[4].push((fi, e));
                let mut line = String::new();
                for (vi, &(_, cost, start)) in variants.iter().enumerate() {
                    let mi = 5 + vi;
                    let (f, c) = (&mut flights[mi], &mut cad[mi]);
                    let ev = evaluate(
                        &|w| Ok(model.transfer_searched(w, proj_iters, cost, start)?),
                        Some((f, c)),
                    )?;
                    sub[mi].push((fi, ev));
                    let _ = write!(line, " {ev:.1}");
                }
                eprintln!(
                    "[{:>6.1}s] fold {jog} pair {pi}/{}: oracle {:.1} NF {:.1} PCA {:.1} KR {:.1} IDRPPO {:.1} projections{line} ({:.2} s)",
                    clock.elapsed().as_secs_f64(),
                    pairs.len(),
                    sub[0].last().unwrap().1,
                    sub[1].last().unwrap().1,
                    sub[2].last().unwrap().1,
                    sub[3].last().unwrap().1,
                    e,
                    fit_secs.last().unwrap()
                );
            }
        }
        if stack {
            // One pair per training jog (its first cycle with the first walk cycle of its fold), stacked.
            let mut ws = Vec::new();
            let mut js = Vec::new();
            for (fj, (_, oj, ow)) in folds.iter().enumerate() {
                if fj == fi {
                    continue;
                }
                for (k, jc) in oj.cycles.iter().enumerate() {
                    let wc = &ow[k % ow.len()].cycles[0];
                    ws.push(wc.data.select(Axis(1), walk_ch.kept()));
                    js.push(jc.data.select(Axis(1), jog_ch.kept()));
                }
            }
            let starts: Vec<usize> = (0..ws.len()).map(|k| k * N).collect();
            let wv: Vec<_> = ws.iter().map(|a| a.view()).collect();
            let jv: Vec<_> = js.iter().map(|a| a.view()).collect();
            let w_all = ndarray::concatenate(Axis(0), &wv)?;
            let j_all = ndarray::concatenate(Axis(0), &jv)?;
            let t = Instant::now();
            let model = config
                .fit(&TrainingSet::new(w_all.clone()).with_segments(starts), Some(j_all.view()))?;
            let secs = t.elapsed().as_secs_f64();
            let nf = NearestFrame::fit(w_all.view(), j_all.view())?;
            let pr = PcaRidge::fit(w_all.view(), j_all.view(), 8, 1e-3)?;
            let kr = KernelRidge::fit(w_all.view(), j_all.view(), 1e-3)?;
            // Oracle for stacked training: the mean of the training jogs at the same phase.
            let mut mean_jog = Array2::<f64>::zeros((N, j_all.ncols()));
            for j in &js {
                mean_jog += j;
            }
            mean_jog /= js.len() as f64;
            let mut maps: Vec<Box<PoseFn>> = vec![
                Box::new(|_w| Ok(mean_jog.clone())),
                Box::new(|w| Ok(nf.predict(w)?)),
                Box::new(|w| Ok(pr.predict(w)?)),
                Box::new(|w| Ok(kr.predict(w)?)),
                Box::new(|w| Ok(model.transfer(w)?)),
            ];
            for &(_, cost, start) in &variants {
                let model = &model;
                maps.push(Box::new(move |w| {
                    Ok(model.transfer_searched(w, proj_iters, cost, start)?)
                }));
            }
            let mut line = format!(
                "[{:>6.1}s] fold {jog} stacked ({} pairs, {} frames, fit {secs:.1} s):",
                clock.elapsed().as_secs_f64(),
                ws.len(),
                w_all.nrows()
            );
            for (mi, map) in maps.iter().enumerate() {
                let e = evaluate(map.as_ref(), None)?;
                stacked[mi].push((fi, e));
                let _ = write!(line, " {} {e:.1}", names[mi]);
            }
            eprintln!("{line}");
        }
    }

    let mut md = String::new();
    let _ = writeln!(md, "{log}");
    let table = |md: &mut String, title: &str, rows: &[Vec<(usize, f64)>], k: usize| {
        let _ = writeln!(md, "\n{title}\n\n| method | mean mm | sd | n pairs | folds won vs NF | pairs won vs NF | pairs won vs KR |\n|---|---|---|---|---|---|---|");
        for mi in 0..k {
            let v: Vec<f64> = rows[mi].iter().map(|p| p.1).collect();
            if v.is_empty() {
                continue;
            }
            let wins = |o: usize| rows[mi].iter().zip(&rows[o]).filter(|(a, b)| a.1 < b.1).count();
            let fold_wins = (0..8)
                .filter(|&f| {
                    let a: Vec<f64> = rows[mi].iter().filter(|p| p.0 == f).map(|p| p.1).collect();
                    let b: Vec<f64> = rows[1].iter().filter(|p| p.0 == f).map(|p| p.1).collect();
                    !a.is_empty() && mean(&a) < mean(&b)
                })
                .count();
            let _ = writeln!(
                md,
                "| {} | {:.1} | {:.1} | {} | {}/8 | {}/{} | {}/{} |",
                names[mi],
                mean(&v),
                sd(&v),
                v.len(),
                fold_wins,
                wins(1),
                v.len(),
                wins(3),
                v.len()
            );
        }
    };
    table(&mut md, "Every training pair, one pair at a time (baselines):", &all_pairs, 4);
    table(&mut md, &format!("The deterministic subsample ({pairs_per_fold} pairs per fold, every k-th pair), one pair at a time, every method:"), &sub, m_all);
    if stack {
        table(&mut md, "One model per fold on one pair per training jog stacked as segments (oracle = mean training jog at the same phase):", &stacked, m_all);
    }
    let nf = mean(&sub[1].iter().map(|p| p.1).collect::<Vec<_>>());
    let or = mean(&sub[0].iter().map(|p| p.1).collect::<Vec<_>>());
    let id = mean(&sub[4].iter().map(|p| p.1).collect::<Vec<_>>());
    let share =
        |mi: usize| (nf - mean(&sub[mi].iter().map(|p| p.1).collect::<Vec<_>>())) / (nf - or);
    let _ = write!(md, "\nShare of the nearest-frame-to-oracle gap closed (subsample; negative = worse than nearest frame): {:.2} by the paper's g", (nf - id) / (nf - or));
    for (vi, v) in variants.iter().enumerate() {
        let _ = write!(md, "; {:.2} by {}", share(5 + vi), v.0);
    }
    let _ = writeln!(md, " ({proj_iters} L-BFGS steps).");
    let _ = writeln!(md, "\nPlausibility of predicted running (subsample; flight = both feet joints ({feet_env}) > 30 mm above its own lowest height in the cycle; true test jogs: flight {:.2} [{:.2}, {:.2}]):\n", mean(&truth_flight), truth_flight.iter().cloned().fold(f64::INFINITY, f64::min), truth_flight.iter().cloned().fold(0.0, f64::max));
    let _ = writeln!(md, "| method | flight share mean | min | max | cycles with flight in 0.25-0.36 | cycles with any flight | touch-downs / s |\n|---|---|---|---|---|---|---|");
    for mi in 0..m_all {
        let f = &flights[mi];
        if f.is_empty() {
            continue;
        }
        let inr = f.iter().filter(|&&x| (0.25..=0.36).contains(&x)).count();
        let any = f.iter().filter(|&&x| x > 0.0).count();
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {:.2} | {}/{} | {}/{} | {:.2} |",
            names[mi],
            mean(f),
            f.iter().cloned().fold(f64::INFINITY, f64::min),
            f.iter().cloned().fold(0.0, f64::max),
            inr,
            f.len(),
            any,
            f.len(),
            mean(&cad[mi])
        );
    }
    let _ = writeln!(
        md,
        "\nIDRPPO fit time per pair: {:.2} s mean; total run {:.0} s.",
        mean(&fit_secs),
        clock.elapsed().as_secs_f64()
    );
    std::fs::write(outdir.join("transfer.md"), &md)?;
    println!("{md}");
    Ok(())
}
