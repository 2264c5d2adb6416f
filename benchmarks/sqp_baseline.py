"""Seed 000's "traditional optimization" baseline: SQP on the constrained problem (5)-(7).

Zhang, Zhang, Yang 2017 (seed 000) compare their two-step iteration with "the SQP algorithm to
optimize the constrained problem in Eq. (5)" and plot as "the cost function" (Fig. 4b)
sum_i ||A_i X - X B_i|| with the Frobenius norm: that is eq. (8), so eq. (8) is minimised here.

Two parametrisations of X, both minimising eq. (8) with scipy's SLSQP:
  * "dual_quaternion" (default): q = (q_r, q_d), Hamilton product, wxyz, q_d = 1/2 t q_r
    (docs/conventions.md), with the unit constraint |q_r| = 1 and the orthogonality constraint
    q_r . q_d = 0 in place of (6)-(7). X(q) below reads t from the vector part of 2 q_d q_r* only, so
    the second constraint just removes the one direction of q_d that X does not depend on. Eq. (8)
    is then quartic in q and has local minima.
  * "matrix": the paper's own statement (5)-(7): the 9 entries of R_X and the 3 of t_X, with
    R_X R_X^T = I (6 equations) and det(R_X) = 1, the latter as det(R_X) >= 0 (_MAT_CONSTRAINTS
    says why). Eq. (8) is then convex in the variables and only the constraints are not.
Independent of handeye's own maths (numpy and scipy only), so that it can check it.

    from sqp_baseline import solve_sqp
    result = solve_sqp(A, B)   # A, B: (M, 4, 4) motions with A[i] @ X = X @ B[i]
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

PARAMETRISATIONS = ("dual_quaternion", "matrix")


@dataclass
class SqpResult:
    x: np.ndarray  #: (4, 4) the estimate, projected onto SE(3)
    iterations: int  #: SLSQP major iterations
    trace_cost: np.ndarray  #: (iterations,) eq. (8) at the iterate after each iteration
    trace_x: np.ndarray  #: (iterations, 4, 4) X of the iterate after each iteration, not projected
    seconds: float  #: wall time of the minimisation (trace recording included)
    success: bool
    message: str


def quaternion_product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions."""
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def dq_to_matrix(q: np.ndarray) -> np.ndarray:
    """X(q) for any 8-vector: the homogeneous rotation formula (|q_r|^2 times a rotation) and
    t = 2 vec(q_d q_r*). Exact on the constraint set; quadratic in q, so smooth off it too."""
    w, x, y, z = q[:4]
    m = np.eye(4)
    m[:3, :3] = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    m[:3, 3] = 2.0 * quaternion_product(q[4:], q[:4] * [1.0, -1.0, -1.0, -1.0])[1:]
    return m


def dq_from_matrix(x: np.ndarray) -> np.ndarray:
    """The unit dual quaternion (q_r, q_d), wxyz, of a 4x4 rigid transform."""
    xyzw = Rotation.from_matrix(x[:3, :3]).as_quat()
    q_r = np.concatenate([[xyzw[3]], xyzw[:3]])
    return np.concatenate([q_r, 0.5 * quaternion_product(np.concatenate([[0.0], x[:3, 3]]), q_r)])


def dq_project(q: np.ndarray) -> np.ndarray:
    """Onto the constraint set: divide both parts by |q_r|, then remove q_d's part along q_r."""
    q_r, q_d = q[:4] / np.linalg.norm(q[:4]), q[4:] / np.linalg.norm(q[:4])
    return dq_to_matrix(np.concatenate([q_r, q_d - (q_r @ q_d) * q_r]))


def dq_jacobian(q: np.ndarray) -> np.ndarray:
    """(8, 4, 4) dX/dq. X(q) is quadratic in q, so central differences with a unit step are exact."""
    eye = np.eye(8)
    return np.array([(dq_to_matrix(q + e) - dq_to_matrix(q - e)) / 2.0 for e in eye])


