//! Hand-eye calibration from the pixels: X and Y (and optionally the intrinsics) by minimising
//! the detected board points' reprojection error through the whole chain, with the robot poses
//! treated as measurements (errors in variables).
//!
//! Model, for view i with measured robot pose `M_i` (base_T_flange) and board point `P_j`:
//!
//! - the true robot pose is `M~_i = (R_Mi exp(phi_i), t_Mi + R_Mi rho_i)`, a correction in the
//!   flange frame with prior `phi_i ~ N(0, s_r^2 I)`, `rho_i ~ N(0, s_t^2 I)`;
//! - the camera sees the board at `C_i = X^-1 M~_i^-1 Y` (eye-in-hand, Y = base_T_target) or
//!   `C_i = X^-1 M~_i Y` (eye-to-hand, Y = flange_T_target), the chain of
//!   [`crate::motion::robot_world_pairs`];
//! - the pixel is `u_ij = pi(K, d; C_i P_j) + e_ij`, `e_ij ~ N(0, s_px^2 I)` (Huber loss).
//!
//! This is Koide and Menegatti's (RA-L 2019) graph with the robot poses as soft constraints, and
//! calibration-rs' per-view SE(3) corrections held by priors, with one difference that matters on
//! real data: the three variances `s_px`, `s_r`, `s_t` are estimated from the data by REML
//! (Harville 1977; the EM form of Schall 1991: `s_g^2 = |b_g|^2 / (q_g - tr(C_gg) / s_g^2)`),
//! which the data can identify here: the pixel noise from each image's own fit, the robot's from
//! the chain's misfit beyond it (`../shared/design/REAL_DATA.md`). A fixed prior helps where the
//! robot dominates the error and hurts where the camera does.
//!
//! The corrections enter as 6 parameters per view; the normal equations are reduced to the global
//! parameters (X, Y, intrinsics) by the Schur complement of the block-diagonal corrections, so
//! the cost is linear in the number of views. Parameters: `R_X <- R_X exp(w_x)`, `t_X <- t_X + v_x`,
//! the same for Y, then the intrinsics ([`crate::camera::Camera::parameters`]), as in
//! [`super::poses`]: the covariance has the same layout.
//!
//! Views whose robot pose disagrees with the chain far beyond what the noise predicts (the
//! correction that fits the view's pixels alone, against its predicted spread: robot noise, pixel
//! noise and the uncertainty of X and Y; chi-square with 6 degrees of freedom at
//! `reject_quantile`) are set aside and the fit repeated.

use super::Loss;
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::quat::skew;
use crate::geometry::rotation::so3_exp;
use crate::motion::Setup;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix6, SMatrix, Translation3, Vector2, Vector3, Vector6};

/// One image: the robot pose it was taken at and its detected board points.
#[derive(Debug, Clone)]
pub struct View {
    /// base_T_flange as measured.
    pub robot: Isometry3<f64>,
    /// Board points in the target frame (metres).
    pub board: Vec<Vector3<f64>>,
    /// Their detected pixels, in the same order.
    pub pixels: Vec<Vector2<f64>>,
}

/// Settings of [`refine_pixels`].
#[derive(Debug, Clone, PartialEq)]
pub struct PixelOptions {
    /// Refine fx, fy, cx, cy and the distortion coefficients (all but tilt) with X and Y.
    pub refine_intrinsics: bool,
    /// Pixel noise (one sigma per coordinate, px); `None` estimates it.
    pub pixel_noise: Option<f64>,
    /// Robot pose noise (rotation rad, translation m, per component, flange frame); `None`
    /// estimates it; `Some((0, 0))` takes the robot poses as exact.
    pub robot_noise: Option<(f64, f64)>,
    /// Loss on each point's residual (Huber by default).
    pub loss: Loss,
    /// Scale of the robust loss in sigmas of the pixel noise.
    pub loss_scale: f64,
    /// Levenberg-Marquardt iterations per variance round (and the rounds' cap).
    pub max_iterations: usize,
    /// Chi-square (6 dof) quantile beyond which a view's robot pose is set aside; 1 keeps all.
    pub reject_quantile: f64,
}

impl Default for PixelOptions {
    fn default() -> Self {
        Self {
            refine_intrinsics: false,
            pixel_noise: None,
            robot_noise: None,
            loss: Loss::Huber,
            loss_scale: 3.0,
            max_iterations: 50,
            reject_quantile: 0.999,
        }
    }
}

/// What happened to one view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewFit {
    /// RMS chain reprojection error (px) with the starting X, Y and intrinsics, no correction.
    pub rms_start: f64,
    /// RMS chain reprojection error (px) with the final X, Y and intrinsics, no correction: the
    /// error a user of X sees in this image.
    pub rms_final: f64,
    /// RMS error (px) with the view's fitted robot correction.
    pub rms_fitted: f64,
    /// The correction's rotation (rad) and translation (m).
    pub correction: (f64, f64),
    /// The view's robot-pose test statistic (chi-square, 6 dof under the model).
    pub statistic: f64,
    /// Whether the view was used in the final fit.
    pub used: bool,
    /// Number of points.
    pub points: usize,
    /// The camera pose noise the pixel noise implies for this view (one sigma, rotation about the
    /// camera's x, y, z in rad, then translation along them in m): what PnP on this image alone
    /// would be uncertain by.
    pub pose_sigma: [f64; 6],
}

