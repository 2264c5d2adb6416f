//! The Levenberg-Marquardt driver shared by the pose and motion refinements: iteratively
//! reweighted for the robust losses, with the noise model re-estimated between rounds and the
//! covariance `(J^T W J)^-1` at the end.

use super::{Loss, NoiseModel, RefineOptions};
use crate::error::{Error, Result};
use nalgebra::allocator::Allocator;
use nalgebra::{
    DMatrix, DVector, DefaultAllocator, DimDiff, DimSub, Matrix3, Matrix6, OMatrix, SMatrix, SVector, Vector3, Vector6,
    U1,
};

/// A least-squares problem with 6-component residuals per observation.
pub(crate) trait Problem {
    type State: Clone;
    /// Number of parameters.
    fn params(&self) -> usize;
    /// Number of observations.
    fn len(&self) -> usize;
    /// Residual of observation `i` (rotation first).
    fn residual(&self, s: &Self::State, i: usize) -> Vector6<f64>;
    /// Residual of observation `i` and its 6 x params Jacobian.
    fn residual_and_jacobian(&self, s: &Self::State, i: usize) -> (Vector6<f64>, DMatrix<f64>);
    /// The residual and its Jacobian as [`PoseBlocks`], for problems of that pattern (12
    /// parameters); `None` (the default) for the others.
    fn residual_and_blocks(&self, _s: &Self::State, _i: usize) -> Option<(Vector6<f64>, PoseBlocks)> {
        None
    }
    /// The state after a parameter step.
    fn apply(&self, s: &Self::State, d: &DVector<f64>) -> Self::State;
    /// Size of a step for the stopping rule: radians plus translation over [`Problem::length`].
    fn step_size(&self, d: &DVector<f64>) -> f64;
    /// `G G^T` of observation `i`, with `G` the residual's Jacobian with respect to the robot
    /// pose's rotation noise (the lever arm that turns robot rotation noise into translation
    /// residual).
    fn robot_rotation_spread(&self, s: &Self::State, i: usize) -> Matrix6<f64>;
    /// The data's length scale (mean camera distance), for step norms and floors.
    fn length(&self) -> f64;
    /// The camera side's noise groups ([`POSE_GROUPS`] or [`MOTION_GROUPS`]).
    fn camera_groups(&self) -> &'static [[bool; 6]];
}

/// The Jacobian of a pose residual (rotation rows, then translation rows) over `(w_x, v_x, w_y,
/// v_y)`, as its five non-zero 3 x 3 blocks: `[[rot_wx, 0, rot_wy, 0], [trans_wx, trans_vx, 0,
/// trans_vy]]` (crates/handeye/src/refine/poses.rs). The normal equations over blocks take about
/// half the products of the dense 6 x 12 ones.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PoseBlocks {
    pub rot_wx: Matrix3<f64>,
    pub rot_wy: Matrix3<f64>,
    pub trans_wx: Matrix3<f64>,
    pub trans_vx: Matrix3<f64>,
    pub trans_vy: Matrix3<f64>,
}

impl PoseBlocks {
    /// The dense 6 x 12 Jacobian.
    pub fn jacobian(&self) -> SMatrix<f64, 6, 12> {
        let mut j = SMatrix::<f64, 6, 12>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot_wx);
        j.fixed_view_mut::<3, 3>(0, 6).copy_from(&self.rot_wy);
        j.fixed_view_mut::<3, 3>(3, 0).copy_from(&self.trans_wx);
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.trans_vx);
        j.fixed_view_mut::<3, 3>(3, 9).copy_from(&self.trans_vy);
        j
    }

    /// Adds `J^T W J` (upper and lower) and `J^T W r` to `h` and `g`, block by block.
    fn accumulate(&self, w: &Matrix6<f64>, r: &Vector6<f64>, h: &mut SMatrix<f64, 12, 12>, g: &mut SVector<f64, 12>) {
        let (a, b, c, d, e) = (&self.rot_wx, &self.rot_wy, &self.trans_wx, &self.trans_vx, &self.trans_vy);
        let w11: Matrix3<f64> = w.fixed_view::<3, 3>(0, 0).into_owned();
        let w12: Matrix3<f64> = w.fixed_view::<3, 3>(0, 3).into_owned();
        let w21: Matrix3<f64> = w.fixed_view::<3, 3>(3, 0).into_owned();
        let w22: Matrix3<f64> = w.fixed_view::<3, 3>(3, 3).into_owned();
        let at = a.transpose();
        let bt = b.transpose();
        let ct = c.transpose();
        let dt = d.transpose();
        let et = e.transpose();
        // J^T (W J): the rows of J^T are (a^T, c^T), (0, d^T), (b^T, 0), (0, e^T).
        let blocks: [(usize, usize, Matrix3<f64>); 10] = if w12 == Matrix3::zeros() && w21 == Matrix3::zeros() {
            // No rotation-translation coupling in W (no robot rotation term, the usual case): the
            // products with the zero blocks, and the two blocks they alone made, drop out.
            let (wa, wb, wc, wd, we) = (w11 * a, w11 * b, w22 * c, w22 * d, w22 * e);
            [
                (0, 0, at * wa + ct * wc),
                (0, 1, ct * wd),
                (0, 2, at * wb),
                (0, 3, ct * we),
                (1, 1, dt * wd),
                (1, 2, Matrix3::zeros()),
                (1, 3, dt * we),
                (2, 2, bt * wb),
                (2, 3, Matrix3::zeros()),
                (3, 3, et * we),
            ]
        } else {
            // W J, column block by column block: (rotation rows, translation rows).
            let wx = (w11 * a + w12 * c, w21 * a + w22 * c);
            let vx = (w12 * d, w22 * d);
            let wy = (w11 * b, w21 * b);
            let vy = (w12 * e, w22 * e);
            [
                (0, 0, at * wx.0 + ct * wx.1),
                (0, 1, at * vx.0 + ct * vx.1),
                (0, 2, at * wy.0 + ct * wy.1),
                (0, 3, at * vy.0 + ct * vy.1),
                (1, 1, dt * vx.1),
                (1, 2, dt * wy.1),
                (1, 3, dt * vy.1),
                (2, 2, bt * wy.0),
                (2, 3, bt * vy.0),
                (3, 3, et * vy.1),
            ]
        };
        for (row, col, m) in blocks {
            let mut view = h.fixed_view_mut::<3, 3>(3 * row, 3 * col);
            view += m;
            if row != col {
                let mut mirror = h.fixed_view_mut::<3, 3>(3 * col, 3 * row);
                mirror += m.transpose();
            }
        }
        let wr = w * r;
        let (w1, w2) = (wr.fixed_rows::<3>(0).into_owned(), wr.fixed_rows::<3>(3).into_owned());
        let mut add = |k: usize, v: Vector3<f64>| {
            let mut view = g.fixed_rows_mut::<3>(3 * k);
            view += v;
        };
        add(0, at * w1 + ct * w2);
        add(1, dt * w2);
        add(2, bt * w1);
        add(3, et * w2);
    }
}

