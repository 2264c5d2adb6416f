"""The `handeye` command. It parses arguments, reads files, calls the API and prints; no maths here."""

from __future__ import annotations

import argparse
import ast
import json
import os
import subprocess
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import cli_io, cli_suggest
from ._core import __version__
from .api import (
    DEFAULT_METHOD,
    INNER_METHODS,
    METHODS,
    PAIRS,
    REFINE_KEYS,
    ROBUST_KEYS,
    SETUPS,
    Calibration,
    calibrate,
    convention_readings,
    method_descriptions,
    transform_difference,
)
from .cli_io import UsageError
from .errors import DegenerateMotionError, HandEyeError, InternalError, PoseFileError, WeakDataWarning
from .io import PoseData, load_poses, read_moveit_samples
from .io.textfile import parse_json

X_NAMES = {"eye_in_hand": "flange_T_camera", "eye_to_hand": "base_T_camera"}
Y_NAMES = {"eye_in_hand": "base_T_target", "eye_to_hand": "flange_T_target"}


def _matrix_lines(m: np.ndarray) -> List[str]:
    return ["  [" + "  ".join(f"{v:+.6f}" for v in row) + "]" for row in m]


def example_dir() -> Path:
    """Folder of the bundled MoveIt sample (installed with the package)."""
    return Path(str(resources.files("handeye") / "data" / "moveit_calibration"))


def _format_text(cal: Calibration, seconds: float, source: str, image_seconds: Optional[Dict[str, float]] = None
                 ) -> str:
    timed = "reading the files not counted"
    if image_seconds:
        names = {"detection": "board detection", "intrinsics": "intrinsics calibration", "poses": "PnP"}
        before = [f"{names.get(k, k)} {v * 1e3:.0f} ms" for k, v in image_seconds.items() if k != "calibration"]
        timed = ", ".join(before) + " before it, not counted"
    what = "calibrated from the pixels" if cal.reprojection is not None else "calibrated"
    lines = [
        f"handeye {__version__}: {cal.setup} calibration of {source}",
        f"method {cal.method}, {cal.n_poses} pose pairs, {cal.n_motions} motions"
        + (f", {cal.iterations} iterations" if cal.iterations is not None else "")
        + f"; {what} in {seconds * 1e3:.3f} ms ({timed})",
        "",
        f"X = {X_NAMES.get(cal.setup or '', 'X')} (4x4, translation in metres):",
    ]
    lines += _matrix_lines(cal.X)
    t = cal.translation_mm
    w, x, y, z = cal.quaternion_wxyz
    lines += [
        f"translation (mm):            x {t[0]:+.3f}  y {t[1]:+.3f}  z {t[2]:+.3f}",
        f"rotation quaternion (wxyz):  w {w:+.8f}  x {x:+.8f}  y {y:+.8f}  z {z:+.8f}",
        "",
    ]
    lines += _residual_lines(cal)
    lines += [
        f"rotation axes: {cal.observability.rotating_motions} rotating motions, spread "
        f"{cal.observability.axis_spread_deg:.1f} deg",
    ]
    if cal.sigma_rotation_deg is not None:
        sr, st = cal.sigma_rotation_deg, cal.sigma_translation_mm
        lines.append(f"uncertainty (1 sigma): rotation {sr[0]:.4f} {sr[1]:.4f} {sr[2]:.4f} deg (about X's camera "
                     f"axes), translation {st[0]:.3f} {st[1]:.3f} {st[2]:.3f} mm")
    if cal.refinement is not None and cal.refinement.get("camera_errors") == "accumulating":
        ratios = cal.refinement.get("serial_ratios")
        found = (f"the pose residuals in time order move like a random walk (von Neumann ratios {ratios[0]:.2f}, "
                 f"{ratios[1]:.2f}; 2 for independent errors)") if ratios else "as stated"
        lines.append(f"camera errors: accumulating along the path (odometry), {found}; X from the steps "
                     "between successive poses")
    if cal.scale is not None:
        sigma = f" +- {cal.scale_sigma:.6f} (1 sigma)" if cal.scale_sigma is not None else ""
        lines.append(f"camera translation scale: {cal.scale:.6f}{sigma} (metric = scale x given)")
    if cal.robust is not None:
        lines += [""] + _robust_lines(cal)
    lines += ["", "diagnostics:"] + [f"  {f['severity']}: {f['message']}" for f in cal.diagnostics.findings]
    if not cal.diagnostics.findings:
        lines.append("  none")
    if cal.Y is not None:
        p = cal.pose_residuals
        lines += ["", f"Y = {Y_NAMES.get(cal.setup or '', 'Y')} (4x4, translation in metres):"]
        lines += _matrix_lines(cal.Y)
        lines.append(f"residuals of A_i X = Y B_i over {len(p)} poses: rotation rms {p.rotation_deg_rms:.4f} deg, "
                     f"translation rms {p.translation_mm_rms:.3f} mm")
    return "\n".join(lines)


