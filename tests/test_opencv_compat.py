"""handeye against OpenCV, method by method, and the OpenCV-compatible entry point handeye.opencv.

Two things are checked:

1. handeye.calibrate(..., method=NAME) equals the OpenCV method of the same name on exact data
   (hand-eye: Tsai, Park, Horaud, Andreff, Daniilidis in both setups; robot-world: Shah, Li in
   both setups) -- the mapping of docs/conventions.md ("OpenCV names").
2. handeye.opencv.calibrate_hand_eye / calibrate_robot_world_hand_eye take OpenCV's arguments in
   OpenCV's forms and return what cv2.calibrateHandEye / cv2.calibrateRobotWorldHandEye return,
   on exact and on noisy data.

The data for OpenCV comparisons has every relative robot rotation between 20 and 110 degrees
(`separated_rig`): OpenCV 5.1's Tsai-Lenz (since PR #24897) leaves out every motion whose rotation
has sin(theta/2) outside about [0.15, 0.85], i.e. rotates by less than 17.25 deg or more than about
116.4 deg (measured here with three-pose probes: 17.25 deg dropped, 17.3 kept, 116 kept, 117
dropped; docs/results.md infers the same rule; see test_opencv_tsai_drops_small_and_large_motions),
and with uniformly random orientations it often keeps too few motions and fails ("Not enough
informative motions", logged, not raised), returning a wrong matrix.

cv2 is imported at module level on purpose: without OpenCV these tests fail, they do not skip.
"""

from __future__ import annotations

import subprocess
import sys

import cv2
import handeye
import handeye.opencv as hcv
import numpy as np
import pytest
from rigs import SETUPS, Rig, frobenius, inverse, make_rig, transform
from scipy.spatial.transform import Rotation

