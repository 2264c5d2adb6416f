//! Per view: its reprojection error, the robot correction its pixels alone call for, the test of
//! its robot pose against the chain, and the camera-pose uncertainty its pixels imply.

use super::chain::ViewChain;
use super::noise::Noise;
use super::{Problem, State};
use crate::geometry::quat::skew;
use crate::geometry::rotation::so3_log;
use crate::motion::Setup;
use nalgebra::{DMatrix, Matrix3, Matrix6, SMatrix, Vector6};

/// RMS pixel error of view `i` with the correction `d`; infinite if a point is behind the camera.
pub fn rms(p: &Problem<'_>, s: &State, i: usize, d: &Vector6<f64>) -> f64 {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, d, &s.x, &s.y);
    let mut ss = 0.0;
    for (point, pixel) in view.board.iter().zip(&view.pixels) {
        match s.camera.project(&chain.point(point)) {
            Some(u) => ss += (u - pixel).norm_squared(),
            None => return f64::INFINITY,
        }
    }
    (ss / view.board.len() as f64).sqrt()
}

/// The median pixel error of view `i`'s points with correction `d` (infinite if a point falls
/// behind the camera).
pub fn median_error(p: &Problem<'_>, s: &State, i: usize, d: &Vector6<f64>) -> f64 {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, d, &s.x, &s.y);
    let mut errors = Vec::with_capacity(view.board.len());
    for (point, pixel) in view.board.iter().zip(&view.pixels) {
        match s.camera.project(&chain.point(point)) {
            Some(u) => errors.push((u - pixel).norm()),
            None => return f64::INFINITY,
        }
    }
    if errors.is_empty() {
        return f64::INFINITY;
    }
    let middle = errors.len() / 2;
    *errors.select_nth_unstable_by(middle, f64::total_cmp).1
}

/// A view whose points, at their own best pose, still miss by more than this many pixel sigmas
/// (median over the points) does not show the board the model describes.
const UNEXPLAINED: f64 = 10.0;

/// The loss of view `i`'s pixels with correction `d` (units of the pixel variance).
pub fn loss(p: &Problem<'_>, s: &State, i: usize, d: &Vector6<f64>, pixel_sigma: f64) -> f64 {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, d, &s.x, &s.y);
    let w0 = 1.0 / (pixel_sigma * pixel_sigma);
    let k = p.options.loss_scale;
    let mut total = 0.0;
    for (point, pixel) in view.board.iter().zip(&view.pixels) {
        match s.camera.project(&chain.point(point)) {
            Some(u) => total += p.options.loss.rho((u - pixel).norm_squared() * w0, k),
            None => return f64::INFINITY,
        }
    }
    total
}

/// The information of view `i`'s pixels about its correction, `J_d^T W J_d`, and about the
/// coupling with the globals, `J_g^T W J_d`, at correction `d`; `None` behind the camera.
fn correction_information(
    p: &Problem<'_>,
    s: &State,
    i: usize,
    d: &Vector6<f64>,
    pixel_sigma: f64,
    gradient: bool,
) -> Option<(Matrix6<f64>, DMatrix<f64>, Vector6<f64>)> {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, d, &s.x, &s.y);
    let w0 = 1.0 / (pixel_sigma * pixel_sigma);
    let k = p.options.loss_scale;
    let intrinsics = p.intrinsics > 0;
    let mut c = Matrix6::zeros();
    let mut b = DMatrix::zeros(if gradient { 0 } else { p.globals() }, 6);
    let mut g = Vector6::zeros();
    for (point, pixel) in view.board.iter().zip(&view.pixels) {
        let (cam, jp, jd) = chain.point_with_jacobians(point);
        let proj = s.camera.project_with_jacobians(&cam, intrinsics && !gradient)?;
        let r = proj.pixel - pixel;
        let u = p.options.loss.weight(r.norm_squared() * w0, k) * w0;
        let j_corr = proj.d_point * jd;
        c += j_corr.transpose() * j_corr * u;
        if gradient {
            g += j_corr.transpose() * r * u;
        } else {
            let j_pose = proj.d_point * jp;
            let mut jg = DMatrix::zeros(2, p.globals());
            jg.view_mut((0, 0), (2, 12)).copy_from(&j_pose);
            if intrinsics {
                jg.view_mut((0, 12), (2, p.intrinsics)).copy_from(&proj.d_intrinsics.columns(0, p.intrinsics));
            }
            b += jg.transpose() * DMatrix::from_column_slice(2, 6, j_corr.as_slice()) * u;
        }
    }
    Some((c, b, g))
}

