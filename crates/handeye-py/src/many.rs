//! `handeye.calibrate_many`: many independent calibrations at once, on every core.
//!
//! The inputs are read into nalgebra types while the GIL is held (numpy is not thread-safe to
//! read without it), the calibrations run in parallel with rayon with the GIL released, and each
//! result becomes a `Calibration` or the `HandEyeError` it raised, in the order of the inputs. An
//! input that fails, to read or to calibrate, fails alone.

use crate::calibration::PyCalibration;
use crate::convert;
use crate::errors::{self, OrPy};
use crate::{options, warn_if_x0_unused};
use handeye::{CalibrateOptions, Error, Location, Setup};
use nalgebra::Matrix4;
use pyo3::prelude::*;
use rayon::prelude::*;
use std::str::FromStr;

/// One input as read: its poses, or why they could not be read.
type Read = Result<(Vec<Matrix4<f64>>, Vec<Matrix4<f64>>), Error>;

/// The poses of input `b` from a `(robot_poses, camera_poses)` pair.
fn read_pair(py: Python<'_>, item: &Bound<'_, PyAny>, b: usize) -> Read {
    let not_a_pair = || {
        Error::invalid(
            Location::at("inputs", b),
            "is not a (robot_poses, camera_poses) pair",
            "pass a list of (robot_poses, camera_poses) pairs of (N, 4, 4) arrays, or two stacked arrays",
        )
    };
    if item.len().map_err(|_| not_a_pair())? != 2 {
        return Err(not_a_pair());
    }
    let robot = item.get_item(0).map_err(|_| not_a_pair())?;
    let camera = item.get_item(1).map_err(|_| not_a_pair())?;
    convert::pose_pair(py, &robot, &camera)
}

/// Entry `b` of the sequence `v` (argument `name`).
fn item<'py>(v: &Bound<'py, PyAny>, b: usize, name: &str) -> Result<Bound<'py, PyAny>, Error> {
    v.get_item(b).map_err(|e| Error::invalid(Location::at(name, b), format!("cannot be read ({e})"), "check it"))
}

/// Every input as read, in order. The containers themselves must be sequences (else the whole
/// call fails); what is inside each is read per input.
fn read_inputs(
    py: Python<'_>,
    first: &Bound<'_, PyAny>,
    second: Option<&Bound<'_, PyAny>>,
) -> Result<Vec<Read>, Error> {
    let length = |v: &Bound<'_, PyAny>, name: &str| {
        v.len().map_err(|_| {
            Error::invalid(
                Location::whole(name),
                "is not a sequence",
                "pass a list of (robot_poses, camera_poses) pairs, or stacked arrays of shape (B, N, 4, 4)",
            )
        })
    };
    match second {
        None => {
            let n = length(first, "inputs")?;
            Ok((0..n).map(|b| read_pair(py, &item(first, b, "inputs")?, b)).collect())
        }
        Some(camera) => {
            let (n, m) = (length(first, "robot_poses")?, length(camera, "camera_poses")?);
            if n != m {
                return Err(Error::ShapeMismatch {
                    location: Location::whole("camera_poses"),
                    expected: format!("as many calibrations as robot_poses ({n})"),
                    got: format!("{m}"),
                    remedy: "stack one (N, 4, 4) batch of camera poses per batch of robot poses".into(),
                });
            }
            Ok((0..n)
                .map(|b| {
                    let robot = convert::batch(py, &item(first, b, "robot_poses")?, "robot_poses")?;
                    let camera = convert::batch(py, &item(camera, b, "camera_poses")?, "camera_poses")?;
                    Ok((robot, camera))
                })
                .collect())
        }
    }
}

