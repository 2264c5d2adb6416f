//! The keys of `robust=`, `refine=` and `pixels=` with what each means, the defaults written from
//! the core's own (`RobustOptions::default()` and the like) in the units Python sees, so that
//! the descriptions cannot drift from the values used.

use handeye::refine::reprojection::PixelOptions;
use handeye::refine::RefineOptions;
use handeye::robust::sample::{DEFAULT_MAX_MOTIONS, MIN_PARTNERS};
use handeye::robust::{PairCount, RobustOptions};

/// A default as a person writes it: at most six significant digits, no trailing zeros.
fn num(v: f64) -> String {
    let rounded = format!("{v:.6}");
    let trimmed = rounded.trim_end_matches('0').trim_end_matches('.');
    if trimmed.is_empty() || trimmed == "-" {
        "0".into()
    } else {
        trimmed.into()
    }
}

/// `robust={...}`: the keys, in the order shown.
pub fn robust_keys() -> Vec<(&'static str, String)> {
    let d = RobustOptions::default();
    let r = &d.ransac_options;
    let pairs = match d.pair_count {
        PairCount::Fraction(f) => num(f),
        PairCount::Count(n) => n.to_string(),
    };
    let threshold = |v: Option<f64>, scale: f64| v.map_or("None = from the data".into(), |v| num(v * scale));
    vec![
        (
            "min_angle_deg",
            format!("pre-selection: smallest camera rotation of a movement ({})", num(d.min_angle.to_degrees())),
        ),
        (
            "max_angle_deg",
            format!("pre-selection: largest camera rotation of a movement ({})", num(d.max_angle.to_degrees())),
        ),
        ("pairs", format!("movement pairs to select: a fraction in (0, 1] or a count ({pairs})")),
        ("max_pairs", format!("upper bound on the pairs selected, 0 for none ({})", d.max_pairs.unwrap_or(0))),
        ("exhaustive_frames", format!("exhaustive pair search up to this many frames ({})", d.exhaustive_frames)),
        ("ransac", format!("run RANSAC against bad poses ({})", if d.ransac { "True" } else { "False" })),
        ("probability", format!("RANSAC: probability of one clean sample ({})", num(r.probability))),
        ("outlier_rate", format!("RANSAC: outlier rate assumed at the start ({})", num(r.initial_outlier_rate))),
        ("max_samples", format!("RANSAC: cap on the samples solved ({})", r.max_samples)),
        (
            "rotation_threshold_deg",
            format!(
                "RANSAC: consensus threshold on rotation ({})",
                threshold(r.rotation_threshold, 180.0 / std::f64::consts::PI)
            ),
        ),
        (
            "translation_threshold_mm",
            format!("RANSAC: consensus threshold on translation ({})", threshold(r.translation_threshold, 1e3)),
        ),
        ("seed", format!("RANSAC and subsampling seed ({})", r.seed)),
        (
            "refit",
            format!(
                "final solve on 'consensus' (every movement between good poses) or 'selected' ('{}')",
                d.refit.as_str()
            ),
        ),
        (
            "max_motions",
            format!(
                "most movements formed from the poses: every pair up to this many, else a sample of at least \
                 {MIN_PARTNERS} partners per pose stratified by time; None = every pair ({})",
                d.max_motions.unwrap_or(DEFAULT_MAX_MOTIONS)
            ),
        ),
    ]
}

/// `refine={...}`.
pub fn refine_keys() -> Vec<(&'static str, String)> {
    let d = RefineOptions::default();
    vec![
        (
            "loss",
            format!("'squared', 'huber' or 'cauchy', on each pose's Mahalanobis distance ('{}')", d.loss.as_str()),
        ),
        (
            "loss_scale",
            format!("scale of the robust losses, a Mahalanobis distance ({}: 95% of inliers)", num(d.loss_scale)),
        ),
        ("camera_noise_deg_mm", "stated camera pose noise (rotation deg, translation mm), None = estimate".into()),
        ("robot_noise_deg_mm", "stated robot pose noise (rotation deg, translation mm), None = estimate".into()),
        ("max_iterations", format!("Levenberg-Marquardt iteration cap per round ({})", d.max_iterations)),
        (
            "camera_errors",
            format!(
                "'independent' (a target seen in each image), 'accumulating' (camera poses from visual odometry or SLAM: \
                 X from the steps between successive poses) or 'auto' (accumulating when the pose residuals in time \
                 order show it) ('{}')",
                d.camera_errors.as_str()
            ),
        ),
    ]
}

/// `pixels={...}`.
pub fn pixel_keys() -> Vec<(&'static str, String)> {
    let d = PixelOptions::default();
    vec![
        (
            "intrinsics",
            format!(
                "'fixed', 'refine' (fx, fy, cx, cy and the distortion, all but tilt, with X and Y) or 'auto' (refine \
                 when BIC says the pixels call for it) ('{}')",
                d.intrinsics.as_str()
            ),
        ),
        ("pixel_noise_px", "stated pixel noise, one sigma per coordinate, None = estimate".into()),
        (
            "robot_noise_deg_mm",
            "stated robot pose noise per component (rotation deg, translation mm), None = estimate, (0, 0) = exact"
                .into(),
        ),
        ("loss", format!("'huber', 'cauchy' or 'squared' on each point's pixel residual ('{}')", d.loss.as_str())),
        ("loss_scale", format!("scale of the robust loss in sigmas of the pixel noise ({})", num(d.loss_scale))),
        (
            "reject_quantile",
            format!(
                "chi-square (6 dof) quantile beyond which an image's robot pose is set aside ({}; 1 keeps all)",
                num(d.reject_quantile)
            ),
        ),
        (
            "max_iterations",
            format!("Levenberg-Marquardt iterations per variance round, and the rounds' cap ({})", d.max_iterations),
        ),
        (
            "detector_bias_px",
            format!(
                "the corner detector's systematic error the 'auto' intrinsics test adds to the pixel noise ({} px; 0 \
                 for plain BIC)",
                num(d.detector_bias)
            ),
        ),
    ]
}

/// The key names of `keys`, for "use one of ..." messages.
pub fn names(keys: &[(&'static str, String)]) -> Vec<&'static str> {
    keys.iter().map(|(k, _)| *k).collect()
}
