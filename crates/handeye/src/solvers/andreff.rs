//! Andreff, Horaud and Espiau, "On-line hand-eye calibration", 3DIM 1999, and "Robot hand-eye
//! calibration using structure-from-motion", IJRR 20(3), 2001 (sec. 3, the linear formulation).
//!
//! With row-major `vec` (`vec(A M B) = (A (x) B^T) vec(M)`), `A X = X B` becomes one linear
//! system in `z = (vec R_X, t_X)` (their eq. 10, twelve rows per motion):
//!
//! ```text
//! [ I_9 - R_A (x) R_B      0      ] [vec R_X]   [ 0  ]
//! [ I_3 (x) t_B^T      I_3 - R_A  ] [  t_X  ] = [ t_A]
//! ```
//!
//! The rotation rows are homogeneous, so the joint solve gives `vec R_X` scaled by whatever scale
//! the camera translations `t_B` carry: `andreff_scale` (structure from motion) returns that
//! scale, `andreff` (metric camera) takes it as 1. Either way the 3x3 block is projected onto
//! SO(3), as OpenCV does.
//!
//! **Weighting.** The rotation rows are dimensionless and the translation rows carry lengths, so
//! their relative weight decides how much the rotation is taken from the translations. OpenCV
//! solves in the caller's units (a result that changes with the unit). A fixed rescaling by the
//! data's mean translations (an earlier version) helped where the translations are long against
//! their noise and was about 9x less accurate than OpenCV where they are short. Here each block
//! is weighted by the inverse of its own noise level, estimated from its residuals
//! ([`noise_levels`]): per motion the nine rotation residuals carry three degrees of freedom
//! (`R_X - R_A R_X R_B^T` is a small rotation's skew matrix times `R_X`) and the three
//! translation residuals three, so both are measured per degree of freedom. Starting from the
//! rotation rows alone (no weight needed) and re-weighting until the weight settles (a few
//! passes), the result is unit-free and, on every rig of benchmarks/classical_parity.py, within
//! 10% of OpenCV's ANDREFF or better.
//!
//! **Translation.** The joint solve leaves the 3x3 block free, and its translation absorbs the
//! block's departure from a rotation (its scale above all, which the homogeneous rotation rows
//! pull towards zero the more they weigh). So once the rotation is projected, the translation
//! (with `andreff_scale`, also the scale) is fitted again with the rotation fixed, by the same
//! translation rows: the step of Tsai and Lenz (eq. 15). For `andreff` the scale stays 1 unless
//! the rows reject a metric camera ([`fit_translation`]); then, like the joint system, it returns
//! the translation of the free-scale fit, so that a camera in other units still gives a metric X.
//!
//! Where the joint system is singular because the robot translations carry no scale (pure
//! rotations about the flange origin), `andreff` keeps the rotation of the rotation rows alone,
//! and `andreff_scale` reports that the scale is undetermined.

use super::translation::translation_least_squares;
use super::{Solution, SolveOptions, Solver};
use crate::error::{Error, Result};
use crate::geometry::rotation::nearest_rotation;
use crate::geometry::se3::isometry;
use crate::motion::Motion;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3, Vector4};

/// The method; `free_scale` selects `andreff_scale`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Andreff {
    /// Treat the camera translation scale as unknown and return it.
    pub free_scale: bool,
}

/// Re-weighting passes at most; the weight usually settles within 2-4.
const MAX_REWEIGHTS: usize = 10;
/// The weight has settled when it changes by less than this fraction.
const WEIGHT_SETTLED: f64 = 1e-3;
/// Bounds of the translation rows' weight times the data's length scale, which keep the joint
/// system from losing either block where one of them fits exactly (noise-free data).
const WEIGHT_BOUNDS: (f64, f64) = (1e-6, 1e6);

