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
//! - the pixel is `u_ij = pi(K, d; C_i P_j) + e_ij`, `e_ij ~ N(0, s_px^2 I)`, with a robust loss
//!   (Huber by default) on each point.
//!
//! This is Koide and Menegatti's (RA-L 2019) graph with the robot poses as soft constraints, and
//! calibration-rs' per-view corrections held by priors, with one difference that matters on real
//! data: the three variances are estimated from the data by REML ([`noise`]). The data identify
//! them here, the pixel noise from each image's own fit and the robot's from the chain's misfit
//! beyond it (`../shared/design/REAL_DATA.md`); a fixed prior helps where the robot dominates
//! the error and hurts where the camera does.
//!
//! The corrections enter as 6 parameters per view, reduced away by the Schur complement of their
//! block-diagonal normal equations ([`normal`]), so the cost is linear in the number of views.
//! Parameters and covariance layout: `(w_x, v_x, w_y, v_y)` as in [`super::poses`], then the
//! intrinsics ([`crate::camera::Camera::parameters`]).
//!
//! A view whose robot pose disagrees with the chain far beyond what the noise predicts
//! ([`views::statistic`], chi-square 6 at `reject_quantile`) is set aside and the fit repeated;
//! a view set aside comes back if the refit agrees with it.
//!
//! Intrinsics: [`IntrinsicsMode::Auto`] refines them only when the data call for it, by BIC: with
//! the noise of the fit with the intrinsics fixed plus a detector's systematic error
//! ([`DETECTOR_BIAS_PX`]), refining them must lower the chi-square by more than `k ln n` (k
//! intrinsics, n pixel coordinates). Intrinsics calibrated from the same images
//! already fit their pixels; refining them with the chain then mostly lets them absorb robot
//! errors (on the real ChArUco recording this made held-out images worse), while intrinsics that
//! do not fit (a missing distortion model) gain far beyond the penalty.

mod chain;
pub mod noise;
mod normal;
mod views;

pub use chain::{corrected, right_jacobian, ViewChain};

use super::Loss;
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::rotation::so3_exp;
use crate::motion::Setup;
use nalgebra::{DMatrix, DVector, Isometry3, Translation3, Vector2, Vector3, Vector6};
use noise::{Free, Noise, ROBOT_FLOOR};
use normal::{reduce, solve, view_blocks, Linearisation, ViewBlocks};

/// One image: the robot pose it was taken at and its detected board points.
#[derive(Debug, Clone)]
pub struct View {
    /// base_T_flange as measured.
    pub robot: Isometry3<f64>,
    /// Board points in the target frame (metres).
    pub board: Vec<Vector3<f64>>,
    /// Their detected pixels, in the same order.
    pub pixels: Vec<Vector2<f64>>,
    /// camera_T_target from this view's pixels alone (its PnP pose), when known: the view's test
    /// against the chain also starts its free fit there, so a view far from the chain (a board
    /// detected turned by 180 degrees) is judged at its own optimum, not at a local one near the
    /// chain.
    pub camera_pose: Option<Isometry3<f64>>,
}

/// Whether the intrinsics are refined with X and Y.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntrinsicsMode {
    /// As given.
    Fixed,
    /// fx, fy, cx, cy and the distortion coefficients (all but tilt).
    Refine,
    /// Refined when that lowers the chi-square by more than BIC's penalty (module docs).
    Auto,
}

impl IntrinsicsMode {
    /// Names as the bindings accept them.
    pub const NAMES: [&'static str; 3] = ["fixed", "refine", "auto"];

    /// The mode for a name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "fixed" => Ok(IntrinsicsMode::Fixed),
            "refine" => Ok(IntrinsicsMode::Refine),
            "auto" => Ok(IntrinsicsMode::Auto),
            _ => Err(Error::invalid(
                Location::whole("intrinsics"),
                format!("unknown mode {name:?}"),
                format!("use one of {}", Self::NAMES.join(", ")),
            )),
        }
    }

    /// The name, as in [`IntrinsicsMode::NAMES`].
    pub fn as_str(self) -> &'static str {
        match self {
            IntrinsicsMode::Fixed => "fixed",
            IntrinsicsMode::Refine => "refine",
            IntrinsicsMode::Auto => "auto",
        }
    }
}