HAND_EYE = {  # handeye name -> OpenCV constant
    "tsai_lenz": cv2.CALIB_HAND_EYE_TSAI,
    "park_martin": cv2.CALIB_HAND_EYE_PARK,
    "horaud_dornaika": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
NS = (3, 5, 10, 20)


# --- data -----------------------------------------------------------------------------------------

def separated_robot_poses(seed: int, n: int, lo_deg: float = 20.0, max_deg: float = 55.0) -> np.ndarray:
    """n robot poses whose orientations lie within `max_deg` of a random orientation and are
    pairwise at least `lo_deg` apart, so every relative rotation is in [lo_deg, 2 max_deg]."""
    rng = np.random.default_rng(50_000 + seed)
    base = Rotation.random(random_state=rng)
    rotations = []
    while len(rotations) < n:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        r = base * Rotation.from_rotvec(axis * np.radians(max_deg) * rng.uniform(0.0, 1.0) ** (1 / 3))
        if all((q.inv() * r).magnitude() >= np.radians(lo_deg) for q in rotations):
            rotations.append(r)
    return np.array([transform(r.as_matrix(), rng.uniform(-0.5, 0.5, 3)) for r in rotations])


def relative_angles_deg(rig: Rig) -> np.ndarray:
    g = rig.robot_poses
    return np.array([np.degrees(Rotation.from_matrix(g[i, :3, :3].T @ g[j, :3, :3]).magnitude())
                     for i in range(rig.n) for j in range(i + 1, rig.n)])


def separated_rig(seed: int, n: int, setup: str, noisy: bool = False) -> Rig:
    rig = make_rig(seed, n, setup, noisy=noisy, robot_poses=separated_robot_poses(seed, n))
    angles = relative_angles_deg(rig)
    assert angles.min() >= 20.0 - 1e-9 and angles.max() <= 110.0 + 1e-9
    return rig


def gripper2base(rig: Rig) -> np.ndarray:
    """What OpenCV's calibrateHandEye takes as gripper2base: base_T_flange (eye-in-hand), or its
    inverse base2gripper (eye-to-hand, where OpenCV then returns cam2base)."""
    return rig.robot_poses if rig.setup == "eye_in_hand" else np.array([inverse(p) for p in rig.robot_poses])


def base2gripper(rig: Rig) -> np.ndarray:
    """What OpenCV's calibrateRobotWorldHandEye takes as base2gripper: inv(base_T_flange)
    (eye-in-hand), or base_T_flange itself (eye-to-hand: the target on the flange is the "world")."""
    return np.array([inverse(p) for p in rig.robot_poses]) if rig.setup == "eye_in_hand" else rig.robot_poses


def rotations(poses):
    return [p[:3, :3].copy() for p in poses]


def translations(poses, shape=(3, 1)):
    return [p[:3, 3].reshape(shape).copy() for p in poses]


def rotation_vectors(poses, shape=(3, 1)):
    return [cv2.Rodrigues(np.ascontiguousarray(p[:3, :3]))[0].reshape(shape) for p in poses]


def hand_eye_args(rig: Rig):
    g = gripper2base(rig)
    c = rig.camera_poses
    return rotations(g), translations(g), rotations(c), translations(c)


def robot_world_args(rig: Rig):
    c = rig.camera_poses
    b = base2gripper(rig)
    return rotations(c), translations(c), rotations(b), translations(b)


def as_transform(r, t) -> np.ndarray:
    return transform(np.asarray(r), np.asarray(t).ravel())


def opencv_hand_eye(rig: Rig, method: int) -> np.ndarray:
    """cv2.calibrateHandEye as a 4x4: flange_T_camera (eye-in-hand) or base_T_camera (eye-to-hand)."""
    return as_transform(*cv2.calibrateHandEye(*hand_eye_args(rig), method=method))


def opencv_robot_world(rig: Rig, method: int):
    """cv2.calibrateRobotWorldHandEye as handeye's (X, Y): X = inv(gripper2cam), Y = inv(base2world)."""
    r_b2w, t_b2w, r_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(*robot_world_args(rig), method=method)
    return inverse(as_transform(r_g2c, t_g2c)), inverse(as_transform(r_b2w, t_b2w))


def wrapper_hand_eye(rig: Rig, method) -> np.ndarray:
    return as_transform(*hcv.calibrate_hand_eye(*hand_eye_args(rig), method=method))


def wrapper_robot_world(rig: Rig, method):
    r_b2w, t_b2w, r_g2c, t_g2c = hcv.calibrate_robot_world_hand_eye(*robot_world_args(rig), method=method)
    return inverse(as_transform(r_g2c, t_g2c)), inverse(as_transform(r_b2w, t_b2w))


# --- the module itself ------------------------------------------------------------------------------

def test_constants_have_opencv_values():
    for name in ("CALIB_HAND_EYE_TSAI", "CALIB_HAND_EYE_PARK", "CALIB_HAND_EYE_HORAUD", "CALIB_HAND_EYE_ANDREFF",
                 "CALIB_HAND_EYE_DANIILIDIS", "CALIB_ROBOT_WORLD_HAND_EYE_SHAH", "CALIB_ROBOT_WORLD_HAND_EYE_LI"):
        assert getattr(hcv, name) == int(getattr(cv2, name)), name
    assert (hcv.CALIB_HAND_EYE_TSAI, hcv.CALIB_HAND_EYE_PARK, hcv.CALIB_HAND_EYE_HORAUD, hcv.CALIB_HAND_EYE_ANDREFF,
            hcv.CALIB_HAND_EYE_DANIILIDIS) == (0, 1, 2, 3, 4)
    assert (hcv.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, hcv.CALIB_ROBOT_WORLD_HAND_EYE_LI) == (0, 1)
    assert {hcv.HAND_EYE_METHODS[v] for v in HAND_EYE.values()} == set(HAND_EYE)
    assert {HAND_EYE[name]: name for name in HAND_EYE} == hcv.HAND_EYE_METHODS
    assert {ROBOT_WORLD[name]: name for name in ROBOT_WORLD} == hcv.ROBOT_WORLD_HAND_EYE_METHODS


def test_importing_handeye_opencv_does_not_import_cv2():
    code = "import sys, handeye.opencv; assert 'cv2' not in sys.modules, 'cv2 imported'; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_handeye_opencv_is_a_submodule():
    import handeye.opencv as again

    assert again is hcv
    assert handeye.opencv is hcv
    assert callable(hcv.calibrate_hand_eye) and callable(hcv.calibrate_robot_world_hand_eye)


@pytest.mark.parametrize("setup", SETUPS)
def test_the_opencv_mapping_recovers_the_truth(setup):
    """The helpers above call OpenCV correctly (so a mismatch below is handeye's)."""
    rig = separated_rig(0, 8, setup)
    for method in HAND_EYE.values():
        assert frobenius(opencv_hand_eye(rig, method), rig.X) < 1e-9
    for method in ROBOT_WORLD.values():
        X, Y = opencv_robot_world(rig, method)
        assert frobenius(X, rig.X) < 1e-9
        assert frobenius(Y, rig.W) < 1e-9


# --- handeye.calibrate equals OpenCV on exact data ------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", sorted(HAND_EYE))
def test_handeye_equals_opencv_hand_eye_on_exact_data(method, setup, n, seed):
    rig = separated_rig(10 + seed, n, setup)
    ours = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method).X
    theirs = opencv_hand_eye(rig, HAND_EYE[method])
    assert frobenius(ours, theirs) < 1e-9
    assert frobenius(ours, rig.X) < 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", sorted(ROBOT_WORLD))
def test_handeye_equals_opencv_robot_world_on_exact_data(method, setup, n, seed):
    """X = inv(gripper2cam), Y = inv(base2world); eye-to-hand passes base_T_flange as base2gripper,
    and then Y = flange_T_target. Random orientations (OpenCV's robot-world methods have no filter)."""
    rig = make_rig(20 + seed, n, setup)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
    X, Y = opencv_robot_world(rig, ROBOT_WORLD[method])
    assert frobenius(cal.X, X) < 1e-9
    assert frobenius(cal.Y, Y) < 1e-9
    assert frobenius(cal.X, rig.X) < 1e-9
    assert frobenius(cal.Y, rig.W) < 1e-9


# --- handeye.opencv gives OpenCV's answer ---------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", sorted(HAND_EYE))
def test_calibrate_hand_eye_equals_opencv_on_exact_data(method, setup, n, seed):
    rig = separated_rig(30 + seed, n, setup)
    theirs = opencv_hand_eye(rig, HAND_EYE[method])
    assert frobenius(wrapper_hand_eye(rig, HAND_EYE[method]), theirs) < 1e-9
    assert frobenius(wrapper_hand_eye(rig, method), theirs) < 1e-9  # handeye's name works too


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", ["tsai_lenz", "park_martin", "horaud_dornaika"])
def test_calibrate_hand_eye_equals_opencv_on_noisy_data(method, setup, n, seed):
    """Relative rotations of 20..110 deg, camera poses with 0.002 rad / 2 mm noise: the same
    answer as OpenCV (measured: <= 6e-15 Frobenius, Park with N = 3 <= 3e-13)."""
    rig = separated_rig(40 + seed, n, setup, noisy=True)
    ours = wrapper_hand_eye(rig, HAND_EYE[method])
    theirs = opencv_hand_eye(rig, HAND_EYE[method])
    assert frobenius(ours, theirs) < 1e-9


