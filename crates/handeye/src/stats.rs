//! Quantiles of the chi-square and F distributions, for the thresholds of the drift test
//! ([`crate::stream`]): a quadratic form of Gaussian residuals is chi-square; with the noise scale
//! estimated from `nu` degrees of freedom, the same form over its dimension is F.
//!
//! The distribution functions are the regularized incomplete gamma and beta functions
//! (Abramowitz and Stegun 6.5.29-6.5.31 and 26.5.8, evaluated by series and by the continued
//! fraction with the modified Lentz method); quantiles are found by bisection, which cannot fail
//! to converge on a monotone function.

/// `ln Gamma(x)` for `x > 0` (Lanczos 1964, g = 7 with the nine usual coefficients; relative
/// error below 1e-13).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).abs().ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

const EPS: f64 = 1e-15;
const TINY: f64 = 1e-300;
const MAX_TERMS: usize = 1000;

/// The regularized lower incomplete gamma function `P(a, x)` (A&S 6.5.29 series for
/// `x < a + 1`, else one minus the continued fraction of `Q`, 6.5.31).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if !x.is_finite() {
        return 1.0;
    }
    let log_prefactor = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..MAX_TERMS {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * EPS {
                break;
            }
        }
        return (sum * log_prefactor.exp()).clamp(0.0, 1.0);
    }
    // Continued fraction for Q(a, x), modified Lentz.
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..MAX_TERMS {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < TINY {
            d = TINY;
        }
        c = b + an / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < EPS {
            break;
        }
    }
    (1.0 - log_prefactor.exp() * h).clamp(0.0, 1.0)
}

/// The continued fraction of the incomplete beta function (A&S 26.5.8), modified Lentz.
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..MAX_TERMS {
        let m = m as f64;
        let m2 = 2.0 * m;
        let even = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + even * d;
        d = if d.abs() < TINY { 1.0 / TINY } else { 1.0 / d };
        c = 1.0 + even / c;
        if c.abs() < TINY {
            c = TINY;
        }
        h *= d * c;
        let odd = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + odd * d;
        d = if d.abs() < TINY { 1.0 / TINY } else { 1.0 / d };
        c = 1.0 + odd / c;
        if c.abs() < TINY {
            c = TINY;
        }
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < EPS {
            break;
        }
    }
    h
}

/// The regularized incomplete beta function `I_x(a, b)`, using the symmetry
/// `I_x(a, b) = 1 - I_{1-x}(b, a)` where the fraction converges faster.
pub fn beta_i(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let log_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = log_front.exp();
    let value = if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    };
    value.clamp(0.0, 1.0)
}

/// The chi-square distribution function with `k` degrees of freedom.
pub fn chi2_cdf(x: f64, k: f64) -> f64 {
    gamma_p(0.5 * k, 0.5 * x)
}

/// The F distribution function with `(d1, d2)` degrees of freedom.
pub fn f_cdf(x: f64, d1: f64, d2: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    beta_i(0.5 * d1, 0.5 * d2, d1 * x / (d1 * x + d2))
}

/// The `p` quantile of a continuous distribution function on `[0, inf)`, by bracketing and
/// bisection (100 halvings of the bracket: far below any tolerance that matters here).
fn quantile(cdf: impl Fn(f64) -> f64, p: f64) -> f64 {
    let mut hi = 1.0;
    while cdf(hi) < p && hi < 1e12 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The `p` quantile of chi-square with `k` degrees of freedom (`0 < p < 1`).
pub fn chi2_quantile(p: f64, k: f64) -> f64 {
    quantile(|x| chi2_cdf(x, k), p)
}

/// The `p` quantile of F with `(d1, d2)` degrees of freedom (`0 < p < 1`); with `d2` infinite,
/// that of chi-square with `d1` over `d1`.
pub fn f_quantile(p: f64, d1: f64, d2: f64) -> f64 {
    if !d2.is_finite() {
        return chi2_quantile(p, d1) / d1;
    }
    quantile(|x| f_cdf(x, d1, d2), p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials_and_half_integers() {
        assert!((ln_gamma(1.0)).abs() < 1e-13);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
        assert!((ln_gamma(0.25) - 3.625_609_908_221_908f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn chi2_and_f_quantiles_match_published_tables() {
        // scipy.stats.chi2.ppf(0.99, 6) = 16.811894; chi2.ppf(0.999, 6) = 22.457744;
        // chi2.ppf(0.95, 1) = 3.841459; f.ppf(0.99, 6, 30) = 3.473477; f.ppf(0.99, 6, 5) = 10.672255.
        assert!((chi2_quantile(0.99, 6.0) - 16.811_894).abs() < 1e-5);
        assert!((chi2_quantile(0.999, 6.0) - 22.457_744).abs() < 1e-5);
        assert!((chi2_quantile(0.95, 1.0) - 3.841_459).abs() < 1e-5);
        assert!((f_quantile(0.99, 6.0, 30.0) - 3.473_477).abs() < 1e-5);
        assert!((f_quantile(0.99, 6.0, 5.0) - 10.672_255).abs() < 1e-4);
        assert!((f_quantile(0.99, 6.0, f64::INFINITY) - 16.811_894 / 6.0).abs() < 1e-5);
        // F tends to chi2 / d1 as d2 grows.
        assert!((f_quantile(0.99, 6.0, 1e7) - 16.811_894 / 6.0).abs() < 1e-3);
    }

    #[test]
    fn distribution_functions_are_monotone_and_bounded() {
        let mut last = 0.0;
        for k in 0..200 {
            let x = k as f64 * 0.25;
            let (c, f) = (chi2_cdf(x, 6.0), f_cdf(x / 6.0, 6.0, 12.0));
            assert!((0.0..=1.0).contains(&c) && (0.0..=1.0).contains(&f));
            assert!(c >= last - 1e-15);
            last = c;
        }
    }
}
