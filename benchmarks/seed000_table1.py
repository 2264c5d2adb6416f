"""Seed 000 (Zhang, Zhang, Yang 2017) Table 1 and Figs. 3-4, reproduced: the two-step iteration
(handeye method "zhang") against the SQP baseline on the paper's Monte-Carlo simulation.

    python benchmarks/seed000_table1.py [--trials 500] [--quick] [--write-docs]

The paper's protocol ("Simulation study") and what had to be assumed (A = stated, * = assumed):
  A  X is the printed 3x4 matrix; * projected to the nearest rotation (it is not orthonormal to
     4 decimals; the printed matrix is the transpose of Rz(-0.7309) Ry(0.0513) Rx(-2.0804), a
     passive direction-cosine reading of the stated angles, not the active ZYX matrix).
  A  5 motion pairs per trial "within a space of 0.25 m x 0.25 m x 0.25 m";
     * t_A uniform in [-0.125, 0.125]^3 m; * R_A about a uniform random axis by an angle uniform in
     [0, 90] deg (the paper gives no rotation range; with rotations up to 180 deg SQP from the
     identity often stops in a local minimum, which the paper never reports: see the sensitivity
     table); B_i = X^-1 A_i X (AX = XB, eq. 1), computed before the noise.
  A  rotation noise dR = I + [dv x] on the left of R_A and, independently, of R_B, |dv| < 0.035;
     * dv has a uniform direction and a magnitude uniform in [0, 0.035); * dR R is projected to the
     nearest rotation (a rotation by atan|dv| about dv) so that every method gets the same valid
     poses (handeye would project it anyway).
  A  translation noise of standard deviation 0.002 m on t_A and t_B; * per component, Gaussian.
  A  500 trials; the error is ||X - X_hat||, Frobenius (the norm the paper defines after eq. 9) of
     the 4x4 difference; the cost is eq. (8), sum_i ||A_i X - X B_i||_F (Fig. 4b).
  *  both iterations start from the identity (the paper: "any initial value" for its method; it
     does not state the SQP start). Iteration 0 is the start; a method that stopped before
     iteration n counts with its final estimate at n. SQP iterates are reported as they are
     (not projected onto SE(3)), as the optimiser holds them.
  *  SQP = benchmarks/sqp_baseline.py (scipy SLSQP, analytic gradients) on eq. (8), in two
     parametrisations: R_X and t_X with (6)-(7) as the paper states them, and the dual quaternion.
OpenCV's calibrateHandEye takes absolute poses: it gets the 5 noisy motions chained into 6 poses
(base_T_flange[k+1] = base_T_flange[k] A_k, camera_T_target[k+1] = B_k^-1 camera_T_target[k]) and
forms all 15 pairs of them, so it sees the same data but 10 more (composite) motions.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import handeye
import numpy as np
from handeye.progress import progress
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, replace_section  # noqa: E402
from sqp_baseline import cost, solve_sqp  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"

PAPER_X = np.array([[0.7436, -0.6667, -0.0513, 0.7822], [-0.3590, -0.3333, -0.8718, 0.1513],
                    [0.5641, 0.6667, -0.4872, -0.4811], [0.0, 0.0, 0.0, 1.0]])
PAPER_EULER = (-0.7309, 0.0513, -2.0804)  # roll, pitch, yaw (rad) as printed
N_MOTIONS, CUBE, ROT_NOISE, TRANS_NOISE = 5, 0.25, 0.035, 0.002
# Seed 000 Table 1, ||X - X_hat|| mean and STD over 500 simulations: iteration -> (ours, optimization).
PAPER_TABLE1 = {2: ((2.2330, 9.1455), (5.5626, 0.6195)), 5: ((0.0003, 0.0004), (1.9939, 0.6316)),
                10: ((0.0002, 0.0001), (1.0979, 0.5014)), 20: ((0.0002, 0.0001), (0.0550, 0.0358)),
                40: ((0.0002, 0.0001), (0.0004, 0.0002)), 50: ((0.0002, 0.0001), (0.0002, 0.0001))}
LAST = 50  # the last iteration the paper reports
SETTLED = 1e-4  # "converged": within the paper's 4 printed decimals of the method's own final X
ITERATIVE = {"zhang": "handeye zhang", "sqp_matrix": "SQP, R and t (5)-(7)", "sqp_dq": "SQP, dual quaternion"}
REFERENCE = {"daniilidis": "handeye daniilidis", "cv_daniilidis": "OpenCV DANIILIDIS", "cv_tsai": "OpenCV TSAI"}


def nearest_rotation(r: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(r)
    return u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt


X_TRUE = PAPER_X.copy()
X_TRUE[:3, :3] = nearest_rotation(PAPER_X[:3, :3])


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def motions(rng, max_rotation_deg: float = 90.0, noise: float = 1.0):
    """The paper's 5 noisy motion pairs (A_i, B_i), noise scaled by `noise`."""
    a = np.tile(np.eye(4), (N_MOTIONS, 1, 1))
    for m in a:
        m[:3, :3] = Rotation.from_rotvec(unit(rng) * np.radians(rng.uniform(0, max_rotation_deg))).as_matrix()
        m[:3, 3] = rng.uniform(-CUBE / 2, CUBE / 2, 3)
    b = np.linalg.inv(X_TRUE) @ a @ X_TRUE  # B_i = X^-1 A_i X (eq. 1)
    for m in (*a, *b):
        dv = unit(rng) * rng.uniform(0, ROT_NOISE) * noise
        m[:3, :3] = nearest_rotation((np.eye(3) + skew(dv)) @ m[:3, :3])  # dR_i = [dv_i x] + I, R <- dR R
        m[:3, 3] += rng.normal(0, TRANS_NOISE * noise, 3)
    return a, b


