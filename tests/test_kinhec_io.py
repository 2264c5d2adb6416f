"""The KinHEC reader: conventions checked against KinHEC's own generator, and clear errors for bad files.

Sequences are generated here with kinhec's Python API (well under a second each), so the test
needs the `kinhec` package (a test extra), not a downloaded copy.
"""

from __future__ import annotations

import subprocess
import sys

import handeye
import handeye.io
import kinhec
import numpy as np
import pyarrow.parquet as pq
import pytest
from kinhec.config import (
    SequenceConfig,
    default_camera_noise,
    default_robot_noise,
    default_sampling,
    default_scale,
    default_timing,
)

NO_ROBOT_NOISE = {**default_robot_noise(), "models": ["none"]}
NO_CAMERA_NOISE = {**default_camera_noise(), "model": "none"}
TARGETS = {"eye_in_hand": "checker_9x6_25mm", "eye_to_hand": "marker_3x3_30mm"}


def write_sequences(root, configs):
    writer = kinhec.DatasetWriter(root)
    for cfg in configs:
        writer.add(kinhec.generate_sequence(cfg))
    writer.close()
    return root


def stations(sid, setup, seed=11, n=10, noisy=False, **kw):
    """Station capture on a UR5e: n joint-space dwell poses, synchronous streams."""
    return SequenceConfig(
        sid, "test", "x", seed=seed, robot="ur5e", configuration=setup, family="joint_waypoints",
        family_params={"n_waypoints": n}, sampling={**default_sampling(), "mode": "stations", "n_stations": n},
        robot_noise=default_robot_noise() if noisy else NO_ROBOT_NOISE,
        camera_noise=default_camera_noise() if noisy else NO_CAMERA_NOISE, target=TARGETS[setup], **kw)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Clean and low-noise station sequences of both setups in one KinHEC folder."""
    root = tmp_path_factory.mktemp("kinhec") / "data"
    return write_sequences(root, [
        stations("test-000000", "eye_in_hand"), stations("test-000001", "eye_to_hand"),
        stations("test-000002", "eye_in_hand", seed=12, n=15, noisy=True),
        stations("test-000003", "eye_to_hand", seed=13, n=15, noisy=True),
    ])


def closure(seq):
    """The constant pose the setup's closure gives per frame (docs/conventions.md)."""
    flange = seq.robot_poses if seq.setup == "eye_in_hand" else np.linalg.inv(seq.robot_poses)
    return flange @ seq.X @ seq.camera_poses


@pytest.mark.parametrize("sid", ["test-000000", "test-000001"])
def test_clean_sequence_gives_kinhec_truth(dataset, sid):
    seq = handeye.io.read_kinhec_sequence(dataset, sid)
    assert seq.setup == ("eye_in_hand" if sid.endswith("0") else "eye_to_hand")
    assert seq.robot_poses.shape == seq.camera_poses.shape == (10, 4, 4)
    assert seq.metric and seq.synchronous and seq.scale == 1.0 and not seq.outlier.any()
    # The conventions on their own, without a solver: the closure is the true Y at every frame.
    np.testing.assert_allclose(closure(seq), np.broadcast_to(seq.Y, (10, 4, 4)), rtol=0, atol=1e-9)
    cal = handeye.calibrate(seq.robot_poses, seq.camera_poses, setup=seq.setup, refine=True)
    rot, trans = handeye.transform_difference(cal.X, seq.X)
    assert rot < 1e-7 and trans < 1e-6
    cal = handeye.calibrate(seq.robot_poses, seq.camera_poses, setup=seq.setup, method="shah")
    assert max(handeye.transform_difference(cal.Y, seq.Y)) < 1e-6


def test_truth_follows_kinhec_x_and_y(dataset):
    """KinHEC's X is on the flange and its Y fixed in the base; handeye's X is the camera's pose."""
    eih = kinhec.load_sequence(dataset, "test-000000")
    eth = kinhec.load_sequence(dataset, "test-000001")
    np.testing.assert_allclose(handeye.io.read_kinhec_sequence(dataset, "test-000000").X, eih.X, atol=1e-12)
    np.testing.assert_allclose(handeye.io.read_kinhec_sequence(dataset, "test-000001").X, eth.Y, atol=1e-12)
    np.testing.assert_allclose(handeye.io.read_kinhec_sequence(dataset, "test-000001").Y, eth.X, atol=1e-12)
    # The measured streams are passed on unchanged.
    seq = handeye.io.read_kinhec_sequence(dataset, "test-000001")
    np.testing.assert_allclose(seq.camera_poses, eth.camera.T_cam_target_meas, atol=1e-12)
    np.testing.assert_allclose(seq.robot_poses, eth.robot.T_base_ee_meas, atol=1e-12)


