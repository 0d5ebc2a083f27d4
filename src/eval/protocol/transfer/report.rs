//! The transfer report's tables and comparisons.

use super::{TransferFold, TransferMethod, TransferReport};
use crate::eval::metrics::summarize;
use crate::eval::table::Table;

/// The flight share of the real jogs by the crate's own flight metric (about 0.31-0.44
/// over their cycles, issue 11): a predicted cycle inside it flies like a runner.
pub const FLIGHT_RANGE: std::ops::RangeInclusive<f64> = 0.31..=0.44;

impl TransferReport {
    fn errors(&self, method: TransferMethod, fold: Option<usize>) -> Vec<(usize, usize, f64)> {
        self.scores
            .iter()
            .filter(|s| s.method == method && fold.is_none_or(|f| s.fold == f))
            .map(|s| (s.fold, s.pair, s.error_mm))
            .collect()
    }

    /// Mean error of a method over the pairs of one fold (`None`: not scored there).
    pub fn fold_mean(&self, method: TransferMethod, fold: usize) -> Option<f64> {
        let e = self.errors(method, Some(fold));
        (!e.is_empty()).then(|| e.iter().map(|x| x.2).sum::<f64>() / e.len() as f64)
    }

    /// Pairs where `a` beats `b` (same fold and pair), and pairs both scored.
    pub fn pair_wins(&self, a: TransferMethod, b: TransferMethod) -> (usize, usize) {
        let eb = self.errors(b, None);
        let both: Vec<(f64, f64)> = self
            .errors(a, None)
            .iter()
            .filter_map(|x| eb.iter().find(|y| (y.0, y.1) == (x.0, x.1)).map(|y| (x.2, y.2)))
            .collect();
        (both.iter().filter(|(x, y)| x < y).count(), both.len())
    }

    /// Folds where `a`'s mean beats `b`'s, and folds both scored.
    pub fn fold_wins(&self, a: TransferMethod, b: TransferMethod) -> (usize, usize) {
        let both: Vec<(f64, f64)> = (0..self.folds.len())
            .filter_map(|f| Some((self.fold_mean(a, f)?, self.fold_mean(b, f)?)))
            .collect();
        (both.iter().filter(|(x, y)| x < y).count(), both.len())
    }

    /// The table: per method mean, median and sd over pairs, wins against nearest
    /// frame and kernel ridge, flight of the predicted cycles, fit time.
    pub fn table(&self) -> Table {
        let mut t = Table::new(
            [
                "method",
                "mean mm",
                "median mm",
                "sd",
                "pairs",
                "folds won vs NF",
                "pairs won vs NF",
                "pairs won vs KR",
                "flight mean",
                "cycles with flight 0.31-0.44",
                "fit s",
            ]
            .map(String::from)
            .to_vec(),
        );
        let frac = |(w, n): (usize, usize)| format!("{w}/{n}");
        for &m in &self.methods {
            let pairs = |wn| if m.is_motion_level() { "-".to_string() } else { frac(wn) };
            let e: Vec<f64> = self.errors(m, None).iter().map(|x| x.2).collect();
            let Ok(s) = summarize(&e) else { continue };
            let mine = self.scores.iter().filter(|s| s.method == m);
            let flight: Vec<f64> = mine.clone().flat_map(|s| s.flight.iter().copied()).collect();
            let in_range = flight.iter().filter(|f| FLIGHT_RANGE.contains(*f)).count();
            let secs: Vec<f64> = mine.map(|s| s.seconds).collect();
            t.push(vec![
                m.label().into(),
                format!("{:.1}", s.mean),
                format!("{:.1}", s.median),
                // One score has no spread: say so rather than print 0.0.
                if s.n < 2 { "-".into() } else { format!("{:.1}", s.std) },
                s.n.to_string(),
                frac(self.fold_wins(m, TransferMethod::NearestFrame)),
                pairs(self.pair_wins(m, TransferMethod::NearestFrame)),
                pairs(self.pair_wins(m, TransferMethod::KernelRidge)),
                format!("{:.2}", flight.iter().sum::<f64>() / flight.len().max(1) as f64),
                format!("{in_range}/{}", flight.len()),
                format!("{:.2}", secs.iter().sum::<f64>() / secs.len().max(1) as f64),
            ]);
        }
        t
    }

    /// Per-fold table: one row per fold, the mean error of each method (or the reason
    /// the fold was left out).
    pub fn fold_table(&self) -> Table {
        let mut header = vec!["fold (jog)".to_string()];
        header.extend(self.methods.iter().map(|m| m.label().to_string()));
        let mut t = Table::new(header);
        for (f, name) in self.folds.iter().enumerate() {
            let mut row = vec![name.clone()];
            if let Some(s) = self.skipped.iter().find(|s| s.fold == f) {
                row.push(format!("left out: {}", s.reason));
            } else {
                row.extend(
                    self.methods
                        .iter()
                        .map(|&m| self.fold_mean(m, f).map_or("-".into(), |v| format!("{v:.1}"))),
                );
            }
            t.push(row);
        }
        t
    }

