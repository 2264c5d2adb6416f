"""The HTML report (python/handeye/report.py): self-contained, carries the answer and every
finding, marks rejected poses, and its per-pose residuals single out a bad pose."""

from __future__ import annotations

import re
import warnings
import xml.etree.ElementTree as ET

import handeye
import numpy as np
from handeye.report import html_report, pose_residuals, write_report


def sequence_with_bad_poses():
    return handeye.sim.continuous_sequence(4, frames=60, outlier_fraction=0.1)


def test_report_is_self_contained_and_complete(tmp_path):
    s = sequence_with_bad_poses()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    text = html_report(cal, s.robot_poses, s.camera_poses, source="test")
    assert "<script" not in text and "http" not in text.replace("http://www.w3.org/2000/svg", "")
    for f in cal.diagnostics.findings:
        assert f["message"].split(":")[0] in text.replace("&#x27;", "'")
    assert f"{1e3 * cal.X[0, 3]:+.3f}" in text
    svgs = re.findall(r"<svg.*?</svg>", text, flags=re.S)
    assert len(svgs) == 4  # two residual bars, the rotation axes, the rig
    for svg in svgs:
        ET.fromstring(svg)  # well-formed
    # One red bar per rejected pose in each residual plot.
    assert svgs[0].count("#c0392b") == int(np.sum(~cal.pose_inliers))
    path = tmp_path / "report.html"
    write_report(path, cal, s.robot_poses, s.camera_poses)
    assert path.read_text().startswith("<!DOCTYPE html>")


def test_pose_residuals_single_out_the_bad_poses():
    s = sequence_with_bad_poses()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    res = pose_residuals(cal, s.robot_poses, s.camera_poses)
    bad = np.asarray(s.outliers, dtype=bool)
    assert np.min(res[bad, 0]) > np.max(res[~bad, 0])


def test_iterative_methods_show_their_convergence():
    s = handeye.sim.continuous_sequence(5, frames=30)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup, method="zhang")
    text = html_report(cal)
    assert "change of X per iteration" in text


def test_bar_plots_have_labelled_axes():
    s = sequence_with_bad_poses()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        cal = handeye.calibrate(s.robot_poses, s.camera_poses, setup=s.setup)
    svgs = re.findall(r"<svg.*?</svg>", html_report(cal, s.robot_poses, s.camera_poses), flags=re.S)
    rotation, translation = svgs[0], svgs[1]
    for svg, unit in ((rotation, "deg"), (translation, "mm")):
        texts = [t for t in re.findall(r"<text[^>]*>([^<]*)</text>", svg)]
        assert "pose index" in texts and unit in texts
        ticks = [float(t) for t in texts if re.fullmatch(r"-?[0-9.]+", t)]
        # The value ticks reach the largest residual; index ticks stay within the poses.
        assert max(ticks) >= max(pose_residuals(cal, s.robot_poses, s.camera_poses)[:, 0 if unit == "deg" else 1])
        assert 0 in ticks


def test_the_rig_view_places_cameras_and_target_through_x():
    from handeye.report_plots import _frames, rig_view

    for setup in ("eye_in_hand", "eye_to_hand"):
        cell = handeye.sim.Cell(3, setup)
        robot, _ = cell.record(12)
        f = _frames(setup, cell.X, cell.Y, robot)
        if setup == "eye_in_hand":
            assert np.allclose(f["camera"], robot @ cell.X) and np.allclose(f["target"][0], cell.Y)
        else:
            assert np.allclose(f["camera"][0], cell.X) and np.allclose(f["target"], robot @ cell.Y)
        # The true views look at the target: its origin is in front of every camera.
        for cam in f["camera"]:
            for target in f["target"]:
                assert (np.linalg.inv(cam) @ target)[2, 3] > 0
        svg = rig_view(setup, cell.X, cell.Y, robot)
        ET.fromstring(svg)
        cameras = svg.count('fill="#8e44ad"') - 1  # one in the legend
        assert cameras == 3 * (len(robot) if setup == "eye_in_hand" else 1)
        assert svg.count("<title>flange pose") == 3 * len(robot)
        for title in ("top: x right, y up", "front: x right, z up", "side: y right, z up"):
            assert title in svg


def test_the_drift_plot_marks_outliers_checks_and_restarts():
    cell = handeye.sim.Cell(4, "eye_in_hand")
    stream = handeye.Calibrator(setup="eye_in_hand")
    robot, camera = cell.record(25)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for r, c in zip(robot, camera):
            stream.add(r, c)
        cell.knock(1.0, 3.0)
        r2, c2 = cell.record(3)
        stream.check(r2[0], c2[0])
        stream.add(r2[1], c2[1])  # disagrees: flagged
        stream.restart()
        stream.add(r2[2], c2[2])
    cal = stream.result() if stream.n_poses >= 3 else handeye.calibrate(robot, camera, setup="eye_in_hand")
    text = html_report(cal, stream=stream)
    svg = re.findall(r'<svg[^>]*aria-label="drift statistic".*?</svg>', text, flags=re.S)[0]
    ET.fromstring(svg)
    with_statistic = [u for u in stream.history if u.statistic is not None]
    assert svg.count("<circle") == len(with_statistic)
    assert svg.count('fill="#c0392b"><title>pose') == sum(u.outlier for u in with_statistic) >= 1
    assert svg.count("<title>check of") == 1 and "moved: True" in svg
    assert svg.count(">restart</text>") == 1