/// The pixel refinement's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct PixelFit {
    /// Refined X.
    pub x: Isometry3<f64>,
    /// Refined Y.
    pub y: Isometry3<f64>,
    /// The camera, refined when asked.
    pub camera: Camera,
    /// Covariance of `(w_x, v_x, w_y, v_y[, intrinsics])`.
    pub covariance: DMatrix<f64>,
    /// Pixel noise (px, one sigma per coordinate).
    pub pixel_sigma: f64,
    /// Robot noise (rad, m per component); (0, 0) when taken as exact.
    pub robot_sigma: (f64, f64),
    /// Whether the pixel and the robot noise were estimated.
    pub estimated: (bool, bool),
    /// Weighted squared pixel residuals over their degrees of freedom (1 when estimated).
    pub chi2_per_dof: f64,
    /// Per view, in the caller's order.
    pub views: Vec<ViewFit>,
    /// Levenberg-Marquardt iterations in all.
    pub iterations: usize,
    /// Whether the last fit met its stopping rule (steps and variances settled).
    pub converged: bool,
}

/// The smallest robot noise kept free (rad or m): below it the robot is exact for all purposes.
const ROBOT_FLOOR: f64 = 1e-7;

/// Global parameters: 12 for X and Y, then the intrinsics.
struct Layout {
    intrinsics: usize,
}

impl Layout {
    fn globals(&self) -> usize {
        12 + self.intrinsics
    }
}

/// The parameters: X, Y, the camera and one correction per view.
#[derive(Clone)]
struct State {
    x: Isometry3<f64>,
    y: Isometry3<f64>,
    camera: Camera,
    corrections: Vec<Vector6<f64>>,
}

/// The corrected robot pose `(R_M exp(phi), t_M + R_M rho)`.
fn corrected(m: &Isometry3<f64>, d: &Vector6<f64>) -> Isometry3<f64> {
    let phi = Vector3::new(d[0], d[1], d[2]);
    let rho = Vector3::new(d[3], d[4], d[5]);
    Isometry3::from_parts(Translation3::from(m.translation.vector + m.rotation * rho), m.rotation * so3_exp(&phi))
}

/// `J_r(phi)`, the right Jacobian of SO(3): `exp(phi + d) = exp(phi) exp(J_r d)`.
fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    if t < 1e-6 {
        return Matrix3::identity() - 0.5 * k + k * k / 6.0;
    }
    Matrix3::identity() - (1.0 - t.cos()) / (t * t) * k + (t - t.sin()) / (t * t * t) * k * k
}

/// One point's camera-frame position and its Jacobians: with respect to `(w_x, v_x, w_y, v_y)`
/// (3 x 12) and to the view's correction (3 x 6).
fn point_in_camera(
    setup: Setup,
    m: &Isometry3<f64>,
    d: &Vector6<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    p: &Vector3<f64>,
) -> (Vector3<f64>, SMatrix<f64, 3, 12>, SMatrix<f64, 3, 6>) {
    let mt = corrected(m, d);
    let r_x_t = x.rotation.to_rotation_matrix().into_inner().transpose();
    let r_y = y.rotation.to_rotation_matrix().into_inner();
    let r_mt = mt.rotation.to_rotation_matrix().into_inner();
    let r_m = m.rotation.to_rotation_matrix().into_inner();
    let s = r_y * p + y.translation.vector;
    let jr = right_jacobian(&Vector3::new(d[0], d[1], d[2]));
    // f: the point in the frame X maps to; n: how a change of s moves f.
    let (f, n, d_phi, d_rho) = match setup {
        // f = R~^T (s - t~): flange frame.
        Setup::EyeInHand => {
            let f = r_mt.transpose() * (s - mt.translation.vector);
            (f, r_mt.transpose(), skew(&f) * jr, -(r_mt.transpose() * r_m))
        }
        // f = R~ s + t~: base frame.
        Setup::EyeToHand => (r_mt * s + mt.translation.vector, r_mt, -(r_mt * skew(&s)) * jr, r_m),
    };
    let c = r_x_t * (f - x.translation.vector);
    let mut j = SMatrix::<f64, 3, 12>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&c));
    j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r_x_t));
    j.fixed_view_mut::<3, 3>(0, 6).copy_from(&(-(r_x_t * n * r_y * skew(p))));
    j.fixed_view_mut::<3, 3>(0, 9).copy_from(&(r_x_t * n));
    let mut jd = SMatrix::<f64, 3, 6>::zeros();
    jd.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r_x_t * d_phi));
    jd.fixed_view_mut::<3, 3>(0, 3).copy_from(&(r_x_t * d_rho));
    (c, j, jd)
}

/// The pixel residual of one point and its Jacobians with respect to the globals (2 x G) and to
/// the view's correction (2 x 6); `None` when the point falls behind the camera.
pub fn pixel_residual_and_jacobian(
    setup: Setup,
    camera: &Camera,
    m: &Isometry3<f64>,
    correction: &Vector6<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    board: &Vector3<f64>,
    pixel: &Vector2<f64>,
    intrinsics: bool,
) -> Option<(Vector2<f64>, DMatrix<f64>, SMatrix<f64, 2, 6>)> {
    let (c, j, jd) = point_in_camera(setup, m, correction, x, y, board);
    let proj = camera.project_with_jacobians(&c, intrinsics)?;
    let n = if intrinsics { camera.parameter_count() } else { 0 };
    let mut jg = DMatrix::zeros(2, 12 + n);
    jg.view_mut((0, 0), (2, 12)).copy_from(&(proj.d_point * j));
    if intrinsics {
        jg.view_mut((0, 12), (2, n)).copy_from(&proj.d_intrinsics);
    }
    Some((proj.pixel - pixel, jg, proj.d_point * jd))
}

