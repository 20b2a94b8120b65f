"""3-D tool paths: the workpiece frame's rotation (R = Rz Ry Rx), points and axes placed by it,
the default tool axis (the frame's -z), a(s) a unit vector through the waypoints' axes, and bad
files as one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from poseopt.errors import ScenarioError
from poseopt.path.tool_path import Frame, read_tool_path


def test_the_frame_rotation_is_rz_ry_rx_and_orthonormal():
    frame = Frame((1.0, 2.0, 3.0), (0.3, -0.4, 1.2))
    r = frame.rotation
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-15) and np.linalg.det(r) == pytest.approx(1.0)
    yaw_only = Frame(rpy=(0.0, 0.0, math.pi / 2)).rotation
    assert np.allclose(yaw_only @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)  # x turns into y
    pitch_only = Frame(rpy=(0.0, math.pi / 2, 0.0)).rotation
    assert np.allclose(pitch_only @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], atol=1e-15)  # z turns into x
    # composition order: roll first, then pitch, then yaw (about the world's axes)
    roll, pitch, yaw = frame.rpy
    expected = Frame(rpy=(0, 0, yaw)).rotation @ Frame(rpy=(0, pitch, 0)).rotation @ Frame(rpy=(roll, 0, 0)).rotation
    assert np.allclose(r, expected, atol=1e-15)


def test_points_and_axes_are_placed_by_the_frame(tmp_path):
    (tmp_path / "p.csv").write_text("x,y,z\n0,0,0\n0.1,0,0\n0.1,0.1,0\n")
    frame = Frame((1.5, 0.0, 0.8), (0.0, 0.0, math.pi / 2))
    path = read_tool_path(tmp_path / "p.csv", frame)
    assert np.allclose(path.waypoints, [[1.5, 0, 0.8], [1.5, 0.1, 0.8], [1.4, 0.1, 0.8]], atol=1e-15)
    assert np.allclose(path.axis(np.linspace(0, path.length, 7)), [0.0, 0.0, -1.0], atol=1e-15)  # the frame's -z
    on = path.position(path.waypoint_s)  # the spline passes through every waypoint
    assert np.allclose(on, path.waypoints, atol=1e-9) and path.length > 0.2  # (and rounds the corner)


def test_the_tool_axis_is_a_unit_vector_through_the_waypoints_axes(tmp_path):
    rows = ["x,y,z,i,j,k"] + [f"{0.05 * n},0,0,{math.sin(0.1 * n)},0,{-2 * math.cos(0.1 * n)}" for n in range(6)]
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    path = read_tool_path(tmp_path / "p.csv")
    s = np.linspace(0, path.length, 101)
    assert np.allclose(np.linalg.norm(path.axis(s), axis=1), 1.0, atol=1e-14)
    expected = np.array([[math.sin(0.1 * n), 0, -2 * math.cos(0.1 * n)] for n in range(6)])
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    assert np.allclose(path.axis(path.waypoint_s), expected, atol=1e-12)


def test_the_servo_reference_is_the_tcp_and_two_unit_vectors_normal_to_the_axis_also_in_casadi(tmp_path):
    """r(s) = (p, b1, b2): b1, b2 orthonormal and normal to a(s), turning smoothly with it (one
    helper axis for the whole path); its CasADi form (method D's) equals it to rounding, and goes
    on along the end tangents past L."""
    rows = ["x,y,z,i,j,k"] + [f"{0.05 * n},{0.01 * n * n},0,{math.sin(0.1 * n)},0.2,-1" for n in range(8)]
    (tmp_path / "p.csv").write_text("\n".join(rows) + "\n")
    path = read_tool_path(tmp_path / "p.csv", Frame((1.0, 0.0, 0.5), (0.2, 0.1, 0.3)))
    s = np.linspace(0.0, path.length, 41)
    r, a = path.reference(s), path.axis(s)
    assert np.allclose(r[:, :3], path.position(s), atol=0)
    b1, b2 = r[:, 3:6], r[:, 6:9]
    for u, v in ((b1, b1), (b2, b2)):
        assert np.allclose(np.sum(u * v, axis=1), 1.0, atol=1e-14)
    for u, v in ((b1, b2), (b1, a), (b2, a)):
        assert np.abs(np.sum(u * v, axis=1)).max() < 1e-14
    assert np.abs(np.diff(b1, axis=0)).max() < 0.05  # no jump between neighbouring samples
    f = path.casadi
    assert np.abs(np.hstack([np.asarray(f(x)).ravel() for x in s]) - r.ravel()).max() < 1e-12
    past = np.asarray(f(path.length + 1e-3)).ravel()[:3]
    assert np.allclose(past, path.position(path.length) + 1e-3 * path.tangent(path.length), atol=1e-9)


@pytest.mark.parametrize(
    "text,words",
    [
        ("x,y\n0,0\n1,0\n", "header must be 'x,y,z' or 'x,y,z,i,j,k'"),
        ("x,y,z\n0,0,0\n1,0\n", "line 3: expected 3 cells"),
        ("x,y,z,i,j,k\n0,0,0,0,0,-1\n0.1,0,0,0,0,0\n", "waypoint 2: the tool axis (i, j, k) must not be zero"),
        ("x,y,z,i,j,k\n0,0,0,0,0,-1\n0.1,0,0,0,0,1\n", "the tool axis turns by 180.0 deg"),
        ("x,y,z\n0,0,0\n0,0,0\n", "repeats the one before it"),
        ("x,y,z\n0,0,nan\n1,0,0\n", "finite"),
        (
            "x,y,z,i,j,k\n0,0,0,1,0,0\n0.1,0,0,0.7,0.7,0\n0.2,0,0,0,1,0\n0.3,0,0,0,0.7,0.7\n0.4,0,0,0,0,1\n",
            "the tool axes point along every world axis",
        ),
    ],
    ids=["planar header", "short row", "zero axis", "axis flips", "repeated point", "nan", "every direction"],
)
def test_a_bad_3d_waypoint_file_is_one_line(tmp_path, text, words):
    (tmp_path / "p.csv").write_text(text)
    with pytest.raises(ScenarioError) as err:
        read_tool_path(tmp_path / "p.csv")
    assert words in str(err.value) and "\n" not in str(err.value) and "p.csv" in str(err.value)
