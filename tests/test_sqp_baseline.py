"""benchmarks/sqp_baseline.py: seed 000's SQP baseline on eq. (8), checked on synthetic motions built
with numpy alone (random X, random A_i, B_i = X^-1 A_i X) and against handeye's "zhang"."""

from __future__ import annotations

import sys
from pathlib import Path

import handeye
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))  # not a package
from sqp_baseline import PARAMETRISATIONS, cost, solve_sqp  # noqa: E402


def transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, translation
    return m


def motions(seed: int, n: int, noise: float = 0.0):
    """Random X and n motions rotating 17 to 90 deg about random axes; A_i and B_i then get rotation
    noise N(0, noise) rad per rotation-vector component and translation noise N(0, noise) m."""
    rng = np.random.default_rng(seed)
    x = transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.2, 0.2, 3))
    a, b = [], []
    for _ in range(n):
        axis = rng.normal(size=3)
        ai = transform(Rotation.from_rotvec(axis / np.linalg.norm(axis) * rng.uniform(0.3, np.pi / 2)).as_matrix(),
                       rng.uniform(-0.2, 0.2, 3))
        bi = np.linalg.inv(x) @ ai @ x
        for m in (ai, bi):
            m[:3, :3] = Rotation.from_rotvec(rng.normal(0, noise, 3)).as_matrix() @ m[:3, :3]
            m[:3, 3] += rng.normal(0, noise, 3)
        a.append(ai)
        b.append(bi)
    return x, np.array(a), np.array(b)


# From the identity, SQP on eq. (8) can stop in a local minimum (seed000_table1.py counts them);
# these fixed seeds are ones where it does not, so a miss here is a bug, not bad luck.
@pytest.mark.parametrize("parametrisation", PARAMETRISATIONS)
@pytest.mark.parametrize("seed", [0, 1])
def test_recovers_x_from_exact_motions(seed, parametrisation):
    x, a, b = motions(seed, 6)
    res = solve_sqp(a, b, parametrisation=parametrisation)
    assert res.success, res.message
    assert np.linalg.norm(res.x - x) < 1e-6
    assert np.allclose(res.x[:3, :3] @ res.x[:3, :3].T, np.eye(3), atol=1e-12)  # projected onto SE(3)
    assert np.linalg.det(res.x[:3, :3]) > 0


@pytest.mark.parametrize("parametrisation", PARAMETRISATIONS)
@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_trace_records_every_iteration_and_ends_non_increasing(parametrisation, noise):
    x, a, b = motions(0, 8, noise)
    res = solve_sqp(a, b, parametrisation=parametrisation)
    assert len(res.trace_cost) == len(res.trace_x) == res.iterations
    assert np.allclose(res.trace_cost, [cost(a, b, xi) for xi in res.trace_x])
    assert abs(res.trace_cost[-1] - cost(a, b, res.x)) < 1e-8  # the last iterate is (nearly) feasible
    # SQP's iterates leave the constraint set early on, where eq. (8) can be lower than at any feasible
    # X, so only the end of the trace must go down. 1e-9 = 1000 x ftol: on exact data the last
    # iterates sit at the non-smooth zero of eq. (8), where it moves by ~1e-10 (measured).
    assert np.all(np.diff(res.trace_cost[-5:]) <= 1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_motions_agree_with_handeye_zhang(seed):
    x, a, b = motions(seed, 15, 1e-3)
    res = solve_sqp(a, b)
    zhang = handeye.solve_axxb(a, b, method="zhang").X
    # SQP minimises eq. (8), so no feasible X may do better: neither the truth nor zhang's answer.
    assert cost(a, b, res.x) <= cost(a, b, zhang) + 1e-9
    assert cost(a, b, res.x) <= cost(a, b, x)
    # The two minimise different costs (eq. 8: unsquared Frobenius norms of A X - X B; zhang: the
    # algebraic dual-quaternion residual, eq. 36), so they differ at the scale of the noise. Measured
    # over 40 seeds of this rig (1 mrad, 1 mm): at most 0.044 deg and 0.52 mm apart, while zhang's
    # own error to the truth had a median of 0.038 deg and 0.71 mm. Tolerances: about 2-3x that.
    rot_deg, trans_mm = handeye.transform_difference(res.x, zhang)
    assert rot_deg < 0.1
    assert trans_mm < 1.5


def test_warm_start_is_used_and_reaches_the_same_minimum():
    x, a, b = motions(0, 8, 1e-3)
    cold = solve_sqp(a, b)
    warm = solve_sqp(a, b, x0=x)  # the truth, near the noisy minimum (where eq. 8 is smooth)
    assert np.linalg.norm(warm.x - cold.x) < 1e-6
    assert warm.iterations < cold.iterations / 2  # measured: 11 against 45


def test_unknown_parametrisation_is_refused():
    x, a, b = motions(0, 3)
    with pytest.raises(ValueError, match="parametrisation"):
        solve_sqp(a, b, parametrisation="euler")