/// The residual of one point (no Jacobians); `None` behind the camera.
fn point_residual(setup: Setup, s: &State, view: &View, d: &Vector6<f64>, k: usize) -> Option<Vector2<f64>> {
    let (c, _, _) = point_in_camera(setup, &view.robot, d, &s.x, &s.y, &view.board[k]);
    s.camera.project(&c).map(|u| u - view.pixels[k])
}

/// The noise model of one fit.
#[derive(Debug, Clone, Copy)]
struct Noise {
    pixel: f64,
    rotation: f64,
    translation: f64,
    /// Whether the corrections are parameters (robot noise modelled).
    robot: bool,
}

impl Noise {
    /// Prior information of one correction (diagonal).
    fn prior(&self) -> Vector6<f64> {
        let (a, b) = (1.0 / (self.rotation * self.rotation), 1.0 / (self.translation * self.translation));
        Vector6::new(a, a, a, b, b, b)
    }
}

/// Per-view blocks of the normal equations: `A` (G x G), `B` (G x 6), `C` (6 x 6) and the
/// gradients, with the loss weights applied.
struct Blocks {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: Matrix6<f64>,
    ga: DVector<f64>,
    gc: Vector6<f64>,
    cost: f64,
    /// Weighted squared pixel residuals over sigma^2, and their count (coordinates).
    pixel_ss: f64,
    pixel_count: usize,
}

struct Problem<'a> {
    views: &'a [View],
    setup: Setup,
    layout: Layout,
    options: &'a PixelOptions,
}

impl Problem<'_> {
    fn refine_intrinsics(&self) -> bool {
        self.layout.intrinsics > 0
    }

    /// One view's blocks at `s` (its prior included), or `None` when a point is behind the camera.
    fn blocks(&self, s: &State, i: usize, noise: &Noise, weight_prior: f64) -> Option<Blocks> {
        let g = self.layout.globals();
        let view = &self.views[i];
        let d = &s.corrections[i];
        let w0 = 1.0 / (noise.pixel * noise.pixel);
        let k = self.options.loss_scale;
        let mut out = Blocks {
            a: DMatrix::zeros(g, g),
            b: DMatrix::zeros(g, 6),
            c: Matrix6::zeros(),
            ga: DVector::zeros(g),
            gc: Vector6::zeros(),
            cost: 0.0,
            pixel_ss: 0.0,
            pixel_count: 0,
        };
        for kk in 0..view.board.len() {
            let (r, jg, jd) = pixel_residual_and_jacobian(
                self.setup,
                &s.camera,
                &view.robot,
                d,
                &s.x,
                &s.y,
                &view.board[kk],
                &view.pixels[kk],
                self.refine_intrinsics(),
            )?;
            let s2 = r.norm_squared() * w0;
            let u = self.options.loss.weight(s2, k) * w0;
            out.cost += self.options.loss.rho(s2, k);
            out.pixel_ss += self.options.loss.weight(s2, k) * s2;
            out.pixel_count += 2;
            out.a += u * jg.transpose() * &jg;
            out.ga += u * jg.transpose() * r;
            if noise.robot {
                out.b += u * jg.transpose() * jd;
                out.c += u * jd.transpose() * jd;
                out.gc += u * jd.transpose() * r;
            }
        }
        if noise.robot {
            let p = noise.prior() * weight_prior;
            out.c += Matrix6::from_diagonal(&p);
            out.gc += p.component_mul(d);
            out.cost += prior_mahalanobis(d, noise) * weight_prior;
        }
        Some(out)
    }

    /// The total cost at `s` (pixels' loss plus the corrections' priors), or infinity.
    fn cost(&self, s: &State, used: &[usize], noise: &Noise, prior_weights: &[f64]) -> f64 {
        let k = self.options.loss_scale;
        let w0 = 1.0 / (noise.pixel * noise.pixel);
        let mut total = 0.0;
        for (slot, &i) in used.iter().enumerate() {
            let view = &self.views[i];
            for kk in 0..view.board.len() {
                match point_residual(self.setup, s, view, &s.corrections[i], kk) {
                    Some(r) => total += self.options.loss.rho(r.norm_squared() * w0, k),
                    None => return f64::INFINITY,
                }
            }
            if noise.robot {
                total += prior_mahalanobis(&s.corrections[i], noise) * prior_weights[slot];
            }
        }
        total
    }

    fn apply(&self, s: &State, dg: &DVector<f64>, dd: &[(usize, Vector6<f64>)]) -> State {
        let step = |t: &Isometry3<f64>, w: Vector3<f64>, v: Vector3<f64>| {
            Isometry3::from_parts(Translation3::from(t.translation.vector + v), t.rotation * so3_exp(&w))
        };
        let v3 = |k: usize| Vector3::new(dg[k], dg[k + 1], dg[k + 2]);
        let mut out = s.clone();
        out.x = step(&s.x, v3(0), v3(3));
        out.y = step(&s.y, v3(6), v3(9));
        if self.refine_intrinsics() {
            let q = s.camera.parameters() + dg.rows(12, self.layout.intrinsics);
            out.camera = s.camera.with_parameters(&q);
        }
        for (i, d) in dd {
            out.corrections[*i] += d;
        }
        out
    }
}

fn prior_mahalanobis(d: &Vector6<f64>, noise: &Noise) -> f64 {
    d.component_mul(d).dot(&noise.prior())
}

/// The normal equations reduced to the globals, and what is needed to recover the corrections
/// and the covariances: per used view, `C_i^-1` and `B_i`.
struct Reduced {
    s: DMatrix<f64>,
    rhs: DVector<f64>,
    c_inv: Vec<Matrix6<f64>>,
    b: Vec<DMatrix<f64>>,
    gc: Vec<Vector6<f64>>,
    pixel_ss: f64,
    pixel_count: usize,
}