/// Settings of [`refine_pixels`].
#[derive(Debug, Clone, PartialEq)]
pub struct PixelOptions {
    /// Whether the intrinsics are refined.
    pub intrinsics: IntrinsicsMode,
    /// Pixel noise (one sigma per coordinate, px); `None` estimates it.
    pub pixel_noise: Option<f64>,
    /// Robot pose noise (rotation rad, translation m, per component, flange frame); `None`
    /// estimates it; `Some((0, 0))` takes the robot poses as exact.
    pub robot_noise: Option<(f64, f64)>,
    /// Loss on each point's residual.
    pub loss: Loss,
    /// Scale of the robust loss in sigmas of the pixel noise.
    pub loss_scale: f64,
    /// Levenberg-Marquardt iterations per variance round, and the rounds' cap.
    pub max_iterations: usize,
    /// Chi-square (6 dof) quantile beyond which a view's robot pose is set aside; 1 keeps all.
    pub reject_quantile: f64,
    /// The corner detector's systematic error (px) that [`IntrinsicsMode::Auto`] adds to the
    /// pixel noise in its test ([`DETECTOR_BIAS_PX`]); 0 for plain BIC.
    pub detector_bias: f64,
}

impl Default for PixelOptions {
    fn default() -> Self {
        Self {
            intrinsics: IntrinsicsMode::Fixed,
            pixel_noise: None,
            robot_noise: None,
            loss: Loss::Huber,
            loss_scale: 3.0,
            max_iterations: 50,
            reject_quantile: 0.999,
            detector_bias: DETECTOR_BIAS_PX,
        }
    }
}

impl PixelOptions {
    /// Checks every setting; the error names the bad one (by its field's name).
    pub fn validate(&self) -> Result<()> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if self.pixel_noise.is_some_and(|v| !positive(v)) {
            return Err(Error::invalid(
                Location::whole("pixel_noise"),
                "must be a positive number of pixels",
                "e.g. 0.3",
            ));
        }
        if let Some((r, t)) = self.robot_noise {
            let ok = |v: f64| v.is_finite() && v >= 0.0;
            if !(ok(r) && ok(t)) || ((r == 0.0) != (t == 0.0)) {
                return Err(Error::invalid(
                    Location::whole("robot_noise"),
                    format!("must be (rotation rad, translation m), both positive or both 0, got ({r}, {t})"),
                    "e.g. (1e-4, 1e-4), or (0, 0) to take the robot poses as exact",
                ));
            }
        }
        if !(self.loss_scale.is_finite() && self.loss_scale > 0.0) {
            return Err(Error::invalid(Location::whole("loss_scale"), "must be a positive number of sigmas", "e.g. 3"));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid(Location::whole("max_iterations"), "must be at least 1", "e.g. 50"));
        }
        if !(self.reject_quantile > 0.0 && self.reject_quantile <= 1.0) {
            return Err(Error::invalid(
                Location::whole("reject_quantile"),
                "must be a probability in (0, 1]",
                "use e.g. 0.999 (1 keeps every view)",
            ));
        }
        if !(self.detector_bias.is_finite() && self.detector_bias >= 0.0) {
            return Err(Error::invalid(
                Location::whole("detector_bias"),
                "must be a number of pixels, 0 or more",
                format!("e.g. {DETECTOR_BIAS_PX} (0 for plain BIC)"),
            ));
        }
        Ok(())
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
    /// The view's robot-pose test statistic (chi-square, 6 dof under the model); `f64::MAX` where
    /// the view cannot be tested (its pixels fit no pose of the board, or say nothing of it), as
    /// is any error here of a view whose points fall behind the camera: every number of a fit is
    /// finite.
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
    /// The camera, refined when the intrinsics were.
    pub camera: Camera,
    /// Whether the intrinsics were refined (with [`IntrinsicsMode::Auto`], what BIC chose).
    pub intrinsics_refined: bool,
    /// BIC's chi-square drop from refining the intrinsics (in units of the pixel noise plus
    /// [`DETECTOR_BIAS_PX`]) and its penalty `k ln n`, when [`IntrinsicsMode::Auto`] compared them.
    pub intrinsics_test: Option<(f64, f64)>,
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
    /// Whether the last fit met its stopping rules (steps and variances settled).
    pub converged: bool,
}

/// The problem: the views, the setup and how many intrinsics are free.
pub(crate) struct Problem<'a> {
    pub views: &'a [View],
    pub setup: Setup,
    /// Free intrinsic parameters (0: fixed).
    pub intrinsics: usize,
    pub options: &'a PixelOptions,
}

impl Problem<'_> {
    /// Global parameters: 12 for X and Y, then the free intrinsics.
    pub fn globals(&self) -> usize {
        12 + self.intrinsics
    }
}

/// The parameters: X, Y, the camera and one correction per view.
#[derive(Clone)]
pub(crate) struct State {
    pub x: Isometry3<f64>,
    pub y: Isometry3<f64>,
    pub camera: Camera,
    pub corrections: Vec<Vector6<f64>>,
}

