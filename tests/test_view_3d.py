"""report.html's interactive 3-D view for a robot in 3-D: self-contained (plotly's JavaScript
inline, nothing fetched), one animation frame per instant with every method's robot at its pose
then, and -- where a Chromium is installed -- rendered by a real headless browser offline."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import short_kr210

import poseopt
from poseopt.report.html import write_html_report
from poseopt.report.view_3d import VIEW_ID

SHORT = short_kr210(dt=0.01)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view")
    (folder / "short.toml").write_text(SHORT)
    result = poseopt.run(poseopt.load_scenario(folder / "short.toml"), "ik")
    return result, write_html_report([result], {"ik": result.summary()}, folder)


def _figure(text: str) -> dict:
    """The figure plotly draws: the JSON arguments of the page's Plotly.newPlot call."""
    call = re.search(r'Plotly\.newPlot\(\s*"' + VIEW_ID + r'",', text)
    decoder = json.JSONDecoder()
    rest = text[call.end() :].lstrip()
    data, end = decoder.raw_decode(rest)
    rest = rest[end:].lstrip()[1:].lstrip()
    layout, end = decoder.raw_decode(rest)
    rest = rest[end:].lstrip()[1:].lstrip()
    return {"data": data, "layout": layout, "rest": rest}


def _array(value) -> np.ndarray:
    """A plotly array: a list, or a typed array {"dtype", "bdata": base64}."""
    if isinstance(value, dict):
        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
    return np.asarray(value, float)


def test_the_view_is_self_contained_and_animates_the_robot_along_the_path(report):
    result, page = report
    text = page.read_text()
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=\"?https?:", text)  # nothing fetched at view time
    assert re.search(r"plotly\.js v\d", text)  # the library itself is in the page
    figure = _figure(text)
    names = [trace["name"] for trace in figure["data"]]
    assert names == ["reference path", "ik: flange", "ik: robot", "ik: shapes"]
    robot = figure["data"][2]
    points = result.robot.points(result.trajectory.q[:1])[0]  # t = 0: the start pose
    assert np.allclose(np.c_[_array(robot["x"]), _array(robot["y"]), _array(robot["z"])], points, atol=1e-9)
    shapes = figure["data"][3]  # the links' meshes, at the start pose too
    start = np.vstack(
        [v for v, _ in result.scenario.cell.meshes.world(tuple(result.robot.names), result.trajectory.q[0])]
    )
    assert np.allclose(np.c_[_array(shapes["x"]), _array(shapes["y"]), _array(shapes["z"])], start, atol=1e-9)
    steps = figure["layout"]["sliders"][0]["steps"]
    assert len(steps) > 50 and float(steps[-1]["label"]) == pytest.approx(result.trajectory.t[-1], abs=0.05)


def _dom(page, tmp_path, budget_ms: int) -> str:
    """The DOM a headless Chromium has built from ``page`` after ``budget_ms`` of virtual time."""
    done = subprocess.run(
        [
            "chromium",
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            f"--user-data-dir={tmp_path / 'profile'}",
            f"--virtual-time-budget={budget_ms}",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return done.stdout


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs a headless Chromium")
def test_a_headless_browser_renders_the_view_offline(report, tmp_path):
    _, page = report
    dom = _dom(page, tmp_path, budget_ms=8000)
    view = dom[dom.index(f'id="{VIEW_ID}"') :]
    assert 'class="gl-container"' in view and "main-svg" in view  # plotly ran and drew the WebGL scene
    assert view.count('class="legendtoggle"') == 4  # one per trace


# appended to a copy of the page: play the view to its last frame, then write where the first
# vertex of the links' shapes is
PROBE = """<script>
window.addEventListener("load", function () {
  var gd = document.getElementById("%s");
  Plotly.animate(gd, ["%s"], {frame: {duration: 0, redraw: true}, transition: {duration: 0}, mode: "immediate"})
    .then(function () {
      var m = gd.data.filter(function (t) { return t.type === "mesh3d"; })[0];
      var out = document.createElement("pre");
      out.id = "probe";
      out.textContent = JSON.stringify([m.x[0], m.y[0], m.z[0]]);
      document.body.appendChild(out);
    });
});
</script>"""


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs a headless Chromium")
def test_the_links_shapes_move_with_the_robot_when_the_view_plays(report, tmp_path):
    """The page's script moves the shapes to each frame's pose: at the last frame the first vertex
    is where the link's pose at that time puts it (to the 0.1 mm the page rounds vertices to)."""
    result, page = report
    end = result.trajectory.t[-1]
    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text().replace("</body>", PROBE % (VIEW_ID, f"{end:.2f}") + "</body>"))
    found = re.search(r'<pre id="probe">([^<]*)</pre>', _dom(probe, tmp_path, budget_ms=10000))
    assert found, "the page did not play to its last frame"
    q, _ = result.trajectory.sample(np.array([end]))
    there, _ = result.scenario.cell.meshes.world(tuple(result.robot.names), q[0])[0]
    start, _ = result.scenario.cell.meshes.world(tuple(result.robot.names), result.trajectory.q[0])[0]
    assert np.allclose(json.loads(found.group(1)), there[0], atol=2e-4)
    assert np.linalg.norm(there[0] - start[0]) > 1e-2  # (it did move)