/// The twelve rows of one motion: `(matrix, right-hand side)` (eq. 10), translations as given.
pub fn motion_rows(m: &Motion) -> (SMatrix<f64, 12, 12>, SVector<f64, 12>) {
    let ra = m.a.rotation.to_rotation_matrix().into_inner();
    let rb = m.b.rotation.to_rotation_matrix().into_inner();
    let tb = m.b.translation.vector;
    let mut k = SMatrix::<f64, 12, 12>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            for p in 0..3 {
                for q in 0..3 {
                    // (R_A (x) R_B)[(3i + p), (3j + q)] = R_A[i, j] R_B[p, q]
                    k[(3 * i + p, 3 * j + q)] = -ra[(i, j)] * rb[(p, q)];
                }
            }
        }
    }
    for d in 0..9 {
        k[(d, d)] += 1.0;
    }
    for i in 0..3 {
        for q in 0..3 {
            k[(9 + i, 3 * i + q)] = tb[q]; // I_3 (x) t_B^T
            k[(9 + i, 9 + q)] = -ra[(i, q)];
        }
        k[(9 + i, 9 + i)] += 1.0; // I_3 - R_A
    }
    let mut rhs = SVector::<f64, 12>::zeros();
    rhs.fixed_rows_mut::<3>(9).copy_from(&m.a.translation.vector);
    (k, rhs)
}

/// The normal equations of the rotation rows and of the translation rows, apart, so that any
/// weighting of the two is a sum: `(rotation, translation, translation right-hand side)`.
struct NormalEquations {
    rotation: SMatrix<f64, 12, 12>,
    translation: SMatrix<f64, 12, 12>,
    rhs: SVector<f64, 12>,
}

impl NormalEquations {
    fn new(motions: &[Motion]) -> Self {
        let mut out = Self { rotation: SMatrix::zeros(), translation: SMatrix::zeros(), rhs: SVector::zeros() };
        for m in motions {
            let (k, b) = motion_rows(m);
            let rot = k.fixed_view::<9, 12>(0, 0);
            let trans = k.fixed_view::<3, 12>(9, 0);
            out.rotation += rot.tr_mul(&rot);
            out.translation += trans.tr_mul(&trans);
            out.rhs += trans.tr_mul(&b.fixed_rows::<3>(9));
        }
        out
    }

    /// Solves with the translation rows weighted by `weight` against the rotation rows; refuses
    /// a system singular to rounding.
    fn solve(&self, weight: f64) -> Result<SVector<f64, 12>> {
        let w2 = weight * weight;
        solve_equilibrated(&(self.rotation + self.translation * w2), &(self.rhs * w2))
            .ok_or_else(|| Error::DegenerateMotion { reason: "the joint Andreff system is singular".into() })
    }
}

/// Solves the symmetric positive semi-definite `normal z = rhs` after scaling it to unit diagonal
/// (Jacobi), so that neither the solution's precision nor the rank test depends on the units of
/// the unknowns (rotation entries against translations in any length unit); `None` when it is
/// singular to rounding.
fn solve_equilibrated<const N: usize>(normal: &SMatrix<f64, N, N>, rhs: &SVector<f64, N>) -> Option<SVector<f64, N>> {
    let d: Vec<f64> = (0..N).map(|i| if normal[(i, i)] > 0.0 { 1.0 / normal[(i, i)].sqrt() } else { 0.0 }).collect();
    // Dynamic size: the symmetric eigensolver is not generic over a const dimension.
    let eig = nalgebra::SymmetricEigen::new(DMatrix::from_fn(N, N, |i, j| normal[(i, j)] * d[i] * d[j]));
    let largest = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    if largest.is_nan() || largest <= 0.0 || !eig.eigenvalues.iter().all(|&l| l > largest * 1e-13) {
        return None;
    }
    let b = DVector::from_fn(N, |i, _| rhs[i] * d[i]);
    let y = &eig.eigenvectors * (eig.eigenvectors.transpose() * b).component_div(&eig.eigenvalues);
    let z = SVector::<f64, N>::from_fn(|i, _| y[i] * d[i]);
    z.iter().all(|v| v.is_finite()).then_some(z)
}