# Regression: one build solved the dual-quaternion system with translations divided by the
# motions' mean length, which reweighs the dual rows against the real ones, so on noisy data it was
# no longer OpenCV's Daniilidis (up to 1.06 deg / 2.8 mm apart at N = 3, and 12% worse in median
# rotation error at N = 10). The estimator works in the caller's units again, as OpenCV's does.
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
def test_calibrate_hand_eye_daniilidis_equals_opencv_on_noisy_data(setup, n):
    worst = 0.0
    for seed in range(5):
        rig = separated_rig(40 + seed, n, setup, noisy=True)
        ours = wrapper_hand_eye(rig, hcv.CALIB_HAND_EYE_DANIILIDIS)
        theirs = opencv_hand_eye(rig, cv2.CALIB_HAND_EYE_DANIILIDIS)
        worst = max(worst, frobenius(ours, theirs))
    assert worst < 1e-9, worst


@pytest.mark.parametrize("setup", SETUPS)
def test_calibrate_hand_eye_andreff_on_noisy_data_is_close_to_opencv(setup):
    """By design not identical: both solve the joint 12-unknown Kronecker system, but handeye
    weighs its rotation and translation rows by their residual noise, OpenCV by the unit (metres),
    and handeye refits the translation with the projected rotation. Required here: close to OpenCV's answer and about
    as close to the truth (the accuracy benchmark measures the difference on OpenCV's protocol)."""
    ours_err, theirs_err = [], []
    for n in NS:
        for seed in range(15):
            rig = separated_rig(60 + seed, n, setup, noisy=True)
            ours = wrapper_hand_eye(rig, hcv.CALIB_HAND_EYE_ANDREFF)
            theirs = opencv_hand_eye(rig, cv2.CALIB_HAND_EYE_ANDREFF)
            rot, trans = handeye.transform_difference(ours, theirs)
            assert frobenius(ours, theirs) > 1e-9  # they do differ ...
            if n == 3:
                assert rot < 0.5 and trans < 30.0, (n, seed, rot, trans)
            else:
                assert rot < 0.5 and trans < 10.0, (n, seed, rot, trans)  # ... but not by much
                ours_err.append(handeye.transform_difference(ours, rig.X))
                theirs_err.append(handeye.transform_difference(theirs, rig.X))
    ours_err, theirs_err = np.median(ours_err, axis=0), np.median(theirs_err, axis=0)
    assert ours_err[0] < 1.2 * theirs_err[0] and ours_err[1] < 1.2 * theirs_err[1]


def test_calibrate_hand_eye_is_not_handeye_calibrate_on_noisy_data():
    """Why calibrate_hand_eye hands handeye the poses in reverse order: OpenCV forms motion (i, j)
    from pose j to pose i, handeye.calibrate from i to j. The rotation steps do not care, but the
    least-squares translation (R_A - I) t = R_X t_B - t_A of Tsai-Lenz, Park-Martin and
    Horaud-Dornaika does on noisy data. Measured (20 data sets, N = 10, 2 mm noise): the plain
    handeye.calibrate answer is up to 0.54 mm (median 0.31 mm) from OpenCV's, with the same
    rotation (<= 1e-13 deg). Daniilidis' SVD does not depend on the direction (1e-15)."""
    worst = {"tsai_lenz": 0.0, "park_martin": 0.0, "horaud_dornaika": 0.0}
    for seed in range(20):
        rig = separated_rig(80 + seed, 10, "eye_in_hand", noisy=True)
        for method in worst:
            plain = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method=method).X
            reversed_ = handeye.calibrate(rig.robot_poses[::-1], rig.camera_poses[::-1], setup="eye_in_hand",
                                          method=method).X
            theirs = opencv_hand_eye(rig, HAND_EYE[method])
            assert frobenius(reversed_, theirs) < 1e-9
            rot, trans = handeye.transform_difference(plain, theirs)
            assert rot < 1e-6  # the rotation is OpenCV's either way
            worst[method] = max(worst[method], trans)
        plain = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method="daniilidis").X
        reversed_ = handeye.calibrate(rig.robot_poses[::-1], rig.camera_poses[::-1], setup="eye_in_hand",
                                      method="daniilidis").X
        assert frobenius(plain, reversed_) < 1e-9
    for method, value in worst.items():
        assert 0.1 < value < 5.0, (method, value)


def _opencv_motions(rig: Rig):
    """OpenCV's motions: Hgij = inv(g_j) g_i, Hcij = c_j inv(c_i), for i < j."""
    g, c = gripper2base(rig), rig.camera_poses
    return [(inverse(g[j]) @ g[i], c[j] @ inverse(c[i])) for i in range(rig.n) for j in range(i + 1, rig.n)]