def _stats(values: np.ndarray) -> Tuple[float, float, float]:
    """(rms, median, max) of residuals; NaN for none."""
    if values.size == 0:
        return (float("nan"),) * 3
    return float(np.sqrt(np.mean(values ** 2))), float(np.median(values)), float(np.max(values))


def pose_rows(cal: Calibration) -> List[Dict[str, Any]]:
    """Per pose: kept or rejected, why, and its own residual. The residual of pose i is that of
    M_i X C_i against Y when the calibration has Y, else the median residual of its motions to
    the poses kept (rotation deg, translation mm)."""
    kept = cal.pose_inliers
    n = cal.n_poses or 0
    kept = np.ones(n, dtype=bool) if kept is None else np.asarray(kept, dtype=bool)
    pose = cal.pose_residuals if cal.Y is not None else None
    r = cal.residuals
    rot, trans = np.asarray(r.rotation_deg), np.asarray(r.translation_mm)
    pairs = np.asarray(cal.motion_pairs, dtype=int).reshape(-1, 2)
    why = "set aside by the pixel refinement" if cal.reprojection is not None else None
    if why is None and cal.robust is not None and cal.robust.ransac:
        why = (f"RANSAC: its motions disagree with the consensus beyond {cal.robust.rotation_threshold_deg:.3f} deg "
               f"or {cal.robust.translation_threshold_mm:.2f} mm")
    rows = []
    for i in range(n):
        if pose is not None and len(pose.rotation_deg) == n:
            rd, tm = float(pose.rotation_deg[i]), float(pose.translation_mm[i])
        else:
            mine = ((pairs[:, 0] == i) & kept[pairs[:, 1]]) | ((pairs[:, 1] == i) & kept[pairs[:, 0]])
            rd = float(np.median(rot[mine])) if mine.any() else float("nan")
            tm = float(np.median(trans[mine])) if mine.any() else float("nan")
        rows.append({"index": i, "kept": bool(kept[i]), "reason": None if kept[i] else (why or "rejected"),
                     "rotation_deg": rd, "translation_mm": tm})
    return rows


def _residual_lines(cal: Calibration) -> List[str]:
    """The residual table over the motions between poses kept, the rejected poses apart with their
    own residuals (a rejected pose would otherwise dominate a summary that X does not deserve)."""
    r = cal.residuals
    rot, trans = np.asarray(r.rotation_deg), np.asarray(r.translation_mm)
    kept = cal.pose_inliers
    pairs = np.asarray(cal.motion_pairs, dtype=int).reshape(-1, 2)
    if kept is None or np.all(kept) or len(pairs) != len(rot):
        between, title = np.ones(len(rot), dtype=bool), f"over {len(rot)} motions"
    else:
        kept = np.asarray(kept, dtype=bool)
        between = kept[pairs[:, 0]] & kept[pairs[:, 1]]
        title = f"over the {int(between.sum())} motions between the {int(kept.sum())} poses kept"
    (rr, rm, rx), (tr, tmed, tx) = _stats(rot[between]), _stats(trans[between])
    lines = [
        f"residuals of A X = X B {title}:",
        "                      rms       median    max",
        f"  rotation (deg)      {rr:<9.4f} {rm:<9.4f} {rx:.4f}",
        f"  translation (mm)    {tr:<9.3f} {tmed:<9.3f} {tx:.3f}",
    ]
    rejected = [row for row in pose_rows(cal) if not row["kept"]]
    if rejected:
        own = "against Y" if cal.Y is not None else "median of its motions to the poses kept"
        lines.append(f"rejected poses ({len(rejected)}), each with its own residual ({own}):")
        for row in rejected[:20]:
            lines.append(f"  pose {row['index']}: rotation {row['rotation_deg']:.4f} deg, translation "
                         f"{row['translation_mm']:.3f} mm ({row['reason']})")
        if len(rejected) > 20:
            lines.append(f"  ... and {len(rejected) - 20} more (--format json lists every pose)")
    return lines


