"""`handeye suggest`, end to end: the command reads the poses and the candidates, ranks them as
handeye.suggest_poses does and prints a table or JSON; bad input fails cleanly."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import handeye
import numpy as np
import yaml
from handeye.cli_suggest import read_candidates


def run(args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "handeye", "suggest", *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def write_inputs(tmp_path, setup="eye_in_hand"):
    cell = handeye.sim.Cell(31, setup)
    robot, camera = cell.record(9)
    poses = tmp_path / "poses.json"
    poses.write_text(json.dumps({"setup": setup, "units": "mm", "robot_poses": _mm(robot).tolist(),
                                 "camera_poses": _mm(camera).tolist()}))
    candidates = handeye.candidate_poses(robot[-1], count=40, seed=5)
    cands = tmp_path / "candidates.json"
    cands.write_text(json.dumps({"units": "m", "candidates": candidates.tolist()}))
    return robot, camera, candidates, poses, cands


def _mm(poses):
    out = poses.copy()
    out[:, :3, 3] *= 1000
    return out


def test_suggest_json_is_what_the_api_ranks(tmp_path):
    robot, camera, candidates, poses, cands = write_inputs(tmp_path)
    proc = run([poses, "--candidates", cands, "-k", 3, "--format", "json"])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        expected = handeye.suggest_poses(robot, camera, candidates, setup="eye_in_hand", k=3)
    assert [s["index"] for s in out["suggestions"]] == expected.indices.tolist()
    assert np.allclose(out["suggestions"][2]["predicted_sigma_rotation_deg"], expected.predicted_sigma_rotation_deg[2])
    assert np.allclose(out["suggestions"][0]["base_T_flange"], candidates[expected.indices[0]])
    assert out["candidate_count"] == 40 and out["visible"] is None


def test_suggest_text_generates_candidates_and_filters_by_visibility(tmp_path):
    _, _, _, poses, _ = write_inputs(tmp_path)
    intrinsics = tmp_path / "camera.json"
    intrinsics.write_text(json.dumps({"camera_matrix": [[800, 0, 640], [0, 800, 480], [0, 0, 1]],
                                      "distortion_coefficients": [0, 0, 0, 0, 0], "image_width": 1280,
                                      "image_height": 960}))
    proc = run([poses, "-k", 2, "--count", 200, "--intrinsics", intrinsics, "--board",
                "charuco:5x7:0.04:0.02:DICT_6X6_250"])
    assert proc.returncode == 0, proc.stderr
    assert "200 generated around pose last" in proc.stdout
    assert "candidates see the whole board at a usable angle" in proc.stdout
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip().startswith(("1 ", "2 "))]
    assert len(lines) == 2


def test_suggest_fails_cleanly(tmp_path):
    _, _, _, poses, cands = write_inputs(tmp_path)
    for args, text in (([poses, "--candidates", cands, "-k", 0], "k: expected a positive integer"),
                       ([poses, "--candidates", tmp_path / "missing.json"], "cannot be read"),
                       ([poses, "--image-size", "wide"], "--image-size takes WIDTHxHEIGHT")):
        proc = run(args)
        assert proc.returncode in (1, 2) and "Traceback" not in proc.stderr, proc.stderr
        assert text in proc.stderr, proc.stderr


def test_suggest_reads_yaml_candidates(tmp_path):
    # The YAML branch once imported a module that does not exist (handeye.io.yamlfile).
    candidates = handeye.candidate_poses(np.eye(4), count=5, seed=2)
    path = tmp_path / "candidates.yaml"
    path.write_text(yaml.safe_dump({"units": "mm", "candidates": _mm(candidates).tolist()}))
    np.testing.assert_allclose(read_candidates(str(path), None), candidates, atol=1e-12)


def test_suggest_from_two_poses_spreads_the_axes(tmp_path):
    # Two poses do not determine X: the command still answers, with the rotation-axis spread and no
    # sigma (JSON null, not the non-JSON Infinity).
    robot, camera, candidates, _, cands = write_inputs(tmp_path)
    poses = tmp_path / "two.json"
    poses.write_text(json.dumps({"setup": "eye_in_hand", "units": "mm", "robot_poses": _mm(robot[:2]).tolist(),
                                 "camera_poses": _mm(camera[:2]).tolist()}))
    proc = run([poses, "--candidates", cands, "-k", 2, "--format", "json"])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["x_determined"] is False and out["sigma_rotation_deg"] is None
    assert out["suggestions"][0]["predicted_sigma_translation_mm"] is None
    assert out["suggestions"][0]["gain_nats"] is None and len(out["suggestions"][1]["axis_spread"]) == 3
    expected = handeye.suggest_poses(robot[:2], camera[:2], candidates, setup="eye_in_hand", k=2)
    assert [s["index"] for s in out["suggestions"]] == expected.indices.tolist()
    text = run([poses, "--candidates", cands, "-k", 2])
    assert text.returncode == 0, text.stderr
    assert "X is not determined by these poses yet" in text.stdout and "rotation-axis spread" in text.stdout
