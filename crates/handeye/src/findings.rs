//! What a calibration's diagnostics say in words: whether to trust X, which part of it the data
//! determine poorly, which motions or poses cannot be consistent, and what to record next.
//!
//! [`findings`] reads only what the calibration already holds (observability, covariance, the
//! robust report), so it is cheap enough to run on every calibration; [`screw_report`] checks
//! every motion's screw congruence (Chen 1991) and is computed on request.

use crate::calibration::Calibration;
use crate::diagnostics::{translation_uncertainty, MOTION_YARDSTICK, POSE_YARDSTICK};
use crate::doctor::screw_congruence;
use crate::motion::{Motion, Setup};
use nalgebra::Vector3;

/// How much a finding matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// Worth knowing; X is usable.
    Note,
    /// X is usable but weak or suspicious: read the message before relying on it.
    Warning,
}

impl Severity {
    /// `"note"` or `"warning"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Note => "note",
            Severity::Warning => "warning",
        }
    }
}

/// One diagnostic finding: a stable code for programs and a message for people.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// How much it matters.
    pub severity: Severity,
    /// Stable identifier, e.g. `narrow_axes`.
    pub code: &'static str,
    /// What was found, and what to do.
    pub message: String,
}

/// Largest camera rotation below which the motions count as small (radians, 10 deg).
const SMALL_ROTATION: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Axis spread below which the rotation axes count as narrow (radians, 10 deg).
const NARROW_SPREAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// X's uncertainty over the noise of a single pose beyond which the data are called weak.
const WEAK_DILUTION: f64 = 3.0;
/// Per-axis RMS rotation residual beyond which the poses are suspicious (radians, 1 deg).
const LARGE_NOISE: f64 = std::f64::consts::PI / 180.0;
/// Stated noise is doubted when the residuals' chi-square per degree of freedom exceeds this.
const CHI2_DOUBT: f64 = 4.0;
/// Robust-loss weight below which an observation counts as discounted.
const DISCOUNTED: f64 = 0.1;

fn fmt(v: &Vector3<f64>) -> String {
    format!("({:.2}, {:.2}, {:.2})", v.x, v.y, v.z)
}

/// The frame X maps to, where the robot's motions (A) live: flange, base, or A's own.
fn robot_frame(setup: Option<Setup>) -> &'static str {
    match setup {
        Some(Setup::EyeInHand) => "flange frame",
        Some(Setup::EyeToHand) => "base frame",
        None => "frame of A",
    }
}

fn list(v: &[usize]) -> String {
    let shown: Vec<String> = v.iter().take(20).map(|i| i.to_string()).collect();
    let more = if v.len() > 20 { format!(", ... ({} in all)", v.len()) } else { String::new() };
    format!("{}{more}", shown.join(", "))
}

