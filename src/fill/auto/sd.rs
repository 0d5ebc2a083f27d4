//! The auto method's predictive sd: empirical, from the errors its chosen candidate made
//! on the simulated gaps of the real gap's length (the take's own observed frames), as
//! a per-channel level times a profile over the relative position in the gap.

use ndarray::Array2;

/// Exponents `a` of the profile family `(4 u (1 - u))^a` tried by [`empirical_sd`]: 0 is
/// flat, 1 the variance of a Brownian bridge, 2 and more an error that is pinned with
/// its slope at both ends (spline- and model-like fills of smooth motion).
const EXPONENTS: [f64; 9] = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0];

/// The sd of a gap of `len` frames (`len` x channels) from `residuals`, the chosen
/// candidate's errors (fill minus hidden truth, channel units) on simulated gaps of the
/// same length, each `len` x channels. Channel `k`'s level `r_k` is its RMS error over
/// all simulated entries; the profile over relative position `u = (i + 1) / (len + 1)`
/// is the member of `(4 u (1 - u))^a` (normalised to a mean square of 1 over the gap)
/// that best fits, by least squares, the squared errors pooled over simulations and
/// channels (each divided by `r_k^2`): a few simulations give too few values per frame
/// for a free profile, and pooling over channels keeps the shape stable. The sd is
/// `r_k` times the profile: 0 for a channel every simulation filled exactly. `None`
/// without residuals or when their shapes disagree.
pub(super) fn empirical_sd(residuals: &[&Array2<f64>]) -> Option<Array2<f64>> {
    let first = residuals.first()?;
    let (len, d) = first.dim();
    if len == 0 || residuals.iter().any(|r| r.dim() != (len, d)) {
        return None;
    }
    let level: Vec<f64> = (0..d)
        .map(|k| {
            let ss: f64 = residuals.iter().flat_map(|r| r.column(k).to_vec()).map(|e| e * e).sum();
            (ss / (len * residuals.len()) as f64).sqrt()
        })
        .collect();
    let pooled = pooled_profile(residuals, &level);
    let profile = best_profile(&pooled);
    Some(Array2::from_shape_fn((len, d), |(i, k)| level[k] * profile[i].sqrt()))
}

/// Mean over simulations and channels (of positive level) of the squared error divided
/// by the channel's squared level, per frame of the gap (1 everywhere when no channel
/// has a positive level).
fn pooled_profile(residuals: &[&Array2<f64>], level: &[f64]) -> Vec<f64> {
    let len = residuals[0].nrows();
    let live: Vec<usize> = (0..level.len()).filter(|&k| level[k] > 0.0).collect();
    if live.is_empty() {
        return vec![1.0; len];
    }
    let count = (live.len() * residuals.len()) as f64;
    (0..len)
        .map(|i| {
            let s: f64 = residuals
                .iter()
                .flat_map(|r| live.iter().map(move |&k| (r[[i, k]] / level[k]).powi(2)))
                .sum();
            s / count
        })
        .collect()
}

/// The normalised member of the profile family (squared sd per frame, mean 1) closest
/// to `pooled` in least squares.
fn best_profile(pooled: &[f64]) -> Vec<f64> {
    let mut best = (f64::INFINITY, vec![1.0; pooled.len()]);
    for a in EXPONENTS {
        let q = profile(pooled.len(), a);
        let loss: f64 = q.iter().zip(pooled).map(|(q, p)| (q - p).powi(2)).sum();
        if loss < best.0 {
            best = (loss, q);
        }
    }
    best.1
}

/// `(4 u (1 - u))^a` at `u = (i + 1) / (len + 1)`, scaled to a mean of 1 over the gap.
fn profile(len: usize, a: f64) -> Vec<f64> {
    let raw: Vec<f64> = (0..len)
        .map(|i| {
            let u = (i + 1) as f64 / (len + 1) as f64;
            (4.0 * u * (1.0 - u)).powf(a)
        })
        .collect();
    let mean = raw.iter().sum::<f64>() / len.max(1) as f64;
    raw.iter().map(|v| v / mean).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_level_is_each_channels_rms_and_the_profile_follows_the_pooled_errors() {
        // Errors shaped exactly like the a = 2 member, channel 1 three times channel 0,
        // two simulations of opposite sign.
        let len = 21;
        let q = profile(len, 2.0);
        let a = Array2::from_shape_fn((len, 2), |(i, k)| q[i].sqrt() * [1.0, 3.0][k]);
        let b = a.mapv(|v| -v);
        let sd = empirical_sd(&[&a, &b]).unwrap();
        for i in 0..len {
            assert!((sd[[i, 0]] - a[[i, 0]]).abs() < 1e-12, "{i}: {}", sd[[i, 0]]);
            assert!((sd[[i, 1]] - 3.0 * sd[[i, 0]]).abs() < 1e-12);
        }
        // The mean square of each channel's sd equals its mean squared error.
        let ms = sd.column(1).iter().map(|v| v * v).sum::<f64>() / len as f64;
        assert!((ms - 9.0).abs() < 1e-9, "{ms}");
        // Flat errors give a flat profile; the middle of the bridge shape is above its ends.
        let flat = Array2::from_elem((len, 1), 2.0);
        let sd = empirical_sd(&[&flat]).unwrap();
        assert!(sd.iter().all(|v| (v - 2.0).abs() < 1e-12));
        let q = profile(len, 1.0);
        assert!(q[len / 2] > 2.0 * q[0]);
    }

    #[test]
    fn nothing_to_estimate_gives_none_or_zero() {
        assert!(empirical_sd(&[]).is_none());
        let (a, b) = (Array2::zeros((4, 2)), Array2::zeros((5, 2)));
        assert!(empirical_sd(&[&a, &b]).is_none());
        let sd = empirical_sd(&[&a]).unwrap();
        assert!(sd.iter().all(|&v| v == 0.0));
    }
}
