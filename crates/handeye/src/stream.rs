//! Live calibration: a [`Calibrator`] takes pose pairs as they arrive, keeps an estimate of X and
//! Y with its covariance, says when X is determined well enough, flags poses that disagree with
//! the rest, tests new poses for a moved camera ([`Calibrator::check`]) and re-calibrates after a
//! knock from the previous answer ([`Calibrator::restart`], the online re-calibration of seed 000).
//!
//! Cost. Running the whole default pipeline (robust selection, RANSAC, refinement) on every new
//! pose costs O(N^2) per pose (all N(N-1)/2 motions). Instead:
//! - the full pipeline ([`crate::calibrate`]) runs on every pose up to
//!   [`FULL_EVERY_POSE_UNTIL`] poses, then only when the count has grown by [`FULL_RUN_GROWTH`]
//!   since the last run (a geometric schedule: the runs' total cost stays a fixed multiple of
//!   the last one's), and early when many recent poses disagree with the estimate;
//! - between runs, each pose is folded into the estimate as one more measurement of a static
//!   state (the information form of recursive least squares, iterated a few times on the new
//!   pose's residual): `H' = H + J^T W J`, with H the inverse covariance of `(X, Y)` and
//!   `W = Sigma^-1` the pose's weight under the noise model of the last run. That costs O(1)
//!   per pose; the next full run re-linearises everything and re-estimates the noise.
//!
//! [`Calibrator::result`] runs the full pipeline on every pose accepted, so it is exactly what
//! [`crate::calibrate`] returns on them.
//!
//! Drift test. For a run of K new poses with residuals `r` (6K) at the current X and Y, the
//! residuals' covariance under "nothing moved" is `C = D + J P J^T`: D the poses' own noise
//! (block diagonal), P the covariance of `(X, Y)` and J the stacked Jacobians. A moved camera
//! changes X alone, by `delta`, so `r ~ -J_x delta + noise`; the generalised likelihood-ratio
//! statistic for `delta = 0` is `T = g^T F^-1 g` with `g = J_x^T C^-1 r` and
//! `F = J_x^T C^-1 J_x`, chi-square with 6 degrees of freedom when the noise model is exact.
//! `C^-1` is applied by the Woodbury identity, so the cost is linear in K.
//!
//! The noise model is not exact: its variances are estimated, camera and robot noise trade off
//! in that estimate, and real pose noise has correlations it does not model (docs/methods.md).
//! So the stream calibrates the test on its own poses: each new pose, before it is folded in, is
//! a prediction the model makes (prequential, Dawid 1984); its residual standardised by the
//! predicted covariance, `z = L^-1 r` with `L L^T = Sigma + J P J^T`, has covariance I when the
//! model is right. Their mean outer product M over the n poses accepted (outliers left out)
//! measures how the model errs, and each pose's noise block becomes `L_i M L_i^T` (`L_i` the
//! Cholesky factor of its modelled covariance) in the test of a run. The single-pose statistic is
//! `z^T M^-1 z`, Hotelling's T^2 of a new observation against n previous ones (Hotelling 1931), so
//! `(n - 5) / (6 n) T ~ F(6, n - 5)` gives the threshold whatever the model missed. Only
//! predictions from estimates of more than [`SPREAD_FROM_POSES`] poses count (earlier ones have
//! covariances widened for their few degrees of freedom, which would bias M low). Before
//! [`MIN_SPREAD`] predictions exist, the threshold is `6 F(6, nu)` with `nu` the fewer of the
//! noise estimate's degrees of freedom ([`crate::refine::Refinement::noise_dof`]) and those each
//! of the noise model's five variances rests on, `(6 N - 12) / 5` (chi-square when the noise was
//! stated).

use crate::calibrate::{CalibrateOptions, Calibration};
use crate::entry::calibrate;
use crate::error::{Error, Location, Result};
use crate::information::{spd_inverse, worst_directions, Matrix12, PoseModel, Vector12};
use crate::motion::{pose_from_matrix, Setup};
use crate::refine::apply;
use crate::stats::{chi2_quantile, f_quantile};
use nalgebra::{Isometry3, Matrix4, Matrix6, SMatrix, Vector3, Vector6};

/// The full pipeline runs on every new pose while there are at most this many (it is cheap there,
/// and the noise model and the robust pipeline's verdicts are still settling, which the folded-in
/// estimate could not follow).
pub const FULL_EVERY_POSE_UNTIL: usize = 30;
/// Beyond that, it runs again once the pose count has grown by this factor since its last run.
pub const FULL_RUN_GROWTH: f64 = 2.0;
/// A pose whose translation is this many times larger (or smaller) than the median of the poses
/// accepted so far is taken for a unit mix-up (millimetres among metres are 1000 times larger; no
/// real robot or camera pose varies by a factor of 100 within one recording).
pub const UNIT_RATIO_LIMIT: f64 = 100.0;
/// Gauss-Newton iterations on each new pose's residual when it is folded in (the iterated form of
/// the update, which copes with a new pose far from the linearisation point).
const FOLD_ITERATIONS: usize = 3;
/// After [`Calibrator::restart`] keeping the target, X is taken to lie within about this much of
/// the warm start (one sigma per axis: rotation in radians, translation in metres): wide enough
/// for a knock, narrow enough that one new pose pins X down.
pub const RESTART_PRIOR: (f64, f64) = (0.1745, 0.05);
/// Predictions needed before the drift test is calibrated on them (module documentation); with
/// fewer, the sample covariance of 6-vectors is too uncertain to lean on.
pub const MIN_SPREAD: usize = 20;
/// Predictions count towards the spread only when made from an estimate of more poses than this.
pub const SPREAD_FROM_POSES: usize = 20;