@pytest.mark.parametrize("setup", SETUPS)
def test_opencv_tsai_drops_small_and_large_motions(setup):
    """OpenCV 5.1's Tsai-Lenz leaves out motions with sin(theta/2) < 0.15 (theta < 17.25 deg) or
    above about 0.85 (theta > 116.4 deg); handeye's tsai_lenz uses every motion, and the port
    handeye.opencv does as OpenCV. Data with pairs of nearly equal orientations (motions of 2..6
    deg) and the rest 20..114 deg: OpenCV's answer is handeye's Tsai-Lenz on the motions between
    17.3 and 116 deg only, which the port returns; handeye.calibrate's (all motions) differs from it
    (here by up to a few tenths of a degree / a few mm)."""
    differs = 0
    for seed in range(5):
        rng = np.random.default_rng(90 + seed)
        base = separated_robot_poses(90 + seed, 6, lo_deg=40.0, max_deg=50.0)
        twins = []
        for p in base[:4]:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            twin = p.copy()
            twin[:3, :3] = p[:3, :3] @ Rotation.from_rotvec(axis * np.radians(rng.uniform(2, 6))).as_matrix()
            twin[:3, 3] += rng.uniform(-0.05, 0.05, 3)
            twins.append(twin)
        rig = make_rig(90 + seed, 10, setup, noisy=True, robot_poses=np.concatenate([base, np.array(twins)]))
        motions = _opencv_motions(rig)
        angles = np.array([np.degrees(Rotation.from_matrix(a[:3, :3]).magnitude()) for a, _ in motions])
        assert np.all((angles < 10.0) | ((angles > 20.0) & (angles < 114.0)))
        kept = [m for m, angle in zip(motions, angles) if 17.3 < angle < 116.0]
        subset = handeye.solve_axxb(np.array([a for a, _ in kept]), np.array([b for _, b in kept]),
                                    method="tsai_lenz").X
        theirs = opencv_hand_eye(rig, cv2.CALIB_HAND_EYE_TSAI)
        assert frobenius(subset, theirs) < 1e-9
        assert frobenius(wrapper_hand_eye(rig, cv2.CALIB_HAND_EYE_TSAI), theirs) < 1e-9
        ours = handeye.calibrate(rig.robot_poses[::-1].copy(), rig.camera_poses[::-1].copy(), setup=setup,
                                 method="tsai_lenz").X
        rot, trans = handeye.transform_difference(ours, theirs)
        assert rot < 1.0 and trans < 10.0
        differs += frobenius(ours, theirs) > 1e-6
    assert differs == 5


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("method", sorted(ROBOT_WORLD))
def test_calibrate_robot_world_hand_eye_equals_opencv(method, noisy, setup, n, seed):
    """Random orientations. Exact data: OpenCV's answer for both methods. Noisy data: Shah's
    answer is OpenCV's (measured <= 2e-12); Li's is not since commit 7821b58, which solves Li's
    linear system with the translations in units of their mean length (unit-invariant weighting
    of translation rows against rotation rows; before it, Li equalled OpenCV's to 1e-13).
    Measured for li (0.002 rad / 2 mm, 40 data sets per N): X up to 0.09 deg / 2.7 mm and Y
    0.09 deg / 2.0 mm from OpenCV's with N = 3; 0.026 deg / 0.27 mm with N = 5; 0.023 deg /
    0.13 mm with N = 10; 0.018 deg / 0.05 mm with N = 20; median errors against the truth
    within a few percent of OpenCV's either way (test below)."""
    rig = make_rig(100 + seed, n, setup, noisy=noisy)
    ours = wrapper_robot_world(rig, ROBOT_WORLD[method])
    theirs = opencv_robot_world(rig, ROBOT_WORLD[method])
    ours_by_name = wrapper_robot_world(rig, method)
    assert frobenius(ours_by_name[0], ours[0]) < 1e-12 and frobenius(ours_by_name[1], ours[1]) < 1e-12
    if method == "li" and noisy:
        for a, b in zip(ours, theirs):
            rot, trans = handeye.transform_difference(a, b)
            assert rot < (0.3 if n == 3 else 0.1) and trans < (10.0 if n == 3 else 1.0), (rot, trans)
    else:
        assert frobenius(ours[0], theirs[0]) < 1e-9
        assert frobenius(ours[1], theirs[1]) < 1e-9
    if not noisy:
        assert frobenius(ours[0], rig.X) < 1e-9 and frobenius(ours[1], rig.W) < 1e-9


def test_calibrate_robot_world_hand_eye_li_on_noisy_data_is_as_accurate_as_opencv():
    ours_err, theirs_err = [], []
    for setup in SETUPS:
        for n in (5, 10, 20):
            for seed in range(20):
                rig = make_rig(100 + seed, n, setup, noisy=True)
                ours = wrapper_robot_world(rig, hcv.CALIB_ROBOT_WORLD_HAND_EYE_LI)
                theirs = opencv_robot_world(rig, cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI)
                ours_err.append([*handeye.transform_difference(ours[0], rig.X),
                                 *handeye.transform_difference(ours[1], rig.W)])
                theirs_err.append([*handeye.transform_difference(theirs[0], rig.X),
                                   *handeye.transform_difference(theirs[1], rig.W)])
    ours_med, theirs_med = np.median(ours_err, axis=0), np.median(theirs_err, axis=0)
    assert np.all(ours_med < 1.1 * theirs_med), (ours_med, theirs_med)


