//! The chain from a board point to its pixel, with Jacobians: per view, the transforms that do
//! not depend on the point are formed once ([`ViewChain`]); per point, the camera-frame position
//! and its derivatives with respect to X, Y and the view's robot correction.
//!
//! Perturbations (as in [`crate::refine::poses`]): `R_X <- R_X exp(w_x)`, `t_X <- t_X + v_x`,
//! the same for Y; the robot correction `(phi, rho)` makes the true robot pose
//! `(R_M exp(phi), t_M + R_M rho)`, and a step `d phi` moves it by `exp(phi + d phi) =
//! exp(phi) exp(J_r(phi) d phi)`.

use crate::geometry::quat::skew;
use crate::geometry::rotation::so3_exp;
use crate::motion::Setup;
use nalgebra::{Isometry3, Matrix3, SMatrix, Translation3, Vector3, Vector6};

/// d (camera-frame point) / d (w_x, v_x, w_y, v_y).
pub type PoseJacobian = SMatrix<f64, 3, 12>;
/// d (camera-frame point) / d (phi, rho).
pub type CorrectionJacobian = SMatrix<f64, 3, 6>;

/// The corrected robot pose `(R_M exp(phi), t_M + R_M rho)`.
pub fn corrected(m: &Isometry3<f64>, d: &Vector6<f64>) -> Isometry3<f64> {
    let phi = Vector3::new(d[0], d[1], d[2]);
    let rho = Vector3::new(d[3], d[4], d[5]);
    Isometry3::from_parts(Translation3::from(m.translation.vector + m.rotation * rho), m.rotation * so3_exp(&phi))
}

/// `J_r(phi)`, the right Jacobian of SO(3): `exp(phi + d) = exp(phi) exp(J_r d)`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    if t < 1e-6 {
        return Matrix3::identity() - 0.5 * k + k * k / 6.0;
    }
    Matrix3::identity() - (1.0 - t.cos()) / (t * t) * k + (t - t.sin()) / (t * t * t) * k * k
}

/// One view's chain, formed once for all its points.
///
/// Eye-in-hand, `C = X^-1 M~^-1 Y`: a board point `P` is at `s = R_Y P + t_Y` in the base frame,
/// `f = R~^T (s - t~)` in the flange frame and `c = R_X^T (f - t_X)` in the camera's.
/// Eye-to-hand, `C = X^-1 M~ Y`: `s` is in the flange frame, `f = R~ s + t~` in the base frame.
pub struct ViewChain {
    setup: Setup,
    r_x_t: Matrix3<f64>,
    r_y: Matrix3<f64>,
    t_y: Vector3<f64>,
    /// `R~^T` (eye-in-hand) or `R~` (eye-to-hand): how `s` turns into `f`.
    n: Matrix3<f64>,
    t_mt: Vector3<f64>,
    t_x: Vector3<f64>,
    /// `R_X^T N R_Y` and `R_X^T N`: the Y columns' constant factors.
    q_y_rot: Matrix3<f64>,
    q_y_trans: Matrix3<f64>,
    /// `R_X^T` times the rho column's constant factor.
    d_rho: Matrix3<f64>,
    /// The correction's right Jacobian.
    jr: Matrix3<f64>,
}

impl ViewChain {
    /// The chain of a view with measured robot pose `m` and correction `d`.
    pub fn new(setup: Setup, m: &Isometry3<f64>, d: &Vector6<f64>, x: &Isometry3<f64>, y: &Isometry3<f64>) -> Self {
        let mt = corrected(m, d);
        let r_x_t = x.rotation.to_rotation_matrix().into_inner().transpose();
        let r_y = y.rotation.to_rotation_matrix().into_inner();
        let r_mt = mt.rotation.to_rotation_matrix().into_inner();
        let r_m = m.rotation.to_rotation_matrix().into_inner();
        let (n, rho) = match setup {
            Setup::EyeInHand => (r_mt.transpose(), -(r_mt.transpose() * r_m)),
            Setup::EyeToHand => (r_mt, r_m),
        };
        ViewChain {
            setup,
            r_x_t,
            r_y,
            t_y: y.translation.vector,
            n,
            t_mt: mt.translation.vector,
            t_x: x.translation.vector,
            q_y_rot: r_x_t * n * r_y,
            q_y_trans: r_x_t * n,
            d_rho: r_x_t * rho,
            jr: right_jacobian(&Vector3::new(d[0], d[1], d[2])),
        }
    }

    /// The point in the frame X maps to (flange eye-in-hand, base eye-to-hand), with `s`.
    fn to_x_frame(&self, p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let s = self.r_y * p + self.t_y;
        let f = match self.setup {
            Setup::EyeInHand => self.n * (s - self.t_mt),
            Setup::EyeToHand => self.n * s + self.t_mt,
        };
        (s, f)
    }

    /// The board point in the camera frame.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.r_x_t * (self.to_x_frame(p).1 - self.t_x)
    }

    /// The board point in the camera frame and its Jacobians.
    pub fn point_with_jacobians(&self, p: &Vector3<f64>) -> (Vector3<f64>, PoseJacobian, CorrectionJacobian) {
        let (s, f) = self.to_x_frame(p);
        let c = self.r_x_t * (f - self.t_x);
        let mut j = PoseJacobian::zeros();
        // exp(-w_x) turns c: d c = [c]x w_x; t_X shifts it by -R_X^T v_x.
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&c));
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-self.r_x_t));
        // R_Y exp(w_y) P: d s = -R_Y [P]x w_y; t_Y shifts s by v_y.
        j.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-(self.q_y_rot * skew(p))));
        j.fixed_view_mut::<3, 3>(0, 9).copy_from(&self.q_y_trans);
        let d_phi = match self.setup {
            // R~^T <- exp(-e) R~^T: d f = [f]x e.
            Setup::EyeInHand => skew(&f) * self.jr,
            // R~ exp(e) s: d f = -R~ [s]x e.
            Setup::EyeToHand => -(self.n * skew(&s)) * self.jr,
        };
        let mut jd = CorrectionJacobian::zeros();
        jd.fixed_view_mut::<3, 3>(0, 0).copy_from(&(self.r_x_t * d_phi));
        jd.fixed_view_mut::<3, 3>(0, 3).copy_from(&self.d_rho);
        (c, j, jd)
    }
}