impl State {
    fn apply(&self, p: &Problem<'_>, dg: &DVector<f64>, used: &[usize], dd: &[Vector6<f64>]) -> State {
        let step = |t: &Isometry3<f64>, w: Vector3<f64>, v: Vector3<f64>| {
            Isometry3::from_parts(Translation3::from(t.translation.vector + v), t.rotation * so3_exp(&w))
        };
        let v3 = |k: usize| Vector3::new(dg[k], dg[k + 1], dg[k + 2]);
        let mut out = self.clone();
        out.x = step(&self.x, v3(0), v3(3));
        out.y = step(&self.y, v3(6), v3(9));
        if p.intrinsics > 0 {
            out.camera = self.camera.with_parameters(&(self.camera.parameters() + dg.rows(12, p.intrinsics)));
        }
        for (&i, d) in used.iter().zip(dd) {
            out.corrections[i] += d;
        }
        out
    }
}

/// Pixel refinement of X and Y (and the intrinsics) from `(x0, y0)`: see the module docs.
///
/// Errors: `InsufficientData` with fewer than 3 views or a view with fewer than 4 points;
/// `InvalidInput` for non-finite data, bad options, or points behind the camera at the start;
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
    let fixed = Problem { views, setup, intrinsics: 0, options };
    let start = State { x: *x0, y: *y0, camera: camera.clone(), corrections: vec![Vector6::zeros(); views.len()] };
    let rms_start: Vec<f64> = (0..views.len()).map(|i| views::rms(&fixed, &start, i, &Vector6::zeros())).collect();
    if let Some(i) = rms_start.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(
            Location::at("views", i),
            "the starting X and Y put board points behind the camera in this view",
            "check the setup and the robot poses' convention (base_T_flange), or start from a pose-based X",
        ));
    }
    let noise = initial_noise(&fixed, &start, options);
    let free = Free { pixel: options.pixel_noise.is_none(), robot: noise.robot && options.robot_noise.is_none() };
    let refined = Problem { views, setup, intrinsics: camera.parameter_count(), options };
    let (outcome, problem, test) = match options.intrinsics {
        IntrinsicsMode::Fixed => (fit(&fixed, start, noise, free)?, &fixed, None),
        IntrinsicsMode::Refine => (fit(&refined, start, noise, free)?, &refined, None),
        IntrinsicsMode::Auto => {
            let base = fit(&fixed, start, noise, free)?;
            // The same noise for both, the intrinsics freed from the fixed fit's answer.
            let held =
                fit_views(&refined, base.state.clone(), &base.used, base.noise, Free { pixel: false, robot: false })?;
            // The drop in units of the pixel noise plus a detector's systematic error: a change of
            // the intrinsics that moves the pixels by less than that is not told from the
            // detector's bias ([`DETECTOR_BIAS_PX`]).
            let (sigma2, bias2) = (base.noise.pixel * base.noise.pixel, options.detector_bias * options.detector_bias);
            let drop = (base.cost - held.cost).max(0.0) * sigma2 / (sigma2 + bias2);
            let n = base.blocks_count as f64;
            let penalty = refined.intrinsics as f64 * n.ln();
            if drop > penalty {
                let mut out = fit(&refined, held.state, base.noise, free)?;
                out.iterations += base.iterations + held.iterations;
                (out, &refined, Some((drop, penalty)))
            } else {
                let mut out = base;
                out.iterations += held.iterations;
                out.covariance = marginal_over_intrinsics(&refined, &out).unwrap_or(out.covariance);
                (out, &fixed, Some((drop, penalty)))
            }
        }
    };
    let state = &outcome.state;
    let views_out = (0..views.len())
        .map(|i| {
            let d = state.corrections[i];
            ViewFit {
                rms_start: rms_start[i],
                rms_final: finite(views::rms(problem, state, i, &Vector6::zeros())),
                rms_fitted: finite(views::rms(problem, state, i, &d)),
                correction: (Vector3::new(d[0], d[1], d[2]).norm(), Vector3::new(d[3], d[4], d[5]).norm()),
                statistic: finite(outcome.statistics[i]),
                used: outcome.used.contains(&i),
                points: views[i].board.len(),
                pose_sigma: views::pose_sigma(problem, state, i, outcome.noise.pixel),
            }
        })
        .collect();
    let noise = outcome.noise;
    Ok(PixelFit {
        x: state.x,
        y: state.y,
        camera: state.camera.clone(),
        intrinsics_refined: problem.intrinsics > 0,
        intrinsics_test: test,
        covariance: outcome.covariance,
        pixel_sigma: noise.pixel,
        robot_sigma: if noise.robot { (noise.rotation, noise.translation) } else { (0.0, 0.0) },
        estimated: (free.pixel, free.robot),
        chi2_per_dof: outcome.chi2_per_dof,
        views: views_out,
        iterations: outcome.iterations,
        converged: outcome.converged,
    })
}

