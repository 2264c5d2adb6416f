//! SE(3): rigid transforms as nalgebra [`Isometry3`], their 4x4 form, and the exp/log maps.
//!
//! Twists are `xi = (rho, omega)` (translation part first), so that `exp(xi)` for `omega = 0`
//! is the pure translation `rho`.

use super::quat::skew;
use super::rotation::{so3_exp, so3_log};
use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, UnitQuaternion, Vector3, Vector6};

/// The 4x4 homogeneous matrix of a rigid transform.
pub fn to_matrix(t: &Isometry3<f64>) -> Matrix4<f64> {
    t.to_homogeneous()
}

/// A rigid transform from rotation and translation.
pub fn isometry(rotation: UnitQuaternion<f64>, translation: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// The left Jacobian of SO(3), `V(omega)`, with `t = V rho` in `exp`:
/// `V = I + (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2`, `t = |omega|`, `K = [omega]x`.
/// `(1 - cos t)/t^2` is evaluated as `2 sin^2(t/2) / t^2` (no cancellation), and below
/// `t = 1e-4` both coefficients by their Taylor series to fourth order.
fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta = omega.norm();
    let k = skew(omega);
    let t2 = theta * theta;
    let (c1, c2) = if theta < 1e-4 {
        (0.5 - t2 / 24.0 + t2 * t2 / 720.0, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0)
    } else {
        let h = (0.5 * theta).sin();
        (2.0 * h * h / t2, (theta - theta.sin()) / (t2 * theta))
    };
    Matrix3::identity() + k * c1 + k * k * c2
}

/// SE(3) exponential of the twist `(rho, omega)`.
pub fn se3_exp(xi: &Vector6<f64>) -> Isometry3<f64> {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    isometry(so3_exp(&omega), left_jacobian(&omega) * rho)
}

/// SE(3) logarithm: the twist `(rho, omega)` with `|omega| <= pi` whose exponential is `t`.
pub fn se3_log(t: &Isometry3<f64>) -> Vector6<f64> {
    let omega = so3_log(&t.rotation);
    let v = left_jacobian(&omega);
    // V is invertible for |omega| < 2 pi; at exactly pi it still is (det = 4/pi^2 > 0).
    let rho = v.try_inverse().map_or(t.translation.vector, |vi| vi * t.translation.vector);
    Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z)
}
