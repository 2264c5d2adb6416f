//! The two-step iterative method of Zhang, Zhang and Yang, "A computationally efficient method
//! for hand-eye calibration", IJCARS 12, 2017 (seed 000), eqs. (26)-(35), in Hamilton form.
//!
//! With Hamilton's product, `A X = X B` reads `a x = x b` for unit dual quaternions. The real
//! part gives `(L(a_r) - R(b_r)) x_r = 0`; the dual part gives
//! `(L(a_d) - R(b_d)) x_r = (R(b_r) - L(a_r)) x_d`. Stacking, `H_l x_r = H_r x_d` (eq. 31) with
//! `H_l,i = [M_i; N_i]`, `H_r,i = [0; -M_i]`, `M_i = L(a_r) - R(b_r)`, `N_i = L(a_d) - R(b_d)`
//! (seed 000 prints eqs. 27-28 for the reversed product, `x a = b x`).
//!
//! The iteration `x_d <- H_r^+ H_l x_r` (eq. 32), `x_r <- H_l^+ H_r x_d` (eq. 33) is a power
//! iteration with `K = H_l^+ H_r H_r^+ H_l`. With `G_l = H_l^T H_l`, `G_r = H_r^T H_r`,
//! `C = H_l^T H_r`, it is `K = G_l^-1 C G_r^+ C^T`, whose eigenvalues lie in `[0, 1]`; the true
//! `x_r` has eigenvalue 1 on exact data. The closed-form limit is the dominant eigenvector.
//!
//! `H_r` is rank-deficient by construction: `M_i x_r = 0` for the true `x_r` in every block, so
//! on exact data its rank is 3 and `H_r^+` returns the minimum-norm `x_d`, the one orthogonal to
//! `x_r`, which is exactly the unit constraint `x_r . x_d = 0`. With noise the fourth singular
//! value `s_4` is small (of the order of the rotation noise) but not zero, and the Moore-Penrose
//! inverse (used here, as the paper says) gives `x_d` a component along the fourth right singular
//! vector `v_4` (close to `x_r`). That component is harmless: the corrected rescaling (34) removes
//! it, and in step (33) it is multiplied back by the same small singular value. Truncating `H_r^+`
//! to rank 3 instead was measured to change X by about 0.001 deg on 2 mrad data, so the faithful
//! form is kept; only singular values at rounding level (`s_4^2 <= 1e-14 s_1^2`, where the Gram
//! matrix cannot resolve them) are dropped.
//!
//! How `H_r^+` is applied matters, though. With `G_r = V diag(s_k^2) V^T` and
//! `H_r = W diag(s_k) V^T`, eq. (32) is `x_d = V diag(1/s_k) (W^T H_l) x_r`, and
//! `W^T H_l = diag(1/s_k) V^T C^T =: U^T` is well scaled (its rows are `H_l^T w_k`, unit `w_k`).
//! So `x_d = sum_k v_k (u_k . x_r) / s_k`, where `u_4 . x_r` is itself of order `s_4` near the
//! solution: nothing large is ever formed. The explicit matrix `G_r^+ = sum_k v_k v_k^T / s_k^2`
//! (what this file used to multiply by) has entries of order `1/s_4^2`, and each product
//! `G_r^+ (C^T x_r)` then rounds to `eps |C^T x_r| / s_4^2` in *every* direction, not only along
//! `v_4`; (34) does not remove that and (33) does not damp it. The change between iterates then
//! stalled at that floor (about `1e-16 s_1^2 / s_4^2`: 1e-9 at 1% of seed 000's noise, 1e-7 at
//! 0.1%), so the default tolerance 1e-10 was never met on precise data. In the factored form the
//! floor is rounding (about 1e-16) at any noise level. The same holds for the closed form's
//! `C G_r^+ C^T`, formed as `U U^T`. `G_r^+` is still kept as a matrix for inspection, but
//! nothing is computed through it.