/// Each view's camera_T_target from its pixels alone with the fit's camera (PnP with the final
/// intrinsics): the chain with the robot correction that fits the view's pixels best.
pub fn camera_poses(views: &[View], setup: Setup, fit: &PixelFit, options: &PixelOptions) -> Vec<Isometry3<f64>> {
    let problem = Problem { views, setup, intrinsics: 0, options };
    let state =
        State { x: fit.x, y: fit.y, camera: fit.camera.clone(), corrections: vec![Vector6::zeros(); views.len()] };
    (0..views.len())
        .map(|i| {
            let (d, _) = views::free_correction(&problem, &state, i, &Vector6::zeros(), fit.pixel_sigma);
            let m = corrected(&views[i].robot, &d);
            match setup {
                Setup::EyeInHand => fit.x.inverse() * m.inverse() * fit.y,
                Setup::EyeToHand => fit.x.inverse() * m * fit.y,
            }
        })
        .collect()
}

/// A fit and what follows from it.
struct Outcome {
    state: State,
    noise: Noise,
    used: Vec<usize>,
    statistics: Vec<f64>,
    covariance: DMatrix<f64>,
    chi2_per_dof: f64,
    /// Total loss (pixels and priors) at the answer, in chi-square units of its noise.
    cost: f64,
    /// Pixel coordinates fitted.
    blocks_count: usize,
    iterations: usize,
    converged: bool,
}

/// A step of X and Y below this many of their own sigmas changes nothing the answer says...
const NEGLIGIBLE_SIGMAS: f64 = 1e-3;
/// ...or, where their sigmas are not at hand, below this (rad, m: a nanometre).
const NEGLIGIBLE_STEP: f64 = 1e-9;

/// Whether the step `dg` leaves X and Y where they were: under [`NEGLIGIBLE_SIGMAS`] of their
/// `sigmas` in every parameter, or under [`NEGLIGIBLE_STEP`] without them.
fn negligible(dg: &DVector<f64>, sigmas: Option<&DVector<f64>>) -> bool {
    let step = dg.rows(0, 12);
    match sigmas {
        Some(s) => step.iter().zip(s.iter()).all(|(d, s)| d.abs() < NEGLIGIBLE_SIGMAS * s),
        None => step.amax() < NEGLIGIBLE_STEP,
    }
}

/// Fits, tests every view against the chain and refits without those far beyond the noise (a few
/// passes at most; a view set aside comes back when the refit agrees with it).
fn fit(p: &Problem<'_>, start: State, noise: Noise, free: Free) -> Result<Outcome> {
    let limit = chi2_6_quantile(p.options.reject_quantile);
    let mut used: Vec<usize> = (0..p.views.len()).collect();
    let mut state = start;
    let mut noise = noise;
    let mut iterations = 0;
    for pass in 0.. {
        let mut out = fit_views(p, state, &used, noise, free)?;
        iterations += out.iterations;
        let statistics: Vec<f64> = (0..p.views.len())
            .map(|i| views::statistic(p, &out.state, i, &out.noise, &out.covariance, used.contains(&i)))
            .collect();
        let keep: Vec<usize> = (0..p.views.len()).filter(|&i| statistics[i] <= limit).collect();
        if keep == used || keep.len() < 3 || pass >= 3 {
            out.statistics = statistics;
            out.iterations = iterations;
            return Ok(out);
        }
        used = keep;
        state = out.state;
        noise = out.noise;
    }
    unreachable!("the loop returns")
}