/// The camera side's independent noise groups: which of the 6 residual components each covers
/// (a diagonal mask). Pose residuals live in the camera frame, where image-based poses are
/// noisier along and about the optical axis (z) than across it; motion residuals mix frames and
/// take one rotation and one translation group.
pub(crate) const POSE_GROUPS: [[bool; 6]; 4] = [
    [true, true, false, false, false, false],
    [false, false, true, false, false, false],
    [false, false, false, true, true, false],
    [false, false, false, false, false, true],
];
pub(crate) const MOTION_GROUPS: [[bool; 6]; 2] =
    [[true, true, true, false, false, false], [false, false, false, true, true, true]];

/// Whether a group covers rotation components (else translation).
fn is_rotation(group: &[bool; 6]) -> bool {
    group[..3].iter().any(|&g| g)
}

/// The variances of the residual model `sum_k v_k D_k + b F_i + d P_trans`: one per camera group
/// `D_k`, the robot's rotation `b` through each observation's lever arm `F_i`, and its stated
/// translation `d`; and which are free.
#[derive(Debug, Clone)]
struct Variances {
    groups: Vec<[bool; 6]>,
    camera: Vec<f64>,
    b: f64,
    d: f64,
    free_camera: bool,
    free_robot: bool,
    /// Whether the last estimate held a camera variance at its floor (the moments made it
    /// negative, or it fell below it): the data did not determine it.
    at_floor: bool,
}

impl Variances {
    /// The starting variances over the camera groups `groups`; the robot's rotation noise is free
    /// only from [`MIN_DETAILED`] observations on (and when no noise is stated).
    fn from_options(options: &RefineOptions, groups: &[[bool; 6]], observations: usize, length: f64) -> Self {
        let (rot, trans, free_camera) = match options.camera_noise {
            Some((r, t)) => (r * r, t * t, false),
            None => (1.0, length * length, true),
        };
        // Stating the camera's noise states the model: an unstated robot noise is then zero,
        // so that the weights are fixed and chi2 tests the statement.
        let (b, d, free_robot) = match options.robot_noise {
            Some((r, t)) => (r * r, t * t, false),
            None => (0.0, 0.0, options.camera_noise.is_none() && observations >= MIN_DETAILED),
        };
        let camera = groups.iter().map(|g| if is_rotation(g) { rot } else { trans }).collect();
        Self { groups: groups.to_vec(), camera, b, d, free_camera, free_robot, at_floor: false }
    }

    /// Largest relative change of any variance from `before`.
    fn relative_change(&self, before: &Variances) -> f64 {
        let change = |a: f64, b: f64| if a == b { 0.0 } else { (a - b).abs() / a.abs().max(b.abs()) };
        self.camera.iter().zip(&before.camera).map(|(&a, &b)| change(a, b)).fold(change(self.b, before.b), f64::max)
    }

    fn estimated(&self) -> bool {
        self.free_camera || self.free_robot
    }

    fn covariance(&self, f: &Matrix6<f64>) -> Matrix6<f64> {
        let mut s = f * self.b;
        for (g, v) in self.groups.iter().zip(&self.camera) {
            for k in 0..6 {
                if g[k] {
                    s[(k, k)] += v;
                }
            }
        }
        for k in 3..6 {
            s[(k, k)] += self.d;
        }
        s
    }

    /// Per-axis camera standard deviations, rotation then translation.
    fn camera_axes(&self) -> [f64; 6] {
        let mut out = [0.0; 6];
        for (g, v) in self.groups.iter().zip(&self.camera) {
            for k in 0..6 {
                if g[k] {
                    out[k] = v.sqrt();
                }
            }
        }
        out
    }

    fn noise(&self, chi2_per_dof: f64) -> NoiseModel {
        let axes = self.camera_axes();
        let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        NoiseModel {
            camera_rotation: rms(&axes[..3]),
            camera_translation: rms(&axes[3..]),
            camera_axes: axes,
            robot_rotation: self.b.sqrt(),
            robot_translation: self.d.sqrt(),
            estimated: self.estimated(),
            chi2_per_dof,
        }
    }
}

pub(crate) struct Fit<S> {
    pub state: S,
    pub covariance: DMatrix<f64>,
    pub noise: NoiseModel,
    pub iterations: usize,
    /// Whether the last round met its stopping rule before the iteration cap.
    pub converged: bool,
    pub weights: Vec<f64>,
    pub noise_dof: f64,
    pub small_sample_factor: f64,
    /// Per block of three parameters, the factor on its sigma from the misfit (1: none).
    pub misfit: Vec<f64>,
    /// `-2` times the restricted (REML) log-likelihood of the final fit, up to a constant shared
    /// by every noise model of the same problem (see [`restricted_deviance`]).
    pub deviance: f64,
    /// The final noise model's variances.
    var: Variances,
}

/// Fewest observations for the detailed noise model (per-axis camera groups, the robot's rotation
/// noise): with fewer, each extra variance would rest on a handful of residuals.
pub(crate) const MIN_DETAILED: usize = 12;

/// Step size that ends the first round of Levenberg-Marquardt (see [`fit_with`]; the rounds between
/// it and the last take one step each).
const ROUND_TOLERANCE: f64 = 1e-7;
/// Largest relative change of every variance over a round for the noise estimate to count as
/// settled (see [`fit`]).
const SETTLED: f64 = 1e-3;

/// How many standard errors the robot's rotation variance must stand above zero to be kept.
const ROBOT_IDENTIFIED: f64 = 2.0;

/// [`Problem::robot_rotation_spread`] where the model has a robot rotation term (stated, or free to
/// be estimated); zero otherwise, without computing it (below [`MIN_DETAILED`] poses every
/// observation would pay for a Jacobian that its variance of 0 multiplies away).
fn spread<P: Problem>(p: &P, s: &P::State, i: usize, var: &Variances) -> Matrix6<f64> {
    robot_spread(p, s, i, var).unwrap_or_else(Matrix6::zeros)
}

/// [`Problem::robot_rotation_spread`] where the model has a robot rotation term, else `None`.
fn robot_spread<P: Problem>(p: &P, s: &P::State, i: usize, var: &Variances) -> Option<Matrix6<f64>> {
    (var.free_robot || var.b != 0.0).then(|| p.robot_rotation_spread(s, i))
}

/// Inverse of a symmetric positive definite 6 x 6 matrix, or `None`.
fn spd_inverse(m: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    m.cholesky().map(|c| c.inverse())
}

/// Squared Mahalanobis distances and the losses' weights of every observation.
fn distances<P: Problem>(p: &P, s: &P::State, info: &[Matrix6<f64>], loss: Loss, k: f64) -> (Vec<f64>, Vec<f64>) {
    let d2: Vec<f64> = (0..p.len())
        .map(|i| {
            let r = p.residual(s, i);
            (r.transpose() * info[i] * r)[(0, 0)]
        })
        .collect();
    let u = d2.iter().map(|&v| loss.weight(v, k)).collect();
    (d2, u)
}

fn cost<P: Problem>(p: &P, s: &P::State, info: &[Matrix6<f64>], loss: Loss, k: f64) -> f64 {
    (0..p.len())
        .map(|i| {
            let r = p.residual(s, i);
            loss.rho((r.transpose() * info[i] * r)[(0, 0)], k)
        })
        .sum()
}

/// `out = w j` for a 6 x 6 `w` and a 6 x n `j`, both column-major (`out` as long as `j`).
fn mul_6xn(w: &Matrix6<f64>, j: &[f64], out: &mut [f64]) {
    for (col, o) in j.chunks_exact(6).zip(out.chunks_exact_mut(6)) {
        for (row, v) in o.iter_mut().enumerate() {
            *v = (0..6).map(|k| w[(row, k)] * col[k]).sum();
        }
    }
}

