//! Lens models: OpenCV's pinhole camera with radial-tangential distortion (up to 14
//! coefficients: k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y, as `cv::projectPoints`) and its
//! fisheye (Kannala-Brandt equidistant) model (`cv::fisheye::projectPoints`: k1 k2 k3 k4), each
//! with analytic Jacobians with respect to the point and to the intrinsics, for the pixel
//! refinement ([`crate::refine::reprojection`]).
//!
//! Intrinsic parameters, in order: fx, fy, cx, cy, then the distortion coefficients that can be
//! refined (all but the tilt angles tau_x, tau_y, which stay as given). The camera matrix has no
//! skew: `cv::projectPoints` ignores `K[0][1]`, so a skewed matrix is refused rather than read two
//! ways.

use crate::error::{Error, Location, Result};
use nalgebra::{DVector, Matrix2, Matrix2x3, Matrix3, SMatrix, Vector2, Vector3};

/// The most intrinsic parameters a camera can have: fx, fy, cx, cy and 12 coefficients.
pub const MAX_PARAMETERS: usize = 16;

/// d pixel / d intrinsics, padded with zeros beyond [`Camera::parameter_count`].
pub type IntrinsicsJacobian = SMatrix<f64, 2, MAX_PARAMETERS>;

/// d distorted point / d coefficients (all but tilt), padded with zeros.
type CoefficientJacobian = SMatrix<f64, 2, 12>;

/// Which lens model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LensModel {
    /// `cv::projectPoints`: pinhole with radial-tangential (thin prism, tilt) distortion.
    Pinhole,
    /// `cv::fisheye::projectPoints`: `theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`.
    Fisheye,
}

impl LensModel {
    /// The name as the Python side spells it.
    pub fn as_str(self) -> &'static str {
        match self {
            LensModel::Pinhole => "pinhole",
            LensModel::Fisheye => "fisheye",
        }
    }

    /// The model for a name, or an error naming both.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "pinhole" => Ok(LensModel::Pinhole),
            "fisheye" => Ok(LensModel::Fisheye),
            _ => Err(Error::invalid(
                Location::whole("camera_model"),
                format!("unknown lens model {name:?}"),
                "use \"pinhole\" or \"fisheye\"",
            )),
        }
    }
}

/// Points closer to the camera plane than this (in the camera frame's z, relative to their
/// distance) cannot be projected.
const MIN_DEPTH: f64 = 1e-9;

/// A calibrated camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// The lens model.
    pub model: LensModel,
    /// Focal lengths and principal point, pixels.
    pub fx: f64,
    /// See `fx`.
    pub fy: f64,
    /// See `fx`.
    pub cx: f64,
    /// See `fx`.
    pub cy: f64,
    /// Distortion coefficients in OpenCV's order; pinhole: 0, 4, 5, 8, 12 or 14 of them,
    /// fisheye: 4.
    pub dist: Vec<f64>,
}

/// A projected point with its Jacobians.
#[derive(Debug, Clone)]
pub struct Projection {
    /// Pixel coordinates.
    pub pixel: Vector2<f64>,
    /// d pixel / d point (camera frame).
    pub d_point: Matrix2x3<f64>,
    /// d pixel / d intrinsics ([`Camera::parameters`] order; zero beyond
    /// [`Camera::parameter_count`], and everywhere when not asked for).
    pub d_intrinsics: IntrinsicsJacobian,
}