def _robust_lines(cal: Calibration) -> List[str]:
    r = cal.robust
    lines = [
        f"robust (seed 001), inner solver {r.inner_method}: {r.candidates} of {r.formed} motions rotate the camera "
        f"{r.angle_range_deg[0]:.0f}-{r.angle_range_deg[1]:.0f} deg; {len(r.selected_pairs)} best pairs "
        f"({'exhaustive' if r.exhaustive else 'scalable'} search) use {len(r.selected_motions)} motions",
        f"  condition number sigma1/sigma6: {r.condition_before:.3f} (candidates) -> {r.condition_after:.3f} "
        "(selected)",
    ]
    if r.ransac:
        bad = [int(k) for k in r.outlier_poses]
        shown = ", ".join(str(k) for k in bad[:20]) + (" ..." if len(bad) > 20 else "")
        lines += [
            f"  RANSAC: {r.samples} samples, thresholds {r.rotation_threshold_deg:.3f} deg / "
            f"{r.translation_threshold_mm:.2f} mm; {int(np.sum(r.motion_inliers))} of {r.formed} motions agree",
            f"  outlier poses: {len(bad)} of {len(r.pose_inliers)}" + (f" (indices {shown})" if bad else ""),
        ]
    lines.append(f"  final solve on {r.used} motions ({r.refit})")
    if r.note:
        lines.append(f"  note: {r.note}")
    return lines


def _settings(items: Optional[List[str]], flag: str) -> Optional[dict]:
    """--robust / --refine KEY=VALUE pairs; values are JSON (numbers, true/false, null, "strings", [lists])."""
    if not items:
        return None
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"handeye: error: {flag} takes KEY=VALUE, got {item!r}")
        try:
            out[key] = parse_json(value, f"{flag} {key}")
        except PoseFileError:  # not JSON (or nested absurdly deep): the text as it stands
            out[key] = value
    return out


@dataclass
class Run:
    """One calibration from the command line's inputs."""

    cal: Calibration
    data: PoseData  #: the pose pairs calibrated on (for images: those of the images used)
    source: str
    seconds: float
    reference: Optional[dict] = None  #: the bundled example's published answer
    image_report: Any = None  #: handeye.vision.VisionReport for image data
    views: List[Any] = field(default_factory=list)  #: the board through the chain per image used (image data)


def _inputs(args: argparse.Namespace) -> tuple:
    """(PoseData or None for images, setup, source, reference) from the input arguments."""
    given = [name for name, on in (("a pose FILE", args.file), ("--example", args.example),
                                   ("--images/--robot-poses", args.images or args.robot_poses),
                                   ("--robot-stream/--camera-stream", args.robot_stream or args.camera_stream)) if on]
    if len(given) > 1:
        raise UsageError(f"give one input, not {' and '.join(given)}")
    if args.example:
        folder = example_dir()
        data = read_moveit_samples(folder / "pose_samples.json")
        return (data, args.setup or "eye_to_hand", "the bundled MoveIt sample (50 real eye-to-hand pose pairs)",
                json.loads((folder / "reference.json").read_text()))
    if args.file:
        data = load_poses(args.file, units=args.units, setup=args.setup)
        setup = args.setup or data.setup
        if setup is None:
            raise UsageError(f"{args.file} does not state the setup; pass --setup eye_in_hand or eye_to_hand")
        if args.setup and data.setup and args.setup != data.setup:
            print(f"handeye: note: --setup {args.setup} overrides the file's {data.setup}", file=sys.stderr)
        return data, setup, args.file, None
    if args.images or args.robot_poses:
        if args.setup is None:
            raise UsageError("images do not state the setup; pass --setup eye_in_hand or eye_to_hand")
        return None, args.setup, f"images in {args.images or 'the pose file'}", None
    if args.robot_stream or args.camera_stream:
        if args.setup is None:
            raise UsageError("streams do not state the setup; pass --setup eye_in_hand or eye_to_hand")
        robot, camera, offset = cli_io.paired_streams(args, args.setup)
        data = PoseData(robot_poses=robot, camera_poses=camera, setup=args.setup, source=args.robot_stream)
        source = f"{args.robot_stream} and {args.camera_stream} ({len(robot)} pairs, time offset {offset:+.4f} s)"
        return data, args.setup, source, None
    raise UsageError("give a pose FILE, --example, --images with --robot-poses, or --robot-stream and --camera-stream")


