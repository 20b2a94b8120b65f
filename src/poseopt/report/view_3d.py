"""The interactive 3-D view of report.html for a robot in 3-D: the reference path, each method's
flange path and its robot as a stick figure (base, each joint, flange, TCP) with its links'
shapes from the URDF's meshes where it has them, moving along the path -- rotate (drag), zoom
(wheel), play and scrub the motion (button, slider).

Drawn with plotly; its JavaScript is embedded in the page (``include_plotlyjs=True``, about
4.7 MB), so the report works offline, with no file beside it and no network at view time.
"""

from __future__ import annotations

import json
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
    shapes, shape_traces = _shapes(results, times, len(static) + len(results))
    every = np.vstack([ref] + [p.reshape(-1, 3) for p in poses] + [np.c_[t.x, t.y, t.z] for t in shape_traces])
    _, centre, half = bounding_cube(every)
    ranges = {a: [centre[i] - half, centre[i] + half] for i, a in enumerate("xyz")}
    fig = go.Figure(
        data=static + robots(0) + shape_traces,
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
    script = PLACE_SHAPES.replace("SHAPES", json.dumps(shapes)).replace(
        "NAMES", json.dumps([f"{t:.2f}" for t in times])
    )
    return fig.to_html(
        full_html=False,
        include_plotlyjs=True,
        div_id=VIEW_ID,
        config={"displaylogo": False},
        post_script=script if shapes else None,
    )


# Moves each method's link shapes to the frame's poses as the animation (or the slider) shows
# it: the shapes' vertices are in the page once, in their links' frames, with every frame's link
# poses (3 x 4, row by row); plotly's frames carry only the stick figures.
PLACE_SHAPES = """
(function () {
  var gd = document.getElementById("{plot_id}");
  var shapes = SHAPES, names = NAMES, at = {};
  names.forEach(function (name, i) { at[name] = i; });
  function place(name) {
    var frame = at[name];
    if (frame === undefined) return;
    var traces = [], xs = [], ys = [], zs = [];
    shapes.forEach(function (m) {
      var x = [], y = [], z = [];
      m.links.forEach(function (v, l) {
        var T = m.poses[frame][l];
        for (var i = 0; i < v.length; i += 3) {
          var a = v[i], b = v[i + 1], c = v[i + 2];
          x.push(T[0] * a + T[1] * b + T[2] * c + T[3]);
          y.push(T[4] * a + T[5] * b + T[6] * c + T[7]);
          z.push(T[8] * a + T[9] * b + T[10] * c + T[11]);
        }
      });
      traces.push(m.trace); xs.push(x); ys.push(y); zs.push(z);
    });
    Plotly.restyle(gd, {x: xs, y: ys, z: zs}, traces);
  }
  gd.on("plotly_animatingframe", function (event) { place(event.name); });
})();
"""


def _shapes(results: Sequence[Result], times: np.ndarray, first_trace: int) -> tuple[list[dict], list]:
    """Each method's link shapes (module doc of ``model/meshes.py``) as a plotly mesh at t = 0,
    and what the page's script needs to move them: the vertices in their links' frames (mm
    rounding) and the links' poses at every frame."""
    import plotly.graph_objects as go

    from poseopt.model.meshes import merge, placed
    from poseopt.report.figures_3d import robot_meshes

    out, traces = [], []
    for k, result in enumerate(results):
        meshes = robot_meshes(result)
        if meshes is None or not meshes.shapes:
            continue
        tr = result.trajectory
        q, _ = tr.sample(np.clip(times, tr.t[0], tr.t[-1]))
        poses = meshes.poses(tuple(result.robot.names), q)[:, :, :3, :]  # (frames, links, 3, 4)
        start, faces = merge(placed(meshes.shapes, poses[0]))
        traces.append(
            go.Mesh3d(
                x=start[:, 0],
                y=start[:, 1],
                z=start[:, 2],
                i=faces[:, 0],
                j=faces[:, 1],
                k=faces[:, 2],
                color=COLORS[k % len(COLORS)],
                opacity=0.35,
                flatshading=True,
                name=f"{result.method}: shapes",
                showlegend=True,
            )
        )
        out.append(
            {
                "trace": first_trace + len(out),
                "links": [np.round(s.vertices, 4).ravel().tolist() for s in meshes.shapes],
                "poses": np.round(poses.reshape(len(times), len(meshes.shapes), 12), 6).tolist(),
            }
        )
    return out, traces


__all__ = ["FRAMES", "VIEW_ID", "view_3d_html"]