/// Assembles and reduces; `lambda` damps the diagonals (Marquardt). `None` when a point falls
/// behind the camera or a block is singular.
fn reduce(
    p: &Problem<'_>,
    s: &State,
    used: &[usize],
    noise: &Noise,
    prior_weights: &[f64],
    lambda: f64,
) -> Option<Reduced> {
    let g = p.layout.globals();
    let mut h = DMatrix::zeros(g, g);
    let mut rhs = DVector::zeros(g);
    let mut out = Reduced {
        s: DMatrix::zeros(g, g),
        rhs: DVector::zeros(g),
        c_inv: Vec::new(),
        b: Vec::new(),
        gc: Vec::new(),
        pixel_ss: 0.0,
        pixel_count: 0,
    };
    for (slot, &i) in used.iter().enumerate() {
        let mut bl = p.blocks(s, i, noise, prior_weights[slot])?;
        for d in 0..g {
            bl.a[(d, d)] *= 1.0 + lambda;
        }
        h += &bl.a;
        rhs += &bl.ga;
        out.pixel_ss += bl.pixel_ss;
        out.pixel_count += bl.pixel_count;
        if noise.robot {
            for d in 0..6 {
                bl.c[(d, d)] *= 1.0 + lambda;
            }
            let c_inv = bl.c.cholesky()?.inverse();
            let bc = &bl.b * DMatrix::from_column_slice(6, 6, c_inv.as_slice());
            h -= &bc * bl.b.transpose();
            rhs -= &bc * DVector::from_column_slice(bl.gc.as_slice());
            out.c_inv.push(c_inv);
            out.b.push(bl.b);
            out.gc.push(bl.gc);
        }
    }
    out.s = h;
    out.rhs = rhs;
    Some(out)
}

/// Solves the reduced system: the global step and each used view's correction step.
fn solve_step(r: &Reduced, used: &[usize], robot: bool) -> Option<(DVector<f64>, Vec<(usize, Vector6<f64>)>)> {
    let dg = -r.s.clone().cholesky()?.solve(&r.rhs);
    let mut dd = Vec::new();
    if robot {
        for (slot, &i) in used.iter().enumerate() {
            let bt_dg = r.b[slot].transpose() * &dg;
            let v = Vector6::from_iterator(bt_dg.iter().copied());
            dd.push((i, -(r.c_inv[slot] * (r.gc[slot] + v))));
        }
    }
    Some((dg, dd))
}

/// Pixel refinement of X and Y (and the intrinsics) from `(x0, y0)`: see the module docs.
///
/// Errors: `InsufficientData` with fewer than 3 views or a view with fewer than 4 points;
/// `InvalidInput` for non-finite data or points behind the camera at the start;
/// `DegenerateMotion` when the normal equations are singular (the views cannot determine X and Y).
pub fn refine_pixels(
    views: &[View],
    setup: Setup,
    camera: &Camera,
    x0: &Isometry3<f64>,
    y0: &Isometry3<f64>,
    options: &PixelOptions,
) -> Result<PixelFit> {
    check(views, options)?;
    let layout = Layout { intrinsics: if options.refine_intrinsics { camera.parameter_count() } else { 0 } };
    let problem = Problem { views, setup, layout, options };
    let start = State { x: *x0, y: *y0, camera: camera.clone(), corrections: vec![Vector6::zeros(); views.len()] };
    let rms_start: Vec<f64> = (0..views.len()).map(|i| view_rms(&problem, &start, i, &Vector6::zeros())).collect();
    if rms_start.iter().any(|v| !v.is_finite()) {
        let i = rms_start.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(Error::invalid(
            Location::at("views", i),
            "the starting X and Y put board points behind the camera in this view",
            "check the setup and the robot poses' convention (base_T_flange), or start from a pose-based X",
        ));
    }
    let mut used: Vec<usize> = (0..views.len()).collect();
    let mut state = start.clone();
    let mut noise = initial_noise(&problem, &state, options);
    let mut iterations = 0;
    let mut converged;
    let mut statistics;
    // Fit, test every view against the chain, and refit without those far beyond the noise (a
    // view set aside may come back when the refit agrees with it; a few passes at most).
    let limit = chi2_6_quantile(options.reject_quantile);
    let mut pass = 0;
    loop {
        let fit = fit_with_variances(&problem, state.clone(), &used, noise, options)?;
        state = fit.state;
        noise = fit.noise;
        iterations += fit.iterations;
        converged = fit.converged;
        statistics = view_statistics(&problem, &state, &used, &noise, &fit.reduced);
        let keep: Vec<usize> = (0..views.len()).filter(|&i| statistics[i] <= limit).collect();
        pass += 1;
        if keep == used || keep.len() < 3 || pass >= 4 {
            break;
        }
        used = keep;
    }
    let weights = prior_weights(&state, &used, &noise);
    let reduced = reduce(&problem, &state, &used, &noise, &weights, 0.0).ok_or_else(singular)?;
    let covariance =
        reduced.s.clone().try_inverse().filter(|c| c.iter().all(|v| v.is_finite())).ok_or_else(singular)?;
    let dof = (reduced.pixel_count as f64 - layout_dof(&problem, &reduced, &noise, &weights, &covariance)).max(1.0);
    let chi2 = reduced.pixel_ss / dof;
    let views_out = (0..views.len())
        .map(|i| {
            let d = state.corrections[i];
            ViewFit {
                rms_start: rms_start[i],
                rms_final: view_rms(&problem, &state, i, &Vector6::zeros()),
                rms_fitted: view_rms(&problem, &state, i, &d),
                correction: (Vector3::new(d[0], d[1], d[2]).norm(), Vector3::new(d[3], d[4], d[5]).norm()),
                statistic: statistics[i],
                used: used.contains(&i),
                points: views[i].board.len(),
                pose_sigma: pose_sigma(&problem, &state, i, &d, noise.pixel),
            }
        })
        .collect();
    Ok(PixelFit {
        x: state.x,
        y: state.y,
        camera: state.camera,
        covariance,
        pixel_sigma: noise.pixel,
        robot_sigma: if noise.robot { (noise.rotation, noise.translation) } else { (0.0, 0.0) },
        estimated: (options.pixel_noise.is_none(), options.robot_noise.is_none()),
        chi2_per_dof: chi2,
        views: views_out,
        iterations,
        converged,
    })
}