def chain(a: np.ndarray, b: np.ndarray):
    """6 absolute poses whose consecutive motions are exactly (A_k, B_k), for OpenCV."""
    robot, camera = [np.eye(4)], [np.eye(4)]
    for ak, bk in zip(a, b):
        robot.append(robot[-1] @ ak)  # A_k = inv(F_k) F_k+1
        camera.append(np.linalg.inv(bk) @ camera[-1])  # B_k = C_k inv(C_k+1)
    return robot, camera


def run_opencv(a, b, method) -> np.ndarray:
    robot, camera = chain(a, b)
    r, t = cv2.calibrateHandEye([p[:3, :3] for p in robot], [p[:3, 3:] for p in robot],
                                [p[:3, :3] for p in camera], [p[:3, 3:] for p in camera], method=method)
    x = np.eye(4)
    x[:3, :3], x[:3, 3] = r, t.ravel()
    return x


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def run_methods(a, b, iterative_only: bool = False) -> dict:
    """Per method: final X, seconds, and for the iterative ones the iterates (start included)
    and the solver's own iteration count. A failing method maps to None."""
    out = {}
    try:
        cal, sec = timed(lambda: handeye.solve_axxb(a, b, method="zhang", x0=np.eye(4), keep_trace=True,
                                                     max_iterations=1000))
        out["zhang"] = {"x": cal.X, "seconds": sec, "iterates": np.concatenate([np.eye(4)[None], cal.trace]),
                        "own": cal.iterations}
    except handeye.HandEyeError:
        out["zhang"] = None
    for key, par in (("sqp_matrix", "matrix"), ("sqp_dq", "dual_quaternion")):
        res = solve_sqp(a, b, parametrisation=par)
        out[key] = {"x": res.x, "seconds": res.seconds, "own": res.iterations,
                    "iterates": np.concatenate([np.eye(4)[None], res.trace_x, res.x[None]])}
    if iterative_only:
        return out
    for key, fn in (("daniilidis", lambda: handeye.solve_axxb(a, b, method="daniilidis").X),
                    ("cv_daniilidis", lambda: run_opencv(a, b, cv2.CALIB_HAND_EYE_DANIILIDIS)),
                    ("cv_tsai", lambda: run_opencv(a, b, cv2.CALIB_HAND_EYE_TSAI))):
        try:
            x, sec = timed(fn)
            out[key] = {"x": x, "seconds": sec} if np.all(np.isfinite(x)) else None
        except (handeye.HandEyeError, cv2.error):
            out[key] = None
    return out


