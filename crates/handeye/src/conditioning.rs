//! How well a set of motions conditions hand-eye calibration: the Gram matrix `T^T T` of the
//! Daniilidis system (seed 001 eq. 9, sec. 3.3), its singular values and seed 001's condition
//! number `sigma_1 / sigma_6` (sec. 4.1). The pair selection, the diagnostics and the reports read
//! them from here; the Daniilidis solver finds X in the null space of the same Gram matrix.
//!
//! Every function streams over its motions: the conditioning of millions of movements costs no
//! memory beyond the 8 x 8 sums.

// The per-motion quaternion sign rule is the solvers' (both seeds' rule, made robust near half
// turns); the conditioning must use the same one, or T would not be the system the solver solves.
use crate::geometry::DualQuat;
use crate::motion::signed_pair;
use crate::motion::Motion;
use nalgebra::{Matrix3, Matrix4, SMatrix, SymmetricEigen, Vector3};

/// `T^T T`, accumulated without forming T. Per motion the block's Gram matrix is
/// `[[P^T P + Q^T Q, Q^T P], [P^T Q, P^T P]]`, and with `P = [d, [s]x]`, `Q = [d', [s']x]`:
/// `P^T P = [[d.d, (d x s)^T], [d x s, |s|^2 I - s s^T]]`,
/// `Q^T P = [[d'.d, (d' x s)^T], [d x s', (s'.s) I - s s'^T]]`,
/// so only dot, cross and outer products of 3-vectors are summed (about 60 flops a motion).
pub(crate) fn gram(pairs: impl IntoIterator<Item = (DualQuat, DualQuat)>) -> SMatrix<f64, 8, 8> {
    /// Sums for `P^T P` (or `Q^T Q`): `d.d`, `d x s`, `|s|^2`, and `s s^T` (upper triangle).
    #[derive(Default, Clone, Copy)]
    struct Sums {
        dd: f64,
        dxs: [f64; 3],
        s2: f64,
        ss: [f64; 6], // xx, xy, xz, yy, yz, zz
    }
    fn add(acc: &mut Sums, d: &Vector3<f64>, s: &Vector3<f64>) {
        acc.dd += d.dot(d);
        let c = d.cross(s);
        acc.dxs[0] += c.x;
        acc.dxs[1] += c.y;
        acc.dxs[2] += c.z;
        acc.s2 += s.dot(s);
        acc.ss[0] += s.x * s.x;
        acc.ss[1] += s.x * s.y;
        acc.ss[2] += s.x * s.z;
        acc.ss[3] += s.y * s.y;
        acc.ss[4] += s.y * s.z;
        acc.ss[5] += s.z * s.z;
    }
    fn block(acc: &Sums) -> Matrix4<f64> {
        let [xx, xy, xz, yy, yz, zz] = acc.ss;
        let [cx, cy, cz] = acc.dxs;
        let n = acc.s2;
        Matrix4::new(
            acc.dd,
            cx,
            cy,
            cz, //
            cx,
            n - xx,
            -xy,
            -xz, //
            cy,
            -xy,
            n - yy,
            -yz, //
            cz,
            -xz,
            -yz,
            n - zz,
        )
    }
    let mut real = Sums::default();
    let mut dual = Sums::default();
    let (mut dpd, mut sps) = (0.0, 0.0);
    let (mut dpxs, mut dxsp) = (Vector3::zeros(), Vector3::zeros());
    let mut s_sp = Matrix3::zeros();
    for (a, b) in pairs {
        let (av, bv) = (a.real.imag(), b.real.imag());
        let (adv, bdv) = (a.dual.imag(), b.dual.imag());
        let (d, s) = (av - bv, av + bv);
        let (dp, sp) = (adv - bdv, adv + bdv);
        add(&mut real, &d, &s);
        add(&mut dual, &dp, &sp);
        dpd += dp.dot(&d);
        dpxs += dp.cross(&s);
        dxsp += d.cross(&sp);
        sps += sp.dot(&s);
        s_sp += s * sp.transpose();
    }
    let ptp = block(&real);
    let qtq = block(&dual);
    let m = Matrix3::identity() * sps - s_sp;
    let qtp = Matrix4::new(
        dpd,
        dpxs.x,
        dpxs.y,
        dpxs.z, //
        dxsp.x,
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)], //
        dxsp.y,
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)], //
        dxsp.z,
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
    );
    let mut g = SMatrix::<f64, 8, 8>::zeros();
    g.fixed_view_mut::<4, 4>(0, 0).copy_from(&(ptp + qtq));
    g.fixed_view_mut::<4, 4>(0, 4).copy_from(&qtp);
    g.fixed_view_mut::<4, 4>(4, 0).copy_from(&qtp.transpose());
    g.fixed_view_mut::<4, 4>(4, 4).copy_from(&ptp);
    g
}

/// The Gram matrix `T^T T` of [`crate::solvers::daniilidis::system_matrix`] (for tests and diagnostics).
pub fn system_gram(motions: &[Motion]) -> SMatrix<f64, 8, 8> {
    system_gram_of(motions)
}

/// [`system_gram`] of any sequence of motions, streamed (no per-motion storage: the condition
/// number of hundreds of thousands of candidate movements costs no memory).
pub fn system_gram_of<'a>(motions: impl IntoIterator<Item = &'a Motion>) -> SMatrix<f64, 8, 8> {
    gram(motions.into_iter().map(|m| signed_pair(m, 1.0).0))
}

/// Singular values of T, largest first (`sigma_1 / sigma_6` is seed 001's condition number).
pub fn singular_values(motions: &[Motion]) -> Vec<f64> {
    singular_values_of(motions)
}

/// [`singular_values`] of any sequence of motions, streamed.
pub fn singular_values_of<'a>(motions: impl IntoIterator<Item = &'a Motion>) -> Vec<f64> {
    let eig = SymmetricEigen::new(system_gram_of(motions));
    let mut v: Vec<f64> = eig.eigenvalues.iter().map(|l| l.max(0.0).sqrt()).collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v
}

/// `sigma_1 / sigma_6` of the Daniilidis system (seed 001 sec. 4.1) for the motions `indices`;
/// `f64::INFINITY` when there are none or `sigma_6 <= eps * sigma_1` (numerically rank < 6).
pub fn condition_number(motions: &[Motion], indices: &[usize]) -> f64 {
    if !indices.iter().any(|&k| k < motions.len()) {
        return f64::INFINITY;
    }
    let sv = singular_values_of(indices.iter().filter_map(|&k| motions.get(k)));
    match (sv.first(), sv.get(5)) {
        (Some(&s1), Some(&s6)) if s1.is_finite() && s6 > f64::EPSILON * s1 => s1 / s6,
        _ => f64::INFINITY,
    }
}
