//! How well a predictive sd describes a fill's error: the share of hidden values
//! inside its 68 % and 95 % bands, shared by the gap-filling and limb protocols.

use ndarray::Array2;

use crate::motion::Motion;

/// `|filled - truth| / sd` of one entry, the difference taken modulo 360 for a rotation
/// channel (an angle unwrapped to 370 equals 10); `None` when `sd` is not positive and
/// finite (nothing to score against).
pub(crate) fn z_score(filled: f64, truth: f64, sd: f64, rotation: bool) -> Option<f64> {
    let mut e = filled - truth;
    if rotation {
        e -= 360.0 * (e / 360.0).round();
    }
    (sd > 0.0 && sd.is_finite()).then(|| e.abs() / sd)
}

/// Of the entries of `mask` (`true` = scored) with a positive sd: how many, and how many
/// lie within 1 and 1.96 sd of the truth (angle differences modulo 360). `filled`,
/// `truth`, `mask` and `sd` share one shape (the protocols build them so).
pub(crate) fn band_counts(
    filled: &Motion,
    truth: &Motion,
    mask: &Array2<bool>,
    sd: &Array2<f64>,
) -> [usize; 3] {
    let rotations = truth.rotation_channels();
    let mut out = [0; 3];
    for ((t, c), _) in mask.indexed_iter().filter(|(_, m)| **m) {
        let rotation = rotations.contains(&c);
        let Some(z) = z_score(filled.data()[[t, c]], truth.data()[[t, c]], sd[[t, c]], rotation)
        else {
            continue;
        };
        out[0] += 1;
        out[1] += usize::from(z <= 1.0);
        out[2] += usize::from(z <= 1.96);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::z_score;

    #[test]
    fn angle_errors_are_taken_modulo_360_and_a_zero_sd_scores_nothing() {
        assert_eq!(z_score(359.0, -1.0, 2.0, true), Some(0.0));
        assert_eq!(z_score(10.0, 370.0, 5.0, true), Some(0.0));
        assert_eq!(z_score(359.0, -1.0, 2.0, false), Some(180.0));
        assert_eq!(z_score(3.0, 1.0, 0.0, true), None);
        assert_eq!(z_score(3.0, 1.0, f64::NAN, false), None);
    }
}
