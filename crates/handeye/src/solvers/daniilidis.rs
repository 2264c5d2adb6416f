//! Daniilidis' dual-quaternion method (K. Daniilidis, "Hand-eye calibration using dual
//! quaternions", IJRR 18(3), 1999; summarised in seed 001 sec. 3.3).
//!
//! Each motion pair gives six linear equations in the 8-vector `(q_r, q_d)` of X (Daniilidis
//! eq. 31, seed 001 eq. 9). For n motions the `6n x 8` matrix T has rank 6 when at least two
//! rotation axes differ, so its null space is two-dimensional, spanned by `v7, v8`; the unit
//! dual-quaternion constraints `|q_r| = 1`, `q_r . q_d = 0` fix `x = l1 v7 + l2 v8` (eqs. 34-35).

use super::{signed_pairs, solve_with_signs, Solution, SolveOptions, Solver};
use crate::conditioning::gram;
use crate::error::{Error, Result};
use crate::geometry::quat::skew;
use crate::geometry::DualQuat;
use crate::motion::Motion;
use nalgebra::{DMatrix, Matrix2, SMatrix, SVector, SymmetricEigen};

/// The method; stateless.
#[derive(Debug, Clone, Copy, Default)]
pub struct Daniilidis;

type Block3x4 = SMatrix<f64, 3, 4>;

/// The two 3x4 pieces of one motion's 6x8 block `[[P, 0], [Q, P]]` (Daniilidis eq. 31):
/// `P = [a - b, [a + b]x]` from the real parts' vectors, `Q = [a' - b', [a' + b']x]` from the
/// dual parts' vectors, acting on quaternions in wxyz order.
fn blocks(a: &DualQuat, b: &DualQuat) -> (Block3x4, Block3x4) {
    let piece = |u: nalgebra::Vector3<f64>, v: nalgebra::Vector3<f64>| {
        let mut m = Block3x4::zeros();
        m.fixed_view_mut::<3, 1>(0, 0).copy_from(&(u - v));
        m.fixed_view_mut::<3, 3>(0, 1).copy_from(&skew(&(u + v)));
        m
    };
    (piece(a.real.imag(), b.real.imag()), piece(a.dual.imag(), b.dual.imag()))
}

/// One motion's 6x8 block of T; `block * (q_r, q_d) = 0` for the true X when `a x = x b`.
pub fn motion_block(a: &DualQuat, b: &DualQuat) -> SMatrix<f64, 6, 8> {
    let (p, q) = blocks(a, b);
    let mut s = SMatrix::<f64, 6, 8>::zeros();
    s.fixed_view_mut::<3, 4>(0, 0).copy_from(&p);
    s.fixed_view_mut::<3, 4>(3, 0).copy_from(&q);
    s.fixed_view_mut::<3, 4>(3, 4).copy_from(&p);
    s
}

/// The full `6n x 8` matrix T of seed 001 eq. (9), with the crate's sign rule applied.
pub fn system_matrix(motions: &[Motion]) -> DMatrix<f64> {
    let pairs = signed_pairs(motions, 1.0).pairs;
    let mut t = DMatrix::zeros(6 * pairs.len(), 8);
    for (k, (a, b)) in pairs.iter().enumerate() {
        t.view_mut((6 * k, 0), (6, 8)).copy_from(&motion_block(a, b));
    }
    t
}

/// An orthonormal basis of the two-dimensional eigenspace of the smallest eigenvalues of the
/// symmetric positive semi-definite `g`, by subspace inverse iteration (Golub and Van Loan,
/// sec. 8.2). Each step shrinks the error by `(l7 + mu) / (l6 + mu)`, a factor of about
/// `noise^2` on calibration data, so two or three steps reach rounding; a full eigendecomposition
/// takes over when the gap is too small for that.
fn null_space(g: &SMatrix<f64, 8, 8>) -> (SVector<f64, 8>, SVector<f64, 8>) {
    let scale = g.trace().max(f64::MIN_POSITIVE);
    let shifted = g + SMatrix::<f64, 8, 8>::identity() * (scale * 1e-13);
    if let Some(chol) = shifted.cholesky() {
        // A fixed, generic start: no structure of the problem can make it orthogonal to the answer.
        let mut y = SMatrix::<f64, 8, 2>::from_column_slice(&[
            0.61, -0.29, 0.43, 0.17, -0.53, 0.37, -0.11, 0.23, //
            -0.19, 0.47, 0.31, -0.59, 0.13, 0.41, -0.67, 0.07,
        ]);
        orthonormalize(&mut y);
        let mut previous_move = 1.0;
        for _ in 0..12 {
            let mut z = chol.solve(&y);
            orthonormalize(&mut z);
            let moved = (z - y * (y.transpose() * z)).norm();
            y = z;
            // Linear convergence: the next step would move by about moved^2 / previous_move.
            if moved < 1e-14 || moved * moved < 1e-16 * previous_move {
                return (y.column(0).into_owned(), y.column(1).into_owned());
            }
            previous_move = moved;
        }
    }
    let eig = SymmetricEigen::new(*g);
    let mut order: Vec<usize> = (0..8).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    (eig.eigenvectors.column(order[1]).into_owned(), eig.eigenvectors.column(order[0]).into_owned())
}

