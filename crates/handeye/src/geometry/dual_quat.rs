//! Unit dual quaternions `q = q_r + eps q_d` for rigid transforms (Hamilton product).
//!
//! For `T = (R, t)` (rotate, then translate): `q_r = quat(R)`, `q_d = 1/2 t (x) q_r`, and back
//! `t = 2 q_d (x) q_r*`. Seed 000 writes `q_d = 1/2 q_r (x) t` because it uses the reversed
//! product; with Hamilton's product the translation multiplies from the left.

use super::quat::{dot, pure};
use super::se3::isometry;
use nalgebra::{Isometry3, Quaternion, SVector, UnitQuaternion};

/// A dual quaternion `real + eps dual` (not necessarily unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualQuat {
    /// Real (rotation) part `q_r`.
    pub real: Quaternion<f64>,
    /// Dual part `q_d`.
    pub dual: Quaternion<f64>,
}

impl DualQuat {
    /// The unit dual quaternion of a rigid transform.
    pub fn from_isometry(t: &Isometry3<f64>) -> Self {
        let real = *t.rotation.quaternion();
        let dual = pure(&t.translation.vector) * real * 0.5;
        Self { real, dual }
    }

    /// The rigid transform of a dual quaternion, after [`DualQuat::normalized`].
    ///
    /// Returns `None` when the real part is zero (no rotation can be recovered).
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        let n = self.normalized()?;
        let t = (n.dual * n.real.conjugate()) * 2.0;
        Some(isometry(UnitQuaternion::new_unchecked(n.real), t.imag()))
    }

    /// The nearest unit dual quaternion in the sense of seed 000's eq. (34), corrected: divide
    /// *both* parts by `|q_r|`, then remove from `q_d` its component along `q_r` so that
    /// `q_r . q_d = 0`. (The printed eq. (34) scales `q_d` by `1/|q_d|` times itself, a typo.)
    pub fn normalized(&self) -> Option<Self> {
        let n = self.real.norm();
        if !n.is_finite() || n <= 1e-300 {
            return None;
        }
        let real = self.real / n;
        let dual = self.dual / n;
        let dual = dual - real * dot(&real, &dual);
        Some(Self { real, dual })
    }

    /// Dual-quaternion product; corresponds to composing transforms `self * other`.
    pub fn mul(&self, other: &Self) -> Self {
        Self { real: self.real * other.real, dual: self.real * other.dual + self.dual * other.real }
    }

    /// Quaternion conjugate of both parts; for a unit dual quaternion this is the inverse transform.
    pub fn conjugate(&self) -> Self {
        Self { real: self.real.conjugate(), dual: self.dual.conjugate() }
    }

    /// Both parts negated: the same rigid transform.
    pub fn neg(&self) -> Self {
        Self { real: -self.real, dual: -self.dual }
    }

    /// The 8-vector `(q_r, q_d)`, each in wxyz order.
    pub fn to_vec8_wxyz(&self) -> SVector<f64, 8> {
        SVector::<f64, 8>::from_column_slice(&[
            self.real.w,
            self.real.i,
            self.real.j,
            self.real.k,
            self.dual.w,
            self.dual.i,
            self.dual.j,
            self.dual.k,
        ])
    }

    /// The dual quaternion of the 8-vector `(q_r, q_d)`, each in wxyz order.
    pub fn from_vec8_wxyz(v: &SVector<f64, 8>) -> Self {
        Self { real: Quaternion::new(v[0], v[1], v[2], v[3]), dual: Quaternion::new(v[4], v[5], v[6], v[7]) }
    }
}
