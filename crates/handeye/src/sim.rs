//! Seeded synthetic rigs for tests, benchmarks and Monte-Carlo studies.
//!
//! The generator (xoshiro256** seeded by SplitMix64) is written here so that a seed gives the
//! same data on every platform and every version of this crate's dependencies.

use crate::geometry::se3::isometry;
use crate::motion::Setup;
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3};

/// A small, fast, seeded pseudo-random generator (xoshiro256**, Blackman and Vigna 2018).
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator seeded from `seed` through SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Self { s: [next(), next(), next(), next()] }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // in (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A vector of independent normals with standard deviation `sigma`.
    pub fn normal_vector(&mut self, sigma: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * sigma
    }

    /// A rotation uniformly distributed on SO(3) (normalised 4-D Gaussian).
    pub fn rotation(&mut self) -> UnitQuaternion<f64> {
        loop {
            let q = Quaternion::new(self.normal(), self.normal(), self.normal(), self.normal());
            if q.norm() > 1e-6 {
                return UnitQuaternion::from_quaternion(q);
            }
        }
    }

    /// A rigid transform with uniform rotation and translation ~ N(0, scale^2) per axis.
    pub fn isometry(&mut self, translation_scale: f64) -> Isometry3<f64> {
        let r = self.rotation();
        isometry(r, self.normal_vector(translation_scale))
    }
}

/// A synthetic rig: the true X and the absolute poses it explains exactly.
#[derive(Debug, Clone)]
pub struct Rig {
    /// The setup.
    pub setup: Setup,
    /// The true X (`flange_T_camera` or `base_T_camera`).
    pub x: Isometry3<f64>,
    /// `base_T_flange[i]`.
    pub base_t_flange: Vec<Isometry3<f64>>,
    /// `camera_T_target[i]`.
    pub camera_t_target: Vec<Isometry3<f64>>,
}

/// `n` random pose pairs that satisfy the setup's closure exactly.
pub fn exact_rig(seed: u64, n: usize, setup: Setup) -> Rig {
    let mut rng = Rng::new(seed);
    let x = rng.isometry(0.2);
    let fixed = rng.isometry(0.5); // base_T_target (eye-in-hand) or flange_T_target (eye-to-hand)
    let base_t_flange: Vec<Isometry3<f64>> = (0..n).map(|_| rng.isometry(0.5)).collect();
    let camera_t_target = base_t_flange
        .iter()
        .map(|b| match setup {
            // base_T_flange X camera_T_target = base_T_target
            Setup::EyeInHand => x.inverse() * b.inverse() * fixed,
            // inv(base_T_flange) X camera_T_target = flange_T_target
            Setup::EyeToHand => x.inverse() * b * fixed,
        })
        .collect();
    Rig { setup, x, base_t_flange, camera_t_target }
}

/// `t` perturbed on the left by a rotation with per-axis standard deviation `rotation_sigma`
/// (radians) and a translation with per-axis standard deviation `translation_sigma` (metres).
pub fn perturb(t: &Isometry3<f64>, rng: &mut Rng, rotation_sigma: f64, translation_sigma: f64) -> Isometry3<f64> {
    let dr = UnitQuaternion::from_scaled_axis(rng.normal_vector(rotation_sigma));
    isometry(dr * t.rotation, t.translation.vector + rng.normal_vector(translation_sigma))
}
