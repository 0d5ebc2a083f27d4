//! What `FillMethod::Auto` decided on the gaps of the gap-filling protocol
//! (docs/results.md section 1.4, the same seeded gaps), gap by gap: the candidate, the
//! errors it measured on its simulated gaps, and the real errors of auto, the spline,
//! linear interpolation and auto's model candidate alone (the truth is read only to
//! score, after the fills).
//!
//! ```text
//! cargo run --release --example auto_decisions -- [--subject 16] [--lengths 5,45]
//!     [--gaps 20] [--seed 2021] [--fallbacks blend,ends,linear]
//! ```
//!
//! `--fallbacks` adds auto with those long-gap fallbacks
//! (`AutoFillBuilder::long_gap_fallback`) as further columns.

use std::ops::Range;

use idrppo::eval::protocol::{hide_gaps, plan_for, score_gap, GapfillOptions, Subject};
use idrppo::fill::{AutoFill, FillMethod, Filler, Gaps, MethodUsed};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::Motion;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let subject = value(&args, "--subject").unwrap_or("16");
    let subject = Subject::from_number(subject).ok_or("unknown subject")?;
    let lengths: Vec<usize> = value(&args, "--lengths")
        .unwrap_or("5")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    // The protocol's plan (every length, so the gaps are the tables' own), then the
    // lengths asked for.
    let options = GapfillOptions {
        gaps_per_length: value(&args, "--gaps").unwrap_or("20").parse()?,
        seed: value(&args, "--seed").unwrap_or("2021").parse()?,
        ..GapfillOptions::default()
    };
    let takes = subject.walks(None)?;
    let plan = plan_for(&takes, &options)?;
    let methods = [
        ("spline", Filler::builder().method(FillMethod::Spline).build()?),
        ("linear", Filler::builder().method(FillMethod::Linear).build()?),
        ("model", Filler::builder().method(FillMethod::Model(AutoFill::default_model()?)).build()?),
    ];
    let auto = Filler::builder().method(FillMethod::Auto(AutoFill::default())).build()?;
    let mut variants = Vec::new();
    for key in value(&args, "--fallbacks").unwrap_or("").split(',').filter(|k| !k.is_empty()) {
        let m = match key {
            "linear" => MethodUsed::Linear,
            "spline" => MethodUsed::Spline,
            "blend" => MethodUsed::Blend,
            "model" => MethodUsed::Model,
            "ends" => MethodUsed::ModelMatchedEnds,
            "mean" => MethodUsed::ModelLinearMean,
            _ => return Err(format!("unknown fallback {key}").into()),
        };
        let a = AutoFill::builder().long_gap_fallback(m).build()?;
        variants.push((key, Filler::builder().method(FillMethod::Auto(a)).build()?));
    }
    let cols = 5 + variants.len();
    let mut names: Vec<&str> = variants.iter().map(|v| v.0).collect();
    names.push("mean(model, linear)");
    println!(
        "take gap chose | measured lin/spl/blend/model/ends (sims) | real auto spline linear model {names:?}"
    );
    let mut sums = std::collections::BTreeMap::<usize, (Vec<f64>, usize)>::new();
    for gap in plan.gaps.iter().filter(|g| lengths.contains(&g.length())) {
        let take = &takes[gap.take];
        let truth = joint_positions_mm(&take.motion)?;
        let ranges: [Range<usize>; 1] = [gap.frames.clone()];
        let hidden = hide_gaps(&take.motion, &ranges)?;
        let gaps = Gaps::new(hidden.n_frames(), &ranges)?;
        let score = |m: &Motion| score_gap(m, &truth, gap).map(|s| s.absolute_mm);
        let out = auto.fill(&hidden, &gaps)?;
        let mut real = vec![score(&out.motion)?];
        let mut fills = Vec::new();
        for (_, f) in methods.iter().chain(&variants) {
            let m = f.fill(&hidden, &gaps)?.motion;
            real.push(score(&m)?);
            fills.push(m);
        }
        // The channel-wise mean of the model's and linear interpolation's fills.
        let mean = (fills[1].data().to_owned() + fills[2].data()) * 0.5;
        real.push(score(&fills[2].with_data(mean)?)?);
        let r = &out.report.gaps[0];
        let a = r.auto.as_ref().ok_or("no auto report")?;
        let measured = a.errors.map_or("fallback".to_string(), |e| {
            format!(
                "{:6.1} {:6.1} {:6.1} {:6.1} {:6.1} ({})",
                e.linear,
                e.spline,
                e.blend,
                e.model,
                e.model_ends,
                a.simulated.len()
            )
        });
        println!(
            "{} {:?} {:?} | {measured} | {}",
            take.name,
            gap.frames,
            r.method,
            real.iter().map(|v| format!("{v:6.1}")).collect::<Vec<_>>().join(" ")
        );
        let e = sums.entry(gap.length()).or_insert((vec![0.0; cols], 0));
        e.0.iter_mut().zip(&real).for_each(|(s, v)| *s += v);
        e.1 += 1;
    }
    for (len, (s, n)) in sums {
        let m: Vec<f64> = s.iter().map(|v| v / n as f64).collect();
        println!(
            "L={len} ({n} gaps): auto {:.1} spline {:.1} linear {:.1} model {:.1} {names:?} {:.1?}",
            m[0],
            m[1],
            m[2],
            m[3],
            &m[4..]
        );
    }
    Ok(())
}
