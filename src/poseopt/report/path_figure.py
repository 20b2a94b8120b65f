"""The path figure: the programmed path, its blends and rapids, and the feed along it.

Top: the path in the plane -- the blended path the methods follow, the programmed corners it
cuts (dotted), blends in red, G0 moves dashed; a zoom on the sharpest blend.  Bottom: the feed
over the path length -- the program's F (steps), the timing law's limit from the curvature
(feed law), the timing law's planned feed, and D's feed where D is among the results.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from poseopt.path.contour import blend_spans
from poseopt.report.figures_3d import in_plane, plane_labels

if TYPE_CHECKING:
    from poseopt.api import Result


def fig_path_feed(results: Sequence[Result], rapid_feed: float | None = None) -> Figure:
    """The path with its blends and the feed along it (programmed vs planned)."""
    scenario = results[0].scenario
    path, layout, timing = scenario.path, scenario.path.layout, scenario.timing
    fig = Figure(figsize=(9.0, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 3, height_ratios=[1.5, 1.0])
    ax_path, ax_zoom, ax_feed = fig.add_subplot(grid[0, :2]), fig.add_subplot(grid[0, 2]), fig.add_subplot(grid[1, :])
    s = np.linspace(0.0, path.length, 20001)
    p = in_plane(path, path.position(s))  # (a 3-D tool path: in its workpiece frame, where the layout is)
    spans = blend_spans(layout) if layout is not None else []
    for ax in (ax_path, ax_zoom):
        ax.plot(p[:, 0], p[:, 1], color="0.2", lw=1.0, label="path followed")
        if layout is not None:
            for g in layout.segments:
                if g.origin.rapid:
                    q = g.evaluate(np.linspace(0, g.length, 50))[0]
                    ax.plot(q[:, 0], q[:, 1], color="tab:blue", lw=1.2, ls="--")
            for (a, b), info in zip(spans, layout.blends):
                q = in_plane(path, path.position(np.linspace(a, b, 60)))
                ax.plot(q[:, 0], q[:, 1], color="tab:red", lw=2.0)
                ax.plot(
                    [q[0, 0], info.corner[0], q[-1, 0]],
                    [q[0, 1], info.corner[1], q[-1, 1]],
                    color="0.5",
                    lw=0.8,
                    ls=":",
                )
        ax.set_aspect("equal")
        ax.set_xlabel(plane_labels(path)[0])
        ax.set_ylabel(plane_labels(path)[1])
    ax_path.plot(*p[0], "o", color="tab:green", label="start")
    ax_path.plot([], [], color="tab:red", lw=2.0, label="blends")
    ax_path.plot([], [], color="0.5", lw=0.8, ls=":", label="programmed corners")
    ax_path.plot([], [], color="tab:blue", lw=1.2, ls="--", label="G0 rapid")
    handles, labels = ax_path.get_legend_handles_labels()
    ax_zoom.legend(handles, labels, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.28), ncol=2)
    what = {"gcode": "program", "dxf": "drawing", "reference": "reference path", "waypoints": "waypoints"}
    kind = what.get(layout.kind, "path") if layout is not None else "path"
    ax_path.set_title(
        f"{kind}: {path.length:.3f} m, {len(spans)} corners blended within "
        f"{1e3 * (layout.tolerance if layout else 0):g} mm",
        fontsize=9,
    )
    kappa = np.linalg.norm(path.curvature_vector(s), axis=1)
    i = int(np.argmax(kappa))
    half = 0.01
    if spans:
        mid = [0.5 * (a + b) for a, b in spans]
        j = int(np.argmin(np.abs(np.asarray(mid) - s[i])))
        half = max(0.002, 1.5 * (spans[j][1] - spans[j][0]))
        centre = layout.blends[j].corner
    else:
        centre = p[i]
    ax_zoom.set_xlim(centre[0] - half, centre[0] + half)
    ax_zoom.set_ylim(centre[1] - half, centre[1] + half)
    ax_zoom.set_title(f"sharpest: radius {1e3 / max(kappa[i], 1e-300):.3g} mm", fontsize=9)
    # the feed along s
    t = np.linspace(0.0, timing.duration, 20001)
    s_t, sd_t, _ = timing.evaluate(t)
    if layout is not None:
        rapid = rapid_feed if rapid_feed is not None else scenario.timing_spec.get("rapid_feed", 0.4)
        feeds = layout.feeds(rapid, scenario.timing_spec.get("feed_override", 1.0))
        if np.any(np.isfinite(feeds)):
            edges = np.append(layout.starts, path.length)
            ax_feed.stairs(
                np.where(np.isfinite(feeds), feeds, np.nan), edges, color="0.4", lw=1.2, label="programmed F"
            )
    if hasattr(timing, "zone_limits"):
        edges = np.append(timing.zone_starts, path.length)
        ax_feed.stairs(timing.zone_limits, edges, color="tab:orange", lw=0.8, ls="--", label="limit (curvature, F)")
    law = scenario.timing_spec.get("law", "ramped")
    ax_feed.plot(s_t, sd_t, color="tab:green", lw=1.2, label=f'timing law "{law}" ({timing.duration:.1f} s)')
    for r in results:
        if r.method == "smppo":
            ax_feed.plot(
                r.trajectory.s, r.trajectory.sd, color="tab:red", lw=1.0, label=f"D ({r.trajectory.duration:.1f} s)"
            )
    for a, b in spans:
        ax_feed.axvspan(a, b, color="tab:red", alpha=0.15, lw=0)
    ax_feed.set_xlabel("path length s [m]")
    ax_feed.set_ylabel("feed [m/s]")
    ax_feed.set_xlim(0.0, path.length)
    ax_feed.set_ylim(bottom=0.0)
    ax_feed.legend(fontsize=7, loc="upper right")
    ax_feed.set_title("feed along the path (blends shaded)", fontsize=9)
    return fig


__all__ = ["fig_path_feed"]
