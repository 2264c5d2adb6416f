#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use handeye::geometry::quat::skew;
use handeye::geometry::se3::isometry;
use handeye::sim::Rng;
use handeye::solvers::{solve, Method, SolveOptions};
use handeye::{Error, Motion};
use nalgebra::{Isometry3, Matrix3, Unit, UnitQuaternion, Vector3};

fn nearest_rotation(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_matrix(m)
}

fn paper_x() -> Isometry3<f64> {
    let r = Matrix3::new(0.7436, -0.6667, -0.0513, -0.3590, -0.3333, -0.8718, 0.5641, 0.6667, -0.4872);
    isometry(nearest_rotation(&r), Vector3::new(0.7822, 0.1513, -0.4811))
}

fn unit(rng: &mut Rng) -> Unit<Vector3<f64>> {
    loop {
        let v = rng.normal_vector(1.0);
        if v.norm() > 1e-3 {
            return Unit::new_normalize(v);
        }
    }
}

/// Seed 000's simulation (as benchmarks/seed000_table1.py): the paper's X, 5 motions with t_A
/// uniform in a 0.25 m cube and R_A by up to 90 deg, B = X^-1 A X, then dR = I + [dv x]
/// (|dv| uniform below 0.035 `scale`, projected to SO(3)) on the left of R_A and R_B and
/// N(0, (0.002 `scale`)^2) on every translation component.
fn paper_motions(seed: u64, n: usize, scale: f64) -> (Vec<Motion>, Isometry3<f64>) {
    let mut rng = Rng::new(seed);
    let x = paper_x();
    let motions = (0..n)
        .map(|k| {
            let axis = unit(&mut rng);
            let angle = rng.uniform() * std::f64::consts::FRAC_PI_2;
            let t = (Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vector3::repeat(0.5)) * 0.25;
            let a = isometry(UnitQuaternion::from_axis_angle(&axis, angle), t);
            let b = x.inverse() * a * x;
            let mut noisy = |m: &Isometry3<f64>| {
                let dv = unit(&mut rng).into_inner() * (rng.uniform() * 0.035 * scale);
                let dr = nearest_rotation(&(Matrix3::identity() + skew(&dv)));
                let dt = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * (0.002 * scale);
                isometry(dr * m.rotation, m.translation.vector + dt)
            };
            let (a, b) = (noisy(&a), noisy(&b));
            Motion { a, b, from: k, to: k }
        })
        .collect();
    (motions, x)
}

#[test]
#[ignore]
fn dump() {
    use std::fmt::Write;
    let out_path = std::env::var("ZH_OUT").unwrap();
    let mut out = String::new();
    let mut record = |name: &str, r: handeye::Result<handeye::Solution>| match r {
        Ok(s) => {
            let q = handeye::geometry::DualQuat::from_isometry(&s.x).to_vec8_wxyz();
            let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
            let q: Vec<String> = q.iter().map(|v| format!("{:.17e}", v * sign)).collect();
            writeln!(out, "{name} ok {} {}", s.iterations.map_or(0, |n| n), q.join(" ")).unwrap();
        }
        Err(Error::NotConverged { change, .. }) => writeln!(out, "{name} nc {change:e}").unwrap(),
        Err(e) => writeln!(out, "{name} err {e}").unwrap(),
    };
    for scale in [1.0, 0.1, 0.01, 0.001, 0.0001, 0.0] {
        for seed in 0..200 {
            let (m, _x) = paper_motions(seed, 5, scale);
            for method in [Method::Zhang, Method::ZhangClosedForm, Method::Daniilidis] {
                record(&format!("paper {scale} {seed} {method}"), solve(method, &m, &SolveOptions::default()));
            }
            let x0 = SolveOptions { initial_rotation: Some(UnitQuaternion::identity()), ..SolveOptions::default() };
            record(&format!("paperx0 {scale} {seed} zhang"), solve(Method::Zhang, &m, &x0));
        }
    }
    for noise in [0.002, 2e-5, 2e-6, 0.0] {
        for seed in 0..40u64 {
            for setup in [handeye::Setup::EyeInHand, handeye::Setup::EyeToHand] {
                let rig = handeye::sim::exact_rig(seed, 12, setup);
                let mut rng = Rng::new(seed.wrapping_add(1000));
                let cam: Vec<_> =
                    rig.camera_t_target.iter().map(|t| handeye::sim::perturb(t, &mut rng, noise, noise)).collect();
                let m =
                    handeye::motion::motions_from_poses(&rig.base_t_flange, &cam, setup, handeye::PairSelection::All)
                        .unwrap();
                for method in [Method::Zhang, Method::ZhangClosedForm, Method::Daniilidis] {
                    record(
                        &format!("rig {noise} {seed} {setup} {method}"),
                        solve(method, &m, &SolveOptions::default()),
                    );
                }
            }
        }
    }
    std::fs::write(out_path, out).unwrap();
}