/// The rotation from the homogeneous rotation rows alone (Andreff et al. 2001, sec. 3.1): the
/// eigenvector of the smallest eigenvalue of their 9x9 normal matrix, in the null space of
/// `I_9 - R_A (x) R_B` for every motion. It needs no translation and no weight.
fn rotation_rows_only(normal: &NormalEquations) -> Result<UnitQuaternion<f64>> {
    let eig = nalgebra::SymmetricEigen::new(normal.rotation.fixed_view::<9, 9>(0, 0).into_owned());
    let k = (0..9)
        .min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))
        .ok_or_else(|| Error::internal("the Andreff eigenproblem did not converge"))?;
    let v = eig.eigenvectors.column(k);
    Ok(rotation_and_scale(&Matrix3::from_row_slice(v.as_slice()))?.0)
}

/// A solved 3x3 block's nearest rotation and its scale `cbrt(det)`.
fn rotation_and_scale(block: &Matrix3<f64>) -> Result<(UnitQuaternion<f64>, f64)> {
    let det = block.determinant();
    if !det.is_finite() || det.abs() < 1e-12 * block.norm_squared().powf(1.5) {
        return Err(Error::DegenerateMotion { reason: "the Andreff rotation block is singular".into() });
    }
    // The block's sign is fixed by the translation rows in the joint solve and free for the
    // homogeneous rows alone; either way a rotation has positive determinant.
    let r = nearest_rotation(&(block * det.signum()));
    Ok((UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)), det.cbrt()))
}

/// A camera that is not metric in the robot's unit, for `andreff`: the scale fitted with the
/// rotation fixed departs from 1 by more than this fraction and by more than this many standard
/// errors.
const NOT_METRIC: (f64, f64) = (0.05, 5.0);

/// The least-squares fit of the translation rows `s R t_B + (I - R_A) t = t_A` for a fixed
/// rotation `r` with the camera scale `s` free: `(s, t, standard error of s)` (the error from the
/// residuals, infinite without spare equations); `None` when the scale is undetermined.
pub(crate) fn scaled_fit(motions: &[Motion], r: &UnitQuaternion<f64>) -> Option<(f64, Vector3<f64>, f64)> {
    let rows = |m: &Motion| {
        let mut c = SMatrix::<f64, 3, 4>::zeros();
        c.fixed_view_mut::<3, 1>(0, 0).copy_from(&(r * m.b.translation.vector));
        c.fixed_view_mut::<3, 3>(0, 1)
            .copy_from(&(Matrix3::identity() - m.a.rotation.to_rotation_matrix().into_inner()));
        c
    };
    let mut normal = Matrix4::zeros();
    let mut rhs = Vector4::zeros();
    for m in motions {
        let c = rows(m);
        normal += c.tr_mul(&c);
        rhs += c.tr_mul(&m.a.translation.vector);
    }
    let z = solve_equilibrated(&normal, &rhs)?;
    let inverse_first = solve_equilibrated(&normal, &Vector4::x())?; // first column of normal^-1
    let rss: f64 = motions.iter().map(|m| (rows(m) * z - m.a.translation.vector).norm_squared()).sum();
    let spare = 3.0 * motions.len() as f64 - 4.0;
    let error = if spare > 0.0 { (rss / spare * inverse_first[0].max(0.0)).sqrt() } else { f64::INFINITY };
    Some((z[0], Vector3::new(z[1], z[2], z[3]), error))
}

/// The camera scale and the translation for a fixed rotation `r`, from the translation rows.
/// `andreff_scale` fits both. `andreff` fixes the scale at 1 (a metric camera), unless the rows
/// reject that ([`NOT_METRIC`]): then it keeps the translation of the free-scale fit, as the
/// joint system of Andreff and OpenCV, whose block absorbs the scale, would give it.
fn fit_translation(motions: &[Motion], r: &UnitQuaternion<f64>, free_scale: bool) -> Result<(f64, Vector3<f64>)> {
    if !free_scale {
        let metric = translation_least_squares(motions, r)?;
        return Ok(match scaled_fit(motions, r) {
            Some((s, t, error)) if s > 0.0 && (s - 1.0).abs() > NOT_METRIC.0.max(NOT_METRIC.1 * error) => (1.0, t),
            _ => (1.0, metric),
        });
    }
    let (s, t, _) = scaled_fit(motions, r).ok_or_else(|| Error::DegenerateMotion {
        reason: "the camera translation scale is undetermined: the robot motions carry no translation that the \
                 camera's could be compared with (e.g. pure rotations about the flange origin); record motions \
                 that also translate the flange"
            .into(),
    })?;
    if s.is_nan() || s <= 0.0 {
        return Err(Error::DegenerateMotion {
            reason: "the camera translation scale came out negative: the data are inconsistent".into(),
        });
    }
    Ok((s, t))
}