@pytest.mark.parametrize("method", sorted(ROBOT_WORLD))
def test_handeye_calibrate_robot_world_on_noisy_data_vs_opencv(method):
    """handeye.calibrate's shah/li weigh the residuals of base_T_flange X = Y target_T_camera in the
    base frame; OpenCV (and so handeye.opencv) solves world2cam base2world = gripper2cam
    base2gripper, residuals in the camera frame. Same answer on exact data (above). On noisy data
    (0.002 rad / 2 mm on the camera poses, 40 data sets per N over both setups), measured:

    - shah: identical rotations (<= 3e-12 deg: the Kronecker SVD is the same), translations apart
      by up to 1.6 mm (N = 3), 0.8 mm (N = 5), 0.65 mm (N = 10), 0.5 mm (N = 20);
    - li (at 7821b58, with its unit-free weighting): rotations apart by up to 0.072 deg,
      translations by up to 8.6 mm (X) / 18.6 mm (Y) with N = 3, 1.4 / 3.1 mm with N = 5,
      0.9 / 1.9 mm with N = 10, 0.5 / 1.4 mm with N = 20;
    - both as close to the truth as OpenCV (median X errors for N >= 5 within a few percent; li's
      translation median at N = 5 is 1.31 mm against OpenCV's 1.19 mm, at N = 20 0.50 / 0.47 mm).
    """
    ours_err, theirs_err = [], []
    for setup in SETUPS:
        for n in NS:
            for seed in range(20):
                rig = make_rig(200 + seed, n, setup, noisy=True)
                cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup, method=method)
                X, Y = opencv_robot_world(rig, ROBOT_WORLD[method])
                for ours, theirs in ((cal.X, X), (cal.Y, Y)):
                    rot, trans = handeye.transform_difference(ours, theirs)
                    assert rot < (1e-6 if method == "shah" else 0.2), (setup, n, seed, rot)
                    assert trans < (40.0 if n == 3 else 6.0), (setup, n, seed, trans)
                if n >= 5:
                    ours_err.append(handeye.transform_difference(cal.X, rig.X))
                    theirs_err.append(handeye.transform_difference(X, rig.X))
    ours_err, theirs_err = np.median(ours_err, axis=0), np.median(theirs_err, axis=0)
    assert ours_err[0] < 1.25 * theirs_err[0] and ours_err[1] < 1.25 * theirs_err[1]


# --- OpenCV's argument forms ------------------------------------------------------------------------

def _forms(poses):
    """OpenCV's ways of passing one R and one t argument: (name, R, t, what to hand OpenCV)."""
    rv = {shape: rotation_vectors(poses, shape) for shape in ((3,), (3, 1), (1, 3))}
    r33, t31 = rotations(poses), translations(poses, (3, 1))
    return {
        "lists of 3x3 and (3,1)": (r33, t31, (r33, t31)),
        "lists of 3x3 and (3,)": (r33, translations(poses, (3,)), (r33, translations(poses, (3,)))),
        "rotation vectors (3,)": (rv[(3,)], t31, (rv[(3,)], t31)),
        "rotation vectors (3,1)": (rv[(3, 1)], t31, (rv[(3, 1)], t31)),
        "rotation vectors (1,3)": (rv[(1, 3)], t31, (rv[(1, 3)], t31)),
        # OpenCV's calibrateHandEye silently drops (1, 3) translations (its convertTo into the 3x1
        # column reallocates instead of writing): measured 0.16 Frobenius off the truth. Compare with
        # OpenCV given the same values as (3, 1).
        "translations (1,3)": (r33, translations(poses, (1, 3)), (r33, t31)),
        "tuples": (tuple(r33), tuple(t31), (tuple(r33), tuple(t31))),
        "arrays (N,3,3) and (N,3,1)": (np.array(r33), np.array(t31), (np.array(r33), np.array(t31))),
        "arrays of rotation vectors (N,3,1)": (np.array(rv[(3, 1)]), np.array(t31),
                                                (np.array(rv[(3, 1)]), np.array(t31))),
        "arrays of rotation vectors (N,3)": (np.array(rv[(3,)]), np.array(t31), (np.array(rv[(3,)]), np.array(t31))),
    }


FORMS = list(_forms(np.tile(np.eye(4), (3, 1, 1))))


@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("method", sorted(HAND_EYE))
def test_calibrate_hand_eye_argument_forms(method, form, noisy):
    rig = separated_rig(120, 8, "eye_in_hand", noisy=noisy)
    r_g, t_g, cv_g = _forms(gripper2base(rig))[form]
    r_c, t_c, cv_c = _forms(rig.camera_poses)[form]
    R, t = hcv.calibrate_hand_eye(r_g, t_g, r_c, t_c, method=HAND_EYE[method])
    R_cv, t_cv = cv2.calibrateHandEye(cv_g[0], cv_g[1], cv_c[0], cv_c[1], method=HAND_EYE[method])
    # The forms themselves are read exactly: every form gives the answer of the first one.
    r0, t0, _ = _forms(gripper2base(rig))[FORMS[0]]
    r1, t1, _ = _forms(rig.camera_poses)[FORMS[0]]
    reference = as_transform(*hcv.calibrate_hand_eye(r0, t0, r1, t1, method=HAND_EYE[method]))
    assert frobenius(as_transform(R, t), reference) < 1e-12
    tolerance = 1e-9 if (method != "andreff" or not noisy) else None
    if tolerance is None:  # noisy andreff (by design): close, not equal
        rot, trans = handeye.transform_difference(as_transform(R, t), as_transform(R_cv, t_cv))
        assert rot < 0.5 and trans < 10.0
    else:
        assert frobenius(as_transform(R, t), as_transform(R_cv, t_cv)) < tolerance
    if not noisy:
        assert frobenius(as_transform(R, t), rig.X) < 1e-9