/// Settings of a [`Calibrator`].
#[derive(Debug, Clone, PartialEq)]
pub struct StreamOptions {
    /// What the full pipeline runs with (and [`Calibrator::result`] returns): the options of
    /// [`crate::calibrate`]. Without a refinement in them, the stream still refines internally
    /// for its covariance.
    pub calibrate: CalibrateOptions,
    /// X counts as determined ([`Update::ready`]) when one sigma of its least determined rotation
    /// is at most this (radians) ...
    pub ready_rotation: f64,
    /// ... and of its least determined translation at most this (metres).
    pub ready_translation: f64,
    /// False-alarm probability of one drift check (and of the statistic's threshold per pose).
    pub false_alarm: f64,
    /// Probability below which a new pose is flagged as disagreeing with the rest
    /// ([`Update::outlier`]) and left out of the estimate until the next full run.
    pub outlier_probability: f64,
}

impl Default for StreamOptions {
    fn default() -> Self {
        Self {
            calibrate: CalibrateOptions::default(),
            ready_rotation: 0.1f64.to_radians(),
            ready_translation: 1e-3,
            false_alarm: 0.01,
            outlier_probability: 1e-3,
        }
    }
}

impl StreamOptions {
    /// Checks the settings, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.ready_rotation.is_finite()
            && self.ready_rotation > 0.0
            && self.ready_translation.is_finite()
            && self.ready_translation > 0.0)
        {
            return Err(Error::invalid(
                Location::whole("ready_rotation, ready_translation"),
                format!(
                    "must be two positive numbers, got {} deg and {} mm",
                    self.ready_rotation.to_degrees(),
                    self.ready_translation * 1e3
                ),
                "give the one-sigma rotation and translation at which X counts as determined, e.g. 0.1 deg and 1 mm",
            ));
        }
        for (name, p) in [("false_alarm", self.false_alarm), ("outlier_probability", self.outlier_probability)] {
            if !(p.is_finite() && p > 0.0 && p < 0.5) {
                return Err(Error::invalid(
                    Location::whole(name),
                    format!("must be a probability in (0, 0.5), got {p}"),
                    "use e.g. 0.01 for false_alarm and 0.001 for outlier_probability",
                ));
            }
        }
        if let Some(r) = &self.calibrate.robust {
            r.validate()?;
        }
        if let Some(r) = &self.calibrate.refine {
            r.validate()?;
        }
        Ok(())
    }
}

/// What [`Calibrator::add`] reports after each accepted pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// Index of the pose among those accepted since the start (or the last restart).
    pub index: usize,
    /// Poses accepted so far.
    pub n_poses: usize,
    /// X is determined to the configured sigma ([`StreamOptions::ready_rotation`] and
    /// [`StreamOptions::ready_translation`]).
    pub ready: bool,
    /// The current estimate of X (whether or not it is ready); `None` while there is none.
    pub x: Option<Isometry3<f64>>,
    /// One sigma of X's rotation about each axis (radians, X's frame), as
    /// [`crate::refine::Refinement::covariance_x`]; `None` without an estimate.
    pub sigma_rotation: Option<Vector3<f64>>,
    /// One sigma of X's translation per axis (metres, the frame X maps to); `None` without one.
    pub sigma_translation: Option<Vector3<f64>>,
    /// This pose disagrees with the rest (beyond [`StreamOptions::outlier_probability`] against
    /// the estimate, or rejected by the robust pipeline's last run); it is left out of the
    /// estimate.
    pub outlier: bool,
    /// The pose's drift statistic against the estimate before it (what [`Calibrator::check`] of
    /// this pose alone would have said); `None` when there was no estimate yet.
    pub statistic: Option<f64>,
    /// The statistic's threshold at [`StreamOptions::false_alarm`] (infinite without an estimate).
    pub threshold: f64,
    /// What to record next when not ready; how well X is determined when ready.
    pub message: String,
    /// Whether the full pipeline ran on this pose.
    pub full_run: bool,
}

/// The verdict of [`Calibrator::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct DriftCheck {
    /// The statistic exceeds its threshold: the poses disagree with X beyond the noise, as after
    /// a moved camera (or a bad robot pose: check a few poses to tell them apart).
    pub moved: bool,
    /// Size of the change of X the poses suggest: rotation (radians) ...
    pub rotation: f64,
    /// ... and translation (metres).
    pub translation: f64,
    /// The X the poses suggest: the current X moved by that change.
    pub x_moved: Isometry3<f64>,
    /// `T = g^T F^-1 g` (see the module documentation).
    pub statistic: f64,
    /// Its threshold at [`StreamOptions::false_alarm`].
    pub threshold: f64,
    /// Poses tested.
    pub poses: usize,
}

/// The estimate the stream keeps, with the thresholds its own noise model gives.
#[derive(Debug, Clone)]
struct Estimate {
    model: PoseModel,
    /// Drift threshold at `false_alarm` and outlier threshold at `outlier_probability`, from
    /// `6 F(6, nu)` (used until the stream's predictions calibrate the test).
    model_thresholds: (f64, f64),
    /// Built from [`Calibrator::restart`]'s prior (not yet replaced by a full run).
    from_prior: bool,
    /// Poses the noise model was estimated from.
    poses: usize,
}

/// `d1 F(d1, d2)` at `1 - p`, chi-square when `d2` is infinite.
fn scaled_f(p: f64, d2: f64) -> f64 {
    if d2.is_finite() && d2 > 0.0 {
        6.0 * f_quantile(1.0 - p, 6.0, d2.max(1.0))
    } else {
        chi2_quantile(1.0 - p, 6.0)
    }
}

/// The covariance `L M L^T` of a pose's noise corrected by the predictions' spread M.
fn corrected(sigma: &Matrix6<f64>, spread: Option<&Matrix6<f64>>) -> Option<Matrix6<f64>> {
    let Some(m) = spread else { return Some(*sigma) };
    let l = sigma.cholesky()?.l();
    Some(l * m * l.transpose())
}

/// Noise variances the pose model estimates at most (docs/methods.md: camera rotation across and
/// about the optical axis, translation across and along it, robot rotation).
const NOISE_VARIANCES: f64 = 5.0;