def _run(args: argparse.Namespace) -> Run:
    """Reads the inputs and calibrates (HandEyeError and UsageError propagate)."""
    data, setup, source, reference = _inputs(args)
    refine = False if args.no_refine else _settings(args.refine, "--refine")
    kwargs = dict(method=args.method, pairs=args.pairs, inner_method=args.inner_method,
                  robust=_settings(args.robust, "--robust"), refine=refine, check=not args.no_check)
    if args.scale == "estimate":
        if data is None:
            raise UsageError("--scale estimate is for camera poses known up to scale; poses from --images use the "
                             "board's metric size")
        kwargs["scale"] = "estimate"
    start = time.perf_counter()
    image_report = None
    with warnings.catch_warnings():
        # The findings are printed with the rest of the diagnostics.
        warnings.simplefilter("ignore", WeakDataWarning)
        if data is None:
            cal, image_report, used_robot = cli_io.poses_from_images(args, setup, kwargs,
                                                                     _settings(args.pixels, "--pixels"))
            data = PoseData(robot_poses=used_robot, camera_poses=image_report.camera_poses, setup=setup,
                            source=source)
        else:
            cal = calibrate(data.robot_poses, data.camera_poses, setup=setup, **kwargs)
    # What is timed is the calibration itself; for images their detection and PnP are apart.
    seconds = image_report.seconds["calibration"] if image_report is not None else time.perf_counter() - start
    views = cli_io.chain_views(cal, image_report, data.robot_poses) if image_report is not None else []
    return Run(cal, data, str(source), seconds, reference, image_report, views)


def _reference_difference(run: Run) -> Optional[tuple]:
    if run.reference is None:
        return None
    return transform_difference(run.cal.X, np.array(run.reference["X"]))


def _calibrate(args: argparse.Namespace) -> int:
    run = _run(args)
    cal = run.cal
    cli_io.write_outputs(args, run)
    if args.format == "json":
        out = cal.to_dict()
        out["source"] = run.source
        out["seconds"] = run.seconds  # the calibration alone
        if run.image_report is not None:
            out["seconds_images"] = dict(run.image_report.seconds)
        out["diagnostics"] = cal.diagnostics.to_dict()
        # Per pose: kept or rejected, why, its own residual (null where there is none).
        out["poses"] = [{k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in row.items()}
                        for row in pose_rows(cal)]
        if run.image_report is not None:
            out["images"] = run.image_report.to_dict()
        if run.reference is not None:
            rot, trans = _reference_difference(run)
            out["reference"] = {"X": run.reference["X"], "rotation_deg": rot, "translation_mm": trans}
        print(json.dumps(out, indent=None if args.compact else 2))
        return 0
    print(_format_text(cal, run.seconds, run.source, run.image_report.seconds if run.image_report else None))
    if run.image_report is not None:
        print("\n" + "\n".join(cli_io.image_lines(run.image_report, run.views)))
    if run.reference is not None:
        rot, trans = _reference_difference(run)
        tol = run.reference["tolerance"]
        ok = rot <= tol["rotation_deg"] and trans <= tol["translation_mm"]
        print(f"\nagainst MoveIt's published answer for this data: {rot:.3f} deg, {trans:.2f} mm "
              f"({'within' if ok else 'OUTSIDE'} {tol['rotation_deg']} deg / {tol['translation_mm']} mm)")
    return 0


