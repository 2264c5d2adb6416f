"""Calibration.diagnostics and WeakDataWarning: each finding on a constructed case, none on good data,
the noise-aware refusal of nearly degenerate data, and the CLI's report of them."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import handeye
import numpy as np
import pytest
from rigs import as_version_1, cameras_from_closure, perturb, transform
from scipy.spatial.transform import Rotation


def cone_rig(seed: int, n: int, cone_deg: float, angles=(20.0, 40.0), noise: float = 2e-4):
    """Eye-in-hand poses turning about axes within cone_deg of z, with camera noise (rad, m)."""
    rng = np.random.default_rng(seed)
    x = transform(Rotation.random(random_state=seed).as_matrix(), rng.normal(0, 0.1, 3))
    target = transform(np.eye(3), [0.4, 0.0, -0.6])
    robot = []
    for _ in range(n):
        tilt = np.cross(rng.normal(size=3), [0, 0, 1])
        tilt *= np.radians(cone_deg) * rng.uniform() / np.linalg.norm(tilt)
        axis = Rotation.from_rotvec(tilt).apply([0, 0, 1])
        angle = np.radians(rng.uniform(*angles)) * rng.choice([-1, 1])
        robot.append(transform(Rotation.from_rotvec(axis * angle).as_matrix(), [0.4, 0, 0] + rng.normal(0, 0.05, 3)))
    robot = np.array(robot)
    camera = cameras_from_closure("eye_in_hand", x, target, robot)
    return robot, perturb(camera, rng, noise, noise), x


def calibrate_quietly(*args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = handeye.calibrate(*args, **{"setup": "eye_in_hand", **kwargs})  # cone_rig is eye-in-hand
    return cal, [w for w in caught if issubclass(w.category, handeye.WeakDataWarning)]


def test_good_data_give_no_warning_and_state_the_uncertainty():
    robot, camera, _ = cone_rig(1, 20, 90.0)
    cal, caught = calibrate_quietly(robot, camera)
    assert caught == []
    d = cal.diagnostics
    assert d.warnings == []
    assert "uncertainty" in d.codes
    assert d.condition is not None and d.condition > 1
    assert d.flagged_motions.shape == (0, 2) and d.suspect_poses == []
    assert d.screw_angle_defect_deg.shape == (cal.n_motions,)


def screw_angle_and_d(m: np.ndarray):
    """Rotation angle (deg) and translation along the screw axis d = t . n (m) of a 4x4 motion."""
    rotvec = Rotation.from_matrix(m[:3, :3]).as_rotvec()
    angle = np.linalg.norm(rotvec)
    return np.degrees(angle), float(m[:3, 3] @ rotvec / angle)


def test_the_screw_defects_are_the_angle_and_the_translation_along_the_axis():
    # Chen 1991: A and B of one motion turn by the same angle and slide by the same d = t . n along
    # their axes, for any X. The defects are those two differences (d, not the pitch d / angle).
    robot, camera, _ = cone_rig(9, 12, 90.0, angles=(15.0, 60.0), noise=2e-3)
    cal, _ = calibrate_quietly(robot, camera, method="daniilidis", pairs="all")
    d = cal.diagnostics
    expected_angle, expected_along = [], []
    for i, j in cal.motion_pairs:
        a = np.linalg.inv(robot[i]) @ robot[j]  # eye-in-hand: A = inv(g_i) g_j, B = C_i inv(C_j)
        b = camera[i] @ np.linalg.inv(camera[j])
        (ta, da), (tb, db) = screw_angle_and_d(a), screw_angle_and_d(b)
        expected_angle.append(abs(ta - tb))
        expected_along.append(abs(da - db) * 1e3 if 10 <= ta <= 170 and 10 <= tb <= 170 else np.nan)
    expected_along = np.array(expected_along)
    assert np.allclose(d.screw_angle_defect_deg, expected_angle, atol=1e-9)
    along = d.screw_along_axis_defect_mm
    assert np.array_equal(np.isnan(along), np.isnan(expected_along))
    compared = ~np.isnan(expected_along)
    assert compared.sum() > len(along) // 2 and np.median(along[compared]) > 0.1  # the noise shows
    assert np.allclose(along[compared], expected_along[compared], rtol=1e-6, atol=1e-9)


def test_weak_data_warn_and_say_what_to_record():
    robot, camera, _ = cone_rig(2, 30, 6.0)
    cal, caught = calibrate_quietly(robot, camera)
    assert caught, "no WeakDataWarning on axes within 6 deg"
    text = " ".join(str(w.message) for w in caught)
    assert "perpendicular" in text and "flange frame" in text
    assert {"narrow_axes", "weak_data"} <= set(cal.diagnostics.codes)


def test_nearly_parallel_axes_with_noise_raise_naming_the_direction():
    robot, camera, _ = cone_rig(3, 12, 2.0, noise=4e-3)
    with pytest.raises(handeye.DegenerateMotionError, match=r"cannot determine X.*perpendicular"):
        handeye.calibrate(robot, camera, setup="eye_in_hand")


def test_a_refusal_of_too_alike_motions_is_answered_by_the_rotation_axis_spread():
    robot, camera, _ = cone_rig(3, 12, 2.0, noise=4e-3)
    candidates = handeye.candidate_poses(robot[0], rotation_deg=45, count=60, seed=2)
    s = handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand")
    assert not s.x_determined and "cannot determine X" in s.criterion


def test_loosely_determined_axes_warn_and_answer_within_their_error_bar():
    # Half the noise: one sigma of X's translation between 5% and tan(5 deg) of the camera's
    # distance is answered, with a warning that says so and what to record.
    robot, camera, X = cone_rig(3, 12, 2.0, noise=2e-3)
    cal, caught = calibrate_quietly(robot, camera)
    assert "weakly_determined" in cal.diagnostics.codes
    text = " ".join(str(w.message) for w in caught)
    assert "X is weakly determined" in text and "perpendicular" in text
    cov = np.asarray(cal.refinement["covariance_x"])[3:, 3:]
    lam, vec = np.linalg.eigh(cov)
    along = abs(vec[:, -1] @ (cal.X[:3, 3] - X[:3, 3]))
    assert along < 3 * np.sqrt(lam[-1])


def test_a_bad_pose_is_pointed_at_by_the_screw_check():
    robot, camera, _ = cone_rig(4, 15, 90.0)
    camera[9] = transform(Rotation.from_rotvec([0.05, 0, 0]).as_matrix(), [0, 0, 0]) @ camera[9]
    cal, _ = calibrate_quietly(robot, camera, robust={"ransac": False}, refine=False)
    d = cal.diagnostics
    assert d.suspect_poses == [9]
    assert np.all(np.any(d.flagged_motions == 9, axis=1))
    assert "inconsistent_motions" in d.codes
    # With RANSAC the pose is left out, and the finding becomes a note that says so.
    cal, _ = calibrate_quietly(robot, camera)
    assert not cal.pose_inliers[9]
    found = [f for f in cal.diagnostics.findings if f["code"] == "inconsistent_motions"]
    assert found and found[0]["severity"] == "note" and "already left out" in found[0]["message"]


def test_findings_survive_a_round_trip_without_the_per_motion_arrays():
    robot, camera, _ = cone_rig(5, 30, 6.0)
    cal, _ = calibrate_quietly(robot, camera)
    back = handeye.Calibration.from_json(cal.to_json())
    quick = [f for f in cal.diagnostics.findings if f["code"] != "inconsistent_motions"]
    assert back.diagnostics.findings == quick
    assert back.diagnostics.screw_angle_defect_deg is None and back.diagnostics.suspect_poses is None
    old = as_version_1(cal.to_dict())  # version 1 dicts may lack findings
    del old["findings"]
    assert handeye.Calibration.from_dict(old).diagnostics.findings == []
    bad = cal.to_dict()
    bad["findings"] = [{"severity": "note"}]
    with pytest.raises(handeye.InvalidInputError, match="findings"):
        handeye.Calibration.from_dict(bad)


def test_rejected_poses_are_a_finding():
    s = handeye.sim.continuous_sequence(3, frames=60, outlier_fraction=0.1)
    cal, _ = calibrate_quietly(s.robot_poses, s.camera_poses)
    found = [f for f in cal.diagnostics.findings if f["code"] == "rejected_poses"]
    assert found
    listed = found[0]["message"].split(": ", 1)[1].split(" (")[0]
    assert [int(v) for v in listed.split(", ")] == list(np.flatnonzero(~cal.pose_inliers))
    # The refinement's weights are per pose as given, None for the poses left out.
    weights = cal.refinement["weights"]
    assert len(weights) == len(s.robot_poses)
    assert [w is None for w in weights] == list(~cal.pose_inliers)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "handeye", *args], capture_output=True, text=True, timeout=120)


def test_cli_prints_uncertainty_and_diagnostics(tmp_path):
    robot, camera, _ = cone_rig(6, 30, 6.0)
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"setup": "eye_in_hand", "units": "m", "robot_poses": robot.tolist(),
                                "camera_poses": camera.tolist()}))
    out = run_cli("calibrate", str(path))
    assert out.returncode == 0, out.stderr
    assert "uncertainty (1 sigma)" in out.stdout and "diagnostics:" in out.stdout
    assert "warning: " in out.stdout and "WeakDataWarning" not in out.stderr
    plain = run_cli("calibrate", str(path), "--no-refine")
    assert plain.returncode == 0 and "uncertainty (1 sigma)" not in plain.stdout
    huber = run_cli("calibrate", str(path), "--refine", "loss=huber", "--format", "json")
    assert huber.returncode == 0, huber.stderr
    result = json.loads(huber.stdout)
    assert result["refinement"]["loss"] == "huber" and result["diagnostics"]["findings"]
    bad = run_cli("calibrate", str(path), "--refine", "loss=l7")
    assert bad.returncode != 0 and "loss" in bad.stderr
    doctor = run_cli("doctor", str(path))
    assert doctor.returncode == 0, doctor.stderr
    assert "findings:" in doctor.stdout and "spread over only" in doctor.stdout
    stated = run_cli("calibrate", str(path), "--refine", "camera_noise_deg_mm=[0.0115,0.2]", "--format", "json")
    assert stated.returncode == 0, stated.stderr
    assert json.loads(stated.stdout)["refinement"]["noise_estimated"] is False


def test_doctor_reports_a_refusal_as_its_finding(tmp_path):
    robot, camera, _ = cone_rig(3, 12, 2.0, noise=4e-3)
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"setup": "eye_in_hand", "units": "m", "robot_poses": robot.tolist(),
                                "camera_poses": camera.tolist()}))
    doctor = run_cli("doctor", str(path))
    assert doctor.returncode == 1
    assert "calibration refused" in doctor.stdout and "findings:" in doctor.stdout


def test_noise_can_be_stated_as_any_pair():
    robot, camera, _ = cone_rig(7, 20, 90.0)
    for pair in [(0.0115, 0.2), [0.0115, 0.2], np.array([0.0115, 0.2])]:
        cal, _ = calibrate_quietly(robot, camera, refine={"camera_noise_deg_mm": pair})
        assert cal.refinement["noise_estimated"] is False
        assert cal.refinement["robot_noise_rotation_deg"] == 0.0
    for bad in ["0.1,0.2", (0.1,), (0.1, 0.2, 0.3)]:
        with pytest.raises(handeye.InvalidInputError, match="camera_noise_deg_mm"):
            handeye.calibrate(robot, camera, setup="eye_in_hand", refine={"camera_noise_deg_mm": bad})
