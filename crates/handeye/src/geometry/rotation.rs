//! Rotations: checking and projecting near-rotations onto SO(3), and the SO(3) exp/log maps.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Why a 3x3 matrix was not accepted as a rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RotationDefect {
    /// An entry is NaN or infinite.
    NotFinite,
    /// `det(R) < 0`: a reflection (a left-handed frame, or a mirrored axis).
    Reflection {
        /// The determinant.
        det: f64,
    },
    /// `||R^T R - I||_F` exceeds the tolerance; `scale` is `cbrt(|det R|)` (1 for a rotation).
    NotOrthonormal {
        /// Frobenius norm of `R^T R - I`.
        error: f64,
        /// Cube root of |det R|, the uniform scale if the matrix is a scaled rotation.
        scale: f64,
    },
}

/// `||R^T R - I||_F`, zero for an exact rotation.
pub fn orthonormality_error(m: &Matrix3<f64>) -> f64 {
    (m.transpose() * m - Matrix3::identity()).norm()
}

/// Below this orthonormality error a matrix is used as it is (it is a rotation to rounding).
const EXACT_ROTATION: f64 = 1e-10;

/// Accepts `m` as a rotation if it is one within `tolerance` (on `||R^T R - I||_F`), projecting it
/// onto the nearest rotation in the Frobenius sense (polar factor, via SVD) when it is not exact.
///
/// Near-rotations arise honestly: seed 000's own simulation perturbs rotations with
/// `I + [dv]x`, and poses printed to a few decimals are slightly off SO(3).
pub fn checked_rotation(m: &Matrix3<f64>, tolerance: f64) -> Result<UnitQuaternion<f64>, RotationDefect> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(RotationDefect::NotFinite);
    }
    let det = m.determinant();
    if det <= 0.0 {
        return Err(RotationDefect::Reflection { det });
    }
    let error = orthonormality_error(m);
    if error > tolerance {
        return Err(RotationDefect::NotOrthonormal { error, scale: det.cbrt() });
    }
    let r = if error <= EXACT_ROTATION { *m } else { nearest_rotation(m) };
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)))
}

/// The rotation nearest to `m` in the Frobenius norm (`U diag(1,1,det(UV^T)) V^T`).
///
/// `m` must have positive determinant and be finite; [`checked_rotation`] checks both.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let mut d = Matrix3::identity();
            if (u * v_t).determinant() < 0.0 {
                d[(2, 2)] = -1.0;
            }
            u * d * v_t
        }
        // nalgebra always returns U and V^T when asked for them; keep the input if it ever did not.
        _ => *m,
    }
}

/// SO(3) exponential: the rotation by `|w|` radians about `w / |w|`.
pub fn so3_exp(w: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*w)
}

/// SO(3) logarithm: the rotation vector (axis times angle, angle in `[0, pi]`).
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = if q.w < 0.0 { (-q.w, -q.imag()) } else { (q.w, q.imag()) };
    let s = v.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    let angle = 2.0 * s.atan2(w);
    v * (angle / s)
}