@pytest.mark.parametrize("sid", ["test-000002", "test-000003"])
def test_low_noise_sequence_within_its_reported_uncertainty(dataset, sid):
    seq = handeye.io.read_kinhec_sequence(dataset, sid)
    cal = handeye.calibrate(seq.robot_poses, seq.camera_poses, setup=seq.setup, refine=True)
    rot, trans = handeye.transform_difference(cal.X, seq.X)
    assert rot < 0.5 and trans < 5.0  # KinHEC's default noise: 2 mrad, 1-3 mm per camera pose
    assert rot < 5 * np.linalg.norm(cal.sigma_rotation_deg) and trans < 5 * np.linalg.norm(cal.sigma_translation_mm)


def test_ids_and_a_shard_file(dataset):
    assert handeye.io.kinhec_sequence_ids(dataset) == [f"test-00000{i}" for i in range(4)]
    assert handeye.io.kinhec_sequence_ids(dataset / "sequences.parquet", track="other") == []
    shard = next((dataset / "camera").glob("*.parquet"))
    seq = handeye.io.read_kinhec_sequence(shard, "test-000001")
    assert seq.setup == "eye_to_hand" and seq.source == str(dataset)


def test_asynchronous_streams_are_paired_at_the_offset(tmp_path):
    cfg = SequenceConfig(
        "test-000000", "test", "x", seed=5, robot="ur5e", family="joint_sinusoid",
        sampling={**default_sampling(), "sync": "asynchronous", "duration_s": 4.0, "robot_rate_hz": 500.0},
        timing={**default_timing(), "time_offset_s": 0.05}, robot_noise=NO_ROBOT_NOISE, camera_noise=NO_CAMERA_NOISE)
    root = write_sequences(tmp_path / "async", [cfg])
    seq = handeye.io.read_kinhec_sequence(root)
    assert not seq.synchronous and seq.time_offset == 0.05 and len(seq.robot_times) > len(seq.times)
    # Interpolated at camera time - offset, the robot poses are the true ones at the capture instants.
    worst = max(max(handeye.transform_difference(a, b)) for a, b in zip(seq.robot_poses, seq.robot_poses_true))
    assert worst < 1e-2  # deg / mm: interpolation between 500 Hz samples
    assert max(handeye.transform_difference(
        handeye.calibrate(seq.robot_poses, seq.camera_poses, setup=seq.setup).X, seq.X)) < 1e-2
    wrong = handeye.io.read_kinhec_sequence(root, time_offset=0.0)
    assert max(handeye.transform_difference(
        handeye.calibrate(wrong.robot_poses, wrong.camera_poses, setup=wrong.setup).X, seq.X)) > 0.1


def test_camera_stamps_out_of_order_under_clock_jitter(tmp_path):
    """KinHEC's clock jitter (here 10 ms at 60 Hz) puts some camera stamps before the previous frame's
    (its mixed track does so): each frame still pairs with the robot pose at its own instant."""
    cfg = SequenceConfig(
        "test-000000", "test", "x", seed=5, robot="ur5e", family="joint_sinusoid",
        sampling={**default_sampling(), "sync": "asynchronous", "duration_s": 4.0, "robot_rate_hz": 500.0,
                  "camera_rate_hz": 60.0},
        timing={**default_timing(), "jitter_std_s": 0.01}, robot_noise=NO_ROBOT_NOISE, camera_noise=NO_CAMERA_NOISE)
    seq = handeye.io.read_kinhec_sequence(write_sequences(tmp_path / "jitter", [cfg]))
    assert np.any(np.diff(seq.times) <= 0)
    np.testing.assert_array_equal(np.diff(seq.frames) > 0, True)
    cal = handeye.calibrate(seq.robot_poses, seq.camera_poses, setup=seq.setup)
    assert max(handeye.transform_difference(cal.X, seq.X)) < 0.5


def test_monocular_scale_is_reported_and_can_be_undone(tmp_path):
    cfg = SequenceConfig(
        "test-000000", "test", "x", seed=6, robot="ur5e", family="joint_sinusoid",
        sampling={**default_sampling(), "duration_s": 4.0}, robot_noise=NO_ROBOT_NOISE, camera_noise=NO_CAMERA_NOISE,
        scale={**default_scale(), "enabled": True, "value": 2.0, "drift_std": 0.002}, world_frame="vo_origin")
    root = write_sequences(tmp_path / "mono", [cfg])
    seq = handeye.io.read_kinhec_sequence(root)
    assert seq.world_frame == "vo_origin" and seq.scale == 2.0 and not seq.metric
    np.testing.assert_allclose(np.linalg.norm(seq.camera_poses[:, :3, 3], axis=1),
                               seq.scale_per_frame * np.linalg.norm(seq.camera_poses_true[:, :3, 3], axis=1))
    metric = handeye.io.read_kinhec_sequence(root, rescale=True)
    assert metric.metric
    np.testing.assert_allclose(metric.camera_poses, metric.camera_poses_true, atol=1e-12)
    cal = handeye.calibrate(metric.robot_poses, metric.camera_poses, setup=metric.setup)
    assert max(handeye.transform_difference(cal.X, metric.X)) < 1e-6


