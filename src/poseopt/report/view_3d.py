"""The interactive 3-D view of report.html for a robot in 3-D: the reference path, each method's
flange path and its robot as a stick figure (base, each joint, flange, TCP) moving along the path
-- rotate (drag), zoom (wheel), play and scrub the motion (button, slider).

Drawn with plotly; its JavaScript is embedded in the page (``include_plotlyjs=True``, about
4.7 MB), so the report works offline, with no file beside it and no network at view time.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from poseopt.report.figures_3d import bounding_cube

if TYPE_CHECKING:
    from poseopt.api import Result

FRAMES = 120  # instants of the animation, equally spaced over the longest result
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
VIEW_ID = "poseopt-view-3d"  # the element id of the view's div (a headless browser test looks for it)


def _poses(result: Result, times: np.ndarray) -> np.ndarray:
    """The key points (frames, points, 3) at ``times`` (held at the end past the result's)."""
    tr = result.trajectory
    q, _ = tr.sample(np.clip(times, tr.t[0], tr.t[-1]))
    return result.robot.points(q)


def view_3d_html(results: Sequence[Result], frames: int = FRAMES) -> str:
    """The view as an HTML fragment (a div and its script, plotly.js inline)."""
    import plotly.graph_objects as go

    end = max(r.trajectory.t[-1] for r in results)
    times = np.linspace(0.0, end, frames)
    first = results[0]
    ref = first.evaluation.p_ref[:: max(1, len(first.evaluation.p_ref) // 2000)]
    static = [
        go.Scatter3d(
            x=ref[:, 0],
            y=ref[:, 1],
            z=ref[:, 2],
            mode="lines",
            line={"color": "#888", "width": 4},
            name="reference path",
        )
    ]
    poses = []
    for k, result in enumerate(results):
        color = COLORS[k % len(COLORS)]
        q = result.trajectory.q[:: max(1, len(result.trajectory.q) // 2000)]
        flange = result.robot.point("flange", q)
        static.append(
            go.Scatter3d(
                x=flange[:, 0],
                y=flange[:, 1],
                z=flange[:, 2],
                mode="lines",
                line={"color": color, "width": 2, "dash": "dot"},
                name=f"{result.method}: flange",
            )
        )
        poses.append(_poses(result, times))

    def robots(i: int) -> list:
        return [
            go.Scatter3d(
                x=p[i, :, 0],
                y=p[i, :, 1],
                z=p[i, :, 2],
                mode="lines+markers",
                line={"color": COLORS[k % len(COLORS)], "width": 7},
                marker={"size": 3},
                name=f"{r.method}: robot",
            )
            for k, (r, p) in enumerate(zip(results, poses))
        ]

    moving = list(range(len(static), len(static) + len(results)))
    every = np.vstack([ref] + [p.reshape(-1, 3) for p in poses])
    _, centre, half = bounding_cube(every)
    ranges = {a: [centre[i] - half, centre[i] + half] for i, a in enumerate("xyz")}
    fig = go.Figure(
        data=static + robots(0),
        frames=[go.Frame(data=robots(i), traces=moving, name=f"{t:.2f}") for i, t in enumerate(times)],
    )
    play = {"frame": {"duration": 50, "redraw": True}, "fromcurrent": True, "transition": {"duration": 0}}
    fig.update_layout(
        height=650,
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        scene={
            "xaxis": {"title": "x [m]", "range": ranges["x"]},
            "yaxis": {"title": "y [m]", "range": ranges["y"]},
            "zaxis": {"title": "z [m]", "range": ranges["z"]},
            "aspectmode": "cube",
        },
        legend={"x": 0.0, "y": 1.0},
        updatemenus=[
            {
                "type": "buttons",
                "x": 0.05,
                "y": 0.02,
                "buttons": [
                    {"label": "play", "method": "animate", "args": [None, play]},
                    {
                        "label": "pause",
                        "method": "animate",
                        "args": [[None], {"frame": {"duration": 0}, "mode": "immediate"}],
                    },
                ],
            }
        ],
        sliders=[
            {
                "active": 0,
                "x": 0.15,
                "len": 0.85,
                "y": 0.02,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "steps": [
                    {
                        "label": f"{t:.1f}",
                        "method": "animate",
                        "args": [[f"{t:.2f}"], {"frame": {"duration": 0, "redraw": True}, "mode": "immediate"}],
                    }
                    for t in times
                ],
            }
        ],
    )
    return fig.to_html(full_html=False, include_plotlyjs=True, div_id=VIEW_ID, config={"displaylogo": False})


__all__ = ["FRAMES", "VIEW_ID", "view_3d_html"]