/// Levenberg-Marquardt on the parameters with a REML step of the free variances at every
/// iteration (from the same linearisation), on the views `used`, until the steps and the
/// variances settle.
fn fit_views(p: &Problem<'_>, mut state: State, used: &[usize], mut noise: Noise, free: Free) -> Result<Outcome> {
    let estimating = free.pixel || free.robot;
    let cap = if estimating { 4 * p.options.max_iterations } else { p.options.max_iterations };
    let mut lambda = 1e-4;
    let mut iterations = 0;
    let mut converged = false;
    let reference = pose_reference(p, &state, used, noise.pixel);
    for _ in 0..cap {
        iterations += 1;
        let mut blocks = assemble(p, &state, used, &noise).ok_or_else(behind)?;
        let mut weights = prior_weights(&state, used, &noise);
        let mut change = 0.0;
        // One sigma of each of X's and Y's parameters, where known: the scale of a negligible step.
        let mut sigmas = None;
        if estimating {
            let lin = reduce_and_invert(blocks, &state, used, &noise, &weights)?;
            sigmas = Some(DVector::from_fn(12, |k, _| lin.covariance[(k, k)].max(0.0).sqrt()));
            let corrections: Vec<Vector6<f64>> = used.iter().map(|&i| state.corrections[i]).collect();
            let updated = noise::update(&lin, &corrections, &weights, &noise, free);
            change = noise.change(&updated, reference);
            blocks = lin.blocks;
            // The pixel blocks carry 1 / sigma^2: bring them to the new sigma.
            let scale = (noise.pixel / updated.pixel).powi(2);
            blocks.iter_mut().for_each(|b| b.rescale(scale));
            noise = updated;
            weights = prior_weights(&state, used, &noise);
        }
        let current = cost_at(p, &state, used, &noise, &weights);
        let priors: Vec<Vector6<f64>> = weights.iter().map(|u| noise.prior() * *u).collect();
        let corrections: Vec<Vector6<f64>> = used.iter().map(|&i| state.corrections[i]).collect();
        let mut accepted = None;
        for _ in 0..12 {
            let step = reduce(&blocks, &priors, &corrections, noise.robot, lambda)
                .and_then(|r| solve(&blocks, &r, noise.robot));
            let Some((dg, dd)) = step else {
                lambda *= 10.0;
                continue;
            };
            let next = state.apply(p, &dg, used, &dd);
            let cost = cost_at(p, &next, used, &noise, &weights);
            if cost <= current {
                lambda = (lambda * 0.3).max(1e-10);
                accepted = Some((next, current - cost, negligible(&dg, sigmas.as_ref())));
                break;
            }
            lambda *= 10.0;
        }
        // No step lowers the cost: at a minimum to working precision.
        // Or X and Y no longer move: with a robot noise that is still being estimated the cost
        // itself shifts from one iteration to the next, so its gain alone need not vanish.
        let settled = match accepted {
            Some((next, gain, still)) => {
                state = next;
                gain <= 1e-9 * current.max(1e-300) || still
            }
            None => true,
        };
        if settled && change < 1e-3 {
            converged = true;
            break;
        }
    }
    let weights = prior_weights(&state, used, &noise);
    let lin = linearise(p, &state, used, &noise, &weights)?;
    let dof = noise::pixel_dof(&lin, &noise, &weights);
    let pixel_ss: f64 = lin.blocks.iter().map(|b| b.weighted_ss).sum();
    let cost = total_cost(&lin.blocks, &state, used, &noise, &weights);
    Ok(Outcome {
        blocks_count: lin.blocks.iter().map(|b| b.count).sum(),
        state,
        noise,
        used: used.to_vec(),
        statistics: Vec::new(),
        covariance: lin.covariance,
        chi2_per_dof: pixel_ss / dof,
        cost,
        iterations,
        converged,
    })
}

/// X's and Y's covariance at `out` (a fit with the intrinsics held at estimated values, as BIC
/// chose): their own plus what the intrinsics' error carries into them,
/// `C = S_gg^-1 + G C_K G^T`, with `G = -S_gg^-1 S_gK` how X and Y follow the intrinsics in the
/// chain's reduced system (`refined`'s, the intrinsics free) and `C_K` the intrinsics' covariance
/// where they were estimated: a calibration of these views with a free board pose per view (as
/// `cv2.calibrateCamera` does), `C_K = (sum_i A_KK,i - B_K,i C_i^-1 B_K,i^T)^-1`, each view's
/// pose eliminated by its Schur complement. Its error is uncorrelated with the chain's (the
/// chain's information about X and Y lies in the span of the views' poses, which the free
/// calibration projects out), so the two terms add.
///
/// The chain alone pins the intrinsics far better than a free-pose calibration does (the robot
/// ties the views together), so the chain's marginal `[S^-1]_gg` understated what the intrinsics
/// left in X: on rendered rigs with the intrinsics calibrated from the same images
/// (benchmarks/image_heldout.py, exact arm), X's rotation error was 2.3-2.9 times (RMS) that
/// marginal's sigma, and 27-46 times the held intrinsics' own. `Err` when the views cannot
/// determine the intrinsics without the chain (the chain's marginal is taken instead) or X and Y.
fn marginal_over_intrinsics(refined: &Problem<'_>, out: &Outcome) -> Result<DMatrix<f64>> {
    let weights = prior_weights(&out.state, &out.used, &out.noise);
    let lin = linearise(refined, &out.state, &out.used, &out.noise, &weights)?;
    let g = 12;
    let k = refined.intrinsics;
    let s = &lin.reduced.s;
    let s_gg = s.view((0, 0), (g, g)).clone_owned().cholesky().ok_or_else(singular)?;
    let follow = -s_gg.solve(&s.view((0, g), (g, k)).clone_owned());
    let (free, robust) = free_pose_intrinsics_covariance(refined, out)?;
    let own = s_gg.inverse();
    let covariance = &own + &follow * free * follow.transpose();
    if !covariance.iter().all(|v| v.is_finite()) {
        return Err(singular());
    }
    // Where the views' scatter says the intrinsics are less certain than the model does, X and Y
    // carry that (per block of three, as the pose refinement widens).
    Ok(match robust {
        Some(r) => crate::refine::lm::widen_to_misfit(&covariance, &(&own + &follow * r * follow.transpose())).0,
        None => covariance,
    })
}

