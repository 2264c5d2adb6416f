"""How often the default's X falls outside the 3-sigma region of the covariance it reports, on
small sets (5 to 12 poses) of PnP-like camera noise, split by the camera noise model the
refinement took (per-axis or one rotation and one translation variance).

Each set is a fresh `handeye.sim.Cell` (seeded; views as a careful operator records them), with
camera noise 0.115 deg per rotation axis, 1 mm lateral and 3 mm depth (KinHEC's PnP-like default:
2 mrad, 1 mm lateral, 3 mm depth) and robot noise 0.029 deg / 0.3 mm. "Outside" counts the sets
whose true error e (X's six parameters, as `covariance` orders them) has e^T C^-1 e above 20.06, the
6-dof region with a Gaussian 3 sigma's probability (0.27% of sets when the covariance is right).
docs/methods.md cites it for the refinement's smallest set that may take the per-axis model.

    python benchmarks/small_set_coverage.py [--sets N] [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import handeye
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from kinhec_degeneracy import CHI2_3SIGMA, error_vector, mahalanobis2  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

NOISE = dict(camera_noise_deg=(0.115, 0.115), camera_noise_mm=(1.0, 3.0), robot_noise_deg=0.029, robot_noise_mm=0.3)
POSES = (5, 6, 7, 8, 10, 12)


def per_axis(cal) -> bool:
    """Whether the refinement took the per-axis camera noise (lateral and depth differ)."""
    axes = cal.refinement["noise_axes_deg_mm"]
    return abs(axes[3] - axes[5]) > 1e-9 * abs(axes[5])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sets", type=int, default=300, help="sets per pose count (default 300)")
    parser.add_argument("--write-docs", action="store_true", help="replace its section of docs/results.md")
    args = parser.parse_args(argv)
    info = machine()
    lines = [
        f"Measured {info['date']}, handeye {info['handeye']}; `python benchmarks/small_set_coverage.py`, "
        f"{args.sets} seeded handeye.sim.Cell sets per pose count, eye-in-hand, camera noise 2 mrad, 1 mm "
        "lateral and 3 mm depth, robot 0.5 mrad / 0.3 mm. Share of sets whose X lies outside its reported "
        "3-sigma region (e^T C^-1 e > 20.06; 0.27% when the covariance is right), by the camera noise model "
        "the refinement took (count in brackets).",
        "",
        "| poses | sets | per-axis taken | outside 3 sigma (per-axis) | outside 3 sigma (simple) | all |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for n in POSES:
        found = {True: [], False: []}
        for seed in range(args.sets):
            cell = handeye.sim.Cell(seed, **NOISE)
            robot, camera = cell.record(n)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cal = handeye.calibrate(robot, camera, setup="eye_in_hand")
            found[per_axis(cal)].append(mahalanobis2(error_vector(cal.X, cell.X), cal.covariance) > CHI2_3SIGMA)

        def share(v):
            return f"{100 * np.mean(v):.1f}% ({int(np.sum(v))})" if v else "-"

        taken, simple = found[True], found[False]
        lines.append(f"| {n} | {args.sets} | {len(taken)} | {share(taken)} | {share(simple)} | "
                     f"{share(taken + simple)} |")
        print(lines[-1], flush=True)
    body = "\n".join(lines)
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- small_set_coverage:start -->",
                        "<!-- small_set_coverage:end -->", body,
                        "Refinement: 3-sigma coverage on small sets", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
