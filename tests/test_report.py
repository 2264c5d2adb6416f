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
        cal = handeye.calibrate(s.robot_poses, s.camera_poses)
    text = html_report(cal, s.robot_poses, s.camera_poses, source="test")
    assert "<script" not in text and "http" not in text.replace("http://www.w3.org/2000/svg", "")
    for f in cal.diagnostics.findings:
        assert f["message"].split(":")[0] in text.replace("&#x27;", "'")
    assert f"{1e3 * cal.X[0, 3]:+.3f}" in text
    svgs = re.findall(r"<svg.*?</svg>", text, flags=re.S)
    assert len(svgs) == 3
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
        cal = handeye.calibrate(s.robot_poses, s.camera_poses)
    res = pose_residuals(cal, s.robot_poses, s.camera_poses)
    bad = np.asarray(s.outliers, dtype=bool)
    assert np.min(res[bad, 0]) > np.max(res[~bad, 0])


def test_iterative_methods_show_their_convergence():
    s = handeye.sim.continuous_sequence(5, frames=30)
    cal = handeye.calibrate(s.robot_poses, s.camera_poses, method="zhang")
    text = html_report(cal)
    assert "change of X per iteration" in text