impl Camera {
    /// A camera from a 3 x 3 matrix and distortion coefficients, checked.
    pub fn new(model: LensModel, k: &Matrix3<f64>, dist: &[f64]) -> Result<Self> {
        let fine = k.iter().all(|v| v.is_finite()) && dist.iter().all(|v| v.is_finite());
        if !fine || k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 || k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 {
            return Err(Error::invalid(
                Location::whole("intrinsics"),
                "the camera matrix must be finite, upper triangular, with positive focal lengths",
                "pass K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        if k[(0, 1)] != 0.0 {
            return Err(Error::invalid(
                Location::whole("intrinsics"),
                format!("the camera matrix has skew K[0][1] = {}", k[(0, 1)]),
                "use a camera matrix without skew (OpenCV's models have none)",
            ));
        }
        if (k[(2, 1)] != 0.0) || (k[(2, 2)] - 1.0).abs() > 1e-12 {
            return Err(Error::invalid(
                Location::whole("intrinsics"),
                "the camera matrix's last row must be [0, 0, 1]",
                "pass K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        let lengths: &[usize] = match model {
            LensModel::Pinhole => &[0, 4, 5, 8, 12, 14],
            LensModel::Fisheye => &[4],
        };
        if !lengths.contains(&dist.len()) {
            return Err(Error::invalid(
                Location::whole("distortion"),
                format!("{} coefficients for the {} model", dist.len(), model.as_str()),
                format!("give {lengths:?} coefficients in OpenCV's order"),
            ));
        }
        Ok(Camera { model, fx: k[(0, 0)], fy: k[(1, 1)], cx: k[(0, 2)], cy: k[(1, 2)], dist: dist.to_vec() })
    }

    /// The 3 x 3 camera matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Distortion coefficients that can be refined: all but the tilt angles.
    fn refinable_dist(&self) -> usize {
        self.dist.len().min(12)
    }

    /// Number of intrinsic parameters that can be refined (fx, fy, cx, cy, distortion).
    pub fn parameter_count(&self) -> usize {
        4 + self.refinable_dist()
    }

    /// The refinable parameters: fx, fy, cx, cy, then the distortion coefficients but tilt.
    pub fn parameters(&self) -> DVector<f64> {
        let mut v = vec![self.fx, self.fy, self.cx, self.cy];
        v.extend_from_slice(&self.dist[..self.refinable_dist()]);
        DVector::from_vec(v)
    }

    /// The camera with its refinable parameters replaced.
    pub fn with_parameters(&self, p: &DVector<f64>) -> Camera {
        let mut c = self.clone();
        c.fx = p[0];
        c.fy = p[1];
        c.cx = p[2];
        c.cy = p[3];
        for k in 0..self.refinable_dist() {
            c.dist[k] = p[4 + k];
        }
        c
    }

    /// The pixel of a point in the camera frame, or `None` behind (or on) the camera plane.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let in_front = p.z > MIN_DEPTH * p.norm().max(1e-300);
        if !in_front || !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let xd = match self.model {
            LensModel::Pinhole => self.distort_pinhole_value(x, y),
            LensModel::Fisheye => self.distort_fisheye(x, y, false).0,
        };
        let pixel = Vector2::new(self.fx * xd.x + self.cx, self.fy * xd.y + self.cy);
        pixel.iter().all(|v| v.is_finite()).then_some(pixel)
    }

    /// The distorted normalized point alone (no Jacobians), as [`Camera::distort_pinhole`].
    fn distort_pinhole_value(&self, x: f64, y: f64) -> Vector2<f64> {
        if self.dist.is_empty() {
            return Vector2::new(x, y);
        }
        let mut c = [0.0; 14];
        c[..self.dist.len()].copy_from_slice(&self.dist);
        let [k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tx, ty] = c;
        let r2 = x * x + y * y;
        let (r4, r6) = (r2 * r2, r2 * r2 * r2);
        let rad = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
        let xd = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4;
        let yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4;
        if tx == 0.0 && ty == 0.0 {
            return Vector2::new(xd, yd);
        }
        let v = tilt_matrix(tx, ty) * Vector3::new(xd, yd, 1.0);
        Vector2::new(v.x / v.z, v.y / v.z)
    }

    /// The pixel with its Jacobians (with respect to the intrinsics only when asked).
    pub fn project_with_jacobians(&self, p: &Vector3<f64>, intrinsics: bool) -> Option<Projection> {
        let in_front = p.z > MIN_DEPTH * p.norm().max(1e-300);
        if !in_front || !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        // d(x, y) / d p
        let d_norm = Matrix2x3::new(1.0 / p.z, 0.0, -x / p.z, 0.0, 1.0 / p.z, -y / p.z);
        let (xd, d_xd, d_coef) = match self.model {
            LensModel::Pinhole => self.distort_pinhole(x, y, intrinsics),
            LensModel::Fisheye => self.distort_fisheye(x, y, intrinsics),
        };
        let k2 = Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        let pixel = Vector2::new(self.fx * xd.x + self.cx, self.fy * xd.y + self.cy);
        if !pixel.iter().all(|v| v.is_finite()) {
            return None;
        }
        let d_point = k2 * d_xd * d_norm;
        let mut d_intrinsics = IntrinsicsJacobian::zeros();
        if intrinsics {
            d_intrinsics[(0, 0)] = xd.x;
            d_intrinsics[(1, 1)] = xd.y;
            d_intrinsics[(0, 2)] = 1.0;
            d_intrinsics[(1, 3)] = 1.0;
            d_intrinsics.fixed_view_mut::<2, 12>(0, 4).copy_from(&(k2 * d_coef));
        }
        Some(Projection { pixel, d_point, d_intrinsics })
    }

    /// OpenCV's radial-tangential distortion with thin prism and tilt terms: the distorted
    /// normalized point, its Jacobian with respect to (x, y), and (when asked) with respect to the
    /// refinable coefficients (2 x refinable).
    fn distort_pinhole(&self, x: f64, y: f64, coefficients: bool) -> (Vector2<f64>, Matrix2<f64>, CoefficientJacobian) {
        let mut c = [0.0; 14];
        c[..self.dist.len()].copy_from_slice(&self.dist);
        let [k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tx, ty] = c;
        let r2 = x * x + y * y;
        let (r4, r6) = (r2 * r2, r2 * r2 * r2);
        let num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
        let den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
        let rad = num / den;
        let d_rad =
            ((k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4) * den - num * (k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4)) / (den * den);
        let xd = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4;
        let yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4;
        // d r2 / dx = 2x; d r4 / dx = 4 r2 x.
        let j = Matrix2::new(
            rad + 2.0 * x * x * d_rad + 2.0 * p1 * y + 6.0 * p2 * x + 2.0 * s1 * x + 4.0 * s2 * r2 * x,
            2.0 * x * y * d_rad + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * s1 * y + 4.0 * s2 * r2 * y,
            2.0 * x * y * d_rad + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * s3 * x + 4.0 * s4 * r2 * x,
            rad + 2.0 * y * y * d_rad + 6.0 * p1 * y + 2.0 * p2 * x + 2.0 * s3 * y + 4.0 * s4 * r2 * y,
        );
        let m = self.refinable_dist();
        let mut dc = CoefficientJacobian::zeros();
        if coefficients {
            let columns = [
                (x * r2 / den, y * r2 / den),                               // k1
                (x * r4 / den, y * r4 / den),                               // k2
                (2.0 * x * y, r2 + 2.0 * y * y),                            // p1
                (r2 + 2.0 * x * x, 2.0 * x * y),                            // p2
                (x * r6 / den, y * r6 / den),                               // k3
                (-x * num * r2 / (den * den), -y * num * r2 / (den * den)), // k4
                (-x * num * r4 / (den * den), -y * num * r4 / (den * den)), // k5
                (-x * num * r6 / (den * den), -y * num * r6 / (den * den)), // k6
                (r2, 0.0),                                                  // s1
                (r4, 0.0),                                                  // s2
                (0.0, r2),                                                  // s3
                (0.0, r4),                                                  // s4
            ];
            for (k, (a, b)) in columns.iter().take(m).enumerate() {
                dc[(0, k)] = *a;
                dc[(1, k)] = *b;
            }
        }
        if tx == 0.0 && ty == 0.0 {
            return (Vector2::new(xd, yd), j, dc);
        }
        // Tilted sensor (OpenCV's computeTiltProjectionMatrix): a homography of (xd, yd, 1).
        let t = tilt_matrix(tx, ty);
        let v = t * Vector3::new(xd, yd, 1.0);
        let w = v.z;
        let out = Vector2::new(v.x / w, v.y / w);
        let jt = Matrix2::new(
            (t[(0, 0)] * w - v.x * t[(2, 0)]) / (w * w),
            (t[(0, 1)] * w - v.x * t[(2, 1)]) / (w * w),
            (t[(1, 0)] * w - v.y * t[(2, 0)]) / (w * w),
            (t[(1, 1)] * w - v.y * t[(2, 1)]) / (w * w),
        );
        (out, jt * j, jt * dc)
    }

    /// OpenCV's fisheye model: `theta = atan(r)`, `theta_d = theta (1 + k1 theta^2 + k2 theta^4
    /// + k3 theta^6 + k4 theta^8)`, the point scaled by `theta_d / r`.
    fn distort_fisheye(&self, x: f64, y: f64, coefficients: bool) -> (Vector2<f64>, Matrix2<f64>, CoefficientJacobian) {
        let [k1, k2, k3, k4] = [self.dist[0], self.dist[1], self.dist[2], self.dist[3]];
        let r = (x * x + y * y).sqrt();
        let mut dc = CoefficientJacobian::zeros();
        if r < 1e-8 {
            // theta_d / r -> 1 and its derivative -> 0 on the axis (as OpenCV takes it).
            return (Vector2::new(x, y), Matrix2::identity(), dc);
        }
        let th = r.atan();
        let t2 = th * th;
        let poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)));
        let thd = th * poly;
        let d_thd = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
        let s = thd / r;
        // ds/dr = (thd' theta' r - thd) / r^2 with theta' = 1 / (1 + r^2).
        let ds = (d_thd / (1.0 + r * r) * r - thd) / (r * r);
        let (ux, uy) = (x / r, y / r);
        let j = Matrix2::new(s + x * ds * ux, x * ds * uy, y * ds * ux, s + y * ds * uy);
        if coefficients {
            let mut p = th * t2; // theta^3
            for k in 0..4 {
                dc[(0, k)] = x * p / r;
                dc[(1, k)] = y * p / r;
                p *= t2;
            }
        }
        (Vector2::new(x * s, y * s), j, dc)
    }
}