#[test]
#[ignore]
fn explore() {
    for scale in [1.0, 0.1, 0.01, 0.001, 0.0] {
        let mut ok = 0;
        let mut its = Vec::new();
        for seed in 0..100 {
            let (m, _x) = paper_motions(seed, 5, scale);
            match solve(Method::Zhang, &m, &SolveOptions::default()) {
                Ok(s) => {
                    ok += 1;
                    its.push(s.iterations.unwrap());
                }
                Err(Error::NotConverged { change, .. }) => {
                    if seed < 3 {
                        println!("seed {seed} change {change:e}");
                    }
                }
                Err(e) => panic!("{e}"),
            }
        }
        its.sort();
        println!(
            "scale {scale}: {ok}/100 converged, iterations median {:?} max {:?}",
            its.get(its.len() / 2),
            its.last()
        );
    }
}

#[test]
#[ignore]
fn diagnose() {
    use handeye::geometry::quat::{left_matrix_wxyz, right_matrix_wxyz};
    use handeye::geometry::DualQuat;
    use handeye::solvers::zhang::Normal;
    use nalgebra::{Matrix4, SymmetricEigen, Vector4};
    for scale in [0.01, 0.001] {
        let (m, _x) = paper_motions(1, 5, scale);
        let pairs: Vec<(DualQuat, DualQuat)> = m
            .iter()
            .map(|m| {
                let a = DualQuat::from_isometry(&m.a);
                let b = DualQuat::from_isometry(&m.b);
                if a.real.w * b.real.w < 0.0 {
                    (a, b.neg())
                } else {
                    (a, b)
                }
            })
            .collect();
        let normal = Normal::new(&pairs).unwrap();
        let mut g_r = Matrix4::zeros();
        for (a, b) in &pairs {
            let mm = left_matrix_wxyz(&a.real) - right_matrix_wxyz(&b.real);
            g_r += mm.tr_mul(&mm);
        }
        let eig = SymmetricEigen::new(g_r);
        println!("scale {scale}: eigenvalues {:?}", eig.eigenvalues.as_slice());
        // factored: x_d = sum v_i (u_i . q) / sqrt(l_i), u_i = C v_i / sqrt(l_i)
        let lmax = eig.eigenvalues.max();
        let factored = |q: &Vector4<f64>| -> Vector4<f64> {
            let mut xd = Vector4::zeros();
            for i in 0..4 {
                let l = eig.eigenvalues[i];
                if l > lmax * 1e-14 {
                    let v = eig.eigenvectors.column(i).into_owned();
                    let u = normal.c * v / l.sqrt();
                    xd += v * (u.dot(q) / l.sqrt());
                }
            }
            xd
        };
        for (name, dense) in [("dense", true), ("factored", false)] {
            let mut q = Vector4::new(1.0, 0.0, 0.0, 0.0);
            let mut prev: Option<nalgebra::SVector<f64, 8>> = None;
            let mut line = String::new();
            for _ in 0..60 {
                let xd = if dense { normal.dual_from_real(&q) } else { factored(&q) };
                q = normal.real_from_dual(&xd);
                q /= q.norm();
                let xd = if dense { normal.dual_from_real(&q) } else { factored(&q) };
                let dq = DualQuat {
                    real: handeye::geometry::quat::from_vec4_wxyz(&q),
                    dual: handeye::geometry::quat::from_vec4_wxyz(&xd),
                }
                .normalized()
                .unwrap();
                let mut v = dq.to_vec8_wxyz();
                for k in 4..8 {
                    v[k] /= 0.12;
                }
                if let Some(p) = prev {
                    let c: f64 = (v - p).norm().min((v + p).norm());
                    line += &format!("{c:.1e} ");
                }
                prev = Some(v);
            }
            println!("{name}: {line}");
        }
    }
}