def settled_at(iterates: np.ndarray) -> int:
    """The first iteration from which every iterate is within SETTLED of the final one."""
    far = np.nonzero(np.linalg.norm(iterates - iterates[-1], axis=(1, 2)) > SETTLED)[0]
    return int(far[-1] + 1) if len(far) else 0


def held(iterates: np.ndarray, length: int) -> np.ndarray:
    """The first `length` iterates, the last one repeated after the method stopped."""
    return np.concatenate([iterates[:length], np.repeat(iterates[-1:], max(0, length - len(iterates)), axis=0)])


def simulate(trials: int, seed: int, label: str, max_rotation_deg: float = 90.0, noise: float = 1.0,
             iterative_only: bool = False) -> dict:
    """Run every method on `trials` seeded trials; per-method arrays (NaN where a method failed)."""
    rec: dict = {k: {"err": [], "cost": [], "final": [], "deg_mm": [], "seconds": [], "own": [], "settled": [],
                     "vs_zhang": [], "first": None} for k in (*ITERATIVE, *REFERENCE)}
    rec["cost_true"], rec["local_min"] = [], {k: [] for k in ("sqp_matrix", "sqp_dq")}
    for trial in progress(range(trials), label=f"seed000_table1: {label}"):
        rng = np.random.default_rng([seed, trial])
        a, b = motions(rng, max_rotation_deg, noise)
        rec["cost_true"].append(cost(a, b, X_TRUE))
        results = run_methods(a, b, iterative_only)
        for key, res in results.items():
            r = rec[key]
            if res is None:
                r["final"].append(np.nan)
                r["deg_mm"].append((np.nan, np.nan))
                r["seconds"].append(np.nan)
                continue
            r["final"].append(np.linalg.norm(res["x"] - X_TRUE))
            r["deg_mm"].append(handeye.transform_difference(res["x"], X_TRUE))
            r["seconds"].append(res["seconds"])
            if "iterates" in res:
                its = held(res["iterates"], LAST + 1)
                r["err"].append(np.linalg.norm(its - X_TRUE, axis=(1, 2)))
                r["cost"].append([cost(a, b, x) for x in its])
                r["own"].append(res["own"])
                r["settled"].append(settled_at(res["iterates"]))
                r["first"] = its if r["first"] is None else r["first"]
        # SQP is at a local minimum when a feasible point (the two-step answer) has lower eq. (8).
        zx = results["zhang"]["x"] if results["zhang"] is not None else None
        for key in rec["local_min"]:
            x = results[key]["x"]
            rec["local_min"][key].append(zx is not None and cost(a, b, x) > cost(a, b, zx) * 1.01 + 1e-9)
            rec[key]["vs_zhang"].append(np.nan if zx is None else np.linalg.norm(x - zx))
    for key in (*ITERATIVE, *REFERENCE):
        rec[key] = {k: (np.array(v, dtype=float) if k != "first" else v) for k, v in rec[key].items()}
    rec["local_min"] = {k: np.array(v, dtype=bool) for k, v in rec["local_min"].items()}
    rec["trials"] = trials
    return rec


def check_exact() -> None:
    """Every method must recover X from noise-free motions before anything is measured."""
    a, b = motions(np.random.default_rng(0), noise=0.0)
    for key, res in run_methods(a, b).items():
        err = np.inf if res is None else np.linalg.norm(res["x"] - X_TRUE)
        if err > 1e-6:
            sys.exit(f"seed000_table1: {key} misses X by {err:.2e} on noise-free motions; not measuring")


def ms(values: np.ndarray, digits: int = 4, median: bool = False) -> str:
    """mean ± std over the finite values (the paper's form), optionally with the median."""
    v = values[np.isfinite(values)]
    if not len(v):
        return "—"
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}" + (f" (median {np.median(v):.{digits}f})" if median else "")


def ratio(values: np.ndarray, paper: float) -> str:
    """Measured mean (and median) over the paper's mean."""
    return f"{values.mean() / paper:.3g} ({np.median(values) / paper:.3g})"


def duration(s: float) -> str:
    return f"{s * 1e6:.0f} µs" if s < 1e-3 else f"{s * 1e3:.1f} ms" if s < 1 else f"{s:.2f} s"


