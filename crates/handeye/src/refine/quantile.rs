//! The Student t quantile at the one-sided 3-sigma level, for widening error bars whose noise
//! level was estimated from few residuals.

/// `Phi(3)`: the Gaussian probability below 3 sigma.
pub const THREE_SIGMA: f64 = 0.998_650_101_968_369_9;

/// `t_nu(Phi(3))` for nu = 1..30, from `scipy.stats.t.ppf(scipy.stats.norm.cdf(3), nu)`.
const TABLE: [f64; 30] = [
    235.8015, 19.2067, 9.2189, 6.6202, 5.5071, 4.9041, 4.5300, 4.2766, 4.0943, 3.9569, 3.8499, 3.7643, 3.6942, 3.6358,
    3.5864, 3.5441, 3.5075, 3.4755, 3.4472, 3.4222, 3.3997, 3.3796, 3.3613, 3.3448, 3.3296, 3.3158, 3.3030, 3.2913,
    3.2804, 3.2703,
];

/// The t quantile at [`THREE_SIGMA`] for `nu` degrees of freedom (`nu >= 1`, fractional allowed):
/// the table below 30 (linear in 1/nu between entries), above it the Cornish-Fisher expansion in
/// 1/nu about z = 3 (Abramowitz and Stegun 26.7.5), which matches the exact value to 1e-5 there.
pub fn t_three_sigma(nu: f64) -> f64 {
    let nu = nu.max(1.0);
    if nu < 30.0 {
        let lo = nu.floor() as usize; // 1..=29
        let (a, b) = (TABLE[lo - 1], TABLE[lo]);
        let (ia, ib, i) = (1.0 / lo as f64, 1.0 / (lo + 1) as f64, 1.0 / nu);
        return a + (b - a) * (ia - i) / (ia - ib);
    }
    let z: f64 = 3.0;
    let g1 = (z.powi(3) + z) / 4.0;
    let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
    let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
    let g4 = (79.0 * z.powi(9) + 776.0 * z.powi(7) + 1482.0 * z.powi(5) - 1920.0 * z.powi(3) - 945.0 * z) / 92160.0;
    z + g1 / nu + g2 / nu.powi(2) + g3 / nu.powi(3) + g4 / nu.powi(4)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_table_and_the_exact_values_beyond_it() {
        assert!((t_three_sigma(5.0) - 5.5071).abs() < 1e-9);
        assert!((t_three_sigma(29.0) - 3.2804).abs() < 1e-9);
        // scipy: t.ppf(norm.cdf(3), 40) = 3.1987684, 100: 3.0767556
        assert!((t_three_sigma(40.0) - 3.198_768_4).abs() < 1e-5);
        assert!((t_three_sigma(100.0) - 3.076_755_6).abs() < 1e-5);
        assert!((t_three_sigma(1e9) - 3.0).abs() < 1e-6);
        let mid = t_three_sigma(5.5);
        assert!(mid < 5.5071 && mid > 4.9041);
    }
}
