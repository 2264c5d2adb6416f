//! Geometry: quaternion matrices and component orders, rotation checks and SO(3) exp/log,
//! SE(3) exp/log, dual quaternions and screw parameters.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use handeye::geometry::quat::{
    angle_between, from_vec4_wxyz, left_matrix_wxyz, quat_from_wxyz, quat_to_wxyz, quat_to_xyzw, right_matrix_wxyz,
    rotation_angle, vec4_wxyz,
};
use handeye::geometry::rotation::{checked_rotation, orthonormality_error, so3_exp, so3_log, RotationDefect};
use handeye::geometry::se3::{isometry, se3_exp, se3_log};
use handeye::geometry::{DualQuat, Screw};
use handeye::sim::Rng;
use nalgebra::{Isometry3, Matrix3, Quaternion, SVector, Translation3, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use std::f64::consts::PI;

fn random_quaternion(rng: &mut Rng) -> Quaternion<f64> {
    Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal())
}

/// A random twist with `|omega| = angle` and translation part ~ N(0, 0.5^2).
fn random_twist(rng: &mut Rng, angle: f64) -> Vector6<f64> {
    let omega = common::unit_vector(rng).into_inner() * angle;
    let rho = rng.normal_vector(0.5);
    Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z)
}

/// Both vec8 representations of a dual quaternion are equal up to the overall sign.
fn same_up_to_sign(a: &DualQuat, b: &DualQuat, tol: f64) -> bool {
    let (va, vb) = (a.to_vec8_wxyz(), b.to_vec8_wxyz());
    (va - vb).norm() <= tol || (va + vb).norm() <= tol
}

// ---------------------------------------------------------------- quaternions

#[test]
fn component_orders_wxyz_and_xyzw() {
    // quat_from_wxyz / quat_to_wxyz / quat_to_xyzw name the orders they use.
    let q = quat_from_wxyz(1.0, 2.0, 3.0, 4.0);
    assert_eq!((q.w, q.i, q.j, q.k), (1.0, 2.0, 3.0, 4.0));
    assert_eq!(quat_to_wxyz(&q), [1.0, 2.0, 3.0, 4.0]);
    assert_eq!(quat_to_xyzw(&q), [2.0, 3.0, 4.0, 1.0]);
    assert_eq!(vec4_wxyz(&q).as_slice(), &[1.0, 2.0, 3.0, 4.0]);
    assert_eq!(from_vec4_wxyz(&vec4_wxyz(&q)), q);
    // Semantic check: 90 deg about x is (cos 45, sin 45, 0, 0) in wxyz.
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI / 2.0);
    let h = (PI / 4.0).cos();
    let wxyz = quat_to_wxyz(rx.quaternion());
    let xyzw = quat_to_xyzw(rx.quaternion());
    for (got, want) in wxyz.iter().zip([h, h, 0.0, 0.0]) {
        assert!((got - want).abs() < 1e-15, "wxyz {wxyz:?}");
    }
    for (got, want) in xyzw.iter().zip([h, 0.0, 0.0, h]) {
        assert!((got - want).abs() < 1e-15, "xyzw {xyzw:?}");
    }
}

#[test]
fn hamilton_basis_products() {
    // i j = k (Hamilton, not JPL) through the left and right matrices.
    let i = quat_from_wxyz(0.0, 1.0, 0.0, 0.0);
    let j = quat_from_wxyz(0.0, 0.0, 1.0, 0.0);
    assert_eq!(left_matrix_wxyz(&i) * vec4_wxyz(&j), vec4_wxyz(&quat_from_wxyz(0.0, 0.0, 0.0, 1.0)));
    assert_eq!(right_matrix_wxyz(&j) * vec4_wxyz(&i), vec4_wxyz(&quat_from_wxyz(0.0, 0.0, 0.0, 1.0)));
}