def table1(rec: dict) -> str:
    zh, mat, dq = (rec[k]["err"] for k in ITERATIVE)
    lines = [f"||X - X_hat|| (Frobenius, 4x4, metres and rotation entries) after n iterations, mean ± std (and "
             f"median) over the {rec['trials']} trials (handeye zhang: those where it converged); ratio = our mean "
             "(our median) / the paper's mean.", "",
             "| iteration | paper: two-step | handeye zhang | ratio | paper: optimization | "
             "SQP, R and t (5)-(7) | ratio | SQP, dual quaternion | ratio |",
             "|---:|---|---|---:|---|---|---:|---|---:|"]
    for n, ((po, pos), (pq, pqs)) in PAPER_TABLE1.items():
        lines.append(f"| {n} | {po:.4f} ± {pos:.4f} | {ms(zh[:, n], median=True)} | {ratio(zh[:, n], po)} | "
                     f"{pq:.4f} ± {pqs:.4f} | {ms(mat[:, n], median=True)} | {ratio(mat[:, n], pq)} | "
                     f"{ms(dq[:, n], median=True)} | {ratio(dq[:, n], pq)} |")
    return "\n".join(lines)


def cost_table(rec: dict) -> str:
    lines = ["Eq. (8) cost after n iterations, mean ± std (the paper plots it in Fig. 4b and gives no numbers; "
             f"at the true X it is {ms(np.array(rec['cost_true']))}).", "",
             "| iteration | " + " | ".join(ITERATIVE.values()) + " |", "|---:|---|---|---|"]
    for n in (0, 1, 2, 3, 5, 10, 20, 40, 50):
        lines.append(f"| {n} | " + " | ".join(ms(rec[k]["cost"][:, n]) for k in ITERATIVE) + " |")
    return "\n".join(lines)


def convergence_table(rec: dict) -> str:
    t = rec["trials"]
    med = {k: np.nanmedian(rec[k]["seconds"]) for k in ITERATIVE}
    rows = [
        ("iterations to settle (within 1e-4 of its own final X), median (mean)", "3 (text)", "more than 30 (text)",
         {k: f"{np.median(rec[k]['settled']):.0f} ({rec[k]['settled'].mean():.1f})" for k in ITERATIVE}),
        ("iterations by its own stopping rule, median (max)", "—", "—",
         {k: f"{np.median(rec[k]['own']):.0f} ({rec[k]['own'].max():.0f})" for k in ITERATIVE}),
        ("time per calibration, median", "< 0.1 s (text)", "about 2 s (text)",
         {k: duration(med[k]) for k in ITERATIVE}),
        ("time relative to the two-step method", "1", "> 20", {k: f"{med[k] / med['zhang']:.0f}" for k in ITERATIVE}),
        ("trials where it did not converge (ConvergenceError after 1000 iterations)", "—", "—",
         {k: f"{int(np.isnan(rec[k]['final']).sum())} / {t}" for k in ITERATIVE}),
        ("trials ending in a local minimum of eq. (8)", "—", "none reported",
         {"zhang": "—", **{k: f"{v.sum()} / {t}" for k, v in rec["local_min"].items()}}),
    ]
    lines = ["| | paper: two-step | paper: optimization | " + " | ".join(ITERATIVE.values()) + " |",
             "|---|---|---|---|---|---|"]
    for label, p_ours, p_opt, cells in rows:
        lines.append(f"| {label} | {p_ours} | {p_opt} | " + " | ".join(cells[k] for k in ITERATIVE) + " |")
    return "\n".join(lines)


def reference_table(rec: dict) -> str:
    lines = ["Final estimates of every method on the same trials (rotation error = geodesic angle, degrees; "
             "translation error in mm).", "",
             "| method | ||X - X_hat|| mean ± std | rotation median / p95 (deg) | translation median / p95 (mm) | "
             "time per call, median | failures |", "|---|---|---|---|---:|---:|"]
    for key, label in {**ITERATIVE, **REFERENCE}.items():
        r = rec[key]
        ok = np.isfinite(r["final"])
        d = r["deg_mm"][ok]
        pct = np.percentile(d, [50, 95], axis=0) if len(d) else np.full((2, 2), np.nan)
        lines.append(f"| {label} | {ms(r['final'])} | {pct[0, 0]:.3f} / {pct[1, 0]:.3f} | "
                     f"{pct[0, 1]:.2f} / {pct[1, 1]:.2f} | {duration(np.nanmedian(r['seconds']))} | "
                     f"{int((~ok).sum())} |")
    return "\n".join(lines)