/// `h += scale * a^T b` for 6 x n column-major `a` and `b` whose product is symmetric (only the
/// upper triangle is summed; the lower is copied).
fn add_symmetric_at_b(h: &mut DMatrix<f64>, a: &[f64], b: &[f64], scale: f64) {
    let n = h.nrows();
    for x in 0..n {
        let ax = &a[6 * x..6 * x + 6];
        for y in x..n {
            let v = scale * ax.iter().zip(&b[6 * y..6 * y + 6]).map(|(p, q)| p * q).sum::<f64>();
            h[(x, y)] += v;
            if y != x {
                h[(y, x)] += v;
            }
        }
    }
}

/// `tr(a b)` for 6 x 6 matrices, without forming the product.
fn trace_of_product(a: &Matrix6<f64>, b: &Matrix6<f64>) -> f64 {
    a.component_mul(&b.transpose()).sum()
}

/// The components each camera group's diagonal mask `D_k` selects.
fn members(groups: &[[bool; 6]]) -> Vec<Vec<usize>> {
    groups.iter().map(|g| (0..6).filter(|&a| g[a]).collect()).collect()
}

/// Adds `u tr(W B_k W B_l)` to `gram` over the basis `B = (D_1 .. D_K, F)` of one observation:
/// the camera groups' masks (`members`), then the robot's lever-arm term `F` with `W F W`
/// (`robot`; without it that row and column get nothing). The masks are diagonal, so their
/// entries are sums of `W_ab^2` over the masked components, and `tr(W D_k W F) = sum_{a in k}
/// (W F W)_aa`: no 6 x 6 products but the one in `W F W`.
fn add_moments(
    gram: &mut DMatrix<f64>,
    w: &Matrix6<f64>,
    members: &[Vec<usize>],
    robot: Option<(&Matrix6<f64>, &Matrix6<f64>)>,
    u: f64,
) {
    let squares = w.component_mul(w);
    for (k, rows) in members.iter().enumerate() {
        for (l, cols) in members.iter().enumerate() {
            gram[(k, l)] += u * cols.iter().map(|&b| rows.iter().map(|&a| squares[(a, b)]).sum::<f64>()).sum::<f64>();
        }
    }
    if let Some((f, wfw)) = robot {
        let groups = members.len();
        for (k, rows) in members.iter().enumerate() {
            let shared = u * rows.iter().map(|&a| wfw[(a, a)]).sum::<f64>();
            gram[(k, groups)] += shared;
            gram[(groups, k)] += shared;
        }
        gram[(groups, groups)] += u * trace_of_product(wfw, f);
    }
}

/// The observations' weights in the normal equations: given, or the loss's at each residual's
/// Mahalanobis distance (computed with the Jacobian, from the same residual).
#[derive(Clone, Copy)]
enum Weights<'a> {
    Given(&'a [f64]),
    Loss(Loss, f64),
}

impl Weights<'_> {
    /// Observation `i`'s weight at residual `r` under `w`, and its loss `rho(d^2)` (0 for given
    /// weights).
    fn at(&self, i: usize, r: &Vector6<f64>, w: &Matrix6<f64>) -> (f64, f64) {
        match *self {
            Weights::Given(u) => (u[i], 0.0),
            Weights::Loss(loss, k) => {
                let d2 = (r.transpose() * w * r)[(0, 0)];
                (loss.weight(d2, k), loss.rho(d2, k))
            }
        }
    }
}

/// `J^T U W J` and `J^T U W r` at `s`.
fn normal_equations<P: Problem>(
    p: &P,
    s: &P::State,
    info: &[Matrix6<f64>],
    weights: &[f64],
) -> (DMatrix<f64>, DVector<f64>) {
    let (h, g, _) = weighted_normal_equations(p, s, info, Weights::Given(weights));
    (h, g)
}

/// `J^T U W J`, `J^T U W r` and (under [`Weights::Loss`]) the cost `sum_i rho(d_i^2)` at `s`, each
/// residual computed once.
fn weighted_normal_equations<P: Problem>(
    p: &P,
    s: &P::State,
    info: &[Matrix6<f64>],
    weights: Weights<'_>,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let n = p.params();
    let mut h = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    let cost = match n {
        // Fixed sizes for the pose (12) and motion (6) problems: a general matrix product spends
        // more on packing than on arithmetic for 6-row blocks (issue 15).
        12 => accumulate::<P, 12>(p, s, info, weights, &mut h, &mut g),
        6 => accumulate::<P, 6>(p, s, info, weights, &mut h, &mut g),
        _ => {
            let mut cost = 0.0;
            let mut wj = vec![0.0; 6 * n];
            for (i, w) in info.iter().enumerate().take(p.len()) {
                let (r, j) = p.residual_and_jacobian(s, i);
                let (u, rho) = weights.at(i, &r, w);
                cost += rho;
                mul_6xn(&(w * u), j.as_slice(), &mut wj);
                for (a, col) in wj.chunks_exact(6).enumerate() {
                    g[a] += col.iter().zip(r.iter()).map(|(x, y)| x * y).sum::<f64>();
                }
                add_symmetric_at_b(&mut h, j.as_slice(), &wj, 1.0);
            }
            cost
        }
    };
    (h, g, cost)
}

/// [`weighted_normal_equations`] for `N` parameters, in fixed-size matrices; returns the cost.
fn accumulate<P: Problem, const N: usize>(
    p: &P,
    s: &P::State,
    info: &[Matrix6<f64>],
    weights: Weights<'_>,
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
) -> f64 {
    let mut hn = SMatrix::<f64, N, N>::zeros();
    let mut gn = SVector::<f64, N>::zeros();
    let mut cost = 0.0;
    // The pose problem's Jacobian blocks, where it has them (12 parameters).
    let mut blocked = (N == 12).then(|| (SMatrix::<f64, 12, 12>::zeros(), SVector::<f64, 12>::zeros()));
    for (i, w) in info.iter().enumerate().take(p.len()) {
        if let Some((hb, gb)) = blocked.as_mut() {
            if let Some((r, blocks)) = p.residual_and_blocks(s, i) {
                let (u, rho) = weights.at(i, &r, w);
                cost += rho;
                blocks.accumulate(&(w * u), &r, hb, gb);
                continue;
            }
        }
        let (r, j) = p.residual_and_jacobian(s, i);
        let (u, rho) = weights.at(i, &r, w);
        cost += rho;
        let j = SMatrix::<f64, 6, N>::from_column_slice(j.as_slice());
        let wj = (w * u) * j;
        hn += j.transpose() * wj;
        gn += wj.transpose() * r;
    }
    h.copy_from(&hn);
    g.copy_from(&gn);
    if let Some((hb, gb)) = blocked {
        *h += DMatrix::from_column_slice(12, 12, hb.as_slice());
        *g += DVector::from_column_slice(gb.as_slice());
    }
    cost
}