def _report(args: argparse.Namespace) -> int:
    """Calibrates as `calibrate` does and writes the HTML report (nothing else)."""
    run = _run(args)
    cli_io.write_report_file(args.output, run)
    cal = run.cal
    sr = cal.sigma_rotation_deg
    line = (f"handeye: {cal.setup} calibration of {run.source}: {cal.n_poses} poses, method {cal.method}, "
            f"{len(cal.diagnostics.findings)} finding{'' if len(cal.diagnostics.findings) == 1 else 's'}")
    if sr is not None:
        line += f", worst 1 sigma {max(sr):.3f} deg / {max(cal.sigma_translation_mm):.2f} mm"
    print(line)
    return 0


def _reading_lines(readings: Dict[str, Any], setup: str) -> List[str]:
    """The poses under each reading of the conventions, for a convention or unit finding."""
    other = "eye_in_hand" if setup == "eye_to_hand" else "eye_to_hand"

    def deg(key: str) -> str:
        return "cannot tell" if readings[key] is None else f"{readings[key]:.4f} deg"

    lines = [
        "    rotation misfit of the best X (median), under each reading of the poses:",
        f"      as given ({setup}: base_T_flange, camera_T_target)    {deg('stated_deg')}",
        f"      camera poses inverted (target_T_camera given)          {deg('camera_inverted_deg')}",
        f"      robot poses inverted, or the setup {other}   {deg('robot_inverted_deg')}",
    ]
    ratio = readings["length_ratio"]
    lines.append("    camera lengths / robot lengths along the same screw axes: "
                 + ("cannot tell" if ratio is None else f"{ratio:.4g} (1 when both use one unit)"))
    return lines


def _doctor(args: argparse.Namespace) -> int:
    """Checks a pose file: conventions, units, screw congruence, axis coverage, what the default
    calibration rejects. A convention or unit problem is a finding (the poses under each reading,
    and the fix) with exit status 1, as is a calibration refused for degenerate motions."""
    data = load_poses(args.file, units=args.units, setup=args.setup)
    setup = args.setup or data.setup
    if setup is None:
        print(f"handeye: error: {args.file} does not state the setup; pass --setup eye_in_hand or eye_to_hand",
              file=sys.stderr)
        return 2
    readings = convention_readings(data.robot_poses, data.camera_poses, setup=setup)
    if readings["refusal"] is not None:
        print(f"handeye doctor: {args.file}, {setup}, {len(data.robot_poses)} poses")
        print("  conventions and units: PROBLEM, the poses do not fit the stated reading")
        print("\n".join(_reading_lines(readings, setup)))
        print("  findings:")
        print(f"    error: {readings['refusal']}")
        return 1
    refused = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WeakDataWarning)
        try:
            cal = calibrate(data.robot_poses, data.camera_poses, setup=setup)
        except DegenerateMotionError as exc:
            # The refusal is the finding; the closed form still shows the rest of the picture.
            refused = str(exc)
            cal = calibrate(data.robot_poses, data.camera_poses, setup=setup, refine=False)
    diag = cal.diagnostics
    print(f"handeye doctor: {args.file}, {setup}, {len(data.robot_poses)} poses, {cal.n_motions} motions")
    print("  conventions and units: consistent with base_T_flange and camera_T_target in one length unit")
    angle, along = diag.screw_angle_defect_deg, diag.screw_along_axis_defect_mm
    if angle is not None and len(angle):
        print(f"  screw congruence (|angle A - angle B|): median {np.median(angle):.4f} deg, "
              f"max {np.max(angle):.4f} deg")
    finite = along[np.isfinite(along)] if along is not None else np.array([])
    if finite.size:
        print(f"  screw congruence (|d A - d B|, d the translation along the axis, motions of 10-170 deg): "
              f"median {np.median(finite):.3f} mm, "
              f"max {np.max(finite):.3f} mm")
    if refused:
        print(f"  calibration refused: {refused}")
    if len(diag.flagged_motions):
        shown = ", ".join(f"({int(i)}, {int(j)})" for i, j in diag.flagged_motions[:10])
        print(f"  motions whose screws disagree far beyond the rest (i, j): {shown}"
              + (" ..." if len(diag.flagged_motions) > 10 else ""))
    obs = cal.observability
    print(f"  rotation axes: {obs.rotating_motions} rotating motions, spread {obs.axis_spread_deg:.1f} deg, "
          f"largest rotation {diag.largest_rotation_deg:.1f} deg")
    bad = [int(k) for k in cal.robust.outlier_poses]
    listed = f" ({', '.join(map(str, bad[:20]))})" if bad else ""
    print(f"  poses the robust calibration rejects: {len(bad)}{listed}")
    print("  findings:")
    for f in diag.findings:
        print(f"    {f['severity']}: {f['message']}")
    return 1 if refused else 0