proptest! {
    #![proptest_config(common::config(64))]

    /// L(p) q = p (x) q and R(q) p = p (x) q (nalgebra's Hamilton product), as wxyz vectors.
    #[test]
    fn left_and_right_matrices_are_hamilton_products(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let p = random_quaternion(&mut rng);
        let q = random_quaternion(&mut rng);
        let pq = vec4_wxyz(&(p * q));
        prop_assert!((left_matrix_wxyz(&p) * vec4_wxyz(&q) - pq).norm() < 1e-12);
        prop_assert!((right_matrix_wxyz(&q) * vec4_wxyz(&p) - pq).norm() < 1e-12);
    }

    /// angle_between(p, q) = angle_between(+-p, +-q) = acos((tr(R1^T R2) - 1) / 2).
    #[test]
    fn angle_between_is_sign_invariant_geodesic(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let (p, q) = (rng.rotation(), rng.rotation());
        let (pq, qq) = (*p.quaternion(), *q.quaternion());
        let angle = angle_between(&pq, &qq);
        prop_assert!((angle_between(&-pq, &qq) - angle).abs() < 1e-14);
        prop_assert!((angle_between(&pq, &-qq) - angle).abs() < 1e-14);
        prop_assert!((angle_between(&-pq, &-qq) - angle).abs() < 1e-14);
        let rel = p.to_rotation_matrix().matrix().transpose() * q.to_rotation_matrix().matrix();
        let from_trace = ((rel.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
        prop_assert!((angle - from_trace).abs() < 1e-6, "{angle} vs {from_trace}");
        prop_assert!((0.0..=PI).contains(&angle));
    }
}

// ---------------------------------------------------------------- rotations

#[test]
fn checked_rotation_accepts_exact_rotation_unchanged() {
    // An exact rotation passes through as the same matrix.
    let mut rng = Rng::new(1);
    for _ in 0..20 {
        let r = rng.rotation().to_rotation_matrix().into_inner();
        let q = checked_rotation(&r, 1e-2).unwrap();
        assert!((q.to_rotation_matrix().into_inner() - r).norm() < 1e-14);
    }
}

#[test]
fn checked_rotation_projects_small_perturbation() {
    // (I + [dv]x) R is accepted; its polar factor is exp(atan|dv| dv/|dv|) R, within |dv| of R.
    let mut rng = Rng::new(2);
    for _ in 0..20 {
        let r = rng.rotation();
        let dv = common::unit_vector(&mut rng).into_inner() * 0.03;
        let m = (Matrix3::identity() + handeye::geometry::quat::skew(&dv)) * r.to_rotation_matrix().into_inner();
        assert!(orthonormality_error(&m) > 1e-4, "the input must really be off SO(3)");
        let q = checked_rotation(&m, 1e-2).unwrap();
        let out = q.to_rotation_matrix().into_inner();
        assert!(orthonormality_error(&out) < 1e-12);
        assert!((out.determinant() - 1.0).abs() < 1e-12);
        let angle = angle_between(q.quaternion(), r.quaternion());
        assert!(angle <= 0.03, "angle {angle}");
        assert!((angle - 0.03f64.atan()).abs() < 1e-9, "angle {angle}");
        // and the correction is about dv itself
        let correction = so3_log(&(q * r.inverse()));
        assert!((correction - dv * (0.03f64.atan() / 0.03)).norm() < 1e-9);
    }
}

#[test]
fn checked_rotation_rejects_reflection() {
    // det -1 is a Reflection with the determinant reported.
    let r = Rng::new(3).rotation().to_rotation_matrix().into_inner();
    let m = r * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    match checked_rotation(&m, 1e-2) {
        Err(RotationDefect::Reflection { det }) => assert!((det + 1.0).abs() < 1e-12),
        other => panic!("expected Reflection, got {other:?}"),
    }
}

#[test]
fn checked_rotation_rejects_scaled_rotation() {
    // 1.1 R: |R^T R - I| = 0.21 sqrt(3), scale cbrt(det) = 1.1.
    let r = Rng::new(4).rotation().to_rotation_matrix().into_inner();
    match checked_rotation(&(r * 1.1), 1e-2) {
        Err(RotationDefect::NotOrthonormal { error, scale }) => {
            assert!((scale - 1.1).abs() < 1e-12, "scale {scale}");
            assert!((error - 0.21 * 3f64.sqrt()).abs() < 1e-12, "error {error}");
        }
        other => panic!("expected NotOrthonormal, got {other:?}"),
    }
}

#[test]
fn checked_rotation_rejects_non_finite() {
    // NaN and infinity anywhere are NotFinite.
    let mut m = Matrix3::identity();
    m[(1, 2)] = f64::NAN;
    assert_eq!(checked_rotation(&m, 1e-2), Err(RotationDefect::NotFinite));
    m[(1, 2)] = f64::INFINITY;
    assert_eq!(checked_rotation(&m, 1e-2), Err(RotationDefect::NotFinite));
}

#[test]
fn so3_round_trip_at_extreme_angles() {
    // so3_log(so3_exp(w)) = w for |w| = 1e-9 and |w| = pi - 1e-6.
    let mut rng = Rng::new(5);
    for angle in [1e-9, 1e-6, 1.0, PI - 1e-3, PI - 1e-6] {
        for _ in 0..10 {
            let w = common::unit_vector(&mut rng).into_inner() * angle;
            let back = so3_log(&so3_exp(&w));
            assert!((back - w).norm() <= 1e-12 * angle.max(1e-3), "angle {angle}: {back:?} vs {w:?}");
        }
    }
    assert_eq!(so3_log(&UnitQuaternion::identity()), Vector3::zeros());
}

proptest! {
    #![proptest_config(common::config(64))]

    /// so3_log(so3_exp(w)) = w for |w| in (0, pi).
    #[test]
    fn so3_log_inverts_exp(seed in any::<u64>(), angle in 1e-9..(PI - 1e-6)) {
        let w = common::unit_vector(&mut Rng::new(seed)).into_inner() * angle;
        let back = so3_log(&so3_exp(&w));
        prop_assert!((back - w).norm() < 1e-12, "{back:?} vs {w:?}");
    }

    /// so3_exp(so3_log(q)) = q (as rotations) and |so3_log(q)| <= pi.
    #[test]
    fn so3_exp_inverts_log(seed in any::<u64>()) {
        let q = Rng::new(seed).rotation();
        let w = so3_log(&q);
        prop_assert!(w.norm() <= PI + 1e-15);
        prop_assert!(angle_between(so3_exp(&w).quaternion(), q.quaternion()) < 1e-12);
    }
}

// ---------------------------------------------------------------- SE(3)

#[test]
fn se3_pure_translation() {
    // exp((rho, 0)) is the translation rho, and log of a translation is (t, 0).
    let rho = Vector3::new(0.3, -1.2, 2.5);
    let t = se3_exp(&Vector6::new(rho.x, rho.y, rho.z, 0.0, 0.0, 0.0));
    assert_eq!(t.rotation, UnitQuaternion::identity());
    assert!((t.translation.vector - rho).norm() < 1e-15);
    let xi = se3_log(&Isometry3::from_parts(Translation3::from(rho), UnitQuaternion::identity()));
    assert!((xi - Vector6::new(rho.x, rho.y, rho.z, 0.0, 0.0, 0.0)).norm() < 1e-15);
}

#[test]
fn se3_exp_of_rotation_about_offset_axis() {
    // rho = -omega x p rotates about the line through p: exp = (R, p - R p).
    let p = Vector3::new(1.0, 0.0, 0.0);
    let omega = Vector3::new(0.0, 0.0, PI / 2.0);
    let rho = -omega.cross(&p);
    let t = se3_exp(&Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z));
    assert!((t.translation.vector - Vector3::new(1.0, -1.0, 0.0)).norm() < 1e-15);
    assert!(angle_between(t.rotation.quaternion(), so3_exp(&omega).quaternion()) < 1e-15);
}

proptest! {
    #![proptest_config(common::config(64))]

    /// se3_exp(se3_log(T)) = T.
    #[test]
    fn se3_exp_inverts_log(seed in any::<u64>()) {
        let t = Rng::new(seed).isometry(0.5);
        let back = se3_exp(&se3_log(&t));
        prop_assert!(common::frobenius(&back, &t) < 1e-12);
    }

    /// se3_log(se3_exp(xi)) = xi for |omega| < pi - 0.1 (including the small-angle branch).
    #[test]
    fn se3_log_inverts_exp(seed in any::<u64>(), angle in prop_oneof![0.0..1e-6, 1e-6..(PI - 0.1)]) {
        let xi = random_twist(&mut Rng::new(seed), angle);
        let back = se3_log(&se3_exp(&xi));
        prop_assert!((back - xi).norm() < 1e-10, "{back:?} vs {xi:?}");
    }

    /// exp(xi) = exp(xi / 2) exp(xi / 2): exp is a one-parameter subgroup.
    #[test]
    fn se3_exp_is_one_parameter_subgroup(seed in any::<u64>(), angle in 0.0..(2.0 * PI)) {
        let xi = random_twist(&mut Rng::new(seed), angle);
        let half = se3_exp(&(xi * 0.5));
        prop_assert!(common::frobenius(&se3_exp(&xi), &(half * half)) < 1e-12);
    }
}

// ---------------------------------------------------------------- dual quaternions

#[test]
fn dual_quat_vec8_layout() {
    // to_vec8_wxyz is (q_r wxyz, q_d wxyz), and from_vec8_wxyz reads the same layout.
    let v = SVector::<f64, 8>::from_column_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    let dq = DualQuat::from_vec8_wxyz(&v);
    assert_eq!(dq.real, quat_from_wxyz(1.0, 2.0, 3.0, 4.0));
    assert_eq!(dq.dual, quat_from_wxyz(5.0, 6.0, 7.0, 8.0));
    assert_eq!(dq.to_vec8_wxyz(), v);
}

#[test]
fn dual_quat_of_translation() {
    // q_d = 1/2 t (x) q_r: for a pure translation (0, t/2).
    let t = Isometry3::translation(0.2, -0.4, 0.6);
    let dq = DualQuat::from_isometry(&t);
    assert_eq!(dq.real, Quaternion::identity());
    assert!((vec4_wxyz(&dq.dual) - nalgebra::Vector4::new(0.0, 0.1, -0.2, 0.3)).norm() < 1e-15);
}

#[test]
fn dual_quat_zero_real_part_has_no_transform() {
    // A zero real part cannot be normalised.
    let dq = DualQuat { real: Quaternion::new(0.0, 0.0, 0.0, 0.0), dual: Quaternion::new(1.0, 0.0, 0.0, 0.0) };
    assert!(dq.normalized().is_none());
    assert!(dq.to_isometry().is_none());
}

proptest! {
    #![proptest_config(common::config(64))]

    /// from_isometry(T).to_isometry() = T, and the result is a unit dual quaternion.
    #[test]
    fn dual_quat_round_trip(seed in any::<u64>()) {
        let t = Rng::new(seed).isometry(0.5);
        let dq = DualQuat::from_isometry(&t);
        prop_assert!((dq.real.norm() - 1.0).abs() < 1e-14);
        prop_assert!(handeye::geometry::quat::dot(&dq.real, &dq.dual).abs() < 1e-14);
        prop_assert!(common::frobenius(&dq.to_isometry().unwrap(), &t) < 1e-14);
    }

    /// dq(T1 T2) = +-dq(T1) dq(T2).
    #[test]
    fn dual_quat_product_composes(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let (t1, t2) = (rng.isometry(0.5), rng.isometry(0.5));
        let product = DualQuat::from_isometry(&t1).mul(&DualQuat::from_isometry(&t2));
        prop_assert!(same_up_to_sign(&DualQuat::from_isometry(&(t1 * t2)), &product, 1e-14));
        prop_assert!(common::frobenius(&product.to_isometry().unwrap(), &(t1 * t2)) < 1e-14);
    }

    /// dq(T)* = dq(T^-1), and dq(T) dq(T)* = 1.
    #[test]
    fn dual_quat_conjugate_is_inverse(seed in any::<u64>()) {
        let t = Rng::new(seed).isometry(0.5);
        let dq = DualQuat::from_isometry(&t);
        prop_assert!(common::frobenius(&dq.conjugate().to_isometry().unwrap(), &t.inverse()) < 1e-14);
        let one = dq.mul(&dq.conjugate()).to_vec8_wxyz();
        let mut identity = SVector::<f64, 8>::zeros();
        identity[0] = 1.0;
        prop_assert!((one - identity).norm() < 1e-14);
        prop_assert!(same_up_to_sign(&dq.neg(), &dq, 0.0));
        prop_assert_eq!(dq.neg().real, -dq.real);
    }

    /// normalized(3 (q_r + eps (q_d + 0.2 q_r))) = q_r + eps q_d: unit, orthogonal, same translation.
    #[test]
    fn dual_quat_normalized_recovers_unit(seed in any::<u64>()) {
        let t = Rng::new(seed).isometry(0.5);
        let unit = DualQuat::from_isometry(&t);
        let scaled = DualQuat { real: unit.real * 3.0, dual: (unit.dual + unit.real * 0.2) * 3.0 };
        let n = scaled.normalized().unwrap();
        prop_assert!((n.real.norm() - 1.0).abs() < 1e-14);
        prop_assert!(handeye::geometry::quat::dot(&n.real, &n.dual).abs() < 1e-14);
        prop_assert!((n.to_vec8_wxyz() - unit.to_vec8_wxyz()).norm() < 1e-14);
        let translation = (n.dual * n.real.conjugate() * 2.0).imag();
        prop_assert!((translation - t.translation.vector).norm() < 1e-14);
        prop_assert!(common::frobenius(&scaled.to_isometry().unwrap(), &t) < 1e-14);
    }

    /// from_vec8_wxyz(to_vec8_wxyz(q)) = q.
    #[test]
    fn dual_quat_vec8_round_trip(seed in any::<u64>()) {
        let dq = DualQuat::from_isometry(&Rng::new(seed).isometry(0.5));
        prop_assert_eq!(DualQuat::from_vec8_wxyz(&dq.to_vec8_wxyz()), dq);
    }
}

// ---------------------------------------------------------------- screws

#[test]
fn screw_of_pure_translation() {
    // Pure translation: angle 0, axis t/|t|, d = |t|, moment 0, pitch None.
    let t = Isometry3::translation(0.0, 3.0, 4.0);
    let s = Screw::from_isometry(&t);
    assert_eq!(s.angle, 0.0);
    assert!((s.translation_along_axis - 5.0).abs() < 1e-15);
    assert!((s.axis - Vector3::new(0.0, 0.6, 0.8)).norm() < 1e-15);
    assert_eq!(s.moment, Vector3::zeros());
    assert_eq!(s.pitch(), None);
    assert_eq!(Screw::from_isometry(&Isometry3::identity()).pitch(), None);
    assert_eq!(Screw::from_isometry(&Isometry3::identity()).axis, Vector3::z());
}

#[test]
fn screw_of_known_motion() {
    // 90 deg about the z-parallel line through (1, 0, 0), advancing 0.5: pitch 0.5 / (pi/2).
    let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0);
    let p = Vector3::new(1.0, 0.0, 0.0);
    let t = isometry(r, p - r * p + Vector3::new(0.0, 0.0, 0.5));
    let s = Screw::from_isometry(&t);
    assert!((s.angle - PI / 2.0).abs() < 1e-15);
    assert!((s.axis - Vector3::z()).norm() < 1e-15);
    assert!((s.point_on_axis() - p).norm() < 1e-15);
    assert!((s.pitch().unwrap() - 0.5 / (PI / 2.0)).abs() < 1e-15);
    assert!((s.moment - p.cross(&Vector3::z())).norm() < 1e-15);
}

