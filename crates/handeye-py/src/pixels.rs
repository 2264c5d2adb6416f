//! `handeye._core.calibrate_pixels`: calibration from the detected board points of images, and
//! the `pixels={...}` settings.

use crate::calibration::PyCalibration;
use crate::convert;
use crate::errors::OrPy;
use crate::settings::{NoiseRule, PIXELS};
use handeye::camera::{Camera, LensModel};
use handeye::pixels::Observation;
use handeye::refine::reprojection::{IntrinsicsMode, PixelOptions};
use handeye::{Error, Location, Setup};
use nalgebra::{Matrix3, Vector2, Vector3};
use pyo3::prelude::*;
use std::str::FromStr;

/// The fields of `PixelOptions` the core's check names, and their keys in `pixels=`.
const CORE_NAMES: [(&str, &str); 7] = [
    ("intrinsics", "intrinsics"),
    ("pixel_noise", "pixel_noise_px"),
    ("robot_noise", "robot_noise_deg_mm"),
    ("loss_scale", "loss_scale"),
    ("max_iterations", "max_iterations"),
    ("reject_quantile", "reject_quantile"),
    ("detector_bias", "detector_bias_px"),
];

/// The settings `pixels` asks for.
fn parse_options(pixels: Option<&Bound<'_, PyAny>>) -> Result<PixelOptions, Error> {
    let mut o = PixelOptions::default();
    let Some(value) = pixels.filter(|v| !v.is_none()) else { return Ok(o) };
    for (key, value) in PIXELS.entries(value, "a dict")? {
        match key.as_str() {
            "intrinsics" => {
                let s = PIXELS.string(&key, &value, "fixed")?;
                o.intrinsics = IntrinsicsMode::from_name(&s).map_err(|_| {
                    PIXELS.bad(&key, &format!("is {s:?}"), &format!("use one of {}", IntrinsicsMode::NAMES.join(", ")))
                })?;
            }
            "pixel_noise_px" => {
                o.pixel_noise = if value.is_none() { None } else { Some(PIXELS.number(&key, &value)?) };
            }
            "robot_noise_deg_mm" => o.robot_noise = PIXELS.noise(&key, &value, NoiseRule::PositiveOrExact)?,
            "loss" => o.loss = PIXELS.loss(&key, &value)?,
            "loss_scale" => o.loss_scale = PIXELS.number(&key, &value)?,
            "reject_quantile" => o.reject_quantile = PIXELS.number(&key, &value)?,
            "detector_bias_px" => o.detector_bias = PIXELS.number(&key, &value)?,
            "max_iterations" => o.max_iterations = PIXELS.iterations(&key, &value)?,
            _ => return Err(PIXELS.unknown(&key)),
        }
    }
    // The ranges are the library's to check; its errors name the fields, renamed to the keys.
    o.validate().map_err(|e| PIXELS.renamed(e, &CORE_NAMES))?;
    Ok(o)
}

/// Per image, an (n, d) float array as points, checked.
fn points<const D: usize>(
    py: Python<'_>,
    list: &Bound<'_, PyAny>,
    argument: &str,
) -> Result<Vec<Vec<[f64; D]>>, Error> {
    let not_list = || {
        Error::invalid(
            Location::whole(argument),
            "is not a list of arrays",
            format!("pass one (n, {D}) array per image"),
        )
    };
    let mut out = Vec::new();
    for (i, item) in list.try_iter().map_err(|_| not_list())?.enumerate() {
        let item = item.map_err(|_| not_list())?;
        let name = format!("{argument}[{i}]");
        let arr = convert::float_array(py, &item, &name)?;
        let view = arr.as_array();
        let shape = view.shape().to_vec();
        if shape.len() != 2 || shape[1] != D {
            return Err(Error::ShapeMismatch {
                location: Location::at(argument, i),
                expected: format!("an (n, {D}) array"),
                got: format!("shape {shape:?}"),
                remedy: format!("pass one row of {D} numbers per board point"),
            });
        }
        out.push((0..shape[0]).map(|r| std::array::from_fn(|c| view[[r, c]])).collect());
    }
    Ok(out)
}

