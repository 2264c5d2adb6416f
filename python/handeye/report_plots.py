"""Plots of the HTML report beyond the per-pose residuals (python/handeye/report.py): the rig seen
from three orthographic directions, plot axes with ticks and labels, and the drift statistic of a
live Calibrator run. Inline SVG only, no scripts."""

from __future__ import annotations

import html
import math
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

#: Axis colours of frame triads: x, y, z.
AXIS_COLOURS = ("#c0392b", "#27ae60", "#2e86c1")
PANELS = (("top: x right, y up", 0, 1), ("front: x right, z up", 0, 2), ("side: y right, z up", 1, 2))


def svg(body: List[str], width: int, height: int, label: str) -> str:
    """One SVG element with an accessible name."""
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} '
            f'{height}" font-family="sans-serif" font-size="11" role="img" aria-label="{html.escape(label)}">'
            + "".join(body) + "</svg>")


def nice_ticks(lo: float, hi: float, count: int = 4) -> List[float]:
    """About `count` round tick values covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(count, 1)
    step = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if raw <= m * step:
            step *= m
            break
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return ticks


def axes(x0: float, y0: float, w: float, h: float, xr: Tuple[float, float], yr: Tuple[float, float],
         xlabel: str, ylabel: str, xticks: Optional[Sequence[float]] = None,
         yticks: Optional[Sequence[float]] = None, fmt: str = "{:g}") -> List[str]:
    """A plot frame at (x0, y0) (top left) of size w x h showing data ranges xr, yr: the axis lines,
    ticks with values and the axis titles."""
    body = [f'<rect x="{x0:.1f}" y="{y0:.1f}" width="{w:.1f}" height="{h:.1f}" fill="none" stroke="#bbb"/>']
    def sx(v):
        return x0 + w * (v - xr[0]) / (xr[1] - xr[0] or 1)
    def sy(v):
        return y0 + h - h * (v - yr[0]) / (yr[1] - yr[0] or 1)
    for v in (xticks if xticks is not None else nice_ticks(*xr)):
        x = sx(v)
        if x0 - 0.5 <= x <= x0 + w + 0.5:
            body.append(f'<line x1="{x:.1f}" y1="{y0 + h:.1f}" x2="{x:.1f}" y2="{y0 + h + 4:.1f}" stroke="#555"/>'
                        f'<text x="{x:.1f}" y="{y0 + h + 15:.1f}" text-anchor="middle">{fmt.format(v)}</text>')
    for v in (yticks if yticks is not None else nice_ticks(*yr)):
        y = sy(v)
        if y0 - 0.5 <= y <= y0 + h + 0.5:
            body.append(f'<line x1="{x0 - 4:.1f}" y1="{y:.1f}" x2="{x0:.1f}" y2="{y:.1f}" stroke="#555"/>'
                        f'<text x="{x0 - 6:.1f}" y="{y + 4:.1f}" text-anchor="end">{fmt.format(v)}</text>')
    body.append(f'<text x="{x0 + w / 2:.1f}" y="{y0 + h + 30:.1f}" text-anchor="middle">{html.escape(xlabel)}</text>')
    body.append(f'<text transform="translate({x0 - 38:.1f},{y0 + h / 2:.1f}) rotate(-90)" text-anchor="middle">'
                f"{html.escape(ylabel)}</text>")
    return body


def _frames(setup: Optional[str], X: np.ndarray, Y: np.ndarray, robot: np.ndarray) -> dict:
    """The rig's frames in the base frame: flange poses, cameras, targets."""
    if setup == "eye_to_hand":
        cameras = X[None]
        targets = robot @ Y
    else:
        cameras = robot @ X
        targets = Y[None]
    return {"flange": robot, "camera": cameras, "target": targets}


