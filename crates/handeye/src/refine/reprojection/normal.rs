//! The normal equations of the pixel refinement, per view, and their reduction to the global
//! parameters (X, Y, intrinsics) by the Schur complement of the views' 6 x 6 correction blocks:
//!
//! `[[A, B], [B^T, C + P]] [dg; dd] = -[g_a; g_c + P d]`, reduced to
//! `(A - sum B (C + P)^-1 B^T) dg = -(g_a - sum B (C + P)^-1 (g_c + P d))`,
//! then `dd_i = -(C_i + P_i)^-1 (g_c,i + P_i d_i + B_i^T dg)`; the covariance of the globals is
//! the inverse of the reduced matrix, and a view's correction block
//! `(C + P)^-1 + (C + P)^-1 B^T S^-1 B (C + P)^-1`.

use super::chain::ViewChain;
use super::{Problem, State};
use crate::camera::MAX_PARAMETERS;
use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

/// One view's share of the normal equations, from its pixels alone (the prior is added when
/// reducing), with the loss's weights at the current residuals.
pub struct ViewBlocks {
    /// `J_g^T W J_g`, globals x globals.
    pub a: DMatrix<f64>,
    /// `J_g^T W J_d`, globals x 6.
    pub b: DMatrix<f64>,
    /// `J_d^T W J_d`.
    pub c: Matrix6<f64>,
    /// `J_g^T W r`.
    pub ga: DVector<f64>,
    /// `J_d^T W r`.
    pub gc: Vector6<f64>,
    /// Sum over the view's points of the loss, `rho(|r|^2 / sigma^2)`.
    pub rho: f64,
    /// Sum over the view's points of the loss's weight times the squared residual over sigma^2.
    pub weighted_ss: f64,
    /// Pixel coordinates (two per point).
    pub count: usize,
}

impl ViewBlocks {
    /// Scales the information and gradients (a new pixel variance: `sigma_old^2 / sigma_new^2`).
    pub fn rescale(&mut self, factor: f64) {
        self.a *= factor;
        self.b *= factor;
        self.c *= factor;
        self.ga *= factor;
        self.gc *= factor;
    }
}

/// Columns of one point's joint Jacobian row: the 12 pose parameters, the 6 of the correction,
/// then the intrinsics.
const JOINT: usize = 18 + MAX_PARAMETERS;

/// The view's blocks at `state`, or `None` when a point falls behind the camera. The normal
/// matrix of (pose, correction, intrinsics) is accumulated as the upper triangle of one dense
/// matrix from each point's two Jacobian rows (the hot loop), then laid out in blocks.
pub fn view_blocks(p: &Problem<'_>, s: &State, i: usize, pixel_sigma: f64, robot: bool) -> Option<ViewBlocks> {
    let view = &p.views[i];
    let chain = ViewChain::new(p.setup, &view.robot, &s.corrections[i], &s.x, &s.y);
    let w0 = 1.0 / (pixel_sigma * pixel_sigma);
    let k = p.options.loss_scale;
    let n_q = p.intrinsics;
    let intrinsics = n_q > 0;
    let n = 18 + n_q;
    let mut h = vec![0.0; n * n];
    let mut grad = vec![0.0; n];
    let (mut rho, mut weighted_ss) = (0.0, 0.0);
    for (point, pixel) in view.board.iter().zip(&view.pixels) {
        let (cam, jp, jd) = chain.point_with_jacobians(point);
        let proj = s.camera.project_with_jacobians(&cam, intrinsics)?;
        let r = proj.pixel - pixel;
        let s2 = r.norm_squared() * w0;
        let weight = p.options.loss.weight(s2, k);
        let u = weight * w0;
        rho += p.options.loss.rho(s2, k);
        weighted_ss += weight * s2;
        let j_pose = proj.d_point * jp;
        let j_corr = proj.d_point * jd;
        let mut rows = [[0.0; JOINT]; 2];
        for (axis, row) in rows.iter_mut().enumerate() {
            for c in 0..12 {
                row[c] = j_pose[(axis, c)];
            }
            for c in 0..6 {
                row[12 + c] = j_corr[(axis, c)];
            }
            for c in 0..n_q {
                row[18 + c] = proj.d_intrinsics[(axis, c)];
            }
        }
        let [r0, r1] = &rows;
        let (u0, u1) = (u * r[0], u * r[1]);
        for a in 0..n {
            let (ua0, ua1) = (u * r0[a], u * r1[a]);
            let line = &mut h[a * n..(a + 1) * n];
            for b in a..n {
                line[b] += ua0 * r0[b] + ua1 * r1[b];
            }
            grad[a] += u0 * r0[a] + u1 * r1[a];
        }
    }
    // Blocks of the symmetric matrix: globals = pose (0..12) and intrinsics (18..), correction 12..18.
    let at = |a: usize, b: usize| if a <= b { h[a * n + b] } else { h[b * n + a] };
    let global = |g: usize| if g < 12 { g } else { g + 6 };
    let glob = p.globals();
    let a = DMatrix::from_fn(glob, glob, |x, y| at(global(x), global(y)));
    let ga = DVector::from_fn(glob, |x, _| grad[global(x)]);
    let (b, c, gc) = if robot {
        (
            DMatrix::from_fn(glob, 6, |x, y| at(global(x), 12 + y)),
            Matrix6::from_fn(|x, y| at(12 + x, 12 + y)),
            Vector6::from_fn(|x, _| grad[12 + x]),
        )
    } else {
        (DMatrix::zeros(glob, 6), Matrix6::zeros(), Vector6::zeros())
    };
    Some(ViewBlocks { a, b, c, ga, gc, rho, weighted_ss, count: 2 * view.board.len() })
}

