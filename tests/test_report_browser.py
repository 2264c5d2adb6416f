"""The HTML report in a real browser (headless Chromium from the distribution's packages, driven
over the DevTools protocol, tests/browser.py): it loads with no console error, no exception and
no request beyond the file itself, every SVG has a non-empty laid-out box and draws inside its own
viewBox (no label cut off), and the page is no wider than the window. In CI (.ci/run installs
Chromium and sets HANDEYE_REQUIRE_BROWSER) a missing browser fails the test; elsewhere it skips."""

from __future__ import annotations

import os
import warnings

import handeye
import pytest
from browser import MEASURE_SVGS, Browser, chromium_path
from handeye.report import write_report

REQUIRED = bool(os.environ.get("HANDEYE_REQUIRE_BROWSER") or os.environ.get("CI"))


@pytest.fixture(scope="module")
def browser():
    path = chromium_path()
    if path is None:
        if REQUIRED:
            pytest.fail("Chromium is required here (CI or HANDEYE_REQUIRE_BROWSER) but /usr/bin/chromium is missing; "
                        "install it with `apt-get install -y chromium`")
        pytest.skip("Chromium is not installed (apt-get install -y chromium); CI installs it and runs this test")
    b = Browser(path)
    yield b
    b.close()


def streamed_report(tmp_path, setup):
    """A report of a live run with a knock and a restart, and of its calibration, for `setup`."""
    cell = handeye.sim.Cell(6, setup)
    stream = handeye.Calibrator(setup=setup)
    robot, camera = cell.record(30)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", handeye.WeakDataWarning)
        for r, c in zip(robot, camera):
            stream.add(r, c)
        cell.knock(0.5, 2.0)
        r2, c2 = cell.record(4)
        stream.check(r2[:2], c2[:2])
        stream.restart()
        for r, c in zip(r2, c2):
            stream.add(r, c)
        # An iterative method, so that the report has every plot (its convergence too).
        cal = handeye.calibrate(robot, camera, setup=setup, method="zhang", refine=True)
    path = tmp_path / f"report_{setup}.html"
    write_report(path, cal, robot, camera, stream=stream, source="browser test")
    return path


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_the_report_lays_out_in_chromium_without_errors(browser, tmp_path, setup):
    path = streamed_report(tmp_path, setup)
    page = browser.load(path, MEASURE_SVGS)
    assert page["errors"] == []
    assert page["requests"] == [path.resolve().as_uri()]
    layout = page["value"]
    assert layout["title"] == "Hand-eye calibration"
    labels = [s["label"] for s in layout["svgs"]]
    # Residual bars (2), axes, convergence, the rig and the drift statistic.
    assert len(labels) == 6, labels
    assert "the rig from three directions" in labels and "drift statistic" in labels
    for s in layout["svgs"]:
        assert s["width"] > 50 and s["height"] > 50 and s["children"] > 3, s
        assert s["w"] > 0 and s["h"] > 0, s
        # Everything drawn lies inside the viewBox (1 px slack for anti-aliasing).
        assert s["x"] >= -1 and s["y"] >= -1, s
        assert s["x"] + s["w"] <= s["vw"] + 1 and s["y"] + s["h"] <= s["vh"] + 1, s
    assert layout["scrollWidth"] <= layout["innerWidth"]