fn singular() -> Error {
    Error::DegenerateMotion {
        reason: "the images cannot determine X and Y (the pixel refinement's information matrix is singular); \
                 record views with rotations about at least two different axes"
            .into(),
    }
}

fn check(views: &[View], options: &PixelOptions) -> Result<()> {
    if views.len() < 3 {
        return Err(Error::InsufficientData {
            need: 3,
            got: views.len(),
            what: "views for the pixel refinement".into(),
            remedy: "use at least three images with the board detected".into(),
        });
    }
    for (i, v) in views.iter().enumerate() {
        if v.board.len() != v.pixels.len() {
            return Err(Error::ShapeMismatch {
                location: Location::at("views", i),
                expected: format!("one pixel per board point ({})", v.board.len()),
                got: format!("{} pixels", v.pixels.len()),
                remedy: "pass the detected pixels in the order of the board points".into(),
            });
        }
        if v.board.len() < 4 {
            return Err(Error::InsufficientData {
                need: 4,
                got: v.board.len(),
                what: format!("board points in view {i}"),
                remedy: "drop views with fewer than 4 detected points".into(),
            });
        }
        let finite = v.board.iter().all(|p| p.iter().all(|c| c.is_finite()))
            && v.pixels.iter().all(|p| p.iter().all(|c| c.is_finite()));
        if !finite {
            return Err(Error::invalid(Location::at("views", i), "contains NaN or infinity", "pass finite points"));
        }
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if options.pixel_noise.is_some_and(|v| !positive(v)) {
        return Err(Error::invalid(Location::whole("pixel_noise"), "must be a positive number of pixels", "e.g. 0.3"));
    }
    if let Some((r, t)) = options.robot_noise {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(r) && ok(t)) || ((r == 0.0) != (t == 0.0)) {
            return Err(Error::invalid(
                Location::whole("robot_noise"),
                format!("must be (rotation rad, translation m), both positive or both 0, got ({r}, {t})"),
                "e.g. (1e-4, 1e-4), or (0, 0) to take the robot poses as exact",
            ));
        }
    }
    if !(options.loss_scale.is_finite() && options.loss_scale > 0.0) || options.max_iterations == 0 {
        return Err(Error::invalid(
            Location::whole("pixel options"),
            "loss_scale must be positive and max_iterations at least 1",
            "use the defaults",
        ));
    }
    if !(options.reject_quantile > 0.0 && options.reject_quantile <= 1.0) {
        return Err(Error::invalid(
            Location::whole("reject_quantile"),
            "must be a probability in (0, 1]",
            "use e.g. 0.999 (1 keeps every view)",
        ));
    }
    Ok(())
}

/// RMS pixel error of view `i` with the correction `d`, infinity if a point is behind the camera.
fn view_rms(p: &Problem<'_>, s: &State, i: usize, d: &Vector6<f64>) -> f64 {
    let view = &p.views[i];
    let mut ss = 0.0;
    for k in 0..view.board.len() {
        match point_residual(p.setup, s, view, d, k) {
            Some(r) => ss += r.norm_squared(),
            None => return f64::INFINITY,
        }
    }
    (ss / view.board.len() as f64).sqrt()
}

/// One sigma of view `i`'s camera pose (a left perturbation of camera_T_target) from its pixels
/// alone at pixel noise `sigma`; infinite when its points cannot determine it.
fn pose_sigma(p: &Problem<'_>, s: &State, i: usize, d: &Vector6<f64>, sigma: f64) -> [f64; 6] {
    let view = &p.views[i];
    let mut info = Matrix6::zeros();
    for k in 0..view.board.len() {
        let (c, _, _) = point_in_camera(p.setup, &view.robot, d, &s.x, &s.y, &view.board[k]);
        let Some(proj) = s.camera.project_with_jacobians(&c, false) else { continue };
        // p <- exp(xi) p: d p / d (w, v) = [-[p]x, I].
        let mut dp = SMatrix::<f64, 3, 6>::zeros();
        dp.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&c)));
        dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&Matrix3::identity());
        let j = proj.d_point * dp;
        info += j.transpose() * j / (sigma * sigma);
    }
    match info.cholesky() {
        Some(c) => {
            let cov = c.inverse();
            std::array::from_fn(|k| cov[(k, k)].max(0.0).sqrt())
        }
        None => [f64::INFINITY; 6],
    }
}