/// The camera from a 3 x 3 matrix, its distortion coefficients and the model's name.
fn camera(
    py: Python<'_>,
    matrix: &Bound<'_, PyAny>,
    distortion: &Bound<'_, PyAny>,
    model: &str,
) -> Result<Camera, Error> {
    let k = convert::float_array(py, matrix, "camera_matrix")?;
    let k = k.as_array();
    if k.shape() != [3, 3] {
        return Err(Error::ShapeMismatch {
            location: Location::whole("camera_matrix"),
            expected: "a 3 x 3 array".into(),
            got: format!("shape {:?}", k.shape()),
            remedy: "pass K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]".into(),
        });
    }
    let d = convert::float_array(py, distortion, "distortion")?;
    let dist: Vec<f64> = d.as_array().iter().copied().collect();
    Camera::new(LensModel::from_name(model)?, &Matrix3::from_fn(|r, c| k[[r, c]]), &dist)
}

/// Hand-eye calibration from the pixels of board images.
///
/// Args:
///     robot_poses: (N, 4, 4) base_T_flange of the images, metres.
///     camera_poses: (N, 4, 4) camera_T_target of each image from PnP (the starting point).
///     board_points: N arrays (n_i, 3): the detected board points in the target frame, metres.
///     image_points: N arrays (n_i, 2): their pixels.
///     camera_matrix, distortion, camera_model: the camera (OpenCV's pinhole model, 0/4/5/8/12/14
///         coefficients, or "fisheye", 4).
///     setup: "eye_in_hand" or "eye_to_hand".
///     pixels: settings of the pixel refinement (handeye.PIXEL_KEYS).
///     method, inner_method, robust, pairs, refine, rotation_tolerance: the pose-based calibration
///         that gives the start, as for `calibrate`.
/// Returns:
///     Calibration with X, Y, covariance and `reprojection` (the pixel refinement's report).
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses, board_points, image_points, camera_matrix, distortion, *, setup, camera_model="pinhole", pixels=None, method="robust", inner_method="daniilidis", robust=None, pairs="all", refine=None, rotation_tolerance=1e-2, check=true))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate_pixels(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: &Bound<'_, PyAny>,
    board_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    distortion: &Bound<'_, PyAny>,
    setup: &str,
    camera_model: &str,
    pixels: Option<&Bound<'_, PyAny>>,
    method: &str,
    inner_method: &str,
    robust: Option<&Bound<'_, PyAny>>,
    pairs: &str,
    refine: Option<&Bound<'_, PyAny>>,
    rotation_tolerance: f64,
    check: bool,
) -> PyResult<PyCalibration> {
    let prepared = (|| -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let options = crate::options(
            py,
            method,
            inner_method,
            robust,
            pairs,
            None,
            None,
            1e-10,
            rotation_tolerance,
            false,
            refine,
            check,
        )?;
        let board = points::<3>(py, board_points, "board_points")?;
        let image = points::<2>(py, image_points, "image_points")?;
        if board.len() != image.len() {
            return Err(Error::ShapeMismatch {
                location: Location::whole("image_points"),
                expected: format!("one array per image ({})", board.len()),
                got: format!("{} arrays", image.len()),
                remedy: "pass the board points and pixels of every image".into(),
            });
        }
        let observations: Vec<Observation> = board
            .into_iter()
            .zip(image)
            .map(|(b, u)| {
                (b.iter().map(|p| Vector3::from(*p)).collect(), u.iter().map(|p| Vector2::from(*p)).collect())
            })
            .collect();
        let (robot, camera_t_target) = convert::pose_pair(py, robot_poses, camera_poses)?;
        Ok((
            setup,
            options,
            parse_options(pixels)?,
            camera(py, camera_matrix, distortion, camera_model)?,
            robot,
            camera_t_target,
            observations,
        ))
    })();
    let (setup, options, pixel_options, cam, robot, camera_t_target, observations) = prepared.or_py(py)?;
    let n = robot.len();
    let result = py.detach(|| {
        handeye::pixels::calibrate_pixels(
            &robot,
            &camera_t_target,
            &observations,
            &cam,
            setup,
            &options,
            &pixel_options,
        )
    });
    crate::warned(py, PyCalibration::live(result.or_py(py)?, Some(n)))
}