/// Whether a symmetric information matrix can be solved: finite, and its correlation form (scaled
/// by its diagonal, so that rotation and translation variances of any units compare) has no
/// eigenvalue below 1e-9 of the largest. Bounded iterations: non-finite input cannot hang it.
fn well_conditioned(m: &DMatrix<f64>) -> bool {
    if !m.iter().all(|v| v.is_finite()) || m.diagonal().iter().any(|&d| d <= 0.0) {
        return false;
    }
    let d = m.diagonal().map(|v| v.sqrt().recip());
    let c = DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * d[i] * d[j]);
    let Some(eig) = nalgebra::SymmetricEigen::try_new(c, f64::EPSILON, 1000) else { return false };
    let (lo, hi) = eig.eigenvalues.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
    lo > 1e-9 * hi
}

/// Estimate of the free variances by iterated MINQUE (Rao 1971; its fixed point is the REML
/// estimate): solve `sum_i tr(W_i B_k W_i B_l) theta_l = sum_i r_i^T W_i B_k W_i r_i` over the
/// basis `B = (D_1 .. D_K, F_i)`, with `W_i` the current inverse covariance (so that the
/// small-variance directions count as much as the large ones) and observations weighted by the
/// loss. A component the moments make negative, or that cannot be told from the others, is held
/// at a floor (1% of the observed level in sigma; the robot's at 0), and the result is scaled by
/// `m / (m - params)` for the degrees of freedom the fit used.
fn estimate<P: Problem>(p: &P, s: &P::State, v: &Variances, info: &[Matrix6<f64>], weights: &[f64]) -> Variances {
    let groups = v.groups.len();
    let n = groups + 1; // camera groups, then the robot's rotation
    let mut gram = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let mut level = vec![0.0; groups];
    let mut total = 0.0;
    // The camera groups are diagonal masks D_k: r^T W D_k W r = sum_{a in k} (W r)_a^2 and
    // tr(W D_k W P_trans) = sum_{a in k, b in trans} W_ab^2 ([`add_moments`] for the gram).
    let members = members(&v.groups);
    for i in 0..p.len() {
        let r = p.residual(s, i);
        let w = &info[i];
        let u = weights[i];
        let wr = w * r;
        let f = robot_spread(p, s, i, v);
        let wfw = f.map(|f| w * f * w);
        add_moments(&mut gram, w, &members, f.as_ref().zip(wfw.as_ref()), u);
        for (k, rows) in members.iter().enumerate() {
            // The stated robot translation variance is known: take it off the moments.
            let on_translation: f64 = (3..6).map(|b| rows.iter().map(|&a| w[(a, b)] * w[(a, b)]).sum::<f64>()).sum();
            rhs[k] += u * (rows.iter().map(|&a| wr[a] * wr[a]).sum::<f64>() - v.d * on_translation);
            level[k] += u * rows.iter().map(|&a| r[a] * r[a]).sum::<f64>() / rows.len() as f64;
        }
        if let (Some(f), Some(wfw)) = (f, wfw) {
            let on_translation: f64 = (3..6).map(|a| wfw[(a, a)]).sum();
            rhs[groups] += u * ((wr.transpose() * f * wr)[(0, 0)] - v.d * on_translation);
        }
        total += u;
    }
    let length2 = p.length() * p.length();
    let floors: Vec<f64> = (0..n)
        .map(|k| {
            if k == groups {
                return 0.0;
            }
            let observed = (level[k] / total.max(f64::MIN_POSITIVE)).max(0.0);
            let absolute = if is_rotation(&v.groups[k]) { 1e-24 } else { 1e-24 * length2 };
            (1e-4 * observed).max(absolute)
        })
        .collect();
    let mut value: Vec<f64> = v.camera.iter().copied().chain(std::iter::once(v.b)).collect();
    let mut free: Vec<bool> = (0..n).map(|k| if k < groups { v.free_camera } else { v.free_robot }).collect();
    let m = (6 * p.len()) as f64;
    let dof_scale = m / (m - p.params() as f64).max(1.0);
    for _ in 0..=n {
        let idx: Vec<usize> = (0..n).filter(|&k| free[k]).collect();
        if idx.is_empty() {
            break;
        }
        // Known components move to the right-hand side.
        let mut known = rhs.clone();
        for k in (0..n).filter(|k| !free[*k]) {
            known -= gram.column(k) * value[k];
        }
        let sub = DMatrix::from_fn(idx.len(), idx.len(), |i, j| gram[(idx[i], idx[j])]);
        let sub_rhs = DVector::from_fn(idx.len(), |i, _| known[idx[i]]);
        let solved = if well_conditioned(&sub) { sub.clone().cholesky().map(|c| c.solve(&sub_rhs)) } else { None };
        let Some(x) = solved else {
            // Robot rotation indistinguishable from the rest (no distinct lever arm): drop it.
            if free[groups] {
                free[groups] = false;
                value[groups] = 0.0;
                continue;
            }
            break;
        };
        match idx.iter().zip(x.iter()).find(|(_, &val)| val < 0.0) {
            Some((&k, _)) => {
                free[k] = false;
                value[k] = floors[k];
            }
            None => {
                // The robot's rotation noise trades off against the camera's (issue 13): keep it
                // only where the residuals tell it from zero, its estimate at least
                // ROBOT_IDENTIFIED standard errors (var = 2 (G^-1)_bb, MINQUE under Gaussian
                // noise). Else its weight would swing with every pose added or left out.
                let robot_slot = idx.iter().position(|&k| k == groups);
                let unidentified = robot_slot.is_some_and(|slot| {
                    let se = sub.clone().try_inverse().map(|g| (2.0 * g[(slot, slot)]).max(0.0).sqrt());
                    se.is_none_or(|se| x[slot].is_nan() || x[slot] < ROBOT_IDENTIFIED * se)
                });
                if unidentified {
                    free[groups] = false;
                    value[groups] = 0.0;
                    continue;
                }
                for (slot, &k) in idx.iter().enumerate() {
                    value[k] = (x[slot] * dof_scale).max(floors[k]);
                }
                break;
            }
        }
    }
    let at_floor = v.free_camera && (0..groups).any(|k| value[k] <= floors[k]);
    let b = value.pop().unwrap_or(0.0);
    Variances { camera: value, b, at_floor, ..v.clone() }
}