/// OpenCV's tilt projection matrix for the sensor tilt angles (radians).
fn tilt_matrix(tx: f64, ty: f64) -> Matrix3<f64> {
    let (cx, sx) = (tx.cos(), tx.sin());
    let (cy, sy) = (ty.cos(), ty.sin());
    let rot_x = Matrix3::new(1.0, 0.0, 0.0, 0.0, cx, sx, 0.0, -sx, cx);
    let rot_y = Matrix3::new(cy, 0.0, -sy, 0.0, 1.0, 0.0, sy, 0.0, cy);
    let r = rot_y * rot_x;
    let proj = Matrix3::new(r[(2, 2)], 0.0, -r[(0, 2)], 0.0, r[(2, 2)], -r[(1, 2)], 0.0, 0.0, 1.0);
    proj * r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cameras() -> Vec<Camera> {
        let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 810.0, 240.0, 0.0, 0.0, 1.0);
        let full = [0.1, -0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002, 0.01, -0.02];
        let mut out: Vec<Camera> = [0usize, 4, 5, 8, 12, 14]
            .iter()
            .map(|&n| Camera::new(LensModel::Pinhole, &k, &full[..n]).unwrap_or_else(|_| unreachable!()))
            .collect();
        out.push(
            Camera::new(LensModel::Fisheye, &k, &[0.04, -0.012, 0.003, -0.0005]).unwrap_or_else(|_| unreachable!()),
        );
        out
    }

    #[test]
    fn jacobians_match_central_differences() {
        let points = [Vector3::new(0.1, -0.05, 0.6), Vector3::new(-0.3, 0.2, 0.5), Vector3::new(1e-10, 0.0, 1.0)];
        for cam in cameras() {
            for p in &points {
                let Some(proj) = cam.project_with_jacobians(p, true) else { unreachable!() };
                let h = 1e-7;
                for k in 0..3 {
                    let mut a = *p;
                    let mut b = *p;
                    a[k] += h;
                    b[k] -= h;
                    let (Some(pa), Some(pb)) = (cam.project(&a), cam.project(&b)) else { unreachable!() };
                    let fd = (pa - pb) / (2.0 * h);
                    let an = proj.d_point.column(k);
                    assert!((fd - an).norm() < 1e-5 * (1.0 + an.norm()), "{:?} point {k}: {fd} vs {an}", cam.model);
                }
                let q = cam.parameters();
                for k in 0..q.len() {
                    let step = 1e-6 * q[k].abs().max(1e-1);
                    let mut a = q.clone();
                    let mut b = q.clone();
                    a[k] += step;
                    b[k] -= step;
                    let (Some(pa), Some(pb)) = (cam.with_parameters(&a).project(p), cam.with_parameters(&b).project(p))
                    else {
                        unreachable!()
                    };
                    let fd = (pa - pb) / (2.0 * step);
                    let an = proj.d_intrinsics.column(k);
                    assert!((fd - an).norm() < 1e-5 * (1.0 + an.norm()), "{:?} intrinsic {k}: {fd} vs {an}", cam.dist);
                }
            }
        }
    }

    #[test]
    fn behind_the_camera_is_not_projected() {
        for cam in cameras() {
            assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
            assert!(cam.project(&Vector3::new(1.0, 0.0, 0.0)).is_none());
            assert!(cam.project(&Vector3::new(f64::NAN, 0.0, 1.0)).is_none());
        }
    }

    #[test]
    fn bad_matrices_and_coefficient_counts_are_refused() {
        let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
        assert!(Camera::new(LensModel::Pinhole, &k, &[0.0; 3]).is_err());
        assert!(Camera::new(LensModel::Fisheye, &k, &[0.0; 5]).is_err());
        assert!(Camera::new(LensModel::Pinhole, &(k * -1.0), &[]).is_err());
        let mut nan = k;
        nan[(0, 2)] = f64::NAN;
        assert!(Camera::new(LensModel::Pinhole, &nan, &[]).is_err());
    }
}
