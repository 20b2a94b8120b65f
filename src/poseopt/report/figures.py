"""The paper's figures, drawn from results (PNG and SVG).

Fig. 3: the robot at several instants along the path, one panel per method.
Fig. 4: the joint states over time and the gravitational load w(q) = g'g (eq. 4.13).
Fig. 6 / 9: TCP and flange paths of C / D (D with markers equidistant in time).
Fig. 7: tracking error between the collocation points.  Fig. 8: joint states and E(t), B and C.
Fig. 10: D's timing law against the reference.  Fig. 11 / 12: E(t) / its mechanical part, all methods.
path_feed: the path, its blends and the feed along it (``path_figure.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from poseopt.methods.registry import METHODS
from poseopt.report.figures_3d import fig3_poses_3d, in_plane, plane_labels
from poseopt.report.files import atomic_file
from poseopt.report.path_figure import fig_path_feed

if TYPE_CHECKING:
    from poseopt.api import Result

LABELS = {name: spec.label for name, spec in METHODS.items()}  # the paper's letters and names
COLORS = {
    "ik": "tab:blue",
    "energy-ik": "tab:orange",
    "mppo": "tab:green",
    "mppo-3joint": "tab:olive",
    "smppo": "tab:red",
}
MAX_PLOT_POINTS = 4000


def save(fig: Figure, folder: Path, name: str) -> list[Path]:
    """Write ``name``.png and ``name``.svg, each atomically (:func:`~poseopt.report.files.atomic_file`)."""
    written = []
    for ext in ("png", "svg"):
        target = folder / f"{name}.{ext}"
        with atomic_file(target) as tmp, rc_context({"svg.hashsalt": "poseopt"}):  # fixed SVG ids, no date:
            # the same result, the same file
            fig.savefig(tmp, format=ext, dpi=150, metadata={"Date": None} if ext == "svg" else None)
        written.append(target)
    return written


def _thin(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, MAX_PLOT_POINTS)).round().astype(int))


def gravitational_load(result: Result) -> np.ndarray:
    """w(q) = g(q)'g(q) at every sample, eq. (4.13) [N^2]."""
    q = result.trajectory.q
    g = np.asarray(result.robot.gravity.map(len(q))(q.T))
    return np.sum(g**2, axis=0)


def fig3_poses(results: Sequence[Result], instants: int = 9) -> Figure:
    """The robot drawn at ``instants`` equally spaced times, one panel per method (paper Fig. 3)."""
    fig = Figure(figsize=(7.0, 3.4 * len(results)), layout="constrained")
    axes = fig.subplots(len(results), 1, squeeze=False)[:, 0]
    for ax, result in zip(axes, results):
        tr, robot = result.trajectory, result.robot
        idx = np.linspace(0, len(tr.t) - 1, instants).round().astype(int)
        pts = robot.points(tr.q[idx])
        names = list(robot.key_point_names)
        first = robot.joints[0]
        if first.kind == "prismatic":  # the rail's stroke
            stroke = robot.points(np.array([np.r_[first.lower, tr.q[0, 1:]], np.r_[first.upper, tr.q[0, 1:]]]))
            k = names.index(f"{first.name}_end")
            ax.plot(stroke[:, k, 0], stroke[:, k, 1], color="0.3", lw=3, solid_capstyle="butt", label="rail")
        ax.plot(*result.evaluation.p_ref[_thin(len(tr.t))].T, color="0.6", lw=0.8, label="reference path")
        chain = [i for i, n in enumerate(names) if n not in ("base", first.name)]
        cmap = colormaps["viridis"]
        for j, p in enumerate(pts):
            c = cmap(j / max(1, len(idx) - 1))
            ax.plot(p[chain, 0], p[chain, 1], "-o", color=c, lw=1.6, ms=2.5)
            if first.kind == "prismatic":
                cart = p[names.index(f"{first.name}_end")]
                ax.add_patch(Rectangle((cart[0] - 0.15, cart[1] - 0.08), 0.3, 0.16, color=c, alpha=0.5))
        ax.set_aspect("equal")
        ax.set_title(
            f"{LABELS.get(result.method, result.method)}: robot at {instants} instants "
            f"(dark: t = 0, light: t = {tr.t[-1]:.0f} s)",
            fontsize=9,
        )
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(loc="upper right", fontsize=7)
    return fig