/// Estimated noise is itself uncertain, so the error of each parameter over its estimated sigma
/// follows Student's t rather than a Gaussian. Its degrees of freedom come from Satterthwaite's
/// formula (1946): the parameter's variance is `sum_j s_j theta_j` over the noise components, with
/// `s_j = (H^-1 M_j H^-1)_aa` and `M_j = sum_i J_i^T W_i B_ij W_i J_i`; its estimate has variance
/// `2 s^T G^-1 s` with `G` the REML information of the free components (stated ones are exact),
/// and `nu = 2 var^2 / var(var estimate)`, the latter scaled by `m / (m - p)` for the degrees of
/// freedom the fit took (m residual components, p parameters). Each parameter's variance is widened by `(t_nu(Phi(3)) / 3)^2` so that 3 sigma keeps its Gaussian
/// coverage. Returns the widened covariance, the smallest `nu` and the largest factor over X's
/// six parameters.
fn widen<P: Problem>(
    p: &P,
    s: &P::State,
    v: &Variances,
    info: &[Matrix6<f64>],
    weights: &[f64],
    plain: &DMatrix<f64>,
) -> (DMatrix<f64>, f64, f64) {
    if !v.estimated() {
        return (plain.clone(), f64::INFINITY, 1.0);
    }
    let groups = v.groups.len();
    let n = groups + 1;
    let members = members(&v.groups);
    let theta: Vec<f64> = v.camera.iter().copied().chain(std::iter::once(v.b)).collect();
    let free: Vec<bool> = (0..n).map(|k| if k < groups { v.free_camera } else { v.free_robot && v.b > 0.0 }).collect();
    let params = p.params();
    let mut shares = vec![DMatrix::<f64>::zeros(params, params); n];
    let mut gram = DMatrix::<f64>::zeros(n, n);
    let (mut wj, mut bwj) = (vec![0.0; 6 * params], vec![0.0; 6 * params]);
    for i in 0..p.len() {
        let (_, j) = p.residual_and_jacobian(s, i);
        let w = &info[i];
        let u = weights[i];
        mul_6xn(w, j.as_slice(), &mut wj);
        // M_k += (W J)^T D_k (W J): the masked rows of W J only.
        for (k, rows) in members.iter().enumerate() {
            bwj.iter_mut().for_each(|v| *v = 0.0);
            for (col, masked) in wj.chunks_exact(6).zip(bwj.chunks_exact_mut(6)) {
                for &a in rows {
                    masked[a] = col[a];
                }
            }
            add_symmetric_at_b(&mut shares[k], &wj, &bwj, u);
        }
        let f = robot_spread(p, s, i, v);
        let wfw = f.map(|f| w * f * w);
        if let Some(f) = &f {
            mul_6xn(f, &wj, &mut bwj);
            add_symmetric_at_b(&mut shares[groups], &wj, &bwj, u);
        }
        add_moments(&mut gram, w, &members, f.as_ref().zip(wfw.as_ref()), u);
    }
    // Variances of the free components' estimates: the inverse of their REML information.
    let idx: Vec<usize> = (0..n).filter(|&k| free[k]).collect();
    let sub = DMatrix::from_fn(idx.len(), idx.len(), |a, b| gram[(idx[a], idx[b])]);
    // The information above ignores the degrees of freedom the fit took (REML's projection);
    // to first order that scales each estimate's variance by m / (m - p).
    let m = (6 * p.len()) as f64;
    let lost = m / (m - params as f64).max(1.0);
    // Where the noise estimate's own uncertainty cannot be computed, assume the worst: one
    // degree of freedom per estimated variance's share of the residuals.
    let fallback = || {
        let nu = ((m - params as f64) / idx.len().max(1) as f64).max(1.0);
        let f = (super::quantile::t_three_sigma(nu) / 3.0).powi(2);
        (plain * f, nu, f)
    };
    let Some(sub_inv) = sub.clone().cholesky().map(|c| c.inverse()) else { return fallback() };
    // Per parameter: its variance's share per unit of each component, s_j = (H^-1 M_j H^-1)_aa;
    // the estimate of the variance, sum_j s_j theta_j, has variance 2 s^T G^-1 s over the free
    // components (their estimates are correlated: camera and robot rotation trade off), so
    // nu = 2 (sum s_j theta_j)^2 / (2 s^T G^-1 s).
    let mut scale = vec![1.0; params];
    let (mut nu_min, mut factor_max) = (f64::INFINITY, 1.0f64);
    for (a, column) in plain.column_iter().enumerate() {
        // Only the diagonal of H^-1 M_j H^-1 is read: column a of H^-1 in the quadratic form of M_j.
        let share: Vec<f64> = shares.iter().map(|m| column.dot(&(m * column)).max(0.0)).collect();
        let total: f64 = share.iter().zip(&theta).map(|(s, t)| s * t).sum();
        let sf = DVector::from_fn(idx.len(), |i, _| share[idx[i]]);
        let spread = (sf.transpose() * &sub_inv * &sf)[(0, 0)] * lost;
        if !(spread.is_finite() && total.is_finite()) {
            return fallback();
        }
        // No share in any estimated variance (a stated component alone): exact.
        let nu = if spread > 0.0 { (total * total / spread).max(1.0) } else { f64::INFINITY };
        let factor = if nu.is_finite() { (super::quantile::t_three_sigma(nu) / 3.0).powi(2) } else { 1.0 };
        scale[a] = factor.sqrt();
        if a < 6 {
            nu_min = nu_min.min(nu);
            factor_max = factor_max.max(factor);
        }
    }
    let widened = DMatrix::from_fn(params, params, |a, b| plain[(a, b)] * scale[a] * scale[b]);
    (widened, nu_min, factor_max)
}

/// The cluster-robust (sandwich) covariance of the parameters, each observation (a pose, or a
/// motion) one cluster: `H^-1 (sum_i J_i^T W_i^(1/2) A_i e_i e_i^T A_i W_i^(1/2) J_i) H^-1` with
/// whitened residuals `e_i = W_i^(1/2) r_i` and `A_i = (I - P_ii)^(-1/2)`, `P_ii` the observation's
/// 6 x 6 block of the hat matrix: Bell and McCaffrey's bias-reduced linearisation (CR2, Survey
/// Methodology 28(2), 2002), unbiased when the model is right and consistent whatever it gets
/// wrong about each observation's noise (level, shape, correlations between its six components),
/// as long as observations are independent. `None` when one observation alone decides a parameter.
fn cluster_robust<P: Problem>(
    p: &P,
    s: &P::State,
    info: &[Matrix6<f64>],
    weights: &[f64],
    h_inv: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    // In fixed-size matrices, without a heap allocation per product. The problems have 6
    // (motions, steps), 7 (steps with the scale), 12 (poses) or 13 (poses with the scale)
    // parameters; a problem of another size needs its arm here (until then it keeps the model's
    // covariance unwidened).
    match p.params() {
        6 => cluster_robust_fixed::<P, 6>(p, s, info, weights, h_inv),
        7 => cluster_robust_fixed::<P, 7>(p, s, info, weights, h_inv),
        12 => cluster_robust_fixed::<P, 12>(p, s, info, weights, h_inv),
        13 => cluster_robust_fixed::<P, 13>(p, s, info, weights, h_inv),
        _ => None,
    }
}

/// CR2's `(I - P_ii)^(-1/2)` for an observation's 6 x 6 block `hat` of the hat matrix (its
/// symmetric part), in fixed size (the eigen-decomposition of a dynamic matrix costs several
/// times more); `None` when the observation alone decides a parameter (`I - P_ii` singular).
fn cr2_adjustment(hat: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    inverse_sqrt_of_rest((hat + hat.transpose()) * 0.5)
}

