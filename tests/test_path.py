"""The reference path p(s) and the timing law s(t)."""

from __future__ import annotations

import numpy as np
import pytest

from poseopt.path import RampedFeed, ReferencePath, iso9283_waypoints


@pytest.fixture(scope="module")
def path() -> ReferencePath:
    return ReferencePath.from_waypoints(iso9283_waypoints())


def test_waypoints_every_10mm_with_corners():
    w = iso9283_waypoints()
    steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
    assert steps.max() <= 0.01 + 1e-12 and steps.min() > 0.005
    p1 = np.array([1.8, 1.0])
    for corner in ([-0.5657, -0.4], [0.5657, -0.4], [0.5657, 0.4], [-0.5657, 0.4], [0.4, 0.0]):
        assert np.min(np.linalg.norm(w - (p1 + corner), axis=1)) < 1e-4
    assert np.allclose(w[0], p1 + (-0.4 * np.sqrt(2), -0.4)) and np.allclose(w[-1], p1 + (0.4, 0.0))


def test_spline_passes_through_every_waypoint(path):
    assert np.max(np.abs(path.position(path.waypoint_s) - path.waypoints)) < 1e-12


def test_unit_speed_by_arc_length(path):
    s = np.linspace(0.0, path.length, 400_001)
    assert np.max(np.abs(np.linalg.norm(path.tangent(s), axis=1) - 1.0)) < 1e-3


def test_reference_length(path):
    assert abs(path.length - 8.20) < 0.01


def test_derivatives_are_derivatives(path):
    s = np.linspace(0.01, path.length - 0.01, 2000)
    h = 1e-6
    assert np.allclose(path.tangent(s), (path.position(s + h) - path.position(s - h)) / (2 * h), atol=1e-5)
    assert np.allclose(
        path.curvature_vector(s), (path.tangent(s + h) - path.tangent(s - h)) / (2 * h), atol=1e-2, rtol=1e-4
    )


def test_casadi_spline_matches_scipy(path):
    s = np.linspace(0, path.length, 97)
    got = np.hstack([np.asarray(path.casadi(x)) for x in s]).T
    assert np.allclose(got, path.position(s), atol=1e-12)


def test_casadi_spline_goes_on_along_the_end_tangents(path):
    """Outside [0, L] p(s) continues along the end tangents, so p and dp/ds are continuous at
    both ends (a clamp's derivative jumps to zero at L, which broke sMPPO's end phase)."""
    import casadi as ca

    s = ca.MX.sym("s")
    dp = ca.Function("dp", [s], [ca.jacobian(path.casadi(s), s)])
    for end, sign in ((0.0, -1.0), (path.length, 1.0)):
        for eps in (1e-9, 1e-4):
            outside, inside = end + sign * eps, end - sign * eps
            assert np.allclose(np.asarray(dp(outside)).ravel(), path.tangent(end), atol=1e-6)
            assert np.allclose(np.asarray(dp(inside)).ravel(), path.tangent(end), atol=1e-3)
            expected = path.position(end) + sign * eps * path.tangent(end)
            assert np.allclose(np.asarray(path.casadi(outside)).ravel(), expected, atol=1e-15 + 1e-9 * eps)


def test_circle_is_a_circle(path):
    """The last 2.51 m are the circle of radius 0.4 about P1."""
    s = np.linspace(path.length - 2 * np.pi * 0.4 + 0.05, path.length - 0.05, 500)
    r = np.linalg.norm(path.position(s) - [1.8, 1.0], axis=1)
    assert np.allclose(r, 0.4, atol=2e-6)


@pytest.mark.parametrize("duration,ramp", [(45.0, 1.0), (12.0, 1.0), (2.0, 1.0), (3.0, 0.2)])
def test_timing_law_is_c2_and_meets_its_ends(duration, ramp):
    law = RampedFeed(length=8.2, duration=duration, ramp=ramp)
    s, sd, sdd = law.evaluate(np.array([0.0, duration]))
    assert np.allclose(s, [0.0, 8.2]) and np.allclose(sd, 0.0) and np.allclose(sdd, 0.0)
    eps = 1e-9
    for tj in (ramp, duration - ramp):  # continuity of s, sd, sdd at the junctions
        left, right = (np.array(x) for x in (law.evaluate(tj - eps), law.evaluate(tj + eps)))
        assert np.allclose(left, right, atol=1e-6)
    t = np.linspace(0, duration, 20_001)
    s, sd, sdd = law.evaluate(t)
    assert np.all(np.diff(s) >= 0)
    assert np.allclose(np.gradient(s, t, edge_order=2), sd, atol=1e-3 * law.feed)
    assert np.allclose(np.gradient(sd, t, edge_order=2), sdd, atol=5e-3 * law.feed / ramp)
    assert np.isclose(sd.max(), law.feed)


def test_repeated_waypoints_are_refused():
    with pytest.raises(ValueError):
        ReferencePath.from_waypoints(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]))