@pytest.mark.parametrize("noisy", [False, True])
@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("method", sorted(ROBOT_WORLD))
def test_calibrate_robot_world_hand_eye_argument_forms(method, form, noisy):
    rig = make_rig(121, 8, "eye_in_hand", noisy=noisy)
    r_w, t_w, cv_w = _forms(rig.camera_poses)[form]
    r_b, t_b, cv_b = _forms(base2gripper(rig))[form]
    if form in ("lists of 3x3 and (3,)",):
        # OpenCV's calibrateRobotWorldHandEye refuses (3,) and (1,3) translations (a gemm size
        # assertion); handeye.opencv takes them. Compare with OpenCV given (3, 1).
        cv_w, cv_b = (cv_w[0], translations(rig.camera_poses)), (cv_b[0], translations(base2gripper(rig)))
    ours = hcv.calibrate_robot_world_hand_eye(r_w, t_w, r_b, t_b, method=ROBOT_WORLD[method])
    theirs = cv2.calibrateRobotWorldHandEye(cv_w[0], cv_w[1], cv_b[0], cv_b[1], method=ROBOT_WORLD[method])
    # The forms themselves are read exactly: every form gives the answer of the first one.
    first = [_forms(p)[FORMS[0]][:2] for p in (rig.camera_poses, base2gripper(rig))]
    reference = hcv.calibrate_robot_world_hand_eye(*first[0], *first[1], method=ROBOT_WORLD[method])
    assert max(float(np.abs(a - b).max()) for a, b in zip(ours, reference)) < 1e-12
    pairs = ((as_transform(ours[0], ours[1]), as_transform(theirs[0], theirs[1])),
             (as_transform(ours[2], ours[3]), as_transform(theirs[2], theirs[3])))
    for a, b in pairs:
        if method == "li" and noisy:  # not OpenCV's since 7821b58 (see above): close
            rot, trans = handeye.transform_difference(a, b)
            assert rot < 0.1 and trans < 1.0
        else:
            assert frobenius(a, b) < 1e-9
    if not noisy:
        assert frobenius(inverse(as_transform(ours[2], ours[3])), rig.X) < 1e-9
        assert frobenius(inverse(as_transform(ours[0], ours[1])), rig.W) < 1e-9


def test_opencv_refuses_some_translation_forms_that_we_take():
    """The evidence for the two special cases of the form tests above."""
    rig = make_rig(122, 6, "eye_in_hand")
    g, c = gripper2base(rig), rig.camera_poses
    R, t = cv2.calibrateHandEye(rotations(g), translations(g, (1, 3)), rotations(c), translations(c, (1, 3)))
    assert frobenius(as_transform(R, t), rig.X) > 1e-2  # OpenCV: silently wrong
    R, t = hcv.calibrate_hand_eye(rotations(g), translations(g, (1, 3)), rotations(c), translations(c, (1, 3)))
    assert frobenius(as_transform(R, t), rig.X) < 1e-9
    b = base2gripper(rig)
    for shape in ((3,), (1, 3)):
        with pytest.raises(cv2.error):
            cv2.calibrateRobotWorldHandEye(rotations(c), translations(c, shape), rotations(b), translations(b, shape))
        out = hcv.calibrate_robot_world_hand_eye(rotations(c), translations(c, shape), rotations(b),
                                                 translations(b, shape))
        assert frobenius(inverse(as_transform(out[2], out[3])), rig.X) < 1e-9


@pytest.mark.parametrize("method", sorted(HAND_EYE))
def test_calibrate_hand_eye_float32_and_integer_inputs(method):
    """float32 inputs, as OpenCV takes them. handeye projects the float32 rotations (orthonormal to
    ~1e-7 only) onto SO(3), OpenCV uses them as they are: measured <= 2.1e-8 apart."""
    rig = separated_rig(130, 8, "eye_in_hand")
    args32 = [[np.asarray(a, dtype=np.float32) for a in arg] for arg in hand_eye_args(rig)]
    R, t = hcv.calibrate_hand_eye(*args32, method=HAND_EYE[method])
    R_cv, t_cv = cv2.calibrateHandEye(*args32, method=HAND_EYE[method])
    assert R.dtype == np.float64 and t.dtype == np.float64
    assert frobenius(as_transform(R, t), as_transform(R_cv, t_cv)) < 1e-6
    assert frobenius(as_transform(R, t), rig.X) < 1e-5
    # Integers are taken as the numbers they are (here translations in whole millimetres).
    g, c = gripper2base(rig), rig.camera_poses
    t_g = [np.round(p[:3, 3] * 1000).astype(np.int64).reshape(3, 1) for p in g]
    t_c = [np.round(p[:3, 3] * 1000).astype(np.int32).reshape(3, 1) for p in c]
    as_int = as_transform(*hcv.calibrate_hand_eye(rotations(g), t_g, rotations(c), t_c, method=HAND_EYE[method]))
    as_float = as_transform(*hcv.calibrate_hand_eye(rotations(g), [a.astype(np.float64) for a in t_g], rotations(c),
                                                     [a.astype(np.float64) for a in t_c], method=HAND_EYE[method]))
    assert frobenius(as_int, as_float) == 0.0
    identity = [np.eye(3, dtype=np.int64)] * 3
    with pytest.raises(handeye.DegenerateMotionError):  # integer rotation matrices are fine too (no motion here)
        hcv.calibrate_hand_eye(identity, t_g[:3], identity, t_c[:3], method=HAND_EYE[method])


