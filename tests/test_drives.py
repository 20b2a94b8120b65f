"""The drive power model, eq. (5.15)-(5.18)."""

from __future__ import annotations

import numpy as np

from poseopt.model import DriveModel


def test_power_is_loss_plus_mechanical(rng):
    drives = DriveModel(ka=(1e-5, 2e-5, 3e-5), kb=(1.0, 1.0, 0.9), gear=(1.0, 1.0, 1.0))
    tau, qd = rng.normal(0, 1e3, (50, 3)), rng.normal(0, 1, (50, 3))
    p = drives.evaluate(tau, qd)
    assert np.allclose(p["P_loss"], (np.array(drives.ka) * tau**2).sum(1))
    assert np.allclose(p["P_mech"], (np.array(drives.kb) * tau * qd).sum(1))
    assert np.allclose(p["P_w"], p["P_loss"] + p["P_mech"])
    assert np.allclose(p["P_joint"].sum(1), p["P_w"])


def test_gears_cut_loss_quadratically_and_leave_mechanical_power(rng):
    """Eq. (5.18): K_g cancels in P_mech and divides P_loss by K_g^2."""
    tau, qd = rng.normal(0, 1e3, (20, 2)), rng.normal(0, 1, (20, 2))
    direct = DriveModel(ka=(1e-5, 1e-5), kb=(1.0, 1.0), gear=(1.0, 1.0)).evaluate(tau, qd)
    geared = DriveModel(ka=(1e-5, 1e-5), kb=(1.0, 1.0), gear=(10.0, 10.0)).evaluate(tau, qd)
    assert np.allclose(geared["P_loss"], direct["P_loss"] / 100)
    assert np.allclose(geared["P_mech"], direct["P_mech"])


def test_symbolic_and_numeric_power_agree(rng):
    drives = DriveModel(ka=(1e-5,) * 3, kb=(1.0,) * 3, gear=(2.0,) * 3)
    tau, qd = rng.normal(0, 1e3, 3), rng.normal(0, 1, 3)
    p_w, p_loss, p_mech = (float(x) for x in drives.power(tau, qd))
    p = drives.evaluate(tau, qd)
    assert np.isclose(p_w, p["P_w"][0]) and np.isclose(p_loss, p["P_loss"][0]) and np.isclose(p_mech, p["P_mech"][0])