def _methods(_: argparse.Namespace) -> int:
    for name, text in method_descriptions().items():
        print(f"{name:<20} {text}")
    return 0


#: A folder is a checkout's benchmarks folder if it holds this file (the scripts' shared helpers).
BENCHMARK_MARKER = "_common.py"


def benchmark_folders() -> List[Path]:
    """Where `handeye bench` looks for benchmarks/: the source checkout this package was imported
    from (python/handeye/ -> benchmarks/), then the current directory and its parents."""
    package = Path(__file__).resolve().parent
    starts = [*package.parents][:3] + [Path.cwd(), *Path.cwd().parents]
    return list(dict.fromkeys(start / "benchmarks" for start in starts))


def find_benchmarks() -> Optional[Path]:
    for folder in benchmark_folders():
        if (folder / BENCHMARK_MARKER).is_file():
            return folder
    return None


def benchmark_scripts(folder: Path) -> Dict[str, str]:
    """{name: first line of its docstring} of every benchmarks/*.py but the shared helpers
    (names starting with an underscore: _common.py, _kinhec.py)."""
    out = {}
    for path in sorted(folder.glob("*.py")):
        if path.name.startswith("_"):
            continue
        try:
            doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
            doc = ""
        out[path.stem] = doc.strip().splitlines()[0] if doc.strip() else ""
    return out


def _bench_list(scripts: Dict[str, str], stream) -> None:
    width = max(map(len, scripts), default=0)
    print("available benchmarks (handeye bench NAME [args...], e.g. --quick or --write-docs where the script "
          "has them; NAME --help shows its options):", file=stream)
    for name, line in scripts.items():
        print(f"  {name:<{width}}  {line}", file=stream)


def _bench(args: argparse.Namespace) -> int:
    folder = find_benchmarks()
    if folder is None:
        looked = ", ".join(str(f) for f in benchmark_folders()[:4])
        print("handeye: error: no benchmarks folder found: `handeye bench` runs the scripts in benchmarks/ of a "
              "source checkout, which an installed package does not include; clone the repository and run it "
              f"from the checkout (looked in {looked}, ...)", file=sys.stderr)
        return 1
    scripts = benchmark_scripts(folder)
    if args.name is None:
        _bench_list(scripts, sys.stdout)
        return 0
    name = args.name[:-3] if args.name.endswith(".py") else args.name
    if name not in scripts:
        print(f"handeye: error: unknown benchmark {args.name!r} (in {folder})", file=sys.stderr)
        _bench_list(scripts, sys.stderr)
        return 2
    try:
        return subprocess.call([sys.executable, str(folder / f"{name}.py"), *args.args])
    except KeyboardInterrupt:
        return 130


