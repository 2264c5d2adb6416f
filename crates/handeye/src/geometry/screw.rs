//! Screw (Chasles) parameters of a rigid motion: rotation by `angle` about the line with
//! direction `axis` and moment `moment` (Pluecker coordinates), with `translation_along_axis`
//! along it. These are what Daniilidis' dual quaternion encodes (Daniilidis 1999, sec. 3).

use super::quat::rotation_angle;
use nalgebra::{Isometry3, Vector3};

/// Screw parameters of a rigid motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Screw {
    /// Rotation angle in radians, in `[0, pi]`.
    pub angle: f64,
    /// Translation along the axis `d` (metres).
    pub translation_along_axis: f64,
    /// Unit direction of the screw axis (for a pure translation, the direction of translation;
    /// for the identity, `(0, 0, 1)` by convention).
    pub axis: Vector3<f64>,
    /// Moment `p x axis` of the axis line for any point `p` on it (zero for a pure translation).
    pub moment: Vector3<f64>,
}

/// Below this angle (radians) a motion is treated as a pure translation.
const PURE_TRANSLATION: f64 = 1e-12;

impl Screw {
    /// The screw parameters of `t`.
    pub fn from_isometry(t: &Isometry3<f64>) -> Self {
        let q = t.rotation.quaternion();
        let angle = rotation_angle(q);
        let tv = t.translation.vector;
        if angle < PURE_TRANSLATION {
            let d = tv.norm();
            let axis = if d > 0.0 { tv / d } else { Vector3::z() };
            return Self { angle, translation_along_axis: d, axis, moment: Vector3::zeros() };
        }
        let v = if q.w < 0.0 { -q.imag() } else { q.imag() };
        let axis = v / v.norm();
        let d = axis.dot(&tv);
        // Point on the axis closest to the origin: p = 1/2 (t_perp + cot(angle/2) axis x t).
        let t_perp = tv - axis * d;
        let cot = 1.0 / (angle * 0.5).tan();
        let p = (t_perp + axis.cross(&tv) * cot) * 0.5;
        Self { angle, translation_along_axis: d, axis, moment: p.cross(&axis) }
    }

    /// Pitch `d / angle` in metres per radian; `None` for a pure translation (infinite pitch).
    pub fn pitch(&self) -> Option<f64> {
        (self.angle >= PURE_TRANSLATION).then(|| self.translation_along_axis / self.angle)
    }

    /// A point on the axis (the one closest to the origin): `axis x moment`.
    pub fn point_on_axis(&self) -> Vector3<f64> {
        self.axis.cross(&self.moment)
    }
}