/// The intrinsics' covariance from a calibration of the views `out.used` alone, each with its
/// own free board pose ([`marginal_over_intrinsics`]): the model's, `Phi^-1` with
/// `Phi = sum_i Phi_i` and `Phi_i = A_KK,i - B_K,i C_i^-1 B_K,i^T`, and the views' cluster-robust
/// (sandwich) one, `sum_i v_i v_i^T` with `v_i = L^-T (I - M_i)^-1/2 L^-1 s_i`, `Phi = L L^T`,
/// `M_i = L^-1 Phi_i L^-T` (view i's leverage) and `s_i = g_K,i - B_K,i C_i^-1 g_c,i` the view's
/// score with its pose eliminated: Bell and McCaffrey's CR2 (2002) in the intrinsics' space,
/// unbiased under the model and consistent when a view's points share errors (a detector's
/// bias over one image) the model takes as independent. `None` for the robust one where a view
/// alone decides an intrinsic.
fn free_pose_intrinsics_covariance(
    refined: &Problem<'_>,
    out: &Outcome,
) -> Result<(DMatrix<f64>, Option<DMatrix<f64>>)> {
    let k = refined.intrinsics;
    let mut information = DMatrix::<f64>::zeros(k, k);
    let mut shares = Vec::with_capacity(out.used.len());
    for &i in &out.used {
        // With the pose block (`robot = true`) whatever the robot noise: here it stands for the
        // view's free pose (a correction is a full-rank change of the camera pose).
        let b = view_blocks(refined, &out.state, i, out.noise.pixel, true).ok_or_else(behind)?;
        let pose = DMatrix::from_column_slice(6, 6, b.c.cholesky().ok_or_else(singular)?.inverse().as_slice());
        let b_k = b.b.rows(12, k).clone_owned();
        let share = b.a.view((12, 12), (k, k)) - &b_k * &pose * b_k.transpose();
        let score = b.ga.rows(12, k) - &b_k * &pose * DVector::from_column_slice(b.gc.as_slice());
        information += &share;
        shares.push((share, score));
    }
    let root = information.clone().cholesky().ok_or_else(singular)?;
    let model = root.inverse();
    if !model.iter().all(|v| v.is_finite()) {
        return Err(singular());
    }
    let l = root.l();
    let robust = (|| {
        let l_inv = l.clone().try_inverse()?;
        let mut meat = DMatrix::<f64>::zeros(k, k);
        for (share, score) in &shares {
            let a = crate::refine::lm::inverse_sqrt_of_rest(&l_inv * share * l_inv.transpose())?;
            let v = l_inv.transpose() * (a * (&l_inv * score));
            meat += &v * v.transpose();
        }
        meat.iter().all(|v| v.is_finite()).then_some(meat)
    })();
    Ok((model, robust))
}

/// A corner detector's systematic error (px), the part of the pixel error that
/// [`IntrinsicsMode::Auto`] does not take for an error of the intrinsics (the default of
/// [`PixelOptions::detector_bias`]). Detected corners carry errors shared over an image and from
/// image to image (blur, the corner's perspective, the sampling grid) that the fitted pixel noise
/// does not show as such. On the rendered rigs of benchmarks/image_heldout.py (exact arm, the
/// lens's true intrinsics given) the detections lie 0.030-0.035 px from the true projections and
/// the chain's fit leaves 0.022-0.026 px; there plain BIC (no bias) found chi-square drops of
/// 62-123 against a penalty of 67, refined the true intrinsics on 10 of 12 rigs, and X's median
/// rotation error rose from 0.0014-0.0015 deg to 0.0165-0.0179 deg: X's rotation trades off with
/// the principal point, which took up the detector's errors. Intrinsics that do not fit (a missing
/// distortion model, a focal length 1% off) move pixels by far more and are refined as before.
pub const DETECTOR_BIAS_PX: f64 = 0.05;

/// `v`, or `f64::MAX` for infinity or NaN (a number past any threshold, that stays a number).
fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        f64::MAX
    }
}

/// What the pixels alone leave of a view's pose, RMS over the views `used` and over the three
/// components: (rotation rad, translation m), the scale a robot noise is judged against.
fn pose_reference(p: &Problem<'_>, state: &State, used: &[usize], pixel: f64) -> (f64, f64) {
    let (mut rot, mut trans, mut n) = (0.0, 0.0, 0usize);
    for &i in used {
        let s = views::pose_sigma(p, state, i, pixel);
        if s.iter().all(|v| v.is_finite()) {
            rot += s[..3].iter().map(|v| v * v).sum::<f64>();
            trans += s[3..].iter().map(|v| v * v).sum::<f64>();
            n += 3;
        }
    }
    if n == 0 {
        return (0.0, 0.0);
    }
    ((rot / n as f64).sqrt(), (trans / n as f64).sqrt())
}

/// The blocks, the undamped reduction and the globals' covariance at `state`.
fn linearise(p: &Problem<'_>, state: &State, used: &[usize], noise: &Noise, weights: &[f64]) -> Result<Linearisation> {
    let blocks = assemble(p, state, used, noise).ok_or_else(behind)?;
    reduce_and_invert(blocks, state, used, noise, weights)
}

