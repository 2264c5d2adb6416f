//! The pixel refinement's noise model: the pixel noise and the robot's (rotation, translation),
//! estimated by REML in its EM form (Harville 1977; Schall 1991): for a group of random effects
//! `b_g` with `q_g` components, `s_g^2 <- |b_g|^2 / (q_g - tr(C_gg) / s_g^2)`, where `C_gg` is its
//! posterior covariance block; for the pixels, `s^2 <- |r|^2 / (n - edf)` with `edf` the
//! parameters the pixels paid for (all, less what the priors hold).

use super::normal::{correction_variances, Linearisation};
use nalgebra::{Vector3, Vector6};

/// Below this (rad or m) the robot counts as exact for all purposes; the floor of its estimate.
pub const ROBOT_FLOOR: f64 = 1e-7;

/// The noise of one fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Pixel noise, one sigma per coordinate.
    pub pixel: f64,
    /// Robot rotation noise per component (rad).
    pub rotation: f64,
    /// Robot translation noise per component (m).
    pub translation: f64,
    /// Whether the robot poses carry noise (corrections are parameters).
    pub robot: bool,
}

impl Noise {
    /// Prior information of one correction (diagonal), zero without robot noise.
    pub fn prior(&self) -> Vector6<f64> {
        if !self.robot {
            return Vector6::zeros();
        }
        let (a, b) = (1.0 / (self.rotation * self.rotation), 1.0 / (self.translation * self.translation));
        Vector6::new(a, a, a, b, b, b)
    }

    /// A correction's squared Mahalanobis distance under the prior.
    pub fn mahalanobis(&self, d: &Vector6<f64>) -> f64 {
        d.component_mul(d).dot(&self.prior())
    }

    /// Largest relative change of any component from `other`. The robot's are taken with
    /// `reference` (rotation rad, translation m: what the pixels alone leave of one view's pose)
    /// added in quadrature: a view's weight follows the sum, so a robot noise that heads for
    /// zero well below it (the EM step approaches a boundary only geometrically) has settled.
    pub fn change(&self, other: &Noise, reference: (f64, f64)) -> f64 {
        let rel = |x: f64, y: f64| ((x - y) / x.max(1e-300)).abs();
        let total = |s: f64, r: f64| s.hypot(r);
        rel(self.pixel, other.pixel)
            .max(rel(total(self.rotation, reference.0), total(other.rotation, reference.0)))
            .max(rel(total(self.translation, reference.1), total(other.translation, reference.1)))
    }
}

/// Which components are free.
#[derive(Debug, Clone, Copy)]
pub struct Free {
    /// The pixel noise is estimated.
    pub pixel: bool,
    /// The robot noise is estimated.
    pub robot: bool,
}

/// Effective number of parameters the pixels determined: every parameter less the share the
/// priors hold, `sum_i u_i tr(P C_ii)` (one value for each of the two correction groups).
fn prior_shares(lin: &Linearisation, noise: &Noise, weights: &[f64]) -> Vec<(f64, f64)> {
    let prior = noise.prior();
    correction_variances(lin)
        .iter()
        .zip(weights)
        .map(|(v, &u)| {
            let share = v.component_mul(&prior) * u;
            (share.rows(0, 3).sum(), share.rows(3, 3).sum())
        })
        .collect()
}

/// One REML step of the free components at the current fit. `corrections` and `weights` are
/// those of the views fitted, in the order of the linearisation's blocks.
pub fn update(lin: &Linearisation, corrections: &[Vector6<f64>], weights: &[f64], noise: &Noise, free: Free) -> Noise {
    let mut out = *noise;
    let mut edf = lin.covariance.nrows() as f64;
    if noise.robot {
        let shares = prior_shares(lin, noise, weights);
        let (mut ss_r, mut ss_t, mut q_r, mut q_t) = (0.0, 0.0, 0.0, 0.0);
        for ((d, &u), (share_r, share_t)) in corrections.iter().zip(weights).zip(&shares) {
            ss_r += u * Vector3::new(d[0], d[1], d[2]).norm_squared();
            ss_t += u * Vector3::new(d[3], d[4], d[5]).norm_squared();
            q_r += 3.0 - share_r;
            q_t += 3.0 - share_t;
        }
        edf += q_r + q_t;
        if free.robot {
            let estimate = |ss: f64, q: f64| if q > 1e-9 { (ss / q).sqrt().max(ROBOT_FLOOR) } else { ROBOT_FLOOR };
            out.rotation = estimate(ss_r, q_r);
            out.translation = estimate(ss_t, q_t);
        }
    }
    if free.pixel {
        // weighted_ss is in units of the current sigma^2.
        let ss: f64 = lin.blocks.iter().map(|b| b.weighted_ss).sum();
        let n: usize = lin.blocks.iter().map(|b| b.count).sum();
        let dof = (n as f64 - edf).max(1.0);
        out.pixel = (noise.pixel * (ss / dof).sqrt()).max(1e-4);
    }
    out
}

/// Degrees of freedom of the pixel residuals: coordinates less the parameters they paid for.
pub fn pixel_dof(lin: &Linearisation, noise: &Noise, weights: &[f64]) -> f64 {
    let globals = lin.covariance.nrows() as f64;
    let n: usize = lin.blocks.iter().map(|b| b.count).sum();
    let paid = if noise.robot {
        globals + prior_shares(lin, noise, weights).iter().map(|(a, b)| 6.0 - a - b).sum::<f64>()
    } else {
        globals
    };
    (n as f64 - paid).max(1.0)
}