/// Starting noise: the pixel noise from each view's own best fit (its correction free, i.e. a
/// PnP pose), the robot noise from those corrections; stated values as given.
fn initial_noise(p: &Problem<'_>, s: &State, options: &PixelOptions) -> Noise {
    let robot = options.robot_noise != Some((0.0, 0.0));
    let mut ss = 0.0;
    let mut dof = 0.0;
    let (mut rot, mut trans) = (0.0, 0.0);
    for i in 0..p.views.len() {
        let (d, view_ss) = free_correction(p, s, i);
        ss += view_ss;
        dof += (2 * p.views[i].board.len()) as f64 - 6.0;
        rot += Vector3::new(d[0], d[1], d[2]).norm_squared();
        trans += Vector3::new(d[3], d[4], d[5]).norm_squared();
    }
    let n = (3 * p.views.len()) as f64;
    let pixel = options.pixel_noise.unwrap_or_else(|| (ss / dof.max(1.0)).sqrt().max(1e-3));
    let (rotation, translation) = match options.robot_noise {
        Some((r, t)) if r > 0.0 => (r, t),
        Some(_) => (1.0, 1.0),
        None => ((rot / n).sqrt().max(ROBOT_FLOOR), (trans / n).sqrt().max(ROBOT_FLOOR)),
    };
    Noise { pixel, rotation, translation, robot }
}

/// The correction that fits view `i`'s pixels alone (X, Y and the camera fixed; Gauss-Newton from
/// zero), and the view's squared pixel error with it.
fn free_correction(p: &Problem<'_>, s: &State, i: usize) -> (Vector6<f64>, f64) {
    let view = &p.views[i];
    let mut d = Vector6::zeros();
    let ss_at = |d: &Vector6<f64>| {
        (0..view.board.len())
            .map(|k| point_residual(p.setup, s, view, d, k).map_or(f64::INFINITY, |r| r.norm_squared()))
            .sum::<f64>()
    };
    let mut ss = ss_at(&d);
    for _ in 0..20 {
        let mut c = Matrix6::zeros();
        let mut g = Vector6::zeros();
        for k in 0..view.board.len() {
            let Some((r, _, jd)) = pixel_residual_and_jacobian(
                p.setup,
                &s.camera,
                &view.robot,
                &d,
                &s.x,
                &s.y,
                &view.board[k],
                &view.pixels[k],
                false,
            ) else {
                return (d, ss);
            };
            c += jd.transpose() * jd;
            g += jd.transpose() * r;
        }
        for k in 0..6 {
            c[(k, k)] *= 1.0 + 1e-9;
        }
        let Some(chol) = c.cholesky() else { break };
        let step = -chol.solve(&g);
        let next = d + step;
        let next_ss = ss_at(&next);
        if !(next_ss <= ss) {
            break;
        }
        d = next;
        let done = ss - next_ss <= 1e-12 * ss.max(1e-300);
        ss = next_ss;
        if done {
            break;
        }
    }
    (d, ss)
}

struct VarianceFit {
    state: State,
    noise: Noise,
    iterations: usize,
    converged: bool,
    reduced: Reduced,
}

/// Alternates Levenberg-Marquardt on the parameters with REML updates of the free variances
/// until both settle.
fn fit_with_variances(
    p: &Problem<'_>,
    mut state: State,
    used: &[usize],
    mut noise: Noise,
    options: &PixelOptions,
) -> Result<VarianceFit> {
    let mut iterations = 0;
    let mut converged = false;
    let rounds = if options.pixel_noise.is_none() || (noise.robot && options.robot_noise.is_none()) {
        options.max_iterations
    } else {
        1
    };
    for _round in 0..rounds {
        let weights = prior_weights(&state, used, &noise);
        let (next, its, settled) = levenberg_marquardt(p, state, used, &noise, &weights, options.max_iterations)?;
        state = next;
        iterations += its;
        let reduced = reduce(p, &state, used, &noise, &weights, 0.0).ok_or_else(singular)?;
        let updated = update_variances(p, &state, used, &noise, &weights, &reduced, options)?;
        let change = relative_change(&noise, &updated);
        noise = updated;
        if change < 1e-4 && settled {
            converged = true;
            break;
        }
        if rounds == 1 {
            converged = settled;
        }
    }
    let weights = prior_weights(&state, used, &noise);
    let reduced = reduce(p, &state, used, &noise, &weights, 0.0).ok_or_else(singular)?;
    Ok(VarianceFit { state, noise, iterations, converged, reduced })
}

fn relative_change(a: &Noise, b: &Noise) -> f64 {
    let rel = |x: f64, y: f64| ((x - y) / x.max(1e-300)).abs();
    rel(a.pixel, b.pixel).max(rel(a.rotation, b.rotation)).max(rel(a.translation, b.translation))
}

/// The corrections' prior weights: Huber on each correction's Mahalanobis distance, at the
/// chi-square 6 quantile of 99.9%, so that a grossly wrong robot pose loosens its own prior
/// instead of bending X, while every correction the noise explains keeps its full weight (and
/// the variance estimate stays unbiased).
fn prior_weights(state: &State, used: &[usize], noise: &Noise) -> Vec<f64> {
    let k = chi2_6_quantile(0.999).sqrt();
    used.iter()
        .map(
            |&i| if noise.robot { Loss::Huber.weight(prior_mahalanobis(&state.corrections[i], noise), k) } else { 1.0 },
        )
        .collect()
}