/// The undamped reduction of `blocks` and the globals' covariance.
fn reduce_and_invert(
    blocks: Vec<ViewBlocks>,
    state: &State,
    used: &[usize],
    noise: &Noise,
    weights: &[f64],
) -> Result<Linearisation> {
    let priors: Vec<Vector6<f64>> = weights.iter().map(|u| noise.prior() * *u).collect();
    let corrections: Vec<Vector6<f64>> = used.iter().map(|&i| state.corrections[i]).collect();
    let reduced = reduce(&blocks, &priors, &corrections, noise.robot, 0.0).ok_or_else(singular)?;
    let covariance = reduced
        .s
        .clone()
        .cholesky()
        .map(|c| c.inverse())
        .filter(|c| c.iter().all(|v| v.is_finite()))
        .ok_or_else(singular)?;
    Ok(Linearisation { blocks, reduced, covariance })
}

fn assemble(p: &Problem<'_>, state: &State, used: &[usize], noise: &Noise) -> Option<Vec<ViewBlocks>> {
    used.iter().map(|&i| view_blocks(p, state, i, noise.pixel, noise.robot)).collect()
}

/// The pixels' loss plus the corrections' weighted priors (chi-square units).
fn total_cost(blocks: &[ViewBlocks], state: &State, used: &[usize], noise: &Noise, weights: &[f64]) -> f64 {
    let pixels: f64 = blocks.iter().map(|b| b.rho).sum();
    let priors: f64 = used.iter().zip(weights).map(|(&i, u)| u * noise.mahalanobis(&state.corrections[i])).sum();
    pixels + priors
}

/// The loss at `state` without Jacobians; infinite when a point falls behind the camera.
fn cost_at(p: &Problem<'_>, state: &State, used: &[usize], noise: &Noise, weights: &[f64]) -> f64 {
    let pixels: f64 = used.iter().map(|&i| views::loss(p, state, i, &state.corrections[i], noise.pixel)).sum();
    let priors: f64 = used.iter().zip(weights).map(|(&i, u)| u * noise.mahalanobis(&state.corrections[i])).sum();
    pixels + priors
}

/// The corrections' prior weights: Huber on each correction's Mahalanobis distance at the
/// chi-square 6 quantile of 99.9%, so that a grossly wrong robot pose loosens its own prior
/// instead of bending X, while every correction the noise explains keeps its full weight (and the
/// variance estimate stays unbiased).
fn prior_weights(state: &State, used: &[usize], noise: &Noise) -> Vec<f64> {
    let k = chi2_6_quantile(0.999).sqrt();
    used.iter()
        .map(|&i| if noise.robot { Loss::Huber.weight(noise.mahalanobis(&state.corrections[i]), k) } else { 1.0 })
        .collect()
}