/// The correction that fits view `i`'s pixels alone (X, Y and the camera fixed; Gauss-Newton from
/// `start`, with the loss's weights), and the view's loss with it.
pub fn free_correction(
    p: &Problem<'_>,
    s: &State,
    i: usize,
    start: &Vector6<f64>,
    pixel_sigma: f64,
) -> (Vector6<f64>, f64) {
    let mut d = *start;
    let mut current = loss(p, s, i, &d, pixel_sigma);
    for _ in 0..20 {
        let Some((mut c, _, g)) = correction_information(p, s, i, &d, pixel_sigma, true) else { break };
        for k in 0..6 {
            c[(k, k)] *= 1.0 + 1e-9;
        }
        let Some(chol) = c.cholesky() else { break };
        let next = d - chol.solve(&g);
        let value = loss(p, s, i, &next, pixel_sigma);
        if value.is_nan() || value > current {
            break;
        }
        let done = current - value <= 1e-10 * current.max(1e-300);
        d = next;
        current = value;
        if done {
            break;
        }
    }
    (d, current)
}

/// The correction that makes the chain give view `i`'s measured camera pose exactly, if known:
/// eye-in-hand `C = X^-1 M~^-1 Y` gives `M~ = Y C^-1 X^-1`, eye-to-hand `C = X^-1 M~ Y` gives
/// `M~ = X C Y^-1`; the correction is `(log R, t)` of `M^-1 M~` ([`super::chain::corrected`]).
fn implied_correction(p: &Problem<'_>, s: &State, i: usize) -> Option<Vector6<f64>> {
    let view = &p.views[i];
    let c = view.camera_pose?;
    let robot = match p.setup {
        Setup::EyeInHand => s.y * c.inverse() * s.x.inverse(),
        Setup::EyeToHand => s.x * c * s.y.inverse(),
    };
    let d = view.robot.inverse() * robot;
    let (phi, rho) = (so3_log(&d.rotation), d.translation.vector);
    let out = Vector6::new(phi[0], phi[1], phi[2], rho[0], rho[1], rho[2]);
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// The chi-square statistic (6 dof under the model) of view `i`'s robot pose against the chain:
/// the correction its pixels alone call for, `d`, against its predicted spread, the robot noise
/// plus the correction's own uncertainty from the pixels, plus (for a view not in the fit) the
/// uncertainty of the globals carried to it. `covariance` is the globals'.
pub fn statistic(p: &Problem<'_>, s: &State, i: usize, noise: &Noise, covariance: &DMatrix<f64>, in_fit: bool) -> f64 {
    let near = free_correction(p, s, i, &s.corrections[i], noise.pixel);
    // From the view's own pose too: the pixels' optimum may lie far from the chain.
    let own = implied_correction(p, s, i).map(|d0| free_correction(p, s, i, &d0, noise.pixel));
    let (d, _) = match own {
        Some(own) if own.1 < near.1 => own,
        _ => near,
    };
    // Pixels no pose of the board explains (a mis-detection) say nothing of the robot pose.
    if median_error(p, s, i, &d) > UNEXPLAINED * noise.pixel {
        return f64::INFINITY;
    }
    let Some((c0, b0, _)) = correction_information(p, s, i, &d, noise.pixel, false) else { return f64::INFINITY };
    let Some(c0_inv) = c0.cholesky().map(|c| c.inverse()) else { return f64::INFINITY };
    let prior = noise.prior();
    let robot = Matrix6::from_diagonal(&prior.map(|v| if v > 0.0 { 1.0 / v } else { 0.0 }));
    let mut total = robot + c0_inv;
    if !in_fit {
        // d = -(C0^-1 B0^T) dg to first order in the globals.
        let k = DMatrix::from_column_slice(6, 6, c0_inv.as_slice()) * b0.transpose();
        let spread = &k * covariance * k.transpose();
        total += Matrix6::from_fn(|a, b| spread[(a, b)]);
    }
    match total.cholesky() {
        Some(c) => (d.transpose() * c.solve(&d))[(0, 0)],
        None => f64::INFINITY,
    }
}

/// One sigma of view `i`'s camera pose (a left perturbation of camera_T_target: rotation about
/// the camera's x, y, z, then translation along them) from its pixels alone at `pixel_sigma`.
pub fn pose_sigma(p: &Problem<'_>, s: &State, i: usize, pixel_sigma: f64) -> [f64; 6] {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, &s.corrections[i], &s.x, &s.y);
    let mut info = Matrix6::zeros();
    for point in &view.board {
        let c = chain.point(point);
        let Some(proj) = s.camera.project_with_jacobians(&c, false) else { continue };
        // p <- exp(xi) p: d p / d (w, v) = [-[p]x, I].
        let mut dp = SMatrix::<f64, 3, 6>::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&c)));
        dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&Matrix3::identity());
        let j = proj.d_point * dp;
        info += j.transpose() * j / (pixel_sigma * pixel_sigma);
    }
    match info.cholesky() {
        Some(c) => {
            let cov = c.inverse();
            std::array::from_fn(|k| cov[(k, k)].max(0.0).sqrt())
        }
        None => [f64::INFINITY; 6],
    }
}
