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

/// Per motion: whether `x` explains it within `rotation` (radians) and `translation` (the data's
/// units), the verdict of thresholding [`motion_residuals`] (`angle <= rotation` and
/// `distance <= translation`) without its arctangent and square root per motion: the angle
/// between `A X` and `X B` is within `rotation < pi` exactly when the cosine `c` of its half
/// ([`QuotientForm`]) has `c^2 >= cos^2(rotation / 2)`, and distances compare squared. For the
/// long recordings' millions of movements.
pub fn within(motions: &[Motion], x: &Isometry3<f64>, rotation: f64, translation: f64) -> Vec<bool> {
    let half = 0.5 * rotation;
    let cos2 = if half < std::f64::consts::FRAC_PI_2 { half.cos().powi(2) } else { f64::NEG_INFINITY };
    let trans2 = translation * translation;
    let form = QuotientForm::new(x.rotation.quaternion());
    let rx = x.rotation.to_rotation_matrix();
    let tx = x.translation.vector;
    motions
        .iter()
        .map(|m| {
            let c = form.cosine(&wxyz(m.a.rotation.quaternion()), &wxyz(m.b.rotation.quaternion()));
            // t(A X) - t(X B) = R_A t_X + t_A - R_X t_B - t_X.
            let e = m.a.rotation * tx + m.a.translation.vector - rx * m.b.translation.vector - tx;
            c * c >= cos2 && e.norm_squared() <= trans2
        })
        .collect()
}

/// The cosine of half the angle between the rotations of `A X` and `X B`, as a bilinear form in
/// their quaternions: for unit `p = q_A q_X` and `r = q_X q_B` the quotient `p^* r` has scalar
/// part `c = p . r` (and squared vector part `1 - c^2 = sin^2(theta / 2)`); `p` is linear in `q_A`
/// and `r` in `q_B`, so `c = q_A^T M q_B` with `M_ij = (e_i q_X) . (q_X e_j)`, `e_i` the unit
/// quaternions in w, x, y, z order. Built once per X.
pub(crate) struct QuotientForm([[f64; 4]; 4]);

impl QuotientForm {
    pub(crate) fn new(qx: &nalgebra::Quaternion<f64>) -> Self {
        // e_i q_X = R(q_X) e_i and q_X e_j = L(q_X) e_j, with L and R the matrices of left and
        // right multiplication by q_X (wxyz), so M = R^T L: one 4 x 4 product, not 32 quaternion
        // products.
        let [w, x, y, z] = wxyz(qx);
        let left = [[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]];
        let right = [[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]];
        let mut m = [[0.0; 4]; 4];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..4).map(|k| right[k][i] * left[k][j]).sum();
            }
        }
        Self(m)
    }

    /// `c = q_A^T M q_B` for `q_A`, `q_B` in w, x, y, z order ([`wxyz`]).
    #[inline(always)]
    pub(crate) fn cosine(&self, qa: &[f64; 4], qb: &[f64; 4]) -> f64 {
        let mut c = 0.0;
        for (i, row) in self.0.iter().enumerate() {
            c += qa[i] * (row[0] * qb[0] + row[1] * qb[1] + row[2] * qb[2] + row[3] * qb[3]);
        }
        c
    }
}

/// A quaternion's components in w, x, y, z order (nalgebra stores x, y, z, w).
pub(crate) fn wxyz(q: &nalgebra::Quaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn within_is_thresholding_the_residuals() {
        let mut rng = Rng::new(4);
        let x = rng.isometry(0.2);
        // Motions that X explains up to errors of every size, half turns included.
        let motions: Vec<Motion> = (0..4000)
            .map(|k| {
                let a = rng.isometry(0.3);
                let (size_r, size_t) = (0.5 * rng.uniform(), 0.05 * rng.uniform());
                let error = crate::geometry::se3::isometry(
                    nalgebra::UnitQuaternion::from_scaled_axis(rng.normal_vector(size_r)),
                    rng.normal_vector(size_t),
                );
                Motion { a, b: x.inverse() * a * x * error, from: k, to: k }
            })
            .collect();
        let r = motion_residuals(&motions, &x);
        let pi = std::f64::consts::PI;
        for (rot, trans) in [(0.0, 0.0), (0.1, 10.0), (0.4, 10.0), (pi, 0.05), (3.0, 0.1), (0.3, 0.1)] {
            let expected: Vec<bool> =
                r.rotation.iter().zip(&r.translation).map(|(a, t)| *a <= rot && *t <= trans).collect();
            let got = within(&motions, &x, rot, trans);
            let differ = expected.iter().zip(&got).filter(|(e, g)| e != g).count();
            assert_eq!(differ, 0, "thresholds {rot} rad, {trans}");
            // Not vacuous: the thresholds split the motions (but for zero).
            let kept = got.iter().filter(|&&b| b).count();
            assert!(rot == 0.0 || (kept > 100 && kept < 3900), "{rot} {trans}: {kept}");
        }
    }

    #[test]
    fn the_quotient_form_is_its_definition() {
        let mut rng = Rng::new(9);
        for _ in 0..100 {
            let q = *rng.isometry(0.2).rotation.quaternion();
            let form = QuotientForm::new(&q);
            let e = |i: usize| {
                let mut v = [0.0; 4];
                v[i] = 1.0;
                nalgebra::Quaternion::new(v[0], v[1], v[2], v[3])
            };
            for i in 0..4 {
                for j in 0..4 {
                    let defined = (e(i) * q).coords.dot(&(q * e(j)).coords);
                    assert!((form.0[i][j] - defined).abs() < 1e-15, "{i} {j}: {} {defined}", form.0[i][j]);
                }
            }
        }
    }
}