/// Starting noise: the pixel noise from each view's own best fit (its correction free, i.e. a
/// PnP pose), the robot noise from those corrections; stated values as given.
fn initial_noise(p: &Problem<'_>, s: &State, options: &PixelOptions) -> Noise {
    let robot = options.robot_noise != Some((0.0, 0.0));
    let (mut ss, mut dof, mut rot, mut trans) = (0.0, 0.0, 0.0, 0.0);
    // A first pixel scale for the robust loss: the views' own fits in plain least squares.
    let plain = PixelOptions { loss: Loss::Squared, ..options.clone() };
    let q = Problem { options: &plain, ..*p };
    for i in 0..p.views.len() {
        let (d, view_ss) = views::free_correction(&q, s, i, &Vector6::zeros(), 1.0);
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

fn singular() -> Error {
    Error::DegenerateMotion {
        reason: "the images cannot determine X and Y (the pixel refinement's information matrix is singular); \
                 record views with rotations about at least two different axes"
            .into(),
    }
}

fn behind() -> Error {
    Error::DegenerateMotion {
        reason: "the pixel refinement moved board points behind the camera; the starting X and Y are too far \
                 off (check the setup and the robot poses) or the views cannot determine them"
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
    options.validate()
}

/// The chi-square quantile with 6 degrees of freedom (the test of one pose); 1 gives infinity.
pub fn chi2_6_quantile(probability: f64) -> f64 {
    if probability >= 1.0 {
        return f64::INFINITY;
    }
    crate::stats::chi2_quantile(probability, 6.0)
}

/// The residual of one point and its Jacobians with respect to the globals `(w_x, v_x, w_y, v_y,
/// intrinsics)` (2 x (12 + parameters)) and to the view's correction (2 x 6); `None` behind the
/// camera. For tests and callers who build their own problems.
#[allow(clippy::too_many_arguments)]
pub fn pixel_residual_and_jacobian(
    setup: Setup,
    camera: &Camera,
    m: &Isometry3<f64>,
    correction: &Vector6<f64>,
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
    board: &Vector3<f64>,
    pixel: &Vector2<f64>,
) -> Option<(Vector2<f64>, DMatrix<f64>, nalgebra::SMatrix<f64, 2, 6>)> {
    let chain = ViewChain::new(setup, m, correction, x, y);
    let (c, jp, jd) = chain.point_with_jacobians(board);
    let proj = camera.project_with_jacobians(&c, true)?;
    let n = camera.parameter_count();
    let mut jg = DMatrix::zeros(2, 12 + n);
    jg.view_mut((0, 0), (2, 12)).copy_from(&(proj.d_point * jp));
    jg.view_mut((0, 12), (2, n)).copy_from(&proj.d_intrinsics.columns(0, n));
    Some((proj.pixel - pixel, jg, proj.d_point * jd))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::LensModel;
    use nalgebra::Matrix3;

    /// The residual after a parameter step, for the finite differences.
    #[allow(clippy::too_many_arguments)]
    fn residual_after(
        setup: Setup,
        camera: &Camera,
        m: &Isometry3<f64>,
        d: &Vector6<f64>,
        x: &Isometry3<f64>,
        y: &Isometry3<f64>,
        board: &Vector3<f64>,
        pixel: &Vector2<f64>,
    ) -> Vector2<f64> {
        pixel_residual_and_jacobian(setup, camera, m, d, x, y, board, pixel).map_or(Vector2::zeros(), |r| r.0)
    }

    #[test]
    fn jacobians_match_central_differences() {
        let k = Matrix3::new(900.0, 0.0, 640.0, 0.0, 905.0, 480.0, 0.0, 0.0, 1.0);
        let cameras = [
            Camera::new(LensModel::Pinhole, &k, &[0.05, -0.02, 0.001, 0.0005, 0.003]),
            Camera::new(LensModel::Fisheye, &k, &[0.04, -0.01, 0.002, -0.0004]),
        ];
        let x = Isometry3::new(Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.3, -0.2, 0.1));
        let m = Isometry3::new(Vector3::new(0.4, 0.1, 0.6), Vector3::new(0.5, 0.4, -0.3));
        let d = Vector6::new(0.01, -0.02, 0.005, 0.003, -0.001, 0.002);
        let board = Vector3::new(0.03, 0.06, 0.0);
        let pixel = Vector2::new(600.0, 500.0);
        let h = 1e-7;
        for setup in [Setup::EyeInHand, Setup::EyeToHand] {
            // Y such that the board sits 0.5 m in front of the camera.
            let c = Isometry3::new(Vector3::new(0.02, -0.01, 0.5), Vector3::new(2.9, 0.1, 0.2));
            let mt = corrected(&m, &d);
            let y = match setup {
                Setup::EyeInHand => mt * x * c,
                Setup::EyeToHand => mt.inverse() * x * c,
            };
            for cam in cameras.iter().flatten() {
                let Some((r0, jg, jd)) = pixel_residual_and_jacobian(setup, cam, &m, &d, &x, &y, &board, &pixel) else {
                    unreachable!("the board is in front of the camera")
                };
                let n = cam.parameter_count();
                let views = [View { robot: m, board: vec![board], pixels: vec![pixel], camera_pose: None }];
                let options = PixelOptions::default();
                let problem = Problem { views: &views, setup, intrinsics: n, options: &options };
                let state = State { x, y, camera: cam.clone(), corrections: vec![d] };
                let eval =
                    |s: &State| residual_after(setup, &s.camera, &m, &s.corrections[0], &s.x, &s.y, &board, &pixel);
                assert!((eval(&state) - r0).norm() < 1e-9);
                for k in 0..12 + n {
                    let scale = if k >= 12 { cam.parameters()[k - 12].abs().max(1e-1) } else { 1.0 };
                    let mut e = DVector::zeros(12 + n);
                    e[k] = h * scale;
                    let plus = state.apply(&problem, &e, &[], &[]);
                    let minus = state.apply(&problem, &-e.clone(), &[], &[]);
                    let fd = (eval(&plus) - eval(&minus)) / (2.0 * h * scale);
                    let an = jg.column(k);
                    assert!((fd - an).norm() < 1e-4 * (1.0 + an.norm()), "{setup:?} global {k}: {fd} vs {an}");
                }
                for k in 0..6 {
                    let mut e = Vector6::zeros();
                    e[k] = h;
                    let zero = DVector::zeros(12 + n);
                    let plus = state.apply(&problem, &zero, &[0], &[e]);
                    let minus = state.apply(&problem, &zero, &[0], &[-e]);
                    let fd = (eval(&plus) - eval(&minus)) / (2.0 * h);
                    let an = jd.column(k);
                    assert!((fd - an).norm() < 1e-4 * (1.0 + an.norm()), "{setup:?} correction {k}: {fd} vs {an}");
                }
            }
        }
    }
}