/// The findings on a calibration, most important first.
pub fn findings(cal: &Calibration) -> Vec<Finding> {
    let mut out = Vec::new();
    let frame = robot_frame(cal.setup);
    let obs = &cal.observability;
    if obs.largest_rotation < SMALL_ROTATION {
        out.push(Finding {
            severity: Severity::Warning,
            code: "small_rotations",
            message: format!(
                "the largest rotation between poses is {:.1} deg: small rotations amplify pose noise into X; \
                 record poses that differ by 30 deg or more in orientation",
                obs.largest_rotation.to_degrees()
            ),
        });
    }
    if obs.axis_spread < NARROW_SPREAD {
        // Axes in the robot's frame, where motions are commanded: A = X B X^-1 turns B's axes by
        // R_X (an eigendecomposition, so only where the finding is made).
        let robot_axis = cal.x.rotation * obs.dominant_axis();
        out.push(Finding {
            severity: Severity::Warning,
            code: "narrow_axes",
            message: format!(
                "the rotation axes spread over only {:.1} deg around {} ({frame}): the translation of X along it \
                 is poorly determined; rotate about an axis perpendicular to {} by 20 deg or more",
                obs.axis_spread.to_degrees(),
                fmt(&robot_axis),
                fmt(&robot_axis)
            ),
        });
    }
    if let Some(r) = &cal.refinement {
        let (sr, axis_cam) = r.worst_rotation();
        let (st, dir) = r.worst_translation();
        let axis = cal.x.rotation * axis_cam;
        out.push(Finding {
            severity: Severity::Note,
            code: "uncertainty",
            message: format!(
                "X is determined to {:.3} deg in rotation (worst about {}) and {:.2} mm in translation (worst along \
                 {}), one sigma, {frame}",
                sr.to_degrees(),
                fmt(&axis),
                st * 1e3,
                fmt(&dir)
            ),
        });
        // Answered, but loosely (diagnostics::WEAK_SIGMA_TRANSLATION; refused beyond the limit).
        let weak = crate::diagnostics::WEAK_SIGMA_TRANSLATION;
        if st > weak * r.length {
            // The refinement's yardstick: over poses the camera's distance, over motions the robot's.
            let yardstick = if r.y.is_some() { POSE_YARDSTICK } else { MOTION_YARDSTICK };
            let what = translation_uncertainty(&dir, st, frame, weak, yardstick, r.length);
            out.push(Finding {
                severity: Severity::Warning,
                code: "weakly_determined",
                message: format!("X is weakly determined: {what}"),
            });
        }
        if !r.converged {
            out.push(Finding {
                severity: Severity::Warning,
                code: "not_converged",
                message: format!(
                    "the refinement stopped at its iteration cap ({} iterations) before converging: X may be \
                     short of its optimum; raise its max_iterations, or check the data for gross errors",
                    r.iterations
                ),
            });
        }
        let noise = &r.noise;
        // Against one pose's whole noise: the camera's and the robot's (which the estimate may
        // share out between them either way).
        let pose_t = noise.camera_translation.hypot(noise.robot_translation);
        let pose_r = noise.camera_rotation.hypot(noise.robot_rotation);
        let dilution_t = st / pose_t.max(f64::MIN_POSITIVE);
        let dilution_r = sr / pose_r.max(f64::MIN_POSITIVE);
        if dilution_t > WEAK_DILUTION || dilution_r > WEAK_DILUTION {
            let (what, along, factor) = if dilution_t >= dilution_r {
                ("translation", dir, dilution_t)
            } else {
                ("rotation", axis, dilution_r)
            };
            out.push(Finding {
                severity: Severity::Warning,
                code: "weak_data",
                message: format!(
                    "weak data: the {what} of X along {} ({frame}) is {factor:.1} times less certain than a single \
                     pose; record motions that rotate about axes perpendicular to {} by 20 deg or more",
                    fmt(&along),
                    fmt(&along)
                ),
            });
        }
        // From the residuals themselves (the noise model may be a statement): per-axis RMS.
        let per_axis = |rotation: bool| {
            let n = r.residuals.len().max(1) as f64;
            let ss: f64 = r.residuals.iter().map(|v| if rotation { v.0 * v.0 } else { v.1 * v.1 }).sum();
            (ss / (3.0 * n)).sqrt()
        };
        let (fit_r, fit_t) = (per_axis(true), per_axis(false));
        if fit_r > LARGE_NOISE {
            out.push(Finding {
                severity: Severity::Warning,
                code: "large_residuals",
                message: format!(
                    "the poses fit X only to {:.2} deg and {:.1} mm per axis (RMS): check the time \
                     synchronisation of robot and camera poses, the camera intrinsics and the target detection",
                    fit_r.to_degrees(),
                    fit_t * 1e3
                ),
            });
        }
        if !noise.estimated && noise.chi2_per_dof > CHI2_DOUBT {
            out.push(Finding {
                severity: Severity::Warning,
                code: "noise_understated",
                message: format!(
                    "the residuals are {:.1} times the stated pose noise (chi-square per degree of freedom {:.1}): \
                     the stated noise is too small or some poses are bad, and the reported sigma is too small \
                     with it",
                    noise.chi2_per_dof.sqrt(),
                    noise.chi2_per_dof
                ),
            });
        }
        // Numbered as the caller's poses (or motions), not as the kept ones.
        let discounted: Vec<usize> =
            r.weights.iter().zip(&r.indices).filter(|(&w, _)| w < DISCOUNTED).map(|(_, &i)| i).collect();
        if !discounted.is_empty() {
            out.push(Finding {
                severity: Severity::Note,
                code: "discounted",
                message: format!(
                    "the {} loss gave {} {} under {DISCOUNTED} of the weight: {}",
                    r.loss.as_str(),
                    discounted.len(),
                    if r.y.is_some() { "poses" } else { "motions" },
                    list(&discounted)
                ),
            });
        }
    }
    if let Some(inliers) = cal.pose_inliers() {
        let bad: Vec<usize> = inliers.iter().enumerate().filter(|(_, &ok)| !ok).map(|(i, _)| i).collect();
        let n = inliers.len();
        if !bad.is_empty() {
            let severity = if 5 * bad.len() > n { Severity::Warning } else { Severity::Note };
            out.push(Finding {
                severity,
                code: "rejected_poses",
                message: format!(
                    "{} of {n} poses disagree with the rest and were left out: {} (check them for wrong detections \
                     or robot poses read at the wrong time)",
                    bad.len(),
                    list(&bad)
                ),
            });
        }
    }
    if let Some(note) = cal.robust.as_ref().and_then(|r| r.note.as_ref()) {
        out.push(Finding { severity: Severity::Note, code: "robust_note", message: note.clone() });
    }
    out.sort_by_key(|f| f.severity != Severity::Warning);
    out
}