def add_input_arguments(cal: argparse.ArgumentParser) -> None:
    """What to calibrate and how: shared by `calibrate` and `report`."""
    cal.add_argument("file", nargs="?", help="pose file: .json, .yaml, .csv or easy_handeye2 .samples "
                     "(docs/file_formats.md)")
    cal.add_argument("--example", action="store_true", help="run on the bundled MoveIt sample (real data)")
    cal.add_argument("--setup", choices=SETUPS, help="overrides the file's setup")
    cal.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD,
                     help="'robust' (default): seed 001's pair selection and RANSAC around --inner-method")
    cal.add_argument("--inner-method", choices=INNER_METHODS, default="daniilidis", help="solver inside 'robust'")
    cal.add_argument("--refine", action="append", metavar="KEY=VALUE",
                     help="a setting of the refinement (repeatable): " + ", ".join(REFINE_KEYS)
                     + ', e.g. loss="huber" or camera_noise_deg_mm=[0.05,0.5]')
    cal.add_argument("--no-refine", action="store_true", help="skip the maximum-likelihood refinement")
    cal.add_argument("--robust", action="append", metavar="KEY=VALUE",
                     help="a setting of 'robust' (repeatable): " + ", ".join(ROBUST_KEYS))
    cal.add_argument("--pairs", choices=PAIRS, default="all", help="relative motions: every i<j, or i, i+1")
    cal.add_argument("--no-check", action="store_true",
                     help="skip the convention, unit and target-size checks (for data known to be right but unusual)")
    cal.add_argument("--units", choices=("m", "mm"), help="translation units when the file does not state them")
    cal.add_argument("--scale", choices=("metric", "estimate"), default="metric",
                     help="'metric' (default): camera translations in the robot's unit; 'estimate': known up to "
                     "scale (monocular camera, unknown target size), the scale is estimated with X")
    cli_io.add_image_arguments(cal)
    cli_io.add_stream_arguments(cal)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handeye", description="Robot hand-eye calibration (AX = XB).")
    parser.add_argument("--version", action="version", version=f"handeye {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    cal = sub.add_parser("calibrate", help="calibrate from a pose file, images, streams or the bundled example")
    add_input_arguments(cal)
    cal.add_argument("--format", choices=("text", "json"), default="text")
    cal.add_argument("--compact", action="store_true", help="one-line JSON")
    cli_io.add_output_arguments(cal)
    cal.set_defaults(run=_calibrate)

    rep = sub.add_parser("report", help="calibrate and write a self-contained HTML report (plots, diagnostics)",
                         description="Calibrates from the same inputs as `handeye calibrate` and writes one HTML "
                         "file: the answer, its uncertainty and diagnostics, residuals per pose with the rejected "
                         "ones marked, rotation-axis coverage, convergence of iterative methods, and for images "
                         "the board reprojected through the chain.")
    add_input_arguments(rep)
    rep.add_argument("-o", "--output", required=True, metavar="FILE.html", help="where to write the report")
    rep.set_defaults(run=_report)

    doc = sub.add_parser("doctor", help="check a pose file (conventions, units, screw congruence) without calibrating")
    doc.add_argument("file", help="pose file: .json or .csv (docs/file_formats.md)")
    doc.add_argument("--setup", choices=SETUPS, help="overrides the file's setup")
    doc.add_argument("--units", choices=("m", "mm"), help="translation units when the file does not state them")
    doc.set_defaults(run=_doctor)

    cli_suggest.add_parser(sub)

    met = sub.add_parser("methods", help="list the calibration methods with their references")
    met.set_defaults(run=_methods)

    bench = sub.add_parser("bench", help="run benchmarks/NAME.py of a source checkout (lists them without NAME)",
                           description="Runs benchmarks/NAME.py of the source checkout with this interpreter, "
                           "passing the remaining arguments through; without NAME, lists the benchmarks.")
    bench.add_argument("name", nargs="?", help="benchmark script name, without .py")
    bench.add_argument("args", nargs=argparse.REMAINDER, help="arguments for the script (e.g. --quick)")
    bench.set_defaults(run=_bench)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """The command: exit status 0 on success, 1 for an error in the input (one `handeye: error:`
    line), 2 for wrong arguments, 3 for an internal error (a bug: every reader and the API end bad
    input with a HandEyeError); `HANDEYE_DEBUG=1` adds the traceback of an internal error."""
    args = build_parser().parse_args(argv)
    try:
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the guard, not at exit
        return code
    except UsageError as exc:
        print(f"handeye: error: {exc}", file=sys.stderr)
        return 2
    except InternalError as exc:  # a bug inside the library, said so by the library itself
        if os.environ.get("HANDEYE_DEBUG", "") not in ("", "0"):
            traceback.print_exc()
        print(f"handeye: {exc} (the command and the file reproduce it)", file=sys.stderr)
        return 3
    except HandEyeError as exc:
        print(f"handeye: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("handeye: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (piped into `head`): stop quietly, as other tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as exc:  # noqa: BLE001 -- the last guard: a bug, reported as one
        if os.environ.get("HANDEYE_DEBUG", "") not in ("", "0"):
            traceback.print_exc()
        print(f"handeye: internal error: {type(exc).__name__}: {exc} (please report this with the command and the "
              "file)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
