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

/// The standard normal quantile `Phi^-1(p)` for `0 < p < 1` (Acklam's rational approximation,
/// relative error below 1.2e-9), infinite at 0 and 1.
pub fn normal_quantile(p: f64) -> f64 {
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantiles_match_the_tables() {
        for (p, z) in [(0.5, 0.0), (0.975, 1.959964), (0.999, 3.090232), (0.01, -2.326348), (THREE_SIGMA, 3.0)] {
            assert!((normal_quantile(p) - z).abs() < 1e-5, "{p}");
        }
    }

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
