"""The solve runs with the GIL released: another Python thread keeps running meanwhile."""

import threading
import time

import handeye
import numpy as np
from scipy.spatial.transform import Rotation


def _rig(n: int, seed: int = 5):
    rng = np.random.default_rng(seed)
    X = np.eye(4)
    X[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    X[:3, 3] = [0.05, -0.02, 0.1]
    base_T_target = np.eye(4)
    base_T_target[:3, 3] = [0.6, 0.1, 0.0]
    robot = np.tile(np.eye(4), (n, 1, 1))
    robot[:, :3, :3] = Rotation.random(n, random_state=seed + 1).as_matrix()
    robot[:, :3, 3] = rng.uniform(-0.3, 0.3, (n, 3))
    camera = np.linalg.inv(X) @ np.linalg.inv(robot) @ base_T_target
    return robot, camera


def test_other_threads_run_during_a_long_solve():
    robot, camera = _rig(400)  # 79800 motions: tens of milliseconds of work in Rust
    start = time.perf_counter()
    handeye.calibrate(robot, camera, setup="eye_in_hand")
    solo = time.perf_counter() - start

    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    worker = threading.Thread(target=ticker)
    worker.start()
    time.sleep(0.005)
    t0 = time.perf_counter()
    handeye.calibrate(robot, camera, setup="eye_in_hand")
    t1 = time.perf_counter()
    stop.set()
    worker.join()
    during = [t for t in ticks if t0 < t < t1]
    # With the GIL held the ticker could not run at all between t0 and t1 (except at the very
    # start and end, during argument conversion); released, it ticks throughout.
    assert solo > 0.005, f"the solve is too short ({solo * 1e3:.2f} ms) to tell"
    assert len(during) >= 3, f"only {len(during)} ticks during a {(t1 - t0) * 1e3:.1f} ms solve"