/// `(I - L)^(-1/2)` for a symmetric leverage `L` (a cluster's share of the hat matrix, in
/// residual or in parameter space): CR2's adjustment (Bell and McCaffrey 2002). `None` when
/// `I - L` is singular or not positive: the cluster alone decides a parameter.
pub(crate) fn inverse_sqrt_of_rest<D>(leverage: OMatrix<f64, D, D>) -> Option<OMatrix<f64, D, D>>
where
    D: DimSub<U1>,
    DefaultAllocator: Allocator<D, D> + Allocator<D> + Allocator<DimDiff<D, U1>>,
{
    let (rows, cols) = leverage.shape_generic();
    let identity = OMatrix::<f64, D, D>::identity_generic(rows, cols);
    // A small leverage (every observation of a large set): Newton-Schulz, Y <- Y (3 I - A Y^2) / 2
    // with A = I - L from Y = I, a polynomial in A that converges quadratically to A^(-1/2) for
    // eigenvalues of A in (0, 3), here in (1/2, 3/2); three matrix products a step instead of an
    // eigendecomposition (the covariance's largest cost at 100 poses).
    if leverage.norm() < NEWTON_SCHULZ_LEVERAGE {
        let rest = &identity - &leverage;
        let mut y = identity.clone();
        for _ in 0..NEWTON_SCHULZ_STEPS {
            let y2 = &y * &y;
            let ay2 = &rest * &y2;
            if (&ay2 - &identity).norm() < NEWTON_SCHULZ_TOLERANCE {
                return Some(y);
            }
            y = (&y * (&identity * 3.0 - ay2)) * 0.5;
        }
    }
    let rest = nalgebra::SymmetricEigen::try_new(identity - leverage, 1e-14, 500)?;
    if rest.eigenvalues.iter().any(|&v| v.is_nan() || v <= 1e-9) {
        return None;
    }
    let scale = OMatrix::from_diagonal(&rest.eigenvalues.map(|v| 1.0 / v.sqrt()));
    Some(&rest.eigenvectors * scale * rest.eigenvectors.transpose())
}

/// Largest Frobenius norm of a leverage for which [`inverse_sqrt_of_rest`] iterates (its
/// eigenvalues then lie within +-1/2).
const NEWTON_SCHULZ_LEVERAGE: f64 = 0.5;
/// Most Newton-Schulz steps (from an error of 1/2, five reach rounding); beyond, the
/// eigendecomposition decides.
const NEWTON_SCHULZ_STEPS: usize = 8;
/// `|A Y^2 - I|_F` at which the iteration stops: `Y` is then `A^(-1/2)` to rounding.
const NEWTON_SCHULZ_TOLERANCE: f64 = 1e-14;

/// [`cluster_robust`] for `N` parameters, in fixed-size matrices.
fn cluster_robust_fixed<P: Problem, const N: usize>(
    p: &P,
    s: &P::State,
    info: &[Matrix6<f64>],
    weights: &[f64],
    h_inv: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let h_inv = SMatrix::<f64, N, N>::from_column_slice(h_inv.as_slice());
    let mut meat = SMatrix::<f64, N, N>::zeros();
    for i in 0..p.len() {
        let (r, j) = p.residual_and_jacobian(s, i);
        let j = SMatrix::<f64, 6, N>::from_column_slice(j.as_slice());
        let root_t = (info[i] * weights[i]).cholesky()?.l().transpose();
        let jw = root_t * j;
        let e = root_t * r;
        let a = cr2_adjustment(&(jw * h_inv * jw.transpose()))?;
        let score = jw.transpose() * (a * e);
        meat += score * score.transpose();
    }
    let out = h_inv * meat * h_inv;
    Some(DMatrix::from_column_slice(N, N, out.as_slice()))
}

/// `model` widened where the residuals spread more than it says: per block of three parameters
/// (a rotation, a translation: of X, then of Y), the mean ratio `f = tr(M^-1 S) / 3` of the robust
/// covariance `S` to the model's `M` scales the block's rows and columns by `sqrt(f)` when `f > 1`.
/// Blocks keep the model's correlations; only their size changes. Returns the widened covariance
/// and each block's factor on its sigma.
pub(crate) fn widen_to_misfit(model: &DMatrix<f64>, robust: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let n = model.nrows();
    let factors: Vec<f64> = (0..n / 3)
        .map(|b| {
            let m = model.view((3 * b, 3 * b), (3, 3)).clone_owned();
            let s = robust.view((3 * b, 3 * b), (3, 3)).clone_owned();
            let f = m.cholesky().map(|c| c.solve(&s).trace() / 3.0).unwrap_or(1.0);
            if f.is_finite() {
                f.max(1.0).sqrt()
            } else {
                1.0
            }
        })
        .collect();
    let scale = |a: usize| factors.get(a / 3).copied().unwrap_or(1.0);
    (DMatrix::from_fn(n, n, |a, b| model[(a, b)] * scale(a) * scale(b)), factors)
}

/// Levenberg-Marquardt from `start`. Rounds: fit with the current weights, then re-estimate the
/// free noise variances (the first round is plain least squares when any are free, so that
/// distances mean something before a robust loss reads them).
pub(crate) fn fit<P: Problem>(p: &P, start: P::State, options: &RefineOptions) -> Result<Fit<P::State>> {
    let (length, n) = (p.length(), p.len());
    let groups = p.camera_groups();
    let simple = Variances::from_options(options, &MOTION_GROUPS, n, length);
    // The test's level holds for least squares; a robust loss's pseudo-likelihood is no chi-square.
    let squared = options.loss == Loss::Squared;
    if n >= MIN_DETAILED || groups.len() == MOTION_GROUPS.len() {
        return fit_with(p, start, options, Variances::from_options(options, groups, n, length));
    }
    if !simple.free_camera || !squared || n < MIN_SHAPE {
        return fit_with(p, start, options, simple);
    }
    // Below MIN_DETAILED poses the camera's noise has one rotation and one translation variance,
    // unless the data reject that: PnP poses are noisier along and about the optical axis than
    // across it (depth several times the lateral, ../shared/design/REAL_DATA.md), and weighing
    // them as isotropic costs X accuracy (twice the translation error on the 8 PnP-like views of
    // tests/refine.rs). The per-axis model (two more variances) is
    // taken when the restricted likelihood-ratio statistic exceeds SHAPE_TEST, and none of its
    // variances sits at its floor (one the data could not estimate).
    let one = fit_with(p, start, options, simple)?;
    // Screened first, cheaply: the per-axis variances estimated at the simple fit's X and Y, a
    // Gauss-Newton step of X and Y under their weights, twice (from the simple fit's minimum
    // this lands close to the per-axis one), and the restricted likelihood there. Only where the
    // per-axis model wins that comparison is it fitted in full, and kept if it still wins.
    let wins = |deviance: f64, var: &Variances| deviance + SHAPE_TEST < one.deviance && !var.at_floor;
    let mut var = per_axis(&one.var, groups);
    let (mut state, mut screened) = (one.state.clone(), f64::INFINITY);
    for _ in 0..SCREEN_PASSES {
        let Some(estimated) = estimate_at(p, &state, var) else { return Ok(one) };
        let Some(step) = gauss_newton_step(p, &state, &estimated) else { return Ok(one) };
        (var, (state, screened)) = (estimated, step);
    }
    if !wins(screened, &var) {
        return Ok(one);
    }
    match fit_with(p, state, options, var) {
        // Its iterations count the simple fit's too (both were run). Its X stands, but not a
        // covariance below the simple model's: the per-axis variances rest on few residuals
        // each and were taken because they fit these residuals better, which biases them low
        // (benchmarks/small_set_coverage.py). Each block is widened to the simple fit's
        // covariance where that one is larger.
        Ok(axes) if wins(axes.deviance, &axes.var) => {
            let (covariance, factors) = widen_to_misfit(&axes.covariance, &one.covariance);
            let misfit = axes.misfit.iter().zip(&factors).map(|(a, b)| a * b).collect();
            Ok(Fit { iterations: axes.iterations + one.iterations, covariance, misfit, ..axes })
        }
        _ => Ok(one),
    }
}