/// The noise levels of the two blocks at an estimate (rotation `r`, camera scale `s`,
/// translation `t`): the root mean square per degree of freedom of the rotation residuals
/// `R - R_A R R_B^T` (dimensionless; 9 entries, 3 degrees of freedom per motion) and of the
/// translation residuals `s R t_B + (I - R_A) t - t_A` (the robot's length unit; 3 per motion).
fn noise_levels(motions: &[Motion], r: &UnitQuaternion<f64>, s: f64, t: &Vector3<f64>) -> (f64, f64) {
    let rm = r.to_rotation_matrix().into_inner();
    let (mut rotation, mut translation) = (0.0, 0.0);
    for m in motions {
        let ra = m.a.rotation.to_rotation_matrix().into_inner();
        let rb = m.b.rotation.to_rotation_matrix().into_inner();
        rotation += (rm - ra * rm * rb.transpose()).norm_squared();
        translation +=
            (rm * m.b.translation.vector * s + (Matrix3::identity() - ra) * t - m.a.translation.vector).norm_squared();
    }
    let dof = 3.0 * motions.len().max(1) as f64;
    ((rotation / dof).sqrt(), (translation / dof).sqrt())
}

impl Solver for Andreff {
    fn solve(&self, motions: &[Motion], _options: &SolveOptions) -> Result<Solution> {
        let normal = NormalEquations::new(motions);
        let length = super::length_scale(motions);
        let mut r = rotation_rows_only(&normal)?;
        let (mut s, mut t) = fit_translation(motions, &r, self.free_scale)?;
        let mut previous: Option<f64> = None;
        for _ in 0..MAX_REWEIGHTS {
            // Translation rows weighted by 1/sigma_T against rotation rows by 1/(s sigma_R): the
            // rotation rows act on the block s R, so their residuals scale with s.
            let (sigma_r, sigma_t) = noise_levels(motions, &r, s, &t);
            let ratio = if sigma_t > 0.0 { s * sigma_r / sigma_t } else { f64::INFINITY };
            let weight = ratio.clamp(WEIGHT_BOUNDS.0 / length, WEIGHT_BOUNDS.1 / length);
            if previous.is_some_and(|p| (weight / p - 1.0).abs() < WEIGHT_SETTLED) {
                break;
            }
            previous = Some(weight);
            // A singular system (no robot translation to carry a scale, which the start has
            // already refused for andreff_scale; or a weight at its bounds on noise-free data) or
            // a block that is no scaled rotation: keep the estimate so far, at first the rotation
            // of the rotation rows alone. The final fit below judges the scale.
            let Ok(z) = normal.solve(weight) else { break };
            let Ok((r_new, block_scale)) = rotation_and_scale(&Matrix3::from_row_slice(&z.as_slice()[..9])) else {
                break;
            };
            if self.free_scale && (block_scale.is_nan() || block_scale <= 0.0) {
                break;
            }
            r = r_new;
            s = if self.free_scale { block_scale } else { 1.0 };
            t = Vector3::new(z[9], z[10], z[11]);
        }
        let (s, t) = fit_translation(motions, &r, self.free_scale)?;
        let x = isometry(r, t);
        Ok(if self.free_scale {
            Solution { scale: Some(s), ..Solution::closed_form(x) }
        } else {
            Solution::closed_form(x)
        })
    }
}