impl Estimate {
    /// `poses`: how many the model was fitted to. Before the predictions calibrate the test, its
    /// threshold takes the fewer of the refinement's degrees of freedom for the noise and those
    /// each of the model's variances rests on, `(6 N - 12) / 5`: the estimated split between
    /// camera and robot noise is less certain than X's variance, which the former is about.
    fn new(model: PoseModel, options: &StreamOptions, from_prior: bool, poses: usize) -> Self {
        let per_variance = (6.0 * poses as f64 - 12.0) / NOISE_VARIANCES;
        let nu = if model.noise_dof.is_finite() { model.noise_dof.min(per_variance.max(1.0)) } else { f64::INFINITY };
        let model_thresholds = (scaled_f(options.false_alarm, nu), scaled_f(options.outlier_probability, nu));
        Self { model, model_thresholds, from_prior, poses }
    }

    /// One measured pose's residual standardised by the model's predicted covariance,
    /// `z = L^-1 r` with `L L^T = Sigma + J P J^T`, and its drift statistic `z^T M^-1 z` (M the
    /// spread of the predictions so far, I without): Hotelling's T^2 of the new observation.
    fn statistic(
        &self,
        robot: &Isometry3<f64>,
        camera: &Isometry3<f64>,
        spread: Option<&Matrix6<f64>>,
    ) -> Option<(f64, Vector6<f64>)> {
        let term = self.model.term(robot, camera);
        let j = term.jacobian;
        let l = (term.covariance + j * self.model.covariance * j.transpose()).cholesky()?.l();
        let z = l.solve_lower_triangular(&term.residual)?;
        let t = match spread {
            Some(m) => (z.transpose() * spd_inverse(m)? * z)[(0, 0)],
            None => z.norm_squared(),
        };
        (t.is_finite() && z.iter().all(|v| v.is_finite())).then_some((t, z))
    }

    /// Folds one pose in: Gauss-Newton on `d^T H0 d + r(d)^T W r(d)` from the current estimate,
    /// whose information is `H0`; the information becomes `H0 + J^T W J`.
    fn fold_in(&mut self, robot: &Isometry3<f64>, camera: &Isometry3<f64>) {
        let Some(h0) = spd_inverse(&self.model.covariance) else { return };
        let (x0, y0) = (self.model.x, self.model.y);
        let mut d = Vector12::zeros();
        let mut h = h0;
        for _ in 0..FOLD_ITERATIONS {
            let (x, y) = apply(&x0, &y0, &d);
            let trial = PoseModel { x, y, ..self.model.clone() };
            let term = trial.term(robot, camera);
            let Some(w) = spd_inverse(&term.covariance) else { return };
            let jt_w = term.jacobian.transpose() * w;
            h = h0 + jt_w * term.jacobian;
            let rhs = -(h0 * d + jt_w * term.residual);
            let Some(chol) = h.cholesky() else { return };
            let step = chol.solve(&rhs);
            d += step;
            if step.norm() < 1e-12 {
                break;
            }
        }
        let Some(covariance) = spd_inverse(&h) else { return };
        let (x, y) = apply(&x0, &y0, &d);
        self.model.x = x;
        self.model.y = y;
        self.model.covariance = covariance;
    }
}

/// The stream's state that a refused pose must leave as it was.
#[derive(Debug, Clone)]
struct Snapshot {
    estimate: Option<Estimate>,
    flagged: Vec<bool>,
    blocker: Option<String>,
    next_full: usize,
    since_full: usize,
    since_full_flagged: usize,
    scales: Option<(f64, f64)>,
    spread: Spread,
}

/// The running mean outer product of the standardised prediction residuals (module
/// documentation), with the Hotelling thresholds for the current count.
#[derive(Debug, Clone, Default)]
struct Spread {
    sum: Matrix6<f64>,
    n: usize,
    /// `(n, drift threshold, outlier threshold)` when last computed.
    thresholds: Option<(usize, f64, f64)>,
}

impl Spread {
    fn add(&mut self, z: &Vector6<f64>, options: &StreamOptions) {
        self.sum += z * z.transpose();
        self.n += 1;
        // The quantiles change by under 0.1% while n grows by 5%: recompute only then.
        let stale = self.thresholds.is_none_or(|(at, _, _)| self.n * 20 > at * 21);
        if self.n >= MIN_SPREAD && stale {
            let h = |p: f64| {
                let n = self.n as f64;
                6.0 * n / (n - 5.0) * f_quantile(1.0 - p, 6.0, n - 5.0)
            };
            self.thresholds = Some((self.n, h(options.false_alarm), h(options.outlier_probability)));
        }
    }

    fn matrix(&self) -> Option<Matrix6<f64>> {
        (self.n >= MIN_SPREAD).then(|| self.sum / self.n as f64)
    }
}

/// A calibrator fed one pose pair at a time (see the module documentation).
#[derive(Debug, Clone)]
pub struct Calibrator {
    setup: Setup,
    options: StreamOptions,
    /// The accepted poses as given (checked), for the full runs and [`Calibrator::result`].
    robot: Vec<Matrix4<f64>>,
    camera: Vec<Matrix4<f64>>,
    robot_poses: Vec<Isometry3<f64>>,
    camera_poses: Vec<Isometry3<f64>>,
    stamps: Vec<Option<f64>>,
    /// Per accepted pose: flagged as disagreeing with the rest.
    flagged: Vec<bool>,
    estimate: Option<Estimate>,
    /// Why there is no estimate (the last full run's refusal), shown as the message.
    blocker: Option<String>,
    next_full: usize,
    since_full: usize,
    since_full_flagged: usize,
    /// Median translation norms of the robot and camera poses at the last full run.
    scales: Option<(f64, f64)>,
    /// The warm start of [`Calibrator::restart`], passed to iterative solvers.
    warm_start: Option<Isometry3<f64>>,
    /// The spread of the predictions so far (kept across restarts: the camera's noise is the same).
    spread: Spread,
    offered: usize,
    refused: usize,
    last_refusal: Option<String>,
    /// The last [`Calibrator::result`], while no pose has been added since.
    cached: Option<Calibration>,
}

