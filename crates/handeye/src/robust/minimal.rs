//! The closed-form solution of `A X = X B` from two movements: RANSAC's hypothesis generator.
//!
//! Two movements with non-parallel rotation axes determine X (seed 001 sec. 4.2: `e = 2`).
//! - Rotation: `q_A q_X = q_X q_B` gives, per movement, the three linear equations
//!   `(a - b) w + [a + b]x v = 0` in `q_X = (w, v)`, with `a`, `b` the vector parts of `q_A`, `q_B`
//!   (Daniilidis 1999, eq. 31's rotation rows; seed 001 eq. 9). `q_X` is the null vector of the
//!   six stacked rows: the eigenvector of the smallest eigenvalue of their 4 x 4 normal matrix,
//!   found by inverse iteration from the symmetric TRIAD (which maps the unit axes' bisector
//!   `b_1 + b_2` onto `a_1 + a_2` and their difference onto `a_1 - a_2`: the frames
//!   `F = [u, v, u x v]` of those directions give `R_X = F_a F_b^T`). The rows weigh each
//!   movement by `sin(theta / 2)`, as Daniilidis' solver does, so a small rotation's noisy axis
//!   counts less than in the TRIAD alone.
//! - Translation: the least-squares solution of the stacked `(R_A_i - I) t_X = R_X t_B_i - t_A_i`
//!   (Tsai & Lenz 1989), through its 3 x 3 normal equations.
//!
//! It takes about a fifth of the instructions of the Daniilidis solver on the same two movements
//! (about 1,700 against 8,000 per sample, callgrind on `examples/profile_default 10 20 all`; that
//! solver forms and decomposes the whole 12 x 8 system). A hypothesis needs to be close, not optimal: the consensus
//! it finds is solved again by the chosen method. Its rotation's 90% error on two movements with
//! camera noise is about a third above that solver's (it ignores what the translations say about
//! the rotation; `noisy_movements_give_hypotheses_near_the_general_solvers` prints both), which
//! the consensus refit removes.

use crate::motion::Motion;
use nalgebra::{Isometry3, Matrix3, Matrix4, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3, Vector4};

/// One movement in the form the two-movement solution needs, computed once per RANSAC run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Prepared {
    /// Unit rotation axes of `A` and `B` (the angle taken in `[0, pi]`, so that the axes of a
    /// consistent pair point the same way).
    a: Vector3<f64>,
    b: Vector3<f64>,
    /// `q_A q_X - q_X q_B` as three rows acting on `q_X = (w, v)` (see the module's text).
    rows: nalgebra::Matrix3x4<f64>,
    ra_minus_i: Matrix3<f64>,
    ta: Vector3<f64>,
    tb: Vector3<f64>,
}

impl Prepared {
    /// `None` for a movement whose robot or camera rotation has no axis.
    pub(crate) fn new(m: &Motion) -> Option<Self> {
        // Vector parts with the angle in [0, pi] (w >= 0): sin(theta / 2) times the axis.
        let vector = |q: &UnitQuaternion<f64>| if q.w < 0.0 { -q.imag() } else { q.imag() };
        let (va, vb) = (vector(&m.a.rotation), vector(&m.b.rotation));
        let unit = |v: &Vector3<f64>| v.try_normalize(1e-12).filter(|u| u.iter().all(|x| x.is_finite()));
        let s = (va + vb).cross_matrix();
        Some(Self {
            a: unit(&va)?,
            b: unit(&vb)?,
            rows: nalgebra::Matrix3x4::from_columns(&[
                va - vb,
                s.column(0).into(),
                s.column(1).into(),
                s.column(2).into(),
            ]),
            ra_minus_i: m.a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity(),
            ta: m.a.translation.vector,
            tb: m.b.translation.vector,
        })
    }
}

/// The orthonormal frame `[u, v, u x v]` of `p + q` and `p - q` (unit `p`, `q`), or `None` when
/// they are (nearly) parallel.
fn frame(p: &Vector3<f64>, q: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let u = (p + q).try_normalize(1e-9)?;
    let d = p - q;
    // Exactly orthogonal for unit p and q; the projection removes rounding.
    let v = (d - u * u.dot(&d)).try_normalize(1e-9)?;
    Some(Matrix3::from_columns(&[u, v, u.cross(&v)]))
}