/// Calibrates every input, in parallel on `threads` threads (None: one per core).
fn run_all(
    reads: Vec<Read>,
    setup: Setup,
    opts: &CalibrateOptions,
    threads: Option<usize>,
) -> Vec<Result<PyCalibration, Error>> {
    let one = |read: Read| -> Result<PyCalibration, Error> {
        let (robot, camera) = read?;
        let n = robot.len();
        // The wrapper is built here too (findings, report): only the Python objects wait for the GIL.
        handeye::calibrate(&robot, &camera, setup, opts).map(|cal| PyCalibration::live(cal, Some(n)))
    };
    let parallel = |reads: Vec<Read>| reads.into_par_iter().map(one).collect::<Vec<_>>();
    match threads {
        None => parallel(reads),
        Some(t) => match rayon::ThreadPoolBuilder::new().num_threads(t).build() {
            Ok(pool) => pool.install(|| parallel(reads)),
            // No threads to be had: the inputs one after the other.
            Err(_) => reads.into_iter().map(one).collect(),
        },
    }
}

/// Calibrates many independent recordings at once, on every core.
///
/// Args:
///     robot_poses: a list of (robot_poses, camera_poses) pairs, each an (N, 4, 4) array (N may
///         differ between them); or, with `camera_poses`, robot poses stacked as (B, N, 4, 4) (or a
///         list of B (N, 4, 4) arrays).
///     camera_poses: the camera poses stacked like `robot_poses`, or None for a list of pairs.
///     setup, method, inner_method, robust, pairs, x0, max_iterations, tolerance,
///         rotation_tolerance, keep_trace, refine, check, scale: as for `calibrate`, the same for
///         every input (`setup` is required).
///     threads: threads to use (None: one per core).
/// Returns:
///     One entry per input, in order: its `Calibration`, or the `HandEyeError` (an exception
///     instance, not raised) that `calibrate` would have raised for it; one bad input never stops
///     the others. Warnings (`WeakDataWarning`) are issued as `calibrate` issues them, each naming
///     its input.
///
/// Raises:
///     InvalidInputError: bad options (these apply to every input), or containers that are not
///         sequences or whose lengths differ.
#[pyfunction]
#[pyo3(signature = (robot_poses, camera_poses=None, *, setup, method="robust", inner_method="daniilidis", robust=None, pairs="all", x0=None, max_iterations=None, tolerance=1e-10, rotation_tolerance=1e-2, keep_trace=true, refine=None, check=true, threads=None, scale="metric"))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate_many(
    py: Python<'_>,
    robot_poses: &Bound<'_, PyAny>,
    camera_poses: Option<&Bound<'_, PyAny>>,
    setup: &str,
    method: &str,
    inner_method: &str,
    robust: Option<&Bound<'_, PyAny>>,
    pairs: &str,
    x0: Option<&Bound<'_, PyAny>>,
    max_iterations: Option<&Bound<'_, PyAny>>,
    tolerance: f64,
    rotation_tolerance: f64,
    keep_trace: bool,
    refine: Option<&Bound<'_, PyAny>>,
    check: bool,
    threads: Option<usize>,
    scale: &str,
) -> PyResult<Vec<Py<PyAny>>> {
    let prepared = (|| -> Result<_, Error> {
        let setup = Setup::from_str(setup)?;
        let mut opts = options(
            py,
            method,
            inner_method,
            robust,
            pairs,
            x0,
            max_iterations,
            tolerance,
            rotation_tolerance,
            keep_trace,
            refine,
            check,
        )?;
        opts.scale = handeye::CameraScale::from_str(scale)?;
        if threads == Some(0) {
            return Err(Error::invalid(Location::whole("threads"), "is 0", "give a positive number, or None"));
        }
        Ok((setup, opts, read_inputs(py, robot_poses, camera_poses.filter(|c| !c.is_none()))?))
    })();
    let (setup, opts, reads) = prepared.or_py(py)?;
    warn_if_x0_unused(py, &opts)?;
    let results = py.detach(|| run_all(reads, setup, &opts, threads));
    results
        .into_iter()
        .enumerate()
        .map(|(b, result)| match result {
            Ok(cal) => {
                crate::issue_warnings(py, &cal, &format!("calibrate_many input {b}: "))?;
                Ok(Py::new(py, cal)?.into_any())
            }
            Err(e) => Ok(errors::to_py(py, e).into_value(py).into_any()),
        })
        .collect()
}
