//! Several fits per gap, and what could choose among them without the truth (issue 11,
//! docs/results.md 1.9): on the gap-filling protocol's gaps (seed 2021, the tables' own
//! plan), each gap is filled by `Idrppo::improved()` with and without the session's
//! other takes (as the protocol's `improved-takes`) and from several seeded starts
//! (`IdrppoBuilder::restarts(1).first_restart(k)`). For each candidate it prints the
//! error against the truth (mm; read only to score), the final objective (comparable
//! between fits of the same data only) and the end mismatch, a criterion computed from
//! the filled and the observed frames only ([`idrppo::fill::end_mismatch`]).
//!
//! ```text
//! IDRPPO_SHARED=/work/shared cargo run --release --example fit_choice -- [--subject 35]
//!     [--lengths 15,30] [--gaps 20] [--starts 3] [--only 35_07:66]
//! ```
//!
//! The last lines compare choosing rules: the first start, the lowest objective among
//! the starts (per data), the lowest end mismatch among every candidate, and the best
//! candidate (an oracle, the truth's choice, for reference only).

use std::ops::Range;

use idrppo::eval::protocol::{
    hide_gaps, plan_for, score_gap, session_takes, GapfillOptions, Subject,
};
use idrppo::fill::{end_mismatch, FillMethod, Filler, Gaps};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::Idrppo;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

/// One candidate's numbers on one gap.
struct Candidate {
    takes: bool,
    start: usize,
    error: f64,
    objective: f64,
    mismatch: f64,
}

/// The filler of one candidate: start `k`, learning from `takes` when given.
fn filler(k: usize, takes: Option<Vec<idrppo::motion::Motion>>) -> Res<Filler> {
    let config = Idrppo::improved().restarts(1).first_restart(k).build()?;
    let b = Filler::builder().method(FillMethod::Model(config));
    Ok(match takes {
        Some(t) => b.training_takes(t),
        None => b,
    }
    .build()?)
}

/// Index of the smallest `key` among `c` filtered by `keep`.
fn argmin(c: &[Candidate], keep: impl Fn(&Candidate) -> bool, key: fn(&Candidate) -> f64) -> usize {
    (0..c.len())
        .filter(|&i| keep(&c[i]))
        .min_by(|&a, &b| key(&c[a]).total_cmp(&key(&c[b])))
        .unwrap_or(0)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let subject =
        Subject::from_number(value(&args, "--subject").unwrap_or("35")).ok_or("subject")?;
    let lengths: Vec<usize> = value(&args, "--lengths")
        .unwrap_or("15,30")
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let starts: usize = value(&args, "--starts").unwrap_or("3").parse()?;
    let only = value(&args, "--only");
    let options = GapfillOptions {
        gaps_per_length: value(&args, "--gaps").unwrap_or("20").parse()?,
        ..GapfillOptions::default()
    };
    let takes = subject.walks(None)?;
    let plan = plan_for(&takes, &options)?;
    // rule name -> (sum of errors, count) per length
    let rules = [
        "first start alone",
        "first start + takes",
        "lowest objective (takes)",
        "lowest mismatch",
        "oracle",
    ];
    let mut sums = std::collections::BTreeMap::<usize, [f64; 5]>::new();
    let mut counts = std::collections::BTreeMap::<usize, usize>::new();
    println!("take\tgap\ttakes\tstart\terror_mm\tobjective\tend_mismatch");
    for gap in plan.gaps.iter().filter(|g| lengths.contains(&g.length())) {
        let take = &takes[gap.take];
        let tag = format!("{}:{}", take.name, gap.frames.start);
        if only.is_some_and(|o| o != tag) {
            continue;
        }
        let truth = joint_positions_mm(&take.motion)?;
        let ranges: [Range<usize>; 1] = [gap.frames.clone()];
        let hidden = hide_gaps(&take.motion, &ranges)?;
        let gaps = Gaps::new(hidden.n_frames(), &ranges)?;
        let others = session_takes(&takes, take, gap.take + 1, options.session_frames);
        let mut cands = Vec::new();
        for with_takes in [false, true] {
            for k in 0..starts {
                let f = filler(k, with_takes.then(|| others.clone()))?;
                let out = match f.fill(&hidden, &gaps) {
                    Ok(o) => o,
                    Err(e) => {
                        eprintln!("{tag} takes {with_takes} start {k}: {e}");
                        continue;
                    }
                };
                let error = score_gap(&out.motion, &truth, gap)?.absolute_mm;
                let objective = out.report.gaps[0].objective.unwrap_or(f64::NAN);
                let mismatch = end_mismatch(&out.motion, &gap.frames)?;
                println!(
                    "{}\t{:?}\t{with_takes}\t{k}\t{error:.1}\t{objective:.1}\t{mismatch:.3}",
                    take.name, gap.frames
                );
                cands.push(Candidate { takes: with_takes, start: k, error, objective, mismatch });
            }
        }
        // Every rule needs both first starts: a gap where one failed is left out (said).
        if ![false, true].iter().all(|&t| cands.iter().any(|c| c.takes == t && c.start == 0)) {
            println!("# {tag}: a first start failed, gap left out of the sums");
            continue;
        }
        let first_alone = argmin(&cands, |c| !c.takes && c.start == 0, |c| c.error);
        let first_takes = argmin(&cands, |c| c.takes && c.start == 0, |c| c.error);
        let obj = argmin(&cands, |c| c.takes, |c| c.objective);
        let mis = argmin(&cands, |_| true, |c| c.mismatch);
        let oracle = argmin(&cands, |_| true, |c| c.error);
        let picks = [first_alone, first_takes, obj, mis, oracle];
        let s = sums.entry(gap.length()).or_insert([0.0; 5]);
        for (acc, &i) in s.iter_mut().zip(&picks) {
            *acc += cands[i].error;
        }
        *counts.entry(gap.length()).or_insert(0) += 1;
        println!(
            "# {tag} len {}: picks error {:?}",
            gap.length(),
            picks.iter().map(|&i| format!("{:.1}", cands[i].error)).collect::<Vec<_>>()
        );
    }
    for (len, s) in &sums {
        let n = counts[len] as f64;
        let cells: Vec<String> =
            rules.iter().zip(s).map(|(r, v)| format!("{r} {:.1}", v / n)).collect();
        println!("## length {len} ({n} gaps), mean mm: {}", cells.join(" | "));
    }
    Ok(())
}