@pytest.mark.parametrize("method", sorted(ROBOT_WORLD))
def test_calibrate_robot_world_hand_eye_float32(method):
    """As above (measured <= 8e-9 apart)."""
    rig = make_rig(131, 8, "eye_in_hand")
    args32 = [[np.asarray(a, dtype=np.float32) for a in arg] for arg in robot_world_args(rig)]
    ours = hcv.calibrate_robot_world_hand_eye(*args32, method=ROBOT_WORLD[method])
    theirs = cv2.calibrateRobotWorldHandEye(*args32, method=ROBOT_WORLD[method])
    assert all(a.dtype == np.float64 for a in ours)
    assert frobenius(as_transform(ours[0], ours[1]), as_transform(theirs[0], theirs[1])) < 1e-6
    assert frobenius(as_transform(ours[2], ours[3]), as_transform(theirs[2], theirs[3])) < 1e-6


def test_returned_types_and_shapes_equal_opencv():
    rig = separated_rig(140, 6, "eye_in_hand")
    ours = hcv.calibrate_hand_eye(*hand_eye_args(rig))
    theirs = cv2.calibrateHandEye(*hand_eye_args(rig))
    assert type(ours) is tuple and len(ours) == len(theirs) == 2
    for a, b in zip(ours, theirs):
        assert type(a) is type(b) is np.ndarray
        assert a.shape == b.shape and a.dtype == b.dtype
    assert ours[0].shape == (3, 3) and ours[1].shape == (3, 1) and ours[0].dtype == np.float64
    ours = hcv.calibrate_robot_world_hand_eye(*robot_world_args(rig))
    theirs = cv2.calibrateRobotWorldHandEye(*robot_world_args(rig))
    assert type(ours) is tuple and len(ours) == len(theirs) == 4
    for a, b in zip(ours, theirs):
        assert type(a) is type(b) is np.ndarray
        assert a.shape == b.shape and a.dtype == b.dtype
    assert [a.shape for a in ours] == [(3, 3), (3, 1), (3, 3), (3, 1)]
    assert all(a.flags.c_contiguous and a.flags.writeable for a in ours)


def test_default_methods_are_opencvs():
    rig = separated_rig(141, 8, "eye_in_hand", noisy=True)
    assert frobenius(as_transform(*hcv.calibrate_hand_eye(*hand_eye_args(rig))),
                     as_transform(*cv2.calibrateHandEye(*hand_eye_args(rig)))) < 1e-9  # both Tsai
    ours = hcv.calibrate_robot_world_hand_eye(*robot_world_args(rig))
    theirs = cv2.calibrateRobotWorldHandEye(*robot_world_args(rig))  # both Shah
    assert max(float(np.abs(a - b).max()) for a, b in zip(ours, theirs)) < 1e-9


def test_eye_to_hand_through_the_opencv_entry_points():
    """As with OpenCV: base2gripper passed as gripper2base gives cam2base = base_T_camera; for the
    robot-world function gripper2base passed as base2gripper gives target_T_flange and camera_T_base."""
    rig = separated_rig(142, 8, "eye_to_hand")
    g2b = [inverse(p) for p in rig.robot_poses]  # base2gripper, in the gripper2base slot
    R, t = hcv.calibrate_hand_eye(rotations(g2b), translations(g2b), rotations(rig.camera_poses),
                                  translations(rig.camera_poses), method=hcv.CALIB_HAND_EYE_PARK)
    assert frobenius(as_transform(R, t), rig.X) < 1e-9
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_to_hand", method="park_martin")
    assert frobenius(as_transform(R, t), cal.X) < 1e-9
    out = hcv.calibrate_robot_world_hand_eye(rotations(rig.camera_poses), translations(rig.camera_poses),
                                             rotations(rig.robot_poses), translations(rig.robot_poses))
    assert frobenius(as_transform(out[0], out[1]), inverse(rig.W)) < 1e-9  # target_T_flange
    assert frobenius(as_transform(out[2], out[3]), inverse(rig.X)) < 1e-9  # camera_T_base


def test_other_handeye_methods_by_name():
    rig = separated_rig(143, 8, "eye_in_hand")
    for method in handeye.METHODS:
        assert frobenius(as_transform(*hcv.calibrate_hand_eye(*hand_eye_args(rig), method=method)), rig.X) < 1e-9


# --- errors ------------------------------------------------------------------------------------------------

@pytest.fixture
def he_args():
    return [list(a) for a in hand_eye_args(separated_rig(150, 6, "eye_in_hand"))]


@pytest.fixture
def rw_args():
    return [list(a) for a in robot_world_args(make_rig(151, 6, "eye_in_hand"))]


HE_NAMES = ("R_gripper2base", "t_gripper2base", "R_target2cam", "t_target2cam")
RW_NAMES = ("R_world2cam", "t_world2cam", "R_base2gripper", "t_base2gripper")


def _raises(fn, args, match):
    with pytest.raises(handeye.InvalidInputError, match=match) as info:
        fn(*args)
    assert isinstance(info.value, ValueError)
    return info.value


@pytest.mark.parametrize("which", range(4))
def test_mismatched_lengths_name_the_argument(he_args, rw_args, which):
    for fn, args, names in ((hcv.calibrate_hand_eye, he_args, HE_NAMES),
                            (hcv.calibrate_robot_world_hand_eye, rw_args, RW_NAMES)):
        args = list(args)
        args[which] = args[which][:5]
        exc = _raises(fn, args, names[which])
        assert "5" in str(exc) and "6" in str(exc)