/// The system reduced to the globals, and what recovers the corrections and covariances.
pub struct Reduced {
    /// The reduced (Schur) matrix.
    pub s: DMatrix<f64>,
    /// Its right-hand side.
    pub rhs: DVector<f64>,
    /// Per view, `(C + P)^-1` (damped as asked).
    pub c_inv: Vec<Matrix6<f64>>,
    /// Per view, the full correction gradient `g_c + P d`.
    pub gc: Vec<Vector6<f64>>,
}

/// Reduces the views' blocks with their priors (`prior[i]`: the diagonal prior information of view
/// i's correction, zero without robot noise) and corrections; `lambda` damps every diagonal
/// (Marquardt). `None` when a block is not positive definite.
pub fn reduce(
    blocks: &[ViewBlocks],
    prior: &[Vector6<f64>],
    corrections: &[Vector6<f64>],
    robot: bool,
    lambda: f64,
) -> Option<Reduced> {
    let g = blocks.first().map_or(12, |b| b.a.nrows());
    let mut s = DMatrix::zeros(g, g);
    let mut rhs = DVector::zeros(g);
    let mut c_inv = Vec::with_capacity(blocks.len());
    let mut gcs = Vec::with_capacity(blocks.len());
    for ((bl, p), d) in blocks.iter().zip(prior).zip(corrections) {
        s += &bl.a;
        rhs += &bl.ga;
        if !robot {
            continue;
        }
        let mut c = bl.c + Matrix6::from_diagonal(p);
        for k in 0..6 {
            c[(k, k)] *= 1.0 + lambda;
        }
        let ci = c.cholesky()?.inverse();
        let gc = bl.gc + p.component_mul(d);
        let bc = &bl.b * DMatrix::from_column_slice(6, 6, ci.as_slice());
        s.gemm(-1.0, &bc, &bl.b.transpose(), 1.0);
        rhs.gemv(-1.0, &bc, &DVector::from_column_slice(gc.as_slice()), 1.0);
        c_inv.push(ci);
        gcs.push(gc);
    }
    for k in 0..g {
        s[(k, k)] += lambda * blocks.iter().map(|b| b.a[(k, k)]).sum::<f64>();
    }
    Some(Reduced { s, rhs, c_inv, gc: gcs })
}

/// The step of the globals and of every view's correction.
pub fn solve(blocks: &[ViewBlocks], r: &Reduced, robot: bool) -> Option<(DVector<f64>, Vec<Vector6<f64>>)> {
    let dg = -r.s.clone().cholesky()?.solve(&r.rhs);
    if !dg.iter().all(|v| v.is_finite()) {
        return None;
    }
    let dd = if robot {
        blocks
            .iter()
            .zip(&r.c_inv)
            .zip(&r.gc)
            .map(|((bl, ci), gc)| {
                let bt = bl.b.transpose() * &dg;
                -(ci * (gc + Vector6::from_column_slice(bt.as_slice())))
            })
            .collect()
    } else {
        vec![Vector6::zeros(); blocks.len()]
    };
    Some((dg, dd))
}

/// The normal equations at a fit (undamped), and the globals' covariance.
pub struct Linearisation {
    /// Per view fitted.
    pub blocks: Vec<ViewBlocks>,
    /// Reduced to the globals.
    pub reduced: Reduced,
    /// The inverse of the reduced matrix.
    pub covariance: DMatrix<f64>,
}

/// Per view, the diagonal of its correction's posterior covariance block,
/// `(C + P)^-1 + (C + P)^-1 B^T S^-1 B (C + P)^-1`.
pub fn correction_variances(lin: &Linearisation) -> Vec<Vector6<f64>> {
    let covariance = &lin.covariance;
    lin.blocks
        .iter()
        .zip(&lin.reduced.c_inv)
        .map(|(bl, ci)| {
            let ci_d = DMatrix::from_column_slice(6, 6, ci.as_slice());
            let cb = &ci_d * bl.b.transpose();
            let block = &ci_d + &cb * covariance * cb.transpose();
            Vector6::from_fn(|k, _| block[(k, k)])
        })
        .collect()
}