/// Gram-Schmidt on the two columns (twice, for orthogonality to rounding).
fn orthonormalize(y: &mut SMatrix<f64, 8, 2>) {
    for _ in 0..2 {
        let c0 = y.column(0).normalize();
        let c1 = y.column(1) - c0 * c0.dot(&y.column(1));
        y.set_column(0, &c0);
        y.set_column(1, &c1.normalize());
    }
}

/// Picks `(l1, l2)` with `(l1 u1 + l2 u2) . (l1 v1 + l2 v2) = 0` (Daniilidis eq. 34) and
/// `|l1 u1 + l2 u2| = 1` (eq. 35), taking of the two roots the one with the larger `|q_r|`
/// before scaling, as Daniilidis does. The quadratic form is diagonalised instead of divided by
/// its leading coefficient, which may vanish; noise that leaves no real root (rare) is met by the
/// nearest direction, the eigenvector of the smaller-magnitude eigenvalue.
fn null_space_combination(v7: &SVector<f64, 8>, v8: &SVector<f64, 8>) -> Option<(f64, f64)> {
    let (u1, d1) = (v7.fixed_rows::<4>(0), v7.fixed_rows::<4>(4));
    let (u2, d2) = (v8.fixed_rows::<4>(0), v8.fixed_rows::<4>(4));
    let cross = 0.5 * (u1.dot(&d2) + u2.dot(&d1));
    let dual_form = Matrix2::new(u1.dot(&d1), cross, cross, u2.dot(&d2));
    let real_form = Matrix2::new(u1.dot(&u1), u1.dot(&u2), u1.dot(&u2), u2.dot(&u2));
    let eig = SymmetricEigen::new(dual_form);
    let (lo, hi) = if eig.eigenvalues[0] <= eig.eigenvalues[1] { (0, 1) } else { (1, 0) };
    let (e_lo, e_hi) = (eig.eigenvectors.column(lo).into_owned(), eig.eigenvectors.column(hi).into_owned());
    let (d_lo, d_hi) = (eig.eigenvalues[lo], eig.eigenvalues[hi]);
    let candidates: Vec<nalgebra::Vector2<f64>> = if d_lo <= 0.0 && d_hi >= 0.0 {
        if d_hi == 0.0 {
            vec![e_hi]
        } else {
            let phi = (-d_lo / d_hi).sqrt().atan();
            vec![e_lo * phi.cos() + e_hi * phi.sin(), e_lo * phi.cos() - e_hi * phi.sin()]
        }
    } else if d_lo.abs() <= d_hi.abs() {
        vec![e_lo]
    } else {
        vec![e_hi]
    };
    let best =
        candidates.into_iter().map(|l| ((l.transpose() * real_form * l)[0], l)).max_by(|x, y| x.0.total_cmp(&y.0))?;
    (best.0 > 0.0 && best.0.is_finite()).then(|| {
        let s = 1.0 / best.0.sqrt();
        (best.1[0] * s, best.1[1] * s)
    })
}

/// Solves one sign assignment: X's dual quaternion from the null space of T.
fn solve_signed(pairs: &[(DualQuat, DualQuat)]) -> Result<DualQuat> {
    let (v7, v8) = null_space(&gram(pairs.iter().copied()));
    let (l1, l2) = null_space_combination(&v7, &v8).ok_or_else(|| Error::DegenerateMotion {
        reason: "the null space of the Daniilidis system holds no unit dual quaternion; \
                 the motions are inconsistent or degenerate"
            .into(),
    })?;
    Ok(DualQuat::from_vec8_wxyz(&(v7 * l1 + v8 * l2)))
}

impl Solver for Daniilidis {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let dq = solve_with_signs(motions, super::length_scale(motions), solve_signed, to_isometry)?;
        Ok(Solution::closed_form(to_isometry(&dq)?))
    }
}

fn to_isometry(dq: &DualQuat) -> Result<nalgebra::Isometry3<f64>> {
    dq.to_isometry().ok_or_else(|| Error::DegenerateMotion { reason: "the solution has no rotation part".into() })
}