/// The chi-square quantile (2 degrees of freedom, 99%) the restricted likelihood-ratio statistic
/// must exceed for [`fit`] to take the per-axis camera noise below [`MIN_DETAILED`] poses. BIC's
/// lighter penalty (7-8 at 6-11 poses) took it on enough isotropic 6-pose sets that their
/// 3-sigma coverage fell below 99% (tests/refine.rs fails with it); a 0.1% level kept the
/// coverage but took the per-axis model on fewer PnP-like sets, where it pays.
const SHAPE_TEST: f64 = 9.21;
/// Fewest observations for [`fit`] to consider the per-axis camera noise below [`MIN_DETAILED`]:
/// with 5 to 7 poses its four variances rest on a handful of residuals each, and the sets where
/// the test took it were overconfident: X outside its reported 3-sigma region in 7.3%, 2.7% and
/// 1.0% of the PnP-like sets of 5, 6 and 7 poses where it was taken (1.3%, 1.0%, 0.3% of all
/// sets; 0.27% nominal), against 0.3%, 0.7%, 0.3% of all sets with this floor
/// (`python benchmarks/small_set_coverage.py`, and on a build with the floor at 5).
const MIN_SHAPE: usize = 8;
/// Passes of (estimate the variances, step X and Y) that screen the per-axis model in [`fit`].
const SCREEN_PASSES: usize = 2;
/// Most MINQUE iterations per pass of [`estimate_at`].
const SCREEN_ROUNDS: usize = 3;

/// `simple`'s variances spread over the per-axis camera `groups` (each group takes the variance
/// of its kind, rotation or translation).
fn per_axis(simple: &Variances, groups: &[[bool; 6]]) -> Variances {
    let of_kind = |rotation: bool| {
        simple.groups.iter().zip(&simple.camera).find(|(g, _)| is_rotation(g) == rotation).map_or(1.0, |(_, v)| *v)
    };
    let camera = groups.iter().map(|g| of_kind(is_rotation(g))).collect();
    Variances { groups: groups.to_vec(), camera, ..simple.clone() }
}

/// The free variances estimated at `s` by iterated MINQUE from `var` (X and Y held), least
/// squares; `None` if a covariance is singular.
fn estimate_at<P: Problem>(p: &P, s: &P::State, mut var: Variances) -> Option<Variances> {
    let weights = vec![1.0; p.len()];
    for _ in 0..SCREEN_ROUNDS {
        let info = inverse_covariances(p, s, &var)?;
        let next = estimate(p, s, &var, &info, &weights);
        let change = next.relative_change(&var);
        var = next;
        if change < SETTLED {
            break;
        }
    }
    Some(var)
}

/// One Gauss-Newton step from `s` under `var`'s weights, and [`restricted_deviance`] after it
/// (least squares); `None` where a covariance or the information is singular.
fn gauss_newton_step<P: Problem>(p: &P, s: &P::State, var: &Variances) -> Option<(P::State, f64)> {
    let info = inverse_covariances(p, s, var)?;
    let (h, g) = normal_equations(p, s, &info, &vec![1.0; p.len()]);
    let next = p.apply(s, &-h.cholesky()?.solve(&g));
    let info = inverse_covariances(p, &next, var)?;
    let deviance = restricted_deviance(p, &next, &info, (Loss::Squared, 0.0));
    Some((next, deviance))
}

/// Every observation's `W_i = S_i^-1` under `var`, or `None` if one is singular. Without a robot
/// rotation term every `S_i` is the same diagonal (the camera groups are diagonal masks, the robot
/// translation adds to the diagonal): one reciprocal per component, no lever arm, no Cholesky.
fn inverse_covariances<P: Problem>(p: &P, s: &P::State, var: &Variances) -> Option<Vec<Matrix6<f64>>> {
    if var.b == 0.0 {
        let d = var.covariance(&Matrix6::zeros()).diagonal();
        if !d.iter().all(|&v| v > 0.0 && v.is_finite()) {
            return None;
        }
        return Some(vec![Matrix6::from_diagonal(&d.map(|v| 1.0 / v)); p.len()]);
    }
    (0..p.len()).map(|i| spd_inverse(&var.covariance(&spread(p, s, i, var)))).collect()
}

/// [`fit`] with the noise model starting from `var`.
fn fit_with<P: Problem>(p: &P, start: P::State, options: &RefineOptions, mut var: Variances) -> Result<Fit<P::State>> {
    let rounds = if var.estimated() { 6 } else { 2 };
    let k = options.loss_scale;
    let mut state = start;
    let mut iterations = 0;
    let singular = || Error::DegenerateMotion {
        reason: "the data cannot determine X (the refinement's information matrix is singular); \
                 record rotations about at least two different axes"
            .into(),
    };
    let mut info: Vec<Matrix6<f64>> = Vec::new();
    let mut converged = false;
    let mut round = 0;
    while round < rounds {
        converged = false;
        let last = round + 1 == rounds;
        // Only the last round's X is the answer; the others' only feed the noise estimate.
        let tolerance = if last { options.tolerance } else { options.tolerance.max(ROUND_TOLERANCE) };
        let loss = if round == 0 && var.estimated() { Loss::Squared } else { options.loss };
        info = inverse_covariances(p, &state, &var).ok_or_else(singular)?;
        let mut lambda = 1e-6;
        for _ in 0..options.max_iterations {
            iterations += 1;
            let (h, g, current) = weighted_normal_equations(p, &state, &info, Weights::Loss(loss, k));
            let mut step = None;
            for _ in 0..20 {
                let mut damped = h.clone();
                for d in 0..damped.nrows() {
                    damped[(d, d)] *= 1.0 + lambda;
                }
                let Some(chol) = damped.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let d = -chol.solve(&g);
                let size = p.step_size(&d);
                let next = p.apply(&state, &d);
                if cost(p, &next, &info, loss, k) <= current {
                    state = next;
                    lambda = (lambda * 0.1).max(1e-12);
                    step = Some(size);
                    break;
                }
                if size < tolerance {
                    // At the minimum to working precision: a negligible step that rounding keeps
                    // from lowering the cost; more damping would only shrink it further.
                    step = Some(size);
                    break;
                }
                lambda *= 10.0;
            }
            // No step lowers the cost (at a minimum to working precision), or a negligible one.
            if step.is_none_or(|s| s < tolerance) {
                converged = true;
                break;
            }
            // Between the first round and the last, one step per round: the noise estimate
            // changes the weights after it anyway, and X and the estimate converge together to
            // the same fixed point, in fewer iterations than converging X for every estimate.
            if round > 0 && !last {
                break;
            }
        }
        if var.estimated() && !last {
            let (_, u) = distances(p, &state, &info, loss, k);
            let next = estimate(p, &state, &var, &info, &u);
            // The estimate and X converge together, linearly (about 5x per round): once the
            // noise model moves by less than SETTLED, the weights it would still change cannot
            // move X by a visible fraction of its uncertainty, and the next round is the last.
            if next.relative_change(&var) < SETTLED {
                round = rounds - 2;
            }
            var = next;
        }
        round += 1;
    }
    let (d2, u) = distances(p, &state, &info, options.loss, k);
    let (covariance, misfit, noise_dof, small_sample_factor) = crate::profile::stage("covariance", || {
        let (h, _) = normal_equations(p, &state, &info, &u);
        if !h.iter().all(|v| v.is_finite()) {
            return Err(singular());
        }
        let plain = solvable_inverse(&h).ok_or_else(singular)?;
        let (model, noise_dof, small_sample_factor) = widen(p, &state, &var, &info, &u, &plain);
        // Real poses break the noise model in ways the data cannot identify (issue 18: kinematic and
        // intrinsics errors, a confounded camera/robot split); the sandwich sees what the model misses.
        // A stated noise is the caller's claim and keeps its covariance (chi2_per_dof tests it).
        let robust = if var.estimated() { cluster_robust(p, &state, &info, &u, &plain) } else { None };
        let (covariance, misfit) = match robust {
            Some(robust) => widen_to_misfit(&model, &robust),
            None => (model, vec![1.0; p.params() / 3]),
        };
        Ok((covariance, misfit, noise_dof, small_sample_factor))
    })?;
    let dof = ((6 * p.len()) as f64 - p.params() as f64).max(1.0);
    let chi2 = d2.iter().zip(&u).map(|(d, w)| d * w).sum::<f64>() / dof;
    // At the final state (`info` is the last round's start's).
    let deviance = inverse_covariances(p, &state, &var)
        .map_or(f64::INFINITY, |final_info| restricted_deviance(p, &state, &final_info, (options.loss, k)));
    Ok(Fit {
        state,
        covariance,
        noise: var.noise(chi2),
        iterations,
        converged,
        weights: u,
        noise_dof,
        small_sample_factor,
        misfit,
        deviance,
        var,
    })
}

