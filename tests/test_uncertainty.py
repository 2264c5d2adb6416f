"""The default's error bars beyond the model (issue 18): the misfit widening, the 12 x 12
covariance of X and Y, and the prediction of a camera pose with its covariance
(`Calibration.predict`), checked against held-out poses."""

import handeye
import numpy as np
import pytest
from rigs import ROT_NOISE, SETUPS, TRANS_NOISE, make_rig
from scipy.spatial.transform import Rotation


def _residual(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    rot = Rotation.from_matrix(measured[:3, :3] @ predicted[:3, :3].T).as_rotvec()
    return np.concatenate([rot, measured[:3, 3] - predicted[:3, 3]])


@pytest.mark.parametrize("setup", SETUPS)
def test_exact_poses_are_predicted_exactly(setup):
    rig = make_rig(3, 12, setup)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup)
    predicted, cov = cal.predict(rig.robot_poses)
    assert predicted.shape == (12, 4, 4) and cov.shape == (12, 6, 6)
    np.testing.assert_allclose(predicted, rig.camera_poses, atol=1e-8)
    assert np.abs(cov).max() < 1e-16  # exact data: no noise estimated, nothing uncertain


@pytest.mark.parametrize("setup", SETUPS)
def test_predicted_covariances_of_noisy_poses_are_positive_definite_and_cover_the_noise(setup):
    rig = make_rig(3, 12, setup, noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=setup)
    _, cov = cal.predict(rig.robot_poses)
    np.testing.assert_allclose(cov, np.transpose(cov, (0, 2, 1)), rtol=0, atol=1e-12 * np.abs(cov).max())
    eigenvalues = np.linalg.eigvalsh(cov)
    # Positive definite by a margin: the smallest is no rounding residue of the largest.
    assert eigenvalues.min() > 1e-3 * eigenvalues.max(), (eigenvalues.min(), eigenvalues.max())
    # The camera poses were perturbed by ROT_NOISE / sqrt(3) rad and TRANS_NOISE / sqrt(3) m per
    # axis; the prediction carries that noise plus X's and Y's uncertainty.
    rot_sigma = np.sqrt(np.mean(cov[:, [0, 1, 2], [0, 1, 2]]))
    trans_sigma = np.sqrt(np.mean(cov[:, [3, 4, 5], [3, 4, 5]]))
    assert 0.8 < rot_sigma / (ROT_NOISE / np.sqrt(3)) < 2.0, rot_sigma
    assert 0.8 < trans_sigma / (TRANS_NOISE / np.sqrt(3)) < 2.0, trans_sigma


@pytest.mark.parametrize("setup", SETUPS)
def test_held_out_poses_fall_within_their_predicted_covariance(setup):
    # Leave each pose out, predict it from the rest: z^2 = r^T S^-1 r / 6 averages 1 when S is the
    # residual's covariance (the pose noise plus X's and Y's uncertainty carried through).
    z2 = []
    for seed in (1, 2, 3):
        rig = make_rig(seed, 20, setup, noisy=True)
        for k in range(20):
            keep = np.delete(np.arange(20), k)
            cal = handeye.calibrate(rig.robot_poses[keep], rig.camera_poses[keep], setup=setup)
            predicted, cov = cal.predict(rig.robot_poses[k:k + 1])
            r = _residual(rig.camera_poses[k], predicted[0])
            z2.append(r @ np.linalg.solve(cov[0], r) / 6)
    rms = np.sqrt(np.mean(z2))
    assert 0.8 < rms < 1.25, rms


def test_covariance_and_misfit_are_stored_and_predictions_survive_a_round_trip():
    rig = make_rig(5, 15, "eye_in_hand", noisy=True)
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand")
    r = cal.refinement
    full = np.array(r["covariance"])
    assert full.shape == (12, 12)
    np.testing.assert_allclose(full[:6, :6], cal.covariance)
    assert len(r["misfit"]) == 4 and all(f >= 1.0 for f in r["misfit"])
    back = handeye.Calibration.from_json(cal.to_json())
    for a, b in zip(cal.predict(rig.robot_poses), back.predict(rig.robot_poses)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_predict_needs_a_refinement_over_poses():
    rig = make_rig(5, 10, "eye_in_hand", noisy=True)
    plain = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand", method="daniilidis")
    cal = handeye.calibrate(rig.robot_poses, rig.camera_poses, setup="eye_in_hand")
    older = cal.to_dict()
    del older["refinement"]["covariance"]  # files written before the 12 x 12 covariance was stored
    A = np.array([rig.robot_motion(i, i + 1) for i in range(rig.n - 1)])
    B = np.array([rig.camera_motion(i, i + 1) for i in range(rig.n - 1)])
    from_motions = handeye.solve_axxb(A, B, method="daniilidis", refine=True)  # refined, but no Y
    assert from_motions.covariance is not None
    for unable in (plain, handeye.Calibration.from_dict(older), from_motions):
        with pytest.raises(handeye.InvalidInputError, match=r"no refinement over poses with Y and its covariance; "
                           r"calibrate with the default \(refine on\) from absolute poses") as e:
            unable.predict(rig.robot_poses)
        assert e.value.argument == "predict"
    with pytest.raises(handeye.InvalidInputError, match=r"^robot_poses\[0\]: contains NaN") as e:
        cal.predict(np.full((2, 4, 4), np.nan))
    assert (e.value.argument, e.value.index) == ("robot_poses", 0)


def _narrow_robot_poses(rng, near: int, far: int) -> np.ndarray:
    """`near` poses within about 6 deg of one orientation, `far` turned a radian from it: the far
    ones carry most of the rotation information."""
    base = Rotation.random(random_state=rng)
    out = []
    for k in range(near + far):
        turn = rng.normal(0, 0.1, 3) if k < near else 1.0 * (v := rng.normal(size=3)) / np.linalg.norm(v)
        m = np.eye(4)
        m[:3, :3] = (base * Rotation.from_rotvec(turn)).as_matrix()
        m[:3, 3] = rng.normal(0, 0.1, 3) + [0.4, 0.0, 0.3]
        out.append(m)
    return np.array(out)


def test_misfit_widens_an_estimated_noise_model_only():
    # The informative poses three times noisier than the rest (oblique views): one estimated noise
    # level puts too little weight on what X's sigma depends on, and the residuals show it (misfit
    # above 1 on X, as in crates/handeye/tests/misfit.rs); a stated noise keeps the caller's covariance.
    rng = np.random.default_rng(9)
    near, far = 24, 6
    rig = make_rig(6, near + far, "eye_in_hand", robot_poses=_narrow_robot_poses(rng, near, far))
    camera = rig.camera_poses.copy()
    for i, c in enumerate(camera):
        s = 3.0 if i >= near else 1.0
        c[:3, :3] = Rotation.from_rotvec(rng.normal(0, 1e-3 * s, 3)).as_matrix() @ c[:3, :3]
        c[:3, 3] += rng.normal(0, 1e-3 * s, 3)
    off = {"ransac": False}
    estimated = handeye.calibrate(rig.robot_poses, camera, setup="eye_in_hand", robust=off)
    assert max(estimated.refinement["misfit"][:2]) > 1.2, estimated.refinement["misfit"]
    stated = handeye.calibrate(rig.robot_poses, camera, setup="eye_in_hand", robust=off,
                               refine={"camera_noise_deg_mm": (0.06, 1.0), "robot_noise_deg_mm": (0, 0)})
    assert stated.refinement["misfit"] == [1.0] * 4
