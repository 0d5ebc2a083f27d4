//! The auto method's candidates, how each is written into a gap, and the decision
//! among their measured errors (the lowest, unless a simpler candidate is within the
//! noise of the simulations).

use std::ops::Range;

use ndarray::Array2;

use super::super::MethodUsed;

/// The candidates, simplest first: the order in which the tie rule prefers them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Candidate {
    Linear,
    Spline,
    Blend,
    Model,
    ModelEnds,
    /// Not validated: the fallback's hedge of a long gap ([`MethodUsed::ModelLinearMean`]).
    Hedge,
}

/// Number of validated candidates.
pub(super) const N: usize = 5;

impl Candidate {
    pub(super) const ALL: [Candidate; N] = [
        Candidate::Linear,
        Candidate::Spline,
        Candidate::Blend,
        Candidate::Model,
        Candidate::ModelEnds,
    ];
    pub(super) fn used(self) -> MethodUsed {
        match self {
            Candidate::Linear => MethodUsed::Linear,
            Candidate::Spline => MethodUsed::Spline,
            Candidate::Blend => MethodUsed::Blend,
            Candidate::Model => MethodUsed::Model,
            Candidate::ModelEnds => MethodUsed::ModelMatchedEnds,
            Candidate::Hedge => MethodUsed::ModelLinearMean,
        }
    }
    /// The candidate that fills as `method` does.
    pub(super) fn of(method: MethodUsed) -> Candidate {
        match method {
            MethodUsed::Linear => Candidate::Linear,
            MethodUsed::Spline => Candidate::Spline,
            MethodUsed::Blend => Candidate::Blend,
            MethodUsed::Model => Candidate::Model,
            MethodUsed::ModelMatchedEnds => Candidate::ModelEnds,
            MethodUsed::ModelLinearMean => Candidate::Hedge,
        }
    }
    /// True when the candidate needs the window's model fit.
    pub(super) fn needs_model(self) -> bool {
        !matches!(self, Candidate::Linear | Candidate::Spline)
    }
}

/// Errors this close are equal (rounding of exact fills).
const NUMERICAL_NOISE: f64 = 1e-9;

/// Mean of each candidate's per-simulation errors.
pub(super) fn means(errors: &[[f64; N]]) -> [f64; N] {
    let n = errors.len().max(1) as f64;
    std::array::from_fn(|c| errors.iter().map(|e| e[c]).sum::<f64>() / n)
}

/// The candidate to use from the per-simulation errors (`errors[i][c]`, mean error per
/// frame of simulated gap `i` under candidate `c`, at least one simulation): the lowest
/// mean, unless a simpler candidate's mean is above it by no more than `tolerance` times
/// the lowest (or [`NUMERICAL_NOISE`]), then the simplest such. (A rule on the standard
/// error of the paired differences was tried: with three simulations it sent too many
/// 10-30 frame gaps to the spline, docs/results.md section 1.4.)
pub(super) fn decide(errors: &[[f64; N]], tolerance: f64) -> Candidate {
    let m = means(errors);
    let best = (0..N).fold(0, |k, c| if m[c] < m[k] { c } else { k });
    let noise = (tolerance * m[best]).max(NUMERICAL_NOISE);
    let simpler = (0..best).find(|&c| m[c] - m[best] <= noise);
    Candidate::ALL[simpler.unwrap_or(best)]
}

/// The filled data each candidate draws from (whole-take rows).
pub(super) struct Sources<'a> {
    pub linear: &'a Array2<f64>,
    pub spline: &'a Array2<f64>,
    pub model: &'a Array2<f64>,
    /// The model with its ends matched ([`match_ends`]).
    pub ends: &'a Array2<f64>,
}

