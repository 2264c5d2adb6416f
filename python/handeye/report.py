"""`handeye report`: one self-contained HTML file (inline SVG, no scripts, no downloads) with the
answer, its uncertainty, the diagnostics, and plots: the residual of every pose with the rejected
ones marked, the coverage of the rotation axes, the convergence of iterative methods, and for
image data the board reprojected through the chain (robot pose, X, Y) per image, beside its own
PnP fit, with an overlay of the worst image.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from ._core import __version__
from .api import Calibration, transform_difference
from .chain import chain_transforms, fixed_transform
from .io.export import transform_record, write_atomic
from .report_plots import axes, drift_plot, nice_ticks, rig_view

X_NAMES = {"eye_in_hand": "flange_T_camera", "eye_to_hand": "base_T_camera"}
WIDTH, HEIGHT, PAD = 640, 220, 40


def pose_residuals(cal: Calibration, robot_poses: np.ndarray, camera_poses: np.ndarray) -> np.ndarray:
    """(N, 2): per pose, how far its M_i X C_i lies from the fixed transform the good poses
    agree on (rotation deg, translation mm); M_i is base_T_flange eye-in-hand, its inverse
    eye-to-hand."""
    fixed = fixed_transform(cal, robot_poses, camera_poses)
    return np.array([transform_difference(c, fixed) for c in chain_transforms(cal, robot_poses, camera_poses)])


def _svg(body: List[str], width: int = WIDTH, height: int = HEIGHT) -> str:
    """One SVG element of the given size (px)."""
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
            f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">' + "".join(body) + "</svg>")


def _bars(values: np.ndarray, flagged: np.ndarray, label: str, unit: str = "", item: str = "pose") -> str:
    """Bar per pose; rejected poses in red; value axis with ticks in `unit`, index axis below."""
    n = len(values)
    top = float(np.max(values)) if n and np.max(values) > 0 else 1.0
    top = max(nice_ticks(0.0, top)[-1], top)
    left = PAD + 16  # room for the value axis' ticks and title
    w = (WIDTH - left - PAD) / max(n, 1)
    index_ticks = [v for v in nice_ticks(0, max(n - 1, 1), 6) if v == int(v) and v < n]
    body = [f'<text x="{left}" y="14">{html.escape(label)} (max {float(np.max(values)) if n else 0:.3g})</text>']
    body += axes(left, PAD, WIDTH - left - PAD, HEIGHT - 2 * PAD, (-0.5, n - 0.5), (0.0, top), f"{item} index",
                 unit or "value", xticks=index_ticks, fmt="{:g}")
    for i, (v, bad) in enumerate(zip(values, flagged)):
        h = (HEIGHT - 2 * PAD) * v / top
        colour = "#c0392b" if bad else "#2e86c1"
        body.append(f'<rect x="{left + i * w:.1f}" y="{HEIGHT - PAD - h:.1f}" width="{max(w - 1, 1):.1f}" '
                    f'height="{h:.1f}" fill="{colour}"><title>{item} {i}: {v:.4g}</title></rect>')
    body.append(f'<text x="{WIDTH - PAD}" y="14" text-anchor="end">red: left out by the robust pipeline</text>')
    return _svg(body, WIDTH, HEIGHT + 12)


def _axes_plot(axes: np.ndarray) -> str:
    """Rotation axes (camera frame, sign folded to z >= 0) in a Lambert equal-area projection of
    the hemisphere: a good recording spreads them over the disc."""
    size = 260
    r0, c = size / 2 - 20, size / 2
    body = [f'<circle cx="{c}" cy="{c}" r="{r0}" fill="none" stroke="#888"/>',
            f'<text x="6" y="14">rotation axes of camera motions ({len(axes)})</text>']
    for a in axes:
        a = a if a[2] >= 0 else -a
        k = math.sqrt(2 / (1 + a[2])) / math.sqrt(2)  # equal-area radius, 1 at the equator
        body.append(f'<circle cx="{c + r0 * k * a[0]:.1f}" cy="{c - r0 * k * a[1]:.1f}" r="2" fill="#2e86c1"/>')
    body.append(f'<text x="6" y="{size - 6}">centre: camera z axis; rim: axes in the image plane</text>')
    return _svg(body, size, size)


def _convergence(trace: np.ndarray) -> str:
    """Change of X per iteration, log scale."""
    steps = [max(np.linalg.norm(trace[i + 1] - trace[i]), 1e-16) for i in range(len(trace) - 1)]
    if not steps:
        return ""
    logs = np.log10(steps)
    lo, hi = float(np.min(logs)), float(np.max(logs))
    span = max(hi - lo, 1e-9)
    left = PAD + 16  # room for the value axis' ticks and title
    pts = " ".join(f"{left + (WIDTH - left - PAD) * i / max(len(logs) - 1, 1):.1f},"
                   f"{HEIGHT - PAD - (HEIGHT - 2 * PAD) * (v - lo) / span:.1f}" for i, v in enumerate(logs))
    body = [f'<text x="{left}" y="14">change of X per iteration (log10, {lo:.1f} to {hi:.1f})</text>',
            f'<polyline points="{pts}" fill="none" stroke="#2e86c1" stroke-width="2"/>']
    body += axes(left, PAD, WIDTH - left - PAD, HEIGHT - 2 * PAD, (1, max(len(logs), 2)), (lo, lo + span),
                 "iteration", "log10 change", fmt="{:g}")
    return _svg(body, WIDTH, HEIGHT + 12)


def _motion_axes(camera_poses: np.ndarray, limit: int = 400) -> np.ndarray:
    n = len(camera_poses)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    if len(pairs) > limit:
        pairs = [pairs[k] for k in np.linspace(0, len(pairs) - 1, limit).astype(int)]
    out = []
    for i, j in pairs:
        r = camera_poses[i][:3, :3] @ camera_poses[j][:3, :3].T
        v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
        if angle > math.radians(5) and np.linalg.norm(v) > 1e-9:
            out.append(v / np.linalg.norm(v))
    return np.array(out).reshape(-1, 3)


def _overlay(view: Any, magnify: float = 10.0) -> str:
    """One image's detected board points (blue) and those the chain predicts (red), in image
    coordinates, with the error vectors drawn `magnify` times longer so that pixels show."""
    w_img, h_img = view.image_size
    scale = (WIDTH - 2 * PAD) / max(w_img, 1)
    height = int(h_img * scale) + 2 * PAD
    def xy(p):
        return PAD + scale * p[0], PAD + scale * p[1]
    body = [f'<text x="{PAD}" y="14">image {view.index} ({html.escape(Path(view.image).name)}): board through the '
            f"chain, RMS {view.rms_px:.2f} px (its own PnP: {view.pnp_rms_px or float('nan'):.2f} px)</text>",
            f'<rect x="{PAD}" y="{PAD}" width="{scale * w_img:.1f}" height="{scale * h_img:.1f}" fill="none" '
            'stroke="#888"/>']
    for d, q in zip(view.detected_px, view.predicted_px):
        (x0, y0), (x1, y1) = xy(d), xy(d + magnify * (q - d))
        body.append(f'<line x1="{x0:.1f}" y1="{y0:.1f}" x2="{x1:.1f}" y2="{y1:.1f}" stroke="#c0392b"/>')
        body.append(f'<circle cx="{x0:.1f}" cy="{y0:.1f}" r="2" fill="#2e86c1"/>')
    body.append(f'<text x="{PAD}" y="{height - 12}">blue: detected points; red: error to the predicted point, drawn '
                f"{magnify:g}x longer</text>")
    return _svg(body, WIDTH, height)


def _image_section(views: Sequence[Any]) -> str:
    """Per image: the board reprojected through robot pose, X and Y against its own PnP fit."""
    if not views:
        return ""
    rms = np.array([v.rms_px for v in views])
    flagged = np.array([v.outlier for v in views])
    pixels = any(v.rms_before_px is not None for v in views)
    def before(v: Any) -> str:
        return f"<td>{v.rms_before_px:.3f}</td>" if pixels and v.rms_before_px is not None else ""
    rows = "".join(f"<tr><td>{v.index}</td><td>{html.escape(Path(v.image).name)}</td><td>{len(v.detected_px)}</td>"
                   f"<td>{v.pnp_rms_px:.3f}</td>{before(v)}<td>{v.rms_px:.3f}</td><td>{v.max_px:.2f}</td>"
                   f"<td>{'robot pose set aside' if v.outlier else 'used'}</td></tr>" for v in views)
    head_before = "<th>chain RMS px before</th>" if pixels else ""
    table = ("<table><tr><th>image</th><th>file</th><th>points</th><th>PnP RMS px</th>"
             f"{head_before}<th>chain RMS px</th><th>chain max px</th><th></th></tr>{rows}</table>")
    kept = [v for v in views if not v.outlier] or list(views)
    worst = max(kept, key=lambda v: v.rms_px)
    note = ("<p>PnP: the image's own pose fit; chain: the board projected with the camera pose that the robot "
            "pose, X and Y predict. The difference is what robot, X and Y add to the camera's own error."
            + (" Before: with the pose-based X and Y that the pixel refinement started from." if pixels else "")
            + "</p>")
    return ("<h2>Board reprojection through the chain</h2>" + note + table
            + _bars(rms, flagged, "chain reprojection RMS per image used (px)", "px", "image") + _overlay(worst))


def _table(rows: Sequence[Tuple[str, str]]) -> str:
    return "<table>" + "".join(f"<tr><th>{html.escape(a)}</th><td>{b}</td></tr>" for a, b in rows) + "</table>"


def _rig_section(cal: Calibration, robot_poses: Any, camera_poses: Any) -> str:
    """The rig from three orthographic directions (report_plots.rig_view)."""
    robot = np.asarray(robot_poses, dtype=float)
    fixed = fixed_transform(cal, robot, camera_poses)
    flagged = ~cal.pose_inliers if cal.pose_inliers is not None else None
    return ("<h2>The rig</h2><p>Base, flange poses, camera and target as the calibration places them (base frame, "
            "one scale in all three views). The camera should look at the target; if it looks away, or the "
            "target sits behind it, a convention is flipped.</p>" + rig_view(cal.setup, cal.X, fixed, robot, flagged))


def _stream_section(stream: Any) -> str:
    """A Calibrator run: its drift statistic per pose and its checks."""
    history = list(getattr(stream, "history", []))
    checks = list(getattr(stream, "checks", []))
    restarts = list(getattr(stream, "restarts", []))
    last = history[-1] if history else None
    moved = sum(1 for c in checks if c.moved)
    text = (f"<p>{len(history)} poses added, {sum(1 for u in history if u.outlier)} flagged as outliers, "
            f"{len(restarts)} restarts; {len(checks)} drift checks, {moved} said the camera moved."
            + (f" Last: {html.escape(last.message)}" if last is not None else "") + "</p>")
    return "<h2>Live calibration</h2>" + text + drift_plot(history, checks, restarts)


def html_report(cal: Calibration, robot_poses: Optional[Any] = None, camera_poses: Optional[Any] = None,
                title: str = "Hand-eye calibration", source: str = "", images: Optional[Sequence[Any]] = None,
                notes: Sequence[str] = (), stream: Any = None) -> str:
    """The report as one HTML document (the plots of poses need the poses). `images`: the
    handeye.vision.chain_reprojection of image data, for the board reprojection plots; `notes`:
    lines of text about the input (e.g. rejected images); `stream`: a handeye.Calibrator whose
    run to plot (its drift statistic per pose and its checks)."""
    rec = transform_record(cal)
    t, q, rpy = rec["translation_m"], rec["quaternion_xyzw"], rec["rpy_deg"]
    rows = [
        ("X", f"{X_NAMES.get(cal.setup or '', 'X')} ({cal.setup or 'A X = X B'}), method {html.escape(cal.method)}"),
        ("translation (mm)", " ".join(f"{1e3 * v:+.3f}" for v in t)),
        ("quaternion (x, y, z, w)", " ".join(f"{v:+.8f}" for v in q)),
        ("roll, pitch, yaw (deg)", " ".join(f"{v:+.4f}" for v in rpy)),
        ("poses / motions", f"{cal.n_poses} / {cal.n_motions}"),
    ]
    if cal.sigma_rotation_deg is not None:
        rows.append(("1 sigma rotation (deg)", " ".join(f"{v:.4f}" for v in cal.sigma_rotation_deg)))
        rows.append(("1 sigma translation (mm)", " ".join(f"{v:.3f}" for v in cal.sigma_translation_mm)))
    if cal.scale is not None:
        sigma = f" +- {cal.scale_sigma:.6f} (1 sigma)" if getattr(cal, "scale_sigma", None) is not None else ""
        rows.append(("camera scale (metric = scale x given)", f"{cal.scale:.6f}{sigma}"))
    r = cal.residuals
    rows.append(("A X = X B residuals", f"rotation rms {r.rotation_deg_rms:.4f} deg, translation rms "
                                         f"{r.translation_mm_rms:.3f} mm"))
    matrix = "<pre>" + "\n".join("  ".join(f"{v:+.6f}" for v in row) for row in cal.X) + "</pre>"
    findings = "".join(f'<li class="{f["severity"]}"><b>{f["severity"]}</b>: {html.escape(f["message"])}</li>'
                       for f in cal.diagnostics.findings) or "<li>none</li>"
    plots = []
    if robot_poses is not None and camera_poses is not None:
        res = pose_residuals(cal, robot_poses, camera_poses)
        flagged = ~cal.pose_inliers if cal.pose_inliers is not None else np.zeros(len(res), dtype=bool)
        plots += [_bars(res[:, 0], flagged, "rotation residual per pose (deg)", "deg"),
                  _bars(res[:, 1], flagged, "translation residual per pose (mm)", "mm"),
                  _axes_plot(_motion_axes(np.asarray(camera_poses, dtype=float)))]
    if cal.trace is not None and len(cal.trace) > 1:
        plots.append(_convergence(np.asarray(cal.trace)))
    style = ("body{font-family:sans-serif;max-width:720px;margin:2em auto}th{text-align:left;padding-right:1em}"
             "li.warning{color:#a04000}svg{display:block;margin:1em 0}")
    return (
        f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>"
        f"<p>handeye {__version__}{' &mdash; ' + html.escape(source) if source else ''}</p>"
        f"{_table(rows)}<h2>X (4x4, metres)</h2>{matrix}<h2>Diagnostics</h2><ul>{findings}</ul>"
        + ("<h2>Input</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>" if notes else "")
        + ("<h2>Plots</h2>" + "".join(plots) if plots else "")
        + (_rig_section(cal, robot_poses, camera_poses) if robot_poses is not None and camera_poses is not None
           and cal.setup is not None else "")
        + (_stream_section(stream) if stream is not None else "")
        + _image_section(images or [])
        + "</body></html>\n"
    )


def write_report(path: Union[str, Path], cal: Calibration, robot_poses: Optional[Any] = None,
                 camera_poses: Optional[Any] = None, **kwargs: Any) -> None:
    """Writes html_report(...) to path atomically."""
    write_atomic(path, html_report(cal, robot_poses, camera_poses, **kwargs))
