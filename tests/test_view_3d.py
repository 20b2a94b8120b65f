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
    assert names == ["reference path", "ik: flange", "ik: robot"]
    robot = figure["data"][-1]
    points = result.robot.points(result.trajectory.q[:1])[0]  # t = 0: the start pose
    assert np.allclose(np.c_[_array(robot["x"]), _array(robot["y"]), _array(robot["z"])], points, atol=1e-9)
    steps = figure["layout"]["sliders"][0]["steps"]
    assert len(steps) > 50 and float(steps[-1]["label"]) == pytest.approx(result.trajectory.t[-1], abs=0.05)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs a headless Chromium")
def test_a_headless_browser_renders_the_view_offline(report, tmp_path):
    _, page = report
    done = subprocess.run(
        [
            "chromium",
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=8000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    dom = done.stdout
    view = dom[dom.index(f'id="{VIEW_ID}"') :]
    assert 'class="gl-container"' in view and "main-svg" in view  # plotly ran and drew the WebGL scene
    assert view.count('class="legendtoggle"') == 3  # one per trace