impl Calibrator {
    /// A calibrator for `setup` with `options` (checked).
    pub fn new(setup: Setup, options: StreamOptions) -> Result<Self> {
        options.validate()?;
        Ok(Self {
            setup,
            options,
            robot: Vec::new(),
            camera: Vec::new(),
            robot_poses: Vec::new(),
            camera_poses: Vec::new(),
            stamps: Vec::new(),
            flagged: Vec::new(),
            estimate: None,
            blocker: None,
            next_full: 0,
            since_full: 0,
            since_full_flagged: 0,
            scales: None,
            warm_start: None,
            spread: Spread::default(),
            offered: 0,
            refused: 0,
            last_refusal: None,
            cached: None,
        })
    }

    /// The setup.
    pub fn setup(&self) -> Setup {
        self.setup
    }

    /// The settings.
    pub fn options(&self) -> &StreamOptions {
        &self.options
    }

    /// Poses accepted so far (since the last restart).
    pub fn len(&self) -> usize {
        self.robot.len()
    }

    /// No pose accepted yet.
    pub fn is_empty(&self) -> bool {
        self.robot.is_empty()
    }

    /// Poses offered to [`Calibrator::add`] and refused since the start (or the last restart).
    pub fn refused(&self) -> usize {
        self.refused
    }

    /// The accepted poses as given: `base_T_flange` and `camera_T_target`.
    pub fn poses(&self) -> (&[Matrix4<f64>], &[Matrix4<f64>]) {
        (&self.robot, &self.camera)
    }

    /// The stamps given with the accepted poses.
    pub fn stamps(&self) -> &[Option<f64>] {
        &self.stamps
    }

    /// Per accepted pose, whether it is flagged as disagreeing with the rest.
    pub fn flagged(&self) -> &[bool] {
        &self.flagged
    }

    /// The current X, Y, covariance and noise model, once there is an estimate.
    pub fn model(&self) -> Option<&PoseModel> {
        self.estimate.as_ref().map(|e| &e.model)
    }

    /// Offers one pose pair: `base_T_flange` and `camera_T_target`, 4x4 row-major in metres, with
    /// an optional time stamp (seconds).
    ///
    /// A pose that cannot be used (NaN, not a rigid transform, its translation a hundred times
    /// off the others', or one that makes the data contradict the setup's conventions) is
    /// refused with [`Error::InvalidInput`] naming `base_T_flange[k]` or `camera_T_target[k]`
    /// (k counts the poses offered), and the calibrator's poses, estimate and readiness stay as
    /// they were; only the count of refused poses grows.
    pub fn add(
        &mut self,
        base_t_flange: &Matrix4<f64>,
        camera_t_target: &Matrix4<f64>,
        stamp: Option<f64>,
    ) -> Result<Update> {
        let offered = self.offered;
        self.offered += 1;
        let outcome = self.try_add(offered, base_t_flange, camera_t_target, stamp);
        if let Err(e) = &outcome {
            self.refused += 1;
            self.last_refusal = Some(e.to_string());
        }
        outcome
    }