def rig_view(setup: Optional[str], X: np.ndarray, Y: np.ndarray, robot_poses: np.ndarray,
             flagged: Optional[np.ndarray] = None, limit: int = 40) -> str:
    """The base frame, the flange poses, the camera(s), the target(s) and X, seen from above, the
    front and the side (orthographic, one scale for all three, metres in the base frame). X is
    drawn from the flange to the camera (eye-in-hand) or from the base to the camera (eye-to-hand)
    for the first pose; a flipped convention shows as a camera that does not look at the target."""
    robot = np.asarray(robot_poses, dtype=float)
    if len(robot) > limit:
        robot = robot[np.linspace(0, len(robot) - 1, limit).astype(int)]
    f = _frames(setup, np.asarray(X, float), np.asarray(Y, float), robot)
    points = np.concatenate([np.zeros((1, 3)), f["flange"][:, :3, 3], f["camera"][:, :3, 3], f["target"][:, :3, 3]])
    lo, hi = points.min(axis=0), points.max(axis=0)
    extent = float(np.max(hi - lo)) or 1.0
    lo, hi = lo - 0.12 * extent, hi + 0.12 * extent
    arm = 0.08 * extent
    panel, pad_l, pad_t = 200.0, 46.0, 42.0
    span = float(np.max(hi - lo))
    width, height = int(3 * (panel + pad_l) + 20), int(panel + pad_t + 90)
    body = [f'<text x="6" y="14">the rig in the base frame (m): base, flange poses ({len(robot)} shown), '
            f'{"camera" if setup == "eye_to_hand" else "cameras"}, {"targets" if setup == "eye_to_hand" else "target"}'
            " and X</text>"]
    for p, (title, a, b) in enumerate(PANELS):
        x0, y0 = 10 + pad_l + p * (panel + pad_l), pad_t
        # One scale for every panel: the largest span fills the square.
        ca, cb = (lo[a] + hi[a]) / 2, (lo[b] + hi[b]) / 2
        xr, yr = (ca - span / 2, ca + span / 2), (cb - span / 2, cb + span / 2)
        body += axes(x0, y0, panel, panel, xr, yr, "xyz"[a] + " (m)", "xyz"[b] + " (m)", fmt="{:.2g}")
        body.append(f'<text x="{x0 + panel / 2:.1f}" y="{y0 - 6:.1f}" text-anchor="middle">{title}</text>')
        def to(v, a=a, b=b, x0=x0, y0=y0, xr=xr, yr=yr):
            return (x0 + panel * (v[a] - xr[0]) / span, y0 + panel - panel * (v[b] - yr[0]) / span)
        def triad(m, length, width=1.5):
            o = to(m[:3, 3])
            out = []
            for k in range(3):
                e = to(m[:3, 3] + length * m[:3, k])
                out.append(f'<line x1="{o[0]:.1f}" y1="{o[1]:.1f}" x2="{e[0]:.1f}" y2="{e[1]:.1f}" '
                           f'stroke="{AXIS_COLOURS[k]}" stroke-width="{width}"/>')
            return out
        body += triad(np.eye(4), 1.5 * arm, 2.5)
        o = to(np.zeros(3))
        body.append(f'<text x="{o[0] + 4:.1f}" y="{o[1] + 12:.1f}">base</text>')
        for i, m in enumerate(f["flange"]):
            q = to(m[:3, 3])
            bad = flagged is not None and i < len(flagged) and bool(flagged[i])
            body.append(f'<circle cx="{q[0]:.1f}" cy="{q[1]:.1f}" r="2.2" fill="{"#c0392b" if bad else "#555"}">'
                        f"<title>flange pose {i}</title></circle>")
        for m in f["camera"]:
            q, e = to(m[:3, 3]), to(m[:3, 3] + 1.5 * arm * m[:3, 2])
            body.append(f'<rect x="{q[0] - 3:.1f}" y="{q[1] - 3:.1f}" width="6" height="6" fill="#8e44ad"/>'
                        f'<line x1="{q[0]:.1f}" y1="{q[1]:.1f}" x2="{e[0]:.1f}" y2="{e[1]:.1f}" stroke="#8e44ad" '
                        'stroke-width="1"/>')
        for m in f["target"]:
            q = to(m[:3, 3])
            body.append(f'<path d="M{q[0] - 4:.1f},{q[1]:.1f} L{q[0]:.1f},{q[1] - 4:.1f} L{q[0] + 4:.1f},{q[1]:.1f} '
                        f'L{q[0]:.1f},{q[1] + 4:.1f} Z" fill="#e67e22"/>')
        body += triad(f["target"][0], arm)
        body += triad(f["camera"][0], arm)
        start = to(f["flange"][0][:3, 3]) if setup != "eye_to_hand" else to(np.zeros(3))
        end = to(f["camera"][0][:3, 3])
        body.append(f'<line x1="{start[0]:.1f}" y1="{start[1]:.1f}" x2="{end[0]:.1f}" y2="{end[1]:.1f}" '
                    'stroke="#000" stroke-width="1.5" stroke-dasharray="4,2"/>'
                    f'<text x="{(start[0] + end[0]) / 2 + 4:.1f}" y="{(start[1] + end[1]) / 2 - 4:.1f}">X</text>')
    ly = pad_t + panel + 52
    legend = [("#555", "circle", "flange poses (red: left out)"), ("#8e44ad", "rect", "camera, optical axis"),
              ("#e67e22", "diamond", "target"), ("#000", "dash", "X")]
    x = 12.0
    for colour, shape, text in legend:
        if shape == "circle":
            body.append(f'<circle cx="{x + 4:.1f}" cy="{ly - 4:.1f}" r="3" fill="{colour}"/>')
        elif shape == "rect":
            body.append(f'<rect x="{x:.1f}" y="{ly - 8:.1f}" width="7" height="7" fill="{colour}"/>')
        elif shape == "diamond":
            body.append(f'<path d="M{x:.1f},{ly - 4:.1f} l4,-4 l4,4 l-4,4 Z" fill="{colour}"/>')
        else:
            body.append(f'<line x1="{x:.1f}" y1="{ly - 4:.1f}" x2="{x + 12:.1f}" y2="{ly - 4:.1f}" stroke="{colour}" '
                        'stroke-dasharray="4,2"/>')
        body.append(f'<text x="{x + 16:.1f}" y="{ly:.1f}">{html.escape(text)}</text>')
        x += 16 + 6.2 * len(text) + 14
    body.append(f'<text x="12" y="{ly + 18:.1f}">frame axes: <tspan fill="{AXIS_COLOURS[0]}">x</tspan> '
                f'<tspan fill="{AXIS_COLOURS[1]}">y</tspan> <tspan fill="{AXIS_COLOURS[2]}">z</tspan>; the base, the '
                "first camera and the target are drawn with their axes</text>")
    return svg(body, width, height, "the rig from three directions")