@pytest.mark.parametrize("which", range(4))
@pytest.mark.parametrize("bad", ["shape", "nan", "inf", "text"])
def test_bad_entries_name_the_argument_and_index(he_args, rw_args, which, bad):
    for fn, args, names in ((hcv.calibrate_hand_eye, he_args, HE_NAMES),
                            (hcv.calibrate_robot_world_hand_eye, rw_args, RW_NAMES)):
        args = [list(a) for a in args]
        entry = np.array(args[which][3], dtype=float)
        if bad == "shape":
            entry = np.zeros((3, 4)) if which % 2 == 0 else np.zeros(4)
        elif bad == "nan":
            entry.flat[1] = np.nan
        elif bad == "inf":
            entry.flat[0] = -np.inf
        else:
            entry = np.array(["a", "b", "c"])
        args[which][3] = entry
        exc = _raises(fn, args, rf"{names[which]}\[3\]")
        assert exc.argument == names[which] and exc.index == 3


@pytest.mark.parametrize("bad", ["nan", "shape (2,)", "shape (3,3,1)"])
def test_bad_rotation_vectors(he_args, bad):
    args = [list(a) for a in he_args]
    args[2] = rotation_vectors(separated_rig(150, 6, "eye_in_hand").camera_poses, (3, 1))
    args[2][4] = {"nan": np.array([[0.1], [np.nan], [0.2]]), "shape (2,)": np.zeros(2),
                  "shape (3,3,1)": np.zeros((3, 3, 1))}[bad]
    _raises(hcv.calibrate_hand_eye, args, r"R_target2cam\[4\]")


def test_a_matrix_that_is_not_a_rotation_names_the_opencv_argument(he_args, rw_args):
    """handeye's own check (docs/conventions.md, "Near-rotations"), under the OpenCV name and the
    caller's index (calibrate_hand_eye hands handeye the poses in reverse order)."""
    for which, name in ((0, "R_gripper2base"), (2, "R_target2cam")):
        args = [list(a) for a in he_args]
        args[which][1] = args[which][1] * 2.0
        exc = _raises(hcv.calibrate_hand_eye, args, rf"^{name}\[1\]: rotation block is not orthonormal")
        assert exc.argument == name and exc.index == 1
        args[which][1] = args[which][1] @ np.diag([1.0, 1.0, -0.5])  # a reflection
        _raises(hcv.calibrate_hand_eye, args, rf"^{name}\[1\]")
    for which, name in ((0, "R_world2cam"), (2, "R_base2gripper")):
        args = [list(a) for a in rw_args]
        args[which][4] = args[which][4] * 3.0
        exc = _raises(hcv.calibrate_robot_world_hand_eye, args, rf"^{name}\[4\]: rotation block is not orthonormal")
        assert exc.argument == name and exc.index == 4


def test_arguments_that_are_not_sequences(he_args):
    for bad in (None, 3.0, "R", np.eye(3)[0]):
        args = list(he_args)
        args[1] = bad
        _raises(hcv.calibrate_hand_eye, args, "t_gripper2base")


def test_unknown_methods(he_args, rw_args):
    for method in (5, -1, "tsai", "SHAH", 2.0, True, None):
        _raises(lambda *a, method=method: hcv.calibrate_hand_eye(*a, method=method), he_args, "method")
    for method in (2, "daniilidis", "tsai_lenz", 1.0):
        _raises(lambda *a, method=method: hcv.calibrate_robot_world_hand_eye(*a, method=method), rw_args, "method")
    exc = _raises(lambda *a: hcv.calibrate_hand_eye(*a, method=9), he_args, "CALIB_HAND_EYE_DANIILIDIS=4")
    assert "daniilidis" in str(exc)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_fewer_than_three_poses(he_args, rw_args, n):
    with pytest.raises(handeye.DegenerateMotionError, match="3"):
        hcv.calibrate_hand_eye(*[a[:n] for a in he_args])
    with pytest.raises(handeye.DegenerateMotionError, match="3"):
        hcv.calibrate_robot_world_hand_eye(*[a[:n] for a in rw_args])


def test_rotations_about_one_axis_are_refused():
    """Where OpenCV returns a matrix, handeye.opencv says the data cannot determine X."""
    rng = np.random.default_rng(7)
    robot = np.array([transform(Rotation.from_euler("z", rng.uniform(-1.5, 1.5)).as_matrix(), rng.uniform(-0.5, 0.5, 3))
                      for _ in range(6)])
    rig = make_rig(7, 6, "eye_in_hand", robot_poses=robot)
    for method in HAND_EYE.values():
        with pytest.raises(handeye.DegenerateMotionError):
            hcv.calibrate_hand_eye(*hand_eye_args(rig), method=method)
    for method in ROBOT_WORLD.values():
        with pytest.raises(handeye.DegenerateMotionError):
            hcv.calibrate_robot_world_hand_eye(*robot_world_args(rig), method=method)


@pytest.mark.parametrize("seed", range(8))
def test_calibrate_hand_eye_tsai_gives_opencvs_answer_on_noisy_random_poses(seed):
    """OpenCV's TSAI leaves out motions with small or large rotations; the port does the same, so
    it returns OpenCV's answer also on noisy data with rotations of every size."""
    rig = make_rig(900 + seed, 10, "eye_in_hand", noisy=True)
    args = ([p[:3, :3] for p in rig.robot_poses], [p[:3, 3:] for p in rig.robot_poses],
            [p[:3, :3] for p in rig.camera_poses], [p[:3, 3:] for p in rig.camera_poses])
    R, t = hcv.calibrate_hand_eye(*args, method=hcv.CALIB_HAND_EYE_TSAI)
    R_cv, t_cv = cv2.calibrateHandEye(*args, method=cv2.CALIB_HAND_EYE_TSAI)
    assert frobenius(as_transform(R, t), as_transform(R_cv, t_cv)) < 1e-9