use super::{solve_with_signs, Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::quat::{from_vec4_wxyz, left_matrix_wxyz, right_matrix_wxyz, vec4_wxyz};
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{Matrix4, SMatrix, SymmetricEigen, Vector4};

/// The method: the faithful iteration, or its closed-form limit.
#[derive(Debug, Clone, Copy, Default)]
pub struct Zhang {
    /// Use the dominant generalized eigenvector instead of iterating.
    pub closed_form: bool,
}

/// `(H_l,i, H_r,i)` of one motion, 8x4 each (seed 000 eqs. 27-28 in Hamilton form, wxyz):
/// `H_l,i x_r = H_r,i x_d` for the true X.
pub fn h_blocks(a: &DualQuat, b: &DualQuat) -> (SMatrix<f64, 8, 4>, SMatrix<f64, 8, 4>) {
    let m = left_matrix_wxyz(&a.real) - right_matrix_wxyz(&b.real);
    let n = left_matrix_wxyz(&a.dual) - right_matrix_wxyz(&b.dual);
    let mut h_l = SMatrix::<f64, 8, 4>::zeros();
    let mut h_r = SMatrix::<f64, 8, 4>::zeros();
    h_l.fixed_view_mut::<4, 4>(0, 0).copy_from(&m);
    h_l.fixed_view_mut::<4, 4>(4, 0).copy_from(&n);
    h_r.fixed_view_mut::<4, 4>(4, 0).copy_from(&(-m));
    (h_l, h_r)
}

/// The 4x4 matrices the iteration needs, accumulated over motions without stacking `H_l, H_r`.
#[derive(Debug, Clone)]
pub struct Normal {
    /// `(H_l^T H_l)^-1`.
    pub g_l_inv: Matrix4<f64>,
    /// `(H_r^T H_r)^+`, the Moore-Penrose inverse (see the module docs), for inspection: the
    /// iteration applies it through its factors, never as this matrix.
    pub g_r_pinv: Matrix4<f64>,
    /// `H_l^T H_r`.
    pub c: Matrix4<f64>,
    /// `G_l = H_l^T H_l`.
    pub g_l: Matrix4<f64>,
    /// Columns `v_k / s_k`: the right singular vectors of `H_r` over its singular values (zero
    /// columns for the dropped ones), so that `G_r^+ = scaled_v scaled_v^T`.
    scaled_v: Matrix4<f64>,
    /// Columns `u_k = C v_k / s_k = H_l^T w_k` (`w_k` the left singular vectors of `H_r`), so that
    /// `H_r^+ H_l = scaled_v u^T` (eq. 32) and `C G_r^+ C^T = u u^T`.
    u: Matrix4<f64>,
}

/// Eigenvalues of `G_r` (squared singular values of `H_r`) at or below this fraction of the
/// largest are rounding, not data: the Gram matrix is accumulated and diagonalised with absolute
/// errors of a few `eps` times its norm, so such an `s_k^2` is mostly rounding error.
const RESOLVABLE: f64 = 1e-14;

impl Normal {
    /// Accumulates `G_l`, `G_r`, `C` over the sign-aligned pairs and inverts what is needed.
    pub fn new(pairs: &[(DualQuat, DualQuat)]) -> Result<Self> {
        let mut g_l = Matrix4::zeros();
        let mut g_r = Matrix4::zeros();
        let mut c = Matrix4::zeros();
        for (a, b) in pairs {
            let m = left_matrix_wxyz(&a.real) - right_matrix_wxyz(&b.real);
            let n = left_matrix_wxyz(&a.dual) - right_matrix_wxyz(&b.dual);
            let mtm = m.tr_mul(&m);
            g_l += mtm + n.tr_mul(&n);
            g_r += mtm;
            c -= n.tr_mul(&m);
        }
        let degenerate = || Error::DegenerateMotion {
            reason: "the rotation axes do not span two directions (H_r of seed 000 eq. 30 has rank below 3); \
                     record motions that rotate about at least two different axes"
                .into(),
        };
        let g_l_inv = g_l.cholesky().ok_or_else(degenerate)?.inverse();
        let eig = SymmetricEigen::new(g_r);
        let mut order = [0usize, 1, 2, 3];
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let largest = eig.eigenvalues[order[0]];
        let third = eig.eigenvalues[order[2]];
        if third.is_nan() || third <= largest * RESOLVABLE {
            return Err(degenerate());
        }
        // Moore-Penrose: invert every eigenvalue above rounding (the fourth is rounding on exact
        // data, about the noise squared otherwise), in factored form (see the module docs).
        let mut scaled_v = Matrix4::zeros();
        let mut u = Matrix4::zeros();
        for (k, &i) in order.iter().enumerate().filter(|(_, &i)| eig.eigenvalues[i] > largest * RESOLVABLE) {
            let s = eig.eigenvalues[i].sqrt();
            let v = eig.eigenvectors.column(i) / s;
            u.set_column(k, &(c * v));
            scaled_v.set_column(k, &v);
        }
        let g_r_pinv = scaled_v * scaled_v.transpose();
        Ok(Self { g_l_inv, g_r_pinv, c, g_l, scaled_v, u })
    }

    /// Seed 000 eq. (32): `x_d = H_r^+ H_l x_r`.
    ///
    /// Applied as `sum_k (v_k / s_k) (u_k . q_r)`: the products `u_k . q_r` are small where `s_k`
    /// is, so no term is large and rounding stays at `eps` (module docs).
    pub fn dual_from_real(&self, q_r: &Vector4<f64>) -> Vector4<f64> {
        self.scaled_v * self.u.tr_mul(q_r)
    }

    /// Seed 000 eq. (33): `x_r = H_l^+ H_r x_d`.
    pub fn real_from_dual(&self, q_d: &Vector4<f64>) -> Vector4<f64> {
        self.g_l_inv * (self.c * q_d)
    }

    /// The unit dual quaternion of X for a real part `q_r` (eq. 32, then the corrected eq. 34).
    ///
    /// The dual part is recomputed from `q_r` so that the pair is consistent; at a fixed point
    /// this is the iteration's own `x_d` up to the eigenvalue (1 on exact data).
    pub fn unit_estimate(&self, q_r: &Vector4<f64>) -> Option<DualQuat> {
        DualQuat { real: from_vec4_wxyz(q_r), dual: from_vec4_wxyz(&self.dual_from_real(q_r)) }.normalized()
    }

    /// `C G_r^+ C^T = H_l^T H_r H_r^+ H_l`, formed as `U U^T` (module docs).
    fn projected_gram(&self) -> Matrix4<f64> {
        self.u * self.u.transpose()
    }

    /// `K = H_l^+ H_r H_r^+ H_l`, the iteration matrix.
    pub fn iteration_matrix(&self) -> Matrix4<f64> {
        self.g_l_inv * self.projected_gram()
    }

    /// The closed-form limit: the eigenvector of the largest eigenvalue of
    /// `C G_r^+ C^T v = lambda G_l v`, through the Cholesky factor `G_l = L L^T`.
    pub fn dominant_real_part(&self) -> Option<Vector4<f64>> {
        let chol = self.g_l.cholesky()?;
        let l = chol.l();
        let l_inv = l.try_inverse()?;
        let s = l_inv * self.projected_gram() * l_inv.transpose();
        let s = (s + s.transpose()) * 0.5;
        let eig = SymmetricEigen::new(s);
        let top = (0..4).max_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
        Some(l_inv.transpose() * eig.eigenvectors.column(top))
    }
}

/// Distance between two unit dual quaternions up to their common sign, with the dual part (half
/// the translation) in units of the data's length scale, so that the stopping rule means the
/// same in metres and in millimetres.
fn change(a: &DualQuat, b: &DualQuat, length: f64) -> f64 {
    let v = |q: &DualQuat| DualQuat { real: q.real, dual: q.dual / length }.to_vec8_wxyz();
    let (va, vb) = (v(a), v(b));
    (va - vb).norm().min((va + vb).norm())
}

/// The iterate collapsed to zero although the observability check passed: the iteration itself
/// failed (data that cannot determine X are refused before it starts).
fn no_estimate() -> Error {
    Error::internal("the Zhang iteration collapsed to zero")
}

/// The default start when no warm start is given: the basis quaternion whose image under K is
/// largest (the identity unless another basis direction dominates), so that the start is never
/// orthogonal to the dominant eigenvector by construction of the data.
fn default_start(k: &Matrix4<f64>) -> Vector4<f64> {
    let best = (0..4).max_by(|&i, &j| k.column(i).norm().total_cmp(&k.column(j).norm())).unwrap_or(0);
    let mut q = Vector4::zeros();
    q[best] = 1.0;
    q
}

struct Estimate {
    dq: DualQuat,
    iterations: Option<usize>,
    /// The unit dual quaternion after each iteration (translations in solver units).
    trace: Vec<DualQuat>,
}

fn iterate(normal: &Normal, options: &SolveOptions, length: f64) -> Result<Estimate> {
    let mut q_r = match options.initial_rotation {
        Some(r) => vec4_wxyz(r.quaternion()),
        None => default_start(&normal.iteration_matrix()),
    };
    let mut previous = normal.unit_estimate(&q_r).ok_or_else(no_estimate)?;
    let mut trace = Vec::new();
    let mut last_change = f64::INFINITY;
    for n in 1..=options.max_iterations {
        let q_d = normal.dual_from_real(&q_r); // eq. (32)
        q_r = normal.real_from_dual(&q_d); // eq. (33)
                                           // The paper rescales only at the end (eq. 34); the iterate shrinks by the eigenvalue (< 1)
                                           // each step, so it is renormalised here to keep long runs from underflowing. The direction,
                                           // which is all the estimate depends on, is unchanged.
        let norm = q_r.norm();
        if !norm.is_finite() || norm <= f64::MIN_POSITIVE {
            return Err(no_estimate());
        }
        q_r /= norm;
        let current = normal.unit_estimate(&q_r).ok_or_else(no_estimate)?;
        if options.keep_trace {
            trace.push(current);
        }
        last_change = change(&current, &previous, length);
        if last_change <= options.tolerance {
            return Ok(Estimate { dq: current, iterations: Some(n), trace });
        }
        previous = current;
    }
    Err(Error::NotConverged { iterations: options.max_iterations, change: last_change })
}

fn closed_form(normal: &Normal) -> Result<Estimate> {
    let q_r = normal.dominant_real_part().ok_or_else(no_estimate)?;
    let dq = normal.unit_estimate(&q_r).ok_or_else(no_estimate)?;
    Ok(Estimate { dq, iterations: None, trace: Vec::new() })
}

impl Solver for Zhang {
    fn solve(&self, motions: &[Motion], options: &SolveOptions) -> Result<Solution> {
        let length = super::length_scale(motions);
        let run = |pairs: &[(DualQuat, DualQuat)]| -> Result<Estimate> {
            let normal = Normal::new(pairs)?;
            if self.closed_form {
                closed_form(&normal)
            } else {
                iterate(&normal, options, length)
            }
        };
        let metric = |dq: &DualQuat| dq.to_isometry().ok_or_else(no_estimate);
        let estimate = solve_with_signs(motions, length, run, |e: &Estimate| metric(&e.dq))?;
        let x = metric(&estimate.dq)?;
        let trace = estimate.trace.iter().map(metric).collect::<Result<Vec<_>>>()?;
        Ok(Solution { iterations: estimate.iterations, trace, ..Solution::closed_form(x) })
    }
}