    fn try_add(
        &mut self,
        offered: usize,
        robot_m: &Matrix4<f64>,
        camera_m: &Matrix4<f64>,
        stamp: Option<f64>,
    ) -> Result<Update> {
        if stamp.is_some_and(|s| !s.is_finite()) {
            return Err(Error::invalid(
                Location::at("stamp", offered),
                "is NaN or infinite",
                "pass a finite time in seconds, or None",
            ));
        }
        let tolerance = self.options.calibrate.rotation_tolerance;
        let robot = pose_from_matrix(robot_m, Location::at("base_T_flange", offered), tolerance)?;
        let camera = pose_from_matrix(camera_m, Location::at("camera_T_target", offered), tolerance)?;
        self.check_units(&robot, &camera, offered)?;

        // The new pose against the estimate so far.
        let spread = self.spread.matrix();
        let assessed = self.estimate.as_ref().and_then(|e| e.statistic(&robot, &camera, spread.as_ref()));
        let statistic = assessed.map(|(t, _)| t);
        let disagrees = statistic.is_some_and(|t| t > self.thresholds().1);

        let n = self.robot.len() + 1;
        let recent_outliers = self.since_full_flagged + usize::from(disagrees);
        // Many recent poses disagreeing says more about the estimate than about the poses.
        let suspicious = recent_outliers >= 3 && 4 * recent_outliers > self.since_full + 1;
        let due = n <= FULL_EVERY_POSE_UNTIL || n >= self.next_full || suspicious;
        let snapshot = due.then(|| self.snapshot());

        self.robot.push(*robot_m);
        self.camera.push(*camera_m);
        self.robot_poses.push(robot);
        self.camera_poses.push(camera);
        self.stamps.push(stamp);
        self.flagged.push(disagrees);
        self.cached = None;
        self.since_full += 1;
        self.since_full_flagged += usize::from(disagrees);
        // A prediction from a restart's wide prior, or from an estimate of few poses (whose
        // covariance is widened for its few degrees of freedom, and whose noise model is the
        // coarse one), says little about how the model errs later.
        let informative = self.robot.len() > SPREAD_FROM_POSES && self.estimate.as_ref().is_some_and(|e| !e.from_prior);
        if let (Some((_, z)), false, true) = (assessed, disagrees, informative) {
            self.spread.add(&z, &self.options);
        }
        if !disagrees {
            if let Some(e) = &mut self.estimate {
                e.fold_in(&robot, &camera);
            }
        }
        if let Some(snapshot) = snapshot {
            if let Err(e) = self.full_run() {
                self.robot.pop();
                self.camera.pop();
                self.robot_poses.pop();
                self.camera_poses.pop();
                self.stamps.pop();
                self.restore(snapshot);
                return Err(refusal_of_pose(e, offered));
            }
        }
        let outlier = self.flagged.last().copied().unwrap_or(false);
        Ok(self.update(n - 1, outlier, statistic, due))
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            estimate: self.estimate.clone(),
            flagged: self.flagged.clone(),
            blocker: self.blocker.clone(),
            next_full: self.next_full,
            since_full: self.since_full,
            since_full_flagged: self.since_full_flagged,
            scales: self.scales,
            spread: self.spread.clone(),
        }
    }

    fn restore(&mut self, s: Snapshot) {
        self.estimate = s.estimate;
        self.flagged = s.flagged;
        self.blocker = s.blocker;
        self.next_full = s.next_full;
        self.since_full = s.since_full;
        self.since_full_flagged = s.since_full_flagged;
        self.scales = s.scales;
        self.spread = s.spread;
    }

    /// The drift and outlier thresholds: Hotelling's once the predictions calibrate the test,
    /// the noise model's before (infinite without an estimate).
    fn thresholds(&self) -> (f64, f64) {
        match (self.spread.matrix().and(self.spread.thresholds), &self.estimate) {
            (Some((_, t, o)), Some(_)) => (t, o),
            (None, Some(e)) => e.model_thresholds,
            _ => (f64::INFINITY, f64::INFINITY),
        }
    }

    /// Refuses a pose whose translation is [`UNIT_RATIO_LIMIT`] times off the median of the
    /// accepted ones on the same side.
    fn check_units(&self, robot: &Isometry3<f64>, camera: &Isometry3<f64>, offered: usize) -> Result<()> {
        let Some((robot_scale, camera_scale)) = self.scales else { return Ok(()) };
        for (name, pose, median) in [("base_T_flange", robot, robot_scale), ("camera_T_target", camera, camera_scale)] {
            if median < 1e-3 {
                continue; // too little translation to compare with
            }
            let norm = pose.translation.vector.norm();
            let ratio = norm / median;
            if ratio > UNIT_RATIO_LIMIT {
                return Err(Error::invalid(
                    Location::at(name, offered),
                    format!(
                        "translation is {norm:.4} m, {ratio:.0} times the median of the {} poses so far ({median:.4} m)",
                        self.robot.len()
                    ),
                    "the units look mixed: give every translation in metres (divide millimetres by 1000)",
                ));
            }
            if ratio < 1.0 / UNIT_RATIO_LIMIT {
                return Err(Error::invalid(
                    Location::at(name, offered),
                    format!(
                        "translation is {norm:.6} m, 1/{:.0} of the median of the {} poses so far ({median:.4} m)",
                        1.0 / ratio.max(1e-12),
                        self.robot.len()
                    ),
                    "the units look mixed: was this pose in metres while the others are in millimetres? give all in metres",
                ));
            }
        }
        Ok(())
    }

    /// The options of the full runs: the stream's, with the restart's warm start for iterative
    /// solvers.
    fn run_options(&self) -> CalibrateOptions {
        let mut o = self.options.calibrate.clone();
        if let (Some(x0), None) = (self.warm_start, o.solve.initial_rotation) {
            o.solve.initial_rotation = Some(x0.rotation);
        }
        o
    }

    /// Runs the full pipeline on every accepted pose and takes its estimate. Errors only for
    /// refusals (input that contradicts the conventions); data that cannot determine X yet
    /// leave the stream without an estimate and with the reason as its message.
    fn full_run(&mut self) -> Result<()> {
        let n = self.robot.len();
        self.next_full = if n < FULL_EVERY_POSE_UNTIL { n + 1 } else { (n as f64 * FULL_RUN_GROWTH).ceil() as usize };
        self.since_full = 0;
        self.since_full_flagged = 0;
        self.scales = Some((median_norm(&self.robot_poses), median_norm(&self.camera_poses)));
        let cal = match calibrate(&self.robot, &self.camera, self.setup, &self.run_options()) {
            Ok(cal) => cal,
            // Refusals and bugs are raised; data that cannot determine X yet are the stream's state.
            Err(e @ (Error::InvalidInput { .. } | Error::ShapeMismatch { .. } | Error::Internal { .. })) => {
                return Err(e)
            }
            Err(e) => {
                if self.estimate.as_ref().is_none_or(|e| !e.from_prior) {
                    self.blocker = Some(e.to_string());
                }
                return Ok(());
            }
        };
        let inliers: Vec<bool> = match &cal.robust {
            Some(r) => r.pose_inliers.clone(),
            None => vec![true; n],
        };
        let model = match PoseModel::from_calibration(&cal, &self.robot_poses, &self.camera_poses) {
            Ok(model) => model,
            Err(e) => {
                self.blocker = Some(e.to_string());
                return Ok(());
            }
        };
        let fresh = Estimate::new(model, &self.options, false, n);
        // A restart's prior-based estimate gives way once the new poses alone do as well.
        let take = match &self.estimate {
            Some(current) if current.from_prior => {
                let (old, new) = (sigmas(&current.model), sigmas(&fresh.model));
                new.0 <= old.0 && new.1 <= old.1
            }
            _ => true,
        };
        if take {
            self.estimate = Some(fresh);
            self.flagged = inliers.iter().map(|&ok| !ok).collect();
            self.blocker = None;
        }
        Ok(())
    }

    /// The frame X's translation is expressed in.
    fn frame(&self) -> &'static str {
        match self.setup {
            Setup::EyeInHand => "flange",
            Setup::EyeToHand => "base",
        }
    }

    fn update(&self, index: usize, outlier: bool, statistic: Option<f64>, full_run: bool) -> Update {
        let n = self.robot.len();
        let Some(e) = &self.estimate else {
            let message = self.blocker.clone().unwrap_or_else(|| {
                format!("need at least 3 pose pairs to estimate X, have {n}; record poses that rotate the camera about different axes")
            });
            return Update {
                index,
                n_poses: n,
                ready: false,
                x: None,
                sigma_rotation: None,
                sigma_translation: None,
                outlier,
                statistic,
                threshold: f64::INFINITY,
                message,
                full_run,
            };
        };
        let cov = e.model.covariance_x();
        let per_axis = |k: usize| Vector3::from_fn(|i, _| cov[(k + i, k + i)].max(0.0).sqrt());
        let ((sigma_r, axis_r), (sigma_t, dir_t)) = worst_directions(&cov);
        let ready = sigma_r <= self.options.ready_rotation && sigma_t <= self.options.ready_translation;
        let fmt = |v: &Vector3<f64>| format!("({:.2}, {:.2}, {:.2})", v.x, v.y, v.z);
        let target = format!(
            "{:.3} deg / {:.2} mm",
            self.options.ready_rotation.to_degrees(),
            self.options.ready_translation * 1e3
        );
        let mut message = if ready {
            format!(
                "X is determined to {:.3} deg / {:.2} mm (1 sigma, least determined directions; target {target})",
                sigma_r.to_degrees(),
                sigma_t * 1e3
            )
        } else if sigma_r / self.options.ready_rotation >= sigma_t / self.options.ready_translation {
            format!(
                "X is not yet determined to {target} (1 sigma): its rotation about {} ({} frame) is uncertain by \
                 {:.3} deg; record poses that rotate about axes perpendicular to it",
                fmt(&(e.model.x.rotation * axis_r)),
                self.frame(),
                sigma_r.to_degrees()
            )
        } else {
            format!(
                "X is not yet determined to {target} (1 sigma): its translation along {} ({} frame) is uncertain by \
                 {:.2} mm; record poses that rotate about axes perpendicular to it",
                fmt(&dir_t),
                self.frame(),
                sigma_t * 1e3
            )
        };
        if outlier {
            let recent = if self.since_full_flagged >= 3 && 4 * self.since_full_flagged > self.since_full {
                format!(
                    "; {} of the last {} poses disagree: has the camera moved? check() a few poses, then restart()",
                    self.since_full_flagged, self.since_full
                )
            } else {
                String::new()
            };
            let s = statistic.map_or(String::new(), |t| format!(" (statistic {t:.1} > {:.1})", self.thresholds().1));
            message = format!("this pose disagrees with X and the other poses{s}; it is left out{recent}. {message}");
        }
        Update {
            index,
            n_poses: n,
            ready,
            x: Some(e.model.x),
            sigma_rotation: Some(per_axis(0)),
            sigma_translation: Some(per_axis(3)),
            outlier,
            statistic,
            threshold: self.thresholds().0,
            message,
            full_run,
        }
    }

    /// The state now, as the last [`Calibrator::add`] reported it (index: the last pose).
    pub fn status(&self) -> Update {
        let outlier = self.flagged.last().copied().unwrap_or(false);
        self.update(self.len().saturating_sub(1), outlier, None, false)
    }

    /// The [`Calibration`] that [`crate::calibrate`] returns on every pose accepted (with the
    /// stream's options): the full pipeline, run once and kept until the next pose.
    ///
    /// Errors: those of [`crate::calibrate`]; with no pose accepted, [`Error::InsufficientData`]
    /// saying how many were offered and refused, and the last reason.
    pub fn result(&mut self) -> Result<Calibration> {
        if let Some(cal) = &self.cached {
            return Ok(cal.clone());
        }
        if self.robot.is_empty() {
            let remedy = match &self.last_refusal {
                Some(why) => format!(
                    "every pose offered so far was refused ({} of {}), the last because: {why}",
                    self.refused, self.offered
                ),
                None => "add poses with Calibrator.add first".to_owned(),
            };
            return Err(Error::InsufficientData { need: 3, got: 0, what: "accepted pose pairs".into(), remedy });
        }
        let cal = calibrate(&self.robot, &self.camera, self.setup, &self.run_options())?;
        self.cached = Some(cal.clone());
        Ok(cal)
    }

    /// Tests whether the poses (`base_T_flange[k]`, `camera_T_target[k]`, one or a short run,
    /// taken after the ones added) still agree with X: see the module documentation. The
    /// poses are not added.
    ///
    /// Errors: [`Error::InvalidInput`] / [`Error::ShapeMismatch`] for bad poses (naming the
    /// index in the run); [`Error::InsufficientData`] before there is an estimate to test against.
    pub fn check(&self, base_t_flange: &[Matrix4<f64>], camera_t_target: &[Matrix4<f64>]) -> Result<DriftCheck> {
        if base_t_flange.len() != camera_t_target.len() {
            return Err(Error::ShapeMismatch {
                location: Location::whole("camera_T_target"),
                expected: format!("as many poses as base_T_flange ({})", base_t_flange.len()),
                got: format!("{} poses", camera_t_target.len()),
                remedy: "give one camera pose per robot pose, in the same order".into(),
            });
        }
        if base_t_flange.is_empty() {
            return Err(Error::invalid(
                Location::whole("base_T_flange"),
                "is empty",
                "give one pose pair, or a short run of them",
            ));
        }
        let tolerance = self.options.calibrate.rotation_tolerance;
        let mut robot = Vec::with_capacity(base_t_flange.len());
        let mut camera = Vec::with_capacity(base_t_flange.len());
        for (k, (r, c)) in base_t_flange.iter().zip(camera_t_target).enumerate() {
            robot.push(pose_from_matrix(r, Location::at("base_T_flange", k), tolerance)?);
            camera.push(pose_from_matrix(c, Location::at("camera_T_target", k), tolerance)?);
        }
        let Some(e) = &self.estimate else {
            return Err(Error::InsufficientData {
                need: 3,
                got: self.len(),
                what: "pose pairs added before a drift check".into(),
                remedy: self
                    .blocker
                    .clone()
                    .unwrap_or_else(|| "add poses until the calibrator has an estimate of X".into()),
            });
        };
        let singular = || Error::DegenerateMotion {
            reason: "the drift test's covariance is singular (an X or pose noise of zero?); state a positive camera \
                     noise"
                .into(),
        };
        drift_test(e, &robot, &camera, self.thresholds().0, self.spread.matrix().as_ref()).ok_or_else(singular)
    }

    /// Starts over after the camera was knocked: forgets every pose and warm-starts from `x0`
    /// (default: the current X), as seed 000's online re-calibration does. With `keep_target`
    /// (the target did not move, only the camera) the estimate starts from `x0` within
    /// [`RESTART_PRIOR`] and the previous target pose with its covariance, so one or two new
    /// poses determine X again; the full pipeline's answer on the new poses takes over once it is
    /// at least as certain. Without, the new poses alone determine X (from three on), and `x0`
    /// warm-starts iterative solvers.
    ///
    /// Errors: [`Error::InvalidInput`] when `x0` is not a rigid transform, or is not given and
    /// there is no current X.
    pub fn restart(&mut self, x0: Option<&Matrix4<f64>>, keep_target: bool) -> Result<()> {
        let tolerance = self.options.calibrate.rotation_tolerance;
        let x0 = match x0 {
            Some(m) => pose_from_matrix(m, Location::whole("x0"), tolerance)?,
            None => self.estimate.as_ref().map(|e| e.model.x).ok_or_else(|| {
                Error::invalid(
                    Location::whole("x0"),
                    "is not given and the calibrator has no X to warm-start from",
                    "pass x0=, the X from before the camera moved",
                )
            })?,
        };
        let prior = if keep_target {
            self.estimate.as_ref().map(|e| {
                let mut covariance = Matrix12::zeros();
                let (r, t) = RESTART_PRIOR;
                for k in 0..3 {
                    covariance[(k, k)] = r * r;
                    covariance[(k + 3, k + 3)] = t * t;
                }
                let y_block = e.model.covariance.fixed_view::<6, 6>(6, 6).into_owned();
                covariance.fixed_view_mut::<6, 6>(6, 6).copy_from(&y_block);
                let model = PoseModel { x: x0, covariance, ..e.model.clone() };
                Estimate::new(model, &self.options, true, e.poses)
            })
        } else {
            None
        };
        let options = self.options.clone();
        let spread = std::mem::take(&mut self.spread);
        *self = Self { warm_start: Some(x0), estimate: prior, spread, ..Self::new(self.setup, options)? };
        Ok(())
    }
}