def fig4_states(results: Sequence[Result]) -> Figure:
    """Joint states over time and the gravitational load w(q), per method (paper Fig. 4)."""
    names = results[0].robot.names
    fig = Figure(figsize=(7.0, 1.7 * (len(names) + 1)), layout="constrained")
    axes = fig.subplots(len(names) + 1, 1, sharex=True)
    for result in results:
        tr = result.trajectory
        k = _thin(len(tr.t))
        style = {"color": COLORS.get(result.method), "label": LABELS.get(result.method, result.method), "lw": 1.2}
        for ax, j in zip(axes, range(len(names))):
            ax.plot(tr.t[k], tr.q[k, j], **style)
        w = gravitational_load(result)
        axes[-1].plot(tr.t[k], w[k], **style)
    for ax, joint in zip(axes, results[0].robot.joints):
        ax.set_ylabel(f"{joint.name} [{'m' if joint.kind == 'prismatic' else 'rad'}]")
        ax.grid(alpha=0.3)
    axes[-1].set_ylabel("w = g'g [N²]")
    axes[-1].set_yscale("log")
    axes[-1].grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title("Joint states and gravitational load w(q)", fontsize=9)
    return fig


def _dense(result: Result, per_interval: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, s) on the dense grid of the trajectory (interval polynomials where it has them)."""
    t = result.trajectory.dense_times(per_interval)
    q, s = result.trajectory.sample(t)
    return t, q, s


def fig6_paths(result: Result, zoom: float = 0.12, marker_every: float | None = None) -> Figure:
    """TCP and flange paths (paper Fig. 6/9): the arm rounds corners, the hexapod follows them.

    ``marker_every`` [s]: markers on the TCP path equidistant in time (Fig. 9: close markers are
    a slow feed).
    """
    fig = Figure(figsize=(9.0, 4.2), layout="constrained")
    ax_all, ax_zoom = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    _, q, _ = _dense(result)
    path = result.scenario.path
    tcp = in_plane(path, result.robot.tcp(q))
    names = result.robot.key_point_names
    flange = in_plane(path, result.robot.point("flange", q)) if "flange" in names else tcp
    ref = in_plane(path, result.evaluation.p_ref)
    corner = in_plane(path, _sharpest_corner(result)[None, :])[0]
    x_label, y_label = plane_labels(path)
    tcp_label = "TCP (hexapod)" if result.scenario.additional_joints else "TCP"
    for ax in (ax_all, ax_zoom):
        ax.plot(ref[:, 0], ref[:, 1], color="0.6", lw=2.5, label="reference path")
        ax.plot(flange[:, 0], flange[:, 1], color="tab:orange", lw=1.0, label="flange (arm)")
        ax.plot(tcp[:, 0], tcp[:, 1], color="tab:blue", lw=0.8, ls="--", label=tcp_label)
        if marker_every:
            t_marks = np.arange(0.0, result.trajectory.t[-1], marker_every)
            marks = in_plane(path, result.robot.tcp(result.trajectory.sample(t_marks)[0]))
            ax.plot(marks[:, 0], marks[:, 1], "o", color="tab:red", ms=2.0, label=f"TCP every {marker_every:g} s")
        ax.set_aspect("equal")
        ax.set_xlabel(x_label)
    ax_all.set_ylabel(y_label)
    ax_all.set_title(f"{LABELS.get(result.method, result.method)}: TCP and flange paths", fontsize=9)
    ax_zoom.set_xlim(corner[0] - zoom, corner[0] + zoom)
    ax_zoom.set_ylim(corner[1] - zoom, corner[1] + zoom)
    ax_zoom.set_title(f"around the corner at ({corner[0]:.2f}, {corner[1]:.2f}) m", fontsize=9)
    ax_all.legend(fontsize=7, loc="upper left")
    return fig


def _sharpest_corner(result: Result) -> np.ndarray:
    path = result.scenario.path
    s = np.linspace(0.0, path.length, 20_000)
    return path.position(s[np.argmax(np.linalg.norm(path.curvature_vector(s), axis=1))])


def fig7_errors(results: Sequence[Result]) -> Figure:
    """Tracking error e(t) on the dense grid, with its RMSE, per result (paper Fig. 7)."""
    fig = Figure(figsize=(8.0, 3.6), layout="constrained")
    ax = fig.subplots()
    for result in results:
        ev, info = result.evaluation, result.trajectory.info
        label = (
            f"{LABELS.get(result.method, result.method)}, {info.get('formulation', '')}, "
            f"h = {1e3 * info.get('h_s', 0):.2f} ms: RMSE {ev.rmse_dense_m:.2e} m, max {ev.max_error_dense_m:.2e} m"
        )
        h = info.get("h_s")
        if h:  # the error is ~0 at the collocation points: draw its largest value in each interval
            k = np.floor(ev.t_dense / h + 1e-9).astype(int)
            top = np.zeros(k.max() + 1)
            np.maximum.at(top, k, ev.error_dense)
            ax.step(np.arange(len(top)) * h, np.maximum(top, 1e-16), where="post", lw=0.8, label=label)
        else:
            ax.plot(ev.t_dense, np.maximum(ev.error_dense, 1e-16), lw=0.6, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max e(t) = |p(s(t)) - h(q(t))| [m]")
    ax.set_title("Tracking error between the collocation points (largest of 10 samples per interval)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3, which="both")
    return fig


def fig8_states_energy(results: Sequence[Result]) -> Figure:
    """Joint states over time and the cumulative energy E(t), per result (paper Fig. 8)."""
    names: list[str] = []
    for result in results:
        names += [n for n in result.robot.names if n not in names]
    joint_kind = {j.name: j.kind for r in results for j in r.robot.joints}
    fig = Figure(figsize=(7.0, 1.5 * (len(names) + 1)), layout="constrained")
    axes = fig.subplots(len(names) + 1, 1, sharex=True)
    for result in results:
        tr = result.trajectory
        k = _thin(len(tr.t))
        style = {"color": COLORS.get(result.method), "lw": 1.1, "label": LABELS.get(result.method, result.method)}
        for j, name in enumerate(result.robot.names):
            axes[names.index(name)].plot(tr.t[k], tr.q[k, j], **style)
        energy = result.evaluation.cumulative_energy(tr.quadrature_weights())
        axes[-1].plot(tr.t[k], energy[k], **style)
    for ax, name in zip(axes, names):
        ax.set_ylabel(f"{name} [{'m' if joint_kind[name] == 'prismatic' else 'rad'}]")
        ax.grid(alpha=0.3)
    axes[-1].set_ylabel("E(t) [J]")
    axes[-1].set_xlabel("t [s]")
    axes[-1].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Joint states and cumulative energy E(t)", fontsize=9)
    return fig


def fig10_timing_law(results: Sequence[Result]) -> Figure:
    """The timing law s(t) and the feed ds/dt of each result against the reference (paper Fig. 10)."""
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax_s, ax_v = fig.subplots(2, 1, sharex=True)
    timing = results[0].scenario.timing
    t_ref = np.linspace(0.0, timing.duration, 2000)
    s_ref, sd_ref, _ = timing.evaluate(t_ref)
    ax_s.plot(t_ref, s_ref, color="0.5", lw=2.0, label=f"reference s_ref(t), {timing.duration:g} s")
    ax_v.plot(t_ref, sd_ref, color="0.5", lw=2.0)
    for result in results:
        tr = result.trajectory
        k = _thin(len(tr.t))
        end = tr.info.get("path_end_s")
        label = LABELS.get(result.method, result.method) + (f", path done at {end:.2f} s" if end else "")
        ax_s.plot(tr.t[k], tr.s[k], color=COLORS.get(result.method), lw=1.2, label=label)
        ax_v.plot(tr.t[k], tr.sd[k], color=COLORS.get(result.method), lw=1.0)
        if "feed_limits_m_s" in tr.info:
            ax_v.axhline(tr.info["feed_limits_m_s"][1], color=COLORS.get(result.method), ls=":", lw=0.8)
    ax_s.set_ylabel("s [m]")
    ax_v.set_ylabel("feed ds/dt [m/s]")
    ax_v.set_xlabel("t [s]")
    for ax in (ax_s, ax_v):
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=8)
    ax_s.set_title("Timing law: optimised against the reference", fontsize=9)
    return fig


def fig11_energy(results: Sequence[Result], part: str = "P_w") -> Figure:
    """E(t) of every method (paper Fig. 11); ``part="P_mech"``: its mechanical part only (Fig. 12)."""
    fig = Figure(figsize=(7.0, 3.6), layout="constrained")
    ax = fig.subplots()
    for result in results:
        tr = result.trajectory
        k = _thin(len(tr.t))
        energy = result.evaluation.cumulative_energy(tr.quadrature_weights(), part)
        ax.plot(
            tr.t[k],
            energy[k],
            color=COLORS.get(result.method),
            lw=1.2,
            label=f"{LABELS.get(result.method, result.method)}: {energy[-1]:.0f} J",
        )
    what = "E(t) = integral of P_w" if part == "P_w" else "mechanical part, integral of P_mech = tau' qd"
    ax.set_title(f"Energy {what}", fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[J]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def figure_plan(results: Sequence[Result]) -> dict[str, Callable[[], Figure]]:
    """The figures the given results allow, by file stem, each as the function that draws it:
    the path and its feed (always), Fig. 3/4 (IK methods), Fig. 6/7 (MPPO), Fig. 8 (B and C),
    Fig. 9/10 (sMPPO), Fig. 11/12 (more than one method)."""
    plan: dict[str, Callable[[], Figure]] = {}
    if results:
        plan["path_feed"] = lambda: fig_path_feed(results)
    ik = [r for r in results if r.method in ("ik", "energy-ik")]
    if ik:
        spatial = results[0].scenario.spatial
        plan["fig3_poses"] = (lambda: fig3_poses_3d(ik)) if spatial else (lambda: fig3_poses(ik))
        plan["fig4_states"] = lambda: fig4_states(ik)
    scaled = [r for r in results if r.method == "smppo"]
    if scaled:
        plan["fig9_paths_smppo"] = lambda: fig6_paths(scaled[0], marker_every=0.25)
        plan["fig10_timing_law"] = lambda: fig10_timing_law(scaled)
    if len(results) > 1 or scaled:
        plan["fig11_energy"] = lambda: fig11_energy(results)
        plan["fig12_energy_mech"] = lambda: fig11_energy(results, "P_mech")
    mppo = [r for r in results if r.method.startswith("mppo")]
    full = [r for r in mppo if r.method == "mppo"] or mppo
    if full:
        plan["fig6_paths"] = lambda: fig6_paths(full[0])
    if mppo or scaled:
        plan["fig7_errors"] = lambda: fig7_errors(mppo + scaled)
    b_and_c = [r for r in results if r.method in ("energy-ik", "mppo")] or mppo
    if mppo and b_and_c:
        plan["fig8_states_energy"] = lambda: fig8_states_energy(b_and_c)
    return plan


def write_figures(results: Sequence[Result], folder: Path, missing_only: bool = False) -> list[Path]:
    """Every figure of :func:`figure_plan` as PNG and SVG in ``folder``; with ``missing_only``
    only those of which a file is missing (a reused result's figures are already there)."""
    written = []
    for name, draw in figure_plan(results).items():
        if missing_only and all((folder / f"{name}.{ext}").exists() for ext in ("png", "svg")):
            continue
        written += save(draw(), folder, name)
    return written