def test_import_handeye_does_not_import_pyarrow():
    code = "import sys, handeye, handeye.io; sys.exit('pyarrow' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# --- malformed input -------------------------------------------------------------------------------

@pytest.fixture
def copy(tmp_path, dataset):
    """A private copy of the dataset to damage."""
    import shutil

    return shutil.copytree(dataset, tmp_path / "copy")


def rewrite(path, change):
    """Apply change to the whole table, then write it back with one row group per sequence, as KinHEC does."""
    table = pq.read_table(path)
    meta = table.schema.metadata
    table = change(table).replace_schema_metadata(meta)
    ids = table["sequence_id"].to_pylist()
    starts = [i for i in range(len(ids)) if i == 0 or ids[i] != ids[i - 1]] + [len(ids)]
    with pq.ParquetWriter(path, table.schema) as writer:
        for a, b in zip(starts, starts[1:]):
            writer.write_table(table.slice(a, b - a))


def test_bad_quaternion_names_file_and_frame(copy):
    import pyarrow as pa

    shard = next((copy / "camera").glob("*.parquet"))

    def scale_qw(table):  # sequence test-000000 is frames 0..9 of row group 0
        qw = table["cam_target_meas_qw"].to_numpy().copy()
        qw[3] *= 1.5
        return table.set_column(table.column_names.index("cam_target_meas_qw"), "cam_target_meas_qw", pa.array(qw))

    rewrite(shard, scale_qw)
    with pytest.raises(handeye.InvalidInputError) as info:
        handeye.io.read_kinhec_sequence(copy, "test-000000")
    assert str(shard) in str(info.value) and "frame 3" in str(info.value) and "cam_target_meas" in str(info.value)
    assert isinstance(info.value, handeye.PoseFileError)


def test_missing_column_names_it(copy):
    shard = next((copy / "robot").glob("*.parquet"))
    rewrite(shard, lambda t: t.drop_columns(["base_ee_meas_qz"]))
    with pytest.raises(handeye.InvalidInputError, match=r"robot.*lacks columns base_ee_meas_qz"):
        handeye.io.read_kinhec_sequence(copy, "test-000000")


def test_partly_nan_pose_is_refused(copy):
    import pyarrow as pa

    shard = next((copy / "camera").glob("*.parquet"))

    def nan_px(table):
        px = table["cam_target_meas_px"].to_numpy().copy()
        px[2] = np.nan
        return table.set_column(table.column_names.index("cam_target_meas_px"), "cam_target_meas_px", pa.array(px))

    rewrite(shard, nan_px)
    with pytest.raises(handeye.InvalidInputError, match=r"frame 2: pose cam_target_meas is partly NaN"):
        handeye.io.read_kinhec_sequence(copy, "test-000000")


def test_not_parquet_and_not_kinhec(copy, tmp_path):
    shard = next((copy / "robot").glob("*.parquet"))
    shard.write_bytes(b"not a parquet file")
    with pytest.raises(handeye.InvalidInputError, match="cannot be read") as info:
        handeye.io.read_kinhec_sequence(copy, "test-000000")
    assert str(shard) in str(info.value)
    with pytest.raises(handeye.InvalidInputError, match="sequences.parquet: does not exist"):
        handeye.io.read_kinhec_sequence(tmp_path)
    (tmp_path / "poses.json").write_text("{}")
    with pytest.raises(handeye.InvalidInputError, match="is not a KinHEC dataset"):
        handeye.io.read_kinhec_sequence(tmp_path / "poses.json")


def test_unknown_or_ambiguous_sequence(dataset):
    with pytest.raises(handeye.InvalidInputError, match="has no sequence 'motion-000001'"):
        handeye.io.read_kinhec_sequence(dataset, "motion-000001")
    with pytest.raises(handeye.InvalidInputError, match="holds 4 sequences and no sequence_id"):
        handeye.io.read_kinhec_sequence(dataset)


def test_index_pointing_at_the_wrong_row_group(copy):
    import pyarrow as pa

    def swap(t):  # every sequence's camera stream pointed at another sequence's row group
        groups = pa.array(t["camera_row_group"].to_pylist()[::-1], pa.int32())
        return t.set_column(t.column_names.index("camera_row_group"), "camera_row_group", groups)

    rewrite(copy / "sequences.parquet", swap)
    with pytest.raises(handeye.InvalidInputError, match="the index and the shard disagree"):
        handeye.io.read_kinhec_sequence(copy, "test-000000")