/// Levenberg-Marquardt with fixed variances and weights: `(state, iterations, settled)`.
fn levenberg_marquardt(
    p: &Problem<'_>,
    mut state: State,
    used: &[usize],
    noise: &Noise,
    weights: &[f64],
    max_iterations: usize,
) -> Result<(State, usize, bool)> {
    let mut lambda = 1e-4;
    let mut current = p.cost(&state, used, noise, weights);
    let mut iterations = 0;
    for _ in 0..max_iterations {
        iterations += 1;
        let mut accepted = false;
        for _ in 0..12 {
            let Some(reduced) = reduce(p, &state, used, noise, weights, lambda) else {
                lambda *= 10.0;
                continue;
            };
            let Some((dg, dd)) = solve_step(&reduced, used, noise.robot) else {
                lambda *= 10.0;
                continue;
            };
            let next = p.apply(&state, &dg, &dd);
            let cost = p.cost(&next, used, noise, weights);
            if cost <= current {
                let gain = current - cost;
                state = next;
                lambda = (lambda * 0.3).max(1e-10);
                let done = gain <= 1e-10 * current.max(1e-300) || dg.norm() < 1e-13;
                current = cost;
                accepted = true;
                if done {
                    return Ok((state, iterations, true));
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No step lowers the cost: at a minimum to working precision.
            return Ok((state, iterations, true));
        }
    }
    Ok((state, iterations, false))
}

/// Per used view, the trace of `u_i P C_ii` (how much of its correction the prior, not the data,
/// determines) split into rotation and translation; `C_ii = C^-1 + C^-1 B^T S^-1 B C^-1`.
fn prior_traces(r: &Reduced, cov: &DMatrix<f64>, noise: &Noise, weights: &[f64]) -> Vec<(f64, f64)> {
    let prior = noise.prior();
    r.c_inv
        .iter()
        .zip(&r.b)
        .zip(weights)
        .map(|((ci, b), &u)| {
            let ci_d = DMatrix::from_column_slice(6, 6, ci.as_slice());
            let cb = &ci_d * b.transpose();
            let cii = &ci_d + &cb * cov * cb.transpose();
            let rot: f64 = (0..3).map(|k| cii[(k, k)] * prior[k] * u).sum();
            let trans: f64 = (3..6).map(|k| cii[(k, k)] * prior[k] * u).sum();
            (rot, trans)
        })
        .collect()
}

/// Effective number of parameters the pixels paid for: all parameters less what the priors hold.
fn layout_dof(p: &Problem<'_>, r: &Reduced, noise: &Noise, weights: &[f64], cov: &DMatrix<f64>) -> f64 {
    let globals = p.layout.globals() as f64;
    if !noise.robot {
        return globals;
    }
    let traces = prior_traces(r, cov, noise, weights);
    globals + traces.iter().map(|(a, b)| 6.0 - a - b).sum::<f64>()
}

/// REML (EM form) updates of the free variances.
fn update_variances(
    p: &Problem<'_>,
    state: &State,
    used: &[usize],
    noise: &Noise,
    weights: &[f64],
    r: &Reduced,
    options: &PixelOptions,
) -> Result<Noise> {
    let cov = r.s.clone().try_inverse().ok_or_else(singular)?;
    let mut out = *noise;
    let mut edf = p.layout.globals() as f64;
    if noise.robot {
        let traces = prior_traces(r, &cov, noise, weights);
        let (mut ss_r, mut ss_t, mut q_r, mut q_t) = (0.0, 0.0, 0.0, 0.0);
        for ((slot, &i), (tr_r, tr_t)) in used.iter().enumerate().zip(&traces) {
            let d = &state.corrections[i];
            ss_r += weights[slot] * Vector3::new(d[0], d[1], d[2]).norm_squared();
            ss_t += weights[slot] * Vector3::new(d[3], d[4], d[5]).norm_squared();
            q_r += 3.0 - tr_r;
            q_t += 3.0 - tr_t;
        }
        edf += q_r + q_t;
        if options.robot_noise.is_none() {
            let floor = ROBOT_FLOOR * ROBOT_FLOOR;
            out.rotation = if q_r > 1e-9 { (ss_r / q_r).max(floor).sqrt() } else { ROBOT_FLOOR };
            out.translation = if q_t > 1e-9 { (ss_t / q_t).max(floor).sqrt() } else { ROBOT_FLOOR };
        }
    }
    if options.pixel_noise.is_none() {
        // pixel_ss is in units of the current sigma^2.
        let dof = (r.pixel_count as f64 - edf).max(1.0);
        out.pixel = (noise.pixel * (r.pixel_ss / dof).sqrt()).max(1e-4);
    }
    Ok(out)
}

/// Per view (used or not), the chi-square statistic of its robot pose against the chain: the
/// correction that fits its pixels alone, `d`, against its predicted covariance (the robot noise,
/// the correction's own uncertainty from the pixels, and X and Y's uncertainty propagated).
fn view_statistics(p: &Problem<'_>, s: &State, used: &[usize], noise: &Noise, r: &Reduced) -> Vec<f64> {
    let cov = r.s.clone().try_inverse().unwrap_or_else(|| DMatrix::zeros(r.s.nrows(), r.s.ncols()));
    let g = p.layout.globals();
    let prior_cov =
        if noise.robot { Matrix6::from_diagonal(&noise.prior().map(|v| 1.0 / v)) } else { Matrix6::zeros() };
    let w0 = 1.0 / (noise.pixel * noise.pixel);
    let k = p.options.loss_scale;
    (0..p.views.len())
        .map(|i| {
            let (d, _) = free_correction(p, s, i);
            // The view's pixel information about its correction (C0) and the coupling to the
            // globals (B0), at the free correction.
            let view = &p.views[i];
            let mut c0 = Matrix6::zeros();
            let mut b0 = DMatrix::zeros(g, 6);
            for kk in 0..view.board.len() {
                let Some((res, jg, jd)) = pixel_residual_and_jacobian(
                    p.setup,
                    &s.camera,
                    &view.robot,
                    &d,
                    &s.x,
                    &s.y,
                    &view.board[kk],
                    &view.pixels[kk],
                    p.refine_intrinsics(),
                ) else {
                    return f64::INFINITY;
                };
                let u = p.options.loss.weight(res.norm_squared() * w0, k) * w0;
                c0 += u * jd.transpose() * jd;
                b0 += u * jg.transpose() * jd;
            }
            let Some(c0_inv) = c0.cholesky().map(|c| c.inverse()) else { return f64::INFINITY };
            // d = -(C0^-1 B0^T) dg to first order in the globals.
            let k_mat = DMatrix::from_column_slice(6, 6, c0_inv.as_slice()) * b0.transpose();
            let globals = &k_mat * &cov * k_mat.transpose();
            // A used view's own pixels are in the globals' estimate, which then follows it: its
            // statistic is taken against the spread without that share (the globals' part counts
            // only for views left out).
            let share = if used.contains(&i) { 0.0 } else { 1.0 };
            let total = prior_cov + c0_inv + Matrix6::from_fn(|a, b| globals[(a, b)]) * share;
            match total.cholesky() {
                Some(c) => (d.transpose() * c.solve(&d))[(0, 0)],
                None => f64::INFINITY,
            }
        })
        .collect()
}

/// The chi-square quantile with 6 degrees of freedom (Wilson-Hilferty; within 1% from 0.5 to
/// 0.9999, exact enough for a rejection threshold); 1 gives infinity.
pub fn chi2_6_quantile(probability: f64) -> f64 {
    if probability >= 1.0 {
        return f64::INFINITY;
    }
    let z = super::quantile::normal_quantile(probability);
    let k: f64 = 6.0;
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::LensModel;

    #[test]
    fn chi2_quantiles_are_close_to_the_tables() {
        // scipy.stats.chi2.ppf(p, 6)
        for (p, exact) in [(0.5, 5.3481), (0.95, 12.5916), (0.99, 16.8119), (0.999, 22.4577)] {
            let q = chi2_6_quantile(p);
            assert!((q - exact).abs() < 0.01 * exact, "{p}: {q} vs {exact}");
        }
    }

    #[test]
    fn jacobians_match_central_differences() {
        let k = Matrix3::new(900.0, 0.0, 640.0, 0.0, 905.0, 480.0, 0.0, 0.0, 1.0);
        let camera = Camera::new(LensModel::Pinhole, &k, &[0.05, -0.02, 0.001, 0.0005, 0.003])
            .unwrap_or_else(|_| unreachable!());
        let fisheye =
            Camera::new(LensModel::Fisheye, &k, &[0.04, -0.01, 0.002, -0.0004]).unwrap_or_else(|_| unreachable!());
        let x = Isometry3::new(Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.3, -0.2, 0.1));
        let m = Isometry3::new(Vector3::new(0.4, 0.1, 0.6), Vector3::new(0.5, 0.4, -0.3));
        let d = Vector6::new(0.01, -0.02, 0.005, 0.003, -0.001, 0.002);
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            // Y such that the board sits 0.5 m in front of the camera.
            let c = Isometry3::new(Vector3::new(0.02, -0.01, 0.5), Vector3::new(2.9, 0.1, 0.2));
            let mt = corrected(&m, &d);
            let y = match setup {
                Setup::EyeInHand => mt * x * c,
                Setup::EyeToHand => mt.inverse() * x * c,
            };
            for cam in [&camera, &fisheye] {
                let board = Vector3::new(0.03, 0.06, 0.0);
                let pixel = Vector2::new(600.0, 500.0);
                let Some((r0, jg, jd)) = pixel_residual_and_jacobian(setup, cam, &m, &d, &x, &y, &board, &pixel, true)
                else {
                    unreachable!()
                };
                let n = cam.parameter_count();
                let h = 1e-7;
                let layout = Layout { intrinsics: n };
                let views = [View { robot: m, board: vec![board], pixels: vec![pixel] }];
                let options = PixelOptions::default();
                let problem = Problem { views: &views, setup, layout, options: &options };
                let state = State { x, y, camera: cam.clone(), corrections: vec![d] };
                let eval = |s: &State| {
                    point_residual(setup, s, &views[0], &s.corrections[0], 0).unwrap_or_else(|| unreachable!())
                };
                assert!((eval(&state) - r0).norm() < 1e-9);
                for k in 0..12 + n {
                    let scale = if k >= 12 { cam.parameters()[k - 12].abs().max(1e-2) } else { 1.0 };
                    let mut e = DVector::zeros(12 + n);
                    e[k] = h * scale;
                    let fd = (eval(&problem.apply(&state, &e, &[])) - eval(&problem.apply(&state, &-e.clone(), &[])))
                        / (2.0 * h * scale);
                    let an = jg.column(k);
                    assert!((fd - an).norm() < 1e-4 * (1.0 + an.norm()), "{setup:?} global {k}: {fd} vs {an}");
                }
                for k in 0..6 {
                    let mut e = Vector6::zeros();
                    e[k] = h;
                    let plus = problem.apply(&state, &DVector::zeros(12 + n), &[(0, e)]);
                    let minus = problem.apply(&state, &DVector::zeros(12 + n), &[(0, -e)]);
                    let fd = (eval(&plus) - eval(&minus)) / (2.0 * h);
                    let an = jd.column(k);
                    assert!((fd - an).norm() < 1e-4 * (1.0 + an.norm()), "{setup:?} correction {k}: {fd} vs {an}");
                }
            }
        }
    }
}