/// The blend's weight of the model at frame `t` of `gap` with a ramp of `ramp` frames.
fn blend_weight(gap: &Range<usize>, t: usize, ramp: usize) -> f64 {
    let d = (t + 1 - gap.start).min(gap.end - t) as f64;
    let x = (d / ramp.max(1) as f64).min(1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Write the `choice` fill of `gap` into `out`, channels `cols`; `ramp` is the blend's
/// ramp in frames.
pub(super) fn write_from(
    choice: Candidate,
    gap: &Range<usize>,
    cols: &[usize],
    ramp: usize,
    src: &Sources,
    out: &mut Array2<f64>,
) {
    for t in gap.clone() {
        for &c in cols {
            out[[t, c]] = match choice {
                Candidate::Linear => src.linear[[t, c]],
                Candidate::Spline => src.spline[[t, c]],
                Candidate::Model => src.model[[t, c]],
                Candidate::ModelEnds => src.ends[[t, c]],
                Candidate::Hedge => 0.5 * (src.model[[t, c]] + src.linear[[t, c]]),
                Candidate::Blend => {
                    let (s, m) = (src.spline[[t, c]], src.model[[t, c]]);
                    s + blend_weight(gap, t, ramp) * (m - s)
                }
            };
        }
    }
}

/// Cubic Hermite basis of the value at 0 (1 at 0, 0 with zero slope at 1).
fn h00(u: f64) -> f64 {
    (2.0 * u - 3.0) * u * u + 1.0
}

/// Cubic Hermite basis of the slope at 0 (slope 1 at 0, 0 with zero slope at 1).
fn h10(u: f64) -> f64 {
    ((u - 2.0) * u + 1.0) * u
}

/// Make the fill of `gap` in `data` join its neighbours smoothly, as a spline does:
/// the fill, extended one frame past each end (linearly from its first or last two
/// frames), is moved onto the neighbour's value with the neighbour's velocity (one-sided
/// difference; none when the neighbour is the take's edge) by a cubic Hermite correction
/// that fades to zero with zero slope within `ramp` frames of that end (at most the
/// gap's length plus one, so each end's condition holds exactly). Gaps shorter than two
/// frames and ends at the take's edges are left as they are.
pub(super) fn match_ends(data: &mut Array2<f64>, gap: &Range<usize>, cols: &[usize], ramp: usize) {
    let (a, b, n) = (gap.start, gap.end, data.nrows());
    let m = b.saturating_sub(a);
    if m < 2 || ramp == 0 || b > n {
        return;
    }
    let r = ramp.min(m + 1) as f64;
    for &c in cols {
        let mut h = vec![0.0; m];
        if a >= 1 {
            let (m0, m1) = (data[[a, c]], data[[a + 1, c]]);
            let y = data[[a - 1, c]];
            let d = y - (2.0 * m0 - m1);
            let v = if a >= 2 { (y - data[[a - 2, c]]) - (m1 - m0) } else { 0.0 };
            for (i, hi) in h.iter_mut().enumerate() {
                let u = (i + 1) as f64 / r;
                if u < 1.0 {
                    *hi += d * h00(u) + r * v * h10(u);
                }
            }
        }
        if b < n {
            let (m1, m0) = (data[[b - 1, c]], data[[b - 2, c]]);
            let y = data[[b, c]];
            let d = y - (2.0 * m1 - m0);
            let v = if b + 1 < n { (data[[b + 1, c]] - y) - (m1 - m0) } else { 0.0 };
            for (i, hi) in h.iter_mut().enumerate() {
                let u = (m - i) as f64 / r;
                if u < 1.0 {
                    *hi += d * h00(u) - r * v * h10(u);
                }
            }
        }
        for (i, hi) in h.iter().enumerate() {
            data[[a + i, c]] += hi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tie_rule_prefers_the_simpler_candidate_within_the_noise() {
        // Spline 10, blend 9.9: within 3 % -> spline.
        let e = [[20.0, 10.0, 9.9, 15.0, 15.0], [20.0, 10.0, 9.9, 15.0, 15.0]];
        assert_eq!(decide(&e, 0.03), Candidate::Spline);
        // Model clearly best on every simulation -> model.
        let e = [[50.0, 60.0, 40.0, 20.0, 21.0], [55.0, 65.0, 45.0, 22.0, 23.0]];
        assert_eq!(decide(&e, 0.03), Candidate::Model);
        // The model better on average, if only by 4 %: the model; with a tolerance of
        // 5 % the blend (within it, and simpler), with 20 % the spline.
        let e = [[30.0, 10.0, 9.4, 8.0, 9.5], [30.0, 10.0, 9.4, 10.0, 9.5]];
        assert_eq!(decide(&e, 0.03), Candidate::Model);
        assert_eq!(decide(&e, 0.05), Candidate::Blend);
        assert_eq!(decide(&e, 0.2), Candidate::Spline);
        // Linear is a candidate of its own.
        let e = [[5.0, 10.0, 9.0, 8.0, 8.0], [5.5, 11.0, 9.5, 9.0, 9.0]];
        assert_eq!(decide(&e, 0.03), Candidate::Linear);
    }

    #[test]
    fn matched_ends_meet_position_and_velocity_of_the_neighbours() {
        // Observed: a line of slope 1; the fill: a constant offset by 5 with slope 0.
        let n = 30;
        let mut d = Array2::from_shape_fn((n, 1), |(t, _)| t as f64);
        let gap = 10..20;
        for t in gap.clone() {
            d[[t, 0]] = 5.0 + 10.0;
        }
        match_ends(&mut d, &gap, &[0], 4);
        // Extended past the ends the corrected fill lands on the neighbours with their
        // slope: first frames continue the line, the middle keeps the model's values.
        assert!((d[[10, 0]] - 10.0).abs() < 1.5, "{}", d[[10, 0]]);
        assert!((d[[19, 0]] - 19.0).abs() < 1.5, "{}", d[[19, 0]]);
        assert!((d[[14, 0]] - 15.0).abs() < 1e-12 && (d[[15, 0]] - 15.0).abs() < 1e-12);
        // A fill already on the line is left unchanged.
        let mut line = Array2::from_shape_fn((n, 1), |(t, _)| 2.0 * t as f64);
        let before = line.clone();
        match_ends(&mut line, &gap, &[0], 6);
        assert!((&line - &before).iter().all(|v| v.abs() < 1e-9));
    }
}
