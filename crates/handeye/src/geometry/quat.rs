//! Hamilton quaternions on top of nalgebra's [`Quaternion`].
//!
//! nalgebra stores `[i, j, k, w]` internally; this module never relies on that and says the
//! order in every function name. As 4-vectors, quaternions here are always **wxyz** (scalar
//! first), matching the seed papers' `q = (q0, v)`.

use nalgebra::{Matrix3, Matrix4, Quaternion, Vector3, Vector4};

/// Builds a quaternion from its components in `w, x, y, z` order.
pub fn quat_from_wxyz(w: f64, x: f64, y: f64, z: f64) -> Quaternion<f64> {
    Quaternion::new(w, x, y, z)
}

/// The components in `[w, x, y, z]` order.
pub fn quat_to_wxyz(q: &Quaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The components in `[x, y, z, w]` order (ROS, SciPy, Eigen's coeffs()).
pub fn quat_to_xyzw(q: &Quaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// The quaternion as a column 4-vector in wxyz order.
pub fn vec4_wxyz(q: &Quaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// The quaternion whose wxyz components are `v`.
pub fn from_vec4_wxyz(v: &Vector4<f64>) -> Quaternion<f64> {
    Quaternion::new(v[0], v[1], v[2], v[3])
}

/// The cross-product matrix `[v]x` with `[v]x u = v x u`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Left-multiplication matrix in wxyz order: `p (x) q = L(p) q` (Hamilton product).
///
/// `L(p) = [[p0, -v^T], [v, p0 I + [v]x]]`. Seed 000's eq. (13) has `- [v]x`: that is the
/// reversed (JPL-style) product, see `docs/conventions.md`.
pub fn left_matrix_wxyz(p: &Quaternion<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (p.w, p.i, p.j, p.k);
    Matrix4::new(w, -x, -y, -z, x, w, -z, y, y, z, w, -x, z, -y, x, w)
}

/// Right-multiplication matrix in wxyz order: `p (x) q = R(q) p` (Hamilton product).
///
/// `R(q) = [[q0, -v^T], [v, q0 I - [v]x]]` (seed 000's eq. (12) has the opposite sign of `[v]x`).
pub fn right_matrix_wxyz(q: &Quaternion<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    Matrix4::new(w, -x, -y, -z, x, w, z, -y, y, -z, w, x, z, y, -x, w)
}

/// The pure quaternion `(0, v)`.
pub fn pure(v: &Vector3<f64>) -> Quaternion<f64> {
    Quaternion::new(0.0, v.x, v.y, v.z)
}

/// Four-dimensional dot product of two quaternions.
pub fn dot(p: &Quaternion<f64>, q: &Quaternion<f64>) -> f64 {
    p.coords.dot(&q.coords)
}

/// Geodesic angle in radians between the rotations of two unit quaternions, sign-invariant.
///
/// Uses `2 atan2(|vec(p* q)|, |w(p* q)|)`, which stays accurate for tiny and near-pi angles.
pub fn angle_between(p: &Quaternion<f64>, q: &Quaternion<f64>) -> f64 {
    let d = p.conjugate() * q;
    2.0 * d.imag().norm().atan2(d.w.abs())
}

/// Rotation angle in radians in `[0, pi]` of a unit quaternion.
pub fn rotation_angle(q: &Quaternion<f64>) -> f64 {
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// Whether two quaternions represent the same rotation (`q` and `-q` are the same) within `tol`.
pub fn same_rotation(p: &Quaternion<f64>, q: &Quaternion<f64>, tol: f64) -> bool {
    (p.coords - q.coords).norm() <= tol || (p.coords + q.coords).norm() <= tol
}