proptest! {
    #![proptest_config(common::config(64))]

    /// T(x) = R (x - p) + p + d axis, with R = rot(axis, angle) and p = point_on_axis().
    #[test]
    fn screw_rebuilds_transform(seed in any::<u64>()) {
        let t = Rng::new(seed).isometry(0.5);
        let s = Screw::from_isometry(&t);
        prop_assert!((s.axis.norm() - 1.0).abs() < 1e-14);
        prop_assert!(s.axis.dot(&s.moment).abs() < 1e-12, "moment not perpendicular to axis");
        prop_assert!((0.0..=PI).contains(&s.angle));
        prop_assert!((s.angle - rotation_angle(t.rotation.quaternion())).abs() < 1e-15);
        let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(s.axis), s.angle);
        let p = s.point_on_axis();
        let rebuilt = isometry(r, p - r * p + s.axis * s.translation_along_axis);
        prop_assert!(common::frobenius(&rebuilt, &t) < 1e-9, "rebuilt {rebuilt} vs {t}");
        prop_assert!((s.pitch().unwrap() - s.translation_along_axis / s.angle).abs() < 1e-15);
    }

    /// Screw congruence: Y T Y^-1 has the angle and translation along the axis of T, and the
    /// axis rotated by Y.
    #[test]
    fn screw_is_invariant_under_conjugation(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let (t, y) = (rng.isometry(0.5), rng.isometry(0.5));
        let (s, c) = (Screw::from_isometry(&t), Screw::from_isometry(&(y * t * y.inverse())));
        prop_assert!((s.angle - c.angle).abs() < 1e-9);
        prop_assert!((s.translation_along_axis - c.translation_along_axis).abs() < 1e-9);
        prop_assert!((y.rotation * s.axis - c.axis).norm() < 1e-9);
        let mapped = y * nalgebra::Point3::from(s.point_on_axis());
        let offset = mapped.coords - c.point_on_axis();
        prop_assert!(offset.cross(&c.axis).norm() < 1e-9, "Y maps the axis line onto the conjugate's");
    }
}

/// se3_exp against an independent computation, the matrix exponential of the 4x4 twist
/// `[[omega]x, rho; 0, 0]` (round trips alone would hide an error shared by exp and log),
/// including angles around the series switch where cancellation once cost 1e-10.
#[test]
fn se3_exp_matches_the_matrix_exponential() {
    use handeye::geometry::quat::skew;
    use handeye::geometry::se3::se3_exp;
    use nalgebra::{Matrix4, Vector3, Vector6};
    let mut rng = handeye::sim::Rng::new(77);
    for angle in [0.0, 1e-9, 1e-6, 5e-5, 1e-4, 1.5e-4, 1e-3, 0.3, 2.0, 3.1] {
        for _ in 0..20 {
            let axis = rng.normal_vector(1.0).normalize();
            let omega: Vector3<f64> = axis * angle;
            let rho = rng.normal_vector(1.0);
            let mut twist = Matrix4::zeros();
            twist.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&omega));
            twist.fixed_view_mut::<3, 1>(0, 3).copy_from(&rho);
            let reference = twist.exp();
            let xi = Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z);
            let err = (se3_exp(&xi).to_homogeneous() - reference).norm();
            assert!(err < 1e-13, "angle {angle}: |exp - expm| = {err:e}");
        }
    }
}
