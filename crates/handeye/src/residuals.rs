//! How well an estimate of X fits each motion: the disagreement between `A X` and `X B`.

use crate::geometry::quat::angle_between;
use crate::motion::Motion;
use nalgebra::Isometry3;

/// Per-motion residuals of `A X = X B`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Residuals {
    /// Geodesic angle between the rotations of `A X` and `X B`, radians.
    pub rotation: Vec<f64>,
    /// `|t(A X) - t(X B)|`, metres.
    pub translation: Vec<f64>,
}

/// Root mean square, median and maximum of a list of non-negative values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Root mean square.
    pub rms: f64,
    /// Median.
    pub median: f64,
    /// Maximum.
    pub max: f64,
}

impl Summary {
    /// Summary of `values` (all zero for an empty list).
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self { rms: 0.0, median: 0.0, max: 0.0 };
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
        let rms = (sorted.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        Self { rms, median, max: sorted[n - 1] }
    }
}

/// Residuals of every motion for the estimate `x`.
pub fn motion_residuals(motions: &[Motion], x: &Isometry3<f64>) -> Residuals {
    scaled_motion_residuals(motions, x, 1.0)
}

/// Residuals of every motion for the estimate `x`, with the camera translations multiplied by
/// `camera_scale` first (the scale `andreff_scale` finds: metric = scale x given).
pub fn scaled_motion_residuals(motions: &[Motion], x: &Isometry3<f64>, camera_scale: f64) -> Residuals {
    let mut out =
        Residuals { rotation: Vec::with_capacity(motions.len()), translation: Vec::with_capacity(motions.len()) };
    for m in motions {
        let mut b = m.b;
        b.translation.vector *= camera_scale;
        let ax = m.a * x;
        let xb = x * b;
        out.rotation.push(angle_between(ax.rotation.quaternion(), xb.rotation.quaternion()));
        out.translation.push((ax.translation.vector - xb.translation.vector).norm());
    }
    out
}

/// Residuals of `M_i X C_i = Y` for each absolute pair `(M_i, C_i)`: the fixed transform that
/// pose i predicts against the estimate `y`, for the estimates `x`, `y`.
pub fn pose_residuals(poses: &[(Isometry3<f64>, Isometry3<f64>)], x: &Isometry3<f64>, y: &Isometry3<f64>) -> Residuals {
    let mut out = Residuals { rotation: Vec::with_capacity(poses.len()), translation: Vec::with_capacity(poses.len()) };
    for (m, c) in poses {
        let predicted = m * x * c;
        out.rotation.push(angle_between(predicted.rotation.quaternion(), y.rotation.quaternion()));
        out.translation.push((predicted.translation.vector - y.translation.vector).norm());
    }
    out
}