/// X from the two movements `m1`, `m2`, or `None` when they cannot determine it (parallel axes,
/// a translation system that is not positive definite, or a non-finite result).
pub(crate) fn solve_two(m1: &Prepared, m2: &Prepared) -> Option<Isometry3<f64>> {
    let triad = frame(&m1.a, &m2.a)? * frame(&m1.b, &m2.b)?.transpose();
    let start = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(triad));
    let normal: Matrix4<f64> = m1.rows.transpose() * m1.rows + m2.rows.transpose() * m2.rows;
    // Inverse iteration: the smallest eigenvalue is about the noise's square, the next about
    // sin^2(theta / 2), so two steps from the TRIAD's answer converge. The shift keeps the
    // factorisation defined for exact data (a singular matrix).
    let shifted = normal + Matrix4::identity() * (1e-14 * normal.trace()).max(f64::MIN_POSITIVE);
    let chol = shifted.cholesky()?;
    let mut q = Vector4::new(start.w, start.i, start.j, start.k);
    for _ in 0..INVERSE_STEPS {
        q = chol.solve(&q).try_normalize(0.0)?;
    }
    let rotation = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = rotation.to_rotation_matrix().into_inner();
    // sum (R_A - I)^T (R_A - I) t = sum (R_A - I)^T (R_X t_B - t_A).
    let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
    for m in [m1, m2] {
        let c = m.ra_minus_i;
        normal += c.transpose() * c;
        rhs += c.transpose() * (r * m.tb - m.ta);
    }
    let t = normal.cholesky()?.solve(&rhs);
    let x = Isometry3::from_parts(Translation3::from(t), rotation);
    (t.iter().all(|v| v.is_finite()) && rotation.coords.iter().all(|v| v.is_finite())).then_some(x)
}

/// Inverse-iteration steps of [`solve_two`]'s rotation.
const INVERSE_STEPS: usize = 2;

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn motion(a: Isometry3<f64>, x: &Isometry3<f64>) -> Motion {
        Motion { a, b: x.inverse() * a * x, from: 0, to: 1 }
    }

    #[test]
    fn two_exact_movements_give_x() {
        let x = Isometry3::new(Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.3, -0.7, 1.1));
        let a1 = Isometry3::new(Vector3::new(0.2, 0.1, -0.3), Vector3::new(0.6, 0.1, 0.0));
        let a2 = Isometry3::new(Vector3::new(-0.1, 0.3, 0.2), Vector3::new(-0.2, 0.5, 0.4));
        let (p1, p2) = (Prepared::new(&motion(a1, &x)).unwrap(), Prepared::new(&motion(a2, &x)).unwrap());
        let got = solve_two(&p1, &p2).unwrap();
        assert!((got.inverse() * x).rotation.angle() < 1e-12);
        assert!((got.translation.vector - x.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn parallel_axes_or_no_rotation_give_none() {
        let x = Isometry3::new(Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.3, -0.7, 1.1));
        let a1 = Isometry3::new(Vector3::new(0.2, 0.1, -0.3), Vector3::new(0.6, 0.0, 0.0));
        let a2 = Isometry3::new(Vector3::new(-0.1, 0.3, 0.2), Vector3::new(0.3, 0.0, 0.0));
        let (p1, p2) = (Prepared::new(&motion(a1, &x)).unwrap(), Prepared::new(&motion(a2, &x)).unwrap());
        assert!(solve_two(&p1, &p2).is_none());
        let still = Isometry3::new(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros());
        assert!(Prepared::new(&motion(still, &x)).is_none());
    }

    #[test]
    fn noisy_movements_give_hypotheses_near_the_general_solvers() {
        use crate::rng::Rng;
        use crate::solvers::{solve, Method, SolveOptions};
        let mut rng = Rng::new(7);
        let x = Isometry3::new(Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.3, -0.7, 1.1));
        let movement = |rng: &mut Rng| {
            let a = Isometry3::from_parts(
                Translation3::from(rng.normal_vector(0.2)),
                UnitQuaternion::from_scaled_axis(rng.normal_vector(0.5)),
            );
            Motion { a, b: crate::sim::perturb(&(x.inverse() * a * x), rng, 2e-3, 2e-3), from: 0, to: 1 }
        };
        let (mut ours, mut general) = (Vec::new(), Vec::new());
        while ours.len() < 2000 {
            let (m1, m2) = (movement(&mut rng), movement(&mut rng));
            let (Some(p1), Some(p2)) = (Prepared::new(&m1), Prepared::new(&m2)) else { continue };
            let (Some(h), Ok(d)) =
                (solve_two(&p1, &p2), solve(Method::Daniilidis, &[m1, m2], &SolveOptions::default()))
            else {
                continue;
            };
            let err = |y: &Isometry3<f64>| {
                ((y.inverse() * x).rotation.angle(), (y.translation.vector - x.translation.vector).norm())
            };
            ours.push(err(&h));
            general.push(err(&d.x));
        }
        let p90 = |v: &[(f64, f64)], pick: fn(&(f64, f64)) -> f64| {
            let mut v: Vec<f64> = v.iter().map(pick).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() * 9 / 10]
        };
        let (rot, trans) = (p90(&ours, |e| e.0) / p90(&general, |e| e.0), p90(&ours, |e| e.1) / p90(&general, |e| e.1));
        eprintln!("90% error over daniilidis' on the same two movements: rotation {rot:.2}x, translation {trans:.2}x");
        assert!(rot < 1.5 && trans < 1.5, "rotation {rot:.2}x, translation {trans:.2}x");
    }
}