/// Per-motion screw congruence with the motions that cannot be consistent flagged.
#[derive(Debug, Clone, PartialEq)]
pub struct ScrewReport {
    /// `|theta_A - theta_B|` per motion (radians).
    pub angle_defects: Vec<f64>,
    /// `|d_A - d_B|` per motion, `d = t . n` the translation along the screw axis (the data's
    /// units); NaN where it is not compared.
    pub along_axis_defects: Vec<f64>,
    /// Motions whose defects lie far beyond the rest (median + 6 MAD, and over 0.1 deg or 1 mm).
    pub flagged: Vec<usize>,
    /// Poses in at least half (and two) of whose motions a flag falls.
    pub suspect_poses: Vec<usize>,
}

/// Smallest flagged angle defect (radians, 0.1 deg) and along-axis defect (metres, 1 mm): below
/// these, no disagreement is worth a flag whatever the spread of the rest.
const FLAG_ANGLE: f64 = 0.1 * std::f64::consts::PI / 180.0;
const FLAG_ALONG_AXIS: f64 = 1e-3;

/// Values beyond `median + 6 * 1.4826 MAD` and above `floor`.
fn outlying(v: &[f64], floor: f64) -> Vec<bool> {
    let mut finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if finite.is_empty() {
        return vec![false; v.len()];
    }
    finite.sort_by(f64::total_cmp);
    let med = finite[finite.len() / 2];
    let mut dev: Vec<f64> = finite.iter().map(|x| (x - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let limit = (med + 6.0 * 1.4826 * dev[dev.len() / 2]).max(floor);
    v.iter().map(|x| x.is_finite() && *x > limit).collect()
}

/// Screw congruence of every motion, with the flags and the poses they point at.
pub fn screw_report(motions: &[Motion]) -> ScrewReport {
    let defects = screw_congruence(motions);
    let angle_defects: Vec<f64> = defects.iter().map(|d| d.0).collect();
    let along_axis_defects: Vec<f64> = defects.iter().map(|d| d.1).collect();
    let (a, p) = (outlying(&angle_defects, FLAG_ANGLE), outlying(&along_axis_defects, FLAG_ALONG_AXIS));
    let flagged: Vec<usize> = (0..motions.len()).filter(|&k| a[k] || p[k]).collect();
    let poses = motions.iter().map(|m| m.from.max(m.to) + 1).max().unwrap_or(0);
    let (mut total, mut hits) = (vec![0usize; poses], vec![0usize; poses]);
    for (k, m) in motions.iter().enumerate() {
        for i in [m.from, m.to] {
            total[i] += 1;
            hits[i] += usize::from(a[k] || p[k]);
        }
        if m.from == m.to {
            // Motions given directly count once.
            total[m.from] -= 1;
            hits[m.from] -= usize::from(a[k] || p[k]);
        }
    }
    // At least half (and two) of a pose's motions flagged: a single bad partner flags one.
    let suspect_poses = (0..poses).filter(|&i| hits[i] >= 2 && 2 * hits[i] >= total[i]).collect();
    ScrewReport { angle_defects, along_axis_defects, flagged, suspect_poses }
}

/// The finding that the screw report makes on `cal`, if any: a warning for flagged motions
/// between poses the calibration used, a note when every flagged motion involves a pose the
/// robust pipeline already left out.
pub fn screw_findings(report: &ScrewReport, cal: &Calibration) -> Vec<Finding> {
    if report.flagged.is_empty() {
        return Vec::new();
    }
    let motions = &cal.motions;
    let inliers = cal.pose_inliers();
    let left_out = |p: usize| inliers.as_ref().is_some_and(|v| !v.get(p).copied().unwrap_or(true));
    let used: Vec<usize> =
        report.flagged.iter().copied().filter(|&k| !left_out(motions[k].from) && !left_out(motions[k].to)).collect();
    let shown = if used.is_empty() { &report.flagged } else { &used };
    let pairs: Vec<String> =
        shown.iter().take(10).map(|&k| format!("({}, {})", motions[k].from, motions[k].to)).collect();
    let mut message = format!(
        "{} of {} motions have robot and camera screws (rotation angle, translation along the axis) that disagree far beyond the rest, \
         which no X can reconcile: {}{}",
        shown.len(),
        motions.len(),
        pairs.join(", "),
        if shown.len() > 10 { ", ..." } else { "" }
    );
    if !report.suspect_poses.is_empty() {
        message += &format!("; most of them involve poses {}", list(&report.suspect_poses));
    }
    let severity = if used.is_empty() {
        message += " (poses the robust pipeline already left out)";
        Severity::Note
    } else {
        Severity::Warning
    };
    vec![Finding { severity, code: "inconsistent_motions", message }]
}
