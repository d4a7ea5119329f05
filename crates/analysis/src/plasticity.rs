//! Plastic activity between two equilibria: how many disks' resting places moved, and how far
//! (`docs/physics.md` §6, §10).
//!
//! An elastic response returns every disk to where it was; a rearrangement moves some of them by
//! a fraction of their size. The count of disks whose equilibrium moved by more than a
//! threshold (by default a tenth of the small radius), the largest move and the quantiles of
//! the moves say whether, and how much, a block of driving or an inflation rearranged the
//! packing.

use crate::error::AnalysisError;

/// The default threshold of a move, in units of the small disks' radius: a tenth of it.
pub const ACTIVITY_THRESHOLD_RADII: f64 = 0.1;

/// Quantiles reported by [`PlasticActivity`], as fractions.
pub const ACTIVITY_QUANTILES: [f64; 4] = [0.5, 0.9, 0.99, 0.999];

/// How far the disks' equilibrium positions moved between two equilibria.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlasticActivity {
    /// Threshold \[length\]: a disk "moved" when its displacement exceeds it.
    pub threshold: f64,
    /// Disks that moved by more than `threshold`.
    pub moved: usize,
    /// `moved` over the number of disks considered.
    pub fraction: f64,
    /// Largest displacement \[length\].
    pub max: f64,
    /// Root-mean-square displacement \[length\].
    pub rms: f64,
    /// Displacement quantiles \[length\] at [`ACTIVITY_QUANTILES`] (nearest rank).
    pub quantiles: [f64; 4],
}

/// The activity of the displacements `(dx, dy)` of the disks `include` selects (`None`: all),
/// for example with the rattlers left out, since a rattler may sit anywhere in its cage.
pub fn plastic_activity(dx: &[f64], dy: &[f64], include: Option<&[bool]>, threshold: f64) -> Result<PlasticActivity, AnalysisError> {
    if dy.len() != dx.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "dy",
            expected: dx.len(),
            got: dy.len(),
        });
    }
    if let Some(mask) = include
        && mask.len() != dx.len()
    {
        return Err(AnalysisError::LengthMismatch {
            what: "include",
            expected: dx.len(),
            got: mask.len(),
        });
    }
    if !(threshold > 0.0 && threshold.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "threshold",
            value: threshold,
            reason: "must be a positive length",
        });
    }
    let mut moves = Vec::with_capacity(dx.len());
    for i in 0..dx.len() {
        if include.is_some_and(|m| !m[i]) {
            continue;
        }
        let d = dx[i].hypot(dy[i]);
        if !d.is_finite() {
            return Err(AnalysisError::NonFinite {
                what: "displacement",
                index: i,
            });
        }
        moves.push(d);
    }
    if moves.is_empty() {
        return Err(AnalysisError::TooFewPoints { points: 0, parameters: 1 });
    }
    let n = moves.len();
    let moved = moves.iter().filter(|&&d| d > threshold).count();
    let rms = (moves.iter().map(|d| d * d).sum::<f64>() / n as f64).sqrt();
    moves.sort_by(f64::total_cmp);
    let rank = |q: f64| moves[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
    Ok(PlasticActivity {
        threshold,
        moved,
        fraction: moved as f64 / n as f64,
        max: moves[n - 1],
        rms,
        quantiles: ACTIVITY_QUANTILES.map(rank),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn activity_counts_moves_beyond_the_threshold_and_ranks_quantiles() {
        // 1000 disks: 990 moved by i * 1e-5, ten by 0.2 (a rearrangement).
        let mut dx: Vec<f64> = (0..990).map(|i| i as f64 * 1e-5).collect();
        dx.extend([0.2; 10]);
        let dy = vec![0.0; 1000];
        let a = plastic_activity(&dx, &dy, None, 0.05).unwrap();
        assert_eq!(a.moved, 10);
        assert!((a.fraction - 0.01).abs() < 1e-15);
        assert_eq!(a.max, 0.2);
        assert_eq!(a.quantiles[0], 499.0 * 1e-5); // rank 500 of 1000
        assert_eq!(a.quantiles[1], 899.0 * 1e-5); // rank 900
        assert_eq!(a.quantiles[2], 989.0 * 1e-5); // rank 990: the last small move
        assert_eq!(a.quantiles[3], 0.2);
        // Leaving out the ten movers (say they were rattlers) leaves an elastic response.
        let mask: Vec<bool> = (0..1000).map(|i| i < 990).collect();
        let b = plastic_activity(&dx, &dy, Some(&mask), 0.05).unwrap();
        assert_eq!((b.moved, b.max), (0, 989.0 * 1e-5));
    }

    #[test]
    fn activity_rejects_mismatched_or_non_finite_input() {
        assert!(matches!(
            plastic_activity(&[0.0], &[], None, 0.05),
            Err(AnalysisError::LengthMismatch { what: "dy", .. })
        ));
        assert!(matches!(
            plastic_activity(&[f64::NAN], &[0.0], None, 0.05),
            Err(AnalysisError::NonFinite { index: 0, .. })
        ));
        assert!(matches!(
            plastic_activity(&[0.0], &[0.0], None, 0.0),
            Err(AnalysisError::InvalidParameter { name: "threshold", .. })
        ));
        assert!(matches!(
            plastic_activity(&[0.0], &[0.0], Some(&[false]), 0.05),
            Err(AnalysisError::TooFewPoints { .. })
        ));
    }
}