    /// Mean error of a method over every scored pair.
    pub fn mean(&self, method: TransferMethod) -> Option<f64> {
        let e = self.errors(method, None);
        (!e.is_empty()).then(|| e.iter().map(|x| x.2).sum::<f64>() / e.len() as f64)
    }

    /// Share of the nearest-frame-to-oracle gap that `method` closes (1 = as good as
    /// the oracle, 0 = as nearest frame, negative = worse than nearest frame).
    pub fn gap_closed(&self, method: TransferMethod) -> Option<f64> {
        let nf = self.mean(TransferMethod::NearestFrame)?;
        let or = self.mean(TransferMethod::Oracle)?;
        Some((nf - self.mean(method)?) / (nf - or))
    }

    /// The report as markdown: cycles per take, the table, the per-fold table, the
    /// share of the nearest-frame-to-oracle gap closed, the left-out folds and failures.
    pub fn to_markdown(&self, folds: &[TransferFold]) -> String {
        let cycles: Vec<String> = folds
            .iter()
            .map(|f| {
                let w: Vec<String> = f.walks.iter().map(|w| w.cycles.len().to_string()).collect();
                format!("{}: {} / walks {}", f.jog.name, f.jog.cycles.len(), w.join(","))
            })
            .collect();
        let tf = &self.truth_flight;
        let mut md = format!("Cycles per take (jog / walks): {}.\n\n", cycles.join("; "));
        md += &format!(
            "{}\nPer fold (mean mm over its pairs):\n\n{}\n",
            self.table(),
            self.fold_table()
        );
        let closed: Vec<String> = self
            .methods
            .iter()
            .filter_map(|&m| Some(format!("{} {:.2}", m.label(), self.gap_closed(m)?)))
            .collect();
        md +=
            &format!("Share of the nearest-frame-to-oracle gap closed: {}.\n\n", closed.join("; "));
        md += &format!(
            "Flight of the true test jog cycles (both toes > 30 mm above their own lowest height): mean {:.2} over {} cycles.\n\n",
            tf.iter().sum::<f64>() / tf.len().max(1) as f64,
            tf.len()
        );
        md += &self.diagnosis_markdown();
        for s in &self.skipped {
            md += &format!("- fold {} left out: {}\n", self.folds[s.fold], s.reason);
        }
        for (f, p, m, e) in &self.failures {
            md += &format!("- failed: {} on fold {} pair {p}: {e}\n", m.label(), self.folds[*f]);
        }
        md
    }

    /// Per-fold mean error of each method (NaN where not scored): figure series.
    pub fn fold_series(&self) -> Vec<crate::eval::protocol::Series> {
        self.methods
            .iter()
            .map(|&m| {
                let v = (0..self.folds.len()).map(|f| self.fold_mean(m, f).unwrap_or(f64::NAN));
                (m.label().to_string(), v.collect())
            })
            .collect()
    }

    /// What the per-fold methods' errors are made of: per fold the error, the error at
    /// the best phase shift, the predicted and true cycle lengths and the flight of each
    /// predicted cycle; per method the joints with the largest error.
    pub fn diagnosis_markdown(&self) -> String {
        let mut md = String::new();
        for &m in &self.methods {
            let mine: Vec<_> = self
                .scores
                .iter()
                .filter(|s| s.method == m)
                .filter_map(|s| Some((s, s.diagnosis.as_ref()?)))
                .collect();
            if mine.is_empty() {
                continue;
            }
            let mut t = Table::new(
                [
                    "fold",
                    "mm",
                    "mm at best phase shift",
                    "mean shift (frames of the resampled cycle)",
                    "true cycle frames",
                    "predicted cycle frames",
                    "flight per predicted cycle",
                ]
                .map(String::from)
                .to_vec(),
            );
            let list = |v: &[f64], p: usize| {
                v.iter().map(|x| format!("{x:.p$}")).collect::<Vec<_>>().join(" ")
            };
            let mut joints = vec![0.0; mine[0].1.joint_mm.len()];
            for (s, d) in &mine {
                joints.iter_mut().zip(&d.joint_mm).for_each(|(a, b)| *a += b / mine.len() as f64);
                t.push(vec![
                    self.folds[s.fold].clone(),
                    format!("{:.1}", s.error_mm),
                    format!("{:.1}", d.best_shift_mm),
                    format!("{:+.1}", d.mean_shift),
                    list(&d.truth_frames, 1),
                    list(&d.cycle_frames, 1),
                    list(&s.flight, 2),
                ]);
            }
            let names = &mine[0].1.joints;
            let mut order: Vec<usize> = (0..joints.len()).collect();
            order.sort_by(|&a, &b| joints[b].total_cmp(&joints[a]));
            let worst: Vec<String> = order
                .iter()
                .take(8)
                .map(|&j| format!("{} {:.1}", names.get(j).map_or("?", |n| n.as_str()), joints[j]))
                .collect();
            md += &format!(
                "Diagnosis, {}:\n\n{}\nLargest mean root-relative error per joint (mm, over folds): {}.\n\n",
                m.label(),
                t,
                worst.join(", ")
            );
        }
        md
    }
}
