"""benchmarks/next_pose.py runs: one trial of each pool and noise (the benchmark imports the
package's internals, which a refactor can move; its numbers are the benchmark's, not checked
here), and its free oracle search comes at least as close to its target as the one that keeps
the random first pose (it may choose it, so an exchange search that did not would be broken)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import handeye
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))  # not a package
import next_pose  # noqa: E402


@pytest.mark.parametrize("noise", range(len(next_pose.NOISE)))
@pytest.mark.parametrize("pool", range(len(next_pose.POOLS)))
def test_one_trial_of_every_configuration_runs(noise, pool):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        out, out_cv, (bound_start, bound_free, bound_easy) = next_pose.trial(7, "eye_in_hand", next_pose.POOLS[pool],
                                                                 next_pose.NOISE[noise][1])
    assert set(out) == set(next_pose.STRATEGIES)
    for name, (rot, trans) in out.items():
        if name != "easy_handeye 6":  # may be refused (its six poses can leave X undetermined)
            assert np.isfinite(rot) and np.isfinite(trans), name
    assert {"random 12", "guided 6", "guided 8", "easy_handeye 17"} <= set(out_cv)
    # The free search can choose the constrained one's poses, so it is at least as close.
    assert 0 < bound_free <= bound_start * (1 + 1e-9)
    # The search against easy_handeye's 17 is a ratio to a finite, positive reference.
    assert 0 < bound_easy < np.inf