def mat_to_matrix(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = p[:9].reshape(3, 3)
    m[:3, 3] = p[9:]
    return m


def mat_project(p: np.ndarray) -> np.ndarray:
    """Nearest rotation (polar factor, det +1) and the same t."""
    u, _, vt = np.linalg.svd(p[:9].reshape(3, 3))
    m = mat_to_matrix(p)
    m[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return m


_MAT_JACOBIAN = np.array([mat_to_matrix(e) - mat_to_matrix(np.zeros(12)) for e in np.eye(12)])  # linear
_UPPER = [(j, k) for j in range(3) for k in range(j, 3)]


def _orthogonality(p: np.ndarray) -> np.ndarray:
    """Eq. (6) R R^T = I: its 6 distinct entries."""
    r = p[:9].reshape(3, 3)
    rr = r @ r.T - np.eye(3)
    return np.array([rr[j, k] for j, k in _UPPER])


def _orthogonality_jacobian(p: np.ndarray) -> np.ndarray:
    r = p[:9].reshape(3, 3)
    jac = np.zeros((6, 12))
    for row, (j, k) in enumerate(_UPPER):  # d(r_j . r_k) / dR
        d = np.zeros((3, 3))
        d[j] += r[k]
        d[k] += r[j]
        jac[row, :9] = d.ravel()
    return jac


def _determinant_jacobian(p: np.ndarray) -> np.ndarray:
    r = p[:9].reshape(3, 3)
    return np.concatenate([np.cross(r[1], r[2]), np.cross(r[2], r[0]), np.cross(r[0], r[1]), np.zeros(3)])


_DQ_CONSTRAINTS = [{
    "type": "eq",
    "fun": lambda q: np.array([q[:4] @ q[:4] - 1.0, q[:4] @ q[4:]]),  # |q_r| = 1, q_r . q_d = 0
    "jac": lambda q: np.array([np.concatenate([2.0 * q[:4], np.zeros(4)]), np.concatenate([q[4:], q[:4]])]),
}]
# Eq. (7) det R = 1 as a seventh equality makes the constraint Jacobian rank-deficient on SO(3)
# (its gradient, the cofactor matrix R, is a combination of those of (6)) and SLSQP stops with
# "Singular matrix C"; given (6), det R = +-1, so det R >= 0 picks the same set and is inactive.
_MAT_CONSTRAINTS = [
    {"type": "eq", "fun": _orthogonality, "jac": _orthogonality_jacobian},
    {"type": "ineq", "fun": lambda p: np.linalg.det(p[:9].reshape(3, 3)), "jac": _determinant_jacobian},
]


def cost(A: np.ndarray, B: np.ndarray, x: np.ndarray) -> float:
    """Seed 000 eq. (8): sum_i ||A_i X - X B_i||_F."""
    return float(np.linalg.norm(A @ x - x @ B, axis=(1, 2)).sum())


def _cost_gradient(x: np.ndarray, A: np.ndarray, B: np.ndarray):
    """Eq. (8) and its gradient with respect to the 4x4 entries of X:
    sum_i (A_i^T G_i - G_i B_i^T), G_i = E_i / ||E_i||, E_i = A_i X - X B_i (0 where E_i = 0)."""
    e = A @ x - x @ B
    norms = np.linalg.norm(e, axis=(1, 2))
    g = e / np.where(norms > 0, norms, 1.0)[:, None, None]
    return float(norms.sum()), (np.transpose(A, (0, 2, 1)) @ g - g @ np.transpose(B, (0, 2, 1))).sum(axis=0)


def solve_sqp(A, B, x0: Optional[np.ndarray] = None, max_iterations: int = 200, tolerance: float = 1e-12,
              parametrisation: str = "dual_quaternion") -> SqpResult:
    """Minimise eq. (8) subject to X in SE(3) with scipy's SLSQP, recording every iteration.

    x0: the start (4x4). The paper does not state its SQP start, so None means the identity.
    tolerance: SLSQP's ftol (an absolute precision on the cost and the constraint violation).
    Gradients are analytic. The paper does not say; with scipy's finite differences instead (measured
    on six of seed000_table1's trials) SLSQP takes the same number of iterations (+-1) to the same X
    (within 1e-7), at about 13 cost evaluations per iteration (the paper: "more than 10 times").
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    start_x = np.eye(4) if x0 is None else np.asarray(x0, dtype=float)
    if parametrisation == "dual_quaternion":
        to_matrix, project, constraints = dq_to_matrix, dq_project, _DQ_CONSTRAINTS
        p0 = dq_from_matrix(start_x)
        jacobian = dq_jacobian
    elif parametrisation == "matrix":
        to_matrix, project, constraints = mat_to_matrix, mat_project, _MAT_CONSTRAINTS
        p0 = np.concatenate([start_x[:3, :3].ravel(), start_x[:3, 3]])

        def jacobian(p):
            return _MAT_JACOBIAN
    else:
        raise ValueError(f"parametrisation must be one of {PARAMETRISATIONS}, got {parametrisation!r}")

    def fun(p):
        value, d_x = _cost_gradient(to_matrix(p), A, B)
        return value, np.tensordot(jacobian(p), d_x, axes=([1, 2], [0, 1]))  # chain rule through X(p)

    costs, xs = [], []

    def record(p: np.ndarray) -> None:
        x = to_matrix(p)
        costs.append(cost(A, B, x))
        xs.append(x)

    start = time.perf_counter()
    res = minimize(fun, p0, jac=True, method="SLSQP", constraints=constraints, callback=record,
                   options={"maxiter": max_iterations, "ftol": tolerance})
    seconds = time.perf_counter() - start
    return SqpResult(x=project(res.x), iterations=int(res.nit), trace_cost=np.array(costs),
                     trace_x=np.array(xs).reshape(-1, 4, 4), seconds=seconds, success=bool(res.success),
                     message=str(res.message))