/// A refusal by the full pipeline (about all the poses, as `calibrate` names them) restated for
/// the pose that was offered: `camera_T_target[k]: with this pose, ...`.
fn refusal_of_pose(e: Error, offered: usize) -> Error {
    match e {
        Error::InvalidInput { location, reason, remedy } => {
            let argument = match location.argument.as_str() {
                "camera_poses" => "camera_T_target",
                "robot_poses" => "base_T_flange",
                other => other,
            };
            Error::InvalidInput {
                location: Location::at(argument, offered),
                reason: format!("with this pose, the poses so far say: {reason}"),
                remedy,
            }
        }
        other => other,
    }
}

/// Median translation norm of poses.
fn median_norm(poses: &[Isometry3<f64>]) -> f64 {
    let mut norms: Vec<f64> = poses.iter().map(|p| p.translation.vector.norm()).collect();
    norms.sort_by(f64::total_cmp);
    norms.get(norms.len() / 2).copied().unwrap_or(0.0)
}

/// One sigma of X's least determined rotation and translation.
fn sigmas(model: &PoseModel) -> (f64, f64) {
    let ((r, _), (t, _)) = worst_directions(&model.covariance_x());
    (r, t)
}

/// The generalised likelihood-ratio test for a change of X (module documentation), with the
/// residuals' covariance `D + J P J^T` inverted by Woodbury:
/// `C^-1 = D^-1 - D^-1 J A^-1 J^T D^-1`, `A = P^-1 + J^T D^-1 J`.
fn drift_test(
    estimate: &Estimate,
    robot: &[Isometry3<f64>],
    camera: &[Isometry3<f64>],
    threshold: f64,
    spread: Option<&Matrix6<f64>>,
) -> Option<DriftCheck> {
    let model = &estimate.model;
    let p_inv = spd_inverse(&model.covariance)?;
    let mut b = Matrix12::zeros(); // J^T D^-1 J
    let mut u = Vector12::zeros(); // J^T D^-1 r
    for (r, c) in robot.iter().zip(camera) {
        let term = model.term(r, c);
        let w = spd_inverse(&corrected(&term.covariance, spread)?)?;
        let jt_w = term.jacobian.transpose() * w;
        b += jt_w * term.jacobian;
        u += jt_w * term.residual;
    }
    let a_inv = spd_inverse(&(p_inv + b))?;
    let b_x: SMatrix<f64, 6, 12> = b.fixed_rows::<6>(0).into_owned();
    let u_x: Vector6<f64> = u.fixed_rows::<6>(0).into_owned();
    // g = J_x^T C^-1 r, F = J_x^T C^-1 J_x.
    let g = u_x - b_x * a_inv * u;
    let f: Matrix6<f64> = b.fixed_view::<6, 6>(0, 0).into_owned() - b_x * a_inv * b_x.transpose();
    let f_inv = spd_inverse(&f)?;
    // One pose: its Hotelling statistic, as `add` reports it (the likelihood ratio with the noise
    // blocks corrected differs from it only by where M is applied).
    let statistic = match (robot, camera) {
        ([r], [c]) => estimate.statistic(r, c, spread)?.0,
        _ => (g.transpose() * f_inv * g)[(0, 0)],
    };
    // r ~ -J_x delta: the change of X that explains the residuals.
    let delta = -(f_inv * g);
    let (w, v) = (delta.fixed_rows::<3>(0).into_owned(), delta.fixed_rows::<3>(3).into_owned());
    let mut d12 = Vector12::zeros();
    d12.fixed_rows_mut::<6>(0).copy_from(&delta);
    let (x_moved, _) = apply(&model.x, &model.y, &d12);
    statistic.is_finite().then(|| DriftCheck {
        moved: statistic > threshold,
        rotation: w.norm(),
        translation: v.norm(),
        x_moved,
        statistic,
        threshold,
        poses: robot.len(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::geometry::rotation::so3_exp;
    use crate::information::chain_robot;
    use crate::sim::Rng;
    use nalgebra::Translation3;

    /// A rig with anisotropic camera noise (depth worse than lateral, rotation about the optical
    /// axis better than the tilts) and robot noise.
    struct Rig {
        rng: Rng,
        x: Isometry3<f64>,
        y: Isometry3<f64>,
        setup: Setup,
    }

    impl Rig {
        fn new(seed: u64, setup: Setup) -> Self {
            let mut rng = Rng::new(seed);
            let x = rng.isometry(0.1);
            let y = rng.isometry(0.5);
            Self { rng, x, y, setup }
        }

        fn pose(&mut self) -> (Matrix4<f64>, Matrix4<f64>) {
            let b = self.rng.isometry(0.4);
            let m = chain_robot(&b, self.setup);
            let c = crate::information::predicted_camera(&m, &self.x, &self.y);
            let tilt = Vector3::new(self.rng.normal() * 1e-3, self.rng.normal() * 1e-3, self.rng.normal() * 3e-4);
            let shift = Vector3::new(self.rng.normal() * 3e-4, self.rng.normal() * 3e-4, self.rng.normal() * 1.5e-3);
            let c =
                Isometry3::from_parts(Translation3::from(c.translation.vector + shift), so3_exp(&tilt) * c.rotation);
            // Robot noise in the flange frame, as the refinement models it.
            let (phi, rho) = (self.rng.normal_vector(2e-4), self.rng.normal_vector(2e-4));
            let b = b * Isometry3::from_parts(Translation3::from(rho), so3_exp(&phi));
            (b.to_homogeneous(), c.to_homogeneous())
        }
    }

    #[test]
    fn result_is_calibrate_on_the_same_poses() {
        let mut rig = Rig::new(1, Setup::EyeInHand);
        let mut cal = Calibrator::new(Setup::EyeInHand, StreamOptions::default()).unwrap();
        for _ in 0..30 {
            let (r, c) = rig.pose();
            cal.add(&r, &c, None).unwrap();
        }
        let (robot, camera) = cal.poses();
        let direct = calibrate(robot, camera, Setup::EyeInHand, &StreamOptions::default().calibrate).unwrap();
        assert_eq!(cal.result().unwrap().x, direct.x);
    }

    #[test]
    fn a_refused_pose_changes_nothing_but_the_count() {
        let mut rig = Rig::new(2, Setup::EyeToHand);
        let mut cal = Calibrator::new(Setup::EyeToHand, StreamOptions::default()).unwrap();
        for _ in 0..25 {
            let (r, c) = rig.pose();
            cal.add(&r, &c, Some(1.0)).unwrap();
        }
        let before = cal.status();
        let (r, mut c) = rig.pose();
        let mut nan = r;
        nan[(0, 3)] = f64::NAN;
        let e = cal.add(&nan, &c, None).unwrap_err();
        assert!(e.to_string().starts_with("base_T_flange[25]: contains NaN"), "{e}");
        c[(0, 3)] *= 1000.0;
        c[(1, 3)] *= 1000.0;
        c[(2, 3)] *= 1000.0;
        let e = cal.add(&r, &c, None).unwrap_err();
        assert!(
            e.to_string().contains("camera_T_target[26]: translation is") && e.to_string().contains("metres"),
            "{e}"
        );
        assert_eq!(cal.status(), before);
        assert_eq!((cal.len(), cal.refused()), (25, 2));
    }

    #[test]
    fn nothing_but_bad_poses_is_an_error_that_says_so() {
        let mut cal = Calibrator::new(Setup::EyeInHand, StreamOptions::default()).unwrap();
        let bad = Matrix4::from_element(f64::NAN);
        for _ in 0..3 {
            assert!(cal.add(&bad, &bad, None).is_err());
        }
        let e = cal.result().unwrap_err().to_string();
        assert!(e.contains("every pose offered so far was refused (3 of 3)"), "{e}");
        assert!(cal.check(&[Matrix4::identity()], &[Matrix4::identity()]).is_err());
        let u = cal.status();
        assert!(!u.ready && u.x.is_none() && u.sigma_rotation.is_none());
    }

    #[test]
    fn a_knock_is_flagged_and_a_restart_finds_the_new_x_from_two_poses() {
        let setup = Setup::EyeInHand;
        let mut rig = Rig::new(3, setup);
        let mut cal = Calibrator::new(setup, StreamOptions::default()).unwrap();
        for _ in 0..40 {
            let (r, c) = rig.pose();
            cal.add(&r, &c, None).unwrap();
        }
        assert!(cal.status().ready, "{}", cal.status().message);
        let (r, c) = rig.pose();
        assert!(!cal.check(&[r], &[c]).unwrap().moved);
        let knock = Isometry3::from_parts(Translation3::new(0.002, 0.0, 0.0), so3_exp(&Vector3::new(0.0, 0.0087, 0.0)));
        let old_x = rig.x;
        rig.x *= knock;
        let (r, c) = rig.pose();
        let d = cal.check(&[r], &[c]).unwrap();
        assert!(d.moved, "{d:?}");
        let (r2, c2) = rig.pose();
        let d2 = cal.check(&[r, r2], &[c, c2]).unwrap();
        // The change the poses suggest is the knock, within its noise.
        let err = d2.x_moved.inverse() * rig.x;
        assert!(err.rotation.angle() < 0.1 * 0.0087 + 1e-3 && err.translation.vector.norm() < 1e-3, "{d2:?}");
        cal.restart(None, true).unwrap();
        assert_eq!(cal.len(), 0);
        cal.add(&r, &c, None).unwrap();
        let u = cal.add(&r2, &c2, None).unwrap();
        let x = u.x.unwrap();
        let (err, old) = (x.inverse() * rig.x, x.inverse() * old_x);
        assert!(err.rotation.angle() < 0.2 * 0.0087, "{} vs {}", err.rotation.angle(), old.rotation.angle());
        assert!(err.translation.vector.norm() < 1.5e-3, "{}", err.translation.vector.norm());
    }
}