/// The inverse of the information `h`, or `None` where it is singular: an eigenvalue at or below
/// 1e-12 of the largest. The infinity norms bound both extremes (`l_max <= |h|`, `1 / l_min <=
/// |h^-1|`), which settles the usual case from the Cholesky inverse alone; only where the bounds
/// cannot tell (within their factor of at most n^2) do the eigenvalues decide.
fn solvable_inverse(h: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let norm = |m: &DMatrix<f64>| m.row_iter().map(|r| r.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    let inverse = h.clone().cholesky().map(|c| c.inverse()).filter(|m| m.iter().all(|v| v.is_finite()));
    if inverse.as_ref().is_some_and(|inverse| 1.0 / norm(inverse) > 1e-12 * norm(h)) {
        return inverse;
    }
    let eig = nalgebra::SymmetricEigen::try_new(h.clone(), f64::EPSILON, 1000)?;
    let (lo, hi) = eig.eigenvalues.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if !(lo.is_finite() && lo > hi * 1e-12) {
        return None;
    }
    inverse.or_else(|| h.clone().try_inverse())
}

/// `-2 l_R = sum_i (log det S_i + rho(d_i^2)) + log det(J^T U W J)`: the restricted
/// log-likelihood of the noise model (Patterson & Thompson 1971) at the fit, with `S_i = W_i^-1`
/// the residual covariances (`info` holds the `W_i`), `d_i` the Mahalanobis distances, `rho` the
/// loss (`d^2` for least squares) and `U` its weights; constants dropped. Infinite where a
/// covariance or the information is singular.
fn restricted_deviance<P: Problem>(p: &P, s: &P::State, info: &[Matrix6<f64>], (loss, k): (Loss, f64)) -> f64 {
    let mut total = 0.0;
    for w in info {
        // log det S_i = -log det W_i.
        let det = w.determinant();
        if !(det > 0.0 && det.is_finite()) {
            return f64::INFINITY;
        }
        total -= det.ln();
    }
    let (h, _, cost) = weighted_normal_equations(p, s, info, Weights::Loss(loss, k));
    total += cost;
    match h.cholesky() {
        Some(c) => total + 2.0 * c.l().diagonal().iter().map(|v| v.ln()).sum::<f64>(),
        None => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inverse_square_root_of_the_rest_is_the_eigen_one() {
        let mut rng = crate::rng::Rng::new(8);
        for scale in [0.01, 0.1, 0.3, 0.45, 0.8] {
            for _ in 0..50 {
                let m = Matrix6::from_fn(|_, _| rng.normal() * scale / 6.0);
                let leverage = (m + m.transpose()) * 0.5;
                let Some(got) = inverse_sqrt_of_rest(leverage) else {
                    assert!(scale > 0.5, "refused a leverage of norm {}", leverage.norm());
                    continue;
                };
                let eig = nalgebra::SymmetricEigen::new(Matrix6::identity() - leverage);
                let want = eig.eigenvectors
                    * Matrix6::from_diagonal(&eig.eigenvalues.map(|v| 1.0 / v.sqrt()))
                    * eig.eigenvectors.transpose();
                assert!((got - want).norm() < 1e-13, "norm {}: {}", leverage.norm(), (got - want).norm());
            }
        }
    }

    #[test]
    fn an_information_is_inverted_unless_its_eigenvalues_say_singular() {
        let mut rng = crate::rng::Rng::new(21);
        // A random rotation of the eigenvalues 1 .. 1 / condition, over 12 parameters.
        let q = DMatrix::from_fn(12, 12, |_, _| rng.normal()).qr().q();
        for condition in [1e3f64, 1e9, 1e11, 5e11, 2e12, 1e15] {
            let d = DMatrix::from_diagonal(&DVector::from_fn(12, |k, _| condition.powf(-(k as f64) / 11.0)));
            let h = &q * d * q.transpose();
            let got = solvable_inverse(&h);
            assert_eq!(got.is_some(), condition < 1e12, "condition {condition:e}");
            if let Some(inverse) = got {
                let residual = (&h * &inverse - DMatrix::<f64>::identity(12, 12)).norm();
                assert!(residual < 1e-12 * condition, "condition {condition:e}: {residual:e}");
            }
        }
    }

    #[test]
    fn the_block_normal_equations_are_the_dense_ones() {
        let m = |k: f64| Matrix3::from_fn(|i, j| ((i * 3 + j) as f64 * 0.37 + k).sin());
        let blocks =
            PoseBlocks { rot_wx: m(0.1), rot_wy: m(0.7), trans_wx: m(1.3), trans_vx: m(2.1), trans_vy: m(2.9) };
        let root = Matrix6::from_fn(|i, j| {
            if j <= i {
                ((i + 2 * j) as f64 * 0.61).cos() + if i == j { 2.0 } else { 0.0 }
            } else {
                0.0
            }
        });
        let full = root * root.transpose();
        // And one without rotation-translation coupling (its own branch).
        let mut uncoupled = full;
        uncoupled.fixed_view_mut::<3, 3>(0, 3).fill(0.0);
        uncoupled.fixed_view_mut::<3, 3>(3, 0).fill(0.0);
        let r = Vector6::from_fn(|i, _| (i as f64 * 1.7).sin());
        for w in [full, uncoupled] {
            let (mut h, mut g) = (SMatrix::<f64, 12, 12>::zeros(), SVector::<f64, 12>::zeros());
            blocks.accumulate(&w, &r, &mut h, &mut g);
            let j = blocks.jacobian();
            let (dense_h, dense_g) = (j.transpose() * w * j, j.transpose() * w * r);
            assert!((h - dense_h).norm() < 1e-12 * dense_h.norm(), "{}", (h - dense_h).norm());
            assert!((g - dense_g).norm() < 1e-12 * dense_g.norm());
        }
    }
}