def drift_plot(history: Sequence[Any], checks: Sequence[Any] = (), restarts: Sequence[int] = ()) -> str:
    """The drift statistic of every pose a Calibrator took (against the estimate before it), its
    threshold, the poses flagged as outliers (red), drift checks (diamonds, filled when they said
    "moved") and restarts (dashed). Log scale: after a knock the statistic grows by orders of
    magnitude."""
    width, height, left, top, plot_w, plot_h = 680, 260, 58, 24, 600, 170
    pts = [(i, u.statistic, u.threshold, u.outlier) for i, u in enumerate(history) if u.statistic is not None]
    values = [p[1] for p in pts] + [p[2] for p in pts if p[2] is not None] + [c.statistic for c in checks]
    values = [v for v in values if v is not None and math.isfinite(v) and v > 0]
    body = [f'<text x="6" y="14">drift statistic per pose added (against the estimate before it), '
            f"{len(pts)} poses, {len(checks)} checks</text>"]
    if not values:
        body.append(f'<text x="{left}" y="{top + 40}">no statistic yet: the first poses build the estimate</text>')
        return svg(body, width, 80, "drift statistic")
    lo = math.floor(math.log10(max(min(values), 1e-3)))
    hi = math.ceil(math.log10(max(values)))
    hi = max(hi, lo + 1)
    n = max(len(history) - 1, 1)
    def sx(i):
        return left + plot_w * i / n
    def sy(v):
        return top + plot_h - plot_h * (math.log10(max(v, 10 ** lo)) - lo) / (hi - lo)
    body += axes(left, top, plot_w, plot_h, (0, n), (lo, hi), "update (pose added, in order)",
                 "statistic (log10)", yticks=list(range(lo, hi + 1)), fmt="{:g}")
    thr = [(sx(i), sy(t)) for i, _, t, _ in pts if t is not None and math.isfinite(t)]
    if thr:
        body.append('<polyline points="' + " ".join(f"{x:.1f},{y:.1f}" for x, y in thr)
                    + '" fill="none" stroke="#a04000" stroke-dasharray="5,3"/>')
    for i, v, _, bad in pts:
        colour = "#c0392b" if bad else "#2e86c1"
        body.append(f'<circle cx="{sx(i):.1f}" cy="{sy(v):.1f}" r="2.2" fill="{colour}"><title>pose {i}: '
                    f"{v:.3g}</title></circle>")
    for c in checks:
        x, y = sx(min(max(c.after - 0.5, 0), n)), sy(c.statistic)
        fill = "#c0392b" if c.moved else "none"
        body.append(f'<path d="M{x:.1f},{y - 5:.1f} l5,5 l-5,5 l-5,-5 Z" fill="{fill}" stroke="#c0392b">'
                    f"<title>check of {c.n_poses} poses: {c.statistic:.3g} (moved: {c.moved})</title></path>")
    for r in restarts:
        x = sx(min(max(r - 0.5, 0), n))
        body.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{top + plot_h}" stroke="#555" '
                    f'stroke-dasharray="2,3"/><text x="{x + 3:.1f}" y="{top + 10}" font-size="10">restart</text>')
    body.append(f'<text x="{left}" y="{height - 6}">blue: pose used; red: flagged as an outlier; dashed: threshold '
                "at the false-alarm rate; diamonds: checks (filled: moved)</text>")
    return svg(body, width, height, "drift statistic")
