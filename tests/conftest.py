"""Shared fixtures: seeded synthetic rigs (exact and noisy, both setups) and paths of the bundled data."""

from __future__ import annotations

import json

import fuzzing
import handeye
import handeye.io
import numpy as np
import pytest
from rigs import MOVEIT_DIR, SETUPS, Rig, make_rig


def pytest_sessionfinish(session, exitstatus):
    """The fuzz tests' counts of inputs, to the file HANDEYE_FUZZ_LOG names (benchmarks/fuzz.py)."""
    fuzzing.write_counts()


@pytest.fixture(params=SETUPS)
def setup(request) -> str:
    return request.param


@pytest.fixture
def rig_factory():
    """make_rig(seed, n, setup, noisy=False, max_angle_deg=None, robot_poses=None)."""
    return make_rig


@pytest.fixture
def exact_rig(setup) -> Rig:
    """10 exact pose pairs of a seeded rig, for each setup."""
    return make_rig(7, 10, setup)


@pytest.fixture
def noisy_rig(setup) -> Rig:
    """The same kind of rig with camera poses perturbed by ~0.002 rad and ~2 mm."""
    return make_rig(7, 12, setup, noisy=True)


@pytest.fixture(scope="session")
def moveit_samples():
    """The bundled MoveIt sample (50 real eye-to-hand pose pairs)."""
    return handeye.io.read_moveit_samples(MOVEIT_DIR / "pose_samples.json")


@pytest.fixture(scope="session")
def moveit_reference():
    ref = json.loads((MOVEIT_DIR / "reference.json").read_text())
    ref["X"] = np.array(ref["X"], dtype=float)
    return ref