def sensitivity_table(rows: list) -> str:
    lines = ["| setting | handeye zhang, final ||X - X_hat|| | zhang did not converge | SQP (5)-(7), final | "
             "SQP dual quaternion, final | SQP local minima (R,t / dq) |", "|---|---|---:|---|---|---:|"]
    for label, rec in rows:
        lm, t = rec["local_min"], rec["trials"]
        final = [ms(rec[k]["final"], 5, median=True) for k in ITERATIVE]
        lines.append(f"| {label} | {final[0]} | {int(np.isnan(rec['zhang']['final']).sum())} / {t} | {final[1]} | "
                     f"{final[2]} | {lm['sqp_matrix'].sum()} / {lm['sqp_dq'].sum()} of {t} |")
    return "\n".join(lines)


def verdict(measured: float, paper: float) -> str:
    """'agrees' within a factor 1.5 either way, with the ratio."""
    word = "agrees" if 1 / 1.5 <= measured / paper <= 1.5 else "disagrees"
    return f"{word}, {measured / paper:.2g}x"


def summary(rec: dict, sens: list) -> str:
    zh, mat, dq = (rec[k] for k in ITERATIVE)
    paper_final = PAPER_TABLE1[LAST][0][0]
    final = zh["err"][:, LAST].mean()
    # The SQP stands in for the noise scan: the two-step iteration often does not converge at low noise.
    noise_rows = [("the stated noise", rec)] + [(lbl, r) for lbl, r in sens if lbl.startswith("noise x")]
    closest = min(noise_rows, key=lambda lr: abs(np.log(np.median(lr[1]["sqp_matrix"]["final"]) / paper_final)))
    slow = [(lbl, int(np.isnan(r["zhang"]["final"]).sum()), r["trials"]) for lbl, r in noise_rows[1:]]
    same = mat["vs_zhang"][~rec["local_min"]["sqp_matrix"]]
    t_zh, t_mat = np.nanmedian(zh["seconds"]), np.nanmedian(mat["seconds"])
    wide = next((r for lbl, r in sens if "180" in lbl), None)
    lm = {k: int(v.sum()) for k, v in rec["local_min"].items()}
    med = {n: np.median(mat["err"][:, n]) for n in PAPER_TABLE1}
    wild = int((mat["err"][:, 20] > 1.0).sum())
    text = [
        f"*Final accuracy.* After {LAST} iterations handeye zhang is {final:.4f} from the true X (mean) against "
        f"the paper's {paper_final:.4f} ({verdict(final, paper_final)}). With the stated noise ({ROT_NOISE} rad, "
        f"{TRANS_NOISE} m) no method here gets near {paper_final}: the SQP ends at a median "
        f"{np.median(mat['final']):.4f}, handeye daniilidis at a mean {np.nanmean(rec['daniilidis']['final']):.4f}; "
        f"of the noise levels tried, {closest[0]} comes closest to the paper's figure (SQP median "
        f"{np.median(closest[1]['sqp_matrix']['final']):.5f}), so the paper's Table 1 looks like a run with far "
        "less noise than its text states.",
        "*Convergence at low noise (not in the paper).* handeye zhang did not converge within 1000 iterations in "
        + ", ".join(f"{n} of {t} trials at {lbl}" for lbl, n, t in slow)
        + f" (and in {int(np.isnan(zh['final']).sum())} of {rec['trials']} at the stated noise), while it needs "
        f"{np.median(next(r for lbl, r in sens if lbl == 'noise-free')['zhang']['own']):.0f} iterations (median) "
        "on noise-free motions. The change between iterates falls geometrically and then stalls at a rounding "
        "floor above the default tolerance (1e-10): with little noise H_r^+ (eq. 32) divides by a fourth "
        "singular value of the order of the noise squared, which amplifies rounding, where on exact data it "
        "drops that singular value.",
        f"*Same answer.* Where the SQP did not stop in a local minimum, its final X and the two-step one differ "
        f"by a median {np.nanmedian(same):.4f} (paper's norm), {np.nanmedian(same) / np.nanmedian(zh['final']):.0%} "
        f"of the median error to the truth: they minimise different costs (eq. 8 and eq. 36) and agree to within "
        f"the noise, as the paper's last row (0.0002 for both) says.",
        f"*Iterations.* The two-step iteration settles (within {SETTLED:g} of its final X) after a median "
        f"{np.median(zh['settled']):.0f} iterations against the paper's 3 "
        f"({verdict(np.median(zh['settled']), 3)}); at iteration 2 it is {zh['err'][:, 2].mean():.4f} ± "
        f"{zh['err'][:, 2].std():.4f} from the truth (paper 2.2330 ± 9.1455). SQP on (5)-(7) settles after "
        f"{np.median(mat['settled']):.0f} and SQP on the dual quaternion after {np.median(dq['settled']):.0f} "
        f"against the paper's \"more than 30\" ((5)-(7) {verdict(np.median(mat['settled']), 30)}). Our median "
        "for the (5)-(7) SQP against the paper's optimization mean: "
        + ", ".join(f"{med[n]:.4f} against {PAPER_TABLE1[n][1][0]:.4f} at iteration {n}" for n in PAPER_TABLE1)
        + "; within a factor 1.5 at iterations "
        + ", ".join(str(n) for n in PAPER_TABLE1 if 1 / 1.5 <= med[n] / PAPER_TABLE1[n][1][0] <= 1.5)
        + f". Our mean is far larger: SLSQP's raw iterates leave SE(3) far behind in some trials ({wild} of "
        f"{rec['trials']} are more than 1 from the truth at iteration 20), where the paper's spread stays small.",
        f"*Speed.* A calibration takes {duration(t_zh)} with handeye zhang (Rust, trace kept) and "
        f"{duration(t_mat)} with SLSQP on (5)-(7): {t_mat / t_zh:.0f}x, against the paper's more than 20x "
        f"(about 2 s against less than 0.1 s in its own implementation).",
        f"*Local minima.* SQP from the identity stopped in a local minimum of eq. (8) in {lm['sqp_matrix']} of "
        f"{rec['trials']} trials on (5)-(7) and {lm['sqp_dq']} on the dual quaternion; the paper reports none."
        + (f" With rotations up to 180 deg that becomes {int(wide['local_min']['sqp_matrix'].sum())} and "
           f"{int(wide['local_min']['sqp_dq'].sum())} of {wide['trials']}." if wide is not None else ""),
    ]
    return "\n\n".join(text)


