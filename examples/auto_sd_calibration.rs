//! What the calibration of `FillMethod::Auto`'s fallback sd did on the gaps of the
//! gap-filling protocol (docs/results.md 1.10, the same seeded gaps), gap by gap: the
//! chosen candidate, whether the gap fell back (no simulated gap of its own length
//! fitted), its calibration gaps and factor (`AutoReport::sd_calibration`, `sd_scale`),
//! and the share of the gap's entries with an sd that lie within 1.96 sd of the truth,
//! with the calibrated sd and with the model's own (the calibrated sd divided by the
//! factor); then per length the pooled shares. The truth is read only to score, after
//! the fill.
//!
//! ```text
//! IDRPPO_SHARED=/work/shared cargo run --release --example auto_sd_calibration -- \
//!     [--subject 07] [--lengths 30,45,60]
//! ```

use std::collections::BTreeMap;
use std::ops::Range;

use idrppo::eval::protocol::{hide_gaps, plan_for, GapfillOptions, Subject};
use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, Gaps};
use idrppo::motion::Motion;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

/// Entries of `frames` with a positive sd, and those within 1.96 sd of the truth with
/// the sd as filled and with it divided by `scale` (angles modulo 360).
fn band(out: &Filled, truth: &Motion, frames: Range<usize>, scale: f64) -> [usize; 3] {
    let sd = out.sd.as_ref().expect("an auto fill carries an sd");
    let rotations = truth.rotation_channels();
    let mut n = [0; 3];
    for t in frames {
        for c in (0..sd.ncols()).filter(|&c| sd[[t, c]] > 0.0) {
            let mut e = out.motion.data()[[t, c]] - truth.data()[[t, c]];
            if rotations.contains(&c) {
                e = (e + 180.0).rem_euclid(360.0) - 180.0;
            }
            let z = e.abs() / sd[[t, c]];
            n[0] += 1;
            n[1] += usize::from(z <= 1.96);
            n[2] += usize::from(z * scale <= 1.96);
        }
    }
    n
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let subject = value(&args, "--subject").unwrap_or("07");
    let subject = Subject::from_number(subject).ok_or("unknown subject")?;
    let lengths: Vec<usize> = value(&args, "--lengths")
        .unwrap_or("30,45,60")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let takes = subject.walks(None)?;
    let plan = plan_for(&takes, &GapfillOptions::default())?;
    let auto = Filler::builder().method(FillMethod::Auto(AutoFill::default())).build()?;
    println!(
        "take gap method fallback calibration-gaps factor | in 95 % band: calibrated, model's own"
    );
    let mut sums = BTreeMap::<usize, ([usize; 3], Vec<f64>)>::new();
    for gap in plan.gaps.iter().filter(|g| lengths.contains(&g.length())) {
        let take = &takes[gap.take];
        let ranges: [Range<usize>; 1] = [gap.frames.clone()];
        let hidden = hide_gaps(&take.motion, &ranges)?;
        let out = auto.fill(&hidden, &Gaps::new(hidden.n_frames(), &ranges)?)?;
        let r = &out.report.gaps[0];
        let a = r.auto.as_ref().ok_or("no auto report")?;
        let scale = a.sd_scale.unwrap_or(1.0);
        let b = band(&out, &take.motion, gap.frames.clone(), scale);
        let share = |k: usize| 100.0 * b[k] as f64 / b[0].max(1) as f64;
        println!(
            "{} {:?} {:?} {} {:?} {:?} | {:.1} {:.1}",
            take.name,
            gap.frames,
            r.method,
            a.fallback,
            a.sd_calibration,
            a.sd_scale,
            share(1),
            share(2)
        );
        let e = sums.entry(gap.length()).or_insert(([0; 3], Vec::new()));
        (0..3).for_each(|k| e.0[k] += b[k]);
        e.1.extend(a.sd_scale);
    }
    for (len, (b, mut factors)) in sums {
        factors.sort_by(f64::total_cmp);
        let range = match (factors.first(), factors.last()) {
            (Some(lo), Some(hi)) => {
                format!("{lo:.2}-{hi:.2}, median {:.2}", factors[factors.len() / 2])
            }
            _ => "-".to_string(),
        };
        println!(
            "L={len}: in 95 % band {:.1} % calibrated, {:.1} % the model's own; {} gaps calibrated, factors {range}",
            100.0 * b[1] as f64 / b[0].max(1) as f64,
            100.0 * b[2] as f64 / b[0].max(1) as f64,
            factors.len()
        );
    }
    Ok(())
}