#[test]
#[ignore]
fn sweep() {
    // translation scale, noise scale, max rotation
    for &tscale in &[1e-3, 1.0, 1e3] {
        for &noise in &[1.0, 1e-2, 1e-4, 0.0] {
            for &maxrot in &[0.3, 1.57, 3.0] {
                let mut ok = 0;
                let mut nc = 0;
                let mut other = 0;
                let mut its = vec![];
                for seed in 0..100u64 {
                    let mut rng = Rng::new(seed);
                    let x = isometry(rng.rotation(), rng.normal_vector(0.2 * tscale));
                    let ms: Vec<Motion> = (0..6)
                        .map(|k| {
                            let axis = unit(&mut rng);
                            let a = isometry(
                                UnitQuaternion::from_axis_angle(&axis, rng.uniform() * maxrot),
                                rng.normal_vector(0.1 * tscale),
                            );
                            let b = x.inverse() * a * x;
                            let dr = UnitQuaternion::from_scaled_axis(rng.normal_vector(0.002 * noise));
                            let b = isometry(
                                dr * b.rotation,
                                b.translation.vector + rng.normal_vector(0.002 * noise * tscale),
                            );
                            Motion { a, b, from: k, to: k }
                        })
                        .collect();
                    match solve(Method::Zhang, &ms, &SolveOptions { max_iterations: 1000, ..SolveOptions::default() }) {
                        Ok(s) => {
                            ok += 1;
                            its.push(s.iterations.unwrap());
                        }
                        Err(Error::NotConverged { .. }) => nc += 1,
                        Err(_) => other += 1,
                    }
                }
                its.sort();
                println!(
                    "t {tscale:e} noise {noise:e} maxrot {maxrot}: ok {ok} nc {nc} other {other} median {:?} max {:?}",
                    its.get(its.len() / 2),
                    its.last()
                );
            }
        }
    }
}

#[test]
#[ignore]
fn slow() {
    for &spread in &[0.1, 0.03, 0.01, 0.003, 0.001] {
        let mut line = String::new();
        for seed in 0..10u64 {
            let mut rng = Rng::new(seed);
            let x = paper_x();
            let ms: Vec<Motion> = (0..5)
                .map(|k| {
                    let axis = Unit::new_normalize(Vector3::z() + rng.normal_vector(spread));
                    let a = isometry(
                        UnitQuaternion::from_axis_angle(&axis, 0.5 + rng.uniform()),
                        (Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vector3::repeat(0.5)) * 0.25,
                    );
                    let b = x.inverse() * a * x;
                    let b = isometry(
                        UnitQuaternion::from_scaled_axis(rng.normal_vector(1e-5)) * b.rotation,
                        b.translation.vector + rng.normal_vector(1e-5),
                    );
                    Motion { a, b, from: k, to: k }
                })
                .collect();
            match solve(Method::Zhang, &ms, &SolveOptions::default()) {
                Ok(s) => line += &format!("ok{} ", s.iterations.unwrap()),
                Err(Error::NotConverged { change, .. }) => line += &format!("nc({change:.0e}) "),
                Err(e) => line += &format!("err({}) ", &e.to_string()[..10]),
            }
        }
        println!("spread {spread}: {line}");
    }
}