def plots(rec: dict) -> list:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("seed000_table1: matplotlib not installed, no figures", file=sys.stderr)
        return []
    FIGURES.mkdir(parents=True, exist_ok=True)
    n = np.arange(LAST + 1)
    style = {"zhang": "-", "sqp_matrix": "--", "sqp_dq": ":"}
    # Fig. 3: one trial, the paper's angles (ZYX of R^T, named roll, pitch, yaw as printed) and t.
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for key, label in ITERATIVE.items():
        its = rec[key]["first"]
        ang = np.array([Rotation.from_matrix(nearest_rotation(x[:3, :3]).T).as_euler("ZYX") for x in its])
        for c, color in enumerate("rgb"):
            axes[0].plot(n, ang[:, c], style[key], color=color, label=f"{label}, {'rpy'[c]}")
            axes[1].plot(n, its[:, c, 3], style[key], color=color, label=f"{label}, t{'xyz'[c]}")
    for c, color in enumerate("rgb"):
        axes[0].axhline(PAPER_EULER[c], color=color, lw=0.5)
        axes[1].axhline(X_TRUE[c, 3], color=color, lw=0.5)
    # SQP's early iterates leave SE(3) far behind (raw, unprojected); the axes are clipped to the answer.
    axes[0].set(xlabel="iteration", ylabel="rad", ylim=(-np.pi, np.pi),
                title="(a) roll, pitch, yaw as the paper reads them, trial 0")
    axes[1].set(xlabel="iteration", ylabel="m", ylim=(-1.5, 1.5), title="(b) translation (axis clipped), trial 0")
    for ax in axes:
        ax.legend(fontsize=6, ncol=3)
    fig.tight_layout()
    fig.savefig(FIGURES / "seed000_fig3.png", dpi=120)
    plt.close(fig)
    # Fig. 4: mean error and mean cost over the trials, per iteration.
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for (key, label), color in zip(ITERATIVE.items(), ("C0", "C1", "C2")):
        for ax, what in zip(axes, ("err", "cost")):
            ax.semilogy(n, rec[key][what].mean(axis=0), style[key], color=color, label=f"{label}, mean")
            ax.semilogy(n, np.median(rec[key][what], axis=0), style[key], color=color, lw=0.7, alpha=0.6,
                        label=f"{label}, median")
    axes[1].axhline(np.mean(rec["cost_true"]), color="grey", lw=0.5, label="at the true X")
    axes[0].set(xlabel="iteration", ylabel="||X - X_hat||", title=f"(a) error to the true X, {rec['trials']} trials")
    axes[1].set(xlabel="iteration", ylabel="eq. (8)", title="(b) cost, eq. (8)")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIGURES / "seed000_fig4.png", dpi=120)
    plt.close(fig)
    return ["figures/seed000_fig3.png", "figures/seed000_fig4.png"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=500, help="trials (the paper: 500; a fifth per sensitivity row)")
    parser.add_argument("--quick", action="store_true", help="40 trials, 10 per sensitivity row")
    parser.add_argument("--seed", type=int, default=2017)
    parser.add_argument("--write-docs", action="store_true", help="write the section of docs/results.md")
    args = parser.parse_args()
    trials = 40 if args.quick else args.trials
    side = max(10, trials // 5)
    started = time.perf_counter()
    check_exact()
    rec = simulate(trials, args.seed, "paper's protocol")
    sens = [(f"paper's protocol ({trials} trials above)", rec)] + [
        (label, simulate(side, args.seed + 1 + k, label, iterative_only=True, **kw)) for k, (label, kw) in enumerate([
            ("rotations up to 180 deg", {"max_rotation_deg": 180.0}),
            ("noise x 0.1", {"noise": 0.1}), ("noise x 0.01", {"noise": 0.01}), ("noise-free", {"noise": 0.0})])]
    figures = plots(rec)
    info = machine()
    command = "python benchmarks/seed000_table1.py" + (" --quick" if args.quick else f" --trials {trials}")
    body = "\n\n".join([
        f"Measured {info['date']} on {info['cpu']} ({info['cores']} cores), Python {info['python']}, numpy "
        f"{info['numpy']}, OpenCV {info['opencv']}, handeye {info['handeye']}; `{command}` "
        f"(seed {args.seed}), {time.perf_counter() - started:.0f} s. Protocol and every assumption about the "
        "paper's setup: the docstring of `benchmarks/seed000_table1.py`. In short: the paper's X (projected "
        "to a rotation), 5 motions with translations in a 0.25 m cube and rotations up to 90 deg (assumed), "
        "noise I + [dv x] with |dv| < 0.035 and 2 mm on both A and B, both iterations started at the "
        "identity; SQP = scipy SLSQP on eq. (8) (`benchmarks/sqp_baseline.py`). The paper's numbers are "
        "typed from its Table 1 and text.",
        "**Table 1**: " + table1(rec),
        "**Convergence and time**:\n\n" + convergence_table(rec),
        "**Cost per iteration**: " + cost_table(rec),
        "**Reference methods**: " + reference_table(rec),
        f"**Sensitivity** ({side} trials per setting; the final error after each method stops):\n\n"
        + sensitivity_table(sens),
        "**Where the reproduction agrees and where it does not** (numbers from this run):\n\n" + summary(rec, sens),
    ] + ([" ".join(f"![{Path(f).stem}]({f})" for f in figures)] if figures else []))
    print(body)
    if args.write_docs:
        replace_section(ROOT / "docs" / "results.md", "<!-- seed000_table1:start -->", "<!-- seed000_table1:end -->",
                        body, "Seed 000 Table 1: the two-step iteration against SQP", create=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
